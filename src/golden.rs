//! `lacquer golden check | bless`: render the samples of a manifest and compare every
//! frame with its golden using OpenImageIO's real `idiff`.
//!
//! `check` writes, under `--out`: `<sample>/new/frame_NNNN.exr` (the renders),
//! `<sample>/diff/frame_NNNN.exr` (idiff's scaled absolute difference),
//! `<sample>/png/` (golden / new / diff pictures), `report.json`, `junit.xml` and
//! `index.html`, prints one line per frame and the totals, and exits like idiff:
//! 0 every frame passes, 1 a warning and no failure, 2 any failure.
//!
//! idiff's verdict is taken as it is. Note (OpenImageIO 2.4): idiff reports WARNING only
//! when some pixels exceed `-fail` but no more than `-failpercent` of them; pixels over
//! `-warn` alone do not make it warn.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde::{Deserialize, Serialize};

use crate::error::{exit, output_error, CliError};
use crate::render_cmd::{self, frame_file_name, FrameRange, RenderArgs, RenderSession, Size};
use crate::InputArgs;

#[derive(clap::Subcommand, Debug, Clone)]
pub enum GoldenCommand {
    /// Render the samples and compare every frame with its golden (exit 0 pass, 1 warn, 2 fail).
    Check {
        #[arg(long, default_value = "samples/golden.toml")]
        manifest: PathBuf,
        /// Where the renders, difference images and reports go.
        #[arg(long, default_value = "out/golden")]
        out: PathBuf,
        /// Adapter to use: a substring of its name, or a backend (vulkan, metal, dx12, gl).
        #[arg(long)]
        adapter: Option<String>,
        /// Only this sample (repeatable); all when none.
        #[arg(long = "sample", value_name = "NAME")]
        samples: Vec<String>,
    },
    /// Render the samples asked for (all when none) and rewrite their goldens, saying what changed.
    Bless {
        #[arg(long, default_value = "samples/golden.toml")]
        manifest: PathBuf,
        #[arg(long)]
        adapter: Option<String>,
        #[arg(long = "sample", value_name = "NAME")]
        samples: Vec<String>,
    },
}

pub fn run(cmd: GoldenCommand) -> Result<i32, CliError> {
    match cmd {
        GoldenCommand::Check { manifest, out, adapter, samples } => check(&manifest, &out, adapter.as_deref(), &samples),
        GoldenCommand::Bless { manifest, adapter, samples } => bless(&manifest, adapter.as_deref(), &samples),
    }
}

// ---------------------------------------------------------------------------------------
// The manifest.

/// idiff's thresholds for one sample (see `idiff --help`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Thresholds {
    pub fail: f64,
    pub failpercent: f64,
    /// None: infinite (idiff's default).
    pub hardfail: Option<f64>,
    pub warn: f64,
    pub warnpercent: f64,
    /// How much idiff scales the absolute difference image.
    pub scale: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Sample {
    pub name: String,
    /// Resolved against the manifest's folder.
    pub asset: PathBuf,
    pub width: u32,
    pub height: u32,
    pub turntable: u32,
    /// Sorted, distinct, each below `turntable`.
    #[serde(rename = "frame_numbers")]
    pub frames: Vec<u32>,
    pub thresholds: Thresholds,
    /// `<goldens>/<name>`.
    pub golden_dir: PathBuf,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Manifest {
    pub path: PathBuf,
    pub samples: Vec<Sample>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ManifestFile {
    /// Folder of the goldens, relative to the manifest (default "goldens").
    goldens: Option<String>,
    #[serde(default)]
    defaults: SampleFields,
    #[serde(default)]
    sample: Vec<SampleFields>,
}

#[derive(Deserialize, Default, Clone)]
#[serde(deny_unknown_fields)]
struct SampleFields {
    name: Option<String>,
    asset: Option<String>,
    size: Option<String>,
    turntable: Option<u32>,
    frames: Option<FramesSpec>,
    fail: Option<f64>,
    failpercent: Option<f64>,
    hardfail: Option<f64>,
    warn: Option<f64>,
    warnpercent: Option<f64>,
    scale: Option<f64>,
}

#[derive(Deserialize, Clone)]
#[serde(untagged)]
enum FramesSpec {
    One(u32),
    List(Vec<u32>),
    /// "A-B", "A" or "A,B,C-D".
    Text(String),
}

impl FramesSpec {
    fn numbers(&self) -> Result<Vec<u32>, String> {
        match self {
            FramesSpec::One(n) => Ok(vec![*n]),
            FramesSpec::List(v) => Ok(v.clone()),
            FramesSpec::Text(s) => {
                let mut out = Vec::new();
                for part in s.split(',') {
                    let r: FrameRange = part.trim().parse()?;
                    out.extend(r.first..=r.last);
                }
                Ok(out)
            }
        }
    }
}

/// Reads and checks a manifest; every problem names the file.
pub fn load_manifest(path: &Path) -> Result<Manifest, CliError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::Input(format!("{}: cannot read the golden manifest: {e}", path.display())))?;
    parse_manifest(&text, path)
}

