//! The generalized layered material model of "Practical Multilayered Materials"
//! (Drobot and Micciulla, SIGGRAPH 2017): a material is a stack of layers, outermost
//! first, the last one being the substrate; every layer has the same three parts,
//! surface (the interface), macro (the structure inside) and medium (the micro level).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::ranges as r;

/// A parameter is either a constant or a texture binding whose sample is multiplied by
/// the binding's `factor`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(untagged)]
pub enum Param<T> {
    Constant(T),
    Texture(TextureBinding<T>),
}

impl<T: Copy> Param<T> {
    /// The constant, or the factor of a texture binding.
    pub fn factor(&self) -> T {
        match self {
            Param::Constant(v) => *v,
            Param::Texture(b) => b.factor,
        }
    }

    pub fn texture(&self) -> Option<&TextureBinding<T>> {
        match self {
            Param::Constant(_) => None,
            Param::Texture(b) => Some(b),
        }
    }
}

/// Which channels of a texture a parameter reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Channels {
    R,
    G,
    B,
    A,
    Rg,
    Rgb,
}

impl Channels {
    /// The WGSL swizzle that selects these channels.
    pub fn swizzle(self) -> &'static str {
        match self {
            Channels::R => "r",
            Channels::G => "g",
            Channels::B => "b",
            Channels::A => "a",
            Channels::Rg => "rg",
            Channels::Rgb => "rgb",
        }
    }

    /// The texel channel (0 r .. 3 a) of the first component these channels read.
    pub fn first(self) -> usize {
        match self {
            Channels::R | Channels::Rg | Channels::Rgb => 0,
            Channels::G => 1,
            Channels::B => 2,
            Channels::A => 3,
        }
    }
}

/// A texture read: `texture` indexes the document's (or scene's) texture list.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TextureBinding<T> {
    pub texture: usize,
    pub channels: Channels,
    /// Multiplies the sample (glTF's factor, a normal map's scale, occlusion strength).
    pub factor: T,
    /// Which texture coordinate set (TEXCOORD_n).
    #[serde(default)]
    pub uv_set: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uv_transform: Option<UvTransform>,
}

/// KHR_texture_transform's affine UV transform: scale, then rotate, then offset.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct UvTransform {
    pub offset: [f32; 2],
    /// Radians, counter-clockwise in UV space.
    pub rotation: f32,
    pub scale: [f32; 2],
}

impl Default for UvTransform {
    fn default() -> Self {
        Self { offset: [0.0, 0.0], rotation: 0.0, scale: [1.0, 1.0] }
    }
}

/// How a material's coverage (the substrate's macro density) resolves on screen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "mode", rename_all = "lowercase", deny_unknown_fields)]
pub enum AlphaMode {
    #[default]
    Opaque,
    /// Fragments whose density is below `cutoff` are discarded.
    Mask { cutoff: f32 },
    /// Density becomes premultiplied coverage in a blended pass.
    Blend,
}

/// Which of the talk's three transmission paths renders a transmissive material.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum TransmissionPath {
    /// Chosen from the material: a substrate with thickness refracts; coloured
    /// transmission uses dual-source blending; the rest hardware blending.
    #[default]
    Auto,
    /// Hardware blend, scalar transmittance (premultiplied alpha).
    Blend,
    /// Hardware dual-source blend, RGB transmittance.
    DualSource,
    /// Screen-space refraction of a pre-filtered copy of the opaque scene.
    Refraction,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Material {
    pub name: String,
    /// Outermost first; the last layer is the substrate.
    pub layers: Vec<Layer>,
    pub alpha: AlphaMode,
    pub double_sided: bool,
    /// Emitted radiance (linear, already multiplied by any emissive strength).
    pub emission: Param<[f32; 3]>,
    /// Ambient occlusion of indirect light; `factor` is the strength.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub occlusion: Option<TextureBinding<f32>>,
    /// How light through the substrate reaches the eye, when it transmits.
    pub transmission: TransmissionPath,
}

