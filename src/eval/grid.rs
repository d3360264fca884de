//! The paper's test grid: 6,600 initial states.
//!
//! `(q1, q2)` on a regular 12 × 22 grid over `[-0.3, 0.3] × [-1.0, 1.0]` (end points
//! included: spacing 0.6/11 ≈ 0.0545 rad in q1, 2/21 ≈ 0.0952 rad in q2), and at each of
//! those 264 points the 5 × 5 combinations of `dq1 ∈ {-1, -0.5, 0, 0.5, 1}` and
//! `dq2 ∈ {-2.5, -1.25, 0, 1.25, 2.5}`: 264 × 25 = 6,600 states. States with the swing
//! foot below the ground (`l (cos q1 - cos(q1 + q2)) < 0`) are filtered out.

use serde::Serialize;

use crate::walker::{Params, StateBox};

/// The grid's axes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct GridSpec {
    /// The `q1` axis `(lo, hi, n)`: `n` values from `lo` to `hi`, end points included (rad).
    pub q1: (f64, f64, usize),
    /// The `q2` axis `(lo, hi, n)` (rad).
    pub q2: (f64, f64, usize),
    /// The `dq1` axis `(lo, hi, n)` (rad/s).
    pub dq1: (f64, f64, usize),
    /// The `dq2` axis `(lo, hi, n)` (rad/s).
    pub dq2: (f64, f64, usize),
}

impl GridSpec {
    /// 12 × 22 × 5 × 5 = 6,600 over the paper's test domain ([`crate::paper::TEST_DOMAIN_LO`]).
    pub fn paper() -> Self {
        Self::over(&StateBox::PAPER_TEST)
    }

    /// The paper's 12 × 22 × 5 × 5 layout over a walker's test domain (see
    /// [`crate::gait::Library::test_domain`]).
    pub fn over(domain: &StateBox) -> Self {
        let axis = |j: usize, n: usize| (domain.lo[j], domain.hi[j], n);
        Self {
            q1: axis(0, 12),
            q2: axis(1, 22),
            dq1: axis(2, 5),
            dq2: axis(3, 5),
        }
    }

    /// Number of grid states before filtering (the product of the axis counts).
    pub fn total(&self) -> usize {
        self.q1.2 * self.q2.2 * self.dq1.2 * self.dq2.2
    }
}

/// Value `k` of an axis `(lo, hi, n)` (end points included; its middle for `n = 1`).
pub(super) fn linspace((lo, hi, n): (f64, f64, usize), k: usize) -> f64 {
    if n <= 1 {
        0.5 * (lo + hi)
    } else {
        lo + (hi - lo) * k as f64 / (n - 1) as f64
    }
}

/// The filtered states and the (q1, q2) cell of each.
#[derive(Clone, Debug, Serialize)]
pub struct Grid {
    /// The grid's axes.
    pub spec: GridSpec,
    /// The kept states `(q1, q2, dq1, dq2)` (rad, rad/s).
    pub states: Vec<[f64; 4]>,
    /// `(i1, i2)` index of each state's (q1, q2) point.
    pub cells: Vec<(usize, usize)>,
    /// States before filtering.
    pub total: usize,
    /// States removed (swing foot below the ground).
    pub filtered_out: usize,
}

impl Grid {
    /// Builds the grid, dropping states whose swing foot is below the ground.
    pub fn new(spec: GridSpec, params: &Params) -> Self {
        let mut states = Vec::new();
        let mut cells = Vec::new();
        for i1 in 0..spec.q1.2 {
            for i2 in 0..spec.q2.2 {
                let (q1, q2) = (linspace(spec.q1, i1), linspace(spec.q2, i2));
                if params.swing_foot_height(q1, q2) < 0.0 {
                    continue;
                }
                for j1 in 0..spec.dq1.2 {
                    for j2 in 0..spec.dq2.2 {
                        states.push([q1, q2, linspace(spec.dq1, j1), linspace(spec.dq2, j2)]);
                        cells.push((i1, i2));
                    }
                }
            }
        }
        let total = spec.total();
        Self {
            spec,
            filtered_out: total - states.len(),
            states,
            cells,
            total,
        }
    }

    /// The (q1, q2) value of cell `(i1, i2)`.
    pub fn cell_q(&self, i1: usize, i2: usize) -> (f64, f64) {
        (linspace(self.spec.q1, i1), linspace(self.spec.q2, i2))
    }

    /// The first `n` states that `vf` calls inside BRT(β) at its horizon (`V(T) ≤ 0`).
    pub fn inside(
        &self,
        vf: &dyn crate::reach::ValueFunction,
        beta: f64,
        n: usize,
    ) -> Vec<[f64; 4]> {
        let horizon = vf.horizon();
        self.states
            .iter()
            .filter(|x| vf.value(horizon, x, beta) <= 0.0)
            .take(n)
            .copied()
            .collect()
    }

    /// Whether the (q1, q2) point of a cell survived the filter.
    pub fn cell_valid(&self, params: &Params, i1: usize, i2: usize) -> bool {
        let (q1, q2) = self.cell_q(i1, i2);
        params.swing_foot_height(q1, q2) >= 0.0
    }
}
