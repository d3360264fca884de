//! Scoring a value function against a grid: confusion counts of the two BRTs over the grid
//! nodes and on q1–q2 slices, and the slice rasters for pictures.

use super::value::GridValue;
use crate::reach::{ValueFunction, ValueQuery};

/// Counts of nodes by (grid says inside, other says inside).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Confusion {
    /// Inside for both.
    pub both: u64,
    /// Grid inside, other outside (false outside: a safe state missed).
    pub grid_only: u64,
    /// Other inside, grid outside (false inside: the dangerous error).
    pub other_only: u64,
    /// Outside for both.
    pub neither: u64,
}

impl Confusion {
    /// Counts one node with the two verdicts.
    pub fn add(&mut self, grid_inside: bool, other_inside: bool) {
        match (grid_inside, other_inside) {
            (true, true) => self.both += 1,
            (true, false) => self.grid_only += 1,
            (false, true) => self.other_only += 1,
            (false, false) => self.neither += 1,
        }
    }

    /// Number of nodes counted.
    pub fn total(&self) -> u64 {
        self.both + self.grid_only + self.other_only + self.neither
    }

    /// `|G ∩ L| / |G ∪ L|` (1 when both are empty).
    pub fn iou(&self) -> f64 {
        let union = self.both + self.grid_only + self.other_only;
        if union == 0 {
            1.0
        } else {
            self.both as f64 / union as f64
        }
    }

    /// Share of the other's BRT that the grid calls outside, `|L \ G| / |L|`.
    pub fn false_inside_rate(&self) -> f64 {
        ratio(self.other_only, self.both + self.other_only)
    }

    /// Share of the grid's BRT the other misses, `|G \ L| / |G|`.
    pub fn false_outside_rate(&self) -> f64 {
        ratio(self.grid_only, self.both + self.grid_only)
    }
}

fn ratio(a: u64, b: u64) -> f64 {
    if b == 0 { 0.0 } else { a as f64 / b as f64 }
}

/// Values of both functions on a q1–q2 raster at fixed velocities. Pixel `(i, j)` (column
/// `i` along q1, row `j` along q2 from the top = largest q2) is at index `j * width + i`.
#[derive(Clone, Debug)]
pub struct SliceRaster {
    /// Name of the slice.
    pub label: String,
    /// `(dq1, dq2)` of the slice.
    pub velocity: [f64; 2],
    /// Pixels along q1.
    pub width: usize,
    /// Pixels along q2.
    pub height: usize,
    /// `(min, max)` of q1 over the raster (rad).
    pub q1_range: (f64, f64),
    /// `(min, max)` of q2 over the raster (rad).
    pub q2_range: (f64, f64),
    /// Grid value per pixel.
    pub grid: Vec<f64>,
    /// Other value function's value per pixel (empty when none was given).
    pub other: Vec<f64>,
    /// Confusion counts over the pixels (all zero when `other` is empty).
    pub confusion: Confusion,
}

impl SliceRaster {
    /// The state at pixel `(i, j)`.
    pub fn state(&self, i: usize, j: usize) -> [f64; 4] {
        let q1 = self.q1_range.0
            + (self.q1_range.1 - self.q1_range.0) * i as f64 / (self.width - 1).max(1) as f64;
        let q2 = self.q2_range.1
            - (self.q2_range.1 - self.q2_range.0) * j as f64 / (self.height - 1).max(1) as f64;
        [q1, q2, self.velocity[0], self.velocity[1]]
    }
}

/// What [`compare`] measures.
#[derive(Clone, Debug)]
pub struct Comparison {
    /// Time at which both functions were read (s).
    pub t: f64,
    /// Gait parameter β of the grid.
    pub beta: f64,
    /// Every `stride`-th grid node per axis was scored.
    pub stride: usize,
    /// Confusion counts over the scored grid nodes.
    pub whole: Confusion,
    /// The requested q1–q2 slices.
    pub slices: Vec<SliceRaster>,
}

/// How to compare.
#[derive(Clone, Debug)]
pub struct CompareOptions {
    /// Time at which both are read (the grid's horizon by default in the CLI).
    pub t: f64,
    /// Score every `stride`-th node per axis (1: all).
    pub stride: usize,
    /// Slices `(label, (dq1, dq2))`.
    pub slices: Vec<(String, [f64; 2])>,
    /// Raster size of the slices.
    pub raster: (usize, usize),
    /// Queries per call to the other value function.
    pub batch: usize,
}

impl Default for CompareOptions {
    fn default() -> Self {
        Self {
            t: 0.5,
            stride: 1,
            slices: Vec::new(),
            raster: (321, 321),
            batch: 1 << 16,
        }
    }
}

/// Scores `other` against `grid` at time `opts.t` and the grid's β. A state is inside
/// when its value is `<= 0`.
pub fn compare(grid: &GridValue, other: &dyn ValueFunction, opts: &CompareOptions) -> Comparison {
    let beta = grid.beta();
    let axes = grid.axes();
    let stride = opts.stride.max(1);
    let batch = opts.batch.max(1);
    let picked: Vec<usize> = (0..axes.len())
        .filter(|&i| axes.multi_index(i).iter().all(|&m| m % stride == 0))
        .collect();
    let mut whole = Confusion::default();
    for chunk in picked.chunks(batch) {
        let queries: Vec<ValueQuery> = chunk
            .iter()
            .map(|&i| ValueQuery {
                t: opts.t,
                x: axes.node(i),
                beta,
            })
            .collect();
        let theirs = other.values(&queries);
        for (q, v) in queries.iter().zip(theirs) {
            whole.add(grid.at(opts.t, &q.x) <= 0.0, v <= 0.0);
        }
    }
    let slices = opts
        .slices
        .iter()
        .map(|(label, vel)| {
            slice_raster(grid, Some(other), opts.t, label, *vel, opts.raster, batch)
        })
        .collect();
    Comparison {
        t: opts.t,
        beta,
        stride,
        whole,
        slices,
    }
}

/// The q1–q2 raster of `grid` (and of `other`, if given; else `other` stays empty) at
/// velocities `velocity` and time `t`, over the grid's q1–q2 box.
pub fn slice_raster(
    grid: &GridValue,
    other: Option<&dyn ValueFunction>,
    t: f64,
    label: &str,
    velocity: [f64; 2],
    raster: (usize, usize),
    batch: usize,
) -> SliceRaster {
    let axes = grid.axes();
    let (w, h) = (raster.0.max(2), raster.1.max(2));
    let mut r = SliceRaster {
        label: label.to_string(),
        velocity,
        width: w,
        height: h,
        q1_range: (axes.lo[0], axes.hi[0]),
        q2_range: (axes.lo[1], axes.hi[1]),
        grid: Vec::with_capacity(w * h),
        other: Vec::new(),
        confusion: Confusion::default(),
    };
    let states: Vec<[f64; 4]> = (0..h)
        .flat_map(|j| (0..w).map(move |i| (i, j)))
        .map(|(i, j)| r.state(i, j))
        .collect();
    r.grid = states.iter().map(|x| grid.at(t, x)).collect();
    if let Some(other) = other {
        for chunk in states.chunks(batch.max(1)) {
            let queries: Vec<ValueQuery> = chunk
                .iter()
                .map(|x| ValueQuery {
                    t,
                    x: *x,
                    beta: grid.beta(),
                })
                .collect();
            r.other.extend(other.values(&queries));
        }
        let mut c = Confusion::default();
        for (g, o) in r.grid.iter().zip(&r.other) {
            c.add(*g <= 0.0, *o <= 0.0);
        }
        r.confusion = c;
    }
    r
}
