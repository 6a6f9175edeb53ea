//! Each optimisation pass, end to end: the optimised material's shader is smaller, and its
//! render matches the unoptimised one within the pass's stated error, compared by the real
//! idiff (as the golden check does).

mod common;
use common::lacquer;
use std::path::{Path, PathBuf};

use serde_json::{json, Value};

/// A native material document with one material, in `dir`.
fn document(dir: &Path, material: Value, textures: Value) -> PathBuf {
    let path = dir.join("material.json");
    let doc = json!({"version": 1, "materials": [material], "textures": textures});
    std::fs::write(&path, serde_json::to_string_pretty(&doc).unwrap()).unwrap();
    path
}

/// `lacquer compile`'s statistics of the document's material, with every pass or with
/// every pass but `skip`.
fn stats(doc: &Path, skip: Option<&str>) -> Value {
    stats_with(doc, skip, &[])
}

fn stats_with(doc: &Path, skip: Option<&str>, extra: &[&str]) -> Value {
    let out = doc.parent().unwrap().join(if skip.is_none() { "shader-opt" } else { "shader-skip" });
    let mut c = lacquer();
    c.arg("compile").arg(doc).arg("--out").arg(&out).args(extra);
    if let Some(pass) = skip {
        c.args(["--skip-pass", pass]);
    }
    let o = c.output().unwrap();
    assert!(o.status.success(), "compile: {}", String::from_utf8_lossy(&o.stderr));
    let all: Value = serde_json::from_str(&std::fs::read_to_string(out.join("stats.json")).unwrap()).unwrap();
    all[0].clone()
}

fn render(doc: &Path, skip: Option<&str>, extra: &[&str]) -> PathBuf {
    let out = doc.parent().unwrap().join(if skip.is_none() { "frames-opt" } else { "frames-skip" });
    let mut c = lacquer();
    c.arg("render").arg(doc).args(["--turntable", "4", "--frames", "1", "--size", "96x96", "--out"]).arg(&out);
    c.args(extra);
    if let Some(pass) = skip {
        c.args(["--skip-pass", pass]);
    }
    let o = c.output().unwrap();
    assert!(o.status.success(), "render: {}", String::from_utf8_lossy(&o.stderr));
    out.join("frame_0001.exr")
}

/// idiff's verdict on two frames with `-fail` at `tolerance` (absolute, any pixel).
fn idiff_passes(a: &Path, b: &Path, tolerance: f32) -> (bool, String) {
    idiff_within(a, b, tolerance, 0.0, tolerance)
}

/// idiff's verdict through `lacquer golden diff`: at most `percent` % of the pixels differ
/// by more than `fail`, and none by more than `hard`.
fn idiff_within(a: &Path, b: &Path, fail: f32, percent: f32, hard: f32) -> (bool, String) {
    let o = lacquer()
        .args(["golden", "diff"])
        .arg(a)
        .arg(b)
        .args(["--fail", &fail.to_string(), "--failpercent", &percent.to_string(), "--hardfail", &hard.to_string()])
        .output()
        .unwrap();
    // 0 all within `fail`; 1 (warning) some over `fail` but no more than `percent` % and
    // none over `hard`; 2 failure; anything else (6: no idiff) is an error.
    let ok = match o.status.code() {
        Some(0) => true,
        Some(1) => percent > 0.0,
        Some(2) => false,
        code => panic!("golden diff exited with {code:?}: {}", String::from_utf8_lossy(&o.stderr)),
    };
    (ok, String::from_utf8_lossy(&o.stdout).into_owned())
}

/// The pass ran, the shader with it is smaller in `measure` (a field of `compile`'s
/// statistics) than with every pass but it, and the two pictures are within `tolerance`.
fn check(doc: &Path, pass: &str, measure: &str, tolerance: f32) -> (Value, Value) {
    check_with(doc, pass, measure, tolerance, &[])
}

