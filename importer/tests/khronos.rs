//! The Khronos material test files (JSON only, no buffers or images), materials only:
//! the copies vendored in `tests/data/khronos-materials` (see tests/data/SOURCES.md).

use std::path::{Path, PathBuf};

use lacquer_importer::{load, ImportOptions};
use lacquer_schema::{Param, Severity};
use serde_json::Value;

const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/data/khronos-materials");

fn files() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(DIR)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "gltf"))
        .collect();
    v.sort();
    v
}

fn materials_only() -> ImportOptions {
    ImportOptions { geometry: false, ..Default::default() }
}

#[test]
fn every_file_imports() {
    let files = files();
    assert!(files.len() >= 10, "{} files in {DIR}", files.len());
    for path in files {
        let scene = load(&path, &materials_only()).unwrap_or_else(|e| panic!("{e}"));
        let json: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
        let n = json["materials"].as_array().map_or(0, |m| m.len());
        assert_eq!(scene.materials.len(), n, "{}", path.display());
        assert!(scene.meshes.is_empty());
        for m in &scene.materials {
            assert_eq!(m.layers.last().unwrap().name, "base");
        }
        for t in &scene.textures {
            assert!(t.info.stats.is_none() && t.info.width == 0);
        }
        // Every binding indexes an existing scene texture.
        let doc = scene.material_document();
        let text = serde_json::to_value(&doc).unwrap();
        fn check(v: &Value, n: usize) {
            match v {
                Value::Object(o) => {
                    if let (Some(t), Some(_)) = (o.get("texture"), o.get("channels")) {
                        assert!((t.as_u64().unwrap() as usize) < n);
                    }
                    o.values().for_each(|v| check(v, n));
                }
                Value::Array(a) => a.iter().for_each(|v| check(v, n)),
                _ => {}
            }
        }
        check(&text, scene.textures.len());
        // Unsupported extensions are warnings, not errors.
        for used in json["extensionsUsed"].as_array().into_iter().flatten() {
            let used = used.as_str().unwrap();
            if !lacquer_importer::SUPPORTED_EXTENSIONS.contains(&used) {
                assert!(
                    scene.diagnostics.iter().any(|d| d.severity == Severity::Warning && d.message.contains(used)),
                    "{}: no warning for {used}",
                    path.display()
                );
            }
        }
    }
}

#[test]
fn clearcoat_test_factors() {
    let path = Path::new(DIR).join("ClearCoatTest.gltf");
    let scene = load(&path, &materials_only()).unwrap();
    let json: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    let mut coated = 0;
    for (i, mj) in json["materials"].as_array().unwrap().iter().enumerate() {
        let m = &scene.materials[i];
        assert_eq!(m.name, mj["name"].as_str().unwrap_or(""));
        let cc = &mj["extensions"]["KHR_materials_clearcoat"];
        let factor = cc["clearcoatFactor"].as_f64().unwrap_or(0.0) as f32;
        let has_layer = factor > 0.0 || cc.get("clearcoatTexture").is_some();
        if !has_layer {
            assert_eq!(m.layers.len(), 1, "material {i}");
            continue;
        }
        coated += 1;
        assert_eq!(m.layers.len(), 2, "material {i}");
        let layer = &m.layers[0];
        assert_eq!(layer.name, "clearcoat");
        assert_eq!(layer.macro_.density.factor(), factor, "material {i} density");
        assert_eq!(layer.macro_.density.texture().is_some(), cc.get("clearcoatTexture").is_some());
        let rough = cc["clearcoatRoughnessFactor"].as_f64().unwrap_or(0.0) as f32;
        assert_eq!(layer.surface.roughness.factor(), rough, "material {i} roughness");
        assert_eq!(layer.surface.roughness.texture().is_some(), cc.get("clearcoatRoughnessTexture").is_some());
        match cc.get("clearcoatNormalTexture") {
            Some(n) => {
                let b = layer.surface.normal.as_ref().unwrap();
                assert_eq!(b.factor, n["scale"].as_f64().unwrap_or(1.0) as f32);
                assert_eq!(scene.textures[b.texture].info.color_space, lacquer_schema::ColorSpace::Linear);
            }
            None => assert!(layer.surface.normal.is_none()),
        }
        assert_eq!(layer.medium.transmittance, Param::Constant(1.0));
        assert_eq!(layer.medium.albedo, Param::Constant([0.0; 3]));
        // The base layer keeps the core values.
        let bc = &mj["pbrMetallicRoughness"]["baseColorFactor"];
        if let Some(bc) = bc.as_array() {
            let rgb: Vec<f32> = bc.iter().take(3).map(|v| v.as_f64().unwrap() as f32).collect();
            assert_eq!(m.layers[1].medium.albedo.factor().to_vec(), rgb);
        }
    }
    assert!(coated >= 5, "only {coated} coated materials");
}

