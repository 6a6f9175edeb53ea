//! The shader interface holds on both sides: every shader the renderer compiles (every
//! sample's material shaders, optimised and as the uber-shader, with and without AOVs,
//! for one and several samples per pixel; the background; the IBL kernels) is parsed by
//! naga, and each Rust uniform struct of `interface` has the size, alignment and field
//! offsets (by name) of naga's layout of the WGSL struct of the same name; every bound
//! variable sits at the group and binding the interface gives it; `VertexIn` reads the
//! vertex attributes the renderer's buffers hold.

use std::collections::BTreeSet;

use lacquer_compiler::interface::{self, material, Binding, StructLayout};
use lacquer_compiler::CompileOptions;

fn parse(source: &str) -> naga::Module {
    naga::front::wgsl::parse_str(source).unwrap_or_else(|e| panic!("{}", e.emit_to_string(source)))
}

/// Compares `layouts` with naga's layout of the structs of the same name in `module`;
/// returns the names it found, or what differs.
fn check_structs(module: &naga::Module, layouts: &[StructLayout]) -> Result<BTreeSet<&'static str>, String> {
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).map_err(|e| e.to_string())?;
    let mut found = BTreeSet::new();
    for (handle, ty) in module.types.iter() {
        let Some(name) = ty.name.as_deref() else { continue };
        let naga::TypeInner::Struct { members, .. } = &ty.inner else { continue };
        let wgsl = layouter[handle];
        let (size, align) = (wgsl.size as usize, (wgsl.alignment * 1) as usize);
        if name == material::PARAMS_STRUCT {
            // `v: array<vec4f, N>`: N values of `material::Param`.
            let stride = std::mem::size_of::<material::Param>();
            match members.as_slice() {
                [m] if m.name.as_deref() == Some("v") && m.offset == 0 => {}
                _ => return Err(format!("{name}: members {members:?}, expected one array `v` at 0")),
            }
            let naga::TypeInner::Array { stride: s, .. } = module.types[members[0].ty].inner else {
                return Err(format!("{name}.v is not an array"));
            };
            if s as usize != stride || size % stride != 0 {
                return Err(format!("{name}: stride {s}, size {size}; a value of the Rust side is {stride} bytes"));
            }
            found.insert(material::PARAMS_STRUCT);
            continue;
        }
        let Some(rust) = layouts.iter().find(|l| l.name == name) else { continue };
        if (rust.size, rust.align) != (size, align) {
            return Err(format!("{name}: Rust size {} align {}, WGSL size {size} align {align}", rust.size, rust.align));
        }
        for m in members {
            let field = m.name.as_deref().unwrap_or("");
            let wgsl_size = layouter[m.ty].size as usize;
            match rust.fields.iter().find(|f| f.name == field) {
                None => return Err(format!("{name}.{field}: in the WGSL struct, not in the Rust one")),
                Some(f) if (f.offset, f.size) != (m.offset as usize, wgsl_size) => {
                    return Err(format!(
                        "{name}.{field}: Rust offset {} size {}, WGSL offset {} size {wgsl_size}",
                        f.offset, f.size, m.offset
                    ))
                }
                Some(_) => {}
            }
        }
        if let Some(f) = rust.fields.iter().find(|f| !members.iter().any(|m| m.name.as_deref() == Some(f.name))) {
            return Err(format!("{name}.{}: in the Rust struct, not in the WGSL one", f.name));
        }
        found.insert(rust.name);
    }
    Ok(found)
}

