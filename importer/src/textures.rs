//! Scene textures: one per (glTF texture, colour space) in use, with statistics: an 8-bit
//! image in an sRGB or linear slot keeps its codes, anything else is decoded to linear RGBA
//! f32.

use std::collections::HashMap;

use gltf::texture::{MagFilter, MinFilter, WrappingMode};
use gltf::Document;
use lacquer_schema::limits::{ImageSize, Limits, OverLimit};
use lacquer_schema::{ColorSpace, Filter, Sampler, Texels, Texture, TextureInfo, TextureStats, Wrap};

use crate::{Ctx, ImportError};

pub use lacquer_schema::color::{srgb_encode, srgb_to_linear};

/// A decoded image's texels in colour space `cs`, with their statistics: the range over
/// the linear values; constancy, monochrome and black decided on the stored values (for
/// 8-bit images the codes themselves: equal means the same code, so a folded constant is
/// exactly what every texel holds). An 8-bit image in an sRGB or linear slot keeps its
/// codes; in any other colour space it becomes floats, 16 bytes a texel charged to `budget`.
pub(crate) fn texels(image: &Image, cs: ColorSpace, budget: Budget) -> Result<(Texels, Option<TextureStats>), OverLimit> {
    Ok(match image {
        Image::Rgba8 { codes, .. } if matches!(cs, ColorSpace::Srgb | ColorSpace::Linear) => {
            let texels = Texels::Rgba8 { codes: codes.clone(), srgb: cs == ColorSpace::Srgb };
            let stats = compute_stats(codes, &texels);
            (texels, stats)
        }
        Image::Rgba8 { width, height, .. } => {
            budget(*width as u64, *height as u64, 16)?;
            let d = image.to_float();
            let texels = Texels::Linear(linearize(&d, cs));
            let stats = compute_stats(&d.pixels, &texels);
            (texels, stats)
        }
        Image::Float(d) => {
            let texels = Texels::Linear(linearize(d, cs));
            let stats = compute_stats(&d.pixels, &texels);
            (texels, stats)
        }
    })
}

fn compute_stats<T: PartialEq + Copy + Default>(stored: &[[T; 4]], linear: &Texels) -> Option<TextureStats> {
    let first = *stored.first()?;
    let mut min = [f32::INFINITY; 4];
    let mut max = [f32::NEG_INFINITY; 4];
    for p in linear.iter() {
        for k in 0..4 {
            min[k] = min[k].min(p[k]);
            max[k] = max[k].max(p[k]);
        }
    }
    let constant = stored.iter().all(|p| *p == first);
    let monochrome = stored.iter().all(|p| p[0] == p[1] && p[1] == p[2]);
    let black = stored.iter().all(|p| p[..3] == [T::default(); 3]);
    Some(TextureStats { min, max, constant, black, monochrome })
}

fn wrap(w: WrappingMode) -> Wrap {
    match w {
        WrappingMode::ClampToEdge => Wrap::ClampToEdge,
        WrappingMode::MirroredRepeat => Wrap::MirroredRepeat,
        WrappingMode::Repeat => Wrap::Repeat,
    }
}

fn sampler(s: gltf::texture::Sampler) -> Sampler {
    let (min_filter, mipmaps) = match s.min_filter() {
        None => (Filter::Linear, true),
        Some(MinFilter::Nearest) => (Filter::Nearest, false),
        Some(MinFilter::Linear) => (Filter::Linear, false),
        Some(MinFilter::NearestMipmapNearest | MinFilter::NearestMipmapLinear) => (Filter::Nearest, true),
        Some(MinFilter::LinearMipmapNearest | MinFilter::LinearMipmapLinear) => (Filter::Linear, true),
    };
    Sampler {
        wrap_s: wrap(s.wrap_s()),
        wrap_t: wrap(s.wrap_t()),
        mag_filter: match s.mag_filter() {
            Some(MagFilter::Nearest) => Filter::Nearest,
            _ => Filter::Linear,
        },
        min_filter,
        mipmaps,
    }
}

