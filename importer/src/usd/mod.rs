//! USD stages (.usd, .usda, .usdc, .usdz) through Pixar's usd-core, run by a Python bridge
//! (`importer/usd_bridge/lacquer_usd_bridge.py`, embedded) that serves a whole batch:
//! one process per importing process, restarted if it dies. The bridge composes the stage
//! (references, payloads, variants, instancing) and sends the meshes' arrays as binary;
//! triangulation, primvar flattening, transforms and material mapping happen here.

pub mod client;
pub(crate) mod materials;
pub(crate) mod mesh;

use std::collections::HashMap;
use std::path::Path;
use std::sync::Mutex;

use glam::{Mat4, Vec3};
use lacquer_schema::{Camera, Instance, Light, LightKind, Scene, Severity, Texture};
use serde_json::{json, Value};

use crate::{Ctx, ImportError, ImportOptions, UsdOptions};
use client::{Blob, Bridge, BridgeFailure, BridgeOptions};

/// The extensions routed to USD (a MaterialX document is read by the same bridge).
pub const USD_EXTENSIONS: &[&str] = &["usd", "usda", "usdc", "usdz", "mtlx"];

/// Is `path` a USD stage (by extension)?
pub fn is_usd_path(path: &Path) -> bool {
    path.extension().and_then(|e| e.to_str()).is_some_and(|e| USD_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

static BRIDGE: Mutex<Option<Bridge>> = Mutex::new(None);

/// Requests that have taken the shared bridge (see [`requests_taken`]).
static TAKEN: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// How many requests have taken the shared bridge so far: a caller that wants its request
/// to follow another's (queued on the bridge while the first one's response is still being
/// read here) waits for this to move.
pub fn requests_taken() -> u64 {
    TAKEN.load(std::sync::atomic::Ordering::SeqCst)
}

fn failure(file: &str, f: BridgeFailure) -> ImportError {
    match f {
        BridgeFailure::ToolMissing(problem) => ImportError::UsdToolMissing { file: file.to_string(), problem },
        BridgeFailure::Bridge(problem) => ImportError::UsdBridge { file: file.to_string(), problem },
        BridgeFailure::Stage { kind, message } => match kind.as_str() {
            "stage" | "variant" => ImportError::UsdStage { file: file.to_string(), problem: message },
            // The MaterialX package is missing: the message names the pip command.
            "no-materialx" => ImportError::UsdToolMissing { file: file.to_string(), problem: message },
            // A layer the access policy refuses: {"what", "uri", "problem"} (the bridge's check_layer_closure).
            "refused" => match serde_json::from_str::<Value>(&message) {
                Ok(v) => {
                    let s = |k: &str| v.get(k).and_then(Value::as_str).unwrap_or("").to_string();
                    ImportError::Refused { file: file.to_string(), what: s("what"), uri: s("uri"), problem: s("problem") }
                }
                Err(_) => ImportError::UsdBridge { file: file.to_string(), problem: message },
            },
            _ => ImportError::UsdBridge { file: file.to_string(), problem: message },
        },
    }
}

fn bridge_options(opts: &UsdOptions) -> BridgeOptions {
    BridgeOptions { handshake_timeout: opts.handshake_timeout, ..Default::default() }
}

/// Sends one request to the shared bridge, starting it when needed. A bridge that failed
/// (crash, timeout, broken frame) is dropped, so the next request starts a fresh one.
pub fn bridge_request(file: &str, req: &Value, opts: &UsdOptions) -> Result<(Value, Blob), ImportError> {
    let mut guard = BRIDGE.lock().unwrap_or_else(|p| p.into_inner());
    TAKEN.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    if guard.as_mut().is_some_and(|b| !b.alive()) {
        *guard = None;
    }
    if guard.is_none() {
        *guard = Some(Bridge::start(&bridge_options(opts)).map_err(|f| failure(file, f))?);
    }
    let bridge = guard.as_mut().expect("started above");
    match bridge.request(req, opts.timeout) {
        Ok(r) => Ok(r),
        Err(f @ BridgeFailure::Stage { .. }) => Err(failure(file, f)),
        Err(f) => {
            *guard = None;
            Err(failure(file, f))
        }
    }
}

/// The shared bridge's process id, starting it when needed (tests kill it).
pub fn bridge_pid() -> Result<u32, ImportError> {
    let mut guard = BRIDGE.lock().unwrap_or_else(|p| p.into_inner());
    if guard.as_mut().is_none_or(|b| !b.alive()) {
        *guard = Some(Bridge::start(&BridgeOptions::default()).map_err(|f| failure("(bridge)", f))?);
    }
    Ok(guard.as_ref().expect("started").pid())
}

/// Stops the shared bridge (the next request starts a new one).
pub fn stop_bridge() {
    *BRIDGE.lock().unwrap_or_else(|p| p.into_inner()) = None;
}

/// Ends every bridge of this process and removes its temporary folder: what a program
/// calls before it exits (statics are never dropped), and what a signal handler calls.
/// Never blocks: a bridge busy with a request on another thread has its process group
/// killed instead of being asked to quit.
pub fn shutdown() {
    match BRIDGE.try_lock() {
        Ok(mut guard) => *guard = None,
        Err(std::sync::TryLockError::Poisoned(p)) => *p.into_inner() = None,
        Err(std::sync::TryLockError::WouldBlock) => {}
    }
    client::kill_all();
}

/// Decodes PNG / JPEG / HDR / TGA through the image crate (an 8-bit image keeps its codes),
/// EXR through the exr crate, under the asset's limits: refused over one of them, or not
/// decodable.
pub(crate) fn decode_image(
    ctx: &Ctx,
    bytes: &[u8],
    what: &str,
) -> Result<crate::textures::Image, crate::textures::DecodeError> {
    let budget = |w, h, b| crate::textures::charge_texture(ctx, w, h, b);
    decode(bytes, what, true, &ctx.opts.limits, &budget)
}

/// Decodes a texture file's bytes as USD textures are: EXR (by its magic number) through the
/// exr crate; TGA, which has no magic number, by `name`'s extension; PNG, JPEG and HDR through
/// the image crate. Every header's size is checked against the default `Limits` before a
/// pixel is decoded. Gives width, height and the RGBA stored values.
pub fn decode_texture(bytes: &[u8], name: &str) -> Result<(u32, u32, Vec<[f32; 4]>), String> {
    decode(bytes, name, false, &lacquer_schema::limits::Limits::DEFAULT, &|_, _, _| Ok(()))
        .map(|i| {
            let d = i.to_float();
            (d.width, d.height, d.pixels)
        })
        .map_err(|e| e.to_string())
}

fn decode(
    bytes: &[u8],
    what: &str,
    keep_8bit: bool,
    limits: &lacquer_schema::limits::Limits,
    budget: crate::textures::Budget,
) -> Result<crate::textures::Image, crate::textures::DecodeError> {
    use crate::textures::{decode_raster, decode_texture_raster, Image};
    if bytes.starts_with(&[0x76, 0x2f, 0x31, 0x01]) {
        return crate::textures::decode_exr_within(bytes, limits, budget).map(Image::Float);
    }
    let name = what.trim_end_matches(']');
    let name = name.rsplit(['[', '/']).next().unwrap_or(name);
    let format = match image::ImageFormat::from_path(name) {
        Ok(format) if image::guess_format(bytes).is_err() => Some(format),
        _ => None,
    };
    if keep_8bit {
        decode_texture_raster(bytes, format, limits, budget)
    } else {
        decode_raster(bytes, format, limits, budget).map(Image::Float)
    }
}

/// The response's arrays, checked against the blob.
struct Arrays<'b> {
    blob: &'b [u8],
    list: Vec<(String, usize, usize)>,
}

impl<'b> Arrays<'b> {
    fn new(header: &Value, blob: &'b [u8]) -> Result<Self, String> {
        let mut list = Vec::new();
        for (i, a) in header.get("arrays").and_then(Value::as_array).into_iter().flatten().enumerate() {
            let dtype = a.get("dtype").and_then(Value::as_str).unwrap_or("").to_string();
            let offset = a.get("offset").and_then(Value::as_u64).unwrap_or(u64::MAX) as usize;
            let count = a.get("count").and_then(Value::as_u64).unwrap_or(u64::MAX) as usize;
            let size = match dtype.as_str() {
                "f32" | "i32" => 4,
                "u8" => 1,
                _ => return Err(format!("array {i} has dtype {dtype:?}")),
            };
            let end = count.checked_mul(size).and_then(|n| n.checked_add(offset));
            if end.is_none_or(|e| e > blob.len()) {
                return Err(format!("array {i} ({count} x {dtype} at {offset}) overruns the {}-byte blob", blob.len()));
            }
            list.push((dtype, offset, count));
        }
        Ok(Arrays { blob, list })
    }

    fn bytes(&self, v: Option<&Value>, dtype: &str) -> Result<Option<&'b [u8]>, String> {
        let Some(i) = v.and_then(Value::as_u64) else { return Ok(None) };
        let (dt, off, count) = self.list.get(i as usize).ok_or_else(|| format!("array {i} does not exist"))?;
        if dt != dtype {
            return Err(format!("array {i} is {dt}, expected {dtype}"));
        }
        let size = if dtype == "u8" { 1 } else { 4 };
        Ok(Some(&self.blob[*off..*off + count * size]))
    }

    fn f32s<const K: usize>(&self, v: Option<&Value>) -> Result<Option<Vec<[f32; K]>>, String> {
        let Some(b) = self.bytes(v, "f32")? else { return Ok(None) };
        if b.len() % (4 * K) != 0 {
            return Err(format!("an array of {} floats is not a multiple of {K}", b.len() / 4));
        }
        Ok(Some(
            b.chunks_exact(4 * K)
                .map(|c| std::array::from_fn(|k| f32::from_le_bytes([c[4 * k], c[4 * k + 1], c[4 * k + 2], c[4 * k + 3]])))
                .collect(),
        ))
    }

    fn i32s(&self, v: Option<&Value>) -> Result<Option<Vec<i32>>, String> {
        Ok(self.bytes(v, "i32")?.map(|b| b.chunks_exact(4).map(|c| i32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()))
    }
}

fn matrix(v: &Value) -> Option<Mat4> {
    let a = v.as_array()?;
    if a.len() != 16 {
        return None;
    }
    let mut m = [0.0f32; 16];
    for (o, x) in m.iter_mut().zip(a) {
        *o = x.as_f64()? as f32;
    }
    // USD's row-vector matrices, row by row, are glam's column-major columns.
    let m = Mat4::from_cols_array(&m);
    m.is_finite().then_some(m)
}

/// Where a finding is: a prim or property path on the composed stage, the layer of the
/// prim's strongest spec (or a layer alone), and the prim's path in that layer.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct UsdFindingSite {
    pub path: Option<String>,
    pub layer: Option<String>,
    /// The path of the strongest spec in `layer` (differs from `path` under a reference or
    /// in a variant: `/Root{look=red}Ball`).
    pub spec_path: Option<String>,
}

