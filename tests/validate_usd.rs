//! `lacquer validate` on USD stages, on real usd-core: UsdValidation's errors under their
//! identifiers verbatim, with sites; Lacquer's own USD checks; the importer's USD
//! diagnostics through the code table, once; without a bridge the checks are skipped.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn text(o: &Output) -> String {
    format!(
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn validate(args: &[&Path]) -> (Output, Value) {
    let o =
        Command::new(env!("CARGO_BIN_EXE_lacquer")).arg("validate").args(args).args(["--format", "json"]).output().unwrap();
    let r = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}\n{}", text(&o)));
    (o, r)
}

fn messages(a: &Value) -> &Vec<Value> {
    a["issues"]["messages"].as_array().unwrap()
}

fn with_code<'a>(a: &'a Value, code: &str) -> Vec<&'a Value> {
    messages(a).iter().filter(|m| m["code"] == code).collect()
}

fn check<'a>(a: &'a Value, name: &str) -> &'a Value {
    a["checks"].as_array().unwrap().iter().find(|c| c["name"] == name).unwrap_or_else(|| panic!("no check {name}: {a}"))
}

const MESH: &str = "int[] faceVertexCounts = [3]\n int[] faceVertexIndices = [0, 1, 2]\n point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n";

/// A stage with: no defaultPrim nor metersPerUnit, a binding without MaterialBindingAPI, a
/// gprim with no material, a texture whose file does not resolve, read through an st the
/// mesh lacks, and a shader id the importer cannot map.
fn broken_stage(dir: &Path) -> PathBuf {
    let path = dir.join("broken.usda");
    let text = format!(
        r#"#usda 1.0
(
    upAxis = "Y"
)
def Xform "Root"
{{
    def Mesh "Ball"
    {{
        {MESH}
        rel material:binding = </Root/Mat>
    }}
    def Mesh "Bare" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {{
        {MESH}
    }}
    def Mesh "Odd" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {{
        {MESH}
        rel material:binding = </Root/OddMat>
    }}
    def Material "Mat"
    {{
        token outputs:surface.connect = </Root/Mat/PS.outputs:surface>
        def Shader "PS"
        {{
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor.connect = </Root/Mat/Tex.outputs:rgb>
            token outputs:surface
        }}
        def Shader "Tex"
        {{
            uniform token info:id = "UsdUVTexture"
            asset inputs:file = @missing.png@
            float2 inputs:st.connect = </Root/Mat/Reader.outputs:result>
            float3 outputs:rgb
        }}
        def Shader "Reader"
        {{
            uniform token info:id = "UsdPrimvarReader_float2"
            string inputs:varname = "st"
            float2 outputs:result
        }}
    }}
    def Material "OddMat"
    {{
        token outputs:surface.connect = </Root/OddMat/S.outputs:surface>
        def Shader "S"
        {{
            uniform token info:id = "SomeStudioSurface"
            token outputs:surface
        }}
    }}
}}
"#
    );
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn usd_validation_errors_keep_their_identifiers_sites_and_severities() {
    let dir = tempfile::tempdir().unwrap();
    let stage = broken_stage(dir.path());
    let (o, r) = validate(&[&stage]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let a = &r["assets"][0];
    assert!(check(a, "usd.validation").get("skipped").is_none(), "{a}");
    assert!(with_code(a, "LQ_CHECK_SKIPPED").is_empty(), "{a}");

    let default_prim = with_code(a, "usdValidation:StageMetadataChecker.MissingDefaultPrim");
    assert_eq!(default_prim.len(), 1, "{a}");
    let m = default_prim[0];
    assert_eq!((m["severity"].as_u64(), m["family"].as_str()), (Some(0), Some("usd")), "{m}");
    assert_eq!(m["source"]["engine"], "UsdValidation");
    assert_eq!(m["source"]["code"], "usdValidation:StageMetadataChecker");
    assert!(m["message"].as_str().unwrap().contains("defaultPrim"), "{m}");

    let binding = with_code(a, "usdShadeValidators:MaterialBindingApiAppliedValidator.MissingMaterialBindingAPI");
    assert_eq!(binding.len(), 1, "only Ball lacks the API: {a}");
    assert_eq!(binding[0]["usd"]["primPath"], "/Root/Ball");
    assert!(binding[0]["usd"]["layer"].as_str().unwrap().ends_with("broken.usda"), "{}", binding[0]);

    assert_eq!(with_code(a, "usdGeomValidators:StageMetadataChecker.MissingMetersPerUnitMetadata").len(), 1, "{a}");
    let missing_ref = with_code(a, "usdUtilsValidators:MissingReferenceValidator.UnresolvableDependency");
    assert_eq!(missing_ref.len(), 1, "{a}");
    assert!(missing_ref[0]["message"].as_str().unwrap().contains("missing.png"));
}

#[test]
fn lacquer_usd_checks_and_importer_diagnostics_report_once() {
    let dir = tempfile::tempdir().unwrap();
    let stage = broken_stage(dir.path());
    let (_, r) = validate(&[&stage]);
    let a = &r["assets"][0];
    assert!(check(a, "usd.lacquer").get("skipped").is_none(), "{a}");

    let unbound = with_code(a, "USD_GPRIM_UNBOUND");
    assert_eq!(unbound.len(), 1, "Bare alone binds nothing: {a}");
    assert_eq!(unbound[0]["usd"]["primPath"], "/Root/Bare");
    assert_eq!(unbound[0]["severity"], 1);

    let primvar = with_code(a, "USD_PRIMVAR_MISSING");
    assert_eq!(primvar.len(), 1, "{a}");
    assert_eq!(primvar[0]["usd"]["primPath"], "/Root/Ball");
    let msg = primvar[0]["message"].as_str().unwrap();
    assert!(msg.contains("'st'") && msg.contains("/Root/Mat/Reader"), "{msg}");

    // The importer's own findings, through the code table: the shader id it cannot map,
    // named, and the texture that does not resolve.
    let lossy = with_code(a, "LAYER_MAPPING_LOSSY");
    assert!(lossy.iter().any(|m| m["message"].as_str().unwrap().contains("SomeStudioSurface")), "{a}");
    assert_eq!(with_code(a, "TEX_UNREADABLE").len(), 1, "{a}");
    assert!(with_code(a, "LQ_IMPORT_DIAGNOSTIC").is_empty(), "{a}");
}

#[test]
fn a_clean_stage_has_no_usd_findings_and_usd_codes_filter_and_explain() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("clean.usda");
    std::fs::write(
        &path,
        format!(
            "#usda 1.0\n(\n defaultPrim = \"Root\"\n metersPerUnit = 1\n upAxis = \"Y\"\n)\ndef Xform \"Root\" (\n kind = \"component\"\n)\n{{\n def Mesh \"M\" (\n prepend apiSchemas = [\"MaterialBindingAPI\"]\n )\n {{\n {MESH} rel material:binding = </Root/Mat>\n }}\n def Material \"Mat\"\n {{\n token outputs:surface.connect = </Root/Mat/PS.outputs:surface>\n def Shader \"PS\"\n {{\n uniform token info:id = \"UsdPreviewSurface\"\n color3f inputs:diffuseColor = (0.5, 0.5, 0.5)\n token outputs:surface\n }}\n }}\n}}\n"
        ),
    )
    .unwrap();
    let (o, r) = validate(&[&path]);
    let a = &r["assets"][0];
    let usd: Vec<_> = messages(a).iter().filter(|m| m["family"] == "usd").collect();
    assert!(usd.is_empty(), "{a}");
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));

    // A UsdValidation identifier works as a code in --ignore, verbatim.
    let stage = broken_stage(dir.path());
    let o = Command::new(env!("CARGO_BIN_EXE_lacquer"))
        .arg("validate")
        .arg(&stage)
        .args(["--format", "json", "--ignore", "usdValidation:StageMetadataChecker.MissingDefaultPrim"])
        .output()
        .unwrap();
    let r: Value = serde_json::from_slice(&o.stdout).unwrap();
    let a = &r["assets"][0];
    assert!(with_code(a, "usdValidation:StageMetadataChecker.MissingDefaultPrim").is_empty(), "{a}");
    assert_eq!(with_code(a, "usdGeomValidators:StageMetadataChecker.MissingMetersPerUnitMetadata").len(), 1, "{a}");
}

