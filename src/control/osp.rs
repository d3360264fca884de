//! The one-step predictive (OSP) controller: at each control instant, find the time to
//! reach `t_i` of the current state by bisection, predict the state one control period
//! ahead for each torque of a sampled control set with the simulator's own integrator
//! (impacts included), and apply the torque whose prediction has the smallest
//! `V(t_i, x̂; β)`. Inside the target set (`l ≤ 0`) π0 takes over.
//!
//! Conventions:
//! - Time to reach: smallest `t ∈ [0, T]` with `V(t, x; β) ≤ 0`, found by bisection to
//!   `ttr_tol_s` (default 0.1 ms; 13 evaluations for T = 0.5 s). If `V(T, x; β) > 0` the
//!   state is outside the BRT and `t_i = T` (the paper's choice: still descend the value).
//! - Ties (values within 1e-9) go to the torque closest to π0's, so that a flat value
//!   function degrades to the baseline rather than to a bang-bang extreme.
//! - A candidate whose prediction falls scores +∞; if all fall, π0's torque is used.

use std::sync::Arc;

use serde::Serialize;

use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;

use super::shooting::{
    self, Parameterisation, PlanController, RunTrace, Start, gaussian, reach_run_traced, seed_plans,
};
use super::{Controller, IoGains, IoLin, Observation};
use crate::gait::Library;
use crate::reach::{TargetFamily, TargetIndex, ValueFunction, ValueQuery};
use crate::walker::{Params, SimConfig, State, flow_from};

/// A value function shared between controllers, the app and threads.
pub type SharedValue = Arc<dyn ValueFunction + Send + Sync>;

/// Settings of the OSP controller.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct OspConfig {
    /// Control period (s): the torque is chosen every period and held in between.
    pub period_s: f64,
    /// Number of evenly spaced torques in `[-u_max, u_max]`, endpoints included.
    pub n_controls: usize,
    /// Bisection tolerance of the time to reach (s).
    pub ttr_tol_s: f64,
    /// Lookahead segments after the first period (0: the paper's one-step rule). Each
    /// candidate torque is followed by every sequence of `lookahead` segments of
    /// `lookahead_segment_s`, each holding one of `{-u_max, 0, u_max}`; a candidate scores
    /// the best `V(t_i - τ, x̂(τ); β)` over its sequences (the dynamic-programming
    /// principle: a state in the tube of `t_i` has a control whose state at `τ` lies in
    /// the tube of `t_i - τ`).
    #[serde(default)]
    pub lookahead: usize,
    /// Length of one lookahead segment (s).
    #[serde(default = "default_lookahead_segment_s")]
    pub lookahead_segment_s: f64,
    /// The shooting law (0: off): plans tried per replanning when the current plan no
    /// longer enters the target. A plan is a π0 residual (or open-loop torques) per
    /// `shooting_segment_s`, run through the simulator for the horizon `T`; once one
    /// enters `L(β)` it is followed (the prediction is exact, the simulator being the
    /// model) and re-checked every `shooting_period_s`. While none enters, the one-step
    /// (or lookahead) rule on `V` acts.
    #[serde(default)]
    pub shooting: usize,
    /// Plans tried when there is no plan to start from.
    #[serde(default = "default_shooting_first")]
    pub shooting_first: usize,
    /// Plans tried at a replanning after a search that found none entering (its best
    /// plan is the start).
    #[serde(default = "default_shooting_retry")]
    pub shooting_retry: usize,
    /// Replanning period of the shooting law (s).
    #[serde(default = "default_shooting_period_s")]
    pub shooting_period_s: f64,
    /// Segment length of a shooting plan (s).
    #[serde(default = "default_shooting_segment_s")]
    pub shooting_segment_s: f64,
    /// The shooting law searches only where `V(T, x; β)` is at most this (the value's
    /// claim that a plan exists); elsewhere the one-step rule descends the value. A plan
    /// that enters is followed wherever it goes.
    #[serde(default)]
    pub shooting_below: f64,
    /// Plans the shooting law's search tries per control call at most (0: a search runs
    /// to its end in the call that starts it). A search cut short goes on at the next
    /// calls, from the state then, while the one-step rule acts; the app sets this so
    /// that no single hold costs more than a few plans.
    #[serde(default)]
    pub shooting_per_call: usize,
}

fn default_lookahead_segment_s() -> f64 {
    0.02
}

/// 512: from 100 uniform test-domain states the shipped value calls inside (β = 0.13,
/// eight seeds, `gaitreach audit --inside-only --check-controller osp
/// --osp-shooting-first N`), OSP reached L within T from 88.0 % of the 718 the witness
/// search confirms at 128, 95.1 % at 512 and 97.4 % at 2048; 512 costs about what 128
/// did there (a found plan ends the search, a failed one repeats every replanning),
/// 2048 two to four times more.
fn default_shooting_first() -> usize {
    512
}

/// 128: after a failed search, the next (20 ms later, from the best plan so far) needs
/// fewer tries; see `default_shooting_first` for the draws that measured it.
fn default_shooting_retry() -> usize {
    128
}

