//! Image-based lighting, computed once per environment on the GPU: the source mip chain,
//! GGX pre-filtered specular mips, diffuse irradiance and the split-sum DFG LUT.

use std::path::Path;

use wgpu::util::DeviceExt;

use crate::{EnvironmentSource, RenderError, Renderer};

const SHADER: &str = include_str!("shaders/ibl.wgsl");
const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;
/// Pre-filtered specular: mip m holds roughness m / (PREFILTER_MIPS - 1).
pub const PREFILTER_MIPS: u32 = 6;
const PREFILTER_SIZE: (u32, u32) = (512, 256);
const PREFILTER_SAMPLES: u32 = 96;
const IRRADIANCE_SIZE: (u32, u32) = (64, 32);
const IRRADIANCE_SAMPLES: u32 = 512;
const DFG_SIZE: u32 = 64;
const DFG_SAMPLES: u32 = 512;
/// Largest environment width kept; larger files are box-filtered down on load.
const MAX_SOURCE_WIDTH: usize = 4096;

pub struct Ibl {
    pub specular: wgpu::TextureView,
    pub irradiance: wgpu::TextureView,
    pub dfg: wgpu::TextureView,
}

pub(crate) struct Kernels {
    layout: wgpu::BindGroupLayout,
    studio: wgpu::ComputePipeline,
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
        // The sheen LUT integrates the Charlie lobe: the BRDF with its sheen block.
        let brdf = lacquer_compiler::specialise(
            lacquer_compiler::BRDF,
            &lacquer_compiler::Features { sheen: true, ..Default::default() },
        )
        .expect("the BRDF's feature blocks are balanced (a compiler test checks)");
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("ibl"),
            source: wgpu::ShaderSource::Wgsl(format!("{brdf}\n{SHADER}").into()),
        });
        let entry =
            |binding, ty| wgpu::BindGroupLayoutEntry { binding, visibility: wgpu::ShaderStages::COMPUTE, ty, count: None };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("ibl"),
            entries: &[
                entry(
                    0,
                    wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                ),
                entry(
                    1,
                    wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                ),
                entry(2, wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering)),
                entry(
                    3,
                    wgpu::BindingType::StorageTexture {
                        access: wgpu::StorageTextureAccess::WriteOnly,
                        format: FORMAT,
                        view_dimension: wgpu::TextureViewDimension::D2,
                    },
                ),
            ],
        });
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
            studio: kernel("studio"),
            downsample: kernel("downsample"),
            prefilter: kernel("prefilter"),
            irradiance: kernel("irradiance"),
            dfg: kernel("dfg"),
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
            contents: bytemuck::cast_slice(&params),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("ibl"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: buffer.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::TextureView(src) },
                wgpu::BindGroupEntry { binding: 2, resource: wgpu::BindingResource::Sampler(&self.sampler) },
                wgpu::BindGroupEntry { binding: 3, resource: wgpu::BindingResource::TextureView(dst) },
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
        pass.set_bind_group(0, bind, &[]);
        pass.dispatch_workgroups(w.div_ceil(8), h.div_ceil(8), 1);
    }
}

/// Reads an equirectangular .hdr or .exr as linear RGBA, clamped into half-float range.
fn load_equirect(path: &Path) -> Result<(usize, usize, Vec<[f32; 4]>), RenderError> {
    let err = |m: String| RenderError::Environment(format!("{}: {m}", path.display()));
    let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    let (w, h, mut pixels) = match ext.as_str() {
        "exr" => {
            let image = exr::prelude::read_first_rgba_layer_from_file(
                path,
                |res, _| (res.0, res.1, vec![[0.0f32; 4]; res.0 * res.1]),
                |(w, _, px), pos, (r, g, b, a): (f32, f32, f32, f32)| px[pos.1 * *w + pos.0] = [r, g, b, a],
            )
            .map_err(|e| err(format!("not a readable EXR: {e}")))?;
            image.layer_data.channel_data.pixels
        }
        "hdr" => {
            let image = image::open(path).map_err(|e| err(format!("not a readable Radiance HDR: {e}")))?.to_rgba32f();
            let (w, h) = (image.width() as usize, image.height() as usize);
            (w, h, image.pixels().map(|p| p.0).collect())
        }
        _ => return Err(err("environment must be an equirectangular .hdr or .exr".into())),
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
        (pixels, w, h) = crate::half_size(&pixels, w, h);
    }
    Ok((w, h, pixels))
}

impl Ibl {
    pub fn new(r: &Renderer, source: &EnvironmentSource) -> Result<Self, RenderError> {
        let device = &r.device;
        let kernels = &r.kernels;
        let (size, pixels) = match source {
            EnvironmentSource::Studio => (PREFILTER_SIZE, None),
            EnvironmentSource::File(p) => {
                let (w, h, px) = load_equirect(p)?;
                ((w as u32, h as u32), Some(px))
            }
            EnvironmentSource::Uniform(c) => ((16, 8), Some(vec![[c[0], c[1], c[2], 1.0]; 16 * 8])),
        };
        let mips = mip_count(size.0, size.1);
        let src = texture(device, "environment", size, mips);
        let mut encoder = device.create_command_encoder(&Default::default());
        let dummy = texture(device, "none", (1, 1), 1).create_view(&Default::default());
        match pixels {
            None => kernels.dispatch(device, &mut encoder, &kernels.studio, [0.0; 4], &dummy, &mip_view(&src, 0), size),
            Some(px) => {
                let half: Vec<half::f16> = px.iter().flatten().map(|&v| half::f16::from_f32(v)).collect();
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
            }
        }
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

        let specular = texture(device, "pre-filtered specular", PREFILTER_SIZE, PREFILTER_MIPS);
        for m in 0..PREFILTER_MIPS {
            let roughness = m as f32 / (PREFILTER_MIPS - 1) as f32;
            // Roughness 0 is a mirror: one sample along the reflection.
            let samples = if m == 0 { 1 } else { PREFILTER_SAMPLES };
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
            [lod, IRRADIANCE_SAMPLES as f32, mips as f32, size.0 as f32],
            &src_all,
            &mip_view(&irradiance, 0),
            IRRADIANCE_SIZE,
        );
        let dfg = texture(device, "dfg", (DFG_SIZE, DFG_SIZE), 1);
        kernels.dispatch(
            device,
            &mut encoder,
            &kernels.dfg,
            [0.0, DFG_SAMPLES as f32, 0.0, 0.0],
            &dummy,
            &mip_view(&dfg, 0),
            (DFG_SIZE, DFG_SIZE),
        );
        r.checked("IBL precomputation", || r.queue.submit([encoder.finish()]))?;
        r.take_errors("IBL precomputation")?;
        Ok(Self {
            specular: specular.create_view(&Default::default()),
            irradiance: irradiance.create_view(&Default::default()),
            dfg: dfg.create_view(&Default::default()),
        })
    }
}