#[test]
fn emissive_strength_and_ior_from_real_files() {
    let scene = load(&Path::new(DIR).join("CompareEmissiveStrength.gltf"), &materials_only()).unwrap();
    let json: Value =
        serde_json::from_slice(&std::fs::read(Path::new(DIR).join("CompareEmissiveStrength.gltf")).unwrap()).unwrap();
    for (i, mj) in json["materials"].as_array().unwrap().iter().enumerate() {
        let s = mj["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"].as_f64().unwrap_or(1.0) as f32;
        let f: Vec<f32> =
            mj["emissiveFactor"].as_array().map_or(vec![0.0; 3], |a| a.iter().map(|v| v.as_f64().unwrap() as f32).collect());
        let got = scene.materials[i].emission.factor();
        for k in 0..3 {
            assert!((got[k] - f[k] * s).abs() < 1e-5, "material {i}");
        }
    }
    let scene = load(&Path::new(DIR).join("IORTestGrid.gltf"), &materials_only()).unwrap();
    let json: Value = serde_json::from_slice(&std::fs::read(Path::new(DIR).join("IORTestGrid.gltf")).unwrap()).unwrap();
    for (i, mj) in json["materials"].as_array().unwrap().iter().enumerate() {
        let ior = mj["extensions"]["KHR_materials_ior"]["ior"].as_f64().unwrap_or(1.5) as f32;
        assert_eq!(scene.materials[i].layers.last().unwrap().medium.specular.ior, ior);
    }
}

// ---------------------------------------------------------------------------------------
// Every extension parameter of every material of every file, table-driven: each checker
// reads the extension's JSON (or `{}` when the material lacks the extension, so that the
// spec defaults are checked too) and asserts what the model holds.

use lacquer_schema::{Channels, ColorSpace, Material, Scene, TextureBinding};

/// One material of one file.
struct Case<'a> {
    what: String,
    file: &'a Value,
    material: &'a Value,
    scene: &'a Scene,
}

fn num(v: &Value, key: &str, default: f32) -> f32 {
    v.get(key).map_or(default, |x| x.as_f64().unwrap() as f32)
}

fn rgb(v: &Value, key: &str, default: [f32; 3]) -> [f32; 3] {
    match v.get(key) {
        None => default,
        Some(a) => {
            let a: Vec<f32> = a.as_array().unwrap().iter().map(|x| x.as_f64().unwrap() as f32).collect();
            [a[0], a[1], a[2]]
        }
    }
}

