//! Shader statistics from naga: the module is parsed and validated, then written to
//! SPIR-V to count instructions (the closest portable stand-in for the talk's ALU count),
//! as naga writes it and, with `SpirvOpt`, after `spirv-opt -O`.

use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;
use std::path::PathBuf;

use naga::{Block, Function, Handle, Statement};
use serde::Serialize;

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct ShaderStats {
    /// Expressions in the fragment entry point and every function it can call, each
    /// function once.
    pub naga_expressions: usize,
    /// Instructions of the whole module in naga's SPIR-V output, after functions nothing
    /// calls are removed (as a driver's compiler removes them), and the AOV entry point
    /// of a module compiled with AOVs (its pipeline is another).
    pub spirv_instructions: usize,
    /// Instructions in the bodies of the fragment stage's functions (the entry point and
    /// everything it calls), without declarations, names, decorations or the vertex
    /// stage: the closest portable stand-in for the talk's fragment ALU count.
    pub fragment_instructions: usize,
    /// Texture sample expressions (`textureSample*`, `textureGather*`) of the fragment
    /// stage, as if every call were inlined: the entry point's own and, per call it makes,
    /// those of the function called, transitively (the IBL's environment and DFG reads in
    /// each layer's functions, the thin-film LUT, the refracted background). Static: a
    /// sample inside a loop counts once; `textureLoad` reads (the refraction's depth) are
    /// not samples.
    pub texture_samples: usize,
}

/// SPIR-V counts after `spirv-opt -O` (SPIRV-Tools' optimisation recipe: inlining,
/// dead code and constant folding, ...), as `ShaderStats::spirv_instructions` and
/// `ShaderStats::fragment_instructions` count them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct OptimizedStats {
    pub spirv_instructions: usize,
    pub fragment_instructions: usize,
}

fn validate(source: &str) -> Result<(naga::Module, naga::valid::ModuleInfo), String> {
    let module = naga::front::wgsl::parse_str(source).map_err(|e| e.emit_to_string(source))?;
    let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
        .validate(&module)
        .map_err(|e| e.emit_to_string(source))?;
    Ok((module, info))
}

/// The functions `block` calls, in nested blocks too.
fn calls(block: &Block, out: &mut Vec<Handle<Function>>) {
    for statement in block.iter() {
        match statement {
            Statement::Block(b) => calls(b, out),
            Statement::If { accept, reject, .. } => {
                calls(accept, out);
                calls(reject, out);
            }
            Statement::Switch { cases, .. } => cases.iter().for_each(|c| calls(&c.body, out)),
            Statement::Loop { body, continuing, .. } => {
                calls(body, out);
                calls(continuing, out);
            }
            Statement::Call { function, .. } => out.push(*function),
            _ => {}
        }
    }
}

fn own_samples(f: &Function) -> usize {
    f.expressions.iter().filter(|(_, e)| matches!(e, naga::Expression::ImageSample { .. })).count()
}

/// `f`'s samples with every call inlined (WGSL has no recursion: the calls form a DAG).
fn inlined_samples(module: &naga::Module, f: &Function, memo: &mut BTreeMap<Handle<Function>, usize>) -> usize {
    let mut called = Vec::new();
    calls(&f.body, &mut called);
    own_samples(f)
        + called
            .into_iter()
            .map(|h| match memo.get(&h) {
                Some(&n) => n,
                None => {
                    let n = inlined_samples(module, &module.functions[h], memo);
                    memo.insert(h, n);
                    n
                }
            })
            .sum::<usize>()
}

/// Every function `f` can call, transitively.
fn reachable(module: &naga::Module, f: &Function) -> BTreeSet<Handle<Function>> {
    let mut seen = BTreeSet::new();
    let mut todo = Vec::new();
    calls(&f.body, &mut todo);
    while let Some(h) = todo.pop() {
        if seen.insert(h) {
            calls(&module.functions[h].body, &mut todo);
        }
    }
    seen
}

