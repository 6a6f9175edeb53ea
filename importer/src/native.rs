//! The native material document (lacquer_schema::MaterialDocument) as an asset: its
//! materials (checked like the glTF extension's layers), its textures read from their
//! `source` paths, and a preview sphere per material.

use std::collections::HashMap;

use lacquer_schema::{Instance, MaterialDocument, Mesh, Origins, Scene, Texture, IDENTITY};
use serde_json::{Map, Value};

use crate::layered::{at, locate, Checker, Kind, Textures};
use crate::{Ctx, ImportError};

/// Preview sphere: radius, segments around (longitude) and rings (latitude).
pub const SPHERE_RADIUS: f32 = 0.4;
pub const SPHERE_SEGMENTS: u32 = 64;
pub const SPHERE_RINGS: u32 = 32;
/// Distance between neighbouring spheres along X.
pub const SPHERE_SPACING: f32 = 1.0;

/// A JSON object is a native document when it has a top-level `version` and no `asset`
/// (which glTF requires).
/// A native material document rather than glTF: a top-level `version` and no `asset`.
pub fn is_native(obj: &Map<String, Value>) -> bool {
    obj.contains_key("version") && !obj.contains_key("asset")
}

fn native_err(ctx: &Ctx, problem: String) -> ImportError {
    ImportError::Native { file: ctx.file.clone(), problem }
}

pub(crate) fn import(ctx: &mut Ctx, obj: Map<String, Value>) -> Result<Scene, ImportError> {
    // The version first: a later version may have fields this reader does not know.
    let version = obj.get("version").cloned().unwrap_or(Value::Null);
    let version = serde_json::from_value::<u32>(version).map_err(|e| native_err(ctx, format!("/version: {e}")))?;
    if version != MaterialDocument::VERSION {
        return Err(native_err(
            ctx,
            format!("/version: unknown version {version} (this importer reads version {})", MaterialDocument::VERSION),
        ));
    }
    let value = Value::Object(obj);
    let mut doc: MaterialDocument = match serde_json::from_value(value.clone()) {
        Ok(d) => d,
        Err(e) => {
            let (ptr, msg) = locate(Kind::Document, &value, "").unwrap_or((String::new(), e.to_string()));
            return Err(native_err(ctx, at(&ptr, &msg)));
        }
    };
    drop(value);

    let count = doc.textures.len();
    for (m, material) in doc.materials.iter_mut().enumerate() {
        let ptr = format!("/materials/{m}");
        if material.layers.is_empty() {
            return Err(native_err(
                ctx,
                format!("{ptr}/layers: zero layers; a material needs at least one (the last is the substrate)"),
            ));
        }
        let label =
            if material.name.is_empty() { format!("material {m}") } else { format!("material {m} ({:?})", material.name) };
        let mut checker = Checker { ctx: &mut *ctx, textures: Textures::Native { count }, error: native_err };
        for (l, layer) in material.layers.iter_mut().enumerate() {
            checker.layer(layer, &format!("{ptr}/layers/{l}"))?;
        }
        checker.material(material, &ptr)?;
        let mut origins = Origins::new(label, &ptr);
        origins.written("", &ptr);
        *material = ctx.sanitized(std::mem::take(material), &origins);
        if material.name.is_empty() {
            material.name = format!("material{m}");
        }
    }

    let mut scene = Scene { source: ctx.file.clone(), ..Default::default() };

    // Textures: read and decoded only with geometry, like glTF images.
    let mut cache: HashMap<String, crate::textures::Image> = HashMap::new();
    for (t, info) in doc.textures.iter().enumerate() {
        let mut info = info.clone();
        let mut pixels = lacquer_schema::Texels::default();
        if ctx.opts.geometry {
            if !cache.contains_key(&info.source) {
                let what = format!("texture {t}");
                let bytes = ctx.read_uri(&info.source, &what)?;
                let decoded = crate::textures::decode_bytes(ctx, &bytes, &format!("{what} ({})", info.source))?;
                cache.insert(info.source.clone(), decoded);
            }
            let d = &cache[&info.source];
            let (width, height) = d.size();
            if (info.width, info.height) != (0, 0) && (info.width, info.height) != (width, height) {
                ctx.warn(
                    "texture-size-mismatch",
                    format!("/textures/{t}"),
                    format!(
                        "texture {t} ({:?}) says {}x{} but the image is {}x{}; the image's size is used",
                        info.source, info.width, info.height, width, height
                    ),
                );
            }
            (info.width, info.height) = (width, height);
            let made = crate::textures::texels(d, info.color_space, &|w, h, b| crate::textures::charge_texture(ctx, w, h, b));
            (pixels, info.stats) = made.map_err(|e| ImportError::Image {
                file: ctx.file.clone(),
                what: format!("texture {t} ({})", info.source),
                problem: e.to_string(),
            })?;
        } else {
            info.width = 0;
            info.height = 0;
            info.stats = None;
        }
        scene.textures.push(Texture { info, pixels });
    }

    if ctx.opts.geometry {
        preview_spheres(ctx, &doc.materials, &mut scene);
    }

    scene.materials = doc.materials;
    scene.diagnostics = std::mem::take(&mut ctx.diagnostics);
    Ok(scene)
}

/// A preview UV sphere per material, side by side along +X: what a document of materials
/// alone (native, or a MaterialX document) draws.
pub(crate) fn preview_spheres(ctx: &mut Ctx, materials: &[lacquer_schema::Material], scene: &mut Scene) {
    {
        for (m, material) in materials.iter().enumerate() {
            let sphere = crate::sphere::uv_sphere(SPHERE_RADIUS.into(), SPHERE_SEGMENTS, SPHERE_RINGS, 1.0);
            // MikkTSpace's tangents, as for a glTF mesh without TANGENT (not the sphere's own:
            // their handedness is the opposite).
            let mut mesh = Mesh { name: format!("{} sphere", material.name), material: Some(m), tangents: None, ..sphere };
            if material.needs_tangents() && !crate::geometry::mikktspace_tangents(&mut mesh, material.tangent_uv_set()) {
                ctx.warn(
                    "tangents-failed",
                    format!("/materials/{m}"),
                    format!("preview sphere of material {m}: MikkTSpace could not generate tangents"),
                );
            }
            scene.meshes.push(mesh);
            let mut transform = IDENTITY;
            transform[3][0] = m as f32 * SPHERE_SPACING;
            scene.instances.push(Instance { mesh: scene.meshes.len() - 1, transform });
        }
    }
}
