//! Rendering frames and reading them back: two read-back buffers in flight, so the GPU
//! renders frame n + 1 while the caller writes frame n.

use lacquer_compiler::interface;
use lacquer_compiler::BlendMode;

use crate::scene_gpu::{Caster, Draw};
use crate::{GpuScene, RenderError, Renderer, COLOR_FORMAT, DEPTH_FORMAT};

/// A linear, scene-referred RGBA frame, rows top to bottom.
#[derive(Clone, Debug)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<half::f16>,
    /// The AOVs asked for (`Renderer::set_aovs`).
    pub aovs: crate::AovPlanes,
    /// The view it was rendered from (its EXR's worldToCamera and worldToNDC).
    pub view: lacquer_schema::camera::View,
}

/// A texel no frame should hold: a NaN, an infinity or a negative value in any channel.
fn invalid(p: &[half::f16]) -> bool {
    p.iter().any(|v| !v.is_finite() || v.to_f32() < 0.0)
}

impl Frame {
    /// Texels with a NaN, an infinity or a negative value in any channel.
    pub fn invalid_texels(&self) -> usize {
        self.rgba.chunks_exact(4).filter(|p| invalid(p)).count()
    }

    /// The first such texel in row order, as (x, y).
    pub fn first_invalid_texel(&self) -> Option<(u32, u32)> {
        let i = self.rgba.chunks_exact(4).position(invalid)? as u32;
        Some((i % self.width.max(1), i / self.width.max(1)))
    }
}

#[derive(Debug)]
pub enum TurntableError<E> {
    Render(RenderError),
    /// The caller's sink refused a frame.
    Sink(E),
}

struct Targets {
    /// The multisampled colour target, resolved at the end of each pass; None for one
    /// sample per pixel, drawn straight into `resolve`.
    msaa: Option<wgpu::TextureView>,
    depth: wgpu::TextureView,
    /// The frame: the beauty, resolved.
    resolve: Plane,
    /// The AOV pass's planes (only the AOVs asked for) and its own depth buffer.
    normal: Option<Plane>,
    z: Option<Plane>,
    aov_depth_buffer: Option<wgpu::TextureView>,
    /// The opaque scene's copy with its mip chain, for refracting materials.
    scene_copy: wgpu::Texture,
    scene_copy_mips: u32,
    /// The downsample of each mip of the copy after the first: bind group and size.
    scene_copy_chain: Vec<(wgpu::BindGroup, (u32, u32))>,
    /// The refraction group: the copy, the depth buffer, a sampler.
    refraction_group: wgpu::BindGroup,
    /// The frame uniform and group of each read-back slot: a frame in flight keeps its own.
    frame_buffers: [wgpu::Buffer; 2],
    frame_groups: [wgpu::BindGroup; 2],
    /// The shadow map's layers, one per shadowed light, each drawn by its pass (one 1x1
    /// layer where the scene casts no shadows: the frame group always binds the map), and
    /// its side.
    shadow_layers: Vec<wgpu::TextureView>,
    shadow_side: u32,
    /// Timestamp queries of each slot's frame, where the device has them.
    timestamps: Option<Timestamps>,
}

/// Begin and end of each of the frame's render passes: at most shadow, opaque,
/// transmissive and AOV.
const TIMESTAMPS: u32 = 8;

/// A frame on its way: whether it drew a shadow map and took the two-pass (refracting)
/// path, which its timestamps then cover, and the submission to wait for.
struct Submitted {
    shadows: bool,
    refracts: bool,
    index: wgpu::SubmissionIndex,
    view: lacquer_schema::camera::View,
}

/// The first of the beauty's timestamp queries: after the shadow pass's two.
fn beauty_first_query(shadows: bool) -> u32 {
    if shadows {
        2
    } else {
        0
    }
}

/// The first of the AOV pass's two timestamp queries: after the one or two passes of
/// the beauty.
fn aov_first_query(shadows: bool, refracts: bool) -> u32 {
    beauty_first_query(shadows) + if refracts { 4 } else { 2 }
}

