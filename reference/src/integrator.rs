//! Path tracing: camera paths through the scene, the layer stack walked at every
//! surface, next-event estimation to every punctual light and to the environment
//! (importance sampled, combined with the stack's own samples by the balance heuristic),
//! Beer-Lambert absorption inside transmissive volumes, Russian roulette.

use glam::Vec3;
use lacquer_schema::{Light, LightKind};

use crate::env::Env;
use crate::geometry::{invisible, Geometry};
use crate::material::{layer_values, MaterialTable, TextureSet};
use crate::microsurface::Rgb;
use crate::rng::Rng;
use crate::stack::{Connection, Exit, Stack};

/// Surfaces a path may meet before it is ended.
const MAX_DEPTH: usize = 48;

pub struct Context<'a> {
    pub geo: &'a Geometry,
    pub materials: &'a MaterialTable,
    pub textures: TextureSet<'a>,
    pub lights: &'a [Light],
    pub env: &'a Env,
    pub env_intensity: f32,
    /// Light between objects: shadows, reflections of other objects, multiple bounces.
    /// Off: one bounce, every light and the environment seen unoccluded from the first
    /// surface, as a rasteriser without global illumination sees them (what lies behind a
    /// transmissive surface is still seen through it).
    pub inter_object: bool,
}

/// A light's direction from `p`, the radiance (irradiance for a punctual light) it
/// brings, and its distance; KHR_lights_punctual's falloff, range window and cone.
fn light_at(l: &Light, p: Vec3) -> Option<(Vec3, Rgb, f32)> {
    let color = Vec3::from(l.color) * l.intensity;
    match l.kind {
        LightKind::Directional => Some((-Vec3::from(l.direction).normalize_or(Vec3::NEG_Y), color, f32::INFINITY)),
        LightKind::Point | LightKind::Spot { .. } => {
            let to = Vec3::from(l.position) - p;
            let d2 = to.length_squared().max(1e-8);
            let dist = d2.sqrt();
            let dir = to / dist;
            let mut att = 1.0 / d2;
            if let Some(r) = l.range.filter(|r| *r > 0.0) {
                att *= (1.0 - (dist / r).powi(4)).clamp(0.0, 1.0);
            }
            if let LightKind::Spot { inner_cone_angle, outer_cone_angle } = l.kind {
                let scale = 1.0 / (inner_cone_angle.cos() - outer_cone_angle.cos()).max(1e-3);
                let cd = Vec3::from(l.direction).normalize_or(Vec3::NEG_Y).dot(-dir);
                let a = (cd * scale - outer_cone_angle.cos() * scale).clamp(0.0, 1.0);
                att *= a * a;
            }
            (att > 0.0).then_some((dir, color * att, dist))
        }
    }
}

