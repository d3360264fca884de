//! The parallel suite (native): every controller on every grid state, the BRT coverage
//! when a value function is supplied, the experiments, and the report files.

use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use rand::SeedableRng;
use rayon::prelude::*;
use serde::Serialize;

use super::svg::{CellMap, PALETTE, Panel, Series, panels_row};
use super::{
    EntryPhase, Factory, Grid, GridSpec, Outcome, Rate, Scenario, ScenarioRun, SuccessSpec,
    evaluate_state, run_scenario,
};
use crate::control::{
    Calibration, Controller, Desired, GaitSwitching, IoLin, Nmpc, NmpcConfig, NmpcLog, NmpcStats,
    Osp, OspConfig, SharedValue, SwitchPolicy,
};
use crate::gait::{Library, LibraryError};
use crate::reach::{TargetFamily, ValueFunction, ValueQuery};

/// What a [`Factory`] returns.
type Built = Result<Box<dyn Controller>, LibraryError>;

/// Why a suite cannot run.
#[derive(Debug, thiserror::Error)]
pub enum SuiteError {
    #[error("controller `{name}` cannot be built for gait β = {beta}: {source}")]
    Controller {
        name: String,
        beta: f64,
        #[source]
        source: LibraryError,
    },
}

/// A named controller factory. `nmpc_log`, when set, collects solver statistics.
#[derive(Clone)]
pub struct ControllerEntry {
    pub name: String,
    pub make: Factory,
    pub nmpc_log: Option<NmpcLog>,
}

impl ControllerEntry {
    pub fn new(name: impl Into<String>, make: Factory) -> Self {
        Self {
            name: name.into(),
            make,
            nmpc_log: None,
        }
    }
}

/// Controllers that need a value function: `osp` (OSP on the evaluated gait, with the
/// shooting law) and `osp-switch` (that OSP under Algorithm 1, desired gait = the
/// evaluated one); `osp-paper` and `osp-switch-paper` use the paper's one-step rule alone.
pub fn value_controller(
    name: &str,
    lib: &Library,
    vf: SharedValue,
    calib: Calibration,
) -> Option<ControllerEntry> {
    let targets = Arc::new(TargetFamily::new(lib.clone()));
    let (lo, hi) = lib.range();
    let cfg = if name.ends_with("-paper") {
        OspConfig::paper()
    } else {
        OspConfig::default()
    };
    let osp = move |vf: &SharedValue, t: &Arc<TargetFamily>, beta: f64| {
        Osp::new(vf.clone(), t.clone(), beta.clamp(lo, hi), cfg)
    };
    match name {
        "osp" | "osp-paper" => Some(ControllerEntry::new(
            name,
            Arc::new(move |beta: f64| -> Built { Ok(Box::new(osp(&vf, &targets, beta)?)) }),
        )),
        "osp-switch" | "osp-switch-nearest" | "osp-switch-paper" => {
            let policy = if name != "osp-switch-nearest" {
                SwitchPolicy::SmallestMargin
            } else {
                SwitchPolicy::NearestFeasible
            };
            Some(ControllerEntry::new(
                name,
                Arc::new(move |beta: f64| -> Built {
                    let c = osp(&vf, &targets, beta)?;
                    let mut s = GaitSwitching::new(c, Desired::Fixed(beta), calib.clone());
                    s.policy = policy;
                    Ok(Box::new(s))
                }),
            ))
        }
        _ => None,
    }
}

