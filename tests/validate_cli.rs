//! `lacquer validate` end to end: every check of the generated corpus fires, exit codes,
//! the JSON report against its checked-in schema, SARIF against the official 2.1.0
//! schema, JUnit, GitHub annotations, configuration, baselines, and `inspect --json`'s
//! diagnostics.

mod corpus;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use serde_json::Value;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn lacquer(cwd: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_lacquer"));
    c.current_dir(cwd);
    c
}

fn text(o: &Output) -> String {
    format!(
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

struct Corpus {
    dir: tempfile::TempDir,
    cases: Vec<corpus::Case>,
    /// `validate --format json` of the whole corpus.
    report: Value,
    output: Output,
}

fn corpus() -> &'static Corpus {
    static C: OnceLock<Corpus> = OnceLock::new();
    C.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let cases = corpus::write(dir.path());
        let output = lacquer(dir.path()).args(["validate", ".", "--format", "json"]).output().unwrap();
        let report = serde_json::from_slice(&output.stdout).unwrap_or_else(|e| panic!("{e}\n{}", text(&output)));
        Corpus { dir, cases, report, output }
    })
}

fn asset<'a>(report: &'a Value, uri_end: &str) -> &'a Value {
    report["assets"]
        .as_array()
        .unwrap()
        .iter()
        .find(|a| a["uri"].as_str().unwrap().ends_with(uri_end))
        .unwrap_or_else(|| panic!("no asset {uri_end}"))
}

fn codes_of(a: &Value) -> Vec<String> {
    a["issues"]["messages"].as_array().unwrap().iter().map(|m| m["code"].as_str().unwrap().to_string()).collect()
}

fn validator(schema_path: &Path) -> jsonschema::Validator {
    let schema: Value = serde_json::from_str(&std::fs::read_to_string(schema_path).unwrap()).unwrap();
    jsonschema::validator_for(&schema).unwrap()
}

fn schema_errors(v: &jsonschema::Validator, doc: &Value) -> Vec<String> {
    v.iter_errors(doc).map(|e| format!("{} at {}", e, e.instance_path)).collect()
}

#[test]
fn every_corpus_case_reports_its_codes_and_the_valid_ones_are_clean() {
    let c = corpus();
    assert_eq!(c.output.status.code(), Some(1), "{}", text(&c.output));
    let mut checked = 0;
    for case in &c.cases {
        let file = case.path.file_name().unwrap().to_str().unwrap();
        let a = asset(&c.report, &format!("{}/{file}", case.name));
        let found = codes_of(a);
        for want in case.expect {
            assert!(found.iter().any(|f| f == want), "{}: {want} not reported; found {found:?}", case.name);
        }
        if case.expect.is_empty() {
            assert_eq!(a["issues"]["numErrors"], 0, "{}: {found:?}", case.name);
            assert_eq!(a["issues"]["numWarnings"], 0, "{}: {found:?}", case.name);
        }
        checked += 1;
    }
    assert!(checked >= 35, "{checked} cases");
    assert_eq!(
        c.report["summary"]["assets"].as_u64().unwrap() as usize,
        c.cases.len(),
        "outside.bin is no asset; every case is one"
    );
}

