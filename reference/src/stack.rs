//! The layer stack at a surface point, evaluated by light transport: a random walk
//! between the layers' interfaces, as pbrt-v4's LayeredBxDF walks between its two, for
//! any number of layers. Each layer is, from the top:
//!
//! * coverage: the talk's geometric opacity (density lerped towards 1 by the inverse of
//!   Smith-Schlick shadowing over the thickness) is the probability that a path meets
//!   the layer at all; the choice is made once per path and layer (a hole stays a hole
//!   for the light coming back through it), the rest of the layer then does not exist;
//! * sheen (KHR_materials_sheen's Charlie lobe), which reflects its directional albedo
//!   times the sheen colour's maximum and passes the rest, both ways;
//! * the interface: a GGX microsurface (microsurface.rs), a conductor of F0 = albedo
//!   with probability metalness, else a dielectric of relative IOR medium over above;
//!   like coverage, the choice is made once per path and layer, so the layer is the
//!   mix of a metal and a dielectric layer (glTF's mix(dielectric_brdf, metal_brdf,
//!   metallic)), not a surface whose every bounce is metal by chance;
//! * the body, just under the interface: with probability 1 - transmittance a
//!   Lambertian scatterer (its diffuse transmission share goes through it, tinted) of
//!   the single-scattering albedo that shows the model's albedo through the interface
//!   (`material::body_albedo`), else light passes into
//! * the medium: Beer-Lambert absorption over the path length through its thickness,
//!   and its scattering, a GGX-shaped lobe around the direction whose roughness is the
//!   scattering times the distance travelled (light turned back past the layer's plane
//!   is absorbed); below the substrate's medium is the back side (thin-walled: air, the
//!   direction restored by Snell's law across the flat slab) or the object's volume.
//!
//! Next-event estimation connects at the top: the paths whose last scattering is the
//! topmost covered layer's sheen or interface reflection, or its interface's
//! transmission from below, are connected to a light by evaluating that event towards
//! it (the walk on the microsurface estimates the BSDF), which sees every path once.

use glam::Vec3;

use crate::material::LayerValues;
use crate::microsurface::{conductor_ior, schlick_edge_tint, Conductor, Dielectric, Micro, Rgb};
use crate::rng::Rng;
use crate::sheen;

/// Events after which a walk is given up (absorbed): real walks are much shorter.
const MAX_EVENTS: usize = 256;

/// The talk's geometric opacity.
pub fn geometric_opacity(cos: f32, density: f32, thickness: f32) -> f32 {
    let t = thickness.clamp(0.0, 1.0);
    let x = cos.abs();
    let denom = x * (1.0 - t) + t;
    let g = if denom > 0.0 { 1.0 - x / denom } else { 0.0 };
    density + (1.0 - density) * g
}

struct Frame {
    t: Vec3,
    b: Vec3,
    n: Vec3,
}

impl Frame {
    fn new(n: Vec3, t: Vec3) -> Self {
        let t = (t - n * n.dot(t)).normalize_or(if n.y.abs() > 0.99 { Vec3::X } else { Vec3::Y.cross(n).normalize() });
        Frame { t, b: n.cross(t), n }
    }
    fn local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.t), v.dot(self.b), v.dot(self.n))
    }
    fn world(&self, v: Vec3) -> Vec3 {
        self.t * v.x + self.b * v.y + self.n * v.z
    }
}

fn cosine_sample(u1: f32, u2: f32) -> Vec3 {
    let r = u1.sqrt();
    let phi = std::f32::consts::TAU * u2;
    Vec3::new(r * phi.cos(), r * phi.sin(), (1.0 - u1).max(0.0).sqrt())
}

/// A GGX-distributed direction around `axis` of roughness alpha (the medium's scattering).
fn perturb(axis: Vec3, alpha: f32, rng: &mut Rng) -> Vec3 {
    let (u1, u2) = (rng.f(), rng.f());
    let phi = std::f32::consts::TAU * u1;
    let a2 = alpha * alpha;
    let cos = ((1.0 - u2) / (1.0 + (a2 - 1.0) * u2)).max(0.0).sqrt();
    let sin = (1.0 - cos * cos).max(0.0).sqrt();
    Frame::new(axis, Vec3::X).world(Vec3::new(sin * phi.cos(), sin * phi.sin(), cos))
}

/// Where the walk can connect to a light.
#[derive(Clone, Copy, Debug)]
pub enum Connection {
    /// Sheen reflection at the top of `layer`, seen from `v`.
    Sheen { layer: usize, v: Vec3 },
    /// Interface reflection of `layer` from above, seen from `v`; `metal`: the walk's
    /// choice for the layer's interface (None: not made yet, the mix is evaluated).
    Reflect { layer: usize, v: Vec3, metal: Option<bool> },
    /// Interface transmission of `layer` from below, for a path travelling along `u`;
    /// `chain` when the path's last scattering was a body below (see `Chain`).
    Transmit { layer: usize, u: Vec3, chain: Option<Chain>, metal: Option<bool> },
    /// A scattering under the topmost covered layer, seen from `v`: the body of `layer`
    /// (Lambertian, up) or, `at_interface`, its interface's reflection from above. The
    /// light's path down to it is sampled from the light's side (through the interfaces
    /// above, smooth ones too), so a base under a clear coat is lit directly. `covered`:
    /// the walk's coverage choices above (bit i: layer i covered); `metal`, its metal
    /// choices for the interfaces down to `layer`.
    FromLight { layer: usize, v: Vec3, covered: u64, metal: Choices, at_interface: bool },
    /// The substrate's diffuse transmission out of the back of a thin-walled surface.
    Back,
}

