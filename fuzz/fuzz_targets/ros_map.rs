//! The ROS map_server reader: the input is `yaml` + `\0` + image bytes (no `\0`: yaml only;
//! with an unparsable yaml, a default one is used so the image decoder is fuzzed too).
#![no_main]
use libfuzzer_sys::fuzz_target;
use podsearch::scenario::maps::{ros_from_bytes, ros_yaml_from_bytes, RosMapYaml, RosMode};
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let (y, img) = match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], &data[i + 1..]),
        None => (data, &[][..]),
    };
    let yaml = ros_yaml_from_bytes(y, Path::new("f.yaml")).unwrap_or(RosMapYaml {
        image: "f.pgm".into(),
        resolution: 0.05,
        origin: [0.0; 3],
        negate: y.first() == Some(&b'n'),
        occupied_thresh: 0.65,
        free_thresh: 0.2,
        mode: match y.first() {
            Some(b's') => RosMode::Scale,
            Some(b'r') => RosMode::Raw,
            _ => RosMode::Trinary,
        },
    });
    if !img.is_empty() {
        let _ = ros_from_bytes(&yaml, img, Path::new("f.pgm"), y.len() % 2 == 0);
    }
});
