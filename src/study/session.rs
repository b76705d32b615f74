//! A session: one input file read through the channel map into time-domain telemetry,
//! its cumulative distance, and its laps found and classified. The lap to study is cut
//! from it and rebuilt on the distance grid.

use std::path::{Path, PathBuf};

use crate::error::Result;
use crate::ingest::{self, ChannelMap, Telemetry};
use crate::lap::quality;
use crate::lap::segment::{self, LapInfo, LapSamples};
use crate::lap::timing::{self, LapTiming};
use crate::lap::{LapTable, TableOptions};
use crate::vehicle::Vehicle;

/// A file read and split into laps.
#[derive(Debug, Clone)]
pub struct Session {
    pub path: PathBuf,
    pub telemetry: Telemetry,
    /// Cumulative distance per sample [m].
    pub s: Vec<f64>,
    /// The line crossings and where they came from.
    pub timing: LapTiming,
    pub laps: Vec<LapInfo>,
    /// What the user should know about the segmentation (a spurious crossing ignored, a
    /// track length the laps disagree with).
    pub notes: Vec<String>,
}

impl Session {
    /// Reads the telemetry of an MCAP file's bytes (`path` names them in errors) through
    /// `map` and splits it into laps. `progress(done, total)` reports the read.
    pub fn from_bytes(
        path: &Path,
        data: &[u8],
        map: &ChannelMap,
        progress: &dyn Fn(u64, u64),
    ) -> Result<Session> {
        let mut telemetry = ingest::read_telemetry_bytes(path, data, map, progress)?;
        let spikes = quality::repair_spikes(&mut telemetry);
        let s = segment::cumulative_distance(&telemetry);
        let timing = timing::crossings(&telemetry, map.start_line.as_ref());
        let (mut laps, notes) = segment::segment(&telemetry, &s, &timing, map.track_length_m);
        for lap in &mut laps {
            quality::check_lap(&telemetry, &s, &spikes, lap);
        }
        Ok(Session {
            path: path.to_path_buf(),
            telemetry,
            s,
            timing,
            laps,
            notes,
        })
    }

    /// Reads `path` (memory-mapped) through `map` and splits it into laps.
    pub fn read(path: &Path, map: &ChannelMap) -> Result<Session> {
        let data = ingest::reader::map_file(path)?;
        Session::from_bytes(path, &data, map, &|_, _| {})
    }

    /// The samples of the requested lap, or of the fastest complete one.
    pub fn lap(&self, requested: Option<i64>) -> Result<(LapInfo, LapSamples)> {
        let info = segment::select(&self.laps, requested, &self.path)?.clone();
        let samples = LapSamples::extract(&self.telemetry, &self.s, &info);
        Ok((info, samples))
    }

    /// Notes on the faster complete laps that the default choice passed over because
    /// they were refused (see [`crate::lap::quality`]), when `chosen` was not requested.
    pub fn skipped_notes(&self, chosen: &LapInfo) -> Vec<String> {
        self.laps
            .iter()
            .filter(|l| l.complete && !l.refusals.is_empty() && l.time_s < chosen.time_s)
            .filter(|l| l.number != chosen.number)
            .map(|l| {
                format!(
                    "lap {} ({:.2} s) was not chosen as the fastest lap: {}",
                    l.number,
                    l.time_s,
                    l.refusals.join("; ")
                )
            })
            .collect()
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
