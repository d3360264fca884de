//! π0: input-output linearisation of the virtual constraint with the closed-form min-norm
//! rapidly-exponentially-stabilising CLF (or a plain PD law), saturated at the torque bound.
//! It lives with the gaits because a gait is defined by its orbit under π0; `control` only
//! implements `Controller` for it.

use nalgebra::Matrix2;
use serde::{Deserialize, Serialize};

use super::VirtualConstraint;
use crate::walker::{AccelSplit, Params, State};

/// Which outer law produces the virtual input `μ = ddy`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum OuterLaw {
    /// Min-norm RES-CLF (the reference's default).
    #[default]
    Clf,
    /// `μ = -Kp y/ε² - Kd dy/ε`.
    Pd,
}

/// Gains of the outer loop.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct IoGains {
    /// Proportional gain `Kp` of the outer law.
    pub kp: f64,
    /// Derivative gain `Kd` of the outer law.
    pub kd: f64,
    /// Time-scale parameter `ε` of the outer law (smaller is faster convergence).
    pub eps: f64,
    /// Which outer law produces `μ`.
    pub law: OuterLaw,
}

impl Default for IoGains {
    fn default() -> Self {
        Self {
            kp: 3.1623,
            kd: 5.5968,
            eps: 0.1,
            law: OuterLaw::Clf,
        }
    }
}

/// The CLF quantities derived once from the gains.
#[derive(Clone, Copy, Debug)]
pub struct Clf {
    /// Solution of `Aᵀ P + P A = -I`, `A = [[0, 1], [-Kp, -Kd]]`.
    pub p: Matrix2<f64>,
    /// Decay rate `λmin(I)/λmax(P)/ε`.
    pub gamma: f64,
    /// `Fᵀ P + P F` with `F = [[0, 1/ε], [0, 0]]`.
    pub fp: Matrix2<f64>,
}

impl Clf {
    /// The CLF quantities of gains `g`.
    pub fn new(g: &IoGains) -> Self {
        let (a, b) = (g.kp, g.kd);
        let p2 = 1.0 / (2.0 * a);
        let p3 = (p2 + 0.5) / b;
        let p1 = a * p3 + b * p2;
        let p = Matrix2::new(p1, p2, p2, p3);
        let tr = p1 + p3;
        let det = p1 * p3 - p2 * p2;
        let lmax = 0.5 * (tr + (tr * tr - 4.0 * det).max(0.0).sqrt());
        let f = Matrix2::new(0.0, 1.0 / g.eps, 0.0, 0.0);
        Self {
            p,
            gamma: 1.0 / lmax / g.eps,
            fp: f.transpose() * p + p * f,
        }
    }
}

/// The baseline controller for one gait.
#[derive(Clone, Copy, Debug)]
pub struct IoLin {
    /// Physical parameters of the walker.
    pub params: Params,
    /// The gait's virtual constraint.
    pub vc: VirtualConstraint,
    /// Outer-loop gains.
    pub gains: IoGains,
    /// CLF quantities derived from `gains`.
    pub clf: Clf,
}

impl IoLin {
    /// The controller of constraint `vc`, with its CLF derived from `gains`.
    pub fn new(params: Params, vc: VirtualConstraint, gains: IoGains) -> Self {
        Self {
            params,
            vc,
            gains,
            clf: Clf::new(&gains),
        }
    }

    /// The virtual input `μ` for output `y` and rate `dy`.
    #[inline]
    pub fn mu(&self, y: f64, dy: f64) -> f64 {
        let g = &self.gains;
        match g.law {
            OuterLaw::Pd => -g.kp * y / (g.eps * g.eps) - g.kd * dy / g.eps,
            OuterLaw::Clf => {
                let eta = nalgebra::Vector2::new(y / g.eps, dy);
                let v = eta.dot(&(self.clf.p * eta));
                let lfv = eta.dot(&(self.clf.fp * eta));
                let lgv = 2.0 * (self.clf.p[(1, 0)] * eta[0] + self.clf.p[(1, 1)] * eta[1]);
                let psi = lfv + self.clf.gamma * v;
                if psi <= 0.0 || lgv.abs() < 1e-12 {
                    0.0
                } else {
                    -psi / lgv
                }
            }
        }
    }

    /// Unsaturated torque `(L_g L_f y)^-1 (-L_f² y + μ)`.
    pub fn torque_unsaturated(&self, x: &State) -> f64 {
        self.torque_unsaturated_from(x, &self.params.accel_split(x))
    }

    /// [`IoLin::torque_unsaturated`] from the dynamics terms `a` at `x`.
    #[inline]
    fn torque_unsaturated_from(&self, x: &State, a: &AccelSplit) -> f64 {
        let d = self.vc.derivatives_from(x, a);
        (-d.lf2 + self.mu(d.y, d.dy)) / d.lglf
    }

    /// Torque clipped to the bound; zero where the law is undefined (non-finite).
    pub fn torque(&self, x: &State) -> f64 {
        self.torque_from(x, &self.params.accel_split(x))
    }

    /// [`IoLin::torque`] from the dynamics terms `a = params.accel_split(x)` that the
    /// caller already has (the simulator's observation carries them): the same bits.
    #[inline(always)]
    pub fn torque_from(&self, x: &State, a: &AccelSplit) -> f64 {
        let lim = self.params.torque_limit_nm;
        let u = self.torque_unsaturated_from(x, a);
        if u.is_finite() {
            u.clamp(-lim, lim)
        } else {
            0.0
        }
    }
}
