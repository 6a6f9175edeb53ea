//! Real frames from the real device (lavapipe here, any adapter elsewhere).

use lacquer_renderer::{EnvironmentSource, Frame, Renderer};
use lacquer_schema::*;

/// The importer's unit UV sphere (the one the samples use), without tangents.
fn sphere(segments: u32, rings: u32) -> Mesh {
    let m = lacquer_importer::sphere::uv_sphere(1.0, segments, rings, 1.0);
    Mesh { name: "sphere".into(), tangents: None, ..m }
}

fn scene(material: Material) -> Scene {
    let mut mesh = sphere(48, 24);
    mesh.material = Some(0);
    Scene {
        source: "test sphere".into(),
        meshes: vec![mesh],
        instances: vec![Instance { mesh: 0, transform: IDENTITY }],
        materials: vec![material],
        ..Default::default()
    }
}

fn renderer() -> Renderer {
    let mut r = Renderer::new(None).expect("a device (lavapipe on CPU machines)");
    r.set_environment(&EnvironmentSource::Studio).unwrap();
    r
}

fn render(r: &Renderer, scene: &Scene, n: u32) -> Frame {
    render_with(r, scene, n, &r.compile_options(scene))
}

fn render_with(r: &Renderer, scene: &Scene, n: u32, options: &lacquer_compiler::CompileOptions) -> Frame {
    let compiled = lacquer_compiler::compile_scene(scene, options).unwrap();
    let gpu = r.upload_scene(scene, &compiled).unwrap();
    r.render_frame(&gpu, (96, 64), n, 8).unwrap()
}

fn mean(f: &Frame, x0: u32, x1: u32, y0: u32, y1: u32) -> [f32; 3] {
    let mut acc = [0.0f32; 3];
    let mut count = 0.0;
    for y in y0..y1 {
        for x in x0..x1 {
            let p = &f.rgba[((y * f.width + x) * 4) as usize..][..3];
            for c in 0..3 {
                acc[c] += p[c].to_f32();
            }
            count += 1.0;
        }
    }
    acc.map(|v| v / count)
}

#[test]
fn a_lit_sphere_is_finite_coloured_and_deterministic() {
    let r = renderer();
    let mut m = Material { name: "red".into(), ..Default::default() };
    m.layers[0].medium.albedo = Param::Constant([0.8, 0.1, 0.1]);
    m.layers[0].surface.roughness = Param::Constant(0.5);
    let s = scene(m);
    let a = render(&r, &s, 0);
    assert_eq!(a.invalid_texels(), 0);
    let centre = mean(&a, 40, 56, 24, 40);
    assert!(centre[0] > 2.0 * centre[1] && centre[0] > 0.05, "centre of a red sphere: {centre:?}");
    let b = render(&r, &s, 0);
    assert_eq!(a.rgba, b.rgba, "the same frame twice differs");
}

#[test]
fn a_subset_of_the_turntable_matches_the_full_run() {
    let r = renderer();
    let s = scene(Material { name: "white".into(), ..Default::default() });
    let compiled = lacquer_compiler::compile_scene(&s, &r.compile_options(&s)).unwrap();
    let gpu = r.upload_scene(&s, &compiled).unwrap();
    let mut full = Vec::new();
    r.render_turntable(&gpu, (64, 48), 6, 0..=5, |_, f| {
        full.push(f);
        Ok::<(), ()>(())
    })
    .unwrap();
    let mut part = Vec::new();
    r.render_turntable(&gpu, (64, 48), 6, 3..=4, |n, f| {
        part.push((n, f));
        Ok::<(), ()>(())
    })
    .unwrap();
    assert_eq!(part.len(), 2);
    for (n, f) in part {
        assert_eq!(f.rgba, full[n as usize].rgba, "frame {n}");
    }
}

#[test]
fn a_clearcoat_adds_a_sharp_highlight_over_a_rough_base() {
    let r = renderer();
    let mut base = Material { name: "rough".into(), ..Default::default() };
    base.layers[0].medium.albedo = Param::Constant([0.2, 0.2, 0.2]);
    base.layers[0].surface.roughness = Param::Constant(0.9);
    let mut coated = base.clone();
    coated.layers.insert(
        0,
        Layer {
            name: "clearcoat".into(),
            surface: Surface { roughness: Param::Constant(0.02), ..Default::default() },
            medium: Medium { albedo: Param::Constant([0.0; 3]), transmittance: Param::Constant(1.0), ..Default::default() },
            ..Default::default()
        },
    );
    let plain = render(&r, &scene(base), 0);
    let shiny = render(&r, &scene(coated), 0);
    let peak = |f: &Frame| f.rgba.chunks(4).map(|p| p[0].to_f32() + p[1].to_f32() + p[2].to_f32()).fold(0.0, f32::max);
    assert!(peak(&shiny) > 1.5 * peak(&plain), "coat peak {} vs base {}", peak(&shiny), peak(&plain));
}

#[test]
fn an_adapter_that_does_not_exist_is_a_clear_error() {
    let err = Renderer::new(Some("no-such-gpu-anywhere")).err().expect("no adapter matches").to_string();
    assert!(err.contains("no-such-gpu-anywhere") && err.contains("mesa-vulkan-drivers"), "{err}");
}

/// The directional light off: only the environment lights the scene.
fn unlit(mut s: Scene) -> Scene {
    s.lights = vec![Light::directional([0.0, -1.0, 0.0], [0.0; 3], 0.0)];
    s
}

/// Radiance range (min, max over RGB) of the sphere's pixels: those that differ from
/// the backdrop's alpha-free background are not distinguishable in a furnace, so every
/// pixel of the frame is checked.
fn range(f: &Frame) -> (f32, f32) {
    f.rgba
        .chunks(4)
        .flat_map(|p| p[..3].iter().map(|v| v.to_f32()))
        .fold((f32::MAX, f32::MIN), |(lo, hi), v| (lo.min(v), hi.max(v)))
}

/// A white metal (F0 = 1), a white dielectric (all energy the specular lobe leaves goes to
/// a white Lambertian) and the same under a full clearcoat, at `roughness`.
fn lossless_materials(roughness: f32) -> [Material; 3] {
    let mut metal = Material { name: "white metal".into(), ..Default::default() };
    metal.layers[0].medium.metalness = Param::Constant(1.0);
    metal.layers[0].surface.roughness = Param::Constant(roughness);
    let mut dielectric = Material { name: "white dielectric".into(), ..Default::default() };
    dielectric.layers[0].surface.roughness = Param::Constant(roughness);
    let mut coated = dielectric.clone();
    coated.name = "white dielectric under a clearcoat".into();
    coated.layers.insert(
        0,
        Layer {
            name: "clearcoat".into(),
            surface: Surface { roughness: Param::Constant(roughness), ..Default::default() },
            medium: Medium { albedo: Param::Constant([0.0; 3]), transmittance: Param::Constant(1.0), ..Default::default() },
            ..Default::default()
        },
    );
    [metal, dielectric, coated]
}

/// The README's bound: every pixel of every lossless material in [0.9995, 1.0] (on
/// lavapipe the lowest is 1 - 2^-11, one half-float step under 1).
const FURNACE: (f32, f32) = (0.9995, 1.0);