impl Default for Material {
    fn default() -> Self {
        Self {
            name: String::new(),
            layers: vec![Layer::default()],
            alpha: AlphaMode::Opaque,
            double_sided: false,
            emission: Param::Constant(r::EMISSION.default),
            occlusion: None,
            transmission: TransmissionPath::Auto,
        }
    }
}

impl Material {
    /// The bottom layer, which nothing lies under.
    pub fn substrate(&self) -> Option<&Layer> {
        self.layers.last()
    }

    /// Does shading need a tangent frame: a normal map or anisotropy on some layer?
    pub fn needs_tangents(&self) -> bool {
        self.layers.iter().any(|l| {
            let a = &l.surface.anisotropy;
            l.surface.normal.is_some() || a.direction.is_some() || a.strength.factor() != 0.0
        })
    }

    /// The UV set the tangent frame follows: the first normal map's (outermost layer
    /// first), else the first anisotropy direction's, else TEXCOORD_0. One frame per
    /// mesh, so normal maps on other sets share it.
    pub fn tangent_uv_set(&self) -> u32 {
        let normal = self.layers.iter().find_map(|l| l.surface.normal.as_ref().map(|b| b.uv_set));
        normal
            .or_else(|| self.layers.iter().find_map(|l| l.surface.anisotropy.direction.as_ref().map(|b| b.uv_set)))
            .unwrap_or(0)
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Layer {
    /// What the layer is, for people: "base", "clearcoat", ...
    pub name: String,
    pub surface: Surface,
    #[serde(rename = "macro")]
    pub macro_: Macro,
    pub medium: Medium,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub thin_film: Option<ThinFilm>,
}

impl Default for Layer {
    fn default() -> Self {
        Self {
            name: "base".into(),
            surface: Surface::default(),
            macro_: Macro::default(),
            medium: Medium::default(),
            thin_film: None,
        }
    }
}

/// The geometric structure at the interface.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Surface {
    /// Tangent-space normal map (RGB); `factor` is the normal scale. None: the geometric normal.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub normal: Option<TextureBinding<f32>>,
    /// Perceptual roughness in [0, 1] (GGX alpha = roughness squared).
    pub roughness: Param<f32>,
    pub anisotropy: Anisotropy,
}

impl Default for Surface {
    fn default() -> Self {
        Self { normal: None, roughness: Param::Constant(r::ROUGHNESS.default), anisotropy: Anisotropy::default() }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Anisotropy {
    /// 0 is isotropic.
    pub strength: Param<f32>,
    /// Radians from the tangent, counter-clockwise.
    pub rotation: f32,
    /// Direction texture (glTF anisotropyTexture, RG): the sample's RG, mapped from [0, 1]
    /// to [-1, 1], is a direction in tangent-bitangent space, then rotated by `rotation`.
    /// None: the tangent direction (1, 0). The texture's B channel, when there is one, is
    /// bound through `strength`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub direction: Option<TextureBinding<f32>>,
}

impl Default for Anisotropy {
    fn default() -> Self {
        Self {
            strength: Param::Constant(r::ANISOTROPY_STRENGTH.default),
            rotation: r::ANISOTROPY_ROTATION.default,
            direction: None,
        }
    }
}

/// The structure inside the layer, from which its opacity follows (the talk's geometric
/// opacity: the inverse of Smith-Schlick shadowing, driven by density and thickness).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Macro {
    /// Probability that a ray meets the layer at normal incidence, in [0, 1].
    pub density: Param<f32>,
    /// Thickness in scene units; 0 is a thin layer whose opacity is its density.
    pub thickness: Param<f32>,
}

impl Default for Macro {
    fn default() -> Self {
        Self { density: Param::Constant(r::DENSITY.default), thickness: Param::Constant(r::THICKNESS.default) }
    }
}

/// The medium (micro level).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Medium {
    /// Diffuse albedo of a dielectric, the F0 colour of a metal (linear).
    pub albedo: Param<[f32; 3]>,
    pub metalness: Param<f32>,
    pub specular: Specular,
    pub sheen: Sheen,
    /// How much of the diffuse energy passes through the interface (0 opaque, 1 clear).
    pub transmittance: Param<f32>,
    pub absorption: Absorption,
    /// Lobe widening inside the medium, in roughness units per scene unit of distance.
    pub scattering: Param<f32>,
    pub dispersion: f32,
    /// Fraction of the diffuse (non-specular) light that passes through the surface
    /// diffusely (Lambertian transmission), in [0, 1]; 0 is none.
    pub diffuse_transmission: Param<f32>,
    /// Colour (linear) of the diffusely transmitted light.
    pub diffuse_transmission_color: Param<[f32; 3]>,
}

impl Default for Medium {
    fn default() -> Self {
        Self {
            albedo: Param::Constant(r::ALBEDO.default),
            metalness: Param::Constant(r::METALNESS.default),
            specular: Specular::default(),
            sheen: Sheen::default(),
            transmittance: Param::Constant(r::TRANSMITTANCE.default),
            absorption: Absorption::default(),
            scattering: Param::Constant(r::SCATTERING.default),
            dispersion: r::DISPERSION.default,
            diffuse_transmission: Param::Constant(r::DIFFUSE_TRANSMISSION.default),
            diffuse_transmission_color: Param::Constant(r::DIFFUSE_TRANSMISSION_COLOR.default),
        }
    }
}

/// Dielectric specular: F0 = ((ior - 1) / (ior + 1))^2 * color * strength, capped at 1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Specular {
    pub ior: f32,
    pub color: Param<[f32; 3]>,
    pub strength: Param<f32>,
}

