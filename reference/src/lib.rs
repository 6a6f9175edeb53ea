//! The reference renderer of the layered model: CPU path tracing (rayon, a BVH from
//! obvhs) of the same scene, camera, lights and environment as the real-time path,
//! the layer stack evaluated by light transport (`stack.rs`), independent of the
//! real-time shaders: it shares no shading code with the compiler, so a bug in either
//! shows as an error against the other. It reads only the model (`lacquer-schema`).

mod env;
mod geometry;
mod integrator;
mod material;
mod microsurface;
mod rng;
mod sheen;
mod stack;

use glam::Vec4;
use lacquer_schema::camera::View;
use lacquer_schema::environment::Equirect;
use lacquer_schema::Scene;
use rayon::prelude::*;

pub use material::MIN_ROUGHNESS;
pub use stack::geometric_opacity;

#[derive(Debug, thiserror::Error)]
pub enum ReferenceError {
    /// The scene uses something the reference does not model: it refuses rather than
    /// render something else.
    #[error("the reference renderer cannot represent {feature} (material `{material}`)")]
    Unsupported { material: String, feature: &'static str },
    #[error("{0}")]
    Settings(String),
    #[error("the scene has nothing to draw")]
    Empty,
}

/// How long to render and what to include.
#[derive(Clone, Debug)]
pub struct Settings {
    /// Samples per pixel: exactly that many, or the most when `noise` is set.
    pub spp: u32,
    /// Stop when the mean standard error of the pixels' display values (sRGB-encoded,
    /// clamped to [0, 1]) is at most this.
    pub noise: Option<f32>,
    pub seed: u64,
    /// Light between objects (shadows, inter-reflections, multiple bounces); off: one
    /// bounce with nothing occluded (see `integrator::Context::inter_object`).
    pub inter_object: bool,
}

/// Samples per pixel between two noise estimates.
pub const BATCH: u32 = 16;

impl Settings {
    /// The settings' own consistency; messages name the flag.
    pub fn check(&self) -> Result<(), ReferenceError> {
        if self.spp == 0 {
            return Err(ReferenceError::Settings("--spp must be at least 1".into()));
        }
        if let Some(x) = self.noise {
            if !(x > 0.0 && x < 1.0) {
                return Err(ReferenceError::Settings(format!("--noise {x}: a standard error in (0, 1)")));
            }
            // A pixel whose samples are 0 or 1 keeps a standard error of 0.5 / sqrt(n).
            let needed = (0.5 / x).powi(2).ceil() as u64;
            if (self.spp as u64) < needed.max(2 * BATCH as u64) {
                return Err(ReferenceError::Settings(format!(
                    "--noise {x} cannot be reached in {} samples per pixel: a pixel can keep a standard error of 0.5 / sqrt(spp); \
                     give --spp at least {}",
                    self.spp,
                    needed.max(2 * BATCH as u64)
                )));
            }
        }
        Ok(())
    }
}

/// A rendered frame: the mean radiance, the variance of that mean per channel, and the
/// share of each pixel's camera rays that met the scene.
#[derive(Clone, Debug)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<[f32; 3]>,
    pub variance: Vec<[f32; 3]>,
    pub coverage: Vec<f32>,
    pub spp: u32,
    /// The mean standard error of the display values at the end.
    pub noise: f32,
}

/// Refuses what the reference does not model, naming it.
pub fn check_scene(scene: &Scene) -> Result<(), ReferenceError> {
    for m in &scene.materials {
        let unsupported = |feature| Err(ReferenceError::Unsupported { material: m.name.clone(), feature });
        if m.layers.is_empty() {
            return unsupported("a material without layers");
        }
        for l in &m.layers {
            if l.thin_film.as_ref().is_some_and(|f| f.intensity.factor() > 0.0) {
                return unsupported("thin-film interference");
            }
        }
        let s = m.layers.last().expect("checked");
        if s.medium.dispersion > 0.0 && s.medium.transmittance.factor() > 0.0 {
            return unsupported("dispersion");
        }
        let volume = s.medium.transmittance.factor() > 0.0 && s.macro_.thickness.factor() > 0.0;
        if volume && s.medium.scattering.factor() > 0.0 {
            return unsupported("scattering inside a refracting volume");
        }
    }
    for mesh in &scene.meshes {
        let material = mesh.material.and_then(|m| scene.materials.get(m)).map_or("default", |m| m.name.as_str()).to_string();
        if mesh.colors.is_some() {
            return Err(ReferenceError::Unsupported { material, feature: "vertex colours (COLOR_0)" });
        }
        if !mesh.extra_uvs.is_empty() {
            return Err(ReferenceError::Unsupported { material, feature: "UV sets past TEXCOORD_1" });
        }
    }
    Ok(())
}

