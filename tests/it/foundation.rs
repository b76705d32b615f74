//! Foundation checks (issue 2): simulate → MCAP → ingest round trips against the
//! simulator's truth, curvature of real circuits by the x/y method, the split-layout
//! twin read through a channel map, the MCAP conformance files, table export through
//! polars' readers, fixture determinism and the CLI's exit codes.

use crate::common;

use std::path::Path;
use std::process::Command;

use lapmcap::ingest::ChannelMap;
use lapmcap::lap::curvature::{CurvatureOptions, CurvatureSource, Polyline};
use lapmcap::lap::{LapTable, TableOptions};
use lapmcap::sim::{self, write::Layout, SimOptions, SimTrack};
use lapmcap::study::Session;
use lapmcap::vehicle::Vehicle;

const T0: u64 = 1_700_000_000_000_000_000;

fn simulate_to(
    dir: &Path,
    name: &str,
    track: &SimTrack,
    opts: &SimOptions,
    layout: Layout,
) -> (std::path::PathBuf, sim::Session) {
    let session = sim::simulate(track, &Vehicle::f1_hybrid(), opts).unwrap();
    let path = dir.join(name);
    sim::write::write_mcap(&path, &session, layout, T0).unwrap();
    (path, session)
}

fn table(path: &Path, map: &ChannelMap, opts: &TableOptions) -> (i64, LapTable) {
    let s = Session::read(path, map).unwrap();
    let (info, t) = s.table(None, &Vehicle::f1_hybrid(), opts).unwrap();
    (info.number, t)
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v {
        s += x * x;
        n += 1;
    }
    (s / n as f64).sqrt()
}

