//! The controller registry: every named controller, once. The evaluation
//! (`eval::registry`), the CLI (`gaitreach simulate --controller`) and the app's controller
//! selector read their names and labels from [`SPECS`] and build through
//! [`ControllerSpec::build`] (or the typed builders below, which the app wraps for live
//! use). A controller that cannot be built is a [`BuildError`], never a stand-in.

use std::sync::Arc;

use thiserror::Error;

use super::{
    Calibration, ConstantTorque, Controller, Desired, GaitSwitching, IoLin, Osp, OspConfig,
    OspConfigError, SharedValue, SwitchPolicy,
};
#[cfg(not(target_arch = "wasm32"))]
use super::{Nmpc, NmpcConfig, NmpcLog};
use crate::gait::{Library, LibraryError, VirtualConstraint};
use crate::reach::TargetFamily;

/// Why a controller cannot be built.
#[derive(Debug, Error)]
pub enum BuildError {
    /// No controller has this name.
    #[error("no controller named `{0}`")]
    Unknown(String),
    /// The named controller needs a value function and the setup has none.
    #[error("`{0}` needs a value function")]
    NoValueFunction(&'static str),
    /// The named controller needs a calibration and the setup has none.
    #[error("`{0}` needs a calibration δ(β)")]
    NoCalibration(&'static str),
    /// The named controller refuses a hand-given virtual constraint.
    #[error("`{0}` follows the library's gaits: a hand-given virtual constraint is refused")]
    Constraint(&'static str),
    /// The named controller is not compiled into this build (NMPC on wasm).
    #[error("`{0}` is not available in this build")]
    Unavailable(&'static str),
    /// The OSP settings are out of range.
    #[error(transparent)]
    Config(#[from] OspConfigError),
    /// The gait is not available from the library.
    #[error(transparent)]
    Gait(#[from] LibraryError),
}

/// What a controller is, as the registry builds it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Law {
    /// No torque.
    Zero,
    /// A constant torque ([`Setup::torque`]).
    Constant,
    /// π0: IO linearisation with the CLF min-norm law.
    Io,
    /// The NMPC baseline (native only).
    Nmpc,
    /// OSP on one gait; `paper`: the paper's one-step rule alone ([`OspConfig::paper`]),
    /// else the default shooting law ([`OspConfig::default`]).
    Osp {
        /// The paper's one-step rule alone (else the default shooting law).
        paper: bool,
        /// With the rescue ([`OspConfig::rescuing`]).
        rescue: bool,
    },
    /// That OSP under gait switching (Algorithm 1) with a selection policy.
    Switch {
        /// The paper's one-step rule alone (else the default shooting law).
        paper: bool,
        /// With the rescue ([`OspConfig::rescuing`]).
        rescue: bool,
        /// Which gait to take when β* is infeasible.
        policy: SwitchPolicy,
    },
}

/// A named controller: the name the CLI, the evaluation and the reports use, a label for
/// people, and how it is built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ControllerSpec {
    /// Stable name used by the CLI, the evaluation and the reports.
    pub name: &'static str,
    /// Label for people (the app).
    pub label: &'static str,
    /// How the controller is built.
    pub law: Law,
}

/// Every named controller, once.
pub const SPECS: &[ControllerSpec] = &[
    ControllerSpec {
        name: "none",
        label: "no torque",
        law: Law::Zero,
    },
    ControllerSpec {
        name: "constant",
        label: "constant torque",
        law: Law::Constant,
    },
    ControllerSpec {
        name: "io",
        label: "π0 (IO linearisation)",
        law: Law::Io,
    },
    ControllerSpec {
        name: "nmpc",
        label: "NMPC (PANOC)",
        law: Law::Nmpc,
    },
    ControllerSpec {
        name: "osp-paper",
        label: "OSP, the paper's one-step rule",
        law: Law::Osp {
            paper: true,
            rescue: false,
        },
    },
    ControllerSpec {
        name: "osp",
        label: "OSP on one gait (β* taken at the next strike, no check)",
        law: Law::Osp {
            paper: false,
            rescue: false,
        },
    },
    ControllerSpec {
        name: "osp-switch",
        label: "OSP + gait switching (paper's rule)",
        law: Law::Switch {
            paper: false,
            rescue: false,
            policy: SwitchPolicy::SmallestMargin,
        },
    },
    ControllerSpec {
        name: "osp-switch-paper",
        label: "OSP (one-step rule) + gait switching (paper's rule)",
        law: Law::Switch {
            paper: true,
            rescue: false,
            policy: SwitchPolicy::SmallestMargin,
        },
    },
    ControllerSpec {
        name: "osp-switch-nearest",
        label: "OSP + gait switching (nearest feasible to β*)",
        law: Law::Switch {
            paper: false,
            rescue: false,
            policy: SwitchPolicy::NearestFeasible,
        },
    },
    ControllerSpec {
        name: "osp-switch-witness",
        label: "OSP + gait switching (paper's candidate, taken on a simulated path)",
        law: Law::Switch {
            paper: false,
            rescue: false,
            policy: SwitchPolicy::Witnessed,
        },
    },
    ControllerSpec {
        name: "osp-rescue",
        label: "OSP on one gait with the rescue search (batch evaluation)",
        law: Law::Osp {
            paper: false,
            rescue: true,
        },
    },
    ControllerSpec {
        name: "osp-switch-rescue",
        label: "OSP with the rescue search + gait switching (paper's rule; batch evaluation)",
        law: Law::Switch {
            paper: false,
            rescue: true,
            policy: SwitchPolicy::SmallestMargin,
        },
    },
];

/// The spec named `name`.
pub fn spec(name: &str) -> Option<&'static ControllerSpec> {
    SPECS.iter().find(|s| s.name == name)
}

/// The spec named `name`, or [`BuildError::Unknown`].
pub fn require(name: &str) -> Result<&'static ControllerSpec, BuildError> {
    spec(name).ok_or_else(|| BuildError::Unknown(name.to_string()))
}

/// What builders need. Fields a controller does not use are ignored; an override left
/// `None` means the spec's own setting.
#[derive(Clone)]
pub struct Setup {
    /// The gait library the controllers follow.
    pub library: Arc<Library>,
    /// The target family of `library`; built from it when `None`.
    pub targets: Option<Arc<TargetFamily>>,
    /// The gait to stabilise (clamped to the library's range).
    pub beta: f64,
    /// Gait switching's β* (`None`: `Desired::Fixed(beta)`), fixed or per walking step.
    pub desired: Option<Desired>,
    /// The value function (required by OSP and gait switching).
    pub value: Option<SharedValue>,
    /// δ(β) for gait switching (required there).
    pub calibration: Option<Calibration>,
    /// Replaces the spec's OSP settings (see [`ControllerSpec::osp_config`]).
    pub osp: Option<OspConfig>,
    /// Replaces the spec's switch policy.
    pub policy: Option<SwitchPolicy>,
    /// π0 on a hand-given constraint instead of the library gait (`io` only).
    pub constraint: Option<VirtualConstraint>,
    /// For `constant` (N m; the closed loop clamps it).
    pub torque: f64,
    /// Collects NMPC's solver statistics.
    #[cfg(not(target_arch = "wasm32"))]
    pub nmpc_log: Option<NmpcLog>,
}

impl Setup {
    /// A setup for gait `beta` of `library`, with every override unset and zero constant torque.
    pub fn new(library: Arc<Library>, beta: f64) -> Self {
        Self {
            library,
            targets: None,
            beta,
            desired: None,
            value: None,
            calibration: None,
            osp: None,
            policy: None,
            constraint: None,
            torque: 0.0,
            #[cfg(not(target_arch = "wasm32"))]
            nmpc_log: None,
        }
    }

    /// `beta` clamped to the library's range.
    fn gait_beta(&self) -> f64 {
        let (lo, hi) = self.library.range();
        self.beta.clamp(lo, hi)
    }

    fn targets(&self) -> Arc<TargetFamily> {
        self.targets
            .clone()
            .unwrap_or_else(|| Arc::new(TargetFamily::new((*self.library).clone())))
    }
}

impl ControllerSpec {
    /// Whether it needs a value function.
    pub fn needs_value(&self) -> bool {
        matches!(self.law, Law::Osp { .. } | Law::Switch { .. })
    }

    /// The controller this one runs as until it departs from it ([`Controller::ran_as_base`]):
    /// gait switching runs as its OSP on β* until its first switch or witness search. The
    /// evaluation takes the base's outcome from such runs instead of repeating them
    /// ([`crate::eval::SuiteOptions::share_base`]).
    pub fn base(&self) -> Option<&'static str> {
        match self.law {
            Law::Switch { paper: true, .. } => Some("osp-paper"),
            Law::Switch {
                paper: false,
                rescue: true,
                ..
            } => Some("osp-rescue"),
            Law::Switch { paper: false, .. } => Some("osp"),
            _ => None,
        }
    }

    /// Its own OSP settings (`None` for controllers without OSP).
    pub fn osp_config(&self) -> Option<OspConfig> {
        match self.law {
            Law::Osp { paper, rescue } | Law::Switch { paper, rescue, .. } => {
                Some(match (paper, rescue) {
                    (true, _) => OspConfig::paper(),
                    (false, true) => OspConfig::rescuing(),
                    (false, false) => OspConfig::default(),
                })
            }
            _ => None,
        }
    }

    /// Builds it, or says why not.
    pub fn build(&self, s: &Setup) -> Result<Box<dyn Controller>, BuildError> {
        if s.constraint.is_some() && !matches!(self.law, Law::Zero | Law::Constant | Law::Io) {
            return Err(BuildError::Constraint(self.name));
        }
        Ok(match self.law {
            Law::Zero => Box::new(ConstantTorque(0.0)),
            Law::Constant => Box::new(ConstantTorque(s.torque)),
            Law::Io => Box::new(io(s)?),
            Law::Nmpc => self.nmpc(s)?,
            Law::Osp { .. } => Box::new(self.osp(s)?),
            Law::Switch { .. } => Box::new(self.switching(s)?),
        })
    }

    #[cfg(not(target_arch = "wasm32"))]
    fn nmpc(&self, s: &Setup) -> Result<Box<dyn Controller>, BuildError> {
        let l = &s.library;
        let g = l.gait(s.gait_beta())?;
        let mut c = Nmpc::new(
            l.params(),
            l.sim_config(),
            g.vc,
            l.gains(),
            NmpcConfig::default(),
        );
        if let Some(log) = &s.nmpc_log {
            c = c.with_log(log.clone());
        }
        Ok(Box::new(c))
    }

    #[cfg(target_arch = "wasm32")]
    fn nmpc(&self, _s: &Setup) -> Result<Box<dyn Controller>, BuildError> {
        Err(BuildError::Unavailable(self.name))
    }

    /// OSP on gait `beta` (clamped to the library), with `s.osp` or the spec's settings.
    pub fn osp(&self, s: &Setup) -> Result<Osp, BuildError> {
        let cfg = match (s.osp, self.osp_config()) {
            (Some(c), _) | (None, Some(c)) => c,
            (None, None) => OspConfig::default(),
        };
        cfg.validate()?;
        let vf = s
            .value
            .clone()
            .ok_or(BuildError::NoValueFunction(self.name))?;
        Ok(Osp::new(vf, s.targets(), s.gait_beta(), cfg)?)
    }

    /// [`Self::osp`] under gait switching: β* from `s.desired` (default: `beta`), δ from
    /// `s.calibration` (required), the policy from `s.policy` or the spec.
    pub fn switching(&self, s: &Setup) -> Result<GaitSwitching, BuildError> {
        let calib = s
            .calibration
            .clone()
            .ok_or(BuildError::NoCalibration(self.name))?;
        let osp = self.osp(s)?;
        let desired = s.desired.clone().unwrap_or(Desired::Fixed(s.beta));
        let mut sw = GaitSwitching::new(osp, desired, calib);
        sw.policy = match (s.policy, self.law) {
            (Some(p), _) => p,
            (None, Law::Switch { policy, .. }) => policy,
            (None, _) => SwitchPolicy::default(),
        };
        Ok(sw)
    }
}

/// π0 for gait `beta` (clamped to the library), or on `s.constraint` when given.
pub fn io(s: &Setup) -> Result<IoLin, BuildError> {
    let l = &s.library;
    let vc = match s.constraint {
        Some(vc) => vc,
        None => l.gait(s.gait_beta())?.vc,
    };
    Ok(IoLin::new(l.params(), vc, l.gains()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_the_reports_names_are_there() {
        for (i, a) in SPECS.iter().enumerate() {
            assert!(
                SPECS[i + 1..].iter().all(|b| b.name != a.name),
                "{}",
                a.name
            );
            assert!(!a.label.is_empty());
        }
        for name in [
            "io",
            "nmpc",
            "osp-paper",
            "osp",
            "osp-switch",
            "osp-switch-paper",
            "osp-switch-nearest",
            "osp-switch-witness",
        ] {
            assert!(spec(name).is_some(), "{name}");
        }
        assert!(matches!(require("zero"), Err(BuildError::Unknown(_))));
    }

    #[test]
    fn a_base_is_the_same_osp_without_switching() {
        for s in SPECS {
            let Some(b) = s.base() else { continue };
            let base = spec(b).unwrap();
            assert!(matches!(base.law, Law::Osp { .. }), "{}", s.name);
            assert!(base.base().is_none());
            assert_eq!(base.osp_config(), s.osp_config(), "{}", s.name);
        }
        assert_eq!(spec("osp-switch").unwrap().base(), Some("osp"));
        assert_eq!(spec("osp-switch-paper").unwrap().base(), Some("osp-paper"));
        assert_eq!(spec("osp-switch-witness").unwrap().base(), Some("osp"));
        assert_eq!(spec("io").unwrap().base(), None);
    }

    #[test]
    fn refuses_what_it_cannot_build() {
        let lib = Arc::new(Library::embedded().unwrap());
        let beta = crate::paper::BETA;
        let s = Setup::new(lib.clone(), beta);
        for spec in SPECS.iter().filter(|s| s.needs_value()) {
            assert!(spec.build(&s).is_err(), "{}", spec.name);
        }
        assert!(spec("io").unwrap().build(&s).is_ok());
        assert_eq!(spec("osp-paper").unwrap().osp_config().unwrap().shooting, 0);
        let mut c = Setup::new(lib.clone(), beta);
        c.constraint = Some(lib.gait(beta).unwrap().vc);
        assert!(matches!(
            spec("osp").unwrap().build(&c),
            Err(BuildError::Constraint("osp"))
        ));
    }
}
