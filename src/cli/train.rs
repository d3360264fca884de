//! `gaitreach train`: trains the Seq2seq value chain from a TOML config, resumable.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use gaitreach::gait::Library;
use gaitreach::reach::learned::train::{
    Backend, MissingOptimiser, TrainConfig, TrainOutcome, Trainer,
};
use indicatif::{ProgressBar, ProgressStyle};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Training config (TOML), e.g. configs/main.toml.
    #[arg(long, required_unless_present = "resume")]
    config: Option<PathBuf>,
    /// Run directory (checkpoints, loss log, config copy); default runs/<config name>.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue the run in this directory from its last checkpoint.
    #[arg(long, conflicts_with = "config")]
    resume: Option<PathBuf>,
    /// With --resume: go on with a fresh Adam when the checkpoint has no optimiser state
    /// (optim.bin); without it such a checkpoint is refused.
    #[arg(long, requires = "resume")]
    fresh_optimizer: bool,
    /// No progress bar (log lines on stderr every `log_every` iterations instead).
    #[arg(long)]
    quiet: bool,
    /// burn backend to train on: flex or ndarray (CPU), wgpu (GPU; build with `--features
    /// wgpu`). Default: flex (ndarray in an `ndarray` build). A run resumes on any backend.
    #[arg(long, value_name = "flex|ndarray|wgpu|cuda")]
    backend: Option<Backend>,
    #[command(flatten)]
    walker: super::walker::WalkerArg,
}

/// The file in a run folder naming the walker it trains for (its walker file's SHA-256).
pub const WALKER_STAMP: &str = "walker.sha256";

pub fn run(a: Args) -> anyhow::Result<()> {
    let backend = a.backend.unwrap_or_else(Backend::build_default);
    check_backend(backend)?;
    // burn loads an optimiser record on its default device (a GPU in a build with `wgpu`)
    // before Adam's moments follow their parameters to the training device; naming the
    // chosen backend as that default keeps a CPU run off the GPU.
    // SAFETY: no other thread exists yet in this process (clap parsing and the dispatch to
    // this subcommand spawn none; the Ctrl-C handler and rayon start below).
    unsafe { std::env::set_var("BURN_DEVICE", backend.name()) };
    let walker = a.walker.open()?;
    let lib = walker.library(None)?;
    let mut trainer = match (&a.resume, &a.config) {
        (Some(dir), _) => {
            check_stamp(dir, &walker)?;
            resume(&a, dir, lib, backend)?
        }
        (None, Some(path)) => start(&a, path, lib, &walker, backend)?,
        (None, None) => return Err(super::usage("give --config FILE or --resume DIR")),
    };
    let stop = stop_on_signal()?;
    eprintln!("training on {}", trainer.backend_description());
    let cfg = trainer.state.config.clone();
    let outcome = train_with_progress(&a, &mut trainer, &cfg, &stop)?;
    print_outcome(&a, &trainer, &cfg, outcome.clone());
    match outcome {
        TrainOutcome::Finished => Ok(()),
        // A stopped run is not a finished one: a caller (the pipeline, a script) must not
        // go on to export it.
        TrainOutcome::Stopped => Err(anyhow::anyhow!(
            "training stopped before its last iteration (checkpoint written)"
        )),
    }
}

/// Refuses a backend this build does not have, before the run directory is touched.
fn check_backend(backend: Backend) -> anyhow::Result<()> {
    if backend.compiled_in() {
        return Ok(());
    }
    // Not compiled in (or not offered): say so before touching the run directory.
    let why = backend
        .device()
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    Err(super::usage(format!(
        "--backend {backend}: {why} (this build has: {})",
        Backend::available()
            .iter()
            .map(|b| b.name())
            .collect::<Vec<_>>()
            .join(", ")
    )))
}

/// `--resume DIR`: the run in `dir` from its last checkpoint.
fn resume(a: &Args, dir: &Path, lib: Library, backend: Backend) -> anyhow::Result<Trainer> {
    let missing = if a.fresh_optimizer {
        MissingOptimiser::Restart
    } else {
        MissingOptimiser::Refuse
    };
    let t = Trainer::resume_on(dir, lib, missing, backend)
        .with_context(|| format!("resuming {}", dir.display()))?;
    if t.fresh_optimiser {
        eprintln!(
            "warning: {} had no optimiser state; Adam restarts with zero moments (--fresh-optimizer)",
            dir.display()
        );
    }
    Ok(t)
}

