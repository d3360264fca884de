//! The BRT slice computed in a Web Worker (wasm32 only): a second thread, so the slice
//! reaches full resolution in wall time whatever the page's frames cost.
//!
//! Where WebGL is software-rendered, the page's main thread is blocked in the graphics
//! calls for most of each ~280 ms frame: neither the frame's slice budget nor tasks between
//! frames ([`super::background::SliceRefiner`]) get much time there (timers fired 7 times
//! in 3 s in the CI's headless Chromium). The worker is another instance of this very
//! module: [`start`] runs a two-line module script that imports the page's own `.js` (the
//! `modulepreload` link Trunk writes) and instantiates the page's compiled module, which
//! the first message hands over; its entry point is [`worker_main`], exported as
//! `slice_worker_main` by the binary.
//!
//! Protocol (JavaScript arrays, numbers as f64, so the values are the bits the page would
//! compute):
//! - worker → page: `["ready"]` once it listens, `["model", ms]` when it has built a model,
//!   `[id, Float64Array values, busy ms]` per job, `["error", text]` when it cannot build a
//!   model;
//! - page → worker: `["model", kind, horizon, rate, Uint8Array weights, value_json,
//!   gaits_json]` (kind `embedded`, `weights`, `synthetic` or `files`, [`ValueSource`]; the
//!   two texts are a bundle's `value.json` and `gaits.json` for `files`, empty otherwise),
//!   then `["job", id, n, start, count, Float64Array spec]` ([`super::slice::SliceCache::jobs_to_finish`]: all the jobs that finish the
//!   computation, sent together, the next batch once they are all answered). A result is
//!   kept only if the computation is still where the job started ([`super::slice::SliceCache::accept`]).

use std::cell::{Cell, RefCell};
use std::rc::Rc;

use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::{Closure, JsValue};

use super::brt_slice::{SharedSliceCache, now_ms};
use super::plugins::ValueSource;
use super::slice::{SliceJob, SliceSpec, slice_queries};
use crate::control::SharedValue;

/// Least time between two refreshes of a finished slice for new velocities (ms): the
/// robot's velocities change all the time, and a refresh costs ~9,000 queries (~0.4 s of
/// the worker's time in wasm).
pub const REFRESH_MS: f64 = 4000.0;

/// The page's side: the worker, the job in flight and the model it holds.
pub struct SliceWorker {
    shared: Rc<Shared>,
    /// The worker's listeners (they hold the shared state weakly).
    _on_message: Closure<dyn FnMut(web_sys::MessageEvent)>,
    _on_error: Closure<dyn FnMut(JsValue)>,
}

struct Shared {
    worker: web_sys::Worker,
    cache: SharedSliceCache,
    ctx: egui::Context,
    /// The worker listens.
    ready: Cell<bool>,
    /// It failed (no model, a script error): the page computes alone from then on.
    failed: Cell<bool>,
    /// The jobs sent and not answered yet, in order.
    in_flight: RefCell<std::collections::VecDeque<(u32, SliceJob)>>,
    next_id: Cell<u32>,
    /// The model the panel wants and the one the worker was sent.
    wanted: RefCell<Option<ValueSource>>,
    sent: RefCell<Option<ValueSource>>,
    /// Cells the worker computed that were kept, in all.
    kept: Cell<usize>,
    /// When the worker was started and when it said it was ready (page clock, ms).
    started_ms: f64,
    ready_ms: Cell<Option<f64>>,
    /// The worker's own time building models and computing jobs (ms, its clock).
    model_ms: Cell<f64>,
    busy_ms: Cell<f64>,
    /// When the last refresh (new velocities only) was sent (page clock, ms).
    last_refresh_ms: Cell<Option<f64>>,
}

/// The URL in the `href` of the first element matching `selector`, resolved.
fn link_href(doc: &web_sys::Document, selector: &str) -> Option<String> {
    let el = doc.query_selector(selector).ok()??;
    js_sys::Reflect::get(&el, &"href".into()).ok()?.as_string()
}

