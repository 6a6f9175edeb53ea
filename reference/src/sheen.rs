//! Sheen as KHR_materials_sheen defines it: the Charlie distribution (Estevez and Kulla
//! 2017) with its own visibility term, on top of the layer. Its directional albedo, the
//! share of light it takes from the layer below, is integrated numerically (to about
//! 1e-4), not read from the real-time path's LUT.

use std::f32::consts::PI;
use std::sync::OnceLock;

fn d_charlie(alpha: f32, n_dot_h: f32) -> f32 {
    let inv = 1.0 / alpha;
    let sin2 = (1.0 - n_dot_h * n_dot_h).max(0.0);
    (2.0 + inv) * sin2.powf(inv * 0.5) / (2.0 * PI)
}

fn l(x: f32, alpha: f32) -> f32 {
    let t = (1.0 - alpha) * (1.0 - alpha);
    let mix = |a: f32, b: f32| a + (b - a) * t;
    let (a, b, c, d, e) = (
        mix(21.5473, 25.3245),
        mix(3.82987, 3.32435),
        mix(0.19823, 0.16801),
        mix(-1.97760, -1.27393),
        mix(-4.32054, -4.85967),
    );
    a / (1.0 + b * x.powf(c)) + d * x + e
}

fn lambda_sheen(cos: f32, alpha: f32) -> f32 {
    let c = cos.abs();
    if c < 0.5 {
        l(c, alpha).exp()
    } else {
        (2.0 * l(0.5, alpha) - l(1.0 - c, alpha)).exp()
    }
}

/// The white sheen BRDF x cos(l), for cosines to the normal `nv`, `nl` and `nh`.
pub fn brdf_cos(roughness: f32, nv: f32, nl: f32, nh: f32) -> f32 {
    if nv <= 0.0 || nl <= 0.0 {
        return 0.0;
    }
    let alpha = (roughness * roughness).max(1e-3);
    let v = 1.0 / ((1.0 + lambda_sheen(nv, alpha) + lambda_sheen(nl, alpha)) * (4.0 * nv * nl));
    d_charlie(alpha, nh) * v.clamp(0.0, 1.0) * nl
}

const N_COS: usize = 64;
const N_ROUGH: usize = 32;

fn table() -> &'static Vec<f32> {
    static T: OnceLock<Vec<f32>> = OnceLock::new();
    T.get_or_init(|| {
        // Midpoint rule over the hemisphere in (cos theta, phi): 128 x 64 cells.
        let (nt, np) = (128, 64);
        let mut out = vec![0.0; N_COS * N_ROUGH];
        for ri in 0..N_ROUGH {
            let r = (ri as f32 / (N_ROUGH - 1) as f32).max(0.03);
            for ci in 0..N_COS {
                let nv = (ci as f32 / (N_COS - 1) as f32).max(1e-3);
                let v = glam::Vec3::new((1.0 - nv * nv).sqrt(), 0.0, nv);
                let mut sum = 0.0f64;
                for ti in 0..nt {
                    let ct = (ti as f32 + 0.5) / nt as f32;
                    let st = (1.0 - ct * ct).sqrt();
                    for pi in 0..np {
                        let phi = (pi as f32 + 0.5) / np as f32 * 2.0 * PI;
                        let lv = glam::Vec3::new(st * phi.cos(), st * phi.sin(), ct);
                        let h = (v + lv).normalize();
                        sum += brdf_cos(r, nv, ct, h.z) as f64;
                    }
                }
                out[ri * N_COS + ci] = (sum * (2.0 * PI as f64) / (nt * np) as f64) as f32;
            }
        }
        out
    })
}

/// Directional albedo of the white sheen lobe seen at `cos` with `roughness`. It
/// exceeds 1 at low roughness near grazing (1.24 at roughness 0.1, cos 0.02): the
/// distribution and visibility of KHR_materials_sheen do not conserve energy there.
pub fn albedo(roughness: f32, cos: f32) -> f32 {
    let t = table();
    let x = cos.clamp(0.0, 1.0) * (N_COS - 1) as f32;
    let y = roughness.clamp(0.0, 1.0) * (N_ROUGH - 1) as f32;
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(N_COS - 1), (y0 + 1).min(N_ROUGH - 1));
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let at = |xi: usize, yi: usize| t[yi * N_COS + xi];
    let a = at(x0, y0) * (1.0 - fx) + at(x1, y0) * fx;
    let b = at(x0, y1) * (1.0 - fx) + at(x1, y1) * fx;
    (a * (1.0 - fy) + b * fy).max(0.0)
}

/// What the sheen lobe is scaled by so that it never reflects more than falls on it.
pub fn energy_scale(roughness: f32, cos: f32) -> f32 {
    1.0 / albedo(roughness, cos).max(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(r: f32, nv: f32) -> f32 {
        let v = glam::Vec3::new((1.0 - nv * nv).sqrt(), 0.0, nv);
        let (nt, np) = (1024, 512);
        let mut sum = 0.0f64;
        for ti in 0..nt {
            let ct = (ti as f32 + 0.5) / nt as f32;
            let st = (1.0 - ct * ct).sqrt();
            for pi in 0..np {
                let phi = (pi as f32 + 0.5) / np as f32 * 2.0 * PI;
                let lv = glam::Vec3::new(st * phi.cos(), st * phi.sin(), ct);
                sum += brdf_cos(r, nv, ct, (v + lv).normalize().z) as f64;
            }
        }
        (sum * 2.0 * PI as f64 / (nt * np) as f64) as f32
    }

    #[test]
    fn the_albedo_table_matches_the_integral() {
        let mut worst = 0.0f32;
        for r in [0.1, 0.37, 0.5, 0.83, 1.0] {
            for nv in [0.02, 0.1, 0.33, 0.6, 0.95] {
                let (t, b) = (albedo(r, nv), brute(r, nv));
                eprintln!("r {r} nv {nv}: table {t:.5} integral {b:.5}");
                worst = worst.max((t - b).abs());
            }
        }
        assert!(worst < 2e-3, "{worst}");
    }
}
