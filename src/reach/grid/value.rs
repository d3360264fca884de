//! A 4-D grid file as a [`ValueFunction`]: multilinear in `x`, linear in `t` between the
//! saved times (clamped at both ends), for the grid's own β only.

use super::axes::Axes;
use super::file::{GridFile, GridFileError};
use crate::reach::{ValueFunction, ValueQuery};

/// A grid value function of the walker.
#[derive(Clone, Debug)]
pub struct GridValue {
    /// The grid file the values are read from.
    pub file: GridFile,
    axes: Axes<4>,
}

impl GridValue {
    /// Needs a 4-axis grid.
    pub fn new(file: GridFile) -> Result<Self, GridFileError> {
        file.validate()?;
        let h = &file.header;
        if h.shape.len() != 4 {
            return Err(GridFileError::Inconsistent(format!(
                "a walker grid has 4 axes, this one {}",
                h.shape.len()
            )));
        }
        let arr = |v: &[f64]| [v[0], v[1], v[2], v[3]];
        let axes = Axes::new(
            arr(&h.lo),
            arr(&h.hi),
            [h.shape[0], h.shape[1], h.shape[2], h.shape[3]],
        )
        .map_err(|e| GridFileError::Inconsistent(e.to_string()))?;
        Ok(Self { file, axes })
    }

    /// The grid's node axes.
    pub fn axes(&self) -> &Axes<4> {
        &self.axes
    }

    /// Gait parameter β the grid was solved for.
    pub fn beta(&self) -> f64 {
        self.file.header.beta
    }

    /// The value at the saved time `k`, `cap` outside the box.
    pub fn at_block(&self, k: usize, x: &[f64; 4]) -> f64 {
        let cap = self.file.header.cap;
        let Some(block) = self.file.values.get(k) else {
            return cap;
        };
        self.axes.interpolate(block, x).unwrap_or(cap)
    }

    /// `V(t, x)`.
    pub fn at(&self, t: f64, x: &[f64; 4]) -> f64 {
        let times = &self.file.header.times;
        let k = times.partition_point(|&s| s < t);
        if k == 0 {
            return self.at_block(0, x);
        }
        if k >= times.len() {
            return self.at_block(times.len() - 1, x);
        }
        let (t0, t1) = (times[k - 1], times[k]);
        let w = (t - t0) / (t1 - t0);
        let (a, b) = (self.at_block(k - 1, x), self.at_block(k, x));
        a + w * (b - a)
    }
}

impl ValueFunction for GridValue {
    fn horizon(&self) -> f64 {
        self.file.header.horizon
    }

    fn beta_range(&self) -> (f64, f64) {
        (self.beta(), self.beta())
    }

    fn values(&self, queries: &[ValueQuery]) -> Vec<f64> {
        queries.iter().map(|q| self.at(q.t, &q.x)).collect()
    }
}
