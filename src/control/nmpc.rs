//! NMPC baseline: receding-horizon tracking of a gait's virtual constraint, solved by
//! optimization_engine's PANOC (native only).
//!
//! Problem solved at every re-plan instant `t_p` from the measured state `x(t_p)`:
//!
//! ```text
//! min_u  Σ_k h (w_y y(x_k)² + w_dy dy(x_k)²) + Σ_j Δ w_u u_j² + fall penalty
//! s.t.   x_{k+1} = hybrid flow of x_k for h under u_{j(k)}  (RK4 step h, foot strikes
//!        located and the impact map applied: `walker::flow`)
//!        |u_j| <= u_max  (box constraint, the projection of PANOC)
//! ```
//!
//! * controls: piecewise constant on `segments` equal segments of the horizon (defaults:
//!   7 × 50 ms = 0.35 s), decision vector `u ∈ R^7`;
//! * prediction: RK4 with step `pred_dt_s` (default 10 ms) through `walker::flow`, which
//!   locates strikes and applies the impact map, so the prediction crosses impacts; `y`,
//!   `dy` are the gait's output after relabelling, so the cost is the same function on
//!   every step;
//! * fall penalty: a predicted fall at time `t_f` adds `w_fall (1 + (T - t_f)/T)` and ends
//!   the prediction;
//! * gradient: forward differences (step `fd_step`), one partial rollout per segment that
//!   restarts from the stored state at the segment's start (so a gradient costs about
//!   `(N + 1)/2` full rollouts instead of `N`);
//! * warm start: the previous plan shifted by the re-plan period (last segment repeated),
//!   or the open-loop plan of π0 (segment means of π0's torque along its own prediction),
//!   whichever has the lower cost; π0's plan alone on the first solve;
//! * re-plans every `replan_s` (default 25 ms) and right after a foot strike; in between
//!   it plays the plan (its segment at the current offset from `t_p`);
//! * failure: PANOC stopping at `max_iter` without meeting its tolerance counts as "not
//!   converged" and the (feasible, projected) last iterate is used if its cost is not
//!   worse than the warm start's; otherwise, or on a solver error (non-finite cost), the
//!   controller falls back to π0 until the next re-plan.

use std::cell::RefCell;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use optimization_engine::constraints::Rectangle;
use optimization_engine::panoc::{PANOCCache, PANOCOptimizer};
use optimization_engine::{Problem, SolverError};
use serde::{Deserialize, Serialize};

use super::{Controller, IoGains, IoLin, Observation};
use crate::gait::VirtualConstraint;
use crate::walker::{Params, SimConfig, State, flow};

/// Settings of the NMPC baseline.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NmpcConfig {
    /// Prediction horizon (s).
    pub horizon_s: f64,
    /// Piecewise-constant control segments over the horizon.
    pub segments: usize,
    /// Re-plan period (s).
    pub replan_s: f64,
    /// RK4 step of the prediction (s).
    pub pred_dt_s: f64,
    /// Weight of `y²` in the running cost.
    pub w_y: f64,
    /// Weight of `dy²` in the running cost.
    pub w_dy: f64,
    /// Weight of `u²` in the running cost.
    pub w_u: f64,
    /// Fall penalty scale: a predicted fall at `t_f` adds `w_fall (1 + (T - t_f)/T)`.
    pub w_fall: f64,
    /// PANOC tolerance on the fixed-point residual.
    pub tolerance: f64,
    /// PANOC iteration limit per solve.
    pub max_iter: usize,
    /// L-BFGS memory length of PANOC.
    pub lbfgs_memory: usize,
    /// Forward-difference step on a torque (N m).
    pub fd_step: f64,
}

impl Default for NmpcConfig {
    fn default() -> Self {
        Self {
            horizon_s: 0.35,
            segments: 7,
            replan_s: 0.025,
            pred_dt_s: 0.01,
            w_y: 100.0,
            w_dy: 1.0,
            w_u: 1e-3,
            w_fall: 10.0,
            tolerance: 1e-4,
            max_iter: 25,
            lbfgs_memory: 5,
            fd_step: 1e-6,
        }
    }
}

/// Statistics of the solves of one or many NMPC controllers.
#[derive(Clone, Debug, Default, Serialize)]
pub struct NmpcStats {
    /// Solves started.
    pub solves: usize,
    /// Solves that met the tolerance.
    pub converged: usize,
    /// Stopped at `max_iter`; the last iterate was used.
    pub not_converged_used: usize,
    /// Fell back to π0 (solver error or an iterate worse than the warm start).
    pub fallbacks: usize,
    /// PANOC iterations over all solves.
    pub iterations: usize,
    /// Cost evaluations (full rollouts) and gradient evaluations inside PANOC.
    pub cost_evals: usize,
    /// Gradient evaluations inside PANOC.
    pub grad_evals: usize,
    /// Total time in gradient evaluations (µs).
    pub grad_us_total: f64,
    /// Wall time of every solve (µs), warm-start choice included.
    pub solve_us: Vec<f32>,
}

