//! USD stages: every validator usd-core registers (UsdValidation, run in the bridge, one
//! process per batch), their error identifiers verbatim as codes, and Lacquer's own USD
//! checks (gprims that bind no material, texture coordinates a reader names that the mesh
//! lacks). Shader ids the importer cannot map and textures that do not resolve are the
//! importer's diagnostics (`shader-unsupported`, `texture-missing`), reported by the import
//! check under LAYER_MAPPING_LOSSY and TEX_UNREADABLE, not twice. With `--usd-variants all`
//! every variant of the default prim's tree is validated too (`usd.variants`): UsdValidation
//! and Lacquer's USD checks in the bridge, then the import and the material checks on the
//! stage imported with that selection ([`variant_models`]); each finding the stage's own
//! selection does not have carries its selection. Findings on a `.usda` layer get the line and column of their
//! prim's `def` ([`crate::spans::UsdaPrims`]).

use std::collections::HashMap;
use std::path::Path;

use lacquer_importer::usd::{UsdCheckFinding, UsdFindingSite, UsdValidationError};
use lacquer_importer::{ImportError, ImportOptions};
use lacquer_schema::codes;

use crate::report::{CheckRun, Issue, IssueSource, RawAsset, UsdSite};
use crate::spans::UsdaPrims;

pub const VALIDATION_CHECK: &str = "usd.validation";
pub const LACQUER_CHECK: &str = "usd.lacquer";
pub const VARIANTS_CHECK: &str = "usd.variants";

/// `--max-variants`' default.
pub const DEFAULT_MAX_VARIANTS: usize = 64;

/// Layers larger than this are not scanned for regions.
const MAX_SCANNED_LAYER: u64 = 256 << 20;

/// The scanned `.usda` layers of one asset (None: not a text layer), each read once.
#[derive(Default)]
struct Layers(HashMap<String, Option<UsdaPrims>>);

impl Layers {
    fn site(&mut self, s: &UsdFindingSite, variant: Option<&str>) -> (Option<UsdSite>, Option<crate::report::Region>) {
        if s.path.is_none() && s.layer.is_none() {
            return (None, None);
        }
        let region = match (&s.layer, s.spec_path.as_ref().or(s.path.as_ref())) {
            (Some(layer), Some(path)) => self
                .0
                .entry(layer.clone())
                .or_insert_with(|| UsdaPrims::read(layer, MAX_SCANNED_LAYER))
                .as_ref()
                .and_then(|prims| prims.region(path)),
            _ => None,
        };
        let site = UsdSite {
            prim_path: s.path.clone(),
            layer: s.layer.clone(),
            spec_path: s.spec_path.clone().filter(|p| Some(p) != s.path.as_ref()),
            variant: variant.map(str::to_string),
        };
        (Some(site), region)
    }
}

/// How to validate a stage's variants.
#[derive(Clone, Copy, Debug, Default)]
pub struct Variants {
    /// `--usd-variants all`.
    pub all: bool,
    /// `--max-variants`.
    pub max: usize,
}

/// One variant `--usd-variants all` explored: the prim holding the set, the set, the variant.
#[derive(Clone, Debug)]
pub struct Explored {
    pub prim: String,
    pub set: String,
    pub variant: String,
}

impl Explored {
    /// Sdf's spelling, as the report's `usd.variant`: `/Root{look=bare}`.
    pub fn selection(&self) -> String {
        format!("{}{{{}={}}}", self.prim, self.set, self.variant)
    }
}

/// What [`run`] did: whether UsdValidation ran, and the variants it explored.
#[derive(Debug, Default)]
pub struct Outcome {
    pub validated: bool,
    pub explored: Vec<Explored>,
}

fn validation_issue(e: UsdValidationError, variant: Option<&str>, layers: &mut Layers) -> Issue {
    let rule = codes::usd_validation(&e.identifier, &e.validator, &e.doc, e.severity);
    let mut message = e.message.trim().to_string();
    // The first site is the issue's; any others are named in the message.
    let more: Vec<String> = e.sites.iter().skip(1).filter_map(|s| s.path.clone().or_else(|| s.layer.clone())).collect();
    if !more.is_empty() {
        message.push_str(&format!(" (also at {})", more.join(", ")));
    }
    if let Some(v) = variant {
        message.push_str(&format!(" [variant {v}]"));
    }
    let mut issue = Issue::new(rule, VALIDATION_CHECK, message);
    issue.severity = e.severity;
    if let Some(first) = e.sites.first() {
        (issue.usd, issue.region) = layers.site(first, variant);
    } else if let Some(v) = variant {
        issue.usd = Some(UsdSite { variant: Some(v.to_string()), ..Default::default() });
    }
    issue.source = Some(IssueSource { engine: "UsdValidation".into(), code: Some(e.validator) });
    issue
}

fn lacquer_issue(f: UsdCheckFinding, variant: Option<&str>, layers: &mut Layers) -> Issue {
    let rule = match f.kind.as_str() {
        "gprim-unbound" => &codes::USD_GPRIM_UNBOUND,
        "primvar-missing" => &codes::USD_PRIMVAR_MISSING,
        _ => &codes::LQ_IMPORT_DIAGNOSTIC,
    };
    let mut message = f.message;
    if let Some(v) = variant {
        message.push_str(&format!(" [variant {v}]"));
    }
    let mut issue = Issue::new(rule, LACQUER_CHECK, message);
    (issue.usd, issue.region) = layers.site(&f.site, variant);
    issue
}

