//! `lacquer farm plan | task | verify | schema`: turntables on a render farm, with the
//! engines' own schedulers (Slurm, OpenJD / Deadline Cloud, Deadline 10, Kubernetes,
//! GNU parallel) and none of our own. `plan` writes the plan (`plan.rs`) and the engine's
//! job files (`engines.rs`); `task` runs one task of it as a one-job batch; `verify`
//! checks every frame and prints the command that renders only what is missing.

mod engines;
pub mod plan;

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::batch::{self, frame_state, ranges_text, FrameState};
use crate::error::{exit, output_error, CliError};
use crate::render_cmd::{FrameRange, RenderArgs};
use crate::InputArgs;
use plan::{Engine, Plan};

#[derive(clap::Subcommand, Debug)]
pub enum FarmCommand {
    /// Plan a manifest's turntables as tasks of --chunk frames for an engine: writes
    /// JOBDIR/plan.json and the engine's job files.
    Plan {
        manifest: PathBuf,
        #[arg(long, value_enum)]
        engine: Engine,
        /// Frames per task (clamped to each turntable, unless --pack).
        #[arg(long, default_value_t = 8)]
        chunk: u32,
        /// Let a task run on into the next turntable, so small turntables share a task
        /// (engines with task indices: slurm, k8s, parallel).
        #[arg(long)]
        pack: bool,
        /// The job folder: plan, job files, logs.
        #[arg(long = "out", value_name = "JOBDIR")]
        job_dir: PathBuf,
        /// CPUs each task asks for (lavapipe's threads).
        #[arg(long, default_value_t = 2)]
        cpus: u32,
        /// The lacquer executable on the farm's machines (default: this one).
        #[arg(long)]
        lacquer: Option<PathBuf>,
        /// The output folder template, replacing the manifest's `out` (as render --out).
        #[arg(long = "frames-out", value_name = "TEMPLATE")]
        frames_out: Option<String>,
        /// The container image of the Kubernetes Job (--engine k8s).
        #[arg(long, default_value = "lacquer:latest")]
        image: String,
    },
    /// Run one task of a plan: INDEX, else the engine's variable (SLURM_ARRAY_TASK_ID,
    /// JOB_COMPLETION_INDEX, PARALLEL_SEQ - 1); or --job NAME --frames A-B (OpenJD's and
    /// Deadline's frame ranges). Complete frames are not rendered again.
    Task {
        plan: PathBuf,
        index: Option<usize>,
        #[arg(long, requires = "frames")]
        job: Option<String>,
        #[arg(long, requires = "job")]
        frames: Option<FrameRange>,
        #[arg(long)]
        force: bool,
        #[arg(long)]
        adapter: Option<String>,
    },
    /// Check that every frame of a plan is a complete, NaN-free EXR of its settings;
    /// print what is missing and the command that renders only that (exit 1).
    Verify {
        plan: PathBuf,
        /// Print the result as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Print the JSON Schema of the plan.
    Schema,
}

pub fn run(cmd: FarmCommand) -> Result<i32, CliError> {
    match cmd {
        FarmCommand::Plan { manifest, engine, chunk, pack, job_dir, cpus, lacquer, frames_out, image } => {
            plan_cmd(&manifest, engine, (chunk, pack), &job_dir, cpus, lacquer, frames_out.as_deref(), &image)
                .map(|_| exit::OK)
        }
        FarmCommand::Task { plan, index, job, frames, force, adapter } => {
            task_cmd(&plan, index, job.zip(frames), force, adapter)
        }
        FarmCommand::Verify { plan, json } => verify_cmd(&plan, json),
        FarmCommand::Schema => {
            print!("{}", plan::schema_text());
            Ok(exit::OK)
        }
    }
}

fn absolute(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| std::env::current_dir().map(|d| d.join(p)).unwrap_or_else(|_| p.to_path_buf()))
}

