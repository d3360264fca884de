//! The optional supervised term: rows drawn from a real (small) grid solve carry the grid's
//! value (linear in t between saved times, from min(l, cap) at t = 0); training on the
//! term alone fits it; bad supervision files are clear errors.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use gaitreach::gait::Library;
use gaitreach::reach::grid::{GridFile, GridValue};
use gaitreach::reach::learned::target_batch::TargetCache;
use gaitreach::reach::learned::train::{GridSupervision, TrainConfig, Trainer};
use gaitreach::reach::{TARGET_RADIUS, TARGET_WEIGHTS};
use rand::SeedableRng;
use rand_pcg::Pcg64;

fn tmp(name: &str) -> PathBuf {
    let d = common::fresh_tmp(name);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A coarse grid around the gait β = 0.13 with values saved every 0.1 s, by the CLI.
fn small_grid(dir: &Path) -> PathBuf {
    grid_with(dir, "small.grid", &["--save-times", "0.1,0.2,0.3,0.4"])
}

fn grid_with(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let out = dir.join(name);
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_gaitreach"))
        .args([
            "grid",
            "--beta",
            "0.13",
            "--horizon",
            "0.5",
            "--grid",
            "9,11,9,9",
            "--lo=-0.25,-0.5,-1.6,-2.0",
            "--hi=0.25,0.5,0.4,3.0",
            "--hold",
            "0.002",
            "--slice",
            "gait",
        ])
        .args(extra)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("running gaitreach grid");
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    out
}

#[test]
fn supervised_rows_carry_the_grid_value_and_training_fits_them() {
    let dir = tmp("sup");
    let grid_path = small_grid(&dir);
    let lib = Library::embedded().unwrap();
    let tiny = include_str!("../configs/tiny.toml");
    let text = format!(
        "{}\nsupervised = [{:?}]\nlambda_sup = 1.0\nsup_batch = 256\nsup_near_fraction = 0.7\n",
        tiny
            .replace("iterations = 5", "iterations = 250")
            .replace("width = 16", "width = 32")
            .replace("checkpoint_every = 3", "checkpoint_every = 1000")
            .replace("lr = 1e-4", "lr = 3e-3")
            .replace("log_every = 1", "log_every = 10"),
        grid_path.display().to_string()
    )
    .replace("eval_samples = 512", "eval_samples = 256\nlambda_h1 = 0.0\nlambda_h2 = 0.0\nlambda_h3 = 0.0\nlambda_h4 = 0.0\ncurriculum = 0.0");
    let cfg = TrainConfig::from_toml(&text).expect("config");
    let arch = cfg.arch(lib.range());

    // Rows: exact grid values at t >= 0.1, interpolated from min(l, cap) below.
    let sup = GridSupervision::load(&[&grid_path], &arch, 0.3, 0.7).expect("load");
    assert_eq!(sup.len(), 1);
    let gv = GridValue::new(GridFile::read(&grid_path).unwrap()).unwrap();
    let target = TargetCache::new(lib.clone(), TARGET_WEIGHTS, TARGET_RADIUS);
    let mut rng = Pcg64::seed_from_u64(3);
    let rows = sup.draw(&mut rng, &arch, &target, 0.0, 0.5, 400);
    assert_eq!(rows.xs.len(), 400);
    let mut early = 0;
    for i in 0..rows.xs.len() {
        let (t, x, y) = (rows.ts[i], rows.xs[i], rows.targets[i]);
        assert!((rows.betas[i] - 0.13).abs() < 1e-12);
        let expect = if t >= 0.1 {
            gv.at(t, &x)
        } else {
            early += 1;
            let l = target.value(&x, 0.13).unwrap().min(1.0);
            l + t / 0.1 * (gv.at_block(0, &x) - l)
        };
        assert!(
            (y - expect.min(1.0)).abs() < 1e-9,
            "row {i}: {y} vs {expect}"
        );
        assert!((-TARGET_RADIUS - 1e-6..=1.0).contains(&y));
    }
    assert!(early > 20, "t is drawn over the whole window");
    // Most rows come from near the BRT: their targets are below the cap.
    let below = rows.targets.iter().filter(|&&y| y < 1.0).count();
    assert!(below > 200, "{below} of 400 rows below the cap");

    // Training on the supervised term alone lowers it well below its starting level (on the
    // first sub-interval; later ones start from the fitted anchor).
    let run = dir.join("run");
    let mut tr = Trainer::new(cfg, &text, &run, lib.clone()).expect("trainer");
    let mut sups = Vec::new();
    tr.run(&AtomicBool::new(false), &mut |p| {
        if p.interval == 0 {
            sups.push(p.sup)
        }
    })
    .expect("training");
    let first: f64 = sups[..20].iter().sum::<f64>() / 20.0;
    let last: f64 = sups[sups.len() - 20..].iter().sum::<f64>() / 20.0;
    assert!(first.is_finite() && last.is_finite());
    assert!(
        last < 0.6 * first,
        "supervised loss {first:.4} -> {last:.4} on the first sub-interval"
    );
}

#[test]
fn bad_supervision_is_a_clear_error() {
    let lib = Library::embedded().unwrap();
    let cfg = TrainConfig::from_toml(include_str!("../configs/tiny.toml")).unwrap();
    let arch = cfg.arch(lib.range());
    let e = GridSupervision::load(&["/nonexistent/x.grid"], &arch, 0.3, 0.5)
        .err()
        .expect("missing file");
    assert!(format!("{e:#}").contains("gaitreach grid"), "{e:#}");
    let e = GridSupervision::load(&["reports/grid/beta0.1300_T0.50.grid"], &arch, 0.3, 1.5)
        .err()
        .expect("bad fraction");
    assert!(format!("{e:#}").contains("fraction"), "{e:#}");
    let bad = "name = \"x\"\nseed = 1\nwidth = 8\nlayers = 2\nform = \"exact_boundary\"\nscale = 1.0\nbatch = 8\nreset_batch = 2\niterations = 1\nlr = 1e-3\nsupervised = [\"a.grid\"]\nsup_batch = 0\n";
    assert!(TrainConfig::from_toml(bad).is_err());
}

/// `sup_weights`: a file with weight 0 gives no rows, and a bad list is a clear error.
#[test]
fn supervision_weights_pick_the_files_rows_come_from() {
    let lib = Library::embedded().unwrap();
    let cfg = TrainConfig::from_toml(include_str!("../configs/tiny.toml")).unwrap();
    let arch = cfg.arch(lib.range());
    let files = [
        "reports/grid/beta0.0960_T0.50.grid",
        "reports/grid/beta0.1300_T0.50.grid",
    ];
    let target = TargetCache::new(lib.clone(), TARGET_WEIGHTS, TARGET_RADIUS);
    let betas = |w: &[f64]| {
        let sup = GridSupervision::load(&files, &arch, 0.3, 0.5)
            .unwrap()
            .with_weights(w)
            .unwrap();
        let mut rng = Pcg64::seed_from_u64(9);
        sup.draw(&mut rng, &arch, &target, 0.0, 0.5, 400).betas
    };
    let only_second = betas(&[0.0, 1.0]);
    assert_eq!(only_second.len(), 400);
    assert!(only_second.iter().all(|b| (b - 0.13).abs() < 1e-12));
    // 3 : 1 gives about three quarters of the rows from the first file.
    let first = betas(&[3.0, 1.0])
        .iter()
        .filter(|b| (*b - 0.096).abs() < 1e-12)
        .count();
    assert!(
        (260..340).contains(&first),
        "{first} of 400 rows from the 3× file"
    );
    for bad in [
        vec![1.0],
        vec![-1.0, 1.0],
        vec![0.0, 0.0],
        vec![f64::NAN, 1.0],
    ] {
        let e = GridSupervision::load(&files, &arch, 0.3, 0.5)
            .unwrap()
            .with_weights(&bad)
            .err()
            .unwrap_or_else(|| panic!("{bad:?} accepted"));
        assert!(format!("{e:#}").contains("sup_weights"), "{e:#}");
    }
    let text = format!(
        "{}
supervised = [{:?}]
sup_weights = [1.0, 2.0]
",
        include_str!("../configs/tiny.toml"),
        files[0]
    );
    assert!(
        TrainConfig::from_toml(&text).is_err(),
        "two weights for one file"
    );
}

/// A sparse file that saved only its horizon (the narrow-band refinement files): rows only
/// at t = T, in the sub-interval that holds T; unlisted nodes are hinges at the fill.
#[test]
fn sparse_horizon_only_grids_supervise_v_at_t_only() {
    let dir = tmp("sup_sparse");
    let fill = 0.05;
    let path = grid_with(&dir, "sparse.grid", &["--sparse-below", "0.05"]);
    let lib = Library::embedded().unwrap();
    let cfg = TrainConfig::from_toml(include_str!("../configs/tiny.toml")).unwrap();
    let arch = cfg.arch(lib.range());
    let gv = GridValue::new(GridFile::read(&path).unwrap()).unwrap();
    assert_eq!(gv.file.header.times, vec![0.5], "the file saved only T");
    assert!(gv.file.header.sparse.is_some());
    let sup = GridSupervision::load(&[&path], &arch, 0.3, 0.7).expect("load");
    let target = TargetCache::new(lib.clone(), TARGET_WEIGHTS, TARGET_RADIUS);
    let mut rng = Pcg64::seed_from_u64(5);
    // The first sub-interval does not hold T: no rows.
    assert!(
        sup.draw(&mut rng, &arch, &target, 0.0, 0.125, 100)
            .xs
            .is_empty()
    );
    let rows = sup.draw(&mut rng, &arch, &target, 0.375, 0.125, 300);
    assert_eq!(rows.xs.len(), 300);
    let mut below = 0;
    for i in 0..rows.xs.len() {
        assert_eq!(rows.ts[i], 0.5);
        let floor = rows.floors[i];
        assert!((floor - fill).abs() < 1e-6, "floor {floor}");
        let expect = gv.at(0.5, &rows.xs[i]).min(floor);
        assert!((rows.targets[i] - expect).abs() < 1e-9, "row {i}");
        below += usize::from(rows.targets[i] < floor);
    }
    // The near rows come from listed (sub-fill) nodes, so many targets are real values.
    assert!(below > 100, "{below} of 300 rows below the fill");
    assert!(below < 300, "the uniform rows meet the fill (hinges)");
}
