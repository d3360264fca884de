//! A walker bundle: a folder holding a walker file and what was made for it.
//!
//! ```text
//! DIR/walker.toml        the walker (body, rules, gait family, domains)
//! DIR/gaits.json         its gait library            (records the walker file's SHA-256)
//! DIR/value.json + .bin  its value function V(t,x;β) (records the walker file's SHA-256)
//! DIR/calibration.json   δ(β) of that value          (records the walker's and the value's)
//! ```
//!
//! Every file records the SHA-256 of the walker file's bytes it was made for, and the
//! calibration that of the value's weights, so loading refuses a value trained for another
//! walker or a calibration of another value, with an error that names both files. A bundle
//! may be incomplete (a pipeline still running): what is present is checked, what is
//! absent is `None`. The embedded assets are the paper walker's bundle
//! ([`Bundle::embedded`]).

use thiserror::Error;

use crate::control::Calibration;
use crate::gait::Library;
use crate::reach::learned::LearnedValue;
use crate::walker::{WalkerSpec, WalkerSpecError};

/// The file names inside a bundle folder.
pub mod files {
    /// The walker file.
    pub const WALKER: &str = "walker.toml";
    /// The gait library.
    pub const GAITS: &str = "gaits.json";
    /// The value function's metadata.
    pub const VALUE_JSON: &str = "value.json";
    /// The value function's weights.
    pub const VALUE_BIN: &str = "value.bin";
    /// The calibration δ(β).
    pub const CALIBRATION: &str = "calibration.json";
}

/// Why a bundle was refused. Each names the file at fault and, for a mismatch, the file
/// it does not belong to.
#[derive(Debug, Error)]
pub enum BundleError {
    /// The walker file does not parse or validate.
    #[error("{file}: {source}")]
    Walker {
        /// The walker file's name (with the bundle's origin).
        file: String,
        /// Why the walker file was refused.
        source: WalkerSpecError,
    },
    /// A file does not load, or lacks the file it needs beside it.
    #[error("{file}: {why}")]
    Invalid {
        /// The file at fault (with the bundle's origin).
        file: String,
        /// Why it was refused.
        why: String,
    },
    /// A file records the SHA-256 of another walker file.
    #[error(
        "{file} was made for another walker: it records walker file SHA-256 {recorded}, but {walker} has {actual}. Remake it for this walker (`gaitreach pipeline --walker {walker} --out DIR`) or use the bundle it was made in"
    )]
    OtherWalker {
        /// The file at fault (with the bundle's origin).
        file: String,
        /// The bundle's walker file (with the bundle's origin).
        walker: String,
        /// The walker SHA-256 the file records (or a note that it records none).
        recorded: String,
        /// The SHA-256 of the bundle's walker file.
        actual: String,
    },
    /// The calibration records the SHA-256 of another value's weights.
    #[error(
        "{file} is a calibration of another value: it records value.bin SHA-256 {recorded}, but {value} has {actual}. Recalibrate (`gaitreach calibrate --walker DIR --all`)"
    )]
    OtherValue {
        /// The calibration file (with the bundle's origin).
        file: String,
        /// The bundle's value weights file (with the bundle's origin).
        value: String,
        /// The weights SHA-256 the calibration records (`nothing` if none).
        recorded: String,
        /// The SHA-256 of the bundle's value weights.
        actual: String,
    },
    /// A file records the right walker but disagrees with its contents (body, rules,
    /// gait range or domains).
    #[error("{file} does not match {walker}: {why}")]
    Disagrees {
        /// The file at fault (with the bundle's origin).
        file: String,
        /// The bundle's walker file (with the bundle's origin).
        walker: String,
        /// What differs.
        why: String,
    },
    /// A file could not be read.
    #[error("cannot read {file}: {why}")]
    Io {
        /// Path of the file.
        file: String,
        /// The I/O error, or why the file is needed.
        why: String,
    },
}

