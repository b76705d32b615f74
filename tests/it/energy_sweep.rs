//! `lapmcap sweep` (issue 22) end to end: the lap time T*(E_f, ΔE_b) of Problem 1 over
//! a grid of fuel and battery targets on Silverstone (shared racing line, the shared
//! f1-hybrid car, the fixtures' F1 envelope). Every point tight; T non-increasing in
//! fuel, non-decreasing in the battery delta and convex along both; every interior
//! point's duals inside the backward/forward differences of the sweep (the subgradient
//! bound); at three interior points the duals against central differences of ±0.2 MJ.
//! The suite runs the 7 × 5 grid at 10 m (`shared_data`); the 5 m grid of the issue's
//! acceptance is `silverstone_sweep_at_5_m` (ignored in the suite: about a minute
//! alone, longer beside other tests; `cargo test --release --test it -- --ignored
//! energy_sweep`). Also the contract's bad input: a downward range or a count of 0 is
//! exit 2 naming the flag; the CSV, Parquet and plots are written.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::common;
use crate::ocp_util::{f1_envelope, oval_profile, raceline, write_envelope, write_profile};
use lapmcap::lap::GridProfile;
use lapmcap::ocp::{solve, Problem, SolveOptions};
use lapmcap::vehicle::Vehicle;