/// The controllers this module knows without a value function: `io` (π0) and `nmpc`.
/// Others are added by the caller with [`ControllerEntry::new`] (see [`value_controller`]).
pub fn builtin_controller(name: &str, lib: &Library) -> Option<ControllerEntry> {
    let lib = Arc::new(lib.clone());
    let (lo, hi) = lib.range();
    match name {
        "io" => {
            let l = lib.clone();
            Some(ControllerEntry::new(
                "io",
                Arc::new(move |beta: f64| -> Built {
                    let g = l.gait(beta.clamp(lo, hi))?;
                    Ok(Box::new(IoLin::new(l.params(), g.vc, l.gains())))
                }),
            ))
        }
        "nmpc" => {
            let log: NmpcLog = Arc::new(Mutex::new(NmpcStats::default()));
            let (l, lg) = (lib.clone(), log.clone());
            let make: Factory = Arc::new(move |beta: f64| -> Built {
                let g = l.gait(beta.clamp(lo, hi))?;
                Ok(Box::new(
                    Nmpc::new(
                        l.params(),
                        l.sim_config(),
                        g.vc,
                        l.gains(),
                        NmpcConfig::default(),
                    )
                    .with_log(lg.clone()),
                ))
            });
            Some(ControllerEntry {
                name: "nmpc".into(),
                make,
                nmpc_log: Some(log),
            })
        }
        _ => None,
    }
}

/// Options of [`run_suite`].
#[derive(Clone, Debug, Serialize)]
pub struct SuiteOptions {
    pub grid: GridSpec,
    pub spec: SuccessSpec,
    /// Evaluate a random subset of this many (filtered) states.
    pub subsample: Option<usize>,
    pub seed: u64,
    /// BRT level δ: coverage is reported for `V <= 0` and `V <= δ`.
    pub delta: f64,
    pub progress: bool,
}

impl Default for SuiteOptions {
    fn default() -> Self {
        Self {
            grid: GridSpec::paper(),
            spec: SuccessSpec::paper(),
            subsample: None,
            seed: 1,
            delta: 0.05,
            progress: false,
        }
    }
}

/// NMPC solver statistics in the report.
#[derive(Clone, Debug, Serialize)]
pub struct NmpcSummary {
    pub config: NmpcConfig,
    pub solves: usize,
    pub converged: Rate,
    pub not_converged_used_last_iterate: usize,
    pub fallbacks_to_pi0: usize,
    pub mean_iterations: f64,
    pub mean_cost_evals_per_solve: f64,
    pub mean_grad_evals_per_solve: f64,
    /// Mean time of one forward-difference gradient (µs).
    pub grad_us_mean: f64,
    pub solve_ms_median: f64,
    pub solve_ms_p95: f64,
    pub solve_ms_max: f64,
}

/// One controller's results.
#[derive(Clone, Debug, Serialize)]
pub struct ControllerResult {
    pub name: String,
    pub success: Rate,
    pub entered: Rate,
    pub fell_before_entry: usize,
    pub no_entry: usize,
    pub fell_after_entry: usize,
    /// Falls by reason (before or after entry).
    pub fall_reasons: Vec<(String, usize)>,
    /// Among successes: `l <= 0` still holds at the last confirmation strike.
    pub in_target_after_confirmation: Rate,
    /// Gaits entered (for a switching controller) and how often.
    pub entered_betas: Vec<(f64, usize)>,
    pub success_inside_brt: Option<Rate>,
    pub success_outside_brt: Option<Rate>,
    pub wall_s: f64,
    pub simulated_s: f64,
    pub nmpc: Option<NmpcSummary>,
    #[serde(skip)]
    pub outcomes: Vec<Outcome>,
}

/// BRT coverage of the evaluated states.
#[derive(Clone, Debug, Serialize)]
pub struct BrtSummary {
    pub horizon: f64,
    pub delta: f64,
    pub inside: Rate,
    pub inside_delta: Rate,
    #[serde(skip)]
    pub values: Vec<f64>,
}

/// Everything the suite measured.
#[derive(Clone, Debug, Serialize)]
pub struct SuiteResult {
    pub options: SuiteOptions,
    pub grid_total: usize,
    pub grid_filtered_out: usize,
    pub grid_valid: usize,
    pub evaluated: usize,
    pub threads: usize,
    pub controllers: Vec<ControllerResult>,
    pub brt: Option<BrtSummary>,
    pub wall_s: f64,
    #[serde(skip)]
    pub grid: Grid,
    /// Indices into `grid.states` that were evaluated.
    #[serde(skip)]
    pub indices: Vec<usize>,
}

