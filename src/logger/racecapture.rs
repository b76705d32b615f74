//! RaceCapture (Autosport Labs) CSV logs. The header row declares every column as
//! `"Name"|"units"|min|max|rate`; rows come at the fastest rate and a channel's cell is
//! blank where it has no new sample (sparse rows). `Interval` (ms since the log start)
//! is the time axis; `Utc` (ms since the Unix epoch) gives the start time. Channels are
//! grouped by their declared rate, and a group's sample is emitted on the rows where
//! one of its channels has a value.
//!
//! The `Interval` clock is the logger's own and can run off: on a real RaceCapture/Pro
//! log it ran 0.27 % slow against the GPS time in its `Time` column (hhmmss.sss UTC), so
//! its laps came out 0.4 s short of the logger's own lap times. When the log carries GPS
//! time (`Utc` or `Time`), a pre-pass fits GPS time against `Interval` and a rate off by
//! more than [`CLOCK_TOL`] is repaired (times rescaled) and stated.
//!
//! Early RaceCapture/Pro firmware wrote a `#` before the header and `"Name"|"units"|rate`
//! cells, with no `Interval` or `Utc` column: its only clock is the GPS time of the day
//! in `Time` (hhmmss.sss) on the GPS rows. Each row is then placed in time by a local
//! line of that GPS time against the row number ([`gps_row_times`]), which the log
//! proves (rows at the fastest declared rate, the fixes among them), and this is stated.

use std::collections::{BTreeMap, VecDeque};
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use super::header::{group_by_rate, record, time_of_day, Midnight, SparseGroups};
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

/// One header cell: `"Name"|"units"|min|max|rate`, or an early firmware's
/// `"Name"|"units"|rate` (no declared range: `min`, `max` NaN), the first one after a `#`.
fn parse_cell(cell: &str) -> Option<Column> {
    let parts: Vec<&str> = cell
        .trim()
        .trim_start_matches('#')
        .split('|')
        .map(|p| p.trim().trim_matches('"').trim())
        .collect();
    if parts[0].is_empty() {
        return None;
    }
    let num = |s: &str| s.parse::<f64>().ok().filter(|v| v.is_finite());
    let (min, max, rate) = match parts.len() {
        5 => (num(parts[2])?, num(parts[3])?, parts[4]),
        3 => (f64::NAN, f64::NAN, parts[2]),
        _ => return None,
    };
    Some(Column {
        name: parts[0].to_string(),
        unit: parts[1].to_string(),
        min,
        max,
        rate_hz: num(rate)?,
    })
}

/// A clock rate this far from the GPS time's is repaired (100 ppm: 0.013 s over a
/// 130 s lap; crystal clocks keep well within it).
pub(crate) const CLOCK_TOL: f64 = 1e-4;

/// The logger clock's rate against GPS time: (GPS s per logger s, pairs used, RMS residual
/// [s], span [s]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ClockRate {
    pub rate: f64,
    pub pairs: usize,
    pub rms_s: f64,
    pub span_s: f64,
}

/// Least-squares line y = a + b·x: `(a, b)`; `None` when x does not vary.
fn line_fit(p: &[(f64, f64)]) -> Option<(f64, f64)> {
    let rows: Vec<Vec<f64>> = p.iter().map(|q| vec![1.0, q.0]).collect();
    let y: Vec<f64> = p.iter().map(|q| q.1).collect();
    crate::numeric::stats::least_squares(&rows, &y, None).map(|x| (x[0], x[1]))
}

/// The log's CSV rows, read with (`headers`: the first row is the header) or without
/// the header; buffered, rows of any width.
fn csv_rows(path: &Path, headers: bool) -> Result<csv::Reader<BufReader<File>>> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    Ok(csv::ReaderBuilder::new()
        .has_headers(headers)
        .flexible(true)
        .from_reader(BufReader::with_capacity(1 << 16, file)))
}

