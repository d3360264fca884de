//! The benchmark probes of OSP, shared by the native bench (`cargo bench --bench osp`) and
//! the browser build (the page's `osp_latency` and `shooting_latency` exports), so that the
//! two figures are comparable: [`latency_probe`] times fresh decisions ([`LatencyStats`]),
//! [`closed_loop_probe`] times every control call of closed-loop runs
//! ([`ClosedLoopStats`]). Both take the clock as an argument.

use super::Osp;
use crate::control::{Controller, Observation};
use crate::walker::State;
use serde::Serialize;

/// Per-decision latency of OSP (ms), median and 95th percentile.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LatencyStats {
    /// Decisions timed.
    pub decisions: usize,
    /// Decisions that optimised (not handed to π0).
    pub optimised: usize,
    /// Median latency (ms).
    pub median_ms: f64,
    /// 95th-percentile latency (ms).
    pub p95_ms: f64,
    /// Mean (robust to a coarse clock, as in browsers, which round `performance.now()`).
    pub mean_ms: f64,
}

/// Times `n` fresh OSP decisions at states off the gait's orbit (so OSP really optimises:
/// time to reach plus every candidate), with `now_ms` as the clock. The same probe runs in
/// the native bench (`cargo bench --bench osp`) and in the browser build (the page's
/// `osp_latency` export), so the two figures are comparable.
pub fn latency_probe(osp: &mut Osp, n: usize, mut now_ms: impl FnMut() -> f64) -> LatencyStats {
    let orbit = match osp.targets.library().gait(osp.beta()) {
        Ok(g) => g.orbit,
        Err(_) => Vec::new(),
    };
    let mut times = Vec::with_capacity(n);
    let mut optimised = 0;
    for (k, s) in orbit.iter().enumerate().cycle().take(n) {
        let x = State::new(
            s[0],
            s[1] + 0.08,
            s[2] - 0.3,
            s[3] + 0.4 * ((k % 5) as f64 - 2.0),
        );
        let obs = Observation::at(k as f64, 0.1, 0, x);
        let t0 = now_ms();
        let d = osp.decide(&obs);
        times.push(now_ms() - t0);
        optimised += usize::from(!d.handed_to_pi0);
    }
    let decisions = times.len();
    let (mean_ms, q) = summarise(&mut times);
    LatencyStats {
        decisions,
        optimised,
        median_ms: q(0.5),
        p95_ms: q(0.95),
        mean_ms,
    }
}

/// Sorts `times` and returns their mean and a quantile function over them (NaN if empty).
fn summarise(times: &mut [f64]) -> (f64, impl Fn(f64) -> f64 + '_) {
    let mean = times.iter().sum::<f64>() / times.len().max(1) as f64;
    times.sort_by(f64::total_cmp);
    let times: &[f64] = times;
    let q = move |p: f64| {
        times
            .get(((times.len() as f64 * p) as usize).min(times.len().saturating_sub(1)))
            .copied()
            .unwrap_or(f64::NAN)
    };
    (mean, q)
}

/// Closed-loop cost of OSP (ms per call), over every hold of runs of `horizon_s` from each
/// state, with `now_ms` as the clock (the native bench and the page's `shooting_latency`
/// export use it, so the two figures are comparable).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ClosedLoopStats {
    /// Initial states given.
    pub states: usize,
    /// Control calls timed.
    pub calls: usize,
    /// Mean per call, i.e. per hold of the simulator.
    pub mean_ms: f64,
    /// 99th-percentile time per call (ms).
    pub p99_ms: f64,
    /// Longest time per call (ms).
    pub max_ms: f64,
}

/// Runs `make()` (a fresh controller per state) in closed loop from every state for
/// `horizon_s` (or until a fall) and times each control call.
pub fn closed_loop_probe(
    make: impl Fn() -> Option<Osp>,
    states: &[[f64; 4]],
    horizon_s: f64,
    mut now_ms: impl FnMut() -> f64,
) -> ClosedLoopStats {
    let mut calls: Vec<f64> = Vec::new();
    for x in states {
        let Some(mut osp) = make() else {
            continue;
        };
        let mut sim = crate::walker::Sim::new(osp.params, osp.sim, State::from(*x));
        while sim.fall.is_none() && sim.t < horizon_s {
            let obs = Observation::of(&sim);
            let t0 = now_ms();
            let u = osp.control(&obs);
            calls.push(now_ms() - t0);
            let before = sim.steps;
            for (i, ev) in sim.advance(u, sim.cfg.hold_s).iter().enumerate() {
                osp.on_impact(&State::from(ev.post), before + i + 1);
            }
        }
    }
    let n = calls.len();
    let (mean_ms, q) = summarise(&mut calls);
    ClosedLoopStats {
        states: states.len(),
        calls: n,
        mean_ms,
        p99_ms: q(0.99),
        max_ms: q(1.0),
    }
}