fn pick(grid: &Grid, opts: &SuiteOptions) -> Vec<usize> {
    let n = grid.states.len();
    match opts.subsample {
        Some(m) if m < n => {
            let mut rng = rand_pcg::Pcg64::seed_from_u64(opts.seed);
            let mut v = rand::seq::index::sample(&mut rng, n, m).into_vec();
            v.sort_unstable();
            v
        }
        _ => (0..n).collect(),
    }
}

/// Runs every controller on the grid (rayon over states, one controller after another).
pub fn run_suite(
    lib: &Library,
    entries: &[ControllerEntry],
    vf: Option<&dyn ValueFunction>,
    opts: &SuiteOptions,
) -> Result<SuiteResult, SuiteError> {
    let t_all = Instant::now();
    let params = lib.params();
    let cfg = lib.sim_config();
    let gains = lib.gains();
    let fam = TargetFamily::new(lib.clone());
    let grid = Grid::new(opts.grid, &params);
    let indices = pick(&grid, opts);
    let brt = vf.map(|vf| {
        let queries: Vec<ValueQuery> = indices
            .iter()
            .map(|&i| ValueQuery {
                t: vf.horizon(),
                x: grid.states[i],
                beta: opts.spec.beta,
            })
            .collect();
        let values = vf.values(&queries);
        let n = values.len();
        BrtSummary {
            horizon: vf.horizon(),
            delta: opts.delta,
            inside: Rate::new(values.iter().filter(|v| **v <= 0.0).count(), n),
            inside_delta: Rate::new(values.iter().filter(|v| **v <= opts.delta).count(), n),
            values,
        }
    });
    let mut controllers = Vec::new();
    for e in entries {
        if let Some(log) = &e.nmpc_log
            && let Ok(mut g) = log.lock()
        {
            *g = NmpcStats::default();
        }
        let t0 = Instant::now();
        let bar = if opts.progress {
            ProgressBar::new(indices.len() as u64)
        } else {
            ProgressBar::hidden()
        };
        if let Ok(style) = ProgressStyle::with_template(
            "{prefix:>6} [{elapsed_precise}] {wide_bar} {pos}/{len} (eta {eta})",
        ) {
            bar.set_style(style);
        }
        bar.set_prefix(e.name.clone());
        let beta = opts.spec.beta;
        let build_error = |source| SuiteError::Controller {
            name: e.name.clone(),
            beta,
            source,
        };
        // Refuse before the run rather than in the middle of it.
        (e.make)(beta).map_err(build_error)?;
        let outcomes: Vec<Outcome> = indices
            .par_iter()
            .map(|&i| {
                let mut ctrl = (e.make)(beta).map_err(build_error)?;
                let o = evaluate_state(
                    params,
                    cfg,
                    &fam,
                    gains,
                    &opts.spec,
                    ctrl.as_mut(),
                    &grid.states[i],
                );
                bar.inc(1);
                Ok(o)
            })
            .collect::<Result<_, SuiteError>>()?;
        bar.finish_and_clear();
        let wall_s = t0.elapsed().as_secs_f64();
        controllers.push(summarise(e, outcomes, brt.as_ref(), wall_s));
    }
    Ok(SuiteResult {
        options: opts.clone(),
        grid_total: grid.total,
        grid_filtered_out: grid.filtered_out,
        grid_valid: grid.states.len(),
        evaluated: indices.len(),
        threads: rayon::current_num_threads(),
        controllers,
        brt,
        wall_s: t_all.elapsed().as_secs_f64(),
        grid,
        indices,
    })
}

