//! `lacquer validate`: inputs (files and folders), configuration, the run, the outputs
//! and the exit code. The checks and formats are the validator crate's.

use std::collections::BTreeSet;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use lacquer_schema::codes::{self, RULES, USD_VALIDATION_SOURCE};
use lacquer_schema::Severity;
use lacquer_validator::config::{self, Config, FailOn};
use lacquer_validator::format::Format;
use lacquer_validator::report::{self, AssetReport, Policy, Report, Summary};

use crate::error::CliError;
use crate::output::write_atomic;
use crate::InputArgs;

/// Exit codes of `validate` (its own, as the issue gives them; see the README).
pub mod exit {
    pub const CLEAN: i32 = 0;
    pub const FINDINGS: i32 = 1;
    pub const USAGE: i32 = 2;
    pub const UNREADABLE: i32 = 3;
}

#[derive(clap::Args, Debug)]
pub struct ValidateArgs {
    /// Files (.gltf .glb .usd .usda .usdc .usdz, native .json) and folders (recursive).
    #[arg(required_unless_present_any = ["list_rules", "explain"])]
    pub inputs: Vec<PathBuf>,
    /// Output format, repeatable: human, json, sarif, junit or github, each to stdout or
    /// to a file with FORMAT=PATH. Without one: human on stderr.
    #[arg(long = "format", value_name = "FORMAT[=PATH]")]
    pub formats: Vec<String>,
    /// Also write one JSON report per asset (glTF-Validator's per-file report, extended)
    /// into DIR, as DIR/<input>.report.json.
    #[arg(long, value_name = "DIR")]
    pub report_dir: Option<PathBuf>,
    /// Print the issue codes (a table, or JSON with --format json) and exit.
    #[arg(long)]
    pub list_rules: bool,
    /// Print what an issue code means and what to do about it, and exit.
    #[arg(long, value_name = "CODE")]
    pub explain: Option<String>,
    /// Fail (exit 1) on findings at or above: error (default), warning, info, hint, never.
    #[arg(long, value_name = "LEVEL")]
    pub fail_on: Option<String>,
    /// Report only these codes (repeatable or comma-separated).
    #[arg(long, value_name = "CODE", value_delimiter = ',')]
    pub only: Vec<String>,
    /// Leave out these codes (repeatable or comma-separated).
    #[arg(long, value_name = "CODE", value_delimiter = ',')]
    pub ignore: Vec<String>,
    /// Give CODE another severity (repeatable): error, warning, info, hint or 0..3.
    #[arg(long = "severity", value_name = "CODE=LEVEL")]
    pub severities: Vec<String>,
    /// At most N messages per asset, most severe first (0: all); counts stay complete.
    #[arg(long, value_name = "N")]
    pub max_issues: Option<usize>,
    /// A lacquer.toml ([validate] section) or glTF-Validator's YAML config (.yaml, .yml).
    /// Without it the nearest lacquer.toml above the first input is used.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// An earlier JSON report: report only issues it does not have.
    #[arg(long, value_name = "FILE")]
    pub baseline: Option<PathBuf>,
    /// Report asset URIs relative to DIR (default: the working directory).
    #[arg(long, value_name = "DIR")]
    pub root: Option<PathBuf>,
    /// Read no buffers or images: the structural checks only.
    #[arg(long)]
    pub no_resources: bool,
    /// Measure every material in a white furnace (the reference renderer, on the CPU:
    /// about 0.1 s a material), reporting a layer stack that returns more light than it
    /// receives (LAYER_ENERGY_GAIN).
    #[arg(long)]
    pub furnace: bool,
    /// Render a small turntable of every asset on the GPU adapter (lavapipe counts) and
    /// scan it for NaN / Inf pixels (RENDER_NAN_PIXELS) and frames the asset does not
    /// appear in (RENDER_EMPTY_FRAME). Without an adapter the check is reported skipped.
    #[arg(long)]
    pub render: bool,
    /// USD variants to validate: `authored` (default: the stage's own selection, with any
    /// --variant) or `all` (also every other variant of each variant set on the default
    /// prim's tree, one at a time, the other sets at their selection: UsdValidation,
    /// Lacquer's USD checks, the import and the material checks).
    #[arg(long, value_name = "WHICH", default_value = "authored", value_parser = ["authored", "all"])]
    pub usd_variants: String,
    /// With --usd-variants all: validate at most N variants per stage (a warning,
    /// USD_VARIANTS_CAPPED, names those left out).
    #[arg(long, value_name = "N", default_value_t = lacquer_validator::usd::DEFAULT_MAX_VARIANTS)]
    pub max_variants: usize,
    #[command(flatten)]
    pub input: InputArgs,
}

