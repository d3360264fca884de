//! The interactive visualizer (eframe, native and web): a headless [`SimHarness`] that owns
//! the simulation, and one file per panel that reads it and queues [`Action`]s.
//!
//! Plug-in points for the value function, OSP, gait switching and the weight loader are in
//! [`plugins`]; pass them through [`AppConfig`].

pub mod assets;
#[cfg(target_arch = "wasm32")]
pub mod background;
pub mod brt_slice;
pub mod controls;
pub mod error;
pub mod feasibility;
pub mod harness;
pub mod phase;
pub mod plot;
pub mod plugins;
pub mod push;
pub mod readout;
pub mod slice;
#[cfg(target_arch = "wasm32")]
pub mod slice_worker;
pub mod synthetic;
pub mod walker_view;
pub mod walkers;
#[cfg(target_arch = "wasm32")]
pub mod web;
pub mod wiring;

use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;

pub use error::{ControllerError, EmbeddedError, LoaderError, StartError, WeightsError};
pub use harness::{
    Action, PushPreview, PushRecord, PushSpec, RunMode, Sample, SimHarness, VALUE_EVERY_SAMPLES,
};
pub use plugins::{
    ControllerFactory, ControllerKind, ControllerSetup, LiveController, Pi0Live, SharedValue,
    SwitchDecision, ValueModel, WeightLoader,
};
pub use synthetic::SyntheticValue;

/// The gait the app starts on (the paper's evaluation gait).
pub const START_BETA: f64 = crate::paper::BETA;

/// What the app starts with: the wiring the lead fills in.
#[derive(Clone)]
pub struct AppConfig {
    /// Gait to start walking on.
    pub start_beta: f64,
    /// The value model shown and used from the start (the embedded learned weights).
    pub value: Option<ValueModel>,
    /// Extra controllers (OSP, OSP + switching); π0 is always there.
    pub controllers: Vec<(ControllerKind, ControllerFactory)>,
    /// The controller to start with; `None`: the preferred available one.
    pub start_controller: Option<ControllerKind>,
    /// Turns a weights file into a value model for "Load weights…".
    pub weight_loader: Option<WeightLoader>,
    /// A fixed simulated frame time (tests); `None`: the real frame time.
    pub fixed_dt_s: Option<f64>,
    /// Start the BRT slice at the robot's current velocities (`?current` on the web).
    pub slice_at_current_velocities: bool,
    /// The walker's gait library (`None`: the embedded paper walker's).
    pub library: Option<std::sync::Arc<crate::gait::Library>>,
    /// The walker's name (its walker file's `name`).
    pub walker_name: String,
}

impl Default for AppConfig {
    fn default() -> Self {
        Self {
            start_beta: START_BETA,
            value: None,
            controllers: Vec::new(),
            start_controller: None,
            weight_loader: None,
            fixed_dt_s: None,
            slice_at_current_velocities: false,
            library: None,
            walker_name: walkers::EMBEDDED_NAME.to_string(),
        }
    }
}

