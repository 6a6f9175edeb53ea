//! Colour: the CIE 1931 observer, D65 and the matrices between the colour spaces assets
//! are tagged with, and the rendering space, linear Rec.709 (sRGB primaries, D65 white).
//!
//! Spectral tables (360..=830 nm every 5 nm, 95 samples): the CIE 1931 2° colour matching
//! functions are the CIE 015 / CVRL 1 nm table as shipped in colour-science 0.4.7
//! (`colour/colorimetry/datasets/cmfs.py`, "CIE 1931 2 Degree Standard Observer"; the same
//! numbers as pbrt-v4's `CIE_X/CIE_Y/CIE_Z`), taken every 5 nm: the 5 nm CIE table is that
//! subset. D65 is the CIE 015 / ISO 11664-2 table at 5 nm: 360..=780 nm from colour-science
//! 0.4.7 (`illuminants/sds.py`, "D65"), 785..=830 nm from the same CIE table as reproduced in
//! pbrt-v4's `CIE_Illum_D6500` and other public copies (colour-science stops at 780 nm).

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

/// The sRGB transfer function decoded (IEC 61966-2-1): an encoded value in [0, 1] to linear.
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The sRGB inverse EOTF of a linear value, clamped to [0, 1] (NaN to 0), as an 8-bit code.
pub fn srgb_encode(v: f32) -> u8 {
    let v = if v.is_finite() { v.clamp(0.0, 1.0) } else { 0.0 };
    let s = if v <= 0.003_130_8 { 12.92 * v } else { 1.055 * v.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0 + 0.5) as u8
}

/// Rec.709 luminance weights (the Y row of the RGB to XYZ matrix).
pub const REC709_LUMINANCE: [f32; 3] = [0.2126, 0.7152, 0.0722];

/// Linear Rec.709 of a black body at `kelvin` (clamped to UsdLux's range, 1000..10000 K):
/// Planck's law through the CIE 1931 observer, balanced so that 6500 K is white (1, 1, 1),
/// as UsdLux's `colorTemperature` asks ("normalized such that the fallback value of 6500
/// will always result in white"), and scaled to luminance 1, so that the temperature
/// changes the colour and not the brightness.
pub fn blackbody_rec709(kelvin: f32) -> [f32; 3] {
    fn planck_rgb(t: f64) -> [f64; 3] {
        // Spectral radiance up to a constant: 1 / (λ^5 (exp(c2 / λT) - 1)), λ in metres.
        const C2: f64 = 1.438_776_877e-2;
        let mut xyz = [0.0f64; 3];
        for i in 0..N_SAMPLES {
            let l = wavelength_nm(i) as f64 * 1e-9;
            let m = 1.0 / (l.powi(5) * ((C2 / (l * t)).exp() - 1.0));
            xyz[0] += m * CIE_X[i] as f64;
            xyz[1] += m * CIE_Y[i] as f64;
            xyz[2] += m * CIE_Z[i] as f64;
        }
        XYZ_TO_LINEAR_REC709.map(|row| row[0] * xyz[0] + row[1] * xyz[1] + row[2] * xyz[2])
    }
    let t = if kelvin.is_finite() { kelvin.clamp(1000.0, 10000.0) } else { 6500.0 };
    let (c, white) = (planck_rgb(t as f64), planck_rgb(6500.0));
    let balanced: [f64; 3] = std::array::from_fn(|i| (c[i] / white[i]).max(0.0));
    let y: f64 = (0..3).map(|i| REC709_LUMINANCE[i] as f64 * balanced[i]).sum();
    balanced.map(|v| (v / y) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blackbody_is_white_at_6500_warm_below_cool_above_and_of_unit_luminance() {
        let w = blackbody_rec709(6500.0);
        assert!(w.iter().all(|c| (c - 1.0).abs() < 1e-5), "{w:?}");
        let warm = blackbody_rec709(3000.0);
        assert!(warm[0] > warm[1] && warm[1] > warm[2], "{warm:?}");
        let cool = blackbody_rec709(10000.0);
        assert!(cool[2] > cool[1] && cool[1] > cool[0], "{cool:?}");
        for c in [warm, cool, blackbody_rec709(1000.0), blackbody_rec709(f32::NAN)] {
            let y: f32 = (0..3).map(|i| REC709_LUMINANCE[i] * c[i]).sum();
            assert!((y - 1.0).abs() < 1e-4, "{c:?}");
        }
    }
}

// ---------------------------------------------------------------------------------------
// Colour spaces: every texture and colour ends up in linear Rec.709, the rendering space.

use crate::ColorSpace;

/// xy chromaticities of a space's red, green and blue primaries and its white.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Chromaticities {
    pub red: [f64; 2],
    pub green: [f64; 2],
    pub blue: [f64; 2],
    pub white: [f64; 2],
}

