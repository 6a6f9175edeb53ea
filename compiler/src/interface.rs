//! The shader interface, declared once: what the renderer binds, fills and compiles, and
//! what every shader the compiler writes declares for it.
//!
//! - the bind groups and their bindings (`frame`, `material`, `refraction`, and
//!   the IBL `kernels`' own group), from which the renderer builds its layouts and the
//!   shaders get their `@group @binding` declarations;
//! - the uniform structs, each declared once with `uniform_struct!`: the Rust type the
//!   renderer fills and, from the same declaration, the WGSL struct the shaders read;
//! - the vertex layouts (`Vertex`, `VERTEX_ATTRIBUTES`; per instance `Object`,
//!   `INSTANCE_ATTRIBUTES`) and the entry points;
//! - the fixed shaders the renderer compiles (`background_wgsl`, `kernels::wgsl`) and the
//!   data its shaders sample besides the scene's (`material::thin_film_lut`).
//!
//! `compiler/tests/interface.rs` parses every shader with naga and holds each Rust struct's
//! size, alignment and field offsets to naga's layout of the WGSL struct of the same name.

use std::fmt::Write;
use std::mem::offset_of;

use crate::features::{specialise, Features};

/// Entry points of every material shader.
pub const VERTEX_ENTRY: &str = "vs_main";
pub const FRAGMENT_ENTRY: &str = "fs_main";
/// The AOV pass's entry point, in shaders compiled with `CompileOptions::aovs`.
pub const AOV_ENTRY: &str = "aov_fs";

/// Punctual lights a frame holds (`Frame::lights`; the WGSL constant `MAX_LIGHTS`).
pub const MAX_LIGHTS: usize = lacquer_schema::limits::MAX_LIGHTS;
/// Lights that cast shadows, the strongest directional and spot lights (`Frame::shadow_views`;
/// the WGSL constant `MAX_SHADOWS`): each costs the frame a depth pass.
pub const MAX_SHADOWS: usize = 4;
/// `PunctualLight::direction`'s w: the light's kind.
pub const LIGHT_DIRECTIONAL: f32 = 0.0;
pub const LIGHT_POINT: f32 = 1.0;
pub const LIGHT_SPOT: f32 = 2.0;

/// Size, alignment and fields (by name) of a Rust uniform struct: what naga's layout of
/// the WGSL struct of the same name must equal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StructLayout {
    pub name: &'static str,
    pub size: usize,
    pub align: usize,
    pub fields: &'static [Field],
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Field {
    pub name: &'static str,
    pub offset: usize,
    pub size: usize,
}

/// The Rust type of a WGSL type the interface uses.
macro_rules! rust_type {
    (f32) => {
        f32
    };
    (u32) => {
        u32
    };
    (vec4f) => {
        [f32; 4]
    };
    (vec4u) => {
        [u32; 4]
    };
    (mat4x4f) => {
        [[f32; 4]; 4]
    };
    (array<$t:ident, $n:ident>) => {
        [$t; $n]
    };
}

/// Its WGSL spelling.
macro_rules! wgsl_type {
    (array<$t:ident, $n:ident>) => {
        concat!("array<", stringify!($t), ", ", stringify!($n), ">")
    };
    ($t:ident) => {
        stringify!($t)
    };
}

