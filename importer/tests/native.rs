//! Native layered materials: the LACQUER_materials_layered glTF extension and the native
//! material document loaded as an asset (with preview spheres).

mod common;

use std::path::{Path, PathBuf};

use common::write_png;
use lacquer_importer::{load, load_bytes, ImportError, ImportOptions, SUPPORTED_EXTENSIONS};
use lacquer_schema::{AlphaMode, Channels, ColorSpace, Layer, MaterialDocument, Param, Scene, Severity, TextureBinding};
use serde_json::{json, Value};

const EXT: &str = "LACQUER_materials_layered";
const FILE: &str = "synthetic.gltf";

fn materials_only() -> ImportOptions {
    ImportOptions { geometry: false, ..Default::default() }
}

/// A materials-only glTF: the given materials, three textures over three images.
fn gltf_doc(materials: Vec<Value>) -> Value {
    json!({
        "asset": {"version": "2.0"},
        "extensionsUsed": [EXT, "KHR_materials_clearcoat"],
        "materials": materials,
        "images": [{"uri": "a.png"}, {"uri": "b.png"}, {"uri": "c.png"}],
        "textures": [{"source": 0}, {"source": 1}, {"source": 2}],
    })
}

fn import_gltf(materials: Vec<Value>) -> Result<Scene, ImportError> {
    let bytes = serde_json::to_vec(&gltf_doc(materials)).unwrap();
    load_bytes(&bytes, Path::new("."), FILE, &materials_only())
}

fn layered_material(layers: Value) -> Value {
    json!({"name": "m", "extensions": {EXT: {"version": 1, "layers": layers}}})
}

/// The scene texture of (glTF image uri, colour space).
fn slot(scene: &Scene, source: &str, cs: ColorSpace) -> usize {
    scene
        .textures
        .iter()
        .position(|t| t.info.source == source && t.info.color_space == cs)
        .unwrap_or_else(|| panic!("no scene texture for {source} {cs:?}"))
}

fn two_layers() -> Value {
    json!([
        {
            "name": "coat",
            "surface": {"roughness": {"texture": 1, "channels": "g", "factor": 0.5}},
            "macro": {"density": 0.8, "thickness": 0.01},
            "medium": {"albedo": [0.0, 0.0, 0.0], "transmittance": 1.0, "specular": {"ior": 1.6}}
        },
        {
            "name": "base",
            "surface": {"roughness": {"texture": 0, "channels": "r", "factor": 0.7}, "anisotropy": {"strength": 0.3, "rotation": 0.5}},
            "medium": {
                "albedo": {"texture": 0, "channels": "rgb", "factor": [1.0, 0.5, 0.25], "uv_set": 1,
                           "uv_transform": {"offset": [0.5, 0.0], "rotation": 0.25, "scale": [2.0, 2.0]}},
                "metalness": 0.3,
                "sheen": {"color": [0.1, 0.2, 0.3], "roughness": 0.4},
                "absorption": {"color": [0.9, 0.8, 0.7], "distance": 2.0}
            },
            "thin_film": {"intensity": 0.5, "ior": 1.4, "thickness_min": 200.0, "thickness_max": 500.0}
        }
    ])
}

#[test]
fn the_extension_is_supported() {
    assert!(SUPPORTED_EXTENSIONS.contains(&EXT));
    let scene = import_gltf(vec![layered_material(json!([{}]))]).unwrap();
    assert!(!scene.diagnostics.iter().any(|d| d.code == "unsupported-extension" || d.code == "extension-ignored"));
}

