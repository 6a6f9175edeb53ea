//! One layer's interface: a GGX microsurface (anisotropic, uniform heights) whose light
//! transport is the stochastic random walk of Heitz, Hanika, d'Eon and Dachsbacher,
//! "Multiple-Scattering Microfacet BSDFs with the Smith Model" (2016): every bounce
//! between microfacets is followed, so no energy is lost at high roughness and no
//! compensation term is needed. Directions are in the interface's local frame (z the
//! shading normal), pointing away from the surface. `eval` returns BSDF x |cos wo|,
//! estimated by the same walk with next-event estimation (unbiased).
//!
//! Fresnel is exact: dielectric (unpolarised, with total internal reflection) and
//! conductor (complex IOR).

use glam::Vec3;

use crate::rng::Rng;

/// Longest walk on a microsurface; real walks end after a few bounces.
const MAX_ORDER: usize = 64;

pub type Rgb = Vec3;

#[derive(Clone, Copy, Debug)]
pub struct Micro {
    pub ax: f32,
    pub ay: f32,
}

fn c1(h: f32) -> f32 {
    ((h + 1.0) * 0.5).clamp(0.0, 1.0)
}

fn inv_c1(u: f32) -> f32 {
    (2.0 * u - 1.0).clamp(-1.0, 1.0)
}

const ESCAPE: f32 = f32::MAX;

impl Micro {
    fn alpha_i(&self, w: Vec3) -> f32 {
        let s2 = w.x * w.x + w.y * w.y;
        if s2 < 1e-12 {
            return self.ax;
        }
        ((w.x * w.x * self.ax * self.ax + w.y * w.y * self.ay * self.ay) / s2).sqrt()
    }

    /// Smith's Lambda for GGX; for directions below the horizon Lambda(-w) = -1 - Lambda(w).
    pub fn lambda(&self, w: Vec3) -> f32 {
        if w.z > 0.9999 {
            return 0.0;
        }
        if w.z < -0.9999 {
            return -1.0;
        }
        let sin = (1.0 - w.z * w.z).max(0.0).sqrt();
        let a = w.z / (sin * self.alpha_i(w));
        0.5 * (-1.0 + a.signum() * (1.0 + 1.0 / (a * a)).sqrt())
    }

    fn projected_area(&self, w: Vec3) -> f32 {
        if w.z > 0.9999 {
            return 1.0;
        }
        if w.z < -0.9999 {
            return 0.0;
        }
        (1.0 + self.lambda(w)) * w.z
    }

    pub fn d(&self, m: Vec3) -> f32 {
        if m.z <= 0.0 {
            return 0.0;
        }
        let (x, y) = (m.x / self.ax, m.y / self.ay);
        let t = x * x + y * y + m.z * m.z;
        1.0 / (std::f32::consts::PI * self.ax * self.ay * t * t)
    }

    /// The distribution of normals visible from `wi`.
    pub fn d_wi(&self, wi: Vec3, wm: Vec3) -> f32 {
        let pa = self.projected_area(wi);
        if pa <= 0.0 {
            return 0.0;
        }
        wi.dot(wm).max(0.0) * self.d(wm) / pa
    }

    /// A visible normal from `wi` (Dupuy and Benyoub 2023, spherical caps: valid for
    /// directions below the horizon too, which walks on the microsurface meet).
    pub fn sample_d_wi(&self, wi: Vec3, u1: f32, u2: f32) -> Vec3 {
        let wi_std = Vec3::new(wi.x * self.ax, wi.y * self.ay, wi.z).normalize();
        let phi = std::f32::consts::TAU * u1;
        let z = (1.0 - u2) * (1.0 + wi_std.z) - wi_std.z;
        let sin = (1.0 - z * z).clamp(0.0, 1.0).sqrt();
        let h = Vec3::new(sin * phi.cos(), sin * phi.sin(), z) + wi_std;
        Vec3::new(h.x * self.ax, h.y * self.ay, h.z.max(0.0)).normalize_or(Vec3::Z)
    }

