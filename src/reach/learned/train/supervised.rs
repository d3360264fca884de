//! Optional supervised term from grid references (`gaitreach grid` files): rows
//! `(t, x, β_g) → V_grid(t, x)` drawn near each grid's BRT and across its box, with the
//! value linear in `t` between the saved times (and `min(l, cap)` at `t = 0`).
//!
//! The grid value is capped (`cap`, only its zero level matters), so a row whose target is
//! the cap only asks `V ≥ cap` (a hinge); every other row asks `V = V_grid`. A sparse file
//! (`gaitreach grid --sparse-below F`) knows only that its unlisted nodes are `≥ F`, so its
//! floor is `F`: rows at it are hinges `V ≥ F`.
//!
//! A file that saved only its horizon (the narrow-band refinement files) supervises `V(T)`
//! alone: its rows are drawn at `t = T`, in the sub-interval that holds `T`. Linear
//! interpolation from `l` at `t = 0` would claim values the file does not hold.

use std::path::Path;

use super::{Result, TrainError};
use rand::Rng;
use rand_pcg::Pcg64;

use crate::reach::grid::{GridFile, GridValue};
use crate::reach::learned::ValueArch;
use crate::reach::learned::target_batch::TargetCache;

/// Where the supervised rows come from.
pub struct GridSupervision {
    grids: Vec<SupGrid>,
    /// Fraction of rows drawn near the BRT (the rest uniform over the grid box).
    near_fraction: f64,
    /// Relative chance of each grid being drawn for a row (empty: equal chances).
    weights: Vec<f64>,
}

struct SupGrid {
    value: GridValue,
    /// Nodes whose value at the last saved time is below the `near` threshold.
    near: Vec<u32>,
    /// Targets at or above this are hinges: the cap, or a sparse file's fill if lower.
    floor: f64,
}

/// Supervised rows for one batch.
#[derive(Clone, Debug, Default)]
pub struct SupRows {
    /// State `(q1, q2, dq1, dq2)` per row (rad, rad/s).
    pub xs: Vec<[f64; 4]>,
    /// Gait β per row (rad).
    pub betas: Vec<f64>,
    /// Time `t` per row (s).
    pub ts: Vec<f64>,
    /// Grid value `V(t, x; β)` per row, capped at the grid's floor.
    pub targets: Vec<f64>,
    /// Each row's floor (a target equal to it is a hinge `V ≥ floor`).
    pub floors: Vec<f64>,
}

impl GridSupervision {
    /// Loads grid files; each must cover the value's horizon and lie in its β range.
    pub fn load(
        paths: &[impl AsRef<Path>],
        arch: &ValueArch,
        near_below: f64,
        near_fraction: f64,
    ) -> Result<Self> {
        if !(0.0..=1.0).contains(&near_fraction) {
            return Err(TrainError::Supervision(format!(
                "sup_near_fraction must be in [0, 1], got {near_fraction}"
            )));
        }
        let mut grids = Vec::new();
        for p in paths {
            let p = p.as_ref();
            let read_err = |source| TrainError::SupervisionRead {
                path: p.to_path_buf(),
                source,
            };
            let file = GridFile::read(p).map_err(read_err)?;
            let value = GridValue::new(file).map_err(read_err)?;
            let h = &value.file.header;
            if (h.horizon - arch.horizon).abs() > 1e-9 {
                return Err(TrainError::Supervision(format!(
                    "grid {} has horizon {} s, the value {} s",
                    p.display(),
                    h.horizon,
                    arch.horizon
                )));
            }
            let (lo, hi) = arch.beta_range;
            if h.beta < lo - 1e-9 || h.beta > hi + 1e-9 {
                return Err(TrainError::Supervision(format!(
                    "grid {} is for β = {}, outside the value's range [{lo}, {hi}]",
                    p.display(),
                    h.beta
                )));
            }
            if h.downsampled.is_some() {
                return Err(TrainError::Supervision(format!(
                    "grid {} is downsampled; supervise with the solver's own output",
                    p.display()
                )));
            }
            let floor = match &h.sparse {
                Some(sp) => (sp.fill as f64).min(h.cap),
                None => h.cap,
            };
            let Some(last) = value.file.values.last() else {
                return Err(TrainError::Supervision(format!(
                    "grid {} has no value blocks; make it again with `gaitreach grid`",
                    p.display()
                )));
            };
            let near_below = near_below.min(floor);
            let near: Vec<u32> = last
                .iter()
                .enumerate()
                .filter(|(_, v)| (**v as f64) < near_below)
                .map(|(i, _)| i as u32)
                .collect();
            grids.push(SupGrid { value, near, floor });
        }
        if grids.is_empty() {
            return Err(TrainError::Supervision("no supervision grids given".into()));
        }
        Ok(Self {
            grids,
            near_fraction,
            weights: Vec::new(),
        })
    }

