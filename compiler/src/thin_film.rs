//! Thin-film interference for the layered material model: the exact spectral reference
//! and the pre-integrated 2D LUT of "Practical Multilayered Materials" (Activision, 2017,
//! section "Thin film"), the counterpart of glTF's `KHR_materials_iridescence`.
//!
//! * [`airy_reflectance`]: exact reflectance of one film (air | film | substrate) at one
//!   wavelength, s and p polarisation averaged (Airy summation of the multiple reflections,
//!   as in the KHR_materials_iridescence spec and [HAA07]). Real IORs only.
//! * [`spectral_to_linear_rec709`]: a spectrum seen under D65 through the CIE 1931 2°
//!   observer, in linear Rec.709 (sRGB primaries, D65 white), white exactly (1, 1, 1).
//! * [`reference_rgb`]: the brute-force reference (DESIGN.md "Accuracy and speed"): Airy per
//!   wavelength, 360..=830 nm, integrated to RGB, the substrate IOR per channel from F0.
//! * [`build_lut`] / [`ThinFilmLut`]: the run-time LUT over (thickness, cos θ), stored as an
//!   offset to Schlick Fresnel plus 0.5, and [`approx_rgb`], the talk's `ApplyThinFilm` on
//!   the CPU, so that the approximation can be measured against the reference.
//!
//! The spectral tables (CIE 1931 2°, D65) are `lacquer_schema::color`'s, re-exported here.

use std::sync::OnceLock;

// The spectral tables live with the model's colour (one copy for every stage).
pub use lacquer_schema::color::{
    wavelength_nm, CIE_X, CIE_Y, CIE_Z, D65_SPD, LAMBDA_MAX_NM, LAMBDA_MIN_NM, LAMBDA_STEP_NM, N_SAMPLES, XYZ_TO_LINEAR_REC709,
};

/// Thickness covered by the LUT's x axis: x = thickness / THICKNESS_MAX_NM, 0..2000 nm.
/// KHR_materials_iridescence's default range is 100..400 nm; DESIGN.md's stability images go
/// to 2000 nm, past which the interference colours wash out to grey anyway (the colour
/// fringes get narrower than the CMFs) and the LUT clamps to its last texel.
pub const THICKNESS_MAX_NM: f32 = 2000.0;

/// The talk's correlation factor k: the substrate reflectance the LUT is computed for.
/// The talk defines P(r1, r2) = sup over λ, d of |ThinFilm(λ, d, cos 1, r1, r2) - r2|, picks
/// k maximising P(r1, k) and normalises P̄ = P(r1, r2) / P(r1, k); for r1 = 0.04 (film
/// IOR 1.5) the maximum is at k ≈ 0.5 and P̄ ≈ 4 r2 (1 - r2) (see [`peak_deviation`] and its
/// test: argmax 0.497). The run-time factor 4 F0 (1 - F0) is 1 exactly at F0 = 0.5, so the
/// LUT must be computed at k = 0.5 for the two to agree, whatever the film IOR.
pub const CORRELATION_K: f32 = 0.5;

/// The talk's film: r1 = 0.04 ("dielectric with average specular reflectance"), IOR 1.5.
pub const TALK_FILM_IOR: f32 = 1.5;
/// `KHR_materials_iridescence`'s default `iridescenceIor`.
pub const KHR_DEFAULT_FILM_IOR: f32 = 1.3;

/// LUT size that keeps the bilinear error well under the approximation's own (7.8 nm and
/// 1/64 in cos θ per texel), 512 x 64 RGBA.
pub const DEFAULT_LUT_WIDTH: u32 = 512;
pub const DEFAULT_LUT_HEIGHT: u32 = 64;

// ---------------------------------------------------------------------------------------
// Fresnel helpers

