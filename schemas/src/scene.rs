//! What an importer produces and every later stage reads: geometry, instances, the
//! materials in the layered model, decoded textures, lights, cameras and diagnostics.

use serde::{Deserialize, Serialize};

use crate::material::{Material, TextureInfo};

/// Column-major 4x4 matrix, as glTF stores it.
pub type Mat4 = [[f32; 4]; 4];

pub const IDENTITY: Mat4 = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];

/// The UV sets a mesh carries to the renderer: TEXCOORD_0 .. TEXCOORD_3.
pub const UV_SETS: u32 = 4;

/// One drawable: a triangle list with one material (a glTF primitive).
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    pub name: String,
    pub positions: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    /// TEXCOORD_0; zeros when the source has none.
    pub uv0: Vec<[f32; 2]>,
    pub uv1: Option<Vec<[f32; 2]>>,
    /// TEXCOORD_2 and up, in order (sets 2 .. `UV_SETS`: the renderer's vertex has that
    /// many; a texture that reads a later set is warned about and reads set 0).
    pub extra_uvs: Vec<Vec<[f32; 2]>>,
    /// COLOR_0, linear RGBA: multiplies the base colour (the substrate's albedo and its
    /// coverage); None: the shader leaves the vertex colour out (`VERTEX_COLOR`).
    pub colors: Option<Vec<[f32; 4]>>,
    /// xyz tangent, w handedness; present when a material of the mesh has a normal map.
    pub tangents: Option<Vec<[f32; 4]>>,
    pub indices: Vec<u32>,
    /// Index into `Scene::materials`; None: the default material.
    pub material: Option<usize>,
}

impl Mesh {
    /// TEXCOORD_`set`, when the mesh has it.
    pub fn uv_set(&self, set: u32) -> Option<&[[f32; 2]]> {
        match set {
            0 => Some(&self.uv0),
            1 => self.uv1.as_deref(),
            n => self.extra_uvs.get(n as usize - 2).map(|u| u.as_slice()),
        }
    }
}

#[derive(Clone, Debug)]
pub struct Instance {
    pub mesh: usize,
    /// Object to world.
    pub transform: Mat4,
}

/// A decoded texture: RGBA, rows top to bottom.
#[derive(Clone, Debug)]
pub struct Texture {
    pub info: TextureInfo,
    pub pixels: Texels,
}

/// A texture's texels: an 8-bit image in an sRGB or linear slot keeps its codes (4 bytes a
/// texel, the GPU decodes sRGB in its sampler); anything else is linear floats.
#[derive(Clone, Debug, PartialEq)]
pub enum Texels {
    /// Linear Rec.709 RGBA (HDR, 16-bit and float images, colour spaces converted on the CPU).
    Linear(Vec<[f32; 4]>),
    /// An 8-bit image's codes as stored: sRGB-encoded colour (`srgb`; alpha linear) or
    /// linear data.
    Rgba8 { codes: Vec<[u8; 4]>, srgb: bool },
}

impl Default for Texels {
    fn default() -> Self {
        Texels::Linear(Vec::new())
    }
}

impl From<Vec<[f32; 4]>> for Texels {
    fn from(v: Vec<[f32; 4]>) -> Self {
        Texels::Linear(v)
    }
}

/// The linear value of each sRGB code.
fn srgb_table() -> &'static [f32; 256] {
    static TABLE: std::sync::OnceLock<[f32; 256]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| std::array::from_fn(|c| crate::color::srgb_to_linear(c as f32 / 255.0)))
}

