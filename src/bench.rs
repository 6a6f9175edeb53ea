//! `lacquer bench`: renders a turntable in a child process, as a user would, and
//! measures it from outside: time from process start to the first EXR on disk,
//! sustained frames per second (EXR writing included), and the child's peak memory.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::error::CliError;
use crate::render_cmd::{frame_file_name, Size};

#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Assets to render, one after the other; default: the built-in metallic x roughness grid.
    pub assets: Vec<PathBuf>,
    #[arg(long, default_value_t = 36)]
    pub turntable: u32,
    /// Frame size (default 512x512; 256x256 with --accuracy).
    #[arg(long)]
    pub size: Option<Size>,
    /// Repetitions; each figure is reported as min / median / max.
    #[arg(long, default_value_t = 3)]
    pub runs: u32,
    #[arg(long)]
    pub adapter: Option<String>,
    /// Print the results as JSON.
    #[arg(long)]
    pub json: bool,
    /// The compiler's benchmark instead (the talk's table): every material of the asset
    /// (default samples/talk_materials.glb) optimised against the uber-shader, full-screen
    /// frame times, and pipeline creation over every sample.
    #[arg(long)]
    pub compiler: bool,
    /// Frames averaged per full-screen time (--compiler).
    #[arg(long, default_value_t = 4)]
    pub frames: u32,
    /// Samples per pixel of the full-screen frames (--compiler): 1 (a full-screen quad has
    /// no edge to multisample) or 4 (as `render` draws).
    #[arg(long, default_value_t = lacquer_renderer::TIMING_SAMPLES, value_parser = crate::compile_cmd::parse_timing_samples)]
    pub timing_samples: u32,
    #[command(flatten)]
    pub input: crate::InputArgs,
    /// Run time against error instead: every quality setting of the real-time path
    /// against the reference renderer (default: every sample in samples/).
    #[arg(long)]
    pub accuracy: bool,
    /// --accuracy: samples per pixel of the reference.
    #[arg(long, default_value_t = 512)]
    pub spp: u32,
    /// --accuracy: where converged references are kept, by a hash of scene and settings.
    #[arg(long, default_value = "out/reference-cache")]
    pub cache: PathBuf,
    /// --accuracy: measure only these settings (repeatable; default all).
    #[arg(long = "setting", value_name = "NAME")]
    pub settings: Vec<String>,
    /// --accuracy: folder for accuracy.json and the plot accuracy.svg.
    #[arg(long, default_value = "out/accuracy")]
    pub out: PathBuf,
}

impl BenchArgs {
    fn size(&self) -> Size {
        self.size.unwrap_or(if self.accuracy { Size { width: 256, height: 256 } } else { Size { width: 512, height: 512 } })
    }
}

#[derive(Serialize)]
struct Run {
    first_frame_s: f64,
    total_s: f64,
    sustained_fps: f64,
    /// None where the platform does not report it (only Unix's wait4 is read).
    peak_rss_mib: Option<f64>,
}

#[derive(Serialize)]
struct Summary {
    asset: String,
    size: String,
    frames: u32,
    runs: Vec<Run>,
}

impl Summary {
    fn median(&self, f: impl Fn(&Run) -> f64) -> f64 {
        crate::bench_compiler::median(self.runs.iter().map(f).collect())
    }
}

/// Reaps the child if it has exited: its exit code (or None if killed by a signal) and its
/// own peak resident memory in MiB (Linux reports KiB).
#[cfg(unix)]
fn try_reap(child: &mut std::process::Child) -> Option<(Option<i32>, Option<f64>)> {
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: wait4 only writes into the two values we pass.
    let r = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut usage) };
    (r == pid).then(|| {
        let code = libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status));
        (code, Some(usage.ru_maxrss as f64 / 1024.0))
    })
}

/// Elsewhere the exit code only: no peak memory.
#[cfg(not(unix))]
fn try_reap(child: &mut std::process::Child) -> Option<(Option<i32>, Option<f64>)> {
    child.try_wait().ok().flatten().map(|status| (status.code(), None))
}

/// The largest peak memory of the runs, as printed.
fn peak_text(runs: &[Run]) -> String {
    match runs.iter().filter_map(|r| r.peak_rss_mib).reduce(f64::max) {
        Some(m) => format!("{m:.0}"),
        None => "n/a".into(),
    }
}

