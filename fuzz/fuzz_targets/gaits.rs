//! The gait library loader (`assets/gaits.json`): any bytes give a library or an error;
//! a library that loads answers its midpoint gait or refuses.
#![no_main]
use gaitreach::gait::Library;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(lib) = Library::from_json(&String::from_utf8_lossy(data)) {
        let (lo, hi) = lib.range();
        let _ = lib.gait(0.5 * (lo + hi));
    }
});
