//! `lacquer golden check | bless`: render the samples of a manifest and compare every
//! frame with its golden using OpenImageIO's real `idiff`.
//!
//! `check` writes, under `--out`: `<sample>/new/frame_NNNN.exr` (the renders),
//! `<sample>/diff/frame_NNNN.exr` (idiff's scaled absolute difference),
//! `<sample>/png/` (golden / new / diff pictures), `report.json`, `junit.xml` and
//! `index.html`, prints one line per frame and the totals, and exits like idiff:
//! 0 every frame passes, 1 a warning and no failure, 2 any failure.
//!
//! This file holds the commands and their orchestration; the parts live beside it:
//! `manifest` (the manifest and its samples), `idiff` (running idiff and reading its
//! output), `images` (reading EXRs back, PNGs) and `report` (report.json, junit.xml,
//! index.html and the printed lines).

mod idiff;
pub(crate) mod images;
mod manifest;
mod report;

use std::path::{Path, PathBuf};

use crate::batch::runs;
use crate::error::{exit, output_error, CliError};
use crate::render_cmd::{self, frame_file_name, FrameRange, RenderArgs, RenderSession, Size};
use crate::InputArgs;

use idiff::{compare, find_idiff, idiff_version};
use images::{exr_to_png, same_pixels, scan_exr};
use manifest::{load_manifest, select, Sample, Thresholds};
use report::{diff_line, frame_line, totals_line, write_reports, FrameResult, Report, SampleResult, Status, Totals};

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
    /// Compare IMAGE with REFERENCE through idiff, as `check` compares a frame with its
    /// golden: prints idiff's report and the verdict (exit 0 pass, 1 warn, 2 fail).
    Diff {
        /// The reference (a golden).
        reference: PathBuf,
        /// The image compared with it.
        image: PathBuf,
        /// A pixel fails when an absolute error is over this (idiff's -fail).
        #[arg(long)]
        fail: f64,
        /// More than this % of failing pixels is a failure; fewer, a warning (-failpercent).
        #[arg(long, default_value_t = 0.0)]
        failpercent: f64,
        /// Any error over this is a failure (-hardfail; default: none).
        #[arg(long)]
        hardfail: Option<f64>,
        /// idiff's -warn (default: --fail).
        #[arg(long)]
        warn: Option<f64>,
        /// idiff's -warnpercent.
        #[arg(long, default_value_t = 0.0)]
        warnpercent: f64,
        /// Write idiff's absolute difference image, times --scale, to this file.
        #[arg(long)]
        diff: Option<PathBuf>,
        #[arg(long, default_value_t = 10.0)]
        scale: f64,
        /// Print one JSON object (status, idiff's exit code, figures, messages) instead.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(cmd: GoldenCommand) -> Result<i32, CliError> {
    match cmd {
        GoldenCommand::Check { manifest, out, adapter, samples } => check(&manifest, &out, adapter.as_deref(), &samples),
        GoldenCommand::Bless { manifest, adapter, samples } => bless(&manifest, adapter.as_deref(), &samples),
        GoldenCommand::Diff {
            reference,
            image,
            fail,
            failpercent,
            hardfail,
            warn,
            warnpercent,
            diff: diff_out,
            scale,
            json,
        } => {
            let t = Thresholds { fail, failpercent, hardfail, warn: warn.unwrap_or(fail), warnpercent, scale };
            diff(&reference, &image, &t, diff_out.as_deref(), json)
        }
    }
}

/// `golden diff`: one idiff comparison, with `check`'s reading of it and its exit codes.
fn diff(reference: &Path, image: &Path, t: &Thresholds, out: Option<&Path>, json: bool) -> Result<i32, CliError> {
    for p in [reference, image] {
        if !p.is_file() {
            return Err(CliError::Input(format!("{}: no such image", p.display())));
        }
    }
    let idiff = find_idiff()?;
    let c = compare(&idiff, t, reference, image, out)?;
    if json {
        let doc = serde_json::json!({
            "reference": reference,
            "image": image,
            "status": c.status,
            "idiff_exit": c.code,
            "thresholds": t,
            "figures": c.parsed.worst(),
            "idiff": c.parsed,
            "messages": c.message.as_slice(),
        });
        println!("{doc}");
    } else {
        print!("{}", c.text);
        println!("{}", diff_line(reference, image, &c));
    }
    Ok(match c.status {
        Status::Pass => exit::OK,
        Status::Warn => exit::GOLDEN_WARNING,
        Status::Fail => exit::GOLDEN_FAILURE,
    })
}

