//! Optimisation passes over the model, before code generation: each is a small function
//! that rewrites a material into one that renders the same (within its stated error) with
//! less shader, and says whether it changed anything. The model is the IR, as naga's
//! passes work over naga's IR.

use lacquer_schema::{Channels, Layer, Material, Param, TextureBinding, TextureInfo, TextureStats};

use crate::features::{Features, LayerFeatures};

/// What code generation gets: the (rewritten) material and the features of its shader,
/// per layer and for the whole material. Passes only ever take something away.
#[derive(Clone, Debug)]
pub struct Plan {
    pub material: Material,
    /// One per layer of `material`, outermost first.
    pub layers: Vec<LayerFeatures>,
    /// The material-level features (the layer-level ones are the union of `layers`).
    pub features: Features,
}

impl Plan {
    /// The unoptimised plan: every feature in every layer (the uber-shader).
    pub fn everything(material: &Material) -> Plan {
        let mut layers = vec![LayerFeatures::ALL; material.layers.len()];
        // Nothing lies under the substrate to be refracted.
        if let Some(last) = layers.last_mut() {
            last.refraction = false;
        }
        Plan { material: material.clone(), layers, features: Features::ALL }
    }

    /// Keeps the layers (and their features) for which `keep` holds.
    fn retain_layers(&mut self, keep: impl Fn(usize, &Layer) -> bool) -> bool {
        let flags: Vec<bool> = self.material.layers.iter().enumerate().map(|(i, l)| keep(i, l)).collect();
        let before = self.layers.len();
        let mut it = flags.iter();
        self.material.layers.retain(|_| *it.next().unwrap());
        let mut it = flags.iter();
        self.layers.retain(|_| *it.next().unwrap());
        self.layers.len() != before
    }

    /// Turns `flag` off in each layer where `applies` holds; true if any was on.
    fn layer_off(&mut self, flag: fn(&mut LayerFeatures) -> &mut bool, applies: impl Fn(usize, &Layer) -> bool) -> bool {
        let mut changed = false;
        for (i, (l, f)) in self.material.layers.iter().zip(self.layers.iter_mut()).enumerate() {
            let on = flag(f);
            if *on && applies(i, l) {
                *on = false;
                changed = true;
            }
        }
        changed
    }
}

/// What the passes may consult besides the plan.
pub struct Context<'a> {
    pub textures: &'a [TextureInfo],
    /// The scene has punctual lights (its own, or the renderer's built-in one).
    pub lights: bool,
    /// Some of them are point or spot lights.
    pub positional_lights: bool,
}

/// A named pass.
pub struct Pass {
    pub name: &'static str,
    pub run: fn(&mut Plan, &Context) -> bool,
}

/// The passes, in the order they run.
pub const PASSES: &[Pass] = &[
    Pass { name: "fold-constant-textures", run: |p, cx| fold_constant_textures(&mut p.material, cx.textures) },
    Pass { name: "remove-transparent-layers", run: remove_transparent_layers },
    Pass { name: "remove-hidden-layers", run: remove_hidden_layers },
    // The talk's six.
    Pass { name: "monochrome-specular-single-channel", run: monochrome_specular_single_channel },
    Pass { name: "transmission-one-no-diffuse", run: transmission_one_no_diffuse },
    Pass { name: "thin-layer-no-refraction", run: thin_layer_no_refraction },
    Pass { name: "rough-bottom-no-specular", run: rough_bottom_no_specular },
    Pass { name: "no-scattering-no-blur", run: no_scattering_no_blur },
    Pass { name: "black-albedo-no-diffuse", run: black_albedo_no_diffuse },
    // Features a layer does not use.
    Pass { name: "isotropic-no-anisotropy", run: isotropic_no_anisotropy },
    Pass { name: "no-sheen", run: no_sheen },
    Pass { name: "no-thin-film", run: no_thin_film },
    Pass { name: "no-diffuse-transmission", run: no_diffuse_transmission },
    Pass { name: "opaque-medium-no-transmission", run: opaque_medium_no_transmission },
    Pass { name: "no-absorption", run: no_absorption },
    Pass { name: "full-density-no-coverage", run: full_density_no_coverage },
    Pass { name: "no-normal-map-no-tangents", run: no_normal_map_no_tangents },
    Pass { name: INLINE_CONSTANT_INPUTS, run: |p, _| !std::mem::replace(&mut p.features.inline_inputs, true) },
    // What the scene does not need.
    Pass { name: "no-lights-no-light-loop", run: |p, cx| !cx.lights && std::mem::replace(&mut p.features.lights, false) },
    Pass {
        name: "directional-lights-only",
        run: |p, cx| cx.lights && !cx.positional_lights && std::mem::replace(&mut p.features.positional_lights, false),
    },
];

