//! The exact target function `l(x; β) = min_i ||W (x - x_i(β))|| - r` over the samples of
//! the closed-loop orbit of gait β (interpolated between library gaits), with its gradient.
//!
//! Speed: along every library orbit `q1` decreases strictly (checked at construction), so
//! the blended orbit is sorted by its first weighted coordinate. A query binary-searches
//! its `q1` and walks outwards while `w1 |q1 - q1_i|` (a lower bound of the distance) is
//! below the best distance found: exact, and O(log n + a few) per query. Orbit samples are
//! blended lazily, so a batch with a different β per sample costs nothing extra.

use crate::gait::{Library, LibraryError};

/// `W = diag(7.692, 7.692, 2, 1)`: tube radii of ~0.026 rad in q1, q2, 0.1 rad/s in dq1,
/// 0.2 rad/s in dq2.
pub const TARGET_WEIGHTS: [f64; 4] = [7.692, 7.692, 2.0, 1.0];
/// Radius `r` of the tube in weighted units.
pub const TARGET_RADIUS: f64 = 0.2;

/// `l(x; β)` for every β of a library.
#[derive(Clone, Debug)]
pub struct TargetFamily {
    lib: Library,
    /// Whether every library orbit has strictly decreasing `q1` (enables the fast search).
    sorted: bool,
    /// Per-coordinate weights `W` of the distance (default [`TARGET_WEIGHTS`]).
    pub weights: [f64; 4],
    /// Tube radius `r` in weighted units (default [`TARGET_RADIUS`]).
    pub radius: f64,
}

/// The target of one β: a lazy view of the blended orbit.
#[derive(Clone, Copy, Debug)]
pub struct Target<'a> {
    fam: &'a TargetFamily,
    i: usize,
    j: usize,
    w: f64,
    n: usize,
}

impl TargetFamily {
    /// The target family of `lib`, with the default weights and radius.
    pub fn new(lib: Library) -> Self {
        let sorted = lib.orbits_decrease_in_q1();
        Self {
            lib,
            sorted,
            weights: TARGET_WEIGHTS,
            radius: TARGET_RADIUS,
        }
    }

    /// The gait library the targets are built from.
    pub fn library(&self) -> &Library {
        &self.lib
    }

    /// Whether queries use the sorted search (else brute force; both exact).
    pub fn is_sorted(&self) -> bool {
        self.sorted
    }

    /// The target of gait β.
    pub fn at(&self, beta: f64) -> Result<Target<'_>, LibraryError> {
        let (i, j, w) = self.lib.bracket(beta)?;
        let n = self.lib.orbit_len(i, j, w);
        Ok(Target {
            fam: self,
            i,
            j,
            w,
            n,
        })
    }

    /// `l(x; β)`.
    pub fn value(&self, x: &[f64; 4], beta: f64) -> Result<f64, LibraryError> {
        Ok(self.at(beta)?.value(x))
    }

    /// `l(x; β)` and `∇ₓ l`.
    pub fn value_grad(&self, x: &[f64; 4], beta: f64) -> Result<(f64, [f64; 4]), LibraryError> {
        Ok(self.at(beta)?.value_grad(x))
    }
}

impl Target<'_> {
    /// Number of orbit samples.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the orbit has no samples.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Orbit sample `k`.
    #[inline]
    pub fn sample(&self, k: usize) -> [f64; 4] {
        self.fam.lib.orbit_sample(self.i, self.j, self.w, self.n, k)
    }

    #[inline]
    fn dist2(&self, x: &[f64; 4], s: &[f64; 4]) -> f64 {
        let w = &self.fam.weights;
        (0..4).map(|r| (w[r] * (x[r] - s[r])).powi(2)).sum()
    }

    /// Index of the nearest sample in the weighted norm and its squared distance.
    pub fn nearest(&self, x: &[f64; 4]) -> (usize, f64) {
        if !self.fam.sorted {
            return self.nearest_brute_force(x);
        }
        let w1 = self.fam.weights[0];
        // q1 decreases with k: find the first k with q1_k <= x[0].
        let (mut lo, mut hi) = (0usize, self.n);
        while lo < hi {
            let mid = (lo + hi) / 2;
            if self.sample(mid)[0] > x[0] {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        let start = lo.min(self.n - 1);
        let mut best = (start, self.dist2(x, &self.sample(start)));
        // Walk down (larger q1) and up (smaller q1) while the bound allows.
        let mut k = start;
        while k > 0 {
            k -= 1;
            let s = self.sample(k);
            let gap = w1 * (s[0] - x[0]);
            if gap > 0.0 && gap * gap >= best.1 {
                break;
            }
            let d = self.dist2(x, &s);
            if d < best.1 {
                best = (k, d);
            }
        }
        for k in start + 1..self.n {
            let s = self.sample(k);
            let gap = w1 * (x[0] - s[0]);
            if gap > 0.0 && gap * gap >= best.1 {
                break;
            }
            let d = self.dist2(x, &s);
            if d < best.1 {
                best = (k, d);
            }
        }
        best
    }

    /// Reference implementation: every sample.
    pub fn nearest_brute_force(&self, x: &[f64; 4]) -> (usize, f64) {
        (0..self.n)
            .map(|k| (k, self.dist2(x, &self.sample(k))))
            .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a })
    }

    /// `l(x; β)`.
    pub fn value(&self, x: &[f64; 4]) -> f64 {
        self.nearest(x).1.sqrt() - self.fam.radius
    }

    /// `l(x; β)` and its gradient `Wᵀ W (x - x_i) / ||W (x - x_i)||` (zero at a sample).
    pub fn value_grad(&self, x: &[f64; 4]) -> (f64, [f64; 4]) {
        let (k, d2) = self.nearest(x);
        let d = d2.sqrt();
        let s = self.sample(k);
        let w = &self.fam.weights;
        let g = if d > 0.0 {
            std::array::from_fn(|r| w[r] * w[r] * (x[r] - s[r]) / d)
        } else {
            [0.0; 4]
        };
        (d - self.fam.radius, g)
    }
}
