//! `lacquer bench --accuracy`: run time against error. Each sample is rendered by the
//! reference renderer (converged, cached on disk by a hash of the scene and the
//! settings) and by the real-time path under every quality setting it has; per sample and
//! setting: GPU and whole-frame time, and FLIP, relMSE, PSNR and the largest error (with
//! where) against the reference, over the asset's pixels and the whole frame. The error
//! is split into what the local shading gets wrong (against a reference with one bounce
//! and nothing occluded) and what light between objects adds. A table, JSON and an SVG
//! plot of error against time with the Pareto front.

use std::path::{Path, PathBuf};
use std::time::Instant;

use lacquer_renderer::{Background, EnvironmentSource, IblSettings, Renderer};
use lacquer_schema::{Scene, TransmissionPath};
use serde::Serialize;

use crate::error::{output_error, CliError};
use crate::image_metrics::{compare, Comparison, Linear};
use crate::render_cmd::Size;

/// One quality setting of the real-time path.
#[derive(Clone, Debug)]
pub struct Setting {
    pub name: String,
    optimize: bool,
    skip_pass: Option<&'static str>,
    samples: u32,
    ibl: IblSettings,
    thin_film_lut: (u32, u32),
    transmission: Option<TransmissionPath>,
    /// The directional light's shadow map (where the scene has one).
    shadows: bool,
    /// Its side (None: the renderer's, twice the frame's).
    shadow_map: Option<u32>,
}

impl Setting {
    fn default_quality() -> Self {
        Setting {
            name: "default".into(),
            optimize: true,
            skip_pass: None,
            samples: lacquer_renderer::MSAA_SAMPLES,
            ibl: IblSettings::default(),
            thin_film_lut: (lacquer_compiler::thin_film::DEFAULT_LUT_WIDTH, lacquer_compiler::thin_film::DEFAULT_LUT_HEIGHT),
            transmission: None,
            shadows: true,
            shadow_map: None,
        }
    }

    fn named(name: impl Into<String>, f: impl FnOnce(&mut Setting)) -> Self {
        let mut s = Setting::default_quality();
        s.name = name.into();
        f(&mut s);
        s
    }
}

/// The passes that approximate (skipping one changes the picture); the others are exact.
pub const APPROXIMATING_PASSES: &[&str] = &[
    "fold-constant-textures",
    "transmission-one-no-diffuse",
    "thin-layer-no-refraction",
    "rough-bottom-no-specular",
    "no-scattering-no-blur",
    "black-albedo-no-diffuse",
];

