//! The Khronos material test files (JSON only, no buffers or images), materials only.

use std::path::{Path, PathBuf};

use lacquer_importer::{load, ImportOptions};
use lacquer_schema::{Param, Severity};
use serde_json::Value;

const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/assets/khronos-materials");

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
    let json: Value = serde_json::from_slice(&std::fs::read(Path::new(DIR).join("CompareEmissiveStrength.gltf")).unwrap()).unwrap();
    for (i, mj) in json["materials"].as_array().unwrap().iter().enumerate() {
        let s = mj["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"].as_f64().unwrap_or(1.0) as f32;
        let f: Vec<f32> = mj["emissiveFactor"].as_array().map_or(vec![0.0; 3], |a| a.iter().map(|v| v.as_f64().unwrap() as f32).collect());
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