/// Parses a manifest's text; `path` names it in errors and anchors its relative paths.
pub fn parse_manifest(text: &str, path: &Path) -> Result<Manifest, CliError> {
    let bad = |msg: String| CliError::Input(format!("{}: {msg}", path.display()));
    let file: ManifestFile = toml::from_str(text).map_err(|e| bad(e.to_string().trim_end().to_string()))?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let goldens = base.join(file.goldens.as_deref().unwrap_or("goldens"));
    if file.sample.is_empty() {
        return Err(bad("no [[sample]] entries".into()));
    }
    let d = &file.defaults;
    let mut samples = Vec::new();
    let mut names = BTreeSet::new();
    for (i, s) in file.sample.iter().enumerate() {
        let label = match &s.name {
            Some(n) => format!("sample {} (`{n}`)", i + 1),
            None => format!("sample {}", i + 1),
        };
        let bad_sample = |msg: String| bad(format!("{label}: {msg}"));
        let name = s.name.clone().ok_or_else(|| bad_sample("missing `name`".into()))?;
        if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
            return Err(bad_sample("`name` must be letters, digits, `_` or `-` (it names a folder)".into()));
        }
        if !names.insert(name.clone()) {
            return Err(bad_sample("the name is used twice".into()));
        }
        let asset = s.asset.clone().ok_or_else(|| bad_sample("missing `asset`".into()))?;
        let size_text = s.size.clone().or_else(|| d.size.clone()).ok_or_else(|| bad_sample("missing `size`".into()))?;
        let size: Size = size_text.parse().map_err(|e: String| bad_sample(e))?;
        let turntable = s.turntable.or(d.turntable).ok_or_else(|| bad_sample("missing `turntable`".into()))?;
        if turntable == 0 {
            return Err(bad_sample("`turntable` must be at least 1".into()));
        }
        let spec = s.frames.clone().or_else(|| d.frames.clone()).ok_or_else(|| bad_sample("missing `frames`".into()))?;
        let frames: BTreeSet<u32> = spec.numbers().map_err(bad_sample)?.into_iter().collect();
        if frames.is_empty() {
            return Err(bad_sample("`frames` is empty".into()));
        }
        if let Some(&n) = frames.iter().find(|&&n| n >= turntable) {
            return Err(bad_sample(format!("frame {n} is beyond a turntable of {turntable} frames (0-{})", turntable - 1)));
        }
        let fail = s.fail.or(d.fail).ok_or_else(|| bad_sample("missing `fail` (idiff's -fail threshold)".into()))?;
        let thresholds = Thresholds {
            fail,
            failpercent: s.failpercent.or(d.failpercent).unwrap_or(0.0),
            hardfail: s.hardfail.or(d.hardfail),
            warn: s.warn.or(d.warn).unwrap_or(fail),
            warnpercent: s.warnpercent.or(d.warnpercent).unwrap_or(0.0),
            scale: s.scale.or(d.scale).unwrap_or(10.0),
        };
        let t = &thresholds;
        for (key, v) in [
            ("fail", Some(t.fail)),
            ("failpercent", Some(t.failpercent)),
            ("hardfail", t.hardfail),
            ("warn", Some(t.warn)),
            ("warnpercent", Some(t.warnpercent)),
            ("scale", Some(t.scale)),
        ] {
            if let Some(v) = v {
                if !v.is_finite() || v < 0.0 {
                    return Err(bad_sample(format!("`{key}` must be a finite number >= 0, not {v}")));
                }
            }
        }
        if t.failpercent > 100.0 || t.warnpercent > 100.0 {
            return Err(bad_sample("percentages must be at most 100".into()));
        }
        samples.push(Sample {
            golden_dir: goldens.join(&name),
            name,
            asset: base.join(asset),
            width: size.width,
            height: size.height,
            turntable,
            frames: frames.into_iter().collect(),
            thresholds,
        });
    }
    Ok(Manifest { path: path.to_path_buf(), samples })
}

/// The samples `wanted` names (all when empty); an unknown name is a usage error.
fn select<'a>(manifest: &'a Manifest, wanted: &[String]) -> Result<Vec<&'a Sample>, CliError> {
    for w in wanted {
        if !manifest.samples.iter().any(|s| &s.name == w) {
            let known: Vec<&str> = manifest.samples.iter().map(|s| s.name.as_str()).collect();
            return Err(CliError::Usage(format!(
                "--sample {w}: {} has no such sample (it has {})",
                manifest.path.display(),
                known.join(", ")
            )));
        }
    }
    Ok(manifest.samples.iter().filter(|s| wanted.is_empty() || wanted.contains(&s.name)).collect())
}

// ---------------------------------------------------------------------------------------
// idiff.

/// What idiff printed about one (sub)image.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Figures {
    pub mean_error: f64,
    pub rms_error: f64,
    /// None: infinite (identical images).
    pub psnr: Option<f64>,
    pub max_error: f64,
    /// Where the largest error is: x, y and channel.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_error_at: Option<(u32, u32, String)>,
    /// `(count, percent, threshold)` for each "N pixels (P%) over T" line (warn first, then fail).
    pub pixels_over: Vec<(u64, f64, f64)>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct IdiffOutput {
    /// One entry per compared subimage (one for a single-part file).
    pub subimages: Vec<Figures>,
    /// The verdict line: PASS, WARNING, FAILURE (or none when idiff stopped early).
    pub verdict: Option<String>,
    /// Lines that were not figures (errors, notes).
    pub other: Vec<String>,
}

impl IdiffOutput {
    /// The worst figures over every subimage.
    pub fn worst(&self) -> Option<Figures> {
        let mut it = self.subimages.iter();
        let mut w = it.next()?.clone();
        for f in it {
            w.mean_error = w.mean_error.max(f.mean_error);
            w.rms_error = w.rms_error.max(f.rms_error);
            w.psnr = match (w.psnr, f.psnr) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            };
            if f.max_error > w.max_error {
                w.max_error = f.max_error;
                w.max_error_at = f.max_error_at.clone();
            }
            for (mine, theirs) in w.pixels_over.iter_mut().zip(&f.pixels_over) {
                if theirs.0 > mine.0 {
                    *mine = *theirs;
                }
            }
        }
        Some(w)
    }
}

fn number(s: &str) -> Option<f64> {
    let s = s.trim().trim_end_matches('%');
    match s {
        "inf" | "+inf" => Some(f64::INFINITY),
        "-inf" => Some(f64::NEG_INFINITY),
        _ => s.parse().ok(),
    }
}

