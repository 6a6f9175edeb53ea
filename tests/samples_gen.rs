//! The checked-in samples are exactly what `cargo xtask generate-samples` writes (the
//! generator's library, called here), and the importer reads them into the materials they
//! are meant to show.

mod common;
use common::{lacquer, root};

use std::collections::BTreeSet;

use lacquer_schema::{Layer, Param};
use serde_json::Value;

/// The checked-in samples: every .glb in samples/ (the generator's own list is checked
/// against this set below, so neither can drift).
fn files() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(root().join("samples"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".glb"))
        .collect();
    v.sort();
    v
}

/// The most a sample may weigh.
const MAX_BYTES: usize = 120_000;

const LAYERED: &str = "LACQUER_materials_layered";

#[test]
fn checked_in_samples_match_the_generator() {
    let dir = tempfile::tempdir().unwrap();
    xtask::samples::write_all(dir.path()).unwrap_or_else(|e| panic!("generate-samples failed: {e}"));
    for name in &files() {
        let fresh = std::fs::read(dir.path().join(name)).unwrap();
        let checked_in = std::fs::read(root().join("samples").join(name))
            .unwrap_or_else(|e| panic!("samples/{name}: {e} (run `cargo xtask generate-samples samples`)"));
        assert!(
            fresh == checked_in,
            "samples/{name} differs from the generator's output: run `cargo xtask generate-samples samples` \
             (and re-bless the goldens if the renders change)"
        );
        assert!(fresh.len() < MAX_BYTES, "{name} is {} bytes", fresh.len());
    }
    // Deterministic: a second run writes the same bytes.
    let again = tempfile::tempdir().unwrap();
    xtask::samples::write_all(again.path()).unwrap();
    for name in &files() {
        assert_eq!(std::fs::read(dir.path().join(name)).unwrap(), std::fs::read(again.path().join(name)).unwrap(), "{name}");
    }
    // The generator writes exactly the checked-in set, and their USD versions under usd/
    // (generated, not checked in: see tests/usd_cli.rs).
    let mut written: Vec<String> =
        std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    written.sort();
    let mut expected = files();
    expected.push("usd".into());
    expected.sort();
    assert_eq!(written, expected);
}

/// A checked-in sample's JSON chunk and BIN chunk, checking the GLB container on the way.
fn glb(name: &str) -> (Value, Vec<u8>) {
    let bytes = std::fs::read(root().join("samples").join(name)).unwrap();
    let u32_at = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap()) as usize;
    assert_eq!(&bytes[0..4], b"glTF", "{name}");
    assert_eq!(u32_at(4), 2, "{name}: GLB version");
    assert_eq!(u32_at(8), bytes.len(), "{name}: total length");
    let jlen = u32_at(12);
    assert_eq!(&bytes[16..20], b"JSON", "{name}");
    assert_eq!(jlen % 4, 0, "{name}");
    let doc: Value = serde_json::from_slice(&bytes[20..20 + jlen]).unwrap_or_else(|e| panic!("{name}: JSON chunk: {e}"));
    let b = 20 + jlen;
    let blen = u32_at(b);
    assert_eq!(&bytes[b + 4..b + 8], b"BIN\0", "{name}");
    assert_eq!(b + 8 + blen, bytes.len(), "{name}");
    assert_eq!(doc["buffers"][0]["byteLength"].as_u64(), Some(blen as u64), "{name}");
    (doc, bytes[b + 8..].to_vec())
}

/// Every extension named under an `extensions` object anywhere in `v`.
fn extensions_in(v: &Value, out: &mut BTreeSet<String>) {
    match v {
        Value::Object(map) => {
            for (k, x) in map {
                if k == "extensions" {
                    out.extend(x.as_object().expect("extensions is an object").keys().cloned());
                }
                extensions_in(x, out);
            }
        }
        Value::Array(a) => a.iter().for_each(|x| extensions_in(x, out)),
        _ => {}
    }
}

