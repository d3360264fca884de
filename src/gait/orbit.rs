//! Closed-loop periodic orbits of a gait under π0: the step-to-step (Poincaré) map from
//! one post-impact state to the next, its fixed point by Newton's method, and the
//! spectral radius of its Jacobian.
//!
//! The Poincaré map starts at a post-impact state with the torque hold aligned to the
//! strike and ends at the next strike.

use nalgebra::{Matrix3, Matrix4, Vector3};
use thiserror::Error;

use super::{IoGains, IoLin};
use crate::gait::VirtualConstraint;
use crate::walker::{Fall, Params, SimConfig, State, flow};

/// One closed-loop step from a post-impact state.
#[derive(Clone, Debug)]
pub struct StepSummary {
    /// State just before the foot strike.
    pub pre: State,
    /// State just after the foot strike (after the leg swap).
    pub post: State,
    /// Duration of the step (s).
    pub period: f64,
    /// `∫ u² dt` over the step (N² m² s).
    pub torque_sq_integral: f64,
    /// Largest `|u|` over the step (N m).
    pub peak_torque: f64,
    /// Fraction of hold periods in which π0's torque was clipped.
    pub saturated_fraction: f64,
    /// Smallest vertical ground reaction at the stance foot (N).
    pub min_grf: f64,
    /// Smallest swing-foot height past mid-stance (`q1 < 0`), before the strike (m).
    pub min_clearance_late: f64,
    /// States at every hold instant, the pre-impact state last.
    pub orbit: Vec<State>,
}

/// Why a closed-loop step or a periodic orbit could not be computed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum OrbitError {
    /// The walker fell before the foot strike.
    #[error("the walker fell during the step ({0})")]
    Fell(Fall),
    /// No foot strike within the given time (s).
    #[error("no foot strike within {0} s")]
    NoImpact(f64),
    /// Newton's method stopped with this residual norm above tolerance.
    #[error("Newton's method did not converge (residual {0:.3e})")]
    NoConvergence(f64),
}

/// Simulates one closed-loop step of `ctrl` from `x_post`.
pub fn closed_loop_step(
    params: &Params,
    cfg: &SimConfig,
    ctrl: &IoLin,
    x_post: &State,
    record: bool,
) -> Result<StepSummary, OrbitError> {
    let mut x = *x_post;
    let mut t_in_step = 0.0;
    let mut t = 0.0;
    let lim = params.torque_limit_nm;
    let mut s = StepSummary {
        pre: x,
        post: x,
        period: 0.0,
        torque_sq_integral: 0.0,
        peak_torque: 0.0,
        saturated_fraction: 0.0,
        min_grf: f64::INFINITY,
        min_clearance_late: f64::INFINITY,
        orbit: Vec::new(),
    };
    let mut holds = 0usize;
    let mut saturated = 0usize;
    while t < cfg.max_step_s {
        let u_raw = ctrl.torque_unsaturated(&x);
        let u = if u_raw.is_finite() {
            u_raw.clamp(-lim, lim)
        } else {
            0.0
        };
        holds += 1;
        if u_raw.abs() > lim {
            saturated += 1;
        }
        s.peak_torque = s.peak_torque.max(u.abs());
        s.min_grf = s.min_grf.min(params.stance_vertical_force(&x, u));
        if x[0] < 0.0 && t > 0.0 {
            s.min_clearance_late = s
                .min_clearance_late
                .min(params.swing_foot_height(x[0], x[1]));
        }
        if record {
            s.orbit.push(x);
        }
        let out = flow(params, cfg, &mut x, &mut t_in_step, u, cfg.hold_s);
        if let Some(f) = out.fall {
            return Err(OrbitError::Fell(f));
        }
        if let Some((dt, imp, pre)) = out.impacts.first() {
            t += dt;
            s.torque_sq_integral += u * u * dt;
            s.pre = *pre;
            s.post = imp.post;
            s.period = t;
            s.saturated_fraction = saturated as f64 / holds as f64;
            if record {
                s.orbit.push(*pre);
            }
            return Ok(s);
        }
        t += cfg.hold_s;
        s.torque_sq_integral += u * u * cfg.hold_s;
    }
    Err(OrbitError::NoImpact(cfg.max_step_s))
}

