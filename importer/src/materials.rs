//! glTF materials onto the layered model: core metallic-roughness as the substrate
//! ("base"), KHR_materials_clearcoat as a layer over it, and the scalar extensions.

use gltf::Document;
use lacquer_schema::ranges::{check_number, Range, Scalar};
use lacquer_schema::{
    AlphaMode, Anisotropy, Channels, ColorSpace, Layer, Macro, Material, Medium, Origins, Param, Severity, Specular, Surface,
    TextureBinding, ThinFilm, UvTransform,
};
use serde_json::{Map, Value};

use crate::layered::LAYERED_EXTENSION;
use crate::{Ctx, ImportError, SUPPORTED_EXTENSIONS};

pub(crate) fn f32_array<const N: usize>(v: Option<&Value>) -> Option<[f32; N]> {
    let a = v?.as_array()?;
    if a.len() != N {
        return None;
    }
    let mut out = [0.0f32; N];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x.as_f64()? as f32;
    }
    Some(out)
}

/// A number from an extension object, with a warning when present but not a finite
/// number (also after the conversion to f32: 1e39 is not an f32).
fn number(ctx: &mut Ctx, obj: &Value, key: &str, default: f32, pointer: &str) -> f32 {
    match obj.get(key) {
        None => default,
        Some(v) => match v.as_f64().map(|x| x as f32) {
            Some(x) if x.is_finite() => x,
            _ => {
                ctx.warn(
                    "extension-bad-value",
                    format!("{pointer}/{key}"),
                    format!("{key} is {v}, not a finite number; the default {default} is used"),
                );
                default
            }
        },
    }
}

/// Which material a value belongs to, for messages: `material 3 ("Glass")`.
pub(crate) struct Who {
    pub label: String,
}

/// Three finite numbers from an extension object, as read (the sanitize step checks
/// their range); a warning and the default when present but not three finite numbers.
fn rgb(ctx: &mut Ctx, who: &Who, obj: &Value, key: &str, default: [f32; 3], pointer: &str) -> [f32; 3] {
    let Some(v) = obj.get(key) else { return default };
    match f32_array::<3>(Some(v)) {
        Some(c) if c.iter().all(|x| x.is_finite()) => c,
        _ => {
            ctx.warn(
                "extension-bad-value",
                format!("{pointer}/{key}"),
                format!("{}: {key} is not three finite numbers; the default {default:?} is used", who.label),
            );
            default
        }
    }
}