/// Everything the running app holds.
pub struct Live {
    /// The live simulation: walker, controller, histories, queued actions.
    pub harness: SimHarness,
    /// The walker view (its last frame's transform).
    pub view: walker_view::WalkerView,
    /// The push tool (the drag in progress).
    pub push: push::PushTool,
    /// The BRT slice panel.
    pub slice: brt_slice::BrtSlicePanel,
    /// The panel of four plots (phase portraits, torque, value).
    pub phase: phase::PhasePanel,
    /// The toolbar and the side panel's controls.
    pub controls: controls::ControlsPanel,
    /// The "Load weights…" section.
    pub weights: assets::WeightsUi,
    /// The walker picker.
    pub walkers: walkers::WalkersUi,
    /// A fixed simulated frame time (s; tests); `None`: the real frame time.
    pub fixed_dt_s: Option<f64>,
    /// The arrangement of the last frame.
    pub layout: Layout,
    /// The side panel shown at medium widths.
    pub side_tab: SideTab,
    /// The top-level panels of the last frame and the walker view (screen rects), for the
    /// layout checks.
    pub panel_rects: Vec<(&'static str, egui::Rect)>,
    /// Where the frames' CPU time goes (ms): shared with the app, which records the whole
    /// frame's parts into the same profile.
    pub profile: SharedProfile,
}

/// Recent per-frame times (ms) of the app's parts: what the web page's `frame_profile()`
/// reports and `cargo bench --bench app` prints. The last [`FrameProfile::FRAMES`] frames.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct FrameProfile {
    /// The frame's input handling and simulation step (before any panel is laid out).
    pub sim_ms: VecDeque<f64>,
    /// The BRT slice's refinement step of the frame (0 when hidden or idle).
    pub slice_ms: VecDeque<f64>,
    /// The four plots' layout.
    pub plots_ms: VecDeque<f64>,
    /// The walker view's layout (the robot, the B_feas strip, the push tool).
    pub view_ms: VecDeque<f64>,
    /// The whole of [`Live::show`]: simulation, panels and walker view.
    pub show_ms: VecDeque<f64>,
    /// The frame's CPU time as eframe reports it.
    pub cpu_ms: VecDeque<f64>,
    /// Time in [`eframe::App::ui`]: the app's layout and, on the web, the status line.
    pub ui_ms: VecDeque<f64>,
    /// The frame's CPU time outside it: eframe's end of the pass, the tessellation and the
    /// painting (a frame's CPU time less its `ui` time).
    pub egui_ms: VecDeque<f64>,
}

/// The profile the app and its panels record into (one thread: the UI's).
pub type SharedProfile = Rc<RefCell<FrameProfile>>;

/// Median and 95th percentile (ms) of each part of a [`FrameProfile`].
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct ProfileSummary {
    /// Frames in the profile (the CPU-time series' length).
    pub frames: usize,
    /// Of [`FrameProfile::cpu_ms`] (`None` without frames).
    pub cpu_ms: Option<(f64, f64)>,
    /// Of [`FrameProfile::sim_ms`].
    pub sim_ms: Option<(f64, f64)>,
    /// Of [`FrameProfile::slice_ms`].
    pub slice_ms: Option<(f64, f64)>,
    /// Of [`FrameProfile::plots_ms`].
    pub plots_ms: Option<(f64, f64)>,
    /// Of [`FrameProfile::view_ms`].
    pub view_ms: Option<(f64, f64)>,
    /// Of [`FrameProfile::show_ms`].
    pub show_ms: Option<(f64, f64)>,
    /// Of [`FrameProfile::ui_ms`].
    pub ui_ms: Option<(f64, f64)>,
    /// Of [`FrameProfile::egui_ms`].
    pub egui_ms: Option<(f64, f64)>,
}

/// Median and 95th percentile of `xs`.
pub fn p50_p95(xs: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    let mut v: Vec<f64> = xs.into_iter().collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let at = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    Some((at(0.5), at(0.95)))
}

impl FrameProfile {
    /// Frames kept.
    pub const FRAMES: usize = 600;

    fn push(q: &mut VecDeque<f64>, ms: f64) {
        q.push_back(ms);
        while q.len() > Self::FRAMES {
            q.pop_front();
        }
    }

    /// Forgets every recorded frame (a measurement window starts).
    pub fn clear(&mut self) {
        *self = Self::default();
    }

    /// Median and 95th percentile of each part.
    pub fn summary(&self) -> ProfileSummary {
        let s = |q: &VecDeque<f64>| p50_p95(q.iter().copied());
        ProfileSummary {
            frames: self.cpu_ms.len(),
            cpu_ms: s(&self.cpu_ms),
            sim_ms: s(&self.sim_ms),
            slice_ms: s(&self.slice_ms),
            plots_ms: s(&self.plots_ms),
            view_ms: s(&self.view_ms),
            show_ms: s(&self.show_ms),
            ui_ms: s(&self.ui_ms),
            egui_ms: s(&self.egui_ms),
        }
    }
}

enum Stage {
    /// The first frame shows the loading screen; loading happens on the next.
    Loading {
        frames: u32,
    },
    Ready(Box<Live>),
    Failed(String),
}

/// The app: a loading screen, the live view, or an error page.
pub struct GaitreachApp {
    config: AppConfig,
    stage: Stage,
    /// Frames shown so far.
    pub frames: u64,
    /// Where recent frames' CPU time went (the live panels record into it too).
    pub profile: SharedProfile,
    /// The walker picker, carried into the next live state when the walker changes.
    carry_walkers: Option<walkers::WalkersUi>,
}

