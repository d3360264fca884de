//! `gaitreach grid`: the reference BRT of one gait on a 4-D grid (see `reach::grid`), written
//! as a grid file, with q1–q2 slice pictures and a report of wall time and peak memory.

use std::path::{Path, PathBuf};
use std::time::Instant;

use gaitreach::reach::TargetFamily;
use gaitreach::reach::grid::{
    Axes, Band, DEFAULT_SHAPE, GridFile, GridHeader, GridValue, Remap, SCHEME, Solution,
    SolveOptions, SolveProgress, SolveStats, System, WALKER_AXES, WalkerSystem, slice_raster,
    solve, value_panel,
};
use gaitreach::walker::Params;
use indicatif::{ProgressBar, ProgressStyle};

use super::parse;

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum RemapArg {
    /// Impacts applied along the characteristics (the hybrid remap).
    On,
    /// Continuous dynamics only.
    Off,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Gait β (rad), within the library's range.
    #[arg(long)]
    beta: f64,
    /// Horizon T (s), a whole number of DP steps.
    #[arg(long, default_value_t = SolveOptions::default().horizon)]
    horizon: f64,
    /// Nodes per axis n_q1,n_q2,n_dq1,n_dq2 (default: the solver's `DEFAULT_SHAPE`,
    /// 41,81,81,81).
    #[arg(long, value_parser = parse_shape)]
    grid: Option<[usize; 4]>,
    /// Lower corner of the box (default: the reference domain).
    #[arg(long, value_parser = parse::numbers::<4>, allow_hyphen_values = true)]
    lo: Option<[f64; 4]>,
    /// Upper corner of the box (default: the reference domain).
    #[arg(long, value_parser = parse::numbers::<4>, allow_hyphen_values = true)]
    hi: Option<[f64; 4]>,
    /// DP step Δ (s): controls are held over it.
    #[arg(long, default_value_t = SolveOptions::default().dt)]
    dt: f64,
    /// RK4 step of the characteristics (s); the simulator's hold by default.
    #[arg(long, default_value_t = gaitreach::paper::HOLD_S)]
    hold: f64,
    /// Control segments per DP step: the torque may switch `segments - 1` times inside a
    /// step (all 3^segments sequences are tried; memory and setup grow by 3^(segments-1)).
    #[arg(long, default_value_t = 1)]
    segments: usize,
    /// Switching-surface handling.
    #[arg(long, value_enum, default_value = "on")]
    remap: RemapArg,
    /// Cap on the values (only the zero level set matters).
    #[arg(long, default_value_t = SolveOptions::default().cap)]
    cap: f64,
    /// Extra times (s) at which to save the value, comma-separated; T is always saved.
    #[arg(long, value_delimiter = ',')]
    save_times: Vec<f64>,
    /// Output grid file (default runs/grid/beta<β>_T<T>.grid).
    #[arg(long)]
    out: Option<PathBuf>,
    /// q1–q2 slice picture at velocities "dq1,dq2" or "gait" (the gait's post-impact
    /// velocities); repeatable. Default: "gait" and "0,0".
    #[arg(long, allow_hyphen_values = true)]
    slice: Vec<String>,
    /// Gait library file (default: the walker's).
    #[arg(long)]
    gaits: Option<PathBuf>,
    #[command(flatten)]
    walker: super::walker::WalkerArg,
    /// Narrow band: solve only the nodes where the target or this coarser grid file (same
    /// β) at its horizon is below `--band-below`; the others read the cap. The banded BRT is
    /// inside the full one, and equal to it when the band holds every node whose value
    /// drops below the cap (check a threshold against a full solve one level down).
    #[arg(long)]
    band: Option<PathBuf>,
    /// Band threshold on the coarser grid's value (see `--band`).
    #[arg(long, default_value_t = 0.25, requires = "band")]
    band_below: f64,
    /// Write the file sparse: values at or above this read as this (the BRT stays exact).
    #[arg(long)]
    sparse_below: Option<f32>,
}

