//! The one-step predictive (OSP) controller: at each control instant, find the time to
//! reach `t_i` of the current state by bisection, predict the state one control period
//! ahead for each torque of a sampled control set with the simulator's own integrator
//! (impacts included), and apply the torque whose prediction has the smallest
//! `V(t_i, x̂; β)`. Inside the target set (`l ≤ 0`) π0 takes over.
//!
//! Conventions:
//! - Time to reach: smallest `t ∈ [0, T]` with `V(t, x; β) ≤ 0`, found by bisection to
//!   `ttr_tol_s` (default 0.1 ms; 13 evaluations for T = 0.5 s). If `V(T, x; β) > 0` the
//!   state is outside the BRT and `t_i = T` (the paper's choice: still descend the value).
//! - Ties (values within 1e-9) go to the torque closest to π0's, so that a flat value
//!   function degrades to the baseline rather than to a bang-bang extreme.
//! - A candidate whose prediction falls scores +∞; if all fall, π0's torque is used.

use std::sync::Arc;

use serde::Serialize;

use super::{Controller, IoGains, IoLin, Observation};
use crate::gait::Library;
use crate::reach::{TargetFamily, ValueFunction, ValueQuery};
use crate::walker::{Params, SimConfig, State, flow};

/// A value function shared between controllers, the app and threads.
pub type SharedValue = Arc<dyn ValueFunction + Send + Sync>;

/// Settings of the OSP controller.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct OspConfig {
    /// Control period (s): the torque is chosen every period and held in between.
    pub period_s: f64,
    /// Number of evenly spaced torques in `[-u_max, u_max]`, endpoints included.
    pub n_controls: usize,
    /// Bisection tolerance of the time to reach (s).
    pub ttr_tol_s: f64,
}

impl Default for OspConfig {
    fn default() -> Self {
        Self {
            period_s: crate::paper::OSP_PERIOD_S,
            n_controls: 17,
            ttr_tol_s: 1e-4,
        }
    }
}

/// What the controller decided at its last control instant.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct OspDecision {
    pub t: f64,
    pub beta: f64,
    /// `V(T, x; β)`.
    pub value_at_horizon: f64,
    /// Time to reach `t_i` (s).
    pub ttr: f64,
    /// `l(x; β)`.
    pub target_value: f64,
    /// Whether π0 was in charge (inside the target set, or no candidate survived).
    pub handed_to_pi0: bool,
    pub torque: f64,
    /// The minimised objective `V(t_i, x̂; β)`.
    pub objective: f64,
}

