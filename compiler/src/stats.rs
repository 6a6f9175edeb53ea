//! Shader statistics from naga: the module is parsed and validated, then written to
//! SPIR-V to count instructions (the closest portable stand-in for the talk's ALU count).

use serde::Serialize;

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct ShaderStats {
    /// Expressions in the fragment entry point and every function it can call.
    pub naga_expressions: usize,
    /// Instructions of the whole module in naga's SPIR-V output.
    pub spirv_instructions: usize,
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
    let (module, info) = validate(source)?;
    let fragment = module
        .entry_points
        .iter()
        .find(|e| e.stage == naga::ShaderStage::Fragment)
        .ok_or("no fragment entry point")?;
    let texture_samples = fragment
        .function
        .expressions
        .iter()
        .filter(|(_, e)| matches!(e, naga::Expression::ImageSample { .. }))
        .count();
    let naga_expressions = fragment.function.expressions.len()
        + module.functions.iter().map(|(_, f)| f.expressions.len()).sum::<usize>();
    let words = naga::back::spv::write_vec(&module, &info, &naga::back::spv::Options::default(), None)
        .map_err(|e| format!("SPIR-V backend: {e}"))?;
    Ok(ShaderStats { naga_expressions, spirv_instructions: count_spirv_instructions(&words), texture_samples })
}

/// Each SPIR-V instruction starts with a word whose high half is its word count.
fn count_spirv_instructions(words: &[u32]) -> usize {
    const HEADER_WORDS: usize = 5;
    let mut i = HEADER_WORDS;
    let mut count = 0;
    while i < words.len() {
        let len = (words[i] >> 16) as usize;
        if len == 0 {
            break;
        }
        i += len;
        count += 1;
    }
    count
}