/// Starts the worker for `cache`; `None` where the page cannot (no Trunk links, no module
/// workers): the slice is then computed on the page.
pub fn start(cache: SharedSliceCache, ctx: egui::Context) -> Option<SliceWorker> {
    let doc = web_sys::window()?.document()?;
    let glue = link_href(&doc, "link[rel=modulepreload]")?;
    // The page's compiled module is handed over in the first message (no second fetch
    // and compilation of the .wasm).
    let script = format!(
        "import init, * as b from {glue:?};\n\
         self.onmessage = async (e) => {{ self.onmessage = null; await init({{ module_or_path: e.data }}); b.slice_worker_main(); }};\n"
    );
    let parts = js_sys::Array::of1(&script.into());
    let bag = web_sys::BlobPropertyBag::new();
    bag.set_type("text/javascript");
    let blob = web_sys::Blob::new_with_str_sequence_and_options(&parts, &bag).ok()?;
    let url = web_sys::Url::create_object_url_with_blob(&blob).ok()?;
    let options = web_sys::WorkerOptions::new();
    options.set_type(web_sys::WorkerType::Module);
    let worker = web_sys::Worker::new_with_options(&url, &options).ok()?;
    worker.post_message(&wasm_bindgen::module()).ok()?;
    let shared = Rc::new(Shared {
        worker,
        cache,
        ctx,
        ready: Cell::new(false),
        failed: Cell::new(false),
        in_flight: RefCell::new(std::collections::VecDeque::new()),
        next_id: Cell::new(1),
        wanted: RefCell::new(None),
        sent: RefCell::new(None),
        kept: Cell::new(0),
        started_ms: now_ms(),
        ready_ms: Cell::new(None),
        model_ms: Cell::new(0.0),
        busy_ms: Cell::new(0.0),
        last_refresh_ms: Cell::new(None),
    });
    let s = Rc::downgrade(&shared);
    let on_message =
        Closure::<dyn FnMut(web_sys::MessageEvent)>::new(move |e: web_sys::MessageEvent| {
            if let Some(s) = s.upgrade() {
                on_message(&s, &e.data());
            }
        });
    let s = Rc::downgrade(&shared);
    let on_error = Closure::<dyn FnMut(JsValue)>::new(move |_e: JsValue| {
        if let Some(s) = s.upgrade() {
            fail(&s, "the slice worker stopped with an error");
        }
    });
    shared
        .worker
        .set_onmessage(Some(on_message.as_ref().unchecked_ref()));
    shared
        .worker
        .set_onerror(Some(on_error.as_ref().unchecked_ref()));
    Some(SliceWorker {
        shared,
        _on_message: on_message,
        _on_error: on_error,
    })
}

impl SliceWorker {
    /// The panel's model is `source`: computes its slice in the worker. Returns whether the
    /// worker takes it (`false`: failed, so the page computes alone).
    pub fn wake(&self, source: &ValueSource) -> bool {
        if self.shared.failed.get() {
            return false;
        }
        *self.shared.wanted.borrow_mut() = Some(source.clone());
        pump(&self.shared);
        true
    }

    /// Cells the worker computed and the page kept, since the start.
    pub fn cells_kept(&self) -> usize {
        self.shared.kept.get()
    }

    /// The worker's own time (ms) building models and computing jobs, since the start.
    pub fn worker_ms(&self) -> (f64, f64) {
        (self.shared.model_ms.get(), self.shared.busy_ms.get())
    }

    /// How long the worker took to start (ms), once it has.
    pub fn startup_ms(&self) -> Option<f64> {
        self.shared
            .ready_ms
            .get()
            .map(|t| t - self.shared.started_ms)
    }

    /// The worker is ready and has not failed.
    pub fn is_up(&self) -> bool {
        self.shared.ready.get() && !self.shared.failed.get()
    }

