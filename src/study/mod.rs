//! The study layer: one library call takes an input file and options and returns a typed
//! [`Study`] — the session and its laps, the measured lap on the distance grid, the g-g
//! envelope, the Problem 1 and 3 optima and their comparison series. Every output (MCAP,
//! Rerun recording, summary, compare, report) is a function of a `Study`; the binary only
//! parses flags, calls this layer and renders what it returns.
//!
//! Stages: [`session`] (read and split into laps) → [`crate::lap`] (the grid table) →
//! [`crate::envelope`] (fit or choose the envelope) → [`solve`] (Problems 1 and 3) →
//! [`delta`] (Δv, ΔT). `outputs::ingest` adds the outputs of `lapmcap ingest`.

pub mod delta;
pub mod identify;
pub mod input;
pub mod inspect;
pub mod laps;
pub mod plan;
pub mod plan_doc;
pub mod plausibility;
pub mod report;
pub mod segments;
pub mod session;
pub mod solve;
pub mod suggest;
pub mod sweep;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

pub use delta::{Delta, Deltas};
pub use identify::{identify_file, IdentifyReport};
pub use input::{Converted, Input, MapChoice};
pub use inspect::{inspect, InspectReport};
pub use laps::{study_laps, LapChoice, SessionRead};
pub use plan::{run_plan, KappaPerLap, PlanReport, PlanRequest};
pub use plan_doc::{read_plan_json, LapDoc, PlanDocument};
pub use report::MeasuredReport;
pub use segments::{Segment, SegmentOptions, SegmentTable};
pub use session::Session;
pub use solve::{solve_lap, solve_profile, Optimal, SolveRequest};
pub use sweep::{
    read_sweep_json, run_sweep, AxisRange, SweepCurve, SweepInput, SweepReport, SweepRequest,
};

use crate::envelope::{EnvelopeChoice, EnvelopeRequest};
use crate::error::{Error, Result};
use crate::ingest::checks::Consistency;
use crate::ingest::ChannelMap;
use crate::lap::{LapInfo, LapTable, TableOptions};
use crate::logger::BuiltinMap;
use crate::vehicle::identify::{Identified, IdentifyOptions};
use crate::vehicle::Vehicle;

/// Everything a study needs besides its input.
#[derive(Debug, Clone)]
pub struct StudyOptions {
    /// The user's channel map and its name (the file); `None`: the built-in map of a
    /// logger file, else the canonical layout.
    pub map: Option<(ChannelMap, String)>,
    pub vehicle: Vehicle,
    /// Identify the car from the log's complete laps and use it instead of `vehicle`.
    pub identify: Option<IdentifyOptions>,
    /// The lap to study by number; `None`: the fastest complete lap.
    pub lap: Option<i64>,
    /// Grid spacing, curvature and grip-limited settings.
    pub table: TableOptions,
    /// Which envelope Problem 1 uses.
    pub envelope: EnvelopeRequest,
    /// Solve Problems 1 and 3 (false: stop after the envelope).
    pub solve: bool,
    /// Go on when the data break a convention check (units, signs) or a plausibility
    /// check (a refused lap, an implausible grip-limited share or envelope): the findings
    /// are then reported as warnings instead of refusing the input.
    pub accept_warnings: bool,
    /// The circuit's length [m], when known (`--track-length`; else the map's
    /// `track_length_m`): the reference every lap is checked against.
    pub track_length_m: Option<f64>,
}

impl Default for StudyOptions {
    fn default() -> Self {
        StudyOptions {
            map: None,
            vehicle: Vehicle::f1_hybrid(),
            identify: None,
            lap: None,
            table: TableOptions::default(),
            envelope: EnvelopeRequest::default(),
            solve: true,
            accept_warnings: false,
            track_length_m: None,
        }
    }
}

/// Progress of a long stage (`done` of `total` units), for a progress display.
pub trait Progress: Sync {
    /// `stage` has advanced to `done` of `total`.
    fn update(&self, stage: &str, done: u64, total: u64);
    /// `stage` is finished.
    fn finish(&self, stage: &str);
}

/// No progress display.
pub struct NoProgress;

