//! The glTF spec layer: checks over the raw bytes, JSON and buffers, independent of the
//! importer's own refusals. Each check is a small function that appends issues; this
//! module runs them in order and records which ran and which were skipped (and why).

pub mod container;
pub mod data;
pub mod schema;
pub mod structure;

use serde_json::{Map, Value};

use lacquer_schema::codes;

use crate::report::{CheckRun, Info, Issue, RawAsset};
use crate::spans::Locator;

pub const JSON_CHECK: &str = "gltf.json";

/// Every check of this layer after the container, in the order they run.
const AFTER_JSON: &[&str] = &[
    schema::CHECK,
    structure::VERSION_CHECK,
    structure::EXTENSIONS_CHECK,
    structure::NODES_CHECK,
    data::MESHES_CHECK,
    data::RESOURCES_CHECK,
    data::LAYOUT_CHECK,
    data::DATA_CHECK,
];

fn ran(raw: &mut RawAsset, name: &str) {
    raw.checks.push(CheckRun { name: name.to_string(), skipped: None });
}

fn skipped(raw: &mut RawAsset, names: &[&str], why: &str) {
    for name in names {
        raw.checks.push(CheckRun { name: name.to_string(), skipped: Some(why.to_string()) });
    }
}

/// The byte offset of a 1-based line and column in `text`.
fn offset_of(text: &[u8], line: usize, column: usize) -> usize {
    let mut at = 0;
    for _ in 1..line {
        match text[at..].iter().position(|&c| c == b'\n') {
            Some(p) => at += p + 1,
            None => return text.len(),
        }
    }
    (at + column.saturating_sub(1)).min(text.len())
}

/// What the JSON says, when it is a glTF document.
pub enum Parsed {
    Gltf(Map<String, Value>),
    /// A native material document (`version`, no `asset`): the importer's job.
    Native,
    /// Not JSON, or not an object: reported.
    Broken,
}

/// Container (GLB) and JSON: returns the document and the BIN chunk.
pub fn parse<'a>(bytes: &'a [u8], glb: bool, raw: &mut RawAsset) -> (Parsed, Option<&'a [u8]>) {
    let (json, bin, base) = if glb {
        let chunks = container::check(bytes, &mut raw.issues);
        ran(raw, container::CHECK);
        (chunks.json, chunks.bin, 20)
    } else {
        (Some(bytes), None, 0)
    };
    let Some(json) = json else {
        skipped(raw, &[JSON_CHECK], "the GLB has no readable JSON chunk");
        skipped(raw, AFTER_JSON, "the GLB has no readable JSON chunk");
        return (Parsed::Broken, None);
    };
    ran(raw, JSON_CHECK);
    raw.locator = Some(Locator::new(json, base, glb));
    let text = json.strip_prefix(b"\xEF\xBB\xBF".as_slice()).unwrap_or(json);
    let skip_bom = json.len() - text.len();
    let value: Value = match serde_json::from_slice(text) {
        Ok(v) => v,
        Err(e) => {
            let offset = base + skip_bom + offset_of(text, e.line(), e.column());
            raw.issues.push(Issue {
                offset: Some(offset as u64),
                ..Issue::new(&codes::INVALID_JSON, JSON_CHECK, format!("Invalid JSON data. Parser output: {e}"))
            });
            skipped(raw, AFTER_JSON, "the JSON does not parse");
            return (Parsed::Broken, bin);
        }
    };
    let Value::Object(root) = value else {
        raw.issues.push(Issue {
            pointer: Some(String::new()),
            ..Issue::new(&codes::INVALID_JSON_ROOT_OBJECT, JSON_CHECK, "The JSON root is not an object.")
        });
        skipped(raw, AFTER_JSON, "the JSON root is not an object");
        return (Parsed::Broken, bin);
    };
    if !glb && lacquer_importer::is_native(&root) {
        raw.checks.pop();
        return (Parsed::Native, None);
    }
    (Parsed::Gltf(root), bin)
}

