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
//! π0 or zero torque), at three resolutions each (100, 50 and 25 ms segments by default,
//! coarse to fine), seeded with bang-bang plans: [`crate::control::plan_search`]. The
//! success goal's cost ranks the rollouts that entered and then fell by the strikes they
//! completed under π0 and the time they survived, so the search can climb from an entry
//! toward a confirmed one. It stops at the first witness, and a larger budget only
//! continues the same sequence of plans. It is deterministic for a seed; failing to
//! find a witness proves nothing (the search is incomplete).

use rayon::prelude::*;
use serde::Serialize;

use super::success::{EntryPhase, SuccessSpec, evaluate_state};
use crate::control::plan_search::search_plans;
pub use crate::control::shooting::Parameterisation;
use crate::control::shooting::{PlanController, RunningMin, Start, WalkEnd, success_rank};
use crate::control::{Controller, IoGains, IoLin, Observation};
use crate::gait::LibraryError;
use crate::reach::{TargetFamily, TargetIndex};
use crate::walker::{Params, SimConfig};

/// What a witness must show.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "goal")]
pub enum Goal {
    /// Enter `L(β)` within `horizon` seconds before a fall.
    Reach {
        /// Horizon `T` within which `L(β)` must be entered (s).
        horizon: f64,
    },
    /// The evaluation's success definition.
    Success(SuccessSpec),
}

/// Settings of the search: the multi-resolution cross-entropy search of
/// [`crate::control::plan_search`] (its `segment_s` is the finest segment).
pub use crate::control::plan_search::{
    PlanSearchConfig as SearchConfig, PlanSearchConfigError as SearchConfigError,
};

/// The system a search runs on.
#[derive(Clone, Debug)]
pub struct Problem<'a> {
    /// Physical parameters of the walker.
    pub params: Params,
    /// Simulator settings.
    pub cfg: SimConfig,
    /// Target family the goal's `L(β)` is taken from.
    pub family: &'a TargetFamily,
    /// Gains of π0 (the residual parameterisation's base).
    pub gains: IoGains,
    /// Gait β of the target (rad).
    pub beta: f64,
    /// What a witness must show.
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
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Witness {
    /// Whether the trajectory meets the goal.
    pub found: bool,
    /// Reach: first time in `L` (s). Success: the entry time.
    pub time: Option<f64>,
    /// Reach: `min l` along the best trajectory (≤ 0 when found; an upper bound on
    /// `V(T, x)` either way). Success: a ranking cost (< 0 when found).
    pub cost: f64,
    /// How `sequence` maps to torque (open loop or residual on π0).
    pub parameterisation: Parameterisation,
    /// The segment length of `sequence` (s): the search's levels differ in it.
    pub segment_s: f64,
    /// The segment values (`u_k` or `v_k`), one per `segment_s`.
    pub sequence: Vec<f64>,
    /// Rollouts spent: up to and including the witness, else the whole budget. The
    /// search is anytime, so the witness is found by every budget of at least this many.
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
            let end = match out.phase {
                EntryPhase::Success => WalkEnd::Walked,
                EntryPhase::FellAfterEntry => WalkEnd::FellAfterEntry {
                    confirmed: out.confirmed,
                    survived_s: out.entry.map_or(0.0, |e| (out.sim_time - e.0).max(0.0)),
                },
                EntryPhase::NoEntry | EntryPhase::FellBeforeEntry => WalkEnd::Missed {
                    min_l: probe.l.best,
                },
            };
            let cost = success_rank(end, spec.confirm_strikes);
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

/// Searches for a witness from `x0`; deterministic for `seed`, anytime in the budget (see
/// [`crate::control::plan_search`]).
pub fn search(p: &Problem<'_>, cfg: &SearchConfig, x0: &[f64; 4], seed: u64) -> Witness {
    let cfg = SearchConfig {
        span_s: match p.goal {
            Goal::Reach { horizon } => horizon.min(cfg.span_s),
            Goal::Success(_) => cfg.span_s,
        },
        ..*cfg
    };
    let found = |c: f64| match p.goal {
        Goal::Reach { .. } => c <= 0.0,
        Goal::Success(_) => c < 0.0,
    };
    let r = search_plans(
        &cfg,
        p.params.torque_limit_nm,
        seed,
        found,
        |par, seg, seq| rollout_cost(p, par, seq, seg, x0).0,
    );
    // The time is that of the best plan's rollout (run once more: the search keeps costs).
    let time = if r.cost.is_finite() {
        rollout_cost(p, r.parameterisation, &r.sequence, r.segment_s, x0).1
    } else {
        None
    };
    Witness {
        found: r.found,
        time,
        cost: r.cost,
        parameterisation: r.parameterisation,
        segment_s: r.segment_s,
        sequence: r.sequence,
        rollouts: r.rollouts,
    }
}

/// A [`Witness`] as a file row: JSON has no infinity, so an infinite cost (no rollout
/// scored) is `null`.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct WitnessRow {
    /// Whether the trajectory meets the goal.
    pub found: bool,
    /// Reach: first time in `L` (s). Success: the entry time (s).
    pub time: Option<f64>,
    /// The witness's cost; `None` when it is infinite (no rollout scored).
    pub cost: Option<f64>,
    /// How `sequence` maps to torque.
    pub parameterisation: Parameterisation,
    /// The segment length of `sequence` (s).
    pub segment_s: f64,
    /// The segment values, one per `segment_s`.
    pub sequence: Vec<f64>,
    /// Rollouts spent (see [`Witness::rollouts`]).
    pub rollouts: usize,
}