/// A path whose last scattering is a body (Lambertian, up) under the topmost covered
/// layer, with only transmissions between: made by three strategies (the walk's own
/// exit, the connection at the top interface, and `Connection::FromLight`), weighed by the
/// balance heuristic over their densities of the chain of directions. `below`: the
/// body's density of its direction times the walk's densities of the transmissions up
/// to (not including) the top interface; `above`: the densities of sampling those
/// transmissions from above.
#[derive(Clone, Copy, Debug)]
pub struct Chain {
    pub below: f32,
    pub above: f32,
}

/// A walk's metal-or-dielectric choices for the layers' interfaces (bit i: layer i).
#[derive(Clone, Copy, Debug, Default)]
pub struct Choices {
    pub decided: u64,
    pub metal: u64,
}

impl Choices {
    fn of(metal: &[Option<bool>], upto: usize) -> Self {
        let mut c = Choices::default();
        for (i, m) in metal.iter().enumerate().take(upto.min(63) + 1) {
            if let Some(m) = m {
                c.decided |= 1 << i;
                c.metal |= u64::from(*m) << i;
            }
        }
        c
    }

    fn get(&self, i: usize) -> Option<bool> {
        (i < 64 && self.decided & (1 << i) != 0).then(|| self.metal & (1 << i) != 0)
    }
}

/// The weights of the conductor and the dielectric in an interface's BSDF, for the
/// walk's choice: the mix while it is open, else the one it made.
fn interface_weights(metal: Option<bool>, metalness: f32) -> (f32, f32) {
    match metal {
        None => (metalness, 1.0 - metalness),
        Some(true) => (1.0, 0.0),
        Some(false) => (0.0, 1.0),
    }
}

/// What a connection found towards a light direction.
#[derive(Clone, Copy, Debug)]
pub struct Found {
    /// BSDF x cos (with the throughput inside the stack from the connection on).
    pub f: Rgb,
    /// Density of the walk's own exit along the light direction (for MIS with the
    /// environment's sampling).
    pub pdf: f32,
    /// For the paths of a `Chain`: the light-side strategy's density over the top
    /// interface's (0: no light-side strategy for this path).
    pub ratio: f32,
}

/// A relative IOR of 1 (a coat over a body of its own IOR) passes light straight on: a
/// delta that the light-side and the view-side strategies cross alike, so it leaves
/// their densities' ratio as it is. Its transmission density as a function is 0, which
/// multiplied into either side zeroed both shares: a clear coat over a dielectric of the
/// same IOR hid the body from punctual lights (tests/reference.rs).
fn index_matched(eta: f32) -> bool {
    (eta - 1.0).abs() < 1e-4
}

fn finite_ratio(a: f32, b: f32) -> f32 {
    let r = a / b;
    if r.is_finite() {
        r.max(0.0)
    } else if a > 0.0 {
        1e30
    } else {
        0.0
    }
}

/// How a walk left the stack.
pub enum Exit {
    /// Out of the top, along `d`, with the density `pdf` of its last event (for MIS).
    Top {
        d: Vec3,
        w: Rgb,
        pdf: f32,
        ratio: f32,
    },
    /// Out of the bottom; `diffuse` when a body scattered it on the way.
    Bottom {
        d: Vec3,
        w: Rgb,
        diffuse: bool,
    },
    /// Every layer was a hole: the path goes on unchanged.
    Through,
    Absorbed,
}

pub struct Stack<'a> {
    pub layers: &'a [LayerValues],
    /// The slab's normal, towards its top.
    pub n: Vec3,
    /// IOR below the substrate: 1 (thin-walled: air behind) or the volume's.
    pub n_exit: f32,
    /// The substrate's medium is the object's volume (absorbed there, not in the slab).
    pub volume: bool,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum At {
    Sheen(usize, bool),
    Iface(usize, bool),
    Body(usize, bool),
    Medium(usize, bool),
    Down(usize),
    Up(usize),
}

struct Walk<'s, 'a> {
    s: &'s Stack<'a>,
    covered: Vec<Option<bool>>,
    metal: Vec<Option<bool>>,
    d: Vec3,
    n_cur: f32,
    w: Rgb,
    diffuse: bool,
    last_pdf: f32,
    last_ratio: f32,
    chain: Option<Chain>,
}

fn max3(c: Rgb) -> f32 {
    c.x.max(c.y).max(c.z)
}

