//! The output formats, each a function of one [`Report`]: human text, JSON, SARIF 2.1.0,
//! JUnit XML and GitHub workflow annotations.

pub mod github;
pub mod human;
pub mod junit;
pub mod sarif;

use crate::report::{Message, Report};

/// A format `--format` names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Human,
    Json,
    Sarif,
    Junit,
    Github,
}

impl Format {
    pub const NAMES: &'static str = "human, json, sarif, junit or github";

    pub fn parse(s: &str) -> Option<Format> {
        Some(match s {
            "human" => Format::Human,
            "json" => Format::Json,
            "sarif" => Format::Sarif,
            "junit" => Format::Junit,
            "github" => Format::Github,
            _ => return None,
        })
    }

    /// The report in this format.
    pub fn write(self, report: &Report, root_uri: Option<&str>) -> String {
        match self {
            Format::Human => human::write(report),
            Format::Json => json(report),
            Format::Sarif => sarif::write(report, root_uri),
            Format::Junit => junit::write(report),
            Format::Github => github::write(report, root_uri),
        }
    }
}

/// The JSON report (validates against `schemas/lacquer-validation-report.schema.json`).
pub fn json(report: &Report) -> String {
    let mut s = serde_json::to_string_pretty(report).expect("a report is plain data");
    s.push('\n');
    s
}

/// The file a message's region is in: the asset's own `asset_uri` (relative to the root),
/// or the USD layer the region was found in, relative to the root (`root_uri`, a
/// `file://` URI ending in `/`) when inside it, else as an absolute `file://` URI. The
/// bool: relative to the root.
pub fn region_artifact(asset_uri: &str, m: &Message, root_uri: Option<&str>) -> (String, bool) {
    let Some(layer) = m.region_file() else { return (asset_uri.to_string(), true) };
    match root_uri.and_then(|r| r.strip_prefix("file://")).and_then(|r| layer.strip_prefix(r)) {
        Some(rel) => (rel.to_string(), true),
        None => (format!("file://{layer}"), false),
    }
}
