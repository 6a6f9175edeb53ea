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
//! Spectral tables (360..=830 nm every 5 nm, 95 samples): the CIE 1931 2° colour matching
//! functions are the CIE 015 / CVRL 1 nm table as shipped in colour-science 0.4.7
//! (`colour/colorimetry/datasets/cmfs.py`, "CIE 1931 2 Degree Standard Observer"; the same
//! numbers as pbrt-v4's `CIE_X/CIE_Y/CIE_Z`), taken every 5 nm: the 5 nm CIE table is that
//! subset. D65 is the CIE 015 / ISO 11664-2 table at 5 nm: 360..=780 nm from colour-science
//! 0.4.7 (`illuminants/sds.py`, "D65"), 785..=830 nm from the same CIE table as reproduced in
//! pbrt-v4's `CIE_Illum_D6500` and other public copies (colour-science stops at 780 nm).

use std::sync::OnceLock;

/// First tabulated wavelength (nm).
pub const LAMBDA_MIN_NM: f32 = 360.0;
/// Last tabulated wavelength (nm).
pub const LAMBDA_MAX_NM: f32 = 830.0;
/// Spacing of the tables (nm).
pub const LAMBDA_STEP_NM: f32 = 5.0;
/// Number of tabulated wavelengths: 360, 365, ..., 830.
pub const N_SAMPLES: usize = 95;

/// Wavelength (nm) of table entry `i`.
pub fn wavelength_nm(i: usize) -> f32 {
    LAMBDA_MIN_NM + LAMBDA_STEP_NM * i as f32
}

/// CIE 1931 2° colour matching function x̄(λ).
#[rustfmt::skip]
pub const CIE_X: [f32; N_SAMPLES] = [
    0.0001299, 0.0002321, 0.0004149, 0.0007416, 0.001368,  // 360 nm
    0.002236, 0.004243, 0.00765, 0.01431, 0.02319,  // 385 nm
    0.04351, 0.07763, 0.13438, 0.21477, 0.2839,  // 410 nm
    0.3285, 0.34828, 0.34806, 0.3362, 0.3187,  // 435 nm
    0.2908, 0.2511, 0.19536, 0.1421, 0.09564,  // 460 nm
    0.05795001, 0.03201, 0.0147, 0.0049, 0.0024,  // 485 nm
    0.0093, 0.0291, 0.06327, 0.1096, 0.1655,  // 510 nm
    0.2257499, 0.2904, 0.3597, 0.4334499, 0.5120501,  // 535 nm
    0.5945, 0.6784, 0.7621, 0.8425, 0.9163,  // 560 nm
    0.9786, 1.0263, 1.0567, 1.0622, 1.0456,  // 585 nm
    1.0026, 0.9384, 0.8544499, 0.7514, 0.6424,  // 610 nm
    0.5419, 0.4479, 0.3608, 0.2835, 0.2187,  // 635 nm
    0.1649, 0.1212, 0.0874, 0.0636, 0.04677,  // 660 nm
    0.0329, 0.0227, 0.01584, 0.01135916, 0.008110916,  // 685 nm
    0.005790346, 0.004109457, 0.002899327, 0.00204919, 0.001439971,  // 710 nm
    0.0009999493, 0.0006900786, 0.0004760213, 0.0003323011, 0.0002348261,  // 735 nm
    0.0001661505, 0.000117413, 8.307527e-05, 5.870652e-05, 4.150994e-05,  // 760 nm
    2.935326e-05, 2.067383e-05, 1.455977e-05, 1.025398e-05, 7.221456e-06,  // 785 nm
    5.085868e-06, 3.581652e-06, 2.522525e-06, 1.776509e-06, 1.251141e-06,  // 810 nm
];

/// CIE 1931 2° colour matching function ȳ(λ).
#[rustfmt::skip]
pub const CIE_Y: [f32; N_SAMPLES] = [
    3.917e-06, 6.965e-06, 1.239e-05, 2.202e-05, 3.9e-05,  // 360 nm
    6.4e-05, 0.00012, 0.000217, 0.000396, 0.00064,  // 385 nm
    0.00121, 0.00218, 0.004, 0.0073, 0.0116,  // 410 nm
    0.01684, 0.023, 0.0298, 0.038, 0.048,  // 435 nm
    0.06, 0.0739, 0.09098, 0.1126, 0.13902,  // 460 nm
    0.1693, 0.20802, 0.2586, 0.323, 0.4073,  // 485 nm
    0.503, 0.6082, 0.71, 0.7932, 0.862,  // 510 nm
    0.9148501, 0.954, 0.9803, 0.9949501, 1.0,  // 535 nm
    0.995, 0.9786, 0.952, 0.9154, 0.87,  // 560 nm
    0.8163, 0.757, 0.6949, 0.631, 0.5668,  // 585 nm
    0.503, 0.4412, 0.381, 0.321, 0.265,  // 610 nm
    0.217, 0.175, 0.1382, 0.107, 0.0816,  // 635 nm
    0.061, 0.04458, 0.032, 0.0232, 0.017,  // 660 nm
    0.01192, 0.00821, 0.005723, 0.004102, 0.002929,  // 685 nm
    0.002091, 0.001484, 0.001047, 0.00074, 0.00052,  // 710 nm
    0.0003611, 0.0002492, 0.0001719, 0.00012, 8.48e-05,  // 735 nm
    6e-05, 4.24e-05, 3e-05, 2.12e-05, 1.499e-05,  // 760 nm
    1.06e-05, 7.4657e-06, 5.2578e-06, 3.7029e-06, 2.6078e-06,  // 785 nm
    1.8366e-06, 1.2934e-06, 9.1093e-07, 6.4153e-07, 4.5181e-07,  // 810 nm
];