/// D65 (CIE 015, 4 digits as ITU-R BT.709 gives it).
pub const D65: [f64; 2] = [0.3127, 0.3290];
/// The ACES white (SMPTE ST 2065-1), near D60.
pub const ACES_WHITE: [f64; 2] = [0.32168, 0.33767];
/// ITU-R BT.709 / sRGB: the rendering and output space.
pub const REC709: Chromaticities = Chromaticities { red: [0.64, 0.33], green: [0.30, 0.60], blue: [0.15, 0.06], white: D65 };
/// ACES AP1 (ACEScg; S-2014-004).
pub const AP1: Chromaticities =
    Chromaticities { red: [0.713, 0.293], green: [0.165, 0.830], blue: [0.128, 0.044], white: ACES_WHITE };
/// ACES AP0 (ACES2065-1; SMPTE ST 2065-1).
pub const AP0: Chromaticities =
    Chromaticities { red: [0.7347, 0.2653], green: [0.0, 1.0], blue: [0.0001, -0.0770], white: ACES_WHITE };
/// Display P3 (SMPTE EG 432-1, D65).
pub const DISPLAY_P3: Chromaticities =
    Chromaticities { red: [0.680, 0.320], green: [0.265, 0.690], blue: [0.150, 0.060], white: D65 };
/// Adobe RGB (1998).
pub const ADOBE_RGB: Chromaticities =
    Chromaticities { red: [0.64, 0.33], green: [0.21, 0.71], blue: [0.15, 0.06], white: D65 };
/// ITU-R BT.2020.
pub const REC2020: Chromaticities =
    Chromaticities { red: [0.708, 0.292], green: [0.170, 0.797], blue: [0.131, 0.046], white: D65 };

type M3 = [[f64; 3]; 3];

fn mul(a: &M3, b: &M3) -> M3 {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

fn apply(m: &M3, v: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2])
}

fn inverse(m: &M3) -> M3 {
    let c = |i: usize, j: usize| {
        let (a, b) = ((i + 1) % 3, (i + 2) % 3);
        let (p, q) = ((j + 1) % 3, (j + 2) % 3);
        m[a][p] * m[b][q] - m[a][q] * m[b][p]
    };
    let det: f64 = (0..3).map(|j| m[0][j] * c(0, j)).sum();
    std::array::from_fn(|i| std::array::from_fn(|j| c(j, i) / det))
}

fn xyz_of(xy: [f64; 2]) -> [f64; 3] {
    [xy[0] / xy[1], 1.0, (1.0 - xy[0] - xy[1]) / xy[1]]
}

/// RGB to XYZ of a space (SMPTE RP 177: the primaries scaled so that RGB 1 is the white).
pub fn rgb_to_xyz(c: &Chromaticities) -> M3 {
    let p = [xyz_of(c.red), xyz_of(c.green), xyz_of(c.blue)];
    let cols: M3 = std::array::from_fn(|i| [p[0][i], p[1][i], p[2][i]]);
    let s = apply(&inverse(&cols), xyz_of(c.white));
    std::array::from_fn(|i| std::array::from_fn(|j| cols[i][j] * s[j]))
}

