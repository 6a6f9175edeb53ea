//! `lacquer render`: asset -> compiled materials -> turntable frames -> EXR files.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use lacquer_renderer::{EnvironmentSource, Renderer};
use lacquer_schema::Scene;

use crate::error::{output_error, CliError};
use crate::InputArgs;

/// The built-in sample: the metallic x roughness sphere grid from samples/.
pub const BUILTIN_SAMPLE: &[u8] = include_bytes!("../samples/metal_rough_grid.glb");
pub const BUILTIN_NAME: &str = "built-in sample (samples/metal_rough_grid.glb)";

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Size {
    pub width: u32,
    pub height: u32,
}

impl FromStr for Size {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("size `{s}` is not WxH"))?;
        let parse = |v: &str| v.trim().parse::<u32>().ok().filter(|&n| (1..=16384).contains(&n));
        match (parse(w), parse(h)) {
            (Some(width), Some(height)) => Ok(Size { width, height }),
            _ => Err(format!("size `{s}`: width and height must be 1..=16384")),
        }
    }
}

/// An inclusive range of frame numbers, `A-B` or `A`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameRange {
    pub first: u32,
    pub last: u32,
}

impl FromStr for FrameRange {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (a, b) = s.split_once('-').unwrap_or((s, s));
        let first = a.trim().parse().map_err(|_| format!("frames `{s}` is not A-B"))?;
        let last = b.trim().parse().map_err(|_| format!("frames `{s}` is not A-B"))?;
        if first > last {
            return Err(format!("frames `{s}`: {first} is after {last}"));
        }
        Ok(FrameRange { first, last })
    }
}

#[derive(clap::Args, Clone, Debug)]
pub struct RenderArgs {
    /// Frames in the whole orbit.
    #[arg(long, default_value_t = 36)]
    pub turntable: u32,
    /// Frame size, WxH.
    #[arg(long, default_value = "512x512")]
    pub size: Size,
    /// Render only frames A-B of the turntable (inclusive), identical to a full run's.
    #[arg(long)]
    pub frames: Option<FrameRange>,
    /// Equirectangular environment (.hdr or .exr); default: the built-in studio.
    #[arg(long)]
    pub env: Option<PathBuf>,
    /// Adapter to use: a substring of its name, or a backend (vulkan, metal, dx12, gl).
    #[arg(long)]
    pub adapter: Option<String>,
    /// Skip the compiler's optimisation passes: every material gets the uber-shader with
    /// every feature (to compare against them).
    #[arg(long)]
    pub no_optimize: bool,
    /// Light a scene without punctual lights by the environment alone (default: the
    /// built-in directional light).
    #[arg(long)]
    pub no_default_light: bool,
    /// Do not run the optimisation pass NAME (repeatable), to see what it does.
    #[arg(long = "skip-pass", value_name = "NAME")]
    pub skip_passes: Vec<String>,
    /// Also render the AOV NAME (repeatable) into each EXR: `normal` (N.X, N.Y, N.Z: the
    /// world-space shading normal) or `depth` (Z: distance along the view axis).
    #[arg(long = "aov", value_name = "NAME")]
    pub aovs: Vec<AovName>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum AovName {
    Normal,
    Depth,
}

impl RenderArgs {
    /// The AOVs asked for; none: the AOV pass is not run.
    pub fn aovs(&self) -> lacquer_renderer::Aovs {
        lacquer_renderer::Aovs { normal: self.aovs.contains(&AovName::Normal), depth: self.aovs.contains(&AovName::Depth) }
    }
}

impl RenderArgs {
    /// The frame numbers to render, checked against the turntable length.
    pub fn frame_numbers(&self) -> Result<std::ops::RangeInclusive<u32>, CliError> {
        if self.turntable == 0 {
            return Err(CliError::Usage("--turntable must be at least 1".into()));
        }
        let r = self.frames.unwrap_or(FrameRange { first: 0, last: self.turntable - 1 });
        if r.last >= self.turntable {
            return Err(CliError::Usage(format!(
                "--frames {}-{} leaves a turntable of {} frames (0-{})",
                r.first,
                r.last,
                self.turntable,
                self.turntable - 1
            )));
        }
        Ok(r.first..=r.last)
    }
}

/// Reads an asset, or the built-in sample when None.
pub fn load_scene(asset: Option<&Path>, input: &InputArgs) -> Result<Scene, CliError> {
    let opts = input.import_options();
    let scene = match asset {
        Some(path) => lacquer_importer::load(path, &opts)?,
        None => lacquer_importer::load_bytes(BUILTIN_SAMPLE, Path::new("."), BUILTIN_NAME, &opts)?,
    };
    for d in &scene.diagnostics {
        eprintln!("{}: {:?} [{}] {}: {}", scene.source, d.severity, d.code, d.location, d.message);
    }
    Ok(scene)
}

/// The name of frame `n` in an output folder.
pub fn frame_file_name(n: u32) -> String {
    format!("frame_{n:04}.exr")
}

/// A device with its environment lighting precomputed, reused across assets.
pub struct RenderSession {
    renderer: Renderer,
}

impl RenderSession {
    pub fn new(adapter: Option<&str>, env: Option<&Path>) -> Result<Self, CliError> {
        let mut renderer = Renderer::new(adapter).map_err(|e| CliError::Device(e.to_string()))?;
        let source = match env {
            Some(p) => EnvironmentSource::File(p.to_path_buf()),
            None => EnvironmentSource::Studio,
        };
        renderer.set_environment(&source).map_err(|e| match e {
            lacquer_renderer::RenderError::Environment(m) => CliError::Input(m),
            other => CliError::Device(other.to_string()),
        })?;
        Ok(Self { renderer })
    }

