//! The model's parameters at a surface point: textures sampled, every layer's values
//! resolved, in world space.

use glam::{Vec2, Vec3, Vec4};
use lacquer_schema::{AlphaMode, Channels, Filter, Material, Param, Scene, Texture, TextureBinding, Wrap};

use crate::geometry::SurfacePoint;

/// The scene's materials, then the default one (for meshes without a material).
pub struct MaterialTable {
    pub materials: Vec<Material>,
    /// Whether light passes through the material's substrate (then its back faces count).
    pub transmits: Vec<bool>,
}

impl MaterialTable {
    pub fn new(scene: &Scene) -> Self {
        let mut materials = scene.materials.clone();
        materials.push(Material { name: "default".into(), ..Default::default() });
        let transmits = materials
            .iter()
            .map(|m| {
                m.substrate()
                    .is_some_and(|s| s.medium.transmittance.factor() > 0.0 || s.medium.diffuse_transmission.factor() > 0.0)
                    || m.alpha == AlphaMode::Blend
            })
            .collect();
        MaterialTable { materials, transmits }
    }

    pub fn index_for_mesh(&self, material: Option<usize>) -> usize {
        let default = self.materials.len() - 1;
        material.unwrap_or(default).min(default)
    }
}

pub struct TextureSet<'a> {
    pub textures: &'a [Texture],
}

fn wrap(x: i64, n: i64, w: Wrap) -> usize {
    (match w {
        Wrap::Repeat => x.rem_euclid(n),
        Wrap::ClampToEdge => x.clamp(0, n - 1),
        Wrap::MirroredRepeat => {
            let m = x.rem_euclid(2 * n);
            if m < n {
                m
            } else {
                2 * n - 1 - m
            }
        }
    }) as usize
}

impl TextureSet<'_> {
    /// A texel read as a GPU sampler does at its finest level: bilinear (or nearest)
    /// between texel centres, with the texture's wrap modes. A texture the importer did
    /// not decode reads white, as on the real-time path.
    pub fn sample(&self, index: usize, uv: Vec2) -> Vec4 {
        let Some(t) = self.textures.get(index) else {
            return Vec4::ONE;
        };
        let (w, h) = (t.info.width as i64, t.info.height as i64);
        if w <= 0 || h <= 0 || t.pixels.len() != (w * h) as usize {
            return Vec4::ONE;
        }
        let s = t.info.sampler;
        let at = |x: i64, y: i64| Vec4::from(t.pixels.get(wrap(y, h, s.wrap_t) * w as usize + wrap(x, w, s.wrap_s)));
        let (x, y) = (uv.x * w as f32 - 0.5, uv.y * h as f32 - 0.5);
        if s.mag_filter == Filter::Nearest {
            return at((x + 0.5).floor() as i64, (y + 0.5).floor() as i64);
        }
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let top = at(x0, y0) * (1.0 - fx) + at(x0 + 1, y0) * fx;
        let bottom = at(x0, y0 + 1) * (1.0 - fx) + at(x0 + 1, y0 + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    }

    fn read<T>(&self, b: &TextureBinding<T>, uv0: Vec2, uv1: Vec2) -> Vec4 {
        let mut uv = if b.uv_set == 0 { uv0 } else { uv1 };
        if let Some(t) = &b.uv_transform {
            // KHR_texture_transform: scale, rotate, offset.
            let s = uv * Vec2::from(t.scale);
            let (c, sn) = (t.rotation.cos(), t.rotation.sin());
            uv = Vec2::new(c * s.x + sn * s.y, -sn * s.x + c * s.y) + Vec2::from(t.offset);
        }
        self.sample(b.texture, uv)
    }

    pub fn scalar(&self, p: &Param<f32>, uv0: Vec2, uv1: Vec2) -> f32 {
        match p {
            Param::Constant(v) => *v,
            Param::Texture(b) => self.read(b, uv0, uv1)[b.channels.first()] * b.factor,
        }
    }

    pub fn color(&self, p: &Param<[f32; 3]>, uv0: Vec2, uv1: Vec2) -> Vec3 {
        match p {
            Param::Constant(v) => Vec3::from(*v),
            Param::Texture(b) => {
                let s = self.read(b, uv0, uv1);
                let c = match b.channels {
                    Channels::Rgb | Channels::Rg => s.truncate(),
                    ch => Vec3::splat(s[ch.first()]),
                };
                c * Vec3::from(b.factor)
            }
        }
    }
}

