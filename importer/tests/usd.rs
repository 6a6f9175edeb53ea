//! USD through the real usd-core bridge: the usd-wg assets, synthetic stages for each
//! feature, and the bridge's failure modes (crash, timeout, bad stage).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use lacquer_importer::usd::client::{Bridge, BridgeOptions};
use lacquer_importer::{load, ImportError, ImportOptions, UsdOptions};
use lacquer_schema::{AlphaMode, Channels, ColorSpace, Param, Scene, Severity, Wrap};

/// The usd-wg test assets vendored in `tests/data` (see tests/data/SOURCES.md).
const WG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/data/usd-wg");
/// The whole usd-wg subset beside the repository, for the tests marked
/// `cfg_attr(not(lacquer_shared_assets), ignore)` (see build/shared_assets.rs).
const SHARED_WG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/assets/usd-wg");

fn wg(rel: &str) -> PathBuf {
    Path::new(WG).join(rel)
}

fn shared_wg(rel: &str) -> PathBuf {
    Path::new(SHARED_WG).join(rel)
}

fn opts() -> ImportOptions {
    ImportOptions::default()
}

fn tris(s: &Scene) -> usize {
    s.meshes.iter().map(|m| m.indices.len() / 3).sum()
}

fn material<'a>(s: &'a Scene, name: &str) -> &'a lacquer_schema::Material {
    s.materials
        .iter()
        .find(|m| m.name == name)
        .unwrap_or_else(|| panic!("no material {name}; have {:?}", s.materials.iter().map(|m| &m.name).collect::<Vec<_>>()))
}

fn has_diag(s: &Scene, code: &str, needle: &str) -> bool {
    s.diagnostics.iter().any(|d| d.code == code && (d.message.contains(needle) || d.location.contains(needle)))
}

/// Writes a .usda into a fresh temporary folder.
fn stage(text: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("stage.usda");
    std::fs::write(&path, text).unwrap();
    (dir, path)
}

/// A bridge that takes the test-only requests (sleep, crash).
fn test_ops() -> BridgeOptions {
    BridgeOptions { test_ops: true, ..Default::default() }
}

fn close(a: f32, b: f32) -> bool {
    (a - b).abs() < 1e-4
}

// ---------------------------------------------------------------------------------------
// The usd-wg assets.

/// Every USD file under `dir` (at least `at_least` of them) imports within a minute, and a
/// file that draws nothing says why; `outside_expected` of them read textures beside
/// their folder (refused, then read when allowed).
fn every_usd_file_imports_or_names_what_is_missing(dir: &str, at_least: usize, outside_expected: usize) {
    let mut files = Vec::new();
    fn walk(d: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, out);
            } else if lacquer_importer::usd::is_usd_path(&p) {
                out.push(p);
            }
        }
    }
    walk(Path::new(dir), &mut files);
    files.sort();
    assert!(files.len() >= at_least, "{} USD files under {dir}", files.len());
    let mut outside = 0;
    for f in &files {
        let t = Instant::now();
        let scene = match load(f, &opts()) {
            // A layer opened alone whose textures lie beside its parent (layers/ next to
            // maps/): refused, naming the file, and readable when allowed.
            Err(e @ ImportError::Refused { .. }) => {
                assert!(e.to_string().starts_with(&f.display().to_string()), "{e}");
                outside += 1;
                load(f, &ImportOptions { allow_outside_textures: true, ..opts() })
            }
            other => other,
        }
        .unwrap_or_else(|e| panic!("{e}"));
        assert!(t.elapsed() < Duration::from_secs(60), "{} took {:?}", f.display(), t.elapsed());
        // Nothing drawn must be explained by a diagnostic naming what is missing.
        if scene.meshes.is_empty() {
            assert!(!scene.diagnostics.is_empty(), "{}: no meshes and no diagnostic", f.display());
        }
        for d in &scene.diagnostics {
            assert!(!d.code.is_empty() && !d.message.is_empty(), "{}: {d:?}", f.display());
        }
        for m in &scene.meshes {
            assert!(m.indices.len() % 3 == 0 && m.indices.iter().all(|&i| (i as usize) < m.positions.len()));
            assert_eq!(m.normals.len(), m.positions.len());
            assert_eq!(m.uv0.len(), m.positions.len());
            assert!(m.material.is_none_or(|i| i < scene.materials.len()));
        }
    }
    assert_eq!(
        outside,
        outside_expected,
        "under {dir} (StandardShaderBall/layers/shaderball.usda reads ../maps, layers/example_materials.usda ../example_materials/*.mtlx)"
    );
}

#[test]
fn every_vendored_usd_wg_asset_imports_or_names_what_is_missing() {
    every_usd_file_imports_or_names_what_is_missing(WG, 3, 0);
}

#[test]
#[cfg_attr(not(lacquer_shared_assets), ignore = "needs ../shared/assets (absent)")]
fn every_usd_wg_asset_imports_or_names_what_is_missing() {
    every_usd_file_imports_or_names_what_is_missing(SHARED_WG, 30, 2);
}

#[test]
#[cfg_attr(not(lacquer_shared_assets), ignore = "needs ../shared/assets (absent)")]
fn teapot_payload_and_variants() {
    let s = load(&shared_wg("full_assets/Teapot/Teapot.usd"), &opts()).unwrap();
    assert_eq!(s.meshes.len(), 1);
    assert_eq!(tris(&s), 2472, "the Utah teapot's 1236 quads, fanned");
    // The Ceramic material reads displayColor through a primvar reader: the mesh's colour,
    // lime green by the authored shadingVariant, blue by another selection.
    let albedo = |s: &Scene| s.meshes[0].material.map(|i| s.materials[i].layers[0].medium.albedo.clone()).unwrap();
    assert_eq!(albedo(&s), Param::Constant([0.325, 0.825, 0.0]));
    let blue = UsdOptions { variants: vec![("shadingVariant".into(), "CeramicBlue".into())], ..Default::default() };
    let b = load(&shared_wg("full_assets/Teapot/Teapot.usd"), &ImportOptions { usd: blue, ..opts() }).unwrap();
    assert_eq!(albedo(&b), Param::Constant([0.013679987, 0.19873393, 0.912]));
    let s = load(&shared_wg("full_assets/Teapot/DrawModes.usd"), &opts()).unwrap();
    assert_eq!(s.meshes.len(), 35);
    let colours: std::collections::BTreeSet<String> = s
        .meshes
        .iter()
        .filter_map(|m| m.material)
        .map(|i| format!("{:?}", s.materials[i].layers.last().unwrap().medium.albedo))
        .collect();
    assert!(colours.len() >= 6, "the ceramic teapots' displayColors: {colours:?}");
    assert_eq!(s.cameras.len(), 1);
}

#[test]
fn materialx_references_compose() {
    // The .mtlx reference is read by the bridge (usd-core alone reports a composition error).
    let s = load(&wg("test_assets/MaterialXTest/basic.usda"), &opts()).unwrap();
    assert!(!s.diagnostics.iter().any(|d| d.code == "composition-error"), "{:#?}", s.diagnostics);
    assert!(has_diag(&s, "gprim-unsupported", "Sphere"), "{:#?}", s.diagnostics);
}

#[test]
fn roughness_test_usdz_z_up_constants_and_packaged_textures() {
    let s = load(&wg("test_assets/RoughnessTest/RoughnessTest.usdz"), &opts()).unwrap();
    assert_eq!(s.materials.len(), 6);
    let r = |n: &str| material(&s, n).layers.last().unwrap().surface.roughness.clone();
    assert_eq!(r("Const000"), Param::Constant(0.0));
    assert!(close(r("Const033").factor(), 0.33));
    assert!(close(r("Const066").factor(), 0.66));
    assert!(r("Tex033").texture().is_some(), "{:?}", r("Tex033"));
    assert!(close(material(&s, "Const033").layers[0].medium.metalness.factor(), 0.6));
    // TGA textures inside the package, read through Ar and decoded.
    assert!(!s.textures.is_empty());
    for t in &s.textures {
        assert!(t.info.source.contains(".usdz["), "{}", t.info.source);
        assert!(t.info.width > 0 && t.info.stats.is_some(), "{:?}", t.info);
    }
}

#[test]
fn texture_transform_test_matches_the_gltf_it_came_from() {
    let s = load(&wg("test_assets/TextureTransformTest/TextureTransformTest.usd"), &opts()).unwrap();
    let uv = |n: &str| match &material(&s, n).layers.last().unwrap().medium.albedo {
        Param::Texture(b) => b.uv_transform.expect("a transform"),
        p => panic!("{n}: {p:?}"),
    };
    // UsdTransform2d (v up) converted to glTF's uv: the source's KHR_texture_transform.
    let t = uv("Offset_U_53148");
    assert!(close(t.offset[0], 0.5) && close(t.offset[1], 0.0), "{t:?}");
    let t = uv("Offset_V_53152");
    assert!(close(t.offset[0], 0.0) && close(t.offset[1], 0.5), "{t:?}");
    let t = uv("Rotation_53154");
    assert!(close(t.rotation, 22.5f32.to_radians()) && t.offset[0].abs() < 1e-4 && t.offset[1].abs() < 1e-4, "{t:?}");
    let t = uv("Scale_53156");
    assert!(close(t.scale[0], 1.5) && t.offset[1].abs() < 1e-4, "{t:?}");
    let b = material(&s, "Offset_U_53148").layers.last().unwrap().medium.albedo.texture().unwrap().clone();
    let info = &s.textures[b.texture].info;
    assert_eq!((info.sampler.wrap_s, info.sampler.wrap_t), (Wrap::ClampToEdge, Wrap::ClampToEdge));
    assert_eq!(info.color_space, ColorSpace::Srgb, "auto on diffuseColor of a PNG is sRGB");
}