/// Every check after the JSON parsed.
pub fn check(root: &Map<String, Value>, bin: Option<&[u8]>, place: &data::Place, resources: bool, raw: &mut RawAsset) {
    schema::check(root, &mut raw.issues);
    ran(raw, schema::CHECK);
    structure::version(root, &mut raw.issues);
    ran(raw, structure::VERSION_CHECK);
    structure::extensions(root, lacquer_importer::SUPPORTED_EXTENSIONS, &mut raw.issues);
    ran(raw, structure::EXTENSIONS_CHECK);
    structure::nodes(root, &mut raw.issues);
    ran(raw, structure::NODES_CHECK);
    let usage = data::meshes(root, &mut raw.issues);
    ran(raw, data::MESHES_CHECK);
    let mut info = info(root);
    if !resources {
        skipped(raw, &[data::RESOURCES_CHECK, data::LAYOUT_CHECK, data::DATA_CHECK], "--no-resources");
        raw.info = Some(info);
        return;
    }
    let buffers = data::resources(root, place, bin, &mut raw.issues, &mut info.resources);
    ran(raw, data::RESOURCES_CHECK);
    let laid = data::layout(root, &buffers, &mut raw.issues);
    ran(raw, data::LAYOUT_CHECK);
    data::accessor_data(root, &laid, &usage, &mut raw.issues);
    if buffers.iter().any(Option::is_none) {
        raw.checks.push(CheckRun {
            name: data::DATA_CHECK.into(),
            skipped: Some("partly: a buffer could not be read, its accessors were not".into()),
        });
        raw.issues.push(Issue::new(
            &codes::LQ_CHECK_SKIPPED,
            data::DATA_CHECK,
            "The data of accessors in unreadable buffers was not checked.",
        ));
    } else {
        ran(raw, data::DATA_CHECK);
    }
    raw.info = Some(info);
}

/// glTF-Validator's `info` summary.
fn info(root: &Map<String, Value>) -> Info {
    let list = |key: &str| -> Vec<String> {
        root.get(key)
            .and_then(Value::as_array)
            .map(|a| a.iter().filter_map(|v| v.as_str().map(str::to_string)).collect())
            .unwrap_or_default()
    };
    let count = |key: &str| root.get(key).and_then(Value::as_array).map_or(0, |a| a.len() as u64);
    let asset = root.get("asset");
    let text = |key: &str| asset.and_then(|a| a.get(key)).and_then(Value::as_str).map(str::to_string);
    let accessors = root.get("accessors").and_then(Value::as_array);
    let acc_count = |i: &Value| i.as_u64().and_then(|i| accessors?.get(i as usize)?.get("count")?.as_u64());
    let mut info = Info {
        version: text("version"),
        min_version: text("minVersion"),
        generator: text("generator"),
        extensions_used: list("extensionsUsed"),
        extensions_required: list("extensionsRequired"),
        animation_count: count("animations"),
        material_count: count("materials"),
        has_skins: count("skins") > 0,
        has_textures: count("textures") > 0,
        has_default_scene: root.contains_key("scene"),
        ..Default::default()
    };
    for mesh in root.get("meshes").and_then(Value::as_array).into_iter().flatten() {
        for prim in mesh.get("primitives").and_then(Value::as_array).into_iter().flatten() {
            info.draw_call_count += 1;
            info.has_morph_targets |= prim.get("targets").is_some();
            let Some(attrs) = prim.get("attributes").and_then(Value::as_object) else {
                continue;
            };
            info.max_attributes = info.max_attributes.max(attrs.len() as u64);
            info.max_uvs = info.max_uvs.max(attrs.keys().filter(|k| k.starts_with("TEXCOORD_")).count() as u64);
            let vertices = attrs.get("POSITION").and_then(acc_count).unwrap_or(0);
            info.total_vertex_count += vertices;
            if prim.get("mode").and_then(Value::as_u64).unwrap_or(4) == 4 {
                let corners = prim.get("indices").and_then(acc_count).unwrap_or(vertices);
                info.total_triangle_count += corners / 3;
            }
        }
    }
    info
}