/// Parses idiff's `-v` output (stdout and stderr together).
pub fn parse_idiff_output(text: &str) -> IdiffOutput {
    let mut out = IdiffOutput::default();
    let current = |out: &mut IdiffOutput| -> usize {
        if out.subimages.is_empty() {
            out.subimages.push(Figures::default());
        }
        out.subimages.len() - 1
    };
    for raw in text.lines() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with("Comparing ") {
            continue;
        }
        if line.starts_with("Subimage ") {
            out.subimages.push(Figures::default());
            continue;
        }
        if matches!(line, "PASS" | "WARNING" | "FAILURE") {
            out.verdict = Some(line.to_string());
            continue;
        }
        if let Some((key, value)) = line.split_once('=') {
            let key = key.trim();
            let value = value.trim();
            match key {
                "Mean error" | "RMS error" | "Peak SNR" | "Max error" => {
                    let i = current(&mut out);
                    let f = &mut out.subimages[i];
                    let (num, rest) = value.split_once(' ').unwrap_or((value, ""));
                    let v = number(num).unwrap_or(f64::NAN);
                    match key {
                        "Mean error" => f.mean_error = v,
                        "RMS error" => f.rms_error = v,
                        "Peak SNR" => f.psnr = v.is_finite().then_some(v),
                        _ => {
                            f.max_error = v;
                            // "@ (16, 20, A)  values are ..."
                            if let Some(at) = rest.trim().strip_prefix('@') {
                                if let Some((inside, _)) = at.trim().strip_prefix('(').and_then(|r| r.split_once(')')) {
                                    let parts: Vec<&str> = inside.split(',').map(str::trim).collect();
                                    if parts.len() == 3 {
                                        if let (Ok(x), Ok(y)) = (parts[0].parse(), parts[1].parse()) {
                                            f.max_error_at = Some((x, y, parts[2].to_string()));
                                        }
                                    }
                                }
                            }
                        }
                    }
                    continue;
                }
                _ => {}
            }
        }
        // "64 pixels (1.56%) over 0.002"
        if let Some((count, rest)) = line.split_once(" pixels (") {
            if let (Ok(n), Some((pct, thr))) = (count.trim().parse::<u64>(), rest.split_once(") over ")) {
                if let (Some(p), Some(t)) = (number(pct), number(thr)) {
                    let i = current(&mut out);
                    out.subimages[i].pixels_over.push((n, p, t));
                    continue;
                }
            }
        }
        // "64 x 64, 4 channels" and anything else.
        if !(line.contains(" x ") && line.ends_with("channels")) {
            out.other.push(line.to_string());
        }
    }
    out
}

/// Finds idiff on PATH.
fn find_idiff() -> Result<PathBuf, CliError> {
    let path = std::env::var_os("PATH").unwrap_or_default();
    for dir in std::env::split_paths(&path) {
        let p = dir.join("idiff");
        if p.is_file() {
            return Ok(p);
        }
    }
    Err(CliError::Tool(
        "idiff (OpenImageIO's image comparison tool) is not on PATH: install it with \
         `apt-get install openimageio-tools` (Debian/Ubuntu) or OpenImageIO's tools for your system"
            .into(),
    ))
}

fn idiff_args(t: &Thresholds, golden: &Path, new: &Path, diff: &Path) -> Vec<std::ffi::OsString> {
    let mut a: Vec<std::ffi::OsString> = Vec::new();
    let mut push = |s: &str| a.push(s.into());
    push("-v");
    push("-a");
    push("-fail");
    push(&t.fail.to_string());
    push("-failpercent");
    push(&t.failpercent.to_string());
    if let Some(h) = t.hardfail {
        push("-hardfail");
        push(&h.to_string());
    }
    push("-warn");
    push(&t.warn.to_string());
    push("-warnpercent");
    push(&t.warnpercent.to_string());
    push("-abs");
    push("-scale");
    push(&t.scale.to_string());
    push("-o");
    a.push(diff.into());
    a.push(golden.into());
    a.push(new.into());
    a
}

// ---------------------------------------------------------------------------------------
// Reading EXRs back.

/// Texels with a NaN, an infinity or (in colour channels) a negative value.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct BadTexels {
    pub nan: u64,
    pub infinite: u64,
    pub negative: u64,
    /// Texels with any of the three.
    pub texels: u64,
}

/// Colour channels must be >= 0 and finite; data AOVs (normals, positions, depth,
/// motion) may be negative, and depth may be infinite; nothing may be NaN.
fn is_colour_channel(layer: Option<&str>, channel: &str) -> bool {
    let full = format!("{}.{channel}", layer.unwrap_or("")).to_ascii_lowercase();
    !["normal", "position", "depth", "motion", ".z", ".p."].iter().any(|k| full.contains(k))
}

/// Scans every layer and channel of an EXR.
pub fn scan_exr(path: &Path) -> Result<BadTexels, String> {
    use exr::prelude::*;
    let image = read_all_flat_layers_from_file(path).map_err(|e| e.to_string())?;
    let mut bad = BadTexels::default();
    for layer in &image.layer_data {
        let n = layer.size.area();
        let mut flagged = vec![false; n];
        let lname = layer.attributes.layer_name.as_ref().map(|t| t.to_string());
        for ch in &layer.channel_data.list {
            let colour = is_colour_channel(lname.as_deref(), &ch.name.to_string());
            let mut visit = |i: usize, v: f32| {
                let (is_nan, is_inf, is_neg) = (v.is_nan(), v.is_infinite() && colour, colour && v < 0.0);
                bad.nan += is_nan as u64;
                bad.infinite += is_inf as u64;
                bad.negative += (is_neg && !is_inf) as u64;
                if is_nan || is_inf || is_neg {
                    flagged[i] = true;
                }
            };
            match &ch.sample_data {
                FlatSamples::F16(v) => v.iter().enumerate().for_each(|(i, s)| visit(i, s.to_f32())),
                FlatSamples::F32(v) => v.iter().enumerate().for_each(|(i, &s)| visit(i, s)),
                FlatSamples::U32(_) => {}
            }
        }
        bad.texels += flagged.iter().filter(|&&b| b).count() as u64;
    }
    Ok(bad)
}

