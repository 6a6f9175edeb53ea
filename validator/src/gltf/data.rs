//! Buffers, images, buffer views and accessors: where the bytes are (resources), whether
//! every range fits (layout), and what the bytes say (accessor data: NaN, min / max,
//! unit normals and tangents, tangent handedness, indices in range).

use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

use lacquer_importer::uri::{self, Resolved};
use lacquer_schema::codes::{self, Rule};

use crate::report::{at, Issue, Resource};

pub const RESOURCES_CHECK: &str = "gltf.resources";
pub const LAYOUT_CHECK: &str = "gltf.layout";
pub const MESHES_CHECK: &str = "gltf.meshes";
pub const DATA_CHECK: &str = "gltf.accessor-data";

/// glTF-Validator's tolerance for unit vectors (about 8-bit quantisation error).
pub const UNIT_LENGTH_THRESHOLD_VEC3: f64 = 0.00674;

/// How many single issues an accessor reports per code before the rest are counted into
/// one (the report folds them anyway; this keeps a million bad vertices cheap).
const SINGLE: u64 = 6;

fn arr<'a>(root: &'a Map<String, Value>, key: &str) -> &'a [Value] {
    root.get(key).and_then(Value::as_array).map_or(&[], Vec::as_slice)
}

fn uint(v: &Value, key: &str) -> Option<u64> {
    v.get(key).and_then(Value::as_u64)
}

/// Where a resource's file is, if it may be read.
pub struct Place<'a> {
    pub base_dir: &'a Path,
    /// The importer's file-access policy (`lacquer_importer::access`): the one rule.
    pub policy: lacquer_importer::access::Policy,
    /// Set when a URI names something that is not a regular file (a FIFO, a device): the
    /// importer must then read no resources, or it could block on it.
    pub special: std::cell::Cell<bool>,
}

impl Place<'_> {
    /// Resolves a non-data URI to a file the access policy allows (symbolic links
    /// resolved), or the issue that says why not.
    fn file(&self, uri_text: &str, pointer: &str) -> Result<PathBuf, Box<Issue>> {
        use lacquer_importer::access::Refusal;
        let path = match uri::resolve_path(self.base_dir, uri_text, true) {
            Resolved::File(p) => p,
            // Not answered when everything is allowed lexically: the policy decides.
            Resolved::Outside => {
                return Err(Box::new(at(
                    &codes::GLTF_URI_OUTSIDE_ASSET,
                    RESOURCES_CHECK,
                    pointer,
                    format!("'{uri_text}' is outside the asset's folder."),
                )))
            }
            Resolved::Unsupported(problem) => {
                return Err(Box::new(at(&codes::IO_ERROR, RESOURCES_CHECK, pointer, format!("'{uri_text}': {problem}."))))
            }
        };
        self.policy.check(&path).map_err(|refusal| {
            let code = match refusal {
                Refusal::Outside { .. } => &codes::GLTF_URI_OUTSIDE_ASSET,
                Refusal::NotRegular { .. } => {
                    self.special.set(true);
                    &codes::IO_ERROR
                }
                _ => &codes::IO_ERROR,
            };
            let verb = if matches!(refusal, Refusal::Io { .. }) { "cannot be read" } else { "is refused" };
            Box::new(at(code, RESOURCES_CHECK, pointer, format!("'{uri_text}' {verb}: {refusal}.")))
        })
    }
}

