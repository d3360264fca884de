//! burn's wgpu backend (cargo feature `wgpu`) against flex: the tiny config trained on both
//! from the same seed (so the same initial weights and the same batches) gives the same
//! losses and the same values to f32 rounding; a checkpoint moves between the backends in
//! both directions; `gaitreach train --backend wgpu` runs. Without a GPU this runs on Mesa's
//! software Vulkan driver (lavapipe; `apt-get install -y mesa-vulkan-drivers`), which CI
//! installs. No adapter is a failure that says so, never a skip.
//!
//! `cargo test --release --features wgpu --test wgpu_backend`

#![cfg(feature = "wgpu")]
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use gaitreach::gait::Library;
use gaitreach::reach::ValueFunction;
use gaitreach::reach::learned::LearnedValue;
use gaitreach::reach::learned::train::{
    Backend, MissingOptimiser, TrainConfig, TrainOutcome, Trainer, export_run,
};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

const TINY: &str = include_str!("../configs/tiny.toml");

/// Relative tolerance on each loss term, per iteration. The two backends run the same f32
/// graph with other kernels: another summation order in the matmuls and means (relative
/// error ~ sqrt(n)·2^-24 ≈ 1e-6 for n ≤ 256) and another sin/cos (Rust's libm on flex, the
/// driver's on wgpu, ~1e-7 relative). The input-derivative sweep multiplies by w0 = 30 per
/// layer, and Adam feeds differences back through 20 updates. Measured on lavapipe
/// (llvmpipe, LLVM 15): the first iteration identical, all 20 within 2.2e-7. 1e-4 leaves
/// room for a real GPU's faster sine and still lies far below what one training step
/// changes (asserted below), so a wrong kernel, device move or batch fails it.
const LOSS_RTOL: f64 = 1e-4;
/// Absolute tolerance on V(t, x; β) of the exported chains (value units, |V| ≲ 10): measured
/// 2.8e-8 on lavapipe (resumed runs 2.7e-8); f32 rounding of V is ~1e-6.
const VALUE_ATOL: f64 = 1e-5;

fn wgpu_or_fail() {
    if let Err(e) = Backend::Wgpu.device() {
        panic!(
            "this test needs a wgpu adapter; without a GPU install the software Vulkan driver \
             (apt-get install -y mesa-vulkan-drivers): {e}"
        );
    }
}

/// Trains `cfg` from scratch on `backend`; the losses of every iteration in order.
fn train(cfg: &TrainConfig, dir: &Path, backend: Backend) -> (Trainer, Vec<[f64; 4]>) {
    let lib = Library::embedded().unwrap();
    let mut tr = Trainer::new_on(cfg.clone(), TINY, dir, lib, backend).expect("trainer");
    let mut losses = Vec::new();
    let out = tr
        .run(&AtomicBool::new(false), &mut |p| losses.push(p.losses))
        .expect("training");
    assert_eq!(out, TrainOutcome::Finished);
    (tr, losses)
}

fn export(run: &Path, name: &str) -> LearnedValue {
    let to = common::fresh_tmp(name);
    let e = export_run(
        run,
        &to,
        &gaitreach::gait::Library::embedded().unwrap(),
        0.13,
        "test",
        "wgpu test",
    )
    .expect("export");
    let v = LearnedValue::from_path(&to.join("value.json")).expect("exported asset loads");
    assert_eq!(v.meta().provenance.backend, e.meta.provenance.backend);
    let _ = std::fs::remove_dir_all(&to);
    v
}

/// max |V_a - V_b| over seeded states in the domain, times across the horizon, β in range.
fn max_value_diff(a: &LearnedValue, b: &LearnedValue) -> f64 {
    let mut rng = Pcg64::seed_from_u64(15);
    let (lo, hi) = (a.arch().domain_lo, a.arch().domain_hi);
    let (blo, bhi) = a.arch().beta_range;
    let mut worst: f64 = 0.0;
    for _ in 0..400 {
        let x: [f64; 4] = std::array::from_fn(|j| rng.random_range(lo[j]..hi[j]));
        let beta = rng.random_range(blo..bhi);
        let t = rng.random_range(0.0..a.horizon());
        let (va, vb) = (a.value(t, &x, beta), b.value(t, &x, beta));
        assert!(va.is_finite() && vb.is_finite(), "V({t}, {x:?}; {beta})");
        worst = worst.max((va - vb).abs());
    }
    worst
}

fn max_loss_rel_diff(a: &[[f64; 4]], b: &[[f64; 4]]) -> f64 {
    assert_eq!(a.len(), b.len());
    let mut worst: f64 = 0.0;
    for (la, lb) in a.iter().zip(b) {
        for (x, y) in la.iter().zip(lb) {
            worst = worst.max((x - y).abs() / x.abs().max(y.abs()).max(1e-6));
        }
    }
    worst
}