#[test]
fn the_models_checks_point_at_the_material_and_its_parameter() {
    let a = asset(&corpus().report, "implausible_materials/implausible_materials.gltf");
    let messages = a["issues"]["messages"].as_array().unwrap();
    let find = |code: &str| messages.iter().find(|m| m["code"] == code).unwrap_or_else(|| panic!("no {code}: {messages:?}"));
    for (code, pointer, param) in [
        ("MAT_BASE_COLOR_TOO_DARK", "/materials/0", "medium/albedo"),
        ("MAT_ROUGHNESS_ZERO", "/materials/0", "surface/roughness"),
        ("MAT_METALLIC_FRACTIONAL", "/materials/1", "medium/metalness"),
        ("MAT_IOR_OUT_OF_RANGE", "/materials/1", "medium/specular/ior"),
    ] {
        let m = find(code);
        assert_eq!(m["pointer"], pointer, "{m}");
        assert_eq!(m["family"], "material", "{m}");
        assert!(m["message"].as_str().unwrap().contains(param), "{m}");
        assert!(m["region"]["line"].as_u64().is_some(), "a line in the .gltf: {m}");
    }
    let checks: Vec<&str> = a["checks"].as_array().unwrap().iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert!(checks.contains(&"material") && checks.contains(&"material.furnace"), "{checks:?}");
    let furnace = a["checks"].as_array().unwrap().iter().find(|c| c["name"] == "material.furnace").unwrap();
    assert_eq!(furnace["skipped"], "opt-in: --furnace");
    // With --furnace both materials are measured and conserve energy.
    let o = lacquer(corpus().dir.path())
        .args([
            "validate",
            "implausible_materials",
            "--furnace",
            "--format",
            "json",
            "--only",
            "LAYER_ENERGY_GAIN,LQ_CHECK_SKIPPED",
        ])
        .output()
        .unwrap();
    let report: Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}\n{}", text(&o)));
    let a = &report["assets"][0];
    assert_eq!(a["issues"]["messages"], serde_json::json!([]), "{a}");
    assert!(
        a["checks"].as_array().unwrap().iter().any(|c| c["name"] == "material.furnace" && c.get("skipped").is_none()),
        "{a}"
    );
}

#[test]
fn reports_validate_against_the_checked_in_schema() {
    let c = corpus();
    let v = validator(&root().join("schemas/lacquer-validation-report.schema.json"));
    assert_eq!(schema_errors(&v, &c.report), Vec::<String>::new());
    // The samples, with --report-dir: one glTF-Validator-shaped report per asset.
    let out = tempfile::tempdir().unwrap();
    let o =
        lacquer(&root()).args(["validate", "samples", "--format", "json", "--report-dir"]).arg(out.path()).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let run: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(schema_errors(&v, &run), Vec::<String>::new());
    let mut asset_schema: Value =
        serde_json::from_str(&std::fs::read_to_string(root().join("schemas/lacquer-validation-report.schema.json")).unwrap())
            .unwrap();
    asset_schema["$ref"] = "#/$defs/AssetReport".into();
    asset_schema.as_object_mut().unwrap().remove("properties");
    asset_schema.as_object_mut().unwrap().remove("required");
    asset_schema.as_object_mut().unwrap().remove("additionalProperties");
    let av = jsonschema::validator_for(&asset_schema).unwrap();
    let per_asset = out.path().join("samples/textured_normal.glb.report.json");
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(&per_asset).unwrap()).unwrap();
    assert_eq!(schema_errors(&av, &doc), Vec::<String>::new());
    for key in ["uri", "mimeType", "validatorVersion", "issues", "info"] {
        assert!(doc.get(key).is_some(), "glTF-Validator's {key} missing");
    }
    assert_eq!(doc["mimeType"], "model/gltf-binary");
    assert_eq!(run["summary"]["assets"], 16);
}

