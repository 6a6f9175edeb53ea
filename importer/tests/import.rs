mod common;

use std::path::Path;

use common::*;
use lacquer_importer::{load, load_bytes, ImportError, ImportOptions};
use lacquer_schema::{AlphaMode, Channels, ColorSpace, Filter, LightKind, Param, Severity, Wrap};
use serde_json::json;

fn opts() -> ImportOptions {
    ImportOptions::default()
}

fn err_of(r: Result<lacquer_schema::Scene, ImportError>) -> ImportError {
    match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => e,
    }
}

fn assert_close(a: f32, b: f32, tol: f32) {
    assert!((a - b).abs() <= tol, "{a} vs {b}");
}

#[test]
fn quad_positions_indices_and_computed_normals() {
    let dir = tempfile::tempdir().unwrap();
    let (doc, bin) = quad_doc(vec![]);
    let path = write_gltf(dir.path(), "quad", doc, &bin);
    let scene = load(&path, &opts()).unwrap();
    assert_eq!(scene.source, path.display().to_string());
    assert_eq!(scene.meshes.len(), 1);
    let m = &scene.meshes[0];
    assert_eq!(m.name, "quad");
    // No NORMAL: flat, so every corner is its own vertex (0, 1, 2, 0, 2, 3 split).
    assert_eq!(m.positions.len(), 6);
    assert_eq!(m.positions[2], [1.0, 1.0, 0.0]);
    assert_eq!(m.positions[5], [0.0, 1.0, 0.0]);
    assert_eq!(m.indices, vec![0, 1, 2, 3, 4, 5]);
    for n in &m.normals {
        assert_close(n[2], 1.0, 1e-6);
    }
    assert_eq!(m.uv0[0], [0.0, 1.0]);
    assert_eq!(m.uv0[5], [0.0, 0.0]);
    assert!(m.uv1.is_none());
    assert!(m.tangents.is_none());
    assert_eq!(m.material, None);
    assert_eq!(scene.instances.len(), 1);
    assert_eq!(scene.instances[0].transform, lacquer_schema::IDENTITY);
    // Defaults when no material: a default material is not added.
    assert!(scene.materials.is_empty());
}

#[test]
fn missing_normals_are_flat_and_supplied_tangents_ignored() {
    // Two triangles folded along their shared edge 0-1 (a smooth normal there would be
    // their average), vertex 0 shared; a TANGENT accessor that must be ignored.
    let mut bin = Bin::default();
    let pos = bin.floats(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], "VEC3");
    let tan = bin.floats(&[0.0, 1.0, 0.0, -1.0].repeat(4), "VEC4");
    let uv = bin.floats(&[0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0], "VEC2");
    let idx = bin.u8_indices(&[0, 1, 2, 0, 3, 1]);
    let dir = tempfile::tempdir().unwrap();
    write_png(&dir.path().join("n.png"), 1, 1, |_, _| [128, 128, 255, 255]);
    let doc = json!({
        "asset": {"version": "2.0"},
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": pos, "TANGENT": tan, "TEXCOORD_0": uv}, "indices": idx, "material": 0}]}],
        "materials": [{"normalTexture": {"index": 0}}],
        "images": [{"uri": "n.png"}],
        "textures": [{"source": 0}],
    });
    let path = write_gltf(dir.path(), "flat", doc, &bin);
    let scene = load(&path, &opts()).unwrap();
    let m = &scene.meshes[0];
    assert_eq!(m.positions.len(), 6, "one vertex per corner");
    for (k, expected) in [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]].iter().enumerate() {
        for c in 0..3 {
            let v = m.indices[k * 3 + c] as usize;
            for (got, want) in m.normals[v].iter().zip(expected) {
                assert_close(*got, *want, 1e-6);
            }
        }
    }
    // The file's tangents (+Y, w -1) are ignored: MikkTSpace's come from TEXCOORD_0 (+X).
    let t = m.tangents.as_ref().expect("generated tangents for the normal map");
    assert_close(t[m.indices[0] as usize][0], 1.0, 1e-4);
    assert!(t.iter().all(|t| *t != [0.0, 1.0, 0.0, -1.0]));
    let d = scene.diagnostics.iter().find(|d| d.code == "tangents-ignored").expect("tangents-ignored warning");
    assert_eq!(d.location, "/meshes/0/primitives/0/attributes/TANGENT");
}

#[test]
fn a_mirroring_node_transform_reverses_the_winding() {
    // The Khronos NegativeScaleTest case: the quad drawn by a plain node and a node with
    // scale (-1, 1, 1); a triangle under a parent of scale (1, 1, -1), drawn by a child
    // without scale (mirrored through the parent) and one with scale (-1, 1, 1) (two
    // mirrors: not mirrored).
    let (mut doc, mut bin) = quad_doc(vec![]);
    let pos = bin.floats(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0], "VEC3");
    let nor = bin.floats(&[0.0, 0.0, 1.0].repeat(3), "VEC3");
    doc["meshes"]
        .as_array_mut()
        .unwrap()
        .push(json!({"name": "tri", "primitives": [{"attributes": {"POSITION": pos, "NORMAL": nor}}]}));
    doc["nodes"] = json!([
        {"mesh": 0},
        {"mesh": 0, "scale": [-1.0, 1.0, 1.0]},
        {"scale": [1.0, 1.0, -1.0], "children": [3, 4]},
        {"mesh": 1},
        {"mesh": 1, "scale": [-1.0, 1.0, 1.0]},
    ]);
    doc["scenes"] = json!([{"nodes": [0, 1, 2]}]);
    let dir = tempfile::tempdir().unwrap();
    let path = write_gltf(dir.path(), "mirror", doc, &bin);
    let scene = load(&path, &opts()).unwrap();
    assert_eq!(scene.instances.len(), 4);
    let [plain, mirrored, tri_a, tri_b] = [0, 1, 2, 3].map(|i| &scene.instances[i]);
    // The quad is drawn both ways: the mirrored instance draws a reversed copy.
    assert_eq!(scene.meshes[plain.mesh].indices, vec![0, 1, 2, 3, 4, 5]);
    assert_ne!(mirrored.mesh, plain.mesh);
    assert_eq!(scene.meshes[mirrored.mesh].indices, vec![0, 2, 1, 3, 5, 4]);
    assert_eq!(scene.meshes[mirrored.mesh].positions, scene.meshes[plain.mesh].positions);
    // The triangle: mirrored (det -1), then not (det +1): one of each.
    assert_ne!(tri_a.mesh, tri_b.mesh);
    let reversed = |i: &lacquer_schema::Instance| scene.meshes[i.mesh].indices == vec![0, 2, 1];
    assert!(reversed(tri_a) && !reversed(tri_b));
    assert_eq!(scene.meshes.len(), 4, "one copy per mesh drawn both ways");
    // Mirrored in world space, the reversed triangle faces the way its normal points.
    let world = glam::Mat4::from_cols_array_2d(&tri_a.transform);
    let m = &scene.meshes[tri_a.mesh];
    let p = |k: usize| world.transform_point3(glam::Vec3::from(m.positions[m.indices[k] as usize]));
    let face = (p(1) - p(0)).cross(p(2) - p(0));
    let normal = world.inverse().transpose().transform_vector3(glam::Vec3::from(m.normals[0]));
    assert!(face.dot(normal) > 0.0, "{face} against {normal}");
}

