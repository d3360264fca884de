//! The points where the learned value function, OSP, gait switching and the weight loader
//! plug into the app: a controller selector, controller factories, a shared value model.
//!
//! Nothing here knows about egui. The app ships with π0 only; the other controller kinds
//! are listed but unavailable until a factory is registered with
//! [`super::SimHarness::register_controller`] (or [`super::AppConfig::controllers`]).

use std::sync::Arc;

use super::error::{ControllerError, LoaderError};
pub use crate::control::SharedValue;
use crate::control::registry::{self, Setup};
use crate::control::{Calibration, Controller, ControllerSpec, IoLin, Observation};
use crate::gait::Library;
use crate::walker::State;

/// A loaded value model: the function, its calibration and a label for the UI.
#[derive(Clone)]
pub struct ValueModel {
    /// Shown in the UI ("embedded", a file name, "synthetic …").
    pub name: String,
    /// The value function `V(t, x; β)` itself, shared with the controllers.
    pub function: SharedValue,
    /// The calibrated level `δ(β)` (the BRT used for decisions is `{V(T, x; β) ≤ δ(β)}`),
    /// the same file the gait-switching controller is given; `None` means δ = 0.
    pub calibration: Option<Calibration>,
    /// How to build `function` again elsewhere (the web page's slice worker builds its own
    /// copy from it); `None`: it cannot be, and the slice is computed on the page alone.
    pub source: Option<ValueSource>,
}

/// Where a value model's function comes from, enough to build it again (bit for bit).
#[derive(Clone, Debug, PartialEq)]
pub enum ValueSource {
    /// The embedded learned value.
    Embedded,
    /// A weights file (`value.bin` bytes) that the embedded `value.json` describes.
    Weights(Arc<[u8]>),
    /// [`super::SyntheticValue`] on the embedded gait library: `(horizon, rate)`.
    Synthetic(f64, f64),
    /// A walker bundle's value: its `value.json` text, `value.bin` bytes and the bundle's
    /// `gaits.json` text (the target `l(x; β)` of the value is that library's).
    Files {
        /// `value.json`.
        value_json: Arc<str>,
        /// `value.bin`.
        value_bin: Arc<[u8]>,
        /// `gaits.json`.
        gaits_json: Arc<str>,
    },
}

impl ValueModel {
    /// A model named `name` with no calibration (δ = 0) and no recipe.
    pub fn new(name: impl Into<String>, function: SharedValue) -> Self {
        Self {
            name: name.into(),
            function,
            calibration: None,
            source: None,
        }
    }

    /// The model with the recipe of its function ([`ValueSource`]).
    pub fn with_source(mut self, source: ValueSource) -> Self {
        self.source = Some(source);
        self
    }

    /// The model with the calibration `δ(β)` of its function.
    pub fn with_calibration(mut self, calibration: Calibration) -> Self {
        self.calibration = Some(calibration);
        self
    }

    /// `δ(β)` (0 without a calibration; a non-finite calibration reads as 0).
    pub fn delta(&self, beta: f64) -> f64 {
        let d = self.calibration.as_ref().map_or(0.0, |c| c.delta(beta));
        if d.is_finite() { d } else { 0.0 }
    }

    /// The horizon `T`, or 0 for a model that reports a non-finite or negative one.
    pub fn horizon(&self) -> f64 {
        let t = self.function.horizon();
        if t.is_finite() && t > 0.0 { t } else { 0.0 }
    }
}

impl std::fmt::Debug for ValueModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ValueModel")
            .field("name", &self.name)
            .field("horizon", &self.function.horizon())
            .finish_non_exhaustive()
    }
}

/// Turns the bytes of a weights file into a value model, or says why not. Registered by the
/// lead (the learned-value loader); the app calls it on "Load weights…" and keeps the
/// running model when it fails.
pub type WeightLoader = Arc<dyn Fn(&str, &[u8]) -> Result<ValueModel, LoaderError> + Send + Sync>;

/// The controller selector, in order of preference for the default.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ControllerKind {
    /// One-step predictive control with gait switching as the paper writes Algorithm 1
    /// (`SwitchPolicy::SmallestMargin`).
    OspSwitching,
    /// The same with the nearest-feasible policy (`SwitchPolicy::NearestFeasible`): β* when
    /// feasible, else the feasible gait nearest it, so a far β* is approached through the
    /// gaits in between. The default once wired.
    OspSwitchingNearest,
    /// One-step predictive control on one gait; a new β* is taken at the next foot strike
    /// without a feasibility check.
    OspFixed,
    /// π0: input-output linearisation (always available).
    Pi0,
}

