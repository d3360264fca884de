//! The `gaitreach` binary: the visualizer (no subcommand) or a CLI subcommand (native);
//! the web entry point on wasm32.

#[cfg(not(target_arch = "wasm32"))]
mod cli;

#[cfg(not(target_arch = "wasm32"))]
fn main() -> std::process::ExitCode {
    use clap::Parser;
    let args = cli::Cli::parse();
    let Some(cmd) = args.command else {
        eprintln!("the visualizer is not built yet; see `gaitreach --help`");
        return std::process::ExitCode::from(2);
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

#[cfg(target_arch = "wasm32")]
fn main() {}
