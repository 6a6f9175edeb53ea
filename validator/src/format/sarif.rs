//! SARIF 2.1.0 as GitHub code scanning reads it: one run, a rule per emitted code (from
//! the code table), results with level, message, an artifact location relative to the
//! root (`%SRCROOT%`), a region (line and column for .gltf JSON pointers and for `.usda`
//! prims, in the layer that holds the prim's strongest spec; startLine 1 and byteOffset in
//! binary glTF files) and stable partial fingerprints. Skipped checks are
//! tool execution notifications.

use serde_json::{json, Value};

use lacquer_schema::codes::{self, Rule};
use lacquer_schema::Severity;

use crate::report::{Message, Report};

/// SARIF's level for a severity.
pub fn level(s: Severity) -> &'static str {
    match s {
        Severity::Error => "error",
        Severity::Warning => "warning",
        Severity::Info | Severity::Hint => "note",
    }
}

/// NODE_LOOP -> NodeLoop (SARIF's rule name is an identifier, the id is the code).
fn rule_name(code: &str) -> String {
    code.split('_')
        .map(|w| {
            let mut c = w.chars();
            match c.next() {
                Some(f) => f.to_ascii_uppercase().to_string() + &c.as_str().to_ascii_lowercase(),
                None => String::new(),
            }
        })
        .collect()
}

fn rule_json(r: &Rule) -> Value {
    let source = r.source.unwrap_or("Lacquer");
    json!({
        "id": r.code,
        "name": rule_name(r.code),
        "shortDescription": { "text": r.title },
        "fullDescription": { "text": r.description },
        "help": {
            "text": format!("{} {}", r.description, r.help),
            "markdown": format!("**{}** ({}, {})\n\n{}\n\n**Fix:** {}", r.code, r.family.name(), source, r.description, r.help),
        },
        "defaultConfiguration": { "level": level(r.default_severity) },
        "properties": {
            "tags": [r.family.name(), if r.source == Some("glTF-Validator") { "gltf-validator" } else { "lacquer" }],
            "precision": if r.heuristic { "medium" } else { "very-high" },
            "problem.severity": match r.default_severity {
                Severity::Error => "error",
                Severity::Warning => "warning",
                _ => "recommendation",
            },
        },
    })
}

fn region(m: &Message) -> Value {
    match m.region {
        Some(r) if r.line.is_some() => {
            json!({ "startLine": r.line, "startColumn": r.column.unwrap_or(1) })
        }
        Some(r) if r.byte_offset.is_some() => {
            json!({ "startLine": 1, "byteOffset": r.byte_offset })
        }
        _ => json!({ "startLine": 1 }),
    }
}

/// The SARIF log. `root_uri` (an absolute `file://` URI ending in `/`) is what the
/// artifacts' relative URIs are relative to.
pub fn write(report: &Report, root_uri: Option<&str>) -> String {
    let mut rules: Vec<&'static Rule> = Vec::new();
    let mut results = Vec::new();
    let mut notifications = Vec::new();
    for a in &report.assets {
        for m in &a.issues.messages {
            let rule = codes::rule(&m.code).unwrap_or(&codes::LQ_IMPORT_DIAGNOSTIC);
            let index = match rules.iter().position(|r| r.code == rule.code) {
                Some(i) => i,
                None => {
                    rules.push(rule);
                    rules.len() - 1
                }
            };
            let mut text = m.message.clone();
            if m.count > 1 {
                text.push_str(&format!(" ({} occurrences)", m.count));
            }
            let (uri, relative) = super::region_artifact(&a.uri, m, root_uri);
            let artifact = if relative { json!({ "uri": uri, "uriBaseId": "%SRCROOT%" }) } else { json!({ "uri": uri }) };
            let mut location = json!({
                "physicalLocation": {
                    "artifactLocation": artifact,
                    "region": region(m),
                },
            });
            if let Some(p) = m.pointer.as_deref().filter(|p| !p.is_empty()) {
                location["logicalLocations"] = json!([{ "fullyQualifiedName": p, "kind": "member" }]);
            }
            results.push(json!({
                "ruleId": rule.code,
                "ruleIndex": index,
                "level": level(m.severity()),
                "message": { "text": text },
                "locations": [location],
                "occurrenceCount": m.count,
                "partialFingerprints": { "lacquer/v1": m.fingerprint },
            }));
        }
        for c in &a.checks {
            if let Some(why) = &c.skipped {
                notifications.push(json!({
                    "descriptor": { "id": c.name },
                    "level": "note",
                    "message": { "text": format!("{}: {} skipped: {why}", a.uri, c.name) },
                }));
            }
        }
    }
    let mut run = json!({
        "tool": { "driver": {
            "name": "lacquer",
            "semanticVersion": crate::VERSION,
            "rules": rules.iter().map(|r| rule_json(r)).collect::<Vec<_>>(),
        }},
        "automationDetails": { "id": "lacquer-validate/" },
        "invocations": [{
            "executionSuccessful": report.summary.exit_code != 3,
            "exitCode": report.summary.exit_code,
            "toolExecutionNotifications": notifications,
        }],
        "results": results,
    });
    if let Some(root) = root_uri {
        run["originalUriBaseIds"] = json!({ "%SRCROOT%": { "uri": root } });
    }
    let log = json!({
        "$schema": "https://json.schemastore.org/sarif-2.1.0.json",
        "version": "2.1.0",
        "runs": [run],
    });
    let mut s = serde_json::to_string_pretty(&log).expect("SARIF is plain JSON");
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    #[test]
    fn rule_names_are_identifiers() {
        assert_eq!(super::rule_name("NODE_LOOP"), "NodeLoop");
        assert_eq!(super::rule_name("GLTF_EXT_DECLARED_UNUSED"), "GltfExtDeclaredUnused");
    }
}
