//! The headless live simulation behind the app: the walker, the selected controller, the
//! histories the plots read, and the actions the UI queues. No egui here: the panels only
//! read this and push [`Action`]s, which are applied at the start of the next update.

use std::collections::VecDeque;
use std::sync::Arc;

use nalgebra::Vector2;

use super::plugins::{
    ControllerFactory, ControllerKind, ControllerSetup, LiveController, Pi0Live, SwitchDecision,
    ValueModel,
};
use super::scenario::{PUSH_AFTER_STEPS, PUSH_AT_T_IN_STEP_S, STRONG_PUSH_DDQ, Scenario};
use crate::control;
use crate::gait::{Gait, Library};
use crate::reach::ValueQuery;
use crate::walker::{Fall, Params, Sim, State};

/// Longest real frame time the accumulator catches up on (s): a frame of up to 0.25 s
/// (software WebGL at 4 fps) still runs in real time; slower frames run in slow motion, and
/// the overlay says so ([`SimHarness::achieved_rate`]).
pub const MAX_FRAME_DT_S: f64 = 0.25;
/// Most holds simulated in one update (`MAX_FRAME_DT_S` at the top speed, 1 ms holds); the
/// rest of the accumulator is dropped.
pub const MAX_HOLDS_PER_UPDATE: usize = 500;
/// CPU time (ms) the app lets the simulation take per frame; the rest waits for the next
/// frames (see [`SimHarness::update_within`]).
pub const SIM_FRAME_MS: f64 = 4.0;
/// Real time over which the achieved simulation rate is measured (s).
pub const RATE_WINDOW_S: f64 = 1.0;
/// Simulated time of one single step (s).
pub const SINGLE_STEP_S: f64 = 0.01;
/// Speed range of the real-time factor.
pub const SPEED_RANGE: (f64, f64) = (0.1, 2.0);
/// The speeds `+` and `−` step through (within [`SPEED_RANGE`]).
pub const SPEED_STEPS: [f64; 9] = [0.1, 0.15, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0];

/// A requested speed made clean: finite, in [`SPEED_RANGE`], two significant digits (so
/// the slider's box and the overlay show the same number).
pub fn clean_speed(s: f64) -> Option<f64> {
    if !s.is_finite() {
        return None;
    }
    let s = s.clamp(SPEED_RANGE.0, SPEED_RANGE.1);
    let scale = 10f64.powi(1 - s.log10().floor() as i32);
    Some(((s * scale).round() / scale).clamp(SPEED_RANGE.0, SPEED_RANGE.1))
}

/// The next speed of [`SPEED_STEPS`] above (`up`) or below `s`, or `s` at the ends.
pub fn speed_step(s: f64, up: bool) -> f64 {
    let next = if up {
        SPEED_STEPS.iter().copied().find(|v| *v > s + 1e-9)
    } else {
        SPEED_STEPS.iter().rev().copied().find(|v| *v < s - 1e-9)
    };
    next.unwrap_or(s)
}

/// A speed factor as the UI shows it: up to two decimals, trailing zeros dropped
/// (`1`, `0.5`, `0.12`).
pub fn speed_text(s: f64) -> String {
    let t = format!("{s:.2}");
    let t = t.trim_end_matches('0').trim_end_matches('.');
    t.to_string()
}
/// History kept for plots (s of simulated time).
pub const HISTORY_S: f64 = 6.0;
/// A history sample every this many holds.
pub const SAMPLE_EVERY_HOLDS: usize = 10;
/// Time samples used to bracket the time-to-reach.
const TTR_SAMPLES: usize = 16;

/// Whether the clock runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunMode {
    Running,
    Paused,
}

/// An impulse applied at a point of the robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PushSpec {
    /// On the stance leg (else the swing leg); the hip is `along_m = 0`.
    pub on_stance_leg: bool,
    /// Distance from the hip along the leg (m).
    pub along_m: f64,
    /// Impulse in the world frame (N s), x forward, y up.
    pub impulse_ns: [f64; 2],
}

/// A push that was applied, with the state before and after.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PushRecord {
    pub t: f64,
    pub spec: PushSpec,
    pub x_before: [f64; 4],
    pub ddq: [f64; 2],
    pub x_after: [f64; 4],
}

