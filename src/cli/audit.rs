//! `gaitreach audit`: trajectory witnesses against a value function (see
//! `eval::witness`): which states the value calls inside, which a real trajectory proves
//! inside, and (optionally) which a controller actually steers into the target.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use gaitreach::control::{Osp, OspConfig};
use gaitreach::eval::witness::{
    AuditSummary, AuditedState, ConvergenceRow, Goal, Parameterisation, Problem, SearchConfig,
    Witness, convergence, reach_run, search_all,
};
use gaitreach::eval::{Grid, GridSpec, SuccessSpec};
use gaitreach::reach::{TargetFamily, ValueFunction, ValueQuery};
use gaitreach::walker::{Sim, State};
use indicatif::{ProgressBar, ProgressStyle};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde_json::json;

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum StatesArg {
    /// All valid states of the paper's 12 × 22 × 5 × 5 test grid.
    Paper,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum CheckArg {
    /// One-step predictive control on the audited learned value, fixed gait `--beta`.
    Osp,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Gait β (rad).
    #[arg(long, default_value_t = gaitreach::paper::BETA)]
    beta: f64,
    /// Learned value asset (value.json with value.bin beside it; default: the embedded one).
    #[arg(long, conflicts_with = "grid")]
    value: Option<PathBuf>,
    /// Audit a grid file (`gaitreach grid`) instead of the learned value.
    #[arg(long)]
    grid: Option<PathBuf>,
    /// Calibration for the δ-level fields (default: the embedded one with a learned value,
    /// none with a grid; `none` for δ = 0).
    #[arg(long)]
    calibration: Option<PathBuf>,
    /// Gait library file (default: the walker's).
    #[arg(long)]
    gaits: Option<PathBuf>,
    #[command(flatten)]
    walker: super::walker::WalkerArg,
    /// Which states: the whole test grid.
    #[arg(long, value_enum, conflicts_with = "samples")]
    states: Option<StatesArg>,
    /// Audit N random states of the test grid (default 400).
    #[arg(long)]
    samples: Option<usize>,
    /// Draw the samples uniformly in the test domain instead of from the test grid.
    #[arg(long)]
    uniform: bool,
    /// Keep only samples the value calls inside (V(T) ≤ 0) until N are found.
    #[arg(long)]
    inside_only: bool,
    /// Seed of the sampling and the search.
    #[arg(long, default_value_t = 11)]
    seed: u64,
    /// Rollouts per state at most.
    #[arg(long, default_value_t = 3000)]
    budget: usize,
    /// Length of the finest piecewise-constant torque segment (s).
    #[arg(long, default_value_t = 0.025)]
    segment: f64,
    /// Plan resolutions per restart, coarse to fine (segments of `segment · 2^k`).
    #[arg(long, default_value_t = SearchConfig::default().levels)]
    levels: usize,
    /// Budget-convergence table: the witnessed share at each of these budgets, read off
    /// one search at the largest (the search is anytime); raises --budget to it.
    #[arg(long, value_delimiter = ',')]
    budgets: Vec<usize>,
    /// Append each searched state to this JSONL file; a rerun of the same audit keeps the
    /// states it holds (resumable after a kill). Refused for another audit's file.
    #[arg(long, conflicts_with = "reuse")]
    checkpoint: Option<PathBuf>,
    /// Compare with an earlier audit of the same states: which of its witnesses this
    /// search keeps and which it adds.
    #[arg(long)]
    baseline: Option<PathBuf>,
    /// Write the budget-convergence plot (SVG: the witnessed share and its Wilson 95 %
    /// interval over the budgets) to this file.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Search for the evaluation's success (entry before strike 2, then 3 strikes under
    /// π0) instead of reaching L within T.
    #[arg(long)]
    success: bool,
    /// Also run this controller from every state and record whether it enters L within T.
    #[arg(long, value_enum)]
    check_controller: Option<CheckArg>,
    /// OSP of the controller check: lookahead segments after the first period (0: the
    /// paper's one-step rule).
    #[arg(long, default_value_t = OspConfig::default().lookahead)]
    osp_lookahead: usize,
    /// OSP of the controller check: length of a lookahead segment (s).
    #[arg(long, default_value_t = OspConfig::default().lookahead_segment_s)]
    osp_segment: f64,
    /// OSP of the controller check: plans tried per replanning by the shooting law (0: off).
    #[arg(long, default_value_t = OspConfig::default().shooting)]
    osp_shooting: usize,
    /// OSP of the controller check: plans tried by the shooting law without a plan.
    #[arg(long, default_value_t = OspConfig::default().shooting_first)]
    osp_shooting_first: usize,
    /// OSP of the controller check: plans tried after a search that found none entering.
    #[arg(long, default_value_t = OspConfig::default().shooting_retry)]
    osp_shooting_retry: usize,
    /// OSP of the controller check: control period (s).
    #[arg(long, default_value_t = OspConfig::default().period_s)]
    osp_period: f64,
    /// Reuse the states and witnesses of an earlier audit file (same β and goal) instead of
    /// searching again: scores another value function against the same trajectories.
    #[arg(long, conflicts_with_all = ["states", "samples"])]
    reuse: Option<PathBuf>,
    /// Print the whole audit as one JSON object.
    #[arg(long)]
    json: bool,
    /// Also write the JSON to this file.
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let started = Instant::now();
    let setup = Setup::load(&a)?;
    let problem = Problem::new(&setup.family, a.beta, setup.goal)
        .map_err(|e| super::usage(format!("--beta: {e}")))?;
    let reused = a
        .reuse
        .as_deref()
        .map(|p| read_reuse(p, a.beta, a.success))
        .transpose()?;
    let states = match &reused {
        Some((s, _)) => s.clone(),
        None => draw_states(&a, &setup, &problem)?,
    };
    let baseline = a
        .baseline
        .as_deref()
        .map(|p| read_baseline(p, a.beta, a.success, &states))
        .transpose()?;
    let values = setup.value_at(a.beta, &states);
    let search_started = Instant::now();
    let witnesses = match reused {
        Some((_, w)) => w,
        None => search_with_checkpoint(&a, &setup.cfg, &problem, &states)?,
    };
    let search_s = search_started.elapsed().as_secs_f64();
    let controller_times = check_controller(&a, &setup, &problem, &states);
    let audited = audited_states(&states, &witnesses, &values, setup.delta, &controller_times);
    let summary = AuditSummary::of(&audited);
    let budgets = convergence_budgets(&a, setup.cfg.budget);
    let table = convergence(&witnesses, &budgets, search_s);
    let kept = baseline.map(|b| b.compare(&witnesses));
    let obj = json!({
        "beta": a.beta,
        "horizon": setup.horizon,
        "goal": if a.success { "success" } else { "reach" },
        "value": setup.value_id,
        "delta": setup.delta,
        "search": setup.cfg,
        "seed": a.seed,
        "states_from": states_from(&a),
        "check_controller": a.check_controller.map(|_| json!({"controller": "osp", "osp": setup.osp_cfg})),
        "commit": super::git_commit(),
        "command": super::command_line(),
        "search_s": search_s,
        "wall_s": started.elapsed().as_secs_f64(),
        "summary": summary,
        "convergence": table,
        "baseline": kept,
        "states": audited,
    });
    if let Some(path) = &a.out {
        super::write_file(path, &serde_json::to_string_pretty(&obj)?)?;
    }
    if let Some(path) = &a.plot {
        let goal = if a.success { "success" } else { "reach" };
        let title = format!(
            "witnessed share over the search budget: {goal} goal, β = {}, {} states",
            a.beta,
            states.len()
        );
        super::write_file(path, &convergence_svg(&table, &title))?;
    }
    if a.json {
        println!("{obj}");
    } else {
        print_summary(&a, &setup, &summary, search_s);
        print_convergence(&table);
        if let Some(k) = &kept {
            k.print();
        }
    }
    Ok(())
}

/// What the audit runs on: the gait family, the audited value, its δ, the search's and the
/// controller check's settings, and the goal.
struct Setup {
    family: TargetFamily,
    lib: gaitreach::gait::Library,
    value: Arc<dyn ValueFunction + Send + Sync>,
    value_id: String,
    horizon: f64,
    delta: f64,
    osp_cfg: OspConfig,
    cfg: SearchConfig,
    goal: Goal,
}

/// The controller `--check-controller` runs and the witness search's settings.
fn search_settings(a: &Args) -> anyhow::Result<(OspConfig, SearchConfig)> {
    let osp_cfg = OspConfig {
        period_s: a.osp_period,
        lookahead: a.osp_lookahead,
        lookahead_segment_s: a.osp_segment,
        shooting: a.osp_shooting,
        shooting_first: a.osp_shooting_first,
        shooting_retry: a.osp_shooting_retry,
        ..OspConfig::default()
    };
    osp_cfg
        .validate()
        .map_err(|e| super::usage(e.to_string()))?;
    let budget = a
        .budgets
        .iter()
        .copied()
        .max()
        .map_or(a.budget, |b| b.max(a.budget));
    let cfg = SearchConfig {
        segment_s: a.segment,
        levels: a.levels,
        budget,
        ..SearchConfig::default()
    };
    cfg.validate().map_err(|e| super::usage(e.to_string()))?;
    Ok((osp_cfg, cfg))
}

impl Setup {
    fn load(a: &Args) -> anyhow::Result<Self> {
        let walker = a.walker.open()?;
        let lib = walker.library(a.gaits.as_ref())?;
        lib.bracket(a.beta)
            .map_err(|e| super::usage(format!("--beta: {e}")))?;
        let family = TargetFamily::new(lib.clone());
        // The audited value: a grid file or the learned asset.
        let (value, value_id, value_sha): (Arc<dyn ValueFunction + Send + Sync>, String, _) =
            match &a.grid {
                Some(g) => {
                    let v = super::compare::load_value(g, &lib)?;
                    (Arc::from(v), g.display().to_string(), None)
                }
                None => {
                    let (v, id, sha) = walker.shared_value(a.value.as_ref())?;
                    (v, id, Some(sha))
                }
            };
        let learned = value_sha.is_some();
        let horizon = value.horizon();
        let (b_lo, b_hi) = value.beta_range();
        if a.beta < b_lo - 1e-9 || a.beta > b_hi + 1e-9 {
            return Err(super::usage(format!(
                "--beta {} lies outside the value function's gait range [{b_lo}, {b_hi}]",
                a.beta
            )));
        }
        // A grid value has no calibration of its own: δ = 0 unless one is given.
        let calib_path = match (&a.calibration, learned) {
            (None, false) => Some(PathBuf::from("none")),
            (c, _) => c.clone(),
        };
        // δ only selects the states the report counts at that level; no law runs on it.
        let calib = walker.calibration(calib_path.as_ref(), value_sha.as_deref(), horizon, None)?;
        if a.check_controller.is_some() && !learned {
            return Err(super::usage(
                "--check-controller runs OSP on the learned value; drop --grid",
            ));
        }
        let (osp_cfg, cfg) = search_settings(a)?;
        let goal = if a.success {
            Goal::Success(SuccessSpec {
                beta: a.beta,
                ..SuccessSpec::paper()
            })
        } else {
            Goal::Reach { horizon }
        };
        Ok(Self {
            delta: calib.delta(a.beta),
            family,
            lib,
            value,
            value_id,
            horizon,
            osp_cfg,
            cfg,
            goal,
        })
    }

    /// `V(T, x; β)` at each state.
    fn value_at(&self, beta: f64, xs: &[[f64; 4]]) -> Vec<f64> {
        let q: Vec<ValueQuery> = xs
            .iter()
            .map(|x| ValueQuery {
                t: self.horizon,
                x: *x,
                beta,
            })
            .collect();
        self.value.values(&q)
    }
}

fn states_from(a: &Args) -> &'static str {
    match (a.states, a.uniform, a.inside_only) {
        (Some(_), _, _) => "paper test grid (all valid states)",
        (None, false, false) => "random test-grid states",
        (None, false, true) => "random test-grid states the value calls inside",
        (None, true, false) => "uniform in the test domain",
        (None, true, true) => "uniform in the test domain, inside the value's BRT",
    }
}

