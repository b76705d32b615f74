//! Decoder checks (issue 10): the ROS 2 (CDR) and protobuf fixtures written by the
//! official Python writers decode to exactly the samples of their canonical JSON twin;
//! every builtin type, array form and byte order of fixtures/decode-types.mcap decodes
//! to the values its writer recorded; the example maps resolve against the fixtures;
//! paths that a schema lacks are errors naming the close fields; truncated, flipped and
//! hostile payloads are errors with offsets, never panics; the MCAP conformance files
//! still scan; lapmcap's own `simulate --layout ros2|protobuf` files decode with the
//! official Python readers.

use crate::common;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use lapmcap::ingest::decode::{ChannelSchema, DecodeError, Decoder};
use lapmcap::ingest::ChannelMap;
use serde_json::Value;

fn fixture(name: &str) -> PathBuf {
    common::repo().join("fixtures").join(name)
}

/// One decoded message: log time, field values, time field.
type Row = (u64, Vec<Option<f64>>, Option<i64>);

/// Every message on `topic` decoded for `fields` (and `time`), in file order.
fn decode_topic(path: &Path, topic: &str, fields: &[&str], time: Option<&str>) -> Vec<Row> {
    let data = std::fs::read(path).unwrap();
    let mut ex = None;
    let mut out = Vec::new();
    for m in mcap::MessageStream::new(&data).unwrap() {
        let m = m.unwrap();
        if m.channel.topic != topic {
            continue;
        }
        let ex = ex.get_or_insert_with(|| {
            Decoder::new(&ChannelSchema::of(&m.channel))
                .unwrap()
                .compile(fields, time)
                .unwrap()
        });
        let mut v = vec![None; fields.len()];
        let t = ex
            .extract(&m.data, &mut v)
            .unwrap_or_else(|e| panic!("{topic} at {}: {e}", m.log_time));
        out.push((m.log_time, v, t));
    }
    assert!(
        !out.is_empty(),
        "{}: no messages on {topic}",
        path.display()
    );
    out
}

/// The canonical session: log time → JSON sample.
fn canonical() -> BTreeMap<u64, Value> {
    let data = std::fs::read(fixture("oval.mcap")).unwrap();
    mcap::MessageStream::new(&data)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.log_time, serde_json::from_slice(&m.data).unwrap())
        })
        .collect()
}

fn num(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"))
}

/// The sample index of a log time (100 Hz from the first sample).
fn index(canon: &BTreeMap<u64, Value>, t: u64) -> u64 {
    let t0 = *canon.keys().next().unwrap();
    assert_eq!((t - t0) % 10_000_000, 0);
    (t - t0) / 10_000_000
}

