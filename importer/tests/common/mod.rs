//! Builds small real glTF / GLB files for the tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use serde_json::{json, Value};

/// A binary buffer with its buffer views and accessors.
#[derive(Default)]
pub struct Bin {
    pub data: Vec<u8>,
    pub views: Vec<Value>,
    pub accessors: Vec<Value>,
}

impl Bin {
    fn align(&mut self) {
        while !self.data.len().is_multiple_of(4) {
            self.data.push(0);
        }
    }

    pub fn view(&mut self, bytes: &[u8]) -> usize {
        self.align();
        let offset = self.data.len();
        self.data.extend_from_slice(bytes);
        self.views.push(json!({"buffer": 0, "byteOffset": offset, "byteLength": bytes.len()}));
        self.views.len() - 1
    }

    /// An accessor of FLOAT components of type `ty` ("VEC3"...).
    pub fn floats(&mut self, values: &[f32], ty: &str) -> usize {
        let per = match ty {
            "SCALAR" => 1,
            "VEC2" => 2,
            "VEC3" => 3,
            _ => 4,
        };
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes);
        let mut acc = json!({"bufferView": view, "componentType": 5126, "count": values.len() / per, "type": ty});
        if ty == "VEC3" {
            let mut lo = [f32::INFINITY; 3];
            let mut hi = [f32::NEG_INFINITY; 3];
            for v in values.chunks(3) {
                for k in 0..3 {
                    lo[k] = lo[k].min(v[k]);
                    hi[k] = hi[k].max(v[k]);
                }
            }
            if lo.iter().chain(&hi).all(|x| x.is_finite()) {
                acc["min"] = json!(lo);
                acc["max"] = json!(hi);
            }
        }
        self.accessors.push(acc);
        self.accessors.len() - 1
    }

    pub fn u16_indices(&mut self, values: &[u16]) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes);
        self.accessors.push(json!({"bufferView": view, "componentType": 5123, "count": values.len(), "type": "SCALAR"}));
        self.accessors.len() - 1
    }

    pub fn u8_indices(&mut self, values: &[u8]) -> usize {
        let view = self.view(values);
        self.accessors.push(json!({"bufferView": view, "componentType": 5121, "count": values.len(), "type": "SCALAR"}));
        self.accessors.len() - 1
    }

    pub fn u32_indices(&mut self, values: &[u32]) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes);
        self.accessors.push(json!({"bufferView": view, "componentType": 5125, "count": values.len(), "type": "SCALAR"}));
        self.accessors.len() - 1
    }
}

pub const QUAD_POSITIONS: [f32; 12] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0];
pub const QUAD_UVS: [f32; 8] = [0.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0];
pub const QUAD_INDICES: [u16; 6] = [0, 1, 2, 0, 2, 3];

/// A document with one quad mesh (positions, uvs, u16 indices, no normals) on node 0,
/// material 0 when `materials` is not empty.
pub fn quad_doc(materials: Vec<Value>) -> (Value, Bin) {
    let mut bin = Bin::default();
    let pos = bin.floats(&QUAD_POSITIONS, "VEC3");
    let uv = bin.floats(&QUAD_UVS, "VEC2");
    let idx = bin.u16_indices(&QUAD_INDICES);
    let mut prim = json!({"attributes": {"POSITION": pos, "TEXCOORD_0": uv}, "indices": idx});
    if !materials.is_empty() {
        prim["material"] = json!(0);
    }
    let doc = json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"name": "quad", "primitives": [prim]}],
        "materials": materials,
    });
    (doc, bin)
}

/// Puts the bin's views and accessors into the document, buffer 0 at `uri` (None: GLB).
pub fn finish(mut doc: Value, bin: &Bin, uri: Option<&str>) -> Value {
    doc["bufferViews"] = json!(bin.views);
    doc["accessors"] = json!(bin.accessors);
    let mut buffer = json!({"byteLength": bin.data.len()});
    if let Some(uri) = uri {
        buffer["uri"] = json!(uri);
    }
    doc["buffers"] = json!([buffer]);
    doc
}

/// Writes `name`.gltf and `name`.bin into `dir`; returns the .gltf path.
pub fn write_gltf(dir: &Path, name: &str, doc: Value, bin: &Bin) -> PathBuf {
    let bin_name = format!("{name}.bin");
    std::fs::write(dir.join(&bin_name), &bin.data).unwrap();
    let doc = finish(doc, bin, Some(&bin_name));
    let path = dir.join(format!("{name}.gltf"));
    std::fs::write(&path, serde_json::to_vec_pretty(&doc).unwrap()).unwrap();
    path
}

/// A GLB with the bin as its BIN chunk.
pub fn glb_bytes(doc: Value, bin: &Bin) -> Vec<u8> {
    glb_raw(&finish(doc, bin, None), &bin.data)
}

/// A GLB of this JSON and BIN chunk as they are (the importer's one GLB writer).
pub fn glb_raw(doc: &Value, data: &[u8]) -> Vec<u8> {
    lacquer_importer::glb::write(&serde_json::to_vec(doc).unwrap(), data)
}

/// Writes a PNG of `w` x `h` RGBA8 texels given by `f(x, y)`.
pub fn write_png(path: &Path, w: u32, h: u32, f: impl Fn(u32, u32) -> [u8; 4]) {
    let img = image::RgbaImage::from_fn(w, h, |x, y| image::Rgba(f(x, y)));
    img.save_with_format(path, image::ImageFormat::Png).unwrap();
}

pub fn png_bytes(w: u32, h: u32, f: impl Fn(u32, u32) -> [u8; 4]) -> Vec<u8> {
    let img = image::RgbaImage::from_fn(w, h, |x, y| image::Rgba(f(x, y)));
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}
