//! Trajectory witnesses: a search over bounded torque sequences, run through the simulator's
//! own integrator and impact map, for a trajectory that proves a state's membership.
//!
//! Two goals:
//! - [`Goal::Reach`]: enter the target `L(β) = {l(x; β) ≤ 0}` within the horizon `T`
//!   before a fall. A trajectory that does is a *witness*: the state lies in the backward
//!   reachable tube, and the running minimum of `l` along it is a rigorous upper bound on
//!   `V(t, x; β)` for every `t` (the value is the best such minimum over all controls).
//! - [`Goal::Success`]: meet the evaluation's own success definition
//!   ([`evaluate_state`]: enter `L(β)` before the post-impact state of strike 2, then three
//!   strikes under π0). The share of test states with such a witness is a lower bound on
//!   the success rate any controller can reach.
//!
//! The torque is either an open-loop piecewise-constant sequence `u_k` (one value per
//! segment of `segment_s`) or a residual on π0, `u = clamp(π0(x) + v_k)`; both keep
//! `|u| ≤ u_max`, so every trajectory found is admissible. The search is the cross-entropy
//! method with restarts (alternating the two parameterisations, the first restart seeded at
//! π0 or zero torque), then a local refinement of the best sequence with argmin's
//! Nelder–Mead. It stops at the first witness. It is deterministic for a seed; failing to
//! find a witness proves nothing (the search is incomplete).

use argmin::core::{CostFunction, Error as ArgminError, Executor, State as _};
use argmin::solver::neldermead::NelderMead;
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use serde::Serialize;

use super::success::{EntryPhase, SuccessSpec, evaluate_state};
pub use crate::control::shooting::Parameterisation;
use crate::control::shooting::{PlanController, RunningMin, Start, gaussian, seed_plans};
use crate::control::{Controller, IoGains, IoLin, Observation};
use crate::gait::LibraryError;
use crate::reach::{TargetFamily, TargetIndex};
use crate::walker::{Params, SimConfig};

/// What a witness must show.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "goal")]
pub enum Goal {
    /// Enter `L(β)` within `horizon` seconds before a fall.
    Reach { horizon: f64 },
    /// The evaluation's success definition.
    Success(SuccessSpec),
}

/// Settings of the search.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SearchConfig {
    /// Length of one piecewise-constant segment (s).
    pub segment_s: f64,
    /// Duration the sequence covers (s); the reach goal uses its horizon when shorter.
    pub span_s: f64,
    /// Rollouts at most (CEM and refinement together).
    pub budget: usize,
    /// CEM population per iteration.
    pub population: usize,
    /// CEM elites per iteration.
    pub elites: usize,
    /// CEM iterations per restart.
    pub iterations: usize,
    /// Share of the budget kept for the Nelder–Mead refinement.
    pub refine_share: f64,
}

impl Default for SearchConfig {
    fn default() -> Self {
        Self {
            segment_s: 0.025,
            span_s: 1.2,
            budget: 3000,
            population: 48,
            elites: 6,
            iterations: 12,
            refine_share: 0.2,
        }
    }
}

impl SearchConfig {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), SearchConfigError> {
        if !(self.segment_s.is_finite() && (1e-3..=1.0).contains(&self.segment_s)) {
            return Err(SearchConfigError::Segment(self.segment_s));
        }
        if !(self.span_s.is_finite() && self.span_s > 0.0 && self.span_s <= 10.0) {
            return Err(SearchConfigError::Span(self.span_s));
        }
        if self.budget == 0 {
            return Err(SearchConfigError::Budget);
        }
        if self.population < 2 || self.elites == 0 || self.elites >= self.population {
            return Err(SearchConfigError::Cem(self.population, self.elites));
        }
        if !(0.0..1.0).contains(&self.refine_share) {
            return Err(SearchConfigError::RefineShare(self.refine_share));
        }
        Ok(())
    }
}

