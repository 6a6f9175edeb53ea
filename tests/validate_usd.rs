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
    assert_usd_validation_sorted(a);
    // The same stage, the same report.
    assert_eq!(messages(&validate(&[&stage]).1["assets"][0]), messages(a));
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
        assert_usd_validation_sorted(a);
    }
}

/// UsdValidation's findings in a stable order (by identifier within a severity): its
/// validators run in parallel and report in any order.
fn assert_usd_validation_sorted(a: &Value) {
    let usd: Vec<(u64, &str)> = messages(a)
        .iter()
        .filter(|m| m["source"]["engine"] == "UsdValidation")
        .map(|m| (m["severity"].as_u64().unwrap(), m["code"].as_str().unwrap()))
        .collect();
    for s in 0..4 {
        let codes: Vec<&str> = usd.iter().filter(|(sev, _)| *sev == s).map(|(_, c)| *c).collect();
        assert!(codes.windows(2).all(|w| w[0] <= w[1]), "severity {s}: {codes:?}");
    }
}

fn lacquer_in(dir: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_lacquer"));
    c.current_dir(dir);
    c
}

/// A stage whose material has a variant set `look`: the authored `matte` is plausible, `glow`
/// a non-metal base colour of 0.99 (sRGB 254, over the guides' 240) and `gem` an IOR of 5
/// (the shader authors neither outside the variants: a local opinion would win over theirs).
fn material_variants_stage(dir: &Path) -> PathBuf {
    let variant = |name: &str, input: &str| {
        format!("        \"{name}\" {{\n            over \"PS\" {{\n                {input}\n            }}\n        }}\n")
    };
    let text = format!(
        r#"#usda 1.0
(
    defaultPrim = "Root"
    metersPerUnit = 1
    upAxis = "Y"
)

def Xform "Root"
{{
    def Material "Mat" (
        variants = {{
            string look = "matte"
        }}
        prepend variantSets = "look"
    )
    {{
        token outputs:surface.connect = </Root/Mat/PS.outputs:surface>

        def Shader "PS"
        {{
            uniform token info:id = "UsdPreviewSurface"
            token outputs:surface
        }}
    variantSet "look" = {{
{}{}{}    }}
    }}

    def Mesh "Ball" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {{
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
        uniform token subdivisionScheme = "none"
        rel material:binding = </Root/Mat>
    }}
}}
"#,
        variant("matte", "color3f inputs:diffuseColor = (0.5, 0.5, 0.5)"),
        variant("glow", "color3f inputs:diffuseColor = (0.99, 0.99, 0.99)"),
        variant("gem", "float inputs:ior = 5"),
    );
    let path = dir.join("material-variants.usda");
    std::fs::write(&path, text).unwrap();
    path
}

/// `--usd-variants all` runs the import and the material checks on each variant, not only
/// UsdValidation: a material plausible in the authored selection and implausible in two of
/// its variants is clean by default; with `--usd-variants all` each variant's finding is
/// reported once, naming its selection in the message and in `usd.variant`, and the
/// selected variant adds nothing.
#[test]
fn usd_variants_all_checks_each_variants_materials() {
    let dir = tempfile::tempdir().unwrap();
    let stage = material_variants_stage(dir.path());
    let run = |extra: &[&str]| {
        let o = lacquer_in(dir.path()).arg("validate").arg(&stage).args(["--format", "json"]).args(extra).output().unwrap();
        let r: Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}\n{}", text(&o)));
        assert!(matches!(o.status.code(), Some(0 | 1)), "{}", text(&o));
        r["assets"][0].clone()
    };
    let a = run(&[]);
    for code in ["MAT_BASE_COLOR_TOO_BRIGHT", "MAT_IOR_OUT_OF_RANGE"] {
        assert!(with_code(&a, code).is_empty(), "{code} in the authored selection: {a}");
    }
    // The importer sees the variants: `--variant look=glow` imports the bright one.
    let o = lacquer_in(dir.path())
        .arg("validate")
        .arg(&stage)
        .args(["--variant", "look=glow", "--format", "json"])
        .output()
        .unwrap();
    let r: Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}\n{}", text(&o)));
    assert_eq!(with_code(&r["assets"][0], "MAT_BASE_COLOR_TOO_BRIGHT").len(), 1, "{r}");

    let a = run(&["--usd-variants", "all"]);
    for (code, variant, says) in [
        ("MAT_BASE_COLOR_TOO_BRIGHT", "/Root/Mat{look=glow}", "brightest channel 254 sRGB > 240"),
        ("MAT_IOR_OUT_OF_RANGE", "/Root/Mat{look=gem}", "IOR 5 > 3"),
    ] {
        let found = with_code(&a, code);
        assert_eq!(found.len(), 1, "{code}: {a}");
        let m = found[0];
        assert_eq!(m["usd"]["variant"], variant, "{m}");
        // The importer names a USD material by its prim's name (or its displayName).
        assert_eq!(m["usd"]["primPath"], "Mat", "{m}");
        let message = m["message"].as_str().unwrap();
        assert!(message.contains(says) && message.ends_with(&format!("[variant {variant}]")), "{m}");
    }
    assert!(messages(&a).iter().all(|m| !m["message"].as_str().unwrap().contains("{look=matte}")), "{a}");
}