fn run(args: &[&str]) -> Output {
    Command::new(common::bin())
        .arg("sweep")
        .args(args)
        .output()
        .expect("run lapmcap")
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Runs the sweep CLI on `prof` and checks the acceptance of issue 22 on its points.
fn sweep_acceptance(shared: &Path, prof: &GridProfile, ds: f64, tag: &str) {
    let dir = common::tmp(tag);
    let csv = write_profile(&dir, "silverstone", prof);
    let env = write_envelope(&dir, &f1_envelope());
    let veh = shared.join("vehicles/f1-hybrid.toml");
    let out = dir.join("sweep.json");
    let t0 = std::time::Instant::now();
    let o = run(&[
        "--curvature",
        s(&csv),
        "--ds",
        &ds.to_string(),
        "--envelope",
        s(&env),
        "--vehicle",
        s(&veh),
        "--fuel-mj",
        "60:90:7",
        "--battery-delta-mj",
        "-2:0:5",
        "--json",
        s(&out),
        "-q",
    ]);
    let wall = t0.elapsed().as_secs_f64();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).expect("json")).expect("json");
    assert_eq!(j["schema_version"], "1.0.0");
    let pts = j["points"].as_array().expect("points");
    assert_eq!(pts.len(), 35);
    println!(
        "{tag}: 35 points in {wall:.1} s: {} persistent, {} full path",
        j["paths"]["persistent"], j["paths"]["full"]
    );
    let key = |f: f64, b: f64| ((f * 1000.0).round() as i64, (b * 1000.0).round() as i64);
    let mut at: HashMap<(i64, i64), (f64, f64, f64)> = HashMap::new();
    for p in pts {
        assert_eq!(p["tight"], true, "{p}");
        let g = |k: &str| p[k].as_f64().unwrap_or_else(|| panic!("{k} in {p}"));
        at.insert(
            key(g("fuel_mj"), g("battery_delta_mj")),
            (
                g("lap_time_s"),
                g("dT_dfuel_s_per_mj"),
                g("dT_dbattery_s_per_mj"),
            ),
        );
    }
    let fuel: Vec<f64> = (0..7).map(|i| 60.0 + 5.0 * i as f64).collect();
    let batt: Vec<f64> = (0..5).map(|i| -2.0 + 0.5 * i as f64).collect();
    let pt = |f: f64, b: f64| at[&key(f, b)];
    // The front bends: about −0.5 s/MJ at 60 MJ, 0 at 90 MJ.
    let d60 = pt(60.0, -1.0).1;
    assert!((-0.6..-0.4).contains(&d60), "dT/dE_f at 60 MJ: {d60}");
    assert!(pt(90.0, -1.0).1.abs() < 1e-3, "{:?}", pt(90.0, -1.0));
    for f in [85.0, 90.0] {
        println!(
            "{tag}: battery dual at ({f}, -1): {:+.6} s/MJ",
            pt(f, -1.0).2
        );
    }
    let mut worst_sub = f64::INFINITY;
    let mut worst_free = f64::INFINITY;
    for &b in &batt {
        for i in 0..fuel.len() {
            let (t, dual, _) = pt(fuel[i], b);
            let tol = 1e-6 * t;
            if i + 1 < fuel.len() {
                let tn = pt(fuel[i + 1], b).0;
                assert!(
                    tn <= t + tol,
                    "T rises with fuel at ({}, {b}): {t} → {tn}",
                    fuel[i]
                );
            }
            if i > 0 && i + 1 < fuel.len() {
                let (tm, tp, h) = (pt(fuel[i - 1], b).0, pt(fuel[i + 1], b).0, 5.0);
                assert!(
                    tp - 2.0 * t + tm >= -tol,
                    "not convex in fuel at ({}, {b})",
                    fuel[i]
                );
                // Subgradient: T(f ± h) ≥ T(f) ± dual·h.
                let slack = (tp - t - dual * h).min(tm - t + dual * h);
                worst_sub = worst_sub.min(slack / t);
                assert!(
                    slack >= -tol,
                    "fuel dual {dual} outside [{}, {}] at ({}, {b})",
                    (t - tm) / h,
                    (tp - t) / h,
                    fuel[i]
                );
            }
        }
    }
    for &f in &fuel {
        for j in 0..batt.len() {
            let (t, dfuel, dual) = pt(f, batt[j]);
            let tol = 1e-6 * t;
            if j + 1 < batt.len() {
                let tn = pt(f, batt[j + 1]).0;
                assert!(
                    tn >= t - tol,
                    "T falls with battery delta at ({f}, {})",
                    batt[j]
                );
            }
            if j > 0 && j + 1 < batt.len() {
                let (tm, tp, h) = (pt(f, batt[j - 1]).0, pt(f, batt[j + 1]).0, 0.5);
                assert!(
                    tp - 2.0 * t + tm >= -tol,
                    "not convex in battery at ({f}, {})",
                    batt[j]
                );
                let slack = (tp - t - dual * h).min(tm - t + dual * h);
                // Where fuel does not bind too: there the dual is the lap time's alone
                // (`ocp/sensitivity.rs`), not the one solve's, which prices the fuel
                // that charging burns.
                if dfuel.abs() < 1e-6 {
                    worst_free = worst_free.min(slack / t);
                } else {
                    worst_sub = worst_sub.min(slack / t);
                }
                assert!(
                    slack >= -tol,
                    "battery dual {dual} outside [{}, {}] at ({f}, {})",
                    (t - tm) / h,
                    (tp - t) / h,
                    batt[j]
                );
            }
        }
    }
    println!("{tag}: worst subgradient slack where fuel binds: {worst_sub:.2e}·T, where it does not (battery): {worst_free:.2e}·T");
    // Central differences of ±0.2 MJ at three interior points where the front is smooth.
    let base = Vehicle::from_file(&veh).expect("vehicle");
    let lap = |f: f64, b: f64| {
        let mut v = base.clone();
        let t = v.targets.as_mut().expect("targets");
        t.fuel_energy_j = f * 1e6;
        t.batt_delta_j = b * 1e6;
        solve(
            prof,
            &v,
            Problem::P1(f1_envelope()),
            &SolveOptions::default(),
        )
        .expect("solve")
        .lap_time_s
    };
    let h = 0.2;
    for (f, b) in [(60.0, -1.0), (65.0, -1.0), (70.0, -1.0)] {
        let (_, df, db) = pt(f, b);
        let cf = (lap(f + h, b) - lap(f - h, b)) / (2.0 * h);
        let cb = (lap(f, b + h) - lap(f, b - h)) / (2.0 * h);
        for (name, dual, cd) in [("fuel", df, cf), ("battery", db, cb)] {
            println!("{tag}: ({f}, {b}) {name}: dual {dual:+.5} s/MJ, central difference {cd:+.5}");
            assert!(
                (dual - cd).abs() <= (0.02 * cd.abs()).max(1e-3),
                "({f}, {b}) {name}: dual {dual} vs central difference {cd}"
            );
        }
    }
}

/// The 7 × 5 sweep at 10 m: run by `shared_data`.
pub fn silverstone_sweep_at_10_m(shared: &Path) {
    let prof = raceline(shared, "Silverstone", 10.0);
    sweep_acceptance(shared, &prof, 10.0, "energy_sweep_10m");
}

