//! The asset flags (`--value`, `--calibration`, `--gaits`, `--walker`) of the subcommands
//! that take the whole set; they load through [`super::walker::Walker`].

use std::path::PathBuf;

use super::walker::WalkerArg;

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