fn summarise(
    e: &ControllerEntry,
    outcomes: Vec<Outcome>,
    brt: Option<&BrtSummary>,
    wall_s: f64,
) -> ControllerResult {
    let n = outcomes.len();
    let count = |p: EntryPhase| outcomes.iter().filter(|o| o.phase == p).count();
    let succ = count(EntryPhase::Success);
    let mut betas: Vec<(f64, usize)> = Vec::new();
    for o in outcomes.iter().filter(|o| o.success()) {
        if let Some((_, _, b)) = o.entry {
            match betas.iter_mut().find(|(x, _)| (*x - b).abs() < 1e-9) {
                Some(slot) => slot.1 += 1,
                None => betas.push((b, 1)),
            }
        }
    }
    betas.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut fall_reasons: Vec<(String, usize)> = Vec::new();
    for f in outcomes.iter().filter_map(|o| o.fall) {
        match fall_reasons.iter_mut().find(|(n, _)| n == f.name()) {
            Some(slot) => slot.1 += 1,
            None => fall_reasons.push((f.name().to_string(), 1)),
        }
    }
    fall_reasons.sort_by_key(|b| std::cmp::Reverse(b.1));
    let split = brt.map(|b| {
        let (mut ki, mut ni, mut ko, mut no) = (0, 0, 0, 0);
        for (o, v) in outcomes.iter().zip(&b.values) {
            if *v <= 0.0 {
                ni += 1;
                ki += usize::from(o.success());
            } else {
                no += 1;
                ko += usize::from(o.success());
            }
        }
        (Rate::new(ki, ni), Rate::new(ko, no))
    });
    let nmpc = e.nmpc_log.as_ref().and_then(|l| l.lock().ok()).map(|s| {
        let (med, p95, max) = s.solve_ms_quantiles();
        NmpcSummary {
            config: NmpcConfig::default(),
            solves: s.solves,
            converged: Rate::new(s.converged, s.solves),
            not_converged_used_last_iterate: s.not_converged_used,
            fallbacks_to_pi0: s.fallbacks,
            mean_iterations: s.iterations as f64 / s.solves.max(1) as f64,
            mean_cost_evals_per_solve: s.cost_evals as f64 / s.solves.max(1) as f64,
            mean_grad_evals_per_solve: s.grad_evals as f64 / s.solves.max(1) as f64,
            grad_us_mean: s.grad_us_total / s.grad_evals.max(1) as f64,
            solve_ms_median: med,
            solve_ms_p95: p95,
            solve_ms_max: max,
        }
    });
    ControllerResult {
        name: e.name.clone(),
        success: Rate::new(succ, n),
        entered: Rate::new(outcomes.iter().filter(|o| o.entry.is_some()).count(), n),
        fell_before_entry: count(EntryPhase::FellBeforeEntry),
        no_entry: count(EntryPhase::NoEntry),
        fell_after_entry: count(EntryPhase::FellAfterEntry),
        fall_reasons,
        in_target_after_confirmation: Rate::new(
            outcomes
                .iter()
                .filter(|o| o.success() && o.final_l.is_some_and(|l| l <= 0.0))
                .count(),
            succ,
        ),
        entered_betas: betas,
        success_inside_brt: split.map(|s| s.0),
        success_outside_brt: split.map(|s| s.1),
        wall_s,
        simulated_s: outcomes.iter().map(|o| o.sim_time).sum(),
        nmpc,
        outcomes,
    }
}

/// Runs every scenario with every controller (in parallel); a controller that cannot be
/// built for a scenario's gait is an error naming both.
pub fn run_experiments(
    lib: &Library,
    scenarios: &[Scenario],
    entries: &[ControllerEntry],
) -> Result<Vec<ScenarioRun>, SuiteError> {
    let jobs: Vec<(&Scenario, &ControllerEntry)> = scenarios
        .iter()
        .flat_map(|s| entries.iter().map(move |e| (s, e)))
        .collect();
    jobs.par_iter()
        .map(|(s, e)| {
            run_scenario(s, lib, lib.params(), lib.sim_config(), &e.name, &e.make).map_err(
                |source| SuiteError::Controller {
                    name: format!("{} (scenario {})", e.name, s.name),
                    beta: s.beta_at(0),
                    source,
                },
            )
        })
        .collect()
}

