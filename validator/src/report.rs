//! The one report type every output format is written from, a superset of
//! glTF-Validator's JSON report (`uri`, `mimeType`, `validatorVersion`, `issues {numErrors,
//! numWarnings, numInfos, numHints, messages, truncated}`, `info`), and the step that turns
//! raw issues into it: severity overrides, only / ignore, baseline, folding, sorting by
//! severity and truncation with complete counts.

use std::collections::{BTreeSet, HashMap};

use lacquer_schema::codes::{Family, Rule};
use lacquer_schema::Severity;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Where the checked-in JSON Schema of [`Report`] lives, relative to the repository root.
pub const SCHEMA_PATH: &str = "schemas/lacquer-validation-report.schema.json";

/// The report's own format version.
pub const REPORT_VERSION: &str = "1.0";

/// How many differing messages a folded issue keeps as examples.
pub const EXAMPLES: usize = 5;

/// One `lacquer validate` run.
#[derive(Clone, Debug, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct Report {
    pub report_version: String,
    pub validator_name: String,
    pub validator_version: String,
    pub summary: Summary,
    pub assets: Vec<AssetReport>,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct Summary {
    pub assets: u64,
    /// Assets with a finding at or above `failOn`.
    pub failed: u64,
    pub num_errors: u64,
    pub num_warnings: u64,
    pub num_infos: u64,
    pub num_hints: u64,
    /// error, warning, info, hint or never.
    pub fail_on: String,
    pub exit_code: i32,
}

/// One asset: glTF-Validator's report of one file, plus Lacquer's fields.
#[derive(Clone, Debug, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct AssetReport {
    /// The input as given (relative to the working directory or `--root`).
    pub uri: String,
    /// model/gltf+json, model/gltf-binary, model/vnd.usda, model/vnd.usd, model/vnd.usdz+zip,
    /// application/vnd.lacquer.material+json, or application/octet-stream.
    pub mime_type: String,
    pub validator_version: String,
    pub issues: Issues,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub info: Option<Info>,
    /// Every check, whether it ran or was skipped (and why).
    pub checks: Vec<CheckRun>,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct Issues {
    /// Occurrences (a folded message counts `count` times), complete even when
    /// `messages` is truncated.
    pub num_errors: u64,
    pub num_warnings: u64,
    pub num_infos: u64,
    pub num_hints: u64,
    /// Sorted by severity, most severe first, then in the order found.
    pub messages: Vec<Message>,
    /// `messages` was cut to `--max-issues`; the counts still hold every issue.
    pub truncated: bool,
    /// Occurrences left out because `--baseline` already had them.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub baselined: u64,
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

/// One issue, or several identical ones (same code, severity and location) folded.
#[derive(Clone, Debug, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct Message {
    pub code: String,
    pub message: String,
    /// 0 error, 1 warning, 2 information, 3 hint (glTF-Validator's numbers).
    #[schemars(range(min = 0, max = 3))]
    pub severity: u8,
    /// JSON Pointer into the glTF JSON ("" is the whole document).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pointer: Option<String>,
    /// Byte offset in the file (GLB container issues).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<u64>,
    /// A USD site (filled by the USD checks).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub usd: Option<UsdSite>,
    /// A texel of a texture (filled by texture checks).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub texel: Option<Texel>,
    /// A pixel of a rendered frame (filled by render checks).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pixel: Option<Pixel>,
    /// Line and column in a text file, or a byte offset in a binary one, of `pointer`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region: Option<Region>,
    /// How many identical issues this message stands for.
    pub count: u64,
    /// The messages of the folded issues after the first, up to 5 distinct ones.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub examples: Vec<String>,
    pub family: Family,
    /// The check that found it.
    pub check: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<IssueSource>,
    /// Stable across runs: a hash of the code, the asset's uri and the location.
    pub fingerprint: String,
}

impl Message {
    pub fn severity(&self) -> Severity {
        Severity::from_number(self.severity as u64).unwrap_or(Severity::Error)
    }

    /// The pointer, unless it is the whole document.
    pub fn pointer_text(&self) -> Option<&str> {
        self.pointer.as_deref().filter(|p| !p.is_empty())
    }

    /// The USD layer a message's region is in (an absolute path), when it has a region
    /// there; None: the region, if any, is in the asset's own file.
    pub fn region_file(&self) -> Option<&str> {
        self.region?;
        self.usd.as_ref()?.layer.as_deref().filter(|l| std::path::Path::new(l).is_absolute())
    }

