//! A scene on the GPU: vertex and index buffers, textures, one pipeline per distinct
//! compiled material, and the draws that use them.

use std::collections::HashMap;

use glam::{Mat3, Mat4, Vec3};
use lacquer_compiler::interface::{self, Binding, Resource, AOV_ENTRY, FRAGMENT_ENTRY, VERTEX_ENTRY};
use lacquer_compiler::{BlendMode, CompiledScene};
use lacquer_schema::{Filter, Light, LightKind, Scene, Texels, Texture, TextureInfo, Wrap};
use wgpu::util::DeviceExt;

use crate::{RenderError, Renderer, COLOR_FORMAT, DEPTH_FORMAT, MSAA_SAMPLES};

/// A scene light as the shaders read it (`interface::PunctualLight`).
fn punctual_light(l: &Light) -> interface::PunctualLight {
    let (kind, cone) = match l.kind {
        LightKind::Directional => (interface::LIGHT_DIRECTIONAL, [0.0; 4]),
        LightKind::Point => (interface::LIGHT_POINT, [0.0; 4]),
        // KHR_lights_punctual: scale and offset so that cos(outer) -> 0, cos(inner) -> 1.
        LightKind::Spot { inner_cone_angle, outer_cone_angle } => {
            let scale = 1.0 / (inner_cone_angle.cos() - outer_cone_angle.cos()).max(1e-3);
            (interface::LIGHT_SPOT, [scale, -outer_cone_angle.cos() * scale, 0.0, 0.0])
        }
    };
    let direction = Vec3::from(l.direction).normalize_or(Vec3::NEG_Y);
    // No shadow until `shadowed_lights` gives it a layer.
    let cone = [cone[0], cone[1], -1.0, 0.0];
    interface::PunctualLight {
        position: Vec3::from(l.position).extend(l.range.unwrap_or(0.0)).to_array(),
        direction: direction.extend(kind).to_array(),
        color: (Vec3::from(l.color) * l.intensity).extend(0.0).to_array(),
        cone,
    }
}

/// The draws of `scene` and the `interface::Object` of every instance, in the order the
/// draws read them: one instanced draw for all opaque instances of a mesh (a mesh has one
/// material and one winding: mirrored instances draw a flipped copy), one draw per
/// instance for blended ones, which are sorted back to front every frame. `slot` gives a
/// mesh's pipeline, material group, blend mode and how it casts shadows.
fn instanced_draws(
    scene: &Scene,
    slot: impl Fn(&lacquer_schema::Mesh) -> (usize, Option<usize>, BlendMode, Caster),
) -> (Vec<interface::Object>, Vec<Draw>) {
    let object = |t: &lacquer_schema::Mat4| {
        let model = Mat4::from_cols_array_2d(t);
        let normal = Mat3::from_mat4(model).inverse().transpose();
        interface::Object { model: *t, normal_matrix: normal.to_cols_array_2d() }
    };
    let mut by_mesh: Vec<Vec<&lacquer_schema::Mat4>> = vec![Vec::new(); scene.meshes.len()];
    let mut mesh_order = Vec::new();
    for inst in scene.instances.iter().filter(|i| i.mesh < scene.meshes.len()) {
        if by_mesh[inst.mesh].is_empty() {
            mesh_order.push(inst.mesh);
        }
        by_mesh[inst.mesh].push(&inst.transform);
    }
    let mut objects = Vec::with_capacity(scene.instances.len());
    let mut draws = Vec::new();
    for mesh in mesh_order {
        let m = &scene.meshes[mesh];
        let (pipeline, material, blend, caster) = slot(m);
        let draw = |first: usize, count: usize, center: Vec3| Draw {
            pipeline,
            material,
            mesh,
            instances: first as u32..(first + count) as u32,
            blend,
            caster,
            center,
        };
        if blend == BlendMode::Opaque {
            draws.push(draw(objects.len(), by_mesh[mesh].len(), Vec3::ZERO));
            objects.extend(by_mesh[mesh].iter().map(|t| object(t)));
        } else {
            // Only blended draws are sorted, by their centre.
            let local_center =
                m.positions.iter().fold(Vec3::ZERO, |a, p| a + Vec3::from(*p)) / m.positions.len().max(1) as f32;
            for t in &by_mesh[mesh] {
                draws.push(draw(objects.len(), 1, Mat4::from_cols_array_2d(t).transform_point3(local_center)));
                objects.push(object(t));
            }
        }
    }
    (objects, draws)
}

/// An interface attribute table as wgpu reads it.
const fn wgpu_attributes<const N: usize>(table: &[interface::VertexAttribute; N]) -> [wgpu::VertexAttribute; N] {
    let mut out = [wgpu::VertexAttribute { format: wgpu::VertexFormat::Float32, offset: 0, shader_location: 0 }; N];
    let mut i = 0;
    while i < N {
        let a = &table[i];
        let format = match a.components {
            2 => wgpu::VertexFormat::Float32x2,
            3 => wgpu::VertexFormat::Float32x3,
            4 => wgpu::VertexFormat::Float32x4,
            _ => wgpu::VertexFormat::Float32,
        };
        out[i] = wgpu::VertexAttribute { format, offset: a.offset as u64, shader_location: a.location };
        i += 1;
    }
    out
}

const VERTEX_ATTRIBUTES: [wgpu::VertexAttribute; interface::VERTEX_ATTRIBUTES.len()] =
    wgpu_attributes(&interface::VERTEX_ATTRIBUTES);
const INSTANCE_ATTRIBUTES: [wgpu::VertexAttribute; interface::INSTANCE_ATTRIBUTES.len()] =
    wgpu_attributes(&interface::INSTANCE_ATTRIBUTES);

