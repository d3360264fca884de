//! `gaitreach audit`: trajectory witnesses against a value function (see
//! `eval::witness`): which states the value calls inside, which a real trajectory proves
//! inside, and (optionally) which a controller actually steers into the target.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use gaitreach::control::calibration::{TEST_DOMAIN_HI, TEST_DOMAIN_LO};
use gaitreach::control::{Osp, OspConfig};
use gaitreach::eval::witness::{
    AuditSummary, AuditedState, Goal, Parameterisation, Problem, SearchConfig, Witness, reach_run,
    search_all,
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
    /// Gait library file (default: the embedded one).
    #[arg(long)]
    gaits: Option<PathBuf>,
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
    /// Length of one piecewise-constant torque segment (s).
    #[arg(long, default_value_t = 0.025)]
    segment: f64,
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
    let lib = super::simulate::load_library(a.gaits.as_ref())?;
    lib.bracket(a.beta)
        .map_err(|e| super::usage(format!("--beta: {e}")))?;
    let params = lib.params();
    let family = TargetFamily::new(lib.clone());
    // The audited value: a grid file or the learned asset.
    let (value, value_id, learned): (Arc<dyn ValueFunction + Send + Sync>, String, bool) =
        match &a.grid {
            Some(g) => {
                let v = super::compare::load_value(g)?;
                (Arc::from(v), g.display().to_string(), false)
            }
            None => {
                let (v, id) = super::value::load_value(a.value.as_ref())?;
                (v, id, true)
            }
        };
    let horizon = value.horizon();
    let (b_lo, b_hi) = value.beta_range();
    if a.beta < b_lo - 1e-9 || a.beta > b_hi + 1e-9 {
        return Err(super::usage(format!(
            "--beta {} lies outside the value function's gait range [{b_lo}, {b_hi}]",
            a.beta
        )));
    }
    let calib = match (&a.calibration, learned) {
        (None, false) => super::value::load_calibration(Some(&PathBuf::from("none")), horizon)?,
        (c, _) => super::value::load_calibration(c.as_ref(), horizon)?,
    };
    let delta = calib.delta(a.beta);
    if a.check_controller.is_some() && !learned {
        return Err(super::usage(
            "--check-controller runs OSP on the learned value; drop --grid",
        ));
    }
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
    let cfg = SearchConfig {
        segment_s: a.segment,
        budget: a.budget,
        ..SearchConfig::default()
    };
    cfg.validate().map_err(|e| super::usage(e.to_string()))?;
    let goal = if a.success {
        Goal::Success(SuccessSpec {
            beta: a.beta,
            ..SuccessSpec::paper()
        })
    } else {
        Goal::Reach { horizon }
    };
    let problem =
        Problem::new(&family, a.beta, goal).map_err(|e| super::usage(format!("--beta: {e}")))?;

    // The states.
    let value_at = |xs: &[[f64; 4]]| -> Vec<f64> {
        let q: Vec<ValueQuery> = xs
            .iter()
            .map(|x| ValueQuery {
                t: horizon,
                x: *x,
                beta: a.beta,
            })
            .collect();
        value.values(&q)
    };
    let grid = Grid::new(GridSpec::paper(), &params);
    let reused = a
        .reuse
        .as_deref()
        .map(|p| read_reuse(p, a.beta, a.success))
        .transpose()?;
    let states: Vec<[f64; 4]> = match (a.states, a.samples) {
        _ if reused.is_some() => reused.as_ref().map(|r| r.0.clone()).unwrap_or_default(),
        (Some(StatesArg::Paper), _) => {
            if a.uniform || a.inside_only {
                return Err(super::usage(
                    "--uniform and --inside-only apply to --samples, not --states paper",
                ));
            }
            grid.states.clone()
        }
        (None, n) => {
            let n = n.unwrap_or(400);
            if n == 0 || n > 1_000_000 {
                return Err(super::usage("--samples must be in [1, 1000000]"));
            }
            let mut rng = Pcg64Mcg::seed_from_u64(a.seed);
            let mut out = Vec::with_capacity(n);
            let mut pool: Vec<[f64; 4]> = grid.states.clone();
            let mut drawn = 0usize;
            while out.len() < n {
                let batch: Vec<[f64; 4]> = (0..(4 * (n - out.len())).max(64))
                    .filter_map(|_| {
                        if a.uniform {
                            let x: [f64; 4] = std::array::from_fn(|r| {
                                rng.random_range(TEST_DOMAIN_LO[r]..=TEST_DOMAIN_HI[r])
                            });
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
                    value_at(&batch).iter().map(|v| *v <= 0.0).collect()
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
            out
        }
    };

    let values = value_at(&states);
    let bar = ProgressBar::new(states.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} states {msg}")
            .map_err(|e| anyhow::anyhow!("progress template: {e}"))?,
    );
    let search_started = Instant::now();
    let witnesses = match reused {
        Some((_, w)) => w,
        None => search_all(&problem, &cfg, &states, a.seed, || bar.inc(1)),
    };
    let search_s = search_started.elapsed().as_secs_f64();
    bar.finish_and_clear();

    // The controller check.
    let controller_times: Option<Vec<Option<f64>>> = match a.check_controller {
        None => None,
        Some(CheckArg::Osp) => {
            use rayon::prelude::*;
            let targets = Arc::new(TargetFamily::new(lib.clone()));
            let reach = Goal::Reach { horizon };
            let p = problem.with_goal(reach);
            let times: Vec<Option<f64>> = states
                .par_iter()
                .map(|x| {
                    let Ok(mut osp) = Osp::new(value.clone(), targets.clone(), a.beta, osp_cfg)
                    else {
                        return None;
                    };
                    reach_run(&p, &mut osp, x, horizon).1
                })
                .collect();
            Some(times)
        }
    };

    let audited: Vec<AuditedState> = states
        .iter()
        .zip(&witnesses)
        .zip(&values)
        .enumerate()
        .map(|(i, ((x, w), v))| AuditedState {
            x: *x,
            witness: w.found,
            witness_time: w.time,
            witness_cost: w.cost,
            rollouts: w.rollouts,
            parameterisation: w.parameterisation,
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
        .collect();
    let summary = AuditSummary::of(&audited);
    let obj = json!({
        "beta": a.beta,
        "horizon": horizon,
        "goal": if a.success { "success" } else { "reach" },
        "value": value_id,
        "delta": delta,
        "search": cfg,
        "seed": a.seed,
        "states_from": match (a.states, a.uniform, a.inside_only) {
            (Some(_), _, _) => "paper test grid (all valid states)",
            (None, false, false) => "random test-grid states",
            (None, false, true) => "random test-grid states the value calls inside",
            (None, true, false) => "uniform in the test domain",
            (None, true, true) => "uniform in the test domain, inside the value's BRT",
        },
        "check_controller": a.check_controller.map(|_| json!({"controller": "osp", "osp": osp_cfg})),
        "commit": super::git_commit(),
        "command": super::command_line(),
        "search_s": search_s,
        "wall_s": started.elapsed().as_secs_f64(),
        "summary": summary,
        "states": audited,
    });
    if let Some(path) = &a.out {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|e| super::usage(format!("cannot create {}: {e}", dir.display())))?;
        }
        std::fs::write(path, serde_json::to_string_pretty(&obj)?)
            .map_err(|e| super::usage(format!("cannot write {}: {e}", path.display())))?;
    }
    if a.json {
        println!("{obj}");
    } else {
        let s = &summary;
        let pct = |k: usize, n: usize| {
            if n == 0 {
                0.0
            } else {
                100.0 * k as f64 / n as f64
            }
        };
        println!(
            "audit of {value_id} at beta {} ({} goal, budget {} rollouts/state, {search_s:.1} s)",
            a.beta,
            if a.success { "success" } else { "reach" },
            a.budget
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
            "  at delta {delta:.4}: inside {}; under-estimates {}; unconfirmed inside {}",
            s.value_inside_delta, s.under_estimates_delta, s.unconfirmed_inside_delta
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
    Ok(())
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
    pub segment_s: f64,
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
            sequence: row.plan,
            rollouts: row.rollouts,
        });
    }
    Ok(AuditFile {
        beta,
        goal: goal.to_string(),
        horizon,
        segment_s,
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
    plan: Vec<f64>,
}