    fn g1(&self, w: Vec3, h0: f32) -> f32 {
        if w.z > 0.9999 {
            return 1.0;
        }
        if w.z <= 0.0 {
            return 0.0;
        }
        c1(h0).powf(self.lambda(w))
    }

    fn sample_height(&self, wr: Vec3, hr: f32, u: f32) -> f32 {
        if wr.z > 0.9999 {
            return ESCAPE;
        }
        if wr.z < -0.9999 {
            return inv_c1(u * c1(hr));
        }
        if wr.z.abs() < 1e-4 {
            return hr;
        }
        if u > 1.0 - self.g1(wr, hr) {
            return ESCAPE;
        }
        inv_c1(c1(hr) / (1.0 - u).powf(1.0 / self.lambda(wr)))
    }

    /// The single-scattering density of reflected directions (VNDF sampling): what the
    /// integrator's multiple importance sampling weighs this interface's samples by.
    pub fn reflection_pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        let h = (wi + wo).normalize_or_zero();
        let c = wi.dot(h);
        if c <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        self.d_wi(wi, h) / (4.0 * c)
    }

    /// The single-scattering density of transmitted directions, relative IOR `eta`
    /// (below over above) seen from above.
    pub fn transmission_pdf(&self, wi: Vec3, wo: Vec3, eta: f32) -> f32 {
        let (wi, wo, e) = if wi.z >= 0.0 { (wi, wo, eta) } else { (-wi, -wo, 1.0 / eta) };
        if wo.z >= 0.0 {
            return 0.0;
        }
        // Relative IOR 1 transmits straight on: a delta, no density.
        let sum = wi + wo * e;
        if (e - 1.0).abs() < 1e-4 || sum.length_squared() < 1e-8 {
            return 0.0;
        }
        let mut h = -sum.normalize();
        h *= h.z.signum();
        let (ci, co) = (wi.dot(h), wo.dot(h));
        if ci <= 0.0 || co >= 0.0 {
            return 0.0;
        }
        self.d_wi(wi, h) * e * e * (-co) / (ci + e * co).powi(2)
    }
}

fn reflect(wr: Vec3, m: Vec3) -> Vec3 {
    wr - 2.0 * wr.dot(m) * m
}

/// Refraction of `wi` (pointing away from the surface, on the side `m` faces) through
/// a microfacet of normal `m`, relative IOR `eta` (far side over near side).
fn refract(wi: Vec3, m: Vec3, eta: f32) -> Vec3 {
    let c = wi.dot(m);
    let ct2 = 1.0 - (1.0 - c * c) / (eta * eta);
    let ct = -ct2.max(0.0).sqrt();
    (m * (c / eta + ct) - wi / eta).normalize_or_zero()
}

/// Exact unpolarised Fresnel reflectance of a dielectric interface, `cos_i` on the
/// incident side, `eta` = transmitted over incident IOR; 1 under total internal reflection.
pub fn fresnel_dielectric(cos_i: f32, eta: f32) -> f32 {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    let rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    (0.5 * (rs * rs + rp * rp)).clamp(0.0, 1.0)
}

#[derive(Clone, Copy, Debug)]
struct C {
    re: f32,
    im: f32,
}

impl C {
    fn add(self, o: C) -> C {
        C { re: self.re + o.re, im: self.im + o.im }
    }
    fn sub(self, o: C) -> C {
        C { re: self.re - o.re, im: self.im - o.im }
    }
    fn mul(self, o: C) -> C {
        C { re: self.re * o.re - self.im * o.im, im: self.re * o.im + self.im * o.re }
    }
    fn scale(self, s: f32) -> C {
        C { re: self.re * s, im: self.im * s }
    }
    fn norm(self) -> f32 {
        self.re * self.re + self.im * self.im
    }
    fn div(self, o: C) -> C {
        let d = o.norm();
        C { re: (self.re * o.re + self.im * o.im) / d, im: (self.im * o.re - self.re * o.im) / d }
    }
    fn sqrt(self) -> C {
        let r = self.norm().sqrt();
        let re = ((r + self.re) * 0.5).max(0.0).sqrt();
        let im = ((r - self.re) * 0.5).max(0.0).sqrt();
        C { re, im: if self.im < 0.0 { -im } else { im } }
    }
}

