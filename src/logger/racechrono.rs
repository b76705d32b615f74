//! RaceChrono Pro CSV exports (format 3). The file starts with a metadata block
//! (`This file is created using RaceChrono…`, `Format,3`, `Session title,…`, `Track
//! name,…`, `Created,31/12/2025,02:54`), then three header rows: the channel names, their
//! units and their sources (`100: gps`, `calc`, `200: obd`, blank for the time and lap
//! columns). Names repeat across sources (`speed` from GPS, calculated and OBD): a
//! repeated name gets its source in brackets (`speed (gps)`), and every channel keeps its
//! source in its note. Rows fall on the union of the channels' sample times, irregular
//! and sometimes repeated (a repeated time is merged into one row); a blank cell is no
//! sample. `timestamp` (Unix time, s) is the time axis and dates the log. Each channel's
//! rate is estimated from its own sample times over the first rows, and channels are
//! grouped by rate. `lap_number` is the logger's own lap numbering: a crossing where it
//! changes (see `timing.rs`).

use std::collections::{BTreeMap, VecDeque};
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use super::header::{group_by_rate, rate_text, record, snake, SparseGroups};
use super::{Channel, LogFormat, LogHeader, Samples};
use crate::error::{Error, Result};

/// How a RaceChrono export starts (first line), for detection.
pub(crate) const FIRST_LINE: &str = "This file is created using RaceChrono";

/// Whether the first bytes are a RaceChrono export: the first line, or a `Format,3` row
/// among the first lines.
pub(crate) fn sniff(head: &[u8]) -> bool {
    let text = String::from_utf8_lossy(head);
    let text = text.trim_start_matches('\u{feff}');
    let mut lines = text.lines();
    if lines
        .next()
        .is_some_and(|l| l.trim_start().starts_with(FIRST_LINE))
    {
        return true;
    }
    text.lines().take(12).any(|l| {
        let cells: Vec<&str> = l.split(',').map(|c| c.trim().trim_matches('"')).collect();
        cells.len() == 2 && cells[0].eq_ignore_ascii_case("format") && cells[1] == "3"
    })
}

/// Rows read ahead to estimate each channel's rate.
const RATE_ROWS: usize = 2000;

/// A rate as a logger would declare it: the nearest usual rate within 10 %, else the
/// estimate to 0.1 Hz.
pub(crate) fn nice_rate(r: f64) -> f64 {
    const USUAL: [f64; 16] = [
        0.5, 1.0, 2.0, 4.0, 5.0, 10.0, 12.5, 20.0, 25.0, 50.0, 100.0, 200.0, 250.0, 500.0, 1000.0,
        2000.0,
    ];
    let best = USUAL
        .iter()
        .copied()
        .min_by(|a, b| (a / r).ln().abs().total_cmp(&(b / r).ln().abs()));
    match best {
        Some(u) if (u / r - 1.0).abs() <= 0.1 => u,
        _ => ((r * 10.0).round() / 10.0).max(0.1),
    }
}

struct RcSamples {
    reader: csv::Reader<BufReader<File>>,
    rec: csv::StringRecord,
    path: PathBuf,
    names: Vec<String>,
    time_col: usize,
    /// Rows into rate-group samples.
    split: SparseGroups,
    t0: Option<f64>,
    last_t: f64,
    /// A row read but not yet given out (to merge the next one when its time repeats).
    pending: Option<(f64, Vec<Option<f64>>)>,
    ahead: VecDeque<(f64, Vec<Option<f64>>)>,
    merged: u64,
    done: bool,
}

impl RcSamples {
    /// The next row as read: (time since the first row [s], value per column).
    fn raw_row(&mut self) -> Result<Option<(f64, Vec<Option<f64>>)>> {
        let Some(line) = super::csvlog::next_record(
            &mut self.reader,
            &mut self.rec,
            &self.path,
            self.names.len(),
        )?
        else {
            return Ok(None);
        };
        let (ts, vals) =
            super::csvlog::sparse_cells(&self.rec, &self.path, line, &self.names, self.time_col)?;
        let t0 = *self.t0.get_or_insert(ts);
        let place = format!(
            "row {line}, column {} ('{}')",
            self.time_col + 1,
            self.names[self.time_col]
        );
        let t = super::csvlog::forward_in_time(&self.path, place, ts - t0, self.last_t)?;
        self.last_t = t;
        Ok(Some((t, vals)))
    }