/// The audited states: the whole test grid, or `--samples` drawn from it (or uniformly).
fn draw_states(a: &Args, setup: &Setup, problem: &Problem<'_>) -> anyhow::Result<Vec<[f64; 4]>> {
    let params = setup.lib.params();
    let domain = setup.lib.test_domain();
    let grid = Grid::new(GridSpec::over(&domain), &params);
    if a.states == Some(StatesArg::Paper) {
        if a.uniform || a.inside_only {
            return Err(super::usage(
                "--uniform and --inside-only apply to --samples, not --states paper",
            ));
        }
        return Ok(grid.states);
    }
    let n = a.samples.unwrap_or(400);
    if n == 0 || n > 1_000_000 {
        return Err(super::usage("--samples must be in [1, 1000000]"));
    }
    let mut rng = Pcg64Mcg::seed_from_u64(a.seed);
    let mut out = Vec::with_capacity(n);
    let mut pool: Vec<[f64; 4]> = grid.states;
    let mut drawn = 0usize;
    while out.len() < n {
        let batch: Vec<[f64; 4]> = (0..(4 * (n - out.len())).max(64))
            .filter_map(|_| {
                if a.uniform {
                    let x: [f64; 4] =
                        std::array::from_fn(|r| rng.random_range(domain.lo[r]..=domain.hi[r]));
                    let valid = params.swing_foot_height(x[0], x[1]) >= 0.0
                        && Sim::new(params, problem.cfg, State::from(x)).fall.is_none();
                    valid.then_some(x)
                } else if pool.is_empty() {
                    None
                } else {
                    let k = rng.random_range(0..pool.len());
                    Some(pool.swap_remove(k))
                }
            })
            .collect();
        if batch.is_empty() {
            break;
        }
        drawn += batch.len();
        let keep: Vec<bool> = if a.inside_only {
            setup
                .value_at(a.beta, &batch)
                .iter()
                .map(|v| *v <= 0.0)
                .collect()
        } else {
            vec![true; batch.len()]
        };
        out.extend(
            batch
                .into_iter()
                .zip(keep)
                .filter(|(_, k)| *k)
                .map(|(x, _)| x)
                .take(n - out.len()),
        );
        if drawn > 50_000_000 {
            break;
        }
    }
    if out.len() < n {
        return Err(super::usage(format!(
            "found only {} of {n} states after {drawn} draws (--inside-only on a small set?)",
            out.len()
        )));
    }
    Ok(out)
}