impl GaitreachApp {
    /// The app in its loading stage; loading happens on the second frame.
    pub fn new(config: AppConfig) -> Self {
        Self {
            config,
            stage: Stage::Loading { frames: 0 },
            frames: 0,
            profile: SharedProfile::default(),
            carry_walkers: None,
        }
    }

    /// The live state once loaded.
    pub fn live(&self) -> Option<&Live> {
        match &self.stage {
            Stage::Ready(l) => Some(l),
            _ => None,
        }
    }

    /// The live state once loaded, to change (tests).
    pub fn live_mut(&mut self) -> Option<&mut Live> {
        match &mut self.stage {
            Stage::Ready(l) => Some(l),
            _ => None,
        }
    }

    /// The startup error, if loading failed.
    pub fn error(&self) -> Option<&str> {
        match &self.stage {
            Stage::Failed(e) => Some(e),
            _ => None,
        }
    }

    /// Draws one frame into `ui` (the whole window).
    pub fn show(&mut self, ui: &mut egui::Ui) {
        self.frames += 1;
        unfilled_panels(ui);
        match &mut self.stage {
            Stage::Loading { frames } => {
                *frames += 1;
                loading_screen(ui);
                if *frames >= 2 {
                    self.stage = match assets::load_live(&self.config) {
                        Ok(mut live) => {
                            live.profile = self.profile.clone();
                            if let Some(w) = self.carry_walkers.take() {
                                live.walkers = w;
                            }
                            Stage::Ready(Box::new(live))
                        }
                        Err(e) => Stage::Failed(e.to_string()),
                    };
                }
                ui.ctx().request_repaint();
            }
            Stage::Failed(msg) => {
                if error_page(ui, msg) {
                    self.stage = Stage::Loading { frames: 0 };
                }
            }
            Stage::Ready(live) => {
                live.show(ui);
                if let Some((b, source)) = live.walkers.ready.take() {
                    self.switch_to(b, source, ui.ctx());
                }
            }
        }
    }

    /// Switches to a checked bundle: the app reloads on its library and value (`source`:
    /// the value's files, for the page's slice worker); the picker (and its message)
    /// carries over. A bundle the app cannot run leaves the walker.
    pub fn switch_to(
        &mut self,
        bundle: crate::bundle::Bundle,
        source: Option<plugins::ValueSource>,
        ctx: &egui::Context,
    ) {
        let embedded = bundle.origin == "embedded";
        let name = bundle.name().to_string();
        let result = if embedded {
            Ok(default_config())
        } else {
            wiring::bundle_config(bundle, source)
        };
        let Stage::Ready(live) = &mut self.stage else {
            return;
        };
        match result {
            Ok(mut cfg) => {
                cfg.fixed_dt_s = self.config.fixed_dt_s;
                cfg.slice_at_current_velocities = self.config.slice_at_current_velocities;
                let mut picker = std::mem::take(&mut live.walkers);
                picker.current = name.clone();
                picker.message = Some((true, format!("walker {name}")));
                self.carry_walkers = Some(picker);
                self.config = cfg;
                self.stage = Stage::Loading { frames: 0 };
                ctx.request_repaint();
            }
            Err(e) => {
                live.walkers.message =
                    Some((false, format!("{e} — kept walker {}", live.walkers.current)));
            }
        }
    }
}

/// Every part of the window is a panel, and every panel is filled with the theme's panel
/// colour: instead of painting that fill (a blended rectangle over the whole window, and a
/// primitive of its own for each panel: on the web each primitive is a round of WebGL calls,
/// and software GL rasterises every blended pixel), the panels are left unfilled and the
/// frame is cleared to that colour ([`GaitreachApp`]'s `clear_color`). The picture is the
/// same. Sets both themes' styles once, and this frame's `ui`. (On the frame where the theme
/// changes, the web and wgpu painters already clear to the new theme's colour under the old
/// theme's widgets; the theme selector asks for the next frame at once.)
fn unfilled_panels(ui: &mut egui::Ui) {
    if ui.visuals().panel_fill != egui::Color32::TRANSPARENT {
        // Solid scroll bars wherever a column overflows (the side panels at 1024×640):
        // egui's floating ones are near invisible until hovered, so nothing told a user
        // that the State and Value sections lay below the fold.
        ui.ctx().all_styles_mut(|s| {
            s.visuals.panel_fill = egui::Color32::TRANSPARENT;
            s.spacing.scroll = egui::style::ScrollStyle::solid();
        });
        ui.style_mut().visuals.panel_fill = egui::Color32::TRANSPARENT;
        ui.style_mut().spacing.scroll = egui::style::ScrollStyle::solid();
    }
}