/// Resolves and reads every buffer (and checks every image URI); returns each buffer's
/// bytes where they could be had.
pub fn resources(
    root: &Map<String, Value>,
    place: &Place,
    bin: Option<&[u8]>,
    out: &mut Vec<Issue>,
    info: &mut Vec<Resource>,
) -> Vec<Option<Vec<u8>>> {
    let mut buffers = Vec::new();
    for (i, b) in arr(root, "buffers").iter().enumerate() {
        let pointer = format!("/buffers/{i}");
        let declared = uint(b, "byteLength");
        let data: Option<Vec<u8>> = match b.get("uri").and_then(Value::as_str) {
            Some(u) if u.starts_with("data:") => {
                info.push(Resource {
                    pointer: pointer.clone(),
                    storage: "data-uri".into(),
                    mime_type: None,
                    byte_length: declared,
                    uri: None,
                });
                match uri::decode_data_uri(u) {
                    Some(Ok(d)) => Some(d),
                    Some(Err(problem)) => {
                        out.push(at(
                            &codes::INVALID_URI,
                            RESOURCES_CHECK,
                            format!("{pointer}/uri"),
                            format!("Invalid URI: {problem}."),
                        ));
                        None
                    }
                    None => None,
                }
            }
            Some(u) => {
                info.push(Resource {
                    pointer: pointer.clone(),
                    storage: "external".into(),
                    mime_type: None,
                    byte_length: declared,
                    uri: Some(u.to_string()),
                });
                match place.file(u, &format!("{pointer}/uri")).and_then(|path| {
                    std::fs::read(&path).map_err(|e| {
                        Box::new(at(
                            &codes::IO_ERROR,
                            RESOURCES_CHECK,
                            format!("{pointer}/uri"),
                            format!("'{u}' cannot be read: {e}."),
                        ))
                    })
                }) {
                    Ok(d) => Some(d),
                    Err(issue) => {
                        out.push(*issue);
                        None
                    }
                }
            }
            None if i == 0 && bin.is_some() => {
                info.push(Resource {
                    pointer: pointer.clone(),
                    storage: "glb".into(),
                    mime_type: None,
                    byte_length: declared,
                    uri: None,
                });
                let bin = bin.unwrap_or_default();
                if let Some(n) = declared {
                    if bin.len() as u64 > n + 3 {
                        out.push(at(
                            &codes::BUFFER_GLB_CHUNK_TOO_BIG,
                            RESOURCES_CHECK,
                            pointer.clone(),
                            format!("GLB-stored BIN chunk contains {} extra padding byte(s).", bin.len() as u64 - n),
                        ));
                    }
                }
                Some(bin.to_vec())
            }
            None => {
                out.push(at(
                    &codes::BUFFER_MISSING_GLB_DATA,
                    RESOURCES_CHECK,
                    pointer.clone(),
                    "Buffer refers to an unresolved GLB binary chunk.".into(),
                ));
                None
            }
        };
        if let (Some(d), Some(n)) = (&data, declared) {
            if (d.len() as u64) < n {
                out.push(at(
                    &codes::BUFFER_BYTE_LENGTH_MISMATCH,
                    RESOURCES_CHECK,
                    pointer.clone(),
                    format!("Actual data byte length ({}) is less than the declared buffer byte length ({n}).", d.len()),
                ));
            }
        }
        buffers.push(data);
    }
    for (i, image) in arr(root, "images").iter().enumerate() {
        let pointer = format!("/images/{i}");
        let mime = image.get("mimeType").and_then(Value::as_str).map(str::to_string);
        match image.get("uri").and_then(Value::as_str) {
            Some(u) if u.starts_with("data:") => {
                info.push(Resource {
                    pointer: pointer.clone(),
                    storage: "data-uri".into(),
                    mime_type: mime,
                    byte_length: None,
                    uri: None,
                });
                if let Some(Err(problem)) = uri::decode_data_uri(u) {
                    out.push(at(
                        &codes::INVALID_URI,
                        RESOURCES_CHECK,
                        format!("{pointer}/uri"),
                        format!("Invalid URI: {problem}."),
                    ));
                }
            }
            Some(u) => {
                info.push(Resource {
                    pointer: pointer.clone(),
                    storage: "external".into(),
                    mime_type: mime,
                    byte_length: None,
                    uri: Some(u.to_string()),
                });
                if let Err(issue) = place.file(u, &format!("{pointer}/uri")) {
                    out.push(*issue);
                }
            }
            None => {
                info.push(Resource { pointer, storage: "buffer-view".into(), mime_type: mime, byte_length: None, uri: None })
            }
        }
    }
    buffers
}

/// Bytes per component.
fn component_size(component_type: u64) -> Option<usize> {
    match component_type {
        5120 | 5121 => Some(1),
        5122 | 5123 => Some(2),
        5125 | 5126 => Some(4),
        _ => None,
    }
}