#[test]
fn extension_layers_map_exactly_after_remapping() {
    let layers_json = two_layers();
    let mut material = layered_material(layers_json.clone());
    // The core material: alpha, doubleSided, emission, occlusion still apply; its base
    // colour (texture 2) and the clearcoat extension do not.
    material["alphaMode"] = json!("MASK");
    material["alphaCutoff"] = json!(0.3);
    material["doubleSided"] = json!(true);
    material["emissiveFactor"] = json!([0.5, 0.25, 1.0]);
    material["occlusionTexture"] = json!({"index": 1, "strength": 0.5});
    material["pbrMetallicRoughness"] = json!({"baseColorTexture": {"index": 2}, "metallicFactor": 0.9});
    material["extensions"]["KHR_materials_clearcoat"] = json!({"clearcoatFactor": 1.0});
    let scene = import_gltf(vec![material]).unwrap();
    let m = &scene.materials[0];

    let mut expected: Vec<Layer> = serde_json::from_value(layers_json).unwrap();
    let remap = |p: &mut Param<f32>, source: &str, cs| {
        if let Param::Texture(b) = p {
            b.texture = slot(&scene, source, cs);
        }
    };
    remap(&mut expected[0].surface.roughness, "b.png", ColorSpace::Linear);
    remap(&mut expected[1].surface.roughness, "a.png", ColorSpace::Linear);
    if let Param::Texture(b) = &mut expected[1].medium.albedo {
        b.texture = slot(&scene, "a.png", ColorSpace::Srgb);
    }
    assert_eq!(m.layers, expected);
    // One glTF texture in both roles: two scene textures; the core base colour is not bound.
    assert_ne!(slot(&scene, "a.png", ColorSpace::Srgb), slot(&scene, "a.png", ColorSpace::Linear));
    assert!(!scene.textures.iter().any(|t| t.info.source == "c.png"), "{:?}", scene.textures);
    assert_eq!(scene.textures.len(), 3); // a sRGB, a linear, b linear (occlusion and coat roughness)

    assert_eq!(m.alpha, AlphaMode::Mask { cutoff: 0.3 });
    assert!(m.double_sided);
    assert_eq!(m.emission, Param::Constant([0.5, 0.25, 1.0]));
    let occ = m.occlusion.as_ref().unwrap();
    assert_eq!((occ.texture, occ.channels, occ.factor), (slot(&scene, "b.png", ColorSpace::Linear), Channels::R, 0.5));
    assert!(scene.diagnostics.iter().any(|d| d.code == "extension-overridden"
        && d.severity == Severity::Info
        && d.location == "/materials/0/extensions/KHR_materials_clearcoat"));
    assert!(!scene.diagnostics.iter().any(|d| d.severity == Severity::Warning), "{:?}", scene.diagnostics);
}

#[test]
fn every_colour_role_is_srgb_and_the_rest_linear() {
    let b = |t: usize| json!({"texture": t, "channels": "rgb", "factor": [1.0, 1.0, 1.0]});
    let s = |t: usize| json!({"texture": t, "channels": "r", "factor": 1.0});
    let layer = json!({
        "surface": {"normal": s(0), "roughness": s(0), "anisotropy": {"strength": s(0), "direction": s(0)}},
        "macro": {"density": s(0), "thickness": s(0)},
        "medium": {"albedo": b(1), "metalness": s(0), "specular": {"color": b(1), "strength": s(0)},
                   "sheen": {"color": b(1), "roughness": s(0)}, "transmittance": s(0), "scattering": s(0),
                   "diffuse_transmission": s(0), "diffuse_transmission_color": b(1)},
        "thin_film": {"intensity": s(0), "thickness": s(0)}
    });
    let scene = import_gltf(vec![layered_material(json!([layer]))]).unwrap();
    let srgb = slot(&scene, "b.png", ColorSpace::Srgb);
    let linear = slot(&scene, "a.png", ColorSpace::Linear);
    assert_eq!(scene.textures.len(), 2);
    let l = &scene.materials[0].layers[0];
    let tex3 = |p: &Param<[f32; 3]>| p.texture().unwrap().texture;
    let tex = |p: &Param<f32>| p.texture().unwrap().texture;
    for t in [
        tex3(&l.medium.albedo),
        tex3(&l.medium.specular.color),
        tex3(&l.medium.sheen.color),
        tex3(&l.medium.diffuse_transmission_color),
    ] {
        assert_eq!(t, srgb);
    }
    let tf = l.thin_film.as_ref().unwrap();
    for t in [
        l.surface.normal.as_ref().unwrap().texture,
        tex(&l.surface.roughness),
        tex(&l.surface.anisotropy.strength),
        l.surface.anisotropy.direction.as_ref().unwrap().texture,
        tex(&l.macro_.density),
        tex(&l.macro_.thickness),
        tex(&l.medium.metalness),
        tex(&l.medium.specular.strength),
        tex(&l.medium.sheen.roughness),
        tex(&l.medium.transmittance),
        tex(&l.medium.scattering),
        tex(&l.medium.diffuse_transmission),
        tex(&tf.intensity),
        tf.thickness.as_ref().unwrap().texture,
    ] {
        assert_eq!(t, linear);
    }
}