/// Literal inputs written into the layer functions. Code generation decides which inputs
/// are literals: where none is (every input a texture or a slot of the variant's uniform),
/// the compiled material does not list the pass.
pub const INLINE_CONSTANT_INPUTS: &str = "inline-constant-inputs";

/// Runs every pass but those in `skip` (see `mask`); the names of those that changed the
/// plan.
pub fn optimize(plan: &mut Plan, cx: &Context, skip: u64) -> Vec<&'static str> {
    PASSES
        .iter()
        .enumerate()
        .filter(|(i, _)| skip & (1 << i) == 0)
        .filter_map(|(_, p)| (p.run)(plan, cx).then_some(p.name))
        .collect()
}

/// The `CompileOptions::skip_passes` mask of the passes named; an unknown name is an
/// error listing the known ones.
pub fn mask<S: AsRef<str>>(names: &[S]) -> Result<u64, String> {
    names.iter().try_fold(0u64, |m, name| {
        let name = name.as_ref();
        match PASSES.iter().position(|p| p.name == name) {
            Some(i) => Ok(m | 1 << i),
            None => Err(format!(
                "no pass named {name:?}; the passes: {}",
                PASSES.iter().map(|p| p.name).collect::<Vec<_>>().join(", ")
            )),
        }
    })
}

// The "~" of the talk's passes, each with the error it allows.

/// Transmission this close to 1 counts as 1: the diffuse lobe it drops is at most this
/// share of the layer's albedo.
pub const TRANSMISSION_ONE: f32 = 0.01;
/// A diffuse albedo below this (every channel, every texel) counts as black: the dropped
/// diffuse is at most this times the irradiance, a quarter of an 8-bit step of white.
pub const BLACK_ALBEDO: f32 = 1e-3;
/// A layer at most this thick does not refract the layers below (as KHR_materials_clearcoat
/// and OpenPBR's coat, which are thin): the layers below are shaded at the outside angle
/// instead of the refracted one. The error is largest at grazing angles; `tests/passes.rs`
/// measures it.
pub const THIN_LAYER: f32 = 0.1;
/// A dielectric substrate at least this rough (every texel) has its GGX lobe's direct
/// term evaluated in closed form at alpha = 1 (D = 1 / pi, V = 1 / (2 (N.L + N.V))): no
/// D or V per light; the image-based term is unchanged. Exact at roughness 1; at 0.9 the
/// error is what `tests/passes.rs` measures.
pub const ROUGH_SPECULAR: f32 = 0.9;
/// A layer whose scattering times thickness (the roughness it adds to what is seen
/// through it) is at most this blurs nothing: the lobes below lose at most this much
/// roughness.
pub const SCATTERING_ZERO: f32 = 1e-3;
/// A refracting substrate at most this rough, under layers that do not scatter, reads
/// the refracted scene at mip 0: its footprint is below half a pixel at 512 lines for a
/// background up to 1 scene unit behind at unit distance (alpha = 0.0025).
pub const SMOOTH_REFRACTION: f32 = 0.05;

/// The range a scalar parameter takes: a constant, or a texture's measured range times
/// its factor; None when a texture has no statistics.
fn range(p: &Param<f32>, textures: &[TextureInfo]) -> Option<(f32, f32)> {
    match p {
        Param::Constant(v) => Some((*v, *v)),
        Param::Texture(b) => {
            let stats = textures.get(b.texture)?.stats?;
            let c = b.channels.first();
            let (lo, hi) = (stats.min[c] * b.factor, stats.max[c] * b.factor);
            Some((lo.min(hi), lo.max(hi)))
        }
    }
}

/// The largest channel a colour parameter takes, where it is known.
fn color_max(p: &Param<[f32; 3]>, textures: &[TextureInfo]) -> Option<f32> {
    let m = |c: [f32; 3]| c[0].max(c[1]).max(c[2]);
    match p {
        Param::Constant(c) => Some(m(*c)),
        Param::Texture(b) => {
            let stats = textures.get(b.texture)?.stats?;
            let texel = if b.channels.swizzle().len() == 1 {
                [stats.max[b.channels.first()]; 3]
            } else {
                [stats.max[0], stats.max[1], stats.max[2]]
            };
            Some(m([texel[0] * b.factor[0], texel[1] * b.factor[1], texel[2] * b.factor[2]]))
        }
    }
}

