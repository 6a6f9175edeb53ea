//! Many turntables in one process (`lacquer render ASSET... --out 'DIR/{stem}'`,
//! `lacquer render --manifest turntables.toml`, `lacquer farm task`): one device, each
//! environment's lighting computed once (jobs run grouped by environment), one USD bridge,
//! wgpu's pipeline cache kept on disk, and the next asset loaded on a thread while the
//! current one renders. A failing asset is reported and the others go on.
//!
//! Resumable and safe to kill: every frame is written under a temporary name and renamed,
//! and a frame that is already a complete, NaN-free EXR of the right size rendered with
//! the same settings (the `SETTINGS_ATTRIBUTE` in its header) is not rendered again
//! unless `force`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::error::{exit, CliError};
use crate::render_cmd::{self, frame_file_name, RenderArgs, RenderSession, SETTINGS_ATTRIBUTE};
use crate::InputArgs;

/// One turntable to render: what, where and how.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Job {
    /// Names the turntable in reports and `{name}` in an output template; unique in a batch.
    pub name: String,
    /// The asset; none: the built-in sample.
    pub asset: Option<PathBuf>,
    /// The folder its frames go to, as `frame_NNNN.exr`.
    pub out: PathBuf,
    pub render: RenderArgs,
    pub input: InputArgs,
}

impl Job {
    /// The frames selected (`render.frames`, else the whole turntable).
    pub fn frames(&self) -> Result<Vec<u32>, CliError> {
        Ok(self.render.frame_numbers()?.collect())
    }

    pub fn frame_path(&self, n: u32) -> PathBuf {
        self.out.join(frame_file_name(n))
    }

    /// What decides a frame's pixels besides its number, as written into each frame's
    /// header: the asset and environment (real paths), every render setting but the
    /// frame selection, the adapter and the GPU timeout, and the import options.
    pub fn fingerprint(&self) -> String {
        let real = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
        let render = RenderArgs {
            frames: None,
            adapter: None,
            gpu_timeout: None,
            env: self.render.env.as_deref().map(real),
            ..self.render.clone()
        };
        let doc = serde_json::json!({
            "asset": self.asset.as_deref().map(real),
            "render": render,
            "input": self.input,
        });
        doc.to_string()
    }
}

/// What is on disk under a frame's name.
#[derive(Clone, Debug, PartialEq)]
pub enum FrameState {
    Missing,
    /// Not a complete EXR (a truncated or foreign file): the reader's words.
    Unreadable(String),
    /// A complete EXR, but not of this job: another size, or other settings.
    Stale(String),
    /// A complete EXR of this job with NaN samples (how many).
    NotANumber(u64),
    Complete,
}

impl FrameState {
    pub fn describe(&self) -> String {
        match self {
            FrameState::Missing => "missing".into(),
            FrameState::Unreadable(e) => format!("not a complete EXR ({e})"),
            FrameState::Stale(why) => why.clone(),
            FrameState::NotANumber(n) => format!("{n} NaN samples"),
            FrameState::Complete => "complete".into(),
        }
    }
}

/// Reads frame `n` of `job` back whole (every channel decoded) and says what it is;
/// `fingerprint` is `job.fingerprint()`.
pub fn frame_state(job: &Job, n: u32, fingerprint: &str) -> FrameState {
    use exr::prelude::*;
    let path = job.frame_path(n);
    if !path.exists() {
        return FrameState::Missing;
    }
    let image = match read_all_flat_layers_from_file(&path) {
        Ok(image) => image,
        Err(e) => return FrameState::Unreadable(e.to_string()),
    };
    let Some(layer) = image.layer_data.first() else { return FrameState::Unreadable("no layer".into()) };
    let (w, h) = (job.render.size.width as usize, job.render.size.height as usize);
    if (layer.size.width(), layer.size.height()) != (w, h) {
        return FrameState::Stale(format!("{}x{}, not {w}x{h}", layer.size.width(), layer.size.height()));
    }
    match layer.attributes.other.get(&Text::from(SETTINGS_ATTRIBUTE)) {
        Some(AttributeValue::Text(t)) if *t == *fingerprint => {}
        _ => return FrameState::Stale("rendered with other settings".into()),
    }
    let nan: u64 = layer
        .channel_data
        .list
        .iter()
        .map(|c| match &c.sample_data {
            FlatSamples::F16(v) => v.iter().filter(|s| s.is_nan()).count() as u64,
            FlatSamples::F32(v) => v.iter().filter(|s| s.is_nan()).count() as u64,
            FlatSamples::U32(_) => 0,
        })
        .sum();
    if nan > 0 {
        FrameState::NotANumber(nan)
    } else {
        FrameState::Complete
    }
}

