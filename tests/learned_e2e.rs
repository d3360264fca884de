//! End to end on the tiny config: train → export to a temp dir → load → query; a run cut
//! off and resumed from its checkpoint ends where the uninterrupted run ends; the loaded
//! value function's derivatives match finite differences; bad assets are errors.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use gaitreach::gait::Library;
use gaitreach::reach::ValueFunction;
use gaitreach::reach::learned::asset::nets_from_chain;
use gaitreach::reach::learned::train::{TrainConfig, TrainOutcome, Trainer, export_run};
use gaitreach::reach::learned::{AssetError, LearnedValue};

const TINY: &str = include_str!("../configs/tiny.toml");

fn tmp(name: &str) -> PathBuf {
    common::fresh_tmp(name)
}

#[test]
fn tiny_training_exports_loads_and_answers() {
    let lib = Library::embedded().expect("library");
    let cfg = TrainConfig::from_toml(TINY).expect("tiny config");
    let run = tmp("tiny-run");
    let mut tr = Trainer::new(cfg.clone(), TINY, &run, lib.clone()).expect("trainer");
    let stop = AtomicBool::new(false);
    let mut seen = 0;
    let out = tr.run(&stop, &mut |_| seen += 1).expect("training");
    assert_eq!(out, TrainOutcome::Finished);
    assert_eq!(seen as u64, cfg.iterations * cfg.intervals as u64);
    assert!(run.join("losses.jsonl").exists() && run.join("config.toml").exists());
    let to = tmp("tiny-asset");
    let e = export_run(
        &run,
        &to,
        &gaitreach::gait::Library::embedded().unwrap(),
        0.13,
        "test",
        "tiny test asset",
    )
    .expect("export");
    assert_eq!(
        e.meta.provenance.iterations,
        cfg.iterations * cfg.intervals as u64
    );
    assert!(e.meta.provenance.final_losses.contains_key("h1_k3"));
    let v = LearnedValue::from_path(&to.join("value.json")).expect("load exported asset");
    assert_eq!(v.horizon(), 0.5);
    // V(0) is the exact target (exact-boundary form), and queries answer for any t.
    let x = [0.1, -0.2, -0.6, 0.3];
    let l = v.target().value(&x, 0.13).expect("target");
    assert!((v.value(0.0, &x, 0.13) - l).abs() < 1e-12);
    for t in [0.0, 0.1, 0.125, 0.3, 0.5] {
        assert!(v.value(t, &x, 0.13).is_finite());
    }
    assert_eq!(
        v.value(0.5, &x, 0.5),
        f64::INFINITY,
        "out-of-range β is never inside"
    );
    // The chain's derivatives against central differences of its own values.
    let h = 1e-4;
    for t in [0.05, 0.2, 0.33, 0.45] {
        let g = v.grad(t, &x, 0.1).expect("grad");
        let fd_t = (v.value(t + h, &x, 0.1) - v.value(t - h, &x, 0.1)) / (2.0 * h);
        assert!(
            (fd_t - g.dv_dt).abs() <= 1e-2 * (1.0 + g.dv_dt.abs()),
            "dV/dt {} vs {fd_t}",
            g.dv_dt
        );
        for j in 0..4 {
            let (mut xp, mut xm) = (x, x);
            xp[j] += h;
            xm[j] -= h;
            let fd = (v.value(t, &xp, 0.1) - v.value(t, &xm, 0.1)) / (2.0 * h);
            assert!(
                (fd - g.dv_dx[j]).abs() <= 1e-2 * (1.0 + fd.abs()),
                "dV/dx{j} {} vs {fd}",
                g.dv_dx[j]
            );
        }
    }
    let _ = std::fs::remove_dir_all(&run);
    let _ = std::fs::remove_dir_all(&to);
}

