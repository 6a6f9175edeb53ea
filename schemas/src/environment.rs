//! The environment that lights a scene: the built-in procedural studio, an
//! equirectangular file, or a uniform colour, as one linear RGBA equirect image that
//! every renderer (the real-time path and the reference) reads.

use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Where the environment comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum EnvironmentSource {
    /// The built-in procedural studio.
    Studio,
    /// An equirectangular image file: .hdr or .exr (linear), .png or .jpg (sRGB-encoded).
    File(PathBuf),
    /// An equirectangular image's bytes (a dome light's texture inside a .usdz).
    Packaged(PackagedImage),
    /// The same linear radiance from every direction (white furnace tests, a dome light
    /// without a texture).
    Uniform([f32; 3]),
    /// Another source with its radiance multiplied per channel (a dome light's
    /// intensity x 2^exposure x colour).
    Scaled(Box<EnvironmentSource>, [f32; 3]),
}

/// An image's bytes and the name it had (its extension picks the decoder).
#[derive(Clone, PartialEq)]
pub struct PackagedImage {
    pub name: String,
    pub bytes: Arc<[u8]>,
}

impl std::fmt::Debug for PackagedImage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "PackagedImage({:?}, {} bytes)", self.name, self.bytes.len())
    }
}

/// A linear RGBA equirectangular image, rows top (+Y) to bottom; u = 0.5 looks down -Z.
#[derive(Clone, Debug)]
pub struct Equirect {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<[f32; 4]>,
}

/// The studio's size: what the real-time path pre-filters at, so its mip 0 is the image.
pub const STUDIO_SIZE: (usize, usize) = (512, 256);
/// Largest environment width kept; larger files are box-filtered down on load.
pub const MAX_SOURCE_WIDTH: usize = 4096;

/// Direction of equirect coordinates `uv` in [0, 1]^2 (the inverse of `dir_to_equirect`).
pub fn equirect_to_dir(u: f32, v: f32) -> [f32; 3] {
    let phi = (u - 0.5) * std::f32::consts::TAU;
    let theta = v * std::f32::consts::PI;
    [theta.sin() * phi.sin(), theta.cos(), -theta.sin() * phi.cos()]
}

/// Equirect coordinates of a unit direction.
pub fn dir_to_equirect(d: [f32; 3]) -> (f32, f32) {
    let u = d[0].atan2(-d[2]) * (0.5 / std::f32::consts::PI) + 0.5;
    let v = d[1].clamp(-1.0, 1.0).acos() / std::f32::consts::PI;
    (u, v)
}

fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// A soft rectangular light on the sphere: azimuth / elevation centre and half sizes (radians).
fn softbox(d: [f32; 3], azimuth: f32, elevation: f32, half_w: f32, half_h: f32) -> f32 {
    let az = d[0].atan2(-d[2]);
    let el = d[1].clamp(-1.0, 1.0).asin();
    let mut da = (az - azimuth).abs();
    da = da.min(std::f32::consts::TAU - da);
    let de = (el - elevation).abs();
    let edge = 0.04;
    (1.0 - smoothstep(half_w - edge, half_w + edge, da)) * (1.0 - smoothstep(half_h - edge, half_h + edge, de))
}

/// The built-in studio's radiance in direction `d`: a grey room with a warm key softbox,
/// a cool fill, a top strip and a dim floor, so that metals, coats and roughness all read.
pub fn studio_radiance(d: [f32; 3]) -> [f32; 3] {
    let t = smoothstep(-0.1, 0.9, d[1]);
    let wall = [0.18 + (0.45 - 0.18) * t, 0.18 + (0.46 - 0.18) * t, 0.19 + (0.48 - 0.19) * t];
    let f = 1.0 + 0.5 * smoothstep(-1.0, -0.2, d[1]);
    let floor = [0.06 * f, 0.055 * f, 0.05 * f];
    let mut c = if d[1] < 0.0 { floor } else { wall };
    let key = softbox(d, 2.4, 0.55, 0.45, 0.3);
    let fill = softbox(d, -2.0, 0.25, 0.6, 0.35);
    let top = softbox(d, 0.6, 1.25, 0.9, 0.08);
    for (i, ch) in c.iter_mut().enumerate() {
        *ch += [9.0, 8.2, 7.0][i] * key + [1.6, 2.0, 2.6][i] * fill + 4.0 * top;
    }
    c
}

/// The studio as an equirect image, each texel its centre's radiance.
pub fn studio(width: usize, height: usize) -> Equirect {
    let mut pixels = Vec::with_capacity(width * height);
    for y in 0..height {
        for x in 0..width {
            let d = equirect_to_dir((x as f32 + 0.5) / width as f32, (y as f32 + 0.5) / height as f32);
            let c = studio_radiance(d);
            pixels.push([c[0], c[1], c[2], 1.0]);
        }
    }
    Equirect { width, height, pixels }
}

/// One level down a box-filtered mip chain (2x2 texels to one; edges clamp).
pub fn half_size(pixels: &[[f32; 4]], w: usize, h: usize) -> (Vec<[f32; 4]>, usize, usize) {
    let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
    let mut next = vec![[0.0f32; 4]; nw * nh];
    for y in 0..nh {
        for x in 0..nw {
            let mut acc = [0.0f32; 4];
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let p = pixels[(2 * y + dy).min(h - 1) * w + (2 * x + dx).min(w - 1)];
                for c in 0..4 {
                    acc[c] += p[c] * 0.25;
                }
            }
            next[y * nw + x] = acc;
        }
    }
    (next, nw, nh)
}

/// Reads an equirectangular image file as linear RGBA (see [`decode_equirect`]).
pub fn load_equirect(path: &Path) -> Result<Equirect, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    decode_equirect(&bytes, &path.display().to_string())
}

