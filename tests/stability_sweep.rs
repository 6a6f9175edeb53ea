//! The numerical-stability sweep through both renderers: extreme parameters (roughness
//! 0 and 1, IOR 1 and 3, density 0 and 1, thickness 0 and 10^6, absorption distance
//! tiny and huge, 8 stacked layers, all of them at once), each on a sphere (grazing
//! angles at its rim) under the studio and the default light, rendered by the real-time
//! path and by the reference: no NaN, infinity or negative pixel in either, and the
//! real-time error against the reference reported per case, the worst first.

use lacquer_renderer::{Background, EnvironmentSource, Renderer};
use lacquer_schema::camera::turntable_view;
use lacquer_schema::*;

fn sphere() -> Mesh {
    let (rings, segments) = (24u32, 48u32);
    let mut m = Mesh { name: "sphere".into(), material: Some(0), ..Default::default() };
    for r in 0..=rings {
        let theta = std::f32::consts::PI * r as f32 / rings as f32;
        for s in 0..=segments {
            let phi = std::f32::consts::TAU * s as f32 / segments as f32;
            let n = [theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin()];
            m.positions.push(n);
            m.normals.push(n);
            m.uv0.push([s as f32 / segments as f32, r as f32 / rings as f32]);
        }
    }
    for r in 0..rings {
        for s in 0..segments {
            let a = r * (segments + 1) + s;
            let b = a + segments + 1;
            m.indices.extend([a, a + 1, b, a + 1, b + 1, b]);
        }
    }
    m
}

fn with(f: impl FnOnce(&mut Layer)) -> Layer {
    let mut l = Layer::default();
    l.medium.albedo = Param::Constant([0.7, 0.5, 0.3]);
    l.surface.roughness = Param::Constant(0.5);
    f(&mut l);
    l
}

fn cases() -> Vec<(&'static str, Vec<Layer>)> {
    let glassy = |l: &mut Layer| {
        l.medium.transmittance = Param::Constant(1.0);
        l.surface.roughness = Param::Constant(0.1);
    };
    let coat = |f: &dyn Fn(&mut Layer)| {
        let mut c = Layer { name: "coat".into(), ..Default::default() };
        c.medium.transmittance = Param::Constant(1.0);
        c.surface.roughness = Param::Constant(0.1);
        f(&mut c);
        c
    };
    let extreme = |l: &mut Layer| {
        l.surface.roughness = Param::Constant(0.0);
        l.medium.specular.ior = 3.0;
        l.macro_.density = Param::Constant(0.0);
        l.macro_.thickness = Param::Constant(1e6);
        l.medium.absorption = Absorption { color: [0.5, 0.6, 0.7], distance: Some(1e-6) };
    };
    vec![
        ("roughness 0", vec![with(|l| l.surface.roughness = Param::Constant(0.0))]),
        ("roughness 1", vec![with(|l| l.surface.roughness = Param::Constant(1.0))]),
        (
            "metal roughness 0",
            vec![with(|l| {
                l.surface.roughness = Param::Constant(0.0);
                l.medium.metalness = Param::Constant(1.0);
            })],
        ),
        ("IOR 1", vec![with(|l| l.medium.specular.ior = 1.0)]),
        ("IOR 3", vec![with(|l| l.medium.specular.ior = 3.0)]),
        ("coat density 0", vec![coat(&|c| c.macro_.density = Param::Constant(0.0)), with(|_| {})]),
        ("coat density 1 thickness 1", vec![coat(&|c| c.macro_.thickness = Param::Constant(1.0)), with(|_| {})]),
        ("coat thickness 0", vec![coat(&|c| c.macro_.thickness = Param::Constant(0.0)), with(|_| {})]),
        (
            "coat thickness 1e6, absorbing",
            vec![
                coat(&|c| {
                    c.macro_.thickness = Param::Constant(1e6);
                    c.medium.absorption = Absorption { color: [0.9, 0.8, 0.7], distance: Some(1.0) };
                }),
                with(|_| {}),
            ],
        ),
        (
            "coat absorption distance 1e-6",
            vec![
                coat(&|c| {
                    c.macro_.thickness = Param::Constant(0.01);
                    c.medium.absorption = Absorption { color: [0.5, 0.5, 0.5], distance: Some(1e-6) };
                }),
                with(|_| {}),
            ],
        ),
        (
            "coat absorption distance 1e6",
            vec![
                coat(&|c| {
                    c.macro_.thickness = Param::Constant(0.01);
                    c.medium.absorption = Absorption { color: [0.5, 0.5, 0.5], distance: Some(1e6) };
                }),
                with(|_| {}),
            ],
        ),
        (
            "glass IOR 3",
            vec![with(|l| {
                glassy(l);
                l.medium.specular.ior = 3.0;
            })],
        ),
        (
            "glass IOR 1",
            vec![with(|l| {
                glassy(l);
                l.medium.specular.ior = 1.0;
            })],
        ),
        (
            "8 stacked layers",
            (0..8)
                .map(|i| if i < 7 { coat(&|c| c.surface.roughness = Param::Constant(0.1 * i as f32)) } else { with(|_| {}) })
                .collect(),
        ),
        (
            "all extremes at once",
            (0..8)
                .map(|i| {
                    if i < 7 {
                        coat(&|c| extreme(c))
                    } else {
                        with(|l| {
                            extreme(l);
                            l.macro_.density = Param::Constant(1.0);
                        })
                    }
                })
                .collect(),
        ),
    ]
}

