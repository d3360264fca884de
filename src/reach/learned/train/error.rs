//! What can go wrong in training, resuming, supervision and export, each with what to do.

use std::path::{Path, PathBuf};

use crate::gait::LibraryError;
use crate::reach::grid::GridFileError;
use crate::reach::learned::AssetError;

/// An error of the trainer, its checkpoints, its supervision grids or the export.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The training configuration is invalid.
    #[error("invalid training config: {0}")]
    Config(#[from] super::ConfigError),
    /// The requested backend cannot be used.
    #[error("training backend: {0}")]
    Backend(#[from] super::BackendError),
    /// Reading or writing a file failed.
    #[error("{what} {}: {source}", path.display())]
    Io {
        /// What was being done ("reading", "writing", ...).
        what: &'static str,
        /// The file concerned.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// Encoding or decoding JSON failed.
    #[error("{what}: {source}")]
    Json {
        /// What was being encoded or decoded.
        what: String,
        /// The underlying JSON error.
        #[source]
        source: serde_json::Error,
    },
    /// The value asset could not be built, read or written.
    #[error("value asset: {0}")]
    Asset(#[from] AssetError),
    /// The freshly exported asset fails to load back.
    #[error("the exported asset does not load: {0}")]
    ExportDoesNotLoad(AssetError),
    /// The gait library could not be loaded or queried.
    #[error("gait library: {0}")]
    Library(#[from] LibraryError),
    /// The optimiser state could not be saved or loaded; the message says why.
    #[error("optimiser record: {0}")]
    Optimiser(String),
    /// A resumed checkpoint lacks its optimiser state (`optim.bin`) and no fresh optimiser was allowed.
    #[error(
        "{} has no optimiser state (optim.bin): resuming would silently restart Adam's moment estimates; restore the file, or accept a fresh optimiser explicitly (`gaitreach train --resume DIR --fresh-optimizer`)",
        checkpoint.display()
    )]
    MissingOptimiser {
        /// The checkpoint folder.
        checkpoint: PathBuf,
    },
    /// The checkpoint's β range differs from the current gait library's.
    #[error("checkpoint was trained on another gait library (beta range differs)")]
    LibraryMismatch,
    /// The init value's architecture differs from this run's.
    #[error(
        "the init value {} has another architecture than this run (init {init:?}, run {run:?}); set width, layers, form, scale, horizon and intervals as the init value has them",
        path.display()
    )]
    InitMismatch {
        /// Path of the init value.
        path: PathBuf,
        /// Architecture of the init value.
        init: Box<crate::reach::learned::ValueArch>,
        /// Architecture of this run.
        run: Box<crate::reach::learned::ValueArch>,
    },
    /// The checkpoint holds no trained networks.
    #[error("checkpoint chain has no networks")]
    EmptyChain,
    /// The run folder has no checkpoint.
    #[error("no checkpoint in {} (expected {}/checkpoint/state.json)", run.display(), run.display())]
    NoCheckpoint {
        /// The run folder.
        run: PathBuf,
    },
    /// The run has sub-intervals left to train.
    #[error(
        "run in {} is not finished (sub-interval {interval} of {intervals}, iteration {iteration}); resume it with `gaitreach train --resume {}`",
        run.display(),
        run.display()
    )]
    NotFinished {
        /// The run folder.
        run: PathBuf,
        /// Current sub-interval.
        interval: usize,
        /// Number of sub-intervals.
        intervals: usize,
        /// Iterations done in the current sub-interval.
        iteration: u64,
    },
    /// A loss term became NaN or infinite.
    #[error("non-finite loss at iteration {iteration} (sub-interval {interval}): {losses:?}")]
    NonFiniteLoss {
        /// Iteration in the current sub-interval at which it happened.
        iteration: u64,
        /// Sub-interval being trained.
        interval: usize,
        /// The loss terms h1–h4 of that step.
        losses: [f64; 4],
    },
    /// A supervision grid file could not be read.
    #[error(
        "supervision grid {} (make it with `gaitreach grid --save-times ...`): {source}",
        path.display()
    )]
    SupervisionRead {
        /// Path of the grid file.
        path: PathBuf,
        /// The grid file error.
        #[source]
        source: GridFileError,
    },
    /// The supervision grids are unusable with this run; the message says why.
    #[error("supervision: {0}")]
    Supervision(String),
}

impl TrainError {
    /// An I/O error on `path` while doing `what` ("reading", "writing", ...).
    pub(crate) fn io(what: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.to_path_buf();
        move |source| Self::Io { what, path, source }
    }

    /// A JSON error while handling `what`.
    pub(crate) fn json(what: impl Into<String>) -> impl FnOnce(serde_json::Error) -> Self {
        let what = what.into();
        move |source| Self::Json { what, source }
    }
}
