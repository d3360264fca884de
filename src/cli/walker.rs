//! `--walker DIR`: the walker bundle a subcommand works on, and the loaders that take the
//! gait library, the value and the calibration from it (or from an explicit `--gaits`,
//! `--value`, `--calibration`, checked against it). Without the flag: the embedded paper
//! walker, as before walker files existed.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use gaitreach::bundle::{Bundle, CalibMismatch, check_calibration, check_library_matches, files};
use gaitreach::control::{Calibration, SharedValue};
use gaitreach::gait::Library;
use gaitreach::reach::learned::LearnedValue;

use super::usage;

/// The `--walker` flag every subcommand that needs a walker flattens in.
#[derive(clap::Args, Debug, Default, Clone)]
pub struct WalkerArg {
    /// Walker bundle folder: walker.toml, and what was made for it so far (gaits.json,
    /// value.json + value.bin, calibration.json). Default: the embedded paper walker.
    #[arg(long, value_name = "DIR")]
    pub walker: Option<PathBuf>,
}

/// A subcommand's walker: the checked bundle (complete or not) and where it lives.
pub struct Walker {
    /// The checked bundle.
    pub bundle: Bundle,
    /// Its folder; `None` for the embedded bundle.
    pub dir: Option<PathBuf>,
}

impl WalkerArg {
    /// Reads and checks the bundle (the embedded one without the flag).
    pub fn open(&self) -> anyhow::Result<Walker> {
        match &self.walker {
            None => Ok(Walker {
                bundle: Bundle::embedded()
                    .map_err(|e| anyhow::anyhow!("the embedded bundle is broken: {e}"))?,
                dir: None,
            }),
            Some(dir) => {
                let dir = bundle_dir(dir)?;
                let bundle = Bundle::from_dir(&dir).map_err(|e| usage(e.to_string()))?;
                Ok(Walker {
                    bundle,
                    dir: Some(dir),
                })
            }
        }
    }
}

/// A bundle folder from `--walker`: a folder, or the walker.toml inside one.
pub fn bundle_dir(path: &Path) -> anyhow::Result<PathBuf> {
    if path.is_dir() {
        return Ok(path.to_path_buf());
    }
    if path.file_name().is_some_and(|f| f == files::WALKER)
        && let Some(parent) = path.parent()
    {
        let parent = if parent.as_os_str().is_empty() {
            Path::new(".")
        } else {
            parent
        };
        return Ok(parent.to_path_buf());
    }
    Err(usage(format!(
        "--walker {}: not a bundle folder (a folder holding walker.toml); make one with `gaitreach pipeline --walker FILE.toml --out DIR`",
        path.display()
    )))
}

impl Walker {
    fn name(&self, file: &str) -> String {
        match &self.dir {
            Some(d) => d.join(file).display().to_string(),
            None => format!("assets/{file}"),
        }
    }

    fn missing(&self, file: &str, make: &str) -> anyhow::Error {
        usage(format!(
            "{} does not exist yet: make it with `{make}` (or run `gaitreach pipeline`)",
            self.name(file)
        ))
    }

    /// Whether a file recording walker SHA-256 `recorded` was made for this walker: the
    /// same hash, or none (a file from before walker files) with the embedded walker.
    fn made_for(&self, recorded: &str) -> bool {
        (recorded.is_empty() && self.dir.is_none())
            || recorded.eq_ignore_ascii_case(&self.bundle.walker_sha256)
    }

    /// Refuses the file `p` (recording walker SHA-256 `recorded`) unless it was `made`
    /// (or `trained`) for this walker.
    fn check_made_for(&self, p: &Path, recorded: &str, made: &str) -> anyhow::Result<()> {
        if self.made_for(recorded) {
            return Ok(());
        }
        Err(usage(format!(
            "{} was {made} for another walker than {} (walker SHA-256 {} against {}); pass the --walker it was {made} for",
            p.display(),
            self.name(files::WALKER),
            if recorded.is_empty() {
                "none"
            } else {
                recorded
            },
            self.bundle.walker_sha256
        )))
    }

    /// A path inside the bundle folder (`assets/` for the embedded one).
    pub fn path(&self, file: &str) -> PathBuf {
        self.dir
            .as_ref()
            .map_or_else(|| Path::new("assets").join(file), |d| d.join(file))
    }