/// The interface's bindings of a group (the material group's are checked by name); group
/// 0 is the shader's own (`group0`: the frame's, the kernels' or the shadow pass's).
fn group_bindings(group: u32, group0: &'static [Binding]) -> &'static [Binding] {
    match group {
        0 => group0,
        g if g == interface::refraction::GROUP => &interface::refraction::BINDINGS,
        _ => &[],
    }
}

/// Every bound variable is where the interface puts it: groups 0, 1 and 3 by the
/// tables, group 2's textures `t{k}` / `s{k}`, the LUT and the uniform after them.
fn check_bindings(module: &naga::Module, group0: &'static [Binding]) -> Result<(), String> {
    let kernels = group0 != &interface::frame::BINDINGS[..];
    let mut material_pairs = 0;
    let mut params = None;
    for (_, var) in module.global_variables.iter() {
        let Some(rb) = &var.binding else { continue };
        let name = var.name.as_deref().unwrap_or("");
        if rb.group == material::GROUP && !kernels {
            let expected = match name {
                "thin_film_lut" | "thin_film_sampler" => None,
                "params" => {
                    params = Some(rb.binding);
                    continue;
                }
                _ => name[1..].parse::<usize>().ok(),
            };
            let ok = match (name.chars().next(), expected) {
                (Some('t'), Some(k)) => rb.binding == material::texture(k),
                (Some('s'), Some(k)) => rb.binding == material::sampler(k),
                _ => {
                    matches!(name, "thin_film_lut" | "thin_film_sampler")
                        && rb.binding % 2 == u32::from(name.ends_with("sampler"))
                }
            };
            if !ok {
                return Err(format!("group 2 binding {} is `{name}`", rb.binding));
            }
            material_pairs = material_pairs.max(rb.binding / 2 + 1);
            continue;
        }
        match group_bindings(rb.group, group0).iter().find(|b| b.binding == rb.binding) {
            Some(b) if b.name == name => {}
            other => {
                return Err(format!("@group({}) @binding({}) is `{name}`; the interface has {other:?}", rb.group, rb.binding))
            }
        }
    }
    match params {
        Some(p) if p != material::params(material_pairs as usize) => {
            Err(format!("the material uniform at {p} after {material_pairs} pairs"))
        }
        _ => Ok(()),
    }
}

/// `VertexIn` and `ObjectIn` read the renderer's vertex and instance attributes: location,
/// name and float count.
fn check_vertex_input(module: &naga::Module) -> Result<(), String> {
    check_attributes(module, "VertexIn", &interface::VERTEX_ATTRIBUTES)?;
    check_attributes(module, "ObjectIn", &interface::INSTANCE_ATTRIBUTES)
}

fn check_attributes(module: &naga::Module, name: &str, attributes: &[interface::VertexAttribute]) -> Result<(), String> {
    let Some((_, ty)) = module.types.iter().find(|(_, t)| t.name.as_deref() == Some(name)) else { return Ok(()) };
    let naga::TypeInner::Struct { members, .. } = &ty.inner else { return Err(format!("{name} is not a struct")) };
    for m in members {
        let Some(naga::Binding::Location { location, .. }) = m.binding else {
            return Err(format!("{name}.{:?} has no location", m.name));
        };
        let components = match module.types[m.ty].inner {
            naga::TypeInner::Vector { size, .. } => size as u32,
            naga::TypeInner::Scalar(_) => 1,
            ref other => return Err(format!("{name} location {location}: {other:?}")),
        };
        let a = attributes.iter().find(|a| a.location == location);
        if a.is_none_or(|a| a.components != components || Some(a.name) != m.name.as_deref()) {
            return Err(format!("{name} location {location} ({:?}, {components} floats): the renderer's is {a:?}", m.name));
        }
    }
    for a in attributes.iter().filter(|a| a.feature.is_none()) {
        if !members
            .iter()
            .any(|m| matches!(m.binding, Some(naga::Binding::Location { location, .. }) if location == a.location))
        {
            return Err(format!("{name} lacks {} at location {}", a.name, a.location));
        }
    }
    Ok(())
}

/// Every shader the renderer compiles, named.
fn every_shader() -> Vec<(String, String)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../samples");
    let mut samples: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "glb"))
        .collect();
    samples.sort();
    assert!(samples.len() >= 16, "{samples:?}");
    let mut shaders = vec![
        ("background".to_string(), interface::background_wgsl()),
        ("IBL kernels".to_string(), interface::kernels::wgsl()),
        ("shadow".to_string(), interface::shadow_wgsl()),
    ];
    for path in samples {
        let scene = lacquer_importer::load(&path, &Default::default()).unwrap();
        for (optimize, aovs, multisampled) in
            [(true, false, true), (false, false, true), (true, true, false), (false, true, false)]
        {
            let options = CompileOptions { optimize, aovs, multisampled, ..Default::default() }.with_lights_of(&scene, true);
            let compiled = lacquer_compiler::compile_scene(&scene, &options).unwrap();
            for m in compiled.materials {
                shaders.push((
                    format!("{}: {} (optimize {optimize}, aovs {aovs}, multisampled {multisampled})", path.display(), m.name),
                    m.wgsl,
                ));
            }
        }
    }
    shaders
}