impl Stack<'_> {
    fn micro(l: &LayerValues) -> Micro {
        Micro { ax: l.alpha_t, ay: l.alpha_b }
    }

    fn conductor(l: &LayerValues) -> Conductor {
        let c = [0, 1, 2].map(|i| conductor_ior(l.albedo[i], schlick_edge_tint(l.albedo[i])));
        Conductor { n: c.map(|x| x.0), k: c.map(|x| x.1) }
    }

    fn dielectric(l: &LayerValues) -> Dielectric {
        Dielectric { tint: l.spec_tint, strength: l.spec_strength }
    }

    fn sheen_q(l: &LayerValues, cos: f32) -> f32 {
        if l.sheen_color == Rgb::ZERO {
            return 0.0;
        }
        (max3(l.sheen_color) * sheen::albedo(l.sheen_roughness, cos.abs()).min(1.0)).clamp(0.0, 1.0)
    }

    /// IOR of the medium right above layer `i`'s interface for these coverage choices.
    fn n_above(&self, covered: &[Option<bool>], i: usize) -> f32 {
        (0..i).rev().find(|&j| covered[j] == Some(true)).map_or(1.0, |j| self.layers[j].ior)
    }

    /// A connection's BSDF x cos towards the world direction `l`, with the densities
    /// that multiple importance sampling weighs it by.
    pub fn eval(&self, c: Connection, l: Vec3, rng: &mut Rng) -> Found {
        let none = Found { f: Rgb::ZERO, pdf: 0.0, ratio: 0.0 };
        let found = |f: Rgb, pdf: f32| Found { f, pdf, ratio: 0.0 };
        match c {
            Connection::Sheen { layer, v } => {
                let ly = &self.layers[layer];
                let n = ly.normal;
                let (nv, nl) = (n.dot(v), n.dot(l));
                if nl <= 0.0 || l.dot(self.n) <= 0.0 {
                    return none;
                }
                let h = (v + l).normalize_or_zero();
                let f = sheen::brdf_cos(ly.sheen_roughness, nv, nl, n.dot(h)) * sheen::energy_scale(ly.sheen_roughness, nv);
                found(ly.sheen_color * f, nl / std::f32::consts::PI)
            }
            Connection::Reflect { layer, v, metal } => {
                let ly = &self.layers[layer];
                if l.dot(self.n) <= 0.0 {
                    return none;
                }
                let f = Frame::new(ly.normal, ly.tangent);
                let (vl, ll) = (f.local(v), f.local(l));
                if ll.z <= 0.0 || vl.z <= 0.0 {
                    return none;
                }
                let m = Self::micro(ly);
                let eta = ly.ior / self.n_above_top(layer);
                let out = Self::reflection(ly, &m, vl, ll, eta, metal, rng);
                found(out * (1.0 - Self::sheen_q(ly, ll.z)), m.reflection_pdf(vl, ll))
            }
            Connection::Transmit { layer, u, chain, metal } => {
                let ly = &self.layers[layer];
                let (_, dielectric) = interface_weights(metal, ly.metalness);
                if l.dot(self.n) <= 0.0 || dielectric <= 0.0 {
                    return none;
                }
                let f = Frame::new(ly.normal, ly.tangent);
                let (wi, ll) = (f.local(-u), f.local(l));
                if ll.z <= 0.0 || wi.z >= 0.0 {
                    return none;
                }
                let m = Self::micro(ly);
                let eta = ly.ior / self.n_above_top(layer);
                let t = m.dielectric_eval(wi, ll, eta, &Self::dielectric(ly), rng) * dielectric;
                let ratio = chain.map_or(0.0, |c| finite_ratio(c.above * m.transmission_pdf(ll, wi, eta), c.below));
                Found { f: t * (1.0 - Self::sheen_q(ly, ll.z)), pdf: m.transmission_pdf(wi, ll, eta), ratio }
            }
            Connection::FromLight { .. } => self.walk_from_light(c, l, rng).unwrap_or(none),
            Connection::Back => {
                let ly = self.layers.last().expect("a stack has layers");
                let cos = -l.dot(self.n);
                if cos <= 0.0 {
                    return none;
                }
                let mut t = ly.body_transmission * (ly.diffuse_transmission * cos / std::f32::consts::PI);
                if ly.thickness > 0.0 {
                    t *= (-ly.sigma * (ly.thickness / cos)).exp();
                }
                found(t, cos / std::f32::consts::PI)
            }
        }
    }

    /// `Connection::FromLight`: light from `l` sampled down through the covered layers
    /// above `layer` (their sheen, interface, body and medium), to the body's Lambertian
    /// lobe or the interface's reflection.
    fn walk_from_light(&self, c: Connection, l: Vec3, rng: &mut Rng) -> Option<Found> {
        let Connection::FromLight { layer, v, covered, metal, at_interface } = c else {
            return None;
        };
        if l.dot(self.n) <= 0.0 || v.dot(self.n) <= 0.0 {
            return None;
        }
        // The walk's coverage choices for the layers above (bit i: layer i covered).
        let covered = |i: usize| covered & (1 << i) != 0 || i == layer;
        let (mut w, mut p_above, mut p_below, mut pdf_exit) = (Rgb::ONE, 1.0f32, 1.0f32, 0.0f32);
        let mut travel = -l;
        let mut n_above = 1.0f32;
        let mut first = true;
        let mut top_delta = false;
        for i in 0..=layer {
            if !covered(i) {
                continue;
            }
            let ly = &self.layers[i];
            w *= 1.0 - Self::sheen_q(ly, travel.dot(ly.normal));
            if i == layer && at_interface {
                break;
            }
            let f = Frame::new(ly.normal, ly.tangent);
            let a = f.local(-travel);
            let (_, dielectric) = interface_weights(metal.get(i), ly.metalness);
            if a.z <= 0.0 || dielectric <= 0.0 {
                return None;
            }
            let m = Self::micro(ly);
            let eta = ly.ior / n_above;
            let (b, ws) = m.dielectric_sample(a, eta, &Self::dielectric(ly), rng)?;
            if b.z >= 0.0 {
                return None;
            }
            w *= ws * dielectric * (a.z / (eta * eta * -b.z));
            let matched = index_matched(eta);
            if !matched {
                p_above *= m.transmission_pdf(a, b, eta);
            }
            if first {
                pdf_exit = m.transmission_pdf(b, a, eta);
                // No connection at the top can cross a delta: this side takes it all.
                top_delta = matched;
                first = false;
            } else if !matched {
                p_below *= m.transmission_pdf(b, a, eta);
            }
            travel = f.world(b);
            if travel.dot(self.n) >= 0.0 {
                return None;
            }
            n_above = ly.ior;
            if i == layer {
                break;
            }
            w *= ly.transmittance;
            if ly.thickness > 0.0 {
                if ly.scattering > 0.0 {
                    return None;
                }
                w *= (-ly.sigma * (ly.thickness / travel.dot(self.n).abs().max(1e-6))).exp();
            }
        }
        let ly = &self.layers[layer];
        let u = -travel;
        if at_interface {
            let fr = Frame::new(ly.normal, ly.tangent);
            let (vl, ul) = (fr.local(v), fr.local(u));
            if vl.z <= 0.0 || ul.z <= 0.0 {
                return None;
            }
            let m = Self::micro(ly);
            let eta = ly.ior / n_above;
            let out = Self::reflection(ly, &m, vl, ul, eta, metal.get(layer), rng);
            let p_vertex = m.reflection_pdf(vl, ul);
            let ratio = if top_delta { 1e30 } else { finite_ratio(p_above, p_vertex * p_below) };
            return Some(Found { f: out * w, pdf: pdf_exit, ratio });
        }
        let cos = u.dot(ly.normal);
        if cos <= 0.0 {
            return None;
        }
        let p_body = cos / std::f32::consts::PI;
        let f = ly.body * ((1.0 - ly.diffuse_transmission) * cos / std::f32::consts::PI) * w;
        let ratio = if top_delta { 1e30 } else { finite_ratio(p_above, p_body * p_below) };
        Some(Found { f, pdf: pdf_exit, ratio })
    }

    /// An interface's reflection (BSDF x cos) between the local directions `v` and `l`,
    /// for the walk's metal choice.
    fn reflection(ly: &LayerValues, m: &Micro, v: Vec3, l: Vec3, eta: f32, metal: Option<bool>, rng: &mut Rng) -> Rgb {
        let (conductor, dielectric) = interface_weights(metal, ly.metalness);
        let mut out = Rgb::ZERO;
        if conductor > 0.0 {
            out += m.conductor_eval(v, l, &Self::conductor(ly), rng) * conductor;
        }
        if dielectric > 0.0 {
            out += m.dielectric_eval(v, l, eta, &Self::dielectric(ly), rng) * dielectric;
        }
        out
    }

    /// IOR above the topmost covered layer's interface: air (every layer above is a hole).
    fn n_above_top(&self, _layer: usize) -> f32 {
        1.0
    }

    /// A walk entering from the top (`from_top`, `d` travelling down) or from the bottom;
    /// `connect` is called at every connection with the throughput so far.
    pub fn walk(&self, d: Vec3, from_top: bool, rng: &mut Rng, connect: &mut dyn FnMut(Rgb, Connection, &mut Rng)) -> Exit {
        let n = self.layers.len();
        let mut w = Walk {
            s: self,
            covered: vec![None; n],
            metal: vec![None; n],
            d,
            n_cur: if from_top { 1.0 } else { self.n_exit },
            w: Rgb::ONE,
            diffuse: false,
            last_pdf: 0.0,
            last_ratio: 0.0,
            chain: None,
        };
        let mut at = if from_top { At::Down(usize::MAX) } else { At::Up(n) };
        let mut any_event = false;
        for _ in 0..MAX_EVENTS {
            if w.w.max_element() <= 0.0 || !w.w.is_finite() || !w.d.is_finite() {
                return Exit::Absorbed;
            }
            at = match at {
                At::Down(i) => {
                    let j = i.wrapping_add(1);
                    if j == n {
                        // Out of the bottom: into the back side's medium across the flat slab.
                        match w.restore(self.n, self.n_exit) {
                            Some(d) => {
                                if !any_event {
                                    return Exit::Through;
                                }
                                return Exit::Bottom { d, w: w.w, diffuse: w.diffuse };
                            }
                            None => At::Up(n),
                        }
                    } else if w.decide(j, rng) {
                        At::Sheen(j, true)
                    } else {
                        At::Down(j)
                    }
                }
                At::Up(i) => {
                    if i == 0 {
                        if !any_event {
                            return Exit::Through;
                        }
                        return Exit::Top { d: w.d, w: w.w, pdf: w.last_pdf, ratio: w.last_ratio };
                    }
                    let j = i - 1;
                    if w.decide(j, rng) {
                        if j == n - 1 && w.n_cur != self.layers[j].ior && !self.volume {
                            // Into the substrate from behind: no interface there.
                            match w.restore(self.n, self.layers[j].ior) {
                                Some(d) => w.d = d,
                                None => return Exit::Absorbed,
                            }
                        }
                        At::Medium(j, false)
                    } else {
                        At::Up(j)
                    }
                }
                At::Sheen(i, down) => {
                    any_event = true;
                    w.sheen(i, down, rng, connect)
                }
                At::Iface(i, down) => w.interface(i, down, rng, connect),
                At::Body(i, down) => w.body(i, down, rng, connect),
                At::Medium(i, down) => {
                    any_event = true;
                    w.medium(i, down, rng)
                }
            };
            if at == At::Down(usize::MAX) {
                return Exit::Absorbed;
            }
        }
        Exit::Absorbed
    }
}

