//! The environment that lights a scene: the built-in procedural studio, an
//! equirectangular image (decoded from its file by the importer, under its file-access
//! policy and limits: `lacquer_importer::environment`), or a uniform colour, as one linear
//! RGBA equirect image that every renderer (the real-time path and the reference) reads.

use std::borrow::Cow;
use std::path::PathBuf;
use std::sync::Arc;

/// Where the environment comes from.
#[derive(Clone)]
pub enum EnvironmentSource {
    /// The built-in procedural studio.
    Studio,
    /// A decoded equirectangular image and the file it came from (for messages and keys).
    Image { source: PathBuf, image: Arc<Equirect> },
    /// The same linear radiance from every direction (white furnace tests).
    Uniform([f32; 3]),
}

/// Two images are the same environment when they are the same decoded image (a renderer
/// keeps its precomputed lighting for it) of the same file.
impl PartialEq for EnvironmentSource {
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (Self::Studio, Self::Studio) => true,
            (Self::Image { source: a, image: x }, Self::Image { source: b, image: y }) => a == b && Arc::ptr_eq(x, y),
            (Self::Uniform(a), Self::Uniform(b)) => a == b,
            _ => false,
        }
    }
}

/// The file, not its texels.
impl std::fmt::Debug for EnvironmentSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Studio => f.write_str("Studio"),
            Self::Image { source, image } => write!(f, "Image({}, {}x{})", source.display(), image.width, image.height),
            Self::Uniform(c) => write!(f, "Uniform({c:?})"),
        }
    }
}

/// The environment an asset asks for (a USD dome light), as the importer found it (its
/// texture already checked against the asset's file-access policy); decoded when it is
/// rendered (`lacquer_importer::environment::decode_asset_environment`).
#[derive(Clone, Debug, PartialEq)]
pub struct AssetEnvironment {
    /// The latlong texture; None: UsdLux's untextured dome, `scale` from every direction.
    pub texture: Option<EnvironmentImage>,
    /// Its radiance multiplied per channel (a dome light's intensity x 2^exposure x colour).
    pub scale: [f32; 3],
}

/// Where an asset's environment texture is.
#[derive(Clone, Debug, PartialEq)]
pub enum EnvironmentImage {
    /// A file: .hdr or .exr (linear), .png or .jpg (sRGB-encoded).
    File(PathBuf),
    /// An image's bytes inside a package (a dome light's texture in a .usdz).
    Packaged(PackagedImage),
}

/// An image's bytes and the name it had (`package.usdz[inner/file.png]`: the inner
/// file's extension picks the decoder).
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

