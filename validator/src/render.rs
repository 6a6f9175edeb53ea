//! Renderability without a GPU: every material's shader generated and validated with naga,
//! as `lacquer compile` and the renderer build it (the scene's lights, the default
//! options). The turntable half (NaN, Inf and empty frames) needs an adapter and comes
//! through [`crate::Options::scene_check`].

use lacquer_compiler::{compile_material_for, compile_scene, CompileOptions, Constants};
use lacquer_schema::codes;
use lacquer_schema::Scene;

use crate::model::Site;
use crate::report::{CheckRun, RawAsset};

pub const SHADER_CHECK: &str = "render.shader";

/// Generates and validates the scene's shaders; each material whose shader fails is a
/// RENDER_SHADER_COMPILE_FAILED naming the error.
pub fn shaders(scene: &Scene, usd: bool, raw: &mut RawAsset) {
    raw.checks.push(CheckRun { name: SHADER_CHECK.into(), skipped: None });
    // The renderer's built-in light when the scene has none, as `render` does by default.
    let options = CompileOptions::default().with_lights_of(scene, true);
    // The whole scene first: one naga validation per distinct shader.
    if compile_scene(scene, &options).is_ok() {
        return;
    }
    // Something failed: each material alone, so that every failing one is named.
    let infos: Vec<_> = scene.textures.iter().map(|t| t.info.clone()).collect();
    for (index, material) in scene.materials.iter().enumerate() {
        if let Err(e) = compile_material_for(material, &infos, &options, Constants::Inline) {
            let site = Site { index, material, usd };
            raw.issues.push(site.issue(
                &codes::RENDER_SHADER_COMPILE_FAILED,
                SHADER_CHECK,
                "shader",
                format!("its generated WGSL cannot be built: {e}"),
            ));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lacquer_schema::{Material, Param};

    fn run(scene: &Scene) -> Vec<(&'static str, String)> {
        let mut raw = RawAsset::default();
        shaders(scene, false, &mut raw);
        assert!(raw.checks.iter().any(|c| c.name == SHADER_CHECK && c.skipped.is_none()));
        raw.issues.into_iter().map(|i| (i.rule.code, i.pointer.unwrap_or_default())).collect()
    }

    #[test]
    fn valid_materials_pass_and_a_material_whose_shader_fails_is_named() {
        let mut scene =
            Scene { materials: vec![Material { name: "fine".into(), ..Default::default() }], ..Default::default() };
        assert_eq!(run(&scene), []);
        // A value the importer would have refused: the code generator cannot write it.
        let mut bad = Material { name: "nan".into(), ..Default::default() };
        bad.layers.last_mut().unwrap().medium.albedo = Param::Constant([f32::NAN, 0.5, 0.5]);
        scene.materials.push(bad);
        assert_eq!(run(&scene), [("RENDER_SHADER_COMPILE_FAILED", "/materials/1".to_string())]);
    }
}
