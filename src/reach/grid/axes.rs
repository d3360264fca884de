//! A regular tensor grid over a box: node coordinates, row-major indexing (last axis
//! fastest) and the cell + fractions of a point, for multilinear interpolation.

use super::GridError;

/// The nodes of a regular grid: `n[d]` nodes from `lo[d]` to `hi[d]` inclusive on axis `d`.
#[derive(Clone, Debug, PartialEq)]
pub struct Axes<const D: usize> {
    /// Lower end of each axis (first node).
    pub lo: [f64; D],
    /// Upper end of each axis (last node).
    pub hi: [f64; D],
    /// Number of nodes on each axis.
    pub n: [usize; D],
    spacing: [f64; D],
    strides: [usize; D],
    len: usize,
}

impl<const D: usize> Axes<D> {
    /// A grid with at least two nodes per axis and `lo < hi`; at most `u32::MAX - 1` nodes.
    pub fn new(lo: [f64; D], hi: [f64; D], n: [usize; D]) -> Result<Self, GridError> {
        if D == 0 || D > 4 {
            return Err(GridError::Invalid(format!(
                "grids have 1 to 4 axes, not {D}"
            )));
        }
        for d in 0..D {
            if n[d] < 2 {
                return Err(GridError::Invalid(format!(
                    "axis {d} needs at least 2 nodes, has {}",
                    n[d]
                )));
            }
            if !(lo[d].is_finite() && hi[d].is_finite() && lo[d] < hi[d]) {
                return Err(GridError::Invalid(format!(
                    "axis {d}: bounds [{}, {}] must be finite with lo < hi",
                    lo[d], hi[d]
                )));
            }
        }
        let mut strides = [1usize; D];
        let mut len: usize = 1;
        for d in (0..D).rev() {
            strides[d] = len;
            len = len
                .checked_mul(n[d])
                .filter(|&l| l < u32::MAX as usize)
                .ok_or_else(|| GridError::Invalid("too many grid nodes (limit 2^32 - 1)".into()))?;
        }
        let spacing = std::array::from_fn(|d| (hi[d] - lo[d]) / (n[d] - 1) as f64);
        Ok(Self {
            lo,
            hi,
            n,
            spacing,
            strides,
            len,
        })
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the grid has no nodes.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Node spacing per axis.
    pub fn spacing(&self) -> [f64; D] {
        self.spacing
    }

    /// Flat index stride per axis.
    pub fn strides(&self) -> [usize; D] {
        self.strides
    }

    /// The multi-index of flat index `i`.
    #[inline]
    pub fn multi_index(&self, mut i: usize) -> [usize; D] {
        let mut m = [0usize; D];
        for (md, &st) in m.iter_mut().zip(&self.strides) {
            *md = i / st;
            i %= st;
        }
        m
    }

    /// Coordinates of flat node `i`.
    #[inline]
    pub fn node(&self, i: usize) -> [f64; D] {
        let m = self.multi_index(i);
        std::array::from_fn(|d| self.lo[d] + m[d] as f64 * self.spacing[d])
    }

    /// The cell holding `x` (flat index of its lower corner) and the fractions in it, or
    /// `None` when `x` lies outside the box (a relative slack of 1e-9 of a cell is allowed).
    #[inline]
    pub fn locate(&self, x: &[f64; D]) -> Option<(usize, [f64; D])> {
        let mut base = 0usize;
        let mut frac = [0.0; D];
        for d in 0..D {
            let s = (x[d] - self.lo[d]) / self.spacing[d];
            let top = (self.n[d] - 1) as f64;
            // `!(a && b)` also rejects NaN.
            if !(s >= -1e-9 && s <= top + 1e-9) {
                return None;
            }
            let s = s.clamp(0.0, top);
            let i = (s.floor() as usize).min(self.n[d] - 2);
            frac[d] = s - i as f64;
            base += i * self.strides[d];
        }
        Some((base, frac))
    }

    /// Flat offsets of the `2^D` corners of a cell from its lower corner; bit `D-1-d` of
    /// the corner number selects the upper node on axis `d`.
    pub fn corner_offsets(&self) -> Vec<usize> {
        (0..1usize << D)
            .map(|c| {
                (0..D)
                    .filter(|&d| (c >> (D - 1 - d)) & 1 == 1)
                    .map(|d| self.strides[d])
                    .sum()
            })
            .collect()
    }

    /// Multilinear interpolation of node values `v` at `x` (`None` outside the box).
    pub fn interpolate(&self, v: &[f32], x: &[f64; D]) -> Option<f64> {
        let (base, frac) = self.locate(x)?;
        let mut offs = [0usize; 16];
        for (c, o) in offs.iter_mut().enumerate().take(1 << D) {
            *o = (0..D)
                .filter(|&d| (c >> (D - 1 - d)) & 1 == 1)
                .map(|d| self.strides[d])
                .sum();
        }
        Some(lerp_cell::<D>(v, base, &frac, &offs[..1 << D]))
    }
}

/// Multilinear interpolation in the cell at `base`: gathers the corners, then reduces one
/// axis at a time (the last axis first).
#[inline]
pub fn lerp_cell<const D: usize>(v: &[f32], base: usize, frac: &[f64; D], offs: &[usize]) -> f64 {
    let mut buf = [0.0f64; 16];
    let m = 1usize << D;
    for c in 0..m {
        buf[c] = f64::from(v[base + offs[c]]);
    }
    let mut width = m;
    for d in (0..D).rev() {
        width /= 2;
        let f = frac[d];
        for c in 0..width {
            buf[c] = buf[2 * c] + f * (buf[2 * c + 1] - buf[2 * c]);
        }
    }
    buf[0]
}
