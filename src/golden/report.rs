//! What `check` found: the report types, `report.json`, `junit.xml`, `index.html` and
//! the lines printed for people.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::idiff::{Figures, IdiffOutput};
use super::images::BadTexels;
use super::manifest::{Sample, Thresholds};
use crate::error::CliError;
use crate::render_cmd::frame_file_name;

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

impl FrameResult {
    /// Marks the frame failed, saying why.
    pub(super) fn fail(&mut self, message: String) {
        self.status = Status::Fail;
        self.messages.push(message);
    }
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

fn figures_text(f: &Figures) -> String {
    let psnr = f.psnr.map_or("inf".to_string(), |p| format!("{p:.2}"));
    let at = f.max_error_at.as_ref().map_or(String::new(), |(x, y, c)| format!(" @ ({x}, {y}, {c})"));
    let over: Vec<String> = f.pixels_over.iter().map(|(n, p, t)| format!("{n} px ({p}%) over {t}")).collect();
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

pub(super) fn frame_line(s: &Sample, f: &FrameResult) -> String {
    let mut line = format!("{} {} frame {}", f.status.word(), s.name, f.frame);
    if let Some(fig) = &f.figures {
        let _ = write!(line, ": {}", figures_text(fig));
    }
    for m in &f.messages {
        let _ = write!(line, "\n    {m}");
    }
    line
}

/// `golden diff`'s verdict line.
pub(super) fn diff_line(reference: &Path, image: &Path, c: &super::idiff::Comparison) -> String {
    let mut line = format!("{} {} vs {}", c.status.word(), image.display(), reference.display());
    if let Some(fig) = c.parsed.worst() {
        let _ = write!(line, ": {}", figures_text(&fig));
    }
    if let Some(m) = &c.message {
        let _ = write!(line, "\n    {m}");
    }
    line
}

/// The totals line printed last; `index` is the HTML report.
pub(super) fn totals_line(r: &Report, index: &Path) -> String {
    let t = &r.totals;
    format!(
        "golden: {} frames: {} passed, {} warned, {} failed -> {}; report: {}",
        t.frames,
        t.pass,
        t.warn,
        t.fail,
        r.status.word(),
        index.display()
    )
}

/// Writes `report.json`, `junit.xml` and `index.html` into `out`, in that order.
pub(super) fn write_reports(r: &Report, out: &Path) -> Result<(), CliError> {
    write_file(&out.join("report.json"), &(serde_json::to_string_pretty(r).expect("plain data") + "\n"))?;
    write_file(&out.join("junit.xml"), &junit(r))?;
    write_file(&out.join("index.html"), &html(r))
}

fn write_file(path: &Path, text: &str) -> Result<(), CliError> {
    crate::output::write_atomic(path, text.as_bytes())
}

use lacquer_validator::format::junit::xml_escape;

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
                    let _ =
                        write!(x, "\n    <failure message=\"{}\" type=\"golden\">{details}</failure>\n  ", xml_escape(&msg));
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