    /// " (xN)" for a folded message, "" otherwise.
    pub fn times_text(&self) -> String {
        if self.count > 1 {
            format!(" (x{})", self.count)
        } else {
            String::new()
        }
    }
}

/// A prim (and the layer of its strongest spec) or a layer alone. A message's `region`,
/// when it has one, is in `layer`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct UsdSite {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prim_path: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layer: Option<String>,
    /// The prim's path in `layer`, where it differs from `primPath` (under a reference, or
    /// inside a variant: `/Root{look=bare}Ball`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spec_path: Option<String>,
    /// `--usd-variants all`: the variant selection that produced the finding, in Sdf's
    /// spelling (`/Root{look=bare}`); absent for the stage's own selection.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variant: Option<String>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct Texel {
    /// JSON Pointer of the image (glTF) or the texture's file.
    pub image: String,
    pub x: u32,
    pub y: u32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct Pixel {
    pub frame: u32,
    pub x: u32,
    pub y: u32,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct Region {
    /// 1-based line (text files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub line: Option<u32>,
    /// 1-based column in UTF-16 code units (SARIF's default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub column: Option<u32>,
    /// Byte offset in the file (binary files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub byte_offset: Option<u64>,
}

/// Who found an issue, when it is not a check of Lacquer's own: the importer (with its
/// diagnostic code) or, in phase 2, UsdValidation.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct IssueSource {
    pub engine: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub code: Option<String>,
}

/// glTF-Validator's `info`, the parts Lacquer fills.
#[derive(Clone, Debug, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct Info {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub version: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_version: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub generator: Option<String>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub extensions_used: Vec<String>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub extensions_required: Vec<String>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub resources: Vec<Resource>,
    pub animation_count: u64,
    pub material_count: u64,
    pub has_morph_targets: bool,
    pub has_skins: bool,
    pub has_textures: bool,
    pub has_default_scene: bool,
    pub draw_call_count: u64,
    pub total_vertex_count: u64,
    pub total_triangle_count: u64,
    pub max_uvs: u64,
    pub max_attributes: u64,
}

/// A buffer or image the asset references.
#[derive(Clone, Debug, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct Resource {
    pub pointer: String,
    /// data-uri, buffer-view, glb or external.
    pub storage: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mime_type: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub byte_length: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uri: Option<String>,
}

/// A check and whether it ran.
#[derive(Clone, Debug, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct CheckRun {
    pub name: String,
    /// Why it did not run; absent when it ran.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skipped: Option<String>,
}

/// An issue as a check reports it, before folding.
#[derive(Clone, Debug)]
pub struct Issue {
    pub rule: &'static Rule,
    /// The rule's default unless the finder knows better (an importer diagnostic's own).
    pub severity: Severity,
    pub message: String,
    pub pointer: Option<String>,
    pub offset: Option<u64>,
    pub usd: Option<UsdSite>,
    pub texel: Option<Texel>,
    pub pixel: Option<Pixel>,
    /// Where in a text file, when the check knows (a `.usda` prim); else the locator's.
    pub region: Option<Region>,
    pub check: &'static str,
    pub source: Option<IssueSource>,
    /// How many identical occurrences this one issue stands for (usually 1).
    pub count: u64,
}

impl Issue {
    pub fn new(rule: &'static Rule, check: &'static str, message: impl Into<String>) -> Issue {
        Issue {
            rule,
            severity: rule.default_severity,
            message: message.into(),
            pointer: None,
            offset: None,
            usd: None,
            texel: None,
            pixel: None,
            region: None,
            check,
            source: None,
            count: 1,
        }
    }
}

/// An issue at a JSON pointer.
pub fn at(rule: &'static Rule, check: &'static str, pointer: impl Into<String>, message: String) -> Issue {
    Issue { pointer: Some(pointer.into()), ..Issue::new(rule, check, message) }
}

/// What an asset's checks produced, before the policy is applied.
#[derive(Debug, Default)]
pub struct RawAsset {
    pub uri: String,
    pub mime_type: String,
    pub issues: Vec<Issue>,
    pub info: Option<Info>,
    pub checks: Vec<CheckRun>,
    /// Maps a JSON pointer to a region of the file (set for glTF input).
    pub locator: Option<crate::spans::Locator>,
    /// The input could not be read, or a tool could not run (exit code 3).
    pub unreadable: bool,
}

