//! The material compiler: a material of the layered model becomes a specialised WGSL
//! shader (constants inlined, texture bindings only for textured parameters), validated
//! by naga, with statistics (naga expressions, SPIR-V instructions, texture samples).

mod codegen;
mod features;
pub mod interface;
pub mod passes;
mod stats;
pub mod thin_film;

use std::collections::BTreeMap;

use lacquer_schema::{AlphaMode, Material, Scene, TextureInfo, TransmissionPath};

pub use codegen::{generate_wgsl, Constants};
pub use features::{specialise, Features, LayerFeatures};
pub use stats::{analyze, OptimizedStats, ShaderStats, SpirvOpt, SPIRV_OPT_NOT_FOUND};

/// What every material shader starts with: the shader interface's declarations
/// (`interface::declarations`), the vertex stage and the lighting functions, with their
/// `// #if FEATURE` blocks.
pub static PRELUDE: std::sync::LazyLock<String> =
    std::sync::LazyLock::new(|| format!("{}\n{}\n{BRDF}", interface::declarations(), include_str!("wgsl/prelude.wgsl")));

/// The BRDF terms alone (part of the prelude), for the IBL kernels' LUT precomputation
/// (`interface::kernels::wgsl`), which must integrate what the shading evaluates.
const BRDF: &str = include_str!("wgsl/brdf.wgsl");

/// The lighting of one layer, instantiated per layer (see `wgsl/layer.wgsl`).
pub const LAYER_TEMPLATE: &str = include_str!("wgsl/layer.wgsl");

#[derive(Debug, thiserror::Error)]
pub enum CompileError {
    #[error("material `{material}`: {message}")]
    Material { material: String, message: String },
    #[error("material `{material}`: generated WGSL does not validate:\n{message}")]
    Invalid { material: String, message: String },
}

/// How the renderer composites a material's output: the talk's transmission paths.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BlendMode {
    /// Depth-tested, written, not blended (opaque and alpha-masked materials).
    Opaque,
    /// Hardware blend: premultiplied colour, scalar transmittance in alpha; drawn after
    /// opaques, back to front.
    PremultipliedAlpha,
    /// Hardware dual-source blend: the second output is the RGB transmittance that
    /// multiplies what lies behind (coloured glass).
    DualSource,
    /// Screen-space refraction: drawn after a pre-filtered copy of the opaque scene is
    /// made, which it samples along the refracted ray (`interface::refraction`).
    Refraction,
}

impl BlendMode {
    /// The name `compile`'s JSON gives it.
    pub fn name(self) -> &'static str {
        match self {
            BlendMode::Opaque => "opaque",
            BlendMode::PremultipliedAlpha => "premultiplied_alpha",
            BlendMode::DualSource => "dual_source",
            BlendMode::Refraction => "refraction",
        }
    }
}

/// The hash of a variant key (what decides a pipeline: the shader, the blend path and
/// the culling), fixed across runs, builds and platforms so that `compile`'s output is
/// reproducible: 64-bit FNV-1a over the key's serialisation, the shader's UTF-8 text, a
/// 0xFF byte (never in UTF-8), the blend path's name (`BlendMode::name`), a 0xFF byte,
/// and `1` or `0` for double-sided.
pub fn variant_hash(wgsl: &str, blend: BlendMode, double_sided: bool) -> u64 {
    const OFFSET_BASIS: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    let key = [wgsl.as_bytes(), &[0xff], blend.name().as_bytes(), &[0xff], if double_sided { b"1" } else { b"0" }];
    key.iter().flat_map(|part| part.iter()).fold(OFFSET_BASIS, |h, &b| (h ^ u64::from(b)).wrapping_mul(PRIME))
}