/// The panel colour of `visuals`' theme, which [`unfilled_panels`] took out of the style.
fn panel_colour(visuals: &egui::Visuals) -> egui::Color32 {
    if visuals.dark_mode {
        egui::Visuals::dark().panel_fill
    } else {
        egui::Visuals::light().panel_fill
    }
}

impl eframe::App for GaitreachApp {
    /// The panels' colour (`unfilled_panels`).
    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        panel_colour(visuals).to_normalized_gamma_f32()
    }

    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let t0 = brt_slice::now_ms();
        // eframe reports the previous frame's CPU time, whose `ui` time is the last one
        // (none on the first frame and on the first after a reset: that frame is not in
        // the profile).
        if let Some(s) = frame.info().cpu_usage {
            let mut p = self.profile.borrow_mut();
            if let Some(&last) = p.ui_ms.back() {
                let cpu_ms = s as f64 * 1e3;
                FrameProfile::push(&mut p.cpu_ms, cpu_ms);
                FrameProfile::push(&mut p.egui_ms, (cpu_ms - last).max(0.0));
            }
        }
        self.show(ui);
        #[cfg(target_arch = "wasm32")]
        web::report_status(self);
        FrameProfile::push(
            &mut self.profile.borrow_mut().ui_ms,
            brt_slice::now_ms() - t0,
        );
    }
}

fn loading_screen(ui: &mut egui::Ui) {
    egui::CentralPanel::default().show(ui, |ui| {
        ui.centered_and_justified(|ui| {
            ui.heading("gaitreach — loading the gait library…");
        });
    });
}

/// A readable error page. Returns whether the user asked to retry.
fn error_page(ui: &mut egui::Ui, msg: &str) -> bool {
    let mut retry = false;
    egui::CentralPanel::default().show(ui, |ui| {
        ui.vertical_centered(|ui| {
            ui.add_space(40.0);
            ui.heading("gaitreach could not start");
            ui.add_space(12.0);
            ui.label(egui::RichText::new(msg).color(ui.visuals().error_fg_color));
            ui.add_space(12.0);
            ui.label("The embedded assets failed to load. Rebuild from a clean checkout, or report this message.");
            retry = ui.button("Retry").clicked();
        });
    });
    retry
}

/// Window widths (points) at which the layout changes: from this one up, the wide layout.
pub const WIDE_MIN_PT: f32 = 1200.0;
/// Widest window (points) that gets the narrow, one-column layout.
pub const NARROW_MAX_PT: f32 = 700.0;

/// How the panels are arranged for the window's width.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// Controls left, BRT slice right, plots below, walker in the middle.
    Wide,
    /// One side panel at a time (toolbar tabs), at most a third of the width: the walker
    /// keeps at least 60 % of it.
    Medium,
    /// One column that scrolls: walker, then the controls, slice and plots as sections.
    Narrow,
}

impl Layout {
    /// The layout for a window `width` points wide.
    pub fn for_width(width: f32) -> Self {
        if width >= WIDE_MIN_PT {
            Layout::Wide
        } else if width > NARROW_MAX_PT {
            Layout::Medium
        } else {
            Layout::Narrow
        }
    }
}

/// Which side panel a medium-width window shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SideTab {
    /// The controls panel (the default).
    #[default]
    Controls,
    /// The BRT slice.
    Slice,
    /// No side panel: the walker gets the whole width.
    Hidden,
}

