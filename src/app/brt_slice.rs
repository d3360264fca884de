//! The BRT slice panel: a heat map of `V(T, ·; β)` over the q1–q2 plane at the current or
//! the gait's velocities, the zero level set and the calibrated δ level as contours, the
//! current state, the gait orbit projected. Computed by [`super::slice::SliceCache`] a
//! budget of queries per frame, sized from the measured cost of a query so that the slice
//! takes at most [`SLICE_FRAME_MS`] of a frame, less after a long simulation
//! ([`slice_frame_ms`]), and the UI keeps its frame rate while it refines.

use egui::{Color32, ColorImage, Pos2, Rect, Sense, Stroke, TextureHandle, TextureOptions, Vec2};

use super::harness::SimHarness;
use super::slice::{DEFAULT_BUDGET, LEVELS, SLICE_Q1, SLICE_Q2, SliceCache, SliceGrid, SliceSpec};

/// A current-velocities slice whose velocities differ from the state's by more than this
/// (rad/s) shows the state as stale.
pub const STALE_DQ: f64 = 0.05;

/// Time the slice may take per frame (ms), at most.
pub const SLICE_FRAME_MS: f64 = 2.5;
/// Time the simulation and the slice may take together per frame (ms): the slice gets what
/// the simulation left of it, within [`SLICE_MIN_FRAME_MS`, `SLICE_FRAME_MS`], so a frame
/// that simulates much (slow frames carry more simulated time) refines less.
pub const SIM_AND_SLICE_FRAME_MS: f64 = 3.5;
/// The slice's least time per frame (ms): it always progresses.
pub const SLICE_MIN_FRAME_MS: f64 = 1.0;

/// The slice's time this frame (ms) after a simulation that took `sim_ms`.
pub fn slice_frame_ms(sim_ms: f64) -> f64 {
    let left = SIM_AND_SLICE_FRAME_MS - sim_ms;
    if left.is_finite() {
        left.clamp(SLICE_MIN_FRAME_MS, SLICE_FRAME_MS)
    } else {
        SLICE_MIN_FRAME_MS
    }
}
/// Fewest queries a frame refines, whatever they cost.
pub const MIN_QUERIES_PER_FRAME: usize = 16;

#[cfg(target_arch = "wasm32")]
thread_local! {
    /// The global scope's `performance` (the page's or a worker's), looked up once per
    /// thread: the clock is read at every hold, and `window().performance()` costs two more
    /// calls into JavaScript and an externref slot each time.
    static PERFORMANCE: Option<web_sys::Performance> = {
        use wasm_bindgen::JsCast;
        js_sys::Reflect::get(&js_sys::global(), &"performance".into())
            .ok()
            .and_then(|p| p.dyn_into::<web_sys::Performance>().ok())
    };
}

/// Milliseconds since some fixed instant (`performance.now()` on the web, in the page and
/// in its workers).
pub fn now_ms() -> f64 {
    #[cfg(target_arch = "wasm32")]
    {
        PERFORMANCE.with(|p| p.as_ref().map_or(0.0, |p| p.now()))
    }
    #[cfg(not(target_arch = "wasm32"))]
    {
        static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
        START
            .get_or_init(std::time::Instant::now)
            .elapsed()
            .as_secs_f64()
            * 1e3
    }
}

/// Which velocities the slice holds fixed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Velocities {
    /// The robot's current `(dq1, dq2)`.
    Current,
    /// The gait's post-impact fixed point (marked `*`).
    Gait,
}

/// Which gait the slice is of.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SliceBeta {
    /// The desired gait β* (the slider's).
    Desired,
    /// The gait the controller currently tracks.
    Active,
}

