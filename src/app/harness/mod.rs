//! The headless live simulation behind the app: the walker, the selected controller, the
//! histories the plots read, and the actions the UI queues. No egui here: the panels only
//! read this and push [`Action`]s, which are applied at the start of the next update.
//!
//! By job: this file holds the state, the actions and the controller; `clock` the
//! real-time factor and the frame budget; `hold` the one closed-loop hold; `history` the
//! samples, the world and the gait changes; `pushes` pushes and their preview; `value` the
//! feasible set and the time to reach; `scenario` the evaluation's presets replayed.

mod clock;
mod history;
mod hold;
mod pushes;
mod scenario;
mod value;

use std::collections::VecDeque;
use std::sync::Arc;

pub use clock::{
    MAX_FRAME_DT_S, MAX_HOLDS_PER_UPDATE, RATE_WINDOW_S, SEARCH_FRAME_SHARE, SIM_FRAME_MS,
    SIM_FRAME_SHARE, SINGLE_STEP_S, SPEED_RANGE, SPEED_STEPS, clean_speed, speed_step, speed_text,
};
pub use history::{GaitChange, HISTORY_S, SAMPLE_EVERY_HOLDS, Sample, VALUE_EVERY_SAMPLES, World};
pub use pushes::{PushPreview, PushRecord, PushSpec};
pub use scenario::ScenarioProgress;
pub use value::{FEASIBILITY_EVERY_SAMPLES, Feasibility};

use super::error::ControllerError;
use super::plugins::{
    ControllerFactory, ControllerKind, ControllerSetup, LiveController, Pi0Live, SwitchDecision,
    ValueModel,
};
use crate::eval::Scenario;
use crate::gait::{Gait, Library};
use crate::walker::{Fall, Params, Sim, State};

/// Whether the clock runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunMode {
    /// The simulation advances with the wall clock.
    Running,
    /// The simulation is stopped.
    Paused,
}

/// Something the UI asks for; applied at the start of the next [`SimHarness::update`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Action {
    /// Start the clock.
    Play,
    /// Stop the clock.
    Pause,
    /// Start the clock if stopped, stop it if running.
    TogglePlay,
    /// Advance [`SINGLE_STEP_S`] and pause.
    Step,
    /// Back to the fixed point of the reset gait.
    Reset,
    /// Reset on gait β (also the new reset gait).
    ResetAt(f64),
    /// Set the simulation speed (simulated seconds per wall second; clamped to [`SPEED_RANGE`] and rounded to two digits).
    SetSpeed(f64),
    /// Set the desired gait β* (rad).
    SetDesiredBeta(f64),
    /// Apply a push at the current state.
    Push(PushSpec),
    /// Replace the controller by one of this kind.
    SelectController(ControllerKind),
    /// Start the scenario of this index in [`SimHarness::scenarios`].
    StartScenario(usize),
    /// Stop the running scenario (the simulation goes on).
    StopScenario,
}

/// Why an action was refused or failed, for the status line.
#[derive(Clone, Debug, PartialEq)]
pub struct Notice {
    /// Simulated time of the notice (s).
    pub t: f64,
    /// The message.
    pub text: String,
    /// Whether it reports an error (else a refusal or information).
    pub is_error: bool,
}

/// The live simulation: walker, controller, histories, queued actions.
pub struct SimHarness {
    library: Arc<Library>,
    betas: Vec<f64>,
    scenarios: Vec<Scenario>,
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
    /// Samples since the last one with a value (see [`VALUE_EVERY_SAMPLES`]).
    samples_since_value: usize,
    reset_beta: f64,
    beta_star: f64,
    last_u: f64,
    queue: Vec<Action>,
    history: VecDeque<Sample>,
    world: World,
    switches: VecDeque<GaitChange>,
    scenario: Option<ScenarioProgress>,
    last_push: Option<PushRecord>,
    pushes_applied: usize,
    notice: Option<Notice>,
    /// The last two gaits asked for (the plots' active β and the slice's β*, which may
    /// differ), newest first.
    gait_cache: [Option<Gait>; 2],
    feasibility: Option<Feasibility>,
    /// The snapshot at the last push's `x⁺`.
    feasibility_at_push: Option<Feasibility>,
    samples_since_feasibility: usize,
    segment: u64,
}