/// What a push would do, before it is applied.
#[derive(Clone, Debug, PartialEq)]
pub struct PushPreview {
    pub ddq: [f64; 2],
    pub x_plus: [f64; 4],
    /// `V(T, x⁺; β*)` and `δ(β*)`, when a value model is loaded.
    pub value_at_desired: Option<(f64, f64)>,
    /// `(β, V(T, x⁺; β), feasible)` over the library range, when a value model is loaded.
    pub feasible: Vec<(f64, f64, bool)>,
}

/// Something the UI asks for; applied at the start of the next [`SimHarness::update`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Action {
    Play,
    Pause,
    TogglePlay,
    /// Advance [`SINGLE_STEP_S`] and pause.
    Step,
    /// Back to the fixed point of the reset gait.
    Reset,
    /// Reset on gait β (also the new reset gait).
    ResetAt(f64),
    SetSpeed(f64),
    SetDesiredBeta(f64),
    Push(PushSpec),
    SelectController(ControllerKind),
    StartScenario(Scenario),
    StopScenario,
}

/// One history sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    pub t: f64,
    pub x: [f64; 4],
    pub u: f64,
    pub beta_active: f64,
    pub beta_star: f64,
    /// `V(T, x; β_active)`.
    pub value: Option<f64>,
    /// Time-to-reach at `β_active`: the least `t ∈ [0, T]` with `V(t, x; β) <= δ`.
    pub ttr: Option<f64>,
    /// Changes at every jump of the state (foot strike, push): plots break their lines
    /// between samples of different segments.
    pub segment: u64,
}

/// The feasible gait set at one state: every library gait's calibrated margin
/// `V(T, x; β) − δ(β)` (feasible where ≤ 0), refreshed at every foot strike (where gait
/// switching decides), after a push or reset, and every [`FEASIBILITY_EVERY_SAMPLES`]
/// history samples in between.
#[derive(Clone, Debug, PartialEq)]
pub struct Feasibility {
    pub t: f64,
    /// Foot strikes so far when it was taken.
    pub steps: usize,
    /// `(β, V(T, x; β) − δ(β))` over the library gaits, in β order.
    pub margins: Vec<(f64, f64)>,
    /// β* and its margin.
    pub desired: (f64, f64),
    /// The active β and its margin.
    pub active: (f64, f64),
}

impl Feasibility {
    /// The feasible gaits.
    pub fn feasible(&self) -> impl Iterator<Item = f64> + '_ {
        self.margins
            .iter()
            .filter(|(_, m)| *m <= 0.0)
            .map(|(b, _)| *b)
    }

    /// The feasible gait nearest β*, if any.
    pub fn nearest_feasible(&self) -> Option<f64> {
        let b = self.desired.0;
        self.feasible()
            .min_by(|x, y| (x - b).abs().total_cmp(&(y - b).abs()))
    }
}

/// History samples between two feasibility snapshots while walking (50 ms).
pub const FEASIBILITY_EVERY_SAMPLES: usize = 5;

/// A change of the active gait.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SwitchEvent {
    pub t: f64,
    pub from: f64,
    pub to: f64,
}

/// Where the robot is in the world (for drawing): stance foot, footprints, hip trail.
#[derive(Clone, Debug, Default)]
pub struct World {
    /// World x of the stance foot (m).
    pub stance_foot_x: f64,
    /// World x of past foot strikes, newest last.
    pub footprints: VecDeque<f64>,
    /// World hip positions `(x, y)` over the last seconds, newest last.
    pub hip_trail: VecDeque<[f64; 2]>,
}

/// A running scenario.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScenarioRun {
    pub scenario: Scenario,
    pub start_steps: usize,
    pub pushed: bool,
}

/// Why an action was refused or failed, for the status line.
#[derive(Clone, Debug, PartialEq)]
pub struct Notice {
    pub t: f64,
    pub text: String,
    pub is_error: bool,
}