/// Marks an absorbed walk (no position has this value otherwise after the start).
const ABSORBED: At = At::Down(usize::MAX);

impl Walk<'_, '_> {
    fn decide(&mut self, i: usize, rng: &mut Rng) -> bool {
        if let Some(c) = self.covered[i] {
            return c;
        }
        let l = &self.s.layers[i];
        let o = geometric_opacity(self.d.dot(self.s.n), l.density, l.thickness);
        let c = o >= 1.0 || rng.f() < o;
        self.covered[i] = Some(c);
        c
    }

    /// Every layer above `i` decided, for a path met from below.
    fn decide_above(&mut self, i: usize, rng: &mut Rng) {
        for j in (0..i).rev() {
            self.decide(j, rng);
        }
    }

    fn topmost(&self, i: usize) -> bool {
        (0..i).all(|j| self.covered[j] == Some(false))
    }

    /// The direction across the flat slab into a medium of IOR `to` (Snell's law of the
    /// tangential part); None under total internal reflection (then it is reflected).
    fn restore(&mut self, n: Vec3, to: f32) -> Option<Vec3> {
        let c = self.d.dot(n);
        let tang = (self.d - n * c) * (self.n_cur / to);
        let t2 = tang.length_squared();
        if t2 >= 1.0 {
            self.d -= 2.0 * c * n;
            return None;
        }
        self.n_cur = to;
        Some((tang + n * (c.signum() * (1.0 - t2).sqrt())).normalize())
    }