/// Not vendored: its licence is non-commercial (tests/data/SOURCES.md).
#[test]
#[cfg_attr(not(lacquer_shared_assets), ignore = "needs ../shared/assets (absent)")]
fn normals_bias_and_scale_usda_and_usdz_agree() {
    let a = load(&shared_wg("test_assets/NormalsTextureBiasAndScale/NormalsTextureBiasAndScale.usda"), &opts()).unwrap();
    let z = load(&shared_wg("test_assets/NormalsTextureBiasAndScale/NormalsTextureBiasAndScale.usdz"), &opts()).unwrap();
    assert_eq!(a.materials, z.materials, "the same materials from the loose files and the package");
    let n = a.materials.iter().filter(|m| m.layers.last().unwrap().surface.normal.is_some()).count();
    assert_eq!(n, 3);
    assert!(has_diag(&a, "normal-encoding-approximated", "RNormalsReversedX0BiasZ"));
    assert!(z.textures.iter().all(|t| t.info.width > 0));
}

#[test]
#[cfg_attr(not(lacquer_shared_assets), ignore = "needs ../shared/assets (absent)")]
fn standard_shader_ball_scene_and_its_material_variants() {
    let path = shared_wg("full_assets/StandardShaderBall/standard_shader_ball_scene.usda");
    let s = load(&path, &opts()).unwrap();
    assert_eq!(s.cameras.len(), 1);
    assert_eq!(s.lights.len(), 5, "the rect lights of scene_lights=on");
    // metersPerUnit 0.01: the ball (about 30 cm tall in centimetres) is in metres here.
    let (lo, hi) = s.bounds().unwrap();
    assert!(hi[1] - lo[1] < 10.0 && hi[1] - lo[1] > 0.1, "{lo:?} {hi:?}");

    let ball = |s: &Scene| -> Option<String> {
        let m = s.meshes.iter().find(|m| m.name == "material_surface").expect("material_surface");
        m.material.map(|i| s.materials[i].name.clone())
    };
    assert_eq!(ball(&s), None, "the authored selection is none");
    for (variant, expect) in [
        ("usdpreview_copper", Some("copper")),
        ("usdpreview_glass", Some("glass")),
        ("usdpreview_plastic", Some("plastic")),
        ("uvgrid", Some("uvgrid")),
        ("mtlx_gold", Some("gold")),
        ("mtlx_plastic", Some("plastic")),
        ("mtlx_glass", Some("glass")),
        ("mtlx_bubblegum", Some("bubblegum")),
    ] {
        let u = UsdOptions { variants: vec![("example_material".into(), variant.into())], ..Default::default() };
        let v = load(&path, &ImportOptions { usd: u, ..opts() }).unwrap_or_else(|e| panic!("{variant}: {e}"));
        assert_eq!(ball(&v).as_deref(), expect, "{variant}");
        // The .mtlx documents the variants reference compose (the bridge reads them).
        assert!(!has_diag(&v, "material-binding-unresolved", "mtlx/"), "{variant}: {:#?}", v.diagnostics);
    }
    // gold.mtlx (Standard Surface, the authored material_model is OpenPBR: gold_openpbr.mtlx)
    // on the model, in both material models.
    for (model, metal_input) in [("OpenPBRSurface", "base_metalness"), ("standard_surface", "metalness")] {
        let u = UsdOptions {
            variants: vec![("example_material".into(), "mtlx_gold".into()), ("material_model".into(), model.into())],
            ..Default::default()
        };
        let v = load(&path, &ImportOptions { usd: u, ..opts() }).unwrap_or_else(|e| panic!("{model}: {e}"));
        let m = v.meshes.iter().find(|m| m.name == "material_surface").and_then(|m| m.material).unwrap();
        let gold = &v.materials[m];
        let b = gold.layers.last().unwrap();
        assert_eq!(b.medium.albedo, Param::Constant([0.910751, 0.793992, 0.405919]), "{model}");
        assert_eq!(b.medium.metalness, Param::Constant(1.0), "{model} {metal_input}");
        assert_eq!(b.surface.roughness, Param::Constant(0.01), "{model}");
        assert_eq!(b.medium.specular.color, Param::Constant([0.995348, 0.983757, 0.765725]), "{model}");
    }
    let copper = load(
        &path,
        &ImportOptions {
            usd: UsdOptions { variants: vec![("example_material".into(), "usdpreview_copper".into())], ..Default::default() },
            ..opts()
        },
    )
    .unwrap();
    let c = material(&copper, "copper");
    assert!(c.layers.last().unwrap().medium.metalness.factor() > 0.5, "{c:?}");
    // The mtlx render context (OpenPBR by the authored selection), not the preview surface
    // beside it (roughness 1, full specular).
    let neutral = material(&s, "neutral").layers.last().unwrap();
    assert_eq!(neutral.medium.specular.strength, Param::Constant(0.0), "{neutral:?}");
    assert_eq!(neutral.surface.roughness, Param::Constant(0.0), "{neutral:?}");

    let bad = UsdOptions { variants: vec![("example_material".into(), "chrome".into())], ..Default::default() };
    let e = load(&path, &ImportOptions { usd: bad, ..opts() }).unwrap_err();
    assert!(
        matches!(e, ImportError::UsdStage { .. }) && e.to_string().contains("chrome") && e.to_string().contains("mtlx_gold"),
        "{e}"
    );
    let none = UsdOptions { variants: vec![("no_such_set".into(), "x".into())], ..Default::default() };
    assert!(load(&path, &ImportOptions { usd: none, ..opts() }).unwrap_err().to_string().contains("no_such_set"));
}

// ---------------------------------------------------------------------------------------
// Synthetic stages, one feature each.

#[test]
fn up_axis_z_and_meters_per_unit() {
    let (_d, p) = stage(
        r#"#usda 1.0
(
    upAxis = "Z"
    metersPerUnit = 0.01
)
def Xform "root" {
    double3 xformOp:translate = (0, 0, 100)
    uniform token[] xformOpOrder = ["xformOp:translate"]
    def Mesh "tri" {
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0, 0, 0), (100, 0, 0), (0, 100, 0)]
    }
}
def Camera "cam" {
    float focalLength = 50
    float verticalAperture = 24
    double3 xformOp:translate = (0, -500, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
"#,
    );
    let s = load(&p, &opts()).unwrap();
    assert_eq!(s.instances.len(), 1);
    let (lo, hi) = s.bounds().unwrap();
    // Z up in centimetres -> Y up in metres: z = 100 cm is y = 1 m; USD y = 100 is z = -1.
    assert!(close(lo[1], 1.0) && close(hi[1], 1.0), "{lo:?} {hi:?}");
    assert!(close(hi[0], 1.0) && close(lo[2], -1.0), "{lo:?} {hi:?}");
    let cam = &s.cameras[0];
    assert!(close(cam.transform[3][2], 5.0), "{:?}", cam.transform);
    assert!(close(cam.yfov, 2.0 * (12.0f32 / 50.0).atan()));
    // Rigid: no scale left in the camera.
    assert!(close(cam.transform[0][0].hypot(cam.transform[0][1]).hypot(cam.transform[0][2]), 1.0));
}

const NGON: &str = r#"#usda 1.0
(
    metersPerUnit = 1
)
def Mesh "m" (
    prepend apiSchemas = ["MaterialBindingAPI"]
)
{
    int[] faceVertexCounts = [4, 5, 3]
    int[] faceVertexIndices = [0, 1, 2, 3, 1, 4, 5, 6, 2, 7, 8, 9]
    point3f[] points = [(0,0,0), (1,0,0), (1,1,0), (0,1,0), (2,0,0), (2.5,0.5,0), (2,1,0), (3,0,0), (4,0,0), (3,1,0)]
    texCoord2f[] primvars:st = [(0, 0), (1, 1), (0.5, 0.25)] (
        interpolation = "faceVarying"
    )
    int[] primvars:st:indices = [0, 1, 2, 0, 1, 2, 0, 1, 2, 0, 1, 2]
    normal3f[] primvars:normals = [(0, 0, 1)] (
        interpolation = "constant"
    )
    rel material:binding = </Looks/Red>
    def GeomSubset "blue" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {
        uniform token elementType = "face"
        uniform token familyName = "materialBind"
        int[] indices = [1]
        rel material:binding = </Looks/Blue>
    }
}
def Scope "Looks" {
    def Material "Red" {
        token outputs:surface.connect = </Looks/Red/S.outputs:surface>
        def Shader "S" {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor = (1, 0, 0)
            token outputs:surface
        }
    }
    def Material "Blue" {
        token outputs:surface.connect = </Looks/Blue/S.outputs:surface>
        def Shader "S" {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor = (0, 0, 1)
            token outputs:surface
        }
    }
}
"#;