/// The live simulation: walker, controller, histories, queued actions.
pub struct SimHarness {
    library: Arc<Library>,
    betas: Vec<f64>,
    sim: Sim,
    controller: Box<dyn LiveController>,
    kind: ControllerKind,
    factories: Vec<(ControllerKind, ControllerFactory)>,
    value: Option<ValueModel>,
    value_generation: u64,
    mode: RunMode,
    speed: f64,
    accumulator_s: f64,
    /// `(real s, simulated s)` of recent running updates, for [`Self::achieved_rate`].
    rate_window: VecDeque<(f64, f64)>,
    holds_since_sample: usize,
    reset_beta: f64,
    beta_star: f64,
    last_u: f64,
    queue: Vec<Action>,
    history: VecDeque<Sample>,
    world: World,
    switches: VecDeque<SwitchEvent>,
    scenario: Option<ScenarioRun>,
    last_push: Option<PushRecord>,
    pushes_applied: usize,
    notice: Option<Notice>,
    gait_cache: Option<Gait>,
    feasibility: Option<Feasibility>,
    samples_since_feasibility: usize,
    segment: u64,
}

impl SimHarness {
    /// A harness on `library`, walking gait `beta` under π0 (register other controllers
    /// afterwards). Fails only if `beta` is outside the library.
    pub fn new(library: Arc<Library>, beta: f64) -> Result<Self, String> {
        let betas = library.betas();
        let gait = library.gait(beta).map_err(|e| e.to_string())?;
        let controller: Box<dyn LiveController> = Box::new(Pi0Live::new(library.clone(), beta)?);
        let sim = Sim::new(library.params(), library.sim_config(), gait.fixed_point);
        let mut h = Self {
            library,
            betas,
            sim,
            controller,
            kind: ControllerKind::Pi0,
            factories: vec![(ControllerKind::Pi0, Pi0Live::factory())],
            value: None,
            value_generation: 0,
            mode: RunMode::Running,
            speed: 1.0,
            accumulator_s: 0.0,
            rate_window: VecDeque::new(),
            holds_since_sample: 0,
            reset_beta: beta,
            beta_star: beta,
            last_u: 0.0,
            queue: Vec::new(),
            history: VecDeque::new(),
            world: World::default(),
            switches: VecDeque::new(),
            scenario: None,
            last_push: None,
            pushes_applied: 0,
            notice: None,
            gait_cache: Some(gait),
            feasibility: None,
            samples_since_feasibility: 0,
            segment: 0,
        };
        h.record_sample();
        h.refresh_feasibility();
        Ok(h)
    }

    // ---- plug-in points -------------------------------------------------------------

    /// Registers (or replaces) the factory of a controller kind. Does not switch to it.
    pub fn register_controller(&mut self, kind: ControllerKind, factory: ControllerFactory) {
        self.factories.retain(|(k, _)| *k != kind);
        self.factories.push((kind, factory));
    }

    /// Kinds with a registered factory.
    pub fn is_available(&self, kind: ControllerKind) -> bool {
        self.factories.iter().any(|(k, _)| *k == kind)
    }

    /// The preferred available kind: OSP + switching, else OSP fixed, else π0.
    pub fn default_kind(&self) -> ControllerKind {
        ControllerKind::ALL
            .into_iter()
            .find(|k| self.is_available(*k))
            .unwrap_or(ControllerKind::Pi0)
    }

    /// Replaces the value model (or removes it with `None`) and rebuilds the controller,
    /// which may depend on it. A controller that cannot be rebuilt falls back to π0.
    pub fn set_value_model(&mut self, value: Option<ValueModel>) {
        self.value = value;
        self.value_generation += 1;
        let kind = self.kind;
        if let Err(e) = self.rebuild_controller(kind) {
            self.note(format!("{}: {e}; using π0", kind.label()), true);
            let _ = self.rebuild_controller(ControllerKind::Pi0);
        }
        self.refresh_feasibility();
    }

    pub fn value_model(&self) -> Option<&ValueModel> {
        self.value.as_ref()
    }

    /// Increases whenever the value model changes (cache key for the slice panel).
    pub fn value_generation(&self) -> u64 {
        self.value_generation
    }

    // ---- reading -------------------------------------------------------------------

    pub fn library(&self) -> &Arc<Library> {
        &self.library
    }