fn parse_shape(s: &str) -> Result<[usize; 4], String> {
    let v = parse::numbers::<4>(s)?;
    let mut out = [0usize; 4];
    for (o, x) in out.iter_mut().zip(v) {
        if x.fract() != 0.0 || !(2.0..=10_000.0).contains(&x) {
            return Err(format!(
                "grid sizes must be whole numbers in [2, 10000], got {x}"
            ));
        }
        *o = x as usize;
    }
    Ok(out)
}

/// Peak resident memory of this process (MiB), from /proc/self/status.
pub fn peak_rss_mib() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = text.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// Resolves `--slice` arguments into (label, velocity).
pub fn slice_specs(
    args: &[String],
    gait_velocity: [f64; 2],
) -> anyhow::Result<Vec<(String, [f64; 2])>> {
    let defaults = ["gait".to_string(), "0,0".to_string()];
    let args = if args.is_empty() { &defaults[..] } else { args };
    args.iter()
        .map(|s| {
            if s.trim() == "gait" {
                Ok(("gait".to_string(), gait_velocity))
            } else {
                let v = parse::numbers::<2>(s).map_err(super::usage)?;
                Ok((format!("dq{}_{}", v[0], v[1]), v))
            }
        })
        .collect()
}

/// Writes one picture per slice of `grid` at time `t`, named
/// `<dir>/<stem>_t<t>_slice_<label>.png` after `out`; returns the paths.
pub fn write_slices(
    grid: &GridValue,
    t: f64,
    out: &Path,
    slices: &[(String, [f64; 2])],
) -> anyhow::Result<Vec<PathBuf>> {
    let stem = out.file_stem().and_then(|s| s.to_str()).unwrap_or("grid");
    let dir = out.parent().unwrap_or(Path::new("."));
    let mut paths = Vec::new();
    for (label, vel) in slices {
        let r = slice_raster(grid, None, t, label, *vel, (321, 321), 1 << 16);
        let pic = value_panel(&r, &r.grid, grid.file.header.cap);
        let path = dir.join(format!("{stem}_t{t:.2}_slice_{label}.png"));
        pic.write_png(&path)?;
        paths.push(path);
    }
    Ok(paths)
}

/// The nodes of `axes` where the target `l` or the coarser grid at `path` (of gait `beta`)
/// at its horizon reads below `below`, in increasing order. The target counts on its own
/// because a coarse grid smears the thin target tube between its nodes.
fn band_nodes(
    path: &Path,
    system: &WalkerSystem,
    beta: f64,
    below: f64,
    axes: &Axes<4>,
) -> anyhow::Result<Vec<u32>> {
    use rayon::prelude::*;
    if !(below.is_finite() && below > 0.0) {
        return Err(super::usage("--band-below must be positive"));
    }
    let coarse = GridFile::read(path)
        .and_then(GridValue::new)
        .map_err(|e| anyhow::anyhow!("--band {}: {e}", path.display()))?;
    if (coarse.beta() - beta).abs() > 1e-9 {
        return Err(super::usage(format!(
            "--band {} is a grid of β = {}, not of --beta {beta}",
            path.display(),
            coarse.beta()
        )));
    }
    let last = coarse.file.values.len() - 1;
    let active: Vec<u32> = (0..axes.len() as u32)
        .into_par_iter()
        .filter(|&i| {
            let x = axes.node(i as usize);
            system.target_capped(&x, below) < below || coarse.at_block(last, &x) < below
        })
        .collect();
    eprintln!(
        "band from {}: {} of {} nodes where its V(T) < {below}",
        path.display(),
        active.len(),
        axes.len()
    );
    Ok(active)
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let wall = Instant::now();
    let setup = Setup::load(&a)?;
    let opts = solve_options(&a, &setup)?;
    print_problem(&a, &setup);
    let sol = solve_with_progress(&setup, &opts, wall)?;
    let band = band_header(&a, &opts, &setup.axes);
    let peak = peak_rss_mib();
    let header = grid_header(&a, &setup, &sol, band, peak, wall);
    let mut file = GridFile {
        header,
        values: sol.values,
    };
    if let Some(fill) = a.sparse_below {
        if !(fill.is_finite() && fill > 0.0) {
            return Err(super::usage("--sparse-below must be positive"));
        }
        file.sparsify(fill);
    }
    file.write(&setup.out)?;
    let grid = GridValue::new(file)?;
    let pics = write_slices(&grid, a.horizon, &setup.out, &setup.slices)?;
    print_report(&setup, &grid.file.header, &pics, &sol.stats);
    println!(
        "wall time {:.1} s, peak memory {}",
        wall.elapsed().as_secs_f64(),
        peak.map_or("unknown".to_string(), |m| format!("{m:.0} MiB"))
    );
    Ok(())
}