/// Whether two EXRs hold the same layers, channels and samples (their bytes may still
/// differ: the exr crate may write blocks in another order).
fn same_pixels(a: &Path, b: &Path) -> bool {
    use exr::prelude::*;
    let (Ok(a), Ok(b)) = (read_all_flat_layers_from_file(a), read_all_flat_layers_from_file(b)) else {
        return false;
    };
    a.layer_data.len() == b.layer_data.len()
        && a.layer_data.iter().zip(&b.layer_data).all(|(la, lb)| {
            la.size == lb.size
                && la.attributes.layer_name == lb.attributes.layer_name
                && la.channel_data.list.len() == lb.channel_data.list.len()
                && la.channel_data.list.iter().zip(&lb.channel_data.list).all(|(ca, cb)| {
                    ca.name == cb.name
                        && match (&ca.sample_data, &cb.sample_data) {
                            (FlatSamples::F16(x), FlatSamples::F16(y)) => x.iter().map(|v| v.to_bits()).eq(y.iter().map(|v| v.to_bits())),
                            (FlatSamples::F32(x), FlatSamples::F32(y)) => x.iter().map(|v| v.to_bits()).eq(y.iter().map(|v| v.to_bits())),
                            (FlatSamples::U32(x), FlatSamples::U32(y)) => x == y,
                            _ => false,
                        }
                })
        })
}

fn srgb_encode(v: f32) -> u8 {
    let v = if v.is_finite() { v.clamp(0.0, 1.0) } else { 0.0 };
    let s = if v <= 0.003_130_8 { 12.92 * v } else { 1.055 * v.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0 + 0.5) as u8
}

/// Converts an EXR's first RGB(A) layer to an sRGB PNG (clamped to [0, 1], `gain` first).
pub fn exr_to_png(exr_path: &Path, png_path: &Path, gain: f32) -> Result<(), String> {
    use exr::prelude::*;
    let image = read_first_rgba_layer_from_file(
        exr_path,
        |res: Vec2<usize>, _: &RgbaChannels| (res.width(), res.height(), vec![[0f32; 3]; res.area()]),
        |px: &mut (usize, usize, Vec<[f32; 3]>), pos: Vec2<usize>, (r, g, b, _a): (f32, f32, f32, f32)| {
            let w = px.0;
            px.2[pos.y() * w + pos.x()] = [r, g, b];
        },
    )
    .map_err(|e| format!("{}: {e}", exr_path.display()))?;
    let (w, h, data) = image.layer_data.channel_data.pixels;
    let img = image::RgbImage::from_fn(w as u32, h as u32, |x, y| {
        let p = data[y as usize * w + x as usize];
        image::Rgb(p.map(|c| srgb_encode(c * gain)))
    });
    if let Some(dir) = png_path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    img.save(png_path).map_err(|e| format!("{}: {e}", png_path.display()))
}

// ---------------------------------------------------------------------------------------
// Check.

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    Pass,
    Warn,
    Fail,
}