/// Why an image was not decoded: refused by a resource limit (its header's size, the
/// asset's texture memory) before a pixel was decoded, or not decodable at all. A refusal is
/// the import's failure in every format; a USD texture that cannot be decoded is a warning
/// and its fallback.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum DecodeError {
    /// Refused: the limit, and the flag that raises it.
    Refused(OverLimit),
    /// Not an image the decoders can read (broken, truncated, an unknown format).
    Undecodable(String),
}

impl std::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DecodeError::Refused(o) => o.fmt(f),
            DecodeError::Undecodable(m) => f.write_str(m),
        }
    }
}

impl From<OverLimit> for DecodeError {
    fn from(o: OverLimit) -> Self {
        DecodeError::Refused(o)
    }
}

impl From<ImageSize> for DecodeError {
    fn from(e: ImageSize) -> Self {
        match e {
            ImageSize::Over(o) => DecodeError::Refused(o),
            ImageSize::Empty(m) => DecodeError::Undecodable(m),
        }
    }
}

/// A decoder's own error: the file cannot be decoded.
fn undecodable(e: impl std::fmt::Display) -> DecodeError {
    DecodeError::Undecodable(e.to_string())
}

/// A decoded image: RGBA, rows top to bottom.
#[derive(Clone, Debug)]
pub struct Decoded {
    pub width: u32,
    pub height: u32,
    /// Stored values (an 8- or 16-bit image's codes over their maximum, an HDR image's
    /// floats), not yet colour-decoded.
    pub pixels: Vec<[f32; 4]>,
}

/// A texture image as decoded: an 8-bit image's codes (4 bytes a pixel), anything else as
/// floats (16).
#[derive(Clone, Debug)]
pub(crate) enum Image {
    Float(Decoded),
    Rgba8 { width: u32, height: u32, codes: Vec<[u8; 4]> },
}

impl Image {
    pub(crate) fn size(&self) -> (u32, u32) {
        match self {
            Image::Float(d) => (d.width, d.height),
            Image::Rgba8 { width, height, .. } => (*width, *height),
        }
    }

    /// The stored values as floats (codes over 255).
    pub(crate) fn to_float(&self) -> Decoded {
        match self {
            Image::Float(d) => d.clone(),
            Image::Rgba8 { width, height, codes } => {
                Decoded { width: *width, height: *height, pixels: codes.iter().map(|c| c.map(|v| v as f32 / 255.0)).collect() }
            }
        }
    }
}

/// A check of an image's size (width, height, bytes a pixel) from its header, after the
/// image size limits and before decoding: the asset's decoded texture memory (`charge_texture`),
/// or none.
pub(crate) type Budget<'a> = &'a dyn Fn(u64, u64, u64) -> Result<(), OverLimit>;

/// Charges a `width` x `height` image of `bytes_per_pixel` as decoded (4 for an 8-bit
/// image's codes, 16 for floats) to the asset's decoded texture memory, refusing it over
/// `Limits::max_texture_bytes`.
pub(crate) fn charge_texture(ctx: &Ctx, width: u64, height: u64, bytes_per_pixel: u64) -> Result<(), OverLimit> {
    let max = ctx.opts.limits.max_texture_bytes;
    let total = ctx.texture_bytes.get().saturating_add(width * height * bytes_per_pixel);
    if total > max {
        let flag = lacquer_schema::limits::MAX_TEXTURE_MEMORY_FLAG;
        return Err(OverLimit {
            flag,
            message: format!(
                "{width}x{height} pixels would bring the asset's decoded textures to {total} bytes, over the limit of {max} ({flag} raises it; refused before decoding)"
            ),
        });
    }
    ctx.texture_bytes.set(total);
    Ok(())
}

/// The size of the EXR's largest layer, from its header, checked against the limits:
/// exr allocates from the header before it reads a pixel.
fn check_exr_header(read: impl std::io::Read + std::io::Seek, limits: &Limits, budget: Budget) -> Result<(), DecodeError> {
    let meta = exr::meta::MetaData::read_from_buffered(read, false).map_err(|e| undecodable(format!("EXR: {e}")))?;
    let mut largest = (0, 0);
    for h in &meta.headers {
        let (w, h_) = (h.layer_size.width() as u64, h.layer_size.height() as u64);
        if w * h_ > largest.0 * largest.1 {
            largest = (w, h_);
        }
        limits.check_image_size(w, h_)?;
        // A sanity bound on the offset table exr allocates, not lowered with the limit.
        let pixels = limits.max_image_pixels.max(Limits::DEFAULT.max_image_pixels);
        if h.chunk_count as u64 > pixels / 16 {
            return Err(undecodable(format!("EXR: its header declares {} chunks", h.chunk_count)));
        }
    }
    Ok(budget(largest.0, largest.1, 16)?)
}

