//! `lapmcap compare` over the fixtures: exit codes with loose and tight checks, the JUnit
//! (parsed by Python's expat-based XML parser) and the Markdown, a baseline with the grip
//! scaled by κ = 1.02, a refused baseline of another schema major version, `--laps all`
//! against single laps, where the time went on a lap braked 15 m early into one corner,
//! and the summary file validated against its JSON Schema with `jsonschema`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::common;

fn fixture(name: &str) -> PathBuf {
    common::repo().join("fixtures").join(name)
}

fn run(args: &[&str]) -> Output {
    Command::new(common::bin())
        .args(args)
        .output()
        .expect("run lapmcap")
}

fn code(o: &Output) -> i32 {
    o.status.code().unwrap_or(-1)
}

fn text(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn compare_gates_the_fixtures_with_junit_and_markdown() {
    let dir = common::tmp("compare_gate");
    let (gp, oval) = (fixture("gp.mcap"), fixture("oval.mcap"));
    let loose = dir.join("loose.toml");
    std::fs::write(
        &loose,
        "version = 1\n[p1]\nmax_lap_time_delta_s = 2.0\nmax_dv_rms_mps = 2.0\n[p3]\nmax_lap_time_delta_pct = 1.0\nmax_dv_abs_mps = 5.0\n",
    )
    .unwrap();
    let (junit, md) = (dir.join("loose.xml"), dir.join("loose.md"));
    let o = run(&[
        "compare",
        s(&gp),
        s(&oval),
        "--checks",
        s(&loose),
        "--junit",
        s(&junit),
        "--markdown",
        s(&md),
    ]);
    assert_eq!(
        code(&o),
        0,
        "{}{}",
        text(&o),
        String::from_utf8_lossy(&o.stderr)
    );
    let out = text(&o);
    // One line per lap and check: 2 laps × (2 + 2) checks.
    assert_eq!(
        out.lines().filter(|l| l.starts_with("PASS  ")).count(),
        8,
        "{out}"
    );
    assert!(
        out.contains("compare: 2 laps, 8 checks, 8 passed, 0 failed"),
        "{out}"
    );
    let markdown = std::fs::read_to_string(&md).unwrap();
    for lap in ["### gp.mcap lap 1", "### oval.mcap lap 1"] {
        assert!(markdown.contains(lap), "{markdown}");
    }
    assert_eq!(
        markdown
            .matches("| check | result | value | limit | detail |")
            .count(),
        2
    );
    assert_eq!(
        markdown
            .matches("**Largest losses against Problem 1**")
            .count(),
        2
    );

    // Tight: P1 of the GP fixture is 0.145 s off the measurement, so 0.05 s fails there;
    // P3 (0.007 s) holds.
    let (junit2, md2) = (dir.join("tight.xml"), dir.join("tight.md"));
    let o = run(&[
        "compare",
        s(&gp),
        s(&oval),
        "--max-lap-time-delta",
        "0.05",
        "--junit",
        s(&junit2),
        "--markdown",
        s(&md2),
    ]);
    assert_eq!(code(&o), 1, "{}", text(&o));
    let out = text(&o);
    let fail: Vec<&str> = out.lines().filter(|l| l.starts_with("FAIL  ")).collect();
    assert_eq!(fail.len(), 2, "{out}");
    assert!(
        fail.iter().all(|l| l.contains("p1.lap_time_delta")),
        "{out}"
    );
    assert!(std::fs::read_to_string(&md2)
        .unwrap()
        .contains("❌ 2 of 4 checks failed"));

    let Some(py) = common::python("compare_gates_the_fixtures_with_junit_and_markdown") else {
        return;
    };
    let script = r#"
import sys, xml.etree.ElementTree as ET
for path in sys.argv[1:]:
    root = ET.parse(path).getroot()
    assert root.tag == "testsuites", root.tag
    cases = [(s.get("name"), c.get("name"), c.find("failure")) for s in root.findall("testsuite") for c in s.findall("testcase")]
    fails = [(s, n, f.get("message")) for s, n, f in cases if f is not None]
    print(path.rsplit("/", 1)[-1], root.get("tests"), root.get("failures"), len(cases), len(fails))
    for s, n, m in fails:
        print("  ", s, n, m)
"#;
    let o = Command::new(&py)
        .args(["-c", script, s(&junit), s(&junit2)])
        .output()
        .unwrap();
    let got = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{got}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let lines: Vec<&str> = got.lines().collect();
    assert_eq!(lines[0], "loose.xml 8 0 8 0", "{got}");
    assert_eq!(lines[1], "tight.xml 4 2 4 2", "{got}");
    // P1 of the GP fixture is 0.145 s off the measured lap (0.26 s with the curvature
    // smoothed at a fixed 4 m).
    assert!(
        lines[2].contains("gp.mcap lap 1 p1.lap_time_delta p1.lap_time_delta = 0.14")
            && lines[2].ends_with(" s exceeds 0.0500 s"),
        "{got}"
    );
    assert!(
        lines[3].contains("oval.mcap lap 1 p1.lap_time_delta"),
        "{got}"
    );
}

#[test]
fn compare_without_a_check_is_a_usage_error() {
    let o = run(&["compare", s(&fixture("oval.mcap"))]);
    assert_eq!(code(&o), 2);
    assert!(String::from_utf8_lossy(&o.stderr).contains("no check given"));
}

#[test]
fn baseline_with_more_grip_reports_the_p1_change_and_its_sign() {
    let dir = common::tmp("compare_baseline");
    let gp = fixture("gp.mcap");
    let base = dir.join("base");
    let o = run(&[
        "ingest",
        s(&gp),
        "--kappa",
        "1.02",
        "--out-dir",
        s(&base),
        "-q",
    ]);
    assert_eq!(code(&o), 0, "{}", String::from_utf8_lossy(&o.stderr));
    let summary = base.join("gp.summary.json");
    let b: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    let p1_base = b["lap_time_s"]["p1"].as_f64().unwrap();

    // A tolerance the change exceeds: fails, and says P1 is slower than the baseline.
    let o = run(&[
        "compare",
        s(&gp),
        "--baseline",
        s(&summary),
        "--baseline-lap-time-tol",
        "0.5",
        "--json",
    ]);
    assert_eq!(code(&o), 1);
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let lap = &r["laps"][0];
    let check = |name: &str| {
        lap["checks"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["name"] == name)
            .unwrap()
            .clone()
    };
    let p1 = check("baseline.p1.lap_time");
    let now = lap["lap_time_s"]["p1"].as_f64().unwrap();
    // 2 % less grip is a slower optimum: by 0.89 s on this lap (measured 0.8939 s).
    assert!(
        now - p1_base > 0.8 && now - p1_base < 1.0,
        "{p1_base} → {now}"
    );
    assert_eq!(p1["passed"], false);
    assert!((p1["value"].as_f64().unwrap() - (now - p1_base)).abs() < 1e-9);
    let detail = p1["detail"].as_str().unwrap();
    assert!(detail.contains("slower than the baseline"), "{detail}");
    assert!(detail.contains("most in T"), "{detail}");
    // P3 does not use the envelope: unchanged, passes.
    assert_eq!(check("baseline.p3.lap_time")["passed"], true);
    // c1..c3 scaled by 1/1.02: −1.96 %.
    let env = check("baseline.envelope");
    assert!(
        (env["value"].as_f64().unwrap() - 100.0 * (1.0 - 1.0 / 1.02)).abs() < 1e-6,
        "{env}"
    );
    assert_eq!(env["passed"], false, "above the default 0.5 %: {env}");
    let text_out = text(&run(&[
        "compare",
        s(&gp),
        "--baseline",
        s(&summary),
        "--baseline-lap-time-tol",
        "0.5",
    ]));
    assert!(
        text_out.contains("FAIL  gp.mcap lap 1  baseline.p1.lap_time  0.89"),
        "{text_out}"
    );

    // A tolerance above the change passes.
    let o = run(&[
        "compare",
        s(&gp),
        "--baseline",
        s(&base),
        "--baseline-lap-time-tol",
        "1.0",
        "--baseline-envelope-tol",
        "2.5",
        "--baseline-segment-tol",
        "0.2",
    ]);
    assert_eq!(code(&o), 0, "{}", text(&o));

    // A baseline of another major version is refused, naming the versions.
    let mut v2 = b.clone();
    v2["schema_version"] = "2.0.0".into();
    let f2 = dir.join("v2.summary.json");
    std::fs::write(&f2, serde_json::to_string(&v2).unwrap()).unwrap();
    let o = run(&["compare", s(&gp), "--baseline", s(&f2)]);
    assert_eq!(code(&o), 2);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("summary schema 2.0.0") && err.contains("major version 1"),
        "{err}"
    );
}