impl Status {
    fn word(self) -> &'static str {
        match self {
            Status::Pass => "PASS",
            Status::Warn => "WARN",
            Status::Fail => "FAIL",
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct FrameResult {
    pub frame: u32,
    pub status: Status,
    /// idiff's exit code (None: not run, e.g. no golden).
    pub idiff_exit: Option<i32>,
    /// The worst figures over the file's subimages.
    pub figures: Option<Figures>,
    pub idiff: Option<IdiffOutput>,
    /// Why it failed or warned, for people.
    pub messages: Vec<String>,
    pub bad_texels: Option<BadTexels>,
    pub golden: PathBuf,
    pub new: PathBuf,
    pub diff: Option<PathBuf>,
    /// Relative to the output folder.
    pub png_golden: Option<String>,
    pub png_new: Option<String>,
    pub png_diff: Option<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct SampleResult {
    #[serde(flatten)]
    pub sample: Sample,
    pub frames: Vec<FrameResult>,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct Totals {
    pub frames: usize,
    pub pass: usize,
    pub warn: usize,
    pub fail: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub manifest: PathBuf,
    pub adapter: String,
    pub idiff: String,
    pub status: Status,
    pub exit_code: i32,
    pub totals: Totals,
    pub seconds: f64,
    pub samples: Vec<SampleResult>,
}

fn render_args(sample: &Sample, first: u32, last: u32, adapter: Option<&str>) -> RenderArgs {
    RenderArgs {
        turntable: sample.turntable,
        size: Size { width: sample.width, height: sample.height },
        frames: Some(FrameRange { first, last }),
        env: None,
        adapter: adapter.map(str::to_string),
    }
}

/// Consecutive runs of frame numbers, as inclusive ranges.
fn runs(frames: &[u32]) -> Vec<(u32, u32)> {
    let mut out: Vec<(u32, u32)> = Vec::new();
    for &f in frames {
        match out.last_mut() {
            Some((_, last)) if *last + 1 == f => *last = f,
            _ => out.push((f, f)),
        }
    }
    out
}

/// Renders the sample's frames into `dir` (emptied of old frames first).
fn render_sample(session: &mut RenderSession, sample: &Sample, dir: &Path, adapter: Option<&str>) -> Result<(), CliError> {
    if dir.exists() {
        std::fs::remove_dir_all(dir).map_err(|e| output_error(dir, e))?;
    }
    std::fs::create_dir_all(dir).map_err(|e| output_error(dir, e))?;
    let scene = render_cmd::load_scene(Some(&sample.asset), &InputArgs::default())?;
    for (first, last) in runs(&sample.frames) {
        session.render_to_dir(&scene, &render_args(sample, first, last, adapter), dir, true)?;
    }
    Ok(())
}

fn idiff_version(idiff: &Path) -> String {
    Command::new(idiff)
        .arg("--version")
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| idiff.display().to_string())
}

fn compare_frame(idiff: &Path, sample: &Sample, frame: u32, out: &Path) -> Result<FrameResult, CliError> {
    let name = frame_file_name(frame);
    let stem = name.trim_end_matches(".exr");
    let golden = sample.golden_dir.join(&name);
    let new = out.join(&sample.name).join("new").join(&name);
    let diff_dir = out.join(&sample.name).join("diff");
    let png_dir = out.join(&sample.name).join("png");
    std::fs::create_dir_all(&diff_dir).map_err(|e| output_error(&diff_dir, e))?;
    let mut r = FrameResult {
        frame,
        status: Status::Pass,
        idiff_exit: None,
        figures: None,
        idiff: None,
        messages: Vec::new(),
        bad_texels: None,
        golden: golden.clone(),
        new: new.clone(),
        diff: None,
        png_golden: None,
        png_new: None,
        png_diff: None,
    };
    let rel = |kind: &str| format!("{}/png/{stem}_{kind}.png", sample.name);
    let to_png = |src: &Path, kind: &str, gain: f32, r: &mut FrameResult| -> Option<String> {
        match exr_to_png(src, &png_dir.join(format!("{stem}_{kind}.png")), gain) {
            Ok(()) => Some(rel(kind)),
            Err(e) => {
                r.messages.push(format!("no {kind} picture: {e}"));
                None
            }
        }
    };

    if !new.is_file() {
        r.status = Status::Fail;
        r.messages.push(format!("the renderer wrote no {}", new.display()));
        return Ok(r);
    }
    match scan_exr(&new) {
        Ok(bad) => {
            if bad.texels > 0 {
                r.status = Status::Fail;
                r.messages.push(format!(
                    "{} texels of the new frame hold NaN ({}), infinite ({}) or negative ({}) values",
                    bad.texels, bad.nan, bad.infinite, bad.negative
                ));
            }
            r.bad_texels = Some(bad);
        }
        Err(e) => {
            r.status = Status::Fail;
            r.messages.push(format!("cannot read the new frame back: {e}"));
        }
    }
    r.png_new = to_png(&new, "new", 1.0, &mut r);

    if !golden.is_file() {
        r.status = Status::Fail;
        r.messages.push(format!(
            "no golden {}: run `lacquer golden bless --sample {}` to create it (and review it)",
            golden.display(),
            sample.name
        ));
        return Ok(r);
    }
    r.png_golden = to_png(&golden, "golden", 1.0, &mut r);

    let diff = diff_dir.join(&name);
    let _ = std::fs::remove_file(&diff);
    let output = Command::new(idiff)
        .args(idiff_args(&sample.thresholds, &golden, &new, &diff))
        .output()
        .map_err(|e| CliError::Tool(format!("running {}: {e}", idiff.display())))?;
    let mut text = String::from_utf8_lossy(&output.stdout).into_owned();
    text.push_str(&String::from_utf8_lossy(&output.stderr));
    let parsed = parse_idiff_output(&text);
    let code = output.status.code();
    r.idiff_exit = code;
    r.figures = parsed.worst();
    let verdict = match code {
        Some(0) => Status::Pass,
        Some(1) => {
            r.messages.push("idiff: WARNING (differences within the allowed share)".into());
            Status::Warn
        }
        Some(2) => {
            r.messages.push("idiff: FAILURE (differences beyond the thresholds)".into());
            Status::Fail
        }
        Some(3) => {
            r.messages.push("idiff: the images differ in size or channels".into());
            Status::Fail
        }
        Some(4) => {
            r.messages.push(format!("idiff: file error: {}", parsed.other.join(" ")));
            Status::Fail
        }
        other => {
            r.messages.push(format!("idiff ended with {other:?}: {}", text.trim()));
            Status::Fail
        }
    };
    r.status = r.status.max(verdict);
    r.idiff = Some(parsed);
    if diff.is_file() {
        r.png_diff = to_png(&diff, "diff", 1.0, &mut r);
        r.diff = Some(diff);
    }
    Ok(r)
}

fn figures_text(f: &Figures) -> String {
    let psnr = f.psnr.map_or("inf".to_string(), |p| format!("{p:.2}"));
    let at = f.max_error_at.as_ref().map_or(String::new(), |(x, y, c)| format!(" @ ({x}, {y}, {c})"));
    let over: Vec<String> =
        f.pixels_over.iter().map(|(n, p, t)| format!("{n} px ({p}%) over {t}")).collect();
    format!(
        "mean {:.3e}, rms {:.3e}, psnr {psnr} dB, max {:.3e}{at}; {}",
        f.mean_error,
        f.rms_error,
        f.max_error,
        over.join(", ")
    )
}

fn thresholds_text(t: &Thresholds) -> String {
    format!(
        "fail {} ({}%), hardfail {}, warn {} ({}%)",
        t.fail,
        t.failpercent,
        t.hardfail.map_or("inf".to_string(), |h| h.to_string()),
        t.warn,
        t.warnpercent
    )
}

fn frame_line(s: &Sample, f: &FrameResult) -> String {
    let mut line = format!("{} {} frame {}", f.status.word(), s.name, f.frame);
    if let Some(fig) = &f.figures {
        let _ = write!(line, ": {}", figures_text(fig));
    }
    for m in &f.messages {
        let _ = write!(line, "\n    {m}");
    }
    line
}

pub fn check(manifest_path: &Path, out: &Path, adapter: Option<&str>, wanted: &[String]) -> Result<i32, CliError> {
    let started = std::time::Instant::now();
    let idiff = find_idiff()?;
    let manifest = load_manifest(manifest_path)?;
    let samples = select(&manifest, wanted)?;
    std::fs::create_dir_all(out).map_err(|e| output_error(out, e))?;
    let mut session = RenderSession::new(adapter, None)?;
    let adapter_name = session.adapter();
    eprintln!("adapter: {adapter_name}");
    let mut results = Vec::new();
    for sample in samples {
        render_sample(&mut session, sample, &out.join(&sample.name).join("new"), adapter)?;
        let mut frames = Vec::new();
        for &f in &sample.frames {
            let r = compare_frame(&idiff, sample, f, out)?;
            println!("{}", frame_line(sample, &r));
            frames.push(r);
        }
        results.push(SampleResult { sample: sample.clone(), frames });
    }
    let mut totals = Totals::default();
    for f in results.iter().flat_map(|s| &s.frames) {
        totals.frames += 1;
        match f.status {
            Status::Pass => totals.pass += 1,
            Status::Warn => totals.warn += 1,
            Status::Fail => totals.fail += 1,
        }
    }
    let status = results.iter().flat_map(|s| &s.frames).map(|f| f.status).max().unwrap_or(Status::Pass);
    let exit_code = match status {
        Status::Pass => exit::OK,
        Status::Warn => exit::GOLDEN_WARNING,
        Status::Fail => exit::GOLDEN_FAILURE,
    };
    let report = Report {
        manifest: manifest.path.clone(),
        adapter: adapter_name,
        idiff: idiff_version(&idiff),
        status,
        exit_code,
        totals,
        seconds: started.elapsed().as_secs_f64(),
        samples: results,
    };
    write_file(&out.join("report.json"), &(serde_json::to_string_pretty(&report).expect("plain data") + "\n"))?;
    write_file(&out.join("junit.xml"), &junit(&report))?;
    write_file(&out.join("index.html"), &html(&report))?;
    let t = &report.totals;
    println!(
        "golden: {} frames: {} passed, {} warned, {} failed -> {}; report: {}",
        t.frames,
        t.pass,
        t.warn,
        t.fail,
        status.word(),
        out.join("index.html").display()
    );
    Ok(exit_code)
}

fn write_file(path: &Path, text: &str) -> Result<(), CliError> {
    crate::error::write_atomic(path, text.as_bytes())
}

fn xml_escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c if (c as u32) < 0x20 && !matches!(c, '\n' | '\t' | '\r') => {}
            c => o.push(c),
        }
    }
    o
}