/// Every setting the real-time path can vary, for a scene: those that change nothing
/// on it (a pass that applies to none of its materials, a transmission path without a
/// transmissive material) are left out.
pub fn settings_for(scene: &Scene, applied_passes: &[&'static str]) -> Vec<Setting> {
    let mut out = vec![
        Setting::default_quality(),
        Setting::named("uber-shader", |s| s.optimize = false),
        Setting::named("msaa-1", |s| s.samples = 1),
        Setting::named("prefilter-mips-4", |s| s.ibl.prefilter_mips = 4),
        Setting::named("prefilter-mips-9", |s| s.ibl.prefilter_mips = 9),
        Setting::named("prefilter-samples-16", |s| s.ibl.prefilter_samples = 16),
        Setting::named("prefilter-samples-384", |s| s.ibl.prefilter_samples = 384),
        Setting::named("dfg-lut-16", |s| s.ibl.dfg_size = 16),
        Setting::named("dfg-lut-256", |s| s.ibl.dfg_size = 256),
    ];
    for p in APPROXIMATING_PASSES.iter().filter(|p| applied_passes.contains(p)) {
        out.push(Setting::named(format!("skip:{p}"), |s| s.skip_pass = Some(p)));
    }
    let casts = scene
        .lights_or_default(true)
        .iter()
        .any(|l| matches!(l.kind, lacquer_schema::LightKind::Directional | lacquer_schema::LightKind::Spot { .. }));
    if casts {
        out.push(Setting::named("no-shadows", |s| s.shadows = false));
        out.push(Setting::named("shadow-map-2048", |s| s.shadow_map = Some(2048)));
    }
    let film = scene
        .materials
        .iter()
        .any(|m| m.layers.iter().any(|l| l.thin_film.as_ref().is_some_and(|f| f.intensity.factor() > 0.0)));
    if film {
        out.push(Setting::named("thin-film-lut-64x8", |s| s.thin_film_lut = (64, 8)));
        out.push(Setting::named("thin-film-lut-2048x256", |s| s.thin_film_lut = (2048, 256)));
    }
    let glass = scene.materials.iter().any(|m| m.substrate().is_some_and(|s| s.medium.transmittance.factor() > 0.0));
    if glass {
        for (name, path) in [
            ("transmission-blend", TransmissionPath::Blend),
            ("transmission-dual-source", TransmissionPath::DualSource),
            ("transmission-refraction", TransmissionPath::Refraction),
        ] {
            out.push(Setting::named(name, |s| s.transmission = Some(path)));
        }
    }
    out
}

/// Every name `--setting` takes.
pub fn setting_names() -> Vec<String> {
    let mut names: Vec<String> = settings_for(&Scene::default(), APPROXIMATING_PASSES).into_iter().map(|s| s.name).collect();
    names.extend(
        [
            "thin-film-lut-64x8",
            "thin-film-lut-2048x256",
            "transmission-blend",
            "transmission-dual-source",
            "transmission-refraction",
        ]
        .map(String::from),
    );
    names
}

#[derive(Serialize, Clone, Debug)]
pub struct Row {
    pub sample: String,
    pub setting: String,
    /// GPU time of the frame's render passes (timestamps; 0 where the device has none).
    pub gpu_ms: f64,
    /// Whole frame: submission to read-back, median of the timed frames.
    pub frame_ms: f64,
    /// Over the asset's pixels.
    pub flip_mean: f64,
    pub rel_mse: f64,
    pub psnr: f64,
    pub flip_max: f32,
    pub flip_max_at: (u32, u32),
    /// Over the whole frame.
    pub flip_mean_frame: f64,
    pub rel_mse_frame: f64,
    pub psnr_frame: f64,
}

#[derive(Serialize, Clone, Debug)]
pub struct Split {
    pub sample: String,
    /// Default quality without its own terms of light between objects (shadows) against
    /// the one-bounce reference: what the local shading gets wrong.
    pub local_flip: f64,
    /// The one-bounce reference against the full one: the light between objects.
    pub inter_object_flip: f64,
    /// Default quality against the full reference.
    pub total_flip: f64,
    /// The full reference against one rendered with another seed: its own noise, the
    /// floor under which no error above can be read.
    pub reference_noise_flip: f64,
}

#[derive(Serialize)]
pub struct Report {
    pub adapter: String,
    pub size: String,
    pub reference_spp: u32,
    pub rows: Vec<Row>,
    pub split: Vec<Split>,
    /// Assets the reference refused, with why.
    pub refused: Vec<(String, String)>,
}

/// FNV-1a, stable across builds: the reference cache's key.
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf29ce484222325)
    }
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 = (self.0 ^ x as u64).wrapping_mul(0x100000001b3);
        }
    }
    fn floats(&mut self, v: impl IntoIterator<Item = f32>) {
        for f in v {
            self.bytes(&f.to_bits().to_le_bytes());
        }
    }
}

