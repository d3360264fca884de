//! Loading the value function for the subcommands that need one.

use std::path::PathBuf;

use gaitreach::control::{Calibration, SharedValue};

use super::walker::{Walker, WalkerArg};

/// The asset files a subcommand may take instead of the embedded ones.
#[derive(clap::Args, Debug, Default)]
pub struct AssetArgs {
    /// Value weights: a value.json with value.bin beside it (default: the embedded asset);
    /// `eval` also takes a grid file (`gaitreach grid`, one gait only) or `none`.
    #[arg(long)]
    pub value: Option<PathBuf>,
    /// Calibration file for δ(β) (default: the embedded one; `none` for δ = 0).
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Gait library file (default: the walker's).
    #[arg(long)]
    pub gaits: Option<PathBuf>,
    #[command(flatten)]
    pub walker: WalkerArg,
}

/// The learned value function of the walker (`--value` or the bundle's), with a short
/// identity for provenance records and the SHA-256 of its weights.
pub fn load_value(
    path: Option<&PathBuf>,
    walker: &Walker,
) -> anyhow::Result<(SharedValue, String, String)> {
    walker.shared_value(path)
}

/// The calibration: the bundle's, a file, or none (δ = 0); checked against the value in
/// use (the SHA-256 of its weights) when one is given.
pub fn load_calibration(
    path: Option<&PathBuf>,
    horizon: f64,
    walker: &Walker,
    value_sha256: Option<&str>,
) -> anyhow::Result<Calibration> {
    walker.calibration(path, value_sha256, horizon)
}
