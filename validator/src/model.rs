//! Plausibility of the imported model, so that glTF, USD and native materials share the
//! same checks: base colours and metalness against the PBR guides, IOR, a mirror-smooth
//! substrate, texture colour spaces against their slots, normal maps, and a white furnace
//! of each layer stack by the reference renderer (the model's own energy check: no second
//! furnace is written here). The thresholds are heuristics, named with their source in
//! the code table, and kept together below.

use std::collections::BTreeSet;

use lacquer_importer::{srgb_encode, srgb_to_linear};
use lacquer_schema::codes::{self, Rule};
use lacquer_schema::environment::EnvironmentSource;
use lacquer_schema::{Channels, ColorSpace, Instance, Material, Param, Scene, Texture, TextureBinding, IDENTITY};

use crate::report::{CheckRun, Issue, RawAsset, Texel, UsdSite};

pub const CHECK: &str = "material";
pub const FURNACE_CHECK: &str = "material.furnace";

/// Non-metal base colour, brightest channel, sRGB codes (Filament's tolerant range).
pub const BASE_COLOR_SRGB_MIN: u8 = 30;
pub const BASE_COLOR_SRGB_MAX: u8 = 240;
/// Metalness within this of 0 or 1 counts as binary.
pub const METALLIC_EPSILON: f32 = 0.05;
/// The share of texels over which a texel-wise finding becomes an issue.
pub const AREA: f32 = 0.25;
/// The share of a substrate at roughness exactly 0 that is reported.
pub const ROUGHNESS_ZERO_AREA: f32 = 0.5;
pub const IOR_MAX: f32 = 3.0;
/// | |n| - 1 | above this is not a unit normal (8-bit quantisation stays under 0.01).
pub const NORMAL_LENGTH_TOLERANCE: f32 = 0.1;
/// The share of non-unit texels a normal map may have.
pub const NORMAL_BAD_AREA: f32 = 0.05;
/// The furnace's gain that is an error: a band's mean above 1 + this, by more than three
/// of its standard errors.
pub const FURNACE_TOLERANCE: f64 = 0.03;

/// Where a material's issue is: the glTF / native document's `/materials/i`, or the USD
/// material's prim (the importer names USD materials by their path).
pub(crate) struct Site<'a> {
    pub index: usize,
    pub material: &'a Material,
    pub usd: bool,
}

impl Site<'_> {
    pub(crate) fn issue(&self, rule: &'static Rule, check: &'static str, what: &str, message: String) -> Issue {
        let mut issue =
            Issue::new(rule, check, format!("material {} `{}`, {what}: {message}", self.index, self.material.name));
        if self.usd {
            issue.usd = Some(UsdSite { prim_path: Some(self.material.name.clone()), ..Default::default() });
        } else {
            issue.pointer = Some(format!("/materials/{}", self.index));
        }
        issue
    }
}

/// Values of a parameter over the area: one per texel of its texture (the factor times
/// the channel read), or the constant alone.
struct Samples {
    values: Vec<f32>,
    /// The texture they come from, for texel locations.
    texture: Option<usize>,
}

fn channel(c: Channels) -> usize {
    match c {
        Channels::R | Channels::Rg | Channels::Rgb => 0,
        Channels::G => 1,
        Channels::B => 2,
        Channels::A => 3,
    }
}

fn loaded<'s, T>(scene: &'s Scene, b: &TextureBinding<T>) -> Option<&'s Texture> {
    scene.textures.get(b.texture).filter(|t| !t.pixels.is_empty())
}

fn scalar(scene: &Scene, p: &Param<f32>) -> Samples {
    match p.texture().and_then(|b| loaded(scene, b).map(|t| (b, t))) {
        Some((b, t)) => {
            let c = channel(b.channels);
            Samples { values: t.pixels.iter().map(|px| b.factor * px[c]).collect(), texture: Some(b.texture) }
        }
        None => Samples { values: vec![p.factor()], texture: None },
    }
}

/// The value of `s` at the relative position of texel `i` of a `w` x `h` grid (nearest).
fn at(s: &Samples, scene: &Scene, i: usize, w: usize, h: usize) -> f32 {
    match s.texture.map(|t| &scene.textures[t].info) {
        Some(info) if s.values.len() > 1 => {
            let (tw, th) = (info.width as usize, info.height as usize);
            let (x, y) = (i % w, i / w);
            s.values[(y * th / h).min(th - 1) * tw + (x * tw / w).min(tw - 1)]
        }
        _ => s.values[0],
    }
}

