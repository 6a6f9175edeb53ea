//! Configuration: a `lacquer.toml` `[validate]` section (found next to the input, walking
//! up to the git root or the filesystem root, or given with `--config`), or
//! glTF-Validator's own YAML config (`max-issues`, `ignore`, `only`, `override`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use lacquer_schema::codes;
use lacquer_schema::Severity;

/// The name `lacquer validate` looks for.
pub const FILE_NAME: &str = "lacquer.toml";

/// The level at or above which findings fail the run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FailOn {
    At(Severity),
    Never,
}

impl FailOn {
    pub fn parse(s: &str) -> Option<FailOn> {
        match s.trim().to_ascii_lowercase().as_str() {
            "never" => Some(FailOn::Never),
            other => Severity::parse(other).map(FailOn::At),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            FailOn::At(s) => s.name(),
            FailOn::Never => "never",
        }
    }

    /// Whether a finding of this severity fails the run.
    pub fn fails(self, s: Severity) -> bool {
        matches!(self, FailOn::At(level) if s <= level)
    }
}

/// What a config file says; every field optional (the command line wins).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Config {
    pub fail_on: Option<FailOn>,
    pub max_issues: Option<usize>,
    pub only: Vec<String>,
    pub ignore: Vec<String>,
    pub severity: Vec<(String, Severity)>,
}

/// A severity as a name or glTF-Validator's number.
#[derive(Deserialize)]
#[serde(untagged)]
enum Level {
    Name(String),
    Number(u64),
}

impl Level {
    fn severity(&self) -> Option<Severity> {
        match self {
            Level::Name(s) => Severity::parse(s),
            Level::Number(n) => Severity::from_number(*n),
        }
    }
}

#[derive(Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
struct TomlValidate {
    fail_on: Option<String>,
    max_issues: Option<usize>,
    #[serde(default)]
    only: Vec<String>,
    #[serde(default)]
    ignore: Vec<String>,
    #[serde(default)]
    severity: BTreeMap<String, Level>,
}

#[derive(Deserialize)]
struct TomlFile {
    validate: Option<TomlValidate>,
}

#[derive(Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
struct YamlFile {
    max_issues: Option<usize>,
    #[serde(default)]
    ignore: Vec<String>,
    #[serde(default)]
    only: Vec<String>,
    #[serde(default, rename = "override")]
    overrides: BTreeMap<String, Level>,
}

/// A code a config or flag may name: one of the table, or a USD validator identifier
/// (`plugin:Validator.Error`, checked when the USD checks run).
pub fn check_code(code: &str) -> Result<(), String> {
    if codes::rule(code).is_some() || code.contains(':') {
        Ok(())
    } else {
        Err(format!("unknown issue code {code:?} (see `lacquer validate --list-rules`)"))
    }
}

fn checked(
    fail_on: Option<String>,
    max_issues: Option<usize>,
    only: Vec<String>,
    ignore: Vec<String>,
    severity: BTreeMap<String, Level>,
) -> Result<Config, String> {
    for code in only.iter().chain(&ignore).chain(severity.keys()) {
        check_code(code)?;
    }
    if !only.is_empty() && !ignore.is_empty() {
        return Err("`only` and `ignore` cannot be combined (as in glTF-Validator)".into());
    }
    let fail_on = match fail_on {
        None => None,
        Some(s) => Some(FailOn::parse(&s).ok_or_else(|| format!("fail-on {s:?} is not error, warning, info, hint or never"))?),
    };
    let severity = severity
        .into_iter()
        .map(|(code, level)| match level.severity() {
            Some(s) => Ok((code, s)),
            None => Err(format!("the severity of {code} is not error, warning, info, hint or 0..3")),
        })
        .collect::<Result<_, _>>()?;
    Ok(Config { fail_on, max_issues, only, ignore, severity })
}

