//! Torque plans run through the simulator: the piece shared by the witness search
//! (`eval::witness`) and OSP's shooting law.
//!
//! A plan is a piecewise-constant sequence, either open-loop torques `u_k` or residuals on
//! π0 (`u = clamp(π0(x) + v_k)`); both keep `|u| ≤ u_max`. [`reach_run`] flows a
//! controller from a state and watches for the target `L(β)`, with the exact `l` (its
//! [`TargetIndex`]) evaluated only where the 1-Lipschitz bound says it could matter.

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::{Controller, IoLin, Observation, advance, command, step_hold};
use crate::reach::TargetIndex;
use crate::walker::{Params, Sim, SimConfig, State};

/// How a plan's segment values become torques.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Parameterisation {
    /// `u(t) = u_k` on segment `k`.
    OpenLoop,
    /// `u(t) = clamp(π0(x(t)) + v_k)` on segment `k`.
    Pi0Residual,
}

/// A plan as a controller: segment `k` covers `[t0 + k s, t0 + (k + 1) s)`; past the end
/// the last value holds (open loop) or the residual is zero (π0 alone).
#[derive(Clone, Copy, Debug)]
pub struct PlanController<'a> {
    /// How `seq` maps to torque.
    pub par: Parameterisation,
    /// Segment values: torques `u_k` (N m) or residuals `v_k` on π0 (N m).
    pub seq: &'a [f64],
    /// Segment length (s).
    pub segment_s: f64,
    /// Absolute start time of segment 0 (s).
    pub t0: f64,
    /// Torque bound: the output is clamped to `[-u_max, u_max]` (N m).
    pub u_max: f64,
    /// π0 of the gait (the residual parameterisation's base).
    pub pi0: &'a IoLin,
}

impl PlanController<'_> {
    /// The torque at `obs` (its absolute time and state).
    pub fn torque(&self, obs: &Observation) -> f64 {
        let k = ((obs.t - self.t0) / self.segment_s).max(0.0) as usize;
        let u = match self.par {
            Parameterisation::OpenLoop => {
                self.seq.get(k).or(self.seq.last()).copied().unwrap_or(0.0)
            }
            Parameterisation::Pi0Residual => {
                super::pi0_torque(self.pi0, obs) + self.seq.get(k).copied().unwrap_or(0.0)
            }
        };
        u.clamp(-self.u_max, self.u_max)
    }
}

impl Controller for PlanController<'_> {
    fn control(&mut self, obs: &Observation) -> f64 {
        self.torque(obs)
    }
    fn name(&self) -> &'static str {
        "plan"
    }
}

/// The running minimum of `l` along a path, exact, with evaluations skipped where the
/// 1-Lipschitz bound (in the weighted norm) proves `l` cannot reach the minimum.
pub struct RunningMin<'a> {
    index: &'a TargetIndex,
    weights: [f64; 4],
    /// `min l` so far.
    pub best: f64,
    /// A lower bound on `l` at `last`.
    bound: f64,
    last: [f64; 4],
}

impl<'a> RunningMin<'a> {
    /// Starts the minimum at `l(x0)`, with the target's weights `W`.
    pub fn new(index: &'a TargetIndex, weights: [f64; 4], x0: &[f64; 4]) -> Self {
        let l = index.value(x0);
        Self {
            index,
            weights,
            best: l,
            bound: l,
            last: *x0,
        }
    }

    /// The path moved continuously to `x`; returns `l(x)` when it was evaluated.
    pub fn flow_to(&mut self, x: &[f64; 4]) -> Option<f64> {
        let d = (0..4)
            .map(|r| (self.weights[r] * (x[r] - self.last[r])).powi(2))
            .sum::<f64>()
            .sqrt();
        self.bound -= d;
        self.last = *x;
        (self.bound < self.best).then(|| self.eval(x))
    }

    /// The path jumped to `x` (an impact): evaluated.
    pub fn jump_to(&mut self, x: &[f64; 4]) -> f64 {
        self.last = *x;
        self.eval(x)
    }

    fn eval(&mut self, x: &[f64; 4]) -> f64 {
        // Exact below `best`; above it, a lower bound (the index's box distance).
        let l = self.index.value_capped(x, self.best);
        self.bound = l;
        self.best = self.best.min(l);
        l
    }
}