/// A hash of everything the reference image depends on.
pub fn reference_key(
    scene: &Scene,
    env: &EnvironmentSource,
    size: (u32, u32),
    spp: u32,
    inter_object: bool,
    seed: u64,
) -> u64 {
    let mut h = Fnv::new();
    // Bumped when the reference renders the same scene differently.
    h.bytes(b"lacquer-reference 6");
    h.bytes(env!("CARGO_PKG_VERSION").as_bytes());
    for m in &scene.meshes {
        h.floats(m.positions.iter().flatten().copied());
        h.floats(m.normals.iter().flatten().copied());
        h.floats(m.uv0.iter().flatten().copied());
        h.floats(m.uv1.iter().flatten().flatten().copied());
        h.floats(m.tangents.iter().flatten().flatten().copied());
        h.bytes(&m.indices.iter().flat_map(|i| i.to_le_bytes()).collect::<Vec<u8>>());
        h.bytes(&m.material.unwrap_or(usize::MAX).to_le_bytes());
    }
    for i in &scene.instances {
        h.bytes(&i.mesh.to_le_bytes());
        h.floats(i.transform.iter().flatten().copied());
    }
    h.bytes(serde_json::to_string(&scene.material_document()).unwrap_or_default().as_bytes());
    h.bytes(serde_json::to_string(&scene.lights).unwrap_or_default().as_bytes());
    for t in &scene.textures {
        h.floats(t.pixels.iter().flatten());
    }
    h.bytes(format!("{env:?} {size:?} {spp} {inter_object} {seed}").as_bytes());
    h.0
}

fn read_reference(path: &Path) -> Option<(Linear, Vec<f32>)> {
    use exr::prelude::*;
    let image = read_all_flat_layers_from_file(path).ok()?;
    let layer = image.layer_data.first()?;
    let (w, h) = (layer.size.0, layer.size.1);
    let channel = |name: &str| {
        layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == name)
            .map(|c| c.sample_data.values_as_f32().collect::<Vec<f32>>())
    };
    let (r, g, b, cov) = (channel("R")?, channel("G")?, channel("B")?, channel("coverage")?);
    let rgb = (0..w * h).map(|i| [r[i], g[i], b[i]]).collect();
    Some((Linear { width: w as u32, height: h as u32, rgb }, cov))
}

/// The reference of `scene` (converged at `spp`), from the cache or rendered and cached.
fn reference(
    scene: &Scene,
    size: (u32, u32),
    spp: u32,
    inter_object: bool,
    seed: u64,
    cache: &Path,
) -> Result<(Linear, Vec<f32>, bool), CliError> {
    let env = EnvironmentSource::Studio;
    let key = reference_key(scene, &env, size, spp, inter_object, seed);
    let path = cache.join(format!("{key:016x}.exr"));
    if let Some((img, cov)) = read_reference(&path) {
        return Ok((img, cov, true));
    }
    std::fs::create_dir_all(cache).map_err(|e| output_error(cache, e))?;
    let bounds = scene.bounds().ok_or_else(|| CliError::Input(format!("{}: nothing to draw", scene.source)))?;
    let view = lacquer_schema::camera::turntable_view(bounds, 0, 36, size.0 as f32 / size.1 as f32);
    let settings = lacquer_reference::Settings { spp, noise: None, seed, inter_object };
    let image = lacquer_reference::render(
        scene,
        &scene.lights_or_default(true),
        &env.equirect(),
        &view,
        size,
        &settings,
        &mut |done, noise| {
            eprint!(
                "\r  reference {} (seed {seed}): {done}/{spp} spp, noise {noise:.4}   ",
                if inter_object { "full" } else { "one bounce" }
            );
        },
    )
    .map_err(|e| CliError::Input(format!("{}: {e}", scene.source)))?;
    eprintln!();
    crate::render_cmd::write_reference_exr(&path, &image).map_err(|e| output_error(&path, e))?;
    Ok((Linear { width: image.width, height: image.height, rgb: image.rgb }, image.coverage, false))
}

fn to_linear(f: &lacquer_renderer::Frame) -> Linear {
    Linear {
        width: f.width,
        height: f.height,
        rgb: f.rgba.chunks_exact(4).map(|p| [p[0].to_f32(), p[1].to_f32(), p[2].to_f32()]).collect(),
    }
}

/// Frames timed per setting (after one untimed).
const TIMED_FRAMES: usize = 5;