fn check_with(doc: &Path, pass: &str, measure: &str, tolerance: f32, render_args: &[&str]) -> (Value, Value) {
    check_within(doc, pass, Some(measure), (tolerance, 0.0, tolerance), render_args)
}

/// As `check`, with idiff's (fail, failpercent, hardfail) and no size check without a
/// measure.
fn check_within(
    doc: &Path,
    pass: &str,
    measure: Option<&str>,
    (fail, percent, hard): (f32, f32, f32),
    render_args: &[&str],
) -> (Value, Value) {
    let (opt, without) = (stats(doc, None), stats(doc, Some(pass)));
    let applied: Vec<String> = serde_json::from_value(opt["passes"].clone()).unwrap();
    assert!(applied.iter().any(|p| p == pass), "{pass} did not run: {applied:?}");
    let skipped: Vec<String> = serde_json::from_value(without["passes"].clone()).unwrap();
    assert!(!skipped.iter().any(|p| p == pass), "--skip-pass {pass} still ran it");
    if let Some(measure) = measure {
        let (o, n) = (opt[measure].as_u64().unwrap(), without[measure].as_u64().unwrap());
        assert!(o < n, "{pass}: {measure} {o} with the pass vs {n} without");
    }
    let (same, report) =
        idiff_within(&render(doc, None, render_args), &render(doc, Some(pass), render_args), fail, percent, hard);
    assert!(same, "{pass}: renders with and without the pass differ beyond {fail} ({percent} %, hard {hard}):\n{report}");
    (opt, without)
}

/// The largest absolute difference idiff reports between the renders with and without
/// `pass` (for the approximate passes, whose tolerance is a measurement).
fn max_error(doc: &Path, pass: &str) -> f32 {
    // A zero tolerance makes idiff print its statistics.
    let (_, report) = idiff_passes(&render(doc, None, &[]), &render(doc, Some(pass), &[]), 0.0);
    report
        .lines()
        .find_map(|l| {
            l.trim()
                .strip_prefix("Max error")
                .map(|r| r.trim_start_matches([' ', '=']).split_whitespace().next().unwrap().parse::<f32>().unwrap())
        })
        .unwrap_or_else(|| panic!("no max error in idiff's report:\n{report}"))
}

fn base(albedo: Value) -> Value {
    json!({"name": "base", "surface": {"roughness": 0.4}, "medium": {"albedo": albedo}})
}

#[test]
fn fold_constant_textures() {
    let dir = tempfile::tempdir().unwrap();
    // A constant sRGB colour texture and a constant data texture.
    image::RgbaImage::from_pixel(8, 8, image::Rgba([200, 120, 40, 255])).save(dir.path().join("albedo.png")).unwrap();
    image::RgbaImage::from_pixel(8, 8, image::Rgba([0, 90, 0, 255])).save(dir.path().join("rough.png")).unwrap();
    let texture = |name: &str, space: &str| json!({"name": name, "source": format!("{name}.png"), "width": 0, "height": 0, "color_space": space});
    let mut layer = base(json!({"texture": 0, "channels": "rgb", "factor": [1.0, 0.9, 0.8]}));
    layer["surface"]["roughness"] = json!({"texture": 1, "channels": "g", "factor": 1.0});
    let doc = document(
        dir.path(),
        json!({"name": "constant textures", "layers": [layer]}),
        json!([texture("albedo", "srgb"), texture("rough", "linear")]),
    );
    // The fold is exact in the parameter (see the next test); the render without it reads
    // the texels through a half-float texture. Two texture fetches fewer (the literal
    // constants that replace them cost about as many SPIR-V instructions as the samples did).
    let (opt, without) = check(&doc, "fold-constant-textures", "texture_samples", 0.01);
    // Both materials' lighting samples the same; the fold takes away its two samples.
    let samples = |s: &Value| s["texture_samples"].as_u64().unwrap();
    assert_eq!((samples(&without) - samples(&opt), opt["textures"].as_array().map(Vec::len)), (2, Some(0)));
}