impl SimHarness {
    /// A harness on `library`, walking gait `beta` under π0 (register other controllers
    /// afterwards). Fails only if `beta` is outside the library.
    pub fn new(library: Arc<Library>, beta: f64) -> Result<Self, ControllerError> {
        let betas = library.betas();
        let scenarios = crate::eval::presets(&library);
        let gait = library.gait(beta)?;
        let controller: Box<dyn LiveController> = Box::new(Pi0Live::new(library.clone(), beta)?);
        let sim = Sim::new(library.params(), library.sim_config(), gait.fixed_point);
        let mut h = Self {
            library,
            betas,
            scenarios,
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
            samples_since_value: 0,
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
            gait_cache: [Some(gait), None],
            feasibility: None,
            feasibility_at_push: None,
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
    /// which may depend on it. A controller that cannot be rebuilt falls back to π0, and
    /// the notice says so.
    pub fn set_value_model(&mut self, value: Option<ValueModel>) {
        self.value = value;
        self.value_generation += 1;
        let kind = self.kind;
        if let Err(e) = self.rebuild_controller(kind) {
            self.note(format!("{}: {e}; using π0", kind.label()), true);
            if let Err(e) = self.rebuild_controller(ControllerKind::Pi0) {
                self.note(format!("π0: {e}"), true);
            }
        }
        self.refresh_feasibility();
    }

    /// The loaded value model, if any.
    pub fn value_model(&self) -> Option<&ValueModel> {
        self.value.as_ref()
    }

    /// Increases whenever the value model changes (cache key for the slice panel).
    pub fn value_generation(&self) -> u64 {
        self.value_generation
    }

    // ---- reading -------------------------------------------------------------------

    /// The gait library.
    pub fn library(&self) -> &Arc<Library> {
        &self.library
    }

    /// Physical parameters of the walker.
    pub fn params(&self) -> &Params {
        &self.sim.params
    }

    /// The simulation.
    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    /// Current state `(q1, q2, dq1, dq2)` (rad, rad/s).
    pub fn state(&self) -> State {
        self.sim.x
    }

    /// The fall that stopped the simulation, if any.
    pub fn fall(&self) -> Option<Fall> {
        self.sim.fall
    }

    /// Whether the clock runs.
    pub fn mode(&self) -> RunMode {
        self.mode
    }

    /// Which controller drives the walker.
    pub fn controller_kind(&self) -> ControllerKind {
        self.kind
    }

    /// The gait the controller stabilises now.
    pub fn active_beta(&self) -> f64 {
        self.controller.active_beta().unwrap_or(self.beta_star)
    }

    /// The desired gait β* (rad).
    pub fn desired_beta(&self) -> f64 {
        self.beta_star
    }

    /// The gait a reset returns to (rad).
    pub fn reset_beta(&self) -> f64 {
        self.reset_beta
    }

    /// The controller's last gait-switching decision, if it makes them.
    pub fn last_decision(&self) -> Option<SwitchDecision> {
        self.controller.last_decision()
    }

    /// Torque applied over the last hold (N m).
    pub fn last_torque(&self) -> f64 {
        self.last_u
    }

    /// The latest notice for the status line, if any.
    pub fn notice(&self) -> Option<&Notice> {
        self.notice.as_ref()
    }

    /// The gait `β` (the last two asked for are cached: the library interpolates a whole
    /// orbit), for orbit overlays and the slice's velocities.
    pub fn gait(&mut self, beta: f64) -> Option<&Gait> {
        let hit = |g: &Option<Gait>| g.as_ref().is_some_and(|g| g.beta == beta);
        if !hit(&self.gait_cache[0]) {
            if hit(&self.gait_cache[1]) {
                self.gait_cache.swap(0, 1);
            } else {
                let gait = self.library.gait(beta).ok()?;
                self.gait_cache[1] = self.gait_cache[0].replace(gait);
            }
        }
        self.gait_cache[0].as_ref()
    }

    // ---- acting --------------------------------------------------------------------

    /// Queues an action for the next update.
    pub fn queue(&mut self, action: Action) {
        self.queue.push(action);
    }

    /// Applies one action; returns the holds of a single step it asks for.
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
                return Some(self.single_step_holds());
            }
            Action::Reset => {
                self.scenario = None;
                self.reset_to(self.reset_beta, None);
            }
            Action::ResetAt(beta) => {
                self.scenario = None;
                self.reset_to(beta, None);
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
            Action::StartScenario(index) => self.start_scenario(index),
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
        self.controller.set_desired(self.beta_star);
        if self
            .feasibility
            .as_ref()
            .is_some_and(|f| f.desired.0 != self.beta_star)
        {
            // β* moved: its margin at the snapshot's state, without waiting for the periodic one.
            self.refresh_feasibility();
        }
    }

    /// The controller of `kind` on gait `beta` with desired gait `beta_star`.
    fn build_controller(
        &self,
        kind: ControllerKind,
        beta: f64,
        beta_star: f64,
    ) -> Result<Box<dyn LiveController>, ControllerError> {
        let Some((_, factory)) = self.factories.iter().find(|(k, _)| *k == kind) else {
            return Err(ControllerError::Unavailable);
        };
        factory(&ControllerSetup {
            library: &self.library,
            beta,
            beta_star,
            value: self.value.as_ref(),
        })
    }

    fn rebuild_controller(&mut self, kind: ControllerKind) -> Result<(), ControllerError> {
        self.controller = self.build_controller(kind, self.active_beta(), self.beta_star)?;
        self.kind = kind;
        Ok(())
    }

    /// Back to gait `beta` (clamped to the library), at its fixed point or at `x0`.
    fn reset_to(&mut self, beta: f64, x0: Option<[f64; 4]>) {
        let (lo, hi) = self.library.range();
        let beta = if beta.is_finite() {
            beta.clamp(lo, hi)
        } else {
            self.reset_beta
        };
        let gait = match self.library.gait(beta) {
            Ok(g) => g,
            Err(e) => {
                self.note(format!("cannot reset on β = {beta}: {e}"), true);
                return;
            }
        };
        self.reset_beta = beta;
        self.beta_star = beta;
        let x0 = x0.map_or(gait.fixed_point, State::from);
        self.sim = Sim::new(self.library.params(), self.library.sim_config(), x0);
        self.gait_cache = [Some(gait), None];
        self.accumulator_s = 0.0;
        self.rate_window.clear();
        self.holds_since_sample = 0;
        self.samples_since_value = 0;
        self.last_u = 0.0;
        self.history.clear();
        self.world = World::default();
        self.switches.clear();
        self.last_push = None;
        self.pushes_applied = 0;
        self.feasibility_at_push = None;
        self.notice = None;
        // The controller starts on the reset gait; π0 if its kind cannot (and the notice
        // says why).
        match self.build_controller(self.kind, beta, beta) {
            Ok(c) => self.controller = c,
            Err(e) => {
                let label = self.kind.label();
                match Pi0Live::new(self.library.clone(), beta) {
                    Ok(c) => {
                        self.controller = Box::new(c);
                        self.kind = ControllerKind::Pi0;
                        self.note(format!("{label}: {e}; using π0"), true);
                    }
                    Err(e0) => self.note(format!("{label}: {e}; π0: {e0}"), true),
                }
            }
        }
        self.record_sample();
        self.refresh_feasibility();
    }
}
