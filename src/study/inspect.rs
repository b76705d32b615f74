//! `lapmcap inspect`: what a file holds (every channel with its schema, encodings,
//! message count and rate), what the channel map makes of it (the signals resolved, the
//! time base, the lap timing and the laps found, the units and signs check) or why it
//! finds no telemetry, and a suggested map.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::suggest::{suggest, suggested_map, Suggestion};
use super::{Converted, Input, Session};
use crate::error::{Error, Result};
use crate::ingest::checks::{self, Consistency, Finding};
use crate::ingest::{reader, ChannelMap, ReadStats, Resolved};
use crate::lap::{LapInfo, LapTiming};
use crate::logger::BuiltinMap;

/// The inspection of one file.
#[derive(Debug, Clone, Serialize)]
pub struct InspectReport {
    pub input: PathBuf,
    pub channels: Vec<reader::ChannelInfo>,
    /// The channel map's name.
    pub map: String,
    /// What the input was converted from, when it was a logger file.
    pub converted: Option<Converted>,
    /// Which logged channel fed each signal, when a built-in logger map was used.
    pub builtin_map: Option<BuiltinMap>,
    /// What the map resolved, when it found telemetry.
    pub telemetry: Option<InspectTelemetry>,
    /// Why the map found no telemetry.
    pub telemetry_error: Option<String>,
    /// Candidate fields of each signal, found by name and type.
    pub suggestions: Vec<Suggestion>,
    /// A map to start from (the best candidate of each signal).
    pub suggested_map: String,
}

/// The telemetry the map resolved.
#[derive(Debug, Clone, Serialize)]
pub struct InspectTelemetry {
    pub signals: Vec<Resolved>,
    pub time_base: String,
    pub read: ReadStats,
    pub timing: LapTiming,
    pub laps: Vec<LapInfo>,
    /// How the signals relate (1 = consistent) and the conventions they break.
    pub consistency: Consistency,
    pub findings: Vec<Finding>,
    /// Signals the file does not log, derived from the speed and the GPS path.
    pub derived: Vec<crate::ingest::derive::Derived>,
    /// What was repaired from the data on reading (a speed scaled to the distance and the
    /// GPS path, a distance channel left out).
    pub repairs: Vec<String>,
    /// What the segmentation found (merged crossings, a lap that does not close, a
    /// track length the laps disagree with).
    pub notes: Vec<String>,
    /// How fast the GPS path updates, when the file has one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gps: Option<crate::ingest::GpsRate>,
}

/// Inspects `path` through the user's `map` (and its name), or the map the input calls
/// for (see [`Input::map`]). A file without telemetry is reported, not an error; a file
/// that is not a readable MCAP (or logger file) is.
pub fn inspect(path: &Path, given: Option<&(ChannelMap, String)>) -> Result<InspectReport> {
    let input = Input::open(path)?;
    let data = input.bytes();
    let channels = reader::scan_channels(path, data)?;
    let builtin = match given {
        Some(_) => None,
        None => crate::logger::builtin_map(path, data)?,
    };
    let (map, map_name, builtin) = match input.map_with(given, builtin.clone()) {
        Ok(c) => (c.map, c.name, c.builtin),
        // A built-in map that lacks a required signal still gets a report.
        Err(e @ Error::NoTelemetry { .. }) => {
            let suggestions = suggest(path, data)?;
            return Ok(InspectReport {
                input: path.to_path_buf(),
                channels,
                map: "built-in logger map".to_string(),
                converted: input.converted.clone(),
                builtin_map: builtin,
                telemetry: None,
                telemetry_error: Some(e.to_string()),
                suggested_map: suggested_map(&suggestions),
                suggestions,
            });
        }
        Err(e) => return Err(e),
    };
    let map = &map;
    let (telemetry, telemetry_error) = match Session::from_bytes(path, data, map, &|_, _| {}) {
        Ok(s) => {
            let (consistency, findings) = checks::check(&s.telemetry, map);
            (
                Some(InspectTelemetry {
                    signals: s.telemetry.resolved.clone(),
                    time_base: s.telemetry.base.key().to_string(),
                    read: s.telemetry.stats.clone(),
                    timing: s.timing,
                    laps: s.laps,
                    consistency,
                    findings,
                    derived: s.telemetry.derived.clone(),
                    repairs: s.telemetry.repairs.clone(),
                    notes: s.notes.clone(),
                    gps: s.telemetry.gps,
                }),
                None,
            )
        }
        Err(e @ (Error::NoTelemetry { .. } | Error::Input { .. })) => (None, Some(e.to_string())),
        Err(e) => return Err(e),
    };
    let suggestions = suggest(path, data)?;
    Ok(InspectReport {
        input: path.to_path_buf(),
        channels,
        map: map_name,
        converted: input.converted.clone(),
        builtin_map: builtin,
        telemetry,
        telemetry_error,
        suggested_map: suggested_map(&suggestions),
        suggestions,
    })
}
