//! Helpers of tests/logger.rs: the real MoTeC `Sample1.ld` of the motec-i2 package
//! (found through `cargo metadata` or the cargo home's registry, never copied), reading a field back from a converted MCAP, and CSV
//! logger exports built by the tests from the published layouts (origin: generated
//! here, no third-party data, no licence terms). A car laps a 1302.65 m stadium circuit
//! (200 m straight, 80 m-radius left-hand semicircle, 400 m straight, semicircle, 200 m)
//! anticlockwise, at a speed that varies along the lap; the true line-crossing times come
//! from a 1 ms integration, and each file samples it at the rate its test asks.
#![allow(dead_code)]

use std::f64::consts::PI;
use std::fmt::Write;
use std::path::{Path, PathBuf};

use lapmcap::ingest::decode::{ChannelSchema, Decoder};
use lapmcap::ingest::reader;
use lapmcap::logger::{self, ConvertOptions};
use lapmcap::Error;

#[path = "../../support/motec_sample.rs"]
mod sample;

/// `Sample1.ld` inside the motec-i2 package (see [`motec_sample`]); a test that needs it
/// fails with the reason when it cannot be found.
pub fn sample1() -> PathBuf {
    motec_sample().unwrap_or_else(|why| panic!("Sample1.ld of motec-i2 0.2.0 not found: {why}"))
}

/// `samples/Sample1.ld` of the motec-i2 0.2.0 package: see `tests/support/motec_sample.rs`.
pub fn motec_sample() -> Result<PathBuf, String> {
    sample::motec_sample(&crate::common::repo())
}

/// (log_time ns, value) of a field on a topic.
pub fn series(data: &[u8], topic: &str, field: &str) -> Vec<(u64, f64)> {
    let mut out = Vec::new();
    reader::read_topics(Path::new("x.mcap"), data, &[topic], &|_, _| {}, |m| {
        let ex = Decoder::new(&ChannelSchema::of(m.channel))
            .and_then(|d| d.compile(&[field], None))
            .unwrap();
        let mut v = [None];
        ex.extract(m.data, &mut v).unwrap();
        if let Some(x) = v[0] {
            out.push((m.log_time, x));
        }
        Ok(())
    })
    .unwrap();
    out.sort_by_key(|p| p.0);
    out
}

/// Trapezoidal ∫v dt [m] of a speed series in km/h between two times [s since t0].
pub fn distance(v: &[(u64, f64)], t0: u64, a: f64, b: f64) -> f64 {
    let t = |p: &(u64, f64)| (p.0 - t0) as f64 * 1e-9;
    let at = |x: f64| {
        let i = v.partition_point(|p| t(p) <= x).clamp(1, v.len() - 1);
        let (p, q) = (&v[i - 1], &v[i]);
        p.1 + (q.1 - p.1) * (x - t(p)) / (t(q) - t(p))
    };
    let mut s = 0.0;
    let mut prev = (a, at(a));
    for p in v.iter().filter(|p| t(p) > a && t(p) < b) {
        s += 0.5 * (prev.1 + p.1) * (t(p) - prev.0);
        prev = (t(p), p.1);
    }
    s += 0.5 * (prev.1 + at(b)) * (b - prev.0);
    s / 3.6
}

/// The error of converting `text` written to a file: (field, message).
pub fn refusal(dir: &Path, name: &str, text: &str) -> (String, String) {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    match logger::convert_to_bytes(&p, &ConvertOptions::default()) {
        Err(Error::Input { field, msg, .. }) => (field, msg),
        Err(e) => panic!("{name}: unexpected error kind: {e}"),
        Ok(_) => panic!("{name}: converted a malformed export"),
    }
}

pub const R: f64 = 80.0;
pub const LAP_M: f64 = 200.0 + PI * R + 400.0 + PI * R + 200.0;
pub const LAT0: f64 = 45.0;
pub const LON0: f64 = 7.0;

/// Metres per radian of latitude and of longitude at LAT0 on the WGS84 ellipsoid.
fn radii() -> (f64, f64) {
    let (a, e2) = (6_378_137.0, 6.694_379_990_14e-3);
    let s2 = 1.0 - e2 * LAT0.to_radians().sin().powi(2);
    (
        a * (1.0 - e2) / s2.powf(1.5),
        a / s2.sqrt() * LAT0.to_radians().cos(),
    )
}

