//! RaceChrono Pro CSV exports (format 3, issue 20): the real Tianma export of
//! `../shared/data/real` (read in place, never copied; see its README) keeps every
//! channel with its unit and source (the three `speed` columns told apart by source), and
//! its `lap_number` gives lap 13 at the logger's 75.934 s through `convert`, `inspect` and
//! `ingest`; a generated export (the layout, no third-party data) groups channels by
//! their own rates, and a malformed one is refused naming the row and column.

use std::path::Path;
use std::process::Command;

use crate::common;
use crate::logger_util::{self, refusal, series};
use lapmcap::ingest::Signal;
use lapmcap::logger::{self, ConvertOptions, LapSource, LogFormat};

const REAL: &str = "killme2008-racechrono-tianma-lap13.csv";

/// The real export and the logger's lap 13 time from `laps.json`.
fn real(shared: &Path) -> (std::path::PathBuf, f64, f64) {
    let dir = shared.join("data").join("real");
    let laps: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("laps.json")).unwrap()).unwrap();
    let e = &laps[REAL];
    (
        dir.join(REAL),
        e["logger_lap_times_s"][0].as_f64().unwrap(),
        e["tolerance_s"].as_f64().unwrap(),
    )
}

/// Needs `../shared`: run by `shared_data` (one test per shared data set).
pub fn real_export_keeps_channels_units_sources_and_lap_13(shared: &Path) {
    let (p, lap13, tol) = real(shared);
    assert_eq!(logger::detect(&p), Some(LogFormat::RaceChrono));
    let (bytes, r) = logger::convert_to_bytes_with_report(&p, &ConvertOptions::default()).unwrap();
    assert_eq!(r.format, LogFormat::RaceChrono);
    // 26 columns, the time axis (timestamp) taken out.
    assert_eq!(r.channels.len(), 25, "{:?}", r.channels);
    let ch = |n: &str| {
        r.channels
            .iter()
            .find(|c| c.name == n)
            .unwrap_or_else(|| panic!("no channel {n}: {:?}", r.channels))
    };
    for (n, u) in [
        ("speed (gps)", "m/s"),
        ("speed (calc)", "m/s"),
        ("speed (obd)", "m/s"),
        ("device_update_rate (gps)", "Hz"),
        ("device_update_rate (calc)", "Hz"),
        ("lateral_acc", "G"),
        ("longitudinal_acc", "G"),
        ("latitude", "deg"),
        ("throttle_pos", "%"),
        ("rpm", "rpm"),
        ("lap_number", ""),
        ("elapsed_time", "s"),
    ] {
        assert_eq!(ch(n).unit, u, "{n}");
        assert_eq!(
            ch(n).samples,
            6488 - 170,
            "{n}: one sample per distinct time"
        );
    }
    // The schema keeps the name, unit and source.
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let schema = summary
        .channels
        .values()
        .find(|c| c.topic == ch("speed (obd)").topic)
        .and_then(|c| c.schema.clone())
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
    let obd = &v["properties"][&ch("speed (obd)").field];
    assert_eq!(obd["title"], "speed (obd)");
    assert_eq!(obd["unit"], "m/s");
    assert!(
        obd["description"].as_str().unwrap().contains("200: obd"),
        "{obd}"
    );
    assert!(r.xy, "latitude/longitude reach /logger/xy");
    // The logger's lap numbering: 12 at the start, 13 and 14 begin at their rows.
    assert_eq!(r.crossings.len(), 2, "{:?}", r.notes);
    assert!(r.crossings.iter().all(|c| c.source == LapSource::LapNumber));
    assert_eq!((r.crossings[0].lap, r.crossings[1].lap), (13, 14));
    let t13 = r.crossings[1].t_s - r.crossings[0].t_s;
    assert!((t13 - lap13).abs() < tol, "lap 13: {t13} s vs {lap13} s");
    let laps = series(&bytes, "/logger/laps", "lap");
    assert_eq!(
        laps.iter().map(|l| l.1).collect::<Vec<_>>(),
        vec![12.0, 13.0, 14.0]
    );
    // Dated by the Unix timestamp of the first row (1767151198.443).
    let start = 1_767_151_198_443_000_000i128;
    assert!((laps[0].0 as i128 - start).abs() < 1_000, "{}", laps[0].0);
    // The built-in map: GPS speed first, the calculated accelerations, the throttle.
    let bm = logger::builtin_map(&p, &bytes).unwrap().unwrap();
    let fed = |s: Signal| bm.fed_by.iter().find(|f| f.signal == s).unwrap();
    assert_eq!(fed(Signal::Speed).channel, "speed (gps)");
    assert_eq!(fed(Signal::Speed).scale, 1.0);
    assert_eq!(fed(Signal::AccelLat).channel, "lateral_acc");
    assert!(fed(Signal::AccelLat).note.contains("from GPS"));
    assert!(fed(Signal::AccelLat).note.contains("not flipped"));
    assert!((fed(Signal::AccelLat).scale - 9.80665).abs() < 1e-9);
    assert_eq!(fed(Signal::AccelLong).channel, "longitudinal_acc");
    assert_eq!(fed(Signal::Throttle).channel, "throttle_pos");
    bm.require(&p).unwrap();
}