/// Searches every state, with a progress bar; with `--checkpoint`, each finished state is
/// appended to the file and a rerun keeps what it holds.
fn search_with_checkpoint(
    a: &Args,
    cfg: &SearchConfig,
    problem: &Problem<'_>,
    states: &[[f64; 4]],
) -> anyhow::Result<Vec<Witness>> {
    let fingerprint = checkpoint::fingerprint(a.beta, a.success, a.seed, cfg, states);
    let (known, writer) = match &a.checkpoint {
        Some(path) => {
            let (known, w) = checkpoint::open(path, &fingerprint, states.len())?;
            (known, Some(w))
        }
        None => (vec![None; states.len()], None),
    };
    let resumed = known.iter().filter(|k| k.is_some()).count();
    let bar = ProgressBar::new(states.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} states ({msg} witnessed)",
        )
        .map_err(|e| anyhow::anyhow!("progress template: {e}"))?,
    );
    bar.set_position(resumed as u64);
    let found = AtomicUsize::new(known.iter().flatten().filter(|w| w.found).count());
    bar.set_message(found.load(Ordering::Relaxed).to_string());
    let failed = std::sync::Mutex::new(None::<String>);
    let witnesses = search_all(problem, cfg, states, a.seed, &known, |i, w| {
        if let Some(wr) = &writer
            && let Err(e) = wr.append(i, w)
        {
            let mut f = failed
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            f.get_or_insert(e.to_string());
        }
        if w.found {
            found.fetch_add(1, Ordering::Relaxed);
        }
        bar.set_message(found.load(Ordering::Relaxed).to_string());
        bar.inc(1);
    });
    bar.finish_and_clear();
    if let Some(e) = failed
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
    {
        return Err(super::usage(format!(
            "the checkpoint could not be written ({e}); the search finished but nothing was printed or saved: fix the checkpoint's path or disk and rerun (the rows it holds are kept)"
        )));
    }
    Ok(witnesses)
}

