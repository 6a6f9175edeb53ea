//! USD shading networks (as the bridge describes them) onto the layered model:
//! UsdPreviewSurface with UsdUVTexture / UsdTransform2d / UsdPrimvarReader_float2,
//! OpenPBR Surface and Standard Surface read as plain prims of the mtlx render context
//! (with ND_image_* textures), and the project's own `lacquer_layered` shader
//! (schemas/usd/). The table is docs/usd-mapping.md.

use std::collections::HashMap;
use std::path::Path;

use lacquer_schema::{
    AlphaMode, Channels, ColorSpace, Layer, Macro, Material, Medium, Param, Sampler, Severity, Specular, Surface,
    TextureBinding, TextureInfo, ThinFilm, TransmissionPath, UvTransform, Wrap,
};
use serde_json::Value;

use lacquer_schema::ranges::{check_number, check_rgb, Color, Range, Scalar};
use lacquer_schema::Origins;

use crate::materials::Who;
use crate::{Ctx, ImportError};

/// A texture in use: what the scene's texture list will hold.
pub(crate) struct TexSlot {
    pub info: TextureInfo,
    pub pixels: lacquer_schema::Texels,
}

/// Everything material mapping needs besides the shader description.
pub(crate) struct Shading<'b> {
    /// (resolved path, colour space, sampler) -> index in `slots`.
    pub slot_of: HashMap<(String, ColorSpace, Sampler), usize>,
    pub slots: Vec<TexSlot>,
    /// Decoded images by resolved path (None: could not be read).
    pub decoded: HashMap<String, Option<crate::textures::Image>>,
    /// Bytes of files inside packages (.usdz), sent by the bridge.
    pub package_files: HashMap<String, &'b [u8]>,
    /// Lengths in the stage's units times this are metres.
    pub meters_per_unit: f32,
    /// Texture coordinate primvar name -> UV set (st is 0).
    pub uv_sets: HashMap<String, u32>,
    /// The material being mapped, and the materials whose substrate albedo is the mesh's
    /// `displayColor` (a UsdPrimvarReader in the network): each mesh gets a copy with its colour.
    pub current: usize,
    pub display_color: std::collections::HashSet<usize>,
    /// The first texture refused, by the file-access policy or a resource limit: the import
    /// fails with it, as glTF's does (exit 3).
    pub refused: Option<ImportError>,
}

/// Why a texture is refused (not merely unreadable, which is a warning and the fallback).
#[derive(Debug)]
pub(crate) enum TexRefusal {
    /// The file-access policy: outside every allowed root, not a regular file, too many bytes.
    Access(crate::access::Refusal),
    /// A resource limit on the decoded image: its header's size, the asset's texture memory.
    Limit(lacquer_schema::limits::OverLimit),
}

impl std::fmt::Display for TexRefusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TexRefusal::Access(r) => r.fmt(f),
            TexRefusal::Limit(o) => o.fmt(f),
        }
    }
}

fn f32v(v: &Value) -> Option<f32> {
    match v {
        Value::Number(n) => n.as_f64().map(|x| x as f32),
        Value::Bool(b) => Some(*b as u8 as f32),
        Value::Array(a) if a.len() == 1 => f32v(&a[0]),
        _ => None,
    }
    .filter(|x| x.is_finite())
}

fn vec_n<const N: usize>(v: &Value) -> Option<[f32; N]> {
    let a = v.as_array()?;
    if a.len() < N {
        return None;
    }
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(a) {
        *o = f32v(x)?;
    }
    Some(out)
}

/// A shader's input: its value and what it connects to.
#[derive(Clone, Copy)]
pub(crate) struct Input<'a>(pub Option<&'a Value>);

impl<'a> Input<'a> {
    fn value(&self) -> Option<&'a Value> {
        self.0?.get("value")
    }
    fn connect(&self) -> Option<(&'a str, &'a Value)> {
        let c = self.0?.get("connect")?;
        Some((c.get("output")?.as_str()?, c.get("shader")?))
    }
    fn scalar(&self) -> Option<f32> {
        self.value().and_then(f32v)
    }
    fn color(&self) -> Option<[f32; 3]> {
        let v = self.value()?;
        vec_n::<3>(v).or_else(|| f32v(v).map(|x| [x; 3]))
    }
    fn token(&self) -> Option<&'a str> {
        self.value()?.as_str()
    }
    /// The attribute's `colorSpace` metadata, when authored.
    fn colorspace(&self) -> Option<&'a str> {
        self.0?.get("colorspace")?.as_str()
    }
}

/// A colour space named in a file's name, as OCIO's `ColorSpaceNamePathSearch` file rule
/// finds one: the rightmost dot-separated part of the name that is a colour space
/// (`wall_back.ACEScg.exr` is ACEScg).
fn colorspace_in_name(path: &str) -> Option<ColorSpace> {
    let name = path.trim_end_matches(']').rsplit(['/', '\\', '[']).next().unwrap_or(path);
    let stem = name.rsplit_once('.').map_or(name, |(s, _)| s);
    // Not the first part: `raw.png` is a file called raw.
    let (_, tags) = stem.split_once('.')?;
    tags.rsplit('.').find_map(ColorSpace::from_name)
}

pub(crate) fn input<'a>(shader: &'a Value, name: &str) -> Input<'a> {
    Input(shader.get("inputs").and_then(|i| i.get(name)))
}

fn shader_id(shader: &Value) -> &str {
    shader.get("id").and_then(Value::as_str).unwrap_or("")
}

/// The shader's prim path; for one translated from a MaterialX document, also the
/// document and node it came from (so that every message names them).
fn shader_path(shader: &Value) -> String {
    let path = shader.get("path").and_then(Value::as_str).unwrap_or("");
    match shader.get("mtlx").and_then(Value::as_str) {
        Some(origin) => format!("{path} ({origin})"),
        None => path.to_string(),
    }
}

/// What a texture read resolved to.
enum Tex {
    Bound {
        texture: usize,
        channels: Channels,
        scale: [f32; 4],
        bias: [f32; 4],
        uv_set: u32,
        uv: Option<UvTransform>,
    },
    /// The file is missing or unreadable: the fallback (already per channel) applies.
    Fallback([f32; 4]),
}

/// The role of a parameter: colour inputs read `auto` textures as sRGB.
#[derive(Clone, Copy, PartialEq)]
enum Role {
    Color,
    Data,
}

pub(crate) struct Mapper<'c, 'a, 'b> {
    pub ctx: &'c mut Ctx<'a>,
    pub sh: &'c mut Shading<'b>,
}

fn channels_of(output: &str) -> Option<Channels> {
    Some(match output {
        "r" => Channels::R,
        "g" => Channels::G,
        "b" => Channels::B,
        "a" => Channels::A,
        "rg" => Channels::Rg,
        "rgb" | "out" | "result" => Channels::Rgb,
        _ => return None,
    })
}

fn wrap_of(token: Option<&str>) -> (Wrap, bool) {
    match token.unwrap_or("useMetadata") {
        "repeat" | "periodic" | "useMetadata" => (Wrap::Repeat, true),
        "mirror" => (Wrap::MirroredRepeat, true),
        "clamp" => (Wrap::ClampToEdge, true),
        _ => (Wrap::ClampToEdge, false), // "black" / "constant": no such sampler mode
    }
}

