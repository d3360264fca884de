//! The evaluation's view of the controller registry ([`crate::control::registry`]): a
//! named controller as a [`Factory`] under its registry name. A factory that cannot build
//! its controller for a gait returns the error; nothing falls back silently.

use std::sync::{Arc, Mutex};

use super::Factory;
use crate::control::registry::{self, Setup};
use crate::control::{Calibration, ControllerSpec, NmpcLog, NmpcStats, OspConfig, SharedValue};
use crate::gait::Library;
use crate::reach::TargetFamily;

/// A named controller factory. `nmpc_log`, when set, collects solver statistics.
#[derive(Clone)]
pub struct ControllerEntry {
    /// Controller name as it appears in reports.
    pub name: String,
    /// Builds the controller for a gait β.
    pub make: Factory,
    /// Collector of NMPC solver statistics, when the controller is an NMPC.
    pub nmpc_log: Option<NmpcLog>,
    /// The closed loop this entry's controller is (registry entries only).
    pub(crate) key: Option<LoopKey>,
    /// The closed loop it runs as until it departs from it
    /// ([`crate::control::ControllerSpec::base`]; registry wrappers only).
    pub(crate) base: Option<LoopKey>,
}

/// A registry controller as a closed loop: its name, the value function it was built on
/// (by identity) and the OSP settings that replace the spec's. A wrapper's runs that
/// [`crate::control::Controller::ran_as_base`] stand in for the entry whose key equals
/// the wrapper's base ([`crate::eval::SuiteOptions::share_base`]).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct LoopKey {
    name: &'static str,
    value: Option<usize>,
    osp: Option<OspConfig>,
}

impl LoopKey {
    fn of(name: &'static str, s: &Setup) -> Self {
        Self {
            name,
            value: s
                .value
                .as_ref()
                .map(|v| Arc::as_ptr(v) as *const () as usize),
            osp: s.osp,
        }
    }
}

impl ControllerEntry {
    /// An entry named `name` built by `make`, without an NMPC log or registry key.
    pub fn new(name: impl Into<String>, make: Factory) -> Self {
        Self {
            name: name.into(),
            make,
            nmpc_log: None,
            key: None,
            base: None,
        }
    }

    /// The registry name of the controller this one runs as until it departs from it.
    pub fn base_name(&self) -> Option<&'static str> {
        self.base.as_ref().map(|b| b.name)
    }

    /// `spec` as a factory of β: `base` with its `beta` set to the one asked for.
    pub fn from_spec(spec: &'static ControllerSpec, base: Setup) -> Self {
        let nmpc_log = base.nmpc_log.clone();
        let key = Some(LoopKey::of(spec.name, &base));
        let runs_as = spec.base().map(|b| LoopKey::of(b, &base));
        let make: Factory = Arc::new(move |beta: f64| {
            let mut s = base.clone();
            s.beta = beta;
            spec.build(&s)
        });
        Self {
            name: spec.name.into(),
            make,
            nmpc_log,
            key,
            base: runs_as,
        }
    }
}

/// The registry's controllers that need a value function (`osp`, `osp-paper`, `osp-switch`,
/// `osp-switch-paper`, `osp-switch-nearest`, `osp-switch-witness`); switching's β* is the evaluated gait.
pub fn value_controller(
    name: &str,
    lib: &Library,
    vf: SharedValue,
    calib: Calibration,
) -> Option<ControllerEntry> {
    let spec = registry::spec(name).filter(|s| s.needs_value())?;
    let mut base = Setup::new(Arc::new(lib.clone()), lib.range().0);
    base.targets = Some(Arc::new(TargetFamily::new(lib.clone())));
    base.value = Some(vf);
    base.calibration = Some(calib);
    Some(ControllerEntry::from_spec(spec, base))
}

/// The registry's controllers that need no value function (`io`, `nmpc`, `none`,
/// `constant` at 0 N m). Others are added by the caller with [`ControllerEntry::new`] (see
/// [`value_controller`]).
pub fn builtin_controller(name: &str, lib: &Library) -> Option<ControllerEntry> {
    let spec = registry::spec(name).filter(|s| !s.needs_value())?;
    let mut base = Setup::new(Arc::new(lib.clone()), lib.range().0);
    if name == "nmpc" {
        base.nmpc_log = Some(Arc::new(Mutex::new(NmpcStats::default())));
    }
    Some(ControllerEntry::from_spec(spec, base))
}