fn default_shooting_period_s() -> f64 {
    0.02
}

fn default_shooting_segment_s() -> f64 {
    0.025
}

impl Default for OspConfig {
    fn default() -> Self {
        Self {
            period_s: crate::paper::OSP_PERIOD_S,
            n_controls: 17,
            ttr_tol_s: 1e-4,
            lookahead: 0,
            lookahead_segment_s: default_lookahead_segment_s(),
            shooting: 4,
            shooting_first: default_shooting_first(),
            shooting_retry: default_shooting_retry(),
            shooting_period_s: default_shooting_period_s(),
            shooting_segment_s: default_shooting_segment_s(),
            shooting_below: 0.0,
            shooting_per_call: 0,
        }
    }
}

impl OspConfig {
    /// The default law for a live view: the same, with the plan search spread over
    /// control calls (8 plans a call), so that no frame waits for a whole search.
    pub fn interactive() -> Self {
        Self {
            shooting_per_call: 8,
            ..Self::default()
        }
    }

    /// The paper's one-step rule alone (no lookahead, no shooting).
    pub fn paper() -> Self {
        Self {
            shooting: 0,
            ..Self::default()
        }
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<(), OspConfigError> {
        let within = |v: f64, lo: f64, hi: f64| v.is_finite() && v > lo && v <= hi;
        if !within(self.period_s, 0.0, 0.05) {
            return Err(OspConfigError::Period(self.period_s));
        }
        if !(2..=1001).contains(&self.n_controls) {
            return Err(OspConfigError::Torques(self.n_controls));
        }
        if self.lookahead > 4 {
            return Err(OspConfigError::Lookahead(self.lookahead));
        }
        if self.lookahead > 0 && !within(self.lookahead_segment_s, 0.0, 0.2) {
            return Err(OspConfigError::LookaheadSegment(self.lookahead_segment_s));
        }
        let most = self
            .shooting
            .max(self.shooting_first)
            .max(self.shooting_retry);
        if most > 10_000 {
            return Err(OspConfigError::ShootingPlans(most));
        }
        if self.shooting > 0
            && !(within(self.shooting_period_s, 0.0, 0.5)
                && within(self.shooting_segment_s, 1e-3 - 1e-12, 0.5))
        {
            return Err(OspConfigError::Shooting(
                self.shooting_period_s,
                self.shooting_segment_s,
            ));
        }
        Ok(())
    }
}

/// A setting of [`OspConfig`] out of range.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum OspConfigError {
    #[error("the OSP period must lie in (0, 0.05] s, got {0}")]
    Period(f64),
    #[error("OSP needs 2 to 1001 torques, got {0}")]
    Torques(usize),
    #[error("a lookahead of {0} segments means 3^{0} sequences per torque; use 0 to 4")]
    Lookahead(usize),
    #[error("lookahead segments must last (0, 0.2] s, got {0}")]
    LookaheadSegment(f64),
    #[error("the shooting law tries at most 10000 plans per replanning, got {0}")]
    ShootingPlans(usize),
    #[error(
        "the shooting period must lie in (0, 0.5] s and its segments in [0.001, 0.5] s, got {0} and {1}"
    )]
    Shooting(f64, f64),
}

/// What the controller decided at its last control instant.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct OspDecision {
    pub t: f64,
    pub beta: f64,
    /// `V(T, x; β)`.
    pub value_at_horizon: f64,
    /// Time to reach `t_i` (s).
    pub ttr: f64,
    /// `l(x; β)`.
    pub target_value: f64,
    /// Whether π0 was in charge (inside the target set, or no candidate survived).
    pub handed_to_pi0: bool,
    pub torque: f64,
    /// The minimised objective `V(t_i, x̂; β)`.
    pub objective: f64,
}

/// The evenly spaced control set.
pub fn control_set(u_max: f64, n: usize) -> Vec<f64> {
    let n = n.max(2);
    (0..n)
        .map(|k| -u_max + 2.0 * u_max * k as f64 / (n - 1) as f64)
        .collect()
}

/// The OSP step proper: the torque of `controls` minimising `V(t_i, x̂; β)`, ties to the
/// one nearest `u_tie`. Returns `(torque, objective)`; `None` if every prediction falls.
#[allow(clippy::too_many_arguments)]
pub fn osp_choose(
    vf: &dyn ValueFunction,
    params: &Params,
    sim: &SimConfig,
    x: &State,
    t_in_step: f64,
    beta: f64,
    ttr: f64,
    period_s: f64,
    controls: &[f64],
    u_tie: f64,
) -> Option<(f64, f64)> {
    let predicted = predict(params, sim, x, t_in_step, controls, period_s);
    if predicted.is_empty() {
        return None;
    }
    let queries: Vec<ValueQuery> = predicted
        .iter()
        .map(|(xp, _, _)| ValueQuery {
            t: ttr,
            x: (*xp).into(),
            beta,
        })
        .collect();
    let values = vf.values(&queries);
    pick(
        predicted.iter().map(|(_, _, k)| controls[*k]).zip(values),
        u_tie,
    )
}

