//! The Markdown of a compare run, fit for a CI job summary (e.g. `$GITHUB_STEP_SUMMARY`):
//! the verdict, then per lap a table of its checks with the numbers, the lap times, the
//! three largest losses against Problem 1 and the whole segment table (folded).

use std::fmt::Write as _;

use super::{CompareReport, LapVerdict};
use crate::study::Segment;

fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

fn opt(v: Option<f64>, prec: usize) -> String {
    v.map_or("–".to_string(), |x| format!("{x:.prec$}"))
}

fn segment_row(s: &Segment) -> String {
    let p1 = s.p1.as_ref();
    let p3 = s.p3.as_ref();
    format!(
        "| {} | {} | {:.0}–{:.0} | {:.3} | {} | {} | {} | {:.1} / {} | {} / {} | {} / {} |",
        cell(&s.name),
        s.direction.as_deref().unwrap_or(match s.kind {
            crate::study::segments::SegmentKind::Straight => "straight",
            _ => "",
        }),
        s.s_start_m,
        s.s_end_m,
        s.measured.time_s,
        opt(p1.map(|p| p.time_s), 3),
        opt(p3.map(|p| p.time_s), 3),
        s.loss_p1_s.map_or("–".into(), |x| format!("{x:+.3}")),
        s.measured.v_min_mps * 3.6,
        opt(p1.map(|p| p.v_min_mps * 3.6), 1),
        opt(s.measured.brake_point_m, 0),
        opt(p1.and_then(|p| p.brake_point_m), 0),
        opt(s.measured.throttle_point_m, 0),
        opt(p1.and_then(|p| p.throttle_point_m), 0),
    )
}

const SEGMENT_HEADER: &str = "| segment | turn | s [m] | measured [s] | P1 [s] | P3 [s] | loss vs P1 [s] | v_min meas / P1 [km/h] | brake point meas / P1 [m] | throttle point meas / P1 [m] |\n|---|---|---|---|---|---|---|---|---|---|\n";

fn lap_section(o: &mut String, lap: &LapVerdict) {
    let mark = if lap.passed { "✅ PASS" } else { "❌ FAIL" };
    let _ = writeln!(o, "### {} — {mark}\n", cell(&lap.label));
    let t = &lap.lap_time_s;
    let _ = writeln!(
        o,
        "Lap time: measured {:.3} s (Euler sum on the grid; clock {:.3} s), P1 {:.3} s ({:+.3} s), P3 {:.3} s ({:+.3} s)\n",
        t.measured,
        t.measured_clock,
        t.p1,
        t.p1 - t.measured,
        t.p3,
        t.p3 - t.measured
    );
    let _ = writeln!(
        o,
        "| check | result | value | limit | detail |\n|---|---|---|---|---|"
    );
    for c in &lap.checks {
        let _ = writeln!(
            o,
            "| {} | {} | {:.4} {} | {:.4} {} | {} |",
            cell(&c.name),
            if c.passed { "pass" } else { "**FAIL**" },
            c.value,
            c.unit,
            c.limit,
            c.unit,
            cell(&c.detail)
        );
    }
    let losses = lap.segments.largest_losses(3);
    if !losses.is_empty() {
        let _ = writeln!(
            o,
            "\n**Largest losses against Problem 1**\n\n{SEGMENT_HEADER}"
        );
        o.pop();
        for s in losses {
            let _ = writeln!(o, "{}", segment_row(s));
        }
    }
    let _ = writeln!(
        o,
        "\n<details><summary>All {} segments ({})</summary>\n\n{SEGMENT_HEADER}",
        lap.segments.segments.len(),
        cell(&lap.segments.source)
    );
    o.pop();
    for s in &lap.segments.segments {
        let _ = writeln!(o, "{}", segment_row(s));
    }
    let _ = writeln!(o, "\n</details>\n");
}

/// The Markdown document of `report`.
pub fn markdown(report: &CompareReport) -> String {
    let mut o = String::new();
    let verdict = if report.passed {
        format!("✅ all {} checks passed", report.checks_total)
    } else {
        format!(
            "❌ {} of {} checks failed",
            report.checks_failed, report.checks_total
        )
    };
    let _ = writeln!(o, "## lapmcap compare: {verdict}\n");
    if let Some(f) = &report.checks_file {
        let _ = writeln!(o, "Checks: `{}`; {} laps.\n", f, report.laps.len());
    }
    for lap in &report.laps {
        lap_section(&mut o, lap);
    }
    o
}
