//! Trajectory optimisation of the gait library (native only).
//!
//! Decision variables: the cubic's `b1..b4`; θ is not free but solved inside every
//! evaluation so that the closed loop strikes at exactly `|q1| = β` (Newton on the
//! Poincaré map, see [`super::orbit`]). Every evaluation therefore *is* a periodic orbit of
//! the deployed loop (π0, 1 ms hold, saturation, impacts).
//!
//! Objective (minimised by argmin's Nelder–Mead):
//! `∫u² dt / step length + w_dy · dy+² + w_reg · Σ((b_k - b_ref,k)/s_k)²`
//! plus quadratic penalties for spectral radius above 0.95, vertical ground reaction
//! below 2 N, swing foot under the ground past mid-stance and a step longer than 1 s.
//! The last term (towards the neighbour gait found just before, in a continuation from
//! the published gait outwards) keeps the library smooth in β.

use std::sync::Mutex;

use argmin::core::{CostFunction, Error as ArgminError, Executor};
use argmin::solver::neldermead::NelderMead;

use super::VirtualConstraint;
use super::library::{GAITS_SCHEMA, GaitFile, GaitProvenance, GaitRecord};
use super::orbit::{PeriodicOrbit, solve_periodic_orbit, spectral_radius};
use super::{IoGains, IoLin};
use crate::walker::{Params, SimConfig, StateBox, WalkerSpec};

/// Why a gait or the library could not be optimised.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum OptimiseError {
    /// The requested library has fewer than 2 gaits or an empty (or non-finite) β range.
    #[error(
        "need at least 2 gaits over a non-empty β range (got {count} over [{beta_min}, {beta_max}])"
    )]
    BadRange {
        /// The requested number of gaits.
        count: usize,
        /// The requested smallest β (rad).
        beta_min: f64,
        /// The requested largest β (rad).
        beta_max: f64,
    },
    /// The starting coefficients admit no periodic orbit striking at β.
    #[error("β = {beta:.5}: the starting coefficients have no periodic orbit")]
    NoStartOrbit {
        /// The gait's strike angle (rad).
        beta: f64,
    },
    /// The Nelder–Mead solver reported an error.
    #[error("β = {beta:.5}: the optimiser failed: {message}")]
    Solver {
        /// The gait's strike angle (rad).
        beta: f64,
        /// The solver's error message.
        message: String,
    },
    /// The solver finished without a best point.
    #[error("β = {beta:.5}: the optimiser returned no point")]
    NoPoint {
        /// The gait's strike angle (rad).
        beta: f64,
    },
    /// The optimum's coefficients admit no periodic orbit.
    #[error("β = {beta:.5}: the optimum has no periodic orbit")]
    NoOptimumOrbit {
        /// The gait's strike angle (rad).
        beta: f64,
    },
    /// The best orbit is unstable (spectral radius ≥ 1 or NaN).
    #[error(
        "β = {beta:.5}: no stable gait: the best orbit's spectral radius is {rho:.4} (≥ 1: the step-to-step map diverges); narrow the β range or raise the torque limit"
    )]
    Unstable {
        /// The gait's strike angle (rad).
        beta: f64,
        /// Spectral radius of the best orbit's Poincaré map.
        rho: f64,
    },
    /// The best orbit's vertical ground reaction is not positive (the stance foot lifts off).
    #[error(
        "β = {beta:.5}: no feasible gait: the best orbit's vertical ground reaction falls to {grf:.3} N (the stance foot would lift off); narrow the β range or change the masses"
    )]
    NoGroundReaction {
        /// The gait's strike angle (rad).
        beta: f64,
        /// Smallest vertical ground reaction over the best orbit's step (N).
        grf: f64,
    },
    /// The best orbit's step lasts at least the simulator's fall limit on step duration.
    #[error(
        "β = {beta:.5}: no feasible gait: the best orbit's step lasts {period:.3} s, past sim.max_step_s = {max_step:.3} s (a fall)"
    )]
    StepTooLong {
        /// The gait's strike angle (rad).
        beta: f64,
        /// Duration of the best orbit's step (s).
        period: f64,
        /// The simulator's longest step before it counts as a fall, `sim.max_step_s` (s).
        max_step: f64,
    },
}