impl Context<'_> {
    fn skip(&self) -> impl Fn(usize, Vec3, Vec3) -> bool + '_ {
        |tri, b, d| invisible(self.geo, self.materials, &self.textures, tri, b, d)
    }

    fn visible(&self, p: Vec3, dir: Vec3, dist: f32) -> bool {
        if !self.inter_object {
            return true;
        }
        let eps = 1e-4 * self.geo.radius;
        self.geo.cast(p + dir * eps, dir, (dist - 2.0 * eps).max(0.0), &self.skip()).is_none()
    }

    fn env_radiance(&self, d: Vec3) -> Rgb {
        self.env.radiance(d) * self.env_intensity
    }

    /// Radiance along the camera ray `o + t d`, and whether it met the scene.
    pub fn radiance(&self, o: Vec3, d: Vec3, rng: &mut Rng) -> (Rgb, bool) {
        let eps = 1e-4 * self.geo.radius;
        let mut radiance = Rgb::ZERO;
        let mut throughput = Rgb::ONE;
        let (mut o, mut d) = (o, d);
        // Density of the stack event that sent the ray, for MIS with environment sampling;
        // None: nothing sampled the environment for this direction.
        let mut mis_pdf: Option<(f32, f32)> = None;
        // Beer-Lambert coefficient of the volume the path is in.
        let mut volume: Option<Vec3> = None;
        let mut scene_visible = true;
        let mut met = false;
        for depth in 0..MAX_DEPTH {
            let hit = if scene_visible { self.geo.cast(o, d, f32::INFINITY, &self.skip()) } else { None };
            let Some(hit) = hit else {
                let w = mis_pdf.map_or(1.0, |(p, ratio)| p / (p + self.env.pdf(d) * (1.0 + ratio)));
                radiance += throughput * self.env_radiance(d) * w;
                break;
            };
            if depth == 0 {
                met = true;
            }
            if let Some(sigma) = volume {
                throughput *= (-sigma * hit.t).exp();
            }
            let sp = self.geo.surface(&hit);
            let m = &self.materials.materials[sp.material];
            let front = d.dot(sp.ng) < 0.0;
            let transmits = self.materials.transmits[sp.material];
            // A double-sided opaque surface seen from behind is its own front.
            let flip = !front && !transmits;
            let (ng, n) = if flip { (-sp.ng, -sp.n) } else { (sp.ng, sp.n) };
            let from_top = front || flip;
            if from_top {
                radiance += throughput * self.textures.color(&m.emission, sp.uv0, sp.uv1);
            }
            let layers = layer_values(m, &sp, n, ng, -d, &self.textures);
            let substrate = layers.last().expect("materials have layers");
            let is_volume = substrate.transmittance > 0.0 && substrate.thickness > 0.0;
            // The slab lies in the outermost layer's shading frame, as a layered BSDF under a
            // normal map does (pbrt-v4 evaluates every BSDF in the shading frame); light
            // still reaches it only from its own side of the geometry (Cycles' rule), so
            // a tilted normal sees the part of its hemisphere above the surface.
            let slab = layers[0].normal;
            let stack =
                Stack { layers: &layers, n: slab, n_exit: if is_volume { substrate.ior } else { 1.0 }, volume: is_volume };
            let same_side = |dir: Vec3| (dir.dot(ng) > 0.0) == (dir.dot(slab) > 0.0);
            let top = sp.p + ng * eps;
            let bottom = sp.p - ng * eps;
            // Next-event estimation: each light's direction and visibility once per point.
            let lights: Vec<(Vec3, Rgb, bool)> = self
                .lights
                .iter()
                .filter_map(|l| {
                    let (dir, li, dist) = light_at(l, sp.p)?;
                    if !same_side(dir) {
                        return None;
                    }
                    let from = if dir.dot(ng) > 0.0 { top } else { bottom };
                    Some((dir, li, self.visible(from, dir, dist)))
                })
                .collect();
            let (env_dir, env_pdf) = self.env.sample(rng.f(), rng.f(), rng.f(), rng.f());
            let env_light = if env_dir.dot(ng) > 0.0 && same_side(env_dir) && self.visible(top, env_dir, f32::INFINITY) {
                self.env_radiance(env_dir) / env_pdf.max(1e-12)
            } else {
                Rgb::ZERO
            };
            let mut direct = Rgb::ZERO;
            // The balance heuristic over the strategies that make a path: the walk's own
            // exit (density `pdf`), the connection at the top, and for a body's chain the
            // light-side connection (`ratio` times the top's density).
            let light_side = |c: &Connection| matches!(c, Connection::FromLight { .. });
            let mut connect = |w: Rgb, c: Connection, rng: &mut Rng| {
                for &(dir, li, vis) in &lights {
                    if vis {
                        let found = stack.eval(c, dir, rng);
                        let share = if light_side(&c) { found.ratio } else { 1.0 } / (1.0 + found.ratio);
                        direct += w * found.f * li * share;
                    }
                }
                if env_light != Rgb::ZERO && !matches!(c, Connection::Back) {
                    let found = stack.eval(c, env_dir, rng);
                    let mine = if light_side(&c) { found.ratio } else { 1.0 };
                    direct += w * found.f * env_light * (env_pdf * mine / (found.pdf + env_pdf * (1.0 + found.ratio)));
                }
            };
            let exit = stack.walk(d, from_top, rng, &mut connect);
            radiance += throughput * direct;
            match exit {
                Exit::Absorbed => break,
                Exit::Through => {
                    o = sp.p + d * eps;
                    mis_pdf = None;
                    continue;
                }
                // A walk leaving the slab's side that the geometry hides is blocked there.
                Exit::Top { d: nd, .. } | Exit::Bottom { d: nd, .. } if !same_side(nd) => break,
                Exit::Top { d: nd, w, pdf, ratio } => {
                    throughput *= w;
                    d = nd;
                    o = top;
                    mis_pdf = Some((pdf, ratio));
                    if !from_top {
                        volume = None;
                    }
                    scene_visible = self.inter_object;
                }
                Exit::Bottom { d: nd, w, diffuse } => {
                    throughput *= w;
                    d = nd;
                    o = bottom;
                    mis_pdf = None;
                    if is_volume {
                        volume = Some(substrate.sigma);
                    }
                    scene_visible = self.inter_object || !diffuse;
                }
            }
            if depth >= 3 {
                let q = throughput.max_element().min(0.95);
                if q <= 0.0 || rng.f() >= q {
                    break;
                }
                throughput /= q;
            }
        }
        let finite = radiance.is_finite() && radiance.min_element() >= 0.0;
        (if finite { radiance } else { Rgb::ZERO }, met)
    }
}
