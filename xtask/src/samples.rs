//! The generator of the checked-in sample assets (`cargo xtask generate-samples DIR`).
//!
//! Every file is a binary glTF (GLB) with its buffer and images embedded, written
//! byte-identically on every run: the geometry uses only IEEE-exact arithmetic (the
//! importer's one UV sphere and its sine and cosine, a local series rather than the
//! platform's libm), the JSON is serialised from `serde_json` values, the PNGs come from
//! the `image` crate's encoder and the container from the gltf crate's GLB writer.
//! `tests/samples_gen.rs` checks that the files in `samples/` match this generator.
//!
//! Besides the first three, there is one sweep per glTF extension the importer maps
//! (`ext_<name>.glb`: rows of spheres, each material named with its values) and the
//! materials of "Practical Multilayered Materials" written directly in the model through
//! the vendor extension `LACQUER_materials_layered` (`talk_materials.glb`), the layers
//! serialised from `lacquer_schema::Layer` values so that the JSON cannot drift from it.

use std::path::Path;

use lacquer_schema::{
    Absorption, Anisotropy, Channels, Layer, Macro, Medium, Param, Specular, Surface, TextureBinding, ThinFilm,
};
use serde_json::{json, Value};

use lacquer_importer::sphere::{det_cos, det_sin, uv_sphere};
use lacquer_importer::{LAYERED_EXTENSION, LAYERED_EXTENSION_VERSION};
use lacquer_schema::Mesh;

use crate::{output_error, Error};

/// The generated files, by name.
pub const SAMPLE_FILES: [&str; 16] = [
    "metal_rough_grid.glb",
    "clearcoat_sweep.glb",
    "textured_normal.glb",
    "ext_iridescence.glb",
    "ext_transmission.glb",
    "ext_volume.glb",
    "ext_ior.glb",
    "ext_specular.glb",
    "ext_sheen.glb",
    "ext_anisotropy.glb",
    "ext_dispersion.glb",
    "ext_diffuse_transmission.glb",
    "ext_emissive_strength.glb",
    "ext_texture_transform.glb",
    "ext_lights_punctual.glb",
    "talk_materials.glb",
];

/// The largest file the generator may write (the samples stay small for CI and git).
#[cfg(test)]
const MAX_SAMPLE_BYTES: usize = 120_000;

/// Writes every sample into `dir` (created when missing), and each also as USD into
/// `dir/usd/` (crate::samples_usd).
pub fn write_all(dir: &Path) -> Result<(), Error> {
    std::fs::create_dir_all(dir).map_err(|e| output_error(dir, e))?;
    let all = build_all()?;
    let usd = crate::samples_usd::build_all(&all)?;
    let files = all.into_iter().map(|(n, b)| (n.to_string(), b)).chain(usd.into_iter().map(|(n, b)| (format!("usd/{n}"), b)));
    for (name, bytes) in files {
        let path = dir.join(&name);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| output_error(parent, e))?;
        }
        let tmp = path.with_file_name(format!(".{}.tmp", path.file_name().unwrap_or_default().to_string_lossy()));
        std::fs::write(&tmp, &bytes).map_err(|e| output_error(&tmp, e))?;
        std::fs::rename(&tmp, &path).map_err(|e| output_error(&path, e))?;
        eprintln!("wrote {} ({} bytes)", path.display(), bytes.len());
    }
    Ok(())
}

/// Every sample's file name and bytes.
pub fn build_all() -> Result<Vec<(&'static str, Vec<u8>)>, Error> {
    Ok(vec![
        (SAMPLE_FILES[0], metal_rough_grid()),
        (SAMPLE_FILES[1], clearcoat_sweep()),
        (SAMPLE_FILES[2], textured_normal()?),
        (SAMPLE_FILES[3], ext_iridescence()?),
        (SAMPLE_FILES[4], ext_transmission()?),
        (SAMPLE_FILES[5], ext_volume()?),
        (SAMPLE_FILES[6], ext_ior()?),
        (SAMPLE_FILES[7], ext_specular()?),
        (SAMPLE_FILES[8], ext_sheen()?),
        (SAMPLE_FILES[9], ext_anisotropy()?),
        (SAMPLE_FILES[10], ext_dispersion()?),
        (SAMPLE_FILES[11], ext_diffuse_transmission()?),
        (SAMPLE_FILES[12], ext_emissive_strength()?),
        (SAMPLE_FILES[13], ext_texture_transform()?),
        (SAMPLE_FILES[14], ext_lights_punctual()?),
        (SAMPLE_FILES[15], talk_materials()?),
    ])
}

const PI: f64 = std::f64::consts::PI;

// ---------------------------------------------------------------------------------------
// GLB assembly.

const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const FLOAT: u32 = 5126;
const UNSIGNED_SHORT: u32 = 5123;

#[derive(Default)]
struct GlbBuilder {
    bin: Vec<u8>,
    buffer_views: Vec<Value>,
    accessors: Vec<Value>,
}

