//! Real logger files as they come (issue 20), with no map and no `--accept-warnings`:
//! the RaceCapture/Pro log of `../shared/data/real` (its IMU axes found from the data
//! against the GPS path, its laps against the logger's own times, the identified car and
//! the study of its best lap), GPS-only sessions (accelerations derived from the speed and
//! the path, and stated; a GPS course as the curvature, and checked against the path),
//! and a throttle that reads past 100 % at wide open.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;

use lapmcap::ingest::{ChannelMap, Signal};
use lapmcap::logger::{self, ConvertOptions};
use lapmcap::sim::{self, SimOptions, SimTrack};
use lapmcap::study::{Input, NoProgress, Study, StudyOptions};
use lapmcap::vehicle::Vehicle;

const T0: u64 = 1_700_000_000_000_000_000;
const RC: &str = "autosportlabs-racecapture-ridge-37laps.log";

fn real(shared: &Path, name: &str) -> PathBuf {
    shared.join("data").join("real").join(name)
}

/// The logger's own lap times of a real file (`laps.json`).
fn logger_laps(shared_file: &Path) -> (Vec<f64>, f64) {
    let dir = shared_file.parent().unwrap();
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("laps.json")).unwrap()).unwrap();
    let name = shared_file.file_name().unwrap().to_str().unwrap();
    let e = &v[name];
    let times = e["logger_lap_times_s"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    (times, e["tolerance_s"].as_f64().unwrap())
}

/// Needs `../shared`: run by `shared_data` (one test per shared data set).
pub fn racecapture_axes_are_found_against_the_gps_path(shared: &Path) {
    let path = real(shared, RC);
    let (bytes, _) = logger::convert_to_bytes_with_report(&path, &ConvertOptions::default())
        .expect("convert the RaceCapture log");
    let b = logger::builtin_map(&path, &bytes)
        .unwrap()
        .expect("a built-in map");
    let axis = |s: Signal| {
        b.axes
            .iter()
            .find(|a| a.signal == s)
            .unwrap_or_else(|| panic!("no {s} axis found: {:#?}", b.axes))
    };
    // The shared README: on this car AccelX is left-positive lateral, AccelY
    // braking-positive, and Yaw reads against the GPS yaw rate.
    let lat = axis(Signal::AccelLat);
    assert_eq!(lat.channel, "AccelX");
    assert!(lat.fit.corr > 0.85, "{lat:?}");
    assert!(
        lat.repairs.iter().all(|r| !r.contains("flipped")),
        "{lat:?}"
    );
    let long = axis(Signal::AccelLong);
    assert_eq!(long.channel, "AccelY");
    assert!(long.fit.corr < -0.7, "{long:?}");
    assert!(long.repairs.iter().any(|r| r == "sign flipped"), "{long:?}");
    let yaw = axis(Signal::YawRate);
    assert_eq!(yaw.channel, "Yaw");
    assert!(yaw.fit.corr < -0.85, "{yaw:?}");
    assert!(yaw.repairs.iter().any(|r| r == "sign flipped"), "{yaw:?}");
    // Each repair is stated with its evidence.
    for a in [long, yaw] {
        assert!(a.text.contains("repaired from the data") && a.text.contains("correlation"));
    }
    // The map takes what was found (a negative scale on AccelY, in g).
    let src = &b.map.signals[&Signal::AccelLong];
    assert!(src.scale < -5.0 && src.scale > -15.0, "{src:?}");
    // This unit's GPS reports 0.8 s late (the three axes' common lag): every IMU channel
    // is delayed to meet it, and says so.
    for a in [lat, long, yaw] {
        assert!((a.fit.lag_s - 0.8).abs() < 1e-9, "{a:?}");
        assert!(
            a.repairs.iter().any(|r| r.starts_with("delayed 0.8 s")),
            "{a:?}"
        );
    }
    for s in [Signal::AccelLat, Signal::AccelLong, Signal::YawRate] {
        assert!((b.map.signals[&s].delay_s - 0.8).abs() < 1e-9, "{s}");
    }
}

/// Needs `../shared`: run by `shared_data` (one test per shared data set).
pub fn racecapture_laps_match_the_loggers_times(shared: &Path) {
    let path = real(shared, RC);
    let (want, tol) = logger_laps(&path);
    let out = Command::new(common::bin())
        .arg("inspect")
        .arg(&path)
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let laps: Vec<f64> = v["telemetry"]["laps"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|l| l["complete"].as_bool() == Some(true))
        .map(|l| l["time_s"].as_f64().unwrap())
        .collect();
    let missing: Vec<f64> = want
        .iter()
        .copied()
        .filter(|w| !laps.iter().any(|t| (t - w).abs() <= tol))
        .collect();
    assert!(
        missing.is_empty(),
        "not found within {tol} s: {missing:?} in {laps:?}"
    );
    // The repairs are in inspect's report.
    let axes = v["builtin_map"]["axes"].as_array().unwrap();
    assert_eq!(axes.len(), 3, "{axes:?}");
}

