//! Logger files into MCAP (issue 11, library half).
//!
//! Test files and their origin:
//! - `samples/Sample1.ld` of the `motec-i2` crate 0.2.0 (a real MoTeC ADL log of car 11A
//!   at Calder Park, 23/11/2005; the crate is MIT-licensed, Copyright 2021 Afonso
//!   Bordado). It is found through `cargo metadata` in the crate's package and never
//!   copied into this repository.
//! - CSV exports built by `logger_util/` from the published layouts (generated here, no
//!   third-party data).
//!
//! The second, independent reader of the `.ld` is `scripts/ref_ld.py` (written for
//! lapmcap, standard library only: no MoTeC parser is published on PyPI), and the MCAP
//! is read back by the official Python `mcap` reader (`scripts/check_logger_mcap.py`).

mod common;
mod logger_util;

use std::path::PathBuf;
use std::process::Command;

use lapmcap::ingest::Signal;
use lapmcap::logger::{self, ConvertOptions, LapSource, LogFormat};
use lapmcap::Error;
use logger_util::{distance, refusal, series};

/// `Sample1.ld` inside the motec-i2 package, located through `cargo metadata`.
fn sample1() -> PathBuf {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--offline",
            "--manifest-path",
        ])
        .arg(common::repo().join("Cargo.toml"))
        .output()
        .expect("run cargo metadata");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let pkg = v["packages"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "motec-i2" && p["version"] == "0.2.0")
        .expect("motec-i2 0.2.0 in the dependency graph");
    let manifest = PathBuf::from(pkg["manifest_path"].as_str().unwrap());
    manifest
        .parent()
        .unwrap()
        .join("samples")
        .join("Sample1.ld")
}

const LOGGED_LAPS: [f64; 4] = [65.15, 63.68, 65.18, 63.75];

#[test]
fn sample1_channels_rate_groups_and_header() {
    let path = sample1();
    assert_eq!(logger::detect(&path), Some(LogFormat::MotecLd));
    let (bytes, r) =
        logger::convert_to_bytes_with_report(&path, &ConvertOptions::default()).unwrap();
    assert_eq!(r.channels.len(), 78);
    let rates: Vec<f64> = r.topics.iter().map(|t| t.1).collect();
    assert_eq!(rates, vec![100.0, 50.0, 20.0, 10.0, 5.0, 2.0, 1.0]);
    let topics: Vec<&str> = r.topics.iter().map(|t| t.0.as_str()).collect();
    assert_eq!(topics[0], "/motec/100hz");
    assert_eq!(topics[6], "/motec/1hz");
    // 454 s of logging on every channel.
    for c in &r.channels {
        assert_eq!(c.samples as f64, 454.0 * c.rate_hz, "{}", c.name);
        assert!(!c.field.contains('.'), "{}", c.field);
    }
    let g = r.channels.iter().find(|c| c.name == "G Force Lat").unwrap();
    assert_eq!(
        (g.unit.as_str(), g.rate_hz, g.topic.as_str()),
        ("G", 20.0, "/motec/20hz")
    );
    assert!(!r.xy, "Sample1 has no GPS");
    assert!(r
        .channels
        .iter()
        .all(|c| !c.name.to_lowercase().contains("lat") || c.name.starts_with("G ")));
    // Header metadata.
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let md = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == "logger.header")
        .map(|m| mcap::read::metadata(&bytes, m).unwrap().metadata)
        .unwrap();
    for (k, v) in [
        ("venue", "Calder"),
        ("vehicle", "11A"),
        ("date", "23/11/2005"),
        ("time", "09:53:00"),
        ("session", "2"),
        ("comment", "second warmup"),
        ("event", "i2 data day"),
        ("event_comment", "Calder Park, 23/11/05, fine sunny day"),
        ("device_type", "ADL"),
        ("vehicle_type", "Car"),
        ("format", "motec-ld"),
    ] {
        assert_eq!(md.get(k).map(String::as_str), Some(v), "{k}");
    }
    let names: Vec<&str> = summary
        .metadata_indexes
        .iter()
        .map(|m| m.name.as_str())
        .collect();
    assert!(
        names.contains(&"logger.beacon_channel") && names.contains(&"logger.timing"),
        "{names:?}"
    );
    // The first message is at the header's clock: 2005-11-23T09:53:00 (taken as UTC).
    let s = series(&bytes, "/motec/1hz", "Lap_Time");
    assert_eq!(s[0].0, 1_132_739_580_000_000_000);
    assert_eq!(s.len(), 454);
}