/// Exact Fresnel reflectance of a conductor of complex IOR `n + i k`.
pub fn fresnel_conductor(cos_i: f32, n: f32, k: f32) -> f32 {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let eta = C { re: n, im: k };
    let sin2_i = 1.0 - cos_i * cos_i;
    let sin2_t = C { re: sin2_i, im: 0.0 }.div(eta.mul(eta));
    let cos_t = C { re: 1.0, im: 0.0 }.sub(sin2_t).sqrt();
    let ci = C { re: cos_i, im: 0.0 };
    let r_parl = eta.scale(cos_i).sub(cos_t).div(eta.scale(cos_i).add(cos_t));
    let r_perp = ci.sub(eta.mul(cos_t)).div(ci.add(eta.mul(cos_t)));
    ((r_parl.norm() + r_perp.norm()) * 0.5).clamp(0.0, 1.0)
}

/// A conductor's complex IOR from its normal-incidence reflectance `r` and edge tint `g`
/// (Gulbrandsen 2014, "Artist Friendly Metallic Fresnel"); the model gives F0 only, and
/// a white edge (g = 1) makes grazing reflectance 1 as every Fresnel curve of the model has.
pub fn conductor_ior(r: f32, g: f32) -> (f32, f32) {
    let r = r.clamp(0.0, 0.9999);
    let n_min = (1.0 - r) / (1.0 + r);
    let n_max = (1.0 + r.sqrt()) / (1.0 - r.sqrt());
    let n = g * n_min + (1.0 - g) * n_max;
    let k2 = ((n + 1.0) * (n + 1.0) * r - (n - 1.0) * (n - 1.0)) / (1.0 - r);
    (n, k2.max(0.0).sqrt())
}

/// The model's metal Fresnel (glTF's and the talk's): Schlick's curve from F0 to 1.
pub fn schlick(cos_i: f32, f0: f32) -> f32 {
    f0 + (1.0 - f0) * (1.0 - cos_i.clamp(0.0, 1.0)).powi(5)
}

/// F0 samples of the edge-tint table (`schlick_edge_tint`).
const EDGE_TINT_SAMPLES: usize = 65;

/// The edge tint whose conductor (`conductor_ior`) comes closest to `schlick` at normal
/// reflectance `r`: least squares over the cosine-weighted hemisphere, per F0 on a table.
/// A white edge (g = 1) at every F0 reflected far more than the model's metal between
/// normal and grazing incidence (hemispherical mean 0.258 against 0.179 at F0 0.138),
/// so every rough metal of the reference came out brighter and less saturated.
pub fn schlick_edge_tint(r: f32) -> f32 {
    static TABLE: std::sync::OnceLock<[f32; EDGE_TINT_SAMPLES]> = std::sync::OnceLock::new();
    let table = TABLE.get_or_init(|| {
        std::array::from_fn(|i| {
            let f0 = (i as f32 / (EDGE_TINT_SAMPLES - 1) as f32).min(0.9999);
            let error = |g: f32| {
                let (n, k) = conductor_ior(f0, g);
                (0..64)
                    .map(|j| {
                        let c = (j as f32 + 0.5) / 64.0;
                        let d = fresnel_conductor(c, n, k) - schlick(c, f0);
                        d * d * c
                    })
                    .sum::<f32>()
            };
            (0..=100).map(|j| j as f32 / 100.0).min_by(|&a, &b| error(a).total_cmp(&error(b))).unwrap_or(1.0)
        })
    });
    let x = r.clamp(0.0, 1.0) * (EDGE_TINT_SAMPLES - 1) as f32;
    let i = (x as usize).min(EDGE_TINT_SAMPLES - 2);
    let t = x - i as f32;
    table[i] * (1.0 - t) + table[i + 1] * t
}

