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
//!
//! This file owns the settings ([`OspConfig`], their validation and [`OspConfigError`]),
//! the decision record ([`OspDecision`]), the controller's state ([`Osp`]: construction,
//! gait changes, noted values) and its [`Controller`] impl, which picks among three laws,
//! each in a file of its own:
//!
//! - `one_step.rs`: the paper's one-step rule ([`osp_choose`] on a [`OneStepQuery`],
//!   [`control_set`]) and [`Osp::decide`], which computes the time to reach and asks the
//!   selected rule;
//! - `lookahead.rs`: the lookahead variant ([`lookahead_choose`]), selected by
//!   [`OspConfig::lookahead`] > 0;
//! - `plan.rs`: the shooting law's plan search, selected by [`OspConfig::shooting`] > 0,
//!   which acts where a simulated plan enters the target ([`Osp::plan_now`]);
//! - `rescue.rs`: the rescue, selected by [`OspConfig::rescue`] > 0 (batch evaluation
//!   only): once per step, the success limit's plan search for an entry after which π0
//!   walks on, followed while the state is on its rollout ([`Osp::rescues`]);
//!
//! and `probes.rs` holds the latency probes the benches and the browser build share
//! ([`latency_probe`], [`closed_loop_probe`]).

mod lookahead;
mod one_step;
mod plan;
mod probes;
mod rescue;

use std::sync::Arc;

use serde::Serialize;

use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;

use super::shooting::RunTrace;
use super::{Controller, IoGains, IoLin, Observation};
use crate::gait::Library;
use crate::reach::{TargetFamily, TargetIndex, ValueFunction};
use crate::walker::{Params, SimConfig, State};

pub use lookahead::{Lookahead, lookahead_choose};
pub use one_step::{Choice, OneStepQuery, control_set, osp_choose};
pub use probes::{ClosedLoopStats, LatencyStats, closed_loop_probe, latency_probe};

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
    /// the tube of `t_i - τ`). See [`lookahead_choose`]; [`OspConfig::validate`] allows
    /// 0 to 4 (`3^4` sequences per torque).
    #[serde(default)]
    pub lookahead: usize,
    /// Length of one lookahead segment (s), in `(0, 0.2]` (checked only with a lookahead).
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
    /// The rescue (0: off): rollouts its plan search may spend, once per walking step,
    /// for a plan that enters the target before the second strike from there and after
    /// which π0 walks three strikes (see `rescue.rs`). A batch-evaluation setting: up to
    /// this many rollouts in one control call.
    #[serde(default)]
    pub rescue: usize,
    /// The span of a rescue plan (s): the latest entry it looks for.
    #[serde(default = "default_rescue_span_s")]
    pub rescue_span_s: f64,
}