/// Components per element, and columns (matrices are stored column by column, each
/// column aligned to 4 bytes).
fn components(ty: &str) -> Option<(usize, usize)> {
    Some(match ty {
        "SCALAR" => (1, 1),
        "VEC2" => (2, 1),
        "VEC3" => (3, 1),
        "VEC4" => (4, 1),
        "MAT2" => (4, 2),
        "MAT3" => (9, 3),
        "MAT4" => (16, 4),
        _ => return None,
    })
}

/// An accessor whose bytes all lie inside its buffer's data.
pub struct Laid<'a> {
    bytes: &'a [u8],
    start: usize,
    stride: usize,
    count: usize,
    comps: usize,
    rows: usize,
    column_stride: usize,
    size: usize,
    component_type: u64,
    normalized: bool,
}

impl Laid<'_> {
    /// Component `c` of element `e`, as stored (not normalised).
    fn raw(&self, e: usize, c: usize) -> f64 {
        let (col, row) = (c / self.rows, c % self.rows);
        let at = self.start + e * self.stride + col * self.column_stride + row * self.size;
        let b = &self.bytes[at..at + self.size];
        match self.component_type {
            5120 => b[0] as i8 as f64,
            5121 => b[0] as f64,
            5122 => i16::from_le_bytes([b[0], b[1]]) as f64,
            5123 => u16::from_le_bytes([b[0], b[1]]) as f64,
            5125 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            _ => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        }
    }

    /// The value a shader sees (normalised integers mapped to [0, 1] or [-1, 1]).
    fn value(&self, e: usize, c: usize) -> f64 {
        let x = self.raw(e, c);
        if !self.normalized {
            return x;
        }
        match self.component_type {
            5120 => (x / 127.0).max(-1.0),
            5121 => x / 255.0,
            5122 => (x / 32767.0).max(-1.0),
            5123 => x / 65535.0,
            _ => x,
        }
    }
}

/// Buffer views and accessors: every range inside what it refers to, offsets aligned.
/// Returns, per accessor, its bytes where they can be read.
pub fn layout<'a>(root: &Map<String, Value>, buffers: &'a [Option<Vec<u8>>], out: &mut Vec<Issue>) -> Vec<Option<Laid<'a>>> {
    let views = arr(root, "bufferViews");
    let buffer_values = arr(root, "buffers");
    for (i, v) in views.iter().enumerate() {
        let (Some(b), Some(len)) = (uint(v, "buffer"), uint(v, "byteLength")) else {
            continue;
        };
        let offset = uint(v, "byteOffset").unwrap_or(0);
        if let Some(blen) = buffer_values.get(b as usize).and_then(|b| uint(b, "byteLength")) {
            if offset.saturating_add(len) > blen {
                out.push(at(
                    &codes::BUFFER_VIEW_TOO_LONG,
                    LAYOUT_CHECK,
                    format!("/bufferViews/{i}"),
                    format!("BufferView does not fit buffer ({b}) byteLength ({blen})."),
                ));
            }
        }
        if let Some(stride) = uint(v, "byteStride") {
            if stride > len {
                out.push(at(
                    &codes::BUFFER_VIEW_TOO_BIG_BYTE_STRIDE,
                    LAYOUT_CHECK,
                    format!("/bufferViews/{i}/byteStride"),
                    format!("Buffer view's byteStride ({stride}) is greater than byteLength ({len})."),
                ));
            }
        }
    }
    let mut laid = Vec::new();
    for (i, a) in arr(root, "accessors").iter().enumerate() {
        laid.push(accessor_layout(i, a, views, buffers, out));
    }
    laid
}