/// What an interface reflects at a microfacet: per channel, from the cosine on the
/// incident side and the relative IOR seen from that side.
pub trait Fresnel {
    fn f(&self, cos_i: f32, eta: f32) -> Rgb;
}

/// A conductor, per channel complex IOR.
pub struct Conductor {
    pub n: [f32; 3],
    pub k: [f32; 3],
}

impl Fresnel for Conductor {
    fn f(&self, cos_i: f32, _eta: f32) -> Rgb {
        Rgb::new(
            fresnel_conductor(cos_i, self.n[0], self.k[0]),
            fresnel_conductor(cos_i, self.n[1], self.k[1]),
            fresnel_conductor(cos_i, self.n[2], self.k[2]),
        )
    }
}

/// A dielectric whose normal-incidence reflectance is tinted and scaled
/// (KHR_materials_specular: F0 = min(F0(ior) colour, 1) strength, F90 = strength): the
/// exact curve remapped from its own F0 to the tinted one. Untinted it is exact Fresnel.
pub struct Dielectric {
    pub tint: Rgb,
    pub strength: f32,
}

impl Fresnel for Dielectric {
    fn f(&self, cos_i: f32, eta: f32) -> Rgb {
        let fe = fresnel_dielectric(cos_i, eta);
        if fe >= 1.0 {
            return Rgb::ONE; // total internal reflection whatever the tint
        }
        let f0 = ((eta - 1.0) / (eta + 1.0)).powi(2);
        if self.tint == Rgb::ONE {
            return Rgb::splat(fe * self.strength);
        }
        let t = if f0 < 1.0 - 1e-6 { ((fe - f0) / (1.0 - f0)).clamp(0.0, 1.0) } else { 1.0 };
        let f0c = (self.tint * f0).min(Rgb::ONE);
        (f0c + (Rgb::ONE - f0c) * t) * self.strength
    }
}

fn mean(c: Rgb) -> f32 {
    (c.x + c.y + c.z) / 3.0
}

fn start_height() -> f32 {
    1.0 + inv_c1(0.999)
}

impl Micro {
    /// A conductor's reflection sampled by the walk: direction and weight (BSDF x cos / pdf).
    pub fn conductor_sample(&self, wi: Vec3, fr: &impl Fresnel, rng: &mut Rng) -> Option<(Vec3, Rgb)> {
        let mut wr = -wi;
        let mut hr = start_height();
        let mut w = Rgb::ONE;
        for _ in 0..MAX_ORDER {
            hr = self.sample_height(wr, hr, rng.f());
            if hr == ESCAPE {
                return wr.is_finite().then_some((wr, w));
            }
            let wm = self.sample_d_wi(-wr, rng.f(), rng.f());
            w *= fr.f((-wr).dot(wm), 1.0);
            wr = reflect(wr, wm);
            if !wr.is_finite() || !hr.is_finite() {
                return None;
            }
        }
        None
    }