fn render_args(sample: &Sample, first: u32, last: u32, adapter: Option<&str>) -> RenderArgs {
    RenderArgs {
        turntable: sample.turntable,
        size: Size { width: sample.width, height: sample.height },
        frames: Some(FrameRange { first, last }),
        adapter: adapter.map(str::to_string),
        ..Default::default()
    }
}

fn create_dir(dir: &Path) -> Result<(), CliError> {
    std::fs::create_dir_all(dir).map_err(|e| output_error(dir, e))
}

fn remove_dir(dir: &Path) -> Result<(), CliError> {
    std::fs::remove_dir_all(dir).map_err(|e| output_error(dir, e))
}

/// `<out>/<sample>/<kind>`: where `check` puts a sample's renders (`new`), idiff's
/// difference images (`diff`) and the pictures (`png`).
fn sample_dir(out: &Path, sample: &Sample, kind: &str) -> PathBuf {
    out.join(&sample.name).join(kind)
}

/// Renders the sample's frames into `dir` (emptied of old frames first).
fn render_sample(session: &mut RenderSession, sample: &Sample, dir: &Path, adapter: Option<&str>) -> Result<(), CliError> {
    if dir.exists() {
        remove_dir(dir)?;
    }
    create_dir(dir)?;
    let scene = render_cmd::load_scene(Some(&sample.asset), &InputArgs::default())?;
    for (first, last) in runs(&sample.frames) {
        session.render_to_dir(&scene, &render_args(sample, first, last, adapter), dir, true)?;
    }
    Ok(())
}

fn compare_frame(idiff: &Path, sample: &Sample, frame: u32, out: &Path) -> Result<FrameResult, CliError> {
    let name = frame_file_name(frame);
    let stem = name.trim_end_matches(".exr");
    let golden = sample.golden_dir.join(&name);
    let new = sample_dir(out, sample, "new").join(&name);
    let diff_dir = sample_dir(out, sample, "diff");
    let png_dir = sample_dir(out, sample, "png");
    create_dir(&diff_dir)?;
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
    // The picture's path relative to `out` goes into the report.
    let to_png = |src: &Path, kind: &str, gain: f32, r: &mut FrameResult| -> Option<String> {
        let file = format!("{stem}_{kind}.png");
        match exr_to_png(src, &png_dir.join(&file), gain) {
            Ok(()) => Some(format!("{}/png/{file}", sample.name)),
            Err(e) => {
                r.messages.push(format!("no {kind} picture: {e}"));
                None
            }
        }
    };

    if !new.is_file() {
        r.fail(format!("the renderer wrote no {}", new.display()));
        return Ok(r);
    }
    match scan_exr(&new) {
        Ok(bad) => {
            if bad.texels > 0 {
                r.fail(bad.describe("the new frame"));
            }
            r.bad_texels = Some(bad);
        }
        Err(e) => {
            r.fail(format!("cannot read the new frame back: {e}"));
        }
    }
    r.png_new = to_png(&new, "new", 1.0, &mut r);

    if !golden.is_file() {
        r.fail(format!(
            "no golden {}: run `lacquer golden bless --sample {}` to create it (and review it)",
            golden.display(),
            sample.name
        ));
        return Ok(r);
    }
    r.png_golden = to_png(&golden, "golden", 1.0, &mut r);

    let diff = diff_dir.join(&name);
    let _ = std::fs::remove_file(&diff);
    let c = compare(idiff, &sample.thresholds, &golden, &new, Some(&diff))?;
    r.idiff_exit = c.code;
    r.figures = c.parsed.worst();
    r.messages.extend(c.message);
    r.status = r.status.max(c.status);
    r.idiff = Some(c.parsed);
    if diff.is_file() {
        r.png_diff = to_png(&diff, "diff", 1.0, &mut r);
        r.diff = Some(diff);
    }
    Ok(r)
}

