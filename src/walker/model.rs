//! The compass-gait walker's continuous dynamics `D(q) ddq + C(q, dq) dq + G(q) = B u`,
//! kinematics and energies. f64 throughout; state order `(q1, q2, dq1, dq2)`.

use nalgebra::{Matrix2, Vector2, Vector4};
use serde::{Deserialize, Serialize};

use super::trig::{F2, sin_cos_lanes};

/// State `(q1, q2, dq1, dq2)`: stance-leg angle from the downward vertical, swing-leg angle
/// relative to the stance leg, and their rates (rad, rad/s).
pub type State = Vector4<f64>;

/// Physical parameters of the walker (SI units). Defaults are the published model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// Leg length `l` (m).
    pub leg_length_m: f64,
    /// Point mass at the middle of each leg `mL` (kg).
    pub leg_mass_kg: f64,
    /// Point mass at the hip `mH` (kg).
    pub hip_mass_kg: f64,
    /// Gravity (m/s²).
    pub gravity: f64,
    /// Hip torque bound `|u| <= torque_limit_nm` (N m).
    pub torque_limit_nm: f64,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            leg_length_m: 1.0,
            leg_mass_kg: 1.0,
            hip_mass_kg: 1.0,
            gravity: 9.81,
            torque_limit_nm: 4.0,
        }
    }
}

/// The drift and input parts of `ddq = a0(x) + b(x) u` (accelerations only).
#[derive(Clone, Copy, Debug)]
pub struct AccelSplit {
    /// Drift acceleration `a0(x)` of `(q1, q2)` at zero torque (rad/s²).
    pub drift: Vector2<f64>,
    /// Input gain `b(x)`: acceleration of `(q1, q2)` per unit hip torque (rad/s² per N m).
    pub input: Vector2<f64>,
}

impl AccelSplit {
    /// From `(drift, input)` in lanes ([`Params::accel_lanes`]).
    #[inline(always)]
    pub(crate) fn from_lanes(drift: F2, input: F2) -> Self {
        Self {
            drift: Vector2::new(drift.lo(), drift.hi()),
            input: Vector2::new(input.lo(), input.hi()),
        }
    }

    /// `(drift, input)` in lanes.
    #[inline(always)]
    pub(crate) fn lanes(&self) -> (F2, F2) {
        (
            F2::new(self.drift[0], self.drift[1]),
            F2::new(self.input[0], self.input[1]),
        )
    }

    /// The state derivative at `x` (the state this split was computed at) under `u`:
    /// the same operations as [`Params::derivative`], so the same bits.
    #[inline]
    pub fn derivative(&self, x: &State, u: f64) -> State {
        State::new(
            x[2],
            x[3],
            self.drift[0] + self.input[0] * u,
            self.drift[1] + self.input[1] * u,
        )
    }
}

/// An [`AccelSplit`] together with the state it was computed at, so that it can be handed
/// from the controller (π0 needs it for its Lie derivatives) to the integrator (RK4's first
/// stage is the same evaluation) without the risk of using it at another state:
/// [`AccelAt::at`] gives it only for the very state it belongs to.
#[derive(Clone, Copy, Debug)]
pub struct AccelAt {
    x: State,
    split: AccelSplit,
}

impl AccelAt {
    /// The split at `x`, if this is `x`'s: equal by `==`, so a NaN state never matches and a
    /// component's zero sign is not told apart.
    #[inline]
    pub fn at(&self, x: &State) -> Option<&AccelSplit> {
        (self.x == *x).then_some(&self.split)
    }

    /// The split, whatever state is asked about next.
    pub fn split(&self) -> &AccelSplit {
        &self.split
    }
}

impl Params {
    /// Inertia matrix `D(q)`; depends on `q2` only.
    pub fn inertia(&self, q2: f64) -> Matrix2<f64> {
        let (l, ml, mh) = (self.leg_length_m, self.leg_mass_kg, self.hip_mass_kg);
        let c2 = q2.cos();
        let d11 = l * l * (mh + 1.5 * ml - ml * c2);
        let d12 = ml * l * l * (0.25 - 0.5 * c2);
        let d22 = ml * l * l * 0.25;
        Matrix2::new(d11, d12, d12, d22)
    }