/// The one EXR reader: the first valid layer's R, G, B and A (alpha 1 where the file has
/// none) at its largest resolution level, from the file's bytes, the header's size checked
/// against the default `Limits` first. Used by the CLI and the tests to read frames back
/// (USD textures and environments go through [`decode_exr_within`] with the asset's limits).
pub fn decode_exr(bytes: &[u8]) -> Result<Decoded, String> {
    decode_exr_within(bytes, &Limits::DEFAULT, &|_, _, _| Ok(())).map_err(|e| e.to_string())
}

/// [`decode_exr`] under `limits`, the image charged to `budget` before it is decoded.
pub(crate) fn decode_exr_within(bytes: &[u8], limits: &Limits, budget: Budget) -> Result<Decoded, DecodeError> {
    use exr::prelude::*;
    check_exr_header(std::io::Cursor::new(bytes), limits, budget)?;
    struct Px {
        w: usize,
        data: Vec<[f32; 4]>,
    }
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .rgba_channels(
            |res, _| Px { w: res.width(), data: vec![[0.0, 0.0, 0.0, 1.0]; res.width() * res.height()] },
            |px: &mut Px, pos: Vec2<usize>, (r, g, b, a): (f32, f32, f32, f32)| {
                px.data[pos.y() * px.w + pos.x()] = [r, g, b, a];
            },
        )
        .first_valid_layer()
        .all_attributes()
        .from_buffered(std::io::Cursor::new(bytes))
        .map_err(|e| undecodable(format!("EXR: {e}")))?;
    let size = image.layer_data.size;
    Ok(Decoded { width: size.width() as u32, height: size.height() as u32, pixels: image.layer_data.channel_data.pixels.data })
}

fn decode_image(
    ctx: &Ctx,
    doc: &Document,
    image: &gltf::Image,
    source: &str,
    buffers: &[Vec<u8>],
) -> Result<Image, ImportError> {
    let i = image.index();
    let what = format!("image {i} ({source})");
    let owned;
    let bytes: &[u8] = match image_src(ctx, doc, image)? {
        ImgSrc::View(view) => {
            crate::geometry::check_range(ctx, &what, &view, 0, view.length(), 1, buffers)?;
            let data = &buffers[view.buffer().index()];
            &data[view.offset()..view.offset() + view.length()]
        }
        ImgSrc::Uri(uri) => {
            owned = ctx.read_uri(uri, &format!("image {i}"))?;
            &owned
        }
    };
    decode_bytes(ctx, bytes, &what)
}

/// Decodes an encoded image (PNG, JPEG, HDR) as a texture: 8-bit codes or floats.
pub(crate) fn decode_bytes(ctx: &Ctx, bytes: &[u8], what: &str) -> Result<Image, ImportError> {
    decode_texture_raster(bytes, None, &ctx.opts.limits, &|w, h, b| charge_texture(ctx, w, h, b))
        .map_err(|e| ImportError::Image { file: ctx.file.clone(), what: what.to_string(), problem: e.to_string() })
}

/// The image crate's decoding (of `format`, else the format the bytes show), the header's
/// size checked against `limits` first: decoders allocate from it.
pub(crate) fn decode_raster(
    bytes: &[u8],
    format: Option<image::ImageFormat>,
    limits: &Limits,
    budget: Budget,
) -> Result<Decoded, DecodeError> {
    raster(bytes, format, false, limits, budget).map(|i| match i {
        Image::Float(d) => d,
        other => other.to_float(),
    })
}

/// [`decode_raster`] for a texture: an 8-bit image keeps its codes.
pub(crate) fn decode_texture_raster(
    bytes: &[u8],
    format: Option<image::ImageFormat>,
    limits: &Limits,
    budget: Budget,
) -> Result<Image, DecodeError> {
    raster(bytes, format, true, limits, budget)
}