/// The extension each `ext_<name>.glb` sweeps.
fn swept_extension(file: &str) -> Option<String> {
    let ext = file.strip_prefix("ext_")?.strip_suffix(".glb")?;
    Some(match ext {
        "texture_transform" | "lights_punctual" => format!("KHR_{ext}"),
        _ => format!("KHR_materials_{ext}"),
    })
}

#[test]
fn every_sample_is_glb_and_lists_the_extensions_it_uses() {
    for name in &files() {
        let (doc, bin) = glb(name);
        assert_eq!(doc["asset"]["version"], "2.0", "{name}");
        for v in doc["bufferViews"].as_array().unwrap() {
            let end = v["byteOffset"].as_u64().unwrap_or(0) + v["byteLength"].as_u64().unwrap();
            assert!(end as usize <= bin.len(), "{name}: {v}");
        }
        let count = |k: &str| doc[k].as_array().map_or(0, Vec::len);
        for m in doc["meshes"].as_array().unwrap() {
            for p in m["primitives"].as_array().unwrap() {
                assert!(p["material"].as_u64().unwrap() < count("materials") as u64, "{name}: {p}");
                for a in p["attributes"].as_object().unwrap().values().chain([&p["indices"]]) {
                    assert!(a.as_u64().unwrap() < count("accessors") as u64, "{name}: {p}");
                }
            }
        }
        let mut found = BTreeSet::new();
        extensions_in(&doc, &mut found);
        let used: BTreeSet<String> = doc["extensionsUsed"]
            .as_array()
            .map(|a| a.iter().map(|v| v.as_str().unwrap().to_string()).collect())
            .unwrap_or_default();
        assert_eq!(found, used, "{name}: the extensions used are exactly those listed in extensionsUsed");
        assert!(doc.get("extensionsRequired").is_none(), "{name}: every sample has a core fallback");
        if let Some(ext) = swept_extension(name) {
            assert!(used.contains(&ext), "{name} does not use {ext}");
        }
    }
    assert!(glb("talk_materials.glb").0["extensionsUsed"].as_array().unwrap().contains(&Value::from(LAYERED)));
}

/// The talk's materials as the file writes them: every `LACQUER_materials_layered` entry
/// is version 1 and its layers are the model's own `Layer`s.
fn talk_layers() -> (Value, Vec<(String, Vec<Layer>)>) {
    let (doc, _) = glb("talk_materials.glb");
    let mut out = vec![];
    for m in materials(&doc) {
        let Some(ext) = m["extensions"].get(LAYERED) else { continue };
        assert_eq!(ext["version"], 1, "{m}");
        let keys: BTreeSet<&str> = ext.as_object().unwrap().keys().map(String::as_str).collect();
        assert_eq!(keys, BTreeSet::from(["layers", "version"]), "{m}");
        let layers: Vec<Layer> = serde_json::from_value(ext["layers"].clone())
            .unwrap_or_else(|e| panic!("{}: the layers are not Vec<lacquer_schema::Layer>: {e}", m["name"]));
        assert!(!layers.is_empty(), "{m}");
        out.push((m["name"].as_str().unwrap().to_string(), layers));
    }
    (doc, out)
}

const TALK: [&str; 10] = [
    "colored metal",
    "thin film covered colored metal",
    "lacquered wood",
    "carbon fiber",
    "glazed carbon fiber",
    "tinted glazed carbon fiber",
    "double-layered ice with scattering",
    "glass hw blend",
    "glass hw dual blend",
    "glass ss refraction",
];

fn texture_indices(v: &Value, out: &mut Vec<u64>) {
    match v {
        Value::Object(map) => {
            if let Some(t) = map.get("texture") {
                out.push(t.as_u64().expect("a texture index"));
            }
            map.values().for_each(|x| texture_indices(x, out));
        }
        Value::Array(a) => a.iter().for_each(|x| texture_indices(x, out)),
        _ => {}
    }
}

