//! The MCAP that racing stacks write (issue 10): the ROS 2 (CDR) and Foxglove-protobuf
//! fixtures — written by the official Python writers from the samples of
//! `fixtures/oval.mcap` — give the lap table of their canonical twin; laps without a lap
//! counter are timed from the x/y path and a 1 Hz counter is refined on it; units and
//! signs declared wrongly in a map are refused with the fix; a corrupt payload is an
//! exit-2 error naming the channel and the byte offset.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use lapmcap::ingest::map::StartLine;
use lapmcap::ingest::ChannelMap;
use lapmcap::lap::{LapTable, TimingSource};
use lapmcap::sim::{self, SimOptions, SimTrack};
use lapmcap::study::{Input, NoProgress, Study, StudyOptions};
use lapmcap::vehicle::Vehicle;

use crate::common;

fn fixture(name: &str) -> PathBuf {
    common::repo().join("fixtures").join(name)
}

fn map(name: &str) -> Option<(ChannelMap, String)> {
    let p = common::repo().join("fixtures/maps").join(name);
    Some((ChannelMap::from_file(&p).unwrap(), name.to_string()))
}

fn study(path: &Path, map: Option<(ChannelMap, String)>, lap: Option<i64>) -> Study {
    let opts = StudyOptions {
        map,
        lap,
        ..StudyOptions::default()
    };
    Study::run(&Input::open(path).unwrap(), &opts, &NoProgress).unwrap()
}