    pub fn params(&self) -> &Params {
        &self.sim.params
    }

    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    pub fn state(&self) -> State {
        self.sim.x
    }

    pub fn fall(&self) -> Option<Fall> {
        self.sim.fall
    }

    pub fn mode(&self) -> RunMode {
        self.mode
    }

    /// The requested real-time factor.
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// Simulated seconds per real second over the last [`RATE_WINDOW_S`] of running
    /// updates; `None` while paused or before a quarter second has been measured. Below
    /// [`Self::speed`] when frames are slower than [`MAX_FRAME_DT_S`] or the simulation
    /// cannot keep up.
    pub fn achieved_rate(&self) -> Option<f64> {
        if self.mode != RunMode::Running || self.sim.fall.is_some() {
            return None;
        }
        let (real, sim) = self
            .rate_window
            .iter()
            .fold((0.0, 0.0), |(r, s), (dr, ds)| (r + dr, s + ds));
        (real >= 0.25).then(|| sim / real)
    }

    pub fn controller_kind(&self) -> ControllerKind {
        self.kind
    }

    /// The gait the controller stabilises now.
    pub fn active_beta(&self) -> f64 {
        self.controller.active_beta().unwrap_or(self.beta_star)
    }

    pub fn desired_beta(&self) -> f64 {
        self.beta_star
    }

    pub fn reset_beta(&self) -> f64 {
        self.reset_beta
    }

    pub fn last_decision(&self) -> Option<SwitchDecision> {
        self.controller.last_decision()
    }

    pub fn last_torque(&self) -> f64 {
        self.last_u
    }