/// The error of importing one material with this extension object, as text.
fn ext_error(ext: Value) -> String {
    let material = json!({"extensions": {EXT: ext}});
    let err = import_gltf(vec![json!({}), material]).expect_err("must be refused");
    assert_eq!(err.file(), FILE);
    assert!(matches!(err, ImportError::Invalid { .. }), "{err:?}");
    err.to_string()
}

const P: &str = "/materials/1/extensions/LACQUER_materials_layered";

#[track_caller]
fn assert_names(err: &str, pointer: &str, message: &str) {
    assert!(err.starts_with(FILE), "{err}");
    assert!(err.contains(&format!("{pointer}: ")), "no pointer {pointer} in: {err}");
    assert!(err.contains(message), "no {message:?} in: {err}");
}

#[test]
fn extension_errors_name_the_file_the_pointer_and_serdes_message() {
    let e = ext_error(json!({"version": 1, "layers": [{"surface": {"roughnes": 0.5}}]}));
    assert_names(
        &e,
        &format!("{P}/layers/0/surface/roughnes"),
        "unknown field `roughnes`, expected one of `normal`, `roughness`, `anisotropy`",
    );
    let e = ext_error(json!({"version": 1, "layers": [{}, {"medium": {"sheen": {"colour": [1, 1, 1]}}}]}));
    assert_names(&e, &format!("{P}/layers/1/medium/sheen/colour"), "unknown field `colour`");
    let e = ext_error(json!({"version": 1, "layers": [{}], "layer": []}));
    assert_names(&e, &format!("{P}/layer"), "unknown field `layer`");
    let e = ext_error(json!({"version": 1, "layers": [{"macro": {"density": "thick"}}]}));
    assert_names(&e, &format!("{P}/layers/0/macro/density"), "invalid type: string \"thick\", expected f32");
    let e = ext_error(json!({"version": 1, "layers": [{"medium": {"albedo": [1, 1]}}]}));
    assert_names(&e, &format!("{P}/layers/0/medium/albedo"), "invalid length 2");
    let e = ext_error(
        json!({"version": 1, "layers": [{"surface": {"roughness": {"texture": 0, "channels": "xyz", "factor": 1}}}]}),
    );
    assert_names(&e, &format!("{P}/layers/0/surface/roughness/channels"), "unknown variant `xyz`");
    let e = ext_error(json!({"version": 1, "layers": [{"surface": {"roughness": {"texture": 0, "factor": 1}}}]}));
    assert_names(&e, &format!("{P}/layers/0/surface/roughness"), "missing field `channels`");
    let e = ext_error(json!({"version": 1, "layers": [{"name": 3}]}));
    assert_names(&e, &format!("{P}/layers/0/name"), "invalid type: integer `3`, expected a string");
    let e = ext_error(json!({"version": 1, "layers": {"name": "x"}}));
    assert_names(&e, &format!("{P}/layers"), "invalid type: map, expected a sequence");
    let e = ext_error(json!({"version": "1", "layers": [{}]}));
    assert_names(&e, &format!("{P}/version"), "invalid type: string \"1\", expected u32");
    let e = ext_error(json!({"version": 2, "layers": [{}]}));
    assert_names(&e, &format!("{P}/version"), "unknown version 2");
    let e = ext_error(json!({"layers": [{}]}));
    assert_names(&e, P, "missing field `version`");
    let e = ext_error(json!({"version": 1, "layers": []}));
    assert_names(&e, &format!("{P}/layers"), "zero layers");
    let e = ext_error(json!({"version": 1}));
    assert_names(&e, P, "missing field `layers`");
    let e = ext_error(json!([1]));
    assert_names(&e, P, "expected an object");
    let e = ext_error(
        json!({"version": 1, "layers": [{}, {"medium": {"albedo": {"texture": 3, "channels": "rgb", "factor": [1, 1, 1]}}}]}),
    );
    assert_names(&e, &format!("{P}/layers/1/medium/albedo/texture"), "texture 3 does not exist (the file has 3)");
    let e =
        ext_error(json!({"version": 1, "layers": [{"surface": {"normal": {"texture": 9, "channels": "rgb", "factor": 1}}}]}));
    assert_names(&e, &format!("{P}/layers/0/surface/normal/texture"), "texture 9 does not exist");
}