/// Consecutive runs of frame numbers (ascending), as inclusive ranges.
pub fn runs(frames: &[u32]) -> Vec<(u32, u32)> {
    let mut out: Vec<(u32, u32)> = Vec::new();
    for &f in frames {
        match out.last_mut() {
            Some((_, last)) if *last + 1 == f => *last = f,
            _ => out.push((f, f)),
        }
    }
    out
}

/// Frame numbers as ranges, `0-3,7,9-10`.
pub fn ranges_text(frames: &[u32]) -> String {
    let parts: Vec<String> =
        runs(frames).into_iter().map(|(a, b)| if a == b { a.to_string() } else { format!("{a}-{b}") }).collect();
    parts.join(",")
}

/// Where wgpu's pipeline cache is kept between runs: `$LACQUER_CACHE_DIR/pipelines`, else
/// `$XDG_CACHE_HOME/lacquer/pipelines`, else `~/.cache/lacquer/pipelines`.
pub fn pipeline_cache_dir() -> Option<PathBuf> {
    let var = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty()).map(PathBuf::from);
    let base = var("LACQUER_CACHE_DIR")
        .or_else(|| var("XDG_CACHE_HOME").map(|d| d.join("lacquer")))
        .or_else(|| var("HOME").map(|d| d.join(".cache").join("lacquer")))?;
    Some(base.join("pipelines"))
}

/// How a batch runs.
#[derive(Clone, Debug, Default)]
pub struct Options {
    pub adapter: Option<String>,
    /// Render every selected frame, complete or not.
    pub force: bool,
    /// A progress bar per asset on a terminal.
    pub progress: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Frames were rendered.
    Rendered,
    /// Every selected frame was already complete.
    UpToDate,
    Failed,
}

/// One asset's outcome.
#[derive(Debug, Serialize)]
pub struct AssetReport {
    pub name: String,
    pub asset: String,
    pub out: PathBuf,
    pub status: Status,
    /// The frames rendered by this run, as ranges (`0-3,7`).
    pub frames_rendered: String,
    pub rendered: usize,
    /// Selected frames that were already complete.
    pub up_to_date: usize,
    /// Loading the asset (on the loader thread, while the previous asset rendered).
    pub load_s: f64,
    /// Compiling, uploading and rendering it, EXR writing included.
    pub render_s: f64,
    pub error: Option<String>,
    pub exit_code: Option<i32>,
    #[serde(skip)]
    pub failure: Option<CliError>,
}

/// The whole batch's outcome, as `--json` prints it.
#[derive(Debug, Serialize)]
pub struct Summary {
    pub adapter: String,
    /// wgpu's pipeline cache file, where the backend has one.
    pub pipeline_cache: Option<PathBuf>,
    pub assets: Vec<AssetReport>,
    pub rendered: usize,
    pub up_to_date: usize,
    pub failed: usize,
    pub frames_rendered: usize,
    pub seconds: f64,
}

/// An asset read on the loader thread.
struct Loaded {
    index: usize,
    /// The selected frames that are not complete yet (all of them when forced).
    todo: Vec<u32>,
    selected: usize,
    /// None: nothing to render, the asset was not read.
    scene: Result<Option<lacquer_schema::Scene>, CliError>,
    load_s: f64,
}

