//! The car of a session identified from its complete laps (`lapmcap identify`, and
//! `ingest --identify-vehicle`): each lap's longitudinal acceleration chosen as the lap
//! table chooses it, its full-throttle level calibrated as the grip-limited set
//! calibrates it, then [`crate::vehicle::identify`] on all of them together.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::input::Input;
use super::session::Session;
use super::StudyOptions;
use crate::error::{Error, Result};
use crate::ingest::{checks, ChannelMap, Signal};
use crate::lap::accel::{longitudinal, AccelLongReport};
use crate::lap::grip::throttle::calibrate;
use crate::lap::TableOptions;
use crate::vehicle::identify::{identify, Identified, IdentifyInput, IdentifyOptions};

/// What `lapmcap identify` reports.
#[derive(Debug, Clone, Serialize)]
pub struct IdentifyReport {
    pub input: PathBuf,
    pub map: String,
    /// The laps whose samples were used.
    pub laps: Vec<i64>,
    /// Per lap: which longitudinal acceleration was used.
    pub accel_long: Vec<AccelLongReport>,
    pub identified: Identified,
    /// Convention findings accepted with `accept_warnings`.
    pub warnings: Vec<String>,
}

/// The name of a car identified from `path`.
pub fn identified_name(path: &Path) -> String {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "log".into());
    format!("identified from {stem}")
}

/// Identifies the car of `session` from its complete laps.
pub fn identify_session(
    session: &Session,
    table: &TableOptions,
    opts: &IdentifyOptions,
) -> Result<(Identified, Vec<i64>, Vec<AccelLongReport>)> {
    let laps: Vec<i64> = session
        .laps
        .iter()
        .filter(|l| l.complete)
        .map(|l| l.number)
        .collect();
    if laps.is_empty() {
        return Err(Error::input(
            &session.path,
            "lap",
            "no complete lap to identify the car from",
        ));
    }
    let mut samples = Vec::new();
    let mut reports = Vec::new();
    for &n in &laps {
        let (_, lap) = session.lap(Some(n))?;
        let (a, report) = longitudinal(&lap, table.accel_long);
        reports.push(report);
        samples.push((lap, a));
    }
    let inputs: Vec<IdentifyInput> = samples
        .iter()
        .map(|(lap, a)| {
            let v = lap.col(Signal::Speed).unwrap_or(&[]);
            let th = lap.col(Signal::Throttle).unwrap_or(&[]);
            let cal = calibrate(th, v, &table.grip);
            IdentifyInput {
                t: &lap.t,
                v,
                a_long: a,
                throttle: th,
                brake: lap.col(Signal::Brake),
                slope: lap.col(Signal::Slope),
                full_throttle: cal.full_throttle,
                full_throttle_limit: cal.limit,
            }
        })
        .collect();
    let id = identify(
        &inputs,
        opts,
        &identified_name(&session.path),
        &session.path,
    )?;
    Ok((id, laps, reports))
}

/// `lapmcap identify`: reads `path` through `map` (as a study would: the user's map, a
/// logger's built-in map, or the canonical layout), checks its conventions and
/// identifies the car.
pub fn identify_file(
    path: &Path,
    map: Option<&(ChannelMap, String)>,
    study: &StudyOptions,
    opts: &IdentifyOptions,
) -> Result<IdentifyReport> {
    let input = Input::open(path)?;
    let choice = input.map(map)?;
    let session = Session::from_bytes(path, input.bytes(), &choice.map, &|_, _| {})?;
    let (_, findings) = checks::check(&session.telemetry, &choice.map);
    let warnings: Vec<String> = findings.iter().map(|f| f.to_string()).collect();
    super::refuse_unless_accepted(path, &warnings, study.accept_warnings)?;
    let (identified, laps, accel_long) = identify_session(&session, &study.table, opts)?;
    Ok(IdentifyReport {
        input: path.to_path_buf(),
        map: choice.name,
        laps,
        accel_long,
        identified,
        warnings,
    })
}
