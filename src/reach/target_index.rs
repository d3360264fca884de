//! An exact, faster evaluator of `l(x; β)` for the grid: the orbit samples in weighted
//! coordinates, grouped in runs of 16 consecutive samples with a bounding box each. A query
//! scans the boxes (a lower bound on the distance to every sample in them), searches the
//! nearest box first and then only boxes that could hold a nearer sample. With a cap it
//! stops as soon as every box is provably further than the cap, returning a lower bound
//! above the cap, so `min(l, cap)` is exact.

use crate::reach::Target;

const RUN: usize = 16;

/// The orbit of one gait, indexed.
#[derive(Clone, Debug)]
pub struct TargetIndex {
    weights: [f64; 4],
    radius: f64,
    /// Weighted samples `W x_i`.
    samples: Vec<[f64; 4]>,
    /// Box per run: (lo, hi) in weighted coordinates.
    boxes: Vec<([f64; 4], [f64; 4])>,
}

impl TargetIndex {
    pub fn new(target: &Target<'_>, weights: [f64; 4], radius: f64) -> Self {
        Self::from_samples((0..target.len()).map(|k| target.sample(k)), weights, radius)
    }

    /// From the orbit samples of a target (in state coordinates).
    pub fn from_samples(
        orbit: impl IntoIterator<Item = [f64; 4]>,
        weights: [f64; 4],
        radius: f64,
    ) -> Self {
        let samples: Vec<[f64; 4]> = orbit
            .into_iter()
            .map(|s| std::array::from_fn(|r| weights[r] * s[r]))
            .collect();
        let boxes = samples
            .chunks(RUN)
            .map(|run| {
                let mut lo = [f64::INFINITY; 4];
                let mut hi = [f64::NEG_INFINITY; 4];
                for s in run {
                    for r in 0..4 {
                        lo[r] = lo[r].min(s[r]);
                        hi[r] = hi[r].max(s[r]);
                    }
                }
                (lo, hi)
            })
            .collect();
        Self {
            weights,
            radius,
            samples,
            boxes,
        }
    }

    #[inline]
    fn box_dist2(y: &[f64; 4], b: &([f64; 4], [f64; 4])) -> f64 {
        (0..4)
            .map(|r| {
                let d = (b.0[r] - y[r]).max(y[r] - b.1[r]).max(0.0);
                d * d
            })
            .sum()
    }

    #[inline]
    fn run_min(&self, y: &[f64; 4], k: usize, mut best: f64) -> f64 {
        let end = ((k + 1) * RUN).min(self.samples.len());
        for s in &self.samples[k * RUN..end] {
            let d: f64 = (0..4).map(|r| (y[r] - s[r]) * (y[r] - s[r])).sum();
            best = best.min(d);
        }
        best
    }

    /// `l(x)` exactly when it is at most `cap`; otherwise some value above `cap`.
    pub fn value_capped(&self, x: &[f64; 4], cap: f64) -> f64 {
        let y: [f64; 4] = std::array::from_fn(|r| self.weights[r] * x[r]);
        // The box distances of the first pass, kept for the second (a gait's orbit has
        // about 500 samples, 32 boxes; an index with more recomputes them). Small enough
        // that zeroing it costs less than the distances it saves.
        let mut dists = [0.0f64; 64];
        let many = self.boxes.len() > dists.len();
        let (mut k_min, mut d_min) = (0, f64::INFINITY);
        for (k, b) in self.boxes.iter().enumerate() {
            let d = Self::box_dist2(&y, b);
            if !many {
                dists[k] = d;
            }
            if d < d_min {
                d_min = d;
                k_min = k;
            }
        }
        let reach = cap + self.radius;
        if reach > 0.0 && d_min > reach * reach {
            return d_min.sqrt() - self.radius;
        }
        let mut best = self.run_min(&y, k_min, f64::INFINITY);
        for (k, b) in self.boxes.iter().enumerate() {
            let d = if many {
                Self::box_dist2(&y, b)
            } else {
                dists[k]
            };
            if k != k_min && d < best {
                best = self.run_min(&y, k, best);
            }
        }
        best.sqrt() - self.radius
    }

    /// `l(x)` exactly.
    pub fn value(&self, x: &[f64; 4]) -> f64 {
        self.value_capped(x, f64::INFINITY)
    }
}