/// One finding of usd-core's UsdValidation (`UsdValidationError`), as the bridge reports it.
#[derive(Clone, Debug)]
pub struct UsdValidationError {
    /// `validator:Name.ErrorName`, verbatim (`usdValidation:StageMetadataChecker.MissingDefaultPrim`).
    pub identifier: String,
    /// The validator's name (`usdValidation:StageMetadataChecker`) and its documentation.
    pub validator: String,
    pub doc: String,
    /// UsdValidationErrorType: Error, Warn, Info, None as error, warning, info, hint.
    pub severity: Severity,
    pub message: String,
    pub sites: Vec<UsdFindingSite>,
}

/// A finding of Lacquer's own USD checks (the bridge's `lacquer_checks`).
#[derive(Clone, Debug)]
pub struct UsdCheckFinding {
    /// `gprim-unbound` or `primvar-missing`.
    pub kind: String,
    pub message: String,
    pub site: UsdFindingSite,
}

/// What one variant selection found that the authored selection does not.
#[derive(Clone, Debug, Default)]
pub struct VariantFindings {
    /// The prim holding the variant set, the set, the variant validated and the set's
    /// selection on the stage (empty: none).
    pub prim: String,
    pub set: String,
    pub variant: String,
    pub selected: String,
    pub errors: Vec<UsdValidationError>,
    pub lacquer: Vec<UsdCheckFinding>,
}

