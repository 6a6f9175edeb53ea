//! `lacquer compile`: the specialised WGSL of every material and its statistics, as files
//! (--out), as the talk's table (--stats) or as JSON (--json), with full-screen frame
//! times measured on the device for the last two.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use crate::error::CliError;
use crate::InputArgs;

pub struct CompileArgs {
    pub out: Option<PathBuf>,
    pub stats: bool,
    pub json: bool,
    /// Also write the wall-clock figures (compile and frame times) into --out's files.
    pub timings: bool,
    pub optimize: bool,
    pub skip_passes: u64,
    pub timing_frames: u32,
    /// Samples per pixel of the timed frames.
    pub timing_samples: u32,
    pub adapter: Option<String>,
    /// A scene without lights is lit by the built-in light (as `render` does by default).
    pub default_light: bool,
}

/// A material's statistics: the same in every run of the same compiler on the same asset.
#[derive(Serialize)]
struct MaterialStats<'a> {
    material: &'a str,
    /// Materials with the same variant share one shader and pipeline
    /// (`lacquer_compiler::variant_hash`).
    variant: String,
    /// Optimisation passes that changed the material.
    passes: &'a [&'static str],
    shader: String,
    /// Scene texture indices bound, in binding order.
    textures: &'a [usize],
    blend: lacquer_compiler::BlendMode,
    naga_expressions: usize,
    /// naga's SPIR-V, and after `spirv-opt -O` (None: not measured; `spirv_opt` says why).
    spirv_instructions: usize,
    spirv_instructions_opt: Option<usize>,
    fragment_instructions: usize,
    fragment_instructions_opt: Option<usize>,
    /// The spirv-opt that measured the `_opt` counts, or why they are not measured.
    spirv_opt: String,
    texture_samples: usize,
}

/// A material's statistics with the wall-clock figures, which differ from run to run.
#[derive(Serialize)]
struct TimedStats<'a> {
    #[serde(flatten)]
    stats: MaterialStats<'a>,
    /// Generating and validating the shader (once per variant).
    compile_ms: f64,
    /// Full-screen frame time on the device (None when not measured).
    frame_ms_1080p: Option<f64>,
    frame_ms_512: Option<f64>,
    /// Samples per pixel of the timed frames (None when not measured).
    frame_samples: Option<u32>,
}

/// The optimised SPIR-V counts of every variant of `compiled`, each measured once; for
/// each its counts (None where not measured) and the tool's version or why not.
pub fn spirv_opt_stats(
    compiled: &lacquer_compiler::CompiledScene,
) -> BTreeMap<u64, (Option<lacquer_compiler::OptimizedStats>, String)> {
    let tool = lacquer_compiler::SpirvOpt::find();
    let mut out = BTreeMap::new();
    for m in &compiled.materials {
        out.entry(m.variant).or_insert_with(|| match &tool {
            Err(why) => (None, why.clone()),
            Ok(tool) => match tool.analyze(&m.wgsl) {
                Ok(s) => (Some(s), tool.version.clone()),
                Err(e) => (None, format!("not measured: {e}")),
            },
        });
    }
    if let Err(why) = &tool {
        eprintln!("SPIR-V after spirv-opt -O: {why}");
    }
    for (v, (_, why)) in out.iter().filter(|(_, (s, _))| s.is_none() && tool.is_ok()) {
        eprintln!("SPIR-V after spirv-opt -O of variant {v:016x}: {why}");
    }
    out
}

/// Is `name` a file `compile --out` writes (`NNN_material.wgsl`, `NNN_material.json`,
/// `stats.json`)? Only a folder of these is replaced.
fn compile_output(name: &str) -> bool {
    let numbered = name.len() > 4 && name.as_bytes()[..3].iter().all(u8::is_ascii_digit) && name.as_bytes()[3] == b'_';
    name == "stats.json" || (numbered && (name.ends_with(".wgsl") || name.ends_with(".json")))
}

/// A file name from a material name: letters, digits, '-' and '_' kept.
fn file_stem(index: usize, name: &str) -> String {
    let clean: String =
        name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).take(48).collect();
    format!("{index:03}_{clean}")
}

/// The frame times of every material at 1920x1080 and 512x512, and how they were
/// measured.
struct Timings {
    /// None with `--timing-frames 0`.
    per_material: Vec<Option<(f64, f64)>>,
    gpu_timestamps: bool,
    adapter: String,
    pipelines_ms: f64,
    pipelines: usize,
}

/// `--timing-samples`: a count every device draws (`lacquer_renderer::check_samples`).
pub fn parse_timing_samples(s: &str) -> Result<u32, String> {
    let samples: u32 = s.parse().map_err(|_| format!("`{s}` is not a number of samples"))?;
    lacquer_renderer::check_samples(samples).map(|()| samples)
}

