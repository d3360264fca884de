//! The value asset: `value.json` (schema, architecture, provenance, quality figures) beside
//! `value.bin` (burnpack record bytes of the network chain). Every mismatch between the two
//! is an error, never a panic: `value.json` records the SHA-256 of `value.bin`
//! ([`AssetMeta::weights_sha256`]), checked before the weights are read, and
//! [`check_plausible`] rejects a model that is finite but not a value function.

use std::collections::BTreeMap;

use burn::module::Module;
use burn::prelude::Device;
use burn::store::ModuleRecord;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use thiserror::Error;

use super::arch::{ArchError, ValueArch};
use super::kernel::NetF32;
use super::network::{ChainModule, dense_from_linear};
use crate::gait::{Library, LibraryError};
use crate::reach::{TARGET_RADIUS, ValueFunction, ValueQuery};

/// Version of the `value.json` layout.
pub const VALUE_SCHEMA: u32 = 1;

/// Why a value asset could not be loaded, checked or written.
#[derive(Debug, Error)]
pub enum AssetError {
    /// `value.json` is not JSON of the metadata's format.
    #[error("value metadata is not valid JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// `value.json`'s schema version is not the one this build reads.
    #[error("value metadata has schema {found}, this build reads schema {VALUE_SCHEMA}")]
    Schema {
        /// The schema version found in the file.
        found: u32,
    },
    /// The recorded architecture fails validation.
    #[error("value metadata describes an unusable architecture: {0}")]
    Arch(#[from] ArchError),
    /// The weight bytes are not a burn record (the decoder's message).
    #[error("value weights are not a readable burn record: {0}")]
    Record(String),
    /// The weights' shapes or values do not fit the recorded architecture (what differs).
    #[error("value weights do not match the metadata: {0}")]
    Mismatch(String),
    /// The gait library the value is defined over could not be loaded or queried.
    #[error("gait library: {0}")]
    Library(LibraryError),
    /// An asset file could not be read (path and I/O error).
    #[error("cannot read value asset: {0}")]
    Io(String),
    /// The weights' SHA-256 differs from the one `value.json` records.
    #[error(
        "the weights do not match value.json (SHA-256 {found}, value.json records {expected}): \
         the file is corrupted or from another export. Restore the committed assets/value.bin \
         (git checkout assets/value.bin), or load the value.json written beside these weights \
         by `gaitreach export`"
    )]
    Integrity {
        /// The SHA-256 recorded in `value.json` (hex).
        expected: String,
        /// The SHA-256 of the weights given (lower-case hex).
        found: String,
    },
    /// The weights load but fail [`check_plausible`] (which test failed).
    #[error(
        "the weights load but do not behave like a value function ({0}); re-export them with \
         `gaitreach export`, or restore the committed assets/value.bin"
    )]
    Implausible(String),
}

/// Where an asset came from and how good it is (free-form figures in `quality`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// The training command line, as typed (from the run's `config.toml` header).
    #[serde(default)]
    pub command: String,
    /// The `gaitreach export` command line that wrote the asset.
    #[serde(default)]
    pub export_command: String,
    /// The commit of the binary that trained the run (from the run's `config.toml` header).
    #[serde(default)]
    pub commit: String,
    /// The training config's name.
    #[serde(default)]
    pub config_name: String,
    /// The training config as written (TOML text).
    #[serde(default)]
    pub config: String,
    /// Training iterations done in all.
    #[serde(default)]
    pub iterations: u64,
    /// Wall time spent training in all (s).
    #[serde(default)]
    pub wall_s: f64,
    /// The burn backends that trained the run, joined by `+` in order.
    #[serde(default)]
    pub backend: String,
    /// Loss residuals on fresh samples, per name (`h1`..`h4`, per sub-interval).
    #[serde(default)]
    pub final_losses: BTreeMap<String, f64>,
    /// The quality figures measured at export (a serialised `Quality`; null if absent).
    #[serde(default)]
    pub quality: serde_json::Value,
    /// A free-form note given at export.
    #[serde(default)]
    pub note: String,
    /// SHA-256 of the walker file the value was trained for (empty in older files).
    #[serde(default)]
    pub walker_sha256: String,
}

/// `value.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AssetMeta {
    /// Schema version of the layout (must equal [`VALUE_SCHEMA`]).
    pub schema: u32,
    /// The network chain's architecture, which the weights must fit.
    pub arch: ValueArch,
    /// SHA-256 of `value.bin` (lower-case hex), written by `gaitreach export`. Files from
    /// before it was recorded have none and load unchecked.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights_sha256: Option<String>,
    /// Where the asset came from and how good it is.
    #[serde(default)]
    pub provenance: Provenance,
}

/// SHA-256 of `bytes`, lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

impl AssetMeta {
    /// Metadata of the current schema with no recorded weights hash.
    pub fn new(arch: ValueArch, provenance: Provenance) -> Self {
        Self {
            schema: VALUE_SCHEMA,
            arch,
            weights_sha256: None,
            provenance,
        }
    }

