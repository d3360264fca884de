//! The value asset's weights (`assets/value.bin`) against the shipped metadata.
#![no_main]
use gaitreach::reach::ValueFunction;
use gaitreach::reach::learned::{EMBEDDED_VALUE_JSON, LearnedValue};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(v) = LearnedValue::from_bytes(EMBEDDED_VALUE_JSON, data) {
        let _ = v.value(0.5, &[0.1, -0.2, -0.7, 0.3], 0.13);
    }
});