#[test]
fn extension_values_out_of_range_are_clamped_with_warnings() {
    let layers = json!([
        {"surface": {"roughness": -0.2, "anisotropy": {"strength": 3.0}}, "macro": {"density": 1.5, "thickness": -1.0},
         "medium": {"metalness": 2.0, "transmittance": 1.1, "scattering": -0.5, "specular": {"ior": 0.8},
                    "albedo": [1.5, 0.5, -0.1], "absorption": {"distance": -2.0}}},
        {"surface": {"roughness": {"texture": 0, "channels": "g", "factor": 1.5}}, "thin_film": {"ior": 0.5, "thickness_min": -3.0}}
    ]);
    let scene = import_gltf(vec![layered_material(layers)]).unwrap();
    let m = &scene.materials[0];
    let (l0, l1) = (&m.layers[0], &m.layers[1]);
    assert_eq!(l0.surface.roughness, Param::Constant(0.0));
    assert_eq!(l0.surface.anisotropy.strength, Param::Constant(1.0));
    assert_eq!(l0.macro_.density, Param::Constant(1.0));
    assert_eq!(l0.macro_.thickness, Param::Constant(0.0));
    assert_eq!(l0.medium.metalness, Param::Constant(1.0));
    assert_eq!(l0.medium.transmittance, Param::Constant(1.0));
    assert_eq!(l0.medium.scattering, Param::Constant(0.0));
    assert_eq!(l0.medium.specular.ior, 1.0);
    assert_eq!(l0.medium.albedo, Param::Constant([1.0, 0.5, 0.0]));
    assert_eq!(l0.medium.absorption.distance, None);
    assert_eq!(l1.surface.roughness.factor(), 1.0);
    let tf = l1.thin_film.as_ref().unwrap();
    assert_eq!((tf.ior, tf.thickness_min), (1.0, 0.0));

    let p = "/materials/0/extensions/LACQUER_materials_layered/layers";
    let warned: Vec<&str> = scene
        .diagnostics
        .iter()
        .filter(|d| d.code == "parameter-out-of-range" && d.severity == Severity::Warning)
        .map(|d| d.location.as_str())
        .collect();
    for loc in [
        "0/surface/roughness",
        "0/surface/anisotropy/strength",
        "0/macro/density",
        "0/macro/thickness",
        "0/medium/metalness",
        "0/medium/transmittance",
        "0/medium/scattering",
        "0/medium/specular/ior",
        "0/medium/albedo",
        "0/medium/absorption/distance",
        "1/surface/roughness/factor",
        "1/thin_film/ior",
        "1/thin_film/thickness_min",
    ] {
        assert!(warned.contains(&format!("{p}/{loc}").as_str()), "no warning at {loc}: {warned:?}");
    }
    assert_eq!(warned.len(), 13, "{warned:?}");
    let d = scene.diagnostics.iter().find(|d| d.location == format!("{p}/0/macro/density")).unwrap();
    assert!(
        d.message.contains("material 0 (\"m\")") && d.message.contains("macro.density") && d.message.contains("1.5"),
        "{}",
        d.message
    );
    // KHR_materials_ior's special value 0 is kept, as the KHR mapping keeps it.
    let scene = import_gltf(vec![layered_material(json!([{"medium": {"specular": {"ior": 0.0}}}]))]).unwrap();
    assert_eq!(scene.materials[0].layers[0].medium.specular.ior, 0.0);
}

