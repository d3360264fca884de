//! OSP benchmark (a bench binary): control-step latency with the shipped model (time to
//! reach + all candidates, single thread, median of many decisions) and the control-period
//! study (success rate of OSP at 1, 5 and 10 ms on a fixed sample of the paper's test grid,
//! with the evaluation's success definition).
//!
//! `cargo bench --bench osp [-- --study N]`

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::sync::Arc;
use std::time::Instant;

use gaitreach::control::osp::latency_probe;
use gaitreach::control::{Controller, Osp, OspConfig, SharedValue};
use gaitreach::eval::{ControllerEntry, SuiteOptions, run_suite};
use gaitreach::gait::Library;
use gaitreach::reach::TargetFamily;
use gaitreach::reach::learned::LearnedValue;

fn main() {
    let lib = Library::embedded().expect("embedded library");
    let vf: SharedValue = Arc::new(LearnedValue::embedded().expect("embedded value"));
    let targets = Arc::new(TargetFamily::new(lib.clone()));

    // Latency: fresh decisions at states off the target (so OSP really optimises).
    let mut osp = Osp::new(vf.clone(), targets.clone(), 0.13, OspConfig::default()).unwrap();
    let clock = Instant::now();
    let st = latency_probe(&mut osp, 2000, || clock.elapsed().as_secs_f64() * 1e3);
    println!(
        "OSP control step ({} torques, TTR bisection to {} s): median {:.3} ms, p95 {:.3} ms ({} of {} decisions optimised)",
        OspConfig::default().n_controls,
        OspConfig::default().ttr_tol_s,
        st.median_ms,
        st.p95_ms,
        st.optimised,
        st.decisions
    );

    value_queries(&vf, &lib);

    // The shooting law in closed loop: per-call cost from states the value calls inside
    // (where it searches), against the paper's one-step rule on the same states.
    shooting_cost(&lib, &vf, &targets);

    // The rescue's cost per decision (the search it runs once per step).
    rescue_cost(&lib, &vf, &targets);

    // Control-period study.
    let n: usize = std::env::args()
        .skip_while(|a| a != "--study")
        .nth(1)
        .and_then(|v| v.parse().ok())
        .unwrap_or(300);
    if n == 0 {
        return;
    }
    let entries: Vec<ControllerEntry> = [0.001, 0.005, 0.010]
        .iter()
        .map(|&period| {
            let vf = vf.clone();
            let targets = targets.clone();
            ControllerEntry::new(
                format!("osp@{:.0}ms", period * 1e3),
                Arc::new(move |beta: f64| {
                    let cfg = OspConfig {
                        period_s: period,
                        ..Default::default()
                    };
                    Ok(Box::new(Osp::new(vf.clone(), targets.clone(), beta, cfg)?)
                        as Box<dyn Controller>)
                }),
            )
        })
        .collect();
    let opts = SuiteOptions {
        subsample: Some(n),
        seed: 7,
        ..SuiteOptions::default()
    };
    let res = run_suite(&lib, &entries, None, &opts).expect("suite");
    for c in &res.controllers {
        println!(
            "{}: success {:.1} % ({}/{}, 95 % CI [{:.1}, {:.1}] %)",
            c.name,
            100.0 * c.success.rate,
            c.success.count,
            c.success.n,
            100.0 * c.success.ci95[0],
            100.0 * c.success.ci95[1]
        );
    }
    println!(
        "study wall time {:.1} s on {} threads",
        res.wall_s, res.threads
    );
}

/// Closed-loop cost of OSP per hold (1 ms) over T = 0.5 s from test-grid states inside
/// BRT(0.13), the shooting law against the one-step rule, in the same run.
fn shooting_cost(lib: &Library, vf: &SharedValue, targets: &Arc<TargetFamily>) {
    use gaitreach::control::osp::closed_loop_probe;
    use gaitreach::eval::{Grid, GridSpec};
    let inside = Grid::new(GridSpec::paper(), &lib.params()).inside(vf.as_ref(), 0.13, usize::MAX);
    let clock = Instant::now();
    for (name, cfg) in [
        ("one-step rule", OspConfig::paper()),
        ("shooting law", OspConfig::default()),
        (
            "shooting law spread over calls (the app's)",
            OspConfig::interactive(),
        ),
    ] {
        let make = || Osp::new(vf.clone(), targets.clone(), 0.13, cfg).ok();
        let st = closed_loop_probe(make, &inside, vf.horizon(), || {
            clock.elapsed().as_secs_f64() * 1e3
        });
        println!(
            "OSP {name}, closed loop from {} inside states: {:.4} ms per 1 ms hold (mean of {} calls), p99 {:.3} ms, max {:.2} ms per call",
            st.states, st.mean_ms, st.calls, st.p99_ms, st.max_ms
        );
    }
}

