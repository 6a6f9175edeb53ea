//! Optimisation passes over the model, before code generation: each is a small function
//! that rewrites a material into one that renders the same (within its stated error) with
//! less shader, and says whether it changed anything. The model is the IR, as naga's
//! passes work over naga's IR.

use lacquer_schema::{Channels, Layer, Material, Param, TextureBinding, TextureInfo, TextureStats};

/// A named pass.
pub struct Pass {
    pub name: &'static str,
    pub run: fn(&mut Material, &[TextureInfo]) -> bool,
}

/// The passes, in the order they run.
pub const PASSES: &[Pass] = &[
    Pass { name: "fold-constant-textures", run: fold_constant_textures },
    Pass { name: "remove-transparent-layers", run: remove_transparent_layers },
    Pass { name: "remove-hidden-layers", run: remove_hidden_layers },
];

/// Runs every pass; the names of those that changed the material.
pub fn optimize(material: &mut Material, textures: &[TextureInfo]) -> Vec<&'static str> {
    PASSES.iter().filter_map(|p| (p.run)(material, textures).then_some(p.name)).collect()
}

/// The constant a texture binding reads, when the importer found the texture constant:
/// every texel equal within `TextureStats::EPSILON` (one 8-bit step), which is then the
/// largest error the fold makes.
fn constant_of(stats: &TextureStats, channels: Channels) -> [f32; 3] {
    // The midpoint of the measured range: at most EPSILON / 2 from any texel.
    let v = |c: usize| 0.5 * (stats.min[c] + stats.max[c]);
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

/// A texture whose every texel is the same is a constant: no binding, no sample.
/// (Normal maps, anisotropy directions and the occlusion are left alone: a constant normal
/// map still tilts the normal.)
pub fn fold_constant_textures(material: &mut Material, textures: &[TextureInfo]) -> bool {
    let mut changed = fold_color(&mut material.emission, textures);
    for l in &mut material.layers {
        let m = &mut l.medium;
        for p in [&mut l.surface.roughness, &mut l.surface.anisotropy.strength, &mut l.macro_.density, &mut l.macro_.thickness] {
            changed |= fold_scalar(p, textures);
        }
        for p in [&mut m.metalness, &mut m.transmittance, &mut m.scattering, &mut m.specular.strength, &mut m.sheen.roughness, &mut m.diffuse_transmission] {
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
pub fn remove_transparent_layers(material: &mut Material, _: &[TextureInfo]) -> bool {
    let last = material.layers.len().saturating_sub(1);
    let before = material.layers.len();
    let mut i = 0;
    material.layers.retain(|l: &Layer| {
        let keep = i == last
            || constant(&l.macro_.density) != Some(0.0)
            || constant(&l.macro_.thickness) != Some(0.0);
        i += 1;
        keep
    });
    material.layers.len() != before
}

/// Nothing below a layer that is fully opaque (density 1) and passes no light
/// (transmittance 0), both constant, is ever seen: it becomes the substrate. Exact. Only
/// for opaque materials: a masked or blended one keeps its coverage in the substrate.
pub fn remove_hidden_layers(material: &mut Material, _: &[TextureInfo]) -> bool {
    if material.alpha != lacquer_schema::AlphaMode::Opaque {
        return false;
    }
    let opaque = material.layers.iter().position(|l| {
        constant(&l.macro_.density) == Some(1.0) && constant(&l.medium.transmittance) == Some(0.0)
    });
    match opaque {
        Some(i) if i + 1 < material.layers.len() => {
            material.layers.truncate(i + 1);
            true
        }
        _ => false,
    }
}
