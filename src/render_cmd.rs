//! `lacquer render`: asset -> compiled materials -> turntable frames -> EXR files.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use lacquer_renderer::{EnvironmentSource, Renderer};
use lacquer_schema::limits::Limits;
use lacquer_schema::Scene;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::error::{output_error, CliError};
use crate::InputArgs;

/// The built-in sample: the metallic x roughness sphere grid from samples/.
pub const BUILTIN_SAMPLE: &[u8] = include_bytes!("../samples/metal_rough_grid.glb");
pub const BUILTIN_NAME: &str = "built-in sample (samples/metal_rough_grid.glb)";

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Size {
    pub width: u32,
    pub height: u32,
}

impl FromStr for Size {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("size `{s}` is not WxH"))?;
        // The frame limit (`--max-frame-size`) is checked with the other settings.
        let parse = |v: &str| v.trim().parse::<u32>().ok().filter(|&n| n >= 1);
        match (parse(w), parse(h)) {
            (Some(width), Some(height)) => Ok(Size { width, height }),
            _ => Err(format!("size `{s}`: width and height must be whole numbers from 1")),
        }
    }
}

impl TryFrom<String> for Size {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        s.parse()
    }
}

impl From<Size> for String {
    fn from(s: Size) -> String {
        format!("{}x{}", s.width, s.height)
    }
}

/// An inclusive range of frame numbers, `A-B` or `A`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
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

impl TryFrom<String> for FrameRange {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        s.parse()
    }
}

impl From<FrameRange> for String {
    fn from(r: FrameRange) -> String {
        r.to_string()
    }
}

impl std::fmt::Display for FrameRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}-{}", self.first, self.last)
    }
}

impl FrameRange {
    pub fn frames(&self) -> std::ops::RangeInclusive<u32> {
        self.first..=self.last
    }
}