fn frame_details(s: &Sample, f: &FrameResult) -> String {
    let mut d = String::new();
    if let Some(fig) = &f.figures {
        let _ = writeln!(d, "{}", figures_text(fig));
    }
    let _ = writeln!(d, "thresholds: {}", thresholds_text(&s.thresholds));
    for m in &f.messages {
        let _ = writeln!(d, "{m}");
    }
    let _ = writeln!(d, "golden: {}\nnew: {}", f.golden.display(), f.new.display());
    if let Some(p) = &f.diff {
        let _ = writeln!(d, "diff: {}", p.display());
    }
    d
}

fn junit(r: &Report) -> String {
    let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        x,
        "<testsuite name=\"lacquer golden\" tests=\"{}\" failures=\"{}\" errors=\"0\" skipped=\"0\" time=\"{:.3}\">",
        r.totals.frames, r.totals.fail, r.seconds
    );
    let _ = writeln!(
        x,
        "  <properties>\n    <property name=\"adapter\" value=\"{}\"/>\n    <property name=\"idiff\" value=\"{}\"/>\n  </properties>",
        xml_escape(&r.adapter),
        xml_escape(&r.idiff)
    );
    for s in &r.samples {
        for f in &s.frames {
            let _ = write!(
                x,
                "  <testcase classname=\"golden.{}\" name=\"{}\" time=\"0\">",
                xml_escape(&s.sample.name),
                xml_escape(&frame_file_name(f.frame))
            );
            let details = xml_escape(&frame_details(&s.sample, f));
            match f.status {
                Status::Pass => {}
                Status::Warn => {
                    let _ = write!(x, "\n    <system-out>WARNING\n{details}</system-out>\n  ");
                }
                Status::Fail => {
                    let msg = f.messages.first().cloned().unwrap_or_else(|| "failed".into());
                    let _ = write!(
                        x,
                        "\n    <failure message=\"{}\" type=\"golden\">{details}</failure>\n  ",
                        xml_escape(&msg)
                    );
                }
            }
            x.push_str("</testcase>\n");
        }
    }
    x.push_str("</testsuite>\n");
    x
}