fn default_rescue_span_s() -> f64 {
    1.2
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
            rescue: 0,
            rescue_span_s: default_rescue_span_s(),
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

    /// The default law with the rescue at the success limit's budget of 1,000 rollouts
    /// (`reports/audit/README.md`: 19.00 % of the 600-state sample witnessed at 1,000,
    /// 19.67 % at 8,000).
    pub fn rescuing() -> Self {
        Self {
            rescue: 1000,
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

    /// The law as a calibration names it (`generator.controller`): the control period,
    /// the torque count and the shooting law's budgets, the settings `gaitreach calibrate`
    /// can vary. Not in it: lookahead, the rescue, and `shooting_per_call` (so
    /// [`Self::interactive`], the default law with its searches spread over control calls
    /// for a live view, has the default's label).
    pub fn label(&self) -> String {
        format!(
            "osp (period {} s, {} torques, {})",
            self.period_s,
            self.n_controls,
            if self.shooting > 0 {
                format!(
                    "shooting law: {} plans per replanning, {} without a plan, {} after a failed search, every {} s",
                    self.shooting, self.shooting_first, self.shooting_retry, self.shooting_period_s
                )
            } else {
                "the paper's one-step rule".to_string()
            }
        )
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
        if self.rescue > 100_000 || (self.rescue > 0 && !within(self.rescue_span_s, 0.0, 5.0)) {
            return Err(OspConfigError::Rescue(self.rescue, self.rescue_span_s));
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
    /// `period_s` is outside (0, 0.05] s.
    #[error("the OSP period must lie in (0, 0.05] s, got {0}")]
    Period(f64),
    /// `n_controls` is outside 2 to 1001.
    #[error("OSP needs 2 to 1001 torques, got {0}")]
    Torques(usize),
    /// `lookahead` is more than 4 segments.
    #[error("a lookahead of {0} segments means 3^{0} sequences per torque; use 0 to 4")]
    Lookahead(usize),
    /// The lookahead segment length is outside (0, 0.2] s.
    #[error("lookahead segments must last (0, 0.2] s, got {0}")]
    LookaheadSegment(f64),
    /// The shooting law asks for more than 10000 plans per replanning.
    #[error("the shooting law tries at most 10000 plans per replanning, got {0}")]
    ShootingPlans(usize),
    /// The shooting period (s) is outside (0, 0.5] s or its segment length (s) outside [0.001, 0.5] s.
    #[error(
        "the shooting period must lie in (0, 0.5] s and its segments in [0.001, 0.5] s, got {0} and {1}"
    )]
    Shooting(f64, f64),
    /// The rescue asks for more than 100000 rollouts, or its span (s) is outside (0, 5] s.
    #[error("the rescue spends at most 100000 rollouts over a span in (0, 5] s, got {0} and {1}")]
    Rescue(usize, f64),
}

/// What the controller decided at its last control instant.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct OspDecision {
    /// Absolute time of the decision (s).
    pub t: f64,
    /// Gait β the decision was for (rad).
    pub beta: f64,
    /// `V(T, x; β)`.
    pub value_at_horizon: f64,
    /// Time to reach `t_i` (s).
    pub ttr: f64,
    /// `l(x; β)`.
    pub target_value: f64,
    /// Whether π0 was in charge (inside the target set, or no candidate survived).
    pub handed_to_pi0: bool,
    /// Torque applied (N m).
    pub torque: f64,
    /// The minimised objective `V(t_i, x̂; β)`.
    pub objective: f64,
}

/// OSP on one gait (which [`super::GaitSwitching`] may change between decisions).
#[derive(Clone)]
pub struct Osp {
    /// The value function `V(t, x; β)` the decisions minimise.
    pub vf: SharedValue,
    /// Target family (and gait library) of the gaits.
    pub targets: Arc<TargetFamily>,
    /// Physical parameters of the walker.
    pub params: Params,
    /// Simulator settings of the predictions.
    pub sim: SimConfig,
    /// Gains of π0.
    pub gains: IoGains,
    /// The controller's settings.
    pub cfg: OspConfig,
    controls: Vec<f64>,
    beta: f64,
    pi0: IoLin,
    held: Option<(f64, f64)>, // (decision time, torque)
    /// The decision at the last control instant.
    pub last: OspDecision,
    /// `l(·; β)` of the current gait, indexed (the shooting law's rollouts).
    index: TargetIndex,
    plan: Option<plan::ShotPlan>,
    /// A plan search cut short by `shooting_per_call`, to go on at the next call.
    search: Option<plan::Search>,
    /// Last time the shooting law looked at the state (s).
    shot_checked: f64,
    rng: Pcg64Mcg,
    /// The last plan rollout's trace (reused between rollouts).
    scratch: RunTrace,
    /// `V(T, x; β)` that a caller computed at an instant (see [`Osp::note_value`]).
    noted: Option<NotedValue>,
    /// The plan search waits (see [`Osp::pause_search`]).
    search_paused: bool,
    /// The step the rescue last searched in (once per step).
    rescue_tried: Option<usize>,
    /// The rescue plan followed, if any.
    rescue_plan: Option<rescue::RescuePlan>,
    /// Rescue searches run and those that found a plan.
    rescue_counts: (usize, usize),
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
            rescue_tried: None,
            rescue_plan: None,
            rescue_counts: (0, 0),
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

    /// The gait β the controller currently tracks (rad).
    pub fn beta(&self) -> f64 {
        self.beta
    }

    /// Whether `x` lies in the current gait's target `L(β)` (where π0 acts).
    pub fn in_target(&self, x: &[f64; 4]) -> bool {
        self.index.value_capped(x, 0.0) <= 0.0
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
            self.rescue_plan = None;
            self.rescue_tried = None;
        }
        Ok(())
    }
}

impl Controller for Osp {
    fn control(&mut self, obs: &Observation) -> f64 {
        if self.cfg.rescue > 0
            && let Some(u) = self.rescue(obs)
        {
            return u;
        }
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