impl AssetEnvironment {
    /// In words, for `inspect`: the texture (or "uniform") and the scale when it is not 1.
    pub fn text(&self) -> String {
        let s = self.scale;
        match &self.texture {
            None => format!("uniform ({}, {}, {})", s[0], s[1], s[2]),
            Some(t) => {
                let name = match t {
                    EnvironmentImage::File(p) => p.display().to_string(),
                    EnvironmentImage::Packaged(p) => p.name.clone(),
                };
                if s == [1.0; 3] {
                    name
                } else {
                    format!("{name} x ({}, {}, {})", s[0], s[1], s[2])
                }
            }
        }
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
fn softbox((az, el): (f32, f32), azimuth: f32, elevation: f32, half_w: f32, half_h: f32) -> f32 {
    let mut da = (az - azimuth).abs();
    da = da.min(std::f32::consts::TAU - da);
    let de = (el - elevation).abs();
    let edge = 0.04;
    (1.0 - smoothstep(half_w - edge, half_w + edge, da)) * (1.0 - smoothstep(half_h - edge, half_h + edge, de))
}

/// The built-in studio's radiance in direction `d`: a grey room with a warm key softbox,
/// a cool fill, a top strip and a dim floor, so that metals, coats and roughness all read.
pub fn studio_radiance(d: [f32; 3]) -> [f32; 3] {
    let y = d[1].clamp(-1.0, 1.0);
    studio_radiance_at(y, (d[0].atan2(-d[2]), y.asin()))
}

/// [`studio_radiance`] of the direction with height `y` and (azimuth, elevation) `angles`.
fn studio_radiance_at(y: f32, angles: (f32, f32)) -> [f32; 3] {
    let t = smoothstep(-0.1, 0.9, y);
    let wall = [0.18 + (0.45 - 0.18) * t, 0.18 + (0.46 - 0.18) * t, 0.19 + (0.48 - 0.19) * t];
    let f = 1.0 + 0.5 * smoothstep(-1.0, -0.2, y);
    let floor = [0.06 * f, 0.055 * f, 0.05 * f];
    let mut c = if y < 0.0 { floor } else { wall };
    let key = softbox(angles, 2.4, 0.55, 0.45, 0.3);
    let fill = softbox(angles, -2.0, 0.25, 0.6, 0.35);
    let top = softbox(angles, 0.6, 1.25, 0.9, 0.08);
    for (i, ch) in c.iter_mut().enumerate() {
        *ch += [9.0, 8.2, 7.0][i] * key + [1.6, 2.0, 2.6][i] * fill + 4.0 * top;
    }
    c
}

/// The studio as an equirect image, each texel its centre's radiance. A texel's azimuth is
/// its column's phi and its elevation its row's pi/2 - theta (what `studio_radiance` finds
/// from the direction with atan2 and asin), so the image, built at every start, takes its
/// angles per column and per row.
pub fn studio(width: usize, height: usize) -> Equirect {
    let azimuth: Vec<f32> = (0..width).map(|x| ((x as f32 + 0.5) / width as f32 - 0.5) * std::f32::consts::TAU).collect();
    let mut pixels = Vec::with_capacity(width * height);
    for y in 0..height {
        let theta = (y as f32 + 0.5) / height as f32 * std::f32::consts::PI;
        let (up, elevation) = (theta.cos(), std::f32::consts::FRAC_PI_2 - theta);
        for &az in &azimuth {
            let c = studio_radiance_at(up, (az, elevation));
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

/// The smallest environment image accepted.
pub const MIN_SIZE: (usize, usize) = (8, 4);

/// A decoded image as an environment: clamped into half-float range (what a half-float
/// texture holds; NaN and negative to 0), alpha 1, box-filtered down to at most
/// `MAX_SOURCE_WIDTH` wide; refused under `MIN_SIZE`.
pub fn equirect_from_pixels(width: usize, height: usize, mut pixels: Vec<[f32; 4]>) -> Result<Equirect, String> {
    if width < MIN_SIZE.0 || height < MIN_SIZE.1 {
        return Err(format!("{width}x{height} is too small for an environment"));
    }
    for p in &mut pixels {
        for c in p.iter_mut() {
            *c = if c.is_finite() { c.clamp(0.0, 65000.0) } else { 0.0 };
        }
        p[3] = 1.0;
    }
    let (mut w, mut h) = (width, height);
    while w > MAX_SOURCE_WIDTH {
        (pixels, w, h) = half_size(&pixels, w, h);
    }
    Ok(Equirect { width: w, height: h, pixels })
}

impl EnvironmentSource {
    /// The environment as an image: the studio at `STUDIO_SIZE`, the decoded image, or 16x8
    /// texels of the uniform colour.
    pub fn equirect(&self) -> Cow<'_, Equirect> {
        match self {
            EnvironmentSource::Studio => Cow::Owned(studio(STUDIO_SIZE.0, STUDIO_SIZE.1)),
            EnvironmentSource::Image { image, .. } => Cow::Borrowed(image),
            EnvironmentSource::Uniform(c) => {
                Cow::Owned(Equirect { width: 16, height: 8, pixels: vec![[c[0], c[1], c[2], 1.0]; 16 * 8] })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The studio image's per-row and per-column angles give every texel the radiance of
    /// its centre's direction, as `studio_radiance` computes it from the direction.
    #[test]
    fn the_studio_image_is_the_radiance_of_its_texel_centres() {
        let (w, h) = STUDIO_SIZE;
        let image = studio(w, h);
        let mut worst = 0.0f32;
        for y in 0..h {
            for x in 0..w {
                let d = equirect_to_dir((x as f32 + 0.5) / w as f32, (y as f32 + 0.5) / h as f32);
                let want = studio_radiance(d);
                let got = image.pixels[y * w + x];
                for c in 0..3 {
                    worst = worst.max((got[c] - want[c]).abs() / want[c].max(1e-3));
                }
            }
        }
        assert!(worst < 1e-3, "largest relative difference {worst}");
    }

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