impl ControllerKind {
    /// In order of preference: the default follows β* whenever it is feasible and walks
    /// towards it through feasible gaits otherwise; the paper's rule stays selectable.
    pub const ALL: [ControllerKind; 4] = [
        ControllerKind::OspSwitchingNearest,
        ControllerKind::OspSwitching,
        ControllerKind::OspFixed,
        ControllerKind::Pi0,
    ];

    /// Its name in the controller registry.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::OspSwitching => "osp-switch",
            ControllerKind::OspSwitchingNearest => "osp-switch-nearest",
            ControllerKind::OspFixed => "osp",
            ControllerKind::Pi0 => "io",
        }
    }

    /// Its entry in the controller registry (the app builds through it).
    pub fn spec(self) -> Result<&'static ControllerSpec, ControllerError> {
        Ok(registry::require(self.name())?)
    }

    /// The registry's label.
    pub fn label(self) -> &'static str {
        self.spec().map_or(self.name(), |s| s.label)
    }
}

/// What a factory gets to build a controller.
pub struct ControllerSetup<'a> {
    /// The gait library the controller walks with.
    pub library: &'a Arc<Library>,
    /// The gait to stabilise from the start (the reset gait).
    pub beta: f64,
    /// The desired gait β*.
    pub beta_star: f64,
    /// The loaded value model, if any (OSP needs one; a factory may refuse without it).
    pub value: Option<&'a ValueModel>,
}

/// What gait switching did with β* at its last decision.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SwitchDecision {
    /// Time of the decision (s).
    pub t: f64,
    /// The desired gait β* (rad).
    pub desired: f64,
    /// The gait the controller is tracking after the decision (rad).
    pub selected: f64,
    /// β* was infeasible (`V(T, x; β*) > δ`) and another gait was picked.
    pub refused: bool,
    /// No gait was feasible (`B_feas(x)` empty): stability is not ensured.
    pub none_feasible: bool,
}

/// A controller the app can drive live: the library's [`Controller`] (β* reaches it
/// through [`Controller::set_desired`]) plus what the panels show of its decisions.
pub trait LiveController: Controller {
    /// The last gait-switching decision, for controllers that make them.
    fn last_decision(&self) -> Option<SwitchDecision> {
        None
    }
    /// Pauses (or resumes) the controller's expensive search, for the rest of a frame
    /// whose CPU budget is spent (see [`crate::control::Osp::pause_search`]); the
    /// controller keeps acting, cheaply. Nothing to pause by default.
    fn pause_search(&mut self, _paused: bool) {}
}

/// Builds a controller for the app, or says why it cannot (shown to the user).
pub type ControllerFactory = Arc<
    dyn Fn(&ControllerSetup<'_>) -> Result<Box<dyn LiveController>, ControllerError> + Send + Sync,
>;

/// π0 live: IO linearisation of the gait β; a new β* takes effect at the next foot strike,
/// with no feasibility check (the baseline).
pub struct Pi0Live {
    library: Arc<Library>,
    io: IoLin,
    active: f64,
    pending: f64,
}

impl Pi0Live {
    /// π0 on gait `beta`; refused when `beta` lies outside the library's range.
    pub fn new(library: Arc<Library>, beta: f64) -> Result<Self, ControllerError> {
        // Not clamped: a β outside the library is refused here, as before.
        library.gait(beta)?;
        let io = registry::io(&Setup::new(library.clone(), beta))?;
        Ok(Self {
            library,
            io,
            active: beta,
            pending: beta,
        })
    }

    /// The factory registered for [`ControllerKind::Pi0`].
    pub fn factory() -> ControllerFactory {
        Arc::new(|s: &ControllerSetup<'_>| {
            let mut c = Pi0Live::new(s.library.clone(), s.beta)?;
            c.set_desired(s.beta_star);
            Ok(Box::new(c) as Box<dyn LiveController>)
        })
    }
}

impl Controller for Pi0Live {
    fn control(&mut self, obs: &Observation) -> f64 {
        self.io.control(obs)
    }

    fn on_impact(&mut self, _post: &State, _step: usize) {
        if self.pending != self.active
            && let Ok(io) = registry::io(&Setup::new(self.library.clone(), self.pending))
        {
            self.io = io;
            self.active = self.pending;
        }
    }

    fn active_beta(&self) -> Option<f64> {
        Some(self.active)
    }

    /// β* is taken at the next foot strike, without a check.
    fn set_desired(&mut self, beta: f64) -> bool {
        let (lo, hi) = self.library.range();
        if beta.is_finite() {
            self.pending = beta.clamp(lo, hi);
        }
        true
    }

    fn name(&self) -> &'static str {
        "pi0"
    }
}

impl LiveController for Pi0Live {}