impl GlbBuilder {
    fn view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let mut v = json!({ "buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len() });
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        self.bin.extend_from_slice(bytes);
        self.buffer_views.push(v);
        self.buffer_views.len() - 1
    }

    fn accessor(&mut self, view: usize, component: u32, count: usize, ty: &str, min_max: Option<(Value, Value)>) -> usize {
        let mut a = json!({ "bufferView": view, "componentType": component, "count": count, "type": ty });
        if let Some((min, max)) = min_max {
            a["min"] = min;
            a["max"] = max;
        }
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    fn floats<const N: usize>(&mut self, data: &[[f32; N]], ty: &str, bounds: bool) -> usize {
        let bytes: Vec<u8> = data.iter().flatten().flat_map(|f| f.to_le_bytes()).collect();
        let view = self.view(&bytes, Some(ARRAY_BUFFER));
        let min_max = bounds.then(|| {
            let mut lo = [f32::INFINITY; N];
            let mut hi = [f32::NEG_INFINITY; N];
            for v in data {
                for k in 0..N {
                    lo[k] = lo[k].min(v[k]);
                    hi[k] = hi[k].max(v[k]);
                }
            }
            (json!(lo.map(f64::from).to_vec()), json!(hi.map(f64::from).to_vec()))
        });
        self.accessor(view, FLOAT, data.len(), ty, min_max)
    }

    /// The sphere's accessors as a primitive's `attributes` object and its index accessor.
    fn sphere(&mut self, m: &Mesh) -> (Value, usize) {
        let pos = self.floats(&m.positions, "VEC3", true);
        let nrm = self.floats(&m.normals, "VEC3", false);
        let uv = self.floats(&m.uv0, "VEC2", false);
        // Every mesh here has fewer than 65536 vertices.
        let bytes: Vec<u8> = m.indices.iter().flat_map(|&i| (i as u16).to_le_bytes()).collect();
        let view = self.view(&bytes, Some(ELEMENT_ARRAY_BUFFER));
        let idx = self.accessor(view, UNSIGNED_SHORT, m.indices.len(), "SCALAR", None);
        (json!({ "POSITION": pos, "NORMAL": nrm, "TEXCOORD_0": uv }), idx)
    }

    /// As `sphere`, with a TANGENT attribute too (for normal maps and anisotropy).
    fn mesh_with_tangents(&mut self, m: &Mesh) -> Prim {
        let (mut attributes, indices) = self.sphere(m);
        let tangents = m.tangents.as_deref().expect("the sphere and the quad have tangents");
        attributes["TANGENT"] = json!(self.floats(tangents, "VEC4", false));
        Prim { attributes, indices }
    }

    /// The finished file: `doc` gets the buffer, views and accessors.
    fn finish(mut self, mut doc: Value) -> Vec<u8> {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        doc["buffers"] = json!([{ "byteLength": self.bin.len() }]);
        doc["bufferViews"] = Value::Array(self.buffer_views);
        doc["accessors"] = Value::Array(self.accessors);
        let json_bytes = serde_json::to_vec(&doc).expect("a glTF document is plain JSON");
        lacquer_importer::glb::write(&json_bytes, &self.bin)
    }
}

fn asset() -> Value {
    json!({ "version": "2.0", "generator": "lacquer generate-samples" })
}

// ---------------------------------------------------------------------------------------
// The samples.

/// 5x5 spheres: metallic 0..1 along x (columns), roughness 0..1 along y (rows).
fn metal_rough_grid() -> Vec<u8> {
    let mut b = GlbBuilder::default();
    let (attributes, indices) = b.sphere(&uv_sphere(0.4, 32, 16, 1.0));
    let (mut materials, mut meshes, mut nodes, mut children) = (vec![], vec![], vec![json!(null)], vec![]);
    for row in 0..5 {
        for col in 0..5 {
            let metal = col as f64 / 4.0;
            let rough = row as f64 / 4.0;
            let name = format!("metal {metal:.2} rough {rough:.2}");
            materials.push(json!({
                "name": name,
                "pbrMetallicRoughness": {
                    "baseColorFactor": [0.9, 0.6, 0.2, 1.0],
                    "metallicFactor": metal,
                    "roughnessFactor": rough,
                },
            }));
            let i = meshes.len();
            meshes.push(json!({
                "name": name,
                "primitives": [{ "attributes": attributes.clone(), "indices": indices, "material": i }],
            }));
            children.push(nodes.len());
            nodes.push(json!({
                "name": name,
                "mesh": i,
                "translation": [col as f64 - 2.0, row as f64 - 2.0, 0.0],
            }));
        }
    }
    nodes[0] = json!({ "name": "metal_rough_grid", "children": children });
    b.finish(json!({
        "asset": asset(),
        "scene": 0,
        "scenes": [{ "name": "metal_rough_grid", "nodes": [0] }],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
    }))
}

/// The clearcoat factors of `clearcoat_sweep.glb`, left to right.
pub const CLEARCOAT_FACTORS: [f64; 5] = [0.0, 0.25, 0.5, 0.75, 1.0];
pub const CLEARCOAT_ROUGHNESS: f64 = 0.05;

/// A row of red rough spheres under clearcoat 0, 0.25, .. 1.
fn clearcoat_sweep() -> Vec<u8> {
    let mut b = GlbBuilder::default();
    let (attributes, indices) = b.sphere(&uv_sphere(0.4, 32, 16, 1.0));
    let (mut materials, mut meshes, mut nodes, mut children) = (vec![], vec![], vec![json!(null)], vec![]);
    for (i, &coat) in CLEARCOAT_FACTORS.iter().enumerate() {
        let name = format!("clearcoat {coat:.2}");
        materials.push(json!({
            "name": name,
            "pbrMetallicRoughness": {
                "baseColorFactor": [0.7, 0.06, 0.05, 1.0],
                "metallicFactor": 0.0,
                "roughnessFactor": 0.6,
            },
            "extensions": {
                "KHR_materials_clearcoat": {
                    "clearcoatFactor": coat,
                    "clearcoatRoughnessFactor": CLEARCOAT_ROUGHNESS,
                },
            },
        }));
        meshes.push(json!({
            "name": name,
            "primitives": [{ "attributes": attributes.clone(), "indices": indices, "material": i }],
        }));
        children.push(nodes.len());
        nodes.push(json!({ "name": name, "mesh": i, "translation": [i as f64 - 2.0, 0.0, 0.0] }));
    }
    nodes[0] = json!({ "name": "clearcoat_sweep", "children": children });
    b.finish(json!({
        "asset": asset(),
        "extensionsUsed": ["KHR_materials_clearcoat"],
        "scene": 0,
        "scenes": [{ "name": "clearcoat_sweep", "nodes": [0] }],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
    }))
}

const TEX: u32 = 64;
/// Tiles per texture side (the base colour checker and the metalness pattern).
const TILES: u32 = 8;

pub fn png(img: image::DynamicImage) -> Result<Vec<u8>, Error> {
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).map_err(|e| Error(format!("encoding a sample PNG: {e}")))?;
    Ok(out.into_inner())
}

fn dark_tile(x: u32, y: u32) -> bool {
    let t = TEX / TILES;
    (x / t + y / t) % 2 == 1
}

/// A tileable height field in [0, 1]: a rounded dome in every tile, a groove between.
fn height(x: i64, y: i64) -> f64 {
    let t = (TEX / TILES) as i64;
    let (x, y) = (x.rem_euclid(TEX as i64), y.rem_euclid(TEX as i64));
    let c = (t as f64 - 1.0) / 2.0;
    let dx = (x % t) as f64 - c;
    let dy = (y % t) as f64 - c;
    let r2 = (dx * dx + dy * dy) / (c * c);
    if r2 >= 1.0 {
        0.0
    } else {
        let s = 1.0 - r2;
        s * s * (3.0 - 2.0 * s)
    }
}

/// Base colour (sRGB checker), normal map (from `height`) and metallic-roughness textures.
fn textures() -> Result<[Vec<u8>; 3], Error> {
    let base = image::RgbImage::from_fn(TEX, TEX, |x, y| {
        if dark_tile(x, y) {
            image::Rgb([38, 104, 116])
        } else {
            image::Rgb([232, 220, 196])
        }
    });
    // glTF tangent space: +X right (u), +Y up (towards decreasing v, i.e. up the image).
    const STRENGTH: f64 = 2.5;
    let normal = image::RgbImage::from_fn(TEX, TEX, |x, y| {
        let (x, y) = (x as i64, y as i64);
        let dhdx = (height(x + 1, y) - height(x - 1, y)) / 2.0;
        let dhdy_down = (height(x, y + 1) - height(x, y - 1)) / 2.0;
        let n = [-STRENGTH * dhdx, STRENGTH * dhdy_down, 1.0];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        let enc = |c: f64| ((c / len * 0.5 + 0.5) * 255.0).round().clamp(0.0, 255.0) as u8;
        image::Rgb([enc(n[0]), enc(n[1]), enc(n[2])])
    });
    // R unused (occlusion would live there), G roughness 0.15..0.85 down the image,
    // B metalness: the dark tiles are metal.
    let mr = image::RgbImage::from_fn(TEX, TEX, |x, y| {
        let rough = 0.15 + 0.7 * y as f64 / (TEX - 1) as f64;
        let metal = if dark_tile(x, y) { 255 } else { 0 };
        image::Rgb([255, (rough * 255.0).round() as u8, metal])
    });
    Ok([
        png(image::DynamicImage::ImageRgb8(base))?,
        png(image::DynamicImage::ImageRgb8(normal))?,
        png(image::DynamicImage::ImageRgb8(mr))?,
    ])
}

/// One sphere with base colour, normal and metallic-roughness textures.
fn textured_normal() -> Result<Vec<u8>, Error> {
    let mut b = GlbBuilder::default();
    // u runs 0..2 around so that the tiles come out square (the circumference is twice
    // the pole-to-pole length); the sampler repeats.
    let (attributes, indices) = b.sphere(&uv_sphere(0.8, 48, 24, 2.0));
    let [base, normal, mr] = textures()?;
    let names = ["base_color_checker", "normal_domes", "metal_rough_tiles"];
    let images: Vec<Value> = [base, normal, mr]
        .iter()
        .zip(names)
        .map(|(bytes, name)| json!({ "name": name, "mimeType": "image/png", "bufferView": b.view(bytes, None) }))
        .collect();
    let textures: Vec<Value> = (0..3).map(|i| json!({ "name": names[i], "sampler": 0, "source": i })).collect();
    Ok(b.finish(json!({
        "asset": asset(),
        "scene": 0,
        "scenes": [{ "name": "textured_normal", "nodes": [0] }],
        "nodes": [{ "name": "textured sphere", "mesh": 0 }],
        "meshes": [{
            "name": "textured sphere",
            "primitives": [{ "attributes": attributes, "indices": indices, "material": 0 }],
        }],
        "materials": [{
            "name": "checker tiles with domes",
            "pbrMetallicRoughness": {
                "baseColorTexture": { "index": 0 },
                "metallicFactor": 1.0,
                "roughnessFactor": 1.0,
                "metallicRoughnessTexture": { "index": 2 },
            },
            "normalTexture": { "index": 1, "scale": 1.0 },
        }],
        "textures": textures,
        "images": images,
        // 9729 LINEAR, 10497 REPEAT.
        "samplers": [{ "magFilter": 9729, "minFilter": 9729, "wrapS": 10497, "wrapT": 10497 }],
    })))
}

/// A sphere with three `size` x `size` 8-bit textures, mipmapped: sRGB base colour, a
/// normal map and metallic-roughness (a benchmark of texture memory, not a sample).
pub fn textured_large(size: u32) -> Result<Vec<u8>, Error> {
    let mut b = GlbBuilder::default();
    let (attributes, indices) = b.sphere(&uv_sphere(0.8, 48, 24, 2.0));
    let s = size as f64;
    let base = image::RgbImage::from_fn(size, size, |x, y| {
        image::Rgb([(x * 255 / size) as u8, (y * 255 / size) as u8, ((x ^ y) & 0xff) as u8])
    });
    let normal = image::RgbImage::from_fn(size, size, |x, y| {
        let (u, v) = (x as f64 / s * 64.0, y as f64 / s * 64.0);
        let n = [0.3 * (u * std::f64::consts::TAU).sin(), 0.3 * (v * std::f64::consts::TAU).sin(), 1.0];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        let enc = |c: f64| ((c / len * 0.5 + 0.5) * 255.0).round().clamp(0.0, 255.0) as u8;
        image::Rgb([enc(n[0]), enc(n[1]), enc(n[2])])
    });
    let mr = image::RgbImage::from_fn(size, size, |x, y| image::Rgb([255, (y * 255 / size) as u8, (x * 255 / size) as u8]));
    let names = ["base_color", "normal", "metal_rough"];
    let images: Vec<Value> = [base, normal, mr]
        .into_iter()
        .zip(names)
        .map(|(img, name)| {
            let bytes = png(image::DynamicImage::ImageRgb8(img))?;
            Ok(json!({ "name": name, "mimeType": "image/png", "bufferView": b.view(&bytes, None) }))
        })
        .collect::<Result<_, Error>>()?;
    let textures: Vec<Value> = (0..3).map(|i| json!({ "name": names[i], "sampler": 0, "source": i })).collect();
    Ok(b.finish(json!({
        "asset": asset(),
        "scene": 0,
        "scenes": [{ "name": "textured_large", "nodes": [0] }],
        "nodes": [{ "name": "textured sphere", "mesh": 0 }],
        "meshes": [{
            "name": "textured sphere",
            "primitives": [{ "attributes": attributes, "indices": indices, "material": 0 }],
        }],
        "materials": [{
            "name": "large textures",
            "pbrMetallicRoughness": {
                "baseColorTexture": { "index": 0 },
                "metallicRoughnessTexture": { "index": 2 },
            },
            "normalTexture": { "index": 1 },
        }],
        "textures": textures,
        "images": images,
        // 9729 LINEAR, 9987 LINEAR_MIPMAP_LINEAR, 10497 REPEAT.
        "samplers": [{ "magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497 }],
    })))
}

// ---------------------------------------------------------------------------------------
// Shared pieces of the extension sweeps and the talk's materials.

/// A primitive's attributes and index accessor, shared by every mesh that draws it.
struct Prim {
    attributes: Value,
    indices: usize,
}

/// A quad in the XY plane facing +Z, centred at the origin, `w` x `h`; u runs 0..`u_max`
/// left to right, v 0..`v_max` top to bottom (glTF's UV origin is the image's top left).
fn quad(w: f64, h: f64, u_max: f64, v_max: f64) -> Mesh {
    let (x, y) = ((w / 2.0) as f32, (h / 2.0) as f32);
    let (u, v) = (u_max as f32, v_max as f32);
    Mesh {
        positions: vec![[-x, y, 0.0], [-x, -y, 0.0], [x, -y, 0.0], [x, y, 0.0]],
        normals: vec![[0.0, 0.0, 1.0]; 4],
        uv0: vec![[0.0, 0.0], [0.0, v], [u, v], [u, 0.0]],
        tangents: Some(vec![[1.0, 0.0, 0.0, 1.0]; 4]),
        indices: vec![0, 1, 2, 0, 2, 3],
        ..Default::default()
    }
}

/// The glTF document under construction: one mesh and one node per placed object, every
/// node a child of node 0, the scene's root.
struct SceneDoc {
    b: GlbBuilder,
    materials: Vec<Value>,
    meshes: Vec<Value>,
    nodes: Vec<Value>,
    children: Vec<usize>,
    images: Vec<Value>,
    textures: Vec<Value>,
}

/// Rotation by `angle` radians about +X as a glTF quaternion (x, y, z, w).
fn rot_x(angle: f64) -> [f64; 4] {
    [det_sin(angle / 2.0), 0.0, 0.0, det_cos(angle / 2.0)]
}

impl SceneDoc {
    fn new() -> Self {
        SceneDoc {
            b: GlbBuilder::default(),
            materials: vec![],
            meshes: vec![],
            nodes: vec![json!(null)],
            children: vec![],
            images: vec![],
            textures: vec![],
        }
    }

    fn material(&mut self, name: &str, mut m: Value) -> usize {
        m["name"] = json!(name);
        self.materials.push(m);
        self.materials.len() - 1
    }

    /// A mesh and a node drawing `prim` with `material` at `translation`.
    fn place(&mut self, name: &str, prim: &Prim, material: usize, translation: [f64; 3], rotation: Option<[f64; 4]>) {
        let mesh = self.meshes.len();
        self.meshes.push(json!({
            "name": name,
            "primitives": [{ "attributes": prim.attributes.clone(), "indices": prim.indices, "material": material }],
        }));
        let mut node = json!({ "name": name, "mesh": mesh, "translation": translation.to_vec() });
        if let Some(r) = rotation {
            node["rotation"] = json!(r.to_vec());
        }
        self.children.push(self.nodes.len());
        self.nodes.push(node);
    }

    /// A node without a mesh (a light), child of the root.
    fn node(&mut self, node: Value) {
        self.children.push(self.nodes.len());
        self.nodes.push(node);
    }

    /// An embedded PNG and a texture of it with sampler 0; the texture's index.
    fn texture(&mut self, name: &str, png: &[u8]) -> usize {
        let view = self.b.view(png, None);
        self.images.push(json!({ "name": name, "mimeType": "image/png", "bufferView": view }));
        self.textures.push(json!({ "name": name, "sampler": 0, "source": self.images.len() - 1 }));
        self.textures.len() - 1
    }

    /// Rows of spheres, the first row on top, each row centred on x = 0, one unit apart;
    /// every material named (and its mesh and node) with the given name.
    fn sphere_rows(&mut self, prim: &Prim, rows: Vec<Vec<(String, Value)>>) {
        let n = rows.len();
        for (r, row) in rows.into_iter().enumerate() {
            let cols = row.len();
            for (c, (name, m)) in row.into_iter().enumerate() {
                let x = c as f64 - (cols as f64 - 1.0) / 2.0;
                let y = (n as f64 - 1.0) / 2.0 - r as f64;
                let i = self.material(&name, m);
                self.place(&name, prim, i, [x, y, 0.0], None);
            }
        }
    }

    /// A checkerboard wall behind the rows (at z = -1.5) and a floor under them,
    /// `half_width` to either side, from y = `floor_y` up to `top_y`.
    fn backdrop(&mut self, half_width: f64, floor_y: f64, top_y: f64) -> Result<(), Error> {
        let checker = image::RgbImage::from_fn(TEX, TEX, |x, y| {
            if dark_tile(x, y) {
                image::Rgb([40, 40, 46])
            } else {
                image::Rgb([214, 214, 206])
            }
        });
        let tex = self.texture("backdrop_checker", &png(image::DynamicImage::ImageRgb8(checker))?);
        let m = self.material(
            "backdrop checker",
            json!({
                "pbrMetallicRoughness": {
                    "baseColorTexture": { "index": tex },
                    "metallicFactor": 0.0,
                    "roughnessFactor": 0.9,
                },
            }),
        );
        // Tiles of a quarter unit: 8 tiles per texture repeat, so 2 repeats per unit.
        let (w, wall_h, floor_d) = (2.0 * half_width, top_y - floor_y, 3.0);
        let wall = quad(w, wall_h, w / 2.0, wall_h / 2.0);
        let floor = quad(w, floor_d, w / 2.0, floor_d / 2.0);
        let wall = self.b.mesh_with_tangents(&wall);
        let floor = self.b.mesh_with_tangents(&floor);
        self.place("backdrop wall", &wall, m, [0.0, (floor_y + top_y) / 2.0, -1.5], None);
        // -90 degrees about X turns the quad's +Z normal to +Y.
        self.place("backdrop floor", &floor, m, [0.0, floor_y, 0.0], Some(rot_x(-PI / 2.0)));
        Ok(())
    }

    /// The finished file; `extra` holds further top-level members (root extensions).
    fn finish(mut self, scene: &str, used: &[&str], extra: Value) -> Vec<u8> {
        self.nodes[0] = json!({ "name": scene, "children": self.children });
        let mut doc = json!({
            "asset": asset(),
            "extensionsUsed": used,
            "scene": 0,
            "scenes": [{ "name": scene, "nodes": [0] }],
            "nodes": self.nodes,
            "meshes": self.meshes,
            "materials": self.materials,
        });
        if !self.textures.is_empty() {
            doc["textures"] = Value::Array(self.textures);
            doc["images"] = Value::Array(self.images);
            // 9729 LINEAR, 10497 REPEAT.
            doc["samplers"] = json!([{ "magFilter": 9729, "minFilter": 9729, "wrapS": 10497, "wrapT": 10497 }]);
        }
        if let Value::Object(extra) = extra {
            for (k, v) in extra {
                doc[k] = v;
            }
        }
        self.b.finish(doc)
    }
}

/// A core metallic-roughness material with extensions.
fn pbr(base: [f64; 4], metal: f64, rough: f64, extensions: Value) -> Value {
    json!({
        "pbrMetallicRoughness": { "baseColorFactor": base, "metallicFactor": metal, "roughnessFactor": rough },
        "extensions": extensions,
    })
}

fn rgb_name(c: [f64; 3]) -> String {
    format!("{:.2} {:.2} {:.2}", c[0], c[1], c[2])
}

/// The sphere of the sweeps: radius 0.4, one unit apart.
fn sweep_sphere(b: &mut GlbBuilder) -> Prim {
    let (attributes, indices) = b.sphere(&uv_sphere(0.4, 32, 16, 1.0));
    Prim { attributes, indices }
}

const FIVE: [f64; 5] = [0.0, 0.25, 0.5, 0.75, 1.0];

// ---------------------------------------------------------------------------------------
// A. One sweep per glTF extension.

/// Iridescence factor across (columns), film thickness down (rows), on a dark dielectric.
fn ext_iridescence() -> Result<Vec<u8>, Error> {
    let mut d = SceneDoc::new();
    let prim = sweep_sphere(&mut d.b);
    let rows = [200.0, 350.0, 500.0, 650.0, 800.0]
        .map(|t: f64| {
            FIVE.map(|f| {
                (
                    format!("iridescence {f:.2} thickness {t:.0}"),
                    pbr(
                        [0.02, 0.02, 0.02, 1.0],
                        0.0,
                        0.15,
                        json!({ "KHR_materials_iridescence": {
                            "iridescenceFactor": f,
                            "iridescenceIor": 1.3,
                            "iridescenceThicknessMinimum": 100.0,
                            "iridescenceThicknessMaximum": t,
                        } }),
                    ),
                )
            })
            .to_vec()
        })
        .to_vec();
    d.sphere_rows(&prim, rows);
    Ok(d.finish("ext_iridescence", &["KHR_materials_iridescence"], json!({})))
}

/// Transmission 0..1 on a clear, smooth dielectric, in front of the checker backdrop.
fn ext_transmission() -> Result<Vec<u8>, Error> {
    let mut d = SceneDoc::new();
    let prim = sweep_sphere(&mut d.b);
    let row = FIVE
        .map(|f| {
            (
                format!("transmission {f:.2}"),
                pbr([0.95, 0.95, 0.95, 1.0], 0.0, 0.1, json!({ "KHR_materials_transmission": { "transmissionFactor": f } })),
            )
        })
        .to_vec();
    d.sphere_rows(&prim, vec![row]);
    d.backdrop(3.0, -0.5, 1.0)?;
    Ok(d.finish("ext_transmission", &["KHR_materials_transmission"], json!({})))
}

/// Transmission 1 with a volume: thickness (row 1), attenuation distance (row 2) and
/// attenuation colour (row 3), in front of the checker backdrop.
fn ext_volume() -> Result<Vec<u8>, Error> {
    const COLOR: [f64; 3] = [0.9, 0.35, 0.1];
    const DISTANCE: f64 = 0.4;
    const THICKNESS: f64 = 0.8;
    let mut d = SceneDoc::new();
    let prim = sweep_sphere(&mut d.b);
    let glass = |thickness: f64, color: [f64; 3], distance: f64| {
        pbr(
            [1.0, 1.0, 1.0, 1.0],
            0.0,
            0.05,
            json!({
                "KHR_materials_transmission": { "transmissionFactor": 1.0 },
                "KHR_materials_volume": {
                    "thicknessFactor": thickness,
                    "attenuationColor": color,
                    "attenuationDistance": distance,
                },
            }),
        )
    };
    let thickness = [0.0, 0.2, 0.4, 0.6, 0.8].map(|t: f64| (format!("volume thickness {t:.2}"), glass(t, COLOR, DISTANCE)));
    let distance = [0.1, 0.2, 0.4, 0.8, 1.6].map(|a: f64| (format!("volume distance {a:.2}"), glass(THICKNESS, COLOR, a)));
    let color = [[0.9, 0.2, 0.2], [0.2, 0.9, 0.2], [0.2, 0.2, 0.9], [0.9, 0.9, 0.2], [0.5, 0.5, 0.5]]
        .map(|c| (format!("volume color {}", rgb_name(c)), glass(THICKNESS, c, DISTANCE)));
    d.sphere_rows(&prim, vec![thickness.to_vec(), distance.to_vec(), color.to_vec()]);
    d.backdrop(3.0, -1.5, 2.0)?;
    Ok(d.finish("ext_volume", &["KHR_materials_transmission", "KHR_materials_volume"], json!({})))
}

/// IOR 1.0 .. 2.5 on an opaque dark dielectric (row 1) and with transmission 1 (row 2).
fn ext_ior() -> Result<Vec<u8>, Error> {
    let mut d = SceneDoc::new();
    let prim = sweep_sphere(&mut d.b);
    let iors = [1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5];
    let opaque = iors.map(|n: f64| {
        (format!("ior {n:.2}"), pbr([0.05, 0.05, 0.05, 1.0], 0.0, 0.1, json!({ "KHR_materials_ior": { "ior": n } })))
    });
    let clear = iors.map(|n: f64| {
        (
            format!("ior {n:.2} transmission"),
            pbr(
                [1.0, 1.0, 1.0, 1.0],
                0.0,
                0.05,
                json!({ "KHR_materials_ior": { "ior": n }, "KHR_materials_transmission": { "transmissionFactor": 1.0 } }),
            ),
        )
    });
    d.sphere_rows(&prim, vec![opaque.to_vec(), clear.to_vec()]);
    d.backdrop(4.0, -1.0, 1.5)?;
    Ok(d.finish("ext_ior", &["KHR_materials_ior", "KHR_materials_transmission"], json!({})))
}

/// Specular factor across (columns), specular colour down (rows), on a dark dielectric.
fn ext_specular() -> Result<Vec<u8>, Error> {
    let mut d = SceneDoc::new();
    let prim = sweep_sphere(&mut d.b);
    let rows = [[1.0, 1.0, 1.0], [1.0, 0.2, 0.2], [0.2, 1.0, 0.2], [0.2, 0.2, 1.0], [2.0, 2.0, 2.0]]
        .map(|c| {
            FIVE.map(|f| {
                (
                    format!("specular {f:.2} color {}", rgb_name(c)),
                    pbr(
                        [0.05, 0.05, 0.05, 1.0],
                        0.0,
                        0.25,
                        json!({ "KHR_materials_specular": { "specularFactor": f, "specularColorFactor": c } }),
                    ),
                )
            })
            .to_vec()
        })
        .to_vec();
    d.sphere_rows(&prim, rows);
    Ok(d.finish("ext_specular", &["KHR_materials_specular"], json!({})))
}

/// Sheen roughness across (columns), sheen colour down (rows; the first has no sheen).
fn ext_sheen() -> Result<Vec<u8>, Error> {
    let mut d = SceneDoc::new();
    let prim = sweep_sphere(&mut d.b);
    let rows = [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [1.0, 0.3, 0.3], [0.3, 1.0, 0.3], [0.3, 0.3, 1.0]]
        .map(|c| {
            FIVE.map(|r| {
                (
                    format!("sheen {} rough {r:.2}", rgb_name(c)),
                    pbr(
                        [0.05, 0.05, 0.08, 1.0],
                        0.0,
                        0.7,
                        json!({ "KHR_materials_sheen": { "sheenColorFactor": c, "sheenRoughnessFactor": r } }),
                    ),
                )
            })
            .to_vec()
        })
        .to_vec();
    d.sphere_rows(&prim, rows);
    Ok(d.finish("ext_sheen", &["KHR_materials_sheen"], json!({})))
}

/// The anisotropy rotations of `ext_anisotropy.glb`, top row to bottom.
pub const ANISOTROPY_ROTATIONS: [f64; 3] = [0.0, PI / 4.0, PI / 2.0];

/// Anisotropy strength across (columns), rotation down (rows), on a brushed-looking metal;
/// the spheres carry TANGENT (u around the sphere), since nothing is normal mapped.
fn ext_anisotropy() -> Result<Vec<u8>, Error> {
    let mut d = SceneDoc::new();
    let prim = d.b.mesh_with_tangents(&uv_sphere(0.4, 32, 16, 1.0));
    let rows = ANISOTROPY_ROTATIONS
        .map(|rot| {
            FIVE.map(|s| {
                (
                    format!("anisotropy {s:.2} rotation {rot:.2}"),
                    pbr(
                        [0.95, 0.93, 0.88, 1.0],
                        1.0,
                        0.4,
                        json!({ "KHR_materials_anisotropy": { "anisotropyStrength": s, "anisotropyRotation": rot } }),
                    ),
                )
            })
            .to_vec()
        })
        .to_vec();
    d.sphere_rows(&prim, rows);
    Ok(d.finish("ext_anisotropy", &["KHR_materials_anisotropy"], json!({})))
}

/// Dispersion 0..1 on thick clear glass (transmission 1, volume thickness 0.8, IOR 1.7),
/// in front of the checker backdrop.
fn ext_dispersion() -> Result<Vec<u8>, Error> {
    let mut d = SceneDoc::new();
    let prim = sweep_sphere(&mut d.b);
    let row = FIVE
        .map(|f| {
            (
                format!("dispersion {f:.2}"),
                pbr(
                    [1.0, 1.0, 1.0, 1.0],
                    0.0,
                    0.0,
                    json!({
                        "KHR_materials_dispersion": { "dispersion": f },
                        "KHR_materials_ior": { "ior": 1.7 },
                        "KHR_materials_transmission": { "transmissionFactor": 1.0 },
                        "KHR_materials_volume": { "thicknessFactor": 0.8 },
                    }),
                ),
            )
        })
        .to_vec();
    d.sphere_rows(&prim, vec![row]);
    d.backdrop(3.0, -0.5, 1.0)?;
    Ok(d.finish(
        "ext_dispersion",
        &["KHR_materials_dispersion", "KHR_materials_ior", "KHR_materials_transmission", "KHR_materials_volume"],
        json!({}),
    ))
}

/// Diffuse transmission factor across (columns), its colour down (rows).
fn ext_diffuse_transmission() -> Result<Vec<u8>, Error> {
    let mut d = SceneDoc::new();
    let prim = sweep_sphere(&mut d.b);
    let rows = [[1.0, 1.0, 1.0], [1.0, 0.4, 0.1], [0.2, 0.6, 1.0]]
        .map(|c| {
            FIVE.map(|f| {
                (
                    format!("diffuse transmission {f:.2} color {}", rgb_name(c)),
                    pbr(
                        [0.8, 0.8, 0.8, 1.0],
                        0.0,
                        0.6,
                        json!({ "KHR_materials_diffuse_transmission": {
                            "diffuseTransmissionFactor": f,
                            "diffuseTransmissionColorFactor": c,
                        } }),
                    ),
                )
            })
            .to_vec()
        })
        .to_vec();
    d.sphere_rows(&prim, rows);
    Ok(d.finish("ext_diffuse_transmission", &["KHR_materials_diffuse_transmission"], json!({})))
}

/// The emissive strengths of `ext_emissive_strength.glb`, left to right.
pub const EMISSIVE_STRENGTHS: [f64; 5] = [0.0, 0.5, 1.0, 2.0, 4.0];
pub const EMISSIVE_FACTOR: [f64; 3] = [1.0, 0.45, 0.1];

/// Emissive strength 0..4 over one emissive colour, on a dark dielectric.
fn ext_emissive_strength() -> Result<Vec<u8>, Error> {
    let mut d = SceneDoc::new();
    let prim = sweep_sphere(&mut d.b);
    let row = EMISSIVE_STRENGTHS
        .map(|s| {
            let mut m = pbr(
                [0.05, 0.05, 0.05, 1.0],
                0.0,
                0.5,
                json!({ "KHR_materials_emissive_strength": { "emissiveStrength": s } }),
            );
            m["emissiveFactor"] = json!(EMISSIVE_FACTOR);
            (format!("emissive strength {s:.2}"), m)
        })
        .to_vec();
    d.sphere_rows(&prim, vec![row]);
    Ok(d.finish("ext_emissive_strength", &["KHR_materials_emissive_strength"], json!({})))
}

/// A texture whose orientation shows: a checker tinted red (top left), green (top right),
/// blue (bottom left) and yellow (bottom right), with a white bar along the top edge.
fn quadrant_texture() -> Result<Vec<u8>, Error> {
    let img = image::RgbImage::from_fn(TEX, TEX, |x, y| {
        if y < TEX / 16 {
            return image::Rgb([250, 250, 250]);
        }
        let tint: [u32; 3] = match (x < TEX / 2, y < TEX / 2) {
            (true, true) => [230, 40, 40],
            (false, true) => [40, 200, 60],
            (true, false) => [50, 80, 230],
            (false, false) => [230, 210, 40],
        };
        let k = if dark_tile(x, y) { 2 } else { 4 };
        image::Rgb(tint.map(|c| (c * k / 4) as u8))
    });
    png(image::DynamicImage::ImageRgb8(img))
}

/// A material name and its KHR_texture_transform: offset, rotation, scale.
type Transform = (String, [f64; 2], f64, [f64; 2]);

/// The texture transforms of `ext_texture_transform.glb`, one row each of offsets,
/// rotations and scales.
fn texture_transforms() -> Vec<Vec<Transform>> {
    let offsets = [[0.0, 0.0], [0.25, 0.0], [0.0, 0.25], [0.5, 0.5]];
    let rotations = [0.0, PI / 6.0, PI / 4.0, PI / 2.0];
    let scales = [[1.0, 1.0], [2.0, 2.0], [0.5, 0.5], [2.0, 1.0]];
    vec![
        offsets.iter().map(|&o| (format!("offset {:.2} {:.2}", o[0], o[1]), o, 0.0, [1.0, 1.0])).collect(),
        rotations.iter().map(|&r| (format!("rotation {r:.2}"), [0.0, 0.0], r, [1.0, 1.0])).collect(),
        scales.iter().map(|&s| (format!("scale {:.2} {:.2}", s[0], s[1]), [0.0, 0.0], 0.0, s)).collect(),
    ]
}

/// Textured quads, one per transform: offsets (row 1), rotations (row 2), scales (row 3).
fn ext_texture_transform() -> Result<Vec<u8>, Error> {
    let mut d = SceneDoc::new();
    let tex = d.texture("quadrants", &quadrant_texture()?);
    let prim = d.b.mesh_with_tangents(&quad(0.8, 0.8, 1.0, 1.0));
    let rows = texture_transforms();
    let n = rows.len();
    for (r, row) in rows.into_iter().enumerate() {
        let cols = row.len();
        for (c, (name, offset, rotation, scale)) in row.into_iter().enumerate() {
            let m = d.material(
                &name,
                json!({
                    "pbrMetallicRoughness": {
                        "baseColorTexture": {
                            "index": tex,
                            "extensions": { "KHR_texture_transform": {
                                "offset": offset, "rotation": rotation, "scale": scale,
                            } },
                        },
                        "metallicFactor": 0.0,
                        "roughnessFactor": 0.8,
                    },
                }),
            );
            let (x, y) = (c as f64 - (cols as f64 - 1.0) / 2.0, (n as f64 - 1.0) / 2.0 - r as f64);
            d.place(&name, &prim, m, [x, y, 0.0], None);
        }
    }
    Ok(d.finish("ext_texture_transform", &["KHR_texture_transform"], json!({})))
}

/// A row of spheres (roughness 0.1 .. 0.9) on a floor under a point, a spot and a
/// directional light.
fn ext_lights_punctual() -> Result<Vec<u8>, Error> {
    let mut d = SceneDoc::new();
    let prim = sweep_sphere(&mut d.b);
    let row = [0.1, 0.3, 0.5, 0.7, 0.9]
        .map(|r: f64| (format!("lit roughness {r:.2}"), pbr([0.5, 0.5, 0.5, 1.0], 0.0, r, json!({}))))
        .to_vec();
    d.sphere_rows(&prim, vec![row]);
    for m in &mut d.materials {
        m.as_object_mut().unwrap().remove("extensions");
    }
    let floor_m = d.material(
        "floor",
        json!({ "pbrMetallicRoughness": {
        "baseColorFactor": [0.25, 0.25, 0.25, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.8,
    } }),
    );
    let floor = d.b.mesh_with_tangents(&quad(6.0, 3.0, 1.0, 1.0));
    d.place("floor", &floor, floor_m, [0.0, -0.4, 0.0], Some(rot_x(-PI / 2.0)));
    let lights = json!([
        { "name": "point", "type": "point", "color": [1.0, 0.8, 0.6], "intensity": 4.0, "range": 10.0 },
        { "name": "spot", "type": "spot", "color": [0.6, 0.8, 1.0], "intensity": 8.0,
          "spot": { "innerConeAngle": 0.25, "outerConeAngle": 0.45 } },
        { "name": "sun", "type": "directional", "color": [1.0, 1.0, 1.0], "intensity": 1.0 },
    ]);
    let light = |name: &str, i: usize, t: [f64; 3], r: [f64; 4]| json!({ "name": name, "translation": t, "rotation": r, "extensions": { "KHR_lights_punctual": { "light": i } } });
    d.node(light("point light", 0, [-1.5, 1.5, 1.5], [0.0, 0.0, 0.0, 1.0]));
    // Straight down, just in front of the second sphere from the right.
    d.node(light("spot light", 1, [1.0, 2.5, 0.8], rot_x(-PI / 2.0)));
    // Travelling down and away from the camera (which starts on +Z).
    d.node(light("sun", 2, [0.0, 3.0, 3.0], rot_x(-PI / 4.0)));
    Ok(d.finish(
        "ext_lights_punctual",
        &["KHR_lights_punctual"],
        json!({ "extensions": { "KHR_lights_punctual": { "lights": lights } } }),
    ))
}

// ---------------------------------------------------------------------------------------
// B. The materials of "Practical Multilayered Materials" as native layered materials.

fn bind<T>(texture: usize, channels: Channels, factor: T) -> TextureBinding<T> {
    TextureBinding { texture, channels, factor, uv_set: 0, uv_transform: None }
}

/// Weave: tows `TOW` texels wide, a 2/2 twill (each tow over two, under two, shifted by
/// one per row), so the 64-texel texture holds two periods each way and tiles.
const TOW: i64 = 8;

/// Whether the tow on top at texel (x, y) runs vertically (the warp, along v) and the
/// tow's height there in [0, 1] (a rounded crown, dipping where it goes under).
fn weave(x: i64, y: i64) -> (bool, f64) {
    let (x, y) = (x.rem_euclid(TEX as i64), y.rem_euclid(TEX as i64));
    let (i, j) = (x / TOW, y / TOW);
    let warp = (i + j).rem_euclid(4) < 2;
    let fx = ((x % TOW) as f64 + 0.5) / TOW as f64;
    let fy = ((y % TOW) as f64 + 0.5) / TOW as f64;
    let (across, along) = if warp { (fx, fy) } else { (fy, fx) };
    let crown = 4.0 * across * (1.0 - across);
    let dip = 0.75 + 0.25 * 4.0 * along * (1.0 - along);
    (warp, crown * dip)
}

/// A tangent-space normal map (glTF: +X right, +Y up the image) of a height field.
fn normal_map(h: impl Fn(i64, i64) -> f64, strength: f64) -> image::RgbImage {
    image::RgbImage::from_fn(TEX, TEX, |x, y| {
        let (x, y) = (x as i64, y as i64);
        let dhdx = (h(x + 1, y) - h(x - 1, y)) / 2.0;
        let dhdy_down = (h(x, y + 1) - h(x, y - 1)) / 2.0;
        let n = [-strength * dhdx, strength * dhdy_down, 1.0];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        let enc = |c: f64| ((c / len * 0.5 + 0.5) * 255.0).round().clamp(0.0, 255.0) as u8;
        image::Rgb([enc(n[0]), enc(n[1]), enc(n[2])])
    })
}

fn byte(v: f64) -> u8 {
    (v * 255.0).round().clamp(0.0, 255.0) as u8
}

/// Carbon fiber: albedo (sRGB), normal, metallic-roughness (G roughness, B metal 0) and
/// anisotropy (glTF's layout: RG direction along the tow on top, B strength).
fn carbon_textures() -> Result<[Vec<u8>; 4], Error> {
    let albedo = image::RgbImage::from_fn(TEX, TEX, |x, y| {
        let (warp, h) = weave(x as i64, y as i64);
        // Dark grey fibre, the weft a shade lighter; darker where the tows go under.
        let v = if warp { 0.14 } else { 0.17 } + 0.12 * h;
        image::Rgb([byte(v), byte(v), byte(v + 0.015)])
    });
    let normal = normal_map(|x, y| weave(x, y).1, 3.0);
    let mr = image::RgbImage::from_fn(TEX, TEX, |x, y| {
        let (_, h) = weave(x as i64, y as i64);
        image::Rgb([255, byte(0.25 + 0.35 * (1.0 - h)), 0])
    });
    let aniso = image::RgbImage::from_fn(TEX, TEX, |x, y| {
        let (warp, h) = weave(x as i64, y as i64);
        // Direction (0, 1) (up the image) for the warp, (1, 0) for the weft; [-1, 1] -> [0, 1].
        let (r, g) = if warp { (128, 255) } else { (255, 128) };
        image::Rgb([r, g, byte(0.4 + 0.6 * h)])
    });
    let [albedo, normal, mr, aniso] = [albedo, normal, mr, aniso].map(image::DynamicImage::ImageRgb8).map(png);
    Ok([albedo?, normal?, mr?, aniso?])
}

/// Plank-cut wood (sRGB): rings running along v, wobbling, light early wood and dark
/// late wood; periodic in both directions so the sphere's seam does not show.
fn wood_texture() -> Result<Vec<u8>, Error> {
    let img = image::RgbImage::from_fn(TEX, TEX, |x, y| {
        let (u, v) = (x as f64 / TEX as f64, y as f64 / TEX as f64);
        let phase = 6.0 * u + 0.35 * det_sin(2.0 * PI * v) + 0.1 * det_sin(2.0 * PI * (3.0 * v + 2.0 * u));
        let t = phase - phase.floor();
        // Late wood: a narrow smooth band.
        let s = if t < 0.7 { 0.0 } else { ((t - 0.7) / 0.3 * 2.0 - 1.0).abs() };
        let late = 1.0 - s * s * (3.0 - 2.0 * s);
        let late = if t < 0.7 { 0.0 } else { late };
        let light = [0.78, 0.56, 0.34];
        let dark = [0.46, 0.27, 0.13];
        let c = [0, 1, 2].map(|k| byte(light[k] + (dark[k] - light[k]) * late));
        image::Rgb(c)
    });
    png(image::DynamicImage::ImageRgb8(img))
}

/// Thin-film thickness (G; R and B the same): smooth oily bands.
fn film_texture() -> Result<Vec<u8>, Error> {
    let img = image::RgbImage::from_fn(TEX, TEX, |x, y| {
        let (u, v) = (x as f64 / TEX as f64, y as f64 / TEX as f64);
        let t = 0.5 + 0.5 * det_sin(2.0 * PI * (2.0 * v + 0.3 * det_sin(2.0 * PI * u)));
        let b = byte(t);
        image::Rgb([b, b, b])
    });
    png(image::DynamicImage::ImageRgb8(img))
}

/// The clear coat of the talk's art setup: albedo none, non-metal specular,
/// transmittance 1, absorption (0.98, 0.89, 0.83) (over the layer's own thickness),
/// low roughness.
fn clear_layer(name: &str, absorption: [f32; 3]) -> Layer {
    const THICKNESS: f32 = 0.05;
    Layer {
        name: name.into(),
        surface: Surface { roughness: Param::Constant(0.05), ..Default::default() },
        macro_: Macro { density: Param::Constant(1.0), thickness: Param::Constant(THICKNESS) },
        medium: Medium {
            albedo: Param::Constant([0.0; 3]),
            metalness: Param::Constant(0.0),
            transmittance: Param::Constant(1.0),
            absorption: Absorption { color: absorption, distance: Some(THICKNESS) },
            ..Default::default()
        },
        thin_film: None,
    }
}

/// Gold (its linear F0).
const GOLD: [f32; 3] = [1.0, 0.71, 0.29];

fn metal_layer() -> Layer {
    Layer {
        name: "metal".into(),
        surface: Surface { roughness: Param::Constant(0.3), ..Default::default() },
        medium: Medium { albedo: Param::Constant(GOLD), metalness: Param::Constant(1.0), ..Default::default() },
        ..Default::default()
    }
}

/// Texture indices of the talk's procedural textures in `talk_materials.glb`.
struct TalkTextures {
    carbon_albedo: usize,
    carbon_normal: usize,
    carbon_mr: usize,
    carbon_aniso: usize,
    wood: usize,
    film: usize,
}

fn carbon_layer(t: &TalkTextures) -> Layer {
    Layer {
        name: "carbon fiber".into(),
        surface: Surface {
            normal: Some(bind(t.carbon_normal, Channels::Rgb, 1.0)),
            roughness: Param::Texture(bind(t.carbon_mr, Channels::G, 1.0)),
            anisotropy: Anisotropy {
                strength: Param::Texture(bind(t.carbon_aniso, Channels::B, 0.8)),
                rotation: 0.0,
                direction: Some(bind(t.carbon_aniso, Channels::Rg, 1.0)),
            },
        },
        medium: Medium {
            albedo: Param::Texture(bind(t.carbon_albedo, Channels::Rgb, [1.0; 3])),
            metalness: Param::Constant(0.0),
            ..Default::default()
        },
        ..Default::default()
    }
}

/// A transmissive glass layer of the given thickness.
fn glass_layer(name: &str, thickness: f32, scattering: f32, absorption: Absorption) -> Layer {
    Layer {
        name: name.into(),
        surface: Surface { roughness: Param::Constant(0.05), ..Default::default() },
        macro_: Macro { density: Param::Constant(1.0), thickness: Param::Constant(thickness) },
        medium: Medium {
            albedo: Param::Constant([0.0; 3]),
            metalness: Param::Constant(0.0),
            transmittance: Param::Constant(1.0),
            absorption,
            scattering: Param::Constant(scattering),
            ..Default::default()
        },
        thin_film: None,
    }
}

/// A talk material: its name, its layers (outermost first) and the core glTF members a
/// viewer without the extension falls back to (alphaMode lives there: the layers do not
/// hold it).
struct TalkMaterial {
    name: &'static str,
    layers: Vec<Layer>,
    alpha_blend: bool,
    core: Value,
}

fn core(base: [f64; 4], metal: f64, rough: f64) -> Value {
    json!({ "pbrMetallicRoughness": { "baseColorFactor": base, "metallicFactor": metal, "roughnessFactor": rough } })
}

fn carbon_core(t: &TalkTextures, rough: f64) -> Value {
    json!({
        "pbrMetallicRoughness": {
            "baseColorTexture": { "index": t.carbon_albedo },
            "metallicFactor": 1.0,
            "roughnessFactor": rough,
            "metallicRoughnessTexture": { "index": t.carbon_mr },
        },
        "normalTexture": { "index": t.carbon_normal },
    })
}

/// The talk's materials, row by row (metals and wood; carbon fiber; ice and glass).
fn talk_material_rows(t: &TalkTextures) -> Vec<Vec<TalkMaterial>> {
    let m = |name, layers, core| TalkMaterial { name, layers, alpha_blend: false, core };
    let thin_film_metal = Layer {
        thin_film: Some(ThinFilm {
            intensity: Param::Constant(1.0),
            ior: 1.33,
            thickness_min: 250.0,
            thickness_max: 450.0,
            thickness: Some(bind(t.film, Channels::G, 1.0)),
        }),
        ..metal_layer()
    };
    let wood = Layer {
        name: "wood".into(),
        surface: Surface { roughness: Param::Constant(0.7), ..Default::default() },
        medium: Medium {
            albedo: Param::Texture(bind(t.wood, Channels::Rgb, [1.0; 3])),
            metalness: Param::Constant(0.0),
            transmittance: Param::Constant(0.0),
            ..Default::default()
        },
        ..Default::default()
    };
    let ice = |name: &str, rough, thickness, albedo, transmittance, scattering, absorption: [f32; 3], distance| Layer {
        name: name.into(),
        surface: Surface { roughness: Param::Constant(rough), ..Default::default() },
        macro_: Macro { density: Param::Constant(1.0), thickness: Param::Constant(thickness) },
        medium: Medium {
            albedo: Param::Constant(albedo),
            metalness: Param::Constant(0.0),
            specular: Specular { ior: 1.31, ..Default::default() },
            transmittance: Param::Constant(transmittance),
            absorption: Absorption { color: absorption, distance: Some(distance) },
            scattering: Param::Constant(scattering),
            ..Default::default()
        },
        thin_film: None,
    };
    let gold4 = [1.0, 0.71, 0.29, 1.0];
    let wood_core = json!({ "pbrMetallicRoughness": {
        "baseColorTexture": { "index": t.wood }, "metallicFactor": 0.0, "roughnessFactor": 0.1,
    } });
    vec![
        vec![
            m("colored metal", vec![metal_layer()], core(gold4, 1.0, 0.3)),
            m("thin film covered colored metal", vec![thin_film_metal], core(gold4, 1.0, 0.3)),
            m("lacquered wood", vec![clear_layer("lacquer", [0.98, 0.89, 0.83]), wood], wood_core),
        ],
        vec![
            m("carbon fiber", vec![carbon_layer(t)], carbon_core(t, 1.0)),
            m("glazed carbon fiber", vec![clear_layer("glaze", [0.98, 0.89, 0.83]), carbon_layer(t)], carbon_core(t, 0.3)),
            m(
                "tinted glazed carbon fiber",
                vec![clear_layer("tinted glaze", [0.75, 0.2, 0.12]), carbon_layer(t)],
                carbon_core(t, 0.3),
            ),
        ],
        vec![
            m(
                "double-layered ice with scattering",
                vec![
                    ice("ice surface", 0.05, 0.1, [0.9, 0.95, 1.0], 1.0, 0.2, [0.9, 0.96, 1.0], 0.5),
                    ice("ice core", 0.35, 0.5, [0.85, 0.93, 1.0], 0.8, 1.5, [0.55, 0.8, 0.95], 0.4),
                ],
                core([0.85, 0.93, 1.0, 1.0], 0.0, 0.2),
            ),
            TalkMaterial {
                name: "glass hw blend",
                layers: vec![glass_layer("glass", 0.0, 0.0, Absorption::default())],
                alpha_blend: true,
                core: core([1.0, 1.0, 1.0, 0.15], 0.0, 0.05),
            },
            // Thin-walled tinted glass. The tint is absorption, which needs a path length
            // (the layer's thickness), but a substrate with thickness takes the refraction
            // path: so the tinted glass is a thin top layer over a clear substrate of no
            // thickness and no reflection of its own.
            TalkMaterial {
                name: "glass hw dual blend",
                layers: vec![
                    glass_layer("tinted glass", 0.02, 0.0, Absorption { color: [0.3, 0.75, 0.45], distance: Some(0.02) }),
                    Layer {
                        medium: Medium {
                            specular: Specular { strength: Param::Constant(0.0), ..Default::default() },
                            ..glass_layer("thin wall", 0.0, 0.0, Absorption::default()).medium
                        },
                        ..glass_layer("thin wall", 0.0, 0.0, Absorption::default())
                    },
                ],
                alpha_blend: true,
                core: core([0.3, 0.75, 0.45, 0.3], 0.0, 0.05),
            },
            m(
                "glass ss refraction",
                vec![glass_layer("glass", 0.8, 0.25, Absorption { color: [0.85, 0.95, 0.9], distance: Some(0.8) })],
                core([0.85, 0.95, 0.9, 1.0], 0.0, 0.05),
            ),
        ],
    ]
}

/// The talk's materials as `LACQUER_materials_layered` materials, one sphere each, in
/// three rows, in front of a checkerboard wall over a checkerboard floor.
fn talk_materials() -> Result<Vec<u8>, Error> {
    let mut d = SceneDoc::new();
    let [albedo, normal, mr, aniso] = carbon_textures()?;
    let t = TalkTextures {
        carbon_albedo: d.texture("carbon_albedo", &albedo),
        carbon_normal: d.texture("carbon_normal", &normal),
        carbon_mr: d.texture("carbon_metal_rough", &mr),
        carbon_aniso: d.texture("carbon_anisotropy", &aniso),
        wood: d.texture("wood_albedo", &wood_texture()?),
        film: d.texture("thin_film_thickness", &film_texture()?),
    };
    // u runs 0..2 around so that the texels come out square.
    let prim = d.b.mesh_with_tangents(&uv_sphere(0.4, 32, 16, 2.0));
    let rows: Vec<Vec<(String, Value)>> = talk_material_rows(&t)
        .into_iter()
        .map(|row| {
            row.into_iter()
                .map(|tm| {
                    let mut m = tm.core;
                    if tm.alpha_blend {
                        m["alphaMode"] = json!("BLEND");
                    }
                    // Through the text: `to_value` would widen every f32 to its f64 digits
                    // (0.71 -> 0.7099999785423279); the text holds the shortest f32 form.
                    let text = serde_json::to_string(&tm.layers).expect("a layer is plain JSON");
                    let layers: Value = serde_json::from_str(&text).expect("serde_json reads what it wrote");
                    m["extensions"] = json!({ LAYERED_EXTENSION: { "version": LAYERED_EXTENSION_VERSION, "layers": layers } });
                    (tm.name.to_string(), m)
                })
                .collect()
        })
        .collect();
    d.sphere_rows(&prim, rows);
    d.backdrop(3.0, -1.5, 2.0)?;
    Ok(d.finish("talk_materials", &[LAYERED_EXTENSION], json!({})))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chunks(glb: &[u8]) -> (Value, &[u8]) {
        let u32_at = |o: usize| u32::from_le_bytes(glb[o..o + 4].try_into().unwrap()) as usize;
        assert_eq!(&glb[0..4], b"glTF");
        assert_eq!(u32_at(4), 2);
        assert_eq!(u32_at(8), glb.len());
        let jlen = u32_at(12);
        assert_eq!(&glb[16..20], b"JSON");
        assert_eq!(jlen % 4, 0);
        let doc: Value = serde_json::from_slice(&glb[20..20 + jlen]).unwrap();
        let bstart = 20 + jlen;
        let blen = u32_at(bstart);
        assert_eq!(&glb[bstart + 4..bstart + 8], b"BIN\0");
        assert_eq!(blen % 4, 0);
        assert_eq!(bstart + 8 + blen, glb.len());
        (doc, &glb[bstart + 8..])
    }

    #[test]
    fn files_are_valid_glb_and_deterministic() {
        let a = build_all().unwrap();
        let b = build_all().unwrap();
        assert_eq!(a, b);
        for (name, bytes) in &a {
            let (doc, bin) = chunks(bytes);
            assert!(bytes.len() < MAX_SAMPLE_BYTES, "{name}: {} bytes", bytes.len());
            // Every extension the document uses anywhere is listed, and nothing else.
            let mut found = std::collections::BTreeSet::new();
            extension_names(&doc, &mut found);
            let used: std::collections::BTreeSet<String> = doc["extensionsUsed"]
                .as_array()
                .map(|a| a.iter().map(|v| v.as_str().unwrap().to_string()).collect())
                .unwrap_or_default();
            assert_eq!(found, used, "{name}");
            assert_eq!(doc["buffers"][0]["byteLength"].as_u64().unwrap() as usize, bin.len());
            for v in doc["bufferViews"].as_array().unwrap() {
                let end = v["byteOffset"].as_u64().unwrap() + v["byteLength"].as_u64().unwrap();
                assert!(end as usize <= bin.len());
            }
        }
        let (grid, _) = chunks(&a[0].1);
        assert_eq!(grid["materials"].as_array().unwrap().len(), 25);
        assert_eq!(grid["meshes"].as_array().unwrap().len(), 25);
        assert_eq!(grid["accessors"].as_array().unwrap().len(), 4);
        assert_eq!(grid["nodes"][0]["children"].as_array().unwrap().len(), 25);
        assert_eq!(grid["materials"][7]["name"], "metal 0.50 rough 0.25");
        let (coat, _) = chunks(&a[1].1);
        assert_eq!(coat["extensionsUsed"][0], "KHR_materials_clearcoat");
        assert_eq!(coat["materials"][3]["extensions"]["KHR_materials_clearcoat"]["clearcoatFactor"], 0.75);
        let (tex, bin) = chunks(&a[2].1);
        for img in tex["images"].as_array().unwrap() {
            let v = &tex["bufferViews"][img["bufferView"].as_u64().unwrap() as usize];
            let off = v["byteOffset"].as_u64().unwrap() as usize;
            let len = v["byteLength"].as_u64().unwrap() as usize;
            let decoded = image::load_from_memory(&bin[off..off + len]).unwrap();
            assert_eq!((decoded.width(), decoded.height()), (64, 64));
        }
    }

    fn extension_names(v: &Value, out: &mut std::collections::BTreeSet<String>) {
        match v {
            Value::Object(map) => {
                for (k, x) in map {
                    if k == "extensions" {
                        out.extend(x.as_object().unwrap().keys().cloned());
                    }
                    extension_names(x, out);
                }
            }
            Value::Array(a) => a.iter().for_each(|x| extension_names(x, out)),
            _ => {}
        }
    }

    #[test]
    fn every_file_is_named_in_the_list_and_written() {
        let all = build_all().unwrap();
        assert_eq!(all.iter().map(|(n, _)| *n).collect::<Vec<_>>(), SAMPLE_FILES.to_vec());
        for (name, _) in &all {
            if let Some(ext) = name.strip_prefix("ext_").and_then(|n| n.strip_suffix(".glb")) {
                let (doc, _) = chunks(&all.iter().find(|(n, _)| n == name).unwrap().1);
                let want = match ext {
                    "texture_transform" | "lights_punctual" => format!("KHR_{ext}"),
                    _ => format!("KHR_materials_{ext}"),
                };
                assert!(doc["extensionsUsed"].as_array().unwrap().contains(&json!(want)), "{name}: {want}");
            }
        }
    }

    #[test]
    fn quad_faces_its_normal_and_the_floor_turns_up() {
        let q = quad(2.0, 1.0, 1.0, 1.0);
        for t in q.indices.chunks(3) {
            let p = [t[0], t[1], t[2]].map(|i| glam::Vec3::from(q.positions[i as usize]));
            assert!((p[1] - p[0]).cross(p[2] - p[0]).z > 0.0);
        }
        let r = rot_x(-PI / 2.0);
        let q = glam::Quat::from_xyzw(r[0] as f32, r[1] as f32, r[2] as f32, r[3] as f32);
        assert!((q * glam::Vec3::Z - glam::Vec3::Y).length() < 1e-6);
        assert!((q * glam::Vec3::NEG_Z - glam::Vec3::NEG_Y).length() < 1e-6, "a spot under rot_x(-pi/2) points down");
    }

    #[test]
    fn weave_tiles_and_alternates() {
        for i in 0..TEX as i64 {
            assert_eq!(weave(i, 0), weave(i, TEX as i64));
            assert_eq!(weave(0, i), weave(TEX as i64, i));
        }
        // 2/2 twill: along a row, two tows of warp on top, then two of weft.
        let tops: Vec<bool> = (0..8).map(|i| weave(i * TOW + TOW / 2, TOW / 2).0).collect();
        assert_eq!(tops, [true, true, false, false, true, true, false, false]);
        let next: Vec<bool> = (0..8).map(|i| weave(i * TOW + TOW / 2, TOW + TOW / 2).0).collect();
        assert_eq!(next, [true, false, false, true, true, false, false, true]);
    }

    #[test]
    fn talk_layers_round_trip_through_the_file() {
        let all = build_all().unwrap();
        let (doc, _) = chunks(&all.iter().find(|(n, _)| *n == "talk_materials.glb").unwrap().1);
        let textures = doc["textures"].as_array().unwrap().len();
        let mut names = vec![];
        for m in doc["materials"].as_array().unwrap() {
            let Some(ext) = m["extensions"].get(LAYERED_EXTENSION) else { continue };
            assert_eq!(ext["version"], 1);
            let layers: Vec<Layer> = serde_json::from_value(ext["layers"].clone()).unwrap();
            assert!(!layers.is_empty());
            // Shortest f32 text: 0.71, not 0.7099999785423279.
            assert!(!ext.to_string().contains("99999"), "{ext}");
            let mut tex = vec![];
            collect_textures(&ext["layers"], &mut tex);
            assert!(tex.iter().all(|&t| t < textures), "{tex:?}");
            names.push(m["name"].as_str().unwrap().to_string());
        }
        assert_eq!(names.len(), 10, "{names:?}");
        for want in ["glass hw blend", "glass hw dual blend", "glass ss refraction", "lacquered wood", "carbon fiber"] {
            assert!(names.iter().any(|n| n == want), "{want}");
        }
    }

    fn collect_textures(v: &Value, out: &mut Vec<usize>) {
        match v {
            Value::Object(map) => {
                if let Some(t) = map.get("texture") {
                    out.push(t.as_u64().unwrap() as usize);
                }
                map.values().for_each(|x| collect_textures(x, out));
            }
            Value::Array(a) => a.iter().for_each(|x| collect_textures(x, out)),
            _ => {}
        }
    }

    #[test]
    fn normal_map_is_flat_in_the_grooves_and_tilts_on_the_domes() {
        let [_, normal, _] = textures().unwrap();
        let img = image::load_from_memory(&normal).unwrap().to_rgb8();
        assert_eq!(img.get_pixel(0, 0).0, [128, 128, 255]);
        // Left flank of the first dome: the normal leans towards -X (left, R < 128).
        assert!(img.get_pixel(2, 4).0[0] < 110, "{:?}", img.get_pixel(2, 4));
        // Upper flank (small row): the normal leans towards +Y (up, G > 128).
        assert!(img.get_pixel(4, 2).0[1] > 146, "{:?}", img.get_pixel(4, 2));
    }
}