/// Real IOR (against air) of normal-incidence reflectance `f0`: n = (1 + √F0) / (1 - √F0).
/// F0 is clamped to [0, 0.9999] so that metal-like F0 stay finite (F0 0.9999 gives n ≈ 2e4).
pub fn ior_from_f0(f0: f32) -> f32 {
    let s = (f0 as f64).clamp(0.0, 0.9999).sqrt();
    ((1.0 + s) / (1.0 - s)) as f32
}

/// Normal-incidence reflectance between media of IOR `n0` and `n1`.
pub fn f0_from_ior(n0: f32, n1: f32) -> f32 {
    let r = (n1 - n0) / (n1 + n0);
    r * r
}

/// Schlick's approximation F0 + (1 - F0)(1 - cos θ)^5.
pub fn schlick(f0: f32, cos_theta: f32) -> f32 {
    let m = (1.0 - cos_theta.clamp(0.0, 1.0)).powi(5);
    f0 + (1.0 - f0) * m
}

/// Minimal complex numbers for the Airy sum (cos θ in the film or substrate is imaginary
/// beyond a critical angle, and the phase then decays instead of turning).
#[derive(Clone, Copy, Debug)]
struct C {
    re: f64,
    im: f64,
}

impl C {
    const fn real(re: f64) -> C {
        C { re, im: 0.0 }
    }
    /// √x of a real x, on the branch with Im ≥ 0: an evanescent wave decays into the medium.
    fn sqrt_real(x: f64) -> C {
        if x >= 0.0 {
            C::real(x.sqrt())
        } else {
            C { re: 0.0, im: (-x).sqrt() }
        }
    }
    fn add(self, o: C) -> C {
        C { re: self.re + o.re, im: self.im + o.im }
    }
    fn sub(self, o: C) -> C {
        C { re: self.re - o.re, im: self.im - o.im }
    }
    fn mul(self, o: C) -> C {
        C { re: self.re * o.re - self.im * o.im, im: self.re * o.im + self.im * o.re }
    }
    fn scale(self, s: f64) -> C {
        C { re: self.re * s, im: self.im * s }
    }
    fn norm2(self) -> f64 {
        self.re * self.re + self.im * self.im
    }
    fn div(self, o: C) -> C {
        let d = o.norm2();
        C { re: (self.re * o.re + self.im * o.im) / d, im: (self.im * o.re - self.re * o.im) / d }
    }
    /// e^{i z}.
    fn exp_i(z: C) -> C {
        let m = (-z.im).exp();
        C { re: m * z.re.cos(), im: m * z.re.sin() }
    }
}

/// Fresnel amplitude coefficients (r_s, r_p) from medium i (IOR ni, cos ci) into medium j.
/// The convention matches the Airy sum below; equal IORs give exactly 0 (no interface).
fn fresnel_amplitudes(ni: f64, ci: C, nj: f64, cj: C) -> (C, C) {
    if ni == nj {
        return (C::real(0.0), C::real(0.0));
    }
    let (a, b) = (ci.scale(ni), cj.scale(nj));
    let rs = a.sub(b).div(a.add(b));
    let (a, b) = (ci.scale(nj), cj.scale(ni));
    let rp = a.sub(b).div(a.add(b));
    (rs, rp)
}

/// Airy reflectance of amplitude coefficients r01, r12 and round-trip phase factor e^{iδ}:
/// |(r01 + r12 e^{iδ}) / (1 + r01 r12 e^{iδ})|². For real coefficients this is the talk's
/// (r01² + r12² + 2 r01 r12 cos δ) / (1 + r01² r12² + 2 r01 r12 cos δ).
fn airy_sum(r01: C, r12: C, phase: C) -> f64 {
    let t = r12.mul(phase);
    let num = r01.add(t);
    let den = C::real(1.0).add(r01.mul(t));
    let d2 = den.norm2();
    if d2 < 1e-300 {
        // Only where |r01| = |r12 e^{iδ}| = 1: both interfaces totally reflect.
        return 1.0;
    }
    num.norm2() / d2
}

