//! The evaluation's view of the controller registry ([`crate::control::registry`]): a
//! named controller as a [`Factory`] under its registry name. A factory that cannot build
//! its controller for a gait returns the error; nothing falls back silently.

use std::sync::{Arc, Mutex};

use super::Factory;
use crate::control::registry::{self, Setup};
use crate::control::{Calibration, ControllerSpec, NmpcLog, NmpcStats, SharedValue};
use crate::gait::Library;
use crate::reach::TargetFamily;

/// A named controller factory. `nmpc_log`, when set, collects solver statistics. `base`
/// names the controller this one runs as until it departs from it
/// ([`crate::control::ControllerSpec::base`]).
#[derive(Clone)]
pub struct ControllerEntry {
    pub name: String,
    pub make: Factory,
    pub nmpc_log: Option<NmpcLog>,
    pub base: Option<String>,
}

impl ControllerEntry {
    pub fn new(name: impl Into<String>, make: Factory) -> Self {
        Self {
            name: name.into(),
            make,
            nmpc_log: None,
            base: None,
        }
    }

    /// `spec` as a factory of β: `base` with its `beta` set to the one asked for.
    pub fn from_spec(spec: &'static ControllerSpec, base: Setup) -> Self {
        let nmpc_log = base.nmpc_log.clone();
        let make: Factory = Arc::new(move |beta: f64| {
            let mut s = base.clone();
            s.beta = beta;
            spec.build(&s)
        });
        Self {
            name: spec.name.into(),
            make,
            nmpc_log,
            base: spec.base().map(Into::into),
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
