//! Structure-aware mutations of the checked-in samples: glTF / native JSON (numbers, indices,
//! types, URIs, keys), the GLB container (header and chunk lengths and types) and EXR headers
//! (the attributes' values and sizes, the offset table), over a seeded PRNG so that a run is
//! reproducible from its seed.

use serde_json::{Map, Value};

/// SplitMix64: small, fast, good enough to pick mutations.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed ^ 0x9E37_79B9_7F4A_7C15)
    }

    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// In 0..n (n > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }

    pub fn chance(&mut self, one_in: usize) -> bool {
        self.below(one_in) == 0
    }

    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// Boundary values for lengths, counts, offsets and indices.
const INTERESTING_U32: &[u32] =
    &[0, 1, 2, 3, 4, 7, 8, 12, 16, 255, 256, 4096, 65535, 65536, 0x7fff_ffff, 0x8000_0000, 0xffff_fff0, 0xffff_ffff];

const INTERESTING_NUMBERS: &[f64] = &[
    0.0,
    -0.0,
    1.0,
    -1.0,
    2.0,
    3.0,
    4.0,
    0.5,
    255.0,
    256.0,
    65535.0,
    65536.0,
    2147483647.0,
    2147483648.0,
    4294967295.0,
    4294967296.0,
    9007199254740993.0,
    -2147483648.0,
    1e38,
    3.5e38,
    1e308,
    -1e308,
    1e-45,
    5126.0,
    5125.0,
    5123.0,
    5121.0,
    5120.0,
    5122.0,
    5124.0,
];

const INTERESTING_STRINGS: &[&str] = &[
    "",
    "../outside.bin",
    "../../../../../../etc/passwd",
    "/etc/passwd",
    "/dev/zero",
    "%2e%2e/%2e%2e/x.png",
    "file:///etc/passwd",
    "http://example.invalid/x.png",
    "C:\\Windows\\x.png",
    "data:application/octet-stream;base64,AAAA",
    "data:application/octet-stream;base64,%%%%",
    "data:,",
    "data:image/png;base64,iVBORw0KGgo=",
    "missing.bin",
    "textures/../x.png",
    "SCALAR",
    "VEC2",
    "VEC3",
    "VEC4",
    "MAT2",
    "MAT3",
    "MAT4",
    "BLEND",
    "MASK",
    "OPAQUE",
    "image/png",
    "image/jpeg",
    "KHR_materials_volume",
    "LACQUER_materials_layered",
    "2.0",
    "3.0",
    "1.0",
];

/// Keys whose values are indices into other arrays, or sizes.
const KEYS: &[&str] = &[
    "buffer",
    "bufferView",
    "byteOffset",
    "byteLength",
    "byteStride",
    "count",
    "componentType",
    "type",
    "indices",
    "sparse",
    "uri",
    "min",
    "max",
    "normalized",
    "index",
    "source",
    "sampler",
    "material",
    "mesh",
    "node",
    "children",
    "nodes",
    "scene",
    "camera",
    "texCoord",
    "POSITION",
    "NORMAL",
    "TANGENT",
    "TEXCOORD_0",
    "TEXCOORD_1",
    "mode",
    "extensionsRequired",
    "extensionsUsed",
    "version",
    "layers",
    "texture",
    "textures",
];

fn interesting_value(rng: &mut Rng) -> Value {
    match rng.below(8) {
        0 => Value::Null,
        1 => Value::Bool(rng.chance(2)),
        2 => Value::Array(Vec::new()),
        3 => Value::Object(Map::new()),
        4 => Value::String(rng.pick(INTERESTING_STRINGS).to_string()),
        5 => Value::from(rng.below(12) as i64 - 1),
        _ => number(*rng.pick(INTERESTING_NUMBERS)),
    }
}

fn number(x: f64) -> Value {
    if x.fract() == 0.0 && x.abs() < 9.0e15 {
        Value::from(x as i64)
    } else {
        serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)
    }
}

fn count_nodes(v: &Value) -> usize {
    1 + match v {
        Value::Array(a) => a.iter().map(count_nodes).sum(),
        Value::Object(o) => o.values().map(count_nodes).sum(),
        _ => 0,
    }
}

/// Applies `f` to the `n`th value of a depth-first walk; whether it was found.
fn with_nth(v: &mut Value, n: &mut usize, f: &mut dyn FnMut(&mut Value)) -> bool {
    if *n == 0 {
        f(v);
        return true;
    }
    *n -= 1;
    match v {
        Value::Array(a) => a.iter_mut().any(|x| with_nth(x, n, f)),
        Value::Object(o) => o.values_mut().any(|x| with_nth(x, n, f)),
        _ => false,
    }
}

