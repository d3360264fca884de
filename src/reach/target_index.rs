//! An exact, faster evaluator of `l(x; β)` for the grid: the orbit samples in weighted
//! coordinates, grouped in runs of 16 consecutive samples with a bounding box each. A query
//! scans the boxes (a lower bound on the distance to every sample in them), searches the
//! nearest box first and then only boxes that could hold a nearer sample. With a cap it
//! stops as soon as every box is provably further than the cap, returning a lower bound
//! above the cap, so `min(l, cap)` is exact.
//!
//! Boxes and samples are stored per coordinate (structure of arrays, padded with empty
//! boxes and far samples), so the scans run four boxes or samples per AVX instruction
//! where the CPU has it. Each box's and sample's squared distance is the same IEEE
//! expression, in the same order, on every path; the minimum over a set does not depend
//! on the order it is taken in, so every path returns the same bits as the plain scalar
//! scan kept as [`TargetIndex::value_capped_reference`].

use crate::reach::Target;

const RUN: usize = 16;
/// Boxes are padded to a multiple of this (the AVX lane count for f64).
const LANES: usize = 4;

/// The orbit of one gait, indexed.
#[derive(Clone, Debug)]
pub struct TargetIndex {
    weights: [f64; 4],
    radius: f64,
    /// Weighted samples `W x_i`.
    samples: Vec<[f64; 4]>,
    /// Box per run: (lo, hi) in weighted coordinates.
    boxes: Vec<([f64; 4], [f64; 4])>,
    /// The samples per coordinate, padded to whole runs with samples at +∞.
    soa: [Vec<f64>; 4],
    /// The boxes' bounds per coordinate, padded to a multiple of [`LANES`] with empty
    /// boxes (lo = +∞, hi = -∞: infinitely far).
    lo: [Vec<f64>; 4],
    hi: [Vec<f64>; 4],
}

