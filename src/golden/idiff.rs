//! OpenImageIO's `idiff`: finding it, its arguments, running it and reading what it prints.
//!
//! idiff's verdict is taken as it is. Note (OpenImageIO 2.4): idiff reports WARNING only
//! when some pixels exceed `-fail` but no more than `-failpercent` of them; pixels over
//! `-warn` alone do not make it warn.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde::Serialize;

use super::manifest::Thresholds;
use super::report::Status;
use crate::error::CliError;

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
pub(super) fn find_idiff() -> Result<PathBuf, CliError> {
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

fn idiff_args(t: &Thresholds, golden: &Path, new: &Path, diff: Option<&Path>) -> Vec<std::ffi::OsString> {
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
    if let Some(diff) = diff {
        a.push("-o".into());
        a.push(diff.into());
    }
    a.push(golden.into());
    a.push(new.into());
    a
}

/// One idiff comparison: what it printed and what that means.
#[derive(Clone, Debug)]
pub(super) struct Comparison {
    /// idiff's exit code (None: killed by a signal).
    pub code: Option<i32>,
    /// What idiff printed, stdout then stderr.
    pub text: String,
    pub parsed: IdiffOutput,
    pub status: Status,
    /// Why it warned or failed, for people.
    pub message: Option<String>,
}

/// What idiff's exit code means (OpenImageIO 2.4): 0 every pixel within `-fail`; 1 a
/// warning: some pixels over `-fail`, but no more than `-failpercent` of them and none over
/// `-hardfail`; 2 a failure; 3 the images differ in size or channels; 4 a file idiff could
/// not read. The one reading of it, for `golden check` and `golden diff`.
fn verdict(code: Option<i32>, parsed: &IdiffOutput, text: &str) -> (Status, Option<String>) {
    match code {
        Some(0) => (Status::Pass, None),
        Some(1) => (Status::Warn, Some("idiff: WARNING (differences within the allowed share)".into())),
        Some(2) => (Status::Fail, Some("idiff: FAILURE (differences beyond the thresholds)".into())),
        Some(3) => (Status::Fail, Some("idiff: the images differ in size or channels".into())),
        Some(4) => (Status::Fail, Some(format!("idiff: file error: {}", parsed.other.join(" ")))),
        other => (Status::Fail, Some(format!("idiff ended with {other:?}: {}", text.trim()))),
    }
}

/// Runs idiff on `golden` and `new` (writing the difference image to `diff` when given)
/// and reads its verdict.
pub(super) fn compare(
    idiff: &Path,
    t: &Thresholds,
    golden: &Path,
    new: &Path,
    diff: Option<&Path>,
) -> Result<Comparison, CliError> {
    let output = Command::new(idiff)
        .args(idiff_args(t, golden, new, diff))
        .output()
        .map_err(|e| CliError::Tool(format!("running {}: {e}", idiff.display())))?;
    let mut text = String::from_utf8_lossy(&output.stdout).into_owned();
    text.push_str(&String::from_utf8_lossy(&output.stderr));
    let code = output.status.code();
    let parsed = parse_idiff_output(&text);
    let (status, message) = verdict(code, &parsed, &text);
    Ok(Comparison { code, text, parsed, status, message })
}

pub(super) fn idiff_version(idiff: &Path) -> String {
    Command::new(idiff)
        .arg("--version")
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| idiff.display().to_string())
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

    #[test]
    fn idiff_arguments_follow_the_thresholds() {
        let t = Thresholds { fail: 0.02, failpercent: 0.5, hardfail: None, warn: 0.01, warnpercent: 1.0, scale: 10.0 };
        let a: Vec<String> = idiff_args(&t, Path::new("g.exr"), Path::new("n.exr"), Some(Path::new("d.exr")))
            .into_iter()
            .map(|s| s.into_string().unwrap())
            .collect();
        assert_eq!(
            a.join(" "),
            "-v -a -fail 0.02 -failpercent 0.5 -warn 0.01 -warnpercent 1 -abs -scale 10 -o d.exr g.exr n.exr"
        );
        let t = Thresholds { hardfail: Some(0.5), ..t };
        let a: Vec<String> = idiff_args(&t, Path::new("g.exr"), Path::new("n.exr"), None)
            .into_iter()
            .map(|s| s.into_string().unwrap())
            .collect();
        assert_eq!(
            a.join(" "),
            "-v -a -fail 0.02 -failpercent 0.5 -hardfail 0.5 -warn 0.01 -warnpercent 1 -abs -scale 10 g.exr n.exr"
        );
    }

    #[test]
    fn exit_codes_have_one_meaning() {
        let v = |code| verdict(code, &IdiffOutput::default(), "").0;
        assert_eq!([v(Some(0)), v(Some(1)), v(Some(2))], [Status::Pass, Status::Warn, Status::Fail]);
        for other in [Some(3), Some(4), Some(5), None] {
            assert_eq!(v(other), Status::Fail, "{other:?}");
        }
    }
}
