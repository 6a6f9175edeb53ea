//! `lacquer validate`: everything wrong with an asset, in the file's own terms and in the
//! layered model's, as one [`report::Report`] that every output format reads.
//!
//! Stages, each a small set of checks over what that stage already produces:
//! - glTF spec layer ([`gltf`]): the GLB container, the JSON, the schema and references,
//!   extensions, the node hierarchy, buffers, views and accessor data, on the raw bytes;
//! - the importer ([`import`]): its refusal, or its diagnostics mapped onto the code table;
//! - USD ([`usd`]): every validator usd-core registers (UsdValidation, in the bridge) and
//!   Lacquer's own USD checks;
//! - material and texture plausibility on the imported scene ([`model`]), and renderability
//!   through [`Options::scene_check`], a callback the CLI supplies (this crate does not
//!   depend on the renderer).
//!
//! Every asset's checks run under `catch_unwind`: a crash is `LQ_INTERNAL_ERROR` for that
//! asset and the other inputs still run.

pub mod config;
pub mod format;
mod gltf;
mod import;
pub mod model;
pub mod render;
pub mod report;
pub mod spans;
pub mod usd;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use lacquer_importer::{ImportOptions, UsdOptions};
use lacquer_schema::codes;
use lacquer_schema::Scene;

use report::{CheckRun, Issue, RawAsset};

/// The validator's version (the report's `validatorVersion`).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// A check over the imported scene, run after the importer (the CLI's turntable): it
/// records itself in the asset's checks and issues.
pub type SceneCheck<'a> = dyn Fn(&Path, &Scene, &mut RawAsset) + Sync + 'a;

/// How to validate.
#[derive(Default)]
pub struct Options<'a> {
    /// Follow buffer and image URIs anywhere (`--allow-outside-textures`).
    pub allow_outside: bool,
    /// Folders besides the asset's own whose files it may name (`--allow-root`).
    pub allow_roots: Vec<std::path::PathBuf>,
    /// The importer's limits (`--max-buffer-bytes` and the others).
    pub limits: lacquer_schema::limits::Limits,
    /// false: no buffer or image is read (a fast structural pass).
    pub no_resources: bool,
    /// Run the white furnace of every material (opt-in: the reference renderer's cost).
    pub furnace: bool,
    pub usd: UsdOptions,
    /// `--usd-variants all` and `--max-variants`.
    pub usd_variants: usd::Variants,
    pub scene_check: Option<&'a SceneCheck<'a>>,
}

/// The file formats `validate` reads, by extension.
pub const EXTENSIONS: &[&str] = &["gltf", "glb", "usd", "usda", "usdc", "usdz", "json"];

fn mime_type(path: &Path, bytes: Option<&[u8]>) -> &'static str {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if bytes.is_some_and(|b| b.starts_with(b"glTF")) {
        return "model/gltf-binary";
    }
    match ext.as_str() {
        "gltf" => "model/gltf+json",
        "glb" => "model/gltf-binary",
        "usda" => "model/vnd.usda",
        "usd" | "usdc" => "model/vnd.usd",
        "usdz" => "model/vnd.usdz+zip",
        "json" => "application/json",
        _ => "application/octet-stream",
    }
}

/// Validates one asset. `uri` names it in the report. Never panics.
pub fn validate(path: &Path, uri: &str, opts: &Options) -> RawAsset {
    match catch_unwind(AssertUnwindSafe(|| validate_unguarded(path, uri, opts))) {
        Ok(raw) => raw,
        Err(payload) => {
            let why = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            RawAsset {
                uri: uri.to_string(),
                mime_type: mime_type(path, None).to_string(),
                issues: vec![Issue::new(&codes::LQ_INTERNAL_ERROR, "validate", format!("{uri}: a check crashed: {why}"))],
                unreadable: true,
                ..Default::default()
            }
        }
    }
}