impl Texels {
    pub fn len(&self) -> usize {
        match self {
            Texels::Linear(v) => v.len(),
            Texels::Rgba8 { codes, .. } => codes.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Texel `i` as linear RGBA (an sRGB code decoded as the GPU's sampler decodes it).
    pub fn get(&self, i: usize) -> [f32; 4] {
        match self {
            Texels::Linear(v) => v[i],
            Texels::Rgba8 { codes, srgb: false } => codes[i].map(|c| c as f32 / 255.0),
            Texels::Rgba8 { codes, srgb: true } => {
                let (t, c) = (srgb_table(), codes[i]);
                [t[c[0] as usize], t[c[1] as usize], t[c[2] as usize], c[3] as f32 / 255.0]
            }
        }
    }

    /// Every texel as linear RGBA, in order.
    pub fn iter(&self) -> impl Iterator<Item = [f32; 4]> + '_ {
        (0..self.len()).map(|i| self.get(i))
    }

    /// Bytes these texels take: 4 a texel as codes, 16 as floats.
    pub fn bytes(&self) -> u64 {
        match self {
            Texels::Linear(v) => v.len() as u64 * 16,
            Texels::Rgba8 { codes, .. } => codes.len() as u64 * 4,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Camera {
    pub name: String,
    /// Camera to world; the camera looks down -Z with +Y up.
    pub transform: Mat4,
    /// Vertical field of view in radians.
    pub yfov: f32,
    pub znear: f32,
    pub zfar: Option<f32>,
}

/// What kind of punctual light (KHR_lights_punctual, UsdLux distant / sphere).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum LightKind {
    /// Parallel light along `Light::direction`; intensity in lux.
    Directional,
    /// From `Light::position` in every direction; intensity in candela.
    Point,
    /// A point light limited to a cone around `Light::direction`; angles in radians.
    Spot { inner_cone_angle: f32, outer_cone_angle: f32 },
}

/// A punctual light in world space.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Light {
    pub name: String,
    pub kind: LightKind,
    /// Linear colour; the radiance scale is `color * intensity`.
    pub color: [f32; 3],
    /// Illuminance (lux) for directional lights, luminous intensity (candela) otherwise,
    /// applied once by the renderer.
    pub intensity: f32,
    /// World position (point and spot).
    pub position: [f32; 3],
    /// Direction the light travels, world space (directional and spot).
    pub direction: [f32; 3],
    /// Distance where a point or spot light's influence ends; None: unlimited.
    pub range: Option<f32>,
}

impl Light {
    /// A directional light travelling along `direction`.
    pub fn directional(direction: [f32; 3], color: [f32; 3], intensity: f32) -> Self {
        Light {
            name: String::new(),
            kind: LightKind::Directional,
            color,
            intensity,
            position: [0.0; 3],
            direction,
            range: None,
        }
    }
}

/// How bad an issue is, most severe first (glTF-Validator's order: 0 error .. 3 hint).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    Error,
    Warning,
    Info,
    Hint,
}

impl Severity {
    pub const ALL: [Severity; 4] = [Severity::Error, Severity::Warning, Severity::Info, Severity::Hint];

    /// glTF-Validator's number: 0 error, 1 warning, 2 information, 3 hint.
    pub fn number(self) -> u8 {
        self as u8
    }

    pub fn from_number(n: u64) -> Option<Severity> {
        Severity::ALL.get(usize::try_from(n).ok()?).copied()
    }

    pub fn name(self) -> &'static str {
        match self {
            Severity::Error => "error",
            Severity::Warning => "warning",
            Severity::Info => "info",
            Severity::Hint => "hint",
        }
    }

    /// A name (error, warning, info or information, hint) or glTF-Validator's number.
    pub fn parse(s: &str) -> Option<Severity> {
        match s.trim().to_ascii_lowercase().as_str() {
            "error" | "0" => Some(Severity::Error),
            "warning" | "warn" | "1" => Some(Severity::Warning),
            "info" | "information" | "2" => Some(Severity::Info),
            "hint" | "3" => Some(Severity::Hint),
            _ => None,
        }
    }
}

/// Something an importer noticed that did not stop it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Diagnostic {
    pub severity: Severity,
    /// Stable code: a rule of `lacquer_schema::codes`, or an importer code that
    /// `codes::IMPORTER_CODES` maps onto one (e.g. "parameter-out-of-range").
    pub code: String,
    /// JSON pointer (glTF) or prim path (USD).
    pub location: String,
    pub message: String,
}

#[derive(Clone, Debug, Default)]
pub struct Scene {
    /// The file it was read from.
    pub source: String,
    pub meshes: Vec<Mesh>,
    pub instances: Vec<Instance>,
    pub materials: Vec<Material>,
    pub textures: Vec<Texture>,
    pub lights: Vec<Light>,
    pub cameras: Vec<Camera>,
    pub diagnostics: Vec<Diagnostic>,
    /// The environment the asset asks for (a USD dome light: its texture, or its uniform
    /// radiance, scaled by its intensity, exposure and colour);
    /// None: whatever the renderer is given.
    pub environment: Option<crate::environment::AssetEnvironment>,
    /// The units the asset was authored in (the importer has already scaled and rotated
    /// everything into metres, Y up); None: not stated (native documents).
    pub units: Option<Units>,
    /// The material variants the asset offers (glTF KHR_materials_variants), in order.
    pub material_variants: Vec<String>,
}