/// A single-sampled texture read back through one buffer per slot.
struct Plane {
    texture: wgpu::Texture,
    readback: [wgpu::Buffer; 2],
    bytes_per_texel: u32,
    /// Bytes per row in the buffers (copies align rows to 256 bytes).
    padded_row: u32,
}

impl Plane {
    fn view(&self) -> wgpu::TextureView {
        self.texture.create_view(&Default::default())
    }

    fn record_copy(&self, encoder: &mut wgpu::CommandEncoder, slot: usize) {
        let size = self.texture.size();
        encoder.copy_texture_to_buffer(
            self.texture.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &self.readback[slot],
                layout: wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(self.padded_row), rows_per_image: None },
            },
            size,
        );
    }
}

struct Timestamps {
    queries: [wgpu::QuerySet; 2],
    resolve: wgpu::Buffer,
    readback: [wgpu::Buffer; 2],
}

impl Targets {
    /// Slot `slot`'s timestamps around a render pass, at queries `first` and `first + 1`.
    fn pass_timestamps(&self, slot: usize, first: u32) -> Option<wgpu::RenderPassTimestampWrites<'_>> {
        self.timestamps.as_ref().map(|t| wgpu::RenderPassTimestampWrites {
            query_set: &t.queries[slot],
            beginning_of_pass_write_index: Some(first),
            end_of_pass_write_index: Some(first + 1),
        })
    }
}

