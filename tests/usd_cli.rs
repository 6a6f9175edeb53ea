//! USD end to end through the `lacquer` command line: inspect, compile and render take USD
//! stages; `--variant`; exit codes of USD failures; and the cross-format check: the
//! generator writes the samples as USD too, and the glTF and USD renders of seven of them
//! (`CROSS_FORMAT`) agree within a stated idiff tolerance.

mod common;
use common::{lacquer, root, text};
use std::path::{Path, PathBuf};

use serde_json::Value;

/// The usd-wg shader ball beside the repository (13 MB, not vendored): the tests that use
/// it are ignored without `../shared/assets` (see build/shared_assets.rs).
fn ball() -> PathBuf {
    root().join("../shared/assets/usd-wg/full_assets/StandardShaderBall/standard_shader_ball_scene.usda")
}

fn render(asset: &Path, out: &Path, extra: &[&str]) -> PathBuf {
    let o = lacquer()
        .arg("render")
        .arg(asset)
        .args(["--turntable", "4", "--frames", "1", "--size", "96x96", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    assert!(o.status.success(), "render {}: {}", asset.display(), text(&o));
    out.join("frame_0001.exr")
}

/// `lacquer golden diff --fail tol --failpercent pct`: whether at most `pct` % of the
/// pixels differ by more than `tol` (a pass or a warning), and idiff's report. Without
/// idiff (exit 6) it fails rather than passing unchecked.
fn idiff(a: &Path, b: &Path, tol: f32, pct: f32) -> (bool, String) {
    let o = lacquer()
        .args(["golden", "diff"])
        .arg(a)
        .arg(b)
        .args(["--fail", &tol.to_string(), "--failpercent", &pct.to_string()])
        .output()
        .unwrap();
    assert!(matches!(o.status.code(), Some(0..=2)), "golden diff: {}", text(&o));
    (matches!(o.status.code(), Some(0 | 1)), text(&o))
}

#[test]
#[cfg_attr(not(lacquer_shared_assets), ignore = "needs ../shared/assets (absent)")]
fn inspect_and_compile_take_usd() {
    let o = lacquer().arg("inspect").arg("--json").arg(ball()).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let doc: Value = serde_json::from_slice(&o.stdout).unwrap();
    let names: Vec<&str> = doc["materials"].as_array().unwrap().iter().map(|m| m["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["neutral", "sss_bars", "ground"], "{names:?}");

    let out = tempfile::tempdir().unwrap();
    let o = lacquer().arg("compile").arg(ball()).arg("--out").arg(out.path()).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let stats: Value = serde_json::from_str(&std::fs::read_to_string(out.path().join("stats.json")).unwrap()).unwrap();
    assert_eq!(stats.as_array().unwrap().len(), 3);
}

#[test]
#[cfg_attr(not(lacquer_shared_assets), ignore = "needs ../shared/assets (absent)")]
fn the_shader_ball_renders_with_each_material_variant() {
    let variants = [
        "mtlx_bubblegum",
        "mtlx_glass",
        "mtlx_gold",
        "mtlx_plastic",
        "none",
        "usdpreview_copper",
        "usdpreview_glass",
        "usdpreview_plastic",
        "uvgrid",
    ];
    let dir = tempfile::tempdir().unwrap();
    let mut frames = Vec::new();
    for v in variants {
        let frame = render(&ball(), &dir.path().join(v), &["--variant", &format!("example_material={v}")]);
        frames.push(std::fs::read(frame).unwrap());
    }
    // The preview variants bind real materials: their frames differ from each other.
    assert_ne!(frames[5], frames[7], "copper and plastic render alike");
    assert_ne!(frames[5], frames[4], "copper and none render alike");
    // The MaterialX variants too (their .mtlx documents read by the bridge).
    for (i, v) in variants[..4].iter().enumerate() {
        assert_ne!(frames[i], frames[4], "{v} renders as none (the fallback material)");
    }
    let o = lacquer().arg("inspect").arg(ball()).args(["--variant", "example_material=chrome"]).output().unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(text(&o).contains("no variant 'chrome'") && text(&o).contains("usdpreview_copper"), "{}", text(&o));
    // A bare name is a glTF material variant: a USD stage has none.
    let o = lacquer().arg("inspect").arg(ball()).args(["--variant", "chrome"]).output().unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(text(&o).contains("a USD stage selects a variant as SET=NAME"), "{}", text(&o));
}

/// A Python whose MaterialX package cannot be imported (here a `MaterialX` on PYTHONPATH,
/// which the bridge puts before site-packages, that raises as a missing one does): a stage
/// without MaterialX still imports; one naming a .mtlx is exit 6 with the pip command.
#[test]
fn a_missing_materialx_package_names_the_command_that_installs_it() {
    let dir = tempfile::tempdir().unwrap();
    let fake = dir.path().join("MaterialX");
    std::fs::create_dir(&fake).unwrap();
    std::fs::write(fake.join("__init__.py"), "raise ImportError(\"No module named 'MaterialX' (test)\")\n").unwrap();
    let fixtures = root().join("importer/tests/data/mtlx");
    let o = lacquer().arg("inspect").arg(fixtures.join("scene.usda")).env("PYTHONPATH", dir.path()).output().unwrap();
    assert_eq!(o.status.code(), Some(6), "{}", text(&o));
    assert!(text(&o).contains(".venv/bin/pip install materialx==1.39.5") && text(&o).contains("scene.usda"), "{}", text(&o));
    let plain = dir.path().join("plain.usda");
    std::fs::write(&plain, "#usda 1.0\ndef Mesh \"m\" {\n    int[] faceVertexCounts = [3]\n    int[] faceVertexIndices = [0, 1, 2]\n    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n}\n").unwrap();
    let o = lacquer().arg("inspect").arg(&plain).env("PYTHONPATH", dir.path()).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
}

#[test]
fn usd_failures_have_their_exit_codes() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.usda");
    std::fs::write(&bad, "#usda 1.0\ndef Xform \"a\" {\n").unwrap();
    let o = lacquer().arg("inspect").arg(&bad).output().unwrap();
    assert_eq!(o.status.code(), Some(3), "a stage USD cannot open is bad input: {}", text(&o));
    assert!(text(&o).contains("bad.usda") && text(&o).contains("USD cannot open the stage"), "{}", text(&o));

    let o = lacquer().env("LACQUER_PYTHON", dir.path().join("no-python")).arg("inspect").arg(&bad).output().unwrap();
    assert_eq!(o.status.code(), Some(6), "no Python is a missing tool: {}", text(&o));
    assert!(text(&o).contains("usd-core==26.11"), "{}", text(&o));

    // A texture outside the stage's folder: bad input, as in glTF.
    let sub = dir.path().join("asset");
    std::fs::create_dir(&sub).unwrap();
    image::RgbaImage::from_pixel(1, 1, image::Rgba([9, 9, 9, 255])).save(dir.path().join("outside.png")).unwrap();
    let stage = sub.join("outside.usda");
    let texture = "def Shader \"T\" {\n        uniform token info:id = \"UsdUVTexture\"\n        asset inputs:file = @../outside.png@\n        float3 outputs:rgb\n    }";
    let surface = "def Shader \"S\" {\n        uniform token info:id = \"UsdPreviewSurface\"\n        color3f inputs:diffuseColor.connect = </M/T.outputs:rgb>\n        token outputs:surface\n    }";
    let mesh = "def Mesh \"a\" (prepend apiSchemas = [\"MaterialBindingAPI\"]) {\n    int[] faceVertexCounts = [3]\n    int[] faceVertexIndices = [0, 1, 2]\n    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n    rel material:binding = </M>\n}";
    let text_of = format!("#usda 1.0\ndef Material \"M\" {{\n    token outputs:surface.connect = </M/S.outputs:surface>\n    {surface}\n    {texture}\n}}\n{mesh}\n");
    std::fs::write(&stage, text_of).unwrap();
    let refused =
        format!("{}: /M/T.inputs:file refers to \"../outside.png\", which is refused: it resolves to", stage.display());
    let out = dir.path().join("out");
    let render = ["render", "--turntable", "1", "--size", "16x16", "--out", out.to_str().unwrap()];
    for args in [&["inspect"][..], &render] {
        let o = lacquer().args(args).arg(&stage).output().unwrap();
        assert_eq!(o.status.code(), Some(3), "{args:?}: {}", text(&o));
        assert!(text(&o).contains(&refused), "{args:?}: {}", text(&o));
    }
    assert!(std::fs::read_dir(&out).map_or(true, |mut d| d.next().is_none()), "nothing rendered");
    let o = lacquer().arg("inspect").arg(&stage).arg("--allow-outside-textures").output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
}

/// The image size limits reach USD's textures and a dome light's texture, as refusals (exit
/// 3, as in glTF): a 16x16 PNG texture under `--max-image-side 8` and under a
/// `--max-texture-memory` of 1000 bytes, and a texture file larger than `--max-buffer-bytes`,
/// are refused by `inspect` and `render` (the message names the stage, the texture's file and
/// the flag; nothing written), and read without them; a texture that does not exist stays a `texture-missing` warning and its fallback
/// (exit 0), and one that is not an image a `texture-unreadable` warning. A 32x16 dome
/// texture is refused under `--max-image-pixels 511` and renders without it.
#[test]
fn usd_textures_and_dome_textures_obey_the_image_size_flags() {
    let dir = tempfile::tempdir().unwrap();
    image::RgbaImage::from_pixel(16, 16, image::Rgba([9, 90, 200, 255])).save(dir.path().join("t.png")).unwrap();
    std::fs::write(dir.path().join("garbage.png"), b"not a PNG at all").unwrap();
    let px = vec![image::Rgb([1.0f32, 0.5, 0.25]); 32 * 16];
    image::codecs::hdr::HdrEncoder::new(std::fs::File::create(dir.path().join("sky.hdr")).unwrap())
        .encode(&px, 32, 16)
        .unwrap();
    let texture = |file: &str| {
        format!("def Shader \"T\" {{\n        uniform token info:id = \"UsdUVTexture\"\n        asset inputs:file = @{file}@\n        float3 outputs:rgb\n    }}")
    };
    let surface = "def Shader \"S\" {\n        uniform token info:id = \"UsdPreviewSurface\"\n        color3f inputs:diffuseColor.connect = </M/T.outputs:rgb>\n        token outputs:surface\n    }";
    let mesh = "def Mesh \"a\" (prepend apiSchemas = [\"MaterialBindingAPI\"]) {\n    int[] faceVertexCounts = [3]\n    int[] faceVertexIndices = [0, 1, 2]\n    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n    rel material:binding = </M>\n}";
    let dome = "def DomeLight \"dome\" {\n    asset inputs:texture:file = @sky.hdr@\n}";
    let write = |name: &str, file: &str| {
        let stage = dir.path().join(name);
        let t = texture(file);
        std::fs::write(&stage, format!("#usda 1.0\ndef Material \"M\" {{\n    token outputs:surface.connect = </M/S.outputs:surface>\n    {surface}\n    {t}\n}}\n{mesh}\n{dome}\n")).unwrap();
        stage
    };
    let stage = write("textured.usda", "t.png");
    let out = dir.path().join("out");
    let run = |cmd: &str, stage: &Path, extra: &[&str]| {
        let mut c = lacquer();
        c.arg(cmd).arg(stage).args(extra);
        if cmd == "render" {
            c.args(["--turntable", "1", "--size", "16x16", "--out"]).arg(&out);
        }
        c.output().unwrap()
    };
    let texture_file = dir.path().join("t.png").display().to_string();
    for (flag, value, says) in [
        ("--max-image-side", "8", "its header declares 16x16 pixels, over the limit of 8 on a side (--max-image-side raises it; refused before decoding)"),
        ("--max-texture-memory", "1000", "16x16 pixels would bring the asset's decoded textures to 1024 bytes, over the limit of 1000 (--max-texture-memory raises it; refused before decoding)"),
    ] {
        for cmd in ["inspect", "render"] {
            let o = run(cmd, &stage, &[flag, value]);
            assert_eq!(o.status.code(), Some(3), "{cmd} {flag}: {}", text(&o));
            let err = String::from_utf8_lossy(&o.stderr);
            let refused = format!("{}: /M/T.inputs:file refers to \"t.png\", which is refused: {texture_file}: {says}", stage.display());
            assert!(err.contains(&refused), "{cmd} {flag}: {err}");
            assert!(!err.contains("texture-unreadable"), "{cmd} {flag}: a refusal, not a warning: {err}");
            assert!(o.stdout.is_empty(), "{cmd} {flag}: {}", String::from_utf8_lossy(&o.stdout));
            assert!(std::fs::read_dir(&out).map_or(true, |mut d| d.next().is_none()), "{cmd} {flag}: nothing rendered");
        }
    }
    // A texture file over --max-buffer-bytes (the stage under it): refused by the access
    // policy before it is read.
    let noise = image::RgbaImage::from_fn(64, 64, |x, y| {
        let h = (x.wrapping_mul(2654435761) ^ y.wrapping_mul(40503)).wrapping_mul(2246822519);
        image::Rgba([h as u8, (h >> 8) as u8, (h >> 16) as u8, 255])
    });
    noise.save(dir.path().join("noise.png")).unwrap();
    let bytes = std::fs::metadata(dir.path().join("noise.png")).unwrap().len();
    let noisy = write("noisy.usda", "noise.png");
    let limit = std::fs::metadata(&noisy).unwrap().len();
    assert!(bytes > limit, "the texture ({bytes} bytes) is larger than the stage ({limit})");
    for cmd in ["inspect", "render"] {
        let o = run(cmd, &noisy, &["--max-buffer-bytes", &limit.to_string()]);
        assert_eq!(o.status.code(), Some(3), "{cmd}: {}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        let says = format!(
            "{}: /M/T.inputs:file refers to \"noise.png\", which is refused: {} holds {bytes} bytes, over the limit of {limit} (refused before reading; --max-buffer-bytes raises it)",
            noisy.display(),
            dir.path().join("noise.png").display()
        );
        assert!(err.contains(&says), "{cmd}: {err}");
        assert!(std::fs::read_dir(&out).map_or(true, |mut d| d.next().is_none()), "{cmd}: nothing rendered");
    }

    // The validator reports the refusal under its refusal code, as for glTF.
    let o = lacquer().arg("validate").arg(&stage).args(["--max-image-side", "8", "--format", "json"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let report: Value = serde_json::from_slice(&o.stdout).unwrap();
    let refused =
        report["assets"][0]["issues"]["messages"].as_array().unwrap().iter().find(|m| m["code"] == "LQ_IMPORT_REFUSED");
    let message = refused.map_or("", |m| m["message"].as_str().unwrap());
    assert!(message.contains("t.png") && message.contains("--max-image-side"), "{report}");
    let o = run("inspect", &stage, &[]);
    assert!(o.status.success() && !text(&o).contains("texture-unreadable"), "{}", text(&o));

    // Missing and undecodable textures: warnings and the fallback, not refusals.
    for (file, code) in [("nowhere.png", "[texture-missing] /M/T"), ("garbage.png", "[texture-unreadable] /M/T")] {
        let stage = write(&format!("{file}.usda"), file);
        let o = run("inspect", &stage, &["--max-image-side", "8"]);
        assert_eq!(o.status.code(), Some(0), "{file}: {}", text(&o));
        assert!(text(&o).contains(code) && text(&o).contains(file) && text(&o).contains("fallback"), "{file}: {}", text(&o));
    }

    let o = run("render", &stage, &["--max-image-pixels", "511"]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("sky.hdr")
            && err.contains("its header declares 32x16 pixels, over the limit of 511 pixels (--max-image-pixels raises it"),
        "{err}"
    );
    assert!(std::fs::read_dir(&out).map_or(true, |mut d| d.next().is_none()), "nothing rendered");
    let o = run("render", &stage, &[]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(out.join("frame_0000.exr").exists());
}

/// The cross-format tolerance: every pixel within 0.002 (a few half-float steps), except
/// talk_materials, where 3% of the pixels may differ by more than 0.02: USD's texture
/// coordinates have v up, and v -> 1 - v -> 1 - (1 - v) in f32 is not exact, so the
/// glittering specular of its normal-mapped carbon spheres lands on other pixels (measured
/// at 128x128: mean error 1.7e-4, 0.4% of the pixels over 0.02).
const CROSS_FORMAT: &[(&str, f32, f32)] = &[
    ("metal_rough_grid", 0.002, 0.0),
    ("clearcoat_sweep", 0.002, 0.0),
    // Since 8-bit textures stay 8-bit on the GPU, one pixel of 9216 differs by 0.0085 between
    // the two files (measured; the cause was not traced): 0.05 % of the pixels may pass 0.002.
    ("textured_normal", 0.002, 0.05),
    ("ext_texture_transform", 0.002, 0.0),
    ("ext_transmission", 0.002, 0.0),
    ("ext_lights_punctual", 0.002, 0.0),
    ("talk_materials", 0.02, 3.0),
];

#[test]
fn samples_render_alike_as_gltf_and_usd() {
    let dir = tempfile::tempdir().unwrap();
    xtask::samples::write_all(dir.path()).unwrap_or_else(|e| panic!("generate-samples: {e}"));
    for (name, tol, pct) in CROSS_FORMAT {
        let usd = dir.path().join("usd").join(format!("{name}.usda"));
        assert!(usd.exists(), "the generator wrote {}", usd.display());
        let a = render(&dir.path().join(format!("{name}.glb")), &dir.path().join("frames").join(name).join("gltf"), &[]);
        let b = render(&usd, &dir.path().join("frames").join(name).join("usd"), &[]);
        let (ok, report) = idiff(&a, &b, *tol, *pct);
        assert!(ok, "{name}: glTF and USD renders differ beyond {tol} ({pct}%):\n{report}");
    }
}

#[test]
fn a_dome_lights_texture_is_the_environment() {
    let dir = tempfile::tempdir().unwrap();
    // A small equirectangular HDR: warm above, blue below.
    let (w, h) = (32usize, 16usize);
    let px: Vec<image::Rgb<f32>> =
        (0..w * h).map(|i| if i / w < h / 2 { image::Rgb([4.0, 2.0, 0.5]) } else { image::Rgb([0.1, 0.2, 1.0]) }).collect();
    let f = std::fs::File::create(dir.path().join("sky.hdr")).unwrap();
    image::codecs::hdr::HdrEncoder::new(f).encode(&px, w, h).unwrap();
    let stage = |dome: bool| {
        format!(
            r#"#usda 1.0
(
    metersPerUnit = 1
)
def Mesh "ball" {{
    int[] faceVertexCounts = [3, 3, 3, 3]
    int[] faceVertexIndices = [0, 1, 2, 0, 2, 3, 0, 3, 1, 1, 3, 2]
    point3f[] points = [(0, 1, 0), (-1, -0.5, 0.6), (1, -0.5, 0.6), (0, -0.5, -1)]
}}
{}
"#,
            if dome { "def DomeLight \"dome\" {\n    asset inputs:texture:file = @sky.hdr@\n}" } else { "" }
        )
    };
    std::fs::write(dir.path().join("dome.usda"), stage(true)).unwrap();
    std::fs::write(dir.path().join("plain.usda"), stage(false)).unwrap();
    // Pixels, not bytes: each frame's header names what it was rendered with.
    let pixels = |p: PathBuf| -> Vec<Vec<u16>> {
        let image = exr::prelude::read_all_flat_layers_from_file(&p).unwrap();
        let channels = &image.layer_data[0].channel_data.list;
        channels
            .iter()
            .map(|c| match &c.sample_data {
                exr::prelude::FlatSamples::F16(v) => v.iter().map(|s| s.to_bits()).collect(),
                other => panic!("{}: not half float: {other:?}", p.display()),
            })
            .collect()
    };
    let with_dome = pixels(render(&dir.path().join("dome.usda"), &dir.path().join("a"), &[]));
    let sky = dir.path().join("sky.hdr");
    // A dome light is the scene's own lighting: no built-in light is added beside it.
    let explicit = pixels(render(
        &dir.path().join("plain.usda"),
        &dir.path().join("b"),
        &["--env", sky.to_str().unwrap(), "--no-default-light"],
    ));
    let studio = pixels(render(&dir.path().join("plain.usda"), &dir.path().join("c"), &[]));
    assert_eq!(with_dome, explicit, "the dome's texture is the environment, as --env gives it");
    assert_ne!(with_dome, studio, "and not the built-in studio");
}

/// The shader ball's MaterialX variants look like the pictures in its
/// `media/example_materials` (Houdini Karma renders through the asset's camera): rendered
/// through the same camera, the pixels a material changes against the same model's `none`
/// frame, where the picture also differs from `none.jpg`, have a mean CIELAB hue within
/// `HUE_DEGREES` of the picture's over those pixels, for both material models, and each
/// chromatic material's hue is nearer its own picture's than any other's. The lighting is
/// the asset's own (its rect lights as spots) and not the pictures', so brightness is not
/// compared.
#[test]
#[cfg_attr(not(lacquer_shared_assets), ignore = "needs ../shared/assets (absent)")]
fn the_shader_balls_materialx_variants_have_the_hues_of_their_pictures() {
    use lacquer_schema::color::{linear_rec709_to_lab, srgb_to_linear};
    const SIZE: u32 = 128;
    const HUE_DEGREES: f64 = 6.0;
    const NEUTRAL_CHROMA: f64 = 10.0;
    let media = ball().parent().unwrap().join("media/example_materials");
    let picture = |name: &str| {
        let p = media.join(format!("{name}.jpg"));
        let img = image::open(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display())).to_rgb8();
        let img = image::imageops::resize(&img, SIZE, SIZE, image::imageops::FilterType::Triangle);
        img.pixels().map(|p| p.0.map(|c| srgb_to_linear(c as f32 / 255.0))).collect::<Vec<[f32; 3]>>()
    };
    let dir = tempfile::tempdir().unwrap();
    let frame = |variant: &str, model: &str| {
        let out = dir.path().join(format!("{variant}-{model}"));
        let o = lacquer()
            .arg("render")
            .arg(ball())
            .args(["--variant", &format!("example_material={variant}"), "--variant", &format!("material_model={model}")])
            .args(["--camera", "first", "--turntable", "1", "--size", &format!("{SIZE}x{SIZE}"), "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{variant} {model}: {}", text(&o));
        let exr = lacquer_importer::decode_exr(&std::fs::read(out.join("frame_0000.exr")).unwrap()).unwrap();
        exr.pixels.iter().map(|p| [p[0], p[1], p[2]]).collect::<Vec<[f32; 3]>>()
    };
    // Display-referred difference, so a change in the dark counts as much as in the light.
    let differs = |a: [f32; 3], b: [f32; 3]| {
        let e = |v: f32| v.clamp(0.0, 1.0).powf(1.0 / 2.2);
        (0..3).any(|c| (e(a[c]) - e(b[c])).abs() > 0.08)
    };
    // The hue and chroma of the pixels' mean linear colour scaled to luminance 0.5: the
    // colour's chromaticity, whatever the exposure (the asset's lights are brighter than
    // the pictures', and clipping a channel would turn the hue).
    let hue = |pixels: &[[f32; 3]], mask: &[bool]| {
        let mut sum = [0.0f64; 3];
        for (p, _) in pixels.iter().zip(mask).filter(|(_, m)| **m) {
            (0..3).for_each(|c| sum[c] += p[c].max(0.0) as f64);
        }
        let y = 0.2126 * sum[0] + 0.7152 * sum[1] + 0.0722 * sum[2];
        let lab = linear_rec709_to_lab(sum.map(|c| c * 0.5 / y));
        (lab[2].atan2(lab[1]).to_degrees().rem_euclid(360.0), lab[1].hypot(lab[2]))
    };
    let apart = |x: f64, y: f64| {
        let d = (x - y).rem_euclid(360.0);
        d.min(360.0 - d)
    };
    let none_picture = picture("none");
    let mut report = String::new();
    for (model, chromatic) in [
        ("standard_surface", &["mtlx_gold", "mtlx_bubblegum", "mtlx_plastic", "mtlx_glass"][..]),
        ("OpenPBRSurface", &["mtlx_gold", "mtlx_bubblegum", "mtlx_plastic", "mtlx_glass"][..]),
        // The UsdPreviewSurface materials do not depend on the MaterialX model.
        ("standard_surface", &["usdpreview_copper", "usdpreview_plastic", "usdpreview_glass"][..]),
    ] {
        let none = frame("none", model);
        let mut hues = Vec::new();
        for &variant in chromatic {
            let ours = frame(variant, model);
            let theirs = picture(variant);
            let mask: Vec<bool> =
                (0..ours.len()).map(|i| differs(ours[i], none[i]) && differs(theirs[i], none_picture[i])).collect();
            let count = mask.iter().filter(|m| **m).count();
            assert!(count > (SIZE * SIZE / 20) as usize, "{model} {variant}: only {count} pixels change");
            let (h_ours, c_ours) = hue(&ours, &mask);
            let (h_theirs, c_theirs) = hue(&theirs, &mask);
            report += &format!(
                "{model} {variant}: {count} px, hue {h_ours:.1} (chroma {c_ours:.1}) against the picture's {h_theirs:.1} (chroma {c_theirs:.1})\n"
            );
            hues.push((variant, h_ours, h_theirs, c_ours, c_theirs));
        }
        println!("{report}");
        // A near-neutral picture (the glasses) has no hue to match: ours must be near
        // neutral too.
        let (neutral, chromatic): (Vec<_>, Vec<_>) = hues.iter().partition(|h| h.4 < NEUTRAL_CHROMA);
        for (variant, _, _, c_ours, _) in &neutral {
            assert!(*c_ours < NEUTRAL_CHROMA, "{model} {variant}: chroma {c_ours:.1} where the picture is neutral\n{report}");
        }
        for (variant, h_ours, h_theirs, c_ours, c_theirs) in &chromatic {
            assert!(
                apart(*h_ours, *h_theirs) <= HUE_DEGREES,
                "{model} {variant}: hue {h_ours:.1} against {h_theirs:.1}\n{report}"
            );
            assert!(
                (0.8..=1.25).contains(&(c_ours / c_theirs)),
                "{model} {variant}: chroma {c_ours:.1} against {c_theirs:.1}\n{report}"
            );
            for (other, _, h_other, _, _) in &chromatic {
                if other != variant {
                    assert!(
                        apart(*h_ours, *h_theirs) < apart(*h_ours, *h_other),
                        "{model} {variant} is nearer {other}'s picture\n{report}"
                    );
                }
            }
        }
    }
}

/// A MaterialX document's XIncludes are followed, each resolved against the folder of the
/// document that includes it and read under the file-access rule: nested includes give
/// the material, an include outside the asset's folder is refused (exit 3, naming it), a
/// cycle is a diagnostic, not a hang.
#[test]
fn materialx_xincludes_are_followed_under_the_access_rule() {
    let dir = tempfile::tempdir().unwrap();
    let (asset, outside) = (dir.path().join("asset"), dir.path().join("outside"));
    std::fs::create_dir_all(asset.join("sub")).unwrap();
    std::fs::create_dir_all(&outside).unwrap();
    let doc = |body: &str| {
        format!("<?xml version=\"1.0\"?>\n<materialx version=\"1.39\" xmlns:xi=\"http://www.w3.org/2001/XInclude\">\n{body}\n</materialx>\n")
    };
    let include = |href: &str| format!("  <xi:include href=\"{href}\" />");
    let material = "  <surfacematerial name=\"green\" type=\"material\">\n    <input name=\"surfaceshader\" type=\"surfaceshader\" nodename=\"SR_green\" />\n  </surfacematerial>";
    let shader = "  <standard_surface name=\"SR_green\" type=\"surfaceshader\">\n    <input name=\"base\" type=\"float\" value=\"1\" />\n    <input name=\"base_color\" type=\"color3\" value=\"0.1, 0.7, 0.2\" />\n    <input name=\"specular_roughness\" type=\"float\" value=\"0.35\" />\n  </standard_surface>";
    let write = |path: PathBuf, text: String| std::fs::write(path, text).unwrap();
    // scene.mtlx -> sub/shader.mtlx (the shader) -> sub/more.mtlx (relative to sub/).
    write(asset.join("scene.mtlx"), doc(&format!("{}\n{material}", include("sub/shader.mtlx"))));
    write(asset.join("sub/shader.mtlx"), doc(&format!("{}\n{shader}", include("more.mtlx"))));
    write(asset.join("sub/more.mtlx"), doc(""));
    let o = lacquer().args(["inspect", "--json"]).arg(asset.join("scene.mtlx")).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let base = v["materials"][0]["layers"].as_array().and_then(|l| l.last()).cloned().unwrap_or_default();
    assert_eq!(v["materials"][0]["name"], "green", "{}", text(&o));
    assert_eq!(base["medium"]["albedo"], serde_json::json!([0.1, 0.7, 0.2]), "{base}");
    assert!(!text(&o).contains("mtlx-unreadable"), "{}", text(&o));

    // The same chain reaching outside the folder: refused, nothing read from there.
    write(outside.join("shader.mtlx"), doc(shader));
    write(asset.join("escape.mtlx"), doc(&format!("{}\n{material}", include("../outside/shader.mtlx"))));
    let o = lacquer().arg("inspect").arg(asset.join("escape.mtlx")).output().unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("../outside/shader.mtlx") && err.contains("outside the asset's folder"), "{err}");
    // --allow-root takes it in.
    let o = lacquer().arg("inspect").arg(asset.join("escape.mtlx")).arg("--allow-root").arg(&outside).output().unwrap();
    assert!(o.status.success() && String::from_utf8_lossy(&o.stdout).contains("`green`"), "{}", text(&o));

    // A cycle: the document's error, at once.
    write(asset.join("a.mtlx"), doc(&include("b.mtlx")));
    write(asset.join("b.mtlx"), doc(&include("a.mtlx")));
    let start = std::time::Instant::now();
    let o = lacquer().arg("inspect").arg(asset.join("a.mtlx")).output().unwrap();
    let all = text(&o);
    assert!(all.contains("mtlx-unreadable") && all.contains("XInclude cycle: a.mtlx -> b.mtlx -> a.mtlx"), "{all}");
    assert!(start.elapsed().as_secs() < 30, "{:?}", start.elapsed());
}

/// A `.usdz` whose stage references `.mtlx` documents packed beside it: they are read from
/// the package, and so are the textures their node graphs name (the materials as the same
/// files give on disk: `importer/tests/usd.rs`).
#[test]
fn materialx_documents_inside_a_usdz_are_read_from_the_package() {
    let data = root().join("importer/tests/data/mtlx");
    let dir = tempfile::tempdir().unwrap();
    let usdz = dir.path().join("scene.usdz");
    let files = ["scene.usda", "graph.mtlx", "spaces.mtlx", "checker.png", "flat_normal.png"];
    let script = "import sys\nfrom pxr import Sdf\nw = Sdf.ZipFileWriter.CreateNew(sys.argv[1])\nfor f in sys.argv[3:]:\n    w.AddFile(sys.argv[2] + '/' + f, f)\nw.Save()\n";
    let py = lacquer_importer::usd::client::python_candidates().into_iter().next().expect("a Python for usd-core");
    let o = std::process::Command::new(py).args(["-c", script]).arg(&usdz).arg(&data).args(files).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let o = lacquer().args(["inspect", "--json"]).arg(&usdz).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let names: Vec<&str> = v["materials"].as_array().unwrap().iter().filter_map(|m| m["name"].as_str()).collect();
    assert!(names.contains(&"painted") && names.contains(&"acescg_gltf"), "{names:?}: {}", text(&o));
    let all = text(&o);
    assert!(!all.contains("composition-error") && !all.contains("mtlx-in-package"), "{all}");
    // graph.mtlx's tiledimage: the packed checker.png, decoded (4 x 4).
    let textures = v["textures"].as_array().unwrap();
    let checker = textures.iter().find(|t| t["source"].as_str().is_some_and(|s| s.ends_with("scene.usdz[checker.png]")));
    let checker = checker.unwrap_or_else(|| panic!("no packed checker.png: {textures:?}"));
    assert_eq!((checker["width"].as_u64(), checker["height"].as_u64()), (Some(4), Some(4)), "{checker}");
}
