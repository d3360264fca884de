//! The `gaitreach` binary: the visualizer (no subcommand) or a CLI subcommand (native);
//! the web entry point on wasm32. Without the `app` feature only the subcommands exist.

#[cfg(not(target_arch = "wasm32"))]
mod cli;

#[cfg(not(target_arch = "wasm32"))]
fn main() -> std::process::ExitCode {
    use clap::Parser;
    let args = cli::Cli::parse();
    let Some(cmd) = args.command else {
        return run_app(args.walker.as_deref());
    };
    if args.walker.is_some() {
        eprintln!(
            "error: give --walker after the subcommand (`gaitreach SUBCOMMAND --walker DIR`); before it, it opens the app"
        );
        return std::process::ExitCode::from(2);
    }
    match cli::run(cmd) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            if e.downcast_ref::<cli::UsageError>().is_some() {
                eprintln!("error: {e}");
                std::process::ExitCode::from(2)
            } else {
                eprintln!("error: {e:#}");
                std::process::ExitCode::FAILURE
            }
        }
    }
}

/// Without the `app` feature there is no visualizer to open.
#[cfg(all(not(target_arch = "wasm32"), not(feature = "app")))]
fn run_app(_walker: Option<&std::path::Path>) -> std::process::ExitCode {
    eprintln!(
        "error: this gaitreach was built without the app (feature `app`); run a subcommand (see --help), or rebuild with default features for the visualizer"
    );
    std::process::ExitCode::from(2)
}

/// Opens the desktop app on the embedded assets, or on the walker bundle in `walker`.
#[cfg(all(not(target_arch = "wasm32"), feature = "app"))]
fn run_app(walker: Option<&std::path::Path>) -> std::process::ExitCode {
    use gaitreach::app::{GaitreachApp, default_config};
    let config = match walker {
        None => default_config(),
        Some(dir) => {
            let checked = gaitreach::bundle::BundleFiles::read_dir(dir)
                .map_err(|e| e.to_string())
                .and_then(gaitreach::app::walkers::check_for_app)
                .and_then(|b| gaitreach::app::wiring::bundle_config(b, None));
            match checked {
                Ok(c) => c,
                Err(e) => {
                    eprintln!("error: --walker {}: {e}", dir.display());
                    return std::process::ExitCode::from(2);
                }
            }
        }
    };
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("gaitreach")
            .with_inner_size([1400.0, 900.0]),
        ..Default::default()
    };
    let result = eframe::run_native(
        "gaitreach",
        options,
        Box::new(|_cc| Ok(Box::new(GaitreachApp::new(config)))),
    );
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: cannot open the window: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

#[cfg(all(target_arch = "wasm32", feature = "app"))]
fn main() {
    // In the page's slice worker (the same module, no window) the app does not start:
    // the worker calls `slice_worker_main` instead.
    if web_sys::window().is_some() {
        gaitreach::app::web::start(gaitreach::app::default_config());
    }
}

/// The entry point of the page's BRT slice worker (`gaitreach::app::slice_worker`).
#[cfg(all(target_arch = "wasm32", feature = "app"))]
#[wasm_bindgen::prelude::wasm_bindgen]
pub fn slice_worker_main() {
    gaitreach::app::slice_worker::worker_main();
}

/// The web page is the app; without it the wasm32 binary does nothing (the library is
/// what a wasm32 build without `app` is for).
#[cfg(all(target_arch = "wasm32", not(feature = "app")))]
fn main() {}

/// Browser measurement of the OSP control-step latency on the embedded model (the same
/// probe as `cargo bench --bench osp`), called by the end-to-end test as
/// `window.wasmBindings.osp_latency(n)`; returns JSON `{decisions, optimised, median_ms,
/// p95_ms}` or `{error}`.
#[cfg(all(target_arch = "wasm32", feature = "app"))]
#[wasm_bindgen::prelude::wasm_bindgen]
pub fn osp_latency(n: u32) -> String {
    use gaitreach::control::{Osp, OspConfig, SharedValue, osp::latency_probe};
    use gaitreach::gait::Library;
    use gaitreach::reach::TargetFamily;
    use gaitreach::reach::learned::LearnedValue;
    use std::sync::Arc;
    let run = || -> Result<String, String> {
        let lib = Library::embedded().map_err(|e| e.to_string())?;
        let vf: SharedValue = Arc::new(LearnedValue::embedded().map_err(|e| e.to_string())?);
        let targets = Arc::new(TargetFamily::new(lib));
        let mut osp = Osp::new(vf, targets, gaitreach::paper::BETA, OspConfig::default())
            .map_err(|e| e.to_string())?;
        let perf = web_sys::window()
            .and_then(|w| w.performance())
            .ok_or("no window.performance")?;
        let st = latency_probe(&mut osp, n as usize, || perf.now());
        serde_json::to_string(&st).map_err(|e| e.to_string())
    };
    run().unwrap_or_else(|e| serde_json::json!({ "error": e }).to_string())
}