/// `explore_variants`: the variants validated besides the stage's own selection.
#[derive(Clone, Debug, Default)]
pub struct VariantExploration {
    /// Variant sets found on the default prim's tree.
    pub sets: usize,
    /// Variants other than the selected ones, and how many of them were validated.
    pub total: usize,
    pub explored: usize,
    /// Those the cap left out: (prim, set, variant).
    pub skipped: Vec<(String, String, String)>,
    pub results: Vec<VariantFindings>,
}

/// What `validate_stage` found.
#[derive(Clone, Debug, Default)]
pub struct StageValidation {
    /// The names of the validators that ran (every one usd-core registers).
    pub validators: Vec<String>,
    pub errors: Vec<UsdValidationError>,
    pub lacquer: Vec<UsdCheckFinding>,
    /// With `explore_variants`: every other variant's findings.
    pub variants: Option<VariantExploration>,
}

fn severity_of(name: &str) -> Severity {
    match name {
        "error" => Severity::Error,
        "info" => Severity::Info,
        "hint" => Severity::Hint,
        _ => Severity::Warning,
    }
}

fn text_of(v: &Value, k: &str) -> String {
    v.get(k).and_then(Value::as_str).unwrap_or("").to_string()
}

fn opt_text(v: Option<&Value>) -> Option<String> {
    v.and_then(Value::as_str).map(str::to_string)
}

fn items<'a>(v: &'a Value, k: &str) -> impl Iterator<Item = &'a Value> {
    v.get(k).and_then(Value::as_array).into_iter().flatten()
}

fn validation_errors(v: &Value) -> Vec<UsdValidationError> {
    items(v, "errors")
        .map(|e| UsdValidationError {
            identifier: text_of(e, "identifier"),
            validator: text_of(e, "validator"),
            doc: text_of(e, "doc"),
            severity: severity_of(&text_of(e, "severity")),
            message: text_of(e, "message"),
            sites: items(e, "sites")
                .map(|s| UsdFindingSite { path: opt_text(s.get(0)), layer: opt_text(s.get(1)), spec_path: opt_text(s.get(2)) })
                .collect(),
        })
        .collect()
}

fn check_findings(v: &Value) -> Vec<UsdCheckFinding> {
    items(v, "lacquer")
        .map(|f| UsdCheckFinding {
            kind: opt_text(f.get(0)).unwrap_or_default(),
            message: opt_text(f.get(3)).unwrap_or_default(),
            site: UsdFindingSite { path: opt_text(f.get(1)), layer: opt_text(f.get(2)), spec_path: opt_text(f.get(4)) },
        })
        .collect()
}

/// Runs every validator usd-core registers (UsdValidation) and Lacquer's own USD checks on
/// the stage, in the shared bridge (one process per batch), under the same file-access
/// policy and variant selections as [`crate::load`]. `explore_variants`: also every other
/// variant of the variant sets on the default prim's tree, at most this many.
pub fn validate_stage(
    path: &Path,
    opts: &ImportOptions,
    explore_variants: Option<usize>,
) -> Result<StageValidation, ImportError> {
    let file = path.display().to_string();
    let abs = crate::access::Policy::everywhere().check(path).map_err(|r| ImportError::from_named(&file, "the asset", r))?;
    let base_dir = abs.parent().map_or_else(|| Path::new(".").to_path_buf(), Path::to_path_buf);
    let access = crate::access::Policy::new(&base_dir, &opts.allow_roots, opts.allow_outside_textures);
    let mut req = json!({
        "op": "validate",
        "path": abs.display().to_string(),
        "variants": opts.usd.variants.iter().map(|(s, v)| json!([s, v])).collect::<Vec<_>>(),
        "roots": access.roots().map(|r| r.iter().map(|p| p.display().to_string()).collect::<Vec<_>>()),
    });
    if let Some(cap) = explore_variants {
        req["explore_variants"] = json!(cap);
    }
    let (header, _) = bridge_request(&file, &req, &opts.usd)?;
    let variants = header.get("variants").map(|v| {
        let n = |k: &str| v.get(k).and_then(Value::as_u64).unwrap_or(0) as usize;
        VariantExploration {
            sets: n("sets"),
            total: n("total"),
            explored: n("explored"),
            skipped: items(v, "skipped")
                .map(|s| {
                    (
                        opt_text(s.get(0)).unwrap_or_default(),
                        opt_text(s.get(1)).unwrap_or_default(),
                        opt_text(s.get(2)).unwrap_or_default(),
                    )
                })
                .collect(),
            results: items(v, "results")
                .map(|r| VariantFindings {
                    prim: text_of(r, "prim"),
                    set: text_of(r, "set"),
                    variant: text_of(r, "variant"),
                    selected: text_of(r, "selected"),
                    errors: validation_errors(r),
                    lacquer: check_findings(r),
                })
                .collect(),
        }
    });
    Ok(StageValidation {
        validators: items(&header, "validators").filter_map(|v| v.as_str().map(str::to_string)).collect(),
        errors: validation_errors(&header),
        lacquer: check_findings(&header),
        variants,
    })
}

