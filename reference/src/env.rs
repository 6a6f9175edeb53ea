//! The environment: the equirect image every renderer of the scene reads, looked up as
//! a GPU's bilinear sampler does (u repeats, v clamps), and importance sampled by its
//! texels' radiance times their solid angle.

use glam::Vec3;
use lacquer_schema::environment::{dir_to_equirect, equirect_to_dir, Equirect};

pub struct Env {
    width: usize,
    height: usize,
    rgb: Vec<Vec3>,
    /// Cumulative distribution of the rows, then of the texels within each row.
    rows: Vec<f32>,
    cols: Vec<f32>,
    /// Probability of each texel.
    p: Vec<f32>,
}

fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

fn cdf(w: &[f32]) -> Vec<f32> {
    let total: f64 = w.iter().map(|&x| x as f64).sum();
    let mut acc = 0.0f64;
    w.iter()
        .map(|&x| {
            acc += x as f64;
            if total > 0.0 {
                (acc / total) as f32
            } else {
                0.0
            }
        })
        .collect()
}

impl Env {
    pub fn new(e: &Equirect) -> Self {
        let (w, h) = (e.width, e.height);
        let rgb: Vec<Vec3> = e.pixels.iter().map(|p| Vec3::new(p[0], p[1], p[2])).collect();
        let mut weights = vec![0.0f32; w * h];
        for y in 0..h {
            let sin = (std::f32::consts::PI * (y as f32 + 0.5) / h as f32).sin();
            for x in 0..w {
                // A floor so that no direction is impossible (the lookup is bilinear).
                weights[y * w + x] = (luminance(rgb[y * w + x]) + 1e-3) * sin;
            }
        }
        let total: f32 = weights.iter().sum();
        let p: Vec<f32> = weights.iter().map(|x| x / total).collect();
        let row_sums: Vec<f32> = (0..h).map(|y| weights[y * w..(y + 1) * w].iter().sum()).collect();
        let rows = cdf(&row_sums);
        let cols = (0..h).flat_map(|y| cdf(&weights[y * w..(y + 1) * w])).collect();
        Env { width: w, height: h, rgb, rows, cols, p }
    }

    pub fn radiance(&self, d: Vec3) -> Vec3 {
        let (u, v) = dir_to_equirect(d.into());
        let (w, h) = (self.width as i64, self.height as i64);
        let (x, y) = (u * w as f32 - 0.5, v * h as f32 - 0.5);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let at = |xi: i64, yi: i64| self.rgb[(yi.clamp(0, h - 1) * w + xi.rem_euclid(w)) as usize];
        let (x0, y0) = (x0 as i64, y0 as i64);
        let a = at(x0, y0) * (1.0 - fx) + at(x0 + 1, y0) * fx;
        let b = at(x0, y0 + 1) * (1.0 - fx) + at(x0 + 1, y0 + 1) * fx;
        a * (1.0 - fy) + b * fy
    }

    /// A direction with its solid-angle density.
    pub fn sample(&self, u1: f32, u2: f32, u3: f32, u4: f32) -> (Vec3, f32) {
        let y = self.rows.partition_point(|&c| c < u1).min(self.height - 1);
        let row = &self.cols[y * self.width..(y + 1) * self.width];
        let x = row.partition_point(|&c| c < u2).min(self.width - 1);
        let d = Vec3::from(equirect_to_dir((x as f32 + u3) / self.width as f32, (y as f32 + u4) / self.height as f32));
        (d, self.pdf(d))
    }

    pub fn pdf(&self, d: Vec3) -> f32 {
        let (u, v) = dir_to_equirect(d.into());
        let x = ((u * self.width as f32) as usize).min(self.width - 1);
        let y = ((v * self.height as f32) as usize).min(self.height - 1);
        let sin = (v * std::f32::consts::PI).sin().max(1e-6);
        self.p[y * self.width + x] * (self.width * self.height) as f32
            / (2.0 * std::f32::consts::PI * std::f32::consts::PI * sin)
    }
}