impl From<&Witness> for WitnessRow {
    fn from(w: &Witness) -> Self {
        Self {
            found: w.found,
            time: w.time,
            cost: w.cost.is_finite().then_some(w.cost),
            parameterisation: w.parameterisation,
            segment_s: w.segment_s,
            sequence: w.sequence.clone(),
            rollouts: w.rollouts,
        }
    }
}

impl From<WitnessRow> for Witness {
    fn from(r: WitnessRow) -> Self {
        Self {
            found: r.found,
            time: r.time,
            cost: r.cost.unwrap_or(f64::INFINITY),
            parameterisation: r.parameterisation,
            segment_s: r.segment_s,
            sequence: r.sequence,
            rollouts: r.rollouts,
        }
    }
}

/// The seed of state `i` of a batch: independent of the thread that runs it.
pub fn state_seed(seed: u64, i: usize) -> u64 {
    let mut z = seed ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Searches every state in parallel (rayon). `known[i]`, where given, is state `i`'s
/// witness from an earlier run of the same search (a checkpoint): kept, not searched
/// again. `on_done(i, w)` is called once per state searched here. The result is the same
/// for a seed whatever the thread count, and whether or not a checkpoint was used.
pub fn search_all(
    p: &Problem<'_>,
    cfg: &SearchConfig,
    states: &[[f64; 4]],
    seed: u64,
    known: &[Option<Witness>],
    on_done: impl Fn(usize, &Witness) + Sync,
) -> Vec<Witness> {
    states
        .par_iter()
        .enumerate()
        .map(|(i, x)| match known.get(i).cloned().flatten() {
            Some(w) => w,
            None => {
                let w = search(p, cfg, x, state_seed(seed, i));
                on_done(i, &w);
                w
            }
        })
        .collect()
}

/// One row of a budget-convergence table: what a search with this budget witnesses.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ConvergenceRow {
    /// Rollout budget per state.
    pub budget: usize,
    /// States with a witness found within the budget.
    pub witnessed: usize,
    /// States searched.
    pub n: usize,
    /// `witnessed / n`.
    pub share: f64,
    /// Wilson 95 % interval of the share.
    pub wilson95: [f64; 2],
    /// Rollouts a run at this budget spends (the search is anytime: each state's
    /// `min(rollouts, budget)`).
    pub rollouts: usize,
    /// Wall time of a run at this budget, estimated as the measured run's wall time times
    /// its share of the rollouts (s).
    pub wall_s_est: f64,
}

/// The witnessed share at each budget (ascending), read off one anytime search run at a
/// budget of at least the largest: a state counts at budget `b` when its witness was found
/// within `b` rollouts. `wall_s` is the measured run's search time.
pub fn convergence(witnesses: &[Witness], budgets: &[usize], wall_s: f64) -> Vec<ConvergenceRow> {
    let total: usize = witnesses.iter().map(|w| w.rollouts).sum();
    budgets
        .iter()
        .map(|&b| {
            let witnessed = witnesses
                .iter()
                .filter(|w| w.found && w.rollouts <= b)
                .count();
            let rollouts: usize = witnesses.iter().map(|w| w.rollouts.min(b)).sum();
            let n = witnesses.len();
            ConvergenceRow {
                budget: b,
                witnessed,
                n,
                share: if n == 0 {
                    0.0
                } else {
                    witnessed as f64 / n as f64
                },
                wilson95: crate::control::calibration::wilson(
                    witnessed,
                    n,
                    crate::control::calibration::Z_95,
                ),
                rollouts,
                wall_s_est: if total == 0 {
                    0.0
                } else {
                    wall_s * rollouts as f64 / total as f64
                },
            }
        })
        .collect()
}

