//! Calibration of the learned BRT (scenario-based verification after Lin et al. 2023): a
//! level `δ(β) ≤ 0` per gait such that rollouts of the deployed controller from
//! `{V(T, x; β) ≤ δ}` reach the target with high confidence; `assets/calibration.json`.
//!
//! Procedure for one gait: draw `N` states uniformly in the test domain with
//! `V(T, x; β) ≤ δ` (rejection sampling; the swing foot above the ground), roll each out
//! under OSP for the horizon `T`, and count a violation when it does not reach
//! `L(β) = {l ≤ 0}` (or falls). With more than `k` violations, lower δ below the
//! `(k+1)`-th smallest violating value and repeat with fresh samples (at most `M` rounds).
//! With at most `k` violations among `N` samples, where `N` is the smallest with
//! `Σ_{i ≤ k} C(N, i) ε^i (1 − ε)^(N − i) ≤ conf` (the scenario bound with one decision
//! variable and `k` discarded scenarios, Campi & Garatti 2011, exact binomial tail; the
//! explicit `(2/ε)(ln(1/conf) + 1 + k)` of earlier versions is a looser sufficient
//! condition), the violating fraction of `{V ≤ δ}` is at most `ε` with confidence
//! `1 − conf`. The first round's level is `δ = 0` unless a lower start is given (a level
//! schedule fixed before sampling keeps the bound).
//!
//! Sampling: round 1 (δ = 0) draws uniformly over the whole test domain. The sets at
//! δ < 0 are nested in the earlier ones and thin (a few states per 10⁵ draws), so each
//! later round and the verification draw uniformly over a *proposal box*: the bounding box
//! of every state drawn so far whose value is ≤ the new δ, widened by half its width on
//! every side (clipped to the domain). Uniform on the box and inside the set is uniform on
//! the set as long as the set lies in the box — an assumption, checked only empirically
//! (the earlier samples below δ span the box's core); the last box and its volume fraction
//! are recorded per gait.

use serde::{Deserialize, Serialize};

use crate::walker::StateBox;
use thiserror::Error;

/// Schema version of `calibration.json`.
pub const CALIBRATION_SCHEMA: u32 = 1;

/// The paper's test domain `(q1, q2, dq1, dq2)` from which calibration samples are drawn.
pub use crate::paper::{TEST_DOMAIN_HI, TEST_DOMAIN_LO};

/// One round of the procedure.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Round {
    /// The round's level δ (≤ 0): samples are drawn from `{V(T, x; β) ≤ δ}`.
    pub delta: f64,
    /// States drawn from the level set (fewer than asked when the set is nearly empty).
    pub samples: usize,
    /// Judged samples whose rollout missed the target or fell.
    pub violations: usize,
    /// Uniform draws needed to find the samples (acceptance = samples / draws).
    pub draws: usize,
    /// Samples rolled out. A round judges its samples in ascending value and stops at the
    /// `(k+1)`-th violation (which sets the next level; the samples above it cannot), so
    /// a failed round may judge fewer than `samples` and `violations` is then `k + 1` or a
    /// little more. Absent in files written before rounds stopped early (all judged).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub judged: Option<usize>,
}

/// An empirical check on fresh samples at the final level.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Verification {
    /// Fresh states rolled out.
    pub samples: usize,
    /// Rollouts that reached the target without falling.
    pub successes: usize,
    /// Success rate `successes / samples` (0 without samples).
    pub rate: f64,
    /// Wilson 95 % interval.
    pub ci95: [f64; 2],
    /// The command of a check run after the calibration (`calibrate --verify-only`);
    /// absent for the check the calibration ran itself.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub command: Option<String>,
}

impl Verification {
    /// `successes` of `samples` fresh rollouts, with the rate and its Wilson 95 % interval.
    pub fn of(successes: usize, samples: usize) -> Self {
        Self {
            samples,
            successes,
            rate: successes as f64 / samples.max(1) as f64,
            ci95: wilson(successes, samples, Z_95),
            command: None,
        }
    }
}