/// Where a run starts: the simulator, the state, the clock and the time into the step.
#[derive(Clone, Copy, Debug)]
pub struct Start<'a> {
    /// Physical parameters of the walker.
    pub params: &'a Params,
    /// Simulator settings.
    pub cfg: &'a SimConfig,
    /// State `(q1, q2, dq1, dq2)` at the start (rad, rad/s).
    pub x: [f64; 4],
    /// Absolute time at the start (s).
    pub t: f64,
    /// Time since the last foot strike at the start (s).
    pub t_in_step: f64,
}

impl Start<'_> {
    /// The simulator at the start.
    fn sim(&self) -> Sim {
        let mut sim = Sim::new(*self.params, *self.cfg, State::from(self.x));
        sim.t = self.t;
        sim.t_in_step = self.t_in_step;
        sim
    }
}

/// One hold instant of a run, as its controller saw it: the clock, the time into the step
/// and the state. A run from such an instant, under the same plan, repeats the rest of the
/// run that passed it bit for bit (the simulator is deterministic in these).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HoldInstant {
    /// Absolute time (s).
    pub t: f64,
    /// Time since the last foot strike (s).
    pub t_in_step: f64,
    /// State `(q1, q2, dq1, dq2)` (rad, rad/s).
    pub x: [f64; 4],
}

impl HoldInstant {
    /// Whether `t`, `t_in_step` and `x` are these, bit for bit.
    pub fn is(&self, t: f64, t_in_step: f64, x: &[f64; 4]) -> bool {
        self.t.to_bits() == t.to_bits()
            && self.t_in_step.to_bits() == t_in_step.to_bits()
            && self
                .x
                .iter()
                .zip(x)
                .all(|(a, b)| a.to_bits() == b.to_bits())
    }
}

/// What [`reach_run_traced`] records: every hold instant in order, and the absolute time
/// of the first entry into `L`.
#[derive(Clone, Debug, Default)]
pub struct RunTrace {
    /// Every hold instant of the run, in order.
    pub holds: Vec<HoldInstant>,
    /// Absolute time of the first entry into `L` (s), if any.
    pub entry_t: Option<f64>,
}

/// Runs `ctrl` from `start` for at most `horizon` seconds and watches for `L`: returns
/// `(min l, first time in L after the start)`, checking every hold instant and both sides
/// of every foot strike before a fall. `min l` is `+∞` for a state that starts fallen.
pub fn reach_run(
    start: Start<'_>,
    index: &TargetIndex,
    weights: [f64; 4],
    ctrl: &mut dyn Controller,
    horizon: f64,
) -> (f64, Option<f64>) {
    reach_run_traced(start, index, weights, ctrl, horizon, None)
}

/// [`reach_run`], recording its hold instants and entry time into `trace` when given
/// (cleared first).
///
/// The entry found from a later hold instant of the same run, under the same plan, is the
/// same one: `l` is skipped (by [`RunningMin`]) only where it is provably positive, so the
/// first checked instant with `l ≤ 0` does not depend on where the run started.
pub fn reach_run_traced(
    start: Start<'_>,
    index: &TargetIndex,
    weights: [f64; 4],
    ctrl: &mut dyn Controller,
    horizon: f64,
    mut trace: Option<&mut RunTrace>,
) -> (f64, Option<f64>) {
    if let Some(tr) = trace.as_deref_mut() {
        tr.holds.clear();
        tr.entry_t = None;
    }
    let mut sim = start.sim();
    if sim.fall.is_some() {
        return (f64::INFINITY, None);
    }
    let mut l = RunningMin::new(index, weights, &start.x);
    // The entry at absolute time `t`: recorded, and returned relative to the start.
    fn entered(trace: &mut Option<&mut RunTrace>, t: f64, t0: f64) -> Option<f64> {
        if let Some(tr) = trace.as_deref_mut() {
            tr.entry_t = Some(t);
        }
        Some(t - t0)
    }
    if l.best <= 0.0 {
        return (l.best, entered(&mut trace, start.t, start.t));
    }
    let hold = start.cfg.hold_s;
    let t_end = start.t + horizon;
    while sim.fall.is_none() && sim.t < t_end - 1e-12 {
        if let Some(tr) = trace.as_deref_mut() {
            tr.holds.push(HoldInstant {
                t: sim.t,
                t_in_step: sim.t_in_step,
                x: sim.x.into(),
            });
        }
        let u = command(&sim, ctrl);
        let dt = hold.min(t_end - sim.t);
        for strike in advance(&mut sim, u, dt) {
            strike.notify(ctrl);
            let ev = &strike.event;
            // The path reaches the pre-impact state continuously, then jumps.
            for v in [l.flow_to(&ev.pre), Some(l.jump_to(&ev.post))] {
                if v.is_some_and(|v| v <= 0.0) {
                    return (l.best, entered(&mut trace, ev.t, start.t));
                }
            }
        }
        if sim.fall.is_some() {
            break;
        }
        if l.flow_to(&sim.x.into()).is_some_and(|v| v <= 0.0) {
            return (l.best, entered(&mut trace, sim.t, start.t));
        }
    }
    (l.best, None)
}

