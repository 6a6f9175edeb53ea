//! GitHub Actions workflow commands: `::error file=F,line=L,col=C,title=CODE::message`.

use std::fmt::Write;

use lacquer_schema::Severity;

use crate::report::Report;

/// Escapes a command's message (GitHub's toolkit: %, CR, LF).
fn data(s: &str) -> String {
    s.replace('%', "%25").replace('\r', "%0D").replace('\n', "%0A")
}

/// Escapes a property value (also `:` and `,`).
fn property(s: &str) -> String {
    data(s).replace(':', "%3A").replace(',', "%2C")
}

pub fn write(report: &Report, root_uri: Option<&str>) -> String {
    let mut s = String::new();
    for a in &report.assets {
        for m in &a.issues.messages {
            let command = match m.severity() {
                Severity::Error => "error",
                Severity::Warning => "warning",
                Severity::Info | Severity::Hint => "notice",
            };
            let (file, _) = super::region_artifact(&a.uri, m, root_uri);
            let file = file.strip_prefix("file://").unwrap_or(&file).to_string();
            let mut props = format!("file={}", property(&file));
            match m.region {
                Some(r) if r.line.is_some() => {
                    let _ = write!(props, ",line={},col={}", r.line.unwrap_or(1), r.column.unwrap_or(1));
                }
                _ => props.push_str(",line=1"),
            }
            let _ = write!(props, ",title={}", property(&m.code));
            let at = m.pointer_text().map(|p| format!("{p}: ")).unwrap_or_default();
            let times = m.times_text();
            let _ = writeln!(s, "::{command} {props}::{}", data(&format!("{at}{}{times}", m.message)));
        }
    }
    s
}