/// The rate of the `Interval` clock against GPS time, from a pre-pass over the rows:
/// `gps_col` holds `Utc` (ms since the epoch) or `Time` (hhmmss.sss, a midnight crossing
/// unwrapped). Stale fixes (a GPS time that did not advance) are left out, and pairs more
/// than 0.5 s off the first fit are dropped before the second. `None` without at least
/// 30 pairs over 60 s.
fn clock_rate(path: &Path, time_col: usize, gps_col: usize, utc_ms: bool) -> Option<ClockRate> {
    let mut r = csv_rows(path, true).ok()?;
    let mut rec = csv::StringRecord::new();
    let mut pairs: Vec<(f64, f64)> = Vec::new();
    let mut last_gps = f64::NEG_INFINITY;
    let mut midnight = Midnight::new();
    while r.read_record(&mut rec).ok()? {
        let num = |c: usize| rec.get(c).and_then(|x| x.trim().parse::<f64>().ok());
        let (Some(ms), Some(g)) = (num(time_col), num(gps_col)) else {
            continue;
        };
        let gps = if utc_ms {
            (g > 0.0).then_some(g * 1e-3)
        } else {
            time_of_day(g).map(|s| midnight.continuous(s))
        };
        let Some(gps) = gps else { continue };
        if gps > last_gps {
            pairs.push((ms * 1e-3, gps));
            last_gps = gps;
        }
    }
    let span = pairs.last()?.0 - pairs.first()?.0;
    if pairs.len() < 30 || span < 60.0 {
        return None;
    }
    let (a, b) = line_fit(&pairs)?;
    let kept: Vec<(f64, f64)> = pairs
        .iter()
        .copied()
        .filter(|(x, y)| (y - a - b * x).abs() < 0.5)
        .collect();
    if kept.len() < 30 {
        return None;
    }
    let (a, b) = line_fit(&kept)?;
    let rms = (kept
        .iter()
        .map(|(x, y)| (y - a - b * x).powi(2))
        .sum::<f64>()
        / kept.len() as f64)
        .sqrt();
    Some(ClockRate {
        rate: b,
        pairs: kept.len(),
        rms_s: rms,
        span_s: span,
    })
}

/// Half-width of the GPS time a row's time is fitted over [s]: the fixes' own jitter
/// (a fix written a row late or early, a stale time repeated) averages out over some
/// forty fixes, while a logger that stalls or drifts is followed within seconds.
const ROW_CLOCK_HALF_S: f64 = 2.0;

/// Rows placed in time by the GPS time of the day.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RowClock {
    /// Time of each data row since the first one [s].
    pub times: Vec<f64>,
    /// Fixes whose GPS time advanced.
    pub fixes: usize,
    /// GPS time from the first fix to the last [s].
    pub span_s: f64,
    /// Rows per second between the first fix and the last.
    pub row_hz: f64,
}