/// A plan until the state is in `L`, then π0: the hand-over a walk check runs.
struct PlanThenPi0<'a> {
    plan: PlanController<'a>,
    index: &'a TargetIndex,
    /// Foot strikes since the state entered `L` (`None`: not yet in it).
    after_entry: Option<usize>,
}

impl PlanThenPi0<'_> {
    fn note(&mut self, x: &[f64; 4]) {
        if self.after_entry.is_none() && self.index.value_capped(x, 0.0) <= 0.0 {
            self.after_entry = Some(0);
        }
    }
}

impl Controller for PlanThenPi0<'_> {
    fn control(&mut self, obs: &Observation) -> f64 {
        self.note(&obs.x.into());
        match self.after_entry {
            Some(_) => super::pi0_torque(self.plan.pi0, obs),
            None => self.plan.torque(obs),
        }
    }
    fn on_impact(&mut self, post: &State, _step: usize) {
        if let Some(n) = self.after_entry.as_mut() {
            *n += 1;
        } else {
            self.note(&(*post).into());
        }
    }
    fn name(&self) -> &'static str {
        "plan-then-pi0"
    }
}

/// Whether `plan`, run from `start`, enters `L` within `horizon` and π0 (the plan's) then
/// walks on from the entry: `strikes` foot strikes without a fall, each within
/// `step_limit_s`. Entry is checked at every hold instant and post-impact state.
pub fn plan_walks(
    start: Start<'_>,
    index: &TargetIndex,
    plan: PlanController<'_>,
    horizon: f64,
    strikes: usize,
    step_limit_s: f64,
) -> bool {
    let mut sim = start.sim();
    let mut ctrl = PlanThenPi0 {
        plan,
        index,
        after_entry: None,
    };
    let hold = start.cfg.hold_s;
    let mut deadline = start.t + horizon + hold;
    let mut last_strike = None;
    while sim.fall.is_none() {
        let u = command(&sim, &mut ctrl);
        for strike in advance(&mut sim, u, hold) {
            strike.notify(&mut ctrl);
        }
        if sim.fall.is_some() {
            return false;
        }
        match ctrl.after_entry {
            Some(n) if n >= strikes => return true,
            Some(n) if last_strike != Some(n) => {
                // Entered, or a strike since: the next one is due within a step.
                last_strike = Some(n);
                deadline = sim.t + step_limit_s;
            }
            _ => {}
        }
        if sim.t > deadline {
            return false;
        }
    }
    false
}

/// How a rollout toward the success goal ended, for [`success_rank`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum WalkEnd {
    /// Entered `L`, then π0 completed the confirmation strikes.
    Walked,
    /// Entered `L`, then π0 fell after `confirmed` strikes and `survived_s` seconds.
    FellAfterEntry {
        /// Strikes π0 completed after the entry.
        confirmed: usize,
        /// Time from the entry to the fall (s).
        survived_s: f64,
    },
    /// Never entered `L` in the entry window; `min_l` is the closest approach.
    Missed {
        /// `min l` along the entry window.
        min_l: f64,
    },
}

/// The success goal's ranking cost, shared by the witness search (`eval::witness`) and
/// OSP's rescue: `-1` for a success; within `(0, 1e-3]` for an entry that π0 then lost,
/// smaller the more of the `confirm_strikes` it completed and the longer it survived;
/// `2e-3 + max(min l, 0)` for no entry. The ranks let a search climb from an entry toward
/// a confirmed one.
pub fn success_rank(end: WalkEnd, confirm_strikes: usize) -> f64 {
    match end {
        WalkEnd::Walked => -1.0,
        WalkEnd::FellAfterEntry {
            confirmed,
            survived_s,
        } => {
            let progress =
                (confirmed as f64 + 1.0 - (-survived_s).exp()) / (confirm_strikes as f64 + 1.0);
            1e-3 * (1.0 - progress).max(1e-6)
        }
        WalkEnd::Missed { min_l } => 2e-3 + min_l.max(0.0),
    }
}