impl Mapper<'_, '_, '_> {
    fn warn(&mut self, code: &str, location: impl Into<String>, message: impl Into<String>) {
        self.ctx.warn(code, location, message);
    }

    fn info(&mut self, code: &str, location: impl Into<String>, message: impl Into<String>) {
        self.ctx.diag(Severity::Info, code, location, message);
    }

    /// The UV set and transform an `st` / `texcoord` input gives.
    fn uv_source(&mut self, st: Input, loc: &str) -> (u32, Option<UvTransform>) {
        let Some((_, src)) = st.connect() else { return (0, None) };
        match shader_id(src) {
            "UsdPrimvarReader_float2" | "ND_texcoord_vector2" | "ND_geompropvalue_vector2" => (self.uv_set_of(src), None),
            "UsdTransform2d" => {
                let (set, _) = self.uv_source(input(src, "in"), loc);
                let deg = input(src, "rotation").scalar().unwrap_or(0.0);
                let s = input(src, "scale").value().and_then(vec_n::<2>).unwrap_or([1.0, 1.0]);
                let t = input(src, "translation").value().and_then(vec_n::<2>).unwrap_or([0.0, 0.0]);
                // USD: st' = R(theta) S st + t, v up. In glTF's uv (v' = 1 - v) that is
                // uv' = R(-theta) S uv + o with o = (tx - sy sin, 1 - ty - sy cos), and
                // R(-theta) of maths is KHR_texture_transform's rotation theta.
                let th = deg.to_radians();
                let offset = [t[0] - s[1] * th.sin(), 1.0 - t[1] - s[1] * th.cos()];
                (set, Some(UvTransform { offset, rotation: th, scale: s }))
            }
            other => {
                self.warn(
                    "uv-source-unsupported",
                    shader_path(src),
                    format!("{loc}: texture coordinates from a {other:?} shader are not supported; UV set 0 is used"),
                );
                (0, None)
            }
        }
    }

    fn uv_set_of(&mut self, reader: &Value) -> u32 {
        let name = input(reader, "varname").token().or_else(|| input(reader, "geomprop").token());
        let index = input(reader, "index").scalar();
        match (name, index) {
            // The first primvar name read is UV set 0, a second one set 1 (the meshes order
            // their texture coordinates by the same map).
            (Some(n), _) => match self.sh.uv_sets.get(n) {
                Some(&s) => s,
                None => {
                    // st is set 0 and st1 set 1 by name; any other name takes 0 while no
                    // name has it, then 1.
                    let s = match n {
                        "st" => 0,
                        "st1" => 1,
                        _ => self.sh.uv_sets.values().any(|&v| v == 0) as u32,
                    };
                    if self.sh.uv_sets.len() >= 2 {
                        self.warn(
                            "uv-set-extra",
                            n,
                            format!("texture coordinates {n:?}: only two sets are supported; set 1 is used"),
                        );
                    }
                    self.sh.uv_sets.insert(n.to_string(), s);
                    s
                }
            },
            (None, Some(i)) => (i as u32).min(1),
            (None, None) => 0,
        }
    }

    /// A texture node (UsdUVTexture, ND_image_*, ND_tiledimage_*) read through `output`.
    fn texture(&mut self, output: &str, node: &Value, role: Role, loc: &str) -> Option<Tex> {
        let id = shader_id(node);
        let path = shader_path(node);
        let mtlx = id.starts_with("ND_image_") || id.starts_with("ND_tiledimage_");
        if id != "UsdUVTexture" && !mtlx {
            return None;
        }
        let channels = if mtlx {
            let ty = id.trim_start_matches("ND_image_").trim_start_matches("ND_tiledimage_");
            match ty {
                "float" => Channels::R,
                "vector2" => Channels::Rg,
                _ => Channels::Rgb,
            }
        } else {
            match channels_of(output) {
                Some(c) => c,
                None => {
                    self.warn(
                        "texture-output-unknown",
                        &path,
                        format!("{loc}: output {output:?} of UsdUVTexture is not r, g, b, a or rgb; rgb is read"),
                    );
                    Channels::Rgb
                }
            }
        };
        let (scale, bias, fallback) = if mtlx {
            let d = input(node, "default");
            let f = d
                .value()
                .and_then(vec_n::<4>)
                .or_else(|| d.color().map(|c| [c[0], c[1], c[2], 1.0]))
                .unwrap_or([0.0, 0.0, 0.0, 1.0]);
            ([1.0; 4], [0.0; 4], f)
        } else {
            let four = |name: &str, d: [f32; 4]| input(node, name).value().and_then(vec_n::<4>).unwrap_or(d);
            (four("scale", [1.0; 4]), four("bias", [0.0; 4]), four("fallback", [0.0, 0.0, 0.0, 1.0]))
        };
        let (ws, wt) = if mtlx { ("uaddressmode", "vaddressmode") } else { ("wrapS", "wrapT") };
        let (wrap_s, ok_s) = wrap_of(input(node, ws).token());
        let (wrap_t, ok_t) = wrap_of(input(node, wt).token());
        if !ok_s || !ok_t {
            self.warn(
                "texture-wrap-approximated",
                &path,
                format!("{loc}: wrap mode black/constant has no sampler equivalent; clamp is used"),
            );
        }
        let (uv_set, mut uv) = self.uv_source(input(node, if mtlx { "texcoord" } else { "st" }), loc);
        if mtlx && id.starts_with("ND_tiledimage_") {
            let tiling = input(node, "uvtiling").value().and_then(vec_n::<2>).unwrap_or([1.0, 1.0]);
            let t = uv.get_or_insert_with(UvTransform::default);
            t.scale = [t.scale[0] * tiling[0], t.scale[1] * tiling[1]];
        }
        let file = input(node, "file").value();
        let resolved = file.and_then(|f| f.get("resolved")).and_then(Value::as_str).unwrap_or("");
        let authored = file.and_then(|f| f.get("asset")).and_then(Value::as_str).unwrap_or("");
        let ch = channels.first();
        let fallback_value = [fallback[ch], fallback[(ch + 1).min(3)], fallback[(ch + 2).min(3)], fallback[3]];
        if resolved.is_empty() {
            self.warn(
                "texture-missing",
                &path,
                if authored.is_empty() {
                    format!("{loc}: the texture has no file; its fallback {fallback:?} is used")
                } else {
                    format!("{loc}: texture file @{authored}@ does not resolve; its fallback {fallback:?} is used")
                },
            );
            return Some(Tex::Fallback(fallback_value));
        }
        // The file attribute's colorSpace metadata, else the node's own input.
        let file_input = input(node, "file");
        let cs_token = file_input
            .colorspace()
            .or_else(|| input(node, if mtlx { "colorspace" } else { "sourceColorSpace" }).token())
            .unwrap_or("auto");
        let lower = resolved.to_ascii_lowercase();
        let float_image =
            lower.ends_with(".exr") || lower.ends_with(".hdr") || lower.ends_with(".exr]") || lower.ends_with(".hdr]");
        // A named space (MaterialX's standard names, USD's raw / sRGB); `auto` (or none, or
        // one Lacquer does not know: a warning): float images linear, 8-bit colour sRGB.
        let named = match cs_token {
            "auto" | "" => None,
            t => ColorSpace::from_name(t).or_else(|| {
                self.warn(
                    "colorspace-unknown",
                    &path,
                    format!("{loc}: colour space {t:?} is not one Lacquer knows; read as auto (float images linear, 8-bit colour sRGB)"),
                );
                None
            }),
        };
        let color_space = match named.or_else(|| colorspace_in_name(resolved)) {
            Some(cs) => cs,
            None if float_image => ColorSpace::Linear,
            None if role == Role::Color => ColorSpace::Srgb,
            None => ColorSpace::Linear,
        };
        let sampler = Sampler { wrap_s, wrap_t, ..Default::default() };
        match self.slot(resolved, color_space, sampler, &path) {
            Ok(Some(texture)) => Some(Tex::Bound { texture, channels, scale, bias, uv_set, uv }),
            Ok(None) => Some(Tex::Fallback(fallback_value)),
            Err(refusal) if self.ctx.opts.geometry => {
                // Refused by the access policy or a limit: the import is refused, as glTF's is.
                let uri = if authored.is_empty() { resolved } else { authored };
                let what = format!("{path}.inputs:file");
                let e = match refusal {
                    TexRefusal::Access(r) => ImportError::from_refusal(&self.ctx.file, &what, uri, r),
                    TexRefusal::Limit(o) => ImportError::Refused {
                        file: self.ctx.file.clone(),
                        what,
                        uri: crate::shorten(uri),
                        problem: format!("{resolved}: {o}"),
                    },
                };
                self.sh.refused.get_or_insert(e);
                Some(Tex::Fallback(fallback_value))
            }
            Err(e) => {
                // Materials only: nothing is read, the refusal is reported (an error, which
                // `inspect --materials-only` and `validate` show).
                self.ctx.diag(Severity::Error, "texture-refused", &path, format!("{loc}: {e}"));
                Some(Tex::Fallback(fallback_value))
            }
        }
    }

    /// The scene texture for (file, colour space, sampler); Ok(None) when it cannot be read
    /// or decoded (a warning says why), an error when it is refused.
    fn slot(&mut self, resolved: &str, cs: ColorSpace, sampler: Sampler, loc: &str) -> Result<Option<usize>, TexRefusal> {
        let key = (resolved.to_string(), cs, sampler);
        if let Some(&i) = self.sh.slot_of.get(&key) {
            return Ok(Some(i));
        }
        let packaged = resolved.contains('[') && resolved.ends_with(']');
        // The access policy before anything is read (a file that does not resolve is read
        // below and warned about: the fallback is used).
        if !packaged {
            match self.ctx.access.check(Path::new(resolved)) {
                Ok(_) | Err(crate::access::Refusal::Io { .. }) => {}
                Err(refusal) => return Err(TexRefusal::Access(refusal)),
            }
        }
        let name = resolved.rsplit(['/', '[']).next().unwrap_or(resolved).trim_end_matches(']').to_string();
        let mut info = TextureInfo {
            name: name.clone(),
            source: resolved.to_string(),
            width: 0,
            height: 0,
            color_space: cs,
            sampler,
            stats: None,
        };
        let mut pixels = lacquer_schema::Texels::default();
        if self.ctx.opts.geometry {
            if !self.sh.decoded.contains_key(resolved) {
                let (d, refused) = match self.decode(resolved, packaged, loc) {
                    Ok(d) => (d, None),
                    Err(refusal) => (None, Some(refusal)),
                };
                self.sh.decoded.insert(resolved.to_string(), d);
                if let Some(refusal) = refused {
                    return Err(refusal);
                }
            }
            let Some(d) = self.sh.decoded.get(resolved).and_then(|d| d.as_ref()) else { return Ok(None) };
            (info.width, info.height) = d.size();
            let ctx = &*self.ctx;
            (pixels, info.stats) = crate::textures::texels(d, cs, &|w, h, b| crate::textures::charge_texture(ctx, w, h, b))
                .map_err(TexRefusal::Limit)?;
        }
        let i = self.sh.slots.len();
        self.sh.slots.push(TexSlot { info, pixels });
        self.sh.slot_of.insert(key, i);
        Ok(Some(i))
    }

    /// The texture file's image; Ok(None) when it is missing or cannot be decoded (a
    /// `texture-unreadable` warning, and the fallback), an error when the access policy or a
    /// limit refuses it.
    fn decode(&mut self, resolved: &str, packaged: bool, loc: &str) -> Result<Option<crate::textures::Image>, TexRefusal> {
        let bytes = if packaged {
            match self.sh.package_files.get(resolved) {
                Some(b) => b.to_vec(),
                None => {
                    self.warn("texture-unreadable", loc, format!("{resolved}: not in the package; the fallback is used"));
                    return Ok(None);
                }
            }
        } else {
            let max = self.ctx.opts.limits.max_buffer_bytes;
            match self.ctx.access.read(Path::new(resolved), max, lacquer_schema::limits::MAX_BUFFER_BYTES_FLAG) {
                Ok(b) => b,
                Err(e @ crate::access::Refusal::Io { .. }) => {
                    self.warn("texture-unreadable", loc, format!("cannot read {resolved}: {e}; the fallback is used"));
                    return Ok(None);
                }
                Err(refusal) => return Err(TexRefusal::Access(refusal)),
            }
        };
        match super::decode_image(self.ctx, &bytes, resolved) {
            Ok(d) => Ok(Some(d)),
            Err(crate::textures::DecodeError::Refused(o)) => Err(TexRefusal::Limit(o)),
            Err(crate::textures::DecodeError::Undecodable(e)) => {
                let file = &self.ctx.file;
                self.warn("texture-unreadable", loc, format!("{file}: cannot decode {resolved}: {e}; the fallback is used"));
                Ok(None)
            }
        }
    }

    /// Follows ND_extract / ND_convert / ND_dot pass-throughs to the texture behind them.
    fn texture_through(&mut self, inp: Input, role: Role, loc: &str) -> Option<Tex> {
        let (output, node) = inp.connect()?;
        let id = shader_id(node);
        if id.starts_with("ND_extract_") {
            let index = input(node, "index").scalar().unwrap_or(0.0) as usize;
            let tex = self.texture_through(input(node, "in"), role, loc)?;
            return Some(match tex {
                Tex::Bound { texture, scale, bias, uv_set, uv, .. } => Tex::Bound {
                    texture,
                    channels: [Channels::R, Channels::G, Channels::B, Channels::A][index.min(3)],
                    scale,
                    bias,
                    uv_set,
                    uv,
                },
                f => f,
            });
        }
        if id.starts_with("ND_convert_") || id.starts_with("ND_dot_") {
            return self.texture_through(input(node, "in"), role, loc);
        }
        if id.starts_with("ND_normalmap") {
            // MaterialX's normalmap: n = (in * 2 - 1) with xy times `scale`, USD's scale / bias form.
            let s = input(node, "scale").scalar().unwrap_or(1.0);
            return Some(match self.texture_through(input(node, "in"), role, loc)? {
                Tex::Bound { texture, channels, uv_set, uv, .. } => Tex::Bound {
                    texture,
                    channels,
                    scale: [2.0 * s, 2.0 * s, 2.0, 1.0],
                    bias: [-s, -s, -1.0, 0.0],
                    uv_set,
                    uv,
                },
                f => f,
            });
        }
        if id.starts_with("ND_multiply_") {
            // A texture times a constant (the bridge folds constant times constant): its scale.
            let (tex, k) = match (input(node, "in1").connect(), input(node, "in2").connect()) {
                (Some(_), None) => ("in1", input(node, "in2")),
                (None, Some(_)) => ("in2", input(node, "in1")),
                _ => {
                    self.warn(
                        "connection-unsupported",
                        shader_path(node),
                        format!("{loc}: a multiply of two node outputs is not representable; its inputs' values are used"),
                    );
                    return None;
                }
            };
            let k = k.value().and_then(vec_n::<4>).or_else(|| k.color().map(|c| [c[0], c[1], c[2], 1.0]));
            let k = k.unwrap_or([1.0; 4]);
            return Some(match self.texture_through(input(node, tex), role, loc)? {
                Tex::Bound { texture, channels, scale, bias, uv_set, uv } => Tex::Bound {
                    texture,
                    channels,
                    scale: std::array::from_fn(|c| scale[c] * k[c]),
                    bias: std::array::from_fn(|c| bias[c] * k[c]),
                    uv_set,
                    uv,
                },
                Tex::Fallback(f) => Tex::Fallback(std::array::from_fn(|c| f[c] * k[c])),
            });
        }
        match self.texture(output, node, role, loc) {
            Some(t) => Some(t),
            None => {
                self.warn(
                    "connection-unsupported",
                    shader_path(node),
                    format!("{loc} connects to a {id:?} shader, which is not a texture; its value or default is used"),
                );
                None
            }
        }
    }

    /// A scalar parameter, as read (the sanitize step checks its range): a constant or a
    /// texture channel times its scale.
    pub fn scalar(&mut self, who: &Who, inp: Input, default: f32, name: &str, loc: &str) -> Param<f32> {
        let value = inp.scalar().unwrap_or(default);
        match self.texture_through(inp, Role::Data, loc) {
            Some(Tex::Bound { texture, channels, scale, bias, uv_set, uv }) => {
                let (channels, ch) = match channels {
                    Channels::Rgb | Channels::Rg => {
                        self.warn(
                            "texture-channels-approximated",
                            loc,
                            format!("{}: {name} reads a multi-channel output; its R channel is used", who.label),
                        );
                        (Channels::R, 0)
                    }
                    c => (c, c.first()),
                };
                if bias[ch] != 0.0 {
                    self.warn(
                        "texture-bias-ignored",
                        loc,
                        format!("{}: {name}'s texture bias {} is not representable; ignored", who.label, bias[ch]),
                    );
                }
                Param::Texture(TextureBinding { texture, channels, factor: scale[ch], uv_set, uv_transform: uv })
            }
            Some(Tex::Fallback(f)) => Param::Constant(f[0]),
            None => Param::Constant(value),
        }
    }

    /// A scalar under a rule of the shader's own that the model does not have (a range
    /// it lacks, or an input that becomes part of a product): checked here, warned about
    /// as the sanitize step warns.
    fn ruled_scalar(&mut self, who: &Who, inp: Input, rule: Scalar, name: &str, loc: &str) -> Param<f32> {
        let mut p = self.scalar(who, inp, rule.default, name, loc);
        let x = match &mut p {
            Param::Constant(x) => x,
            Param::Texture(b) => &mut b.factor,
        };
        self.ctx.diagnostics.extend(check_number(x, rule, &who.label, name, loc));
        p
    }

    /// As `ruled_scalar` for a colour.
    fn ruled_color(&mut self, who: &Who, inp: Input, rule: Color, name: &str, loc: &str) -> Param<[f32; 3]> {
        let mut p = self.color(who, inp, rule.default, name, loc);
        let c = match &mut p {
            Param::Constant(c) => c,
            Param::Texture(b) => &mut b.factor,
        };
        self.ctx.diagnostics.extend(check_rgb(c, rule, &who.label, name, loc));
        p
    }

    /// A plain number under a rule of the shader's own.
    fn ruled_number(&mut self, who: &Who, inp: Input, rule: Scalar, name: &str, loc: &str) -> f32 {
        let mut x = inp.scalar().unwrap_or(rule.default);
        self.ctx.diagnostics.extend(check_number(&mut x, rule, &who.label, name, loc));
        x
    }

    /// A colour parameter (RGB), as read.
    pub fn color(&mut self, who: &Who, inp: Input, default: [f32; 3], name: &str, loc: &str) -> Param<[f32; 3]> {
        let mut c = inp.color().unwrap_or(default);
        // An authored colour in another space (colorSpace metadata): into linear Rec.709.
        if let (Some(t), Some(_)) = (inp.colorspace(), inp.color()) {
            match ColorSpace::from_name(t) {
                Some(cs) => c = cs.to_rendering_space()(c),
                None => self.warn(
                    "colorspace-unknown",
                    loc,
                    format!("{}: {name}'s colour space {t:?} is not one Lacquer knows; read as linear Rec.709", who.label),
                ),
            }
        }
        if let Some((_, node)) = inp.connect() {
            let id = shader_id(node);
            let reader = id.starts_with("UsdPrimvarReader_float") || id.starts_with("ND_geompropvalue_color");
            let var = input(node, "varname").token().or_else(|| input(node, "geomprop").token());
            if reader && var == Some("displayColor") {
                if matches!(name, "diffuseColor" | "base_color") {
                    self.sh.display_color.insert(self.sh.current);
                    self.info(
                        "display-color",
                        loc,
                        format!("{}: {name} is each mesh's displayColor (a copy of the material per colour)", who.label),
                    );
                } else {
                    self.warn(
                        "connection-unsupported",
                        loc,
                        format!(
                            "{}: {name} reads displayColor, which only the base colour takes; its value is used",
                            who.label
                        ),
                    );
                }
                let fallback = input(node, "fallback").color().unwrap_or(c);
                return Param::Constant(fallback);
            }
        }
        match self.texture_through(inp, Role::Color, loc) {
            Some(Tex::Bound { texture, channels, scale, bias, uv_set, uv }) => {
                if bias[..3].iter().any(|&b| b != 0.0) {
                    self.warn(
                        "texture-bias-ignored",
                        loc,
                        format!("{}: {name}'s texture bias {:?} is not representable; ignored", who.label, &bias[..3]),
                    );
                }
                if channels != Channels::Rgb {
                    self.warn(
                        "texture-channels-approximated",
                        loc,
                        format!("{}: {name} reads one channel; rgb is used", who.label),
                    );
                }
                Param::Texture(TextureBinding {
                    texture,
                    channels: Channels::Rgb,
                    factor: [scale[0], scale[1], scale[2]],
                    uv_set,
                    uv_transform: uv,
                })
            }
            Some(Tex::Fallback(f)) => Param::Constant([f[0], f[1], f[2]]),
            None => Param::Constant(c),
        }
    }

    /// A normal map: only a texture means anything. USD encodes n = tex * scale + bias;
    /// the model's binding is the usual (2, -1) encoding with `factor` scaling xy.
    fn normal(&mut self, who: &Who, inp: Input, loc: &str) -> Option<TextureBinding<f32>> {
        match self.texture_through(inp, Role::Data, loc)? {
            Tex::Bound { texture, scale, bias, uv_set, uv, .. } => {
                let (s, b) = if scale == [1.0; 4] && bias == [0.0; 4] {
                    // Unscaled: a [0, 1] image read as [0, 1]; the model decodes it anyway.
                    self.warn("normal-encoding", loc, format!("{}: normal texture has scale 1 and bias 0 (not the usual 2 and -1); decoded as a [0, 1] normal map", who.label));
                    (2.0, -1.0)
                } else {
                    (scale[0], bias[0])
                };
                let factor = s / 2.0;
                let expected_bias = -factor;
                if (b - expected_bias).abs() > 1e-3 || (scale[2] - 2.0).abs() > 1e-3 && scale != [1.0; 4] {
                    self.warn(
                        "normal-encoding-approximated",
                        loc,
                        format!("{}: normal texture scale {:?} bias {:?} is not (2s, 2s, 2) / (-s, -s, -1); read as strength {factor}", who.label, &scale[..3], &bias[..3]),
                    );
                }
                Some(TextureBinding { texture, channels: Channels::Rgb, factor, uv_set, uv_transform: uv })
            }
            Tex::Fallback(_) => None,
        }
    }

    fn occlusion(&mut self, who: &Who, inp: Input, loc: &str) -> Option<TextureBinding<f32>> {
        match self.scalar(who, inp, 1.0, "occlusion", loc) {
            Param::Texture(b) => Some(b),
            Param::Constant(c) => {
                if c < 1.0 {
                    self.info(
                        "occlusion-constant",
                        loc,
                        format!("{}: constant occlusion {c} is not representable; ignored", who.label),
                    );
                }
                None
            }
        }
    }
}