/// The hit map of one controller: success fraction per (q1, q2) cell.
pub fn hit_map(res: &SuiteResult, c: &ControllerResult) -> CellMap {
    let spec = res.grid.spec;
    let mut hits = vec![vec![(0usize, 0usize); spec.q2.2]; spec.q1.2];
    for (o, &i) in c.outcomes.iter().zip(&res.indices) {
        let (a, b) = res.grid.cells[i];
        hits[a][b].1 += 1;
        hits[a][b].0 += usize::from(o.success());
    }
    CellMap {
        title: format!(
            "{}: success from (q1, q2), fraction of (dq1, dq2) — {}",
            c.name,
            c.success.pretty()
        ),
        xlabel: "q1 (rad)".into(),
        ylabel: "q2 (rad)".into(),
        x_range: (spec.q1.0, spec.q1.1),
        y_range: (spec.q2.0, spec.q2.1),
        values: hits
            .iter()
            .map(|col| {
                col.iter()
                    .map(|&(k, n)| (n > 0).then(|| k as f64 / n as f64))
                    .collect()
            })
            .collect(),
    }
}

/// The three panels of a scenario run: β over time, the q1–q2 path, phase portraits.
pub fn scenario_svg(runs: &[&ScenarioRun], sc: &Scenario) -> String {
    let mut beta = Panel {
        title: "gait β over time".into(),
        xlabel: "t (s)".into(),
        ylabel: "β (rad)".into(),
        series: vec![],
    };
    let mut path = Panel {
        title: "q1–q2 path".into(),
        xlabel: "q1 (rad)".into(),
        ylabel: "q2 (rad)".into(),
        series: vec![],
    };
    let mut phase = Panel {
        title: "phase portrait q1–dq1".into(),
        xlabel: "q1 (rad)".into(),
        ylabel: "dq1 (rad/s)".into(),
        series: vec![],
    };
    // β against time as a line.
    let over_time = |name: String, color: String, times: &[f64], betas: &[f64]| Series {
        name,
        color,
        points: times.iter().zip(betas).map(|(t, b)| (*t, *b)).collect(),
        markers: false,
    };
    if let Some(r) = runs.first() {
        beta.series.push(over_time(
            "commanded".into(),
            PALETTE[5].into(),
            &r.times,
            &r.beta_cmd,
        ));
    }
    for (k, r) in runs.iter().enumerate() {
        let color = PALETTE[k % 5].to_string();
        let fell = if r.fall.is_some() { " (fell)" } else { "" };
        beta.series.push(over_time(
            format!("{} active{fell}", r.controller),
            color.clone(),
            &r.times,
            &r.beta_active,
        ));
        // Lines break at each strike (the impact map jumps the state).
        let broken = |f: &dyn Fn(&[f64; 4]) -> (f64, f64)| {
            let mut v = Vec::with_capacity(r.states.len() + r.steps + 1);
            for (i, x) in r.states.iter().enumerate() {
                if i > 0 && r.step_of.get(i) != r.step_of.get(i - 1) {
                    v.push((f64::NAN, f64::NAN));
                }
                v.push(f(x));
            }
            v
        };
        path.series.push(Series {
            name: format!("{}{fell}", r.controller),
            color: color.clone(),
            points: broken(&|x| (x[0], x[1])),
            markers: false,
        });
        phase.series.push(Series {
            name: format!("{}{fell}", r.controller),
            color,
            points: broken(&|x| (x[0], x[2])),
            markers: false,
        });
    }
    panels_row(
        &format!("{}: {}", sc.name, sc.description),
        &[beta, path, phase],
        380.0,
        300.0,
    )
}

/// Extra lines of the report: the success rate under a longer entry window (how much the
/// "within two steps" cut decides), and the experiments' wall time.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ReportExtras {
    /// `(entry_strikes, controller, success)`.
    pub sensitivity: Vec<(usize, String, Rate)>,
    pub experiments_wall_s: f64,
    /// The limit: test states with a success witness (`gaitreach audit --success`), a
    /// lower bound on what any controller reaches, with where it came from.
    pub limit: Option<Limit>,
}