#[test]
fn ngons_face_varying_indexed_st_and_geom_subsets() {
    let (_d, p) = stage(NGON);
    let s = load(&p, &opts()).unwrap();
    assert_eq!(s.meshes.len(), 2, "the subset's face is its own mesh");
    let red = s.meshes.iter().find(|m| m.material.is_some_and(|i| s.materials[i].name == "Red")).unwrap();
    let blue = s.meshes.iter().find(|m| m.material.is_some_and(|i| s.materials[i].name == "Blue")).unwrap();
    assert_eq!(red.indices.len() / 3, 2 + 1, "quad (2) + triangle (1)");
    assert_eq!(blue.indices.len() / 3, 3, "the pentagon fanned");
    assert_eq!(blue.positions.len(), 5, "per-corner vertices, compacted to the pentagon's");
    // faceVarying indexed st, v flipped: the pentagon's corners 4..8 take st indices
    // 1, 2, 0, 1, 2: point 4 (2, 0, 0) is corner 5, st 2 = (0.5, 0.25) -> uv (0.5, 0.75).
    let uv_at = |p: [f32; 3]| blue.uv0[blue.positions.iter().position(|q| *q == p).unwrap()];
    assert_eq!(uv_at([1.0, 0.0, 0.0]), [1.0, 0.0]);
    assert_eq!(uv_at([2.0, 0.0, 0.0]), [0.5, 0.75]);
    assert_eq!(uv_at([2.5, 0.5, 0.0]), [0.0, 1.0]);
    assert!(red.normals.iter().chain(&blue.normals).all(|n| *n == [0.0, 0.0, 1.0]));
    assert_eq!(material(&s, "Blue").layers[0].medium.albedo, Param::Constant([0.0, 0.0, 1.0]));
}

#[test]
fn a_mirroring_xform_reverses_the_winding_as_in_gltf() {
    // The same triangle plain, under scale (-1, 1, 1), and left-handed under that scale
    // (two reversals: drawn as authored).
    let tri = |name: &str, extra: &str| {
        format!(
            "def Mesh \"{name}\" {{\n{extra}    int[] faceVertexCounts = [3]\n    int[] faceVertexIndices = [0, 1, 2]\n    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n}}\n"
        )
    };
    let scale = "    double3 xformOp:scale = (-1, 1, 1)\n    uniform token[] xformOpOrder = [\"xformOp:scale\"]\n";
    let text = format!(
        "#usda 1.0\n{}{}{}",
        tri("plain", ""),
        tri("mirrored", scale),
        tri("left", &format!("    uniform token orientation = \"leftHanded\"\n{scale}"))
    );
    let (_d, p) = stage(&text);
    let s = load(&p, &opts()).unwrap();
    let indices = |name: &str| {
        let i = s.instances.iter().find(|i| s.meshes[i.mesh].name.contains(name)).unwrap_or_else(|| panic!("no {name}"));
        s.meshes[i.mesh].indices.clone()
    };
    assert_eq!(s.instances.len(), 3);
    assert_eq!(indices("plain"), vec![0, 1, 2]);
    assert_eq!(indices("mirrored"), vec![0, 2, 1]);
    assert_eq!(indices("left"), vec![0, 1, 2]);
}

#[test]
fn a_concave_ngon_is_ear_clipped() {
    // An L of area 3 whose first corner a fan would cut across the notch from.
    let (_d, p) = stage(
        "#usda 1.0\ndef Mesh \"l\" {\n    int[] faceVertexCounts = [6]\n    int[] faceVertexIndices = [0, 1, 2, 3, 4, 5]\n    point3f[] points = [(2, 1, 0), (1, 1, 0), (1, 2, 0), (0, 2, 0), (0, 0, 0), (2, 0, 0)]\n}\n",
    );
    let s = load(&p, &opts()).unwrap();
    let m = &s.meshes[0];
    assert_eq!(m.indices.len(), 12);
    let mut area = 0.0;
    for t in m.indices.chunks_exact(3) {
        let q = |k: usize| glam::Vec3::from(m.positions[t[k] as usize]);
        let z = (q(1) - q(0)).cross(q(2) - q(0)).z / 2.0;
        assert!(z > 0.0, "triangle {t:?} wound against the polygon");
        area += z;
    }
    assert!((area - 3.0).abs() < 1e-5, "{area}");
}

#[test]
fn bad_topology_is_a_diagnostic_naming_the_prim() {
    let text = NGON.replace("[0, 1, 2, 3, 1, 4, 5, 6, 2, 7, 8, 9]", "[0, 1, 2, 3, 1, 4, 5, 6, 2, 7, 8, 42]");
    let (_d, p) = stage(&text);
    let s = load(&p, &opts()).unwrap();
    assert!(s.meshes.is_empty());
    let d = s.diagnostics.iter().find(|d| d.code == "mesh-invalid").expect("mesh-invalid");
    assert_eq!(d.severity, Severity::Error);
    assert_eq!(d.location, "/m");
    assert!(d.message.contains("faceVertexIndices[11] is 42 but there are 10 points"), "{}", d.message);
}