/// Each control held `dt` from `(x, t_in_step)` with the simulator's flow: the survivors'
/// `(state, time into the step, control index)`, in control order.
fn predict(
    params: &Params,
    sim: &SimConfig,
    x: &State,
    t_in_step: f64,
    controls: &[f64],
    dt: f64,
) -> Vec<(State, f64, usize)> {
    // Every candidate starts from `x`: one evaluation of the dynamics there serves all
    // their first RK4 stages.
    let start = params.accel_at(x);
    controls
        .iter()
        .enumerate()
        .filter_map(|(k, &u)| {
            let (mut xp, mut tis) = (*x, t_in_step);
            flow_from(params, sim, &mut xp, &mut tis, u, dt, Some(&start))
                .fall
                .is_none()
                .then_some((xp, tis, k))
        })
        .collect()
}

/// The `(torque, objective)` of smallest objective (non-finite counts as `+∞`), ties within
/// 1e-9 to the torque nearest `u_tie`; `None` for no candidates.
fn pick(candidates: impl IntoIterator<Item = (f64, f64)>, u_tie: f64) -> Option<(f64, f64)> {
    let mut best: Option<(f64, f64)> = None;
    for (u, v) in candidates {
        let v = if v.is_finite() { v } else { f64::INFINITY };
        best = match best {
            None => Some((u, v)),
            Some((bu, bv)) => {
                if v < bv - 1e-9
                    || ((v - bv).abs() <= 1e-9 && (u - u_tie).abs() < (bu - u_tie).abs())
                {
                    Some((u, v))
                } else {
                    Some((bu, bv))
                }
            }
        };
    }
    best
}

/// The lookahead step: like [`osp_choose`], but each candidate's prediction is followed by
/// every sequence of `segments` lookahead segments (torques `{-u_max, 0, u_max}`, each
/// held `segment_s`); a candidate scores the smallest `V(max(t_i - τ, 0), x̂(τ); β)` over
/// the ends of its sequences. Returns `(torque, objective)`; `None` if every candidate
/// falls within its first period.
#[allow(clippy::too_many_arguments)]
pub fn lookahead_choose(
    vf: &dyn ValueFunction,
    params: &Params,
    sim: &SimConfig,
    x: &State,
    t_in_step: f64,
    beta: f64,
    ttr: f64,
    period_s: f64,
    controls: &[f64],
    segments: usize,
    segment_s: f64,
    u_tie: f64,
) -> Option<(f64, f64)> {
    let u_max = params.torque_limit_nm;
    let branch = [-u_max, 0.0, u_max];
    let tau = period_s + segments as f64 * segment_s;
    let t_leaf = (ttr - tau).max(0.0);
    // Breadth-first over the tree; `owner` is the candidate a node descends from.
    let mut level = predict(params, sim, x, t_in_step, controls, period_s);
    if level.is_empty() {
        return None;
    }
    let mut alive = vec![false; controls.len()];
    for (_, _, k) in &level {
        alive[*k] = true;
    }
    for _ in 0..segments {
        level = level
            .iter()
            .flat_map(|(xs, tis, k)| {
                predict(params, sim, xs, *tis, &branch, segment_s)
                    .into_iter()
                    .map(move |(xp, t, _)| (xp, t, *k))
            })
            .collect();
    }
    let queries: Vec<ValueQuery> = level
        .iter()
        .map(|(xs, _, _)| ValueQuery {
            t: t_leaf,
            x: (*xs).into(),
            beta,
        })
        .collect();
    let values = vf.values(&queries);
    let mut score = vec![f64::INFINITY; controls.len()];
    for ((_, _, k), v) in level.iter().zip(&values) {
        if v.is_finite() && *v < score[*k] {
            score[*k] = *v;
        }
    }
    let candidates = controls
        .iter()
        .zip(&score)
        .zip(&alive)
        .filter(|(_, alive)| **alive)
        .map(|((&u, &v), _)| (u, v));
    pick(candidates, u_tie)
}

/// OSP on one gait (which [`super::GaitSwitching`] may change between decisions).
#[derive(Clone)]
pub struct Osp {
    pub vf: SharedValue,
    pub targets: Arc<TargetFamily>,
    pub params: Params,
    pub sim: SimConfig,
    pub gains: IoGains,
    pub cfg: OspConfig,
    controls: Vec<f64>,
    beta: f64,
    pi0: IoLin,
    held: Option<(f64, f64)>, // (decision time, torque)
    pub last: OspDecision,
    /// `l(·; β)` of the current gait, indexed (the shooting law's rollouts).
    index: TargetIndex,
    plan: Option<ShotPlan>,
    /// A plan search cut short by `shooting_per_call`, to go on at the next call.
    search: Option<Search>,
    /// Last time the shooting law looked at the state (s).
    shot_checked: f64,
    rng: Pcg64Mcg,
    /// The last plan rollout's trace (reused between rollouts).
    scratch: RunTrace,
    /// `V(T, x; β)` that a caller computed at an instant (see [`Osp::note_value`]).
    noted: Option<NotedValue>,
    /// The plan search waits (see [`Osp::pause_search`]).
    search_paused: bool,
}