/// The calibrated level of one gait.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Level {
    /// The gait's strike angle β (rad).
    pub beta: f64,
    /// The calibrated level δ(β) (≤ 0) of the learned value at the horizon.
    pub delta: f64,
    /// Whether the last round met the bound (at most `k` violations among `N`).
    pub certified: bool,
    /// Every round of the procedure, in order.
    pub rounds: Vec<Round>,
    /// The check on fresh samples at the final level, if one ran.
    pub verification: Option<Verification>,
    /// Wall-clock time this gait's calibration took (s).
    pub wall_time_s: f64,
    /// The proposal box of the rounds after the first (`[lo, hi]`) and its share of the
    /// test domain's volume; absent if every round drew from the whole domain.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub proposal: Option<Proposal>,
}

/// A box the later rounds draw from (see the module docs).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Proposal {
    /// Lower corner `(q1, q2, dq1, dq2)` of the box (rad, rad/s).
    pub lo: [f64; 4],
    /// Upper corner `(q1, q2, dq1, dq2)` of the box (rad, rad/s).
    pub hi: [f64; 4],
    /// The box's volume as a fraction of the test domain's.
    pub volume_fraction: f64,
}

impl Proposal {
    /// Bounding box of `xs`, widened by `margin` times its width per side, clipped to the
    /// test domain `domain`; `None` without points.
    pub fn around(xs: &[[f64; 4]], margin: f64, domain: &StateBox) -> Option<Self> {
        let (dlo, dhi) = (domain.lo, domain.hi);
        let first = xs.first()?;
        let (mut lo, mut hi) = (*first, *first);
        for x in xs {
            for r in 0..4 {
                lo[r] = lo[r].min(x[r]);
                hi[r] = hi[r].max(x[r]);
            }
        }
        let mut frac = 1.0;
        for r in 0..4 {
            let w = (hi[r] - lo[r]).max(1e-3 * (dhi[r] - dlo[r]));
            lo[r] = (lo[r] - margin * w).max(dlo[r]);
            hi[r] = (hi[r] + margin * w).min(dhi[r]);
            frac *= (hi[r] - lo[r]) / (dhi[r] - dlo[r]);
        }
        Some(Self {
            lo,
            hi,
            volume_fraction: frac,
        })
    }
}

/// How the calibration was made.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct CalibrationProvenance {
    /// The command line(s) that made the calibration, as typed.
    pub command: String,
    /// The commit of the binary that made it (short hash, `-dirty` or "unknown").
    pub commit: String,
    /// Which value asset was calibrated (its recorded identity).
    pub value: String,
    /// The rollouts' controller in words (OSP and its settings).
    pub controller: String,
    /// Wall-clock time of the calibration, over every run merged into the file (s).
    pub wall_time_s: f64,
    /// SHA-256 of the walker file the calibrated value was made for (empty in older files).
    #[serde(default)]
    pub walker_sha256: String,
    /// SHA-256 of the calibrated value's weights (`value.bin`; empty in older files).
    #[serde(default)]
    pub value_sha256: String,
}

/// δ(β) for the library, with the settings that produced it.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Calibration {
    /// Schema version of the file (must equal [`CALIBRATION_SCHEMA`]).
    pub schema: u32,
    /// Violation probability `ε` the bound certifies.
    pub eps: f64,
    /// Confidence parameter: the bound holds with confidence `1 − conf`.
    pub conf: f64,
    /// Violations a round may have and still certify, `k`.
    pub outliers: usize,
    /// Samples per round, `N`.
    pub samples_per_round: usize,
    /// Most rounds per gait, `M`.
    pub max_rounds: usize,
    /// Horizon `T` of the value function and of the rollouts (s).
    pub horizon_s: f64,
    /// How the calibration was made.
    pub generator: CalibrationProvenance,
    /// Sorted by β; empty means uncalibrated (δ = 0 everywhere).
    pub levels: Vec<Level>,
}

/// Why a calibration file could not be read.
#[derive(Debug, Error)]
pub enum CalibrationError {
    /// The text is not JSON of the calibration's format.
    #[error("calibration file is not valid JSON for schema {CALIBRATION_SCHEMA}: {0}")]
    Parse(#[from] serde_json::Error),
    /// The file's schema version (given) is not the one this build reads.
    #[error(
        "calibration file has schema {0}; this build reads {CALIBRATION_SCHEMA} (rerun `gaitreach calibrate --all`)"
    )]
    Schema(u32),
    /// A level fails validation.
    #[error("calibration level {index}: {what}")]
    Invalid {
        /// Index of the offending level in `levels`.
        index: usize,
        /// What is wrong with it.
        what: String,
    },
}