/// Frame 0 of `scene` under `setting`: the frame, GPU ms and whole-frame ms.
fn render_setting(
    r: &mut Renderer,
    scene: &Scene,
    setting: &Setting,
    size: (u32, u32),
) -> Result<(lacquer_renderer::Frame, f64, f64, Vec<&'static str>), CliError> {
    let device = |e: lacquer_renderer::RenderError| CliError::Device(format!("{}: {e}", scene.source));
    r.set_ibl_settings(setting.ibl);
    r.set_environment(&EnvironmentSource::Studio).map_err(device)?;
    r.set_thin_film_lut_size(setting.thin_film_lut);
    r.set_shadow_map_size(setting.shadow_map);
    r.set_background(Background::Environment);
    let mut scene = scene.clone();
    if let Some(path) = setting.transmission {
        for m in &mut scene.materials {
            if m.substrate().is_some_and(|s| s.medium.transmittance.factor() > 0.0) {
                m.transmission = path;
            }
        }
    }
    let options = lacquer_compiler::CompileOptions {
        optimize: setting.optimize,
        skip_passes: setting.skip_pass.map_or(Ok(0), |p| lacquer_compiler::passes::mask(&[p])).map_err(CliError::Usage)?,
        multisampled: setting.samples > 1,
        shadows: setting.shadows && r.compile_options(&scene).shadows,
        ..r.compile_options(&scene)
    };
    let compiled =
        lacquer_compiler::compile_scene(&scene, &options).map_err(|e| CliError::Input(format!("{}: {e}", scene.source)))?;
    let applied: Vec<&'static str> = compiled.materials.iter().flat_map(|m| m.passes.iter().copied()).collect();
    let gpu = r.upload_scene_for(&scene, &compiled, setting.samples, Default::default()).map_err(device)?;
    let frame = r.render_frame(&gpu, size, 0, 36).map_err(device)?;
    r.take_pass_times();
    let mut wall = Vec::with_capacity(TIMED_FRAMES);
    for _ in 0..TIMED_FRAMES {
        let start = Instant::now();
        r.render_frame(&gpu, size, 0, 36).map_err(device)?;
        wall.push(start.elapsed().as_secs_f64() * 1e3);
    }
    let gpu_ms: f64 = r.take_pass_times().iter().map(|p| p.mean_ms()).sum();
    Ok((frame, gpu_ms, crate::bench_compiler::median(wall), applied))
}

fn row(sample: &str, setting: &str, c: &Comparison, gpu_ms: f64, frame_ms: f64) -> Row {
    Row {
        sample: sample.into(),
        setting: setting.into(),
        gpu_ms,
        frame_ms,
        flip_mean: c.asset.flip_mean,
        rel_mse: c.asset.rel_mse,
        psnr: c.asset.psnr,
        flip_max: c.asset.flip_max,
        flip_max_at: c.asset.flip_max_at,
        flip_mean_frame: c.frame.flip_mean,
        rel_mse_frame: c.frame.rel_mse,
        psnr_frame: c.frame.psnr,
    }
}

pub struct AccuracyArgs<'a> {
    pub assets: &'a [PathBuf],
    pub size: Size,
    pub spp: u32,
    pub cache: &'a Path,
    pub settings: &'a [String],
    pub adapter: Option<&'a str>,
    pub json: bool,
    pub out: &'a Path,
}

fn default_assets() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir("samples")
        .map(|d| d.flatten().map(|e| e.path()).filter(|p| p.extension().is_some_and(|e| e == "glb")).collect())
        .unwrap_or_default();
    v.sort();
    v
}