#[test]
fn ros2_fixture_equals_its_canonical_twin() {
    let canon = canonical();
    let path = fixture("oval-ros2.mcap");
    let imu = decode_topic(
        &path,
        "/imu/data",
        &[
            "linear_acceleration.x",
            "linear_acceleration.y",
            "angular_velocity.z",
            "linear_acceleration.z",
            "orientation.w",
            "orientation_covariance.0",
            "linear_acceleration_covariance.8",
        ],
        Some("header.stamp"),
    );
    assert_eq!(imu.len(), canon.len(), "one IMU message per sample");
    for (t, v, stamp) in &imu {
        let c = &canon[t];
        assert_eq!(v[0], Some(num(c, "accel_long_mps2")));
        assert_eq!(v[1], Some(num(c, "accel_lat_mps2")));
        assert_eq!(v[2], Some(num(c, "yaw_rate_radps")));
        assert_eq!(
            v[3..],
            [Some(9.80665), Some(1.0), Some(-1.0), Some(0.15 * 0.15)]
        );
        assert_eq!(*stamp, Some(*t as i64), "header stamp = log time");
    }
    let odom = decode_topic(
        &path,
        "/odom",
        &[
            "pose.pose.position.x",
            "pose.pose.position.y",
            "twist.twist.linear.x",
            "pose.covariance.0",
            "pose.covariance.35",
            "twist.covariance.0",
            "pose.pose.orientation.w",
        ],
        Some("header.stamp"),
    );
    assert_eq!(odom.len(), canon.len().div_ceil(2), "odometry at 50 Hz");
    for (t, v, stamp) in &odom {
        let c = &canon[t];
        assert_eq!(index(&canon, *t) % 2, 0);
        assert_eq!(v[0], Some(num(c, "x_m")));
        assert_eq!(v[1], Some(num(c, "y_m")));
        assert_eq!(v[2], Some(num(c, "speed_mps")));
        assert_eq!(
            v[3..],
            [Some(0.05 * 0.05), Some(1e-4), Some(0.05 * 0.05), Some(1.0)]
        );
        assert_eq!(*stamp, Some(*t as i64));
    }
    let pedal = decode_topic(
        &path,
        "/raptor_dbw_interface/accelerator_pedal_report",
        &[
            "pedal_output",
            "pedal_input",
            "enabled",
            "driver_override",
            "rolling_counter",
        ],
        Some("header.stamp"),
    );
    let brake = decode_topic(
        &path,
        "/raptor_dbw_interface/brake_report",
        &["pedal_output"],
        None,
    );
    let wheels = decode_topic(
        &path,
        "/raptor_dbw_interface/wheel_speed_report",
        &[
            "wheel_speeds.0",
            "wheel_speeds.1",
            "wheel_speeds.2",
            "wheel_speeds.3",
            "rolling_counter",
        ],
        Some("header.stamp"),
    );
    assert_eq!(pedal.len(), odom.len());
    assert_eq!(brake.len(), odom.len());
    assert_eq!(wheels.len(), odom.len());
    for ((p, b), w) in pedal.iter().zip(&brake).zip(&wheels) {
        let c = &canon[&p.0];
        let i = index(&canon, p.0);
        // float32 percent, as the writer stored it.
        let pct = |k: &str| Some(f64::from((num(c, k) * 100.0) as f32));
        assert_eq!(
            p.1,
            [
                pct("throttle"),
                pct("throttle"),
                Some(1.0),
                Some(0.0),
                Some(((i / 2) % 256) as f64)
            ]
        );
        assert_eq!(b.1, [pct("brake")]);
        let kph = Some(num(c, "speed_mps") * 3.6);
        assert_eq!(w.1, [kph, kph, kph, kph, Some(((i / 2) % 256) as f64)]);
        assert_eq!((p.2, w.2), (Some(p.0 as i64), Some(w.0 as i64)));
    }
    println!(
        "ros2 fixture: {} IMU, {} odometry, {} pedal, {} brake, {} wheel-speed messages equal the canonical samples",
        imu.len(),
        odom.len(),
        pedal.len(),
        brake.len(),
        wheels.len()
    );
}