/// A setting of [`SearchConfig`] out of range.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SearchConfigError {
    #[error("the torque segment must last [0.001, 1] s, got {0}")]
    Segment(f64),
    #[error("the plan must span (0, 10] s, got {0}")]
    Span(f64),
    #[error("the rollout budget must be at least 1")]
    Budget,
    #[error("CEM needs population >= 2 and 1 <= elites < population, got {0} and {1}")]
    Cem(usize, usize),
    #[error("the refinement share must lie in [0, 1), got {0}")]
    RefineShare(f64),
}

/// The system a search runs on.
#[derive(Clone, Debug)]
pub struct Problem<'a> {
    pub params: Params,
    pub cfg: SimConfig,
    pub family: &'a TargetFamily,
    pub gains: IoGains,
    pub beta: f64,
    pub goal: Goal,
    /// `l(·; β)`, indexed (exact, and fast far from the orbit).
    index: TargetIndex,
    /// π0 of gait β (the residual plans' base).
    pi0: IoLin,
}

impl<'a> Problem<'a> {
    /// The walker of `family`'s library (its parameters, simulator settings and π0 gains).
    pub fn new(family: &'a TargetFamily, beta: f64, goal: Goal) -> Result<Self, LibraryError> {
        let lib = family.library();
        let index = TargetIndex::new(&family.at(beta)?, family.weights, family.radius);
        let pi0 = IoLin::new(lib.params(), lib.gait(beta)?.vc, lib.gains());
        Ok(Self {
            params: lib.params(),
            cfg: lib.sim_config(),
            family,
            gains: lib.gains(),
            beta,
            goal,
            index,
            pi0,
        })
    }

    /// Plan `seq` (segments of `segment_s` from t = 0) as a controller on this walker.
    pub fn plan_controller<'s>(
        &'s self,
        par: Parameterisation,
        seq: &'s [f64],
        segment_s: f64,
    ) -> PlanController<'s> {
        PlanController {
            par,
            seq,
            segment_s,
            t0: 0.0,
            u_max: self.params.torque_limit_nm,
            pi0: &self.pi0,
        }
    }

    /// The same walker and gait with another goal.
    pub fn with_goal(&self, goal: Goal) -> Self {
        Self {
            goal,
            ..self.clone()
        }
    }
}

/// The best trajectory found from one state.
#[derive(Clone, Debug, Serialize)]
pub struct Witness {
    /// Whether the trajectory meets the goal.
    pub found: bool,
    /// Reach: first time in `L` (s). Success: the entry time.
    pub time: Option<f64>,
    /// Reach: `min l` along the best trajectory (≤ 0 when found; an upper bound on
    /// `V(T, x)` either way). Success: a ranking cost (< 0 when found).
    pub cost: f64,
    pub parameterisation: Parameterisation,
    /// The segment values (`u_k` or `v_k`), one per `segment_s`.
    pub sequence: Vec<f64>,
    /// Rollouts spent.
    pub rollouts: usize,
}

/// One rollout: `(cost, time)`; cost ≤ 0 (reach) or < 0 (success) means the goal is met.
fn rollout_cost(
    p: &Problem<'_>,
    par: Parameterisation,
    seq: &[f64],
    segment_s: f64,
    x0: &[f64; 4],
) -> (f64, Option<f64>) {
    let mut ctrl = p.plan_controller(par, seq, segment_s);
    match p.goal {
        Goal::Reach { horizon } => reach_run(p, &mut ctrl, x0, horizon),
        Goal::Success(spec) => {
            let mut probe = MinL {
                inner: ctrl,
                l: RunningMin::new(&p.index, p.family.weights, x0),
                entry_strikes: spec.entry_strikes,
                step: 0,
            };
            let out = evaluate_state(p.params, p.cfg, p.family, p.gains, &spec, &mut probe, x0);
            let cost = match out.phase {
                EntryPhase::Success => -1.0,
                EntryPhase::FellAfterEntry => 1e-3,
                EntryPhase::NoEntry | EntryPhase::FellBeforeEntry => 2e-3 + probe.l.best.max(0.0),
            };
            (cost, out.entry.map(|e| e.0))
        }
    }
}