/// The time of each row [s since the first row] from `(row, GPS time [s])` of the fixes
/// whose time advanced, `rows` rows in all: each fix's time is taken from the least-squares
/// line of GPS time against row number over the fixes within [`ROW_CLOCK_HALF_S`], and
/// the rows between fixes are interpolated (before the first and after the last,
/// extrapolated along the line at that end). `None` with fewer than two fixes.
pub(crate) fn gps_row_times(fixes: &[(usize, f64)], rows: usize) -> Option<RowClock> {
    let n = fixes.len();
    if n < 2 || fixes[n - 1].0 == fixes[0].0 {
        return None;
    }
    let (mut lo, mut hi) = (0usize, 0usize);
    let mut sums = [0.0f64; 5]; // count, Σr, Σt, Σr², Σrt
    let add = |s: &mut [f64; 5], (r, t): (usize, f64), sign: f64| {
        let r = r as f64;
        s[0] += sign;
        s[1] += sign * r;
        s[2] += sign * t;
        s[3] += sign * r * r;
        s[4] += sign * r * t;
    };
    let mut line: Vec<(f64, f64)> = Vec::with_capacity(n); // (smoothed time, slope [s/row])
    for k in 0..n {
        let tk = fixes[k].1;
        while hi < n && fixes[hi].1 <= tk + ROW_CLOCK_HALF_S {
            add(&mut sums, fixes[hi], 1.0);
            hi += 1;
        }
        while fixes[lo].1 < tk - ROW_CLOCK_HALF_S {
            add(&mut sums, fixes[lo], -1.0);
            lo += 1;
        }
        // Centred on this fix's row, so the sums stay well conditioned.
        let rk = fixes[k].0 as f64;
        let [c, sr, st, srr, srt] = sums;
        let mr = sr / c;
        let mt = st / c;
        let var = srr / c - mr * mr;
        let cov = srt / c - mr * mt;
        let fit = if hi - lo >= 3 && var > 1e-9 {
            let b = cov / var;
            (b > 0.0).then_some((mt + b * (rk - mr), b))
        } else {
            None
        };
        line.push(fit.unwrap_or((tk, f64::NAN)));
    }
    // A fix without its own line takes the slope of its neighbours in time.
    let mean_slope = (fixes[n - 1].1 - fixes[0].1) / (fixes[n - 1].0 - fixes[0].0) as f64;
    let slope_at = |k: usize| {
        Some(line[k].1)
            .filter(|b| b.is_finite())
            .unwrap_or(mean_slope)
    };
    let mut times = Vec::with_capacity(rows);
    let mut k = 0usize;
    let mut last = f64::NEG_INFINITY;
    for r in 0..rows {
        while k + 1 < n && fixes[k + 1].0 <= r {
            k += 1;
        }
        let t = if r < fixes[0].0 {
            line[0].0 - (fixes[0].0 - r) as f64 * slope_at(0)
        } else if k + 1 >= n {
            line[n - 1].0 + (r - fixes[n - 1].0) as f64 * slope_at(n - 1)
        } else {
            let (r0, r1) = (fixes[k].0 as f64, fixes[k + 1].0 as f64);
            let w = (r as f64 - r0) / (r1 - r0);
            line[k].0 + w * (line[k + 1].0 - line[k].0)
        };
        last = t.max(last);
        times.push(last);
    }
    let t0 = *times.first()?;
    for t in &mut times {
        *t -= t0;
    }
    let span_s = fixes[n - 1].1 - fixes[0].1;
    Some(RowClock {
        times,
        fixes: n,
        span_s,
        row_hz: (fixes[n - 1].0 - fixes[0].0) as f64 / (line[n - 1].0 - line[0].0).max(1e-9),
    })
}

/// The GPS times of the day in column `gps_col` (hhmmss.sss) of every data row, for
/// [`gps_row_times`]: `(fixes whose time advanced, rows)`, rows counted as the reader
/// counts them (blank rows skipped).
fn gps_time_fixes(
    path: &Path,
    gps_col: usize,
    names: &[String],
) -> Result<(Vec<(usize, f64)>, usize)> {
    let mut r = csv_rows(path, true)?;
    let mut rec = csv::StringRecord::new();
    let mut fixes = Vec::new();
    let mut rows = 0usize;
    let mut last = f64::NEG_INFINITY;
    let mut midnight = Midnight::new();
    while super::csvlog::next_record(&mut r, &mut rec, path, names.len())?.is_some() {
        let gps = rec
            .get(gps_col)
            .and_then(|c| c.trim().parse::<f64>().ok())
            .and_then(time_of_day)
            .map(|s| midnight.continuous(s));
        if let Some(g) = gps.filter(|g| *g > last) {
            fixes.push((rows, g));
            last = g;
        }
        rows += 1;
    }
    Ok((fixes, rows))
}