/// One layer's values at a point, world space.
#[derive(Clone, Debug)]
pub struct LayerValues {
    pub normal: Vec3,
    /// Tangent of the shading frame: the anisotropy direction, or any.
    pub tangent: Vec3,
    pub alpha_t: f32,
    pub alpha_b: f32,
    pub density: f32,
    pub thickness: f32,
    /// The model's albedo: a metal's F0 colour, the colour a dielectric's body shows.
    pub albedo: Vec3,
    /// The body's single-scattering albedo under its interface (`body_albedo`).
    pub body: Vec3,
    /// The weight of one diffuse transmission event of the body (`body_albedo`).
    pub body_transmission: Vec3,
    pub metalness: f32,
    pub ior: f32,
    pub spec_tint: Vec3,
    pub spec_strength: f32,
    pub transmittance: f32,
    /// Beer-Lambert coefficient per scene unit.
    pub sigma: Vec3,
    /// Lobe widening in roughness units per scene unit travelled.
    pub scattering: f32,
    pub sheen_color: Vec3,
    pub sheen_roughness: f32,
    /// The probability that one scattering of the body transmits (`body_albedo`).
    pub diffuse_transmission: f32,
}

/// The smallest roughness shaded: below it the GGX lobe is a delta that a punctual
/// light could never be seen in (the real-time path takes the same floor).
pub const MIN_ROUGHNESS: f32 = 0.03;

/// Beer-Lambert coefficient from "the colour light keeps after `distance`".
pub fn absorption_sigma(a: &lacquer_schema::Absorption) -> Vec3 {
    match a.distance {
        Some(d) if d > 0.0 && d.is_finite() => Vec3::from(a.color).map(|c| -(c.clamp(1e-30, 1.0)).ln() / d),
        _ => Vec3::ZERO,
    }
}

fn any_perpendicular(n: Vec3) -> Vec3 {
    let up = if n.y.abs() > 0.99 { Vec3::X } else { Vec3::Y };
    up.cross(n).normalize()
}

/// Internal diffuse reflectance of a smooth dielectric interface: the share of
/// cosine-distributed light from the side of IOR `n_inside` that the interface to
/// `n_outside` reflects back (total internal reflection included), 2 * integral of
/// F(mu) mu dmu. Tabulated once over the relative IOR, log-spaced in [1/4, 4].
fn internal_reflectance(n_inside: f32, n_outside: f32) -> f32 {
    use std::sync::OnceLock;
    const N: usize = 512;
    static TABLE: OnceLock<Vec<f32>> = OnceLock::new();
    let table = TABLE.get_or_init(|| {
        (0..N)
            .map(|i| {
                let eta = 4f32.powf(2.0 * i as f32 / (N - 1) as f32 - 1.0);
                const STEPS: usize = 1024;
                (0..STEPS)
                    .map(|k| {
                        let mu = (k as f32 + 0.5) / STEPS as f32;
                        crate::microsurface::fresnel_dielectric(mu, 1.0 / eta) * mu
                    })
                    .sum::<f32>()
                    * 2.0
                    / STEPS as f32
            })
            .collect()
    });
    let x = ((n_inside / n_outside).ln() / 4f32.ln() + 1.0) * 0.5 * (N - 1) as f32;
    let x = x.clamp(0.0, (N - 1) as f32);
    let (i, f) = (x.floor() as usize, x.fract());
    let j = (i + 1).min(N - 1);
    table[i] + (table[j] - table[i]) * f
}

