//! Generated shaders validate with naga and carry only what the material uses.

use lacquer_compiler::{compile_material, BlendMode};
use lacquer_schema::*;

fn texture(name: &str, color_space: ColorSpace) -> TextureInfo {
    TextureInfo {
        name: name.into(),
        source: format!("{name}.png"),
        width: 4,
        height: 4,
        color_space,
        sampler: Sampler::default(),
        stats: None,
    }
}

fn clearcoat(material: &mut Material, factor: f32) {
    material.layers.insert(
        0,
        Layer {
            name: "clearcoat".into(),
            surface: Surface { roughness: Param::Constant(0.05), ..Default::default() },
            macro_: Macro { density: Param::Constant(factor), thickness: Param::Constant(0.0) },
            medium: Medium { albedo: Param::Constant([0.0; 3]), transmittance: Param::Constant(1.0), ..Default::default() },
            thin_film: None,
        },
    );
}

/// Texture samples of a plain one-layer material's lighting: DFG, specular, irradiance.
const LIGHTING_SAMPLES: usize = 3;

#[test]
fn constant_material_has_no_texture_bindings() {
    let m = Material { name: "gold".into(), ..Default::default() };
    let c = compile_material(&m, &[]).unwrap();
    assert!(c.textures.is_empty());
    // The lighting's samples alone: the DFG LUT, the pre-filtered environment and the
    // irradiance (the layer's functions, which the entry point calls).
    assert_eq!(c.stats.texture_samples, LIGHTING_SAMPLES, "{}", c.wgsl);
    assert!(!c.wgsl.contains(&format!("@group({})", lacquer_compiler::interface::material::GROUP)));
    // No texture: the vertex stage passes no texture coordinates.
    assert_eq!(c.features.uv_sets, [false; 4]);
    assert!(!c.wgsl.contains("out.uv0") && c.wgsl.contains("out.world_pos"), "{}", c.wgsl);
    assert!(c.stats.spirv_instructions > 100, "{:?}", c.stats);
    assert_eq!(c.blend, BlendMode::Opaque);
}

#[test]
fn each_textured_parameter_binds_its_texture_once() {
    let mut m = Material { name: "textured".into(), ..Default::default() };
    let base = m.layers.last_mut().unwrap();
    base.medium.albedo = Param::Texture(TextureBinding {
        texture: 0,
        channels: Channels::Rgb,
        factor: [1.0; 3],
        uv_set: 0,
        uv_transform: None,
    });
    // Roughness and metalness read two channels of one texture: one binding, one sample.
    base.surface.roughness =
        Param::Texture(TextureBinding { texture: 1, channels: Channels::G, factor: 1.0, uv_set: 0, uv_transform: None });
    base.medium.metalness =
        Param::Texture(TextureBinding { texture: 1, channels: Channels::B, factor: 1.0, uv_set: 0, uv_transform: None });
    base.surface.normal =
        Some(TextureBinding { texture: 2, channels: Channels::Rgb, factor: 1.0, uv_set: 0, uv_transform: None });
    let textures =
        [texture("albedo", ColorSpace::Srgb), texture("orm", ColorSpace::Linear), texture("normal", ColorSpace::Linear)];
    let c = compile_material(&m, &textures).unwrap();
    let mut bound = c.textures.clone();
    bound.sort();
    assert_eq!(bound, vec![0, 1, 2]);
    assert_eq!(c.stats.texture_samples, 3 + LIGHTING_SAMPLES, "{}", c.wgsl);
    assert!(c.wgsl.contains("perturb_normal"));
    // Every texture reads TEXCOORD_0: only it is passed to the fragment stage.
    assert_eq!(c.features.uv_sets, [true, false, false, false]);
    // The normal map reading TEXCOORD_2 instead adds that set, and only it.
    m.layers.last_mut().unwrap().surface.normal.as_mut().unwrap().uv_set = 2;
    let c = compile_material(&m, &textures).unwrap();
    assert_eq!(c.features.uv_sets, [true, false, true, false]);
    assert!(c.wgsl.contains("out.uv2 = v.uv2;") && !c.wgsl.contains("out.uv1 = v.uv1;"), "{}", c.wgsl);
}

#[test]
fn a_clearcoat_layer_adds_a_layer_evaluation() {
    let plain = Material { name: "plain".into(), ..Default::default() };
    let mut coated = plain.clone();
    clearcoat(&mut coated, 0.5);
    let a = compile_material(&plain, &[]).unwrap();
    let b = compile_material(&coated, &[]).unwrap();
    assert_eq!(a.wgsl.matches("fn prepare_layer_").count(), 1);
    assert_eq!(b.wgsl.matches("fn prepare_layer_").count(), 2);
    assert!(b.stats.naga_expressions > a.stats.naga_expressions, "{:?} vs {:?}", a.stats, b.stats);
}

#[test]
fn a_binding_to_a_missing_texture_is_an_error_naming_the_material() {
    let mut m = Material { name: "broken".into(), ..Default::default() };
    m.layers[0].surface.roughness =
        Param::Texture(TextureBinding { texture: 7, channels: Channels::G, factor: 1.0, uv_set: 0, uv_transform: None });
    let err = compile_material(&m, &[]).unwrap_err().to_string();
    assert!(err.contains("broken") && err.contains("texture 7"), "{err}");
}