/// How a turntable is rendered: the command line's flags, a manifest entry's settings and
/// a farm plan's jobs are this one type.
#[derive(clap::Args, Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RenderArgs {
    /// Frames in the whole orbit.
    #[arg(long, default_value_t = 36)]
    pub turntable: u32,
    /// Frame size, WxH.
    #[arg(long, default_value = "512x512")]
    #[schemars(with = "String")]
    pub size: Size,
    /// The largest frame --size may ask for, in pixels on a side (default 16384).
    #[arg(long, value_name = "PIXELS")]
    #[serde(default)]
    pub max_frame_size: Option<u32>,
    /// The longest wait, in seconds, for the GPU to finish a frame before the render fails
    /// with exit 4 (a hung device); default 120.
    #[arg(long, value_name = "SECONDS", value_parser = parse_gpu_timeout)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gpu_timeout: Option<f64>,
    /// Render only frames A-B of the turntable (inclusive), identical to a full run's.
    #[arg(long)]
    #[schemars(with = "Option<String>")]
    pub frames: Option<FrameRange>,
    /// Equirectangular environment (.hdr or .exr); default: the built-in studio.
    #[arg(long)]
    pub env: Option<PathBuf>,
    /// Render from the asset's camera NAME (USD or glTF; `first`: its first one) instead of
    /// the orbit: every frame of the turntable is then the same view, from that camera.
    /// `inspect` lists the cameras; a name the asset lacks exits 3 listing them.
    #[arg(long, value_name = "NAME|first")]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<String>,
    /// The orbit's elevation above the bounds' centre in degrees, -90 to 90 (default 15).
    #[arg(long, value_name = "DEG", allow_negative_numbers = true, value_parser = parse_elevation)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elevation: Option<f32>,
    /// The orbit's vertical field of view in degrees, above 0 and below 180 (default 40);
    /// the camera stands back to keep the bounds in frame.
    #[arg(long, value_name = "DEG", value_parser = parse_fov)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fov: Option<f32>,
    /// Render orthographically from the side AXIS of the bounds (+X -X +Y -Y +Z -Z)
    /// instead of the orbit, framed like USD's card draw mode: the bounds' face on that
    /// side fills the frame (+Z up from the X and Y sides, +Y from +Z, -Y from -Z; centred,
    /// its longer side to the frame's edges when --size has other proportions). Every
    /// frame of the turntable is then that view.
    #[arg(long, value_name = "AXIS", allow_hyphen_values = true, value_parser = parse_axis)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ortho: Option<String>,
    /// Exposure in stops: the linear colour is scaled by 2^EV as it is written (not
    /// alpha, not the AOVs, not an R,G,B --background, which is written as given).
    #[arg(long, value_name = "EV", default_value_t = 0.0, allow_negative_numbers = true)]
    pub exposure: f32,
    /// Adapter to use: a substring of its name, or a backend (vulkan, metal, dx12, gl).
    #[arg(long)]
    #[serde(skip)]
    pub adapter: Option<String>,
    /// Skip the compiler's optimisation passes: every material gets the uber-shader with
    /// every feature (to compare against them).
    #[arg(long)]
    pub no_optimize: bool,
    /// Light a scene without punctual lights by the environment alone (default: the
    /// built-in directional light).
    #[arg(long)]
    pub no_default_light: bool,
    /// Draw no shadow maps: the directional and spot lights cast no shadows (a pass per
    /// light fewer, and no lookup in the shaders; a scene of many instances draws them twice).
    #[arg(long)]
    pub no_shadows: bool,
    /// Do not run the optimisation pass NAME (repeatable), to see what it does.
    #[arg(long = "skip-pass", value_name = "NAME")]
    #[serde(rename = "skip_pass")]
    pub skip_passes: Vec<String>,
    /// Also render the AOV NAME (repeatable) into each EXR: `normal` (N.X, N.Y, N.Z: the
    /// world-space shading normal) or `depth` (Z: distance along the view axis).
    #[arg(long = "aov", value_name = "NAME")]
    #[serde(rename = "aov")]
    pub aovs: Vec<AovName>,
    /// What the real-time path draws behind the scene: `backdrop` (the environment
    /// slightly blurred, for presentation), `env` (the environment itself, sharp, as the
    /// reference renderer sees it: for measuring), `transparent` (a holdout: colour
    /// premultiplied, alpha the coverage, so the frame composites over anything as
    /// colour + (1 - alpha) x behind) or `R,G,B` (a solid linear Rec.709 colour, alpha 1).
    /// The environment lights the scene whichever is drawn.
    #[arg(long, value_name = "backdrop|env|transparent|R,G,B", default_value = "backdrop")]
    #[schemars(with = "String")]
    pub background: BackgroundArg,
    /// Render with the CPU reference renderer (path tracing of the layered model)
    /// instead of the real-time path; its EXRs add `variance.R/G/B` (the variance of each
    /// pixel's mean) and `coverage` (the share of camera rays that met the scene).
    #[arg(long)]
    #[serde(skip)]
    pub reference: bool,
    /// Reference: samples per pixel (the most, with --noise); default 64.
    #[arg(long, value_name = "N")]
    #[serde(skip)]
    pub spp: Option<u32>,
    /// Reference: stop once the mean standard error of the pixels' display values
    /// (sRGB, clamped to [0, 1]) is at most X.
    #[arg(long, value_name = "X")]
    #[serde(skip)]
    pub noise: Option<f32>,
    /// Reference: random seed (renders with different seeds are independent).
    #[arg(long, default_value_t = 0)]
    #[serde(skip)]
    pub seed: u64,
    /// Reference: one bounce, lights and environment unoccluded (no light between
    /// objects), what a rasteriser without global illumination can see.
    #[arg(long)]
    #[serde(skip)]
    pub one_bounce: bool,
}

/// `--background`: backdrop, env, transparent or R,G,B.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum BackgroundArg {
    Backdrop,
    Env,
    Transparent,
    /// Linear Rec.709.
    Solid([f32; 3]),
}

impl FromStr for BackgroundArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "backdrop" => Ok(BackgroundArg::Backdrop),
            "env" => Ok(BackgroundArg::Env),
            "transparent" => Ok(BackgroundArg::Transparent),
            rgb => {
                let c: Vec<f32> = rgb.split(',').filter_map(|v| v.trim().parse::<f32>().ok()).collect();
                match c[..] {
                    [r, g, b] if rgb.split(',').count() == 3 && c.iter().all(|v| v.is_finite() && *v >= 0.0) => {
                        Ok(BackgroundArg::Solid([r, g, b]))
                    }
                    _ => Err(format!(
                        "background {s:?} is not backdrop, env, transparent or R,G,B (three linear values from 0)"
                    )),
                }
            }
        }
    }
}