fn load(index: usize, job: &Job, force: bool) -> Loaded {
    let start = Instant::now();
    let frames = match job.frames() {
        Ok(f) => f,
        Err(e) => return Loaded { index, todo: Vec::new(), selected: 0, scene: Err(e), load_s: 0.0 },
    };
    let fingerprint = job.fingerprint();
    let todo: Vec<u32> =
        frames.iter().copied().filter(|&n| force || frame_state(job, n, &fingerprint) != FrameState::Complete).collect();
    let scene = if todo.is_empty() { Ok(None) } else { render_cmd::load_scene(job.asset.as_deref(), &job.input).map(Some) };
    Loaded { index, todo, selected: frames.len(), scene, load_s: start.elapsed().as_secs_f64() }
}

/// Removes what a killed run left of the frames about to be rendered: their temporary
/// files (`.frame_NNNN.exr.PID.tmp`). Frames of other runs writing into the same folder
/// (other farm tasks) are never among them.
fn remove_stale_temporaries(out: &Path, todo: &[u32]) {
    let Ok(entries) = std::fs::read_dir(out) else { return };
    let wanted: std::collections::HashSet<String> = todo.iter().map(|&n| format!(".{}.", frame_file_name(n))).collect();
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.ends_with(".tmp") && wanted.iter().any(|w| name.starts_with(w.as_str())) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

fn render_loaded(session: &mut RenderSession, job: &Job, loaded: Loaded, opts: &Options) -> AssetReport {
    let start = Instant::now();
    let mut report = AssetReport {
        name: job.name.clone(),
        asset: job.asset.as_ref().map(|a| a.display().to_string()).unwrap_or_else(|| render_cmd::BUILTIN_NAME.into()),
        out: job.out.clone(),
        status: Status::UpToDate,
        frames_rendered: String::new(),
        rendered: 0,
        up_to_date: loaded.selected - loaded.todo.len(),
        load_s: loaded.load_s,
        render_s: 0.0,
        error: None,
        exit_code: None,
        failure: None,
    };
    let result = loaded.scene.and_then(|scene| {
        let Some(scene) = scene else { return Ok(()) };
        session.set_environment_for(&scene, &job.render, &job.input.limits())?;
        remove_stale_temporaries(&job.out, &loaded.todo);
        let written =
            session.render_frames(&scene, &job.render, &job.out, &loaded.todo, opts.progress, Some(&job.fingerprint()))?;
        report.rendered = written.len();
        report.frames_rendered = ranges_text(&loaded.todo);
        report.status = Status::Rendered;
        Ok(())
    });
    if let Err(e) = result {
        report.status = Status::Failed;
        report.error = Some(e.to_string());
        report.exit_code = Some(e.exit_code());
        report.failure = Some(e);
    }
    report.render_s = start.elapsed().as_secs_f64();
    report
}

/// Renders every job on one device; a job that fails is reported and the others go on.
/// Only a device that cannot be opened fails the whole batch.
pub fn run_jobs(jobs: &[Job], opts: &Options) -> Result<(Summary, RenderSession), CliError> {
    let start = Instant::now();
    let mut session = RenderSession::open(opts.adapter.as_deref())?;
    let pipeline_cache = pipeline_cache_dir().and_then(|d| session.use_pipeline_cache(&d));
    eprintln!("adapter: {}", session.adapter());
    // Grouped by environment, so each environment's lighting is computed once.
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by(|&a, &b| jobs[a].render.env.cmp(&jobs[b].render.env));
    let mut reports: Vec<AssetReport> = Vec::with_capacity(jobs.len());
    std::thread::scope(|scope| {
        // One asset ahead: the next is read while this one renders.
        let (tx, rx) = std::sync::mpsc::sync_channel::<Loaded>(1);
        let order = &order;
        scope.spawn(move || {
            for &i in order {
                if tx.send(load(i, &jobs[i], opts.force)).is_err() {
                    break;
                }
            }
        });
        for loaded in rx {
            let job = &jobs[loaded.index];
            let report = render_loaded(&mut session, job, loaded, opts);
            // The pass times are the single-asset render's statistics; a batch drops them.
            if jobs.len() > 1 {
                session.pass_times();
            }
            let done = reports.len() + 1;
            match (&report.status, &report.error) {
                (Status::Failed, Some(e)) => eprintln!("[{done}/{}] {}: FAILED: {e}", jobs.len(), job.name),
                (Status::UpToDate, _) => {
                    eprintln!("[{done}/{}] {}: {} frames up to date", jobs.len(), job.name, report.up_to_date)
                }
                _ => eprintln!(
                    "[{done}/{}] {}: {} frames rendered ({} up to date) in {:.2} s",
                    jobs.len(),
                    job.name,
                    report.rendered,
                    report.up_to_date,
                    report.render_s
                ),
            }
            if report.rendered > 0 {
                if let Err(e) = session.save_pipeline_cache() {
                    eprintln!("warning: {e}");
                }
            }
            reports.push(report);
        }
    });
    let count = |s: Status| reports.iter().filter(|r| r.status == s).count();
    let summary = Summary {
        adapter: session.adapter(),
        pipeline_cache,
        rendered: count(Status::Rendered),
        up_to_date: count(Status::UpToDate),
        failed: count(Status::Failed),
        frames_rendered: reports.iter().map(|r| r.rendered).sum(),
        seconds: start.elapsed().as_secs_f64(),
        assets: reports,
    };
    Ok((summary, session))
}

/// The summary as a table on stderr.
pub fn print_summary(s: &Summary) {
    let width = s.assets.iter().map(|r| r.name.len()).max().unwrap_or(5).max(5);
    eprintln!(
        "{:<width$}  {:<10}  {:>8}  {:>10}  {:>7}  {:>9}",
        "asset", "status", "rendered", "up to date", "load s", "render s"
    );
    for r in &s.assets {
        let status = match r.status {
            Status::Rendered => "rendered",
            Status::UpToDate => "up to date",
            Status::Failed => "FAILED",
        };
        eprintln!(
            "{:<width$}  {:<10}  {:>8}  {:>10}  {:>7.2}  {:>9.2}",
            r.name, status, r.rendered, r.up_to_date, r.load_s, r.render_s
        );
    }
    eprintln!(
        "{} assets: {} rendered, {} up to date, {} failed; {} frames in {:.2} s",
        s.assets.len(),
        s.rendered,
        s.up_to_date,
        s.failed,
        s.frames_rendered,
        s.seconds
    );
}

/// `lacquer render`'s arguments.
pub struct RenderCommand {
    pub assets: Vec<PathBuf>,
    pub manifest: Option<PathBuf>,
    pub settings: RenderArgs,
    pub out: Option<String>,
    pub input: InputArgs,
    pub force: bool,
    pub json: bool,
}

/// The stem of an asset's file name (`{stem}` in an output template).
pub fn stem(asset: Option<&Path>) -> String {
    match asset {
        Some(a) => a.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "asset".into()),
        None => "metal_rough_grid".into(),
    }
}