/// A success-witness audit as a report row.
#[derive(Clone, Debug, Serialize)]
pub struct Limit {
    pub success: Rate,
    /// Rollouts per state at most.
    pub budget: usize,
    /// The audit file and its command.
    pub source: String,
    pub command: String,
}

/// The paper's numbers.
const PAPER_BRT: f64 = 13.74;
const PAPER_OSP: f64 = 25.7;

/// Writes results.json, report.md, hit maps and experiment plots into `out`.
pub fn write_report(
    res: &SuiteResult,
    scenarios: &[Scenario],
    runs: &[ScenarioRun],
    extras: &ReportExtras,
    command: &str,
    commit: &str,
    out: &Path,
) -> std::io::Result<()> {
    std::fs::create_dir_all(out)?;
    let scen_json: Vec<serde_json::Value> = runs
        .iter()
        .map(|r| {
            serde_json::json!({
                "scenario": r.name,
                "controller": r.controller,
                "steps": r.steps,
                "fell": r.fall.is_some(),
                "fall_reason": r.fall.map(|f| f.name()),
                "duration_s": r.times.last().copied().unwrap_or(0.0),
                "push_times": r.push_times,
            })
        })
        .collect();
    let json = serde_json::json!({
        "command": command,
        "commit": commit,
        "paper": {"brt_coverage_percent": PAPER_BRT, "osp_success_percent": PAPER_OSP,
                  "io_and_nmpc": "about 10 points below OSP"},
        "grid": {
            "definition": "(q1,q2) 12 x 22 regular over [-0.3,0.3] x [-1,1] (end points included); at each, (dq1,dq2) 5 x 5 regular over [-1,1] x [-2.5,2.5]",
            "total": res.grid_total, "filtered_out_swing_foot_below_ground": res.grid_filtered_out,
            "valid": res.grid_valid, "evaluated": res.evaluated },
        "success_definition": SUCCESS_TEXT,
        "suite": res,
        "sensitivity_entry_window": extras.sensitivity,
        "experiments_wall_s": extras.experiments_wall_s,
        "limit": extras.limit,
        "scenarios": {"definitions": scenarios, "runs": scen_json},
    });
    std::fs::write(
        out.join("results.json"),
        serde_json::to_string_pretty(&json).map_err(std::io::Error::other)?,
    )?;
    for c in &res.controllers {
        std::fs::write(
            out.join(format!("hitmap_{}.svg", c.name)),
            hit_map(res, c).to_svg(),
        )?;
    }
    for sc in scenarios {
        let rs: Vec<&ScenarioRun> = runs.iter().filter(|r| r.name == sc.name).collect();
        if !rs.is_empty() {
            std::fs::write(
                out.join(format!("exp_{}.svg", sc.name)),
                scenario_svg(&rs, sc),
            )?;
        }
    }
    std::fs::write(
        out.join("report.md"),
        report_md(res, scenarios, runs, extras, command, commit),
    )?;
    Ok(())
}

pub const SUCCESS_TEXT: &str = "From x0 at t = 0 (a fresh step) the controller runs under the 1 ms zero-order hold. Entry: l(x; beta) <= 0 (exact target, beta = the controller's active gait, else 0.13) at a hold instant before the second foot strike or at the post-impact state of strike 1 or 2, with no fall before. Confirmation: from the entry instant pi0 of that gait takes over and the walker must complete 3 more foot strikes without a fall. Success = entry and confirmation.";

