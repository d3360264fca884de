//! The architecture of a learned value function: the network shape, the output form, the
//! Seq2seq split of the horizon and the input normalisation. Saved with every checkpoint
//! and in `assets/value.json`, so weights are never read against the wrong layout.

use serde::{Deserialize, Serialize};

use crate::reach::{DOMAIN_HI, DOMAIN_LO};

/// Why a [`ValueArch`] is unusable.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ArchError {
    /// `width`, `layers` or `intervals` is zero.
    #[error("width, layers and intervals must be positive")]
    NonPositiveSize,
    /// The horizon is not a positive finite time (s).
    #[error("horizon must be positive, got {0}")]
    Horizon(f64),
    /// `w0` or `scale` is not finite, or `scale` is not positive.
    #[error("w0 and scale must be finite, scale positive")]
    Scale,
    /// The state normalisation box is empty on some axis.
    #[error("empty state domain")]
    EmptyDomain,
    /// The β range is empty.
    #[error("empty beta range")]
    EmptyBetaRange,
}

/// How the network output becomes a value on sub-interval `k` (anchor `A_k(x)`, the
/// previous sub-interval's value at `t_k`, or `l(x; β)` for `k = 0`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutputForm {
    /// `V = A_k(x) + scale · NN` (DeepReach): the boundary condition is learned (loss h2).
    DeepReach,
    /// `V = A_k(x) + scale · (t - t_k) · NN`: the boundary condition holds exactly.
    ExactBoundary,
}

/// Network shape and value semantics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ValueArch {
    /// Hidden width of every sine layer.
    pub width: usize,
    /// Number of sine layers (the first takes the 6 inputs); a linear output follows.
    pub layers: usize,
    /// Sine frequency `w0` (DeepReach: 30).
    pub w0: f64,
    /// How the network output becomes a value.
    pub form: OutputForm,
    /// Output scale: a value (DeepReach form) or a rate in 1/s (exact-boundary form).
    pub scale: f64,
    /// Horizon `T` (s).
    pub horizon: f64,
    /// Number of Seq2seq sub-intervals `K` (one network each).
    pub intervals: usize,
    /// State normalisation box (reference domain).
    pub domain_lo: [f64; 4],
    /// Upper corner of the state normalisation box (rad, rad/s).
    pub domain_hi: [f64; 4],
    /// Gait range the β input is normalised over.
    pub beta_range: (f64, f64),
}

impl ValueArch {
    /// An architecture with `w0 = 30`, the paper's horizon, 4 sub-intervals and the reference state domain.
    pub fn new(
        width: usize,
        layers: usize,
        form: OutputForm,
        scale: f64,
        beta_range: (f64, f64),
    ) -> Self {
        Self {
            width,
            layers,
            w0: 30.0,
            form,
            scale,
            horizon: crate::paper::HORIZON_S,
            intervals: 4,
            domain_lo: DOMAIN_LO,
            domain_hi: DOMAIN_HI,
            beta_range,
        }
    }

    /// Length of one sub-interval.
    pub fn interval_len(&self) -> f64 {
        self.horizon / self.intervals as f64
    }

    /// Start time `t_k` of sub-interval `k`.
    pub fn interval_start(&self, k: usize) -> f64 {
        k as f64 * self.interval_len()
    }

    /// Sub-interval holding `t` (clamped to `[0, T]`); `t_k` itself belongs to `k - 1`
    /// (`k ≥ 1`) so that the chain is evaluated by the network that ends there.
    pub fn interval_of(&self, t: f64) -> usize {
        let dt = self.interval_len();
        let t = t.clamp(0.0, self.horizon);
        let k = (t / dt).ceil() as usize;
        k.saturating_sub(1).min(self.intervals - 1)
    }

    /// Normalised network input for sub-interval `k`.
    pub fn normalise(&self, k: usize, t: f64, x: &[f64; 4], beta: f64) -> [f32; 6] {
        let dt = self.interval_len();
        let tk = self.interval_start(k);
        let mut z = [0f32; 6];
        z[0] = (2.0 * (t - tk) / dt - 1.0) as f32;
        for j in 0..4 {
            let (lo, hi) = (self.domain_lo[j], self.domain_hi[j]);
            z[1 + j] = (2.0 * (x[j] - lo) / (hi - lo) - 1.0) as f32;
        }
        let (blo, bhi) = self.beta_range;
        z[5] = (2.0 * (beta - blo) / (bhi - blo) - 1.0) as f32;
        z
    }

    /// Whether `x` is finite and inside the state box the networks were trained on.
    pub fn in_domain(&self, x: &[f64; 4]) -> bool {
        (0..4).all(|j| x[j].is_finite() && (self.domain_lo[j]..=self.domain_hi[j]).contains(&x[j]))
    }

    /// `∂z/∂(t, x)` factors: `(2/Δt, 2/(hi_j - lo_j))`.
    pub fn input_scales(&self) -> (f64, [f64; 4]) {
        let sx = std::array::from_fn(|j| 2.0 / (self.domain_hi[j] - self.domain_lo[j]));
        (2.0 / self.interval_len(), sx)
    }

    /// `c(t)` and `c'(t)` with `V = A + c(t) · NN` on sub-interval `k`.
    pub fn coeff(&self, k: usize, t: f64) -> (f64, f64) {
        match self.form {
            OutputForm::DeepReach => (self.scale, 0.0),
            OutputForm::ExactBoundary => (self.scale * (t - self.interval_start(k)), self.scale),
        }
    }

    /// Checks the numbers are usable (positive sizes, finite, a non-empty box).
    pub fn validate(&self) -> Result<(), ArchError> {
        if self.width == 0 || self.layers == 0 || self.intervals == 0 {
            return Err(ArchError::NonPositiveSize);
        }
        if !self.horizon.is_finite() || self.horizon <= 0.0 {
            return Err(ArchError::Horizon(self.horizon));
        }
        if !self.w0.is_finite() || !self.scale.is_finite() || self.scale <= 0.0 {
            return Err(ArchError::Scale);
        }
        if (0..4).any(|j| {
            self.domain_hi[j].partial_cmp(&self.domain_lo[j]) != Some(std::cmp::Ordering::Greater)
        }) {
            return Err(ArchError::EmptyDomain);
        }
        if self.beta_range.1.partial_cmp(&self.beta_range.0) != Some(std::cmp::Ordering::Greater) {
            return Err(ArchError::EmptyBetaRange);
        }
        Ok(())
    }
}