/// A value `V(T, x; β)` known at time `t`: the same query, bit for bit, is not computed
/// again.
#[derive(Clone, Copy, Debug)]
struct NotedValue {
    t: f64,
    x: [f64; 4],
    beta: f64,
    v: f64,
}

/// The best plan so far: `(cost, parameterisation, segments, start time, trace)`; the
/// trace only for a plan that enters.
type Best = Option<(f64, Parameterisation, Vec<f64>, f64, Option<Arc<PlanTrace>>)>;

/// The rollout of a plan that enters `L`: its hold instants, its entry time (absolute) and
/// the end of its horizon. A re-check of the plan from one of these hold instants would run
/// the same path to the same entry, so [`PlanTrace::recheck_cost`] answers it without the
/// simulation.
#[derive(Debug)]
struct PlanTrace {
    trace: RunTrace,
    t_end: f64,
}

impl PlanTrace {
    /// The cost `plan_cost` would return for the same plan from `obs`: `Some` when `obs` is
    /// one of the rollout's hold instants (bit for bit) before its entry, and that entry
    /// lies a hold and more before the rollout's horizon (so the re-check, with its later
    /// horizon, would take the same full holds up to it).
    fn recheck_cost(&self, obs: &Observation, hold: f64, horizon: f64) -> Option<f64> {
        let entry = self.trace.entry_t?;
        if entry + 1.5 * hold > self.t_end || obs.t > entry {
            return None;
        }
        let holds = &self.trace.holds;
        let h = holds.get(holds.partition_point(|h| h.t < obs.t))?;
        h.is(obs.t, obs.t_in_step, &obs.x.into())
            .then(|| -1.0 + (entry - obs.t) / horizon.max(1e-9))
    }
}

/// A plan search in progress: the best plan so far and the tries left.
#[derive(Clone, Debug)]
struct Search {
    best: Best,
    /// Next try (its index picks the kind of perturbation).
    next: usize,
    tries: usize,
    dims: usize,
}

/// The shooting law's current plan.
#[derive(Clone, Debug)]
struct ShotPlan {
    par: Parameterisation,
    seq: Vec<f64>,
    /// When the plan starts (absolute s).
    t0: f64,
    /// Whether its rollout enters `L` within `T`.
    enters: bool,
    cost: f64,
    /// Its rollout, when it enters (see [`PlanTrace`]).
    trace: Option<Arc<PlanTrace>>,
}

impl Osp {
    /// OSP for gait `beta` of the library held by `targets`.
    pub fn new(
        vf: SharedValue,
        targets: Arc<TargetFamily>,
        beta: f64,
        cfg: OspConfig,
    ) -> Result<Self, crate::gait::LibraryError> {
        let lib: &Library = targets.library();
        let gait = lib.gait(beta)?;
        let params = lib.params();
        let gains = lib.gains();
        let index = TargetIndex::new(&targets.at(beta)?, targets.weights, targets.radius);
        Ok(Self {
            index,
            plan: None,
            search: None,
            shot_checked: f64::NEG_INFINITY,
            rng: Pcg64Mcg::seed_from_u64(0x05ee_d0f5_4007),
            scratch: RunTrace::default(),
            noted: None,
            search_paused: false,
            controls: control_set(params.torque_limit_nm, cfg.n_controls),
            pi0: IoLin::new(params, gait.vc, gains),
            sim: lib.sim_config(),
            params,
            gains,
            vf,
            targets,
            cfg,
            beta,
            held: None,
            last: OspDecision::default(),
        })
    }

    pub fn beta(&self) -> f64 {
        self.beta
    }

    /// Pauses the shooting law's plan search (a live view whose frame budget is spent) or
    /// resumes it. While paused, a plan that enters is followed without re-checks and
    /// nothing is searched: the one-step rule acts where no plan enters. A search in
    /// progress waits, and a replanning that fell due runs at the first call after the
    /// pause. Batch runs never pause, so their outcomes do not depend on the machine.
    pub fn pause_search(&mut self, paused: bool) {
        self.search_paused = paused;
    }

    /// Whether the shooting law follows a plan whose simulated path enters the target of
    /// the current gait within `T` (a witness, not the value's claim).
    pub fn plan_enters(&self) -> bool {
        self.plan.as_ref().is_some_and(|p| p.enters)
    }

    /// Whether `x` lies in the current gait's target `L(β)` (where π0 acts).
    pub fn in_target(&self, x: &[f64; 4]) -> bool {
        self.index.value_capped(x, 0.0) <= 0.0
    }