/// The Bradford chromatic adaptation from white `from` to white `to` (XYZ to XYZ).
pub fn bradford(from: [f64; 2], to: [f64; 2]) -> M3 {
    const B: M3 = [[0.8951, 0.2664, -0.1614], [-0.7502, 1.7135, 0.0367], [0.0389, -0.0685, 1.0296]];
    let (s, d) = (apply(&B, xyz_of(from)), apply(&B, xyz_of(to)));
    let scale: M3 = std::array::from_fn(|i| std::array::from_fn(|j| if i == j { d[i] / s[i] } else { 0.0 }));
    mul(&inverse(&B), &mul(&scale, &B))
}

/// Linear RGB of `from` to linear RGB of `to`, whites adapted with Bradford: how the
/// MaterialX colour-management library (`libraries/cmlib`) and OCIO's ACES configs derive
/// their matrices (the tests hold these to cmlib's published ACEScg and Display P3 ones).
pub fn rgb_to_rgb(from: &Chromaticities, to: &Chromaticities) -> M3 {
    let adapt = if from.white == to.white {
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    } else {
        bradford(from.white, to.white)
    };
    mul(&inverse(&rgb_to_xyz(to)), &mul(&adapt, &rgb_to_xyz(from)))
}

/// A colour space's decoding: its transfer function and its primaries.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Transfer {
    Linear,
    Srgb,
    Gamma(f32),
}

impl ColorSpace {
    /// Every colour space, for the tests and the docs.
    pub const ALL: [ColorSpace; 12] = [
        ColorSpace::Srgb,
        ColorSpace::Linear,
        ColorSpace::AcesCg,
        ColorSpace::Aces2065,
        ColorSpace::G22Rec709,
        ColorSpace::G18Rec709,
        ColorSpace::G22Ap1,
        ColorSpace::SrgbDisplayP3,
        ColorSpace::LinDisplayP3,
        ColorSpace::AdobeRgb,
        ColorSpace::LinAdobeRgb,
        ColorSpace::LinRec2020,
    ];

    /// A colour space by the names assets use: MaterialX's standard names (`colorspace`
    /// attributes), their OCIO cg-config display names, and USD's `sourceColorSpace`
    /// tokens (`raw`, `sRGB`); case-insensitive. None: not a name Lacquer knows.
    pub fn from_name(name: &str) -> Option<ColorSpace> {
        let n = name.trim().to_ascii_lowercase();
        Some(match n.as_str() {
            "srgb" | "srgb_texture" | "srgb_rec709" | "srgb - texture" | "srgb_tx" => ColorSpace::Srgb,
            "raw"
            | "lin_rec709"
            | "lin_srgb"
            | "linear"
            | "linear rec.709 (srgb)"
            | "utility - linear - srgb"
            | "scene-linear rec.709-srgb" => ColorSpace::Linear,
            "acescg" | "lin_ap1" | "aces - acescg" => ColorSpace::AcesCg,
            "lin_ap0" | "aces2065-1" | "aces - aces2065-1" => ColorSpace::Aces2065,
            "g22_rec709" | "gamma 2.2 rec.709 - texture" => ColorSpace::G22Rec709,
            "g18_rec709" | "gamma 1.8 rec.709 - texture" => ColorSpace::G18Rec709,
            "g22_ap1" | "gamma 2.2 ap1 - texture" => ColorSpace::G22Ap1,
            "srgb_displayp3" | "srgb encoded p3-d65 - texture" => ColorSpace::SrgbDisplayP3,
            "lin_displayp3" | "linear p3-d65" => ColorSpace::LinDisplayP3,
            "adobergb" | "g22_adobergb" | "gamma 2.2 adobergb - texture" => ColorSpace::AdobeRgb,
            "lin_adobergb" | "linear adobergb" => ColorSpace::LinAdobeRgb,
            "lin_rec2020" | "linear rec.2020" => ColorSpace::LinRec2020,
            _ => return None,
        })
    }