fn accessor_layout<'a>(
    i: usize,
    a: &Value,
    views: &[Value],
    buffers: &'a [Option<Vec<u8>>],
    out: &mut Vec<Issue>,
) -> Option<Laid<'a>> {
    let p = format!("/accessors/{i}");
    let component_type = uint(a, "componentType")?;
    let size = component_size(component_type)?;
    let (comps, columns) = components(a.get("type")?.as_str()?)?;
    let count = uint(a, "count")? as usize;
    for key in ["min", "max"] {
        if let Some(n) = a.get(key).and_then(Value::as_array).map(Vec::len) {
            if n != comps {
                out.push(at(
                    &codes::ARRAY_LENGTH_NOT_IN_LIST,
                    LAYOUT_CHECK,
                    format!("{p}/{key}"),
                    format!("Invalid array length {n}. Valid lengths are: ({comps})."),
                ));
            }
        }
    }
    let rows = comps / columns;
    // Matrix columns start on 4-byte boundaries.
    let column_stride = if columns > 1 { (rows * size).div_ceil(4) * 4 } else { rows * size };
    let element = column_stride * columns;
    let view_index = uint(a, "bufferView")? as usize;
    let view = views.get(view_index)?;
    let offset = uint(a, "byteOffset").unwrap_or(0) as usize;
    let view_offset = uint(view, "byteOffset").unwrap_or(0) as usize;
    let view_len = uint(view, "byteLength")? as usize;
    if !offset.is_multiple_of(size) {
        out.push(at(
            &codes::ACCESSOR_OFFSET_ALIGNMENT,
            LAYOUT_CHECK,
            format!("{p}/byteOffset"),
            format!("Offset {offset} is not a multiple of componentType length {size}."),
        ));
    } else if !(offset + view_offset).is_multiple_of(size) {
        out.push(at(
            &codes::ACCESSOR_TOTAL_OFFSET_ALIGNMENT,
            LAYOUT_CHECK,
            format!("{p}/byteOffset"),
            format!("Accessor's total byteOffset {} isn't a multiple of componentType length {size}.", offset + view_offset),
        ));
    }
    let stride = match uint(view, "byteStride") {
        Some(s) if (s as usize) < element => {
            out.push(at(
                &codes::ACCESSOR_SMALL_BYTESTRIDE,
                LAYOUT_CHECK,
                p.clone(),
                format!("Referenced bufferView's byteStride value {s} is less than accessor element's length {element}."),
            ));
            return None;
        }
        Some(s) => s as usize,
        None => element,
    };
    let needed = (count.max(1) as u128 - 1) * stride as u128 + element as u128 + offset as u128;
    if needed > view_len as u128 {
        out.push(at(
            &codes::ACCESSOR_TOO_LONG,
            LAYOUT_CHECK,
            p.clone(),
            format!(
                "Accessor (offset: {offset}, length: {}) does not fit referenced bufferView [{view_index}] length {view_len}.",
                needed - offset as u128
            ),
        ));
        return None;
    }
    let data = buffers.get(uint(view, "buffer")? as usize)?.as_ref()?;
    let start = view_offset.checked_add(offset)?;
    if (start as u128 + needed - offset as u128) > data.len() as u128 || view_offset + view_len > data.len() {
        return None; // BUFFER_VIEW_TOO_LONG / BUFFER_BYTE_LENGTH_MISMATCH said so
    }
    if a.get("sparse").is_some() {
        return None; // the data check reads dense accessors only (see the README)
    }
    Some(Laid {
        bytes: data,
        start,
        stride,
        count,
        comps,
        rows,
        column_stride,
        size,
        component_type,
        normalized: a.get("normalized").and_then(Value::as_bool).unwrap_or(false),
    })
}

/// Counts issues of one code on one accessor: the first few are single issues, the rest
/// one issue counting them.
struct Tally {
    rule: &'static Rule,
    pointer: String,
    seen: u64,
    rest: Option<String>,
}

impl Tally {
    fn new(rule: &'static Rule, pointer: String) -> Tally {
        Tally { rule, pointer, seen: 0, rest: None }
    }

    fn note(&mut self, out: &mut Vec<Issue>, message: impl FnOnce() -> String) {
        self.seen += 1;
        if self.seen <= SINGLE {
            out.push(at(self.rule, DATA_CHECK, self.pointer.clone(), message()));
        } else if self.rest.is_none() {
            self.rest = Some(message());
        }
    }