fn simulate_gp(
    dir: &Path,
    name: &str,
    laps: usize,
    brake_early: Vec<lapmcap::sim::BrakeEarly>,
) -> PathBuf {
    use lapmcap::sim::{self, write::Layout, SimOptions, SimTrack};
    let track = SimTrack::load(&fixture("tracks/lapmcap-gp.toml")).unwrap();
    let opts = SimOptions {
        laps,
        out_in_laps: false,
        brake_early,
        ..SimOptions::default()
    };
    let session = sim::simulate(&track, &lapmcap::vehicle::Vehicle::f1_hybrid(), &opts).unwrap();
    let path = dir.join(name);
    sim::write::write_session(&path, None, &session, Layout::Canonical).unwrap();
    path
}

#[test]
fn braking_15_m_early_is_the_largest_loss_with_its_braking_point() {
    let dir = common::tmp("compare_brake_early");
    let corner = 2250.0;
    let be = lapmcap::sim::BrakeEarly {
        corner_s_m: corner,
        metres: 15.0,
    };
    let lap = simulate_gp(&dir, "early.mcap", 1, vec![be]);
    // Braking points are resolved to Δs: 2.5 m here.
    let o = run(&[
        "compare",
        s(&lap),
        "--ds",
        "2.5",
        "--max-lap-time-delta",
        "5",
        "--json",
    ]);
    assert_eq!(code(&o), 0, "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let segs = r["laps"][0]["segments"]["segments"].as_array().unwrap();
    let mut by_loss: Vec<&serde_json::Value> = segs.iter().collect();
    by_loss.sort_by(|a, b| {
        b["loss_p1_s"]
            .as_f64()
            .unwrap()
            .total_cmp(&a["loss_p1_s"].as_f64().unwrap())
    });
    let first = by_loss[0];
    assert_eq!(first["kind"], "corner");
    let (a, b) = (
        first["s_start_m"].as_f64().unwrap(),
        first["s_end_m"].as_f64().unwrap(),
    );
    assert!(a < corner && corner < b, "largest loss {first}");
    let loss = first["loss_p1_s"].as_f64().unwrap();
    let second = by_loss[1]["loss_p1_s"].as_f64().unwrap();
    assert!(loss > 2.0 * second, "{loss} vs {second}");
    let brake = |p: &str| first[p]["brake_point_m"].as_f64().unwrap();
    let d = brake("measured") - brake("p1");
    assert!((d + 15.0).abs() <= 3.0, "braking point difference {d} m");
    // Without the mistake, the same corner brakes where P1 does (to Δs).
    let clean = simulate_gp(&dir, "clean.mcap", 1, Vec::new());
    let o = run(&[
        "compare",
        s(&clean),
        "--ds",
        "2.5",
        "--max-lap-time-delta",
        "5",
        "--json",
    ]);
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let same = r["laps"][0]["segments"]["segments"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["name"] == first["name"])
        .unwrap()
        .clone();
    let d0 = same["measured"]["brake_point_m"].as_f64().unwrap()
        - same["p1"]["brake_point_m"].as_f64().unwrap();
    // One grid step at most (Δs_eff = S/N is a little above 2.5 m).
    assert!(d0.abs() <= 2.51, "{d0}");
    assert!(same["loss_p1_s"].as_f64().unwrap() < loss - 0.15, "{same}");
}

#[test]
fn laps_all_studies_every_lap_as_single_runs_do() {
    let dir = common::tmp("compare_laps_all");
    let session = simulate_gp(&dir, "three.mcap", 3, Vec::new());
    let o = run(&[
        "compare",
        s(&session),
        "--laps",
        "all",
        "--max-lap-time-delta",
        "5",
        "--json",
        "--save-baseline",
        s(&dir.join("b")),
    ]);
    assert_eq!(code(&o), 0, "{}", String::from_utf8_lossy(&o.stderr));
    let all: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let laps = all["laps"].as_array().unwrap();
    assert_eq!(
        laps.iter()
            .map(|l| l["lap"].as_i64().unwrap())
            .collect::<Vec<_>>(),
        vec![1, 2, 3]
    );
    let o = run(&[
        "compare",
        s(&session),
        "--lap",
        "2",
        "--max-lap-time-delta",
        "5",
        "--json",
    ]);
    let one: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in ["measured", "p1", "p3"] {
        let (a, b) = (
            laps[1]["lap_time_s"][k].as_f64().unwrap(),
            one["laps"][0]["lap_time_s"][k].as_f64().unwrap(),
        );
        assert!((a - b).abs() < 1e-6, "{k}: {a} vs {b}");
    }
    // The saved summaries are a baseline directory matched by input and lap.
    let o = run(&[
        "compare",
        s(&session),
        "--laps",
        "all",
        "--baseline",
        s(&dir.join("b")),
        "--json",
    ]);
    assert_eq!(code(&o), 0, "{}", text(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for lap in r["laps"].as_array().unwrap() {
        let f = lap["baseline"]["file"].as_str().unwrap();
        assert!(
            f.ends_with(&format!("three.lap{}.summary.json", lap["lap"])),
            "{f}"
        );
    }
}

#[test]
fn summary_file_validates_against_its_json_schema() {
    let Some(py) = common::python("summary_file_validates_against_its_json_schema") else {
        return;
    };
    let dir = common::tmp("summary_schema");
    let oval = fixture("oval.mcap");
    let o = run(&[
        "ingest",
        s(&oval),
        "--out-dir",
        s(&dir.join("solved")),
        "-q",
    ]);
    assert_eq!(code(&o), 0, "{}", String::from_utf8_lossy(&o.stderr));
    let o = run(&[
        "ingest",
        s(&oval),
        "--out-dir",
        s(&dir.join("unsolved")),
        "--no-solve",
        "-q",
    ]);
    assert_eq!(code(&o), 0, "{}", String::from_utf8_lossy(&o.stderr));
    let schema = common::repo().join("schemas/lapmcap.summary-file.schema.json");
    let script = r#"
import json, sys, jsonschema
schema = json.load(open(sys.argv[1]))
jsonschema.Draft202012Validator.check_schema(schema)
v = jsonschema.Draft202012Validator(schema)
for p in sys.argv[2:]:
    doc = json.load(open(p))
    v.validate(doc)
    print("valid", doc["schema_version"], doc["lap_time_s"]["p1"] is None, len(doc["segments"]["segments"]))
bad = json.load(open(sys.argv[2]))
bad["schema_version"] = "2.0.0"
del bad["segments"]["segments"][0]["measured"]["time_s"]
print("errors", sorted({e.validator for e in v.iter_errors(bad)} | {e2.validator for e in v.iter_errors(bad) for e2 in (e.context or [])}))
"#;
    let o = Command::new(&py)
        .args([
            "-c",
            script,
            s(&schema),
            s(&dir.join("solved/oval.summary.json")),
            s(&dir.join("unsolved/oval.summary.json")),
        ])
        .output()
        .unwrap();
    let got = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{got}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let lines: Vec<&str> = got.lines().collect();
    assert!(lines[0].starts_with("valid 1.0.0 False "), "{got}");
    assert!(lines[1].starts_with("valid 1.0.0 True "), "{got}");
    // The schema does reject a document of another major version or with a key missing.
    assert!(
        lines[2].contains("pattern") && lines[2].contains("required"),
        "{got}"
    );
}

#[test]
fn ci_script_gates_the_fixtures_and_writes_the_job_summary() {
    let dir = common::tmp("ci_compare");
    let summary = dir.join("step-summary.md");
    std::fs::write(&summary, "previous step\n").unwrap();
    let o = Command::new(common::repo().join("scripts/ci-compare"))
        .arg(dir.join("out"))
        .env("LAPMCAP", common::bin())
        .env("GITHUB_STEP_SUMMARY", &summary)
        .output()
        .unwrap();
    assert_eq!(
        code(&o),
        0,
        "{}{}",
        text(&o),
        String::from_utf8_lossy(&o.stderr)
    );
    let md = std::fs::read_to_string(&summary).unwrap();
    assert!(
        md.starts_with("previous step\n## lapmcap compare: ✅ all 14 checks passed"),
        "{md}"
    );
    let xml = std::fs::read_to_string(dir.join("out/compare.xml")).unwrap();
    assert_eq!(xml.matches("<testcase ").count(), 14);
}

#[test]
fn given_sectors_replace_the_curvature_split() {
    let dir = common::tmp("compare_sectors");
    let f = dir.join("sectors.toml");
    std::fs::write(
        &f,
        "version = 1\n[[sector]]\nname = \"Sector 1\"\nstart_m = 0\n[[sector]]\nname = \"Sector 2\"\nstart_m = 500\n[[sector]]\nname = \"Sector 3\"\nstart_m = 1000\n",
    )
    .unwrap();
    let o = run(&[
        "compare",
        s(&fixture("oval.mcap")),
        "--sectors",
        s(&f),
        "--max-lap-time-delta",
        "5",
        "--json",
    ]);
    assert_eq!(code(&o), 0, "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let lap = &r["laps"][0];
    let segs = lap["segments"]["segments"].as_array().unwrap();
    let names: Vec<&str> = segs.iter().map(|x| x["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["Sector 1", "Sector 2", "Sector 3"]);
    assert_eq!(lap["segments"]["source"], s(&f));
    // The sector times add up to the lap's Euler times.
    for (k, side) in [("measured", "measured"), ("p1", "p1"), ("p3", "p3")] {
        let sum: f64 = segs
            .iter()
            .map(|x| x[side]["time_s"].as_f64().unwrap())
            .sum();
        let lap_t = lap["lap_time_s"][k].as_f64().unwrap();
        assert!((sum - lap_t).abs() < 1e-6 * lap_t, "{k}: {sum} vs {lap_t}");
    }
    // A sector beyond the lap is refused, naming the file.
    std::fs::write(
        &f,
        "version = 1\n[[sector]]\nname = \"far\"\nstart_m = 9000\n",
    )
    .unwrap();
    let o = run(&[
        "compare",
        s(&fixture("oval.mcap")),
        "--sectors",
        s(&f),
        "--max-lap-time-delta",
        "5",
    ]);
    assert_eq!(code(&o), 2);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("sectors.toml"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}
