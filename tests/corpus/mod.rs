//! A corpus of malformed and plausible-but-wrong glTF / GLB assets, written into a folder
//! by code (no checked-in corpus): one valid triangle, then one asset per check, each
//! breaking one rule. `lacquer validate`'s tests and the parity test against Khronos
//! glTF-Validator read it.

// Each test crate (and the benchmark) that includes this module uses part of it.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use serde_json::{json, Value};

/// One asset of the corpus and the codes Lacquer must report on it.
pub struct Case {
    pub name: &'static str,
    pub path: PathBuf,
    pub expect: &'static [&'static str],
}

fn floats(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// The triangle's buffer: POSITION (0), NORMAL (36), TANGENT (72), indices (120).
pub fn triangle_bin() -> Vec<u8> {
    let mut b = floats(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    b.extend(floats(&[0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0]));
    b.extend(floats(&[1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0]));
    b.extend([0u16, 1, 2].iter().flat_map(|i| i.to_le_bytes()));
    b.extend([0, 0]);
    b
}

/// A valid triangle whose buffer is `uri` (None: the GLB BIN chunk).
pub fn triangle(uri: Option<&str>) -> Value {
    let mut buffer = json!({"byteLength": 128});
    if let Some(u) = uri {
        buffer["uri"] = json!(u);
    }
    json!({
        "asset": {"version": "2.0", "generator": "lacquer corpus"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1, "TANGENT": 2}, "indices": 3}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]},
            {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5126, "count": 3, "type": "VEC4"},
            {"bufferView": 3, "componentType": 5123, "count": 3, "type": "SCALAR"}
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36, "target": 34962},
            {"buffer": 0, "byteOffset": 36, "byteLength": 36, "target": 34962},
            {"buffer": 0, "byteOffset": 72, "byteLength": 48, "target": 34962},
            {"buffer": 0, "byteOffset": 120, "byteLength": 6, "target": 34963}
        ],
        "buffers": [buffer]
    })
}

/// A GLB of `json` and `bin`, by the one GLB writer (`lacquer_importer::glb::write`).
pub fn glb(json: &Value, bin: &[u8]) -> Vec<u8> {
    lacquer_importer::glb::write(&serde_json::to_vec(json).unwrap(), bin)
}

fn set_f32(bin: &mut [u8], at: usize, x: f32) {
    bin[at..at + 4].copy_from_slice(&x.to_le_bytes());
}

struct Writer<'a> {
    dir: &'a Path,
    cases: Vec<Case>,
}