impl Case<'_> {
    /// A binding made from the textureInfo `info`: the same glTF texture (through its
    /// image), channels, colour space, texCoord (KHR_texture_transform's overrides) and
    /// UV transform.
    fn binding<T>(&self, b: &TextureBinding<T>, info: &Value, channels: Channels, cs: ColorSpace, what: &str) {
        let w = format!("{} {what}", self.what);
        assert_eq!(b.channels, channels, "{w}: channels");
        let tex = &self.scene.textures[b.texture].info;
        assert_eq!(tex.color_space, cs, "{w}: colour space");
        let index = info["index"].as_u64().unwrap() as usize;
        let image = self.file["textures"][index]["source"].as_u64().unwrap() as usize;
        let uri = self.file["images"][image]["uri"].as_str().unwrap();
        assert_eq!(tex.source, uri, "{w}: texture");
        let tt = info.get("extensions").and_then(|e| e.get("KHR_texture_transform"));
        let tex_coord = tt.and_then(|t| t.get("texCoord")).or(info.get("texCoord")).map_or(0, |v| v.as_u64().unwrap() as u32);
        assert_eq!(b.uv_set, tex_coord, "{w}: texCoord");
        match tt {
            None => assert!(b.uv_transform.is_none(), "{w}: uv transform"),
            Some(t) => {
                let u = b.uv_transform.unwrap();
                let pair = |k: &str, d: [f32; 2]| {
                    t.get(k).map_or(d, |a| [a[0].as_f64().unwrap() as f32, a[1].as_f64().unwrap() as f32])
                };
                assert_eq!(u.offset, pair("offset", [0.0, 0.0]), "{w}: offset");
                assert_eq!(u.scale, pair("scale", [1.0, 1.0]), "{w}: scale");
                assert_eq!(u.rotation, num(t, "rotation", 0.0), "{w}: rotation");
            }
        }
    }

    /// factor (or default) times an optional linear texture's `channels`.
    #[allow(clippy::too_many_arguments)]
    fn scalar(&self, p: &Param<f32>, ext: &Value, key: &str, default: f32, tex_key: &str, channels: Channels) {
        assert_eq!(p.factor(), num(ext, key, default), "{} {key}", self.what);
        match ext.get(tex_key) {
            Some(info) => self.binding(p.texture().expect(tex_key), info, channels, ColorSpace::Linear, tex_key),
            None => assert!(p.texture().is_none(), "{} {tex_key}: unexpected texture", self.what),
        }
    }

    /// RGB factor (or default) times an optional sRGB texture's RGB.
    fn color(&self, p: &Param<[f32; 3]>, ext: &Value, key: &str, default: [f32; 3], tex_key: &str) {
        assert_eq!(p.factor(), rgb(ext, key, default), "{} {key}", self.what);
        match ext.get(tex_key) {
            Some(info) => self.binding(p.texture().expect(tex_key), info, Channels::Rgb, ColorSpace::Srgb, tex_key),
            None => assert!(p.texture().is_none(), "{} {tex_key}: unexpected texture", self.what),
        }
    }

    fn unlit(&self) -> bool {
        self.material["extensions"].get("KHR_materials_unlit").is_some()
    }
}

type Checker = fn(&Case, &Material, Option<&Value>);

fn substrate(m: &Material) -> &lacquer_schema::Layer {
    m.layers.last().unwrap()
}

