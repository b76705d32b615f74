//! `lapmcap compare`: headless measured-vs-optimal verdicts for CI. Each lap of each input
//! is studied (read once per input, laps and inputs in parallel on the rayon pool), then
//! checked ([`checks`]: lap-time and Δv limits per problem) and, with a baseline, compared
//! with an earlier run ([`baseline`]: optimal lap times, envelope, per-segment times). The
//! verdicts go to JUnit XML ([`junit`]) and a Markdown job summary ([`markdown`]); the
//! binary renders the text and JSON.

pub mod baseline;
pub mod checks;
pub mod junit;
pub mod markdown;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;
use serde::Serialize;

pub use baseline::{BaselineDiff, BaselineSummary};
pub use checks::{BaselineTolerances, CheckOutcome, Checks, Limits};

use crate::atomic::write_bytes_atomic;
use crate::error::{Error, Result};
use crate::outputs::summary::{summary, write_summary};
use crate::study::{
    study_laps, Input, LapChoice, SegmentOptions, SegmentTable, Study, StudyOptions,
};

/// What `compare` is asked to do.
#[derive(Debug, Clone)]
pub struct CompareRequest {
    pub inputs: Vec<PathBuf>,
    /// The study of each lap (its `lap` is ignored: `laps` picks them).
    pub study: StudyOptions,
    pub laps: LapChoice,
    pub checks: Checks,
    /// A baseline summary file or a directory of them.
    pub baseline: Option<PathBuf>,
    /// How laps are split into segments (given sectors or the curvature split).
    pub segments: SegmentOptions,
    /// Write one summary per lap here (`<stem>.lap<N>.summary.json`), a later baseline.
    pub save_baseline: Option<PathBuf>,
    pub junit: Option<PathBuf>,
    pub markdown: Option<PathBuf>,
}

/// Progress of a compare run (called from worker threads).
pub trait CompareProgress: Sync {
    /// `n` more laps are to be studied.
    fn laps_found(&self, n: usize);
    /// One more lap is done.
    fn lap_done(&self);
}

/// No progress display.
pub struct NoCompareProgress;

impl CompareProgress for NoCompareProgress {
    fn laps_found(&self, _: usize) {}
    fn lap_done(&self) {}
}

/// The lap times of a verdict [s]: the measured Euler time and the optima.
#[derive(Debug, Clone, Serialize)]
pub struct VerdictTimes {
    pub measured: f64,
    pub measured_clock: f64,
    pub p1: f64,
    pub p3: f64,
}

/// The verdict on one lap.
#[derive(Debug, Clone, Serialize)]
pub struct LapVerdict {
    pub input: PathBuf,
    pub lap: i64,
    /// "<file name> lap <N>".
    pub label: String,
    pub passed: bool,
    pub lap_time_s: VerdictTimes,
    pub checks: Vec<CheckOutcome>,
    pub segments: SegmentTable,
    pub baseline: Option<BaselineDiff>,
    pub warnings: Vec<String>,
}

/// The verdict of a compare run.
#[derive(Debug, Clone, Serialize)]
pub struct CompareReport {
    pub passed: bool,
    pub checks_total: usize,
    pub checks_failed: usize,
    pub checks_file: Option<String>,
    pub laps: Vec<LapVerdict>,
    /// Files written (JUnit, Markdown, saved summaries).
    pub written: Vec<PathBuf>,
    /// Wall time of the whole run [s].
    pub wall_time_s: f64,
}