impl Live {
    /// One frame: keyboard, actions, simulation, panels.
    pub fn show(&mut self, ui: &mut egui::Ui) {
        let t_show = brt_slice::now_ms();
        controls::keyboard(ui, &mut self.harness);
        self.weights.poll(&mut self.harness);
        self.walkers.poll();
        #[cfg(target_arch = "wasm32")]
        if let Some(name) = web::take_walker_request() {
            self.walkers.choose(&name);
        }
        match self.fixed_dt_s {
            // Tests: a fixed clock and no CPU budget, so runs repeat exactly.
            Some(dt) => {
                self.harness.update(dt);
            }
            None => {
                // The real time since the last frame: `stable_dt` is egui's *predicted* dt
                // whenever the last frame asked for no immediate repaint, so slow frames
                // would read as 1/60 s and the achieved rate would claim too much. The
                // harness caps a frame's catch-up at `MAX_FRAME_DT_S`.
                let dt = ui.input(|i| i.unstable_dt as f64);
                let now: &dyn Fn() -> f64 = &brt_slice::now_ms;
                self.harness
                    .update_within(dt, Some((harness::SIM_FRAME_MS, now)));
            }
        }

        let sim_ms = brt_slice::now_ms() - t_show;
        FrameProfile::push(&mut self.profile.borrow_mut().sim_ms, sim_ms);
        if self.slice.frame_budget_ms.is_some() {
            self.slice.frame_budget_ms = Some(brt_slice::slice_frame_ms(sim_ms));
        }
        let width = ui.available_width();
        let layout = Layout::for_width(width);
        self.layout = layout;
        self.panel_rects.clear();
        let r = egui::Panel::top("toolbar").show(ui, |ui| {
            ui.horizontal_wrapped(|ui| {
                self.controls.toolbar_ui(ui, &mut self.harness, layout);
                if layout == Layout::Medium {
                    ui.separator();
                    ui.label("panel");
                    ui.selectable_value(&mut self.side_tab, SideTab::Controls, "Controls");
                    ui.selectable_value(&mut self.side_tab, SideTab::Slice, "BRT slice");
                    ui.selectable_value(&mut self.side_tab, SideTab::Hidden, "none");
                }
            });
        });
        self.panel_rects.push(("toolbar", r.response.rect));
        match layout {
            Layout::Wide => self.wide(ui),
            Layout::Medium => self.medium(ui, width),
            Layout::Narrow => self.narrow(ui),
        }
        if let Some(r) = self.view.last_rect {
            self.panel_rects.push(("walker", r));
        }
        {
            let mut p = self.profile.borrow_mut();
            FrameProfile::push(&mut p.slice_ms, self.slice.last_step_ms);
            FrameProfile::push(&mut p.show_ms, brt_slice::now_ms() - t_show);
        }
        self.slice.last_step_ms = 0.0;
        if self.harness.mode() == RunMode::Running || !self.slice.is_idle() {
            ui.ctx().request_repaint();
        }
    }

    fn plots(&mut self, ui: &mut egui::Ui, columns: usize) {
        let t0 = brt_slice::now_ms();
        self.phase.ui(ui, &mut self.harness, columns);
        FrameProfile::push(
            &mut self.profile.borrow_mut().plots_ms,
            brt_slice::now_ms() - t0,
        );
    }

    fn walker(&mut self, ui: &mut egui::Ui) {
        let t0 = brt_slice::now_ms();
        self.view.ui(ui, &mut self.harness, &mut self.push);
        FrameProfile::push(
            &mut self.profile.borrow_mut().view_ms,
            brt_slice::now_ms() - t0,
        );
    }

    fn controls_ui(&mut self, ui: &mut egui::Ui) {
        self.controls.side_ui(ui, &mut self.harness);
        ui.separator();
        self.walkers.ui(ui);
        ui.separator();
        self.weights.ui(ui, &mut self.harness);
    }

    /// The plots take a fixed share of the window's height from the first frame: a
    /// resizable panel shrank to its content a few pixels a frame for its first ~30 frames
    /// (the plots fill the height they are given, less their legends), so the walker view
    /// grew and the robot rescaled for seconds after the page opened.
    fn plots_height(ui: &egui::Ui, share: f32, lo: f32, hi: f32) -> f32 {
        (share * ui.available_height()).clamp(lo, hi)
    }