/// What the target device can do, as far as shaders care.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CompileOptions {
    /// WGSL `dual_source_blending` (wgpu's DUAL_SOURCE_BLENDING): without it coloured
    /// transmission falls back to scalar hardware blending.
    pub dual_source_blending: bool,
    /// Run the optimisation passes (`passes::PASSES`) before generating code; without
    /// them every material gets the uber-shader: every feature, in every layer.
    pub optimize: bool,
    /// The scene has punctual lights (false: the light loop is left out when optimising).
    pub lights: bool,
    /// Some of them are point or spot lights (false: only the directional code is kept).
    pub positional_lights: bool,
    /// Passes not to run, bit i for `passes::PASSES[i]` (see `passes::mask`).
    pub skip_passes: u64,
    /// The render target has several samples per pixel (`Features::multisampled`).
    pub multisampled: bool,
    /// The render asks for AOVs: each shader gets the AOV pass's entry point too.
    pub aovs: bool,
    /// The specular lobe's multiple-scattering compensation (`Features::multiple_scattering`);
    /// false only to measure it (the white-furnace test).
    pub multiple_scattering: bool,
    /// The mesh drawn has vertex colours (`Features::vertex_color`): set per mesh by
    /// `compile_scene`, not by callers.
    pub vertex_color: bool,
    /// The scene's strongest directional and spot lights cast shadows (`Features::shadows`):
    /// on by `with_lights_of` where the scene has one (a scene without needs no shadow
    /// map); off only to measure what they do.
    pub shadows: bool,
}

impl Default for CompileOptions {
    fn default() -> Self {
        Self {
            dual_source_blending: true,
            optimize: true,
            lights: true,
            positional_lights: true,
            skip_passes: 0,
            multisampled: true,
            aovs: false,
            multiple_scattering: true,
            vertex_color: false,
            shadows: false,
        }
    }
}

impl CompileOptions {
    /// These options with the scene's lights: its own, or (when it has none and
    /// `default_light`) the renderer's built-in directional one; shadows where one of them
    /// is a directional or spot light (the renderer shadows those).
    pub fn with_lights_of(self, scene: &Scene, default_light: bool) -> Self {
        CompileOptions {
            lights: !scene.lights.is_empty() || default_light,
            positional_lights: scene.lights.iter().any(|l| l.kind != lacquer_schema::LightKind::Directional),
            shadows: scene
                .lights_or_default(default_light)
                .iter()
                .any(|l| matches!(l.kind, lacquer_schema::LightKind::Directional | lacquer_schema::LightKind::Spot { .. })),
            ..self
        }
    }
}

/// Is any layer's parameter possibly non-zero?
fn may_be_nonzero(p: &lacquer_schema::Param<f32>) -> bool {
    p.factor() > 0.0
}

/// The transmission path of a material (the material's own choice unless `Auto`).
/// Auto: a transmissive substrate with thickness refracts; a blended material whose
/// transmission is RGB takes dual-source blending, one whose transmission is one
/// channel (`passes::monochrome_specular_single_channel`) the hardware blend.
pub fn blend_mode(material: &Material, options: &CompileOptions, rgb_transmission: bool) -> BlendMode {
    let substrate = material.substrate();
    let transmissive = substrate.is_some_and(|s| may_be_nonzero(&s.medium.transmittance));
    if !transmissive && material.alpha != AlphaMode::Blend {
        return BlendMode::Opaque;
    }
    let dual = |b| if options.dual_source_blending { b } else { BlendMode::PremultipliedAlpha };
    match material.transmission {
        TransmissionPath::Blend => return BlendMode::PremultipliedAlpha,
        TransmissionPath::DualSource => return dual(BlendMode::DualSource),
        TransmissionPath::Refraction if transmissive => return BlendMode::Refraction,
        _ => {}
    }
    if transmissive && substrate.is_some_and(|s| may_be_nonzero(&s.macro_.thickness)) {
        return BlendMode::Refraction;
    }
    if rgb_transmission {
        dual(BlendMode::DualSource)
    } else {
        BlendMode::PremultipliedAlpha
    }
}

/// The film IOR of a material's thin-film LUT: the first layer's with a film of non-zero
/// intensity (one LUT per material), else the first film's, else 1.5 (the uber-shader
/// binds a LUT whatever the material).
fn thin_film_ior(material: &Material) -> f32 {
    let films = || material.layers.iter().filter_map(|l| l.thin_film.as_ref());
    films().find(|f| f.intensity.factor() > 0.0).or_else(|| films().next()).map_or(1.5, |f| f.ior)
}

