//! `lapmcap inspect`: what a file holds (every channel with its schema, encodings,
//! message count and rate), what the channel map makes of it (the signals resolved, the
//! time base, the lap timing and the laps found, the units and signs check) or why it
//! finds no telemetry, and a suggested map.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::suggest::{suggest, suggested_map, Suggestion};
use super::Session;
use crate::error::{Error, Result};
use crate::ingest::checks::{self, Consistency, Finding};
use crate::ingest::{reader, ChannelMap, ReadStats, Resolved};
use crate::lap::{LapInfo, LapTiming};

/// The inspection of one file.
#[derive(Debug, Clone, Serialize)]
pub struct InspectReport {
    pub input: PathBuf,
    pub channels: Vec<reader::ChannelInfo>,
    /// The channel map's name.
    pub map: String,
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
}

/// Inspects `path` through `map` (named `map_name` in the report). A file without
/// telemetry is reported, not an error; a file that is not a readable MCAP is.
pub fn inspect(path: &Path, map: &ChannelMap, map_name: &str) -> Result<InspectReport> {
    let data = reader::map_file(path)?;
    let channels = reader::scan_channels(path, &data)?;
    let (telemetry, telemetry_error) = match Session::from_bytes(path, &data, map, &|_, _| {}) {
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
                }),
                None,
            )
        }
        Err(e @ (Error::NoTelemetry { .. } | Error::Input { .. })) => (None, Some(e.to_string())),
        Err(e) => return Err(e),
    };
    let suggestions = suggest(path, &data)?;
    Ok(InspectReport {
        input: path.to_path_buf(),
        channels,
        map: map_name.to_string(),
        telemetry,
        telemetry_error,
        suggested_map: suggested_map(&suggestions),
        suggestions,
    })
}