/// (extension, the parameters it defines, checker).
const CHECKERS: &[(&str, &[&str], Checker)] = &[
    ("KHR_materials_ior", &["ior"], |c, m, e| {
        let e = e.cloned().unwrap_or(Value::Null);
        assert_eq!(substrate(m).medium.specular.ior, num(&e, "ior", 1.5), "{} ior", c.what);
    }),
    (
        "KHR_materials_specular",
        &["specularFactor", "specularTexture", "specularColorFactor", "specularColorTexture"],
        |c, m, e| {
            let e = e.cloned().unwrap_or(Value::Null);
            let s = &substrate(m).medium.specular;
            if c.unlit() {
                assert_eq!(s.strength, Param::Constant(0.0), "{}: unlit reflects nothing", c.what);
            } else {
                c.scalar(&s.strength, &e, "specularFactor", 1.0, "specularTexture", Channels::A);
            }
            c.color(&s.color, &e, "specularColorFactor", [1.0; 3], "specularColorTexture");
        },
    ),
    (
        "KHR_materials_sheen",
        &["sheenColorFactor", "sheenColorTexture", "sheenRoughnessFactor", "sheenRoughnessTexture"],
        |c, m, e| {
            let e = e.cloned().unwrap_or(Value::Null);
            let s = &substrate(m).medium.sheen;
            c.color(&s.color, &e, "sheenColorFactor", [0.0; 3], "sheenColorTexture");
            c.scalar(&s.roughness, &e, "sheenRoughnessFactor", 0.0, "sheenRoughnessTexture", Channels::A);
        },
    ),
    ("KHR_materials_transmission", &["transmissionFactor", "transmissionTexture"], |c, m, e| {
        let e = e.cloned().unwrap_or(Value::Null);
        let t = &substrate(m).medium.transmittance;
        c.scalar(t, &e, "transmissionFactor", 0.0, "transmissionTexture", Channels::R);
    }),
    (
        "KHR_materials_volume",
        &["thicknessFactor", "thicknessTexture", "attenuationDistance", "attenuationColor"],
        |c, m, e| {
            let e = e.cloned().unwrap_or(Value::Null);
            let l = substrate(m);
            c.scalar(&l.macro_.thickness, &e, "thicknessFactor", 0.0, "thicknessTexture", Channels::G);
            assert_eq!(l.medium.absorption.color, rgb(&e, "attenuationColor", [1.0; 3]), "{} attenuationColor", c.what);
            let d = e.get("attenuationDistance").map(|d| d.as_f64().unwrap() as f32);
            assert_eq!(l.medium.absorption.distance, d, "{} attenuationDistance", c.what);
        },
    ),
    ("KHR_materials_dispersion", &["dispersion"], |c, m, e| {
        let e = e.cloned().unwrap_or(Value::Null);
        assert_eq!(substrate(m).medium.dispersion, num(&e, "dispersion", 0.0), "{} dispersion", c.what);
    }),
    (
        "KHR_materials_diffuse_transmission",
        &[
            "diffuseTransmissionFactor",
            "diffuseTransmissionTexture",
            "diffuseTransmissionColorFactor",
            "diffuseTransmissionColorTexture",
        ],
        |c, m, e| {
            let e = e.cloned().unwrap_or(Value::Null);
            let md = &substrate(m).medium;
            let (f, t) = ("diffuseTransmissionFactor", "diffuseTransmissionTexture");
            c.scalar(&md.diffuse_transmission, &e, f, 0.0, t, Channels::A);
            let (f, t) = ("diffuseTransmissionColorFactor", "diffuseTransmissionColorTexture");
            c.color(&md.diffuse_transmission_color, &e, f, [1.0; 3], t);
        },
    ),
    (
        "KHR_materials_iridescence",
        &[
            "iridescenceFactor",
            "iridescenceTexture",
            "iridescenceIor",
            "iridescenceThicknessMinimum",
            "iridescenceThicknessMaximum",
            "iridescenceThicknessTexture",
        ],
        |c, m, e| {
            let l = substrate(m);
            let Some(e) = e else {
                assert!(l.thin_film.is_none(), "{}: thin film without the extension", c.what);
                return;
            };
            let f = l.thin_film.as_ref().expect("thin film");
            c.scalar(&f.intensity, e, "iridescenceFactor", 0.0, "iridescenceTexture", Channels::R);
            assert_eq!(f.ior, num(e, "iridescenceIor", 1.3), "{} iridescenceIor", c.what);
            assert_eq!(f.thickness_min, num(e, "iridescenceThicknessMinimum", 100.0), "{} min", c.what);
            assert_eq!(f.thickness_max, num(e, "iridescenceThicknessMaximum", 400.0), "{} max", c.what);
            match e.get("iridescenceThicknessTexture") {
                Some(info) => {
                    let b = f.thickness.as_ref().expect("thickness texture");
                    assert_eq!(b.factor, 1.0);
                    c.binding(b, info, Channels::G, ColorSpace::Linear, "iridescenceThicknessTexture");
                }
                None => assert!(f.thickness.is_none(), "{}: thickness texture", c.what),
            }
        },
    ),
    ("KHR_materials_anisotropy", &["anisotropyStrength", "anisotropyRotation", "anisotropyTexture"], |c, m, e| {
        let e = e.cloned().unwrap_or(Value::Null);
        let a = &substrate(m).surface.anisotropy;
        c.scalar(&a.strength, &e, "anisotropyStrength", 0.0, "anisotropyTexture", Channels::B);
        assert_eq!(a.rotation, num(&e, "anisotropyRotation", 0.0), "{} anisotropyRotation", c.what);
        match e.get("anisotropyTexture") {
            Some(info) => {
                let b = a.direction.as_ref().expect("direction texture");
                assert_eq!(b.factor, 1.0);
                c.binding(b, info, Channels::Rg, ColorSpace::Linear, "anisotropyTexture");
                // Direction and strength read the same scene texture.
                assert_eq!(Some(b.texture), a.strength.texture().map(|s| s.texture));
            }
            None => assert!(a.direction.is_none(), "{}: direction texture", c.what),
        }
    }),
    ("KHR_materials_emissive_strength", &["emissiveStrength"], |c, m, e| {
        let e = e.cloned().unwrap_or(Value::Null);
        if c.unlit() {
            // Unlit emits the base colour (emissiveStrength does not apply).
            let base = rgb(&c.material["pbrMetallicRoughness"], "baseColorFactor", [1.0; 3]);
            assert_eq!(m.emission.factor(), base, "{} unlit emission", c.what);
            return;
        }
        let s = num(&e, "emissiveStrength", 1.0);
        let f = rgb(c.material, "emissiveFactor", [0.0; 3]);
        assert_eq!(m.emission.factor(), [f[0] * s, f[1] * s, f[2] * s], "{} emissiveStrength", c.what);
    }),
];