    /// The transfer function and the primaries.
    pub fn encoding(self) -> (Transfer, &'static Chromaticities) {
        match self {
            ColorSpace::Srgb => (Transfer::Srgb, &REC709),
            ColorSpace::Linear => (Transfer::Linear, &REC709),
            ColorSpace::AcesCg => (Transfer::Linear, &AP1),
            ColorSpace::Aces2065 => (Transfer::Linear, &AP0),
            ColorSpace::G22Rec709 => (Transfer::Gamma(2.2), &REC709),
            ColorSpace::G18Rec709 => (Transfer::Gamma(1.8), &REC709),
            ColorSpace::G22Ap1 => (Transfer::Gamma(2.2), &AP1),
            ColorSpace::SrgbDisplayP3 => (Transfer::Srgb, &DISPLAY_P3),
            ColorSpace::LinDisplayP3 => (Transfer::Linear, &DISPLAY_P3),
            ColorSpace::AdobeRgb => (Transfer::Gamma(563.0 / 256.0), &ADOBE_RGB),
            ColorSpace::LinAdobeRgb => (Transfer::Linear, &ADOBE_RGB),
            ColorSpace::LinRec2020 => (Transfer::Linear, &REC2020),
        }
    }

    /// The converter of stored values in this space to linear Rec.709 (the matrix is
    /// computed once per call: make one per texture, not per texel).
    pub fn to_rendering_space(self) -> impl Fn([f32; 3]) -> [f32; 3] {
        let (transfer, primaries) = self.encoding();
        let m = (primaries != &REC709).then(|| rgb_to_rgb(primaries, &REC709));
        move |c| {
            let lin = c.map(|v| match transfer {
                Transfer::Linear => v,
                Transfer::Srgb => srgb_to_linear(v),
                Transfer::Gamma(g) => v.max(0.0).powf(g),
            });
            match &m {
                None => lin,
                Some(m) => apply(m, lin.map(f64::from)).map(|v| v as f32),
            }
        }
    }
}

#[cfg(test)]
mod space_tests {
    use super::*;

    fn near(a: &M3, b: &M3, tol: f64, what: &str) {
        for i in 0..3 {
            for j in 0..3 {
                assert!((a[i][j] - b[i][j]).abs() < tol, "{what}: [{i}][{j}] {} vs {}\n{a:?}", a[i][j], b[i][j]);
            }
        }
    }

    #[test]
    fn derived_matrices_match_materialx_cmlib() {
        // MaterialX libraries/cmlib/cmlib_ng.mtlx, NG_acescg_to_lin_rec709 and
        // NG_lin_displayp3_to_lin_rec709 (their row-vector matrices, transposed here).
        let acescg = [
            [1.705050992658, -0.621792120657, -0.083258872001],
            [-0.130256417507, 1.140804736575, -0.010548319068],
            [-0.024003356805, -0.128968976065, 1.15297233287],
        ];
        near(&rgb_to_rgb(&AP1, &REC709), &acescg, 2e-4, "ACEScg");
        let p3 = [[1.22493029, -0.22492968, 0.0], [-0.04205868, 1.04205894, 0.0], [-0.01964128, -0.07864794, 1.09828925]];
        near(&rgb_to_rgb(&DISPLAY_P3, &REC709), &p3, 2e-4, "Display P3");
        // And the CIE XYZ to Rec.709 matrix the spectral code uses (Lindbloom's, whose D65 is
        // the 5-digit XYZ (0.95047, 1, 1.08883) rather than xy (0.3127, 0.3290): 5e-4 apart).
        near(&inverse(&rgb_to_xyz(&REC709)), &XYZ_TO_LINEAR_REC709, 1e-3, "XYZ to Rec.709");
    }

