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
    /// What the real-time path draws behind the scene: `backdrop` (the environment
    /// slightly blurred, for presentation) or `env` (the environment itself, sharp, as
    /// the reference renderer sees it: for measuring).
    #[arg(long, value_enum, default_value_t = BackgroundName::Backdrop)]
    pub background: BackgroundName,
    /// Render with the CPU reference renderer (path tracing of the layered model)
    /// instead of the real-time path; its EXRs add `variance.R/G/B` (the variance of each
    /// pixel's mean) and `coverage` (the share of camera rays that met the scene).
    #[arg(long)]
    pub reference: bool,
    /// Reference: samples per pixel (the most, with --noise); default 64.
    #[arg(long, value_name = "N")]
    pub spp: Option<u32>,
    /// Reference: stop once the mean standard error of the pixels' display values
    /// (sRGB, clamped to [0, 1]) is at most X.
    #[arg(long, value_name = "X")]
    pub noise: Option<f32>,
    /// Reference: random seed (renders with different seeds are independent).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Reference: one bounce, lights and environment unoccluded (no light between
    /// objects), what a rasteriser without global illumination can see.
    #[arg(long)]
    pub one_bounce: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BackgroundName {
    Backdrop,
    Env,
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
        self.renderer.set_background(match settings.background {
            BackgroundName::Backdrop => lacquer_renderer::Background::Backdrop,
            BackgroundName::Env => lacquer_renderer::Background::Environment,
        });
        let options = lacquer_compiler::CompileOptions {
            optimize: !settings.no_optimize,
            skip_passes: lacquer_compiler::passes::mask(&settings.skip_passes).map_err(CliError::Usage)?,
            ..self.renderer.compile_options(scene)
        };
        let compiled = lacquer_compiler::compile_scene(scene, &options).map_err(|e| CliError::Input(format!("{}: {e}", scene.source)))?;
        let gpu = self
            .renderer
            .upload_scene(scene, &compiled)
            .map_err(|e| match e {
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

/// The environment a render of `scene` uses: --env, else a USD dome light's
/// equirectangular texture, else the built-in studio.
pub fn environment_source(scene: &Scene, env: Option<&Path>) -> EnvironmentSource {
    let dome = scene.environment.as_deref().filter(|p| {
        p.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("hdr") || e.eq_ignore_ascii_case("exr"))
    });
    match env.or(dome) {
        Some(p) => EnvironmentSource::File(p.to_path_buf()),
        None => EnvironmentSource::Studio,
    }
}

/// Samples per pixel of a reference render without --spp.
pub const DEFAULT_SPP: u32 = 64;

/// The reference renderer's settings these arguments ask for.
pub fn reference_settings(settings: &RenderArgs) -> Result<lacquer_reference::Settings, CliError> {
    let s = lacquer_reference::Settings {
        spp: settings.spp.unwrap_or(DEFAULT_SPP),
        noise: settings.noise,
        seed: settings.seed,
        inter_object: !settings.one_bounce,
    };
    s.check().map_err(|e| CliError::Usage(e.to_string()))?;
    Ok(s)
}

/// The flags only one of the two renderers reads, refused on the other.
fn check_renderer_flags(settings: &RenderArgs) -> Result<(), CliError> {
    let (flags, other) = if settings.reference {
        let realtime = [
            (settings.no_optimize, "--no-optimize"),
            (!settings.skip_passes.is_empty(), "--skip-pass"),
            (!settings.aovs.is_empty(), "--aov"),
            (settings.adapter.is_some(), "--adapter"),
            (settings.background != BackgroundName::Backdrop, "--background"),
        ];
        (realtime.to_vec(), "is a setting of the real-time path, not of --reference")
    } else {
        let reference = [
            (settings.spp.is_some(), "--spp"),
            (settings.noise.is_some(), "--noise"),
            (settings.seed != 0, "--seed"),
            (settings.one_bounce, "--one-bounce"),
        ];
        (reference.to_vec(), "is a setting of the reference renderer: add --reference")
    };
    match flags.iter().find(|(set, _)| *set) {
        Some((_, flag)) => Err(CliError::Usage(format!("{flag} {other}"))),
        None => Ok(()),
    }
}

/// Renders the selected frames with the reference renderer into `out`.
pub fn render_reference_to_dir(scene: &Scene, settings: &RenderArgs, out: &Path, progress: bool) -> Result<Vec<PathBuf>, CliError> {
    let frames = settings.frame_numbers()?;
    let reference = reference_settings(settings)?;
    lacquer_reference::check_scene(scene).map_err(|e| CliError::Input(format!("{}: {e}", scene.source)))?;
    let env = environment_source(scene, settings.env.as_deref()).equirect().map_err(CliError::Input)?;
    let lights = scene.lights_or_default(!settings.no_default_light);
    let bounds = scene.bounds().ok_or_else(|| CliError::Input(format!("{}: the scene has nothing to draw", scene.source)))?;
    std::fs::create_dir_all(out).map_err(|e| output_error(out, e))?;
    let (w, h) = (settings.size.width, settings.size.height);
    let count = frames.clone().count() as u64;
    let bar = progress_bar(progress, count * u64::from(reference.spp));
    let mut written = Vec::new();
    for (i, n) in frames.enumerate() {
        let view = lacquer_schema::camera::turntable_view(bounds, n, settings.turntable, w as f32 / h as f32);
        let base = i as u64 * u64::from(reference.spp);
        let image = lacquer_reference::render(scene, &lights, &env, &view, (w, h), &reference, &mut |done, noise| {
            bar.set_position(base + u64::from(done));
            bar.set_message(format!("frame {n}: noise {noise:.4}"));
        })
        .map_err(|e| match e {
            lacquer_reference::ReferenceError::Settings(m) => CliError::Usage(m),
            other => CliError::Input(format!("{}: {other}", scene.source)),
        })?;
        let path = out.join(frame_file_name(n));
        write_reference_exr(&path, &image).map_err(|e| output_error(&path, e))?;
        eprintln!("{}: frame {n}: {} samples per pixel, noise {:.4}", scene.source, image.spp, image.noise);
        written.push(path);
    }
    bar.finish_and_clear();
    Ok(written)
}

/// A reference frame as an EXR: RGBA (alpha 1, as the real-time frames), the variance
/// of each pixel's mean and the coverage, all 32-bit float.
pub fn write_reference_exr(path: &Path, image: &lacquer_reference::Image) -> std::io::Result<()> {
    use lacquer_renderer::exr_out::Plane;
    let channel = |c: usize| Plane::F32(image.rgb.iter().map(|p| p[c]).collect());
    let variance = |c: usize| Plane::F32(image.variance.iter().map(|p| p[c]).collect());
    let planes = vec![
        ("R".to_string(), channel(0)),
        ("G".to_string(), channel(1)),
        ("B".to_string(), channel(2)),
        ("A".to_string(), Plane::F32(vec![1.0; image.rgb.len()])),
        ("variance.R".to_string(), variance(0)),
        ("variance.G".to_string(), variance(1)),
        ("variance.B".to_string(), variance(2)),
        ("coverage".to_string(), Plane::F32(image.coverage.clone())),
    ];
    lacquer_renderer::exr_out::write_planes_atomic(path, (image.width, image.height), planes)
}

pub fn run(asset: Option<&Path>, settings: &RenderArgs, out: &Path, input: &InputArgs) -> Result<(), CliError> {
    settings.frame_numbers()?;
    check_renderer_flags(settings)?;
    if settings.reference {
        reference_settings(settings)?;
        let scene = load_scene(asset, input)?;
        let files = render_reference_to_dir(&scene, settings, out, true)?;
        eprintln!("{}: {} reference frames written to {}", scene.source, files.len(), out.display());
        return Ok(());
    }
    let scene = load_scene(asset, input)?;
    let env_path = match environment_source(&scene, settings.env.as_deref()) {
        EnvironmentSource::File(p) => Some(p),
        _ => None,
    };
    let mut session = RenderSession::new(settings.adapter.as_deref(), env_path.as_deref())?;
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
