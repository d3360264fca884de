//! `gaitreach gaits`: regenerate the gait library.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use gaitreach::bundle::files;
use gaitreach::gait::optimise::{OBJECTIVE, OptimiseConfig, build_library};
use gaitreach::gait::{GaitProvenance, Library};
use gaitreach::walker::WalkerSpec;
use indicatif::{ProgressBar, ProgressStyle};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The walker: a bundle folder holding walker.toml (the library is written beside it),
    /// or a walker file. Default: the embedded paper walker (assets/walker.toml).
    #[arg(long, value_name = "DIR|FILE")]
    walker: Option<PathBuf>,
    /// Number of gaits, evenly spaced over the walker's β range (endpoints included).
    /// Default: the walker file's `gaits.count`.
    #[arg(long)]
    count: Option<usize>,
    /// Where to write the library (default: DIR/gaits.json for a bundle folder,
    /// assets/gaits.json otherwise).
    #[arg(long)]
    out: Option<PathBuf>,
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

/// The walker file's text and where the library goes by default.
fn walker_text(a: &Args) -> anyhow::Result<(String, PathBuf)> {
    let Some(p) = &a.walker else {
        return Ok((
            gaitreach::walker::spec::EMBEDDED_WALKER.to_string(),
            PathBuf::from("assets/gaits.json"),
        ));
    };
    let (file, out) = if p.is_dir() {
        (p.join(files::WALKER), p.join(files::GAITS))
    } else {
        let dir = p.parent().unwrap_or(std::path::Path::new("."));
        (p.clone(), dir.join(files::GAITS))
    };
    let text = std::fs::read_to_string(&file)
        .map_err(|e| super::usage(format!("cannot read {}: {e}", file.display())))?;
    Ok((text, out))
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let (text, default_out) = walker_text(&a)?;
    let spec = WalkerSpec::from_toml(&text).map_err(|e| {
        super::usage(format!(
            "{}: {e}",
            a.walker
                .as_ref()
                .map_or("assets/walker.toml".into(), |p| p.display().to_string())
        ))
    })?;
    let out = a.out.clone().unwrap_or(default_out);
    let mut cfg = OptimiseConfig {
        max_iters: a.iters,
        w_dy: a.w_dy,
        w_reg: a.w_reg,
        ..OptimiseConfig::for_walker(&spec)
    };
    if let Some(n) = a.count {
        if n < 2 {
            return Err(super::usage("--count must be at least 2"));
        }
        cfg.count = n;
    }
    let bar = ProgressBar::new(cfg.count as u64);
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
        walker_sha256: WalkerSpec::sha256(&text),
    };
    let mut file = build_library(&cfg, provenance, &|n| bar.inc(n as u64)).map_err(|e| {
        super::usage(format!(
            "gait optimisation failed for walker {:?}: {e}",
            spec.name
        ))
    })?;
    bar.finish();
    file.generator.wall_time_s = start.elapsed().as_secs_f64();
    // Validate what we write with the same loader that reads it.
    let lib = Library::from_file(file).context("the optimiser produced an invalid library")?;
    let text = serde_json::to_string(&lib.file)?;
    let tmp = out.with_extension("json.tmp");
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, &out).with_context(|| format!("writing {}", out.display()))?;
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
        out.display(),
        lib.file.generator.wall_time_s
    );
    Ok(())
}