struct RcSamples {
    reader: csv::Reader<BufReader<File>>,
    /// GPS seconds per logger second (1 unless the clock was repaired).
    clock: f64,
    rec: csv::StringRecord,
    path: PathBuf,
    names: Vec<String>,
    /// The column that times the rows (`Interval` or `Utc`; the GPS `Time` of an early
    /// firmware's log, whose rows are timed by `row_times`).
    time_col: usize,
    /// Each row's time [s] when the log has no logger clock ([`gps_row_times`]).
    row_times: Option<Vec<f64>>,
    /// Rows read so far.
    row_idx: usize,
    /// Rows into rate-group samples.
    split: SparseGroups,
    t0_ms: Option<f64>,
    last_t: f64,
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
        let place = format!(
            "row {line}, column {} ('{}')",
            self.time_col + 1,
            self.names[self.time_col]
        );
        let (t, vals) = if let Some(times) = &self.row_times {
            let vals = super::csvlog::sparse_values(&self.rec, &self.path, line, &self.names)?;
            let t = times.get(self.row_idx).copied().ok_or_else(|| {
                Error::input(
                    &self.path,
                    format!("row {line}"),
                    "a row the first pass did not see: the file changed while it was read",
                )
            })?;
            (t, vals)
        } else {
            let (tms, vals) = super::csvlog::sparse_cells(
                &self.rec,
                &self.path,
                line,
                &self.names,
                self.time_col,
            )?;
            let t0 = *self.t0_ms.get_or_insert(tms);
            ((tms - t0) * 1e-3 * self.clock, vals)
        };
        self.row_idx += 1;
        let t = super::csvlog::forward_in_time(&self.path, place, t, self.last_t)?;
        self.last_t = t;
        Ok(Some((t, vals)))
    }
}

impl Samples for RcSamples {
    fn next_sample(&mut self, out: &mut Vec<Option<f64>>) -> Result<Option<(usize, f64)>> {
        loop {
            if let Some(s) = self.split.pop(out) {
                return Ok(Some(s));
            }
            let next = match self.ahead.pop_front() {
                Some(r) => Some(r),
                None => self.row()?,
            };
            let Some((t, vals)) = next else {
                return Ok(None);
            };
            self.split.push_row(t, &vals);
        }
    }
}

/// Rows looked at for the first UTC fix that dates the log.
const DATE_LOOKAHEAD: usize = 4096;