fn texel(scene: &Scene, texture: usize, i: usize) -> Texel {
    let info = &scene.textures[texture].info;
    let w = info.width.max(1);
    Texel { image: info.source.clone(), x: i as u32 % w, y: i as u32 / w }
}

/// Counts the texels (or the constant) where `bad` holds; the issue when their share
/// passes `area`, with the first one's location.
#[allow(clippy::too_many_arguments)] // one call shape for every texel rule: the rule's own words
fn over_area(
    site: &Site,
    scene: &Scene,
    rule: &'static Rule,
    what: &str,
    grid: Option<usize>,
    n: usize,
    area: f32,
    mut bad: impl FnMut(usize) -> bool,
    describe: &dyn Fn(usize) -> String,
) -> Option<Issue> {
    let mut count = 0usize;
    let mut first = None;
    for i in 0..n {
        if bad(i) {
            count += 1;
            first.get_or_insert(i);
        }
    }
    let first = first?;
    let share = count as f32 / n as f32;
    if share <= area && n > 1 {
        return None;
    }
    let message = match grid {
        Some(t) if n > 1 => format!(
            "{}: {:.0} % of the texels of `{}`, first at ({}, {})",
            describe(first),
            share * 100.0,
            scene.textures[t].info.source,
            first % scene.textures[t].info.width.max(1) as usize,
            first / scene.textures[t].info.width.max(1) as usize
        ),
        _ => describe(first),
    };
    let mut issue = site.issue(rule, CHECK, what, message);
    issue.texel = grid.filter(|_| n > 1).map(|t| texel(scene, t, first));
    Some(issue)
}

fn grid_of(scene: &Scene, a: Option<usize>, b: Option<usize>) -> (Option<usize>, usize, usize, usize) {
    match a.or(b) {
        Some(t) => {
            let info = &scene.textures[t].info;
            (Some(t), (info.width * info.height) as usize, info.width as usize, info.height as usize)
        }
        None => (None, 1, 1, 1),
    }
}