    fn side_ok(&self, up: bool) -> bool {
        (self.d.dot(self.s.n) > 0.0) == up
    }

    fn sheen(&mut self, i: usize, down: bool, rng: &mut Rng, connect: &mut dyn FnMut(Rgb, Connection, &mut Rng)) -> At {
        let l = &self.s.layers[i];
        if down && self.topmost(i) && l.sheen_color != Rgb::ZERO {
            connect(self.w, Connection::Sheen { layer: i, v: -self.d }, rng);
        }
        let n = if down { l.normal } else { -l.normal };
        let v = -self.d;
        let q = Stack::sheen_q(l, v.dot(n));
        if q > 0.0 && rng.f() < q {
            let f = Frame::new(n, l.tangent);
            let dl = f.world(cosine_sample(rng.f(), rng.f()));
            let h = (v + dl).normalize_or_zero();
            let (nv, nl) = (v.dot(n), dl.dot(n));
            let brdf_cos = sheen::brdf_cos(l.sheen_roughness, nv, nl, h.dot(n)) * sheen::energy_scale(l.sheen_roughness, nv);
            self.w *= l.sheen_color * (brdf_cos * std::f32::consts::PI / (nl.max(1e-6) * q));
            self.d = dl;
            self.last_pdf = nl / std::f32::consts::PI;
            self.last_ratio = 0.0;
            self.chain = None;
            if !self.side_ok(down) {
                return ABSORBED;
            }
            return if down { At::Up(i) } else { At::Iface(i, true) };
        }
        if down {
            At::Iface(i, true)
        } else {
            At::Up(i)
        }
    }