#[test]
fn instancing_and_point_instancers() {
    let (_d, p) = stage(
        r#"#usda 1.0
(
    metersPerUnit = 1
)
def Xform "proto" (active = false) {
    def Mesh "tri" {
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
    }
}
def Xform "a" (
    instanceable = true
    prepend references = </protoSrc>
) {
    double3 xformOp:translate = (10, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Xform "b" (
    instanceable = true
    prepend references = </protoSrc>
) {
    double3 xformOp:translate = (20, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
over "protoSrc" {
    def Mesh "quad" {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(0,0,0), (1,0,0), (1,1,0), (0,1,0)]
    }
}
def PointInstancer "pi" {
    point3f[] positions = [(0, 5, 0), (0, 6, 0), (0, 7, 0)]
    int[] protoIndices = [0, 0, 0]
    rel prototypes = [</pi/Protos/p0>]
    def Scope "Protos" {
        def Xform "p0" {
            def Mesh "tri" {
                int[] faceVertexCounts = [3]
                int[] faceVertexIndices = [0, 1, 2]
                point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
            }
        }
    }
}
"#,
    );
    let s = load(&p, &opts()).unwrap();
    assert_eq!(
        s.meshes.len(),
        2,
        "one shared prototype quad and one instanced triangle: {:?}",
        s.meshes.iter().map(|m| &m.name).collect::<Vec<_>>()
    );
    let quad = s.meshes.iter().position(|m| m.indices.len() == 6).unwrap();
    let tri = s.meshes.iter().position(|m| m.indices.len() == 3).unwrap();
    let xs: Vec<f32> = s.instances.iter().filter(|i| i.mesh == quad).map(|i| i.transform[3][0]).collect();
    assert_eq!(xs, vec![10.0, 20.0]);
    let ys: Vec<f32> = s.instances.iter().filter(|i| i.mesh == tri).map(|i| i.transform[3][1]).collect();
    assert_eq!(ys, vec![5.0, 6.0, 7.0], "the point instancer's three instances; its prototype is not drawn by itself");
}

#[test]
fn preview_surface_inputs_and_textures() {
    let dir = tempfile::tempdir().unwrap();
    let mut img = image::RgbaImage::new(4, 2);
    for (x, _, p) in img.enumerate_pixels_mut() {
        *p = image::Rgba([x as u8 * 60, 128, 255, 255]);
    }
    img.save(dir.path().join("tex.png")).unwrap();
    let text = r#"#usda 1.0
(
    metersPerUnit = 1
)
def Material "M" {
    token outputs:surface.connect = </M/S.outputs:surface>
    def Shader "S" {
        uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor.connect = </M/T.outputs:rgb>
        float inputs:roughness.connect = </M/T.outputs:g>
        float inputs:metallic = 1.5
        float inputs:clearcoat = 0.5
        float inputs:clearcoatRoughness = 0.2
        float inputs:opacity = 0.4
        float inputs:ior = 1.33
        color3f inputs:emissiveColor = (2, 1, 0)
        normal3f inputs:normal.connect = </M/N.outputs:rgb>
        token outputs:surface
    }
    def Shader "T" {
        uniform token info:id = "UsdUVTexture"
        asset inputs:file = @tex.png@
        float4 inputs:scale = (0.5, 0.5, 0.5, 1)
        token inputs:wrapS = "mirror"
        token inputs:wrapT = "clamp"
        token inputs:sourceColorSpace = "raw"
        float2 inputs:st.connect = </M/R.outputs:result>
        float3 outputs:rgb
        float outputs:g
    }
    def Shader "N" {
        uniform token info:id = "UsdUVTexture"
        asset inputs:file = @tex.png@
        float4 inputs:scale = (2, 2, 2, 1)
        float4 inputs:bias = (-1, -1, -1, 0)
        float2 inputs:st.connect = </M/R.outputs:result>
        float3 outputs:rgb
    }
    def Shader "R" {
        uniform token info:id = "UsdPrimvarReader_float2"
        token inputs:varname = "st"
        float2 outputs:result
    }
    def Material "Missing" {
        token outputs:surface.connect = </M/Missing/S.outputs:surface>
        def Shader "S" {
            uniform token info:id = "UsdPreviewSurface"
            float inputs:roughness.connect = </M/Missing/T.outputs:r>
            token outputs:surface
        }
        def Shader "T" {
            uniform token info:id = "UsdUVTexture"
            asset inputs:file = @nope.png@
            float4 inputs:fallback = (0.25, 0, 0, 1)
            float outputs:r
        }
    }
}
def Mesh "a" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
    texCoord2f[] primvars:st = [(0,0), (1,0), (0,1)] (interpolation = "vertex")
    rel material:binding = </M>
}
def Mesh "b" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
    rel material:binding = </M/Missing>
}
"#;
    let p = dir.path().join("m.usda");
    std::fs::write(&p, text).unwrap();
    let s = load(&p, &opts()).unwrap();
    let m = material(&s, "M");
    assert_eq!(m.layers.len(), 2);
    let (coat, base) = (&m.layers[0], &m.layers[1]);
    assert_eq!(coat.macro_.density, Param::Constant(0.5));
    assert!(close(coat.surface.roughness.factor(), 0.2));
    assert!(coat.surface.normal.is_some(), "the clearcoat shares the base normal");
    assert!(close(coat.medium.specular.ior, 1.33) && close(base.medium.specular.ior, 1.33));
    let alb = base.medium.albedo.texture().expect("albedo texture");
    assert_eq!((alb.channels, alb.factor), (Channels::Rgb, [0.5, 0.5, 0.5]));
    let rough = base.surface.roughness.texture().expect("roughness texture");
    assert_eq!((rough.channels, rough.factor), (Channels::G, 0.5));
    assert_eq!(base.medium.metalness, Param::Constant(1.0), "1.5 clamped");
    assert!(has_diag(&s, "parameter-out-of-range", "metallic"));
    assert_eq!(base.macro_.density, Param::Constant(0.4));
    assert_eq!(m.alpha, AlphaMode::Blend);
    assert_eq!(m.emission, Param::Constant([2.0, 1.0, 0.0]));
    let n = base.surface.normal.as_ref().expect("normal map");
    assert!(close(n.factor, 1.0), "scale 2 bias -1 is the model's own encoding");
    let t = &s.textures[alb.texture];
    assert_eq!((t.info.width, t.info.height), (4, 2));
    assert_eq!(t.info.color_space, ColorSpace::Linear, "sourceColorSpace raw");
    assert_eq!((t.info.sampler.wrap_s, t.info.sampler.wrap_t), (Wrap::MirroredRepeat, Wrap::ClampToEdge));
    assert!(close(t.pixels.get(1)[0], 60.0 / 255.0), "raw: stored values");
    let missing = material(&s, "Missing");
    assert_eq!(missing.layers[0].surface.roughness, Param::Constant(0.25), "the fallback's r");
    assert!(has_diag(&s, "texture-missing", "nope.png"), "{:#?}", s.diagnostics);
}

/// Subsurface on a solid object is diffuse reflection of its colour, mixed into the base
/// albedo by the weight (the shader ball's bubblegum is opaque pink, not translucent);
/// thin-walled, it is diffuse transmission.
#[test]
fn subsurface_is_diffuse_reflection_on_solids_and_transmission_when_thin_walled() {
    let shader = |name: &str, extra: &str| {
        format!(
            r#"def Material "{name}" {{
    token outputs:mtlx:surface.connect = </{name}/S.outputs:out>
    def Shader "S" {{
        uniform token info:id = "ND_standard_surface_surfaceshader"
        float inputs:base = 1
        color3f inputs:base_color = (0.2, 0.2, 0.2)
        color3f inputs:subsurface_color = (1, 0.2, 0.5)
        {extra}
        token outputs:out
    }}
}}
"#
        )
    };
    let mesh = |name: &str| {
        format!(
            r#"def Mesh "m{name}" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
    rel material:binding = </{name}>
}}
"#
        )
    };
    let mut text = String::from("#usda 1.0\n");
    for (name, extra) in [
        ("Solid", "float inputs:subsurface = 1"),
        ("Half", "float inputs:subsurface = 0.5"),
        ("Thin", "float inputs:subsurface = 1\n        bool inputs:thin_walled = 1"),
    ] {
        text += &shader(name, extra);
        text += &mesh(name);
    }
    let (_d, p) = stage(&text);
    let s = load(&p, &opts()).unwrap();
    let solid = &material(&s, "Solid").layers[0];
    assert_eq!(solid.medium.albedo, Param::Constant([1.0, 0.2, 0.5]), "the subsurface colour reflected");
    assert_eq!(solid.medium.diffuse_transmission.factor(), 0.0, "a solid transmits nothing diffusely");
    let half = &material(&s, "Half").layers[0];
    let a = half.medium.albedo.factor();
    assert!(
        half.medium.albedo.texture().is_none() && [0.6, 0.2, 0.35].iter().zip(a).all(|(e, v)| close(*e, v)),
        "mixed by the weight: {a:?}"
    );
    let thin = &material(&s, "Thin").layers[0];
    assert_eq!(thin.medium.albedo, Param::Constant([0.2, 0.2, 0.2]));
    assert_eq!(thin.medium.diffuse_transmission.factor(), 1.0);
    assert_eq!(thin.medium.diffuse_transmission_color, Param::Constant([1.0, 0.2, 0.5]));
}

#[test]
fn open_pbr_and_standard_surface_from_the_mtlx_context() {
    let (_d, p) = stage(
        r#"#usda 1.0
(
    metersPerUnit = 0.01
)
def Material "Open" {
    token outputs:mtlx:surface.connect = </Open/S.outputs:out>
    token outputs:surface.connect = </Open/P.outputs:surface>
    def Shader "P" {
        uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor = (0, 1, 0)
        token outputs:surface
    }
    def Shader "S" {
        uniform token info:id = "ND_open_pbr_surface_surfaceshader"
        color3f inputs:base_color = (0.5, 0.25, 1)
        float inputs:base_weight = 0.5
        float inputs:base_metalness = 0.25
        float inputs:specular_roughness = 0.4
        float inputs:specular_ior = 1.7
        float inputs:coat_weight = 1
        float inputs:coat_roughness = 0.1
        float inputs:fuzz_weight = 0.5
        color3f inputs:fuzz_color = (1, 0, 0)
        float inputs:thin_film_weight = 1
        float inputs:thin_film_thickness = 0.6
        float inputs:transmission_weight = 0.8
        color3f inputs:transmission_color = (1, 0.5, 0.5)
        float inputs:transmission_depth = 10
        float inputs:emission_luminance = 100
        color3f inputs:emission_color = (1, 1, 0)
        token outputs:out
    }
}
def Material "Std" {
    token outputs:mtlx:surface.connect = </Std/S.outputs:out>
    def Shader "S" {
        uniform token info:id = "ND_standard_surface_surfaceshader"
        float inputs:base = 1
        color3f inputs:base_color = (0.2, 0.3, 0.4)
        float inputs:metalness = 1
        float inputs:specular_roughness = 0.15
        float inputs:coat = 0.5
        float inputs:thin_film_thickness = 500
        float inputs:thin_film_IOR = 1.3
        token outputs:out
    }
}
def Mesh "a" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
    rel material:binding = </Open>
}
def Mesh "b" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
    rel material:binding = </Std>
}
"#,
    );
    let s = load(&p, &opts()).unwrap();
    let o = material(&s, "Open");
    let names: Vec<&str> = o.layers.iter().map(|l| l.name.as_str()).collect();
    assert_eq!(names, ["fuzz", "coat", "base"], "fuzz over coat over base");
    let base = &o.layers[2];
    assert_eq!(base.medium.albedo, Param::Constant([0.25, 0.125, 0.5]), "the mtlx shader, not the preview one");
    assert!(close(base.medium.metalness.factor(), 0.25) && close(base.surface.roughness.factor(), 0.4));
    assert!(close(base.medium.specular.ior, 1.7));
    assert!(close(o.layers[1].medium.specular.ior, 1.6), "OpenPBR's coat IOR default");
    assert_eq!(o.layers[0].medium.sheen.color, Param::Constant([0.5, 0.0, 0.0]));
    let tf = base.thin_film.as_ref().unwrap();
    assert!(close(tf.thickness_min, 600.0), "micrometres to nanometres: {tf:?}");
    assert!(close(base.medium.transmittance.factor(), 0.8));
    assert!(close(base.medium.absorption.distance.unwrap(), 0.1), "10 cm in metres");
    assert_eq!(o.emission, Param::Constant([100.0, 100.0, 0.0]));
    let st = material(&s, "Std");
    assert_eq!(st.layers.iter().map(|l| l.name.as_str()).collect::<Vec<_>>(), ["coat", "base"]);
    let b = &st.layers[1];
    assert_eq!(b.medium.albedo, Param::Constant([0.2, 0.3, 0.4]));
    assert_eq!(b.medium.metalness, Param::Constant(1.0));
    let tf = b.thin_film.as_ref().unwrap();
    assert!(close(tf.thickness_min, 500.0) && close(tf.ior, 1.3), "nanometres as they are: {tf:?}");
}

