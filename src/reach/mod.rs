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
    pub t: f64,
    pub x: [f64; 4],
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
}