    /// Time (ms) the refresh for the robot's newest velocities still waits for its turn
    /// (at most one a [`REFRESH_MS`]); `None` where nothing waits.
    pub fn refresh_wait_ms(&self) -> Option<f64> {
        let s = &self.shared;
        if !self.is_up()
            || !s.in_flight.borrow().is_empty()
            || !s.cache.try_borrow().is_ok_and(|c| c.is_refreshing())
        {
            return None;
        }
        let left = s.last_refresh_ms.get()? + REFRESH_MS - now_ms();
        (left > 0.0).then_some(left)
    }

    /// The worker is gone (an error): the page computes alone.
    pub fn failed(&self) -> bool {
        self.shared.failed.get()
    }
}

impl Drop for SliceWorker {
    fn drop(&mut self) {
        self.shared.worker.terminate();
    }
}

fn fail(shared: &Shared, why: &str) {
    if !shared.failed.replace(true) {
        web_sys::console::warn_1(
            &format!("gaitreach: {why}; the page computes the BRT slice alone").into(),
        );
    }
    shared.in_flight.borrow_mut().clear();
}

/// Sends the wanted model if the worker does not hold it, then, when no job is in flight,
/// every job that finishes the computation in progress ([`super::slice::SliceCache::jobs_to_finish`]):
/// the worker computes ahead while the page's thread is busy, and each result is taken
/// when the page gets to it.
fn pump(shared: &Shared) {
    if !shared.ready.get() || shared.failed.get() || !shared.in_flight.borrow().is_empty() {
        return;
    }
    // A refresh for the robot's newest velocities waits its turn: at most one a
    // `REFRESH_MS`, so the worker leaves the page's threads their time.
    let refreshing = shared.cache.try_borrow().is_ok_and(|c| c.is_refreshing());
    if refreshing
        && shared
            .last_refresh_ms
            .get()
            .is_some_and(|t| now_ms() - t < REFRESH_MS)
    {
        return;
    }
    let wanted = shared.wanted.borrow().clone();
    let Some(source) = wanted else {
        return;
    };
    if shared.sent.borrow().as_ref() != Some(&source) {
        if shared.worker.post_message(&model_message(&source)).is_err() {
            fail(shared, "the slice worker refused a model");
            return;
        }
        *shared.sent.borrow_mut() = Some(source);
    }
    let Ok(cache) = shared.cache.try_borrow() else {
        return;
    };
    let jobs = cache.jobs_to_finish();
    drop(cache);
    if refreshing && !jobs.is_empty() {
        shared.last_refresh_ms.set(Some(now_ms()));
    }
    for job in jobs {
        let id = shared.next_id.get();
        shared.next_id.set(id.wrapping_add(1));
        if shared.worker.post_message(&job_message(id, &job)).is_err() {
            fail(shared, "the slice worker refused a job");
            return;
        }
        shared.in_flight.borrow_mut().push_back((id, job));
    }
}

fn on_message(shared: &Shared, data: &JsValue) {
    let Ok(msg) = data.clone().dyn_into::<js_sys::Array>() else {
        return;
    };
    let head = msg.get(0);
    if head.as_string().as_deref() == Some("ready") {
        shared.ready.set(true);
        shared.ready_ms.set(Some(now_ms()));
        pump(shared);
        return;
    }
    if head.as_string().as_deref() == Some("model") {
        shared
            .model_ms
            .set(shared.model_ms.get() + msg.get(1).as_f64().unwrap_or(0.0));
        return;
    }
    if head.as_string().as_deref() == Some("error") {
        let why = msg.get(1).as_string().unwrap_or_default();
        fail(
            shared,
            &format!("the slice worker could not build the model ({why})"),
        );
        return;
    }
    let Some(id) = head.as_f64() else {
        return;
    };
    let front = shared.in_flight.borrow().front().copied();
    let Some((want, job)) = front else {
        return;
    };
    if f64::from(want) != id {
        return;
    }
    shared.in_flight.borrow_mut().pop_front();
    shared
        .busy_ms
        .set(shared.busy_ms.get() + msg.get(2).as_f64().unwrap_or(0.0));
    let values = msg
        .get(1)
        .dyn_into::<js_sys::Float64Array>()
        .map(|a| a.to_vec())
        .unwrap_or_default();
    if let Ok(mut cache) = shared.cache.try_borrow_mut() {
        let before = cache.shown_key();
        let kept = cache.accept(&job, &values);
        shared.kept.set(shared.kept.get() + kept);
        if cache.shown_key() != before {
            shared.ctx.request_repaint();
        }
    }
    pump(shared);
}

