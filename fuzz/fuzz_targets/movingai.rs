//! The MovingAI `.map` reader on arbitrary bytes.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = podsearch::scenario::maps::movingai_from_bytes(data, std::path::Path::new("f.map"));
});
