//! The glTF 2.0 JSON schema (specification/2.0/schema/*.schema.json) as a table, walked
//! over the raw JSON: types (TYPE_MISMATCH, ARRAY_TYPE_MISMATCH), required properties
//! (UNDEFINED_PROPERTY), enums (VALUE_NOT_IN_LIST), ranges (VALUE_NOT_IN_RANGE), array
//! lengths, empty and duplicate arrays, unknown properties (UNEXPECTED_PROPERTY), and
//! every index against the array it names (UNRESOLVED_REFERENCE). The same table gives the
//! references, so a property is described once.

use serde_json::{Map, Value};

use lacquer_schema::codes::{self, Rule};

use crate::report::Issue;

pub const CHECK: &str = "gltf.schema";

/// A bound of a number: the value and whether it is exclusive.
type Bound = Option<(f64, bool)>;

#[derive(Clone, Copy)]
enum Kind {
    Bool,
    Str,
    /// A URI reference or data URI.
    Uri,
    /// One of these strings.
    StrEnum(&'static [&'static str]),
    /// An integer at least `min`, at most `max`.
    Int(i64, Option<i64>),
    /// One of these integers.
    IntEnum(&'static [i64]),
    Num(Bound, Bound),
    /// An index into the root array of that name.
    Id(&'static str),
    /// Unique indices into that root array, at least one.
    Ids(&'static str),
    /// Numbers: allowed lengths (empty: any, at least one), each within the bounds.
    Nums(&'static [usize], Bound, Bound),
    /// Unique strings, at least one.
    Strs,
    Obj(&'static [Field]),
    /// Objects, at least one.
    Objs(&'static [Field]),
    /// An object of accessor indices (primitive attributes, morph targets).
    Attributes,
    /// Attribute objects, at least one.
    Targets,
    /// Anything (extras).
    Any,
    /// An object of extension objects.
    Extensions,
}

struct Field {
    name: &'static str,
    kind: Kind,
    required: bool,
}

const fn f(name: &'static str, kind: Kind) -> Field {
    Field { name, kind, required: false }
}

const fn req(name: &'static str, kind: Kind) -> Field {
    Field { name, kind, required: true }
}

const UNIT: (Bound, Bound) = (Some((0.0, false)), Some((1.0, false)));
const NON_NEGATIVE: Bound = Some((0.0, false));
const POSITIVE: Bound = Some((0.0, true));
const COMPONENT_TYPES: &[i64] = &[5120, 5121, 5122, 5123, 5125, 5126];

const TEXTURE_INFO: &[Field] = &[req("index", Kind::Id("textures")), f("texCoord", Kind::Int(0, None))];
const ASSET: &[Field] =
    &[req("version", Kind::Str), f("minVersion", Kind::Str), f("generator", Kind::Str), f("copyright", Kind::Str)];
const SPARSE: &[Field] = &[
    req("count", Kind::Int(1, None)),
    req(
        "indices",
        Kind::Obj(&[
            req("bufferView", Kind::Id("bufferViews")),
            f("byteOffset", Kind::Int(0, None)),
            req("componentType", Kind::IntEnum(&[5121, 5123, 5125])),
        ]),
    ),
    req("values", Kind::Obj(&[req("bufferView", Kind::Id("bufferViews")), f("byteOffset", Kind::Int(0, None))])),
];
const ACCESSOR: &[Field] = &[
    f("bufferView", Kind::Id("bufferViews")),
    f("byteOffset", Kind::Int(0, None)),
    req("componentType", Kind::IntEnum(COMPONENT_TYPES)),
    f("normalized", Kind::Bool),
    req("count", Kind::Int(1, None)),
    req("type", Kind::StrEnum(&["SCALAR", "VEC2", "VEC3", "VEC4", "MAT2", "MAT3", "MAT4"])),
    f("max", Kind::Nums(&[1, 2, 3, 4, 9, 16], None, None)),
    f("min", Kind::Nums(&[1, 2, 3, 4, 9, 16], None, None)),
    f("sparse", Kind::Obj(SPARSE)),
];
const ANIMATION: &[Field] = &[
    req(
        "channels",
        Kind::Objs(&[
            req("sampler", Kind::Int(0, None)),
            req(
                "target",
                Kind::Obj(&[
                    f("node", Kind::Id("nodes")),
                    req("path", Kind::StrEnum(&["translation", "rotation", "scale", "weights"])),
                ]),
            ),
        ]),
    ),
    req(
        "samplers",
        Kind::Objs(&[
            req("input", Kind::Id("accessors")),
            f("interpolation", Kind::StrEnum(&["LINEAR", "STEP", "CUBICSPLINE"])),
            req("output", Kind::Id("accessors")),
        ]),
    ),
];
const BUFFER: &[Field] = &[f("uri", Kind::Uri), req("byteLength", Kind::Int(1, None))];
const BUFFER_VIEW: &[Field] = &[
    req("buffer", Kind::Id("buffers")),
    f("byteOffset", Kind::Int(0, None)),
    req("byteLength", Kind::Int(1, None)),
    f("byteStride", Kind::Int(4, Some(252))),
    f("target", Kind::IntEnum(&[34962, 34963])),
];
const CAMERA: &[Field] = &[
    f(
        "orthographic",
        Kind::Obj(&[
            req("xmag", Kind::Num(None, None)),
            req("ymag", Kind::Num(None, None)),
            req("zfar", Kind::Num(POSITIVE, None)),
            req("znear", Kind::Num(NON_NEGATIVE, None)),
        ]),
    ),
    f(
        "perspective",
        Kind::Obj(&[
            f("aspectRatio", Kind::Num(POSITIVE, None)),
            req("yfov", Kind::Num(POSITIVE, None)),
            f("zfar", Kind::Num(POSITIVE, None)),
            req("znear", Kind::Num(POSITIVE, None)),
        ]),
    ),
    req("type", Kind::StrEnum(&["perspective", "orthographic"])),
];
const IMAGE: &[Field] = &[
    f("uri", Kind::Uri),
    f("mimeType", Kind::StrEnum(&["image/jpeg", "image/png"])),
    f("bufferView", Kind::Id("bufferViews")),
];
const MATERIAL: &[Field] = &[
    f(
        "pbrMetallicRoughness",
        Kind::Obj(&[
            f("baseColorFactor", Kind::Nums(&[4], UNIT.0, UNIT.1)),
            f("baseColorTexture", Kind::Obj(TEXTURE_INFO)),
            f("metallicFactor", Kind::Num(UNIT.0, UNIT.1)),
            f("roughnessFactor", Kind::Num(UNIT.0, UNIT.1)),
            f("metallicRoughnessTexture", Kind::Obj(TEXTURE_INFO)),
        ]),
    ),
    f(
        "normalTexture",
        Kind::Obj(&[req("index", Kind::Id("textures")), f("texCoord", Kind::Int(0, None)), f("scale", Kind::Num(None, None))]),
    ),
    f(
        "occlusionTexture",
        Kind::Obj(&[
            req("index", Kind::Id("textures")),
            f("texCoord", Kind::Int(0, None)),
            f("strength", Kind::Num(UNIT.0, UNIT.1)),
        ]),
    ),
    f("emissiveTexture", Kind::Obj(TEXTURE_INFO)),
    f("emissiveFactor", Kind::Nums(&[3], UNIT.0, UNIT.1)),
    f("alphaMode", Kind::StrEnum(&["OPAQUE", "MASK", "BLEND"])),
    f("alphaCutoff", Kind::Num(NON_NEGATIVE, None)),
    f("doubleSided", Kind::Bool),
];
const PRIMITIVE: &[Field] = &[
    req("attributes", Kind::Attributes),
    f("indices", Kind::Id("accessors")),
    f("material", Kind::Id("materials")),
    f("mode", Kind::Int(0, Some(6))),
    f("targets", Kind::Targets),
];
const MESH: &[Field] = &[req("primitives", Kind::Objs(PRIMITIVE)), f("weights", Kind::Nums(&[], None, None))];
const NODE: &[Field] = &[
    f("camera", Kind::Id("cameras")),
    f("children", Kind::Ids("nodes")),
    f("skin", Kind::Id("skins")),
    f("matrix", Kind::Nums(&[16], None, None)),
    f("mesh", Kind::Id("meshes")),
    f("rotation", Kind::Nums(&[4], Some((-1.0, false)), Some((1.0, false)))),
    f("scale", Kind::Nums(&[3], None, None)),
    f("translation", Kind::Nums(&[3], None, None)),
    f("weights", Kind::Nums(&[], None, None)),
];
const WRAP: &[i64] = &[33071, 33648, 10497];
const SAMPLER: &[Field] = &[
    f("magFilter", Kind::IntEnum(&[9728, 9729])),
    f("minFilter", Kind::IntEnum(&[9728, 9729, 9984, 9985, 9986, 9987])),
    f("wrapS", Kind::IntEnum(WRAP)),
    f("wrapT", Kind::IntEnum(WRAP)),
];
const SCENE: &[Field] = &[f("nodes", Kind::Ids("nodes"))];
const SKIN: &[Field] =
    &[f("inverseBindMatrices", Kind::Id("accessors")), f("skeleton", Kind::Id("nodes")), req("joints", Kind::Ids("nodes"))];
const TEXTURE: &[Field] = &[f("sampler", Kind::Id("samplers")), f("source", Kind::Id("images"))];

/// The root's arrays of child-of-root objects (which may also have a `name`).
const ROOT_ARRAYS: &[(&str, &[Field])] = &[
    ("accessors", ACCESSOR),
    ("animations", ANIMATION),
    ("buffers", BUFFER),
    ("bufferViews", BUFFER_VIEW),
    ("cameras", CAMERA),
    ("images", IMAGE),
    ("materials", MATERIAL),
    ("meshes", MESH),
    ("nodes", NODE),
    ("samplers", SAMPLER),
    ("scenes", SCENE),
    ("skins", SKIN),
    ("textures", TEXTURE),
];

struct Walk<'a> {
    root: &'a Map<String, Value>,
    out: &'a mut Vec<Issue>,
}

/// An integer value, accepting 2.0 (JSON Schema's integers include such numbers).
fn as_int(v: &Value) -> Option<i64> {
    match v {
        Value::Number(n) => {
            n.as_i64().or_else(|| n.as_f64().filter(|x| x.fract() == 0.0 && x.abs() < 9.0e15).map(|x| x as i64))
        }
        _ => None,
    }
}

fn in_bounds(x: f64, lo: Bound, hi: Bound) -> bool {
    let lo_ok = match lo {
        Some((b, true)) => x > b,
        Some((b, false)) => x >= b,
        None => true,
    };
    let hi_ok = match hi {
        Some((b, true)) => x < b,
        Some((b, false)) => x <= b,
        None => true,
    };
    lo_ok && hi_ok
}

pub fn pointer_token(s: &str) -> String {
    s.replace('~', "~0").replace('/', "~1")
}

impl Walk<'_> {
    fn push(&mut self, rule: &'static Rule, pointer: &str, message: String) {
        self.out.push(Issue { pointer: Some(pointer.to_string()), ..Issue::new(rule, CHECK, message) });
    }

    fn type_mismatch(&mut self, pointer: &str, v: &Value, want: &str) {
        let shown = short(v);
        self.push(&codes::TYPE_MISMATCH, pointer, format!("Type mismatch. Property value {shown} is not a '{want}'."));
    }

    fn reference(&mut self, pointer: &str, v: &Value, target: &'static str) {
        let Some(i) = as_int(v) else {
            return self.type_mismatch(pointer, v, "integer");
        };
        if i < 0 {
            return self.push(
                &codes::VALUE_NOT_IN_RANGE,
                pointer,
                format!("Value {i} is out of range (an index is at least 0)."),
            );
        }
        let len = self.root.get(target).and_then(Value::as_array).map_or(0, Vec::len);
        if i as usize >= len {
            self.push(
                &codes::UNRESOLVED_REFERENCE,
                pointer,
                format!("Unresolved reference: {i} (the asset has {len} {target})."),
            );
        }
    }

    fn object(&mut self, pointer: &str, v: &Value, fields: &'static [Field], child_of_root: bool) {
        let Some(obj) = v.as_object() else {
            return self.type_mismatch(pointer, v, "object");
        };
        for field in fields {
            if field.required && !obj.contains_key(field.name) {
                self.push(&codes::UNDEFINED_PROPERTY, pointer, format!("Property '{}' must be defined.", field.name));
            }
        }
        for (key, value) in obj {
            let p = format!("{pointer}/{}", pointer_token(key));
            match fields.iter().find(|f| f.name == key) {
                Some(field) => self.value(&p, value, field.kind),
                None => match key.as_str() {
                    "extensions" => self.value(&p, value, Kind::Extensions),
                    "extras" => {}
                    "name" if child_of_root => {
                        if !value.is_string() {
                            self.type_mismatch(&p, value, "string");
                        }
                    }
                    _ => self.push(&codes::UNEXPECTED_PROPERTY, &p, format!("Unexpected property '{key}'.")),
                },
            }
        }
    }

    fn value(&mut self, p: &str, v: &Value, kind: Kind) {
        match kind {
            Kind::Any => {}
            Kind::Bool => {
                if !v.is_boolean() {
                    self.type_mismatch(p, v, "boolean");
                }
            }
            Kind::Str | Kind::Uri => {
                if !v.is_string() {
                    self.type_mismatch(p, v, "string");
                }
            }
            Kind::StrEnum(list) => match v.as_str() {
                None => self.type_mismatch(p, v, "string"),
                Some(s) if !list.contains(&s) => self.push(
                    &codes::VALUE_NOT_IN_LIST,
                    p,
                    format!(
                        "Invalid value '{s}'. Valid values are ({}).",
                        list.iter().map(|x| format!("'{x}'")).collect::<Vec<_>>().join(", ")
                    ),
                ),
                _ => {}
            },
            Kind::Int(min, max) => match as_int(v) {
                None => self.type_mismatch(p, v, "integer"),
                Some(i) if i < min || max.is_some_and(|m| i > m) => {
                    self.push(&codes::VALUE_NOT_IN_RANGE, p, format!("Value {i} is out of range."))
                }
                _ => {}
            },
            Kind::IntEnum(list) => match as_int(v) {
                None => self.type_mismatch(p, v, "integer"),
                Some(i) if !list.contains(&i) => self.push(
                    &codes::VALUE_NOT_IN_LIST,
                    p,
                    format!(
                        "Invalid value {i}. Valid values are ({}).",
                        list.iter().map(i64::to_string).collect::<Vec<_>>().join(", ")
                    ),
                ),
                _ => {}
            },
            Kind::Num(lo, hi) => match v.as_f64() {
                None => self.type_mismatch(p, v, "number"),
                Some(x) if !in_bounds(x, lo, hi) => {
                    self.push(&codes::VALUE_NOT_IN_RANGE, p, format!("Value {x} is out of range."))
                }
                _ => {}
            },
            Kind::Id(target) => self.reference(p, v, target),
            Kind::Ids(target) => {
                let Some(items) = self.array(p, v) else {
                    return;
                };
                let mut seen = std::collections::HashSet::new();
                for (i, item) in items.iter().enumerate() {
                    let ip = format!("{p}/{i}");
                    if as_int(item).is_none() {
                        self.push(
                            &codes::ARRAY_TYPE_MISMATCH,
                            &ip,
                            format!("Type mismatch. Array element {} is not a 'integer'.", short(item)),
                        );
                        continue;
                    }
                    if !seen.insert(as_int(item)) {
                        self.push(&codes::DUPLICATE_ELEMENTS, &ip, "Duplicate element.".into());
                    }
                    self.reference(&ip, item, target);
                }
            }
            Kind::Nums(lengths, lo, hi) => {
                let Some(items) = self.array(p, v) else {
                    return;
                };
                if !lengths.is_empty() && !lengths.contains(&items.len()) {
                    self.push(
                        &codes::ARRAY_LENGTH_NOT_IN_LIST,
                        p,
                        format!(
                            "Invalid array length {}. Valid lengths are: ({}).",
                            items.len(),
                            lengths.iter().map(usize::to_string).collect::<Vec<_>>().join(", ")
                        ),
                    );
                }
                for (i, item) in items.iter().enumerate() {
                    match item.as_f64() {
                        None => self.push(
                            &codes::ARRAY_TYPE_MISMATCH,
                            &format!("{p}/{i}"),
                            format!("Type mismatch. Array element {} is not a 'number'.", short(item)),
                        ),
                        Some(x) if !in_bounds(x, lo, hi) => {
                            self.push(&codes::VALUE_NOT_IN_RANGE, &format!("{p}/{i}"), format!("Value {x} is out of range."))
                        }
                        _ => {}
                    }
                }
            }
            Kind::Strs => {
                let Some(items) = self.array(p, v) else {
                    return;
                };
                let mut seen = std::collections::HashSet::new();
                for (i, item) in items.iter().enumerate() {
                    match item.as_str() {
                        None => self.push(
                            &codes::ARRAY_TYPE_MISMATCH,
                            &format!("{p}/{i}"),
                            format!("Type mismatch. Array element {} is not a 'string'.", short(item)),
                        ),
                        Some(s) if !seen.insert(s) => {
                            self.push(&codes::DUPLICATE_ELEMENTS, &format!("{p}/{i}"), "Duplicate element.".into())
                        }
                        _ => {}
                    }
                }
            }
            Kind::Obj(fields) => self.object(p, v, fields, false),
            Kind::Objs(fields) => {
                let Some(items) = self.array(p, v) else {
                    return;
                };
                for (i, item) in items.iter().enumerate() {
                    self.object(&format!("{p}/{i}"), item, fields, false);
                }
            }
            Kind::Attributes => {
                let Some(obj) = v.as_object() else {
                    return self.type_mismatch(p, v, "object");
                };
                if obj.is_empty() {
                    self.push(&codes::EMPTY_ENTITY, p, "Entity cannot be empty.".into());
                }
                for (k, item) in obj {
                    self.reference(&format!("{p}/{}", pointer_token(k)), item, "accessors");
                }
            }
            Kind::Targets => {
                let Some(items) = self.array(p, v) else {
                    return;
                };
                for (i, item) in items.iter().enumerate() {
                    self.value(&format!("{p}/{i}"), item, Kind::Attributes);
                }
            }
            Kind::Extensions => {
                let Some(obj) = v.as_object() else {
                    return self.type_mismatch(p, v, "object");
                };
                for (k, item) in obj {
                    if !item.is_object() {
                        self.type_mismatch(&format!("{p}/{}", pointer_token(k)), item, "object");
                    }
                }
            }
        }
    }

    /// The elements of a non-empty array, or None after reporting why not.
    fn array<'v>(&mut self, p: &str, v: &'v Value) -> Option<&'v Vec<Value>> {
        match v.as_array() {
            None => {
                self.type_mismatch(p, v, "array");
                None
            }
            Some(a) if a.is_empty() => {
                self.push(&codes::EMPTY_ENTITY, p, "Entity cannot be empty.".into());
                None
            }
            Some(a) => Some(a),
        }
    }
}

/// A value for a message: short, whatever it is.
fn short(v: &Value) -> String {
    let s = v.to_string();
    if s.len() > 40 {
        let mut end = 40;
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        format!("'{}...'", &s[..end])
    } else {
        format!("'{s}'")
    }
}

/// Checks the whole document against the schema table.
pub fn check(root: &Map<String, Value>, out: &mut Vec<Issue>) {
    let mut w = Walk { root, out };
    if !root.contains_key("asset") {
        w.push(&codes::UNDEFINED_PROPERTY, "", "Property 'asset' must be defined.".into());
    }
    // The schema's dependencies: properties that need another one.
    if root.contains_key("extensionsRequired") && !root.contains_key("extensionsUsed") {
        w.push(
            &codes::UNSATISFIED_DEPENDENCY,
            "/extensionsRequired",
            "Dependency failed. 'extensionsUsed' must be defined.".into(),
        );
    }
    for (i, a) in root.get("accessors").and_then(Value::as_array).into_iter().flatten().enumerate() {
        if a.get("byteOffset").is_some() && a.get("bufferView").is_none() {
            w.push(
                &codes::UNSATISFIED_DEPENDENCY,
                &format!("/accessors/{i}/byteOffset"),
                "Dependency failed. 'bufferView' must be defined.".into(),
            );
        }
    }
    for (key, value) in root {
        let p = format!("/{}", pointer_token(key));
        if let Some((_, fields)) = ROOT_ARRAYS.iter().find(|(name, _)| name == key) {
            let Some(items) = w.array(&p, value) else {
                continue;
            };
            for (i, item) in items.iter().enumerate() {
                w.object(&format!("{p}/{i}"), item, fields, true);
            }
            continue;
        }
        match key.as_str() {
            "asset" => w.object(&p, value, ASSET, false),
            "extensionsUsed" | "extensionsRequired" => w.value(&p, value, Kind::Strs),
            "scene" => w.value(&p, value, Kind::Id("scenes")),
            "extensions" => w.value(&p, value, Kind::Extensions),
            "extras" => w.value(&p, value, Kind::Any),
            _ => w.push(&codes::UNEXPECTED_PROPERTY, &p, format!("Unexpected property '{key}'.")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn found(doc: Value) -> Vec<(String, String)> {
        let mut out = Vec::new();
        check(doc.as_object().unwrap(), &mut out);
        out.into_iter().map(|i| (i.rule.code.to_string(), i.pointer.unwrap())).collect()
    }

    #[test]
    fn a_minimal_asset_passes() {
        assert_eq!(found(serde_json::json!({"asset": {"version": "2.0"}})), []);
    }

    #[test]
    fn types_required_enums_ranges_and_references() {
        let doc = serde_json::json!({
            "asset": {"version": 2},
            "accessors": [{"componentType": 5124, "count": 0, "type": "VEC5", "bufferView": 3}],
            "nodes": [{"children": [0, 0], "rotation": [0, 0, 0], "mesh": -1}],
            "buffers": [],
            "scene": 0,
            "surprise": true
        });
        let got = found(doc);
        let want = [
            ("TYPE_MISMATCH", "/asset/version"),
            ("UNRESOLVED_REFERENCE", "/accessors/0/bufferView"),
            ("VALUE_NOT_IN_LIST", "/accessors/0/componentType"),
            ("VALUE_NOT_IN_RANGE", "/accessors/0/count"),
            ("VALUE_NOT_IN_LIST", "/accessors/0/type"),
            ("EMPTY_ENTITY", "/buffers"),
            ("DUPLICATE_ELEMENTS", "/nodes/0/children/1"),
            ("VALUE_NOT_IN_RANGE", "/nodes/0/mesh"),
            ("ARRAY_LENGTH_NOT_IN_LIST", "/nodes/0/rotation"),
            ("UNRESOLVED_REFERENCE", "/scene"),
            ("UNEXPECTED_PROPERTY", "/surprise"),
        ];
        for (code, pointer) in want {
            assert!(got.contains(&(code.to_string(), pointer.to_string())), "{code} at {pointer} missing from {got:?}");
        }
        assert_eq!(got.len(), want.len(), "{got:?}");
    }
}
