//! Error of a rendered frame against a reference: FLIP (NVIDIA's reference C++
//! implementation, through the `nv-flip` crate), relative MSE, PSNR and the largest
//! error with where it is, over the whole frame and over the asset's own pixels.

use serde::Serialize;

/// FLIP's default observer: 0.7 m from a 24" 4K monitor, 67 pixels per degree.
pub const PIXELS_PER_DEGREE: f32 = 67.0;
/// A pixel counts as the asset's when at least this share of its camera rays met it.
pub const COVERED: f32 = 0.5;

/// A linear RGB image, rows top to bottom.
#[derive(Clone, Debug)]
pub struct Linear {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<[f32; 3]>,
}

/// The display value: linear clamped to [0, 1], sRGB-encoded.
pub fn srgb(x: f32) -> f32 {
    let x = if x.is_finite() { x.clamp(0.0, 1.0) } else { 0.0 };
    if x <= 0.0031308 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

fn to_rgb8(img: &Linear) -> nv_flip::FlipImageRgb8 {
    let bytes: Vec<u8> = img.rgb.iter().flat_map(|p| p.map(|c| (srgb(c) * 255.0 + 0.5) as u8)).collect();
    nv_flip::FlipImageRgb8::with_data(img.width, img.height, &bytes)
}

/// The per-pixel LDR-FLIP error map of `test` against `reference` (their display values).
pub fn flip_map(reference: &Linear, test: &Linear) -> Vec<f32> {
    nv_flip::flip(to_rgb8(reference), to_rgb8(test), PIXELS_PER_DEGREE).to_vec()
}

/// Errors over one set of pixels.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Errors {
    pub pixels: usize,
    pub flip_mean: f64,
    /// Mean over pixels and channels of (test - ref)^2 / (ref^2 + 0.01), linear.
    pub rel_mse: f64,
    /// Of the display values.
    pub psnr: f64,
    /// The largest FLIP error and its pixel (x, y).
    pub flip_max: f32,
    pub flip_max_at: (u32, u32),
}

/// Errors over the whole frame and over the pixels `covered` marks.
#[derive(Clone, Debug, Serialize)]
pub struct Comparison {
    pub frame: Errors,
    pub asset: Errors,
}

fn errors(reference: &Linear, test: &Linear, flip: &[f32], keep: impl Fn(usize) -> bool) -> Errors {
    let mut e = Errors::default();
    let (mut flip_sum, mut rel, mut se) = (0.0f64, 0.0f64, 0.0f64);
    for (i, &f) in flip.iter().enumerate().take(reference.rgb.len()) {
        if !keep(i) {
            continue;
        }
        e.pixels += 1;
        flip_sum += f as f64;
        if f > e.flip_max {
            e.flip_max = f;
            e.flip_max_at = ((i as u32) % reference.width, (i as u32) / reference.width);
        }
        for c in 0..3 {
            let (r, t) = (reference.rgb[i][c] as f64, test.rgb[i][c] as f64);
            let t = if t.is_finite() { t } else { 0.0 };
            rel += (t - r).powi(2) / (r * r + 0.01);
            se += (srgb(t as f32) as f64 - srgb(r as f32) as f64).powi(2);
        }
    }
    let n = e.pixels.max(1) as f64;
    e.flip_mean = flip_sum / n;
    e.rel_mse = rel / (3.0 * n);
    let mse = se / (3.0 * n);
    e.psnr = if mse > 0.0 { 10.0 * (1.0 / mse).log10() } else { f64::INFINITY };
    e
}

/// `test` against `reference`, over the frame and over the pixels whose coverage (the
/// reference's share of camera rays that met the scene) is at least `COVERED`.
pub fn compare(reference: &Linear, test: &Linear, coverage: &[f32]) -> Comparison {
    assert_eq!((reference.width, reference.height), (test.width, test.height), "sizes differ");
    let flip = flip_map(reference, test);
    Comparison {
        frame: errors(reference, test, &flip, |_| true),
        asset: errors(reference, test, &flip, |i| coverage.get(i).is_some_and(|c| *c >= COVERED)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(v: [f32; 3], w: u32, h: u32) -> Linear {
        Linear { width: w, height: h, rgb: vec![v; (w * h) as usize] }
    }

    #[test]
    fn identical_images_have_no_error_and_a_changed_patch_is_found() {
        let a = flat([0.2, 0.3, 0.4], 32, 32);
        let c = compare(&a, &a, &vec![1.0; 32 * 32]);
        assert_eq!(c.frame.flip_mean, 0.0);
        assert!(c.frame.psnr.is_infinite());
        let mut b = a.clone();
        for y in 10..14 {
            for x in 20..24 {
                b.rgb[y * 32 + x] = [0.9, 0.1, 0.1];
            }
        }
        let c = compare(&a, &b, &vec![1.0; 32 * 32]);
        assert!(c.frame.flip_mean > 0.0 && c.frame.flip_max > 0.5, "{c:?}");
        let (x, y) = c.frame.flip_max_at;
        assert!((18..26).contains(&x) && (8..16).contains(&y), "max at {x},{y}");
        // Only half the frame is the asset's: the patch's error is over fewer pixels.
        let cov: Vec<f32> = (0..32 * 32).map(|i| if i % 32 >= 16 { 1.0 } else { 0.0 }).collect();
        let c = compare(&a, &b, &cov);
        assert_eq!(c.asset.pixels, 512);
        assert!(c.asset.flip_mean > c.frame.flip_mean);
    }
}
