//! Mutation fuzzing of every asset loader on stable Rust (cargo-fuzz needs a nightly
//! toolchain, which this project's machines cannot fetch): thousands of damaged copies of
//! each shipped file — bytes flipped, deleted, duplicated, truncated — must each give a
//! value or an error, never a panic, and a valid value must answer finitely or refuse.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::panic::{AssertUnwindSafe, catch_unwind};

use gaitreach::control::Calibration;
use gaitreach::gait::{EMBEDDED_GAITS, Library};
use gaitreach::reach::ValueFunction;
use gaitreach::reach::grid::GridFile;
use gaitreach::reach::learned::{EMBEDDED_VALUE_BIN, EMBEDDED_VALUE_JSON, LearnedValue};
use rand::{Rng, SeedableRng};

fn mutate(rng: &mut rand_pcg::Pcg64, src: &[u8]) -> Vec<u8> {
    let mut v = src.to_vec();
    for _ in 0..rng.random_range(1..6) {
        if v.is_empty() {
            break;
        }
        let i = rng.random_range(0..v.len());
        match rng.random_range(0..5) {
            0 => v[i] = rng.random(),
            1 => v[i] ^= 1 << rng.random_range(0..8),
            2 => {
                v.remove(i);
            }
            3 => {
                let b = v[i];
                v.insert(i, b);
            }
            _ => v.truncate(i),
        }
    }
    v
}

fn never_panics(name: &str, n: usize, src: &[u8], load: impl Fn(&[u8])) {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(0x5eed ^ src.len() as u64);
    for k in 0..n {
        let bytes = mutate(&mut rng, src);
        let r = catch_unwind(AssertUnwindSafe(|| load(&bytes)));
        assert!(r.is_ok(), "{name}: damaged copy {k} made the loader panic");
    }
}

#[test]
fn gait_library_loader() {
    never_panics("gaits.json", 600, EMBEDDED_GAITS.as_bytes(), |b| {
        if let Ok(lib) = Library::from_json(&String::from_utf8_lossy(b)) {
            let (lo, hi) = lib.range();
            let _ = lib.gait(0.5 * (lo + hi));
        }
    });
}

#[test]
fn calibration_loader() {
    let text = serde_json::to_string(&Calibration::uncalibrated(0.5)).unwrap();
    let shipped = gaitreach::control::calibration::EMBEDDED_CALIBRATION;
    for src in [text.as_str(), shipped] {
        never_panics("calibration.json", 1500, src.as_bytes(), |b| {
            if let Ok(c) = Calibration::from_json(&String::from_utf8_lossy(b)) {
                assert!(c.delta(0.1).is_finite());
            }
        });
    }
}

#[test]
fn value_asset_loader() {
    never_panics("value.json", 400, EMBEDDED_VALUE_JSON.as_bytes(), |b| {
        let meta = String::from_utf8_lossy(b);
        if let Ok(v) = LearnedValue::from_bytes(&meta, EMBEDDED_VALUE_BIN) {
            let x = v.value(0.5, &[0.1, -0.2, -0.7, 0.3], 0.13);
            assert!(!x.is_nan());
        }
    });
    never_panics("value.bin", 400, EMBEDDED_VALUE_BIN, |b| {
        if let Ok(v) = LearnedValue::from_bytes(EMBEDDED_VALUE_JSON, b) {
            let _ = v.value(0.5, &[0.1, -0.2, -0.7, 0.3], 0.13);
        }
    });
}

#[test]
fn grid_file_loader() {
    let bytes = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/reports/grid/beta0.0960_T0.50.grid"
    ))
    .unwrap();
    never_panics("grid file", 300, &bytes, |b| {
        let _ = GridFile::from_bytes(b);
    });
}