/// Bad arguments or configuration: exit 2.
fn usage(message: impl Into<String>) -> CliError {
    CliError::Usage(message.into())
}

/// usd-core's validators, from the bridge (Err: why it cannot run).
type UsdValidators = Result<Vec<lacquer_importer::usd::UsdValidatorInfo>, String>;

fn usd_validators(args: &ValidateArgs) -> UsdValidators {
    lacquer_importer::usd::list_validators(&args.input.import_options().usd).map_err(|e| e.to_string())
}

/// What a validator's rule says: its errors are `NAME.ErrorName`, each with its own severity.
fn validator_help(v: &lacquer_importer::usd::UsdValidatorInfo) -> String {
    let on = if v.schema_types.is_empty() { "the stage and its prims".to_string() } else { v.schema_types.join(", ") };
    format!(
        "Its errors are reported as {}.<ErrorName>, each with the severity usd-core gives it. Runs on: {on}. Keywords: {}.",
        v.name,
        if v.keywords.is_empty() { "none".to_string() } else { v.keywords.join(", ") }
    )
}

fn list_rules(json: bool, usd: &UsdValidators) -> String {
    if let Err(why) = usd {
        eprintln!(
            "note: UsdValidation's rules are not listed: they come from usd-core at run time, and the USD bridge cannot \
             run ({why}); USD rules need Python with usd-core (scripts/setup)"
        );
    }
    let usd = usd.as_ref().map(Vec::as_slice).unwrap_or(&[]);
    if json {
        let mut rules: Vec<_> = RULES
            .iter()
            .map(|r| {
                serde_json::json!({
                    "code": r.code, "family": r.family, "severity": r.default_severity.number(),
                    "title": r.title, "description": r.description, "help": r.help,
                    "heuristic": r.heuristic, "source": r.source,
                })
            })
            .collect();
        rules.extend(usd.iter().map(|v| {
            serde_json::json!({
                "code": v.name, "family": codes::Family::Usd, "severity": Severity::Error.number(),
                "title": format!("UsdValidation: {}", v.name), "description": v.doc.trim(), "help": validator_help(v),
                "heuristic": false, "source": USD_VALIDATION_SOURCE,
                "keywords": v.keywords, "schemaTypes": v.schema_types,
            })
        }));
        let mut s = serde_json::to_string_pretty(&rules).expect("plain JSON");
        s.push('\n');
        return s;
    }
    let width = RULES.iter().map(|r| r.code.len()).chain(usd.iter().map(|v| v.name.len())).max().unwrap_or(0);
    let mut s = format!("{:<width$}  {:<8}  {:<7}  title\n", "code", "family", "level");
    for r in RULES {
        s.push_str(&format!("{:<width$}  {:<8}  {:<7}  {}\n", r.code, r.family.name(), r.default_severity.name(), r.title));
    }
    for v in usd {
        let title = v.doc.trim().lines().next().unwrap_or("");
        s.push_str(&format!("{:<width$}  {:<8}  {:<7}  UsdValidation: {title}\n", v.name, "usd", "(own)"));
    }
    s
}