#[derive(Clone, Debug)]
pub struct CompiledMaterial {
    pub name: String,
    /// The specialised shader: prelude plus the generated material part.
    pub wgsl: String,
    /// Scene texture indices in binding order: texture k is in the material group at binding 2k,
    /// its sampler at 2k + 1.
    pub textures: Vec<usize>,
    pub blend: BlendMode,
    pub double_sided: bool,
    /// The optional parts of the lighting model the shader contains.
    pub features: Features,
    /// Film IOR of the thin-film LUT (`thin_film::build_lut`) the shader samples; it is
    /// bound right after the textures, in the material group, bindings 2k and 2k + 1.
    pub thin_film_ior: Option<f32>,
    /// The material's values when its shader reads them from a uniform (a variant
    /// shared with other materials), bound after the LUT; empty when they are inlined.
    pub params: Vec<interface::material::Param>,
    /// `variant_hash` of what decides the pipeline: materials with equal keys share one.
    pub variant: u64,
    /// The optimisation passes that changed the material, in order.
    pub passes: Vec<&'static str>,
    pub stats: ShaderStats,
    /// Generating and validating its shader, in milliseconds (a shader shared by several
    /// materials is validated once: the time is the first one's).
    pub compile_ms: f64,
}

impl CompiledMaterial {
    /// Texture and sampler pairs of the material group: the textures, then the thin-film LUT if any;
    /// the material's uniform (if `params` is not empty) follows at binding 2 x this.
    pub fn material_bindings(&self) -> usize {
        self.textures.len() + usize::from(self.thin_film_ior.is_some())
    }
}

/// Every material of a scene, plus the default material (after them) for meshes without
/// one, then the vertex-coloured variants of those drawn on meshes with COLOR_0.
#[derive(Clone, Debug)]
pub struct CompiledScene {
    pub materials: Vec<CompiledMaterial>,
    /// Where the default material is: `Scene::materials.len()`.
    pub default: usize,
    /// (index in `materials` of a material, index of its vertex-coloured variant).
    pub vertex_colored: Vec<(usize, usize)>,
}

impl CompiledScene {
    /// The index of the compiled material a mesh uses: its material (the default one
    /// when it has none or one out of range), its vertex-coloured variant when the mesh
    /// has colours.
    pub fn index_for_mesh(&self, mesh: &lacquer_schema::Mesh) -> usize {
        let plain = mesh.material.unwrap_or(self.default).min(self.default);
        match mesh.colors {
            Some(_) => self.vertex_colored.iter().find(|(p, _)| *p == plain).map_or(plain, |(_, c)| *c),
            None => plain,
        }
    }

    /// The compiled material a mesh uses.
    pub fn for_mesh(&self, mesh: &lacquer_schema::Mesh) -> &CompiledMaterial {
        &self.materials[self.index_for_mesh(mesh)]
    }
}

/// The material's own shader, every value inlined.
pub fn compile_material(material: &Material, textures: &[TextureInfo]) -> Result<CompiledMaterial, CompileError> {
    compile_material_for(material, textures, &CompileOptions::default(), Constants::Inline)
}

pub fn compile_material_for(
    material: &Material,
    textures: &[TextureInfo],
    options: &CompileOptions,
    constants: Constants,
) -> Result<CompiledMaterial, CompileError> {
    let start = std::time::Instant::now();
    let mut c = generate(material, textures, options, constants)?;
    c.stats = stats::analyze(&c.wgsl).map_err(|message| CompileError::Invalid { material: c.name.clone(), message })?;
    c.compile_ms = start.elapsed().as_secs_f64() * 1e3;
    Ok(c)
}

/// The passes, the blend path and the shader text; `stats` left empty (naga's validation
/// is the expensive part, done once per distinct shader).
fn generate(
    material: &Material,
    textures: &[TextureInfo],
    options: &CompileOptions,
    constants: Constants,
) -> Result<CompiledMaterial, CompileError> {
    let mut plan = passes::Plan::everything(material);
    let cx = passes::Context { textures, lights: options.lights, positional_lights: options.positional_lights };
    let passes = if options.optimize { passes::optimize(&mut plan, &cx, options.skip_passes) } else { Vec::new() };
    plan.features.multisampled = options.multisampled;
    plan.features.aovs = options.aovs;
    plan.features.multiple_scattering = options.multiple_scattering;
    plan.features.vertex_color = options.vertex_color;
    // Shadows belong to the light loop: none without it.
    plan.features.shadows = options.shadows && plan.features.lights;
    let blend = blend_mode(&plan.material, options, plan.features.rgb_transmission);
    let generated = codegen::generate_wgsl(&plan, textures, blend, constants)?;
    let mut passes = passes;
    if !generated.features.inline_inputs {
        // Every input came from a texture or the variant's uniform: nothing was inlined.
        passes.retain(|&p| p != passes::INLINE_CONSTANT_INPUTS);
    }
    let material = &plan.material;
    let variant = variant_hash(&generated.wgsl, blend, material.double_sided);
    Ok(CompiledMaterial {
        name: material.name.clone(),
        wgsl: generated.wgsl,
        textures: generated.textures,
        blend,
        double_sided: material.double_sided,
        features: generated.features,
        thin_film_ior: generated.features.thin_film.then(|| thin_film_ior(material)),
        params: generated.params,
        variant,
        passes,
        stats: ShaderStats::default(),
        compile_ms: 0.0,
    })
}

