//! The model's ranges, in every format: the same out-of-range values (metalness 1.5, a
//! thin film's IOR 0.5, an absorption colour of 1.5) read from glTF (core and KHR
//! extensions), the vendor extension, a native document, the USD layered schema and
//! OpenPBR all come out clamped the same, each with one "parameter-out-of-range" warning
//! naming the material and the parameter where the format has it. (Before, glTF's core
//! metallicFactor was not checked and USD clamped the film's IOR and the absorption colour
//! silently.)

use std::path::Path;

use lacquer_importer::{load, load_bytes, ImportOptions};
use lacquer_schema::{Diagnostic, Material, Param, Scene, Severity};
use serde_json::json;

/// What every format must give: the substrate's metalness 1, its film's IOR 1 and its
/// absorption colour's first component 1.
fn assert_clamped(m: &Material) {
    let base = m.layers.last().unwrap();
    assert_eq!(base.medium.metalness, Param::Constant(1.0), "{}", m.name);
    assert_eq!(base.thin_film.as_ref().expect("a film").ior, 1.0, "{}", m.name);
    assert_eq!(base.medium.absorption.color[0], 1.0, "{}", m.name);
}

/// The scene's warnings: exactly one "parameter-out-of-range" per (location, name in the
/// message), and nothing else of the range checks.
fn assert_warned(scene: &Scene, material: &str, expected: &[(String, &str)]) {
    let ranged: Vec<&Diagnostic> =
        scene.diagnostics.iter().filter(|d| d.code.starts_with("parameter-") || d.code == "extension-bad-value").collect();
    assert_eq!(ranged.len(), expected.len(), "{ranged:#?}");
    for (location, name) in expected {
        let d =
            ranged.iter().find(|d| d.location == *location).unwrap_or_else(|| panic!("no warning at {location}: {ranged:#?}"));
        assert_eq!((d.severity, d.code.as_str()), (Severity::Warning, "parameter-out-of-range"), "{d:?}");
        assert!(d.message.contains(material) && d.message.contains(name), "{d:?}");
    }
}

fn gltf(materials: serde_json::Value) -> Scene {
    let doc = json!({
        "asset": {"version": "2.0"},
        "extensionsUsed": ["KHR_materials_iridescence", "KHR_materials_transmission", "KHR_materials_volume", "LACQUER_materials_layered"],
        "materials": materials,
    });
    let opts = ImportOptions { geometry: false, ..Default::default() };
    load_bytes(&serde_json::to_vec(&doc).unwrap(), Path::new("."), "ranges.gltf", &opts).unwrap()
}

/// The three warnings of a format that writes the model's own layer at `p`.
fn model_shaped(p: &str) -> Vec<(String, &'static str)> {
    [
        ("medium/metalness", "medium.metalness"),
        ("thin_film/ior", "thin_film.ior"),
        ("medium/absorption/color", "medium.absorption.color"),
    ]
    .map(|(f, name)| (format!("{p}/{f}"), name))
    .to_vec()
}