/// Grey everywhere: R = G = B, as a constant or a texture (one channel, or measured
/// monochrome) with a grey factor.
fn grey(p: &Param<[f32; 3]>, textures: &[TextureInfo]) -> bool {
    let g = |c: [f32; 3]| (c[0] - c[1]).abs() < 1e-3 && (c[1] - c[2]).abs() < 1e-3;
    match p {
        Param::Constant(c) => g(*c),
        Param::Texture(b) => {
            let mono =
                b.channels.swizzle().len() == 1 || textures.get(b.texture).and_then(|t| t.stats).is_some_and(|s| s.monochrome);
            mono && g(b.factor)
        }
    }
}

/// The talk's "is input specular monochromatic? -> single channel transmission": what
/// every layer passes down is grey when its specular colour is, it is not metal, it has
/// no thin film and its absorption is grey; a layer that transmits nothing passes only
/// `1 - opacity`, grey whatever its colour. Then one channel carries it, and a blended
/// material takes the hardware blend instead of dual-source. Exact for grey inputs; a
/// constant colour whose channels differ by under 1e-3 counts as grey (`grey`), and its
/// green channel carries what passes.
pub fn monochrome_specular_single_channel(plan: &mut Plan, cx: &Context) -> bool {
    let grey_transmission = plan.material.layers.iter().zip(&plan.layers).all(|(l, f)| {
        let m = &l.medium;
        let transmits = range(&m.transmittance, cx.textures).is_none_or(|(_, hi)| hi > 0.0);
        let absorption_grey = m.absorption.distance.is_none() || grey(&Param::Constant(m.absorption.color), cx.textures);
        let film = f.thin_film && l.thin_film.as_ref().is_some_and(|t| t.intensity.factor() > 0.0);
        !transmits
            || (grey(&m.specular.color, cx.textures)
                && range(&m.metalness, cx.textures) == Some((0.0, 0.0))
                && !film
                && absorption_grey)
    });
    grey_transmission && std::mem::replace(&mut plan.features.rgb_transmission, false)
}

/// The talk's "transmission ~ 1 -> no diffuse": the diffuse albedo is scaled by
/// 1 - transmittance.
pub fn transmission_one_no_diffuse(plan: &mut Plan, cx: &Context) -> bool {
    plan.layer_off(
        |f| &mut f.diffuse,
        |_, l| range(&l.medium.transmittance, cx.textures).is_some_and(|(lo, _)| lo >= 1.0 - TRANSMISSION_ONE),
    )
}

/// The talk's "thin top layer -> no refraction between layers" (any layer, not only the
/// top: see `THIN_LAYER`). (An interface of relative IOR 1 is not bent by the code
/// generator in the first place.)
pub fn thin_layer_no_refraction(plan: &mut Plan, cx: &Context) -> bool {
    plan.layer_off(
        |f| &mut f.refraction,
        |_, l| range(&l.macro_.thickness, cx.textures).is_some_and(|(_, hi)| hi <= THIN_LAYER),
    )
}

/// The talk's "very rough non-metal bottom layer -> no specular for it" (its direct
/// specular in closed form): see `ROUGH_SPECULAR`. Not for a substrate with a thin film or anisotropy (the stand-in
/// lobe has neither).
pub fn rough_bottom_no_specular(plan: &mut Plan, cx: &Context) -> bool {
    let last = plan.material.layers.len().saturating_sub(1);
    let (layers, textures) = (&plan.layers, cx.textures);
    let eligible: Vec<bool> = plan
        .material
        .layers
        .iter()
        .zip(layers)
        .enumerate()
        .map(|(i, (l, f))| {
            i == last
                && range(&l.surface.roughness, textures).is_some_and(|(lo, _)| lo >= ROUGH_SPECULAR)
                && range(&l.medium.metalness, textures) == Some((0.0, 0.0))
                && !(f.thin_film && l.thin_film.as_ref().is_some_and(|t| t.intensity.factor() > 0.0))
                && !(f.anisotropy && l.surface.anisotropy.strength.factor() > 0.0)
        })
        .collect();
    plan.layer_off(|f| &mut f.specular, |i, _| eligible[i])
}

/// The talk's "scattering ~ 0 -> no blurry refraction": a layer that does not scatter
/// does not blur what is seen through it (`SCATTERING_ZERO`), and when none does and the
/// refracting substrate is smooth, the refracted scene is read at mip 0
/// (`SMOOTH_REFRACTION`).
pub fn no_scattering_no_blur(plan: &mut Plan, cx: &Context) -> bool {
    let flat = |l: &Layer| {
        let scattering = range(&l.medium.scattering, cx.textures).map(|(_, hi)| hi.max(0.0));
        let thickness = range(&l.macro_.thickness, cx.textures).map(|(_, hi)| hi.max(0.0));
        scattering.zip(thickness).is_some_and(|(s, t)| s * t <= SCATTERING_ZERO)
    };
    let mut changed = plan.layer_off(|f| &mut f.blur, |_, l| flat(l));
    let smooth = plan
        .material
        .substrate()
        .is_some_and(|s| range(&s.surface.roughness, cx.textures).is_some_and(|(_, hi)| hi <= SMOOTH_REFRACTION));
    if smooth && plan.layers.iter().all(|f| !f.blur) && plan.features.blurry_refraction {
        plan.features.blurry_refraction = false;
        changed = true;
    }
    changed
}

