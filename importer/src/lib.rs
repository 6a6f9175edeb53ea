//! glTF 2.0 importer: reads `.gltf` / `.glb` files (buffers and images resolved here, never
//! by `gltf::import`) and maps them onto the Lacquer scene and layered material model.
//! USD stages (`.usd`, `.usda`, `.usdc`, `.usdz`) go through usd-core in a Python bridge
//! (see [`usd`]).
//!
//! Every input is validated before the gltf crate's reader touches it (byte ranges,
//! element types, indices, finiteness); a panic anywhere below is caught and returned
//! as [`ImportError::Panic`] as a last line of defence.

pub mod access;
pub mod environment;
mod error;
mod geometry;
pub mod glb;
mod layered;
mod materials;
mod native;
pub mod sphere;
pub mod structure;
mod textures;
pub mod uri;
pub mod usd;

use std::collections::HashMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use lacquer_schema::limits::MAX_BUFFER_BYTES_FLAG;
use lacquer_schema::{ColorSpace, Diagnostic, Material, Origins, Scene, Severity};

pub use error::ImportError;
pub use layered::{LAYERED_EXTENSION, LAYERED_EXTENSION_VERSION};
pub use native::{is_native, SPHERE_RADIUS, SPHERE_RINGS, SPHERE_SEGMENTS, SPHERE_SPACING};
pub use textures::{decode_exr, srgb_encode, srgb_to_linear, Decoded};

/// The glTF extensions this importer implements. Any other one in `extensionsUsed` is a
/// warning; any other one in `extensionsRequired` is an error. Adding support is one line
/// here plus the mapping in `materials.rs` (or `geometry.rs` for scene-level ones).
///
/// KHR_lights_punctual: directional, point and spot lights; other types are skipped with a
/// warning ("light-unsupported").
pub const SUPPORTED_EXTENSIONS: &[&str] = &[
    "KHR_materials_anisotropy",
    "KHR_materials_clearcoat",
    "KHR_materials_diffuse_transmission",
    "KHR_materials_dispersion",
    "KHR_materials_emissive_strength",
    "KHR_materials_ior",
    "KHR_materials_pbrSpecularGlossiness",
    "KHR_materials_iridescence",
    "KHR_materials_sheen",
    "KHR_materials_specular",
    "KHR_materials_transmission",
    "KHR_materials_unlit",
    "KHR_materials_variants",
    "KHR_materials_volume",
    "KHR_mesh_quantization",
    "KHR_texture_transform",
    "KHR_lights_punctual",
    "EXT_texture_webp",
    "LACQUER_materials_layered",
];

/// Compression extensions Lacquer cannot decode, with what they compress: required, the
/// file is refused (it has no fallback); only used, the fallback (the core accessors'
/// buffer views, the texture's core source) is read with a warning.
pub const UNDECODABLE_EXTENSIONS: &[(&str, &str)] = &[
    ("KHR_draco_mesh_compression", "Draco-compressed meshes"),
    ("EXT_meshopt_compression", "meshoptimizer-compressed buffer views"),
    ("KHR_meshopt_compression", "meshoptimizer-compressed buffer views"),
    ("KHR_texture_basisu", "Basis Universal (KTX2) textures"),
];

/// What to read.
#[derive(Clone, Debug)]
pub struct ImportOptions {
    /// false: materials only: no buffer or image is read, textures are listed without
    /// pixels (width and height 0, stats None), no meshes or instances.
    pub geometry: bool,
    /// Open files the asset names anywhere (`--allow-outside-textures`): the same as an
    /// allowed root of `/`; files must still be regular files (see [`access`]).
    pub allow_outside_textures: bool,
    /// Folders besides the asset's own whose files the asset may name (`--allow-root`).
    pub allow_roots: Vec<std::path::PathBuf>,
    /// Bytes per file, elements per accessor, decoded texture memory.
    pub limits: lacquer_schema::limits::Limits,
    /// For USD stages only.
    pub usd: UsdOptions,
    /// glTF only: the KHR_materials_variants variant whose materials the primitives
    /// take (None: each primitive's own `material`). A name the asset lacks is an error.
    pub material_variant: Option<String>,
}

impl Default for ImportOptions {
    fn default() -> Self {
        Self {
            geometry: true,
            allow_outside_textures: false,
            allow_roots: Vec::new(),
            limits: Default::default(),
            usd: UsdOptions::default(),
            material_variant: None,
        }
    }
}