impl TryFrom<String> for BackgroundArg {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        s.parse()
    }
}

impl From<BackgroundArg> for String {
    fn from(b: BackgroundArg) -> String {
        match b {
            BackgroundArg::Backdrop => "backdrop".into(),
            BackgroundArg::Env => "env".into(),
            BackgroundArg::Transparent => "transparent".into(),
            BackgroundArg::Solid([r, g, b]) => format!("{r},{g},{b}"),
        }
    }
}

impl BackgroundArg {
    /// The renderer's background for a frame whose colour is scaled by 2^`exposure` as it
    /// is written: a solid colour is cleared to colour / 2^EV, so the file holds it as given.
    pub fn renderer_background(self, exposure: f32) -> lacquer_renderer::Background {
        use lacquer_renderer::Background;
        match self {
            BackgroundArg::Backdrop => Background::Backdrop,
            BackgroundArg::Env => Background::Environment,
            BackgroundArg::Transparent => Background::Transparent,
            BackgroundArg::Solid(c) => Background::Solid(c.map(|v| v / exposure.exp2())),
        }
    }
}

impl Default for RenderArgs {
    /// The command line's defaults.
    fn default() -> Self {
        RenderArgs {
            turntable: 36,
            size: Size { width: 512, height: 512 },
            max_frame_size: None,
            gpu_timeout: None,
            frames: None,
            env: None,
            camera: None,
            elevation: None,
            fov: None,
            ortho: None,
            exposure: 0.0,
            adapter: None,
            no_optimize: false,
            no_default_light: false,
            no_shadows: false,
            skip_passes: Vec::new(),
            aovs: Vec::new(),
            background: BackgroundArg::Backdrop,
            reference: false,
            spp: None,
            noise: None,
            seed: 0,
            one_bounce: false,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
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
        let max = self.max_frame_size.unwrap_or(lacquer_schema::limits::Limits::DEFAULT.max_frame_size);
        if self.size.width > max || self.size.height > max {
            return Err(CliError::Usage(format!(
                "--size {}x{} is over the frame limit of {max} pixels on a side ({} raises it)",
                self.size.width,
                self.size.height,
                lacquer_schema::limits::MAX_FRAME_SIZE_FLAG
            )));
        }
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

fn parse_degrees(s: &str, what: &str, ok: impl Fn(f32) -> bool, range: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(x) if x.is_finite() && ok(x) => Ok(x),
        _ => Err(format!("{what} {s:?} is not a number of degrees {range}")),
    }
}

pub(crate) fn parse_elevation(s: &str) -> Result<f32, String> {
    parse_degrees(s, "elevation", |x| (-90.0..=90.0).contains(&x), "from -90 to 90")
}

/// Seconds above 0, at most a day (a `Duration` from any finite positive number).
fn parse_gpu_timeout(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x > 0.0 && x <= 86_400.0 => Ok(x),
        _ => Err(format!("`{s}` is not a number of seconds above 0 and at most 86400")),
    }
}

pub(crate) fn parse_fov(s: &str) -> Result<f32, String> {
    parse_degrees(s, "field of view", |x| x > 0.0 && x < 180.0, "above 0 and below 180")
}

pub(crate) fn parse_axis(s: &str) -> Result<String, String> {
    s.parse::<lacquer_schema::camera::Axis>().map(|a| a.name().to_string())
}

impl RenderArgs {
    /// How `scene`'s frames are shot: its camera `--camera` names, or the orbit with
    /// `--elevation` and `--fov`. A camera the scene lacks is the asset's problem (exit 3,
    /// naming those it has); orbit flags with `--camera` are a usage error.
    pub fn shot(&self, scene: &Scene) -> Result<lacquer_schema::camera::Shot, CliError> {
        use lacquer_schema::camera::{Orbit, Shot};
        if let Some(axis) = &self.ortho {
            let others = [
                (self.camera.is_some(), "--camera"),
                (self.elevation.is_some(), "--elevation"),
                (self.fov.is_some(), "--fov"),
            ];
            if let Some(flag) = others.iter().find(|f| f.0) {
                return Err(CliError::Usage(format!("{} and --ortho are two different shots: give one", flag.1)));
            }
            return Ok(Shot::Ortho(axis.parse().map_err(CliError::Usage)?));
        }
        let Some(name) = &self.camera else {
            let default = Orbit::default();
            return Ok(Shot::Orbit(Orbit {
                elevation: self.elevation.map_or(default.elevation, f32::to_radians),
                fov_y: self.fov.map_or(default.fov_y, f32::to_radians),
            }));
        };
        if let Some(flag) = [(self.elevation.is_some(), "--elevation"), (self.fov.is_some(), "--fov")].iter().find(|f| f.0) {
            return Err(CliError::Usage(format!("{} is a setting of the orbit, not of --camera", flag.1)));
        }
        let found = if name == "first" { scene.cameras.first() } else { scene.cameras.iter().find(|c| c.name == *name) };
        match found {
            Some(c) => Ok(Shot::Camera(c.clone())),
            None if scene.cameras.is_empty() => {
                Err(CliError::Input(format!("{}: --camera {name}: the asset has no cameras", scene.source)))
            }
            None => {
                let names: Vec<String> = scene.cameras.iter().map(|c| format!("\"{}\"", c.name)).collect();
                Err(CliError::Input(format!("{}: no camera \"{name}\"; the asset has {}", scene.source, names.join(", "))))
            }
        }
    }
}

/// Reads an asset, or the built-in sample when None.
pub fn load_scene(asset: Option<&Path>, input: &InputArgs) -> Result<Scene, CliError> {
    // A farm plan's value did not pass the flag's parser.
    if let Some(n) = input.max_lights {
        crate::parse_max_lights(&n.to_string()).map_err(|e| CliError::Usage(format!("max_lights: {e}")))?;
    }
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

/// The EXR header attribute that holds what a frame was rendered with (`batch::fingerprint`).
pub const SETTINGS_ATTRIBUTE: &str = "lacquerRender";

/// The EXR header attribute that names the asset a frame was rendered from.
pub const ASSET_ATTRIBUTE: &str = "asset";

/// Scales a frame's colour (not alpha, not the AOVs) by 2^`ev`, once, as it is written.
pub fn apply_exposure(frame: &mut lacquer_renderer::Frame, ev: f32) {
    if ev == 0.0 {
        return;
    }
    let scale = ev.exp2();
    for px in frame.rgba.chunks_exact_mut(4) {
        for c in &mut px[..3] {
            *c = half::f16::from_f32(c.to_f32() * scale);
        }
    }
}

/// A device with its environment lighting precomputed, reused across assets.
pub struct RenderSession {
    renderer: Renderer,
    /// The last environment decoded and what it was decoded from (--env, the asset's own),
    /// kept while assets ask for the same one: decoded once, its lighting computed once.
    decoded: Option<(EnvironmentKey, EnvironmentSource)>,
}

impl RenderSession {
    pub fn new(adapter: Option<&str>, env: &EnvironmentSource) -> Result<Self, CliError> {
        let mut session = Self::open(adapter)?;
        session.set_environment(env)?;
        Ok(session)
    }

    /// The device alone; `set_environment` before rendering.
    pub fn open(adapter: Option<&str>) -> Result<Self, CliError> {
        let renderer = Renderer::new(adapter).map_err(|e| CliError::Device(e.to_string()))?;
        Ok(Self { renderer, decoded: None })
    }

    /// Lights what is rendered next by `source` (`environment_source`); the same
    /// environment again reuses its precomputed lighting.
    /// Lights what is rendered next by the environment a render of `scene` with `settings`
    /// uses (`environment_source`), decoded once while assets ask for the same one.
    pub fn set_environment_for(&mut self, scene: &Scene, settings: &RenderArgs, limits: &Limits) -> Result<(), CliError> {
        let image_limits = (limits.max_image_side, limits.max_image_pixels);
        let key = match &settings.env {
            Some(p) => (Some(p.clone()), None, image_limits),
            None => (None, scene.environment.clone(), image_limits),
        };
        let source = match &self.decoded {
            Some((k, source)) if *k == key => source.clone(),
            _ => environment_source(scene, settings, limits)?,
        };
        self.decoded = Some((key, source.clone()));
        self.set_environment(&source)
    }

    pub fn set_environment(&mut self, source: &EnvironmentSource) -> Result<(), CliError> {
        self.renderer.set_environment(source).map_err(|e| match e {
            lacquer_renderer::RenderError::Environment(m) => CliError::Input(m),
            other => CliError::Device(other.to_string()),
        })
    }

    /// Keeps wgpu's pipeline cache in `dir` (where the backend has one): read now,
    /// written by `save_pipeline_cache`. Returns the cache file.
    pub fn use_pipeline_cache(&mut self, dir: &Path) -> Option<PathBuf> {
        self.renderer.use_pipeline_cache(dir)
    }

    pub fn save_pipeline_cache(&self) -> Result<(), CliError> {
        self.renderer.save_pipeline_cache().map_err(|e| CliError::Output(format!("the pipeline cache: {e}")))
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
        let frames: Vec<u32> = settings.frame_numbers()?.collect();
        self.render_frames(scene, settings, out, &frames, progress, None)
    }

    /// Renders `frames` (ascending, each within the turntable) of `scene` into `out`;
    /// `notes` goes into each EXR's header as `SETTINGS_ATTRIBUTE`.
    pub fn render_frames(
        &mut self,
        scene: &Scene,
        settings: &RenderArgs,
        out: &Path,
        frames: &[u32],
        progress: bool,
        notes: Option<&str>,
    ) -> Result<Vec<PathBuf>, CliError> {
        settings.frame_numbers()?;
        self.renderer.set_default_light(!settings.no_default_light);
        // A farm plan's value did not pass the flag's parser.
        let seconds = settings.gpu_timeout.unwrap_or(lacquer_schema::limits::DEFAULT_GPU_TIMEOUT_SECONDS as f64);
        parse_gpu_timeout(&seconds.to_string()).map_err(|e| CliError::Usage(format!("gpu_timeout: {e}")))?;
        self.renderer.set_gpu_timeout(std::time::Duration::from_secs_f64(seconds));
        self.renderer.set_aovs(settings.aovs());
        self.renderer.set_background(settings.background.renderer_background(settings.exposure));
        let lit = self.renderer.compile_options(scene);
        let options = lacquer_compiler::CompileOptions {
            optimize: !settings.no_optimize,
            skip_passes: lacquer_compiler::passes::mask(&settings.skip_passes).map_err(CliError::Usage)?,
            shadows: lit.shadows && !settings.no_shadows,
            ..lit
        };
        let compiled =
            lacquer_compiler::compile_scene(scene, &options).map_err(|e| CliError::Input(format!("{}: {e}", scene.source)))?;
        let shot = settings.shot(scene)?;
        let mut gpu = self.renderer.upload_scene(scene, &compiled).map_err(|e| match e {
            // What the scene asks for that this renderer cannot give: the asset's problem.
            lacquer_renderer::RenderError::Scene(m) => CliError::Input(format!("{}: {m}", scene.source)),
            other => CliError::Device(format!("{}: {other}", scene.source)),
        })?;
        gpu.set_shot(shot);
        std::fs::create_dir_all(out).map_err(|e| output_error(out, e))?;
        let bar = progress_bar(progress, frames.len() as u64, "frames");
        let mut written = Vec::new();
        let size = (settings.size.width, settings.size.height);
        let mut attributes: Vec<(&str, &str)> = vec![(ASSET_ATTRIBUTE, scene.source.as_str())];
        attributes.extend(notes.map(|n| (SETTINGS_ATTRIBUTE, n)));
        for (first, last) in crate::batch::runs(frames) {
            // The renderer pipelines frames: frame n+1 renders while frame n is written.
            let result = self.renderer.render_turntable(&gpu, size, settings.turntable, first..=last, |n, mut frame| {
                let path = out.join(frame_file_name(n));
                apply_exposure(&mut frame, settings.exposure);
                crate::output::write_atomic_with(&path, |w| lacquer_renderer::exr_out::write_exr(w, &frame, n, &attributes))
                    .map_err(|e| output_error(&path, e))?;
                written.push(path);
                bar.inc(1);
                Ok::<(), CliError>(())
            });
            match result {
                Ok(()) => {}
                Err(lacquer_renderer::TurntableError::Sink(e)) => return Err(e),
                Err(lacquer_renderer::TurntableError::Render(e)) => {
                    return Err(CliError::Device(format!("{}: {e}", scene.source)))
                }
            }
        }
        bar.finish_and_clear();
        Ok(written)
    }
}

pub fn progress_bar(enabled: bool, len: u64, unit: &str) -> indicatif::ProgressBar {
    if !enabled || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "{{spinner}} {{msg}} [{{bar:40}}] {{pos}}/{{len}} {unit}, {{per_sec}}, eta {{eta}}"
        ))
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

/// What an environment is decoded from: --env, else the asset's own; and the image size
/// limits it was decoded under.
type EnvironmentKey = (Option<PathBuf>, Option<lacquer_schema::environment::AssetEnvironment>, (u64, u64));

/// The environment a render of `scene` uses, decoded under `limits` (the image size
/// limits): --env, else the asset's own (a USD dome light: its texture or uniform radiance,
/// scaled as UsdLux says), else the built-in studio.
pub fn environment_source(scene: &Scene, settings: &RenderArgs, limits: &Limits) -> Result<EnvironmentSource, CliError> {
    Ok(match (&settings.env, &scene.environment) {
        (Some(p), _) => EnvironmentSource::Image {
            source: p.to_path_buf(),
            image: std::sync::Arc::new(lacquer_importer::environment::load_environment(p, limits)?),
        },
        (None, Some(asset)) => lacquer_importer::environment::decode_asset_environment(asset, limits)?,
        (None, None) => EnvironmentSource::Studio,
    })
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
pub fn check_renderer_flags(settings: &RenderArgs) -> Result<(), CliError> {
    let (flags, other) = if settings.reference {
        let realtime = [
            (settings.no_optimize, "--no-optimize"),
            (settings.no_shadows, "--no-shadows"),
            (!settings.skip_passes.is_empty(), "--skip-pass"),
            (!settings.aovs.is_empty(), "--aov"),
            (settings.adapter.is_some(), "--adapter"),
            (settings.background != BackgroundArg::Backdrop, "--background"),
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
pub fn render_reference_to_dir(
    scene: &Scene,
    settings: &RenderArgs,
    limits: &Limits,
    out: &Path,
    progress: bool,
) -> Result<Vec<PathBuf>, CliError> {
    let frames = settings.frame_numbers()?;
    let reference = reference_settings(settings)?;
    lacquer_reference::check_scene(scene).map_err(|e| CliError::Input(format!("{}: {e}", scene.source)))?;
    let env = environment_source(scene, settings, limits)?;
    let env = env.equirect();
    let lights = scene.lights_or_default(!settings.no_default_light);
    let bounds = scene.bounds().ok_or_else(|| CliError::Input(format!("{}: the scene has nothing to draw", scene.source)))?;
    let shot = settings.shot(scene)?;
    std::fs::create_dir_all(out).map_err(|e| output_error(out, e))?;
    let (w, h) = (settings.size.width, settings.size.height);
    let count = frames.clone().count() as u64;
    let bar = progress_bar(progress, count * u64::from(reference.spp), "samples");
    let mut written = Vec::new();
    for (i, n) in frames.enumerate() {
        let view = shot.view(bounds, n, settings.turntable, w as f32 / h as f32);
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
    crate::output::write_atomic_with(path, |w| {
        lacquer_renderer::exr_out::write_planes(w, (image.width, image.height), planes, &[])
    })
}

/// `render --reference`: the CPU reference renderer's frames of one asset.
pub fn run_reference(asset: Option<&Path>, settings: &RenderArgs, out: &Path, input: &InputArgs) -> Result<(), CliError> {
    reference_settings(settings)?;
    let scene = load_scene(asset, input)?;
    let files = render_reference_to_dir(&scene, settings, &input.limits(), out, true)?;
    eprintln!("{}: {} reference frames written to {}", scene.source, files.len(), out.display());
    Ok(())
}

/// Prints the render passes `session` ran since the last call, each with its GPU time.
pub fn print_pass_times(session: &RenderSession) {
    let passes = session.pass_times();
    if passes.is_empty() {
        eprintln!("render passes: not timed (the device has no timestamp queries)");
    }
    for p in &passes {
        eprintln!("render pass {:<18} {:>4} frames, {:8.2} ms per frame (GPU)", p.pass, p.frames, p.mean_ms());
    }
}