/// The smallest linear value whose sRGB code (`srgb_encode`, monotonic over [0, 1]) is at
/// least `code`: `srgb_encode(v) >= code` exactly when `v` is finite and `v >=` it.
fn linear_for_code(code: u8) -> f32 {
    if srgb_encode(0.0) >= code {
        return 0.0;
    }
    // encode(lo) < code <= encode(hi), over the bit patterns of [0, 1] (ordered as the values).
    let (mut lo, mut hi) = (0u32, 1.0f32.to_bits());
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if srgb_encode(f32::from_bits(mid)) >= code {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    f32::from_bits(hi)
}

fn check_material(scene: &Scene, site: &Site, out: &mut Vec<Issue>) {
    let m = site.material;
    for (li, layer) in m.layers.iter().enumerate() {
        let what = |param: &str| format!("layer {li} `{}` {param}", layer.name);
        let medium = &layer.medium;
        let metal = scalar(scene, &medium.metalness);

        // Base colour of the dielectric parts: the brightest channel, sRGB-encoded.
        let albedo_tex = medium.albedo.texture().and_then(|b| loaded(scene, b).map(|_| b));
        let (grid, n, w, h) = grid_of(scene, albedo_tex.map(|b| b.texture), metal.texture);
        let albedo_at = |i: usize| -> [f32; 3] {
            match albedo_tex {
                Some(b) => {
                    let t = &scene.textures[b.texture];
                    let px = t.pixels.get(i);
                    [0, 1, 2].map(|k| b.factor[k] * px[if b.channels == Channels::Rgb { k } else { channel(b.channels) }])
                }
                None => medium.albedo.factor(),
            }
        };
        let peak = |i: usize| albedo_at(i).into_iter().fold(0.0, f32::max);
        let code = |i: usize| srgb_encode(peak(i));
        // srgb_encode's verdicts as comparisons in linear space: no powf per texel.
        let (dark, bright) = (linear_for_code(BASE_COLOR_SRGB_MIN), linear_for_code(BASE_COLOR_SRGB_MAX + 1));
        let dielectric = |i: usize| at(&metal, scene, i, w, h) < 0.5;
        let describe = |i: usize| {
            let c = albedo_at(i);
            format!("base colour ({:.3}, {:.3}, {:.3}) linear, brightest channel {} sRGB", c[0], c[1], c[2], code(i))
        };
        if medium.transmittance.factor() < 1.0 {
            out.extend(over_area(
                site,
                scene,
                &codes::MAT_BASE_COLOR_TOO_DARK,
                &what("medium/albedo"),
                grid,
                n,
                AREA,
                |i| dielectric(i) && !(peak(i).is_finite() && peak(i) >= dark),
                &|i| format!("{} < {BASE_COLOR_SRGB_MIN}", describe(i)),
            ));
            out.extend(over_area(
                site,
                scene,
                &codes::MAT_BASE_COLOR_TOO_BRIGHT,
                &what("medium/albedo"),
                grid,
                n,
                AREA,
                |i| dielectric(i) && peak(i).is_finite() && peak(i) >= bright,
                &|i| format!("{} > {BASE_COLOR_SRGB_MAX}", describe(i)),
            ));
        }

        let fractional = |v: f32| v > METALLIC_EPSILON && v < 1.0 - METALLIC_EPSILON;
        out.extend(over_area(
            site,
            scene,
            &codes::MAT_METALLIC_FRACTIONAL,
            &what("medium/metalness"),
            metal.texture,
            metal.values.len(),
            AREA,
            |i| fractional(metal.values[i]),
            &|i| format!("metalness {:.3}", metal.values[i]),
        ));

        let ior = medium.specular.ior;
        if ior > IOR_MAX {
            out.push(site.issue(
                &codes::MAT_IOR_OUT_OF_RANGE,
                CHECK,
                &what("medium/specular/ior"),
                format!("IOR {ior} > {IOR_MAX} (F0 {:.2})", ((ior - 1.0) / (ior + 1.0)).powi(2)),
            ));
        }

        if li + 1 == m.layers.len() {
            let rough = scalar(scene, &layer.surface.roughness);
            out.extend(over_area(
                site,
                scene,
                &codes::MAT_ROUGHNESS_ZERO,
                &what("surface/roughness"),
                rough.texture,
                rough.values.len(),
                ROUGHNESS_ZERO_AREA,
                |i| rough.values[i] <= 0.0,
                &|_| "roughness 0".to_string(),
            ));
        }
    }
}

const COLOR_SLOTS: &str = "a colour slot (base colour, emission, sheen or specular colour)";

/// Every texture a material reads, with whether the slot holds colour.
fn slots(m: &Material) -> Vec<(usize, bool, &'static str)> {
    let mut out = Vec::new();
    let mut color = |p: &Param<[f32; 3]>, name| {
        if let Some(b) = p.texture() {
            out.push((b.texture, true, name));
        }
    };
    for l in &m.layers {
        color(&l.medium.albedo, "medium/albedo");
        color(&l.medium.sheen.color, "medium/sheen/color");
        color(&l.medium.specular.color, "medium/specular/color");
        color(&l.medium.diffuse_transmission_color, "medium/diffuse_transmission_color");
    }
    color(&m.emission, "emission");
    for l in &m.layers {
        let mut data = |p: &Param<f32>, name| {
            if let Some(b) = p.texture() {
                out.push((b.texture, false, name));
            }
        };
        data(&l.surface.roughness, "surface/roughness");
        data(&l.medium.metalness, "medium/metalness");
        data(&l.medium.transmittance, "medium/transmittance");
        data(&l.macro_.density, "macro/density");
        data(&l.macro_.thickness, "macro/thickness");
        data(&l.surface.anisotropy.strength, "surface/anisotropy/strength");
        if let Some(b) = &l.surface.normal {
            out.push((b.texture, false, "surface/normal"));
        }
    }
    if let Some(b) = &m.occlusion {
        out.push((b.texture, false, "occlusion"));
    }
    out
}

/// Float formats hold linear colour; 8-bit ones (PNG, JPEG, TGA, ...) sRGB-encoded colour.
fn float_format(source: &str) -> bool {
    let s = source.to_ascii_lowercase();
    s.ends_with(".exr") || s.ends_with(".hdr")
}

/// Share of non-unit texels, the blue channel's mean and the first bad texel, decoding
/// the stored values with `decode`.
fn normal_stats(t: &Texture, decode: impl Fn(f32) -> f32) -> (f32, f32, Option<usize>) {
    let mut bad = 0usize;
    let mut first = None;
    let mut blue = 0.0f64;
    for (i, px) in t.pixels.iter().enumerate() {
        let n = [0, 1, 2].map(|k| 2.0 * decode(px[k]) - 1.0);
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        // NaN lengths count as not unit.
        let unit = (len - 1.0).abs() <= NORMAL_LENGTH_TOLERANCE;
        if !unit {
            bad += 1;
            first.get_or_insert(i);
        }
        blue += decode(px[2]) as f64;
    }
    let n = t.pixels.len().max(1);
    (bad as f32 / n as f32, (blue / n as f64) as f32, first)
}

/// A decoding of stored texel values.
type Decode = fn(f32) -> f32;

fn check_textures(scene: &Scene, site: &Site, seen: &mut BTreeSet<(usize, &'static str)>, out: &mut Vec<Issue>) {
    for (ti, color, slot) in slots(site.material) {
        let Some(t) = scene.textures.get(ti) else { continue };
        if !seen.insert((ti, slot)) {
            continue;
        }
        let what = format!("{slot} texture `{}`", t.info.source);
        let mismatch = match (color, t.info.color_space) {
            (false, ColorSpace::Srgb) => Some("a data texture decoded as sRGB".to_string()),
            (false, cs) if cs != ColorSpace::Linear => Some(format!("a data texture decoded as colour ({cs:?})")),
            (true, ColorSpace::Linear) if !float_format(&t.info.source) => {
                Some(format!("an 8-bit image in {COLOR_SLOTS} decoded as linear; 8-bit colour images are sRGB-encoded"))
            }
            _ => None,
        };
        if let Some(m) = mismatch {
            out.push(site.issue(&codes::TEX_COLORSPACE_MISMATCH, CHECK, &what, m));
        }
        if slot != "surface/normal" || t.pixels.is_empty() {
            continue;
        }
        // The texels as stored, then decoded the other way.
        let (tagged, other): (Decode, Decode) = match t.info.color_space {
            ColorSpace::Linear => (|v| v, srgb_to_linear),
            ColorSpace::Srgb => (|v| v, |v| srgb_encode(v) as f32 / 255.0),
            // A normal map in a colour space is already reported as a mismatch above.
            _ => continue,
        };
        let (bad, blue, first) = normal_stats(t, tagged);
        let (other_bad, other_blue, _) = normal_stats(t, other);
        let located = |rule, message: String| {
            let mut issue = site.issue(rule, CHECK, &what, message);
            issue.texel = first.map(|i| texel(scene, ti, i));
            issue
        };
        if bad > NORMAL_BAD_AREA && other_bad <= NORMAL_BAD_AREA && other_blue > 0.5 {
            let as_ = if t.info.color_space == ColorSpace::Srgb { "linear" } else { "sRGB" };
            out.push(located(
                &codes::TEX_NORMAL_MAP_LOOKS_SRGB,
                format!(
                    "{:.0} % of the texels are not unit vectors as tagged ({:?}), {:.0} % when decoded as {as_}",
                    bad * 100.0,
                    t.info.color_space,
                    other_bad * 100.0
                ),
            ));
        } else if bad > NORMAL_BAD_AREA || blue < 0.5 {
            let mut why = Vec::new();
            if bad > NORMAL_BAD_AREA {
                why.push(format!("{:.0} % of the texels are not unit length (within {NORMAL_LENGTH_TOLERANCE})", bad * 100.0));
            }
            if blue < 0.5 {
                why.push(format!("the blue channel's mean is {blue:.3} < 0.5: probably not a tangent-space map"));
            }
            out.push(located(&codes::TEX_NORMAL_MAP_INVALID, why.join("; ")));
        }
    }
}

/// The material on a unit sphere under a uniform white environment, emission off: the
/// mean of each band of viewing angle, with its standard error.
/// Per band of cos(theta): (its lower bound, the mean, the standard error).
pub type FurnaceBands = Vec<(f32, f64, f64)>;

pub fn furnace(material: &Material, textures: Vec<Texture>) -> (Result<FurnaceBands, String>, Vec<Texture>) {
    let mut m = material.clone();
    m.emission = Param::Constant([0.0; 3]);
    m.alpha = lacquer_schema::AlphaMode::Opaque;
    let mut sphere = lacquer_importer::sphere::uv_sphere(1.0, 48, 24, 1.0);
    sphere.material = Some(0);
    let scene = Scene {
        source: "furnace".into(),
        meshes: vec![sphere],
        instances: vec![Instance { mesh: 0, transform: IDENTITY }],
        materials: vec![m],
        textures,
        ..Default::default()
    };
    let result = furnace_scene(&scene);
    (result, scene.textures)
}

/// Bands of cos(theta) between the view and the normal: [1, 0.75), [0.75, 0.5), ...
const BANDS: usize = 3;
const FURNACE_SIZE: u32 = 24;
const FURNACE_SPP: u32 = 64;

fn furnace_scene(scene: &Scene) -> Result<FurnaceBands, String> {
    let env = EnvironmentSource::Uniform([1.0; 3]).equirect();
    // The turntable frames the bounds' enclosing sphere: bounds of half-width 0.62 make
    // the unit sphere fill most of the frame without touching its edges.
    let view = lacquer_schema::camera::turntable_view(([-0.62; 3], [0.62; 3]), 0, 8, 1.0);
    let settings = lacquer_reference::Settings { spp: FURNACE_SPP, noise: None, seed: 1, inter_object: true };
    let size = FURNACE_SIZE;
    let image = lacquer_reference::render(scene, &[], &env, &view, (size, size), &settings, &mut |_, _| {})
        .map_err(|e| e.to_string())?;
    // The sphere's disc from the coverage: its centre and radius in pixels.
    let (mut area, mut cx, mut cy) = (0.0f64, 0.0f64, 0.0f64);
    for (i, &c) in image.coverage.iter().enumerate() {
        let c = c as f64;
        area += c;
        cx += c * ((i as u32 % size) as f64 + 0.5);
        cy += c * ((i as u32 / size) as f64 + 0.5);
    }
    if area < 1.0 {
        return Err("the sphere covers no pixel".into());
    }
    let (cx, cy, r) = (cx / area, cy / area, (area / std::f64::consts::PI).sqrt());
    let mut sum = [0.0f64; BANDS];
    let mut var = [0.0f64; BANDS];
    let mut n = [0usize; BANDS];
    for (i, &c) in image.coverage.iter().enumerate() {
        if c < 1.0 {
            continue;
        }
        let (x, y) = ((i as u32 % size) as f64 + 0.5 - cx, (i as u32 / size) as f64 + 0.5 - cy);
        let rho = ((x * x + y * y).sqrt() / r).min(1.0);
        let cos = (1.0 - rho * rho).sqrt();
        let band = (((1.0 - cos) * BANDS as f64) as usize).min(BANDS - 1);
        // The channels of a white furnace are one estimate.
        sum[band] += image.rgb[i].iter().map(|&v| v as f64).sum::<f64>() / 3.0;
        var[band] += image.variance[i].iter().map(|&v| v as f64).sum::<f64>() / 3.0;
        n[band] += 1;
    }
    Ok((0..BANDS)
        .filter(|&b| n[b] > 0)
        .map(|b| (1.0 - b as f32 / BANDS as f32, sum[b] / n[b] as f64, var[b].sqrt() / n[b] as f64))
        .collect())
}

/// The band of most grazing view that returns more than it receives, beyond the noise.
fn gain(bands: &[(f32, f64, f64)]) -> Option<(f32, f64, f64)> {
    bands.iter().copied().rfind(|&(_, mean, se)| mean > 1.0 + FURNACE_TOLERANCE && mean - 3.0 * se > 1.0)
}

fn check_furnace(scene: &mut Scene, usd: bool, out: &mut Vec<Issue>) -> Option<String> {
    let mut skipped = Vec::new();
    let mut textures = std::mem::take(&mut scene.textures);
    for (index, material) in scene.materials.iter().enumerate() {
        let site = Site { index, material, usd };
        // Materials that differ only in name measure the same.
        if scene.materials[..index].iter().any(|m| Material { name: m.name.clone(), ..material.clone() } == *m) {
            continue;
        }
        let unread = slots(material).into_iter().find(|&(t, ..)| textures.get(t).is_none_or(|t| t.pixels.is_empty()));
        let result = match unread {
            Some((_, _, slot)) => Err(format!("its {slot} texture was not read")),
            None => {
                let (result, back) = furnace(material, textures);
                textures = back;
                result
            }
        };
        match result {
            Ok(bands) => {
                if let Some((cos, mean, se)) = gain(&bands) {
                    let deg = |c: f32| c.acos().to_degrees();
                    out.push(site.issue(
                        &codes::LAYER_ENERGY_GAIN,
                        FURNACE_CHECK,
                        "layer stack",
                        format!(
                            "a white furnace returns {mean:.3} (standard error {se:.3}) of the light received, viewed {:.0}-{:.0} degrees from the normal",
                            deg(cos),
                            deg(cos - 1.0 / BANDS as f32)
                        ),
                    ));
                }
            }
            Err(why) => {
                out.push(site.issue(
                    &codes::LQ_CHECK_SKIPPED,
                    FURNACE_CHECK,
                    "layer stack",
                    format!("no white furnace: {why}"),
                ));
                skipped.push(material.name.clone());
            }
        }
    }
    scene.textures = textures;
    (!skipped.is_empty() && skipped.len() == scene.materials.len())
        .then(|| format!("the reference renderer cannot represent the materials {skipped:?}"))
}

/// Runs the model's checks on an imported scene.
pub fn run(scene: &mut Scene, usd: bool, furnace: bool, raw: &mut RawAsset) {
    let mut seen = BTreeSet::new();
    for (index, material) in scene.materials.iter().enumerate() {
        let site = Site { index, material, usd };
        check_material(scene, &site, &mut raw.issues);
        check_textures(scene, &site, &mut seen, &mut raw.issues);
    }
    raw.checks.push(CheckRun { name: CHECK.into(), skipped: None });
    let skipped = if furnace { check_furnace(scene, usd, &mut raw.issues) } else { Some("opt-in: --furnace".into()) };
    raw.checks.push(CheckRun { name: FURNACE_CHECK.into(), skipped });
}

#[cfg(test)]
mod tests {
    use super::*;
    use lacquer_schema::{Layer, TextureInfo};

    fn material(f: impl FnOnce(&mut Layer)) -> Material {
        let mut m = Material { name: "m".into(), ..Default::default() };
        f(&mut m.layers[0]);
        m
    }

    fn texture(source: &str, color_space: ColorSpace, w: u32, h: u32, pixels: Vec<[f32; 4]>) -> Texture {
        Texture {
            info: TextureInfo {
                name: source.into(),
                source: source.into(),
                width: w,
                height: h,
                color_space,
                sampler: Default::default(),
                stats: None,
            },
            pixels: pixels.into(),
        }
    }

    fn binding<T>(texture: usize, channels: Channels, factor: T) -> TextureBinding<T> {
        TextureBinding { texture, channels, factor, uv_set: 0, uv_transform: None }
    }

    /// The codes and messages of the model's checks (the furnace left out unless asked).
    fn issues(materials: Vec<Material>, textures: Vec<Texture>, furnace: bool) -> Vec<Issue> {
        let scene = Scene { materials, textures, ..Default::default() };
        let mut out = Vec::new();
        let mut seen = BTreeSet::new();
        for (index, material) in scene.materials.iter().enumerate() {
            let site = Site { index, material, usd: false };
            check_material(&scene, &site, &mut out);
            check_textures(&scene, &site, &mut seen, &mut out);
        }
        if furnace {
            let mut scene = scene;
            check_furnace(&mut scene, false, &mut out);
        }
        out
    }

    fn codes_of(issues: &[Issue]) -> Vec<&'static str> {
        issues.iter().map(|i| i.rule.code).collect()
    }

    #[test]
    fn linear_thresholds_give_srgb_encodes_verdicts() {
        for code in [1u8, BASE_COLOR_SRGB_MIN, BASE_COLOR_SRGB_MAX + 1, 255] {
            let t = linear_for_code(code);
            let mut values: Vec<f32> = (0..200_000).map(|i| -0.1 + 1.2 * i as f32 / 200_000.0).collect();
            values.extend([t, f32::from_bits(t.to_bits() - 1), f32::INFINITY, f32::NEG_INFINITY, f32::NAN, 1.0, 0.0]);
            for v in values {
                assert_eq!(srgb_encode(v) >= code, v.is_finite() && v >= t, "code {code}, value {v}");
            }
        }
    }

    #[test]
    fn base_colour_metalness_ior_and_roughness_against_their_ranges() {
        let grey = material(|l| l.medium.albedo = Param::Constant([0.18; 3]));
        assert!(issues(vec![grey], vec![], false).is_empty());
        let dark = material(|l| l.medium.albedo = Param::Constant([0.004; 3]));
        let found = issues(vec![dark], vec![], false);
        assert_eq!(codes_of(&found), ["MAT_BASE_COLOR_TOO_DARK"]);
        assert_eq!(found[0].pointer.as_deref(), Some("/materials/0"));
        assert!(found[0].message.contains("medium/albedo"), "{}", found[0].message);
        // A dark metal is no dielectric; white is too bright only for a dielectric.
        let dark_metal = material(|l| {
            l.medium.albedo = Param::Constant([0.004; 3]);
            l.medium.metalness = Param::Constant(1.0);
        });
        assert!(issues(vec![dark_metal], vec![], false).is_empty());
        let white = material(|l| l.medium.albedo = Param::Constant([1.0; 3]));
        assert_eq!(codes_of(&issues(vec![white], vec![], false)), ["MAT_BASE_COLOR_TOO_BRIGHT"]);
        let half_metal = material(|l| {
            l.medium.metalness = Param::Constant(0.5);
            l.medium.albedo = Param::Constant([0.5; 3]);
        });
        assert_eq!(codes_of(&issues(vec![half_metal], vec![], false)), ["MAT_METALLIC_FRACTIONAL"]);
        let diamond = material(|l| {
            l.medium.specular.ior = 2.42;
            l.medium.albedo = Param::Constant([0.5; 3]);
        });
        assert!(issues(vec![diamond], vec![], false).is_empty());
        let ior4 = material(|l| {
            l.medium.specular.ior = 4.0;
            l.medium.albedo = Param::Constant([0.5; 3]);
        });
        assert_eq!(codes_of(&issues(vec![ior4], vec![], false)), ["MAT_IOR_OUT_OF_RANGE"]);
        // Roughness 0 on the substrate, not on a coat above it.
        let mirror = material(|l| {
            l.surface.roughness = Param::Constant(0.0);
            l.medium.albedo = Param::Constant([0.5; 3]);
        });
        assert_eq!(codes_of(&issues(vec![mirror.clone()], vec![], false)), ["MAT_ROUGHNESS_ZERO"]);
        let mut coated = mirror;
        coated.layers.push(Layer {
            medium: lacquer_schema::Medium { albedo: Param::Constant([0.5; 3]), ..Default::default() },
            ..Default::default()
        });
        assert!(issues(vec![coated], vec![], false).is_empty());
    }

    #[test]
    fn texel_shares_decide_and_the_first_texel_is_located() {
        // A 4 x 2 metalness map: 3 of 8 texels grey (37 %) is over the 25 % share, 2 is not.
        let map = |grey: usize| {
            let pixels = (0..8).map(|i| if i < grey { [0.0, 0.0, 0.5, 1.0] } else { [0.0, 0.0, 1.0, 1.0] }).collect();
            texture("metal.png", ColorSpace::Linear, 4, 2, pixels)
        };
        let m = material(|l| {
            l.medium.metalness = Param::Texture(binding(0, Channels::B, 1.0));
            l.medium.albedo = Param::Constant([0.5; 3]);
        });
        assert!(issues(vec![m.clone()], vec![map(2)], false).is_empty());
        let found = issues(vec![m], vec![map(3)], false);
        assert_eq!(codes_of(&found), ["MAT_METALLIC_FRACTIONAL"]);
        assert_eq!(found[0].texel, Some(Texel { image: "metal.png".into(), x: 0, y: 0 }));
        // Roughness read from an empty channel: 0 everywhere.
        let rough = material(|l| {
            l.surface.roughness = Param::Texture(binding(0, Channels::G, 1.0));
            l.medium.albedo = Param::Constant([0.5; 3]);
        });
        assert_eq!(codes_of(&issues(vec![rough], vec![map(0)], false)), ["MAT_ROUGHNESS_ZERO"]);
        // Dark base colour texels where the metalness map says dielectric only.
        let albedo = texture("albedo.png", ColorSpace::Srgb, 2, 1, vec![[0.001, 0.001, 0.001, 1.0], [0.5, 0.5, 0.5, 1.0]]);
        let metal = texture("m.png", ColorSpace::Linear, 2, 1, vec![[0.0, 0.0, 1.0, 1.0], [0.0, 0.0, 0.0, 1.0]]);
        let m = material(|l| {
            l.medium.albedo = Param::Texture(binding(0, Channels::Rgb, [1.0; 3]));
            l.medium.metalness = Param::Texture(binding(1, Channels::B, 1.0));
        });
        assert!(issues(vec![m.clone()], vec![albedo.clone(), metal.clone()], false).is_empty());
        let flipped = texture("m.png", ColorSpace::Linear, 2, 1, vec![[0.0; 4], [0.0, 0.0, 1.0, 1.0]]);
        let found = issues(vec![m], vec![albedo, flipped], false);
        assert_eq!(codes_of(&found), ["MAT_BASE_COLOR_TOO_DARK"]);
        assert_eq!(found[0].texel, Some(Texel { image: "albedo.png".into(), x: 0, y: 0 }));
    }

    #[test]
    fn colour_spaces_and_normal_maps() {
        let flat = [0.5, 0.5, 1.0, 1.0];
        let normal = |t: Texture| {
            let m = material(|l| {
                l.surface.normal = Some(binding(0, Channels::Rgb, 1.0));
                l.medium.albedo = Param::Constant([0.5; 3]);
            });
            codes_of(&issues(vec![m], vec![t], false))
        };
        assert!(normal(texture("n.png", ColorSpace::Linear, 2, 1, vec![flat; 2])).is_empty());
        // Stored linear, decoded as sRGB by the tag: the flat normal becomes (0.21, 0.21, 1).
        let decoded = [srgb_to_linear(0.5), srgb_to_linear(0.5), 1.0, 1.0];
        assert_eq!(
            normal(texture("n.png", ColorSpace::Srgb, 2, 1, vec![decoded; 2])),
            ["TEX_COLORSPACE_MISMATCH", "TEX_NORMAL_MAP_LOOKS_SRGB"]
        );
        // Authored sRGB-encoded (the flat normal's linear values stored through the sRGB curve), tagged linear.
        let encoded = [0.735_357, 0.735_357, 1.0, 1.0];
        assert_eq!(normal(texture("n.png", ColorSpace::Linear, 2, 1, vec![encoded; 2])), ["TEX_NORMAL_MAP_LOOKS_SRGB"]);
        // Pointing into the surface: blue under 0.5.
        let inward = [0.5, 0.5, 0.0, 1.0];
        let found = normal(texture("n.png", ColorSpace::Linear, 2, 1, vec![inward; 2]));
        assert_eq!(found, ["TEX_NORMAL_MAP_INVALID"]);
        // A colour slot reading an 8-bit image as linear; a float image is linear colour.
        let colour = |source: &str| {
            let m = material(|l| l.medium.albedo = Param::Texture(binding(0, Channels::Rgb, [1.0; 3])));
            codes_of(&issues(vec![m], vec![texture(source, ColorSpace::Linear, 1, 1, vec![[0.3, 0.3, 0.3, 1.0]])], false))
        };
        assert_eq!(colour("albedo.png"), ["TEX_COLORSPACE_MISMATCH"]);
        assert!(colour("albedo.exr").is_empty());
    }

    #[test]
    fn the_furnace_finds_a_stack_that_gains_energy_and_passes_one_that_does_not() {
        let white = material(|l| l.medium.albedo = Param::Constant([1.0; 3]));
        let (bands, _) = furnace(&white, vec![]);
        let bands = bands.unwrap();
        assert_eq!(bands.len(), BANDS);
        for (k, (cos, mean, se)) in bands.iter().enumerate() {
            // Grazing views are few pixels and Fresnel's noise.
            assert!(
                (k + 1 == BANDS || *se < 0.05) && (mean - 1.0).abs() < 4.0 * se,
                "white dielectric at cos {cos}: {mean} (se {se})"
            );
        }
        // The reference clamps the model's colours to their ranges: even an unbounded
        // KHR_materials_specular colour conserves energy.
        let specular = material(|l| l.medium.specular.color = Param::Constant([20.0; 3]));
        assert_eq!(gain(&furnace(&specular, vec![]).0.unwrap()), None);
        // A surface that emits returns more than it receives: the furnace's own scene
        // finds it; the check turns emission off first.
        let emissive = Material { emission: Param::Constant([0.5; 3]), ..white.clone() };
        let mut sphere = lacquer_importer::sphere::uv_sphere(1.0, 48, 24, 1.0);
        sphere.material = Some(0);
        let scene = Scene {
            meshes: vec![sphere],
            instances: vec![Instance { mesh: 0, transform: IDENTITY }],
            materials: vec![emissive.clone()],
            ..Default::default()
        };
        let (_, mean, _) = gain(&furnace_scene(&scene).unwrap()).expect("an emitter gains");
        assert!((mean - 1.5).abs() < 0.1, "{mean}");
        let found = issues(vec![white, emissive], vec![], true);
        assert!(!codes_of(&found).contains(&"LAYER_ENERGY_GAIN"), "{:?}", codes_of(&found));
        // What the reference cannot represent is skipped, never passed.
        let film = material(|l| {
            l.thin_film = Some(lacquer_schema::ThinFilm { intensity: Param::Constant(1.0), ..Default::default() })
        });
        let found = issues(vec![film], vec![], true);
        assert!(codes_of(&found).contains(&"LQ_CHECK_SKIPPED"), "{:?}", codes_of(&found));
    }
}
