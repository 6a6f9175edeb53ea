//! JUnit XML (the Ant / Jenkins schema GitLab and the JUnit actions read): one testsuite
//! per asset, one testcase per check that ran with a failure for its findings at or
//! above --fail-on (lower ones in system-out), skipped checks as `<skipped>`, a crash as
//! `<error>`.

use std::fmt::Write;

use lacquer_schema::codes;

use crate::config::FailOn;
use crate::report::{Message, Report};

/// Escapes text for XML, dropping the control characters XML 1.0 cannot hold.
pub fn xml_escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c if (c as u32) < 0x20 && !matches!(c, '\n' | '\t' | '\r') => {}
            c => o.push(c),
        }
    }
    o
}

fn line(m: &Message) -> String {
    let at = m.pointer_text().map(|p| format!(" {p}")).unwrap_or_default();
    let times = m.times_text();
    format!("{} {}{at}{}: {}{times}\n", m.severity().name(), m.code, super::human::place(m), m.message)
}

pub fn write(report: &Report) -> String {
    let fail_on = FailOn::parse(&report.summary.fail_on).unwrap_or(FailOn::At(lacquer_schema::Severity::Error));
    let mut suites = String::new();
    let (mut all_tests, mut all_failures, mut all_errors, mut all_skipped) = (0, 0, 0, 0);
    for a in &report.assets {
        // Every check that ran or was skipped, and any check a message names beyond them.
        let mut names: Vec<&str> = a.checks.iter().map(|c| c.name.as_str()).collect();
        for m in &a.issues.messages {
            if !names.contains(&m.check.as_str()) {
                names.push(&m.check);
            }
        }
        let (mut tests, mut failures, mut errors, mut skipped) = (0, 0, 0, 0);
        let mut cases = String::new();
        for name in names {
            tests += 1;
            let uri = xml_escape(&a.uri);
            let _ =
                write!(cases, "    <testcase classname=\"{uri}\" name=\"{}\" file=\"{uri}\" time=\"0\">", xml_escape(name));
            let found: Vec<&Message> =
                a.issues.messages.iter().filter(|m| m.check == name && m.code != codes::LQ_CHECK_SKIPPED.code).collect();
            let crash = found.iter().find(|m| m.code == codes::LQ_INTERNAL_ERROR.code);
            let failing: Vec<&&Message> = found.iter().filter(|m| fail_on.fails(m.severity())).collect();
            let skip = a.checks.iter().find(|c| c.name == name).and_then(|c| c.skipped.as_deref());
            if let Some(c) = crash {
                errors += 1;
                let _ = write!(cases, "\n      <error type=\"{}\" message=\"{}\"/>", c.code, xml_escape(&c.message));
            } else if !failing.is_empty() {
                failures += 1;
                let body: String = failing.iter().map(|m| line(m)).collect();
                let _ = write!(
                    cases,
                    "\n      <failure type=\"{}\" message=\"{}\">{}</failure>",
                    xml_escape(&failing[0].code),
                    xml_escape(&failing[0].message),
                    xml_escape(&body)
                );
            } else if let Some(why) = skip.filter(|_| found.is_empty()) {
                skipped += 1;
                let _ = write!(cases, "\n      <skipped message=\"{}\"/>", xml_escape(why));
            }
            let rest: String = found.iter().filter(|m| !fail_on.fails(m.severity())).map(|m| line(m)).collect();
            if !rest.is_empty() {
                let _ = write!(cases, "\n      <system-out>{}</system-out>", xml_escape(&rest));
            }
            cases.push_str("\n    </testcase>\n");
        }
        let _ = write!(
            suites,
            "  <testsuite name=\"{}\" tests=\"{tests}\" failures=\"{failures}\" errors=\"{errors}\" skipped=\"{skipped}\" time=\"0\">\n    <properties>\n      <property name=\"lacquer.version\" value=\"{}\"/>\n      <property name=\"mimeType\" value=\"{}\"/>\n    </properties>\n{cases}  </testsuite>\n",
            xml_escape(&a.uri),
            crate::VERSION,
            xml_escape(&a.mime_type)
        );
        all_tests += tests;
        all_failures += failures;
        all_errors += errors;
        all_skipped += skipped;
    }
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites name=\"lacquer validate\" tests=\"{all_tests}\" failures=\"{all_failures}\" errors=\"{all_errors}\" skipped=\"{all_skipped}\" time=\"0\">\n{suites}</testsuites>\n"
    )
}
