//! Harry's GPS LapTimer CSV exports (the GPS recording database, `LapTimerGPSRecDB.csv`).
//! Layout, from real exports and Harry's own description on the LapTimer forum
//! (forum.gps-laptimer.de, "data reading", 2011): an optional first line `Harry's GPS
//! LapTimer`, then a row of names and one row per GPS fix. Current versions write
//! `INDEX,LAPINDEX,DATE,TIME,TIME_LAP,LATITUDE,LONGITUDE,SPEED_KPH,SPEED_MPH,HEIGHT_M,
//! HEIGHT_FT,HEADING_DEG,GPSDIFFERENTIAL[UNKNOWN/2D3D/DGPS/INVALID],
//! GPSFIX[NOFIX/2D/3D/UNKNOWN],SATELLITES,HDOP,ACCURACY_M,DISTANCE_KM,DISTANCE_MILE,
//! ACCELERATIONSOURCE[CALCULATED/MEASURED/UNDEFINED],LATERALG,LINEALG,LEAN,RPM,MAF,
//! WHEEL_SPEED_KPH,WHEEL_SPEED_MPH,THROTTLE,GEAR,FUEL,COOLANT_CELSIUS,OIL_CELSIUS,
//! IAT_CELSIUS,MAP`, older ones `LAPINDEX,DATE,TIME,LATITUDE[degrees],…,SPEED[km/h],…`
//! (a unit in brackets; a bracket of names is an enumeration, 0 the first name).
//!
//! `DATE` (`14-AUG-16`) and `TIME` (`16:57:02.65`, UTC) are the time axis and date the
//! log. `LAPINDEX` refers to the recorded lap: every fix of a lap has the same number, so
//! a crossing is where it changes. `LATERALG` / `LINEALG` are accelerations in g (from
//! the phone or calculated from GPS, as `ACCELERATIONSOURCE` says); `THROTTLE` is a
//! fraction (1.0 = full throttle, Harry's description). Units come from the name's
//! suffix (`_KPH`, `_MPH`, `_M`, `_FT`, `_DEG`, `_KM`, `_MILE`, `_CELSIUS`) or bracket.

use std::path::Path;

use super::appcsv::{self, AppRows};
use super::header::{midnight_unix, parse_day_month_name, parse_time, record};
use super::{Channel, LogFormat, LogHeader, Samples};
use crate::error::{Error, Result};

/// Harry's notice line.
const NOTICE: &str = "Harry's";

/// The names row: `INDEX,LAPINDEX,DATE,TIME,…` or `LAPINDEX,DATE,TIME,…`.
fn is_names(cells: &[String]) -> bool {
    let up: Vec<String> = cells.iter().map(|c| c.to_ascii_uppercase()).collect();
    let has = |n: &str| up.iter().any(|c| c == n);
    has("LAPINDEX") && has("DATE") && has("TIME")
}

/// Whether the first bytes are a Harry's LapTimer export: the notice line, or the names
/// row first.
pub(crate) fn sniff(head: &[u8]) -> bool {
    let text = String::from_utf8_lossy(head);
    let text = text.trim_start_matches('\u{feff}');
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let first = lines.next().unwrap_or("").trim();
    let lower = first.to_ascii_lowercase();
    if lower.starts_with("harry's") && lower.contains("laptimer") {
        return true;
    }
    let cells: Vec<String> = first
        .split(',')
        .map(|c| c.trim().trim_matches('"').to_string())
        .collect();
    is_names(&cells)
}

/// The unit of a column from its name, and where it came from.
fn unit(name: &str) -> (String, &'static str) {
    if let Some(u) = appcsv::unit_in_name(name) {
        return (u, "unit from the column name's brackets");
    }
    let n = name.to_ascii_uppercase();
    let bare = n.split('[').next().unwrap_or(&n);
    let u = match bare {
        "LATERALG" | "LINEALG" | "LATITUDEG" | "LONGITUDEG" => "g",
        "LATITUDE" | "LONGITUDE" | "LEAN" | "DIRECTION" => "deg",
        "TIME_LAP" | "TIMEFROMSTART" => "s",
        "RPM" => "rpm",
        "THROTTLE" => "ratio",
        _ if bare.ends_with("_KPH") => "km/h",
        _ if bare.ends_with("_MPH") => "mph",
        _ if bare.ends_with("_DEG") => "deg",
        _ if bare.ends_with("_KM") => "km",
        _ if bare.ends_with("_MILE") => "mi",
        _ if bare.ends_with("_FT") => "ft",
        _ if bare.ends_with("_M") => "m",
        _ if bare.ends_with("_CELSIUS") => "degC",
        _ => return (String::new(), "no unit in the file"),
    };
    (u.into(), "unit from the column name")
}

