//! The checked-in samples are exactly what `lacquer generate-samples` writes, and the
//! importer reads them into the materials they are meant to show.

use std::path::PathBuf;
use std::process::Command;

use serde_json::Value;

const FILES: [&str; 3] = ["metal_rough_grid.glb", "clearcoat_sweep.glb", "textured_normal.glb"];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn lacquer() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_lacquer"));
    c.current_dir(root());
    c
}

#[test]
fn checked_in_samples_match_the_generator() {
    let dir = tempfile::tempdir().unwrap();
    let out = lacquer().arg("generate-samples").arg(dir.path()).output().unwrap();
    assert!(out.status.success(), "generate-samples failed: {}", String::from_utf8_lossy(&out.stderr));
    for name in FILES {
        let fresh = std::fs::read(dir.path().join(name)).unwrap();
        let checked_in = std::fs::read(root().join("samples").join(name))
            .unwrap_or_else(|e| panic!("samples/{name}: {e} (run `cargo run -- generate-samples samples`)"));
        assert!(
            fresh == checked_in,
            "samples/{name} differs from the generator's output: run `cargo run -- generate-samples samples` \
             (and re-bless the goldens if the renders change)"
        );
        assert!(fresh.len() < 100_000, "{name} is {} bytes", fresh.len());
    }
    // Deterministic: a second run writes the same bytes.
    let again = tempfile::tempdir().unwrap();
    assert!(lacquer().arg("generate-samples").arg(again.path()).status().unwrap().success());
    for name in FILES {
        assert_eq!(std::fs::read(dir.path().join(name)).unwrap(), std::fs::read(again.path().join(name)).unwrap(), "{name}");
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

