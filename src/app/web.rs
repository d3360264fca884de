//! The browser side (wasm32 only): starting eframe on the canvas, the error page, the
//! status line the browser test reads, and the weights file upload.

use std::cell::{Cell, RefCell};
use std::rc::Rc;

use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::Closure;

use super::{AppConfig, GaitreachApp, SharedProfile};

thread_local! {
    /// The running app's frame profile, for [`frame_profile_json`] and [`reset_profile`].
    static PROFILE: RefCell<Option<SharedProfile>> = const { RefCell::new(None) };
    /// Whether the next live frame writes the status line (the first one always does).
    static STATUS_WANTED: Cell<bool> = const { Cell::new(true) };
    /// The app's egui context: a status request must bring a frame even when the app is
    /// idle (paused), where egui paints only on input.
    static CONTEXT: RefCell<Option<egui::Context>> = const { RefCell::new(None) };
    /// A walker the page asked for by name ([`request_walker`]), for the next frame.
    static WALKER_REQUEST: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// Asks the app to switch to the shipped walker `name` (as its picker would), next frame.
pub fn request_walker(name: String) {
    WALKER_REQUEST.set(Some(name));
    request_status();
}

/// The walker asked for since the last frame, if any.
pub fn take_walker_request() -> Option<String> {
    WALKER_REQUEST.take()
}

/// The running app's frame profile (median and 95th percentile of each part, ms, over the
/// frames since the page started or since [`reset_profile`]) as JSON; `null` before the app
/// runs. Computed when asked, so the measurement costs the frames nothing.
pub fn frame_profile_json() -> String {
    PROFILE.with_borrow(|p| {
        let summary = p.as_ref().map(|p| p.borrow().summary());
        serde_json::to_string(&summary).unwrap_or_else(|_| "null".into())
    })
}

/// The running app's frame profile, every recorded frame of each part (ms), as JSON (for
/// looking at the outliers); `null` before the app runs.
pub fn frame_series_json() -> String {
    PROFILE.with_borrow(|p| match p {
        Some(p) => serde_json::to_string(&*p.borrow()).unwrap_or_else(|_| "null".into()),
        None => "null".into(),
    })
}

/// Starts a measurement window: forgets the frames recorded so far.
pub fn reset_profile() {
    PROFILE.with_borrow(|p| {
        if let Some(p) = p {
            p.borrow_mut().clear();
        }
    });
}

/// A file the browser is reading: `(name, bytes or error)` once done.
pub type FileSlot = Rc<RefCell<Option<(String, Result<Vec<u8>, WebError>)>>>;

/// Where the browser puts several chosen files once read: `(name, bytes)` each.
pub type FilesSlot = Rc<RefCell<Option<Result<Vec<(String, Vec<u8>)>, WebError>>>>;

/// What the page could not do. JavaScript errors carry their debug text: a `JsValue` is not
/// a Rust error.
#[derive(Debug, thiserror::Error)]
pub enum WebError {
    /// No `document` (not in a browser window).
    #[error("the page has no document")]
    NoDocument,
    /// The page lacks the app's canvas element.
    #[error("the page has no #gaitreach_canvas")]
    NoCanvas,
    /// The element with the canvas id is not a canvas.
    #[error("#gaitreach_canvas is not a canvas")]
    NotACanvas,
    /// Neither WebGL2 nor WebGL1 could be created.
    #[error(
        "this page needs WebGL, and this browser gives it none: enable hardware acceleration \
         (or WebGL) in the browser's settings, or open the page in another browser. The desktop \
         app (`cargo run --release`) needs no browser."
    )]
    NoWebGl,
    /// eframe failed to start (its message).
    #[error("eframe could not start on the canvas: {0}")]
    Eframe(String),
    /// The file chooser could not be made (the browser's message).
    #[error("cannot create a file input: {0}")]
    FileInput(String),
    /// A chosen file could not be read (the browser's message).
    #[error("cannot read the file: {0}")]
    ReadFile(String),
    /// A file the page ships could not be fetched (its URL and why).
    #[error("cannot fetch {0}")]
    Fetch(String),
}

fn document() -> Option<web_sys::Document> {
    web_sys::window()?.document()
}