fn coat_layer(density: Param<f32>, roughness: Param<f32>, ior: f32) -> Layer {
    Layer {
        name: "clearcoat".into(),
        surface: Surface { normal: None, roughness, ..Default::default() },
        macro_: Macro { density, thickness: Param::Constant(0.0) },
        medium: Medium {
            albedo: Param::Constant([0.0; 3]),
            metalness: Param::Constant(0.0),
            transmittance: Param::Constant(1.0),
            specular: Specular { ior, ..Default::default() },
            ..Default::default()
        },
        thin_film: None,
    }
}

fn live(p: &Param<f32>) -> bool {
    p.texture().is_some() || p.factor() > 0.0
}

fn mul_color(p: Param<[f32; 3]>, w: f32) -> Param<[f32; 3]> {
    match p {
        Param::Constant(c) => Param::Constant(c.map(|x| x * w)),
        Param::Texture(mut b) => {
            b.factor = b.factor.map(|x| x * w);
            Param::Texture(b)
        }
    }
}

/// `a` and `b` mixed by weight `w` (`a` at 0, `b` at 1). Constants mix exactly; where a
/// texture meets a fractional weight the heavier side is kept, with a warning.
fn mix_color(
    m: &mut Mapper,
    who: &Who,
    site: &str,
    a: Param<[f32; 3]>,
    b: Param<[f32; 3]>,
    w: &Param<f32>,
) -> Param<[f32; 3]> {
    let t = w.factor().clamp(0.0, 1.0);
    match (&a, &b, w.texture()) {
        _ if t >= 1.0 && w.texture().is_none() => b,
        (Param::Constant(x), Param::Constant(y), None) => Param::Constant(std::array::from_fn(|i| x[i] + (y[i] - x[i]) * t)),
        _ => {
            m.warn(
                "subsurface-mix-approximated",
                site.to_string(),
                format!(
                    "{}: a texture mixed by a fractional weight ({t}) is not representable; the heavier side is used",
                    who.label
                ),
            );
            if t >= 0.5 {
                b
            } else {
                a
            }
        }
    }
}