/// Smallest `t ∈ [0, T]` with `V(t, x; β) ≤ 0` by bisection (`T` if none).
pub fn time_to_reach(vf: &dyn ValueFunction, x: &[f64; 4], beta: f64, tol_s: f64) -> f64 {
    let horizon = vf.horizon();
    if vf.value(horizon, x, beta) > 0.0 {
        return horizon;
    }
    if vf.value(0.0, x, beta) <= 0.0 {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0, horizon);
    while hi - lo > tol_s.max(1e-9) {
        let mid = 0.5 * (lo + hi);
        if vf.value(mid, x, beta) <= 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// The evenly spaced control set.
pub fn control_set(u_max: f64, n: usize) -> Vec<f64> {
    let n = n.max(2);
    (0..n)
        .map(|k| -u_max + 2.0 * u_max * k as f64 / (n - 1) as f64)
        .collect()
}

/// The OSP step proper: the torque of `controls` minimising `V(t_i, x̂; β)`, ties to the
/// one nearest `u_tie`. Returns `(torque, objective)`; `None` if every prediction falls.
#[allow(clippy::too_many_arguments)]
pub fn osp_choose(
    vf: &dyn ValueFunction,
    params: &Params,
    sim: &SimConfig,
    x: &State,
    t_in_step: f64,
    beta: f64,
    ttr: f64,
    period_s: f64,
    controls: &[f64],
    u_tie: f64,
) -> Option<(f64, f64)> {
    let mut queries = Vec::with_capacity(controls.len());
    let mut alive = Vec::with_capacity(controls.len());
    for &u in controls {
        let mut xp = *x;
        let mut tis = t_in_step;
        let out = flow(params, sim, &mut xp, &mut tis, u, period_s);
        if out.fall.is_none() {
            queries.push(ValueQuery {
                t: ttr,
                x: xp.into(),
                beta,
            });
            alive.push(u);
        }
    }
    if alive.is_empty() {
        return None;
    }
    let values = vf.values(&queries);
    let mut best: Option<(f64, f64)> = None;
    for (&u, &v) in alive.iter().zip(&values) {
        let v = if v.is_finite() { v } else { f64::INFINITY };
        best = match best {
            None => Some((u, v)),
            Some((bu, bv)) => {
                if v < bv - 1e-9
                    || ((v - bv).abs() <= 1e-9 && (u - u_tie).abs() < (bu - u_tie).abs())
                {
                    Some((u, v))
                } else {
                    Some((bu, bv))
                }
            }
        };
    }
    best
}

/// OSP on one gait (which [`super::GaitSwitching`] may change between decisions).
#[derive(Clone)]
pub struct Osp {
    pub vf: SharedValue,
    pub targets: Arc<TargetFamily>,
    pub params: Params,
    pub sim: SimConfig,
    pub gains: IoGains,
    pub cfg: OspConfig,
    controls: Vec<f64>,
    beta: f64,
    pi0: IoLin,
    held: Option<(f64, f64)>, // (decision time, torque)
    pub last: OspDecision,
}

impl Osp {
    /// OSP for gait `beta` of the library held by `targets`.
    pub fn new(
        vf: SharedValue,
        targets: Arc<TargetFamily>,
        beta: f64,
        cfg: OspConfig,
    ) -> Result<Self, crate::gait::LibraryError> {
        let lib: &Library = targets.library();
        let gait = lib.gait(beta)?;
        let params = lib.params();
        let gains = lib.gains();
        Ok(Self {
            controls: control_set(params.torque_limit_nm, cfg.n_controls),
            pi0: IoLin::new(params, gait.vc, gains),
            sim: lib.sim_config(),
            params,
            gains,
            vf,
            targets,
            cfg,
            beta,
            held: None,
            last: OspDecision::default(),
        })
    }

    pub fn beta(&self) -> f64 {
        self.beta
    }

    /// Changes the gait (takes effect at the next control instant).
    pub fn set_beta(&mut self, beta: f64) -> Result<(), crate::gait::LibraryError> {
        if beta != self.beta {
            let gait = self.targets.library().gait(beta)?;
            self.pi0 = IoLin::new(self.params, gait.vc, self.gains);
            self.beta = beta;
            self.held = None;
        }
        Ok(())
    }

    /// Makes a fresh decision at this instant (regardless of the period).
    pub fn decide(&mut self, obs: &Observation) -> OspDecision {
        let x: [f64; 4] = obs.x.into();
        let l = self.targets.value(&x, self.beta).unwrap_or(f64::INFINITY);
        let u_pi0 = self.pi0.torque(&obs.x);
        let vf = self.vf.as_ref();
        let horizon = vf.horizon();
        let value_at_horizon = vf.value(horizon, &x, self.beta);
        let mut d = OspDecision {
            t: obs.t,
            beta: self.beta,
            value_at_horizon,
            ttr: 0.0,
            target_value: l,
            handed_to_pi0: true,
            torque: u_pi0,
            objective: f64::NAN,
        };
        if l > 0.0 {
            d.ttr = if value_at_horizon > 0.0 {
                horizon
            } else {
                time_to_reach(vf, &x, self.beta, self.cfg.ttr_tol_s)
            };
            if let Some((u, v)) = osp_choose(
                vf,
                &self.params,
                &self.sim,
                &obs.x,
                obs.t_in_step,
                self.beta,
                d.ttr,
                self.cfg.period_s,
                &self.controls,
                u_pi0,
            ) {
                d.torque = u;
                d.objective = v;
                d.handed_to_pi0 = false;
            }
        }
        self.last = d;
        d
    }
}

impl Controller for Osp {
    fn control(&mut self, obs: &Observation) -> f64 {
        // π0 runs at every hold inside the target set; OSP decisions are held a period.
        if let Some((t0, u)) = self.held
            && obs.t < t0 + self.cfg.period_s - 1e-9
        {
            if self.last.handed_to_pi0 {
                return self.pi0.torque(&obs.x);
            }
            return u;
        }
        let d = self.decide(obs);
        self.held = Some((obs.t, d.torque));
        d.torque
    }

    fn on_impact(&mut self, _post: &State, _step: usize) {
        // The prediction that chose the held torque assumed the old stance leg.
        self.held = None;
    }

    fn active_beta(&self) -> Option<f64> {
        Some(self.beta)
    }

    fn decision(&self) -> Option<OspDecision> {
        Some(self.last)
    }

    fn name(&self) -> &'static str {
        "osp"
    }
}

/// Per-decision latency of OSP (ms), median and 95th percentile.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LatencyStats {
    pub decisions: usize,
    /// Decisions that optimised (not handed to π0).
    pub optimised: usize,
    pub median_ms: f64,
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
        let obs = Observation {
            t: k as f64,
            t_in_step: 0.1,
            step: 0,
            x,
        };
        let t0 = now_ms();
        let d = osp.decide(&obs);
        times.push(now_ms() - t0);
        optimised += usize::from(!d.handed_to_pi0);
    }
    let mean_ms = times.iter().sum::<f64>() / times.len().max(1) as f64;
    times.sort_by(f64::total_cmp);
    let pick = |q: f64| {
        times
            .get(((times.len() as f64 * q) as usize).min(times.len().saturating_sub(1)))
            .copied()
            .unwrap_or(f64::NAN)
    };
    LatencyStats {
        decisions: times.len(),
        optimised,
        median_ms: pick(0.5),
        p95_ms: pick(0.95),
        mean_ms,
    }
}
