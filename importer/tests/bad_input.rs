//! Bad input never panics: every case is an `Err` whose message names the file.
mod common;

use std::path::Path;

use common::*;
use lacquer_importer::{load, load_bytes, ImportError, ImportOptions};
use serde_json::{json, Value};

fn expect_err(r: Result<lacquer_schema::Scene, ImportError>, name: &str, needle: &str) -> ImportError {
    let e = match r {
        Ok(_) => panic!("expected an error mentioning {needle:?}"),
        Err(e) => e,
    };
    assert!(!matches!(e, ImportError::Panic { .. }), "validation should catch this, not a panic: {e}");
    let msg = e.to_string();
    assert!(msg.contains(name), "message does not name the file {name}: {msg}");
    assert!(msg.contains(needle), "message does not mention {needle:?}: {msg}");
    e
}

fn load_doc(dir: &Path, name: &str, doc: Value, bin: &Bin) -> Result<lacquer_schema::Scene, ImportError> {
    let path = write_gltf(dir, name, doc, bin);
    load(&path, &ImportOptions::default())
}

#[test]
fn missing_file() {
    let e =
        expect_err(load(Path::new("/nonexistent/dir/missing.glb"), &ImportOptions::default()), "missing.glb", "cannot read");
    assert!(matches!(e, ImportError::Io { .. }));
}

#[test]
fn not_gltf() {
    let o = ImportOptions::default();
    let e = expect_err(load_bytes(b"hello world", Path::new("."), "hello.gltf", &o), "hello.gltf", "not a glTF");
    assert!(matches!(e, ImportError::NotGltf { .. }));
    let png = png_bytes(1, 1, |_, _| [0; 4]);
    expect_err(load_bytes(&png, Path::new("."), "image.glb", &o), "image.glb", "not a glTF");
    expect_err(load_bytes(b"", Path::new("."), "empty.gltf", &o), "empty.gltf", "not a glTF");
}