#[test]
fn a_mesh_drawn_only_mirrored_is_reversed_in_place() {
    let (mut doc, bin) = quad_doc(vec![]);
    doc["nodes"] =
        json!([{"mesh": 0, "matrix": [-1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]}]);
    let dir = tempfile::tempdir().unwrap();
    let scene = load(&write_gltf(dir.path(), "m", doc, &bin), &opts()).unwrap();
    assert_eq!(scene.meshes.len(), 1);
    assert_eq!(scene.meshes[0].indices, vec![0, 2, 1, 3, 5, 4]);
}

#[test]
fn two_level_hierarchy_and_camera() {
    let (mut doc, bin) = quad_doc(vec![]);
    doc["nodes"] = json!([
        {"translation": [1.0, 0.0, 0.0], "children": [1, 2]},
        {"translation": [0.0, 1.0, 0.0], "scale": [2.0, 2.0, 2.0], "mesh": 0},
        {"translation": [0.0, 0.0, 5.0], "camera": 0},
        {"camera": 1}
    ]);
    doc["cameras"] = json!([
        {"type": "perspective", "name": "cam", "perspective": {"yfov": 0.8, "znear": 0.1, "zfar": 100.0}},
        {"type": "orthographic", "orthographic": {"xmag": 1.0, "ymag": 1.0, "znear": 0.1, "zfar": 10.0}}
    ]);
    doc["scenes"] = json!([{"nodes": [0, 3]}]);
    let dir = tempfile::tempdir().unwrap();
    let path = write_gltf(dir.path(), "h", doc, &bin);
    let scene = load(&path, &opts()).unwrap();
    assert_eq!(scene.instances.len(), 1);
    let t = scene.instances[0].transform;
    assert_eq!(t[0], [2.0, 0.0, 0.0, 0.0]);
    assert_eq!(t[1], [0.0, 2.0, 0.0, 0.0]);
    assert_eq!(t[3], [1.0, 1.0, 0.0, 1.0]);
    assert_eq!(scene.cameras.len(), 1);
    let c = &scene.cameras[0];
    assert_eq!(c.name, "cam");
    assert_eq!(c.yfov, 0.8);
    assert_eq!(c.znear, 0.1);
    assert_eq!(c.zfar, Some(100.0));
    assert_eq!(c.transform[3], [1.0, 0.0, 5.0, 1.0]);
    assert!(scene
        .diagnostics
        .iter()
        .any(|d| d.code == "camera-orthographic" && d.location == "/cameras/1" && d.severity == Severity::Warning));
}

fn textured_scene(
    dir: &Path,
    materials: serde_json::Value,
    images: serde_json::Value,
    textures: serde_json::Value,
) -> lacquer_schema::Scene {
    let (mut doc, bin) = quad_doc(vec![json!({})]);
    doc["materials"] = materials;
    doc["images"] = images;
    doc["textures"] = textures;
    let path = write_gltf(dir, "t", doc, &bin);
    load(&path, &opts()).unwrap()
}

#[test]
fn srgb_and_linear_decode_of_one_texture() {
    let dir = tempfile::tempdir().unwrap();
    write_png(&dir.path().join("grey.png"), 2, 2, |_, _| [128, 128, 128, 255]);
    let scene = textured_scene(
        dir.path(),
        json!([{"name": "m", "pbrMetallicRoughness": {
            "baseColorFactor": [0.5, 0.6, 0.7, 1.0],
            "baseColorTexture": {"index": 0},
            "metallicRoughnessTexture": {"index": 0, "texCoord": 1},
            "metallicFactor": 0.25, "roughnessFactor": 0.75
        }}]),
        json!([{"uri": "grey.png"}]),
        json!([{"source": 0}]),
    );
    assert_eq!(scene.textures.len(), 2, "one texture per colour space in use");
    let srgb = &scene.textures[0];
    assert_eq!(srgb.info.color_space, ColorSpace::Srgb);
    assert_eq!((srgb.info.width, srgb.info.height), (2, 2));
    assert_eq!(srgb.info.source, "grey.png");
    assert_close(srgb.pixels[0][0], 0.2158605, 1e-6);
    assert_close(srgb.pixels[3][2], 0.2158605, 1e-6);
    assert_eq!(srgb.pixels[0][3], 1.0);
    let lin = &scene.textures[1];
    assert_eq!(lin.info.color_space, ColorSpace::Linear);
    assert_close(lin.pixels[0][1], 128.0 / 255.0, 1e-6);
    // Default sampler.
    assert_eq!(lin.info.sampler.wrap_s, Wrap::Repeat);
    assert_eq!(lin.info.sampler.min_filter, Filter::Linear);
    assert!(lin.info.sampler.mipmaps);
    let stats = srgb.info.stats.unwrap();
    assert!(stats.constant && stats.monochrome && !stats.black);
    assert_close(stats.min[0], 0.2158605, 1e-6);

    let m = &scene.materials[0];
    assert_eq!(m.name, "m");
    assert_eq!(m.layers.len(), 1);
    let base = &m.layers[0];
    assert_eq!(base.name, "base");
    let albedo = base.medium.albedo.texture().unwrap();
    assert_eq!((albedo.texture, albedo.channels, albedo.factor), (0, Channels::Rgb, [0.5, 0.6, 0.7]));
    let metal = base.medium.metalness.texture().unwrap();
    assert_eq!((metal.texture, metal.channels, metal.factor, metal.uv_set), (1, Channels::B, 0.25, 1));
    let rough = base.surface.roughness.texture().unwrap();
    assert_eq!((rough.texture, rough.channels, rough.factor), (1, Channels::G, 0.75));
    // OPAQUE: alpha ignored.
    assert_eq!(base.macro_.density, Param::Constant(1.0));
    assert_eq!(base.medium.specular.ior, 1.5);
    assert_eq!(m.alpha, AlphaMode::Opaque);
}

#[test]
fn stats_black_monochrome_and_varying() {
    let dir = tempfile::tempdir().unwrap();
    write_png(&dir.path().join("black.png"), 4, 4, |_, _| [0, 0, 0, 255]);
    write_png(&dir.path().join("grad.png"), 4, 4, |x, _| [(x * 60) as u8, (x * 60) as u8, (x * 60) as u8, 255]);
    write_png(&dir.path().join("color.png"), 4, 4, |x, y| [(x * 60) as u8, (y * 60) as u8, 0, 255]);
    let scene = textured_scene(
        dir.path(),
        json!([{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}, "occlusionTexture": {"index": 1, "strength": 0.5},
               "emissiveTexture": {"index": 2}, "emissiveFactor": [1.0, 1.0, 1.0]}]),
        json!([{"uri": "black.png"}, {"uri": "grad.png"}, {"uri": "color.png"}]),
        json!([{"source": 0}, {"source": 1}, {"source": 2}]),
    );
    let black = scene.textures[0].info.stats.unwrap();
    assert!(black.black && black.constant && black.monochrome);
    let grad = scene.textures[1].info.stats.unwrap();
    assert!(!grad.black && !grad.constant && grad.monochrome);
    assert_close(grad.max[0], 180.0 / 255.0, 1e-6);
    let color = scene.textures[2].info.stats.unwrap();
    assert!(!color.black && !color.constant && !color.monochrome);
    let occ = scene.materials[0].occlusion.as_ref().unwrap();
    assert_eq!((occ.texture, occ.channels, occ.factor), (1, Channels::R, 0.5));
    assert_eq!(scene.textures[1].info.color_space, ColorSpace::Linear);
    assert_eq!(scene.textures[2].info.color_space, ColorSpace::Srgb);
}

