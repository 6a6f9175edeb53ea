//! Material extensions on small synthetic files: defaults, texture channels and texCoord,
//! and out-of-range parameters (clamped, with a warning naming material and parameter).

use std::path::Path;

use lacquer_importer::{load_bytes, ImportOptions};
use lacquer_schema::{Channels, ColorSpace, Diagnostic, Material, Param, Scene, Severity, ThinFilm};
use serde_json::{json, Value};

const ALL: &[&str] = &[
    "KHR_materials_anisotropy",
    "KHR_materials_clearcoat",
    "KHR_materials_diffuse_transmission",
    "KHR_materials_dispersion",
    "KHR_materials_emissive_strength",
    "KHR_materials_ior",
    "KHR_materials_iridescence",
    "KHR_materials_sheen",
    "KHR_materials_specular",
    "KHR_materials_transmission",
    "KHR_materials_volume",
    "KHR_texture_transform",
];

/// A materials-only file: the given materials, three textures over three images.
fn import(materials: Vec<Value>) -> Scene {
    let doc = json!({
        "asset": {"version": "2.0"},
        "extensionsUsed": ALL,
        "materials": materials,
        "images": [{"uri": "a.png"}, {"uri": "b.png"}, {"uri": "c.png"}],
        "textures": [{"source": 0}, {"source": 1}, {"source": 2}],
    });
    let bytes = serde_json::to_vec(&doc).unwrap();
    load_bytes(&bytes, Path::new("."), "synthetic.gltf", &ImportOptions { geometry: false, ..Default::default() })
        .unwrap_or_else(|e| panic!("{e}"))
}

fn base(m: &Material) -> &lacquer_schema::Layer {
    m.layers.last().unwrap()
}

/// No NaN or infinity anywhere in the materials: serde_json writes both as null, and
/// every optional field of the model is skipped when None.
fn assert_finite(scene: &Scene) {
    fn walk(v: &Value, path: &str) {
        match v {
            Value::Null => panic!("{path} is null (NaN or infinite)"),
            Value::Array(a) => a.iter().enumerate().for_each(|(i, v)| walk(v, &format!("{path}/{i}"))),
            Value::Object(o) => o.iter().for_each(|(k, v)| walk(v, &format!("{path}/{k}"))),
            _ => {}
        }
    }
    walk(&serde_json::to_value(&scene.materials).unwrap(), "");
}

#[test]
fn empty_extensions_give_the_spec_defaults() {
    let exts: serde_json::Map<String, Value> =
        ALL.iter().filter(|e| !e.starts_with("KHR_texture")).map(|e| (e.to_string(), json!({}))).collect();
    let scene = import(vec![json!({"name": "defaults", "extensions": exts})]);
    assert!(scene.diagnostics.is_empty(), "{:?}", scene.diagnostics);
    let m = &scene.materials[0];
    assert_eq!(m.layers.len(), 1, "clearcoat factor 0: no layer");
    let l = base(m);
    assert_eq!(l.medium.specular.ior, 1.5);
    assert_eq!(l.medium.specular.strength, Param::Constant(1.0));
    assert_eq!(l.medium.specular.color, Param::Constant([1.0; 3]));
    assert_eq!(l.medium.sheen.color, Param::Constant([0.0; 3]));
    assert_eq!(l.medium.sheen.roughness, Param::Constant(0.0));
    assert_eq!(l.medium.transmittance, Param::Constant(0.0));
    assert_eq!(l.macro_.thickness, Param::Constant(0.0), "thin-walled");
    assert_eq!(l.medium.absorption.color, [1.0; 3]);
    assert_eq!(l.medium.absorption.distance, None, "infinite");
    assert_eq!(l.medium.dispersion, 0.0);
    assert_eq!(l.medium.diffuse_transmission, Param::Constant(0.0));
    assert_eq!(l.medium.diffuse_transmission_color, Param::Constant([1.0; 3]));
    assert_eq!(
        l.thin_film,
        Some(ThinFilm {
            intensity: Param::Constant(0.0),
            ior: 1.3,
            thickness_min: 100.0,
            thickness_max: 400.0,
            thickness: None
        })
    );
    assert_eq!(l.surface.anisotropy.strength, Param::Constant(0.0));
    assert_eq!(l.surface.anisotropy.rotation, 0.0);
    assert!(l.surface.anisotropy.direction.is_none());
    assert_eq!(m.emission, Param::Constant([0.0; 3]));

    // Without the extensions: the model's defaults, the same values, and no thin film.
    let plain = import(vec![json!({})]);
    let p = base(&plain.materials[0]);
    assert!(p.thin_film.is_none());
    assert_eq!(p.medium, l.medium);
    assert_eq!(p.macro_, l.macro_);
    assert_eq!(p.surface, l.surface);
}

