//! The grid file reader (`gaitreach grid` output): any bytes give a file or an error; a
//! file that reads and validates answers a query.
#![no_main]
use gaitreach::reach::grid::{GridFile, GridValue};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(f) = GridFile::from_bytes(data) {
        if let Ok(g) = GridValue::new(f) {
            let _ = g.at(0.25, &[0.0, 0.0, 0.0, 0.0]);
        }
    }
});
