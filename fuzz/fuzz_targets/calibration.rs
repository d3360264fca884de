//! The calibration loader (`assets/calibration.json`): a loaded calibration gives a
//! finite level everywhere in and around its range.
#![no_main]
use gaitreach::control::Calibration;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(c) = Calibration::from_json(&String::from_utf8_lossy(data)) {
        for b in [0.0, 0.072, 0.1, 0.13, 0.145, 1.0] {
            assert!(c.delta(b).is_finite());
        }
    }
});