/// The panel showing a q1–q2 slice of the BRT at fixed velocities, refined over frames.
pub struct BrtSlicePanel {
    /// The computation, shared with the page's between-frames refiner on the web
    /// ([`super::background::SliceRefiner`]); read it through [`Self::cache`].
    cache: SharedSliceCache,
    /// Which velocities the slice holds fixed.
    pub velocities: Velocities,
    /// The progress part of the caption last drawn (`96×96, refining 40 %`, `… done`).
    pub last_caption: String,
    /// Which gait the slice is of.
    pub beta: SliceBeta,
    /// Most queries per frame.
    pub budget: usize,
    /// Time per frame (ms) the query budget is sized to; `None`: always `budget`.
    pub frame_budget_ms: Option<f64>,
    /// Measured cost of one query (ms), smoothed.
    pub ms_per_query: Option<f64>,
    /// Time the last [`Self::step`] took (ms; 0 when the panel is hidden or idle).
    pub last_step_ms: f64,
    texture: Option<TextureHandle>,
    /// `(level, spec)` of the grid in the texture.
    texture_of: Option<(usize, SliceSpec)>,
    /// The V = 0 and V = δ contours of the grid in the texture, as `(q1, q2)` polylines
    /// (computed once per grid, not per frame).
    contours: [Vec<Vec<[f64; 2]>>; 2],
    idle: bool,
    /// The web page's between-frames refinement of the same cache (`None` until the panel
    /// is first shown).
    #[cfg(target_arch = "wasm32")]
    background: Option<super::background::SliceRefiner>,
    /// The web page's slice worker (a second thread), used while the model has a
    /// [`super::plugins::ValueSource`]; the between-frames refiner otherwise.
    #[cfg(target_arch = "wasm32")]
    worker: Option<super::slice_worker::SliceWorker>,
    #[cfg(target_arch = "wasm32")]
    background_tried: bool,
}

/// What the web page's slice worker did (the browser test reads it from the status line).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorkerStats {
    /// Cells it computed that the panel kept.
    pub cells_kept: usize,
    /// From its start to its first message (ms, page clock).
    pub startup_ms: Option<f64>,
    /// Its own time building models and computing cells (ms).
    pub model_ms: f64,
    /// Its own time computing cells (ms).
    pub compute_ms: f64,
}

/// The slice computation, shared between the panel (every frame: requests, a budget of
/// queries, drawing) and, on the web, the refiner that runs between frames.
pub type SharedSliceCache = std::rc::Rc<std::cell::RefCell<SliceCache>>;

impl Default for BrtSlicePanel {
    fn default() -> Self {
        Self {
            cache: SharedSliceCache::default(),
            velocities: Velocities::Gait,
            last_caption: String::new(),
            beta: SliceBeta::Desired,
            budget: DEFAULT_BUDGET,
            frame_budget_ms: Some(SLICE_FRAME_MS),
            ms_per_query: None,
            last_step_ms: 0.0,
            texture: None,
            texture_of: None,
            contours: Default::default(),
            idle: true,
            #[cfg(target_arch = "wasm32")]
            background: None,
            #[cfg(target_arch = "wasm32")]
            worker: None,
            #[cfg(target_arch = "wasm32")]
            background_tried: false,
        }
    }
}

/// Colour of a value: green shades inside (V <= 0), red shades outside, by `|V| / scale`
/// (the slice and the feasibility strip share it).
pub fn colour(v: f64, scale: f64) -> Color32 {
    if !v.is_finite() {
        return Color32::from_gray(60);
    }
    let s = (v.abs() / scale).clamp(0.0, 1.0) as f32;
    let lerp = |a: u8, b: u8| (a as f32 + (b as f32 - a as f32) * s) as u8;
    if v <= 0.0 {
        Color32::from_rgb(lerp(120, 10), lerp(210, 90), lerp(130, 40))
    } else {
        Color32::from_rgb(lerp(220, 90), lerp(140, 15), lerp(120, 20))
    }
}

impl BrtSlicePanel {
    /// Nothing left to refine (no repaint needed on its account).
    pub fn is_idle(&self) -> bool {
        self.idle
    }

    /// The spec for the harness's current state, or `None` without a value model.
    pub fn spec_for(&self, h: &mut SimHarness) -> Option<SliceSpec> {
        let vm = h.value_model()?.clone();
        let beta = match self.beta {
            SliceBeta::Desired => h.desired_beta(),
            SliceBeta::Active => h.active_beta(),
        };
        let x = h.state();
        let velocities = match self.velocities {
            Velocities::Current => [x[2], x[3]],
            Velocities::Gait => {
                // The harness's cached gait: the library interpolates a whole orbit.
                let fp = h.gait(beta)?.fixed_point;
                [fp[2], fp[3]]
            }
        };
        if !velocities.iter().all(|v| v.is_finite()) {
            return None;
        }
        Some(SliceSpec {
            beta,
            velocities,
            t: vm.horizon(),
            q1: SLICE_Q1,
            q2: SLICE_Q2,
            delta: vm.delta(beta),
            model_generation: h.value_generation(),
        })
    }