#[allow(clippy::too_many_arguments)]
fn plan_cmd(
    manifest: &Path,
    engine: Engine,
    (chunk, pack): (u32, bool),
    job_dir: &Path,
    cpus: u32,
    lacquer: Option<PathBuf>,
    frames_out: Option<&str>,
    image: &str,
) -> Result<(), CliError> {
    if chunk == 0 || cpus == 0 {
        return Err(CliError::Usage("--chunk and --cpus must be at least 1".into()));
    }
    if pack && matches!(engine, Engine::Openjd | Engine::Deadline) {
        return Err(CliError::Usage("--pack is for engines with task indices (slurm, k8s, parallel): OpenJD and Deadline chunk each turntable's frames themselves".into()));
    }
    let manifest = absolute(manifest);
    let mut jobs = crate::turntables::load(&manifest, &RenderArgs::default(), &InputArgs::default(), frames_out)?;
    // Tasks run elsewhere, from another folder: every path absolute.
    for j in &mut jobs {
        j.asset = j.asset.as_deref().map(absolute);
        j.render.env = j.render.env.as_deref().map(absolute);
        j.input.allow_roots = j.input.allow_roots.iter().map(|r| absolute(r)).collect();
        j.out = absolute(&j.out);
    }
    let lacquer = match lacquer {
        Some(l) => l,
        None => std::env::current_exe().map_err(|e| CliError::Tool(format!("cannot find my own executable: {e}")))?,
    };
    std::fs::create_dir_all(job_dir.join("logs")).map_err(|e| output_error(job_dir, e))?;
    let job_dir = absolute(job_dir);
    let plan = Plan::new(manifest, lacquer, engine, chunk, pack, cpus, job_dir.clone(), jobs)?;
    plan.check().map_err(CliError::Input)?;
    let mut files =
        vec![(job_dir.join("plan.json"), serde_json::to_string_pretty(&plan).expect("plain data serialises").into_bytes())];
    files.extend(engines::job_files(&plan, image).into_iter().map(|(name, text)| (job_dir.join(name), text.into_bytes())));
    if let Some(dir) = files.iter().filter_map(|(p, _)| p.parent()).find(|d| !d.exists()) {
        std::fs::create_dir_all(dir).map_err(|e| output_error(dir, e))?;
    }
    crate::output::write_all_atomic(&files)?;
    // The job scripts are executable where files have modes.
    #[cfg(unix)]
    for (path, _) in &files {
        if path.extension().is_some_and(|e| e == "sh" || e == "sbatch") {
            use std::os::unix::fs::PermissionsExt;
            let _ = std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755));
        }
    }
    eprintln!(
        "{}: {} turntables, {} tasks of up to {chunk} frames",
        plan.job_dir.join("plan.json").display(),
        plan.jobs.len(),
        plan.tasks.len()
    );
    for (path, _) in &files[1..] {
        eprintln!("  {}", path.display());
    }
    eprintln!("submit: {}", engines::submit_command(&plan));
    Ok(())
}

/// The engine's task index, when it gives one: (index, the variable it came from).
fn index_from_engine() -> Result<Option<(usize, &'static str)>, CliError> {
    for (var, base) in [("SLURM_ARRAY_TASK_ID", 0), ("JOB_COMPLETION_INDEX", 0), ("PARALLEL_SEQ", 1)] {
        if let Ok(v) = std::env::var(var) {
            let n: usize = v.trim().parse().map_err(|_| CliError::Usage(format!("{var}={v} is not a task index")))?;
            let index = n.checked_sub(base).ok_or_else(|| CliError::Usage(format!("{var}={v}: it counts from {base}")))?;
            return Ok(Some((index, var)));
        }
    }
    Ok(None)
}

