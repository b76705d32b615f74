//! RaceCapture (Autosport Labs) CSV logs. The header row declares every column as
//! `"Name"|"units"|min|max|rate`; rows come at the fastest rate and a channel's cell is
//! blank where it has no new sample (sparse rows). `Interval` (ms since the log start)
//! is the time axis; `Utc` (ms since the Unix epoch) gives the start time. Channels are
//! grouped by their declared rate, and a group's sample is emitted on the rows where
//! one of its channels has a value.

use std::collections::{BTreeMap, VecDeque};
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use super::header::{group_by_rate, record};
use super::{Channel, LogFormat, LogHeader, Samples};
use crate::error::{Error, Result};

/// One declared column.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Column {
    pub name: String,
    pub unit: String,
    pub min: f64,
    pub max: f64,
    pub rate_hz: f64,
}

/// The columns of a RaceCapture header line, or `None` when it is not one.
pub(crate) fn parse_header(line: &str) -> Option<Vec<Column>> {
    let mut r = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(line.as_bytes());
    let mut rec = csv::StringRecord::new();
    if !r.read_record(&mut rec).ok()? || rec.is_empty() {
        return None;
    }
    rec.iter().map(parse_cell).collect()
}

fn parse_cell(cell: &str) -> Option<Column> {
    let parts: Vec<&str> = cell
        .split('|')
        .map(|p| p.trim().trim_matches('"').trim())
        .collect();
    if parts.len() != 5 || parts[0].is_empty() {
        return None;
    }
    let num = |s: &str| s.parse::<f64>().ok().filter(|v| v.is_finite());
    Some(Column {
        name: parts[0].to_string(),
        unit: parts[1].to_string(),
        min: num(parts[2])?,
        max: num(parts[3])?,
        rate_hz: num(parts[4])?,
    })
}

struct RcSamples {
    reader: csv::Reader<BufReader<File>>,
    rec: csv::StringRecord,
    path: PathBuf,
    names: Vec<String>,
    time_col: usize,
    /// Column of each channel (all columns but the time axis).
    cols: Vec<usize>,
    groups: Vec<Vec<usize>>,
    t0_ms: Option<f64>,
    last_t: f64,
    queue: VecDeque<(usize, f64, Vec<Option<f64>>)>,
    ahead: VecDeque<(f64, Vec<Option<f64>>)>,
}

impl RcSamples {
    /// The next row: (time since the first row [s], value per column).
    fn row(&mut self) -> Result<Option<(f64, Vec<Option<f64>>)>> {
        let Some(line) = super::csvlog::next_record(
            &mut self.reader,
            &mut self.rec,
            &self.path,
            self.names.len(),
        )?
        else {
            return Ok(None);
        };
        let mut vals = Vec::with_capacity(self.names.len());
        for (col, cell) in self.rec.iter().enumerate() {
            let c = cell.trim();
            vals.push(if c.is_empty() {
                None
            } else {
                Some(
                    c.parse::<f64>()
                        .ok()
                        .filter(|v| v.is_finite())
                        .ok_or_else(|| {
                            Error::input(
                                &self.path,
                                format!("row {line}, column {} ('{}')", col + 1, self.names[col]),
                                format!("'{c}' is not a number"),
                            )
                        })?,
                )
            });
        }
        let Some(tms) = vals[self.time_col] else {
            return Err(Error::input(
                &self.path,
                format!(
                    "row {line}, column {} ('{}')",
                    self.time_col + 1,
                    self.names[self.time_col]
                ),
                "the time cell is empty",
            ));
        };
        let t0 = *self.t0_ms.get_or_insert(tms);
        let t = (tms - t0) * 1e-3;
        if t < self.last_t {
            return Err(Error::input(
                &self.path,
                format!(
                    "row {line}, column {} ('{}')",
                    self.time_col + 1,
                    self.names[self.time_col]
                ),
                format!("time runs backwards ({t} s after {} s)", self.last_t),
            ));
        }
        self.last_t = t;
        Ok(Some((t, vals)))
    }
}

impl Samples for RcSamples {
    fn next_sample(&mut self, out: &mut Vec<Option<f64>>) -> Result<Option<(usize, f64)>> {
        loop {
            if let Some((g, t, v)) = self.queue.pop_front() {
                *out = v;
                return Ok(Some((g, t)));
            }
            let next = match self.ahead.pop_front() {
                Some(r) => Some(r),
                None => self.row()?,
            };
            let Some((t, vals)) = next else {
                return Ok(None);
            };
            for (g, chans) in self.groups.iter().enumerate() {
                let v: Vec<Option<f64>> = chans.iter().map(|&c| vals[self.cols[c]]).collect();
                if v.iter().any(Option::is_some) {
                    self.queue.push_back((g, t, v));
                }
            }
        }
    }
}

