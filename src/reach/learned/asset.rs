//! The value asset: `value.json` (schema, architecture, provenance, quality figures) beside
//! `value.bin` (burnpack record bytes of the network chain). Every mismatch between the two
//! is an error, never a panic.

use std::collections::BTreeMap;

use burn::module::Module;
use burn::prelude::Device;
use burn::store::ModuleRecord;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::arch::{ArchError, ValueArch};
use super::kernel::NetF32;
use super::network::{ChainModule, dense_from_linear};
use crate::gait::LibraryError;

/// Version of the `value.json` layout.
pub const VALUE_SCHEMA: u32 = 1;

#[derive(Debug, Error)]
pub enum AssetError {
    #[error("value metadata is not valid JSON: {0}")]
    Json(#[from] serde_json::Error),
    #[error("value metadata has schema {found}, this build reads schema {VALUE_SCHEMA}")]
    Schema { found: u32 },
    #[error("value metadata describes an unusable architecture: {0}")]
    Arch(#[from] ArchError),
    #[error("value weights are not a readable burn record: {0}")]
    Record(String),
    #[error("value weights do not match the metadata: {0}")]
    Mismatch(String),
    #[error("gait library: {0}")]
    Library(LibraryError),
    #[error("cannot read value asset: {0}")]
    Io(String),
}

/// Where an asset came from and how good it is (free-form figures in `quality`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    #[serde(default)]
    pub command: String,
    #[serde(default)]
    pub export_command: String,
    #[serde(default)]
    pub commit: String,
    #[serde(default)]
    pub config_name: String,
    /// The training config as written (TOML text).
    #[serde(default)]
    pub config: String,
    #[serde(default)]
    pub iterations: u64,
    #[serde(default)]
    pub wall_s: f64,
    #[serde(default)]
    pub backend: String,
    /// Loss residuals on fresh samples, per name (`h1`..`h4`, per sub-interval).
    #[serde(default)]
    pub final_losses: BTreeMap<String, f64>,
    #[serde(default)]
    pub quality: serde_json::Value,
    #[serde(default)]
    pub note: String,
}

/// `value.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AssetMeta {
    pub schema: u32,
    pub arch: ValueArch,
    #[serde(default)]
    pub provenance: Provenance,
}

impl AssetMeta {
    pub fn new(arch: ValueArch, provenance: Provenance) -> Self {
        Self {
            schema: VALUE_SCHEMA,
            arch,
            provenance,
        }
    }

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
            Ok(NetF32 {
                layers,
                out,
                w0: arch.w0 as f32,
            })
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
