//! The normal AOV is the shading normal: a sample's normal map bends it.

use lacquer_renderer::{Aovs, EnvironmentSource, Renderer};

#[test]
fn the_normal_aov_follows_the_normal_map() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("samples/textured_normal.glb");
    let mapped = lacquer_importer::load(&path, &Default::default()).unwrap();
    assert!(
        mapped.materials.iter().any(|m| m.layers.iter().any(|l| l.surface.normal.is_some())),
        "the sample has a normal map"
    );
    let mut flat = mapped.clone();
    for l in flat.materials.iter_mut().flat_map(|m| m.layers.iter_mut()) {
        l.surface.normal = None;
    }
    let mut r = Renderer::new(None).unwrap();
    r.set_environment(&EnvironmentSource::Studio).unwrap();
    r.set_aovs(Aovs { normal: true, depth: false });
    let normals = |scene: &lacquer_schema::Scene| {
        let compiled = lacquer_compiler::compile_scene(scene, &r.compile_options(scene)).unwrap();
        let frame = r.render_frame(&r.upload_scene(scene, &compiled).unwrap(), (64, 64), 0, 1).unwrap();
        let n = frame.aovs.normal.unwrap();
        n.chunks(4).map(|p| glam::Vec4::new(p[0].to_f32(), p[1].to_f32(), p[2].to_f32(), p[3].to_f32())).collect::<Vec<_>>()
    };
    let (bent, plain) = (normals(&mapped), normals(&flat));
    let covered: Vec<usize> = (0..bent.len()).filter(|&i| bent[i].w == 1.0).collect();
    assert!(covered.len() > 500, "{} pixels hit", covered.len());
    assert!(covered.iter().all(|&i| plain[i].w == 1.0), "the normal map changed what is hit");
    assert!(covered.iter().all(|&i| (bent[i].truncate().length() - 1.0).abs() < 0.01), "normals of unit length");
    let differ = covered.iter().filter(|&&i| bent[i].truncate().dot(plain[i].truncate()) < 0.995).count();
    assert!(differ * 4 > covered.len(), "the normal map bends {differ} of {} normals", covered.len());
}

#[test]
fn every_sample_compiles_with_the_aov_entry_point_and_its_own_statistics_unchanged() {
    // naga validates each whole module, aov_fs included, without a device.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("samples");
    let mut samples: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "glb"))
        .collect();
    samples.sort();
    assert!(samples.len() >= 16);
    for path in samples {
        let scene = lacquer_importer::load(&path, &Default::default()).unwrap();
        for optimize in [true, false] {
            let options = lacquer_compiler::CompileOptions { optimize, ..Default::default() }.with_lights_of(&scene, true);
            let plain = lacquer_compiler::compile_scene(&scene, &options).unwrap();
            let aovs = lacquer_compiler::compile_scene(&scene, &lacquer_compiler::CompileOptions { aovs: true, ..options })
                .unwrap_or_else(|e| panic!("{} with AOVs: {e}", path.display()));
            for (a, b) in plain.materials.iter().zip(&aovs.materials) {
                assert!(b.wgsl.contains("fn aov_fs(") && !a.wgsl.contains("fn aov_fs("), "{}: {}", path.display(), a.name);
                assert_eq!(a.blend, b.blend);
                let (sa, sb) = (a.stats, b.stats);
                assert_eq!(sa, sb, "{}: {}: the material's own shader changed", path.display(), a.name);
            }
        }
    }
}
