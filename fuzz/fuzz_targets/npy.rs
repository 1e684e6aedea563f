//! The `.npy` reader on arbitrary bytes.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = podsearch::scenario::npy::f64_2d_from_bytes(data, std::path::Path::new("f.npy"));
});