#[test]
fn non_finite_constants_are_refused() {
    let mut m = Material { name: "nan".into(), ..Default::default() };
    m.layers[0].surface.roughness = Param::Constant(f32::NAN);
    let err = compile_material(&m, &[]).unwrap_err().to_string();
    assert!(err.contains("nan") && err.contains("non-finite"), "{err}");
}

#[test]
fn blend_and_mask_modes_shape_the_output() {
    let mut m = Material { name: "glassy".into(), alpha: AlphaMode::Blend, ..Default::default() };
    m.layers[0].macro_.density = Param::Constant(0.3);
    let c = compile_material(&m, &[]).unwrap();
    assert_eq!(c.blend, BlendMode::PremultipliedAlpha);
    m.alpha = AlphaMode::Mask { cutoff: 0.5 };
    let c = compile_material(&m, &[]).unwrap();
    assert!(c.wgsl.contains("discard"));
    assert_eq!(c.blend, BlendMode::Opaque);
}

#[test]
fn sheen_code_is_emitted_only_for_materials_with_sheen() {
    let plain = Material { name: "plain".into(), ..Default::default() };
    let mut velvet = plain.clone();
    velvet.layers[0].medium.sheen = Sheen { color: Param::Constant([0.8, 0.2, 0.3]), roughness: Param::Constant(0.5) };
    let a = compile_material(&plain, &[]).unwrap();
    let b = compile_material(&velvet, &[]).unwrap();
    assert!(!a.wgsl.contains("d_charlie") && !a.features.sheen);
    assert!(b.wgsl.contains("d_charlie") && b.features.sheen);
    assert!(b.stats.spirv_instructions > a.stats.spirv_instructions, "{:?} vs {:?}", a.stats, b.stats);
}

#[test]
fn anisotropy_code_is_emitted_only_for_anisotropic_materials() {
    let plain = Material { name: "plain".into(), ..Default::default() };
    let mut brushed = plain.clone();
    brushed.layers[0].surface.anisotropy = Anisotropy { strength: Param::Constant(0.8), rotation: 0.5, direction: None };
    let a = compile_material(&plain, &[]).unwrap();
    let b = compile_material(&brushed, &[]).unwrap();
    assert!(!a.wgsl.contains("d_ggx_anisotropic") && !a.features.anisotropy);
    assert!(b.wgsl.contains("d_ggx_anisotropic") && b.features.anisotropy);
    assert!(b.stats.spirv_instructions > a.stats.spirv_instructions);
}

/// A material that turns on exactly the features asked for.
fn with_features(sheen: bool, anisotropy: bool, thin_film: bool, diffuse_transmission: bool, refraction: bool) -> Material {
    let mut m = Material { name: "features".into(), ..Default::default() };
    let l = &mut m.layers[0];
    if sheen {
        l.medium.sheen = Sheen { color: Param::Constant([0.5; 3]), roughness: Param::Constant(0.4) };
    }
    if anisotropy {
        l.surface.anisotropy.strength = Param::Constant(0.5);
    }
    if thin_film {
        l.thin_film = Some(ThinFilm { intensity: Param::Constant(1.0), ..Default::default() });
    }
    if diffuse_transmission {
        l.medium.diffuse_transmission = Param::Constant(0.5);
    }
    if refraction {
        l.medium.transmittance = Param::Constant(1.0);
        l.macro_.thickness = Param::Constant(0.1);
    }
    m
}

#[test]
fn every_feature_set_generates_valid_wgsl() {
    for bits in 0..32u32 {
        let on = |b: u32| bits & (1 << b) != 0;
        let m = with_features(on(0), on(1), on(2), on(3), on(4));
        let c = compile_material(&m, &[]).unwrap_or_else(|e| panic!("feature set {bits:05b}: {e}"));
        let f = c.features;
        assert_eq!(
            (f.sheen, f.anisotropy, f.thin_film, f.diffuse_transmission, f.refraction),
            (on(0), on(1), on(2), on(3), on(4)),
            "feature set {bits:05b}"
        );
    }
}

#[test]
fn the_shader_and_the_lut_agree_on_the_film_thickness_range() {
    let expected = format!("const THIN_FILM_MAX_NM: f32 = {:?};", lacquer_compiler::thin_film::THICKNESS_MAX_NM);
    assert!(lacquer_compiler::PRELUDE.contains(&expected), "the prelude lacks `{expected}`");
}

#[test]
fn hidden_layers_stay_when_the_substrate_holds_the_coverage() {
    use lacquer_compiler::passes::{remove_hidden_layers, Context, Plan};
    let cx = Context { textures: &[], lights: true, positional_lights: true };
    let mut m = Material { name: "masked".into(), alpha: AlphaMode::Mask { cutoff: 0.5 }, ..Default::default() };
    m.layers.insert(0, Layer { name: "paint".into(), ..Default::default() });
    assert!(!remove_hidden_layers(&mut Plan::everything(&m), &cx), "a masked material keeps its cut-out substrate");
    m.alpha = AlphaMode::Opaque;
    let mut plan = Plan::everything(&m);
    assert!(remove_hidden_layers(&mut plan, &cx));
    assert_eq!((plan.material.layers.len(), plan.layers.len()), (1, 1));
    assert!(!plan.layers[0].refraction, "the new substrate refracts nothing below it");
}

