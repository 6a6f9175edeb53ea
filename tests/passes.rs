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

/// `lacquer compile`'s statistics of the document's material.
fn stats(doc: &Path, optimize: bool) -> Value {
    let out = doc.parent().unwrap().join(if optimize { "shader-opt" } else { "shader-naive" });
    let mut c = lacquer();
    c.arg("compile").arg(doc).arg("--out").arg(&out);
    if !optimize {
        c.arg("--no-optimize");
    }
    let o = c.output().unwrap();
    assert!(o.status.success(), "compile: {}", String::from_utf8_lossy(&o.stderr));
    let all: Value = serde_json::from_str(&std::fs::read_to_string(out.join("stats.json")).unwrap()).unwrap();
    all[0].clone()
}

fn render(doc: &Path, optimize: bool) -> PathBuf {
    let out = doc.parent().unwrap().join(if optimize { "frames-opt" } else { "frames-naive" });
    let mut c = lacquer();
    c.arg("render").arg(doc).args(["--turntable", "4", "--frames", "1", "--size", "96x96", "--out"]).arg(&out);
    if !optimize {
        c.arg("--no-optimize");
    }
    let o = c.output().unwrap();
    assert!(o.status.success(), "render: {}", String::from_utf8_lossy(&o.stderr));
    out.join("frame_0001.exr")
}

/// idiff's verdict on two frames with `-fail` at `tolerance` (absolute, any pixel).
fn idiff_passes(a: &Path, b: &Path, tolerance: f32) -> (bool, String) {
    let o = Command::new("idiff")
        .args(["-a", "-abs", "-fail", &tolerance.to_string(), "-failpercent", "0"])
        .arg(a)
        .arg(b)
        .output()
        .expect("idiff (openimageio-tools; scripts/setup installs it)");
    (o.status.code() == Some(0), String::from_utf8_lossy(&o.stdout).into_owned())
}

/// The pass ran, the shader shrank in `measure` (a field of `compile`'s statistics), and
/// the picture stayed within `tolerance`.
fn check(doc: &Path, pass: &str, measure: &str, tolerance: f32) -> (Value, Value) {
    let (opt, naive) = (stats(doc, true), stats(doc, false));
    let applied: Vec<String> = serde_json::from_value(opt["passes"].clone()).unwrap();
    assert!(applied.iter().any(|p| p == pass), "{pass} did not run: {applied:?}");
    assert_eq!(naive["passes"], json!([]));
    let (o, n) = (opt[measure].as_u64().unwrap(), naive[measure].as_u64().unwrap());
    assert!(o < n, "{pass}: {measure} {o} optimised vs {n} naive");
    let (same, report) = idiff_passes(&render(doc, true), &render(doc, false), tolerance);
    assert!(same, "{pass}: optimised and naive renders differ beyond {tolerance}:\n{report}");
    (opt, naive)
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
    let (opt, naive) = check(&doc, "fold-constant-textures", "texture_samples", 0.01);
    assert_eq!((opt["texture_samples"].as_u64(), naive["texture_samples"].as_u64()), (Some(0), Some(2)));
}

#[test]
fn remove_transparent_layers() {
    let dir = tempfile::tempdir().unwrap();
    let ghost = json!({"name": "ghost coat", "surface": {"roughness": 0.05}, "macro": {"density": 0.0, "thickness": 0.0},
                       "medium": {"albedo": [0, 0, 0], "transmittance": 1.0}});
    let doc = document(dir.path(), json!({"name": "ghost", "layers": [ghost, base(json!([0.6, 0.2, 0.1]))]}), json!([]));
    // Exact: a thin layer of density 0 contributes nothing and passes everything.
    check(&doc, "remove-transparent-layers", "spirv_instructions", 1e-3);
}

#[test]
fn remove_hidden_layers() {
    let dir = tempfile::tempdir().unwrap();
    let paint = json!({"name": "opaque paint", "surface": {"roughness": 0.3},
                       "medium": {"albedo": [0.1, 0.3, 0.7]}});
    let doc = document(dir.path(), json!({"name": "painted over", "layers": [paint, base(json!([0.9, 0.9, 0.1]))]}), json!([]));
    // Exact: an opaque layer that passes no light hides what is under it.
    check(&doc, "remove-hidden-layers", "spirv_instructions", 1e-3);
}