fn validate_unguarded(path: &Path, uri: &str, opts: &Options) -> RawAsset {
    let mut raw = RawAsset { uri: uri.to_string(), mime_type: mime_type(path, None).to_string(), ..Default::default() };
    let import_opts = ImportOptions {
        geometry: !opts.no_resources,
        allow_outside_textures: opts.allow_outside,
        allow_roots: opts.allow_roots.clone(),
        limits: opts.limits,
        usd: opts.usd.clone(),
        ..Default::default()
    };
    let usd = lacquer_importer::usd::is_usd_path(path);
    let mut checked = false;
    let mut scene = if usd {
        // The import's request to the bridge first (its layers stay loaded there), then
        // UsdValidation's, queued behind it from another thread: the bridge validates while
        // this thread reads the import's meshes and textures and checks the scene. The
        // report keeps the order: UsdValidation's findings, the importer's, the scene's.
        let before = lacquer_importer::usd::requests_taken();
        let imported_done = std::sync::atomic::AtomicBool::new(false);
        let mut imported = RawAsset::default();
        let mut checks = RawAsset::default();
        let (outcome, validation, scene) = std::thread::scope(|s| {
            let validation = s.spawn(|| {
                // Until the import has taken the bridge (or ended without it).
                while lacquer_importer::usd::requests_taken() == before
                    && !imported_done.load(std::sync::atomic::Ordering::SeqCst)
                {
                    std::thread::sleep(std::time::Duration::from_millis(1));
                }
                let mut v = RawAsset::default();
                (usd::run(path, &import_opts, opts.usd_variants, &mut v), v)
            });
            let mut scene = import::run(path, &import_opts, true, false, &mut imported);
            imported_done.store(true, std::sync::atomic::Ordering::SeqCst);
            if let Some(scene) = scene.as_mut() {
                model::run(scene, usd, opts.furnace, &mut checks);
                render::shaders(scene, usd, &mut checks);
            }
            let (outcome, validation) = validation.join().unwrap_or_else(|p| std::panic::resume_unwind(p));
            (outcome, validation, scene)
        });
        checked = true;
        if outcome.validated {
            // UsdValidation's CompositionErrorTest reports each composition error already.
            imported.issues.retain(|i| i.source.as_ref().is_none_or(|s| s.code.as_deref() != Some("composition-error")));
        }
        // The explored variants through the import and the material checks, after the
        // stage's own selection's (findings that one has are not repeated).
        let mut variants = RawAsset::default();
        if !outcome.explored.is_empty() {
            let own: Vec<Issue> = imported.issues.iter().chain(&checks.issues).cloned().collect();
            usd::variant_models(path, &import_opts, opts.furnace, &outcome.explored, &own, &mut variants);
        }
        for part in [
            validation,
            RawAsset { checks: vec![CheckRun { name: import::CHECK.into(), skipped: None }], ..Default::default() },
            imported,
            checks,
            variants,
        ] {
            raw.issues.extend(part.issues);
            raw.checks.extend(part.checks);
            raw.unreadable |= part.unreadable;
        }
        scene
    } else {
        let bytes = match lacquer_importer::access::read_named(path, u64::MAX, "") {
            Ok(b) => b,
            Err(e) => {
                raw.issues.push(Issue {
                    pointer: Some(String::new()),
                    ..Issue::new(&codes::IO_ERROR, "read", format!("{uri}: cannot read: {e}"))
                });
                raw.unreadable = true;
                return raw;
            }
        };
        raw.mime_type = mime_type(path, Some(&bytes)).to_string();
        let glb = raw.mime_type == "model/gltf-binary";
        let (parsed, bin) = gltf::parse(&bytes, glb, &mut raw);
        match parsed {
            gltf::Parsed::Broken => {
                raw.checks
                    .push(CheckRun { name: import::CHECK.into(), skipped: Some("the document could not be read".into()) });
                None
            }
            gltf::Parsed::Native => {
                raw.mime_type = "application/vnd.lacquer.material+json".into();
                raw.checks.push(CheckRun { name: import::CHECK.into(), skipped: None });
                import::run(path, &import_opts, false, false, &mut raw)
            }
            gltf::Parsed::Gltf(root) => {
                if raw.mime_type == "application/json" {
                    raw.mime_type = "model/gltf+json".into();
                }
                let base_dir = match path.parent() {
                    Some(p) if !p.as_os_str().is_empty() => p,
                    _ => Path::new("."),
                };
                let place = gltf::data::Place {
                    base_dir,
                    policy: lacquer_importer::access::Policy::for_asset(path, &import_opts),
                    special: Default::default(),
                };
                gltf::check(&root, bin, &place, !opts.no_resources, &mut raw);
                raw.checks.push(CheckRun { name: import::CHECK.into(), skipped: None });
                // A URI naming a FIFO or a device: the importer reads no resources.
                let import_opts = ImportOptions { geometry: import_opts.geometry && !place.special.get(), ..import_opts };
                import::run(path, &import_opts, false, true, &mut raw)
            }
        }
    };
    if let Some(scene) = scene.as_mut().filter(|_| !checked) {
        model::run(scene, usd, opts.furnace, &mut raw);
        render::shaders(scene, usd, &mut raw);
    }
    if let (Some(check), Some(scene)) = (opts.scene_check, scene.as_ref()) {
        check(path, scene, &mut raw);
    }
    raw
}