fn html(r: &Report) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>lacquer golden: {}</title>\n<style>\n\
         body {{ font-family: sans-serif; margin: 1em; }} table {{ border-collapse: collapse; }}\n\
         td, th {{ border: 1px solid #ccc; padding: 4px; vertical-align: top; }}\n\
         img {{ image-rendering: pixelated; width: 256px; }} .pass {{ background: #e6f4e6; }}\n\
         .warn {{ background: #fff4d6; }} .fail {{ background: #fbe0e0; }} pre {{ white-space: pre-wrap; margin: 0; }}\n\
         </style></head><body>\n<h1>Golden-image check: {}</h1>\n<p>{} frames: {} passed, {} warned, {} failed. \
         Adapter: {}. {}. Manifest: {}.</p>\n<table>\n<tr><th>sample / frame</th><th>golden</th><th>new</th>\
         <th>difference (|golden - new| &times; scale)</th><th>figures and thresholds</th></tr>\n",
        r.status.word(),
        r.status.word(),
        r.totals.frames,
        r.totals.pass,
        r.totals.warn,
        r.totals.fail,
        xml_escape(&r.adapter),
        xml_escape(&r.idiff),
        xml_escape(&r.manifest.display().to_string())
    );
    let img = |p: &Option<String>| match p {
        Some(p) => format!("<img src=\"{}\" alt=\"{}\">", xml_escape(p), xml_escape(p)),
        None => "&mdash;".to_string(),
    };
    for s in &r.samples {
        for f in &s.frames {
            let class = format!("{:?}", f.status).to_lowercase();
            let _ = writeln!(
                h,
                "<tr class=\"{class}\"><td><b>{}</b><br>{}<br>{}</td><td>{}</td><td>{}</td><td>{}<br>scale {}</td><td><pre>{}</pre></td></tr>",
                xml_escape(&s.sample.name),
                frame_file_name(f.frame),
                f.status.word(),
                img(&f.png_golden),
                img(&f.png_new),
                img(&f.png_diff),
                s.sample.thresholds.scale,
                xml_escape(&frame_details(&s.sample, f))
            );
        }
    }
    h.push_str("</table>\n</body></html>\n");
    h
}

// ---------------------------------------------------------------------------------------
// Bless.

pub fn bless(manifest_path: &Path, adapter: Option<&str>, wanted: &[String]) -> Result<i32, CliError> {
    let manifest = load_manifest(manifest_path)?;
    let samples = select(&manifest, wanted)?;
    let mut session = RenderSession::new(adapter, None)?;
    eprintln!("adapter: {}", session.adapter());
    let (mut changed, mut created, mut same) = (0, 0, 0);
    for sample in samples {
        let dir = &sample.golden_dir;
        std::fs::create_dir_all(dir).map_err(|e| output_error(dir, e))?;
        // Rendered beside the goldens so that each file is renamed into place.
        let staging = dir.join(".bless-new");
        render_sample(&mut session, sample, &staging, adapter)?;
        for &f in &sample.frames {
            let name = frame_file_name(f);
            let new = staging.join(&name);
            let golden = dir.join(&name);
            let new_bytes = std::fs::read(&new).map_err(|e| output_error(&new, e))?;
            let what = match std::fs::read(&golden) {
                Ok(old) if old == new_bytes || same_pixels(&golden, &new) => {
                    same += 1;
                    "unchanged"
                }
                Ok(_) => {
                    changed += 1;
                    "CHANGED"
                }
                Err(_) => {
                    created += 1;
                    "new"
                }
            };
            if what != "unchanged" {
                std::fs::rename(&new, &golden).map_err(|e| output_error(&golden, e))?;
            }
            println!("{what:>9} {}", golden.display());
        }
        std::fs::remove_dir_all(&staging).map_err(|e| output_error(&staging, e))?;
        // Frames the manifest no longer asks for are left alone, but named.
        if let Ok(entries) = std::fs::read_dir(dir) {
            let mut stale: Vec<String> = entries
                .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
                .filter(|n| n.ends_with(".exr") && !sample.frames.iter().any(|&f| &frame_file_name(f) == n))
                .collect();
            stale.sort();
            for n in stale {
                println!("    stale {} (not in the manifest; delete it if it is no longer wanted)", dir.join(n).display());
            }
        }
    }
    println!("bless: {changed} changed, {created} new, {same} unchanged");
    Ok(exit::OK)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Captured from OpenImageIO 2.4.7's idiff (`idiff -v -a -fail 0.004 -failpercent 0.1
    /// -hardfail 0.5 -warn 0.002 -warnpercent 0.05 -abs -scale 10 -o d.exr a.exr b.exr`).
    const FAILURE: &str = "Comparing \"a.exr\" and \"b.exr\"
64 x 64, 4 channels
  Mean error = 0.00488269
  RMS error = 0.0511567
  Peak SNR = 25.822
  Max error  = 1 @ (16, 20, A)  values are 0.099975586, 0.099975586, 0.099975586, 0 vs 0.89990234, 0.19995117, 0.19995117, 1
  64 pixels (1.56%) over 0.002
  64 pixels (1.56%) over 0.004
FAILURE
";

    const IDENTICAL: &str = "Comparing \"a.exr\" and \"a.exr\"
64 x 64, 4 channels
  Mean error = 0
  RMS error = 0
  Peak SNR = inf
  Max error  = 0
  0 pixels (0%) over 0.002
  0 pixels (0%) over 0.004
PASS
";

    /// Two subimages (`-a` on multi-part files).
    const SUBIMAGES: &str = "Comparing \"multi2.exr\" and \"multi.exr\"
Subimage 0 : 64 x 64, 4 channels
  Mean error = 0
  RMS error = 0
  Peak SNR = inf
  Max error  = 0
  0 pixels (0%) over 0.002
  0 pixels (0%) over 0.004
Subimage 1 : 64 x 64, 4 channels
  Mean error = 0.0029614
  RMS error = 0.00296157
  Peak SNR = 50.595
  Max error  = 0.00300026 @ (0, 0, A)  values are 0.099975586, 0.099975586, 0.099975586, 0 vs 0.10296631, 0.10296631, 0.10296631, 0.0030002594
  4096 pixels (100%) over 0.002
  0 pixels (0%) over 0.004
PASS
";

    const FILE_ERROR: &str = "Comparing \"a.exr\" and \"missing.exr\"
idiff ERROR: Could not read missing.exr:
\tInvalid image file \"missing.exr\": Could not open file \"missing.exr\"
";

    #[test]
    fn parses_a_failure() {
        let o = parse_idiff_output(FAILURE);
        assert_eq!(o.verdict.as_deref(), Some("FAILURE"));
        assert_eq!(o.subimages.len(), 1);
        let f = &o.subimages[0];
        assert_eq!(f.mean_error, 0.00488269);
        assert_eq!(f.rms_error, 0.0511567);
        assert_eq!(f.psnr, Some(25.822));
        assert_eq!(f.max_error, 1.0);
        assert_eq!(f.max_error_at, Some((16, 20, "A".to_string())));
        assert_eq!(f.pixels_over, vec![(64, 1.56, 0.002), (64, 1.56, 0.004)]);
        assert!(o.other.is_empty(), "{:?}", o.other);
    }

    #[test]
    fn parses_identical_images_with_infinite_psnr() {
        let o = parse_idiff_output(IDENTICAL);
        assert_eq!(o.verdict.as_deref(), Some("PASS"));
        let f = o.worst().unwrap();
        assert_eq!((f.mean_error, f.rms_error, f.max_error, f.psnr), (0.0, 0.0, 0.0, None));
        assert_eq!(f.max_error_at, None);
        assert_eq!(f.pixels_over, vec![(0, 0.0, 0.002), (0, 0.0, 0.004)]);
    }

    #[test]
    fn worst_of_subimages() {
        let o = parse_idiff_output(SUBIMAGES);
        assert_eq!(o.subimages.len(), 2);
        let w = o.worst().unwrap();
        assert_eq!(w.max_error, 0.00300026);
        assert_eq!(w.psnr, Some(50.595));
        assert_eq!(w.max_error_at, Some((0, 0, "A".to_string())));
        assert_eq!(w.pixels_over[0], (4096, 100.0, 0.002));
    }

    #[test]
    fn file_errors_keep_the_message() {
        let o = parse_idiff_output(FILE_ERROR);
        assert_eq!(o.verdict, None);
        assert!(o.subimages.is_empty());
        assert!(o.other[0].contains("Could not read missing.exr"), "{:?}", o.other);
    }

    const MANIFEST: &str = r#"
goldens = "goldens"
[defaults]
size = "128x128"
turntable = 8
frames = "0-1"
fail = 0.02
failpercent = 0.5
hardfail = 0.5
warn = 0.01
warnpercent = 1.0

[[sample]]
name = "grid"
asset = "metal_rough_grid.glb"

[[sample]]
name = "coat"
asset = "clearcoat_sweep.glb"
size = "64x32"
frames = [4, 0, 4]
fail = 0.05
"#;

    #[test]
    fn manifest_with_defaults_and_overrides() {
        let m = parse_manifest(MANIFEST, Path::new("samples/golden.toml")).unwrap();
        assert_eq!(m.samples.len(), 2);
        let g = &m.samples[0];
        assert_eq!(g.asset, Path::new("samples/metal_rough_grid.glb"));
        assert_eq!(g.golden_dir, Path::new("samples/goldens/grid"));
        assert_eq!((g.width, g.height, g.turntable), (128, 128, 8));
        assert_eq!(g.frames, vec![0, 1]);
        assert_eq!(
            g.thresholds,
            Thresholds { fail: 0.02, failpercent: 0.5, hardfail: Some(0.5), warn: 0.01, warnpercent: 1.0, scale: 10.0 }
        );
        let c = &m.samples[1];
        assert_eq!((c.width, c.height), (64, 32));
        assert_eq!(c.frames, vec![0, 4]);
        assert_eq!(c.thresholds.fail, 0.05);
        assert_eq!(c.thresholds.warn, 0.01);
        assert_eq!(runs(&[0, 1, 2, 5, 7, 8]), vec![(0, 2), (5, 5), (7, 8)]);
    }

    fn error_of(text: &str) -> String {
        parse_manifest(text, Path::new("dir/golden.toml")).unwrap_err().to_string()
    }

    #[test]
    fn manifest_errors_name_the_file_and_the_problem() {
        let base = "[[sample]]\nname = \"a\"\nasset = \"a.glb\"\nsize = \"8x8\"\nturntable = 4\nfail = 0.1\n";
        let e = error_of(&format!("{base}frames = \"2-5\"\n"));
        assert!(e.starts_with("dir/golden.toml: sample 1 (`a`)") && e.contains("frame 4 is beyond"), "{e}");
        let e = error_of(base);
        assert!(e.contains("missing `frames`"), "{e}");
        let e = error_of(&format!("{base}frames = 0\nfailpercent = -1.0\n"));
        assert!(e.contains("`failpercent` must be"), "{e}");
        let e = error_of(&format!("{base}frames = 0\ncolour = 3\n"));
        assert!(e.starts_with("dir/golden.toml: ") && e.contains("colour"), "{e}");
        let e = error_of(&format!("{base}frames = 0\n{base}frames = 1\n"));
        assert!(e.contains("sample 2 (`a`): the name is used twice"), "{e}");
        let e = error_of("goldens = \"g\"\n");
        assert!(e.contains("no [[sample]]"), "{e}");
        let e = error_of(&base.replace("\"8x8\"", "\"8y8\"").replace("name = \"a\"", "name = \"a/b\""));
        assert!(e.contains("`name` must be"), "{e}");
        let e = error_of("[[sample]\n");
        assert!(e.starts_with("dir/golden.toml: "), "{e}");
    }

    #[test]
    fn idiff_arguments_follow_the_thresholds() {
        let t = Thresholds { fail: 0.02, failpercent: 0.5, hardfail: None, warn: 0.01, warnpercent: 1.0, scale: 10.0 };
        let a: Vec<String> = idiff_args(&t, Path::new("g.exr"), Path::new("n.exr"), Path::new("d.exr"))
            .into_iter()
            .map(|s| s.into_string().unwrap())
            .collect();
        assert_eq!(
            a.join(" "),
            "-v -a -fail 0.02 -failpercent 0.5 -warn 0.01 -warnpercent 1 -abs -scale 10 -o d.exr g.exr n.exr"
        );
    }

    #[test]
    fn srgb_encoding_clamps() {
        assert_eq!(srgb_encode(-1.0), 0);
        assert_eq!(srgb_encode(f32::NAN), 0);
        assert_eq!(srgb_encode(1.0), 255);
        assert_eq!(srgb_encode(7.0), 255);
        assert_eq!(srgb_encode(0.5), 188);
    }

    #[test]
    fn scan_counts_bad_texels_and_spares_data_channels() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.exr");
        exr::prelude::write_rgba_file(&p, 4, 2, |x, y| match (x, y) {
            (0, 0) => (f32::NAN, 0.0, 0.0, 1.0),
            (1, 0) => (f32::INFINITY, 0.0, -1.0, 1.0),
            (2, 1) => (0.5, -0.25, 0.5, 1.0),
            _ => (0.5, 0.5, 0.5, 1.0),
        })
        .unwrap();
        let bad = scan_exr(&p).unwrap();
        assert_eq!(bad, BadTexels { nan: 1, infinite: 1, negative: 2, texels: 3 });
        assert!(!is_colour_channel(Some("normal"), "R"));
        assert!(!is_colour_channel(None, "depth.Z"));
        assert!(is_colour_channel(None, "G"));
        assert!(is_colour_channel(Some("albedo"), "B"));
        let png = dir.path().join("x/bad.png");
        exr_to_png(&p, &png, 1.0).unwrap();
        let img = image::open(&png).unwrap().to_rgb8();
        assert_eq!(img.get_pixel(3, 1).0, [188, 188, 188]);
        assert_eq!(img.get_pixel(0, 0).0, [0, 0, 0]);
    }
}
