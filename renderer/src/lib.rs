//! The renderer: a headless wgpu device, image-based lighting computed once per
//! environment on the GPU, one pipeline per distinct compiled material, turntable frames
//! read back as linear half-float RGBA, and EXR output.

mod aov;
mod device;
pub mod exr_out;
mod frame;
mod ibl;
mod pipeline_cache;
mod scene_gpu;
mod timing;

pub use aov::{AovPlanes, Aovs};
pub use device::{PassTime, Renderer};
pub use frame::{Frame, TurntableError};
pub use ibl::IblSettings;
pub use lacquer_schema::camera::{turntable_view, View};
pub use lacquer_schema::environment::EnvironmentSource;
pub use scene_gpu::{texture_gpu_bytes, GpuScene};
pub use timing::{FrameTime, TIMING_SAMPLES};

/// Colour target format: half float blends and resolves on every adapter.
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// The shadow map's.
pub const SHADOW_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// The shadow map's side for frames of `size` unless set (`Renderer::set_shadow_map_size`):
/// twice the frame's longer side, a power of two from 512 to 4096 (the map frames the
/// scene's bounding sphere, as the orbit's frame does, so about two texels per pixel).
pub fn shadow_map_size_for((w, h): (u32, u32)) -> u32 {
    (2 * w.max(h)).next_power_of_two().clamp(512, 4096)
}
pub const MSAA_SAMPLES: u32 = 4;

/// What is drawn behind the scene.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Background {
    /// The environment slightly blurred (its first pre-filtered mip), so the backdrop
    /// does not compete with the asset.
    #[default]
    Backdrop,
    /// The environment itself, sharp: what the reference renderer sees, for measuring.
    Environment,
    /// Nothing: a holdout. The frame is premultiplied, alpha the coverage (opaque and
    /// refracting surfaces 1, blended ones what they do not let through), so it
    /// composites over anything: colour + (1 - alpha) x behind.
    Transparent,
    /// A solid linear RGB colour, alpha 1.
    Solid([f32; 3]),
}

impl Background {
    /// The pre-filtered environment's mip the background shader reads.
    pub(crate) fn lod(self) -> f64 {
        match self {
            Background::Backdrop => 1.0,
            _ => 0.0,
        }
    }

    /// The environment is drawn behind the scene (else the frame is cleared to `clear`).
    pub(crate) fn draws_environment(self) -> bool {
        matches!(self, Background::Backdrop | Background::Environment)
    }

    /// What the frame is cleared to before the scene is drawn.
    pub(crate) fn clear(self) -> wgpu::Color {
        match self {
            Background::Transparent => wgpu::Color::TRANSPARENT,
            Background::Solid([r, g, b]) => wgpu::Color { r: r.into(), g: g.into(), b: b.into(), a: 1.0 },
            Background::Backdrop | Background::Environment => wgpu::Color::BLACK,
        }
    }
}

/// Samples per pixel a frame may take: 1 or 4, the counts every WebGPU device draws.
pub fn check_samples(samples: u32) -> Result<(), String> {
    match samples {
        1 | 4 => Ok(()),
        _ => Err(format!("{samples} samples per pixel: 1 or 4 (what every device draws)")),
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("{0}")]
    NoAdapter(String),
    #[error("could not create a device on {adapter}: {message}")]
    Device { adapter: String, message: String },
    #[error("{0}")]
    Environment(String),
    #[error("GPU error: {0}")]
    Gpu(String),
    /// The device did not finish a frame within the read-back timeout: hung, or far
    /// slower than the timeout allows.
    #[error("the GPU did not finish the {what} within {seconds} s ({flag} raises it); the device may be hung", flag = lacquer_schema::limits::GPU_TIMEOUT_FLAG)]
    Timeout { what: String, seconds: f64 },
    #[error("{0}")]
    Scene(String),
}
