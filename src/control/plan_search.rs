//! A search over torque plans that does not stop at the first plateau: multi-resolution
//! cross-entropy with bang-bang seeds and restarts, shared by the witness search
//! (`eval::witness`) and anything else that scores plans by rollouts.
//!
//! One restart runs the cross-entropy method at [`PlanSearchConfig::levels`] resolutions,
//! coarse to fine (segments of `segment_s · 2^(levels-1)`, …, `segment_s`): a coarse plan
//! has few dimensions, so a population sized to the dimension covers it; its best plan,
//! held at twice the resolution, is the next level's mean. The first iteration of every
//! coarse level mixes bang-bang plans (each segment −u_max, 0 or u_max) with Gaussian
//! ones. Restarts alternate the open-loop and π0-residual parameterisations and go on
//! until a plan meets the goal or the budget is spent.
//!
//! **Anytime.** The sequence of plans tried does not depend on the budget: a search with
//! budget `b` tries exactly the first `b` plans of a search with any larger budget. So one
//! run at a large budget gives, through [`PlanSearchResult::rollouts`] (the plans tried up
//! to and including the first that met the goal), the outcome of every smaller budget.
//! Deterministic for a seed; a batch's plans are scored in parallel (rayon, native), and
//! the first goal-meeting plan in the batch's order counts, so the thread count changes
//! nothing.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::Serialize;

use super::shooting::{Parameterisation, gaussian, seed_plans};

/// Settings of [`search_plans`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PlanSearchConfig {
    /// The finest segment (s); level `k` of `levels` uses `segment_s · 2^(levels-1-k)`.
    pub segment_s: f64,
    /// Resolutions per restart (1: the finest only).
    pub levels: usize,
    /// Duration a plan covers (s).
    pub span_s: f64,
    /// Rollouts at most.
    pub budget: usize,
    /// Cross-entropy iterations per level.
    pub iterations: usize,
    /// Population per plan dimension, within `[pop_min, pop_max]`.
    pub pop_per_dim: usize,
    /// Smallest population per level.
    pub pop_min: usize,
    /// Largest population per level.
    pub pop_max: usize,
    /// Share of a population kept as elites (at least 2).
    pub elite_share: f64,
}

impl Default for PlanSearchConfig {
    fn default() -> Self {
        Self {
            segment_s: 0.025,
            levels: 3,
            span_s: 1.2,
            budget: 4000,
            iterations: 5,
            pop_per_dim: 8,
            pop_min: 64,
            pop_max: 320,
            elite_share: 0.1,
        }
    }
}

/// A setting of [`PlanSearchConfig`] out of range.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PlanSearchConfigError {
    /// The finest segment length is outside [0.001, 1] s.
    #[error("the finest torque segment must last [0.001, 1] s, got {0}")]
    Segment(f64),
    /// `levels` is outside [1, 6].
    #[error("the resolutions per restart must be in [1, 6], got {0}")]
    Levels(usize),
    /// `span_s` is outside (0, 10] s.
    #[error("the plan must span (0, 10] s, got {0}")]
    Span(f64),
    /// `budget` is zero.
    #[error("the rollout budget must be at least 1")]
    Budget,
    /// `iterations` is zero.
    #[error("the iterations per level must be at least 1")]
    Iterations,
    /// `(pop_per_dim, pop_min, pop_max)` violate `1 <= pop_per_dim` and `4 <= pop_min <= pop_max`.
    #[error("the population needs 1 <= pop_per_dim and 4 <= pop_min <= pop_max, got {0}, {1}, {2}")]
    Population(usize, usize, usize),
    /// `elite_share` is outside (0, 0.5].
    #[error("the elite share must lie in (0, 0.5], got {0}")]
    EliteShare(f64),
}