#[test]
fn white_furnace_lossless_materials_return_the_environment() {
    let mut r = Renderer::new(None).unwrap();
    r.set_environment(&EnvironmentSource::Uniform([1.0; 3])).unwrap();
    let mut worst = (f32::MAX, f32::MIN);
    for roughness in [0.0, 0.1, 0.25, 0.5, 0.75, 1.0] {
        for m in lossless_materials(roughness) {
            let name = m.name.clone();
            let f = render(&r, &unlit(scene(m)), 0);
            let (lo, hi) = range(&f);
            assert!(lo >= FURNACE.0 && hi <= FURNACE.1, "{name} at roughness {roughness}: radiance in [{lo}, {hi}]");
            worst = (worst.0.min(lo), worst.1.max(hi));
        }
    }
    eprintln!("white furnace: every pixel in [{}, {}]", worst.0, worst.1);
}

#[test]
fn without_multiple_scattering_compensation_the_white_furnace_fails() {
    let mut r = Renderer::new(None).unwrap();
    r.set_environment(&EnvironmentSource::Uniform([1.0; 3])).unwrap();
    let [metal, ..] = lossless_materials(0.1);
    let s = unlit(scene(metal));
    let options = lacquer_compiler::CompileOptions { multiple_scattering: false, ..r.compile_options(&s) };
    let (lo, hi) = range(&render_with(&r, &s, 0, &options));
    eprintln!("white metal at roughness 0.1 without compensation: [{lo}, {hi}]");
    // The README: white metal drops to 0.943 at roughness 0.1, under the furnace's bound.
    assert!(lo < FURNACE.0 && (lo - 0.943).abs() < 0.01, "white metal at roughness 0.1 without compensation: [{lo}, {hi}]");
    let (lo_on, _) = range(&render(&r, &s, 0));
    assert!(lo_on >= FURNACE.0, "with the compensation: {lo_on}");
}

#[test]
fn extreme_parameters_never_produce_nan_infinity_or_negative_values() {
    let r = renderer();
    for roughness in [0.0, 1e-6, 1.0] {
        for ior in [1.0, 1.0001, 3.0] {
            for metalness in [0.0, 1.0] {
                for density in [0.0, 1.0] {
                    let mut m = Material { name: "extreme".into(), alpha: AlphaMode::Blend, ..Default::default() };
                    let l = &mut m.layers[0];
                    l.surface.roughness = Param::Constant(roughness);
                    l.medium.specular.ior = ior;
                    l.medium.metalness = Param::Constant(metalness);
                    l.macro_.density = Param::Constant(density);
                    l.macro_.thickness = Param::Constant(1e6);
                    // Huge absorption, full transmission, films at both ends of the LUT.
                    l.medium.transmittance = Param::Constant(density);
                    l.medium.absorption = Absorption { color: [0.0, 1.0, 1e-9], distance: Some(1e-6) };
                    l.medium.scattering = Param::Constant(1e3);
                    l.thin_film = Some(ThinFilm {
                        intensity: Param::Constant(1.0),
                        thickness_max: if metalness > 0.5 { 2000.0 } else { 0.0 },
                        ..Default::default()
                    });
                    let f = render(&r, &scene(m), 1);
                    assert_eq!(
                        f.invalid_texels(),
                        0,
                        "roughness {roughness} ior {ior} metalness {metalness} density {density}"
                    );
                }
            }
        }
    }
}

/// A clear top layer of `thickness` over a white diffuse base.
fn glazed(thickness: f32, absorption: [f32; 3], scattering: f32) -> Material {
    let mut m = Material { name: format!("glazed {thickness}"), ..Default::default() };
    m.layers[0].surface.roughness = Param::Constant(0.03);
    m.layers[0].medium.specular.strength = Param::Constant(1.0);
    m.layers.insert(
        0,
        Layer {
            name: "glaze".into(),
            surface: Surface { roughness: Param::Constant(0.03), ..Default::default() },
            macro_: Macro { density: Param::Constant(1.0), thickness: Param::Constant(thickness) },
            medium: Medium {
                albedo: Param::Constant([0.0; 3]),
                transmittance: Param::Constant(1.0),
                absorption: Absorption { color: absorption, distance: Some(1.0) },
                scattering: Param::Constant(scattering),
                ..Default::default()
            },
            thin_film: None,
        },
    );
    m
}

#[test]
fn beer_lambert_absorption_darkens_and_tints_with_thickness() {
    let r = renderer();
    let centre = |m: Material| mean(&render(&r, &unlit(scene(m)), 0), 40, 56, 24, 40);
    let tint = [1.0, 0.3, 0.3];
    let thin = centre(glazed(0.0, tint, 0.0));
    let mid = centre(glazed(0.3, tint, 0.0));
    let thick = centre(glazed(1.0, tint, 0.0));
    // Red passes, green and blue are absorbed more the thicker the layer.
    assert!(thin[1] > mid[1] && mid[1] > thick[1], "green {thin:?} {mid:?} {thick:?}");
    assert!(thick[0] > 2.0 * thick[1], "red tint {thick:?}");
    let clear = centre(glazed(0.0, [1.0; 3], 0.0));
    for c in 0..3 {
        assert!((thin[c] - clear[c]).abs() < 1e-3, "a layer of thickness 0 absorbs nothing: {thin:?} vs {clear:?}");
    }
}

#[test]
fn medium_scattering_blurs_what_lies_below() {
    let r = renderer();
    // Sharpness: the brightest pixel of a mirror-like base under the studio's softboxes.
    let peak = |m: Material| {
        let mut s = scene(m);
        s.materials[0].layers[1].medium.metalness = Param::Constant(1.0);
        let f = render(&r, &unlit(s), 0);
        f.rgba.chunks(4).map(|p| p[0].to_f32()).fold(0.0, f32::max)
    };
    let clear = peak(glazed(0.5, [1.0; 3], 0.0));
    let scattering = peak(glazed(0.5, [1.0; 3], 1.0));
    assert!(scattering < 0.8 * clear, "peak through a scattering glaze {scattering} vs clear {clear}");
}

#[test]
fn sheen_lights_the_rim_and_gains_no_energy() {
    let mut velvet = Material { name: "velvet".into(), ..Default::default() };
    velvet.layers[0].medium.albedo = Param::Constant([0.05, 0.05, 0.05]);
    velvet.layers[0].medium.sheen = Sheen { color: Param::Constant([1.0; 3]), roughness: Param::Constant(0.5) };
    let mut bare = velvet.clone();
    bare.layers[0].medium.sheen = Sheen::default();
    let r = renderer();
    let a = render(&r, &unlit(scene(velvet.clone())), 0);
    let b = render(&r, &unlit(scene(bare)), 0);
    // Sheen is strongest at grazing angles: compare the sphere's rim with its centre.
    let gain = |x0, x1| {
        let (w, wo) = (mean(&a, x0, x1, 30, 34), mean(&b, x0, x1, 30, 34));
        w[0] - wo[0]
    };
    let (centre, frame) = (gain(46, 50), gain(0, 96));
    assert!(centre > 0.0, "sheen adds light: {centre}");
    let edge = (0..48u32)
        .find(|&x| {
            let (p, q) = (&a.rgba[((32 * a.width + x) * 4) as usize], &b.rgba[((32 * b.width + x) * 4) as usize]);
            p != q
        })
        .expect("sheen changes some pixel of the middle row");
    let rim = gain(edge, edge + 2);
    assert!(rim > centre, "sheen at the rim {rim} vs the centre {centre} (frame {frame})");

    let mut furnace = Renderer::new(None).unwrap();
    furnace.set_environment(&EnvironmentSource::Uniform([1.0; 3])).unwrap();
    velvet.layers[0].medium.albedo = Param::Constant([1.0; 3]);
    let (lo, hi) = range(&render(&furnace, &unlit(scene(velvet)), 0));
    assert!(hi <= 1.01, "white sheen over a white base reflects more than it receives: [{lo}, {hi}]");
}