/// The CPUs the engine gave this task: (count, where from).
fn cpus_from_engine() -> Option<(usize, &'static str)> {
    if let Some(n) = std::env::var("SLURM_CPUS_PER_TASK").ok().and_then(|v| v.trim().parse().ok()).filter(|&n: &usize| n > 0) {
        return Some((n, "SLURM_CPUS_PER_TASK"));
    }
    // A container's CPU limit (Kubernetes): cgroup v2's quota over period.
    if let Ok(max) = std::fs::read_to_string("/sys/fs/cgroup/cpu.max") {
        let mut it = max.split_whitespace();
        if let (Some(Ok(quota)), Some(Ok(period))) = (it.next().map(str::parse::<f64>), it.next().map(str::parse::<f64>)) {
            if period > 0.0 {
                return Some(((quota / period).ceil().max(1.0) as usize, "the cgroup's cpu.max"));
            }
        }
    }
    std::thread::available_parallelism().ok().map(|n| (n.get(), "the CPUs this process may run on"))
}

/// Sizes lavapipe's threads (LP_NUM_THREADS, unless set) from the CPUs the engine gave a
/// `farm task`; called before any device is opened.
pub fn size_threads(cmd: &FarmCommand) {
    if !matches!(cmd, FarmCommand::Task { .. }) || std::env::var_os("LP_NUM_THREADS").is_some() {
        return;
    }
    if let Some((n, from)) = cpus_from_engine() {
        // Single-threaded here: no other thread reads the environment yet.
        std::env::set_var("LP_NUM_THREADS", n.to_string());
        eprintln!("lavapipe threads: {n} (from {from})");
    }
}

fn task_cmd(
    path: &Path,
    index: Option<usize>,
    range: Option<(String, FrameRange)>,
    force: bool,
    adapter: Option<String>,
) -> Result<i32, CliError> {
    let plan = plan::load(path)?;
    // (job, frames) of each part the task renders.
    let (parts, what): (Vec<(&batch::Job, FrameRange)>, String) = match range {
        Some((name, frames)) => {
            let job = plan.job(&name).ok_or_else(|| {
                let names: Vec<&str> = plan.jobs.iter().map(|j| j.name.as_str()).collect();
                CliError::Usage(format!("--job {name}: {} has no such job (it has {})", path.display(), names.join(", ")))
            })?;
            let selected = job.render.frame_numbers()?;
            if !selected.contains(&frames.first) || !selected.contains(&frames.last) {
                return Err(CliError::Usage(format!(
                    "--frames {frames} leaves `{name}`'s frames {}-{}",
                    selected.start(),
                    selected.end()
                )));
            }
            (vec![(job, frames)], format!("`{name}` frames {frames}"))
        }
        None => {
            let (index, from) = match index {
                Some(i) => (i, "the command line"),
                None => index_from_engine()?.ok_or_else(|| {
                    CliError::Usage("no task index: give INDEX, or run under an engine (SLURM_ARRAY_TASK_ID, JOB_COMPLETION_INDEX, PARALLEL_SEQ)".into())
                })?,
            };
            let Some(task) = plan.tasks.get(index) else {
                return Err(CliError::Usage(format!(
                    "task index {index} (from {from}) is outside the plan's tasks 0-{}",
                    plan.tasks.len().saturating_sub(1)
                )));
            };
            let parts: Vec<(&batch::Job, FrameRange)> = task
                .parts
                .iter()
                .map(|p| (plan.job(&p.job).expect("checked by plan::load"), FrameRange { first: p.first, last: p.last }))
                .collect();
            let names: Vec<String> = parts.iter().map(|(j, f)| format!("`{}` frames {f}", j.name)).collect();
            (parts, format!("task {index} (from {from}): {}", names.join(", ")))
        }
    };
    eprintln!("{what}");
    let jobs: Vec<batch::Job> = parts
        .into_iter()
        .map(|(job, frames)| {
            let mut job = job.clone();
            job.render.frames = Some(frames);
            job
        })
        .collect();
    let opts = batch::Options { adapter, force, progress: false };
    let (summary, _) = batch::run_jobs(&jobs, &opts)?;
    let mut failure = None;
    for r in summary.assets {
        eprintln!("{}: {} frames rendered, {} already complete", r.name, r.rendered, r.up_to_date);
        failure = failure.or(r.failure);
    }
    eprintln!("task done in {:.2} s", summary.seconds);
    // A part that failed fails the task, so the engine shows it and can run it again.
    match failure {
        Some(e) => Err(e),
        None => Ok(exit::OK),
    }
}

