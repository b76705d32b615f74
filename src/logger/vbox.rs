//! Racelogic VBOX `.vbo` text files (Racelogic's published layout, e.g. the VBOX Pro
//! Lite user guide's "'.VBO' file format" page). A `File created on DD/MM/YYYY @ HH:MM`
//! line, then sections: `[header]` (one long channel name per line), `[channel units]`
//! (one unit per line, possibly fewer than the columns), `[comments]`, `[laptiming]`
//! (`Start  x1 y1 x2 y2 ¬ Start / Finish`: a start line of two points, longitude then
//! latitude, in minutes, West positive), `[column names]` (space-separated short names:
//! `sats time lat long velocity heading height vert-vel …`) and `[data]` (one
//! space-separated row per sample, every column at the log rate). The GPS columns come
//! first, the car's CAN channels after them.
//!
//! Conversions made here, and said in each channel's note: `lat`/`long` from minutes
//! (West positive) to degrees (East positive), so `/logger/xy` projects them; `time`
//! (`hhmmss.ss` UTC, crossing midnight adds 24 h) is the time axis and, with the
//! creation date, dates the log. Everything else is kept as logged. The `[laptiming]`
//! line is used for the logger's timing only when the GPS path crosses it (it can be left
//! from another circuit): else the car's own lap channel, else no logger timing. Its two
//! points are read as a line across the track, or (as RaceChrono writes them) as the
//! crossing point and a point on the approach; the reading the path crosses is used
//! (`timing.rs`).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

use super::header::{rate_text, record, start_ns, time_of_day, Midnight};
use super::{Channel, GeoPoint, LogFormat, LogHeader, Samples};
use crate::error::{Error, Result};

/// Whether the first bytes look like a `.vbo` file: a `[header]` or `[column names]`
/// section line near the start.
pub(crate) fn sniff(head: &[u8]) -> bool {
    let text = String::from_utf8_lossy(head);
    text.lines().take(200).any(|l| {
        let l = l.trim().to_ascii_lowercase();
        l == "[header]" || l == "[column names]"
    })
}

/// Names of a car's lap-number channel.
const LAP_CHANNELS: [&str; 5] = ["lap", "lap number", "lapnumber", "lap_number", "lapcount"];

/// A unit as the unit table spells it.
fn unit_text(u: &str) -> String {
    let t = u.trim();
    match t.to_ascii_lowercase().as_str() {
        "" | "(null)" | "null" | "-" => String::new(),
        "kmh" | "kph" | "km/h" => "km/h".into(),
        "knots" | "kts" => "knots".into(),
        _ => t.to_string(),
    }
}

/// The unit a long header name ends with (`velocity kmh`, `Vertical velocity m/s`).
fn unit_in_name(name: &str) -> Option<String> {
    let last = name.split_whitespace().last()?.to_ascii_lowercase();
    let u = match last.as_str() {
        "kmh" | "km/h" | "kph" => "km/h",
        "mph" => "mph",
        "knots" | "kts" => "knots",
        "m/s" => "m/s",
        "g" => "g",
        "deg" | "degrees" => "deg",
        _ => return None,
    };
    Some(u.into())
}

/// Whether `unit` (as [`unit_text`] gives it) can be the unit of the standard VBOX GPS
/// column `short`: `None` for a column that is not one of them.
fn standard_unit_fits(short: &str, unit: &str) -> Option<bool> {
    let ok: &[&str] = match short.to_ascii_lowercase().as_str() {
        "sats" => &[],
        "time" => &["s"],
        "lat" | "long" => &["minutes", "deg"],
        "velocity" => &["km/h", "mph", "knots", "m/s"],
        "heading" => &["deg", "degrees"],
        "height" => &["m", "ft"],
        "vert-vel" => &["m/s", "km/h"],
        _ => return None,
    };
    Some(unit.is_empty() || ok.iter().any(|u| u.eq_ignore_ascii_case(unit)))
}

