//! JUnit XML of a compare run, the format CI systems show as test results: one
//! `<testsuite>` per lap, one `<testcase>` per lap × check, a `<failure>` with the numbers
//! (value, limit, what was compared) for each check that did not hold.

use std::fmt::Write as _;

use super::CompareReport;

/// `s` escaped for XML text and attribute values.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            // Characters XML 1.0 does not allow.
            c if (c as u32) < 0x20 && !matches!(c, '\t' | '\n' | '\r') => o.push(' '),
            c => o.push(c),
        }
    }
    o
}

/// The JUnit XML document of `report`.
pub fn junit_xml(report: &CompareReport) -> String {
    let mut o = String::new();
    let _ = writeln!(o, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        o,
        r#"<testsuites name="lapmcap compare" tests="{}" failures="{}" time="{:.3}">"#,
        report.checks_total, report.checks_failed, report.wall_time_s
    );
    for lap in &report.laps {
        let failed = lap.checks.iter().filter(|c| !c.passed).count();
        let _ = writeln!(
            o,
            r#"  <testsuite name="{}" tests="{}" failures="{}">"#,
            escape(&lap.label),
            lap.checks.len(),
            failed
        );
        let class = escape(&lap.label.replace(' ', "."));
        for c in &lap.checks {
            let name = escape(&c.name);
            if c.passed {
                let _ = writeln!(o, r#"    <testcase classname="{class}" name="{name}"/>"#);
            } else {
                let msg = if c.unit.is_empty() {
                    c.detail.clone()
                } else {
                    format!(
                        "{} = {:.4} {} exceeds {:.4} {}",
                        c.name, c.value, c.unit, c.limit, c.unit
                    )
                };
                let _ = writeln!(o, r#"    <testcase classname="{class}" name="{name}">"#);
                let _ = writeln!(
                    o,
                    r#"      <failure message="{}" type="check">{}</failure>"#,
                    escape(&msg),
                    escape(&format!("{msg}: {}", c.detail))
                );
                let _ = writeln!(o, "    </testcase>");
            }
        }
        let _ = writeln!(o, "  </testsuite>");
    }
    let _ = writeln!(o, "</testsuites>");
    o
}