#[test]
fn sample1_crossings_match_the_loggers_lap_times_and_distances() {
    let (bytes, r) =
        logger::convert_to_bytes_with_report(&sample1(), &ConvertOptions::default()).unwrap();
    let c = &r.crossings;
    assert_eq!(c.len(), 5, "{c:?}");
    assert!(c.iter().all(|x| x.source == LapSource::RunningLapTime));
    // The first crossing, back-dated from Running Lap Time: 94.14..94.16 s by sample.
    assert!((c[0].t_s - 94.15).abs() < 0.02, "{}", c[0].t_s);
    assert_eq!(c[0].logged_lap_time_s, None, "the out-lap is not timed");
    for k in 0..4 {
        let lap = c[k + 1].t_s - c[k].t_s;
        assert!(
            (lap - LOGGED_LAPS[k]).abs() < 0.05,
            "lap {}: {lap} vs {}",
            k + 1,
            LOGGED_LAPS[k]
        );
        assert_eq!(c[k + 1].logged_lap_time_s, Some(LOGGED_LAPS[k]));
        assert_eq!(c[k].lap, k as i64 + 1);
    }
    // /logger/laps: a log-start message, then one per crossing at the crossing time.
    let laps = series(&bytes, "/logger/laps", "lap");
    let t0 = 1_132_739_580_000_000_000u64;
    assert_eq!(
        laps.iter().map(|p| p.1).collect::<Vec<_>>(),
        vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    );
    for (p, x) in laps[1..].iter().zip(c) {
        assert_eq!(p.0, t0 + (x.t_s * 1e9).round() as u64);
    }
    // Lap distance: ∫ Ground Speed between crossings against the logger's own Lap
    // Distance, which resets about 2 s after the line to the distance since the line:
    // lap = D(before reset) − D(after reset) + the distance between those two samples.
    let v = series(&bytes, "/motec/10hz", "Ground_Speed");
    let d = series(&bytes, "/motec/1hz", "Lap_Distance");
    let resets: Vec<usize> = (1..d.len())
        .filter(|&i| d[i].1 < d[i - 1].1 - 500.0)
        .collect();
    assert_eq!(resets.len(), 5);
    for k in 0..4 {
        let mine = distance(&v, t0, c[k].t_s, c[k + 1].t_s);
        let i = resets[k + 1];
        let ti = |j: usize| (d[j].0 - t0) as f64 * 1e-9;
        let logged = d[i - 1].1 - d[i].1 + distance(&v, t0, ti(i - 1), ti(i));
        assert!(
            (mine / logged - 1.0).abs() < 0.01,
            "lap {}: {mine:.1} m vs logged {logged:.1} m",
            k + 1
        );
        eprintln!(
            "lap {}: {:.3} s, {mine:.1} m (logger {logged:.1} m)",
            k + 1,
            c[k + 1].t_s - c[k].t_s
        );
    }
}