/// Runs `ctrl` from `x0` (a fresh step) for at most `horizon` seconds: `(min l, first
/// time in L)` (see [`crate::control::shooting::reach_run`]).
pub fn reach_run(
    p: &Problem<'_>,
    ctrl: &mut dyn Controller,
    x0: &[f64; 4],
    horizon: f64,
) -> (f64, Option<f64>) {
    let start = Start {
        params: &p.params,
        cfg: &p.cfg,
        x: *x0,
        t: 0.0,
        t_in_step: 0.0,
    };
    crate::control::shooting::reach_run(start, &p.index, p.family.weights, ctrl, horizon)
}

/// Wraps the sequence and records `min l` over the entry window (the success goal's cost).
struct MinL<'a> {
    inner: PlanController<'a>,
    l: RunningMin<'a>,
    entry_strikes: usize,
    /// Strikes seen so far (a strike is a jump of the path).
    step: usize,
}

impl Controller for MinL<'_> {
    fn control(&mut self, obs: &Observation) -> f64 {
        if obs.step < self.entry_strikes {
            let x: [f64; 4] = obs.x.into();
            if obs.step != self.step {
                self.step = obs.step;
                self.l.jump_to(&x);
            } else {
                self.l.flow_to(&x);
            }
        }
        self.inner.control(obs)
    }
    fn name(&self) -> &'static str {
        "witness sequence"
    }
}

/// Searches for a witness from `x0`; deterministic for `seed`.
pub fn search(p: &Problem<'_>, cfg: &SearchConfig, x0: &[f64; 4], seed: u64) -> Witness {
    let u_max = p.params.torque_limit_nm;
    let span = match p.goal {
        Goal::Reach { horizon } => horizon.min(cfg.span_s),
        Goal::Success(_) => cfg.span_s,
    };
    let dims = ((span / cfg.segment_s).ceil() as usize).max(1);
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let found = |c: f64| match p.goal {
        Goal::Reach { .. } => c <= 0.0,
        Goal::Success(_) => c < 0.0,
    };
    let mut spent = 0usize;
    let mut best = Witness {
        found: false,
        time: None,
        cost: f64::INFINITY,
        parameterisation: Parameterisation::Pi0Residual,
        sequence: vec![0.0; dims],
        rollouts: 0,
    };
    let eval = |par: Parameterisation, seq: &[f64], spent: &mut usize, best: &mut Witness| {
        *spent += 1;
        let (c, t) = rollout_cost(p, par, seq, cfg.segment_s, x0);
        if c < best.cost {
            best.cost = c;
            best.time = t;
            best.parameterisation = par;
            best.sequence = seq.to_vec();
            best.found = found(c);
        }
        c
    };
    // π0 itself, then zero torque and the two bang inputs.
    for (par, seq) in seed_plans(dims, u_max) {
        if best.found {
            break;
        }
        eval(par, &seq, &mut spent, &mut best);
    }
    let cem_budget = ((cfg.budget as f64) * (1.0 - cfg.refine_share)) as usize;
    let mut restart = 0usize;
    while !best.found && spent + cfg.population <= cem_budget {
        let par = if restart.is_multiple_of(2) {
            Parameterisation::Pi0Residual
        } else {
            Parameterisation::OpenLoop
        };
        let (mut mean, mut sd) = match par {
            Parameterisation::Pi0Residual => (vec![0.0; dims], vec![0.5 * u_max; dims]),
            Parameterisation::OpenLoop => (vec![0.0; dims], vec![u_max; dims]),
        };
        let mut scored: Vec<(f64, Vec<f64>)> = Vec::with_capacity(cfg.population);
        for _ in 0..cfg.iterations {
            if best.found || spent + cfg.population > cem_budget {
                break;
            }
            scored.clear();
            for _ in 0..cfg.population {
                let s: Vec<f64> = (0..dims)
                    .map(|k| {
                        (mean[k] + sd[k] * gaussian(&mut rng)).clamp(-2.0 * u_max, 2.0 * u_max)
                    })
                    .collect();
                let c = eval(par, &s, &mut spent, &mut best);
                scored.push((c, s));
                if best.found {
                    break;
                }
            }
            scored.sort_by(|a, b| a.0.total_cmp(&b.0));
            let elites = &scored[..cfg.elites.min(scored.len())];
            for k in 0..dims {
                let m = elites.iter().map(|e| e.1[k]).sum::<f64>() / elites.len() as f64;
                let v =
                    elites.iter().map(|e| (e.1[k] - m).powi(2)).sum::<f64>() / elites.len() as f64;
                mean[k] = 0.7 * m + 0.3 * mean[k];
                sd[k] = (0.7 * v.sqrt() + 0.3 * sd[k]).max(0.05 * u_max);
            }
        }
        restart += 1;
    }
    if !best.found && spent < cfg.budget && best.cost.is_finite() {
        let left = cfg.budget - spent;
        let par = best.parameterisation;
        let start = best.sequence.clone();
        refine(&start, left, |s| {
            let c = eval(par, s, &mut spent, &mut best);
            (c, best.found)
        });
    }
    best.rollouts = spent;
    best
}