#[test]
fn the_layered_schema_authored_in_usda() {
    let (_d, p) = stage(
        r#"#usda 1.0
(
    metersPerUnit = 0.01
)
def Material "Car" {
    token outputs:surface.connect = </Car/L.outputs:surface>
    def Shader "L" (
        prepend apiSchemas = ["LacquerLayeredAPI", "LacquerLayerAPI:clearcoat", "LacquerLayerAPI:flakes", "LacquerLayerAPI:base"]
    ) {
        uniform token info:id = "lacquer_layered"
        float inputs:layer:clearcoat:roughness = 0.05
        float inputs:layer:clearcoat:transmittance = 1
        color3f inputs:layer:clearcoat:albedo = (0, 0, 0)
        float inputs:layer:clearcoat:thickness = 0.2
        float inputs:layer:flakes:density = 0.3
        float inputs:layer:flakes:metalness = 1
        float inputs:layer:flakes:roughness = 0.4
        color3f inputs:layer:base:albedo = (0.6, 0, 0)
        float inputs:layer:base:thinFilmIntensity = 1
        float inputs:layer:base:thinFilmThicknessMax = 700
        token inputs:alphaMode = "mask"
        float inputs:alphaCutoff = 0.3
        token inputs:transmissionPath = "refraction"
        token outputs:surface
    }
}
def Mesh "a" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
    rel material:binding = </Car>
}
"#,
    );
    let s = load(&p, &opts()).unwrap();
    let m = material(&s, "Car");
    assert_eq!(m.layers.iter().map(|l| l.name.as_str()).collect::<Vec<_>>(), ["clearcoat", "flakes", "base"]);
    assert!(close(m.layers[0].surface.roughness.factor(), 0.05));
    assert!(close(m.layers[0].macro_.thickness.factor(), 0.002), "0.2 cm in metres");
    assert!(close(m.layers[1].macro_.density.factor(), 0.3));
    assert_eq!(m.layers[1].medium.metalness, Param::Constant(1.0));
    assert_eq!(m.layers[2].medium.albedo, Param::Constant([0.6, 0.0, 0.0]));
    assert_eq!(m.layers[2].surface.roughness, Param::Constant(1.0), "the schema's default");
    let tf = m.layers[2].thin_film.as_ref().unwrap();
    assert_eq!((tf.thickness_min, tf.thickness_max, tf.ior), (100.0, 700.0, 1.3));
    assert_eq!(m.alpha, AlphaMode::Mask { cutoff: 0.3 });
    assert_eq!(m.transmission, lacquer_schema::TransmissionPath::Refraction);
}

#[test]
fn the_codeless_schema_registers_in_usd_core() {
    // usd-core itself, with the schema's folder on PXR_PLUGINPATH_NAME: the API schemas
    // exist and give the model's defaults.
    let python = lacquer_importer::usd::client::python_candidates().into_iter().next().unwrap();
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../schemas/usd");
    let out = std::process::Command::new(python)
        .env("PXR_PLUGINPATH_NAME", dir)
        .arg("-c")
        .arg(
            "from pxr import Usd\n\
             r = Usd.SchemaRegistry()\n\
             d = r.FindAppliedAPIPrimDefinition('LacquerLayerAPI')\n\
             s = Usd.Stage.CreateInMemory(); p = s.DefinePrim('/S', 'Shader')\n\
             p.ApplyAPI('LacquerLayerAPI', 'base'); p.ApplyAPI('LacquerLayeredAPI')\n\
             print(Usd.SchemaRegistry.IsMultipleApplyAPISchema('LacquerLayerAPI'), d is not None,\n\
                   p.GetAttribute('inputs:layer:base:ior').Get(), p.GetAttribute('inputs:alphaMode').Get())\n",
        )
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(text.trim(), "True True 1.5 opaque", "stderr: {}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn lights_and_dome_environment() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("sky.hdr"), b"not really").unwrap();
    let text = r#"#usda 1.0
(
    metersPerUnit = 1
)
def DistantLight "sun" {
    float inputs:intensity = 3
    float inputs:exposure = 1
    bool inputs:normalize = 1
    color3f inputs:color = (1, 0.5, 0.25)
    float3 xformOp:rotateXYZ = (-90, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}
def SphereLight "bulb" {
    float inputs:intensity = 10
    float inputs:radius = 0.5
    double3 xformOp:translate = (1, 2, 3)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def RectLight "panel" {
    float inputs:intensity = 2
    float inputs:width = 2
    float inputs:height = 3
}
def SphereLight "spot" (
    prepend apiSchemas = ["ShapingAPI"]
) {
    float inputs:intensity = 5
    bool inputs:normalize = 1
    float inputs:shaping:cone:angle = 30
    float inputs:shaping:cone:softness = 0.5
}
def DomeLight "dome" {
    asset inputs:texture:file = @sky.hdr@
}
def CylinderLight "tube" {
}
"#;
    let p = dir.path().join("l.usda");
    std::fs::write(&p, text).unwrap();
    let s = load(&p, &opts()).unwrap();
    assert_eq!(s.lights.len(), 4);
    match s.lights[3].kind {
        lacquer_schema::LightKind::Spot { inner_cone_angle, outer_cone_angle } => {
            assert!(close(outer_cone_angle, 30f32.to_radians()) && close(inner_cone_angle, 15f32.to_radians()));
        }
        k => panic!("ShapingAPI's cone makes a spot: {k:?}"),
    }
    assert!(close(s.lights[3].intensity, 5.0 / 4.0), "normalized sphere: L / (4π r²) x π r²");
    let sun = &s.lights[0];
    assert_eq!(sun.kind, lacquer_schema::LightKind::Directional);
    assert!(close(sun.intensity, 6.0), "normalized: the illuminance is intensity x 2^exposure");
    assert_eq!(sun.color, [1.0, 0.5, 0.25]);
    assert!(close(sun.direction[1], -1.0), "rotated -90 about X: shining down {:?}", sun.direction);
    let bulb = &s.lights[1];
    assert_eq!(bulb.kind, lacquer_schema::LightKind::Point);
    assert_eq!(bulb.position, [1.0, 2.0, 3.0]);
    assert!(close(bulb.intensity, 10.0 * std::f32::consts::PI * 0.25));
    assert!(close(s.lights[2].intensity, 12.0));
    assert_eq!(
        s.environment,
        Some(lacquer_schema::environment::AssetEnvironment {
            texture: Some(lacquer_schema::environment::EnvironmentImage::File(
                dir.path().join("sky.hdr").canonicalize().unwrap()
            )),
            scale: [1.0; 3],
        })
    );
    assert!(has_diag(&s, "light-unsupported", "CylinderLight"));
}

// ---------------------------------------------------------------------------------------
// Failures: bad stages, a crashing or hanging bridge.

#[test]
fn a_stage_usd_cannot_open_gives_usds_message() {
    let (_d, p) = stage("#usda 1.0\ndef Xform \"a\" {\n    float x = \n");
    let e = load(&p, &opts()).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, ImportError::UsdStage { .. }), "{e:?}");
    assert!(text.starts_with(&p.display().to_string()), "{text}");
    assert!(text.contains("stage.usda:3:5: Expected }"), "USD's own message: {text}");
    assert!(!text.contains("pxrInternal"), "without the C++ noise: {text}");

    let dir = tempfile::tempdir().unwrap();
    let c = dir.path().join("garbage.usdc");
    std::fs::write(&c, b"PXR-USDC not really a crate file at all").unwrap();
    let e = load(&c, &opts()).unwrap_err();
    assert!(matches!(e, ImportError::UsdStage { .. }) && e.to_string().contains("garbage.usdc"), "{e}");
    let z = dir.path().join("noise.usdz");
    std::fs::write(&z, (0..5000u32).map(|i| (i.wrapping_mul(2654435761) >> 13) as u8).collect::<Vec<u8>>()).unwrap();
    let e = load(&z, &opts()).unwrap_err();
    assert!(e.to_string().contains("noise.usdz: USD cannot open the stage: "), "{e}");

    let e = load(Path::new("/no/such/stage.usda"), &opts()).unwrap_err();
    assert!(matches!(e, ImportError::Io { .. }) && e.to_string().contains("/no/such/stage.usda"), "{e}");
}

#[test]
fn a_bridge_that_crashes_mid_request_is_an_error_not_a_hang() {
    let mut b = Bridge::start(&test_ops()).unwrap();
    let t = Instant::now();
    let e = b.request(&serde_json::json!({"op": "crash"}), Duration::from_secs(60)).unwrap_err();
    assert!(t.elapsed() < Duration::from_secs(10));
    let text = format!("{e:?}");
    assert!(text.contains("closed its output") && text.contains("exit status: 3"), "{text}");

    // Killed from outside while it works on a request.
    let mut b = Bridge::start(&test_ops()).unwrap();
    let pid = b.pid();
    let killer = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(300));
        std::process::Command::new("kill").arg("-9").arg(pid.to_string()).status().unwrap();
    });
    let t = Instant::now();
    let e = b.request(&serde_json::json!({"op": "sleep", "seconds": 60}), Duration::from_secs(120)).unwrap_err();
    killer.join().unwrap();
    assert!(t.elapsed() < Duration::from_secs(10), "{:?}", t.elapsed());
    assert!(format!("{e:?}").contains("signal: 9"), "{e:?}");
    assert!(!b.alive());
}