#[test]
fn broken_json() {
    let o = ImportOptions::default();
    let e = expect_err(
        load_bytes(br#"{"asset": {"version": "2.0"}, "nodes": ["#, Path::new("."), "broken.gltf", &o),
        "broken.gltf",
        "JSON",
    );
    assert!(matches!(e, ImportError::Json { .. }));
    // Valid JSON, wrong shape; and a dangling index.
    expect_err(load_bytes(br#"{"asset": 3}"#, Path::new("."), "shape.gltf", &o), "shape.gltf", "JSON");
    let dangling = br#"{"asset": {"version": "2.0"}, "nodes": [{"mesh": 4}]}"#;
    let e = expect_err(load_bytes(dangling, Path::new("."), "dangling.gltf", &o), "dangling.gltf", "nodes[0].mesh");
    assert!(matches!(e, ImportError::Invalid { .. }));
}

#[test]
fn missing_buffer_and_short_buffer() {
    let dir = tempfile::tempdir().unwrap();
    let (doc, bin) = quad_doc(vec![]);
    let path = write_gltf(dir.path(), "nobuf", doc.clone(), &bin);
    std::fs::remove_file(dir.path().join("nobuf.bin")).unwrap();
    expect_err(load(&path, &ImportOptions::default()), "nobuf.gltf", "nobuf.bin");

    let path = write_gltf(dir.path(), "short", doc, &bin);
    std::fs::write(dir.path().join("short.bin"), &bin.data[..10]).unwrap();
    expect_err(load(&path, &ImportOptions::default()), "short.gltf", "buffer 0 declares");
}

#[test]
fn missing_and_undecodable_images() {
    let dir = tempfile::tempdir().unwrap();
    let (mut doc, bin) = quad_doc(vec![json!({"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}})]);
    doc["images"] = json!([{"uri": "gone.png"}]);
    doc["textures"] = json!([{"source": 0}]);
    expect_err(load_doc(dir.path(), "noimg", doc.clone(), &bin), "noimg.gltf", "gone.png");

    std::fs::write(dir.path().join("junk.png"), b"\x89PNG\r\n\x1a\nnot really").unwrap();
    doc["images"] = json!([{"uri": "junk.png"}]);
    let e = expect_err(load_doc(dir.path(), "junk", doc.clone(), &bin), "junk.gltf", "junk.png");
    assert!(matches!(e, ImportError::Image { .. }));

    doc["images"] = json!([{"uri": "data:image/png;base64,@@@@"}]);
    expect_err(load_doc(dir.path(), "b64", doc.clone(), &bin), "b64.gltf", "base64");

    doc["images"] = json!([{"uri": "https://example.com/x.png"}]);
    expect_err(load_doc(dir.path(), "http", doc, &bin), "http.gltf", "scheme");
}

#[test]
fn accessor_out_of_range() {
    let dir = tempfile::tempdir().unwrap();
    let (doc, mut bin) = quad_doc(vec![]);
    // POSITION claims 80 vertices (960 bytes) in a 48-byte view.
    bin.accessors[0]["count"] = json!(80);
    let e = expect_err(
        load_doc(dir.path(), "range", doc.clone(), &bin),
        "range.gltf",
        "accessor 0 reads bytes 0..960 but buffer view 0 holds 48",
    );
    assert!(matches!(e, ImportError::Data { .. }));

    // Offsets that overflow.
    let (doc2, mut bin2) = quad_doc(vec![]);
    bin2.accessors[0]["count"] = json!(4294967295u64);
    bin2.accessors[0]["byteOffset"] = json!(4294967292u64);
    expect_err(load_doc(dir.path(), "overflow", doc2, &bin2), "overflow.gltf", "accessor 0");

    // A buffer view running past its buffer.
    let (doc3, mut bin3) = quad_doc(vec![]);
    bin3.views[2]["byteLength"] = json!(4000);
    expect_err(load_doc(dir.path(), "view", doc3, &bin3), "view.gltf", "buffer view 2 covers bytes");

    // Stride smaller than the element.
    let (doc4, mut bin4) = quad_doc(vec![]);
    bin4.views[0]["byteStride"] = json!(8);
    expect_err(load_doc(dir.path(), "stride", doc4, &bin4), "stride.gltf", "byteStride 8");

    // POSITION of the wrong type.
    let (doc5, mut bin5) = quad_doc(vec![]);
    bin5.accessors[0]["type"] = json!("VEC2");
    expect_err(load_doc(dir.path(), "type", doc5, &bin5), "type.gltf", "expected VEC3 FLOAT");

    // Attribute counts that disagree.
    let (doc6, mut bin6) = quad_doc(vec![]);
    bin6.accessors[1]["count"] = json!(3);
    expect_err(load_doc(dir.path(), "counts", doc6, &bin6), "counts.gltf", "POSITION has 4");

    // Sparse indices outside their view.
    let (doc7, mut bin7) = quad_doc(vec![]);
    bin7.accessors[0]["sparse"] = json!({"count": 2, "indices": {"bufferView": 2, "componentType": 5123, "byteOffset": 10}, "values": {"bufferView": 0}});
    expect_err(load_doc(dir.path(), "sparse", doc7, &bin7), "sparse.gltf", "sparse indices reads bytes");
}

#[test]
fn sparse_accessor_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let (doc, mut bin) = quad_doc(vec![]);
    let idx_view = bin.view(&2u16.to_le_bytes());
    let val_view = bin.view(&[5.0f32, 6.0, 7.0].iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<_>>());
    bin.accessors[0]["sparse"] =
        json!({"count": 1, "indices": {"bufferView": idx_view, "componentType": 5123}, "values": {"bufferView": val_view}});
    bin.accessors[0]["max"] = json!([5.0, 6.0, 7.0]);
    let scene = load_doc(dir.path(), "sp", doc, &bin).unwrap();
    assert_eq!(scene.meshes[0].positions[2], [5.0, 6.0, 7.0]);
    assert_eq!(scene.meshes[0].positions[1], [1.0, 0.0, 0.0]);
}

#[test]
fn index_out_of_range() {
    let dir = tempfile::tempdir().unwrap();
    let mut bin = Bin::default();
    let pos = bin.floats(&QUAD_POSITIONS, "VEC3");
    let idx = bin.u16_indices(&[0, 1, 7]);
    let doc = json!({"asset": {"version": "2.0"}, "nodes": [{"mesh": 0}], "meshes": [{"name": "bad", "primitives": [{"attributes": {"POSITION": pos}, "indices": idx}]}]});
    expect_err(
        load_doc(dir.path(), "idx", doc, &bin),
        "idx.gltf",
        "mesh 0 (\"bad\") primitive 0: index 2 is 7 but there are only 4 vertices",
    );
}

#[test]
fn nan_position() {
    let dir = tempfile::tempdir().unwrap();
    let mut bin = Bin::default();
    let pos = bin.floats(&[0.0, 0.0, 0.0, f32::NAN, 0.0, 0.0, 0.0, 1.0, f32::INFINITY], "VEC3");
    let doc = json!({"asset": {"version": "2.0"}, "nodes": [{"mesh": 0}], "meshes": [{"primitives": [{"attributes": {"POSITION": pos}}]}]});
    expect_err(load_doc(dir.path(), "nan", doc, &bin), "nan.gltf", "mesh 0 primitive 0: POSITION 1 is not finite");
}

#[test]
fn bad_extension_texture_index() {
    let dir = tempfile::tempdir().unwrap();
    let (doc, bin) = quad_doc(vec![
        json!({"extensions": {"KHR_materials_clearcoat": {"clearcoatFactor": 1.0, "clearcoatTexture": {"index": 9}}}}),
    ]);
    let e = expect_err(
        load_doc(dir.path(), "cc", doc, &bin),
        "cc.gltf",
        "/materials/0/extensions/KHR_materials_clearcoat/clearcoatTexture/index: texture 9 does not exist",
    );
    assert!(matches!(e, ImportError::Invalid { .. }));
}

#[test]
fn node_loops_two_parents_and_unknown_major_versions_are_refused_with_the_validators_codes() {
    let dir = tempfile::tempdir().unwrap();
    let (mut doc, bin) = quad_doc(vec![]);
    doc["nodes"] = json!([{"mesh": 0, "children": [1]}, {"children": [0]}]);
    doc["scenes"] = json!([{"nodes": [0]}]);
    let e = load_doc(dir.path(), "cycle", doc.clone(), &bin).unwrap_err();
    assert!(matches!(e, ImportError::Structure { .. }), "{e}");
    let msg = e.to_string();
    assert!(msg.contains("cycle.gltf") && msg.contains("NODE_LOOP at /nodes/0: Node is a part of a node loop."), "{msg}");

    doc["nodes"] = json!([{"children": [2]}, {"children": [2]}, {"mesh": 0}]);
    doc["scenes"] = json!([{"nodes": [0, 1]}]);
    let msg = load_doc(dir.path(), "parents", doc.clone(), &bin).unwrap_err().to_string();
    assert!(msg.contains("NODE_PARENT_OVERRIDE at /nodes/1/children/0"), "{msg}");

    doc["nodes"] = json!([{"mesh": 0}]);
    doc["scenes"] = json!([{"nodes": [0]}]);
    doc["asset"]["version"] = json!("3.0");
    let msg = load_doc(dir.path(), "v3", doc.clone(), &bin).unwrap_err().to_string();
    assert!(msg.contains("UNKNOWN_ASSET_MAJOR_VERSION at /asset/version: Unknown glTF major asset version: 3."), "{msg}");
    // A newer minor version imports, with the validator's warning.
    doc["asset"]["version"] = json!("2.1");
    let scene = load_doc(dir.path(), "v21", doc, &bin).unwrap();
    assert!(scene.diagnostics.iter().any(|d| d.code == "UNKNOWN_ASSET_MINOR_VERSION"), "{:?}", scene.diagnostics);
}

/// A deep chain of nodes (100,000) is walked without recursion: no stack overflow.
#[test]
fn a_deep_node_chain_is_walked_without_overflowing_the_stack() {
    let dir = tempfile::tempdir().unwrap();
    let (mut doc, bin) = quad_doc(vec![]);
    let n = 100_000;
    let mut nodes: Vec<serde_json::Value> = (0..n - 1).map(|i| json!({"children": [i + 1]})).collect();
    nodes.push(json!({"mesh": 0}));
    doc["nodes"] = json!(nodes);
    doc["scenes"] = json!([{"nodes": [0]}]);
    let scene = load_doc(dir.path(), "deep", doc, &bin).unwrap();
    assert_eq!(scene.instances.len(), 1);
}

fn sample_glb() -> Vec<u8> {
    let (mut doc, mut bin) = quad_doc(vec![json!({"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}})]);
    let png = png_bytes(2, 2, |x, y| [(x * 100) as u8, (y * 100) as u8, 7, 255]);
    let view = bin.view(&png);
    doc["images"] = json!([{"bufferView": view, "mimeType": "image/png"}]);
    doc["textures"] = json!([{"source": 0}]);
    glb_bytes(doc, &bin)
}

#[test]
fn glb_valid_baseline() {
    let glb = sample_glb();
    let scene = load_bytes(&glb, Path::new("."), "ok.glb", &ImportOptions::default()).unwrap();
    assert_eq!(scene.meshes[0].positions.len(), 6, "flat: a vertex per corner");
    assert_eq!(scene.textures[0].info.width, 2);
}

#[test]
fn glb_truncated_at_every_length() {
    let glb = sample_glb();
    let o = ImportOptions::default();
    for len in 0..glb.len() {
        let r = load_bytes(&glb[..len], Path::new("."), "cut.glb", &o);
        match r {
            Ok(_) => panic!("truncated to {len} bytes and still imported"),
            Err(e) => {
                assert!(!matches!(e, ImportError::Panic { .. }), "len {len}: {e}");
                assert!(e.to_string().contains("cut.glb"), "{e}");
            }
        }
    }
}

#[test]
fn glb_lying_lengths() {
    let glb = sample_glb();
    let o = ImportOptions::default();
    let json_len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let bin_at = 20 + json_len;
    let cases: Vec<(&str, usize, u32)> = vec![
        ("header length huge", 8, u32::MAX),
        ("header length tiny", 8, 4),
        ("header length 13", 8, 13),
        ("version 1", 4, 1),
        ("json chunk huge", 12, u32::MAX),
        ("json chunk short", 12, 3),
        ("json chunk zero", 12, 0),
        ("json type", 16, 0x1234_5678),
        ("bin chunk huge", bin_at, u32::MAX),
        ("bin chunk short", bin_at, 8),
        ("bin type", bin_at + 4, 0x4E4F_534A),
    ];
    for (what, at, value) in cases {
        let mut bad = glb.clone();
        bad[at..at + 4].copy_from_slice(&value.to_le_bytes());
        match load_bytes(&bad, Path::new("."), "lie.glb", &o) {
            Ok(_) => panic!("{what}: imported"),
            Err(e) => {
                assert!(!matches!(e, ImportError::Panic { .. }), "{what}: {e}");
                assert!(e.to_string().contains("lie.glb"), "{what}: {e}");
            }
        }
    }
}

#[test]
fn glb_random_corruption_never_panics() {
    let glb = sample_glb();
    let o = ImportOptions::default();
    let mut state = 0x2545_F491_4F6C_DD1Du64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for _ in 0..3000 {
        let mut bad = glb.clone();
        let flips = 1 + (next() % 4) as usize;
        for _ in 0..flips {
            let at = (next() % bad.len() as u64) as usize;
            bad[at] = next() as u8;
        }
        if let Err(e) = load_bytes(&bad, Path::new("."), "flip.glb", &o) {
            assert!(!matches!(e, ImportError::Panic { .. }), "{e}");
            assert!(e.to_string().contains("flip.glb"), "{e}");
        }
    }
}

/// Every number of the document replaced by lying values, and every key removed, one at
/// a time: never a panic, always a named file.
#[test]
fn json_value_mutations_never_panic() {
    let (mut doc, mut bin) = quad_doc(vec![json!({
        "pbrMetallicRoughness": {"baseColorTexture": {"index": 0, "texCoord": 0}},
        "normalTexture": {"index": 0},
        "extensions": {"KHR_materials_clearcoat": {"clearcoatFactor": 1.0, "clearcoatTexture": {"index": 0}}}
    })]);
    let png = png_bytes(2, 2, |x, y| [(x * 100) as u8, (y * 100) as u8, 7, 255]);
    let view = bin.view(&png);
    doc["images"] = json!([{"bufferView": view, "mimeType": "image/png"}]);
    doc["textures"] = json!([{"source": 0, "sampler": 0}]);
    doc["samplers"] = json!([{"magFilter": 9728}]);
    doc["nodes"] = json!([{"mesh": 0, "children": [1]}, {"camera": 0, "translation": [0.0, 0.0, 1.0]}]);
    doc["cameras"] = json!([{"type": "perspective", "perspective": {"yfov": 0.5, "znear": 0.1}}]);
    let base = finish(doc, &bin, None);

    fn paths(v: &Value, here: Vec<Value>, out: &mut Vec<(Vec<Value>, bool)>) {
        match v {
            Value::Object(o) => {
                for (k, c) in o {
                    let mut p = here.clone();
                    p.push(json!(k));
                    out.push((p.clone(), true));
                    paths(c, p, out);
                }
            }
            Value::Array(a) => {
                for (i, c) in a.iter().enumerate() {
                    let mut p = here.clone();
                    p.push(json!(i));
                    paths(c, p, out);
                }
            }
            Value::Number(_) => out.push((here, false)),
            _ => {}
        }
    }
    fn at<'a>(v: &'a mut Value, path: &[Value]) -> &'a mut Value {
        path.iter().fold(v, |v, k| match k {
            Value::String(s) => &mut v[s.as_str()],
            Value::Number(n) => &mut v[n.as_u64().unwrap() as usize],
            _ => unreachable!(),
        })
    }
    let mut list = Vec::new();
    paths(&base, Vec::new(), &mut list);
    let o = ImportOptions::default();
    let mut runs = 0;
    let mut check = |doc: &Value, what: &str| {
        runs += 1;
        let bytes = common::glb_raw(doc, &bin.data);
        if let Err(e) = load_bytes(&bytes, Path::new("."), "mut.glb", &o) {
            assert!(!matches!(e, ImportError::Panic { .. }), "{what}: {e}");
            assert!(e.to_string().contains("mut.glb"), "{what}: {e}");
        }
    };
    for (path, is_key) in &list {
        if *is_key {
            let mut d = base.clone();
            let (last, parent) = path.split_last().unwrap();
            at(&mut d, parent).as_object_mut().unwrap().remove(last.as_str().unwrap());
            check(&d, &format!("remove {path:?}"));
        } else {
            for value in [
                json!(0),
                json!(1),
                json!(-1),
                json!(3),
                json!(7),
                json!(255),
                json!(65536),
                json!(4294967295u64),
                json!(1e30),
                json!(0.5),
            ] {
                let mut d = base.clone();
                *at(&mut d, path) = value.clone();
                check(&d, &format!("{path:?} = {value}"));
            }
        }
    }
    assert!(runs > 100, "{runs}");
}

fn with_limits(f: impl FnOnce(&mut lacquer_schema::limits::Limits)) -> ImportOptions {
    let mut opts = ImportOptions::default();
    f(&mut opts.limits);
    opts
}

/// Each limit refuses before it reads or allocates, naming the flag that raises it; at the
/// limit the asset imports.
#[test]
fn the_limits_refuse_naming_their_flags() {
    let dir = tempfile::tempdir().unwrap();
    let (mut doc, mut bin) =
        quad_doc(vec![json!({"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}, "emissiveTexture": {"index": 1}})]);
    // The buffer larger than the .gltf, the first image larger than both.
    bin.data.resize(bin.data.len() + 4096, 0);
    let noise = |x: u32, y: u32| {
        let h = (x.wrapping_mul(2654435761) ^ y.wrapping_mul(40503)).wrapping_mul(2246822519);
        [(h >> 24) as u8, (h >> 16) as u8, (h >> 8) as u8, 255]
    };
    write_png(&dir.path().join("a.png"), 64, 64, noise);
    write_png(&dir.path().join("b.png"), 4, 4, |_, _| [1, 2, 3, 255]);
    doc["images"] = json!([{"uri": "a.png"}, {"uri": "b.png"}]);
    doc["textures"] = json!([{"source": 0}, {"source": 1}]);
    let path = write_gltf(dir.path(), "limits", doc, &bin);
    let len = bin.data.len() as u64;

    // Bytes per buffer: declared over the limit, refused before reading.
    let e = load(&path, &with_limits(|l| l.max_buffer_bytes = len - 1)).unwrap_err().to_string();
    assert!(
        e.contains(&format!("buffer 0 declares {len} bytes, over the limit of {}", len - 1))
            && e.contains("--max-buffer-bytes"),
        "{e}"
    );
    // An image file over it (the buffer fits): refused from its size.
    let png = std::fs::metadata(dir.path().join("a.png")).unwrap().len();
    assert!(png > len + 1, "{png} {len}");
    let e = load(&path, &with_limits(|l| l.max_buffer_bytes = png - 1)).unwrap_err().to_string();
    assert!(e.contains("a.png") && e.contains("--max-buffer-bytes"), "{e}");

    // Elements per accessor.
    let e = load(&path, &with_limits(|l| l.max_accessor_elements = 5)).unwrap_err().to_string();
    assert!(e.contains("elements, over the limit of 5 (--max-accessor-elements raises it)"), "{e}");
    assert!(load(&path, &with_limits(|l| l.max_accessor_elements = 6)).is_ok());

    // Decoded texture memory: 64x64 and 4x4 8-bit images, kept as their codes (4 bytes a
    // pixel), are 16448 bytes.
    let e = load(&path, &with_limits(|l| l.max_texture_bytes = 16447)).unwrap_err().to_string();
    assert!(e.contains("4x4 pixels would bring the asset's decoded textures to 16448 bytes, over the limit of 16447"), "{e}");
    assert!(e.contains("--max-texture-memory"), "{e}");
    let scene = load(&path, &with_limits(|l| l.max_texture_bytes = 16448)).unwrap();
    assert!(scene.textures.iter().all(|t| matches!(t.pixels, lacquer_schema::Texels::Rgba8 { .. })));
}

/// An accessor claiming 2^31 elements: refused by the default limit, at once, before its
/// range is looked at.
#[test]
fn a_huge_accessor_is_refused_by_the_default_limit() {
    let dir = tempfile::tempdir().unwrap();
    let (doc, bin) = quad_doc(vec![]);
    let mut doc = finish(doc, &bin, Some("huge.bin"));
    doc["accessors"][0]["count"] = json!(1u64 << 31);
    std::fs::write(dir.path().join("huge.bin"), &bin.data).unwrap();
    let path = dir.path().join("huge.gltf");
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    let t = std::time::Instant::now();
    let e = load(&path, &ImportOptions::default()).unwrap_err().to_string();
    assert!(t.elapsed() < std::time::Duration::from_secs(5), "{:?}", t.elapsed());
    assert!(e.contains("huge.gltf") && e.contains("--max-accessor-elements"), "{e}");
}

/// More punctual lights than the shader's array: the strongest kept, a warning says how many
/// were dropped.
#[test]
fn more_than_sixteen_lights_keep_the_strongest() {
    let dir = tempfile::tempdir().unwrap();
    let (mut doc, bin) = quad_doc(vec![]);
    let lights: Vec<Value> = (0..20).map(|i| json!({"type": "point", "intensity": i as f32 + 1.0})).collect();
    doc["extensionsUsed"] = json!(["KHR_lights_punctual"]);
    doc["extensions"] = json!({"KHR_lights_punctual": {"lights": lights}});
    let mut nodes = vec![json!({"mesh": 0})];
    nodes.extend(
        (0..20).map(|i| json!({"translation": [0.0, 1.0, i as f32], "extensions": {"KHR_lights_punctual": {"light": i}}})),
    );
    doc["scenes"] = json!([{"nodes": (0..21).collect::<Vec<_>>()}]);
    doc["nodes"] = json!(nodes);
    let scene = load_doc(dir.path(), "lights", doc, &bin).unwrap();
    assert_eq!(scene.lights.len(), 16);
    let mut kept: Vec<f32> = scene.lights.iter().map(|l| l.intensity).collect();
    kept.sort_by(f32::total_cmp);
    assert_eq!(kept, (5..=20).map(|i| i as f32).collect::<Vec<_>>());
    let d = scene.diagnostics.iter().find(|d| d.code == "lights-dropped").expect("a warning");
    assert!(d.message.contains("20 punctual lights: the strongest 16 are kept, 4 dropped"), "{}", d.message);
}

/// A light whose intensity or colour overflows 32 bits would light every pixel with NaN:
/// refused, naming the light.
#[test]
fn lights_with_non_finite_emission_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    for (i, light) in [
        json!({"type": "point", "name": "bulb", "intensity": 1e39}),
        json!({"type": "directional", "name": "bulb", "intensity": -1e39}),
        json!({"type": "spot", "name": "bulb", "color": [1.0, 3e38, 1e40]}),
    ]
    .into_iter()
    .enumerate()
    {
        let (mut doc, bin) = quad_doc(vec![]);
        doc["extensionsUsed"] = json!(["KHR_lights_punctual"]);
        doc["extensions"] = json!({"KHR_lights_punctual": {"lights": [light]}});
        doc["scenes"] = json!([{"nodes": [0, 1]}]);
        doc["nodes"] = json!([{"mesh": 0}, {"extensions": {"KHR_lights_punctual": {"light": 0}}}]);
        let name = format!("light{i}");
        let e = expect_err(load_doc(dir.path(), &name, doc, &bin), &name, "light \"bulb\"");
        assert!(e.to_string().contains("must be finite"), "{e}");
    }
}

/// An 8-bit image in a colour space the GPU cannot decode (ACEScg) becomes floats: its
/// codes (4 bytes a pixel) and the floats (16) are both charged; in sRGB only the codes.
#[test]
fn an_8_bit_image_converted_to_floats_is_charged_as_floats() {
    let dir = tempfile::tempdir().unwrap();
    write_png(&dir.path().join("t.png"), 8, 8, |x, y| [x as u8 * 30, y as u8 * 30, 7, 255]);
    let doc = |space: &str| {
        let base = json!({"name": "base", "medium": {"albedo": {"texture": 0, "channels": "rgb", "factor": [1.0, 1.0, 1.0]}}});
        let d = json!({"version": 1, "materials": [{"name": "m", "layers": [base]}],
            "textures": [{"name": "t", "source": "t.png", "width": 0, "height": 0, "color_space": space}]});
        let p = dir.path().join(format!("{space}.json"));
        std::fs::write(&p, d.to_string()).unwrap();
        p
    };
    let (srgb, aces) = (doc("srgb"), doc("acescg"));
    let r = load(&srgb, &with_limits(|l| l.max_texture_bytes = 256));
    assert!(r.is_ok(), "{:?}", r.err().map(|e| e.to_string()));
    let e = load(&aces, &with_limits(|l| l.max_texture_bytes = 256 + 1023)).unwrap_err().to_string();
    assert!(e.contains("8x8 pixels would bring the asset's decoded textures to 1280 bytes") && e.contains("t.png"), "{e}");
    let scene = load(&aces, &with_limits(|l| l.max_texture_bytes = 1280)).unwrap();
    assert!(matches!(scene.textures[0].pixels, lacquer_schema::Texels::Linear(_)));
}