impl Default for Specular {
    fn default() -> Self {
        Self {
            ior: r::IOR,
            color: Param::Constant(r::SPECULAR_COLOR.default),
            strength: Param::Constant(r::SPECULAR_STRENGTH.default),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Sheen {
    pub color: Param<[f32; 3]>,
    pub roughness: Param<f32>,
}

impl Default for Sheen {
    fn default() -> Self {
        Self { color: Param::Constant(r::SHEEN_COLOR.default), roughness: Param::Constant(r::SHEEN_ROUGHNESS.default) }
    }
}

/// Beer-Lambert absorption given as the colour light keeps after `distance`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Absorption {
    pub color: [f32; 3],
    /// Scene units; None is infinite (no absorption).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distance: Option<f32>,
}

impl Default for Absorption {
    fn default() -> Self {
        Self { color: r::ABSORPTION_COLOR.default, distance: None }
    }
}

/// Thin-film interference on the layer's interface.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ThinFilm {
    pub intensity: Param<f32>,
    pub ior: f32,
    /// Nanometres.
    pub thickness_min: f32,
    pub thickness_max: f32,
    /// Interpolates between min and max (glTF: the G channel).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub thickness: Option<TextureBinding<f32>>,
}

impl Default for ThinFilm {
    fn default() -> Self {
        Self {
            intensity: Param::Constant(r::THIN_FILM_INTENSITY.default),
            ior: r::THIN_FILM_IOR.default,
            thickness_min: r::THIN_FILM_THICKNESS_MIN.default,
            thickness_max: r::THIN_FILM_THICKNESS_MAX.default,
            thickness: None,
        }
    }
}

/// How a texture's stored values become linear values in the rendering space, linear
/// Rec.709 (sRGB primaries, D65): a transfer function, then the primaries' matrix
/// (`crate::color`). Names as MaterialX's standard colour spaces (and OCIO's cg config).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum ColorSpace {
    /// sRGB-encoded Rec.709 (MaterialX `srgb_texture`): colour data (base colour, emission,
    /// sheen colour, specular colour) in 8-bit images.
    Srgb,
    /// Linear Rec.709 (`lin_rec709`), or data (`raw`: normals, roughness, metalness,
    /// occlusion, factors): taken as stored.
    #[default]
    Linear,
    /// ACEScg (`acescg`, `lin_ap1`): linear AP1 primaries, ACES white.
    #[serde(rename = "acescg")]
    AcesCg,
    /// ACES2065-1 (`lin_ap0`): linear AP0 primaries, ACES white.
    #[serde(rename = "lin_ap0")]
    Aces2065,
    /// Rec.709 primaries with a pure 2.2 gamma (`g22_rec709`).
    #[serde(rename = "g22_rec709")]
    G22Rec709,
    /// Rec.709 primaries with a pure 1.8 gamma (`g18_rec709`).
    #[serde(rename = "g18_rec709")]
    G18Rec709,
    /// AP1 primaries with a pure 2.2 gamma (`g22_ap1`).
    #[serde(rename = "g22_ap1")]
    G22Ap1,
    /// Display P3 primaries, sRGB-encoded (`srgb_displayp3`).
    #[serde(rename = "srgb_displayp3")]
    SrgbDisplayP3,
    /// Display P3 primaries, linear (`lin_displayp3`).
    #[serde(rename = "lin_displayp3")]
    LinDisplayP3,
    /// Adobe RGB (1998), gamma 563/256 (`adobergb`).
    #[serde(rename = "adobergb")]
    AdobeRgb,
    /// Adobe RGB (1998) primaries, linear (`lin_adobergb`).
    #[serde(rename = "lin_adobergb")]
    LinAdobeRgb,
    /// Rec.2020 primaries, linear (`lin_rec2020`).
    #[serde(rename = "lin_rec2020")]
    LinRec2020,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Wrap {
    #[default]
    Repeat,
    MirroredRepeat,
    ClampToEdge,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Filter {
    Nearest,
    #[default]
    Linear,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Sampler {
    pub wrap_s: Wrap,
    pub wrap_t: Wrap,
    pub mag_filter: Filter,
    pub min_filter: Filter,
    pub mipmaps: bool,
}

/// What the importer measured over a decoded texture, so that the compiler can treat a
/// constant texture as a constant. The range is of the linear values; the flags are
/// decided on the stored values (an 8-bit image's codes), exactly: "equal" is the same
/// code, never a tolerance.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TextureStats {
    pub min: [f32; 4],
    pub max: [f32; 4],
    /// Every texel stores the same value in every channel (then `min` = `max`).
    pub constant: bool,
    /// Every texel stores 0 in R, G and B.
    pub black: bool,
    /// Every texel stores R = G = B.
    pub monochrome: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TextureInfo {
    pub name: String,
    /// Where the image came from (a relative path, "data:" or "bufferView N").
    pub source: String,
    pub width: u32,
    pub height: u32,
    pub color_space: ColorSpace,
    #[serde(default)]
    pub sampler: Sampler,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stats: Option<TextureStats>,
}

/// The native material format and `lacquer inspect --json`'s output: materials in the
/// model, with the textures their bindings index.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MaterialDocument {
    /// The format's version; readers refuse versions they do not know.
    pub version: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    pub materials: Vec<Material>,
    #[serde(default)]
    pub textures: Vec<TextureInfo>,
    /// What the importer noticed (`inspect --json`); a native document may leave it out,
    /// and its importer ignores it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub diagnostics: Vec<crate::Diagnostic>,
    /// The scene beside the materials (`inspect --json`: lights, cameras, environment,
    /// bounds, units); a native document may leave it out, and its importer ignores it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene: Option<crate::SceneSummary>,
    /// The material variants the asset offers (glTF KHR_materials_variants), any of which
    /// `--variant NAME` selects.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub material_variants: Vec<String>,
}

impl MaterialDocument {
    pub const VERSION: u32 = 1;
}