#[test]
fn constant_textures_are_decided_on_their_codes_and_folded_exactly() {
    use lacquer_compiler::{compile_material_for, CompileOptions, Constants};
    let dir = tempfile::tempdir().unwrap();
    let halves = |a: u8, b: u8| image::RgbaImage::from_fn(8, 8, |x, _| image::Rgba([if x < 4 { a } else { b }; 4]));
    // sRGB codes 10 and 11: 0.0003 apart once decoded (under a tolerance of one 8-bit
    // step), one code apart as stored. Linear codes 200 and 201: one step apart.
    halves(10, 11).save(dir.path().join("dark.png")).unwrap();
    halves(200, 201).save(dir.path().join("bright.png")).unwrap();
    image::RgbaImage::from_pixel(8, 8, image::Rgba([200, 120, 40, 255])).save(dir.path().join("flat.png")).unwrap();
    // Every code, for the bound on the unfolded render's half-float texels.
    image::RgbaImage::from_fn(256, 1, |x, _| image::Rgba([x as u8; 4])).save(dir.path().join("ramp.png")).unwrap();
    let texture = |name: &str, space: &str| json!({"name": name, "source": format!("{name}.png"), "width": 0, "height": 0, "color_space": space});
    let albedo = |t: usize| base(json!({"texture": t, "channels": "rgb", "factor": [1.0, 0.9, 0.8]}));
    let mut rough = base(json!([0.5, 0.5, 0.5]));
    rough["surface"]["roughness"] = json!({"texture": 1, "channels": "g", "factor": 0.5});
    let mut ramp = albedo(3);
    ramp["surface"]["roughness"] = json!({"texture": 4, "channels": "r", "factor": 1.0});
    let doc = dir.path().join("material.json");
    let materials = json!([
        {"name": "dark", "layers": [albedo(0)]},
        {"name": "bright", "layers": [rough]},
        {"name": "flat", "layers": [albedo(2)]},
        {"name": "ramp", "layers": [ramp]},
    ]);
    let textures = json!([
        texture("dark", "srgb"),
        texture("bright", "linear"),
        texture("flat", "srgb"),
        texture("ramp", "srgb"),
        texture("ramp", "linear"),
    ]);
    std::fs::write(&doc, serde_json::to_string(&json!({"version": 1, "materials": materials, "textures": textures})).unwrap())
        .unwrap();
    let scene = lacquer_importer::load(&doc, &Default::default()).unwrap();
    let infos: Vec<_> = scene.textures.iter().map(|t| t.info.clone()).collect();
    let compile =
        |m: usize| compile_material_for(&scene.materials[m], &infos, &CompileOptions::default(), Constants::Inline).unwrap();
    for (m, t) in [(0, 0), (1, 1)] {
        let stats = infos[t].stats.unwrap();
        assert!(!stats.constant, "{}: {stats:?}", infos[t].name);
        let c = compile(m);
        assert!(!c.passes.contains(&"fold-constant-textures") && c.textures == [t], "{}: {:?}", c.name, c.passes);
    }
    // Exactly constant: folded to factor times the decoded texel.
    assert!(infos[2].stats.unwrap().constant);
    let c = compile(2);
    assert!(c.passes.contains(&"fold-constant-textures") && c.textures.is_empty(), "{:?}", c.passes);
    let texel = scene.textures[2].pixels.get(0);
    let folded = format!("vec3f({:?}, {:?}, {:?})", texel[0], 0.9 * texel[1], 0.8 * texel[2]);
    assert!(c.wgsl.contains(&folded), "{folded} not in the shader");
    // The render without the fold reads every 8-bit code as it is stored (an 8-bit texture
    // on the GPU, sRGB decoded by the sampler), the same code the folded constant decodes.
    for (t, srgb) in [(3, true), (4, false)] {
        let lacquer_schema::Texels::Rgba8 { codes, srgb: s } = &scene.textures[t].pixels else {
            panic!("{}: not kept 8-bit", infos[t].name)
        };
        assert_eq!((codes.len(), *s), (256, srgb), "{}", infos[t].name);
        for (code, c) in codes.iter().enumerate() {
            assert_eq!(c[0] as usize, code, "{}", infos[t].name);
        }
    }
}