#[test]
fn specular_strength_scales_the_capped_f0() {
    // KHR_materials_specular: min(F0(ior) * colour, 1) * strength. With ior 3 (F0 0.25) and
    // colour 8 the cap holds, and strength 0.5 halves it.
    let mut m = Material { name: "specular".into(), ..Default::default() };
    m.layers[0].medium.specular = Specular { ior: 3.0, color: Param::Constant([8.0; 3]), strength: Param::Constant(0.5) };
    // Unoptimised, the value is assigned to the layer's inputs; optimised, it is written
    // into the layer's functions.
    let options = lacquer_compiler::CompileOptions { optimize: false, ..Default::default() };
    let c = lacquer_compiler::compile_material_for(&m, &[], &options, lacquer_compiler::Constants::Inline).unwrap();
    assert!(
        c.wgsl.contains("l0.f0_dielectric = vec3f(0.5, 0.5, 0.5);"),
        "{}",
        c.wgsl.lines().find(|l| l.contains("f0_dielectric =")).unwrap_or("")
    );
    let c = compile_material(&m, &[]).unwrap();
    assert!(c.wgsl.contains("mix((vec3f(0.5, 0.5, 0.5)),"), "{}", c.wgsl.lines().find(|l| l.contains("s.f0 =")).unwrap_or(""));
}

#[test]
fn a_scene_without_lights_has_no_light_loop() {
    let m = Material { name: "unlit".into(), ..Default::default() };
    let lit = lacquer_compiler::compile_material(&m, &[]).unwrap();
    let options = lacquer_compiler::CompileOptions { lights: false, ..Default::default() };
    let unlit = lacquer_compiler::compile_material_for(&m, &[], &options, lacquer_compiler::Constants::Inline).unwrap();
    assert!(unlit.passes.contains(&"no-lights-no-light-loop"));
    assert!(lit.wgsl.contains("light_sample(li") && !unlit.wgsl.contains("light_sample(li"));
    assert!(unlit.stats.fragment_instructions < lit.stats.fragment_instructions);
}

#[test]
fn thick_layers_bend_what_lies_below_even_through_a_layer_of_ior_1() {
    // Below a coat of IOR 1.5, a spacer of IOR 1 is an interface of relative IOR 1/1.5: it
    // bends the view back, with or without the passes (both layers too thick to skip it).
    let layer = |name: &str, ior: f32| Layer {
        name: name.into(),
        macro_: Macro { density: Param::Constant(1.0), thickness: Param::Constant(0.5) },
        medium: Medium {
            transmittance: Param::Constant(1.0),
            specular: Specular { ior, ..Default::default() },
            ..Default::default()
        },
        ..Default::default()
    };
    let mut m = Material { name: "stack".into(), ..Default::default() };
    m.layers.insert(0, layer("spacer", 1.0));
    m.layers.insert(0, layer("coat", 1.5));
    let c = compile_material(&m, &[]).unwrap();
    assert_eq!(c.wgsl.matches("= refract_into(v").count(), 2, "{}", c.wgsl);
    // A coat that covers nothing bends nothing, and the spacer of IOR 1 under it is then
    // an interface of relative IOR 1: no bend at all.
    m.layers[0].macro_.density = Param::Constant(0.0);
    let options = lacquer_compiler::CompileOptions { optimize: false, ..Default::default() };
    let c = lacquer_compiler::compile_material_for(&m, &[], &options, lacquer_compiler::Constants::Inline).unwrap();
    assert_eq!(c.wgsl.matches("= refract_into(v").count(), 0, "{}", c.wgsl);
}

#[test]
fn variant_hashes_are_fnv_1a_of_the_documented_key() {
    // Pinned: a change to the hash or to the key's serialisation changes every `compile`
    // output's variants, and must be noticed.
    let wgsl = "@fragment fn fs_main() -> @location(0) vec4f { return vec4f(1.0); }";
    assert_eq!(lacquer_compiler::variant_hash(wgsl, BlendMode::DualSource, true), 0x108d_21a8_3a8a_315a);
    // Each part of the key counts.
    let h = |w: &str, b, d| lacquer_compiler::variant_hash(w, b, d);
    let all = [
        h(wgsl, BlendMode::DualSource, true),
        h(wgsl, BlendMode::DualSource, false),
        h(wgsl, BlendMode::Opaque, true),
        h("", BlendMode::DualSource, true),
    ];
    assert_eq!(all.iter().collect::<std::collections::BTreeSet<_>>().len(), 4, "{all:x?}");
    // The blend path's name in the key is the one `compile`'s JSON prints.
    for b in [BlendMode::Opaque, BlendMode::PremultipliedAlpha, BlendMode::DualSource, BlendMode::Refraction] {
        assert_eq!(serde_json::to_value(b).unwrap(), b.name());
    }
}