#[test]
fn a_request_past_its_timeout_kills_the_bridge() {
    let mut b = Bridge::start(&test_ops()).unwrap();
    let t = Instant::now();
    let e = b.request(&serde_json::json!({"op": "sleep", "seconds": 60}), Duration::from_millis(500)).unwrap_err();
    assert!(t.elapsed() < Duration::from_secs(5), "{:?}", t.elapsed());
    assert!(
        format!("{e:?}").contains("did not answer a request within 0.5 s (--usd-timeout sets the limit); it was killed"),
        "{e:?}"
    );
    assert!(!b.alive(), "killed");
}

#[test]
fn one_bridge_serves_a_batch() {
    let (_d, p) = stage(NGON);
    load(&p, &opts()).unwrap();
    let pid = lacquer_importer::usd::bridge_pid().unwrap();
    for _ in 0..3 {
        load(&p, &opts()).unwrap();
    }
    assert_eq!(lacquer_importer::usd::bridge_pid().unwrap(), pid, "the same process");
}

#[test]
fn materials_only_reads_no_geometry() {
    let s = load(
        &wg("test_assets/TextureTransformTest/TextureTransformTest.usd"),
        &ImportOptions { geometry: false, ..Default::default() },
    )
    .unwrap();
    assert!(s.meshes.is_empty() && s.instances.is_empty());
    assert_eq!(s.materials.len(), 9);
    assert!(s.textures.iter().all(|t| t.info.width == 0 && t.info.stats.is_none()));
}

#[test]
fn test_only_requests_need_the_switch() {
    use lacquer_importer::usd::client::{python_candidates, BRIDGE_SOURCE, FRAME_MAGIC, TEST_OPS_ENV};
    use std::io::{Read, Write};
    // This side: without the switch only imports are sent.
    let mut b = Bridge::start(&BridgeOptions { test_ops: false, ..Default::default() }).unwrap();
    assert!(b.schema_registered, "usd-core read the layered schema before its folder was removed");
    let e = b.request(&serde_json::json!({"op": "sleep", "seconds": 60}), Duration::from_secs(60)).unwrap_err();
    assert!(format!("{e:?}").contains("is test-only (LACQUER_BRIDGE_TEST_OPS=1 enables it)"), "{e:?}");
    assert!(b.alive());

    // The bridge's side: without LACQUER_BRIDGE_TEST_OPS=1 it answers them as unknown ops at
    // once (here over --stdio, the protocol where descriptors cannot be passed).
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("bridge.py");
    std::fs::write(&script, BRIDGE_SOURCE).unwrap();
    let mut child = std::process::Command::new(&python_candidates()[0])
        .arg("-I")
        .arg(&script)
        .arg("--stdio")
        .env_remove(TEST_OPS_ENV)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let (mut to, mut from) = (child.stdin.take().unwrap(), child.stdout.take().unwrap());
    let mut read_frame = || {
        let mut head = [0u8; 8];
        from.read_exact(&mut head).unwrap();
        assert_eq!(head[..4], FRAME_MAGIC);
        let mut body = vec![0; u32::from_le_bytes(head[4..].try_into().unwrap()) as usize];
        from.read_exact(&mut body).unwrap();
        body
    };
    let hello: serde_json::Value = serde_json::from_slice(&read_frame()).unwrap();
    assert_eq!(hello["protocol"], 2, "{hello}");
    for op in ["sleep", "crash"] {
        let body = serde_json::to_vec(&serde_json::json!({"op": op, "seconds": 60})).unwrap();
        to.write_all(&[&FRAME_MAGIC[..], &(body.len() as u32).to_le_bytes(), &body].concat()).unwrap();
        to.flush().unwrap();
        let t = Instant::now();
        let response = read_frame();
        assert!(t.elapsed() < Duration::from_secs(10), "{op}: {:?}", t.elapsed());
        let hlen = u32::from_le_bytes(response[..4].try_into().unwrap()) as usize;
        let header: serde_json::Value = serde_json::from_slice(&response[4..4 + hlen]).unwrap();
        assert_eq!(header["error"]["message"], format!("unknown op '{op}'"), "{header}");
    }
    drop(to);
    assert!(child.wait().unwrap().success(), "it quits at the end of its input");
}

#[test]
fn a_texture_outside_the_folder_is_refused_like_gltfs() {
    let dir = tempfile::tempdir().unwrap();
    let sub = dir.path().join("asset");
    std::fs::create_dir(&sub).unwrap();
    image::RgbaImage::from_pixel(1, 1, image::Rgba([9, 9, 9, 255])).save(dir.path().join("outside.png")).unwrap();
    let text = r#"#usda 1.0
def Material "M" {
    token outputs:surface.connect = </M/S.outputs:surface>
    def Shader "S" {
        uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor.connect = </M/T.outputs:rgb>
        token outputs:surface
    }
    def Shader "T" {
        uniform token info:id = "UsdUVTexture"
        asset inputs:file = @../outside.png@
        float3 outputs:rgb
    }
}
def Mesh "a" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
    rel material:binding = </M>
}
"#;
    let p = sub.join("stage.usda");
    std::fs::write(&p, text).unwrap();
    let e = load(&p, &opts()).unwrap_err();
    assert!(matches!(e, ImportError::Refused { .. }), "{e:?}");
    assert_eq!(
        e.to_string(),
        format!(
            "{}: /M/T.inputs:file refers to \"../outside.png\", which is refused: it resolves to {}, outside the asset's folder and every allowed root (refused; --allow-root DIR allows a folder, --allow-outside-textures everything)",
            p.display(),
            dir.path().canonicalize().unwrap().join("outside.png").display()
        )
    );
    let allowed = load(&p, &ImportOptions { allow_outside_textures: true, ..opts() }).unwrap();
    assert_eq!(allowed.textures[0].info.width, 1);
    // Materials only reads no image: the refusal is a diagnostic.
    let s = load(&p, &ImportOptions { geometry: false, ..opts() }).unwrap();
    assert!(s.diagnostics.iter().any(|d| d.code == "texture-refused" && d.severity == Severity::Error), "{:?}", s.diagnostics);
}

/// Layers from outside the allowed roots are refused before the stage is composed: a
/// reference to `../outside.usda` names it, and imports with its folder as a root. A
/// sublayer through a symbolic link out of the folder is refused the same way.
#[test]
fn composition_outside_the_allowed_roots_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let sub = dir.path().join("asset");
    std::fs::create_dir(&sub).unwrap();
    let mesh = "def Mesh \"a\" {\n    int[] faceVertexCounts = [3]\n    int[] faceVertexIndices = [0, 1, 2]\n    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n}\n";
    std::fs::write(
        dir.path().join("outside.usda"),
        format!("#usda 1.0\n(\n    defaultPrim = \"W\"\n)\ndef Xform \"W\" {{\n{mesh}}}\n"),
    )
    .unwrap();
    let p = sub.join("stage.usda");
    std::fs::write(&p, "#usda 1.0\ndef Xform \"X\" (\n    prepend references = @../outside.usda@\n)\n{\n}\n").unwrap();
    let e = load(&p, &opts()).unwrap_err();
    assert!(matches!(e, ImportError::Refused { .. }), "{e:?}");
    let msg = e.to_string();
    let real = dir.path().canonicalize().unwrap().join("outside.usda");
    assert!(msg.starts_with(&p.display().to_string()), "{msg}");
    assert!(msg.contains("\"../outside.usda\"") && msg.contains(&real.display().to_string()), "{msg}");
    assert!(msg.contains("outside the asset's folder and every allowed root"), "{msg}");
    let allowed = load(&p, &ImportOptions { allow_roots: vec![dir.path().to_path_buf()], ..opts() }).unwrap();
    assert_eq!(tris(&allowed), 1);

    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(dir.path().join("outside.usda"), sub.join("link.usda")).unwrap();
        let q = sub.join("sublayer.usda");
        std::fs::write(&q, "#usda 1.0\n(\n    subLayers = [@./link.usda@]\n)\n").unwrap();
        let msg = load(&q, &opts()).unwrap_err().to_string();
        assert!(msg.contains("\"./link.usda\"") && msg.contains(&real.display().to_string()), "{msg}");
    }
}