/// CIE 1931 2° colour matching function z̄(λ).
#[rustfmt::skip]
pub const CIE_Z: [f32; N_SAMPLES] = [
    0.0006061, 0.001086, 0.001946, 0.003486, 0.006450001,  // 360 nm
    0.01054999, 0.02005001, 0.03621, 0.06785001, 0.1102,  // 385 nm
    0.2074, 0.3713, 0.6456, 1.0390501, 1.3856,  // 410 nm
    1.62296, 1.74706, 1.7826, 1.77211, 1.7441,  // 435 nm
    1.6692, 1.5281, 1.28764, 1.0419, 0.8129501,  // 460 nm
    0.6162, 0.46518, 0.3533, 0.272, 0.2123,  // 485 nm
    0.1582, 0.1117, 0.07824999, 0.05725001, 0.04216,  // 510 nm
    0.02984, 0.0203, 0.0134, 0.008749999, 0.005749999,  // 535 nm
    0.0039, 0.002749999, 0.0021, 0.0018, 0.001650001,  // 560 nm
    0.0014, 0.0011, 0.001, 0.0008, 0.0006,  // 585 nm
    0.00034, 0.00024, 0.00019, 0.0001, 4.999999e-05,  // 610 nm
    3e-05, 2e-05, 1e-05, 0.0, 0.0,  // 635 nm
    0.0, 0.0, 0.0, 0.0, 0.0,  // 660 nm
    0.0, 0.0, 0.0, 0.0, 0.0,  // 685 nm
    0.0, 0.0, 0.0, 0.0, 0.0,  // 710 nm
    0.0, 0.0, 0.0, 0.0, 0.0,  // 735 nm
    0.0, 0.0, 0.0, 0.0, 0.0,  // 760 nm
    0.0, 0.0, 0.0, 0.0, 0.0,  // 785 nm
    0.0, 0.0, 0.0, 0.0, 0.0,  // 810 nm
];

/// CIE standard illuminant D65, relative spectral power distribution (100 at 560 nm).
#[rustfmt::skip]
pub const D65_SPD: [f32; N_SAMPLES] = [
    46.6383, 49.3637, 52.0891, 51.0323, 49.9755,  // 360 nm
    52.3118, 54.6482, 68.7015, 82.7549, 87.1204,  // 385 nm
    91.486, 92.4589, 93.4318, 90.057, 86.6823,  // 410 nm
    95.7736, 104.865, 110.936, 117.008, 117.41,  // 435 nm
    117.812, 116.336, 114.861, 115.392, 115.923,  // 460 nm
    112.367, 108.811, 109.082, 109.354, 108.578,  // 485 nm
    107.802, 106.296, 104.79, 106.239, 107.689,  // 510 nm
    106.047, 104.405, 104.225, 104.046, 102.023,  // 535 nm
    100.0, 98.1671, 96.3342, 96.0611, 95.788,  // 560 nm
    92.2368, 88.6856, 89.3459, 90.0062, 89.8026,  // 585 nm
    89.5991, 88.6489, 87.6987, 85.4936, 83.2886,  // 610 nm
    83.4939, 83.6992, 81.863, 80.0268, 80.1207,  // 635 nm
    80.2146, 81.2462, 82.2778, 80.281, 78.2842,  // 660 nm
    74.0027, 69.7213, 70.6652, 71.6091, 72.979,  // 685 nm
    74.349, 67.9765, 61.604, 65.7448, 69.8856,  // 710 nm
    72.4863, 75.087, 69.3398, 63.5927, 55.0054,  // 735 nm
    46.4182, 56.6118, 66.8054, 65.0941, 63.3828,  // 760 nm
    63.8434, 64.304, 61.8779, 59.4519, 55.7054,  // 785 nm
    51.959, 54.6998, 57.4406, 58.8765, 60.3125,  // 810 nm
];

/// CIE XYZ to linear Rec.709 / sRGB (IEC 61966-2-1 primaries, D65 white), the matrix
/// derived from the primaries' chromaticities and the D65 white point x = 0.3127,
/// y = 0.3290 (as in colour-science and Lindbloom's tables).
pub const XYZ_TO_LINEAR_REC709: [[f64; 3]; 3] = [
    [3.240_454_2, -1.537_138_5, -0.498_531_4],
    [-0.969_266_0, 1.876_010_8, 0.041_556_0],
    [0.055_643_4, -0.204_025_9, 1.057_225_2],
];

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