/// The rescue's first control call (its plan search from the state) from 120 test-grid
/// states, on one thread: the per-decision cost of `osp-rescue` where it searches.
fn rescue_cost(lib: &Library, vf: &SharedValue, targets: &Arc<TargetFamily>) {
    use gaitreach::control::Observation;
    use gaitreach::eval::{Grid, GridSpec};
    use gaitreach::walker::{Sim, State};
    let states = Grid::new(GridSpec::paper(), &lib.params()).states;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut ms = Vec::new();
    let mut found = 0;
    for x in states.iter().step_by(states.len() / 120 + 1) {
        let mut osp = Osp::new(vf.clone(), targets.clone(), 0.13, OspConfig::rescuing()).unwrap();
        if osp.in_target(x) {
            continue;
        }
        let obs = Observation::of(&Sim::new(lib.params(), lib.sim_config(), State::from(*x)));
        let t0 = Instant::now();
        pool.install(|| std::hint::black_box(osp.control(&obs)));
        ms.push(t0.elapsed().as_secs_f64() * 1e3);
        found += osp.rescues().1;
    }
    ms.sort_by(f64::total_cmp);
    let q = |p: f64| ms[((ms.len() - 1) as f64 * p).round() as usize];
    println!(
        "OSP rescue (budget {}), first call from {} test-grid states on one thread: median {:.1} ms, p95 {:.1} ms, max {:.1} ms; a plan found from {found}",
        OspConfig::rescuing().rescue,
        ms.len(),
        q(0.5),
        q(0.95),
        q(1.0)
    );
}

/// Value queries against the reference evaluation kept for this bench
/// (`LearnedValue::value_reference`: `l` by the gradient walk, fresh anchors, the portable
/// kernel), and the chain's time to reach against a bisection of fresh queries; both in
/// this run, medians of 5 repetitions.
fn value_queries(vf: &SharedValue, lib: &Library) {
    use gaitreach::reach::first_time_inside;
    let lv = LearnedValue::embedded().unwrap();
    let g = lib.gait(0.13).unwrap();
    let xs: Vec<[f64; 4]> = (0..2000)
        .map(|k| {
            let s = g.orbit[k % g.orbit.len()];
            let d = 0.1 * ((k % 7) as f64 - 3.0);
            [s[0], s[1] + 0.5 * d, s[2] - d, s[3] + 2.0 * d]
        })
        .collect();
    let time = |f: &dyn Fn(&[f64; 4]) -> f64| {
        let mut reps: Vec<f64> = (0..5)
            .map(|_| {
                let t0 = Instant::now();
                let s: f64 = xs.iter().map(f).sum();
                std::hint::black_box(s);
                t0.elapsed().as_secs_f64() * 1e6 / xs.len() as f64
            })
            .collect();
        reps.sort_by(f64::total_cmp);
        reps[2]
    };
    let h = vf.horizon();
    let fast = time(&|x| vf.value(h, x, 0.13));
    let reference = time(&|x| lv.value_reference(h, x, 0.13).unwrap_or(0.0));
    println!(
        "value query V(T, x; 0.13): {fast:.2} us (reference path {reference:.2} us: {:.2}x faster)",
        reference / fast
    );
    let fast = time(&|x| vf.time_to_reach(x, 0.13, 1e-4));
    let fresh = time(&|x| first_time_inside(|t| vf.value(t, x, 0.13), h, 1e-4));
    let reference = time(&|x| {
        first_time_inside(
            |t| lv.value_reference(t, x, 0.13).unwrap_or(f64::INFINITY),
            h,
            1e-4,
        )
    });
    println!(
        "time to reach: {fast:.2} us (fresh queries {fresh:.2} us: {:.2}x; reference path {reference:.2} us: {:.2}x)",
        fresh / fast,
        reference / fast
    );
}
