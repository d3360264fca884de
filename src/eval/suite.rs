//! The parallel suite (native): every controller on every grid state, the BRT coverage
//! when a value function is supplied, and the experiments. Controllers come from
//! `registry`, the report files from `report`.

use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use rand::SeedableRng;
use rayon::prelude::*;
use serde::Serialize;

use super::registry::{ControllerEntry, LoopKey};
use super::{
    EntryPhase, Grid, GridSpec, Outcome, Rate, Scenario, ScenarioRun, SuccessSpec, evaluate_state,
    run_scenario,
};
use crate::control::{NmpcConfig, NmpcStats};
use crate::gait::Library;
use crate::reach::{TargetFamily, ValueFunction, ValueQuery};

/// Why a suite cannot run.
#[derive(Debug, thiserror::Error)]
pub enum SuiteError {
    /// A controller could not be built for a gait.
    #[error("controller `{name}` cannot be built for gait β = {beta}: {source}")]
    Controller {
        /// Name of the controller entry.
        name: String,
        /// Gait β it was asked for (rad).
        beta: f64,
        /// Why the build failed.
        #[source]
        source: crate::control::BuildError,
    },
}

/// Options of [`run_suite`].
#[derive(Clone, Debug, Serialize)]
pub struct SuiteOptions {
    /// Axes of the grid of initial states.
    pub grid: GridSpec,
    /// What counts as a success.
    pub spec: SuccessSpec,
    /// Evaluate a random subset of this many (filtered) states.
    pub subsample: Option<usize>,
    /// Seed of the random subset (see `subsample`).
    pub seed: u64,
    /// BRT level δ: coverage is reported for `V <= 0` and `V <= δ`.
    pub delta: f64,
    /// Show a progress bar on the terminal.
    pub progress: bool,
    /// Take a controller's outcome on a state from a run of a wrapper of it (its entry's
    /// `base`) that ran as it there ([`crate::control::Controller::ran_as_base`]), instead
    /// of simulating the same closed loop again. The outcomes are the same either way;
    /// `false` simulates every controller on every state.
    pub share_base: bool,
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
            share_base: true,
        }
    }
}

/// NMPC solver statistics in the report.
#[derive(Clone, Debug, Serialize)]
pub struct NmpcSummary {
    /// NMPC settings recorded with the statistics ([`NmpcConfig::default`]).
    pub config: NmpcConfig,
    /// Number of NMPC solves.
    pub solves: usize,
    /// Solves that converged, out of `solves`.
    pub converged: Rate,
    /// Solves that did not converge and whose last iterate was used.
    pub not_converged_used_last_iterate: usize,
    /// Solves after which the controller fell back to π0.
    pub fallbacks_to_pi0: usize,
    /// Mean optimiser iterations per solve.
    pub mean_iterations: f64,
    /// Mean cost evaluations per solve.
    pub mean_cost_evals_per_solve: f64,
    /// Mean gradient evaluations per solve.
    pub mean_grad_evals_per_solve: f64,
    /// Mean time of one forward-difference gradient (µs).
    pub grad_us_mean: f64,
    /// Median wall time of a solve (ms).
    pub solve_ms_median: f64,
    /// 95th-percentile wall time of a solve (ms).
    pub solve_ms_p95: f64,
    /// Longest wall time of a solve (ms).
    pub solve_ms_max: f64,
}

/// One controller's results.
#[derive(Clone, Debug, Serialize)]
pub struct ControllerResult {
    /// Controller name.
    pub name: String,
    /// States whose run succeeded.
    pub success: Rate,
    /// States whose run entered `L` (whether or not confirmed).
    pub entered: Rate,
    /// Runs that fell before entering `L`.
    pub fell_before_entry: usize,
    /// Runs that completed the entry window without entering `L`.
    pub no_entry: usize,
    /// Runs that entered `L` and then fell under π0.
    pub fell_after_entry: usize,
    /// Falls by reason (before or after entry).
    pub fall_reasons: Vec<(String, usize)>,
    /// Among successes: `l <= 0` still holds at the last confirmation strike.
    pub in_target_after_confirmation: Rate,
    /// Gaits entered (for a switching controller) and how often.
    pub entered_betas: Vec<(f64, usize)>,
    /// Success rate among states inside the BRT (`V <= 0`); `None` without a value function.
    pub success_inside_brt: Option<Rate>,
    /// Success rate among states outside the BRT (`V > 0`); `None` without a value function.
    pub success_outside_brt: Option<Rate>,
    /// Wall time of its own runs (not of the states taken from `shared`).
    pub wall_s: f64,
    /// Simulated time summed over all runs (s).
    pub simulated_s: f64,
    /// NMPC solver statistics, for an NMPC controller.
    pub nmpc: Option<NmpcSummary>,
    /// States whose outcome came from a wrapper's run ([`SuiteOptions::share_base`]).
    pub shared: Option<SharedOutcomes>,
    /// Outcome per evaluated state, in the order of [`SuiteResult::indices`].
    #[serde(skip)]
    pub outcomes: Vec<Outcome>,
}

/// A controller's outcomes taken from runs of its wrappers, which ran as it on those states.
#[derive(Clone, Debug, Serialize)]
pub struct SharedOutcomes {
    /// The wrappers, in the order they were asked.
    pub from: Vec<String>,
    /// States taken from them (the controller itself ran on the rest).
    pub states: usize,
}