fn report_md(
    res: &SuiteResult,
    scenarios: &[Scenario],
    runs: &[ScenarioRun],
    extras: &ReportExtras,
    command: &str,
    commit: &str,
) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Paper reproduction: stabilisation success over the 6,600-state grid\n"
    );
    let _ = writeln!(
        s,
        "Generated by `{command}` at commit `{commit}` ({} rayon threads, wall time {:.1} s).\n",
        res.threads, res.wall_s
    );
    let _ = writeln!(s, "## Test grid\n");
    let _ = writeln!(
        s,
        "(q1, q2) on a regular 12 × 22 grid over [-0.3, 0.3] × [-1.0, 1.0] (end points included), and at each point the 5 × 5 combinations of dq1 ∈ {{-1, -0.5, 0, 0.5, 1}}, dq2 ∈ {{-2.5, -1.25, 0, 1.25, 2.5}}: 12 · 22 · 25 = {} states. {} have the swing foot below the ground and are removed: **{} states remain**{}.\n",
        res.grid_total,
        res.grid_filtered_out,
        res.grid_valid,
        if res.evaluated < res.grid_valid {
            format!(
                " ({} evaluated: random subsample, seed {})",
                res.evaluated, res.options.seed
            )
        } else {
            String::new()
        }
    );
    let _ = writeln!(
        s,
        "## Success definition (identical for every controller)\n\n{SUCCESS_TEXT}\n"
    );
    let _ = writeln!(
        s,
        "## Results (target gait β = {}), rates with Wilson 95 % intervals\n",
        res.options.spec.beta
    );
    let _ = writeln!(s, "| quantity | paper | ours |\n|---|---|---|");
    let brt = match &res.brt {
        Some(b) => format!(
            "{} (V(T,x) ≤ 0); {} (V ≤ δ = {})",
            b.inside.pretty(),
            b.inside_delta.pretty(),
            b.delta
        ),
        None => "not computed: no value function supplied".into(),
    };
    let _ = writeln!(
        s,
        "| BRT coverage V(T, x; 0.13) ≤ 0 | {PAPER_BRT} % | {brt} |"
    );
    let paper_of = |name: &str| match name {
        "osp" => format!("{PAPER_OSP} % (the paper's one-step rule)"),
        "osp-paper" => format!("{PAPER_OSP} %"),
        "osp-switch-paper" => "n/a".to_string(),
        "osp-switch" => "n/a".to_string(),
        "osp-switch-nearest" => "n/a (our policy variant)".to_string(),
        "osp-grid" => "n/a (OSP on our grid reference's value)".to_string(),
        "io" | "nmpc" => "≈ 15.7 % (\"about 10 % lower\" than 25.7 %)".to_string(),
        _ => "—".to_string(),
    };
    for c in &res.controllers {
        let _ = writeln!(
            s,
            "| success: {} | {} | {} |",
            c.name,
            paper_of(&c.name),
            c.success.pretty()
        );
    }
    if let Some(l) = &extras.limit {
        let _ = writeln!(
            s,
            "| **limit**: a success witness exists (`gaitreach audit --success`, ≤ {} rollouts/state; a lower bound on any controller) | — | {} |",
            l.budget,
            l.success.pretty()
        );
    }
    for name in ["osp", "osp-switch"] {
        if !res.controllers.iter().any(|c| c.name == name) {
            let _ = writeln!(
                s,
                "| success: {name} | {} | not run (not in --controllers) |",
                paper_of(name)
            );
        }
    }
    let _ = writeln!(
        s,
        "\n### Breakdown\n\n| controller | entered L | fell before entry | no entry in 2 steps | fell after entry | in L after confirmation | inside BRT | outside BRT | wall (s) |\n|---|---|---|---|---|---|---|---|---|"
    );
    for c in &res.controllers {
        let opt = |r: &Option<Rate>| r.map_or("—".to_string(), |r| r.pretty());
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {:.1} |",
            c.name,
            c.entered.pretty(),
            c.fell_before_entry,
            c.no_entry,
            c.fell_after_entry,
            c.in_target_after_confirmation.pretty(),
            opt(&c.success_inside_brt),
            opt(&c.success_outside_brt),
            c.wall_s
        );
    }
    let _ = writeln!(s, "\nFalls by reason:\n");
    for c in &res.controllers {
        let r: Vec<String> = c
            .fall_reasons
            .iter()
            .map(|(n, k)| format!("{n} {k}"))
            .collect();
        let _ = writeln!(s, "- {}: {}", c.name, r.join(", "));
    }
    if !extras.sensitivity.is_empty() {
        let _ = writeln!(
            s,
            "\nSensitivity to the entry window (same confirmation, more strikes allowed before entry):\n\n| controller | entry by strike | success |\n|---|---|---|"
        );
        for c in &res.controllers {
            let _ = writeln!(
                s,
                "| {} | {} | {} |",
                c.name,
                res.options.spec.entry_strikes,
                c.success.pretty()
            );
        }
        for (k, n, r) in &extras.sensitivity {
            let _ = writeln!(s, "| {n} | {k} | {} |", r.pretty());
        }
    }
    for c in &res.controllers {
        if c.entered_betas.len() > 1 {
            let _ = writeln!(s, "\n{} entered gaits: {:?}", c.name, c.entered_betas);
        }
    }
    for c in &res.controllers {
        if let Some(n) = &c.nmpc {
            let _ = writeln!(
                s,
                "\n### NMPC solver\n\nHorizon {} s, {} piecewise-constant segments of {:.0} ms, |u| ≤ 4 (PANOC box projection), prediction by RK4 of {:.0} ms through `walker::flow` (impacts located and applied), re-plan every {:.0} ms and at each strike, forward-difference gradient, warm start = better of shifted previous plan and π0's open-loop plan, PANOC tolerance {:e}, max {} iterations, L-BFGS memory {}.\n",
                n.config.horizon_s,
                n.config.segments,
                1000.0 * n.config.horizon_s / n.config.segments as f64,
                1000.0 * n.config.pred_dt_s,
                1000.0 * n.config.replan_s,
                n.config.tolerance,
                n.config.max_iter,
                n.config.lbfgs_memory
            );
            let _ = writeln!(
                s,
                "- solves: {}; converged {}; stopped at max_iter and used the last iterate: {}; fell back to π0: {}",
                n.solves,
                n.converged.pretty(),
                n.not_converged_used_last_iterate,
                n.fallbacks_to_pi0
            );
            let _ = writeln!(
                s,
                "- solve time per re-plan: median {:.3} ms, p95 {:.3} ms, max {:.3} ms; mean {:.1} PANOC iterations (one thread of {})",
                n.solve_ms_median, n.solve_ms_p95, n.solve_ms_max, n.mean_iterations, res.threads
            );
            let _ = writeln!(
                s,
                "- per solve: {:.1} cost evaluations, {:.1} gradients; one forward-difference gradient takes {:.1} µs on average (about (N+1)/2 = 4 rollouts: each perturbed rollout restarts at its segment)",
                n.mean_cost_evals_per_solve, n.mean_grad_evals_per_solve, n.grad_us_mean
            );
        }
    }
    let _ = writeln!(s, "\n## Hit maps\n");
    for c in &res.controllers {
        let _ = writeln!(s, "![{0}](hitmap_{0}.svg)", c.name);
    }
    let _ = writeln!(
        s,
        "\n## Experiments (paper Figs. 6–7)\n\nβ = 0.1485 of the paper lies outside our library's range [0.072, 0.145]; its push scenario tracks 0.145. Every controller of the suite runs every scenario. Fixed-gait controllers (π0, NMPC, OSP) are rebuilt for the commanded β at each strike where it changes; `osp-switch` takes the command as its desired gait β* and Algorithm 1 decides at that strike whether to adopt it (it may refuse an infeasible one and pick another). `push_0096_switch` is a *scripted* switch to β = 0.13 at the strike after the push, for comparison with what Algorithm 1 chooses by itself in `push_0096`.\n"
    );
    let _ = writeln!(
        s,
        "| scenario | controller | strikes | outcome |\n|---|---|---|---|"
    );
    for r in runs {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            r.name,
            r.controller,
            r.steps,
            r.fall
                .map_or("walked".to_string(), |f| format!("fell ({})", f.name()))
        );
    }
    for sc in scenarios {
        let _ = writeln!(
            s,
            "\n**{}** — {}\n\n![{0}](exp_{0}.svg)",
            sc.name, sc.description
        );
    }
    s
}