/// What a rescue plan must do from where it starts (OSP's rescue, [`walk_cost`]): enter `L`
/// within `span_s` and before `entry_strikes` more foot strikes are past (the
/// post-impact state of the last of them still counts), then, from the entry, π0 of the
/// gait walks `confirm_strikes` more strikes without a fall. From a fresh step with 2 and
/// 3 strikes this is the evaluation's success definition (`eval::SuccessSpec`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WalkGoal {
    /// Latest entry after the start (s).
    pub span_s: f64,
    /// Foot strikes after the start by which `L` must be entered.
    pub entry_strikes: usize,
    /// Strikes π0 must then complete without a fall.
    pub confirm_strikes: usize,
}

/// The cost of `plan` run from `start` toward `goal`, ranked by [`success_rank`]. Entry is checked as the evaluation checks it: at every hold instant
/// (before the entry window's last strike) and at the post-impact states of the strikes in
/// the window. `holds`, when given, receives the hold instants up to the entry: a
/// controller that follows the plan meets exactly these, bit for bit.
pub fn walk_cost(
    start: Start<'_>,
    index: &TargetIndex,
    weights: [f64; 4],
    mut plan: PlanController<'_>,
    goal: &WalkGoal,
    mut holds: Option<&mut Vec<HoldInstant>>,
) -> f64 {
    if let Some(h) = holds.as_deref_mut() {
        h.clear();
    }
    let mut sim = start.sim();
    if sim.fall.is_some() {
        return f64::INFINITY;
    }
    let mut l = RunningMin::new(index, weights, &start.x);
    let mut entered = (l.best <= 0.0).then_some(sim.t);
    let t_end = start.t + goal.span_s;
    let hold = start.cfg.hold_s;
    let missed =
        |l: &RunningMin<'_>| success_rank(WalkEnd::Missed { min_l: l.best }, goal.confirm_strikes);
    while entered.is_none() {
        if sim.steps >= goal.entry_strikes || sim.t >= t_end - 1e-12 {
            return missed(&l);
        }
        if let Some(h) = holds.as_deref_mut() {
            h.push(HoldInstant {
                t: sim.t,
                t_in_step: sim.t_in_step,
                x: sim.x.into(),
            });
        }
        let u = command(&sim, &mut plan);
        for strike in advance(&mut sim, u, hold) {
            strike.notify(&mut plan);
            l.flow_to(&strike.event.pre);
            let post = l.jump_to(&strike.event.post);
            if entered.is_none() && strike.step <= goal.entry_strikes && post <= 0.0 {
                entered = Some(strike.event.t);
            }
        }
        if sim.fall.is_some() {
            if entered.is_none() {
                return missed(&l);
            }
            break;
        }
        if entered.is_none()
            && sim.steps < goal.entry_strikes
            && l.flow_to(&sim.x.into()).is_some_and(|v| v <= 0.0)
        {
            entered = Some(sim.t);
        }
    }
    let entry_t = entered.unwrap_or(sim.t);
    let mut pi0 = *plan.pi0;
    let from = sim.steps;
    let target = from + goal.confirm_strikes;
    while sim.fall.is_none() && sim.steps < target {
        step_hold(&mut sim, &mut pi0);
    }
    let end = if sim.fall.is_none() {
        WalkEnd::Walked
    } else {
        WalkEnd::FellAfterEntry {
            confirmed: sim.steps.saturating_sub(from),
            survived_s: (sim.t - entry_t).max(0.0),
        }
    };
    success_rank(end, goal.confirm_strikes)
}

/// The plans every search tries first, in this order: π0 itself (a zero residual), then the
/// constant torques 0, `-u_max` and `u_max` held open-loop; `dims` segments each.
pub fn seed_plans(dims: usize, u_max: f64) -> [(Parameterisation, Vec<f64>); 4] {
    [
        (Parameterisation::Pi0Residual, vec![0.0; dims]),
        (Parameterisation::OpenLoop, vec![0.0; dims]),
        (Parameterisation::OpenLoop, vec![-u_max; dims]),
        (Parameterisation::OpenLoop, vec![u_max; dims]),
    ]
}

/// A standard normal draw (Box–Muller), for the searches' plan perturbations.
pub fn gaussian(rng: &mut impl Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}