#[test]
fn every_shader_matches_the_rust_side_of_the_interface() {
    let mut found = BTreeSet::new();
    let mut refracting = 0;
    for (name, source) in every_shader() {
        let module = parse(&source);
        found.extend(check_structs(&module, &interface::STRUCTS).unwrap_or_else(|e| panic!("{name}: {e}")));
        let group0: &'static [Binding] = match name.as_str() {
            "IBL kernels" => &interface::kernels::BINDINGS,
            "shadow" => &interface::shadow::BINDINGS,
            _ => &interface::frame::BINDINGS,
        };
        check_bindings(&module, group0).unwrap_or_else(|e| panic!("{name}: {e}"));
        check_vertex_input(&module).unwrap_or_else(|e| panic!("{name}: {e}"));
        refracting += usize::from(
            module
                .global_variables
                .iter()
                .any(|(_, v)| v.binding.as_ref().is_some_and(|b| b.group == interface::refraction::GROUP)),
        );
    }
    // Every struct was met (a struct no shader declares would be checked by nothing).
    let all: BTreeSet<&str> = interface::STRUCTS.iter().map(|s| s.name).chain([material::PARAMS_STRUCT]).collect();
    assert_eq!(found, all);
    assert!(refracting > 0, "no refracting shader: the refraction group unchecked");
}

#[test]
fn a_field_on_one_side_only_is_caught() {
    let source = interface::background_wgsl();
    assert!(check_structs(&parse(&source), &interface::STRUCTS).unwrap().contains("PunctualLight"));
    // A field added to the WGSL struct only, at the end (offsets unchanged) and first.
    for extra in ["    cone: vec4f,\n    extra: vec4f,\n", "    extra: vec4f,\n    cone: vec4f,\n"] {
        let wgsl_only = source.replacen("    cone: vec4f,\n", extra, 1);
        assert_ne!(wgsl_only, source);
        let e = check_structs(&parse(&wgsl_only), &interface::STRUCTS).unwrap_err();
        assert!(e.starts_with("PunctualLight"), "{e}");
    }
    // A field the Rust side has and the WGSL struct lacks, even where the sizes agree.
    let extra = interface::Field { name: "extra", offset: 64, size: 16 };
    let fields: Vec<interface::Field> = interface::PunctualLight::LAYOUT.fields.iter().copied().chain([extra]).collect();
    let rust_only = StructLayout { fields: fields.leak(), ..interface::PunctualLight::LAYOUT };
    let e = check_structs(&parse(&source), &[rust_only]).unwrap_err();
    assert_eq!(e, "PunctualLight.extra: in the Rust struct, not in the WGSL one");
    // A field of another type, though the offsets after it stay (vec2f pads to 16 here).
    let retyped = source.replacen("    env: vec4f,\n", "    env: vec2f,\n", 1);
    assert_ne!(retyped, source);
    let e = check_structs(&parse(&retyped), &interface::STRUCTS).unwrap_err();
    assert_eq!(e, "Frame.env: Rust offset 144 size 16, WGSL offset 144 size 8");
}

#[test]
fn a_binding_out_of_place_is_caught() {
    let source = interface::background_wgsl();
    check_bindings(&parse(&source), &interface::frame::BINDINGS).unwrap();
    let moved = source.replacen("@group(0) @binding(3) var dfg_lut", "@group(0) @binding(7) var dfg_lut", 1);
    assert_ne!(moved, source);
    assert!(check_bindings(&parse(&moved), &interface::frame::BINDINGS).is_err());
}