    /// Coriolis and centrifugal terms `C(q, dq) dq`.
    pub fn coriolis(&self, x: &State) -> Vector2<f64> {
        let (l, ml) = (self.leg_length_m, self.leg_mass_kg);
        let s2 = x[1].sin();
        let (dq1, dq2) = (x[2], x[3]);
        Vector2::new(
            ml * l * l * s2 * (dq1 * dq2 + 0.5 * dq2 * dq2),
            -0.5 * ml * l * l * s2 * dq1 * dq1,
        )
    }

    /// Gravity terms `G(q)`.
    pub fn gravity_terms(&self, q1: f64, q2: f64) -> Vector2<f64> {
        let (l, ml, mh, g) = (
            self.leg_length_m,
            self.leg_mass_kg,
            self.hip_mass_kg,
            self.gravity,
        );
        let s1 = q1.sin();
        let s12 = (q1 + q2).sin();
        Vector2::new(
            -g * l * ((mh + 1.5 * ml) * s1 - 0.5 * ml * s12),
            0.5 * ml * g * l * s12,
        )
    }

    /// Input matrix `B`: the hip torque acts on the relative angle `q2`.
    pub fn input_matrix(&self) -> Vector2<f64> {
        Vector2::new(0.0, 1.0)
    }

    /// `ddq = drift + input * u`, fused: one `sin_cos` each of `q1` and `q2` (`sin(q1 + q2)`
    /// by the addition formula), both at once in two lanes
    /// ([`super::trig::sin_cos_pair`], the bits of the inlined [`super::trig::sin_cos`]).
    /// This is the simulator's hot path. Always inlined: with a plain `#[inline]` LLVM kept
    /// it out of line in RK4's stages (four call sites in a large function), so each stage
    /// passed its state and its result through memory; inlined, the closed loop under π0
    /// ran 1.10× faster (`benches/against.sh b360f27`), with the same bits.
    #[inline(always)]
    pub fn accel_split(&self, x: &State) -> AccelSplit {
        let (drift, input) = self.accel_lanes(F2::new(x[0], x[1]), F2::new(x[2], x[3]));
        AccelSplit::from_lanes(drift, input)
    }

    /// [`Params::accel_split`] with its state and its result in lanes: the angles
    /// `q = (q1, q2)` and rates `dq = (dq1, dq2)` in, `(drift, input)` out. RK4's stages
    /// ([`super::rk4_from`]) run on this, so that a stage's state stays in two registers.
    #[inline(always)]
    pub(crate) fn accel_lanes(&self, q: F2, dq: F2) -> (F2, F2) {
        let (s, c) = sin_cos_lanes(q);
        self.accel_from_trig(s, c, dq)
    }

    /// The rest of [`Params::accel_lanes`] from `(sin q1, sin q2)` and `(cos q1, cos q2)`.
    #[inline(always)]
    fn accel_from_trig(&self, s: F2, c: F2, dq: F2) -> (F2, F2) {
        let (l, ml, mh, g) = (
            self.leg_length_m,
            self.leg_mass_kg,
            self.hip_mass_kg,
            self.gravity,
        );
        let (s1, s2, c1, c2) = (s.lo(), s.hi(), c.lo(), c.hi());
        let s12 = s1 * c2 + c1 * s2;
        let (dq1, dq2) = (dq.lo(), dq.hi());
        let l2 = l * l;
        let d11 = l2 * (mh + 1.5 * ml - ml * c2);
        let d12 = ml * l2 * (0.25 - 0.5 * c2);
        let d22 = ml * l2 * 0.25;
        let det = d11 * d22 - d12 * d12;
        let rhs1 = -(ml * l2 * s2 * (dq1 * dq2 + 0.5 * dq2 * dq2))
            + g * l * ((mh + 1.5 * ml) * s1 - 0.5 * ml * s12);
        let rhs2 = 0.5 * ml * l2 * s2 * dq1 * dq1 - 0.5 * ml * g * l * s12;
        // D^-1 = [[d22, -d12], [-d12, d11]] / det (one division, four products). The first
        // row's `d22 rhs1 - d12 rhs2` is taken as `d22 rhs1 + (-d12) rhs2`, the same bits
        // (negation is exact and `a - b` is `a + (-b)`), so that both rows are one lane-wise
        // product of each of `rhs1` and `rhs2` and a sum.
        let inv = F2::splat(1.0 / det);
        let column2 = F2::new(-d12, d11);
        let drift = (F2::new(d22, -d12) * F2::splat(rhs1) + column2 * F2::splat(rhs2)) * inv;
        (drift, column2 * inv)
    }

