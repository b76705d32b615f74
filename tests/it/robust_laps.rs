//! Plausibility before physics (issue 14): each case of the issue, built from a simulated
//! session (`lapmcap::sim`, the GP circuit, canonical layout) with one edit, run through
//! `lapmcap ingest`, with its expected exit code and message:
//! - lap 1 cut by a spurious crossing 300 m in: the two pieces are one lap again (exit 0,
//!   a warning), not a 4951 m "flying lap";
//! - a dead throttle sensor: the lap is refused (exit 1) naming the map entry;
//! - a 20 s stop inside the studied lap: refused (exit 1), accepted with
//!   `--accept-warnings` (exit 0, a warning);
//! - a 2 s telemetry gap: the lap is refused and the next-fastest clean lap studied
//!   (exit 0, a warning); a 0.3 s gap is interpolated and reported;
//! - 50 samples stamped 1 s early: re-stamped (exit 0, a warning), the lap times as
//!   without the fault;
//! - an infeasible 1 MJ fuel target names the fuel target first (exit 3).

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;

use lapmcap::sim::{self, write::Layout, SimOptions, SimTrack};
use lapmcap::vehicle::Vehicle;

const T0: u64 = 1_700_000_000_000_000_000;

/// The simulated GP session (out-lap, laps 1 and 2, in-lap) as (log time, JSON) messages,
/// with its channel and schema.
struct Base {
    msgs: Vec<(u64, serde_json::Value)>,
    schema: (String, String, Vec<u8>),
    topic: String,
}

fn base() -> &'static Base {
    static B: std::sync::OnceLock<Base> = std::sync::OnceLock::new();
    B.get_or_init(|| {
        let track =
            SimTrack::load(&common::repo().join("fixtures/tracks/lapmcap-gp.toml")).unwrap();
        let session = sim::simulate(&track, &Vehicle::f1_hybrid(), &SimOptions::default()).unwrap();
        let dir = common::tmp("robust-laps-base");
        let p = dir.join("base.mcap");
        sim::write::write_mcap(&p, &session, Layout::Canonical, T0).unwrap();
        let data = std::fs::read(&p).unwrap();
        let mut msgs = Vec::new();
        let mut schema = None;
        let mut topic = String::new();
        for m in mcap::MessageStream::new(&data).unwrap() {
            let m = m.unwrap();
            if schema.is_none() {
                let s = m.channel.schema.as_ref().unwrap();
                schema = Some((s.name.clone(), s.encoding.clone(), s.data.to_vec()));
                topic = m.channel.topic.clone();
            }
            msgs.push((m.log_time, serde_json::from_slice(&m.data).unwrap()));
        }
        Base {
            msgs,
            schema: schema.unwrap(),
            topic,
        }
    })
}

/// Writes `msgs` (in this order: file order) as a canonical MCAP.
fn write(path: &Path, msgs: &[(u64, serde_json::Value)]) {
    let b = base();
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new().create(f).unwrap();
    let sid = w.add_schema(&b.schema.0, &b.schema.1, &b.schema.2).unwrap();
    let cid = w
        .add_channel(sid, &b.topic, "json", &Default::default())
        .unwrap();
    for (k, (t, v)) in msgs.iter().enumerate() {
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: cid,
                sequence: k as u32,
                log_time: *t,
                publish_time: *t,
            },
            &serde_json::to_vec(v).unwrap(),
        )
        .unwrap();
    }
    w.finish().unwrap();
}

/// Index range of the messages of lap `n`.
fn lap_range(msgs: &[(u64, serde_json::Value)], n: i64) -> std::ops::Range<usize> {
    let a = msgs.iter().position(|m| m.1["lap"] == n).unwrap();
    let b = msgs.iter().rposition(|m| m.1["lap"] == n).unwrap() + 1;
    a..b
}

struct Run {
    code: Option<i32>,
    stderr: String,
    summary: Option<serde_json::Value>,
}

fn ingest(dir: &Path, input: &Path, extra: &[&str]) -> Run {
    let out = dir.join("out");
    let _ = std::fs::remove_dir_all(&out);
    let o = Command::new(common::bin())
        .arg("ingest")
        .arg(input)
        .arg("--out-dir")
        .arg(&out)
        .arg("--quiet")
        .args(extra)
        .output()
        .unwrap();
    let stem = input.file_stem().unwrap().to_string_lossy().to_string();
    let summary = std::fs::read(out.join(format!("{stem}.summary.json")))
        .ok()
        .map(|b| serde_json::from_slice(&b).unwrap());
    Run {
        code: o.status.code(),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
        summary,
    }
}

