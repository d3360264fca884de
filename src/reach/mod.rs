//! Reachability: the exact target function `l(x; β)`, the value-function interface
//! `V(t, x; β)` that controllers and the app consume, and (in submodules) the learned
//! value network and the grid solver.

#[cfg(not(target_arch = "wasm32"))]
pub mod grid;
mod target;
mod target_index;

pub mod learned;
pub use target::{TARGET_RADIUS, TARGET_WEIGHTS, Target, TargetFamily};
pub use target_index::TargetIndex;

/// Lower corner of the reference state domain `(q1, q2, dq1, dq2)`.
pub const DOMAIN_LO: [f64; 4] = [-0.52, -1.04, -4.0, -8.0];
/// Upper corner of the reference state domain.
pub const DOMAIN_HI: [f64; 4] = [0.52, 1.04, 4.0, 8.0];

/// One query of a value function: time `t ∈ [0, T]`, state, gait.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValueQuery {
    /// Time `t ∈ [0, T]` (s).
    pub t: f64,
    /// State `(q1, q2, dq1, dq2)` (rad, rad/s).
    pub x: [f64; 4],
    /// The gait's strike angle β (rad).
    pub beta: f64,
}

/// A value function `V(t, x; β)`, non-increasing in `t`, with `V(0, x; β) = l(x; β)` (up
/// to the model's error); its zero sublevel set at `t = T` is the backward reachable tube
/// of the target of gait β.
pub trait ValueFunction {
    /// The horizon `T` (s).
    fn horizon(&self) -> f64;
    /// The gait range `(β_min, β_max)` it was built for.
    fn beta_range(&self) -> (f64, f64);
    /// Values of a batch of queries, in order.
    fn values(&self, queries: &[ValueQuery]) -> Vec<f64>;
    /// One value.
    fn value(&self, t: f64, x: &[f64; 4], beta: f64) -> f64 {
        self.values(&[ValueQuery { t, x: *x, beta }])
            .first()
            .copied()
            .unwrap_or(f64::INFINITY)
    }
    /// The time to reach: the smallest `t ∈ [0, T]` with `V(t, x; β) ≤ 0`, by bisection to
    /// `tol_s` ([`first_time_inside`]); `T` if `V(T, x; β) > 0`. Implementations may cache
    /// what does not depend on `t` (the learned chain's anchors), with the same result.
    fn time_to_reach(&self, x: &[f64; 4], beta: f64, tol_s: f64) -> f64 {
        first_time_inside(|t| self.value(t, x, beta), self.horizon(), tol_s)
    }
    /// `V(T, x; β)` and, where it is finite and ≤ 0, the time to reach
    /// ([`Self::time_to_reach`]): what a decision or a history sample needs. The same
    /// values as the two calls; implementations may share their work (the learned chain).
    fn value_and_time_to_reach(&self, x: &[f64; 4], beta: f64, tol_s: f64) -> (f64, Option<f64>) {
        let v = self.value(self.horizon(), x, beta);
        let ttr = (v.is_finite() && v <= 0.0).then(|| self.time_to_reach(x, beta, tol_s));
        (v, ttr)
    }
}

/// Smallest `t ∈ [0, T]` with `v(t) ≤ 0` for a non-increasing `v`, by bisection to `tol_s`
/// (at least 1e-9 s): `T` if `v(T) > 0`, `0` if `v(0) ≤ 0`; non-finite values count as
/// outside. The one time-to-reach rule of the controllers, the app and the CLI.
pub fn first_time_inside(v: impl Fn(f64) -> f64, horizon: f64, tol_s: f64) -> f64 {
    let inside = |t: f64| {
        let x = v(t);
        x.is_finite() && x <= 0.0
    };
    if !inside(horizon) {
        return horizon;
    }
    if inside(0.0) {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0, horizon);
    while hi - lo > tol_s.max(1e-9) {
        let mid = 0.5 * (lo + hi);
        if inside(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}
