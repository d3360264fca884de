//! The suite's report (native): hit maps, scenario plots, `results.json` and `report.md`.

use std::path::Path;

use serde::Serialize;

use super::suite::{ControllerResult, SuiteResult};
use super::svg::{CellMap, PALETTE, Panel, Series, panels_row};
use super::{GridSpec, Rate, Scenario, ScenarioRun};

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
    /// Wall time of the sensitivity runs (s): π0's suite again per entry window, which the
    /// suite's own wall time does not count.
    pub sensitivity_wall_s: f64,
    /// Wall time of the scenario and push experiments (s).
    pub experiments_wall_s: f64,
    /// The limit: test states with a success witness (`gaitreach audit --success`), a
    /// lower bound on what any controller reaches, with where it came from.
    pub limit: Option<Limit>,
    /// The walker's name when it is not the paper's (another body or other rules): the
    /// report is then titled for it and leaves the paper's figures out.
    pub walker: Option<String>,
}

/// A success-witness audit as a report row.
#[derive(Clone, Debug, Serialize)]
pub struct Limit {
    /// States with a success witness among the test states.
    pub success: Rate,
    /// Rollouts per state at most.
    pub budget: usize,
    /// The audit's last budget doubling (`--budgets`): the budget before it and the
    /// percentage points the doubling added (`None` without such a table).
    pub last_doubling: Option<(usize, f64)>,
    /// The audit file and its command.
    pub source: String,
    /// Command line recorded in the audit file.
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
            "definition": grid_definition(&res.options.grid),
            "total": res.grid_total, "filtered_out_swing_foot_below_ground": res.grid_filtered_out,
            "valid": res.grid_valid, "evaluated": res.evaluated },
        "success_definition": SUCCESS_TEXT,
        "suite": res,
        "sensitivity_entry_window": extras.sensitivity,
        "sensitivity_wall_s": extras.sensitivity_wall_s,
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

/// The grid in one line of plain text, for `results.json`.
fn grid_definition(g: &GridSpec) -> String {
    format!(
        "(q1,q2) {} x {} regular over [{},{}] x [{},{}] (end points included); at each, \
         (dq1,dq2) {} x {} regular over [{},{}] x [{},{}]",
        g.q1.2,
        g.q2.2,
        g.q1.0,
        g.q1.1,
        g.q2.0,
        g.q2.1,
        g.dq1.2,
        g.dq2.2,
        g.dq1.0,
        g.dq1.1,
        g.dq2.0,
        g.dq2.1
    )
}