    /// A conductor's BSDF x |cos wo| from `wi` to `wo`, estimated by one walk.
    pub fn conductor_eval(&self, wi: Vec3, wo: Vec3, fr: &impl Fresnel, rng: &mut Rng) -> Rgb {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Rgb::ZERO;
        }
        let mut wr = -wi;
        let mut hr = start_height();
        let mut w = Rgb::ONE;
        let mut sum = Rgb::ZERO;
        for _ in 0..MAX_ORDER {
            hr = self.sample_height(wr, hr, rng.f());
            if hr == ESCAPE {
                break;
            }
            let v = -wr;
            let wh = (v + wo).normalize_or_zero();
            let c = v.dot(wh);
            if c > 0.0 {
                let phase = 0.25 * self.d_wi(v, wh) / c;
                let i = w * fr.f(c, 1.0) * (phase * self.g1(wo, hr));
                if i.is_finite() {
                    sum += i;
                }
            }
            let wm = self.sample_d_wi(v, rng.f(), rng.f());
            w *= fr.f(v.dot(wm), 1.0);
            wr = reflect(wr, wm);
            if !wr.is_finite() || !hr.is_finite() {
                return Rgb::ZERO;
            }
        }
        sum
    }

    fn height_step(&self, wr: Vec3, hr: f32, outside: bool, u: f32) -> f32 {
        if outside {
            self.sample_height(wr, hr, u)
        } else {
            let h = self.sample_height(-wr, -hr, u);
            if h == ESCAPE {
                -ESCAPE
            } else {
                -h
            }
        }
    }

    /// One scattering on a dielectric microfacet: the next direction, whether it is on
    /// the outside (+z) side, and the weight.
    fn dielectric_scatter(&self, wr: Vec3, outside: bool, eta: f32, fr: &impl Fresnel, rng: &mut Rng) -> (Vec3, bool, Rgb) {
        let v = -wr;
        let e = if outside { eta } else { 1.0 / eta };
        let wm = if outside { self.sample_d_wi(v, rng.f(), rng.f()) } else { -self.sample_d_wi(-v, rng.f(), rng.f()) };
        let f = fr.f(v.dot(wm), e);
        let p = mean(f).clamp(0.0, 1.0);
        if rng.f() < p {
            (reflect(wr, wm), outside, f / p.max(1e-6))
        } else {
            (refract(v, wm, e), !outside, (Rgb::ONE - f) / (1.0 - p).max(1e-6))
        }
    }

    /// A dielectric interface of relative IOR `eta` (the -z side's over the +z side's)
    /// sampled by the walk: direction (z > 0 reflected, z < 0 transmitted) and weight.
    pub fn dielectric_sample(&self, wi: Vec3, eta: f32, fr: &impl Fresnel, rng: &mut Rng) -> Option<(Vec3, Rgb)> {
        let mut wr = -wi;
        let mut hr = if wi.z >= 0.0 { start_height() } else { -start_height() };
        let mut outside = wi.z >= 0.0;
        let mut w = Rgb::ONE;
        for _ in 0..MAX_ORDER {
            hr = self.height_step(wr, hr, outside, rng.f());
            if hr == ESCAPE || hr == -ESCAPE {
                return (wr.is_finite() && wr.z != 0.0).then_some((wr, w));
            }
            let (next, out, weight) = self.dielectric_scatter(wr, outside, eta, fr, rng);
            wr = next;
            outside = out;
            w *= weight;
            if !wr.is_finite() || wr == Vec3::ZERO {
                return None;
            }
        }
        None
    }

    fn dielectric_phase(&self, wi: Vec3, wo: Vec3, wi_out: bool, wo_out: bool, eta: f32, fr: &impl Fresnel) -> Rgb {
        let e = if wi_out { eta } else { 1.0 / eta };
        if wi_out == wo_out {
            let wh = (wi + wo).normalize_or_zero();
            let (a, h) = if wi_out { (wi, wh) } else { (-wi, -wh) };
            let c = a.dot(h);
            if c <= 0.0 {
                return Rgb::ZERO;
            }
            fr.f(c, e) * (0.25 * self.d_wi(a, h) / c)
        } else {
            let sum = wi + wo * e;
            if (e - 1.0).abs() < 1e-4 || sum.length_squared() < 1e-8 {
                return Rgb::ZERO;
            }
            let mut wh = -sum.normalize();
            wh *= if wi_out { wh.z.signum() } else { -wh.z.signum() };
            if wh.dot(wi) < 0.0 {
                return Rgb::ZERO;
            }
            let (a, b, h) = if wi_out { (wi, wo, wh) } else { (-wi, -wo, -wh) };
            let denom = (a.dot(h) + e * b.dot(h)).powi(2);
            if denom <= 0.0 {
                return Rgb::ZERO;
            }
            (Rgb::ONE - fr.f(a.dot(h), e)) * (e * e * self.d_wi(a, h) * (-b.dot(h)).max(0.0) / denom)
        }
    }

    /// A dielectric interface's BSDF x |cos wo| from `wi` to `wo` (either side), estimated
    /// by one walk.
    pub fn dielectric_eval(&self, wi: Vec3, wo: Vec3, eta: f32, fr: &impl Fresnel, rng: &mut Rng) -> Rgb {
        let mut wr = -wi;
        let mut hr = if wi.z >= 0.0 { start_height() } else { -start_height() };
        let mut outside = wi.z >= 0.0;
        let wo_out = wo.z > 0.0;
        let mut w = Rgb::ONE;
        let mut sum = Rgb::ZERO;
        for _ in 0..MAX_ORDER {
            hr = self.height_step(wr, hr, outside, rng.f());
            if hr == ESCAPE || hr == -ESCAPE {
                break;
            }
            let phase = self.dielectric_phase(-wr, wo, outside, wo_out, eta, fr);
            let shadow = if wo_out { self.g1(wo, hr) } else { self.g1(-wo, -hr) };
            let i = w * phase * shadow;
            if i.is_finite() {
                sum += i;
            }
            let (next, out, weight) = self.dielectric_scatter(wr, outside, eta, fr, rng);
            wr = next;
            outside = out;
            w *= weight;
            if !wr.is_finite() || wr == Vec3::ZERO {
                return Rgb::ZERO;
            }
        }
        sum
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fresnel_is_exact_at_normal_incidence_and_total_inside() {
        assert!((fresnel_dielectric(1.0, 1.5) - 0.04).abs() < 1e-6);
        assert_eq!(fresnel_dielectric(0.2, 1.0 / 1.5), 1.0);
        let (n, k) = conductor_ior(0.5, 1.0);
        assert!((fresnel_conductor(1.0, n, k) - 0.5).abs() < 1e-4, "{n} {k}");
        assert!(fresnel_conductor(0.0, n, k) > 0.999);
    }

    /// The conductor fitted to the model's F0 follows Schlick's curve: its hemispherical
    /// mean within 0.01 and no angle more than 0.06 off, where a white edge was 0.08
    /// (mean) and 0.15 (at 60 degrees) too bright at F0 0.138.
    #[test]
    fn the_fitted_conductor_follows_the_models_metal_fresnel() {
        for f0 in [0.02, 0.05, 0.138, 0.3, 0.5, 0.7, 0.9, 0.98] {
            let (n, k) = conductor_ior(f0, schlick_edge_tint(f0));
            let (mut mean, mut model, mut worst) = (0.0, 0.0, 0.0f32);
            for j in 0..256 {
                let c = (j as f32 + 0.5) / 256.0;
                let (a, b) = (fresnel_conductor(c, n, k), schlick(c, f0));
                mean += 2.0 * a * c / 256.0;
                model += 2.0 * b * c / 256.0;
                worst = worst.max((a - b).abs());
            }
            assert!((fresnel_conductor(1.0, n, k) - f0).abs() < 2e-3, "F0 {f0}: {}", fresnel_conductor(1.0, n, k));
            assert!((mean - model).abs() < 0.01 && worst < 0.06, "F0 {f0}: mean {mean} against {model}, worst {worst}");
        }
        let (n, k) = conductor_ior(0.138, 1.0);
        let white_edge = fresnel_conductor(0.5, n, k) - schlick(0.5, 0.138);
        assert!(white_edge > 0.14, "{white_edge}");
    }

    #[test]
    fn a_white_rough_conductor_reflects_everything() {
        let m = Micro { ax: 1.0, ay: 1.0 };
        let white = Dielectric { tint: Rgb::ONE, strength: 1.0 };
        struct One;
        impl Fresnel for One {
            fn f(&self, _: f32, _: f32) -> Rgb {
                Rgb::ONE
            }
        }
        let mut rng = Rng::new(1, 2, 3);
        let wi = Vec3::new(0.6, 0.0, 0.8);
        let n = 20000;
        let mut escaped = 0;
        for _ in 0..n {
            if let Some((wo, w)) = m.conductor_sample(wi, &One, &mut rng) {
                assert!(wo.z > 0.0 && (w.x - 1.0).abs() < 1e-6);
                escaped += 1;
            }
        }
        assert!(escaped as f32 / n as f32 > 0.999, "{escaped}");
        // A rough glass interface loses nothing either: every walk leaves on a side.
        let mut lost = 0;
        for _ in 0..n {
            match m.dielectric_sample(wi, 1.5, &white, &mut rng) {
                Some((_, w)) => assert!((w.x - 1.0).abs() < 1e-5),
                None => lost += 1,
            }
        }
        assert!(lost < n / 1000, "{lost}");
    }
}