/// USD-only settings.
#[derive(Clone, Debug)]
pub struct UsdOptions {
    /// Variant selections (set, variant) applied to every prim that has the set.
    pub variants: Vec<(String, String)>,
    /// How long one stage may take in the bridge before it is killed.
    pub timeout: std::time::Duration,
    /// How long the bridge may take to start (Python importing usd-core) before it is killed.
    pub handshake_timeout: std::time::Duration,
}

impl Default for UsdOptions {
    fn default() -> Self {
        Self {
            variants: Vec::new(),
            timeout: std::time::Duration::from_secs(300),
            handshake_timeout: usd::client::HANDSHAKE_TIMEOUT,
        }
    }
}

/// Runs an import, turning a panic below it into [`ImportError::Panic`] about `file`.
fn guarded(file: &str, import: impl FnOnce() -> Result<Scene, ImportError>) -> Result<Scene, ImportError> {
    let import = || {
        import().map(|mut scene| {
            geometry::flip_mirrored_winding(&mut scene);
            scene
        })
    };
    catch_unwind(AssertUnwindSafe(import)).unwrap_or_else(|payload| {
        let message = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into());
        Err(ImportError::Panic { file: file.to_string(), message })
    })
}

/// Imports a USD stage (by extension: .usd, .usda, .usdc, .usdz; see [`usd`]), a `.gltf`
/// or `.glb` file, or a native material document (a JSON
/// `lacquer_schema::MaterialDocument`: a top-level `version` and no `asset`), recognised
/// by content, not extension. A native document becomes its materials and textures plus a
/// preview UV sphere per material (see [`SPHERE_RADIUS`]).
pub fn load(path: &Path, opts: &ImportOptions) -> Result<Scene, ImportError> {
    if usd::is_usd_path(path) {
        // A bare NAME selects a glTF material variant; USD's variants are SET=NAME.
        if let Some(name) = &opts.material_variant {
            return Err(ImportError::UnknownVariant {
                file: path.display().to_string(),
                name: name.clone(),
                available: "none: a USD stage selects a variant as SET=NAME".into(),
            });
        }
        return guarded(&path.display().to_string(), || usd::import(path, opts).map(|s| limit_lights(s, opts)));
    }
    let file = path.display().to_string();
    let bytes = access::read_named(path, opts.limits.max_buffer_bytes, MAX_BUFFER_BYTES_FLAG)
        .map_err(|r| ImportError::from_named(&file, "the asset", r))?;
    let base_dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    load_bytes(&bytes, base_dir, &file, opts)
}

/// Imports glTF or GLB bytes, or a native material document; relative URIs (and native
/// texture sources) resolve against `base_dir`; `source_name`
/// names the input in errors and in `Scene::source`.
pub fn load_bytes(bytes: &[u8], base_dir: &Path, source_name: &str, opts: &ImportOptions) -> Result<Scene, ImportError> {
    guarded(source_name, || import(bytes, base_dir, source_name, opts).map(|s| limit_lights(s, opts)))
}

/// The strongest `opts.limits.max_lights` punctual lights (at most `MAX_LIGHTS`, the
/// shader's array), with a warning naming how many were dropped.
fn limit_lights(mut scene: Scene, opts: &ImportOptions) -> Scene {
    use lacquer_schema::limits::{MAX_LIGHTS, MAX_LIGHTS_FLAG};
    let max = opts.limits.max_lights.clamp(1, MAX_LIGHTS);
    let dropped = lacquer_schema::limits::keep_strongest_lights(&mut scene.lights, max);
    if dropped > 0 {
        let why =
            if max < MAX_LIGHTS { format!("{MAX_LIGHTS_FLAG} {max}") } else { format!("the renderer draws at most {max}") };
        scene.diagnostics.push(Diagnostic {
            severity: Severity::Warning,
            code: "lights-dropped".into(),
            location: String::new(),
            message: format!("{} punctual lights: the strongest {max} are kept, {dropped} dropped ({why})", max + dropped),
        });
    }
    scene
}

/// A scene texture: (glTF texture, colour space, derivation: see `Ctx::texture_slots`).
pub(crate) type TextureKey = (usize, ColorSpace, Option<u32>);

