//! CSV exports of AiM Race Studio and MoTeC i2, read with the `csv` crate as a stream.
//! Both have the same shape: a block of `"Key","Value"` rows (MoTeC puts a second pair in
//! columns 5–6), then a row of channel names whose first cell is `Time`, a row of units,
//! and one row per sample (blank cells are samples the export did not carry). The header
//! block gives the metadata, the start date and time, and the logger's `Beacon Markers`
//! (the time each segment ends; MoTeC writes them space-separated in one cell) and
//! `Segment Times` (`M:SS.mmm`). The dialect is detected from the first row; anything
//! else is refused (`logger::unrecognised`) with the formats lapmcap knows.

use std::collections::{BTreeMap, VecDeque};
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use super::header::{parse_clock, parse_time, record, snake, start_ns};
use super::{Channel, LogFormat, LogHeader, Samples};
use crate::error::{Error, Result};
use crate::ingest::units::{self, Quantity};

/// The first line's cells (quotes removed), a BOM dropped.
fn first_cells(head: &[u8]) -> Vec<String> {
    let text = String::from_utf8_lossy(head);
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    let line = text.lines().next().unwrap_or("");
    let delim = if line.matches(';').count() > line.matches(',').count() {
        b';'
    } else {
        b','
    };
    let mut r = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .delimiter(delim)
        .from_reader(line.as_bytes());
    let mut rec = csv::StringRecord::new();
    match r.read_record(&mut rec) {
        Ok(true) => rec.iter().map(|c| c.trim().to_string()).collect(),
        _ => Vec::new(),
    }
}

/// The CSV dialect of a file's first bytes.
pub(crate) fn sniff(head: &[u8]) -> Option<LogFormat> {
    let cells = first_cells(head);
    if cells.len() >= 2 && cells[0].eq_ignore_ascii_case("format") {
        let f = cells[1].to_ascii_lowercase();
        if f == "motec csv file" {
            return Some(LogFormat::MotecCsv);
        }
        if f == "aim csv file" {
            return Some(LogFormat::AimCsv);
        }
    }
    let text = String::from_utf8_lossy(head);
    let line = text
        .trim_start_matches('\u{feff}')
        .lines()
        .next()
        .unwrap_or("");
    super::racecapture::parse_header(line)
        .is_some()
        .then_some(LogFormat::RaceCapture)
}

/// Parses a numeric cell: empty is `None`; `decimal_comma` accepts `1,5`.
fn number(cell: &str, decimal_comma: bool) -> std::result::Result<Option<f64>, ()> {
    let c = cell.trim();
    if c.is_empty() {
        return Ok(None);
    }
    let parsed = if decimal_comma {
        c.replace(',', ".").parse::<f64>()
    } else {
        c.parse::<f64>()
    };
    match parsed {
        Ok(v) if v.is_finite() => Ok(Some(v)),
        Ok(_) => Ok(None),
        Err(_) => Err(()),
    }
}

struct CsvSamples {
    reader: csv::Reader<BufReader<File>>,
    rec: csv::StringRecord,
    names: Vec<String>,
    path: PathBuf,
    time_scale: f64,
    decimal_comma: bool,
    last_t: f64,
    ahead: VecDeque<(f64, Vec<Option<f64>>)>,
}

/// The next non-blank record of a logger CSV export and the line it starts on (`None` at
/// the end): an unreadable record or one whose cell count is not `width` (a ragged row)
/// is an error naming the row.
pub(super) fn next_record<R: std::io::Read>(
    reader: &mut csv::Reader<R>,
    rec: &mut csv::StringRecord,
    path: &Path,
    width: usize,
) -> Result<Option<u64>> {
    loop {
        let more = reader.read_record(rec).map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            Error::input(path, format!("row {line}"), format!("unreadable CSV: {e}"))
        })?;
        if !more {
            return Ok(None);
        }
        let line = rec.position().map_or(0, |p| p.line());
        if rec.iter().all(|c| c.trim().is_empty()) {
            continue;
        }
        if rec.len() != width {
            return Err(Error::input(
                path,
                format!("row {line}"),
                format!(
                    "{} cells where the header names {width} columns (a ragged row)",
                    rec.len()
                ),
            ));
        }
        return Ok(Some(line));
    }
}