/// An asset's authored units: USD's stage metadata (metersPerUnit, upAxis); glTF's are
/// fixed by its specification (metres, Y up).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Units {
    pub meters_per_unit: f32,
    pub up_axis: String,
}

/// What `inspect` reports of a scene beside its materials: counts, world bounds (metres,
/// Y up), the authored units, lights, cameras and the environment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SceneSummary {
    pub meshes: usize,
    pub instances: usize,
    pub triangles: usize,
    /// World-space axis-aligned bounds, `[min, max]`; absent for a scene with nothing to draw.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bounds: Option<[[f32; 3]; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub units: Option<Units>,
    pub lights: Vec<LightSummary>,
    pub cameras: Vec<CameraSummary>,
    /// The environment the asset asks for ("studio": none, the built-in one is used).
    pub environment: String,
}

/// A light as the renderer applies it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LightSummary {
    pub name: String,
    /// directional, point or spot.
    pub kind: String,
    pub color: [f32; 3],
    pub intensity: f32,
    /// lux (directional) or cd (point, spot).
    pub unit: String,
    pub position: [f32; 3],
    pub direction: [f32; 3],
    /// A spot's inner and outer cone angles, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cone_degrees: Option<[f32; 2]>,
}

/// A camera: where it is, where it looks, its vertical field of view.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CameraSummary {
    pub name: String,
    pub position: [f32; 3],
    pub direction: [f32; 3],
    pub yfov_degrees: f32,
    pub znear: f32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zfar: Option<f32>,
}

/// The built-in directional light that lights a scene without lights of its own: from
/// upper left front (it travels down, right and back), a little warm.
pub const DEFAULT_LIGHT_TRAVEL: [f32; 3] = [0.5234, -0.7328, -0.4348];
pub const DEFAULT_LIGHT_COLOR: [f32; 3] = [2.0, 1.9, 1.75];

impl Scene {
    /// The lights that light the scene: its own, or, when it has none (no lights and no
    /// environment of its own, such as a USD dome light) and `default_light`, the built-in
    /// directional light (every renderer lights a scene the same way).
    pub fn lights_or_default(&self, default_light: bool) -> Vec<Light> {
        if self.lights.is_empty() && self.environment.is_none() && default_light {
            vec![Light::directional(DEFAULT_LIGHT_TRAVEL, DEFAULT_LIGHT_COLOR, 1.0)]
        } else {
            self.lights.clone()
        }
    }

    /// World-space axis-aligned bounds of every instance, or None for an empty scene: each
    /// mesh is bounded once, and an instance by its mesh's box's 8 corners transformed
    /// (exact for instances that do not rotate; a point-instanced scene costs a few
    /// operations per instance, not a walk over every vertex of every copy).
    pub fn bounds(&self) -> Option<([f32; 3], [f32; 3])> {
        let local: Vec<Option<([f32; 3], [f32; 3])>> = self
            .meshes
            .iter()
            .map(|m| {
                let mut lo = [f32::INFINITY; 3];
                let mut hi = [f32::NEG_INFINITY; 3];
                for p in &m.positions {
                    for axis in 0..3 {
                        lo[axis] = lo[axis].min(p[axis]);
                        hi[axis] = hi[axis].max(p[axis]);
                    }
                }
                (lo[0] <= hi[0]).then_some((lo, hi))
            })
            .collect();
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for inst in &self.instances {
            let Some(Some((a, b))) = local.get(inst.mesh) else { continue };
            let m = &inst.transform;
            for corner in 0..8 {
                let c = [
                    if corner & 1 == 0 { a[0] } else { b[0] },
                    if corner & 2 == 0 { a[1] } else { b[1] },
                    if corner & 4 == 0 { a[2] } else { b[2] },
                ];
                for (axis, (l, h)) in lo.iter_mut().zip(hi.iter_mut()).enumerate() {
                    let w = m[0][axis] * c[0] + m[1][axis] * c[1] + m[2][axis] * c[2] + m[3][axis];
                    *l = l.min(w);
                    *h = h.max(w);
                }
            }
        }
        (lo[0] <= hi[0]).then_some((lo, hi))
    }

