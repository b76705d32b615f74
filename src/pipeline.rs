//! The stages wired together for one input file: read telemetry through the channel map,
//! split and classify laps, pick the lap, and rebuild it on the distance grid. The CLI's
//! `ingest` and `inspect` call these; each stage stays usable on its own.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::Result;
use crate::ingest::{self, ChannelMap, ReadStats, Resolved, Telemetry};
use crate::lap::{self, LapInfo, LapSamples};
use crate::table::{LapTable, TableOptions};
use crate::vehicle::Vehicle;

/// A file read and split into laps.
#[derive(Debug, Clone)]
pub struct Session {
    pub path: PathBuf,
    pub telemetry: Telemetry,
    /// Cumulative distance per sample [m].
    pub s: Vec<f64>,
    pub laps: Vec<LapInfo>,
}

impl Session {
    /// Reads `path` through `map` and splits it into laps.
    pub fn read(path: &Path, map: &ChannelMap, progress: &dyn Fn(u64, u64)) -> Result<Session> {
        let data = ingest::reader::map_file(path)?;
        Session::from_bytes(path, &data, map, progress)
    }

    /// Like [`Session::read`] on the file's bytes already in memory (a mapping the caller
    /// keeps, e.g. to copy the very same input into the output MCAP).
    pub fn from_bytes(
        path: &Path,
        data: &[u8],
        map: &ChannelMap,
        progress: &dyn Fn(u64, u64),
    ) -> Result<Session> {
        let telemetry = ingest::read_telemetry_bytes(path, data, map, progress)?;
        let s = lap::cumulative_distance(&telemetry);
        let laps = lap::segment(&telemetry, &s);
        Ok(Session {
            path: path.to_path_buf(),
            telemetry,
            s,
            laps,
        })
    }

    /// The samples of the requested lap, or of the fastest complete one.
    pub fn lap(&self, requested: Option<i64>) -> Result<(LapInfo, LapSamples)> {
        let info = lap::select(&self.laps, requested, &self.path)?.clone();
        let samples = LapSamples::extract(&self.telemetry, &self.s, &info);
        Ok((info, samples))
    }

    /// The distance-domain table of the requested lap.
    pub fn table(
        &self,
        requested: Option<i64>,
        vehicle: &Vehicle,
        opts: &TableOptions,
    ) -> Result<(LapInfo, LapTable)> {
        let (info, samples) = self.lap(requested)?;
        let table = LapTable::build(&samples, vehicle, opts, &self.path)?;
        Ok((info, table))
    }
}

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
    pub curvature: crate::curvature::CurvatureReport,
    pub grip_limited_nodes: usize,
    pub grip_limited_samples: usize,
}

impl MeasuredReport {
    /// Collects the report of a lap table.
    pub fn new(
        session: &Session,
        map_name: &str,
        vehicle: &Vehicle,
        info: &LapInfo,
        table: &LapTable,
    ) -> Self {
        MeasuredReport {
            input: session.path.clone(),
            map: map_name.to_string(),
            vehicle: vehicle.name.clone(),
            signals: session.telemetry.resolved.clone(),
            time_base: session.telemetry.base.key().to_string(),
            read: session.telemetry.stats.clone(),
            laps: session.laps.clone(),
            lap: info.number,
            lap_length_m: table.lap_length_m,
            measured_clock_time_s: table.clock_time_s,
            measured_euler_time_s: table.euler_time_s,
            ds_m: table.ds,
            nodes: table.n(),
            curvature: table.curvature.clone(),
            grip_limited_nodes: table.grip_limited.iter().filter(|g| **g).count(),
            grip_limited_samples: table.gl_samples.len(),
        }
    }
}

