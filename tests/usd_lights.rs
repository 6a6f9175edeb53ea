//! UsdLux lights in the renderer's units (importer/src/usd/mod.rs, `UsdLuxEmission`): the
//! expected pixel values come from UsdLux's definitions, computed here, not from the renderer.
//! A floor of albedo 0.5 with no specular (UsdPreviewSurface, specular workflow, black
//! specular colour) is lit from straight above; its pixels are view-independent radiance.

mod common;
use common::{lacquer, text};
use std::path::{Path, PathBuf};
use std::process::Command;

/// A 4 x 4 m floor (normal +Y) with a Lambert material of `albedo`, then `lights`.
fn stage(albedo: [f32; 3], lights: &str) -> String {
    format!(
        r#"#usda 1.0
(
    metersPerUnit = 1
    upAxis = "Y"
)
def Mesh "floor" (
    prepend apiSchemas = ["MaterialBindingAPI"]
)
{{
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-2, 0, -2), (-2, 0, 2), (2, 0, 2), (2, 0, -2)]
    normal3f[] normals = [(0, 1, 0), (0, 1, 0), (0, 1, 0), (0, 1, 0)] (interpolation = "vertex")
    rel material:binding = </lambert>
}}
def Material "lambert"
{{
    token outputs:surface.connect = </lambert/surface.outputs:surface>
    def Shader "surface"
    {{
        uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor = ({}, {}, {})
        float inputs:roughness = 1
        int inputs:useSpecularWorkflow = 1
        color3f inputs:specularColor = (0, 0, 0)
        token outputs:surface
    }}
}}
{lights}
"#,
        albedo[0], albedo[1], albedo[2]
    )
}

/// A DistantLight pointing straight down (its -Z turned to -Y), authored with nothing else:
/// UsdLux's fallbacks, intensity 50000 and angle 0.53 degrees.
const SUN: &str = "def DistantLight \"sun\"\n{\n    float xformOp:rotateX = -90\n    uniform token[] xformOpOrder = [\"xformOp:rotateX\"]\n}";

fn render(asset: &Path, out: &Path) -> PathBuf {
    let o = lacquer()
        .arg("render")
        .arg(asset)
        .args(["--turntable", "4", "--frames", "0", "--size", "32x32", "--out"])
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "render {}: {}", asset.display(), text(&o));
    out.join("frame_0000.exr")
}

/// The centre pixel's RGB (the floor's middle).
fn centre(path: &Path) -> [f32; 3] {
    let image = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |res, _| (res.0, vec![[0.0f32; 3]; res.0 * res.1]),
        |(w, px), pos, (r, g, b, _a): (f32, f32, f32, f32)| px[pos.1 * *w + pos.0] = [r, g, b],
    )
    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let (w, px) = &image.layer_data.channel_data.pixels;
    px[(px.len() / w / 2) * w + w / 2]
}

/// UsdLux: a non-normalized DistantLight's illuminance on a surface facing it is its
/// luminance integrated over its disk, intensity x π sin²(angle / 2).
fn distant_illuminance(intensity: f64, angle_deg: f64) -> f64 {
    intensity * std::f64::consts::PI * (angle_deg.to_radians() / 2.0).sin().powi(2)
}

/// Within `rel` of `want`, or `abs` of it.
fn close(got: [f32; 3], want: [f64; 3], rel: f64, abs: f64, what: &str) {
    for c in 0..3 {
        let (g, w) = (got[c] as f64, want[c]);
        assert!(
            (g - w).abs() <= (rel * w.abs()).max(abs),
            "{what}: channel {c} is {g}, UsdLux's definition gives {w} ({got:?})"
        );
    }
}

#[test]
fn a_default_distant_light_lights_lambert_as_usdlux_defines() {
    let dir = tempfile::tempdir().unwrap();
    // A black dome: nothing but the sun lights the floor.
    let lights = format!("{SUN}\ndef DomeLight \"black\"\n{{\n    float inputs:intensity = 0\n}}");
    std::fs::write(dir.path().join("sun.usda"), stage([0.5; 3], &lights)).unwrap();
    let got = centre(&render(&dir.path().join("sun.usda"), &dir.path().join("out")));
    // Lambert: radiance = albedo / π x E (E = 3.36 lux for the fallback sun: 0.535 nits).
    let want = 0.5 / std::f64::consts::PI * distant_illuminance(50000.0, 0.53);
    close(got, [want; 3], 0.02, 0.0, "albedo 0.5 under the fallback DistantLight");
}