/// Slot 0: the mesh's vertices; slot 1: the scene's instances (`interface::Object`), one
/// element per instance drawn.
const MESH_BUFFERS: [Option<wgpu::VertexBufferLayout<'static>>; 2] = [
    Some(wgpu::VertexBufferLayout {
        array_stride: std::mem::size_of::<interface::Vertex>() as u64,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes: &VERTEX_ATTRIBUTES,
    }),
    Some(wgpu::VertexBufferLayout {
        array_stride: std::mem::size_of::<interface::Object>() as u64,
        step_mode: wgpu::VertexStepMode::Instance,
        attributes: &INSTANCE_ATTRIBUTES,
    }),
];

/// The instance buffer's slot.
pub(crate) const INSTANCE_SLOT: u32 = 1;

/// How a draw casts shadows: the reference's shadow rays stop at every surface the camera
/// would see (glass too: light refracted through it is a caustic, which neither renderer
/// finds), so every material casts but an alpha-masked one whose mask is a texture, which
/// the shadow pass does not read (it would cast a solid shadow through its holes).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Caster {
    None,
    /// Back faces culled, as the material's own pipeline does.
    SingleSided,
    DoubleSided,
}

/// How a mesh drawn with `material` (None: the default one) and `double_sided` casts.
fn caster(material: Option<&lacquer_schema::Material>, double_sided: bool) -> Caster {
    if let Some(m) = material {
        if let lacquer_schema::AlphaMode::Mask { cutoff } = m.alpha {
            let density = m.layers.last().map(|l| &l.macro_.density);
            match density {
                Some(lacquer_schema::Param::Constant(d)) if *d < cutoff => return Caster::None,
                Some(lacquer_schema::Param::Constant(_)) | None => {}
                Some(_) => return Caster::None,
            }
        }
    }
    if double_sided {
        Caster::DoubleSided
    } else {
        Caster::SingleSided
    }
}

/// The shadow passes' pipelines and, per shadowed light, its view's group (layer k of the
/// shadow map is light `lights[k]`'s).
pub(crate) struct ShadowCaster {
    /// Back faces culled, then double-sided.
    pub pipelines: [wgpu::RenderPipeline; 2],
    pub views: Vec<interface::ShadowView>,
    pub groups: Vec<wgpu::BindGroup>,
}

/// The lights that cast shadows, strongest first, at most `interface::MAX_SHADOWS`:
/// directional lights by their illuminance, spot lights by theirs at the bounds' centre
/// (point lights would need six views each and cast none). Each with its view and the
/// width its map covers (`PunctualLight::cone`'s w).
fn shadowed_lights(lights: &[interface::PunctualLight], bounds: ([f32; 3], [f32; 3])) -> Vec<(usize, Mat4, f32)> {
    let (lo, hi) = (Vec3::from(bounds.0), Vec3::from(bounds.1));
    let center = (lo + hi) * 0.5;
    let radius = ((hi - lo).length() * 0.5).max(1e-6);
    let up = |d: Vec3| if d.y.abs() > 0.99 { Vec3::X } else { Vec3::Y };
    let mut out: Vec<(f32, usize, Mat4, f32)> = lights
        .iter()
        .enumerate()
        .filter_map(|(i, l)| {
            let d = Vec3::from_slice(&l.direction).normalize_or(Vec3::NEG_Y);
            let strength = Vec3::from_slice(&l.color).length();
            if l.direction[3] == interface::LIGHT_DIRECTIONAL {
                let view = Mat4::look_at_rh(center - d * 2.0 * radius, center, up(d));
                let proj = Mat4::orthographic_rh(-radius, radius, -radius, radius, 0.5 * radius, 3.5 * radius);
                Some((strength, i, proj * view, 2.0 * radius))
            } else if l.direction[3] == interface::LIGHT_SPOT {
                let p = Vec3::from_slice(&l.position);
                let distance = (center - p).length();
                // cone: cos(outer) = -y / x; the map covers the cone and a little more.
                let cos_outer = (-l.cone[1] / l.cone[0].max(1e-6)).clamp(-1.0, 1.0);
                let half = (cos_outer.acos() + 2f32.to_radians()).min(80f32.to_radians());
                let view = Mat4::look_at_rh(p, p + d, up(d));
                let near = (distance - radius).max(1e-3 * radius);
                let proj = Mat4::perspective_rh(2.0 * half, 1.0, near, distance + radius);
                Some((strength / distance.powi(2).max(1e-6), i, proj * view, 2.0 * half.tan()))
            } else {
                None
            }
        })
        .collect();
    out.sort_by(|a, b| b.0.total_cmp(&a.0));
    out.truncate(interface::MAX_SHADOWS);
    out.into_iter().map(|(_, i, m, w)| (i, m, w)).collect()
}

/// The vertex stage (the prelude's), culling and depth test of a pipeline that draws the
/// scene's meshes.
fn mesh_stages(
    module: &wgpu::ShaderModule,
    double_sided: bool,
    depth_write: bool,
) -> (wgpu::VertexState<'_>, wgpu::PrimitiveState, wgpu::DepthStencilState) {
    let vertex = wgpu::VertexState {
        module,
        entry_point: Some(VERTEX_ENTRY),
        compilation_options: Default::default(),
        buffers: &MESH_BUFFERS,
    };
    let primitive =
        wgpu::PrimitiveState { cull_mode: if double_sided { None } else { Some(wgpu::Face::Back) }, ..Default::default() };
    let depth = wgpu::DepthStencilState {
        format: DEPTH_FORMAT,
        depth_write_enabled: Some(depth_write),
        depth_compare: Some(wgpu::CompareFunction::Less),
        stencil: Default::default(),
        bias: Default::default(),
    };
    (vertex, primitive, depth)
}