impl NmpcStats {
    /// Adds the counts and timings of `o` to these.
    pub fn merge(&mut self, o: &NmpcStats) {
        self.solves += o.solves;
        self.converged += o.converged;
        self.not_converged_used += o.not_converged_used;
        self.fallbacks += o.fallbacks;
        self.iterations += o.iterations;
        self.cost_evals += o.cost_evals;
        self.grad_evals += o.grad_evals;
        self.grad_us_total += o.grad_us_total;
        self.solve_us.extend_from_slice(&o.solve_us);
    }

    /// `(median, p95, max)` solve time in ms.
    pub fn solve_ms_quantiles(&self) -> (f64, f64, f64) {
        if self.solve_us.is_empty() {
            return (f64::NAN, f64::NAN, f64::NAN);
        }
        let mut v = self.solve_us.clone();
        v.sort_by(f32::total_cmp);
        let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize] as f64 / 1000.0;
        (q(0.5), q(0.95), v[v.len() - 1] as f64 / 1000.0)
    }
}

/// A shared sink the controllers of a batch flush their statistics into when dropped.
pub type NmpcLog = Arc<Mutex<NmpcStats>>;

/// The NMPC controller for one gait.
pub struct Nmpc {
    /// The controller's settings.
    pub cfg: NmpcConfig,
    params: Params,
    pred: SimConfig,
    vc: VirtualConstraint,
    pi0: IoLin,
    cache: PANOCCache<f64>,
    plan: Vec<f64>,
    /// Time of the current plan (None: no plan yet).
    plan_t: Option<f64>,
    /// π0 is in charge until this time (after a failed solve).
    fallback_until: f64,
    replan_now: bool,
    stats: NmpcStats,
    log: Option<NmpcLog>,
}

impl Nmpc {
    /// An NMPC tracking constraint `vc`, predicting with `sim`'s settings at step `cfg.pred_dt_s`, falling back on π0 with `gains`.
    pub fn new(
        params: Params,
        sim: SimConfig,
        vc: VirtualConstraint,
        gains: IoGains,
        cfg: NmpcConfig,
    ) -> Self {
        let n = cfg.segments.max(1);
        let mut pred = sim;
        pred.hold_s = cfg.pred_dt_s;
        pred.substeps = 1;
        Self {
            cfg,
            params,
            pred,
            vc,
            pi0: IoLin::new(params, vc, gains),
            cache: PANOCCache::new(n, cfg.tolerance, cfg.lbfgs_memory),
            plan: vec![0.0; n],
            plan_t: None,
            fallback_until: f64::NEG_INFINITY,
            replan_now: true,
            stats: NmpcStats::default(),
            log: None,
        }
    }

    /// Flush statistics into `log` when dropped.
    pub fn with_log(mut self, log: NmpcLog) -> Self {
        self.log = Some(log);
        self
    }

    /// Statistics of this controller's solves so far (merged into its log when dropped).
    pub fn stats(&self) -> &NmpcStats {
        &self.stats
    }

    /// The current plan (N m per segment).
    pub fn plan(&self) -> &[f64] {
        &self.plan
    }

    fn seg_dt(&self) -> f64 {
        self.cfg.horizon_s / self.cfg.segments.max(1) as f64
    }