#[test]
fn tiny_training_on_wgpu_agrees_with_flex() {
    wgpu_or_fail();
    let cfg = TrainConfig::from_toml(TINY).unwrap();
    let (da, db) = (
        common::fresh_tmp("wgpu-agree-flex"),
        common::fresh_tmp("wgpu-agree-wgpu"),
    );
    let (flex, lf) = train(&cfg, &da, Backend::Flex);
    let (gpu, lg) = train(&cfg, &db, Backend::Wgpu);
    assert_eq!(gpu.backend(), Backend::Wgpu);
    assert!(gpu.backend_description().starts_with("wgpu"));
    assert_eq!(lf.len() as u64, cfg.iterations * cfg.intervals as u64);
    // The first iteration: identical weights, identical batch, only the kernels differ.
    let first = max_loss_rel_diff(&lf[..1], &lg[..1]);
    let all = max_loss_rel_diff(&lf, &lg);
    let vf = export(&da, "wgpu-agree-flex-asset");
    let vg = export(&db, "wgpu-agree-wgpu-asset");
    assert_eq!(vf.meta().provenance.backend, "flex");
    assert_eq!(vg.meta().provenance.backend, "wgpu");
    let dv = max_value_diff(&vf, &vg);
    eprintln!(
        "wgpu vs flex on {}: loss rel. diff first iteration {first:.2e}, all {} iterations \
         {all:.2e}; max |ΔV| {dv:.2e}",
        gpu.backend_description(),
        lf.len()
    );
    assert!(
        first <= LOSS_RTOL,
        "first-iteration losses differ by {first:.2e}"
    );
    assert!(all <= LOSS_RTOL, "losses differ by {all:.2e}");
    assert!(dv <= VALUE_ATOL, "values differ by {dv:.2e}");
    // Training moved the losses by much more than the tolerance (the test can fail).
    let moved = max_loss_rel_diff(&lf[..1], &lf[cfg.iterations as usize - 1..][..1]);
    assert!(
        moved > 10.0 * LOSS_RTOL,
        "training moved the losses by {moved:.2e} only"
    );
    drop((flex, gpu));
    let _ = std::fs::remove_dir_all(&da);
    let _ = std::fs::remove_dir_all(&db);
}

/// A run cut after 7 iterations on `first` and resumed on `second` ends near the
/// uninterrupted flex run, and records both backends.
fn cut_and_resume(first: Backend, second: Backend, reference: &LearnedValue, name: &str) {
    let cfg = TrainConfig::from_toml(TINY).unwrap();
    let lib = Library::embedded().unwrap();
    let dir = common::fresh_tmp(name);
    let mut part = Trainer::new_on(cfg.clone(), TINY, &dir, lib.clone(), first).unwrap();
    let cut = AtomicBool::new(false);
    let out = part
        .run(&cut, &mut |p| {
            if p.total_iterations == 7 {
                cut.store(true, Ordering::SeqCst);
            }
        })
        .unwrap();
    assert_eq!(out, TrainOutcome::Stopped);
    drop(part);
    let mut resumed = Trainer::resume_on(&dir, lib, MissingOptimiser::Refuse, second)
        .expect("a checkpoint from one backend resumes on the other");
    assert!(!resumed.fresh_optimiser, "Adam's state came along");
    assert_eq!(resumed.backend(), second);
    assert_eq!(resumed.state.total_iterations, 7);
    assert_eq!((resumed.state.interval, resumed.state.iteration), (1, 2));
    resumed.run(&AtomicBool::new(false), &mut |_| {}).unwrap();
    assert_eq!(resumed.state.backends, vec![first, second]);
    let log = std::fs::read_to_string(dir.join("losses.jsonl")).unwrap();
    let last: serde_json::Value = serde_json::from_str(log.lines().last().unwrap()).unwrap();
    assert_eq!(last["backend"], second.name());
    let v = export(&dir, &format!("{name}-asset"));
    assert_eq!(
        v.meta().provenance.backend,
        format!("{}+{}", first.name(), second.name())
    );
    let dv = max_value_diff(reference, &v);
    eprintln!("{first} → {second} resume vs uninterrupted flex: max |ΔV| {dv:.2e}");
    assert!(
        dv <= VALUE_ATOL,
        "{first} → {second}: values differ by {dv:.2e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn checkpoints_move_between_flex_and_wgpu() {
    wgpu_or_fail();
    let cfg = TrainConfig::from_toml(TINY).unwrap();
    let dref = common::fresh_tmp("wgpu-resume-ref");
    let _ = train(&cfg, &dref, Backend::Flex);
    let reference = export(&dref, "wgpu-resume-ref-asset");
    cut_and_resume(Backend::Flex, Backend::Wgpu, &reference, "wgpu-resume-f2w");
    cut_and_resume(Backend::Wgpu, Backend::Flex, &reference, "wgpu-resume-w2f");
    let _ = std::fs::remove_dir_all(&dref);
}

#[test]
fn cli_trains_the_tiny_config_on_wgpu() {
    wgpu_or_fail();
    let dir = common::fresh_tmp("wgpu-cli");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_gaitreach"))
        .args([
            "train",
            "--backend",
            "wgpu",
            "--config",
            "configs/tiny.toml",
        ])
        .arg("--out")
        .arg(&dir)
        .arg("--quiet")
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("training on wgpu"), "{err}");
    let log = std::fs::read_to_string(dir.join("losses.jsonl")).unwrap();
    assert!(log.lines().count() >= 20, "{log}");
    assert!(log.lines().all(|l| l.contains("\"backend\":\"wgpu\"")));
    let _ = std::fs::remove_dir_all(&dir);
}