/// Where glTF keeps each parameter of the substrate: (model path under the layer, JSON
/// pointer under the material, the name the specification gives it).
const BASE_ORIGINS: &[(&str, &str, &str)] = &[
    ("medium/albedo", "pbrMetallicRoughness/baseColorFactor", "baseColorFactor"),
    ("macro/density", "pbrMetallicRoughness/baseColorFactor", "baseColorFactor alpha"),
    ("medium/metalness", "pbrMetallicRoughness/metallicFactor", "metallicFactor"),
    ("surface/roughness", "pbrMetallicRoughness/roughnessFactor", "roughnessFactor"),
    ("surface/normal", "normalTexture/scale", "normalTexture.scale"),
    ("medium/specular/ior", "extensions/KHR_materials_ior/ior", "ior"),
    ("medium/specular/strength", "extensions/KHR_materials_specular/specularFactor", "specularFactor"),
    ("medium/specular/color", "extensions/KHR_materials_specular/specularColorFactor", "specularColorFactor"),
    ("medium/sheen/color", "extensions/KHR_materials_sheen/sheenColorFactor", "sheenColorFactor"),
    ("medium/sheen/roughness", "extensions/KHR_materials_sheen/sheenRoughnessFactor", "sheenRoughnessFactor"),
    ("medium/transmittance", "extensions/KHR_materials_transmission/transmissionFactor", "transmissionFactor"),
    (
        "medium/diffuse_transmission",
        "extensions/KHR_materials_diffuse_transmission/diffuseTransmissionFactor",
        "diffuseTransmissionFactor",
    ),
    (
        "medium/diffuse_transmission_color",
        "extensions/KHR_materials_diffuse_transmission/diffuseTransmissionColorFactor",
        "diffuseTransmissionColorFactor",
    ),
    ("macro/thickness", "extensions/KHR_materials_volume/thicknessFactor", "thicknessFactor"),
    ("medium/absorption/color", "extensions/KHR_materials_volume/attenuationColor", "attenuationColor"),
    ("medium/absorption/distance", "extensions/KHR_materials_volume/attenuationDistance", "attenuationDistance"),
    ("medium/dispersion", "extensions/KHR_materials_dispersion/dispersion", "dispersion"),
    ("thin_film/intensity", "extensions/KHR_materials_iridescence/iridescenceFactor", "iridescenceFactor"),
    ("thin_film/ior", "extensions/KHR_materials_iridescence/iridescenceIor", "iridescenceIor"),
    (
        "thin_film/thickness_min",
        "extensions/KHR_materials_iridescence/iridescenceThicknessMinimum",
        "iridescenceThicknessMinimum",
    ),
    (
        "thin_film/thickness_max",
        "extensions/KHR_materials_iridescence/iridescenceThicknessMaximum",
        "iridescenceThicknessMaximum",
    ),
    ("surface/anisotropy/strength", "extensions/KHR_materials_anisotropy/anisotropyStrength", "anisotropyStrength"),
    ("surface/anisotropy/rotation", "extensions/KHR_materials_anisotropy/anisotropyRotation", "anisotropyRotation"),
];

/// The same for the layer KHR_materials_clearcoat adds.
const CLEARCOAT_ORIGINS: &[(&str, &str, &str)] = &[
    ("macro/density", "extensions/KHR_materials_clearcoat/clearcoatFactor", "clearcoatFactor"),
    ("surface/roughness", "extensions/KHR_materials_clearcoat/clearcoatRoughnessFactor", "clearcoatRoughnessFactor"),
    ("surface/normal", "extensions/KHR_materials_clearcoat/clearcoatNormalTexture/scale", "clearcoatNormalTexture.scale"),
];

/// And for the material's own parameters.
const MATERIAL_ORIGINS: &[(&str, &str, &str)] = &[
    ("emission", "emissiveFactor", "emissiveFactor"),
    ("occlusion", "occlusionTexture/strength", "occlusionTexture.strength"),
    ("alpha/cutoff", "alphaCutoff", "alphaCutoff"),
];

/// Records a table's origins for the part at model path `prefix` of material `ptr`.
fn record(origins: &mut Origins, prefix: &str, ptr: &str, table: &[(&str, &str, &str)]) {
    for (path, pointer, name) in table {
        origins.set(format!("{prefix}{path}"), format!("{ptr}/{pointer}"), *name);
    }
}