pub fn check(manifest_path: &Path, out: &Path, adapter: Option<&str>, wanted: &[String]) -> Result<i32, CliError> {
    let started = std::time::Instant::now();
    let idiff = find_idiff()?;
    let manifest = load_manifest(manifest_path)?;
    let samples = select(&manifest, wanted)?;
    create_dir(out)?;
    let mut session = RenderSession::new(adapter, &lacquer_renderer::EnvironmentSource::Studio)?;
    let adapter_name = session.adapter();
    eprintln!("adapter: {adapter_name}");
    let mut results = Vec::new();
    for sample in samples {
        render_sample(&mut session, sample, &sample_dir(out, sample, "new"), adapter)?;
        let mut frames = Vec::new();
        for &f in &sample.frames {
            let r = compare_frame(&idiff, sample, f, out)?;
            println!("{}", frame_line(sample, &r));
            frames.push(r);
        }
        results.push(SampleResult { sample: sample.clone(), frames });
    }
    let mut totals = Totals::default();
    let mut status = Status::Pass;
    for f in results.iter().flat_map(|s| &s.frames) {
        totals.frames += 1;
        match f.status {
            Status::Pass => totals.pass += 1,
            Status::Warn => totals.warn += 1,
            Status::Fail => totals.fail += 1,
        }
        status = status.max(f.status);
    }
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
    write_reports(&report, out)?;
    println!("{}", totals_line(&report, &out.join("index.html")));
    Ok(exit_code)
}

pub fn bless(manifest_path: &Path, adapter: Option<&str>, wanted: &[String]) -> Result<i32, CliError> {
    let manifest = load_manifest(manifest_path)?;
    let samples = select(&manifest, wanted)?;
    let mut session = RenderSession::new(adapter, &lacquer_renderer::EnvironmentSource::Studio)?;
    eprintln!("adapter: {}", session.adapter());
    // Every sample is rendered beside its goldens (so that each file is renamed into
    // place) and every frame scanned before any golden is touched: a frame with NaN,
    // infinity or a negative colour is refused, and then nothing is blessed.
    let mut staged = Vec::new();
    for &sample in &samples {
        create_dir(&sample.golden_dir)?;
        let staging = sample.golden_dir.join(".bless-new");
        staged.push(staging.clone());
        if let Err(e) = render_sample(&mut session, sample, &staging, adapter) {
            remove_staging(&staged);
            return Err(e);
        }
    }
    let refused = refused_frames(
        samples
            .iter()
            .zip(&staged)
            .flat_map(|(sample, staging)| sample.frames.iter().map(move |&f| staging.join(frame_file_name(f)))),
    );
    if !refused.is_empty() {
        remove_staging(&staged);
        for line in &refused {
            eprintln!("error: {line}");
        }
        eprintln!("bless: refused, {} frames hold bad values; no golden was changed", refused.len());
        return Ok(exit::GOLDEN_FAILURE);
    }
    let (mut changed, mut created, mut same) = (0, 0, 0);
    for (sample, staging) in samples.iter().zip(&staged) {
        let dir = &sample.golden_dir;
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
        remove_dir(staging)?;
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

/// What is wrong with each frame that must not become a golden: missing, unreadable, or
/// holding NaN, infinity or negative colour (as `check` scans new frames).
fn refused_frames(frames: impl IntoIterator<Item = PathBuf>) -> Vec<String> {
    frames
        .into_iter()
        .filter_map(|frame| match scan_exr(&frame) {
            Ok(bad) if bad.texels == 0 => None,
            Ok(bad) => Some(bad.describe(&frame.display().to_string())),
            Err(e) => Some(format!("{}: cannot read the render back: {e}", frame.display())),
        })
        .collect()
}

fn remove_staging(staged: &[PathBuf]) {
    for dir in staged {
        // Best effort: the staging folders are bless's own scratch space.
        let _ = std::fs::remove_dir_all(dir);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bless_refuses_frames_with_bad_values_naming_frame_and_pixel() {
        let dir = tempfile::tempdir().unwrap();
        let good = dir.path().join("frame_0000.exr");
        let bad = dir.path().join("frame_0002.exr");
        exr::prelude::write_rgba_file(&good, 4, 2, |_, _| (0.5, 0.5, 0.5, 1.0)).unwrap();
        exr::prelude::write_rgba_file(&bad, 4, 2, |x, y| {
            if (x, y) == (3, 1) {
                (0.5, -0.25, 0.5, 1.0)
            } else {
                (0.5, 0.5, 0.5, 1.0)
            }
        })
        .unwrap();
        assert!(refused_frames([good.clone()]).is_empty());
        let refused = refused_frames([good, bad.clone(), dir.path().join("frame_0004.exr")]);
        assert_eq!(refused.len(), 2, "{refused:?}");
        assert!(
            refused[0].contains(&bad.display().to_string()) && refused[0].contains("pixel (3, 1), channel G: -0.25"),
            "{refused:?}"
        );
        assert!(refused[1].contains("frame_0004.exr") && refused[1].contains("cannot read"), "{refused:?}");
    }
}