/// A simulated GT session on the repository's GP circuit, canonical layout.
fn gt_session(dir: &Path, noise: bool) -> PathBuf {
    let track = SimTrack::load(&common::repo().join("fixtures/tracks/lapmcap-gp.toml")).unwrap();
    let opts = SimOptions {
        envelope: lapmcap::envelope::synth::REFERENCE_ENVELOPE,
        laps: 3,
        seed: 20,
        noise,
        ..SimOptions::default()
    };
    let session = sim::simulate(&track, &Vehicle::simple_gt(), &opts).unwrap();
    let path = dir.join(if noise { "gt.mcap" } else { "gt-clean.mcap" });
    sim::write::write_mcap(&path, &session, sim::write::Layout::Canonical, T0).unwrap();
    path
}

fn map_of(signals: &[(&str, &str, f64)]) -> ChannelMap {
    let mut t = String::new();
    for (key, field, scale) in signals {
        t.push_str(&format!(
            "[{key}]\ntopic = \"/vehicle/telemetry\"\nfield = \"{field}\"\nscale = {scale}\n\n"
        ));
    }
    ChannelMap::parse(&t, Path::new("map.toml")).unwrap()
}

fn study(path: &Path, map: ChannelMap) -> lapmcap::Result<Study> {
    let opts = StudyOptions {
        map: Some((map, "map.toml".into())),
        vehicle: Vehicle::simple_gt(),
        ..StudyOptions::default()
    };
    Study::run(&Input::open(path).unwrap(), &opts, &NoProgress)
}

#[test]
fn a_gps_only_session_derives_its_accelerations_and_says_so() {
    let dir = common::tmp("gps_only");
    let path = gt_session(&dir, true);
    let full = study(&path, ChannelMap::canonical()).unwrap();
    // The truth: the same session without sensor noise.
    let clean =
        lapmcap::study::Session::read(&gt_session(&dir, false), &ChannelMap::canonical()).unwrap();
    let gps = study(
        &path,
        map_of(&[
            ("speed", "speed_mps", 1.0),
            ("throttle", "throttle", 1.0),
            ("x", "x_m", 1.0),
            ("y", "y_m", 1.0),
            ("lap", "lap", 1.0),
        ]),
    )
    .expect("a GPS-only session goes through");
    let derived = &gps.session.telemetry.derived;
    assert_eq!(derived.len(), 2, "{derived:?}");
    for sig in ["accel_long derived", "accel_lat derived"] {
        assert!(
            gps.warnings.iter().any(|w| w.starts_with(sig)),
            "{sig} not stated: {:?}",
            gps.warnings
        );
    }
    // The derived accelerations (from noisy speed and GPS) against the true ones, on the
    // moving samples.
    let rms = |sig: Signal| {
        let (a, b) = (clean.telemetry.req(sig), gps.session.telemetry.req(sig));
        assert_eq!(a.len(), b.len());
        let v = clean.telemetry.req(Signal::Speed);
        let (mut e, mut r, mut n) = (0.0, 0.0, 0.0);
        for i in 0..a.len() {
            if v[i] > 15.0 {
                e += (a[i] - b[i]).powi(2);
                r += a[i].powi(2);
                n += 1.0;
            }
        }
        ((e / n).sqrt(), (r / n).sqrt())
    };
    let (e_lat, r_lat) = rms(Signal::AccelLat);
    let (e_long, r_long) = rms(Signal::AccelLong);
    println!("a_lat derived: RMS error {e_lat:.3} of RMS {r_lat:.3} m/s²; a_long {e_long:.3} of {r_long:.3}");
    // Reached: a_lat 3.6 % (6.9 % with the heading's slope and then its rate's, two
    // ±0.5 s windows) and a_long 17 % of their RMS (the simulator's a_long steps at every
    // braking point, which the ±0.25 s slope of the speed spreads over 0.5 s).
    assert!(e_lat < 0.04 * r_lat, "a_lat RMS error {e_lat} of {r_lat}");
    assert!(
        e_long < 0.18 * r_long,
        "a_long RMS error {e_long} of {r_long}"
    );
    // The study of the same lap agrees with the full one.
    let (p_full, p_gps) = (
        full.optimal.as_ref().unwrap().p1.lap_time_s,
        gps.optimal.as_ref().unwrap().p1.lap_time_s,
    );
    println!("P1 full {p_full:.3} s, GPS-only {p_gps:.3} s");
    // Reached: 0.19 % faster.
    assert!((p_gps / p_full - 1.0).abs() < 0.0025, "{p_full} vs {p_gps}");
}