/// The seed of state `i` of a batch: independent of the thread that runs it.
pub fn state_seed(seed: u64, i: usize) -> u64 {
    let mut z = seed ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Searches every state in parallel (rayon); `progress` is called once per finished state.
/// The result is the same for a seed whatever the thread count.
pub fn search_all(
    p: &Problem<'_>,
    cfg: &SearchConfig,
    states: &[[f64; 4]],
    seed: u64,
    progress: impl Fn() + Sync,
) -> Vec<Witness> {
    states
        .par_iter()
        .enumerate()
        .map(|(i, x)| {
            let w = search(p, cfg, x, state_seed(seed, i));
            progress();
            w
        })
        .collect()
}

/// One audited state: the witness search beside the value function's verdict.
#[derive(Clone, Debug, Serialize)]
pub struct AuditedState {
    pub x: [f64; 4],
    /// A trajectory meeting the goal was found.
    pub witness: bool,
    pub witness_time: Option<f64>,
    /// Best cost found (reach: `min l`, an upper bound on `V(T, x)`).
    pub witness_cost: f64,
    pub rollouts: usize,
    pub parameterisation: Parameterisation,
    /// The witness's plan (segment values, one per `search.segment_s`, in
    /// `parameterisation`): replaying it through the simulator reproduces the trajectory.
    /// Empty when no witness was found or the row was reused from an older file.
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub plan: Vec<f64>,
    /// `V(T, x; β)` of the audited value function.
    pub value_t: f64,
    /// `V(T) ≤ 0`.
    pub value_inside: bool,
    /// `V(T) ≤ δ(β)`.
    pub value_inside_delta: bool,
    /// When a controller was checked: its first time in `L` within `T` (`None`: missed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controller_time: Option<Option<f64>>,
}

/// Counts over an audit.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct AuditSummary {
    pub n: usize,
    pub witnessed: usize,
    pub value_inside: usize,
    /// Witnessed but called outside (`V(T) > 0`): certain under-estimates.
    pub under_estimates: usize,
    /// Called inside without a witness (not proof of an error: the search is incomplete).
    pub unconfirmed_inside: usize,
    pub value_inside_delta: usize,
    pub under_estimates_delta: usize,
    pub unconfirmed_inside_delta: usize,
    /// States where the checked controller entered `L` within `T`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controller_reached: Option<usize>,
    /// Of the witnessed states the value calls inside, those the controller reached.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controller_reached_of_confirmed_inside: Option<[usize; 2]>,
}