    /// The gait library: `explicit` (checked against the walker) or the bundle's.
    pub fn library(&self, explicit: Option<&PathBuf>) -> anyhow::Result<Library> {
        let Some(p) = explicit else {
            return self
                .bundle
                .library
                .clone()
                .ok_or_else(|| self.missing(files::GAITS, "gaitreach gaits --walker DIR"));
        };
        let text = std::fs::read_to_string(p)
            .map_err(|e| usage(format!("cannot read {}: {e}", p.display())))?;
        let lib = Library::from_json(&text).map_err(|e| usage(format!("{}: {e}", p.display())))?;
        // A library from before walker files records none: the paper walker's only.
        self.check_made_for(p, lib.walker_sha256(), "made")?;
        check_library_matches(&lib, &self.bundle.spec).map_err(|why| {
            usage(format!(
                "{} does not match {}: {why}",
                p.display(),
                self.name(files::WALKER)
            ))
        })?;
        Ok(lib)
    }

    /// The learned value: `explicit` (a value.json with value.bin beside it, checked
    /// against the walker and loaded on its library) or the bundle's, with a short
    /// identity for provenance records.
    pub fn value(&self, explicit: Option<&PathBuf>) -> anyhow::Result<(Arc<LearnedValue>, String)> {
        let (lv, shown) = match explicit {
            None => (
                self.bundle
                    .value
                    .clone()
                    .ok_or_else(|| self.missing(files::VALUE_JSON, "gaitreach export"))?,
                self.name(files::VALUE_JSON),
            ),
            Some(p) => {
                let lib = self.library(None)?;
                let lv = LearnedValue::from_path_with_library(p, lib)
                    .map_err(|e| usage(format!("{}: {e}", p.display())))?;
                self.check_made_for(p, &lv.meta().provenance.walker_sha256, "trained")?;
                (lv, p.display().to_string())
            }
        };
        let prov = &lv.meta().provenance;
        let id = format!(
            "{shown} ({}, commit {}, {} iterations)",
            prov.config_name, prov.commit, prov.iterations
        );
        Ok((Arc::new(lv), id))
    }

    /// [`value`](Self::value) as the controllers share it, with its id and the SHA-256
    /// of its weights (what a calibration of it records).
    pub fn shared_value(
        &self,
        explicit: Option<&PathBuf>,
    ) -> anyhow::Result<(SharedValue, String, String)> {
        let (v, id) = self.value(explicit)?;
        let sha = v.meta().weights_sha256.clone().unwrap_or_default();
        Ok((v, id, sha))
    }

    /// The calibration: `none` (δ = 0), an explicit file, or the bundle's; a file is
    /// checked against `value` (the value it is used with), and against `law` (the OSP law
    /// the command runs on its levels, if any) with a warning when it certifies another.
    pub fn calibration(
        &self,
        explicit: Option<&PathBuf>,
        value_sha256: Option<&str>,
        horizon: f64,
        law: Option<&gaitreach::control::OspConfig>,
    ) -> anyhow::Result<Calibration> {
        let (calib, shown) = match explicit {
            Some(p) if p.as_os_str() == "none" => return Ok(Calibration::uncalibrated(horizon)),
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .map_err(|e| usage(format!("cannot read {}: {e}", p.display())))?;
                let c = Calibration::from_json(&text)
                    .map_err(|e| usage(format!("{}: {e}", p.display())))?;
                (c, p.display().to_string())
            }
            None => (
                self.bundle.calibration.clone().ok_or_else(|| {
                    self.missing(files::CALIBRATION, "gaitreach calibrate --walker DIR --all")
                })?,
                self.name(files::CALIBRATION),
            ),
        };
        if let Some(v) = value_sha256 {
            // Calibrations from before walker files: accepted for the embedded walker only.
            let legacy = calib.generator.walker_sha256.is_empty() && self.dir.is_none();
            if !legacy {
                check_calibration(&calib, v, &self.bundle.walker_sha256).map_err(|e| match e {
                    CalibMismatch::Walker(_) => usage(format!(
                        "{shown} was made for another walker than {}; recalibrate with `gaitreach calibrate --walker DIR --all`",
                        self.name(files::WALKER)
                    )),
                    CalibMismatch::Value { recorded, actual } => usage(format!(
                        "{shown} is a calibration of another value (value.bin SHA-256 {recorded}, the value in use has {actual}); recalibrate with `gaitreach calibrate --all`"
                    )),
                })?;
            }
        }
        if let Some(law) = law {
            warn_other_law(&calib, &shown, law);
        }
        Ok(calib)
    }
}

/// Warns when `calib` certifies another OSP law than `law`, the one the command runs (δ(β)
/// is a certificate for the law it was made with only). A calibration from before the
/// label was recorded names none and passes.
fn warn_other_law(calib: &Calibration, shown: &str, law: &gaitreach::control::OspConfig) {
    let running = law.label();
    let recorded = &calib.generator.controller;
    if !recorded.is_empty() && *recorded != running {
        eprintln!(
            "warning: {shown} certifies {recorded}; this command runs {running}, for which its levels are no certificate (recalibrate with `gaitreach calibrate --all` and that law's flags)"
        );
    }
}
