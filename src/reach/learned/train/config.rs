//! Training configuration (TOML, `configs/*.toml`), saved beside every checkpoint.

use serde::{Deserialize, Serialize};

use crate::reach::learned::{ArchError, OutputForm, ValueArch};

/// Why a training config is unusable.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The text is not TOML of the config's format (unknown fields included).
    #[error("not a valid training config (TOML): {0}")]
    Toml(#[from] toml::de::Error),
    /// A setting is out of range or inconsistent with another (which rule it breaks).
    #[error("{0}")]
    Invalid(&'static str),
    /// The architecture the config describes fails validation.
    #[error("unusable architecture: {0}")]
    Arch(#[from] ArchError),
}

fn d_w0() -> f64 {
    30.0
}
fn d_horizon() -> f64 {
    0.5
}
fn d_intervals() -> usize {
    4
}
fn d_one() -> f64 {
    1.0
}
fn d_curriculum() -> f64 {
    0.5
}
fn d_lr_final() -> f64 {
    0.1
}
fn d_torque() -> f64 {
    4.0
}
fn d_ckpt() -> u64 {
    200
}
fn d_log() -> u64 {
    20
}
fn d_eval() -> usize {
    8192
}
fn d_sup_batch() -> usize {
    2048
}
fn d_sup_near_below() -> f64 {
    0.3
}
fn d_half() -> f64 {
    0.5
}

/// One training run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Name (recorded in the asset).
    pub name: String,
    /// Seed of the network initialisation and of the samplers.
    pub seed: u64,
    /// Hidden width of every sine layer.
    pub width: usize,
    /// Sine layers (the first takes the 6 inputs).
    pub layers: usize,
    /// How the network output becomes a value.
    pub form: OutputForm,
    /// Output scale (value units for `deep_reach`, 1/s for `exact_boundary`).
    pub scale: f64,
    /// Sine frequency `w0` of the layers (default 30, as DeepReach).
    #[serde(default = "d_w0")]
    pub w0: f64,
    /// Horizon `T` of the value function (s; default 0.5).
    #[serde(default = "d_horizon")]
    pub horizon: f64,
    /// Number of Seq2seq sub-intervals of `[0, T]`, one network each (default 4).
    #[serde(default = "d_intervals")]
    pub intervals: usize,
    /// PDE samples per iteration (uniform over domain × β range × curriculum time).
    pub batch: usize,
    /// Switching-surface samples per iteration (loss h3).
    pub reset_batch: usize,
    /// Iterations per sub-interval.
    pub iterations: u64,
    /// Wall-time schedule instead: each sub-interval trains for this many seconds (0: use
    /// `iterations`). For equal-wall-time budget studies; not bit-reproducible on resume.
    #[serde(default)]
    pub interval_wall_s: f64,
    /// DeepReach form only: fraction of each sub-interval on the boundary loss alone.
    #[serde(default)]
    pub pretrain: f64,
    /// Fraction of a sub-interval's iterations over which sampled time grows to the full
    /// sub-interval.
    #[serde(default = "d_curriculum")]
    pub curriculum: f64,
    /// Adam learning rate; cosine-decayed to `lr · lr_final` over each sub-interval.
    pub lr: f64,
    /// Final learning rate as a fraction of `lr`, reached at the end of each sub-interval
    /// (default 0.1).
    #[serde(default = "d_lr_final")]
    pub lr_final: f64,
    /// Loss weights λ1..λ4 (fixed): λ1 weights h1, the HJ residual (default 1).
    #[serde(default = "d_one")]
    pub lambda_h1: f64,
    /// Weight λ2 of h2, the boundary term (DeepReach form only; default 1).
    #[serde(default = "d_one")]
    pub lambda_h2: f64,
    /// Weight λ3 of h3, the reset term on the switching surface (default 1).
    #[serde(default = "d_one")]
    pub lambda_h3: f64,
    /// Weight λ4 of h4, the monotonicity terms `V ≤ l` and `V(t) ≤ V(t_k)` (default 1).
    #[serde(default = "d_one")]
    pub lambda_h4: f64,
    /// Optional lower-bound term `max(-r - V, 0)` (V is a minimum of `l ≥ -r` over a
    /// trajectory, so it never lies below `-r`); 0 (default) leaves the paper's h1–h4 alone.
    #[serde(default)]
    pub lambda_lower: f64,
    /// Torque bound `|u| ≤ u_max` in the Hamiltonian.
    #[serde(default = "d_torque")]
    pub torque_max: f64,
    /// Iterations between checkpoints (default 200; a run also checkpoints on exit).
    #[serde(default = "d_ckpt")]
    pub checkpoint_every: u64,
    /// Iterations between log lines (default 20).
    #[serde(default = "d_log")]
    pub log_every: u64,
    /// Fresh samples per sub-interval for the final loss residuals.
    #[serde(default = "d_eval")]
    pub eval_samples: usize,
    /// Stop after this many seconds of wall time in total (0: no limit); a stopped run
    /// checkpoints and can be resumed.
    #[serde(default)]
    pub max_wall_s: f64,
    /// Optional supervised term: grid files (`gaitreach grid`, same horizon) whose values
    /// the network is also fitted to: with `--save-times` over the whole horizon, or
    /// horizon-only (then `V(T)` alone); sparse files are hinges at their fill. Empty
    /// (default) trains on the PDE losses alone.
    #[serde(default)]
    pub supervised: Vec<String>,
    /// Weight of the supervised term (default 1).
    #[serde(default = "d_one")]
    pub lambda_sup: f64,
    /// Supervised rows per iteration.
    #[serde(default = "d_sup_batch")]
    pub sup_batch: usize,
    /// Rows near the grid BRT come from nodes with `V_grid(T) <` this (jittered within a
    /// cell); a fraction `sup_near_fraction` of rows, the rest uniform over the grid box.
    #[serde(default = "d_sup_near_below")]
    pub sup_near_below: f64,
    /// Fraction of supervised rows drawn near the grid BRT (see `sup_near_below`; default
    /// 0.5).
    #[serde(default = "d_half")]
    pub sup_near_fraction: f64,
    /// Relative chance of each `supervised` file giving a row, one per file (empty, the
    /// default: equal chances).
    #[serde(default)]
    pub sup_weights: Vec<f64>,
    /// Optional witness hinge: bounds files (`gaitreach bounds`) of replayed audit
    /// witnesses; each row asks `V(t, x; β) ≤ J` (see `train::witness`).
    #[serde(default)]
    pub witness_bounds: Vec<String>,
    /// Weight of the witness hinge (default 1).
    #[serde(default = "d_one")]
    pub lambda_wit: f64,
    /// Witness rows per iteration.
    #[serde(default = "d_sup_batch")]
    pub wit_batch: usize,
    /// Weight of the miss hinge `V ≥ 0` at the bounds files' misses (0: off).
    #[serde(default)]
    pub lambda_miss: f64,
    /// Miss rows per iteration.
    #[serde(default = "d_sup_batch")]
    pub miss_batch: usize,
    /// Start every sub-interval's network from this exported value (`value.json`, with
    /// `value.bin` beside it) instead of a fresh initialisation: fine-tuning. The
    /// architecture must match.
    #[serde(default)]
    pub init: Option<String>,
    /// Weight of the anchor term `|c (NN - NN_init)|` on the PDE rows, which keeps a
    /// fine-tuned network near its `init` where no other term asks otherwise (0: off).
    #[serde(default)]
    pub lambda_anchor: f64,
    /// Keep the `init` value's first this many sub-interval networks as they are and train
    /// only the later ones (0, the default: train every sub-interval). Needs `init`.
    #[serde(default)]
    pub keep_intervals: usize,
    /// The training domain's lower corner `(q1, q2, dq1, dq2)` (default: the paper's,
    /// [`crate::reach::DOMAIN_LO`]; `gaitreach train --walker DIR` sets the walker's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub domain_lo: Option<[f64; 4]>,
    /// The training domain's upper corner.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub domain_hi: Option<[f64; 4]>,
}

impl TrainConfig {
    /// Parses a TOML config and validates it.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let c: TrainConfig = toml::from_str(text)?;
        c.validate()?;
        Ok(c)
    }

    /// Checks the settings' ranges, their consistency and the architecture they describe.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.batch == 0 || self.iterations == 0 {
            return Err(ConfigError::Invalid(
                "batch and iterations must be positive",
            ));
        }
        if !(0.0..1.0).contains(&self.pretrain) {
            return Err(ConfigError::Invalid(
                "pretrain must be a fraction in [0, 1)",
            ));
        }
        if !self.lr.is_finite() || self.lr <= 0.0 || !(0.0..=1.0).contains(&self.curriculum) {
            return Err(ConfigError::Invalid(
                "lr must be positive and curriculum in [0, 1]",
            ));
        }
        if !self.supervised.is_empty()
            && (self.sup_batch == 0 || !self.lambda_sup.is_finite() || self.lambda_sup < 0.0)
        {
            return Err(ConfigError::Invalid(
                "with `supervised` grids, sup_batch must be positive and lambda_sup ≥ 0",
            ));
        }
        if !self.witness_bounds.is_empty()
            && (self.wit_batch == 0 || !self.lambda_wit.is_finite() || self.lambda_wit < 0.0)
        {
            return Err(ConfigError::Invalid(
                "with `witness_bounds`, wit_batch must be positive and lambda_wit ≥ 0",
            ));
        }
        if !self.lambda_miss.is_finite()
            || self.lambda_miss < 0.0
            || (self.lambda_miss > 0.0 && (self.witness_bounds.is_empty() || self.miss_batch == 0))
        {
            return Err(ConfigError::Invalid(
                "lambda_miss must be ≥ 0, and > 0 needs witness_bounds and a positive miss_batch",
            ));
        }
        if !self.lambda_anchor.is_finite() || self.lambda_anchor < 0.0 {
            return Err(ConfigError::Invalid("lambda_anchor must be ≥ 0"));
        }
        if self.lambda_anchor > 0.0 && self.init.is_none() {
            return Err(ConfigError::Invalid(
                "lambda_anchor needs `init` (the network to stay near)",
            ));
        }
        if self.keep_intervals > 0 && (self.init.is_none() || self.keep_intervals >= self.intervals)
        {
            return Err(ConfigError::Invalid(
                "keep_intervals needs `init` and must be below `intervals` (one left to train)",
            ));
        }
        if !self.sup_weights.is_empty() && self.sup_weights.len() != self.supervised.len() {
            return Err(ConfigError::Invalid(
                "sup_weights needs one weight per `supervised` file",
            ));
        }
        Ok(self.arch((0.0, 1.0)).validate()?)
    }

    /// Iterations the schedule trains in all (the kept sub-intervals train none).
    pub fn planned_iterations(&self) -> u64 {
        self.iterations * self.intervals.saturating_sub(self.keep_intervals) as u64
    }

    /// The network architecture of this config over the gait range `beta_range` (rad).
    pub fn arch(&self, beta_range: (f64, f64)) -> ValueArch {
        let mut a = ValueArch::new(self.width, self.layers, self.form, self.scale, beta_range);
        a.w0 = self.w0;
        a.horizon = self.horizon;
        a.intervals = self.intervals;
        if let Some(lo) = self.domain_lo {
            a.domain_lo = lo;
        }
        if let Some(hi) = self.domain_hi {
            a.domain_hi = hi;
        }
        a
    }
}