#[test]
fn extension_in_a_glb_with_geometry_decodes_its_textures() {
    let dir = tempfile::tempdir().unwrap();
    write_png(&dir.path().join("a.png"), 2, 2, |x, _| [if x == 0 { 255 } else { 128 }, 0, 0, 255]);
    let (mut doc, bin) = common::quad_doc(vec![layered_material(json!([
        {"surface": {"normal": {"texture": 0, "channels": "rgb", "factor": 1.0}},
         "medium": {"albedo": {"texture": 0, "channels": "rgb", "factor": [1.0, 1.0, 1.0]}}}
    ]))]);
    doc["extensionsUsed"] = json!([EXT]);
    doc["images"] = json!([{"uri": "a.png"}]);
    doc["textures"] = json!([{"source": 0}]);
    let bytes = common::glb_bytes(doc, &bin);
    let scene = load_bytes(&bytes, dir.path(), "q.glb", &ImportOptions::default()).unwrap();
    assert_eq!(scene.textures.len(), 2);
    let srgb = &scene.textures[slot(&scene, "a.png", ColorSpace::Srgb)];
    let linear = &scene.textures[slot(&scene, "a.png", ColorSpace::Linear)];
    let lin = |c: f32| if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) };
    assert!((srgb.info.stats.unwrap().min[0] - lin(128.0 / 255.0)).abs() < 1e-4);
    assert!((linear.info.stats.unwrap().min[0] - 128.0 / 255.0).abs() < 1e-4);
    // Normal-mapped through the extension: the quad gets tangents.
    assert!(scene.meshes[0].tangents.is_some());
}

// ---------------------------------------------------------------------------------------
// The native document.

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

/// A copy of a data file in a fresh folder, with the examples' textures written next to it.
fn example_in_tempdir(name: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("textures")).unwrap();
    write_png(&dir.path().join("textures/paint_albedo.png"), 4, 2, |x, y| [64 * x as u8, 200, 10 * y as u8, 255]);
    write_png(&dir.path().join("textures/paint_roughness.png"), 2, 2, |_, _| [0, 128, 0, 255]);
    let path = dir.path().join(name);
    std::fs::copy(data(name), &path).unwrap();
    (dir, path)
}

#[test]
fn native_document_imports_with_texture_stats_and_spheres() {
    let (_dir, path) = example_in_tempdir("material-document.json");
    let scene = load(&path, &ImportOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(scene.source, path.display().to_string());
    let doc: MaterialDocument = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(scene.materials, doc.materials, "read as written (nothing out of range)");
    assert!(scene.diagnostics.is_empty(), "{:?}", scene.diagnostics);

    assert_eq!(scene.textures.len(), 2);
    let albedo = &scene.textures[0];
    assert_eq!((albedo.info.width, albedo.info.height, albedo.info.color_space), (4, 2, ColorSpace::Srgb));
    assert_eq!(albedo.pixels.len(), 8);
    let stats = albedo.info.stats.unwrap();
    let lin = |c: f32| if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) };
    assert!((stats.max[1] - lin(200.0 / 255.0)).abs() < 1e-4, "{stats:?}");
    assert!(!stats.constant && !stats.monochrome);
    let rough = &scene.textures[1];
    assert_eq!(rough.info.color_space, ColorSpace::Linear);
    let rs = rough.info.stats.unwrap();
    assert!(rs.constant && (rs.max[1] - 128.0 / 255.0).abs() < 1e-4, "{rs:?}");

    // One sphere per material, in a row along X.
    assert_eq!(scene.meshes.len(), 2);
    assert_eq!(scene.instances.len(), 2);
    for (i, (mesh, inst)) in scene.meshes.iter().zip(&scene.instances).enumerate() {
        assert_eq!(mesh.material, Some(i));
        assert_eq!(inst.mesh, i);
        assert_eq!(inst.transform[3], [i as f32, 0.0, 0.0, 1.0]);
        assert_eq!(mesh.indices.len(), (64 * 32 * 2 - 2 * 64) * 3);
        assert_eq!(mesh.normals.len(), mesh.positions.len());
        assert_eq!(mesh.uv0.len(), mesh.positions.len());
        for (p, n) in mesh.positions.iter().zip(&mesh.normals) {
            let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            assert!((r - 0.4).abs() < 1e-5);
            for k in 0..3 {
                assert!((n[k] * 0.4 - p[k]).abs() < 1e-5);
            }
        }
        assert!(mesh.uv0.iter().all(|uv| (0.0..=1.0).contains(&uv[0]) && (0.0..=1.0).contains(&uv[1])));
        // Counter-clockwise seen from outside: every face normal points away from the centre.
        for t in mesh.indices.chunks_exact(3) {
            let [a, b, c] = [t[0], t[1], t[2]].map(|i| glam::Vec3::from(mesh.positions[i as usize]));
            let n = (b - a).cross(c - a);
            assert!(n.length() > 0.0 && n.dot(a + b + c) > 0.0);
        }
    }
    // Anisotropic steel needs tangents; the paint (no normal map, no anisotropy) does not.
    assert!(scene.meshes[0].tangents.is_none());
    let t = scene.meshes[1].tangents.as_ref().unwrap();
    assert_eq!(t.len(), scene.meshes[1].positions.len());
    assert!(t.iter().all(|t| t.iter().all(|x| x.is_finite())));
    let (lo, hi) = scene.bounds().unwrap();
    assert!((lo[0] + 0.4).abs() < 1e-5 && (hi[0] - 1.4).abs() < 1e-5, "{lo:?} {hi:?}");
}