/// The first column the `[channel units]` list belongs to, or `None` when it cannot be
/// matched to the columns. A list as long as the columns is theirs in order. A shorter
/// one is written by VBOX units for the first columns (a few firmwares) or, with
/// `(null)` for the channels without one, for the last columns, after the standard GPS
/// block that has no units (a VBOX Video HD2): it is matched at the start when that puts
/// a fitting unit on every standard column it reaches, else at the end when it holds
/// placeholders and leaves the standard columns alone. A compact list of only the units
/// there are (no placeholders) cannot be matched by position, and is not used: a unit on
/// the wrong channel is worse than none. What was done is said in `notes`.
fn units_alignment(names: &[String], units: &[String], notes: &mut Vec<String>) -> Option<usize> {
    if units.is_empty() || units.len() >= names.len() {
        return (!units.is_empty()).then_some(0);
    }
    let fits_from = |first: usize| -> (usize, usize) {
        let (mut good, mut bad) = (0, 0);
        for (k, u) in units.iter().enumerate() {
            match names
                .get(first + k)
                .and_then(|n| standard_unit_fits(n, &unit_text(u)))
            {
                Some(true) if !unit_text(u).is_empty() => good += 1,
                Some(false) => bad += 1,
                _ => {}
            }
        }
        (good, bad)
    };
    let placeholders = units
        .iter()
        .any(|u| !u.trim().is_empty() && unit_text(u).is_empty());
    let end = names.len() - units.len();
    let (start_good, start_bad) = fits_from(0);
    let (_, end_bad) = fits_from(end);
    if start_bad == 0 && start_good > 0 {
        return Some(0);
    }
    if placeholders && end_bad == 0 {
        notes.push(format!(
            "[channel units] lists {} units for {} columns: matched to the last {} columns (the standard GPS columns before them have none)",
            units.len(),
            names.len(),
            units.len()
        ));
        return Some(end);
    }
    notes.push(format!(
        "[channel units] lists {} units for {} columns and fits neither the first nor the last columns: not used (units from the [header] names and the VBOX defaults)",
        units.len(),
        names.len()
    ));
    None
}

/// The usual unit of a standard VBOX GPS column.
fn default_unit(short: &str) -> &'static str {
    match short.to_ascii_lowercase().as_str() {
        "velocity" => "km/h",
        "heading" => "deg",
        "height" => "m",
        "latacc" | "longacc" => "g",
        _ => "",
    }
}

struct VboSamples {
    lines: std::io::Split<BufReader<File>>,
    line_no: u64,
    path: PathBuf,
    names: Vec<String>,
    time_col: usize,
    lat_col: Option<usize>,
    lon_col: Option<usize>,
    cols: Vec<usize>,
    first_sod: Option<f64>,
    /// Past midnight (UTC) the day goes on.
    midnight: Midnight,
    last_t: f64,
    ahead: std::collections::VecDeque<(f64, Vec<Option<f64>>)>,
}

impl VboSamples {
    /// The next data row: (time since the first row [s], value per channel).
    fn row(&mut self) -> Result<Option<(f64, Vec<Option<f64>>)>> {
        match self.ahead.pop_front() {
            Some(r) => Ok(Some(r)),
            None => self.read_row(),
        }
    }