/// The talk's "black albedo (texture or constant) -> no diffuse", and metals (whose
/// diffuse albedo is 0): see `BLACK_ALBEDO`.
pub fn black_albedo_no_diffuse(plan: &mut Plan, cx: &Context) -> bool {
    plan.layer_off(
        |f| &mut f.diffuse,
        |_, l| {
            color_max(&l.medium.albedo, cx.textures).is_some_and(|m| m <= BLACK_ALBEDO)
                || range(&l.medium.metalness, cx.textures).is_some_and(|(lo, _)| lo >= 1.0)
        },
    )
}

/// Isotropic layers (strength 0) need no anisotropic lobe. Exact.
pub fn isotropic_no_anisotropy(plan: &mut Plan, cx: &Context) -> bool {
    plan.layer_off(
        |f| &mut f.anisotropy,
        |_, l| range(&l.surface.anisotropy.strength, cx.textures).is_some_and(|(_, hi)| hi <= 0.0),
    )
}

/// A black sheen colour is no sheen lobe. Exact.
pub fn no_sheen(plan: &mut Plan, cx: &Context) -> bool {
    plan.layer_off(|f| &mut f.sheen, |_, l| color_max(&l.medium.sheen.color, cx.textures).is_some_and(|m| m <= 0.0))
}

/// No film, or one of intensity 0: no film code, and (when no layer has one) no LUT
/// binding or sampling. Exact.
pub fn no_thin_film(plan: &mut Plan, cx: &Context) -> bool {
    plan.layer_off(
        |f| &mut f.thin_film,
        |_, l| l.thin_film.as_ref().is_none_or(|t| range(&t.intensity, cx.textures).is_some_and(|(_, hi)| hi <= 0.0)),
    )
}

/// No diffuse transmission (factor 0): no BTDF, no second irradiance sample. Exact.
pub fn no_diffuse_transmission(plan: &mut Plan, cx: &Context) -> bool {
    plan.layer_off(
        |f| &mut f.diffuse_transmission,
        |_, l| range(&l.medium.diffuse_transmission, cx.textures).is_some_and(|(_, hi)| hi <= 0.0),
    )
}

/// A medium of transmittance 0 passes nothing to the layers below: only what the layer
/// does not cover (1 - opacity) does. Exact.
pub fn opaque_medium_no_transmission(plan: &mut Plan, cx: &Context) -> bool {
    plan.layer_off(
        |f| &mut f.transmission,
        |_, l| range(&l.medium.transmittance, cx.textures).is_some_and(|(_, hi)| hi <= 0.0),
    )
}

/// A clear medium (no absorption distance, or a white colour) needs no Beer-Lambert
/// term; nor does one that passes nothing. Exact.
pub fn no_absorption(plan: &mut Plan, _: &Context) -> bool {
    let passes_nothing: Vec<bool> = plan.layers.iter().map(|f| !f.transmission).collect();
    plan.layer_off(
        |f| &mut f.absorption,
        |i, l| {
            let a = &l.medium.absorption;
            passes_nothing[i] || a.distance.is_none() || a.color.iter().all(|&c| c >= 1.0)
        },
    )
}

/// A layer of density 1 covers everything under it whatever the angle (geometric
/// opacity lerps from the density towards 1): opacity 1, no geometric opacity. So does an
/// opaque or masked material's substrate (its coverage is the material's). Exact.
pub fn full_density_no_coverage(plan: &mut Plan, _: &Context) -> bool {
    let last = plan.material.layers.len().saturating_sub(1);
    let solid_substrate = plan.material.alpha != lacquer_schema::AlphaMode::Blend;
    plan.layer_off(|f| &mut f.coverage, |i, l| constant(&l.macro_.density) == Some(1.0) || (i == last && solid_substrate))
}

/// No normal map and no anisotropic lobe left: the vertex stage passes no tangent
/// frame. Exact.
pub fn no_normal_map_no_tangents(plan: &mut Plan, _: &Context) -> bool {
    let needed = plan.material.layers.iter().zip(&plan.layers).any(|(l, f)| l.surface.normal.is_some() || f.anisotropy);
    !needed && std::mem::replace(&mut plan.features.tangents, false)
}

