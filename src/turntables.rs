//! The batch manifest, `turntables.toml`: the assets to render, with defaults and
//! per-asset overrides of every render setting (docs/turntables.md). Every problem names
//! the manifest and the line; a manifest with any problem renders nothing.

use std::path::Path;

use serde::Deserialize;
use toml::Spanned;

use crate::batch::{check_distinct, fill_template, stem, Job};
use crate::error::CliError;
use crate::render_cmd::{AovName, FrameRange, RenderArgs, Size};
use crate::InputArgs;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ManifestFile {
    /// The output folder template for every asset (`{name}`, `{stem}`), relative to the
    /// manifest; `--out` replaces it.
    out: Option<String>,
    defaults: Option<Spanned<Entry>>,
    #[serde(default)]
    asset: Vec<Spanned<Entry>>,
}

/// A number TOML may write as an integer or a float.
#[derive(Deserialize, Clone, Copy)]
#[serde(untagged)]
enum Number {
    Integer(i64),
    Float(f64),
}

impl Number {
    fn value(self) -> f32 {
        match self {
            Number::Integer(i) => i as f32,
            Number::Float(f) => f as f32,
        }
    }
}

/// `frames = "A-B"` or `frames = N`.
#[derive(Deserialize, Clone)]
#[serde(untagged)]
enum Frames {
    One(u32),
    Range(String),
}

/// `[defaults]` and each `[[asset]]`: the same keys (`path` and `name` only in assets).
#[derive(Deserialize, Default, Clone)]
#[serde(deny_unknown_fields)]
struct Entry {
    path: Option<Spanned<String>>,
    name: Option<String>,
    out: Option<String>,
    turntable: Option<u32>,
    size: Option<String>,
    frames: Option<Frames>,
    env: Option<String>,
    exposure: Option<Number>,
    camera: Option<String>,
    elevation: Option<Number>,
    fov: Option<Number>,
    ortho: Option<String>,
    background: Option<String>,
    variant: Option<Vec<String>>,
    aov: Option<Vec<AovName>>,
    no_default_light: Option<bool>,
    no_shadows: Option<bool>,
    no_optimize: Option<bool>,
    skip_pass: Option<Vec<String>>,
    allow_outside_textures: Option<bool>,
    allow_root: Option<Vec<String>>,
}

/// 1-based line of byte `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

impl Entry {
    /// Lays this entry's settings over `render` and `input`; paths resolve against `base`.
    fn apply(&self, base: &Path, render: &mut RenderArgs, input: &mut InputArgs) -> Result<(), String> {
        if let Some(t) = self.turntable {
            render.turntable = t;
        }
        if let Some(s) = &self.size {
            render.size = s.parse::<Size>()?;
        }
        if let Some(f) = &self.frames {
            render.frames = Some(match f {
                Frames::One(n) => FrameRange { first: *n, last: *n },
                Frames::Range(s) => s.parse()?,
            });
        }
        if let Some(e) = &self.env {
            let env = base.join(e);
            if !env.is_file() {
                return Err(format!("env `{e}`: no such file ({})", env.display()));
            }
            render.env = Some(env);
        }
        if let Some(ev) = self.exposure {
            let ev = ev.value();
            if !ev.is_finite() || ev.abs() > 64.0 {
                return Err(format!("exposure {ev}: stops must be within -64..=64"));
            }
            render.exposure = ev;
        }
        // The view and the background: the flags' own parsers check the values.
        if let Some(c) = &self.camera {
            render.camera = Some(c.clone());
        }
        if let Some(e) = self.elevation {
            render.elevation = Some(crate::render_cmd::parse_elevation(&e.value().to_string())?);
        }
        if let Some(f) = self.fov {
            render.fov = Some(crate::render_cmd::parse_fov(&f.value().to_string())?);
        }
        if let Some(a) = &self.ortho {
            render.ortho = Some(crate::render_cmd::parse_axis(a)?);
        }
        if let Some(b) = &self.background {
            render.background = b.parse()?;
        }
        if let Some(v) = &self.variant {
            input.variants = v.iter().map(|s| crate::parse_variant(s)).collect::<Result<_, _>>()?;
        }
        if let Some(a) = &self.aov {
            render.aovs = a.clone();
        }
        if let Some(b) = self.no_default_light {
            render.no_default_light = b;
        }
        if let Some(b) = self.no_shadows {
            render.no_shadows = b;
        }
        if let Some(b) = self.no_optimize {
            render.no_optimize = b;
        }
        if let Some(p) = &self.skip_pass {
            lacquer_compiler::passes::mask(p)?;
            render.skip_passes = p.clone();
        }
        if let Some(b) = self.allow_outside_textures {
            input.allow_outside_textures = b;
        }
        if let Some(roots) = &self.allow_root {
            input.allow_roots = roots.iter().map(|r| base.join(r)).collect();
        }
        Ok(())
    }
}