fn model_message(source: &ValueSource) -> js_sys::Array {
    let (kind, horizon, rate, weights, value_json, gaits_json): (
        &str,
        f64,
        f64,
        &[u8],
        &str,
        &str,
    ) = match source {
        ValueSource::Embedded => ("embedded", 0.0, 0.0, &[], "", ""),
        ValueSource::Weights(bytes) => ("weights", 0.0, 0.0, bytes, "", ""),
        ValueSource::Synthetic(h, r) => ("synthetic", *h, *r, &[], "", ""),
        ValueSource::Files {
            value_json,
            value_bin,
            gaits_json,
        } => ("files", 0.0, 0.0, value_bin, value_json, gaits_json),
    };
    let msg = js_sys::Array::new();
    msg.push(&"model".into());
    msg.push(&kind.into());
    msg.push(&horizon.into());
    msg.push(&rate.into());
    msg.push(&js_sys::Uint8Array::from(weights));
    msg.push(&value_json.into());
    msg.push(&gaits_json.into());
    msg
}

fn spec_numbers(spec: &SliceSpec) -> [f64; 8] {
    [
        spec.beta,
        spec.velocities[0],
        spec.velocities[1],
        spec.t,
        spec.q1.0,
        spec.q1.1,
        spec.q2.0,
        spec.q2.1,
    ]
}

fn job_message(id: u32, job: &SliceJob) -> js_sys::Array {
    let msg = js_sys::Array::new();
    msg.push(&"job".into());
    msg.push(&f64::from(id).into());
    msg.push(&(job.n as f64).into());
    msg.push(&(job.start as f64).into());
    msg.push(&(job.count as f64).into());
    msg.push(&js_sys::Float64Array::from(&spec_numbers(&job.spec)[..]));
    msg
}

thread_local! {
    /// The worker's model.
    static MODEL: RefCell<Option<SharedValue>> = const { RefCell::new(None) };
}

/// The worker's entry point: listens for models and jobs, then says it is ready. Does
/// nothing outside a dedicated worker.
pub fn worker_main() {
    let Ok(scope) = js_sys::global().dyn_into::<web_sys::DedicatedWorkerGlobalScope>() else {
        return;
    };
    let s = scope.clone();
    let on_message =
        Closure::<dyn FnMut(web_sys::MessageEvent)>::new(move |e: web_sys::MessageEvent| {
            if let Some(reply) = worker_handle(&e.data()) {
                let _ = s.post_message(&reply);
            }
        });
    scope.set_onmessage(Some(on_message.as_ref().unchecked_ref()));
    // The worker's one listener lives as long as the worker.
    on_message.forget();
    let _ = scope.post_message(&js_sys::Array::of1(&"ready".into()));
}

/// The model a "model" message names ([`model_message`]'s slots).
struct ModelMessage {
    kind: String,
    /// The synthetic value's horizon and rate.
    horizon: f64,
    rate: f64,
    /// `value.bin` bytes (`weights`, `files`).
    weights: Vec<u8>,
    /// A bundle's `value.json` and `gaits.json` (`files`).
    value_json: String,
    gaits_json: String,
}