impl Ctx<'_> {
    /// The scene texture for (glTF texture, colour space), allocated on first use.
    pub(crate) fn texture_slot(&mut self, texture: usize, cs: ColorSpace) -> usize {
        self.texture_slot_for((texture, cs, None))
    }

    fn texture_slot_for(&mut self, key: crate::TextureKey) -> usize {
        if let Some(&i) = self.texture_slots.get(&key) {
            return i;
        }
        let i = self.texture_order.len();
        self.texture_order.push(key);
        self.texture_slots.insert(key, i);
        i
    }

    /// A binding from a texture reference: its KHR_texture_transform, if any, is read
    /// from the reference's `extensions` object.
    #[allow(clippy::too_many_arguments)]
    fn binding<T>(
        &mut self,
        texture: usize,
        tex_coord: u32,
        extensions: Option<&Map<String, Value>>,
        cs: ColorSpace,
        channels: Channels,
        factor: T,
        pointer: &str,
    ) -> TextureBinding<T> {
        let mut uv_set = tex_coord;
        let mut uv_transform = None;
        if let Some(tt) = extensions.and_then(|e| e.get("KHR_texture_transform")) {
            let p = format!("{pointer}/extensions/KHR_texture_transform");
            let mut t = UvTransform::default();
            if let Some(v) = tt.get("offset") {
                match f32_array::<2>(Some(v)) {
                    Some(o) => t.offset = o,
                    None => self.warn("extension-bad-value", format!("{p}/offset"), "offset is not two numbers; ignored"),
                }
            }
            if let Some(v) = tt.get("scale") {
                match f32_array::<2>(Some(v)) {
                    Some(s) => t.scale = s,
                    None => self.warn("extension-bad-value", format!("{p}/scale"), "scale is not two numbers; ignored"),
                }
            }
            t.rotation = number(self, tt, "rotation", 0.0, &p);
            if let Some(v) = tt.get("texCoord") {
                match v.as_u64().and_then(|x| u32::try_from(x).ok()) {
                    Some(tc) => uv_set = tc,
                    None => self.warn(
                        "extension-bad-value",
                        format!("{p}/texCoord"),
                        "texCoord is not an unsigned integer; ignored",
                    ),
                }
            }
            uv_transform = Some(t);
        }
        if uv_set >= lacquer_schema::UV_SETS {
            self.warn(
                "texcoord-set-unsupported",
                pointer.to_string(),
                format!(
                    "texture {texture} reads TEXCOORD_{uv_set}; the renderer carries TEXCOORD_0..{}, so it reads TEXCOORD_0",
                    lacquer_schema::UV_SETS - 1
                ),
            );
            uv_set = 0;
        }
        TextureBinding { texture: self.texture_slot(texture, cs), channels, factor, uv_set, uv_transform }
    }

    /// A binding from a raw JSON textureInfo (extensions the gltf crate does not parse);
    /// `index` is checked against the document's textures here.
    fn raw_binding<T>(
        &mut self,
        doc: &Document,
        info: &Value,
        cs: ColorSpace,
        channels: Channels,
        factor: T,
        pointer: &str,
    ) -> Result<TextureBinding<T>, ImportError> {
        let count = doc.textures().len();
        let index = info.get("index").and_then(|v| v.as_u64()).map(|v| v as usize);
        let Some(index) = index.filter(|&i| i < count) else {
            return Err(self.invalid(format!(
                "{pointer}/index: texture {} does not exist (the file has {count})",
                info.get("index").map_or("(missing)".into(), |v| v.to_string())
            )));
        };
        let tex_coord = info.get("texCoord").and_then(|v| v.as_u64()).and_then(|v| u32::try_from(v).ok()).unwrap_or(0);
        let ext = info.get("extensions").and_then(|e| e.as_object());
        Ok(self.binding(index, tex_coord, ext, cs, channels, factor, pointer))
    }
}

/// A scalar factor, as read, times an optional linear texture's `channels`.
#[allow(clippy::too_many_arguments)]
fn scalar_param(
    ctx: &mut Ctx,
    doc: &Document,
    ext: &Value,
    factor_key: &str,
    default: f32,
    texture_key: &str,
    channels: Channels,
    pointer: &str,
) -> Result<Param<f32>, ImportError> {
    let factor = number(ctx, ext, factor_key, default, pointer);
    Ok(match ext.get(texture_key) {
        Some(info) => Param::Texture(ctx.raw_binding(
            doc,
            info,
            ColorSpace::Linear,
            channels,
            factor,
            &format!("{pointer}/{texture_key}"),
        )?),
        None => Param::Constant(factor),
    })
}

