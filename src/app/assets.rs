//! Asset loading: the embedded gait library at startup, and "Load weights…" (a path on
//! native, a file upload on the web) through the registered [`WeightLoader`]. A file that
//! fails to load (unreadable, not the bytes its `value.json` hashes, or implausible values)
//! leaves the running model as it was and shows why, once.

use std::sync::Arc;

use super::error::{StartError, WeightsError};
use super::harness::SimHarness;
use super::plugins::{ValueModel, WeightLoader};
use super::{AppConfig, Live};
use crate::gait::Library;
use crate::reach::learned::asset::check_plausible;

/// Largest weights file accepted (bytes).
pub const MAX_WEIGHTS_BYTES: usize = 64 * 1024 * 1024;

/// Builds the live state from the embedded assets and the configuration.
pub fn load_live(config: &AppConfig) -> Result<Live, StartError> {
    let library = match &config.library {
        Some(l) => l.clone(),
        None => Arc::new(Library::embedded().map_err(StartError::Library)?),
    };
    let (lo, hi) = library.range();
    let beta = config.start_beta.clamp(lo, hi);
    let mut harness = SimHarness::new(library, beta).map_err(StartError::Start)?;
    for (kind, factory) in &config.controllers {
        harness.register_controller(*kind, factory.clone());
    }
    if config.value.is_some() {
        harness.set_value_model(config.value.clone());
    }
    let kind = config
        .start_controller
        .unwrap_or_else(|| harness.default_kind());
    harness.queue(super::Action::SelectController(kind));
    harness.update(0.0);
    let mut slice = super::brt_slice::BrtSlicePanel::default();
    if config.slice_at_current_velocities {
        slice.velocities = super::brt_slice::Velocities::Current;
    }
    Ok(Live {
        harness,
        view: Default::default(),
        push: Default::default(),
        slice,
        phase: Default::default(),
        controls: Default::default(),
        weights: WeightsUi::new(config.weight_loader.clone()),
        walkers: super::walkers::WalkersUi::new(&config.walker_name),
        fixed_dt_s: config.fixed_dt_s,
        layout: super::Layout::Wide,
        side_tab: super::SideTab::default(),
        panel_rects: Vec::new(),
        profile: Default::default(),
    })
}

/// The outcome of the last load, in the error colour when it failed.
pub fn outcome_label(ui: &mut egui::Ui, message: Option<&(bool, String)>) {
    if let Some((ok, msg)) = message {
        let c = if *ok {
            ui.visuals().text_color()
        } else {
            ui.visuals().error_fg_color
        };
        ui.colored_label(c, msg);
    }
}

/// Runs the loader on a file's bytes: size check, the loader, a sanity query.
pub fn load_weights(
    loader: Option<&WeightLoader>,
    name: &str,
    bytes: &[u8],
    library: &Library,
) -> Result<ValueModel, WeightsError> {
    let Some(loader) = loader else {
        return Err(WeightsError::NoLoader);
    };
    let name = name.to_string();
    if bytes.is_empty() {
        return Err(WeightsError::Empty { name });
    }
    if bytes.len() > MAX_WEIGHTS_BYTES {
        return Err(WeightsError::TooLarge {
            name,
            size: bytes.len(),
            limit_mb: MAX_WEIGHTS_BYTES >> 20,
        });
    }
    let model = match loader(&name, bytes) {
        Ok(m) => m,
        Err(source) => return Err(WeightsError::Refused { name, source }),
    };
    let horizon = model.function.horizon();
    if !(horizon.is_finite() && horizon > 0.0) {
        return Err(WeightsError::Horizon { name, horizon });
    }
    // Right shapes and hash are not enough: the model must also behave like a value
    // function of this library (finite, ≤ 0 on the gaits' orbits, > 0 far away).
    if let Err(source) = check_plausible(model.function.as_ref(), library) {
        return Err(WeightsError::Implausible { name, source });
    }
    Ok(model)
}

/// The "Load weights…" section.
pub struct WeightsUi {
    loader: Option<WeightLoader>,
    /// Native: the path typed.
    pub path: String,
    /// The outcome of the last attempt.
    pub message: Option<(bool, String)>,
    #[cfg(target_arch = "wasm32")]
    pending: super::web::FileSlot,
}

impl WeightsUi {
    /// The section with the weight loader `loader` (`None`: loading weights is refused).
    pub fn new(loader: Option<WeightLoader>) -> Self {
        Self {
            loader,
            path: String::new(),
            message: None,
            #[cfg(target_arch = "wasm32")]
            pending: Default::default(),
        }
    }

    /// Loads `bytes` named `name` into the harness, or records why not.
    pub fn load_bytes(&mut self, h: &mut SimHarness, name: &str, bytes: &[u8]) {
        match load_weights(self.loader.as_ref(), name, bytes, h.library()) {
            Ok(model) => {
                self.message = Some((true, format!("loaded {}", model.name)));
                h.set_value_model(Some(model));
            }
            Err(e) => self.message = Some((false, format!("{e} — kept the running model"))),
        }
    }

    /// Picks up a file the browser finished reading.
    pub fn poll(&mut self, _h: &mut SimHarness) {
        #[cfg(target_arch = "wasm32")]
        let taken = self.pending.borrow_mut().take();
        #[cfg(target_arch = "wasm32")]
        if let Some((name, result)) = taken {
            match result {
                Ok(bytes) => self.load_bytes(_h, &name, &bytes),
                Err(e) => self.message = Some((false, format!("{name}: {e}"))),
            }
        }
    }

    /// Draws the section: the loaded model, the load control, the last outcome and the
    /// developer options (synthetic value, removal).
    pub fn ui(&mut self, ui: &mut egui::Ui, h: &mut SimHarness) {
        ui.heading("Value function");
        match h.value_model() {
            Some(vm) => ui.label(format!("{} (T = {:.2} s)", vm.name, vm.horizon())),
            None => ui.colored_label(ui.visuals().warn_fg_color, "none loaded"),
        };
        #[cfg(not(target_arch = "wasm32"))]
        ui.horizontal(|ui| {
            ui.add(
                egui::TextEdit::singleline(&mut self.path)
                    .hint_text("path to weights")
                    .desired_width(150.0),
            );
            if ui.button("Load weights…").clicked() {
                let path = self.path.trim().to_string();
                match std::fs::read(&path) {
                    Ok(bytes) => self.load_bytes(h, &path, &bytes),
                    Err(e) => {
                        self.message = Some((
                            false,
                            format!("cannot read {path}: {e} — kept the running model"),
                        ))
                    }
                }
            }
        });
        #[cfg(target_arch = "wasm32")]
        if ui.button("Load weights…").clicked()
            && let Err(e) = super::web::pick_file(self.pending.clone())
        {
            self.message = Some((false, e.to_string()));
        }
        outcome_label(ui, self.message.as_ref());
        ui.collapsing("Developer", |ui| {
            ui.weak("A synthetic V = l(x; β) − 0.4·t, not a reachability result: for trying the panels.");
            if ui.button("Use synthetic value").clicked() {
                let lib = (**h.library()).clone();
                let model = super::synthetic::app_synthetic_model(lib, "synthetic l(x; β) − 0.4 t");
                h.set_value_model(Some(model));
            }
            if h.value_model().is_some() && ui.button("Remove value function").clicked() {
                h.set_value_model(None);
            }
        });
    }
}