/// `--explain CODE`: a rule of the table, or a UsdValidation validator or error identifier
/// (`validator:Name` or `validator:Name.ErrorName`), asked of usd-core. Err(exit code) when
/// the code is unknown (2) or names USD and usd-core cannot be asked (3).
fn explain(code: &str, usd: impl FnOnce() -> UsdValidators) -> Result<String, CliError> {
    if let Some(r) = codes::rule(code) {
        return Ok(format!(
            "{} ({}, default {}{})\n{}\n\n{}\n\nFix: {}\n{}",
            r.code,
            r.family.name(),
            r.default_severity.name(),
            if r.heuristic { ", heuristic" } else { "" },
            r.title,
            r.description,
            r.help,
            r.source.map(|s| format!("Source: {s}\n")).unwrap_or_default()
        ));
    }
    let unknown = || usage(format!("unknown issue code {code:?} (see `lacquer validate --list-rules`)"));
    if !code.contains(':') {
        return Err(unknown());
    }
    let validators = usd().map_err(|why| {
        CliError::Tool(format!(
            "{code:?} looks like a UsdValidation identifier, which only usd-core can explain, and the USD bridge cannot run: {why}"
        ))
    })?;
    let found = validators.iter().find(|v| v.name == code).map(|v| (v, None)).or_else(|| {
        validators.iter().find_map(|v| code.strip_prefix(v.name.as_str())?.strip_prefix('.').map(|e| (v, Some(e))))
    });
    let Some((v, error)) = found else { return Err(unknown()) };
    let what = match error {
        None => "a validator usd-core registers".to_string(),
        Some(e) => format!("error {e} of validator {}", v.name),
    };
    Ok(format!(
        "{code} (usd, UsdValidation: {what})\nUsdValidation: {}\n\n{}\n\n{}\nFix: The message names the prim or layer; usdchecker reports the same error.\nSource: {}\n",
        v.name,
        v.doc.trim(),
        validator_help(v),
        USD_VALIDATION_SOURCE
    ))
}

const TURNTABLE_CHECK: &str = "render.turntable";
/// The turntable `--render` draws: small, few frames, one sample a pixel.
const TURNTABLE_SIZE: (u32, u32) = (64, 64);
const TURNTABLE_FRAMES: u32 = 4;

/// `--render`: a small turntable of the asset on the adapter, scanned for pixels that are
/// not finite non-negative numbers and for frames where the depth AOV hits nothing.
fn turntable_check(
    asked: bool,
    renderer: &std::sync::Mutex<Option<Result<lacquer_renderer::Renderer, String>>>,
    path: &Path,
    scene: &lacquer_schema::Scene,
    raw: &mut lacquer_validator::report::RawAsset,
) {
    use lacquer_validator::report::{CheckRun, Issue, Pixel};
    let skip = |raw: &mut lacquer_validator::report::RawAsset, why: String| {
        raw.checks.push(CheckRun { name: TURNTABLE_CHECK.into(), skipped: Some(why.clone()) });
        raw.issues.push(Issue::new(&codes::LQ_CHECK_SKIPPED, TURNTABLE_CHECK, format!("no turntable was rendered: {why}")));
    };
    if !asked {
        raw.checks.push(CheckRun { name: TURNTABLE_CHECK.into(), skipped: Some("opt-in: --render".into()) });
        return;
    }
    let mut guard = renderer.lock().unwrap_or_else(|p| p.into_inner());
    let r = guard.get_or_insert_with(|| {
        let mut r = lacquer_renderer::Renderer::new(None).map_err(|e| e.to_string())?;
        r.set_environment(&lacquer_schema::environment::EnvironmentSource::Studio).map_err(|e| e.to_string())?;
        r.set_aovs(lacquer_renderer::Aovs { depth: true, ..Default::default() });
        Ok(r)
    });
    let r = match r {
        Ok(r) => r,
        Err(why) => return skip(raw, why.clone()),
    };
    let options = lacquer_compiler::CompileOptions { multisampled: false, ..r.compile_options(scene) };
    let rendered = lacquer_compiler::compile_scene(scene, &options)
        .map_err(|e| e.to_string())
        .and_then(|compiled| {
            r.upload_scene_for(scene, &compiled, 1, lacquer_renderer::Aovs { depth: true, ..Default::default() })
                .map_err(|e| e.to_string())
        })
        .and_then(|gpu| {
            let mut frames = Vec::new();
            r.render_turntable(&gpu, TURNTABLE_SIZE, TURNTABLE_FRAMES, 0..=TURNTABLE_FRAMES - 1, |n, f| {
                frames.push((n, f));
                Ok::<(), ()>(())
            })
            .map_err(|e| match e {
                lacquer_renderer::TurntableError::Render(e) => e.to_string(),
                lacquer_renderer::TurntableError::Sink(()) => "the frame sink failed".into(),
            })?;
            Ok(frames)
        });
    let frames = match rendered {
        Ok(frames) => frames,
        // The shader check reports a shader that does not build; this is what is left.
        Err(why) => return skip(raw, format!("{}: the scene did not render: {why}", path.display())),
    };
    raw.checks.push(CheckRun { name: TURNTABLE_CHECK.into(), skipped: None });
    let mut covered = 0usize;
    for (n, frame) in &frames {
        if let Some((x, y)) = frame.first_invalid_texel() {
            raw.issues.push(Issue {
                pixel: Some(Pixel { frame: *n, x, y }),
                ..Issue::new(
                    &codes::RENDER_NAN_PIXELS,
                    TURNTABLE_CHECK,
                    format!(
                        "frame {n} of a {TURNTABLE_FRAMES}-frame {}x{} turntable has {} pixels that are NaN, infinite or negative; the first at ({x}, {y})",
                        frame.width,
                        frame.height,
                        frame.invalid_texels()
                    ),
                )
            });
        }
        covered += frame.aovs.depth.as_ref().map_or(0, |z| z.iter().filter(|d| d.is_finite()).count());
    }
    if covered == 0 {
        raw.issues.push(Issue::new(
            &codes::RENDER_EMPTY_FRAME,
            TURNTABLE_CHECK,
            format!(
                "no pixel of the {TURNTABLE_FRAMES} turntable frames shows the asset (units: {}); a wrong upAxis or metersPerUnit, or nothing drawable",
                scene.units.as_ref().map_or("none given".to_string(), |u| format!("metersPerUnit {}, upAxis {}", u.meters_per_unit, u.up_axis))
            ),
        ));
    }
}

