//! Image-based lighting, computed once per environment on the GPU: the source mip chain,
//! GGX pre-filtered specular mips, diffuse irradiance and the split-sum DFG LUT.

use lacquer_compiler::interface::{kernels, KernelParams};
use wgpu::util::DeviceExt;

use crate::{EnvironmentSource, RenderError, Renderer};

const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;
const PREFILTER_SIZE: (u32, u32) =
    (lacquer_schema::environment::STUDIO_SIZE.0 as u32, lacquer_schema::environment::STUDIO_SIZE.1 as u32);
const IRRADIANCE_SIZE: (u32, u32) = (64, 32);

/// What the image-based lighting is precomputed with: the real-time path's quality
/// settings that trade precomputation (and the lookups' accuracy) for time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IblSettings {
    /// Pre-filtered specular mips: mip m holds roughness m / (mips - 1).
    pub prefilter_mips: u32,
    /// GGX samples per texel of each pre-filtered mip after the first.
    pub prefilter_samples: u32,
    pub irradiance_samples: u32,
    /// Texels per side of the DFG (and sheen albedo) LUT, and its samples per texel.
    pub dfg_size: u32,
    pub dfg_samples: u32,
}

impl Default for IblSettings {
    fn default() -> Self {
        Self { prefilter_mips: 6, prefilter_samples: 96, irradiance_samples: 512, dfg_size: 64, dfg_samples: 512 }
    }
}

pub struct Ibl {
    /// The settings asked for, and those used (the mips capped at the chain's length).
    pub requested: IblSettings,
    pub settings: IblSettings,
    pub specular: wgpu::TextureView,
    pub irradiance: wgpu::TextureView,
    pub dfg: wgpu::TextureView,
}

pub(crate) struct Kernels {
    layout: wgpu::BindGroupLayout,
    pub(crate) downsample: wgpu::ComputePipeline,
    prefilter: wgpu::ComputePipeline,
    irradiance: wgpu::ComputePipeline,
    dfg: wgpu::ComputePipeline,
    sampler: wgpu::Sampler,
}

fn texture(device: &wgpu::Device, label: &str, (w, h): (u32, u32), mips: u32) -> wgpu::Texture {
    device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
        mip_level_count: mips,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: FORMAT,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::STORAGE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    })
}

pub(crate) fn mip_view(t: &wgpu::Texture, mip: u32) -> wgpu::TextureView {
    t.create_view(&wgpu::TextureViewDescriptor { base_mip_level: mip, mip_level_count: Some(1), ..Default::default() })
}

pub(crate) fn mip_count(w: u32, h: u32) -> u32 {
    32 - w.max(h).leading_zeros()
}

impl Kernels {
    pub(crate) fn new(device: &wgpu::Device) -> Self {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("ibl"),
            source: wgpu::ShaderSource::Wgsl(kernels::wgsl().into()),
        });
        let layout = crate::scene_gpu::group_layout(device, "ibl", &kernels::BINDINGS, wgpu::ShaderStages::COMPUTE, false);
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("ibl"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let kernel = |name: &str| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(name),
                layout: Some(&pipeline_layout),
                module: &module,
                entry_point: Some(name),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("ibl source"),
            address_mode_u: wgpu::AddressMode::Repeat,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            mipmap_filter: wgpu::MipmapFilterMode::Linear,
            ..Default::default()
        });
        Self {
            downsample: kernel(kernels::DOWNSAMPLE),
            prefilter: kernel(kernels::PREFILTER),
            irradiance: kernel(kernels::IRRADIANCE),
            dfg: kernel(kernels::DFG),
            layout,
            sampler,
        }
    }

    /// Records one dispatch covering `dst`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn dispatch(
        &self,
        device: &wgpu::Device,
        encoder: &mut wgpu::CommandEncoder,
        pipeline: &wgpu::ComputePipeline,
        params: [f32; 4],
        src: &wgpu::TextureView,
        dst: &wgpu::TextureView,
        size: (u32, u32),
    ) {
        let bind = self.bind(device, params, src, dst);
        Self::record(encoder, pipeline, &bind, size);
    }

    /// The bind group of a dispatch, for dispatches recorded again and again.
    pub(crate) fn bind(
        &self,
        device: &wgpu::Device,
        params: [f32; 4],
        src: &wgpu::TextureView,
        dst: &wgpu::TextureView,
    ) -> wgpu::BindGroup {
        let buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("ibl params"),
            contents: bytemuck::bytes_of(&KernelParams { p: params }),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("ibl"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry { binding: kernels::PARAMS.binding, resource: buffer.as_entire_binding() },
                wgpu::BindGroupEntry { binding: kernels::SOURCE.binding, resource: wgpu::BindingResource::TextureView(src) },
                wgpu::BindGroupEntry {
                    binding: kernels::SOURCE_SAMPLER.binding,
                    resource: wgpu::BindingResource::Sampler(&self.sampler),
                },
                wgpu::BindGroupEntry { binding: kernels::TARGET.binding, resource: wgpu::BindingResource::TextureView(dst) },
            ],
        })
    }

    /// Records one dispatch of `pipeline` covering a `w` x `h` target.
    pub(crate) fn record(
        encoder: &mut wgpu::CommandEncoder,
        pipeline: &wgpu::ComputePipeline,
        bind: &wgpu::BindGroup,
        (w, h): (u32, u32),
    ) {
        // One pass per dispatch: a pass may not read one mip of a texture while writing another.
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: None, timestamp_writes: None });
        pass.set_pipeline(pipeline);
        pass.set_bind_group(kernels::GROUP, bind, &[]);
        pass.dispatch_workgroups(w.div_ceil(8), h.div_ceil(8), 1);
    }
}