fn airy_f64(lambda_nm: f64, d_nm: f64, cos0: f64, n0: f64, n1: f64, n2: f64) -> f64 {
    if n0 == n1 && n1 == n2 {
        return 0.0; // one homogeneous medium: nothing to reflect from
    }
    let cos0 = cos0.clamp(0.0, 1.0);
    if cos0 == 0.0 {
        return 1.0; // grazing limit of any real interface
    }
    let d = d_nm.max(0.0);
    // Snell: n0 sin θ0 = n1 sin θ1 = n2 sin θ2, so cos θj = √(1 - (n0 sin θ0 / nj)²),
    // imaginary past a critical angle (total internal reflection; the film then carries an
    // evanescent wave and the thin film becomes frustrated TIR).
    let s2 = n0 * n0 * (1.0 - cos0 * cos0);
    let c0 = C::real(cos0);
    let c1 = C::sqrt_real(1.0 - s2 / (n1 * n1));
    let c2 = C::sqrt_real(1.0 - s2 / (n2 * n2));
    let (rs01, rp01) = fresnel_amplitudes(n0, c0, n1, c1);
    let (rs12, rp12) = fresnel_amplitudes(n1, c1, n2, c2);
    // Round-trip phase δ = 4π n1 d cos θ1 / λ (optical path difference 2 n1 d cos θ1);
    // complex (a decay e^{-Im δ}) when the film is evanescent. d = 0 gives e^{iδ} = 1 and
    // the sum collapses to the bare n0 -> n2 interface (Fresnel's composition identity).
    let delta = c1.scale(4.0 * std::f64::consts::PI * n1 * d / lambda_nm);
    let phase = C::exp_i(delta);
    let r = 0.5 * (airy_sum(rs01, rs12, phase) + airy_sum(rp01, rp12, phase));
    if r.is_nan() {
        1.0
    } else {
        r.clamp(0.0, 1.0)
    }
}

/// Exact reflectance of a single thin film at one wavelength: outside medium (IOR
/// `n_outside`, usually 1.0) | film (IOR `n_film`, thickness `thickness_nm`) | substrate (IOR
/// `n_substrate`), unpolarised light (s and p averaged) arriving with `cos_theta_outside`.
/// Real IORs only (a metal substrate is modelled by the real IOR with the same F0).
/// Handles total internal reflection in the film (frustrated TIR) and at the substrate,
/// thickness 0 (= the bare outside/substrate interface) and grazing incidence (1).
/// Always in [0, 1].
pub fn airy_reflectance(
    lambda_nm: f32,
    thickness_nm: f32,
    cos_theta_outside: f32,
    n_outside: f32,
    n_film: f32,
    n_substrate: f32,
) -> f32 {
    airy_f64(
        lambda_nm as f64,
        thickness_nm as f64,
        cos_theta_outside as f64,
        n_outside as f64,
        n_film as f64,
        n_substrate as f64,
    ) as f32
}

/// The talk's P(r1, r2) at normal incidence: the largest deviation of the film's reflectance
/// from the bare substrate's r2 over all d / λ. At cos θ = 1 the Airy reflectance is monotonic
/// in cos δ, with R = r2 at δ = 0, so the supremum is |R(δ = π) - r2|.
pub fn peak_deviation(film_ior: f32, substrate_f0: f32) -> f32 {
    let (n1, n2) = (film_ior as f64, ior_from_f0(substrate_f0) as f64);
    let r01 = (1.0 - n1) / (1.0 + n1);
    let r12 = (n1 - n2) / (n1 + n2);
    let r_pi = ((r01 - r12) / (1.0 - r01 * r12)).powi(2);
    let r2 = ((n2 - 1.0) / (n2 + 1.0)).powi(2);
    (r_pi - r2).abs() as f32
}

// ---------------------------------------------------------------------------------------
// Spectral integration