/// Files a folder holds, recursively, in a stable order. Dot-folders are skipped, and
/// `.json` files are taken only when they look like glTF or a native material document.
fn walk(dir: &Path, out: &mut Vec<PathBuf>, seen: &mut BTreeSet<PathBuf>) {
    let Ok(real) = dir.canonicalize() else { return };
    if !seen.insert(real) {
        return; // a link back up the tree
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        out.push(dir.to_path_buf()); // reported as unreadable
        return;
    };
    let mut paths: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    paths.sort();
    for p in paths {
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if p.is_dir() {
            if !name.starts_with('.') {
                walk(&p, out, seen);
            }
            continue;
        }
        let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        if !lacquer_validator::EXTENSIONS.contains(&ext.as_str()) {
            continue;
        }
        if ext == "json" && !looks_like_an_asset(&p) {
            continue;
        }
        out.push(p);
    }
}

fn looks_like_an_asset(path: &Path) -> bool {
    let small = std::fs::metadata(path).is_ok_and(|m| m.len() < 64 << 20);
    let Some(obj) =
        small.then(|| std::fs::read(path).ok()).flatten().and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
    else {
        return false;
    };
    obj.get("asset").is_some() || (obj.get("version").is_some() && obj.get("materials").is_some())
}

/// The URI an input is reported under: relative to the root when inside it.
fn uri_of(path: &Path, root: &Path) -> String {
    let abs = path.canonicalize().unwrap_or_else(|_| path.to_path_buf());
    let rel = abs.strip_prefix(root).map(Path::to_path_buf).unwrap_or_else(|_| path.to_path_buf());
    rel.to_string_lossy().replace('\\', "/")
}

/// Where `--report-dir` puts an asset's report: the URI without any climbing part.
fn report_path(dir: &Path, uri: &str) -> PathBuf {
    let mut p = dir.to_path_buf();
    for part in uri.split('/').filter(|s| !s.is_empty() && *s != "." && *s != "..") {
        p.push(part);
    }
    let name = format!("{}.report.json", p.file_name().and_then(|n| n.to_str()).unwrap_or("asset"));
    p.set_file_name(name);
    p
}