    #[test]
    fn every_space_keeps_white_white_and_black_black_and_knows_its_names() {
        for cs in ColorSpace::ALL {
            let f = cs.to_rendering_space();
            let w = f([1.0; 3]);
            assert!(w.iter().all(|c| (c - 1.0).abs() < 1e-4), "{cs:?}: white -> {w:?}");
            assert_eq!(f([0.0; 3]), [0.0; 3], "{cs:?}");
            let name = serde_json::to_value(cs).unwrap();
            assert_eq!(ColorSpace::from_name(name.as_str().unwrap()), Some(cs), "{cs:?} by its own name {name}");
        }
        assert_eq!(ColorSpace::from_name("lin_ap1"), Some(ColorSpace::AcesCg));
        assert_eq!(ColorSpace::from_name("ACEScg"), Some(ColorSpace::AcesCg));
        assert_eq!(ColorSpace::from_name("srgb_texture"), Some(ColorSpace::Srgb));
        assert_eq!(ColorSpace::from_name("raw"), Some(ColorSpace::Linear));
        assert_eq!(ColorSpace::from_name("no_such_space"), None);
        // ACEScg's pure green is outside Rec.709: a negative red.
        let g = ColorSpace::AcesCg.to_rendering_space()([0.0, 1.0, 0.0]);
        assert!(g[0] < -0.6 && g[1] > 1.1, "{g:?}");
        // Gamma 2.2 of 0.5.
        let v = ColorSpace::G22Rec709.to_rendering_space()([0.5; 3]);
        assert!((v[0] - 0.5f32.powf(2.2)).abs() < 1e-6);
    }
}