impl PlanSearchConfig {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), PlanSearchConfigError> {
        if !(self.segment_s.is_finite() && (1e-3..=1.0).contains(&self.segment_s)) {
            return Err(PlanSearchConfigError::Segment(self.segment_s));
        }
        if !(1..=6).contains(&self.levels) {
            return Err(PlanSearchConfigError::Levels(self.levels));
        }
        if !(self.span_s.is_finite() && self.span_s > 0.0 && self.span_s <= 10.0) {
            return Err(PlanSearchConfigError::Span(self.span_s));
        }
        if self.budget == 0 {
            return Err(PlanSearchConfigError::Budget);
        }
        if self.iterations == 0 {
            return Err(PlanSearchConfigError::Iterations);
        }
        if self.pop_per_dim == 0 || self.pop_min < 4 || self.pop_min > self.pop_max {
            return Err(PlanSearchConfigError::Population(
                self.pop_per_dim,
                self.pop_min,
                self.pop_max,
            ));
        }
        if !(self.elite_share > 0.0 && self.elite_share <= 0.5) {
            return Err(PlanSearchConfigError::EliteShare(self.elite_share));
        }
        Ok(())
    }

    /// The segment length of level `k` (0: the coarsest).
    pub fn level_segment(&self, k: usize) -> f64 {
        self.segment_s * f64::from(1u32 << (self.levels - 1 - k.min(self.levels - 1)))
    }

    /// Plan dimensions at a segment length.
    pub fn dims(&self, segment_s: f64) -> usize {
        ((self.span_s / segment_s - 1e-9).ceil() as usize).max(1)
    }

    /// The population of a plan of `dims` segments.
    pub fn population(&self, dims: usize) -> usize {
        (self.pop_per_dim * dims).clamp(self.pop_min, self.pop_max)
    }
}

/// The best plan a search found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlanSearchResult {
    /// Whether the best plan meets the goal.
    pub found: bool,
    /// Its cost (lower is better).
    pub cost: f64,
    /// How `sequence` maps to torque.
    pub parameterisation: Parameterisation,
    /// Its segment length (s).
    pub segment_s: f64,
    /// Its segment values.
    pub sequence: Vec<f64>,
    /// Plans scored: up to and including the first that met the goal, else the budget.
    pub rollouts: usize,
}

/// Scores a batch in order (in parallel where rayon is available).
fn score_batch<F>(par: Parameterisation, seg: f64, batch: &[Vec<f64>], cost: &F) -> Vec<f64>
where
    F: Fn(Parameterisation, f64, &[f64]) -> f64 + Sync,
{
    #[cfg(not(target_arch = "wasm32"))]
    {
        use rayon::prelude::*;
        batch.par_iter().map(|s| cost(par, seg, s)).collect()
    }
    #[cfg(target_arch = "wasm32")]
    {
        batch.iter().map(|s| cost(par, seg, s)).collect()
    }
}

/// The search's running state: the budget, the best plan and the goal test.
struct Run<'f, F, G> {
    cost: &'f F,
    goal: &'f G,
    budget: usize,
    best: PlanSearchResult,
}

impl<F, G> Run<'_, F, G>
where
    F: Fn(Parameterisation, f64, &[f64]) -> f64 + Sync,
    G: Fn(f64) -> bool,
{
    fn done(&self) -> bool {
        self.best.found || self.best.rollouts >= self.budget
    }

    /// Scores `batch` (cut to the budget left); returns the costs of the plans scored.
    fn score(
        &mut self,
        par: Parameterisation,
        seg: f64,
        mut batch: Vec<Vec<f64>>,
    ) -> Vec<(f64, Vec<f64>)> {
        batch.truncate(self.budget.saturating_sub(self.best.rollouts));
        let costs = score_batch(par, seg, &batch, self.cost);
        let mut out = Vec::with_capacity(batch.len());
        for (c, s) in costs.into_iter().zip(batch) {
            self.best.rollouts += 1;
            let met = (self.goal)(c);
            if c < self.best.cost || (met && !self.best.found) {
                self.best = PlanSearchResult {
                    found: met,
                    cost: c,
                    parameterisation: par,
                    segment_s: seg,
                    sequence: s.clone(),
                    rollouts: self.best.rollouts,
                };
            }
            out.push((c, s));
            if met {
                break;
            }
        }
        out
    }
}

