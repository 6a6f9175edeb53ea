//! Helpers the batch and farm tests share: the binary, its output, EXR pixels.
#![allow(dead_code)]

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::{json, Value};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn lacquer() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_lacquer"));
    c.current_dir(root());
    c
}

pub fn text(o: &Output) -> String {
    format!(
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

pub fn json_stdout(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("stdout is not JSON ({e}): {}", text(o)))
}

/// Names in a folder, sorted; empty when it does not exist.
pub fn entries(dir: &Path) -> BTreeSet<String> {
    match std::fs::read_dir(dir) {
        Ok(rd) => rd.map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => BTreeSet::new(),
        Err(e) => panic!("{}: {e}", dir.display()),
    }
}

pub fn frame_name(n: u32) -> String {
    format!("frame_{n:04}.exr")
}

/// An EXR's first layer: its size, and every channel as (name, samples as bits).
pub type Channels = ((usize, usize), Vec<(String, Vec<u32>)>);

pub fn exr_channels(path: &Path) -> Channels {
    use exr::prelude::*;
    let image = read_all_flat_layers_from_file(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let layer = &image.layer_data[0];
    let channels = layer
        .channel_data
        .list
        .iter()
        .map(|c| {
            let bits = match &c.sample_data {
                FlatSamples::F16(v) => v.iter().map(|s| s.to_bits() as u32).collect(),
                FlatSamples::F32(v) => v.iter().map(|s| s.to_bits()).collect(),
                FlatSamples::U32(v) => v.clone(),
            };
            (c.name.to_string(), bits)
        })
        .collect();
    ((layer.size.width(), layer.size.height()), channels)
}

/// Asserts that two folders hold the same frames, pixel for pixel.
pub fn assert_same_frames(a: &Path, b: &Path, frames: impl IntoIterator<Item = u32>) {
    for n in frames {
        let (pa, pb) = (a.join(frame_name(n)), b.join(frame_name(n)));
        assert!(exr_channels(&pa) == exr_channels(&pb), "{} and {} differ", pa.display(), pb.display());
    }
}

// A valid one-triangle glTF (+ .bin), which tests break or extend in one way each.

pub const POSITIONS: [[f32; 3]; 3] = [[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 1.0, 0.0]];
pub const UVS: [[f32; 2]; 3] = [[0.0, 1.0], [1.0, 1.0], [0.5, 0.0]];

/// The binary buffer: positions (36 bytes), UVs (24 bytes), u16 indices (6 + 2 padding).
pub fn triangle_bin(positions: &[[f32; 3]; 3]) -> Vec<u8> {
    let mut b = Vec::new();
    for p in positions {
        for c in p {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
    for uv in UVS {
        for c in uv {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in [0u16, 1, 2] {
        b.extend_from_slice(&i.to_le_bytes());
    }
    b.extend_from_slice(&[0, 0]);
    b
}

/// The glTF JSON of the triangle; `buffer_uri` None for a GLB's BIN chunk.
pub fn triangle_gltf(buffer_uri: Option<&str>, byte_length: usize) -> Value {
    let mut buffer = json!({ "byteLength": byte_length });
    if let Some(uri) = buffer_uri {
        buffer["uri"] = json!(uri);
    }
    json!({
        "asset": { "version": "2.0", "generator": "lacquer tests/common" },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0, "name": "triangle" }],
        "meshes": [{ "primitives": [{
            "attributes": { "POSITION": 0, "TEXCOORD_0": 1 },
            "indices": 2,
            "material": 0
        }] }],
        "materials": [{
            "name": "red plastic",
            "pbrMetallicRoughness": { "baseColorFactor": [0.8, 0.1, 0.1, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.5 }
        }],
        "buffers": [buffer],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": 36, "target": 34962 },
            { "buffer": 0, "byteOffset": 36, "byteLength": 24, "target": 34962 },
            { "buffer": 0, "byteOffset": 60, "byteLength": 6, "target": 34963 }
        ],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
              "min": [-1.0, -1.0, 0.0], "max": [1.0, 1.0, 0.0] },
            { "bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2" },
            { "bufferView": 2, "componentType": 5123, "count": 3, "type": "SCALAR" }
        ]
    })
}

/// Writes `name`.gltf + `name`.bin (the valid triangle, changed by `edit`) into `dir`.
pub fn write_triangle(dir: &Path, name: &str, positions: &[[f32; 3]; 3], edit: impl FnOnce(&mut Value)) -> PathBuf {
    let bin = triangle_bin(positions);
    let bin_name = format!("{name}.bin");
    let mut gltf = triangle_gltf(Some(&bin_name), bin.len());
    edit(&mut gltf);
    std::fs::write(dir.join(&bin_name), &bin).unwrap();
    let path = dir.join(format!("{name}.gltf"));
    std::fs::write(&path, serde_json::to_vec_pretty(&gltf).unwrap()).unwrap();
    path
}

/// The triangle with two cameras looking down -Z: "ahead" on its axis (sees the red triangle
/// in the middle), "aside" 10 units right of it (sees none of it).
pub fn write_two_camera_triangle(dir: &Path) -> PathBuf {
    write_triangle(dir, "cams", &POSITIONS, |g| {
        let nodes = g["nodes"].as_array_mut().unwrap();
        nodes.push(json!({"camera": 0, "name": "ahead", "translation": [0.0, 0.0, 3.0]}));
        nodes.push(json!({"camera": 1, "name": "aside", "translation": [10.0, 0.0, 3.0]}));
        g["scenes"][0]["nodes"] = json!([0, 1, 2]);
        let perspective = json!({"yfov": 0.8, "znear": 0.1});
        g["cameras"] = json!([
            {"name": "ahead", "type": "perspective", "perspective": perspective},
            {"name": "aside", "type": "perspective", "perspective": perspective},
        ]);
    })
}