/// One validator usd-core registers (UsdValidation's `ValidatorMetadata`).
#[derive(Clone, Debug, Default)]
pub struct UsdValidatorInfo {
    /// `usdGeomValidators:StageMetadataChecker`: its errors' identifiers are this, a dot and
    /// the error's name.
    pub name: String,
    pub doc: String,
    pub keywords: Vec<String>,
    /// The schema types it runs on (none: the stage or every prim).
    pub schema_types: Vec<String>,
}

/// The validators usd-core registers, asked of the shared bridge without a stage (what
/// `--list-rules` and `--explain` show).
pub fn list_validators(opts: &UsdOptions) -> Result<Vec<UsdValidatorInfo>, ImportError> {
    let (header, _) = bridge_request("(UsdValidation registry)", &json!({ "op": "validators" }), opts)?;
    let strings = |v: &Value, k: &str| -> Vec<String> { items(v, k).filter_map(|s| opt_text(Some(s))).collect() };
    Ok(items(&header, "validators")
        .map(|v| UsdValidatorInfo {
            name: text_of(v, "name"),
            doc: text_of(v, "doc"),
            keywords: strings(v, "keywords"),
            schema_types: strings(v, "schemaTypes"),
        })
        .filter(|v| !v.name.is_empty())
        .collect())
}

/// Imports a USD stage.
pub(crate) fn import(path: &Path, opts: &ImportOptions) -> Result<Scene, ImportError> {
    let usd_opts = &opts.usd;
    let file = path.display().to_string();
    // The stage itself: a regular file (the same rule and errors as for glTF), before the bridge.
    let abs = crate::access::Policy::everywhere().check(path).map_err(|r| ImportError::from_named(&file, "the asset", r))?;
    let base_dir = abs.parent().map_or_else(|| Path::new(".").to_path_buf(), Path::to_path_buf);
    let access = crate::access::Policy::new(&base_dir, &opts.allow_roots, opts.allow_outside_textures);
    let req = json!({
        "op": "import",
        "path": abs.display().to_string(),
        "variants": usd_opts.variants.iter().map(|(s, v)| json!([s, v])).collect::<Vec<_>>(),
        "geometry": opts.geometry,
        // The bridge checks every layer against these before composing (the same rule).
        "roots": access.roots().map(|r| r.iter().map(|p| p.display().to_string()).collect::<Vec<_>>()),
    });
    let (header, blob) = bridge_request(&file, &req, usd_opts)?;
    let mut ctx = Ctx {
        file: file.clone(),
        base_dir: &base_dir,
        opts,
        access,
        texture_bytes: Default::default(),
        diagnostics: Vec::new(),
        texture_slots: HashMap::new(),
        texture_order: Vec::new(),
        mesh_quantization: false,
    };
    let bad =
        |problem: String| ImportError::UsdBridge { file: file.clone(), problem: format!("malformed response: {problem}") };
    let arrays = Arrays::new(&header, blob.bytes()).map_err(bad)?;

    for d in header.get("diagnostics").and_then(Value::as_array).into_iter().flatten() {
        let s = |i: usize| d.get(i).and_then(Value::as_str).unwrap_or("").to_string();
        let severity = match s(0).as_str() {
            "info" => Severity::Info,
            "error" => Severity::Error,
            _ => Severity::Warning,
        };
        ctx.diag(severity, &s(1), s(2), s(3));
    }

    // Stage metadata: Y up, metres.
    let mpu =
        header.get("meters_per_unit").and_then(Value::as_f64).filter(|m| m.is_finite() && *m > 0.0).unwrap_or(0.01) as f32;
    let up = header.get("up_axis").and_then(Value::as_str).unwrap_or("Y");
    let rotate = match up {
        "Z" => Mat4::from_rotation_x(-std::f32::consts::FRAC_PI_2),
        _ => Mat4::IDENTITY,
    };
    let root = Mat4::from_scale(Vec3::splat(mpu)) * rotate;

    let mut package_files = HashMap::new();
    if let Some(obj) = header.get("package_files").and_then(Value::as_object) {
        for (k, v) in obj {
            if let Some(b) = arrays.bytes(Some(v), "u8").map_err(bad)? {
                package_files.insert(k.clone(), b);
            }
        }
    }
    let mut shading = materials::Shading {
        slot_of: HashMap::new(),
        slots: Vec::new(),
        decoded: HashMap::new(),
        package_files,
        meters_per_unit: mpu,
        uv_sets: HashMap::new(),
        current: 0,
        display_color: Default::default(),
        refused: None,
    };
    let units = Some(lacquer_schema::Units { meters_per_unit: mpu, up_axis: if up == "Z" { "Z" } else { "Y" }.into() });
    let mut scene = Scene { source: file.clone(), units, ..Default::default() };
    for (i, desc) in header.get("materials").and_then(Value::as_array).into_iter().flatten().enumerate() {
        shading.current = i;
        let mut mapper = materials::Mapper { ctx: &mut ctx, sh: &mut shading };
        let (material, origins) = materials::map_material(&mut mapper, desc, i)?;
        scene.materials.push(mapper.ctx.sanitized(material, &origins));
    }
    if let Some(e) = shading.refused.take() {
        return Err(e);
    }
    if opts.geometry && path.extension().is_some_and(|e| e.eq_ignore_ascii_case("mtlx")) {
        // A MaterialX document alone: its materials on preview spheres, as a native document's.
        let materials = scene.materials.clone();
        crate::native::preview_spheres(&mut ctx, &materials, &mut scene);
    }

    if opts.geometry {
        let mut tinted = HashMap::new();
        for mesh in header.get("meshes").and_then(Value::as_array).into_iter().flatten() {
            let first = scene.meshes.len();
            read_mesh(&mut ctx, &arrays, mesh, root, &shading.uv_sets, &mut scene).map_err(bad)?;
            // A material that reads displayColor: this mesh's copy, with its colour.
            let color = mesh.get("display_color").and_then(|c| {
                let a: Vec<f32> = c.as_array()?.iter().filter_map(Value::as_f64).map(|x| x as f32).collect();
                (a.len() == 3 && a.iter().all(|x| x.is_finite())).then(|| [a[0], a[1], a[2]].map(|x| x.clamp(0.0, 1.0)))
            });
            for m in &mut scene.meshes[first..] {
                let (Some(mi), Some(c)) = (m.material, color) else { continue };
                if !shading.display_color.contains(&mi) {
                    continue;
                }
                let key = (mi, c.map(f32::to_bits));
                let copy = *tinted.entry(key).or_insert_with(|| {
                    let mut mat = scene.materials[mi].clone();
                    if let Some(base) = mat.layers.last_mut() {
                        base.medium.albedo = lacquer_schema::Param::Constant(c);
                    }
                    scene.materials.push(mat);
                    scene.materials.len() - 1
                });
                m.material = Some(copy);
            }
        }
        for light in header.get("lights").and_then(Value::as_array).into_iter().flatten() {
            read_light(&mut ctx, light, root, &shading.package_files, &mut scene)?;
        }
        for cam in header.get("cameras").and_then(Value::as_array).into_iter().flatten() {
            read_camera(&mut ctx, cam, root, mpu, &mut scene);
        }
        // The dome light's texture under the same policy as every other file the stage names.
        if let Some(lacquer_schema::environment::AssetEnvironment {
            texture: Some(lacquer_schema::environment::EnvironmentImage::File(env)),
            ..
        }) = scene.environment.as_mut()
        {
            match ctx.access.check(env) {
                Ok(resolved) => *env = resolved,
                Err(crate::access::Refusal::Io { .. }) => {}
                Err(r) => {
                    return Err(ImportError::from_refusal(&file, "the dome light's texture", &env.display().to_string(), r))
                }
            }
        }
    }
    scene.textures = shading.slots.into_iter().map(|s| Texture { info: s.info, pixels: s.pixels }).collect();
    scene.diagnostics = std::mem::take(&mut ctx.diagnostics);
    Ok(scene)
}