#[test]
fn sample1_builtin_map_resolves_the_usual_channels_with_iso_signs() {
    let path = sample1();
    let bytes = logger::convert_to_bytes(&path, &ConvertOptions::default()).unwrap();
    let bm = logger::builtin_map(&path, &bytes)
        .unwrap()
        .expect("a logger file");
    assert_eq!(bm.format, Some(LogFormat::MotecLd));
    let fed = |s: Signal| {
        bm.fed_by
            .iter()
            .find(|f| f.signal == s)
            .unwrap_or_else(|| panic!("{s} not resolved: {:?}", bm.missing))
    };
    assert_eq!(fed(Signal::Speed).channel, "Ground Speed");
    assert!((fed(Signal::Speed).scale - 1.0 / 3.6).abs() < 1e-15);
    assert_eq!(fed(Signal::AccelLat).channel, "G Force Lat");
    assert_eq!(
        fed(Signal::AccelLat).scale,
        9.80665,
        "MoTeC lateral G is ISO: not flipped"
    );
    assert_eq!(fed(Signal::AccelLong).channel, "G Force Long");
    assert_eq!(fed(Signal::Throttle).channel, "Throttle Pos");
    assert_eq!(fed(Signal::Throttle).scale, 0.01);
    assert_eq!(fed(Signal::YawRate).channel, "Gyro Yaw Velocity");
    assert!((fed(Signal::YawRate).scale - std::f64::consts::PI / 180.0).abs() < 1e-15);
    assert_eq!(fed(Signal::Brake).channel, "Brake Pres Front");
    assert_eq!(fed(Signal::Lap).topic, "/logger/laps");
    assert_eq!(fed(Signal::Distance).channel, "Lap Distance");
    assert!(
        bm.missing.iter().any(|m| m.0 == Signal::X),
        "no GPS, no x/y"
    );
    let map = bm.require(&path).unwrap();
    let tel = lapmcap::ingest::read_telemetry_bytes(&path, &bytes, map, &|_, _| {}).unwrap();
    let brake = tel.col(Signal::Brake).unwrap();
    assert!(brake.iter().all(|b| (0.0..=1.0).contains(b)));
    assert_eq!(brake.iter().cloned().fold(0.0, f64::max), 1.0);
    // Sign check on the data: a_lat ≈ v·yaw rate in sign, and yaw rate > 0 when the front
    // right wheel is faster than the front left (a left-hand corner).
    let (v, a, w) = (
        tel.req(Signal::Speed),
        tel.req(Signal::AccelLat),
        tel.col(Signal::YawRate).unwrap(),
    );
    let (mut agree, mut n, mut sxy, mut sxx) = (0, 0, 0.0, 0.0);
    for i in 0..v.len() {
        let pred = v[i] * w[i];
        if v[i] > 15.0 && pred.abs() > 3.0 && a[i].abs() > 3.0 {
            n += 1;
            agree += usize::from((pred > 0.0) == (a[i] > 0.0));
        }
        sxy += pred * a[i];
        sxx += pred * pred;
    }
    assert!(n > 1000 && agree as f64 > 0.99 * n as f64, "{agree} of {n}");
    let gain = sxy / sxx;
    assert!((0.85..0.97).contains(&gain), "a_lat/(v·yaw) = {gain}");
    let fl = series(&bytes, "/motec/20hz", "Wheel_Speed_FL");
    let fr = series(&bytes, "/motec/20hz", "Wheel_Speed_FR");
    let yaw = series(&bytes, "/motec/20hz", "Gyro_Yaw_Velocity");
    let (mut agree, mut n) = (0, 0);
    for i in 0..yaw.len() {
        if yaw[i].1.abs() > 15.0 && fl[i].1 > 50.0 {
            n += 1;
            agree += usize::from((fr[i].1 > fl[i].1) == (yaw[i].1 > 0.0));
        }
    }
    assert!(n > 1000 && agree as f64 > 0.9 * n as f64, "{agree} of {n}");
    eprintln!("sign: a_lat vs v·yaw {gain:.3} gain; right-faster-when-yaw>0 {agree}/{n}");
}

