//! The learned value function, its calibration and the OSP controllers, wired into the
//! app: the embedded model, the two controller factories and the weight loader.

use std::sync::Arc;

use super::error::{ControllerError, EmbeddedError, LoaderError};
use super::plugins::{
    ControllerFactory, ControllerKind, ControllerSetup, LiveController, SwitchDecision, ValueModel,
    ValueSource, WeightLoader,
};
use crate::control::registry::Setup;
use crate::control::{
    Calibration, Controller, Desired, GaitSwitching, Observation, Osp, OspConfig, OspDecision,
    SwitchEvent,
};
use crate::reach::learned::LearnedValue;
use crate::walker::State;

/// The embedded learned value with the embedded calibration δ(β).
pub fn embedded_value_model() -> Result<ValueModel, EmbeddedError> {
    let lv = LearnedValue::embedded().map_err(EmbeddedError::Value)?;
    crate::reach::learned::asset::check_plausible(&lv, lv.target().library())
        .map_err(EmbeddedError::Value)?;
    let calib = Calibration::embedded().map_err(EmbeddedError::Calibration)?;
    Ok(with_calibration("embedded", lv, calib).with_source(ValueSource::Embedded))
}

/// The app's configuration for a checked bundle: its library, its value with its
/// calibration, the live controllers. `source` tells the web page's slice worker how to
/// rebuild the value (`None`: the slice is computed on the page's thread).
pub fn bundle_config(
    bundle: crate::bundle::Bundle,
    source: Option<ValueSource>,
) -> Result<super::AppConfig, String> {
    let name = bundle.name().to_string();
    let (Some(lib), Some(lv), Some(calib)) = (bundle.library, bundle.value, bundle.calibration)
    else {
        return Err(format!("{}: the bundle is incomplete", bundle.origin));
    };
    let mut model = with_calibration(&name, lv, calib);
    if let Some(s) = source {
        model = model.with_source(s);
    }
    let (lo, hi) = lib.range();
    Ok(super::AppConfig {
        start_beta: super::START_BETA.clamp(lo, hi),
        library: Some(std::sync::Arc::new(lib)),
        walker_name: name,
        value: Some(model),
        controllers: controller_factories(),
        ..super::AppConfig::default()
    })
}

fn with_calibration(name: &str, lv: LearnedValue, calib: Calibration) -> ValueModel {
    let name = if calib.levels.is_empty() {
        format!("{name} (uncalibrated: δ = 0)")
    } else {
        name.to_string()
    };
    ValueModel::new(name, Arc::new(lv)).with_calibration(calib)
}

/// "Load weights…": a `value.bin` (burn record bytes) that the embedded `value.json`
/// describes: its SHA-256 must be the one recorded there (a corrupted or foreign file is
/// refused), and [`super::assets::load_weights`] then checks that it is plausible. The
/// embedded calibration applies.
pub fn weight_loader() -> WeightLoader {
    Arc::new(|name: &str, bytes: &[u8]| {
        if bytes.first() == Some(&b'{') {
            return Err(LoaderError::Json);
        }
        // `load_weights` names the file in its messages; the loader gives the reason only.
        let lv = LearnedValue::from_bytes(crate::reach::learned::EMBEDDED_VALUE_JSON, bytes)?;
        let calib = Calibration::embedded().map_err(LoaderError::Calibration)?;
        Ok(with_calibration(name, lv, calib).with_source(ValueSource::Weights(bytes.into())))
    })
}

/// The registry's setup for a live controller: the library, gait β, the model's value
/// function and calibration (without one, δ = 0: the model is labelled uncalibrated), and
/// the app's OSP settings, [`OspConfig::interactive`].
fn setup_for(s: &ControllerSetup<'_>) -> Result<Setup, ControllerError> {
    let value = s.value.ok_or(ControllerError::NoValueFunction)?;
    let mut setup = Setup::new(s.library.clone(), s.beta);
    setup.value = Some(value.function.clone());
    setup.calibration = Some(
        value
            .calibration
            .clone()
            .unwrap_or_else(|| Calibration::uncalibrated(value.function.horizon())),
    );
    setup.desired = Some(Desired::Fixed(s.beta_star));
    setup.osp = Some(OspConfig::interactive());
    Ok(setup)
}