    fn predictor(&self, x: &State, t_in_step: f64) -> Predictor<'_> {
        Predictor {
            params: &self.params,
            pred: &self.pred,
            vc: &self.vc,
            cfg: &self.cfg,
            seg_dt: self.seg_dt(),
            x0: *x,
            t0_in_step: t_in_step,
        }
    }

    /// The predicted cost of plan `u` from `x` (`t_in_step` into the step).
    pub fn predicted_cost(&self, x: &State, t_in_step: f64, u: &[f64]) -> f64 {
        self.predictor(x, t_in_step).cost(u, None)
    }

    /// The forward-difference gradient PANOC receives.
    pub fn predicted_gradient(&self, x: &State, t_in_step: f64, u: &[f64]) -> Vec<f64> {
        let mut g = vec![0.0; u.len()];
        self.predictor(x, t_in_step)
            .gradient(u, &mut g, &mut Memo::default());
        g
    }

    /// Solves from `x` (`t_in_step` into the current step) and stores the plan; false
    /// when the solve failed (the caller falls back to π0).
    fn solve(&mut self, x: &State, t_in_step: f64, elapsed: Option<f64>) -> bool {
        let t0 = Instant::now();
        let pb = Predictor {
            params: &self.params,
            pred: &self.pred,
            vc: &self.vc,
            cfg: &self.cfg,
            seg_dt: self.seg_dt(),
            x0: *x,
            t0_in_step: t_in_step,
        };
        let counters = RefCell::new((0usize, 0usize, 0.0f64));
        let n = self.plan.len();
        let lim = self.params.torque_limit_nm;
        // Warm starts.
        let guess_pi0 = pb.pi0_plan(&self.pi0);
        let mut u = guess_pi0.clone();
        let mut j_start = pb.cost(&guess_pi0, None);
        if let Some(el) = elapsed {
            // The previous plan sampled at the middle of each new segment.
            let d = self.seg_dt();
            let shifted: Vec<f64> = (0..n)
                .map(|j| self.plan[(((el + (j as f64 + 0.5) * d) / d) as usize).min(n - 1)])
                .collect();
            let js = pb.cost(&shifted, None);
            if js < j_start {
                j_start = js;
                u = shifted;
            }
        }
        let lo = vec![-lim; n];
        let hi = vec![lim; n];
        let bounds = Rectangle::new(Some(&lo), Some(&hi));
        let memo: RefCell<Memo> = RefCell::new(Memo::default());
        let cost = |v: &[f64], c: &mut f64| -> Result<(), SolverError> {
            let j = pb.cost(v, Some(&mut memo.borrow_mut()));
            counters.borrow_mut().0 += 1;
            if !j.is_finite() {
                return Err(SolverError::NotFiniteComputation("NMPC cost"));
            }
            *c = j;
            Ok(())
        };
        let grad = |v: &[f64], g: &mut [f64]| -> Result<(), SolverError> {
            let tg = Instant::now();
            pb.gradient(v, g, &mut memo.borrow_mut());
            {
                let mut c = counters.borrow_mut();
                c.1 += 1;
                c.2 += tg.elapsed().as_secs_f64() * 1e6;
            }
            if g.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(SolverError::NotFiniteComputation("NMPC gradient"))
            }
        };
        let problem = Problem::new(&bounds, grad, cost);
        let mut opt =
            PANOCOptimizer::new(problem, &mut self.cache).with_max_iter(self.cfg.max_iter.max(1));
        let res = opt.solve(&mut u);
        let (ce, ge, gt) = counters.into_inner();
        self.stats.cost_evals += ce;
        self.stats.grad_evals += ge;
        self.stats.grad_us_total += gt;
        self.stats.solves += 1;
        let ok = match res {
            Ok(status) => {
                self.stats.iterations += status.iterations();
                let j_end = status.cost_value();
                if status.has_converged() {
                    self.stats.converged += 1;
                    true
                } else if j_end.is_finite() && j_end <= j_start + 1e-12 {
                    self.stats.not_converged_used += 1;
                    true
                } else {
                    false
                }
            }
            Err(_) => false,
        };
        if ok {
            self.plan = u.into_iter().map(|v| v.clamp(-lim, lim)).collect();
        } else {
            self.stats.fallbacks += 1;
        }
        self.stats
            .solve_us
            .push((t0.elapsed().as_secs_f64() * 1e6) as f32);
        ok
    }
}

impl Drop for Nmpc {
    fn drop(&mut self) {
        if let Some(log) = &self.log
            && let Ok(mut g) = log.lock()
        {
            g.merge(&self.stats);
        }
    }
}

impl Controller for Nmpc {
    fn control(&mut self, obs: &Observation) -> f64 {
        let due = match self.plan_t {
            None => obs.t >= self.fallback_until,
            Some(tp) => self.replan_now || obs.t - tp >= self.cfg.replan_s - 1e-9,
        };
        if due {
            self.replan_now = false;
            let elapsed = self.plan_t.map(|tp| obs.t - tp);
            if self.solve(&obs.x, obs.t_in_step, elapsed) {
                self.plan_t = Some(obs.t);
            } else {
                self.plan_t = None;
                self.fallback_until = obs.t + self.cfg.replan_s - 1e-9;
            }
        }
        match self.plan_t {
            Some(tp) => {
                let k = ((obs.t - tp) / self.seg_dt()).floor().max(0.0) as usize;
                self.plan[k.min(self.plan.len() - 1)]
            }
            None => super::pi0_torque(&self.pi0, obs),
        }
    }