fn read_mesh(
    ctx: &mut Ctx,
    arrays: &Arrays,
    mesh: &Value,
    root: Mat4,
    uv_sets: &HashMap<String, u32>,
    scene: &mut Scene,
) -> Result<(), String> {
    let path = mesh.get("path").and_then(Value::as_str).unwrap_or("").to_string();
    let name = mesh.get("name").and_then(Value::as_str).unwrap_or("mesh").to_string();
    let interp = |pv: &Value| pv.get("interpolation").and_then(Value::as_str).and_then(mesh::Interp::parse);
    // The topology's arrays on a second thread while this one reads the primvars'.
    type Pv<const K: usize> = (mesh::Interp, Vec<[f32; K]>, Option<Vec<i32>>);
    type Primvars = (Option<Pv<3>>, Vec<(String, Pv<2>)>);
    let (topology, primvars) = std::thread::scope(|scope| {
        let topology = scope.spawn(|| -> Result<_, String> {
            Ok((
                arrays.f32s::<3>(mesh.get("points"))?.unwrap_or_default(),
                arrays.i32s(mesh.get("face_counts"))?.unwrap_or_default(),
                arrays.i32s(mesh.get("face_indices"))?.unwrap_or_default(),
            ))
        });
        let primvars = (|| -> Result<Primvars, String> {
            let normal_data = match mesh.get("normals") {
                Some(pv) => match (interp(pv), arrays.f32s::<3>(pv.get("values"))?, arrays.i32s(pv.get("indices"))?) {
                    (Some(i), Some(v), idx) => Some((i, v, idx)),
                    _ => None,
                },
                None => None,
            };
            let mut uv_data = Vec::new();
            for pv in mesh.get("uvs").and_then(Value::as_array).into_iter().flatten() {
                let pname = pv.get("name").and_then(Value::as_str).unwrap_or("st").to_string();
                if let (Some(i), Some(v)) = (interp(pv), arrays.f32s::<2>(pv.get("values"))?) {
                    uv_data.push((pname, (i, v, arrays.i32s(pv.get("indices"))?)));
                }
            }
            Ok((normal_data, uv_data))
        })();
        (topology.join().unwrap_or_else(|p| std::panic::resume_unwind(p)), primvars)
    });
    let (points, counts, indices) = topology?;
    let (normal_data, mut uv_data) = primvars?;
    if points.is_empty() || counts.is_empty() {
        ctx.warn("mesh-empty", &path, format!("mesh {path} has no points or faces; skipped"));
        return Ok(());
    }
    let topo = mesh::Topology {
        points: &points,
        counts: &counts,
        indices: &indices,
        left_handed: mesh.get("orientation").and_then(Value::as_str) == Some("leftHanded"),
    };
    if let Err(problem) = mesh::check_topology(&topo) {
        ctx.diag(Severity::Error, "mesh-invalid", &path, format!("mesh {path}: {problem}; skipped"));
        return Ok(());
    }
    if let Some(s) = mesh.get("subdivision").and_then(Value::as_str) {
        ctx.diag(
            Severity::Info,
            "subdivision-not-applied",
            &path,
            format!("mesh {path} is a {s} subdivision surface; its control cage is drawn"),
        );
    }
    for (what, pv) in mesh
        .get("normals")
        .into_iter()
        .map(|n| ("normals", n))
        .chain(mesh.get("uvs").and_then(Value::as_array).into_iter().flatten().map(|u| ("texture coordinates", u)))
    {
        if interp(pv).is_none() {
            let i = pv.get("interpolation").and_then(Value::as_str).unwrap_or("(none)");
            ctx.warn(
                "primvar-invalid",
                &path,
                format!("mesh {path}: {what} have interpolation {i:?}, which USD does not define; ignored"),
            );
        }
    }
    // The UV set a material reads by primvar name (materials.rs decides: first name 0).
    // (The bridge lists st first; a stable sort keeps that among names no material reads.)
    uv_data.sort_by_key(|(n, ..)| uv_sets.get(n).copied().unwrap_or(2));
    let mut normals = normal_data.as_ref().map(|(i, v, idx)| mesh::Primvar {
        name: "normals",
        interpolation: *i,
        values: v,
        indices: idx.as_deref(),
    });
    if let Some(n) = &normals {
        if let Err(problem) = mesh::check_primvar(n, &topo) {
            ctx.warn("primvar-invalid", &path, format!("mesh {path}: {problem}; normals are computed instead"));
            normals = None;
        }
    }
    let mut uvs = Vec::new();
    for (pname, (i, v, idx)) in &uv_data {
        let pv = mesh::Primvar { name: "st", interpolation: *i, values: v, indices: idx.as_deref() };
        match mesh::check_primvar(&pv, &topo) {
            Ok(()) => uvs.push(pv),
            Err(problem) => ctx.warn("primvar-invalid", &path, format!("mesh {path}: primvars:{pname}: {problem}; ignored")),
        }
    }

    // GeomSubsets: group 0 is the faces no subset takes (the mesh's own material).
    let n_materials = scene.materials.len();
    let material_of = |v: Option<&Value>| v.and_then(Value::as_u64).map(|m| m as usize).filter(|&m| m < n_materials);
    let material = material_of(mesh.get("material"));
    let mut groups = vec![mesh::Group { name: name.clone(), material }];
    let mut face_group: Option<Vec<u32>> = None;
    for sub in mesh.get("subsets").and_then(Value::as_array).into_iter().flatten() {
        let sname = sub.get("name").and_then(Value::as_str).unwrap_or("subset");
        let Some(faces) = arrays.i32s(sub.get("indices"))? else { continue };
        let fg = face_group.get_or_insert_with(|| vec![0; counts.len()]);
        let g = groups.len() as u32;
        let mut bad = 0;
        for &f in &faces {
            match fg.get_mut(f as usize) {
                Some(slot) if f >= 0 => *slot = g,
                _ => bad += 1,
            }
        }
        if bad > 0 {
            ctx.warn(
                "subset-invalid",
                format!("{path}/{sname}"),
                format!("GeomSubset {sname} of {path}: {bad} face indices out of range; ignored"),
            );
        }
        groups.push(mesh::Group { name: format!("{name}/{sname}"), material: material_of(sub.get("material")) });
    }
    let mut skipped = 0;
    let built = mesh::build(&topo, normals.as_ref(), &uvs, face_group.as_deref(), &groups, &mut skipped);
    if skipped > 0 {
        ctx.warn("mesh-degenerate-faces", &path, format!("mesh {path}: {skipped} faces with fewer than 3 vertices skipped"));
    }
    let transforms: Vec<Mat4> =
        mesh.get("transforms").and_then(Value::as_array).into_iter().flatten().filter_map(matrix).map(|m| root * m).collect();
    let double_sided = mesh.get("double_sided").and_then(Value::as_bool).unwrap_or(false);
    for mut m in built {
        if let Some(mi) = m.material {
            if double_sided {
                if let Some(mat) = scene.materials.get_mut(mi) {
                    mat.double_sided = true;
                }
            }
            let frame = scene.materials.get(mi).filter(|mat| mat.needs_tangents()).map(|mat| mat.tangent_uv_set());
            if frame.is_some_and(|uv_set| !crate::geometry::mikktspace_tangents(&mut m, uv_set)) {
                ctx.warn(
                    "tangents-failed",
                    &path,
                    format!("mesh {path}: MikkTSpace could not generate tangents; an arbitrary frame is used"),
                );
            }
        }
        scene.meshes.push(m);
        let index = scene.meshes.len() - 1;
        for t in &transforms {
            scene.instances.push(Instance { mesh: index, transform: t.to_cols_array_2d() });
        }
    }
    Ok(())
}

