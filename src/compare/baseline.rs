//! `compare --baseline`: an earlier run's summary (`<stem>.summary.json` of `ingest`, or
//! the per-lap summaries `compare --save-baseline DIR` writes) against this run — the
//! optimal lap times, the envelope parameters and the per-segment Problem 1 times, each
//! with its tolerance, saying which way each moved and where. Only summaries of the same
//! major `schema_version` are read; any other is refused with the version found.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::checks::{BaselineTolerances, CheckOutcome};
use crate::envelope::Envelope;
use crate::error::{Error, Result};
use crate::outputs::summary::{schema_major, SCHEMA_VERSION};
use crate::study::{SegmentTable, Study};

/// The lap times of a baseline summary [s].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BaselineTimes {
    pub measured: f64,
    pub p1: Option<f64>,
    pub p3: Option<f64>,
}

/// What `compare` reads of a summary (every other key is ignored).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BaselineSummary {
    pub schema_version: String,
    pub input: String,
    pub lap: i64,
    pub ds_m: f64,
    pub lap_time_s: BaselineTimes,
    pub envelope: Envelope,
    pub segments: SegmentTable,
}

/// Reads one summary file, refusing another major schema version.
pub fn read_summary(path: &Path) -> Result<BaselineSummary> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| Error::input(path, "summary", format!("not JSON: {e}")))?;
    let ours = schema_major(SCHEMA_VERSION).unwrap_or(0);
    let found = match v.get("schema_version").and_then(|x| x.as_str()) {
        Some(s) => s.to_string(),
        None => {
            return Err(Error::input(
                path,
                "schema_version",
                format!("missing: the summary predates the versioned summary; regenerate the baseline with this lapmcap (schema {SCHEMA_VERSION})"),
            ))
        }
    };
    if schema_major(&found) != Some(ours) {
        return Err(Error::input(
            path,
            "schema_version",
            format!("the baseline is summary schema {found}, this lapmcap reads major version {ours} ({SCHEMA_VERSION}); regenerate the baseline with this lapmcap"),
        ));
    }
    serde_json::from_value(v).map_err(|e| Error::input(path, "summary", e.to_string()))
}

/// The baseline summaries of a file or of every `*.summary.json` in a directory.
pub fn load(path: &Path) -> Result<Vec<(PathBuf, BaselineSummary)>> {
    if !path.is_dir() {
        return Ok(vec![(path.to_path_buf(), read_summary(path)?)]);
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(|e| Error::io(path, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.to_string_lossy().ends_with(".summary.json"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(Error::input(
            path,
            "baseline",
            "no *.summary.json in the directory",
        ));
    }
    files
        .into_iter()
        .map(|f| read_summary(&f).map(|s| (f, s)))
        .collect()
}

/// The baseline of `study` among `all`: the one summary when there is only one, else the
/// one whose input has the study's file name and whose lap is the study's.
pub fn find<'a>(
    all: &'a [(PathBuf, BaselineSummary)],
    study: &Study,
) -> Option<&'a (PathBuf, BaselineSummary)> {
    if all.len() == 1 {
        return all.first();
    }
    let name = study.input.file_name()?;
    all.iter()
        .find(|(_, b)| Path::new(&b.input).file_name() == Some(name) && b.lap == study.lap.number)
}

/// One compared quantity: the baseline's value and this run's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Change {
    pub name: String,
    pub baseline: f64,
    pub now: f64,
}

impl Change {
    pub fn delta(&self) -> f64 {
        self.now - self.baseline
    }
}

/// This run against its baseline.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BaselineDiff {
    pub file: PathBuf,
    /// The baseline's input and lap (a single baseline file is used for every lap).
    pub baseline_input: String,
    pub baseline_lap: i64,
    /// Set when the baseline is of another input file or lap than this one.
    pub other_lap: bool,
    pub lap_times: Vec<Change>,
    pub envelope: Vec<Change>,
    /// Problem 1 time per segment matched by name [s].
    pub segments: Vec<Change>,
    /// Segments of one side only.
    pub unmatched_segments: Vec<String>,
}

/// "0.123 s slower", "0.123 s faster" or "unchanged" for a time change `d` [s].
fn by(d: f64) -> String {
    if d == 0.0 {
        "unchanged".into()
    } else {
        format!(
            "{:.3} s {}",
            d.abs(),
            if d > 0.0 { "slower" } else { "faster" }
        )
    }
}