/// Every material of the scene. Materials whose shaders differ only in values share a
/// variant: one shader reading the values from each material's uniform, so one pipeline
/// (a pipeline costs a driver compile: ~0.1 s each on lavapipe). A material alone in its
/// variant keeps its own shader with every value inlined.
pub fn compile_scene(scene: &Scene, options: &CompileOptions) -> Result<CompiledScene, CompileError> {
    let infos: Vec<TextureInfo> = scene.textures.iter().map(|t| t.info.clone()).collect();
    let default = Material { name: "default".into(), ..Default::default() };
    let default_index = scene.materials.len();
    let mut all: Vec<(&Material, bool)> =
        scene.materials.iter().chain(std::iter::once(&default)).map(|m| (m, false)).collect();
    // A second variant, with the vertex colour, of each material a coloured mesh draws.
    let mut colored: Vec<usize> = scene
        .meshes
        .iter()
        .filter(|m| m.colors.is_some())
        .map(|m| m.material.unwrap_or(default_index).min(default_index))
        .collect();
    colored.sort_unstable();
    colored.dedup();
    let vertex_colored: Vec<(usize, usize)> = colored.iter().enumerate().map(|(k, &p)| (p, all.len() + k)).collect();
    let tinted: Vec<(&Material, bool)> = colored.iter().map(|&p| (all[p].0, true)).collect();
    all.extend(tinted);
    let mut shared = Vec::with_capacity(all.len());
    let mut members: BTreeMap<u64, usize> = BTreeMap::new();
    let mut generated_ms = Vec::with_capacity(all.len());
    for &(m, vertex_color) in &all {
        let start = std::time::Instant::now();
        let options = &CompileOptions { vertex_color, ..*options };
        let c = generate(m, &infos, options, Constants::Uniform)?;
        generated_ms.push(start.elapsed().as_secs_f64() * 1e3);
        *members.entry(c.variant).or_default() += 1;
        shared.push(c);
    }
    // One naga validation per distinct shader.
    let mut analysed: BTreeMap<u64, (ShaderStats, f64)> = BTreeMap::new();
    let mut materials = Vec::with_capacity(all.len());
    for ((&(m, vertex_color), c), generated_ms) in all.iter().zip(shared).zip(generated_ms) {
        let start = std::time::Instant::now();
        let options = &CompileOptions { vertex_color, ..*options };
        // Unoptimised, every material keeps reading its values from its uniform, as an
        // uber-shader does: no value is known to the driver's compiler either.
        let regenerate = members[&c.variant] == 1 && options.optimize;
        let mut c = if regenerate { generate(m, &infos, options, Constants::Inline)? } else { c };
        // Each material's time: generating its final shader, then validating it.
        let generate_ms = if regenerate { start.elapsed().as_secs_f64() * 1e3 } else { generated_ms };
        let start = std::time::Instant::now();
        let (stats, ms) = match analysed.get(&c.variant) {
            Some(s) => *s,
            None => {
                let s =
                    stats::analyze(&c.wgsl).map_err(|message| CompileError::Invalid { material: c.name.clone(), message })?;
                let ms = start.elapsed().as_secs_f64() * 1e3;
                analysed.insert(c.variant, (s, ms));
                (s, ms)
            }
        };
        c.stats = stats;
        c.compile_ms = generate_ms + ms;
        materials.push(c);
    }
    Ok(CompiledScene { materials, default: default_index, vertex_colored })
}