/// Rows looked at for the first UTC fix that dates the log.
const DATE_LOOKAHEAD: usize = 4096;

/// Opens a RaceCapture log.
pub(crate) fn open(path: &Path) -> Result<(LogHeader, Box<dyn Samples>)> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(BufReader::with_capacity(1 << 16, file));
    let mut rec = csv::StringRecord::new();
    let ok = reader
        .read_record(&mut rec)
        .map_err(|e| Error::input(path, "row 1", format!("unreadable CSV: {e}")))?;
    let columns: Vec<Column> = if ok {
        rec.iter()
            .enumerate()
            .map(|(i, c)| {
                parse_cell(c).ok_or_else(|| {
                    Error::input(
                        path,
                        format!("row 1, column {}", i + 1),
                        format!("'{c}' is not a \"Name\"|\"units\"|min|max|rate header cell"),
                    )
                })
            })
            .collect::<Result<_>>()?
    } else {
        return Err(Error::input(path, "row 1", "empty file"));
    };
    let names: Vec<String> = columns.iter().map(|c| c.name.clone()).collect();
    let find = |n: &str| names.iter().position(|x| x.eq_ignore_ascii_case(n));
    let time_col = find("Interval").or_else(|| find("Utc")).ok_or_else(|| {
        Error::input(
            path,
            "row 1",
            "no Interval or Utc column to give the time of each row",
        )
    })?;
    let utc_col = find("Utc");
    let cols: Vec<usize> = (0..columns.len()).filter(|&c| c != time_col).collect();
    let mut notes = Vec::new();
    let rates: Vec<f64> = cols
        .iter()
        .map(|&c| {
            let r = columns[c].rate_hz;
            if r > 0.0 {
                r
            } else {
                notes.push(format!(
                    "column '{}' declares rate {r}: taken as 1 Hz",
                    columns[c].name
                ));
                1.0
            }
        })
        .collect();
    let (groups, group_rates) = group_by_rate(&rates);
    let channels: Vec<Channel> = cols
        .iter()
        .zip(&rates)
        .map(|(&c, &r)| Channel {
            name: columns[c].name.clone(),
            unit: columns[c].unit.clone(),
            rate_hz: r,
            note: format!(
                "RaceCapture declared range {} to {}",
                columns[c].min, columns[c].max
            ),
        })
        .collect();
    let mut samples = RcSamples {
        reader,
        rec: csv::StringRecord::new(),
        path: path.to_path_buf(),
        names,
        time_col,
        cols,
        groups: groups.clone(),
        t0_ms: None,
        last_t: f64::NEG_INFINITY,
        queue: VecDeque::new(),
        ahead: VecDeque::new(),
    };
    // The start time: the first row with a UTC fix, back-dated to the first row.
    let mut start_ns = 0u64;
    if let Some(u) = utc_col.filter(|&u| u != time_col) {
        while samples.ahead.len() < DATE_LOOKAHEAD {
            let Some(r) = samples.row()? else { break };
            let fix = r.1[u];
            let t = r.0;
            samples.ahead.push_back(r);
            if let Some(ms) = fix.filter(|ms| *ms > 0.0) {
                start_ns = ((ms - t * 1e3) * 1e6).max(0.0).round() as u64;
                break;
            }
        }
    } else if time_col == utc_col.unwrap_or(usize::MAX) {
        if let Some(r) = samples.row()? {
            start_ns = (samples.t0_ms.unwrap_or(0.0) * 1e6).max(0.0).round() as u64;
            samples.ahead.push_back(r);
        }
    }
    if start_ns == 0 {
        notes.push("no UTC fix near the start of the log: log times start at 0".into());
    }
    let mut head: BTreeMap<String, String> = record(&[
        ("format", LogFormat::RaceCapture.tag().into()),
        ("time_axis", samples.names[time_col].clone()),
        ("columns", columns.len().to_string()),
    ]);
    head.insert("time_zone".into(), "UTC (from the Utc column)".into());
    let header = LogHeader {
        format: LogFormat::RaceCapture,
        channels,
        groups,
        group_rates,
        start_ns,
        metadata: vec![(super::HEADER_RECORD.to_string(), head)],
        beacon_markers: Vec::new(),
        segment_times: Vec::new(),
        lap_channel: None,
        start_line: None,
        notes,
    };
    Ok((header, Box::new(samples)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_a_header() {
        let cols =
            parse_header("\"Interval\"|\"ms\"|0|0|1,\"Speed\"|\"mph\"|0.0|150.0|10").unwrap();
        assert_eq!(cols.len(), 2);
        assert_eq!(cols[1].name, "Speed");
        assert_eq!(cols[1].unit, "mph");
        assert_eq!(cols[1].rate_hz, 10.0);
        assert!(parse_header("Time,Speed").is_none());
    }
}