#[test]
fn exit_codes_name_what_went_wrong() {
    let c = corpus();
    let valid = c.dir.path().join("valid/valid.gltf");
    let o = lacquer(c.dir.path()).arg("validate").arg(&valid).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    // A missing input is exit 3, named, and the other inputs are still validated.
    let o = lacquer(c.dir.path())
        .args(["validate", "no/such.gltf", "node_loop/node_loop.gltf", "--format", "json"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    let r: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(codes_of(asset(&r, "no/such.gltf")), ["IO_ERROR"]);
    assert!(codes_of(asset(&r, "node_loop.gltf")).contains(&"NODE_LOOP".to_string()));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no/such.gltf"), "{}", text(&o));
    // Bad arguments and bad configuration are 2, like an unparsable flag.
    for args in [
        vec!["validate", "valid", "--fail-on", "sometimes"],
        vec!["validate", "valid", "--ignore", "NO_SUCH_CODE"],
        vec!["validate", "valid", "--format", "xml"],
        vec!["validate", "valid", "--no-such-flag"],
        vec!["validate", "--explain", "NO_SUCH_CODE"],
    ] {
        let o = lacquer(c.dir.path()).args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
    }
    let bad = c.dir.path().join("bad.toml");
    std::fs::write(&bad, "[validate]\nfail-on = \"often\"\n").unwrap();
    let o = lacquer(c.dir.path()).args(["validate", "valid", "--config"]).arg(&bad).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("bad.toml"), "{}", text(&o));
    // An information-only asset passes by default and fails under --fail-on info;
    // never passes anything.
    let o = lacquer(c.dir.path()).args(["validate", "extension_declared_unused"]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let o = lacquer(c.dir.path()).args(["validate", "extension_declared_unused", "--fail-on", "info"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let o = lacquer(c.dir.path()).args(["validate", "node_loop", "--fail-on", "never"]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
}

#[test]
fn sarif_validates_against_the_official_schema_with_regions_and_stable_fingerprints() {
    let c = corpus();
    let run = || {
        let o = lacquer(c.dir.path()).args(["validate", ".", "--format", "sarif"]).output().unwrap();
        assert_eq!(o.status.code(), Some(1), "{}", text(&o));
        serde_json::from_slice::<Value>(&o.stdout).unwrap()
    };
    let sarif = run();
    let v = validator(&root().join("tests/data/sarif-schema-2.1.0.json"));
    assert_eq!(schema_errors(&v, &sarif), Vec::<String>::new());
    let r = &sarif["runs"][0];
    let rules = r["tool"]["driver"]["rules"].as_array().unwrap();
    for rule in rules {
        for key in ["id", "name", "shortDescription", "fullDescription", "help", "defaultConfiguration", "properties"] {
            assert!(rule.get(key).is_some(), "rule {} lacks {key}", rule["id"]);
        }
        assert!(rule["help"]["markdown"].is_string());
    }
    let results = r["results"].as_array().unwrap();
    let find = |code: &str, uri_end: &str| {
        results
            .iter()
            .find(|x| {
                x["ruleId"] == code
                    && x["locations"][0]["physicalLocation"]["artifactLocation"]["uri"].as_str().unwrap().ends_with(uri_end)
            })
            .unwrap_or_else(|| panic!("no {code} result for {uri_end}"))
    };
    for x in results {
        let i = x["ruleIndex"].as_u64().unwrap() as usize;
        assert_eq!(rules[i]["id"], x["ruleId"]);
        assert!(
            !x["locations"][0]["physicalLocation"]["artifactLocation"]["uri"].as_str().unwrap().starts_with('/'),
            "relative to the root"
        );
    }
    // A .gltf pointer becomes the line and column of the key in the pretty-printed file.
    let loop_ = find("NODE_LOOP", "node_loop/node_loop.gltf");
    let region = &loop_["locations"][0]["physicalLocation"]["region"];
    let file = std::fs::read_to_string(c.dir.path().join("node_loop/node_loop.gltf")).unwrap();
    let line = file.lines().nth(region["startLine"].as_u64().unwrap() as usize - 1).unwrap();
    let col = region["startColumn"].as_u64().unwrap() as usize - 1;
    assert!(line[col..].starts_with('{'), "NODE_LOOP /nodes/1 points at {line:?} column {col}");
    // Binary files: startLine 1 and the byte offset.
    let glb = find("GLB_LENGTH_MISMATCH", "glb_length_mismatch.glb");
    assert_eq!(glb["locations"][0]["physicalLocation"]["region"]["startLine"], 1);
    assert_eq!(glb["locations"][0]["physicalLocation"]["region"]["byteOffset"], 8);
    // Fingerprints do not change between runs.
    let prints = |s: &Value| {
        s["runs"][0]["results"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x["partialFingerprints"]["lacquer/v1"].clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(prints(&sarif), prints(&run()));
}

#[test]
fn junit_and_github_annotations() {
    let c = corpus();
    let out = c.dir.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    let o = lacquer(c.dir.path())
        .args(["validate", "node_loop", "valid", "--format"])
        .arg(format!("junit={}", out.join("j.xml").display()))
        .args(["--format", "github"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let xml = std::fs::read_to_string(out.join("j.xml")).unwrap();
    assert_eq!(xml.matches("<testsuite ").count(), 2, "{xml}");
    assert!(xml.contains("<testcase classname=\"node_loop/node_loop.gltf\" name=\"gltf.nodes\""), "{xml}");
    assert!(xml.contains("<failure type=\"NODE_LOOP\""), "{xml}");
    let valid_suite = &xml[xml.find("name=\"valid/valid.gltf\" tests").unwrap()..];
    assert!(
        valid_suite.starts_with("name=\"valid/valid.gltf\" tests=\"14\" failures=\"0\" errors=\"0\" skipped=\"2\""),
        "{valid_suite}"
    );
    let gh = String::from_utf8_lossy(&o.stdout);
    assert!(
        gh.lines()
            .any(|l| l.starts_with("::error file=node_loop/node_loop.gltf,line=") && l.contains(",title=NODE_LOOP::/nodes/")),
        "{gh}"
    );
    // A check that did not run is <skipped>, never a silent pass.
    let o = lacquer(c.dir.path()).args(["validate", "node_loop", "--no-resources", "--format", "junit"]).output().unwrap();
    let xml = String::from_utf8_lossy(&o.stdout);
    assert!(xml.contains("name=\"gltf.accessor-data\" file=\"node_loop/node_loop.gltf\" time=\"0\">\n      <skipped message=\"--no-resources\"/>"), "{xml}");
}

#[test]
fn max_issues_truncates_the_list_but_not_the_counts_and_baseline_keeps_only_new_issues() {
    let c = corpus();
    let o = lacquer(c.dir.path())
        .args(["validate", "min_max_mismatch", "--max-issues", "1", "--format", "json"])
        .output()
        .unwrap();
    let r: Value = serde_json::from_slice(&o.stdout).unwrap();
    let issues = &r["assets"][0]["issues"];
    assert_eq!(issues["truncated"], true);
    assert_eq!(issues["messages"].as_array().unwrap().len(), 1);
    assert_eq!(issues["numErrors"], 2, "min x and max y, both counted: {issues}");
    // A baseline of the same run leaves nothing new: exit 0.
    let base = c.dir.path().join("base.json");
    let o = lacquer(c.dir.path())
        .args(["validate", "node_loop", "--format"])
        .arg(format!("json={}", base.display()))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let o = lacquer(c.dir.path())
        .args(["validate", "node_loop", "two_parents", "--format", "json", "--baseline"])
        .arg(&base)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "two_parents is new: {}", text(&o));
    let r: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(asset(&r, "node_loop.gltf")["issues"]["numErrors"], 0);
    assert!(asset(&r, "node_loop.gltf")["issues"]["baselined"].as_u64().unwrap() >= 2);
    assert!(asset(&r, "two_parents.gltf")["issues"]["numErrors"].as_u64().unwrap() >= 1);
}

#[test]
fn configuration_from_lacquer_toml_yaml_and_flags() {
    let c = corpus();
    let cfg = tempfile::tempdir().unwrap();
    let asset_dir = cfg.path().join("assets/deep");
    std::fs::create_dir_all(&asset_dir).unwrap();
    std::fs::copy(c.dir.path().join("node_loop/node_loop.gltf"), asset_dir.join("node_loop.gltf")).unwrap();
    std::fs::copy(c.dir.path().join("node_loop/node_loop.bin"), asset_dir.join("node_loop.bin")).unwrap();
    std::fs::write(cfg.path().join("lacquer.toml"), "[validate]\n[validate.severity]\nNODE_LOOP = \"info\"\n").unwrap();
    // Found two folders up: NODE_LOOP is information, so the run passes.
    let o = lacquer(cfg.path()).args(["validate", "assets/deep/node_loop.gltf", "--format", "json"]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let r: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["assets"][0]["issues"]["numInfos"].as_u64().unwrap(), 2);
    // The command line wins over the file.
    let o = lacquer(cfg.path()).args(["validate", "assets", "--severity", "NODE_LOOP=error"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    // glTF-Validator's own YAML config.
    let yaml = cfg.path().join("gv.yaml");
    std::fs::write(&yaml, "max-issues: 0\nignore:\n  - NODE_LOOP\n").unwrap();
    let o = lacquer(cfg.path()).args(["validate", "assets", "--config"]).arg(&yaml).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    // --only keeps just that code.
    let o = lacquer(c.dir.path())
        .args(["validate", "min_max_mismatch", "--only", "ACCESSOR_MAX_MISMATCH", "--format", "json"])
        .output()
        .unwrap();
    let r: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(codes_of(&r["assets"][0]), ["ACCESSOR_MAX_MISMATCH"]);
}

#[test]
fn list_rules_and_explain_read_the_code_table() {
    let o = lacquer(&root()).args(["validate", "--list-rules", "--format", "json"]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let rules: Vec<Value> = serde_json::from_slice(&o.stdout).unwrap();
    // The table's rules, and usd-core's validators where the bridge runs (tests/validate_usd.rs).
    let table = rules.iter().filter(|r| !r["code"].as_str().unwrap().contains(':')).count();
    assert_eq!(table, lacquer_schema::codes::RULES.len());
    assert!(rules.iter().any(|r| r["code"] == "GLTF_URI_OUTSIDE_ASSET" && r["severity"] == 0));
    let o = lacquer(&root()).args(["validate", "--list-rules"]).output().unwrap();
    assert!(String::from_utf8_lossy(&o.stdout).lines().any(|l| l.starts_with("NODE_LOOP ")));
    let o = lacquer(&root()).args(["validate", "--explain", "ACCESSOR_VECTOR3_NON_UNIT"]).output().unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("0.00674") && s.contains("Source: glTF-Validator"), "{s}");
}

#[test]
fn inspect_json_carries_the_diagnostics_and_still_validates() {
    let dir = tempfile::tempdir().unwrap();
    let mut doc = corpus::triangle(Some("t.bin"));
    doc["extensionsUsed"] = serde_json::json!(["KHR_materials_ior"]);
    doc["materials"] = serde_json::json!([{"extensions": {"KHR_materials_ior": {"ior": 0.5}}}]);
    std::fs::write(dir.path().join("t.bin"), corpus::triangle_bin()).unwrap();
    std::fs::write(dir.path().join("t.gltf"), serde_json::to_vec(&doc).unwrap()).unwrap();
    let o = lacquer(dir.path()).args(["inspect", "t.gltf", "--json"]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let d = &v["diagnostics"][0];
    assert_eq!(d["code"], "parameter-out-of-range", "{v}");
    assert_eq!(d["severity"], "warning");
    let schema = validator(&root().join("schemas/lacquer-material.schema.json"));
    assert_eq!(schema_errors(&schema, &v), Vec::<String>::new());
}

/// Runs `cmd`, killing it after `secs`: a hang fails the test instead of stalling it.
#[cfg(unix)]
fn output_within(cmd: &mut Command, secs: u64) -> Output {
    let mut child = cmd.stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped()).spawn().unwrap();
    let start = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed().as_secs() > secs {
            child.kill().unwrap();
            panic!("validate hung for {secs} s");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    child.wait_with_output().unwrap()
}

#[cfg(unix)]
#[test]
fn a_fifo_as_input_or_buffer_is_reported_and_never_read() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["pipe.bin", "input.gltf"] {
        let status = Command::new("mkfifo").arg(dir.path().join(name)).status().unwrap();
        assert!(status.success());
    }
    std::fs::write(dir.path().join("uses_pipe.gltf"), serde_json::to_vec(&corpus::triangle(Some("pipe.bin"))).unwrap())
        .unwrap();
    let o = output_within(lacquer(dir.path()).args(["validate", "uses_pipe.gltf", "input.gltf", "--format", "json"]), 60);
    assert_eq!(o.status.code(), Some(3), "the FIFO input is unreadable: {}", text(&o));
    let r: Value = serde_json::from_slice(&o.stdout).unwrap();
    let pipe = asset(&r, "uses_pipe.gltf");
    assert!(
        pipe["issues"]["messages"]
            .as_array()
            .unwrap()
            .iter()
            .any(|m| m["code"] == "IO_ERROR" && m["message"].as_str().unwrap().contains("not a regular file")),
        "{pipe}"
    );
    assert_eq!(codes_of(asset(&r, "input.gltf")), ["IO_ERROR"]);
}

#[test]
#[cfg_attr(not(lacquer_shared_assets), ignore = "needs ../shared/assets (absent)")]
fn usd_stages_run_usd_validation_and_the_importer() {
    let stage = root().join("../shared/assets/usd-wg/test_assets/MaterialXTest/basic.usda");
    assert!(stage.is_file(), "{} missing", stage.display());
    let o = lacquer(&root()).arg("validate").arg(&stage).args(["--format", "json"]).output().unwrap();
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", text(&o));
    let r: Value = serde_json::from_slice(&o.stdout).unwrap();
    let a = &r["assets"][0];
    assert_eq!(a["mimeType"], "model/vnd.usda");
    let checks = a["checks"].as_array().unwrap();
    for name in ["usd.validation", "usd.lacquer", "import", "render.shader"] {
        assert!(checks.iter().any(|c| c["name"] == name && c.get("skipped").is_none()), "{name}: {a}");
    }
    assert!(!codes_of(a).contains(&"LQ_CHECK_SKIPPED".to_string()), "{a}");
}

/// RENDER_NAN_PIXELS from a real render: a point light of 3e38 W (finite, so the importer
/// takes it) 0.3 units in front of the triangle overflows f32 in the shader's inverse-square
/// falloff, and the turntable `--render` draws on the adapter has infinite pixels; the
/// report names the frame and the first pixel. The same light at 10 W gives a clean frame.
#[test]
fn a_render_with_infinite_pixels_is_render_nan_pixels() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("t.bin"), corpus::triangle_bin()).unwrap();
    let write = |name: &str, intensity: f64| {
        let mut doc = corpus::triangle(Some("t.bin"));
        doc["extensionsUsed"] = serde_json::json!(["KHR_lights_punctual"]);
        doc["extensions"] =
            serde_json::json!({"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": intensity}]}});
        doc["nodes"]
            .as_array_mut()
            .unwrap()
            .push(serde_json::json!({"translation": [0.4, 0.3, 0.3], "extensions": {"KHR_lights_punctual": {"light": 0}}}));
        doc["scenes"][0]["nodes"] = serde_json::json!([0, 1]);
        let path = dir.path().join(name);
        std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
        path
    };
    let hot = write("hot.gltf", 3e38);
    let mild = write("mild.gltf", 10.0);
    let o = lacquer(dir.path()).arg("validate").args([&hot, &mild]).args(["--render", "--format", "json"]).output().unwrap();
    let r: Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}\n{}", text(&o)));
    let (a, b) = (asset(&r, "hot.gltf"), asset(&r, "mild.gltf"));
    for x in [a, b] {
        let turntable = x["checks"].as_array().unwrap().iter().find(|c| c["name"] == "render.turntable").unwrap();
        assert!(turntable.get("skipped").is_none(), "the turntable rendered: {x}");
    }
    let nan: Vec<&Value> =
        a["issues"]["messages"].as_array().unwrap().iter().filter(|m| m["code"] == "RENDER_NAN_PIXELS").collect();
    assert!(!nan.is_empty(), "{a}");
    let m = nan[0];
    assert_eq!(m["severity"], 0, "an error: {m}");
    let message = m["message"].as_str().unwrap();
    assert!(message.contains("of a 4-frame 64x64 turntable has") && message.contains("NaN, infinite or negative"), "{m}");
    let pixel = &m["pixel"];
    assert!(pixel["x"].as_u64().unwrap() < 64 && pixel["y"].as_u64().unwrap() < 64, "{m}");
    assert!(message.ends_with(&format!("the first at ({}, {})", pixel["x"], pixel["y"])), "{m}");
    assert_eq!(o.status.code(), Some(1), "an error is exit 1: {}", text(&o));
    assert!(!codes_of(b).iter().any(|c| c == "RENDER_NAN_PIXELS"), "{b}");
}