#[cfg(test)]
mod eval_tests {
    use super::*;

    struct One;
    impl Fresnel for One {
        fn f(&self, _: f32, _: f32) -> Rgb {
            Rgb::ONE
        }
    }

    /// The walk's BSDF estimate integrates to what its samples carry: 1 for a white surface.
    #[test]
    fn eval_integrates_to_one_for_white() {
        let mut rng = Rng::new(5, 6, 7);
        let white = Dielectric { tint: Rgb::ONE, strength: 1.0 };
        for alpha in [0.3f32, 1.0] {
            let m = Micro { ax: alpha, ay: alpha };
            for cos in [0.9f32, 0.4] {
                let wi = Vec3::new((1.0 - cos * cos).sqrt(), 0.0, cos);
                let n = 400_000;
                let (mut c, mut d) = (0.0f64, 0.0f64);
                for _ in 0..n {
                    // Uniform over the sphere: density 1 / (4 pi).
                    let z = 1.0 - 2.0 * rng.f();
                    let phi = std::f32::consts::TAU * rng.f();
                    let s = (1.0 - z * z).max(0.0).sqrt();
                    let wo = Vec3::new(s * phi.cos(), s * phi.sin(), z);
                    let pdf = 1.0 / (4.0 * std::f32::consts::PI);
                    if z > 0.0 {
                        c += (m.conductor_eval(wi, wo, &One, &mut rng).x / pdf) as f64;
                    }
                    d += (m.dielectric_eval(wi, wo, 1.5, &white, &mut rng).x / pdf) as f64;
                }
                let (c, d) = (c / n as f64, d / n as f64);
                eprintln!("alpha {alpha} cos {cos}: conductor {c:.4} dielectric {d:.4}");
                assert!((c - 1.0).abs() < 0.01 && (d - 1.0).abs() < 0.01, "alpha {alpha} cos {cos}: {c} {d}");
            }
        }
    }
}