fn srgb(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    if x <= 0.0031308 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// Slope of the sRGB encoding at `x` (for the display value's standard error).
fn srgb_slope(x: f32) -> f32 {
    if x >= 1.0 {
        0.0
    } else if x <= 0.0031308 {
        12.92
    } else {
        1.055 / 2.4 * x.powf(1.0 / 2.4 - 1.0)
    }
}

#[derive(Clone, Copy, Default)]
struct Acc {
    sum: [f64; 3],
    sq: [f64; 3],
    hits: u32,
}

/// Renders `scene` from `view` at `size` under `env` (times `env_intensity`), lit by
/// `lights` (the scene's, or its default light); `progress` is told the samples per
/// pixel done after every batch.
pub fn render(
    scene: &Scene,
    lights: &[lacquer_schema::Light],
    env: &Equirect,
    view: &View,
    size: (u32, u32),
    settings: &Settings,
    progress: &mut dyn FnMut(u32, f32),
) -> Result<Image, ReferenceError> {
    settings.check()?;
    check_scene(scene)?;
    if scene.bounds().is_none() {
        return Err(ReferenceError::Empty);
    }
    let materials = material::MaterialTable::new(scene);
    let geo = geometry::Geometry::new(scene, &materials);
    let env = env::Env::new(env);
    let ctx = integrator::Context {
        geo: &geo,
        materials: &materials,
        textures: material::TextureSet { textures: &scene.textures },
        lights,
        env: &env,
        env_intensity: 1.0,
        inter_object: settings.inter_object,
    };
    let (w, h) = size;
    let inv = view.view_proj.inverse();
    let ortho = view.is_orthographic();
    // A camera ray through (x, y): from the eye, or for an orthographic view from the
    // near plane, parallel to the others.
    let camera_ray = |x: f32, y: f32| {
        let point = |z: f32| {
            let p = inv * Vec4::new(x / w as f32 * 2.0 - 1.0, 1.0 - y / h as f32 * 2.0, z, 1.0);
            p.truncate() / p.w
        };
        let far = point(1.0);
        let origin = if ortho { point(0.0) } else { view.position };
        (origin, (far - origin).normalize())
    };
    let mut acc = vec![Acc::default(); (w * h) as usize];
    let mut done = 0u32;
    let mut noise = f32::INFINITY;
    while done < settings.spp {
        let n = BATCH.min(settings.spp - done);
        acc.par_chunks_mut(w as usize).enumerate().for_each(|(y, row)| {
            for (x, a) in row.iter_mut().enumerate() {
                let pixel = (y * w as usize + x) as u64;
                for s in done..done + n {
                    let mut rng = rng::Rng::new(settings.seed, pixel, s as u64);
                    // A one-pixel box: what a multisample resolve reconstructs.
                    let (origin, d) = camera_ray(x as f32 + rng.f(), y as f32 + rng.f());
                    let (l, met) = ctx.radiance(origin, d, &mut rng);
                    for c in 0..3 {
                        let v = l[c] as f64;
                        a.sum[c] += v;
                        a.sq[c] += v * v;
                    }
                    a.hits += u32::from(met);
                }
            }
        });
        done += n;
        noise = mean_noise(&acc, done);
        progress(done, noise);
        if settings.noise.is_some_and(|target| done >= 2 * BATCH && noise <= target) {
            break;
        }
    }
    let count = done as f64;
    let rgb = acc.iter().map(|a| a.sum.map(|s| (s / count) as f32)).collect();
    let variance = acc.iter().map(|a| variance_of_mean(a, count)).collect();
    let coverage = acc.iter().map(|a| a.hits as f32 / done as f32).collect();
    Ok(Image { width: w, height: h, rgb, variance, coverage, spp: done, noise })
}

fn variance_of_mean(a: &Acc, n: f64) -> [f32; 3] {
    [0, 1, 2].map(|c| {
        if n < 2.0 {
            return 0.0;
        }
        let mean = a.sum[c] / n;
        let var = ((a.sq[c] / n - mean * mean) * n / (n - 1.0)).max(0.0);
        (var / n) as f32
    })
}

/// Mean over pixels and channels of the standard error of the display value.
fn mean_noise(acc: &[Acc], n: u32) -> f32 {
    let n = n as f64;
    let total: f64 = acc
        .iter()
        .map(|a| {
            let var = variance_of_mean(a, n);
            (0..3).map(|c| (var[c] as f64).sqrt() * srgb_slope((a.sum[c] / n) as f32) as f64).sum::<f64>() / 3.0
        })
        .sum();
    (total / acc.len().max(1) as f64) as f32
}

/// The display value (sRGB-encoded, clamped) of a linear value, for tone-mapped comparisons.
pub fn display(x: f32) -> f32 {
    srgb(x)
}
