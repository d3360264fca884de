//! Records the commit the binary is built from, so that a report, a gait library or a
//! checkpoint names the code that made it rather than whatever checkout it was run in.
//!
//! `GAITREACH_BUILD_COMMIT` is the short hash of `HEAD`, with `-dirty` when the files that
//! go into the build (`src`, `assets`, the manifest, the lock file, this script) differ from
//! it, or `unknown` outside a git checkout.

use std::path::PathBuf;
use std::process::Command;

/// The inputs of the build whose changes make a build differ from its commit.
const INPUTS: [&str; 5] = ["src", "assets", "Cargo.toml", "Cargo.lock", "build.rs"];

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    for input in INPUTS {
        println!("cargo:rerun-if-changed={input}");
    }
    // A commit, a checkout or a staged change moves these (in a worktree, HEAD and the index
    // live in its own git directory, the branches in the common one).
    let dirs = [
        git(&["rev-parse", "--git-dir"]),
        git(&["rev-parse", "--git-common-dir"]),
    ];
    for dir in dirs.into_iter().flatten().map(PathBuf::from) {
        for file in ["HEAD", "index", "packed-refs", "refs/heads"] {
            let path = dir.join(file);
            if path.exists() {
                println!("cargo:rerun-if-changed={}", path.display());
            }
        }
    }
    let commit = match git(&["rev-parse", "--short=12", "HEAD"]).filter(|h| !h.is_empty()) {
        None => "unknown".to_string(),
        Some(hash) => {
            let mut status = vec!["status", "--porcelain", "--untracked-files=no", "--"];
            status.extend(INPUTS);
            match git(&status) {
                Some(s) if s.is_empty() => hash,
                _ => format!("{hash}-dirty"),
            }
        }
    };
    println!("cargo:rustc-env=GAITREACH_BUILD_COMMIT={commit}");
}