/// With `--check-controller`: OSP's time into L within T from every state.
fn check_controller(
    a: &Args,
    setup: &Setup,
    problem: &Problem<'_>,
    states: &[[f64; 4]],
) -> Option<Vec<Option<f64>>> {
    use rayon::prelude::*;
    let CheckArg::Osp = a.check_controller?;
    let targets = Arc::new(TargetFamily::new(setup.lib.clone()));
    let p = problem.with_goal(Goal::Reach {
        horizon: setup.horizon,
    });
    Some(
        states
            .par_iter()
            .map(|x| {
                let mut osp =
                    Osp::new(setup.value.clone(), targets.clone(), a.beta, setup.osp_cfg).ok()?;
                reach_run(&p, &mut osp, x, setup.horizon).1
            })
            .collect(),
    )
}

/// The audit's rows.
fn audited_states(
    states: &[[f64; 4]],
    witnesses: &[Witness],
    values: &[f64],
    delta: f64,
    controller_times: &Option<Vec<Option<f64>>>,
) -> Vec<AuditedState> {
    states
        .iter()
        .zip(witnesses)
        .zip(values)
        .enumerate()
        .map(|(i, ((x, w), v))| AuditedState {
            x: *x,
            witness: w.found,
            witness_time: w.time,
            witness_cost: w.cost,
            rollouts: w.rollouts,
            parameterisation: w.parameterisation,
            segment_s: w.found.then_some(w.segment_s),
            plan: if w.found {
                w.sequence.clone()
            } else {
                Vec::new()
            },
            value_t: *v,
            value_inside: *v <= 0.0,
            value_inside_delta: *v <= delta,
            controller_time: controller_times.as_ref().map(|c| c[i]),
        })
        .collect()
}