/// A uniform struct from one declaration: the `#[repr(C)]` Rust struct (16-byte aligned,
/// as WGSL aligns a struct of vectors; `Pod`, so it is uploaded as it is), its WGSL text
/// (`NAME::WGSL`, field docs as comments) and its layout (`NAME::LAYOUT`).
macro_rules! uniform_struct {
    (
        $(#[doc = $doc:literal])*
        pub struct $name:ident {
            $( $(#[doc = $fdoc:literal])* $field:ident : $wgsl:ident $(< $inner:ident, $len:ident >)? ),* $(,)?
        }
    ) => {
        $(#[doc = $doc])*
        #[repr(C, align(16))]
        #[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
        pub struct $name {
            $( $(#[doc = $fdoc])* pub $field: rust_type!($wgsl $(< $inner, $len >)?), )*
        }

        impl $name {
            pub const NAME: &'static str = stringify!($name);
            /// The WGSL declaration of this struct.
            pub const WGSL: &'static str = concat!(
                "struct ", stringify!($name), " {\n",
                $( $("    //", $fdoc, "\n",)* "    ", stringify!($field), ": ", wgsl_type!($wgsl $(< $inner, $len >)?), ",\n", )*
                "}\n"
            );
            pub const LAYOUT: StructLayout = StructLayout {
                name: stringify!($name),
                size: std::mem::size_of::<$name>(),
                align: std::mem::align_of::<$name>(),
                fields: &[$( Field {
                    name: stringify!($field),
                    offset: offset_of!($name, $field),
                    size: std::mem::size_of::<rust_type!($wgsl $(< $inner, $len >)?)>(),
                } ),*],
            };
        }
    };
}

uniform_struct! {
    /// A punctual light (KHR_lights_punctual), one of `Frame::lights`.
    pub struct PunctualLight {
        /// xyz: world position; w: range (0: unlimited).
        position: vec4f,
        /// xyz: direction the light travels; w: kind (LIGHT_DIRECTIONAL, LIGHT_POINT, LIGHT_SPOT).
        direction: vec4f,
        /// rgb: colour times intensity.
        color: vec4f,
        /// x, y: spot cone scale and offset on cos(angle) (KHR_lights_punctual's formula);
        /// z: the light's layer of `frame::SHADOW_MAP` (-1: it casts no shadow); w: the
        /// width the shadow map covers, in scene units (directional) or per unit of
        /// distance from the light (spot).
        cone: vec4f,
    }
}

uniform_struct! {
    /// One layer of the shadow map: world to the clip space of the light's view (an
    /// orthographic view along a directional light framing the scene's bounding sphere, a
    /// perspective one from a spot light over its cone).
    pub struct ShadowView {
        view_proj: mat4x4f,
    }
}

uniform_struct! {
    /// What every draw of a frame reads (`frame::FRAME`): camera, environment, lights.
    pub struct Frame {
        view_proj: mat4x4f,
        inv_view_proj: mat4x4f,
        camera_pos: vec4f,
        /// x: number of pre-filtered specular mips; y: environment intensity.
        env: vec4f,
        /// x, y: frame size in pixels; z: mips of the opaque scene's copy; w: the
        /// projection's vertical scale (1 / tan(fov / 2)).
        viewport: vec4f,
        /// x: lights in use.
        light_count: vec4u,
        lights: array<PunctualLight, MAX_LIGHTS>,
        /// The shadow map's layers (`PunctualLight::cone`'s z picks one).
        shadow_views: array<ShadowView, MAX_SHADOWS>,
        /// x: one shadow-map texel in texture coordinates (1 / its side).
        shadow: vec4f,
    }
}

uniform_struct! {
    /// The IBL kernels' parameters (`kernels::PARAMS`).
    pub struct KernelParams {
        /// prefilter: x roughness of the mip, y samples, z source mips, w source width;
        /// irradiance: x source mip, y samples; dfg: y samples.
        p: vec4f,
    }
}

/// Every uniform struct of fixed size (the material's `MaterialParams` is sized per
/// shader: see `material::params_wgsl`).
pub const STRUCTS: [StructLayout; 4] = [PunctualLight::LAYOUT, ShadowView::LAYOUT, Frame::LAYOUT, KernelParams::LAYOUT];

/// What a binding holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Resource {
    /// A uniform buffer holding the named struct; `dynamic_offset`: bound at an offset
    /// given per draw.
    Uniform { wgsl_struct: &'static str, dynamic_offset: bool },
    /// `texture_2d<f32>`, filterable.
    Texture,
    /// The depth buffer: `texture_depth_multisampled_2d` in shaders with the
    /// MULTISAMPLED feature, else `texture_depth_2d`.
    Depth,
    /// `texture_storage_2d<rgba16float, write>`.
    StorageRgba16Float,
    /// A filtering `sampler`.
    Sampler,
    /// `texture_depth_2d_array`, single-sampled: a layer per shadowed light.
    ShadowMap,
    /// A comparison `sampler_comparison` (linear: 2x2 percentage-closer filtering).
    ComparisonSampler,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Binding {
    pub binding: u32,
    /// The shader variable's name.
    pub name: &'static str,
    pub resource: Resource,
}

/// Group 0: what every draw of a frame shares.
pub mod frame {
    use super::{Binding, Resource};
    pub const GROUP: u32 = 0;
    pub const FRAME: Binding = Binding {
        binding: 0,
        name: "frame",
        resource: Resource::Uniform { wgsl_struct: super::Frame::NAME, dynamic_offset: false },
    };
    /// The environment's GGX pre-filtered mips.
    pub const ENV_SPECULAR: Binding = Binding { binding: 1, name: "env_specular", resource: Resource::Texture };
    pub const ENV_IRRADIANCE: Binding = Binding { binding: 2, name: "env_irradiance", resource: Resource::Texture };
    /// Split-sum DFG scale and bias, Charlie sheen albedo.
    pub const DFG_LUT: Binding = Binding { binding: 3, name: "dfg_lut", resource: Resource::Texture };
    /// Linear, clamped: the LUTs.
    pub const CLAMP_SAMPLER: Binding = Binding { binding: 4, name: "clamp_sampler", resource: Resource::Sampler };
    /// Linear with mips, wrapping in u: the environment.
    pub const ENV_SAMPLER: Binding = Binding { binding: 5, name: "env_sampler", resource: Resource::Sampler };
    /// The depth of what each shadowed light sees (`Frame::shadow_views`), drawn by the
    /// shadow passes (`shadow_wgsl`) before the frame's; one 1x1 layer when nothing casts.
    pub const SHADOW_MAP: Binding = Binding { binding: 6, name: "shadow_map", resource: Resource::ShadowMap };
    pub const SHADOW_SAMPLER: Binding = Binding { binding: 7, name: "shadow_sampler", resource: Resource::ComparisonSampler };
    pub const BINDINGS: [Binding; 8] =
        [FRAME, ENV_SPECULAR, ENV_IRRADIANCE, DFG_LUT, CLAMP_SAMPLER, ENV_SAMPLER, SHADOW_MAP, SHADOW_SAMPLER];
}

/// The shadow pass's group 0, one per layer: its view alone (the frame group holds the
/// shadow map the pass draws into).
pub mod shadow {
    use super::{Binding, Resource};
    pub const GROUP: u32 = 0;
    pub const VIEW: Binding = Binding {
        binding: 0,
        name: "caster",
        resource: Resource::Uniform { wgsl_struct: super::ShadowView::NAME, dynamic_offset: false },
    };
    pub const BINDINGS: [Binding; 1] = [VIEW];
}

/// Group 1: the material's own resources, as many as its shader reads
/// (`CompiledMaterial::material_bindings`): its textures in `CompiledMaterial::textures`
/// order, then the thin-film LUT if it has one, each a texture and its sampler; then its
/// uniform if its values are read from one.
pub mod material {
    use lacquer_schema::{ColorSpace, Filter, Sampler, Texture, TextureInfo, Wrap};

    pub const GROUP: u32 = 1;
    /// The WGSL struct of the material's uniform.
    pub const PARAMS_STRUCT: &str = "MaterialParams";
    /// One value of the material's uniform (`MaterialParams::v[i]`).
    pub type Param = [f32; 4];

    /// Texture `k` of the group (the LUT is texture `textures.len()`).
    pub const fn texture(k: usize) -> u32 {
        2 * k as u32
    }

    pub const fn sampler(k: usize) -> u32 {
        2 * k as u32 + 1
    }

    /// The uniform, after `pairs` texture and sampler pairs.
    pub const fn params(pairs: usize) -> u32 {
        2 * pairs as u32
    }

    /// The declaration of a uniform of `len` values after `pairs` texture pairs.
    pub fn params_wgsl(len: usize, pairs: usize) -> String {
        format!(
            "struct {PARAMS_STRUCT} {{\n    v: array<vec4f, {len}>,\n}}\n@group({GROUP}) @binding({}) var<uniform> params: {PARAMS_STRUCT};\n",
            params(pairs)
        )
    }

    /// The thin-film LUT a material with a film of `film_ior` samples
    /// (`CompiledMaterial::thin_film_ior`): `thin_film::build_lut` at the size asked for, as a
    /// linear texture sampled bilinearly and clamped, without mips.
    pub fn thin_film_lut(width: u32, height: u32, film_ior: f32) -> Texture {
        let lut = crate::thin_film::build_lut(width, height, film_ior);
        let info = TextureInfo {
            name: format!("thin-film LUT, film IOR {film_ior}"),
            source: "thin_film::build_lut".into(),
            width: lut.width,
            height: lut.height,
            color_space: ColorSpace::Linear,
            sampler: Sampler {
                wrap_s: Wrap::ClampToEdge,
                wrap_t: Wrap::ClampToEdge,
                mag_filter: Filter::Linear,
                min_filter: Filter::Linear,
                mipmaps: false,
            },
            stats: None,
        };
        Texture { info, pixels: lut.rgba.into() }
    }
}

/// Group 2 of refracting materials (the REFRACTION feature): the opaque scene's copy.
pub mod refraction {
    use super::{Binding, Resource};
    pub const GROUP: u32 = 2;
    /// The opaque scene, resolved, with its mip chain.
    pub const SCENE_COPY: Binding = Binding { binding: 0, name: "scene_copy", resource: Resource::Texture };
    /// Its depth buffer, as many samples per pixel as the frame.
    pub const SCENE_DEPTH: Binding = Binding { binding: 1, name: "scene_depth", resource: Resource::Depth };
    pub const SCENE_SAMPLER: Binding = Binding { binding: 2, name: "scene_sampler", resource: Resource::Sampler };
    pub const BINDINGS: [Binding; 3] = [SCENE_COPY, SCENE_DEPTH, SCENE_SAMPLER];
}

/// The IBL precomputation's compute kernels (and the opaque copy's mip chain): one group
/// 0 of their own, one dispatch per target texture.
pub mod kernels {
    use super::{Binding, Resource};
    pub const GROUP: u32 = 0;
    pub const PARAMS: Binding = Binding {
        binding: 0,
        name: "params",
        resource: Resource::Uniform { wgsl_struct: super::KernelParams::NAME, dynamic_offset: false },
    };
    pub const SOURCE: Binding = Binding { binding: 1, name: "src", resource: Resource::Texture };
    pub const SOURCE_SAMPLER: Binding = Binding { binding: 2, name: "src_sampler", resource: Resource::Sampler };
    pub const TARGET: Binding = Binding { binding: 3, name: "dst", resource: Resource::StorageRgba16Float };
    pub const BINDINGS: [Binding; 4] = [PARAMS, SOURCE, SOURCE_SAMPLER, TARGET];

    /// Entry points: one level of a box-filtered mip chain, the GGX pre-filtered
    /// specular mips, the diffuse irradiance, the DFG LUT.
    pub const DOWNSAMPLE: &str = "downsample";
    pub const PREFILTER: &str = "prefilter";
    pub const IRRADIANCE: &str = "irradiance";
    pub const DFG: &str = "dfg";

    /// The kernels' shader: their group, the BRDF terms the material shaders evaluate
    /// (the LUTs integrate exactly those; sheen included) and the kernels.
    pub fn wgsl() -> String {
        let brdf = crate::features::specialise(crate::BRDF, &crate::Features { sheen: true, ..Default::default() })
            .expect("the BRDF's feature blocks are balanced (a test checks)");
        let mut w = String::new();
        w.push_str(super::KernelParams::WGSL);
        super::declare_group(&mut w, GROUP, &BINDINGS);
        format!("{w}\n{brdf}\n{}", include_str!("wgsl/ibl.wgsl"))
    }
}

/// Entry points of the environment drawn behind the scene (`background_wgsl`).
pub const BACKGROUND_VERTEX_ENTRY: &str = "bg_vs";
pub const BACKGROUND_FRAGMENT_ENTRY: &str = "bg_fs";

/// The environment behind the scene, drawn first as a full-screen triangle with group 0
/// (`frame`) alone: the prelude without optional features and the background's entry
/// points.
pub fn background_wgsl() -> String {
    let prelude =
        specialise(&crate::PRELUDE, &Features::default()).expect("the prelude's feature blocks are balanced (a test checks)");
    format!("{prelude}\n{}", include_str!("wgsl/background.wgsl"))
}

/// Entry point of the shadow pass (`shadow_wgsl`): depth only, no fragment stage.
pub const SHADOW_VERTEX_ENTRY: &str = "shadow_vs";

/// The shadow pass: every casting instance's positions into one light's clip space (its
/// group's `ShadowView`), from the vertex and instance buffers the material shaders read.
pub fn shadow_wgsl() -> String {
    let mut w = String::from("// The shadow pass's interface (compiler/src/interface.rs), generated.\n");
    w.push_str(ShadowView::WGSL);
    vertex_inputs(&mut w);
    declare_group(&mut w, shadow::GROUP, &shadow::BINDINGS);
    let w = specialise(&w, &Features::default()).expect("the vertex inputs' feature blocks are balanced (a test checks)");
    format!("{w}\n{}", include_str!("wgsl/shadow.wgsl"))
}

/// One vertex of the renderer's vertex buffers, interleaved (`VERTEX_ATTRIBUTES`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Vertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    pub uv0: [f32; 2],
    pub uv1: [f32; 2],
    /// xyz: tangent; w: the bitangent's sign.
    pub tangent: [f32; 4],
    /// TEXCOORD_2 and TEXCOORD_3 (`lacquer_schema::UV_SETS`).
    pub uv2: [f32; 2],
    pub uv3: [f32; 2],
    /// COLOR_0, linear RGBA (white when the mesh has none).
    pub color: [f32; 4],
}

/// A field of `Vertex` as the vertex stage reads it: `@location(location)` of `VertexIn`,
/// `components` 32-bit floats at `offset`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VertexAttribute {
    pub location: u32,
    pub name: &'static str,
    pub components: u32,
    pub offset: usize,
    /// The feature without which `VertexIn` does not read it (the buffer still holds it).
    pub feature: Option<&'static str>,
}

pub const VERTEX_ATTRIBUTES: [VertexAttribute; 8] = [
    VertexAttribute { location: 0, name: "position", components: 3, offset: offset_of!(Vertex, position), feature: None },
    VertexAttribute { location: 1, name: "normal", components: 3, offset: offset_of!(Vertex, normal), feature: None },
    VertexAttribute { location: 2, name: "uv0", components: 2, offset: offset_of!(Vertex, uv0), feature: None },
    VertexAttribute { location: 3, name: "uv1", components: 2, offset: offset_of!(Vertex, uv1), feature: None },
    VertexAttribute {
        location: 4,
        name: "tangent",
        components: 4,
        offset: offset_of!(Vertex, tangent),
        feature: Some("TANGENTS"),
    },
    VertexAttribute { location: 5, name: "uv2", components: 2, offset: offset_of!(Vertex, uv2), feature: None },
    VertexAttribute { location: 6, name: "uv3", components: 2, offset: offset_of!(Vertex, uv3), feature: None },
    VertexAttribute {
        location: 7,
        name: "color",
        components: 4,
        offset: offset_of!(Vertex, color),
        feature: Some("VERTEX_COLOR"),
    },
];

/// One instance of a mesh, an element of the renderer's instance-rate vertex buffer
/// (`INSTANCE_ATTRIBUTES`): a draw covers every instance of a mesh, each vertex reading its
/// instance's transforms.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Object {
    /// Object to world, columns.
    pub model: [[f32; 4]; 4],
    /// Inverse transpose of the model matrix's upper 3x3, columns.
    pub normal_matrix: [[f32; 3]; 3],
}

const fn model_column(location: u32, name: &'static str, k: usize) -> VertexAttribute {
    VertexAttribute { location, name, components: 4, offset: offset_of!(Object, model) + 16 * k, feature: None }
}

const fn normal_column(location: u32, name: &'static str, k: usize) -> VertexAttribute {
    VertexAttribute { location, name, components: 3, offset: offset_of!(Object, normal_matrix) + 12 * k, feature: None }
}

/// `Object` as the vertex stage reads it: `@location(location)` of `ObjectIn`, after the
/// vertex's own locations.
pub const INSTANCE_ATTRIBUTES: [VertexAttribute; 7] = [
    model_column(8, "model_0", 0),
    model_column(9, "model_1", 1),
    model_column(10, "model_2", 2),
    model_column(11, "model_3", 3),
    normal_column(12, "normal_0", 0),
    normal_column(13, "normal_1", 1),
    normal_column(14, "normal_2", 2),
];

/// The WGSL type of `components` floats.
fn float_vector(components: u32) -> &'static str {
    match components {
        1 => "f32",
        2 => "vec2f",
        3 => "vec3f",
        _ => "vec4f",
    }
}

/// The WGSL of a binding's variable.
fn declare(w: &mut String, group: u32, b: &Binding) {
    let at = format!("@group({group}) @binding({})", b.binding);
    let name = b.name;
    let _ = match b.resource {
        Resource::Uniform { wgsl_struct, .. } => writeln!(w, "{at} var<uniform> {name}: {wgsl_struct};"),
        Resource::Texture => writeln!(w, "{at} var {name}: texture_2d<f32>;"),
        Resource::Depth => writeln!(
            w,
            "// #if MULTISAMPLED\n{at} var {name}: texture_depth_multisampled_2d;\n// #endif\n// #if !MULTISAMPLED\n{at} var {name}: texture_depth_2d;\n// #endif"
        ),
        Resource::StorageRgba16Float => writeln!(w, "{at} var {name}: texture_storage_2d<rgba16float, write>;"),
        Resource::Sampler => writeln!(w, "{at} var {name}: sampler;"),
        Resource::ShadowMap => writeln!(w, "{at} var {name}: texture_depth_2d_array;"),
        Resource::ComparisonSampler => writeln!(w, "{at} var {name}: sampler_comparison;"),
    };
}

fn declare_group(w: &mut String, group: u32, bindings: &[Binding]) {
    for b in bindings {
        declare(w, group, b);
    }
}

/// What every material shader declares first: the constants, the uniform structs, the
/// vertex and instance inputs, group 0, and group 2 under `// #if REFRACTION` (group 1 is
/// the material's own: see `material`).
pub fn declarations() -> String {
    let mut w = String::from("// The shader interface (compiler/src/interface.rs), generated.\n");
    let _ = writeln!(w, "const MAX_LIGHTS: u32 = {MAX_LIGHTS}u;");
    let _ = writeln!(w, "const MAX_SHADOWS: u32 = {MAX_SHADOWS}u;");
    for (name, value) in [("LIGHT_DIRECTIONAL", LIGHT_DIRECTIONAL), ("LIGHT_POINT", LIGHT_POINT), ("LIGHT_SPOT", LIGHT_SPOT)] {
        let _ = writeln!(w, "const {name}: f32 = {value:?};");
    }
    for s in [PunctualLight::WGSL, ShadowView::WGSL, Frame::WGSL] {
        w.push_str(s);
    }
    vertex_inputs(&mut w);
    declare_group(&mut w, frame::GROUP, &frame::BINDINGS);
    w.push_str("// #if REFRACTION\n");
    declare_group(&mut w, refraction::GROUP, &refraction::BINDINGS);
    w.push_str("// #endif\n");
    w
}

/// The vertex and instance inputs' structs (`VertexIn`, `ObjectIn`).
fn vertex_inputs(w: &mut String) {
    for (name, attributes) in [("VertexIn", &VERTEX_ATTRIBUTES[..]), ("ObjectIn", &INSTANCE_ATTRIBUTES[..])] {
        let _ = writeln!(w, "struct {name} {{");
        for a in attributes {
            let field = format!("    @location({}) {}: {},\n", a.location, a.name, float_vector(a.components));
            match a.feature {
                Some(f) => {
                    let _ = write!(w, "// #if {f}\n{field}// #endif\n");
                }
                None => w.push_str(&field),
            }
        }
        w.push_str("}\n");
    }
}

/// Texture k's binding and sampler's binding in the material's group, as WGSL.
pub(crate) fn declare_material_texture(w: &mut String, k: usize, texture: &str, sampler: &str) {
    let g = material::GROUP;
    let _ = writeln!(w, "@group({g}) @binding({}) var {texture}: texture_2d<f32>;", material::texture(k));
    let _ = writeln!(w, "@group({g}) @binding({}) var {sampler}: sampler;", material::sampler(k));
}
