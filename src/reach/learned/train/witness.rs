//! Optional witness hinge: rows `(t, x, β) → J` with `V(t, x; β) ≤ J`, where `J` is the
//! minimum of `l` along a real trajectory from `x` over the next `t` seconds.
//!
//! The trajectories are witnesses found by `gaitreach audit` (a torque plan that enters
//! `L(β)` within `T`), replayed through the simulator by `gaitreach bounds` into a bounds
//! file (`BoundsFile`, JSON). Every state along a witness is itself proved inside, with the
//! rest of the plan as its witness, so one trajectory gives a bound at each of its states
//! and for every `t`. The term is one-sided: it only pulls `V` down where it is provably
//! too high (`max(V - J, 0)`), and it is rigorous whatever the value's errors elsewhere.
//!
//! The same file carries the audits' *misses*: states from which the search found no
//! trajectory into `L` within `T` in its whole budget. They are evidence, not proof (the
//! search is incomplete), and their optional term `max(-V, 0)` errs on the conservative
//! side: a missed state that is truly inside is only pushed out of the certified set. It
//! stands where the PDE alone lets `V` sink below zero without a trajectory behind it.

use std::path::Path;

use rand::Rng;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

use super::{Result, TrainError};
use crate::reach::learned::ValueArch;

/// Format version of [`BoundsFile`].
pub const BOUNDS_SCHEMA: u32 = 1;

/// One replayed witness: `l` at every hold, the state at every `stride`-th hold.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoundTrace {
    /// Gait β of the witness (rad).
    pub beta: f64,
    /// Hold period (s): `l[i]` is at `t = i · hold_s`.
    pub hold_s: f64,
    /// `xs[j]` is the state at hold `j · stride`.
    pub stride: usize,
    /// Sampled states `(q1, q2, dq1, dq2)` along the trajectory (rad, rad/s).
    pub xs: Vec<[f64; 4]>,
    /// `l` per hold sample, lowered to any strike's pre/post values in the hold before it,
    /// so `min(l[a..=b])` bounds `V((b - a) · hold_s, x(a · hold_s))` from above.
    pub l: Vec<f64>,
}

/// A bounds file: the replayed witnesses of one or more audits, with their provenance.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BoundsFile {
    /// Format version ([`BOUNDS_SCHEMA`]).
    pub schema: u32,
    /// Command line that wrote the file.
    pub command: String,
    /// Git commit of the build that wrote the file.
    pub commit: String,
    /// The audit files the witnesses came from.
    pub sources: Vec<String>,
    /// The replayed witnesses.
    pub traces: Vec<BoundTrace>,
    /// States without a witness (see the module notes).
    #[serde(default)]
    pub misses: Vec<Miss>,
}

/// A state from which the audit's search found no witness within its horizon.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Miss {
    /// Gait β of the audit (rad).
    pub beta: f64,
    /// The state without a witness `(q1, q2, dq1, dq2)` (rad, rad/s).
    pub x: [f64; 4],
    /// The audit's horizon: the miss speaks for every `t` up to it.
    pub horizon: f64,
    /// Rollouts the search spent.
    pub rollouts: usize,
}

/// Hinge rows for one batch.
#[derive(Clone, Debug, Default)]
pub struct WitRows {
    /// State `(q1, q2, dq1, dq2)` per row (rad, rad/s).
    pub xs: Vec<[f64; 4]>,
    /// Gait β per row (rad).
    pub betas: Vec<f64>,
    /// Time `t` per row (s).
    pub ts: Vec<f64>,
    /// The bound `J ≥ V(t, x; β)` per row.
    pub bounds: Vec<f64>,
}

/// The loaded traces and the states the rows are drawn from.
pub struct WitnessBounds {
    traces: Vec<BoundTrace>,
    /// Misses inside the value's domain and β range.
    misses: Vec<Miss>,
    /// `(trace, sample)` of every usable start: inside the value's domain, at or before the
    /// trace's first entry into `L`.
    starts: Vec<(u32, u32)>,
}