/// The budgets of the convergence table: `--budgets`, else the run's budget alone.
fn convergence_budgets(a: &Args, budget: usize) -> Vec<usize> {
    let mut b: Vec<usize> = if a.budgets.is_empty() {
        vec![budget]
    } else {
        a.budgets.clone()
    };
    b.sort_unstable();
    b.dedup();
    b
}

fn pct(k: usize, n: usize) -> f64 {
    if n == 0 {
        0.0
    } else {
        100.0 * k as f64 / n as f64
    }
}

fn print_summary(a: &Args, setup: &Setup, s: &AuditSummary, search_s: f64) {
    println!(
        "audit of {} at beta {} ({} goal, budget {} rollouts/state, {search_s:.1} s)",
        setup.value_id,
        a.beta,
        if a.success { "success" } else { "reach" },
        setup.cfg.budget
    );
    println!("  states                 {}", s.n);
    println!(
        "  witnessed              {} ({:.1} %)",
        s.witnessed,
        pct(s.witnessed, s.n)
    );
    println!(
        "  value inside (V <= 0)  {}; under-estimates {} ({:.1} % of witnessed); unconfirmed inside {} ({:.1} % of inside)",
        s.value_inside,
        s.under_estimates,
        pct(s.under_estimates, s.witnessed),
        s.unconfirmed_inside,
        pct(s.unconfirmed_inside, s.value_inside)
    );
    println!(
        "  at delta {:.4}: inside {}; under-estimates {}; unconfirmed inside {}",
        setup.delta, s.value_inside_delta, s.under_estimates_delta, s.unconfirmed_inside_delta
    );
    if let (Some(r), Some([k, m])) = (
        s.controller_reached,
        s.controller_reached_of_confirmed_inside,
    ) {
        println!(
            "  OSP reached L within T from {r} of {} states; {k} of the {m} witnessed states the value calls inside ({:.1} %)",
            s.n,
            pct(k, m)
        );
    }
}