#[test]
fn remove_transparent_layers() {
    let dir = tempfile::tempdir().unwrap();
    let ghost = json!({"name": "ghost coat", "surface": {"roughness": 0.05}, "macro": {"density": 0.0, "thickness": 0.0},
                       "medium": {"albedo": [0, 0, 0], "transmittance": 1.0}});
    let doc = document(dir.path(), json!({"name": "ghost", "layers": [ghost, base(json!([0.6, 0.2, 0.1]))]}), json!([]));
    // Exact: a thin layer of density 0 contributes nothing and passes everything.
    check(&doc, "remove-transparent-layers", "fragment_instructions", 1e-3);
}

#[test]
fn remove_hidden_layers() {
    let dir = tempfile::tempdir().unwrap();
    let paint = json!({"name": "opaque paint", "surface": {"roughness": 0.3},
                       "medium": {"albedo": [0.1, 0.3, 0.7]}});
    let doc =
        document(dir.path(), json!({"name": "painted over", "layers": [paint, base(json!([0.9, 0.9, 0.1]))]}), json!([]));
    // Exact: an opaque layer that passes no light hides what is under it.
    check(&doc, "remove-hidden-layers", "fragment_instructions", 1e-3);
}

fn dir_of(doc: &Path) -> &Path {
    doc.parent().unwrap()
}

fn coat(extra: Value) -> Value {
    let mut c = json!({"name": "coat", "surface": {"roughness": 0.1}, "macro": {"density": 1.0, "thickness": 0.05},
                       "medium": {"albedo": [0.4, 0.4, 0.4], "transmittance": 1.0}});
    merge(&mut c, extra);
    c
}

fn merge(a: &mut Value, b: Value) {
    match (a, b) {
        (Value::Object(a), Value::Object(b)) => {
            for (k, v) in b {
                merge(a.entry(k).or_insert(Value::Null), v);
            }
        }
        (a, b) => *a = b,
    }
}

fn one_material(dir: &Path, name: &str, layers: Vec<Value>, extra: Value) -> PathBuf {
    let mut m = json!({"name": name, "layers": layers});
    merge(&mut m, extra);
    document(dir, m, json!([]))
}

#[test]
fn monochrome_specular_single_channel() {
    let dir = tempfile::tempdir().unwrap();
    // Grey glass, blended: one channel of transmission, the hardware blend instead of
    // dual-source. Exact.
    let glass =
        json!({"name": "glass", "surface": {"roughness": 0.1}, "medium": {"albedo": [0.0, 0.0, 0.0], "transmittance": 0.7}});
    let doc = one_material(dir.path(), "grey glass", vec![glass], json!({"alpha": {"mode": "blend"}}));
    // Scalar and vector operations count the same in SPIR-V: what shrinks is their width
    // (the talk's VGPRs) and the blend.
    let (opt, without) = check_within(&doc, "monochrome-specular-single-channel", None, (2e-3, 0.0, 2e-3), &[]);
    assert_eq!(opt["blend"], json!("premultiplied_alpha"));
    assert_ne!(without["blend"], json!("premultiplied_alpha"), "{without}");
    let shader = |dir: &str| std::fs::read_to_string(dir_of(&doc).join(dir).join("000_grey_glass.wgsl")).unwrap();
    assert!(shader("shader-opt").contains("alias Transmission = f32;"));
    assert!(shader("shader-skip").contains("alias Transmission = vec3f;"));
}

#[test]
fn transmission_one_no_diffuse() {
    let dir = tempfile::tempdir().unwrap();
    // A clear coat of transmittance 1 has no diffuse, whatever its albedo. Exact at 1.
    let doc = one_material(dir.path(), "clear coat", vec![coat(json!({})), base(json!([0.6, 0.2, 0.1]))], json!({}));
    check(&doc, "transmission-one-no-diffuse", "fragment_instructions", 1e-3);
}