    fn flush(self, out: &mut Vec<Issue>) {
        if let Some(message) = self.rest {
            out.push(Issue { count: self.seen - SINGLE, ..at(self.rule, DATA_CHECK, self.pointer, message) });
        }
    }
}

/// How each accessor is used by the meshes.
#[derive(Default, Clone, Copy)]
struct Usage {
    normal: bool,
    tangent: bool,
    /// Indices of primitives with this many vertices (the smallest, if shared).
    indices_of: Option<usize>,
}

/// Primitive-level rules, and what each accessor is used as.
pub fn meshes(root: &Map<String, Value>, out: &mut Vec<Issue>) -> Vec<UsageOut> {
    let accessors = arr(root, "accessors");
    let mut usage = vec![Usage::default(); accessors.len()];
    let count_of = |i: u64| accessors.get(i as usize).and_then(|a| uint(a, "count"));
    for (m, mesh) in arr(root, "meshes").iter().enumerate() {
        for (k, prim) in mesh.get("primitives").and_then(Value::as_array).into_iter().flatten().enumerate() {
            let p = format!("/meshes/{m}/primitives/{k}");
            let Some(attributes) = prim.get("attributes").and_then(Value::as_object) else {
                continue;
            };
            match attributes.get("POSITION").and_then(Value::as_u64) {
                None => out.push(at(
                    &codes::MESH_PRIMITIVE_NO_POSITION,
                    MESHES_CHECK,
                    format!("{p}/attributes"),
                    "No POSITION attribute found.".into(),
                )),
                Some(a) => {
                    if let Some(acc) = accessors.get(a as usize) {
                        if acc.get("min").is_none() || acc.get("max").is_none() {
                            out.push(at(
                                &codes::MESH_PRIMITIVE_POSITION_ACCESSOR_WITHOUT_BOUNDS,
                                MESHES_CHECK,
                                format!("{p}/attributes/POSITION"),
                                format!("accessor.min and accessor.max must be defined for POSITION attribute accessor {a}."),
                            ));
                        }
                    }
                }
            }
            let quantized = root
                .get("extensionsUsed")
                .and_then(Value::as_array)
                .is_some_and(|u| u.iter().any(|e| e == "KHR_mesh_quantization"));
            for (semantic, index) in attributes {
                let Some(acc) = index.as_u64().and_then(|i| accessors.get(i as usize)) else {
                    continue;
                };
                if !attribute_format_ok(semantic, acc, quantized) {
                    out.push(at(
                        &codes::MESH_PRIMITIVE_ATTRIBUTES_ACCESSOR_INVALID_FORMAT,
                        MESHES_CHECK,
                        format!("{p}/attributes/{semantic}"),
                        format!(
                            "Invalid accessor format for {semantic}: type {}, componentType {}.",
                            acc.get("type").unwrap_or(&Value::Null),
                            acc.get("componentType").unwrap_or(&Value::Null)
                        ),
                    ));
                }
            }
            let counts: Vec<u64> = attributes.values().filter_map(Value::as_u64).filter_map(count_of).collect();
            if counts.windows(2).any(|w| w[0] != w[1]) {
                out.push(at(
                    &codes::MESH_PRIMITIVE_UNEQUAL_ACCESSOR_COUNT,
                    MESHES_CHECK,
                    format!("{p}/attributes"),
                    format!("All accessors of the same primitive must have the same count ({counts:?})."),
                ));
            }
            let vertices = counts.iter().copied().min();
            for (name, flag) in [("NORMAL", 0), ("TANGENT", 1)] {
                if let Some(u) = attributes.get(name).and_then(Value::as_u64).and_then(|a| usage.get_mut(a as usize)) {
                    if flag == 0 {
                        u.normal = true;
                    } else {
                        u.tangent = true;
                    }
                }
            }
            if let Some(ix) = prim.get("indices").and_then(Value::as_u64) {
                if let Some(acc) = accessors.get(ix as usize) {
                    let ok_format = acc.get("type").and_then(Value::as_str) == Some("SCALAR")
                        && matches!(uint(acc, "componentType"), Some(5121 | 5123 | 5125));
                    if !ok_format {
                        out.push(at(
                            &codes::MESH_PRIMITIVE_INDICES_ACCESSOR_INVALID_FORMAT,
                            MESHES_CHECK,
                            format!("{p}/indices"),
                            "Invalid indices accessor format. Must be a SCALAR of UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT.".into(),
                        ));
                    }
                    if let (Some(u), Some(v)) = (usage.get_mut(ix as usize), vertices) {
                        u.indices_of = Some(u.indices_of.map_or(v as usize, |old| old.min(v as usize)));
                    }
                }
            }
        }
    }
    usage.into_iter().map(UsageOut).collect()
}