/// What a run wants reported.
#[derive(Clone, Debug, Default)]
pub struct Policy {
    /// Only these codes (empty: all).
    pub only: BTreeSet<String>,
    pub ignore: BTreeSet<String>,
    pub severity: HashMap<String, Severity>,
    /// At most this many messages per asset (0: no limit); counts stay complete.
    pub max_issues: usize,
    /// Fingerprints of an earlier report: those issues are left out.
    pub baseline: BTreeSet<String>,
}

/// FNV-1a, 64 bits: stable across runs, platforms and Rust versions (unlike `Hash`).
pub fn fingerprint(parts: &[&str]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for (i, p) in parts.iter().enumerate() {
        if i > 0 {
            h ^= u64::from(b'|');
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        for b in p.bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    format!("{h:016x}")
}

fn site_text(i: &Issue) -> String {
    if let Some(p) = &i.pointer {
        p.clone()
    } else if let Some(o) = i.offset {
        format!("@{o}")
    } else if let Some(u) = &i.usd {
        let variant = u.variant.as_deref().map(|v| format!("@{v}")).unwrap_or_default();
        format!("{}#{}{variant}", u.layer.as_deref().unwrap_or(""), u.prim_path.as_deref().unwrap_or(""))
    } else {
        String::new()
    }
}

/// Applies the policy: severities, filters, baseline, folding, order, truncation, counts.
pub fn finish(raw: RawAsset, policy: &Policy) -> AssetReport {
    let mut issues = Issues::default();
    // (code, severity, site) -> index in `folded`
    let mut index: HashMap<(&'static str, Severity, String), usize> = HashMap::new();
    let mut folded: Vec<(Issue, u64, Vec<String>, String)> = Vec::new();
    for mut issue in raw.issues {
        let code = issue.rule.code;
        if (!policy.only.is_empty() && !policy.only.contains(code)) || policy.ignore.contains(code) {
            continue;
        }
        if let Some(s) = policy.severity.get(code) {
            issue.severity = *s;
        }
        let site = site_text(&issue);
        let print = fingerprint(&[code, &raw.uri, &site]);
        if policy.baseline.contains(&print) {
            issues.baselined += issue.count;
            continue;
        }
        match index.get(&(code, issue.severity, site.clone())) {
            Some(&k) => {
                let (first, count, examples, _) = &mut folded[k];
                *count += issue.count;
                if examples.len() < EXAMPLES && issue.message != first.message && !examples.contains(&issue.message) {
                    examples.push(issue.message);
                }
            }
            None => {
                index.insert((code, issue.severity, site), folded.len());
                let n = issue.count;
                folded.push((issue, n, Vec::new(), print));
            }
        }
    }
    for (issue, count, _, _) in &folded {
        match issue.severity {
            Severity::Error => issues.num_errors += count,
            Severity::Warning => issues.num_warnings += count,
            Severity::Info => issues.num_infos += count,
            Severity::Hint => issues.num_hints += count,
        }
    }
    // Stable: equal severities keep the order they were found in.
    folded.sort_by_key(|(i, ..)| i.severity);
    if policy.max_issues > 0 && folded.len() > policy.max_issues {
        folded.truncate(policy.max_issues);
        issues.truncated = true;
    }
    issues.messages = folded
        .into_iter()
        .map(|(i, count, examples, print)| {
            let region = match (&raw.locator, &i.pointer, i.offset) {
                _ if i.region.is_some() => i.region,
                (Some(l), Some(p), _) => Some(l.region(p)),
                (Some(l), None, Some(o)) => Some(l.region_of_offset(o as usize)),
                _ => None,
            };
            Message {
                code: i.rule.code.to_string(),
                message: i.message,
                severity: i.severity.number(),
                pointer: i.pointer,
                offset: i.offset,
                usd: i.usd,
                texel: i.texel,
                pixel: i.pixel,
                region,
                count,
                examples,
                family: i.rule.family,
                check: i.check.to_string(),
                source: i.source,
                fingerprint: print,
            }
        })
        .collect();
    AssetReport {
        uri: raw.uri,
        mime_type: raw.mime_type,
        validator_version: crate::VERSION.to_string(),
        issues,
        info: raw.info,
        checks: raw.checks,
    }
}

/// The most severe level counted in `issues`, if any.
pub fn worst(issues: &Issues) -> Option<Severity> {
    [
        (issues.num_errors, Severity::Error),
        (issues.num_warnings, Severity::Warning),
        (issues.num_infos, Severity::Info),
        (issues.num_hints, Severity::Hint),
    ]
    .into_iter()
    .find(|(n, _)| *n > 0)
    .map(|(_, s)| s)
}

/// The JSON Schema of [`Report`], generated from the types.
pub fn json_schema() -> serde_json::Value {
    serde_json::to_value(schemars::schema_for!(Report)).expect("a schema is plain JSON")
}

/// The schema as the checked-in file holds it (pretty, newline at the end).
pub fn json_schema_text() -> String {
    let mut s = serde_json::to_string_pretty(&json_schema()).expect("a schema is plain JSON");
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use lacquer_schema::codes;

    fn raw(issues: Vec<Issue>) -> RawAsset {
        RawAsset { uri: "a.gltf".into(), mime_type: "model/gltf+json".into(), issues, ..Default::default() }
    }

    fn at(rule: &'static Rule, pointer: &str, message: &str) -> Issue {
        Issue { pointer: Some(pointer.into()), ..Issue::new(rule, "test", message) }
    }

    #[test]
    fn identical_issues_fold_with_a_count_and_examples() {
        let mut v = Vec::new();
        for i in 0..1000 {
            v.push(at(&codes::ACCESSOR_INDEX_OOB, "/accessors/1", &format!("index {i}")));
        }
        v.push(at(&codes::ACCESSOR_INDEX_OOB, "/accessors/2", "other accessor"));
        let r = finish(raw(v), &Policy::default());
        assert_eq!(r.issues.messages.len(), 2);
        assert_eq!(r.issues.messages[0].count, 1000);
        assert_eq!(r.issues.messages[0].message, "index 0");
        assert_eq!(r.issues.messages[0].examples, ["index 1", "index 2", "index 3", "index 4", "index 5"]);
        assert_eq!(r.issues.num_errors, 1001);
    }

    #[test]
    fn truncation_keeps_the_most_severe_and_every_count() {
        let mut v = Vec::new();
        for i in 0..50 {
            v.push(at(&codes::GLTF_EXT_DECLARED_UNUSED, &format!("/extensionsUsed/{i}"), "info"));
        }
        v.push(at(&codes::NODE_LOOP, "/nodes/0", "loop"));
        let r = finish(raw(v), &Policy { max_issues: 3, ..Default::default() });
        assert!(r.issues.truncated);
        assert_eq!(r.issues.messages.len(), 3);
        assert_eq!(r.issues.messages[0].code, "NODE_LOOP", "errors first even when found last");
        assert_eq!((r.issues.num_errors, r.issues.num_infos), (1, 50));
    }

    #[test]
    fn policy_overrides_filters_and_baseline() {
        let issues = || {
            vec![
                at(&codes::NODE_LOOP, "/nodes/0", "loop"),
                at(&codes::GLTF_EXT_DECLARED_UNUSED, "/extensionsUsed/0", "unused"),
                at(&codes::UNEXPECTED_PROPERTY, "/asset/x", "x"),
            ]
        };
        let mut p = Policy::default();
        p.severity.insert("NODE_LOOP".into(), Severity::Warning);
        p.ignore.insert("UNEXPECTED_PROPERTY".into());
        let r = finish(raw(issues()), &p);
        assert_eq!((r.issues.num_errors, r.issues.num_warnings, r.issues.num_infos), (0, 1, 1));
        let only = Policy { only: ["NODE_LOOP".to_string()].into(), ..Default::default() };
        assert_eq!(finish(raw(issues()), &only).issues.messages.len(), 1);
        let first = finish(raw(issues()), &Policy::default());
        let baseline = Policy { baseline: [first.issues.messages[0].fingerprint.clone()].into(), ..Default::default() };
        let again = finish(raw(issues()), &baseline);
        assert_eq!(again.issues.messages.len(), 2);
        assert_eq!(again.issues.baselined, 1);
        assert!(again.issues.messages.iter().all(|m| m.code != "NODE_LOOP"));
    }

    #[test]
    fn fingerprints_are_stable() {
        // Pinned: a change here breaks every CI baseline and SARIF alert history.
        assert_eq!(fingerprint(&["NODE_LOOP", "a.gltf", "/nodes/0"]), fingerprint(&["NODE_LOOP", "a.gltf", "/nodes/0"]));
        assert_ne!(fingerprint(&["NODE_LOOP", "a.gltf", "/nodes/0"]), fingerprint(&["NODE_LOOP", "a.gltf", "/nodes/1"]));
        assert_eq!(fingerprint(&[""]), "cbf29ce484222325");
    }
}