    /// [`Params::accel_split`] with its two `sin_cos` one after the other (scalar): the same
    /// bits. Kept as the reference that `cargo bench --bench walker` measures the two-lane
    /// path against.
    pub fn accel_split_reference(&self, x: &State) -> AccelSplit {
        let (s2, c2) = super::trig::sin_cos(x[1]);
        let (s1, c1) = super::trig::sin_cos(x[0]);
        let (drift, input) =
            self.accel_from_trig(F2::new(s1, s2), F2::new(c1, c2), F2::new(x[2], x[3]));
        AccelSplit::from_lanes(drift, input)
    }

    /// [`Params::accel_split`] at `x`, tagged with `x` (see [`AccelAt`]).
    #[inline]
    pub fn accel_at(&self, x: &State) -> AccelAt {
        AccelAt {
            x: *x,
            split: self.accel_split(x),
        }
    }

    /// Control-affine split of the full state derivative, `dx = f0(x) + g(x) u`.
    pub fn control_affine(&self, x: &State) -> (State, State) {
        let a = self.accel_split(x);
        (
            State::new(x[2], x[3], a.drift[0], a.drift[1]),
            State::new(0.0, 0.0, a.input[0], a.input[1]),
        )
    }

    /// State derivative under a held torque `u` (N m).
    #[inline]
    pub fn derivative(&self, x: &State, u: f64) -> State {
        self.accel_split(x).derivative(x, u)
    }

    /// Hip position with the stance foot at the origin (m).
    pub fn hip_position(&self, q1: f64) -> Vector2<f64> {
        let l = self.leg_length_m;
        Vector2::new(-l * q1.sin(), l * q1.cos())
    }

    /// Swing-foot position with the stance foot at the origin (m).
    pub fn swing_foot_position(&self, q1: f64, q2: f64) -> Vector2<f64> {
        let l = self.leg_length_m;
        self.hip_position(q1) + Vector2::new(l * (q1 + q2).sin(), -l * (q1 + q2).cos())
    }

    /// Swing-foot height above the ground, `l (cos q1 - cos(q1 + q2))` (m).
    pub fn swing_foot_height(&self, q1: f64, q2: f64) -> f64 {
        self.leg_length_m * (q1.cos() - (q1 + q2).cos())
    }

    /// Kinetic energy `dq^T D dq / 2` (J).
    pub fn kinetic_energy(&self, x: &State) -> f64 {
        let dq = Vector2::new(x[2], x[3]);
        0.5 * dq.dot(&(self.inertia(x[1]) * dq))
    }

    /// Potential energy with the ground at zero height (J).
    pub fn potential_energy(&self, q1: f64, q2: f64) -> f64 {
        let (l, ml, mh, g) = (
            self.leg_length_m,
            self.leg_mass_kg,
            self.hip_mass_kg,
            self.gravity,
        );
        g * l * ((mh + 1.5 * ml) * q1.cos() - 0.5 * ml * (q1 + q2).cos())
    }

    /// Total mechanical energy (J).
    pub fn energy(&self, x: &State) -> f64 {
        self.kinetic_energy(x) + self.potential_energy(x[0], x[1])
    }

    /// Angular momentum of the whole robot about a point on the ground `(px, 0)`, with the
    /// stance foot at the origin (kg m²/s, counter-clockwise positive).
    pub fn angular_momentum_about(&self, x: &State, px: f64) -> f64 {
        self.point_masses(x)
            .iter()
            .map(|(m, p, v)| m * ((p[0] - px) * v[1] - p[1] * v[0]))
            .sum()
    }

    /// Total linear momentum (kg m/s).
    pub fn linear_momentum(&self, x: &State) -> Vector2<f64> {
        self.point_masses(x).iter().map(|(m, _, v)| *m * v).sum()
    }