/// One structure-aware mutation of a JSON document: a number, string, array or object
/// somewhere in it.
pub fn mutate_json(rng: &mut Rng, doc: &mut Value) {
    let mut n = rng.below(count_nodes(doc));
    with_nth(doc, &mut n, &mut |node| mutate_node(rng, node));
}

fn mutate_node(rng: &mut Rng, node: &mut Value) {
    match node {
        Value::Number(num) => {
            let x = num.as_f64().unwrap_or(0.0);
            *node = match rng.below(4) {
                0 => number(x + (rng.below(5) as f64 - 2.0)),
                1 => number(x * 2.0 + 1.0),
                2 => number(-x),
                _ => number(*rng.pick(INTERESTING_NUMBERS)),
            };
        }
        Value::String(s) => {
            *node = match rng.below(4) {
                0 => Value::String(format!("{s}{s}")),
                1 => Value::String("x".repeat(rng.below(5000))),
                _ => Value::String(rng.pick(INTERESTING_STRINGS).to_string()),
            };
        }
        Value::Array(a) => match rng.below(5) {
            0 if !a.is_empty() => {
                let i = rng.below(a.len());
                let dup = a[i].clone();
                a.insert(i, dup);
            }
            1 if !a.is_empty() => {
                a.truncate(rng.below(a.len()));
            }
            2 if a.len() > 1 => {
                let (i, j) = (rng.below(a.len()), rng.below(a.len()));
                a.swap(i, j);
            }
            3 => a.push(interesting_value(rng)),
            _ => *node = interesting_value(rng),
        },
        Value::Object(o) => match rng.below(4) {
            0 if !o.is_empty() => {
                let k = o.keys().nth(rng.below(o.len())).cloned().unwrap_or_default();
                o.remove(&k);
            }
            1 | 2 => {
                let k = rng.pick(KEYS).to_string();
                let v = if rng.chance(2) { Value::from(rng.below(12) as i64 - 1) } else { interesting_value(rng) };
                o.insert(k, v);
            }
            _ => *node = interesting_value(rng),
        },
        _ => *node = interesting_value(rng),
    }
}

/// Byte-level havoc: flips, boundary values, insertions, deletions, truncation.
pub fn mutate_bytes(rng: &mut Rng, data: &mut Vec<u8>) {
    if data.is_empty() {
        data.push(rng.next() as u8);
        return;
    }
    let at = rng.below(data.len());
    match rng.below(7) {
        0 => data[at] ^= 1 << rng.below(8),
        1 => data[at] = *rng.pick(&[0u8, 0xff, 0x7f, 0x80, 0x01]),
        2 if at + 4 <= data.len() => {
            data[at..at + 4].copy_from_slice(&rng.pick(INTERESTING_U32).to_le_bytes());
        }
        3 => {
            let n = rng.below(64) + 1;
            let bytes: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
            data.splice(at..at, bytes);
        }
        4 => {
            let end = (at + rng.below(256) + 1).min(data.len());
            data.drain(at..end);
        }
        5 => data.truncate(at),
        _ => {
            let end = (at + rng.below(64) + 1).min(data.len());
            let chunk = data[at..end].to_vec();
            let to = rng.below(data.len());
            data.splice(to..to, chunk);
        }
    }
}

