//! Loading the value function for the subcommands that need one.

use std::path::PathBuf;
use std::sync::Arc;

use gaitreach::control::{Calibration, SharedValue};
use gaitreach::reach::learned::LearnedValue;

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
    /// Gait library file (default: the embedded one).
    #[arg(long)]
    pub gaits: Option<PathBuf>,
}

/// The learned value function: the embedded asset, or `value.json` (with `value.bin`
/// beside it) at `path`. Returns it with a short identity for provenance records.
pub fn load_value(path: Option<&PathBuf>) -> anyhow::Result<(SharedValue, String)> {
    let lv = match path {
        None => LearnedValue::embedded()
            .map_err(|e| anyhow::anyhow!("the embedded value asset is broken: {e}"))?,
        Some(p) => {
            LearnedValue::from_path(p).map_err(|e| super::usage(format!("{}: {e}", p.display())))?
        }
    };
    let prov = &lv.meta().provenance;
    let id = format!(
        "{} ({}, commit {}, {} iterations)",
        path.map_or("assets/value.json".to_string(), |p| p.display().to_string()),
        prov.config_name,
        prov.commit,
        prov.iterations
    );
    Ok((Arc::new(lv), id))
}

/// The calibration: the embedded asset, a file, or none (δ = 0).
pub fn load_calibration(path: Option<&PathBuf>, horizon: f64) -> anyhow::Result<Calibration> {
    match path {
        None => Calibration::embedded()
            .map_err(|e| anyhow::anyhow!("the embedded calibration is broken: {e}")),
        Some(p) if p.as_os_str() == "none" => Ok(Calibration::uncalibrated(horizon)),
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| super::usage(format!("cannot read {}: {e}", p.display())))?;
            Calibration::from_json(&text).map_err(|e| super::usage(format!("{}: {e}", p.display())))
        }
    }
}
