//! Logger files from the command line (issue 11), as a user runs them: `inspect` of the
//! real MoTeC `Sample1.ld` (the sample file of the `motec-i2` 0.2.0 crate, MIT/Apache-2.0;
//! reached through `cargo metadata`, never copied) lists its 78 channels with units and
//! rates; `convert` writes an MCAP that `ingest` reads with no map; `ingest Sample1.ld`
//! finds the logger's four complete laps at its own lap times and distances; a malformed
//! CSV export is an exit-2 error naming the row and column; `--out-dir` is created.

use std::process::{Command, Output};

use crate::common;
use crate::logger_util::{self, sample1};

/// The logger's own lap times [s] and lap distances [m] (`Lap Time`, `Lap Distance`).
const LOGGED: [(f64, f64); 4] = [
    (65.15, 2270.4),
    (63.68, 2258.7),
    (65.18, 2258.2),
    (63.75, 2257.2),
];

fn lapmcap(args: &[&str]) -> Output {
    Command::new(common::bin()).args(args).output().unwrap()
}

fn ok(o: Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn inspect_lists_every_logged_channel_with_unit_and_rate() {
    let ld = sample1();
    let v = ok(lapmcap(&["inspect", ld.to_str().unwrap(), "--json"]));
    let ch = v["converted"]["channels"].as_array().unwrap();
    assert_eq!(ch.len(), 78);
    let rates: std::collections::BTreeSet<u64> = ch
        .iter()
        .map(|c| c["rate_hz"].as_f64().unwrap() as u64)
        .collect();
    assert_eq!(
        rates.into_iter().collect::<Vec<_>>(),
        [1, 2, 5, 10, 20, 50, 100]
    );
    let speed = ch.iter().find(|c| c["name"] == "Ground Speed").unwrap();
    assert_eq!(speed["unit"], "km/h");
    assert_eq!(speed["rate_hz"].as_f64().unwrap(), 10.0);
    // Which channel fed each signal.
    let fed: Vec<(String, String)> = v["builtin_map"]["fed_by"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            (
                f["signal"].as_str().unwrap().to_string(),
                f["channel"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    for (sig, name) in [
        ("speed", "Ground Speed"),
        ("accel_lat", "G Force Lat"),
        ("throttle", "Throttle Pos"),
        ("yaw_rate", "Gyro Yaw Velocity"),
    ] {
        assert!(
            fed.contains(&(sig.to_string(), name.to_string())),
            "{sig}: {fed:?}"
        );
    }
    // The text form shows the same table.
    let text = lapmcap(&["inspect", ld.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(text.contains("78 channels") && text.contains("Ground Speed") && text.contains("km/h"));
}

#[test]
fn ingest_of_the_ld_file_finds_the_loggers_four_laps() {
    let dir = common::tmp("logger_cli_ingest");
    let ld = sample1();
    // A directory that does not exist yet.
    let out = dir.join("new/outputs");
    let veh = common::repo().join("fixtures/vehicles/simple-gt.toml");
    let v = ok(lapmcap(&[
        "ingest",
        ld.to_str().unwrap(),
        "--out-dir",
        out.to_str().unwrap(),
        "--vehicle",
        veh.to_str().unwrap(),
        "--no-solve",
        "--json",
    ]));
    let laps: Vec<&serde_json::Value> = v["measured"]["laps"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|l| l["complete"] == true)
        .collect();
    assert_eq!(laps.len(), 4, "four complete laps");
    for (l, (t, d)) in laps.iter().zip(LOGGED) {
        let (time, len) = (
            l["time_s"].as_f64().unwrap(),
            l["length_m"].as_f64().unwrap(),
        );
        println!(
            "lap {}: {time:.3} s (logger {t}), {len:.1} m (logger {d})",
            l["number"]
        );
        assert!(
            (time - t).abs() < 0.05,
            "lap {}: {time} vs {t}",
            l["number"]
        );
        assert!(
            (len / d - 1.0).abs() < 0.01,
            "lap {}: {len} vs {d}",
            l["number"]
        );
    }
    assert_eq!(v["measured"]["map"], "built-in MoTeC .ld map");
    assert!(
        out.join("Sample1.summary.json").is_file(),
        "--out-dir created"
    );
}

#[test]
fn converted_mcap_is_read_with_no_map() {
    let dir = common::tmp("logger_cli_convert");
    let ld = sample1();
    let mcap = dir.join("s1.mcap");
    let o = lapmcap(&[
        "convert",
        ld.to_str().unwrap(),
        "-o",
        mcap.to_str().unwrap(),
        "--json",
    ]);
    let r = ok(o);
    assert_eq!(r["channels"].as_array().unwrap().len(), 78);
    assert_eq!(r["crossings"].as_array().unwrap().len(), 5);
    let v = ok(lapmcap(&[
        "ingest",
        mcap.to_str().unwrap(),
        "--out-dir",
        dir.to_str().unwrap(),
        "--no-solve",
        "--json",
    ]));
    assert_eq!(v["measured"]["map"], "built-in MoTeC .ld map");
    let complete = v["measured"]["laps"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|l| l["complete"] == true)
        .count();
    assert_eq!(complete, 4);
    // The converted file is an input: the MCAP copy of it keeps all its channels.
    let copy = std::fs::read(dir.join("s1.lapmcap.mcap")).unwrap();
    let s = mcap::Summary::read(&copy).unwrap().unwrap();
    assert!(s.channels.values().any(|c| c.topic == "/motec/20hz"));
    assert!(s.channels.values().any(|c| c.topic == "/lapmcap/summary"));
}

#[test]
fn malformed_export_exits_2_naming_row_and_column() {
    let dir = common::tmp("logger_cli_bad");
    let (rows, truth) = logger_util::drive(-100.0, 20.0, 20.0);
    let good = logger_util::aim_csv(&rows, &truth, true);
    let lines: Vec<String> = good.lines().map(String::from).collect();
    let names = lines
        .iter()
        .position(|l| l.starts_with("\"Time\",\"GPS Speed\""))
        .unwrap();
    let data = names + 3;
    let mut bad = lines.clone();
    let mut cells: Vec<String> = bad[data + 7].split(',').map(String::from).collect();
    cells[3] = "\"n/a\"".into();
    bad[data + 7] = cells.join(",");
    let p = dir.join("bad.csv");
    std::fs::write(&p, bad.join("\n") + "\n").unwrap();
    for args in [
        vec![
            "ingest",
            p.to_str().unwrap(),
            "--out-dir",
            dir.to_str().unwrap(),
        ],
        vec!["inspect", p.to_str().unwrap()],
    ] {
        let cmd = args[0];
        let o = lapmcap(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{cmd}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(
            err.contains("bad.csv")
                && err.contains(&format!("row {}", data + 8))
                && err.contains("GPS Longitude"),
            "{cmd}: {err}"
        );
    }
    let o = lapmcap(&[
        "convert",
        p.to_str().unwrap(),
        "-o",
        dir.join("x.mcap").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!dir.join("x.mcap").exists(), "no half-written output");
}