#[test]
fn protobuf_fixture_equals_its_canonical_twin() {
    let canon = canonical();
    let path = fixture("oval-protobuf.mcap");
    let imu = decode_topic(
        &path,
        "/imu",
        &[
            "linear_acceleration.x",
            "linear_acceleration.y",
            "angular_velocity.z",
            "linear_acceleration.z",
            "angular_velocity.x",
        ],
        Some("timestamp"),
    );
    assert_eq!(imu.len(), canon.len());
    for (t, v, stamp) in &imu {
        let c = &canon[t];
        // Zero is not on the wire in proto3: an absent field reads as 0.
        assert_eq!(
            v[..],
            [
                Some(num(c, "accel_long_mps2")),
                Some(num(c, "accel_lat_mps2")),
                Some(num(c, "yaw_rate_radps")),
                Some(9.80665),
                Some(0.0)
            ]
        );
        assert_eq!(*stamp, Some(*t as i64));
    }
    let pose = decode_topic(
        &path,
        "/pose",
        &[
            "pose.position.x",
            "pose.position.y",
            "pose.position.z",
            "pose.orientation.w",
        ],
        Some("timestamp"),
    );
    assert_eq!(pose.len(), canon.len().div_ceil(2));
    for (t, v, stamp) in &pose {
        let c = &canon[t];
        assert_eq!(
            v[..],
            [
                Some(num(c, "x_m")),
                Some(num(c, "y_m")),
                Some(0.0),
                Some(1.0)
            ]
        );
        assert_eq!(*stamp, Some(*t as i64));
    }
    let state = decode_topic(
        &path,
        "/vehicle/state",
        &[
            "speed_mps",
            "throttle_pct",
            "brake_pct",
            "lap",
            "wheel_speed_kph.0",
            "wheel_speed_kph.3",
            "wheel_speed_kph.4",
            "gear",
            "mode",
            "pit_limiter",
        ],
        Some("timestamp"),
    );
    assert_eq!(state.len(), pose.len());
    let mut laps = BTreeSet::new();
    for (t, v, _) in &state {
        let c = &canon[t];
        let pct = |k: &str| Some(f64::from((num(c, k) * 100.0) as f32));
        let kph = Some(num(c, "speed_mps") * 3.6);
        laps.insert(c["lap"].as_i64().unwrap());
        assert_eq!(
            v[..],
            [
                Some(num(c, "speed_mps")),
                pct("throttle"),
                pct("brake"),
                Some(num(c, "lap")),
                kph,
                kph,
                None, // four wheels: element 4 does not exist
                Some(7.0),
                Some(1.0),
                Some(0.0)
            ]
        );
    }
    assert_eq!(laps.into_iter().collect::<Vec<_>>(), [0, 1, 2, 3]);
}

#[test]
fn example_maps_resolve_against_the_fixtures() {
    let canon = canonical();
    for (file, map) in [
        ("oval-ros2.mcap", "ros2.toml"),
        ("oval-protobuf.mcap", "protobuf.toml"),
    ] {
        let map = ChannelMap::from_file(&common::repo().join("fixtures/maps").join(map)).unwrap();
        for (sig, src) in &map.signals {
            let rows = decode_topic(&fixture(file), &src.topic, &[src.field.as_str()], None);
            let mut worst: f64 = 0.0;
            for (t, v, _) in &rows {
                let want = num(&canon[t], sig.canonical_field());
                worst = worst.max((src.apply(v[0].unwrap()) - want).abs());
            }
            // Exact but for the km/h and percent round trips (float32 percent: 1e-6).
            let tol = if src.scale == 1.0 { 0.0 } else { 1e-6 };
            assert!(
                worst <= tol,
                "{file} {sig}: worst |SI - canonical| = {worst:e}"
            );
            println!(
                "{file:<20} {sig:<10} {:>5} messages, worst |SI - canonical| {worst:.1e}",
                rows.len()
            );
        }
    }
}