/// A `lacquer.toml`'s `[validate]` section (None: the file has none).
pub fn parse_toml(text: &str) -> Result<Option<Config>, String> {
    let file: TomlFile = toml::from_str(text).map_err(|e| e.to_string().trim_end().to_string())?;
    match file.validate {
        None => Ok(None),
        Some(v) => checked(v.fail_on, v.max_issues, v.only, v.ignore, v.severity).map(Some),
    }
}

/// glTF-Validator's YAML config (`max-issues: 0` means no limit there and here).
pub fn parse_yaml(text: &str) -> Result<Config, String> {
    let file: YamlFile = serde_norway::from_str(text).map_err(|e| e.to_string())?;
    checked(None, file.max_issues, file.only, file.ignore, file.overrides)
}

/// Reads a config file: YAML (glTF-Validator's) by extension, TOML otherwise. Errors
/// name the file.
pub fn load(path: &Path) -> Result<Config, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    let yaml = matches!(path.extension().and_then(|e| e.to_str()), Some("yaml" | "yml"));
    let parsed = if yaml { parse_yaml(&text) } else { parse_toml(&text).map(Option::unwrap_or_default) };
    parsed.map_err(|e| format!("{}: {e}", path.display()))
}

/// The nearest `lacquer.toml` with a `[validate]` section, from `start` (a folder) up to
/// the folder holding `.git` or the filesystem root.
pub fn discover(start: &Path) -> Result<Option<(PathBuf, Config)>, String> {
    let mut dir = start.canonicalize().unwrap_or_else(|_| start.to_path_buf());
    loop {
        let candidate = dir.join(FILE_NAME);
        if candidate.is_file() {
            let text =
                std::fs::read_to_string(&candidate).map_err(|e| format!("{}: cannot read: {e}", candidate.display()))?;
            if let Some(c) = parse_toml(&text).map_err(|e| format!("{}: {e}", candidate.display()))? {
                return Ok(Some((candidate, c)));
            }
        }
        if dir.join(".git").exists() || !dir.pop() {
            return Ok(None);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toml_section() {
        let c = parse_toml(
            "[validate]\nfail-on = \"warning\"\nmax-issues = 10\nignore = [\"UNEXPECTED_PROPERTY\"]\n[validate.severity]\nNODE_LOOP = \"warning\"\nGLTF_EXT_DECLARED_UNUSED = 1\n",
        )
        .unwrap()
        .unwrap();
        assert_eq!(c.fail_on, Some(FailOn::At(Severity::Warning)));
        assert_eq!(c.max_issues, Some(10));
        assert_eq!(c.ignore, ["UNEXPECTED_PROPERTY"]);
        assert_eq!(
            c.severity,
            [("GLTF_EXT_DECLARED_UNUSED".to_string(), Severity::Warning), ("NODE_LOOP".to_string(), Severity::Warning)]
        );
        assert_eq!(parse_toml("[other]\nx = 1\n").unwrap(), None);
    }

    #[test]
    fn gltf_validator_yaml() {
        let c = parse_yaml("max-issues: 5\nignore:\n  - UNEXPECTED_PROPERTY\noverride:\n  NODE_LOOP: 1\n").unwrap();
        assert_eq!(c.max_issues, Some(5));
        assert_eq!(c.ignore, ["UNEXPECTED_PROPERTY"]);
        assert_eq!(c.severity, [("NODE_LOOP".to_string(), Severity::Warning)]);
    }

    #[test]
    fn bad_configs_say_what_is_wrong() {
        assert!(parse_toml("[validate]\nignore = [\"NOPE\"]\n").unwrap_err().contains("NOPE"));
        assert!(parse_toml("[validate]\nfial-on = \"error\"\n").unwrap_err().contains("fial-on"));
        assert!(parse_toml("[validate]\nonly = [\"NODE_LOOP\"]\nignore = [\"IO_ERROR\"]\n")
            .unwrap_err()
            .contains("cannot be combined"));
        assert!(parse_yaml("override:\n  NODE_LOOP: 7\n").unwrap_err().contains("NODE_LOOP"));
        assert!(parse_yaml("max-issues: [\n").is_err());
    }
}