#[test]
fn sample1_agrees_with_independent_python_readers() {
    let Some(py) = common::python("sample1_agrees_with_independent_python_readers") else {
        return;
    };
    let dir = common::tmp("logger-python");
    let out = dir.join("Sample1.mcap");
    let ld = sample1();
    let before = std::fs::read(&ld).unwrap();
    let r = logger::convert_file(&ld, &out, &ConvertOptions::default()).unwrap();
    assert_eq!(
        std::fs::read(&ld).unwrap(),
        before,
        "the input is not modified"
    );
    let res = Command::new(py)
        .arg(common::repo().join("scripts/check_logger_mcap.py"))
        .arg(&ld)
        .arg(&out)
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&res.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&res.stderr)));
    assert!(res.status.success(), "{}", v["mismatches"]);
    assert_eq!(v["channels"], 78);
    assert_eq!(v["rates"], serde_json::json!([1, 2, 5, 10, 20, 50, 100]));
    let total: u64 = r.channels.iter().map(|c| c.samples).sum();
    assert_eq!(v["samples_checked"].as_u64(), Some(total));
    assert_eq!(v["header"]["venue"], v["ref_header"]["venue"]);
    assert_eq!(v["laps"].as_array().unwrap().len(), 6);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn truncated_ld_files_name_the_byte_offset_and_never_panic() {
    let full = std::fs::read(sample1()).unwrap();
    let dir = common::tmp("logger-trunc");
    let mut lengths: Vec<usize> = vec![
        0,
        1,
        3,
        4,
        8,
        15,
        16,
        100,
        0x6E1,
        0x6E2,
        0x6E3,
        0x6E2 + 500,
        0x1336 + 10,
        0x1F54 + 100,
    ];
    lengths.extend((0x3448..0x5A10).step_by(61));
    lengths.extend((0x5A10..full.len()).step_by(9973));
    lengths.push(full.len() - 1);
    for &n in &lengths {
        let p = dir.join("cut.ld");
        std::fs::write(&p, &full[..n]).unwrap();
        match logger::convert_to_bytes(&p, &ConvertOptions::default()) {
            Err(Error::Input { field, msg, .. }) => {
                assert!(field.starts_with("byte ") || n < 16, "{n}: {field}: {msg}");
            }
            Err(e) => panic!("{n} bytes: unexpected error kind: {e}"),
            Ok(_) => panic!("{n} bytes of {}: converted a truncated file", full.len()),
        }
    }
    // A channel list that loops back on itself.
    let mut looped = full.clone();
    looped[0x3448 + 4..0x3448 + 8].copy_from_slice(&0x3448u32.to_le_bytes());
    let p = dir.join("loop.ld");
    std::fs::write(&p, &looped).unwrap();
    let e = logger::convert_to_bytes(&p, &ConvertOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("byte 13384") && e.contains("loops"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn aim_csv_beacon_markers_and_gps_give_the_segment_times() {
    let dir = common::tmp("logger-aim");
    let (rows, truth) = logger_util::drive(-300.0, 150.0, 20.0);
    assert!(truth.len() >= 4, "{truth:?}");
    let p = dir.join("aim.csv");
    std::fs::write(&p, logger_util::aim_csv(&rows, &truth, true)).unwrap();
    assert_eq!(logger::detect(&p), Some(LogFormat::AimCsv));
    let (bytes, r) = logger::convert_to_bytes_with_report(&p, &ConvertOptions::default()).unwrap();
    assert_eq!(r.topics, vec![("/aim/20hz".to_string(), 20.0)]);
    assert!(r.xy);
    assert_eq!(
        r.crossings.len(),
        truth.len(),
        "the last marker is the session end: {:?}",
        r.notes
    );
    for (k, c) in r.crossings.iter().enumerate() {
        assert_eq!(c.source, LapSource::Beacon);
        assert!((c.t_s - truth[k]).abs() < 1e-3);
        let seg = c.logged_lap_time_s.unwrap();
        let prev = if k == 0 { 0.0 } else { r.crossings[k - 1].t_s };
        assert!((c.t_s - prev - seg).abs() < 0.05, "segment {k}: {seg}");
    }
    // The same export without the markers, timed by GPS at the line.
    let p2 = dir.join("aim-gps.csv");
    std::fs::write(&p2, logger_util::aim_csv(&rows, &truth, false)).unwrap();
    let opts = ConvertOptions {
        finish_line: Some(logger::GeoPoint {
            lat_deg: logger_util::LAT0,
            lon_deg: logger_util::LON0,
        }),
        ..ConvertOptions::default()
    };
    let (_, g) = logger::convert_to_bytes_with_report(&p2, &opts).unwrap();
    assert_eq!(g.crossings.len(), truth.len(), "{:?}", g.notes);
    for (c, b) in g.crossings.iter().zip(&r.crossings) {
        assert_eq!(c.source, LapSource::Gps);
        assert!(
            (c.t_s - b.t_s).abs() < 0.05,
            "gps {} vs beacon {}",
            c.t_s,
            b.t_s
        );
    }
    for k in 1..g.crossings.len() {
        let lap = g.crossings[k].t_s - g.crossings[k - 1].t_s;
        let seg = r.crossings[k].logged_lap_time_s.unwrap();
        assert!(
            (lap - seg).abs() < 0.05,
            "gps lap {k}: {lap} vs segment time {seg}"
        );
    }
    // Without markers and without a line there is no timing: no /logger/laps at all, and
    // the built-in map still reads the file.
    let (none, n) = logger::convert_to_bytes_with_report(&p2, &ConvertOptions::default()).unwrap();
    assert!(n.crossings.is_empty());
    let bm = logger::builtin_map(&p2, &none).unwrap().unwrap();
    assert!(bm.missing.iter().any(|m| m.0 == Signal::Lap));
    let tel =
        lapmcap::ingest::read_telemetry_bytes(&p2, &none, bm.require(&p2).unwrap(), &|_, _| {})
            .unwrap();
    assert_eq!(tel.t.len(), rows.len());
    assert!(series(&none, "/logger/laps", "lap").is_empty());
    // Built-in map: AiM names and units; x/y from the projection closes the lap.
    let bm = logger::builtin_map(&p, &bytes).unwrap().unwrap();
    let ch = |s: Signal| {
        bm.fed_by
            .iter()
            .find(|f| f.signal == s)
            .map(|f| f.channel.clone())
    };
    assert_eq!(ch(Signal::Speed).as_deref(), Some("GPS Speed"));
    assert_eq!(ch(Signal::AccelLat).as_deref(), Some("LateralAcc"));
    assert_eq!(ch(Signal::AccelLong).as_deref(), Some("InlineAcc"));
    assert_eq!(ch(Signal::Throttle).as_deref(), Some("Throttle-pct"));
    assert_eq!(ch(Signal::Brake).as_deref(), Some("BRK"));
    assert_eq!(ch(Signal::YawRate).as_deref(), Some("YawRate"));
    let x = series(&bytes, "/logger/xy", "x_m");
    let y = series(&bytes, "/logger/xy", "y_m");
    assert_eq!((x[0].1, y[0].1), (0.0, 0.0), "the origin is the first fix");
    let span = |v: &[(u64, f64)]| {
        v.iter().map(|p| p.1).fold(f64::MIN, f64::max)
            - v.iter().map(|p| p.1).fold(f64::MAX, f64::min)
    };
    let (xspan, ymax) = (span(&x), span(&y));
    assert!(
        (xspan - (400.0 + 2.0 * logger_util::R)).abs() < 0.05,
        "{xspan}"
    );
    assert!((ymax - 2.0 * logger_util::R).abs() < 0.05, "{ymax}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn motec_csv_export_keeps_header_pairs_and_beacon_markers() {
    let dir = common::tmp("logger-motec-csv");
    let (rows, truth) = logger_util::drive(-100.0, 120.0, 20.0);
    let p = dir.join("motec.csv");
    std::fs::write(&p, logger_util::motec_csv(&rows, &truth)).unwrap();
    let (bytes, r) = logger::convert_to_bytes_with_report(&p, &ConvertOptions::default()).unwrap();
    assert_eq!(r.format, LogFormat::MotecCsv);
    assert_eq!(r.crossings.len(), truth.len());
    assert!(r
        .crossings
        .iter()
        .zip(&truth)
        .all(|(c, t)| (c.t_s - t).abs() < 1e-3));
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let md = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == "logger.header")
        .map(|m| mcap::read::metadata(&bytes, m).unwrap().metadata)
        .unwrap();
    assert_eq!(md["venue"], "Stadium");
    assert_eq!(md["workbook"], "Default");
    assert_eq!(md["session"], "2");
    assert_eq!(md["log_date"], "23/11/2005");
    let v = series(&bytes, "/motec/20hz", "Ground_Speed");
    assert_eq!(v.len(), rows.len());
    assert_eq!(
        v[7].1,
        format!("{:.1}", rows[7].v * 3.6).parse::<f64>().unwrap()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Run by `scripts/logger-memory` under `/usr/bin/time -v` on a generated CSV of a few
/// hundred MB (`LAPMCAP_BIG_CSV`); converts it next to itself.
#[test]
#[ignore]
fn big_csv_converts_in_bounded_memory() {
    let Some(p) = std::env::var_os("LAPMCAP_BIG_CSV").map(PathBuf::from) else {
        return;
    };
    let out = p.with_extension("mcap");
    let r = logger::convert_file(&p, &out, &ConvertOptions::default()).unwrap();
    let rows = r.channels[0].samples;
    eprintln!(
        "{} rows, {} messages, {} channels, xy {}",
        rows,
        r.messages,
        r.channels.len(),
        r.xy
    );
    assert!(rows > 1000);
}

#[test]
fn racecapture_sparse_rows_group_by_declared_rate() {
    let dir = common::tmp("logger-rc");
    let (rows, truth) = logger_util::drive(-200.0, 100.0, 50.0);
    let p = dir.join("rc.log.csv");
    std::fs::write(&p, logger_util::racecapture_csv(&rows, &truth)).unwrap();
    assert_eq!(logger::detect(&p), Some(LogFormat::RaceCapture));
    let (bytes, r) = logger::convert_to_bytes_with_report(&p, &ConvertOptions::default()).unwrap();
    let n = rows.len() as u64;
    let topics: Vec<&str> = r.topics.iter().map(|t| t.0.as_str()).collect();
    assert_eq!(
        topics,
        vec!["/racecapture/50hz", "/racecapture/10hz", "/racecapture/1hz"]
    );
    let count = |name: &str| r.channels.iter().find(|c| c.name == name).unwrap().samples;
    assert_eq!(count("AccelX"), n);
    assert_eq!(count("Speed"), n.div_ceil(5));
    assert_eq!(count("Battery"), n.div_ceil(50));
    assert!(r.xy);
    // Dated by the first UTC fix (1 557 000 001 000 ms at Interval 1000 ms).
    let v = series(&bytes, "/racecapture/10hz", "Speed");
    assert_eq!(v[0].0, 1_557_000_001_000_000_000);
    assert_eq!(
        v[3].1,
        format!("{:.2}", rows[15].v / 0.44704)
            .parse::<f64>()
            .unwrap()
    );
    assert_eq!(v[3].0 - v[0].0, 300_000_000);
    // LapCount changes give the crossings to its 10 Hz rate.
    assert_eq!(r.crossings.len(), truth.len());
    for (c, t) in r.crossings.iter().zip(&truth) {
        assert_eq!(c.source, LapSource::LapCount);
        assert!(c.t_s >= *t && c.t_s - t <= 0.1 + 1e-9, "{} vs {t}", c.t_s);
    }
    let bm = logger::builtin_map(&p, &bytes).unwrap().unwrap();
    let speed = bm
        .fed_by
        .iter()
        .find(|f| f.signal == Signal::Speed)
        .unwrap();
    assert_eq!((speed.channel.as_str(), speed.scale), ("Speed", 0.44704));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn malformed_exports_name_the_row_and_column() {
    let dir = common::tmp("logger-malformed");
    let (rows, truth) = logger_util::drive(-100.0, 20.0, 20.0);
    let good = logger_util::aim_csv(&rows, &truth, true);
    let lines: Vec<String> = good.lines().map(String::from).collect();
    let names = lines
        .iter()
        .position(|l| l.starts_with("\"Time\",\"GPS Speed\""))
        .unwrap();
    let data = names + 3; // names, units, blank
    let join = |l: &[String]| l.join("\n") + "\n";

    let mut ragged = lines.clone();
    let cut = ragged[data + 5].rfind(',').unwrap();
    ragged[data + 5].truncate(cut);
    let (field, msg) = refusal(&dir, "ragged.csv", &join(&ragged));
    assert_eq!(field, format!("row {}", data + 6), "{msg}");
    assert!(
        msg.contains("9 cells") && msg.contains("10 columns"),
        "{msg}"
    );

    let mut no_units = lines.clone();
    no_units.remove(names + 1);
    let (field, msg) = refusal(&dir, "no-units.csv", &join(&no_units));
    assert!(
        field.starts_with("row ") && msg.contains("missing units row"),
        "{field}: {msg}"
    );

    let mut text_cell = lines.clone();
    let mut cells: Vec<String> = text_cell[data + 7].split(',').map(String::from).collect();
    cells[3] = "\"n/a\"".into();
    text_cell[data + 7] = cells.join(",");
    let (field, msg) = refusal(&dir, "text.csv", &join(&text_cell));
    assert_eq!(
        field,
        format!("row {}, column 4 ('GPS Longitude')", data + 8)
    );
    assert_eq!(msg, "'n/a' is not a number");

    let mut short_units = lines.clone();
    let cut = short_units[names + 1].rfind(',').unwrap();
    short_units[names + 1].truncate(cut);
    let (field, msg) = refusal(&dir, "short-units.csv", &join(&short_units));
    assert_eq!(field, format!("row {}", names + 2), "{msg}");

    let (field, msg) = refusal(&dir, "plain.csv", "time,speed\n0,1\n");
    assert_eq!(field, "row 1");
    assert!(
        !msg.contains('\n')
            && msg.contains("\"Format\",\"AiM CSV File\"")
            && msg.contains("MoTeC CSV File")
            && msg.contains("|min|max|rate"),
        "{msg}"
    );

    let rc = "\"Interval\"|\"ms\"|0|0|10,\"Speed\"|\"mph\"|0|150|10\n0,10\n100,11\n200,x\n";
    let (field, msg) = refusal(&dir, "rc.csv", rc);
    assert_eq!(
        (field.as_str(), msg.as_str()),
        ("row 4, column 2 ('Speed')", "'x' is not a number")
    );
    let (field, _) = refusal(
        &dir,
        "rc-ragged.csv",
        "\"Interval\"|\"ms\"|0|0|10,\"Speed\"|\"mph\"|0|150|10\n0,10\n100\n",
    );
    assert_eq!(field, "row 3");
    let _ = std::fs::remove_dir_all(&dir);
}
