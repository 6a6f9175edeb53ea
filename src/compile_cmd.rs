//! `lacquer compile`: the specialised WGSL of every material and a JSON of its statistics.

use std::path::Path;

use serde::Serialize;

use crate::error::{output_error, write_all_atomic, CliError};
use crate::InputArgs;

#[derive(Serialize)]
struct MaterialStats<'a> {
    material: &'a str,
    /// Materials with the same variant share one shader and pipeline.
    variant: String,
    /// Optimisation passes that changed the material.
    passes: &'a [&'static str],
    shader: String,
    /// Scene texture indices bound, in binding order.
    textures: &'a [usize],
    blend: lacquer_compiler::BlendMode,
    naga_expressions: usize,
    spirv_instructions: usize,
    fragment_instructions: usize,
    texture_samples: usize,
}

/// A file name from a material name: letters, digits, '-' and '_' kept.
fn file_stem(index: usize, name: &str) -> String {
    let clean: String =
        name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).take(48).collect();
    format!("{index:03}_{clean}")
}

pub fn run(asset: &Path, out: &Path, optimize: bool, input: &InputArgs) -> Result<(), CliError> {
    let scene = crate::render_cmd::load_scene(Some(asset), input)?;
    // Everything compiles before anything is written: an error leaves no partial output.
    let options = lacquer_compiler::CompileOptions { optimize, ..Default::default() };
    let compiled = lacquer_compiler::compile_scene(&scene, &options).map_err(|e| CliError::Input(format!("{}: {e}", scene.source)))?;
    std::fs::create_dir_all(out).map_err(|e| output_error(out, e))?;
    let count = scene.materials.len().max(1);
    let mut all = Vec::new();
    let mut files = Vec::new();
    // The default material (last) is written only when nothing else exists.
    for (i, cm) in compiled.materials.iter().enumerate().take(count) {
        let stem = file_stem(i, &cm.name);
        let stats = MaterialStats {
            material: &cm.name,
            variant: format!("{:016x}", cm.variant),
            passes: &cm.passes,
            shader: format!("{stem}.wgsl"),
            textures: &cm.textures,
            blend: cm.blend,
            naga_expressions: cm.stats.naga_expressions,
            spirv_instructions: cm.stats.spirv_instructions,
            fragment_instructions: cm.stats.fragment_instructions,
            texture_samples: cm.stats.texture_samples,
        };
        files.push((out.join(&stats.shader), cm.wgsl.clone().into_bytes()));
        let json = serde_json::to_string_pretty(&stats).expect("plain data serialises");
        files.push((out.join(format!("{stem}.json")), json.into_bytes()));
        all.push(stats);
    }
    let json = serde_json::to_string_pretty(&all).expect("plain data serialises");
    files.push((out.join("stats.json"), json.into_bytes()));
    write_all_atomic(&files)?;
    for s in &all {
        println!(
            "{:<40} {:>6} naga expressions {:>6} SPIR-V instructions {:>3} texture samples",
            s.material, s.naga_expressions, s.spirv_instructions, s.texture_samples
        );
    }
    eprintln!("{}: {} shaders written to {}", scene.source, all.len(), out.display());
    Ok(())
}