/// Bind group layouts shared by every pipeline: the frame's (group 0), refraction's.
pub(crate) struct Layouts {
    pub frame: wgpu::BindGroupLayout,
    /// The refraction group: the opaque scene's copy, its depth, a sampler;
    /// for one sample per pixel, then for several (`Layouts::refraction`).
    refraction_by_samples: [wgpu::BindGroupLayout; 2],
    /// The material group of a refracting material that binds no texture.
    pub empty: wgpu::BindGroupLayout,
    /// The shadow pass's group: the frame uniform alone.
    pub shadow: wgpu::BindGroupLayout,
}

fn layout_entry(binding: u32, ty: wgpu::BindingType) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry { binding, visibility: wgpu::ShaderStages::VERTEX_FRAGMENT, ty, count: None }
}

/// What an interface binding is to wgpu; a depth buffer of several samples per pixel
/// where `multisampled`.
pub(crate) fn binding_type(resource: Resource, multisampled: bool) -> wgpu::BindingType {
    match resource {
        Resource::Uniform { dynamic_offset, .. } => wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: dynamic_offset,
            min_binding_size: None,
        },
        Resource::Texture => wgpu::BindingType::Texture {
            sample_type: wgpu::TextureSampleType::Float { filterable: true },
            view_dimension: wgpu::TextureViewDimension::D2,
            multisampled: false,
        },
        Resource::Depth => wgpu::BindingType::Texture {
            sample_type: wgpu::TextureSampleType::Depth,
            view_dimension: wgpu::TextureViewDimension::D2,
            multisampled,
        },
        Resource::StorageRgba16Float => wgpu::BindingType::StorageTexture {
            access: wgpu::StorageTextureAccess::WriteOnly,
            format: wgpu::TextureFormat::Rgba16Float,
            view_dimension: wgpu::TextureViewDimension::D2,
        },
        Resource::Sampler => wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
        Resource::ShadowMap => wgpu::BindingType::Texture {
            sample_type: wgpu::TextureSampleType::Depth,
            view_dimension: wgpu::TextureViewDimension::D2Array,
            multisampled: false,
        },
        Resource::ComparisonSampler => wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Comparison),
    }
}

/// The layout of an interface group, seen by `visibility`.
pub(crate) fn group_layout(
    device: &wgpu::Device,
    label: &str,
    bindings: &[Binding],
    visibility: wgpu::ShaderStages,
    multisampled: bool,
) -> wgpu::BindGroupLayout {
    let entries: Vec<_> = bindings
        .iter()
        .map(|b| wgpu::BindGroupLayoutEntry {
            binding: b.binding,
            visibility,
            ty: binding_type(b.resource, multisampled),
            count: None,
        })
        .collect();
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some(label), entries: &entries })
}

impl Layouts {
    pub fn new(device: &wgpu::Device) -> Self {
        let stages = wgpu::ShaderStages::VERTEX_FRAGMENT;
        let frame = group_layout(device, "frame", &interface::frame::BINDINGS, stages, false);
        let refraction =
            |multisampled| group_layout(device, "refraction", &interface::refraction::BINDINGS, stages, multisampled);
        let empty =
            device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some("no textures"), entries: &[] });
        let shadow = group_layout(device, "shadow", &interface::shadow::BINDINGS, wgpu::ShaderStages::VERTEX, false);
        Self { frame, refraction_by_samples: [refraction(false), refraction(true)], empty, shadow }
    }

    /// The refraction group for a target of `samples` per pixel: the depth
    /// buffer they read is multisampled or not.
    pub fn refraction(&self, samples: u32) -> &wgpu::BindGroupLayout {
        &self.refraction_by_samples[usize::from(samples > 1)]
    }
}

pub(crate) struct Draw {
    pub pipeline: usize,
    pub material: Option<usize>,
    pub mesh: usize,
    /// The elements of `objects` drawn (the instance-rate vertex buffer's range).
    pub instances: std::ops::Range<u32>,
    pub blend: BlendMode,
    pub caster: Caster,
    /// World-space centre, for back-to-front sorting of blended draws (one instance each).
    pub center: Vec3,
}

pub(crate) struct GpuMesh {
    pub vertices: wgpu::Buffer,
    pub indices: wgpu::Buffer,
    pub index_count: u32,
}

pub struct GpuScene {
    pub(crate) meshes: Vec<GpuMesh>,
    pub(crate) pipelines: Vec<wgpu::RenderPipeline>,
    pub(crate) background: wgpu::RenderPipeline,
    pub(crate) material_groups: Vec<wgpu::BindGroup>,
    /// Every instance drawn (`interface::Object`), in the order the draws read them.
    pub(crate) objects: wgpu::Buffer,
    pub(crate) draws: Vec<Draw>,
    /// The material group of refracting materials without textures.
    pub(crate) empty_group: wgpu::BindGroup,
    pub(crate) bounds: ([f32; 3], [f32; 3]),
    /// The scene's punctual lights, or the built-in one when it has none.
    pub(crate) lights: Vec<interface::PunctualLight>,
    /// The shadow pass, where the scene's shaders read a shadow map (`Features::shadows`).
    pub(crate) shadow: Option<ShadowCaster>,
    /// Distinct pipelines the scene draws with (materials with equal shaders share one).
    pub pipeline_count: usize,
    /// Of those, the ones built for it: the others were built for an earlier scene of
    /// the same renderer (`Renderer::forget_pipelines`).
    pub pipelines_built: usize,
    /// The shadow pass's pipelines built for it (2 or 0: they are shared like the others).
    pub shadow_pipelines_built: usize,
    /// A fixed view instead of the turntable's (full-screen timing).
    pub(crate) view_override: Option<crate::View>,
    /// How the frames are shot: the orbit (default) or a scene camera.
    pub(crate) shot: lacquer_schema::camera::Shot,
    /// Samples per pixel of the targets its pipelines draw to.
    pub(crate) samples: u32,
    /// The AOVs its frames also render, and the AOV pipeline of each of `pipelines`
    /// (empty when none are asked for).
    pub(crate) aovs: crate::Aovs,
    pub(crate) aov_pipelines: Vec<wgpu::RenderPipeline>,
}