/// `template` with `{stem}` and `{name}` filled in.
pub fn fill_template(template: &str, stem: &str, name: &str) -> PathBuf {
    PathBuf::from(template.replace("{stem}", stem).replace("{name}", name))
}

/// Every job writes into its own folder and has its own name.
pub fn check_distinct(jobs: &[Job]) -> Result<(), String> {
    for (i, a) in jobs.iter().enumerate() {
        for b in &jobs[..i] {
            if a.name == b.name {
                return Err(format!("two assets are named `{}`", a.name));
            }
            if a.out == b.out {
                return Err(format!("`{}` and `{}` would both write into {}", b.name, a.name, a.out.display()));
            }
        }
    }
    Ok(())
}

pub fn run(cmd: RenderCommand) -> Result<i32, CliError> {
    cmd.settings.frame_numbers()?;
    render_cmd::check_renderer_flags(&cmd.settings)?;
    if cmd.settings.reference {
        // The reference renders one asset at a time: a batch of them is a loop of commands.
        if cmd.manifest.is_some() || cmd.assets.len() > 1 {
            return Err(CliError::Usage("--reference renders one asset: give one ASSET, not several or a --manifest".into()));
        }
        let out = cmd.out.as_deref().ok_or_else(|| CliError::Usage("--out DIR is needed".into()))?;
        let asset = cmd.assets.first().map(PathBuf::as_path);
        let out = fill_template(out, &stem(asset), &stem(asset));
        render_cmd::run_reference(asset, &cmd.settings, &out, &cmd.input)?;
        return Ok(crate::error::exit::OK);
    }
    let (jobs, batch) = match &cmd.manifest {
        Some(m) => {
            if !cmd.assets.is_empty() {
                return Err(CliError::Usage("give assets or --manifest, not both".into()));
            }
            (crate::turntables::load(m, &cmd.settings, &cmd.input, cmd.out.as_deref())?, true)
        }
        None => {
            let template = cmd
                .out
                .clone()
                .ok_or_else(|| CliError::Usage("--out DIR is needed (or a --manifest that sets `out`)".into()))?;
            if cmd.assets.len() > 1 && !template.contains("{stem}") && !template.contains("{name}") {
                return Err(CliError::Usage(format!(
                    "--out {template} is one folder for {} assets: put {{stem}} in it, e.g. '{template}/{{stem}}'",
                    cmd.assets.len()
                )));
            }
            let assets: Vec<Option<&Path>> =
                if cmd.assets.is_empty() { vec![None] } else { cmd.assets.iter().map(|a| Some(a.as_path())).collect() };
            let jobs: Vec<Job> = assets
                .into_iter()
                .map(|a| {
                    let name = stem(a);
                    Job {
                        out: fill_template(&template, &name, &name),
                        name,
                        asset: a.map(Path::to_path_buf),
                        render: cmd.settings.clone(),
                        input: cmd.input.clone(),
                    }
                })
                .collect();
            check_distinct(&jobs).map_err(CliError::Usage)?;
            (jobs, cmd.assets.len() > 1)
        }
    };
    let opts = Options { adapter: cmd.settings.adapter.clone(), force: cmd.force, progress: true };
    let (mut summary, session) = run_jobs(&jobs, &opts)?;
    if cmd.json {
        println!("{}", serde_json::to_string_pretty(&summary).expect("plain data serialises"));
    }
    if !batch {
        // One asset: its own exit code, as a single render always had.
        let report = summary.assets.remove(0);
        if let Some(e) = report.failure {
            return Err(e);
        }
        if report.rendered > 0 {
            render_cmd::print_pass_times(&session);
        }
        let source =
            jobs[0].asset.as_ref().map(|a| a.display().to_string()).unwrap_or_else(|| render_cmd::BUILTIN_NAME.into());
        eprintln!(
            "{source}: {} frames written to {} ({} already complete)",
            report.rendered,
            report.out.display(),
            report.up_to_date
        );
        return Ok(exit::OK);
    }
    print_summary(&summary);
    Ok(if summary.failed > 0 { exit::BATCH_FAILURE } else { exit::OK })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_join_consecutive_frames() {
        assert_eq!(runs(&[0, 1, 2, 5, 7, 8]), vec![(0, 2), (5, 5), (7, 8)]);
        assert_eq!(ranges_text(&[0, 1, 2, 5, 7, 8]), "0-2,5,7-8");
        assert_eq!(ranges_text(&[]), "");
    }

    #[test]
    fn templates_and_distinct_outputs() {
        assert_eq!(fill_template("r/{stem}/x-{name}", "chair", "c"), PathBuf::from("r/chair/x-c"));
        let job = |name: &str, out: &str| Job {
            name: name.into(),
            asset: None,
            out: out.into(),
            render: RenderArgs::default(),
            input: InputArgs::default(),
        };
        assert!(check_distinct(&[job("a", "o/a"), job("b", "o/b")]).is_ok());
        assert!(check_distinct(&[job("a", "o/a"), job("a", "o/b")]).unwrap_err().contains("named `a`"));
        assert!(check_distinct(&[job("a", "o"), job("b", "o")]).unwrap_err().contains("both write"));
    }

    #[test]
    fn the_fingerprint_ignores_the_frame_selection_only() {
        let a =
            Job { name: "a".into(), asset: None, out: "o".into(), render: RenderArgs::default(), input: InputArgs::default() };
        let mut b = a.clone();
        b.render.frames = Some(render_cmd::FrameRange { first: 2, last: 3 });
        b.render.adapter = Some("vulkan".into());
        assert_eq!(a.fingerprint(), b.fingerprint());
        b.render.exposure = 1.0;
        assert_ne!(a.fingerprint(), b.fingerprint());
    }
}