/// The model's albedo of a dielectric is the colour its body shows through its own
/// interface, as glTF's baseColor and the real-time path's albedo x (1 - specular
/// albedo) mean it. A Lambertian under an interface sends some of its light back down
/// (internal reflectance r), where it meets its albedo again: its single-scattering
/// albedo b shows b (1 - r) / (1 - b r) per unit entering. That equals `a` for
/// b = a / (1 - r + a r): white stays white, and the colour is not the saturated
/// power series of b (which the random walk alone would make of `a`).
///
/// A body that transmits a share `dt` of its light (thin-walled diffuse transmission of
/// colour `c`) meets that choice again at every return from the interface. Transmitting
/// with probability p = dt (1 - r) / (1 - dt r) per scattering, weight
/// c (1 - dt r) / (1 - r + (1 - dt) a r), and reflecting with
/// b = a (1 - dt r) / (1 - r + (1 - dt) a r), the stack reflects (1 - dt) a and
/// transmits dt c of what crosses its interface: KHR_materials_diffuse_transmission's
/// split, whose BTDF is the transmission colour's, not the base colour's. No weight
/// exceeds 1 for white (a = c = 1: b = 1, weight 1). Returns (b, weight, p).
pub fn body_albedo(a: Vec3, dt: f32, c: Vec3, n_body: f32, n_above: f32) -> (Vec3, Vec3, f32) {
    let r = internal_reflectance(n_body, n_above);
    let p = if dt >= 1.0 { 1.0 } else { dt * (1.0 - r) / (1.0 - dt * r) };
    let denominator = (Vec3::splat(1.0 - r) + a * ((1.0 - dt) * r)).max(Vec3::splat(1e-6));
    let scale = (1.0 - dt * r) / denominator;
    (a * scale, c * scale, p)
}

/// A mapped normal bent just enough that the mirror direction of `wi` (towards the
/// viewer) stays above the geometric surface `ng`, as Cycles' bump-map correction
/// does: a normal map tilted away from the viewer otherwise sends every path under the
/// surface, a black patch no real-time shader (which clamps N.V) shows.
pub fn valid_reflection_normal(ng: Vec3, wi: Vec3, n: Vec3) -> Vec3 {
    let iz = wi.dot(ng);
    let threshold = (0.9 * iz).min(0.01);
    let r = n * (2.0 * n.dot(wi)) - wi;
    if iz <= 0.0 || r.dot(ng) >= threshold {
        return n;
    }
    // In the plane of ng and n: the normal whose reflection of wi rises `threshold`
    // above the surface, the root nearer n.
    let x = (n - ng * n.dot(ng)).normalize_or(any_perpendicular(ng));
    let ix = wi.dot(x);
    let a = ix * ix + iz * iz;
    let b = 2.0 * (a + iz * threshold);
    let c = (threshold + iz) * (threshold + iz);
    let root = (b * b - 4.0 * a * c).max(0.0).sqrt();
    let nz2 = 0.25 * if ix < 0.0 { b + root } else { b - root } / a.max(1e-12);
    (x * (1.0 - nz2).max(0.0).sqrt() + ng * nz2.max(0.0).sqrt()).normalize_or(ng)
}