impl Progress for NoProgress {
    fn update(&self, _: &str, _: u64, _: u64) {}
    fn finish(&self, _: &str) {}
}

/// Wall time per stage [s].
#[derive(Debug, Clone)]
pub struct Stopwatch {
    last: Instant,
    pub stages: Vec<(String, f64)>,
}

impl Default for Stopwatch {
    fn default() -> Self {
        Stopwatch {
            last: Instant::now(),
            stages: Vec::new(),
        }
    }
}

impl Stopwatch {
    /// Ends the stage `name` now.
    pub fn lap(&mut self, name: &str) {
        let now = Instant::now();
        self.stages
            .push((name.to_string(), (now - self.last).as_secs_f64()));
        self.last = now;
    }
}

/// One study of a measured lap.
#[derive(Debug, Clone)]
pub struct Study {
    /// The input file.
    pub input: PathBuf,
    /// The channel map's name ("canonical", its file, or the built-in logger map).
    pub map_name: String,
    /// Which logged channel fed each signal, when a built-in logger map was used.
    pub builtin_map: Option<BuiltinMap>,
    /// What the input was converted from, when it was a logger file.
    pub converted: Option<Converted>,
    pub vehicle: Vehicle,
    /// The identification, when the car was identified from the log.
    pub identified: Option<Identified>,
    /// The session the lap was cut from (shared by the studies of its laps).
    pub session: Arc<Session>,
    /// The lap studied.
    pub lap: LapInfo,
    /// The measured lap on the distance grid.
    pub table: LapTable,
    /// The g-g envelope used by Problem 1.
    pub envelope: EnvelopeChoice,
    /// Problems 1 and 3, unless solving was skipped.
    pub optimal: Option<Optimal>,
    /// Δv and ΔT of the optima against the measurement.
    pub deltas: Deltas,
    /// Where the time went: corners and straights (or given sectors), per segment.
    pub segments: SegmentTable,
    /// How the signals relate (units and signs check, 1 = consistent).
    pub consistency: Consistency,
    /// The same ratios on the studied lap alone.
    pub lap_consistency: Consistency,
    /// What the user should know: convention findings accepted with
    /// `accept_warnings`, lap-timing notes.
    pub warnings: Vec<String>,
    /// Wall time of each stage [s].
    pub timings: Stopwatch,
}

impl Study {
    /// Runs the study of `input` (the lap `opts.lap`).
    pub fn run(input: &Input, opts: &StudyOptions, progress: &dyn Progress) -> Result<Study> {
        SessionRead::read(input, opts, progress)?.study(input, opts.lap, opts, progress)
    }

    /// Splits the lap again with other segment options (e.g. given sectors).
    pub fn resegment(&mut self, opts: &SegmentOptions) -> Result<()> {
        self.segments = segments::segment_table(&self.table, self.optimal.as_ref(), opts)?;
        Ok(())
    }

    /// What the study reports about its measured lap.
    pub fn measured_report(&self) -> MeasuredReport {
        MeasuredReport::of(self)
    }
}

/// Plausibility findings about `what`: refused (an [`Error::Check`], exit 1) unless
/// `accept`, then kept as warnings.
pub(crate) fn gate(
    path: &Path,
    findings: Vec<String>,
    what: &str,
    accept: bool,
    warnings: &mut Vec<String>,
) -> Result<()> {
    if findings.is_empty() {
        return Ok(());
    }
    if !accept {
        return Err(Error::Check(format!(
            "{}: {what}: {} (pass --accept-warnings to go on anyway)",
            path.display(),
            findings.join("; ")
        )));
    }
    warnings.extend(
        findings
            .into_iter()
            .map(|f| format!("{what} (accepted): {f}")),
    );
    Ok(())
}

/// The findings refuse the input (`Error::Check`) unless `accept` turns them into
/// warnings.
pub(crate) fn refuse_unless_accepted(path: &Path, findings: &[String], accept: bool) -> Result<()> {
    if findings.is_empty() || accept {
        return Ok(());
    }
    Err(Error::Check(format!(
        "{}: {} (pass --accept-warnings to go on anyway)",
        path.display(),
        findings.join("; ")
    )))
}