/// Reads a manifest into its jobs; `render` and `input` (the command line's) are the
/// settings under `[defaults]`; `out` (`--out`) replaces the manifest's output template.
pub fn load(path: &Path, render: &RenderArgs, input: &InputArgs, out: Option<&str>) -> Result<Vec<Job>, CliError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::Input(format!("{}: cannot read the manifest: {e}", path.display())))?;
    parse(&text, path, render, input, out)
}

pub fn parse(
    text: &str,
    path: &Path,
    render: &RenderArgs,
    input: &InputArgs,
    out: Option<&str>,
) -> Result<Vec<Job>, CliError> {
    let at = |offset: usize, msg: String| CliError::Input(format!("{}:{}: {msg}", path.display(), line_of(text, offset)));
    let file: ManifestFile = toml::from_str(text).map_err(|e| {
        let offset = e.span().map(|s| s.start).unwrap_or(0);
        at(offset, e.message().trim_end().to_string())
    })?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    if file.asset.is_empty() {
        return Err(CliError::Input(format!("{}: no [[asset]] entries", path.display())));
    }
    let mut base_render = render.clone();
    let mut base_input = input.clone();
    if let Some(d) = &file.defaults {
        if d.get_ref().path.is_some() || d.get_ref().name.is_some() {
            return Err(at(d.span().start, "[defaults] cannot set `path` or `name`: they belong to an [[asset]]".into()));
        }
        d.get_ref()
            .apply(&base, &mut base_render, &mut base_input)
            .map_err(|m| at(d.span().start, format!("[defaults]: {m}")))?;
    }
    let template_of = |e: &Entry| -> Option<(String, bool)> {
        match (out, &e.out, file.defaults.as_ref().and_then(|d| d.get_ref().out.clone()), &file.out) {
            (Some(o), ..) => Some((o.to_string(), false)),
            (None, Some(o), ..) => Some((o.clone(), true)),
            (None, None, Some(o), _) => Some((o, true)),
            (None, None, None, Some(o)) => Some((o.clone(), true)),
            (None, None, None, None) => None,
        }
    };
    let mut jobs = Vec::with_capacity(file.asset.len());
    for entry in &file.asset {
        let start = entry.span().start;
        let e = entry.get_ref();
        let asset_path = e.path.as_ref().ok_or_else(|| at(start, "[[asset]] without `path`".into()))?;
        let asset = base.join(asset_path.get_ref());
        let label = e.name.clone().unwrap_or_else(|| asset_path.get_ref().clone());
        if !asset.exists() {
            return Err(at(
                asset_path.span().start,
                format!("asset `{}`: no such file ({})", asset_path.get_ref(), asset.display()),
            ));
        }
        let name = e.name.clone().unwrap_or_else(|| stem(Some(&asset)));
        if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c)) {
            return Err(at(start, format!("asset `{label}`: `name` must be letters, digits, `_`, `-` or `.`, not `{name}`")));
        }
        let (mut render, mut input) = (base_render.clone(), base_input.clone());
        e.apply(&base, &mut render, &mut input).map_err(|m| at(start, format!("asset `{label}`: {m}")))?;
        render.frame_numbers().map_err(|m| at(start, format!("asset `{label}`: {m}")))?;
        let (template, relative) = template_of(e)
            .ok_or_else(|| at(start, format!("asset `{label}`: no output folder: set `out` in the manifest or give --out")))?;
        let folder = fill_template(&template, &stem(Some(&asset)), &name);
        let out = if relative { base.join(folder) } else { folder };
        jobs.push(Job { name, asset: Some(asset), out, render, input });
    }
    check_distinct(&jobs).map_err(|m| CliError::Input(format!("{}: {m}", path.display())))?;
    Ok(jobs)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_in(dir: &Path, text: &str) -> Result<Vec<Job>, String> {
        std::fs::write(dir.join("a.glb"), b"x").unwrap();
        std::fs::write(dir.join("b.usda"), b"x").unwrap();
        std::fs::write(dir.join("sky.hdr"), b"x").unwrap();
        parse(text, &dir.join("turntables.toml"), &RenderArgs::default(), &InputArgs::default(), None)
            .map_err(|e| e.to_string())
    }

    #[test]
    fn defaults_and_overrides_layer_over_the_command_line() {
        let dir = tempfile::tempdir().unwrap();
        let jobs = parse_in(
            dir.path(),
            r#"
out = "renders/{name}"
[defaults]
size = "64x32"
turntable = 8
exposure = 1

[[asset]]
path = "a.glb"

[[asset]]
path = "b.usda"
name = "bee"
frames = "2-3"
env = "sky.hdr"
exposure = -0.5
variant = ["look=red"]
aov = ["depth"]
"#,
        )
        .unwrap();
        assert_eq!(jobs.len(), 2);
        let (a, b) = (&jobs[0], &jobs[1]);
        assert_eq!(a.name, "a");
        assert_eq!(a.out, dir.path().join("renders/a"));
        assert_eq!((a.render.size.width, a.render.size.height, a.render.turntable), (64, 32, 8));
        assert_eq!(a.render.exposure, 1.0);
        assert_eq!(b.name, "bee");
        assert_eq!(b.out, dir.path().join("renders/bee"));
        assert_eq!(b.render.frames, Some(FrameRange { first: 2, last: 3 }));
        assert_eq!(b.render.env, Some(dir.path().join("sky.hdr")));
        assert_eq!(b.render.exposure, -0.5);
        assert_eq!(b.input.variants, vec![("look".to_string(), "red".to_string())]);
        assert_eq!(b.render.aovs, vec![AovName::Depth]);
    }

    #[test]
    fn problems_name_the_manifest_and_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("turntables.toml").display().to_string();
        let e = parse_in(dir.path(), "out = \"r/{name}\"\n[[asset]]\npath = \"a.glb\"\n\n[[asset]]\npath = \"missing.glb\"\n")
            .unwrap_err();
        assert!(e.starts_with(&format!("{file}:6: asset `missing.glb`: no such file")), "{e}");
        let e = parse_in(dir.path(), "out = \"r/{name}\"\n[[asset]]\npath = \"a.glb\"\ncolour = 3\n").unwrap_err();
        assert!(e.starts_with(&format!("{file}:4: ")) && e.contains("colour"), "{e}");
        let e = parse_in(dir.path(), "out = \"r\"\n[[asset]\n").unwrap_err();
        assert!(e.starts_with(&format!("{file}:2: ")), "{e}");
        let e = parse_in(dir.path(), "out = \"r/{name}\"\n[[asset]]\npath = \"a.glb\"\nsize = \"8y8\"\n").unwrap_err();
        assert!(e.contains("asset `a.glb`: size `8y8`"), "{e}");
        let e = parse_in(dir.path(), "out = \"r/{name}\"\n[[asset]]\npath = \"a.glb\"\nturntable = 4\nframes = \"2-5\"\n")
            .unwrap_err();
        assert!(e.contains("leaves a turntable of 4 frames"), "{e}");
        let e = parse_in(dir.path(), "out = \"r\"\n[[asset]]\npath = \"a.glb\"\n[[asset]]\npath = \"b.usda\"\n").unwrap_err();
        assert!(e.contains("would both write into"), "{e}");
        let e = parse_in(dir.path(), "[[asset]]\npath = \"a.glb\"\n").unwrap_err();
        assert!(e.contains("asset `a.glb`: no output folder"), "{e}");
        let e = parse_in(dir.path(), "out = \"r/{name}\"\n").unwrap_err();
        assert!(e.contains("no [[asset]]"), "{e}");
    }
}
