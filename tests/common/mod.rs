//! Helpers shared by the integration tests (`mod common;` in each file that needs them).

#![allow(dead_code)]

use std::path::PathBuf;

/// A path under the system temp directory unique to this test process, removed first.
pub fn fresh_tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gaitreach-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}