/// The convergence table as a plot: share and Wilson 95 % bounds (%) over log₂ budget.
fn convergence_svg(table: &[ConvergenceRow], title: &str) -> String {
    use gaitreach::eval::svg::{PALETTE, Panel, Series, panels_row};
    let series =
        |name: &str, color: &str, markers: bool, f: &dyn Fn(&ConvergenceRow) -> f64| Series {
            name: name.to_string(),
            color: color.to_string(),
            points: table
                .iter()
                .map(|r| ((r.budget as f64).log2(), 100.0 * f(r)))
                .collect(),
            markers,
        };
    let panel = Panel {
        title: String::new(),
        xlabel: "log2(rollouts per state)".into(),
        ylabel: "witnessed share (%)".into(),
        series: vec![
            series("share", PALETTE[0], true, &|r| r.share),
            series("share", PALETTE[0], false, &|r| r.share),
            series("Wilson 95 % low", PALETTE[5], false, &|r| r.wilson95[0]),
            series("Wilson 95 % high", PALETTE[5], false, &|r| r.wilson95[1]),
        ],
    };
    panels_row(title, &[panel], 640.0, 400.0)
}

fn print_convergence(table: &[ConvergenceRow]) {
    if table.len() < 2 {
        return;
    }
    println!("  budget   witnessed   share     Wilson 95 %       wall (est.)");
    for r in table {
        println!(
            "  {:>6}   {:>4}/{:<4}   {:>5.2} %   [{:.2}, {:.2}] %   {:>8.0} s",
            r.budget,
            r.witnessed,
            r.n,
            100.0 * r.share,
            100.0 * r.wilson95[0],
            100.0 * r.wilson95[1],
            r.wall_s_est
        );
    }
}

/// An earlier audit of the same states (`--baseline`): which of its witnesses this search
/// keeps, and which states only this search witnesses.
struct Baseline {
    file: String,
    found: Vec<bool>,
}

#[derive(serde::Serialize)]
struct BaselineComparison {
    file: String,
    baseline_witnessed: usize,
    kept: usize,
    lost: Vec<usize>,
    new: usize,
}

impl Baseline {
    fn compare(&self, witnesses: &[Witness]) -> BaselineComparison {
        let both = |f: &dyn Fn(bool, bool) -> bool| {
            self.found
                .iter()
                .zip(witnesses)
                .enumerate()
                .filter(|(_, (o, w))| f(**o, w.found))
                .map(|(i, _)| i)
                .collect::<Vec<_>>()
        };
        BaselineComparison {
            file: self.file.clone(),
            baseline_witnessed: self.found.iter().filter(|f| **f).count(),
            kept: both(&|o, n| o && n).len(),
            lost: both(&|o, n| o && !n),
            new: both(&|o, n| !o && n).len(),
        }
    }
}

impl BaselineComparison {
    fn print(&self) {
        println!(
            "  against {}: keeps {} of its {} witnesses, loses {} {:?}, adds {}",
            self.file,
            self.kept,
            self.baseline_witnessed,
            self.lost.len(),
            self.lost,
            self.new
        );
    }
}

fn read_baseline(
    path: &std::path::Path,
    beta: f64,
    success: bool,
    states: &[[f64; 4]],
) -> anyhow::Result<Baseline> {
    let (old, w) = read_reuse(path, beta, success)?;
    // serde_json's default float parsing can be one ulp off the written value.
    let same = old.len() == states.len()
        && old
            .iter()
            .zip(states)
            .all(|(a, b)| a.iter().zip(b).all(|(a, b)| (a - b).abs() <= 1e-12));
    if !same {
        return Err(super::usage(format!(
            "--baseline {}: it audits other states than this run (use the same --samples and --seed)",
            path.display()
        )));
    }
    Ok(Baseline {
        file: path.display().to_string(),
        found: w.iter().map(|w| w.found).collect(),
    })
}