impl WitnessBounds {
    /// Loads bounds files; each trace must lie in the value's β range.
    pub fn load(paths: &[impl AsRef<Path>], arch: &ValueArch) -> Result<Self> {
        let mut traces = Vec::new();
        let mut misses = Vec::new();
        for p in paths {
            let p = p.as_ref();
            let text = std::fs::read_to_string(p).map_err(TrainError::io("reading", p))?;
            let file: BoundsFile = serde_json::from_str(&text)
                .map_err(TrainError::json(format!("bounds file {}", p.display())))?;
            if file.schema != BOUNDS_SCHEMA {
                return Err(TrainError::Supervision(format!(
                    "bounds file {} has schema {}, this build reads {BOUNDS_SCHEMA}; make it again with `gaitreach bounds`",
                    p.display(),
                    file.schema
                )));
            }
            traces.extend(file.traces);
            misses.extend(file.misses);
        }
        let mut w = Self::new(traces, arch)?;
        let (lo, hi) = arch.beta_range;
        w.misses = misses
            .into_iter()
            .filter(|m| {
                m.beta >= lo - 1e-9
                    && m.beta <= hi + 1e-9
                    && (0..4).all(|r| m.x[r] >= arch.domain_lo[r] && m.x[r] <= arch.domain_hi[r])
            })
            .collect();
        Ok(w)
    }

    /// From traces in memory (checked as [`WitnessBounds::load`] does).
    pub fn new(traces: Vec<BoundTrace>, arch: &ValueArch) -> Result<Self> {
        let (lo, hi) = arch.beta_range;
        let mut starts = Vec::new();
        for (k, tr) in traces.iter().enumerate() {
            if tr.beta < lo - 1e-9 || tr.beta > hi + 1e-9 {
                return Err(TrainError::Supervision(format!(
                    "witness trace {k} is for β = {}, outside the value's range [{lo}, {hi}]",
                    tr.beta
                )));
            }
            let consistent = tr.stride > 0
                && tr.hold_s > 0.0
                && tr.hold_s.is_finite()
                && !tr.xs.is_empty()
                && (tr.xs.len() - 1) * tr.stride < tr.l.len()
                && tr.l.iter().all(|v| !v.is_nan());
            if !consistent {
                return Err(TrainError::Supervision(format!(
                    "witness trace {k} is inconsistent (stride, hold, or fewer l samples than states); make the file again with `gaitreach bounds`"
                )));
            }
            let entry = tr.l.iter().position(|&v| v <= 0.0).unwrap_or(tr.l.len());
            for (j, x) in tr.xs.iter().enumerate() {
                let in_domain =
                    (0..4).all(|r| x[r] >= arch.domain_lo[r] && x[r] <= arch.domain_hi[r]);
                if in_domain && j * tr.stride <= entry {
                    starts.push((k as u32, j as u32));
                }
            }
        }
        if starts.is_empty() {
            return Err(TrainError::Supervision(
                "the witness bounds hold no state inside the value's domain".into(),
            ));
        }
        Ok(Self {
            traces,
            misses: Vec::new(),
            starts,
        })
    }

    /// Number of usable misses (inside the value's domain and β range).
    pub fn misses(&self) -> usize {
        self.misses.len()
    }

    /// `n` miss rows (bound 0 from below) with `t ∈ [t0, t0 + tau]` within each miss's
    /// horizon; empty without misses.
    pub fn draw_misses(&self, rng: &mut Pcg64, t0: f64, tau: f64, n: usize) -> WitRows {
        let mut rows = WitRows::default();
        if self.misses.is_empty() {
            return rows;
        }
        for _ in 0..n {
            let m = &self.misses[rng.random_range(0..self.misses.len())];
            let t = (t0 + tau * rng.random::<f64>()).min(m.horizon);
            rows.xs.push(m.x);
            rows.betas.push(m.beta);
            rows.ts.push(t);
            rows.bounds.push(0.0);
        }
        rows
    }

    /// Number of loaded traces.
    pub fn traces(&self) -> usize {
        self.traces.len()
    }

    /// Usable start states (every row is drawn at one of them).
    pub fn starts(&self) -> usize {
        self.starts.len()
    }