/// The material's own module, measured: the AOV entry point left out, and what no
/// entry point reaches removed. Its SPIR-V: the whole module, and the fragment stage
/// alone.
fn prepared(source: &str) -> Result<(naga::Module, Vec<u32>, Vec<u32>), String> {
    let (mut module, _) = validate(source)?;
    // The material's own shader: a module compiled with AOVs loses their entry point.
    module.entry_points.retain(|e| e.stage != naga::ShaderStage::Fragment || e.name == crate::interface::FRAGMENT_ENTRY);
    // Only what the entry points can reach is measured.
    naga::compact::compact(&mut module, naga::compact::KeepUnused::No);
    let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
        .validate(&module)
        .map_err(|e| format!("after compaction: {}", e.emit_to_string(source)))?;
    // Without debug names, in every build profile, so counts do not depend on it.
    let mut options = naga::back::spv::Options::default();
    options.flags.remove(naga::back::spv::WriterFlags::DEBUG);
    let words = naga::back::spv::write_vec(&module, &info, &options, None).map_err(|e| format!("SPIR-V backend: {e}"))?;
    let fragment_only = naga::back::spv::PipelineOptions {
        shader_stage: naga::ShaderStage::Fragment,
        entry_point: crate::interface::FRAGMENT_ENTRY.to_string(),
    };
    let fragment_words = naga::back::spv::write_vec(&module, &info, &options, Some(&fragment_only))
        .map_err(|e| format!("SPIR-V backend: {e}"))?;
    Ok((module, words, fragment_words))
}

/// Validates `source` and measures it.
pub fn analyze(source: &str) -> Result<ShaderStats, String> {
    let (module, words, fragment_words) = prepared(source)?;
    let fragment =
        module.entry_points.iter().find(|e| e.stage == naga::ShaderStage::Fragment).ok_or("no fragment entry point")?;
    let texture_samples = inlined_samples(&module, &fragment.function, &mut BTreeMap::new());
    let naga_expressions = fragment.function.expressions.len()
        + reachable(&module, &fragment.function).iter().map(|&h| module.functions[h].expressions.len()).sum::<usize>();
    Ok(ShaderStats {
        naga_expressions,
        spirv_instructions: instructions(&words).count(),
        fragment_instructions: function_body_instructions(&fragment_words),
        texture_samples,
    })
}

/// SPIRV-Tools' optimiser, found once: `LACQUER_SPIRV_OPT`, else `spirv-opt` on the
/// PATH (Debian's `spirv-tools`).
#[derive(Clone, Debug)]
pub struct SpirvOpt {
    path: PathBuf,
    /// What `spirv-opt --version` says, first line.
    pub version: String,
}

/// What the optimised counts say where spirv-opt is missing.
pub const SPIRV_OPT_NOT_FOUND: &str = "not measured: spirv-opt not found";

impl SpirvOpt {
    /// The optimiser, or why there is none (starting with `SPIRV_OPT_NOT_FOUND`).
    pub fn find() -> Result<Self, String> {
        let path = std::env::var_os("LACQUER_SPIRV_OPT").map(PathBuf::from).unwrap_or_else(|| PathBuf::from("spirv-opt"));
        let out = std::process::Command::new(&path).arg("--version").output().map_err(|e| {
            format!("{SPIRV_OPT_NOT_FOUND} ({}: {e}; install Debian's spirv-tools or set LACQUER_SPIRV_OPT)", path.display())
        })?;
        if !out.status.success() {
            return Err(format!("{SPIRV_OPT_NOT_FOUND} ({} --version failed: {})", path.display(), out.status));
        }
        // SPIRV-Tools 2023 prints it on stderr.
        let text = [out.stdout, out.stderr].concat();
        let version =
            String::from_utf8_lossy(&text).lines().map(str::trim).find(|l| !l.is_empty()).unwrap_or("spirv-opt").to_string();
        Ok(Self { path, version })
    }

    /// `spirv-opt -O` of a module.
    fn optimize(&self, words: &[u32]) -> Result<Vec<u32>, String> {
        let mut child = std::process::Command::new(&self.path)
            .args(["-O", "-", "-o", "-"])
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .map_err(|e| format!("{}: {e}", self.path.display()))?;
        let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
        // Written from a thread: spirv-opt may fill its stdout before it has read all of stdin.
        let mut stdin = child.stdin.take().expect("stdin is piped");
        let writer = std::thread::spawn(move || stdin.write_all(&bytes));
        let out = child.wait_with_output().map_err(|e| format!("{}: {e}", self.path.display()))?;
        writer
            .join()
            .map_err(|_| "spirv-opt: writing its input panicked".to_string())?
            .map_err(|e| format!("spirv-opt: {e}"))?;
        if !out.status.success() || out.stdout.len() % 4 != 0 {
            return Err(format!("spirv-opt -O failed ({}): {}", out.status, String::from_utf8_lossy(&out.stderr).trim()));
        }
        Ok(out.stdout.chunks_exact(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
    }

    /// `analyze`'s SPIR-V counts of `source` after `spirv-opt -O`.
    pub fn analyze(&self, source: &str) -> Result<OptimizedStats, String> {
        let (_, words, fragment_words) = prepared(source)?;
        Ok(OptimizedStats {
            spirv_instructions: instructions(&self.optimize(&words)?).count(),
            fragment_instructions: function_body_instructions(&self.optimize(&fragment_words)?),
        })
    }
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