/// What the solve runs on: the box, the walker system, the output path and the slices.
struct Setup {
    params: Params,
    slices: Vec<(String, [f64; 2])>,
    shape: [usize; 4],
    axes: Axes<4>,
    out: PathBuf,
    remap: Remap,
    system: WalkerSystem,
}

impl Setup {
    /// Checks the gait and the hold, builds the box and the system, creates the output folder.
    fn load(a: &Args) -> anyhow::Result<Self> {
        let walker = a.walker.open()?;
        let lib = walker.library(a.gaits.as_ref())?;
        let domain = walker.bundle.spec.training_domain;
        let (b0, b1) = lib.range();
        if !(a.beta >= b0 && a.beta <= b1) {
            return Err(super::usage(format!(
                "--beta {} is outside the gait library's range [{b0}, {b1}]",
                a.beta
            )));
        }
        if !(a.hold.is_finite() && a.hold > 0.0 && a.hold <= a.dt) {
            return Err(super::usage("--hold must be in (0, dt]"));
        }
        let gait = lib.gait(a.beta).map_err(|e| super::usage(e.to_string()))?;
        let slices = slice_specs(&a.slice, [gait.fixed_point[2], gait.fixed_point[3]])?;
        let shape = a.grid.unwrap_or(DEFAULT_SHAPE);
        let axes = Axes::new(a.lo.unwrap_or(domain.lo), a.hi.unwrap_or(domain.hi), shape)
            .map_err(|e| super::usage(e.to_string()))?;
        let out = a.out.clone().unwrap_or_else(|| {
            PathBuf::from(format!(
                "runs/grid/beta{:.4}_T{:.2}.grid",
                a.beta, a.horizon
            ))
        });
        if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        let remap = match a.remap {
            RemapArg::On => Remap::Characteristic,
            RemapArg::Off => Remap::Off,
        };
        let params = lib.params();
        let family = TargetFamily::new(lib);
        let system = WalkerSystem::new(
            &family,
            a.beta,
            WalkerSystem::bang_zero_bang(&params),
            a.hold,
            remap,
        )?
        .with_segments(a.segments)
        .map_err(|e| super::usage(e.to_string()))?;
        Ok(Self {
            params,
            slices,
            shape,
            axes,
            out,
            remap,
            system,
        })
    }
}

/// The solver's options, with the band's nodes when `--band` is given.
fn solve_options(a: &Args, setup: &Setup) -> anyhow::Result<SolveOptions> {
    let active = match &a.band {
        None => None,
        Some(path) => Some(band_nodes(
            path,
            &setup.system,
            a.beta,
            a.band_below,
            &setup.axes,
        )?),
    };
    Ok(SolveOptions {
        dt: a.dt,
        horizon: a.horizon,
        cap: a.cap,
        save_times: a.save_times.clone(),
        active,
    })
}

/// The one-line description of the problem, on stderr.
fn print_problem(a: &Args, setup: &Setup) {
    eprintln!(
        "grid {:?} ({} nodes), β {}, T {} s, Δ {} s, RK4 step {} s, remap {}, {} threads",
        setup.shape,
        setup.axes.len(),
        a.beta,
        a.horizon,
        a.dt,
        a.hold,
        setup.remap.name(),
        rayon::current_num_threads()
    );
}

