//! Problems with known answers, for validating the solver under refinement.
//!
//! - [`Speed1d`]: `ẋ = u (1 + x²/2)`, `|u| <= 1`, target `|x| <= r`. Time to reach the origin
//!   region from `x` is `√2 (atan(|x|/√2) - atan(r/√2))`, so
//!   `V(T, x) = √2 tan(max(atan(|x|/√2) - T/√2, 0)) - r`.
//! - [`DoubleIntegrator`]: `ẍ = u`, `|u| <= 1`, target `{T*(x) <= τ}` with `T*` the minimum
//!   time to the origin; then `V(T, x) = max(T*(x) - T, 0) - τ` with `l = T* - τ`.

use super::solver::{Characteristic, System};

/// The 1-D problem with state-dependent speed.
#[derive(Clone, Debug)]
pub struct Speed1d {
    /// Radius `r` of the target interval `|x| <= r`.
    pub radius: f64,
    controls: [f64; 3],
}

impl Speed1d {
    /// The problem with target radius `radius` and controls `{-1, 0, 1}`.
    pub fn new(radius: f64) -> Self {
        Self {
            radius,
            controls: [-1.0, 0.0, 1.0],
        }
    }

    /// The exact value at horizon `t`.
    pub fn exact(&self, t: f64, x: f64) -> f64 {
        let s2 = std::f64::consts::SQRT_2;
        let a = ((x.abs() / s2).atan() - t / s2).max(0.0);
        s2 * a.tan() - self.radius
    }

    /// The exact BRT boundary `x*(t) > 0`.
    pub fn boundary(&self, t: f64) -> f64 {
        let s2 = std::f64::consts::SQRT_2;
        s2 * ((self.radius / s2).atan() + t / s2).tan()
    }

    /// The exact flow: `x(t) = √2 tan(atan(x0/√2) + u t/√2)` (valid while the tangent is).
    fn flow(x0: f64, u: f64, t: f64) -> Option<f64> {
        let s2 = std::f64::consts::SQRT_2;
        let a = (x0 / s2).atan() + u * t / s2;
        (a.abs() < std::f64::consts::FRAC_PI_2).then(|| s2 * a.tan())
    }
}

impl System<1> for Speed1d {
    fn controls(&self) -> &[f64] {
        &self.controls
    }

    fn target(&self, x: &[f64; 1]) -> f64 {
        x[0].abs() - self.radius
    }

    fn characteristic(
        &self,
        x: &[f64; 1],
        _l0: f64,
        u: f64,
        dt: f64,
        cap: f64,
    ) -> Characteristic<1> {
        let Some(end) = Self::flow(x[0], u, dt) else {
            return Characteristic {
                end: None,
                l_min: cap.min(self.target(x)),
            };
        };
        // Monotone path: it passes through 0 iff the end point has the other sign.
        let l_min = if end * x[0] <= 0.0 {
            -self.radius
        } else {
            x[0].abs().min(end.abs()) - self.radius
        };
        Characteristic {
            end: Some([end]),
            l_min: cap.min(l_min),
        }
    }
}

/// The double integrator with a minimum-time target.
#[derive(Clone, Debug)]
pub struct DoubleIntegrator {
    /// Target level τ: the target is `{T*(x) <= τ}`.
    pub tau: f64,
    /// Points sampled along each characteristic for `min l`.
    pub samples: usize,
    controls: [f64; 3],
}

impl DoubleIntegrator {
    /// The problem with target level `tau`, 16 samples per characteristic and controls `{-1, 0, 1}`.
    pub fn new(tau: f64) -> Self {
        Self {
            tau,
            samples: 16,
            controls: [-1.0, 0.0, 1.0],
        }
    }

    /// Minimum time to the origin under `|u| <= 1` (bang-bang with one switch).
    pub fn min_time(x: &[f64; 2]) -> f64 {
        let (p, v) = (x[0], x[1]);
        let s = p + 0.5 * v * v.abs();
        if s > 0.0 || (s == 0.0 && v < 0.0) {
            v + 2.0 * (p + 0.5 * v * v).max(0.0).sqrt()
        } else {
            -v + 2.0 * (-p + 0.5 * v * v).max(0.0).sqrt()
        }
    }

    /// The exact value at horizon `t`.
    pub fn exact(&self, t: f64, x: &[f64; 2]) -> f64 {
        (Self::min_time(x) - t).max(0.0) - self.tau
    }
}

impl System<2> for DoubleIntegrator {
    fn controls(&self) -> &[f64] {
        &self.controls
    }

    fn target(&self, x: &[f64; 2]) -> f64 {
        Self::min_time(x) - self.tau
    }

    fn characteristic(
        &self,
        x: &[f64; 2],
        _l0: f64,
        u: f64,
        dt: f64,
        cap: f64,
    ) -> Characteristic<2> {
        let at = |s: f64| [x[0] + x[1] * s + 0.5 * u * s * s, x[1] + u * s];
        let n = self.samples.max(1);
        let l_min = (0..=n)
            .map(|k| self.target(&at(dt * k as f64 / n as f64)))
            .fold(cap, f64::min);
        Characteristic {
            end: Some(at(dt)),
            l_min,
        }
    }
}