/// Replaces the page with a readable error; `reload` adds the advice to reload and report
/// (not for a browser that lacks what the page needs).
pub fn show_error(msg: &str, reload: bool) {
    let Some(doc) = document() else {
        return;
    };
    if let Some(el) = doc.get_element_by_id("loading") {
        el.remove();
    }
    if let Some(el) = doc.get_element_by_id("gaitreach_canvas") {
        el.remove();
    }
    if let Some(el) = doc.get_element_by_id("error") {
        let advice = if reload {
            "\n\nReload the page; if it persists, report this message."
        } else {
            ""
        };
        el.set_text_content(Some(&format!(
            "gaitreach could not start.\n\n{msg}{advice}"
        )));
        let _ = el.set_attribute("style", "display:block");
    }
}

/// The page's query string (`?…`), or empty.
fn query_string() -> String {
    let Some(window) = web_sys::window() else {
        return String::new();
    };
    js_sys::Reflect::get(&window, &"location".into())
        .and_then(|loc| js_sys::Reflect::get(&loc, &"search".into()))
        .ok()
        .and_then(|s| s.as_string())
        .unwrap_or_default()
}

/// Starts the app on the page's canvas `#gaitreach_canvas`. `?synthetic` in the address
/// loads the synthetic value function (for trying the panels and measuring them);
/// `?current` starts the BRT slice at the robot's current velocities.
pub fn start(mut config: AppConfig) {
    if query_string().contains("current") {
        config.slice_at_current_velocities = true;
    }
    if query_string().contains("synthetic")
        && config.value.is_none()
        && let Ok(lib) = crate::gait::Library::embedded()
    {
        config.value = Some(super::synthetic::app_synthetic_model(
            lib,
            "synthetic l(x; β) − 0.4 t (?synthetic)",
        ));
    }
    std::panic::set_hook(Box::new(|info| {
        let msg = info.to_string();
        web_sys::console::error_1(&format!("gaitreach panicked: {msg}").into());
        show_error(&msg, true);
    }));
    wasm_bindgen_futures::spawn_local(async move {
        if let Err(e) = run(config).await {
            web_sys::console::error_1(&format!("gaitreach failed to start: {e}").into());
            show_error(&e.to_string(), !matches!(e, WebError::NoWebGl));
        }
    });
}

async fn run(config: AppConfig) -> Result<(), WebError> {
    let doc = document().ok_or(WebError::NoDocument)?;
    let canvas = doc
        .get_element_by_id("gaitreach_canvas")
        .ok_or(WebError::NoCanvas)?
        .dyn_into::<web_sys::HtmlCanvasElement>()
        .map_err(|_| WebError::NotACanvas)?;
    if !create_gl_context(&canvas) {
        return Err(WebError::NoWebGl);
    }
    // eframe listens to `touchmove` on the document, where browsers make listeners passive:
    // a `preventDefault` there only logs an error. The canvas's CSS `touch-action: none`
    // keeps the browser's own panning and zooming off it instead.
    let options = eframe::WebOptions {
        should_prevent_default: Box::new(|e| !matches!(e, egui::Event::PointerMoved(_))),
        ..Default::default()
    };
    eframe::WebRunner::new()
        .start(
            canvas,
            options,
            Box::new(move |cc| {
                let app = GaitreachApp::new(config);
                PROFILE.set(Some(app.profile.clone()));
                CONTEXT.set(Some(cc.egui_ctx.clone()));
                Ok(Box::new(app))
            }),
        )
        .await
        .map_err(|e| WebError::Eframe(format!("{e:?}")))
}

/// Creates the canvas's WebGL context before eframe asks for it, without multisampling and
/// without depth or stencil buffers: eframe then gets this context (a canvas hands out one
/// context per kind). egui anti-aliases its shapes itself (feathering), as the desktop app
/// does with no multisampling; the browser's default 4× MSAA only multiplies the fill and
/// resolve work, which under software WebGL (SwiftShader) costs the page's two cores. WebGL2
/// first, WebGL1 where it is missing, as eframe's `BestFirst`. False where neither can be
/// made.
fn create_gl_context(canvas: &web_sys::HtmlCanvasElement) -> bool {
    let attrs = js_sys::Object::new();
    for (key, value) in [("antialias", false), ("depth", false), ("stencil", false)] {
        let _ = js_sys::Reflect::set(&attrs, &key.into(), &value.into());
    }
    ["webgl2", "webgl"].into_iter().any(|kind| {
        matches!(
            canvas.get_context_with_context_options(kind, &attrs),
            Ok(Some(_))
        )
    })
}