impl AuditSummary {
    pub fn of(states: &[AuditedState]) -> Self {
        let count = |f: &dyn Fn(&AuditedState) -> bool| states.iter().filter(|s| f(s)).count();
        let checked = states.iter().any(|s| s.controller_time.is_some());
        let reached = |s: &AuditedState| matches!(s.controller_time, Some(Some(_)));
        Self {
            n: states.len(),
            witnessed: count(&|s| s.witness),
            value_inside: count(&|s| s.value_inside),
            under_estimates: count(&|s| s.witness && !s.value_inside),
            unconfirmed_inside: count(&|s| s.value_inside && !s.witness),
            value_inside_delta: count(&|s| s.value_inside_delta),
            under_estimates_delta: count(&|s| s.witness && !s.value_inside_delta),
            unconfirmed_inside_delta: count(&|s| s.value_inside_delta && !s.witness),
            controller_reached: checked.then(|| count(&reached)),
            controller_reached_of_confirmed_inside: checked.then(|| {
                [
                    count(&|s| s.witness && s.value_inside && reached(s)),
                    count(&|s| s.witness && s.value_inside),
                ]
            }),
        }
    }
}

/// The Nelder–Mead problem: each cost call is one rollout until the goal is met or the
/// budget is spent; after that every call is a no-op returning `f64::MAX` (argmin unwraps
/// cost errors inside its shrink step, so an error cannot stop it).
/// One rollout of a plan: `(cost, goal met)`.
type RolloutFn<'f> = &'f mut dyn FnMut(&[f64]) -> (f64, bool);

struct Refine<'f> {
    f: std::cell::RefCell<RolloutFn<'f>>,
    left: std::cell::Cell<usize>,
}

impl CostFunction for Refine<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, x: &Self::Param) -> Result<f64, ArgminError> {
        if self.left.get() == 0 {
            return Ok(f64::MAX);
        }
        let (c, done) = (self.f.borrow_mut())(x);
        self.left.set(if done { 0 } else { self.left.get() - 1 });
        Ok(if c.is_finite() { c } else { f64::MAX })
    }
}

/// Local refinement of `start` with at most `budget` cost calls; returns the iterations run.
fn refine(start: &[f64], budget: usize, mut f: impl FnMut(&[f64]) -> (f64, bool)) -> u64 {
    let n = start.len();
    if budget <= n + 1 {
        return 0;
    }
    let mut simplex = vec![start.to_vec()];
    for k in 0..n {
        let mut v = start.to_vec();
        v[k] += if v[k] > 0.0 { -1.0 } else { 1.0 };
        simplex.push(v);
    }
    let Ok(solver) = NelderMead::new(simplex).with_sd_tolerance(1e-6) else {
        return 0;
    };
    let problem = Refine {
        f: std::cell::RefCell::new(&mut f),
        left: std::cell::Cell::new(budget),
    };
    match Executor::new(problem, solver)
        .configure(|s| s.max_iters(budget as u64))
        .run()
    {
        Ok(res) => res.state().get_iter(),
        Err(_) => 0,
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;
    use crate::gait::Library;

    fn problem(fam: &TargetFamily, goal: Goal) -> Problem<'_> {
        Problem::new(fam, 0.13, goal).expect("gait 0.13")
    }

    #[test]
    fn a_state_on_the_target_is_its_own_witness() {
        let fam = TargetFamily::new(Library::embedded().expect("library"));
        let x: [f64; 4] = fam.at(0.13).expect("gait").sample(10);
        let p = problem(&fam, Goal::Reach { horizon: 0.5 });
        let w = search(&p, &SearchConfig::default(), &x, 1);
        assert!(w.found);
        assert_eq!(w.time, Some(0.0));
        assert_eq!(w.rollouts, 1);
    }

    #[test]
    fn a_found_witness_replays_to_the_target() {
        // A test-domain state π0 alone does not bring into L: found, and replaying the
        // recorded sequence through the simulator enters L at the reported time.
        let fam = TargetFamily::new(Library::embedded().expect("library"));
        let x = [
            0.07184136934873475,
            -0.7016494680164729,
            -0.6925691740813029,
            0.7737138490309614,
        ];
        let p = problem(&fam, Goal::Reach { horizon: 0.5 });
        let cfg = SearchConfig::default();
        let w = search(&p, &cfg, &x, 3);
        assert!(w.found, "no witness: cost {}", w.cost);
        assert!(w.rollouts > 1, "π0 alone must miss this state");
        let (c, t) = rollout_cost(&p, w.parameterisation, &w.sequence, cfg.segment_s, &x);
        assert!(c <= 0.0 && t == w.time);
        // Deterministic for a seed.
        let w2 = search(&p, &cfg, &x, 3);
        assert_eq!(w2.sequence, w.sequence);
    }

    #[test]
    fn a_fallen_state_has_no_witness() {
        let fam = TargetFamily::new(Library::embedded().expect("library"));
        // Hip far below the limit: the simulator calls it fallen at t = 0.
        let x = [1.2, 0.0, 0.0, 0.0];
        let p = problem(&fam, Goal::Reach { horizon: 0.5 });
        let cfg = SearchConfig {
            budget: 200,
            ..SearchConfig::default()
        };
        let w = search(&p, &cfg, &x, 1);
        assert!(!w.found);
        assert!(w.rollouts <= cfg.budget);
    }
}