impl Renderer {
    /// The thin-film LUT for `film_ior` (`interface::material::thin_film_lut`) and its
    /// sampler, built on first use.
    fn thin_film_lut(&self, film_ior: f32) -> (wgpu::TextureView, wgpu::Sampler) {
        let mut luts = self.thin_film_luts.lock().unwrap_or_else(|p| p.into_inner());
        let (w, h) = self.thin_film_lut_size;
        luts.entry((film_ior.to_bits(), w, h))
            .or_insert_with(|| {
                let lut = interface::material::thin_film_lut(w, h, film_ior);
                (upload_texture(self, &lut), sampler_for(&self.device, &lut.info))
            })
            .clone()
    }
}

/// The sampler a texture asks for.
fn sampler_for(device: &wgpu::Device, info: &TextureInfo) -> wgpu::Sampler {
    let s = info.sampler;
    device.create_sampler(&wgpu::SamplerDescriptor {
        label: Some(&info.name),
        address_mode_u: address(s.wrap_s),
        address_mode_v: address(s.wrap_t),
        mag_filter: filter(s.mag_filter),
        min_filter: filter(s.min_filter),
        mipmap_filter: if s.mipmaps { wgpu::MipmapFilterMode::Linear } else { wgpu::MipmapFilterMode::Nearest },
        ..Default::default()
    })
}

/// A texture's mip chain as the GPU holds it: its format, and each level's bytes and
/// bytes a texel.
fn texture_levels(t: &Texture) -> (wgpu::TextureFormat, Vec<std::borrow::Cow<'_, [u8]>>, u32) {
    use std::borrow::Cow;
    // A texture the importer did not decode samples as white.
    let decoded = t.pixels.len() == t.info.width as usize * t.info.height as usize && !t.pixels.is_empty();
    let (w, h) = if decoded { (t.info.width as usize, t.info.height as usize) } else { (1, 1) };
    let mipmaps = t.info.sampler.mipmaps;
    match &t.pixels {
        // 8-bit codes stay 8-bit: sRGB colour in an sRGB format (the sampler decodes it
        // before filtering, as the importer's decoding did), data as unorm.
        Texels::Rgba8 { codes, srgb } if decoded => {
            let format = if *srgb { wgpu::TextureFormat::Rgba8UnormSrgb } else { wgpu::TextureFormat::Rgba8Unorm };
            // Level 0 is the importer's codes themselves, not a copy.
            let mut levels = vec![Cow::Borrowed(codes.as_flattened())];
            let mut mips: Vec<Vec<[u8; 4]>> = Vec::new();
            let (mut lw, mut lh) = (w, h);
            while mipmaps && (lw > 1 || lh > 1) {
                let (next, nw, nh) = half_size_codes(mips.last().map_or(codes, |m| m), lw, lh, *srgb);
                mips.push(next);
                (lw, lh) = (nw, nh);
            }
            levels.extend(mips.into_iter().map(|m| Cow::Owned(m.into_flattened())));
            (format, levels, 4)
        }
        _ => {
            let halves = |l: &[[f32; 4]]| -> Cow<'static, [u8]> {
                let half: Vec<half::f16> = l.iter().flatten().map(|&v| half::f16::from_f32(v)).collect();
                Cow::Owned(bytemuck::cast_slice(&half).to_vec())
            };
            // One float level at a time: the GPU's half floats are what is kept.
            let mut level: Vec<[f32; 4]> = if decoded { t.pixels.iter().collect() } else { vec![[1.0; 4]] };
            let mut bytes = vec![halves(&level)];
            let (mut lw, mut lh) = (w, h);
            while mipmaps && (lw > 1 || lh > 1) {
                let (next, nw, nh) = lacquer_schema::environment::half_size(&level, lw, lh);
                bytes.push(halves(&next));
                (level, lw, lh) = (next, nw, nh);
            }
            (wgpu::TextureFormat::Rgba16Float, bytes, 8)
        }
    }
}

/// The next mip level of 8-bit codes: the box filter of `environment::half_size`, sRGB
/// codes averaged as linear values and encoded again.
fn half_size_codes(codes: &[[u8; 4]], w: usize, h: usize, srgb: bool) -> (Vec<[u8; 4]>, usize, usize) {
    let decode: [f32; 256] = std::array::from_fn(|c| {
        let v = c as f32 / 255.0;
        if srgb {
            lacquer_schema::color::srgb_to_linear(v)
        } else {
            v
        }
    });
    let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
    let mut next = vec![[0u8; 4]; nw * nh];
    for y in 0..nh {
        for x in 0..nw {
            let mut acc = [0.0f32; 4];
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let p = codes[(2 * y + dy).min(h - 1) * w + (2 * x + dx).min(w - 1)];
                for c in 0..3 {
                    acc[c] += decode[p[c] as usize] * 0.25;
                }
                acc[3] += p[3] as f32 / 255.0 * 0.25;
            }
            let unorm = |v: f32| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
            let encode = |v: f32| if srgb { lacquer_schema::color::srgb_encode(v) } else { unorm(v) };
            next[y * nw + x] = [encode(acc[0]), encode(acc[1]), encode(acc[2]), unorm(acc[3])];
        }
    }
    (next, nw, nh)
}

/// Bytes a texture takes on the GPU, its mips included: 4 a texel for 8-bit codes, 8 (half
/// floats) otherwise.
pub fn texture_gpu_bytes(t: &Texture) -> u64 {
    let decoded = t.pixels.len() == t.info.width as usize * t.info.height as usize && !t.pixels.is_empty();
    let (mut w, mut h) = if decoded { (t.info.width as u64, t.info.height as u64) } else { (1, 1) };
    let texel = if decoded && matches!(t.pixels, Texels::Rgba8 { .. }) { 4 } else { 8 };
    let mut total = w * h * texel;
    while t.info.sampler.mipmaps && (w > 1 || h > 1) {
        (w, h) = ((w / 2).max(1), (h / 2).max(1));
        total += w * h * texel;
    }
    total
}

