//! Shader statistics from naga: the module is parsed and validated, then written to
//! SPIR-V to count instructions (the closest portable stand-in for the talk's ALU count).

use serde::Serialize;

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct ShaderStats {
    /// Expressions in the fragment entry point and every function it can call.
    pub naga_expressions: usize,
    /// Instructions of the whole module in naga's SPIR-V output, after functions nothing
    /// calls are removed (as a driver's compiler removes them), and the AOV entry point
    /// of a module compiled with AOVs (its pipeline is another).
    pub spirv_instructions: usize,
    /// Instructions in the bodies of the fragment stage's functions (the entry point and
    /// everything it calls), without declarations, names, decorations or the vertex
    /// stage: the closest portable stand-in for the talk's fragment ALU count.
    pub fragment_instructions: usize,
    /// Texture sample expressions in the fragment entry point.
    pub texture_samples: usize,
}

fn validate(source: &str) -> Result<(naga::Module, naga::valid::ModuleInfo), String> {
    let module = naga::front::wgsl::parse_str(source).map_err(|e| e.emit_to_string(source))?;
    let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
        .validate(&module)
        .map_err(|e| e.emit_to_string(source))?;
    Ok((module, info))
}

/// Validates `source` and measures it.
pub fn analyze(source: &str) -> Result<ShaderStats, String> {
    let (mut module, _) = validate(source)?;
    // The material's own shader: a module compiled with AOVs loses their entry point.
    module.entry_points.retain(|e| e.stage != naga::ShaderStage::Fragment || e.name == crate::FRAGMENT_ENTRY);
    // Only what the entry points can reach is measured.
    naga::compact::compact(&mut module, naga::compact::KeepUnused::No);
    let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
        .validate(&module)
        .map_err(|e| format!("after compaction: {}", e.emit_to_string(source)))?;
    let fragment =
        module.entry_points.iter().find(|e| e.stage == naga::ShaderStage::Fragment).ok_or("no fragment entry point")?;
    let texture_samples =
        fragment.function.expressions.iter().filter(|(_, e)| matches!(e, naga::Expression::ImageSample { .. })).count();
    let naga_expressions =
        fragment.function.expressions.len() + module.functions.iter().map(|(_, f)| f.expressions.len()).sum::<usize>();
    // Without debug names, in every build profile, so counts do not depend on it.
    let mut options = naga::back::spv::Options::default();
    options.flags.remove(naga::back::spv::WriterFlags::DEBUG);
    let words = naga::back::spv::write_vec(&module, &info, &options, None).map_err(|e| format!("SPIR-V backend: {e}"))?;
    let fragment_only = naga::back::spv::PipelineOptions {
        shader_stage: naga::ShaderStage::Fragment,
        entry_point: crate::FRAGMENT_ENTRY.to_string(),
    };
    let fragment_words = naga::back::spv::write_vec(&module, &info, &options, Some(&fragment_only))
        .map_err(|e| format!("SPIR-V backend: {e}"))?;
    Ok(ShaderStats {
        naga_expressions,
        spirv_instructions: instructions(&words).count(),
        fragment_instructions: function_body_instructions(&fragment_words),
        texture_samples,
    })
}

/// (opcode, word count) of each instruction: the high half of its first word is its
/// length, the low half its opcode.
fn instructions(words: &[u32]) -> impl Iterator<Item = u16> + '_ {
    const HEADER_WORDS: usize = 5;
    let mut i = HEADER_WORDS;
    std::iter::from_fn(move || {
        let w = *words.get(i)?;
        let len = (w >> 16) as usize;
        if len == 0 {
            return None;
        }
        i += len;
        Some((w & 0xffff) as u16)
    })
}

/// Instructions between OpFunction and OpFunctionEnd, the two excluded, as are labels
/// and variable declarations (not work).
fn function_body_instructions(words: &[u32]) -> usize {
    const OP_FUNCTION: u16 = 54;
    const OP_FUNCTION_PARAMETER: u16 = 55;
    const OP_FUNCTION_END: u16 = 56;
    const OP_VARIABLE: u16 = 59;
    const OP_LABEL: u16 = 248;
    let mut inside = false;
    let mut count = 0;
    for op in instructions(words) {
        match op {
            OP_FUNCTION => inside = true,
            OP_FUNCTION_END => inside = false,
            OP_FUNCTION_PARAMETER | OP_VARIABLE | OP_LABEL => {}
            _ if inside => count += 1,
            _ => {}
        }
    }
    count
}