/// `P(Binomial(n, ε) ≤ k)`, in logs (stable for the n and k used here).
pub fn binomial_tail(n: usize, k: usize, eps: f64) -> f64 {
    let (le, l1) = (eps.ln(), (1.0 - eps).ln());
    // ln C(n, i) built up term by term.
    let mut ln_c = 0.0;
    let mut sum = 0.0;
    for i in 0..=k.min(n) {
        if i > 0 {
            ln_c += ((n - i + 1) as f64).ln() - (i as f64).ln();
        }
        sum += (ln_c + i as f64 * le + (n - i) as f64 * l1).exp();
    }
    sum
}

/// Samples the scenario bound asks for: the smallest `N` with
/// `P(Binomial(N, ε) ≤ k) ≤ conf` (see the module docs). It never exceeds the explicit
/// bound `⌈(2/ε)(ln(1/conf) + 1 + k)⌉`, which is returned if the search would go past it.
pub fn required_samples(eps: f64, conf: f64, outliers: usize) -> usize {
    let explicit = ((2.0 / eps) * ((1.0 / conf).ln() + 1.0 + outliers as f64)).ceil() as usize;
    // The tail falls monotonically in N: bisect on [k + 1, explicit].
    let (mut lo, mut hi) = (outliers + 1, explicit.max(outliers + 1));
    if binomial_tail(hi, outliers, eps) > conf {
        return explicit;
    }
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if binomial_tail(mid, outliers, eps) <= conf {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    hi
}

/// The normal quantile of a two-sided 95 % interval.
pub const Z_95: f64 = 1.959_963_984_540_054;

/// Wilson score interval of `k` successes in `n` trials at normal quantile `z` (the one
/// implementation: the calibration's verification and the evaluation's rates use it).
pub fn wilson(k: usize, n: usize, z: f64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let n_f = n as f64;
    let p = k as f64 / n_f;
    let z2 = z * z;
    let den = 1.0 + z2 / n_f;
    let centre = (p + z2 / (2.0 * n_f)) / den;
    let half = z * (p * (1.0 - p) / n_f + z2 / (4.0 * n_f * n_f)).sqrt() / den;
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

/// The calibration shipped with the crate (`assets/calibration.json`).
pub const EMBEDDED_CALIBRATION: &str = include_str!("../../assets/calibration.json");

impl Calibration {
    /// The embedded calibration.
    pub fn embedded() -> Result<Self, CalibrationError> {
        Self::from_json(EMBEDDED_CALIBRATION)
    }

    /// δ = 0 everywhere: the raw learned BRT.
    pub fn uncalibrated(horizon_s: f64) -> Self {
        Self {
            schema: CALIBRATION_SCHEMA,
            eps: 0.05,
            conf: 1e-6,
            outliers: 0,
            samples_per_round: required_samples(0.05, 1e-6, 0),
            max_rounds: 5,
            horizon_s,
            generator: CalibrationProvenance::default(),
            levels: Vec::new(),
        }
    }

    /// Parses and validates a calibration file.
    pub fn from_json(text: &str) -> Result<Self, CalibrationError> {
        let c: Calibration = serde_json::from_str(text)?;
        if c.schema != CALIBRATION_SCHEMA {
            return Err(CalibrationError::Schema(c.schema));
        }
        let mut last = f64::NEG_INFINITY;
        for (index, l) in c.levels.iter().enumerate() {
            let bad = |what: &str| CalibrationError::Invalid {
                index,
                what: what.into(),
            };
            if !(l.beta.is_finite() && l.delta.is_finite()) {
                return Err(bad("beta and delta must be finite"));
            }
            if l.beta <= last {
                return Err(bad("levels must be sorted by increasing beta"));
            }
            if l.delta > 0.0 {
                return Err(bad("delta must be <= 0 (calibration only shrinks the BRT)"));
            }
            last = l.beta;
        }
        Ok(c)
    }

    /// δ(β): linear between calibrated gaits, constant beyond the ends, 0 if uncalibrated.
    pub fn delta(&self, beta: f64) -> f64 {
        let l = &self.levels;
        match l.len() {
            0 => 0.0,
            1 => l[0].delta,
            n => {
                if beta <= l[0].beta {
                    return l[0].delta;
                }
                if beta >= l[n - 1].beta {
                    return l[n - 1].delta;
                }
                let j = l.partition_point(|v| v.beta < beta).clamp(1, n - 1);
                let w = (beta - l[j - 1].beta) / (l[j].beta - l[j - 1].beta);
                l[j - 1].delta + w * (l[j].delta - l[j - 1].delta)
            }
        }
    }
}

#[cfg(not(target_arch = "wasm32"))]
pub use native::{
    CalibrateConfig, ScenarioOutcome, ScenarioSettings, VerifyConfig, calibrate_gait,
    lowest_violations, reaches_target, scenario_levels, scenario_levels_from, verify_level,
};

#[cfg(not(target_arch = "wasm32"))]
mod native {
    use std::sync::Arc;
    use std::time::Instant;

    use rand::{Rng, SeedableRng};
    use rayon::prelude::*;

    use super::{Level, Proposal, Round, Verification};
    use crate::control::osp::{Osp, OspConfig, SharedValue};
    use crate::control::shooting::{Start, reach_run};
    use crate::reach::{TargetFamily, TargetIndex};
    use crate::walker::State;

    /// Settings of one gait's calibration.
    #[derive(Clone, Copy, Debug)]
    pub struct CalibrateConfig {
        /// Samples per round, `N`.
        pub samples: usize,
        /// Violations a round may have and still certify, `k`.
        pub outliers: usize,
        /// Rounds at most, `M`.
        pub max_rounds: usize,
        /// Fresh samples of the check after a certified round (0: no check).
        pub verify_samples: usize,
        /// The controller of the rollouts.
        pub osp: OspConfig,
        /// Seed of the draws (mixed with the gait's β).
        pub seed: u64,
        /// Give up a round after this many uniform draws.
        pub max_draws: usize,
        /// The first round's level (≤ 0; 0 is the procedure as published).
        pub start_delta: f64,
    }

    /// Whether OSP on gait β steers `x0` into `L(β)` within `horizon` s without falling:
    /// checked at every hold instant and on both sides of every foot strike (the audit's
    /// criterion, [`reach_run`]), from a fresh step at `t = 0`.
    pub fn reaches_target(
        vf: &SharedValue,
        targets: &Arc<TargetFamily>,
        beta: f64,
        osp_cfg: OspConfig,
        x0: State,
        horizon: f64,
    ) -> bool {
        let Ok(mut ctrl) = Osp::new(vf.clone(), targets.clone(), beta, osp_cfg) else {
            return false;
        };
        let Ok(target) = targets.at(beta) else {
            return false;
        };
        let index = TargetIndex::new(&target, targets.weights, targets.radius);
        let lib = targets.library();
        let (params, cfg) = (lib.params(), lib.sim_config());
        let start = Start {
            params: &params,
            cfg: &cfg,
            x: x0.into(),
            t: 0.0,
            t_in_step: 0.0,
        };
        reach_run(start, &index, targets.weights, &mut ctrl, horizon)
            .1
            .is_some()
    }

    /// Settings of a fresh check of a calibrated level ([`verify_level`]).
    #[derive(Clone, Copy, Debug)]
    pub struct VerifyConfig {
        /// Fresh states to roll out.
        pub samples: usize,
        /// The controller of the rollouts.
        pub osp: OspConfig,
        /// Seed of the draws (mixed with the level's β); should differ from the
        /// calibration's, so the states are new.
        pub seed: u64,
        /// Give up after this many uniform draws.
        pub max_draws: usize,
    }

    /// A fresh empirical check of a calibrated level: `cfg.samples` new states of
    /// `{V(T) ≤ δ}`, drawn as the calibration's own check draws them (uniform on the
    /// level's proposal box, or on the test domain without one), each rolled out under
    /// OSP as in the rounds. `None` when the set yields fewer than `cfg.samples` states in
    /// `cfg.max_draws` uniform draws.
    pub fn verify_level(
        vf: &SharedValue,
        targets: &Arc<TargetFamily>,
        level: &Level,
        cfg: &VerifyConfig,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Option<Verification> {
        let n = cfg.samples;
        let horizon = vf.horizon();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(cfg.seed ^ level.beta.to_bits());
        let domain = targets.library().test_domain();
        let region = level
            .proposal
            .as_ref()
            .map_or((domain.lo, domain.hi), |p| (p.lo, p.hi));
        let spec = DrawSpec {
            beta: level.beta,
            delta: level.delta,
            n,
            max_draws: cfg.max_draws,
            region,
        };
        let (fresh, _) = draw_inside(vf, targets, &spec, &mut rng);
        if fresh.len() < n {
            return None;
        }
        let ok = fresh
            .par_iter()
            .filter(|(x, _)| {
                let ok = reaches_target(vf, targets, level.beta, cfg.osp, *x, horizon);
                progress(1);
                ok
            })
            .count();
        Some(Verification::of(ok, n))
    }

    /// What [`draw_inside`] draws: `n` states of gait `beta` with `V(T, x; β) ≤ delta`,
    /// uniform on `region` (`(lo, hi)`), within `max_draws` uniform draws.
    #[derive(Clone, Copy, Debug)]
    struct DrawSpec {
        beta: f64,
        delta: f64,
        n: usize,
        max_draws: usize,
        region: ([f64; 4], [f64; 4]),
    }

    /// Draws `spec.n` states of `spec.region` with `V(T, x; β) ≤ δ` (swing foot above the
    /// ground); returns them with their values and the number of draws.
    fn draw_inside(
        vf: &SharedValue,
        targets: &TargetFamily,
        spec: &DrawSpec,
        rng: &mut rand_pcg::Pcg64,
    ) -> (Vec<(State, f64)>, usize) {
        let DrawSpec {
            beta,
            delta,
            n,
            max_draws,
            region,
        } = *spec;
        let params = targets.library().params();
        let horizon = vf.horizon();
        let mut out = Vec::with_capacity(n);
        let mut draws = 0;
        let batch = 16384;
        while out.len() < n && draws < max_draws {
            let xs: Vec<[f64; 4]> = (0..batch)
                .map(|_| std::array::from_fn(|r| rng.random_range(region.0[r]..region.1[r])))
                .collect();
            draws += batch;
            let queries: Vec<_> = xs
                .iter()
                .map(|x| crate::reach::ValueQuery {
                    t: horizon,
                    x: *x,
                    beta,
                })
                .collect();
            let values: Vec<f64> = queries
                .par_chunks(512)
                .flat_map_iter(|c| vf.values(c))
                .collect();
            for (x, v) in xs.iter().zip(values) {
                if v <= delta && params.swing_foot_height(x[0], x[1]) >= 0.0 && out.len() < n {
                    out.push((State::from(*x), v));
                }
            }
        }
        (out, draws)
    }

    /// The sizes of the procedure ([`scenario_levels`]).
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub struct ScenarioSettings {
        /// Samples per round, `N`.
        pub samples: usize,
        /// Violations a round may have and still certify, `k`.
        pub outliers: usize,
        /// Rounds at most, `M` (at least one runs).
        pub max_rounds: usize,
        /// Fresh samples of the check after a certified round (0: no check).
        pub verify_samples: usize,
    }

    /// What the procedure found ([`scenario_levels`]).
    #[derive(Clone, Debug, PartialEq)]
    pub struct ScenarioOutcome {
        /// The final level δ (≤ 0).
        pub delta: f64,
        /// Whether the last round met the bound (at most `k` violations among `N`).
        pub certified: bool,
        /// Every round, in order.
        pub rounds: Vec<Round>,
        /// The check on fresh samples at δ, when certified and asked for.
        pub verification: Option<Verification>,
    }

    /// The procedure itself, over any sampler and judge: `draw(δ, n)` returns up to `n`
    /// samples with their values `≤ δ` and the number of draws it took; `judge` says
    /// whether a sample succeeded.
    pub fn scenario_levels<S: Sync>(
        draw: impl FnMut(f64, usize) -> (Vec<(S, f64)>, usize),
        judge: impl Fn(&S) -> bool + Sync,
        settings: ScenarioSettings,
    ) -> ScenarioOutcome {
        scenario_levels_from(0.0, draw, judge, settings)
    }

    /// [`scenario_levels`] with the first round at `start ≤ 0` instead of 0.
    pub fn scenario_levels_from<S: Sync>(
        start: f64,
        mut draw: impl FnMut(f64, usize) -> (Vec<(S, f64)>, usize),
        judge: impl Fn(&S) -> bool + Sync,
        settings: ScenarioSettings,
    ) -> ScenarioOutcome {
        let ScenarioSettings {
            samples,
            outliers,
            max_rounds,
            verify_samples,
        } = settings;
        let mut delta = start.min(0.0);
        let mut rounds = Vec::new();
        let mut certified = false;
        for _ in 0..max_rounds.max(1) {
            let (batch, draws) = draw(delta, samples);
            let (violating, judged) = lowest_violations(&batch, &judge, outliers + 1);
            rounds.push(Round {
                delta,
                samples: batch.len(),
                violations: violating.len(),
                draws,
                judged: Some(judged),
            });
            if batch.len() < samples {
                // The sublevel set is (nearly) empty at this level: nothing to certify.
                break;
            }
            if violating.len() <= outliers {
                certified = true;
                break;
            }
            // Exclude all but the k lowest-valued violators seen (len > k here).
            delta = violating[outliers] - 1e-6;
        }
        let verification = if certified && verify_samples > 0 {
            let (fresh, _) = draw(delta, verify_samples);
            let ok = fresh.par_iter().filter(|(s, _)| judge(s)).count();
            Some(Verification::of(ok, fresh.len()))
        } else {
            None
        };
        ScenarioOutcome {
            delta,
            certified,
            rounds,
            verification,
        }
    }

    /// Samples judged per parallel chunk of [`lowest_violations`]: enough to keep both
    /// cores busy across rollouts of unequal cost, few enough that little is judged past
    /// the stopping point.
    const JUDGE_CHUNK: usize = 96;

    /// The values of the violating samples, sorted, judging `batch` in ascending value and
    /// stopping after the chunk that brings the count to `stop`; returns them with the
    /// number judged. Every sample left unjudged has a value at least as high as every
    /// judged one, so the `stop` lowest violating values are those of judging all of
    /// `batch`; and with fewer than `stop` violations all of `batch` is judged.
    pub fn lowest_violations<S: Sync>(
        batch: &[(S, f64)],
        judge: &(impl Fn(&S) -> bool + Sync),
        stop: usize,
    ) -> (Vec<f64>, usize) {
        let mut order: Vec<usize> = (0..batch.len()).collect();
        order.sort_by(|a, b| batch[*a].1.total_cmp(&batch[*b].1));
        let mut violating = Vec::new();
        let mut judged = 0;
        for chunk in order.chunks(JUDGE_CHUNK) {
            violating.par_extend(
                chunk
                    .par_iter()
                    .filter(|i| !judge(&batch[**i].0))
                    .map(|i| batch[*i].1),
            );
            judged += chunk.len();
            if violating.len() >= stop {
                break;
            }
        }
        violating.sort_by(f64::total_cmp);
        (violating, judged)
    }

    /// Calibrates gait β with OSP rollouts. `progress(n)` is called as rollouts finish.
    pub fn calibrate_gait(
        vf: &SharedValue,
        targets: &Arc<TargetFamily>,
        beta: f64,
        cfg: &CalibrateConfig,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Level {
        let start = Instant::now();
        let horizon = vf.horizon();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(cfg.seed ^ beta.to_bits());
        let mut proposal: Option<Proposal> = None;
        let mut seen: Vec<([f64; 4], f64)> = Vec::new();
        let domain = targets.library().test_domain();
        let outcome = scenario_levels_from(
            cfg.start_delta,
            |delta, n| {
                let below: Vec<[f64; 4]> = seen
                    .iter()
                    .filter(|(_, v)| *v <= delta)
                    .map(|(x, _)| *x)
                    .collect();
                if let Some(p) = Proposal::around(&below, 0.5, &domain) {
                    proposal = Some(p);
                }
                let region = proposal
                    .as_ref()
                    .map_or((domain.lo, domain.hi), |p| (p.lo, p.hi));
                let spec = DrawSpec {
                    beta,
                    delta,
                    n,
                    max_draws: cfg.max_draws,
                    region,
                };
                let (batch, draws) = draw_inside(vf, targets, &spec, &mut rng);
                seen.extend(batch.iter().map(|(x, v)| ((*x).into(), *v)));
                (batch, draws)
            },
            |x| {
                let ok = reaches_target(vf, targets, beta, cfg.osp, *x, horizon);
                progress(1);
                ok
            },
            ScenarioSettings {
                samples: cfg.samples,
                outliers: cfg.outliers,
                max_rounds: cfg.max_rounds,
                verify_samples: cfg.verify_samples,
            },
        );
        Level {
            beta,
            delta: outcome.delta,
            certified: outcome.certified,
            rounds: outcome.rounds,
            verification: outcome.verification,
            wall_time_s: start.elapsed().as_secs_f64(),
            proposal,
        }
    }
}