/// OSP on a fixed gait; a new β* is adopted at the next foot strike.
struct OspLive {
    osp: Osp,
    pending: f64,
}

impl Controller for OspLive {
    fn control(&mut self, obs: &Observation) -> f64 {
        self.osp.control(obs)
    }
    fn on_impact(&mut self, post: &State, step: usize) {
        if self.pending != self.osp.beta()
            && let Err(e) = self.osp.set_beta(self.pending)
        {
            // The harness clamps β* to the library, so this is not expected; the gait stays.
            log::warn!("OSP keeps β = {}: {e}", self.osp.beta());
        }
        self.osp.on_impact(post, step);
    }
    fn active_beta(&self) -> Option<f64> {
        Some(self.osp.beta())
    }
    fn decision(&self) -> Option<OspDecision> {
        Some(self.osp.last)
    }
    /// β* is taken at the next foot strike, without a check.
    fn set_desired(&mut self, beta: f64) -> bool {
        if beta.is_finite() {
            self.pending = beta;
        }
        true
    }
    fn name(&self) -> &'static str {
        "osp"
    }
}

impl LiveController for OspLive {
    fn pause_search(&mut self, paused: bool) {
        self.osp.pause_search(paused);
    }
}

/// OSP with gait switching (Algorithm 1) and the model's δ(β).
struct SwitchLive {
    sw: GaitSwitching,
}

impl Controller for SwitchLive {
    fn control(&mut self, obs: &Observation) -> f64 {
        self.sw.control(obs)
    }
    fn on_impact(&mut self, post: &State, step: usize) {
        self.sw.on_impact(post, step);
    }
    fn active_beta(&self) -> Option<f64> {
        self.sw.active_beta()
    }
    fn decision(&self) -> Option<OspDecision> {
        self.sw.decision()
    }
    fn switches(&self) -> &[SwitchEvent] {
        self.sw.switches()
    }
    fn no_feasible_gait(&self) -> bool {
        self.sw.infeasible
    }
    fn set_desired(&mut self, beta: f64) -> bool {
        beta.is_finite() && self.sw.set_desired(beta)
    }
    fn name(&self) -> &'static str {
        "osp-switch"
    }
}

impl LiveController for SwitchLive {
    fn pause_search(&mut self, paused: bool) {
        self.sw.osp.pause_search(paused);
    }
    fn last_decision(&self) -> Option<SwitchDecision> {
        let d = self.sw.last_decision();
        let desired = self.sw.beta_star();
        let selected = self.sw.osp.beta();
        Some(SwitchDecision {
            t: d.t,
            desired,
            selected,
            refused: (selected - desired).abs() > 1e-12,
            none_feasible: self.sw.infeasible,
        })
    }
}

/// OSP + switching, as the registry's `kind` builds it.
fn switching_factory(kind: ControllerKind) -> ControllerFactory {
    Arc::new(move |s: &ControllerSetup<'_>| {
        let sw = kind.spec()?.switching(&setup_for(s)?)?;
        Ok(Box::new(SwitchLive { sw }) as Box<dyn LiveController>)
    })
}

/// The factories for OSP + switching (both policies) and OSP on a fixed gait.
pub fn controller_factories() -> Vec<(ControllerKind, ControllerFactory)> {
    let fixed: ControllerFactory = Arc::new(|s: &ControllerSetup<'_>| {
        let osp = ControllerKind::OspFixed.spec()?.osp(&setup_for(s)?)?;
        Ok(Box::new(OspLive {
            osp,
            pending: s.beta_star,
        }) as Box<dyn LiveController>)
    });
    vec![
        (
            ControllerKind::OspSwitching,
            switching_factory(ControllerKind::OspSwitching),
        ),
        (
            ControllerKind::OspSwitchingNearest,
            switching_factory(ControllerKind::OspSwitchingNearest),
        ),
        (ControllerKind::OspFixed, fixed),
    ]
}
