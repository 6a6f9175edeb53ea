//! The renderer: a headless wgpu device, image-based lighting computed once per
//! environment on the GPU, one pipeline per distinct compiled material, turntable frames
//! read back as linear half-float RGBA, and EXR output.

mod aov;
mod camera;
mod device;
pub mod exr_out;
mod frame;
mod ibl;
mod pipeline_cache;
mod scene_gpu;
mod timing;

use std::path::PathBuf;

pub use aov::{AovPlanes, Aovs};
pub use camera::{turntable_view, View};
pub use device::{PassTime, Renderer};
pub use frame::{Frame, TurntableError};
pub use scene_gpu::GpuScene;
pub use timing::{FrameTime, TIMING_SAMPLES};

/// Colour target format: half float blends and resolves on every adapter.
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
pub const MSAA_SAMPLES: u32 = 4;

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
    #[error("{0}")]
    Scene(String),
}

#[derive(Clone, Debug, PartialEq)]
pub enum EnvironmentSource {
    /// The built-in procedural studio.
    Studio,
    /// An equirectangular .hdr or .exr.
    File(PathBuf),
    /// The same linear radiance from every direction (white furnace tests).
    Uniform([f32; 3]),
}

/// One level down a box-filtered mip chain (2x2 texels to one; edges clamp).
pub(crate) fn half_size(pixels: &[[f32; 4]], w: usize, h: usize) -> (Vec<[f32; 4]>, usize, usize) {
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
