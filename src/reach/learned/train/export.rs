//! Export of a finished run: the asset (`value.bin` + `value.json`) with provenance, loss
//! residuals on fresh samples and the quality figures, scored through the loader that
//! reads it.

use std::path::{Path, PathBuf};

use super::{Result, TrainError};

use super::{backend_name, evaluate_residuals, load_finished};
use crate::gait::Library;
use crate::reach::learned::asset::{chain_to_bytes, sha256_hex};
use crate::reach::learned::quality::{Quality, quality};
use crate::reach::learned::target_batch::TargetCache;
use crate::reach::learned::{AssetMeta, LearnedValue, Provenance};
use crate::reach::{TARGET_RADIUS, TARGET_WEIGHTS};
use burn::prelude::Device;

/// What [`export_run`] wrote.
pub struct Exported {
    /// Path of the written weights, `to/value.bin`.
    pub bin: PathBuf,
    /// Path of the written metadata, `to/value.json`.
    pub json: PathBuf,
    /// The metadata written, weights hash and quality figures included.
    pub meta: AssetMeta,
    /// The quality figures measured on the exported value.
    pub quality: Quality,
    /// The exported value, loaded back through the asset loader.
    pub value: LearnedValue,
}

/// Writes `to/value.bin` and `to/value.json` from the finished run in `run`, trained for
/// the walker of `lib` (its walker file's SHA-256 is recorded in the provenance).
pub fn export_run(
    run: &Path,
    to: &Path,
    lib: &Library,
    test_beta: f64,
    export_command: &str,
    note: &str,
) -> Result<Exported> {
    let (state, chain) = load_finished(run)?;
    let target = TargetCache::new(lib.clone(), TARGET_WEIGHTS, TARGET_RADIUS);
    let residuals = evaluate_residuals(
        &chain.nets,
        &state.arch,
        &state.config,
        &target,
        &lib.params(),
        0xe7a1,
        // chain_from_record's device.
        &Device::flex(),
    );
    let config_text = std::fs::read_to_string(run.join("config.toml")).unwrap_or_default();
    let header = |key: &str| {
        config_text
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .unwrap_or("")
            .to_string()
    };
    let bytes = chain_to_bytes(chain)?;
    let mut meta = AssetMeta::new(
        state.arch.clone(),
        Provenance {
            command: header("# command: "),
            export_command: export_command.to_string(),
            commit: header("# commit: "),
            config_name: state.config.name.clone(),
            config: config_text.clone(),
            iterations: state.total_iterations,
            wall_s: state.wall_s,
            backend: trained_on(&state.backends),
            final_losses: residuals,
            quality: serde_json::Value::Null,
            note: note.to_string(),
            walker_sha256: lib.walker_sha256().to_string(),
        },
    );
    meta.weights_sha256 = Some(sha256_hex(&bytes));
    let meta_json = serde_json::to_string(&meta).map_err(TrainError::json("value metadata"))?;
    let value = LearnedValue::from_bytes_with_library(&meta_json, &bytes, lib.clone())
        .map_err(TrainError::ExportDoesNotLoad)?;
    let q = quality(&value, lib, test_beta);
    meta.provenance.quality =
        serde_json::to_value(&q).map_err(TrainError::json("quality figures"))?;
    std::fs::create_dir_all(to).map_err(TrainError::io("creating", to))?;
    let bin = to.join("value.bin");
    let json = to.join("value.json");
    let meta_pretty =
        serde_json::to_string_pretty(&meta).map_err(TrainError::json("value metadata"))?;
    for (path, data) in [(&bin, bytes), (&json, meta_pretty.into_bytes())] {
        let tmp = path.with_extension("tmp");
        std::fs::write(&tmp, data).map_err(TrainError::io("writing", &tmp))?;
        std::fs::rename(&tmp, path).map_err(TrainError::io("renaming to", path))?;
    }
    Ok(Exported {
        bin,
        json,
        meta,
        quality: q,
        value,
    })
}

/// The provenance's backend: the backends that trained the run, joined by `+` in order
/// (`flex+wgpu` for a run resumed on a GPU); checkpoints from before backends were recorded
/// name this build's default, as they always did.
fn trained_on(backends: &[super::Backend]) -> String {
    if backends.is_empty() {
        return backend_name().to_string();
    }
    backends
        .iter()
        .map(|b| b.name())
        .collect::<Vec<_>>()
        .join("+")
}