/// A plan replayed through the simulator for a fixed time (not stopping in `L`): the data
/// behind the trainer's witness hinge (`reach::learned::train::witness`).
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    /// Hold period (s): sample `i` is at `t = i · hold_s`.
    pub hold_s: f64,
    /// The state at every hold instant until the end or the fall (the first is `x0`).
    pub xs: Vec<[f64; 4]>,
    /// `l(·; β)` at sample `i`, lowered to the pre- and post-impact values of any strike in
    /// `(t_{i-1}, t_i]`: `min(l[a..=b])` is the minimum of `l` over those samples of the
    /// path on `[t_a, t_b]`, so it bounds `V(t_b - t_a, x_a)` from above.
    pub l: Vec<f64>,
    /// Whether the replay ended in a fall (the path stops there).
    pub fell: bool,
}

/// Replays plan `seq` (in `par`, segments of `segment_s`) from `x0` for `duration` seconds,
/// recording the state and `l` at every hold (see [`Trace`]). From the first hold in `L`
/// on, π0 of the gait takes over (the plan only had to enter): any admissible torque keeps
/// the bounds rigorous, and π0 draws the path toward the orbit, deeper into `L`, so the
/// bounds after the entry are as low as the walker's own gait controller makes them.
pub fn trace(
    p: &Problem<'_>,
    par: Parameterisation,
    seq: &[f64],
    segment_s: f64,
    x0: &[f64; 4],
    duration: f64,
) -> Trace {
    let mut ctrl = p.plan_controller(par, seq, segment_s);
    let hold = p.cfg.hold_s;
    let mut sim = crate::walker::Sim::new(p.params, p.cfg, crate::walker::State::from(*x0));
    let mut out = Trace {
        hold_s: hold,
        xs: Vec::new(),
        l: Vec::new(),
        fell: sim.fall.is_some(),
    };
    if out.fell {
        return out;
    }
    out.xs.push(*x0);
    out.l.push(p.index.value(x0));
    let mut pi0 = p.pi0;
    let mut entered = out.l[0] <= 0.0;
    let n = (duration / hold).round() as usize;
    for _ in 0..n {
        // The one closed-loop step: the torque clamped to the limit, strikes numbered.
        let u = if entered {
            crate::control::command(&sim, &mut pi0)
        } else {
            crate::control::command(&sim, &mut ctrl)
        };
        let mut l = f64::INFINITY;
        for strike in crate::control::advance(&mut sim, u, hold) {
            strike.notify(&mut ctrl);
            strike.notify(&mut pi0);
            l = l
                .min(p.index.value(&strike.event.pre))
                .min(p.index.value(&strike.event.post));
        }
        if sim.fall.is_some() {
            // The path stops at the last full hold before the fall.
            out.fell = true;
            break;
        }
        let x: [f64; 4] = sim.x.into();
        let l = l.min(p.index.value(&x));
        entered |= l <= 0.0;
        out.xs.push(x);
        out.l.push(l);
    }
    out
}
