//! Rates with Wilson score intervals.

use serde::Serialize;

use crate::control::calibration::Z_95;
pub use crate::control::calibration::wilson;

/// A rate `count / n` with its Wilson 95 % interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Rate {
    /// Number of successes.
    pub count: usize,
    /// Number of trials.
    pub n: usize,
    /// `count / n` (NaN when `n = 0`).
    pub rate: f64,
    /// Wilson 95 % confidence interval `[lo, hi]` of the rate.
    pub ci95: [f64; 2],
}

impl Rate {
    /// The rate of `count` successes in `n` trials, with its Wilson interval.
    pub fn new(count: usize, n: usize) -> Self {
        Self {
            count,
            n,
            rate: if n == 0 {
                f64::NAN
            } else {
                count as f64 / n as f64
            },
            ci95: wilson(count, n, Z_95),
        }
    }

    /// "12.3 % [11.5, 13.1] (812/6600)".
    pub fn pretty(&self) -> String {
        if self.n == 0 {
            return "n/a (0 states)".into();
        }
        format!(
            "{:.2} % [{:.2}, {:.2}] ({}/{})",
            100.0 * self.rate,
            100.0 * self.ci95[0],
            100.0 * self.ci95[1],
            self.count,
            self.n
        )
    }
}