/// `--list-rules` and `--explain` know UsdValidation's validators without a stage: the
/// bridge lists usd-core's registry; without a bridge Lacquer's and glTF's rules are listed
/// and stderr says what is missing.
#[test]
fn list_rules_and_explain_know_usd_cores_validators_without_a_run() {
    let o = lacquer_in(&root()).args(["validate", "--list-rules", "--format", "json"]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let rules: Vec<Value> = serde_json::from_slice(&o.stdout).unwrap();
    let usd: Vec<&Value> = rules.iter().filter(|r| r["code"].as_str().unwrap().contains(':')).collect();
    assert!(usd.len() >= 20, "usd-core 26.11 registers 30 validators: {usd:?}");
    let geom = usd.iter().find(|r| r["code"] == "usdGeomValidators:StageMetadataChecker").expect("listed");
    assert_eq!(geom["family"], "usd");
    assert!(geom["description"].as_str().unwrap().contains("metersPerUnit"), "{geom}");
    assert!(geom["keywords"].as_array().unwrap().iter().any(|k| k == "UsdGeomValidators"), "{geom}");
    assert_eq!(rules.len() - usd.len(), lacquer_schema::codes::RULES.len());
    assert!(!String::from_utf8_lossy(&o.stderr).contains("not listed"), "{}", text(&o));

    let table = lacquer_in(&root()).args(["validate", "--list-rules"]).output().unwrap();
    assert!(String::from_utf8_lossy(&table.stdout).lines().any(|l| l.starts_with("usdShadeValidators:ShaderSdrCompliance ")));

    for code in
        ["usdGeomValidators:StageMetadataChecker", "usdGeomValidators:StageMetadataChecker.MissingMetersPerUnitMetadata"]
    {
        let o = lacquer_in(&root()).args(["validate", "--explain", code]).output().unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        let s = String::from_utf8_lossy(&o.stdout);
        assert!(s.starts_with(code) && s.contains("All stages must declare their 'upAxis' and 'metersPerUnit'."), "{s}");
    }
    let o = lacquer_in(&root()).args(["validate", "--explain", "usdNoSuch:Validator"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));

    // No bridge: the table's rules, and stderr says that USD's need usd-core.
    let dir = tempfile::tempdir().unwrap();
    let no_python = dir.path().join("no-such-python");
    let o = lacquer_in(&root())
        .env("LACQUER_PYTHON", &no_python)
        .args(["validate", "--list-rules", "--format", "json"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let rules: Vec<Value> = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(rules.len(), lacquer_schema::codes::RULES.len());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("UsdValidation's rules are not listed") && err.contains("usd-core"), "{err}");
    let o = lacquer_in(&root())
        .env("LACQUER_PYTHON", &no_python)
        .args(["validate", "--explain", "usdGeomValidators:StageMetadataChecker"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("usd-core"), "{}", text(&o));
}

const BARE_MESH: &str = "        def Mesh \"Bare\"\n        {\n            int[] faceVertexCounts = [3]\n            int[] faceVertexIndices = [0, 1, 2]\n            point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n        }\n";

/// nested.usda: /Root/Group/Bare (an unbound gprim) at line 14, column 9; top.usda
/// references it as /Asset.
fn nested_stages(dir: &Path) -> (PathBuf, PathBuf) {
    let nested = dir.join("nested.usda");
    let head = "#usda 1.0\n(\n    defaultPrim = \"Root\"\n    metersPerUnit = 1\n    upAxis = \"Y\"\n)\n\ndef Xform \"Root\" (\n    kind = \"component\"\n)\n{\n    def Xform \"Group\"\n    {\n";
    std::fs::write(&nested, format!("{head}{BARE_MESH}    }}\n}}\n")).unwrap();
    let top = dir.join("top.usda");
    std::fs::write(
        &top,
        "#usda 1.0\n(\n    defaultPrim = \"Asset\"\n    metersPerUnit = 1\n    upAxis = \"Y\"\n)\n\ndef Xform \"Asset\" (\n    kind = \"component\"\n    prepend references = @nested.usda@\n)\n{\n}\n",
    )
    .unwrap();
    (nested, top)
}

fn sarif_results(dir: &Path, stage: &Path) -> Vec<Value> {
    let o = lacquer_in(dir).arg("validate").arg(stage).args(["--format", "sarif"]).output().unwrap();
    let sarif: Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}\n{}", text(&o)));
    sarif["runs"][0]["results"].as_array().unwrap().clone()
}

fn unbound_location(results: &[Value]) -> &Value {
    let r = results.iter().find(|r| r["ruleId"] == "USD_GPRIM_UNBOUND").unwrap_or_else(|| panic!("{results:?}"));
    &r["locations"][0]["physicalLocation"]
}

/// SARIF regions of `.usda` prims: the line and column of the prim's `def` in the layer
/// that holds its strongest spec (another file under a reference); a usdc layer has none.
#[test]
fn sarif_regions_point_at_the_prims_def_in_its_usda_layer() {
    let dir = tempfile::tempdir().unwrap();
    let (nested, top) = nested_stages(dir.path());

    let (_, r) = validate(&[&nested]);
    let m = with_code(&r["assets"][0], "USD_GPRIM_UNBOUND")[0].clone();
    assert_eq!(m["usd"]["primPath"], "/Root/Group/Bare");
    assert_eq!((m["region"]["line"].as_u64(), m["region"]["column"].as_u64()), (Some(14), Some(9)), "{m}");
    let loc = unbound_location(&sarif_results(dir.path(), &nested)).clone();
    assert_eq!(loc["artifactLocation"]["uri"], "nested.usda", "{loc}");
    assert_eq!((loc["region"]["startLine"].as_u64(), loc["region"]["startColumn"].as_u64()), (Some(14), Some(9)));

    // Through a reference: the prim is /Asset/Group/Bare on the stage and /Root/Group/Bare
    // in nested.usda, where the region is.
    let (_, r) = validate(&[&top]);
    let m = with_code(&r["assets"][0], "USD_GPRIM_UNBOUND")[0].clone();
    assert_eq!(
        (m["usd"]["primPath"].as_str(), m["usd"]["specPath"].as_str()),
        (Some("/Asset/Group/Bare"), Some("/Root/Group/Bare"))
    );
    assert!(m["usd"]["layer"].as_str().unwrap().ends_with("nested.usda"), "{m}");
    let loc = unbound_location(&sarif_results(dir.path(), &top)).clone();
    assert_eq!(loc["artifactLocation"]["uri"], "nested.usda", "{loc}");
    assert_eq!((loc["region"]["startLine"].as_u64(), loc["region"]["startColumn"].as_u64()), (Some(14), Some(9)));
    let o = lacquer_in(dir.path()).arg("validate").arg(&top).args(["--format", "github"]).output().unwrap();
    let gh = String::from_utf8_lossy(&o.stdout);
    assert!(gh.lines().any(|l| l.starts_with("::warning file=nested.usda,line=14,col=9,title=USD_GPRIM_UNBOUND::")), "{gh}");

    // The same layer as usdc: binary, no region.
    let usdc = dir.path().join("nested.usdc");
    let o = Command::new(root().join(".venv/bin/python"))
        .args([
            "-c",
            "import sys; from pxr import Sdf; sys.exit(0 if Sdf.Layer.FindOrOpen(sys.argv[1]).Export(sys.argv[2]) else 1)",
        ])
        .arg(&nested)
        .arg(&usdc)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(!std::fs::read(&usdc).unwrap().starts_with(b"#usda"));
    let (_, r) = validate(&[&usdc]);
    let m = with_code(&r["assets"][0], "USD_GPRIM_UNBOUND")[0].clone();
    assert!(m.get("region").is_none(), "{m}");
    let loc = unbound_location(&sarif_results(dir.path(), &usdc)).clone();
    assert_eq!(loc["artifactLocation"]["uri"], "nested.usdc", "{loc}");
    assert_eq!(loc["region"], serde_json::json!({ "startLine": 1 }), "{loc}");
}

/// `--usd-variants all`: every variant of each set on the default prim's tree, one at a
/// time; findings only another variant has carry its selection; `--max-variants` caps it.
#[test]
fn usd_variants_all_validates_every_variant_with_a_cap() {
    let stage = root().join("tests/data/usd-variants.usda");
    let run = |extra: &[&str]| {
        let o = lacquer_in(&root()).arg("validate").arg(&stage).args(["--format", "json"]).args(extra).output().unwrap();
        let r: Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}\n{}", text(&o)));
        assert!(matches!(o.status.code(), Some(0 | 1)), "{}", text(&o));
        r["assets"][0].clone()
    };
    // The authored selection (look = bound) binds every gprim.
    let a = run(&[]);
    assert!(with_code(&a, "USD_GPRIM_UNBOUND").is_empty(), "{a}");
    assert!(check(&a, "usd.variants")["skipped"].as_str().unwrap().contains("--usd-variants all"), "{a}");

    let a = run(&["--usd-variants", "all"]);
    assert!(check(&a, "usd.variants").get("skipped").is_none(), "{a}");
    let unbound = with_code(&a, "USD_GPRIM_UNBOUND");
    assert_eq!(unbound.len(), 1, "{a}");
    let m = unbound[0];
    assert_eq!(m["usd"]["variant"], "/Root{look=bare}", "{m}");
    assert_eq!(m["usd"]["primPath"], "/Root/Ball");
    assert_eq!(m["usd"]["specPath"], "/Root{look=bare}Ball");
    assert!(m["message"].as_str().unwrap().ends_with("[variant /Root{look=bare}]"), "{m}");
    // The line of `def Mesh "Ball"` inside the bare variant.
    let text_lines: Vec<&str> = include_str!("data/usd-variants.usda").lines().collect();
    let line = text_lines.iter().position(|l| l.trim() == "def Mesh \"Ball\"").unwrap() + 1;
    assert_eq!(m["region"]["line"].as_u64(), Some(line as u64), "{m}");
    assert!(with_code(&a, "USD_VARIANTS_CAPPED").is_empty(), "{a}");

    // Two variants besides the selection (look = bare, size = big): a cap of 1 validates
    // the first and names the other.
    let a = run(&["--usd-variants", "all", "--max-variants", "1"]);
    assert_eq!(with_code(&a, "USD_GPRIM_UNBOUND").len(), 1, "{a}");
    let capped = with_code(&a, "USD_VARIANTS_CAPPED");
    assert_eq!(capped.len(), 1, "{a}");
    assert_eq!(capped[0]["severity"], 1);
    let msg = capped[0]["message"].as_str().unwrap();
    assert!(msg.starts_with("1 of the 2 variants of 2 variant sets") && msg.contains("/Root{size=big}"), "{msg}");
}