fn dark_renderer() -> Renderer {
    let mut r = Renderer::new(None).unwrap();
    r.set_environment(&EnvironmentSource::Uniform([0.0; 3])).unwrap();
    r
}

fn point(position: [f32; 3], intensity: f32) -> Light {
    Light {
        name: "point".into(),
        kind: LightKind::Point,
        color: [1.0; 3],
        intensity,
        position,
        direction: [0.0, 0.0, -1.0],
        range: None,
    }
}

fn sum(f: &Frame) -> f32 {
    f.rgba.chunks(4).map(|p| p[0].to_f32() + p[1].to_f32() + p[2].to_f32()).sum()
}

#[test]
fn punctual_lights_add_up_loop_over_every_light_and_fall_off() {
    let r = dark_renderer();
    let mut m = Material { name: "grey".into(), ..Default::default() };
    m.layers[0].medium.albedo = Param::Constant([0.5; 3]);
    m.layers[0].surface.roughness = Param::Constant(0.6);
    let lit = |lights: Vec<Light>| {
        let mut s = scene(m.clone());
        s.lights = lights;
        render(&r, &s, 0)
    };
    let left = point([-3.0, 0.0, 1.0], 20.0);
    let right = point([3.0, 0.0, 1.0], 20.0);
    let (a, b, both) = (lit(vec![left.clone()]), lit(vec![right.clone()]), lit(vec![left.clone(), right.clone()]));
    let (sa, sb, sab) = (sum(&a), sum(&b), sum(&both));
    assert!(sa > 1.0 && sb > 1.0, "each light lights the sphere: {sa} {sb}");
    assert!((sab - (sa + sb)).abs() < 0.01 * sab, "two lights {sab} vs the sum of each {}", sa + sb);
    // The left light lights the left half.
    assert!(mean(&a, 30, 44, 24, 40)[0] > 2.0 * mean(&a, 52, 66, 24, 40)[0]);
    // Inverse square: twice as far, a quarter of the light (the sphere is small against 6 units).
    let far = lit(vec![point([-6.0, 0.0, 2.0], 20.0)]);
    let ratio = sum(&far) / sa;
    assert!(ratio > 0.15 && ratio < 0.35, "twice the distance gives {ratio} of the light");
    // A range that ends before the sphere: nothing.
    let mut short = left.clone();
    short.range = Some(1.0);
    assert_eq!(sum(&lit(vec![short])), 0.0);
}

#[test]
fn a_spot_light_lights_only_inside_its_cone() {
    let r = dark_renderer();
    let m = Material { name: "white".into(), ..Default::default() };
    let spot = |direction: [f32; 3]| Light {
        name: "spot".into(),
        kind: LightKind::Spot { inner_cone_angle: 0.1, outer_cone_angle: 0.3 },
        color: [1.0; 3],
        intensity: 50.0,
        position: [0.0, 0.0, 3.0],
        direction,
        range: None,
    };
    let mut s = scene(m);
    s.lights = vec![spot([0.0, 0.0, -1.0])];
    let at = render(&r, &s, 0);
    s.lights = vec![spot([0.0, 0.0, 1.0])];
    let away = render(&r, &s, 0);
    assert!(sum(&at) > 1.0, "a spot aimed at the sphere lights it");
    assert_eq!(sum(&away), 0.0, "a spot aimed away lights nothing");
}

