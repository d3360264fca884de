//! Rates with Wilson score intervals.

use serde::Serialize;

/// A rate `count / n` with its Wilson 95 % interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Rate {
    pub count: usize,
    pub n: usize,
    pub rate: f64,
    pub ci95: [f64; 2],
}

impl Rate {
    pub fn new(count: usize, n: usize) -> Self {
        Self {
            count,
            n,
            rate: if n == 0 {
                f64::NAN
            } else {
                count as f64 / n as f64
            },
            ci95: wilson(count, n, 1.959_963_984_540_054),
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

/// Wilson score interval of `k` successes in `n` trials at normal quantile `z`.
pub fn wilson(k: usize, n: usize, z: f64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let n_f = n as f64;
    let p = k as f64 / n_f;
    let z2 = z * z;
    let den = 1.0 + z2 / n_f;
    let centre = (p + z2 / (2.0 * n_f)) / den;
    let half = z * (p * (1.0 - p) / n_f + z2 / (4.0 * n_f * n_f)).sqrt() / den;
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}