/// Needs `../shared`: run by `shared_data` (one test per shared data set).
pub fn real_export_inspect_lists_lap_13_complete(shared: &Path) {
    let (p, lap13, tol) = real(shared);
    let o = Command::new(common::bin())
        .args(["inspect", p.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let laps = v["telemetry"]["laps"].as_array().unwrap();
    let l13 = laps
        .iter()
        .find(|l| l["number"] == 13)
        .unwrap_or_else(|| panic!("no lap 13: {laps:?}"));
    assert_eq!(l13["complete"], true, "{l13}");
    let t = l13["time_s"].as_f64().unwrap();
    assert!(
        (t - lap13).abs() < tol,
        "inspect lap 13: {t} s vs {lap13} s"
    );
    let ch = v["converted"]["channels"].as_array().unwrap();
    assert!(ch.iter().any(|c| c["name"] == "speed (obd)"));
}

#[test]
fn generated_export_groups_channels_by_their_own_rates() {
    let dir = common::tmp("logger-racechrono");
    let (rows, truth) = logger_util::drive(-100.0, 70.0, 20.0);
    let p = dir.join("rc3.csv");
    std::fs::write(&p, logger_util::racechrono_csv(&rows, &truth)).unwrap();
    assert_eq!(logger::detect(&p), Some(LogFormat::RaceChrono));
    let (_, r) = logger::convert_to_bytes_with_report(&p, &ConvertOptions::default()).unwrap();
    let rate = |n: &str| r.channels.iter().find(|c| c.name == n).unwrap().rate_hz;
    assert_eq!(rate("speed (gps)"), 20.0);
    assert_eq!(rate("speed (obd)"), 10.0);
    assert_eq!(rate("lap_number"), 20.0);
    let topics: Vec<&str> = r.topics.iter().map(|t| t.0.as_str()).collect();
    assert_eq!(topics, vec!["/racechrono/20hz", "/racechrono/10hz"]);
    assert_eq!(r.crossings.len(), truth.len());
    for (c, t) in r.crossings.iter().zip(&truth) {
        assert!((c.t_s - t).abs() < 2e-3, "{} vs {t}", c.t_s);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_channel_without_a_sample_is_not_mapped() {
    // A phone without the sensor leaves lateral_acc blank on every row: the built-in map
    // must not feed accel_lat from it (ingest then derives a_lat from the GPS path).
    let dir = common::tmp("logger-racechrono-blank");
    let (rows, truth) = logger_util::drive(-100.0, 70.0, 20.0);
    let good = logger_util::racechrono_csv(&rows, &truth);
    // The export with `lateral_acc` (column 8) rewritten on the data rows (after the 12
    // lines of metadata and header) that `rows` picks.
    let lateral = |cell: &str, rows: &dyn Fn(&[&str]) -> bool| -> String {
        let lines: Vec<String> = good
            .lines()
            .enumerate()
            .map(|(i, l)| {
                let mut cells: Vec<&str> = l.split(',').collect();
                if i >= 12 && rows(&cells) {
                    cells[7] = cell;
                }
                cells.join(",")
            })
            .collect();
        lines.join("\n") + "\n"
    };
    let p = dir.join("blank.csv");
    std::fs::write(&p, lateral("", &|_| true)).unwrap();
    let (bytes, _) = logger::convert_to_bytes_with_report(&p, &ConvertOptions::default()).unwrap();
    let bm = logger::builtin_map(&p, &bytes).unwrap().unwrap();
    assert!(bm.fed_by.iter().all(|f| f.signal != Signal::AccelLat));
    let why = &bm
        .missing
        .iter()
        .find(|m| m.0 == Signal::AccelLat)
        .unwrap()
        .1;
    assert!(
        why.ends_with("('lateral_acc' in the file without a sample)"),
        "{why}"
    );
    // Nor one that reads one value throughout (a dead sensor, or a converter that fills a
    // column it has no sensor for, as a real SpeedAngle log brought into VBOX did).
    // (The rows written at the crossings carry no channel sample, and stay so.)
    let p = dir.join("zero.csv");
    std::fs::write(&p, lateral("0.0000", &|cells| !cells[4].is_empty())).unwrap();
    let (bytes, _) = logger::convert_to_bytes_with_report(&p, &ConvertOptions::default()).unwrap();
    let bm = logger::builtin_map(&p, &bytes).unwrap().unwrap();
    assert!(bm.fed_by.iter().all(|f| f.signal != Signal::AccelLat));
    let why = &bm
        .missing
        .iter()
        .find(|m| m.0 == Signal::AccelLat)
        .unwrap()
        .1;
    assert!(
        why.contains("('lateral_acc' reads 0 on all ")
            && why.ends_with(
                " samples: a dead or disconnected sensor, or a column written without one)"
            ),
        "{why}"
    );
    let tel =
        lapmcap::ingest::read_telemetry_bytes(&p, &bytes, bm.require(&p).unwrap(), &|_, _| {})
            .unwrap();
    assert!(
        tel.derived.iter().any(|d| d.signal == Signal::AccelLat),
        "a_lat derived from the GPS path"
    );
    // The same export with the column filled maps it.
    let p = dir.join("good.csv");
    std::fs::write(&p, &good).unwrap();
    let (bytes, _) = logger::convert_to_bytes_with_report(&p, &ConvertOptions::default()).unwrap();
    let bm = logger::builtin_map(&p, &bytes).unwrap().unwrap();
    assert!(bm.fed_by.iter().any(|f| f.signal == Signal::AccelLat));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn malformed_export_names_the_row_and_column() {
    let dir = common::tmp("logger-racechrono-bad");
    let (rows, truth) = logger_util::drive(-50.0, 10.0, 20.0);
    let good = logger_util::racechrono_csv(&rows, &truth);
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    // Line 16 (the 4th data row): its latitude (column 5) is text.
    let mut cells: Vec<String> = lines[15].split(',').map(String::from).collect();
    cells[4] = "north".into();
    lines[15] = cells.join(",");
    let (field, msg) = refusal(&dir, "bad.csv", &(lines.join("\n") + "\n"));
    assert_eq!(field, "row 16, column 5 ('latitude')");
    assert_eq!(msg, "'north' is not a number");
    // Format 2 is refused by name.
    let (field, msg) = refusal(&dir, "v2.csv", &good.replace("Format,3", "Format,2"));
    assert_eq!(field, "row 2, column 2");
    assert!(msg.contains("format 3"), "{msg}");
    // Without the sources row.
    let mut no_src: Vec<String> = good.lines().map(String::from).collect();
    no_src.remove(11);
    let (field, msg) = refusal(&dir, "nosrc.csv", &(no_src.join("\n") + "\n"));
    assert_eq!(field, "row 12", "{msg}");
    assert!(msg.contains("missing sources row"), "{msg}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// An export of a filled table at 20 Hz whose GPS fixes come every `1 / gps_hz` s, as
/// RaceChrono writes one: positions joined in a line between the fixes and speed held,
/// `device_update_rate` stating the GPS's rate, the accelerations its `calc` ones.
fn filled_export(rows: &[logger_util::Row], crossings: &[f64], gps_hz: f64) -> String {
    use std::fmt::Write;
    let mut out = String::from(concat!(
        "This file is created using RaceChrono Pro v9.1.3 ( http://racechrono.com/ ).\n",
        "Format,3\nSession title,\"Stadium\"\nSession type,Lap timing\nTrack name,\"Stadium\"\n",
        "Driver name,\nCreated,15/11/2026,10:00\nNote,\n\n",
        "timestamp,fragment_id,lap_number,elapsed_time,latitude,longitude,speed,device_update_rate,lateral_acc,longitudinal_acc,throttle_pos\n",
        "unix time,,,s,deg,deg,m/s,Hz,G,G,%\n",
        ",,,,100: gps,100: gps,100: gps,100: gps,calc,calc,200: obd\n",
    ));
    let t0 = 1_763_200_000.0;
    let every = (20.0 / gps_hz).round() as usize;
    for (k, r) in rows.iter().enumerate() {
        let fix = k - k % every;
        let next = (fix + every).min(rows.len() - 1);
        let w = if next > fix {
            (k - fix) as f64 / (next - fix) as f64
        } else {
            0.0
        };
        let (a, b) = (&rows[fix], &rows[next]);
        let lap = crossings.iter().filter(|&&c| c <= r.t).count();
        let _ = writeln!(
            out,
            "{:.3},0,{lap},{:.3},{:.7},{:.7},{:.3},{gps_hz:.1},{:.4},{:.4},{:.1}",
            t0 + r.t,
            r.t,
            a.lat + w * (b.lat - a.lat),
            a.lon + w * (b.lon - a.lon),
            a.v,
            r.a_lat_g,
            r.a_long_g,
            if r.a_long_g > 0.0 { 100.0 } else { 0.0 },
        );
    }
    out
}

#[test]
fn a_gps_of_one_fix_a_second_is_said_and_gives_no_curvature() {
    // A phone's 1 Hz GPS in a filled export: the converter says so from the file's own
    // device_update_rate, the calculated accelerations are known to come from that GPS,
    // and ingest refuses a curvature rebuilt from fixes 30–45 m apart, with the rate.
    let dir = common::tmp("logger-racechrono-1hz");
    let (rows, truth) = logger_util::drive(-100.0, 140.0, 20.0);
    let p = dir.join("phone.csv");
    std::fs::write(&p, filled_export(&rows, &truth, 1.0)).unwrap();
    let (bytes, r) = logger::convert_to_bytes_with_report(&p, &ConvertOptions::default()).unwrap();
    assert!(
        r.notes
            .iter()
            .any(|n| n.starts_with("the GPS updates at 1 Hz (its device_update_rate)")),
        "{:?}",
        r.notes
    );
    let bm = logger::builtin_map(&p, &bytes).unwrap().unwrap();
    let map = bm.require(&p).unwrap();
    assert_eq!(map.gps_update_hz, Some(1.0));
    // The header keeps it for any map that reads the converted file.
    assert_eq!(logger::stated_gps_rate(&bytes), Some(1.0));
    assert!(map.signals[&Signal::AccelLat].from_gps);
    assert!(map.signals[&Signal::AccelLong].from_gps);
    let o = Command::new(common::bin())
        .args(["inspect", p.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.lines()
            .any(|l| l.starts_with("gps      1.00 Hz (as the logger states it): too slow")),
        "{text}"
    );
    let out = dir.join("out");
    let o = Command::new(common::bin())
        .args([
            "ingest",
            p.to_str().unwrap(),
            "--no-solve",
            "--quiet",
            "--out-dir",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("the GPS updates at 1.00 Hz (as the logger states it)")
            && err.contains("too far apart to rebuild the corners")
            && err.contains("the lap needs a GPS of 2 Hz or more"),
        "{err}"
    );
    assert!(
        !out.join("phone.lapmcap.mcap").exists(),
        "no output of a refused lap"
    );
    // The same export at 20 Hz passes that check (its generated drive accelerates and
    // brakes too gently for a plausible r±: accepted, every finding is then a warning).
    let p = dir.join("gps20.csv");
    std::fs::write(&p, filled_export(&rows, &truth, 20.0)).unwrap();
    let (_, r) = logger::convert_to_bytes_with_report(&p, &ConvertOptions::default()).unwrap();
    assert!(
        r.notes.iter().all(|n| !n.contains("the GPS updates at")),
        "{:?}",
        r.notes
    );
    let o = Command::new(common::bin())
        .args(["ingest", p.to_str().unwrap(), "--no-solve", "--quiet"])
        .args(["--accept-warnings", "--vehicle"])
        .arg(common::repo().join("fixtures/vehicles/simple-gt.toml"))
        .arg("--out-dir")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("the GPS updates at"), "{err}");
    assert!(out.join("gps20.lapmcap.mcap").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_accelerometers_lateral_acc_beside_the_calculated_one_is_no_gps_channel() {
    // A phone with an accelerometer: RaceChrono writes `lateral_acc` twice, its own
    // calculation from the GPS (`calc`) and the sensor's (`acc`); the converter titles
    // them `lateral_acc (calc)` and `lateral_acc (acc)`. Only the calculation is the GPS's.
    let dir = common::tmp("logger-racechrono-acc");
    let (rows, truth) = logger_util::drive(-100.0, 140.0, 20.0);
    let text = filled_export(&rows, &truth, 20.0);
    // The export with a second lateral_acc from the accelerometer, reading `sensor` of the
    // calculation's value (its column 8 from 0).
    let with_sensor = |sensor: &dyn Fn(&str) -> String| -> String {
        let mut lines: Vec<String> = Vec::new();
        for (i, l) in text.lines().enumerate() {
            // The generated export's column names, units and sources (its lines 9-11 from 0).
            lines.push(match i {
                9 => format!("{l},lateral_acc"),
                10 => format!("{l},G"),
                11 => format!("{l},100: acc"),
                _ if i > 11 => format!("{l},{}", sensor(l.split(',').nth(8).unwrap_or(""))),
                _ => l.to_string(),
            });
        }
        lines.join("\n") + "\n"
    };
    let lateral = |name: &str, csv: String| {
        let p = dir.join(name);
        std::fs::write(&p, csv).unwrap();
        let (bytes, _) =
            logger::convert_to_bytes_with_report(&p, &ConvertOptions::default()).unwrap();
        let bm = logger::builtin_map(&p, &bytes).unwrap().unwrap();
        bm.require(&p).unwrap().signals[&Signal::AccelLat].clone()
    };
    // The sensor is mapped, and it is not taken for a channel computed from the GPS.
    let lat = lateral("acc.csv", with_sensor(&|a| a.to_string()));
    assert_eq!(lat.field, "lateral_acc_acc", "{lat:?}");
    assert!(!lat.from_gps, "{lat:?}");
    // With the sensor dead (one value throughout), the calculation is mapped, titled with
    // its source, and known to be the GPS's.
    let lat = lateral("dead.csv", with_sensor(&|_| "0.0000".to_string()));
    assert_eq!(lat.field, "lateral_acc_calc", "{lat:?}");
    assert!(lat.from_gps, "{lat:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