    /// The next row with rows of a repeated time merged (the first value of a cell
    /// kept, blanks filled from the repeat).
    fn row(&mut self) -> Result<Option<(f64, Vec<Option<f64>>)>> {
        match self.ahead.pop_front() {
            Some(r) => Ok(Some(r)),
            None => self.merged_row(),
        }
    }

    /// [`Self::row`] past the rows read ahead.
    fn merged_row(&mut self) -> Result<Option<(f64, Vec<Option<f64>>)>> {
        loop {
            if self.done {
                return Ok(self.pending.take());
            }
            let Some((t, vals)) = self.raw_row()? else {
                self.done = true;
                continue;
            };
            match self.pending.take() {
                None => self.pending = Some((t, vals)),
                Some((pt, mut pv)) if pt == t => {
                    for (p, v) in pv.iter_mut().zip(vals) {
                        if p.is_none() {
                            *p = v;
                        }
                    }
                    self.merged += 1;
                    self.pending = Some((pt, pv));
                }
                Some(prev) => {
                    self.pending = Some((t, vals));
                    return Ok(Some(prev));
                }
            }
        }
    }
}

impl Samples for RcSamples {
    fn next_sample(&mut self, out: &mut Vec<Option<f64>>) -> Result<Option<(usize, f64)>> {
        loop {
            if let Some(s) = self.split.pop(out) {
                return Ok(Some(s));
            }
            let Some((t, vals)) = self.row()? else {
                return Ok(None);
            };
            self.split.push_row(t, &vals);
        }
    }
}

/// A source cell as a short label: `100: gps` → `gps`.
fn source_label(s: &str) -> String {
    let s = s.trim();
    match s.split_once(':') {
        Some((id, rest)) if id.trim().chars().all(|c| c.is_ascii_digit()) => {
            rest.trim().to_string()
        }
        _ => s.to_string(),
    }
}

