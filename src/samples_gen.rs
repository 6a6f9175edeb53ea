//! The generator of the checked-in sample assets (`lacquer generate-samples DIR`, hidden).
//!
//! Every file is a binary glTF (GLB) with its buffer and images embedded, written
//! byte-identically on every run: the geometry uses only IEEE-exact arithmetic (the sine
//! and cosine are a local polynomial, not the platform's libm), the JSON is serialised
//! from `serde_json` values and the PNGs come from the `image` crate's encoder.
//! `tests/samples_gen.rs` checks that the files in `samples/` match this generator.

use std::path::Path;

use serde_json::{json, Value};

use crate::error::{output_error, CliError};

/// The generated files, by name.
pub const SAMPLE_FILES: [&str; 3] = ["metal_rough_grid.glb", "clearcoat_sweep.glb", "textured_normal.glb"];

/// Writes every sample into `dir` (created when missing).
pub fn write_all(dir: &Path) -> Result<(), CliError> {
    std::fs::create_dir_all(dir).map_err(|e| output_error(dir, e))?;
    for (name, bytes) in build_all()? {
        let path = dir.join(name);
        let tmp = dir.join(format!(".{name}.tmp"));
        std::fs::write(&tmp, &bytes).map_err(|e| output_error(&tmp, e))?;
        std::fs::rename(&tmp, &path).map_err(|e| output_error(&path, e))?;
        eprintln!("wrote {} ({} bytes)", path.display(), bytes.len());
    }
    Ok(())
}

/// Every sample's file name and bytes.
pub fn build_all() -> Result<Vec<(&'static str, Vec<u8>)>, CliError> {
    Ok(vec![
        (SAMPLE_FILES[0], metal_rough_grid()),
        (SAMPLE_FILES[1], clearcoat_sweep()),
        (SAMPLE_FILES[2], textured_normal()?),
    ])
}

// ---------------------------------------------------------------------------------------
// Deterministic trigonometry: Taylor series after reduction to [-pi, pi], only + - * /.

const PI: f64 = std::f64::consts::PI;

fn reduce(x: f64) -> f64 {
    let mut x = x % (2.0 * PI);
    if x > PI {
        x -= 2.0 * PI;
    } else if x < -PI {
        x += 2.0 * PI;
    }
    x
}

fn det_sin(x: f64) -> f64 {
    let x = reduce(x);
    let (mut term, mut sum) = (x, x);
    for n in 1..30 {
        let k = (2 * n) as f64;
        term *= -x * x / (k * (k + 1.0));
        sum += term;
    }
    sum
}

fn det_cos(x: f64) -> f64 {
    let x = reduce(x);
    let (mut term, mut sum) = (1.0, 1.0);
    for n in 1..30 {
        let k = (2 * n) as f64;
        term *= -x * x / ((k - 1.0) * k);
        sum += term;
    }
    sum
}

// ---------------------------------------------------------------------------------------
// Geometry.

struct SphereMesh {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    uvs: Vec<[f32; 2]>,
    indices: Vec<u16>,
}

