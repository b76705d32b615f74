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
pub mod report;
pub mod session;
pub mod solve;
pub mod suggest;

use std::path::{Path, PathBuf};
use std::time::Instant;

pub use delta::{Delta, Deltas};
pub use identify::{identify_file, IdentifyReport};
pub use input::{Converted, Input, MapChoice};
pub use inspect::{inspect, InspectReport};
pub use report::MeasuredReport;
pub use session::Session;
pub use solve::{solve_lap, solve_profile, Optimal, SolveRequest};

use crate::envelope::{choose_envelope, EnvelopeChoice, EnvelopeRequest};
use crate::error::{Error, Result};
use crate::ingest::checks::{self, Consistency};
use crate::ingest::{ChannelMap, Signal};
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
    /// Go on when the data break a convention check (units, signs): the findings are
    /// then reported as warnings instead of refusing the input.
    pub accept_warnings: bool,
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
    /// The session the lap was cut from.
    pub session: Session,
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
    /// Runs the study of `input`.
    pub fn run(input: &Input, opts: &StudyOptions, progress: &dyn Progress) -> Result<Study> {
        let mut clock = Stopwatch::default();
        let choice = input.map(opts.map.as_ref())?;
        let session = Session::from_bytes(&input.path, input.bytes(), &choice.map, &|d, t| {
            progress.update("reading", d, t)
        })?;
        progress.finish("reading");
        let (consistency, findings) = checks::check(&session.telemetry, &choice.map);
        let mut warnings: Vec<String> = findings.iter().map(|f| f.to_string()).collect();
        refuse_unless_accepted(&input.path, &warnings, opts.accept_warnings)?;
        warnings.extend(session.timing.note.iter().cloned());
        clock.lap("read");
        let identified = match &opts.identify {
            Some(id) => Some(identify::identify_session(&session, &opts.table, id)?.0),
            None => None,
        };
        let vehicle = identified
            .as_ref()
            .map_or(&opts.vehicle, |i| &i.vehicle)
            .clone();
        let (lap, samples) = session.lap(opts.lap)?;
        // The same conventions on the lap alone (a sign can flip within a session).
        let lap_consistency = checks::consistency_of(&samples.t, &samples.cols);
        let lap_findings: Vec<checks::Finding> = checks::findings(&lap_consistency, &choice.map)
            .into_iter()
            .filter(|f| {
                !findings
                    .iter()
                    .any(|g| g.signal == f.signal && g.fix == f.fix)
            })
            .collect();
        let lap_text: Vec<String> = lap_findings
            .iter()
            .map(|f| format!("lap {}: {f}", lap.number))
            .collect();
        refuse_unless_accepted(&input.path, &lap_text, opts.accept_warnings)?;
        warnings.extend(lap_text);
        let table = LapTable::build(&samples, &vehicle, &opts.table, &session.path)?;
        // Curvature sources that turn the lap opposite ways with no sign finding above
        // (too few cornering samples for the ratios): refused all the same.
        let sign_found = findings
            .iter()
            .chain(&lap_findings)
            .any(|f| matches!(f.signal, Signal::AccelLat | Signal::YawRate));
        if let (Some(conflict), false) = (table.curvature.sign_conflict(), sign_found) {
            let fix = format!(
                "lap {}: {conflict}; fix: negate the scale of [accel_lat] or of [yaw_rate] in the map, whichever is not left-positive (ISO 8855: left-hand corners positive)",
                lap.number
            );
            refuse_unless_accepted(
                &input.path,
                std::slice::from_ref(&fix),
                opts.accept_warnings,
            )?;
            warnings.push(fix);
        }
        warnings.extend(table.curvature.notes.iter().cloned());
        clock.lap("lap table");
        let envelope = choose_envelope(&table.gl_samples, &opts.envelope)?;
        clock.lap("envelope");
        let optimal = if opts.solve {
            progress.update("solving", 0, 2);
            let o = solve_lap(&table, &vehicle, &envelope.envelope);
            progress.finish("solving");
            clock.lap("solve p1 + p3");
            Some(o?)
        } else {
            None
        };
        let deltas = Deltas::new(
            &table,
            optimal.as_ref().map(|o| o.p1.v_mps.as_slice()),
            optimal.as_ref().map(|o| o.p3.v_mps.as_slice()),
        );
        Ok(Study {
            input: input.path.clone(),
            map_name: choice.name,
            builtin_map: choice.builtin,
            converted: input.converted.clone(),
            vehicle,
            identified,
            session,
            lap,
            table,
            envelope,
            optimal,
            deltas,
            consistency,
            lap_consistency,
            warnings,
            timings: clock,
        })
    }

    /// What the study reports about its measured lap.
    pub fn measured_report(&self) -> MeasuredReport {
        MeasuredReport::of(self)
    }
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
