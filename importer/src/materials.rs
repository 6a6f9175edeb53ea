//! glTF materials onto the layered model: core metallic-roughness as the substrate
//! ("base"), KHR_materials_clearcoat as a layer over it, and the scalar extensions.

use gltf::Document;
use lacquer_schema::{
    AlphaMode, Anisotropy, Channels, ColorSpace, Layer, Macro, Material, Medium, Param, Severity, Specular, Surface,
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

/// A closed range a parameter must lie in (`hi` may be infinite).
#[derive(Clone, Copy)]
pub(crate) struct Range {
    pub lo: f32,
    pub hi: f32,
}

pub(crate) const UNIT: Range = Range { lo: 0.0, hi: 1.0 };
pub(crate) const NON_NEGATIVE: Range = Range { lo: 0.0, hi: f32::INFINITY };
pub(crate) const ANY: Range = Range { lo: f32::NEG_INFINITY, hi: f32::INFINITY };

pub(crate) fn range_text(r: Range) -> String {
    match (r.lo.is_finite(), r.hi.is_finite()) {
        (true, true) => format!("[{}, {}]", r.lo, r.hi),
        (true, false) => format!(">= {}", r.lo),
        (false, true) => format!("<= {}", r.hi),
        (false, false) => "any".into(),
    }
}

/// Clamps `x` into `r`, warning ("parameter-out-of-range" at `location`) when it was not.
pub(crate) fn clamp_warn(ctx: &mut Ctx, who: &Who, x: f32, r: Range, name: &str, location: &str) -> f32 {
    if x >= r.lo && x <= r.hi {
        return x;
    }
    let c = x.clamp(r.lo, r.hi);
    ctx.warn(
        "parameter-out-of-range",
        location,
        format!("{}: {name} is {x}, outside its range {}; clamped to {c}", who.label, range_text(r)),
    );
    c
}

/// A number in a range: absent is `default`, not a number is `default` with a warning,
/// out of range is clamped with a warning.
fn ranged(ctx: &mut Ctx, who: &Who, obj: &Value, key: &str, default: f32, r: Range, pointer: &str) -> f32 {
    let x = number(ctx, obj, key, default, pointer);
    clamp_warn(ctx, who, x, r, key, &format!("{pointer}/{key}"))
}

/// An RGB factor in a range, per component.
#[allow(clippy::too_many_arguments)]
fn ranged_color(ctx: &mut Ctx, who: &Who, obj: &Value, key: &str, default: [f32; 3], r: Range, pointer: &str) -> [f32; 3] {
    let Some(v) = obj.get(key) else { return default };
    let c = match f32_array::<3>(Some(v)) {
        Some(c) if c.iter().all(|x| x.is_finite()) => c,
        _ => {
            ctx.warn(
                "extension-bad-value",
                format!("{pointer}/{key}"),
                format!("{}: {key} is not three finite numbers; the default {default:?} is used", who.label),
            );
            return default;
        }
    };
    let mut out = c;
    let mut clamped = false;
    for x in &mut out {
        let y = x.clamp(r.lo, r.hi);
        clamped |= y != *x;
        *x = y;
    }
    if clamped {
        ctx.warn(
            "parameter-out-of-range",
            format!("{pointer}/{key}"),
            format!("{}: {key} is {c:?}, outside its range {} per component; clamped to {out:?}", who.label, range_text(r)),
        );
    }
    out
}

impl Ctx<'_> {
    /// The scene texture for (glTF texture, colour space), allocated on first use.
    pub(crate) fn texture_slot(&mut self, texture: usize, cs: ColorSpace) -> usize {
        if let Some(&i) = self.texture_slots.get(&(texture, cs)) {
            return i;
        }
        let i = self.texture_order.len();
        self.texture_order.push((texture, cs));
        self.texture_slots.insert((texture, cs), i);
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

/// A scalar factor (in `r`) times an optional linear texture's `channels`.
#[allow(clippy::too_many_arguments)]
fn scalar_param(
    ctx: &mut Ctx,
    doc: &Document,
    who: &Who,
    ext: &Value,
    factor_key: &str,
    default: f32,
    r: Range,
    texture_key: &str,
    channels: Channels,
    pointer: &str,
) -> Result<Param<f32>, ImportError> {
    let factor = ranged(ctx, who, ext, factor_key, default, r, pointer);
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

/// An RGB factor (in `r` per component) times an optional sRGB texture's RGB.
#[allow(clippy::too_many_arguments)]
fn color_param(
    ctx: &mut Ctx,
    doc: &Document,
    who: &Who,
    ext: &Value,
    factor_key: &str,
    default: [f32; 3],
    r: Range,
    texture_key: &str,
    pointer: &str,
) -> Result<Param<[f32; 3]>, ImportError> {
    let factor = ranged_color(ctx, who, ext, factor_key, default, r, pointer);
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

pub(crate) fn map_material(ctx: &mut Ctx, doc: &Document, material: &gltf::Material) -> Result<Material, ImportError> {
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
        Some(e) => ranged(
            ctx,
            &who,
            e,
            "emissiveStrength",
            1.0,
            NON_NEGATIVE,
            &format!("{ptr}/extensions/KHR_materials_emissive_strength"),
        ),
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
            crate::layered::map_extension(ctx, doc, &who, &ptr, ext)?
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
                let density =
                    scalar_param(ctx, doc, &who, cc, "clearcoatFactor", 0.0, UNIT, "clearcoatTexture", Channels::R, &p)?;
                if density.factor() > 0.0 || density.texture().is_some() {
                    let roughness = scalar_param(
                        ctx,
                        doc,
                        &who,
                        cc,
                        "clearcoatRoughnessFactor",
                        0.0,
                        UNIT,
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

    Ok(Material {
        name: material.name().map_or_else(|| format!("material{index}"), str::to_string),
        layers,
        alpha,
        double_sided: material.double_sided(),
        emission,
        occlusion,
        transmission: Default::default(),
    })
}

/// The core metallic-roughness parameters of the substrate: base colour (and its alpha as
/// the density), metallic-roughness, normal map.
fn map_core_layer(ctx: &mut Ctx, material: &gltf::Material, alpha: &AlphaMode, ptr: &str, base: &mut Layer) {
    let pbr = material.pbr_metallic_roughness();
    // Base colour: RGB is the albedo, alpha the substrate's density (in OPAQUE mode glTF
    // ignores alpha, so the density stays 1 and no alpha channel is sampled).
    let bc = pbr.base_color_factor();
    let rgb = [bc[0], bc[1], bc[2]];
    let bc_ptr = format!("{ptr}/pbrMetallicRoughness/baseColorTexture");
    let bc_tex = pbr.base_color_texture();
    base.medium.albedo = match &bc_tex {
        Some(info) => Param::Texture(ctx.binding(
            info.texture().index(),
            info.tex_coord(),
            info.extensions(),
            ColorSpace::Srgb,
            Channels::Rgb,
            rgb,
            &bc_ptr,
        )),
        None => Param::Constant(rgb),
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
        let ior = number(ctx, e, "ior", 1.5, &p);
        // 0 is the specification's special value (F0 = 1, as ((0 - 1) / (0 + 1))^2 gives).
        base.medium.specular.ior = if ior == 0.0 {
            0.0
        } else {
            clamp_warn(ctx, who, ior, Range { lo: 1.0, hi: f32::INFINITY }, "ior", &format!("{p}/ior"))
        };
    }

    if let Some(e) = exts.get("KHR_materials_specular") {
        let p = pointer("KHR_materials_specular");
        base.medium.specular.strength =
            scalar_param(ctx, doc, who, e, "specularFactor", 1.0, UNIT, "specularTexture", Channels::A, &p)?;
        base.medium.specular.color =
            color_param(ctx, doc, who, e, "specularColorFactor", [1.0; 3], NON_NEGATIVE, "specularColorTexture", &p)?;
    }

    if let Some(e) = exts.get("KHR_materials_sheen") {
        let p = pointer("KHR_materials_sheen");
        base.medium.sheen.color = color_param(ctx, doc, who, e, "sheenColorFactor", [0.0; 3], UNIT, "sheenColorTexture", &p)?;
        base.medium.sheen.roughness =
            scalar_param(ctx, doc, who, e, "sheenRoughnessFactor", 0.0, UNIT, "sheenRoughnessTexture", Channels::A, &p)?;
    }

    if let Some(e) = exts.get("KHR_materials_transmission") {
        let p = pointer("KHR_materials_transmission");
        base.medium.transmittance =
            scalar_param(ctx, doc, who, e, "transmissionFactor", 0.0, UNIT, "transmissionTexture", Channels::R, &p)?;
    }

    if let Some(e) = exts.get("KHR_materials_diffuse_transmission") {
        let p = pointer("KHR_materials_diffuse_transmission");
        base.medium.diffuse_transmission = scalar_param(
            ctx,
            doc,
            who,
            e,
            "diffuseTransmissionFactor",
            0.0,
            UNIT,
            "diffuseTransmissionTexture",
            Channels::A,
            &p,
        )?;
        base.medium.diffuse_transmission_color = color_param(
            ctx,
            doc,
            who,
            e,
            "diffuseTransmissionColorFactor",
            [1.0; 3],
            UNIT,
            "diffuseTransmissionColorTexture",
            &p,
        )?;
    }

    // Thickness 0 (the default) is thin-walled: transmission without a volume.
    if let Some(e) = exts.get("KHR_materials_volume") {
        let p = pointer("KHR_materials_volume");
        base.macro_.thickness =
            scalar_param(ctx, doc, who, e, "thicknessFactor", 0.0, NON_NEGATIVE, "thicknessTexture", Channels::G, &p)?;
        base.medium.absorption.color = ranged_color(ctx, who, e, "attenuationColor", [1.0; 3], UNIT, &p);
        base.medium.absorption.distance = match e.get("attenuationDistance") {
            None => None,
            Some(_) => {
                let d = number(ctx, e, "attenuationDistance", f32::INFINITY, &p);
                if d.is_infinite() {
                    None // not a number: `number` warned and gave the default, infinity
                } else if d <= 0.0 {
                    // The range is open at 0: there is no nearest valid value to clamp to.
                    ctx.warn(
                        "parameter-out-of-range",
                        format!("{p}/attenuationDistance"),
                        format!(
                            "{}: attenuationDistance is {d}, but it must be > 0; the default (infinite: no absorption) is used",
                            who.label
                        ),
                    );
                    None
                } else {
                    Some(d)
                }
            }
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
        base.medium.dispersion = ranged(ctx, who, e, "dispersion", 0.0, NON_NEGATIVE, &p);
    }

    if let Some(e) = exts.get("KHR_materials_iridescence") {
        let p = pointer("KHR_materials_iridescence");
        let intensity = scalar_param(ctx, doc, who, e, "iridescenceFactor", 0.0, UNIT, "iridescenceTexture", Channels::R, &p)?;
        let ior = ranged(ctx, who, e, "iridescenceIor", 1.3, Range { lo: 1.0, hi: f32::INFINITY }, &p);
        let thickness_min = ranged(ctx, who, e, "iridescenceThicknessMinimum", 100.0, NON_NEGATIVE, &p);
        let thickness_max = ranged(ctx, who, e, "iridescenceThicknessMaximum", 400.0, NON_NEGATIVE, &p);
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
        let strength = scalar_param(ctx, doc, who, e, "anisotropyStrength", 0.0, UNIT, "anisotropyTexture", Channels::B, &p)?;
        let rotation = ranged(ctx, who, e, "anisotropyRotation", 0.0, ANY, &p);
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
