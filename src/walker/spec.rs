//! The walker file (`walker.toml`): a two-link walker described by the user — its body,
//! the simulator's rules, the gait family and the domains — validated field by field.
//!
//! A walker file is the root of a bundle (see [`crate::bundle`]): every file made for it
//! records the SHA-256 of the file's bytes ([`WalkerSpec::sha256`]), so a value trained for
//! another walker is refused instead of silently used. `configs/walkers/paper.toml` (and
//! the embedded `assets/walker.toml`) is the paper's walker.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use thiserror::Error;

use super::{Params, SimConfig};

/// Schema version written and accepted.
pub const WALKER_SCHEMA: u32 = 1;

/// The embedded walker: the paper's compass gait (`assets/walker.toml`).
pub const EMBEDDED_WALKER: &str = include_str!("../../assets/walker.toml");

/// An axis-aligned box over `(q1, q2, dq1, dq2)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateBox {
    /// Lower corner (rad, rad, rad/s, rad/s).
    pub lo: [f64; 4],
    /// Upper corner.
    pub hi: [f64; 4],
}

impl StateBox {
    /// The paper's test domain ([`crate::paper::TEST_DOMAIN_LO`]).
    pub const PAPER_TEST: Self = Self {
        lo: crate::paper::TEST_DOMAIN_LO,
        hi: crate::paper::TEST_DOMAIN_HI,
    };

    /// The paper's training domain ([`crate::reach::DOMAIN_LO`]).
    pub const PAPER_TRAINING: Self = Self {
        lo: crate::reach::DOMAIN_LO,
        hi: crate::reach::DOMAIN_HI,
    };

    /// Whether `x` lies in the box (edges included).
    pub fn contains(&self, x: &[f64; 4]) -> bool {
        (0..4).all(|j| x[j] >= self.lo[j] && x[j] <= self.hi[j])
    }

    /// Whether `other` lies inside this box.
    pub fn encloses(&self, other: &StateBox) -> bool {
        (0..4).all(|j| other.lo[j] >= self.lo[j] && other.hi[j] <= self.hi[j])
    }

    /// The box grown by `frac` of its width on every side, then clipped to `within`.
    pub fn grown(&self, frac: f64, within: &StateBox) -> StateBox {
        let mut b = *self;
        for j in 0..4 {
            let w = self.hi[j] - self.lo[j];
            b.lo[j] = (self.lo[j] - frac * w).max(within.lo[j]);
            b.hi[j] = (self.hi[j] + frac * w).min(within.hi[j]);
        }
        b
    }
}

impl Default for StateBox {
    fn default() -> Self {
        Self::PAPER_TEST
    }
}

/// The body: the physical parameters (SI units).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Body {
    /// Leg length `l` (m).
    pub leg_length_m: f64,
    /// Point mass at the middle of each leg `mL` (kg).
    pub leg_mass_kg: f64,
    /// Point mass at the hip `mH` (kg).
    pub hip_mass_kg: f64,
    /// Gravity (m/s²).
    pub gravity: f64,
    /// Hip torque bound `|u| ≤ torque_limit_nm` (N m).
    pub torque_limit_nm: f64,
}

/// The simulator's rules.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rules {
    /// Zero-order hold of the torque (s).
    pub hold_s: f64,
    /// A hip lower than this is a fall (m).
    pub hip_min_height_m: f64,
    /// A step lasting longer than this is a fall (s).
    pub max_step_s: f64,
}

/// The gait family: `count` gaits evenly spaced over `[beta_min, beta_max]` (β = |q1| at
/// the strike, rad).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaitFamily {
    /// Smallest β (rad).
    pub beta_min: f64,
    /// Largest β (rad).
    pub beta_max: f64,
    /// Number of gaits (endpoints included).
    pub count: usize,
}

impl GaitFamily {
    /// The family's β values, evenly spaced, endpoints included.
    pub fn betas(&self) -> Vec<f64> {
        let n = self.count.max(2);
        (0..n)
            .map(|k| self.beta_min + (self.beta_max - self.beta_min) * k as f64 / (n - 1) as f64)
            .collect()
    }
}

