//! The CLI contract: JSON keys, exit status 2 with a message on bad input.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;

fn gaitreach(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_gaitreach"))
        .args(args)
        .output()
        .expect("runs")
}

#[test]
fn simulate_json_has_the_documented_keys() {
    let out = gaitreach(&[
        "simulate",
        "--controller",
        "io",
        "--beta",
        "0.13",
        "--duration",
        "1.5",
        "--push",
        "0.3:0.2,-0.5",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    for key in [
        "final",
        "time",
        "impacts",
        "fell",
        "fall_reason",
        "trajectory",
    ] {
        assert!(v.get(key).is_some(), "missing key {key}");
    }
    assert_eq!(v["final"].as_array().unwrap().len(), 4);
    let impacts = v["impacts"].as_array().unwrap();
    assert!(!impacts.is_empty());
    for key in ["t", "pre", "post"] {
        assert!(impacts[0].get(key).is_some(), "impact lacks {key}");
    }
    // One state per 1 ms hold.
    let n = v["trajectory"].as_array().unwrap().len();
    assert!((1499..=1501).contains(&n), "{n} samples");
}

#[test]
fn no_torque_falls_and_says_why() {
    let out = gaitreach(&[
        "simulate",
        "--controller",
        "none",
        "--x0",
        "0.3,-0.6,0.5,0",
        "--duration",
        "3",
        "--json",
    ]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["fell"], true);
    assert!(v["fall_reason"].is_string());
}

#[test]
fn bad_input_is_a_message_and_exit_2() {
    for args in [
        vec!["simulate", "--beta", "0.3"],
        vec!["simulate", "--x0", "1,2,3"],
        vec!["simulate", "--x0", "a,b,c,d"],
        vec!["simulate", "--duration", "-1"],
        vec!["simulate", "--push", "nonsense"],
        vec!["simulate", "--gaits", "/nonexistent/gaits.json"],
        vec!["gaits", "--count", "1"],
    ] {
        let out = gaitreach(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.trim().is_empty(), "{args:?}: no message");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

#[test]
fn brt_refuses_a_state_outside_the_value_domain() {
    for x0 in ["1e300,0,0,0", "0,0,0,9", "-0.6,0,0,0"] {
        let out = gaitreach(&["brt", "--beta", "0.13", "--x0", x0]);
        assert_eq!(out.status.code(), Some(2), "{x0}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("outside the value function's domain"),
            "{x0}: {err}"
        );
        assert!(
            !String::from_utf8_lossy(&out.stdout).contains("NaN"),
            "{x0}"
        );
    }
    let out = gaitreach(&["brt", "--beta", "0.13", "--x0", "0.1,-0.2,0,0", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["value_horizon"].as_f64().is_some_and(f64::is_finite));
}

#[test]
fn train_refuses_unknown_and_missing_backends_with_exit_2() {
    let mut cases = vec![
        (vec!["--backend", "tpu"], "unknown backend"),
        (vec!["--backend", "cuda"], "cuda"),
    ];
    if !cfg!(feature = "wgpu") {
        cases.push((vec!["--backend", "wgpu"], "--features wgpu"));
    }
    if !cfg!(feature = "ndarray") {
        cases.push((vec!["--backend", "ndarray"], "--features ndarray"));
    }
    for (extra, says) in cases {
        let out_dir = std::env::temp_dir().join(format!(
            "gaitreach-cli-backend-{}-{}",
            extra[1],
            std::process::id()
        ));
        let out_arg = out_dir.display().to_string();
        let mut args = vec![
            "train",
            "--config",
            "configs/tiny.toml",
            "--out",
            &out_arg,
            "--quiet",
        ];
        args.extend(extra.iter().copied());
        let out = gaitreach(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(!out_dir.exists(), "{args:?} left a run directory behind");
    }
}

/// `calibrate` into an existing file keeps its levels consistent: one gait with another
/// guarantee, or a fresh check against another value or law, is refused before any
/// rollout, and the file is left as it was.
#[test]
fn calibrate_refuses_to_mix_guarantees_or_values() {
    let dir = std::env::temp_dir().join(format!("gaitreach-cli-cal-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let shipped = include_str!("../assets/calibration.json");
    let same = dir.join("calibration.json");
    std::fs::write(&same, shipped).unwrap();
    let mut other: serde_json::Value = serde_json::from_str(shipped).unwrap();
    other["generator"]["value"] = "another value".into();
    let foreign = dir.join("foreign.json");
    std::fs::write(&foreign, other.to_string()).unwrap();
    let k = serde_json::from_str::<serde_json::Value>(shipped).unwrap()["outliers"]
        .as_u64()
        .unwrap();
    let wrong_k = (k + 1).to_string();
    for (args, says) in [
        (
            vec![
                "calibrate",
                "--beta",
                "0.13",
                "--outliers",
                wrong_k.as_str(),
            ],
            "--outliers",
        ),
        (
            vec!["calibrate", "--all", "--verify-only", "--verify", "0"],
            "--verify N",
        ),
        (
            vec![
                "calibrate",
                "--all",
                "--verify-only",
                "--verify",
                "10",
                "--shooting",
                "0",
            ],
            "one-step rule",
        ),
        // An OSP search budget out of range is refused before anything runs.
        (
            vec!["calibrate", "--beta", "0.13", "--shooting-first", "20000"],
            "20000",
        ),
        // The flags reach the law the file must name: the shipped file certifies 512
        // plans without a plan, so checking it as a 2048-plan law is refused.
        (
            vec![
                "calibrate",
                "--all",
                "--verify-only",
                "--verify",
                "10",
                "--shooting-first",
                "2048",
            ],
            "2048 without a plan",
        ),
    ] {
        let mut args = args.clone();
        args.extend(["--out", same.to_str().unwrap()]);
        let out = gaitreach(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(says), "{args:?}: {err}");
    }
    let out = gaitreach(&[
        "calibrate",
        "--all",
        "--verify-only",
        "--verify",
        "10",
        "--out",
        foreign.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("another value"));
    assert_eq!(std::fs::read_to_string(&same).unwrap(), shipped);
    // A calibration of another OSP law than the one a command runs on its levels is used
    // (it is the user's file) with a warning; the shipped one under the default law, none.
    let mut law: serde_json::Value = serde_json::from_str(shipped).unwrap();
    law["generator"]["controller"] = "osp (another law)".into();
    let other_law = dir.join("other_law.json");
    std::fs::write(&other_law, law.to_string()).unwrap();
    for (file, warns) in [(&same, false), (&other_law, true)] {
        let out = gaitreach(&[
            "simulate",
            "--controller",
            "osp-switch",
            "--duration",
            "0.05",
            "--calibration",
            file.to_str().unwrap(),
            "--json",
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.contains("warning:"), warns, "{file:?}: {err}");
        if warns {
            assert!(err.contains("certifies osp (another law)"), "{err}");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A fresh calibration file records the run's own round limit, not the default's.
#[test]
fn a_fresh_calibration_records_its_rounds() {
    let dir = std::env::temp_dir().join(format!("gaitreach-cli-rounds-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out_path = dir.join("calibration.json");
    let out = gaitreach(&[
        "calibrate",
        "--beta",
        "0.13",
        "--samples",
        "4",
        "--rounds",
        "2",
        "--verify",
        "0",
        "--out",
        out_path.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out_path).unwrap()).unwrap();
    assert_eq!(v["max_rounds"], 2);
    assert_eq!(v["levels"].as_array().unwrap().len(), 1);
    assert!(v["levels"][0]["rounds"].as_array().unwrap().len() <= 2);
    std::fs::remove_dir_all(&dir).ok();
}

/// The paper suite's report on another walker is titled for it and leaves the paper's
/// figures (which are for the paper's walker) out; on the paper's walker it keeps them.
#[test]
fn another_walkers_report_leaves_the_papers_figures_out() {
    let dir = std::env::temp_dir().join(format!("gaitreach-report-{}", std::process::id()));
    let report = |walker: Option<&str>, out: &str| {
        let out = dir.join(out);
        let out_s = out.to_str().unwrap().to_string();
        let mut args = vec![
            "eval",
            "--subsample",
            "12",
            "--controllers",
            "io",
            "--no-experiments",
            "--sensitivity",
            "3",
            "--out",
            &out_s,
        ];
        if let Some(w) = walker {
            args.extend(["--walker", w]);
        }
        let run = gaitreach(&args);
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        std::fs::read_to_string(out.join("report.md")).unwrap()
    };
    let walker = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/walkers/short-legs");
    let other = report(Some(walker), "short-legs");
    assert!(
        other.starts_with("# Walker `short-legs`"),
        "{}",
        &other[..200]
    );
    assert!(other.contains("| success: io | — |"));
    assert!(!other.contains("25.7 %") && !other.contains("13.74 %"));
    let paper = report(None, "paper");
    assert!(paper.starts_with("# Paper reproduction"));
    assert!(paper.contains("13.74 %"));
    let _ = std::fs::remove_dir_all(&dir);
}