#[test]
fn texture_channels_colour_spaces_and_tex_coords() {
    let tt = |tc: u32| json!({"KHR_texture_transform": {"texCoord": tc, "scale": [2.0, 2.0]}});
    let scene = import(vec![json!({
        "name": "textured",
        "extensions": {
            "KHR_materials_anisotropy": {"anisotropyStrength": 0.5, "anisotropyRotation": 1.25,
                "anisotropyTexture": {"index": 0, "texCoord": 1, "extensions": tt(2)}},
            "KHR_materials_specular": {"specularFactor": 0.5, "specularTexture": {"index": 1},
                "specularColorFactor": [2.0, 1.0, 0.5], "specularColorTexture": {"index": 1, "texCoord": 1}},
            "KHR_materials_transmission": {"transmissionFactor": 0.9, "transmissionTexture": {"index": 2}},
            "KHR_materials_volume": {"thicknessFactor": 2.5, "thicknessTexture": {"index": 2},
                "attenuationColor": [0.5, 0.25, 1.0], "attenuationDistance": 0.75},
            "KHR_materials_iridescence": {"iridescenceFactor": 0.7, "iridescenceTexture": {"index": 0},
                "iridescenceIor": 1.8, "iridescenceThicknessMinimum": 50.0, "iridescenceThicknessMaximum": 800.0,
                "iridescenceThicknessTexture": {"index": 0, "texCoord": 1}},
            "KHR_materials_diffuse_transmission": {"diffuseTransmissionFactor": 0.25,
                "diffuseTransmissionTexture": {"index": 1},
                "diffuseTransmissionColorFactor": [0.1, 0.2, 0.3], "diffuseTransmissionColorTexture": {"index": 2}},
            "KHR_materials_dispersion": {"dispersion": 0.4},
            "KHR_materials_ior": {"ior": 1.7},
        }
    })]);
    assert!(scene.diagnostics.is_empty(), "{:?}", scene.diagnostics);
    let l = base(&scene.materials[0]);
    let tex = |i: usize| (&scene.textures[i].info.source[..], scene.textures[i].info.color_space);

    let a = &l.surface.anisotropy;
    let s = a.strength.texture().unwrap();
    let d = a.direction.as_ref().unwrap();
    assert_eq!((s.factor, s.channels, s.uv_set), (0.5, Channels::B, 2), "texCoord overridden by the transform");
    assert_eq!((d.factor, d.channels, d.uv_set, d.texture), (1.0, Channels::Rg, 2, s.texture));
    assert_eq!(d.uv_transform.unwrap().scale, [2.0, 2.0]);
    assert_eq!(tex(d.texture), ("a.png", ColorSpace::Linear));
    assert_eq!(a.rotation, 1.25);

    let sp = &l.medium.specular;
    assert_eq!(sp.ior, 1.7);
    let st = sp.strength.texture().unwrap();
    let sc = sp.color.texture().unwrap();
    assert_eq!((st.factor, st.channels, st.uv_set), (0.5, Channels::A, 0));
    assert_eq!((sc.factor, sc.channels, sc.uv_set), ([2.0, 1.0, 0.5], Channels::Rgb, 1), "colour above 1 is allowed");
    assert_eq!(tex(st.texture), ("b.png", ColorSpace::Linear));
    assert_eq!(tex(sc.texture), ("b.png", ColorSpace::Srgb));

    let t = l.medium.transmittance.texture().unwrap();
    assert_eq!((t.factor, t.channels, tex(t.texture)), (0.9, Channels::R, ("c.png", ColorSpace::Linear)));
    let th = l.macro_.thickness.texture().unwrap();
    assert_eq!((th.factor, th.channels, th.texture), (2.5, Channels::G, t.texture));
    assert_eq!(l.medium.absorption.color, [0.5, 0.25, 1.0]);
    assert_eq!(l.medium.absorption.distance, Some(0.75));
    assert_eq!(l.medium.dispersion, 0.4);

    let f = l.thin_film.as_ref().unwrap();
    let fi = f.intensity.texture().unwrap();
    let ft = f.thickness.as_ref().unwrap();
    assert_eq!((fi.factor, fi.channels, fi.uv_set), (0.7, Channels::R, 0));
    assert_eq!((ft.factor, ft.channels, ft.uv_set), (1.0, Channels::G, 1));
    assert_eq!((f.ior, f.thickness_min, f.thickness_max), (1.8, 50.0, 800.0));

    let dt = l.medium.diffuse_transmission.texture().unwrap();
    let dc = l.medium.diffuse_transmission_color.texture().unwrap();
    assert_eq!((dt.factor, dt.channels, tex(dt.texture)), (0.25, Channels::A, ("b.png", ColorSpace::Linear)));
    assert_eq!((dc.factor, dc.channels, tex(dc.texture)), ([0.1, 0.2, 0.3], Channels::Rgb, ("c.png", ColorSpace::Srgb)));
}