/// One audited state: the witness search beside the value function's verdict.
#[derive(Clone, Debug, Serialize)]
pub struct AuditedState {
    /// The audited state `(q1, q2, dq1, dq2)` (rad, rad/s).
    pub x: [f64; 4],
    /// A trajectory meeting the goal was found.
    pub witness: bool,
    /// First time in `L` along the witness (s), when one was found.
    pub witness_time: Option<f64>,
    /// Best cost found (reach: `min l`, an upper bound on `V(T, x)`).
    pub witness_cost: f64,
    /// Rollouts the search spent.
    pub rollouts: usize,
    /// How `plan` maps to torque.
    pub parameterisation: Parameterisation,
    /// The plan's segment length (s); absent in files older than the multi-resolution
    /// search, whose plans all have the file's `search.segment_s`.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub segment_s: Option<f64>,
    /// The witness's plan (segment values, one per `segment_s`, in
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
    /// States audited.
    pub n: usize,
    /// States with a witness.
    pub witnessed: usize,
    /// States the value function calls inside (`V(T) ≤ 0`).
    pub value_inside: usize,
    /// Witnessed but called outside (`V(T) > 0`): certain under-estimates.
    pub under_estimates: usize,
    /// Called inside without a witness (not proof of an error: the search is incomplete).
    pub unconfirmed_inside: usize,
    /// States the value function calls inside at level δ (`V(T) ≤ δ`).
    pub value_inside_delta: usize,
    /// Witnessed but outside at level δ (`V(T) > δ`).
    pub under_estimates_delta: usize,
    /// Inside at level δ without a witness.
    pub unconfirmed_inside_delta: usize,
    /// States where the checked controller entered `L` within `T`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controller_reached: Option<usize>,
    /// Of the witnessed states the value calls inside, those the controller reached.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controller_reached_of_confirmed_inside: Option<[usize; 2]>,
}

impl AuditSummary {
    /// The counts over `states`.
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
        let (c, t) = rollout_cost(&p, w.parameterisation, &w.sequence, w.segment_s, &x);
        assert!(c <= 0.0 && t == w.time);
        // Deterministic for a seed.
        let w2 = search(&p, &cfg, &x, 3);
        assert_eq!(w2.sequence, w.sequence);
    }

    #[test]
    fn the_convergence_table_reads_every_budget_off_one_run() {
        let w = |found: bool, rollouts: usize| Witness {
            found,
            time: None,
            cost: if found { -1.0 } else { 1.0 },
            parameterisation: Parameterisation::OpenLoop,
            segment_s: 0.025,
            sequence: vec![],
            rollouts,
        };
        // Found within 10, 500 and 3000 rollouts; two misses after the whole 4000.
        let ws = [
            w(true, 10),
            w(true, 500),
            w(true, 3000),
            w(false, 4000),
            w(false, 4000),
        ];
        let t = convergence(&ws, &[100, 1000, 4000], 12.0);
        assert_eq!(t.iter().map(|r| r.witnessed).collect::<Vec<_>>(), [1, 2, 3]);
        assert_eq!(t[0].rollouts, 10 + 4 * 100);
        assert_eq!(t[2].rollouts, 10 + 500 + 3000 + 8000);
        assert!((t[2].wall_s_est - 12.0).abs() < 1e-12);
        assert!((t[1].share - 0.4).abs() < 1e-12);
        assert!(t[1].wilson95[0] < 0.4 && t[1].wilson95[1] > 0.4);
        // A row survives a file (no infinity in JSON).
        let inf = Witness {
            cost: f64::INFINITY,
            ..w(false, 7)
        };
        let row: WitnessRow =
            serde_json::from_str(&serde_json::to_string(&WitnessRow::from(&inf)).unwrap()).unwrap();
        assert_eq!(Witness::from(row), inf);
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