/// Decodes an equirectangular image, named `name` (its extension picks the format), as
/// linear RGBA clamped into half-float range (what a half-float texture holds), at most
/// `MAX_SOURCE_WIDTH` wide: .hdr and .exr are linear; .png and .jpg (the common dome light
/// textures) are sRGB-encoded and decoded with the sRGB transfer function.
pub fn decode_equirect(bytes: &[u8], name: &str) -> Result<Equirect, String> {
    let err = |m: String| format!("{name}: {m}");
    // A packaged file's name is `package.usdz[inner/file.png]`: the inner file's extension.
    let ext = Path::new(name.trim_end_matches(']')).extension().map(|e| e.to_string_lossy().to_ascii_lowercase());
    let ext = ext.unwrap_or_default();
    // The size from the header first: the decoders allocate from it before reading a pixel.
    let limit = |w: usize, h: usize| crate::limits::check_image_size(w as u64, h as u64).map_err(&err);
    let (w, h, mut pixels) = match ext.as_str() {
        "exr" => {
            let meta = exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(bytes), false)
                .map_err(|e| err(format!("not a readable EXR: {e}")))?;
            for header in &meta.headers {
                limit(header.layer_size.width(), header.layer_size.height())?;
            }
            use exr::prelude::{ReadChannels, ReadLayers};
            let image = exr::prelude::read()
                .no_deep_data()
                .largest_resolution_level()
                .rgba_channels(
                    |res, _| (res.0, res.1, vec![[0.0f32; 4]; res.0 * res.1]),
                    |(w, _, px): &mut (usize, usize, Vec<[f32; 4]>), pos, (r, g, b, a): (f32, f32, f32, f32)| {
                        px[pos.1 * *w + pos.0] = [r, g, b, a]
                    },
                )
                .first_valid_layer()
                .all_attributes()
                .from_buffered(std::io::Cursor::new(bytes))
                .map_err(|e| err(format!("not a readable EXR: {e}")))?;
            image.layer_data.channel_data.pixels
        }
        "hdr" | "png" | "jpg" | "jpeg" => {
            let format = image::ImageFormat::from_extension(&ext).expect("a known extension");
            let what = match format {
                image::ImageFormat::Hdr => "Radiance HDR",
                image::ImageFormat::Png => "PNG",
                _ => "JPEG",
            };
            let reader = || image::ImageReader::with_format(std::io::Cursor::new(bytes), format);
            let (w, h) = reader().into_dimensions().map_err(|e| err(format!("not a readable {what}: {e}")))?;
            limit(w as usize, h as usize)?;
            let image = reader().decode().map_err(|e| err(format!("not a readable {what}: {e}")))?.to_rgba32f();
            let (w, h) = (image.width() as usize, image.height() as usize);
            let encoded = format != image::ImageFormat::Hdr;
            let decode = |c: f32| if encoded { crate::color::srgb_to_linear(c) } else { c };
            (w, h, image.pixels().map(|p| [decode(p.0[0]), decode(p.0[1]), decode(p.0[2]), p.0[3]]).collect())
        }
        _ => return Err(err("an environment must be an equirectangular .hdr, .exr, .png or .jpg".into())),
    };
    if w < 8 || h < 4 {
        return Err(err(format!("{w}x{h} is too small for an environment")));
    }
    for p in &mut pixels {
        for c in p.iter_mut() {
            *c = if c.is_finite() { c.clamp(0.0, 65000.0) } else { 0.0 };
        }
        p[3] = 1.0;
    }
    let (mut w, mut h) = (w, h);
    while w > MAX_SOURCE_WIDTH {
        (pixels, w, h) = half_size(&pixels, w, h);
    }
    Ok(Equirect { width: w, height: h, pixels })
}

impl EnvironmentSource {
    /// The environment as an image: the studio at `STUDIO_SIZE`, the file, or 16x8 texels
    /// of the uniform colour.
    pub fn equirect(&self) -> Result<Equirect, String> {
        match self {
            EnvironmentSource::Studio => Ok(studio(STUDIO_SIZE.0, STUDIO_SIZE.1)),
            EnvironmentSource::File(p) => load_equirect(p),
            EnvironmentSource::Packaged(p) => decode_equirect(&p.bytes, &p.name),
            EnvironmentSource::Uniform(c) => {
                Ok(Equirect { width: 16, height: 8, pixels: vec![[c[0], c[1], c[2], 1.0]; 16 * 8] })
            }
            EnvironmentSource::Scaled(source, scale) => {
                let mut e = source.equirect()?;
                for p in &mut e.pixels {
                    for c in 0..3 {
                        p[c] = (p[c] * scale[c]).clamp(0.0, 65000.0);
                    }
                }
                Ok(e)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equirect_mapping_round_trips() {
        for (u, v) in [(0.1, 0.2), (0.5, 0.5), (0.9, 0.7), (0.3, 0.95)] {
            let (u2, v2) = dir_to_equirect(equirect_to_dir(u, v));
            assert!((u - u2).abs() < 1e-5 && (v - v2).abs() < 1e-5, "{u} {v} -> {u2} {v2}");
        }
    }

    #[test]
    fn the_studio_key_light_is_bright_and_the_floor_dim() {
        // The key softbox: azimuth 2.4, elevation 0.55.
        let (az, el) = (2.4f32, 0.55f32);
        let key = studio_radiance([az.sin() * el.cos(), el.sin(), -az.cos() * el.cos()]);
        assert!(key[0] > 9.0, "{key:?}");
        let floor = studio_radiance([0.0, -1.0, 0.0]);
        assert!(floor[0] < 0.1, "{floor:?}");
    }
}