    pub fn history(&self) -> &VecDeque<Sample> {
        &self.history
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn switches(&self) -> &VecDeque<SwitchEvent> {
        &self.switches
    }

    pub fn scenario(&self) -> Option<ScenarioRun> {
        self.scenario
    }

    pub fn last_push(&self) -> Option<PushRecord> {
        self.last_push
    }

    pub fn pushes_applied(&self) -> usize {
        self.pushes_applied
    }

    pub fn notice(&self) -> Option<&Notice> {
        self.notice.as_ref()
    }

    /// The last feasible-set snapshot (`None` without a value model).
    pub fn feasibility(&self) -> Option<&Feasibility> {
        self.feasibility.as_ref()
    }

    /// Computes the feasible set at the current state now (one batch of queries).
    pub fn refresh_feasibility(&mut self) {
        self.samples_since_feasibility = 0;
        let Some(vm) = &self.value else {
            self.feasibility = None;
            return;
        };
        let x: [f64; 4] = self.sim.x.into();
        let t = vm.horizon();
        let (desired, active) = (self.beta_star, self.active_beta());
        let mut queries: Vec<ValueQuery> = self
            .betas
            .iter()
            .map(|&beta| ValueQuery { t, x, beta })
            .collect();
        queries.push(ValueQuery {
            t,
            x,
            beta: desired,
        });
        queries.push(ValueQuery { t, x, beta: active });
        let v = vm.function.values(&queries);
        if v.len() != queries.len() {
            self.feasibility = None;
            return;
        }
        let margin = |k: usize| {
            let m = v[k] - vm.delta(queries[k].beta);
            if m.is_finite() { m } else { f64::INFINITY }
        };
        let n = self.betas.len();
        self.feasibility = Some(Feasibility {
            t: self.sim.t,
            steps: self.sim.steps,
            margins: (0..n).map(|k| (queries[k].beta, margin(k))).collect(),
            desired: (desired, margin(n)),
            active: (active, margin(n + 1)),
        });
    }

    /// The gait `β` (cached for the last β asked), for orbit overlays.
    pub fn gait(&mut self, beta: f64) -> Option<&Gait> {
        let stale = self.gait_cache.as_ref().is_none_or(|g| g.beta != beta);
        if stale {
            self.gait_cache = self.library.gait(beta).ok();
        }
        self.gait_cache.as_ref()
    }

    /// World position of the hip (m), stance foot at `world().stance_foot_x`.
    pub fn hip_in_world(&self) -> [f64; 2] {
        let h = self.sim.params.hip_position(self.sim.x[0]);
        [self.world.stance_foot_x + h[0], h[1]]
    }

    // ---- acting --------------------------------------------------------------------

    /// Queues an action for the next update.
    pub fn queue(&mut self, action: Action) {
        self.queue.push(action);
    }

    /// Applies the queued actions, then advances the clock by `real_dt_s × speed` of
    /// simulated time (capped, see [`MAX_FRAME_DT_S`], [`MAX_HOLDS_PER_UPDATE`]).
    /// Returns the holds simulated.
    pub fn update(&mut self, real_dt_s: f64) -> usize {
        self.update_within(real_dt_s, None)
    }

    /// [`Self::update`] with a CPU budget: `Some((ms, now_ms))` stops simulating once
    /// `now_ms()` has advanced `ms` since the start, and keeps the holds not simulated in
    /// the accumulator for the next frames (up to [`MAX_FRAME_DT_S`] × speed of them; the
    /// rest is dropped). Slow machines then run in slow motion, and
    /// [`Self::achieved_rate`] says how slow, instead of stretching every frame.
    pub fn update_within(
        &mut self,
        real_dt_s: f64,
        budget: Option<(f64, &dyn Fn() -> f64)>,
    ) -> usize {
        let started = budget.map(|(_, now)| now());
        let mut step_holds = 0;
        for action in std::mem::take(&mut self.queue) {
            if let Some(n) = self.apply(action) {
                step_holds += n;
            }
        }
        let hold = self.sim.cfg.hold_s;
        let real_dt_s = if real_dt_s.is_finite() {
            real_dt_s.max(0.0)
        } else {
            0.0
        };
        let running = self.mode == RunMode::Running;
        let mut due = 0;
        if running {
            self.accumulator_s += real_dt_s.min(MAX_FRAME_DT_S) * self.speed;
            // Never more than one capped frame behind.
            self.accumulator_s = self.accumulator_s.min(MAX_FRAME_DT_S * self.speed + hold);
            due = (self.accumulator_s / hold).floor().max(0.0) as usize;
            due = due.min(MAX_HOLDS_PER_UPDATE);
            self.accumulator_s -= due as f64 * hold;
        }
        let t0 = self.sim.t;
        let mut done = 0;
        for k in 0..step_holds + due {
            if self.sim.fall.is_some() {
                break;
            }
            // Single steps always run; the clock's holds stop when the budget is spent.
            if k >= step_holds
                && let (Some((ms, now)), Some(t_start)) = (budget, started)
                && now() - t_start > ms
            {
                break;
            }
            self.hold_step();
            done += 1;
        }
        if running {
            let skipped = (step_holds + due).saturating_sub(done.max(step_holds));
            self.accumulator_s = (self.accumulator_s + skipped as f64 * hold)
                .min(MAX_FRAME_DT_S * self.speed + hold);
            self.rate_window.push_back((real_dt_s, self.sim.t - t0));
            let mut real: f64 = self.rate_window.iter().map(|(r, _)| r).sum();
            while real > RATE_WINDOW_S
                && let Some((r, _)) = self.rate_window.front().copied()
                && real - r >= RATE_WINDOW_S
            {
                real -= r;
                self.rate_window.pop_front();
            }
        } else {
            self.rate_window.clear();
        }
        done
    }

    fn apply(&mut self, action: Action) -> Option<usize> {
        match action {
            Action::Play => self.mode = RunMode::Running,
            Action::Pause => self.mode = RunMode::Paused,
            Action::TogglePlay => {
                self.mode = match self.mode {
                    RunMode::Running => RunMode::Paused,
                    RunMode::Paused => RunMode::Running,
                }
            }
            Action::Step => {
                self.mode = RunMode::Paused;
                return Some((SINGLE_STEP_S / self.sim.cfg.hold_s).round().max(1.0) as usize);
            }
            Action::Reset => {
                self.scenario = None;
                self.reset(self.reset_beta);
            }
            Action::ResetAt(beta) => {
                self.scenario = None;
                self.reset(beta);
            }
            Action::SetSpeed(s) => {
                if let Some(s) = clean_speed(s) {
                    self.speed = s;
                    self.rate_window.clear();
                }
            }
            Action::SetDesiredBeta(b) => self.set_desired(b),
            Action::Push(spec) => self.push(spec),
            Action::SelectController(kind) => {
                if let Err(e) = self.rebuild_controller(kind) {
                    self.note(format!("{}: {e}", kind.label()), true);
                }
            }
            Action::StartScenario(s) => {
                let start = s.start_beta(self.library.range());
                self.reset(start);
                self.scenario = Some(ScenarioRun {
                    scenario: s,
                    start_steps: 0,
                    pushed: false,
                });
                self.mode = RunMode::Running;
                self.advance_scenario();
            }
            Action::StopScenario => self.scenario = None,
        }
        None
    }

    fn note(&mut self, text: String, is_error: bool) {
        self.notice = Some(Notice {
            t: self.sim.t,
            text,
            is_error,
        });
    }

    fn set_desired(&mut self, beta: f64) {
        if !beta.is_finite() {
            return;
        }
        let (lo, hi) = self.library.range();
        self.beta_star = beta.clamp(lo, hi);
        self.controller.set_desired_beta(self.beta_star);
        if self
            .feasibility
            .as_ref()
            .is_some_and(|f| f.desired.0 != self.beta_star)
        {
            // β* moved: its margin at the snapshot's state, without waiting 50 ms.
            self.refresh_feasibility();
        }
    }

    fn rebuild_controller(&mut self, kind: ControllerKind) -> Result<(), String> {
        let Some((_, factory)) = self.factories.iter().find(|(k, _)| *k == kind) else {
            return Err("not available in this build".into());
        };
        let setup = ControllerSetup {
            library: &self.library,
            beta: self.active_beta(),
            beta_star: self.beta_star,
            value: self.value.as_ref(),
        };
        let c = factory(&setup)?;
        self.controller = c;
        self.kind = kind;
        Ok(())
    }

    fn reset(&mut self, beta: f64) {
        let (lo, hi) = self.library.range();
        let beta = if beta.is_finite() {
            beta.clamp(lo, hi)
        } else {
            self.reset_beta
        };
        let Ok(gait) = self.library.gait(beta) else {
            return;
        };
        self.reset_beta = beta;
        self.beta_star = beta;
        self.sim = Sim::new(
            self.library.params(),
            self.library.sim_config(),
            gait.fixed_point,
        );
        self.gait_cache = Some(gait);
        self.accumulator_s = 0.0;
        self.rate_window.clear();
        self.holds_since_sample = 0;
        self.last_u = 0.0;
        self.history.clear();
        self.world = World::default();
        self.switches.clear();
        self.last_push = None;
        self.notice = None;
        // The controller starts on the reset gait; fall back to π0 if its kind cannot.
        let setup = ControllerSetup {
            library: &self.library,
            beta,
            beta_star: beta,
            value: self.value.as_ref(),
        };
        let built = self
            .factories
            .iter()
            .find(|(k, _)| *k == self.kind)
            .map(|(_, f)| f(&setup));
        match built {
            Some(Ok(c)) => self.controller = c,
            _ => {
                if let Ok(c) = Pi0Live::new(self.library.clone(), beta) {
                    self.controller = Box::new(c);
                    self.kind = ControllerKind::Pi0;
                }
            }
        }
        self.record_sample();
        self.refresh_feasibility();
    }

    /// The velocity jump of a push at the current state: `Δdq = D(q)⁻¹ J(q)ᵀ P`, with `J` the
    /// Jacobian of the grabbed point (stance foot pinned) and `P` the impulse. Zero for a
    /// non-finite impulse or grab point.
    pub fn push_velocity_jump(&self, spec: &PushSpec) -> [f64; 2] {
        let p = spec.impulse_ns;
        if !(p[0].is_finite() && p[1].is_finite() && spec.along_m.is_finite()) {
            return [0.0, 0.0];
        }
        let along = spec.along_m.clamp(0.0, self.sim.params.leg_length_m);
        let d = self.sim.params.push_velocity_jump(
            &self.sim.x,
            spec.on_stance_leg,
            along,
            Vector2::new(p[0], p[1]),
        );
        if d.iter().all(|v| v.is_finite()) {
            [d[0], d[1]]
        } else {
            [0.0, 0.0]
        }
    }

    fn push(&mut self, spec: PushSpec) {
        if self.sim.fall.is_some() {
            return;
        }
        let ddq = self.push_velocity_jump(&spec);
        let before: [f64; 4] = self.sim.x.into();
        self.segment += 1;
        self.sim.apply_velocity_jump(Vector2::new(ddq[0], ddq[1]));
        self.last_push = Some(PushRecord {
            t: self.sim.t,
            spec,
            x_before: before,
            ddq,
            x_after: self.sim.x.into(),
        });
        self.pushes_applied += 1;
        self.record_sample();
        self.refresh_feasibility();
    }

    /// What the push would do, evaluated on the current state without changing anything.
    pub fn preview_push(&self, spec: &PushSpec) -> PushPreview {
        let ddq = self.push_velocity_jump(spec);
        let mut x_plus: [f64; 4] = self.sim.x.into();
        x_plus[2] += ddq[0];
        x_plus[3] += ddq[1];
        let mut out = PushPreview {
            ddq,
            x_plus,
            value_at_desired: None,
            feasible: Vec::new(),
        };
        let Some(vm) = &self.value else {
            return out;
        };
        let t = vm.horizon();
        let (lo, hi) = self.library.range();
        const N: usize = 32;
        let mut queries: Vec<ValueQuery> = (0..N)
            .map(|k| ValueQuery {
                t,
                x: x_plus,
                beta: lo + (hi - lo) * k as f64 / (N - 1) as f64,
            })
            .collect();
        queries.push(ValueQuery {
            t,
            x: x_plus,
            beta: self.beta_star,
        });
        let values = vm.function.values(&queries);
        if values.len() != queries.len() {
            return out;
        }
        out.feasible = queries[..N]
            .iter()
            .zip(&values)
            .map(|(q, v)| (q.beta, *v, v.is_finite() && *v <= vm.delta(q.beta)))
            .collect();
        out.value_at_desired = Some((values[N], vm.delta(self.beta_star)));
        out
    }

    /// One hold of closed-loop simulation.
    fn hold_step(&mut self) {
        let before = self.active_beta();
        let u = control::command(&self.sim, self.controller.as_mut());
        self.last_u = u;
        let hold = self.sim.cfg.hold_s;
        let x_prev = self.sim.x;
        let strikes = control::advance(&mut self.sim, u, hold);
        let mut struck = false;
        if !self.sim.x.iter().all(|v| v.is_finite()) {
            // Keep the last finite state on show; the fall (non_finite) says what happened.
            self.sim.x = x_prev;
        }
        for strike in strikes {
            strike.notify(self.controller.as_mut());
            let ev = strike.event;
            let swing = self.sim.params.swing_foot_position(ev.pre[0], ev.pre[1]);
            self.world.stance_foot_x += swing[0];
            self.world.footprints.push_back(self.world.stance_foot_x);
            while self.world.footprints.len() > 40 {
                self.world.footprints.pop_front();
            }
            self.advance_scenario();
            struck = true;
            // Close the segment at the pre-impact state and open the next at the post-impact
            // one, so the plots end and start their lines at the jump itself.
            self.push_plain_sample(ev.t, ev.pre);
            self.segment += 1;
            self.push_plain_sample(ev.t, ev.post);
        }
        let after = self.active_beta();
        if after != before {
            self.switches.push_back(SwitchEvent {
                t: self.sim.t,
                from: before,
                to: after,
            });
            while self.switches.len() > 32 {
                self.switches.pop_front();
            }
        }
        let pushes = self.pushes_applied;
        self.scenario_push();
        self.holds_since_sample += 1;
        if self.holds_since_sample >= SAMPLE_EVERY_HOLDS {
            self.holds_since_sample = 0;
            self.record_sample();
            self.samples_since_feasibility += 1;
        }
        if struck
            || after != before
            || pushes != self.pushes_applied
            || self.samples_since_feasibility >= FEASIBILITY_EVERY_SAMPLES
        {
            self.refresh_feasibility();
        }
    }

    fn advance_scenario(&mut self) {
        let Some(run) = self.scenario else {
            return;
        };
        let k = self.sim.steps.saturating_sub(run.start_steps);
        if run.scenario.finished(k, self.betas.len()) {
            self.scenario = None;
            return;
        }
        if let Some(b) = run.scenario.desired_beta(k, &self.betas) {
            self.set_desired(b);
        }
    }

    fn scenario_push(&mut self) {
        let Some(run) = self.scenario else {
            return;
        };
        let k = self.sim.steps.saturating_sub(run.start_steps);
        if matches!(run.scenario, Scenario::StrongPush { .. })
            && !run.pushed
            && k >= PUSH_AFTER_STEPS
            && self.sim.t_in_step >= PUSH_AT_T_IN_STEP_S
        {
            let before: [f64; 4] = self.sim.x.into();
            self.segment += 1;
            self.sim
                .apply_velocity_jump(Vector2::new(STRONG_PUSH_DDQ[0], STRONG_PUSH_DDQ[1]));
            self.last_push = Some(PushRecord {
                t: self.sim.t,
                spec: PushSpec {
                    on_stance_leg: true,
                    along_m: 0.0,
                    impulse_ns: [f64::NAN, f64::NAN],
                },
                x_before: before,
                ddq: STRONG_PUSH_DDQ,
                x_after: self.sim.x.into(),
            });
            self.pushes_applied += 1;
            self.scenario = Some(ScenarioRun {
                pushed: true,
                ..run
            });
        }
    }

    /// `V(T, x; β)` and the time-to-reach at `β`, from one batch of queries.
    pub fn value_and_ttr(&self, x: &[f64; 4], beta: f64) -> Option<(f64, Option<f64>)> {
        let vm = self.value.as_ref()?;
        let horizon = vm.horizon();
        let delta = vm.delta(beta);
        let queries: Vec<ValueQuery> = (0..=TTR_SAMPLES)
            .map(|k| ValueQuery {
                t: horizon * k as f64 / TTR_SAMPLES as f64,
                x: *x,
                beta,
            })
            .collect();
        let v = vm.function.values(&queries);
        if v.len() != queries.len() || !v.iter().all(|a| a.is_finite()) {
            return None;
        }
        // V is non-increasing in t: the first sample at or below δ brackets the TTR.
        let ttr = v.iter().position(|a| *a <= delta).map(|k| {
            if k == 0 {
                return 0.0;
            }
            let (t0, t1) = (queries[k - 1].t, queries[k].t);
            let (v0, v1) = (v[k - 1], v[k]);
            let w = if v0 > v1 {
                (v0 - delta) / (v0 - v1)
            } else {
                1.0
            };
            t0 + w.clamp(0.0, 1.0) * (t1 - t0)
        });
        Some((v[TTR_SAMPLES], ttr))
    }

    /// A history sample of a state at a time, without value queries.
    fn push_plain_sample(&mut self, t: f64, x: [f64; 4]) {
        if !x.iter().all(|v| v.is_finite()) {
            return;
        }
        self.history.push_back(Sample {
            t,
            x,
            u: self.last_u,
            beta_active: self.active_beta(),
            beta_star: self.beta_star,
            value: None,
            ttr: None,
            segment: self.segment,
        });
    }

    fn record_sample(&mut self) {
        let x: [f64; 4] = self.sim.x.into();
        let beta = self.active_beta();
        let (value, ttr) = match self.value_and_ttr(&x, beta) {
            Some((v, t)) => (Some(v), t),
            None => (None, None),
        };
        self.history.push_back(Sample {
            t: self.sim.t,
            x,
            u: self.last_u,
            beta_active: beta,
            beta_star: self.beta_star,
            value,
            ttr,
            segment: self.segment,
        });
        while self
            .history
            .front()
            .is_some_and(|s| s.t < self.sim.t - HISTORY_S)
        {
            self.history.pop_front();
        }
        let hip = self.hip_in_world();
        if hip.iter().all(|v| v.is_finite()) {
            self.world.hip_trail.push_back(hip);
            while self.world.hip_trail.len() > 300 {
                self.world.hip_trail.pop_front();
            }
        }
    }
}
