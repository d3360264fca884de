//! The controller registry: every controller the evaluation (and the CLI) knows by name,
//! as a [`Factory`] under that name. A factory that cannot build its controller for a gait
//! returns the error; nothing falls back silently.

use std::sync::{Arc, Mutex};

use super::Factory;
use crate::control::{
    Calibration, Controller, Desired, GaitSwitching, IoLin, Nmpc, NmpcConfig, NmpcLog, NmpcStats,
    Osp, OspConfig, SharedValue, SwitchPolicy,
};
use crate::gait::{Library, LibraryError};
use crate::reach::TargetFamily;

/// What a [`Factory`] returns.
type Built = Result<Box<dyn Controller>, LibraryError>;

/// A named controller factory. `nmpc_log`, when set, collects solver statistics.
#[derive(Clone)]
pub struct ControllerEntry {
    pub name: String,
    pub make: Factory,
    pub nmpc_log: Option<NmpcLog>,
}

impl ControllerEntry {
    pub fn new(name: impl Into<String>, make: Factory) -> Self {
        Self {
            name: name.into(),
            make,
            nmpc_log: None,
        }
    }
}

/// Controllers that need a value function: `osp` (OSP on the evaluated gait, with the
/// shooting law) and `osp-switch` (that OSP under Algorithm 1, desired gait = the
/// evaluated one); `osp-paper` and `osp-switch-paper` use the paper's one-step rule alone.
pub fn value_controller(
    name: &str,
    lib: &Library,
    vf: SharedValue,
    calib: Calibration,
) -> Option<ControllerEntry> {
    let targets = Arc::new(TargetFamily::new(lib.clone()));
    let (lo, hi) = lib.range();
    let cfg = if name.ends_with("-paper") {
        OspConfig::paper()
    } else {
        OspConfig::default()
    };
    let osp = move |vf: &SharedValue, t: &Arc<TargetFamily>, beta: f64| {
        Osp::new(vf.clone(), t.clone(), beta.clamp(lo, hi), cfg)
    };
    match name {
        "osp" | "osp-paper" => Some(ControllerEntry::new(
            name,
            Arc::new(move |beta: f64| -> Built { Ok(Box::new(osp(&vf, &targets, beta)?)) }),
        )),
        "osp-switch" | "osp-switch-nearest" | "osp-switch-paper" => {
            let policy = if name != "osp-switch-nearest" {
                SwitchPolicy::SmallestMargin
            } else {
                SwitchPolicy::NearestFeasible
            };
            Some(ControllerEntry::new(
                name,
                Arc::new(move |beta: f64| -> Built {
                    let c = osp(&vf, &targets, beta)?;
                    let mut s = GaitSwitching::new(c, Desired::Fixed(beta), calib.clone());
                    s.policy = policy;
                    Ok(Box::new(s))
                }),
            ))
        }
        _ => None,
    }
}

/// The controllers this module knows without a value function: `io` (π0) and `nmpc`.
/// Others are added by the caller with [`ControllerEntry::new`] (see [`value_controller`]).
pub fn builtin_controller(name: &str, lib: &Library) -> Option<ControllerEntry> {
    let lib = Arc::new(lib.clone());
    let (lo, hi) = lib.range();
    match name {
        "io" => {
            let l = lib.clone();
            Some(ControllerEntry::new(
                "io",
                Arc::new(move |beta: f64| -> Built {
                    let g = l.gait(beta.clamp(lo, hi))?;
                    Ok(Box::new(IoLin::new(l.params(), g.vc, l.gains())))
                }),
            ))
        }
        "nmpc" => {
            let log: NmpcLog = Arc::new(Mutex::new(NmpcStats::default()));
            let (l, lg) = (lib.clone(), log.clone());
            let make: Factory = Arc::new(move |beta: f64| -> Built {
                let g = l.gait(beta.clamp(lo, hi))?;
                Ok(Box::new(
                    Nmpc::new(
                        l.params(),
                        l.sim_config(),
                        g.vc,
                        l.gains(),
                        NmpcConfig::default(),
                    )
                    .with_log(lg.clone()),
                ))
            });
            Some(ControllerEntry {
                name: "nmpc".into(),
                make,
                nmpc_log: Some(log),
            })
        }
        _ => None,
    }
}
