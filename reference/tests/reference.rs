//! The reference renderer end to end: energy conservation (white furnace), and a
//! low-sample render against a checked-in converged one, with a tolerance that a
//! slightly different material does not meet.

use glam::Vec3;
use lacquer_reference::{render, Image, Settings};
use lacquer_schema::camera::turntable_view;
use lacquer_schema::environment::EnvironmentSource;
use lacquer_schema::*;

fn sphere(center: [f32; 3], radius: f32, material: usize) -> Mesh {
    let (rings, segments) = (24u32, 48u32);
    let mut m = Mesh { name: "sphere".into(), material: Some(material), ..Default::default() };
    for r in 0..=rings {
        let theta = std::f32::consts::PI * r as f32 / rings as f32;
        for s in 0..=segments {
            let phi = std::f32::consts::TAU * s as f32 / segments as f32;
            let n = [theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin()];
            m.positions.push([center[0] + radius * n[0], center[1] + radius * n[1], center[2] + radius * n[2]]);
            m.normals.push(n);
            m.uv0.push([s as f32 / segments as f32, r as f32 / rings as f32]);
        }
    }
    let row = segments + 1;
    for r in 0..rings {
        for s in 0..segments {
            let (a, b) = (r * row + s, (r + 1) * row + s);
            m.indices.extend([a, a + 1, b, a + 1, b + 1, b]);
        }
    }
    m
}

fn floor(y: f32, half: f32, material: usize) -> Mesh {
    Mesh {
        name: "floor".into(),
        positions: vec![[-half, y, -half], [half, y, -half], [half, y, half], [-half, y, half]],
        normals: vec![[0.0, 1.0, 0.0]; 4],
        uv0: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
        indices: vec![0, 2, 1, 0, 3, 2],
        material: Some(material),
        ..Default::default()
    }
}

fn scene_of(meshes: Vec<Mesh>, materials: Vec<Material>) -> Scene {
    let instances = (0..meshes.len()).map(|mesh| Instance { mesh, transform: IDENTITY }).collect();
    Scene { source: "generated".into(), meshes, instances, materials, ..Default::default() }
}

fn render_scene(scene: &Scene, env: &EnvironmentSource, lights: &[Light], size: u32, settings: &Settings) -> Image {
    let view = turntable_view(scene.bounds().unwrap(), 0, 8, 1.0);
    render(scene, lights, &env.equirect(), &view, (size, size), settings, &mut |_, _| {}).unwrap()
}

fn settings(spp: u32, seed: u64) -> Settings {
    Settings { spp, noise: None, seed, inter_object: true }
}

fn layer(f: impl FnOnce(&mut Layer)) -> Layer {
    let mut l = Layer::default();
    f(&mut l);
    l
}

fn material(name: &str, layers: Vec<Layer>) -> Material {
    Material { name: name.into(), layers, ..Default::default() }
}

