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
pub const MSAA_SAMPLES: u32 = 4;

/// What is drawn behind the scene.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Background {
    /// The environment slightly blurred (its first pre-filtered mip), so the backdrop
    /// does not compete with the asset.
    #[default]
    Backdrop,
    /// The environment itself, sharp: what the reference renderer sees, for measuring.
    Environment,
}

impl Background {
    /// The pre-filtered environment's mip the background shader reads.
    pub(crate) fn lod(self) -> f64 {
        match self {
            Background::Backdrop => 1.0,
            Background::Environment => 0.0,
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