#[test]
fn native_document_without_geometry_reads_no_texture() {
    // The textures do not exist next to the checked-in example: nothing may read them.
    let scene = load(&data("material-document.json"), &materials_only()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(scene.materials.len(), 2);
    assert!(scene.meshes.is_empty() && scene.instances.is_empty());
    assert_eq!(scene.textures.len(), 2);
    assert!(scene.textures.iter().all(|t| t.pixels.is_empty() && t.info.stats.is_none() && t.info.width == 0));
}

fn native(doc: Value, dir: &Path) -> Result<Scene, ImportError> {
    let path = dir.join("doc.json");
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    load(&path, &ImportOptions::default())
}

fn native_err(doc: Value, dir: &Path) -> String {
    let err = native(doc, dir).expect_err("must be refused");
    let file = dir.join("doc.json").display().to_string();
    assert_eq!(err.file(), file);
    let text = err.to_string();
    assert!(text.starts_with(&file), "{text}");
    text
}

#[test]
fn bad_native_documents_are_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let e = native_err(json!({"version": 1, "materials": [{"layers": [{"medium": {"albedoo": [1, 1, 1]}}]}]}), d);
    assert!(
        e.contains("invalid Lacquer material document: /materials/0/layers/0/medium/albedoo: unknown field `albedoo`"),
        "{e}"
    );
    let e = native_err(json!({"version": 1, "materials": [], "extra": 1}), d);
    assert!(e.contains("/extra: unknown field `extra`"), "{e}");
    let e = native_err(json!({"version": 2, "materials": [], "new_in_2": true}), d);
    assert!(e.contains("/version: unknown version 2 (this importer reads version 1)"), "{e}");
    let e = native_err(json!({"version": -1, "materials": []}), d);
    assert!(e.contains("/version: invalid value: integer `-1`, expected u32"), "{e}");
    let e = native_err(json!({"version": 1}), d);
    assert!(e.contains("missing field `materials`"), "{e}");
    let e = native_err(json!({"version": 1, "materials": [{"layers": []}]}), d);
    assert!(e.contains("/materials/0/layers: zero layers"), "{e}");
    let e = native_err(json!({"version": 1, "materials": [{"alpha": {"mode": "mask"}}]}), d);
    assert!(e.contains("/materials/0/alpha: missing field `cutoff`"), "{e}");
    let e = native_err(json!({"version": 1, "materials": [{}], "textures": [{"name": "t", "source": "t.png"}]}), d);
    assert!(e.contains("/textures/0: missing field `width`"), "{e}");
    let binding = json!({"texture": 1, "channels": "rgb", "factor": [1, 1, 1]});
    let tex = json!({"name": "t", "source": "t.png", "width": 0, "height": 0, "color_space": "srgb"});
    let e =
        native_err(json!({"version": 1, "materials": [{"layers": [{"medium": {"albedo": binding}}]}], "textures": [tex]}), d);
    assert!(e.contains("/materials/0/layers/0/medium/albedo/texture: texture 1 does not exist (the file has 1)"), "{e}");
    let e = native_err(json!({"version": 1, "materials": [{"emission": binding}], "textures": [tex]}), d);
    assert!(e.contains("/materials/0/emission/texture: texture 1 does not exist"), "{e}");

    // Textures: missing, outside the folder, not an image.
    let doc = |source: &str| {
        json!({"version": 1, "materials": [{}],
        "textures": [{"name": "t", "source": source, "width": 0, "height": 0, "color_space": "linear"}]})
    };
    let err = native(doc("missing.png"), d).unwrap_err();
    assert!(matches!(err, ImportError::Resource { .. }), "{err:?}");
    assert!(err.to_string().contains("cannot read texture 0 \"missing.png\""), "{err}");
    let err = native(doc("../outside.png"), d).unwrap_err();
    assert!(matches!(err, ImportError::Refused { .. }), "{err:?}");
    assert!(err.to_string().starts_with(&d.join("doc.json").display().to_string()));
    std::fs::write(d.join("junk.png"), b"not a png").unwrap();
    let err = native(doc("junk.png"), d).unwrap_err();
    assert!(matches!(err, ImportError::Image { .. }), "{err:?}");
    // Outside textures are followed when allowed.
    let sub = d.join("sub");
    std::fs::create_dir(&sub).unwrap();
    write_png(&d.join("outside.png"), 1, 1, |_, _| [1, 2, 3, 4]);
    std::fs::write(sub.join("doc.json"), serde_json::to_vec(&doc("../outside.png")).unwrap()).unwrap();
    let opts = ImportOptions { allow_outside_textures: true, ..Default::default() };
    let scene = load(&sub.join("doc.json"), &opts).unwrap();
    assert_eq!(scene.textures[0].info.width, 1);
    // Not native (no version): still a glTF error.
    let err = native(json!({"materials": []}), d).unwrap_err();
    assert!(matches!(err, ImportError::Json { .. }), "{err:?}");
}

