//! Pushes: the velocity jump of an impulse at a point of a leg, applying one (the user's
//! drag or a scenario's scripted jump) and previewing what one would do.

use nalgebra::Vector2;

use super::SimHarness;
use super::value::Feasibility;
use crate::control::switching::values_at_horizon;

/// An impulse applied at a point of the robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PushSpec {
    /// On the stance leg (else the swing leg); the hip is `along_m = 0`.
    pub on_stance_leg: bool,
    /// Distance from the hip along the leg (m).
    pub along_m: f64,
    /// Impulse in the world frame (N s), x forward, y up.
    pub impulse_ns: [f64; 2],
}

/// A push that was applied, with the state before and after.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PushRecord {
    /// Simulated time of the push (s).
    pub t: f64,
    /// The impulse that made it; `None` for a scenario's scripted velocity jump.
    pub spec: Option<PushSpec>,
    /// State before the push (rad, rad/s).
    pub x_before: [f64; 4],
    /// Velocity jump `(Δdq1, Δdq2)` (rad/s).
    pub ddq: [f64; 2],
    /// State after the push (rad, rad/s).
    pub x_after: [f64; 4],
}

/// What a push would do, before it is applied.
#[derive(Clone, Debug, PartialEq)]
pub struct PushPreview {
    /// Velocity jump `(Δdq1, Δdq2)` the push would cause (rad/s).
    pub ddq: [f64; 2],
    /// State `x⁺` right after the push (rad, rad/s).
    pub x_plus: [f64; 4],
    /// `V(T, x⁺; β*)` and `δ(β*)`, when a value model is loaded.
    pub value_at_desired: Option<(f64, f64)>,
    /// `(β, V(T, x⁺; β), feasible)` over the library's gaits, when a value model is loaded.
    pub feasible: Vec<(f64, f64, bool)>,
}

impl SimHarness {
    /// The last push applied since the last reset, if any.
    pub fn last_push(&self) -> Option<PushRecord> {
        self.last_push
    }

    /// Pushes applied since the last reset.
    pub fn pushes_applied(&self) -> usize {
        self.pushes_applied
    }

    /// The velocity jump of a push at the current state: `Δdq = D(q)⁻¹ J(q)ᵀ P`, with `J` the
    /// Jacobian of the grabbed point (stance foot pinned) and `P` the impulse. Zero for a
    /// non-finite impulse or grab point.
    pub fn push_velocity_jump(&self, spec: &PushSpec) -> [f64; 2] {
        let p = spec.impulse_ns;
        if !(p[0].is_finite() && p[1].is_finite() && spec.along_m.is_finite()) {
            return [0.0, 0.0];
        }
        let along = spec.along_m.clamp(0.0, self.sim.params.leg_length_m);
        let d = self.sim.params.push_velocity_jump(
            &self.sim.x,
            spec.on_stance_leg,
            along,
            Vector2::new(p[0], p[1]),
        );
        if d.iter().all(|v| v.is_finite()) {
            [d[0], d[1]]
        } else {
            [0.0, 0.0]
        }
    }

    /// The user's push: its velocity jump, applied now (not after a fall).
    pub(super) fn push(&mut self, spec: PushSpec) {
        if self.sim.fall.is_some() {
            return;
        }
        let ddq = self.push_velocity_jump(&spec);
        self.apply_jump(Some(spec), ddq);
        self.record_sample();
        self.refresh_feasibility();
        self.feasibility_at_push = self.feasibility.clone();
    }

    /// The feasible-set snapshot taken at the last push's `x⁺` (what the panel showed right
    /// after it, before the walker moved on).
    pub fn feasibility_at_push(&self) -> Option<&Feasibility> {
        self.feasibility_at_push.as_ref()
    }

    /// Applies a velocity jump now and records it; the plots open a new segment.
    pub(super) fn apply_jump(&mut self, spec: Option<PushSpec>, ddq: [f64; 2]) {
        let before: [f64; 4] = self.sim.x.into();
        self.segment += 1;
        self.sim.apply_velocity_jump(Vector2::new(ddq[0], ddq[1]));
        self.last_push = Some(PushRecord {
            t: self.sim.t,
            spec,
            x_before: before,
            ddq,
            x_after: self.sim.x.into(),
        });
        self.pushes_applied += 1;
    }

    /// What the push would do, evaluated on the current state without changing anything.
    pub fn preview_push(&self, spec: &PushSpec) -> PushPreview {
        let ddq = self.push_velocity_jump(spec);
        let mut x_plus: [f64; 4] = self.sim.x.into();
        x_plus[2] += ddq[0];
        x_plus[3] += ddq[1];
        let mut out = PushPreview {
            ddq,
            x_plus,
            value_at_desired: None,
            feasible: Vec::new(),
        };
        let Some(vm) = &self.value else {
            return out;
        };
        // The library's gaits, the candidates of gait switching: the set the feasibility
        // panel shows right after the push, computed the same way.
        let n = self.betas.len();
        let mut betas = self.betas.clone();
        betas.push(self.beta_star);
        let values = values_at_horizon(vm.function.as_ref(), &x_plus, &betas);
        if values.len() != betas.len() {
            return out;
        }
        out.feasible = betas[..n]
            .iter()
            .zip(&values)
            .map(|(&b, &v)| (b, v, v.is_finite() && v <= vm.delta(b)))
            .collect();
        out.value_at_desired = Some((values[n], vm.delta(self.beta_star)));
        out
    }
}