/// Which envelope a study uses and where it came from.
#[derive(Debug, Clone, Serialize)]
pub struct EnvelopeChoice {
    /// The envelope used downstream (after any κ scaling).
    pub envelope: crate::envelope::Envelope,
    /// "fit" (Problem 2 on the lap's grip-limited samples) or the file it was read from.
    pub source: String,
    /// The κ applied (paper eq. 65).
    pub kappa: f64,
    /// The fit's report, when the envelope was fitted.
    pub fit: Option<crate::envelope::FitReport>,
    /// The κ identification, when asked for.
    pub kappa_fit: Option<crate::envelope::KappaReport>,
}

/// Picks the envelope: `given` (from a file named `source`) or a fit of `gl`; then either
/// scales it by `kappa` or, with `identify_kappa`, by the κ that best matches `gl`.
pub fn choose_envelope(
    gl: &[crate::envelope::GlPoint],
    given: Option<(crate::envelope::Envelope, String)>,
    kappa: Option<f64>,
    identify_kappa: bool,
) -> Result<EnvelopeChoice> {
    use crate::envelope::{fit, fit_kappa, FitOptions, KappaOptions};
    if let Some(k) = kappa {
        if !(k.is_finite() && k > 0.0) {
            return Err(crate::Error::Usage(format!("--kappa must be > 0, got {k}")));
        }
        if identify_kappa {
            return Err(crate::Error::Usage(
                "--kappa and --identify-kappa exclude each other".into(),
            ));
        }
    }
    let (base, source, fit_report) = match given {
        Some((e, src)) => (e, src, None),
        None => {
            let r = fit(gl, &FitOptions::default())?;
            (r.envelope, "fit".to_string(), Some(r))
        }
    };
    if identify_kappa {
        let kr = fit_kappa(&base, gl, &KappaOptions::default())?;
        return Ok(EnvelopeChoice {
            envelope: base.scaled(kr.kappa),
            source,
            kappa: kr.kappa,
            fit: fit_report,
            kappa_fit: Some(kr),
        });
    }
    let k = kappa.unwrap_or(1.0);
    Ok(EnvelopeChoice {
        envelope: base.scaled(k),
        source,
        kappa: k,
        fit: fit_report,
        kappa_fit: None,
    })
}

/// The grid profile of a measured lap: its curvature and slope, unbounded speed.
pub fn lap_profile(table: &LapTable) -> crate::track::GridProfile {
    crate::track::GridProfile {
        ds: table.ds,
        s_m: table.s_m.clone(),
        gamma: table.gamma_1pm.clone(),
        slope: table.slope_rad.clone(),
        v_max: vec![f64::INFINITY; table.n()],
    }
}

/// Problems 1 and 3 solved on a measured lap.
#[derive(Debug, Clone, Serialize)]
pub struct Optimal {
    pub p1: crate::ocp::Solution,
    pub p3: crate::ocp::Solution,
}

/// Solves Problem 1 (with `envelope`) and Problem 3 (v_max = the measured speed on the
/// grip-limited nodes) on the measured lap's curvature.
pub fn solve_lap(
    table: &LapTable,
    vehicle: &Vehicle,
    envelope: &crate::envelope::Envelope,
) -> Result<Optimal> {
    use crate::ocp::{solve, vmax_from_measured, Problem, SolveOptions};
    let opts = SolveOptions::default();
    let profile = lap_profile(table);
    let mut p3_profile = profile.clone();
    p3_profile.v_max = vmax_from_measured(&table.v_mps, &table.grip_limited);
    // The two problems are independent: solve them side by side.
    let (p1, p3) = std::thread::scope(|sc| {
        let h3 = sc.spawn(|| solve(&p3_profile, vehicle, Problem::P3, &opts));
        let p1 = solve(&profile, vehicle, Problem::P1(*envelope), &opts);
        let p3 = h3.join().unwrap_or_else(|_| {
            Err(crate::Error::Solver(
                "the Problem 3 solver thread panicked".into(),
            ))
        });
        (p1, p3)
    });
    let (p1, mut p3) = (p1?, p3?);
    p3.envelope = Some(*envelope);
    Ok(Optimal { p1, p3 })
}
