//! The semi-Lagrangian dynamic-programming solver on exact characteristics.
//!
//! For a DP step `Δ` and a finite control set `U`, the reach value obeys
//!
//! `V(t+Δ, x) = min_{u ∈ U} min( min_{s ∈ [0, Δ]} l(φ_u(s; x)), V(t, φ_u(Δ; x)) )`,
//!
//! where `φ_u` is the system's own flow under the held control `u` (for the walker: RK4 with
//! the foot strikes located and the impact map applied, so the hybrid remap
//! `V(x⁻) = V(Δ(x⁻))` holds along every characteristic). The flows do not depend on `t`, so
//! they are computed once ("setup") and stored compactly: per node and control the cell of
//! the end point (u32) and its fractions (u16 each, 1/65535 of a cell); per node the minimum
//! of `l` along its characteristics (f32, capped). Each DP step is then a gather with
//! multilinear interpolation. Values are capped at `cap` (default 1): only the zero level
//! set matters, and the cap keeps far-away values from leaking through the interpolation.
//! A characteristic that falls (system says so) or ends outside the box contributes `+∞`
//! (that control is not available from there), so the box boundary is absorbing-outside.
//!
//! Narrow band ([`SolveOptions::active`]): fine grids are mostly far from the target, where
//! the value sits at the cap. Solving only a listed set of nodes (picked from a coarser
//! grid) stores characteristics for those alone; the rest read `cap`, which can only raise
//! values, so the banded BRT is inside the full one and equals it when the band holds every
//! node that ever drops below the cap.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use rayon::prelude::*;

use super::GridError;
use super::axes::{Axes, lerp_cell};

/// The minimum of `l` along a characteristic and where it ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Characteristic<const D: usize> {
    /// End point after `Δ`, or `None` when the system fell on the way.
    pub end: Option<[f64; D]>,
    /// `min(cap, min_s l(φ(s)))`, including the start point.
    pub l_min: f64,
}

/// A dynamical system with a target, as the solver sees it.
pub trait System<const D: usize>: Sync {
    /// The finite control set (bang-bang plus zero, typically).
    fn controls(&self) -> &[f64];
    /// The target function `l(x)`; the target is `{l <= 0}`.
    fn target(&self, x: &[f64; D]) -> f64;
    /// `l(x)` where it is at most `cap`, else any value above `cap` (a cheaper bound).
    fn target_capped(&self, x: &[f64; D], cap: f64) -> f64 {
        let _ = cap;
        self.target(x)
    }
    /// The characteristic from `x` (where `target_capped(x, cap) = l0`) under the held
    /// control `u` for `dt` seconds. Only `min(l, cap)` is needed, which lets the system
    /// skip exact `l` evaluations far away.
    fn characteristic(&self, x: &[f64; D], l0: f64, u: f64, dt: f64, cap: f64)
    -> Characteristic<D>;
    /// Number of actions per DP step: by default one per control, held over the step; a
    /// system may offer control *sequences* (switching inside the step) instead.
    fn actions(&self) -> usize {
        self.controls().len()
    }
    /// The characteristic of action `a` (`a < actions()`); by default control `a` held.
    fn action_characteristic(
        &self,
        x: &[f64; D],
        l0: f64,
        a: usize,
        dt: f64,
        cap: f64,
    ) -> Characteristic<D> {
        let u = self.controls().get(a).copied().unwrap_or(0.0);
        self.characteristic(x, l0, u, dt, cap)
    }
}

/// Solver settings.
#[derive(Clone, Debug, PartialEq)]
pub struct SolveOptions {
    /// DP step `Δ` (s).
    pub dt: f64,
    /// Horizon `T` (s); rounded to a whole number of steps.
    pub horizon: f64,
    /// Values are capped at this (only the zero level set is of interest).
    pub cap: f64,
    /// Times at which to keep the value (rounded to steps); the horizon is always kept.
    pub save_times: Vec<f64>,
    /// A narrow band: the flat indices (strictly increasing) of the only nodes whose
    /// characteristics are computed and whose values are updated; every other node reads
    /// `cap` at all times. `None`: every node. Reading `cap` where the full solve would
    /// find less can only raise values, so a banded BRT is inside the full one (the same
    /// inner estimate, never an outer one); with a band that holds every node whose value
    /// ever drops below `cap` the two agree exactly.
    pub active: Option<Vec<u32>>,
}

impl Default for SolveOptions {
    fn default() -> Self {
        Self {
            dt: 0.05,
            horizon: crate::paper::HORIZON_S,
            cap: 1.0,
            save_times: Vec::new(),
            active: None,
        }
    }
}