/// Every layer of `m` at `sp`, outermost first; `n` is the side's shading normal, `ng`
/// the geometric normal on the same side and `wi` the direction back to the viewer.
pub fn layer_values(m: &Material, sp: &SurfacePoint, n: Vec3, ng: Vec3, wi: Vec3, tex: &TextureSet) -> Vec<LayerValues> {
    let (uv0, uv1) = (sp.uv0, sp.uv1);
    let last = m.layers.len().saturating_sub(1);
    // The tangent frame of the mesh (glTF: bitangent = cross(n, t) * w).
    let t_raw = sp.tangent.truncate();
    let t_ortho = t_raw - n * n.dot(t_raw);
    let has_tangent = t_ortho.length_squared() > 1e-12;
    let tangent = if has_tangent { t_ortho.normalize() } else { any_perpendicular(n) };
    let bitangent = n.cross(tangent) * if sp.tangent.w < 0.0 { -1.0 } else { 1.0 };
    m.layers
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let mut normal = n;
            if let Some(b) = &l.surface.normal {
                if has_tangent {
                    let s = tex.read(b, uv0, uv1).truncate() * 2.0 - Vec3::ONE;
                    let mapped = tangent * (s.x * b.factor) + bitangent * (s.y * b.factor) + n * s.z;
                    normal = valid_reflection_normal(ng, wi, mapped.normalize_or(n));
                }
            }
            let r = tex.scalar(&l.surface.roughness, uv0, uv1).clamp(MIN_ROUGHNESS, 1.0);
            let alpha = r * r;
            let a = &l.surface.anisotropy;
            let strength = tex.scalar(&a.strength, uv0, uv1).clamp(0.0, 1.0);
            // KHR_materials_anisotropy: the direction (texture RG in [-1, 1], else the
            // tangent) rotated by `rotation`; the lobe stretches to mix(alpha, 1, s^2).
            let d = match &a.direction {
                Some(b) => {
                    let s = tex.read(b, uv0, uv1);
                    Vec2::new(s.x * 2.0 - 1.0, s.y * 2.0 - 1.0)
                }
                None => Vec2::X,
            };
            let (c, sn) = (a.rotation.cos(), a.rotation.sin());
            let d = Vec2::new(c * d.x - sn * d.y, sn * d.x + c * d.y);
            let t_layer = (tangent * d.x + bitangent * d.y).normalize_or(tangent);
            let t_layer = (t_layer - normal * normal.dot(t_layer)).normalize_or(any_perpendicular(normal));
            let density = match (i == last, m.alpha) {
                (true, AlphaMode::Opaque) | (true, AlphaMode::Mask { .. }) => 1.0,
                _ => tex.scalar(&l.macro_.density, uv0, uv1).clamp(0.0, 1.0),
            };
            let md = &l.medium;
            let albedo = tex.color(&md.albedo, uv0, uv1).clamp(Vec3::ZERO, Vec3::ONE);
            let ior = md.specular.ior.max(1.0);
            // The body's light leaves into air whatever coats lie above: across parallel
            // interfaces the escape cone is air's (Snell), and through a coat's holes the
            // body's own interface meets air. Against the coat's IOR instead, a coated or
            // partly coated body came out a third darker than the same body bare.
            let n_outside = 1.0;
            let diffuse_transmission = tex.scalar(&md.diffuse_transmission, uv0, uv1).clamp(0.0, 1.0);
            let diffuse_transmission_color = tex.color(&md.diffuse_transmission_color, uv0, uv1).clamp(Vec3::ZERO, Vec3::ONE);
            let (body, body_transmission, diffuse_transmission) =
                body_albedo(albedo, diffuse_transmission, diffuse_transmission_color, ior, n_outside);
            LayerValues {
                normal,
                tangent: t_layer,
                alpha_t: alpha + (1.0 - alpha) * strength * strength,
                alpha_b: alpha,
                density,
                thickness: tex.scalar(&l.macro_.thickness, uv0, uv1).max(0.0),
                albedo,
                body,
                body_transmission,
                metalness: tex.scalar(&md.metalness, uv0, uv1).clamp(0.0, 1.0),
                ior,
                spec_tint: tex.color(&md.specular.color, uv0, uv1).max(Vec3::ZERO),
                spec_strength: tex.scalar(&md.specular.strength, uv0, uv1).clamp(0.0, 1.0),
                transmittance: tex.scalar(&md.transmittance, uv0, uv1).clamp(0.0, 1.0),
                sigma: absorption_sigma(&md.absorption),
                scattering: tex.scalar(&md.scattering, uv0, uv1).max(0.0),
                sheen_color: tex.color(&md.sheen.color, uv0, uv1).clamp(Vec3::ZERO, Vec3::ONE),
                sheen_roughness: tex.scalar(&md.sheen.roughness, uv0, uv1).clamp(MIN_ROUGHNESS, 1.0),
                diffuse_transmission,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_normal_tilted_away_from_the_viewer_is_bent_until_its_reflection_clears_the_surface() {
        let ng = Vec3::Z;
        let wi = Vec3::new(0.8, 0.0, 0.6);
        // A normal facing the viewer is kept as it is.
        let facing = Vec3::new(0.3, 0.1, 1.0).normalize();
        assert_eq!(valid_reflection_normal(ng, wi, facing), facing);
        // Tilted 60 degrees away: the mirror direction of wi would point into the surface.
        let away = Vec3::new(-0.866, 0.0, 0.5);
        let r_before = away * (2.0 * away.dot(wi)) - wi;
        assert!(r_before.z < 0.0);
        let bent = valid_reflection_normal(ng, wi, away);
        let r = bent * (2.0 * bent.dot(wi)) - wi;
        assert!((bent.length() - 1.0).abs() < 1e-5);
        // It rises the threshold (0.01) above the surface, and no more: the least bend.
        assert!((r.z - 0.01).abs() < 1e-3, "reflection z {}", r.z);
        assert!(bent.x < 0.0, "bent towards the tilt, not past the geometric normal: {bent}");
    }
}
