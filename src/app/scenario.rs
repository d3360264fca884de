//! The paper's experiments as one-click presets: commanded gait sequences (increasing,
//! decreasing, min/max every two steps) and strong pushes while tracking a gait.
//!
//! The paper's second push experiment tracks β1 = 0.1485, outside the shipped library's
//! range [0.072, 0.145]; the preset uses 0.145, the nearest gait we have.

/// A preset experiment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Scenario {
    /// β* from the smallest to the largest gait, one library step per foot strike.
    Increasing,
    /// β* from the largest to the smallest gait, one library step per foot strike.
    Decreasing,
    /// β* jumps between the smallest and the largest gait every two steps.
    MinMaxEveryTwoSteps,
    /// Track β1, then a strong push at mid-stance of step [`PUSH_AFTER_STEPS`].
    StrongPush { beta1: f64 },
}

/// Strike count after which the strong push is applied.
pub const PUSH_AFTER_STEPS: usize = 3;
/// Time into that step at which it is applied (s).
pub const PUSH_AT_T_IN_STEP_S: f64 = 0.12;
/// The strong push: a velocity jump `(Δdq1, Δdq2)` (rad/s). Chosen so π0 on the initial
/// gait falls after it (see `tests/app_harness.rs`).
pub const STRONG_PUSH_DDQ: [f64; 2] = [-0.6, 1.5];

impl Scenario {
    /// The presets of the paper, with labels.
    pub fn presets() -> [(Scenario, &'static str); 5] {
        [
            (Scenario::Increasing, "β increasing"),
            (Scenario::Decreasing, "β decreasing"),
            (Scenario::MinMaxEveryTwoSteps, "β min/max every 2 steps"),
            (
                Scenario::StrongPush { beta1: 0.096 },
                "strong push at β1 = 0.096",
            ),
            (
                Scenario::StrongPush { beta1: 0.145 },
                "strong push at β1 = 0.145 (paper: 0.1485)",
            ),
        ]
    }

    /// The gait to reset to when the scenario starts.
    pub fn start_beta(self, range: (f64, f64)) -> f64 {
        match self {
            Scenario::Increasing => range.0,
            Scenario::Decreasing | Scenario::MinMaxEveryTwoSteps => range.1,
            Scenario::StrongPush { beta1 } => beta1.clamp(range.0, range.1),
        }
    }

    /// β* after `steps` foot strikes since the start, over the library gaits `betas`.
    pub fn desired_beta(self, steps: usize, betas: &[f64]) -> Option<f64> {
        let n = betas.len();
        if n == 0 {
            return None;
        }
        match self {
            Scenario::Increasing => Some(betas[steps.min(n - 1)]),
            Scenario::Decreasing => Some(betas[(n - 1).saturating_sub(steps)]),
            Scenario::MinMaxEveryTwoSteps => Some(if (steps / 2).is_multiple_of(2) {
                betas[n - 1]
            } else {
                betas[0]
            }),
            Scenario::StrongPush { .. } => None,
        }
    }

    /// Whether the sequence has run to its end after `steps` strikes.
    pub fn finished(self, steps: usize, n_gaits: usize) -> bool {
        match self {
            Scenario::Increasing | Scenario::Decreasing => steps >= n_gaits + 3,
            Scenario::MinMaxEveryTwoSteps => steps >= 16,
            Scenario::StrongPush { .. } => steps >= PUSH_AFTER_STEPS + 6,
        }
    }
}