/// Under a uniform white environment with no lights, a material that absorbs nothing
/// returns exactly what falls on it: every covered pixel's mean is 1.
#[test]
fn white_furnace_within_half_a_percent() {
    let white_metal = |r: f32| {
        layer(|l| {
            l.surface.roughness = Param::Constant(r);
            l.medium.metalness = Param::Constant(1.0);
        })
    };
    let white_dielectric = |r: f32| layer(|l| l.surface.roughness = Param::Constant(r));
    let coat = layer(|l| {
        l.name = "coat".into();
        l.surface.roughness = Param::Constant(0.2);
        l.medium.transmittance = Param::Constant(1.0);
    });
    let cases = vec![
        material("white metal 0.03", vec![white_metal(0.03)]),
        material("white metal 0.5", vec![white_metal(0.5)]),
        material("white metal 1", vec![white_metal(1.0)]),
        material("white dielectric 0.5", vec![white_dielectric(0.5)]),
        material("white dielectric 1 under a clearcoat", vec![coat.clone(), white_dielectric(1.0)]),
        material(
            "clear thin glass 0.3",
            vec![layer(|l| {
                l.surface.roughness = Param::Constant(0.3);
                l.medium.transmittance = Param::Constant(1.0);
            })],
        ),
        material(
            "white sheen on white",
            vec![layer(|l| {
                l.surface.roughness = Param::Constant(0.6);
                l.medium.sheen.color = Param::Constant([1.0; 3]);
                l.medium.sheen.roughness = Param::Constant(0.5);
            })],
        ),
        material(
            "anisotropic white metal",
            vec![layer(|l| {
                l.surface.roughness = Param::Constant(0.3);
                l.surface.anisotropy.strength = Param::Constant(0.8);
                l.medium.metalness = Param::Constant(1.0);
            })],
        ),
        material("white diffuse transmission", vec![layer(|l| l.medium.diffuse_transmission = Param::Constant(0.6))]),
    ];
    let env = EnvironmentSource::Uniform([1.0; 3]);
    let mut failures = Vec::new();
    for m in cases {
        let name = m.name.clone();
        let scene = scene_of(vec![sphere([0.0; 3], 1.0, 0)], vec![m]);
        let seed = std::env::var("LACQUER_FURNACE_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(1);
        let image = render_scene(&scene, &env, &[], 64, &settings(512, seed));
        let covered: Vec<usize> = (0..image.rgb.len()).filter(|&i| image.coverage[i] == 1.0).collect();
        let n = (3 * covered.len()) as f64;
        let mean = covered.iter().flat_map(|&i| image.rgb[i]).map(f64::from).sum::<f64>() / n;
        // The standard error of that mean, from the pixels' own variance estimates.
        // The channels of a white furnace are one estimate: a pixel's variance is theirs.
        let se =
            covered.iter().map(|&i| image.variance[i].iter().map(|&v| f64::from(v)).sum::<f64>() / 3.0).sum::<f64>().sqrt()
                / covered.len() as f64;
        eprintln!("{name}: mean {mean:.4} (standard error {se:.4}) over {} pixels", covered.len());
        assert!(se < 0.0025, "{name}: too few samples to tell 0.5 %: standard error {se}");
        if (mean - 1.0).abs() > 0.005 {
            failures.push(format!("{name}: {mean:.4}"));
        }
    }
    assert!(failures.is_empty(), "outside 1 +- 0.5 %: {failures:?}");
}

/// A clear coat of the body's own IOR is index-matched to it: under a punctual light and
/// nothing else, the coated body shows about what the bare one does (the coat's
/// interface replaces the body's). Both of the light's strategies once crossed the
/// matched interface with a density of 0, and the coated sphere's median red was 0.0001
/// against the bare one's 0.234.
#[test]
fn a_punctual_light_reaches_a_body_under_an_index_matched_coat() {
    let base = layer(|l| {
        l.medium.albedo = Param::Constant([0.7, 0.3, 0.1]);
        l.surface.roughness = Param::Constant(0.6);
    });
    let coat = layer(|l| {
        l.surface.roughness = Param::Constant(0.05);
        l.medium.transmittance = Param::Constant(1.0);
    });
    let median_red = |layers: Vec<Layer>| {
        let scene = scene_of(vec![sphere([0.0; 3], 1.0, 0)], vec![material("m", layers)]);
        let lights = scene.lights_or_default(true);
        let image = render_scene(&scene, &EnvironmentSource::Uniform([0.0; 3]), &lights, 48, &settings(64, 3));
        let covered: Vec<usize> = (0..image.rgb.len()).filter(|&i| image.coverage[i] == 1.0).collect();
        // The median red of the sphere: the coat's mirror highlight of the light is a
        // few pixels, the body's diffuse the rest.
        let mut red: Vec<f32> = covered.iter().map(|&i| image.rgb[i][0]).collect();
        red.sort_by(f32::total_cmp);
        red[red.len() / 2]
    };
    let bare = median_red(vec![base.clone()]);
    let coated = median_red(vec![coat, base]);
    eprintln!("median red under the light alone: bare {bare:.4}, coated {coated:.4}");
    assert!(bare > 0.05, "the light does not reach the bare sphere: {bare}");
    assert!((coated / bare - 1.0).abs() < 0.1, "coated {coated} against bare {bare}");
}

/// A normal map tilts the shading normal but not the surface: light still arrives only
/// from above the geometry. In a uniform white environment a white dielectric whose
/// normal map tilts every normal by 30 degrees sees the part of its (cosine-weighted)
/// hemisphere above the surface, (1 + cos 30) / 2 = 0.933 of the untilted sphere's
/// light (measured 0.937). The stack once lay in the interpolated normal's frame with
/// its interface tilted inside it and lost every path the tilt sent sideways (0.753);
/// with no geometric side at all it would be 1.
#[test]
fn a_tilted_normal_map_sees_the_hemisphere_above_the_surface() {
    let tilt = 30f32.to_radians();
    let code = |c: f32| ((c * 0.5 + 0.5) * 255.0).round() as u8;
    let texel = [code(tilt.sin()), code(0.0), code(tilt.cos()), 255];
    let texture = Texture {
        info: TextureInfo {
            name: "tilt".into(),
            source: "generated".into(),
            width: 1,
            height: 1,
            color_space: ColorSpace::Linear,
            sampler: Default::default(),
            stats: None,
        },
        pixels: Texels::Rgba8 { codes: vec![texel], srgb: false },
    };
    let mean = |normal_mapped: bool| {
        let mut mesh = sphere([0.0; 3], 1.0, 0);
        // Tangents along increasing phi (the uv's u), the bitangent completing the frame.
        mesh.tangents = Some(
            mesh.normals
                .iter()
                .map(|n| {
                    let t = Vec3::new(-n[2], 0.0, n[0]).normalize_or(Vec3::X);
                    [t.x, t.y, t.z, 1.0]
                })
                .collect(),
        );
        let base = layer(|l| {
            l.surface.roughness = Param::Constant(0.5);
            if normal_mapped {
                l.surface.normal =
                    Some(TextureBinding { texture: 0, channels: Channels::Rgb, factor: 1.0, uv_set: 0, uv_transform: None });
            }
        });
        let mut scene = scene_of(vec![mesh], vec![material("white", vec![base])]);
        scene.textures = vec![texture.clone()];
        let image = render_scene(&scene, &EnvironmentSource::Uniform([1.0; 3]), &[], 48, &settings(256, 5));
        let covered: Vec<usize> = (0..image.rgb.len()).filter(|&i| image.coverage[i] == 1.0).collect();
        covered.iter().flat_map(|&i| image.rgb[i]).map(f64::from).sum::<f64>() / (3 * covered.len()) as f64
    };
    let (flat, tilted) = (mean(false), mean(true));
    let expected = (1.0 + f64::from(tilt.cos())) / 2.0;
    eprintln!("white furnace: untilted {flat:.4}, tilted 30 degrees {tilted:.4} (ratio {:.4}, hemisphere above the surface {expected:.4})", tilted / flat);
    assert!((tilted / flat - expected).abs() < 0.02, "tilted {tilted} over untilted {flat}: expected {expected:.3}");
}

/// The scene of the converged reference: five spheres of the model's main features on a
/// grey floor, the studio and the default light; every dielectric of IOR `ior`.
fn feature_scene(ior: f32) -> (Scene, Vec<Light>) {
    let red = layer(|l| {
        l.medium.albedo = Param::Constant([0.8, 0.1, 0.05]);
        l.surface.roughness = Param::Constant(0.5);
    });
    let coat = layer(|l| {
        l.name = "coat".into();
        l.surface.roughness = Param::Constant(0.05);
        l.medium.transmittance = Param::Constant(1.0);
    });
    let gold = layer(|l| {
        l.medium.albedo = Param::Constant([1.0, 0.78, 0.34]);
        l.medium.metalness = Param::Constant(1.0);
        l.surface.roughness = Param::Constant(0.35);
    });
    let half_metal = layer(|l| {
        l.medium.albedo = Param::Constant([0.9, 0.6, 0.2]);
        l.medium.metalness = Param::Constant(0.5);
        l.surface.roughness = Param::Constant(1.0);
    });
    let sheen = layer(|l| {
        l.medium.albedo = Param::Constant([0.1, 0.1, 0.4]);
        l.medium.sheen.color = Param::Constant([1.0, 0.8, 0.8]);
        l.medium.sheen.roughness = Param::Constant(0.4);
    });
    let glass = layer(|l| {
        l.surface.roughness = Param::Constant(0.1);
        l.medium.transmittance = Param::Constant(1.0);
        l.macro_.thickness = Param::Constant(0.5);
        l.medium.absorption = Absorption { color: [0.4, 0.8, 0.9], distance: Some(1.0) };
    });
    let grey = layer(|l| l.medium.albedo = Param::Constant([0.5; 3]));
    let materials = vec![
        material("coated red", vec![coat, red]),
        material("gold", vec![gold]),
        material("half metal", vec![half_metal]),
        material("sheen", vec![sheen]),
        material("glass", vec![glass]),
        material("floor", vec![grey]),
    ];
    let meshes = vec![
        sphere([-2.2, 0.0, 0.0], 0.5, 0),
        sphere([-1.1, 0.0, 0.0], 0.5, 1),
        sphere([0.0, 0.0, 0.0], 0.5, 2),
        sphere([1.1, 0.0, 0.0], 0.5, 3),
        sphere([2.2, 0.0, 0.0], 0.5, 4),
        floor(-0.5, 2.8, 5),
    ];
    let mut scene = scene_of(meshes, materials);
    for m in &mut scene.materials {
        for l in &mut m.layers {
            l.medium.specular.ior = ior;
        }
    }
    let lights = scene.lights_or_default(true);
    (scene, lights)
}

const CONVERGED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/features_96.exr");
const SIZE: u32 = 96;
/// Samples per pixel of the checked-in converged reference.
const CONVERGED_SPP: u32 = 4096;
const LOW_SPP: u32 = 128;

fn read_rgb(path: &str) -> Vec<[f32; 3]> {
    let image = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |res, _| (res.0, vec![[0.0f32; 3]; res.0 * res.1]),
        |(w, px), pos, (r, g, b, _a): (f32, f32, f32, f32)| px[pos.1 * *w + pos.0] = [r, g, b],
    )
    .unwrap_or_else(|e| panic!("{path}: {e} (run the ignored test `bless_converged_reference`)"));
    image.layer_data.channel_data.pixels.1
}