    /// [`Self::row`] past the rows read ahead.
    fn read_row(&mut self) -> Result<Option<(f64, Vec<Option<f64>>)>> {
        loop {
            let Some(raw) = self.lines.next() else {
                return Ok(None);
            };
            let raw = raw.map_err(|e| Error::io(&self.path, e))?;
            self.line_no += 1;
            let line = String::from_utf8_lossy(&raw);
            let line = line.trim();
            if line.is_empty() {
                continue;
            }
            if line.starts_with('[') {
                // A section after the data ends it.
                return Ok(None);
            }
            let cells: Vec<&str> = line.split_whitespace().collect();
            let n = self.line_no;
            if cells.len() != self.names.len() {
                return Err(Error::input(
                    &self.path,
                    format!("row {n}"),
                    format!(
                        "{} values where [column names] names {} columns",
                        cells.len(),
                        self.names.len()
                    ),
                ));
            }
            let place = |c: usize| format!("row {n}, column {} ('{}')", c + 1, self.names[c]);
            let mut vals: Vec<f64> = Vec::with_capacity(cells.len());
            for (c, cell) in cells.iter().enumerate() {
                let v = cell
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        Error::input(&self.path, place(c), format!("'{cell}' is not a number"))
                    })?;
                vals.push(v);
            }
            let sod = time_of_day(vals[self.time_col]).ok_or_else(|| {
                Error::input(
                    &self.path,
                    place(self.time_col),
                    format!(
                        "'{}' is not a time of day as hhmmss.ss",
                        cells[self.time_col]
                    ),
                )
            })?;
            let first = *self.first_sod.get_or_insert(sod);
            let t = super::csvlog::forward_in_time(
                &self.path,
                place(self.time_col),
                self.midnight.continuous(sod) - first,
                self.last_t,
            )?;
            self.last_t = t;
            let out = self
                .cols
                .iter()
                .map(|&c| {
                    let v = vals[c];
                    Some(if Some(c) == self.lat_col {
                        v / 60.0
                    } else if Some(c) == self.lon_col {
                        -v / 60.0
                    } else {
                        v
                    })
                })
                .collect();
            return Ok(Some((t, out)));
        }
    }
}

impl Samples for VboSamples {
    fn next_sample(&mut self, out: &mut Vec<Option<f64>>) -> Result<Option<(usize, f64)>> {
        Ok(self.row()?.map(|(t, v)| {
            *out = v;
            (0, t)
        }))
    }
}

/// A start line of the `[laptiming]` section (`Start x1 y1 x2 y2 …`, minutes, longitude
/// West positive first), as two points in degrees.
fn start_line(path: &Path, line_no: u64, line: &str) -> Result<(GeoPoint, GeoPoint)> {
    let tokens: Vec<&str> = line.split_whitespace().collect();
    let mut v = [0.0; 4];
    for (k, slot) in v.iter_mut().enumerate() {
        let tok = tokens.get(k + 1).copied().unwrap_or("");
        *slot = tok
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| {
                Error::input(
                    path,
                    format!("row {line_no}, column {} ([laptiming])", k + 2),
                    format!("'{tok}' is not a coordinate in minutes (Start x1 y1 x2 y2)"),
                )
            })?;
    }
    let p = |x: f64, y: f64| GeoPoint {
        lat_deg: y / 60.0,
        lon_deg: -x / 60.0,
    };
    let (a, b) = (p(v[0], v[1]), p(v[2], v[3]));
    for (k, g) in [a, b].iter().enumerate() {
        if g.lat_deg.abs() > 90.0 || g.lon_deg.abs() > 180.0 {
            return Err(Error::input(
                path,
                format!("row {line_no}, column {} ([laptiming])", 2 * k + 2),
                "the start line point is off the earth (expected minutes: latitude · 60)",
            ));
        }
    }
    Ok((a, b))
}

