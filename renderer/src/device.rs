//! Adapter selection and the device; the renderer's public entry point.

use std::collections::HashMap;

use wgpu::{Backends, DeviceType};

use crate::ibl::Ibl;
use crate::{EnvironmentSource, RenderError};

/// Film IOR bits, LUT width, height -> the LUT and its sampler.
type ThinFilmLuts = std::collections::HashMap<(u32, u32, u32), (wgpu::TextureView, wgpu::Sampler)>;

pub struct Renderer {
    pub(crate) device: wgpu::Device,
    pub(crate) queue: wgpu::Queue,
    pub(crate) info: wgpu::AdapterInfo,
    pub(crate) ibl: Option<(EnvironmentSource, Ibl)>,
    pub(crate) layouts: crate::scene_gpu::Layouts,
    /// Validation errors outside an error scope, collected instead of panicking.
    errors: std::sync::Arc<std::sync::Mutex<Vec<String>>>,
    /// Thin-film LUTs and their samplers by film IOR (bits) and size, built once per process.
    pub(crate) thin_film_luts: std::sync::Mutex<ThinFilmLuts>,
    /// Compute kernels: IBL precomputation and the opaque scene's mip chain.
    pub(crate) kernels: crate::ibl::Kernels,
    /// Lights a scene without punctual lights of its own (the built-in one by default;
    /// none: the environment alone).
    pub(crate) default_light: bool,
    /// The AOVs scenes uploaded from now on also render.
    pub(crate) aovs: crate::Aovs,
    /// What scenes uploaded from now on draw behind them.
    pub(crate) background: crate::Background,
    /// What the environment's lighting is precomputed with.
    pub(crate) ibl_settings: crate::IblSettings,
    /// Texels (thickness, cos) of the thin-film LUTs built from now on.
    pub(crate) thin_film_lut_size: (u32, u32),
    /// The shadow map's side (None: `shadow_map_size_for` the frame).
    pub(crate) shadow_map_size: Option<u32>,
    /// GPU time per render pass, summed over the frames read back since the last
    /// `take_pass_times` (empty without timestamp queries).
    pub(crate) pass_times: std::sync::Mutex<Vec<PassTime>>,
    /// wgpu's pipeline cache and the file it is kept in (`use_pipeline_cache`).
    pub(crate) pipeline_cache: Option<(wgpu::PipelineCache, std::path::PathBuf)>,
    /// The longest wait for a frame's read-back (`set_gpu_timeout`).
    pub(crate) gpu_timeout: std::time::Duration,
    /// Every material pipeline built, by variant, samples per pixel and AOVs: a batch's
    /// assets share them (the layouts are the renderer's, so any scene can bind them).
    pub(crate) material_pipelines: std::sync::Mutex<HashMap<MaterialPipelineKey, MaterialPipeline>>,
    /// The shadow pass's two pipelines (back faces culled, double-sided), built for the first
    /// scene that casts shadows and shared by every later one, as the material pipelines are.
    pub(crate) shadow_pipelines: std::sync::Mutex<Option<[wgpu::RenderPipeline; 2]>>,
}

/// `CompiledMaterial::variant`, samples per pixel, AOVs.
pub(crate) type MaterialPipelineKey = (u64, u32, crate::Aovs);

/// A material variant's pipeline, its material group layout (None: it binds none) and its AOV
/// pipeline (when the AOVs are rendered).
#[derive(Clone)]
pub(crate) struct MaterialPipeline {
    pub pipeline: wgpu::RenderPipeline,
    pub layout: Option<wgpu::BindGroupLayout>,
    pub aov: Option<wgpu::RenderPipeline>,
}

/// The GPU time of one render pass (or the work between two), over several frames.
#[derive(Clone, Debug, PartialEq)]
pub struct PassTime {
    pub pass: &'static str,
    pub frames: u32,
    pub total_ms: f64,
}

impl PassTime {
    pub fn mean_ms(&self) -> f64 {
        self.total_ms / self.frames.max(1) as f64
    }
}

const INSTALL_HINT: &str = "on a machine without a GPU install Mesa's lavapipe (Vulkan on the CPU): \
     `apt-get install mesa-vulkan-drivers libvulkan1`";

fn describe(info: &wgpu::AdapterInfo) -> String {
    format!("{} ({:?}, {:?}, driver {} {})", info.name, info.backend, info.device_type, info.driver, info.driver_info)
        .replace(" )", ")")
}

fn preference(t: DeviceType) -> u8 {
    match t {
        DeviceType::DiscreteGpu => 0,
        DeviceType::IntegratedGpu => 1,
        DeviceType::VirtualGpu => 2,
        DeviceType::Other => 3,
        DeviceType::Cpu => 4,
    }
}