/// A periodic orbit of the closed loop with post-impact `q1 = β` exactly.
#[derive(Clone, Debug)]
pub struct PeriodicOrbit {
    /// Coefficients `[b1, b2, b3, b4]` of the constraint's cubic.
    pub coeffs: [f64; 4],
    /// Constraint parameter θ that puts the strike at `|q1| = β`.
    pub theta: f64,
    /// Post-impact state `(β, -2β, dq1+, dq2+)` of the orbit (rad, rad/s).
    pub fixed_point: State,
    /// Norm of `post - fixed_point` after one closed-loop step.
    pub residual: f64,
    /// The closed-loop step from the fixed point.
    pub step: StepSummary,
}

/// Newton's method for the fixed point of the Poincaré map with unknowns
/// `(dq1+, dq2+, θ)` and post-impact configuration `(β, -2β)`.
pub fn solve_periodic_orbit(
    params: &Params,
    cfg: &SimConfig,
    gains: &IoGains,
    coeffs: [f64; 4],
    beta: f64,
    guess_dq: [f64; 2],
    guess_theta: f64,
) -> Result<PeriodicOrbit, OrbitError> {
    let eval = |z: &Vector3<f64>| -> Result<(Vector3<f64>, StepSummary), OrbitError> {
        let vc = VirtualConstraint {
            theta: z[2],
            coeffs,
        };
        let ctrl = IoLin::new(*params, vc, *gains);
        let x = State::new(beta, -2.0 * beta, z[0], z[1]);
        let s = closed_loop_step(params, cfg, &ctrl, &x, false)?;
        Ok((
            Vector3::new(s.post[0] - beta, s.post[2] - z[0], s.post[3] - z[1]),
            s,
        ))
    };
    let mut z = Vector3::new(guess_dq[0], guess_dq[1], guess_theta);
    let (mut r, _) = eval(&z)?;
    for _ in 0..40 {
        if r.norm() < 1e-11 {
            break;
        }
        let h = 1e-7;
        let mut jac = Matrix3::zeros();
        for k in 0..3 {
            let mut zp = z;
            zp[k] += h;
            let (rp, _) = eval(&zp)?;
            jac.set_column(k, &((rp - r) / h));
        }
        let Some(dz) = jac.lu().solve(&(-r)) else {
            return Err(OrbitError::NoConvergence(r.norm()));
        };
        // Backtracking on the residual norm.
        let mut alpha = 1.0;
        let mut accepted = false;
        while alpha > 1e-3 {
            let zn = z + dz * alpha;
            if let Ok((rn, _)) = eval(&zn)
                && rn.norm() < r.norm()
            {
                z = zn;
                r = rn;
                accepted = true;
                break;
            }
            alpha *= 0.5;
        }
        if !accepted {
            break;
        }
    }
    let vc = VirtualConstraint {
        theta: z[2],
        coeffs,
    };
    let ctrl = IoLin::new(*params, vc, *gains);
    let fixed_point = State::new(beta, -2.0 * beta, z[0], z[1]);
    let step = closed_loop_step(params, cfg, &ctrl, &fixed_point, true)?;
    let residual = (step.post - fixed_point).norm();
    if residual > 1e-8 {
        return Err(OrbitError::NoConvergence(residual));
    }
    Ok(PeriodicOrbit {
        coeffs,
        theta: z[2],
        fixed_point,
        residual,
        step,
    })
}

/// Spectral radius of the Poincaré map's Jacobian at `x_star` (central differences in
/// all four coordinates; the map's image is three-dimensional, so one eigenvalue is ~0).
pub fn spectral_radius(
    params: &Params,
    cfg: &SimConfig,
    ctrl: &IoLin,
    x_star: &State,
) -> Result<f64, OrbitError> {
    let h = 1e-6;
    let mut jac = Matrix4::zeros();
    for k in 0..4 {
        let mut xp = *x_star;
        let mut xm = *x_star;
        xp[k] += h;
        xm[k] -= h;
        let sp = closed_loop_step(params, cfg, ctrl, &xp, false)?;
        let sm = closed_loop_step(params, cfg, ctrl, &xm, false)?;
        jac.set_column(k, &((sp.post - sm.post) / (2.0 * h)));
    }
    Ok(jac
        .complex_eigenvalues()
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max))
}