/// Whether an attribute's accessor has a format its semantic allows (glTF 2.0 §3.7.2.1).
fn attribute_format_ok(semantic: &str, acc: &Value, quantized: bool) -> bool {
    let ty = acc.get("type").and_then(Value::as_str).unwrap_or("");
    let ct = uint(acc, "componentType");
    let normalized = acc.get("normalized").and_then(Value::as_bool).unwrap_or(false);
    let float = ct == Some(5126);
    let unorm = normalized && matches!(ct, Some(5121 | 5123));
    let base = semantic.split('_').next().unwrap_or("");
    if semantic.starts_with('_') {
        return ct.is_some(); // application-specific
    }
    if quantized && matches!(base, "POSITION" | "NORMAL" | "TANGENT" | "TEXCOORD") {
        return ct.is_some(); // KHR_mesh_quantization widens these
    }
    match base {
        "POSITION" | "NORMAL" => ty == "VEC3" && float,
        "TANGENT" => ty == "VEC4" && float,
        "TEXCOORD" => ty == "VEC2" && (float || unorm),
        "COLOR" => matches!(ty, "VEC3" | "VEC4") && (float || unorm),
        "JOINTS" => ty == "VEC4" && matches!(ct, Some(5121 | 5123)),
        "WEIGHTS" => ty == "VEC4" && (float || unorm),
        _ => ct.is_some(),
    }
}

/// What [`meshes`] found out about one accessor (opaque outside this module).
#[derive(Clone, Copy)]
pub struct UsageOut(Usage);