/// What the solver reports while it runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolveProgress {
    /// Characteristics computed for `done` of `total` nodes.
    Setup {
        /// Nodes done.
        done: usize,
        /// Nodes in all.
        total: usize,
    },
    /// `done` of `total` DP steps taken.
    Step {
        /// Steps done.
        done: usize,
        /// Steps in all.
        total: usize,
    },
}

/// Where the time went and what the characteristics did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SolveStats {
    /// Number of grid nodes.
    pub nodes: usize,
    /// Nodes whose characteristics were computed (`nodes` without a band).
    pub active_nodes: usize,
    /// Number of DP steps taken.
    pub steps: usize,
    /// Wall time of the characteristics (s).
    pub setup_s: f64,
    /// Wall time of all DP steps (s).
    pub dp_s: f64,
    /// Fraction of (node, control) characteristics that fell.
    pub fallen_fraction: f64,
    /// Fraction that ended outside the box.
    pub outside_fraction: f64,
    /// Bytes held by the stored characteristics.
    pub characteristic_bytes: usize,
}

/// The value at the saved times.
#[derive(Clone, Debug)]
pub struct Solution<const D: usize> {
    /// The grid the values live on.
    pub axes: Axes<D>,
    /// Saved times, increasing; the last is the horizon.
    pub times: Vec<f64>,
    /// `values[k]` is `V(times[k], ·)` over the nodes (row-major, last axis fastest).
    pub values: Vec<Vec<f32>>,
    /// Timings and characteristic statistics of the solve.
    pub stats: SolveStats,
}

impl<const D: usize> Solution<D> {
    /// The value at the horizon.
    pub fn final_values(&self) -> &[f32] {
        self.values.last().map(Vec::as_slice).unwrap_or(&[])
    }

    /// Number of nodes with `V(T) <= 0` (inside the BRT).
    pub fn nodes_inside(&self) -> usize {
        self.final_values().iter().filter(|&&v| v <= 0.0).count()
    }
}

/// End cell of one (node, control) characteristic; `base == u32::MAX` means unavailable.
#[derive(Clone, Copy, Debug)]
struct Foot<const D: usize> {
    base: u32,
    frac: [u16; D],
}

impl<const D: usize> Foot<D> {
    const NONE: Self = Self {
        base: u32::MAX,
        frac: [0; D],
    };
}

const CHUNK: usize = 1024;

/// Number of DP steps for a horizon, and the steps at which values are saved.
fn schedule(opts: &SolveOptions) -> Result<(usize, Vec<usize>), GridError> {
    if !(opts.dt.is_finite() && opts.dt > 0.0) {
        return Err(GridError::Invalid(format!(
            "dt = {} must be positive",
            opts.dt
        )));
    }
    if !(opts.horizon.is_finite() && opts.horizon >= 0.0) {
        return Err(GridError::Invalid(format!(
            "horizon = {} must be non-negative",
            opts.horizon
        )));
    }
    if !(opts.cap.is_finite() && opts.cap > 0.0) {
        return Err(GridError::Invalid(format!(
            "cap = {} must be positive",
            opts.cap
        )));
    }
    let steps = (opts.horizon / opts.dt).round() as usize;
    if ((steps as f64) * opts.dt - opts.horizon).abs() > 1e-6 * opts.dt.max(1.0) {
        return Err(GridError::Invalid(format!(
            "horizon {} is not a whole number of steps of {}",
            opts.horizon, opts.dt
        )));
    }
    let mut saved: Vec<usize> = opts
        .save_times
        .iter()
        .filter(|t| t.is_finite() && **t >= 0.0)
        .map(|t| ((t / opts.dt).round() as usize).min(steps))
        .collect();
    saved.push(steps);
    saved.sort_unstable();
    saved.dedup();
    Ok((steps, saved))
}

