//! The binary's side of `compare` and `report`: compare's flags turned into a
//! [`CompareRequest`] (checks file, then the flags over it), the lap progress bar on
//! stderr (hidden with --json, --quiet, or when stderr is not a terminal), the text
//! verdict (one line per lap and check, each lap's three largest losses, a closing
//! count), and the text of `report` (the files written).

use std::fmt::Write as _;

use indicatif::ProgressBar;

use lapmcap::compare::{Checks, CompareProgress, CompareReport, CompareRequest, Limits};
use lapmcap::study::segments::read_sectors;
use lapmcap::study::{LapChoice, SegmentOptions, StudyOptions};
use lapmcap::{Error, Result};

use crate::cli::CompareArgs;

/// The request of `compare`'s flags.
pub fn request(a: &CompareArgs, study: StudyOptions) -> Result<CompareRequest> {
    let mut checks = match &a.checks {
        Some(p) => Checks::read(p)?,
        None => Checks::default(),
    };
    let flags = Limits {
        max_lap_time_delta_s: a.max_lap_time_delta,
        max_lap_time_delta_pct: a.max_lap_time_delta_pct,
        max_dv_rms_mps: a.max_dv_rms,
        max_dv_abs_mps: a.max_dv_abs,
    };
    checks.p1 = checks.p1.overridden_by(&flags);
    checks.p3 = checks.p3.overridden_by(&flags);
    let b = &mut checks.baseline;
    b.lap_time_s = a.baseline_lap_time_tol.unwrap_or(b.lap_time_s);
    b.envelope_pct = a.baseline_envelope_tol.unwrap_or(b.envelope_pct);
    b.segment_time_s = a.baseline_segment_tol.unwrap_or(b.segment_time_s);
    let mut segments = SegmentOptions::default();
    if let Some(p) = &a.sectors {
        segments.sectors = Some((read_sectors(p)?, p.display().to_string()));
    }
    if let Some(d) = &a.save_baseline {
        std::fs::create_dir_all(d).map_err(|e| Error::io(d, e))?;
    }
    Ok(CompareRequest {
        inputs: a.inputs.clone(),
        laps: if a.laps.is_some() {
            LapChoice::All
        } else {
            LapChoice::One(a.lap)
        },
        study,
        checks,
        baseline: a.baseline.clone(),
        segments,
        save_baseline: a.save_baseline.clone(),
        junit: a.junit.clone(),
        markdown: a.markdown.clone(),
    })
}

/// Laps done of laps found, on stderr.
pub struct LapBar(ProgressBar);

impl LapBar {
    pub fn new(hidden: bool) -> LapBar {
        LapBar(crate::commands::progress_bar(
            hidden,
            "laps {pos}/{len} [{bar:30}] {elapsed}",
        ))
    }

    pub fn finish(&self) {
        self.0.finish_and_clear();
    }
}

impl CompareProgress for LapBar {
    fn laps_found(&self, n: usize) {
        self.0.inc_length(n as u64);
    }

    fn lap_done(&self) {
        self.0.inc(1);
    }
}

/// The text verdict.
pub fn text(r: &CompareReport) -> String {
    let mut o = String::new();
    for lap in &r.laps {
        for c in &lap.checks {
            let _ = writeln!(
                o,
                "{}  {}  {}  {:.4} {} (limit {:.4} {})  {}",
                if c.passed { "PASS" } else { "FAIL" },
                lap.label,
                c.name,
                c.value,
                c.unit,
                c.limit,
                c.unit,
                c.detail
            );
        }
        let losses: Vec<String> = lap
            .segments
            .largest_losses(3)
            .iter()
            .map(|s| {
                let brake = s.brake_delta_p1_m().map_or(String::new(), |d| {
                    if d.abs() < 0.5 {
                        ", brakes where P1 does".to_string()
                    } else {
                        format!(
                            ", brakes {:.0} m {} than P1",
                            d.abs(),
                            if d < 0.0 { "earlier" } else { "later" }
                        )
                    }
                });
                format!(
                    "{} {:+.3} s ({:.0}–{:.0} m{brake})",
                    s.name,
                    s.loss_p1_s.unwrap_or(0.0),
                    s.s_start_m,
                    s.s_end_m
                )
            })
            .collect();
        if !losses.is_empty() {
            let _ = writeln!(
                o,
                "      {}  largest losses vs P1: {}",
                lap.label,
                losses.join("; ")
            );
        }
        for w in &lap.warnings {
            let _ = writeln!(o, "      {}  warning: {w}", lap.label);
        }
    }
    for p in &r.written {
        let _ = writeln!(o, "wrote {}", p.display());
    }
    let _ = writeln!(
        o,
        "compare: {} laps, {} checks, {} passed, {} failed ({:.2} s)",
        r.laps.len(),
        r.checks_total,
        r.checks_total - r.checks_failed,
        r.checks_failed,
        r.wall_time_s
    );
    o
}

/// The text of `report`.
pub fn report_text(r: &lapmcap::report::ReportWritten) -> String {
    let mut o = String::new();
    for f in &r.figures {
        let _ = writeln!(
            o,
            "figure {:12} {}×{}  {}",
            f.name, f.width, f.height, f.title
        );
    }
    for s in &r.skipped {
        let _ = writeln!(o, "skipped {s}");
    }
    let _ = writeln!(o, "wrote  {}", r.index.display());
    o
}
