//! The `gaitreach` binary: the visualizer (no subcommand) or a CLI subcommand (native);
//! the web entry point on wasm32.

#[cfg(not(target_arch = "wasm32"))]
mod cli;

#[cfg(not(target_arch = "wasm32"))]
fn main() -> std::process::ExitCode {
    use clap::Parser;
    let args = cli::Cli::parse();
    let Some(cmd) = args.command else {
        return run_app();
    };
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

/// Opens the desktop app on the embedded assets.
#[cfg(not(target_arch = "wasm32"))]
fn run_app() -> std::process::ExitCode {
    use gaitreach::app::{GaitreachApp, default_config};
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("gaitreach")
            .with_inner_size([1400.0, 900.0]),
        ..Default::default()
    };
    let result = eframe::run_native(
        "gaitreach",
        options,
        Box::new(|_cc| Ok(Box::new(GaitreachApp::new(default_config())))),
    );
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: cannot open the window: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

#[cfg(target_arch = "wasm32")]
fn main() {
    gaitreach::app::web::start(gaitreach::app::default_config());
}