/// BRT coverage of the evaluated states.
#[derive(Clone, Debug, Serialize)]
pub struct BrtSummary {
    /// Horizon `T` at which the value was read (s).
    pub horizon: f64,
    /// BRT level δ.
    pub delta: f64,
    /// Evaluated states with `V(T, x; β) <= 0`.
    pub inside: Rate,
    /// Evaluated states with `V(T, x; β) <= δ`.
    pub inside_delta: Rate,
    /// Value `V(T, x; β)` per evaluated state.
    #[serde(skip)]
    pub values: Vec<f64>,
}

/// Everything the suite measured.
#[derive(Clone, Debug, Serialize)]
pub struct SuiteResult {
    /// The options the suite ran with.
    pub options: SuiteOptions,
    /// Grid states before filtering.
    pub grid_total: usize,
    /// Grid states removed (swing foot below the ground).
    pub grid_filtered_out: usize,
    /// Grid states left after filtering.
    pub grid_valid: usize,
    /// States evaluated (after subsampling).
    pub evaluated: usize,
    /// Worker threads used.
    pub threads: usize,
    /// Results per controller, in the order given.
    pub controllers: Vec<ControllerResult>,
    /// BRT coverage, when a value function was given.
    pub brt: Option<BrtSummary>,
    /// Wall time of the whole suite (s).
    pub wall_s: f64,
    /// The grid of initial states.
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
/// With [`SuiteOptions::share_base`] a wrapper runs before its base, and the base then
/// runs only on the states where no wrapper ran as it.
pub fn run_suite(
    lib: &Library,
    entries: &[ControllerEntry],
    vf: Option<&dyn ValueFunction>,
    opts: &SuiteOptions,
) -> Result<SuiteResult, SuiteError> {
    let t_all = Instant::now();
    let params = lib.params();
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
    // The bases some wrapper in the list runs as. Wrappers run first, so that a base runs
    // only where none ran as it.
    let mut known: Vec<SharedBase> = entries
        .iter()
        .filter_map(|e| e.key.clone())
        .filter(|k| opts.share_base && entries.iter().any(|w| w.base.as_ref() == Some(k)))
        .map(|key| SharedBase {
            key,
            from: Vec::new(),
            outcomes: vec![None; indices.len()],
        })
        .collect();
    let slot = |known: &[SharedBase], key: &Option<LoopKey>| {
        key.as_ref()
            .and_then(|key| known.iter().position(|b| b.key == *key))
    };
    let is_base = |e: &ControllerEntry| slot(&known, &e.key).is_some();
    let order: Vec<usize> = (0..entries.len())
        .filter(|&k| !is_base(&entries[k]))
        .chain((0..entries.len()).filter(|&k| is_base(&entries[k])))
        .collect();
    let mut results: Vec<Option<ControllerResult>> = vec![None; entries.len()];
    for k in order {
        let e = &entries[k];
        if let Some(log) = &e.nmpc_log
            && let Ok(mut g) = log.lock()
        {
            *g = NmpcStats::default();
        }
        let given = slot(&known, &e.key);
        let reuse: Option<&[Option<Outcome>]> = given.map(|g| known[g].outcomes.as_slice());
        let t0 = Instant::now();
        let runs = run_one(lib, &fam, &grid, &indices, e, opts, reuse)?;
        let wall_s = t0.elapsed().as_secs_f64();
        let shared = given.map(|g| SharedOutcomes {
            from: known[g].from.clone(),
            states: known[g].outcomes.iter().filter(|o| o.is_some()).count(),
        });
        if let Some(b) = slot(&known, &e.base) {
            let base = &mut known[b];
            base.from.push(e.name.clone());
            for (o, (r, as_base)) in base.outcomes.iter_mut().zip(&runs) {
                if *as_base && o.is_none() {
                    *o = Some(*r);
                }
            }
        }
        let outcomes = runs.into_iter().map(|(o, _)| o).collect();
        let mut c = summarise(e, outcomes, brt.as_ref(), wall_s);
        c.shared = shared;
        results[k] = Some(c);
    }
    let controllers = results.into_iter().flatten().collect();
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

/// A base controller of the suite: the wrappers that ran as it so far and, per evaluated
/// state, the outcome of the first that ran as it there.
struct SharedBase {
    key: LoopKey,
    from: Vec<String>,
    outcomes: Vec<Option<Outcome>>,
}

/// One controller on every evaluated state (rayon over states): per state the outcome and
/// whether it ran as its base. A state with an outcome in `reuse` is not simulated.
fn run_one(
    lib: &Library,
    fam: &TargetFamily,
    grid: &Grid,
    indices: &[usize],
    e: &ControllerEntry,
    opts: &SuiteOptions,
    reuse: Option<&[Option<Outcome>]>,
) -> Result<Vec<(Outcome, bool)>, SuiteError> {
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
    let (params, cfg, gains) = (lib.params(), lib.sim_config(), lib.gains());
    let runs = indices
        .par_iter()
        .enumerate()
        .map(|(j, &i)| {
            if let Some(o) = reuse.and_then(|r| r.get(j).copied().flatten()) {
                bar.inc(1);
                return Ok((o, false));
            }
            let mut ctrl = (e.make)(beta).map_err(build_error)?;
            let o = evaluate_state(
                params,
                cfg,
                fam,
                gains,
                &opts.spec,
                ctrl.as_mut(),
                &grid.states[i],
            );
            bar.inc(1);
            Ok((o, ctrl.ran_as_base()))
        })
        .collect::<Result<_, SuiteError>>()?;
    bar.finish_and_clear();
    Ok(runs)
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
        shared: None,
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