/// A number from the bridge, which sends NaN and the infinities as strings ("nan", "inf").
fn bridge_number(v: Option<&Value>) -> Option<f32> {
    match v? {
        Value::String(s) => s.parse::<f32>().ok(),
        v => v.as_f64().map(|x| x as f32),
    }
}

/// UsdLux's emission (LightAPI, and the OpenUSD "UsdLux quantities" clarification, which
/// defines what a renderer must do) in the units of the model's lights, KHR_lights_punctual's,
/// which the renderer applies as they are (lux for a directional light, candela otherwise, a
/// dome's radiance in nits): the one place the two conventions meet.
///
/// A UsdLux light's surface emits the luminance L = intensity x 2^exposure (nits: intensity 1
/// is 1 cd/m² seen at exposure 0), coloured by `color` x blackbody(colorTemperature) when
/// enableColorTemperature is on; `normalize` divides L by the light's size.
/// * DistantLight: the illuminance on a surface facing it is L integrated over the light's
///   disk, E = L x sizeFactor, sizeFactor = π sin²θ for the half angle θ (π (2 - sin²θ)
///   past 90°, 1 for a zero angle); normalized, E = intensity x 2^exposure.
/// * SphereLight of radius r: seen from afar, I = L π r² (normalized by its area 4π r²: L / 4).
/// * RectLight / DiskLight (approximated by a hemispherical spot): I = L x area along the
///   normal (normalized: L).
/// * DomeLight: the environment's radiance, L x the texture (normalize does not apply).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UsdLuxEmission {
    /// intensity x 2^exposure.
    pub luminance: f32,
    pub normalize: bool,
}