/// Searches plans for the lowest `cost(parameterisation, segment_s, sequence)`, stopping at
/// the first plan that `goal` accepts or when the budget is spent (see the module doc).
/// `u_max` bounds the torque: open-loop values are drawn in `[-u_max, u_max]`, residuals
/// in `[-2 u_max, 2 u_max]`.
pub fn search_plans<F, G>(
    cfg: &PlanSearchConfig,
    u_max: f64,
    seed: u64,
    goal: G,
    cost: F,
) -> PlanSearchResult
where
    F: Fn(Parameterisation, f64, &[f64]) -> f64 + Sync,
    G: Fn(f64) -> bool,
{
    let fine = cfg.segment_s;
    let mut run = Run {
        cost: &cost,
        goal: &goal,
        budget: cfg.budget,
        best: PlanSearchResult {
            found: false,
            cost: f64::INFINITY,
            parameterisation: Parameterisation::Pi0Residual,
            segment_s: fine,
            sequence: vec![0.0; cfg.dims(fine)],
            rollouts: 0,
        },
    };
    // π0 itself, zero torque and the two bang inputs, each alone.
    for (par, seq) in seed_plans(cfg.dims(fine), u_max) {
        if run.done() {
            return run.best;
        }
        run.score(par, fine, vec![seq]);
    }
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let floor = 0.05 * u_max;
    let mut restart = 0usize;
    while !run.done() {
        let par = if restart.is_multiple_of(2) {
            Parameterisation::OpenLoop
        } else {
            Parameterisation::Pi0Residual
        };
        let (lim, sd0) = match par {
            Parameterisation::OpenLoop => (u_max, u_max),
            Parameterisation::Pi0Residual => (2.0 * u_max, 0.5 * u_max),
        };
        // This restart's best plan of the level before (the next level's mean).
        let mut carried: Option<(Vec<f64>, Vec<f64>)> = None;
        for level in 0..cfg.levels {
            if run.done() {
                break;
            }
            let seg = cfg.level_segment(level);
            let dims = cfg.dims(seg);
            let pop = cfg.population(dims);
            let elites = ((cfg.elite_share * pop as f64).round() as usize).clamp(2, pop - 1);
            let (mut mean, mut sd) = match carried.take() {
                None => (vec![0.0; dims], vec![sd0; dims]),
                Some((m, s)) => (
                    upsample(&m, dims),
                    upsample(&s, dims)
                        .iter()
                        .map(|v| (0.7 * v).max(floor))
                        .collect(),
                ),
            };
            let mut level_best: Option<(f64, Vec<f64>)> = None;
            for it in 0..cfg.iterations {
                if run.done() {
                    break;
                }
                let batch: Vec<Vec<f64>> = (0..pop)
                    .map(|j| {
                        if level == 0 && it == 0 && j % 2 == 0 {
                            (0..dims)
                                .map(|_| [-u_max, 0.0, u_max][rng.random_range(0..3usize)])
                                .collect()
                        } else {
                            (0..dims)
                                .map(|k| (mean[k] + sd[k] * gaussian(&mut rng)).clamp(-lim, lim))
                                .collect()
                        }
                    })
                    .collect();
                let mut scored = run.score(par, seg, batch);
                if run.best.found || scored.is_empty() {
                    break;
                }
                scored.sort_by(|a, b| a.0.total_cmp(&b.0));
                if level_best.as_ref().is_none_or(|b| scored[0].0 < b.0) {
                    level_best = Some(scored[0].clone());
                }
                let e = &scored[..elites.min(scored.len())];
                let n = e.len() as f64;
                for k in 0..dims {
                    let m = e.iter().map(|s| s.1[k]).sum::<f64>() / n;
                    let v = e.iter().map(|s| (s.1[k] - m).powi(2)).sum::<f64>() / n;
                    mean[k] = 0.7 * m + 0.3 * mean[k];
                    sd[k] = (0.7 * v.sqrt() + 0.3 * sd[k]).max(floor);
                }
            }
            carried = Some((level_best.map_or(mean, |b| b.1), sd));
        }
        restart += 1;
    }
    run.best
}

