//! A session: one input file read through the channel map into time-domain telemetry,
//! its cumulative distance, and its laps found and classified. The lap to study is cut
//! from it and rebuilt on the distance grid.

use std::path::{Path, PathBuf};

use crate::error::Result;
use crate::ingest::{self, ChannelMap, Telemetry};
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
        let telemetry = ingest::read_telemetry_bytes(path, data, map, progress)?;
        let s = segment::cumulative_distance(&telemetry);
        let timing = timing::crossings(&telemetry, map.start_line.as_ref());
        let laps = segment::segment(&telemetry, &s, &timing);
        Ok(Session {
            path: path.to_path_buf(),
            telemetry,
            s,
            timing,
            laps,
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
