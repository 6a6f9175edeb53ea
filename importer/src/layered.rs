//! Layers written in the model itself: the vendor glTF extension `LACQUER_materials_layered`
//! and the native material document share the parsing (serde of the model's types, with
//! the JSON pointer of whatever serde refused) and the checks (texture indices checked,
//! and for glTF remapped onto scene textures by the parameter's colour-space role; the
//! ranges are the sanitize step's, as for every importer).

use gltf::Document;
use lacquer_schema::{
    Absorption, AlphaMode, Anisotropy, Channels, ColorSpace, Layer, Macro, Material, MaterialDocument, Medium, Param, Sampler,
    Sheen, Specular, Surface, TextureBinding, TextureInfo, TextureStats, ThinFilm, UvTransform,
};
use serde_json::Value;

use lacquer_schema::ranges::{Field, LAYER_PARAMETERS, MATERIAL_PARAMETERS, THIN_FILM_PARAMETERS};

use crate::{Ctx, ImportError};

/// The vendor extension's name, as it appears in `extensions` and `extensionsUsed`.
pub const LAYERED_EXTENSION: &str = "LACQUER_materials_layered";

/// The extension object's version this importer reads.
pub const LAYERED_EXTENSION_VERSION: u32 = 1;

// ---------------------------------------------------------------------------------------
// Where serde failed: a small table of the model's shapes, walked only after serde refused
// a value, to find the deepest member serde refuses (and its message).

type Check = fn(&Value) -> Result<(), String>;

macro_rules! check {
    ($t:ty) => {
        (|v: &Value| serde_json::from_value::<$t>(v.clone()).map(|_| ()).map_err(|e| e.to_string())) as Check
    };
}

#[derive(Clone, Copy)]
pub(crate) enum Kind {
    Document,
    Materials,
    Material,
    Layers,
    Layer,
    Surface,
    Anisotropy,
    Macro,
    Medium,
    Specular,
    Sheen,
    Absorption,
    ThinFilm,
    ParamF32,
    ParamRgb,
    BindingF32,
    BindingRgb,
    UvTransform,
    Textures,
    TextureInfo,
    Leaf(Check),
}

