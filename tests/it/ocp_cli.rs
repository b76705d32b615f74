//! `lapmcap solve` end to end (DESIGN.md, CLI contract): the JSON fields, Problem 3's
//! v_max column, and the exit codes 2 (bad input, naming file/row/column) and 3
//! (infeasible, naming the constraint family).

use crate::common;
use crate::ocp_util;

use std::path::Path;
use std::process::{Command, Output};

/// An oval: two 400 m straights joined by two 90 m-radius half circles, at 10 m.
fn oval_csv(dir: &Path, with_vmax: bool) -> std::path::PathBuf {
    let (l, r, ds) = (400.0, 90.0, 10.0);
    let arc = std::f64::consts::PI * r;
    let lap = 2.0 * (l + arc);
    let n = (lap / ds).round() as usize;
    let h = lap / n as f64;
    let mut text = String::from(if with_vmax {
        "s_m,gamma_1pm,slope_rad,v_max_mps\n"
    } else {
        "s_m,gamma_1pm\n"
    });
    for k in 0..n {
        let s = k as f64 * h;
        let x = s % (l + arc);
        let g = if x < l { 0.0 } else { 1.0 / r };
        if with_vmax {
            // Bound the apex of each bend, leave the rest free (empty cell).
            let vm = if (x - (l + arc / 2.0)).abs() < h {
                "30.0".to_string()
            } else {
                String::new()
            };
            text.push_str(&format!("{s},{g},0,{vm}\n"));
        } else {
            text.push_str(&format!("{s},{g}\n"));
        }
    }
    let p = dir.join(if with_vmax {
        "oval_vmax.csv"
    } else {
        "oval.csv"
    });
    std::fs::write(&p, text).expect("write csv");
    p
}