/// Mean absolute difference of the display values (sRGB, clamped), the measure the
/// noise target uses.
fn display_error(a: &[[f32; 3]], b: &[[f32; 3]]) -> f32 {
    let d: f32 = a
        .iter()
        .zip(b)
        .map(|(p, q)| (0..3).map(|c| (lacquer_reference::display(p[c]) - lacquer_reference::display(q[c])).abs()).sum::<f32>())
        .sum();
    d / (3 * a.len()) as f32
}

/// The largest difference between the mean display values (sRGB, clamped) of the two
/// images' 8x8-pixel tiles: averaging a tile keeps a wrong term's bias and divides the
/// noise by 8.
fn tile_error(a: &[[f32; 3]], b: &[[f32; 3]]) -> f32 {
    const TILE: usize = 8;
    let side = SIZE as usize;
    let mut worst = 0.0f32;
    for ty in 0..side / TILE {
        for tx in 0..side / TILE {
            for c in 0..3 {
                let mut d = 0.0f32;
                for y in ty * TILE..(ty + 1) * TILE {
                    for x in tx * TILE..(tx + 1) * TILE {
                        let i = y * side + x;
                        d += lacquer_reference::display(a[i][c]) - lacquer_reference::display(b[i][c]);
                    }
                }
                worst = worst.max((d / (TILE * TILE) as f32).abs());
            }
        }
    }
    worst
}