/// Fingerprints of every message in an earlier report (a run's report or one asset's).
fn baseline(path: &Path) -> Result<BTreeSet<String>, CliError> {
    let bad = |e: String| usage(format!("--baseline {}: {e}", path.display()));
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
    let value: serde_json::Value = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
    let assets: Vec<AssetReport> = if value.get("assets").is_some() {
        serde_json::from_value::<Report>(value).map_err(|e| bad(format!("not a lacquer validate report: {e}")))?.assets
    } else {
        vec![serde_json::from_value::<AssetReport>(value).map_err(|e| bad(format!("not a lacquer validate report: {e}")))?]
    };
    Ok(assets.into_iter().flat_map(|a| a.issues.messages.into_iter().map(|m| m.fingerprint)).collect())
}

fn parse_formats(specs: &[String]) -> Result<Vec<(Format, Option<PathBuf>)>, CliError> {
    specs
        .iter()
        .map(|spec| {
            let (name, path) = match spec.split_once('=') {
                Some((n, p)) if !p.is_empty() => (n, Some(PathBuf::from(p))),
                Some((n, _)) => return Err(usage(format!("--format {n}=: the path is empty"))),
                None => (spec.as_str(), None),
            };
            let f = Format::parse(name).ok_or_else(|| usage(format!("--format {name:?} is not {}", Format::NAMES)))?;
            Ok((f, path))
        })
        .collect()
}

/// The configuration in force: the file's, with the command line over it.
fn policy_and_fail_on(args: &ValidateArgs) -> Result<(Policy, FailOn), CliError> {
    let file: Config = match &args.config {
        Some(path) => config::load(path).map_err(usage)?,
        None => {
            let start = args.inputs.first().map(|p| {
                if p.is_dir() {
                    p.clone()
                } else {
                    p.parent().map(Path::to_path_buf).unwrap_or_default()
                }
            });
            let start = start.filter(|p| !p.as_os_str().is_empty()).unwrap_or_else(|| PathBuf::from("."));
            match config::discover(&start).map_err(usage)? {
                Some((path, c)) => {
                    eprintln!("config: {}", path.display());
                    c
                }
                None => Config::default(),
            }
        }
    };
    for code in args.only.iter().chain(&args.ignore) {
        config::check_code(code).map_err(usage)?;
    }
    let mut policy = Policy::default();
    let (only, ignore) = if args.only.is_empty() && args.ignore.is_empty() {
        (file.only, file.ignore)
    } else {
        (args.only.clone(), args.ignore.clone())
    };
    if !only.is_empty() && !ignore.is_empty() {
        return Err(usage("--only and --ignore cannot be combined"));
    }
    policy.only = only.into_iter().collect();
    policy.ignore = ignore.into_iter().collect();
    policy.severity = file.severity.into_iter().collect();
    for s in &args.severities {
        let (code, level) = s.split_once('=').ok_or_else(|| usage(format!("--severity {s:?} is not CODE=LEVEL")))?;
        config::check_code(code).map_err(usage)?;
        let level = Severity::parse(level)
            .ok_or_else(|| usage(format!("--severity {s:?}: {level:?} is not error, warning, info, hint or 0..3")))?;
        policy.severity.insert(code.to_string(), level);
    }
    policy.max_issues = args.max_issues.or(file.max_issues).unwrap_or(0);
    let fail_on = match &args.fail_on {
        Some(s) => {
            FailOn::parse(s).ok_or_else(|| usage(format!("--fail-on {s:?} is not error, warning, info, hint or never")))?
        }
        None => file.fail_on.unwrap_or(FailOn::At(Severity::Error)),
    };
    if let Some(path) = &args.baseline {
        policy.baseline = baseline(path)?;
    }
    Ok((policy, fail_on))
}