fn warning<'a>(scene: &'a Scene, location: &str) -> &'a Diagnostic {
    let d = scene
        .diagnostics
        .iter()
        .find(|d| d.location == location)
        .unwrap_or_else(|| panic!("no diagnostic at {location}: {:?}", scene.diagnostics));
    assert_eq!((d.severity, d.code.as_str()), (Severity::Warning, "parameter-out-of-range"), "{d:?}");
    d
}

#[test]
fn out_of_range_parameters_are_clamped_with_warnings() {
    let scene = import(vec![
        json!({
            "name": "Wild",
            "emissiveFactor": [1.0, 1.0, 1.0],
            "extensions": {
                "KHR_materials_clearcoat": {"clearcoatFactor": 3.0, "clearcoatRoughnessFactor": -1.0},
                "KHR_materials_emissive_strength": {"emissiveStrength": -2.0},
                "KHR_materials_ior": {"ior": 0.5},
                "KHR_materials_specular": {"specularFactor": -0.5, "specularColorFactor": [-1.0, 2.0, 0.5]},
                "KHR_materials_sheen": {"sheenColorFactor": [2.0, 0.5, -1.0], "sheenRoughnessFactor": 7.0},
                "KHR_materials_transmission": {"transmissionFactor": 1.5},
                "KHR_materials_volume": {"thicknessFactor": -1.0, "attenuationColor": [1.5, 0.5, -0.5],
                    "attenuationDistance": 0.0},
                "KHR_materials_dispersion": {"dispersion": -1.0},
                "KHR_materials_iridescence": {"iridescenceFactor": 2.0, "iridescenceIor": 0.5,
                    "iridescenceThicknessMinimum": -5.0, "iridescenceThicknessMaximum": -1.0},
                "KHR_materials_anisotropy": {"anisotropyStrength": 1.5, "anisotropyRotation": -7.0},
                "KHR_materials_diffuse_transmission": {"diffuseTransmissionFactor": -0.1,
                    "diffuseTransmissionColorFactor": [2.0, 2.0, 2.0]},
            }
        }),
        // The special IOR 0 (F0 = 1) is valid; a negative distance is not.
        json!({"extensions": {
            "KHR_materials_ior": {"ior": 0.0},
            "KHR_materials_transmission": {"transmissionFactor": 1.0},
            "KHR_materials_volume": {"attenuationDistance": -3.0},
        }}),
        // Numbers that do not fit an f32 are bad values: the defaults are used.
        json!({"extensions": {
            "KHR_materials_ior": {"ior": 1e39},
            "KHR_materials_specular": {"specularColorFactor": [1e39, 1.0, 1.0]},
            "KHR_materials_volume": {"thicknessFactor": 1e39, "attenuationDistance": 1e39},
            "KHR_materials_transmission": {"transmissionFactor": 1.0},
        }}),
    ]);
    assert_finite(&scene);
    let m = &scene.materials[0];
    assert_eq!(m.layers.len(), 2);
    let cc = &m.layers[0];
    let l = base(m);
    let p = "/materials/0/extensions";
    let checks: &[(&str, &str)] = &[
        ("KHR_materials_clearcoat/clearcoatFactor", "clearcoatFactor"),
        ("KHR_materials_clearcoat/clearcoatRoughnessFactor", "clearcoatRoughnessFactor"),
        ("KHR_materials_emissive_strength/emissiveStrength", "emissiveStrength"),
        ("KHR_materials_ior/ior", "ior"),
        ("KHR_materials_specular/specularFactor", "specularFactor"),
        ("KHR_materials_specular/specularColorFactor", "specularColorFactor"),
        ("KHR_materials_sheen/sheenColorFactor", "sheenColorFactor"),
        ("KHR_materials_sheen/sheenRoughnessFactor", "sheenRoughnessFactor"),
        ("KHR_materials_transmission/transmissionFactor", "transmissionFactor"),
        ("KHR_materials_volume/thicknessFactor", "thicknessFactor"),
        ("KHR_materials_volume/attenuationColor", "attenuationColor"),
        ("KHR_materials_volume/attenuationDistance", "attenuationDistance"),
        ("KHR_materials_dispersion/dispersion", "dispersion"),
        ("KHR_materials_iridescence/iridescenceFactor", "iridescenceFactor"),
        ("KHR_materials_iridescence/iridescenceIor", "iridescenceIor"),
        ("KHR_materials_iridescence/iridescenceThicknessMinimum", "iridescenceThicknessMinimum"),
        ("KHR_materials_iridescence/iridescenceThicknessMaximum", "iridescenceThicknessMaximum"),
        ("KHR_materials_anisotropy/anisotropyStrength", "anisotropyStrength"),
        ("KHR_materials_diffuse_transmission/diffuseTransmissionFactor", "diffuseTransmissionFactor"),
        ("KHR_materials_diffuse_transmission/diffuseTransmissionColorFactor", "diffuseTransmissionColorFactor"),
    ];
    for (loc, param) in checks {
        let d = warning(&scene, &format!("{p}/{loc}"));
        assert!(d.message.contains("\"Wild\"") && d.message.contains(param), "{d:?}");
    }
    let wild: Vec<_> = scene.diagnostics.iter().filter(|d| d.location.starts_with("/materials/0/")).collect();
    assert_eq!(wild.len(), checks.len(), "one warning per parameter: {wild:?}");

    assert_eq!(cc.macro_.density, Param::Constant(1.0));
    assert_eq!(cc.surface.roughness, Param::Constant(0.0));
    assert_eq!(m.emission, Param::Constant([0.0; 3]));
    assert_eq!(l.medium.specular.ior, 1.0);
    assert_eq!(l.medium.specular.strength, Param::Constant(0.0));
    assert_eq!(l.medium.specular.color, Param::Constant([0.0, 2.0, 0.5]), "no upper bound");
    assert_eq!(l.medium.sheen.color, Param::Constant([1.0, 0.5, 0.0]));
    assert_eq!(l.medium.sheen.roughness, Param::Constant(1.0));
    assert_eq!(l.medium.transmittance, Param::Constant(1.0));
    assert_eq!(l.macro_.thickness, Param::Constant(0.0));
    assert_eq!(l.medium.absorption.color, [1.0, 0.5, 0.0]);
    assert_eq!(l.medium.absorption.distance, None);
    assert_eq!(l.medium.dispersion, 0.0);
    let f = l.thin_film.as_ref().unwrap();
    assert_eq!((f.intensity.factor(), f.ior, f.thickness_min, f.thickness_max), (1.0, 1.0, 0.0, 0.0));
    assert_eq!(l.surface.anisotropy.strength, Param::Constant(1.0));
    assert_eq!(l.surface.anisotropy.rotation, -7.0, "any rotation is valid");
    assert_eq!(l.medium.diffuse_transmission, Param::Constant(0.0));
    assert_eq!(l.medium.diffuse_transmission_color, Param::Constant([1.0; 3]));

    let l1 = base(&scene.materials[1]);
    assert_eq!(l1.medium.specular.ior, 0.0);
    assert_eq!(l1.medium.absorption.distance, None);
    let d = warning(&scene, "/materials/1/extensions/KHR_materials_volume/attenuationDistance");
    assert!(d.message.contains("material 1") && d.message.contains("attenuationDistance"), "{d:?}");
    assert_eq!(scene.diagnostics.iter().filter(|d| d.location.starts_with("/materials/1/")).count(), 1);

    let l2 = base(&scene.materials[2]);
    assert_eq!(l2.medium.specular.ior, 1.5);
    assert_eq!(l2.medium.specular.color, Param::Constant([1.0; 3]));
    assert_eq!(l2.macro_.thickness, Param::Constant(0.0));
    assert_eq!(l2.medium.absorption.distance, None);
    let bad: Vec<_> = scene.diagnostics.iter().filter(|d| d.location.starts_with("/materials/2/")).collect();
    assert_eq!(bad.len(), 4, "{bad:?}");
    assert!(bad.iter().all(|d| d.code == "extension-bad-value" && d.severity == Severity::Warning));
}