#[test]
fn a_distant_light_and_a_png_dome_without_intensities_are_not_blown_out() {
    // The scene issue 12 reports: a DistantLight and a PNG dome light, neither with an
    // intensity, over green grass; it rendered in the tens of thousands (50000 taken as lux).
    let dir = tempfile::tempdir().unwrap();
    let srgb = [90u8, 140, 200];
    let sky = image::RgbImage::from_pixel(32, 16, image::Rgb(srgb));
    sky.save(dir.path().join("sky.png")).unwrap();
    let grass = [0.1f32, 0.4, 0.05];
    let lights = format!("{SUN}\ndef DomeLight \"sky\"\n{{\n    asset inputs:texture:file = @sky.png@\n}}");
    std::fs::write(dir.path().join("grass.usda"), stage(grass, &lights)).unwrap();
    let got = centre(&render(&dir.path().join("grass.usda"), &dir.path().join("out")));
    // The dome: the PNG's sRGB-encoded texels decoded, times intensity 1; a Lambert floor
    // under a uniform sky returns albedo x L. Plus the sun's albedo / π x E.
    let decode = |v: u8| {
        let c = v as f64 / 255.0;
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    };
    let e = distant_illuminance(50000.0, 0.53);
    let want: [f64; 3] =
        std::array::from_fn(|c| grass[c] as f64 * decode(srgb[c]) + grass[c] as f64 / std::f64::consts::PI * e);
    // The black specular colour still has Schlick's white edge (F90 = 1): at the camera's
    // angle it adds up to 0.006 of the bright sky, hence the absolute allowance.
    close(got, want, 0.02, 0.008, "grass under the fallback sun and a PNG sky");
    assert!(got[1] > got[0] && got[1] > got[2], "the grass is green: {got:?}");

    // The same dome texture inside a .usdz package lights the floor alike.
    // The Python the bridge runs first (the repository's .venv, with usd-core).
    let py = lacquer_importer::usd::client::python_candidates().into_iter().next().expect("a Python for usd-core");
    let o = Command::new(&py)
        .current_dir(dir.path())
        .args(["-c", "from pxr import UsdUtils; assert UsdUtils.CreateNewUsdzPackage('grass.usda', 'grass.usdz')"])
        .output()
        .unwrap();
    assert!(o.status.success(), "packaging with usd-core: {}", text(&o));
    let packaged = centre(&render(&dir.path().join("grass.usdz"), &dir.path().join("usdz")));
    close(packaged, got.map(f64::from), 0.01, 0.0, "the dome texture read from the .usdz");
}

#[test]
fn dome_intensity_exposure_and_colour_scale_its_radiance() {
    let dir = tempfile::tempdir().unwrap();
    // No texture: UsdLux's dome then emits intensity x 2^exposure x colour everywhere.
    let lights = "def DomeLight \"sky\"\n{\n    float inputs:intensity = 0.75\n    float inputs:exposure = 1\n    color3f inputs:color = (1, 0.5, 0.25)\n}";
    std::fs::write(dir.path().join("dome.usda"), stage([0.5; 3], lights)).unwrap();
    let got = centre(&render(&dir.path().join("dome.usda"), &dir.path().join("out")));
    let l = 0.75 * 2.0;
    close(got, [0.5 * l, 0.5 * l * 0.5, 0.5 * l * 0.25], 0.03, 0.0, "albedo 0.5 under a uniform dome");
}

#[test]
fn lights_with_non_finite_emission_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    for (attr, value) in
        [("intensity", "nan"), ("exposure", "inf"), ("intensity", "-inf"), ("color", "(1, nan, 1)"), ("color", "(inf, 0, 0)")]
    {
        let ty = if attr == "color" { "color3f" } else { "float" };
        let light = format!("def SphereLight \"bulb\"\n{{\n    {ty} inputs:{attr} = {value}\n}}");
        let p = dir.path().join(format!("{attr}-{}.usda", value.replace(|c: char| !c.is_ascii_alphanumeric(), "")));
        std::fs::write(&p, stage([0.5; 3], &light)).unwrap();
        let o = lacquer().arg("render").arg(&p).args(["--size", "8x8", "--out"]).arg(dir.path().join("out")).output().unwrap();
        let t = text(&o);
        assert_eq!(o.status.code(), Some(3), "{t}");
        assert!(t.contains("/bulb") && t.contains(&format!("inputs:{attr}")) && t.contains("finite"), "{t}");
        assert!(!dir.path().join("out").join("frame_0000.exr").exists(), "nothing written: {t}");
    }
}

#[test]
fn usdlux_units_reach_the_models_lights() {
    // Imported, not rendered: the lights' colour and intensity as the model holds them.
    let dir = tempfile::tempdir().unwrap();
    let lights = r#"
def DistantLight "warm_sun" {
    float inputs:angle = 200
    bool inputs:enableColorTemperature = 1
    float inputs:colorTemperature = 3000
    float inputs:exposure = -1
}
def DistantLight "normalized_sun" {
    float inputs:intensity = 7
    bool inputs:normalize = 1
}
def SphereLight "bulb" {
    float inputs:intensity = 10
    float inputs:radius = 0.5
}
def SphereLight "normalized_bulb" {
    float inputs:intensity = 10
    bool inputs:normalize = 1
}
def RectLight "panel" {
    float inputs:intensity = 3
    float inputs:width = 2
    float inputs:height = 0.5
}"#;
    std::fs::write(dir.path().join("lights.usda"), stage([0.5; 3], lights)).unwrap();
    let scene = lacquer_importer::load(&dir.path().join("lights.usda"), &Default::default()).unwrap();
    let light =
        |n: &str| scene.lights.iter().find(|l| l.name.ends_with(n)).unwrap_or_else(|| panic!("{n}: {:?}", scene.lights));
    let pi = std::f32::consts::PI;
    let near = |a: f32, b: f32, what: &str| assert!((a - b).abs() <= 1e-4 * b.abs().max(1.0), "{what}: {a} != {b}");
    // Past 180 degrees UsdLux's sizeFactor is π (2 - sin²(angle / 2)); exposure -1 halves it.
    let half = 100f32.to_radians();
    near(light("/warm_sun").intensity, 50000.0 * 0.5 * pi * (2.0 - half.sin().powi(2)), "wide sun (lux)");
    let warm = light("/warm_sun").color;
    assert!(warm[0] > warm[1] && warm[1] > warm[2], "3000 K is warm: {warm:?}");
    assert_eq!(warm, lacquer_schema::color::blackbody_rec709(3000.0));
    near(light("/normalized_sun").intensity, 7.0, "normalized: intensity is the illuminance");
    near(light("/bulb").intensity, 10.0 * pi * 0.25, "sphere: L x π r² (cd)");
    near(light("/normalized_bulb").intensity, 10.0 / 4.0, "normalized sphere: L / (4π r²) x π r²");
    near(light("/panel").intensity, 3.0 * 2.0 * 0.5, "rect: L x area along its normal (cd)");
}