/// The shaders of frames timed at `samples` per pixel: `compiled` (compiled with
/// `options`), or, where a refracting shader reads the depth buffer of another sample
/// count, the scene compiled again for it.
pub fn timing_shaders<'a>(
    scene: &lacquer_schema::Scene,
    compiled: &'a lacquer_compiler::CompiledScene,
    options: &lacquer_compiler::CompileOptions,
    samples: u32,
) -> Result<std::borrow::Cow<'a, lacquer_compiler::CompiledScene>, CliError> {
    let refracts = compiled.materials.iter().any(|m| m.blend == lacquer_compiler::BlendMode::Refraction);
    if options.multisampled == (samples > 1) || !refracts {
        return Ok(std::borrow::Cow::Borrowed(compiled));
    }
    let options = lacquer_compiler::CompileOptions { multisampled: samples > 1, ..*options };
    lacquer_compiler::compile_scene(scene, &options)
        .map(std::borrow::Cow::Owned)
        .map_err(|e| CliError::Input(format!("{}: {e}", scene.source)))
}

/// The device the frame times are measured on, with the built-in studio.
pub fn timing_renderer(adapter: Option<&str>, default_light: bool) -> Result<lacquer_renderer::Renderer, CliError> {
    let mut renderer = lacquer_renderer::Renderer::new(adapter).map_err(|e| CliError::Device(e.to_string()))?;
    renderer.set_environment(&lacquer_renderer::EnvironmentSource::Studio).map_err(|e| CliError::Device(e.to_string()))?;
    renderer.set_default_light(default_light);
    Ok(renderer)
}

fn measure(
    renderer: &lacquer_renderer::Renderer,
    scene: &lacquer_schema::Scene,
    compiled: &lacquer_compiler::CompiledScene,
    options: &lacquer_compiler::CompileOptions,
    count: usize,
    args: &CompileArgs,
) -> Result<Timings, CliError> {
    let device = |e: lacquer_renderer::RenderError| CliError::Device(format!("{}: {e}", scene.source));
    // The whole scene's pipelines, as a render builds them.
    let start = Instant::now();
    let gpu = renderer.upload_scene(scene, compiled).map_err(device)?;
    let pipelines_ms = start.elapsed().as_secs_f64() * 1e3;
    // With no frames to time, the timed shaders are not needed either.
    let timed = if args.timing_frames == 0 {
        std::borrow::Cow::Borrowed(compiled)
    } else {
        timing_shaders(scene, compiled, options, args.timing_samples)?
    };
    let bar = crate::render_cmd::progress_bar(true, count as u64, "frames");
    let mut per_material = Vec::new();
    let mut gpu_timestamps = true;
    for i in 0..count {
        if args.timing_frames == 0 {
            per_material.push(None);
            continue;
        }
        let material = (i < scene.materials.len()).then_some(i);
        let quad = renderer.fullscreen_scene(scene, timed.as_ref(), material, args.timing_samples).map_err(device)?;
        let big = renderer.frame_time(&quad, (1920, 1080), args.timing_frames).map_err(device)?;
        let small = renderer.frame_time(&quad, (512, 512), args.timing_frames).map_err(device)?;
        gpu_timestamps &= big.gpu_timestamps && small.gpu_timestamps;
        per_material.push(Some((big.ms, small.ms)));
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(Timings {
        per_material,
        gpu_timestamps,
        adapter: renderer.adapter_description(),
        pipelines_ms,
        pipelines: gpu.pipeline_count,
    })
}

pub fn run(asset: &Path, args: &CompileArgs, input: &InputArgs) -> Result<(), CliError> {
    if args.out.is_none() && !args.stats && !args.json {
        return Err(CliError::Usage("compile needs --out DIR, --stats or --json".into()));
    }
    if args.timings && args.out.is_none() {
        return Err(CliError::Usage("--timings puts the timings into --out's files: it needs --out DIR".into()));
    }
    let scene = crate::render_cmd::load_scene(Some(asset), input)?;
    let timed = args.stats || args.json || args.timings;
    let renderer = if timed { Some(timing_renderer(args.adapter.as_deref(), args.default_light)?) } else { None };
    // Everything compiles before anything is written: an error leaves no partial output.
    // With a device, for it (dual-source blending where it has it); without, for one
    // that has everything. Lit as `render` lights it.
    let base = match &renderer {
        Some(r) => r.compile_options(&scene),
        None => lacquer_compiler::CompileOptions::default().with_lights_of(&scene, args.default_light),
    };
    let options = lacquer_compiler::CompileOptions { optimize: args.optimize, skip_passes: args.skip_passes, ..base };
    let compiled =
        lacquer_compiler::compile_scene(&scene, &options).map_err(|e| CliError::Input(format!("{}: {e}", scene.source)))?;
    // The default material (last) is reported only when nothing else exists.
    let count = scene.materials.len().max(1);
    let timings = match &renderer {
        Some(r) => Some(measure(r, &scene, &compiled, &options, count, args)?),
        None => None,
    };
    let optimized = spirv_opt_stats(&compiled);
    let mut all = Vec::new();
    let mut files = Vec::new();
    for (i, cm) in compiled.materials.iter().enumerate().take(count) {
        let stem = file_stem(i, &cm.name);
        let times = timings.as_ref().and_then(|t| t.per_material[i]);
        let (opt, spirv_opt) = &optimized[&cm.variant];
        let stats = MaterialStats {
            material: &cm.name,
            variant: format!("{:016x}", cm.variant),
            passes: &cm.passes,
            shader: format!("{stem}.wgsl"),
            textures: &cm.textures,
            blend: cm.blend,
            naga_expressions: cm.stats.naga_expressions,
            spirv_instructions: cm.stats.spirv_instructions,
            spirv_instructions_opt: opt.map(|o| o.spirv_instructions),
            fragment_instructions: cm.stats.fragment_instructions,
            fragment_instructions_opt: opt.map(|o| o.fragment_instructions),
            spirv_opt: spirv_opt.clone(),
            texture_samples: cm.stats.texture_samples,
        };
        let timed = TimedStats {
            stats,
            compile_ms: cm.compile_ms,
            frame_ms_1080p: times.map(|t| t.0),
            frame_ms_512: times.map(|t| t.1),
            frame_samples: times.map(|_| args.timing_samples),
        };
        if args.out.is_some() {
            files.push((timed.stats.shader.clone(), cm.wgsl.clone().into_bytes()));
            files.push((format!("{stem}.json"), written_json_one(&timed, args.timings)));
        }
        all.push(timed);
    }
    if let Some(out) = &args.out {
        files.push(("stats.json".to_string(), written_json(&all.iter().collect::<Vec<_>>(), args.timings)));
        crate::output::replace_dir(out, &files, compile_output)?;
        eprintln!("{}: {} shaders written to {}", scene.source, all.len(), out.display());
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&all).expect("plain data serialises"));
    }
    if args.stats {
        // Beside --json, the table goes to stderr: stdout is the JSON alone.
        let table = table(&all);
        if args.json {
            eprint!("{table}");
        } else {
            print!("{table}");
        }
    }
    if let Some(t) = &timings {
        let how = if args.timing_frames == 0 {
            "not measured"
        } else if t.gpu_timestamps {
            "GPU timestamps"
        } else {
            "wall clock: the device has no timestamp queries"
        };
        eprintln!(
            "{}: on {}: scene uploaded ({} pipelines, textures, LUTs) in {:.0} ms; frame times: {how}, {} sample(s) per pixel",
            scene.source, t.adapter, t.pipelines, t.pipelines_ms, args.timing_samples
        );
    }
    Ok(())
}