/// Settings of the library optimisation.
#[derive(Clone, Debug)]
pub struct OptimiseConfig {
    /// Number of gaits, spaced evenly in β from `beta_min` to `beta_max`.
    pub count: usize,
    /// Smallest strike angle β of the library (rad).
    pub beta_min: f64,
    /// Largest strike angle β of the library (rad).
    pub beta_max: f64,
    /// Most Nelder–Mead iterations per gait.
    pub max_iters: u64,
    /// Weight of the post-impact output rate penalty `dy+²` in the objective.
    pub w_dy: f64,
    /// Weight of the smoothness term towards the neighbour gait's coefficients.
    pub w_reg: f64,
    /// Spectral radius above which the objective is penalised.
    pub max_spectral_radius: f64,
    /// Vertical ground reaction below which the objective is penalised (N).
    pub min_grf_n: f64,
    /// Step duration above which the objective is penalised (s).
    pub max_period_s: f64,
    /// The walker's physical parameters.
    pub params: Params,
    /// The simulator's rules the gaits are periodic orbits of.
    pub sim: SimConfig,
    /// The walker's test domain, written into the library for its consumers.
    pub test_domain: StateBox,
}

impl OptimiseConfig {
    /// The settings for a walker file's gait family, body and rules.
    pub fn for_walker(spec: &WalkerSpec) -> Self {
        let sim = spec.sim_config();
        Self {
            count: spec.gaits.count,
            beta_min: spec.gaits.beta_min,
            beta_max: spec.gaits.beta_max,
            // The paper's 1 s, or less where the fall rule is stricter.
            max_period_s: (0.85 * sim.max_step_s).min(1.0),
            params: spec.params(),
            sim,
            test_domain: spec.test_domain,
            ..Self::default()
        }
    }
}

impl Default for OptimiseConfig {
    fn default() -> Self {
        Self {
            params: Params::default(),
            sim: SimConfig::default(),
            test_domain: StateBox::PAPER_TEST,
            count: 21,
            beta_min: 0.072,
            beta_max: 0.145,
            max_iters: 400,
            w_dy: 0.05,
            w_reg: 0.2,
            max_spectral_radius: 0.95,
            min_grf_n: 2.0,
            max_period_s: 1.0,
        }
    }
}

/// Human-readable objective, written into the library file.
pub const OBJECTIVE: &str = "int u^2 dt / step length + w_dy dy+^2 + w_reg sum((b-b_neighbour)/s)^2, s=(1,3,10,30); penalties: rho>0.95, GRF<2N, swing foot under ground past mid-stance, period>1s";

const SCALES: [f64; 4] = [1.0, 3.0, 10.0, 30.0];

/// A fully evaluated candidate.
#[derive(Clone, Debug)]
pub struct Evaluated {
    /// The candidate's periodic orbit (θ solved so that it strikes at `|q1| = β`).
    pub orbit: PeriodicOrbit,
    /// Spectral radius of the Poincaré map's Jacobian at the fixed point.
    pub rho: f64,
    /// Output rate `dy` just after the strike (rad/s).
    pub dy_post: f64,
    /// The objective's value, penalties included.
    pub cost: f64,
}

struct Problem<'a> {
    params: Params,
    sim: SimConfig,
    gains: IoGains,
    beta: f64,
    reference: [f64; 4],
    cfg: &'a OptimiseConfig,
    warm: Mutex<([f64; 2], f64)>,
}