/// Runs UsdValidation and Lacquer's USD checks on `path` into `raw`. When the bridge cannot
/// run, or the stage cannot be opened, both checks are reported as skipped with the reason
/// (the import check reports the failure itself, under its own code).
pub fn run(path: &Path, opts: &ImportOptions, variants: Variants, raw: &mut RawAsset) -> Outcome {
    let found = match lacquer_importer::usd::validate_stage(path, opts, variants.all.then_some(variants.max)) {
        Ok(found) => found,
        Err(e) => {
            let why = match &e {
                e if e.is_tool_failure() => format!("the USD bridge cannot run: {e}"),
                ImportError::Refused { .. } => format!("the stage names a file the access policy refuses: {e}"),
                _ => format!("usd-core cannot open the stage: {e}"),
            };
            for name in [VALIDATION_CHECK, LACQUER_CHECK, VARIANTS_CHECK] {
                raw.checks.push(CheckRun { name: name.into(), skipped: Some(why.clone()) });
            }
            raw.issues.push(Issue::new(
                &codes::LQ_CHECK_SKIPPED,
                VALIDATION_CHECK,
                format!("UsdValidation did not run: {why}"),
            ));
            return Outcome::default();
        }
    };
    let mut layers = Layers::default();
    raw.checks.push(CheckRun { name: VALIDATION_CHECK.into(), skipped: None });
    for e in found.errors {
        raw.issues.push(validation_issue(e, None, &mut layers));
    }
    raw.checks.push(CheckRun { name: LACQUER_CHECK.into(), skipped: None });
    for f in found.lacquer {
        raw.issues.push(lacquer_issue(f, None, &mut layers));
    }
    let Some(explored) = found.variants else {
        raw.checks.push(CheckRun {
            name: VARIANTS_CHECK.into(),
            skipped: Some("opt-in: --usd-variants all (the stage's own selection is validated)".into()),
        });
        return Outcome { validated: true, explored: Vec::new() };
    };
    raw.checks.push(CheckRun { name: VARIANTS_CHECK.into(), skipped: None });
    let mut done = Vec::new();
    for r in explored.results {
        let variant = Explored { prim: r.prim, set: r.set, variant: r.variant };
        let selection = variant.selection();
        done.push(variant);
        for e in r.errors {
            raw.issues.push(validation_issue(e, Some(&selection), &mut layers));
        }
        for f in r.lacquer {
            raw.issues.push(lacquer_issue(f, Some(&selection), &mut layers));
        }
    }
    if explored.total > explored.explored {
        let left: Vec<String> =
            explored.skipped.iter().take(5).map(|(prim, set, variant)| format!("{prim}{{{set}={variant}}}")).collect();
        raw.issues.push(Issue::new(
            &codes::USD_VARIANTS_CAPPED,
            VARIANTS_CHECK,
            format!(
                "{} of the {} variants of {} variant sets were validated (--max-variants {}); not validated: {}{}",
                explored.explored,
                explored.total,
                explored.sets,
                variants.max,
                left.join(", "),
                if explored.skipped.len() > left.len() {
                    format!(" and {} more", explored.skipped.len() - left.len())
                } else {
                    String::new()
                }
            ),
        ));
    }
    Outcome { validated: true, explored: done }
}

/// What makes two findings the same across variants: the code, the site and the message
/// without the material's index (a variant can bring in a material, shifting the others).
fn finding_key(issue: &Issue) -> (String, Option<String>, String) {
    let mut message = issue.message.as_str();
    if let Some(rest) = message.strip_prefix("material ") {
        let digits = rest.len() - rest.trim_start_matches(|c: char| c.is_ascii_digit()).len();
        if digits > 0 {
            message = &rest[digits..];
        }
    }
    let site = issue.usd.as_ref().and_then(|u| u.prim_path.clone()).or_else(|| issue.pointer.clone());
    (issue.rule.code.to_string(), site, message.to_string())
}

/// `--usd-variants all`, the model's half: each explored variant's stage imported with its
/// selection added to the import's (set on every prim that has the set, as `--variant` does)
/// and checked as the stage's own scene is (the import check, the material checks); the
/// findings that `own` (the stage's own selection's import and material issues) does not
/// have are added to `raw`, each naming its selection in its message and its `usd.variant`.
/// A variant the import refuses is that refusal, named the same way.
pub(crate) fn variant_models(
    path: &Path,
    opts: &ImportOptions,
    furnace: bool,
    explored: &[Explored],
    own: &[Issue],
    raw: &mut RawAsset,
) {
    let seen: std::collections::HashSet<_> = own.iter().map(finding_key).collect();
    for v in explored {
        let mut import_opts = opts.clone();
        import_opts.usd.variants.retain(|(set, _)| *set != v.set);
        import_opts.usd.variants.push((v.set.clone(), v.variant.clone()));
        let mut found = RawAsset::default();
        if let Some(mut scene) = crate::import::run(path, &import_opts, true, false, &mut found) {
            crate::model::run(&mut scene, true, furnace, &mut found);
        }
        let selection = v.selection();
        for mut issue in found.issues {
            let code = issue.source.as_ref().and_then(|s| s.code.as_deref());
            // Artefacts of selecting by set name (another prim's set without the variant), and
            // composition errors, which the bridge's per-variant UsdValidation reports.
            if matches!(code, Some("variant-missing" | "composition-error")) || seen.contains(&finding_key(&issue)) {
                continue;
            }
            issue.message.push_str(&format!(" [variant {selection}]"));
            issue.usd.get_or_insert_with(UsdSite::default).variant = Some(selection.clone());
            raw.issues.push(issue);
        }
    }
}
