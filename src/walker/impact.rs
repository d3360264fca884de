//! The switching surface (swing foot strikes the ground) and the rigid impact map with the
//! relabelling of the legs.

use nalgebra::{Matrix4, Matrix6, Vector2, Vector4, Vector6};

use super::model::{Params, State};

/// `q1` must be below this (rad) for a foot strike to count: it keeps the legs-together
/// instant at mid-stance from registering as an impact.
pub const IMPACT_Q1_THRESHOLD: f64 = -0.03;

/// The guard function whose downward zero crossing is the foot strike: `2 q1 + q2`.
#[inline]
pub fn guard(x: &State) -> f64 {
    2.0 * x[0] + x[1]
}

/// Rate of the guard, `2 dq1 + dq2`.
#[inline]
pub fn guard_rate(x: &State) -> f64 {
    2.0 * x[2] + x[3]
}

/// Whether `x` lies on (within `tol` of) the switching surface
/// `S = {q1 < -0.03, 2 q1 + q2 = 0, 2 dq1 + dq2 < 0}`.
pub fn on_switching_surface(x: &State, tol: f64) -> bool {
    x[0] < IMPACT_Q1_THRESHOLD && guard(x).abs() <= tol && guard_rate(x) < 0.0
}

/// What the impact did.
#[derive(Clone, Copy, Debug)]
pub struct Impact {
    /// State just after the impact, legs relabelled.
    pub post: State,
    /// Impulse on the striking foot from the ground, world frame (N s).
    pub impulse_ns: Vector2<f64>,
    /// Velocity of the foot that leaves the ground (the old stance foot), just after (m/s).
    pub trailing_foot_velocity: Vector2<f64>,
}

impl Params {
    /// Rigid, perfectly plastic impact of the swing foot, computed in extended coordinates
    /// `qe = (xh, yh, q1, q2)`, followed by relabelling `q+ = (q1 + q2, -q2)`,
    /// `dq+ = (dq1p + dq2p, -dq2p)`.
    pub fn impact(&self, x: &State) -> Impact {
        let (l, ml, mh) = (self.leg_length_m, self.leg_mass_kg, self.hip_mass_kg);
        let mt = mh + 2.0 * ml;
        let (q1, q2, dq1, dq2) = (x[0], x[1], x[2], x[3]);
        let (s1, c1) = q1.sin_cos();
        let (s12, c12) = (q1 + q2).sin_cos();
        let a13 = 0.5 * ml * l * (c1 + c12);
        let a14 = 0.5 * ml * l * c12;
        let a23 = 0.5 * ml * l * (s1 + s12);
        let a24 = 0.5 * ml * l * s12;
        let de = Matrix4::new(
            mt,
            0.0,
            a13,
            a14,
            0.0,
            mt,
            a23,
            a24,
            a13,
            a23,
            0.5 * ml * l * l,
            0.25 * ml * l * l,
            a14,
            a24,
            0.25 * ml * l * l,
            0.25 * ml * l * l,
        );
        let dqe_pre = Vector4::new(-l * c1 * dq1, -l * s1 * dq1, dq1, dq2);
        // Swing-foot Jacobian E (2 x 4).
        let e = [[1.0, 0.0, l * c12, l * c12], [0.0, 1.0, l * s12, l * s12]];
        let mut m = Matrix6::zeros();
        for i in 0..4 {
            for j in 0..4 {
                m[(i, j)] = de[(i, j)];
            }
        }
        for (r, row) in e.iter().enumerate() {
            for (j, &v) in row.iter().enumerate() {
                m[(4 + r, j)] = v;
                m[(j, 4 + r)] = -v;
            }
        }
        let rhs4 = de * dqe_pre;
        let rhs = Vector6::new(rhs4[0], rhs4[1], rhs4[2], rhs4[3], 0.0, 0.0);
        // The KKT matrix is non-singular whenever D_e is positive definite and E has full
        // row rank, which holds for every configuration of this robot.
        let sol = m.lu().solve(&rhs).unwrap_or_else(Vector6::zeros);
        let (dxh, dyh, dq1p, dq2p) = (sol[0], sol[1], sol[2], sol[3]);
        let impulse_ns = Vector2::new(sol[4], sol[5]);
        // Old stance foot = hip + l (s1, -c1).
        let trailing_foot_velocity = Vector2::new(dxh + l * c1 * dq1p, dyh + l * s1 * dq1p);
        Impact {
            post: State::new(q1 + q2, -q2, dq1p + dq2p, -dq2p),
            impulse_ns,
            trailing_foot_velocity,
        }
    }
}