/// `v` held piecewise at `dims` segments (each of `v`'s segments covers about
/// `dims / v.len()` of the new ones).
pub(crate) fn upsample(v: &[f64], dims: usize) -> Vec<f64> {
    let n = v.len().max(1);
    (0..dims)
        .map(|k| v.get(k * n / dims).copied().unwrap_or(0.0))
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;

    /// Distance of a plan's torque profile (on the finest grid) from a target profile.
    fn profile_cost(
        target: &[f64],
        fine: f64,
    ) -> impl Fn(Parameterisation, f64, &[f64]) -> f64 + Sync + '_ {
        move |par, seg, s| {
            if par != Parameterisation::OpenLoop {
                return 1e3;
            }
            let ratio = (seg / fine).round() as usize;
            target
                .iter()
                .enumerate()
                .map(|(k, t)| (s.get(k / ratio).copied().unwrap_or(0.0) - t).powi(2))
                .sum::<f64>()
        }
    }

    #[test]
    fn the_plans_tried_do_not_depend_on_the_budget() {
        // A goal never met: a run with budget b is the prefix of a run with budget 4b, so
        // the best of the longer run is at least as good and the shorter run's best plan
        // (the lowest cost over its prefix) was also tried by the longer one.
        let cfg = PlanSearchConfig {
            span_s: 0.4,
            budget: 500,
            ..PlanSearchConfig::default()
        };
        let target: Vec<f64> = (0..16).map(|k| (k as f64 * 0.7).sin() * 3.0).collect();
        let cost = profile_cost(&target, cfg.segment_s);
        let short = search_plans(&cfg, 4.0, 7, |_| false, &cost);
        let long = search_plans(
            &PlanSearchConfig {
                budget: 2000,
                ..cfg
            },
            4.0,
            7,
            |_| false,
            &cost,
        );
        assert_eq!(short.rollouts, 500);
        assert_eq!(long.rollouts, 2000);
        assert!(long.cost <= short.cost);
        // A goal met at the short run's best cost: the long run stops at the same plan.
        let c = short.cost;
        let met = search_plans(
            &PlanSearchConfig {
                budget: 2000,
                ..cfg
            },
            4.0,
            7,
            |v| v <= c,
            &cost,
        );
        assert!(met.found);
        assert!(met.rollouts <= 500);
        assert_eq!(met.cost, c);
    }

    #[test]
    fn the_search_descends_at_every_resolution() {
        // A smooth target profile: the fine levels must improve on what bang-bang seeds
        // and the coarse level can express.
        let cfg = PlanSearchConfig {
            span_s: 0.4,
            budget: 6000,
            ..PlanSearchConfig::default()
        };
        let target: Vec<f64> = (0..16).map(|k| 2.5 * (k as f64 * 0.4).cos()).collect();
        let cost = profile_cost(&target, cfg.segment_s);
        let r = search_plans(&cfg, 4.0, 3, |_| false, &cost);
        let zero = cost(Parameterisation::OpenLoop, cfg.segment_s, &[0.0; 16]);
        assert!(
            r.cost < 0.05 * zero,
            "best {} against zero torque {zero}",
            r.cost
        );
        assert_eq!(
            r.segment_s, cfg.segment_s,
            "the finest level wins a smooth target"
        );
        // Deterministic for a seed.
        assert_eq!(search_plans(&cfg, 4.0, 3, |_| false, &cost), r);
    }

    #[test]
    fn bad_settings_are_refused() {
        let ok = PlanSearchConfig::default();
        assert!(ok.validate().is_ok());
        for bad in [
            PlanSearchConfig {
                segment_s: 0.0,
                ..ok
            },
            PlanSearchConfig { levels: 0, ..ok },
            PlanSearchConfig { budget: 0, ..ok },
            PlanSearchConfig {
                iterations: 0,
                ..ok
            },
            PlanSearchConfig { pop_min: 2, ..ok },
            PlanSearchConfig {
                elite_share: 0.9,
                ..ok
            },
            PlanSearchConfig {
                span_s: f64::NAN,
                ..ok
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
        assert_eq!(ok.level_segment(0), 0.1);
        assert_eq!(ok.dims(ok.level_segment(0)), 12);
        assert_eq!(ok.dims(ok.segment_s), 48);
        assert_eq!(ok.population(48), 320);
    }
}