impl Problem<'_> {
    fn evaluate(&self, b: [f64; 4]) -> Option<Evaluated> {
        let (dq, theta) = *self.warm.lock().ok()?;
        let orbit = solve_periodic_orbit(
            &self.params,
            &self.sim,
            &self.gains,
            b,
            self.beta,
            dq,
            theta,
        )
        .ok()?;
        let vc = VirtualConstraint {
            theta: orbit.theta,
            coeffs: b,
        };
        let ctrl = IoLin::new(self.params, vc, self.gains);
        let rho = spectral_radius(&self.params, &self.sim, &ctrl, &orbit.fixed_point).ok()?;
        let dy_post = vc.dy(&orbit.fixed_point);
        let s = &orbit.step;
        let step_len = 2.0 * self.params.leg_length_m * self.beta.sin();
        let c = self.cfg;
        let mut cost = s.torque_sq_integral / step_len + c.w_dy * dy_post * dy_post;
        cost += c.w_reg
            * b.iter()
                .zip(self.reference)
                .zip(SCALES)
                .map(|((x, r), sc)| ((x - r) / sc).powi(2))
                .sum::<f64>();
        cost += 1e3 * (rho - c.max_spectral_radius).max(0.0).powi(2);
        cost += 10.0 * (c.min_grf_n - s.min_grf).max(0.0).powi(2);
        cost += 1e6 * (-s.min_clearance_late).max(0.0).powi(2);
        cost += 1e2 * (s.period - c.max_period_s).max(0.0).powi(2);
        if let Ok(mut w) = self.warm.lock() {
            *w = ([orbit.fixed_point[2], orbit.fixed_point[3]], orbit.theta);
        }
        Some(Evaluated {
            orbit,
            rho,
            dy_post,
            cost,
        })
    }
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, p: &Self::Param) -> Result<f64, ArgminError> {
        let b = [p[0], p[1], p[2], p[3]];
        Ok(self.evaluate(b).map(|e| e.cost).unwrap_or(1e6))
    }
}

/// Optimises one gait from the starting coefficients `start` (also the smoothness
/// reference) and the warm start of its orbit.
pub fn optimise_gait(
    params: &Params,
    sim: &SimConfig,
    gains: &IoGains,
    beta: f64,
    start: [f64; 4],
    warm: ([f64; 2], f64),
    cfg: &OptimiseConfig,
) -> Result<Evaluated, OptimiseError> {
    let problem = Problem {
        params: *params,
        sim: *sim,
        gains: *gains,
        beta,
        reference: start,
        cfg,
        warm: Mutex::new(warm),
    };
    // Make sure the start itself is a periodic orbit (it seeds the warm start).
    problem
        .evaluate(start)
        .ok_or(OptimiseError::NoStartOrbit { beta })?;
    let mut simplex = vec![start.to_vec()];
    for k in 0..4 {
        let mut v = start.to_vec();
        v[k] += 0.5 * SCALES[k];
        simplex.push(v);
    }
    let solver_err = |message: String| OptimiseError::Solver { beta, message };
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(1e-7)
        .map_err(|e| solver_err(e.to_string()))?;
    let res = Executor::new(problem, solver)
        .configure(|s| s.max_iters(cfg.max_iters))
        .run()
        .map_err(|e| solver_err(e.to_string()))?;
    let best = res
        .state()
        .best_param
        .clone()
        .ok_or(OptimiseError::NoPoint { beta })?;
    let problem = res
        .problem
        .problem
        .as_ref()
        .ok_or_else(|| solver_err("the optimiser lost its problem".into()))?;
    let e = problem
        .evaluate([best[0], best[1], best[2], best[3]])
        .ok_or(OptimiseError::NoOptimumOrbit { beta })?;
    check_feasible(beta, &e, sim)?;
    Ok(e)
}

/// Refuses an optimum that is not a stable, physical gait of the deployed loop: the
/// penalties only steer the search, this says which rule the best point still breaks.
fn check_feasible(beta: f64, e: &Evaluated, sim: &SimConfig) -> Result<(), OptimiseError> {
    if e.rho.is_nan() || e.rho >= 1.0 {
        return Err(OptimiseError::Unstable { beta, rho: e.rho });
    }
    let s = &e.orbit.step;
    if s.min_grf.is_nan() || s.min_grf <= 0.0 {
        return Err(OptimiseError::NoGroundReaction {
            beta,
            grf: s.min_grf,
        });
    }
    if s.period.is_nan() || s.period >= sim.max_step_s {
        return Err(OptimiseError::StepTooLong {
            beta,
            period: s.period,
            max_step: sim.max_step_s,
        });
    }
    Ok(())
}

fn round7(v: f64) -> f64 {
    (v * 1e7).round() / 1e7
}

