//! The grid reference solver (native only): a semi-Lagrangian DP on exact characteristics of
//! the hybrid walker (impacts applied along them), its file format, and scoring of a value
//! function against a grid.
//!
//! Scheme and its justification: `solver` (the DP and storage), `walker_system` (the walker's
//! characteristics and the remap), `validation` (problems with known answers), `file`
//! (the binary format).

mod axes;
mod compare;
mod file;
mod image;
mod solver;
mod validation;
mod value;
mod walker_system;

use thiserror::Error;

pub use crate::reach::TargetIndex;
pub use axes::{Axes, lerp_cell};
pub use compare::{CompareOptions, Comparison, Confusion, SliceRaster, compare, slice_raster};
pub use file::{
    Band, Downsampled, FORMAT_VERSION, GridFile, GridFileError, GridHeader, MAGIC, Sparse,
};
pub use image::{Picture, comparison_picture, disagreement_panel, value_panel};
pub use solver::{
    Characteristic, Solution, SolveOptions, SolveProgress, SolveStats, System, solve,
};
pub use validation::{DoubleIntegrator, Speed1d};
pub use value::GridValue;
pub use walker_system::{Remap, WalkerSystem};

/// Invalid solver input.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum GridError {
    /// The problem's input is inconsistent; the message says how.
    #[error("invalid grid problem: {0}")]
    Invalid(String),
}

/// The scheme's name as written into grid files.
pub const SCHEME: &str = "semi-Lagrangian DP on exact characteristics (RK4 flow with impacts, \
                          controls held over each DP step, min of l along the path, \
                          multilinear interpolation, values capped)";

/// Axis names of walker grids.
pub const WALKER_AXES: [&str; 4] = ["q1", "q2", "dq1", "dq2"];

/// Default walker grid (the predecessor's).
pub const DEFAULT_SHAPE: [usize; 4] = [41, 81, 81, 81];