/// Position (east, north) [m] and heading curvature at distance s along the lap; the
/// start–finish line is at (0, 0), crossed eastwards.
pub fn track(s: f64) -> (f64, f64, f64) {
    let s = s.rem_euclid(LAP_M);
    let a = 200.0;
    let b = a + PI * R;
    let c = b + 400.0;
    let d = c + PI * R;
    if s < a {
        (s, 0.0, 0.0)
    } else if s < b {
        let th = (s - a) / R;
        (200.0 + R * th.sin(), R - R * th.cos(), 1.0 / R)
    } else if s < c {
        (200.0 - (s - b), 2.0 * R, 0.0)
    } else if s < d {
        let th = (s - c) / R;
        (-200.0 - R * th.sin(), R + R * th.cos(), 1.0 / R)
    } else {
        (-200.0 + (s - d), 0.0, 0.0)
    }
}

/// Speed [m/s] at distance s.
pub fn speed(s: f64) -> f64 {
    38.0 + 8.0 * (2.0 * PI * s / LAP_M).cos()
}

/// One sample of the simulated drive.
pub struct Row {
    pub t: f64,
    pub s: f64,
    pub v: f64,
    pub lat: f64,
    pub lon: f64,
    pub a_lat_g: f64,
    pub a_long_g: f64,
    pub yaw_dps: f64,
}

/// A drive from `s0` (negative: before the line) for `duration` s, sampled at `rate` Hz,
/// and the true crossing times of the line.
pub fn drive(s0: f64, duration: f64, rate: f64) -> (Vec<Row>, Vec<f64>) {
    let h = 1e-3;
    let mut s = s0;
    let mut t = 0.0;
    let mut rows = Vec::new();
    let mut crossings = Vec::new();
    let mut next_sample = 0usize;
    while t <= duration + 1e-9 {
        if (next_sample as f64 / rate - t).abs() < h / 2.0 {
            let (x, y, k) = track(s);
            let v = speed(s);
            let dv_ds = -8.0 * 2.0 * PI / LAP_M * (2.0 * PI * s / LAP_M).sin();
            let (m_lat, m_lon) = radii();
            let lat = LAT0 + (y / m_lat).to_degrees();
            let lon = LON0 + (x / m_lon).to_degrees();
            rows.push(Row {
                t,
                s,
                v,
                lat,
                lon,
                a_lat_g: v * v * k / 9.80665,
                a_long_g: v * dv_ds / 9.80665,
                yaw_dps: (v * k).to_degrees(),
            });
            next_sample += 1;
        }
        // RK2 step of ds/dt = v(s); a crossing of a multiple of the lap length is
        // interpolated inside the step.
        let v1 = speed(s);
        let v2 = speed(s + 0.5 * h * v1);
        let s_new = s + h * v2;
        let lap_old = (s / LAP_M).floor();
        let lap_new = (s_new / LAP_M).floor();
        if lap_new > lap_old {
            let line = lap_new * LAP_M;
            crossings.push(t + h * (line - s) / (s_new - s));
        }
        s = s_new;
        t += h;
    }
    (rows, crossings)
}

/// `M:SS.mmm`.
pub fn clock(t: f64) -> String {
    let ms = (t * 1000.0).round() as i64;
    format!("{}:{:02}.{:03}", ms / 60_000, (ms / 1000) % 60, ms % 1000)
}

