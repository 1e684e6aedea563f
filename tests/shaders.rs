//! Every shader in `shaders/` parses and validates with naga, with no GPU needed.

#[test]
fn every_shader_validates_with_naga() {
    let modules = podsearch::shaders::modules();
    let mut seen = std::collections::HashSet::new();
    for (name, source, entries) in modules {
        let module = naga::front::wgsl::parse_str(&source)
            .unwrap_or_else(|e| panic!("{name}.wgsl: {}", e.emit_to_string(&source)));
        let mut v = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        );
        v.validate(&module)
            .unwrap_or_else(|e| panic!("{name}.wgsl: {e:?}"));
        let eps: Vec<&str> = module
            .entry_points
            .iter()
            .map(|e| e.name.as_str())
            .collect();
        for e in entries {
            assert!(eps.contains(e), "{name}.wgsl lacks entry point {e}");
        }
        seen.insert(name);
    }
    // every file in shaders/ is compiled into some module
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    for f in std::fs::read_dir(dir).unwrap() {
        let name = f.unwrap().file_name().into_string().unwrap();
        let stem = name.trim_end_matches(".wgsl");
        assert!(
            stem == "rng" || seen.contains(stem),
            "shaders/{name} is not compiled by any module"
        );
    }
}

#[test]
fn a_broken_shader_is_caught() {
    // the check above can fail: a type error in a kernel does not validate
    let bad = podsearch::shaders::SENSING.replace(
        "let k = atomicLoad(&counts[cell]);",
        "let k: f32 = atomicLoad(&counts[cell]);",
    );
    assert_ne!(bad, podsearch::shaders::SENSING);
    let ok = naga::front::wgsl::parse_str(&bad).ok().and_then(|m| {
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        )
        .validate(&m)
        .ok()
    });
    assert!(ok.is_none());
}