#[test]
fn thin_layer_no_refraction() {
    let dir = tempfile::tempdir().unwrap();
    // A coat of thickness 0.05 (under THIN_LAYER) does not bend the base's view; the base
    // is then shaded at the outside angle. Measured: the largest difference is at the
    // grazing rim, where the refracted cosine differs most.
    let doc = one_material(dir.path(), "thin coat", vec![coat(json!({})), base(json!([0.6, 0.2, 0.1]))], json!({}));
    // Measured: at most 3 % of the pixels differ by more than 0.03, none by more than 0.6
    // (the highlight, at 5.7, moves by 9 %).
    check_within(&doc, "thin-layer-no-refraction", Some("fragment_instructions"), (0.03, 3.0, 0.6), &[]);
    let err = max_error(&doc, "thin-layer-no-refraction");
    assert!(err > 0.0 && err < 0.6, "thin-layer-no-refraction: max error {err}");
}

#[test]
fn rough_bottom_no_specular() {
    let dir = tempfile::tempdir().unwrap();
    // A dielectric substrate at roughness 0.9 (ROUGH_SPECULAR): its direct specular in
    // closed form at alpha = 1.
    let mut rough = base(json!([0.5, 0.5, 0.5]));
    rough["surface"]["roughness"] = json!(0.9);
    let doc = one_material(dir.path(), "rough plaster", vec![rough], json!({}));
    check(&doc, "rough-bottom-no-specular", "fragment_instructions", 0.05);
    // Measured 0.009 on a highlight of 1.37 (README).
    let err = max_error(&doc, "rough-bottom-no-specular");
    assert!(err < 0.02, "rough-bottom-no-specular: max error {err}");
}

#[test]
fn no_scattering_no_blur() {
    let dir = tempfile::tempdir().unwrap();
    // Layers that do not scatter blur nothing below them. Exact.
    let doc = one_material(dir.path(), "clear over base", vec![coat(json!({})), base(json!([0.6, 0.2, 0.1]))], json!({}));
    check(&doc, "no-scattering-no-blur", "fragment_instructions", 1e-3);
    // A smooth refracting glass that does not scatter reads the refracted scene at mip 0
    // (SMOOTH_REFRACTION): the footprint's level of detail is not computed.
    let glass = json!({"name": "glass", "surface": {"roughness": 0.02}, "macro": {"density": 1.0, "thickness": 0.5},
                       "medium": {"albedo": [0.0, 0.0, 0.0], "transmittance": 1.0}});
    let doc = one_material(dir.path(), "clear glass", vec![glass], json!({}));
    let (opt, without) = check(&doc, "no-scattering-no-blur", "fragment_instructions", 1e-3);
    assert_eq!(opt["blend"], json!("refraction"));
    let shader = |dir: &str| std::fs::read_to_string(dir_of(&doc).join(dir).join("000_clear_glass.wgsl")).unwrap();
    assert!(!shader("shader-opt").contains("let footprint") && shader("shader-skip").contains("let footprint"), "{without}");
}

#[test]
fn black_albedo_no_diffuse() {
    let dir = tempfile::tempdir().unwrap();
    // A black, half-transmitting tint: no diffuse lobe. Exact (albedo 0).
    let tint = coat(json!({"medium": {"albedo": [0.0, 0.0, 0.0], "transmittance": 0.5}}));
    let doc = one_material(dir.path(), "smoked coat", vec![tint, base(json!([0.6, 0.2, 0.1]))], json!({}));
    check(&doc, "black-albedo-no-diffuse", "fragment_instructions", 1e-3);
}