#[test]
fn resumed_run_continues_the_same_schedule() {
    let lib = Library::embedded().expect("library");
    let cfg = TrainConfig::from_toml(TINY).expect("tiny config");
    let stop = AtomicBool::new(false);
    let a = tmp("resume-a");
    let mut full = Trainer::new(cfg.clone(), TINY, &a, lib.clone()).expect("trainer");
    full.run(&stop, &mut |_| {}).expect("training");
    // Stopped after 7 steps (mid sub-interval 2): the checkpoint is what a SIGKILL leaves
    // behind after the last periodic checkpoint.
    let b = tmp("resume-b");
    let mut part = Trainer::new(cfg.clone(), TINY, &b, lib.clone()).expect("trainer");
    let cut = AtomicBool::new(false);
    let out = part
        .run(&cut, &mut |p| {
            if p.total_iterations == 7 {
                cut.store(true, std::sync::atomic::Ordering::SeqCst);
            }
        })
        .expect("training");
    assert_eq!(out, TrainOutcome::Stopped);
    drop(part);
    let mut resumed = Trainer::resume(&b, lib.clone()).expect("resume");
    assert_eq!(resumed.state.total_iterations, 7);
    assert_eq!((resumed.state.interval, resumed.state.iteration), (1, 2));
    resumed.run(&stop, &mut |_| {}).expect("training");
    assert_eq!(resumed.state.total_iterations, full.state.total_iterations);
    // Records carry random parameter ids, so compare the weights themselves.
    let arch = full.state.arch.clone();
    let na = nets_from_chain(&arch, &full.chain()).expect("a");
    let nb = nets_from_chain(&arch, &resumed.chain()).expect("b");
    for (x, y) in na.iter().zip(&nb) {
        for (la, lb) in x.dense_layers().zip(y.dense_layers()) {
            assert_eq!(
                la.w_t, lb.w_t,
                "resumed weights differ from the uninterrupted run"
            );
            assert_eq!(la.b, lb.b);
        }
    }
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn bad_assets_are_errors_not_panics() {
    let lib = Library::embedded().expect("library");
    let cfg = TrainConfig::from_toml(TINY).expect("tiny config");
    let run = tmp("bad-run");
    let mut tr = Trainer::new(cfg, TINY, &run, lib).expect("trainer");
    tr.run(&AtomicBool::new(false), &mut |_| {})
        .expect("training");
    let to = tmp("bad-asset");
    let e = export_run(
        &run,
        &to,
        &gaitreach::gait::Library::embedded().unwrap(),
        0.13,
        "test",
        "",
    )
    .expect("export");
    let json = std::fs::read_to_string(&e.json).expect("json");
    let bin = std::fs::read(&e.bin).expect("bin");
    assert!(LearnedValue::from_bytes(&json, &bin).is_ok());
    assert!(matches!(
        LearnedValue::from_bytes("{", &bin),
        Err(AssetError::Json(_))
    ));
    let wrong_schema = json.replacen("\"schema\": 1", "\"schema\": 99", 1);
    assert!(matches!(
        LearnedValue::from_bytes(&wrong_schema, &bin),
        Err(AssetError::Schema { found: 99 })
    ));
    assert!(LearnedValue::from_bytes(&json, b"not a burnpack").is_err());
    assert!(LearnedValue::from_bytes(&json, &bin[..bin.len() / 2]).is_err());
    let wider = json.replacen("\"width\": 16", "\"width\": 32", 1);
    assert!(
        LearnedValue::from_bytes(&wider, &bin).is_err(),
        "width mismatch must be an error"
    );
    let fewer = json.replacen("\"intervals\": 4", "\"intervals\": 3", 1);
    assert!(
        LearnedValue::from_bytes(&fewer, &bin).is_err(),
        "interval mismatch must be an error"
    );
    let other_beta = json.replacen(
        "\"beta_range\": [",
        "\"beta_range\": [0.01, 0.2], \"x\": [",
        1,
    );
    assert!(LearnedValue::from_bytes(&other_beta, &bin).is_err());
    assert!(LearnedValue::from_path(&to.join("missing.json")).is_err());
    let _ = std::fs::remove_dir_all(&run);
    let _ = std::fs::remove_dir_all(&to);
}

#[test]
fn embedded_asset_loads_and_is_anchored_on_the_target() {
    let v = LearnedValue::embedded().expect("embedded value asset");
    let (lo, hi) = v.beta_range();
    let lib = Library::embedded().expect("library");
    assert_eq!((lo, hi), lib.range());
    let g = lib.gait(0.13).expect("gait");
    let x = [g.orbit[3][0], g.orbit[3][1], g.orbit[3][2], g.orbit[3][3]];
    let l = v.target().value(&x, 0.13).expect("target");
    let v0 = v.value(0.0, &x, 0.13);
    match v.arch().form {
        gaitreach::reach::learned::OutputForm::ExactBoundary => assert!((v0 - l).abs() < 1e-12),
        gaitreach::reach::learned::OutputForm::DeepReach => assert!((v0 - l).abs() < 0.5),
    }
    assert!(v.value(v.horizon(), &x, 0.13).is_finite());
    assert!(
        v.time_to_reach(&x, 0.13, 1e-4).is_some(),
        "an orbit state is inside its own BRT"
    );
}

#[test]
fn a_checkpoint_without_optimiser_state_is_refused_unless_asked() {
    use gaitreach::reach::learned::train::{MissingOptimiser, TrainError};
    let lib = Library::embedded().expect("library");
    let cfg = TrainConfig::from_toml(TINY).expect("tiny config");
    let run = tmp("no-optim");
    let mut part = Trainer::new(cfg, TINY, &run, lib.clone()).expect("trainer");
    let cut = AtomicBool::new(false);
    part.run(&cut, &mut |p| {
        if p.total_iterations == 3 {
            cut.store(true, std::sync::atomic::Ordering::SeqCst);
        }
    })
    .expect("training");
    drop(part);
    std::fs::remove_file(run.join("checkpoint/optim.bin")).expect("optim.bin was written");
    let e = Trainer::resume(&run, lib.clone()).err().expect("refused");
    assert!(matches!(e, TrainError::MissingOptimiser { .. }), "{e}");
    assert!(e.to_string().contains("--fresh-optimizer"), "{e}");
    let t = Trainer::resume_with(&run, lib, MissingOptimiser::Restart).expect("asked for");
    assert!(t.fresh_optimiser);
    assert_eq!(t.state.total_iterations, 3);
    let _ = std::fs::remove_dir_all(&run);
}

/// The query caches change no answer: values through the per-gait target index, the
/// cached chain anchors and the dispatched (AVX) kernel equal the reference evaluation
/// (gradient walk for `l`, fresh anchors, portable kernel) to 1e-12, and the chain's
/// time to reach is the fresh bisection's, for states near the orbits and anywhere.
#[test]
fn cached_queries_equal_the_reference_evaluation() {
    use gaitreach::reach::first_time_inside;
    use rand::{Rng, SeedableRng};
    let v = LearnedValue::embedded().expect("embedded value asset");
    let lib = Library::embedded().expect("library");
    let (lo, hi) = lib.range();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
    let mut inside = 0;
    for i in 0..600 {
        let beta = if i % 3 == 0 {
            0.13
        } else {
            rng.random_range(lo..hi)
        };
        let g = lib.gait(beta.clamp(lo, hi)).expect("gait");
        let s = g.orbit[rng.random_range(0..g.orbit.len())];
        let spread = if i % 2 == 0 { 0.05 } else { 0.6 };
        let x: [f64; 4] = std::array::from_fn(|j| s[j] + rng.random_range(-spread..spread));
        for t in [0.0, 0.05, 0.125, 0.2, 0.3125, 0.5] {
            let a = v.try_value(t, &x, beta).expect("value");
            let b = v.value_reference(t, &x, beta).expect("reference");
            assert!((a - b).abs() <= 1e-12, "V({t}, {x:?}; {beta}): {a} vs {b}");
        }
        let fast = ValueFunction::time_to_reach(&v, &x, beta, 1e-4);
        let fresh = first_time_inside(|t| v.value(t, &x, beta), v.horizon(), 1e-4);
        assert_eq!(
            fast.to_bits(),
            fresh.to_bits(),
            "TTR at {x:?}: {fast} vs {fresh}"
        );
        let reference = first_time_inside(
            |t| v.value_reference(t, &x, beta).unwrap_or(f64::INFINITY),
            v.horizon(),
            1e-4,
        );
        assert!(
            (fast - reference).abs() <= 1e-4,
            "TTR at {x:?}: {fast} vs {reference}"
        );
        // Both from one chain: the bits of the two separate calls.
        let (vt, ttr) = ValueFunction::value_and_time_to_reach(&v, &x, beta, 1e-4);
        let vt_fresh = ValueFunction::value(&v, v.horizon(), &x, beta);
        assert_eq!(vt.to_bits(), vt_fresh.to_bits(), "V(T) at {x:?}");
        assert_eq!(
            ttr.map(f64::to_bits),
            (vt_fresh <= 0.0).then_some(fast.to_bits()),
            "TTR at {x:?}"
        );
        inside += usize::from(fast < v.horizon());
    }
    assert!(
        inside > 50,
        "only {inside} states inside: the TTR check saw too few"
    );
}

/// The embedded value at the fixed probe queries has the bits stored in
/// `tests/data/value_probe.json`, which the browser end-to-end test holds the page's
/// kernel to as well (native and web must agree bit for bit). After an intended change of
/// the values (a new value asset), regenerate it:
/// `GAITREACH_REGEN=1 cargo test --release --test learned_e2e value_probe`.
#[test]
fn the_value_probe_matches_its_fixture() {
    use gaitreach::reach::learned::probe_bits;
    let v = LearnedValue::embedded().expect("embedded value asset");
    let lib = Library::embedded().expect("library");
    let bits = probe_bits(&v, &lib);
    assert!(bits.len() >= 250, "only {} probe queries", bits.len());
    let finite = bits
        .iter()
        .filter(|b| u64::from_str_radix(b, 16).is_ok_and(|u| f64::from_bits(u).is_finite()))
        .count();
    assert!(
        finite == bits.len(),
        "{finite} of {} probe values finite",
        bits.len()
    );
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/value_probe.json");
    if std::env::var_os("GAITREACH_REGEN").is_some_and(|v| v == "1") {
        std::fs::write(
            &path,
            serde_json::to_string_pretty(&bits).expect("json") + "\n",
        )
        .expect("write the fixture");
    }
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; create it with GAITREACH_REGEN=1 cargo test --release --test learned_e2e value_probe",
            path.display()
        )
    });
    let stored: Vec<String> = serde_json::from_str(&text).expect("the fixture is a JSON array");
    assert_eq!(
        stored.len(),
        bits.len(),
        "probe size changed: regenerate the fixture"
    );
    let differ: Vec<usize> = (0..bits.len()).filter(|&i| stored[i] != bits[i]).collect();
    assert!(
        differ.is_empty(),
        "{} of {} probe values differ from the fixture (first at {:?}); after an intended change regenerate it with GAITREACH_REGEN=1",
        differ.len(),
        bits.len(),
        differ.first()
    );
}
