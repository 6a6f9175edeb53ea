//! Each optimisation pass, end to end: the optimised material's shader is smaller, and its
//! render matches the unoptimised one within the pass's stated error, compared by the real
//! idiff (as the golden check does).

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::{json, Value};

fn lacquer() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_lacquer"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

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
    // The fold's error is at most half an 8-bit step of the texture (TextureStats::EPSILON / 2).
    // Two texture fetches fewer (the literal constants that replace them cost about as
    // many SPIR-V instructions as the samples did).
    let (opt, without) = check(&doc, "fold-constant-textures", "texture_samples", 0.01);
    assert_eq!((opt["texture_samples"].as_u64(), without["texture_samples"].as_u64()), (Some(0), Some(2)));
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