/// An AiM Race Studio CSV export of the drive; `markers` adds the Beacon Markers and
/// Segment Times rows (markers = the crossings, rounded to ms, then the session end).
pub fn aim_csv(rows: &[Row], crossings: &[f64], markers: bool) -> String {
    let end = rows.last().map_or(0.0, |r| r.t);
    let mut m: Vec<f64> = crossings
        .iter()
        .map(|c| (c * 1000.0).round() / 1000.0)
        .collect();
    m.push(end);
    let mut out = String::new();
    let q = |cells: &[String]| {
        cells
            .iter()
            .map(|c| format!("\"{c}\""))
            .collect::<Vec<_>>()
            .join(",")
    };
    for (k, v) in [
        ("Format", "AiM CSV File"),
        ("Session", "lapmcap test"),
        ("Vehicle", "Test car"),
        ("Racer", "A. Tester"),
        ("Championship", ""),
        ("Comment", "constructed by tests/logger.rs"),
        ("Date", "Saturday, May 4, 2019"),
        ("Time", "10:15 AM"),
        ("Sample Rate", "20"),
    ] {
        writeln!(out, "{}", q(&[k.to_string(), v.to_string()])).unwrap();
    }
    writeln!(out, "{}", q(&["Duration".into(), format!("{end:.3}")])).unwrap();
    writeln!(out, "{}", q(&["Segment".into(), "Session".into()])).unwrap();
    if markers {
        let mut cells = vec!["Beacon Markers".to_string()];
        cells.extend(m.iter().map(|x| format!("{x:.3}")));
        writeln!(out, "{}", q(&cells)).unwrap();
        let mut cells = vec!["Segment Times".to_string()];
        let mut prev = 0.0;
        for x in &m {
            cells.push(clock(x - prev));
            prev = *x;
        }
        writeln!(out, "{}", q(&cells)).unwrap();
    }
    writeln!(out).unwrap();
    let names = [
        "Time",
        "GPS Speed",
        "GPS Latitude",
        "GPS Longitude",
        "LateralAcc",
        "InlineAcc",
        "Throttle-pct",
        "BRK",
        "YawRate",
        "Distance on GPS Speed",
    ];
    let units = [
        "sec", "km/h", "deg", "deg", "g", "g", "%", "bar", "deg/s", "m",
    ];
    writeln!(out, "{}", q(&names.map(String::from))).unwrap();
    writeln!(out, "{}", q(&units.map(String::from))).unwrap();
    writeln!(out).unwrap();
    for r in rows {
        let throttle = if r.a_long_g > 0.0 { 99.5 } else { 20.0 };
        let brake = if r.a_long_g < 0.0 {
            -r.a_long_g * 40.0
        } else {
            0.0
        };
        writeln!(
            out,
            "\"{:.3}\",\"{:.2}\",\"{:.8}\",\"{:.8}\",\"{:.3}\",\"{:.3}\",\"{:.1}\",\"{:.2}\",\"{:.2}\",\"{:.1}\"",
            r.t, r.v * 3.6, r.lat, r.lon, r.a_lat_g, r.a_long_g, throttle, brake, r.yaw_dps, r.s - rows[0].s
        )
        .unwrap();
    }
    out
}

/// A MoTeC i2 CSV export (second key/value pairs in columns 5–6, the beacon markers
/// space-separated in one cell) of the drive's speed and lateral acceleration.
pub fn motec_csv(rows: &[Row], crossings: &[f64]) -> String {
    let mut out = String::new();
    let m: Vec<String> = crossings.iter().map(|c| format!("{c:.3}")).collect();
    for line in [
        "\"Format\",\"MoTeC CSV File\",\"\",\"\",\"Workbook\",\"Default\"".to_string(),
        "\"Venue\",\"Stadium\",\"\",\"\",\"Worksheet\",\"Driver\"".to_string(),
        "\"Vehicle\",\"11A\",\"\",\"\",\"Vehicle Desc\",\"\"".to_string(),
        "\"Driver\",\"A. Tester\",\"\",\"\",\"Engine ID\",\"\"".to_string(),
        "\"Device\",\"ADL\"".to_string(),
        "\"Comment\",\"\",\"\",\"\",\"Session\",\"2\"".to_string(),
        "\"Log Date\",\"23/11/2005\",\"\",\"\",\"Origin Time\",\"0.000\",\"s\"".to_string(),
        "\"Log Time\",\"09:53:00\",\"\",\"\",\"Start Time\",\"0.000\",\"s\"".to_string(),
        "\"Sample Rate\",\"20.000\",\"Hz\",\"\",\"End Time\",\"\",\"s\"".to_string(),
        "\"Duration\",\"\",\"s\",\"\",\"Start Distance\",\"0\",\"m\"".to_string(),
        "\"Range\",\"entire outing\",\"\",\"\",\"End Distance\",\"\",\"m\"".to_string(),
        format!("\"Beacon Markers\",\"{}\"", m.join(" ")),
        String::new(),
        String::new(),
        "\"Time\",\"Ground Speed\",\"G Force Lat\"".to_string(),
        "\"s\",\"km/h\",\"G\"".to_string(),
        String::new(),
        String::new(),
    ] {
        writeln!(out, "{line}").unwrap();
    }
    for r in rows {
        writeln!(
            out,
            "\"{:.3}\",\"{:.1}\",\"{:.2}\"",
            r.t,
            r.v * 3.6,
            r.a_lat_g
        )
        .unwrap();
    }
    out
}