#[test]
fn talk_materials_are_layered_materials_of_the_model() {
    let (doc, talk) = talk_layers();
    let names: Vec<&str> = talk.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, TALK);
    let textures = doc["textures"].as_array().unwrap().len() as u64;
    for m in materials(&doc) {
        let mut idx = vec![];
        texture_indices(&m["extensions"], &mut idx);
        assert!(idx.iter().all(|&i| i < textures), "{}: texture indices {idx:?} of {textures}", m["name"]);
    }
    let get = |n: &str| &talk.iter().find(|(name, _)| name == n).unwrap().1;
    let c = |p: &Param<f32>| match p {
        Param::Constant(v) => *v,
        Param::Texture(_) => panic!("textured"),
    };
    // The talk's art setup of a clear glaze: albedo none, transmittance 1, absorption
    // (0.98, 0.89, 0.83), low roughness; over carbon fiber, and (as lacquer) over wood.
    for n in ["glazed carbon fiber", "lacquered wood"] {
        let glaze = &get(n)[0];
        assert_eq!(get(n).len(), 2, "{n}");
        assert_eq!(glaze.medium.albedo, Param::Constant([0.0; 3]), "{n}");
        assert_eq!(c(&glaze.medium.transmittance), 1.0, "{n}");
        assert_eq!(glaze.medium.absorption.color, [0.98, 0.89, 0.83], "{n}");
        assert!(c(&glaze.surface.roughness) <= 0.1, "{n}");
    }
    assert!(get("tinted glazed carbon fiber")[0].medium.absorption.color != [0.98, 0.89, 0.83]);
    for n in ["carbon fiber", "glazed carbon fiber", "tinted glazed carbon fiber"] {
        let fiber = get(n).last().unwrap();
        assert!(fiber.medium.albedo.texture().is_some(), "{n}: albedo");
        assert!(fiber.surface.normal.is_some(), "{n}: normal map");
        assert!(fiber.surface.roughness.texture().is_some(), "{n}: roughness");
        assert!(fiber.surface.anisotropy.direction.is_some(), "{n}: anisotropy direction");
    }
    let wood = get("lacquered wood").last().unwrap();
    assert!(wood.medium.albedo.texture().is_some() && c(&wood.medium.transmittance) == 0.0);
    assert!(c(&wood.surface.roughness) >= 0.5);
    assert!(get("colored metal")[0].thin_film.is_none());
    assert!(get("thin film covered colored metal")[0].thin_film.is_some());
    assert_eq!(c(&get("colored metal")[0].medium.metalness), 1.0);
    let ice = get("double-layered ice with scattering");
    assert_eq!(ice.len(), 2);
    for l in ice {
        assert!(c(&l.medium.transmittance) > 0.0 && c(&l.medium.scattering) > 0.0 && c(&l.macro_.thickness) > 0.0, "{l:?}");
    }
    // The three transmission paths: scalar transmittance blended; tinted (RGB) blended
    // and thin; refraction with thickness and scattering, not blended.
    let alpha = |n: &str| by_name(&doc, n)["alphaMode"].as_str().unwrap_or("OPAQUE").to_string();
    // (The model has no RGB transmittance: the tint is absorption over a layer's thickness;
    // a substrate with thickness takes the refraction path.)
    let blend = get("glass hw blend");
    assert_eq!(alpha("glass hw blend"), "BLEND");
    assert_eq!(blend.len(), 1);
    assert_eq!(blend[0].medium.absorption.distance, None);
    assert_eq!((c(&blend[0].macro_.thickness), c(&blend[0].medium.scattering)), (0.0, 0.0));
    let dual = get("glass hw dual blend");
    assert_eq!(alpha("glass hw dual blend"), "BLEND");
    assert!(dual[0].medium.absorption.distance.is_some() && c(&dual[0].macro_.thickness) > 0.0);
    let [r, g, b] = dual[0].medium.absorption.color;
    assert!(r != g || g != b, "dual blend glass is tinted");
    assert!(dual.iter().all(|l| c(&l.medium.scattering) == 0.0 && c(&l.medium.transmittance) == 1.0));
    assert_eq!(c(&dual.last().unwrap().macro_.thickness), 0.0, "a thin-walled substrate");
    let ss = get("glass ss refraction");
    assert_eq!(alpha("glass ss refraction"), "OPAQUE");
    let ss = ss.last().unwrap();
    assert!(c(&ss.macro_.thickness) > 0.5 && c(&ss.medium.scattering) > 0.0);
    // A backdrop (wall and floor) behind the rows, with a texture to refract.
    let nodes = doc["nodes"].as_array().unwrap();
    for n in ["backdrop wall", "backdrop floor"] {
        assert!(nodes.iter().any(|x| x["name"] == n), "no {n}");
    }
    assert!(by_name(&doc, "backdrop checker")["pbrMetallicRoughness"].get("baseColorTexture").is_some());
}

