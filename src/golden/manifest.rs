//! The golden manifest (`samples/golden.toml`): its samples, their frames and idiff's
//! thresholds, read and checked.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::CliError;
use crate::render_cmd::{FrameRange, Size};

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
pub(super) fn select<'a>(manifest: &'a Manifest, wanted: &[String]) -> Result<Vec<&'a Sample>, CliError> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::golden::runs;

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
}