impl UsdLuxEmission {
    /// UsdLux's sizeFactor of a distant light of angular diameter `angle_deg`.
    pub fn distant_size_factor(angle_deg: f32) -> f32 {
        let half = (angle_deg.clamp(0.0, 360.0) * 0.5).to_radians();
        let s2 = half.sin().powi(2);
        if half == 0.0 {
            1.0
        } else if half <= std::f32::consts::FRAC_PI_2 {
            std::f32::consts::PI * s2
        } else {
            std::f32::consts::PI * (2.0 - s2)
        }
    }

    /// Illuminance (lux) from a DistantLight on a surface facing it.
    pub fn distant_illuminance(self, angle_deg: f32) -> f32 {
        if self.normalize {
            self.luminance
        } else {
            self.luminance * Self::distant_size_factor(angle_deg)
        }
    }

    /// Luminous intensity (candela) of a SphereLight of radius `r` (metres).
    pub fn sphere_intensity(self, r: f32) -> f32 {
        let projected = std::f32::consts::PI * r * r;
        if self.normalize {
            self.luminance * 0.25
        } else {
            self.luminance * projected
        }
    }

    /// Luminous intensity (candela) along the normal of a one-sided emitter of `area` m².
    pub fn area_intensity(self, area: f32) -> f32 {
        if self.normalize {
            self.luminance
        } else {
            self.luminance * area
        }
    }
}

fn read_light(
    ctx: &mut Ctx,
    l: &Value,
    root: Mat4,
    package_files: &HashMap<String, &[u8]>,
    scene: &mut Scene,
) -> Result<(), ImportError> {
    let path = l.get("path").and_then(Value::as_str).unwrap_or("").to_string();
    let ty = l.get("type").and_then(Value::as_str).unwrap_or("");
    let Some(local) = l.get("transform").and_then(matrix) else { return Ok(()) };
    let world = root * local;
    let num = |k: &str, d: f32| bridge_number(l.get(k)).unwrap_or(d);
    // Non-finite emission would be NaN radiance in every lit pixel: refused, by name.
    for (k, d) in [("intensity", 1.0), ("exposure", 0.0), ("color_temperature", 6500.0)] {
        let v = num(k, d);
        if !v.is_finite() {
            return Err(ImportError::UsdContent {
                file: ctx.file.clone(),
                problem: format!("light {path}: inputs:{} is {v}; a light's emission must be finite", k.replace("_t", "T")),
            });
        }
    }
    let emission = UsdLuxEmission {
        luminance: num("intensity", 1.0) * 2f32.powf(num("exposure", 0.0)),
        normalize: l.get("normalize").and_then(Value::as_bool).unwrap_or(false),
    };
    if !emission.luminance.is_finite() {
        return Err(ImportError::UsdContent {
            file: ctx.file.clone(),
            problem: format!("light {path}: intensity x 2^exposure overflows ({})", emission.luminance),
        });
    }
    let authored: Option<Vec<f32>> =
        l.get("color").and_then(Value::as_array).map(|a| a.iter().filter_map(|x| bridge_number(Some(x))).collect());
    if let Some(c) = authored.as_ref().filter(|c| c.iter().any(|x| !x.is_finite())) {
        return Err(ImportError::UsdContent {
            file: ctx.file.clone(),
            problem: format!("light {path}: inputs:color is {c:?}; a light's emission must be finite"),
        });
    }
    let mut color = match authored.as_deref() {
        Some(&[r, g, b]) => [r, g, b],
        _ => [1.0; 3],
    };
    if l.get("color_temperature").is_some() {
        let t = lacquer_schema::color::blackbody_rec709(num("color_temperature", 6500.0));
        color = std::array::from_fn(|i| color[i] * t[i]);
    }
    // Lengths in metres: the root scale applies to the light's own size.
    let scale = world.transform_vector3(Vec3::X).length().max(1e-12);
    let position = world.transform_point3(Vec3::ZERO).to_array();
    let direction = world.transform_vector3(Vec3::NEG_Z).try_normalize().unwrap_or(Vec3::NEG_Y).to_array();
    let base =
        Light { name: path.clone(), kind: LightKind::Directional, color, intensity: 0.0, position, direction, range: None };
    let approx = |ctx: &mut Ctx, what: &str| {
        ctx.diag(Severity::Info, "light-approximated", &path, format!("{ty} {path} is approximated by a {what} light"));
    };
    let light = match ty {
        "DistantLight" => Some(Light { intensity: emission.distant_illuminance(num("angle", 0.53)), ..base }),
        "SphereLight" => {
            let intensity = emission.sphere_intensity(num("radius", 0.5).abs() * scale);
            match l.get("cone_angle").and_then(Value::as_f64) {
                // ShapingAPI's cone: a spot light (softness: the share of the cone that fades).
                Some(angle) => {
                    let outer = (angle as f32).to_radians().clamp(1e-4, std::f32::consts::FRAC_PI_2);
                    let softness = num("cone_softness", 0.0).clamp(0.0, 1.0);
                    let inner = (outer * (1.0 - softness)).min(outer - 1e-4).max(0.0);
                    approx(ctx, "spot");
                    Some(Light {
                        kind: LightKind::Spot { inner_cone_angle: inner, outer_cone_angle: outer },
                        intensity,
                        ..base
                    })
                }
                None => {
                    approx(ctx, "point");
                    Some(Light { kind: LightKind::Point, intensity, ..base })
                }
            }
        }
        "RectLight" | "DiskLight" => {
            let area = if ty == "RectLight" {
                num("width", 1.0).abs() * num("height", 1.0).abs() * scale * scale
            } else {
                std::f32::consts::PI * (num("radius", 0.5) * scale).powi(2)
            };
            approx(ctx, "spot (hemisphere)");
            Some(Light {
                kind: LightKind::Spot { inner_cone_angle: 0.0, outer_cone_angle: std::f32::consts::FRAC_PI_2 },
                intensity: emission.area_intensity(area),
                ..base
            })
        }
        "DomeLight" => {
            read_dome(ctx, l, &path, emission.luminance, color, package_files, scene);
            None
        }
        other => {
            ctx.warn("light-unsupported", &path, format!("light {path} of type {other} is not supported; skipped"));
            None
        }
    };
    if let Some(mut light) = light {
        light.color = light.color.map(|c| c.max(0.0));
        light.intensity = light.intensity.max(0.0);
        scene.lights.push(light);
    }
    Ok(())
}