fn run(args: &[&str]) -> Output {
    Command::new(common::bin())
        .arg("solve")
        .args(args)
        .output()
        .expect("run lapmcap")
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

#[test]
fn solve_writes_the_contract_json() {
    let dir = common::tmp("ocp_cli_json");
    let csv = oval_csv(&dir, false);
    let env = ocp_util::write_envelope(&dir, &ocp_util::f1_envelope());
    let out = dir.join("out.json");
    let o = run(&[
        "--curvature",
        s(&csv),
        "--ds",
        "10",
        "--envelope",
        s(&env),
        "--problem",
        "p1",
        "--json",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).expect("json file")).expect("json");
    let t = j["lap_time_s"].as_f64().expect("lap_time_s number");
    assert!(t > 20.0 && t < 60.0, "{t}");
    for k in ["c1", "c2", "c3", "r_pos", "r_neg"] {
        assert!(j["envelope"][k].is_number(), "envelope.{k}");
    }
    assert!(j["solver"]["status"]
        .as_str()
        .expect("status")
        .contains("Solved"));
    assert!(j["solver"]["iterations"].as_u64().expect("iterations") > 0);
    assert!(j["solver"]["solve_time_s"].as_f64().expect("solve time") > 0.0);
    // DESIGN.md's tightness rule: (5) and (13) within 1e-6, the loss cones within 1e-6
    // of their rating or at most 1 kJ of slack energy over the lap.
    let gap = j["solver"]["max_relaxation_gap"].as_f64().expect("gap");
    let slack = j["solver"]["relaxation_slack_j"]
        .as_f64()
        .expect("slack energy");
    assert!(j["gaps"]["lethargy"].as_f64().expect("(5)") < 1e-6);
    assert!(j["gaps"]["kinetic_energy"].as_f64().expect("(13)") < 1e-6);
    assert!(gap < 1e-6 || slack <= 1e3, "gap {gap}, slack {slack} J");
    // What this lap reaches: with the fuel and MGU-K as per-node increments the MGU-H
    // cone ends at 1.95e-5 of its rating (34 J over the lap); cumulative states, 1e-5.
    assert!(gap < 3e-5 && slack < 100.0, "gap {gap}, slack {slack} J");
    assert_eq!(j["solver"]["path"], "one solve");
    assert_eq!(j["powertrain"], "f1-hybrid");
    assert_eq!(j["problem"], "p1");
    let n = j["s_m"].as_array().expect("s_m").len();
    assert_eq!(j["v_mps"].as_array().expect("v_mps").len(), n);
    assert_eq!(n, 137, "2·(400 m + π·90 m) at 10 m");

    // Without --json the JSON goes to stdout; Problem 3 reads the v_max column.
    let csv = oval_csv(&dir, true);
    let veh = ocp_util::vehicle_file("simple-gt");
    let o = run(&[
        "--curvature",
        s(&csv),
        "--ds",
        "10",
        "--vehicle",
        s(&veh),
        "--envelope",
        s(&env),
        "--problem",
        "p3",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("stdout json");
    let v: Vec<f64> = j["v_mps"]
        .as_array()
        .expect("v")
        .iter()
        .filter_map(|x| x.as_f64())
        .collect();
    let vmin = v.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!((vmin - 30.0).abs() < 1e-3, "bounded apex speed {vmin}");
    assert_eq!(j["problem"], "p3");
}

#[test]
fn bad_input_exits_2_naming_the_file() {
    let dir = common::tmp("ocp_cli_bad");
    let env = ocp_util::write_envelope(&dir, &ocp_util::f1_envelope());
    let csv = dir.join("bad.csv");
    std::fs::write(&csv, "s_m,gamma_1pm\n0,0\n10,zero\n20,0\n").expect("write");
    let o = run(&[
        "--curvature",
        s(&csv),
        "--envelope",
        s(&env),
        "--problem",
        "p1",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("bad.csv") && err.contains("line 3") && err.contains("gamma_1pm"),
        "{err}"
    );

    let good = oval_csv(&dir, false);
    let o = run(&[
        "--curvature",
        s(&good),
        "--envelope",
        s(&dir.join("missing.json")),
        "--problem",
        "p1",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.json"));

    let envbad = dir.join("env_bad.json");
    std::fs::write(&envbad, r#"{"c1":1,"c2":0,"c3":1,"r_pos":0.5}"#).expect("write");
    let o = run(&[
        "--curvature",
        s(&good),
        "--envelope",
        s(&envbad),
        "--problem",
        "p1",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("r_neg"));

    // Outside the SOCP's exactness domain (issue 21): a hand-written c2 < 0.
    let inexact = dir.join("env_c2.json");
    std::fs::write(
        &inexact,
        r#"{"c1":0.0,"c2":-0.076,"c3":14.0,"r_pos":0.5,"r_neg":0.9}"#,
    )
    .expect("write");
    let o = run(&[
        "--curvature",
        s(&good),
        "--envelope",
        s(&inexact),
        "--problem",
        "p1",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("env_c2.json: c2:") && err.contains("exact") && err.lines().count() == 1,
        "{err}"
    );

    // The combined shape: ρ in [1, √2] solves (and is written back), ρ outside is refused.
    let combined = dir.join("env_rho.json");
    std::fs::write(
        &combined,
        r#"{"c1":0.0,"c2":0.0,"c3":14.0,"r_pos":0.5,"r_neg":0.9,"rho":1.2}"#,
    )
    .expect("write");
    let out_rho = dir.join("rho.json");
    let o = run(&[
        "--curvature",
        s(&good),
        "--envelope",
        s(&combined),
        "--problem",
        "p1",
        "--json",
        s(&out_rho),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out_rho).expect("json file")).expect("json");
    assert_eq!(j["envelope"]["rho"].as_f64(), Some(1.2));
    assert!(j["gaps"]["kinetic_energy"].as_f64().expect("(13)") < 1e-6);
    std::fs::write(
        &combined,
        r#"{"c1":0.0,"c2":0.0,"c3":14.0,"r_pos":0.5,"r_neg":0.9,"rho":1.6}"#,
    )
    .expect("write");
    let o = run(&[
        "--curvature",
        s(&good),
        "--envelope",
        s(&combined),
        "--problem",
        "p1",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("env_rho.json: rho:") && err.contains("[1, √2]") && err.lines().count() == 1,
        "{err}"
    );

    let o = run(&[
        "--curvature",
        s(&good),
        "--envelope",
        s(&env),
        "--problem",
        "p2",
    ]);
    assert_eq!(o.status.code(), Some(2), "unknown problem is a usage error");
}

#[test]
fn infeasible_target_exits_3_naming_the_family() {
    let dir = common::tmp("ocp_cli_infeasible");
    let env = ocp_util::write_envelope(&dir, &ocp_util::f1_envelope());
    let csv = oval_csv(&dir, false);
    let text = std::fs::read_to_string(ocp_util::vehicle_file("f1-hybrid")).expect("vehicle");
    let text = text.replace("fuel_energy_j = 75.0e6", "fuel_energy_j = 1.0e6");
    let veh = dir.join("thirsty.toml");
    std::fs::write(&veh, text).expect("write vehicle");
    let o = run(&[
        "--curvature",
        s(&csv),
        "--ds",
        "10",
        "--vehicle",
        s(&veh),
        "--envelope",
        s(&env),
        "--problem",
        "p1",
    ]);
    assert_eq!(o.status.code(), Some(3));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("infeasible") && err.contains("fuel energy target"),
        "{err}"
    );
    assert!(o.stdout.is_empty(), "no lap on stdout");
}