#[test]
fn round_trip_lap_length_time_and_curvature() {
    let dir = common::tmp("round_trip");
    let track = SimTrack::load(&common::repo().join("fixtures/tracks/lapmcap-gp.toml")).unwrap();
    let opts = SimOptions {
        laps: 3,
        seed: 11,
        ..SimOptions::default()
    };
    let (path, session) = simulate_to(&dir, "rt.mcap", &track, &opts, Layout::Canonical);
    let (lap, t) = table(&path, &ChannelMap::canonical(), &TableOptions::default());
    let truth = session.truth.laps.iter().find(|l| l.number == lap).unwrap();
    let true_time = truth.lap_time_s.unwrap();
    // The fastest complete lap is the one with the best truth time.
    let fastest = session
        .truth
        .laps
        .iter()
        .filter_map(|l| l.lap_time_s.map(|t| (l.number, t)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    assert_eq!(lap, fastest.0, "fastest complete lap selected");
    let len_err = (t.lap_length_m / track.length_m - 1.0).abs();
    let time_err = (t.clock_time_s - true_time).abs();
    let g_err = rms(t
        .s_m
        .iter()
        .zip(&t.gamma_1pm)
        .map(|(s, g)| g - track.gamma_at(*s)));
    let g_rms = track.rms_curvature();
    println!(
        "round trip lap {lap}: length {:.2} m vs truth {:.2} m ({:.4} %), time {:.3} s vs truth {:.3} s ({:.3} s); \
         gamma RMS error {:.3e} vs RMS curvature {:.3e} ({:.2} %)",
        t.lap_length_m,
        track.length_m,
        100.0 * len_err,
        t.clock_time_s,
        true_time,
        time_err,
        g_err,
        g_rms,
        100.0 * g_err / g_rms
    );
    assert!(len_err < 0.002, "lap length within 0.2 %");
    assert!(time_err < 0.05, "lap time within 0.05 s");
    // Reached (auto takes the yaw rate): 0.59 % of the RMS curvature; issue 21's
    // acceptance is 2 %.
    assert!(
        g_err < 0.01 * g_rms,
        "curvature RMS error under 1 % of the RMS curvature"
    );
    // The other methods reconstruct the same curvature.
    for source in [
        CurvatureSource::YawRate,
        CurvatureSource::Xy,
        CurvatureSource::Fused,
    ] {
        let o = TableOptions {
            curvature: CurvatureOptions {
                source,
                ..Default::default()
            },
            ..Default::default()
        };
        let (_, t2) = table(&path, &ChannelMap::canonical(), &o);
        let e = rms(t2
            .s_m
            .iter()
            .zip(&t2.gamma_1pm)
            .map(|(s, g)| g - track.gamma_at(*s)));
        println!(
            "  {source}: gamma RMS error {:.3e} ({:.2} %)",
            e,
            100.0 * e / g_rms
        );
        // Reached: yaw rate 0.59 %, x/y 4.27 % (the path's second derivative, σ 8 m),
        // fused 0.85 %.
        let bound = match source {
            CurvatureSource::Xy => 0.055,
            CurvatureSource::Fused => 0.0125,
            _ => 0.01,
        };
        assert!(
            e < bound * g_rms,
            "{source} curvature within {:.2} %",
            100.0 * bound
        );
        if source == CurvatureSource::Fused {
            let f = t2.curvature.fusion.as_ref().expect("the fusion's report");
            println!("  fusion: {f:?}");
            assert_eq!(f.inertial, CurvatureSource::YawRate);
            // An unbiased simulated gyro: scale within 1 %, offset under 0.002 rad/s.
            assert!(
                (f.scale - 1.0).abs() < 0.01 && f.offset.abs() < 0.002,
                "{f:?}"
            );
            assert!(e < 0.02 * g_rms, "fused within 2 %: {e}");
        }
    }
}

/// Needs `../shared`: run by `shared_data` (one test per shared data set).
pub fn real_circuits_xy_curvature_and_lap_length(shared: &Path) {
    let dir = common::tmp("racelines");
    let opts = SimOptions {
        laps: 1,
        out_in_laps: false,
        seed: 5,
        ..SimOptions::default()
    };
    for name in ["Silverstone", "Spa", "Monza", "Suzuka", "Catalunya"] {
        let csv = shared
            .join("data/tracks/racelines")
            .join(format!("{name}.csv"));
        let poly = Polyline::from_csv(&csv).unwrap();
        let (_, poly_len) = poly.arc_length();
        let track = SimTrack::from_polyline(name, &poly);
        let (path, _) = simulate_to(
            &dir,
            &format!("{name}.mcap"),
            &track,
            &opts,
            Layout::Canonical,
        );
        let o = TableOptions {
            curvature: CurvatureOptions {
                source: CurvatureSource::Xy,
                ..Default::default()
            },
            ..Default::default()
        };
        let (_, t) = table(&path, &ChannelMap::canonical(), &o);
        let xy_len = t.curvature.xy_length_m.unwrap();
        let g_err = rms(t
            .s_m
            .iter()
            .zip(&t.gamma_1pm)
            .map(|(s, g)| g - track.gamma_at(*s)));
        println!(
            "{name:<12} polyline {poly_len:8.1} m | ingested ∫v dt {:8.1} m ({:+.3} %) | x/y path {:8.1} m ({:+.3} %) | \
             gamma RMS {:.2e}, error {:.2e}",
            t.lap_length_m,
            100.0 * (t.lap_length_m / poly_len - 1.0),
            xy_len,
            100.0 * (xy_len / poly_len - 1.0),
            track.rms_curvature(),
            g_err
        );
        assert!((t.lap_length_m / poly_len - 1.0).abs() < 0.005);
        assert!((xy_len / poly_len - 1.0).abs() < 0.005);
        assert!(g_err < 0.15 * track.rms_curvature());
    }
}

#[test]
fn split_layout_twin_matches_canonical() {
    let dir = common::tmp("twin");
    let track = SimTrack::load(&common::repo().join("fixtures/tracks/oval.toml")).unwrap();
    let opts = SimOptions {
        laps: 2,
        seed: 3,
        ..SimOptions::default()
    };
    let (canon, _) = simulate_to(&dir, "canon.mcap", &track, &opts, Layout::Canonical);
    let (split, _) = simulate_to(&dir, "split.mcap", &track, &opts, Layout::Split);
    let map = ChannelMap::from_file(&common::repo().join("fixtures/maps/split.toml")).unwrap();
    let o = TableOptions::default();
    // The canonical lap counter places the line within a sample; the split layout's
    // beacon is stamped at the crossing. Cut both at the circuit's line (the origin,
    // heading +x) so the tables compare the same stretch of road.
    let line = lapmcap::ingest::map::StartLine {
        x_m: 0.0,
        y_m: 0.0,
        heading_deg: 0.0,
        half_width_m: 30.0,
    };
    let canonical = ChannelMap {
        start_line: Some(line),
        ..ChannelMap::canonical()
    };
    let (la, a) = table(&canon, &canonical, &o);
    let (lb, b) = table(&split, &map, &o);
    assert_eq!(la, lb);
    assert_eq!(a.n(), b.n());
    let d = |x: &[f64], y: &[f64]| rms(x.iter().zip(y).map(|(p, q)| p - q));
    let dv = d(&a.v_mps, &b.v_mps);
    let dal = d(&a.a_lat_mps2, &b.a_lat_mps2);
    let dlong = d(&a.a_long_mps2, &b.a_long_mps2);
    let dg = d(&a.gamma_1pm, &b.gamma_1pm);
    let dth = d(&a.throttle, &b.throttle);
    let gl_diff = a
        .grip_limited
        .iter()
        .zip(&b.grip_limited)
        .filter(|(p, q)| p != q)
        .count();
    println!(
        "twin: length {:.3} vs {:.3} m, time {:.3} vs {:.3} s; RMS diff v {dv:.4} m/s, a_lat {dal:.4}, a_long {dlong:.4} m/s², \
         gamma {dg:.2e} 1/m, throttle {dth:.4}; grip-limited flags differ on {gl_diff} of {} nodes",
        a.lap_length_m, b.lap_length_m, a.clock_time_s, b.clock_time_s, a.n()
    );
    assert!((a.lap_length_m - b.lap_length_m).abs() < 0.001 * a.lap_length_m);
    assert!((a.clock_time_s - b.clock_time_s).abs() < 0.02);
    assert!(dv < 0.05, "speed: km/h at half rate, interpolated");
    assert!(dal < 0.05 && dlong < 0.05);
    assert!(dg < 0.02 * a.curvature.rms_1pm);
    assert!(dth < 0.02);
    assert!(gl_diff <= a.n() / 50);
    // The split file's own resolution: five topics, speed at half the IMU rate.
    let s = Session::read(&split, &map).unwrap();
    assert_eq!(s.telemetry.base.key(), "accel_long");
    let rate = |k: &str| {
        s.telemetry
            .resolved
            .iter()
            .find(|r| r.signal.key() == k)
            .unwrap()
            .rate_hz
            .unwrap()
    };
    assert!((rate("accel_long") - 100.0).abs() < 0.5 && (rate("speed") - 50.0).abs() < 0.5);
}

/// Needs `../shared`: run by `shared_data` (one test per shared data set).
pub fn conformance_files_read_without_panic(shared: &Path) {
    let mut files = Vec::new();
    for d in std::fs::read_dir(shared.join("data/mcap-conformance")).unwrap() {
        let d = d.unwrap().path();
        if d.is_dir() {
            for f in std::fs::read_dir(&d).unwrap() {
                let f = f.unwrap().path();
                if f.extension().is_some_and(|e| e == "mcap") {
                    files.push(f);
                }
            }
        }
    }
    files.sort();
    assert!(files.len() > 50, "found {} conformance files", files.len());
    for f in &files {
        let out = Command::new(common::bin())
            .arg("ingest")
            .arg(f)
            .arg("--quiet")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{}: {err}", f.display());
        assert_eq!(err.trim_end().lines().count(), 1, "one-line reason: {err}");
        assert!(
            err.contains("no telemetry channel found"),
            "{}: {err}",
            f.display()
        );
        let out = Command::new(common::bin())
            .arg("inspect")
            .arg(f)
            .arg("--json")
            .output()
            .unwrap();
        assert_eq!(
            out.status.code(),
            Some(0),
            "inspect {}: {}",
            f.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        // The channel counts agree with the conformance suite's expected records.
        let expected: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(f.with_extension("json")).unwrap())
                .unwrap();
        let n_msgs = expected["records"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|r| r["type"] == "Message")
            .count() as u64;
        let got: u64 = v["channels"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c["message_count"].as_u64().unwrap())
            .sum();
        assert_eq!(got, n_msgs, "{}", f.display());
    }
    println!(
        "{} conformance files: ingest exit 2 with a one-line reason, inspect ok",
        files.len()
    );
}

#[test]
fn export_table_round_trips_through_polars() {
    use polars::prelude::*;
    let dir = common::tmp("export");
    let fixture = common::repo().join("fixtures/oval.mcap");
    for ext in ["parquet", "csv"] {
        let out = dir.join(format!("t.{ext}"));
        let st = Command::new(common::bin())
            .args(["ingest", "--quiet", "--no-solve", "--out-dir"])
            .arg(&dir)
            .arg("--export-table")
            .arg(&out)
            .arg(&fixture)
            .output()
            .unwrap();
        assert!(
            st.status.success(),
            "{}",
            String::from_utf8_lossy(&st.stderr)
        );
        let df = match ext {
            "parquet" => ParquetReader::new(std::fs::File::open(&out).unwrap())
                .finish()
                .unwrap(),
            _ => CsvReadOptions::default()
                .with_has_header(true)
                .try_into_reader_with_file_path(Some(out.clone()))
                .unwrap()
                .finish()
                .unwrap(),
        };
        for c in [
            "s_m",
            "t_s",
            "v_mps",
            "a_long_mps2",
            "a_lat_mps2",
            "a_p_mps2",
            "gamma_1pm",
            "throttle",
            "grip_limited",
        ] {
            assert!(df.column(c).is_ok(), "{ext}: column {c}");
        }
        let (_, t) = table(&fixture, &ChannelMap::canonical(), &TableOptions::default());
        assert_eq!(df.height(), t.n());
        let v = df.column("v_mps").unwrap().f64().unwrap();
        for (k, x) in v.into_no_null_iter().enumerate() {
            assert!((x - t.v_mps[k]).abs() < 1e-9);
        }
    }
}

#[test]
fn fixtures_are_reproducible() {
    // scripts/make-fixtures must rebuild the committed bytes.
    let dir = common::tmp("fixtures");
    let repo = common::repo();
    let out = dir.join("oval-split.mcap");
    let st = Command::new(common::bin())
        .args(["simulate", "--track"])
        .arg(repo.join("fixtures/tracks/oval.toml"))
        .args(["--laps", "2", "--seed", "3", "--layout", "split", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(st.status.success());
    assert!(
        std::fs::read(&out).unwrap()
            == std::fs::read(repo.join("fixtures/oval-split.mcap")).unwrap(),
        "fixtures/oval-split.mcap is stale: run scripts/make-fixtures"
    );
    let total: u64 = std::fs::read_dir(repo.join("fixtures"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.path().extension().is_some_and(|x| x == "mcap"))
        // `ingest` outputs beside a fixture are not fixtures.
        .filter(|e| !e.file_name().to_string_lossy().ends_with(".lapmcap.mcap"))
        .map(|e| e.metadata().unwrap().len())
        .sum();
    assert!(total < 2_000_000, "fixtures total {total} bytes");
}

#[test]
fn bad_input_exit_codes_and_untouched_input() {
    let dir = common::tmp("badinput");
    let run = |args: &[&str]| {
        let o = Command::new(common::bin()).args(args).output().unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        )
    };
    let fixture = common::repo().join("fixtures/gp.mcap");
    let before = std::fs::read(&fixture).unwrap();
    let f = fixture.to_str().unwrap();
    // Missing file.
    let (c, e) = run(&["ingest", "/nonexistent/lap.mcap"]);
    assert_eq!(c, Some(2));
    assert!(e.contains("/nonexistent/lap.mcap"), "{e}");
    // Not an MCAP file.
    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file at all").unwrap();
    let (c, e) = run(&["ingest", junk.to_str().unwrap()]);
    assert_eq!(c, Some(2), "{e}");
    assert!(e.contains("junk.mcap"));
    // Truncated MCAP.
    let trunc = dir.join("trunc.mcap");
    std::fs::write(&trunc, &before[..before.len() / 2]).unwrap();
    let (c, e) = run(&["ingest", trunc.to_str().unwrap()]);
    assert_eq!(c, Some(2), "{e}");
    // An out-lap asked for by number.
    let (c, e) = run(&["ingest", f, "--lap", "0"]);
    assert_eq!(c, Some(2));
    assert!(
        e.contains("out-lap") && e.contains("complete laps: 1, 2"),
        "{e}"
    );
    // A map naming a field that is not there.
    let map = dir.join("bad.toml");
    std::fs::write(&map, "[speed]\ntopic='/vehicle/telemetry'\nfield='speed_kph'\n[accel_long]\ntopic='/vehicle/telemetry'\nfield='accel_long_mps2'\n[accel_lat]\ntopic='/vehicle/telemetry'\nfield='accel_lat_mps2'\n[throttle]\ntopic='/vehicle/telemetry'\nfield='throttle'\n").unwrap();
    let (c, e) = run(&["ingest", f, "--map", map.to_str().unwrap()]);
    assert_eq!(c, Some(2));
    assert!(e.contains("speed") && e.contains("speed_kph"), "{e}");
    // A vehicle with an unknown key.
    let veh = dir.join("v.toml");
    std::fs::write(
        &veh,
        std::fs::read_to_string(common::repo().join("fixtures/vehicles/simple-gt.toml"))
            .unwrap()
            .replace("mass_kg", "mass"),
    )
    .unwrap();
    let (c, e) = run(&["ingest", f, "--vehicle", veh.to_str().unwrap()]);
    assert_eq!(c, Some(2));
    assert!(e.contains("v.toml") && e.contains("mass"), "{e}");
    assert_eq!(std::fs::read(&fixture).unwrap(), before, "input untouched");
}

#[test]
fn indexed_and_linear_reads_agree() {
    // The same telemetry without a summary section is read linearly, with identical results.
    let dir = common::tmp("linear");
    let track = SimTrack::load(&common::repo().join("fixtures/tracks/oval.toml")).unwrap();
    let session = sim::simulate(
        &track,
        &Vehicle::f1_hybrid(),
        &SimOptions {
            laps: 1,
            ..Default::default()
        },
    )
    .unwrap();
    let indexed = dir.join("indexed.mcap");
    sim::write::write_mcap(&indexed, &session, Layout::Canonical, T0).unwrap();
    // Rewrite without summary (and without chunks) using the mcap writer directly.
    let plain = dir.join("plain.mcap");
    {
        let data = std::fs::read(&indexed).unwrap();
        let f = std::io::BufWriter::new(std::fs::File::create(&plain).unwrap());
        let mut w = mcap::WriteOptions::new()
            .use_chunks(false)
            .emit_summary_records(false)
            .emit_summary_offsets(false)
            .emit_statistics(false)
            .emit_chunk_indexes(false)
            .emit_message_indexes(false)
            .create(f)
            .unwrap();
        for m in mcap::MessageStream::new(&data).unwrap() {
            w.write(&m.unwrap()).unwrap();
        }
        w.finish().unwrap();
    }
    let a = Session::read(&indexed, &ChannelMap::canonical()).unwrap();
    let b = Session::read(&plain, &ChannelMap::canonical()).unwrap();
    assert!(a.telemetry.stats.indexed && !b.telemetry.stats.indexed);
    assert_eq!(a.telemetry.t, b.telemetry.t);
    assert_eq!(a.telemetry.cols, b.telemetry.cols);
}
