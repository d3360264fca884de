//! `gaitreach export`: a finished training run → `assets/value.bin` + `assets/value.json`
//! (architecture, provenance, final loss residuals on fresh samples, quality figures).

use std::path::PathBuf;

use anyhow::Context;
use gaitreach::gait::Library;
use gaitreach::reach::learned::asset::chain_to_bytes;
use gaitreach::reach::learned::quality::quality;
use gaitreach::reach::learned::target_batch::TargetCache;
use gaitreach::reach::learned::train::{backend_name, evaluate_residuals, load_finished};
use gaitreach::reach::learned::{AssetMeta, LearnedValue, Provenance};
use gaitreach::reach::{TARGET_RADIUS, TARGET_WEIGHTS};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The run directory (as given to `train --out`).
    #[arg(long)]
    from: PathBuf,
    /// Destination folder; writes value.bin and value.json there.
    #[arg(long, default_value = "assets")]
    to: PathBuf,
    /// Gait β of the test-grid BRT figure.
    #[arg(long, default_value_t = 0.13)]
    test_beta: f64,
    /// A note recorded in value.json.
    #[arg(long, default_value = "")]
    note: String,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let (state, chain) = load_finished(&a.from).map_err(|e| super::usage(format!("{e:#}")))?;
    let lib = Library::embedded()?;
    let target = TargetCache::new(lib.clone(), TARGET_WEIGHTS, TARGET_RADIUS);
    let residuals = evaluate_residuals(
        &chain.nets,
        &state.arch,
        &state.config,
        &target,
        &lib.params(),
        0xe7a1,
    );
    let config_text = std::fs::read_to_string(a.from.join("config.toml")).unwrap_or_default();
    let command = config_text
        .lines()
        .find_map(|l| l.strip_prefix("# command: "))
        .unwrap_or("")
        .to_string();
    let commit = config_text
        .lines()
        .find_map(|l| l.strip_prefix("# commit: "))
        .unwrap_or("")
        .to_string();
    let bytes = chain_to_bytes(chain)?;
    let mut meta = AssetMeta::new(
        state.arch.clone(),
        Provenance {
            command,
            export_command: super::command_line(),
            commit: if commit.is_empty() {
                super::git_commit()
            } else {
                commit
            },
            config_name: state.config.name.clone(),
            config: config_text,
            iterations: state.total_iterations,
            wall_s: state.wall_s,
            backend: backend_name().to_string(),
            final_losses: residuals,
            quality: serde_json::Value::Null,
            note: a.note.clone(),
        },
    );
    // Score what we ship through the loader that reads it.
    let value = LearnedValue::from_bytes(&serde_json::to_string(&meta)?, &bytes)
        .context("the exported asset does not load")?;
    let q = quality(&value, &lib, a.test_beta);
    meta.provenance.quality = serde_json::to_value(&q)?;
    std::fs::create_dir_all(&a.to)?;
    let bin = a.to.join("value.bin");
    let json = a.to.join("value.json");
    for (path, data) in [
        (&bin, bytes),
        (&json, serde_json::to_string_pretty(&meta)?.into_bytes()),
    ] {
        let tmp = path.with_extension("tmp");
        std::fs::write(&tmp, data).with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    }
    println!(
        "wrote {} and {}: {} iterations, {:.0} s training",
        bin.display(),
        json.display(),
        state.total_iterations,
        state.wall_s
    );
    println!("residuals on fresh samples:");
    for (k, v) in &meta.provenance.final_losses {
        println!("  {k}: {v:.5}");
    }
    println!(
        "(a) orbit samples inside BRT: {}/{} (max V(T) {:.4})",
        q.orbit_inside, q.orbit_samples, q.orbit_max_value
    );
    println!(
        "(b) test grid inside BRT of beta {}: {:.2} % of {} (paper 13.74 %; target set alone {:.2} %)",
        q.test_beta,
        100.0 * q.grid_fraction_inside,
        q.grid_states,
        100.0 * q.grid_fraction_in_target
    );
    Ok(())
}