/// Reads every laid-out accessor's data.
pub fn accessor_data(root: &Map<String, Value>, laid: &[Option<Laid>], usage: &[UsageOut], out: &mut Vec<Issue>) {
    let accessors = arr(root, "accessors");
    for (i, (l, a)) in laid.iter().zip(accessors).enumerate() {
        let Some(l) = l else { continue };
        let u = usage.get(i).map(|u| u.0).unwrap_or_default();
        let p = format!("/accessors/{i}");
        let float = l.component_type == 5126;
        let mut invalid = Tally::new(&codes::ACCESSOR_INVALID_FLOAT, p.clone());
        let mut non_unit = Tally::new(&codes::ACCESSOR_VECTOR3_NON_UNIT, p.clone());
        let mut sign = Tally::new(&codes::ACCESSOR_INVALID_SIGN, p.clone());
        let mut oob = Tally::new(&codes::ACCESSOR_INDEX_OOB, p.clone());
        let mut lo = vec![f64::INFINITY; l.comps];
        let mut hi = vec![f64::NEG_INFINITY; l.comps];
        let declared = |key: &str| -> Option<Vec<f64>> {
            let v: Vec<f64> = a.get(key)?.as_array()?.iter().filter_map(Value::as_f64).collect();
            (v.len() == l.comps).then_some(v)
        };
        let (dmin, dmax) = (declared("min"), declared("max"));
        let mut below = vec![0u64; l.comps];
        let mut nonfinite = vec![false; l.comps];
        let mut above = vec![0u64; l.comps];
        let vec3 = (u.normal && l.comps == 3) || (u.tangent && l.comps == 4);
        for e in 0..l.count {
            let mut bad = false;
            for c in 0..l.comps {
                let x = l.raw(e, c);
                if float && !x.is_finite() {
                    bad = true;
                    nonfinite[c] = true;
                    invalid.note(out, || {
                        format!(
                            "Accessor element at index {} is {}.",
                            e * l.comps + c,
                            if x.is_nan() { "NaN" } else { "Infinity" }
                        )
                    });
                    continue;
                }
                lo[c] = lo[c].min(x);
                hi[c] = hi[c].max(x);
                if let Some(m) = &dmin {
                    if x < bound(m[c], float) {
                        below[c] += 1;
                    }
                }
                if let Some(m) = &dmax {
                    if x > bound(m[c], float) {
                        above[c] += 1;
                    }
                }
            }
            if bad {
                continue;
            }
            if vec3 {
                let (x, y, z) = (l.value(e, 0), l.value(e, 1), l.value(e, 2));
                let len = (x * x + y * y + z * z).sqrt();
                if (len - 1.0).abs() > UNIT_LENGTH_THRESHOLD_VEC3 {
                    non_unit.note(out, || {
                        format!(
                            "Vector3 at accessor indices {}..{} is not of unit length: {len}.",
                            e * l.comps,
                            e * l.comps + 2
                        )
                    });
                }
                if u.tangent && l.comps == 4 {
                    let w = l.value(e, 3);
                    if w != 1.0 && w != -1.0 {
                        sign.note(out, || format!("Vector3 with sign at accessor indices {}..{} has invalid w component: {w}. Must be 1.0 or -1.0.", e * 4, e * 4 + 3));
                    }
                }
            }
            if let Some(vertices) = u.indices_of {
                let ix = l.raw(e, 0);
                if ix >= vertices as f64 {
                    oob.note(out, || {
                        format!("Indices accessor element at index {e} has value {ix} that is greater than the maximum vertex index available ({}).", vertices.saturating_sub(1))
                    });
                }
            }
        }
        for t in [invalid, non_unit, sign, oob] {
            t.flush(out);
        }
        for c in 0..l.comps {
            // A component with NaN or infinity has no actual minimum or maximum: the declared
            // ones cannot match (glTF-Validator reports both, and so does Lacquer). Elements
            // out of the bounds are reported besides a mismatch, as glTF-Validator does.
            let actual = |x: f64| {
                if nonfinite[c] {
                    "NaN".to_string()
                } else {
                    x.to_string()
                }
            };
            if let Some(m) = &dmin {
                if below[c] > 0 {
                    out.push(at(
                        &codes::ACCESSOR_ELEMENT_OUT_OF_MIN_BOUND,
                        DATA_CHECK,
                        format!("{p}/min/{c}"),
                        format!("Accessor contains {} element(s) less than declared minimum value {}.", below[c], m[c]),
                    ));
                }
                if nonfinite[c] || (lo[c].is_finite() && lo[c] != bound(m[c], float)) {
                    out.push(at(
                        &codes::ACCESSOR_MIN_MISMATCH,
                        DATA_CHECK,
                        format!("{p}/min/{c}"),
                        format!(
                            "Declared minimum value for this component ({}) does not match actual minimum ({}).",
                            m[c],
                            actual(lo[c])
                        ),
                    ));
                }
            }
            if let Some(m) = &dmax {
                if above[c] > 0 {
                    out.push(at(
                        &codes::ACCESSOR_ELEMENT_OUT_OF_MAX_BOUND,
                        DATA_CHECK,
                        format!("{p}/max/{c}"),
                        format!("Accessor contains {} element(s) greater than declared maximum value {}.", above[c], m[c]),
                    ));
                }
                if nonfinite[c] || (hi[c].is_finite() && hi[c] != bound(m[c], float)) {
                    out.push(at(
                        &codes::ACCESSOR_MAX_MISMATCH,
                        DATA_CHECK,
                        format!("{p}/max/{c}"),
                        format!(
                            "Declared maximum value for this component ({}) does not match actual maximum ({}).",
                            m[c],
                            actual(hi[c])
                        ),
                    ));
                }
            }
        }
    }
}

/// A declared bound as the data's type holds it: float data is compared at f32 precision
/// (what glTF-Validator does), integers exactly.
fn bound(x: f64, float: bool) -> f64 {
    if float {
        x as f32 as f64
    } else {
        x
    }
}
