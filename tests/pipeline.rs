//! `gaitreach pipeline` and walker bundles from the outside: the paper walker's file
//! reproduces the shipped gait library bit for bit, the pipeline resumes instead of
//! redoing, every command takes the bundle, and mismatched or bad files are refused with a
//! message that names them (exit status 2, nothing written).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::path::Path;
use std::process::{Command, Output};

fn gaitreach(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gaitreach"))
        .args(args)
        .output()
        .expect("runs")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The reduced (`--profile quick`) pipeline on the paper's walker file: every stage runs,
/// the gait library equals the shipped one in everything but its provenance, the bundle
/// serves the other commands, and a rerun finds every stage done.
#[test]
fn the_paper_walker_pipeline_reproduces_the_shipped_library_and_resumes() {
    let dir = common::fresh_tmp("pipeline-paper");
    let walker = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/walkers/paper.toml");
    let d = dir.to_str().unwrap();
    let out = gaitreach(&[
        "pipeline",
        "--walker",
        walker,
        "--out",
        d,
        "--profile",
        "quick",
    ]);
    assert!(out.status.success(), "{}", text(&out));

    let shipped: serde_json::Value = serde_json::from_str(gaitreach::gait::EMBEDDED_GAITS).unwrap();
    let made = json(&dir.join("gaits.json"));
    for key in ["schema", "params", "sim", "gains", "test_domain", "gaits"] {
        assert_eq!(made[key], shipped[key], "gaits.json differs in {key}");
    }
    assert_eq!(
        made["generator"]["walker_sha256"],
        shipped["generator"]["walker_sha256"]
    );
    // The walker file is the embedded one, byte for byte.
    assert_eq!(
        std::fs::read_to_string(dir.join("walker.toml")).unwrap(),
        gaitreach::walker::spec::EMBEDDED_WALKER
    );
    // A complete bundle: it loads as one, and the report exists.
    let b = gaitreach::bundle::Bundle::from_dir(&dir).unwrap();
    assert!(b.is_complete());
    // The contract docs/walkers.md states for a pipeline's value and calibration, on the
    // reduced run: every gait certified, and each gait's own fixed point inside its
    // certified set, V(T, x*; β) ≤ δ(β).
    let (lib, value, calibration) = (
        b.library.as_ref().unwrap(),
        b.value.as_ref().unwrap(),
        b.calibration.as_ref().unwrap(),
    );
    assert_eq!(calibration.levels.len(), lib.betas().len());
    for level in &calibration.levels {
        assert!(level.certified, "β = {} not certified", level.beta);
        let g = lib.gait(level.beta).unwrap();
        let x: [f64; 4] = g.fixed_point.into();
        let v = value.checked_value(0.5, &x, level.beta).unwrap();
        assert!(
            v <= level.delta,
            "β = {}: V(T) = {v} at the fixed point, above δ = {}",
            level.beta,
            level.delta
        );
    }
    assert!(dir.join("report/report.md").exists());
    assert!(dir.join("report/limit_success.json").exists());

    // Every stage is done: the rerun runs nothing.
    let again = gaitreach(&[
        "pipeline",
        "--walker",
        walker,
        "--out",
        d,
        "--profile",
        "quick",
    ]);
    let t = text(&again);
    assert!(again.status.success(), "{t}");
    assert_eq!(t.matches(": done").count(), 9, "{t}");
    assert!(!t.contains("(1/"), "a step ran again: {t}");

    // The bundle serves the other commands.
    let q = gaitreach(&[
        "brt",
        "--walker",
        d,
        "--beta",
        "0.13",
        "--x0",
        "0.13,-0.26,-0.67,0.29",
        "--json",
    ]);
    assert!(q.status.success(), "{}", text(&q));

    // Another profile on the same folder is refused, not mixed in.
    let other = gaitreach(&[
        "pipeline",
        "--walker",
        walker,
        "--out",
        d,
        "--profile",
        "full",
    ]);
    assert_eq!(other.status.code(), Some(2), "{}", text(&other));
    assert!(text(&other).contains("--profile"), "{}", text(&other));
}

/// Files of another walker, or a calibration of another value, are refused naming both
/// files; a bundle folder without its walker file says what it needs.
#[test]
fn mismatched_bundle_files_are_refused() {
    let dir = common::fresh_tmp("bundle-mismatch");
    std::fs::create_dir_all(&dir).unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
    for f in [
        "walker.toml",
        "gaits.json",
        "value.json",
        "value.bin",
        "calibration.json",
    ] {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    let d = dir.to_str().unwrap();
    let query = [
        "brt",
        "--walker",
        d,
        "--beta",
        "0.13",
        "--x0",
        "0.13,-0.26,-0.67,0.29",
    ];
    let ok = gaitreach(&query);
    assert!(
        ok.status.success(),
        "the copied paper bundle loads: {}",
        text(&ok)
    );

    // The short-legs walker file over the paper's gaits, value and calibration.
    let short = src.join("walkers/short-legs/walker.toml");
    std::fs::copy(&short, dir.join("walker.toml")).unwrap();
    let bad = gaitreach(&query);
    let t = text(&bad);
    assert_eq!(bad.status.code(), Some(2), "{t}");
    assert!(
        t.contains("gaits.json was made for another walker") && t.contains("walker.toml"),
        "{t}"
    );

    // The paper walker again, with a calibration that records another value.
    std::fs::copy(src.join("walker.toml"), dir.join("walker.toml")).unwrap();
    let mut c = json(&src.join("calibration.json"));
    c["generator"]["value_sha256"] = serde_json::json!("0".repeat(64));
    std::fs::write(dir.join("calibration.json"), c.to_string()).unwrap();
    let bad = gaitreach(&query);
    let t = text(&bad);
    assert_eq!(bad.status.code(), Some(2), "{t}");
    assert!(
        t.contains("calibration of another value") && t.contains("value.bin"),
        "{t}"
    );

    // An explicit --value of another walker, against the embedded walker.
    let other_value = src.join("walkers/short-legs/value.json");
    let bad = gaitreach(&[
        "brt",
        "--value",
        other_value.to_str().unwrap(),
        "--beta",
        "0.13",
        "--x0",
        "0.13,-0.26,-0.67,0.29",
    ]);
    let t = text(&bad);
    assert_eq!(bad.status.code(), Some(2), "{t}");
    assert!(t.contains("trained for another walker"), "{t}");

    let empty = common::fresh_tmp("bundle-empty");
    std::fs::create_dir_all(&empty).unwrap();
    let bad = gaitreach(&[
        "brt",
        "--walker",
        empty.to_str().unwrap(),
        "--beta",
        "0.13",
        "--x0",
        "0,0,0,0",
    ]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(text(&bad).contains("walker.toml"), "{}", text(&bad));
}

/// A broken walker file stops the pipeline before anything is written, naming the field.
#[test]
fn a_bad_walker_file_is_refused_before_any_work() {
    let dir = common::fresh_tmp("pipeline-bad");
    std::fs::create_dir_all(&dir).unwrap();
    let cases = [
        (
            "hip_mass_kg = 1.0",
            "hip_mass_kg = -2.0",
            "body.hip_mass_kg",
        ),
        (
            "torque_limit_nm = 4.0",
            "torque_limit_nm = 0",
            "body.torque_limit_nm",
        ),
        (
            "hip_min_height_m = 0.5",
            "hip_min_height_m = 0.999",
            "no stable gait",
        ),
        ("count = 21", "count = 0", "gaits.count"),
    ];
    for (k, (from, to, says)) in cases.iter().enumerate() {
        let file = dir.join(format!("bad{k}.toml"));
        let good = gaitreach::walker::spec::EMBEDDED_WALKER;
        std::fs::write(&file, good.replacen(from, to, 1)).unwrap();
        let out_dir = dir.join(format!("out{k}"));
        let o = gaitreach(&[
            "pipeline",
            "--walker",
            file.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{to}: {t}");
        assert!(t.contains(says), "{to}: {t}");
        assert!(
            !out_dir.exists(),
            "{to}: the pipeline wrote {}",
            out_dir.display()
        );
    }
}
