//! The value asset's metadata (`assets/value.json`) against the shipped weights: a value
//! that loads answers a query without NaN.
#![no_main]
use gaitreach::reach::ValueFunction;
use gaitreach::reach::learned::{EMBEDDED_VALUE_BIN, LearnedValue};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(v) = LearnedValue::from_bytes(&String::from_utf8_lossy(data), EMBEDDED_VALUE_BIN) {
        assert!(!v.value(0.5, &[0.1, -0.2, -0.7, 0.3], 0.13).is_nan());
    }
});