/// A bundle's files as bytes (what a folder, a web fetch or a file picker gives).
#[derive(Clone, Debug, Default)]
pub struct BundleFiles {
    /// Where the files came from, for error messages (`DIR/` or `embedded `).
    pub origin: String,
    /// `walker.toml` text (required).
    pub walker: String,
    /// `gaits.json` text.
    pub gaits: Option<String>,
    /// `value.json` text and `value.bin` bytes (both or neither).
    pub value: Option<(String, Vec<u8>)>,
    /// `calibration.json` text.
    pub calibration: Option<String>,
}

/// A checked bundle: the walker and whatever was made for it so far.
#[derive(Clone, Debug)]
pub struct Bundle {
    /// Where it came from (a folder path, or `embedded`).
    pub origin: String,
    /// The walker file's text, as hashed.
    pub walker_text: String,
    /// The parsed walker.
    pub spec: WalkerSpec,
    /// SHA-256 of `walker_text`.
    pub walker_sha256: String,
    /// The gait library, if present.
    pub library: Option<Library>,
    /// The value function, if present (needs the library).
    pub value: Option<LearnedValue>,
    /// The calibration, if present (needs the value).
    pub calibration: Option<Calibration>,
}

fn sha_matches(recorded: &str, actual: &str) -> bool {
    recorded.eq_ignore_ascii_case(actual)
}

impl BundleFiles {
    fn name(&self, file: &str) -> String {
        format!("{}{file}", self.origin)
    }