#[test]
fn feature_passes_are_exact() {
    let dir = tempfile::tempdir().unwrap();
    let doc = one_material(dir.path(), "plain", vec![base(json!([0.6, 0.2, 0.1]))], json!({}));
    for pass in [
        "no-sheen",
        "no-thin-film",
        "no-diffuse-transmission",
        "full-density-no-coverage",
        "inline-constant-inputs",
        "directional-lights-only",
    ] {
        check(&doc, pass, "fragment_instructions", 1e-3);
    }
    // Exact in exact arithmetic; in floats the anisotropic lobe at strength 0 differs
    // from the isotropic one in a few pixels by up to 0.7 %.
    check_within(&doc, "isotropic-no-anisotropy", Some("fragment_instructions"), (1e-3, 0.1, 1e-2), &[]);
}

#[test]
fn no_lights_no_light_loop() {
    let dir = tempfile::tempdir().unwrap();
    // Lit by the environment alone: no light loop. Exact.
    let doc = one_material(dir.path(), "unlit", vec![base(json!([0.6, 0.2, 0.1]))], json!({}));
    let (with, without) = (
        stats_with(&doc, None, &["--no-default-light"]),
        stats_with(&doc, Some("no-lights-no-light-loop"), &["--no-default-light"]),
    );
    assert!(with["passes"].as_array().unwrap().contains(&json!("no-lights-no-light-loop")), "{with}");
    assert!(with["fragment_instructions"].as_u64() < without["fragment_instructions"].as_u64());
    let a = render(&doc, None, &["--no-default-light"]);
    let b = render(&doc, Some("no-lights-no-light-loop"), &["--no-default-light"]);
    let (same, report) = idiff_passes(&a, &b, 1e-3);
    assert!(same, "{report}");
}

#[test]
fn opaque_medium_no_transmission() {
    let dir = tempfile::tempdir().unwrap();
    // Paint over half the base (density 0.5) whose medium passes nothing: only what it
    // does not cover reaches the base. Exact.
    let paint = json!({"name": "half paint", "surface": {"roughness": 0.3}, "macro": {"density": 0.5},
                       "medium": {"albedo": [0.1, 0.3, 0.7], "transmittance": 0.0}});
    let doc = one_material(dir.path(), "half painted", vec![paint, base(json!([0.9, 0.9, 0.1]))], json!({}));
    check(&doc, "opaque-medium-no-transmission", "fragment_instructions", 1e-3);
}

#[test]
fn no_absorption() {
    let dir = tempfile::tempdir().unwrap();
    // A clear coat with no absorption distance: no Beer-Lambert term. Exact.
    let doc = one_material(dir.path(), "clear coat", vec![coat(json!({})), base(json!([0.6, 0.2, 0.1]))], json!({}));
    check(&doc, "no-absorption", "fragment_instructions", 1e-3);
}

#[test]
fn no_normal_map_no_tangents() {
    let dir = tempfile::tempdir().unwrap();
    // No normal map and no anisotropy: the vertex stage passes no tangent frame. Exact.
    let doc = one_material(dir.path(), "plain", vec![base(json!([0.6, 0.2, 0.1]))], json!({}));
    check(&doc, "no-normal-map-no-tangents", "spirv_instructions", 1e-3);
}

/// A texture of measured statistics that no pass can fold or take as black, grey or in
/// any one range.
fn varying_texture(color_space: lacquer_schema::ColorSpace) -> lacquer_schema::TextureInfo {
    lacquer_schema::TextureInfo {
        name: "varying".into(),
        source: "varying.png".into(),
        width: 8,
        height: 8,
        color_space,
        sampler: Default::default(),
        stats: Some(lacquer_schema::TextureStats {
            min: [0.2, 0.1, 0.3, 0.2],
            max: [0.8, 0.7, 0.9, 0.8],
            constant: false,
            black: false,
            monochrome: false,
        }),
    }
}

