//! `lapmcap inspect`: what a file holds (every channel with its schema, encodings,
//! message count and rate) and what the channel map makes of it (the signals resolved,
//! the time base, the laps found), or why it finds no telemetry.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::Session;
use crate::error::{Error, Result};
use crate::ingest::{reader, ChannelMap, ReadStats, Resolved};
use crate::lap::LapInfo;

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
}

/// The telemetry the map resolved.
#[derive(Debug, Clone, Serialize)]
pub struct InspectTelemetry {
    pub signals: Vec<Resolved>,
    pub time_base: String,
    pub read: ReadStats,
    pub laps: Vec<LapInfo>,
}

/// Inspects `path` through `map` (named `map_name` in the report). A file without
/// telemetry is reported, not an error; a file that is not a readable MCAP is.
pub fn inspect(path: &Path, map: &ChannelMap, map_name: &str) -> Result<InspectReport> {
    let data = reader::map_file(path)?;
    let channels = reader::scan_channels(path, &data)?;
    let (telemetry, telemetry_error) = match Session::from_bytes(path, &data, map, &|_, _| {}) {
        Ok(s) => (
            Some(InspectTelemetry {
                signals: s.telemetry.resolved.clone(),
                time_base: s.telemetry.base.key().to_string(),
                read: s.telemetry.stats.clone(),
                laps: s.laps,
            }),
            None,
        ),
        Err(e @ (Error::NoTelemetry { .. } | Error::Input { .. })) => (None, Some(e.to_string())),
        Err(e) => return Err(e),
    };
    Ok(InspectReport {
        input: path.to_path_buf(),
        channels,
        map: map_name.to_string(),
        telemetry,
        telemetry_error,
    })
}
