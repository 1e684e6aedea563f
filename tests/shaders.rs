//! Every shader in `shaders/` parses and validates with naga, with no GPU needed.

#[test]
fn every_shader_validates_with_naga() {
    let modules = podsearch::shaders::modules();
    let mut seen = std::collections::HashSet::new();
    for m in modules {
        let (name, source, entries) = (m.name, m.source, m.entry_points);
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
    let good = podsearch::shaders::sensing().source;
    let bad = good.replace(
        "let k = atomicLoad(&counts[cell]);",
        "let k: f32 = atomicLoad(&counts[cell]);",
    );
    assert_ne!(bad, good);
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

fn parse(source: &str) -> naga::Module {
    naga::front::wgsl::parse_str(source).expect("parses")
}

fn module_named(name: &str) -> naga::Module {
    let m = podsearch::shaders::modules()
        .into_iter()
        .find(|m| m.name == name)
        .unwrap_or_else(|| panic!("no module {name}"));
    parse(&m.source)
}

/// The value of WGSL constant `name` of `module`, when it is a plain integer literal or a
/// product / quotient of such constants.
fn const_value(module: &naga::Module, name: &str) -> i64 {
    let c = module
        .constants
        .iter()
        .find(|(_, c)| c.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("no const {name}"))
        .1;
    match module.global_expressions[c.init] {
        naga::Expression::Literal(naga::Literal::U32(v)) => v as i64,
        naga::Expression::Literal(naga::Literal::I32(v)) => v as i64,
        ref e => panic!("const {name} is {e:?}"),
    }
}

#[test]
fn the_shared_constants_are_the_rust_values_and_defined_once() {
    let m = module_named("sensing");
    assert_eq!(const_value(&m, "TILE"), podsearch::voronoi::TILE as i64);
    assert_eq!(
        const_value(&m, "MASS_BLOCK"),
        podsearch::sensing::MASS_BLOCK as i64
    );
    assert_eq!(
        const_value(&m, "ROBOT_GROUP"),
        podsearch::shaders::ROBOT_GROUP as i64
    );
    assert_eq!(
        const_value(&m, "SWEEP_GROUP"),
        podsearch::shaders::SWEEP_GROUP as i64
    );
    assert_eq!(
        const_value(&m, "CELL_GROUP"),
        podsearch::shaders::CELL_GROUP as i64
    );
    assert_eq!(
        const_value(&m, "CAND_MAX"),
        podsearch::shaders::CAND_MAX as i64
    );
    assert_eq!(
        const_value(&m, "FIXED_ONE"),
        podsearch::grid::FIXED_SCALE as i64
    );
    let motion = module_named("motion");
    assert_eq!(
        const_value(&motion, "MOTION_TILE"),
        podsearch::shaders::MOTION_TILE as i64
    );
    assert_eq!(
        const_value(&motion, "CELL_GROUP"),
        podsearch::shaders::CELL_GROUP as i64
    );
    assert_eq!(
        const_value(&motion, "MOTION_FLUSH_BITS") as u32,
        podsearch::motion::FLUSH_BELOW.to_bits()
    );
    let geodesic = module_named("geodesic");
    assert_eq!(
        const_value(&geodesic, "TILE"),
        podsearch::voronoi::TILE as i64
    );
    assert_eq!(
        const_value(&geodesic, "OBSTACLE"),
        podsearch::voronoi::OBSTACLE as i64
    );
    assert_eq!(
        const_value(&geodesic, "NOBODY"),
        podsearch::voronoi::NOBODY as i64
    );
    assert_eq!(
        const_value(&geodesic, "UNREACHED") as u32,
        podsearch::geodesic::UNREACHED
    );
    let rate = module_named("rate");
    assert_eq!(
        const_value(&rate, "DIST_SCALE"),
        podsearch::rate::DIST_SCALE as i64
    );
    assert_eq!(
        const_value(&rate, "CELL_GROUP"),
        podsearch::shaders::CELL_GROUP as i64
    );
    // the face order of the rate and flux vectors is Rust's
    use podsearch::motion::{E, N, S, W};
    for (name, face) in [("FACE_E", E), ("FACE_W", W), ("FACE_S", S), ("FACE_N", N)] {
        assert_eq!(const_value(&motion, name), face as i64, "{name}");
    }
    // and the kernel indexes its vectors by those names, never by a swizzle
    let kernel = podsearch::shaders::MOTION;
    for swizzle in [
        "own.x", "own.y", "own.z", "own.w", "].x", "].y", "].z", "].w",
    ] {
        assert!(!kernel.contains(swizzle), "motion.wgsl uses `{swizzle}`");
    }
    // no kernel file defines them again or sizes a workgroup with a literal
    use podsearch::shaders::{GEODESIC, MOTION, RATE, RNG, SAMPLING, SENSING, VORONOI};
    for (file, src) in [
        ("rng", RNG),
        ("voronoi", VORONOI),
        ("sampling", SAMPLING),
        ("sensing", SENSING),
        ("motion", MOTION),
        ("geodesic", GEODESIC),
        ("rate", RATE),
    ] {
        for line in src.lines() {
            let t = line.trim();
            assert!(
                !t.starts_with("const "),
                "shaders/{file}.wgsl defines `{t}`: define it in Rust"
            );
            if let Some(args) = t.strip_prefix("@compute @workgroup_size(") {
                assert!(
                    !args.starts_with(|c: char| c.is_ascii_digit()),
                    "shaders/{file}.wgsl: literal workgroup size in `{t}`"
                );
            }
        }
    }
}

/// Compares a Rust layout with the WGSL struct of the same name in `module`.
#[cfg(feature = "gpu")]
fn check_layout(
    module: &naga::Module,
    l: &podsearch::backend::gpu::StructLayout,
) -> Result<(), String> {
    let (_, ty) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(l.wgsl))
        .ok_or_else(|| format!("shaders/{}.wgsl has no struct {}", l.module, l.wgsl))?;
    let naga::TypeInner::Struct { members, span } = &ty.inner else {
        return Err(format!("{} is not a struct", l.wgsl));
    };
    if *span as usize != l.size {
        return Err(format!(
            "{}: WGSL size {span}, Rust {} size {}",
            l.wgsl, l.rust, l.size
        ));
    }
    let wgsl: Vec<(String, usize)> = members
        .iter()
        .map(|m| (m.name.clone().unwrap_or_default(), m.offset as usize))
        .collect();
    let rust: Vec<(String, usize)> = l.members.iter().map(|&(n, o)| (n.to_string(), o)).collect();
    if wgsl != rust {
        return Err(format!(
            "{}: WGSL members {wgsl:?}, Rust {} {rust:?}",
            l.wgsl, l.rust
        ));
    }
    Ok(())
}

#[cfg(feature = "gpu")]
#[test]
fn every_shared_struct_has_the_wgsl_layout() {
    let layouts = podsearch::backend::gpu::layouts();
    assert!(layouts.len() >= 7);
    for l in &layouts {
        check_layout(&module_named(l.module), l).unwrap();
    }
    // and the check can fail: a moved member or a wrong size is caught
    let mut moved = layouts[0].clone();
    moved.members.swap(0, 1);
    assert!(check_layout(&module_named(moved.module), &moved).is_err());
    let mut bigger = layouts[0].clone();
    bigger.size += 4;
    assert!(check_layout(&module_named(bigger.module), &bigger).is_err());
}

#[cfg(feature = "gpu")]
#[test]
fn every_binding_is_declared_as_the_kernel_binds_it() {
    use podsearch::backend::gpu::BindingKind;
    for (name, table) in podsearch::backend::gpu::bindings() {
        let m = module_named(name);
        let globals: Vec<(u32, String, BindingKind)> = m
            .global_variables
            .iter()
            .filter_map(|(_, g)| {
                let b = g.binding.as_ref()?;
                assert_eq!(b.group, 0, "{name}: only group 0 is used");
                let kind = match g.space {
                    naga::AddressSpace::Uniform => BindingKind::Uniform,
                    naga::AddressSpace::Storage { access }
                        if access.contains(naga::StorageAccess::STORE) =>
                    {
                        BindingKind::StorageReadWrite
                    }
                    naga::AddressSpace::Storage { .. } => BindingKind::StorageRead,
                    ref s => panic!("{name}: binding {} in {s:?}", b.binding),
                };
                Some((b.binding, g.name.clone().unwrap_or_default(), kind))
            })
            .collect();
        let mut want: Vec<(u32, String, BindingKind)> = table
            .iter()
            .map(|b| (b.binding, b.name.to_string(), b.kind))
            .collect();
        let mut got = globals;
        want.sort_by_key(|b| b.0);
        got.sort_by_key(|b| b.0);
        assert_eq!(
            got, want,
            "shaders/{name}.wgsl vs its kernel's binding table"
        );
    }
}

/// The float binary operators (`+`/`-` as one class, `*` the other) of every function of
/// `module`: `(function name, has float add/sub, has float mul)`.
fn float_ops(module: &naga::Module) -> Vec<(String, bool, bool)> {
    let info = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::empty(),
    )
    .validate(module)
    .expect("validates");
    let scan = |f: &naga::Function, fi: &naga::valid::FunctionInfo| {
        let (mut add, mut mul) = (false, false);
        for (_, e) in f.expressions.iter() {
            if let naga::Expression::Binary { op, left, .. } = e {
                let float = matches!(
                    fi[*left].ty.inner_with(&module.types).scalar_kind(),
                    Some(naga::ScalarKind::Float)
                );
                use naga::BinaryOperator as B;
                add |= float && matches!(op, B::Add | B::Subtract);
                mul |= float && matches!(op, B::Multiply | B::Divide);
            }
        }
        (add, mul)
    };
    let mut v: Vec<(String, bool, bool)> = module
        .functions
        .iter()
        .map(|(h, f)| {
            let (a, m) = scan(f, &info[h]);
            (f.name.clone().unwrap_or_default(), a, m)
        })
        .collect();
    for (i, ep) in module.entry_points.iter().enumerate() {
        let (a, m) = scan(&ep.function, info.get_entry_point(i));
        v.push((ep.name.clone(), a, m));
    }
    v
}

#[test]
fn no_motion_kernel_has_a_product_that_feeds_an_addition() {
    // the exactness argument of src/motion.rs, checked on the shader itself: `flux` only
    // multiplies, `transport` only adds and subtracts, the helpers do neither, so no compiler
    // can contract a multiply-add
    let ops = float_ops(&module_named("motion"));
    for (name, add, mul) in &ops {
        match name.as_str() {
            "flux" => assert!(*mul && !*add, "flux: {ops:?}"),
            "transport" => assert!(*add && !*mul, "transport: {ops:?}"),
            _ => assert!(!*add && !*mul, "helper {name}: {ops:?}"),
        }
    }
    assert!(ops.iter().any(|o| o.0 == "flux") && ops.iter().any(|o| o.0 == "transport"));
    // and the check can fail: a kernel with a multiply-add is caught
    let src = podsearch::shaders::motion().source.replace(
        "let sent = ((own[FACE_E] + own[FACE_W])",
        "let sent = ((own[FACE_E] * own[FACE_W])",
    );
    let bad = float_ops(&parse(&src));
    assert!(bad.iter().any(|(n, a, m)| n == "transport" && *a && *m));
}
