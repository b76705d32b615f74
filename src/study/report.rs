//! What a study reports about its measured lap, as plain data: the read (signals, time
//! base, statistics), the laps found, the lap studied on the grid, its curvature and its
//! grip-limited set. The binary renders it as text or JSON.

use std::path::PathBuf;

use serde::Serialize;

use super::Study;
use crate::ingest::checks::Consistency;
use crate::ingest::{ReadStats, Resolved};
use crate::lap::{AccelLongReport, CurvatureReport, GripReport, LapInfo, LapTiming};

/// What `ingest` reports about the measured lap.
#[derive(Debug, Clone, Serialize)]
pub struct MeasuredReport {
    pub input: PathBuf,
    pub map: String,
    pub vehicle: String,
    pub signals: Vec<Resolved>,
    pub time_base: String,
    pub read: ReadStats,
    pub laps: Vec<LapInfo>,
    pub lap: i64,
    pub lap_length_m: f64,
    pub measured_clock_time_s: f64,
    pub measured_euler_time_s: f64,
    pub ds_m: f64,
    pub nodes: usize,
    pub curvature: CurvatureReport,
    pub grip_limited_nodes: usize,
    pub grip_limited_samples: usize,
    /// How the grip-limited samples were chosen: how many each rule kept and why.
    pub grip: GripReport,
    /// The longitudinal acceleration of the g-g plane and why.
    pub accel_long: AccelLongReport,
    /// The lateral acceleration of the g-g plane.
    pub gl_lateral: String,
    /// The line crossings and their source.
    pub timing: LapTiming,
    /// Units and signs check (1 = consistent).
    pub consistency: Consistency,
    /// The same ratios on the lap studied (e.g. its a_lat / v·yaw_rate sign agreement).
    pub lap_consistency: Consistency,
    pub warnings: Vec<String>,
}

impl MeasuredReport {
    /// The report of a study's measured lap.
    pub fn of(study: &Study) -> MeasuredReport {
        let (session, table) = (&study.session, &study.table);
        MeasuredReport {
            input: study.input.clone(),
            map: study.map_name.clone(),
            vehicle: study.vehicle.name.clone(),
            signals: session.telemetry.resolved.clone(),
            time_base: session.telemetry.base.key().to_string(),
            read: session.telemetry.stats.clone(),
            laps: session.laps.clone(),
            lap: study.lap.number,
            lap_length_m: table.lap_length_m,
            measured_clock_time_s: table.clock_time_s,
            measured_euler_time_s: table.euler_time_s,
            ds_m: table.ds,
            nodes: table.n(),
            curvature: table.curvature.clone(),
            grip_limited_nodes: table.grip_limited.iter().filter(|g| **g).count(),
            grip_limited_samples: table.gl_samples.len(),
            grip: table.grip.clone(),
            accel_long: table.accel_long.clone(),
            gl_lateral: table.gl_lateral.clone(),
            timing: session.timing.clone(),
            consistency: study.consistency.clone(),
            lap_consistency: study.lap_consistency.clone(),
            warnings: study.warnings.clone(),
        }
    }
}
