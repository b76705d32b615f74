//! `<stem>.summary.json`: the machine-readable result of `ingest` with the keys of the CLI
//! contract — `lap_time_s` {measured, p1, p3} (measured = the Euler sum on the grid),
//! `measured_clock_time_s`, `envelope`, `solver` per problem, the velocity profile
//! (`s_m`, `v_mps` per lap) — plus the Δv statistics, the fit and solver details and the
//! per-segment table. The document is versioned: `schema_version` (semver, [`SCHEMA_VERSION`])
//! and its JSON Schema `schemas/lapmcap.summary-file.schema.json`; a reader refuses another
//! major version.

use serde::Serialize;

use crate::envelope::Envelope;
use crate::error::{Error, Result};
use crate::ocp::{Sensitivity, SolverSummary};
use crate::study::{Delta, Study};

/// Lap times of the contract [s].
#[derive(Debug, Clone, Serialize)]
pub struct LapTimes {
    pub measured: f64,
    pub p1: Option<f64>,
    pub p3: Option<f64>,
}

/// Δv statistics of an optimal lap against the measurement [m/s], and the final ΔT [s].
#[derive(Debug, Clone, Serialize)]
pub struct DeltaStats {
    pub dv_mean_mps: f64,
    pub dv_min_mps: f64,
    pub dv_max_mps: f64,
    pub dv_rms_mps: f64,
    pub dt_final_s: f64,
}

/// Per-problem details.
#[derive(Debug, Clone, Serialize)]
pub struct ProblemSummary {
    pub lap_time_s: f64,
    pub solver: SolverSummary,
    pub second_stage_trigger: Vec<String>,
    pub sensitivity: Sensitivity,
    pub grip_limited_nodes: usize,
    pub delta: DeltaStats,
}

/// Velocity profiles on the grid [m/s].
#[derive(Debug, Clone, Serialize)]
pub struct Profiles {
    pub measured: Vec<f64>,
    pub p1: Option<Vec<f64>>,
    pub p3: Option<Vec<f64>>,
}

/// The version of the summary document (semver): the major version changes when a key
/// is removed or changes meaning, the minor when keys are added.
pub const SCHEMA_VERSION: &str = "1.0.0";

/// The major version of a `schema_version` string ("1.0.0" → 1), `None` when it is not
/// semver-like.
pub fn schema_major(version: &str) -> Option<u64> {
    version.split('.').next()?.parse().ok()
}

/// The summary document.
#[derive(Debug, Clone, Serialize)]
pub struct SummaryDoc {
    /// [`SCHEMA_VERSION`].
    pub schema_version: String,
    pub input: String,
    pub vehicle: String,
    pub lap: i64,
    pub lap_length_m: f64,
    pub ds_m: f64,
    pub nodes: usize,
    pub lap_time_s: LapTimes,
    pub measured_clock_time_s: f64,
    pub envelope: Envelope,
    pub envelope_source: String,
    pub kappa: f64,
    pub envelope_fit: Option<crate::envelope::FitReport>,
    /// The envelope against the grip-limited samples, band by band.
    pub envelope_check: crate::envelope::EnvelopeCheck,
    /// How the grip-limited samples were chosen: how many each rule kept and why.
    pub grip: crate::lap::GripReport,
    /// The car identified from the log, when it was.
    pub identified_vehicle: Option<crate::vehicle::identify::Identified>,
    pub curvature: crate::lap::CurvatureReport,
    /// `solver` of the contract, per problem.
    pub solver: std::collections::BTreeMap<String, SolverSummary>,
    pub p1: Option<ProblemSummary>,
    pub p3: Option<ProblemSummary>,
    pub s_m: Vec<f64>,
    pub v_mps: Profiles,
    /// What the user should know: data repaired within the limits of the plausibility
    /// checks, findings accepted with `--accept-warnings`, an optimal lap much slower than
    /// the measured one with its likely causes.
    pub warnings: Vec<String>,
    /// The IMU axes a built-in logger map checked against the GPS path and the speed:
    /// which channel is which axis, what was swapped, flipped, rescaled or offset, and the
    /// evidence (empty for a user's map, or a file without GPS).
    pub imu_axes: Vec<crate::logger::map::AxisNote>,
    /// Where the time went: the lap's corners and straights (or given sectors).
    pub segments: crate::study::SegmentTable,
}