/// The model's JSON with every texture index removed: the importer renumbers textures
/// (one glTF texture read as colour and as data becomes two), nothing else.
fn without_texture_indices(v: &Value) -> Value {
    match v {
        Value::Object(map) => Value::Object(
            map.iter()
                .filter(|(k, _)| k.as_str() != "texture")
                .map(|(k, x)| (k.clone(), without_texture_indices(x)))
                .collect(),
        ),
        Value::Array(a) => Value::Array(a.iter().map(without_texture_indices).collect()),
        other => other.clone(),
    }
}

#[test]
fn talk_materials_import_as_written() {
    let (_, talk) = talk_layers();
    let doc = inspect("talk_materials.glb");
    for (name, layers) in &talk {
        let m = by_name(&doc, name);
        // Through the text, as inspect writes it (`to_value` widens f32 to f64 digits).
        let text = serde_json::to_string(layers).unwrap();
        let want = without_texture_indices(&serde_json::from_str(&text).unwrap());
        assert_eq!(without_texture_indices(&m["layers"]), want, "{name}");
    }
    let textures = doc["textures"].as_array().unwrap();
    let space = |b: &Value| textures[b["texture"].as_u64().unwrap() as usize]["color_space"].clone();
    let fiber = by_name(&doc, "carbon fiber")["layers"][0].clone();
    assert_eq!(space(&fiber["medium"]["albedo"]), "srgb");
    assert_eq!(space(&fiber["surface"]["normal"]), "linear");
    assert_eq!(space(&fiber["surface"]["roughness"]), "linear");
    assert_eq!(by_name(&doc, "glass hw blend")["alpha"]["mode"], "blend");
    assert_eq!(by_name(&doc, "glass ss refraction")["alpha"]["mode"], "opaque");
}

/// The three glasses are meant for the compiler's three transmission paths (chosen
/// automatically: the layered extension holds layers only, not the material's path).
#[test]
fn talk_glasses_take_the_three_transmission_paths() {
    let scene = lacquer_importer::load(&root().join("samples/talk_materials.glb"), &Default::default()).unwrap();
    let infos: Vec<_> = scene.textures.iter().map(|t| t.info.clone()).collect();
    let path = |name: &str| {
        let m = scene.materials.iter().find(|m| m.name == name).unwrap_or_else(|| panic!("no {name}"));
        // After the passes: the grey glass's one channel of transmission takes the hardware blend.
        let mode = lacquer_compiler::compile_material(m, &infos).unwrap().blend;
        serde_json::to_value(mode).unwrap().as_str().unwrap().to_string()
    };
    assert_eq!(path("glass hw blend"), "premultiplied_alpha");
    assert_eq!(path("glass hw dual blend"), "dual_source");
    assert_eq!(path("glass ss refraction"), "refraction");
    assert_eq!(path("double-layered ice with scattering"), "refraction");
    for opaque in ["colored metal", "carbon fiber", "glazed carbon fiber", "lacquered wood"] {
        assert_eq!(path(opaque), "opaque", "{opaque}");
    }
}

