//! The human format (stderr by default): one block per asset, most severe first.

use std::fmt::Write;

use crate::report::{Message, Report};

/// "line 3:5", "byte 1024" or "".
pub fn place(m: &Message) -> String {
    match m.region {
        Some(r) if r.line.is_some() => {
            format!(" (line {}:{})", r.line.unwrap_or(1), r.column.unwrap_or(1))
        }
        Some(r) if r.byte_offset.is_some() => format!(" (byte {})", r.byte_offset.unwrap_or(0)),
        _ => String::new(),
    }
}

fn plural(n: u64, word: &str) -> String {
    format!("{n} {word}{}", if n == 1 { "" } else { "s" })
}

pub fn write(report: &Report) -> String {
    let mut s = String::new();
    for a in &report.assets {
        let i = &a.issues;
        let _ = writeln!(
            s,
            "{}: {}, {}, {}, {}{}",
            a.uri,
            plural(i.num_errors, "error"),
            plural(i.num_warnings, "warning"),
            plural(i.num_infos, "info"),
            plural(i.num_hints, "hint"),
            if i.truncated { " (list truncated by --max-issues; counts complete)" } else { "" }
        );
        for m in &i.messages {
            let at = m.pointer_text().map(|p| format!(" {p}")).unwrap_or_default();
            let times = m.times_text();
            // A region in another layer than the asset's file names that layer.
            let layer = m
                .region_file()
                .filter(|l| !l.ends_with(a.uri.as_str()))
                .map(|l| format!(" {}", l.rsplit('/').next().unwrap_or(l)))
                .unwrap_or_default();
            let _ = writeln!(s, "  {:<7} {}{at}{layer}{}: {}{times}", m.severity().name(), m.code, place(m), m.message);
        }
        for c in &a.checks {
            if let Some(why) = &c.skipped {
                let _ = writeln!(s, "  skipped {}: {why}", c.name);
            }
        }
    }
    let sum = &report.summary;
    let _ = writeln!(
        s,
        "{} validated, {} failed (--fail-on {}): {}, {}, {}, {}",
        plural(sum.assets, "asset"),
        sum.failed,
        sum.fail_on,
        plural(sum.num_errors, "error"),
        plural(sum.num_warnings, "warning"),
        plural(sum.num_infos, "info"),
        plural(sum.num_hints, "hint")
    );
    s
}
