//! Fine-tuning (`init`) and the witness hinge on the tiny config: a run started from an
//! exported value with a vanishing step size exports the same value; the hinge pulls
//! `V(t, x)` down to a bound where it is too high; an init of another shape is refused.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use gaitreach::gait::Library;
use gaitreach::reach::ValueFunction;
use gaitreach::reach::learned::LearnedValue;
use gaitreach::reach::learned::train::{
    BOUNDS_SCHEMA, BoundTrace, BoundsFile, TrainConfig, TrainError, Trainer, export_run,
};

const TINY: &str = include_str!("../configs/tiny.toml");

fn tmp(name: &str) -> PathBuf {
    common::fresh_tmp(&format!("ft-{name}"))
}

/// Trains `text` into `run` and exports it to `to`.
fn train_export(text: &str, run: &Path, to: &Path) -> LearnedValue {
    let lib = Library::embedded().unwrap();
    let cfg = TrainConfig::from_toml(text).unwrap();
    let mut tr = Trainer::new(cfg, text, run, lib).unwrap();
    tr.run(&AtomicBool::new(false), &mut |_| {}).unwrap();
    export_run(
        run,
        to,
        &Library::embedded().unwrap(),
        0.13,
        "test",
        "fine-tune test",
    )
    .unwrap();
    LearnedValue::from_path(&to.join("value.json")).unwrap()
}

fn with(base: &str, extra: &str, lr: &str, iterations: u64) -> String {
    let mut s: String = base
        .lines()
        .filter(|l| {
            !["lr =", "iterations =", "seed ="]
                .iter()
                .any(|k| l.starts_with(k))
        })
        .map(|l| format!("{l}\n"))
        .collect();
    // Another seed than the init's run: a fresh network would answer differently.
    s.push_str(&format!(
        "seed = 99\nlr = {lr}\niterations = {iterations}\n{extra}"
    ));
    s
}

const X: [f64; 4] = [0.1, -0.2, -0.6, 0.3];
const QUERIES: [[f64; 4]; 3] = [X, [0.0, 0.05, -0.9, 0.8], [-0.12, 0.3, -0.3, -0.5]];

#[test]
fn init_continues_the_exported_value_and_the_hinge_pulls_it_down() {
    let (run0, to0) = (tmp("run0"), tmp("to0"));
    let v0 = train_export(TINY, &run0, &to0);
    let init = to0.join("value.json");
    let init_line = format!("init = {:?}\n", init.to_str().unwrap());

    // A vanishing step size: every sub-interval starts from (and stays at) the init.
    let (run1, to1) = (tmp("run1"), tmp("to1"));
    let same = with(TINY, &init_line, "1e-12", 3);
    let v1 = train_export(&same, &run1, &to1);
    for x in QUERIES {
        for t in [0.1, 0.3, 0.5] {
            let (a, b) = (v0.value(t, &x, 0.13), v1.value(t, &x, 0.13));
            assert!(
                (a - b).abs() < 1e-5,
                "V({t}, {x:?}): init {a}, fine-tuned {b}"
            );
        }
    }

    // The hinge: a bound 0.3 below the init's V at X for every t in [0, 0.5].
    let target = v0.value(0.5, &X, 0.13) - 0.3;
    let bounds = BoundsFile {
        schema: BOUNDS_SCHEMA,
        command: "test".into(),
        commit: "test".into(),
        sources: vec![],
        misses: vec![],
        traces: vec![BoundTrace {
            beta: 0.13,
            hold_s: 0.001,
            stride: 1,
            xs: vec![X],
            l: vec![target; 600],
        }],
    };
    let bounds_path = tmp("bounds").with_extension("json");
    std::fs::write(&bounds_path, serde_json::to_string(&bounds).unwrap()).unwrap();
    let extra = format!(
        "{init_line}witness_bounds = [{:?}]\nlambda_wit = 100.0\nwit_batch = 64\nlambda_anchor = 1.0\n",
        bounds_path.to_str().unwrap()
    );
    let (run2, to2) = (tmp("run2"), tmp("to2"));
    let v2 = train_export(&with(TINY, &extra, "3e-3", 60), &run2, &to2);
    let (before, after) = (v0.value(0.5, &X, 0.13), v2.value(0.5, &X, 0.13));
    assert!(
        after < before - 0.15,
        "V(T, X): {before} before, {after} after the hinge asked for ≤ {target}"
    );
    let log = std::fs::read_to_string(run2.join("losses.jsonl")).unwrap();
    assert!(log.contains("\"wit\"") && log.contains("\"anchor\""));

    // `keep_intervals`: the first sub-intervals stay the init's, bit for bit; only the
    // last trains (and the schedule counts its iterations alone).
    let keep = format!("{init_line}keep_intervals = 3\n");
    let (run4, to4) = (tmp("run4"), tmp("to4"));
    let text4 = with(TINY, &keep, "3e-3", 20);
    assert_eq!(
        TrainConfig::from_toml(&text4).unwrap().planned_iterations(),
        20
    );
    let v4 = train_export(&text4, &run4, &to4);
    for x in QUERIES {
        for t in [0.05, 0.2, 0.37] {
            let (a, b) = (v0.value(t, &x, 0.13), v4.value(t, &x, 0.13));
            assert_eq!(a.to_bits(), b.to_bits(), "V({t}, {x:?}): {a} vs {b}");
        }
    }
    let moved = QUERIES
        .iter()
        .any(|x| v0.value(0.5, x, 0.13) != v4.value(0.5, x, 0.13));
    assert!(moved, "the last sub-interval trained");
    for bad in [
        "keep_intervals = 4\n".to_string(),
        "keep_intervals = 1\n".to_string(),
    ] {
        let init = if bad.contains('4') {
            init_line.as_str()
        } else {
            ""
        };
        let text = with(TINY, &format!("{init}{bad}"), "1e-4", 3);
        assert!(TrainConfig::from_toml(&text).is_err(), "{bad} accepted");
    }

    // Another width than the init's: refused, with both architectures named.
    let wide = with(TINY, &init_line, "1e-4", 3).replace("width = 16", "width = 32");
    let lib = Library::embedded().unwrap();
    let err = Trainer::new(
        TrainConfig::from_toml(&wide).unwrap(),
        &wide,
        &tmp("run3"),
        lib,
    )
    .err()
    .expect("a width mismatch is refused");
    assert!(matches!(err, TrainError::InitMismatch { .. }), "{err}");

    for d in [run0, to0, run1, to1, run2, to2, run4, to4] {
        let _ = std::fs::remove_dir_all(d);
    }
    let _ = std::fs::remove_file(bounds_path);
}