fn delta_stats(d: &Delta) -> DeltaStats {
    let (mean, min, max) = d.dv_stats();
    let rms = d.dv_rms();
    DeltaStats {
        dv_mean_mps: mean,
        dv_min_mps: min,
        dv_max_mps: max,
        dv_rms_mps: rms,
        dt_final_s: d.dt.last().copied().unwrap_or_default(),
    }
}

/// Builds the summary of a study.
pub fn summary(study: &Study) -> SummaryDoc {
    let t = &study.table;
    let optimal = study.optimal.as_ref();
    let problem = |sol: &crate::ocp::Solution, d: &Delta| ProblemSummary {
        lap_time_s: sol.lap_time_s,
        solver: sol.solver.clone(),
        second_stage_trigger: sol.second_stage_trigger.clone(),
        sensitivity: sol.sensitivity.clone(),
        grip_limited_nodes: sol.grip_limited_count,
        delta: DeltaStats {
            // The final ΔT is the difference of the two Euler lap times.
            dt_final_s: sol.lap_time_s - t.euler_time_s,
            ..delta_stats(d)
        },
    };
    let mut solver = std::collections::BTreeMap::new();
    let (mut p1, mut p3) = (None, None);
    if let (Some(o), Some(d1), Some(d3)) = (optimal, &study.deltas.p1, &study.deltas.p3) {
        solver.insert("p1".to_string(), o.p1.solver.clone());
        solver.insert("p3".to_string(), o.p3.solver.clone());
        p1 = Some(problem(&o.p1, d1));
        p3 = Some(problem(&o.p3, d3));
    }
    SummaryDoc {
        schema_version: SCHEMA_VERSION.to_string(),
        input: study.input.display().to_string(),
        vehicle: study.vehicle.name.clone(),
        lap: study.lap.number,
        lap_length_m: t.lap_length_m,
        ds_m: t.ds,
        nodes: t.n(),
        lap_time_s: LapTimes {
            measured: t.euler_time_s,
            p1: optimal.map(|o| o.p1.lap_time_s),
            p3: optimal.map(|o| o.p3.lap_time_s),
        },
        measured_clock_time_s: t.clock_time_s,
        envelope: study.envelope.envelope,
        envelope_source: study.envelope.source.clone(),
        kappa: study.envelope.kappa,
        envelope_fit: study.envelope.fit.clone(),
        envelope_check: study.envelope.check.clone(),
        grip: t.grip.clone(),
        identified_vehicle: study.identified.clone(),
        curvature: t.curvature.clone(),
        solver,
        p1,
        p3,
        s_m: t.s_m.clone(),
        v_mps: Profiles {
            measured: t.v_mps.clone(),
            p1: optimal.map(|o| o.p1.v_mps.clone()),
            p3: optimal.map(|o| o.p3.v_mps.clone()),
        },
        warnings: study.warnings.clone(),
        imu_axes: study
            .builtin_map
            .as_ref()
            .map(|b| b.axes.clone())
            .unwrap_or_default(),
        segments: study.segments.clone(),
    }
}

/// Writes the summary JSON atomically.
pub fn write_summary(path: &std::path::Path, doc: &SummaryDoc) -> Result<()> {
    stage_summary(path, doc)?.commit()
}

/// [`write_summary`], staged: complete but not yet visible under `path`.
pub fn stage_summary(path: &std::path::Path, doc: &SummaryDoc) -> Result<crate::atomic::Staged> {
    use std::io::Write;
    let text = serde_json::to_string_pretty(doc).map_err(|e| Error::output(path, e.to_string()))?;
    let (staged, ()) = crate::atomic::stage(path, |f| {
        f.write_all(format!("{text}\n").as_bytes())
            .map_err(|e| Error::io(path, e))
    })?;
    Ok(staged)
}