    /// Runs the shooting law's replanning at `obs`, to the end of its search (whatever
    /// `shooting_per_call` says), as its next control call would when due, unless it
    /// replanned within `shooting_period_s` (that answer stands); returns whether the plan
    /// then enters the target. The control call at the same instant follows that plan
    /// without searching again. False at once inside the target (π0 acts there), with
    /// the shooting law off, or where `V(T, x; β)` is above `shooting_below` (the law does
    /// not search there either).
    pub fn plan_now(&mut self, obs: &Observation) -> bool {
        let x: [f64; 4] = obs.x.into();
        if self.cfg.shooting == 0 || self.in_target(&x) {
            return false;
        }
        if obs.t < self.shot_checked + self.cfg.shooting_period_s - 1e-9 {
            // Looked within the replanning period: its answer stands (a search cut short
            // goes on here).
            if self.search.is_some() {
                self.search_uncapped(|osp| osp.search_on(obs));
            }
            return self.plan_enters();
        }
        self.shot_checked = obs.t;
        if !self.plan_enters() {
            let v = self.vf.value(self.vf.horizon(), &x, self.beta);
            if v > self.cfg.shooting_below {
                self.plan = None;
                self.search = None;
                return false;
            }
        }
        self.search_uncapped(|osp| osp.replan(obs));
        self.plan_enters()
    }

    /// Runs `f` with the search budget per call lifted (a search started or continued in
    /// it runs to its end).
    fn search_uncapped(&mut self, f: impl FnOnce(&mut Self)) {
        let per_call = std::mem::replace(&mut self.cfg.shooting_per_call, 0);
        f(self);
        self.cfg.shooting_per_call = per_call;
    }

    /// Whether the plan now followed, run from `obs`, enters the target and π0 then walks
    /// on from the entry: `strikes` foot strikes without a fall, each within 2 s (see
    /// [`shooting::plan_walks`]). False without a plan that enters.
    pub fn plan_walks(&self, obs: &Observation, strikes: usize) -> bool {
        let Some(p) = self.plan.as_ref().filter(|p| p.enters) else {
            return false;
        };
        let plan = self.plan_controller(p.par, &p.seq, p.t0);
        let horizon = self.vf.horizon();
        shooting::plan_walks(self.start_at(obs), &self.index, plan, horizon, strikes, 2.0)
    }

    /// Tells the controller `v = V(T, x; beta)` at time `t` (the switching check computes it
    /// at each control instant): a decision at that instant, state and gait uses it instead
    /// of querying the value function again. The same query gives the same bits, so this
    /// changes no decision.
    pub fn note_value(&mut self, t: f64, x: [f64; 4], beta: f64, v: f64) {
        self.noted = Some(NotedValue { t, x, beta, v });
    }

    /// `V(T, x; beta)` at time `t`: the noted value where it is that query, else a fresh
    /// one.
    pub fn value_at_horizon(&self, t: f64, x: &[f64; 4], beta: f64) -> f64 {
        self.noted_value(t, x, beta)
            .unwrap_or_else(|| self.vf.value(self.vf.horizon(), x, beta))
    }

    /// The noted `V(T, x; beta)` at time `t`, where it is that query bit for bit.
    fn noted_value(&self, t: f64, x: &[f64; 4], beta: f64) -> Option<f64> {
        let same = |a: f64, b: f64| a.to_bits() == b.to_bits();
        self.noted
            .filter(|n| {
                same(n.t, t) && same(n.beta, beta) && n.x.iter().zip(x).all(|(a, b)| same(*a, *b))
            })
            .map(|n| n.v)
    }

    /// Changes the gait (takes effect at the next control instant).
    pub fn set_beta(&mut self, beta: f64) -> Result<(), crate::gait::LibraryError> {
        if beta != self.beta {
            let gait = self.targets.library().gait(beta)?;
            let target = self.targets.at(beta)?;
            self.index = TargetIndex::new(&target, self.targets.weights, self.targets.radius);
            self.pi0 = IoLin::new(self.params, gait.vc, self.gains);
            self.beta = beta;
            self.held = None;
            self.plan = None;
            self.search = None;
            self.shot_checked = f64::NEG_INFINITY;
        }
        Ok(())
    }

    /// Makes a fresh decision at this instant (regardless of the period).
    pub fn decide(&mut self, obs: &Observation) -> OspDecision {
        let x: [f64; 4] = obs.x.into();
        let l = self.index.value(&x);
        let u_pi0 = super::pi0_torque(&self.pi0, obs);
        let vf = self.vf.as_ref();
        let horizon = vf.horizon();
        // Outside the target the time to reach is needed too: one chain for both, unless
        // a noted `V(T)` is already outside the BRT (then there is no time to reach, and
        // `value_and_time_to_reach` would return that value and `None`).
        let noted = self.noted_value(obs.t, &x, self.beta);
        let (value_at_horizon, ttr) = if l > 0.0 {
            match noted {
                Some(v) if !(v.is_finite() && v <= 0.0) => (v, None),
                _ => vf.value_and_time_to_reach(&x, self.beta, self.cfg.ttr_tol_s),
            }
        } else {
            let v = noted.unwrap_or_else(|| vf.value(horizon, &x, self.beta));
            (v, None)
        };
        let mut d = OspDecision {
            t: obs.t,
            beta: self.beta,
            value_at_horizon,
            ttr: 0.0,
            target_value: l,
            handed_to_pi0: true,
            torque: u_pi0,
            objective: f64::NAN,
        };
        if l > 0.0 {
            d.ttr = ttr.unwrap_or(horizon);
            let choice = if self.cfg.lookahead == 0 {
                osp_choose(
                    vf,
                    &self.params,
                    &self.sim,
                    &obs.x,
                    obs.t_in_step,
                    self.beta,
                    d.ttr,
                    self.cfg.period_s,
                    &self.controls,
                    u_pi0,
                )
            } else {
                lookahead_choose(
                    vf,
                    &self.params,
                    &self.sim,
                    &obs.x,
                    obs.t_in_step,
                    self.beta,
                    d.ttr,
                    self.cfg.period_s,
                    &self.controls,
                    self.cfg.lookahead,
                    self.cfg.lookahead_segment_s,
                    u_pi0,
                )
            };
            if let Some((u, v)) = choice {
                d.torque = u;
                d.objective = v;
                d.handed_to_pi0 = false;
            }
        }
        self.last = d;
        d
    }
}

