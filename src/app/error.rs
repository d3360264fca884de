//! The app's errors, each one message that names its subject once: why the app could not
//! start, why a controller cannot be built, why a weights file was refused.

use thiserror::Error;

use crate::control::calibration::CalibrationError;
use crate::gait::LibraryError;
use crate::reach::learned::asset::AssetError;

/// Why the app could not start.
#[derive(Debug, Error)]
pub enum StartError {
    /// The embedded gait library could not be loaded.
    #[error("embedded gait library: {0}")]
    Library(#[source] LibraryError),
    /// The controller of the start gait could not be built.
    #[error("the start gait: {0}")]
    Start(#[source] ControllerError),
}

/// Why a controller cannot be built (shown beside its label).
#[derive(Debug, Error)]
pub enum ControllerError {
    /// The controller is not compiled into this build.
    #[error("not available in this build")]
    Unavailable,
    /// The controller needs a value function and none is loaded.
    #[error("OSP needs a value function: load weights first")]
    NoValueFunction,
    /// The gait is not available from the library.
    #[error(transparent)]
    Gait(#[from] LibraryError),
    /// Any other build error of the controller registry.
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
    /// The embedded value asset could not be read.
    #[error("embedded value asset: {0}")]
    Value(#[source] AssetError),
    /// The embedded calibration could not be read.
    #[error("embedded calibration: {0}")]
    Calibration(#[source] CalibrationError),
}

/// Why a [`super::WeightLoader`] refused a file's bytes; [`WeightsError`] adds the name.
#[derive(Debug, Error)]
pub enum LoaderError {
    /// The file is the JSON description, not the weights.
    #[error(
        "this is a JSON file: choose the weights file (value.bin) exported beside it by \
         `gaitreach export`"
    )]
    Json,
    /// The bytes are not a valid value asset.
    #[error(transparent)]
    Asset(#[from] AssetError),
    /// The embedded calibration could not be read.
    #[error("embedded calibration: {0}")]
    Calibration(#[source] CalibrationError),
}

/// Why "Load weights…" refused a file; the message names the file once.
#[derive(Debug, Error)]
pub enum WeightsError {
    /// No weight loader is installed in this build.
    #[error("this build has no weight loader yet")]
    NoLoader,
    /// The file is empty.
    #[error("{name}: the file is empty")]
    Empty {
        /// Name of the file.
        name: String,
    },
    /// The file exceeds the size limit.
    #[error("{name}: {size} bytes is more than the {limit_mb} MB limit")]
    TooLarge {
        /// Name of the file.
        name: String,
        /// Its size (bytes).
        size: usize,
        /// The limit (MB).
        limit_mb: usize,
    },
    /// The loader refused the bytes.
    #[error("{name}: {source}")]
    Refused {
        /// Name of the file.
        name: String,
        /// Why the loader refused it.
        source: LoaderError,
    },
    /// The model's horizon is not a positive finite number.
    #[error("{name}: the model's horizon {horizon} is not a positive number")]
    Horizon {
        /// Name of the file.
        name: String,
        /// The horizon the model declares (s).
        horizon: f64,
    },
    /// The model loads but does not behave like a value function of this library.
    #[error("{name}: {source}")]
    Implausible {
        /// Name of the file.
        name: String,
        /// The failed plausibility check.
        source: AssetError,
    },
}