pub fn run(args: &AccuracyArgs) -> Result<(), CliError> {
    let names = setting_names();
    if let Some(bad) = args.settings.iter().find(|s| !names.contains(s)) {
        return Err(CliError::Usage(format!("--setting {bad}: no such setting; the settings: {}", names.join(", "))));
    }
    if args.spp == 0 {
        return Err(CliError::Usage("--spp must be at least 1".into()));
    }
    let assets = if args.assets.is_empty() { default_assets() } else { args.assets.to_vec() };
    if assets.is_empty() {
        return Err(CliError::Usage("no assets given and none in samples/".into()));
    }
    let size = (args.size.width, args.size.height);
    let mut r = Renderer::new(args.adapter).map_err(|e| CliError::Device(e.to_string()))?;
    let adapter = r.adapter_description();
    let mut rows = Vec::new();
    let mut split = Vec::new();
    let mut refused = Vec::new();
    let input = crate::InputArgs::default();
    for asset in &assets {
        let scene = crate::render_cmd::load_scene(Some(asset), &input)?;
        let sample = asset.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        if let Err(e) = lacquer_reference::check_scene(&scene) {
            eprintln!("{sample}: refused by the reference: {e}");
            refused.push((sample, e.to_string()));
            continue;
        }
        let start = Instant::now();
        let (full, coverage, cached) = reference(&scene, size, args.spp, true, 1, args.cache)?;
        let (local, _, _) = reference(&scene, size, args.spp, false, 1, args.cache)?;
        let (other_seed, _, _) = reference(&scene, size, args.spp, true, 2, args.cache)?;
        eprintln!(
            "{sample}: references {} in {:.1} s",
            if cached { "cached" } else { "rendered" },
            start.elapsed().as_secs_f64()
        );
        let (frame, gpu_ms, frame_ms, applied) = render_setting(&mut r, &scene, &Setting::default_quality(), size)?;
        let default_frame = to_linear(&frame);
        let c = compare(&full, &default_frame, &coverage);
        rows.push(row(&sample, "default", &c, gpu_ms, frame_ms));
        // The local shading alone: the one-bounce reference has no shadows either.
        let unshadowed = match r.compile_options(&scene).shadows {
            true => {
                let setting = Setting::named("no-shadows", |s| s.shadows = false);
                Some(to_linear(&render_setting(&mut r, &scene, &setting, size)?.0))
            }
            false => None,
        };
        split.push(Split {
            sample: sample.clone(),
            local_flip: compare(&local, unshadowed.as_ref().unwrap_or(&default_frame), &coverage).asset.flip_mean,
            inter_object_flip: compare(&full, &local, &coverage).asset.flip_mean,
            total_flip: c.asset.flip_mean,
            reference_noise_flip: compare(&full, &other_seed, &coverage).asset.flip_mean,
        });
        for setting in settings_for(&scene, &applied).iter().skip(1) {
            if !args.settings.is_empty() && !args.settings.contains(&setting.name) {
                continue;
            }
            let (frame, gpu_ms, frame_ms, _) = render_setting(&mut r, &scene, setting, size)?;
            let c = compare(&full, &to_linear(&frame), &coverage);
            rows.push(row(&sample, &setting.name, &c, gpu_ms, frame_ms));
        }
        eprintln!("{sample}: {} settings measured", rows.iter().filter(|r| r.sample == sample).count());
    }
    let report = Report { adapter, size: format!("{}x{}", size.0, size.1), reference_spp: args.spp, rows, split, refused };
    std::fs::create_dir_all(args.out).map_err(|e| output_error(args.out, e))?;
    let json_path = args.out.join("accuracy.json");
    let json = serde_json::to_string_pretty(&report).expect("plain data serialises");
    crate::output::write_atomic(&json_path, json.as_bytes())?;
    let svg_path = args.out.join("accuracy.svg");
    crate::output::write_atomic(&svg_path, plot(&report).as_bytes())?;
    if args.json {
        println!("{json}");
    } else {
        print_table(&report);
        eprintln!("written: {} and {}", json_path.display(), svg_path.display());
    }
    Ok(())
}

fn print_table(report: &Report) {
    println!("adapter: {}; {} ; reference {} spp", report.adapter, report.size, report.reference_spp);
    println!("| sample | setting | GPU ms | frame ms | FLIP asset | FLIP frame | relMSE | PSNR dB | max FLIP at |");
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for r in &report.rows {
        println!(
            "| {} | {} | {:.2} | {:.2} | {:.4} | {:.4} | {:.4} | {:.2} | {:.2} ({}, {}) |",
            r.sample,
            r.setting,
            r.gpu_ms,
            r.frame_ms,
            r.flip_mean,
            r.flip_mean_frame,
            r.rel_mse,
            r.psnr,
            r.flip_max,
            r.flip_max_at.0,
            r.flip_max_at.1
        );
    }
    println!();
    println!(
        "| sample | FLIP default vs reference | local shading (vs one bounce) | light between objects (one bounce vs full) | reference noise (seed vs seed) |"
    );
    println!("| --- | --- | --- | --- | --- |");
    for s in &report.split {
        println!(
            "| {} | {:.4} | {:.4} | {:.4} | {:.4} |",
            s.sample, s.total_flip, s.local_flip, s.inter_object_flip, s.reference_noise_flip
        );
    }
    for (s, why) in &report.refused {
        println!("{s}: not measured: {why}");
    }
}