fn case(name: &str, edit: impl FnOnce(&mut Vec<(u64, serde_json::Value)>)) -> (PathBuf, PathBuf) {
    let dir = common::tmp(&format!("robust-laps-{name}"));
    let mut msgs = base().msgs.clone();
    edit(&mut msgs);
    let p = dir.join(format!("{name}.mcap"));
    write(&p, &msgs);
    (dir, p)
}

#[test]
fn a_spurious_crossing_does_not_make_a_short_lap() {
    let (dir, p) = case("short-lap", |msgs| {
        let r = lap_range(msgs, 1);
        let d0 = msgs[r.start].1["distance_m"].as_f64().unwrap();
        // From 300 m into lap 1 on, every lap number is one higher: the counter changed
        // at a spurious crossing there, and again at the real line.
        let cut = r
            .clone()
            .find(|&i| msgs[i].1["distance_m"].as_f64().unwrap() - d0 >= 300.0)
            .unwrap();
        for m in &mut msgs[cut..] {
            let l = m.1["lap"].as_i64().unwrap();
            m.1["lap"] = (l + 1).into();
        }
    });
    let r = ingest(&dir, &p, &["--no-solve"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(
        r.stderr.contains("add up to one 5251 m lap") && r.stderr.contains("is spurious"),
        "{}",
        r.stderr
    );
    let s = r.summary.unwrap();
    assert_eq!(s["lap"], 1, "the merged lap 1 is the fastest");
    let len = s["lap_length_m"].as_f64().unwrap();
    assert!((len - 5251.4).abs() < 2.0, "lap length {len}");
    let clock = s["measured_clock_time_s"].as_f64().unwrap();
    assert!((clock - 86.34).abs() < 0.05, "clock {clock}");
    // The session lists the merged lap and the real laps after it (renumbered by the
    // counter), every one flying at the full length.
    let o = Command::new(common::bin())
        .args(["inspect".as_ref(), p.as_os_str(), "--json".as_ref()])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let laps = v["telemetry"]["laps"].as_array().unwrap();
    let flying: Vec<(i64, f64)> = laps
        .iter()
        .filter(|l| l["kind"] == "flying")
        .map(|l| {
            (
                l["number"].as_i64().unwrap(),
                l["length_m"].as_f64().unwrap(),
            )
        })
        .collect();
    assert_eq!(flying.len(), 3, "{laps:#?}");
    assert_eq!(flying[0].0, 1);
    assert!(
        flying.iter().all(|f| (f.1 - 5251.4).abs() < 2.0),
        "{flying:?}"
    );
    // A given track length agrees.
    let r = ingest(&dir, &p, &["--no-solve", "--track-length", "5251.4"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert_eq!(r.summary.unwrap()["lap"], 1);
}

#[test]
fn a_dead_throttle_sensor_refuses_the_lap() {
    let (dir, p) = case("dead-throttle", |msgs| {
        for m in msgs.iter_mut() {
            m.1["throttle"] = 0.0.into();
        }
    });
    let r = ingest(&dir, &p, &[]);
    assert_eq!(r.code, Some(1), "{}", r.stderr);
    assert!(
        r.stderr
            .contains("throttle is constant at 0.000 over the whole lap")
            && r.stderr
                .contains("check the map's throttle entry (/vehicle/telemetry:throttle)")
            && r.stderr.contains("--accept-warnings"),
        "{}",
        r.stderr
    );
    assert!(r.stderr.contains(&*p.to_string_lossy()), "names the file");
    assert!(r.summary.is_none(), "no output");
    // Accepted: the grip-limited share is flagged as well, and reported.
    let r = ingest(&dir, &p, &["--accept-warnings", "--no-solve"]);
    println!("accepted dead throttle: exit {:?}: {}", r.code, r.stderr);
    assert!(
        r.stderr.contains("of the lap's nodes are grip-limited"),
        "{}",
        r.stderr
    );
}

/// Inserts a `secs` stop of lap `n` at its middle: the car stands, the clock runs on.
fn with_stop(msgs: &mut Vec<(u64, serde_json::Value)>, n: i64, secs: f64) {
    let r = lap_range(msgs, n);
    let mid = (r.start + r.end) / 2;
    let dt = msgs[mid + 1].0 - msgs[mid].0;
    let k = (secs * 1e9 / dt as f64).round() as usize;
    let mut stand = msgs[mid].1.clone();
    for f in [
        "speed_mps",
        "accel_long_mps2",
        "accel_lat_mps2",
        "yaw_rate_radps",
        "throttle",
    ] {
        stand[f] = 0.0.into();
    }
    stand["brake"] = 1.0.into();
    let t = msgs[mid].0;
    let shift = k as u64 * dt;
    for m in &mut msgs[mid + 1..] {
        m.0 += shift;
    }
    let stop: Vec<(u64, serde_json::Value)> = (1..=k)
        .map(|j| (t + j as u64 * dt, stand.clone()))
        .collect();
    msgs.splice(mid + 1..mid + 1, stop);
}

#[test]
fn a_stop_inside_the_lap_is_not_silent() {
    let (dir, p) = case("stop", |msgs| with_stop(msgs, 1, 20.0));
    let r = ingest(&dir, &p, &["--lap", "1", "--no-solve"]);
    assert_eq!(r.code, Some(1), "{}", r.stderr);
    assert!(
        r.stderr.contains("lap 1 is refused") && r.stderr.contains("s stop (speed below 1 m/s)"),
        "{}",
        r.stderr
    );
    let r = ingest(&dir, &p, &["--lap", "1", "--no-solve", "--accept-warnings"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(
        r.stderr.contains("stop (speed below 1 m/s)"),
        "{}",
        r.stderr
    );
    let s = r.summary.unwrap();
    let clock = s["measured_clock_time_s"].as_f64().unwrap();
    assert!(
        (clock - 106.34).abs() < 0.1,
        "the clock counts the stop: {clock}"
    );
    assert!(
        s["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w.as_str().unwrap().contains("stop")),
        "the summary reports it"
    );
    // By default the clean lap 2 is studied.
    let r = ingest(&dir, &p, &["--no-solve"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert_eq!(r.summary.unwrap()["lap"], 2);
}

/// Removes `secs` of messages from the middle of lap `n`.
fn with_gap(msgs: &mut Vec<(u64, serde_json::Value)>, n: i64, secs: f64) {
    let r = lap_range(msgs, n);
    let mid = (r.start + r.end) / 2;
    let dt = msgs[mid + 1].0 - msgs[mid].0;
    let k = (secs * 1e9 / dt as f64).round() as usize;
    msgs.drain(mid..mid + k);
}

#[test]
fn a_telemetry_gap_is_refused_or_interpolated_and_reported() {
    let (dir, p) = case("gap", |msgs| with_gap(msgs, 1, 2.0));
    let r = ingest(&dir, &p, &["--no-solve"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(
        r.stderr.contains("lap 1 (86.3")
            && r.stderr.contains("was not chosen as the fastest lap")
            && r.stderr.contains("s gap in speed"),
        "{}",
        r.stderr
    );
    assert_eq!(r.summary.unwrap()["lap"], 2, "the clean lap 2 is studied");
    let r = ingest(&dir, &p, &["--no-solve", "--lap", "1"]);
    assert_eq!(r.code, Some(1), "{}", r.stderr);
    assert!(r.stderr.contains("m without samples"), "{}", r.stderr);
    // A short gap is interpolated, and said so.
    let (dir, p) = case("short-gap", |msgs| with_gap(msgs, 1, 0.3));
    let r = ingest(&dir, &p, &["--no-solve"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(
        r.stderr.contains("lap 1: repaired: a 0.31 s gap in") && r.stderr.contains("interpolated"),
        "{}",
        r.stderr
    );
    assert_eq!(r.summary.unwrap()["lap"], 1);
}

#[test]
fn samples_stamped_early_are_restamped() {
    let clean = case("clock-clean", |_| {});
    let (dir, p) = case("clock", |msgs| {
        let r = lap_range(msgs, 1);
        let at = r.start + (r.end - r.start) / 3;
        for m in &mut msgs[at..at + 50] {
            m.0 -= 1_000_000_000;
        }
    });
    let r = ingest(&dir, &p, &[]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(
        r.stderr.contains("50 samples of speed")
            && r.stderr.contains("stamped 1.000 s early")
            && r.stderr.contains("re-stamped"),
        "{}",
        r.stderr
    );
    let c = ingest(&clean.0, &clean.1, &[]);
    assert_eq!(c.code, Some(0), "{}", c.stderr);
    let (a, b) = (r.summary.unwrap(), c.summary.unwrap());
    for k in ["measured", "p1", "p3"] {
        let (x, y) = (
            a["lap_time_s"][k].as_f64().unwrap(),
            b["lap_time_s"][k].as_f64().unwrap(),
        );
        assert!(
            (x - y).abs() < 1e-6,
            "{k}: {x} against {y} without the fault"
        );
    }
}

#[test]
fn an_infeasible_fuel_target_is_named_first() {
    let dir = common::tmp("robust-laps-fuel");
    let text = std::fs::read_to_string(common::repo().join("fixtures/vehicles/f1-hybrid.toml"))
        .unwrap()
        .replace("fuel_energy_j = 75.0e6", "fuel_energy_j = 1.0e6");
    let v = dir.join("one-mj.toml");
    std::fs::write(&v, text).unwrap();
    let gp = common::repo().join("fixtures/gp.mcap");
    let r = ingest(&dir, &gp, &["--vehicle", v.to_str().unwrap(), "--ds", "10"]);
    assert_eq!(r.code, Some(3), "{}", r.stderr);
    assert!(
        r.stderr.contains(
            "infeasible problem: fuel energy target: relaxed alone, the fuel energy target"
        ),
        "{}",
        r.stderr
    );
    assert!(r.summary.is_none());
}

#[test]
fn a_much_slower_optimum_is_a_warning_with_its_causes() {
    // A car with 60 % of the power the lap was driven with.
    let dir = common::tmp("robust-laps-slow");
    let text = std::fs::read_to_string(common::repo().join("fixtures/vehicles/f1-hybrid.toml"))
        .unwrap()
        .replace(
            "fuel_flow_max_kgps = 0.027778",
            "fuel_flow_max_kgps = 0.015",
        );
    let v = dir.join("weak.toml");
    std::fs::write(&v, text).unwrap();
    let gp = common::repo().join("fixtures/gp.mcap");
    let r = ingest(&dir, &gp, &["--vehicle", v.to_str().unwrap(), "--ds", "10"]);
    assert_eq!(r.code, Some(0), "a warning, not an error: {}", r.stderr);
    assert!(
        r.stderr.contains("the optimal lap of Problem 1")
            && r.stderr.contains("slower than the measured lap")
            && r.stderr.contains("the vehicle file does not fit the car"),
        "{}",
        r.stderr
    );
    let s = r.summary.unwrap();
    assert!(s["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .any(|w| w.as_str().unwrap().contains("likely causes")));
}

#[test]
fn a_fit_failure_names_the_file_and_the_throttle() {
    // Throttle read as percent (scale 100 on a 0..1 signal): the units check refuses it
    // (exit 1). Accepted, the throttle calibration (full throttle = the top of the lap's
    // distribution) still finds the grip-limited set, so the lap is studied (exit 0);
    // with full throttle stated as 1 (the paper's rule as printed) the set is the braking
    // zones alone and the fit's own error is translated into one that says what to check
    // (exit 2).
    let dir = common::tmp("robust-laps-percent");
    let map = dir.join("percent.toml");
    let mut text = String::new();
    for (sig, field, scale) in [
        ("speed", "speed_mps", 1.0),
        ("accel_long", "accel_long_mps2", 1.0),
        ("accel_lat", "accel_lat_mps2", 1.0),
        ("throttle", "throttle", 100.0),
        ("lap", "lap", 1.0),
    ] {
        text += &format!(
            "[{sig}]\ntopic = \"/vehicle/telemetry\"\nfield = \"{field}\"\nscale = {scale:?}\n"
        );
    }
    std::fs::write(&map, text).unwrap();
    let gp = common::repo().join("fixtures/gp.mcap");
    let r = ingest(&dir, &gp, &["--map", map.to_str().unwrap(), "--no-solve"]);
    assert_eq!(r.code, Some(1), "{}", r.stderr);
    let r = ingest(
        &dir,
        &gp,
        &[
            "--map",
            map.to_str().unwrap(),
            "--no-solve",
            "--accept-warnings",
        ],
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let r = ingest(
        &dir,
        &gp,
        &[
            "--map",
            map.to_str().unwrap(),
            "--no-solve",
            "--accept-warnings",
            "--full-throttle",
            "1",
        ],
    );
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    let err = r.stderr.lines().find(|l| l.contains("error")).unwrap();
    assert!(
        err.contains(&*gp.to_string_lossy())
            && err.contains(": throttle: the envelope fit failed")
            && err.contains("need at least 3 points with a_p >= 0")
            && err.contains(
                "check the throttle (/vehicle/telemetry:throttle; it spans 0.000..100.000"
            ),
        "{err}"
    );
}