/// An RGB factor, as read, times an optional sRGB texture's RGB.
#[allow(clippy::too_many_arguments)]
fn color_param(
    ctx: &mut Ctx,
    doc: &Document,
    who: &Who,
    ext: &Value,
    factor_key: &str,
    default: [f32; 3],
    texture_key: &str,
    pointer: &str,
) -> Result<Param<[f32; 3]>, ImportError> {
    let factor = rgb(ctx, who, ext, factor_key, default, pointer);
    Ok(match ext.get(texture_key) {
        Some(info) => Param::Texture(ctx.raw_binding(
            doc,
            info,
            ColorSpace::Srgb,
            Channels::Rgb,
            factor,
            &format!("{pointer}/{texture_key}"),
        )?),
        None => Param::Constant(factor),
    })
}

/// KHR_materials_pbrSpecularGlossiness (archived, still exported) onto the base layer:
/// diffuse -> albedo (its alpha the coverage), specular -> F0 (the dielectric's F0 at IOR
/// 1.5 is 0.04, so the specular colour is F0 / 0.04), glossiness -> 1 - roughness (a
/// texture's alpha becomes a derived roughness texture, 1 - g * alpha), metalness 0.
fn map_specular_glossiness(
    ctx: &mut Ctx,
    doc: &Document,
    who: &Who,
    e: &Value,
    alpha: &AlphaMode,
    p: &str,
    base: &mut Layer,
) -> Result<(), ImportError> {
    const F0_AT_IOR_1_5: f32 = 0.04;
    let diffuse = match e.get("diffuseFactor") {
        None => [1.0; 4],
        Some(v) => match f32_array::<4>(Some(v)).filter(|c| c.iter().all(|x| x.is_finite())) {
            Some(c) => c,
            None => {
                ctx.warn("extension-bad-value", format!("{p}/diffuseFactor"), "diffuseFactor is not four numbers; 1 used");
                [1.0; 4]
            }
        },
    };
    let rgb3 = [diffuse[0], diffuse[1], diffuse[2]];
    base.medium.albedo = match e.get("diffuseTexture") {
        Some(info) => Param::Texture(ctx.raw_binding(
            doc,
            info,
            ColorSpace::Srgb,
            Channels::Rgb,
            rgb3,
            &format!("{p}/diffuseTexture"),
        )?),
        None => Param::Constant(rgb3),
    };
    base.macro_.density = match (alpha, e.get("diffuseTexture")) {
        (AlphaMode::Opaque, _) => Param::Constant(1.0),
        (_, Some(info)) => Param::Texture(ctx.raw_binding(
            doc,
            info,
            ColorSpace::Srgb,
            Channels::A,
            diffuse[3],
            &format!("{p}/diffuseTexture"),
        )?),
        (_, None) => Param::Constant(diffuse[3]),
    };
    let specular = rgb(ctx, who, e, "specularFactor", [1.0; 3], p).map(|c| c / F0_AT_IOR_1_5);
    let glossiness = number(ctx, e, "glossinessFactor", 1.0, p);
    let sg = format!("{p}/specularGlossinessTexture");
    match e.get("specularGlossinessTexture") {
        Some(info) => {
            let b = ctx.raw_binding(doc, info, ColorSpace::Srgb, Channels::Rgb, specular, &sg)?;
            let gloss_slot = match ctx.texture_order.get(b.texture) {
                Some(&(t, _, _)) => ctx.texture_slot_for((t, ColorSpace::Linear, Some(glossiness.to_bits()))),
                None => b.texture,
            };
            let (uv_set, uv_transform) = (b.uv_set, b.uv_transform);
            base.surface.roughness = Param::Texture(TextureBinding {
                texture: gloss_slot,
                channels: Channels::A,
                factor: 1.0,
                uv_set,
                uv_transform,
            });
            base.medium.specular.color = Param::Texture(b);
        }
        None => {
            base.medium.specular.color = Param::Constant(specular);
            base.surface.roughness = Param::Constant(1.0 - glossiness);
        }
    }
    base.medium.specular.ior = 1.5;
    base.medium.specular.strength = Param::Constant(1.0);
    base.medium.metalness = Param::Constant(0.0);
    Ok(())
}