/// One job's frames that are not complete.
#[derive(Serialize)]
struct JobCheck {
    name: String,
    frames: usize,
    /// As ranges, `3-4,9`.
    missing: String,
    problems: Vec<FrameProblem>,
}

#[derive(Serialize)]
struct FrameProblem {
    frame: u32,
    path: PathBuf,
    problem: String,
}

#[derive(Serialize)]
struct Verification {
    plan: PathBuf,
    complete: bool,
    frames: usize,
    missing: usize,
    jobs: Vec<JobCheck>,
    /// The tasks that hold a missing frame.
    tasks_to_rerun: Vec<usize>,
    /// The engine's command that renders only those tasks.
    resubmit: Option<String>,
}

fn verify_cmd(path: &Path, json: bool) -> Result<i32, CliError> {
    let plan = plan::load(path)?;
    let mut jobs = Vec::new();
    let mut rerun = Vec::new();
    for job in &plan.jobs {
        let fingerprint = job.fingerprint();
        let frames = job.frames()?;
        let problems: Vec<FrameProblem> = frames
            .iter()
            .filter_map(|&n| match frame_state(job, n, &fingerprint) {
                FrameState::Complete => None,
                state => Some(FrameProblem { frame: n, path: job.frame_path(n), problem: state.describe() }),
            })
            .collect();
        for (index, part) in plan.parts().filter(|(_, p)| p.job == job.name) {
            if problems.iter().any(|p| (part.first..=part.last).contains(&p.frame)) && !rerun.contains(&index) {
                rerun.push(index);
            }
        }
        let missing: Vec<u32> = problems.iter().map(|p| p.frame).collect();
        jobs.push(JobCheck { name: job.name.clone(), frames: frames.len(), missing: ranges_text(&missing), problems });
    }
    let frames = jobs.iter().map(|j| j.frames).sum();
    let missing = jobs.iter().map(|j| j.problems.len()).sum();
    rerun.sort_unstable();
    let resubmit = (!rerun.is_empty()).then(|| engines::resubmit_command(&plan, &rerun));
    let v = Verification {
        plan: path.to_path_buf(),
        complete: missing == 0,
        frames,
        missing,
        jobs,
        tasks_to_rerun: rerun,
        resubmit,
    };
    if json {
        println!("{}", serde_json::to_string_pretty(&v).expect("plain data serialises"));
    }
    for j in &v.jobs {
        if j.problems.is_empty() {
            eprintln!("{}: {} frames complete", j.name, j.frames);
        } else {
            eprintln!("{}: {} of {} frames missing: {}", j.name, j.problems.len(), j.frames, j.missing);
            for p in &j.problems {
                eprintln!("  {}: {}", p.path.display(), p.problem);
            }
        }
    }
    match &v.resubmit {
        None => {
            eprintln!("{}: all {} frames complete", path.display(), v.frames);
            Ok(exit::OK)
        }
        Some(cmd) => {
            eprintln!(
                "{} of {} frames missing, in tasks {}; render only them with:",
                v.missing,
                v.frames,
                list(&v.tasks_to_rerun)
            );
            // The command alone on stdout (unless --json), for scripts.
            if !json {
                println!("{cmd}");
            } else {
                eprintln!("{cmd}");
            }
            Ok(exit::BATCH_FAILURE)
        }
    }
}

fn list(indices: &[usize]) -> String {
    indices.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(",")
}