fn inspect(name: &str) -> Value {
    let path = root().join("samples").join(name);
    let out = lacquer().arg("inspect").arg(&path).arg("--json").output().unwrap();
    assert!(out.status.success(), "inspect {name}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("inspect {name} --json: {e}"))
}

fn materials(doc: &Value) -> &Vec<Value> {
    doc["materials"].as_array().expect("materials array")
}

fn by_name<'a>(doc: &'a Value, name: &str) -> &'a Value {
    materials(doc).iter().find(|m| m["name"] == name).unwrap_or_else(|| panic!("no material `{name}`"))
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("{v} is not a constant"))
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-6
}

#[test]
fn metal_rough_grid_sweeps_metalness_and_roughness() {
    let doc = inspect("metal_rough_grid.glb");
    assert_eq!(materials(&doc).len(), 25);
    for row in 0..5 {
        for col in 0..5 {
            let (metal, rough) = (col as f64 / 4.0, row as f64 / 4.0);
            let m = by_name(&doc, &format!("metal {metal:.2} rough {rough:.2}"));
            let layers = m["layers"].as_array().unwrap();
            assert_eq!(layers.len(), 1, "{m}");
            let base = &layers[0];
            assert!(close(num(&base["medium"]["metalness"]), metal), "{m}");
            assert!(close(num(&base["surface"]["roughness"]), rough), "{m}");
        }
    }
}

#[test]
fn clearcoat_sweep_has_a_coat_layer_per_factor() {
    let doc = inspect("clearcoat_sweep.glb");
    assert_eq!(materials(&doc).len(), 5);
    let mut coats = 0;
    for factor in [0.0, 0.25, 0.5, 0.75, 1.0] {
        let m = by_name(&doc, &format!("clearcoat {factor:.2}"));
        let layers = m["layers"].as_array().unwrap();
        let base = layers.last().unwrap();
        assert!(close(num(&base["surface"]["roughness"]), 0.6), "{m}");
        assert!(close(num(&base["medium"]["metalness"]), 0.0), "{m}");
        if layers.len() == 1 {
            // An importer may drop a coat of factor 0; no other coat may go missing.
            assert_eq!(factor, 0.0, "clearcoat {factor} has no coat layer: {m}");
            continue;
        }
        assert_eq!(layers.len(), 2, "{m}");
        let coat = &layers[0];
        assert!(close(num(&coat["macro"]["density"]), factor), "coat density of {m}");
        assert!(close(num(&coat["surface"]["roughness"]), 0.05), "coat roughness of {m}");
        coats += 1;
    }
    assert!(coats >= 4);
}

#[test]
fn textured_normal_binds_its_three_textures() {
    let doc = inspect("textured_normal.glb");
    assert_eq!(materials(&doc).len(), 1);
    let textures = doc["textures"].as_array().unwrap();
    assert_eq!(textures.len(), 3, "{doc}");
    for t in textures {
        assert_eq!((t["width"].as_u64(), t["height"].as_u64()), (Some(64), Some(64)), "{t}");
    }
    let base = materials(&doc)[0]["layers"].as_array().unwrap().last().unwrap().clone();
    let albedo = &base["medium"]["albedo"];
    assert!(albedo.get("texture").is_some(), "albedo is not textured: {albedo}");
    assert_eq!(textures[albedo["texture"].as_u64().unwrap() as usize]["color_space"], "srgb");
    let normal = &base["surface"]["normal"];
    assert!(normal.get("texture").is_some(), "no normal map: {base}");
    assert_eq!(textures[normal["texture"].as_u64().unwrap() as usize]["color_space"], "linear");
    assert_eq!(base["surface"]["roughness"]["channels"], "g", "{base}");
    assert_eq!(base["medium"]["metalness"]["channels"], "b", "{base}");
}