/// Opens a RaceCapture log.
pub(crate) fn open(path: &Path) -> Result<(LogHeader, Box<dyn Samples>)> {
    let mut reader = csv_rows(path, false)?;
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
    let mut notes = Vec::new();
    // Without a logger clock (early firmware), the rows are timed by the GPS time.
    let mut row_times = None;
    let time_col = match find("Interval").or_else(|| find("Utc")) {
        Some(c) => c,
        None => {
            let gps = find("Time").ok_or_else(|| {
                Error::input(
                    path,
                    "row 1",
                    "no Interval, Utc or Time column to give the time of each row",
                )
            })?;
            let (fixes, rows) = gps_time_fixes(path, gps, &names)?;
            let clock = gps_row_times(&fixes, rows).ok_or_else(|| {
                Error::input(
                    path,
                    format!("column {} ('{}')", gps + 1, names[gps]),
                    format!(
                        "no Interval or Utc column, and {} GPS time(s) of the day (hhmmss.sss) that advance: at least two are needed to time the rows",
                        fixes.len()
                    ),
                )
            })?;
            let fastest = columns.iter().map(|c| c.rate_hz).fold(0.0, f64::max);
            notes.push(format!(
                "repaired: rows timed by the GPS time of the day in '{}' (the log has no Interval or Utc clock, as early RaceCapture/Pro firmware wrote it): {} fixes over {:.1} s, a line per ±{:.0} s of them; rows at {:.2} Hz against the fastest declared rate of {} Hz",
                names[gps],
                clock.fixes,
                clock.span_s,
                ROW_CLOCK_HALF_S,
                clock.row_hz,
                fastest
            ));
            row_times = Some(clock.times);
            gps
        }
    };
    let utc_col = find("Utc");
    let timed_by_gps = row_times.is_some();
    let cols: Vec<usize> = (0..columns.len())
        .filter(|&c| timed_by_gps || c != time_col)
        .collect();
    // The logger clock against GPS time.
    let gps_time = utc_col
        .filter(|&u| u != time_col)
        .map(|u| (u, true))
        .or_else(|| find("Time").filter(|&c| c != time_col).map(|c| (c, false)));
    let mut clock = 1.0;
    if let Some(rate) = gps_time
        .filter(|_| !timed_by_gps)
        .and_then(|(c, utc)| clock_rate(path, time_col, c, utc))
    {
        if (rate.rate - 1.0).abs() > CLOCK_TOL && rate.rms_s < 0.1 {
            clock = rate.rate;
            notes.push(format!(
                "repaired: the logger's {} clock runs {:.3} % {} against the GPS time in '{}' ({} fixes over {:.0} s, residual RMS {:.3} s): times rescaled by {:.6}",
                names[time_col],
                100.0 * (rate.rate - 1.0).abs(),
                if rate.rate > 1.0 { "slow" } else { "fast" },
                names[gps_time.map_or(0, |g| g.0)],
                rate.pairs,
                rate.span_s,
                rate.rms_s,
                rate.rate
            ));
        }
    }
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
            note: if columns[c].min.is_finite() {
                format!(
                    "RaceCapture declared range {} to {}",
                    columns[c].min, columns[c].max
                )
            } else {
                "RaceCapture (no declared range)".into()
            },
        })
        .collect();
    let mut samples = RcSamples {
        reader,
        clock,
        rec: csv::StringRecord::new(),
        path: path.to_path_buf(),
        names,
        time_col,
        row_times,
        row_idx: 0,
        split: SparseGroups::new(groups.clone(), cols),
        t0_ms: None,
        last_t: f64::NEG_INFINITY,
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
    head.insert(
        "time_zone".into(),
        if timed_by_gps {
            "UTC (GPS time of the day; the log gives no date)".into()
        } else {
            "UTC (from the Utc column)".into()
        },
    );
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
    fn parses_a_header() {
        let cols =
            parse_header("\"Interval\"|\"ms\"|0|0|1,\"Speed\"|\"mph\"|0.0|150.0|10").unwrap();
        assert_eq!(cols.len(), 2);
        assert_eq!(cols[1].name, "Speed");
        assert_eq!(cols[1].unit, "mph");
        assert_eq!(cols[1].rate_hz, 10.0);
        assert!(parse_header("Time,Speed").is_none());
    }

    #[test]
    fn parses_an_early_firmware_header() {
        let cols =
            parse_header("#\"Battery\"|\"Volts\"|1,\"AccelX\"|\"G\"|30,\"Time\"|\"Time\"|10")
                .unwrap();
        assert_eq!(cols.len(), 3);
        assert_eq!(cols[0].name, "Battery");
        assert_eq!((cols[1].unit.as_str(), cols[1].rate_hz), ("G", 30.0));
        assert!(cols[2].min.is_nan() && cols[2].max.is_nan());
        assert!(parse_header("#\"Battery\"|\"Volts\"").is_none());
    }

    #[test]
    fn rows_are_timed_by_a_local_line_of_the_gps_time() {
        // Rows at 30 Hz whose clock runs 0.4 % slow for the first half and on time after,
        // a fix every third row written up to 4 ms late, and every 50th fix repeating
        // the time before it (stale): the rows come out within 6 ms of their truth.
        let truth = |r: usize| {
            let r = r as f64;
            if r < 3000.0 {
                r / 30.0 * 1.004
            } else {
                3000.0 / 30.0 * 1.004 + (r - 3000.0) / 30.0
            }
        };
        let rows = 6000;
        let mut fixes = Vec::new();
        let mut last = f64::NEG_INFINITY;
        for (k, r) in (2..rows).step_by(3).enumerate() {
            let jitter = 0.004 * ((k * 7919) % 11) as f64 / 10.0;
            let t = if k % 50 == 49 {
                last
            } else {
                1000.0 + truth(r) - jitter
            };
            if t > last {
                fixes.push((r, t));
                last = t;
            }
        }
        let c = gps_row_times(&fixes, rows).unwrap();
        assert_eq!(c.times.len(), rows);
        assert_eq!(c.fixes, fixes.len());
        let t0 = truth(0);
        let worst = (0..rows)
            .filter(|&r| (r as f64 - 3000.0).abs() > 90.0)
            .map(|r| (c.times[r] - (truth(r) - t0)).abs())
            .fold(0.0, f64::max);
        assert!(worst < 0.006, "worst row-time error {worst} s");
        assert!(c.times.windows(2).all(|w| w[1] >= w[0]));
        assert!((c.row_hz - 30.0 / 1.002).abs() < 0.01, "{}", c.row_hz);
        // Fewer than two fixes time nothing.
        assert!(gps_row_times(&fixes[..1], rows).is_none());
    }
}
