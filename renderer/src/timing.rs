//! Full-screen frame time of a material, as the talk's table measures its shaders: one
//! quad covering the frame, shaded by the material, timed on the device.

use lacquer_compiler::CompiledScene;
use lacquer_schema::{Instance, Mesh, Scene, IDENTITY};

use crate::{RenderError, Renderer, View};

/// How long a frame took, and how it was measured.
#[derive(Clone, Copy, Debug)]
pub struct FrameTime {
    pub ms: f64,
    /// GPU timestamps around the render passes; false: wall clock from submission to
    /// read-back (the device has no timestamp queries).
    pub gpu_timestamps: bool,
}

/// A quad in clip space (the view is the identity) facing the camera at +Z; the
/// environment background is not drawn under it, so the time is the material's.
fn fullscreen_quad(material: Option<usize>) -> Mesh {
    Mesh {
        name: "full-screen quad".into(),
        positions: vec![[-1.0, -1.0, 0.5], [1.0, -1.0, 0.5], [1.0, 1.0, 0.5], [-1.0, 1.0, 0.5]],
        normals: vec![[0.0, 0.0, 1.0]; 4],
        uv0: vec![[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]],
        tangents: Some(vec![[1.0, 0.0, 0.0, 1.0]; 4]),
        indices: vec![0, 1, 2, 0, 2, 3],
        material,
        ..Default::default()
    }
}

/// Samples per pixel of a full-screen timing, by default: one. A quad over the whole
/// frame has no edge for multisampling to smooth, so four samples would only add a cost
/// every material shares: four samples of colour and depth kept per pixel, and the
/// resolve (on lavapipe, about 60 ms of a 1920x1080 frame). The talk's column is
/// "fullscreen render time" without a sample count; it too kept a fixed pass apart.
pub const TIMING_SAMPLES: u32 = 1;

impl Renderer {
    /// A scene whose every pixel is shaded by `material` of `scene` (None: the default
    /// material), for `frame_time` at `samples` per pixel; `compiled` is `scene`'s
    /// materials compiled with `multisampled` set to `samples > 1`. Upload it once and
    /// time it at every size.
    pub fn fullscreen_scene(
        &self,
        scene: &Scene,
        compiled: &CompiledScene,
        material: Option<usize>,
        samples: u32,
    ) -> Result<crate::GpuScene, RenderError> {
        let quad = Scene {
            source: format!("{} (full-screen)", scene.source),
            meshes: vec![fullscreen_quad(material)],
            instances: vec![Instance { mesh: 0, transform: IDENTITY }],
            materials: scene.materials.clone(),
            textures: scene.textures.clone(),
            lights: scene.lights.clone(),
            ..Default::default()
        };
        // The material alone: no AOV pass in its time.
        let mut gpu = self.upload_scene_for(&quad, compiled, samples, Default::default())?;
        gpu.view_override = Some(View {
            view_proj: glam::Mat4::IDENTITY,
            world_to_camera: glam::Mat4::IDENTITY,
            position: glam::Vec3::new(0.0, 0.0, 2.0),
            projection_y_scale: 1.0,
        });
        Ok(gpu)
    }

    /// The mean time of `frames` frames of `scene` (a `fullscreen_scene`) at `size`, after
    /// one warm-up frame.
    pub fn frame_time(&self, gpu: &crate::GpuScene, size: (u32, u32), frames: u32) -> Result<FrameTime, RenderError> {
        let frames = frames.max(1);
        self.render_frame(gpu, size, 0, 1)?;
        self.take_pass_times();
        let start = std::time::Instant::now();
        self.render_turntable(gpu, size, 1, 0..=frames - 1, |_, _| Ok::<(), ()>(())).map_err(|e| match e {
            crate::TurntableError::Render(e) => e,
            crate::TurntableError::Sink(()) => RenderError::Gpu("unreachable".into()),
        })?;
        let wall_ms = start.elapsed().as_secs_f64() * 1e3 / frames as f64;
        let passes = self.take_pass_times();
        Ok(if passes.is_empty() {
            FrameTime { ms: wall_ms, gpu_timestamps: false }
        } else {
            FrameTime { ms: passes.iter().map(|p| p.mean_ms()).sum(), gpu_timestamps: true }
        })
    }
}