const SIZE: u32 = 32;

#[test]
fn extreme_parameters_stay_finite_in_both_renderers() {
    let mut renderer = Renderer::new(None).expect("a device (lavapipe on CPU machines)");
    renderer.set_environment(&EnvironmentSource::Studio).unwrap();
    renderer.set_background(Background::Environment);
    let env = EnvironmentSource::Studio.equirect();
    let mut report = Vec::new();
    let mut invalid = Vec::new();
    for (name, layers) in cases() {
        let material = Material { name: name.into(), layers, ..Default::default() };
        let scene = Scene {
            source: name.into(),
            meshes: vec![sphere()],
            instances: vec![Instance { mesh: 0, transform: IDENTITY }],
            materials: vec![material],
            ..Default::default()
        };
        let compiled = lacquer_compiler::compile_scene(&scene, &renderer.compile_options(&scene)).unwrap();
        let gpu = renderer.upload_scene(&scene, &compiled).unwrap();
        let frame = renderer.render_frame(&gpu, (SIZE, SIZE), 0, 8).unwrap();
        if frame.invalid_texels() > 0 {
            invalid.push(format!("real-time `{name}`: {} texels", frame.invalid_texels()));
        }
        let view = turntable_view(scene.bounds().unwrap(), 0, 8, 1.0);
        let settings = lacquer_reference::Settings { spp: 16, noise: None, seed: 3, inter_object: true };
        let image = lacquer_reference::render(
            &scene,
            &scene.lights_or_default(true),
            &env,
            &view,
            (SIZE, SIZE),
            &settings,
            &mut |_, _| {},
        )
        .unwrap_or_else(|e| panic!("reference `{name}`: {e}"));
        let bad = image.rgb.iter().filter(|p| p.iter().any(|v| !v.is_finite() || *v < 0.0)).count();
        if bad > 0 {
            invalid.push(format!("reference `{name}`: {bad} pixels"));
        }
        // Mean absolute difference of the display values over the sphere's pixels.
        let (mut sum, mut count) = (0.0f32, 0);
        for (i, p) in image.rgb.iter().enumerate() {
            if image.coverage[i] < 1.0 {
                continue;
            }
            for (c, &reference) in p.iter().enumerate() {
                let rt = frame.rgba[i * 4 + c].to_f32();
                sum += (lacquer_reference::display(rt) - lacquer_reference::display(reference)).abs();
            }
            count += 3;
        }
        report.push((sum / count.max(1) as f32, name));
    }
    report.sort_by(|a, b| b.0.total_cmp(&a.0));
    eprintln!("real-time against the reference (16 spp), mean display error over the sphere, worst first:");
    for (e, name) in &report {
        eprintln!("  {e:.4}  {name}");
    }
    assert!(invalid.is_empty(), "NaN, infinity or negative: {invalid:?}");
    assert_eq!(report.len(), cases().len());
}