/// One material description from the bridge onto the model, and where each of its
/// parameters was read (for the sanitize step's warnings).
pub(crate) fn map_material(m: &mut Mapper, desc: &Value, index: usize) -> Result<(Material, Origins), ImportError> {
    let path = desc.get("path").and_then(Value::as_str).unwrap_or("").to_string();
    let name = desc.get("name").and_then(Value::as_str).unwrap_or("").to_string();
    let who = Who { label: format!("material {index} ({path})") };
    let mut material =
        Material { name: if name.is_empty() { format!("material{index}") } else { name }, ..Default::default() };
    let mut origins = Origins::new(who.label.clone(), &path);
    let Some(shader) = desc.get("shader").filter(|s| !s.is_null()) else {
        return Ok((material, origins)); // the bridge warned: no surface
    };
    let sp = shader_path(shader);
    origins.location = sp.clone();
    match shader_id(shader) {
        // UsdPreviewSurface as USD's own shader and as MaterialX's node.
        "UsdPreviewSurface" | "ND_UsdPreviewSurface_surfaceshader" => {
            preview_surface(m, &who, shader, &sp, &mut material, &mut origins)
        }
        "ND_gltf_pbr_surfaceshader" => gltf_pbr(m, &who, shader, &sp, &mut material, &mut origins),
        "ND_open_pbr_surface_surfaceshader" => open_pbr(m, &who, shader, &sp, &mut material, &mut origins),
        "ND_standard_surface_surfaceshader" => standard_surface(m, &who, shader, &sp, &mut material, &mut origins),
        "lacquer_layered" => layered(m, &who, shader, &sp, &mut material, &mut origins)?,
        other => m.warn(
            "shader-unsupported",
            &sp,
            format!("{}: surface shader {other:?} is not UsdPreviewSurface, OpenPBR, Standard Surface, glTF PBR or lacquer_layered; the default material is used", who.label),
        ),
    }
    Ok((material, origins))
}