/// Per table entry, the linear Rec.709 response CMF(λ)·D65(λ) through [`XYZ_TO_LINEAR_REC709`],
/// and per table entry the XYZ response: computed once.
struct Responses {
    rgb: [[f64; N_SAMPLES]; 3],
    xyz: [[f64; N_SAMPLES]; 3],
}

fn responses() -> &'static Responses {
    static R: OnceLock<Responses> = OnceLock::new();
    R.get_or_init(|| {
        let mut r = Responses { rgb: [[0.0; N_SAMPLES]; 3], xyz: [[0.0; N_SAMPLES]; 3] };
        for i in 0..N_SAMPLES {
            let s = D65_SPD[i] as f64;
            let xyz = [CIE_X[i] as f64 * s, CIE_Y[i] as f64 * s, CIE_Z[i] as f64 * s];
            for c in 0..3 {
                r.xyz[c][i] = xyz[c];
                r.rgb[c][i] = (0..3).map(|j| XYZ_TO_LINEAR_REC709[c][j] * xyz[j]).sum();
            }
        }
        r
    })
}

/// Riemann sum of f(λ)·w(λ) / Σ w(λ) over 360..=830 nm, `substeps` samples per 5 nm table
/// interval (the response linearly interpolated between table entries; 1 = the tables' own
/// nodes, the CIE 015 summation). Dividing by Σ w makes f ≡ 1 give exactly 1.
fn integrate(w: &[[f64; N_SAMPLES]; 3], f: impl Fn(f32) -> f32, substeps: u32) -> [f64; 3] {
    let s = substeps.max(1) as usize;
    let n = (N_SAMPLES - 1) * s + 1;
    let (mut acc, mut norm) = ([0.0f64; 3], [0.0f64; 3]);
    for k in 0..n {
        let (i, j) = (k / s, k % s);
        let t = j as f64 / s as f64;
        let lambda = LAMBDA_MIN_NM as f64 + LAMBDA_STEP_NM as f64 * (i as f64 + t);
        let v = f(lambda as f32) as f64;
        for c in 0..3 {
            let wc = if j == 0 { w[c][i] } else { w[c][i] * (1.0 - t) + w[c][i + 1] * t };
            acc[c] += v * wc;
            norm[c] += wc;
        }
    }
    [acc[0] / norm[0], acc[1] / norm[1], acc[2] / norm[2]]
}

/// Integrate a spectrum (f: wavelength in nm -> value, e.g. a reflectance) under D65 with the
/// CIE 1931 2° CMFs to linear Rec.709, normalised per channel so that f ≡ 1 gives (1, 1, 1)
/// exactly. The normalisation is a diagonal white balance of at most 2e-4 (the tabulated
/// D65's white, XYZ (0.95047, 1, 1.08897), against the matrix's x,y = 0.3127, 0.3290).
/// Sums over the 5 nm table nodes. RGB of saturated spectra can leave [0, 1] (the CMFs'
/// negative lobes in Rec.709); nothing is clamped.
pub fn spectral_to_linear_rec709(f: impl Fn(f32) -> f32) -> [f32; 3] {
    spectral_to_linear_rec709_substeps(f, 1)
}

/// [`spectral_to_linear_rec709`] with `substeps` samples per 5 nm interval, for spectra
/// that oscillate faster than the tables (thick films: see [`substeps_for_thickness`]).
pub fn spectral_to_linear_rec709_substeps(f: impl Fn(f32) -> f32, substeps: u32) -> [f32; 3] {
    let v = integrate(&responses().rgb, f, substeps);
    [v[0] as f32, v[1] as f32, v[2] as f32]
}