/// The substrate (last layer) of material `name`.
fn base<'a>(doc: &'a Value, name: &str) -> &'a Value {
    let m = by_name(doc, name);
    m["layers"].as_array().unwrap().last().unwrap_or_else(|| panic!("{name} has no layers"))
}

fn nums(v: &Value) -> Vec<f64> {
    v.as_array().unwrap_or_else(|| panic!("{v} is not a constant colour")).iter().map(num).collect()
}

fn close_all(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| close(*x, *y))
}

const FIVE: [f64; 5] = [0.0, 0.25, 0.5, 0.75, 1.0];

fn rgb(c: [f64; 3]) -> String {
    format!("{:.2} {:.2} {:.2}", c[0], c[1], c[2])
}

#[test]
fn iridescence_sweep_maps_onto_the_thin_film() {
    let doc = inspect("ext_iridescence.glb");
    assert_eq!(materials(&doc).len(), 25);
    for t in [200.0, 350.0, 500.0, 650.0, 800.0] {
        for f in FIVE {
            let film = &base(&doc, &format!("iridescence {f:.2} thickness {t:.0}"))["thin_film"];
            assert!(close(num(&film["intensity"]), f), "{film}");
            assert!(close(num(&film["thickness_max"]), t), "{film}");
            assert!(close(num(&film["thickness_min"]), 100.0), "{film}");
            assert!(close(num(&film["ior"]), 1.3), "{film}");
        }
    }
}

#[test]
fn transmission_sweep_maps_onto_the_transmittance() {
    let doc = inspect("ext_transmission.glb");
    for f in FIVE {
        let b = base(&doc, &format!("transmission {f:.2}"));
        assert!(close(num(&b["medium"]["transmittance"]), f), "{b}");
    }
    assert!(by_name(&doc, "backdrop checker")["layers"][0]["medium"]["albedo"].get("texture").is_some());
}

#[test]
fn volume_sweep_maps_thickness_and_attenuation() {
    let doc = inspect("ext_volume.glb");
    let check = |name: String, thickness: f64, color: [f64; 3], distance: f64| {
        let b = base(&doc, &name);
        assert!(close(num(&b["medium"]["transmittance"]), 1.0), "{name}: {b}");
        assert!(close(num(&b["macro"]["thickness"]), thickness), "{name}: {b}");
        assert!(close_all(&nums(&b["medium"]["absorption"]["color"]), &color), "{name}: {b}");
        assert!(close(num(&b["medium"]["absorption"]["distance"]), distance), "{name}: {b}");
    };
    for t in [0.0, 0.2, 0.4, 0.6, 0.8] {
        check(format!("volume thickness {t:.2}"), t, [0.9, 0.35, 0.1], 0.4);
    }
    for a in [0.1, 0.2, 0.4, 0.8, 1.6] {
        check(format!("volume distance {a:.2}"), 0.8, [0.9, 0.35, 0.1], a);
    }
    for c in [[0.9, 0.2, 0.2], [0.2, 0.9, 0.2], [0.2, 0.2, 0.9], [0.9, 0.9, 0.2], [0.5, 0.5, 0.5]] {
        check(format!("volume color {}", rgb(c)), 0.8, c, 0.4);
    }
}

#[test]
fn ior_sweep_maps_onto_the_specular_ior() {
    let doc = inspect("ext_ior.glb");
    assert_eq!(materials(&doc).len(), 15);
    for n in [1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5] {
        for (name, transmittance) in [(format!("ior {n:.2}"), 0.0), (format!("ior {n:.2} transmission"), 1.0)] {
            let b = base(&doc, &name);
            assert!(close(num(&b["medium"]["specular"]["ior"]), n), "{name}: {b}");
            assert!(close(num(&b["medium"]["transmittance"]), transmittance), "{name}: {b}");
        }
    }
}