    fn plots_panel(&mut self, ui: &mut egui::Ui) {
        let height = Self::plots_height(ui, 0.27, 160.0, 340.0);
        let r = egui::Panel::bottom("plots")
            .resizable(false)
            .exact_size(height)
            .show(ui, |ui| {
                self.plots(ui, 4);
            });
        self.panel_rects.push(("plots", r.response.rect));
    }

    fn wide(&mut self, ui: &mut egui::Ui) {
        let r = egui::Panel::left("controls")
            .resizable(true)
            .default_size(270.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| self.controls_ui(ui));
            });
        self.panel_rects.push(("controls", r.response.rect));
        // A wide window gives the slice a wider column (its picture follows the width).
        let slice_w = (0.22 * ui.available_width()).clamp(280.0, 480.0);
        let r = egui::Panel::right("brt")
            .resizable(false)
            .exact_size(slice_w)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    self.slice.ui(ui, &mut self.harness);
                });
            });
        self.panel_rects.push(("slice", r.response.rect));
        self.plots_panel(ui);
        egui::CentralPanel::default().show(ui, |ui| {
            self.walker(ui);
        });
    }

    fn medium(&mut self, ui: &mut egui::Ui, width: f32) {
        let side = (0.34 * width).clamp(200.0, 340.0);
        match self.side_tab {
            SideTab::Controls => {
                let r = egui::Panel::left("controls-medium")
                    .resizable(false)
                    .exact_size(side)
                    .show(ui, |ui| {
                        egui::ScrollArea::vertical().show(ui, |ui| self.controls_ui(ui));
                    });
                self.panel_rects.push(("controls", r.response.rect));
            }
            SideTab::Slice => {
                let r = egui::Panel::right("brt-medium")
                    .resizable(false)
                    .exact_size(side)
                    .show(ui, |ui| {
                        egui::ScrollArea::vertical().show(ui, |ui| {
                            self.slice.ui(ui, &mut self.harness);
                        });
                    });
                self.panel_rects.push(("slice", r.response.rect));
            }
            SideTab::Hidden => {}
        }
        // Four plots in a row where they fit, else two rows of two (which need the height).
        let cols = if ui.available_width() - 2.0 * ui.spacing().window_margin.leftf() >= 760.0 {
            4
        } else {
            2
        };
        let height = if cols == 4 {
            Self::plots_height(ui, 0.25, 150.0, 280.0)
        } else {
            Self::plots_height(ui, 0.4, 230.0, 380.0)
        };
        let r = egui::Panel::bottom("plots-medium")
            .resizable(false)
            .exact_size(height)
            .show(ui, |ui| {
                self.plots(ui, cols);
            });
        self.panel_rects.push(("plots", r.response.rect));
        egui::CentralPanel::default().show(ui, |ui| {
            self.walker(ui);
        });
    }

    fn narrow(&mut self, ui: &mut egui::Ui) {
        egui::CentralPanel::default().show(ui, |ui| {
            let view_h = (0.55 * ui.available_height()).clamp(300.0, 460.0);
            egui::ScrollArea::vertical()
                .id_salt("column")
                .show(ui, |ui| {
                    let w = ui.available_width();
                    ui.allocate_ui(egui::vec2(w, view_h), |ui| {
                        ui.set_min_size(egui::vec2(w, view_h));
                        self.walker(ui);
                    });
                    egui::CollapsingHeader::new("Controls")
                        .default_open(true)
                        .show(ui, |ui| self.controls_ui(ui));
                    egui::CollapsingHeader::new("BRT slice")
                        .default_open(false)
                        .show(ui, |ui| self.slice.ui(ui, &mut self.harness));
                    egui::CollapsingHeader::new("Plots")
                        .default_open(true)
                        .show(ui, |ui| {
                            ui.set_min_height(4.0 * 190.0);
                            self.plots(ui, 1);
                        });
                });
        });
    }
}

/// The configuration both entry points start with: the one place to wire the embedded
/// value model, the OSP controllers and the weight loader.
pub fn default_config() -> AppConfig {
    let value = match wiring::embedded_value_model() {
        Ok(v) => Some(v),
        Err(e) => {
            log::error!("{e}; running with π0 only");
            None
        }
    };
    AppConfig {
        value,
        controllers: wiring::controller_factories(),
        weight_loader: Some(wiring::weight_loader()),
        ..AppConfig::default()
    }
}