/// The grid as the report's prose states it, up to the state count.
fn grid_prose(g: &GridSpec) -> String {
    let values = |axis: (f64, f64, usize)| {
        (0..axis.2)
            .map(|k| format!("{}", super::grid::linspace(axis, k)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    format!(
        "(q1, q2) on a regular {} × {} grid over [{:.1}, {:.1}] × [{:.1}, {:.1}] (end points \
         included), and at each point the {} × {} combinations of dq1 ∈ {{{}}}, dq2 ∈ {{{}}}: \
         {} · {} · {}",
        g.q1.2,
        g.q2.2,
        g.q1.0,
        g.q1.1,
        g.q2.0,
        g.q2.1,
        g.dq1.2,
        g.dq2.2,
        values(g.dq1),
        values(g.dq2),
        g.q1.2,
        g.q2.2,
        g.dq1.2 * g.dq2.2
    )
}

/// The success criterion in words, as written into the report.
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
    match &extras.walker {
        None => {
            let _ = writeln!(
                s,
                "# Paper reproduction: stabilisation success over the 6,600-state grid\n"
            );
        }
        Some(name) => {
            let _ = writeln!(
                s,
                "# Walker `{name}`: stabilisation success over the paper's 6,600-state grid\n\n\
                 The paper's suite on another walker than the paper's: its column says `—` (the \
                 paper's figures are for its own walker); judge each row against the limit row.\n"
            );
        }
    }
    let _ = writeln!(
        s,
        "Generated by `{command}` at commit `{commit}` ({} rayon threads, wall time {:.1} s).\n",
        res.threads, res.wall_s
    );
    let _ = writeln!(s, "## Test grid\n");
    let _ = writeln!(
        s,
        "{} = {} states. {} have the swing foot below the ground and are removed: **{} states remain**{}.\n",
        grid_prose(&res.options.grid),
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
            "{} (V(T,x) ≤ 0); {} (V ≤ δ = {:.4})",
            b.inside.pretty(),
            b.inside_delta.pretty(),
            b.delta
        ),
        None => "not computed: no value function supplied".into(),
    };
    let _ = writeln!(
        s,
        "| BRT coverage V(T, x; {}) ≤ 0 | {} | {brt} |",
        res.options.spec.beta,
        if extras.walker.is_some() {
            "—".to_string()
        } else {
            format!("{PAPER_BRT} %")
        }
    );
    let paper_of = |name: &str| match name {
        _ if extras.walker.is_some() => "—".to_string(),
        "osp" => format!("{PAPER_OSP} % (the paper's OSP; this row is our shooting law)"),
        "osp-paper" => format!("{PAPER_OSP} %"),
        "osp-switch-paper" => "n/a".to_string(),
        "osp-switch" => "n/a".to_string(),
        "osp-switch-nearest" => "n/a (our policy variant)".to_string(),
        "osp-switch-witness" => "n/a (our policy variant)".to_string(),
        "osp-rescue" | "osp-switch-rescue" => {
            "n/a (our variant: the limit's search, run by the controller)".to_string()
        }
        "osp-grid" => "n/a (OSP on our grid reference's value)".to_string(),
        "io" | "nmpc" => "≈ 15.7 % (\"about 10 % lower\" than 25.7 %)".to_string(),
        _ => "—".to_string(),
    };
    // Each success as a share of the limit's point estimate (the limit is a lower bound
    // on what is recoverable, so these shares are upper bounds).
    let of_limit = |r: &Rate| match &extras.limit {
        Some(l) if l.success.rate > 0.0 && r.rate.is_finite() => {
            format!("; {:.0} % of the limit", 100.0 * r.rate / l.success.rate)
        }
        _ => String::new(),
    };
    for c in &res.controllers {
        let _ = writeln!(
            s,
            "| success: {} | {} | {}{} |",
            c.name,
            paper_of(&c.name),
            c.success.pretty(),
            of_limit(&c.success)
        );
    }
    if let Some(l) = &extras.limit {
        let convergence = match l.last_doubling {
            Some((from, added)) if added <= 0.5 => format!(
                "; doubling the budget from {from} added {added:.2} points: converged by the ≤ 0.5-point rule"
            ),
            Some((from, added)) => {
                format!("; doubling the budget from {from} added {added:.2} points: still rising")
            }
            None => String::new(),
        };
        let _ = writeln!(
            s,
            "| **limit**: a success witness exists (`gaitreach audit --success`, ≤ {} rollouts/state{convergence}; a lower bound on any controller) | — | {} |",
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
    for c in &res.controllers {
        if let Some(sh) = &c.shared {
            let _ = writeln!(
                s,
                "\n{}: {} of its {} outcomes are taken from the runs of {}, which ran as it on those states (the same closed loop, bit for bit); its wall time counts the other {}. `--no-share` simulates them again.",
                c.name,
                sh.states,
                c.outcomes.len(),
                sh.from.join(", "),
                c.outcomes.len() - sh.states
            );
        }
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
        let _ = writeln!(
            s,
            "\nThe later windows' runs took {:.1} s wall, not counted in the suite's wall time.",
            extras.sensitivity_wall_s
        );
    }
    for c in &res.controllers {
        if c.entered_betas.len() > 1 {
            let entered: Vec<String> = c
                .entered_betas
                .iter()
                .map(|(b, n)| format!("β {b:.5}: {n}"))
                .collect();
            let _ = writeln!(s, "\n{} entered gaits: {}", c.name, entered.join(", "));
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The grid's text comes from the grid itself; for the paper's grid it reads as the
    /// committed report does.
    #[test]
    fn the_paper_grid_reads_as_the_committed_report() {
        let g = GridSpec::paper();
        assert_eq!(
            grid_definition(&g),
            "(q1,q2) 12 x 22 regular over [-0.3,0.3] x [-1,1] (end points included); at each, (dq1,dq2) 5 x 5 regular over [-1,1] x [-2.5,2.5]"
        );
        assert_eq!(
            grid_prose(&g),
            "(q1, q2) on a regular 12 × 22 grid over [-0.3, 0.3] × [-1.0, 1.0] (end points included), and at each point the 5 × 5 combinations of dq1 ∈ {-1, -0.5, 0, 0.5, 1}, dq2 ∈ {-2.5, -1.25, 0, 1.25, 2.5}: 12 · 22 · 25"
        );
    }
}