/// Solves with a progress bar; without a terminal, log lines every 5 % of the setup and
/// every DP step instead.
fn solve_with_progress(
    setup: &Setup,
    opts: &SolveOptions,
    wall: Instant,
) -> anyhow::Result<Solution<4>> {
    let bar = ProgressBar::new(setup.axes.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{msg:>16} [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message("characteristics");
    // Without a terminal the bar is hidden: log every 5 % of the setup and every step.
    let plain = bar.is_hidden();
    let logged = std::sync::atomic::AtomicUsize::new(0);
    let progress = |p: SolveProgress| match p {
        SolveProgress::Setup { done, total } => {
            bar.set_position(done as u64);
            let tick = 20 * done / total.max(1);
            if plain && logged.fetch_max(tick, std::sync::atomic::Ordering::Relaxed) < tick {
                eprintln!(
                    "characteristics {done}/{total} at {:.0} s",
                    wall.elapsed().as_secs_f64()
                );
            }
        }
        SolveProgress::Step { done, total } => {
            if done == 0 {
                bar.set_message("DP steps");
                bar.set_length(total as u64);
            }
            bar.set_position(done as u64);
            if plain {
                eprintln!(
                    "DP step {done}/{total} at {:.0} s",
                    wall.elapsed().as_secs_f64()
                );
            }
        }
    };
    let sol = solve(&setup.system, &setup.axes, opts, &progress)
        .map_err(|e| super::usage(e.to_string()))?;
    bar.finish();
    Ok(sol)
}

/// The header's band record (and its line on stdout) when the solve was banded.
fn band_header(a: &Args, opts: &SolveOptions, axes: &Axes<4>) -> Option<Band> {
    match (&a.band, &opts.active) {
        (Some(from), Some(active)) => {
            println!(
                "band: {} of {} nodes solved ({:.2} %)",
                active.len(),
                axes.len(),
                100.0 * active.len() as f64 / axes.len() as f64
            );
            Some(Band {
                from: from.display().to_string(),
                below: a.band_below,
                active_nodes: active.len() as u64,
            })
        }
        _ => None,
    }
}

/// The grid file's header: the problem, the saved times, provenance and cost.
fn grid_header(
    a: &Args,
    setup: &Setup,
    sol: &Solution<4>,
    band: Option<Band>,
    peak: Option<f64>,
    wall: Instant,
) -> GridHeader {
    GridHeader {
        axes: WALKER_AXES.iter().map(|s| s.to_string()).collect(),
        shape: setup.shape.to_vec(),
        lo: setup.axes.lo.to_vec(),
        hi: setup.axes.hi.to_vec(),
        beta: a.beta,
        horizon: a.horizon,
        dt: a.dt,
        hold_s: a.hold,
        controls: WalkerSystem::bang_zero_bang(&setup.params),
        segments: a.segments,
        scheme: SCHEME.to_string(),
        remap: setup.remap.name().to_string(),
        cap: a.cap,
        times: sol.times.clone(),
        nodes_inside: sol
            .values
            .iter()
            .map(|b| b.iter().filter(|&&v| v <= 0.0).count() as u64)
            .collect(),
        command: super::command_line(),
        commit: super::git_commit(),
        wall_s: wall.elapsed().as_secs_f64(),
        setup_s: sol.stats.setup_s,
        dp_s: sol.stats.dp_s,
        peak_rss_mib: peak,
        downsampled: None,
        sparse: None,
        band,
    }
}

/// The files written, the BRT's size at each saved time, and where the time went.
fn print_report(setup: &Setup, h: &GridHeader, pics: &[PathBuf], stats: &SolveStats) {
    let nodes = setup.axes.len();
    println!("wrote {}", setup.out.display());
    for p in pics {
        println!("wrote {}", p.display());
    }
    for (t, n) in h.times.iter().zip(&h.nodes_inside) {
        println!(
            "t = {t:.3} s: {n} nodes inside ({:.3} % of {})",
            100.0 * *n as f64 / nodes as f64,
            nodes
        );
    }
    println!(
        "characteristics: {:.1} s ({:.2} µs per solved node, {:.1} % fell, {:.1} % left the box, {:.0} MiB)",
        stats.setup_s,
        1e6 * stats.setup_s / stats.active_nodes.max(1) as f64,
        100.0 * stats.fallen_fraction,
        100.0 * stats.outside_fraction,
        stats.characteristic_bytes as f64 / (1 << 20) as f64
    );
    println!(
        "DP: {} steps in {:.1} s ({:.2} s/step)",
        stats.steps,
        stats.dp_s,
        stats.dp_s / stats.steps.max(1) as f64
    );
}
