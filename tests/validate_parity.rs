//! Parity with Khronos glTF-Validator (npm `gltf-validator`, installed by scripts/setup
//! into tools/node_modules and run through tools/gltf-validator.mjs): on the generated
//! corpus, the samples and ../shared/assets' glTF files, every error Khronos reports,
//! Lacquer reports with the same code, except the listed exceptions (each with its
//! reason). It also prints where Lacquer finds more.

mod corpus;

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::process::Command;

use serde_json::Value;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// (file name, Khronos code): errors Lacquer reports under another code, and why.
/// None today: every error code glTF-Validator reports on these files, Lacquer reports.
const EXCEPTIONS: &[(&str, &str, &str)] = &[];

/// glTF-Validator's reports of `files`, in order.
fn khronos(files: &[PathBuf]) -> Vec<Value> {
    let script = root().join("tools/gltf-validator.mjs");
    assert!(
        root().join("tools/node_modules/gltf-validator/package.json").is_file(),
        "Khronos glTF-Validator is not installed: run scripts/setup (npm install into tools/node_modules)"
    );
    let o = Command::new("node").arg(&script).args(files).output().expect("node runs (scripts/setup installs it)");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn codes(messages: &Value, errors_only: bool) -> BTreeSet<String> {
    messages
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| !errors_only || m["severity"] == 0)
        .map(|m| m["code"].as_str().unwrap().to_string())
        .collect()
}

#[test]
fn every_error_khronos_reports_lacquer_reports_with_the_same_code() {
    let dir = tempfile::tempdir().unwrap();
    let cases = corpus::write(dir.path());
    let mut files: Vec<PathBuf> = cases.iter().map(|c| c.path.clone()).collect();
    corpus::gltf_files(&root().join("samples"), &mut files);
    // The corpus and the samples always; ../shared's glTF files where they are (see
    // build/shared_assets.rs).
    if cfg!(lacquer_shared_assets) {
        let shared = root().join("../shared/assets");
        let before = files.len();
        corpus::gltf_files(&shared, &mut files);
        assert!(files.len() > before, "no glTF files under {}", shared.display());
    }

    let theirs = khronos(&files);
    let o = Command::new(env!("CARGO_BIN_EXE_lacquer")).args(["validate", "--format", "json"]).args(&files).output().unwrap();
    let ours: Value =
        serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stderr)));
    let ours = ours["assets"].as_array().unwrap();
    assert_eq!(ours.len(), files.len());

    let mut missing = Vec::new();
    let mut more = Vec::new();
    let mut khronos_errors = 0;
    let mut used = BTreeSet::new();
    for ((file, k), l) in files.iter().zip(&theirs).zip(ours) {
        let name = file.file_name().unwrap().to_str().unwrap();
        assert!(k.get("error").is_none(), "{name}: glTF-Validator failed: {k}");
        let k_errors = codes(&k["issues"]["messages"], true);
        let k_all = codes(&k["issues"]["messages"], false);
        let l_all = codes(&l["issues"]["messages"], false);
        let l_errors = codes(&l["issues"]["messages"], true);
        khronos_errors += k_errors.len();
        for code in &k_errors {
            if let Some(e) = EXCEPTIONS.iter().find(|(f, c, _)| *f == name && c == code) {
                used.insert(*e);
            } else if !l_all.contains(code) {
                missing.push(format!("{name}: {code} (Lacquer: {l_all:?})"));
            }
        }
        for code in l_errors.difference(&k_all) {
            more.push(format!("{name}: {code}"));
        }
    }
    eprintln!("Lacquer reports errors glTF-Validator does not:\n  {}", more.join("\n  "));
    for e in EXCEPTIONS {
        assert!(used.contains(e), "exception {e:?} is no longer needed: remove it");
    }
    assert!(missing.is_empty(), "errors glTF-Validator reports that Lacquer does not:\n  {}", missing.join("\n  "));
    assert!(khronos_errors >= 30, "the corpus should make Khronos report errors ({khronos_errors})");
    // Lacquer's own findings glTF-Validator cannot see.
    for expected in
        ["uri_outside.gltf: GLTF_URI_OUTSIDE_ASSET", "extension_required_unsupported.gltf: GLTF_EXT_REQUIRED_UNSUPPORTED"]
    {
        assert!(more.iter().any(|m| m == expected), "{expected} not among {more:?}");
    }
}