/// Every numeric leaf each message's writer recorded, compiled and compared exactly.
#[test]
fn every_type_array_form_and_byte_order_decodes() {
    let data = std::fs::read(fixture("decode-types.mcap")).unwrap();
    let mut expect: BTreeMap<(String, u64), BTreeMap<String, f64>> = BTreeMap::new();
    let mut payloads = Vec::new();
    for m in mcap::MessageStream::new(&data).unwrap() {
        let m = m.unwrap();
        if let Some(topic) = m.channel.topic.strip_prefix("/expect") {
            let v: BTreeMap<String, Value> = serde_json::from_slice(&m.data).unwrap();
            let v = v
                .into_iter()
                .map(|(k, x)| (k, x.as_f64().unwrap()))
                .collect();
            expect.insert((topic.to_string(), m.log_time), v);
        } else {
            payloads.push(m);
        }
    }
    let mut checked = BTreeMap::<String, usize>::new();
    for m in &payloads {
        let dec = Decoder::new(&ChannelSchema::of(&m.channel)).unwrap();
        let want = &expect[&(m.channel.topic.clone(), m.log_time)];
        // Every recorded leaf is one of the schema's leaves.
        let leaves: BTreeSet<String> = dec.leaves().into_iter().map(|l| l.path).collect();
        for k in want.keys() {
            let pattern: Vec<&str> = k
                .split('.')
                .map(|s| {
                    if s.bytes().all(|b| b.is_ascii_digit()) {
                        "*"
                    } else {
                        s
                    }
                })
                .collect();
            assert!(
                leaves.contains(&pattern.join(".")),
                "{}: {k} not listed",
                m.channel.topic
            );
        }
        let paths: Vec<&str> = want.keys().map(String::as_str).collect();
        let time = if m.channel.topic.starts_with("/cdr") {
            Some("header.stamp")
        } else if m.channel.topic == "/proto/scalars3" {
            Some("timestamp")
        } else {
            None
        };
        let ex = dec.compile(&paths, time).unwrap();
        let mut v = vec![None; paths.len()];
        let t = ex.extract(&m.data, &mut v).unwrap();
        for (p, got) in paths.iter().zip(&v) {
            assert_eq!(*got, Some(want[*p]), "{} {p}", m.channel.topic);
        }
        assert_eq!(t, time.map(|_| m.log_time as i64));
        // Each path alone: the plan then stops right after it (the tail of the message,
        // of nested messages and of arrays is not walked).
        for p in &paths {
            let ex = dec.compile(&[p], None).unwrap();
            let mut v = [None];
            ex.extract(&m.data, &mut v).unwrap();
            assert_eq!(v[0], Some(want[*p]), "{} {p} alone", m.channel.topic);
        }
        // One past the recorded elements of a variable-length array is missing.
        for (arr, probe) in [
            ("point_seq", "x"),
            ("seq_f64", ""),
            ("bounded_i16", ""),
            ("packed_f64", ""),
            ("inners", "a"),
            ("unpacked_u32", ""),
        ] {
            if !leaves.iter().any(|l| l.starts_with(&format!("{arr}.*"))) {
                continue;
            }
            let n = want
                .keys()
                .filter(|k| k.starts_with(&format!("{arr}.")))
                .map(|k| k.split('.').nth(1).unwrap().parse::<usize>().unwrap() + 1)
                .max()
                .unwrap_or(0);
            if arr == "bounded_i16" && n == 4 {
                continue; // at its bound: index 4 is refused at compile time
            }
            let p = if probe.is_empty() {
                format!("{arr}.{n}")
            } else {
                format!("{arr}.{n}.{probe}")
            };
            let ex = dec.compile(&[p.as_str()], None).unwrap();
            let mut v = vec![Some(0.0)];
            ex.extract(&m.data, &mut v).unwrap();
            assert_eq!(v, [None], "{} {p}", m.channel.topic);
        }
        *checked.entry(m.channel.topic.clone()).or_default() += paths.len();
    }
    println!("decode-types: leaves checked per channel {checked:?}");
    assert_eq!(checked.len(), 4);
    assert!(
        checked.values().all(|&n| n >= 12 * 7),
        "every message carries at least 7 leaves"
    );
}