#[test]
fn sampler_mapping() {
    let dir = tempfile::tempdir().unwrap();
    write_png(&dir.path().join("a.png"), 1, 1, |_, _| [1, 2, 3, 4]);
    let (mut doc, bin) = quad_doc(vec![json!({"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}})]);
    doc["images"] = json!([{"uri": "a.png"}]);
    doc["samplers"] = json!([{"magFilter": 9728, "minFilter": 9729, "wrapS": 33071, "wrapT": 33648}]);
    doc["textures"] = json!([{"source": 0, "sampler": 0}]);
    let path = write_gltf(dir.path(), "s", doc, &bin);
    let scene = load(&path, &opts()).unwrap();
    let s = scene.textures[0].info.sampler;
    assert_eq!((s.wrap_s, s.wrap_t), (Wrap::ClampToEdge, Wrap::MirroredRepeat));
    assert_eq!((s.mag_filter, s.min_filter, s.mipmaps), (Filter::Nearest, Filter::Linear, false));
}

#[test]
fn tangents_for_normal_mapped_materials_only() {
    let dir = tempfile::tempdir().unwrap();
    write_png(&dir.path().join("n.png"), 2, 2, |_, _| [128, 128, 255, 255]);
    let (mut doc, mut bin) = quad_doc(vec![json!({"normalTexture": {"index": 0, "scale": 0.7}}), json!({})]);
    // A second mesh with material 1 (no normal map).
    let pos = bin.floats(&QUAD_POSITIONS, "VEC3");
    doc["meshes"].as_array_mut().unwrap().push(json!({"primitives": [{"attributes": {"POSITION": pos}, "material": 1}]}));
    doc["nodes"] = json!([{"mesh": 0}, {"mesh": 1}]);
    doc["scenes"] = json!([{"nodes": [0, 1]}]);
    doc["images"] = json!([{"uri": "n.png"}]);
    doc["textures"] = json!([{"source": 0}]);
    let path = write_gltf(dir.path(), "tan", doc, &bin);
    let scene = load(&path, &opts()).unwrap();
    let m = &scene.meshes[0];
    let t = m.tangents.as_ref().expect("tangents for a normal-mapped mesh");
    assert_eq!(t.len(), m.positions.len());
    for (t, n) in t.iter().zip(&m.normals) {
        let tv = glam::Vec3::new(t[0], t[1], t[2]);
        assert_close(tv.length(), 1.0, 1e-4);
        assert_close(tv.dot(glam::Vec3::from(*n)), 0.0, 1e-4);
        assert_eq!(t[3].abs(), 1.0);
    }
    // u increases along +X on this quad, so the tangent is +X.
    assert_close(t[0][0], 1.0, 1e-4);
    assert!(scene.meshes[1].tangents.is_none());
    let normal = scene.materials[0].layers[0].surface.normal.as_ref().unwrap();
    assert_eq!((normal.channels, normal.factor), (Channels::Rgb, 0.7));
    assert_eq!(scene.textures[0].info.color_space, ColorSpace::Linear);
}

#[test]
fn file_tangents_are_used() {
    let dir = tempfile::tempdir().unwrap();
    write_png(&dir.path().join("n.png"), 1, 1, |_, _| [128, 128, 255, 255]);
    let (mut doc, mut bin) = quad_doc(vec![json!({"normalTexture": {"index": 0}})]);
    let tan = bin.floats(&[0.0, 1.0, 0.0, -1.0].repeat(4), "VEC4");
    let nor = bin.floats(&[0.0, 0.0, 1.0].repeat(4), "VEC3");
    doc["meshes"][0]["primitives"][0]["attributes"]["TANGENT"] = json!(tan);
    // With NORMAL: tangents are ignored without one.
    doc["meshes"][0]["primitives"][0]["attributes"]["NORMAL"] = json!(nor);
    doc["images"] = json!([{"uri": "n.png"}]);
    doc["textures"] = json!([{"source": 0}]);
    let path = write_gltf(dir.path(), "ft", doc, &bin);
    let scene = load(&path, &opts()).unwrap();
    assert_eq!(scene.meshes[0].tangents.as_ref().unwrap()[2], [0.0, 1.0, 0.0, -1.0]);
}

#[test]
fn clearcoat_layer_over_base() {
    let dir = tempfile::tempdir().unwrap();
    write_png(&dir.path().join("c.png"), 1, 1, |_, _| [255, 200, 0, 255]);
    let mut doc_materials = json!([{
        "name": "coated",
        "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.1, 0.1, 0.5]},
        "alphaMode": "MASK",
        "doubleSided": true,
        "extensions": {"KHR_materials_clearcoat": {
            "clearcoatFactor": 0.8,
            "clearcoatRoughnessFactor": 0.3,
            "clearcoatRoughnessTexture": {"index": 0},
            "clearcoatNormalTexture": {"index": 0, "scale": 0.5}
        }}
    }, {
        "extensions": {"KHR_materials_clearcoat": {"clearcoatFactor": 0.0}}
    }]);
    let (mut doc, bin) = quad_doc(vec![json!({})]);
    doc["materials"] = doc_materials.take();
    doc["extensionsUsed"] = json!(["KHR_materials_clearcoat"]);
    doc["images"] = json!([{"uri": "c.png"}]);
    doc["textures"] = json!([{"source": 0}]);
    let path = write_gltf(dir.path(), "cc", doc, &bin);
    let scene = load(&path, &opts()).unwrap();
    let m = &scene.materials[0];
    assert_eq!(m.layers.len(), 2);
    assert_eq!(m.layers[1].name, "base");
    assert_eq!(m.alpha, AlphaMode::Mask { cutoff: 0.5 });
    assert!(m.double_sided);
    assert_eq!(m.layers[1].macro_.density, Param::Constant(0.5));
    let cc = &m.layers[0];
    assert_eq!(cc.name, "clearcoat");
    assert_eq!(cc.macro_.density, Param::Constant(0.8));
    assert_eq!(cc.macro_.thickness, Param::Constant(0.0));
    let r = cc.surface.roughness.texture().unwrap();
    assert_eq!((r.channels, r.factor), (Channels::G, 0.3));
    let n = cc.surface.normal.as_ref().unwrap();
    assert_eq!((n.channels, n.factor), (Channels::Rgb, 0.5));
    assert_eq!(cc.medium.albedo, Param::Constant([0.0; 3]));
    assert_eq!(cc.medium.metalness, Param::Constant(0.0));
    assert_eq!(cc.medium.transmittance, Param::Constant(1.0));
    assert_eq!(cc.medium.specular.ior, 1.5);
    // The clearcoat normal map asks for tangents.
    assert!(scene.meshes[0].tangents.is_some());
    // Factor 0 without texture: no layer.
    assert_eq!(scene.materials[1].layers.len(), 1);
    assert!(scene.diagnostics.iter().all(|d| d.severity != Severity::Warning), "{:?}", scene.diagnostics);
}

#[test]
fn texture_transform_ior_emissive_strength() {
    let dir = tempfile::tempdir().unwrap();
    write_png(&dir.path().join("e.png"), 1, 1, |_, _| [255, 255, 255, 255]);
    let (mut doc, mut bin) = quad_doc(vec![json!({
        "emissiveFactor": [1.0, 0.5, 0.25],
        "emissiveTexture": {"index": 0, "extensions": {"KHR_texture_transform": {
            "offset": [0.5, 0.25], "rotation": 1.5, "scale": [2.0, 3.0], "texCoord": 1
        }}},
        "extensions": {
            "KHR_materials_emissive_strength": {"emissiveStrength": 4.0},
            "KHR_materials_ior": {"ior": 1.33}
        }
    })]);
    let uv1 = bin.floats(&QUAD_UVS, "VEC2");
    doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_1"] = json!(uv1);
    doc["extensionsUsed"] = json!(["KHR_texture_transform", "KHR_materials_emissive_strength", "KHR_materials_ior"]);
    doc["extensionsRequired"] = json!(["KHR_texture_transform"]);
    doc["images"] = json!([{"uri": "e.png"}]);
    doc["textures"] = json!([{"source": 0}]);
    let path = write_gltf(dir.path(), "tt", doc, &bin);
    let scene = load(&path, &opts()).unwrap();
    let m = &scene.materials[0];
    let e = m.emission.texture().unwrap();
    assert_eq!(e.factor, [4.0, 2.0, 1.0]);
    assert_eq!(e.uv_set, 1);
    let t = e.uv_transform.unwrap();
    assert_eq!((t.offset, t.rotation, t.scale), ([0.5, 0.25], 1.5, [2.0, 3.0]));
    assert_eq!(m.layers[0].medium.specular.ior, 1.33);
    assert_eq!(scene.meshes[0].uv1.as_ref().unwrap()[0], [0.0, 1.0]);
    assert!(scene.diagnostics.is_empty(), "{:?}", scene.diagnostics);
}

#[test]
fn unsupported_extensions() {
    let dir = tempfile::tempdir().unwrap();
    let (mut doc, bin) =
        quad_doc(vec![json!({"extensions": {"ADOBE_materials_thin_transparency": {"transmissionFactor": 0.5}}})]);
    doc["extensionsUsed"] = json!(["ADOBE_materials_thin_transparency"]);
    let path = write_gltf(dir.path(), "used", doc.clone(), &bin);
    let scene = load(&path, &opts()).unwrap();
    let d = scene.diagnostics.iter().find(|d| d.code == "unsupported-extension").unwrap();
    assert_eq!((d.severity, d.location.as_str()), (Severity::Warning, "/extensionsUsed/0"));
    assert!(scene.diagnostics.iter().any(|d| d.location == "/materials/0/extensions/ADOBE_materials_thin_transparency"));

    doc["extensionsRequired"] = json!(["ADOBE_materials_thin_transparency"]);
    let path = write_gltf(dir.path(), "required", doc, &bin);
    let e = err_of(load(&path, &opts()));
    assert!(matches!(e, ImportError::UnsupportedRequiredExtension { .. }));
    let msg = e.to_string();
    assert!(msg.contains("required.gltf") && msg.contains("ADOBE_materials_thin_transparency"), "{msg}");
}

#[test]
fn glb_with_embedded_image_and_u8_uvs() {
    let (mut doc, mut bin) = quad_doc(vec![json!({"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}})]);
    let png = png_bytes(2, 1, |x, _| [if x == 0 { 255 } else { 0 }, 0, 0, 255]);
    let view = bin.view(&png);
    doc["images"] = json!([{"bufferView": view, "mimeType": "image/png"}]);
    doc["textures"] = json!([{"source": 0}]);
    // Normalised u8 UVs on TEXCOORD_1.
    let uv_view = bin.view(&[0, 255, 255, 255, 255, 0, 0, 0]);
    bin.accessors.push(json!({"bufferView": uv_view, "componentType": 5121, "normalized": true, "count": 4, "type": "VEC2"}));
    doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_1"] = json!(bin.accessors.len() - 1);
    let bytes = glb_bytes(doc, &bin);
    // Recognised by content: a GLB named .gltf.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("binary.gltf");
    std::fs::write(&path, &bytes).unwrap();
    let scene = load(&path, &opts()).unwrap();
    assert_eq!(scene.meshes[0].indices.len(), 6);
    assert_eq!(scene.meshes[0].uv1.as_ref().unwrap()[0], [0.0, 1.0]);
    let t = &scene.textures[0];
    assert_eq!(t.info.source, format!("bufferView {view}"));
    assert_eq!(t.pixels, vec![[1.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0]]);
}

#[test]
fn data_uris_and_percent_encoding_and_strips() {
    use base64::Engine as _;
    let dir = tempfile::tempdir().unwrap();
    write_png(&dir.path().join("my tex.png"), 1, 1, |_, _| [0, 0, 0, 0]);
    let mut bin = Bin::default();
    let pos = bin.floats(&QUAD_POSITIONS, "VEC3");
    let strip = bin.u32_indices(&[0, 1, 3, 2]);
    let nor = bin.floats(&[0.0, 0.0, 1.0].repeat(4), "VEC3");
    let png = png_bytes(1, 1, |_, _| [255, 255, 255, 255]);
    let b64 = base64::engine::general_purpose::STANDARD;
    let doc = json!({
        "asset": {"version": "2.0"},
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [
            {"attributes": {"POSITION": pos, "NORMAL": nor}, "indices": strip, "mode": 5, "material": 0},
            {"attributes": {"POSITION": pos}, "mode": 1}
        ]}],
        "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}, "emissiveTexture": {"index": 1}}],
        "images": [{"uri": format!("data:image/png;base64,{}", b64.encode(&png))}, {"uri": "my%20tex.png"}],
        "textures": [{"source": 0}, {"source": 1}],
    });
    let mut doc = finish(doc, &bin, None);
    doc["buffers"][0]["uri"] = json!(format!("data:application/octet-stream;base64,{}", b64.encode(&bin.data)));
    let bytes = serde_json::to_vec(&doc).unwrap();
    let scene = load_bytes(&bytes, dir.path(), "mem.gltf", &opts()).unwrap();
    assert_eq!(scene.source, "mem.gltf");
    assert_eq!(scene.meshes.len(), 1, "the lines primitive is skipped");
    assert_eq!(scene.meshes[0].indices, vec![0, 1, 3, 3, 1, 2]);
    assert!(scene
        .diagnostics
        .iter()
        .any(|d| d.code == "primitive-mode-unsupported" && d.location == "/meshes/0/primitives/1/mode"));
    assert_eq!(scene.instances.len(), 1);
    assert_eq!(scene.textures[0].info.source, "data:");
    assert_eq!(scene.textures[0].pixels, vec![[1.0; 4]]);
    assert_eq!(scene.textures[1].info.source, "my tex.png");
    assert!(scene.textures[1].info.stats.unwrap().black);
}

#[test]
fn materials_only_reads_no_buffer_or_image() {
    let dir = tempfile::tempdir().unwrap();
    let (mut doc, bin) = quad_doc(vec![json!({"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}})]);
    doc["images"] = json!([{"uri": "missing.png"}]);
    doc["textures"] = json!([{"source": 0}]);
    let doc = finish(doc, &bin, Some("missing.bin"));
    let path = dir.path().join("m.gltf");
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    let o = ImportOptions { geometry: false, ..Default::default() };
    let scene = load(&path, &o).unwrap();
    assert!(scene.meshes.is_empty() && scene.instances.is_empty());
    assert_eq!(scene.materials.len(), 1);
    assert_eq!(scene.textures.len(), 1);
    let t = &scene.textures[0];
    assert_eq!((t.info.width, t.info.height, t.info.stats), (0, 0, None));
    assert_eq!(t.info.source, "missing.png");
    assert!(t.pixels.is_empty());
    // With geometry the missing buffer is an error naming it.
    let e = err_of(load(&path, &opts())).to_string();
    assert!(e.contains("m.gltf") && e.contains("missing.bin"), "{e}");
}

#[test]
fn outside_paths_are_refused_unless_allowed() {
    let dir = tempfile::tempdir().unwrap();
    let sub = dir.path().join("asset");
    std::fs::create_dir(&sub).unwrap();
    write_png(&dir.path().join("outside.png"), 1, 1, |_, _| [9, 9, 9, 255]);
    let (mut doc, bin) = quad_doc(vec![json!({"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}})]);
    doc["images"] = json!([{"uri": "textures/../../outside.png"}]);
    doc["textures"] = json!([{"source": 0}]);
    let path = write_gltf(&sub, "o", doc.clone(), &bin);
    let e = err_of(load(&path, &opts()));
    assert!(matches!(e, ImportError::Refused { .. }), "{e}");
    let msg = e.to_string();
    assert!(msg.contains("o.gltf") && msg.contains("textures/../../outside.png"), "{msg}");
    let allow = ImportOptions { allow_outside_textures: true, ..Default::default() };
    let scene = load(&path, &allow).unwrap();
    assert_eq!(scene.textures[0].info.width, 1);

    // Absolute paths too, and buffers as well as images.
    let abs = dir.path().join("outside.png").display().to_string();
    doc["images"] = json!([{"uri": abs}]);
    let path = write_gltf(&sub, "abs", doc.clone(), &bin);
    assert!(matches!(err_of(load(&path, &opts())), ImportError::Refused { .. }));
    assert!(load(&path, &allow).is_ok());
    let mut d = finish(doc, &bin, Some("../o.bin"));
    d["images"] = json!([{"uri": "x.png"}]);
    let path = sub.join("buf.gltf");
    std::fs::write(&path, serde_json::to_vec(&d).unwrap()).unwrap();
    let e = err_of(load(&path, &opts()));
    assert!(matches!(e, ImportError::Refused { .. }) && e.to_string().contains("buffer 0"), "{e}");
}

/// The access policy on real paths: a link inside the folder pointing out is refused (and
/// allowed with its target's folder as a root), `..` that stays inside is fine, a folder
/// named like a texture is refused.
#[cfg(unix)]
#[test]
fn the_access_policy_follows_links_and_wants_regular_files() {
    let dir = tempfile::tempdir().unwrap();
    let (sub, elsewhere) = (dir.path().join("asset"), dir.path().join("elsewhere"));
    std::fs::create_dir_all(sub.join("textures")).unwrap();
    std::fs::create_dir(&elsewhere).unwrap();
    write_png(&elsewhere.join("secret.png"), 1, 1, |_, _| [9, 9, 9, 255]);
    std::os::unix::fs::symlink(elsewhere.join("secret.png"), sub.join("textures/link.png")).unwrap();
    let (mut doc, bin) = quad_doc(vec![json!({"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}})]);
    doc["textures"] = json!([{"source": 0}]);
    doc["images"] = json!([{"uri": "textures/link.png"}]);
    let path = write_gltf(&sub, "link", doc.clone(), &bin);
    let e = err_of(load(&path, &opts()));
    let real = elsewhere.canonicalize().unwrap().join("secret.png");
    assert!(matches!(e, ImportError::Refused { .. }), "{e}");
    let msg = e.to_string();
    assert!(msg.contains("\"textures/link.png\"") && msg.contains(&real.display().to_string()), "{msg}");
    assert!(msg.contains("outside the asset's folder and every allowed root"), "{msg}");
    let allow = ImportOptions { allow_roots: vec![elsewhere.clone()], ..opts() };
    assert_eq!(load(&path, &allow).unwrap().textures[0].info.width, 1);

    // `..` that stays inside the folder.
    write_png(&sub.join("inside.png"), 2, 1, |_, _| [1, 2, 3, 255]);
    doc["images"] = json!([{"uri": "textures/../inside.png"}]);
    let path = write_gltf(&sub, "dots", doc.clone(), &bin);
    assert_eq!(load(&path, &opts()).unwrap().textures[0].info.width, 2);

    // A folder named like a texture.
    std::fs::create_dir(sub.join("folder.png")).unwrap();
    doc["images"] = json!([{"uri": "folder.png"}]);
    let path = write_gltf(&sub, "folder", doc, &bin);
    let e = err_of(load(&path, &opts())).to_string();
    assert!(e.contains("\"folder.png\"") && e.contains("which is a folder, not a regular file"), "{e}");
}

/// A buffer that is a FIFO with no writer is refused from its metadata, never opened for a
/// blocking read.
#[cfg(unix)]
#[test]
fn a_fifo_buffer_is_refused_without_blocking() {
    let dir = tempfile::tempdir().unwrap();
    let (doc, bin) = quad_doc(vec![]);
    let path = write_gltf(dir.path(), "fifo", doc, &bin);
    let fifo = dir.path().join("fifo.bin");
    std::fs::remove_file(&fifo).unwrap();
    let c = std::ffi::CString::new(fifo.as_os_str().as_encoded_bytes()).unwrap();
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let t = std::time::Instant::now();
    let e = err_of(load(&path, &opts())).to_string();
    assert!(t.elapsed() < std::time::Duration::from_secs(1), "{:?}", t.elapsed());
    assert!(e.contains("\"fifo.bin\"") && e.contains("which is a FIFO, not a regular file"), "{e}");
}

#[test]
fn blend_alpha_from_texture_and_unlit_and_sheen() {
    let dir = tempfile::tempdir().unwrap();
    write_png(&dir.path().join("a.png"), 1, 1, |_, _| [255, 255, 255, 128]);
    let (mut doc, bin) = quad_doc(vec![
        json!({"alphaMode": "BLEND", "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 0.5], "baseColorTexture": {"index": 0}}}),
        json!({"extensions": {"KHR_materials_unlit": {}}, "pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.3, 0.4, 1.0]}}),
        json!({"extensions": {"KHR_materials_sheen": {"sheenColorFactor": [0.9, 0.8, 0.7], "sheenRoughnessFactor": 0.4, "sheenRoughnessTexture": {"index": 0}}}}),
        json!({"alphaMode": "MASK", "alphaCutoff": 0.3}),
    ]);
    doc["images"] = json!([{"uri": "a.png"}]);
    doc["textures"] = json!([{"source": 0}]);
    doc["extensionsRequired"] = json!(["KHR_materials_unlit", "KHR_materials_sheen"]);
    doc["extensionsUsed"] = json!(["KHR_materials_unlit", "KHR_materials_sheen"]);
    let path = write_gltf(dir.path(), "b", doc, &bin);
    let scene = load(&path, &opts()).unwrap();
    let d = scene.materials[0].layers[0].macro_.density.texture().unwrap();
    assert_eq!((d.channels, d.factor), (Channels::A, 0.5));
    assert_eq!(scene.materials[0].alpha, AlphaMode::Blend);
    assert_close(scene.textures[d.texture].pixels[0][3], 128.0 / 255.0, 1e-6);
    let unlit = &scene.materials[1];
    assert_eq!(unlit.emission, Param::Constant([0.2, 0.3, 0.4]));
    assert_eq!(unlit.layers[0].medium.albedo, Param::Constant([0.0; 3]));
    let sheen = &scene.materials[2].layers[0].medium.sheen;
    assert_eq!(sheen.color, Param::Constant([0.9, 0.8, 0.7]));
    let r = sheen.roughness.texture().unwrap();
    assert_eq!((r.channels, r.factor), (Channels::A, 0.4));
    assert_eq!(scene.materials[3].alpha, AlphaMode::Mask { cutoff: 0.3 });
}

#[test]
fn punctual_lights() {
    let dir = tempfile::tempdir().unwrap();
    let (mut doc, bin) = quad_doc(vec![]);
    doc["extensionsUsed"] = json!(["KHR_lights_punctual"]);
    doc["extensions"] = json!({"KHR_lights_punctual": {"lights": [
        {"type": "directional", "color": [1.0, 0.5, 0.5], "intensity": 2.0},
        {"type": "point", "intensity": 40.0, "range": 5.0},
        {"type": "spot", "spot": {"innerConeAngle": 0.2, "outerConeAngle": 0.5}},
        {"type": "area"}
    ]}});
    // Rotated 90 degrees about X: -Z becomes +Y (quaternion for +90 about X).
    let s = std::f32::consts::FRAC_1_SQRT_2;
    doc["nodes"] = json!([{"mesh": 0}, {"rotation": [s, 0.0, 0.0, s], "extensions": {"KHR_lights_punctual": {"light": 0}}},
                          {"translation": [1.0, 2.0, 3.0], "extensions": {"KHR_lights_punctual": {"light": 1}}},
                          {"extensions": {"KHR_lights_punctual": {"light": 2}}},
                          {"extensions": {"KHR_lights_punctual": {"light": 3}}}]);
    doc["scenes"] = json!([{"nodes": [0, 1, 2, 3, 4]}]);
    let path = write_gltf(dir.path(), "l", doc, &bin);
    let scene = load(&path, &opts()).unwrap();
    assert_eq!(scene.lights.len(), 3);
    let l = &scene.lights[0];
    assert_eq!(l.kind, LightKind::Directional);
    assert_close(l.direction[1], 1.0, 1e-5);
    assert_eq!(l.color, [1.0, 0.5, 0.5]);
    assert_eq!(l.intensity, 2.0);
    let p = &scene.lights[1];
    assert_eq!((p.kind, p.position, p.intensity, p.range), (LightKind::Point, [1.0, 2.0, 3.0], 40.0, Some(5.0)));
    assert_eq!(scene.lights[2].kind, LightKind::Spot { inner_cone_angle: 0.2, outer_cone_angle: 0.5 });
    assert_eq!(scene.lights[2].direction, [0.0, 0.0, -1.0]);
    assert!(scene.diagnostics.iter().any(|d| d.code == "light-unsupported"));
}

#[test]
fn color_0_and_texcoord_2_and_3_are_read_and_later_sets_warned() {
    let dir = tempfile::tempdir().unwrap();
    write_png(&dir.path().join("c.png"), 1, 1, |_, _| [255, 255, 255, 255]);
    let (mut doc, mut bin) = quad_doc(vec![json!({
        "pbrMetallicRoughness": {"baseColorTexture": {"index": 0, "texCoord": 3}},
        "emissiveTexture": {"index": 0, "texCoord": 5},
    })]);
    // COLOR_0 as normalized UNSIGNED_SHORT VEC4 (the spec allows float, ubyte, ushort).
    let colors: Vec<u8> = [[65535u16, 0, 32768, 65535], [0, 65535, 0, 65535], [0, 0, 65535, 0], [65535, 65535, 65535, 65535]]
        .iter()
        .flatten()
        .flat_map(|c| c.to_le_bytes())
        .collect();
    let view = bin.view(&colors);
    bin.accessors.push(json!({"bufferView": view, "componentType": 5123, "normalized": true, "count": 4, "type": "VEC4"}));
    let color = bin.accessors.len() - 1;
    let uv2 = bin.floats(&[0.2; 8], "VEC2");
    let uv3 = bin.floats(&[0.3; 8], "VEC2");
    let uv4 = bin.floats(&[0.4; 8], "VEC2");
    let nor = bin.floats(&[0.0, 0.0, 1.0].repeat(4), "VEC3");
    let attributes = &mut doc["meshes"][0]["primitives"][0]["attributes"];
    for (name, acc) in [
        ("COLOR_0", color),
        ("TEXCOORD_1", uv2),
        ("TEXCOORD_2", uv2),
        ("TEXCOORD_3", uv3),
        ("TEXCOORD_4", uv4),
        ("NORMAL", nor),
    ] {
        attributes[name] = json!(acc);
    }
    doc["images"] = json!([{"uri": "c.png"}]);
    doc["textures"] = json!([{"source": 0}]);
    let scene = load(&write_gltf(dir.path(), "vc", doc, &bin), &opts()).unwrap();
    let m = &scene.meshes[0];
    let c = m.colors.as_ref().expect("COLOR_0");
    assert_close(c[0][2], 32768.0 / 65535.0, 1e-6);
    assert_eq!(c[1], [0.0, 1.0, 0.0, 1.0]);
    assert_eq!(c[2][3], 0.0);
    assert_eq!(m.extra_uvs.len(), 2, "TEXCOORD_2 and _3; _4 is past the renderer's sets");
    assert_eq!(m.extra_uvs[1][0], [0.3, 0.3]);
    let warned =
        |pointer: &str| scene.diagnostics.iter().any(|d| d.code == "texcoord-set-unsupported" && d.location == pointer);
    assert!(warned("/meshes/0/primitives/0/attributes/TEXCOORD_4"));
    assert!(warned("/materials/0/emissiveTexture"), "{:?}", scene.diagnostics);
    let layer = &scene.materials[0].layers[0];
    assert_eq!(layer.medium.albedo.texture().unwrap().uv_set, 3);
    assert_eq!(scene.materials[0].emission.texture().unwrap().uv_set, 0, "set 5 falls back to set 0");
    // A VEC2 COLOR_0 is refused, naming the accessor.
    let (mut doc, mut bin) = quad_doc(vec![]);
    let bad = bin.floats(&[1.0; 8], "VEC2");
    doc["meshes"][0]["primitives"][0]["attributes"]["COLOR_0"] = json!(bad);
    let e = err_of(load(&write_gltf(dir.path(), "bad", doc, &bin), &opts())).to_string();
    assert!(e.contains("COLOR_0") && e.contains("VEC2 FLOAT"), "{e}");
}

#[test]
fn mikktspace_tangents_follow_the_uv_set_the_normal_map_reads() {
    let dir = tempfile::tempdir().unwrap();
    write_png(&dir.path().join("n.png"), 1, 1, |_, _| [128, 128, 255, 255]);
    // TEXCOORD_0's u runs along +X (QUAD_UVS), TEXCOORD_1's along +Y.
    let tangent_x = |tex_coord: u32| {
        let (mut doc, mut bin) = quad_doc(vec![json!({"normalTexture": {"index": 0, "texCoord": tex_coord}})]);
        let uv1 = bin.floats(&[0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 0.0], "VEC2");
        doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_1"] = json!(uv1);
        doc["images"] = json!([{"uri": "n.png"}]);
        doc["textures"] = json!([{"source": 0}]);
        let scene = load(&write_gltf(dir.path(), &format!("t{tex_coord}"), doc, &bin), &opts()).unwrap();
        scene.meshes[0].tangents.as_ref().unwrap()[0]
    };
    let t0 = tangent_x(0);
    assert_close(t0[0], 1.0, 1e-4);
    let t1 = tangent_x(1);
    assert_close(t1[1], 1.0, 1e-4);
    assert_close(t1[0], 0.0, 1e-4);
}

/// A quad with materials "red" (its own) and "blue" (variant "night"), variants "day"
/// and "night".
fn variants_doc(mappings: serde_json::Value) -> (serde_json::Value, Bin) {
    let (mut doc, bin) = quad_doc(vec![json!({"name": "red"}), json!({"name": "blue"})]);
    doc["extensionsUsed"] = json!(["KHR_materials_variants"]);
    doc["extensions"] = json!({"KHR_materials_variants": {"variants": [{"name": "day"}, {"name": "night"}]}});
    doc["meshes"][0]["primitives"][0]["extensions"] = json!({"KHR_materials_variants": {"mappings": mappings}});
    (doc, bin)
}

#[test]
fn khr_materials_variants_select_the_mapped_material() {
    let dir = tempfile::tempdir().unwrap();
    let (doc, bin) = variants_doc(json!([{"material": 1, "variants": [1]}]));
    let path = write_gltf(dir.path(), "v", doc, &bin);
    let with = |v: Option<&str>| ImportOptions { material_variant: v.map(str::to_string), ..opts() };
    let scene = load(&path, &opts()).unwrap();
    assert_eq!(scene.material_variants, vec!["day", "night"]);
    assert_eq!(scene.material_document().material_variants, vec!["day", "night"]);
    assert_eq!(scene.meshes[0].material, Some(0), "no selection: the primitive's own material");
    assert_eq!(load(&path, &with(Some("night"))).unwrap().meshes[0].material, Some(1));
    assert_eq!(load(&path, &with(Some("day"))).unwrap().meshes[0].material, Some(0), "unmapped: its own");
    assert!(!scene.diagnostics.iter().any(|d| d.code == "unsupported-extension"));
    // A name the file lacks: an error naming it and listing the variants.
    let e = err_of(load(&path, &with(Some("dusk"))));
    assert!(matches!(e, ImportError::UnknownVariant { .. }));
    assert!(e.to_string().contains("\"dusk\"") && e.to_string().contains("\"day\", \"night\""), "{e}");
    // A file without variants.
    let (doc, bin) = quad_doc(vec![]);
    let e = err_of(load(&write_gltf(dir.path(), "none", doc, &bin), &with(Some("night")))).to_string();
    assert!(e.contains("the asset has none"), "{e}");
}

#[test]
fn khr_materials_variants_mappings_out_of_range_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    for (mappings, needle) in [
        (json!([{"material": 7, "variants": [1]}]), "/mappings/0/material is not one of the file's 2 materials"),
        (json!([{"material": 1, "variants": [0, 2]}]), "/mappings/0/variants/1 is not one of the file's 2 variants"),
        (json!([{"material": 1}]), "/mappings/0/variants is missing"),
        (json!({"material": 1}), "mappings is missing or not an array"),
    ] {
        let (doc, bin) = variants_doc(mappings);
        let e = err_of(load(&write_gltf(dir.path(), "bad", doc, &bin), &opts())).to_string();
        assert!(e.contains(needle), "{e}");
        assert!(e.contains("/meshes/0/primitives/0/extensions/KHR_materials_variants"), "{e}");
    }
}

#[test]
fn khr_materials_pbr_specular_glossiness_maps_onto_the_model() {
    let dir = tempfile::tempdir().unwrap();
    write_png(&dir.path().join("sg.png"), 1, 1, |_, _| [255, 255, 255, 64]);
    let sg = |ext: serde_json::Value| json!({"extensions": {"KHR_materials_pbrSpecularGlossiness": ext}});
    let (mut doc, bin) = quad_doc(vec![
        sg(json!({"diffuseFactor": [0.5, 0.25, 0.125, 1.0], "specularFactor": [0.02, 0.04, 0.08], "glossinessFactor": 0.75})),
        sg(json!({"specularGlossinessTexture": {"index": 0}, "glossinessFactor": 0.5})),
    ]);
    doc["extensionsUsed"] = json!(["KHR_materials_pbrSpecularGlossiness"]);
    doc["images"] = json!([{"uri": "sg.png"}]);
    doc["textures"] = json!([{"source": 0}]);
    let scene = load(&write_gltf(dir.path(), "sg", doc, &bin), &opts()).unwrap();
    assert!(!scene.diagnostics.iter().any(|d| d.code == "unsupported-extension" || d.code == "extension-ignored"));
    let base = &scene.materials[0].layers[0];
    assert_eq!(base.medium.albedo, Param::Constant([0.5, 0.25, 0.125]));
    assert_eq!(base.medium.metalness, Param::Constant(0.0));
    assert_eq!(base.medium.specular.ior, 1.5);
    // F0 = 0.04 (IOR 1.5) x colour = the specular factor.
    let Param::Constant(c) = base.medium.specular.color else { panic!("constant specular colour") };
    for (c, f0) in c.iter().zip([0.02, 0.04, 0.08]) {
        assert_close(c * 0.04, f0, 1e-7);
    }
    assert_eq!(base.surface.roughness, Param::Constant(0.25));
    // Textured glossiness: a derived texture whose alpha is the roughness, 1 - 0.5 x alpha.
    let base = &scene.materials[1].layers[0];
    let rough = base.surface.roughness.texture().expect("roughness texture");
    assert_eq!((rough.channels, rough.factor), (Channels::A, 1.0));
    assert_close(scene.textures[rough.texture].pixels[0][3], 1.0 - 0.5 * 64.0 / 255.0, 1e-6);
    let spec = base.medium.specular.color.texture().expect("specular texture");
    assert_ne!(spec.texture, rough.texture);
    assert_eq!(scene.textures[spec.texture].info.color_space, ColorSpace::Srgb);
    assert_close(spec.factor[0] * 0.04, 1.0, 1e-6);
}

/// An accessor over `bytes` (its own view): `component` type code, `normalized`, `ty`.
fn raw_accessor(bin: &mut Bin, bytes: &[u8], component: u32, normalized: bool, count: usize, ty: &str) -> usize {
    let view = bin.view(bytes);
    let mut acc = json!({"bufferView": view, "componentType": component, "count": count, "type": ty});
    if normalized {
        acc["normalized"] = json!(true);
    }
    bin.accessors.push(acc);
    bin.accessors.len() - 1
}

#[test]
fn khr_mesh_quantization_attributes_are_read_and_types_outside_it_refused() {
    // The quad as SHORT positions (x 2 to scale), normalized BYTE normals (VEC3, padded to 4
    // bytes by byteStride), UNSIGNED_BYTE (not normalized) texcoords.
    let positions: Vec<u8> =
        [[0i16, 0, 0, 0], [2, 0, 0, 0], [2, 2, 0, 0], [0, 2, 0, 0]].iter().flatten().flat_map(|c| c.to_le_bytes()).collect();
    let normals: Vec<u8> = [[0i8, 0, 127, 0]; 4].iter().flatten().map(|&c| c as u8).collect();
    let uvs: Vec<u8> = vec![0, 1, 1, 1, 1, 0, 0, 0];
    let build = |quantized: bool, normal_component: u32| {
        let mut bin = Bin::default();
        let pos = raw_accessor(&mut bin, &positions, 5122, false, 4, "VEC3");
        bin.views[bin.accessors[pos]["bufferView"].as_u64().unwrap() as usize]["byteStride"] = json!(8);
        let nor = raw_accessor(&mut bin, &normals, normal_component, true, 4, "VEC3");
        bin.views[bin.accessors[nor]["bufferView"].as_u64().unwrap() as usize]["byteStride"] = json!(4);
        let uv = raw_accessor(&mut bin, &uvs, 5121, false, 4, "VEC2");
        let idx = bin.u16_indices(&QUAD_INDICES);
        let mut doc = json!({
            "asset": {"version": "2.0"},
            "nodes": [{"mesh": 0}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": pos, "NORMAL": nor, "TEXCOORD_0": uv}, "indices": idx}]}],
        });
        if quantized {
            doc["extensionsUsed"] = json!(["KHR_mesh_quantization"]);
            doc["extensionsRequired"] = json!(["KHR_mesh_quantization"]);
        }
        (doc, bin)
    };
    let dir = tempfile::tempdir().unwrap();
    let (doc, bin) = build(true, 5120);
    let scene = load(&write_gltf(dir.path(), "q", doc, &bin), &opts()).unwrap();
    let m = &scene.meshes[0];
    assert_eq!(m.positions, vec![[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 2.0, 0.0], [0.0, 2.0, 0.0]]);
    assert_eq!(m.normals[0], [0.0, 0.0, 1.0]);
    assert_eq!(m.uv0[0], [0.0, 1.0], "unnormalized UNSIGNED_BYTE: the integer itself");
    // Without the extension, integer positions are refused, naming it.
    let (doc, bin) = build(false, 5120);
    let e = err_of(load(&write_gltf(dir.path(), "nq", doc, &bin), &opts())).to_string();
    assert!(e.contains("POSITION") && e.contains("KHR_mesh_quantization"), "{e}");
    // With it, a normalized UNSIGNED_BYTE normal is outside its table: refused.
    let (doc, bin) = build(true, 5121);
    let e = err_of(load(&write_gltf(dir.path(), "bad", doc, &bin), &opts())).to_string();
    assert!(e.contains("NORMAL") && e.contains("VEC3 UNSIGNED_BYTE normalized") && e.contains("VEC3 BYTE normalized"), "{e}");
}

#[test]
fn ext_texture_webp_is_decoded() {
    let dir = tempfile::tempdir().unwrap();
    let img = image::RgbaImage::from_fn(2, 1, |x, _| image::Rgba([if x == 0 { 255 } else { 0 }, 0, 0, 255]));
    img.save_with_format(dir.path().join("t.webp"), image::ImageFormat::WebP).unwrap();
    let (mut doc, bin) = quad_doc(vec![json!({"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}})]);
    doc["extensionsUsed"] = json!(["EXT_texture_webp"]);
    doc["extensionsRequired"] = json!(["EXT_texture_webp"]);
    doc["images"] = json!([{"uri": "t.webp"}]);
    // No core source: the extension's is the only one.
    doc["textures"] = json!([{"extensions": {"EXT_texture_webp": {"source": 0}}}]);
    let scene = load(&write_gltf(dir.path(), "webp", doc.clone(), &bin), &opts()).unwrap();
    assert_eq!(scene.textures[0].pixels, vec![[1.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0]]);
    assert_eq!(scene.textures[0].info.source, "t.webp");
    doc["textures"] = json!([{"extensions": {"EXT_texture_webp": {"source": 3}}}]);
    let e = err_of(load(&write_gltf(dir.path(), "bad", doc, &bin), &opts())).to_string();
    assert!(e.contains("/textures/0/extensions/EXT_texture_webp/source: image 3 does not exist"), "{e}");
}

#[test]
fn compression_extensions_are_refused_when_required_and_fall_back_when_used() {
    let dir = tempfile::tempdir().unwrap();
    for ext in ["KHR_draco_mesh_compression", "EXT_meshopt_compression", "KHR_texture_basisu"] {
        let (mut doc, bin) = quad_doc(vec![]);
        doc["extensionsUsed"] = json!([ext]);
        doc["extensionsRequired"] = json!([ext]);
        let e = err_of(load(&write_gltf(dir.path(), "req", doc.clone(), &bin), &opts()));
        assert!(matches!(e, ImportError::UnsupportedRequiredExtension { .. }));
        assert!(e.to_string().contains(ext) && e.to_string().contains("cannot decode"), "{e}");
        // Only used: the uncompressed data is read, with a warning naming the extension.
        doc.as_object_mut().unwrap().remove("extensionsRequired");
        let scene = load(&write_gltf(dir.path(), "used", doc, &bin), &opts()).unwrap();
        let d = scene.diagnostics.iter().find(|d| d.code == "unsupported-extension").unwrap();
        assert!(d.message.contains(ext) && d.message.contains("fallback"), "{}", d.message);
        assert_eq!(scene.meshes[0].positions.len(), 6);
    }
    // Draco used, but POSITION has no fallback data.
    let (mut doc, bin) = quad_doc(vec![]);
    doc["extensionsUsed"] = json!(["KHR_draco_mesh_compression"]);
    doc["meshes"][0]["primitives"][0]["extensions"] =
        json!({"KHR_draco_mesh_compression": {"bufferView": 0, "attributes": {"POSITION": 0}}});
    let mut doc = finish(doc, &bin, Some("used.bin"));
    doc["accessors"][0].as_object_mut().unwrap().remove("bufferView");
    std::fs::write(dir.path().join("draco.gltf"), serde_json::to_vec(&doc).unwrap()).unwrap();
    let e = err_of(load(&dir.path().join("draco.gltf"), &opts())).to_string();
    assert!(e.contains("KHR_draco_mesh_compression") && e.contains("no uncompressed fallback"), "{e}");
    // Basis Universal: the fallback source with a warning; none at all is refused.
    write_png(&dir.path().join("f.png"), 1, 1, |_, _| [9, 9, 9, 255]);
    let (mut doc, bin) = quad_doc(vec![json!({"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}})]);
    doc["extensionsUsed"] = json!(["KHR_texture_basisu"]);
    doc["images"] = json!([{"uri": "f.png"}, {"uri": "f.ktx2"}]);
    doc["textures"] = json!([{"source": 0, "extensions": {"KHR_texture_basisu": {"source": 1}}}]);
    let scene = load(&write_gltf(dir.path(), "basis", doc.clone(), &bin), &opts()).unwrap();
    assert_eq!(scene.textures[0].info.source, "f.png");
    assert!(scene
        .diagnostics
        .iter()
        .any(|d| d.code == "texture-extension-fallback" && d.location == "/textures/0/extensions/KHR_texture_basisu"));
    doc["textures"] = json!([{"extensions": {"KHR_texture_basisu": {"source": 1}}}]);
    let e = err_of(load(&write_gltf(dir.path(), "basis2", doc, &bin), &opts())).to_string();
    assert!(e.contains("/textures/0") && e.contains("no fallback source"), "{e}");
    // A meshopt fallback buffer without data.
    let (mut doc, bin) = quad_doc(vec![]);
    doc["extensionsUsed"] = json!(["EXT_meshopt_compression"]);
    let mut doc = finish(doc, &bin, Some("used.bin"));
    doc["buffers"] = json!([{"byteLength": bin.data.len(), "extensions": {"EXT_meshopt_compression": {"fallback": true}}}]);
    std::fs::write(dir.path().join("meshopt.gltf"), serde_json::to_vec(&doc).unwrap()).unwrap();
    let e = err_of(load(&dir.path().join("meshopt.gltf"), &opts())).to_string();
    assert!(e.contains("EXT_meshopt_compression's fallback and holds no data"), "{e}");
}