    /// The slice computation (its grids, progress and counters).
    pub fn cache(&self) -> std::cell::Ref<'_, SliceCache> {
        self.cache.borrow()
    }

    /// Requests the current slice and refines it by one budget (no drawing). On the web the
    /// page refines it further between frames (`super::background::SliceRefiner`), so a
    /// slice reaches full resolution in wall time however slow the frames are, without
    /// adding to a frame's CPU time.
    pub fn step(&mut self, h: &mut SimHarness) {
        let Some(spec) = self.spec_for(h) else {
            self.cache.borrow_mut().clear();
            self.idle = true;
            return;
        };
        let mut cache = self.cache.borrow_mut();
        cache.request(spec);
        // With the web page's worker up on this model, the frame refines only until a
        // first grid is shown: the worker does the rest, and the frame keeps its time.
        let worker_has_it = self.worker_serves(h) && cache.shown().is_some();
        if let Some(vm) = h.value_model().filter(|_| !worker_has_it) {
            let budget = self.queries_this_frame();
            let before = cache.queries_total;
            let t0 = now_ms();
            cache.refine(vm.function.as_ref(), budget);
            let ms = now_ms() - t0;
            self.last_step_ms = ms;
            let done = cache.queries_total - before;
            if done >= MIN_QUERIES_PER_FRAME && ms.is_finite() && ms > 0.0 {
                let per = ms / done as f64;
                self.ms_per_query = Some(match self.ms_per_query {
                    Some(old) => 0.7 * old + 0.3 * per,
                    None => per,
                });
            }
        }
        self.idle = !cache.has_work();
        drop(cache);
        #[cfg(target_arch = "wasm32")]
        if !self.idle
            && let Some(vm) = h.value_model()
        {
            let by_worker = match (&self.worker, &vm.source) {
                (Some(w), Some(source)) => w.wake(source),
                _ => false,
            };
            if !by_worker && let Some(bg) = &self.background {
                bg.wake(&vm.function);
            }
        }
    }

    /// Whether the web page's slice worker is up and computes this model's slices.
    fn worker_serves(&self, h: &SimHarness) -> bool {
        #[cfg(target_arch = "wasm32")]
        {
            self.worker.as_ref().is_some_and(|w| w.is_up())
                && h.value_model().is_some_and(|vm| vm.source.is_some())
        }
        #[cfg(not(target_arch = "wasm32"))]
        {
            let _ = h;
            false
        }
    }

    /// Time (ms) until the web page's worker refreshes the slice for the newest velocities
    /// (`None`: nothing waits, or native, where every frame refines).
    fn refresh_wait_ms(&self) -> Option<f64> {
        #[cfg(target_arch = "wasm32")]
        {
            self.worker.as_ref().and_then(|w| w.refresh_wait_ms())
        }
        #[cfg(not(target_arch = "wasm32"))]
        {
            None
        }
    }

    /// Starts the web page's slice worker and between-frames refiner of this panel's cache,
    /// once.
    #[cfg(target_arch = "wasm32")]
    fn start_background(&mut self, ctx: &egui::Context) {
        if !self.background_tried {
            self.background_tried = true;
            self.background = super::background::SliceRefiner::new(self.cache.clone(), ctx.clone());
            self.worker = super::slice_worker::start(self.cache.clone(), ctx.clone());
        }
    }

    /// What the web page's slice worker did (`None`: no worker, or it failed).
    pub fn worker_stats(&self) -> Option<WorkerStats> {
        #[cfg(target_arch = "wasm32")]
        {
            self.worker
                .as_ref()
                .filter(|w| !w.failed())
                .map(|w| WorkerStats {
                    cells_kept: w.cells_kept(),
                    startup_ms: w.startup_ms(),
                    model_ms: w.worker_ms().0,
                    compute_ms: w.worker_ms().1,
                })
        }
        #[cfg(not(target_arch = "wasm32"))]
        {
            None
        }
    }

    /// Time the page's between-frames refiner has spent (ms) and the queries it evaluated,
    /// since the start (`None` where there is none: native, or before the panel is shown).
    pub fn background_work(&self) -> Option<(f64, usize)> {
        #[cfg(target_arch = "wasm32")]
        {
            self.background.as_ref().map(|b| b.work())
        }
        #[cfg(not(target_arch = "wasm32"))]
        {
            None
        }
    }

    /// The query budget of this frame: [`Self::budget`], or fewer when a query costs so
    /// much that they would take more than [`Self::frame_budget_ms`].
    pub fn queries_this_frame(&self) -> usize {
        match (self.frame_budget_ms, self.ms_per_query) {
            (Some(ms), Some(per)) if per > 0.0 => ((ms / per) as usize).clamp(
                MIN_QUERIES_PER_FRAME,
                self.budget.max(MIN_QUERIES_PER_FRAME),
            ),
            // First frame: a small probe measures the cost.
            (Some(_), None) => MIN_QUERIES_PER_FRAME * 4,
            _ => self.budget,
        }
    }

    /// Draws the panel (its options and the slice) and spends this frame's query budget.
    pub fn ui(&mut self, ui: &mut egui::Ui, h: &mut SimHarness) {
        ui.heading("BRT slice V(T, q1, q2; β)");
        ui.horizontal(|ui| {
            ui.selectable_value(&mut self.velocities, Velocities::Gait, "gait velocities");
            ui.selectable_value(
                &mut self.velocities,
                Velocities::Current,
                "current velocities",
            );
        });
        ui.horizontal(|ui| {
            ui.label("β from");
            ui.selectable_value(&mut self.beta, SliceBeta::Desired, "slider β*");
            ui.selectable_value(&mut self.beta, SliceBeta::Active, "active gait");
        });
        #[cfg(target_arch = "wasm32")]
        self.start_background(ui.ctx());
        if h.value_model().is_none() {
            self.cache.borrow_mut().clear();
            self.idle = true;
            ui.add_space(8.0);
            ui.label(
                egui::RichText::new(
                    "No value function loaded: BRT slices, V, TTR and the push preview need one.\n\
                     Use “Load weights…” in the left panel.",
                )
                .color(ui.visuals().warn_fg_color),
            );
            return;
        }
        self.step(h);
        let Some((level, spec)) = self.cache.borrow().shown_key() else {
            ui.label("computing…");
            return;
        };
        // Read in place (not copied every frame); `upload` rebuilds only for a new grid.
        let cache = self.cache.clone();
        if let Some(grid) = cache.borrow().shown() {
            self.upload(ui.ctx(), grid);
        }
        let side = ui
            .available_width()
            .min(ui.available_height() - 40.0)
            .max(120.0);
        let (rect, _) = ui.allocate_exact_size(Vec2::splat(side), Sense::hover());
        let painter = ui.painter_at(rect);
        if let Some(tex) = &self.texture {
            painter.image(
                tex.id(),
                rect,
                Rect::from_min_max(Pos2::new(0.0, 0.0), Pos2::new(1.0, 1.0)),
                Color32::WHITE,
            );
        }
        let to_screen = |q: [f64; 2]| {
            let u = ((q[0] - spec.q1.0) / (spec.q1.1 - spec.q1.0)) as f32;
            let v = ((q[1] - spec.q2.0) / (spec.q2.1 - spec.q2.0)) as f32;
            Pos2::new(
                rect.left() + u * rect.width(),
                rect.bottom() - v * rect.height(),
            )
        };
        let strokes = [
            Stroke::new(2.0, Color32::WHITE),
            Stroke::new(1.5, Color32::from_rgb(250, 220, 70)),
        ];
        for (lines, stroke) in self.contours.iter().zip(strokes) {
            for line in lines {
                // One point per crossed cell edge, 1-2 px apart at this size: thinned.
                painter.line(
                    thin_polyline(line.iter().map(|&q| to_screen(q)), 1.5),
                    stroke,
                );
            }
        }
        if let Some(g) = h.gait(spec.beta) {
            let pts = thin_polyline(g.orbit.iter().map(|s| to_screen([s[0], s[1]])), 1.5);
            painter.line(pts, Stroke::new(1.5, Color32::from_rgb(80, 160, 255)));
            if self.velocities == Velocities::Gait {
                let fp = g.fixed_point;
                painter.text(
                    to_screen([fp[0], fp[1]]),
                    egui::Align2::CENTER_CENTER,
                    "*",
                    egui::FontId::proportional(22.0),
                    Color32::WHITE,
                );
            }
        }
        let x = h.state();
        // The dot is the state on this slice only where the slice is of its velocities: a
        // current-velocities slice of older ones marks it stale (a hollow grey ring).
        let stale = self.velocities == Velocities::Current
            && ((x[2] - spec.velocities[0]).abs() > STALE_DQ
                || (x[3] - spec.velocities[1]).abs() > STALE_DQ);
        if x.iter().all(|v| v.is_finite()) {
            let p = to_screen([x[0], x[1]]);
            if rect.expand(4.0).contains(p) {
                if stale {
                    painter.circle_stroke(p, 5.0, Stroke::new(1.5, Color32::from_gray(150)));
                } else {
                    painter.circle_stroke(p, 5.0, Stroke::new(2.0, Color32::BLACK));
                    painter.circle_filled(p, 3.0, Color32::from_rgb(255, 240, 0));
                }
            }
        }
        let n = LEVELS[level];
        let wait = self.refresh_wait_ms();
        let cache = self.cache.borrow();
        let status = if cache.is_finished() {
            format!("{n}×{n}, done")
        } else if let (true, Some(ms)) = (cache.is_refreshing(), wait) {
            // The worker refreshes at most once a few seconds: say when, not "0 %".
            format!(
                "{n}×{n}, next update to the newest velocities in {:.1} s",
                ms / 1000.0
            )
        } else if cache.is_refreshing() {
            format!(
                "{n}×{n}, updating to the newest velocities {:.0} %",
                100.0 * cache.progress()
            )
        } else {
            format!("{n}×{n}, refining {:.0} %", 100.0 * cache.progress())
        };
        drop(cache);
        self.last_caption.clone_from(&status);
        ui.label(format!(
            "q1 in [{:.1}, {:.1}] (across), q2 in [{:.1}, {:.1}] (up); β = {:.4}, dq = ({:+.2}, {:+.2}); {status}",
            spec.q1.0, spec.q1.1, spec.q2.0, spec.q2.1, spec.beta, spec.velocities[0], spec.velocities[1]
        ));
        ui.label(if stale {
            "white: V = 0 (BRT edge), yellow: V = δ, blue: gait orbit, grey ring: state (the slice is of older velocities)"
        } else {
            "white: V = 0 (BRT edge), yellow: V = δ, blue: gait orbit, dot: state"
        });
    }

    fn upload(&mut self, ctx: &egui::Context, grid: &SliceGrid) {
        if self.texture_of == Some((grid.level, grid.spec)) && self.texture.is_some() {
            return;
        }
        let scale = grid
            .range()
            .map(|(lo, hi)| lo.abs().max(hi.abs()).max(1e-6))
            .unwrap_or(1.0);
        let n = grid.n;
        // Row 0 of the image is the top: the largest q2.
        let pixels: Vec<Color32> = (0..n * n)
            .map(|k| {
                let (i, row) = (k % n, k / n);
                colour(grid.values[(n - 1 - row) * n + i], scale)
            })
            .collect();
        let image = ColorImage::new([n, n], pixels);
        match &mut self.texture {
            Some(t) => t.set(image, TextureOptions::NEAREST),
            None => {
                self.texture = Some(ctx.load_texture("brt-slice", image, TextureOptions::NEAREST))
            }
        }
        self.texture_of = Some((grid.level, grid.spec));
        self.contours = [
            grid.contour_lines(0.0),
            if grid.spec.delta != 0.0 {
                grid.contour_lines(grid.spec.delta)
            } else {
                Vec::new()
            },
        ];
    }
}

/// The points of a screen polyline less than `min_px` from the last one kept dropped (the
/// last point always kept): a dense orbit draws with a few hundred vertices, not thousands.
/// The plots' rule ([`super::phase::thin_points`]) in pixels.
pub fn thin_polyline(points: impl IntoIterator<Item = Pos2>, min_px: f32) -> Vec<Pos2> {
    let pts: Vec<[f64; 2]> = points
        .into_iter()
        .map(|p| [f64::from(p.x), f64::from(p.y)])
        .collect();
    super::phase::thin_points(&pts, [1.0, 1.0], f64::from(min_px))
        .into_iter()
        .map(|p| Pos2::new(p[0] as f32, p[1] as f32))
        .collect()
}