/// Does `wanted` (a backend name or a substring of the adapter's name) pick this adapter?
fn matches(info: &wgpu::AdapterInfo, wanted: &str) -> bool {
    let w = wanted.to_ascii_lowercase();
    let backend = format!("{:?}", info.backend).to_ascii_lowercase();
    backend == w || info.name.to_ascii_lowercase().contains(&w)
}

impl Renderer {
    /// Opens the preferred adapter (a discrete GPU first, a CPU adapter last) or the one
    /// `adapter` names.
    pub fn new(adapter: Option<&str>) -> Result<Self, RenderError> {
        // GL only when asked for: probing it without a display is noisy and it is the
        // least capable backend. WGPU_BACKEND still overrides.
        let wants_gl = adapter.is_some_and(|a| a.eq_ignore_ascii_case("gl"));
        let backends = if wants_gl { Backends::GL } else { Backends::PRIMARY };
        let instance = wgpu::Instance::new(
            wgpu::InstanceDescriptor { backends, ..wgpu::InstanceDescriptor::new_without_display_handle() }.with_env(),
        );
        let mut adapters = pollster::block_on(instance.enumerate_adapters(Backends::all()));
        let found: Vec<String> = adapters.iter().map(|a| describe(&a.get_info())).collect();
        adapters.retain(|a| adapter.is_none_or(|w| matches(&a.get_info(), w)));
        adapters.sort_by_key(|a| {
            let info = a.get_info();
            // Vulkan first among equals: it is the backend the goldens are made on.
            (preference(info.device_type), info.backend != wgpu::Backend::Vulkan)
        });
        let Some(chosen) = adapters.into_iter().next() else {
            let looked_for = match adapter {
                Some(w) => format!("an adapter matching `{w}`"),
                None => "any Vulkan, Metal, DX12 or GL adapter".to_string(),
            };
            let list = if found.is_empty() { "none".to_string() } else { found.join("; ") };
            return Err(RenderError::NoAdapter(format!(
                "no GPU adapter: looked for {looked_for}; found: {list}; {INSTALL_HINT}"
            )));
        };
        let info = chosen.get_info();
        let (device, queue) = pollster::block_on(chosen.request_device(&wgpu::DeviceDescriptor {
            label: Some("lacquer"),
            // Dual-source blending is the coloured-glass path; without it the compiler
            // falls back to scalar blending.
            // Timestamp queries, where the adapter has them, time each render pass.
            // A pipeline cache, where the backend has one, is kept between runs.
            required_features: chosen.features()
                & (wgpu::Features::DUAL_SOURCE_BLENDING | wgpu::Features::TIMESTAMP_QUERY | wgpu::Features::PIPELINE_CACHE),
            required_limits: wgpu::Limits::default().using_resolution(chosen.limits()),
            ..Default::default()
        }))
        .map_err(|e| RenderError::Device { adapter: describe(&info), message: e.to_string() })?;
        let errors = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let sink = errors.clone();
        device.on_uncaptured_error(std::sync::Arc::new(move |e: wgpu::Error| {
            if let Ok(mut v) = sink.lock() {
                v.push(e.to_string());
            }
        }));
        let layouts = crate::scene_gpu::Layouts::new(&device);
        let kernels = crate::ibl::Kernels::new(&device);
        Ok(Self {
            device,
            queue,
            info,
            ibl: None,
            layouts,
            errors,
            thin_film_luts: Default::default(),
            kernels,
            default_light: true,
            aovs: Default::default(),
            background: Default::default(),
            ibl_settings: Default::default(),
            thin_film_lut_size: (
                lacquer_compiler::thin_film::DEFAULT_LUT_WIDTH,
                lacquer_compiler::thin_film::DEFAULT_LUT_HEIGHT,
            ),
            shadow_map_size: None,
            pass_times: Default::default(),
            pipeline_cache: None,
            gpu_timeout: std::time::Duration::from_secs(lacquer_schema::limits::DEFAULT_GPU_TIMEOUT_SECONDS),
            material_pipelines: Default::default(),
            shadow_pipelines: Default::default(),
        })
    }

    /// What the compiler may use on this device for `scene`: a scene lit by no
    /// punctual light needs no light loop.
    pub fn compile_options(&self, scene: &lacquer_schema::Scene) -> lacquer_compiler::CompileOptions {
        lacquer_compiler::CompileOptions {
            dual_source_blending: self.device.features().contains(wgpu::Features::DUAL_SOURCE_BLENDING),
            multisampled: crate::MSAA_SAMPLES > 1,
            aovs: self.aovs.any(),
            ..Default::default()
        }
        .with_lights_of(scene, self.default_light)
    }