/// Asks for the status line: the next frame, which this schedules, writes `#status`.
pub fn request_status() {
    STATUS_WANTED.set(true);
    CONTEXT.with_borrow(|c| {
        if let Some(ctx) = c {
            ctx.request_repaint();
        }
    });
}

/// Writes the status line `#status` (JSON) at the first live frame, which also removes the
/// loading note, and then at each frame after [`request_status`]: the page's users do not
/// pay for the tests' readout every frame. The frame profile is not in it:
/// [`frame_profile_json`] computes that when asked.
pub fn report_status(app: &GaitreachApp) {
    let Some(live) = app.live() else {
        return;
    };
    if !STATUS_WANTED.replace(false) {
        return;
    }
    let Some(doc) = document() else {
        return;
    };
    if let Some(el) = doc.get_element_by_id("loading") {
        el.remove();
        web_sys::console::log_1(&"gaitreach: first frame".into());
    }
    let h = &live.harness;
    let x: Vec<f64> = h.state().iter().copied().collect();
    let hip = live.view.hip_on_screen(h).map(|p| [p.x, p.y]);
    let slice = serde_json::json!({
        "n": live.slice.cache().shown().map(|g| g.n),
        "finished": live.slice.cache().is_finished(),
        "abandoned": live.slice.cache().abandoned,
        "background_ms": live.slice.background_work().map(|w| w.0),
        "background_queries": live.slice.background_work().map(|w| w.1),
        "worker": live.slice.worker_stats().map(|w| serde_json::json!({
            "cells_kept": w.cells_kept,
            "startup_ms": w.startup_ms,
            "model_ms": w.model_ms,
            "compute_ms": w.compute_ms,
        })),
        "queries_per_frame": live.slice.queries_this_frame(),
        "current_velocities": live.slice.velocities == super::brt_slice::Velocities::Current,
        "caption": live.slice.last_caption,
    });
    let status = serde_json::json!({
        "frames": app.frames,
        "t": h.sim().t,
        "steps": h.sim().steps,
        "x": x,
        "pushes": h.pushes_applied(),
        "last_ddq": h.last_push().map(|p| p.ddq),
        "fall": h.fall().map(|f| f.name()),
        "hip_px": hip,
        "px_per_m": live.view.last_transform.map(|t| t.pixels_per_m),
        "paused": h.mode() == super::harness::RunMode::Paused,
        "beta_active": h.active_beta(),
        "beta_star": h.desired_beta(),
        "controller": h.controller_kind().label(),
        "speed": h.speed(),
        "achieved_rate": h.achieved_rate(),
        "speed_line": super::walker_view::speed_line(h),
        "layout": format!("{:?}", live.layout),
        "walker": live.walkers.current,
        "walker_choices": live.walkers.choices(),
        "walker_message": live.walkers.message.as_ref().map(|m| m.1.clone()),
        "beta_range": h.library().range(),
        "leg_length_m": h.params().leg_length_m,
        "panels": live
            .panel_rects
            .iter()
            .map(|(name, r)| (name.to_string(), [r.min.x, r.min.y, r.max.x, r.max.y]))
            .collect::<std::collections::BTreeMap<_, _>>(),
        "feasible": h.feasibility().map(|f| f.feasible().collect::<Vec<_>>()),
        "beta_star_margin": h.feasibility().map(|f| f.desired.1),
        "reason": super::feasibility::reason(h).1,
        "slice": slice,
        "readout": live.push.last_readout.map(|r| [r.min.x, r.min.y, r.max.x, r.max.y]),
        "preview": live.push.last_claim.as_ref().map(|c| serde_json::json!({
            "feasible": c.feasible,
            "certified": c.certified,
        })),
        "at_push": h.feasibility_at_push().map(|f| serde_json::json!({
            "feasible": f.feasible().collect::<Vec<_>>(),
            "certified": f.desired.1 <= 0.0,
        })),
    });
    if let Some(el) = doc.get_element_by_id("status") {
        el.set_text_content(Some(&status.to_string()));
    }
}

