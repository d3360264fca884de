//! `gaitreach gaits`: regenerate the gait library.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use gaitreach::gait::optimise::{OBJECTIVE, OptimiseConfig, build_library};
use gaitreach::gait::{GaitProvenance, Library};
use indicatif::{ProgressBar, ProgressStyle};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Number of gaits, evenly spaced over [0.072, 0.145] (endpoints included).
    #[arg(long, default_value_t = 21)]
    count: usize,
    /// Where to write the library.
    #[arg(long, default_value = "assets/gaits.json")]
    out: PathBuf,
    /// Nelder–Mead iterations per gait.
    #[arg(long, default_value_t = 400)]
    iters: u64,
    /// Weight of the post-impact output rate `dy+²` in the objective.
    #[arg(long, default_value_t = 0.05)]
    w_dy: f64,
    /// Weight of the smoothness term (distance to the neighbour gait).
    #[arg(long, default_value_t = 0.2)]
    w_reg: f64,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    if a.count < 2 {
        return Err(super::usage("--count must be at least 2"));
    }
    let cfg = OptimiseConfig {
        count: a.count,
        max_iters: a.iters,
        w_dy: a.w_dy,
        w_reg: a.w_reg,
        ..Default::default()
    };
    let bar = ProgressBar::new(a.count as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} gaits, eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let start = Instant::now();
    let provenance = GaitProvenance {
        command: super::command_line(),
        commit: super::git_commit(),
        objective: format!("{OBJECTIVE} (w_dy = {}, w_reg = {})", a.w_dy, a.w_reg),
        wall_time_s: 0.0,
    };
    let mut file = build_library(&cfg, provenance, &|n| bar.inc(n as u64))
        .map_err(|e| anyhow::anyhow!("gait optimisation failed: {e}"))?;
    bar.finish();
    file.generator.wall_time_s = start.elapsed().as_secs_f64();
    // Validate what we write with the same loader that reads it.
    let lib = Library::from_file(file).context("the optimiser produced an invalid library")?;
    let text = serde_json::to_string(&lib.file)?;
    let tmp = a.out.with_extension("json.tmp");
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, &a.out).with_context(|| format!("writing {}", a.out.display()))?;
    println!(
        "| β | θ | period (s) | peak u (N m) | saturated | spectral radius | dy+ | min GRF (N) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for g in lib.records() {
        println!(
            "| {:.5} | {:.5} | {:.4} | {:.3} | {:.1} % | {:.4} | {:.3} | {:.2} |",
            g.beta,
            g.theta,
            g.period,
            g.peak_torque,
            100.0 * g.saturated_fraction,
            g.spectral_radius,
            g.dy_post,
            g.min_grf
        );
    }
    println!(
        "wrote {} gaits to {} in {:.1} s",
        lib.records().len(),
        a.out.display(),
        lib.file.generator.wall_time_s
    );
    Ok(())
}
