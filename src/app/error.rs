//! The app's errors, each one message that names its subject once: why the app could not
//! start, why a controller cannot be built, why a weights file was refused.

use thiserror::Error;

use crate::control::calibration::CalibrationError;
use crate::gait::LibraryError;
use crate::reach::learned::asset::AssetError;

/// Why the app could not start.
#[derive(Debug, Error)]
pub enum StartError {
    #[error("embedded gait library: {0}")]
    Library(#[source] LibraryError),
    #[error("the start gait: {0}")]
    Start(#[source] ControllerError),
}

/// Why a controller cannot be built (shown beside its label).
#[derive(Debug, Error)]
pub enum ControllerError {
    #[error("not available in this build")]
    Unavailable,
    #[error("OSP needs a value function: load weights first")]
    NoValueFunction,
    #[error(transparent)]
    Gait(#[from] LibraryError),
    #[error(transparent)]
    Build(crate::control::BuildError),
}

impl From<crate::control::BuildError> for ControllerError {
    fn from(e: crate::control::BuildError) -> Self {
        use crate::control::BuildError as B;
        match e {
            B::NoValueFunction(_) => Self::NoValueFunction,
            B::Gait(g) => Self::Gait(g),
            e => Self::Build(e),
        }
    }
}

/// Why the embedded value model cannot be used (the app then runs π0 only).
#[derive(Debug, Error)]
pub enum EmbeddedError {
    #[error("embedded value asset: {0}")]
    Value(#[source] AssetError),
    #[error("embedded calibration: {0}")]
    Calibration(#[source] CalibrationError),
}

/// Why a [`super::WeightLoader`] refused a file's bytes; [`WeightsError`] adds the name.
#[derive(Debug, Error)]
pub enum LoaderError {
    #[error(
        "this is a JSON file: choose the weights file (value.bin) exported beside it by \
         `gaitreach export`"
    )]
    Json,
    #[error(transparent)]
    Asset(#[from] AssetError),
    #[error("embedded calibration: {0}")]
    Calibration(#[source] CalibrationError),
}

/// Why "Load weights…" refused a file; the message names the file once.
#[derive(Debug, Error)]
pub enum WeightsError {
    #[error("this build has no weight loader yet")]
    NoLoader,
    #[error("{name}: the file is empty")]
    Empty { name: String },
    #[error("{name}: {size} bytes is more than the {limit_mb} MB limit")]
    TooLarge {
        name: String,
        size: usize,
        limit_mb: usize,
    },
    #[error("{name}: {source}")]
    Refused { name: String, source: LoaderError },
    #[error("{name}: the model's horizon {horizon} is not a positive number")]
    Horizon { name: String, horizon: f64 },
    #[error("{name}: {source}")]
    Implausible { name: String, source: AssetError },
}
