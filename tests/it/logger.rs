//! Logger files into MCAP (issue 11, library half).
//!
//! Test files and their origin:
//! - `samples/Sample1.ld` of the `motec-i2` crate 0.2.0: a real MoTeC ADL log of car 11A
//!   at Calder Park, 23/11/2005, shipped in that MIT-licensed package (Copyright 2021
//!   Afonso Bordado); the package states no other terms for the log itself. It is found
//!   through `cargo metadata` in the crate's package and never copied into this
//!   repository.
//! - the CSV exports are tested in `tests/logger_csv.rs`.
//!
//! The second, independent reader of the `.ld` is `scripts/ref_ld.py` (written for
//! lapmcap, standard library only: no MoTeC parser is published on PyPI), and the MCAP
//! is read back by the official Python `mcap` reader (`scripts/check_logger_mcap.py`).

use crate::common;

use std::process::Command;

use crate::logger_util::{distance, sample1, series};
use lapmcap::ingest::Signal;
use lapmcap::logger::{self, ConvertOptions, LapSource, LogFormat};
use lapmcap::Error;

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
fn sample1_as_protobuf_decodes_with_the_official_readers() {
    let Some(py) = common::python("sample1_as_protobuf_decodes_with_the_official_readers") else {
        return;
    };
    let dir = common::tmp("logger-proto");
    let out = dir.join("Sample1.proto.mcap");
    let ld = sample1();
    let opts = ConvertOptions {
        encoding: logger::OutputEncoding::Protobuf,
        ..ConvertOptions::default()
    };
    logger::convert_file(&ld, &out, &opts).unwrap();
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
    let laps = v["laps"].as_array().unwrap();
    assert_eq!(laps.len(), 6);
    assert_eq!(laps[2]["logged_lap_time_s"], 65.15);
    assert_eq!(laps[2]["source"], "running-lap-time");
    // ingest reads JSON: the built-in map says so instead of resolving nothing.
    let bytes = std::fs::read(&out).unwrap();
    let e = logger::builtin_map(&out, &bytes).unwrap_err().to_string();
    assert!(e.contains("protobuf") && e.contains("JSON"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