    fn interface(&mut self, i: usize, down: bool, rng: &mut Rng, connect: &mut dyn FnMut(Rgb, Connection, &mut Rng)) -> At {
        if !down {
            self.decide_above(i, rng);
        }
        let l = &self.s.layers[i];
        let topmost = self.topmost(i);
        if topmost {
            let metal = self.metal[i];
            let c = if down {
                Connection::Reflect { layer: i, v: -self.d, metal }
            } else {
                Connection::Transmit { layer: i, u: self.d, chain: self.chain, metal }
            };
            connect(self.w, c, rng);
        } else if down && i < 64 {
            let covered = (0..i).filter(|&j| self.covered[j] == Some(true)).fold(0u64, |m, j| m | 1 << j);
            let metal = Choices::of(&self.metal, i);
            connect(self.w, Connection::FromLight { layer: i, v: -self.d, covered, metal, at_interface: true }, rng);
        }
        // A reflection from above under the topmost layer starts a chain.
        let starts_chain = down && !topmost && i < 64;
        // Only a transmission up keeps a chain (see `Chain`).
        let chain = self.chain.take();
        let f = Frame::new(l.normal, l.tangent);
        let wi = f.local(-self.d);
        let m = Stack::micro(l);
        let n_above = self.s.n_above(&self.covered, i);
        let metal = *self.metal[i].get_or_insert_with(|| rng.f() < l.metalness);
        if metal {
            // Metal reflects, from whichever side it is met.
            let flip = if wi.z < 0.0 { -1.0 } else { 1.0 };
            let wi_side = Vec3::new(wi.x, wi.y, wi.z * flip);
            let Some((wo, weight)) = m.conductor_sample(wi_side, &Stack::conductor(l), rng) else {
                return ABSORBED;
            };
            self.w *= weight;
            self.d = f.world(Vec3::new(wo.x, wo.y, wo.z * flip));
            if down {
                self.last_pdf = m.reflection_pdf(wi_side, wo);
                self.last_ratio = 0.0;
                if starts_chain {
                    self.chain = Some(Chain { below: self.last_pdf, above: 1.0 });
                }
            }
        } else {
            let eta = l.ior / n_above;
            let Some((wo, weight)) = m.dielectric_sample(wi, eta, &Stack::dielectric(l), rng) else {
                return ABSORBED;
            };
            self.w *= weight;
            let transmitted = (wo.z > 0.0) != (wi.z > 0.0);
            if down {
                self.last_pdf = m.reflection_pdf(wi, wo);
                self.last_ratio = 0.0;
                if starts_chain && !transmitted {
                    self.chain = Some(Chain { below: self.last_pdf, above: 1.0 });
                }
            } else if transmitted {
                self.last_pdf = m.transmission_pdf(wi, wo, eta);
                if topmost && (eta - 1.0).abs() < 1e-4 {
                    // Relative IOR 1 passes light straight on: no connection can make
                    // this path, the walk's own exit takes it all.
                    self.last_pdf = 1e30;
                }
                let back = m.transmission_pdf(wo, wi, eta);
                if let Some(mut c) = chain {
                    if topmost {
                        self.last_ratio = finite_ratio(c.above * back, c.below);
                    } else {
                        if !index_matched(eta) {
                            c.below *= self.last_pdf;
                            c.above *= back;
                        }
                        self.chain = Some(c);
                    }
                } else if topmost {
                    self.last_ratio = 0.0;
                }
            }
            self.d = f.world(wo);
            if transmitted {
                self.n_cur = if down { l.ior } else { n_above };
                if !self.side_ok(!down) {
                    return ABSORBED;
                }
                return if down { At::Body(i, true) } else { At::Sheen(i, false) };
            }
        }
        if !self.side_ok(down) {
            return ABSORBED;
        }
        if down {
            At::Sheen(i, false)
        } else {
            At::Body(i, true)
        }
    }

    fn body(&mut self, i: usize, down: bool, rng: &mut Rng, connect: &mut dyn FnMut(Rgb, Connection, &mut Rng)) -> At {
        let s = self.s;
        let l = &s.layers[i];
        if rng.f() >= 1.0 - l.transmittance {
            return if down { At::Medium(i, true) } else { At::Iface(i, false) };
        }
        self.diffuse = true;
        self.chain = None;
        let last = i == s.layers.len() - 1;
        if down && last && !s.volume && l.diffuse_transmission > 0.0 {
            connect(self.w, Connection::Back, rng);
        }
        if down && i < 64 {
            let covered = (0..i).filter(|&j| self.covered[j] == Some(true)).fold(0u64, |m, j| m | 1 << j);
            let metal = Choices::of(&self.metal, i);
            connect(self.w, Connection::FromLight { layer: i, v: -self.d, covered, metal, at_interface: false }, rng);
        }
        // Lambertian, about the layer's normal on the side it leaves by.
        let transmit = rng.f() < l.diffuse_transmission;
        let up = down != transmit;
        let n = if up { l.normal } else { -l.normal };
        self.d = Frame::new(n, l.tangent).world(cosine_sample(rng.f(), rng.f()));
        self.w *= if transmit { l.body_transmission } else { l.body };
        if transmit && down && last && !s.volume {
            // A thin wall's diffuse transmission leaves into the medium behind as its
            // Lambertian BTDF: no second interface, no total internal reflection there.
            self.n_cur = s.n_exit;
        }
        if !self.side_ok(up) {
            return ABSORBED;
        }
        if down && up && i < 64 {
            // A chain starts: the body's density of its direction.
            let p = self.d.dot(l.normal).max(0.0) / std::f32::consts::PI;
            self.chain = Some(Chain { below: p, above: 1.0 });
        }
        match (down, up) {
            (true, true) | (false, true) => At::Iface(i, false),
            (_, false) => At::Medium(i, true),
        }
    }