/// CIE XYZ of a spectrum under D65, normalised so that f ≡ 1 gives Y = 1: the D65 white,
/// about (0.9505, 1, 1.0890). Sums over the 5 nm table nodes.
pub fn spectral_to_xyz(f: impl Fn(f32) -> f32) -> [f32; 3] {
    let r = responses();
    let y_norm: f64 = r.xyz[1].iter().sum();
    let mut out = [0.0f32; 3];
    for (o, response) in out.iter_mut().zip(&r.xyz) {
        let s: f64 = (0..N_SAMPLES).map(|i| f(wavelength_nm(i)) as f64 * response[i]).sum();
        *o = (s / y_norm) as f32;
    }
    out
}

/// Samples per 5 nm interval so that the film's fringes in λ (period λ² / (2 n d cos θ1),
/// smallest at 360 nm and cos θ1 = 1) get at least 8 samples each: 1 up to about 600 nm of
/// IOR 1.3, 2 at 2000 nm, 16 at 20000 nm. Capped at 256 (beyond ~300 µm the sum aliases,
/// which is then an incoherent-looking grey anyway).
pub fn substeps_for_thickness(thickness_nm: f32, film_ior: f32) -> u32 {
    let l = LAMBDA_MIN_NM as f64;
    let need = 8.0 * LAMBDA_STEP_NM as f64 * 2.0 * film_ior.abs() as f64 * thickness_nm.max(0.0) as f64 / (l * l);
    (need.ceil() as u32).clamp(1, 256)
}

// ---------------------------------------------------------------------------------------
// Reference and LUT

/// The brute-force reference: exact spectral thin film in linear Rec.709. Air outside, a film
/// of IOR `film_ior` and `thickness_nm`, a substrate whose IOR per channel is derived from
/// `substrate_f0` (n = (1 + √F0) / (1 - √F0)); channel c of the result is channel c of the
/// spectral integral over the substrate of channel c. Intensity 1 (film everywhere).
pub fn reference_rgb(thickness_nm: f32, cos_theta: f32, film_ior: f32, substrate_f0: [f32; 3]) -> [f32; 3] {
    let steps = substeps_for_thickness(thickness_nm, film_ior);
    let mut out = [0.0f32; 3];
    let mut done: [Option<[f32; 3]>; 3] = [None; 3];
    for c in 0..3 {
        // Channels with the same F0 share one spectral integral.
        let shared = (0..c).find(|&p| substrate_f0[p] == substrate_f0[c]).and_then(|p| done[p]);
        let rgb = shared.unwrap_or_else(|| {
            let n2 = ior_from_f0(substrate_f0[c]);
            spectral_to_linear_rec709_substeps(|l| airy_reflectance(l, thickness_nm, cos_theta, 1.0, film_ior, n2), steps)
        });
        done[c] = Some(rgb);
        out[c] = rgb[c];
    }
    out
}

/// The talk's thin-film LUT: RGBA texels, row-major, `rgba[y * width + x]`. Texel (x, y) holds
/// the value at its centre, thickness = (x + 0.5) / width · `thickness_max_nm` and
/// cos θ = (y + 0.5) / height, so a GPU bilinear sample at u = thickness / max, v = cos θ
/// (clamp to edge) reproduces [`ThinFilmLut::sample`]. RGB = offset + 0.5, alpha 1.
#[derive(Clone, Debug, PartialEq)]
pub struct ThinFilmLut {
    pub thickness_min_nm: f32,
    pub thickness_max_nm: f32,
    /// Texels along thickness (x).
    pub width: u32,
    /// Texels along cos θ (y).
    pub height: u32,
    pub rgba: Vec<[f32; 4]>,
}