impl Ibl {
    pub fn new(r: &Renderer, source: &EnvironmentSource, settings: IblSettings) -> Result<Self, RenderError> {
        if settings.prefilter_mips < 2
            || settings.prefilter_samples == 0
            || settings.dfg_size == 0
            || settings.dfg_samples == 0
        {
            return Err(RenderError::Scene(format!("IBL settings {settings:?}: at least 2 mips, 1 sample and a 1x1 LUT")));
        }
        let prefilter_mips = settings.prefilter_mips.min(mip_count(PREFILTER_SIZE.0, PREFILTER_SIZE.1));
        let device = &r.device;
        let kernels = &r.kernels;
        // Every source, the built-in studio too, is an image made on the CPU (one
        // definition that the reference renderer reads as well).
        let image = source.equirect();
        let size = (image.width as u32, image.height as u32);
        let mips = mip_count(size.0, size.1);
        let src = texture(device, "environment", size, mips);
        let mut encoder = device.create_command_encoder(&Default::default());
        let dummy = texture(device, "none", (1, 1), 1).create_view(&Default::default());
        let half: Vec<half::f16> = image.pixels.iter().flatten().map(|&v| half::f16::from_f32(v)).collect();
        r.queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &src,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            bytemuck::cast_slice(&half),
            wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(size.0 * 8), rows_per_image: None },
            wgpu::Extent3d { width: size.0, height: size.1, depth_or_array_layers: 1 },
        );
        for m in 1..mips {
            let dim = ((size.0 >> m).max(1), (size.1 >> m).max(1));
            kernels.dispatch(
                device,
                &mut encoder,
                &kernels.downsample,
                [0.0; 4],
                &mip_view(&src, m - 1),
                &mip_view(&src, m),
                dim,
            );
        }
        let src_all = src.create_view(&Default::default());

        let specular = texture(device, "pre-filtered specular", PREFILTER_SIZE, prefilter_mips);
        for m in 0..prefilter_mips {
            let roughness = m as f32 / (prefilter_mips - 1) as f32;
            // Roughness 0 is a mirror: one sample along the reflection.
            let samples = if m == 0 { 1 } else { settings.prefilter_samples };
            let dim = (PREFILTER_SIZE.0 >> m, PREFILTER_SIZE.1 >> m);
            let params = [roughness, samples as f32, mips as f32, size.0 as f32];
            kernels.dispatch(device, &mut encoder, &kernels.prefilter, params, &src_all, &mip_view(&specular, m), dim);
        }
        let irradiance = texture(device, "irradiance", IRRADIANCE_SIZE, 1);
        let lod = (size.0 as f32 / IRRADIANCE_SIZE.0 as f32).log2().max(0.0);
        kernels.dispatch(
            device,
            &mut encoder,
            &kernels.irradiance,
            [lod, settings.irradiance_samples as f32, mips as f32, size.0 as f32],
            &src_all,
            &mip_view(&irradiance, 0),
            IRRADIANCE_SIZE,
        );
        let n = settings.dfg_size;
        let dfg = texture(device, "dfg", (n, n), 1);
        kernels.dispatch(
            device,
            &mut encoder,
            &kernels.dfg,
            [0.0, settings.dfg_samples as f32, 0.0, 0.0],
            &dummy,
            &mip_view(&dfg, 0),
            (n, n),
        );
        r.checked("IBL precomputation", || r.queue.submit([encoder.finish()]))?;
        r.take_errors("IBL precomputation")?;
        Ok(Self {
            requested: settings,
            settings: IblSettings { prefilter_mips, ..settings },
            specular: specular.create_view(&Default::default()),
            irradiance: irradiance.create_view(&Default::default()),
            dfg: dfg.create_view(&Default::default()),
        })
    }
}