/// A walker file, parsed and validated.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WalkerSpec {
    /// Schema version ([`WALKER_SCHEMA`]).
    pub schema: u32,
    /// A short name (letters, digits, `-`, `_`): the bundle's name in the app and reports.
    pub name: String,
    /// One line on what this walker is.
    #[serde(default)]
    pub description: String,
    /// The physical parameters.
    pub body: Body,
    /// The simulator's rules.
    pub sim: Rules,
    /// The gait family.
    pub gaits: GaitFamily,
    /// The test domain: the evaluation's test grid, calibration's samples and the audits'
    /// states are drawn from it.
    pub test_domain: StateBox,
    /// The training domain of the value network; it must enclose the test domain.
    pub training_domain: StateBox,
}

/// Why a walker file was refused: each names the field and what to write instead.
#[derive(Debug, Error, PartialEq)]
pub enum WalkerSpecError {
    /// The text is not TOML of the walker file's format (or could not be written as TOML).
    #[error("not a valid walker file: {0}")]
    Parse(String),
    /// The file's schema version is not the one this build reads.
    #[error(
        "walker file has schema {found}; this build reads schema {WALKER_SCHEMA} (write `schema = {WALKER_SCHEMA}`)"
    )]
    Schema {
        /// The schema version found in the file.
        found: u32,
    },
    /// A field's value is out of range or inconsistent with another field.
    #[error("{field} = {value}: {why}")]
    Field {
        /// The field's name as written in the file.
        field: &'static str,
        /// The value given.
        value: String,
        /// What is wrong and what to write instead.
        why: String,
    },
}

fn field(field: &'static str, value: impl std::fmt::Display, why: &str) -> WalkerSpecError {
    WalkerSpecError::Field {
        field,
        value: value.to_string(),
        why: why.to_string(),
    }
}

/// The largest β accepted (rad): the impact map and the target assume a small step.
pub const BETA_LIMIT: f64 = 0.45;

impl WalkerSpec {
    /// Parses and validates a walker file's text.
    pub fn from_toml(text: &str) -> Result<Self, WalkerSpecError> {
        let spec: WalkerSpec =
            toml::from_str(text).map_err(|e| WalkerSpecError::Parse(e.to_string()))?;
        spec.validate()?;
        Ok(spec)
    }

    /// The embedded (paper) walker.
    pub fn embedded() -> Result<Self, WalkerSpecError> {
        Self::from_toml(EMBEDDED_WALKER)
    }