/// The acceptance grid: 7 × 5 at 5 m.
#[test]
#[ignore = "about a minute of both cores; run with --ignored (scripts/bench-sweep checks the same grid)"]
fn silverstone_sweep_at_5_m() {
    let Some(shared) = common::shared("energy_sweep::silverstone_sweep_at_5_m") else {
        return;
    };
    let prof = raceline(&shared, "Silverstone", 5.0);
    sweep_acceptance(&shared, &prof, 5.0, "energy_sweep_5m");
}

fn small_inputs(tag: &str) -> (PathBuf, PathBuf, PathBuf) {
    let dir = common::tmp(tag);
    let csv = write_profile(&dir, "oval", &oval_profile(10.0));
    let env = write_envelope(&dir, &f1_envelope());
    (dir, csv, env)
}

#[test]
fn bad_ranges_are_exit_2_naming_the_flag() {
    let (_dir, csv, env) = small_inputs("energy_sweep_bad");
    for (flag, value, why) in [
        ("--fuel-mj", "90:60:7", "upwards"),
        ("--fuel-mj", "60:90:0", "at least 1"),
        ("--battery-delta-mj", "0:-1:3", "upwards"),
        ("--kappa", "0.9:1.0", "A:B:N"),
    ] {
        let mut args = vec!["--curvature", s(&csv), "--envelope", s(&env)];
        if flag != "--fuel-mj" {
            args.extend(["--fuel-mj", "10"]);
        }
        args.extend([flag, value]);
        let o = run(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{flag} {value}: {err}");
        assert!(
            err.contains(flag) && err.contains(why),
            "{flag} {value}: {err}"
        );
    }
    // A kappa of 0 is bad model data: exit 2, before any solve.
    let o = run(&[
        "--curvature",
        s(&csv),
        "--envelope",
        s(&env),
        "--fuel-mj",
        "10",
        "--kappa",
        "0",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("kappa"), "{err}");
}

#[test]
fn tables_and_plots_are_written_and_a_failed_point_is_exit_3() {
    let (dir, csv, env) = small_inputs("energy_sweep_outputs");
    let (tab, pq, plots) = (dir.join("p.csv"), dir.join("p.parquet"), dir.join("plots"));
    // 0.5 MJ of fuel cannot drive a lap of the oval: that point fails, the others solve.
    let o = run(&[
        "--curvature",
        s(&csv),
        "--envelope",
        s(&env),
        "--fuel-mj",
        "0.5:12.5:3",
        "--battery-delta-mj",
        "-0.5:0:2",
        "--kappa",
        "0.95:1:2",
        "--mass-kg",
        "780:800:2",
        "--csv",
        s(&tab),
        "--parquet",
        s(&pq),
        "--out",
        s(&plots),
        "--json",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let j: serde_json::Value = serde_json::from_str(&text).expect("json on stdout");
    let pts = j["points"].as_array().expect("points");
    assert_eq!(pts.len(), 24);
    for p in pts {
        let fuel = p["fuel_mj"].as_f64().unwrap();
        if fuel < 1.0 {
            assert!(p["lap_time_s"].is_null(), "{p}");
            assert_eq!(p["status"], "infeasible", "{p}");
            assert_eq!(p["error_exit_code"], 3);
        } else {
            assert_eq!(p["tight"], true, "{p}");
        }
    }
    // More grip is faster at the same targets.
    let t = |f: f64, k: f64| {
        pts.iter()
            .find(|p| {
                p["fuel_mj"] == f
                    && p["kappa"] == k
                    && p["battery_delta_mj"] == 0.0
                    && p["mass_kg"] == 800.0
            })
            .and_then(|p| p["lap_time_s"].as_f64())
            .expect("point")
    };
    assert!(t(12.5, 1.0) < t(12.5, 0.95));
    let csv_text = std::fs::read_to_string(&tab).expect("csv");
    assert!(csv_text.starts_with(
        "fuel_mj,battery_delta_mj,kappa,mass_kg,lap_time_s,dT_dfuel_s_per_mj,dT_dbattery_s_per_mj,status,tight"
    ));
    assert_eq!(csv_text.lines().count(), 25);
    // A lighter car is faster.
    let m = |mass: f64| {
        pts.iter()
            .find(|p| {
                p["fuel_mj"] == 12.5
                    && p["kappa"] == 1.0
                    && p["battery_delta_mj"] == 0.0
                    && p["mass_kg"] == mass
            })
            .and_then(|p| p["lap_time_s"].as_f64())
            .expect("point")
    };
    assert!(m(780.0) < m(800.0));
    assert!(std::fs::read(&pq).expect("parquet").starts_with(b"PAR1"));
    // The document against its JSON Schema (with the reference Python's jsonschema).
    let doc = dir.join("doc.json");
    std::fs::write(&doc, text.as_bytes()).expect("write doc");
    if let Some(py) = common::python("energy_sweep::sweep_json_matches_its_schema") {
        let schema = common::repo().join("schemas/lapmcap.sweep.schema.json");
        let script = "import json, sys, jsonschema\n\
            s = json.load(open(sys.argv[1]))\n\
            jsonschema.Draft202012Validator.check_schema(s)\n\
            v = jsonschema.Draft202012Validator(s)\n\
            d = json.load(open(sys.argv[2]))\n\
            v.validate(d)\n\
            d['points'][0]['path'] = 'other'\n\
            print(sorted({e.validator for e in v.iter_errors(d)}))\n";
        let o = Command::new(py)
            .args(["-c", script, s(&schema), s(&doc)])
            .output()
            .expect("python");
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "{out}{}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert_eq!(out.trim(), "['enum']");
    }
    for name in ["sweep_front", "sweep_marginal"] {
        let png = std::fs::read(plots.join(format!("{name}.png"))).expect("png");
        assert!(png.starts_with(b"\x89PNG"));
        let svg = std::fs::read_to_string(plots.join(format!("{name}.svg"))).expect("svg");
        assert!(svg.contains("<svg"));
    }
}

/// With a logged lap, the sweep studies it as `ingest` does (its grid, fitted envelope
/// and car): at the vehicle's own targets it finds `ingest`'s Problem 1 lap time.
#[test]
fn a_logged_lap_sweeps_as_ingest_studies_it() {
    let dir = common::tmp("energy_sweep_lap");
    let oval = common::repo().join("fixtures/oval.mcap");
    let o = run(&[s(&oval), "--fuel-mj", "15:75:2", "--json"]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("sweep json");
    assert_eq!(j["envelope_source"], "fit");
    let pts = j["points"].as_array().expect("points");
    assert_eq!(pts.len(), 2);
    let ing = Command::new(common::bin())
        .args(["ingest", s(&oval), "--json", "--out-dir", s(&dir)])
        .output()
        .expect("ingest");
    assert!(
        ing.status.success(),
        "{}",
        String::from_utf8_lossy(&ing.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&ing.stdout).expect("ingest json");
    let t_ingest = r["optimal"]["p1"]["lap_time_s"]
        .as_f64()
        .expect("p1 lap time");
    let t75 = pts[1]["lap_time_s"].as_f64().expect("lap time");
    assert!(
        (t75 - t_ingest).abs() <= 1e-6 * t_ingest,
        "sweep {t75} vs ingest {t_ingest}"
    );
    assert_eq!(j["ds_m"], r["optimal"]["p1"]["ds_m"]);
    // 15 MJ binds on this lap: slower, with a negative marginal value of fuel.
    let t15 = pts[0]["lap_time_s"].as_f64().expect("lap time");
    assert!(t15 > t75, "{t15} vs {t75}");
    assert!(pts[0]["dT_dfuel_s_per_mj"].as_f64().unwrap() < 0.0);
}

/// Sweeps the 10 m oval at `fuel` × `battery` into `dir` (`dir/sweep.json`, the plots and
/// the recording in `dir/plots`) and returns the document, the plots' directory and the
/// exit code (3 when a point failed: the outputs are written either way).
pub fn oval_sweep(dir: &Path, fuel: &str, battery: &str) -> (PathBuf, PathBuf, Option<i32>) {
    let csv = write_profile(dir, "oval", &oval_profile(10.0));
    let env = write_envelope(dir, &f1_envelope());
    let (json, plots) = (dir.join("sweep.json"), dir.join("plots"));
    let o = run(&[
        "--curvature",
        s(&csv),
        "--envelope",
        s(&env),
        "--fuel-mj",
        fuel,
        "--battery-delta-mj",
        battery,
        "--json",
        s(&json),
        "--out",
        s(&plots),
        "-q",
    ]);
    assert!(
        json.is_file(),
        "no sweep document: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    (json, plots, o.status.code())
}