/// A UV sphere centred at the origin: `segments` around Y, `rings` from +Y to -Y.
/// u runs 0..`u_scale` left to right seen from +Z, v 0..1 from the top pole down;
/// triangles wind counter-clockwise seen from outside; no degenerate pole triangles.
fn uv_sphere(radius: f64, segments: u32, rings: u32, u_scale: f64) -> SphereMesh {
    let mut m = SphereMesh { positions: Vec::new(), normals: Vec::new(), uvs: Vec::new(), indices: Vec::new() };
    for i in 0..=rings {
        let theta = PI * i as f64 / rings as f64;
        let (st, ct) = if i == 0 {
            (0.0, 1.0)
        } else if i == rings {
            (0.0, -1.0)
        } else {
            (det_sin(theta), det_cos(theta))
        };
        for j in 0..=segments {
            let phi = 2.0 * PI * j as f64 / segments as f64;
            let (sp, cp) = if j == segments { (0.0, 1.0) } else { (det_sin(phi), det_cos(phi)) };
            let n = [st * cp, ct, -st * sp];
            m.normals.push([n[0] as f32, n[1] as f32, n[2] as f32]);
            m.positions.push([(radius * n[0]) as f32, (radius * n[1]) as f32, (radius * n[2]) as f32]);
            m.uvs.push([(u_scale * j as f64 / segments as f64) as f32, (i as f64 / rings as f64) as f32]);
        }
    }
    let row = segments + 1;
    for i in 0..rings {
        for j in 0..segments {
            let a = i * row + j;
            let b = a + row;
            if i != 0 {
                m.indices.extend([a, b, a + 1].map(|v| v as u16));
            }
            if i != rings - 1 {
                m.indices.extend([a + 1, b, b + 1].map(|v| v as u16));
            }
        }
    }
    m
}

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
    fn sphere(&mut self, m: &SphereMesh) -> (Value, usize) {
        let pos = self.floats(&m.positions, "VEC3", true);
        let nrm = self.floats(&m.normals, "VEC3", false);
        let uv = self.floats(&m.uvs, "VEC2", false);
        let bytes: Vec<u8> = m.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
        let view = self.view(&bytes, Some(ELEMENT_ARRAY_BUFFER));
        let idx = self.accessor(view, UNSIGNED_SHORT, m.indices.len(), "SCALAR", None);
        (json!({ "POSITION": pos, "NORMAL": nrm, "TEXCOORD_0": uv }), idx)
    }

    /// The finished file: `doc` gets the buffer, views and accessors.
    fn finish(mut self, mut doc: Value) -> Vec<u8> {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        doc["buffers"] = json!([{ "byteLength": self.bin.len() }]);
        doc["bufferViews"] = Value::Array(self.buffer_views);
        doc["accessors"] = Value::Array(self.accessors);
        let mut json_bytes = serde_json::to_vec(&doc).expect("a glTF document is plain JSON");
        while !json_bytes.len().is_multiple_of(4) {
            json_bytes.push(b' ');
        }
        let total = 12 + 8 + json_bytes.len() + 8 + self.bin.len();
        let mut out = Vec::with_capacity(total);
        out.extend_from_slice(b"glTF");
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&(total as u32).to_le_bytes());
        out.extend_from_slice(&(json_bytes.len() as u32).to_le_bytes());
        out.extend_from_slice(b"JSON");
        out.extend_from_slice(&json_bytes);
        out.extend_from_slice(&(self.bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&self.bin);
        out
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

fn png(img: image::DynamicImage) -> Result<Vec<u8>, CliError> {
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .map_err(|e| CliError::Output(format!("encoding a sample PNG: {e}")))?;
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
fn textures() -> Result<[Vec<u8>; 3], CliError> {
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
fn textured_normal() -> Result<Vec<u8>, CliError> {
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
    fn trig_matches_libm_closely() {
        for i in -100..=100 {
            let x = i as f64 * 0.07;
            assert!((det_sin(x) - x.sin()).abs() < 1e-13, "{x}");
            assert!((det_cos(x) - x.cos()).abs() < 1e-13, "{x}");
        }
    }

    #[test]
    fn sphere_winds_outwards_and_has_no_degenerate_triangles() {
        let m = uv_sphere(0.4, 32, 16, 1.0);
        for t in m.indices.chunks(3) {
            let p = [t[0], t[1], t[2]].map(|i| glam::Vec3::from(m.positions[i as usize]));
            let n = (p[1] - p[0]).cross(p[2] - p[0]);
            assert!(n.length() > 1e-6, "degenerate triangle {t:?}");
            assert!(n.dot(p[0] + p[1] + p[2]) > 0.0, "triangle {t:?} faces inwards");
        }
        for (p, n) in m.positions.iter().zip(&m.normals) {
            let len = glam::Vec3::from(*n).length();
            assert!((len - 1.0).abs() < 1e-5);
            assert!((glam::Vec3::from(*p) - glam::Vec3::from(*n) * 0.4).length() < 1e-5);
        }
    }

    #[test]
    fn files_are_valid_glb_and_deterministic() {
        let a = build_all().unwrap();
        let b = build_all().unwrap();
        assert_eq!(a, b);
        for (name, bytes) in &a {
            let (doc, bin) = chunks(bytes);
            assert!(bytes.len() < 100_000, "{name}: {} bytes", bytes.len());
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