/// Opens a RaceChrono CSV export (format 3).
pub(crate) fn open(path: &Path) -> Result<(LogHeader, Box<dyn Samples>)> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(BufReader::with_capacity(1 << 16, file));
    let mut rec = csv::StringRecord::new();
    let read = |reader: &mut csv::Reader<BufReader<File>>, rec: &mut csv::StringRecord| {
        reader.read_record(rec).map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            Error::input(path, format!("row {line}"), format!("unreadable CSV: {e}"))
        })
    };
    let line_of = |rec: &csv::StringRecord| rec.position().map_or(0, |p| p.line());
    let mut meta: BTreeMap<String, String> = BTreeMap::new();
    // The metadata block: key/value rows up to the row of channel names (the first row
    // with more than three cells, or one naming `timestamp`).
    let names: Vec<String> = loop {
        if !read(&mut reader, &mut rec)? {
            return Err(Error::input(
                path,
                "channel names",
                "no row of channel names (timestamp, …, lap_number, …) before the end of the file",
            ));
        }
        let cells: Vec<String> = rec
            .iter()
            .map(|c| c.trim().trim_start_matches('\u{feff}').to_string())
            .collect();
        if cells.len() > 3 || cells.iter().any(|c| c == "timestamp") {
            break cells;
        }
        let key = cells.first().cloned().unwrap_or_default();
        if key.starts_with(FIRST_LINE) {
            meta.insert("created_by".into(), key.clone());
            continue;
        }
        if key.eq_ignore_ascii_case("format") {
            let f = cells.get(1).cloned().unwrap_or_default();
            if f != "3" {
                return Err(Error::input(
                    path,
                    format!("row {}, column 2", line_of(&rec)),
                    format!("RaceChrono CSV format '{f}': lapmcap reads format 3"),
                ));
            }
            meta.insert("racechrono_format".into(), f);
            continue;
        }
        if !key.is_empty() {
            let v: Vec<&str> = cells
                .iter()
                .skip(1)
                .map(String::as_str)
                .filter(|c| !c.is_empty())
                .collect();
            meta.insert(snake(&key), v.join(" "));
        }
    };
    let names_line = line_of(&rec);
    let mut header_row = |what: &str| -> Result<Vec<String>> {
        if !read(&mut reader, &mut rec)? {
            return Err(Error::input(
                path,
                format!("row {}", names_line + 1),
                format!("missing {what} row: the file ends after the channel names"),
            ));
        }
        let cells: Vec<String> = rec.iter().map(|c| c.trim().to_string()).collect();
        let line = line_of(&rec);
        if cells.len() != names.len() {
            return Err(Error::input(
                path,
                format!("row {line}"),
                format!(
                    "the {what} row has {} cells, the names row (row {names_line}) {}",
                    cells.len(),
                    names.len()
                ),
            ));
        }
        let numeric = cells.iter().filter(|c| c.parse::<f64>().is_ok()).count();
        if numeric * 2 > cells.len() {
            return Err(Error::input(
                path,
                format!("row {line}"),
                format!("missing {what} row: expected the channels' {what} after the row of channel names, found numbers"),
            ));
        }
        Ok(cells)
    };
    let units = header_row("units")?;
    let sources = header_row("sources")?;
    let time_col = names
        .iter()
        .position(|n| n == "timestamp")
        .or_else(|| names.iter().position(|n| n == "elapsed_time"))
        .ok_or_else(|| {
            Error::input(
                path,
                format!("row {names_line}"),
                "no timestamp or elapsed_time column to give the time of each row",
            )
        })?;
    // Channel names: a repeated name gets its source.
    let cols: Vec<usize> = (0..names.len()).filter(|&c| c != time_col).collect();
    let mut chan_names: Vec<String> = Vec::with_capacity(cols.len());
    for &c in &cols {
        let repeated = names.iter().filter(|n| **n == names[c]).count() > 1;
        let mut name = if repeated {
            let src = source_label(&sources[c]);
            if src.is_empty() {
                names[c].clone()
            } else {
                format!("{} ({src})", names[c])
            }
        } else {
            names[c].clone()
        };
        let base = name.clone();
        let mut k = 2;
        while chan_names.contains(&name) {
            name = format!("{base} {k}");
            k += 1;
        }
        chan_names.push(name);
    }
    let mut samples = RcSamples {
        reader,
        rec: csv::StringRecord::new(),
        path: path.to_path_buf(),
        names: names.clone(),
        time_col,
        // The groups are known once the rates are, after the rows read ahead.
        split: SparseGroups::new(Vec::new(), cols.clone()),
        t0: None,
        last_t: f64::NEG_INFINITY,
        pending: None,
        ahead: VecDeque::new(),
        merged: 0,
        done: false,
    };
    // Each channel's rate from its own sample times over the first rows.
    while samples.ahead.len() < RATE_ROWS {
        match samples.merged_row()? {
            Some(r) => samples.ahead.push_back(r),
            None => break,
        }
    }
    let mut notes = Vec::new();
    if samples.merged > 0 {
        notes.push(format!(
            "{} rows among the first {} repeat the time of the row before them: merged into it",
            samples.merged,
            samples.ahead.len()
        ));
    }
    let mut filled = true;
    let rates: Vec<f64> = cols
        .iter()
        .zip(&chan_names)
        .map(|(&c, name)| {
            let times: Vec<f64> = samples
                .ahead
                .iter()
                .filter(|r| r.1[c].is_some())
                .map(|r| r.0)
                .collect();
            filled &= times.len() == samples.ahead.len();
            match (times.first(), times.last()) {
                (Some(a), Some(b)) if times.len() >= 2 && b > a => {
                    nice_rate((times.len() - 1) as f64 / (b - a))
                }
                _ => {
                    notes.push(format!(
                        "channel '{name}' has fewer than two samples in the first {} rows: taken as 1 Hz",
                        samples.ahead.len()
                    ));
                    1.0
                }
            }
        })
        .collect();
    let (groups, group_rates) = group_by_rate(&rates);
    samples.split = SparseGroups::new(groups.clone(), cols.clone());
    if filled && !samples.ahead.is_empty() {
        notes.push(format!(
            "every row has a value in every column (RaceChrono filled the rows, the union of the channels' sample times, by interpolation): each channel's own sampling is not recoverable, so all share the rows' rate of {} Hz",
            rate_text(rates.first().copied().unwrap_or(1.0))
        ));
    }
    // The GPS's own update rate, as RaceChrono states it in the `device_update_rate`
    // column of the source of the positions: the rows between its fixes are interpolated.
    let position_source = names
        .iter()
        .position(|n| n == "latitude")
        .map_or_else(|| "gps".to_string(), |c| source_label(&sources[c]));
    let gps_rate = names
        .iter()
        .enumerate()
        .find(|(c, n)| *n == "device_update_rate" && source_label(&sources[*c]) == position_source)
        .and_then(|(c, _)| {
            crate::numeric::stats::median(samples.ahead.iter().filter_map(|r| r.1[c]))
        })
        .filter(|r| r.is_finite() && *r > 0.0);
    if let Some(r) = gps_rate {
        let rows = rates.iter().copied().fold(0.0, f64::max);
        if r < 0.5 * rows {
            notes.push(format!(
                "the GPS updates at {} Hz (its device_update_rate): the positions, speed and bearing of the rows between its fixes are RaceChrono's",
                rate_text(r)
            ));
        }
    }
    let channels: Vec<Channel> = cols
        .iter()
        .zip(&chan_names)
        .zip(&rates)
        .map(|((&c, name), &r)| Channel {
            name: name.clone(),
            unit: units[c].clone(),
            rate_hz: r,
            note: if sources[c].is_empty() {
                format!("RaceChrono column '{}', no source", names[c])
            } else {
                format!("RaceChrono column '{}', source '{}'", names[c], sources[c])
            },
        })
        .collect();
    let start_ns = if names[time_col] == "timestamp" {
        samples
            .t0
            .filter(|t| *t > 0.0)
            .map_or(0, |t| (t * 1e9).round() as u64)
    } else {
        notes.push("no timestamp column: times from elapsed_time, log times start at 0".into());
        0
    };
    let mut head = record(&[
        ("format", LogFormat::RaceChrono.tag().into()),
        ("time_axis", names[time_col].clone()),
        ("columns", names.len().to_string()),
        (
            "time_zone",
            "UTC (timestamp is Unix time); the Created row is the phone's local time".into(),
        ),
    ]);
    head.extend(meta.into_iter().filter(|(_, v)| !v.is_empty()));
    if let Some(r) = gps_rate {
        head.insert(super::GPS_UPDATE_KEY.into(), r.to_string());
    }
    if let Some(t) = head.get("track_name").cloned() {
        head.entry("venue".into()).or_insert(t);
    }
    let lap_channel = chan_names.iter().find(|n| *n == "lap_number").cloned();
    let header = LogHeader {
        format: LogFormat::RaceChrono,
        channels,
        groups,
        group_rates,
        start_ns,
        metadata: vec![(super::HEADER_RECORD.to_string(), head)],
        beacon_markers: Vec::new(),
        segment_times: Vec::new(),
        lap_channel,
        lap_times: Vec::new(),
        start_line: None,
        notes,
    };
    Ok((header, Box::new(samples)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sniffs_and_labels() {
        assert!(sniff(
            b"This file is created using RaceChrono Pro v9.1.3 ( http://racechrono.com/ ).\nFormat,3\n"
        ));
        assert!(sniff(b"Format,3\nSession title,\"x\"\n"));
        assert!(!sniff(b"time,speed\n0,1\n"));
        assert_eq!(source_label("100: gps"), "gps");
        assert_eq!(source_label("calc"), "calc");
        assert_eq!(nice_rate(24.7), 25.0);
        assert_eq!(nice_rate(77.3), 77.3);
    }
}