/// The rule is implemented twice (Rust for every file the importer opens, the bridge for
/// the layers usd-core would open): both give the same verdict, in the same words, on the
/// same cases.
#[cfg(unix)]
#[test]
fn the_bridge_and_the_importer_apply_the_same_access_rule() {
    use lacquer_importer::access::{Policy, Refusal};
    let dir = tempfile::tempdir().unwrap();
    let (root, other) = (dir.path().join("root"), dir.path().join("other"));
    std::fs::create_dir_all(root.join("sub")).unwrap();
    std::fs::create_dir(&other).unwrap();
    std::fs::write(root.join("in.usda"), "#usda 1.0\n").unwrap();
    std::fs::write(other.join("out.usda"), "#usda 1.0\n").unwrap();
    std::os::unix::fs::symlink(other.join("out.usda"), root.join("link.usda")).unwrap();
    std::os::unix::fs::symlink(root.join("in.usda"), other.join("back.usda")).unwrap();
    let c = std::ffi::CString::new(root.join("pipe.usda").as_os_str().as_encoded_bytes()).unwrap();
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    std::fs::create_dir(root.join("dir.usda")).unwrap();
    let cases = ["in.usda", "sub/../in.usda", "link.usda", "../other/out.usda", "../other/back.usda", "pipe.usda", "dir.usda"];
    let paths: Vec<PathBuf> = cases.iter().map(|c| root.join(c)).collect();
    let mut b = Bridge::start(&test_ops()).unwrap();
    for extra in [vec![], vec![other.clone()]] {
        let policy = Policy::new(&root, &extra, false);
        let roots: Vec<String> = policy.roots().unwrap().iter().map(|r| r.display().to_string()).collect();
        let req = serde_json::json!({"op": "access", "roots": roots, "paths": paths.iter().map(|p| p.display().to_string()).collect::<Vec<_>>()});
        let (header, _) = b.request(&req, Duration::from_secs(30)).unwrap();
        let verdicts = header["verdicts"].as_array().unwrap();
        let mut refused = 0;
        for ((case, path), verdict) in cases.iter().zip(&paths).zip(verdicts) {
            let rust = match policy.check(path) {
                Ok(_) => None,
                Err(r @ Refusal::Io { .. }) => panic!("{case}: {r}"),
                Err(r) => Some(r.to_string()),
            };
            refused += rust.is_some() as usize;
            assert_eq!(rust.as_deref(), verdict.as_str(), "{case} with roots {roots:?}");
        }
        // Without `other`: the link out and ../other/out.usda, the FIFO and the folder.
        assert_eq!(refused, if extra.is_empty() { 4 } else { 2 }, "{verdicts:?}");
    }
    // No roots: anywhere, still regular files only.
    let req = serde_json::json!({"op": "access", "roots": null, "paths": [root.join("link.usda"), root.join("pipe.usda")]});
    let (header, _) = b.request(&req, Duration::from_secs(30)).unwrap();
    assert!(header["verdicts"][0].is_null(), "{header}");
    assert_eq!(
        header["verdicts"][1].as_str(),
        Some(Policy::everywhere().check(&root.join("pipe.usda")).unwrap_err().to_string().as_str())
    );
}

#[test]
fn textures_and_colours_in_other_colour_spaces_arrive_in_linear_rec709() {
    let dir = tempfile::tempdir().unwrap();
    let green = |p: &Path| exr::prelude::write_rgb_file(p, 2, 2, |_, _| (0.0f32, 1.0f32, 0.0f32)).unwrap();
    // Named by OCIO's file rule (the colour space in the file name), and by colorSpace metadata.
    green(&dir.path().join("wall.ACEScg.exr"));
    green(&dir.path().join("plain.exr"));
    let text = r#"#usda 1.0
def Material "named" {
    token outputs:surface.connect = </named/s.outputs:surface>
    def Shader "s" {
        uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor.connect = </named/t.outputs:rgb>
        color3f inputs:emissiveColor = (0.2, 0.4, 0.6) (colorSpace = "acescg")
        token outputs:surface
    }
    def Shader "t" {
        uniform token info:id = "UsdUVTexture"
        asset inputs:file = @wall.ACEScg.exr@
        float3 outputs:rgb
    }
}
def Material "tagged" {
    token outputs:surface.connect = </tagged/s.outputs:surface>
    def Shader "s" {
        uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor.connect = </tagged/t.outputs:rgb>
        token outputs:surface
    }
    def Shader "t" {
        uniform token info:id = "UsdUVTexture"
        asset inputs:file = @plain.exr@ (colorSpace = "lin_displayp3")
        float3 outputs:rgb
    }
}
def Material "untagged" {
    token outputs:surface.connect = </untagged/s.outputs:surface>
    def Shader "s" {
        uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor.connect = </untagged/t.outputs:rgb>
        token outputs:surface
    }
    def Shader "t" {
        uniform token info:id = "UsdUVTexture"
        asset inputs:file = @plain.exr@ (colorSpace = "no_such_space")
        float3 outputs:rgb
    }
}
def Mesh "m" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
    rel material:binding = </named>
}
def Mesh "n" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
    rel material:binding = </tagged>
}
def Mesh "o" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
    rel material:binding = </untagged>
}
"#;
    let p = dir.path().join("spaces.usda");
    std::fs::write(&p, text).unwrap();
    let s = load(&p, &opts()).unwrap();
    let texel = |m: &str| {
        let Param::Texture(b) = &material(&s, m).layers.last().unwrap().medium.albedo else { panic!("{m}: a texture") };
        (s.textures[b.texture].info.color_space, s.textures[b.texture].pixels.get(0))
    };
    let near = |a: [f32; 3], b: [f32; 3], what: &str| {
        assert!((0..3).all(|i| (a[i] - b[i]).abs() < 1e-4), "{what}: {a:?} != {b:?}");
    };
    // ACEScg green is outside Rec.709 (MaterialX cmlib's acescg_to_lin_rec709, second
    // column: -0.621792, 1.140805, -0.128969), its negative components clipped.
    let (cs, t) = texel("named");
    assert_eq!(cs, ColorSpace::AcesCg);
    near([t[0], t[1], t[2]], [0.0, 1.140805, 0.0], "ACEScg green");
    let (cs, t) = texel("tagged");
    assert_eq!(cs, ColorSpace::LinDisplayP3);
    near([t[0], t[1], t[2]], [0.0, 1.042059, 0.0], "Display P3 green (-0.224930, 1.042059, -0.078648)");
    let (cs, t) = texel("untagged");
    assert_eq!(cs, ColorSpace::Linear, "an unknown space reads as auto: a float image is linear");
    near([t[0], t[1], t[2]], [0.0, 1.0, 0.0], "as stored");
    assert!(has_diag(&s, "colorspace-unknown", "no_such_space"));
    let Param::Constant(e) = material(&s, "named").emission else {
        panic!("a constant emission colour: {:?}", material(&s, "named").emission)
    };
    near(e, ColorSpace::AcesCg.to_rendering_space()([0.2, 0.4, 0.6]), "an ACEScg constant");
}