impl ModelMessage {
    fn read(msg: &js_sys::Array) -> Self {
        let text = |i| msg.get(i).as_string().unwrap_or_default();
        Self {
            kind: text(1),
            horizon: msg.get(2).as_f64().unwrap_or(0.0),
            rate: msg.get(3).as_f64().unwrap_or(0.0),
            weights: msg
                .get(4)
                .dyn_into::<js_sys::Uint8Array>()
                .map(|a| a.to_vec())
                .unwrap_or_default(),
            value_json: text(5),
            gaits_json: text(6),
        }
    }
}

/// The model `m` names.
fn build_model(m: &ModelMessage) -> Result<SharedValue, String> {
    use crate::reach::learned::{EMBEDDED_VALUE_JSON, LearnedValue};
    match m.kind.as_str() {
        "embedded" => Ok(std::sync::Arc::new(
            LearnedValue::embedded().map_err(|e| e.to_string())?,
        )),
        "weights" => Ok(std::sync::Arc::new(
            LearnedValue::from_bytes(EMBEDDED_VALUE_JSON, &m.weights).map_err(|e| e.to_string())?,
        )),
        "synthetic" => {
            let lib = crate::gait::Library::embedded().map_err(|e| e.to_string())?;
            Ok(std::sync::Arc::new(super::SyntheticValue::new(
                lib, m.horizon, m.rate,
            )))
        }
        "files" => {
            let lib = crate::gait::Library::from_json(&m.gaits_json).map_err(|e| e.to_string())?;
            Ok(std::sync::Arc::new(
                LearnedValue::from_bytes_with_library(&m.value_json, &m.weights, lib)
                    .map_err(|e| e.to_string())?,
            ))
        }
        other => Err(format!("unknown model kind {other:?}")),
    }
}

/// One message in the worker; the reply, if any.
fn worker_handle(data: &JsValue) -> Option<JsValue> {
    let msg = data.clone().dyn_into::<js_sys::Array>().ok()?;
    match msg.get(0).as_string().as_deref() {
        Some("model") => {
            let t0 = js_sys::Date::now();
            match build_model(&ModelMessage::read(&msg)) {
                Ok(model) => {
                    MODEL.with(|m| *m.borrow_mut() = Some(model));
                    let reply =
                        js_sys::Array::of2(&"model".into(), &(js_sys::Date::now() - t0).into());
                    Some(reply.into())
                }
                Err(e) => {
                    MODEL.with(|m| *m.borrow_mut() = None);
                    let reply = js_sys::Array::of2(&"error".into(), &e.into());
                    Some(reply.into())
                }
            }
        }
        Some("job") => {
            let id = msg.get(1).as_f64()?;
            // Every job is answered, an impossible one with no values (the page then takes
            // nothing from it and goes on), so the page never waits for a lost answer.
            let empty = || {
                Some(
                    js_sys::Array::of2(&id.into(), &js_sys::Float64Array::new_with_length(0))
                        .into(),
                )
            };
            let (Some(n), Some(start), Some(count)) = (
                msg.get(2).as_f64(),
                msg.get(3).as_f64(),
                msg.get(4).as_f64(),
            ) else {
                return empty();
            };
            let (n, start, count) = (n as usize, start as usize, count as usize);
            let p = msg
                .get(5)
                .dyn_into::<js_sys::Float64Array>()
                .map(|a| a.to_vec())
                .unwrap_or_default();
            if p.len() != 8 || n == 0 || start + count > n * n {
                return empty();
            }
            let spec = SliceSpec {
                beta: p[0],
                velocities: [p[1], p[2]],
                t: p[3],
                q1: (p[4], p[5]),
                q2: (p[6], p[7]),
                delta: 0.0,
                model_generation: 0,
            };
            let Some(model) = MODEL.with(|m| m.borrow().clone()) else {
                return empty();
            };
            let t0 = js_sys::Date::now();
            let mut values = model.values(&slice_queries(&spec, n, start, count));
            values.resize(count, f64::NAN);
            let reply = js_sys::Array::of3(
                &id.into(),
                &js_sys::Float64Array::from(&values[..]),
                &(js_sys::Date::now() - t0).into(),
            );
            Some(reply.into())
        }
        _ => None,
    }
}