fn rms(a: &[f64], b: &[f64]) -> f64 {
    (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
}

fn agree(a: &LapTable, b: &LapTable) -> f64 {
    let same = a
        .grip_limited
        .iter()
        .zip(&b.grip_limited)
        .filter(|(x, y)| x == y)
        .count();
    same as f64 / a.n() as f64
}

/// The circuit's start/finish line (the simulator's tracks start at the origin heading
/// +x), as `fixtures/maps/ros2.toml` and `protobuf.toml` give it.
const LINE: StartLine = StartLine {
    x_m: 0.0,
    y_m: 0.0,
    heading_deg: 0.0,
    half_width_m: 30.0,
};

#[test]
fn ros2_and_protobuf_laps_match_their_canonical_twin() {
    // The twin read with the same start/finish line, so all three laps are cut at the
    // same place (a line placed from the counter alone moves by up to a sample).
    let canonical = ChannelMap {
        start_line: Some(LINE),
        ..ChannelMap::canonical()
    };
    let twin = study(
        &fixture("oval.mcap"),
        Some((canonical, "canonical".into())),
        Some(1),
    );
    let (t0, p0) = (&twin.table, twin.optimal.as_ref().unwrap().p1.lap_time_s);
    for (file, m) in [
        ("oval-ros2.mcap", "ros2.toml"),
        ("oval-protobuf.mcap", "protobuf.toml"),
    ] {
        let s = study(&fixture(file), map(m), Some(1));
        let t = &s.table;
        let p1 = s.optimal.as_ref().unwrap().p1.lap_time_s;
        let dlen = (t.lap_length_m / t0.lap_length_m - 1.0).abs();
        let dt = (t.clock_time_s - t0.clock_time_s).abs();
        let dv = rms(&t.v_mps, &t0.v_mps);
        let gl = agree(t, t0);
        let dp1 = (p1 / p0 - 1.0).abs();
        println!(
            "{file}: timing {:?}; length {:.3} vs {:.3} m ({:.4} %), clock {:.4} vs {:.4} s, RMS Δv {dv:.4} m/s, \
             GL flags equal on {:.2} % of {} nodes, P1 {p1:.4} vs {p0:.4} s ({:.4} %)",
            s.session.timing.source,
            t.lap_length_m,
            t0.lap_length_m,
            100.0 * dlen,
            t.clock_time_s,
            t0.clock_time_s,
            100.0 * gl,
            t.n(),
            100.0 * dp1
        );
        assert_eq!(t.n(), t0.n(), "{file}: same grid");
        assert!(dlen < 5e-4, "{file}: length within 0.05 %");
        assert!(dt < 0.01, "{file}: lap time within 0.01 s");
        assert!(dv < 0.05, "{file}: RMS Δv < 0.05 m/s");
        assert!(
            gl >= 0.99,
            "{file}: grip-limited flags equal on ≥ 99 % of nodes"
        );
        assert!(dp1 < 5e-4, "{file}: P1 within 0.05 %");
    }
}

/// A simulated oval session written as MCAP through the official `mcap` writer: the
/// canonical telemetry without its lap and distance fields on `/vehicle/telemetry`, and,
/// when `counter_hz` is given, a lap counter on `/timing/counter` at that rate that
/// changes `latency_s` after each crossing (as MoTeC's 1 Hz `Lap Number` does).
fn session_file(
    dir: &Path,
    name: &str,
    counter_hz: Option<f64>,
    latency_s: f64,
) -> (PathBuf, sim::Session) {
    let track = SimTrack::load(&fixture("tracks/oval.toml")).unwrap();
    let opts = SimOptions {
        laps: 3,
        seed: 5,
        ..SimOptions::default()
    };
    let session = sim::simulate(&track, &Vehicle::f1_hybrid(), &opts).unwrap();
    let path = dir.join(name);
    let file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
    let mut w = mcap::WriteOptions::new().create(file).unwrap();
    let md = BTreeMap::new();
    let tel = w.add_channel(0, "/vehicle/telemetry", "json", &md).unwrap();
    let cnt = w.add_channel(0, "/timing/counter", "json", &md).unwrap();
    let ns = |t: f64| sim::write::T0_NS + (t * 1e9).round() as u64;
    let put = |w: &mut mcap::Writer<_>, ch: u16, seq: u32, t: f64, body: String| {
        let h = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: seq,
            log_time: ns(t),
            publish_time: ns(t),
        };
        w.write_to_known_channel(&h, body.as_bytes()).unwrap();
    };
    for (i, s) in session.samples.iter().enumerate() {
        let body = format!(
            r#"{{"speed_mps":{},"accel_long_mps2":{},"accel_lat_mps2":{},"throttle":{},"brake":{},"yaw_rate_radps":{},"x_m":{},"y_m":{}}}"#,
            s.speed_mps,
            s.accel_long_mps2,
            s.accel_lat_mps2,
            s.throttle,
            s.brake,
            s.yaw_rate_radps,
            s.x_m,
            s.y_m
        );
        put(&mut w, tel, i as u32, s.t_s, body);
    }
    if let Some(hz) = counter_hz {
        let end = session.samples.last().unwrap().t_s;
        let lap_at = |t: f64| {
            session
                .crossings
                .iter()
                .rfind(|c| c.0 + latency_s <= t)
                .map_or(0, |c| c.1)
        };
        let mut k = 0;
        // The counter's clock does not start on a crossing.
        let mut t = 0.37 / hz;
        while t <= end {
            put(
                &mut w,
                cnt,
                k,
                t,
                format!(r#"{{"lap_number":{}}}"#, lap_at(t)),
            );
            k += 1;
            t += 1.0 / hz;
        }
    }
    w.finish().unwrap();
    (path, session)
}

fn map_file(dir: &Path, lap_topic: bool, line: bool) -> PathBuf {
    let mut s = String::new();
    for (sig, field) in [
        ("speed", "speed_mps"),
        ("accel_long", "accel_long_mps2"),
        ("accel_lat", "accel_lat_mps2"),
        ("throttle", "throttle"),
        ("brake", "brake"),
        ("yaw_rate", "yaw_rate_radps"),
        ("x", "x_m"),
        ("y", "y_m"),
    ] {
        s.push_str(&format!(
            "[{sig}]\ntopic = \"/vehicle/telemetry\"\nfield = \"{field}\"\n"
        ));
    }
    if lap_topic {
        s.push_str("[lap]\ntopic = \"/timing/counter\"\nfield = \"lap_number\"\n");
    }
    if line {
        s.push_str("[start_line]\nx_m = 0.0\ny_m = 0.0\nheading_deg = 0.0\n");
    }
    let p = dir.join(format!("map-{lap_topic}-{line}.toml"));
    std::fs::write(&p, s).unwrap();
    p
}

/// The lap times a study found, against the simulator's truth.
fn lap_time_errors(path: &Path, map: &Path, truth: &sim::Session) -> (TimingSource, Vec<f64>) {
    let m = Some((ChannelMap::from_file(map).unwrap(), "map".to_string()));
    let input = Input::open(path).unwrap();
    let choice = input.map(m.as_ref()).unwrap();
    let s =
        lapmcap::study::Session::from_bytes(path, input.bytes(), &choice.map, &|_, _| {}).unwrap();
    let mut errs = Vec::new();
    for l in s.laps.iter().filter(|l| l.complete) {
        let t = truth
            .truth
            .laps
            .iter()
            .find(|t| t.number == l.number)
            .and_then(|t| t.lap_time_s)
            .unwrap_or_else(|| panic!("lap {} has no true time", l.number));
        errs.push(l.time_s - t);
    }
    (s.timing.source, errs)
}

#[test]
fn laps_from_xy_crossings_and_a_1hz_counter_match_the_true_lap_times() {
    let dir = common::tmp("layouts_timing");
    // No lap counter: the x/y path crossing the given line.
    let (plain, truth) = session_file(&dir, "plain.mcap", None, 0.0);
    let (src, e) = lap_time_errors(&plain, &map_file(&dir, false, true), &truth);
    println!("x/y line: {src:?}, lap time errors {e:?}");
    assert_eq!(src, TimingSource::Xy);
    assert_eq!(e.len(), 3, "three flying laps");
    assert!(e.iter().all(|x| x.abs() < 0.02), "{e:?}");
    // A 1 Hz counter that changes 2.3 s after each crossing: each crossing found on the
    // path near its change, never quantised to the counter's second.
    let (slow, truth) = session_file(&dir, "counter.mcap", Some(1.0), 2.3);
    let (src, e) = lap_time_errors(&slow, &map_file(&dir, true, true), &truth);
    println!("1 Hz counter and the line: {src:?}, lap time errors {e:?}");
    assert_eq!(src, TimingSource::CounterXy);
    assert_eq!(e.len(), 3);
    assert!(e.iter().all(|x| x.abs() < 0.02), "{e:?}");
    // Without the line, laps are timed where the car was at the first change, and the
    // report says so.
    let m = Some((
        ChannelMap::from_file(&map_file(&dir, true, false)).unwrap(),
        "map".to_string(),
    ));
    let s = study(&slow, m, None);
    println!("1 Hz counter, no line: {:?}", s.warnings);
    assert!(s.warnings.iter().any(|w| w.contains("[start_line]")));
}

fn run(args: &[&str]) -> (Option<i32>, String) {
    let o = Command::new(common::bin()).args(args).output().unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

#[test]
fn wrong_units_and_signs_are_refused_with_the_fix() {
    let dir = common::tmp("layouts_refusals");
    let split = std::fs::read_to_string(common::repo().join("fixtures/maps/split.toml")).unwrap();
    let input = fixture("oval-split.mcap");
    let cases = [
        (
            "flipped",
            split.replace(
                "field = \"linear_acceleration.y\"",
                "field = \"linear_acceleration.y\"\nscale = -1.0",
            ),
            "[accel_lat]",
            "scale = 1 in [accel_lat]",
        ),
        (
            "kmh",
            split.replace("scale = 0.2777777777777778", ""),
            "[speed]",
            "unit = \"km/h\" in [speed]",
        ),
        (
            "g",
            split
                .replace(
                    "field = \"linear_acceleration.x\"",
                    "field = \"linear_acceleration.x\"\nscale = 0.10197162129779283",
                )
                .replace(
                    "field = \"linear_acceleration.y\"",
                    "field = \"linear_acceleration.y\"\nscale = 0.10197162129779283",
                ),
            "[accel_long]",
            "unit = \"g\"",
        ),
    ];
    for (name, text, entry, fix) in cases {
        let m = dir.join(format!("{name}.toml"));
        std::fs::write(&m, text).unwrap();
        let out = dir.join(name);
        let (code, err) = run(&[
            "ingest",
            input.to_str().unwrap(),
            "--map",
            m.to_str().unwrap(),
            "--out-dir",
            out.to_str().unwrap(),
            "--no-solve",
            "--quiet",
        ]);
        println!("{name}: {err}");
        assert_eq!(code, Some(1), "{name}: refused as a failed check");
        assert_eq!(err.lines().count(), 1, "{name}: one line");
        assert!(err.contains(entry) && err.contains(fix), "{name}: {err}");
        assert!(
            !out.join("oval-split.summary.json").exists(),
            "{name}: no output"
        );
        // --accept-warnings goes past the check (the wrong data may then fail later).
        let (code, err) = run(&[
            "ingest",
            input.to_str().unwrap(),
            "--map",
            m.to_str().unwrap(),
            "--out-dir",
            out.to_str().unwrap(),
            "--no-solve",
            "--quiet",
            "--accept-warnings",
        ]);
        assert!(
            code != Some(1) && !err.contains("check failed"),
            "{name}: {err}"
        );
    }
}

#[test]
fn a_corrupt_cdr_payload_names_the_channel_and_the_byte_offset() {
    let dir = common::tmp("layouts_corrupt");
    let data = std::fs::read(fixture("oval-ros2.mcap")).unwrap();
    let bad = dir.join("bad-ros2.mcap");
    let file = std::io::BufWriter::new(std::fs::File::create(&bad).unwrap());
    let mut w = mcap::WriteOptions::new().create(file).unwrap();
    let mut cut = false;
    for m in mcap::MessageStream::new(&data).unwrap() {
        let m = m.unwrap();
        let mut payload = m.data.to_vec();
        if m.channel.topic == "/imu/data" && !cut {
            // Truncate one IMU message inside its angular velocity.
            payload.truncate(100);
            cut = true;
        }
        w.write(&mcap::Message {
            channel: m.channel.clone(),
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
            data: payload.into(),
        })
        .unwrap();
    }
    w.finish().unwrap();
    drop(w);
    assert!(cut);
    let (code, err) = run(&[
        "ingest",
        bad.to_str().unwrap(),
        "--map",
        common::repo()
            .join("fixtures/maps/ros2.toml")
            .to_str()
            .unwrap(),
        "--out-dir",
        dir.to_str().unwrap(),
        "--quiet",
    ]);
    println!("{err}");
    assert_eq!(code, Some(2));
    assert_eq!(err.lines().count(), 1);
    assert!(
        err.contains("bad-ros2.mcap") && err.contains("/imu/data") && err.contains("byte"),
        "{err}"
    );
}