fn one_run(args: &BenchArgs, asset: Option<&PathBuf>, out: &std::path::Path) -> Result<Run, CliError> {
    let exe = std::env::current_exe().map_err(|e| CliError::Tool(format!("cannot find my own executable: {e}")))?;
    let log = out.with_extension("stderr.log");
    let mut cmd = Command::new(exe);
    cmd.arg("render");
    if let Some(a) = asset {
        cmd.arg(a);
    }
    cmd.args(["--turntable", &args.turntable.to_string()])
        .args(["--size", &format!("{}x{}", args.size().width, args.size().height)])
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        // A file, not a pipe: a child that says a lot must not block on a full pipe.
        .stderr(std::fs::File::create(&log).map_err(|e| crate::error::output_error(&log, e))?);
    if let Some(a) = &args.adapter {
        cmd.args(["--adapter", a]);
    }
    cmd.args(args.input.to_args());
    let start = Instant::now();
    let mut child = cmd.spawn().map_err(|e| CliError::Tool(format!("cannot start the renderer: {e}")))?;
    // Frames are renamed into place when complete, so existence means written.
    let mut seen = Vec::with_capacity(args.turntable as usize);
    let (code, peak_rss_mib) = loop {
        while (seen.len() as u32) < args.turntable && out.join(frame_file_name(seen.len() as u32)).exists() {
            seen.push(start.elapsed().as_secs_f64());
        }
        if let Some(done) = try_reap(&mut child) {
            break done;
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    let total_s = start.elapsed().as_secs_f64();
    while (seen.len() as u32) < args.turntable && out.join(frame_file_name(seen.len() as u32)).exists() {
        seen.push(total_s);
    }
    let err = std::fs::read_to_string(&log).unwrap_or_default();
    let _ = std::fs::remove_file(&log);
    if code != Some(0) {
        return Err(CliError::Tool(format!("the render failed (exit {code:?}): {}", err.trim())));
    }
    let first = seen.first().copied().unwrap_or(total_s);
    let last = seen.last().copied().unwrap_or(total_s);
    let sustained_fps = if seen.len() > 1 { (seen.len() - 1) as f64 / (last - first).max(1e-9) } else { f64::NAN };
    Ok(Run { first_frame_s: first, total_s, sustained_fps, peak_rss_mib })
}

fn spread(values: impl Iterator<Item = f64>) -> String {
    let mut v: Vec<f64> = values.collect();
    v.sort_by(f64::total_cmp);
    format!("{:.3} / {:.3} / {:.3}", v[0], v[v.len() / 2], v[v.len() - 1])
}

fn bench_asset(args: &BenchArgs, asset: Option<&PathBuf>) -> Result<Summary, CliError> {
    let name = asset.map(|p| p.display().to_string()).unwrap_or_else(|| "built-in sample".into());
    let mut runs = Vec::new();
    for i in 0..args.runs {
        let dir = std::env::temp_dir().join(format!("lacquer-bench-{}-{i}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let result = one_run(args, asset, &dir);
        let _ = std::fs::remove_dir_all(&dir);
        runs.push(result?);
        eprintln!("{name}: run {}/{} done", i + 1, args.runs);
    }
    Ok(Summary { asset: name, size: format!("{}x{}", args.size().width, args.size().height), frames: args.turntable, runs })
}

pub fn run(args: &BenchArgs) -> Result<(), CliError> {
    if args.accuracy {
        if args.compiler {
            return Err(CliError::Usage("--accuracy and --compiler are two benchmarks: give one".into()));
        }
        return crate::bench_accuracy::run(&crate::bench_accuracy::AccuracyArgs {
            assets: &args.assets,
            size: args.size(),
            spp: args.spp,
            cache: &args.cache,
            settings: &args.settings,
            adapter: args.adapter.as_deref(),
            json: args.json,
            out: &args.out,
        });
    }
    if args.runs == 0 || args.turntable < 2 {
        return Err(CliError::Usage("--runs must be at least 1 and --turntable at least 2".into()));
    }
    if args.compiler {
        if args.assets.len() > 1 {
            return Err(CliError::Usage("bench --compiler takes one asset".into()));
        }
        return crate::bench_compiler::run(args);
    }
    let assets: Vec<Option<&PathBuf>> =
        if args.assets.is_empty() { vec![None] } else { args.assets.iter().map(Some).collect() };
    let summaries = assets.into_iter().map(|a| bench_asset(args, a)).collect::<Result<Vec<_>, _>>()?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summaries).expect("plain data serialises"));
        return Ok(());
    }
    if let [summary] = summaries.as_slice() {
        println!(
            "{} at {}, {} frames, {} runs (min / median / max)",
            summary.asset,
            summary.size,
            summary.frames,
            summary.runs.len()
        );
        println!("  first EXR on disk after   {} s", spread(summary.runs.iter().map(|r| r.first_frame_s)));
        println!("  sustained frames / s      {}", spread(summary.runs.iter().map(|r| r.sustained_fps)));
        println!("  whole run                 {} s", spread(summary.runs.iter().map(|r| r.total_s)));
        println!("  peak memory (largest run) {} MiB", peak_text(&summary.runs));
        return Ok(());
    }
    // Several assets: one row each (medians), frame time relative to the first.
    let base = 1000.0 / summaries[0].median(|r| r.sustained_fps);
    println!("| asset | frame ms (median) | x first | first EXR s | peak MiB |");
    println!("| --- | --- | --- | --- | --- |");
    for s in &summaries {
        let ms = 1000.0 / s.median(|r| r.sustained_fps);
        println!(
            "| {} | {ms:.1} | {:.2} | {:.2} | {} |",
            s.asset,
            ms / base,
            s.median(|r| r.first_frame_s),
            peak_text(&s.runs)
        );
    }
    Ok(())
}