/// Checked elsewhere (clearcoat_test_factors) or parameterless.
const OTHER_EXTENSIONS: &[&str] = &["KHR_materials_clearcoat", "KHR_materials_unlit"];

#[test]
fn every_extension_parameter_of_every_file() {
    let mut seen = std::collections::BTreeMap::<&str, usize>::new();
    for path in files() {
        let scene = load(&path, &materials_only()).unwrap_or_else(|e| panic!("{e}"));
        let file: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        // Valid files: nothing is out of range, nothing is a bad value.
        for d in &scene.diagnostics {
            assert!(d.code != "parameter-out-of-range" && d.code != "extension-bad-value", "{name}: {d:?}");
        }
        for (i, mj) in file["materials"].as_array().into_iter().flatten().enumerate() {
            let case = Case { what: format!("{name} material {i}"), file: &file, material: mj, scene: &scene };
            let m = &scene.materials[i];
            let exts = mj.get("extensions").and_then(|e| e.as_object());
            for (ext, _) in exts.into_iter().flatten() {
                assert!(
                    CHECKERS.iter().any(|(n, _, _)| n == ext) || OTHER_EXTENSIONS.contains(&ext.as_str()),
                    "{}: no checker for {ext}",
                    case.what
                );
                assert!(lacquer_importer::SUPPORTED_EXTENSIONS.contains(&ext.as_str()), "{ext} not supported");
            }
            for (ext, keys, check) in CHECKERS {
                let e = exts.and_then(|x| x.get(*ext));
                if let Some(e) = e {
                    *seen.entry(ext).or_default() += 1;
                    for k in e.as_object().unwrap().keys() {
                        assert!(
                            keys.contains(&k.as_str()) || k == "extensions" || k == "extras",
                            "{}: {ext}.{k} is not checked",
                            case.what
                        );
                    }
                }
                check(&case, m, e);
            }
        }
    }
    // Every checker met real data.
    for (ext, _, _) in CHECKERS {
        assert!(seen.get(ext).copied().unwrap_or(0) > 0, "no file has {ext}");
    }
}