/// Records that the parameters at (model path under `prefix`, input name) were read
/// from `sp`'s inputs.
fn record(origins: &mut Origins, prefix: &str, sp: &str, table: &[(&str, &str)]) {
    for (path, input) in table {
        origins.set(format!("{prefix}{path}"), format!("{sp}.inputs:{input}"), *input);
    }
}

/// Where UsdPreviewSurface keeps each parameter: (model path, input).
const PREVIEW_BASE: &[(&str, &str)] = &[
    ("medium/albedo", "diffuseColor"),
    ("surface/roughness", "roughness"),
    ("medium/specular/ior", "ior"),
    ("medium/specular/color", "specularColor"),
    ("medium/metalness", "metallic"),
    ("surface/normal", "normal"),
    ("macro/density", "opacity"),
];
const PREVIEW_COAT: &[(&str, &str)] =
    &[("macro/density", "clearcoat"), ("surface/roughness", "clearcoatRoughness"), ("surface/normal", "normal")];
const PREVIEW_MATERIAL: &[(&str, &str)] =
    &[("emission", "emissiveColor"), ("occlusion", "occlusion"), ("alpha/cutoff", "opacityThreshold")];

fn preview_surface(m: &mut Mapper, who: &Who, s: &Value, sp: &str, out: &mut Material, origins: &mut Origins) {
    let loc = |n: &str| format!("{sp}.inputs:{n}");
    let mut base = Layer { name: "base".into(), ..Default::default() };
    base.medium.albedo = m.color(who, input(s, "diffuseColor"), [0.18; 3], "diffuseColor", &loc("diffuseColor"));
    base.surface.roughness = m.scalar(who, input(s, "roughness"), 0.5, "roughness", &loc("roughness"));
    // The specification's IOR has no special 0 (F0 = 1) as the model's has.
    let ior = m.ruled_number(who, input(s, "ior"), Scalar { range: Range::IOR, default: 1.5 }, "ior", &loc("ior"));
    base.medium.specular.ior = ior;
    let spec_workflow = input(s, "useSpecularWorkflow").scalar().unwrap_or(0.0) != 0.0;
    if spec_workflow {
        // F0 is specularColor itself: ior 0 gives ((0 - 1) / (0 + 1))^2 = 1 times the colour.
        base.medium.metalness = Param::Constant(0.0);
        base.medium.specular.color = m.color(who, input(s, "specularColor"), [0.0; 3], "specularColor", &loc("specularColor"));
        base.medium.specular.ior = 0.0;
        m.info(
            "specular-workflow",
            loc("useSpecularWorkflow"),
            format!("{}: specular workflow: F0 = specularColor (ior 0 in the model)", who.label),
        );
    } else {
        base.medium.metalness = m.scalar(who, input(s, "metallic"), 0.0, "metallic", &loc("metallic"));
    }
    base.surface.normal = m.normal(who, input(s, "normal"), &loc("normal"));
    out.occlusion = m.occlusion(who, input(s, "occlusion"), &loc("occlusion"));
    out.emission = m.color(who, input(s, "emissiveColor"), [0.0; 3], "emissiveColor", &loc("emissiveColor"));
    let opacity = m.scalar(who, input(s, "opacity"), 1.0, "opacity", &loc("opacity"));
    // The threshold decides the alpha mode: checked here against the specification's [0, 1].
    let threshold = m.ruled_number(
        who,
        input(s, "opacityThreshold"),
        Scalar { range: Range::UNIT, default: 0.0 },
        "opacityThreshold",
        &loc("opacityThreshold"),
    );
    let mode = input(s, "opacityMode").token().unwrap_or("transparent");
    let partial = opacity.texture().is_some() || opacity.factor() < 1.0;
    out.alpha = if threshold > 0.0 {
        AlphaMode::Mask { cutoff: threshold }
    } else if partial {
        if mode == "presence" {
            m.info("opacity-presence", loc("opacityMode"), format!("{}: opacityMode presence: coverage, blended", who.label));
        }
        AlphaMode::Blend
    } else {
        AlphaMode::Opaque
    };
    if out.alpha != AlphaMode::Opaque {
        base.macro_.density = opacity;
    }
    if let Some(d) = input(s, "displacement").0 {
        if d.get("connect").is_some() || input(s, "displacement").scalar().unwrap_or(0.0) != 0.0 {
            m.warn(
                "displacement-ignored",
                loc("displacement"),
                format!("{}: displacement is not supported; ignored", who.label),
            );
        }
    }
    let mut layers = Vec::new();
    let cc = m.scalar(who, input(s, "clearcoat"), 0.0, "clearcoat", &loc("clearcoat"));
    if live(&cc) {
        let ccr = m.scalar(who, input(s, "clearcoatRoughness"), 0.01, "clearcoatRoughness", &loc("clearcoatRoughness"));
        // The spec: the clearcoat shares the base normal and the one ior.
        let mut coat = coat_layer(cc, ccr, base.medium.specular.ior.max(1.0));
        coat.surface.normal = base.surface.normal.clone();
        layers.push(coat);
        record(origins, "layers/0/", sp, PREVIEW_COAT);
    }
    record(origins, &format!("layers/{}/", layers.len()), sp, PREVIEW_BASE);
    record(origins, "", sp, PREVIEW_MATERIAL);
    layers.push(base);
    out.layers = layers;
}

/// Where MaterialX's gltf_pbr keeps each parameter of the base layer: (model path, input).
const GLTF_PBR_BASE: &[(&str, &str)] = &[
    ("medium/albedo", "base_color"),
    ("medium/metalness", "metallic"),
    ("surface/roughness", "roughness"),
    ("surface/normal", "normal"),
    ("medium/specular/strength", "specular"),
    ("medium/specular/color", "specular_color"),
    ("medium/specular/ior", "ior"),
    ("medium/transmittance", "transmission"),
    ("medium/sheen/color", "sheen_color"),
    ("medium/sheen/roughness", "sheen_roughness"),
    ("macro/density", "alpha"),
];
const GLTF_PBR_COAT: &[(&str, &str)] = &[("macro/density", "clearcoat"), ("surface/roughness", "clearcoat_roughness")];

/// MaterialX's gltf_pbr: glTF's metallic-roughness material and its extensions as one
/// node, the same parameters as the model's base layer (and a clearcoat layer over it),
/// with the glTF defaults the node definition gives.
fn gltf_pbr(m: &mut Mapper, who: &Who, s: &Value, sp: &str, out: &mut Material, origins: &mut Origins) {
    let loc = |n: &str| format!("{sp}.inputs:{n}");
    let mut base = Layer { name: "base".into(), ..Default::default() };
    base.medium.albedo = m.color(who, input(s, "base_color"), [1.0; 3], "base_color", &loc("base_color"));
    base.medium.metalness = m.scalar(who, input(s, "metallic"), 1.0, "metallic", &loc("metallic"));
    base.surface.roughness = m.scalar(who, input(s, "roughness"), 1.0, "roughness", &loc("roughness"));
    base.surface.normal = m.normal(who, input(s, "normal"), &loc("normal"));
    base.medium.specular.strength = m.scalar(who, input(s, "specular"), 1.0, "specular", &loc("specular"));
    base.medium.specular.color = m.color(who, input(s, "specular_color"), [1.0; 3], "specular_color", &loc("specular_color"));
    base.medium.specular.ior =
        m.ruled_number(who, input(s, "ior"), Scalar { range: Range::IOR, default: 1.5 }, "ior", &loc("ior"));
    base.medium.transmittance = m.scalar(who, input(s, "transmission"), 0.0, "transmission", &loc("transmission"));
    base.medium.sheen.color = m.color(who, input(s, "sheen_color"), [0.0; 3], "sheen_color", &loc("sheen_color"));
    base.medium.sheen.roughness = m.scalar(who, input(s, "sheen_roughness"), 0.0, "sheen_roughness", &loc("sheen_roughness"));
    let iridescence = m.scalar(who, input(s, "iridescence"), 0.0, "iridescence", &loc("iridescence"));
    if live(&iridescence) {
        let t = input(s, "iridescence_thickness").scalar().unwrap_or(100.0);
        base.thin_film = Some(ThinFilm {
            intensity: iridescence,
            ior: input(s, "iridescence_ior").scalar().unwrap_or(1.3),
            thickness_min: t,
            thickness_max: t,
            thickness: None,
        });
    }
    out.occlusion = m.occlusion(who, input(s, "occlusion"), &loc("occlusion"));
    let strength = m.ruled_number(
        who,
        input(s, "emissive_strength"),
        Scalar { range: Range::NON_NEGATIVE, default: 1.0 },
        "emissive_strength",
        &loc("emissive_strength"),
    );
    let emissive = m.color(who, input(s, "emissive"), [0.0; 3], "emissive", &loc("emissive"));
    out.emission = mul_color(emissive, strength);
    let alpha = m.scalar(who, input(s, "alpha"), 1.0, "alpha", &loc("alpha"));
    let cutoff = input(s, "alpha_cutoff").scalar().unwrap_or(0.5);
    // alpha_mode: glTF's OPAQUE, MASK, BLEND as 0, 1, 2.
    out.alpha = match input(s, "alpha_mode").scalar().unwrap_or(0.0) as i32 {
        1 => AlphaMode::Mask { cutoff },
        2 => AlphaMode::Blend,
        _ => AlphaMode::Opaque,
    };
    if out.alpha != AlphaMode::Opaque {
        base.macro_.density = alpha;
    }
    let mut layers = Vec::new();
    let cc = m.scalar(who, input(s, "clearcoat"), 0.0, "clearcoat", &loc("clearcoat"));
    if live(&cc) {
        let ccr = m.scalar(who, input(s, "clearcoat_roughness"), 0.0, "clearcoat_roughness", &loc("clearcoat_roughness"));
        let mut coat = coat_layer(cc, ccr, 1.5);
        coat.surface.normal = m.normal(who, input(s, "clearcoat_normal"), &loc("clearcoat_normal"));
        layers.push(coat);
        record(origins, "layers/0/", sp, GLTF_PBR_COAT);
    }
    record(origins, &format!("layers/{}/", layers.len()), sp, GLTF_PBR_BASE);
    record(origins, "", sp, &[("emission", "emissive"), ("occlusion", "occlusion"), ("alpha/cutoff", "alpha_cutoff")]);
    layers.push(base);
    out.layers = layers;
}