/// `--config FILE`: a new run in `--out` (default runs/<config name>), the config copied
/// there with the command and commit on top.
fn start(
    a: &Args,
    path: &Path,
    lib: Library,
    walker: &super::walker::Walker,
    backend: Backend,
) -> anyhow::Result<Trainer> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| super::usage(format!("cannot read {}: {e}", path.display())))?;
    let mut cfg = TrainConfig::from_toml(&text)
        .map_err(|e| super::usage(format!("bad config {}: {e}", path.display())))?;
    // The walker's training domain, unless the config names one (it must then agree).
    let domain = walker.bundle.spec.training_domain;
    for (name, given, want) in [
        ("domain_lo", &mut cfg.domain_lo, domain.lo),
        ("domain_hi", &mut cfg.domain_hi, domain.hi),
    ] {
        match given {
            Some(g) if *g != want => {
                return Err(super::usage(format!(
                    "{}: {name} = {g:?}, but the walker's training_domain has {want:?}; drop it from the config or change the walker file",
                    path.display()
                )));
            }
            _ => *given = Some(want),
        }
    }
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(&cfg.name));
    let text = format!(
        "# command: {}\n# commit: {}\n{text}",
        super::command_line(),
        super::git_commit()
    );
    let trainer = Trainer::new_on(cfg, &text, &out, lib, backend)?;
    super::write_file(&out.join(WALKER_STAMP), &walker.bundle.walker_sha256)?;
    Ok(trainer)
}

/// A run resumes only for the walker it was started for.
fn check_stamp(dir: &Path, walker: &super::walker::Walker) -> anyhow::Result<()> {
    match std::fs::read_to_string(dir.join(WALKER_STAMP)) {
        Ok(s) if s.trim() != walker.bundle.walker_sha256 => Err(super::usage(format!(
            "{} trains for another walker (walker SHA-256 {}); pass the --walker it was started with",
            dir.display(),
            s.trim()
        ))),
        _ => Ok(()),
    }
}

/// A flag that Ctrl-C or SIGTERM raises: the trainer checkpoints and stops.
fn stop_on_signal() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst))
            .context("installing the Ctrl-C/SIGTERM handler")?;
    }
    Ok(stop)
}

/// Trains until done or stopped, with a progress bar (`--quiet`: log lines on stderr).
fn train_with_progress(
    a: &Args,
    trainer: &mut Trainer,
    cfg: &TrainConfig,
    stop: &AtomicBool,
) -> anyhow::Result<TrainOutcome> {
    let total = cfg.planned_iterations();
    let bar = if a.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(total)
    };
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} eta {eta} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_position(trainer.state.total_iterations);
    let quiet = a.quiet;
    let log_every = cfg.log_every.max(1);
    let outcome = trainer.run(stop, &mut |p| {
        let msg = format!(
            "k {}/{} it {}/{} h1 {:.4} h2 {:.4} h3 {:.4} h4 {:.4} sup {:.4} wit {:.4} anchor {:.4} {:.0} samples/s",
            p.interval + 1,
            p.intervals,
            p.iteration,
            p.iterations,
            p.losses[0],
            p.losses[1],
            p.losses[2],
            p.losses[3],
            p.sup,
            p.wit,
            p.anchor,
            p.samples_per_s
        );
        bar.set_position(p.total_iterations);
        bar.set_message(msg.clone());
        if quiet && p.iteration % log_every == 0 {
            eprintln!("[{:.0} s] {msg}", p.wall_s);
        }
    })?;
    bar.finish();
    Ok(outcome)
}

/// How the run ended and the command that exports or continues it.
fn print_outcome(a: &Args, trainer: &Trainer, cfg: &TrainConfig, outcome: TrainOutcome) {
    let s = &trainer.state;
    match outcome {
        TrainOutcome::Finished => println!(
            "finished: {} iterations, {:.0} s of training; export with `gaitreach export --from {}`",
            s.total_iterations,
            s.wall_s,
            trainer_dir(a, cfg).display()
        ),
        TrainOutcome::Stopped => println!(
            "stopped at sub-interval {}, iteration {} ({:.0} s); checkpoint written, continue with `gaitreach train --resume {}`",
            s.interval + 1,
            s.iteration,
            s.wall_s,
            trainer_dir(a, cfg).display()
        ),
    }
}

fn trainer_dir(a: &Args, cfg: &TrainConfig) -> PathBuf {
    a.resume
        .clone()
        .or_else(|| a.out.clone())
        .unwrap_or_else(|| PathBuf::from("runs").join(&cfg.name))
}