fn upload_texture(r: &Renderer, t: &Texture) -> wgpu::TextureView {
    let (format, levels, texel_bytes) = texture_levels(t);
    let decoded = t.pixels.len() == t.info.width as usize * t.info.height as usize && !t.pixels.is_empty();
    let (w, h) = if decoded { (t.info.width, t.info.height) } else { (1, 1) };
    let texture = r.device.create_texture(&wgpu::TextureDescriptor {
        label: Some(&t.info.name),
        size: wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
        mip_level_count: levels.len() as u32,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    for (mip, level) in levels.iter().enumerate() {
        let (lw, lh) = ((w >> mip).max(1), (h >> mip).max(1));
        r.queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &texture,
                mip_level: mip as u32,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            level,
            wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(lw * texel_bytes), rows_per_image: None },
            wgpu::Extent3d { width: lw, height: lh, depth_or_array_layers: 1 },
        );
    }
    texture.create_view(&Default::default())
}

fn address(w: Wrap) -> wgpu::AddressMode {
    match w {
        Wrap::Repeat => wgpu::AddressMode::Repeat,
        Wrap::MirroredRepeat => wgpu::AddressMode::MirrorRepeat,
        Wrap::ClampToEdge => wgpu::AddressMode::ClampToEdge,
    }
}

fn filter(f: Filter) -> wgpu::FilterMode {
    match f {
        Filter::Nearest => wgpu::FilterMode::Nearest,
        Filter::Linear => wgpu::FilterMode::Linear,
    }
}