pub(crate) fn map_material(
    ctx: &mut Ctx,
    doc: &Document,
    material: &gltf::Material,
) -> Result<(Material, Origins), ImportError> {
    let index = material.index().unwrap_or(0);
    let ptr = format!("/materials/{index}");
    let who = Who {
        label: match material.name() {
            Some(n) => format!("material {index} ({n:?})"),
            None => format!("material {index}"),
        },
    };
    let exts = material.extensions().cloned().unwrap_or_default();
    for name in exts.keys() {
        if !SUPPORTED_EXTENSIONS.contains(&name.as_str()) {
            ctx.diag(
                Severity::Info,
                "extension-ignored",
                format!("{ptr}/extensions/{name}"),
                format!("material {index}: {name} is not supported; ignored"),
            );
        }
    }

    let mut base = Layer { name: "base".into(), ..Default::default() };
    let alpha = match material.alpha_mode() {
        gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
        gltf::material::AlphaMode::Mask => AlphaMode::Mask { cutoff: material.alpha_cutoff().unwrap_or(0.5) },
        gltf::material::AlphaMode::Blend => AlphaMode::Blend,
    };
    // LACQUER_materials_layered replaces every layer the core material and the KHR
    // extensions would give: their textures are not even bound (no scene texture for them).
    let layered = exts.get(LAYERED_EXTENSION);
    if layered.is_none() {
        map_core_layer(ctx, material, &alpha, &ptr, &mut base);
        if let Some(e) = exts.get("KHR_materials_pbrSpecularGlossiness") {
            let p = format!("{ptr}/extensions/KHR_materials_pbrSpecularGlossiness");
            map_specular_glossiness(ctx, doc, &who, e, &alpha, &p, &mut base)?;
        }
    }

    let occlusion = material.occlusion_texture().map(|o| {
        ctx.binding(
            o.texture().index(),
            o.tex_coord(),
            o.extensions(),
            ColorSpace::Linear,
            Channels::R,
            o.strength(),
            &format!("{ptr}/occlusionTexture"),
        )
    });

    // Emission, times KHR_materials_emissive_strength.
    let strength = match exts.get("KHR_materials_emissive_strength") {
        Some(e) => {
            // A rule of the extension (>= 0): the model has no emissive strength, only the
            // emission it multiplies.
            let p = format!("{ptr}/extensions/KHR_materials_emissive_strength");
            let mut x = number(ctx, e, "emissiveStrength", 1.0, &p);
            let rule = Scalar { range: Range::NON_NEGATIVE, default: 1.0 };
            let d = check_number(&mut x, rule, &who.label, "emissiveStrength", &format!("{p}/emissiveStrength"));
            ctx.diagnostics.extend(d);
            x
        }
        None => 1.0,
    };
    let ef = material.emissive_factor();
    let ef = [ef[0] * strength, ef[1] * strength, ef[2] * strength];
    let mut emission = match material.emissive_texture() {
        Some(info) => Param::Texture(ctx.binding(
            info.texture().index(),
            info.tex_coord(),
            info.extensions(),
            ColorSpace::Srgb,
            Channels::Rgb,
            ef,
            &format!("{ptr}/emissiveTexture"),
        )),
        None => Param::Constant(ef),
    };

    let layers = match layered {
        Some(ext) => {
            for name in exts.keys() {
                let overridden = name.starts_with("KHR_materials_") && name != "KHR_materials_emissive_strength";
                if overridden {
                    ctx.diag(
                        Severity::Info,
                        "extension-overridden",
                        format!("{ptr}/extensions/{name}"),
                        format!("{}: {name} is ignored: {LAYERED_EXTENSION} gives the layers", who.label),
                    );
                }
            }
            crate::layered::map_extension(ctx, doc, &ptr, ext)?
        }
        None => {
            map_extensions(ctx, doc, &who, &ptr, &exts, &mut base)?;

            if exts.contains_key("KHR_materials_unlit") {
                // The model has no unlit shading: emit the base colour and reflect nothing.
                emission = base.medium.albedo.clone();
                if let Param::Texture(b) = &mut emission {
                    b.channels = Channels::Rgb;
                }
                base.medium.albedo = Param::Constant([0.0; 3]);
                base.medium.metalness = Param::Constant(0.0);
                base.medium.specular.strength = Param::Constant(0.0);
                base.surface.roughness = Param::Constant(1.0);
                ctx.diag(
                    Severity::Info,
                    "unlit-approximated",
                    format!("{ptr}/extensions/KHR_materials_unlit"),
                    format!("material {index}: unlit is mapped to emission of the base colour with no reflection"),
                );
            }

            let mut layers = Vec::new();
            if let Some(cc) = exts.get("KHR_materials_clearcoat") {
                let p = format!("{ptr}/extensions/KHR_materials_clearcoat");
                let density = scalar_param(ctx, doc, cc, "clearcoatFactor", 0.0, "clearcoatTexture", Channels::R, &p)?;
                if density.factor() > 0.0 || density.texture().is_some() {
                    let roughness = scalar_param(
                        ctx,
                        doc,
                        cc,
                        "clearcoatRoughnessFactor",
                        0.0,
                        "clearcoatRoughnessTexture",
                        Channels::G,
                        &p,
                    )?;
                    let normal = match cc.get("clearcoatNormalTexture") {
                        Some(info) => {
                            let scale = number(ctx, info, "scale", 1.0, &format!("{p}/clearcoatNormalTexture"));
                            Some(ctx.raw_binding(
                                doc,
                                info,
                                ColorSpace::Linear,
                                Channels::Rgb,
                                scale,
                                &format!("{p}/clearcoatNormalTexture"),
                            )?)
                        }
                        None => None,
                    };
                    layers.push(Layer {
                        name: "clearcoat".into(),
                        surface: Surface { normal, roughness, ..Default::default() },
                        macro_: Macro { density, thickness: Param::Constant(0.0) },
                        medium: Medium {
                            albedo: Param::Constant([0.0; 3]),
                            metalness: Param::Constant(0.0),
                            transmittance: Param::Constant(1.0),
                            specular: Specular { ior: 1.5, ..Default::default() },
                            ..Default::default()
                        },
                        thin_film: None,
                    });
                }
            }
            layers.push(base);
            layers
        }
    };

    let mut origins = Origins::new(who.label, &ptr);
    record(&mut origins, "", &ptr, MATERIAL_ORIGINS);
    match layered {
        Some(_) => origins.written("layers", format!("{ptr}/extensions/{LAYERED_EXTENSION}/layers")),
        None => {
            if exts.contains_key("KHR_materials_unlit") {
                origins.set("emission", format!("{ptr}/pbrMetallicRoughness/baseColorFactor"), "baseColorFactor");
            }
            let base = layers.len() - 1;
            if base == 1 {
                record(&mut origins, "layers/0/", &ptr, CLEARCOAT_ORIGINS);
            }
            record(&mut origins, &format!("layers/{base}/"), &ptr, BASE_ORIGINS);
        }
    }
    let m = Material {
        name: material.name().map_or_else(|| format!("material{index}"), str::to_string),
        layers,
        alpha,
        double_sided: material.double_sided(),
        emission,
        occlusion,
        transmission: Default::default(),
    };
    Ok((m, origins))
}