/// States and witnesses of an earlier audit file.
fn read_reuse(
    path: &std::path::Path,
    beta: f64,
    success: bool,
) -> anyhow::Result<(Vec<[f64; 4]>, Vec<Witness>)> {
    let bad = |what: String| super::usage(format!("{}: {what}", path.display()));
    let f = read_audit(path)?;
    let goal = if success { "success" } else { "reach" };
    if f.goal != goal {
        return Err(bad(format!("its goal is {}, this audit's {goal}", f.goal)));
    }
    if (f.beta - beta).abs() > 1e-12 {
        return Err(bad(format!("it audits β = {}, not {beta}", f.beta)));
    }
    Ok((f.states, f.witnesses))
}

/// What `gaitreach audit --out` wrote, read back.
pub(super) struct AuditFile {
    pub beta: f64,
    pub goal: String,
    pub horizon: f64,
    pub command: String,
    pub states: Vec<[f64; 4]>,
    pub witnesses: Vec<Witness>,
}

/// Reads an audit file (`gaitreach audit --out`).
pub(super) fn read_audit(path: &std::path::Path) -> anyhow::Result<AuditFile> {
    let bad = |what: String| super::usage(format!("{}: {what}", path.display()));
    let text = std::fs::read_to_string(path).map_err(|e| bad(format!("cannot read: {e}")))?;
    let j: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| bad(format!("not JSON: {e}")))?;
    let num = |key: &str, v: &serde_json::Value| {
        v.as_f64()
            .ok_or_else(|| bad(format!("no number `{key}`: not an audit file")))
    };
    let beta = num("beta", &j["beta"])?;
    let horizon = num("horizon", &j["horizon"])?;
    let segment_s = num("search.segment_s", &j["search"]["segment_s"])?;
    let Some(goal) = j["goal"].as_str() else {
        return Err(bad("no `goal`: not an audit file".into()));
    };
    let Some(rows) = j["states"].as_array() else {
        return Err(bad("no states array".into()));
    };
    let mut states = Vec::with_capacity(rows.len());
    let mut witnesses = Vec::with_capacity(rows.len());
    for (i, r) in rows.iter().enumerate() {
        let row: ReusedRow =
            serde_json::from_value(r.clone()).map_err(|e| bad(format!("state {i}: {e}")))?;
        states.push(row.x);
        witnesses.push(Witness {
            found: row.witness,
            time: row.witness_time,
            cost: row.witness_cost.unwrap_or(f64::INFINITY),
            parameterisation: row.parameterisation,
            segment_s: row.segment_s.unwrap_or(segment_s),
            sequence: row.plan,
            rollouts: row.rollouts,
        });
    }
    Ok(AuditFile {
        beta,
        goal: goal.to_string(),
        horizon,
        command: j["command"].as_str().unwrap_or_default().to_string(),
        states,
        witnesses,
    })
}

#[derive(serde::Deserialize)]
struct ReusedRow {
    x: [f64; 4],
    witness: bool,
    witness_time: Option<f64>,
    witness_cost: Option<f64>,
    rollouts: usize,
    parameterisation: Parameterisation,
    #[serde(default)]
    segment_s: Option<f64>,
    #[serde(default)]
    plan: Vec<f64>,
}

/// The `--checkpoint` file: a JSON header line (what the audit is: a fingerprint of β, the
/// goal, the seed, the search settings and the states) and one JSON line per searched state.
mod checkpoint {
    use std::io::{BufRead, Write};
    use std::path::Path;
    use std::sync::Mutex;

    use gaitreach::eval::witness::{SearchConfig, Witness, WitnessRow};
    use sha2::{Digest, Sha256};

    const KIND: &str = "gaitreach-audit-checkpoint/1";