    /// Reads the files of a bundle folder: `walker.toml` must exist, the rest may not yet.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn read_dir(dir: &std::path::Path) -> Result<Self, BundleError> {
        let origin = format!("{}/", dir.display());
        let path = |f: &str| dir.join(f);
        let io = |f: &str, e: std::io::Error| BundleError::Io {
            file: path(f).display().to_string(),
            why: e.to_string(),
        };
        let text = |f: &str| -> Result<Option<String>, BundleError> {
            match std::fs::read_to_string(path(f)) {
                Ok(t) => Ok(Some(t)),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
                Err(e) => Err(io(f, e)),
            }
        };
        let walker = text(files::WALKER)?.ok_or_else(|| BundleError::Io {
            file: path(files::WALKER).display().to_string(),
            why: "not found: a bundle folder holds walker.toml (start from configs/walkers/paper.toml)"
                .into(),
        })?;
        let gaits = text(files::GAITS)?;
        let value = match text(files::VALUE_JSON)? {
            None => None,
            Some(json) => {
                let bin =
                    std::fs::read(path(files::VALUE_BIN)).map_err(|e| io(files::VALUE_BIN, e))?;
                Some((json, bin))
            }
        };
        let calibration = text(files::CALIBRATION)?;
        Ok(Self {
            origin,
            walker,
            gaits,
            value,
            calibration,
        })
    }

    /// The embedded assets.
    pub fn embedded() -> Self {
        Self {
            origin: "embedded ".into(),
            walker: crate::walker::spec::EMBEDDED_WALKER.to_string(),
            gaits: Some(crate::gait::EMBEDDED_GAITS.to_string()),
            value: Some((
                crate::reach::learned::EMBEDDED_VALUE_JSON.to_string(),
                crate::reach::learned::EMBEDDED_VALUE_BIN.to_vec(),
            )),
            calibration: Some(crate::control::calibration::EMBEDDED_CALIBRATION.to_string()),
        }
    }

    /// Parses and checks every file present against the walker file and each other.
    pub fn check(self) -> Result<Bundle, BundleError> {
        let walker_name = self.name(files::WALKER);
        let spec = WalkerSpec::from_toml(&self.walker).map_err(|source| BundleError::Walker {
            file: walker_name.clone(),
            source,
        })?;
        let sha = WalkerSpec::sha256(&self.walker);
        let other_walker = |file: &str, recorded: &str| BundleError::OtherWalker {
            file: self.name(file),
            walker: walker_name.clone(),
            recorded: if recorded.is_empty() {
                "nothing (made before walker files)".into()
            } else {
                recorded.to_string()
            },
            actual: sha.clone(),
        };
        let library = match &self.gaits {
            None => None,
            Some(text) => {
                let lib = Library::from_json(text).map_err(|e| BundleError::Invalid {
                    file: self.name(files::GAITS),
                    why: e.to_string(),
                })?;
                if !sha_matches(lib.walker_sha256(), &sha) {
                    return Err(other_walker(files::GAITS, lib.walker_sha256()));
                }
                check_library_matches(&lib, &spec).map_err(|why| BundleError::Disagrees {
                    file: self.name(files::GAITS),
                    walker: walker_name.clone(),
                    why,
                })?;
                Some(lib)
            }
        };
        let value = match (&self.value, &library) {
            (None, _) => None,
            (Some(_), None) => {
                return Err(BundleError::Invalid {
                    file: self.name(files::VALUE_JSON),
                    why: "a value needs the gait library beside it (gaits.json is missing)".into(),
                });
            }
            (Some((json, bin)), Some(lib)) => {
                let v =
                    LearnedValue::from_bytes_with_library(json, bin, lib.clone()).map_err(|e| {
                        BundleError::Invalid {
                            file: self.name(files::VALUE_JSON),
                            why: e.to_string(),
                        }
                    })?;
                let recorded = &v.meta().provenance.walker_sha256;
                if !sha_matches(recorded, &sha) {
                    return Err(other_walker(files::VALUE_JSON, recorded));
                }
                let arch = v.arch();
                if arch.domain_lo != spec.training_domain.lo
                    || arch.domain_hi != spec.training_domain.hi
                {
                    return Err(BundleError::Disagrees {
                        file: self.name(files::VALUE_JSON),
                        walker: walker_name.clone(),
                        why: format!(
                            "trained on the box {:?}..{:?}, the walker's training_domain is {:?}..{:?}",
                            arch.domain_lo,
                            arch.domain_hi,
                            spec.training_domain.lo,
                            spec.training_domain.hi
                        ),
                    });
                }
                Some(v)
            }
        };
        let calibration = match (&self.calibration, &value) {
            (None, _) => None,
            (Some(_), None) => {
                return Err(BundleError::Invalid {
                    file: self.name(files::CALIBRATION),
                    why: "a calibration needs the value it calibrates (value.json is missing)"
                        .into(),
                });
            }
            (Some(text), Some(v)) => {
                let c = Calibration::from_json(text).map_err(|e| BundleError::Invalid {
                    file: self.name(files::CALIBRATION),
                    why: e.to_string(),
                })?;
                let value_sha = v.meta().weights_sha256.clone().unwrap_or_default();
                check_calibration(&c, &value_sha, &sha).map_err(|e| match e {
                    CalibMismatch::Walker(recorded) => other_walker(files::CALIBRATION, &recorded),
                    CalibMismatch::Value { recorded, actual } => BundleError::OtherValue {
                        file: self.name(files::CALIBRATION),
                        value: self.name(files::VALUE_BIN),
                        recorded,
                        actual,
                    },
                })?;
                Some(c)
            }
        };
        Ok(Bundle {
            origin: self.origin.trim_end_matches(['/', ' ']).to_string(),
            walker_text: self.walker,
            spec,
            walker_sha256: sha,
            library,
            value,
            calibration,
        })
    }
}

/// How a calibration fails to belong to a value.
#[derive(Debug, PartialEq)]
pub enum CalibMismatch {
    /// It records another walker (the recorded SHA-256).
    Walker(String),
    /// It records another value's weights.
    Value {
        /// The weights SHA-256 the calibration records (`nothing` if none).
        recorded: String,
        /// The SHA-256 of the value's weights.
        actual: String,
    },
}

