//! The virtual constraint `y = 2 q1 + q2 - p(q1) (q1² - θ²)` with the cubic
//! `p(q1) = b1 + b2 q1 + b3 q1² + b4 q1³`, and its derivatives along the dynamics.

use serde::{Deserialize, Serialize};

use crate::walker::{AccelSplit, Params, State};

/// A gait's output function. Both feet touch the ground at `q1 = ±θ` when `y = 0`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct VirtualConstraint {
    /// Half the inter-leg angle at the strike: both feet touch at `q1 = ±θ` (rad).
    pub theta: f64,
    /// Coefficients `[b1, b2, b3, b4]` of the cubic `p(q1)`.
    pub coeffs: [f64; 4],
}

/// `y`, its rate and the Lie derivatives the IO-linearising law needs.
#[derive(Clone, Copy, Debug)]
pub struct OutputDerivatives {
    /// The output `y(q)` (rad).
    pub y: f64,
    /// Its rate `dy = ∂y/∂q · dq` (rad/s).
    pub dy: f64,
    /// `L_f² y` (drift part of `ddy`).
    pub lf2: f64,
    /// `L_g L_f y` (input gain of `ddy`).
    pub lglf: f64,
}

impl VirtualConstraint {
    /// The published gait (θ = 0.129982).
    pub fn published() -> Self {
        Self {
            theta: 0.129982,
            coeffs: [-17.989286, -49.997811, 12.980806, -7.798079],
        }
    }

    /// `p(q1)`, `p'(q1)`, `p''(q1)`.
    #[inline]
    pub fn poly(&self, q1: f64) -> (f64, f64, f64) {
        let [b1, b2, b3, b4] = self.coeffs;
        let p = b1 + q1 * (b2 + q1 * (b3 + q1 * b4));
        let dp = b2 + q1 * (2.0 * b3 + 3.0 * b4 * q1);
        let ddp = 2.0 * b3 + 6.0 * b4 * q1;
        (p, dp, ddp)
    }

    /// The output `y(q)`.
    #[inline]
    pub fn y(&self, q1: f64, q2: f64) -> f64 {
        let (p, _, _) = self.poly(q1);
        2.0 * q1 + q2 - p * (q1 * q1 - self.theta * self.theta)
    }

    /// `(∂y/∂q1, ∂²y/∂q1²)`; `∂y/∂q2 = 1` and the other second derivatives vanish.
    #[inline]
    pub fn dy_dq1(&self, q1: f64) -> (f64, f64) {
        let (p, dp, ddp) = self.poly(q1);
        let s = q1 * q1 - self.theta * self.theta;
        let h1 = 2.0 - dp * s - 2.0 * q1 * p;
        let h11 = -ddp * s - 4.0 * q1 * dp - 2.0 * p;
        (h1, h11)
    }

    /// The output rate `dy = ∂y/∂q · dq`.
    pub fn dy(&self, x: &State) -> f64 {
        let (h1, _) = self.dy_dq1(x[0]);
        h1 * x[2] + x[3]
    }

    /// `y`, `dy`, `L_f² y` and `L_g L_f y` at `x`.
    #[inline]
    pub fn derivatives(&self, params: &Params, x: &State) -> OutputDerivatives {
        self.derivatives_from(x, &params.accel_split(x))
    }

    /// [`VirtualConstraint::derivatives`] from the dynamics terms `a` at `x`
    /// (`params.accel_split(x)`), where the caller already has them.
    #[inline]
    pub fn derivatives_from(&self, x: &State, a: &AccelSplit) -> OutputDerivatives {
        let (h1, h11) = self.dy_dq1(x[0]);
        OutputDerivatives {
            y: self.y(x[0], x[1]),
            dy: h1 * x[2] + x[3],
            lf2: h1 * a.drift[0] + a.drift[1] + h11 * x[2] * x[2],
            lglf: h1 * a.input[0] + a.input[1],
        }
    }
}