    /// SHA-256 of what decides the witnesses.
    pub fn fingerprint(
        beta: f64,
        success: bool,
        seed: u64,
        cfg: &SearchConfig,
        states: &[[f64; 4]],
    ) -> String {
        let mut h = Sha256::new();
        h.update(beta.to_le_bytes());
        h.update([u8::from(success)]);
        h.update(seed.to_le_bytes());
        h.update(serde_json::to_string(cfg).unwrap_or_default().as_bytes());
        for x in states {
            for v in x {
                h.update(v.to_le_bytes());
            }
        }
        h.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }

    #[derive(serde::Serialize, serde::Deserialize)]
    struct Header {
        kind: String,
        fingerprint: String,
        states: usize,
    }

    #[derive(serde::Serialize, serde::Deserialize)]
    struct Line {
        i: usize,
        #[serde(flatten)]
        w: WitnessRow,
    }

    /// Appends finished states; one line each, flushed.
    pub struct Writer(Mutex<std::fs::File>);

    impl Writer {
        pub fn append(&self, i: usize, w: &Witness) -> std::io::Result<()> {
            let line = serde_json::to_string(&Line {
                i,
                w: WitnessRow::from(w),
            })?;
            let mut f = self
                .0
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            writeln!(f, "{line}")?;
            f.flush()
        }
    }

    /// Opens (or creates) the checkpoint: the witnesses it holds, by state, and a writer.
    /// A torn last line (a kill mid-write) is dropped; the file is rewritten with the
    /// valid lines before appending.
    pub fn open(
        path: &Path,
        fingerprint: &str,
        n: usize,
    ) -> anyhow::Result<(Vec<Option<Witness>>, Writer)> {
        let bad =
            |what: String| super::super::usage(format!("--checkpoint {}: {what}", path.display()));
        let mut known = vec![None; n];
        let header = Header {
            kind: KIND.into(),
            fingerprint: fingerprint.into(),
            states: n,
        };
        let mut lines = vec![serde_json::to_string(&header)?];
        if path.exists() {
            let f = std::fs::File::open(path).map_err(|e| bad(format!("cannot read: {e}")))?;
            let mut it = std::io::BufReader::new(f).lines();
            let first = it
                .next()
                .transpose()
                .map_err(|e| bad(format!("cannot read: {e}")))?
                .unwrap_or_default();
            let h: Header = serde_json::from_str(&first)
                .map_err(|_| bad("not an audit checkpoint (no header line)".into()))?;
            if h.kind != KIND {
                return Err(bad(format!("a checkpoint of kind {}, not {KIND}", h.kind)));
            }
            if h.fingerprint != fingerprint || h.states != n {
                return Err(bad(
                    "it belongs to another audit (β, goal, seed, search settings or states differ); \
                     delete it or pass another --checkpoint"
                        .into(),
                ));
            }
            let rest: Vec<String> = it.map_while(Result::ok).collect();
            let last = rest.len().saturating_sub(1);
            for (k, l) in rest.into_iter().enumerate() {
                match serde_json::from_str::<Line>(&l) {
                    Ok(line) if line.i < n => {
                        known[line.i] = Some(Witness::from(line.w));
                        lines.push(l);
                    }
                    Ok(line) => {
                        return Err(bad(format!("line {}: state {} of {n}", k + 2, line.i)));
                    }
                    Err(_) if k == last => {} // torn by a kill: searched again
                    Err(e) => return Err(bad(format!("line {}: {e}", k + 2))),
                }
            }
        }
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|e| bad(format!("cannot create {}: {e}", dir.display())))?;
        }
        let tmp = path.with_extension("jsonl.tmp");
        std::fs::write(&tmp, lines.join("\n") + "\n")
            .map_err(|e| bad(format!("cannot write: {e}")))?;
        std::fs::rename(&tmp, path).map_err(|e| bad(format!("cannot write: {e}")))?;
        let f = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| bad(format!("cannot append: {e}")))?;
        Ok((known, Writer(Mutex::new(f))))
    }
}