/// The cells of a sparse logger row as numbers (a blank cell is `None`): a cell that is
/// not a finite number is an error naming the row, the column and its channel. The row's
/// time cell must hold a value: (its value, the values).
pub(super) fn sparse_cells(
    rec: &csv::StringRecord,
    path: &Path,
    line: u64,
    names: &[String],
    time_col: usize,
) -> Result<(f64, Vec<Option<f64>>)> {
    let vals = sparse_values(rec, path, line, names)?;
    let Some(t) = vals[time_col] else {
        return Err(Error::input(
            path,
            format!(
                "row {line}, column {} ('{}')",
                time_col + 1,
                names[time_col]
            ),
            "the time cell is empty",
        ));
    };
    Ok((t, vals))
}

/// The cells of one sparse row: `None` where blank; a cell that is not a finite number
/// is an error naming the row, the column and its channel.
pub(super) fn sparse_values(
    rec: &csv::StringRecord,
    path: &Path,
    line: u64,
    names: &[String],
) -> Result<Vec<Option<f64>>> {
    let place = |col: usize| format!("row {line}, column {} ('{}')", col + 1, names[col]);
    let mut vals = Vec::with_capacity(names.len());
    for (col, cell) in rec.iter().enumerate() {
        let c = cell.trim();
        vals.push(if c.is_empty() {
            None
        } else {
            Some(
                c.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        Error::input(path, place(col), format!("'{c}' is not a number"))
                    })?,
            )
        });
    }
    Ok(vals)
}

/// A row's time `t` [s] after the previous row's `last`, or the error naming the time
/// cell (`place`).
pub(super) fn forward_in_time(path: &Path, place: String, t: f64, last: f64) -> Result<f64> {
    if t < last {
        return Err(Error::input(
            path,
            place,
            format!("time runs backwards ({t} s after {last} s)"),
        ));
    }
    Ok(t)
}

impl CsvSamples {
    /// The next data row: (time [s], values of the channels after the time column).
    fn row(&mut self) -> Result<Option<(f64, Vec<Option<f64>>)>> {
        let Some(line) = next_record(
            &mut self.reader,
            &mut self.rec,
            &self.path,
            self.names.len(),
        )?
        else {
            return Ok(None);
        };
        let bad = |col: usize, cell: &str| {
            Error::input(
                &self.path,
                format!("row {line}, column {} ('{}')", col + 1, self.names[col]),
                format!("'{}' is not a number", cell.trim()),
            )
        };
        let t = match number(&self.rec[0], self.decimal_comma) {
            Ok(Some(t)) => t * self.time_scale,
            Ok(None) => return Err(bad(0, &self.rec[0])),
            Err(()) => return Err(bad(0, &self.rec[0])),
        };
        if t < self.last_t || t < 0.0 {
            return Err(Error::input(
                &self.path,
                format!("row {line}, column 1 ('{}')", self.names[0]),
                format!("time {t} s runs backwards (previous row {} s)", self.last_t),
            ));
        }
        self.last_t = t;
        let mut vals = Vec::with_capacity(self.names.len() - 1);
        for col in 1..self.names.len() {
            let cell = &self.rec[col];
            vals.push(number(cell, self.decimal_comma).map_err(|_| bad(col, cell))?);
        }
        Ok(Some((t, vals)))
    }
}

impl Samples for CsvSamples {
    fn next_sample(&mut self, out: &mut Vec<Option<f64>>) -> Result<Option<(usize, f64)>> {
        let next = match self.ahead.pop_front() {
            Some(r) => Some(r),
            None => self.row()?,
        };
        Ok(next.map(|(t, vals)| {
            out.clear();
            out.extend(vals);
            (0, t)
        }))
    }
}