#[test]
fn no_pass_fires_where_its_feature_is_in_use() {
    use lacquer_compiler::{compile_material_for, compile_scene, CompileOptions, CompiledMaterial, Constants};
    use lacquer_schema::{ColorSpace, Material, Scene};
    let material = |name: &str, layers: Vec<Value>, extra: Value| -> Material {
        let mut m = json!({"name": name, "layers": layers});
        merge(&mut m, extra);
        serde_json::from_value(m).unwrap()
    };
    let textures = vec![varying_texture(ColorSpace::Srgb), varying_texture(ColorSpace::Linear)];
    let compile = |m: &Material| compile_material_for(m, &textures, &CompileOptions::default(), Constants::Inline).unwrap();
    let plain = || base(json!([0.6, 0.2, 0.1]));
    let with = |extra: Value| {
        let mut l = plain();
        merge(&mut l, extra);
        l
    };
    let has = |text: &'static str| move |c: &CompiledMaterial| c.wgsl.contains(text);
    type Check = Box<dyn Fn(&CompiledMaterial) -> bool>;
    // (pass, what uses the feature, the material, how its shader shows the feature). One
    // layer where a pass works per layer: it may rightly fire on another layer.
    let cases: Vec<(&str, &str, Material, Check)> = vec![
        (
            "fold-constant-textures",
            "an albedo texture whose texels differ",
            material(
                "textured",
                vec![with(json!({"medium": {"albedo": {"texture": 0, "channels": "rgb", "factor": [1.0, 1.0, 1.0]}}}))],
                json!({}),
            ),
            Box::new(|c| c.textures == [0] && c.stats.texture_samples > 0),
        ),
        (
            "remove-transparent-layers",
            "a thin coat of density 0.5",
            material("half coat", vec![coat(json!({"macro": {"density": 0.5, "thickness": 0.0}})), plain()], json!({})),
            Box::new(has("prepare_layer_1(")),
        ),
        (
            "remove-hidden-layers",
            "a dense layer that passes light (transmittance 0.5)",
            material("tinted", vec![coat(json!({"medium": {"transmittance": 0.5}})), plain()], json!({})),
            Box::new(has("prepare_layer_1(")),
        ),
        (
            "monochrome-specular-single-channel",
            "blended glass of coloured specular",
            material(
                "coloured glass",
                vec![
                    json!({"name": "glass", "surface": {"roughness": 0.1}, "medium": {"albedo": [0.0, 0.0, 0.0], "transmittance": 0.7, "specular": {"color": [1.0, 0.5, 0.2]}}}),
                ],
                json!({"alpha": {"mode": "blend"}}),
            ),
            Box::new(|c| c.features.rgb_transmission && c.wgsl.contains("alias Transmission = vec3f;")),
        ),
        (
            "transmission-one-no-diffuse",
            "transmittance 0.5",
            material("half clear", vec![with(json!({"medium": {"transmittance": 0.5}}))], json!({})),
            Box::new(|c| c.features.diffuse),
        ),
        (
            "thin-layer-no-refraction",
            "a coat 0.5 thick (over THIN_LAYER)",
            material("thick coat", vec![coat(json!({"macro": {"thickness": 0.5}})), plain()], json!({})),
            Box::new(has("refract_light(")),
        ),
        (
            "rough-bottom-no-specular",
            "a substrate of roughness 0.5",
            material("satin", vec![with(json!({"surface": {"roughness": 0.5}}))], json!({})),
            Box::new(|c| c.features.specular),
        ),
        (
            "no-scattering-no-blur",
            "a layer that scatters (0.5 over thickness 0.5)",
            material("frosted", vec![with(json!({"macro": {"thickness": 0.5}, "medium": {"scattering": 0.5}}))], json!({})),
            Box::new(has("layer_blur_0(")),
        ),
        ("black-albedo-no-diffuse", "albedo 0.6", material("red", vec![plain()], json!({})), Box::new(|c| c.features.diffuse)),
        (
            "isotropic-no-anisotropy",
            "anisotropy strength 0.5",
            material("brushed", vec![with(json!({"surface": {"anisotropy": {"strength": 0.5}}}))], json!({})),
            Box::new(|c| c.features.anisotropy),
        ),
        (
            "no-sheen",
            "a sheen colour",
            material(
                "velvet",
                vec![with(json!({"medium": {"sheen": {"color": [0.5, 0.5, 0.5], "roughness": 0.5}}}))],
                json!({}),
            ),
            Box::new(|c| c.features.sheen),
        ),
        (
            "no-thin-film",
            "a film of intensity 1",
            material("soap", vec![with(json!({"thin_film": {"intensity": 1.0}}))], json!({})),
            Box::new(|c| c.features.thin_film && c.thin_film_ior.is_some()),
        ),
        (
            "no-diffuse-transmission",
            "diffuse transmission 0.5",
            material("leaf", vec![with(json!({"medium": {"diffuse_transmission": 0.5}}))], json!({})),
            Box::new(|c| c.features.diffuse_transmission),
        ),
        (
            "opaque-medium-no-transmission",
            "transmittance 0.5",
            material("half clear", vec![with(json!({"medium": {"transmittance": 0.5}}))], json!({})),
            Box::new(|c| c.features.transmission),
        ),
        (
            "no-absorption",
            "a clear medium absorbing over distance 1",
            material(
                "tinted glass",
                vec![with(
                    json!({"medium": {"transmittance": 1.0, "absorption": {"color": [0.5, 0.8, 0.9], "distance": 1.0}}}),
                )],
                json!({}),
            ),
            Box::new(|c| c.features.absorption),
        ),
        (
            "full-density-no-coverage",
            "a blended layer of density 0.5",
            material("veil", vec![with(json!({"macro": {"density": 0.5}}))], json!({"alpha": {"mode": "blend"}})),
            Box::new(|c| c.features.coverage),
        ),
        (
            "no-normal-map-no-tangents",
            "a normal map",
            material(
                "bumpy",
                vec![with(json!({"surface": {"normal": {"texture": 1, "channels": "rgb", "factor": 1.0}}}))],
                json!({}),
            ),
            Box::new(|c| c.features.tangents),
        ),
        (
            "no-lights-no-light-loop",
            "a scene with lights (the options' default)",
            material("red", vec![plain()], json!({})),
            Box::new(|c| c.features.lights),
        ),
        (
            "directional-lights-only",
            "a scene with point lights (the options' default)",
            material("red", vec![plain()], json!({})),
            Box::new(|c| c.features.positional_lights),
        ),
    ];
    let mut named: Vec<&str> = cases.iter().map(|c| c.0).collect();
    for (pass, what, m, feature) in &cases {
        let c = compile(m);
        assert!(!c.passes.contains(pass), "{pass} fired on {what}: {:?}", c.passes);
        assert!(feature(&c), "{pass}: the shader of {what} lost the feature (passes {:?})", c.passes);
    }
    // Inlining needs a literal input: none where two blended materials share a variant
    // and read every value from their uniform.
    let blended = |albedo: Value| {
        material("glaze", vec![with(json!({"medium": {"albedo": albedo}}))], json!({"alpha": {"mode": "blend"}}))
    };
    let scene =
        Scene { materials: vec![blended(json!([0.6, 0.2, 0.1])), blended(json!([0.1, 0.2, 0.6]))], ..Default::default() };
    let compiled = compile_scene(&scene, &CompileOptions::default()).unwrap();
    let (a, b) = (&compiled.materials[0], &compiled.materials[1]);
    assert_eq!(a.variant, b.variant, "the two share a variant");
    assert!(!a.passes.contains(&"inline-constant-inputs"), "{:?}", a.passes);
    assert!(!a.features.inline_inputs && a.wgsl.contains("l0.roughness = params.v["), "inputs read from the uniform");
    named.push("inline-constant-inputs");
    // Every pass has its negative case.
    named.sort();
    let mut all: Vec<&str> = lacquer_compiler::passes::PASSES.iter().map(|p| p.name).collect();
    all.sort();
    assert_eq!(named, all);
}