#[test]
fn unknown_paths_name_the_close_fields() {
    let data = std::fs::read(fixture("oval-ros2.mcap")).unwrap();
    let mut imu = None;
    let mut odom = None;
    for m in mcap::MessageStream::new(&data).unwrap() {
        let m = m.unwrap();
        match m.channel.topic.as_str() {
            "/imu/data" if imu.is_none() => {
                imu = Some(Decoder::new(&ChannelSchema::of(&m.channel)).unwrap())
            }
            "/odom" if odom.is_none() => {
                odom = Some(Decoder::new(&ChannelSchema::of(&m.channel)).unwrap())
            }
            _ => {}
        }
    }
    let (imu, odom) = (imu.unwrap(), odom.unwrap());
    let err =
        |d: &Decoder, p: &str, time: Option<&str>| d.compile(&[p], time).unwrap_err().to_string();
    let e = err(&imu, "linear_accel.x", None);
    assert!(
        e.contains("'linear_accel.x'")
            && e.contains("close fields: linear_acceleration, linear_acceleration_covariance)")
            && e.contains("/imu/data"),
        "{e}"
    );
    let e = err(&imu, "linear_acceleration.w", None);
    assert!(e.contains("no field 'w'") && e.contains("x, y, z"), "{e}");
    let e = err(&odom, "pose.pose.position", None);
    assert!(
        e.contains("is a message (geometry_msgs/Point)") && e.contains("x, y, z"),
        "{e}"
    );
    let e = err(&odom, "pose.covariance", None);
    assert!(
        e.contains("add an element index, e.g. 'pose.covariance.0'"),
        "{e}"
    );
    let e = err(&odom, "pose.covariance.36", None);
    assert!(e.contains("at most 36"), "{e}");
    let e = err(&odom, "child_frame_id", None);
    assert!(e.contains("string, not a number"), "{e}");
    let e = err(&odom, "twist.twist.linear.x", Some("header.frame_id"));
    assert!(
        e.contains("'header.frame_id'") && e.contains("string"),
        "{e}"
    );
    let e = err(&odom, "twist.twist.linear.x", Some("header"));
    assert!(e.contains("not a time message"), "{e}");
    // The leaves a map author picks from.
    let leaves: Vec<String> = odom.leaves().iter().map(|l| l.first_element()).collect();
    for want in [
        "pose.pose.position.x",
        "twist.twist.linear.x",
        "header.stamp.sec",
        "pose.covariance.0",
    ] {
        assert!(leaves.iter().any(|l| l == want), "{want} in {leaves:?}");
    }
    // An unknown encoding names the channel.
    let ch = ChannelSchema {
        topic: "/camera",
        message_encoding: "flatbuffer",
        schema_name: "x",
        schema_encoding: "flatbuffer",
        schema_data: b"",
    };
    let e = Decoder::new(&ch).unwrap_err();
    assert!(
        matches!(e, DecodeError::UnknownEncoding { .. }) && e.to_string().contains("/camera"),
        "{e}"
    );
    let e = e.into_error(Path::new("lap.mcap")).to_string();
    assert!(
        e.starts_with("lap.mcap: channel /camera: message encoding 'flatbuffer'"),
        "{e}"
    );
}

#[test]
fn python_fixtures_are_reproducible() {
    let Some(py) = common::python("python_fixtures_are_reproducible") else {
        return;
    };
    let dir = common::tmp("layout_fixtures");
    let repo = common::repo();
    let st = std::process::Command::new(&py)
        .arg(repo.join("scripts/make_layout_fixtures.py"))
        .arg(fixture("oval.mcap"))
        .arg("--ros2")
        .arg(dir.join("r.mcap"))
        .arg("--protobuf")
        .arg(dir.join("p.mcap"))
        .status()
        .unwrap();
    assert!(st.success());
    let st = std::process::Command::new(&py)
        .arg(repo.join("scripts/make_decode_types.py"))
        .arg(dir.join("t.mcap"))
        .status()
        .unwrap();
    assert!(st.success());
    for (new, old) in [
        ("r.mcap", "oval-ros2.mcap"),
        ("p.mcap", "oval-protobuf.mcap"),
        ("t.mcap", "decode-types.mcap"),
    ] {
        assert!(
            std::fs::read(dir.join(new)).unwrap() == std::fs::read(fixture(old)).unwrap(),
            "fixtures/{old} is stale: run scripts/make-fixtures"
        );
    }
}