    /// Checks `weights` against the recorded SHA-256 (nothing to check without one).
    pub fn verify_weights(&self, weights: &[u8]) -> Result<(), AssetError> {
        let Some(expected) = &self.weights_sha256 else {
            return Ok(());
        };
        let found = sha256_hex(weights);
        if found.eq_ignore_ascii_case(expected.trim()) {
            Ok(())
        } else {
            Err(AssetError::Integrity {
                expected: expected.clone(),
                found,
            })
        }
    }

    /// Parses `value.json`, checking its schema version and validating the architecture.
    pub fn parse(text: &str) -> Result<Self, AssetError> {
        #[derive(Deserialize)]
        struct Head {
            schema: u32,
        }
        let head: Head = serde_json::from_str(text)?;
        if head.schema != VALUE_SCHEMA {
            return Err(AssetError::Schema { found: head.schema });
        }
        let meta: AssetMeta = serde_json::from_str(text)?;
        meta.arch.validate()?;
        Ok(meta)
    }
}

/// Loads record bytes into a chain of the given architecture (on the plain flex device).
pub fn chain_from_record(arch: &ValueArch, weights: &[u8]) -> Result<ChainModule, AssetError> {
    let record = ModuleRecord::from_bytes(burn::tensor::Bytes::from_bytes_vec(weights.to_vec()))
        .map_err(|e| AssetError::Record(format!("{e:?}")))?;
    let device = Device::flex();
    let skeleton = ChainModule::init(arch.intervals, arch.width, arch.layers, arch.w0, 0, &device);
    skeleton
        .try_load_record(record)
        .map_err(|e| AssetError::Mismatch(format!("{e:?}")))
}

/// Record bytes of a chain.
pub fn chain_to_bytes(chain: ChainModule) -> Result<Vec<u8>, AssetError> {
    let bytes = chain
        .into_record()
        .into_bytes()
        .map_err(|e| AssetError::Record(format!("{e:?}")))?;
    Ok(bytes.to_vec())
}

/// The chain as plain f32 kernels, shapes checked against the architecture.
pub fn nets_from_chain(arch: &ValueArch, chain: &ChainModule) -> Result<Vec<NetF32>, AssetError> {
    if chain.nets.len() != arch.intervals {
        return Err(AssetError::Mismatch(format!(
            "{} networks for {} sub-intervals",
            chain.nets.len(),
            arch.intervals
        )));
    }
    let bad = |what: &str| AssetError::Mismatch(what.to_string());
    chain
        .nets
        .iter()
        .map(|net| {
            if net.layers.len() != arch.layers {
                return Err(bad("number of layers"));
            }
            let layers = net
                .layers
                .iter()
                .map(|l| dense_from_linear(l).ok_or_else(|| bad("layer tensor")))
                .collect::<Result<Vec<_>, _>>()?;
            let out = dense_from_linear(&net.out).ok_or_else(|| bad("output tensor"))?;
            let finite = layers
                .iter()
                .chain(std::iter::once(&out))
                .all(|d| d.w_t.iter().chain(&d.b).all(|v| v.is_finite()));
            if !finite {
                return Err(bad("non-finite weights"));
            }
            let mut n_in = super::network::N_INPUTS;
            for d in &layers {
                if d.n_in != n_in || d.n_out != arch.width {
                    return Err(bad("layer shape"));
                }
                n_in = d.n_out;
            }
            if out.n_in != arch.width || out.n_out != 1 {
                return Err(bad("output shape"));
            }
            Ok(NetF32::new(layers, out, arch.w0 as f32))
        })
        .collect()
}

pub(super) fn nets_from_record(
    arch: &ValueArch,
    weights: &[u8],
) -> Result<Vec<NetF32>, AssetError> {
    let chain = chain_from_record(arch, weights)?;
    nets_from_chain(arch, &chain)
}

/// Lowest `V(T, x; β)` a plausible model gives anywhere probed. The true value is at least
/// `−r` (`l ≥ −r`); learned models undershoot it (the shipped one to about −0.45 on its
/// orbits), so this is `−5 r`: a corrupted chain that reads ≈ −2 everywhere fails.
pub const PLAUSIBLE_FLOOR: f64 = -5.0 * TARGET_RADIUS;
/// Share of the probes on each side (orbits inside, far corners outside) that must agree.
pub const PLAUSIBLE_SHARE: f64 = 0.9;