    /// Timestamp queries are there: `take_pass_times` reports GPU time per pass.
    pub fn has_timestamps(&self) -> bool {
        self.device.features().contains(wgpu::Features::TIMESTAMP_QUERY)
    }

    /// The passes run since the last call, each with its GPU time, in the order they run.
    pub fn take_pass_times(&self) -> Vec<PassTime> {
        std::mem::take(&mut *self.pass_times.lock().unwrap_or_else(|p| p.into_inner()))
    }

    pub(crate) fn add_pass_time(&self, pass: &'static str, ms: f64) {
        let mut times = self.pass_times.lock().unwrap_or_else(|p| p.into_inner());
        match times.iter_mut().find(|t| t.pass == pass) {
            Some(t) => {
                t.frames += 1;
                t.total_ms += ms;
            }
            None => times.push(PassTime { pass, frames: 1, total_ms: ms }),
        }
    }

    /// The AOVs the scenes uploaded from now on render next to the beauty (none by
    /// default: then no AOV pass runs and nothing is read back for them).
    pub fn set_aovs(&mut self, aovs: crate::Aovs) {
        self.aovs = aovs;
    }

    /// What the scenes uploaded from now on draw behind them (the blurred backdrop by default).
    pub fn set_background(&mut self, background: crate::Background) {
        self.background = background;
    }

    /// The quality of the image-based lighting's precomputation; the next
    /// `set_environment` recomputes it when it changed.
    pub fn set_ibl_settings(&mut self, settings: crate::IblSettings) {
        self.ibl_settings = settings;
    }

    /// Texels (thickness, cos theta) of the thin-film LUTs built from now on.
    pub fn set_thin_film_lut_size(&mut self, size: (u32, u32)) {
        self.thin_film_lut_size = size;
    }

    /// The shadow map's side in texels for frames rendered from now on (None: twice the
    /// frame's, `shadow_map_size_for`), at most the device's largest texture.
    pub fn set_shadow_map_size(&mut self, size: Option<u32>) {
        self.shadow_map_size = size;
    }

    /// The shadow map's side for frames of `size`.
    pub(crate) fn shadow_map_side(&self, size: (u32, u32)) -> u32 {
        self.shadow_map_size
            .unwrap_or_else(|| crate::shadow_map_size_for(size))
            .clamp(1, self.device.limits().max_texture_dimension_2d)
    }

    /// The longest the renderer waits for the GPU to finish a frame it reads back; past
    /// it the render fails (`RenderError::Timeout`) instead of waiting for a hung device
    /// for ever.
    pub fn set_gpu_timeout(&mut self, timeout: std::time::Duration) {
        self.gpu_timeout = timeout;
    }

    /// Drops the material and shadow pipelines kept for later scenes: the next upload builds its own
    /// (what a benchmark of pipeline creation measures).
    pub fn forget_pipelines(&self) {
        self.material_pipelines.lock().unwrap().clear();
        *self.shadow_pipelines.lock().unwrap() = None;
    }

    /// Whether a scene without punctual lights gets the built-in directional light (the
    /// default) or is lit by the environment alone.
    pub fn set_default_light(&mut self, on: bool) {
        self.default_light = on;
    }

    /// The adapter in words: name, backend, type and driver.
    pub fn adapter_description(&self) -> String {
        describe(&self.info)
    }

    /// Loads (or builds) the environment and precomputes its lighting; a second call
    /// with the same source reuses what was computed.
    pub fn set_environment(&mut self, source: &EnvironmentSource) -> Result<(), RenderError> {
        if self.ibl.as_ref().is_some_and(|(s, ibl)| s == source && ibl.requested == self.ibl_settings) {
            return Ok(());
        }
        let ibl = crate::ibl::Ibl::new(self, source, self.ibl_settings)?;
        self.ibl = Some((source.clone(), ibl));
        Ok(())
    }

    /// Fails with every validation error wgpu reported since the last call.
    pub(crate) fn take_errors(&self, what: &str) -> Result<(), RenderError> {
        let errors = std::mem::take(&mut *self.errors.lock().unwrap_or_else(|p| p.into_inner()));
        if errors.is_empty() {
            Ok(())
        } else {
            Err(RenderError::Gpu(format!("{what}: {}", errors.join("; "))))
        }
    }

    /// Runs `f` with validation errors captured: wgpu reports them instead of panicking.
    pub(crate) fn checked<T>(&self, what: &str, f: impl FnOnce() -> T) -> Result<T, RenderError> {
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let value = f();
        match pollster::block_on(scope.pop()) {
            None => Ok(value),
            Some(e) => Err(RenderError::Gpu(format!("{what}: {e}"))),
        }
    }
}