pub fn run(args: &ValidateArgs) -> Result<i32, CliError> {
    let formats = parse_formats(&args.formats)?;
    if args.list_rules {
        let json = formats.iter().any(|(f, _)| *f == Format::Json);
        print!("{}", list_rules(json, &usd_validators(args)));
        return Ok(exit::CLEAN);
    }
    if let Some(code) = &args.explain {
        return match explain(code, || usd_validators(args)) {
            Ok(text) => {
                print!("{text}");
                Ok(exit::CLEAN)
            }
            Err(CliError::Tool(why)) => {
                eprintln!("error: {why}");
                Ok(exit::UNREADABLE)
            }
            Err(e) => Err(e),
        };
    }
    let (policy, fail_on) = policy_and_fail_on(args)?;
    let root = match &args.root {
        Some(r) => r.canonicalize().map_err(|e| usage(format!("--root {}: {e}", r.display())))?,
        None => std::env::current_dir().map_err(|e| usage(format!("working directory: {e}")))?,
    };
    let mut inputs = Vec::new();
    let mut seen = BTreeSet::new();
    for p in &args.inputs {
        if p.is_dir() {
            walk(p, &mut inputs, &mut seen);
        } else {
            inputs.push(p.clone());
        }
    }
    // The GPU adapter, opened by the first asset that renders (Err: why there is none).
    let renderer: std::sync::Mutex<Option<Result<lacquer_renderer::Renderer, String>>> = Default::default();
    let turntable = |path: &Path, scene: &lacquer_schema::Scene, raw: &mut lacquer_validator::report::RawAsset| {
        turntable_check(args.render, &renderer, path, scene, raw)
    };
    let opts = lacquer_validator::Options {
        allow_outside: args.input.allow_outside_textures,
        allow_roots: args.input.allow_roots.clone(),
        limits: args.input.limits(),
        no_resources: args.no_resources,
        furnace: args.furnace,
        usd: args.input.import_options().usd,
        usd_variants: lacquer_validator::usd::Variants { all: args.usd_variants == "all", max: args.max_variants },
        scene_check: Some(&turntable),
    };
    let bar = crate::render_cmd::progress_bar(inputs.len() > 1, inputs.len() as u64, "assets");
    let mut assets = Vec::new();
    let mut unreadable = false;
    for path in &inputs {
        let uri = uri_of(path, &root);
        bar.set_message(uri.clone());
        let raw = lacquer_validator::validate(path, &uri, &opts);
        unreadable |= raw.unreadable;
        assets.push(report::finish(raw, &policy));
        bar.inc(1);
    }
    bar.finish_and_clear();
    let failed = assets.iter().filter(|a| report::worst(&a.issues).is_some_and(|s| fail_on.fails(s))).count() as u64;
    let exit_code = if unreadable {
        exit::UNREADABLE
    } else if failed > 0 {
        exit::FINDINGS
    } else {
        exit::CLEAN
    };
    let sum = |f: fn(&AssetReport) -> u64| assets.iter().map(f).sum::<u64>();
    let summary = Summary {
        assets: assets.len() as u64,
        failed,
        num_errors: sum(|a| a.issues.num_errors),
        num_warnings: sum(|a| a.issues.num_warnings),
        num_infos: sum(|a| a.issues.num_infos),
        num_hints: sum(|a| a.issues.num_hints),
        fail_on: fail_on.name().to_string(),
        exit_code,
    };
    let report = Report {
        report_version: report::REPORT_VERSION.into(),
        validator_name: "lacquer".into(),
        validator_version: lacquer_validator::VERSION.into(),
        summary,
        assets,
    };
    if let Some(dir) = &args.report_dir {
        for a in &report.assets {
            let path = report_path(dir, &a.uri);
            if let Some(parent) = path.parent() {
                std::fs::create_dir_all(parent).map_err(|e| crate::error::output_error(parent, e))?;
            }
            let mut text = serde_json::to_string_pretty(a).expect("plain data");
            text.push('\n');
            write_atomic(&path, text.as_bytes())?;
        }
    }
    let root_uri = format!("file://{}/", root.display());
    let human_elsewhere = formats.iter().any(|(f, _)| *f == Format::Human);
    for (format, path) in &formats {
        let text = format.write(&report, Some(&root_uri));
        match path {
            Some(p) => write_atomic(p, text.as_bytes())?,
            None => {
                let mut out = std::io::stdout().lock();
                out.write_all(text.as_bytes())
                    .and_then(|_| out.flush())
                    .map_err(|e| CliError::Output(format!("stdout: {e}")))?;
            }
        }
    }
    if !human_elsewhere {
        eprint!("{}", Format::Human.write(&report, None));
    }
    Ok(exit_code)
}