    /// SHA-256 (hex) of a walker file's bytes: the identity every bundle file records.
    pub fn sha256(text: &str) -> String {
        let digest = Sha256::digest(text.as_bytes());
        digest.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// Every rule a walker must satisfy; the first broken one is returned.
    pub fn validate(&self) -> Result<(), WalkerSpecError> {
        if self.schema != WALKER_SCHEMA {
            return Err(WalkerSpecError::Schema { found: self.schema });
        }
        let name_ok = !self.name.is_empty()
            && self.name.len() <= 40
            && self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if !name_ok {
            return Err(field(
                "name",
                format!("{:?}", self.name),
                "use 1–40 letters, digits, `-` or `_`",
            ));
        }
        self.validate_body()?;
        self.validate_rules()?;
        self.validate_gaits()?;
        self.validate_domains()
    }

    fn validate_body(&self) -> Result<(), WalkerSpecError> {
        let b = &self.body;
        let positive = [
            (
                "body.leg_length_m",
                b.leg_length_m,
                "a leg length in metres",
            ),
            ("body.leg_mass_kg", b.leg_mass_kg, "a leg mass in kilograms"),
            ("body.hip_mass_kg", b.hip_mass_kg, "a hip mass in kilograms"),
            ("body.gravity", b.gravity, "gravity in m/s² (9.81 on Earth)"),
            (
                "body.torque_limit_nm",
                b.torque_limit_nm,
                "a hip torque bound in N m (the paper's is 4)",
            ),
        ];
        for (name, v, what) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(field(name, v, &format!("must be finite and > 0: {what}")));
            }
        }
        if b.leg_length_m > 10.0 {
            return Err(field(
                "body.leg_length_m",
                b.leg_length_m,
                "legs over 10 m are outside the model's range",
            ));
        }
        Ok(())
    }

    fn validate_rules(&self) -> Result<(), WalkerSpecError> {
        let s = &self.sim;
        if !(s.hold_s.is_finite() && s.hold_s > 0.0 && s.hold_s <= 0.01) {
            return Err(field(
                "sim.hold_s",
                s.hold_s,
                "the torque hold must lie in (0, 0.01] s (the paper's is 0.001)",
            ));
        }
        let l = self.body.leg_length_m;
        if !(s.hip_min_height_m.is_finite() && s.hip_min_height_m > 0.0 && s.hip_min_height_m < l) {
            return Err(field(
                "sim.hip_min_height_m",
                s.hip_min_height_m,
                &format!("must lie in (0, leg length {l} m): a hip lower than it is a fall"),
            ));
        }
        if !(s.max_step_s.is_finite() && s.max_step_s > 10.0 * s.hold_s && s.max_step_s <= 10.0) {
            return Err(field(
                "sim.max_step_s",
                s.max_step_s,
                "must lie in (10 holds, 10 s]: a longer step is a fall",
            ));
        }
        Ok(())
    }

    fn validate_gaits(&self) -> Result<(), WalkerSpecError> {
        let g = &self.gaits;
        if !(2..=101).contains(&g.count) {
            return Err(field(
                "gaits.count",
                g.count,
                "need 2 to 101 gaits (the paper uses 21)",
            ));
        }
        if !(g.beta_min.is_finite() && g.beta_min > 0.0) {
            return Err(field(
                "gaits.beta_min",
                g.beta_min,
                "must be finite and > 0 rad",
            ));
        }
        if !(g.beta_max.is_finite() && g.beta_max > g.beta_min && g.beta_max <= BETA_LIMIT) {
            return Err(field(
                "gaits.beta_max",
                g.beta_max,
                &format!("must lie in (beta_min = {}, {BETA_LIMIT}] rad", g.beta_min),
            ));
        }
        if g.beta_min < 0.02 {
            return Err(field(
                "gaits.beta_min",
                g.beta_min,
                "steps under 0.02 rad strike before the impact threshold: no gait can exist",
            ));
        }
        // At the strike both feet are on the ground and the hip is at l·cos β: below the
        // fall height, every step of the family ends in a fall.
        let l = self.body.leg_length_m;
        let hip_at_strike = l * g.beta_max.cos();
        if hip_at_strike <= self.sim.hip_min_height_m {
            return Err(field(
                "gaits.beta_max",
                g.beta_max,
                &format!(
                    "no stable gait: the hip is at {hip_at_strike:.3} m at the strike, under \
                     sim.hip_min_height_m = {} m, so every step falls",
                    self.sim.hip_min_height_m
                ),
            ));
        }
        Ok(())
    }

    fn validate_domains(&self) -> Result<(), WalkerSpecError> {
        for (name, b) in [
            ("test_domain", &self.test_domain),
            ("training_domain", &self.training_domain),
        ] {
            for j in 0..4 {
                if !(b.lo[j].is_finite() && b.hi[j].is_finite() && b.lo[j] < b.hi[j]) {
                    return Err(field(
                        name,
                        format!("lo {:?} hi {:?}", b.lo, b.hi),
                        &format!("axis {j}: lo must be finite and below hi"),
                    ));
                }
            }
        }
        if !self.training_domain.encloses(&self.test_domain) {
            return Err(field(
                "training_domain",
                format!(
                    "lo {:?} hi {:?}",
                    self.training_domain.lo, self.training_domain.hi
                ),
                "must enclose test_domain: the value is queried on every test state",
            ));
        }
        // The gaits' strikes (q1 = ±β, q2 = ∓2β) must be test states, or no test state is
        // near a gait.
        let b = self.gaits.beta_max;
        let t = &self.test_domain;
        if !(t.lo[0] <= -b && t.hi[0] >= b && t.lo[1] <= -2.0 * b && t.hi[1] >= 2.0 * b) {
            return Err(field(
                "test_domain",
                format!("lo {:?} hi {:?}", t.lo, t.hi),
                &format!(
                    "must hold the strikes of every gait: q1 over ±{b}, q2 over ±{:.4} (2·beta_max)",
                    2.0 * b
                ),
            ));
        }
        Ok(())
    }

    /// The physical parameters as the dynamics take them.
    pub fn params(&self) -> Params {
        let b = &self.body;
        Params {
            leg_length_m: b.leg_length_m,
            leg_mass_kg: b.leg_mass_kg,
            hip_mass_kg: b.hip_mass_kg,
            gravity: b.gravity,
            torque_limit_nm: b.torque_limit_nm,
        }
    }

    /// The simulator's configuration: the file's rules on the paper's integrator settings.
    pub fn sim_config(&self) -> SimConfig {
        SimConfig {
            hold_s: self.sim.hold_s,
            hip_min_height_m: self.sim.hip_min_height_m,
            max_step_s: self.sim.max_step_s,
            ..SimConfig::default()
        }
    }

    /// The walker file's text for these settings (what `gaitreach pipeline` could write
    /// for a walker made in code).
    pub fn to_toml(&self) -> Result<String, WalkerSpecError> {
        toml::to_string(self).map_err(|e| WalkerSpecError::Parse(e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_walker_is_the_papers() {
        let s = WalkerSpec::embedded().unwrap();
        assert_eq!(s.params(), Params::default());
        assert_eq!(s.sim_config(), SimConfig::default());
        assert_eq!(s.test_domain, StateBox::PAPER_TEST);
        assert_eq!(s.training_domain, StateBox::PAPER_TRAINING);
        assert_eq!(s.gaits.count, 21);
        assert_eq!(s.gaits.betas()[0], 0.072);
        assert_eq!(s.gaits.betas()[20], 0.145);
    }

    #[test]
    fn the_file_round_trips_through_toml() {
        let s = WalkerSpec::embedded().unwrap();
        let back = WalkerSpec::from_toml(&s.to_toml().unwrap()).unwrap();
        assert_eq!(s, back);
    }

    /// Each broken file is refused with an error that names the field at fault.
    #[test]
    fn bad_walker_files_each_name_their_field() {
        let good = EMBEDDED_WALKER;
        let cases: &[(&str, &str, &str)] = &[
            (
                "hip_mass_kg = 1.0",
                "hip_mass_kg = -1.0",
                "body.hip_mass_kg",
            ),
            ("leg_mass_kg = 1.0", "leg_mass_kg = 0.0", "body.leg_mass_kg"),
            (
                "torque_limit_nm = 4.0",
                "torque_limit_nm = 0.0",
                "body.torque_limit_nm",
            ),
            (
                "leg_length_m = 1.0",
                "leg_length_m = nan",
                "body.leg_length_m",
            ),
            ("gravity = 9.81", "gravity = -9.81", "body.gravity"),
            ("hold_s = 0.001", "hold_s = 0.0", "sim.hold_s"),
            (
                "hip_min_height_m = 0.5",
                "hip_min_height_m = 1.5",
                "sim.hip_min_height_m",
            ),
            ("max_step_s = 1.2", "max_step_s = 0.001", "sim.max_step_s"),
            ("count = 21", "count = 1", "gaits.count"),
            ("beta_max = 0.145", "beta_max = 0.05", "gaits.beta_max"),
            ("beta_min = 0.072", "beta_min = 0.01", "gaits.beta_min"),
            // No stable gait: the hip would be under the fall height at every strike.
            (
                "hip_min_height_m = 0.5",
                "hip_min_height_m = 0.995",
                "no stable gait",
            ),
            ("schema = 1", "schema = 7", "schema 7"),
            ("name = \"paper\"", "name = \"my walker!\"", "name"),
            (
                "lo = [-0.3, -1.0, -1.0, -2.5]",
                "lo = [-0.3, -1.0, -9.0, -2.5]",
                "must enclose test_domain",
            ),
            (
                "lo = [-0.3, -1.0, -1.0, -2.5]",
                "lo = [-0.1, -1.0, -1.0, -2.5]",
                "strikes of every gait",
            ),
            ("leg_length_m = 1.0", "leg_length = 1.0", "unknown field"),
            ("[body]", "[bodyy]", "not a valid walker file"),
        ];
        for (from, to, says) in cases {
            assert!(good.contains(from), "fixture lost {from:?}");
            let bad = good.replacen(from, to, 1);
            let err = WalkerSpec::from_toml(&bad).expect_err(to).to_string();
            assert!(
                err.contains(says),
                "{to:?} gave {err:?}, not naming {says:?}"
            );
        }
    }

    #[test]
    fn the_hash_is_of_the_bytes() {
        let a = WalkerSpec::sha256(EMBEDDED_WALKER);
        assert_eq!(a.len(), 64);
        assert_ne!(a, WalkerSpec::sha256(&format!("{EMBEDDED_WALKER}\n")));
    }
}