    fn medium(&mut self, i: usize, down: bool, rng: &mut Rng) -> At {
        let s = self.s;
        let l = &s.layers[i];
        let last = i == s.layers.len() - 1;
        if l.thickness > 0.0 && !(last && s.volume) {
            let cos = self.d.dot(s.n).abs().max(1e-6);
            let length = l.thickness / cos;
            self.w *= (-l.sigma * length).exp();
            if l.scattering > 0.0 {
                let r = (l.scattering * length).min(1.0);
                self.d = perturb(self.d, (r * r).max(1e-6), rng);
                self.chain = None;
                if !self.side_ok(!down) {
                    return ABSORBED;
                }
            }
        }
        if down {
            At::Down(i)
        } else {
            At::Body(i, false)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn layer(f: impl FnOnce(&mut LayerValues)) -> LayerValues {
        let mut l = LayerValues {
            normal: Vec3::Z,
            tangent: Vec3::X,
            alpha_t: 0.25,
            alpha_b: 0.25,
            density: 1.0,
            thickness: 0.0,
            albedo: Vec3::ONE,
            body: Vec3::ONE,
            body_transmission: Vec3::ONE,
            metalness: 0.0,
            ior: 1.5,
            spec_tint: Vec3::ONE,
            spec_strength: 1.0,
            transmittance: 0.0,
            sigma: Vec3::ZERO,
            scattering: 0.0,
            sheen_color: Vec3::ZERO,
            sheen_roughness: 0.5,
            diffuse_transmission: 0.0,
        };
        f(&mut l);
        l
    }

    /// The mean weight of the walks that leave the stack: what it returns of what falls on it.
    fn albedo(layers: &[LayerValues], cos: f32) -> f32 {
        let s = Stack { layers, n: Vec3::Z, n_exit: 1.0, volume: false };
        let d = -Vec3::new((1.0 - cos * cos).sqrt(), 0.0, cos);
        let mut rng = Rng::new(9, 9, 9);
        let n = 100_000;
        let mut sum = 0.0f64;
        for _ in 0..n {
            match s.walk(d, true, &mut rng, &mut |_, _, _| {}) {
                Exit::Top { w, .. } | Exit::Bottom { w, .. } => sum += (w.x + w.y + w.z) as f64 / 3.0,
                Exit::Through => sum += 1.0,
                Exit::Absorbed => {}
            }
        }
        (sum / n as f64) as f32
    }

    #[test]
    fn lossless_stacks_return_what_falls_on_them() {
        let cases = [
            ("white dielectric", vec![layer(|_| {})]),
            ("rough white dielectric", vec![layer(|l| (l.alpha_t, l.alpha_b) = (1.0, 1.0))]),
            ("white sheen on white", vec![layer(|l| l.sheen_color = Vec3::ONE)]),
            ("clear glass", vec![layer(|l| l.transmittance = 1.0)]),
            ("coat over white", vec![layer(|l| l.transmittance = 1.0), layer(|_| {})]),
            (
                "white metal, alpha 1",
                vec![layer(|l| {
                    l.metalness = 1.0;
                    (l.alpha_t, l.alpha_b) = (1.0, 1.0);
                })],
            ),
        ];
        let mut bad = Vec::new();
        for (name, layers) in &cases {
            for cos in [0.9, 0.5, 0.15] {
                let a = albedo(layers, cos);
                eprintln!("{name} at cos {cos}: {a:.4}");
                if (a - 1.0).abs() > 0.005 {
                    bad.push(format!("{name} at cos {cos}: {a:.4}"));
                }
            }
        }
        assert!(bad.is_empty(), "{bad:?}");
    }

    /// A thin wall with diffuse transmission splits the light that crosses its
    /// interface as KHR_materials_diffuse_transmission does: (1 - dt) base colour back up,
    /// dt transmission colour out of the back (not times the base colour, and with no
    /// second interface behind). Against a smooth interface's 1 - F(0) = 0.96 the
    /// model says 0.24 up and (0.48, 0.19, 0.05) back; transmitting with the base colour
    /// and reflecting at a second interface behind once sent (0.26, 0.10, 0.02) back.
    #[test]
    fn diffuse_transmission_splits_as_the_model_says() {
        let (a, dt, c) = (0.5f32, 0.5f32, Vec3::new(1.0, 0.4, 0.1));
        let values = layer(|l| {
            (l.alpha_t, l.alpha_b) = (0.01, 0.01);
            l.albedo = Vec3::splat(a);
            (l.body, l.body_transmission, l.diffuse_transmission) = crate::material::body_albedo(l.albedo, dt, c, 1.5, 1.0);
        });
        let layers = [values];
        let s = Stack { layers: &layers, n: Vec3::Z, n_exit: 1.0, volume: false };
        let mut rng = Rng::new(4, 4, 4);
        let n = 200_000;
        let (mut up, mut back) = (0.0f64, [0.0f64; 3]);
        for _ in 0..n {
            match s.walk(-Vec3::Z, true, &mut rng, &mut |_, _, _| {}) {
                // The mirror reflection of the smooth interface is not the body's.
                Exit::Top { d, w, .. } if d.z < 0.999 => up += f64::from(w.x),
                Exit::Bottom { w, .. } => (0..3).for_each(|i| back[i] += f64::from(w[i])),
                _ => {}
            }
        }
        let crossed = 1.0 - 0.04;
        let up = up / n as f64;
        let back = back.map(|b| b / n as f64);
        eprintln!(
            "diffuse up {up:.4} (model {:.4}), back {back:.4?} (model {:.4?})",
            crossed * (1.0 - dt) * a,
            c * (crossed * dt)
        );
        assert!((up - f64::from(crossed * (1.0 - dt) * a)).abs() < 0.01, "up {up}");
        for i in 0..3 {
            assert!((back[i] - f64::from(crossed * dt * c[i])).abs() < 0.01, "back {back:?}");
        }
    }

    /// A half-metal layer is the mix of its metal and its dielectric ends (glTF's
    /// mix(dielectric_brdf, metal_brdf, metallic)): its albedo is the mean of theirs.
    /// Choosing metal at every bounce instead darkens the mix (light under the
    /// interface crosses it twice and meets metal from below): 0.15 lower at 0.5.
    #[test]
    fn a_half_metal_is_the_mix_of_its_ends() {
        let stack = |m: f32| {
            vec![layer(|l| {
                (l.alpha_t, l.alpha_b) = (0.5, 0.5);
                l.albedo = Vec3::splat(0.8);
                l.body = crate::material::body_albedo(l.albedo, 0.0, Vec3::ONE, 1.5, 1.0).0;
                l.metalness = m;
            })]
        };
        let mut bad = Vec::new();
        for cos in [0.9f32, 0.4] {
            let (a0, a1) = (albedo(&stack(0.0), cos), albedo(&stack(1.0), cos));
            for m in [0.25f32, 0.5, 0.75] {
                let expected = a0 + (a1 - a0) * m;
                let got = albedo(&stack(m), cos);
                eprintln!("metalness {m} at cos {cos}: {got:.4} (mix of the ends {expected:.4})");
                if (got - expected).abs() > 0.01 {
                    bad.push(format!("metalness {m} at cos {cos}: {got:.4} against {expected:.4}"));
                }
            }
        }
        assert!(bad.is_empty(), "{bad:?}");
    }

    /// A grey dielectric shows its albedo through its interface: what the stack returns
    /// is the interface's reflection plus albedo x what it lets in (the real-time path's
    /// albedo x (1 - specular albedo)), not the darker power series the walk makes of a
    /// body of that albedo. Tells the two apart by 0.2.
    /// Where the stack made by `stack(albedo)` does not show F + (1 - F) albedo (F: an
    /// IOR-1.5 interface's Fresnel) within `tolerance`, for grey albedos and two angles.
    fn albedo_not_shown(what: &str, stack: impl Fn(f32) -> Vec<LayerValues>, tolerance: f32) -> Vec<String> {
        let mut bad = Vec::new();
        for a in [0.2f32, 0.5, 0.8] {
            for cos in [0.9f32, 0.5] {
                let f = crate::microsurface::fresnel_dielectric(cos, 1.5);
                let expected = f + (1.0 - f) * a;
                let got = albedo(&stack(a), cos);
                eprintln!("{what} albedo {a} at cos {cos}: {got:.4} (expected {expected:.4})");
                if (got - expected).abs() > tolerance {
                    bad.push(format!("{what} albedo {a} at cos {cos}: {got:.4} against {expected:.4}"));
                }
            }
        }
        bad
    }

    #[test]
    fn a_dielectric_shows_its_albedo_through_its_interface() {
        let smooth = |a: f32, body: f32| {
            vec![layer(|l| {
                (l.alpha_t, l.alpha_b) = (0.0009, 0.0009);
                l.albedo = Vec3::splat(a);
                l.body = Vec3::splat(body);
            })]
        };
        let inverted = |a: f32| smooth(a, crate::material::body_albedo(Vec3::splat(a), 0.0, Vec3::ONE, 1.5, 1.0).0.x);
        let bad = albedo_not_shown("bare", inverted, 0.01);
        for a in [0.2f32, 0.5, 0.8] {
            eprintln!("albedo {a} at cos 0.9 with body = albedo: {:.4}", albedo(&smooth(a, a), 0.9));
        }
        assert!(bad.is_empty(), "{bad:?}");
    }

    /// Under a clear coat of the same IOR the body's interface is index-matched: what the
    /// stack shows is the coat's reflection plus what it passes times the albedo, as
    /// bare (the body's light leaves into air either way).
    #[test]
    fn a_coated_dielectric_shows_its_albedo_through_the_coat() {
        let coated = |a: f32| {
            let coat = layer(|l| {
                (l.alpha_t, l.alpha_b) = (0.0025, 0.0025);
                l.transmittance = 1.0;
            });
            let base = layer(|l| {
                (l.alpha_t, l.alpha_b) = (0.36, 0.36);
                l.albedo = Vec3::splat(a);
                l.body = crate::material::body_albedo(l.albedo, 0.0, Vec3::ONE, 1.5, 1.0).0;
            });
            vec![coat, base]
        };
        let bad = albedo_not_shown("coated", coated, 0.02);
        assert!(bad.is_empty(), "{bad:?}");
    }
}