#[test]
fn specular_sweep_maps_strength_and_colour() {
    let doc = inspect("ext_specular.glb");
    for c in [[1.0, 1.0, 1.0], [1.0, 0.2, 0.2], [0.2, 1.0, 0.2], [0.2, 0.2, 1.0], [2.0, 2.0, 2.0]] {
        for f in FIVE {
            let name = format!("specular {f:.2} color {}", rgb(c));
            let s = &base(&doc, &name)["medium"]["specular"];
            assert!(close(num(&s["strength"]), f), "{name}: {s}");
            assert!(close_all(&nums(&s["color"]), &c), "{name}: {s}");
        }
    }
}

#[test]
fn sheen_sweep_maps_colour_and_roughness() {
    let doc = inspect("ext_sheen.glb");
    for c in [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [1.0, 0.3, 0.3], [0.3, 1.0, 0.3], [0.3, 0.3, 1.0]] {
        for r in FIVE {
            let name = format!("sheen {} rough {r:.2}", rgb(c));
            let s = &base(&doc, &name)["medium"]["sheen"];
            assert!(close_all(&nums(&s["color"]), &c), "{name}: {s}");
            assert!(close(num(&s["roughness"]), r), "{name}: {s}");
        }
    }
}

const ROTATIONS: [f64; 3] = [0.0, std::f64::consts::FRAC_PI_4, std::f64::consts::FRAC_PI_2];

#[test]
fn anisotropy_sweep_maps_strength_and_rotation_and_carries_tangents() {
    let doc = inspect("ext_anisotropy.glb");
    for rot in ROTATIONS {
        for s in FIVE {
            let name = format!("anisotropy {s:.2} rotation {rot:.2}");
            let a = &base(&doc, &name)["surface"]["anisotropy"];
            assert!(close(num(&a["strength"]), s), "{name}: {a}");
            assert!((num(&a["rotation"]) - rot).abs() < 1e-6, "{name}: {a}");
        }
    }
    // No material is normal mapped, so the file gives the tangents itself.
    let (gltf, _) = glb("ext_anisotropy.glb");
    for m in gltf["meshes"].as_array().unwrap() {
        let accessor = &gltf["accessors"][m["primitives"][0]["attributes"]["TANGENT"].as_u64().unwrap() as usize];
        assert_eq!((accessor["type"].as_str(), accessor["componentType"].as_u64()), (Some("VEC4"), Some(5126)));
    }
}

/// Anisotropy needs a tangent frame: every mesh whose material is anisotropic keeps one.
#[test]
fn anisotropic_meshes_import_with_tangents() {
    let scene = lacquer_importer::load(&root().join("samples/ext_anisotropy.glb"), &Default::default()).unwrap();
    let mut anisotropic = 0;
    for mesh in &scene.meshes {
        let material = &scene.materials[mesh.material.unwrap()];
        if material.needs_tangents() {
            anisotropic += 1;
            assert!(mesh.tangents.is_some(), "{}: no tangents", mesh.name);
        }
    }
    assert!(anisotropic >= 10, "{anisotropic} anisotropic meshes");
}

#[test]
fn dispersion_sweep_maps_onto_the_dispersion() {
    let doc = inspect("ext_dispersion.glb");
    for f in FIVE {
        let name = format!("dispersion {f:.2}");
        let b = base(&doc, &name);
        assert!(close(num(&b["medium"]["dispersion"]), f), "{name}: {b}");
        assert!(close(num(&b["medium"]["transmittance"]), 1.0), "{name}: {b}");
        assert!(close(num(&b["macro"]["thickness"]), 0.8), "{name}: {b}");
        assert!(close(num(&b["medium"]["specular"]["ior"]), 1.7), "{name}: {b}");
    }
}

#[test]
fn diffuse_transmission_sweep_maps_factor_and_colour() {
    let doc = inspect("ext_diffuse_transmission.glb");
    for c in [[1.0, 1.0, 1.0], [1.0, 0.4, 0.1], [0.2, 0.6, 1.0]] {
        for f in FIVE {
            let name = format!("diffuse transmission {f:.2} color {}", rgb(c));
            let m = &base(&doc, &name)["medium"];
            assert!(close(num(&m["diffuse_transmission"]), f), "{name}: {m}");
            assert!(close_all(&nums(&m["diffuse_transmission_color"]), &c), "{name}: {m}");
        }
    }
}