#[cfg(test)]
mod reciprocity_tests {
    use super::*;

    /// Transmission seen from either side: eval(t, l) = eval(l, t) |cos l| / (eta^2 |cos t|)
    /// for l outside (IOR 1) and t inside (IOR eta), which next-event estimation from the
    /// light's side relies on.
    #[test]
    fn transmission_is_reciprocal_up_to_eta_squared() {
        let white = Dielectric { tint: Rgb::ONE, strength: 1.0 };
        let m = Micro { ax: 0.3, ay: 0.3 };
        let eta = 1.5;
        let l = Vec3::new(0.5, 0.1, 0.86).normalize();
        let t = Vec3::new(-0.2, 0.05, -0.97).normalize();
        let mut rng = Rng::new(1, 1, 1);
        let n = 200_000;
        let (mut a, mut b) = (0.0f64, 0.0f64);
        for _ in 0..n {
            a += m.dielectric_eval(t, l, eta, &white, &mut rng).x as f64;
            b += m.dielectric_eval(l, t, eta, &white, &mut rng).x as f64;
        }
        let (a, b) = (a / n as f64, b / n as f64);
        let predicted = b * (l.z / (eta * eta * -t.z)) as f64;
        eprintln!("eval(t, l) {a:.5}, eval(l, t) {b:.5}, predicted {predicted:.5}");
        assert!((a - predicted).abs() < 0.03 * a, "{a} vs {predicted}");
    }
}
