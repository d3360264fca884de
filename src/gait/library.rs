//! The gait library file (`assets/gaits.json`): format, validating loader, and a gait for
//! any β in range by interpolation between neighbours.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::IoGains;
use super::VirtualConstraint;
use crate::walker::{Params, SimConfig, State, StateBox};

/// Schema version written and accepted.
pub const GAITS_SCHEMA: u32 = 1;

/// The library shipped with the crate.
pub const EMBEDDED_GAITS: &str = include_str!("../../assets/gaits.json");

/// How the library was made.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct GaitProvenance {
    /// The command line that generated the library, as typed.
    pub command: String,
    /// The commit of the binary that generated it (short hash, `-dirty` or "unknown").
    pub commit: String,
    /// The optimisation objective in words, with its weights.
    pub objective: String,
    /// Wall-clock time the optimisation took (s).
    pub wall_time_s: f64,
    /// SHA-256 of the walker file the library was made for (see
    /// [`crate::walker::WalkerSpec::sha256`]); empty in files older than walker files.
    #[serde(default)]
    pub walker_sha256: String,
}

/// One gait: the constraint and its closed-loop periodic orbit under π0.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct GaitRecord {
    /// `|q1|` at the strike (rad).
    pub beta: f64,
    /// Constraint parameter θ (close to β; π0's transient moves the strike slightly).
    pub theta: f64,
    /// Coefficients `[b1, b2, b3, b4]` of the constraint's cubic `p(q1)`.
    pub coeffs: [f64; 4],
    /// Closed-loop post-impact state `(q1, q2, dq1, dq2)`.
    pub fixed_point: [f64; 4],
    /// Duration of one step of the orbit (s).
    pub period: f64,
    /// Largest `|u|` of π0 over the step (N m).
    pub peak_torque: f64,
    /// Spectral radius of the Poincaré map's Jacobian at the fixed point (< 1: stable).
    pub spectral_radius: f64,
    /// Fraction of hold periods in which π0's torque was clipped at the limit.
    #[serde(default)]
    pub saturated_fraction: f64,
    /// Smallest vertical ground reaction at the stance foot over the step (N).
    #[serde(default)]
    pub min_grf: f64,
    /// Output rate just after the strike (0 for an HZD-invariant gait).
    #[serde(default)]
    pub dy_post: f64,
    /// Norm of the periodic-orbit residual `post - fixed_point` after one step.
    #[serde(default)]
    pub residual: f64,
    /// The optimisation objective's value at this gait (`gait::optimise::OBJECTIVE`).
    #[serde(default)]
    pub cost: f64,
    /// Closed-loop orbit every hold period, from the post-impact state to the pre-impact one.
    pub orbit: Vec<[f64; 4]>,
}

/// The file.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct GaitFile {
    /// Schema version of the file (must equal [`GAITS_SCHEMA`]).
    pub schema: u32,
    /// How the library was made.
    pub generator: GaitProvenance,
    /// The walker's physical parameters the gaits were optimised for.
    pub params: Params,
    /// The simulator's rules (hold period, fall rules) the gaits are periodic orbits of.
    pub sim: SimConfig,
    /// π0's feedback gains used for every gait.
    pub gains: IoGains,
    /// The walker's test domain (the paper's in files that predate it).
    #[serde(default)]
    pub test_domain: StateBox,
    /// The gaits, sorted by strictly increasing β.
    pub gaits: Vec<GaitRecord>,
}

/// Why a gait library could not be read, or a gait not taken from it.
#[derive(Debug, Error)]
pub enum LibraryError {
    /// The text is not JSON of the library's format.
    #[error("gait library is not valid JSON for schema {GAITS_SCHEMA}: {0}")]
    Parse(#[from] serde_json::Error),
    /// The file's schema version is not the one this build reads.
    #[error(
        "gait library has schema {found}, this build reads schema {GAITS_SCHEMA}; regenerate it with `gaitreach gaits`"
    )]
    Schema {
        /// The schema version found in the file.
        found: u32,
    },
    /// Fewer than 2 gaits (the count is given), too few to interpolate.
    #[error("gait library holds {0} gaits; at least 2 are needed to interpolate")]
    TooFew(usize),
    /// A gait (or, at index 0, the file's parameters) fails validation.
    #[error("gait {index}: {what}")]
    Invalid {
        /// Index of the offending gait (0 for a file-wide field).
        index: usize,
        /// What is wrong with it.
        what: String,
    },
    /// The requested β lies outside the library's β range.
    #[error("β = {beta} is outside the library's range [{lo}, {hi}]")]
    OutOfRange {
        /// The requested β (rad).
        beta: f64,
        /// The library's smallest β (rad).
        lo: f64,
        /// The library's largest β (rad).
        hi: f64,
    },
}

