//! `gaitreach eval`: the paper's evaluation suite and its report.

use std::path::PathBuf;
use std::sync::Arc;

use gaitreach::control::{Calibration, SharedValue};
use gaitreach::reach::ValueFunction;
use gaitreach::reach::grid::{GridFile, GridFileError, GridValue};

use gaitreach::eval::{
    ControllerEntry, Limit, Rate, ReportExtras, Scenario, ScenarioRun, SuccessSpec, SuiteOptions,
    SuiteResult, builtin_controller, presets, run_experiments, run_suite, value_controller,
    write_report,
};

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Suite {
    /// Section V of the paper: 6,600-state success table, hit maps, Figs. 6–7 scenarios.
    Paper,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    #[arg(long, value_enum, default_value = "paper")]
    suite: Suite,
    /// The evaluated gait β (default: the paper's 0.13, or the walker's middle gait when
    /// its range does not hold it).
    #[arg(long)]
    beta: Option<f64>,
    /// Output folder.
    #[arg(long, default_value = "reports/paper")]
    out: PathBuf,
    /// A success-witness audit (`gaitreach audit --success --out FILE`) for the report's
    /// limit row.
    #[arg(long)]
    limit: Option<PathBuf>,
    /// Evaluate a random subset of this many grid states.
    #[arg(long)]
    subsample: Option<usize>,
    /// Seed of the subsample.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Comma-separated names from the controller registry (`control::registry::SPECS`; the
    /// OSP ones need a value function).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "io,nmpc,osp-paper,osp,osp-switch"
    )]
    controllers: Vec<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Skip the experiment scenarios.
    #[arg(long)]
    no_experiments: bool,
    /// Simulate every controller on every state. By default a controller's outcome on a
    /// state is taken from a run of a wrapper that ran as it there (`osp` from `osp-switch`
    /// wherever it never switched, `osp-paper` from `osp-switch-paper`): the same closed
    /// loop, so the same outcome
    #[arg(long)]
    no_share: bool,
    /// Also report io's success with entry allowed by these later strikes (sensitivity).
    #[arg(long, value_delimiter = ',', default_value = "3,4")]
    sensitivity: Vec<usize>,
    /// BRT level δ reported beside V <= 0 (default: the calibration's δ at the evaluated gait).
    #[arg(long)]
    delta: Option<f64>,
    /// A grid reference with saved times (`gaitreach grid --beta 0.13 --save-times ...`):
    /// adds the controller `osp-grid`, OSP on the grid solver's value instead of the
    /// network (a yardstick for the learned value function).
    #[arg(long)]
    reference_grid: Option<PathBuf>,
    #[command(flatten)]
    assets: super::value::AssetArgs,
}

/// A grid file as a value function; a bad file is a usage error naming it.
fn read_grid_value(path: &std::path::Path) -> anyhow::Result<GridValue> {
    let usage = |e: GridFileError| super::usage(format!("{}: {e}", path.display()));
    GridValue::new(GridFile::read(path).map_err(usage)?).map_err(usage)
}

/// The limit row from a success-witness audit file.
fn read_limit(path: &std::path::Path) -> anyhow::Result<Limit> {
    let bad = |what: &str| super::usage(format!("{}: {what}", path.display()));
    let text = std::fs::read_to_string(path).map_err(|e| bad(&format!("cannot read: {e}")))?;
    let j: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| bad(&format!("not JSON: {e}")))?;
    if j["goal"] != "success" {
        return Err(bad("not a success audit (run `gaitreach audit --success`)"));
    }
    let count = |k: &str| j["summary"][k].as_u64().map(|v| v as usize);
    let (Some(n), Some(w), Some(budget)) = (
        count("n"),
        count("witnessed"),
        j["search"]["budget"].as_u64(),
    ) else {
        return Err(bad("missing summary.n, summary.witnessed or search.budget"));
    };
    // The last doubling of the audit's convergence table (`audit --budgets`), if any.
    let rows = j["convergence"]
        .as_array()
        .map(Vec::as_slice)
        .unwrap_or_default();
    let at = |r: &serde_json::Value| Some((r["budget"].as_u64()?, r["share"].as_f64()?));
    let last_doubling = match rows {
        [.., a, b] => match (at(a), at(b)) {
            (Some((ba, sa)), Some((bb, sb))) if bb == 2 * ba => {
                Some((ba as usize, 100.0 * (sb - sa)))
            }
            _ => None,
        },
        _ => None,
    };
    Ok(Limit {
        success: Rate::new(w, n),
        budget: budget as usize,
        last_doubling,
        source: path.display().to_string(),
        command: j["command"].as_str().unwrap_or("").to_string(),
    })
}