/// Turns an evaluated optimum into a library record.
pub fn to_record(beta: f64, coeffs: [f64; 4], e: &Evaluated) -> GaitRecord {
    let s = &e.orbit.step;
    GaitRecord {
        beta,
        theta: e.orbit.theta,
        coeffs,
        fixed_point: e.orbit.fixed_point.into(),
        period: s.period,
        peak_torque: s.peak_torque,
        spectral_radius: e.rho,
        saturated_fraction: s.saturated_fraction,
        min_grf: s.min_grf,
        dy_post: e.dy_post,
        residual: e.orbit.residual,
        cost: e.cost,
        orbit: s
            .orbit
            .iter()
            .map(|x| std::array::from_fn(|k| round7(x[k])))
            .collect(),
    }
}

/// Builds the whole library by continuation from the published gait outwards, in two
/// chains run in parallel. `progress` is called once per finished gait.
pub fn build_library(
    cfg: &OptimiseConfig,
    provenance: GaitProvenance,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<GaitFile, OptimiseError> {
    if cfg.count < 2 || cfg.beta_min >= cfg.beta_max || !cfg.beta_min.is_finite() {
        return Err(OptimiseError::BadRange {
            count: cfg.count,
            beta_min: cfg.beta_min,
            beta_max: cfg.beta_max,
        });
    }
    let params = cfg.params;
    let sim = cfg.sim;
    let gains = IoGains::default();
    let betas: Vec<f64> = (0..cfg.count)
        .map(|k| cfg.beta_min + (cfg.beta_max - cfg.beta_min) * k as f64 / (cfg.count - 1) as f64)
        .collect();
    let published = VirtualConstraint::published();
    let seed = betas
        .iter()
        .enumerate()
        .min_by(|a, b| {
            (a.1 - published.theta)
                .abs()
                .total_cmp(&(b.1 - published.theta).abs())
        })
        .map(|(i, _)| i)
        .unwrap_or(0);
    // The published gait's post-impact rates, scaled by the walker's natural frequency
    // √(g/l) (a factor of exactly 1 for the paper's walker).
    let w = (params.gravity / params.leg_length_m).sqrt() / (9.81f64 / 1.0).sqrt();
    let seed_warm = ([-0.668839 * w, 0.285101 * w], published.theta);
    let seed_gait = optimise_gait(
        &params,
        &sim,
        &gains,
        betas[seed],
        published.coeffs,
        (seed_warm.0, betas[seed]),
        cfg,
    )?;
    progress(1);
    let chain = |indices: Vec<usize>| -> Result<Vec<(usize, [f64; 4], Evaluated)>, OptimiseError> {
        let mut out = Vec::new();
        let mut prev_b = coeffs_of(&seed_gait);
        let mut prev_warm = warm_of(&seed_gait);
        for i in indices {
            let e = optimise_gait(&params, &sim, &gains, betas[i], prev_b, prev_warm, cfg)?;
            prev_b = coeffs_of(&e);
            prev_warm = warm_of(&e);
            progress(1);
            out.push((i, prev_b, e));
        }
        Ok(out)
    };
    let down: Vec<usize> = (0..seed).rev().collect();
    let up: Vec<usize> = (seed + 1..cfg.count).collect();
    let (lo, hi) = rayon::join(|| chain(down), || chain(up));
    let mut all = lo?;
    all.extend(hi?);
    all.push((seed, coeffs_of(&seed_gait), seed_gait));
    all.sort_by_key(|(i, _, _)| *i);
    let gaits = all
        .iter()
        .map(|(i, b, e)| to_record(betas[*i], *b, e))
        .collect();
    Ok(GaitFile {
        schema: GAITS_SCHEMA,
        generator: provenance,
        params,
        sim,
        gains,
        test_domain: cfg.test_domain,
        gaits,
    })
}

fn coeffs_of(e: &Evaluated) -> [f64; 4] {
    e.orbit.coeffs
}

fn warm_of(e: &Evaluated) -> ([f64; 2], f64) {
    (
        [e.orbit.fixed_point[2], e.orbit.fixed_point[3]],
        e.orbit.theta,
    )
}