#[test]
fn volume_without_transmission_is_noted() {
    let scene = import(vec![json!({"extensions": {"KHR_materials_volume": {"thicknessFactor": 1.0}}})]);
    let d = &scene.diagnostics[0];
    assert_eq!((d.severity, d.code.as_str()), (Severity::Info, "volume-without-transmission"));
    assert_eq!(d.location, "/materials/0/extensions/KHR_materials_volume");
    assert_eq!(base(&scene.materials[0]).macro_.thickness, Param::Constant(1.0), "still mapped");
}

#[test]
fn bad_extension_texture_index_is_an_error() {
    for (ext, key) in [
        ("KHR_materials_anisotropy", "anisotropyTexture"),
        ("KHR_materials_iridescence", "iridescenceThicknessTexture"),
        ("KHR_materials_diffuse_transmission", "diffuseTransmissionColorTexture"),
        ("KHR_materials_volume", "thicknessTexture"),
    ] {
        let doc = json!({"asset": {"version": "2.0"}, "materials": [{"extensions": {ext: {key: {"index": 7}}}}]});
        let e = load_bytes(
            &serde_json::to_vec(&doc).unwrap(),
            Path::new("."),
            "bad.gltf",
            &ImportOptions { geometry: false, ..Default::default() },
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains(&format!("/materials/0/extensions/{ext}/{key}/index")) && e.contains("bad.gltf"), "{e}");
    }
}