#[test]
fn a_gps_course_gives_a_gps_only_lap_its_curvature() {
    let dir = common::tmp("gps_course");
    let path = gt_session(&dir, true);
    let track = SimTrack::load(&common::repo().join("fixtures/tracks/lapmcap-gp.toml")).unwrap();
    let gps = |course_scale: Option<f64>| {
        let mut m = vec![
            ("speed", "speed_mps", 1.0),
            ("throttle", "throttle", 1.0),
            ("x", "x_m", 1.0),
            ("y", "y_m", 1.0),
            ("lap", "lap", 1.0),
        ];
        if let Some(k) = course_scale {
            m.push(("course", "course_rad", k));
        }
        map_of(&m)
    };
    // γ against the track's own, as a share of its RMS curvature.
    let err = |s: &Study| {
        let t = &s.table;
        let e: f64 = t
            .s_m
            .iter()
            .zip(&t.gamma_1pm)
            .map(|(s, g)| (g - track.gamma_at(*s)).powi(2))
            .sum::<f64>()
            / t.s_m.len() as f64;
        e.sqrt() / track.rms_curvature()
    };
    use lapmcap::lap::CurvatureSource;
    let auto = study(&path, gps(Some(1.0))).expect("a GPS lap with its course goes through");
    let without = study(&path, gps(None)).unwrap();
    let opts = StudyOptions {
        map: Some((gps(Some(1.0)), "map.toml".into())),
        vehicle: Vehicle::simple_gt(),
        table: lapmcap::lap::TableOptions {
            curvature: lapmcap::lap::CurvatureOptions {
                source: CurvatureSource::Course,
                ..Default::default()
            },
            ..Default::default()
        },
        ..StudyOptions::default()
    };
    let asked = Study::run(&Input::open(&path).unwrap(), &opts, &NoProgress).unwrap();
    // Fused asked for: the yaw rate and a_lat are the GPS's, not a second sensor.
    let mut fused = opts.clone();
    fused.table.curvature.source = CurvatureSource::Fused;
    let e = match Study::run(&Input::open(&path).unwrap(), &fused, &NoProgress) {
        Ok(_) => panic!("fused with no sensor to fuse with the path"),
        Err(e) => e.to_string(),
    };
    assert!(
        e.contains("yaw-rate and a-lat are the GPS's") && e.contains("not a sensor of its own"),
        "{e}"
    );
    // With the course, the lap's yaw rate is derived from it (the receiver's Doppler
    // heading: one derivative, where the path's positions need two), and auto takes it;
    // without the course, a_lat derived from the path.
    let c = &auto.table.curvature;
    assert_eq!(c.source, CurvatureSource::YawRate, "{}", c.choice);
    assert!(
        auto.session
            .telemetry
            .derived
            .iter()
            .any(|d| d.signal == Signal::YawRate && d.how.contains("GPS course")),
        "{:?}",
        auto.session.telemetry.derived
    );
    assert_eq!(without.table.curvature.source, CurvatureSource::ALat);
    let closure = c
        .closures
        .iter()
        .find(|h| h.source == CurvatureSource::Course)
        .expect("the course's closure reported");
    assert!(closure.closure_error.abs() < 0.002, "{closure:?}");
    assert_eq!(asked.table.curvature.source, CurvatureSource::Course);
    let (e_course, e_auto, e_path) = (err(&asked), err(&auto), err(&without));
    println!(
        "γ RMS error: course {:.2} %, auto {:.2} % ({}), without the course {:.2} %",
        100.0 * e_course,
        100.0 * e_auto,
        c.source,
        100.0 * e_path
    );
    // Reached, at a real receiver's course noise: the course as asked (its heading
    // smoothed over distance) 3.10 %, auto (the yaw rate derived from the course)
    // 1.85 %, without the course (a_lat derived from the path) 2.38 %.
    assert!(e_course < 0.032, "course γ error {e_course}");
    assert!(e_auto < 0.023 && e_auto < e_path, "{e_auto} {e_path}");
    // A course that turns the wrong way, or degrees read as radians: the map fix named.
    for (k, fix) in [
        (-1.0, "scale = 1 in [course]"),
        (180.0 / std::f64::consts::PI, "deg"),
    ] {
        let e = study(&path, gps(Some(k))).err().map(|e| e.to_string());
        assert!(
            e.as_deref()
                .is_some_and(|e| e.contains("[course]") && e.contains(fix)),
            "course scale {k}: {e:?}"
        );
    }
}

#[test]
fn a_throttle_reading_past_100_percent_at_wide_open_is_no_fault() {
    let dir = common::tmp("throttle_107");
    let path = gt_session(&dir, true);
    let mut signals: Vec<(&str, &str, f64)> = [
        Signal::Speed,
        Signal::AccelLong,
        Signal::AccelLat,
        Signal::YawRate,
        Signal::X,
        Signal::Y,
        Signal::Lap,
    ]
    .iter()
    .map(|s| (s.key(), s.canonical_field(), 1.0))
    .collect();
    signals.push(("throttle", "throttle", 1.074));
    let s = study(&path, map_of(&signals)).expect("no refusal of a 107 % throttle");
    assert!(
        s.lap.refusals.is_empty() && s.lap.repairs.iter().all(|r| !r.contains("throttle")),
        "{:?} {:?}",
        s.lap.refusals,
        s.lap.repairs
    );
    let cal = &s.table.grip.throttle;
    assert!((cal.full_throttle - 1.074).abs() < 0.01, "{cal:?}");
}