impl Writer<'_> {
    fn folder(&self, name: &str) -> PathBuf {
        let d = self.dir.join(name);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// A .gltf with its own .bin, both edited.
    fn gltf(&mut self, name: &'static str, expect: &'static [&'static str], edit: impl FnOnce(&mut Value, &mut Vec<u8>)) {
        let d = self.folder(name);
        let mut doc = triangle(Some(&format!("{name}.bin")));
        let mut bin = triangle_bin();
        edit(&mut doc, &mut bin);
        std::fs::write(d.join(format!("{name}.bin")), &bin).unwrap();
        let path = d.join(format!("{name}.gltf"));
        std::fs::write(&path, serde_json::to_vec_pretty(&doc).unwrap()).unwrap();
        self.cases.push(Case { name, path, expect });
    }

    /// A .glb, its bytes edited after assembly.
    fn glb(&mut self, name: &'static str, expect: &'static [&'static str], edit: impl FnOnce(&mut Vec<u8>)) {
        let d = self.folder(name);
        let mut bytes = glb(&triangle(None), &triangle_bin());
        edit(&mut bytes);
        let path = d.join(format!("{name}.glb"));
        std::fs::write(&path, bytes).unwrap();
        self.cases.push(Case { name, path, expect });
    }

    fn raw(&mut self, name: &'static str, file: &str, expect: &'static [&'static str], bytes: &[u8]) {
        let d = self.folder(name);
        let path = d.join(file);
        std::fs::write(&path, bytes).unwrap();
        self.cases.push(Case { name, path, expect });
    }
}

/// Offset of the BIN chunk's header in a corpus GLB.
fn bin_header(bytes: &[u8]) -> usize {
    20 + u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize
}

/// Writes the corpus into `dir` and returns its cases.
pub fn write(dir: &Path) -> Vec<Case> {
    let mut w = Writer { dir, cases: Vec::new() };
    w.gltf("valid", &[], |_, _| {});
    w.glb("valid_glb", &[], |_| {});

    // The container.
    w.glb("glb_length_mismatch", &["GLB_LENGTH_MISMATCH"], |b| {
        let n = b.len() as u32 + 8;
        b[8..12].copy_from_slice(&n.to_le_bytes());
    });
    w.glb("glb_chunk_too_big", &["GLB_CHUNK_TOO_BIG"], |b| {
        let at = bin_header(b);
        b[at..at + 4].copy_from_slice(&4096u32.to_le_bytes());
    });
    w.glb("glb_chunk_unaligned", &["GLB_CHUNK_LENGTH_UNALIGNED"], |b| {
        let at = bin_header(b);
        b[at..at + 4].copy_from_slice(&127u32.to_le_bytes());
    });
    w.glb("glb_version_1", &["GLB_INVALID_VERSION"], |b| b[4] = 1);
    w.glb("glb_bin_first", &["GLB_UNEXPECTED_FIRST_CHUNK"], |b| b[16..20].copy_from_slice(&0x004E_4942u32.to_le_bytes()));
    w.glb("glb_truncated", &["GLB_LENGTH_MISMATCH", "GLB_UNEXPECTED_END_OF_CHUNK_DATA"], |b| b.truncate(b.len() - 20));

    // JSON and schema.
    w.raw("invalid_json", "invalid_json.gltf", &["INVALID_JSON"], b"{\"asset\": {\"version\": \"2.0\"},\n \"nodes\": [\n");
    w.gltf("type_mismatch", &["TYPE_MISMATCH"], |d, _| d["accessors"][3]["count"] = json!("3"));
    w.gltf("undefined_property", &["UNDEFINED_PROPERTY", "MESH_PRIMITIVE_ATTRIBUTES_ACCESSOR_INVALID_FORMAT"], |d, _| {
        d["accessors"][1].as_object_mut().unwrap().remove("componentType");
    });
    w.gltf("value_not_in_list", &["VALUE_NOT_IN_LIST"], |d, _| d["materials"] = json!([{"alphaMode": "SOMETIMES"}]));
    w.gltf("mode_out_of_range", &["VALUE_NOT_IN_RANGE"], |d, _| d["meshes"][0]["primitives"][0]["mode"] = json!(9));
    w.gltf("value_not_in_range", &["VALUE_NOT_IN_RANGE"], |d, _| {
        d["materials"] = json!([{"pbrMetallicRoughness": {"metallicFactor": 2.0}}]);
        d["meshes"][0]["primitives"][0]["material"] = json!(0);
    });
    w.gltf("unresolved_reference", &["UNRESOLVED_REFERENCE"], |d, _| d["meshes"][0]["primitives"][0]["material"] = json!(5));
    w.gltf("major_version_3", &["UNKNOWN_ASSET_MAJOR_VERSION"], |d, _| d["asset"]["version"] = json!("3.0"));

    // Buffers, views, accessors.
    w.gltf("missing_buffer", &["IO_ERROR"], |d, _| d["buffers"][0]["uri"] = json!("nowhere.bin"));
    w.gltf("buffer_byte_length_mismatch", &["BUFFER_BYTE_LENGTH_MISMATCH"], |_, b| b.truncate(100));
    w.gltf("buffer_view_too_long", &["BUFFER_VIEW_TOO_LONG"], |d, _| d["bufferViews"][2]["byteLength"] = json!(200));
    w.gltf("accessor_too_long", &["ACCESSOR_TOO_LONG"], |d, _| d["accessors"][1]["count"] = json!(4));
    w.gltf("accessor_unaligned", &["ACCESSOR_TOTAL_OFFSET_ALIGNMENT"], |d, _| {
        d["bufferViews"][1]["byteOffset"] = json!(38);
        d["bufferViews"][1]["byteLength"] = json!(34);
        d["accessors"][1]["type"] = json!("SCALAR");
        d["accessors"][1]["count"] = json!(8);
        d["meshes"][0]["primitives"][0]["attributes"].as_object_mut().unwrap().remove("NORMAL");
    });
    w.gltf("position_without_bounds", &["MESH_PRIMITIVE_POSITION_ACCESSOR_WITHOUT_BOUNDS"], |d, _| {
        d["accessors"][0].as_object_mut().unwrap().remove("min");
        d["accessors"][0].as_object_mut().unwrap().remove("max");
    });
    w.gltf("unequal_counts", &["MESH_PRIMITIVE_UNEQUAL_ACCESSOR_COUNT"], |d, _| d["accessors"][1]["count"] = json!(2));

    // Accessor data.
    w.gltf("index_oob", &["ACCESSOR_INDEX_OOB"], |_, b| b[124..126].copy_from_slice(&7u16.to_le_bytes()));
    w.gltf("nan_position", &["ACCESSOR_INVALID_FLOAT"], |_, b| set_f32(b, 4, f32::NAN));
    w.gltf("min_max_mismatch", &["ACCESSOR_MIN_MISMATCH", "ACCESSOR_MAX_MISMATCH"], |d, _| {
        d["accessors"][0]["min"] = json!([-1.0, 0.0, 0.0]);
        d["accessors"][0]["max"] = json!([1.0, 2.0, 0.0]);
    });
    w.gltf("out_of_bounds", &["ACCESSOR_ELEMENT_OUT_OF_MAX_BOUND", "ACCESSOR_ELEMENT_OUT_OF_MIN_BOUND"], |d, _| {
        d["accessors"][0]["max"] = json!([0.5, 1.0, 0.0]);
        d["accessors"][0]["min"] = json!([0.0, 0.0, 0.5]);
    });
    w.gltf("non_unit_normal", &["ACCESSOR_VECTOR3_NON_UNIT"], |_, b| set_f32(b, 36 + 8, 0.9));
    w.gltf("bad_tangent_w", &["ACCESSOR_INVALID_SIGN"], |_, b| set_f32(b, 72 + 12, 0.5));

    // Nodes.
    w.gltf("node_loop", &["NODE_LOOP"], |d, _| {
        d["nodes"] = json!([{"mesh": 0}, {"children": [2]}, {"children": [1]}]);
    });
    w.gltf("two_parents", &["NODE_PARENT_OVERRIDE"], |d, _| {
        d["nodes"] = json!([{"children": [2]}, {"children": [2]}, {"mesh": 0}]);
        d["scenes"] = json!([{"nodes": [0, 1]}]);
    });
    w.gltf("scene_non_root_node", &["SCENE_NON_ROOT_NODE"], |d, _| {
        d["nodes"] = json!([{"children": [1]}, {"mesh": 0}]);
        d["scenes"] = json!([{"nodes": [0, 1]}]);
    });

    // Extensions.
    w.gltf("undeclared_extension", &["UNDECLARED_EXTENSION"], |d, _| {
        d["materials"] = json!([{"extensions": {"KHR_materials_ior": {"ior": 1.4}}}]);
        d["meshes"][0]["primitives"][0]["material"] = json!(0);
    });
    w.gltf("unused_extension_required", &["UNUSED_EXTENSION_REQUIRED", "UNSATISFIED_DEPENDENCY"], |d, _| {
        d["extensionsRequired"] = json!(["KHR_materials_ior"])
    });
    w.gltf("extension_declared_unused", &["GLTF_EXT_DECLARED_UNUSED"], |d, _| {
        d["extensionsUsed"] = json!(["KHR_materials_sheen"])
    });
    w.gltf("extension_required_unsupported", &["GLTF_EXT_REQUIRED_UNSUPPORTED", "LQ_IMPORT_REFUSED"], |d, _| {
        d["extensionsUsed"] = json!(["EXT_mesh_gpu_instancing"]);
        d["extensionsRequired"] = json!(["EXT_mesh_gpu_instancing"]);
        d["nodes"][0]["extensions"] = json!({"EXT_mesh_gpu_instancing": {"attributes": {}}});
    });
    w.gltf("quantization_not_required", &["NON_REQUIRED_EXTENSION"], |d, _| {
        d["extensionsUsed"] = json!(["KHR_mesh_quantization"]);
        d["asset"]["extras"] = json!({"note": "KHR_mesh_quantization has no extension object; used makes it required"});
    });

    // Paths that leave the asset's folder (glTF-Validator cannot see these).
    std::fs::write(dir.join("outside.bin"), triangle_bin()).unwrap();
    w.gltf("uri_outside", &["GLTF_URI_OUTSIDE_ASSET"], |d, _| d["buffers"][0]["uri"] = json!("../outside.bin"));
    #[cfg(unix)]
    {
        w.gltf("symlink_outside", &["GLTF_URI_OUTSIDE_ASSET"], |d, _| d["buffers"][0]["uri"] = json!("linked.bin"));
        std::os::unix::fs::symlink(dir.join("outside.bin"), dir.join("symlink_outside/linked.bin")).unwrap();
    }
    // Plausible to glTF-Validator, implausible on the layered model.
    w.gltf(
        "implausible_materials",
        &["MAT_BASE_COLOR_TOO_DARK", "MAT_ROUGHNESS_ZERO", "MAT_METALLIC_FRACTIONAL", "MAT_IOR_OUT_OF_RANGE"],
        |d, _| {
            d["extensionsUsed"] = json!(["KHR_materials_ior"]);
            d["materials"] = json!([
                {"pbrMetallicRoughness": {"baseColorFactor": [0.005, 0.004, 0.004, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.0}},
                {"pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1.0], "metallicFactor": 0.5},
                 "extensions": {"KHR_materials_ior": {"ior": 4.0}}}
            ]);
            d["meshes"][0]["primitives"][0]["material"] = json!(0);
            d["meshes"].as_array_mut().unwrap().push(json!({"primitives": [{"attributes": {"POSITION": 0}, "material": 1}]}));
            d["nodes"].as_array_mut().unwrap().push(json!({"mesh": 1}));
            d["scenes"][0]["nodes"] = json!([0, 1]);
        },
    );
    w.cases
}

/// Every .gltf and .glb under `dir`, recursively, in a stable order.
pub fn gltf_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    let mut paths: Vec<PathBuf> = rd.map(|e| e.unwrap().path()).collect();
    paths.sort();
    for p in paths {
        if p.is_dir() {
            gltf_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "gltf" || e == "glb") {
            out.push(p);
        }
    }
}
