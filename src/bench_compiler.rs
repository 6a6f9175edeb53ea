//! `lacquer bench --compiler`: the talk's table. Every material of an asset compiled with
//! the passes and as the uber-shader (`--no-optimize`), measured on the device: SPIR-V
//! instructions (naga's, and after `spirv-opt -O`), and full-screen frame time (GPU timestamps), the two shaders timed
//! alternately so that drift in the machine's load falls on both; then the scene upload
//! (pipelines, textures, LUTs) and first frame of every sample, the pipelines' creation.

use std::path::PathBuf;
use std::time::Instant;

use serde::Serialize;

use crate::error::CliError;

#[derive(Serialize)]
pub struct MaterialRow {
    material: String,
    passes: Vec<&'static str>,
    /// naga's SPIR-V.
    spirv_optimized: usize,
    spirv_naive: usize,
    fragment_optimized: usize,
    fragment_naive: usize,
    /// The same after `spirv-opt -O` (None: not measured, `CompilerBench::spirv_opt` says why).
    spirv_opt_optimized: Option<usize>,
    spirv_opt_naive: Option<usize>,
    fragment_opt_optimized: Option<usize>,
    fragment_opt_naive: Option<usize>,
    compile_ms_optimized: f64,
    compile_ms_naive: f64,
    /// Medians over the runs.
    frame_ms_1080p_optimized: f64,
    frame_ms_1080p_naive: f64,
    frame_ms_512_optimized: f64,
    frame_ms_512_naive: f64,
}

#[derive(Serialize)]
pub struct SampleSetup {
    asset: String,
    pipelines: usize,
    upload_ms: f64,
    /// The first 64x64 frame after the upload: the driver compiles pipelines on first use.
    first_frame_ms: f64,
}

#[derive(Serialize)]
pub struct CompilerBench {
    adapter: String,
    gpu_timestamps: bool,
    runs: u32,
    frames: u32,
    /// Samples per pixel of the full-screen frames.
    timing_samples: u32,
    /// The spirv-opt of the `_opt` counts (its version), or why they are not measured.
    spirv_opt: String,
    materials: Vec<MaterialRow>,
    samples: Vec<SampleSetup>,
}

pub(crate) fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

pub fn run(args: &crate::bench::BenchArgs) -> Result<(), CliError> {
    let (runs, frames, samples) = (args.runs, args.frames, args.timing_samples);
    let default = PathBuf::from("samples/talk_materials.glb");
    let asset = args.assets.first().unwrap_or(&default);
    let scene = crate::render_cmd::load_scene(Some(asset), &args.input)?;
    let renderer = crate::compile_cmd::timing_renderer(args.adapter.as_deref(), true)?;
    let device = |e: lacquer_renderer::RenderError| CliError::Device(format!("{}: {e}", scene.source));
    // The shaders as `render` builds them (their statistics), and as the timed frames
    // take them (refraction's depth buffer may differ).
    let options = |optimize| lacquer_compiler::CompileOptions { optimize, ..renderer.compile_options(&scene) };
    let compile = |optimize| {
        lacquer_compiler::compile_scene(&scene, &options(optimize))
            .map_err(|e| CliError::Input(format!("{}: {e}", scene.source)))
    };
    let (optimized, naive) = (compile(true)?, compile(false)?);
    let (spirv_opt_optimized, spirv_opt_naive) =
        (crate::compile_cmd::spirv_opt_stats(&optimized), crate::compile_cmd::spirv_opt_stats(&naive));
    let timed_optimized = crate::compile_cmd::timing_shaders(&scene, &optimized, &options(true), samples)?;
    let timed_naive = crate::compile_cmd::timing_shaders(&scene, &naive, &options(false), samples)?;
    let bar = crate::render_cmd::progress_bar(true, (scene.materials.len() as u64) * runs as u64, "frames");
    let mut rows = Vec::new();
    let mut gpu_timestamps = true;
    for (i, m) in scene.materials.iter().enumerate() {
        let mut times: [Vec<f64>; 4] = Default::default();
        let quads = [
            renderer.fullscreen_scene(&scene, &timed_optimized, Some(i), samples).map_err(device)?,
            renderer.fullscreen_scene(&scene, &timed_naive, Some(i), samples).map_err(device)?,
        ];
        for _ in 0..runs {
            for (k, (quad, size)) in
                [(&quads[0], (1920, 1080)), (&quads[1], (1920, 1080)), (&quads[0], (512, 512)), (&quads[1], (512, 512))]
                    .into_iter()
                    .enumerate()
            {
                let t = renderer.frame_time(quad, size, frames).map_err(device)?;
                gpu_timestamps &= t.gpu_timestamps;
                times[k].push(t.ms);
            }
            bar.inc(1);
        }
        let (o, n) = (&optimized.materials[i], &naive.materials[i]);
        let (oo, no) = (spirv_opt_optimized[&o.variant].0, spirv_opt_naive[&n.variant].0);
        let [a, b, c, d] = times;
        rows.push(MaterialRow {
            material: m.name.clone(),
            passes: o.passes.clone(),
            spirv_optimized: o.stats.spirv_instructions,
            spirv_naive: n.stats.spirv_instructions,
            fragment_optimized: o.stats.fragment_instructions,
            fragment_naive: n.stats.fragment_instructions,
            spirv_opt_optimized: oo.map(|s| s.spirv_instructions),
            spirv_opt_naive: no.map(|s| s.spirv_instructions),
            fragment_opt_optimized: oo.map(|s| s.fragment_instructions),
            fragment_opt_naive: no.map(|s| s.fragment_instructions),
            compile_ms_optimized: o.compile_ms,
            compile_ms_naive: n.compile_ms,
            frame_ms_1080p_optimized: median(a),
            frame_ms_1080p_naive: median(b),
            frame_ms_512_optimized: median(c),
            frame_ms_512_naive: median(d),
        });
    }
    bar.finish_and_clear();
    // Pipeline creation over the whole sample set, in this process (the environment is
    // already made): upload, then the first frame, where the driver compiles.
    let mut setups = Vec::new();
    let mut names: Vec<PathBuf> = std::fs::read_dir("samples")
        .map_err(|e| CliError::Input(format!("samples: {e}")))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "glb"))
        .collect();
    names.sort();
    for path in names {
        let s = crate::render_cmd::load_scene(Some(&path), &args.input)?;
        let options = renderer.compile_options(&s);
        let compiled =
            lacquer_compiler::compile_scene(&s, &options).map_err(|e| CliError::Input(format!("{}: {e}", s.source)))?;
        // Each sample's own pipelines, not those an earlier one built.
        renderer.forget_pipelines();
        let start = Instant::now();
        let gpu = renderer.upload_scene(&s, &compiled).map_err(device)?;
        let upload_ms = start.elapsed().as_secs_f64() * 1e3;
        let start = Instant::now();
        renderer.render_frame(&gpu, (64, 64), 0, 1).map_err(device)?;
        let first_frame_ms = start.elapsed().as_secs_f64() * 1e3;
        renderer.take_pass_times();
        setups.push(SampleSetup { asset: s.source.clone(), pipelines: gpu.pipeline_count, upload_ms, first_frame_ms });
    }
    let bench = CompilerBench {
        adapter: renderer.adapter_description(),
        gpu_timestamps,
        runs,
        frames,
        timing_samples: samples,
        // One tool for the whole run: the first material's answer says which, or why none.
        spirv_opt: spirv_opt_optimized.values().next().map(|(_, v)| v.clone()).unwrap_or_default(),
        materials: rows,
        samples: setups,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&bench).expect("plain data serialises"));
        return Ok(());
    }
    print_tables(&bench);
    Ok(())
}