/// A DomeLight becomes the scene's environment: its latlong texture (a file, or an image
/// inside the package) or, untextured, a uniform radiance, scaled by its luminance and colour.
fn read_dome(
    ctx: &mut Ctx,
    l: &Value,
    path: &str,
    luminance: f32,
    color: [f32; 3],
    package_files: &HashMap<String, &[u8]>,
    scene: &mut Scene,
) {
    use lacquer_schema::environment::{AssetEnvironment, EnvironmentImage, PackagedImage};
    if scene.environment.is_some() {
        ctx.warn("dome-light-extra", path, format!("dome light {path}: only the first dome light becomes the environment"));
        return;
    }
    let tex = l.get("texture").filter(|t| !t.is_null());
    let resolved = tex.and_then(|t| t.get("resolved")).and_then(Value::as_str).unwrap_or("");
    let authored = tex.and_then(|t| t.get("asset")).and_then(Value::as_str).unwrap_or("");
    let scale = color.map(|c| c.max(0.0) * luminance.max(0.0));
    let image = if resolved.is_empty() {
        if !authored.is_empty() {
            ctx.warn(
                "dome-light-texture-missing",
                path,
                format!("dome light {path}: texture @{authored}@ does not resolve; its uniform radiance is used"),
            );
        }
        None
    } else if resolved.contains('[') {
        match package_files.get(resolved) {
            Some(bytes) => {
                Some(EnvironmentImage::Packaged(PackagedImage { name: resolved.to_string(), bytes: (*bytes).into() }))
            }
            None => {
                ctx.warn(
                    "dome-light-texture-missing",
                    path,
                    format!("dome light {path}: {resolved} cannot be read from its package"),
                );
                None
            }
        }
    } else {
        Some(EnvironmentImage::File(std::path::PathBuf::from(resolved)))
    };
    let format = l.get("texture_format").and_then(Value::as_str).unwrap_or("automatic");
    if image.is_some() && !matches!(format, "automatic" | "latlong") {
        ctx.warn(
            "dome-light-format",
            path,
            format!("dome light {path}: texture format {format} is read as latlong (the only parameterization supported)"),
        );
    }
    // UsdLux: an untextured dome emits its colour x intensity from every direction.
    scene.environment = Some(AssetEnvironment { texture: image, scale });
}

fn read_camera(ctx: &mut Ctx, c: &Value, root: Mat4, mpu: f32, scene: &mut Scene) {
    let path = c.get("path").and_then(Value::as_str).unwrap_or("").to_string();
    if c.get("projection").and_then(Value::as_str) == Some("Orthographic") {
        ctx.warn("camera-orthographic", &path, format!("camera {path} is orthographic, which is not supported; skipped"));
        return;
    }
    let Some(local) = c.get("transform").and_then(matrix) else { return };
    let world = root * local;
    // A rigid transform: the stage's scale is taken out of the camera.
    let (_, rotation, translation) = world.to_scale_rotation_translation();
    let num = |k: &str| c.get(k).and_then(Value::as_f64).map(|x| x as f32);
    let aperture = num("vertical_aperture").unwrap_or(15.2908);
    let focal = num("focal_length").unwrap_or(50.0);
    if focal <= 0.0 || aperture <= 0.0 {
        ctx.warn("camera-invalid", &path, format!("camera {path}: focal length {focal} / aperture {aperture}; skipped"));
        return;
    }
    let scale = world.transform_vector3(Vec3::X).length();
    let _ = mpu;
    scene.cameras.push(Camera {
        name: path,
        transform: Mat4::from_rotation_translation(rotation, translation).to_cols_array_2d(),
        yfov: 2.0 * (aperture / (2.0 * focal)).atan(),
        znear: num("near").unwrap_or(1.0) * scale,
        zfar: num("far").map(|f| f * scale).filter(|f| f.is_finite()),
    });
}