/// State shared by the import steps.
pub(crate) struct Ctx<'a> {
    pub file: String,
    pub base_dir: &'a Path,
    pub opts: &'a ImportOptions,
    /// Which files the asset may name (from `base_dir` and `opts`).
    pub access: access::Policy,
    /// Decoded texture bytes so far, against `opts.limits.max_texture_bytes`.
    pub texture_bytes: std::cell::Cell<u64>,
    pub diagnostics: Vec<Diagnostic>,
    /// (glTF texture, colour space, derivation) -> index in `Scene::textures`, in order
    /// of first use. A derivation `Some(g)` (f32 bits) replaces alpha with 1 - g * alpha:
    /// the roughness KHR_materials_pbrSpecularGlossiness' glossiness gives.
    pub texture_slots: HashMap<TextureKey, usize>,
    pub texture_order: Vec<TextureKey>,
    /// The file uses KHR_mesh_quantization: integer vertex attributes are allowed.
    pub mesh_quantization: bool,
}

impl Ctx<'_> {
    pub fn warn(&mut self, code: &str, location: impl Into<String>, message: impl Into<String>) {
        self.diag(Severity::Warning, code, location, message);
    }

    pub fn diag(&mut self, severity: Severity, code: &str, location: impl Into<String>, message: impl Into<String>) {
        self.diagnostics.push(Diagnostic { severity, code: code.into(), location: location.into(), message: message.into() });
    }

    /// The material brought into the model's ranges (`lacquer_schema::sanitize_material`),
    /// its warnings kept: every importer runs this on every material it maps.
    pub fn sanitized(&mut self, mut material: Material, origins: &Origins) -> Material {
        self.diagnostics.extend(lacquer_schema::sanitize_material(&mut material, origins));
        material
    }

    pub fn data_err(&self, problem: impl Into<String>) -> ImportError {
        ImportError::Data { file: self.file.clone(), problem: problem.into() }
    }

    pub fn invalid(&self, problem: impl Into<String>) -> ImportError {
        ImportError::Invalid { file: self.file.clone(), problem: problem.into() }
    }

    /// Reads a buffer or image URI: a data URI or a file the access policy allows.
    pub fn read_uri(&self, uri: &str, what: &str) -> Result<Vec<u8>, ImportError> {
        let resource = |problem: String| ImportError::Resource {
            file: self.file.clone(),
            what: what.to_string(),
            uri: shorten(uri),
            problem,
        };
        let max = self.opts.limits.max_buffer_bytes;
        if let Some(decoded) = uri::decode_data_uri(uri) {
            let decoded = decoded.map_err(resource)?;
            if decoded.len() as u64 > max {
                let problem = format!(
                    "its data holds {} bytes, over the limit of {max} ({MAX_BUFFER_BYTES_FLAG} raises it)",
                    decoded.len()
                );
                return Err(ImportError::Refused { file: self.file.clone(), what: what.into(), uri: shorten(uri), problem });
            }
            return Ok(decoded);
        }
        // Resolved lexically here, then checked on the real path by the policy.
        match uri::resolve_path(self.base_dir, uri, true) {
            uri::Resolved::File(path) => self
                .access
                .read(&path, max, MAX_BUFFER_BYTES_FLAG)
                .map_err(|r| ImportError::from_refusal(&self.file, what, uri, r)),
            // Not returned when everything is allowed lexically; the policy decides.
            uri::Resolved::Outside => Err(resource("outside the asset's folder".into())),
            uri::Resolved::Unsupported(problem) => Err(resource(problem)),
        }
    }
}

/// Data URIs can be megabytes: keep messages short.
pub(crate) fn shorten(uri: &str) -> String {
    if uri.starts_with("data:") && uri.len() > 40 {
        let mut end = 40;
        while !uri.is_char_boundary(end) {
            end -= 1;
        }
        format!("{}...", &uri[..end])
    } else {
        uri.to_string()
    }
}