/// An internal reference (`references = </prim>`, no asset path: usd-wg's DrawModes.usd)
/// names no layer; the bridge's walk of the layers to check skips it.
#[test]
fn an_internal_reference_composes() {
    let (_dir, path) = stage(
        r#"#usda 1.0
(
    upAxis = "Y"
    metersPerUnit = 1
)
def Xform "original"
{
    def Mesh "quad"
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    }
}
def Xform "copy" (
    append references = </original>
)
{
    double3 xformOp:translate = (2, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
"#,
    );
    let scene = load(&path, &opts()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(scene.instances.len(), 2, "the original and its copy");
    let (lo, hi) = scene.bounds().unwrap();
    assert!(close(lo[0], 0.0) && close(hi[0], 3.0), "{lo:?} {hi:?}");
}

// ---------------------------------------------------------------------------------------
// MaterialX documents: read by the bridge with the MaterialX package (usd-core has no
// MaterialX plugin), referenced from USD or given alone.

const MTLX: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/mtlx");

fn mtlx(rel: &str) -> PathBuf {
    Path::new(MTLX).join(rel)
}

fn near3(a: [f32; 3], b: [f32; 3], tol: f32) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

fn base(m: &lacquer_schema::Material) -> &lacquer_schema::Layer {
    m.layers.last().unwrap()
}

/// A USD stage referencing two .mtlx documents binds their materials where it asks: the
/// node graph's texture (times a constant), normal map, folded constants, an unmappable
/// node and a missing texture, each with its diagnostic.
#[test]
fn mtlx_referenced_from_usd_binds_its_materials_and_node_graphs() {
    let s = load(&mtlx("scene.usda"), &opts()).unwrap();
    let bound = |mesh: &str| {
        let m = s.meshes.iter().find(|m| m.name == mesh).unwrap_or_else(|| panic!("no mesh {mesh}"));
        &s.materials[m.material.unwrap_or_else(|| panic!("{mesh} unbound: {:#?}", s.diagnostics))]
    };
    let painted = bound("painted_quad");
    assert_eq!(painted.name, "painted");
    let b = base(painted);
    // tiledimage (sRGB, tiling 2 x 3) times (0.5, 1, 1): the texture with that factor.
    let Param::Texture(albedo) = &b.medium.albedo else { panic!("albedo {:?}", b.medium.albedo) };
    assert!(near3(albedo.factor, [0.5, 1.0, 1.0], 1e-6), "{albedo:?}");
    assert_eq!(albedo.uv_transform.map(|t| t.scale), Some([2.0, 3.0]), "{albedo:?}");
    let tex = &s.textures[albedo.texture];
    assert!(tex.info.source.ends_with("checker.png") && tex.info.color_space == ColorSpace::Srgb, "{:?}", tex.info);
    assert_eq!((tex.info.width, tex.info.height), (4, 4));
    // normalmap with scale 0.5 over an image: the normal texture at strength 0.5.
    let n = b.surface.normal.as_ref().expect("normal map");
    assert!(close(n.factor, 0.5), "{n:?}");
    assert!(s.textures[n.texture].info.source.ends_with("flat_normal.png"));
    assert!(!has_diag(&s, "normal-encoding", "flat_normal"), "{:#?}", s.diagnostics);
    // constant 0.5 times 0.8, folded by the bridge.
    assert_eq!(b.surface.roughness, Param::Constant(0.4));
    // noise2d cannot be mapped: specular falls back to standard_surface's default 1.
    assert_eq!(b.medium.specular.strength, Param::Constant(1.0));
    let d = s.diagnostics.iter().find(|d| d.code == "mtlx-node-unsupported").expect("noise2d named");
    for needle in ["graph.mtlx", "NG_painted/grain", "noise2d", "'specular'", "SR_painted", "default 1.0"] {
        assert!(d.message.contains(needle) || d.location.contains(needle), "{needle}: {d:?}");
    }
    // The missing texture: its default 0.25, the document, node and input named.
    assert_eq!(b.medium.metalness, Param::Constant(0.25));
    let d = s.diagnostics.iter().find(|d| d.code == "texture-missing").expect("missing texture named");
    let text = format!("{} {}", d.location, d.message);
    for needle in ["graph.mtlx", "NG_painted/lost", "inputs:metalness", "no_such_map.png", "0.25"] {
        assert!(text.contains(needle), "{needle}: {text}");
    }

    // The second document: ACEScg by the document, one input sRGB; gltf_pbr.
    let g = bound("gltf_quad");
    assert_eq!(g.name, "acescg_gltf");
    let gb = base(g);
    let Param::Constant(c) = gb.medium.albedo else { panic!("{:?}", gb.medium.albedo) };
    // ACEScg (0.5, 0.2, 0.1) in linear Rec.709 (the AP1 -> Rec.709 matrix).
    assert!(near3(c, [0.7198, 0.1620, 0.0775], 2e-3), "{c:?}");
    assert_eq!(gb.medium.metalness, Param::Constant(0.0));
    assert_eq!(gb.surface.roughness, Param::Constant(0.4));
    // emissive (1, 1, 1) sRGB is linear 1, times emissive_strength 2.
    let Param::Constant(e) = g.emission else { panic!("{:?}", g.emission) };
    assert!(near3(e, [2.0; 3], 1e-4), "{e:?}");
}

/// A .mtlx given alone: every material it defines, each on a preview sphere.
#[test]
fn mtlx_alone_gives_its_materials_on_preview_spheres() {
    let s = load(&mtlx("spaces.mtlx"), &opts()).unwrap();
    assert_eq!(s.materials.len(), 2, "{:?}", s.materials.iter().map(|m| &m.name).collect::<Vec<_>>());
    assert_eq!(s.meshes.len(), 2);
    assert_eq!(s.instances.len(), 2);
    let p = material(&s, "preview");
    let b = base(p);
    // UsdPreviewSurface as a MaterialX node: the same mapping as USD's own.
    assert_eq!(b.medium.albedo, Param::Constant([0.2, 0.4, 0.6]), "lin_rec709 on the input overrides the document's ACEScg");
    assert_eq!(b.medium.metalness, Param::Constant(1.0));
    assert_eq!(b.surface.roughness, Param::Constant(0.6));
    assert!(s.meshes.iter().all(|m| m.material.is_some()));
}

/// A document that does not parse: an error naming it, no crash, the stage still imports
/// (its binding falls back to the default material, said so).
#[test]
fn mtlx_that_does_not_parse_is_a_diagnostic() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(mtlx("broken.mtlx"), dir.path().join("broken.mtlx")).unwrap();
    let p = dir.path().join("stage.usda");
    std::fs::write(
        &p,
        r#"#usda 1.0
def Scope "MaterialX" ( references = @./broken.mtlx@</MaterialX> ) {}
def Mesh "tri" ( prepend apiSchemas = ["MaterialBindingAPI"] ) {
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
    rel material:binding = </MaterialX/Materials/SR>
}
"#,
    )
    .unwrap();
    let s = load(&p, &opts()).unwrap();
    let d = s.diagnostics.iter().find(|d| d.code == "mtlx-unreadable").unwrap_or_else(|| panic!("{:#?}", s.diagnostics));
    assert_eq!(d.severity, Severity::Error);
    assert!(d.message.contains("broken.mtlx") && d.message.contains("does not parse"), "{d:?}");
    assert!(has_diag(&s, "material-binding-unresolved", "/MaterialX/Materials/SR"), "{:#?}", s.diagnostics);
    assert_eq!(s.meshes.len(), 1);
    // Alone, the same document: the error, no materials.
    let alone = load(&dir.path().join("broken.mtlx"), &opts()).unwrap();
    assert!(alone.materials.is_empty());
    assert!(has_diag(&alone, "mtlx-unreadable", "broken.mtlx"));
}

/// A .mtlx outside the asset's folder is refused as every other layer is.
#[test]
fn mtlx_outside_the_asset_folder_is_refused() {
    let outer = tempfile::tempdir().unwrap();
    std::fs::copy(mtlx("spaces.mtlx"), outer.path().join("spaces.mtlx")).unwrap();
    let inner = outer.path().join("asset");
    std::fs::create_dir(&inner).unwrap();
    let p = inner.join("stage.usda");
    std::fs::write(&p, "#usda 1.0\ndef Scope \"MaterialX\" ( references = @../spaces.mtlx@</MaterialX> ) {}\n").unwrap();
    let e = load(&p, &opts()).unwrap_err();
    assert!(matches!(e, ImportError::Refused { .. }) && e.to_string().contains("spaces.mtlx"), "{e}");
}

/// The usd-wg MaterialX test assets: UsdPreviewSurface and Standard Surface documents with
/// a fileprefix and a texture that is not there.
#[test]
#[cfg_attr(not(lacquer_shared_assets), ignore = "needs ../shared/assets (absent)")]
fn usd_wg_materialx_test_documents() {
    let plastic = load(&shared_wg("test_assets/MaterialXTest/usd_preview_surface_plastic.mtlx"), &opts()).unwrap();
    let b = base(material(&plastic, "USD_Plastic"));
    assert_eq!(b.medium.albedo, Param::Constant([0.10470402, 0.24188282, 0.818]));
    assert_eq!(b.surface.roughness, Param::Constant(0.32467532));
    let brass = load(&shared_wg("test_assets/MaterialXTest/standard_surface_brass_tiled.mtlx"), &opts()).unwrap();
    let m = material(&brass, "Tiled_Brass");
    let b = base(m);
    assert_eq!(b.medium.metalness, Param::Constant(1.0));
    assert_eq!(m.layers.len(), 2, "the coat over the base");
    // The roughness map: fileprefix ./textures/ and the value repeating it (as usdMtlx wanted).
    assert!(matches!(b.surface.roughness, Param::Texture(_)), "{:?}", b.surface.roughness);
    assert!(has_diag(&brass, "mtlx-fileprefix-repeated", "brass_roughness.jpg"), "{:#?}", brass.diagnostics);
    // basicTextured.usda references both; its teapot (../_common) is not in the subset.
    let s = load(&shared_wg("test_assets/MaterialXTest/basicTextured.usda"), &opts()).unwrap();
    assert!(
        !s.diagnostics.iter().any(|d| d.message.contains(".mtlx") && d.code == "composition-error"),
        "{:#?}",
        s.diagnostics
    );
}

/// The bridge imports MaterialX only when a stage names a .mtlx: its start and a stage
/// without one never pay for it.
#[test]
fn materialx_is_imported_only_when_a_document_is_met() {
    let mut b = Bridge::start(&test_ops()).unwrap();
    let loaded = |b: &mut Bridge| {
        let (h, _) = b.request(&serde_json::json!({"op": "modules"}), Duration::from_secs(30)).unwrap();
        h["materialx"].as_bool().unwrap()
    };
    assert!(!loaded(&mut b), "at the start");
    let (_d, plain) = stage("#usda 1.0\ndef Mesh \"m\" {}\n");
    let import = |p: &Path| serde_json::json!({"op": "import", "path": p.display().to_string(), "variants": [], "geometry": false, "roots": null});
    let (h, _) = b.request(&import(&plain), Duration::from_secs(60)).unwrap();
    assert!(h.get("error").is_none(), "{h}");
    assert!(!loaded(&mut b), "after a stage without MaterialX");
    let (h, _) = b.request(&import(&mtlx("scene.usda")), Duration::from_secs(60)).unwrap();
    assert!(h.get("error").is_none(), "{h}");
    assert_eq!(h["materials"].as_array().map(Vec::len), Some(2), "{h}");
    assert!(loaded(&mut b), "after a stage naming two .mtlx");
}