fn raster(
    bytes: &[u8],
    format: Option<image::ImageFormat>,
    keep_8bit: bool,
    limits: &Limits,
    budget: Budget,
) -> Result<Image, DecodeError> {
    use image::ImageDecoder;
    let format = match format {
        Some(f) => f,
        None => image::guess_format(bytes).map_err(undecodable)?,
    };
    let reader = || image::ImageReader::with_format(std::io::Cursor::new(bytes), format);
    let decoder = reader().into_decoder().map_err(undecodable)?;
    let ((w, h), color) = (decoder.dimensions(), decoder.color_type());
    drop(decoder);
    limits.check_image_size(w as u64, h as u64)?;
    let eight_bit = keep_8bit && color.bytes_per_pixel() == color.channel_count();
    budget(w as u64, h as u64, if eight_bit { 4 } else { 16 })?;
    let img = reader().decode().map_err(undecodable)?;
    if eight_bit {
        let rgba = img.into_rgba8();
        let (width, height) = rgba.dimensions();
        return Ok(Image::Rgba8 { width, height, codes: bytemuck_codes(rgba.into_raw()) });
    }
    let rgba = img.to_rgba32f();
    let (width, height) = rgba.dimensions();
    let pixels = rgba.pixels().map(|p| p.0).collect();
    Ok(Image::Float(Decoded { width, height, pixels }))
}

/// RGBA bytes as texels.
fn bytemuck_codes(raw: Vec<u8>) -> Vec<[u8; 4]> {
    raw.chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]).collect()
}

/// The decoded stored values as linear Rec.709 values (colour space `cs` decoded: its
/// transfer function, then its primaries' matrix); alpha as stored.
fn linearize(d: &Decoded, cs: ColorSpace) -> Vec<[f32; 4]> {
    match cs {
        ColorSpace::Linear => d.pixels.clone(),
        ColorSpace::Srgb => {
            d.pixels.iter().map(|p| [srgb_to_linear(p[0]), srgb_to_linear(p[1]), srgb_to_linear(p[2]), p[3]]).collect()
        }
        _ => {
            let f = cs.to_rendering_space();
            d.pixels
                .iter()
                .map(|p| {
                    // Out of Rec.709's gamut (a saturated ACEScg or P3 colour) a component goes
                    // negative: clipped, since no reflectance or emission is negative.
                    let c = f([p[0], p[1], p[2]]).map(|v| v.max(0.0));
                    [c[0], c[1], c[2], p[3]]
                })
                .collect()
        }
    }
}

enum ImgSrc<'a> {
    View(gltf::buffer::View<'a>),
    Uri(&'a str),
}

/// The image's source, read from the JSON: `gltf::Image::source` unwraps a missing
/// mimeType or uri.
fn image_src<'a>(ctx: &Ctx, doc: &'a Document, image: &gltf::Image) -> Result<ImgSrc<'a>, ImportError> {
    let i = image.index();
    let json = doc.as_json().images.get(i).ok_or_else(|| ctx.invalid(format!("image {i} does not exist")))?;
    if let Some(v) = json.buffer_view {
        doc.views()
            .nth(v.value())
            .map(ImgSrc::View)
            .ok_or_else(|| ctx.invalid(format!("/images/{i}/bufferView: buffer view {} does not exist", v.value())))
    } else if let Some(uri) = json.uri.as_deref() {
        Ok(ImgSrc::Uri(uri))
    } else {
        Err(ctx.invalid(format!("/images/{i}: image has neither uri nor bufferView")))
    }
}

fn image_source(ctx: &Ctx, doc: &Document, image: &gltf::Image) -> Result<String, ImportError> {
    Ok(match image_src(ctx, doc, image)? {
        ImgSrc::View(view) => format!("bufferView {}", view.index()),
        ImgSrc::Uri(uri) if uri.starts_with("data:") => "data:".into(),
        ImgSrc::Uri(uri) => String::from_utf8_lossy(&crate::uri::percent_decode(uri)).into_owned(),
    })
}