/// The core metallic-roughness parameters of the substrate: base colour (and its alpha as
/// the density), metallic-roughness, normal map.
fn map_core_layer(ctx: &mut Ctx, material: &gltf::Material, alpha: &AlphaMode, ptr: &str, base: &mut Layer) {
    let pbr = material.pbr_metallic_roughness();
    // Base colour: RGB is the albedo, alpha the substrate's density (in OPAQUE mode glTF
    // ignores alpha, so the density stays 1 and no alpha channel is sampled).
    let bc = pbr.base_color_factor();
    let color = [bc[0], bc[1], bc[2]];
    let bc_ptr = format!("{ptr}/pbrMetallicRoughness/baseColorTexture");
    let bc_tex = pbr.base_color_texture();
    base.medium.albedo = match &bc_tex {
        Some(info) => Param::Texture(ctx.binding(
            info.texture().index(),
            info.tex_coord(),
            info.extensions(),
            ColorSpace::Srgb,
            Channels::Rgb,
            color,
            &bc_ptr,
        )),
        None => Param::Constant(color),
    };
    base.macro_.density = match (alpha, &bc_tex) {
        (AlphaMode::Opaque, _) => Param::Constant(1.0),
        (_, Some(info)) => Param::Texture(ctx.binding(
            info.texture().index(),
            info.tex_coord(),
            info.extensions(),
            ColorSpace::Srgb,
            Channels::A,
            bc[3],
            &bc_ptr,
        )),
        (_, None) => Param::Constant(bc[3]),
    };

    let mr_ptr = format!("{ptr}/pbrMetallicRoughness/metallicRoughnessTexture");
    match pbr.metallic_roughness_texture() {
        Some(info) => {
            let (t, tc, e) = (info.texture().index(), info.tex_coord(), info.extensions());
            base.medium.metalness =
                Param::Texture(ctx.binding(t, tc, e, ColorSpace::Linear, Channels::B, pbr.metallic_factor(), &mr_ptr));
            base.surface.roughness =
                Param::Texture(ctx.binding(t, tc, e, ColorSpace::Linear, Channels::G, pbr.roughness_factor(), &mr_ptr));
        }
        None => {
            base.medium.metalness = Param::Constant(pbr.metallic_factor());
            base.surface.roughness = Param::Constant(pbr.roughness_factor());
        }
    }
    if let Some(n) = material.normal_texture() {
        base.surface.normal = Some(ctx.binding(
            n.texture().index(),
            n.tex_coord(),
            n.extensions(),
            ColorSpace::Linear,
            Channels::Rgb,
            n.scale(),
            &format!("{ptr}/normalTexture"),
        ));
    }
}