/// Per setting, the means over the samples of frame time and FLIP.
fn per_setting(report: &Report) -> Vec<(String, f64, f64)> {
    let mut names: Vec<String> = Vec::new();
    for r in &report.rows {
        if !names.contains(&r.setting) {
            names.push(r.setting.clone());
        }
    }
    names
        .into_iter()
        .map(|n| {
            // Settings apply to different samples (the glass paths to glass only): each is
            // measured against the default of the same sample, the ratios' geometric mean.
            let ms_of = |r: &Row| if r.gpu_ms > 0.0 { r.gpu_ms } else { r.frame_ms };
            let (mut log_ms, mut log_flip, mut k) = (0.0f64, 0.0f64, 0usize);
            for r in report.rows.iter().filter(|r| r.setting == n) {
                let Some(d) = report.rows.iter().find(|d| d.sample == r.sample && d.setting == "default") else {
                    continue;
                };
                if ms_of(r) > 0.0 && ms_of(d) > 0.0 && r.flip_mean > 0.0 && d.flip_mean > 0.0 {
                    log_ms += (ms_of(r) / ms_of(d)).ln();
                    log_flip += (r.flip_mean / d.flip_mean).ln();
                    k += 1;
                }
            }
            let k = k.max(1) as f64;
            (n, (log_ms / k).exp(), (log_flip / k).exp())
        })
        .collect()
}

/// The settings no other is both faster and more accurate than, fastest first.
pub fn pareto(points: &[(String, f64, f64)]) -> Vec<usize> {
    let mut front: Vec<usize> = (0..points.len())
        .filter(|&i| {
            !points.iter().any(|q| q.1 <= points[i].1 && q.2 <= points[i].2 && (q.1 < points[i].1 || q.2 < points[i].2))
        })
        .collect();
    front.sort_by(|&a, &b| points[a].1.total_cmp(&points[b].1));
    front
}

fn plot(report: &Report) -> String {
    use plotters::prelude::*;
    let points = per_setting(report);
    let front = pareto(&points);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 600)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in &points {
            x0 = x0.min(p.1);
            x1 = x1.max(p.1);
            y0 = y0.min(p.2);
            y1 = y1.max(p.2);
        }
        if points.is_empty() {
            (x0, x1, y0, y1) = (1.0, 10.0, 0.01, 0.1);
        }
        let (x0, x1, y0, y1) = ((x0 * 0.9).max(1e-3), x1 * 1.1, (y0 * 0.99).max(1e-4), y1 * 1.01);
        let chart = ChartBuilder::on(&root)
            .caption("Error against time, each setting over the default on the same samples", ("sans-serif", 18))
            .margin(20)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale());
        if let Ok(mut chart) = chart {
            let _ = chart
                .configure_mesh()
                .x_desc("GPU frame time / default's (geometric mean, log)")
                .y_desc("mean FLIP on the asset / default's (geometric mean, log)")
                .x_labels(12)
                .y_labels(12)
                .x_label_formatter(&|v| format!("{v:.2}"))
                .y_label_formatter(&|v| format!("{v:.3}"))
                .draw();
            let _ = chart.draw_series(front.windows(2).map(|w| {
                PathElement::new(vec![(points[w[0]].1, points[w[0]].2), (points[w[1]].1, points[w[1]].2)], RED.stroke_width(2))
            }));
            let _ = chart.draw_series(points.iter().enumerate().map(|(i, p)| {
                let style = if front.contains(&i) { RED.filled() } else { BLUE.filled() };
                EmptyElement::at((p.1, p.2))
                    + Circle::new((0, 0), 4, style)
                    + Text::new(p.0.clone(), (6, -6), ("sans-serif", 11))
            }));
        }
        let _ = root.present();
    }
    svg
}
