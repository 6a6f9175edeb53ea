//! The importer as a check: its refusal or its diagnostics, mapped onto the code table.

use std::path::Path;

use lacquer_importer::{ImportError, ImportOptions};
use lacquer_schema::codes::{self, Family};
use lacquer_schema::Scene;

use crate::report::{Issue, IssueSource, RawAsset, UsdSite};

pub const CHECK: &str = "import";

fn refused(e: &ImportError) -> Issue {
    let rule = match e {
        ImportError::Panic { .. } => &codes::LQ_INTERNAL_ERROR,
        e if e.is_tool_failure() => &codes::LQ_BRIDGE_UNAVAILABLE,
        _ => &codes::LQ_IMPORT_REFUSED,
    };
    Issue { pointer: None, ..Issue::new(rule, CHECK, e.to_string()) }
}

/// Runs the importer on `path`; its diagnostics become issues. `spec_checked`: the glTF
/// spec layer ran, so the importer's findings in the glTF family are already reported.
pub fn run(path: &Path, opts: &ImportOptions, usd: bool, spec_checked: bool, raw: &mut RawAsset) -> Option<Scene> {
    let result = match lacquer_importer::load(path, opts) {
        // Without its buffers or images an asset's materials can still be checked.
        Err(e @ ImportError::Resource { .. }) if opts.geometry => {
            raw.issues.push(refused(&e));
            lacquer_importer::load(path, &ImportOptions { geometry: false, ..opts.clone() }).map(|s| (s, false))
        }
        other => other.map(|s| (s, true)),
    };
    match result {
        Ok((scene, complete)) => {
            for d in &scene.diagnostics {
                let rule = codes::for_diagnostic(&d.code);
                if spec_checked && rule.family == Family::Gltf {
                    continue;
                }
                let mut issue = Issue::new(rule, CHECK, d.message.clone());
                issue.severity = d.severity;
                issue.source = Some(IssueSource { engine: "importer".into(), code: Some(d.code.clone()) });
                if usd {
                    issue.usd = (!d.location.is_empty())
                        .then(|| UsdSite { prim_path: Some(d.location.clone()), ..Default::default() });
                } else {
                    issue.pointer = Some(d.location.clone()).filter(|l| l.is_empty() || l.starts_with('/'));
                }
                raw.issues.push(issue);
            }
            complete.then_some(scene)
        }
        // The spec layer reported each broken structure rule already, under its own code
        // (which a configuration may downgrade): no second issue for the refusal.
        Err(ImportError::Structure { .. }) if spec_checked => None,
        Err(e) => {
            if e.is_tool_failure() || matches!(e, ImportError::Panic { .. }) {
                raw.unreadable = true;
            }
            raw.issues.push(refused(&e));
            None
        }
    }
}