impl Osp {
    /// A run from `obs` on this walker.
    fn start_at(&self, obs: &Observation) -> Start<'_> {
        Start {
            params: &self.params,
            cfg: &self.sim,
            x: obs.x.into(),
            t: obs.t,
            t_in_step: obs.t_in_step,
        }
    }

    /// The plan `seq` (of `par`, from `t0`) as a controller of this gait.
    fn plan_controller<'a>(
        &'a self,
        par: Parameterisation,
        seq: &'a [f64],
        t0: f64,
    ) -> PlanController<'a> {
        PlanController {
            par,
            seq,
            segment_s: self.cfg.shooting_segment_s,
            t0,
            u_max: self.params.torque_limit_nm,
            pi0: &self.pi0,
        }
    }

    /// The cost of a plan from `obs`: `-1 + t_entry / T` when it enters `L` within `T`
    /// (earlier is better), else `min l` along it (positive). Its rollout is left in
    /// `self.scratch`.
    fn plan_cost(&mut self, obs: &Observation, par: Parameterisation, seq: &[f64], t0: f64) -> f64 {
        let mut scratch = std::mem::take(&mut self.scratch);
        let mut ctrl = self.plan_controller(par, seq, t0);
        let horizon = self.vf.horizon();
        let run = reach_run_traced(
            self.start_at(obs),
            &self.index,
            self.targets.weights,
            &mut ctrl,
            horizon,
            Some(&mut scratch),
        );
        self.scratch = scratch;
        match run {
            (_, Some(t)) => -1.0 + t / horizon.max(1e-9),
            (l, None) => l,
        }
    }

    /// Re-checks the current plan from `obs` and, when it no longer enters, searches.
    fn replan(&mut self, obs: &Observation) {
        let seg = self.cfg.shooting_segment_s;
        let dims = ((self.vf.horizon() / seg).ceil() as usize).max(1);
        let mut best: Best = None;
        let had_plan = self.plan.as_ref().is_some_and(|p| p.enters);
        // The current plan as it is (its own start time), then π0.
        if let Some(p) = &self.plan {
            // Long enough to cover the horizon from now.
            let mut seq = p.seq.clone();
            let need = (((obs.t - p.t0) + self.vf.horizon()) / seg).ceil() as usize;
            let fill = match p.par {
                Parameterisation::OpenLoop => seq.last().copied().unwrap_or(0.0),
                Parameterisation::Pi0Residual => 0.0,
            };
            if seq.len() < need {
                seq.resize(need, fill);
            }
            let (par, t0) = (p.par, p.t0);
            // Followed since its own rollout passed this very instant: the re-check's
            // answer is known (the same path, the same entry).
            let known = p.trace.as_ref().and_then(|tr| {
                let c = tr.recheck_cost(obs, self.sim.hold_s, self.vf.horizon())?;
                Some((c, tr.clone()))
            });
            match known {
                Some((c, tr)) => best = Some((c, par, seq, t0, Some(tr))),
                None => self.consider(obs, &mut best, par, seq, t0),
            }
        }
        // Then π0, and without a plan to start from the constant torques too (the seeds of
        // the witness search).
        let u_max = self.params.torque_limit_nm;
        let seeds = if had_plan { 1 } else { 4 };
        for (par, seq) in seed_plans(dims, u_max).into_iter().take(seeds) {
            if best.as_ref().is_some_and(|b| b.0 < 0.0) {
                break;
            }
            self.consider(obs, &mut best, par, seq, obs.t);
        }
        let tries = match &self.plan {
            Some(p) if p.enters => self.cfg.shooting,
            Some(_) => self.cfg.shooting_retry.max(self.cfg.shooting),
            None => self.cfg.shooting_first.max(self.cfg.shooting),
        };
        self.search = Some(Search {
            best,
            next: 0,
            tries,
            dims,
        });
        self.search_on(obs);
    }

    /// Evaluates one plan from `obs` and keeps it if it beats `best`.
    fn consider(
        &mut self,
        obs: &Observation,
        best: &mut Best,
        par: Parameterisation,
        seq: Vec<f64>,
        t0: f64,
    ) {
        let c = self.plan_cost(obs, par, &seq, t0);
        if best.as_ref().is_none_or(|b| c < b.0) {
            let trace = (c < 0.0).then(|| {
                Arc::new(PlanTrace {
                    trace: std::mem::take(&mut self.scratch),
                    t_end: obs.t + self.vf.horizon(),
                })
            });
            *best = Some((c, par, seq, t0, trace));
        }
    }

    /// Goes on with the search in progress from `obs`, for `shooting_per_call` tries at
    /// most (all that are left when 0); sets the plan when the search ends.
    fn search_on(&mut self, obs: &Observation) {
        let Some(mut search) = self.search.take() else {
            return;
        };
        let u_max = self.params.torque_limit_nm;
        let budget = match self.cfg.shooting_per_call {
            0 => usize::MAX,
            n => n,
        };
        let mut spent = 0;
        while search.next < search.tries && spent < budget {
            if search.best.as_ref().is_some_and(|b| b.0 < 0.0) {
                break;
            }
            let i = search.next;
            let (par, seq, t0) = match (&search.best, i % 3) {
                // Around the best so far (same parameterisation and start).
                (Some((_, par, base, t0, _)), 0 | 1) => {
                    let sd = if i % 3 == 0 {
                        0.25 * u_max
                    } else {
                        0.5 * u_max
                    };
                    let seq = base
                        .iter()
                        .map(|v| v + sd * gaussian(&mut self.rng))
                        .collect();
                    (*par, seq, *t0)
                }
                // Fresh: a residual on π0 or open-loop torques.
                _ => {
                    if (i / 3) % 2 == 0 {
                        let seq = (0..search.dims)
                            .map(|_| 0.5 * u_max * gaussian(&mut self.rng))
                            .collect();
                        (Parameterisation::Pi0Residual, seq, obs.t)
                    } else {
                        let seq = (0..search.dims)
                            .map(|_| u_max * gaussian(&mut self.rng))
                            .collect();
                        (Parameterisation::OpenLoop, seq, obs.t)
                    }
                }
            };
            self.consider(obs, &mut search.best, par, seq, t0);
            search.next += 1;
            spent += 1;
        }
        let done = search.next >= search.tries || search.best.as_ref().is_some_and(|b| b.0 < 0.0);
        // The best so far is the plan (followed only if it enters); an unfinished search
        // goes on at the next call.
        self.plan = search
            .best
            .clone()
            .map(|(cost, par, seq, t0, trace)| ShotPlan {
                par,
                seq,
                t0,
                enters: cost < 0.0,
                cost,
                trace,
            });
        if !done {
            self.search = Some(search);
        }
    }

    /// The shooting law's torque, or `None` where the one-step rule (or π0) acts.
    fn shoot(&mut self, obs: &Observation) -> Option<f64> {
        let x: [f64; 4] = obs.x.into();
        if self.in_target(&x) {
            return None; // inside the target: π0
        }
        let due =
            !self.search_paused && obs.t >= self.shot_checked + self.cfg.shooting_period_s - 1e-9;
        if due {
            self.shot_checked = obs.t;
        }
        let following = self.plan.as_ref().is_some_and(|p| p.enters);
        let horizon = self.vf.horizon();
        // V(T, x) once per replanning: the gate, then the decision record.
        let mut value_at_horizon = None;
        if due && !following {
            let v = self.value_at_horizon(obs.t, &x, self.beta);
            // The one-step rule's decision at this instant needs it too.
            self.note_value(obs.t, x, self.beta, v);
            if v > self.cfg.shooting_below {
                // Outside the value's claim: the one-step rule; try again next period.
                self.plan = None;
                self.search = None;
                return None;
            }
            value_at_horizon = Some(v);
        }
        if due {
            self.replan(obs);
            if !self.plan.as_ref().is_some_and(|p| p.enters) {
                return None;
            }
        } else if self.search.is_some() && !self.search_paused {
            self.search_on(obs);
            if !self.plan.as_ref().is_some_and(|p| p.enters) {
                return None;
            }
        }
        let p = self.plan.as_ref().filter(|p| p.enters)?;
        let u = self.plan_controller(p.par, &p.seq, p.t0).torque(obs);
        let cost = p.cost;
        // `shot_checked == obs.t`: replanned at this instant, here or by `plan_now`.
        if self.shot_checked == obs.t || obs.t >= self.last.t + self.cfg.period_s - 1e-9 {
            self.last = OspDecision {
                t: obs.t,
                beta: self.beta,
                value_at_horizon: value_at_horizon
                    .unwrap_or_else(|| self.value_at_horizon(obs.t, &x, self.beta)),
                ttr: (1.0 + cost) * horizon,
                target_value: self.index.value(&x),
                handed_to_pi0: false,
                torque: u,
                objective: cost,
            };
        }
        self.held = None;
        Some(u)
    }
}

