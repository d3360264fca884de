//! The command line (native only): one file per subcommand; `main.rs` only dispatches.

mod audit;
mod bounds;
mod brt;
mod brt_downsample;
mod calibrate;
mod compare;
mod coverage;
mod eval;
mod export;
mod gaits;
mod grid;
mod parse;
mod pipeline;
mod simulate;
mod train;
mod value;
mod walker;

use clap::{Parser, Subcommand};

/// gaitreach: certify and steer a compass-gait walker with learned reachability.
#[derive(Parser, Debug)]
#[command(name = "gaitreach", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Without a subcommand: open the app on this walker bundle (a folder made by
    /// `gaitreach pipeline`) instead of the embedded paper walker.
    #[arg(long, value_name = "DIR")]
    pub walker: Option<std::path::PathBuf>,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Regenerate the gait library by trajectory optimisation.
    Gaits(gaits::Args),
    /// Simulate the walker in closed loop.
    Simulate(simulate::Args),
    /// Run an evaluation suite (the paper's success table, hit maps, experiments).
    Eval(eval::Args),
    /// Reference BRT of one gait on a 4-D grid (semi-Lagrangian, exact characteristics).
    Grid(grid::Args),
    /// Score a value function against a grid file (IoU, false inside/outside, pictures).
    Compare(compare::Args),
    /// Downsample a grid file (every k-th node per axis).
    BrtDownsample(brt_downsample::Args),
    /// Calibrate the learned BRT per gait (scenario-based verification of OSP rollouts).
    Calibrate(calibrate::Args),
    /// Train the learned value function V(t, x; β) (resumable).
    Train(train::Args),
    /// Export a finished training run as the shipped value asset.
    Export(export::Args),
    /// Query the value function: V, time-to-reach, BRT membership.
    Brt(brt::Args),
    /// Trajectory witnesses against a value function: certain under-estimates, unconfirmed
    /// insides, and (--success) a lower bound on what any controller can reach.
    Audit(audit::Args),
    /// Replay reach-audit witnesses into a bounds file for the trainer's witness hinge.
    Bounds(bounds::Args),
    /// Per gait, the share of the raw learned BRT's test-grid states the calibrated set keeps.
    Coverage(coverage::Args),
    /// From a walker file to a certified, evaluated walker bundle (resumable): gaits, grid
    /// teachers, training, export, calibration, audits and the paper suite's report.
    Pipeline(pipeline::Args),
}

/// An error meant for the user: printed as it is, exit status 2.
#[derive(Debug)]
pub struct UsageError(pub String);

impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

pub fn usage(msg: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(UsageError(msg.into()))
}

/// Runs a subcommand.
pub fn run(cmd: Command) -> anyhow::Result<()> {
    match cmd {
        Command::Gaits(a) => gaits::run(a),
        Command::Simulate(a) => simulate::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Grid(a) => grid::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Bounds(a) => bounds::run(a),
        Command::BrtDownsample(a) => brt_downsample::run(a),
        Command::Calibrate(a) => calibrate::run(a),
        Command::Train(a) => train::run(a),
        Command::Export(a) => export::run(a),
        Command::Brt(a) => brt::run(a),
        Command::Audit(a) => audit::run(a),
        Command::Coverage(a) => coverage::run(a),
        Command::Pipeline(a) => pipeline::run(a),
    }
}

/// The commit this binary was built from (short), with `-dirty` when its sources differed
/// from it, or "unknown" when it was built outside a git checkout (see `build.rs`). It names
/// the code that made a report, not the checkout the binary runs in.
pub fn git_commit() -> String {
    env!("GAITREACH_BUILD_COMMIT").to_string()
}

/// Writes `text` to `path`, creating its folder; errors name the path.
pub fn write_file(path: &std::path::Path, text: &str) -> anyhow::Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| usage(format!("cannot create {}: {e}", dir.display())))?;
    }
    std::fs::write(path, text).map_err(|e| usage(format!("cannot write {}: {e}", path.display())))
}

/// The command as typed, for the files it writes; an absolute path inside the current
/// directory is written relative to it (no machine paths in committed reports).
pub fn command_line() -> String {
    let cwd = std::env::current_dir().ok();
    let relative = |a: String| {
        let p = std::path::Path::new(&a);
        match cwd.as_deref().and_then(|c| p.strip_prefix(c).ok()) {
            Some(rel) if p.is_absolute() && !rel.as_os_str().is_empty() => {
                rel.display().to_string()
            }
            _ => a,
        }
    };
    let mut v = vec!["gaitreach".to_string()];
    v.extend(std::env::args().skip(1).map(relative));
    v.join(" ")
}

#[cfg(test)]
mod tests {
    use super::git_commit;

    /// The compiled-in commit is twelve hex digits (with `-dirty` for changed sources), or
    /// `unknown`; built in a checkout, it is that checkout's `HEAD` (the build script
    /// reruns when `HEAD` or a branch moves).
    #[test]
    fn the_build_commit_is_the_checkouts_head() {
        let commit = git_commit();
        if commit == "unknown" {
            return;
        }
        let hash = commit.strip_suffix("-dirty").unwrap_or(&commit);
        assert_eq!(hash.len(), 12, "{commit}");
        assert!(hash.chars().all(|c| c.is_ascii_hexdigit()), "{commit}");
        let head = std::process::Command::new("git")
            .args(["rev-parse", "HEAD"])
            .output()
            .unwrap();
        if head.status.success() {
            let head = String::from_utf8_lossy(&head.stdout);
            assert!(
                head.starts_with(hash),
                "built from {commit}, HEAD is {head}"
            );
        }
    }
}