/// Solves the reach problem of `system` on `axes`. `progress` is called from worker
/// threads, often: keep it cheap.
pub fn solve<const D: usize, S: System<D>>(
    system: &S,
    axes: &Axes<D>,
    opts: &SolveOptions,
    progress: &(dyn Fn(SolveProgress) + Sync),
) -> Result<Solution<D>, GridError> {
    let (steps, saved) = schedule(opts)?;
    let m = system.actions();
    if m == 0 {
        return Err(GridError::Invalid("the control set is empty".into()));
    }
    let n = axes.len();
    let cap = opts.cap;
    let active = opts.active.as_deref();
    if let Some(a) = active
        && (a.windows(2).any(|w| w[0] >= w[1]) || a.last().is_some_and(|&i| i as usize >= n))
    {
        return Err(GridError::Invalid(format!(
            "the band must list distinct node indices below {n}, in increasing order"
        )));
    }
    // Node of the k-th computed entry.
    let node_of = |k: usize| active.map_or(k, |a| a[k] as usize);
    let na = active.map_or(n, <[u32]>::len);
    let t0 = Instant::now();

    // Setup: the characteristics of every computed node. `v` holds all nodes; a node
    // outside the band stays at `cap`.
    let mut l_min = vec![0.0f32; na];
    let mut v0 = vec![0.0f32; na];
    let mut feet = vec![Foot::<D>::NONE; na * m];
    let done = AtomicUsize::new(0);
    let fallen = AtomicUsize::new(0);
    let outside = AtomicUsize::new(0);
    progress(SolveProgress::Setup { done: 0, total: na });
    l_min
        .par_chunks_mut(CHUNK)
        .zip(feet.par_chunks_mut(CHUNK * m))
        .zip(v0.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(c, ((lm, ft), v0))| {
            let (mut nf, mut no) = (0, 0);
            for (j, l_out) in lm.iter_mut().enumerate() {
                let x = axes.node(node_of(c * CHUNK + j));
                let l0 = system.target_capped(&x, cap);
                v0[j] = cap.min(l0) as f32;
                let mut best = cap.min(l0);
                for k in 0..m {
                    let ch = system.action_characteristic(&x, l0, k, opts.dt, cap);
                    best = best.min(ch.l_min);
                    let foot = match ch.end {
                        None => {
                            nf += 1;
                            Foot::NONE
                        }
                        Some(e) => match axes.locate(&e) {
                            None => {
                                no += 1;
                                Foot::NONE
                            }
                            Some((base, frac)) => Foot {
                                base: base as u32,
                                frac: frac.map(|f| (f * 65535.0).round() as u16),
                            },
                        },
                    };
                    ft[j * m + k] = foot;
                }
                *l_out = best as f32;
            }
            fallen.fetch_add(nf, Ordering::Relaxed);
            outside.fetch_add(no, Ordering::Relaxed);
            let d = done.fetch_add(lm.len(), Ordering::Relaxed) + lm.len();
            progress(SolveProgress::Setup { done: d, total: na });
        });
    let mut v = match active {
        None => v0,
        Some(a) => {
            let mut full = vec![cap as f32; n];
            for (&i, &x) in a.iter().zip(&v0) {
                full[i as usize] = x;
            }
            drop(v0);
            full
        }
    };
    let setup_s = t0.elapsed().as_secs_f64();

    // DP: V_0 = min(l, cap) at the nodes; V_{k+1} = min(l_min, min_u V_k(end_u)). The new
    // values of the computed nodes go to `next` (one per computed node), then into `v`.
    let t1 = Instant::now();
    let offs = axes.corner_offsets();
    let mut next = vec![0.0f32; na];
    let mut times = Vec::new();
    let mut values = Vec::new();
    if saved.first() == Some(&0) {
        times.push(0.0);
        values.push(v.clone());
    }
    progress(SolveProgress::Step {
        done: 0,
        total: steps,
    });
    for step in 1..=steps {
        next.par_chunks_mut(CHUNK).enumerate().for_each(|(c, out)| {
            for (j, o) in out.iter_mut().enumerate() {
                let k = c * CHUNK + j;
                let mut best = l_min[k];
                for foot in &feet[k * m..(k + 1) * m] {
                    if foot.base == u32::MAX {
                        continue;
                    }
                    let frac = foot.frac.map(|q| f64::from(q) / 65535.0);
                    let val = lerp_cell::<D>(&v, foot.base as usize, &frac, &offs) as f32;
                    best = best.min(val);
                }
                *o = best;
            }
        });
        match active {
            None => std::mem::swap(&mut v, &mut next),
            Some(a) => {
                for (&i, &x) in a.iter().zip(&next) {
                    v[i as usize] = x;
                }
            }
        }
        if saved.binary_search(&step).is_ok() {
            times.push(step as f64 * opts.dt);
            values.push(v.clone());
        }
        progress(SolveProgress::Step {
            done: step,
            total: steps,
        });
    }
    let dp_s = t1.elapsed().as_secs_f64();
    let pairs = (na * m).max(1) as f64;
    let stats = SolveStats {
        nodes: n,
        active_nodes: na,
        steps,
        setup_s,
        dp_s,
        fallen_fraction: fallen.into_inner() as f64 / pairs,
        outside_fraction: outside.into_inner() as f64 / pairs,
        characteristic_bytes: feet.len() * std::mem::size_of::<Foot<D>>()
            + l_min.len() * std::mem::size_of::<f32>(),
    };
    Ok(Solution {
        axes: axes.clone(),
        times,
        values,
        stats,
    })
}
