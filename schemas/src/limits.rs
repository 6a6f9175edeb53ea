//! The resource limits, in one place: each with its default and the flag that sets it on
//! every command that reads assets (docs/security.md lists them), carried in [`Limits`].
//! The image size limits are what every decoder checks from a header before it allocates
//! (a header can claim any size, and decoders allocate from it before reading a pixel).

/// Punctual lights a scene can hold: the shader's light array (`lacquer_compiler::interface`),
/// the most `--max-lights` allows; beyond `Limits::max_lights` the strongest are kept with
/// a warning (`lights-dropped`).
pub const MAX_LIGHTS: usize = 16;

/// The limits a user can raise or lower.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Bytes read from one file an asset names (a buffer, an image, a native texture), from
    /// a data URI, or from the asset file itself (`--max-buffer-bytes`).
    pub max_buffer_bytes: u64,
    /// Elements in one accessor, with or without a buffer view (one without is zeros the
    /// importer allocates) (`--max-accessor-elements`).
    pub max_accessor_elements: u64,
    /// Decoded texture memory of one asset, summed over its images: 4 bytes a pixel for an
    /// 8-bit image's codes, 16 (RGBA f32) for an image decoded to floats, and 16 more for an
    /// 8-bit image converted to floats for a colour space the GPU cannot decode
    /// (`--max-texture-memory`).
    pub max_texture_bytes: u64,
    /// The largest frame `render` draws, in pixels on a side (`--max-frame-size`).
    pub max_frame_size: u32,
    /// The largest width or height an image's header may declare (textures, USD textures,
    /// `--env`, dome textures), checked before decoding (`--max-image-side`).
    pub max_image_side: u64,
    /// The most pixels an image's header may declare (`--max-image-pixels`).
    pub max_image_pixels: u64,
    /// Punctual lights a scene keeps, the strongest (`--max-lights`, 1 to [`MAX_LIGHTS`]).
    pub max_lights: usize,
}

impl Limits {
    pub const DEFAULT: Limits = Limits {
        max_buffer_bytes: 2 << 30,
        max_accessor_elements: 1 << 28,
        max_texture_bytes: 8 << 30,
        max_frame_size: 16384,
        max_image_side: 16384,
        // 1 GiB as the RGBA f32 texels an image may be decoded to.
        max_image_pixels: 1 << 26,
        max_lights: MAX_LIGHTS,
    };

    /// Whether an image of `width` x `height` (from its header) may be decoded: a header
    /// declaring no pixels is broken ([`ImageSize::Empty`]), one over a limit is refused
    /// ([`ImageSize::Over`], naming the limit and the flag that raises it).
    pub fn check_image_size(&self, width: u64, height: u64) -> Result<(), ImageSize> {
        if width == 0 || height == 0 {
            return Err(ImageSize::Empty(format!("its header declares {width}x{height} pixels")));
        }
        let side = self.max_image_side;
        if width > side || height > side {
            return Err(ImageSize::Over(OverLimit {
                flag: MAX_IMAGE_SIDE_FLAG,
                message: format!(
                    "its header declares {width}x{height} pixels, over the limit of {side} on a side ({MAX_IMAGE_SIDE_FLAG} raises it; refused before decoding)"
                ),
            }));
        }
        let pixels = self.max_image_pixels;
        if width.saturating_mul(height) > pixels {
            return Err(ImageSize::Over(OverLimit {
                flag: MAX_IMAGE_PIXELS_FLAG,
                message: format!(
                    "its header declares {width}x{height} pixels, over the limit of {pixels} pixels ({MAX_IMAGE_PIXELS_FLAG} raises it; refused before decoding)"
                ),
            }));
        }
        Ok(())
    }
}

/// An input refused for exceeding a resource limit: `message` says what and which limit,
/// `flag` is the flag that raises it. A refusal, not a broken file: every format makes it
/// the import's failure (exit 3), never a warning and a fallback.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct OverLimit {
    pub flag: &'static str,
    pub message: String,
}

impl std::fmt::Display for OverLimit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

/// Why [`Limits::check_image_size`] will not let an image be decoded.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ImageSize {
    /// The header declares no pixels: a broken file.
    Empty(String),
    /// The header declares more than a limit allows: refused.
    Over(OverLimit),
}

impl std::fmt::Display for ImageSize {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ImageSize::Empty(m) => f.write_str(m),
            ImageSize::Over(o) => o.fmt(f),
        }
    }
}