/// Compares `study` with `base` and checks each part against `tol`.
pub fn diff(
    study: &Study,
    file: &Path,
    base: &BaselineSummary,
    tol: &BaselineTolerances,
) -> (BaselineDiff, Vec<CheckOutcome>) {
    let mut lap_times = Vec::new();
    if let Some(o) = &study.optimal {
        for (n, b, now) in [
            ("p1", base.lap_time_s.p1, o.p1.lap_time_s),
            ("p3", base.lap_time_s.p3, o.p3.lap_time_s),
        ] {
            if let Some(b) = b {
                lap_times.push(Change {
                    name: n.into(),
                    baseline: b,
                    now,
                });
            }
        }
    }
    let (e0, e1) = (&base.envelope, &study.envelope.envelope);
    let envelope: Vec<Change> = [
        ("c1", e0.c1, e1.c1),
        ("c2", e0.c2, e1.c2),
        ("c3", e0.c3, e1.c3),
        ("r_pos", e0.r_pos, e1.r_pos),
        ("r_neg", e0.r_neg, e1.r_neg),
    ]
    .into_iter()
    .map(|(n, b, now)| Change {
        name: n.into(),
        baseline: b,
        now,
    })
    .collect();
    let mut segments = Vec::new();
    let mut unmatched = Vec::new();
    // Segments match by name and place (within two grid steps), so a baseline of another
    // lap or split does not compare unrelated stretches.
    let place = 2.0 * study.table.ds.max(base.ds_m);
    let same = |a: &crate::study::Segment, b: &crate::study::Segment| {
        a.name == b.name
            && (a.s_start_m - b.s_start_m).abs() <= place
            && (a.s_end_m - b.s_end_m).abs() <= place
    };
    for s in &study.segments.segments {
        let b = base.segments.segments.iter().find(|b| same(s, b));
        match (b.and_then(|b| b.p1), s.p1) {
            (Some(bp), Some(sp)) => segments.push(Change {
                name: s.name.clone(),
                baseline: bp.time_s,
                now: sp.time_s,
            }),
            _ => unmatched.push(s.name.clone()),
        }
    }
    for b in &base.segments.segments {
        if !study.segments.segments.iter().any(|s| same(s, b)) {
            unmatched.push(format!("{} (baseline)", b.name));
        }
    }
    let name = |p: &Path| p.file_name().map(|n| n.to_os_string());
    let d = BaselineDiff {
        file: file.to_path_buf(),
        baseline_input: base.input.clone(),
        baseline_lap: base.lap,
        other_lap: name(Path::new(&base.input)) != name(&study.input)
            || base.lap != study.lap.number,
        lap_times,
        envelope,
        segments,
        unmatched_segments: unmatched,
    };
    let checks = d.checks(tol);
    (d, checks)
}

impl BaselineDiff {
    /// The `n` segments whose Problem 1 time moved most, largest |Δ| first.
    pub fn largest_segment_changes(&self, n: usize) -> Vec<&Change> {
        let mut v: Vec<&Change> = self.segments.iter().collect();
        v.sort_by(|a, b| b.delta().abs().total_cmp(&a.delta().abs()));
        v.truncate(n);
        v
    }

    fn where_(&self) -> String {
        let parts: Vec<String> = self
            .largest_segment_changes(3)
            .iter()
            .map(|c| format!("{} {:+.3} s", c.name, c.delta()))
            .collect();
        if parts.is_empty() {
            String::new()
        } else {
            format!("; most in {}", parts.join(", "))
        }
    }

    /// A note when the baseline is of another input or lap.
    fn other(&self) -> String {
        if self.other_lap {
            format!(
                " [baseline is {} lap {}]",
                self.baseline_input, self.baseline_lap
            )
        } else {
            String::new()
        }
    }

    fn checks(&self, tol: &BaselineTolerances) -> Vec<CheckOutcome> {
        let mut out = Vec::new();
        for c in &self.lap_times {
            let d = c.delta();
            out.push(CheckOutcome::at_most(
                format!("baseline.{}.lap_time", c.name),
                d.abs(),
                tol.lap_time_s,
                "s",
                format!(
                    "{} optimal lap {} than the baseline ({:.3} → {:.3} s){}",
                    c.name.to_uppercase(),
                    by(d),
                    c.baseline,
                    c.now,
                    if c.name == "p1" {
                        self.where_()
                    } else {
                        String::new()
                    }
                ) + &self.other(),
            ));
        }
        let rel = |c: &Change| 100.0 * c.delta() / c.baseline.abs().max(1e-12);
        if let Some(w) = self
            .envelope
            .iter()
            .max_by(|a, b| rel(a).abs().total_cmp(&rel(b).abs()))
        {
            out.push(CheckOutcome::at_most(
                "baseline.envelope".into(),
                rel(w).abs(),
                tol.envelope_pct,
                "%",
                format!(
                    "largest change {} {:+.3} % ({:.6} → {:.6})",
                    w.name,
                    rel(w),
                    w.baseline,
                    w.now
                ),
            ));
        }
        if !self.unmatched_segments.is_empty() {
            out.push(CheckOutcome {
                name: "baseline.segments".into(),
                passed: false,
                value: self.unmatched_segments.len() as f64,
                limit: 0.0,
                unit: "segments".into(),
                detail: format!(
                    "the segments differ from the baseline's: {} on one side only",
                    self.unmatched_segments.join(", ")
                ),
            });
        } else if let Some(w) = self.largest_segment_changes(1).first() {
            let d = w.delta();
            out.push(CheckOutcome::at_most(
                "baseline.segments".into(),
                d.abs(),
                tol.segment_time_s,
                "s",
                format!(
                    "largest change {}: P1 {} ({:.3} → {:.3} s)",
                    w.name,
                    by(d),
                    w.baseline,
                    w.now
                ),
            ));
        }
        out
    }
}