/// Whether calibration `c` was made for the value whose weights have SHA-256 `value_sha`,
/// of the walker with SHA-256 `walker_sha`.
pub fn check_calibration(
    c: &Calibration,
    value_sha: &str,
    walker_sha: &str,
) -> Result<(), CalibMismatch> {
    if !sha_matches(&c.generator.walker_sha256, walker_sha) {
        return Err(CalibMismatch::Walker(c.generator.walker_sha256.clone()));
    }
    let actual = value_sha.to_string();
    if c.levels.is_empty() {
        return Ok(());
    }
    if !sha_matches(&c.generator.value_sha256, &actual) {
        return Err(CalibMismatch::Value {
            recorded: if c.generator.value_sha256.is_empty() {
                "nothing".into()
            } else {
                c.generator.value_sha256.clone()
            },
            actual,
        });
    }
    Ok(())
}

/// Whether a gait library holds the walker file's body, rules, domain and gait range.
pub fn check_library_matches(lib: &Library, spec: &WalkerSpec) -> Result<(), String> {
    if lib.params() != spec.params() {
        return Err(format!(
            "its body is {:?}, the walker file's {:?}",
            lib.params(),
            spec.params()
        ));
    }
    let (s, w) = (lib.sim_config(), spec.sim_config());
    if (s.hold_s, s.hip_min_height_m, s.max_step_s) != (w.hold_s, w.hip_min_height_m, w.max_step_s)
    {
        return Err(format!(
            "its rules (hold {} s, hip {} m, step {} s) differ from the walker file's",
            s.hold_s, s.hip_min_height_m, s.max_step_s
        ));
    }
    if lib.test_domain() != spec.test_domain {
        return Err("its test domain differs from the walker file's".into());
    }
    let (lo, hi) = lib.range();
    if (lo - spec.gaits.beta_min).abs() > 1e-12
        || (hi - spec.gaits.beta_max).abs() > 1e-12
        || lib.records().len() != spec.gaits.count
    {
        return Err(format!(
            "it holds {} gaits over [{lo}, {hi}], the walker file asks for {} over [{}, {}]",
            lib.records().len(),
            spec.gaits.count,
            spec.gaits.beta_min,
            spec.gaits.beta_max
        ));
    }
    Ok(())
}

impl Bundle {
    /// The embedded (paper) bundle.
    pub fn embedded() -> Result<Self, BundleError> {
        BundleFiles::embedded().check()
    }

    /// Reads and checks a bundle folder.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn from_dir(dir: &std::path::Path) -> Result<Self, BundleError> {
        BundleFiles::read_dir(dir)?.check()
    }

    /// The bundle's name (the walker file's `name`).
    pub fn name(&self) -> &str {
        &self.spec.name
    }

    /// Whether every file is present.
    pub fn is_complete(&self) -> bool {
        self.library.is_some() && self.value.is_some() && self.calibration.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_assets_are_one_checked_bundle() {
        let b = Bundle::embedded().unwrap();
        assert!(b.is_complete());
        assert_eq!(b.name(), "paper");
    }

    #[test]
    fn another_walkers_files_are_refused_naming_both() {
        let mut files = BundleFiles::embedded();
        files.walker = files
            .walker
            .replace("hip_mass_kg = 1.0", "hip_mass_kg = 2.0");
        let err = files.check().unwrap_err().to_string();
        assert!(
            err.contains("embedded gaits.json was made for another walker"),
            "{err}"
        );
        assert!(err.contains("embedded walker.toml"), "{err}");
    }

    #[test]
    fn a_calibration_of_another_value_is_refused() {
        let mut files = BundleFiles::embedded();
        let mut c = Calibration::embedded().unwrap();
        c.generator.value_sha256 = "00".repeat(32);
        files.calibration = Some(serde_json::to_string(&c).unwrap());
        let err = files.check().unwrap_err();
        assert!(matches!(err, BundleError::OtherValue { .. }), "{err}");
        let msg = err.to_string();
        assert!(
            msg.contains("calibration.json") && msg.contains("value.bin"),
            "{msg}"
        );
    }

    #[test]
    fn a_value_without_its_library_is_refused() {
        let mut files = BundleFiles::embedded();
        files.gaits = None;
        let err = files.check().unwrap_err().to_string();
        assert!(err.contains("gaits.json is missing"), "{err}");
    }
}