    /// Draws a row's grid with these relative chances (one per file, in load order; the
    /// default is equal chances). Errors unless there is one finite weight ≥ 0 per grid
    /// and their sum is positive.
    pub fn with_weights(mut self, weights: &[f64]) -> Result<Self> {
        if weights.is_empty() {
            return Ok(self);
        }
        if weights.len() != self.grids.len() {
            return Err(TrainError::Supervision(format!(
                "sup_weights has {} entries for {} supervised grids; give one per file",
                weights.len(),
                self.grids.len()
            )));
        }
        if weights.iter().any(|w| !w.is_finite() || *w < 0.0) || weights.iter().sum::<f64>() <= 0.0
        {
            return Err(TrainError::Supervision(format!(
                "sup_weights must be finite, ≥ 0 and not all 0, got {weights:?}"
            )));
        }
        self.weights = weights.to_vec();
        Ok(self)
    }

    /// Number of supervision grids.
    pub fn len(&self) -> usize {
        self.grids.len()
    }

    /// Whether there are no supervision grids.
    pub fn is_empty(&self) -> bool {
        self.grids.is_empty()
    }

    /// `n` rows with `t ∈ [t0, t0 + tau]`, inside the value's domain.
    pub fn draw(
        &self,
        rng: &mut Pcg64,
        arch: &ValueArch,
        target: &TargetCache,
        t0: f64,
        tau: f64,
        n: usize,
    ) -> SupRows {
        let mut rows = SupRows::default();
        // Grids that can give rows in [t0, t0 + tau]: a horizon-only file only there.
        let eligible: Vec<(&SupGrid, f64)> = self
            .grids
            .iter()
            .enumerate()
            .filter(|(_, g)| match horizon_only(&g.value) {
                Some(t) => t >= t0 - 1e-9 && t <= t0 + tau + 1e-9,
                None => true,
            })
            .map(|(i, g)| (g, self.weights.get(i).copied().unwrap_or(1.0)))
            .filter(|(_, w)| *w > 0.0)
            .collect();
        if eligible.is_empty() {
            return rows;
        }
        let total: f64 = eligible.iter().map(|(_, w)| w).sum();
        let mut tries = 0;
        while rows.xs.len() < n && tries < 20 * n.max(1) {
            tries += 1;
            let g = if self.weights.is_empty() {
                eligible[rng.random_range(0..eligible.len())].0
            } else {
                pick(&eligible, rng.random::<f64>() * total)
            };
            let axes = g.value.axes();
            let h = axes.spacing();
            let x: [f64; 4] = if !g.near.is_empty() && rng.random::<f64>() < self.near_fraction {
                let node = axes.node(g.near[rng.random_range(0..g.near.len())] as usize);
                std::array::from_fn(|j| node[j] + h[j] * (rng.random::<f64>() - 0.5))
            } else {
                let hd = &g.value.file.header;
                std::array::from_fn(|j| rng.random_range(hd.lo[j]..hd.hi[j]))
            };
            if !(0..4).all(|j| x[j] >= arch.domain_lo[j] && x[j] <= arch.domain_hi[j]) {
                continue;
            }
            let beta = g.value.beta();
            let t = horizon_only(&g.value).unwrap_or_else(|| t0 + tau * rng.random::<f64>());
            let Some(v) = grid_value(&g.value, target, t, &x) else {
                continue;
            };
            rows.xs.push(x);
            rows.betas.push(beta);
            rows.ts.push(t);
            rows.targets.push(v.min(g.floor));
            rows.floors.push(g.floor);
        }
        rows
    }
}

/// The grid whose cumulative weight first exceeds `u` (`0 ≤ u < Σ w`).
fn pick<'a>(grids: &[(&'a SupGrid, f64)], mut u: f64) -> &'a SupGrid {
    for (g, w) in grids {
        if u < *w {
            return g;
        }
        u -= w;
    }
    grids[grids.len() - 1].0
}

/// `Some(T)` for a file that saved only its horizon `T`.
fn horizon_only(g: &GridValue) -> Option<f64> {
    match g.file.header.times.as_slice() {
        [t] if (*t - g.file.header.horizon).abs() < 1e-9 => Some(*t),
        _ => None,
    }
}

/// `V_grid(t, x)`: linear in `t` between the saved times, from `min(l, cap)` at `t = 0`.
fn grid_value(g: &GridValue, target: &TargetCache, t: f64, x: &[f64; 4]) -> Option<f64> {
    let times = &g.file.header.times;
    let cap = g.file.header.cap;
    let first = *times.first()?;
    if t >= first || first <= 0.0 {
        return Some(g.at(t, x));
    }
    let l0 = target.value(x, g.beta()).ok()?.min(cap);
    let v1 = g.at_block(0, x);
    let w = t / first;
    Some(l0 + w * (v1 - l0))
}
