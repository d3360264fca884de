//! The browser side (wasm32 only): starting eframe on the canvas, the error page, the
//! status line the browser test reads, and the weights file upload.

use std::cell::RefCell;
use std::rc::Rc;

use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::Closure;

use super::{AppConfig, GaitreachApp};

/// A file the browser is reading: `(name, bytes or error)` once done.
pub type FileSlot = Rc<RefCell<Option<(String, Result<Vec<u8>, WebError>)>>>;

/// What the page could not do. JavaScript errors carry their debug text: a `JsValue` is not
/// a Rust error.
#[derive(Debug, thiserror::Error)]
pub enum WebError {
    #[error("the page has no document")]
    NoDocument,
    #[error("the page has no #gaitreach_canvas")]
    NoCanvas,
    #[error("#gaitreach_canvas is not a canvas")]
    NotACanvas,
    #[error("eframe could not start on the canvas: {0}")]
    Eframe(String),
    #[error("cannot create a file input: {0}")]
    FileInput(String),
    #[error("cannot read the file: {0}")]
    ReadFile(String),
}

fn document() -> Option<web_sys::Document> {
    web_sys::window()?.document()
}

/// Replaces the page with a readable error.
pub fn show_error(msg: &str) {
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
        el.set_text_content(Some(&format!(
            "gaitreach could not start.\n\n{msg}\n\nReload the page; if it persists, report this message."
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
        show_error(&msg);
    }));
    wasm_bindgen_futures::spawn_local(async move {
        if let Err(e) = run(config).await {
            web_sys::console::error_1(&format!("gaitreach failed to start: {e}").into());
            show_error(&e.to_string());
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
    eframe::WebRunner::new()
        .start(
            canvas,
            eframe::WebOptions::default(),
            Box::new(move |_cc| Ok(Box::new(GaitreachApp::new(config)))),
        )
        .await
        .map_err(|e| WebError::Eframe(format!("{e:?}")))
}

/// Writes the status line `#status` (JSON) every frame; removes the loading note.
pub fn report_status(app: &GaitreachApp) {
    let Some(doc) = document() else {
        return;
    };
    let Some(live) = app.live() else {
        return;
    };
    if let Some(el) = doc.get_element_by_id("loading") {
        el.remove();
        web_sys::console::log_1(&"gaitreach: first frame".into());
    }
    let h = &live.harness;
    let x: Vec<f64> = h.state().iter().copied().collect();
    let hip = live.view.hip_on_screen(h).map(|p| [p.x, p.y]);
    let cpu = app.cpu_time_stats_ms();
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
        "beta_active": h.active_beta(),
        "beta_star": h.desired_beta(),
        "controller": h.controller_kind().label(),
        "cpu_ms_median": cpu.map(|c| c.0),
        "cpu_ms_p95": cpu.map(|c| c.1),
        "speed": h.speed(),
        "achieved_rate": h.achieved_rate(),
        "speed_line": super::walker_view::speed_line(h),
        "layout": format!("{:?}", live.layout),
        "panels": live
            .panel_rects
            .iter()
            .map(|(name, r)| (name.to_string(), [r.min.x, r.min.y, r.max.x, r.max.y]))
            .collect::<std::collections::BTreeMap<_, _>>(),
        "feasible": h.feasibility().map(|f| f.feasible().collect::<Vec<_>>()),
        "beta_star_margin": h.feasibility().map(|f| f.desired.1),
        "reason": super::feasibility::reason(h).1,
        "slice": slice,
        "profile": {
            "sim_ms": super::p50_p95(live.profile.sim_ms.iter().copied()),
            "slice_ms": super::p50_p95(live.profile.slice_ms.iter().copied()),
            "plots_ms": super::p50_p95(live.profile.plots_ms.iter().copied()),
            "view_ms": super::p50_p95(live.profile.view_ms.iter().copied()),
            "show_ms": super::p50_p95(live.profile.show_ms.iter().copied()),
            "ui_ms": super::p50_p95(app.ui_ms.iter().copied()),
            "egui_ms": super::p50_p95(app.egui_ms.iter().copied()),
        },
        "readout": live.push.last_readout.map(|r| [r.min.x, r.min.y, r.max.x, r.max.y]),
    });
    if let Some(el) = doc.get_element_by_id("status") {
        el.set_text_content(Some(&status.to_string()));
    }
}

/// Opens the browser's file chooser; the bytes land in `slot` when read.
pub fn pick_file(slot: FileSlot) -> Result<(), WebError> {
    let doc = document().ok_or(WebError::NoDocument)?;
    let input = doc
        .create_element("input")
        .map_err(|e| WebError::FileInput(format!("{e:?}")))?
        .dyn_into::<web_sys::HtmlInputElement>()
        .map_err(|e| WebError::FileInput(format!("{e:?}")))?;
    input.set_type("file");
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