/// Spread (standard deviation, pixels) of the highlight along x and y: pixels brighter
/// than half the peak, weighted by brightness.
fn highlight_spread(f: &Frame) -> (f32, f32) {
    let lum: Vec<f32> = f.rgba.chunks(4).map(|p| p[0].to_f32() + p[1].to_f32() + p[2].to_f32()).collect();
    let peak = lum.iter().cloned().fold(0.0, f32::max);
    let (mut w, mut mx, mut my, mut mxx, mut myy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (i, &l) in lum.iter().enumerate() {
        if l > 0.5 * peak {
            let (x, y) = ((i as u32 % f.width) as f32, (i as u32 / f.width) as f32);
            w += l;
            mx += l * x;
            my += l * y;
            mxx += l * x * x;
            myy += l * y * y;
        }
    }
    let (mx, my) = (mx / w, my / w);
    ((mxx / w - mx * mx).max(0.0).sqrt(), (myy / w - my * my).max(0.0).sqrt())
}

#[test]
fn anisotropy_stretches_the_highlight_along_its_direction() {
    let r = dark_renderer();
    let brushed = |rotation: f32| {
        let mut m = Material { name: "brushed".into(), ..Default::default() };
        m.layers[0].medium.metalness = Param::Constant(1.0);
        m.layers[0].surface.roughness = Param::Constant(0.3);
        m.layers[0].surface.anisotropy = Anisotropy { strength: Param::Constant(0.9), rotation, direction: None };
        let mut s = scene(m);
        s.lights = vec![point([0.0, 0.0, 4.0], 30.0)];
        render(&r, &s, 0)
    };
    let along = highlight_spread(&brushed(0.0));
    let across = highlight_spread(&brushed(std::f32::consts::FRAC_PI_2));
    let (ra, rb) = (along.0 / along.1, across.0 / across.1);
    assert!(ra > 1.5 * rb, "x/y spread of the highlight: rotation 0 {along:?}, rotation 90 degrees {across:?}");
    let mut furnace = Renderer::new(None).unwrap();
    furnace.set_environment(&EnvironmentSource::Uniform([1.0; 3])).unwrap();
    let mut m = Material { name: "white brushed".into(), ..Default::default() };
    m.layers[0].medium.metalness = Param::Constant(1.0);
    m.layers[0].surface.anisotropy = Anisotropy { strength: Param::Constant(1.0), rotation: 0.3, direction: None };
    let f = render(&furnace, &unlit(scene(m)), 0);
    let (lo, hi) = range(&f);
    assert!(f.invalid_texels() == 0 && hi <= 1.01, "anisotropic white metal in a furnace: [{lo}, {hi}]");
}

#[test]
fn a_thin_film_shifts_the_hue_with_its_thickness() {
    let r = renderer();
    let filmed = |thickness: f32, intensity: f32| {
        let mut m = Material { name: format!("film {thickness}"), ..Default::default() };
        m.layers[0].medium.albedo = Param::Constant([0.1; 3]);
        m.layers[0].surface.roughness = Param::Constant(0.2);
        m.layers[0].thin_film = Some(ThinFilm {
            intensity: Param::Constant(intensity),
            ior: 1.3,
            thickness_min: 0.0,
            thickness_max: thickness,
            thickness: None,
        });
        mean(&render(&r, &unlit(scene(m)), 0), 30, 66, 16, 48)
    };
    let bare = filmed(300.0, 0.0);
    let thin = filmed(300.0, 1.0);
    let thick = filmed(550.0, 1.0);
    let chroma = |c: [f32; 3]| {
        let m = (c[0] + c[1] + c[2]) / 3.0;
        [c[0] / m, c[1] / m, c[2] / m]
    };
    let (a, b, c) = (chroma(bare), chroma(thin), chroma(thick));
    let dist = |x: [f32; 3], y: [f32; 3]| ((x[0] - y[0]).powi(2) + (x[1] - y[1]).powi(2) + (x[2] - y[2]).powi(2)).sqrt();
    assert!(dist(a, b) > 0.05, "a 300 nm film tints the reflection: {bare:?} -> {thin:?}");
    assert!(dist(b, c) > 0.05, "300 and 550 nm films differ in hue: {thin:?} vs {thick:?}");
}

fn glass(absorption: [f32; 3]) -> Material {
    let mut m = Material { name: "glass".into(), ..Default::default() };
    let l = &mut m.layers[0];
    l.surface.roughness = Param::Constant(0.0);
    l.medium.transmittance = Param::Constant(1.0);
    l.macro_.thickness = Param::Constant(0.5);
    l.medium.absorption = Absorption { color: absorption, distance: Some(1.0) };
    m
}

#[test]
fn clear_glass_in_a_white_furnace_passes_what_it_does_not_reflect() {
    let mut furnace = Renderer::new(None).unwrap();
    furnace.set_environment(&EnvironmentSource::Uniform([1.0; 3])).unwrap();
    for path in [TransmissionPath::Blend, TransmissionPath::Refraction] {
        let m = Material { transmission: path, ..glass([1.0; 3]) };
        let (lo, hi) = range(&render(&furnace, &unlit(scene(m)), 0));
        assert!(lo >= 0.97 && hi <= 1.01, "clear glass ({path:?}) in a furnace: [{lo}, {hi}]");
    }
}

#[test]
fn coloured_glass_tints_what_lies_behind_through_dual_source_blending() {
    let mut furnace = Renderer::new(None).unwrap();
    furnace.set_environment(&EnvironmentSource::Uniform([1.0; 3])).unwrap();
    let m = Material { transmission: TransmissionPath::DualSource, ..glass([1.0, 0.2, 0.2]) };
    let options = furnace.compile_options(&scene(m.clone()));
    let centre = mean(&render(&furnace, &unlit(scene(m.clone())), 0), 44, 52, 28, 36);
    if options.dual_source_blending {
        assert_eq!(lacquer_compiler::blend_mode(&m, &options, true), lacquer_compiler::BlendMode::DualSource);
        assert!(centre[0] > 0.9 && centre[1] < 0.6 && centre[2] < 0.6, "red glass over white: {centre:?}");
    } else {
        // The scalar fallback can only darken.
        assert!((centre[0] - centre[1]).abs() < 0.02, "scalar transmission is grey: {centre:?}");
    }
}

/// A refracting glass sphere with an opaque red sphere behind it, lit by one light.
fn glass_before_red_sphere(ior: f32, scattering: f32) -> Scene {
    let mut m = glass([1.0; 3]);
    m.transmission = TransmissionPath::Refraction;
    m.layers[0].medium.specular.ior = ior;
    m.layers[0].medium.scattering = Param::Constant(scattering);
    let mut s = scene(m);
    // A second, opaque sphere behind the glass gives the refraction something close.
    let mut back = sphere(24, 12);
    back.material = Some(1);
    s.meshes.push(back);
    let mut t = IDENTITY;
    t[3] = [0.8, 0.3, -2.5, 1.0];
    s.instances.push(Instance { mesh: 1, transform: t });
    let mut red = Material { name: "red".into(), ..Default::default() };
    red.layers[0].medium.albedo = Param::Constant([0.9, 0.05, 0.05]);
    s.materials.push(red);
    s.lights = vec![point([2.0, 2.0, 0.0], 30.0)];
    s
}

#[test]
fn refraction_bends_and_scattering_blurs_the_scene_behind() {
    // Darkness and one light on the red sphere behind: what the glass shows is that sphere.
    let r = dark_renderer();
    let through = |ior: f32, scattering: f32| render(&r, &glass_before_red_sphere(ior, scattering), 0);
    let straight = through(1.0, 0.0);
    let bent = through(1.5, 0.0);
    let blurred = through(1.5, 2.0);
    let dump = |f: &Frame, name: &str| {
        let img = image::RgbImage::from_fn(f.width, f.height, |x, y| {
            let i = ((y * f.width + x) * 4) as usize;
            let c = |v: half::f16| (v.to_f32().clamp(0.0, 1.0).powf(1.0 / 2.2) * 255.0) as u8;
            image::Rgb([c(f.rgba[i]), c(f.rgba[i + 1]), c(f.rgba[i + 2])])
        });
        if std::env::var("LACQUER_DUMP").is_ok() {
            img.save(format!("/tmp/{name}.png")).unwrap();
        }
    };
    dump(&straight, "straight");
    dump(&bent, "bent");
    dump(&blurred, "blurred");
    assert_eq!(straight.invalid_texels() + bent.invalid_texels() + blurred.invalid_texels(), 0);
    let differ = straight.rgba.iter().zip(&bent.rgba).filter(|(a, b)| (a.to_f32() - b.to_f32()).abs() > 0.02).count();
    assert!(differ > 60, "IOR 1.5 moves what is seen through the glass: {differ} channels differ from IOR 1");
    // Blur: inside the glass (where refraction changed the picture), neighbouring
    // pixels differ less.
    let inside = |i: usize| (0..3).any(|c| (straight.rgba[i + c].to_f32() - bent.rgba[i + c].to_f32()).abs() > 0.02);
    let roughness = |f: &Frame| {
        let mut acc = 0.0;
        for y in 0..f.height {
            for x in 0..f.width - 1 {
                let i = ((y * f.width + x) * 4) as usize;
                if inside(i) && inside(i + 4) {
                    // Clamped: the light's highlight on the glass is the same in both.
                    acc += (f.rgba[i].to_f32().min(1.0) - f.rgba[i + 4].to_f32().min(1.0)).abs();
                }
            }
        }
        acc
    };
    assert!(roughness(&blurred) < 0.9 * roughness(&bent), "scattering {} vs clear {}", roughness(&blurred), roughness(&bent));
}

#[test]
fn diffuse_transmission_lets_light_from_behind_through() {
    let r = dark_renderer();
    let leaf = |dt: f32| {
        let mut m = Material { name: "leaf".into(), ..Default::default() };
        m.layers[0].medium.albedo = Param::Constant([0.8; 3]);
        m.layers[0].medium.diffuse_transmission = Param::Constant(dt);
        m.layers[0].medium.diffuse_transmission_color = Param::Constant([0.2, 1.0, 0.2]);
        let mut s = scene(m);
        // The camera looks down -Z at frame 0: this light shines towards it, from behind.
        s.lights = vec![Light::directional([0.0, 0.0, 1.0], [1.0; 3], 3.0)];
        // The BTDF alone: a closed sphere's back half shadows its front from a light
        // behind (a leaf, one sheet, does not shadow itself).
        let options = lacquer_compiler::CompileOptions { shadows: false, ..r.compile_options(&s) };
        mean(&render_with(&r, &s, 0, &options), 40, 56, 24, 40)
    };
    let (opaque, translucent) = (leaf(0.0), leaf(1.0));
    assert!(opaque[1] < 0.01, "no light reaches the front without transmission: {opaque:?}");
    assert!(translucent[1] > 0.1 && translucent[1] > 3.0 * translucent[0], "green light through: {translucent:?}");

    let mut furnace = Renderer::new(None).unwrap();
    furnace.set_environment(&EnvironmentSource::Uniform([1.0; 3])).unwrap();
    let mut white = Material { name: "white translucent".into(), ..Default::default() };
    white.layers[0].medium.diffuse_transmission = Param::Constant(0.5);
    let (lo, hi) = range(&render(&furnace, &unlit(scene(white)), 0));
    assert!(lo >= 0.97 && hi <= 1.01, "white diffuse transmission in a furnace: [{lo}, {hi}]");
}

/// A 6 x 5 grid of spheres, each its own mesh (`shared`: false) or all instances of one,
/// with the same materials: opaque, or glass that blends.
fn sphere_grid(shared: bool, material: Material) -> Scene {
    let mut s = scene(material);
    let mesh = s.meshes[0].clone();
    s.meshes.clear();
    s.instances.clear();
    for i in 0..30 {
        let mut t = IDENTITY;
        // Scaled and rotated, so that each instance's normal matrix matters.
        let (angle, scale) = (i as f32 * 0.4, 0.6 + (i % 3) as f32 * 0.2);
        t[0] = [scale * angle.cos(), 0.0, -scale * angle.sin(), 0.0];
        t[1] = [0.0, scale, 0.0, 0.0];
        t[2] = [scale * angle.sin(), 0.0, scale * angle.cos(), 0.0];
        t[3] = [(i % 6) as f32 * 2.5, (i / 6) as f32 * 2.5, 0.0, 1.0];
        if shared && i > 0 {
            s.instances.push(Instance { mesh: 0, transform: t });
        } else {
            s.meshes.push(mesh.clone());
            s.instances.push(Instance { mesh: s.meshes.len() - 1, transform: t });
        }
    }
    s
}

#[test]
fn instances_of_one_mesh_are_one_draw_and_the_same_picture_as_separate_meshes() {
    let r = renderer();
    let mut plastic = Material { name: "plastic".into(), ..Default::default() };
    plastic.layers[0].surface.roughness = Param::Constant(0.3);
    plastic.layers[0].medium.albedo = Param::Constant([0.8, 0.3, 0.1]);
    for (material, opaque) in [(plastic, true), (glass([0.2, 0.5, 0.9]), false)] {
        let frames: Vec<(usize, Frame)> = [false, true]
            .into_iter()
            .map(|shared| {
                let s = sphere_grid(shared, material.clone());
                let compiled = lacquer_compiler::compile_scene(&s, &r.compile_options(&s)).unwrap();
                let gpu = r.upload_scene(&s, &compiled).unwrap();
                (gpu.draw_count(), r.render_frame(&gpu, (96, 64), 1, 8).unwrap())
            })
            .collect();
        // Opaque instances of a mesh are one draw; blended ones one each, to be sorted.
        assert_eq!((frames[0].0, frames[1].0), (30, if opaque { 1 } else { 30 }));
        let (a, b) = (&frames[0].1, &frames[1].1);
        let lit = a.rgba.chunks(4).filter(|p| p[0].to_f32() > 0.02).count();
        assert!(lit > 500, "the grid is barely in the frame ({lit} pixels)");
        assert_eq!(a.rgba, b.rgba, "instanced draws differ from separate meshes (opaque: {opaque})");
    }
}

#[test]
fn a_later_scene_reuses_the_pipelines_an_earlier_one_built() {
    let r = renderer();
    let glass_scene = scene(glass([0.2, 0.5, 0.9]));
    let upload = |s: &Scene| {
        let compiled = lacquer_compiler::compile_scene(s, &r.compile_options(s)).unwrap();
        r.upload_scene(s, &compiled).unwrap()
    };
    // The glass's and the default material's (for meshes without one).
    let first = upload(&glass_scene);
    assert_eq!((first.pipeline_count, first.pipelines_built), (2, 2));
    // The default light casts shadows: the shadow pass's two pipelines, once.
    assert_eq!(first.shadow_pipelines_built, 2);
    let before = r.render_frame(&first, (96, 64), 0, 8).unwrap();
    drop(first);
    // Another asset with the same material (a batch's next one): nothing new to build.
    let again = upload(&glass_scene);
    assert_eq!((again.pipeline_count, again.pipelines_built), (2, 0));
    assert_eq!(again.shadow_pipelines_built, 0);
    assert_eq!(r.render_frame(&again, (96, 64), 0, 8).unwrap().rgba, before.rgba);
    // A different shader is built, the default material's is not; forgetting them
    // builds both of the glass scene's again.
    let mut sheen = Material::default();
    sheen.layers[0].medium.sheen = Sheen { color: Param::Constant([0.9; 3]), roughness: Param::Constant(0.5) };
    let other = upload(&scene(sheen));
    assert_eq!((other.pipeline_count, other.pipelines_built), (2, 1));
    assert_eq!(other.shadow_pipelines_built, 0);
    r.forget_pipelines();
    let rebuilt = upload(&glass_scene);
    assert_eq!((rebuilt.pipelines_built, rebuilt.shadow_pipelines_built), (2, 2));
}

#[test]
fn materials_that_differ_only_in_values_share_one_pipeline() {
    // 100 materials in 5 feature sets: plain, clearcoat, sheen, anisotropic, thin film.
    let r = renderer();
    let mut s = scene(Material::default());
    s.materials.clear();
    s.instances.clear();
    let base_mesh = s.meshes[0].clone();
    s.meshes.clear();
    for i in 0..100 {
        let v = (i / 5) as f32 / 20.0;
        let mut m = Material { name: format!("material {i}"), ..Default::default() };
        m.layers[0].surface.roughness = Param::Constant(0.1 + 0.8 * v);
        m.layers[0].medium.albedo = Param::Constant([v, 0.5, 1.0 - v]);
        match i % 5 {
            0 => {}
            1 => m.layers.insert(
                0,
                Layer {
                    name: "clearcoat".into(),
                    macro_: Macro { density: Param::Constant(0.2 + v * 0.5), ..Default::default() },
                    medium: Medium { transmittance: Param::Constant(1.0), ..Default::default() },
                    ..Default::default()
                },
            ),
            2 => {
                m.layers[0].medium.sheen =
                    Sheen { color: Param::Constant([0.5 + v * 0.4; 3]), roughness: Param::Constant(0.5) }
            }
            3 => {
                m.layers[0].surface.anisotropy =
                    Anisotropy { strength: Param::Constant(0.3 + v * 0.5), rotation: v, direction: None }
            }
            _ => {
                m.layers[0].thin_film =
                    Some(ThinFilm { intensity: Param::Constant(1.0), thickness_max: 200.0 + 400.0 * v, ..Default::default() })
            }
        }
        s.materials.push(m);
        let mut mesh = base_mesh.clone();
        mesh.material = Some(i);
        s.meshes.push(mesh);
        let mut t = IDENTITY;
        t[3] = [(i % 10) as f32 * 2.5, (i / 10) as f32 * 2.5, 0.0, 1.0];
        s.instances.push(Instance { mesh: i, transform: t });
    }
    let compiled = lacquer_compiler::compile_scene(&s, &r.compile_options(&s)).unwrap();
    let gpu = r.upload_scene(&s, &compiled).unwrap();
    // Plus the default material's (for meshes without one): a dielectric of roughness 1,
    // whose direct specular takes the closed form (rough-bottom-no-specular).
    assert_eq!(gpu.pipeline_count, 6);
    assert!(compiled.materials[100].passes.contains(&"rough-bottom-no-specular"));
    let variants: std::collections::BTreeSet<u64> = compiled.materials[..100].iter().map(|c| c.variant).collect();
    assert_eq!(variants.len(), 5);
    let f = r.render_frame(&gpu, (96, 64), 0, 8).unwrap();
    assert_eq!(f.invalid_texels(), 0);
}

#[test]
fn a_full_screen_timing_frame_is_the_same_picture_at_one_sample_as_at_four() {
    // A quad over the whole frame has no edge to multisample: the timing's single-sampled
    // frame shades what the multisampled one does, for an opaque and a refracting material.
    let r = renderer();
    let mut refracting = glass([0.9, 0.6, 0.4]);
    refracting.transmission = TransmissionPath::Refraction;
    refracting.layers[0].medium.scattering = Param::Constant(0.5);
    let mut s = scene(Material { name: "rough red".into(), ..Default::default() });
    s.materials[0].layers[0].medium.albedo = Param::Constant([0.8, 0.1, 0.1]);
    s.materials[0].layers[0].surface.roughness = Param::Constant(0.4);
    s.materials.push(refracting);
    let options = r.compile_options(&s);
    for material in [0, 1] {
        let mut frames = Vec::new();
        for samples in [1, 4] {
            let compiled = lacquer_compiler::compile_scene(
                &s,
                &lacquer_compiler::CompileOptions { multisampled: samples > 1, ..options },
            )
            .unwrap();
            let gpu = r.fullscreen_scene(&s, &compiled, Some(material), samples).unwrap();
            frames.push(r.render_frame(&gpu, (64, 48), 0, 1).unwrap());
        }
        let worst =
            frames[0].rgba.iter().zip(&frames[1].rgba).map(|(a, b)| (a.to_f32() - b.to_f32()).abs()).fold(0.0, f32::max);
        assert_eq!(frames[0].invalid_texels(), 0);
        assert!(mean(&frames[0], 0, 64, 0, 48).iter().sum::<f32>() > 0.05, "material {material} shades the frame");
        assert!(worst < 2e-3, "material {material}: 1 and 4 samples differ by up to {worst}");
    }
    // Shaders compiled for the other sample count are refused, naming the material.
    let multisampled = lacquer_compiler::compile_scene(&s, &options).unwrap();
    let err =
        r.fullscreen_scene(&s, &multisampled, Some(1), 1).err().expect("a multisampled shader on a single-sampled frame");
    assert!(err.to_string().contains("compiled for a multisampled target"), "{err}");
    assert!(r.fullscreen_scene(&s, &multisampled, Some(1), 3).is_err(), "3 samples per pixel");
}

#[test]
fn a_refracting_scene_renders_alike_at_one_sample_and_at_four() {
    // At one sample the opaque scene is drawn into the frame and copied for refraction;
    // at four it is resolved into the copy. Only edges may differ.
    let r = dark_renderer();
    let s = glass_before_red_sphere(1.5, 0.3);
    let frames: Vec<Frame> = [1, 4]
        .into_iter()
        .map(|samples| {
            let options = lacquer_compiler::CompileOptions { multisampled: samples > 1, ..r.compile_options(&s) };
            let compiled = lacquer_compiler::compile_scene(&s, &options).unwrap();
            let gpu = r.upload_scene_for(&s, &compiled, samples, Default::default()).unwrap();
            r.render_frame(&gpu, (96, 64), 0, 8).unwrap()
        })
        .collect();
    let (one, four) = (&frames[0], &frames[1]);
    assert_eq!(one.invalid_texels(), 0);
    // The red sphere seen through the glass agrees, and the sphere is there at one sample.
    let (a, b) = (mean(one, 48, 56, 16, 24), mean(four, 48, 56, 16, 24));
    assert!(a[0] > 0.5 && a[0] > 4.0 * a[1], "the red sphere shows through the glass at one sample: {a:?}");
    assert!((0..3).all(|c| (a[c] - b[c]).abs() < 0.01 + 0.05 * b[c]), "seen through the glass: {a:?} at 1 sample, {b:?} at 4");
    // Clamped: the glass's near-delta highlight of the point light is one pixel in the
    // thousands, and the two frames give it differently.
    let close =
        |p: &[half::f16], q: &[half::f16]| (0..3).all(|c| (p[c].to_f32().min(1.0) - q[c].to_f32().min(1.0)).abs() <= 0.05);
    let differ = one.rgba.chunks(4).zip(four.rgba.chunks(4)).filter(|(p, q)| !close(p, q)).count();
    assert!(differ * 100 < 96 * 64 * 8, "{differ} of {} pixels differ (more than the edges)", 96 * 64);
}

#[test]
fn aovs_render_only_when_asked_for_and_give_the_nearest_surface() {
    let mut r = renderer();
    let mut s = scene(Material { name: "white".into(), ..Default::default() });
    // Finely tessellated, so that the mesh is the unit sphere to 5e-4.
    s.meshes[0] = Mesh { material: Some(0), ..sphere(192, 96) };
    // 100 pixels: rows of the read-back are padded (400 and 800 bytes are not 256-aligned).
    let size = (100, 64);
    let frame = |r: &Renderer| {
        let compiled = lacquer_compiler::compile_scene(&s, &r.compile_options(&s)).unwrap();
        r.render_frame(&r.upload_scene(&s, &compiled).unwrap(), size, 0, 8).unwrap()
    };
    let plain = frame(&r);
    assert!(plain.aovs.normal.is_none() && plain.aovs.depth.is_none(), "AOVs nobody asked for");
    if r.has_timestamps() {
        let passes = r.take_pass_times();
        assert!(!passes.is_empty() && passes.iter().all(|p| p.pass != "aov"), "an AOV pass nobody asked for ran: {passes:?}");
    }

    r.set_aovs(lacquer_renderer::Aovs { normal: true, depth: true });
    let f = frame(&r);
    assert_eq!(f.rgba, plain.rgba, "asking for AOVs changed the beauty");
    if r.has_timestamps() {
        assert!(r.take_pass_times().iter().any(|p| p.pass == "aov"), "the AOV pass is not in the render statistics");
    }
    let (normal, depth) = (f.aovs.normal.as_ref().unwrap(), f.aovs.depth.as_ref().unwrap());
    assert_eq!((normal.len(), depth.len()), (100 * 64 * 4, 100 * 64));
    let view = lacquer_renderer::turntable_view(s.bounds().unwrap(), 0, 8, 100.0 / 64.0);
    let (camera, inverse) = (view.position, view.view_proj.inverse());
    let forward = -camera.normalize();
    // Each pixel against the ray through its centre hitting the unit sphere: Z is the
    // distance along the view axis (not along the ray), N the sphere's normal there.
    let mut checked = 0;
    for (x, y) in [(50, 32), (58, 36), (41, 25), (62, 30)] {
        let ndc = glam::Vec2::new((x as f32 + 0.5) / 50.0 - 1.0, 1.0 - (y as f32 + 0.5) / 32.0);
        let far = inverse.project_point3(ndc.extend(1.0));
        let d = (far - camera).normalize();
        let (b, c) = (camera.dot(d), camera.length_squared() - 1.0);
        let t = -b - (b * b - c).sqrt();
        let hit = camera + t * d;
        let expected = (hit - camera).dot(forward);
        let i = (y * 100 + x) as usize;
        assert!((depth[i] - expected).abs() < 2e-3, "pixel ({x}, {y}): Z {} for {expected} (along the ray {t})", depth[i]);
        let n = glam::Vec3::new(normal[i * 4].to_f32(), normal[i * 4 + 1].to_f32(), normal[i * 4 + 2].to_f32());
        assert!(n.dot(hit) > 0.995 && normal[i * 4 + 3].to_f32() == 1.0, "pixel ({x}, {y}): N {n} for {hit}");
        checked += usize::from(t - expected > 0.01);
    }
    assert!(checked >= 2, "the pixels do not tell distance along the view axis from distance along the ray");
    // A corner sees nothing: infinitely far, no normal.
    assert!(depth[0].is_infinite() && normal[3].to_f32() == 0.0, "corner: depth {} alpha {}", depth[0], normal[3]);
    let hits = depth.iter().filter(|d| d.is_finite()).count();
    let covered = normal.chunks(4).filter(|p| p[3].to_f32() == 1.0).count();
    assert!(hits > 500 && hits == covered, "depth ({hits} hits) and normal ({covered}) disagree on what is hit");
}

/// Two spheres of one material whose albedo reads a 2x1 texture (black | white) through
/// `uv_set`: every vertex's TEXCOORD_0 and _2 land on the black texel, TEXCOORD_3 on the
/// white one. The left sphere has a red COLOR_0, the right none.
fn vertex_colour_and_uv_set_scene(uv_set: u32) -> Scene {
    let mut m = Material { name: "textured".into(), ..Default::default() };
    m.layers[0].medium.albedo =
        Param::Texture(TextureBinding { texture: 0, channels: Channels::Rgb, factor: [1.0; 3], uv_set, uv_transform: None });
    let nearest = Sampler { mag_filter: Filter::Nearest, min_filter: Filter::Nearest, mipmaps: false, ..Default::default() };
    let info = TextureInfo {
        name: "black | white".into(),
        source: "test".into(),
        width: 2,
        height: 1,
        color_space: ColorSpace::Linear,
        sampler: nearest,
        stats: None,
    };
    let mut base = sphere(48, 24);
    base.material = Some(0);
    let n = base.positions.len();
    base.uv0 = vec![[0.25, 0.5]; n];
    base.extra_uvs = vec![vec![[0.25, 0.5]; n], vec![[0.75, 0.5]; n]];
    let coloured = Mesh { colors: Some(vec![[1.0, 0.0, 0.0, 1.0]; n]), ..base.clone() };
    let at = |x: f32| {
        let mut t = IDENTITY;
        t[3] = [x, 0.0, 0.0, 1.0];
        t
    };
    Scene {
        source: "vertex colours and UV sets".into(),
        meshes: vec![coloured, base],
        instances: vec![Instance { mesh: 0, transform: at(-1.2) }, Instance { mesh: 1, transform: at(1.2) }],
        materials: vec![m],
        textures: vec![Texture { info, pixels: vec![[0.0, 0.0, 0.0, 1.0], [1.0, 1.0, 1.0, 1.0]].into() }],
        ..Default::default()
    }
}

#[test]
fn color_0_multiplies_the_base_colour_and_texcoord_3_is_its_own_set() {
    let r = renderer();
    let s = vertex_colour_and_uv_set_scene(3);
    let compiled = lacquer_compiler::compile_scene(&s, &r.compile_options(&s)).unwrap();
    // The material on a coloured mesh and on a plain one: two variants, only one with
    // the vertex colour in its shader.
    assert_eq!(compiled.vertex_colored, vec![(0, 2)]);
    let (plain, tinted) = (&compiled.materials[0], &compiled.materials[2]);
    assert!(tinted.features.vertex_color && !plain.features.vertex_color);
    assert!(tinted.wgsl.contains("in.color.rgb") && !plain.wgsl.contains("in.color"));
    assert_ne!(plain.variant, tinted.variant);
    assert!(plain.wgsl.contains("in.uv3"), "the binding reads TEXCOORD_3");
    let gpu = r.upload_scene(&s, &compiled).unwrap();
    let f = r.render_frame(&gpu, (96, 64), 0, 8).unwrap();
    // Frame 0 looks down -Z: the coloured sphere (x < 0) is on the left.
    let (left, right) = (mean(&f, 8, 40, 20, 44), mean(&f, 56, 88, 20, 44));
    assert!(left[0] > 3.0 * left[1] && left[0] > 3.0 * left[2], "the red COLOR_0 sphere: {left:?}");
    // The plain one keeps the studio's own (slightly warm) white.
    assert!(right[0] < 1.15 * right[1] && right[0] < 1.2 * right[2], "the sphere without COLOR_0: {right:?}");
    // Read through TEXCOORD_2 (the black texel) the same sphere is far darker.
    let dark = mean(&render(&r, &vertex_colour_and_uv_set_scene(2), 0), 56, 88, 20, 44);
    assert!(right[1] > 3.0 * dark[1], "TEXCOORD_3 {right:?} against TEXCOORD_2 {dark:?}");
}

/// A unit sphere over a 10 x 10 floor at y = -1, lit by `light` alone, in the dark.
fn sphere_over_floor(light: Light) -> Scene {
    let mut s = scene(Material { name: "white".into(), ..Default::default() });
    s.meshes.push(Mesh {
        name: "floor".into(),
        positions: vec![[-5.0, -1.0, -5.0], [-5.0, -1.0, 5.0], [5.0, -1.0, 5.0], [5.0, -1.0, -5.0]],
        normals: vec![[0.0, 1.0, 0.0]; 4],
        uv0: vec![[0.0; 2]; 4],
        indices: vec![0, 1, 2, 0, 2, 3],
        material: Some(1),
        ..Default::default()
    });
    s.instances.push(Instance { mesh: 1, transform: IDENTITY });
    s.materials.push(Material { name: "floor".into(), double_sided: true, ..Default::default() });
    s.lights = vec![light];
    s
}

/// Does the segment from `p` to `light` (a point, or a direction for a light at infinity)
/// meet the unit sphere at the origin?
fn sphere_between(p: glam::Vec3, light: glam::Vec3, at_infinity: bool) -> bool {
    let (dir, reach) = if at_infinity { (light, f32::INFINITY) } else { ((light - p).normalize(), (light - p).length()) };
    let t = -p.dot(dir);
    t > 0.0 && t < reach && (p + dir * t).length() < 1.0
}

/// Shadows of directional and spot lights: seen from straight above, the floor is dark
/// where the way to the light meets the sphere, to within half a pixel for the directional
/// light and 1.5 for the spot light (the analytic shadow; where the spot's light grazes the
/// floor 8 units away, a texel of its map covers 1.4 pixels of floor); for the
/// directional light 60 degrees from straight down the shadow is an ellipse of
/// semi-axes 2 and 1 whose centre lies 1.73 from the sphere's), lit as without shadows
/// everywhere else (no surface shadows itself, the sphere's lit side included); a scene
/// whose only light is a point light draws no shadow map.
#[test]
fn directional_and_spot_lights_cast_the_analytic_shadow_and_nothing_shadows_itself() {
    let r = dark_renderer();
    let size = 128u32;
    let (s60, c60) = (60f32.to_radians().sin(), 60f32.to_radians().cos());
    let spot_at = glam::Vec3::new(-3.0, 2.0, 0.5);
    let spot = Light {
        name: "spot".into(),
        kind: LightKind::Spot { inner_cone_angle: 0.6, outer_cone_angle: 0.8 },
        color: [1.0; 3],
        intensity: 40.0,
        position: spot_at.to_array(),
        direction: (glam::Vec3::new(1.5, -1.0, 0.0) - spot_at).normalize().to_array(),
        range: None,
    };
    let cases = [
        ("directional", Light::directional([s60, -c60, 0.0], [1.0; 3], 3.0), glam::Vec3::new(-s60, c60, 0.0), true, 0.5),
        ("spot", spot, spot_at, false, 1.5),
    ];
    for (name, light, towards, at_infinity, margin) in cases {
        let s = sphere_over_floor(light);
        assert!(r.compile_options(&s).shadows, "{name}: the scene asks for shadows");
        let frame = |shadows: bool| {
            let options = lacquer_compiler::CompileOptions { shadows, ..r.compile_options(&s) };
            let compiled = lacquer_compiler::compile_scene(&s, &options).unwrap();
            let mut gpu = r.upload_scene(&s, &compiled).unwrap();
            gpu.set_shot(lacquer_schema::camera::Shot::Ortho(lacquer_schema::camera::Axis::PosY));
            r.take_pass_times();
            let f = r.render_frame(&gpu, (size, size), 0, 1).unwrap();
            let passes: Vec<&str> = r.take_pass_times().iter().map(|p| p.pass).collect();
            if r.has_timestamps() {
                assert_eq!(passes.contains(&"shadow"), shadows, "{name}: passes {passes:?}");
            }
            f
        };
        let (on, off) = (frame(true), frame(false));
        let inverse = on.view.view_proj.inverse();
        let world = |px: f32, py: f32| {
            let ndc = glam::Vec3::new(px / size as f32 * 2.0 - 1.0, 1.0 - py / size as f32 * 2.0, 0.5);
            inverse.project_point3(ndc)
        };
        let (mut shadowed, mut dark, mut lit, mut wrong) = (0, 0, 0, Vec::new());
        for py in 0..size {
            for px in 0..size {
                let (x, y) = (px as f32, py as f32);
                // Pixels more than `margin` pixels from the analytic edge (the corners of
                // the pixel grown by the margin agree), off the sphere (seen from above it
                // hides its own bottom and what lies under it), lit without shadows.
                let (x0, y0, x1, y1) = (x - margin, y - margin, x + 1.0 + margin, y + 1.0 + margin);
                let corners = [(x0, y0), (x1, y0), (x0, y1), (x1, y1)].map(|(a, b)| world(a, b));
                if corners.iter().any(|c| c.x * c.x + c.z * c.z < 1.05) {
                    continue;
                }
                let inside = corners.map(|c| sphere_between(glam::Vec3::new(c.x, -1.0, c.z), towards, at_infinity));
                let i = ((py * size + px) * 4) as usize;
                let (a, b) = (on.rgba[i].to_f32(), off.rgba[i].to_f32());
                if inside.iter().any(|&v| v != inside[0]) || b < 0.05 {
                    continue;
                }
                if inside[0] {
                    shadowed += 1;
                    if a < 0.01 * b {
                        dark += 1;
                    } else {
                        wrong.push((px, py, a, b));
                    }
                } else {
                    lit += 1;
                    if (a - b).abs() > 0.01 * b {
                        wrong.push((px, py, a, b));
                    }
                }
            }
        }
        assert!(shadowed > 300, "{name}: {shadowed} floor pixels in the analytic shadow");
        assert!(lit > 2000, "{name}: {lit} lit floor pixels");
        assert!(
            wrong.is_empty(),
            "{name}: {} of {} pixels disagree with the analytic shadow (x, y, with, without): {:?}",
            wrong.len(),
            shadowed + lit,
            &wrong[..wrong.len().min(8)]
        );
        assert_eq!(dark, shadowed);
        // The sphere's top, lit at N.L > 0.2, is lit as without shadows.
        let mut top = 0;
        for py in 0..size {
            for px in 0..size {
                let c = world(px as f32 + 0.5, py as f32 + 0.5);
                let r2 = c.x * c.x + c.z * c.z;
                if r2 > 0.9 {
                    continue;
                }
                let n = glam::Vec3::new(c.x, (1.0 - r2).sqrt(), c.z);
                let l = if at_infinity { towards } else { (towards - n).normalize() };
                let i = ((py * size + px) * 4) as usize;
                let (a, b) = (on.rgba[i].to_f32(), off.rgba[i].to_f32());
                if n.dot(l) > 0.2 && b > 0.05 {
                    assert!((a - b).abs() <= 0.01 * b, "{name}: the sphere shadows itself at ({px}, {py}): {a} against {b}");
                    top += 1;
                }
            }
        }
        assert!(top > 150, "{name}: {top} pixels of the sphere's lit top");
    }
    let point_lit = sphere_over_floor(point([0.0, 4.0, 0.0], 50.0));
    assert!(!r.compile_options(&point_lit).shadows, "a point light alone casts no shadow here");
    // More casting lights than the map has layers: the strongest four cast, in four passes
    // (those between the first and the last without timestamps), and the frame renders.
    let mut many = sphere_over_floor(point([0.0, 4.0, 0.0], 50.0));
    many.lights = (0..5).map(|k| Light::directional([0.1 * k as f32, -1.0, 0.2], [1.0; 3], 0.5)).collect();
    let f = render(&r, &many, 0);
    assert_eq!(f.invalid_texels(), 0);
    assert!(sum(&f) > 1.0);
}

/// A leaf (one double-sided sheet with diffuse transmission) lit from behind casts its
/// shadow on nothing but what lies behind it: its own lit front is the same with
/// shadows as without.
#[test]
fn a_sheet_lit_from_behind_does_not_shadow_itself() {
    let r = dark_renderer();
    let mut m = Material { name: "leaf".into(), double_sided: true, ..Default::default() };
    m.layers[0].medium.diffuse_transmission = Param::Constant(1.0);
    let leaf = Mesh {
        name: "leaf".into(),
        positions: vec![[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]],
        normals: vec![[0.0, 0.0, 1.0]; 4],
        uv0: vec![[0.0; 2]; 4],
        indices: vec![0, 1, 2, 0, 2, 3],
        material: Some(0),
        ..Default::default()
    };
    let s = Scene {
        source: "leaf".into(),
        meshes: vec![leaf],
        instances: vec![Instance { mesh: 0, transform: IDENTITY }],
        materials: vec![m],
        // From behind and a little above, towards the camera on +Z.
        lights: vec![Light::directional([0.0, -0.3, 1.0], [1.0; 3], 3.0)],
        ..Default::default()
    };
    let front = |shadows: bool| {
        let options = lacquer_compiler::CompileOptions { shadows, ..r.compile_options(&s) };
        mean(&render_with(&r, &s, 0, &options), 36, 60, 20, 44)
    };
    let (with, without) = (front(true), front(false));
    assert!(without[0] > 0.05, "light through the leaf: {without:?}");
    assert!((with[0] - without[0]).abs() <= 0.01 * without[0], "with shadows {with:?}, without {without:?}");
}