#[test]
fn without_a_bridge_usd_checks_are_skipped_never_passed() {
    let dir = tempfile::tempdir().unwrap();
    let stage = broken_stage(dir.path());
    let o = Command::new(env!("CARGO_BIN_EXE_lacquer"))
        .env("LACQUER_PYTHON", dir.path().join("no-such-python"))
        .arg("validate")
        .arg(&stage)
        .args(["--format", "json"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    let r: Value = serde_json::from_slice(&o.stdout).unwrap();
    let a = &r["assets"][0];
    for name in ["usd.validation", "usd.lacquer"] {
        assert!(check(a, name)["skipped"].as_str().unwrap().contains("USD bridge"), "{a}");
    }
    assert_eq!(with_code(a, "LQ_CHECK_SKIPPED").len(), 1, "{a}");
    assert!(!with_code(a, "LQ_BRIDGE_UNAVAILABLE").is_empty(), "{a}");
}

fn stage_with_points(dir: &Path, name: &str, points: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(
        &path,
        format!(
            "#usda 1.0\n(\n defaultPrim = \"Root\"\n metersPerUnit = 1\n upAxis = \"Y\"\n)\ndef Xform \"Root\"\n{{\n def Mesh \"M\"\n {{\n int[] faceVertexCounts = [3]\n int[] faceVertexIndices = [0, 1, 2]\n point3f[] points = [{points}]\n }}\n}}\n"
        ),
    )
    .unwrap();
    path
}

#[test]
fn render_scans_a_small_turntable_on_the_adapter_and_is_opt_in() {
    let dir = tempfile::tempdir().unwrap();
    let seen = stage_with_points(dir.path(), "seen.usda", "(-1, -1, 0), (1, -1, 0), (0, 1, 0)");
    // Three points on a line: bounds to frame, but no triangle covers a pixel.
    let flat = stage_with_points(dir.path(), "flat.usda", "(-1, 0, 0), (0, 0, 0), (1, 0, 0)");
    let o = Command::new(env!("CARGO_BIN_EXE_lacquer"))
        .arg("validate")
        .args([&seen, &flat])
        .args(["--format", "json", "--render"])
        .output()
        .unwrap();
    let r: Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}\n{}", text(&o)));
    let (a, b) = (&r["assets"][0], &r["assets"][1]);
    for x in [a, b] {
        assert!(check(x, "render.turntable").get("skipped").is_none(), "{x}");
        assert!(check(x, "render.shader").get("skipped").is_none(), "{x}");
        assert!(with_code(x, "RENDER_NAN_PIXELS").is_empty(), "{x}");
    }
    assert!(with_code(a, "RENDER_EMPTY_FRAME").is_empty(), "{a}");
    let empty = with_code(b, "RENDER_EMPTY_FRAME");
    assert_eq!(empty.len(), 1, "{b}");
    assert!(empty[0]["message"].as_str().unwrap().contains("metersPerUnit 1"), "{}", empty[0]);

    let (_, r) = validate(&[&seen]);
    let a = &r["assets"][0];
    assert_eq!(check(a, "render.turntable")["skipped"], "opt-in: --render", "{a}");
}

/// The usd-wg assets of ../shared: each UsdValidation identifier is reported as often as
/// usd-core's own run of every registered validator in a fresh Python finds it
/// (tools/usd-validation.py), folded occurrences counted.
#[test]
#[cfg_attr(not(lacquer_shared_assets), ignore = "needs ../shared/assets (absent)")]
fn usd_wg_assets_report_what_usd_cores_own_validation_finds() {
    use std::collections::BTreeMap;
    let base = root().join("../shared/assets/usd-wg");
    let stages = [
        base.join("full_assets/StandardShaderBall/standard_shader_ball_scene.usda"),
        base.join("test_assets/MaterialXTest/basic.usda"),
    ];
    for stage in &stages {
        let own = Command::new(root().join(".venv/bin/python"))
            .arg(root().join("tools/usd-validation.py"))
            .arg(stage)
            .output()
            .unwrap();
        assert!(own.status.success(), "{}", text(&own));
        let mut expected: BTreeMap<String, u64> = BTreeMap::new();
        for line in String::from_utf8_lossy(&own.stdout).lines() {
            *expected.entry(line.split('\t').nth(1).unwrap().to_string()).or_default() += 1;
        }
        let (o, r) = validate(&[stage]);
        assert!(matches!(o.status.code(), Some(0 | 1)), "{}", text(&o));
        let a = &r["assets"][0];
        assert!(check(a, "usd.validation").get("skipped").is_none(), "{a}");
        let mut got: BTreeMap<String, u64> = BTreeMap::new();
        for m in messages(a).iter().filter(|m| m["source"]["engine"] == "UsdValidation") {
            *got.entry(m["code"].as_str().unwrap().to_string()).or_default() += m["count"].as_u64().unwrap();
        }
        assert_eq!(got, expected, "{}", stage.display());
    }
}