/// The low-sample render's own noise keeps it under the bars; the same scene with every
/// dielectric's IOR at 1.8 instead of 1.5 (a Fresnel term off: F0 0.082 for 0.04) does not.
#[test]
fn low_sample_render_matches_the_converged_reference() {
    let converged = read_rgb(CONVERGED);
    let env = EnvironmentSource::Studio;
    let (scene, lights) = feature_scene(1.5);
    let low = render_scene(&scene, &env, &lights, SIZE, &settings(LOW_SPP, 7));
    let error = display_error(&low.rgb, &converged);
    let tiles = tile_error(&low.rgb, &converged);
    eprintln!(
        "{LOW_SPP} spp against {CONVERGED_SPP} spp: mean display error {error:.4} (noise {:.4}), worst tile {tiles:.4}",
        low.noise
    );
    // Measured: 128 spp 0.0040 per pixel, worst tile 0.0092; IOR 1.8 0.0043 per pixel
    // (its noise hides it there) but worst tile 0.0257.
    const BAR: f32 = 0.0055;
    const TILE_BAR: f32 = 0.018;
    assert!(error < BAR, "{LOW_SPP} spp is {error} from the converged reference (bar {BAR})");
    assert!(tiles < TILE_BAR, "{LOW_SPP} spp: a tile is {tiles} from the converged reference (bar {TILE_BAR})");
    let (wrong, lights) = feature_scene(1.8);
    let wrong = render_scene(&wrong, &env, &lights, SIZE, &settings(LOW_SPP, 7));
    let wrong_tiles = tile_error(&wrong.rgb, &converged);
    eprintln!(
        "IOR 1.8 against the converged 1.5: mean display error {:.4}, worst tile {wrong_tiles:.4}",
        display_error(&wrong.rgb, &converged)
    );
    assert!(wrong_tiles > TILE_BAR, "IOR 1.8 passes as 1.5: worst tile {wrong_tiles} < {TILE_BAR}");
}

/// Writes tests/data/features_96.exr: `LACQUER_BLESS=1 cargo test -p
/// lacquer-reference --test reference bless -- --ignored`.
#[test]
#[ignore = "writes the converged reference; run on purpose"]
fn bless_converged_reference() {
    assert!(std::env::var_os("LACQUER_BLESS").is_some(), "set LACQUER_BLESS=1 to rewrite {CONVERGED}");
    let (scene, lights) = feature_scene(1.5);
    let image = render_scene(&scene, &EnvironmentSource::Studio, &lights, SIZE, &settings(CONVERGED_SPP, 12345));
    eprintln!("noise {:.5}", image.noise);
    let px = |c: usize| image.rgb.iter().map(|p| p[c]).collect::<Vec<f32>>();
    let (r, g, b) = (px(0), px(1), px(2));
    std::fs::create_dir_all(std::path::Path::new(CONVERGED).parent().unwrap()).unwrap();
    exr::prelude::write_rgb_file(CONVERGED, SIZE as usize, SIZE as usize, |x, y| {
        let i = y * SIZE as usize + x;
        (r[i], g[i], b[i])
    })
    .unwrap();
}
