//! The validator's interfaces held to both sides: the checked-in report schema against
//! the types, the code table against every code the importer emits, and a crashing check
//! against the rest of the run.

use std::path::{Path, PathBuf};

use lacquer_schema::codes;
use lacquer_validator::report::{self, Issue, Policy};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

#[test]
fn checked_in_report_schema_matches_the_types() {
    let path = repo().join(report::SCHEMA_PATH);
    let checked_in = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        checked_in == report::json_schema_text(),
        "{} is out of date with the report's types: run `lacquer schema --validation-report > {}`",
        path.display(),
        report::SCHEMA_PATH
    );
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The string codes passed to the importer's `warn(` / `diag(` (and `code: "..."`
/// literals), as written in the source.
fn emitted_string_codes(text: &str) -> Vec<String> {
    let mut found = Vec::new();
    for call in ["warn(", "diag(", "code: "] {
        let mut rest = text;
        while let Some(at) = rest.find(call) {
            rest = &rest[at + call.len()..];
            let mut args = rest.trim_start();
            if let Some(after) = args.strip_prefix("Severity::") {
                let comma = after.find(',').unwrap_or(0);
                args = after[comma + 1..].trim_start();
            }
            if let Some(lit) = args.strip_prefix('"') {
                let code: String = lit.chars().take_while(|c| *c != '"').collect();
                if !code.is_empty()
                    && code.chars().all(|c| {
                        c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-' || c == '_' || c.is_ascii_uppercase()
                    })
                {
                    found.push(code);
                }
            }
        }
    }
    found
}

#[test]
fn every_code_the_importer_and_cli_emit_is_in_the_table() {
    let mut files = Vec::new();
    rust_files(&repo().join("importer/src"), &mut files);
    rust_files(&repo().join("src"), &mut files);
    // The model's sanitize step (schemas/src/ranges.rs), which every importer runs; the code
    // table itself is what the codes are checked against.
    rust_files(&repo().join("schemas/src"), &mut files);
    files.retain(|f| !f.ends_with("schemas/src/codes.rs"));
    let mut codes_seen = std::collections::BTreeSet::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        for code in emitted_string_codes(&text) {
            let mapped = codes::for_diagnostic(&code);
            assert_ne!(
                mapped,
                &codes::LQ_IMPORT_DIAGNOSTIC,
                "{}: code {code:?} has no rule in lacquer_schema::codes",
                f.display()
            );
            codes_seen.insert(code);
        }
    }
    // The grep finds what it should (a broken grep would pass everything).
    for known in
        ["parameter-out-of-range", "unsupported-extension", "node-revisited", "texture-unreadable", "resources-missing"]
    {
        assert!(codes_seen.contains(known), "{known} not found by the grep: {codes_seen:?}");
    }
    assert!(codes_seen.len() >= 40, "{codes_seen:?}");
}

#[test]
fn every_rule_constant_the_validator_names_is_in_the_table() {
    let mut files = Vec::new();
    rust_files(&repo().join("validator/src"), &mut files);
    rust_files(&repo().join("src"), &mut files);
    let mut named = 0;
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let mut rest = text.as_str();
        while let Some(at) = rest.find("codes::") {
            rest = &rest[at + 7..];
            let name: String =
                rest.chars().take_while(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || *c == '_').collect();
            if name.len() > 2 && name != "RULES" && name != "IMPORTER_CODES" {
                assert!(codes::rule(&name).is_some(), "{}: codes::{name} is not in RULES", f.display());
                named += 1;
            }
        }
    }
    assert!(named > 50, "only {named} rule constants found");
}

#[test]
fn a_crashing_check_is_an_internal_error_and_the_next_asset_still_runs() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.gltf");
    let b = dir.path().join("b.gltf");
    let doc = r#"{"asset": {"version": "2.0"}, "materials": [{}]}"#;
    std::fs::write(&a, doc).unwrap();
    std::fs::write(&b, doc).unwrap();
    let crash = |path: &Path, _: &lacquer_schema::Scene, raw: &mut lacquer_validator::report::RawAsset| {
        if path.ends_with("a.gltf") {
            panic!("boom in a scene check");
        }
        raw.issues.push(Issue::new(&codes::LQ_CHECK_SKIPPED, "scene", "ran"));
    };
    let opts = lacquer_validator::Options { scene_check: Some(&crash), ..Default::default() };
    let first = lacquer_validator::validate(&a, "a.gltf", &opts);
    assert!(first.unreadable);
    let first = report::finish(first, &Policy::default());
    assert_eq!(first.issues.messages.len(), 1, "{:?}", first.issues.messages);
    assert_eq!(first.issues.messages[0].code, "LQ_INTERNAL_ERROR");
    assert!(first.issues.messages[0].message.contains("boom in a scene check"));
    let second = report::finish(lacquer_validator::validate(&b, "b.gltf", &opts), &Policy::default());
    assert_eq!(second.issues.num_errors, 0, "{:?}", second.issues.messages);
    assert!(second.issues.messages.iter().any(|m| m.message == "ran"));
}
