//! `gaitreach export`: a finished training run → `assets/value.bin` + `assets/value.json`
//! (architecture, provenance, final loss residuals on fresh samples, quality figures).

use std::path::PathBuf;

use gaitreach::reach::learned::train::export_run;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The run directory (as given to `train --out`).
    #[arg(long)]
    from: PathBuf,
    /// Destination folder; writes value.bin and value.json there (default: the --walker
    /// bundle folder, else assets).
    #[arg(long)]
    to: Option<PathBuf>,
    /// Gait β of the test-grid BRT figure (default: the paper's 0.13, or the middle gait of
    /// a walker whose range does not hold it).
    #[arg(long)]
    test_beta: Option<f64>,
    #[command(flatten)]
    walker: super::walker::WalkerArg,
    /// A note recorded in value.json.
    #[arg(long, default_value = "")]
    note: String,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    if !a.from.is_dir() {
        return Err(super::usage(format!(
            "--from {}: no such run directory",
            a.from.display()
        )));
    }
    let walker = a.walker.open()?;
    let lib = walker.library(None)?;
    check_trained_for(&a.from, &walker.bundle.walker_sha256)?;
    let to = a.to.clone().unwrap_or_else(|| walker.path(""));
    let test_beta = a.test_beta.unwrap_or_else(|| default_beta(&lib));
    let e = export_run(
        &a.from,
        &to,
        &lib,
        test_beta,
        &super::command_line(),
        &a.note,
    )?;
    let p = &e.meta.provenance;
    println!(
        "wrote {} and {}: {} iterations, {:.0} s training",
        e.bin.display(),
        e.json.display(),
        p.iterations,
        p.wall_s
    );
    println!("residuals on fresh samples:");
    for (k, v) in &p.final_losses {
        println!("  {k}: {v:.5}");
    }
    let q = &e.quality;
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

/// The paper's β when the library holds it, else the library's middle gait.
pub fn default_beta(lib: &gaitreach::gait::Library) -> f64 {
    gaitreach::paper::evaluated_beta(&lib.betas()).unwrap_or(gaitreach::paper::BETA)
}

/// A run records the walker it was started for (`walker.sha256`, written by `train`);
/// exporting it for another walker is refused. Runs from before walker files have none.
fn check_trained_for(run: &std::path::Path, walker_sha256: &str) -> anyhow::Result<()> {
    let file = run.join(super::train::WALKER_STAMP);
    match std::fs::read_to_string(&file) {
        Ok(recorded) if recorded.trim() != walker_sha256 => Err(super::usage(format!(
            "{} was trained for another walker (walker SHA-256 {}) than the one given ({walker_sha256}); pass the --walker it was trained for",
            run.display(),
            recorded.trim()
        ))),
        _ => Ok(()),
    }
}