    fn on_impact(&mut self, _post: &State, _step: usize) {
        self.replan_now = true;
    }

    fn active_beta(&self) -> Option<f64> {
        None
    }

    fn name(&self) -> &'static str {
        "nmpc"
    }
}

/// Stored nominal rollout: the decision vector, the state, step clock and accumulated cost
/// at the start of every segment, and whether the prediction had fallen by then.
#[derive(Default)]
struct Memo {
    u: Vec<f64>,
    cost: f64,
    starts: Vec<(State, f64, f64, bool)>,
}

/// The prediction model of one solve.
struct Predictor<'a> {
    params: &'a Params,
    pred: &'a SimConfig,
    vc: &'a VirtualConstraint,
    cfg: &'a NmpcConfig,
    seg_dt: f64,
    x0: State,
    t0_in_step: f64,
}

impl Predictor<'_> {
    fn steps_per_seg(&self) -> usize {
        (self.seg_dt / self.pred.hold_s).round().max(1.0) as usize
    }

    /// Flows segments `from..` of `u` from `(x, t_in_step)`, returning the cost of those
    /// segments; with `starts`, records the state at each segment start.
    fn run_from(
        &self,
        u: &[f64],
        from: usize,
        mut x: State,
        mut tis: f64,
        mut starts: Option<&mut Vec<(State, f64, f64, bool)>>,
        prefix: f64,
    ) -> f64 {
        let h = self.seg_dt / self.steps_per_seg() as f64;
        let horizon = self.cfg.horizon_s;
        let mut j = prefix;
        for (s, &us) in u.iter().enumerate().skip(from) {
            if let Some(st) = starts.as_deref_mut() {
                st.push((x, tis, j, false));
            }
            j += self.cfg.w_u * self.seg_dt * us * us;
            for k in 0..self.steps_per_seg() {
                let out = flow(self.params, self.pred, &mut x, &mut tis, us, h);
                if out.fall.is_some() {
                    let t_f = (s * self.steps_per_seg() + k) as f64 * h + out.flowed_s;
                    j += self.cfg.w_fall * (1.0 + (horizon - t_f).max(0.0) / horizon);
                    if let Some(st) = starts.as_deref_mut() {
                        for _ in s + 1..u.len() {
                            st.push((x, tis, j, true));
                        }
                    }
                    return j;
                }
                let y = self.vc.y(x[0], x[1]);
                let dy = self.vc.dy(&x);
                j += h * (self.cfg.w_y * y * y + self.cfg.w_dy * dy * dy);
            }
        }
        j
    }

    fn cost(&self, u: &[f64], memo: Option<&mut Memo>) -> f64 {
        match memo {
            None => self.run_from(u, 0, self.x0, self.t0_in_step, None, 0.0),
            Some(m) => {
                if m.u.as_slice() != u {
                    m.starts.clear();
                    let mut st = Vec::with_capacity(u.len());
                    m.cost = self.run_from(u, 0, self.x0, self.t0_in_step, Some(&mut st), 0.0);
                    m.starts = st;
                    m.u = u.to_vec();
                }
                m.cost
            }
        }
    }

    /// Forward differences, restarting each perturbed rollout at its segment's start.
    fn gradient(&self, u: &[f64], g: &mut [f64], memo: &mut Memo) {
        let j0 = self.cost(u, Some(memo));
        let mut up = u.to_vec();
        for s in 0..u.len() {
            let (x, tis, prefix, fell) = memo.starts[s];
            if fell {
                g[s] = 0.0;
                continue;
            }
            let hstep = self.cfg.fd_step * (1.0 + u[s].abs());
            up[s] = u[s] + hstep;
            let j1 = self.run_from(&up, s, x, tis, None, prefix);
            up[s] = u[s];
            g[s] = (j1 - j0) / hstep;
        }
    }

    /// π0's open-loop plan: segment means of its torque along its own prediction.
    fn pi0_plan(&self, pi0: &IoLin) -> Vec<f64> {
        let n = self.cfg.segments.max(1);
        let m = self.steps_per_seg();
        let h = self.seg_dt / m as f64;
        let mut x = self.x0;
        let mut tis = self.t0_in_step;
        let mut plan = vec![0.0; n];
        let mut fell = false;
        for p in plan.iter_mut() {
            if fell {
                break;
            }
            let mut acc = 0.0;
            for _ in 0..m {
                let u = pi0.torque(&x);
                acc += u;
                if flow(self.params, self.pred, &mut x, &mut tis, u, h)
                    .fall
                    .is_some()
                {
                    fell = true;
                    break;
                }
            }
            *p = acc / m as f64;
        }
        plan
    }
}