/// A coarse check that a loaded model is a value function of this gait library: finite
/// everywhere probed, `V(T, x; β) ≤ 0` on (at least 90 % of) 8 states of each library
/// gait's own orbit, `V(T, x; β) > 0` at (at least 90 % of) the 16 corners of the paper's
/// test box at three gaits, and never below [`PLAUSIBLE_FLOOR`]. 216 queries. It catches
/// garbage weights with the right shapes; the SHA-256 in `value.json` catches the rest.
pub fn check_plausible(vf: &dyn ValueFunction, lib: &Library) -> Result<(), AssetError> {
    let t = vf.horizon();
    if !(t.is_finite() && t > 0.0) {
        return Err(AssetError::Implausible(format!("horizon {t}")));
    }
    let mut inside = Vec::new();
    for beta in lib.betas() {
        let gait = lib.gait(beta).map_err(AssetError::Library)?;
        let m = gait.orbit.len();
        if m < 2 {
            continue;
        }
        for k in 0..8 {
            let s = gait.orbit[k * (m - 1) / 7];
            inside.push(ValueQuery {
                t,
                x: [s[0], s[1], s[2], s[3]],
                beta,
            });
        }
    }
    let (lo, hi) = (lib.test_domain().lo, lib.test_domain().hi);
    let (blo, bhi) = lib.range();
    let mut outside = Vec::new();
    for corner in 0..16 {
        let x: [f64; 4] = std::array::from_fn(|k| if corner >> k & 1 == 1 { hi[k] } else { lo[k] });
        for beta in [blo, 0.5 * (blo + bhi), bhi] {
            outside.push(ValueQuery { t, x, beta });
        }
    }
    let v_in = vf.values(&inside);
    let v_out = vf.values(&outside);
    if v_in.len() != inside.len() || v_out.len() != outside.len() {
        return Err(AssetError::Implausible(
            "a batch query came back short".into(),
        ));
    }
    let all = v_in.iter().chain(&v_out);
    if let Some(k) = all.clone().position(|v| !v.is_finite()) {
        return Err(AssetError::Implausible(format!(
            "a non-finite value at probe {k}"
        )));
    }
    let lowest = all.fold(f64::INFINITY, |a, v| a.min(*v));
    if lowest < PLAUSIBLE_FLOOR {
        return Err(AssetError::Implausible(format!(
            "V reaches {lowest:.2}, below the floor {PLAUSIBLE_FLOOR:.2} (V >= -r = {:.2})",
            -TARGET_RADIUS
        )));
    }
    let share = |v: &[f64], ok: fn(f64) -> bool| {
        v.iter().filter(|a| ok(**a)).count() as f64 / v.len().max(1) as f64
    };
    let on_orbits = share(&v_in, |v| v <= 0.0);
    if on_orbits < PLAUSIBLE_SHARE {
        return Err(AssetError::Implausible(format!(
            "V(T) <= 0 on only {:.0} % of states on the gaits' own orbits",
            100.0 * on_orbits
        )));
    }
    let far = share(&v_out, |v| v > 0.0);
    if far < PLAUSIBLE_SHARE {
        return Err(AssetError::Implausible(format!(
            "V(T) > 0 at only {:.0} % of the test box's corners",
            100.0 * far
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reach::learned::{EMBEDDED_VALUE_BIN, EMBEDDED_VALUE_JSON, LearnedValue};

    /// `V ≡ c`: the shape of a corrupted chain that reads the same everywhere.
    struct Constant(f64);
    impl ValueFunction for Constant {
        fn horizon(&self) -> f64 {
            crate::paper::HORIZON_S
        }
        fn beta_range(&self) -> (f64, f64) {
            (0.072, 0.145)
        }
        fn values(&self, queries: &[ValueQuery]) -> Vec<f64> {
            vec![self.0; queries.len()]
        }
    }

    #[test]
    fn the_committed_weights_match_their_recorded_hash() {
        let meta = AssetMeta::parse(EMBEDDED_VALUE_JSON).unwrap();
        assert_eq!(
            meta.weights_sha256.as_deref(),
            Some(sha256_hex(EMBEDDED_VALUE_BIN).as_str())
        );
        meta.verify_weights(EMBEDDED_VALUE_BIN).unwrap();
    }

    #[test]
    fn a_same_length_corruption_is_refused_with_what_to_do() {
        let mut bin = EMBEDDED_VALUE_BIN.to_vec();
        let mid = bin.len() / 2;
        // 4 kB of zeros in the middle: still a readable record with finite weights.
        bin[mid - 2048..mid + 2048].fill(0);
        assert_eq!(bin.len(), EMBEDDED_VALUE_BIN.len());
        let err = LearnedValue::from_bytes(EMBEDDED_VALUE_JSON, &bin).unwrap_err();
        assert!(matches!(err, AssetError::Integrity { .. }), "{err}");
        let msg = err.to_string();
        assert!(msg.contains("git checkout assets/value.bin"), "{msg}");
        // One flipped bit is refused too.
        let mut bin = EMBEDDED_VALUE_BIN.to_vec();
        bin[mid] ^= 1;
        assert!(matches!(
            LearnedValue::from_bytes(EMBEDDED_VALUE_JSON, &bin),
            Err(AssetError::Integrity { .. })
        ));
    }

    #[test]
    fn the_committed_model_is_plausible_and_constants_are_not() {
        let lv = LearnedValue::embedded().unwrap();
        check_plausible(&lv, lv.target().library()).unwrap();
        let lib = lv.target().library();
        for c in [-2.0, -0.1, 0.5, f64::NAN] {
            let err = check_plausible(&Constant(c), lib).unwrap_err();
            assert!(matches!(err, AssetError::Implausible(_)), "V ≡ {c}: {err}");
        }
    }
}
