//! `gaitreach export`: a finished training run → `assets/value.bin` + `assets/value.json`
//! (architecture, provenance, final loss residuals on fresh samples, quality figures).

use std::path::PathBuf;

use gaitreach::reach::learned::train::export_run;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The run directory (as given to `train --out`).
    #[arg(long)]
    from: PathBuf,
    /// Destination folder; writes value.bin and value.json there.
    #[arg(long, default_value = "assets")]
    to: PathBuf,
    /// Gait β of the test-grid BRT figure.
    #[arg(long, default_value_t = gaitreach::paper::BETA)]
    test_beta: f64,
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
    let e = export_run(&a.from, &a.to, a.test_beta, &super::command_line(), &a.note)?;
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