/// CIELAB (D65 white) of a linear Rec.709 colour: the perceptual space the gallery's
/// colour differences are measured in.
pub fn linear_rec709_to_lab(rgb: [f64; 3]) -> [f64; 3] {
    let xyz = apply(&rgb_to_xyz(&REC709), rgb);
    let white = xyz_of(D65);
    let f = |t: f64| if t > (6.0f64 / 29.0).powi(3) { t.cbrt() } else { t / (3.0 * (6.0f64 / 29.0).powi(2)) + 4.0 / 29.0 };
    let [fx, fy, fz] = [0, 1, 2].map(|i| f(xyz[i] / white[i]));
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

/// CIEDE2000 colour difference of two CIELAB colours (CIE 142-2001, as Sharma, Wu and
/// Dalal, "The CIEDE2000 color-difference formula: implementation notes", 2005, give it;
/// kL = kC = kH = 1).
pub fn ciede2000(lab1: [f64; 3], lab2: [f64; 3]) -> f64 {
    let [l1, a1, b1] = lab1;
    let [l2, a2, b2] = lab2;
    let pow25_7 = 25f64.powi(7);
    let c_bar = (a1.hypot(b1) + a2.hypot(b2)) / 2.0;
    let g = 0.5 * (1.0 - (c_bar.powi(7) / (c_bar.powi(7) + pow25_7)).sqrt());
    let (a1p, a2p) = ((1.0 + g) * a1, (1.0 + g) * a2);
    let (c1p, c2p) = (a1p.hypot(b1), a2p.hypot(b2));
    let hue = |b: f64, a: f64| if b == 0.0 && a == 0.0 { 0.0 } else { b.atan2(a).to_degrees().rem_euclid(360.0) };
    let (h1p, h2p) = (hue(b1, a1p), hue(b2, a2p));
    let dl = l2 - l1;
    let dc = c2p - c1p;
    let chroma_zero = c1p * c2p == 0.0;
    let dh = if chroma_zero {
        0.0
    } else {
        let d = h2p - h1p;
        if d > 180.0 {
            d - 360.0
        } else if d < -180.0 {
            d + 360.0
        } else {
            d
        }
    };
    let dh_big = 2.0 * (c1p * c2p).sqrt() * (dh.to_radians() / 2.0).sin();
    let l_bar = (l1 + l2) / 2.0;
    let c_bar_p = (c1p + c2p) / 2.0;
    let h_bar = if chroma_zero {
        h1p + h2p
    } else if (h1p - h2p).abs() <= 180.0 {
        (h1p + h2p) / 2.0
    } else if h1p + h2p < 360.0 {
        (h1p + h2p + 360.0) / 2.0
    } else {
        (h1p + h2p - 360.0) / 2.0
    };
    let cos = |deg: f64| deg.to_radians().cos();
    let t = 1.0 - 0.17 * cos(h_bar - 30.0) + 0.24 * cos(2.0 * h_bar) + 0.32 * cos(3.0 * h_bar + 6.0)
        - 0.20 * cos(4.0 * h_bar - 63.0);
    let d_theta = 30.0 * (-((h_bar - 275.0) / 25.0).powi(2)).exp();
    let r_c = 2.0 * (c_bar_p.powi(7) / (c_bar_p.powi(7) + pow25_7)).sqrt();
    let s_l = 1.0 + 0.015 * (l_bar - 50.0).powi(2) / (20.0 + (l_bar - 50.0).powi(2)).sqrt();
    let s_c = 1.0 + 0.045 * c_bar_p;
    let s_h = 1.0 + 0.015 * c_bar_p * t;
    let r_t = -(2.0 * d_theta).to_radians().sin() * r_c;
    let (l, c, h) = (dl / s_l, dc / s_c, dh_big / s_h);
    (l * l + c * c + h * h + r_t * c * h).sqrt()
}

#[cfg(test)]
mod ciede2000_tests {
    use super::*;

    #[test]
    fn ciede2000_gives_sharmas_test_values() {
        // Pairs of Sharma, Wu and Dalal (2005), table 1: (Lab 1, Lab 2, ΔE00).
        let pairs = [
            ([50.0, 2.6772, -79.7751], [50.0, 0.0, -82.7485], 2.0425),
            ([50.0, 3.1571, -77.2803], [50.0, 0.0, -82.7485], 2.8615),
            ([50.0, 2.8361, -74.0200], [50.0, 0.0, -82.7485], 3.4412),
            ([50.0, 0.0, 0.0], [50.0, -1.0, 2.0], 2.3669),
            ([50.0, 2.5, 0.0], [73.0, 25.0, -18.0], 27.1492),
            ([50.0, 2.5, 0.0], [61.0, -5.0, 29.0], 22.8977),
            ([60.2574, -34.0099, 36.2677], [60.4626, -34.1751, 39.4387], 1.2644),
            ([63.0109, -31.0961, -5.8663], [62.8187, -29.7946, -4.0864], 1.2630),
            ([2.0776, 0.0795, -1.1350], [0.9033, -0.0636, -0.5514], 0.9082),
        ];
        for (a, b, want) in pairs {
            let got = ciede2000(a, b);
            assert!((got - want).abs() < 1e-4, "{a:?} {b:?}: {got} (want {want})");
            assert!((ciede2000(b, a) - want).abs() < 1e-4, "symmetric");
        }
    }

    #[test]
    fn lab_of_white_grey_and_red() {
        let white = linear_rec709_to_lab([1.0; 3]);
        assert!((white[0] - 100.0).abs() < 1e-6 && white[1].abs() < 1e-6 && white[2].abs() < 1e-6, "{white:?}");
        // 18% grey is L* 49.5; sRGB red's Lab (D65) is (53.24, 80.09, 67.20).
        assert!((linear_rec709_to_lab([0.18; 3])[0] - 49.496).abs() < 1e-2);
        let red = linear_rec709_to_lab([1.0, 0.0, 0.0]);
        assert!((red[0] - 53.24).abs() < 0.05 && (red[1] - 80.09).abs() < 0.1 && (red[2] - 67.20).abs() < 0.1, "{red:?}");
    }
}