impl Default for Limits {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The flags, as the messages name them.
pub const MAX_BUFFER_BYTES_FLAG: &str = "--max-buffer-bytes";
pub const MAX_ACCESSOR_ELEMENTS_FLAG: &str = "--max-accessor-elements";
pub const MAX_TEXTURE_MEMORY_FLAG: &str = "--max-texture-memory";
pub const MAX_FRAME_SIZE_FLAG: &str = "--max-frame-size";
pub const MAX_IMAGE_SIDE_FLAG: &str = "--max-image-side";
pub const MAX_IMAGE_PIXELS_FLAG: &str = "--max-image-pixels";
pub const MAX_LIGHTS_FLAG: &str = "--max-lights";
pub const GPU_TIMEOUT_FLAG: &str = "--gpu-timeout";

/// How long the renderer waits for the GPU to finish a frame it reads back
/// (`--gpu-timeout`): far over any frame lavapipe draws (the first frame's wait includes
/// the environment's precomputation), far under a farm task's patience. Past it the render
/// is exit 4 instead of a task that never ends on a hung device.
pub const DEFAULT_GPU_TIMEOUT_SECONDS: u64 = 120;

/// The strongest `max` of `lights` (by the largest colour channel times the intensity, each
/// light's own unit), in their order; how many were dropped.
pub fn keep_strongest_lights(lights: &mut Vec<crate::Light>, max: usize) -> usize {
    if lights.len() <= max {
        return 0;
    }
    let strength = |l: &crate::Light| {
        let s = l.color.iter().copied().fold(0.0f32, f32::max) * l.intensity;
        if s.is_finite() {
            s
        } else {
            0.0
        }
    };
    let mut order: Vec<usize> = (0..lights.len()).collect();
    order.sort_by(|&a, &b| strength(&lights[b]).total_cmp(&strength(&lights[a])).then(a.cmp(&b)));
    let mut keep = vec![false; lights.len()];
    for &i in &order[..max] {
        keep[i] = true;
    }
    let dropped = lights.len() - max;
    let mut i = 0;
    lights.retain(|_| {
        i += 1;
        keep[i - 1]
    });
    dropped
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_strongest_lights_are_kept_in_their_order() {
        let light = |i: f32| crate::Light::directional([0.0, -1.0, 0.0], [1.0, 1.0, 1.0], i);
        let mut lights: Vec<_> = [5.0, 1.0, 9.0, 3.0, 7.0].into_iter().map(light).collect();
        assert_eq!(keep_strongest_lights(&mut lights, 3), 2);
        assert_eq!(lights.iter().map(|l| l.intensity).collect::<Vec<_>>(), [5.0, 9.0, 7.0]);
        assert_eq!(keep_strongest_lights(&mut lights, 3), 0);
    }

    #[test]
    fn sizes_at_and_over_the_limits() {
        let d = Limits::DEFAULT;
        assert!(d.check_image_size(16384, 4096).is_ok());
        assert!(d.check_image_size(8192, 8192).is_ok());
        let over = |e: ImageSize| match e {
            ImageSize::Over(o) => o,
            ImageSize::Empty(m) => panic!("not a refusal: {m}"),
        };
        let e = over(d.check_image_size(16385, 1).unwrap_err());
        assert!(e.message.contains("16384 on a side") && e.flag == MAX_IMAGE_SIDE_FLAG, "{e}");
        assert!(e.message.contains(e.flag), "{e}");
        let e = over(d.check_image_size(16384, 8192).unwrap_err());
        assert!(e.message.contains("67108864 pixels") && e.flag == MAX_IMAGE_PIXELS_FLAG, "{e}");
        assert!(matches!(d.check_image_size(0, 5), Err(ImageSize::Empty(_))));
        assert!(d.check_image_size(u32::MAX as u64, u32::MAX as u64).is_err());
        assert!(d.check_image_size(u64::MAX, 1).is_err());
        // Lowered: a 4x4 image is over a side of 3 and over 15 pixels, not over 16.
        let low = Limits { max_image_side: 3, ..d };
        assert!(low.check_image_size(4, 4).unwrap_err().to_string().contains("over the limit of 3 on a side"));
        let low = Limits { max_image_pixels: 15, ..d };
        assert!(low.check_image_size(4, 4).unwrap_err().to_string().contains("over the limit of 15 pixels"));
        assert!(Limits { max_image_pixels: 16, ..d }.check_image_size(4, 4).is_ok());
    }
}