/// A file `<input>` element (not in the page: `click()` opens the chooser).
fn file_input() -> Result<web_sys::HtmlInputElement, WebError> {
    let doc = document().ok_or(WebError::NoDocument)?;
    let input = doc
        .create_element("input")
        .map_err(|e| WebError::FileInput(format!("{e:?}")))?
        .dyn_into::<web_sys::HtmlInputElement>()
        .map_err(|e| WebError::FileInput(format!("{e:?}")))?;
    input.set_type("file");
    Ok(input)
}

/// Opens the browser's file chooser; the bytes land in `slot` when read.
pub fn pick_file(slot: FileSlot) -> Result<(), WebError> {
    let input = file_input()?;
    let inp = input.clone();
    let on_change = Closure::once_into_js(move || {
        let Some(file) = inp.files().and_then(|f| f.get(0)) else {
            return;
        };
        let name = file.name();
        let promise = file.array_buffer();
        wasm_bindgen_futures::spawn_local(async move {
            let result = wasm_bindgen_futures::JsFuture::from(promise)
                .await
                .map(|buf| js_sys::Uint8Array::new(&buf).to_vec())
                .map_err(|e| WebError::ReadFile(format!("{e:?}")));
            *slot.borrow_mut() = Some((name, result));
        });
    });
    input.set_onchange(Some(on_change.unchecked_ref()));
    input.click();
    Ok(())
}

/// The bytes of `url` (relative to the page), fetched.
async fn fetch_bytes(url: &str) -> Result<Vec<u8>, WebError> {
    use wasm_bindgen_futures::JsFuture;
    let fail = |why: String| WebError::Fetch(format!("{url}: {why}"));
    let window = web_sys::window().ok_or_else(|| fail("no window".into()))?;
    let response: web_sys::Response = JsFuture::from(window.fetch_with_str(url))
        .await
        .map_err(|e| fail(format!("{e:?}")))?
        .dyn_into()
        .map_err(|e| fail(format!("not a response: {e:?}")))?;
    if !response.ok() {
        return Err(fail(format!("HTTP {}", response.status())));
    }
    let buf = response
        .array_buffer()
        .map_err(|e| fail(format!("{e:?}")))?;
    let buf = JsFuture::from(buf)
        .await
        .map_err(|e| fail(format!("{e:?}")))?;
    Ok(js_sys::Uint8Array::new(&buf).to_vec())
}

/// Runs `reads` one after another; their `(name, bytes)` land in `slot` once all are in,
/// or the first failure.
fn read_all_into<F>(slot: FilesSlot, reads: Vec<F>)
where
    F: std::future::Future<Output = Result<(String, Vec<u8>), WebError>> + 'static,
{
    wasm_bindgen_futures::spawn_local(async move {
        let mut out = Vec::with_capacity(reads.len());
        for read in reads {
            match read.await {
                Ok(file) => out.push(file),
                Err(e) => {
                    *slot.borrow_mut() = Some(Err(e));
                    return;
                }
            }
        }
        *slot.borrow_mut() = Some(Ok(out));
    });
}

/// Fetches the files `names` of the folder `dir` (relative to the page); their names and
/// bytes land in `slot` once all are in, or the first failure.
pub fn fetch_files(dir: String, names: Vec<&'static str>, slot: FilesSlot) {
    let reads = names
        .into_iter()
        .map(|name| {
            let url = format!("{dir}/{name}");
            async move { Ok((name.to_string(), fetch_bytes(&url).await?)) }
        })
        .collect();
    read_all_into(slot, reads);
}

/// Opens the browser's file chooser for several files (a bundle's); their names and bytes
/// land in `slot` once all are read.
pub fn pick_files(slot: FilesSlot) -> Result<(), WebError> {
    let input = file_input()?;
    input.set_multiple(true);
    let inp = input.clone();
    let on_change = Closure::once_into_js(move || {
        let Some(list) = inp.files() else {
            return;
        };
        let reads = (0..list.length())
            .filter_map(|k| list.get(k))
            .map(|file| async move {
                let name = file.name();
                let buf = wasm_bindgen_futures::JsFuture::from(file.array_buffer())
                    .await
                    .map_err(|e| WebError::ReadFile(format!("{name}: {e:?}")))?;
                Ok((name, js_sys::Uint8Array::new(&buf).to_vec()))
            })
            .collect();
        read_all_into(slot, reads);
    });
    input.set_onchange(Some(on_change.unchecked_ref()));
    input.click();
    Ok(())
}