#[test]
fn native_values_out_of_range_are_clamped_with_warnings() {
    let dir = tempfile::tempdir().unwrap();
    let scene = native(
        json!({"version": 1, "materials": [{"name": "x", "layers": [{"surface": {"roughness": 2.0}}], "emission": [-1, 0, 0]}, {}]}),
        dir.path(),
    )
    .unwrap();
    assert_eq!(scene.materials[0].layers[0].surface.roughness, Param::Constant(1.0));
    assert_eq!(scene.materials[0].emission, Param::Constant([0.0; 3]));
    assert_eq!(scene.materials[1].name, "material1");
    let locs: Vec<&str> =
        scene.diagnostics.iter().filter(|d| d.code == "parameter-out-of-range").map(|d| d.location.as_str()).collect();
    assert_eq!(locs, ["/materials/0/layers/0/surface/roughness", "/materials/0/emission"]);
    assert_eq!(scene.meshes.len(), 2);
}

#[test]
fn native_document_with_a_normal_map_gets_tangents() {
    let dir = tempfile::tempdir().unwrap();
    write_png(&dir.path().join("n.png"), 2, 2, |_, _| [128, 128, 255, 255]);
    let normal = TextureBinding { texture: 0, channels: Channels::Rgb, factor: 1.0f32, uv_set: 0, uv_transform: None };
    let scene = native(
        json!({"version": 1, "materials": [{"layers": [{"surface": {"normal": normal}}]}],
               "textures": [{"name": "n", "source": "n.png", "width": 2, "height": 2, "color_space": "linear"}]}),
        dir.path(),
    )
    .unwrap();
    let mesh = &scene.meshes[0];
    let t = mesh.tangents.as_ref().unwrap();
    assert_eq!(t.len(), mesh.positions.len());
    // On the equator facing +Z, u grows towards +X: the tangent is about +X.
    let i = mesh.positions.iter().position(|p| (p[2] - 0.4).abs() < 1e-5).unwrap();
    assert!(t[i][0] > 0.99, "{:?}", t[i]);
}

