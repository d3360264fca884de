//! Evaluation that reproduces the paper's Section V: the 6,600-state test grid, one
//! success definition for every controller, Wilson intervals, replayable experiment
//! scenarios, hand-written SVG plots and (native only) the parallel suite with its report.
//!
//! Plug-in points: a controller is a [`Factory`] `Fn(β) -> Result<Box<dyn Controller>>` under a
//! name ([`ControllerEntry`]); the suite evaluates any list of them and, given a
//! [`crate::reach::ValueFunction`], the BRT coverage and each controller's success inside
//! and outside the BRT.

mod grid;
#[cfg(not(target_arch = "wasm32"))]
mod registry;
#[cfg(not(target_arch = "wasm32"))]
mod report;
mod scenario;
mod stats;
mod success;
#[cfg(not(target_arch = "wasm32"))]
mod suite;
pub mod svg;
#[cfg(not(target_arch = "wasm32"))]
pub mod witness;

pub use grid::{Grid, GridSpec};
#[cfg(not(target_arch = "wasm32"))]
pub use registry::{ControllerEntry, builtin_controller, value_controller};
#[cfg(not(target_arch = "wasm32"))]
pub use report::{Limit, ReportExtras, SUCCESS_TEXT, hit_map, scenario_svg, write_report};
pub use scenario::{PUSH_0096, PUSH_0145, PushAt, Scenario, ScenarioRun, presets, run_scenario};
pub use stats::{Rate, wilson};
pub use success::{EntryPhase, Outcome, SuccessSpec, TargetProbe, evaluate_state, in_target};
#[cfg(not(target_arch = "wasm32"))]
pub use suite::{
    BrtSummary, ControllerResult, NmpcSummary, SuiteError, SuiteOptions, SuiteResult,
    run_experiments, run_suite,
};

use std::sync::Arc;

use crate::control::Controller;

/// Builds the controller that stabilises (or is commanded) gait β; a gait the library
/// cannot give is an error, never a silent stand-in controller.
pub type Factory =
    Arc<dyn Fn(f64) -> Result<Box<dyn Controller>, crate::control::BuildError> + Send + Sync>;