/// `osp-grid`: OSP on a grid reference of the evaluated gait.
fn grid_controller(
    path: &std::path::Path,
    lib: &gaitreach::gait::Library,
    beta: f64,
) -> anyhow::Result<ControllerEntry> {
    let gv = read_grid_value(path)?;
    if (gv.beta() - beta).abs() > 1e-9 {
        return Err(super::usage(format!(
            "{} is a grid for β = {}, the suite evaluates β = {beta}",
            path.display(),
            gv.beta()
        )));
    }
    let horizon = gv.horizon();
    let mut e = value_controller("osp", lib, Arc::new(gv), Calibration::uncalibrated(horizon))
        .ok_or_else(|| anyhow::anyhow!("osp controller unavailable"))?;
    e.name = "osp-grid".into();
    Ok(e)
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let Suite::Paper = a.suite;
    check_args(&a)?;
    let loaded = Loaded::load(&a)?;
    let entries = controller_entries(&a, &loaded)?;
    let opts = SuiteOptions {
        subsample: a.subsample,
        seed: a.seed,
        delta: loaded.delta,
        progress: true,
        share_base: !a.no_share,
        grid: gaitreach::eval::GridSpec::over(&loaded.lib.test_domain()),
        spec: loaded.spec,
    };
    let vf_ref: Option<&dyn ValueFunction> = loaded.vf.as_deref().map(|v| v as &dyn ValueFunction);
    let res = run_suite(&loaded.lib, &entries, vf_ref, &opts)?;
    let experiments = Experiments::run(&a, &loaded.lib, &entries)?;
    let mut extras = ReportExtras {
        sensitivity: Vec::new(),
        sensitivity_wall_s: 0.0,
        experiments_wall_s: experiments.wall_s,
        limit: a.limit.as_deref().map(read_limit).transpose()?,
        walker: loaded.walker.clone(),
    };
    add_sensitivity(&a, &loaded.lib, &entries, &opts, &mut extras)?;
    let commit = super::git_commit();
    write_report(
        &res,
        &experiments.scenarios,
        &experiments.runs,
        &extras,
        &super::command_line(),
        &commit,
        &a.out,
    )?;
    print_summary(&res, &extras, &a.out);
    Ok(())
}