impl ThinFilmLut {
    /// Bilinear lookup with clamp-to-edge, as a GPU linear sampler does: the stored RGB
    /// (offset + 0.5) at `thickness_nm`, `cos_theta`.
    pub fn sample(&self, thickness_nm: f32, cos_theta: f32) -> [f32; 3] {
        let span = self.thickness_max_nm - self.thickness_min_nm;
        let u = ((thickness_nm - self.thickness_min_nm) / span).clamp(0.0, 1.0);
        let v = cos_theta.clamp(0.0, 1.0);
        let axis = |t: f32, n: u32| {
            let x = (t * n as f32 - 0.5).clamp(0.0, (n - 1) as f32);
            let i0 = x.floor() as u32;
            (i0, (i0 + 1).min(n - 1), x - i0 as f32)
        };
        let (x0, x1, tx) = axis(u, self.width);
        let (y0, y1, ty) = axis(v, self.height);
        let at = |x: u32, y: u32| self.rgba[(y * self.width + x) as usize];
        let mut out = [0.0f32; 3];
        for (c, o) in out.iter_mut().enumerate() {
            let a = at(x0, y0)[c] * (1.0 - tx) + at(x1, y0)[c] * tx;
            let b = at(x0, y1)[c] * (1.0 - tx) + at(x1, y1)[c] * tx;
            *o = a * (1.0 - ty) + b * ty;
        }
        out
    }
}

/// Build the LUT for a film of IOR `film_ior` (the talk's r1: 1.5 there, 1.3 for KHR's
/// default) over thickness 0..[`THICKNESS_MAX_NM`] (x) and cos θ 0..1 (y). Each texel is
/// ThinFilm_rgb(d, cos θ, film, k) - Schlick(k, cos θ) + 0.5, clamped to [0, 1], with the
/// substrate at reflectance k = [`CORRELATION_K`] (IOR (1 + √k) / (1 - √k) ≈ 5.83): the talk
/// stores the film's colour as an offset to the substrate's Fresnel, which at run time is
/// scaled by P̄ = 4 F0 (1 - F0) and added to the material's own Fresnel. Schlick rather than
/// exact Fresnel because the run time adds the offset to Schlick. The +0.5 bias lets an
/// unorm texture hold the signed offset (for film 1.3 or 1.5 against k = 0.5 the offset
/// stays within about [-0.4, 0.1], so the clamp does not bite).
pub fn build_lut(width: u32, height: u32, film_ior: f32) -> ThinFilmLut {
    assert!(width > 0 && height > 0, "thin-film LUT must have at least one texel");
    let n_sub = ior_from_f0(CORRELATION_K);
    let mut rgba = Vec::with_capacity((width * height) as usize);
    for y in 0..height {
        let cos = (y as f32 + 0.5) / height as f32;
        let s = schlick(CORRELATION_K, cos);
        for x in 0..width {
            let d = (x as f32 + 0.5) / width as f32 * THICKNESS_MAX_NM;
            let steps = substeps_for_thickness(d, film_ior);
            let tf = spectral_to_linear_rec709_substeps(|l| airy_reflectance(l, d, cos, 1.0, film_ior, n_sub), steps);
            let o = |c: usize| (tf[c] - s + 0.5).clamp(0.0, 1.0);
            rgba.push([o(0), o(1), o(2), 1.0]);
        }
    }
    ThinFilmLut { thickness_min_nm: 0.0, thickness_max_nm: THICKNESS_MAX_NM, width, height, rgba }
}

/// The talk's `ApplyThinFilm` on the CPU:
/// saturate((lut(d, cos θ).rgb - 0.5) · intensity · 4 F0 (1 - F0) + fresnel), per channel,
/// where `fresnel` is the material's own (Schlick) Fresnel and `f0` its specular colour.
pub fn approx_rgb(
    lut: &ThinFilmLut,
    thickness_nm: f32,
    cos_theta: f32,
    intensity: f32,
    f0: [f32; 3],
    fresnel: [f32; 3],
) -> [f32; 3] {
    let s = lut.sample(thickness_nm, cos_theta);
    let mut out = [0.0f32; 3];
    for c in 0..3 {
        let p = intensity * 4.0 * f0[c] * (1.0 - f0[c]);
        out[c] = ((s[c] - 0.5) * p + fresnel[c]).clamp(0.0, 1.0);
    }
    out
}