    /// The three point masses: (mass, position, velocity), stance foot at the origin.
    pub fn point_masses(&self, x: &State) -> [(f64, Vector2<f64>, Vector2<f64>); 3] {
        let (l, ml, mh) = (self.leg_length_m, self.leg_mass_kg, self.hip_mass_kg);
        let (q1, q2, dq1, dq2) = (x[0], x[1], x[2], x[3]);
        let (s1, c1) = q1.sin_cos();
        let (s12, c12) = (q1 + q2).sin_cos();
        let hip = Vector2::new(-l * s1, l * c1);
        let hip_v = Vector2::new(-l * c1 * dq1, -l * s1 * dq1);
        let stance = 0.5 * hip;
        let stance_v = 0.5 * hip_v;
        let swing = hip + 0.5 * l * Vector2::new(s12, -c12);
        let swing_v = hip_v + 0.5 * l * (dq1 + dq2) * Vector2::new(c12, s12);
        [
            (ml, stance, stance_v),
            (mh, hip, hip_v),
            (ml, swing, swing_v),
        ]
    }

    /// Jacobian of a point on the robot w.r.t. `(q1, q2)`, with the stance foot fixed.
    /// `along` is the distance from the hip along the named leg (m); `on_stance_leg`
    /// chooses the leg.
    pub fn point_jacobian(
        &self,
        q1: f64,
        q2: f64,
        on_stance_leg: bool,
        along: f64,
    ) -> Matrix2<f64> {
        let l = self.leg_length_m;
        let (s1, c1) = q1.sin_cos();
        let (s12, c12) = (q1 + q2).sin_cos();
        // Hip: (-l s1, l c1); d/dq1 = (-l c1, -l s1).
        let mut jac = Matrix2::new(-l * c1, 0.0, -l * s1, 0.0);
        if on_stance_leg {
            // Point at hip + along (s1, -c1).
            jac[(0, 0)] += along * c1;
            jac[(1, 0)] += along * s1;
        } else {
            // Point at hip + along (s12, -c12).
            jac[(0, 0)] += along * c12;
            jac[(0, 1)] += along * c12;
            jac[(1, 0)] += along * s12;
            jac[(1, 1)] += along * s12;
        }
        jac
    }

    /// Velocity jump from an impulse `impulse_ns` (N s, world frame) applied at a point of
    /// the robot, with the stance foot pinned: `Δdq = D(q)^-1 J(q)^T P`.
    pub fn push_velocity_jump(
        &self,
        x: &State,
        on_stance_leg: bool,
        along: f64,
        impulse_ns: Vector2<f64>,
    ) -> Vector2<f64> {
        let jac = self.point_jacobian(x[0], x[1], on_stance_leg, along);
        let d = self.inertia(x[1]);
        let rhs = jac.transpose() * impulse_ns;
        d.lu().solve(&rhs).unwrap_or_else(Vector2::zeros)
    }

    /// Vertical ground reaction at the stance foot (N) at state `x` with torque `u`:
    /// total weight plus the vertical acceleration of the mass centre.
    pub fn stance_vertical_force(&self, x: &State, u: f64) -> f64 {
        let ddq = {
            let a = self.accel_split(x);
            a.drift + a.input * u
        };
        let (l, ml, mh, g) = (
            self.leg_length_m,
            self.leg_mass_kg,
            self.hip_mass_kg,
            self.gravity,
        );
        let (q1, q2, dq1, dq2) = (x[0], x[1], x[2], x[3]);
        let (s1, c1) = q1.sin_cos();
        let (s12, c12) = (q1 + q2).sin_cos();
        let w12 = dq1 + dq2;
        let dw12 = ddq[0] + ddq[1];
        // Vertical accelerations of the point masses.
        let hip_ay = -l * (c1 * dq1 * dq1 + s1 * ddq[0]);
        let stance_ay = 0.5 * hip_ay;
        let swing_ay = hip_ay + 0.5 * l * (c12 * w12 * w12 + s12 * dw12);
        (mh + 2.0 * ml) * g + mh * hip_ay + ml * stance_ay + ml * swing_ay
    }
}