impl Controller for Osp {
    fn control(&mut self, obs: &Observation) -> f64 {
        if self.cfg.shooting > 0
            && let Some(u) = self.shoot(obs)
        {
            return u;
        }
        // π0 runs at every hold inside the target set; OSP decisions are held a period.
        if let Some((t0, u)) = self.held
            && obs.t < t0 + self.cfg.period_s - 1e-9
        {
            if self.last.handed_to_pi0 {
                return super::pi0_torque(&self.pi0, obs);
            }
            return u;
        }
        let d = self.decide(obs);
        self.held = Some((obs.t, d.torque));
        d.torque
    }

    fn on_impact(&mut self, _post: &State, _step: usize) {
        // The prediction that chose the held torque assumed the old stance leg (a shooting
        // plan simulated the strike, so it stays valid).
        self.held = None;
    }

    fn active_beta(&self) -> Option<f64> {
        Some(self.beta)
    }

    fn decision(&self) -> Option<OspDecision> {
        Some(self.last)
    }

    fn name(&self) -> &'static str {
        "osp"
    }
}

/// Per-decision latency of OSP (ms), median and 95th percentile.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LatencyStats {
    pub decisions: usize,
    /// Decisions that optimised (not handed to π0).
    pub optimised: usize,
    pub median_ms: f64,
    pub p95_ms: f64,
    /// Mean (robust to a coarse clock, as in browsers, which round `performance.now()`).
    pub mean_ms: f64,
}