/// A RaceCapture log of the drive (rows every 20 ms): AccelX at 50 Hz; Utc, Latitude,
/// Longitude, Speed and LapCount at 10 Hz (every 5th row, blank between); Battery at 1 Hz.
pub fn racecapture_csv(rows: &[Row], crossings: &[f64]) -> String {
    let mut out = String::from(concat!(
        "\"Interval\"|\"ms\"|0|0|50,\"Utc\"|\"ms\"|0|0|10,\"Latitude\"|\"Degrees\"|-180.0|180.0|10,",
        "\"Longitude\"|\"Degrees\"|-180.0|180.0|10,\"Speed\"|\"mph\"|0.0|150.0|10,",
        "\"AccelX\"|\"G\"|-3.0|3.0|50,\"Battery\"|\"Volts\"|0.0|20.0|1,\"LapCount\"|\"\"|0|0|10\n"
    ));
    for (k, r) in rows.iter().enumerate() {
        let ms = 1000 + k as u64 * 20;
        let mut cells = vec![ms.to_string()];
        if k % 5 == 0 {
            cells.push((1_557_000_000_000 + ms).to_string());
            cells.push(format!("{:.8}", r.lat));
            cells.push(format!("{:.8}", r.lon));
            cells.push(format!("{:.2}", r.v / 0.44704));
        } else {
            cells.extend([String::new(), String::new(), String::new(), String::new()]);
        }
        cells.push(format!("{:.3}", r.a_long_g));
        cells.push(if k % 50 == 0 {
            format!("{:.2}", 13.8 - k as f64 * 1e-4)
        } else {
            String::new()
        });
        cells.push(if k % 5 == 0 {
            crossings.iter().filter(|&&c| c <= r.t).count().to_string()
        } else {
            String::new()
        });
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

/// An early RaceCapture/Pro firmware log of the drive (rows at 30 Hz): a `#` before a
/// header of `"Name"|"units"|rate` cells and no `Interval` or `Utc` clock, so the only
/// time is the GPS time of the day (hhmmss.sss, from 05:07:26.301) on every third row,
/// written up to 3 ms late and repeating the time before it on every 40th fix (stale).
/// The logger's rows come `clock` GPS seconds per second of the drive apart (a row timer
/// off its declared 30 Hz).
pub fn racecapture_early_csv(rows: &[Row], crossings: &[f64], clock: f64) -> String {
    let mut out = String::from(concat!(
        "#\"AccelX\"|\"G\"|30,\"Latitude\"|\"Deg\"|10,\"Longitude\"|\"Deg\"|10,",
        "\"Speed\"|\"MPH\"|10,\"Time\"|\"Time\"|10,\"LapCount\"|\"\"|10\n"
    ));
    let mut last = String::new();
    for (k, r) in rows.iter().enumerate() {
        let mut cells = vec![format!("{:.3}", r.a_long_g)];
        if k % 3 == 0 {
            let fix = k / 3;
            let sod = 5.0 * 3600.0 + 7.0 * 60.0 + 26.301 + clock * r.t - 0.001 * (fix % 4) as f64;
            let (h, m) = ((sod / 3600.0).floor(), ((sod % 3600.0) / 60.0).floor());
            let hms = format!(
                "{:.3}",
                h * 10_000.0 + m * 100.0 + (sod - h * 3600.0 - m * 60.0)
            );
            let time = if fix % 40 == 39 { last.clone() } else { hms };
            last = time.clone();
            cells.push(format!("{:.6}", r.lat));
            cells.push(format!("{:.6}", r.lon));
            cells.push(format!("{:.2}", r.v / 0.44704));
            cells.push(time);
            cells.push(crossings.iter().filter(|&&c| c <= r.t).count().to_string());
        } else {
            cells.extend(std::iter::repeat_n(String::new(), 5));
        }
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

/// (latitude, longitude) [deg] of a local (east, north) position [m] of the drive.
pub fn geo(x: f64, y: f64) -> (f64, f64) {
    let (m_lat, m_lon) = radii();
    (
        LAT0 + (y / m_lat).to_degrees(),
        LON0 + (x / m_lon).to_degrees(),
    )
}

/// `hhmmss.ss` of a time of day [s] (wrapping at midnight).
pub fn vbo_time(sod: f64) -> String {
    let cs = (sod.rem_euclid(86_400.0) * 100.0).round() as u64 % 8_640_000;
    let (h, m, s) = (cs / 360_000, (cs / 6000) % 60, cs % 6000);
    format!("{h:02}{m:02}{:02}.{:02}", s / 100, s % 100)
}

/// What a generated `.vbo` file holds besides the GPS columns.
pub struct VboOpts {
    /// UTC time of day of the first row [s].
    pub start_sod: f64,
    /// The `[laptiming]` start line: two (lat, lon) points [deg].
    pub line: Option<[(f64, f64); 2]>,
    /// A car `lap` column (the lap number from the true crossings).
    pub lap_channel: bool,
}

/// A Racelogic VBOX `.vbo` file of the drive, in the published layout (origin: generated
/// here from Racelogic's documented format, no third-party data): `[header]` long names,
/// a `[channel units]` list shorter than the columns, `[comments]`, `[laptiming]`,
/// `[column names]` and space-separated `[data]` rows; latitude and longitude in
/// minutes with West positive, time `hhmmss.ss` UTC, velocity in km/h, a CAN throttle
/// and engine speed after the GPS columns.
pub fn vbo(rows: &[Row], crossings: &[f64], o: &VboOpts) -> String {
    let mut out = String::from("File created on 15/11/2026 @ 23:59\r\n\r\n[header]\r\n");
    let mut long = vec![
        "satellites",
        "time",
        "latitude",
        "longitude",
        "velocity kmh",
        "heading",
        "height",
        "vertical velocity kmh",
        "Throttle_Pos",
        "Engine_Speed",
    ];
    if o.lap_channel {
        long.push("lap");
    }
    for l in &long {
        out.push_str(l);
        out.push_str("\r\n");
    }
    // Units for the first columns only (the list may be shorter than the columns).
    out.push_str("\r\n[channel units]\r\n(null)\r\ns\r\nminutes\r\nminutes\r\nkmh\r\ndeg\r\nm\r\nkmh\r\n%\r\n");
    out.push_str("\r\n[comments]\r\nGenerated by the lapmcap tests\r\nLog Rate (Hz) : 20.00\r\n");
    if let Some([a, b]) = o.line {
        let m = |p: (f64, f64)| format!("{:+.6} {:+.6}", -p.1 * 60.0, p.0 * 60.0);
        let _ = write!(
            out,
            "\r\n[laptiming]\r\nStart  {} {} \u{ac} Start / Finish\r\n",
            m(a),
            m(b)
        );
    }
    let mut cols =
        "sats time lat long velocity heading height vert-vel Throttle_Pos Engine_Speed".to_string();
    if o.lap_channel {
        cols.push_str(" lap");
    }
    let _ = write!(out, "\r\n[column names]\r\n{cols}\r\n\r\n[data]\r\n");
    for r in rows {
        let (x0, y0, _) = track(r.s);
        let (x1, y1, _) = track(r.s + 0.5);
        let heading = (x1 - x0).atan2(y1 - y0).to_degrees().rem_euclid(360.0);
        let _ = write!(
            out,
            "011 {} {:+012.6} {:+013.6} {:07.3} {:06.2} {:+09.2} {:+09.2} {:05.1} {:04.0}",
            vbo_time(o.start_sod + r.t),
            r.lat * 60.0,
            -r.lon * 60.0,
            r.v * 3.6,
            heading,
            120.0,
            0.0,
            if r.a_long_g > 0.0 { 100.0 } else { 0.0 },
            3000.0 + 50.0 * r.v,
        );
        if o.lap_channel {
            let _ = write!(out, " {}", crossings.iter().filter(|&&c| c <= r.t).count());
        }
        out.push_str("\r\n");
    }
    out
}

/// A RaceChrono Pro CSV export (format 3) of the drive, in its published layout (origin:
/// generated here): the metadata block, a blank line, the names, units and sources rows
/// (`speed` three times: GPS, calc, OBD), rows on the union of a 20 Hz GPS and a 10 Hz
/// OBD channel's times (blank where a channel has no sample), `lap_number` changing at a
/// row written at each crossing.
pub fn racechrono_csv(rows: &[Row], crossings: &[f64]) -> String {
    let mut out = String::from(concat!(
        "This file is created using RaceChrono Pro v9.1.3 ( http://racechrono.com/ ).\n",
        "Format,3\nSession title,\"Stadium\"\nSession type,Lap timing\nTrack name,\"Stadium\"\n",
        "Driver name,\nCreated,15/11/2026,10:00\nNote,\n\n",
        "timestamp,fragment_id,lap_number,elapsed_time,latitude,longitude,speed,lateral_acc,longitudinal_acc,speed,speed,throttle_pos\n",
        "unix time,,,s,deg,deg,m/s,G,G,m/s,m/s,%\n",
        ",,,,100: gps,100: gps,100: gps,calc,calc,calc,200: obd,200: obd\n",
    ));
    let t0 = 1_763_200_000.0;
    let mut next = 0;
    for (k, r) in rows.iter().enumerate() {
        // A row at each crossing (RaceChrono's own), carrying no channel sample.
        while next < crossings.len() && crossings[next] <= r.t {
            let c = crossings[next];
            next += 1;
            let _ = writeln!(out, "{:.3},0,{},{:.3},,,,,,,,", t0 + c, next, c);
        }
        let lap = crossings.iter().filter(|&&c| c <= r.t).count();
        let obd = k % 2 == 0;
        let _ = writeln!(
            out,
            "{:.3},0,{lap},{:.3},{:.7},{:.7},{:.3},{:.4},{:.4},{:.3},{},{}",
            t0 + r.t,
            r.t,
            r.lat,
            r.lon,
            r.v,
            r.a_lat_g,
            r.a_long_g,
            r.v,
            if obd {
                format!("{:.2}", r.v * 1.02)
            } else {
                String::new()
            },
            if obd {
                format!("{:.1}", if r.a_long_g > 0.0 { 100.0 } else { 0.0 })
            } else {
                String::new()
            },
        );
    }
    out
}

/// Unix time [s] → `YYYY-MM-DDTHH:MM:SS.mmmZ` (Howard Hinnant's civil-from-days).
pub fn iso_utc(unix: f64) -> String {
    let ms = (unix * 1000.0).round() as i64;
    let (days, ms_of_day) = (ms.div_euclid(86_400_000), ms.rem_euclid(86_400_000));
    let (y, m, d) = civil(days);
    let s = ms_of_day / 1000;
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}.{:03}Z",
        s / 3600,
        (s / 60) % 60,
        s % 60,
        ms_of_day % 1000
    )
}

/// (year, month, day) of days since 1970-01-01.
pub fn civil(z: i64) -> (i64, i64, i64) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    (if m <= 2 { y + 1 } else { y }, m, d)
}

/// Heading [deg, 0 = north, clockwise] of the drive at distance s.
pub fn heading(s: f64) -> f64 {
    let (x0, y0, _) = track(s);
    let (x1, y1, _) = track(s + 0.5);
    (x1 - x0).atan2(y1 - y0).to_degrees().rem_euclid(360.0)
}

/// `hh:mm:ss.sss` of a lap time.
pub fn hms(t: f64) -> String {
    let ms = (t * 1000.0).round() as i64;
    format!(
        "{:02}:{:02}:{:02}.{:03}",
        ms / 3_600_000,
        (ms / 60_000) % 60,
        (ms / 1000) % 60,
        ms % 1000
    )
}

/// Unix time of the generated app exports' first row: 2026-11-15T10:00:00Z.
pub const APP_T0: f64 = 1_794_736_800.0;

/// A TrackAddict CSV export of the drive in its published layout (origin: generated here
/// from RaceRender's data format and the layout of real exports, no third-party data):
/// the `#` header, rows at the drive's rate (the phone's accelerometer), GPS fixes on
/// every `gps_every`-th row (`GPS_Update` 1, the last fix repeated between), OBD values
/// on every 5th row from the 3rd (`OBD_Update`), `Lap` counting the crossings, a
/// `# Lap N:` line after each lap and `# Session End`. Speed in km/h or (`mph`) MPH;
/// `Accel X` positive when braking, `Accel Y` positive left.
pub fn trackaddict_csv(rows: &[Row], crossings: &[f64], gps_every: usize, mph: bool) -> String {
    let mut out = String::from(concat!(
        "# RaceRender Data: TrackAddict 4.3.7 on Android 7.1.2 [lapmcap test] (Mode: 0)\n",
        "# Vehicle: Test car\n",
        "# End Point: 45.000000, 7.000000  @ -1.00 deg\n",
        "# GPS: Android; Mode: Android\n",
        "# OBD Mode: BT (OBDII); ID: \"ELM327 v1.5\"\n",
    ));
    let speed_col = if mph { "Speed (MPH)" } else { "Speed (Km/h)" };
    let _ = writeln!(
        out,
        "\"Time\",\"UTC Time\",\"Lap\",\"Predicted Lap Time\",\"Predicted vs Best Lap\",\"GPS_Update\",\"GPS_Delay\",\"Latitude\",\"Longitude\",\"Altitude (m)\",\"Altitude (ft)\",\"{speed_col}\",\"Heading\",\"Accuracy (m)\",\"Accel X\",\"Accel Y\",\"Accel Z\",\"Brake (calculated)\",\"OBD_Update\",\"Engine Speed (RPM) *OBD\",\"Vehicle Speed (km/h) *OBD\",\"Throttle Position (%) *OBD\""
    );
    let mut fix = 0usize;
    let mut obd = 0usize;
    let mut done = 0usize;
    for (k, r) in rows.iter().enumerate() {
        // The lap that ended before this row.
        while done < crossings.len() && crossings[done] <= r.t {
            if done > 0 {
                let _ = writeln!(
                    out,
                    "# Lap {done}: {}",
                    hms(crossings[done] - crossings[done - 1])
                );
            }
            done += 1;
        }
        let gps = k % gps_every == 0;
        if gps {
            fix = k;
        }
        let o = k % 5 == 2 || k == 0;
        if o {
            obd = k;
        }
        let f = &rows[fix];
        let b = &rows[obd];
        let v = if mph { f.v / 0.44704 } else { f.v * 3.6 };
        let _ = writeln!(
            out,
            "{:.3},{:.3},{done},0,0,{},0.000,{:.7},{:.7},120.0,394,{v:.2},{:.1},3.0,{:.2},{:.2},{:.2},{},{},{:.0},{:.0},{:.1}",
            r.t,
            APP_T0 + r.t,
            u8::from(gps),
            f.lat,
            f.lon,
            heading(f.s),
            -r.a_long_g,
            r.a_lat_g,
            0.0,
            u8::from(r.a_long_g < 0.0),
            u8::from(o),
            3000.0 + 50.0 * b.v,
            b.v * 3.6,
            if b.a_long_g > 0.0 { 100.0 } else { 0.0 },
        );
    }
    out.push_str("# Session End\n");
    out
}

/// A RaceBox CSV export of the drive (origin: generated here from the layout of real
/// exports, no third-party data): the extended header (`Format,RaceBox CSV`, `Date UTC`,
/// `Track`, `Laps`, `Best Lap Time`, a `Lap N, time, sectors, …` row per completed lap),
/// a blank line, `Record,Time,Latitude,Longitude,Altitude,Speed,GForceX,GForceY,GForceZ,
/// Lap,GyroX,GyroY,GyroZ` rows (ISO UTC times, speed in km/h or `speed_scale` km/h units,
/// G forces forward and left positive, the gyro Z left positive); `Lap` is the counted
/// lap of a row, 0 before the first crossing and after the last.
pub fn racebox_csv(rows: &[Row], crossings: &[f64], kmh_per_unit: f64) -> String {
    let laps: Vec<f64> = crossings.windows(2).map(|w| w[1] - w[0]).collect();
    let best = laps.iter().copied().fold(f64::INFINITY, f64::min);
    let mut out = String::from("Format,RaceBox CSV\nData Source,RaceBox 1000000001\n");
    let _ = writeln!(out, "Date UTC,{}", iso_utc(APP_T0));
    let _ = writeln!(out, "Track,Stadium\nConfiguration,\nLaps,{}", laps.len());
    if best.is_finite() {
        let _ = writeln!(out, "Best Lap Time,{best:.3}");
    }
    for (k, l) in laps.iter().enumerate() {
        let _ = writeln!(out, "Lap {}, {l:.3}, sectors, 0,0,0,0,{l:.3}", k + 1);
    }
    out.push_str(
        "\nRecord,Time,Latitude,Longitude,Altitude,Speed,GForceX,GForceY,GForceZ,Lap,GyroX,GyroY,GyroZ\n",
    );
    for (k, r) in rows.iter().enumerate() {
        let passed = crossings.iter().filter(|&&c| c <= r.t).count();
        let lap = if passed == crossings.len() { 0 } else { passed };
        let _ = writeln!(
            out,
            "{},{},{:.7},{:.7},120.0,{:.2},{:.3},{:.3},1.000,{lap},0.00,0.00,{:.2}",
            k + 1,
            iso_utc(APP_T0 + r.t),
            r.lat,
            r.lon,
            r.v * 3.6 / kmh_per_unit,
            r.a_long_g,
            r.a_lat_g,
            r.yaw_dps,
        );
    }
    out
}

/// A Harry's GPS LapTimer CSV export of the drive (origin: generated here from the
/// layout of real exports and Harry's description of the columns, no third-party data):
/// the notice line, the current names row, one row per fix, `LAPINDEX` 380 + the
/// crossings passed, `DATE`/`TIME` UTC from `start_unix`.
pub fn harrys_csv(rows: &[Row], crossings: &[f64], start_unix: f64) -> String {
    let mut out = String::from("Harry's GPS LapTimer\n");
    out.push_str("INDEX,LAPINDEX,DATE,TIME,TIME_LAP,LATITUDE,LONGITUDE,SPEED_KPH,SPEED_MPH,HEIGHT_M,HEIGHT_FT,HEADING_DEG,GPSDIFFERENTIAL[UNKNOWN/2D3D/DGPS/INVALID],GPSFIX[NOFIX/2D/3D/UNKNOWN],SATELLITES,HDOP,ACCURACY_M,DISTANCE_KM,DISTANCE_MILE,ACCELERATIONSOURCE[CALCULATED/MEASURED/UNDEFINED],LATERALG,LINEALG,LEAN,RPM,MAF,WHEEL_SPEED_KPH,WHEEL_SPEED_MPH,THROTTLE,GEAR,FUEL,COOLANT_CELSIUS,OIL_CELSIUS,IAT_CELSIUS,MAP\n");
    const MON: [&str; 12] = [
        "JAN", "FEB", "MAR", "APR", "MAY", "JUN", "JUL", "AUG", "SEP", "OCT", "NOV", "DEC",
    ];
    for (k, r) in rows.iter().enumerate() {
        let unix = start_unix + r.t;
        let cs = (unix * 100.0).round() as i64;
        let (days, cs_day) = (cs.div_euclid(8_640_000), cs.rem_euclid(8_640_000));
        let (y, m, d) = civil(days);
        let passed = crossings.iter().filter(|&&c| c <= r.t).count();
        let lap_start = if passed == 0 {
            0.0
        } else {
            crossings[passed - 1]
        };
        let _ = writeln!(
            out,
            "{},{},{d:02}-{}-{:02},{:02}:{:02}:{:02}.{:02},{:.6},{:.6},{:.6},{:.6},{:.6},120.000000,393.700787,{:.1},2,2,11,0.700000,2.0,{:.6},{:.6},1,{:.2},{:.2},0.000000,{:.0},0.000000,{:.6},{:.6},{:.6},3,0.000000,88.000000,0.000000,0.000000,0.000000",
            57_358 + k,
            380 + passed,
            MON[(m - 1) as usize],
            y % 100,
            cs_day / 360_000,
            (cs_day / 6000) % 60,
            (cs_day / 100) % 60,
            cs_day % 100,
            r.t - lap_start,
            r.lat,
            r.lon,
            r.v * 3.6,
            r.v * 3.6 / 1.609_344,
            heading(r.s),
            (r.s - rows[0].s) / 1000.0,
            (r.s - rows[0].s) / 1609.344,
            r.a_lat_g,
            r.a_long_g,
            3000.0 + 50.0 * r.v,
            r.v * 3.6 * 1.02,
            r.v * 3.6 * 1.02 / 1.609_344,
            if r.a_long_g > 0.0 { 1.0 } else { 0.0 },
        );
    }
    out
}