/// OpenPBR Surface and Standard Surface share this shape; `names` picks the inputs.
struct Family {
    base_weight: (&'static str, f32),
    base_color: (&'static str, [f32; 3]),
    metalness: &'static str,
    specular_weight: (&'static str, f32),
    specular_color: &'static str,
    specular_roughness: (&'static str, f32),
    specular_ior: &'static str,
    anisotropy: &'static str,
    rotation: Option<&'static str>,
    transmission: &'static str,
    transmission_color: &'static str,
    transmission_depth: &'static str,
    subsurface: &'static str,
    subsurface_color: (&'static str, [f32; 3]),
    coat: &'static str,
    coat_color: &'static str,
    coat_roughness: (&'static str, f32),
    coat_ior: (&'static str, f32),
    sheen: &'static str,
    sheen_color: &'static str,
    sheen_roughness: (&'static str, f32),
    thin_film_weight: Option<&'static str>,
    thin_film_thickness: (&'static str, f32, f32), // name, default, to nanometres
    thin_film_ior: (&'static str, f32),
    emission: (&'static str, f32),
    emission_color: &'static str,
    opacity: &'static str,
    thin_walled: &'static str,
}

const OPEN_PBR: Family = Family {
    base_weight: ("base_weight", 1.0),
    base_color: ("base_color", [0.8; 3]),
    metalness: "base_metalness",
    specular_weight: ("specular_weight", 1.0),
    specular_color: "specular_color",
    specular_roughness: ("specular_roughness", 0.3),
    specular_ior: "specular_ior",
    anisotropy: "specular_roughness_anisotropy",
    rotation: None,
    transmission: "transmission_weight",
    transmission_color: "transmission_color",
    transmission_depth: "transmission_depth",
    subsurface: "subsurface_weight",
    subsurface_color: ("subsurface_color", [0.8; 3]),
    coat: "coat_weight",
    coat_color: "coat_color",
    coat_roughness: ("coat_roughness", 0.0),
    coat_ior: ("coat_ior", 1.6),
    sheen: "fuzz_weight",
    sheen_color: "fuzz_color",
    sheen_roughness: ("fuzz_roughness", 0.5),
    thin_film_weight: Some("thin_film_weight"),
    thin_film_thickness: ("thin_film_thickness", 0.5, 1000.0),
    thin_film_ior: ("thin_film_ior", 1.4),
    emission: ("emission_luminance", 0.0),
    emission_color: "emission_color",
    opacity: "geometry_opacity",
    thin_walled: "geometry_thin_walled",
};

const STANDARD_SURFACE: Family = Family {
    base_weight: ("base", 0.8),
    base_color: ("base_color", [1.0; 3]),
    metalness: "metalness",
    specular_weight: ("specular", 1.0),
    specular_color: "specular_color",
    specular_roughness: ("specular_roughness", 0.2),
    specular_ior: "specular_IOR",
    anisotropy: "specular_anisotropy",
    rotation: Some("specular_rotation"),
    transmission: "transmission",
    transmission_color: "transmission_color",
    transmission_depth: "transmission_depth",
    subsurface: "subsurface",
    subsurface_color: ("subsurface_color", [1.0; 3]),
    coat: "coat",
    coat_color: "coat_color",
    coat_roughness: ("coat_roughness", 0.1),
    coat_ior: ("coat_IOR", 1.5),
    sheen: "sheen",
    sheen_color: "sheen_color",
    sheen_roughness: ("sheen_roughness", 0.3),
    thin_film_weight: None,
    thin_film_thickness: ("thin_film_thickness", 0.0, 1.0),
    thin_film_ior: ("thin_film_IOR", 1.5),
    emission: ("emission", 0.0),
    emission_color: "emission_color",
    opacity: "opacity",
    thin_walled: "thin_walled",
};

fn open_pbr(m: &mut Mapper, who: &Who, s: &Value, sp: &str, out: &mut Material, origins: &mut Origins) {
    surface_family(m, who, s, sp, out, &OPEN_PBR, true, origins);
}

fn standard_surface(m: &mut Mapper, who: &Who, s: &Value, sp: &str, out: &mut Material, origins: &mut Origins) {
    surface_family(m, who, s, sp, out, &STANDARD_SURFACE, false, origins);
}

/// A weight or colour of the family's own range [0, 1] that becomes part of a product.
const UNIT_WEIGHT: Scalar = Scalar { range: Range::UNIT, default: 0.0 };

#[allow(clippy::too_many_arguments)]
fn surface_family(
    m: &mut Mapper,
    who: &Who,
    s: &Value,
    sp: &str,
    out: &mut Material,
    f: &Family,
    openpbr: bool,
    origins: &mut Origins,
) {
    let loc = |n: &str| format!("{sp}.inputs:{n}");
    let mpu = m.sh.meters_per_unit;
    let mut base = Layer { name: "base".into(), ..Default::default() };
    // The albedo is weight times colour: both are checked here, as the family's inputs.
    let weight = Scalar { default: f.base_weight.1, ..UNIT_WEIGHT };
    let bw = m.ruled_scalar(who, input(s, f.base_weight.0), weight, f.base_weight.0, &loc(f.base_weight.0));
    let color = Color { range: Range::UNIT, default: f.base_color.1 };
    let bc = m.ruled_color(who, input(s, f.base_color.0), color, f.base_color.0, &loc(f.base_color.0));
    if bw.texture().is_some() {
        m.warn(
            "weight-texture-approximated",
            loc(f.base_weight.0),
            format!("{}: a texture on {} is not representable; its factor is used", who.label, f.base_weight.0),
        );
    }
    base.medium.albedo = mul_color(bc, bw.factor());
    base.medium.metalness = m.scalar(who, input(s, f.metalness), 0.0, f.metalness, &loc(f.metalness));
    base.medium.specular.strength =
        m.scalar(who, input(s, f.specular_weight.0), f.specular_weight.1, f.specular_weight.0, &loc(f.specular_weight.0));
    base.medium.specular.color = m.color(who, input(s, f.specular_color), [1.0; 3], f.specular_color, &loc(f.specular_color));
    base.surface.roughness = m.scalar(
        who,
        input(s, f.specular_roughness.0),
        f.specular_roughness.1,
        f.specular_roughness.0,
        &loc(f.specular_roughness.0),
    );
    // The family's IORs have no special 0 (F0 = 1) as the model's has.
    let ior = Scalar { range: Range::IOR, default: 1.5 };
    base.medium.specular.ior = m.ruled_number(who, input(s, f.specular_ior), ior, f.specular_ior, &loc(f.specular_ior));
    base.surface.anisotropy.strength = m.scalar(who, input(s, f.anisotropy), 0.0, f.anisotropy, &loc(f.anisotropy));
    if let Some(r) = f.rotation {
        // Standard Surface: rotation in [0, 1] is half a turn.
        base.surface.anisotropy.rotation = input(s, r).scalar().unwrap_or(0.0) * std::f32::consts::PI;
    }
    base.medium.transmittance = m.scalar(who, input(s, f.transmission), 0.0, f.transmission, &loc(f.transmission));
    if live(&base.medium.transmittance) {
        // The colour is the absorption's and, without a depth, the albedo's: checked here.
        let tint = Color { range: Range::UNIT, default: [1.0; 3] };
        let mut tc = input(s, f.transmission_color).color().unwrap_or([1.0; 3]);
        m.ctx.diagnostics.extend(check_rgb(&mut tc, tint, &who.label, f.transmission_color, &loc(f.transmission_color)));
        let depth = input(s, f.transmission_depth).scalar().unwrap_or(0.0);
        base.medium.absorption.color = tc;
        // Depth 0 is no absorption; any other is the model's distance, as read.
        base.medium.absorption.distance = (depth != 0.0).then_some(depth * mpu);
        let thin = input(s, f.thin_walled).scalar().unwrap_or(0.0) != 0.0;
        if !thin {
            m.info(
                "transmission-thickness-unknown",
                loc(f.transmission),
                format!("{}: {} has no thickness; the layer is treated as thin-walled", who.label, f.transmission),
            );
        }
        if depth <= 0.0 && tc != [1.0; 3] {
            // Depth 0: the colour tints directly (as glTF's transmission tint).
            base.medium.albedo = Param::Constant(tc);
        }
    }
    let sss = m.scalar(who, input(s, f.subsurface), 0.0, f.subsurface, &loc(f.subsurface));
    if live(&sss) {
        let sc = m.color(
            who,
            input(s, f.subsurface_color.0),
            f.subsurface_color.1,
            f.subsurface_color.0,
            &loc(f.subsurface_color.0),
        );
        if input(s, f.thin_walled).scalar().unwrap_or(0.0) != 0.0 {
            // Thin-walled, both families make subsurface a diffuse transmission.
            base.medium.diffuse_transmission = sss;
            base.medium.diffuse_transmission_color = sc;
            m.info(
                "subsurface-approximated",
                loc(f.subsurface),
                format!("{}: thin-walled subsurface is approximated by diffuse transmission", who.label),
            );
        } else {
            // A solid object: light scattered below the surface comes out near where it went
            // in (the families' radii are millimetres), so at shading scale it is diffuse
            // reflection of the subsurface colour, mixed with the base's by the weight.
            base.medium.albedo = mix_color(m, who, &loc(f.subsurface), base.medium.albedo.clone(), sc, &sss);
            m.info(
                "subsurface-approximated",
                loc(f.subsurface),
                format!("{}: subsurface is approximated by diffuse reflection of subsurface_color", who.label),
            );
        }
    }
    // Thin film on the base, under the coat.
    let tf_thick = input(s, f.thin_film_thickness.0).scalar().unwrap_or(f.thin_film_thickness.1) * f.thin_film_thickness.2;
    let tf_weight = match f.thin_film_weight {
        Some(w) => m.scalar(who, input(s, w), 0.0, w, &loc(w)),
        None => Param::Constant(if tf_thick > 0.0 { 1.0 } else { 0.0 }),
    };
    if live(&tf_weight) && tf_thick > 0.0 {
        let tf_ior = input(s, f.thin_film_ior.0).scalar().unwrap_or(f.thin_film_ior.1);
        base.thin_film = Some(ThinFilm {
            intensity: tf_weight,
            ior: tf_ior,
            thickness_min: tf_thick,
            thickness_max: tf_thick,
            thickness: None,
        });
    }
    base.surface.normal = m.normal(who, input(s, "normal"), &loc("normal"));
    // Emission is luminance times colour: both checked here.
    let luminance = Scalar { range: Range::NON_NEGATIVE, default: f.emission.1 };
    let em = m.ruled_number(who, input(s, f.emission.0), luminance, f.emission.0, &loc(f.emission.0));
    if em > 0.0 {
        let color = Color { range: Range::NON_NEGATIVE, default: [1.0; 3] };
        let ec = m.ruled_color(who, input(s, f.emission_color), color, f.emission_color, &loc(f.emission_color));
        out.emission = mul_color(ec, em);
    }
    let op = input(s, f.opacity);
    let opacity = if openpbr {
        m.scalar(who, op, 1.0, f.opacity, &loc(f.opacity))
    } else {
        // Standard Surface: colour opacity; its mean.
        Param::Constant(op.color().map_or(1.0, |c| (c[0] + c[1] + c[2]) / 3.0))
    };
    if live(&opacity) && (opacity.texture().is_some() || opacity.factor() < 1.0) {
        out.alpha = AlphaMode::Blend;
        base.macro_.density = opacity;
    }
    out.double_sided = input(s, f.thin_walled).scalar().unwrap_or(0.0) != 0.0;

    let mut layers = Vec::new();
    // The sheen colour is weight times colour: both checked here.
    let sheen = m.ruled_scalar(who, input(s, f.sheen), UNIT_WEIGHT, f.sheen, &loc(f.sheen));
    if live(&sheen) {
        // A fuzz / sheen layer on top: clear, no specular, only its sheen lobe.
        let color = Color { range: Range::UNIT, default: [1.0; 3] };
        let sc = m.ruled_color(who, input(s, f.sheen_color), color, f.sheen_color, &loc(f.sheen_color));
        let sr =
            m.scalar(who, input(s, f.sheen_roughness.0), f.sheen_roughness.1, f.sheen_roughness.0, &loc(f.sheen_roughness.0));
        let mut layer = coat_layer(Param::Constant(1.0), Param::Constant(1.0), 1.5);
        layer.name = if openpbr { "fuzz".into() } else { "sheen".into() };
        layer.medium.specular.strength = Param::Constant(0.0);
        layer.medium.sheen.color = mul_color(sc, sheen.factor());
        layer.medium.sheen.roughness = sr;
        origins.set(format!("layers/{}/medium/sheen/roughness", layers.len()), loc(f.sheen_roughness.0), f.sheen_roughness.0);
        layers.push(layer);
    }
    let coat = m.scalar(who, input(s, f.coat), 0.0, f.coat, &loc(f.coat));
    if live(&coat) {
        let cr = m.scalar(who, input(s, f.coat_roughness.0), f.coat_roughness.1, f.coat_roughness.0, &loc(f.coat_roughness.0));
        let coat_ior = Scalar { range: Range::IOR, default: f.coat_ior.1 };
        let cior = m.ruled_number(who, input(s, f.coat_ior.0), coat_ior, f.coat_ior.0, &loc(f.coat_ior.0));
        let cc = input(s, f.coat_color).color().unwrap_or([1.0; 3]);
        if cc != [1.0; 3] {
            m.warn(
                "coat-color-ignored",
                loc(f.coat_color),
                format!("{}: a tinted coat ({cc:?}) is not representable on a thin layer; untinted", who.label),
            );
        }
        let mut layer = coat_layer(coat, cr, cior);
        layer.name = "coat".into();
        let l = layers.len();
        origins.set(format!("layers/{l}/macro/density"), loc(f.coat), f.coat);
        origins.set(format!("layers/{l}/surface/roughness"), loc(f.coat_roughness.0), f.coat_roughness.0);
        layers.push(layer);
    }
    // fuzz over coat over base.
    let b = format!("layers/{}/", layers.len());
    let mut base_inputs = vec![
        ("medium/metalness", f.metalness),
        ("medium/specular/strength", f.specular_weight.0),
        ("medium/specular/color", f.specular_color),
        ("surface/roughness", f.specular_roughness.0),
        ("surface/anisotropy/strength", f.anisotropy),
        ("medium/transmittance", f.transmission),
        ("medium/absorption/distance", f.transmission_depth),
        ("medium/diffuse_transmission", f.subsurface),
        ("medium/diffuse_transmission_color", f.subsurface_color.0),
        ("thin_film/ior", f.thin_film_ior.0),
        ("thin_film/thickness_min", f.thin_film_thickness.0),
        ("thin_film/thickness_max", f.thin_film_thickness.0),
        ("surface/normal", "normal"),
        ("macro/density", f.opacity),
    ];
    if let Some(w) = f.thin_film_weight {
        base_inputs.push(("thin_film/intensity", w));
    }
    record(origins, &b, sp, &base_inputs);
    layers.push(base);
    out.layers = layers;
}

/// Where the project's own schema keeps each parameter of a layer: (model path, the
/// input's name after `layer:<name>:`).
const LAYERED_INPUTS: &[(&str, &str)] = &[
    ("surface/roughness", "roughness"),
    ("surface/normal", "normal"),
    ("surface/anisotropy/strength", "anisotropy"),
    ("surface/anisotropy/rotation", "anisotropyRotation"),
    ("surface/anisotropy/direction", "anisotropyDirection"),
    ("macro/density", "density"),
    ("macro/thickness", "thickness"),
    ("medium/albedo", "albedo"),
    ("medium/metalness", "metalness"),
    ("medium/specular/ior", "ior"),
    ("medium/specular/color", "specularColor"),
    ("medium/specular/strength", "specularStrength"),
    ("medium/sheen/color", "sheenColor"),
    ("medium/sheen/roughness", "sheenRoughness"),
    ("medium/transmittance", "transmittance"),
    ("medium/absorption/color", "absorptionColor"),
    ("medium/absorption/distance", "absorptionDistance"),
    ("medium/scattering", "scattering"),
    ("medium/dispersion", "dispersion"),
    ("medium/diffuse_transmission", "diffuseTransmission"),
    ("medium/diffuse_transmission_color", "diffuseTransmissionColor"),
    ("thin_film/intensity", "thinFilmIntensity"),
    ("thin_film/ior", "thinFilmIor"),
    ("thin_film/thickness_min", "thinFilmThicknessMin"),
    ("thin_film/thickness_max", "thinFilmThicknessMax"),
    ("thin_film/thickness", "thinFilmThickness"),
];
const LAYERED_MATERIAL: &[(&str, &str)] =
    &[("emission", "emission"), ("occlusion", "occlusion"), ("alpha/cutoff", "alphaCutoff")];

/// The project's own schema: `LacquerLayerAPI:<name>` instances, outermost first. Every
/// input is the model's own parameter, taken as read (lengths scaled to metres).
fn layered(
    m: &mut Mapper,
    who: &Who,
    s: &Value,
    sp: &str,
    out: &mut Material,
    origins: &mut Origins,
) -> Result<(), ImportError> {
    let names: Vec<String> = s
        .get("layers")
        .and_then(Value::as_array)
        .map(|a| a.iter().filter_map(|v| v.as_str().map(str::to_string)).collect())
        .unwrap_or_default();
    if names.is_empty() {
        return Err(ImportError::UsdContent {
            file: m.ctx.file.clone(),
            problem: format!(
                "{sp}: lacquer_layered shader applies no LacquerLayerAPI instance (a material needs at least one layer)"
            ),
        });
    }
    let mpu = m.sh.meters_per_unit;
    let loc = |n: &str| format!("{sp}.inputs:{n}");
    let mut layers = Vec::new();
    for (i, name) in names.iter().enumerate() {
        let p = |k: &str| format!("layer:{name}:{k}");
        let inp = |k: &str| input(s, &p(k));
        let mut l = Layer { name: name.clone(), ..Default::default() };
        l.surface.roughness = m.scalar(who, inp("roughness"), 1.0, &p("roughness"), &loc(&p("roughness")));
        l.surface.normal = m.normal(who, inp("normal"), &loc(&p("normal")));
        l.surface.anisotropy.strength = m.scalar(who, inp("anisotropy"), 0.0, &p("anisotropy"), &loc(&p("anisotropy")));
        l.surface.anisotropy.rotation = inp("anisotropyRotation").scalar().unwrap_or(0.0);
        l.surface.anisotropy.direction =
            match m.texture_through(inp("anisotropyDirection"), Role::Data, &loc(&p("anisotropyDirection"))) {
                Some(Tex::Bound { texture, scale, uv_set, uv, .. }) => {
                    Some(TextureBinding { texture, channels: Channels::Rg, factor: scale[0], uv_set, uv_transform: uv })
                }
                _ => None,
            };
        l.macro_.density = m.scalar(who, inp("density"), 1.0, &p("density"), &loc(&p("density")));
        l.macro_.thickness = match m.scalar(who, inp("thickness"), 0.0, &p("thickness"), &loc(&p("thickness"))) {
            Param::Constant(t) => Param::Constant(t * mpu),
            Param::Texture(mut b) => {
                b.factor *= mpu;
                Param::Texture(b)
            }
        };
        l.medium.albedo = m.color(who, inp("albedo"), [1.0; 3], &p("albedo"), &loc(&p("albedo")));
        l.medium.metalness = m.scalar(who, inp("metalness"), 0.0, &p("metalness"), &loc(&p("metalness")));
        l.medium.specular.ior = inp("ior").scalar().unwrap_or(1.5);
        l.medium.specular.color = m.color(who, inp("specularColor"), [1.0; 3], &p("specularColor"), &loc(&p("specularColor")));
        l.medium.specular.strength =
            m.scalar(who, inp("specularStrength"), 1.0, &p("specularStrength"), &loc(&p("specularStrength")));
        l.medium.sheen.color = m.color(who, inp("sheenColor"), [0.0; 3], &p("sheenColor"), &loc(&p("sheenColor")));
        l.medium.sheen.roughness = m.scalar(who, inp("sheenRoughness"), 0.0, &p("sheenRoughness"), &loc(&p("sheenRoughness")));
        l.medium.transmittance = m.scalar(who, inp("transmittance"), 0.0, &p("transmittance"), &loc(&p("transmittance")));
        l.medium.absorption.color = inp("absorptionColor").color().unwrap_or([1.0; 3]);
        // 0 (the schema's default) is no absorption.
        let d = inp("absorptionDistance").scalar().unwrap_or(0.0);
        l.medium.absorption.distance = (d != 0.0).then_some(d * mpu);
        l.medium.scattering = Param::Constant(inp("scattering").scalar().unwrap_or(0.0) / mpu);
        l.medium.dispersion = inp("dispersion").scalar().unwrap_or(0.0);
        l.medium.diffuse_transmission =
            m.scalar(who, inp("diffuseTransmission"), 0.0, &p("diffuseTransmission"), &loc(&p("diffuseTransmission")));
        l.medium.diffuse_transmission_color = m.color(
            who,
            inp("diffuseTransmissionColor"),
            [1.0; 3],
            &p("diffuseTransmissionColor"),
            &loc(&p("diffuseTransmissionColor")),
        );
        let tf = m.scalar(who, inp("thinFilmIntensity"), 0.0, &p("thinFilmIntensity"), &loc(&p("thinFilmIntensity")));
        if live(&tf) {
            let thickness =
                match m.scalar(who, inp("thinFilmThickness"), 1.0, &p("thinFilmThickness"), &loc(&p("thinFilmThickness"))) {
                    Param::Texture(b) => Some(b),
                    Param::Constant(_) => None,
                };
            l.thin_film = Some(ThinFilm {
                intensity: tf,
                ior: inp("thinFilmIor").scalar().unwrap_or(1.3),
                thickness_min: inp("thinFilmThicknessMin").scalar().unwrap_or(100.0),
                thickness_max: inp("thinFilmThicknessMax").scalar().unwrap_or(400.0),
                thickness,
            });
        }
        for (path, k) in LAYERED_INPUTS {
            origins.set(format!("layers/{i}/{path}"), loc(&p(k)), p(k));
        }
        layers.push(l);
    }
    out.layers = layers;
    out.emission = m.color(who, input(s, "emission"), [0.0; 3], "emission", &loc("emission"));
    out.occlusion = m.occlusion(who, input(s, "occlusion"), &loc("occlusion"));
    let cutoff = input(s, "alphaCutoff").scalar().unwrap_or(0.5);
    out.alpha = match input(s, "alphaMode").token().unwrap_or("opaque") {
        "opaque" => AlphaMode::Opaque,
        "mask" => AlphaMode::Mask { cutoff },
        "blend" => AlphaMode::Blend,
        other => {
            m.warn(
                "parameter-bad-value",
                loc("alphaMode"),
                format!("{}: alphaMode {other:?} is not opaque, mask or blend; opaque is used", who.label),
            );
            AlphaMode::Opaque
        }
    };
    out.transmission = match input(s, "transmissionPath").token().unwrap_or("auto") {
        "auto" => TransmissionPath::Auto,
        "blend" => TransmissionPath::Blend,
        "dual_source" => TransmissionPath::DualSource,
        "refraction" => TransmissionPath::Refraction,
        other => {
            m.warn(
                "parameter-bad-value",
                loc("transmissionPath"),
                format!("{}: transmissionPath {other:?} is unknown; auto is used", who.label),
            );
            TransmissionPath::Auto
        }
    };
    out.double_sided = input(s, "doubleSided").scalar().unwrap_or(0.0) != 0.0;
    record(origins, "", sp, LAYERED_MATERIAL);
    Ok(())
}