impl Renderer {
    fn material_pipeline(
        &self,
        module: &wgpu::ShaderModule,
        texture_count: usize,
        uniform: bool,
        blend: BlendMode,
        double_sided: bool,
        samples: u32,
    ) -> Result<(wgpu::RenderPipeline, Option<wgpu::BindGroupLayout>), RenderError> {
        let device = &self.device;
        // The material group as `interface::material` lays it out.
        let material_layout = (texture_count > 0 || uniform).then(|| {
            use interface::material;
            let mut entries: Vec<_> = (0..texture_count)
                .flat_map(|k| {
                    [
                        layout_entry(material::texture(k), binding_type(Resource::Texture, false)),
                        layout_entry(material::sampler(k), binding_type(Resource::Sampler, false)),
                    ]
                })
                .collect();
            if uniform {
                let params = Resource::Uniform { wgsl_struct: material::PARAMS_STRUCT, dynamic_offset: false };
                entries.push(layout_entry(material::params(texture_count), binding_type(params, false)));
            }
            device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some("material"), entries: &entries })
        });
        let refracts = blend == BlendMode::Refraction;
        // Indexed by group: frame, material, refraction (`interface`).
        let groups = [
            Some(&self.layouts.frame),
            Some(material_layout.as_ref().unwrap_or(&self.layouts.empty)),
            Some(self.layouts.refraction(samples)),
        ];
        let count = if refracts {
            3
        } else if material_layout.is_some() {
            2
        } else {
            1
        };
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("material"),
            bind_group_layouts: &groups[..count],
            immediate_size: 0,
        });
        let pipeline = self.checked("material pipeline", || {
            let blend_state = match blend {
                // Refraction composites in the shader, from the copy of the opaque scene.
                BlendMode::Opaque | BlendMode::Refraction => None,
                BlendMode::PremultipliedAlpha => Some(wgpu::BlendState::PREMULTIPLIED_ALPHA_BLENDING),
                // colour + transmittance * what lies behind; alpha (coverage, for a
                // transparent background) 1 - mean transmittance over what lies behind.
                BlendMode::DualSource => Some(wgpu::BlendState {
                    color: wgpu::BlendComponent {
                        src_factor: wgpu::BlendFactor::One,
                        dst_factor: wgpu::BlendFactor::Src1,
                        operation: wgpu::BlendOperation::Add,
                    },
                    alpha: wgpu::BlendComponent {
                        src_factor: wgpu::BlendFactor::One,
                        dst_factor: wgpu::BlendFactor::Src1Alpha,
                        operation: wgpu::BlendOperation::Add,
                    },
                }),
            };
            let (vertex, primitive, depth_stencil) = mesh_stages(module, double_sided, blend == BlendMode::Opaque);
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some("material"),
                layout: Some(&layout),
                vertex,
                primitive,
                depth_stencil: Some(depth_stencil),
                multisample: wgpu::MultisampleState { count: samples, ..Default::default() },
                fragment: Some(wgpu::FragmentState {
                    module,
                    entry_point: Some(FRAGMENT_ENTRY),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: COLOR_FORMAT,
                        blend: blend_state,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: self.pipeline_cache(),
            })
        })?;
        Ok((pipeline, material_layout))
    }

    /// The shadow pass's pipeline: depth only, back faces culled unless `double_sided`, the
    /// depth pushed back by its slope (the receivers' offset does the rest).
    fn shadow_pipeline(&self, double_sided: bool) -> Result<wgpu::RenderPipeline, RenderError> {
        let device = &self.device;
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("shadow"),
            bind_group_layouts: &[Some(&self.layouts.shadow)],
            immediate_size: 0,
        });
        self.checked("shadow pipeline", || {
            let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("shadow"),
                source: wgpu::ShaderSource::Wgsl(interface::shadow_wgsl().into()),
            });
            let vertex = wgpu::VertexState {
                module: &module,
                entry_point: Some(interface::SHADOW_VERTEX_ENTRY),
                compilation_options: Default::default(),
                buffers: &MESH_BUFFERS,
            };
            let primitive = wgpu::PrimitiveState {
                cull_mode: if double_sided { None } else { Some(wgpu::Face::Back) },
                ..Default::default()
            };
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some("shadow"),
                layout: Some(&layout),
                vertex,
                primitive,
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: crate::SHADOW_FORMAT,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: Default::default(),
                    bias: wgpu::DepthBiasState { constant: 0, slope_scale: 1.0, clamp: 0.0 },
                }),
                multisample: Default::default(),
                fragment: None,
                multiview_mask: None,
                cache: self.pipeline_cache(),
            })
        })
    }

    fn background_pipeline(&self, samples: u32) -> Result<wgpu::RenderPipeline, RenderError> {
        let device = &self.device;
        let source = interface::background_wgsl();
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("background"),
            bind_group_layouts: &[Some(&self.layouts.frame)],
            immediate_size: 0,
        });
        self.checked("background pipeline", || {
            let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("background"),
                source: wgpu::ShaderSource::Wgsl(source.into()),
            });
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some("background"),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module: &module,
                    entry_point: Some(interface::BACKGROUND_VERTEX_ENTRY),
                    compilation_options: Default::default(),
                    buffers: &[],
                },
                primitive: Default::default(),
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(false),
                    depth_compare: Some(wgpu::CompareFunction::Always),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: wgpu::MultisampleState { count: samples, ..Default::default() },
                fragment: Some(wgpu::FragmentState {
                    module: &module,
                    entry_point: Some(interface::BACKGROUND_FRAGMENT_ENTRY),
                    compilation_options: wgpu::PipelineCompilationOptions {
                        constants: &[("BACKGROUND_LOD", self.background.lod())],
                        ..Default::default()
                    },
                    targets: &[Some(wgpu::ColorTargetState {
                        format: COLOR_FORMAT,
                        blend: None,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: self.pipeline_cache(),
            })
        })
    }

    /// The AOV pass's pipeline of a material shader compiled with `aovs` (its `aov_fs`
    /// entry point: the mask and normal map applied), one colour target per AOV asked
    /// for, drawn into its own single-sampled depth buffer (AOVs are not antialiased).
    fn aov_pipeline(
        &self,
        module: &wgpu::ShaderModule,
        material_layout: Option<&wgpu::BindGroupLayout>,
        double_sided: bool,
        aovs: crate::Aovs,
    ) -> Result<wgpu::RenderPipeline, RenderError> {
        let device = &self.device;
        let groups = [Some(&self.layouts.frame), material_layout];
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("aov"),
            bind_group_layouts: &groups[..if material_layout.is_some() { 2 } else { 1 }],
            immediate_size: 0,
        });
        let target = |format| Some(wgpu::ColorTargetState { format, blend: None, write_mask: wgpu::ColorWrites::ALL });
        let targets = [
            if aovs.normal { target(crate::aov::NORMAL_FORMAT) } else { None },
            if aovs.depth { target(crate::aov::Z_FORMAT) } else { None },
        ];
        self.checked("aov pipeline", || {
            let (vertex, primitive, depth_stencil) = mesh_stages(module, double_sided, true);
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some("aov"),
                layout: Some(&layout),
                vertex,
                primitive,
                depth_stencil: Some(depth_stencil),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module,
                    entry_point: Some(AOV_ENTRY),
                    compilation_options: Default::default(),
                    targets: &targets,
                }),
                multiview_mask: None,
                cache: self.pipeline_cache(),
            })
        })
    }

    /// Uploads geometry and textures and builds one pipeline per distinct material shader,
    /// for frames of `MSAA_SAMPLES` per pixel; `compiled` is compiled with
    /// `compile_options`, with the AOVs of `set_aovs`.
    pub fn upload_scene(&self, scene: &Scene, compiled: &CompiledScene) -> Result<GpuScene, RenderError> {
        self.upload_scene_for(scene, compiled, MSAA_SAMPLES, self.aovs)
    }

    /// `upload_scene` for frames of `samples` per pixel (`check_samples`) that also render
    /// `aovs`; `compiled` is compiled with `multisampled` set to `samples > 1`.
    // A pipeline is built between the lookup and the insert, with `?` on the way.
    #[allow(clippy::map_entry)]
    pub fn upload_scene_for(
        &self,
        scene: &Scene,
        compiled: &CompiledScene,
        samples: u32,
        aovs: crate::Aovs,
    ) -> Result<GpuScene, RenderError> {
        let device = &self.device;
        crate::check_samples(samples).map_err(RenderError::Scene)?;
        if let Some(cm) = compiled.materials.iter().find(|cm| aovs.any() && !cm.features.aovs) {
            return Err(RenderError::Scene(format!("material `{}` was compiled without the AOV entry point", cm.name)));
        }
        // Only a refracting shader reads the depth buffer, so only its text depends on it.
        let refracting = |cm: &&lacquer_compiler::CompiledMaterial| cm.blend == BlendMode::Refraction;
        if let Some(cm) = compiled.materials.iter().filter(refracting).find(|cm| cm.features.multisampled != (samples > 1)) {
            return Err(RenderError::Scene(format!(
                "material `{}` was compiled for {} target, the frames have {samples} sample(s) per pixel",
                cm.name,
                if cm.features.multisampled { "a multisampled" } else { "a single-sampled" }
            )));
        }
        let bounds = scene.bounds().ok_or_else(|| RenderError::Scene("the scene has nothing to draw".into()))?;
        let meshes: Vec<GpuMesh> = scene
            .meshes
            .iter()
            .map(|m| {
                let vertices: Vec<interface::Vertex> = (0..m.positions.len())
                    .map(|i| interface::Vertex {
                        position: m.positions[i],
                        normal: m.normals.get(i).copied().unwrap_or([0.0, 1.0, 0.0]),
                        uv0: m.uv0.get(i).copied().unwrap_or_default(),
                        uv1: m.uv1.as_ref().and_then(|u| u.get(i).copied()).unwrap_or_default(),
                        tangent: m.tangents.as_ref().and_then(|t| t.get(i).copied()).unwrap_or_default(),
                        uv2: m.extra_uvs.first().and_then(|u| u.get(i).copied()).unwrap_or_default(),
                        uv3: m.extra_uvs.get(1).and_then(|u| u.get(i).copied()).unwrap_or_default(),
                        color: m.colors.as_ref().and_then(|c| c.get(i).copied()).unwrap_or([1.0; 4]),
                    })
                    .collect();
                GpuMesh {
                    vertices: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                        label: Some(&m.name),
                        contents: bytemuck::cast_slice(&vertices),
                        usage: wgpu::BufferUsages::VERTEX,
                    }),
                    indices: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                        label: Some(&m.name),
                        contents: bytemuck::cast_slice(&m.indices),
                        usage: wgpu::BufferUsages::INDEX,
                    }),
                    index_count: m.indices.len() as u32,
                }
            })
            .collect();

        let max = self.device.limits().max_texture_dimension_2d;
        if let Some(t) = scene.textures.iter().find(|t| t.info.width > max || t.info.height > max) {
            return Err(RenderError::Scene(format!(
                "texture `{}` is {}x{}; this device allows at most {max}x{max}",
                t.info.name, t.info.width, t.info.height
            )));
        }
        let views: Vec<wgpu::TextureView> = scene.textures.iter().map(|t| upload_texture(self, t)).collect();
        let samplers: Vec<wgpu::Sampler> = scene.textures.iter().map(|t| sampler_for(device, &t.info)).collect();

        // Pipelines by key; a bind group per material that samples textures.
        let mut pipeline_index: HashMap<u64, (usize, Option<wgpu::BindGroupLayout>)> = HashMap::new();
        let mut pipelines = Vec::new();
        let mut pipelines_built = 0;
        let mut aov_pipelines = Vec::new();
        let mut material_groups = Vec::new();
        let mut material_slots = Vec::with_capacity(compiled.materials.len());
        for cm in &compiled.materials {
            let key = cm.variant;
            if !pipeline_index.contains_key(&key) {
                let shared_key = (key, samples, aovs);
                let cached = self.material_pipelines.lock().unwrap().get(&shared_key).cloned();
                let shared = match cached {
                    Some(p) => p,
                    None => {
                        // One module (wgpu parses and validates it once) for both entry points.
                        let module = self.checked("material shader", || {
                            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                                label: Some(&cm.name),
                                source: wgpu::ShaderSource::Wgsl(cm.wgsl.as_str().into()),
                            })
                        })?;
                        let (pipeline, layout) = self.material_pipeline(
                            &module,
                            cm.material_bindings(),
                            !cm.params.is_empty(),
                            cm.blend,
                            cm.double_sided,
                            samples,
                        )?;
                        let aov = match aovs.any() {
                            true => Some(self.aov_pipeline(&module, layout.as_ref(), cm.double_sided, aovs)?),
                            false => None,
                        };
                        let p = crate::device::MaterialPipeline { pipeline, layout, aov };
                        self.material_pipelines.lock().unwrap().insert(shared_key, p.clone());
                        pipelines_built += 1;
                        p
                    }
                };
                pipelines.push(shared.pipeline);
                aov_pipelines.extend(shared.aov);
                pipeline_index.insert(key, (pipelines.len() - 1, shared.layout));
            }
            let (pipeline, layout) = &pipeline_index[&key];
            let group = match layout {
                None => None,
                Some(layout) => {
                    let lut = cm.thin_film_ior.map(|ior| self.thin_film_lut(ior));
                    let resources: Vec<(&wgpu::TextureView, &wgpu::Sampler)> = cm
                        .textures
                        .iter()
                        .map(|&t| (&views[t], &samplers[t]))
                        .chain(lut.as_ref().map(|(view, sampler)| (view, sampler)))
                        .collect();
                    let params = (!cm.params.is_empty()).then(|| {
                        device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                            label: Some(&cm.name),
                            contents: bytemuck::cast_slice(&cm.params),
                            usage: wgpu::BufferUsages::UNIFORM,
                        })
                    });
                    let mut entries: Vec<_> = resources
                        .iter()
                        .enumerate()
                        .flat_map(|(k, (view, sampler))| {
                            use interface::material;
                            [
                                wgpu::BindGroupEntry {
                                    binding: material::texture(k),
                                    resource: wgpu::BindingResource::TextureView(view),
                                },
                                wgpu::BindGroupEntry {
                                    binding: material::sampler(k),
                                    resource: wgpu::BindingResource::Sampler(sampler),
                                },
                            ]
                        })
                        .collect();
                    if let Some(buffer) = &params {
                        entries.push(wgpu::BindGroupEntry {
                            binding: interface::material::params(resources.len()),
                            resource: buffer.as_entire_binding(),
                        });
                    }
                    material_groups.push(device.create_bind_group(&wgpu::BindGroupDescriptor {
                        label: Some(&cm.name),
                        layout,
                        entries: &entries,
                    }));
                    Some(material_groups.len() - 1)
                }
            };
            material_slots.push((*pipeline, group, cm.blend, cm.double_sided));
        }

        let (objects, draws) = instanced_draws(scene, |mesh| {
            let (pipeline, group, blend, double_sided) = material_slots[compiled.index_for_mesh(mesh)];
            (pipeline, group, blend, caster(mesh.material.and_then(|m| scene.materials.get(m)), double_sided))
        });
        let objects = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("instances"),
            // Never empty: a scene without an instance to draw has no bounds, refused above.
            contents: bytemuck::cast_slice(&objects),
            usage: wgpu::BufferUsages::VERTEX,
        });
        if scene.lights.len() > interface::MAX_LIGHTS {
            return Err(RenderError::Scene(format!(
                "{} punctual lights; the renderer takes at most {}",
                scene.lights.len(),
                interface::MAX_LIGHTS
            )));
        }
        let mut lights: Vec<interface::PunctualLight> =
            scene.lights_or_default(self.default_light).iter().map(punctual_light).collect();
        let shadowed = if compiled.materials.iter().any(|cm| cm.features.shadows) {
            shadowed_lights(&lights, bounds)
        } else {
            Vec::new()
        };
        let mut shadow_pipelines_built = 0;
        let shadow = if shadowed.is_empty() {
            None
        } else {
            let mut views = Vec::with_capacity(shadowed.len());
            let mut groups = Vec::with_capacity(shadowed.len());
            for (layer, &(light, view_proj, width)) in shadowed.iter().enumerate() {
                lights[light].cone[2] = layer as f32;
                lights[light].cone[3] = width;
                let view = interface::ShadowView { view_proj: view_proj.to_cols_array_2d() };
                let buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("shadow view"),
                    contents: bytemuck::bytes_of(&view),
                    usage: wgpu::BufferUsages::UNIFORM,
                });
                groups.push(device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("shadow view"),
                    layout: &self.layouts.shadow,
                    entries: &[wgpu::BindGroupEntry {
                        binding: interface::shadow::VIEW.binding,
                        resource: buffer.as_entire_binding(),
                    }],
                }));
                views.push(view);
            }
            let cached = self.shadow_pipelines.lock().unwrap().clone();
            let pipelines = match cached {
                Some(p) => p,
                None => {
                    let p = [self.shadow_pipeline(false)?, self.shadow_pipeline(true)?];
                    *self.shadow_pipelines.lock().unwrap() = Some(p.clone());
                    shadow_pipelines_built = 2;
                    p
                }
            };
            Some(ShadowCaster { pipelines, views, groups })
        };
        let background = self.background_pipeline(samples)?;
        let empty_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("no textures"),
            layout: &self.layouts.empty,
            entries: &[],
        });
        self.take_errors("uploading the scene")?;
        Ok(GpuScene {
            meshes,
            pipeline_count: pipelines.len(),
            pipelines_built,
            shadow_pipelines_built,
            pipelines,
            background,
            material_groups,
            objects,
            draws,
            bounds,
            lights,
            shadow,
            empty_group,
            view_override: None,
            shot: Default::default(),
            samples,
            aovs,
            aov_pipelines,
        })
    }
}