/// The app's frame profile since the page started or since `reset_profile()`: JSON
/// `{frames, cpu_ms, sim_ms, slice_ms, plots_ms, view_ms, show_ms, ui_ms, egui_ms}`, each
/// part `[median, p95]` in ms (`null` before the app runs). The end-to-end test's
/// `window.wasmBindings.frame_profile()`.
#[cfg(all(target_arch = "wasm32", feature = "app"))]
#[wasm_bindgen::prelude::wasm_bindgen]
pub fn frame_profile() -> String {
    gaitreach::app::web::frame_profile_json()
}

/// The app's frame profile frame by frame: JSON `{cpu_ms: [...], sim_ms: [...], …}`, each
/// part's recorded frames in order (ms); `window.wasmBindings.frame_series()`.
#[cfg(all(target_arch = "wasm32", feature = "app"))]
#[wasm_bindgen::prelude::wasm_bindgen]
pub fn frame_series() -> String {
    gaitreach::app::web::frame_series_json()
}

/// Asks the page for its status line: the next frame writes `#status` (JSON: the state,
/// pushes, gaits, layout, slice; `window.wasmBindings.request_status()`).
#[cfg(all(target_arch = "wasm32", feature = "app"))]
#[wasm_bindgen::prelude::wasm_bindgen]
pub fn request_status() {
    gaitreach::app::web::request_status();
}

/// Starts a frame-profile window (`window.wasmBindings.reset_profile()`): the frames
/// recorded so far are forgotten.
#[cfg(all(target_arch = "wasm32", feature = "app"))]
#[wasm_bindgen::prelude::wasm_bindgen]
pub fn reset_profile() {
    gaitreach::app::web::reset_profile();
}

/// The embedded value function at the fixed probe queries
/// ([`gaitreach::reach::learned::probe_queries`]), each f64's bits in hex: the end-to-end
/// test compares them with `tests/data/value_probe.json`, which `cargo test` checks
/// natively, so the page's kernel (SIMD128) is held to the native bits. Returns a JSON
/// array, or `{error}`.
#[cfg(all(target_arch = "wasm32", feature = "app"))]
#[wasm_bindgen::prelude::wasm_bindgen]
pub fn value_probe() -> String {
    use gaitreach::gait::Library;
    use gaitreach::reach::learned::{LearnedValue, probe_bits};
    let run = || -> Result<String, String> {
        let lib = Library::embedded().map_err(|e| e.to_string())?;
        let v = LearnedValue::embedded().map_err(|e| e.to_string())?;
        serde_json::to_string(&probe_bits(&v, &lib)).map_err(|e| e.to_string())
    };
    run().unwrap_or_else(|e| serde_json::json!({ "error": e }).to_string())
}

/// Browser measurement of OSP's closed-loop cost (the shooting law as the app runs it,
/// [`OspConfig::interactive`](gaitreach::control::OspConfig::interactive)) from the
/// first `n` test-grid states inside BRT(0.13), the same probe as `cargo bench --bench osp`;
/// called by the end-to-end test as `window.wasmBindings.shooting_latency(n)`; returns JSON
/// `{states, calls, mean_ms, p99_ms, max_ms}` or `{error}`.
#[cfg(all(target_arch = "wasm32", feature = "app"))]
#[wasm_bindgen::prelude::wasm_bindgen]
pub fn shooting_latency(n: u32) -> String {
    use gaitreach::control::osp::closed_loop_probe;
    use gaitreach::control::{Osp, OspConfig, SharedValue};
    use gaitreach::eval::{Grid, GridSpec};
    use gaitreach::gait::Library;
    use gaitreach::reach::TargetFamily;
    use gaitreach::reach::learned::LearnedValue;
    use std::sync::Arc;
    let run = || -> Result<String, String> {
        let lib = Library::embedded().map_err(|e| e.to_string())?;
        let vf: SharedValue = Arc::new(LearnedValue::embedded().map_err(|e| e.to_string())?);
        let states = Grid::new(GridSpec::paper(), &lib.params()).inside(
            vf.as_ref(),
            gaitreach::paper::BETA,
            n as usize,
        );
        let targets = Arc::new(TargetFamily::new(lib));
        let perf = web_sys::window()
            .and_then(|w| w.performance())
            .ok_or("no window.performance")?;
        let make = || {
            Osp::new(
                vf.clone(),
                targets.clone(),
                gaitreach::paper::BETA,
                OspConfig::interactive(),
            )
            .ok()
        };
        let st = closed_loop_probe(make, &states, vf.horizon(), || perf.now());
        serde_json::to_string(&st).map_err(|e| e.to_string())
    };
    run().unwrap_or_else(|e| serde_json::json!({ "error": e }).to_string())
}

/// Switches the page to a shipped walker bundle by name, as its picker would
/// (`window.wasmBindings.select_walker("short-legs")`; the status line's `walker` and
/// `beta_range` then follow).
#[cfg(all(target_arch = "wasm32", feature = "app"))]
#[wasm_bindgen::prelude::wasm_bindgen]
pub fn select_walker(name: String) {
    gaitreach::app::web::request_walker(name);
}