/// The three warnings of a format that names them `names` after `prefix`.
fn named(prefix: &str, names: [&'static str; 3]) -> Vec<(String, &'static str)> {
    names.map(|n| (format!("{prefix}{n}"), n)).to_vec()
}

/// The model's own layer with the three values, as the vendor extension and the native
/// format write it.
fn model_layer() -> serde_json::Value {
    json!({"medium": {"metalness": 1.5, "transmittance": 1.0, "absorption": {"color": [1.5, 0.5, 0.5], "distance": 1.0}},
           "thin_film": {"intensity": 1.0, "ior": 0.5}})
}

#[test]
fn gltf_core_and_extensions() {
    let scene = gltf(json!([{
        "name": "Wild",
        "pbrMetallicRoughness": {"metallicFactor": 1.5},
        "extensions": {
            "KHR_materials_iridescence": {"iridescenceFactor": 1.0, "iridescenceIor": 0.5},
            "KHR_materials_transmission": {"transmissionFactor": 1.0},
            "KHR_materials_volume": {"attenuationColor": [1.5, 0.5, 0.5], "attenuationDistance": 1.0},
        }
    }]));
    assert_clamped(&scene.materials[0]);
    let p = "/materials/0";
    let expected = [
        (format!("{p}/pbrMetallicRoughness/metallicFactor"), "metallicFactor"),
        (format!("{p}/extensions/KHR_materials_iridescence/iridescenceIor"), "iridescenceIor"),
        (format!("{p}/extensions/KHR_materials_volume/attenuationColor"), "attenuationColor"),
    ];
    assert_warned(&scene, "material 0 (\"Wild\")", &expected);
}

#[test]
fn gltf_vendor_extension() {
    let scene = gltf(
        json!([{"name": "Wild", "extensions": {"LACQUER_materials_layered": {"version": 1, "layers": [model_layer()]}}}]),
    );
    assert_clamped(&scene.materials[0]);
    assert_warned(
        &scene,
        "material 0 (\"Wild\")",
        &model_shaped("/materials/0/extensions/LACQUER_materials_layered/layers/0"),
    );
}

#[test]
fn native_document() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("wild.json");
    let doc = json!({"version": 1, "materials": [{"name": "Wild", "layers": [model_layer()]}]});
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    let scene = load(&path, &ImportOptions { geometry: false, ..Default::default() }).unwrap();
    assert_clamped(&scene.materials[0]);
    assert_warned(&scene, "material 0 (\"Wild\")", &model_shaped("/materials/0/layers/0"));
}

/// A stage with one material bound to a triangle, its surface shader `shader`.
fn usd(shader: &str, outputs: &str) -> Scene {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("wild.usda");
    let text = format!(
        r#"#usda 1.0
def Material "Wild" {{
    {outputs}
    {shader}
}}
def Mesh "a" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
    rel material:binding = </Wild>
}}
"#
    );
    std::fs::write(&path, text).unwrap();
    load(&path, &ImportOptions::default()).unwrap()
}

#[test]
fn usd_layered_schema() {
    let scene = usd(
        r#"def Shader "L" (prepend apiSchemas = ["LacquerLayeredAPI", "LacquerLayerAPI:base"]) {
        uniform token info:id = "lacquer_layered"
        float inputs:layer:base:metalness = 1.5
        float inputs:layer:base:transmittance = 1
        color3f inputs:layer:base:absorptionColor = (1.5, 0.5, 0.5)
        float inputs:layer:base:absorptionDistance = 1
        float inputs:layer:base:thinFilmIntensity = 1
        float inputs:layer:base:thinFilmIor = 0.5
        token outputs:surface
    }"#,
        "token outputs:surface.connect = </Wild/L.outputs:surface>",
    );
    assert_clamped(&scene.materials[0]);
    let names = ["layer:base:metalness", "layer:base:thinFilmIor", "layer:base:absorptionColor"];
    assert_warned(&scene, "material 0 (/Wild)", &named("/Wild/L.inputs:", names));
}

#[test]
fn usd_open_pbr() {
    let scene = usd(
        r#"def Shader "S" {
        uniform token info:id = "ND_open_pbr_surface_surfaceshader"
        float inputs:base_metalness = 1.5
        float inputs:transmission_weight = 1
        color3f inputs:transmission_color = (1.5, 0.5, 0.5)
        float inputs:transmission_depth = 1
        float inputs:thin_film_weight = 1
        float inputs:thin_film_thickness = 0.5
        float inputs:thin_film_ior = 0.5
        token outputs:out
    }"#,
        "token outputs:mtlx:surface.connect = </Wild/S.outputs:out>",
    );
    assert_clamped(&scene.materials[0]);
    let names = ["base_metalness", "thin_film_ior", "transmission_color"];
    assert_warned(&scene, "material 0 (/Wild)", &named("/Wild/S.inputs:", names));
}