/// A GLB's JSON and BIN chunks, when its container is well formed.
pub fn split_glb(bytes: &[u8]) -> Option<(Value, Vec<u8>)> {
    let u32_at = |at: usize| bytes.get(at..at + 4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
    if bytes.get(..4)? != b"glTF" {
        return None;
    }
    let json_len = u32_at(12)?;
    let json: Value = serde_json::from_slice(bytes.get(20..20 + json_len)?).ok()?;
    let bin_at = 20 + json_len;
    let bin = match u32_at(bin_at) {
        Some(n) => bytes.get(bin_at + 8..bin_at + 8 + n)?.to_vec(),
        None => Vec::new(),
    };
    Some((json, bin))
}

/// One mutation of a glTF, GLB or native document: of its JSON (then re-packed), of its GLB
/// header and chunk headers, or of its bytes.
pub fn mutate_gltf(rng: &mut Rng, seed: &[u8]) -> Vec<u8> {
    let rounds = 1 + rng.below(4);
    if let Some((mut json, bin)) = split_glb(seed) {
        match rng.below(10) {
            0..=5 => {
                for _ in 0..rounds {
                    mutate_json(rng, &mut json);
                }
                crate::common::glb_raw(&json, &bin)
            }
            6 | 7 => {
                // The container: magic, version, total length, the chunks' lengths and types.
                let mut out = seed.to_vec();
                let json_len = u32::from_le_bytes([seed[12], seed[13], seed[14], seed[15]]) as usize;
                let fields = [4usize, 8, 12, 16, 20 + json_len, 24 + json_len];
                let at = *rng.pick(&fields);
                if at + 4 <= out.len() {
                    out[at..at + 4].copy_from_slice(&rng.pick(INTERESTING_U32).to_le_bytes());
                }
                out
            }
            _ => {
                let mut out = seed.to_vec();
                for _ in 0..rounds {
                    mutate_bytes(rng, &mut out);
                }
                out
            }
        }
    } else if let (true, Ok(mut json)) = (rng.below(5) != 0, serde_json::from_slice::<Value>(seed)) {
        for _ in 0..rounds {
            mutate_json(rng, &mut json);
        }
        if rng.chance(2) { serde_json::to_vec(&json) } else { serde_json::to_vec_pretty(&json) }.expect("JSON serialises")
    } else {
        let mut out = seed.to_vec();
        for _ in 0..rounds {
            mutate_bytes(rng, &mut out);
        }
        out
    }
}

/// The header attributes of an EXR: (name, type, offset of the size field, value range).
fn exr_attributes(bytes: &[u8]) -> Vec<(String, String, usize, std::ops::Range<usize>)> {
    let mut out = Vec::new();
    let mut at = 8;
    let cstr = |at: usize| -> Option<(String, usize)> {
        let end = at + bytes.get(at..)?.iter().position(|&b| b == 0)?;
        Some((String::from_utf8_lossy(&bytes[at..end]).into_owned(), end + 1))
    };
    while let Some((name, next)) = cstr(at) {
        if name.is_empty() {
            break;
        }
        let Some((ty, size_at)) = cstr(next) else { break };
        let Some(size) = bytes.get(size_at..size_at + 4).map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]])) else {
            break;
        };
        let start = size_at + 4;
        let end = start + size.max(0) as usize;
        if end > bytes.len() {
            break;
        }
        out.push((name, ty, size_at, start..end));
        at = end;
    }
    out
}

const INTERESTING_I32: &[i32] =
    &[0, -1, 1, 2, 127, 128, 16383, 16384, 65535, 1 << 20, 1 << 24, i32::MAX, i32::MAX - 1, i32::MIN, i32::MIN + 1];

/// One mutation of an EXR: a header attribute's value (windows, channels, compression, line
/// order, tiles), an attribute's size field, the offset table, or the bytes.
pub fn mutate_exr(rng: &mut Rng, seed: &[u8]) -> Vec<u8> {
    let mut out = seed.to_vec();
    let set_i32 = |out: &mut Vec<u8>, at: usize, v: i32| {
        if at + 4 <= out.len() {
            out[at..at + 4].copy_from_slice(&v.to_le_bytes());
        }
    };
    for _ in 0..1 + rng.below(3) {
        // Read again each round: an earlier one may have moved or cut the header.
        let attrs = exr_attributes(&out);
        let header_end = attrs.last().map_or(8, |a| a.3.end + 1);
        match rng.below(10) {
            0..=4 if !attrs.is_empty() => {
                let (_, ty, _, range) = rng.pick(&attrs).clone();
                match ty.as_str() {
                    "box2i" | "int" | "v2i" | "tiledesc" | "chlist" | "preview" => {
                        let words = (range.end - range.start) / 4;
                        if words > 0 {
                            let at = range.start + 4 * rng.below(words);
                            set_i32(&mut out, at, *rng.pick(INTERESTING_I32));
                        }
                    }
                    "compression" | "lineOrder" | "envmap" if range.start < out.len() => {
                        out[range.start] = rng.below(12) as u8;
                    }
                    _ if range.start < range.end && range.end <= out.len() => {
                        let at = range.start + rng.below(range.end - range.start);
                        out[at] ^= 1 << rng.below(8);
                    }
                    _ => {}
                }
            }
            5 if !attrs.is_empty() => {
                let (_, _, size_at, _) = rng.pick(&attrs).clone();
                set_i32(&mut out, size_at, *rng.pick(INTERESTING_I32));
            }
            6 | 7 if header_end + 8 <= out.len() => {
                // The offset table right after the header: u64 chunk offsets.
                let at = header_end + 8 * rng.below(((out.len() - header_end) / 8).min(64));
                if at + 8 <= out.len() {
                    let v = *rng.pick(&[0u64, 1, 8, u32::MAX as u64, u64::MAX, i64::MAX as u64, out.len() as u64]);
                    out[at..at + 8].copy_from_slice(&v.to_le_bytes());
                }
            }
            _ => mutate_bytes(rng, &mut out),
        }
    }
    out
}