    /// The materials as a document of the model (what `inspect --json` prints).
    pub fn material_document(&self) -> crate::MaterialDocument {
        crate::MaterialDocument {
            version: crate::MaterialDocument::VERSION,
            source: Some(self.source.clone()),
            materials: self.materials.clone(),
            textures: self.textures.iter().map(|t| t.info.clone()).collect(),
            diagnostics: self.diagnostics.clone(),
            material_variants: self.material_variants.clone(),
            scene: None,
        }
    }

    /// The environment, in words.
    pub fn environment_text(&self) -> String {
        self.environment.as_ref().map_or_else(|| "studio".into(), |e| e.text())
    }

    /// What `inspect` reports beside the materials.
    pub fn summary(&self) -> SceneSummary {
        let lights = self
            .lights
            .iter()
            .map(|l| {
                let (kind, cone) = match l.kind {
                    LightKind::Directional => ("directional", None),
                    LightKind::Point => ("point", None),
                    LightKind::Spot { inner_cone_angle, outer_cone_angle } => {
                        ("spot", Some([inner_cone_angle.to_degrees(), outer_cone_angle.to_degrees()]))
                    }
                };
                LightSummary {
                    name: l.name.clone(),
                    kind: kind.into(),
                    color: l.color,
                    intensity: l.intensity,
                    unit: if kind == "directional" { "lux" } else { "cd" }.into(),
                    position: l.position,
                    direction: l.direction,
                    cone_degrees: cone,
                }
            })
            .collect();
        let cameras = self
            .cameras
            .iter()
            .map(|c| {
                let m = &c.transform;
                CameraSummary {
                    name: c.name.clone(),
                    position: [m[3][0], m[3][1], m[3][2]],
                    direction: [-m[2][0], -m[2][1], -m[2][2]],
                    yfov_degrees: c.yfov.to_degrees(),
                    znear: c.znear,
                    zfar: c.zfar,
                }
            })
            .collect();
        SceneSummary {
            meshes: self.meshes.len(),
            instances: self.instances.len(),
            triangles: self.meshes.iter().map(|m| m.indices.len() / 3).sum(),
            bounds: self.bounds().map(|(lo, hi)| [lo, hi]),
            units: self.units.clone(),
            lights,
            cameras,
            environment: self.environment_text(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_transform_each_meshs_box_exactly_without_rotation_and_conservatively_with_it() {
        let tetra = Mesh {
            positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]],
            indices: vec![0, 1, 2, 0, 2, 3],
            ..Default::default()
        };
        let scaled_moved = [[2.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [10.0, 0.0, 0.0, 1.0]];
        let mut scene = Scene {
            meshes: vec![tetra.clone(), Mesh::default()],
            instances: vec![
                Instance { mesh: 0, transform: IDENTITY },
                Instance { mesh: 0, transform: scaled_moved },
                // A mesh with no vertex and a dangling mesh index add nothing.
                Instance { mesh: 1, transform: IDENTITY },
                Instance { mesh: 7, transform: IDENTITY },
            ],
            ..Default::default()
        };
        assert_eq!(scene.bounds(), Some(([0.0, -2.0, 0.0], [12.0, 2.0, 3.0])));
        // Turned 45 degrees about y: the box's corners, which hold every vertex.
        let (c, s) = (std::f32::consts::FRAC_1_SQRT_2, std::f32::consts::FRAC_1_SQRT_2);
        scene.instances = vec![Instance {
            mesh: 0,
            transform: [[c, 0.0, -s, 0.0], [0.0, 1.0, 0.0, 0.0], [s, 0.0, c, 0.0], [0.0, 0.0, 0.0, 1.0]],
        }];
        let (lo, hi) = scene.bounds().unwrap();
        let m = glam::Mat4::from_cols_array_2d(&scene.instances[0].transform);
        for p in &tetra.positions {
            let w = m.transform_point3(glam::Vec3::from(*p));
            assert!((0..3).all(|a| lo[a] - 1e-5 <= w[a] && w[a] <= hi[a] + 1e-5), "{w} outside {lo:?}..{hi:?}");
        }
        assert!((hi[0] - 4.0 * c).abs() < 1e-5 && (lo[2] + c).abs() < 1e-5, "{lo:?}..{hi:?}");
        assert_eq!(Scene::default().bounds(), None);
    }
}