    /// The bound at start `(k, j)` for horizon `t`: `min l` over the next `t` seconds of
    /// the trace (to its end, which only loosens the bound).
    pub fn bound(&self, k: usize, j: usize, t: f64) -> f64 {
        let tr = &self.traces[k];
        let a = j * tr.stride;
        let b = (a + (t / tr.hold_s).floor().max(0.0) as usize).min(tr.l.len() - 1);
        tr.l[a..=b].iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// `n` rows with `t ∈ [t0, t0 + tau]`.
    pub fn draw(&self, rng: &mut Pcg64, t0: f64, tau: f64, n: usize) -> WitRows {
        let mut rows = WitRows::default();
        for _ in 0..n {
            let (k, j) = self.starts[rng.random_range(0..self.starts.len())];
            let (k, j) = (k as usize, j as usize);
            let t = t0 + tau * rng.random::<f64>();
            rows.xs.push(self.traces[k].xs[j]);
            rows.betas.push(self.traces[k].beta);
            rows.ts.push(t);
            rows.bounds.push(self.bound(k, j, t));
        }
        rows
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reach::learned::OutputForm;
    use rand::SeedableRng;

    fn arch() -> ValueArch {
        ValueArch {
            width: 8,
            layers: 2,
            w0: 30.0,
            form: OutputForm::ExactBoundary,
            scale: 10.0,
            horizon: 0.5,
            intervals: 4,
            domain_lo: [-0.52, -1.04, -4.0, -8.0],
            domain_hi: [0.52, 1.04, 4.0, 8.0],
            beta_range: (0.072, 0.145),
        }
    }

    fn trace() -> BoundTrace {
        // l falls linearly from 0.5 to -0.5 over 1 s of 1 ms holds.
        let l: Vec<f64> = (0..=1000).map(|i| 0.5 - i as f64 / 1000.0).collect();
        let xs = (0..=200)
            .map(|j| [0.0, 0.0, -(j as f64) / 100.0, 0.0])
            .collect();
        BoundTrace {
            beta: 0.13,
            hold_s: 0.001,
            stride: 5,
            xs,
            l,
        }
    }

    #[test]
    fn bound_is_the_window_minimum_and_starts_stop_at_entry() {
        let w = WitnessBounds::new(vec![trace()], &arch()).unwrap();
        // Entry (l ≤ 0) at sample 500 = state 100: starts 0..=100.
        assert_eq!(w.starts(), 101);
        assert!((w.bound(0, 0, 0.2) - 0.3).abs() < 1e-12);
        assert!((w.bound(0, 20, 0.5) - (0.5 - 0.6)).abs() < 1e-12);
        // Past the end of the trace: the minimum to the end.
        assert!((w.bound(0, 100, 5.0) + 0.5).abs() < 1e-12);
        let mut rng = Pcg64::seed_from_u64(3);
        let rows = w.draw(&mut rng, 0.125, 0.125, 64);
        for i in 0..64 {
            assert!(rows.ts[i] >= 0.125 && rows.ts[i] <= 0.25);
            let j = (-rows.xs[i][2] * 100.0).round() as usize;
            assert!((rows.bounds[i] - w.bound(0, j, rows.ts[i])).abs() < 1e-12);
        }
    }

    #[test]
    fn misses_outside_the_domain_or_range_are_dropped_and_draw_at_zero() {
        let miss = |beta, x| Miss {
            beta,
            x,
            horizon: 0.5,
            rollouts: 2000,
        };
        let file = BoundsFile {
            schema: BOUNDS_SCHEMA,
            command: String::new(),
            commit: String::new(),
            sources: vec![],
            traces: vec![trace()],
            misses: vec![
                miss(0.1, [0.0, 0.1, -0.5, 0.0]),
                miss(0.3, [0.0, 0.1, -0.5, 0.0]),
                miss(0.1, [0.0, 0.1, -9.0, 0.0]),
            ],
        };
        let path =
            std::env::temp_dir().join(format!("gaitreach-misses-{}.json", std::process::id()));
        std::fs::write(&path, serde_json::to_string(&file).unwrap()).unwrap();
        let w = WitnessBounds::load(&[&path], &arch()).unwrap();
        let _ = std::fs::remove_file(&path);
        assert_eq!(w.misses(), 1);
        let mut rng = Pcg64::seed_from_u64(5);
        let rows = w.draw_misses(&mut rng, 0.375, 0.25, 16);
        assert_eq!(rows.xs.len(), 16);
        assert!(rows.bounds.iter().all(|&b| b == 0.0));
        assert!(
            rows.ts.iter().all(|&t| (0.375..=0.5).contains(&t)),
            "t capped at the horizon"
        );
    }

    #[test]
    fn bad_traces_are_refused() {
        let mut t = trace();
        t.beta = 0.2;
        assert!(WitnessBounds::new(vec![t], &arch()).is_err());
        let mut t = trace();
        t.l.truncate(10);
        assert!(WitnessBounds::new(vec![t], &arch()).is_err());
        let mut t = trace();
        t.xs = vec![[2.0, 0.0, 0.0, 0.0]];
        assert!(WitnessBounds::new(vec![t], &arch()).is_err());
    }
}