impl TargetIndex {
    /// Indexes the orbit samples of `target` with the given weights `W` and tube radius `r`.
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
        let boxes: Vec<([f64; 4], [f64; 4])> = samples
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
        let n_samples = boxes.len() * RUN;
        let soa = std::array::from_fn(|r| {
            let mut v: Vec<f64> = samples.iter().map(|s| s[r]).collect();
            v.resize(n_samples, f64::INFINITY);
            v
        });
        let n_boxes = boxes.len().div_ceil(LANES) * LANES;
        let lo = std::array::from_fn(|r| {
            let mut v: Vec<f64> = boxes.iter().map(|b| b.0[r]).collect();
            v.resize(n_boxes, f64::INFINITY);
            v
        });
        let hi = std::array::from_fn(|r| {
            let mut v: Vec<f64> = boxes.iter().map(|b| b.1[r]).collect();
            v.resize(n_boxes, f64::NEG_INFINITY);
            v
        });
        Self {
            weights,
            radius,
            samples,
            boxes,
            soa,
            lo,
            hi,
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
        // The lane scans assume finite coordinates (a non-finite state takes the scalar
        // scan, whose `max` treats NaN its own way), and stack room for the distances.
        if !y.iter().all(|v| v.is_finite()) || self.lo[0].len() > MAX_BOXES {
            return self.value_capped_reference(x, cap);
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU supports AVX (checked just above).
            return unsafe { self.capped_avx(&y, cap) };
        }
        self.capped_lanes(&y, cap)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn capped_avx(&self, y: &[f64; 4], cap: f64) -> f64 {
        self.capped_lanes(y, cap)
    }

    /// The lane-friendly scan: all box distances in one pass over the coordinate arrays,
    /// four boxes at a time, then the nearest box's run, then the runs whose box could
    /// hold a nearer sample.
    #[inline(always)]
    fn capped_lanes(&self, y: &[f64; 4], cap: f64) -> f64 {
        let n = self.lo[0].len();
        let mut dists = [0.0f64; MAX_BOXES];
        let mut lane_min = [f64::INFINITY; LANES];
        for (c, out) in dists[..n].chunks_exact_mut(LANES).enumerate() {
            let mut acc = [0.0f64; LANES];
            for r in 0..4 {
                let span = c * LANES..(c + 1) * LANES;
                let (Some(lo), Some(hi)) = (self.lo[r].get(span.clone()), self.hi[r].get(span))
                else {
                    return self.value_capped_reference_weighted(y, cap);
                };
                let yr = y[r];
                for j in 0..LANES {
                    // `max(lo - y, y - hi, 0)²`: for finite y the same square as
                    // `box_dist2`'s (a signed zero squares to +0 either way).
                    let a = lo[j] - yr;
                    let b = yr - hi[j];
                    let m = if a > b { a } else { b };
                    let m = if m > 0.0 { m } else { 0.0 };
                    acc[j] += m * m;
                }
            }
            for j in 0..LANES {
                lane_min[j] = if acc[j] < lane_min[j] {
                    acc[j]
                } else {
                    lane_min[j]
                };
            }
            out.copy_from_slice(&acc);
        }
        let dists = &dists[..n];
        let d_min = lane_min.iter().fold(f64::INFINITY, |m, v| m.min(*v));
        // The first box at the minimum, as the scalar scan's strict `<` picks it.
        let k_min = dists.iter().position(|d| *d == d_min).unwrap_or(0);
        let reach = cap + self.radius;
        if reach > 0.0 && d_min > reach * reach {
            return d_min.sqrt() - self.radius;
        }
        let mut best = self.run_min_lanes(y, k_min, f64::INFINITY);
        for (k, d) in dists.iter().enumerate() {
            if k != k_min && *d < best {
                best = self.run_min_lanes(y, k, best);
            }
        }
        best.sqrt() - self.radius
    }

    /// [`run_min`](Self::run_min) over the coordinate arrays, four samples at a time
    /// (padding samples are +∞ away; no distance is NaN for a finite `y`).
    #[inline(always)]
    fn run_min_lanes(&self, y: &[f64; 4], k: usize, best: f64) -> f64 {
        let span = k * RUN..(k + 1) * RUN;
        let (Some(s0), Some(s1), Some(s2), Some(s3)) = (
            self.soa[0].get(span.clone()),
            self.soa[1].get(span.clone()),
            self.soa[2].get(span.clone()),
            self.soa[3].get(span),
        ) else {
            return self.run_min(y, k, best);
        };
        let mut m = [best; LANES];
        for j in 0..RUN.min(s0.len()).min(s1.len()).min(s2.len()).min(s3.len()) {
            // `run_min`'s sum, in its order.
            let d = (y[0] - s0[j]) * (y[0] - s0[j])
                + (y[1] - s1[j]) * (y[1] - s1[j])
                + (y[2] - s2[j]) * (y[2] - s2[j])
                + (y[3] - s3[j]) * (y[3] - s3[j]);
            let l = j % LANES;
            m[l] = if d < m[l] { d } else { m[l] };
        }
        m.iter().fold(best, |a, v| a.min(*v))
    }

    /// [`value_capped`](Self::value_capped) by the plain scalar scan, box by box: the
    /// reference the lane scans are tested and benched against (same bits).
    pub fn value_capped_reference(&self, x: &[f64; 4], cap: f64) -> f64 {
        let y: [f64; 4] = std::array::from_fn(|r| self.weights[r] * x[r]);
        self.value_capped_reference_weighted(&y, cap)
    }

    /// The scalar scan from the weighted state `y`.
    fn value_capped_reference_weighted(&self, y: &[f64; 4], cap: f64) -> f64 {
        let y = *y;
        let (mut k_min, mut d_min) = (0, f64::INFINITY);
        for (k, b) in self.boxes.iter().enumerate() {
            let d = Self::box_dist2(&y, b);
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
            if k != k_min && Self::box_dist2(&y, b) < best {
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

/// Boxes the lane scan keeps on the stack (a gait's orbit has about 500 samples, 32
/// boxes); a larger index takes the scalar scan.
const MAX_BOXES: usize = 64;