fn print_tables(b: &CompilerBench) {
    println!(
        "{} runs x {} frames of {} sample(s) per pixel on {} ({}), medians; optimised / naive (ratio)\n",
        b.runs,
        b.frames,
        b.timing_samples,
        b.adapter,
        if b.gpu_timestamps { "GPU timestamps" } else { "wall clock" }
    );
    println!(
        "| material | SPIR-V (naga) | SPIR-V (spirv-opt -O) | fragment instructions (naga) | fragment instructions (spirv-opt -O) | ms 1920x1080 | ms 512x512 | compile ms |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
    let pair = |o: f64, n: f64, digits: usize| format!("{o:.digits$} / {n:.digits$} ({:.2})", o / n);
    let opt_pair = |o: Option<usize>, n: Option<usize>| match (o, n) {
        (Some(o), Some(n)) => pair(o as f64, n as f64, 0),
        _ => "n/a".to_string(),
    };
    for r in &b.materials {
        println!(
            "| {} | {} | {} | {} | {} | {} | {} | {:.1} / {:.1} |",
            r.material,
            pair(r.spirv_optimized as f64, r.spirv_naive as f64, 0),
            opt_pair(r.spirv_opt_optimized, r.spirv_opt_naive),
            pair(r.fragment_optimized as f64, r.fragment_naive as f64, 0),
            opt_pair(r.fragment_opt_optimized, r.fragment_opt_naive),
            pair(r.frame_ms_1080p_optimized, r.frame_ms_1080p_naive, 1),
            pair(r.frame_ms_512_optimized, r.frame_ms_512_naive, 2),
            r.compile_ms_optimized,
            r.compile_ms_naive
        );
    }
    println!("\nspirv-opt -O: {}", b.spirv_opt);
    println!("\n| sample | pipelines | upload ms | first frame ms |");
    println!("| --- | --- | --- | --- |");
    for s in &b.samples {
        println!("| {} | {} | {:.0} | {:.0} |", s.asset, s.pipelines, s.upload_ms, s.first_frame_ms);
    }
    let (p, u, f) =
        b.samples.iter().fold((0, 0.0, 0.0), |(p, u, f), s| (p + s.pipelines, u + s.upload_ms, f + s.first_frame_ms));
    println!("| all {} samples | {p} | {u:.0} | {f:.0} |", b.samples.len());
}