/// A gait ready to use (interpolated or a library entry).
#[derive(Clone, Debug)]
pub struct Gait {
    /// The gait's strike angle `|q1|` (rad).
    pub beta: f64,
    /// The gait's virtual constraint (θ and the cubic's coefficients).
    pub vc: VirtualConstraint,
    /// Closed-loop post-impact state of its periodic orbit (rad, rad/s).
    pub fixed_point: State,
    /// Duration of one step (s).
    pub period: f64,
    /// Closed-loop orbit every hold period, post-impact state first, pre-impact state last.
    pub orbit: Vec<State>,
}

/// The validated library.
#[derive(Clone, Debug)]
pub struct Library {
    /// The validated file.
    pub file: GaitFile,
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl Library {
    /// The embedded default library.
    pub fn embedded() -> Result<Self, LibraryError> {
        Self::from_json(EMBEDDED_GAITS)
    }

    /// Parses and validates a library file.
    pub fn from_json(text: &str) -> Result<Self, LibraryError> {
        let file: GaitFile = serde_json::from_str(text)?;
        Self::from_file(file)
    }

    /// Validates an already parsed library file.
    pub fn from_file(file: GaitFile) -> Result<Self, LibraryError> {
        if file.schema != GAITS_SCHEMA {
            return Err(LibraryError::Schema { found: file.schema });
        }
        if file.gaits.len() < 2 {
            return Err(LibraryError::TooFew(file.gaits.len()));
        }
        let bad = |index: usize, what: &str| LibraryError::Invalid {
            index,
            what: what.to_string(),
        };
        let p = &file.params;
        if !(finite(&[
            p.leg_length_m,
            p.leg_mass_kg,
            p.hip_mass_kg,
            p.gravity,
            p.torque_limit_nm,
        ]) && p.leg_length_m > 0.0
            && p.leg_mass_kg > 0.0
            && p.hip_mass_kg > 0.0
            && p.torque_limit_nm > 0.0)
        {
            return Err(bad(0, "robot parameters must be finite and positive"));
        }
        if !(file.sim.hold_s > 0.0 && file.sim.hold_s.is_finite()) {
            return Err(bad(0, "hold period must be positive"));
        }
        let d = &file.test_domain;
        if !(0..4).all(|j| d.lo[j].is_finite() && d.hi[j].is_finite() && d.lo[j] < d.hi[j]) {
            return Err(bad(
                0,
                "test domain must be finite with lo < hi on every axis",
            ));
        }
        let mut last_beta = f64::NEG_INFINITY;
        for (i, g) in file.gaits.iter().enumerate() {
            if !finite(&[g.beta, g.theta, g.period, g.peak_torque, g.spectral_radius]) {
                return Err(bad(i, "non-finite field"));
            }
            if !(0.0..0.5).contains(&g.beta) || g.beta <= 0.0 {
                return Err(bad(i, "beta must lie in (0, 0.5) rad"));
            }
            if g.beta <= last_beta {
                return Err(bad(i, "gaits must be sorted by strictly increasing beta"));
            }
            last_beta = g.beta;
            if !finite(&g.coeffs) || !finite(&g.fixed_point) {
                return Err(bad(i, "coeffs and fixed_point must be finite"));
            }
            if !(g.period > 0.0 && g.period < 5.0) {
                return Err(bad(i, "period must lie in (0, 5) s"));
            }
            if g.orbit.len() < 2 || g.orbit.iter().any(|s| !finite(s)) {
                return Err(bad(i, "orbit needs at least 2 finite samples"));
            }
        }
        Ok(Self { file })
    }

    /// The walker's physical parameters.
    pub fn params(&self) -> Params {
        self.file.params
    }

    /// The simulator's rules the gaits were made under.
    pub fn sim_config(&self) -> SimConfig {
        self.file.sim
    }

    /// π0's feedback gains.
    pub fn gains(&self) -> IoGains {
        self.file.gains
    }

    /// The walker's test domain: the evaluation's test grid, calibration's samples and the
    /// audits' states lie in it.
    pub fn test_domain(&self) -> StateBox {
        self.file.test_domain
    }

    /// SHA-256 of the walker file this library was made for (empty if it predates them).
    pub fn walker_sha256(&self) -> &str {
        &self.file.generator.walker_sha256
    }

    /// The library entries, sorted by increasing β.
    pub fn records(&self) -> &[GaitRecord] {
        &self.file.gaits
    }

    /// Whether `q1` decreases strictly along every orbit (the target functions' fast
    /// sorted search relies on it).
    pub fn orbits_decrease_in_q1(&self) -> bool {
        self.file
            .gaits
            .iter()
            .all(|g| g.orbit.windows(2).all(|p| p[1][0] < p[0][0]))
    }

    /// Library β values.
    pub fn betas(&self) -> Vec<f64> {
        self.file.gaits.iter().map(|g| g.beta).collect()
    }

    /// `(β_min, β_max)`.
    pub fn range(&self) -> (f64, f64) {
        let g = &self.file.gaits;
        (g[0].beta, g[g.len() - 1].beta)
    }

    /// The neighbouring entries of `beta` and the blend weight of the upper one.
    pub fn bracket(&self, beta: f64) -> Result<(usize, usize, f64), LibraryError> {
        let (lo, hi) = self.range();
        let tol = 1e-9;
        if !beta.is_finite() || beta < lo - tol || beta > hi + tol {
            return Err(LibraryError::OutOfRange { beta, lo, hi });
        }
        let b = beta.clamp(lo, hi);
        let g = &self.file.gaits;
        let j = g.partition_point(|r| r.beta < b).clamp(1, g.len() - 1);
        let i = j - 1;
        let w = (b - g[i].beta) / (g[j].beta - g[i].beta);
        Ok((i, j, w.clamp(0.0, 1.0)))
    }

    /// Number of samples of the orbit blended between entries `i` and `j` with weight `w`.
    pub fn orbit_len(&self, i: usize, j: usize, w: f64) -> usize {
        let (a, b) = (&self.file.gaits[i], &self.file.gaits[j]);
        let n = a.orbit.len() as f64 + w * (b.orbit.len() as f64 - a.orbit.len() as f64);
        n.round().max(2.0) as usize
    }

    /// Sample `k` of `n` of the orbit blended at equal phase between entries `i` and `j`
    /// with weight `w` on `j`: the one definition of an interpolated orbit.
    #[inline]
    pub fn orbit_sample(&self, i: usize, j: usize, w: f64, n: usize, k: usize) -> [f64; 4] {
        let s = k as f64 / (n - 1).max(1) as f64;
        let pa = sample_at_phase(&self.file.gaits[i].orbit, s);
        let pb = sample_at_phase(&self.file.gaits[j].orbit, s);
        std::array::from_fn(|r| pa[r] + w * (pb[r] - pa[r]))
    }

    /// A gait for any β in range: coefficients, θ, fixed point and period interpolated
    /// linearly; orbits blended at equal phase.
    pub fn gait(&self, beta: f64) -> Result<Gait, LibraryError> {
        let (i, j, w) = self.bracket(beta)?;
        let (a, b) = (&self.file.gaits[i], &self.file.gaits[j]);
        let lerp = |x: f64, y: f64| x + w * (y - x);
        let coeffs = std::array::from_fn(|k| lerp(a.coeffs[k], b.coeffs[k]));
        let fp: [f64; 4] = std::array::from_fn(|k| lerp(a.fixed_point[k], b.fixed_point[k]));
        let n = self.orbit_len(i, j, w);
        let orbit = (0..n)
            .map(|k| State::from(self.orbit_sample(i, j, w, n, k)))
            .collect();
        Ok(Gait {
            beta,
            vc: VirtualConstraint {
                theta: lerp(a.theta, b.theta),
                coeffs,
            },
            fixed_point: State::from(fp),
            period: lerp(a.period, b.period),
            orbit,
        })
    }
}

/// Linear interpolation along an orbit at phase `s ∈ [0, 1]` (by sample index).
fn sample_at_phase(orbit: &[[f64; 4]], s: f64) -> [f64; 4] {
    let f = s.clamp(0.0, 1.0) * (orbit.len() - 1) as f64;
    let k = (f.floor() as usize).min(orbit.len() - 2);
    let w = f - k as f64;
    std::array::from_fn(|r| orbit[k][r] + w * (orbit[k + 1][r] - orbit[k][r]))
}