fn import(bytes: &[u8], base_dir: &Path, source_name: &str, opts: &ImportOptions) -> Result<Scene, ImportError> {
    let file = source_name.to_string();
    let mut ctx = Ctx {
        file: file.clone(),
        base_dir,
        opts,
        access: access::Policy::new(base_dir, &opts.allow_roots, opts.allow_outside_textures),
        texture_bytes: Default::default(),
        diagnostics: Vec::new(),
        texture_slots: HashMap::new(),
        texture_order: Vec::new(),
        mesh_quantization: false,
    };

    // The container: GLB (checked by us) or JSON.
    let (json_bytes, bin) = if bytes.starts_with(b"glTF") {
        let chunks = glb::split(bytes).map_err(|problem| ImportError::Glb { file: file.clone(), problem })?;
        (chunks.json, chunks.bin)
    } else {
        (bytes, None)
    };
    let json_bytes = json_bytes.strip_prefix(b"\xEF\xBB\xBF".as_slice()).unwrap_or(json_bytes);
    let first = json_bytes.iter().copied().find(|b| !b.is_ascii_whitespace());
    if first != Some(b'{') {
        return Err(if bin.is_some() || bytes.starts_with(b"glTF") {
            ImportError::Glb { file, problem: "the JSON chunk is not a JSON object".into() }
        } else {
            ImportError::NotGltf { file }
        });
    }
    let gltf = match gltf::Gltf::from_slice_without_validation(json_bytes) {
        Ok(g) => g,
        Err(e) => {
            // Not glTF: maybe a native material document (which has no `asset`).
            if !bytes.starts_with(b"glTF") {
                if let Ok(serde_json::Value::Object(obj)) = serde_json::from_slice(json_bytes) {
                    if native::is_native(&obj) {
                        return native::import(&mut ctx, obj);
                    }
                }
            }
            return Err(ImportError::Json { file: file.clone(), problem: e.to_string() });
        }
    };

    // Extensions: required ones we lack are errors, used ones we lack are warnings.
    for ext in gltf.extensions_required() {
        if let Some((_, what)) = UNDECODABLE_EXTENSIONS.iter().find(|(e, _)| *e == ext) {
            return Err(ImportError::UnsupportedRequiredExtension {
                file,
                extension: format!("{ext} ({what} Lacquer cannot decode, and a file that requires it has no fallback)"),
            });
        }
        if !SUPPORTED_EXTENSIONS.contains(&ext) {
            return Err(ImportError::UnsupportedRequiredExtension { file, extension: ext.to_string() });
        }
    }
    for (i, ext) in gltf.extensions_used().enumerate() {
        if let Some((_, what)) = UNDECODABLE_EXTENSIONS.iter().find(|(e, _)| *e == ext) {
            ctx.warn(
                "unsupported-extension",
                format!("/extensionsUsed/{i}"),
                format!("extension {ext} ({what}) cannot be decoded here; the uncompressed fallback data is used"),
            );
        } else if !SUPPORTED_EXTENSIONS.contains(&ext) {
            ctx.warn(
                "unsupported-extension",
                format!("/extensionsUsed/{i}"),
                format!("extension {ext} is not supported; its data is ignored"),
            );
        }
    }

    // The specification's structural rules (indices, enums). The gltf crate refuses every
    // required extension it was not compiled with; we checked those ourselves above.
    {
        use gltf::json::validation::{Error as VError, Validate};
        let root = gltf.document.as_json();
        // The crate's own validation indexes `accessors` with POSITION unchecked.
        for (m, mesh) in root.meshes.iter().enumerate() {
            for (p, prim) in mesh.primitives.iter().enumerate() {
                for (semantic, index) in &prim.attributes {
                    if index.value() >= root.accessors.len() {
                        return Err(ImportError::Invalid {
                            file,
                            problem: format!(
                                "/meshes/{m}/primitives/{p}/attributes: {semantic:?} names accessor {} but the file has {}",
                                index.value(),
                                root.accessors.len()
                            ),
                        });
                    }
                }
            }
        }
        let mut problems = Vec::new();
        let mut lenient = Vec::new();
        // Draco-compressed attributes may have no bufferView; `read_primitive` refuses one
        // without uncompressed fallback data, naming the extension.
        let draco = gltf.extensions_used().any(|e| e == "KHR_draco_mesh_compression");
        root.validate(root, gltf::json::Path::new, &mut |path, err| {
            let path = path();
            if path.as_str().starts_with("extensionsRequired") && matches!(err, VError::Unsupported) {
                return;
            }
            // POSITION min/max are required by the specification but nothing here needs
            // them (bounds are computed from the data): a warning, not a refusal.
            // A texture may have no core source when an extension gives one
            // (EXT_texture_webp); `textures::texture_image` refuses one that has none.
            if matches!(err, VError::Missing) && path.as_str().starts_with("textures[") && path.as_str().ends_with(".source") {
                return;
            }
            if draco
                && matches!(err, VError::Missing)
                && path.as_str().starts_with("accessors[")
                && path.as_str().ends_with(".bufferView")
            {
                return;
            }
            if matches!(err, VError::Missing) && path.as_str().ends_with("[\"POSITION\"]") {
                return; // no POSITION: the primitive is skipped with a warning later
            }
            if matches!(err, VError::Missing) && (path.as_str().ends_with(".min") || path.as_str().ends_with(".max")) {
                lenient.push(path.as_str().to_string());
                return;
            }
            problems.push(format!("{path}: {err}"));
        });
        for path in lenient {
            ctx.warn("accessor-bounds-missing", json_pointer(&path), format!("{path} is missing (required for POSITION)"));
        }
        if !problems.is_empty() {
            let n = problems.len();
            problems.truncate(5);
            let more = if n > 5 { format!(" (and {} more)", n - 5) } else { String::new() };
            return Err(ImportError::Invalid { file, problem: problems.join("; ") + &more });
        }
    }
    let doc = &gltf.document;
    ctx.mesh_quantization = doc.extensions_used().any(|e| e == "KHR_mesh_quantization");

    // A version this reader does not know, or a hierarchy that is not a forest: refused with
    // glTF-Validator's codes, as `validate` reports them (crate::structure).
    let mut refusals = Vec::new();
    for f in structure::check(doc) {
        if f.rule.default_severity == Severity::Error {
            refusals.push(format!("{} at {}: {}", f.rule.code, f.pointer, f.message));
        } else {
            ctx.diag(f.rule.default_severity, f.rule.code, f.pointer, f.message);
        }
    }
    if !refusals.is_empty() {
        let n = refusals.len();
        refusals.truncate(5);
        let more = if n > 5 { format!(" (and {} more)", n - 5) } else { String::new() };
        return Err(ImportError::Structure { file, problem: refusals.join("; ") + &more });
    }

    // glTF's units are its specification's: metres, +Y up.
    let units = Some(lacquer_schema::Units { meters_per_unit: 1.0, up_axis: "Y".into() });
    let mut scene = Scene { source: file.clone(), units, ..Default::default() };
    let selected = geometry::material_variants(&ctx, doc, &mut scene)?;

    // Materials first: the meshes need to know which ones are normal-mapped.
    for material in doc.materials() {
        let (m, origins) = materials::map_material(&mut ctx, doc, &material)?;
        scene.materials.push(ctx.sanitized(m, &origins));
    }

    let buffers = if opts.geometry { geometry::load_buffers(&ctx, doc, bin)? } else { Vec::new() };

    let mut primitive_meshes: Vec<Vec<Option<usize>>> = Vec::new();
    if opts.geometry {
        for mesh in doc.meshes() {
            let mut slots = Vec::new();
            for primitive in mesh.primitives() {
                let slot = match geometry::read_primitive(
                    &mut ctx,
                    &mesh,
                    &primitive,
                    &buffers,
                    &scene.materials,
                    (selected, scene.material_variants.len()),
                )? {
                    Some(m) => {
                        scene.meshes.push(m);
                        Some(scene.meshes.len() - 1)
                    }
                    None => None,
                };
                slots.push(slot);
            }
            primitive_meshes.push(slots);
        }
    }

    geometry::walk_nodes(&mut ctx, doc, &primitive_meshes, &mut scene)?;

    scene.textures = textures::build_textures(&mut ctx, doc, &buffers)?;
    scene.diagnostics = std::mem::take(&mut ctx.diagnostics);
    Ok(scene)
}

/// The gltf crate's validation path ("meshes[0].primitives[1].attributes[\"POSITION\"].min")
/// as a JSON pointer ("/meshes/0/primitives/1/attributes/POSITION/min").
fn json_pointer(path: &str) -> String {
    let mut out = String::new();
    for part in path.split(['.', '[']) {
        let part = part.trim_end_matches(']').trim_matches('"');
        if !part.is_empty() {
            out.push('/');
            out.push_str(&part.replace('~', "~0").replace('/', "~1"));
        }
    }
    out
}