/// The constant a texture binding reads, when the importer found the texture constant:
/// every texel stores the same value, so `min` (= `max`) is what each holds, exactly.
fn constant_of(stats: &TextureStats, channels: Channels) -> [f32; 3] {
    let v = |c: usize| stats.min[c];
    match channels {
        Channels::R => [v(0); 3],
        Channels::G => [v(1); 3],
        Channels::B => [v(2); 3],
        Channels::A => [v(3); 3],
        Channels::Rg => [v(0), v(1), 0.0],
        Channels::Rgb => [v(0), v(1), v(2)],
    }
}

fn constant_stats<T>(b: &TextureBinding<T>, textures: &[TextureInfo]) -> Option<TextureStats> {
    textures.get(b.texture)?.stats.filter(|s| s.constant)
}

fn fold_scalar(p: &mut Param<f32>, textures: &[TextureInfo]) -> bool {
    let Param::Texture(b) = p else { return false };
    let Some(stats) = constant_stats(b, textures) else { return false };
    *p = Param::Constant(constant_of(&stats, b.channels)[0] * b.factor);
    true
}

fn fold_color(p: &mut Param<[f32; 3]>, textures: &[TextureInfo]) -> bool {
    let Param::Texture(b) = p else { return false };
    let Some(stats) = constant_stats(b, textures) else { return false };
    let c = constant_of(&stats, b.channels);
    *p = Param::Constant([c[0] * b.factor[0], c[1] * b.factor[1], c[2] * b.factor[2]]);
    true
}

/// A texture whose every texel stores the same value is a constant, factor times that
/// value: no binding, no sample. Exact in the parameter; the render without the fold reads
/// the value through the renderer's half-float texture, at most factor times half an
/// 8-bit step away.
/// (Normal maps, anisotropy directions and the occlusion are left alone: a constant normal
/// map still tilts the normal.)
pub fn fold_constant_textures(material: &mut Material, textures: &[TextureInfo]) -> bool {
    let mut changed = fold_color(&mut material.emission, textures);
    for l in &mut material.layers {
        let m = &mut l.medium;
        for p in [&mut l.surface.roughness, &mut l.surface.anisotropy.strength, &mut l.macro_.density, &mut l.macro_.thickness]
        {
            changed |= fold_scalar(p, textures);
        }
        for p in [
            &mut m.metalness,
            &mut m.transmittance,
            &mut m.scattering,
            &mut m.specular.strength,
            &mut m.sheen.roughness,
            &mut m.diffuse_transmission,
        ] {
            changed |= fold_scalar(p, textures);
        }
        for p in [&mut m.albedo, &mut m.specular.color, &mut m.sheen.color, &mut m.diffuse_transmission_color] {
            changed |= fold_color(p, textures);
        }
        if let Some(f) = &mut l.thin_film {
            changed |= fold_scalar(&mut f.intensity, textures);
        }
    }
    changed
}

fn constant(p: &Param<f32>) -> Option<f32> {
    match p {
        Param::Constant(v) => Some(*v),
        Param::Texture(_) => None,
    }
}

/// A layer of density 0 (constant) is not there: no ray meets it, whatever its thickness
/// (geometric opacity lerps from the density towards 1 only as thickness grows: with
/// thickness 0 it stays 0; so only thin layers are removed). Exact.
pub fn remove_transparent_layers(plan: &mut Plan, _: &Context) -> bool {
    let last = plan.material.layers.len().saturating_sub(1);
    plan.retain_layers(|i, l| {
        i == last || constant(&l.macro_.density) != Some(0.0) || constant(&l.macro_.thickness) != Some(0.0)
    })
}

/// Nothing below a layer that is fully opaque (density 1) and passes no light
/// (transmittance 0), both constant, is ever seen: it becomes the substrate. Exact. Only
/// for opaque materials: a masked or blended one keeps its coverage in the substrate.
pub fn remove_hidden_layers(plan: &mut Plan, _: &Context) -> bool {
    if plan.material.alpha != lacquer_schema::AlphaMode::Opaque {
        return false;
    }
    let opaque = plan
        .material
        .layers
        .iter()
        .position(|l| constant(&l.macro_.density) == Some(1.0) && constant(&l.medium.transmittance) == Some(0.0));
    match opaque {
        Some(i) if i + 1 < plan.material.layers.len() => {
            let changed = plan.retain_layers(|j, _| j <= i);
            // The new substrate has nothing under it to refract.
            plan.layers[i].refraction = false;
            changed
        }
        _ => false,
    }
}