    pub fn adapter(&self) -> String {
        self.renderer.adapter_description()
    }

    /// The render passes run since the last call, with their GPU time.
    pub fn pass_times(&self) -> Vec<lacquer_renderer::PassTime> {
        self.renderer.take_pass_times()
    }

    /// Renders the selected frames of `scene`'s turntable into `out`, each written to a
    /// temporary name and renamed; returns the written files in frame order.
    pub fn render_to_dir(
        &mut self,
        scene: &Scene,
        settings: &RenderArgs,
        out: &Path,
        progress: bool,
    ) -> Result<Vec<PathBuf>, CliError> {
        let frames = settings.frame_numbers()?;
        self.renderer.set_default_light(!settings.no_default_light);
        self.renderer.set_aovs(settings.aovs());
        let options = lacquer_compiler::CompileOptions {
            optimize: !settings.no_optimize,
            skip_passes: lacquer_compiler::passes::mask(&settings.skip_passes).map_err(CliError::Usage)?,
            ..self.renderer.compile_options(scene)
        };
        let compiled =
            lacquer_compiler::compile_scene(scene, &options).map_err(|e| CliError::Input(format!("{}: {e}", scene.source)))?;
        let gpu = self.renderer.upload_scene(scene, &compiled).map_err(|e| match e {
            // What the scene asks for that this renderer cannot give: the asset's problem.
            lacquer_renderer::RenderError::Scene(m) => CliError::Input(format!("{}: {m}", scene.source)),
            other => CliError::Device(format!("{}: {other}", scene.source)),
        })?;
        std::fs::create_dir_all(out).map_err(|e| output_error(out, e))?;
        let bar = progress_bar(progress, frames.clone().count() as u64);
        let mut written = Vec::new();
        let size = (settings.size.width, settings.size.height);
        // The renderer pipelines frames: frame n+1 renders while frame n is written.
        let result = self.renderer.render_turntable(&gpu, size, settings.turntable, frames, |n, frame| {
            let path = out.join(frame_file_name(n));
            lacquer_renderer::exr_out::write_exr_atomic(&path, &frame).map_err(|e| output_error(&path, e))?;
            written.push(path);
            bar.inc(1);
            Ok::<(), CliError>(())
        });
        bar.finish_and_clear();
        match result {
            Ok(()) => Ok(written),
            Err(lacquer_renderer::TurntableError::Sink(e)) => Err(e),
            Err(lacquer_renderer::TurntableError::Render(e)) => Err(CliError::Device(format!("{}: {e}", scene.source))),
        }
    }
}

pub fn progress_bar(enabled: bool, len: u64) -> indicatif::ProgressBar {
    if !enabled || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} {msg} [{bar:40}] {pos}/{len} frames, {per_sec}, eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

pub fn run(asset: Option<&Path>, settings: &RenderArgs, out: &Path, input: &InputArgs) -> Result<(), CliError> {
    settings.frame_numbers()?;
    let scene = load_scene(asset, input)?;
    // A USD dome light's equirectangular texture is the environment unless --env is given.
    let dome = scene.environment.as_deref().filter(|p| {
        p.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("hdr") || e.eq_ignore_ascii_case("exr"))
    });
    let mut session = RenderSession::new(settings.adapter.as_deref(), settings.env.as_deref().or(dome))?;
    eprintln!("adapter: {}", session.adapter());
    let files = session.render_to_dir(&scene, settings, out, true)?;
    // Render statistics: the passes the scene needed, each with its GPU time.
    let passes = session.pass_times();
    if passes.is_empty() {
        eprintln!("render passes: not timed (the device has no timestamp queries)");
    }
    for p in &passes {
        eprintln!("render pass {:<18} {:>4} frames, {:8.2} ms per frame (GPU)", p.pass, p.frames, p.mean_ms());
    }
    eprintln!("{}: {} frames written to {}", scene.source, files.len(), out.display());
    Ok(())
}