impl Renderer {
    /// A plane of `format` (a colour format) at `size`, usable as `usage` too.
    fn plane(&self, label: &str, format: wgpu::TextureFormat, (w, h): (u32, u32), usage: wgpu::TextureUsages) -> Plane {
        let bytes_per_texel = format.block_copy_size(None).unwrap_or(4);
        let texture = self.device.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size: wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage: usage | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let padded_row =
            (w * bytes_per_texel).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let buffer = || {
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: (padded_row * h) as u64,
                usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                mapped_at_creation: false,
            })
        };
        Plane { texture, readback: [buffer(), buffer()], bytes_per_texel, padded_row }
    }

    /// Waits for slot `slot`'s copy of `plane` (made by submission `index`) and returns
    /// its rows, unpadded, as `T`s (the texel's components).
    fn read_plane<T: bytemuck::Pod>(
        &self,
        plane: &Plane,
        slot: usize,
        index: &wgpu::SubmissionIndex,
        what: &str,
    ) -> Result<Vec<T>, RenderError> {
        let buffer = &plane.readback[slot];
        self.map_and_wait(buffer, index, what)?;
        let size = plane.texture.size();
        let row = (size.width * plane.bytes_per_texel) as usize;
        let mut texels = Vec::with_capacity(row / std::mem::size_of::<T>() * size.height as usize);
        {
            let data =
                buffer.slice(..).get_mapped_range().map_err(|e| RenderError::Gpu(format!("reading the {what}: {e}")))?;
            for y in 0..size.height {
                // Rows start 256-byte aligned in a mapping aligned at least as much.
                let start = (y * plane.padded_row) as usize;
                texels.extend_from_slice(bytemuck::cast_slice::<u8, T>(&data[start..start + row]));
            }
        }
        buffer.unmap();
        Ok(texels)
    }

    /// `shadow_map`: the shadow map's side and layers, where the scene casts shadows.
    fn targets(
        &self,
        (w, h): (u32, u32),
        samples: u32,
        aovs: crate::Aovs,
        shadow_map: Option<(u32, u32)>,
    ) -> Result<Targets, RenderError> {
        let ibl = &self.ibl.as_ref().ok_or_else(|| RenderError::Environment("no environment set".into()))?.1;
        let size = wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 };
        let tex = |label, format, samples, usage| {
            self.device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let attach = wgpu::TextureUsages::RENDER_ATTACHMENT;
        let depth = tex("depth", DEPTH_FORMAT, samples, attach | wgpu::TextureUsages::TEXTURE_BINDING)
            .create_view(&Default::default());
        // Mips down to about 8 pixels: coarser ones would only smear the frame's edges in.
        let scene_copy_mips = crate::ibl::mip_count(w, h).saturating_sub(3).max(1);
        let scene_copy = self.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("opaque scene copy"),
            size,
            mip_level_count: scene_copy_mips,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: COLOR_FORMAT,
            usage: attach
                | wgpu::TextureUsages::TEXTURE_BINDING
                | wgpu::TextureUsages::STORAGE_BINDING
                | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        let sampler = self.device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("opaque scene copy"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            mipmap_filter: wgpu::MipmapFilterMode::Linear,
            ..Default::default()
        });
        let refraction_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("refraction"),
            layout: self.layouts.refraction(samples),
            entries: &[
                wgpu::BindGroupEntry {
                    binding: interface::refraction::SCENE_COPY.binding,
                    resource: wgpu::BindingResource::TextureView(&scene_copy.create_view(&Default::default())),
                },
                wgpu::BindGroupEntry {
                    binding: interface::refraction::SCENE_DEPTH.binding,
                    resource: wgpu::BindingResource::TextureView(&depth),
                },
                wgpu::BindGroupEntry {
                    binding: interface::refraction::SCENE_SAMPLER.binding,
                    resource: wgpu::BindingResource::Sampler(&sampler),
                },
            ],
        });
        // The frame group's samplers: LUTs (clamped) and the environment (wrapping in u).
        let clamp_sampler = self.device.create_sampler(&wgpu::SamplerDescriptor {
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let env_sampler = self.device.create_sampler(&wgpu::SamplerDescriptor {
            address_mode_u: wgpu::AddressMode::Repeat,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            mipmap_filter: wgpu::MipmapFilterMode::Linear,
            ..Default::default()
        });
        let frame_buffer = || {
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("frame"),
                size: std::mem::size_of::<interface::Frame>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let frame_buffers = [frame_buffer(), frame_buffer()];
        let (shadow_side, layers) = shadow_map.unwrap_or((1, 1));
        let shadow_texture = self.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("shadow map"),
            size: wgpu::Extent3d { width: shadow_side, height: shadow_side, depth_or_array_layers: layers },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: crate::SHADOW_FORMAT,
            usage: attach | wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        });
        let shadow_map = shadow_texture.create_view(&wgpu::TextureViewDescriptor {
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            ..Default::default()
        });
        let shadow_layers = (0..layers)
            .map(|k| {
                shadow_texture.create_view(&wgpu::TextureViewDescriptor {
                    dimension: Some(wgpu::TextureViewDimension::D2),
                    base_array_layer: k,
                    array_layer_count: Some(1),
                    ..Default::default()
                })
            })
            .collect();
        // Lit where the receiver is no farther from the light than the nearest caster.
        let shadow_sampler = self.device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("shadow map"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            compare: Some(wgpu::CompareFunction::LessEqual),
            ..Default::default()
        });
        let frame_group = |buffer: &wgpu::Buffer| {
            self.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("frame"),
                layout: &self.layouts.frame,
                entries: &[
                    wgpu::BindGroupEntry { binding: interface::frame::FRAME.binding, resource: buffer.as_entire_binding() },
                    wgpu::BindGroupEntry {
                        binding: interface::frame::ENV_SPECULAR.binding,
                        resource: wgpu::BindingResource::TextureView(&ibl.specular),
                    },
                    wgpu::BindGroupEntry {
                        binding: interface::frame::ENV_IRRADIANCE.binding,
                        resource: wgpu::BindingResource::TextureView(&ibl.irradiance),
                    },
                    wgpu::BindGroupEntry {
                        binding: interface::frame::DFG_LUT.binding,
                        resource: wgpu::BindingResource::TextureView(&ibl.dfg),
                    },
                    wgpu::BindGroupEntry {
                        binding: interface::frame::CLAMP_SAMPLER.binding,
                        resource: wgpu::BindingResource::Sampler(&clamp_sampler),
                    },
                    wgpu::BindGroupEntry {
                        binding: interface::frame::ENV_SAMPLER.binding,
                        resource: wgpu::BindingResource::Sampler(&env_sampler),
                    },
                    wgpu::BindGroupEntry {
                        binding: interface::frame::SHADOW_MAP.binding,
                        resource: wgpu::BindingResource::TextureView(&shadow_map),
                    },
                    wgpu::BindGroupEntry {
                        binding: interface::frame::SHADOW_SAMPLER.binding,
                        resource: wgpu::BindingResource::Sampler(&shadow_sampler),
                    },
                ],
            })
        };
        let frame_groups = [frame_group(&frame_buffers[0]), frame_group(&frame_buffers[1])];
        let timestamps = self.has_timestamps().then(|| {
            let bytes = TIMESTAMPS as u64 * 8;
            let queries = || {
                self.device.create_query_set(&wgpu::QuerySetDescriptor {
                    label: Some("pass timestamps"),
                    ty: wgpu::QueryType::Timestamp,
                    count: TIMESTAMPS,
                })
            };
            let readback = || {
                self.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("timestamp readback"),
                    size: bytes,
                    usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                    mapped_at_creation: false,
                })
            };
            Timestamps {
                queries: [queries(), queries()],
                resolve: self.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("timestamp resolve"),
                    size: bytes,
                    usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                    mapped_at_creation: false,
                }),
                readback: [readback(), readback()],
            }
        });
        Ok(Targets {
            timestamps,
            msaa: (samples > 1).then(|| tex("colour", COLOR_FORMAT, samples, attach).create_view(&Default::default())),
            depth,
            resolve: self.plane("frame", COLOR_FORMAT, (w, h), attach),
            normal: aovs.normal.then(|| self.plane("normal AOV", crate::aov::NORMAL_FORMAT, (w, h), attach)),
            z: aovs.depth.then(|| self.plane("depth AOV", crate::aov::Z_FORMAT, (w, h), attach)),
            aov_depth_buffer: aovs
                .any()
                .then(|| tex("AOV depth buffer", DEPTH_FORMAT, 1, attach).create_view(&Default::default())),
            scene_copy_chain: (1..scene_copy_mips)
                .map(|m| {
                    let src = crate::ibl::mip_view(&scene_copy, m - 1);
                    let dst = crate::ibl::mip_view(&scene_copy, m);
                    let bind = self.kernels.bind(&self.device, [0.0; 4], &src, &dst);
                    (bind, ((w >> m).max(1), (h >> m).max(1)))
                })
                .collect(),
            scene_copy,
            scene_copy_mips,
            refraction_group,
            frame_buffers,
            frame_groups,
            shadow_layers,
            shadow_side,
        })
    }

    /// Records and submits frame `n` into read-back slot `slot`.
    fn submit_frame(
        &self,
        scene: &GpuScene,
        targets: &Targets,
        slot: usize,
        (w, h): (u32, u32),
        n: u32,
        turntable: u32,
    ) -> Result<Submitted, RenderError> {
        let view = scene.view_override.unwrap_or_else(|| scene.shot.view(scene.bounds, n, turntable, w as f32 / h as f32));
        let mut lights = [bytemuck::Zeroable::zeroed(); interface::MAX_LIGHTS];
        lights[..scene.lights.len()].copy_from_slice(&scene.lights);
        let mut shadow_views = [bytemuck::Zeroable::zeroed(); interface::MAX_SHADOWS];
        if let Some(s) = &scene.shadow {
            shadow_views[..s.views.len()].copy_from_slice(&s.views);
        }
        let uniforms = interface::Frame {
            shadow_views,
            shadow: [1.0 / targets.shadow_side as f32, 0.0, 0.0, 0.0],
            view_proj: view.view_proj.to_cols_array_2d(),
            inv_view_proj: view.view_proj.inverse().to_cols_array_2d(),
            camera_pos: view.position.extend(1.0).to_array(),
            env: [self.ibl.as_ref().map_or(1, |(_, i)| i.settings.prefilter_mips) as f32, 1.0, 0.0, 0.0],
            viewport: [w as f32, h as f32, targets.scene_copy_mips as f32, view.projection_y_scale],
            light_count: [scene.lights.len() as u32, 0, 0, 0],
            lights,
        };
        // Slot `slot`'s previous frame was read back before this one was asked for.
        self.queue.write_buffer(&targets.frame_buffers[slot], 0, bytemuck::bytes_of(&uniforms));
        let frame_group = &targets.frame_groups[slot];

        // Opaque draws in scene order, then the transmissive ones back to front.
        let opaque: Vec<&Draw> = scene.draws.iter().filter(|d| d.blend == BlendMode::Opaque).collect();
        let mut transmissive: Vec<&Draw> = scene.draws.iter().filter(|d| d.blend != BlendMode::Opaque).collect();
        transmissive.sort_by(|a, b| {
            let da = (a.center - view.position).length_squared();
            let db = (b.center - view.position).length_squared();
            db.total_cmp(&da)
        });
        // Refraction needs the opaque scene first, copied and pre-filtered: then the
        // frame takes two passes; otherwise one.
        let refracts = transmissive.iter().any(|d| d.blend == BlendMode::Refraction);

        let mut encoder = self.device.create_command_encoder(&Default::default());
        let shadows = scene.shadow.is_some();
        let beauty_first = beauty_first_query(shadows);
        let resolve_view = targets.resolve.view();
        let copy_view = crate::ibl::mip_view(&targets.scene_copy, 0);
        // Draw to the multisampled target and resolve into `target` (keeping the samples
        // when a later pass loads them), or straight into `target`.
        let colour = |target, load, keep: bool| match &targets.msaa {
            Some(msaa) => wgpu::RenderPassColorAttachment {
                view: msaa,
                depth_slice: None,
                resolve_target: Some(target),
                ops: wgpu::Operations { load, store: if keep { wgpu::StoreOp::Store } else { wgpu::StoreOp::Discard } },
            },
            None => wgpu::RenderPassColorAttachment {
                view: target,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations { load, store: wgpu::StoreOp::Store },
            },
        };
        // A draw's mesh and instances, its pipeline and groups already set.
        let draw_mesh = |pass: &mut wgpu::RenderPass, d: &Draw| {
            let mesh = &scene.meshes[d.mesh];
            pass.set_vertex_buffer(0, mesh.vertices.slice(..));
            pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..mesh.index_count, 0, d.instances.clone());
        };
        let draw = |pass: &mut wgpu::RenderPass, d: &Draw| {
            pass.set_pipeline(&scene.pipelines[d.pipeline]);
            match d.material {
                Some(g) => pass.set_bind_group(interface::material::GROUP, &scene.material_groups[g], &[]),
                None if d.blend == BlendMode::Refraction => {
                    pass.set_bind_group(interface::material::GROUP, &scene.empty_group, &[])
                }
                None => {}
            }
            if d.blend == BlendMode::Refraction {
                pass.set_bind_group(interface::refraction::GROUP, &targets.refraction_group, &[]);
            }
            draw_mesh(pass, d);
        };
        // One depth pass per shadowed light; the timestamps span them all.
        if let Some(caster) = &scene.shadow {
            let last = caster.groups.len() - 1;
            for (k, (group, layer)) in caster.groups.iter().zip(&targets.shadow_layers).enumerate() {
                // wgpu refuses timestamp writes with neither index: the passes between none.
                let timestamps = targets.pass_timestamps(slot, 0).filter(|_| k == 0 || k == last).map(|t| {
                    wgpu::RenderPassTimestampWrites {
                        beginning_of_pass_write_index: t.beginning_of_pass_write_index.filter(|_| k == 0),
                        end_of_pass_write_index: t.end_of_pass_write_index.filter(|_| k == last),
                        ..t
                    }
                });
                let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("shadow"),
                    color_attachments: &[],
                    depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                        view: layer,
                        depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Store }),
                        stencil_ops: None,
                    }),
                    timestamp_writes: timestamps,
                    occlusion_query_set: None,
                    multiview_mask: None,
                });
                pass.set_bind_group(interface::shadow::GROUP, group, &[]);
                pass.set_vertex_buffer(crate::scene_gpu::INSTANCE_SLOT, scene.objects.slice(..));
                for d in &scene.draws {
                    let pipeline = match d.caster {
                        Caster::None => continue,
                        Caster::SingleSided => &caster.pipelines[0],
                        Caster::DoubleSided => &caster.pipelines[1],
                    };
                    pass.set_pipeline(pipeline);
                    draw_mesh(&mut pass, d);
                }
            }
        }
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some(if refracts { "opaque" } else { "main" }),
                // Multisampled, the opaque scene resolves into the copy and its samples
                // stay for the transmissive pass; single-sampled, it is drawn into the
                // frame and copied after the pass.
                color_attachments: &[Some(colour(
                    if refracts && targets.msaa.is_some() { &copy_view } else { &resolve_view },
                    wgpu::LoadOp::Clear(self.background.clear()),
                    refracts,
                ))],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &targets.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: if refracts { wgpu::StoreOp::Store } else { wgpu::StoreOp::Discard },
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: targets.pass_timestamps(slot, beauty_first),
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(interface::frame::GROUP, frame_group, &[]);
            pass.set_vertex_buffer(crate::scene_gpu::INSTANCE_SLOT, scene.objects.slice(..));
            // A full-screen timing covers the frame with its quad: no background under it.
            if scene.view_override.is_none() && self.background.draws_environment() {
                pass.set_pipeline(&scene.background);
                pass.draw(0..3, 0..1);
            }
            for d in &opaque {
                draw(&mut pass, d);
            }
            if !refracts {
                for d in &transmissive {
                    draw(&mut pass, d);
                }
            }
        }
        if refracts {
            if targets.msaa.is_none() {
                encoder.copy_texture_to_texture(
                    targets.resolve.texture.as_image_copy(),
                    targets.scene_copy.as_image_copy(),
                    wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
                );
            }
            for (bind, size) in &targets.scene_copy_chain {
                crate::ibl::Kernels::record(&mut encoder, &self.kernels.downsample, bind, *size);
            }
            // The transmissive pass reads the depth buffer, so it only tests against it.
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("transmissive"),
                color_attachments: &[Some(colour(&resolve_view, wgpu::LoadOp::Load, false))],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &targets.depth,
                    depth_ops: None,
                    stencil_ops: None,
                }),
                timestamp_writes: targets.pass_timestamps(slot, beauty_first + 2),
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(interface::frame::GROUP, frame_group, &[]);
            pass.set_vertex_buffer(crate::scene_gpu::INSTANCE_SLOT, scene.objects.slice(..));
            for d in &transmissive {
                draw(&mut pass, d);
            }
        }
        // The AOVs: the nearest surface of every draw, transmissive ones included.
        let aov_first = aov_first_query(shadows, refracts);
        if let Some(aov_depth_buffer) = &targets.aov_depth_buffer {
            let (normal, z) = (targets.normal.as_ref().map(Plane::view), targets.z.as_ref().map(Plane::view));
            fn cleared(view: &wgpu::TextureView) -> wgpu::RenderPassColorAttachment<'_> {
                wgpu::RenderPassColorAttachment {
                    view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations { load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT), store: wgpu::StoreOp::Store },
                }
            }
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("aov"),
                // Z is cleared to 0, which no hit has (it lies beyond the near plane), and
                // read back as infinity: not every backend takes an infinite clear value.
                color_attachments: &[normal.as_ref().map(cleared), z.as_ref().map(cleared)],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: aov_depth_buffer,
                    depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Discard }),
                    stencil_ops: None,
                }),
                timestamp_writes: targets.pass_timestamps(slot, aov_first),
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(interface::frame::GROUP, frame_group, &[]);
            pass.set_vertex_buffer(crate::scene_gpu::INSTANCE_SLOT, scene.objects.slice(..));
            for d in &scene.draws {
                pass.set_pipeline(&scene.aov_pipelines[d.pipeline]);
                if let Some(g) = d.material {
                    pass.set_bind_group(interface::material::GROUP, &scene.material_groups[g], &[]);
                }
                draw_mesh(&mut pass, d);
            }
        }
        for plane in [Some(&targets.resolve), targets.normal.as_ref(), targets.z.as_ref()].into_iter().flatten() {
            plane.record_copy(&mut encoder, slot);
        }
        if let Some(t) = &targets.timestamps {
            let used = aov_first + if targets.aov_depth_buffer.is_some() { 2 } else { 0 };
            encoder.resolve_query_set(&t.queries[slot], 0..used, &t.resolve, 0);
            encoder.copy_buffer_to_buffer(&t.resolve, 0, &t.readback[slot], 0, used as u64 * 8);
        }
        let index = self.checked("frame", || self.queue.submit([encoder.finish()]))?;
        self.take_errors("rendering the frame")?;
        Ok(Submitted { shadows, refracts, index, view })
    }

    /// Maps `buffer` for reading and waits for submission `index`, which last wrote it,
    /// and not for later ones (the next frame renders meanwhile); `what` names it in errors.
    fn map_and_wait(&self, buffer: &wgpu::Buffer, index: &wgpu::SubmissionIndex, what: &str) -> Result<(), RenderError> {
        let (tx, rx) = std::sync::mpsc::channel();
        buffer.slice(..).map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::Wait { submission_index: Some(index.clone()), timeout: Some(self.gpu_timeout) })
            .map_err(|e| match e {
                wgpu::PollError::Timeout => {
                    RenderError::Timeout { what: what.to_string(), seconds: self.gpu_timeout.as_secs_f64() }
                }
                e => RenderError::Gpu(format!("waiting for the {what}: {e}")),
            })?;
        rx.recv()
            .map_err(|_| RenderError::Gpu(format!("{what} read-back was dropped")))?
            .map_err(|e| RenderError::Gpu(format!("mapping the {what}: {e}")))
    }

    /// Adds the GPU time of the passes of `slot`'s frame (already waited for) to
    /// `pass_times`: the passes run, named, and for a refracting frame the opaque copy's
    /// mip chain between its two passes.
    fn read_pass_times(&self, targets: &Targets, slot: usize, frame: &Submitted) -> Result<(), RenderError> {
        let Some(t) = &targets.timestamps else { return Ok(()) };
        let (refracts, aov_first) = (frame.refracts, aov_first_query(frame.shadows, frame.refracts));
        let b = beauty_first_query(frame.shadows) as usize;
        self.map_and_wait(&t.readback[slot], &frame.index, "timestamps")?;
        let ticks: Vec<u64> = {
            let data = t.readback[slot]
                .slice(..)
                .get_mapped_range()
                .map_err(|e| RenderError::Gpu(format!("reading the timestamps: {e}")))?;
            bytemuck::cast_slice::<u8, u64>(&data).to_vec()
        };
        t.readback[slot].unmap();
        let period_ms = self.queue.get_timestamp_period() as f64 * 1e-6;
        let ms = |a: usize, b: usize| ticks[b].saturating_sub(ticks[a]) as f64 * period_ms;
        if frame.shadows {
            self.add_pass_time("shadow", ms(0, 1));
        }
        if refracts {
            self.add_pass_time("opaque", ms(b, b + 1));
            self.add_pass_time("opaque copy mips", ms(b + 1, b + 2));
            self.add_pass_time("transmissive", ms(b + 2, b + 3));
        } else {
            self.add_pass_time("main", ms(b, b + 1));
        }
        if targets.aov_depth_buffer.is_some() {
            self.add_pass_time("aov", ms(aov_first as usize, aov_first as usize + 1));
        }
        Ok(())
    }

    /// Waits for slot `slot`'s frame (`frame`, from `submit_frame`) and copies its rows
    /// and AOVs out.
    fn read_frame(&self, targets: &Targets, slot: usize, frame: &Submitted, (w, h): (u32, u32)) -> Result<Frame, RenderError> {
        let rgba = self.read_plane(&targets.resolve, slot, &frame.index, "frame")?;
        let mut depth: Option<Vec<f32>> =
            targets.z.as_ref().map(|p| self.read_plane(p, slot, &frame.index, "depth AOV")).transpose()?;
        // Cleared to 0: nothing was hit there.
        depth.iter_mut().flatten().filter(|d| **d == 0.0).for_each(|d| *d = f32::INFINITY);
        let aovs = crate::AovPlanes {
            normal: targets.normal.as_ref().map(|p| self.read_plane(p, slot, &frame.index, "normal AOV")).transpose()?,
            depth,
        };
        self.read_pass_times(targets, slot, frame)?;
        Ok(Frame { width: w, height: h, rgba, aovs, view: frame.view })
    }

    /// Renders `frames` of a `turntable`-frame orbit, handing each to `sink` in order.
    /// Frame n's picture depends only on n, never on which other frames are rendered.
    pub fn render_turntable<E>(
        &self,
        scene: &GpuScene,
        size: (u32, u32),
        turntable: u32,
        frames: std::ops::RangeInclusive<u32>,
        mut sink: impl FnMut(u32, Frame) -> Result<(), E>,
    ) -> Result<(), TurntableError<E>> {
        let shadow_map = scene.shadow.as_ref().map(|s| (self.shadow_map_side(size), s.views.len() as u32));
        let targets = self.targets(size, scene.samples, scene.aovs, shadow_map).map_err(TurntableError::Render)?;
        let frames: Vec<u32> = frames.collect();
        // (frame, slot, submission) of the frame in flight.
        let mut pending: Option<(u32, usize, Submitted)> = None;
        for (i, &n) in frames.iter().enumerate() {
            let slot = i % 2;
            let submitted = self.submit_frame(scene, &targets, slot, size, n, turntable).map_err(TurntableError::Render)?;
            if let Some((pn, ps, sub)) = pending.take() {
                let frame = self.read_frame(&targets, ps, &sub, size).map_err(TurntableError::Render)?;
                sink(pn, frame).map_err(TurntableError::Sink)?;
            }
            pending = Some((n, slot, submitted));
        }
        if let Some((pn, ps, sub)) = pending {
            let frame = self.read_frame(&targets, ps, &sub, size).map_err(TurntableError::Render)?;
            sink(pn, frame).map_err(TurntableError::Sink)?;
        }
        Ok(())
    }

    /// One frame, for tests and tools.
    pub fn render_frame(&self, scene: &GpuScene, size: (u32, u32), n: u32, turntable: u32) -> Result<Frame, RenderError> {
        let mut out = None;
        self.render_turntable(scene, size, turntable, n..=n, |_, f| {
            out = Some(f);
            Ok::<(), ()>(())
        })
        .map_err(|e| match e {
            TurntableError::Render(e) => e,
            TurntableError::Sink(()) => RenderError::Gpu("unreachable".into()),
        })?;
        out.ok_or_else(|| RenderError::Gpu("no frame".into()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use half::f16;

    fn frame(width: u32, height: u32, rgba: Vec<f16>) -> Frame {
        let view = lacquer_schema::camera::View {
            view_proj: glam::Mat4::IDENTITY,
            world_to_camera: glam::Mat4::IDENTITY,
            position: glam::Vec3::ZERO,
            projection_y_scale: 1.0,
        };
        Frame { width, height, rgba, aovs: Default::default(), view }
    }

    /// The scan `validate --render` reports as RENDER_NAN_PIXELS: NaN, both infinities and
    /// negative values are invalid, wherever in the pixel; zero, the largest half and alpha
    /// 0 are not; the first is found in row order.
    #[test]
    fn nan_inf_and_negative_texels_are_found_first_in_row_order() {
        let fine = [f16::ZERO, f16::MAX, f16::from_f32(0.5), f16::ZERO];
        let clean = frame(3, 2, fine.repeat(6));
        assert_eq!((clean.invalid_texels(), clean.first_invalid_texel()), (0, None));
        for (bad, channel) in [(f16::NAN, 0), (f16::INFINITY, 1), (f16::NEG_INFINITY, 2), (f16::from_f32(-0.25), 3)] {
            let mut rgba = fine.repeat(6);
            // Texels (2, 0) and (1, 1): indices 2 and 4.
            for texel in [4, 2] {
                rgba[4 * texel + channel] = bad;
            }
            let f = frame(3, 2, rgba);
            assert_eq!(f.invalid_texels(), 2, "{bad} in channel {channel}");
            assert_eq!(f.first_invalid_texel(), Some((2, 0)), "{bad} in channel {channel}");
        }
    }
}