/// Opens an AiM or MoTeC CSV export: reads the header block and the names and units
/// rows, then streams the samples.
pub(crate) fn open(path: &Path, format: LogFormat) -> Result<(LogHeader, Box<dyn Samples>)> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut head = Vec::new();
    {
        use std::io::Read;
        let mut f = File::open(path).map_err(|e| Error::io(path, e))?;
        (&mut f)
            .take(4096)
            .read_to_end(&mut head)
            .map_err(|e| Error::io(path, e))?;
    }
    let first = String::from_utf8_lossy(&head);
    let first_line = first.lines().next().unwrap_or("");
    let semicolons = first_line.matches(';').count() > first_line.matches(',').count();
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .delimiter(if semicolons { b';' } else { b',' })
        .from_reader(BufReader::with_capacity(1 << 16, file));
    let mut rec = csv::StringRecord::new();
    let mut meta: BTreeMap<String, String> = BTreeMap::new();
    let mut markers_cells: Vec<String> = Vec::new();
    let mut segment_cells: Vec<String> = Vec::new();
    let read = |reader: &mut csv::Reader<BufReader<File>>, rec: &mut csv::StringRecord| {
        reader.read_record(rec).map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            Error::input(path, format!("row {line}"), format!("unreadable CSV: {e}"))
        })
    };
    let names: Vec<String> = loop {
        if !read(&mut reader, &mut rec)? {
            return Err(Error::input(
                path,
                "channel names",
                "no row of channel names (a row whose first cell is \"Time\") before the end of the file",
            ));
        }
        let cells: Vec<String> = rec
            .iter()
            .map(|c| c.trim().trim_start_matches('\u{feff}').to_string())
            .collect();
        let key = cells.first().cloned().unwrap_or_default();
        let is_names = key.eq_ignore_ascii_case("time")
            && cells.len() >= 2
            && parse_time(&cells[1]).is_none()
            && !cells[1].is_empty();
        if is_names {
            break cells;
        }
        if key.eq_ignore_ascii_case("beacon markers") {
            markers_cells = cells[1..].to_vec();
            continue;
        }
        if key.eq_ignore_ascii_case("segment times") {
            segment_cells = cells[1..].to_vec();
            continue;
        }
        let value = |from: usize| {
            cells
                .iter()
                .skip(from)
                .take(2)
                .filter(|c| !c.is_empty())
                .cloned()
                .collect::<Vec<_>>()
                .join(" ")
        };
        if !key.is_empty() && key != "Format" {
            meta.insert(snake(&key), value(1));
        }
        if cells.len() >= 6 && !cells[4].is_empty() {
            meta.insert(snake(&cells[4]), value(5));
        }
    };
    let names_line = rec.position().map_or(0, |p| p.line());
    if !read(&mut reader, &mut rec)? {
        return Err(Error::input(
            path,
            format!("row {}", names_line + 1),
            "missing units row: the file ends after the channel names",
        ));
    }
    let units_line = rec.position().map_or(0, |p| p.line());
    let unit_cells: Vec<String> = rec.iter().map(|c| c.trim().to_string()).collect();
    let numeric = unit_cells
        .iter()
        .filter(|c| number(c, semicolons).ok().flatten().is_some())
        .count();
    if numeric * 2 > unit_cells.len() {
        return Err(Error::input(
            path,
            format!("row {units_line}"),
            "missing units row: expected the units of the channels (e.g. \"s\",\"km/h\") after the row of channel names, found numbers",
        ));
    }
    if unit_cells.len() != names.len() {
        return Err(Error::input(
            path,
            format!("row {units_line}"),
            format!(
                "the units row has {} cells, the names row (row {names_line}) {}",
                unit_cells.len(),
                names.len()
            ),
        ));
    }
    let time_scale = units::lookup_as(&unit_cells[0], Quantity::Time).map_or(1.0, |u| u.scale);

    let mut samples = CsvSamples {
        reader,
        rec: csv::StringRecord::new(),
        names: names.clone(),
        path: path.to_path_buf(),
        time_scale,
        decimal_comma: semicolons,
        last_t: f64::NEG_INFINITY,
        ahead: VecDeque::new(),
    };
    let mut notes = Vec::new();
    let declared = meta
        .get("sample_rate")
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok());
    let rate = match declared.filter(|r| *r > 0.0 && r.is_finite()) {
        Some(r) => r,
        None => {
            for _ in 0..2 {
                if let Some(r) = samples.row()? {
                    samples.ahead.push_back(r);
                }
            }
            let dt = match (samples.ahead.front(), samples.ahead.get(1)) {
                (Some(a), Some(b)) if b.0 > a.0 => b.0 - a.0,
                _ => 1.0,
            };
            notes.push(format!(
                "no Sample Rate in the header: {} Hz from the first two rows",
                1.0 / dt
            ));
            1.0 / dt
        }
    };
    let channels: Vec<Channel> = names[1..]
        .iter()
        .zip(&unit_cells[1..])
        .map(|(n, u)| Channel {
            name: n.clone(),
            unit: u.clone(),
            rate_hz: rate,
            note: format!("{} column", format.name()),
        })
        .collect();
    let beacon_markers: Vec<f64> = markers_cells
        .iter()
        .flat_map(|c| c.split_whitespace().map(str::to_string).collect::<Vec<_>>())
        .filter_map(|c| parse_clock(&c))
        .collect();
    let segment_times: Vec<f64> = segment_cells
        .iter()
        .flat_map(|c| c.split_whitespace().map(str::to_string).collect::<Vec<_>>())
        .filter_map(|c| parse_clock(&c))
        .collect();
    let get = |k: &str| meta.get(k).cloned().unwrap_or_default();
    let date = if meta.contains_key("log_date") {
        get("log_date")
    } else {
        get("date")
    };
    let time = if meta.contains_key("log_time") {
        get("log_time")
    } else {
        get("time")
    };
    let start = start_ns(&date, &time);
    if start.is_none() {
        notes.push(format!(
            "header date '{date}' time '{time}' not understood: log times start at 0"
        ));
    }
    let mut head = record(&[
        ("format", format.tag().into()),
        (
            "time_zone",
            "not recorded by the logger; log times take the header clock as UTC".into(),
        ),
    ]);
    head.extend(
        meta.iter()
            .map(|(k, v)| (k.clone(), v.clone()))
            .filter(|(_, v)| !v.is_empty()),
    );
    if let Some(r) = meta.get("racer").filter(|_| !meta.contains_key("driver")) {
        head.insert("driver".into(), r.clone());
    }
    let mut metadata = vec![(super::HEADER_RECORD.to_string(), head)];
    if !beacon_markers.is_empty() || !segment_times.is_empty() {
        let join = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x}"))
                .collect::<Vec<_>>()
                .join(",")
        };
        let mut m = BTreeMap::new();
        m.insert("beacon_markers_s".into(), join(&beacon_markers));
        m.insert("segment_times_s".into(), join(&segment_times));
        m.insert("beacon_markers_raw".into(), markers_cells.join(" "));
        m.insert("segment_times_raw".into(), segment_cells.join(" "));
        metadata.push(("logger.beacons".to_string(), m));
    }
    let n = channels.len();
    let header = LogHeader {
        format,
        channels,
        groups: vec![(0..n).collect()],
        group_rates: vec![rate],
        start_ns: start.unwrap_or(0),
        metadata,
        beacon_markers,
        segment_times,
        lap_channel: None,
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
    fn sniffs_the_dialects() {
        assert_eq!(
            sniff(b"\"Format\",\"AiM CSV File\"\n"),
            Some(LogFormat::AimCsv)
        );
        assert_eq!(
            sniff(b"\xef\xbb\xbf\"Format\",\"MoTeC CSV File\",\"\",\"\",\"Workbook\"\n"),
            Some(LogFormat::MotecCsv)
        );
        assert_eq!(
            sniff(
                b"\"Interval\"|\"ms\"|0|0|1,\"Utc\"|\"ms\"|0|0|1,\"Speed\"|\"mph\"|0.0|150.0|10\n"
            ),
            Some(LogFormat::RaceCapture)
        );
        assert_eq!(sniff(b"time,speed\n0,1\n"), None);
    }

    #[test]
    fn parses_cells() {
        assert_eq!(number(" 1.5 ", false), Ok(Some(1.5)));
        assert_eq!(number("", false), Ok(None));
        assert_eq!(number("1,5", true), Ok(Some(1.5)));
        assert_eq!(number("abc", false), Err(()));
        assert_eq!(snake("Log Date"), "log_date");
    }
}
