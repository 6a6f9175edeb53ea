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
    /// Asset to render; default: the built-in metallic x roughness grid.
    pub asset: Option<PathBuf>,
    #[arg(long, default_value_t = 36)]
    pub turntable: u32,
    #[arg(long, default_value = "512x512")]
    pub size: Size,
    /// Repetitions; each figure is reported as min / median / max.
    #[arg(long, default_value_t = 3)]
    pub runs: u32,
    #[arg(long)]
    pub adapter: Option<String>,
    /// Print the results as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct Run {
    first_frame_s: f64,
    total_s: f64,
    sustained_fps: f64,
    peak_rss_mib: f64,
}

#[derive(Serialize)]
struct Summary {
    asset: String,
    size: String,
    frames: u32,
    runs: Vec<Run>,
}

/// Peak resident memory of the largest child waited for so far (Linux: KiB).
fn children_peak_rss_mib() -> f64 {
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: getrusage only writes into the struct we pass.
    let ok = unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut usage) } == 0;
    if ok {
        usage.ru_maxrss as f64 / 1024.0
    } else {
        f64::NAN
    }
}

fn one_run(args: &BenchArgs, out: &std::path::Path) -> Result<Run, CliError> {
    let exe = std::env::current_exe().map_err(|e| CliError::Tool(format!("cannot find my own executable: {e}")))?;
    let mut cmd = Command::new(exe);
    cmd.arg("render");
    if let Some(a) = &args.asset {
        cmd.arg(a);
    }
    cmd.args(["--turntable", &args.turntable.to_string()])
        .args(["--size", &format!("{}x{}", args.size.width, args.size.height)])
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    if let Some(a) = &args.adapter {
        cmd.args(["--adapter", a]);
    }
    let start = Instant::now();
    let mut child = cmd.spawn().map_err(|e| CliError::Tool(format!("cannot start the renderer: {e}")))?;
    // Frames are renamed into place when complete, so existence means written.
    let mut seen = Vec::with_capacity(args.turntable as usize);
    let status = loop {
        while (seen.len() as u32) < args.turntable && out.join(frame_file_name(seen.len() as u32)).exists() {
            seen.push(start.elapsed().as_secs_f64());
        }
        if let Some(status) = child.try_wait().map_err(|e| CliError::Tool(e.to_string()))? {
            break status;
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    let total_s = start.elapsed().as_secs_f64();
    while (seen.len() as u32) < args.turntable && out.join(frame_file_name(seen.len() as u32)).exists() {
        seen.push(total_s);
    }
    if !status.success() {
        let mut err = String::new();
        if let Some(mut e) = child.stderr.take() {
            use std::io::Read;
            let _ = e.read_to_string(&mut err);
        }
        return Err(CliError::Tool(format!("the render failed ({status}): {}", err.trim())));
    }
    let first = seen.first().copied().unwrap_or(total_s);
    let last = seen.last().copied().unwrap_or(total_s);
    let sustained_fps = if seen.len() > 1 { (seen.len() - 1) as f64 / (last - first).max(1e-9) } else { f64::NAN };
    Ok(Run { first_frame_s: first, total_s, sustained_fps, peak_rss_mib: children_peak_rss_mib() })
}

fn spread(values: impl Iterator<Item = f64>) -> String {
    let mut v: Vec<f64> = values.collect();
    v.sort_by(f64::total_cmp);
    format!("{:.3} / {:.3} / {:.3}", v[0], v[v.len() / 2], v[v.len() - 1])
}

pub fn run(args: &BenchArgs) -> Result<(), CliError> {
    if args.runs == 0 || args.turntable == 0 {
        return Err(CliError::Usage("--runs and --turntable must be at least 1".into()));
    }
    let mut runs = Vec::new();
    for i in 0..args.runs {
        let dir = std::env::temp_dir().join(format!("lacquer-bench-{}-{i}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let result = one_run(args, &dir);
        let _ = std::fs::remove_dir_all(&dir);
        runs.push(result?);
        eprintln!("run {}/{} done", i + 1, args.runs);
    }
    let summary = Summary {
        asset: args.asset.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "built-in sample".into()),
        size: format!("{}x{}", args.size.width, args.size.height),
        frames: args.turntable,
        runs,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary).expect("plain data serialises"));
    } else {
        println!("{} at {}, {} frames, {} runs (min / median / max)", summary.asset, summary.size, summary.frames, summary.runs.len());
        println!("  first EXR on disk after   {} s", spread(summary.runs.iter().map(|r| r.first_frame_s)));
        println!("  sustained frames / s      {}", spread(summary.runs.iter().map(|r| r.sustained_fps)));
        println!("  whole run                 {} s", spread(summary.runs.iter().map(|r| r.total_s)));
        println!("  peak memory (largest run) {:.0} MiB", summary.runs.iter().map(|r| r.peak_rss_mib).fold(0.0, f64::max));
    }
    Ok(())
}