// ---------------------------------------------------------------------------------------
// The documentation's examples.

/// The fenced block after each `<!-- example: PATH -->` marker of docs/native-materials.md.
fn doc_examples() -> Vec<(String, String)> {
    let text = include_str!("../../docs/native-materials.md");
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("<!-- example: ") {
        rest = &rest[i + "<!-- example: ".len()..];
        let end = rest.find(" -->").unwrap();
        let path = rest[..end].to_string();
        let open = rest.find("```json\n").unwrap() + "```json\n".len();
        let close = open + rest[open..].find("\n```").unwrap();
        out.push((path, rest[open..close].to_string()));
        rest = &rest[close..];
    }
    out
}

#[test]
fn the_docs_examples_are_the_data_files_and_import() {
    let examples = doc_examples();
    assert_eq!(examples.len(), 2);
    for (path, block) in &examples {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(path);
        let on_disk: Value = serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
        let in_doc: Value = serde_json::from_str(block).unwrap_or_else(|e| panic!("{path} in the doc: {e}"));
        assert_eq!(in_doc, on_disk, "docs/native-materials.md's block for {path} differs from the file");
        let scene = load_bytes(block.as_bytes(), Path::new("."), path, &materials_only()).unwrap_or_else(|e| panic!("{e}"));
        assert!(scene.diagnostics.iter().all(|d| d.severity == Severity::Info), "{:?}", scene.diagnostics);
        assert!(!scene.materials.is_empty());
    }
    // The glTF example's layers are the native example's first material, texture for texture.
    let (_dir, gltf) = example_in_tempdir("layered-paint.gltf");
    let scene = load(&gltf, &ImportOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let native = load(&data("material-document.json"), &materials_only()).unwrap();
    assert_eq!(scene.textures.len(), 2);
    assert!(scene.textures.iter().all(|t| t.info.stats.is_some()));
    let by_source = |s: &Scene, t: usize| (s.textures[t].info.source.clone(), s.textures[t].info.color_space);
    let mut from_gltf = scene.materials[0].layers.clone();
    let mut from_native = native.materials[0].layers.clone();
    for (layers, s) in [(&mut from_gltf, &scene), (&mut from_native, &native)] {
        let base = &mut layers[1];
        let r = base.surface.roughness.texture().unwrap().texture;
        let a = base.medium.albedo.texture().unwrap().texture;
        assert_eq!(by_source(s, r), ("textures/paint_roughness.png".to_string(), ColorSpace::Linear));
        assert_eq!(by_source(s, a), ("textures/paint_albedo.png".to_string(), ColorSpace::Srgb));
        if let Param::Texture(b) = &mut base.surface.roughness {
            b.texture = 0;
        }
        if let Param::Texture(b) = &mut base.medium.albedo {
            b.texture = 0;
        }
    }
    assert_eq!(from_gltf, from_native);
}

#[test]
fn a_model_field_the_locator_does_not_list_is_still_located() {
    // `Material::transmission` (or any field added to the model later) with a bad value.
    let dir = tempfile::tempdir().unwrap();
    let e = native_err(json!({"version": 1, "materials": [{"transmission": "sideways", "layers": [{}]}]}), dir.path());
    assert!(e.contains("/materials/0/transmission: unknown variant `sideways`"), "{e}");
}

#[test]
fn a_scalar_bound_to_several_channels_is_refused_with_its_pointer() {
    let doc = serde_json::json!({"version": 1, "textures": [{"name": "t", "source": "t.png", "width": 0, "height": 0, "color_space": "linear"}],
        "materials": [{"name": "m", "layers": [{"surface": {"roughness": {"texture": 0, "channels": "rgb", "factor": 1.0}}}]}]});
    let bytes = serde_json::to_vec(&doc).unwrap();
    let opts = lacquer_importer::ImportOptions { geometry: false, ..Default::default() };
    let err = lacquer_importer::load_bytes(&bytes, std::path::Path::new("."), "m.json", &opts).unwrap_err().to_string();
    assert!(err.contains("m.json") && err.contains("/materials/0/layers/0/surface/roughness/channels"), "{err}");
}