/// Opens a `.vbo` file: reads the sections up to `[data]`, then streams the rows.
pub(crate) fn open(path: &Path) -> Result<(LogHeader, Box<dyn Samples>)> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut lines = BufReader::with_capacity(1 << 16, file).split(b'\n');
    let mut line_no = 0u64;
    let mut sections: BTreeMap<String, Vec<(u64, String)>> = BTreeMap::new();
    let mut current = String::new();
    let mut created: Option<String> = None;
    let mut in_data = false;
    for raw in lines.by_ref() {
        let raw = raw.map_err(|e| Error::io(path, e))?;
        line_no += 1;
        let text = String::from_utf8_lossy(&raw);
        let text = text.trim_start_matches('\u{feff}').trim();
        if text.starts_with('[') && text.ends_with(']') {
            current = text[1..text.len() - 1].trim().to_ascii_lowercase();
            if current == "data" {
                in_data = true;
                break;
            }
            sections.entry(current.clone()).or_default();
            continue;
        }
        if current.is_empty() {
            if text.to_ascii_lowercase().starts_with("file created on") {
                created = Some(text.to_string());
            }
            continue;
        }
        // Blank lines are kept (a blank unit is a column without one); those that end a
        // section are dropped below.
        if let Some(s) = sections.get_mut(&current) {
            s.push((line_no, text.to_string()));
        }
    }
    for s in sections.values_mut() {
        while s.last().is_some_and(|l| l.1.is_empty()) {
            s.pop();
        }
    }
    if !in_data {
        return Err(Error::input(
            path,
            format!("row {line_no}"),
            "no [data] section: a .vbo file has [header], [column names] and [data] sections",
        ));
    }
    let Some(colnames) = sections
        .get("column names")
        .and_then(|c| c.iter().find(|l| !l.1.is_empty()))
    else {
        return Err(Error::input(
            path,
            "[column names]",
            "no [column names] section before [data]: the columns cannot be named",
        ));
    };
    let names: Vec<String> = colnames.1.split_whitespace().map(String::from).collect();
    let find = |n: &str| names.iter().position(|x| x.eq_ignore_ascii_case(n));
    let time_col = find("time").ok_or_else(|| {
        Error::input(
            path,
            format!("row {} ([column names])", colnames.0),
            "no 'time' column to give the time of each row",
        )
    })?;
    let lat_col = find("lat");
    let lon_col = find("long");
    let long_names: Vec<String> = sections
        .get("header")
        .map(|h| h.iter().map(|l| l.1.clone()).collect())
        .unwrap_or_default();
    let units_list: Vec<String> = sections
        .get("channel units")
        .map(|h| h.iter().map(|l| l.1.clone()).collect())
        .unwrap_or_default();
    let mut notes = Vec::new();
    let units_from = units_alignment(&names, &units_list, &mut notes);
    let aligned = long_names.len() == names.len();
    if !long_names.is_empty() && !aligned {
        notes.push(format!(
            "[header] lists {} channels and [column names] {}: long names and units are matched by position where both have one",
            long_names.len(),
            names.len()
        ));
    }
    let cols: Vec<usize> = (0..names.len()).filter(|&c| c != time_col).collect();
    let mut taken: Vec<String> = Vec::new();
    let channels: Vec<Channel> = cols
        .iter()
        .map(|&c| {
            let long = long_names.get(c).cloned().unwrap_or_default();
            let mut name = names[c].clone();
            let mut k = 2;
            while taken.contains(&name) {
                name = format!("{} {k}", names[c]);
                k += 1;
            }
            taken.push(name.clone());
            let listed = units_from
                .and_then(|first| c.checked_sub(first))
                .and_then(|k| units_list.get(k))
                .map(|u| unit_text(u))
                .unwrap_or_default();
            let (unit, note) = if Some(c) == lat_col {
                (
                    "deg".to_string(),
                    "latitude, converted by lapmcap from the file's minutes to degrees (North positive)".to_string(),
                )
            } else if Some(c) == lon_col {
                (
                    "deg".to_string(),
                    "longitude, converted by lapmcap from the file's minutes (West positive) to degrees (East positive)".to_string(),
                )
            } else {
                let (unit, from) = if !listed.is_empty() {
                    (listed, "unit from [channel units]")
                } else if let Some(u) = unit_in_name(&long) {
                    (u, "unit from the [header] name")
                } else if !default_unit(&names[c]).is_empty() {
                    (
                        default_unit(&names[c]).to_string(),
                        "unit: the VBOX default for this column",
                    )
                } else {
                    (String::new(), "no unit in the file")
                };
                let mut note = format!("VBOX column '{}'", names[c]);
                if names[c].eq_ignore_ascii_case("sats") {
                    note.push_str(" (satellites; VBOX adds flags such as +64 DGPS, +128 brake trigger)");
                }
                (unit, format!("{note}; {from}"))
            };
            let note = if long.is_empty() {
                note
            } else {
                format!("[header] name '{long}'; {note}")
            };
            Channel {
                name,
                unit,
                rate_hz: 1.0,
                note,
            }
        })
        .collect();
    let mut start = None;
    for (n, l) in sections.get("laptiming").map_or(&[][..], |v| &v[..]) {
        if l.is_empty() {
            continue;
        }
        let key = l
            .split_whitespace()
            .next()
            .unwrap_or("")
            .to_ascii_lowercase();
        if key == "start" && start.is_none() {
            start = Some(start_line(path, *n, l)?);
        } else if key == "start" || key == "finish" || key == "split" {
            notes.push(format!(
                "[laptiming] line {n} ('{key}') not used: lapmcap times laps at the first Start line"
            ));
        }
    }
    let mut samples = VboSamples {
        lines,
        line_no,
        path: path.to_path_buf(),
        names: names.clone(),
        time_col,
        lat_col,
        lon_col,
        cols: cols.clone(),
        first_sod: None,
        midnight: Midnight::new(),
        last_t: f64::NEG_INFINITY,
        ahead: Default::default(),
    };
    // The log rate from the first rows.
    while samples.ahead.len() < 200 {
        match samples.read_row()? {
            Some(r) => samples.ahead.push_back(r),
            None => break,
        }
    }
    let mut gaps: Vec<f64> = samples
        .ahead
        .iter()
        .zip(samples.ahead.iter().skip(1))
        .map(|(a, b)| b.0 - a.0)
        .filter(|d| *d > 0.0)
        .collect();
    gaps.sort_by(f64::total_cmp);
    let rate = match gaps.get(gaps.len() / 2) {
        Some(&d) => super::racechrono::nice_rate(1.0 / d),
        None => {
            notes.push("fewer than two rows: the log rate is taken as 1 Hz".into());
            1.0
        }
    };
    let channels: Vec<Channel> = channels
        .into_iter()
        .map(|c| Channel { rate_hz: rate, ..c })
        .collect();
    let comments: Vec<String> = sections
        .get("comments")
        .map(|h| {
            h.iter()
                .filter(|l| !l.1.is_empty())
                .map(|l| l.1.clone())
                .collect()
        })
        .unwrap_or_default();
    if let Some(declared) = comments.iter().find_map(|c| {
        let (k, v) = c.split_once(':')?;
        k.to_ascii_lowercase()
            .contains("log rate")
            .then(|| v.trim().parse::<f64>().ok())
            .flatten()
    }) {
        if (declared - rate).abs() > 0.05 * rate {
            notes.push(format!(
                "the comments declare a log rate of {declared} Hz, the rows come at {} Hz: the rows' rate is used",
                rate_text(rate)
            ));
        }
    }
    // The start: the creation date and the first row's UTC time of day.
    let first_sod = samples.first_sod.unwrap_or(0.0);
    let (date, created_time) = created
        .as_deref()
        .map(|c| {
            let rest = c.get("file created on".len()..).unwrap_or("").trim();
            let mut parts = rest
                .split(|ch: char| ch == '@' || ch.is_whitespace())
                .filter(|p| !p.is_empty() && !p.eq_ignore_ascii_case("at"));
            (
                parts.next().unwrap_or("").to_string(),
                parts.next().unwrap_or("").to_string(),
            )
        })
        .unwrap_or_default();
    let start_ns = match start_ns(&date, "00:00:00") {
        Some(midnight) => {
            let mut secs = midnight as f64 * 1e-9 + first_sod;
            // A file created just after midnight holds rows from the day before.
            if let Some(ct) = super::header::parse_time(&created_time) {
                if ct + 43_200.0 < first_sod {
                    secs -= 86_400.0;
                }
            }
            (secs.max(0.0) * 1e9).round() as u64
        }
        None => {
            notes.push(format!(
                "no creation date understood ('{}'): log times start at 0",
                created.as_deref().unwrap_or("no 'File created on' line")
            ));
            0
        }
    };
    if lat_col.is_none() || lon_col.is_none() {
        notes.push("no lat/long columns: no GPS path (/logger/xy)".into());
    }
    let lap_channel = channels
        .iter()
        .find(|c| LAP_CHANNELS.iter().any(|n| c.name.eq_ignore_ascii_case(n)))
        .map(|c| c.name.clone());
    let mut head = record(&[
        ("format", LogFormat::Vbox.tag().into()),
        ("time_axis", "time (hhmmss.ss UTC)".into()),
        ("columns", names.len().to_string()),
        ("created", created.clone().unwrap_or_default()),
        ("time_zone", "UTC (the GPS time of each row)".into()),
        ("comments", comments.join("; ")),
    ]);
    if let Some((a, b)) = start {
        head.insert(
            "laptiming_start".into(),
            format!(
                "{:.7},{:.7} to {:.7},{:.7} (lat,lon degrees)",
                a.lat_deg, a.lon_deg, b.lat_deg, b.lon_deg
            ),
        );
    }
    let n = channels.len();
    let header = LogHeader {
        format: LogFormat::Vbox,
        channels,
        groups: vec![(0..n).collect()],
        group_rates: vec![rate],
        start_ns,
        metadata: vec![(super::HEADER_RECORD.to_string(), head)],
        beacon_markers: Vec::new(),
        segment_times: Vec::new(),
        lap_channel,
        lap_times: Vec::new(),
        start_line: start,
        notes,
    };
    Ok((header, Box::new(samples)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_times_and_units() {
        let t = time_of_day(72148.26).unwrap();
        assert!(
            (t - (7.0 * 3600.0 + 21.0 * 60.0 + 48.26)).abs() < 1e-6,
            "{t}"
        );
        assert_eq!(time_of_day(235959.99).map(|t| t.round()), Some(86400.0));
        assert_eq!(time_of_day(250000.0), None);
        assert_eq!(unit_text("kmh"), "km/h");
        assert_eq!(unit_text("(null)"), "");
        assert_eq!(
            unit_in_name("Vertical velocity m/s").as_deref(),
            Some("m/s")
        );
        assert!(sniff(
            b"File created on 15/04/2004 @ 08:21\r\n\r\n[header]\r\nsatellites\r\n"
        ));
        assert!(!sniff(b"time,speed\n"));
    }

    #[test]
    fn a_short_units_list_is_matched_where_it_fits_or_not_at_all() {
        let names = |s: &str| -> Vec<String> { s.split_whitespace().map(String::from).collect() };
        let units = |s: &str| -> Vec<String> { s.split(',').map(String::from).collect() };
        let cols = names(
            "sats time lat long velocity heading Tsample avisynctime ComboAcc Brake Throttle",
        );
        let mut notes = Vec::new();
        // Every column: in order.
        let all = units("(null),s,minutes,minutes,kmh,deg,s,s,G,bar,%");
        assert_eq!(units_alignment(&cols, &all, &mut notes), Some(0));
        // The first columns (units that fit the standard GPS columns).
        let first = units("(null),s,minutes,minutes,kmh");
        assert_eq!(units_alignment(&cols, &first, &mut notes), Some(0));
        assert!(notes.is_empty(), "{notes:?}");
        // The last columns, with placeholders (a VBOX Video HD2): at the start 's' would
        // land on sats and 'G' on time.
        let last = units("s,G,bar,%");
        assert_eq!(
            units_alignment(&cols, &last, &mut notes),
            None,
            "no placeholders"
        );
        notes.clear();
        let last = units("s,s,G,(null),%");
        assert_eq!(units_alignment(&cols, &last, &mut notes), Some(6));
        assert!(notes[0].contains("last 5 columns"), "{notes:?}");
        // A compact list (only the units there are) fits neither end: not used.
        notes.clear();
        let compact = units("volts,volts,g,km/h");
        assert_eq!(units_alignment(&cols, &compact, &mut notes), None);
        assert!(notes[0].contains("not used"), "{notes:?}");
    }
}