/// The image a texture shows: EXT_texture_webp's source when the texture has one (the
/// image crate decodes WebP), else the core `source`. KHR_texture_basisu's source is
/// never used (Lacquer cannot transcode Basis Universal; a file requiring it was refused):
/// its core fallback is, with a warning. Indices out of range are errors naming the pointer.
fn texture_image<'a>(ctx: &mut Ctx, doc: &'a Document, texture: &gltf::Texture) -> Result<gltf::Image<'a>, ImportError> {
    let t = texture.index();
    let count = doc.images().len();
    let image = |ctx: &Ctx, index: Option<u64>, pointer: String| {
        index.and_then(|i| usize::try_from(i).ok()).and_then(|i| doc.images().nth(i)).ok_or_else(|| {
            ctx.invalid(format!(
                "{pointer}: image {} does not exist (the file has {count})",
                index.map_or("(missing)".into(), |i| i.to_string())
            ))
        })
    };
    if let Some(webp) = texture.extension_value("EXT_texture_webp") {
        return image(
            ctx,
            webp.get("source").and_then(|v| v.as_u64()),
            format!("/textures/{t}/extensions/EXT_texture_webp/source"),
        );
    }
    let core = doc.as_json().textures.get(t).map(|j| j.source.value() as u64).filter(|&i| i != u64::from(u32::MAX));
    if texture.extension_value("KHR_texture_basisu").is_some() {
        if core.is_none() {
            return Err(ctx.invalid(format!(
                "/textures/{t}: only a KHR_texture_basisu (KTX2) source, which Lacquer cannot decode, and no fallback source"
            )));
        }
        ctx.warn(
            "texture-extension-fallback",
            format!("/textures/{t}/extensions/KHR_texture_basisu"),
            format!("texture {t}: KHR_texture_basisu (KTX2) cannot be decoded here; its fallback source is used"),
        );
    }
    image(ctx, core, format!("/textures/{t}/source"))
}

pub(crate) fn build_textures(ctx: &mut Ctx, doc: &Document, buffers: &[Vec<u8>]) -> Result<Vec<Texture>, ImportError> {
    let textures: Vec<gltf::Texture> = doc.textures().collect();
    let mut cache: HashMap<usize, Image> = HashMap::new();
    let mut out = Vec::new();
    for &(t, cs, derived) in &ctx.texture_order.clone() {
        let texture = &textures[t];
        let image = texture_image(ctx, doc, texture)?;
        let source = image_source(ctx, doc, &image)?;
        let mut name = texture.name().or(image.name()).map_or_else(|| source.clone(), str::to_string);
        if derived.is_some() {
            name.push_str(" (roughness from glossiness)");
        }
        let mut info = TextureInfo {
            name,
            source: source.clone(),
            width: 0,
            height: 0,
            color_space: cs,
            sampler: sampler(texture.sampler()),
            stats: None,
        };
        let mut pixels = Texels::default();
        if ctx.opts.geometry {
            let d = match cache.entry(image.index()) {
                std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
                std::collections::hash_map::Entry::Vacant(e) => e.insert(decode_image(ctx, doc, &image, &source, buffers)?),
            };
            (info.width, info.height) = d.size();
            let budget = |w, h, b| charge_texture(ctx, w, h, b);
            let made = match derived {
                None => texels(d, cs, &budget),
                Some(g) => {
                    // A derived roughness is floats: charged as such.
                    let g = f32::from_bits(g);
                    let mut f = d.to_float();
                    f.pixels.iter_mut().for_each(|p| p[3] = (1.0 - g * p[3]).clamp(0.0, 1.0));
                    budget(f.width as u64, f.height as u64, 16).and_then(|()| texels(&Image::Float(f), cs, &|_, _, _| Ok(())))
                }
            };
            (pixels, info.stats) = made.map_err(|e| ImportError::Image {
                file: ctx.file.clone(),
                what: format!("texture {t} ({source})"),
                problem: e.to_string(),
            })?;
        }
        out.push(Texture { info, pixels });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_encoding_clamps_and_inverts_the_decoding() {
        assert_eq!(srgb_encode(-1.0), 0);
        assert_eq!(srgb_encode(f32::NAN), 0);
        assert_eq!(srgb_encode(1.0), 255);
        assert_eq!(srgb_encode(7.0), 255);
        assert_eq!(srgb_encode(0.5), 188);
        for code in 0..=255u8 {
            assert_eq!(srgb_encode(srgb_to_linear(code as f32 / 255.0)), code);
        }
    }
}