/// Runs `compare`: studies, checks, writes the requested files.
pub fn run(req: &CompareRequest, progress: &dyn CompareProgress) -> Result<CompareReport> {
    let t0 = std::time::Instant::now();
    if req.inputs.is_empty() {
        return Err(Error::Usage("compare: no input given".into()));
    }
    if !req.checks.any_limit() && req.baseline.is_none() {
        return Err(Error::Usage(
            "compare: no check given (--checks FILE, --max-lap-time-delta, --max-lap-time-delta-pct, --max-dv-rms, --max-dv-abs or --baseline)".into(),
        ));
    }
    req.checks
        .validate()
        .map_err(|m| Error::Usage(format!("compare: {m}")))?;
    // Read the baseline first: a refused baseline should not cost the studies.
    let baselines = match &req.baseline {
        Some(p) => Some(baseline::load(p)?),
        None => None,
    };
    let opts = StudyOptions {
        solve: true,
        ..req.study.clone()
    };
    let laps_done = AtomicUsize::new(0);
    let per_input: Vec<Result<Vec<Study>>> = req
        .inputs
        .par_iter()
        .map(|p| {
            let input = Input::open(p)?;
            study_laps(
                &input,
                req.laps,
                &opts,
                &|n| progress.laps_found(n),
                &|| {
                    laps_done.fetch_add(1, Ordering::Relaxed);
                    progress.lap_done();
                },
            )
        })
        .collect();
    let mut studies = Vec::new();
    for r in per_input {
        studies.extend(r?);
    }
    let mut laps = Vec::with_capacity(studies.len());
    let mut written = Vec::new();
    for mut study in studies {
        if req.segments != SegmentOptions::default() {
            study.resegment(&req.segments)?;
        }
        if let Some(dir) = &req.save_baseline {
            let p = dir.join(format!(
                "{}.lap{}.summary.json",
                stem(&study.input),
                study.lap.number
            ));
            write_summary(&p, &summary(&study))?;
            written.push(p);
        }
        laps.push(verdict(&study, req, baselines.as_deref())?);
    }
    let checks_total = laps.iter().map(|l| l.checks.len()).sum();
    let checks_failed = laps
        .iter()
        .map(|l| l.checks.iter().filter(|c| !c.passed).count())
        .sum();
    let mut report = CompareReport {
        passed: checks_failed == 0,
        checks_total,
        checks_failed,
        checks_file: req.checks.file.clone(),
        laps,
        written,
        wall_time_s: 0.0,
    };
    report.wall_time_s = t0.elapsed().as_secs_f64();
    if let Some(p) = &req.junit {
        write_bytes_atomic(p, junit::junit_xml(&report).as_bytes())?;
        report.written.push(p.clone());
    }
    if let Some(p) = &req.markdown {
        write_bytes_atomic(p, markdown::markdown(&report).as_bytes())?;
        report.written.push(p.clone());
    }
    Ok(report)
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn verdict(
    study: &Study,
    req: &CompareRequest,
    baselines: Option<&[(PathBuf, BaselineSummary)]>,
) -> Result<LapVerdict> {
    let mut checks = checks::lap_checks(study, &req.checks)?;
    let label = format!(
        "{} lap {}",
        study
            .input
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        study.lap.number
    );
    let mut diff = None;
    if let Some(all) = baselines {
        match baseline::find(all, study) {
            Some((file, base)) => {
                let (d, c) = baseline::diff(study, file, base, &req.checks.baseline);
                checks.extend(c);
                diff = Some(d);
            }
            None => checks.push(CheckOutcome {
                name: "baseline".into(),
                passed: false,
                value: 0.0,
                limit: 0.0,
                unit: String::new(),
                detail: format!(
                    "no baseline summary for {label} in {}",
                    req.baseline
                        .as_deref()
                        .map(|p| p.display().to_string())
                        .unwrap_or_default()
                ),
            }),
        }
    }
    let o = study
        .optimal
        .as_ref()
        .ok_or_else(|| Error::Usage("compare: the study was not solved".into()))?;
    Ok(LapVerdict {
        input: study.input.clone(),
        lap: study.lap.number,
        label,
        passed: checks.iter().all(|c| c.passed),
        lap_time_s: VerdictTimes {
            measured: study.table.euler_time_s,
            measured_clock: study.table.clock_time_s,
            p1: o.p1.lap_time_s,
            p3: o.p3.lap_time_s,
        },
        checks,
        segments: study.segments.clone(),
        baseline: diff,
        warnings: study.warnings.clone(),
    })
}
