//! USD stages: every validator usd-core registers (UsdValidation, run in the bridge, one
//! process per batch), their error identifiers verbatim as codes, and Lacquer's own USD
//! checks (gprims that bind no material, texture coordinates a reader names that the mesh
//! lacks). Shader ids the importer cannot map and textures that do not resolve are the
//! importer's diagnostics (`shader-unsupported`, `texture-missing`), reported by the import
//! check under LAYER_MAPPING_LOSSY and TEX_UNREADABLE, not twice.

use std::path::Path;

use lacquer_importer::{ImportError, ImportOptions};
use lacquer_schema::codes;

use crate::report::{CheckRun, Issue, IssueSource, RawAsset, UsdSite};

pub const VALIDATION_CHECK: &str = "usd.validation";
pub const LACQUER_CHECK: &str = "usd.lacquer";

fn site(path: &Option<String>, layer: &Option<String>) -> Option<UsdSite> {
    (path.is_some() || layer.is_some()).then(|| UsdSite { prim_path: path.clone(), layer: layer.clone() })
}

/// Runs UsdValidation and Lacquer's USD checks on `path` into `raw`. When the bridge cannot
/// run, or the stage cannot be opened, both checks are reported as skipped with the reason
/// (the import check reports the failure itself, under its own code). Whether UsdValidation ran.
pub fn run(path: &Path, opts: &ImportOptions, raw: &mut RawAsset) -> bool {
    let found = match lacquer_importer::usd::validate_stage(path, opts) {
        Ok(found) => found,
        Err(e) => {
            let why = match &e {
                e if e.is_tool_failure() => format!("the USD bridge cannot run: {e}"),
                ImportError::Refused { .. } => format!("the stage names a file the access policy refuses: {e}"),
                _ => format!("usd-core cannot open the stage: {e}"),
            };
            for name in [VALIDATION_CHECK, LACQUER_CHECK] {
                raw.checks.push(CheckRun { name: name.into(), skipped: Some(why.clone()) });
            }
            raw.issues.push(Issue::new(
                &codes::LQ_CHECK_SKIPPED,
                VALIDATION_CHECK,
                format!("UsdValidation did not run: {why}"),
            ));
            return false;
        }
    };
    raw.checks.push(CheckRun { name: VALIDATION_CHECK.into(), skipped: None });
    for e in found.errors {
        let rule = codes::usd_validation(&e.identifier, &e.validator, &e.doc, e.severity);
        let mut message = e.message.trim().to_string();
        // The first site is the issue's; any others are named in the message.
        let more: Vec<String> = e.sites.iter().skip(1).filter_map(|(p, l)| p.clone().or_else(|| l.clone())).collect();
        if !more.is_empty() {
            message.push_str(&format!(" (also at {})", more.join(", ")));
        }
        let mut issue = Issue::new(rule, VALIDATION_CHECK, message);
        issue.severity = e.severity;
        issue.usd = e.sites.first().and_then(|(p, l)| site(p, l));
        issue.source = Some(IssueSource { engine: "UsdValidation".into(), code: Some(e.validator) });
        raw.issues.push(issue);
    }
    raw.checks.push(CheckRun { name: LACQUER_CHECK.into(), skipped: None });
    for f in found.lacquer {
        let rule = match f.kind.as_str() {
            "gprim-unbound" => &codes::USD_GPRIM_UNBOUND,
            "primvar-missing" => &codes::USD_PRIMVAR_MISSING,
            _ => &codes::LQ_IMPORT_DIAGNOSTIC,
        };
        let mut issue = Issue::new(rule, LACQUER_CHECK, f.message);
        issue.usd = site(&Some(f.prim_path), &f.layer);
        raw.issues.push(issue);
    }
    true
}
