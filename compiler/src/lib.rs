//! The material compiler: a material of the layered model becomes a specialised WGSL
//! shader (constants inlined, texture bindings only for textured parameters), validated
//! by naga, with statistics (naga expressions, SPIR-V instructions, texture samples).

mod codegen;
mod features;
mod stats;
pub mod thin_film;

use std::collections::BTreeMap;

use lacquer_schema::{AlphaMode, Material, Scene, TextureInfo};

pub use codegen::generate_wgsl;
pub use features::{specialise, Features};
pub use stats::{analyze, ShaderStats};

/// The WGSL every material shares with the renderer: bind groups 0 and 1, the vertex
/// stage and the lighting functions.
pub const PRELUDE: &str = include_str!("wgsl/prelude.wgsl");

/// Entry points of every generated module.
pub const VERTEX_ENTRY: &str = "vs_main";
pub const FRAGMENT_ENTRY: &str = "fs_main";

#[derive(Debug, thiserror::Error)]
pub enum CompileError {
    #[error("material `{material}`: {message}")]
    Material { material: String, message: String },
    #[error("material `{material}`: generated WGSL does not validate:\n{message}")]
    Invalid { material: String, message: String },
}

/// How the renderer composites a material's output.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BlendMode {
    /// Depth-tested, written, not blended (opaque and alpha-masked materials).
    Opaque,
    /// Premultiplied colour with scalar transmittance in alpha, drawn after opaques.
    PremultipliedAlpha,
}

#[derive(Clone, Debug)]
pub struct CompiledMaterial {
    pub name: String,
    /// The specialised shader: prelude plus the generated material part.
    pub wgsl: String,
    /// Scene texture indices in binding order: texture k is at group 2, binding 2k,
    /// its sampler at 2k + 1.
    pub textures: Vec<usize>,
    pub blend: BlendMode,
    pub double_sided: bool,
    /// The optional parts of the lighting model the shader contains.
    pub features: Features,
    /// Film IOR of the thin-film LUT (`thin_film::build_lut`) the shader samples; it is
    /// bound right after the textures, at group 2, bindings 2k and 2k + 1.
    pub thin_film_ior: Option<f32>,
    pub stats: ShaderStats,
}

impl CompiledMaterial {
    /// Materials with the same shader and state share one pipeline.
    pub fn pipeline_key(&self) -> (&str, BlendMode, bool) {
        (&self.wgsl, self.blend, self.double_sided)
    }

    /// Bindings of group 2: the textures, then the thin-film LUT if any.
    pub fn material_bindings(&self) -> usize {
        self.textures.len() + usize::from(self.thin_film_ior.is_some())
    }
}

/// Every material of a scene, plus the default material (last) for meshes without one.
#[derive(Clone, Debug)]
pub struct CompiledScene {
    pub materials: Vec<CompiledMaterial>,
}

impl CompiledScene {
    /// The compiled material a mesh with `material` uses.
    pub fn for_mesh(&self, material: Option<usize>) -> &CompiledMaterial {
        let default = self.materials.len() - 1;
        &self.materials[material.unwrap_or(default).min(default)]
    }
}

pub fn compile_material(material: &Material, textures: &[TextureInfo]) -> Result<CompiledMaterial, CompileError> {
    let generated = codegen::generate_wgsl(material, textures)?;
    let stats = stats::analyze(&generated.wgsl)
        .map_err(|message| CompileError::Invalid { material: material.name.clone(), message })?;
    let blend = match material.alpha {
        AlphaMode::Blend => BlendMode::PremultipliedAlpha,
        AlphaMode::Opaque | AlphaMode::Mask { .. } => BlendMode::Opaque,
    };
    Ok(CompiledMaterial {
        name: material.name.clone(),
        wgsl: generated.wgsl,
        textures: generated.textures,
        blend,
        double_sided: material.double_sided,
        features: generated.features,
        thin_film_ior: generated.features.thin_film.then(|| Features::thin_film_ior(material)).flatten(),
        stats,
    })
}

pub fn compile_scene(scene: &Scene) -> Result<CompiledScene, CompileError> {
    let infos: Vec<TextureInfo> = scene.textures.iter().map(|t| t.info.clone()).collect();
    // Identical materials compile once.
    let mut cache: BTreeMap<String, CompiledMaterial> = BTreeMap::new();
    let default = Material { name: "default".into(), ..Default::default() };
    let mut materials = Vec::with_capacity(scene.materials.len() + 1);
    for m in scene.materials.iter().chain(std::iter::once(&default)) {
        let key = serde_json::to_string(&(&m.layers, &m.alpha, &m.emission, &m.occlusion, m.double_sided))
            .expect("the model serialises");
        let compiled = match cache.get(&key) {
            Some(c) => CompiledMaterial { name: m.name.clone(), ..c.clone() },
            None => {
                let c = compile_material(m, &infos)?;
                cache.insert(key, c.clone());
                c
            }
        };
        materials.push(compiled);
    }
    Ok(CompiledScene { materials })
}
