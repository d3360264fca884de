//! What can go wrong in training, resuming, supervision and export, each with what to do.

use std::path::{Path, PathBuf};

use crate::gait::LibraryError;
use crate::reach::grid::GridFileError;
use crate::reach::learned::AssetError;

/// An error of the trainer, its checkpoints, its supervision grids or the export.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("invalid training config: {0}")]
    Config(#[from] super::ConfigError),
    #[error("training backend: {0}")]
    Backend(#[from] super::BackendError),
    #[error("{what} {}: {source}", path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{what}: {source}")]
    Json {
        what: String,
        #[source]
        source: serde_json::Error,
    },
    #[error("value asset: {0}")]
    Asset(#[from] AssetError),
    #[error("the exported asset does not load: {0}")]
    ExportDoesNotLoad(AssetError),
    #[error("gait library: {0}")]
    Library(#[from] LibraryError),
    #[error("optimiser record: {0}")]
    Optimiser(String),
    #[error(
        "{} has no optimiser state (optim.bin): resuming would silently restart Adam's moment estimates; restore the file, or accept a fresh optimiser explicitly (`gaitreach train --resume DIR --fresh-optimizer`)",
        checkpoint.display()
    )]
    MissingOptimiser { checkpoint: PathBuf },
    #[error("checkpoint was trained on another gait library (beta range differs)")]
    LibraryMismatch,
    #[error(
        "the init value {} has another architecture than this run (init {init:?}, run {run:?}); set width, layers, form, scale, horizon and intervals as the init value has them",
        path.display()
    )]
    InitMismatch {
        path: PathBuf,
        init: Box<crate::reach::learned::ValueArch>,
        run: Box<crate::reach::learned::ValueArch>,
    },
    #[error("checkpoint chain has no networks")]
    EmptyChain,
    #[error("no checkpoint in {} (expected {}/checkpoint/state.json)", run.display(), run.display())]
    NoCheckpoint { run: PathBuf },
    #[error(
        "run in {} is not finished (sub-interval {interval} of {intervals}, iteration {iteration}); resume it with `gaitreach train --resume {}`",
        run.display(),
        run.display()
    )]
    NotFinished {
        run: PathBuf,
        interval: usize,
        intervals: usize,
        iteration: u64,
    },
    #[error("non-finite loss at iteration {iteration} (sub-interval {interval}): {losses:?}")]
    NonFiniteLoss {
        iteration: u64,
        interval: usize,
        losses: [f64; 4],
    },
    #[error(
        "supervision grid {} (make it with `gaitreach grid --save-times ...`): {source}",
        path.display()
    )]
    SupervisionRead {
        path: PathBuf,
        #[source]
        source: GridFileError,
    },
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