impl GpuScene {
    /// Draw calls a frame makes for the scene (before the background and the AOVs): one
    /// per mesh drawn opaque, one per blended instance.
    pub fn draw_count(&self) -> usize {
        self.draws.len()
    }

    /// Shoots every frame from now on as `shot` (the orbit, or a scene camera).
    pub fn set_shot(&mut self, shot: lacquer_schema::camera::Shot) {
        self.shot = shot;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texture(pixels: Texels, size: u32, mipmaps: bool) -> Texture {
        let info = TextureInfo {
            name: "t".into(),
            source: "t.png".into(),
            width: size,
            height: size,
            color_space: lacquer_schema::ColorSpace::Srgb,
            sampler: lacquer_schema::Sampler { mipmaps, ..Default::default() },
            stats: None,
        };
        Texture { info, pixels }
    }

    #[test]
    fn srgb_mips_average_the_decoded_values() {
        // Black and white: the linear mean is 0.5, sRGB code 188 (not the codes' mean, 128).
        let codes = [[0, 0, 0, 0], [255, 255, 255, 255], [0, 0, 0, 0], [255, 255, 255, 255]];
        assert_eq!(half_size_codes(&codes, 2, 2, true), (vec![[188, 188, 188, 128]], 1, 1));
        assert_eq!(half_size_codes(&codes, 2, 2, false), (vec![[128, 128, 128, 128]], 1, 1));
        // An odd edge repeats its last texel, as `environment::half_size` does.
        assert_eq!(half_size_codes(&[[10, 20, 30, 40]; 3], 3, 1, false).0, vec![[10, 20, 30, 40]]);
    }

    #[test]
    fn eight_bit_textures_take_four_bytes_a_texel_on_the_gpu() {
        let n = 64 * 64;
        let codes = texture(Texels::Rgba8 { codes: vec![[1, 2, 3, 4]; n], srgb: true }, 64, true);
        let floats = texture(Texels::Linear(vec![[0.5; 4]; n]), 64, true);
        // 64x64 down to 1x1: 5461 texels.
        assert_eq!(texture_gpu_bytes(&codes), 5461 * 4);
        assert_eq!(texture_gpu_bytes(&floats), 5461 * 8);
        let (format, levels, _) = texture_levels(&codes);
        assert_eq!(format, wgpu::TextureFormat::Rgba8UnormSrgb);
        assert_eq!(levels.iter().map(|l| l.len() as u64).sum::<u64>(), texture_gpu_bytes(&codes));
        assert!(matches!(levels[0], std::borrow::Cow::Borrowed(_)), "level 0 is the importer's codes, not a copy");
        let linear = texture(Texels::Rgba8 { codes: vec![[1, 2, 3, 4]; n], srgb: false }, 64, false);
        assert_eq!(texture_levels(&linear).0, wgpu::TextureFormat::Rgba8Unorm);
        assert_eq!(texture_gpu_bytes(&linear), n as u64 * 4);
        assert_eq!(texture_levels(&floats).0, wgpu::TextureFormat::Rgba16Float);
        // 4096 x 4096 with mips: 22,369,621 texels, 85.3 MiB as codes, 170.7 MiB as half floats.
        let big = |t: Texels| texture(t, 4096, true);
        assert_eq!(texture_gpu_bytes(&big(Texels::Rgba8 { codes: vec![[0; 4]; 4096 * 4096], srgb: true })), 22_369_621 * 4);
    }
}