/// Times `n` fresh OSP decisions at states off the gait's orbit (so OSP really optimises:
/// time to reach plus every candidate), with `now_ms` as the clock. The same probe runs in
/// the native bench (`cargo bench --bench osp`) and in the browser build (the page's
/// `osp_latency` export), so the two figures are comparable.
pub fn latency_probe(osp: &mut Osp, n: usize, mut now_ms: impl FnMut() -> f64) -> LatencyStats {
    let orbit = match osp.targets.library().gait(osp.beta()) {
        Ok(g) => g.orbit,
        Err(_) => Vec::new(),
    };
    let mut times = Vec::with_capacity(n);
    let mut optimised = 0;
    for (k, s) in orbit.iter().enumerate().cycle().take(n) {
        let x = State::new(
            s[0],
            s[1] + 0.08,
            s[2] - 0.3,
            s[3] + 0.4 * ((k % 5) as f64 - 2.0),
        );
        let obs = Observation::at(k as f64, 0.1, 0, x);
        let t0 = now_ms();
        let d = osp.decide(&obs);
        times.push(now_ms() - t0);
        optimised += usize::from(!d.handed_to_pi0);
    }
    let decisions = times.len();
    let (mean_ms, q) = summarise(&mut times);
    LatencyStats {
        decisions,
        optimised,
        median_ms: q(0.5),
        p95_ms: q(0.95),
        mean_ms,
    }
}

/// Sorts `times` and returns their mean and a quantile function over them (NaN if empty).
fn summarise(times: &mut [f64]) -> (f64, impl Fn(f64) -> f64 + '_) {
    let mean = times.iter().sum::<f64>() / times.len().max(1) as f64;
    times.sort_by(f64::total_cmp);
    let times: &[f64] = times;
    let q = move |p: f64| {
        times
            .get(((times.len() as f64 * p) as usize).min(times.len().saturating_sub(1)))
            .copied()
            .unwrap_or(f64::NAN)
    };
    (mean, q)
}

/// Closed-loop cost of OSP (ms per call), over every hold of runs of `horizon_s` from each
/// state, with `now_ms` as the clock (the native bench and the page's `shooting_latency`
/// export use it, so the two figures are comparable).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ClosedLoopStats {
    pub states: usize,
    pub calls: usize,
    /// Mean per call, i.e. per hold of the simulator.
    pub mean_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

/// Runs `make()` (a fresh controller per state) in closed loop from every state for
/// `horizon_s` (or until a fall) and times each control call.
pub fn closed_loop_probe(
    make: impl Fn() -> Option<Osp>,
    states: &[[f64; 4]],
    horizon_s: f64,
    mut now_ms: impl FnMut() -> f64,
) -> ClosedLoopStats {
    let mut calls: Vec<f64> = Vec::new();
    for x in states {
        let Some(mut osp) = make() else {
            continue;
        };
        let mut sim = crate::walker::Sim::new(osp.params, osp.sim, State::from(*x));
        while sim.fall.is_none() && sim.t < horizon_s {
            let obs = Observation::of(&sim);
            let t0 = now_ms();
            let u = osp.control(&obs);
            calls.push(now_ms() - t0);
            let before = sim.steps;
            for (i, ev) in sim.advance(u, sim.cfg.hold_s).iter().enumerate() {
                osp.on_impact(&State::from(ev.post), before + i + 1);
            }
        }
    }
    let n = calls.len();
    let (mean_ms, q) = summarise(&mut calls);
    ClosedLoopStats {
        states: states.len(),
        calls: n,
        mean_ms,
        p99_ms: q(0.99),
        max_ms: q(1.0),
    }
}
