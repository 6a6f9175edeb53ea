//! `lacquer validate` against Khronos glTF-Validator, whole process, on the same files.
//!
//! `cargo bench --bench validate` times, alternating the two commands run by run (so a
//! drift in the machine's speed hits both), the median / min / max of RUNS runs of:
//! - all samples and every glTF file under ../shared/assets in one run;
//! - a generated 1,002,528-triangle GLB (a 708 x 708 quad grid: POSITION, NORMAL,
//!   TEXCOORD_0, 32-bit indices).
//!
//! Lacquer is `lacquer validate FILES --format json` (JSON report on stdout, thrown
//! away); Khronos is `node tools/gltf-validator.mjs FILES` (its reports as JSON on stdout,
//! thrown away), the npm package scripts/setup installs. Both do their whole job: read
//! every buffer, check every accessor; Lacquer also runs its importer over each asset.

#[path = "../tests/corpus/mod.rs"]
mod corpus;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

const RUNS: usize = 7;
const N: usize = 708;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A GLB of a quad grid with 2 N^2 triangles.
fn grid_glb(path: &Path) -> usize {
    let v = N + 1;
    let mut bin = Vec::new();
    for j in 0..v {
        for i in 0..v {
            for x in [i as f32 / N as f32, j as f32 / N as f32, 0.0] {
                bin.extend(x.to_le_bytes());
            }
        }
    }
    let normals_at = bin.len();
    for _ in 0..v * v {
        for x in [0.0f32, 0.0, 1.0] {
            bin.extend(x.to_le_bytes());
        }
    }
    let uv_at = bin.len();
    for j in 0..v {
        for i in 0..v {
            for x in [i as f32 / N as f32, j as f32 / N as f32] {
                bin.extend(x.to_le_bytes());
            }
        }
    }
    let indices_at = bin.len();
    for j in 0..N {
        for i in 0..N {
            let a = (j * v + i) as u32;
            for ix in [a, a + 1, a + v as u32 + 1, a, a + v as u32 + 1, a + v as u32] {
                bin.extend(ix.to_le_bytes());
            }
        }
    }
    let triangles = 2 * N * N;
    let view = |offset: usize, len: usize, target: u32| serde_json::json!({"buffer": 0, "byteOffset": offset, "byteLength": len, "target": target});
    let doc = serde_json::json!({
        "asset": {"version": "2.0", "generator": "lacquer bench"},
        "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2}, "indices": 3}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": v * v, "type": "VEC3", "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]},
            {"bufferView": 1, "componentType": 5126, "count": v * v, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5126, "count": v * v, "type": "VEC2"},
            {"bufferView": 3, "componentType": 5125, "count": triangles * 3, "type": "SCALAR"}
        ],
        "bufferViews": [
            view(0, normals_at, 34962), view(normals_at, uv_at - normals_at, 34962),
            view(uv_at, indices_at - uv_at, 34962), view(indices_at, bin.len() - indices_at, 34963)
        ],
        "buffers": [{"byteLength": bin.len()}]
    });
    let mut json = serde_json::to_vec(&doc).unwrap();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let mut out = b"glTF".to_vec();
    out.extend(2u32.to_le_bytes());
    out.extend(((12 + 8 + json.len() + 8 + bin.len()) as u32).to_le_bytes());
    out.extend((json.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(&json);
    out.extend((bin.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(&bin);
    std::fs::write(path, out).unwrap();
    triangles
}

fn time(cmd: &mut Command) -> f64 {
    let t = Instant::now();
    let status = cmd.stdout(Stdio::null()).stderr(Stdio::null()).status().expect("the command runs");
    let s = t.elapsed().as_secs_f64();
    // 0 clean, 1 findings (the samples have warnings only; shared assets lack buffers).
    assert!(matches!(status.code(), Some(0 | 1 | 3)), "{cmd:?}: {status}");
    s
}

fn stats(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[0], v[v.len() / 2], v[v.len() - 1])
}

fn compare(label: &str, files: &[PathBuf]) {
    let node = root().join("tools/gltf-validator.mjs");
    assert!(root().join("tools/node_modules/gltf-validator").is_dir(), "run scripts/setup: glTF-Validator is not installed");
    let (mut ours, mut theirs, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    let lacquer = || {
        let mut c = Command::new(env!("CARGO_BIN_EXE_lacquer"));
        c.args(["validate", "--format", "json"]).args(files);
        c
    };
    let khronos = || {
        let mut c = Command::new("node");
        c.arg(&node).args(files);
        c
    };
    time(&mut lacquer());
    time(&mut khronos());
    for _ in 0..RUNS {
        let a = time(&mut lacquer());
        let b = time(&mut khronos());
        ours.push(a);
        theirs.push(b);
        ratios.push(a / b);
    }
    let (a, b, r) = (stats(ours), stats(theirs), stats(ratios));
    println!(
        "| {label} | {:.3} / {:.3} / {:.3} s | {:.3} / {:.3} / {:.3} s | {:.2} / {:.2} / {:.2} |",
        a.0, a.1, a.2, b.0, b.1, b.2, r.0, r.1, r.2
    );
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return; // cargo's harness protocol: nothing to list
    }
    let mut files = Vec::new();
    corpus::gltf_files(&root().join("samples"), &mut files);
    corpus::gltf_files(&root().join("../shared/assets"), &mut files);
    let dir = tempfile::tempdir().unwrap();
    let big = dir.path().join("grid.glb");
    let triangles = grid_glb(&big);
    println!("whole process, min / median / max of {RUNS} alternated runs; ratio = Lacquer / glTF-Validator per pair");
    println!("| input | lacquer validate | glTF-Validator (node) | ratio |");
    println!("| --- | --- | --- | --- |");
    compare(&format!("{} files (samples, ../shared/assets)", files.len()), &files);
    compare(&format!("one GLB, {triangles} triangles"), &[big]);
}