enum Shape {
    Struct(Vec<(&'static str, Kind)>),
    Array(Kind),
    /// A `Param<T>`: an object is a texture binding, anything else must be a T.
    Param(Kind, Check),
    Leaf,
}

impl Kind {
    fn check(self) -> Check {
        match self {
            Kind::Document => check!(MaterialDocument),
            Kind::Materials => check!(Vec<Material>),
            Kind::Material => check!(Material),
            Kind::Layers => check!(Vec<Layer>),
            Kind::Layer => check!(Layer),
            Kind::Surface => check!(Surface),
            Kind::Anisotropy => check!(Anisotropy),
            Kind::Macro => check!(Macro),
            Kind::Medium => check!(Medium),
            Kind::Specular => check!(Specular),
            Kind::Sheen => check!(Sheen),
            Kind::Absorption => check!(Absorption),
            Kind::ThinFilm => check!(Option<ThinFilm>),
            Kind::ParamF32 => check!(Param<f32>),
            Kind::ParamRgb => check!(Param<[f32; 3]>),
            Kind::BindingF32 => check!(Option<TextureBinding<f32>>),
            Kind::BindingRgb => check!(TextureBinding<[f32; 3]>),
            Kind::UvTransform => check!(Option<UvTransform>),
            Kind::Textures => check!(Vec<TextureInfo>),
            Kind::TextureInfo => check!(TextureInfo),
            Kind::Leaf(c) => c,
        }
    }

    fn shape(self) -> Shape {
        use Kind::*;
        let f32_ = Leaf(check!(f32));
        let binding = |factor: Check| {
            vec![
                ("texture", Leaf(check!(usize))),
                ("channels", Leaf(check!(Channels))),
                ("factor", Leaf(factor)),
                ("uv_set", Leaf(check!(u32))),
                ("uv_transform", UvTransform),
            ]
        };
        match self {
            Document => Shape::Struct(vec![
                ("version", Leaf(check!(u32))),
                ("source", Leaf(check!(Option<String>))),
                ("materials", Materials),
                ("textures", Textures),
            ]),
            Materials => Shape::Array(Material),
            Material => Shape::Struct(vec![
                ("name", Leaf(check!(String))),
                ("layers", Layers),
                ("alpha", Leaf(check!(AlphaMode))),
                ("double_sided", Leaf(check!(bool))),
                ("emission", ParamRgb),
                ("occlusion", BindingF32),
            ]),
            Layers => Shape::Array(Layer),
            Layer => Shape::Struct(vec![
                ("name", Leaf(check!(String))),
                ("surface", Surface),
                ("macro", Macro),
                ("medium", Medium),
                ("thin_film", ThinFilm),
            ]),
            Surface => Shape::Struct(vec![("normal", BindingF32), ("roughness", ParamF32), ("anisotropy", Anisotropy)]),
            Anisotropy => Shape::Struct(vec![("strength", ParamF32), ("rotation", f32_), ("direction", BindingF32)]),
            Macro => Shape::Struct(vec![("density", ParamF32), ("thickness", ParamF32)]),
            Medium => Shape::Struct(vec![
                ("albedo", ParamRgb),
                ("metalness", ParamF32),
                ("specular", Specular),
                ("sheen", Sheen),
                ("transmittance", ParamF32),
                ("absorption", Absorption),
                ("scattering", ParamF32),
                ("dispersion", f32_),
                ("diffuse_transmission", ParamF32),
                ("diffuse_transmission_color", ParamRgb),
            ]),
            Specular => Shape::Struct(vec![("ior", f32_), ("color", ParamRgb), ("strength", ParamF32)]),
            Sheen => Shape::Struct(vec![("color", ParamRgb), ("roughness", ParamF32)]),
            Absorption => Shape::Struct(vec![("color", Leaf(check!([f32; 3]))), ("distance", Leaf(check!(Option<f32>)))]),
            ThinFilm => Shape::Struct(vec![
                ("intensity", ParamF32),
                ("ior", f32_),
                ("thickness_min", f32_),
                ("thickness_max", f32_),
                ("thickness", BindingF32),
            ]),
            ParamF32 => Shape::Param(BindingF32, check!(f32)),
            ParamRgb => Shape::Param(BindingRgb, check!([f32; 3])),
            BindingF32 => Shape::Struct(binding(check!(f32))),
            BindingRgb => Shape::Struct(binding(check!([f32; 3]))),
            UvTransform => {
                Shape::Struct(vec![("offset", Leaf(check!([f32; 2]))), ("rotation", f32_), ("scale", Leaf(check!([f32; 2])))])
            }
            Textures => Shape::Array(TextureInfo),
            TextureInfo => Shape::Struct(vec![
                ("name", Leaf(check!(String))),
                ("source", Leaf(check!(String))),
                ("width", Leaf(check!(u32))),
                ("height", Leaf(check!(u32))),
                ("color_space", Leaf(check!(ColorSpace))),
                ("sampler", Leaf(check!(Sampler))),
                ("stats", Leaf(check!(Option<TextureStats>))),
            ]),
            Leaf(_) => Shape::Leaf,
        }
    }
}

/// A JSON pointer segment (RFC 6901 escaping).
pub(crate) fn segment(key: &str) -> String {
    key.replace('~', "~0").replace('/', "~1")
}

/// The deepest place under `ptr` that serde refuses when reading `v` as `kind`, with
/// serde's message; None when serde accepts it.
pub(crate) fn locate(kind: Kind, v: &Value, ptr: &str) -> Option<(String, String)> {
    let err = kind.check()(v).err()?;
    match kind.shape() {
        Shape::Struct(fields) => {
            if let Some(obj) = v.as_object() {
                for (k, val) in obj {
                    let p = format!("{ptr}/{}", segment(k));
                    match fields.iter().find(|(name, _)| name == k) {
                        None => {
                            // The object with only this key: serde names an unknown field (and
                            // the known ones) before it looks for missing ones. A field the
                            // model has but this table lacks passes when its value is good.
                            let mut alone = serde_json::Map::new();
                            alone.insert(k.clone(), val.clone());
                            if let Err(msg) = kind.check()(&Value::Object(alone)) {
                                if !msg.starts_with("missing field") {
                                    return Some((p, msg));
                                }
                            }
                        }
                        Some((_, child)) => {
                            if let Some(found) = locate(*child, val, &p) {
                                return Some(found);
                            }
                        }
                    }
                }
            }
            Some((ptr.to_string(), err))
        }
        Shape::Array(elem) => {
            if let Some(a) = v.as_array() {
                for (i, x) in a.iter().enumerate() {
                    if let Some(found) = locate(elem, x, &format!("{ptr}/{i}")) {
                        return Some(found);
                    }
                }
            }
            Some((ptr.to_string(), err))
        }
        Shape::Param(binding, constant) => {
            if v.is_object() {
                Some(locate(binding, v, ptr).unwrap_or((ptr.to_string(), err)))
            } else {
                Some((ptr.to_string(), constant(v).err().unwrap_or(err)))
            }
        }
        Shape::Leaf => Some((ptr.to_string(), err)),
    }
}

/// "pointer: message" (the pointer left out for the document itself).
pub(crate) fn at(ptr: &str, msg: &str) -> String {
    if ptr.is_empty() {
        msg.to_string()
    } else {
        format!("{ptr}: {msg}")
    }
}

fn json_type(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

// ---------------------------------------------------------------------------------------
// The checks.

/// How texture indices of bindings are read.
pub(crate) enum Textures {
    /// Indices into the glTF file's `textures` (`count` of them), remapped onto scene
    /// textures in the colour space of the parameter's role.
    Gltf { count: usize },
    /// Indices into the document's own `textures` (`count` of them), kept as written.
    Native { count: usize },
}

/// Walks layers (and a native material's own parameters) by the model's parameter
/// tables: texture indices are checked (an error naming the pointer) and, for glTF,
/// remapped; each binding reads channels its parameter can take. Values are left as read:
/// the sanitize step checks them.
pub(crate) struct Checker<'c, 'a> {
    pub ctx: &'c mut Ctx<'a>,
    pub textures: Textures,
    /// Wraps a problem ("pointer: message") into the error of the input's kind.
    pub error: fn(&Ctx, String) -> ImportError,
}

impl Checker<'_, '_> {
    /// The texture index (checked, and remapped for glTF).
    fn texture<T>(&mut self, b: &mut TextureBinding<T>, cs: ColorSpace, ptr: &str) -> Result<(), ImportError> {
        let count = match self.textures {
            Textures::Gltf { count } | Textures::Native { count } => count,
        };
        if b.texture >= count {
            let problem = format!("{ptr}/texture: texture {} does not exist (the file has {count})", b.texture);
            return Err((self.error)(self.ctx, problem));
        }
        if let Textures::Gltf { .. } = self.textures {
            b.texture = self.ctx.texture_slot(b.texture, cs);
        }
        Ok(())
    }

    fn field<T>(&mut self, x: &mut T, f: &Field<T>, ptr: &str) -> Result<(), ImportError> {
        match f {
            Field::Scalar(_, get) => {
                if let Param::Texture(b) = get(x) {
                    if matches!(b.channels, Channels::Rg | Channels::Rgb) {
                        let problem = format!("{ptr}/channels: the parameter is one value; read one channel (r, g, b or a)");
                        return Err((self.error)(self.ctx, problem));
                    }
                    self.texture(b, ColorSpace::Linear, ptr)?;
                }
            }
            Field::Color(_, get) => {
                if let Param::Texture(b) = get(x) {
                    if b.channels == Channels::Rg {
                        let problem = format!("{ptr}/channels: the parameter is a colour; read rgb or one channel");
                        return Err((self.error)(self.ctx, problem));
                    }
                    self.texture(b, ColorSpace::Srgb, ptr)?;
                }
            }
            Field::Binding(_, get) => {
                if let Some(b) = get(x) {
                    self.texture(b, ColorSpace::Linear, ptr)?;
                }
            }
            Field::Number(..) | Field::Rgb(..) | Field::Ior(..) | Field::Distance(_) => {}
        }
        Ok(())
    }

    /// Every binding of one layer; `ptr` is the layer's pointer.
    pub fn layer(&mut self, layer: &mut Layer, ptr: &str) -> Result<(), ImportError> {
        for p in LAYER_PARAMETERS {
            self.field(layer, &p.field, &format!("{ptr}/{}", p.path))?;
        }
        if let Some(film) = &mut layer.thin_film {
            for p in THIN_FILM_PARAMETERS {
                self.field(film, &p.field, &format!("{ptr}/thin_film/{}", p.path))?;
            }
        }
        Ok(())
    }

    /// A native material's own bindings (emission, occlusion).
    pub fn material(&mut self, m: &mut Material, ptr: &str) -> Result<(), ImportError> {
        for p in MATERIAL_PARAMETERS {
            self.field(m, &p.field, &format!("{ptr}/{}", p.path))?;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------
// The glTF extension.

/// `LACQUER_materials_layered` of material `ptr` ("/materials/N"): its layers, checked,
/// their textures remapped onto scene textures.
pub(crate) fn map_extension(
    ctx: &mut Ctx,
    doc: &Document,
    material_ptr: &str,
    ext: &Value,
) -> Result<Vec<Layer>, ImportError> {
    let ptr = format!("{material_ptr}/extensions/{LAYERED_EXTENSION}");
    let Some(obj) = ext.as_object() else {
        return Err(ctx.invalid(format!("{ptr}: invalid type: {}, expected an object", json_type(ext))));
    };
    for k in obj.keys() {
        if !["version", "layers", "extensions", "extras"].contains(&k.as_str()) {
            return Err(ctx.invalid(format!("{ptr}/{}: unknown field `{k}`, expected `version` or `layers`", segment(k))));
        }
    }
    let version = match obj.get("version") {
        None => return Err(ctx.invalid(format!("{ptr}: missing field `version`"))),
        Some(v) => serde_json::from_value::<u32>(v.clone()).map_err(|e| ctx.invalid(format!("{ptr}/version: {e}")))?,
    };
    if version != LAYERED_EXTENSION_VERSION {
        return Err(ctx.invalid(format!(
            "{ptr}/version: unknown version {version} (this importer reads version {LAYERED_EXTENSION_VERSION})"
        )));
    }
    let layers_ptr = format!("{ptr}/layers");
    let raw = match obj.get("layers") {
        None => return Err(ctx.invalid(format!("{ptr}: missing field `layers`"))),
        Some(Value::Array(a)) => a,
        Some(v) => {
            let msg = Kind::Layers.check()(v).err().unwrap_or_default();
            return Err(ctx.invalid(format!("{layers_ptr}: {msg}")));
        }
    };
    if raw.is_empty() {
        return Err(
            ctx.invalid(format!("{layers_ptr}: zero layers; a material needs at least one (the last is the substrate)"))
        );
    }
    let mut layers = Vec::with_capacity(raw.len());
    for (i, v) in raw.iter().enumerate() {
        let p = format!("{layers_ptr}/{i}");
        match serde_json::from_value::<Layer>(v.clone()) {
            Ok(l) => layers.push(l),
            Err(e) => {
                let (where_, msg) = locate(Kind::Layer, v, &p).unwrap_or((p, e.to_string()));
                return Err(ctx.invalid(at(&where_, &msg)));
            }
        }
    }
    let mut checker =
        Checker { ctx, textures: Textures::Gltf { count: doc.textures().len() }, error: |ctx, problem| ctx.invalid(problem) };
    for (i, layer) in layers.iter_mut().enumerate() {
        checker.layer(layer, &format!("{layers_ptr}/{i}"))?;
    }
    Ok(layers)
}