#[test]
fn emissive_strength_sweep_scales_the_emission() {
    let doc = inspect("ext_emissive_strength.glb");
    for s in [0.0, 0.5, 1.0, 2.0, 4.0] {
        let name = format!("emissive strength {s:.2}");
        let e = nums(&by_name(&doc, &name)["emission"]);
        assert!(close_all(&e, &[s, 0.45 * s, 0.1 * s]), "{name}: {e:?}");
    }
}

#[test]
fn texture_transform_sweep_maps_onto_uv_transforms() {
    let doc = inspect("ext_texture_transform.glb");
    assert_eq!(materials(&doc).len(), 12);
    let pi = std::f64::consts::PI;
    let mut cases = vec![];
    for o in [[0.0, 0.0], [0.25, 0.0], [0.0, 0.25], [0.5, 0.5]] {
        cases.push((format!("offset {:.2} {:.2}", o[0], o[1]), o, 0.0, [1.0, 1.0]));
    }
    for r in [0.0, pi / 6.0, pi / 4.0, pi / 2.0] {
        cases.push((format!("rotation {r:.2}"), [0.0, 0.0], r, [1.0, 1.0]));
    }
    for s in [[1.0, 1.0], [2.0, 2.0], [0.5, 0.5], [2.0, 1.0]] {
        cases.push((format!("scale {:.2} {:.2}", s[0], s[1]), [0.0, 0.0], 0.0, s));
    }
    for (name, offset, rotation, scale) in cases {
        let t = &base(&doc, &name)["medium"]["albedo"]["uv_transform"];
        assert!(close_all(&nums(&t["offset"]), &offset), "{name}: {t}");
        assert!((num(&t["rotation"]) - rotation).abs() < 1e-6, "{name}: {t}");
        assert!(close_all(&nums(&t["scale"]), &scale), "{name}: {t}");
    }
}

#[test]
fn lights_sample_has_a_point_a_spot_and_a_directional_light() {
    let (gltf, _) = glb("ext_lights_punctual.glb");
    let lights = gltf["extensions"]["KHR_lights_punctual"]["lights"].as_array().unwrap();
    let mut types: Vec<&str> = lights.iter().map(|l| l["type"].as_str().unwrap()).collect();
    types.sort();
    assert_eq!(types, ["directional", "point", "spot"]);
    let used: Vec<u64> = gltf["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|n| n["extensions"]["KHR_lights_punctual"]["light"].as_u64())
        .collect();
    assert_eq!(used.len(), 3);
    assert!((0..3).all(|i| used.contains(&i)));
    // The importer reads all three (point and spot lights since the scene has them).
    let scene = lacquer_importer::load(&root().join("samples/ext_lights_punctual.glb"), &Default::default()).unwrap();
    let mut kinds: Vec<String> =
        scene.lights.iter().map(|l| serde_json::to_value(l).unwrap()["kind"]["type"].as_str().unwrap().to_string()).collect();
    kinds.sort();
    assert_eq!(kinds, ["directional", "point", "spot"], "{:?}", scene.diagnostics);
    let spot = scene.lights.iter().find(|l| l.name == "spot").unwrap();
    assert!(spot.direction[1] < -0.99, "the spot points down: {:?}", spot.direction);
}

/// Every sample imports without a warning or an error.
#[test]
fn samples_import_without_warnings() {
    for name in &files() {
        let scene = lacquer_importer::load(&root().join("samples").join(name), &Default::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let bad: Vec<String> = scene
            .diagnostics
            .iter()
            .filter(|d| !matches!(d.severity, lacquer_schema::Severity::Info))
            .map(|d| format!("{}: {}", d.code, d.message))
            .collect();
        assert!(bad.is_empty(), "{name}: {bad:?}");
    }
}
