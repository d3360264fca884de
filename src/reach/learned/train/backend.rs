//! Which burn backend a run trains on (`gaitreach train --backend`): the CPU backends
//! `flex` (default) and `ndarray`, and the GPU backend `wgpu` behind the cargo feature of
//! that name. The trainer's code is the same on all of them; only the device differs.

use std::fmt;
use std::str::FromStr;

use burn::prelude::Device;
use serde::{Deserialize, Serialize};

/// A burn backend the trainer can be asked for by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// burn's pure-Rust CPU backend (always compiled in).
    Flex,
    /// burn's ndarray CPU backend (cargo feature `ndarray`; deprecated in burn).
    Ndarray,
    /// burn-wgpu: Vulkan, Metal, DX12 or WebGPU, whichever the machine offers (cargo feature
    /// `wgpu`).
    Wgpu,
    /// burn-cuda: named so the flag gives a precise answer; not built into gaitreach.
    Cuda,
}

/// Why a backend cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BackendError {
    /// The name matches no backend.
    #[error("unknown backend `{name}`: choose one of flex, ndarray, wgpu, cuda")]
    Unknown {
        /// The name given.
        name: String,
    },
    /// The backend's cargo feature was not enabled at build time.
    #[error(
        "the {backend} backend is not compiled into this build; rebuild with `cargo build --release --features {backend}`"
    )]
    NotCompiled {
        /// The backend asked for.
        backend: Backend,
    },
    /// `cuda` was asked for; gaitreach does not build it.
    #[error(
        "the cuda backend is not offered by gaitreach (no `cuda` feature); on an NVIDIA GPU use `--features wgpu` and `--backend wgpu`, which runs there through Vulkan"
    )]
    CudaNotOffered,
    /// wgpu could not find a usable GPU adapter.
    #[error(
        "wgpu found no usable adapter: {message}. Install a GPU driver with Vulkan, Metal or DX12 support (on Debian without a GPU, the software driver: `apt-get install -y mesa-vulkan-drivers`), or train with `--backend flex`"
    )]
    NoAdapter {
        /// wgpu's description of the failure.
        message: String,
    },
}

impl Backend {
    /// Every name the flag accepts, in the order the help lists them.
    pub const ALL: [Backend; 4] = [Self::Flex, Self::Ndarray, Self::Wgpu, Self::Cuda];

    /// The name the `--backend` flag takes for this backend.
    pub fn name(self) -> &'static str {
        match self {
            Self::Flex => "flex",
            Self::Ndarray => "ndarray",
            Self::Wgpu => "wgpu",
            Self::Cuda => "cuda",
        }
    }

    /// Whether this build can train on it (its cargo feature is on).
    pub fn compiled_in(self) -> bool {
        match self {
            Self::Flex => true,
            Self::Ndarray => cfg!(feature = "ndarray"),
            Self::Wgpu => cfg!(feature = "wgpu"),
            Self::Cuda => false,
        }
    }

    /// The backends this build can train on.
    pub fn available() -> Vec<Backend> {
        Self::ALL.into_iter().filter(|b| b.compiled_in()).collect()
    }

    /// The backend a run uses when none is named: `ndarray` in a build with that feature
    /// (what the feature always meant), else `flex`. Never a GPU: a GPU is asked for.
    pub fn build_default() -> Backend {
        if cfg!(feature = "ndarray") {
            Self::Ndarray
        } else {
            Self::Flex
        }
    }

    /// Whether the backend runs on the CPU.
    pub fn is_cpu(self) -> bool {
        matches!(self, Self::Flex | Self::Ndarray)
    }

    /// The plain (no autodiff) device of this backend; for wgpu, the machine's default
    /// adapter, opened once per process (burn registers one runtime per adapter).
    pub fn device(self) -> Result<Device, BackendError> {
        match self {
            Self::Flex => Ok(Device::flex()),
            Self::Ndarray => ndarray_device(),
            Self::Wgpu => wgpu_device(),
            Self::Cuda => Err(BackendError::CudaNotOffered),
        }
    }

    /// What the device calls itself (the adapter's name for wgpu), for logs and reports.
    pub fn describe(self, device: &Device) -> String {
        #[cfg(feature = "wgpu")]
        if self == Self::Wgpu
            && let Some(id) = device.identity()
        {
            return format!("wgpu on {}", id.name);
        }
        let _ = device;
        self.name().to_string()
    }
}

impl fmt::Display for Backend {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Backend {
    type Err = BackendError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let lower = s.trim().to_ascii_lowercase();
        Self::ALL
            .into_iter()
            .find(|b| b.name() == lower)
            .ok_or_else(|| BackendError::Unknown {
                name: s.to_string(),
            })
    }
}

#[cfg(feature = "ndarray")]
fn ndarray_device() -> Result<Device, BackendError> {
    // burn marks ndarray deprecated in favour of flex; the feature exists for comparison.
    #[allow(deprecated)]
    Ok(Device::ndarray())
}

#[cfg(not(feature = "ndarray"))]
fn ndarray_device() -> Result<Device, BackendError> {
    Err(BackendError::NotCompiled {
        backend: Backend::Ndarray,
    })
}

#[cfg(feature = "wgpu")]
fn wgpu_device() -> Result<Device, BackendError> {
    use std::sync::OnceLock;
    // `init` registers the adapter's runtime and refuses a second registration, so the
    // answer (device or error) is kept for the process.
    static WGPU: OnceLock<Result<Device, String>> = OnceLock::new();
    WGPU.get_or_init(|| Device::wgpu_options().init().map_err(|e| e.to_string()))
        .clone()
        .map_err(|message| BackendError::NoAdapter { message })
}

#[cfg(not(feature = "wgpu"))]
fn wgpu_device() -> Result<Device, BackendError> {
    Err(BackendError::NotCompiled {
        backend: Backend::Wgpu,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_is_an_error() {
        for b in Backend::ALL {
            assert_eq!(b.name().parse::<Backend>().unwrap(), b);
        }
        assert_eq!("WGPU".parse::<Backend>().unwrap(), Backend::Wgpu);
        let e = "metal2".parse::<Backend>().unwrap_err();
        assert!(e.to_string().contains("flex, ndarray, wgpu, cuda"), "{e}");
    }

    #[test]
    fn backends_not_compiled_in_are_typed_errors() {
        assert!(Backend::Flex.device().is_ok());
        assert_eq!(
            Backend::Cuda.device().unwrap_err(),
            BackendError::CudaNotOffered
        );
        if !cfg!(feature = "wgpu") {
            let e = Backend::Wgpu.device().unwrap_err();
            assert_eq!(
                e,
                BackendError::NotCompiled {
                    backend: Backend::Wgpu
                }
            );
            assert!(e.to_string().contains("--features wgpu"), "{e}");
        }
        if !cfg!(feature = "ndarray") {
            assert!(Backend::Ndarray.device().is_err());
        }
        assert!(Backend::available().contains(&Backend::build_default()));
    }
}