/// What --out's files hold: the statistics, with the wall-clock figures only when asked
/// for (`--timings`), so that two runs write the same bytes.
fn written_json(all: &[&TimedStats], timings: bool) -> Vec<u8> {
    let text = if timings {
        serde_json::to_string_pretty(all)
    } else {
        serde_json::to_string_pretty(&all.iter().map(|t| &t.stats).collect::<Vec<_>>())
    };
    text.expect("plain data serialises").into_bytes()
}

/// `written_json` of one material: its object alone.
fn written_json_one(timed: &TimedStats, timings: bool) -> Vec<u8> {
    let text = if timings { serde_json::to_string_pretty(timed) } else { serde_json::to_string_pretty(&timed.stats) };
    text.expect("plain data serialises").into_bytes()
}

/// The talk's table: one row per material.
fn table(all: &[TimedStats]) -> String {
    use std::fmt::Write;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{:<36} {:<16} {:>6} {:>6} {:>8} {:>6} {:>7} {:>4} {:>9} {:>9} {:>8}  passes",
        "material", "variant", "naga", "spirv", "spirv-O", "frag", "frag-O", "tex", "ms 1080p", "ms 512", "compile"
    );
    for m in all {
        let s = &m.stats;
        let ms = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
        let opt = |v: Option<usize>| v.map_or("n/a".to_string(), |v| v.to_string());
        let _ = writeln!(
            t,
            "{:<36} {:<16} {:>6} {:>6} {:>8} {:>6} {:>7} {:>4} {:>9} {:>9} {:>6.1}ms  {}",
            s.material.chars().take(36).collect::<String>(),
            s.variant,
            s.naga_expressions,
            s.spirv_instructions,
            opt(s.spirv_instructions_opt),
            s.fragment_instructions,
            opt(s.fragment_instructions_opt),
            s.texture_samples,
            ms(m.frame_ms_1080p),
            ms(m.frame_ms_512),
            m.compile_ms,
            s.passes.join(", ")
        );
    }
    // Where spirv-opt measured nothing, the reason (once per reason).
    let mut reasons: Vec<&str> =
        all.iter().filter(|m| m.stats.spirv_instructions_opt.is_none()).map(|m| m.stats.spirv_opt.as_str()).collect();
    reasons.dedup();
    for r in reasons {
        let _ = writeln!(t, "spirv-O, frag-O: {r}");
    }
    t
}