/// Opens a Harry's LapTimer CSV export.
pub(crate) fn open(path: &Path) -> Result<(LogHeader, Box<dyn Samples>)> {
    let mut reader = appcsv::reader(path, None)?;
    let mut rec = csv::StringRecord::new();
    let mut notice = String::new();
    let names = loop {
        if !appcsv::read_record(&mut reader, &mut rec, path)? {
            return Err(Error::input(
                path,
                "channel names",
                "no row of channel names (INDEX,LAPINDEX,DATE,TIME,…) before the end of the file",
            ));
        }
        let cells = appcsv::cells(&rec);
        if is_names(&cells) {
            break cells;
        }
        let line = rec.position().map_or(0, |p| p.line());
        let first = cells.join(",");
        if first.trim().is_empty() {
            continue;
        }
        if notice.is_empty() && first.starts_with(NOTICE) {
            notice = first;
            continue;
        }
        return Err(Error::input(
            path,
            format!("row {line}"),
            format!(
                "expected the row of channel names (INDEX,LAPINDEX,DATE,TIME,…), found '{}'",
                super::first_line(first.as_bytes())
            ),
        ));
    };
    let names_line = rec.position().map_or(0, |p| p.line());
    let find = |n: &str| names.iter().position(|x| x.eq_ignore_ascii_case(n));
    let (Some(date_col), Some(time_col)) = (find("DATE"), find("TIME")) else {
        return Err(Error::input(
            path,
            format!("row {names_line}"),
            "no DATE and TIME columns to give the time of each fix",
        ));
    };
    let cols: Vec<usize> = (0..names.len())
        .filter(|&c| c != date_col && c != time_col)
        .collect();
    let mut taken: Vec<String> = Vec::new();
    let channels: Vec<Channel> = cols
        .iter()
        .map(|&c| {
            let mut name = names[c].clone();
            let mut k = 2;
            while taken.contains(&name) {
                name = format!("{} {k}", names[c]);
                k += 1;
            }
            taken.push(name.clone());
            let (unit, from) = unit(&names[c]);
            let mut note = format!("Harry's LapTimer column '{}'; {from}", names[c]);
            if names[c].contains('[') && unit.is_empty() {
                note.push_str(" (an enumeration: 0 is the first name in the brackets)");
            }
            if names[c].eq_ignore_ascii_case("LAPINDEX") {
                note.push_str(" (the recorded lap every fix belongs to)");
            }
            Channel {
                name,
                unit,
                rate_hz: 1.0,
                note,
            }
        })
        .collect();
    let p = path.to_path_buf();
    let names2 = names.clone();
    let cols2 = cols.clone();
    let decode: appcsv::Decode = Box::new(move |rec, line| {
        let place = |c: usize| format!("row {line}, column {} ('{}')", c + 1, names2[c]);
        let date = rec.get(date_col).unwrap_or("").trim();
        let time = rec.get(time_col).unwrap_or("").trim();
        let (y, m, d) = parse_day_month_name(date).ok_or_else(|| {
            Error::input(
                &p,
                place(date_col),
                format!("'{date}' is not a date (14-AUG-16)"),
            )
        })?;
        let sod = parse_time(time).ok_or_else(|| {
            Error::input(
                &p,
                place(time_col),
                format!("'{time}' is not a time of day (16:57:02.65)"),
            )
        })?;
        // Every fix has its own (UTC) date.
        let t = midnight_unix(y, m, d) + sod;
        Ok((t, appcsv::numbers(&p, line, &cols2, &names2, rec)?))
    });
    let mut samples = AppRows::new(
        reader,
        path,
        names.len(),
        format!("column {} ('{}')", time_col + 1, names[time_col]),
        decode,
    );
    let (channels, groups, group_rates, mut notes) = samples.rate_groups(channels)?;
    let mut calculated = false;
    if let Some(c) = channels.iter().position(|c| {
        c.name
            .to_ascii_uppercase()
            .starts_with("ACCELERATIONSOURCE")
    }) {
        let src: Vec<f64> = samples.ahead().iter().filter_map(|r| r.1[c]).collect();
        if !src.is_empty() && src.iter().all(|&s| s == 0.0) {
            calculated = true;
            notes.push("ACCELERATIONSOURCE is CALCULATED on the first rows: LATERALG and LINEALG are LapTimer's accelerations from GPS, not an accelerometer".into());
        }
    }
    let start_ns = samples
        .t0()
        .filter(|t| *t > 0.0)
        .map_or(0, |t| (t * 1e9).round() as u64);
    let lap_channel = channels
        .iter()
        .find(|c| c.name.eq_ignore_ascii_case("LAPINDEX"))
        .map(|c| c.name.clone());
    let mut head = record(&[
        ("format", LogFormat::HarrysLapTimer.tag().into()),
        ("time_axis", "DATE and TIME (UTC)".into()),
        ("columns", names.len().to_string()),
        (
            "time_zone",
            "UTC (LapTimer writes the fix time in UTC)".into(),
        ),
        ("created_by", notice),
    ]);
    if calculated {
        head.insert(super::ACCEL_FROM_GPS_KEY.into(), "true".into());
    }
    let header = LogHeader {
        format: LogFormat::HarrysLapTimer,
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
    fn sniffs_and_units() {
        assert!(sniff(b"Harry's GPS LapTimer\nINDEX,LAPINDEX,DATE,TIME\n"));
        assert!(sniff(b"INDEX,LAPINDEX,DATE,TIME,TIME_LAP,LATITUDE\n1,2\n"));
        assert!(sniff(b"LAPINDEX,DATE,TIME,LATITUDE[degrees]\n"));
        assert!(!sniff(b"Time,Speed\n"));
        assert_eq!(unit("SPEED_KPH").0, "km/h");
        assert_eq!(unit("HEIGHT_FT").0, "ft");
        assert_eq!(unit("HEIGHT_M").0, "m");
        assert_eq!(unit("LATERALG").0, "g");
        assert_eq!(unit("SPEED[km/h]").0, "km/h");
        assert_eq!(unit("GPSFIX[NOFIX/2D/3D/UNKNOWN]").0, "");
        assert_eq!(unit("COOLANT_CELSIUS").0, "degC");
        assert_eq!(unit("THROTTLE").0, "ratio");
    }
}