/// The substrate's extensions (everything but clearcoat, emissive strength and unlit).
fn map_extensions(
    ctx: &mut Ctx,
    doc: &Document,
    who: &Who,
    ptr: &str,
    exts: &Map<String, Value>,
    base: &mut Layer,
) -> Result<(), ImportError> {
    let pointer = |name: &str| format!("{ptr}/extensions/{name}");

    if let Some(e) = exts.get("KHR_materials_ior") {
        let p = pointer("KHR_materials_ior");
        // The model's IOR has the specification's range: >= 1, or the special 0 (F0 = 1).
        base.medium.specular.ior = number(ctx, e, "ior", 1.5, &p);
    }

    if let Some(e) = exts.get("KHR_materials_specular") {
        let p = pointer("KHR_materials_specular");
        base.medium.specular.strength = scalar_param(ctx, doc, e, "specularFactor", 1.0, "specularTexture", Channels::A, &p)?;
        base.medium.specular.color =
            color_param(ctx, doc, who, e, "specularColorFactor", [1.0; 3], "specularColorTexture", &p)?;
    }

    if let Some(e) = exts.get("KHR_materials_sheen") {
        let p = pointer("KHR_materials_sheen");
        base.medium.sheen.color = color_param(ctx, doc, who, e, "sheenColorFactor", [0.0; 3], "sheenColorTexture", &p)?;
        base.medium.sheen.roughness =
            scalar_param(ctx, doc, e, "sheenRoughnessFactor", 0.0, "sheenRoughnessTexture", Channels::A, &p)?;
    }

    if let Some(e) = exts.get("KHR_materials_transmission") {
        let p = pointer("KHR_materials_transmission");
        base.medium.transmittance =
            scalar_param(ctx, doc, e, "transmissionFactor", 0.0, "transmissionTexture", Channels::R, &p)?;
    }

    if let Some(e) = exts.get("KHR_materials_diffuse_transmission") {
        let p = pointer("KHR_materials_diffuse_transmission");
        base.medium.diffuse_transmission =
            scalar_param(ctx, doc, e, "diffuseTransmissionFactor", 0.0, "diffuseTransmissionTexture", Channels::A, &p)?;
        base.medium.diffuse_transmission_color =
            color_param(ctx, doc, who, e, "diffuseTransmissionColorFactor", [1.0; 3], "diffuseTransmissionColorTexture", &p)?;
    }

    // Thickness 0 (the default) is thin-walled: transmission without a volume.
    if let Some(e) = exts.get("KHR_materials_volume") {
        let p = pointer("KHR_materials_volume");
        base.macro_.thickness = scalar_param(ctx, doc, e, "thicknessFactor", 0.0, "thicknessTexture", Channels::G, &p)?;
        base.medium.absorption.color = rgb(ctx, who, e, "attenuationColor", [1.0; 3], &p);
        // Absent is infinite (no absorption); a value is taken as read (the sanitize step
        // refuses one <= 0), and one that is not a number is infinite too (`number` warned).
        base.medium.absorption.distance = match e.get("attenuationDistance") {
            None => None,
            Some(_) => Some(number(ctx, e, "attenuationDistance", f32::INFINITY, &p)).filter(|d| d.is_finite()),
        };
        if !exts.contains_key("KHR_materials_transmission") && !exts.contains_key("KHR_materials_diffuse_transmission") {
            ctx.diag(
                Severity::Info,
                "volume-without-transmission",
                p,
                format!(
                    "{}: KHR_materials_volume without transmission or diffuse transmission has no effect in glTF",
                    who.label
                ),
            );
        }
    }

    if let Some(e) = exts.get("KHR_materials_dispersion") {
        let p = pointer("KHR_materials_dispersion");
        base.medium.dispersion = number(ctx, e, "dispersion", 0.0, &p);
    }

    if let Some(e) = exts.get("KHR_materials_iridescence") {
        let p = pointer("KHR_materials_iridescence");
        let intensity = scalar_param(ctx, doc, e, "iridescenceFactor", 0.0, "iridescenceTexture", Channels::R, &p)?;
        let ior = number(ctx, e, "iridescenceIor", 1.3, &p);
        let thickness_min = number(ctx, e, "iridescenceThicknessMinimum", 100.0, &p);
        let thickness_max = number(ctx, e, "iridescenceThicknessMaximum", 400.0, &p);
        let thickness = match e.get("iridescenceThicknessTexture") {
            Some(info) => Some(ctx.raw_binding(
                doc,
                info,
                ColorSpace::Linear,
                Channels::G,
                1.0,
                &format!("{p}/iridescenceThicknessTexture"),
            )?),
            None => None,
        };
        base.thin_film = Some(ThinFilm { intensity, ior, thickness_min, thickness_max, thickness });
    }

    if let Some(e) = exts.get("KHR_materials_anisotropy") {
        let p = pointer("KHR_materials_anisotropy");
        let strength = scalar_param(ctx, doc, e, "anisotropyStrength", 0.0, "anisotropyTexture", Channels::B, &p)?;
        let rotation = number(ctx, e, "anisotropyRotation", 0.0, &p);
        let direction = match e.get("anisotropyTexture") {
            Some(info) => {
                Some(ctx.raw_binding(doc, info, ColorSpace::Linear, Channels::Rg, 1.0, &format!("{p}/anisotropyTexture"))?)
            }
            None => None,
        };
        base.surface.anisotropy = Anisotropy { strength, rotation, direction };
    }
    Ok(())
}