/// Refuses bad sensitivity strikes, subsample and δ; sets up `--threads` worker threads.
fn check_args(a: &Args) -> anyhow::Result<()> {
    if a.sensitivity.iter().any(|k| *k == 0 || *k > 20) {
        return Err(super::usage("--sensitivity strikes must be in 1..=20"));
    }
    if a.subsample == Some(0) {
        return Err(super::usage("--subsample must be at least 1"));
    }
    if a.delta.is_some_and(|d| !d.is_finite()) {
        return Err(super::usage("--delta must be finite"));
    }
    if let Some(t) = a.threads {
        if t == 0 {
            return Err(super::usage("--threads must be at least 1"));
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global()
            .map_err(|e| anyhow::anyhow!("thread pool: {e}"))?;
    }
    Ok(())
}

/// What the suite evaluates with: the library, the value function (if any), its
/// calibration and the reported level δ.
struct Loaded {
    lib: gaitreach::gait::Library,
    vf: Option<SharedValue>,
    calib: Calibration,
    delta: f64,
    /// The success test, at the evaluated gait.
    spec: SuccessSpec,
    /// The walker's name when its body or rules are not the paper's.
    walker: Option<String>,
}

impl Loaded {
    /// Loads the library, the value (a grid file, a learned asset, or `none`) and δ.
    fn load(a: &Args) -> anyhow::Result<Self> {
        let walker = a.assets.walker.open()?;
        let lib = walker.library(a.assets.gaits.as_ref())?;
        let paper = gaitreach::walker::WalkerSpec::embedded()?;
        let own = &walker.bundle.spec;
        let other_walker = (own.params() != paper.params()
            || own.sim_config() != paper.sim_config())
        .then(|| own.name.clone());
        let beta = a.beta.unwrap_or_else(|| super::export::default_beta(&lib));
        lib.bracket(beta)
            .map_err(|e| super::usage(format!("--beta: {e}")))?;
        let spec = SuccessSpec {
            beta,
            ..SuccessSpec::paper()
        };
        let (vf, sha): (Option<SharedValue>, Option<String>) = match &a.assets.value {
            Some(p) if p.as_os_str() == "none" => (None, None),
            Some(p)
                if std::fs::read(p).is_ok_and(|b| b.starts_with(gaitreach::reach::grid::MAGIC)) =>
            {
                (Some(Arc::new(read_grid_value(p)?)), None)
            }
            other => {
                let (v, _, sha) = walker.shared_value(other.as_ref())?;
                (Some(v), Some(sha))
            }
        };
        let calib = walker.calibration(
            a.assets.calibration.as_ref(),
            sha.as_deref(),
            vf.as_ref()
                .map_or(gaitreach::paper::HORIZON_S, |v| v.horizon()),
            // The switching controllers run the default law on the levels.
            Some(&gaitreach::control::OspConfig::default()),
        )?;
        let delta = a.delta.unwrap_or_else(|| calib.delta(spec.beta));
        Ok(Self {
            lib,
            vf,
            calib,
            delta,
            spec,
            walker: other_walker,
        })
    }
}

/// The controllers named by `--controllers`, then `osp-grid` with `--reference-grid`.
fn controller_entries(a: &Args, loaded: &Loaded) -> anyhow::Result<Vec<ControllerEntry>> {
    let lib = &loaded.lib;
    let mut entries: Vec<ControllerEntry> = Vec::new();
    for name in &a.controllers {
        let name = name.trim();
        let e = match (builtin_controller(name, lib), &loaded.vf) {
            (Some(e), _) => Some(e),
            (None, Some(vf)) => value_controller(name, lib, vf.clone(), loaded.calib.clone()),
            (None, None) => None,
        };
        match e {
            Some(e) => entries.push(e),
            None => return Err(unknown_controller(name)),
        }
    }
    if let Some(p) = &a.reference_grid {
        entries.push(grid_controller(p, lib, loaded.spec.beta)?);
    }
    Ok(entries)
}

/// The usage error for a controller name the registry does not know (or that needs a
/// value function where there is none).
fn unknown_controller(name: &str) -> anyhow::Error {
    let names = |value: bool| {
        gaitreach::control::SPECS
            .iter()
            .filter(|s| s.needs_value() == value)
            .map(|s| s.name)
            .collect::<Vec<_>>()
            .join(", ")
    };
    super::usage(format!(
        "unknown controller `{name}` (known: {}; {} with a value function)",
        names(false),
        names(true)
    ))
}

/// The experiment scenarios, their runs (none with `--no-experiments`) and their wall time.
struct Experiments {
    scenarios: Vec<Scenario>,
    runs: Vec<ScenarioRun>,
    wall_s: f64,
}

impl Experiments {
    /// Runs every controller through the preset scenarios.
    fn run(
        a: &Args,
        lib: &gaitreach::gait::Library,
        entries: &[ControllerEntry],
    ) -> anyhow::Result<Self> {
        let scenarios = presets(lib);
        let t0 = std::time::Instant::now();
        let runs = if a.no_experiments {
            Vec::new()
        } else {
            run_experiments(lib, &scenarios, entries)?
        };
        Ok(Self {
            scenarios,
            runs,
            wall_s: t0.elapsed().as_secs_f64(),
        })
    }
}

/// io's success with entry allowed by each `--sensitivity` strike, and its wall time.
fn add_sensitivity(
    a: &Args,
    lib: &gaitreach::gait::Library,
    entries: &[ControllerEntry],
    opts: &SuiteOptions,
    extras: &mut ReportExtras,
) -> anyhow::Result<()> {
    let t0 = std::time::Instant::now();
    if let Some(io) = entries.iter().find(|e| e.name == "io") {
        for &k in &a.sensitivity {
            let o = SuiteOptions {
                spec: SuccessSpec {
                    entry_strikes: k,
                    ..opts.spec
                },
                ..opts.clone()
            };
            let r = run_suite(lib, std::slice::from_ref(io), None, &o)?;
            if let Some(c) = r.controllers.first() {
                extras.sensitivity.push((k, c.name.clone(), c.success));
            }
        }
    }
    extras.sensitivity_wall_s = t0.elapsed().as_secs_f64();
    Ok(())
}

/// The grid counts, each controller's success (and NMPC's solver statistics), the times.
fn print_summary(res: &SuiteResult, extras: &ReportExtras, out: &std::path::Path) {
    println!(
        "grid: {} states, {} filtered out, {} valid, {} evaluated",
        res.grid_total, res.grid_filtered_out, res.grid_valid, res.evaluated
    );
    for c in &res.controllers {
        println!(
            "{:>10}: success {}  ({:.1} s)",
            c.name,
            c.success.pretty(),
            c.wall_s
        );
        if let Some(n) = &c.nmpc {
            println!(
                "{:>10}  {} solves, median {:.3} ms, p95 {:.3} ms, converged {}, fallbacks {}",
                "",
                n.solves,
                n.solve_ms_median,
                n.solve_ms_p95,
                n.converged.pretty(),
                n.fallbacks_to_pi0
            );
        }
    }
    println!(
        "suite {:.1} s, experiments {:.1} s, sensitivity {:.1} s; report in {}",
        res.wall_s,
        extras.experiments_wall_s,
        extras.sensitivity_wall_s,
        out.display()
    );
}
