//! The Rerun recording of `ingest` (issue 5, DESIGN.md "Data contracts"), checked with the
//! official clients of the same version as the crate (`rerun-sdk` in .venv, from
//! scripts/requirements-rrd.txt): `rerun rrd verify` accepts the file, `rerun rrd print`
//! shows the entity groups and both timelines, and the recording read back with the Python
//! SDK (scripts/rrd_dump.py) holds the numbers of the measured table and of the solutions.

use crate::common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

/// The `rerun` CLI beside the reference Python, or None after printing why the test skips
/// (a failure when LAPMCAP_REQUIRE_PYTHON=1).
fn rerun_cli(test: &str) -> Option<(PathBuf, PathBuf)> {
    let py = common::python(test)?;
    let cli = py.with_file_name("rerun");
    if cli.is_file() {
        return Some((py, cli));
    }
    if std::env::var("LAPMCAP_REQUIRE_PYTHON").is_ok_and(|v| v == "1") {
        panic!(
            "{test}: {} missing and LAPMCAP_REQUIRE_PYTHON=1 (run scripts/setup-python)",
            cli.display()
        );
    }
    common::skipped(
        test,
        &format!("{} missing; run scripts/setup-python", cli.display()),
    );
    None
}

/// Runs a Rerun client with its usage analytics off (it turns them off under CI).
fn client(program: &Path) -> Command {
    let mut c = Command::new(program);
    c.env("CI", "1");
    c
}

fn ok(out: Output, what: &str) -> String {
    assert!(
        out.status.success(),
        "{what} failed ({:?}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn ingest(args: &[&str]) -> Value {
    let out = Command::new(common::bin())
        .arg("ingest")
        .args(args)
        .arg("--json")
        .output()
        .expect("run lapmcap");
    serde_json::from_str(&ok(out, "lapmcap ingest")).expect("ingest JSON")
}

fn verify(cli: &Path, rrd: &Path) {
    let out = client(cli)
        .args(["rrd", "verify"])
        .arg(rrd)
        .output()
        .expect("run rerun rrd verify");
    ok(out, "rerun rrd verify");
}

/// One entity of the recording as scripts/rrd_dump.py reads it back.
#[derive(Debug, Default)]
struct Entity {
    distance_m: Vec<i64>,
    lap_time_s: Vec<f64>,
    scalars: Vec<f64>,
    states: Vec<String>,
    static_points: usize,
    static_strips: Vec<Vec<[f64; 2]>>,
}

struct Dump {
    root: Value,
    entities: BTreeMap<String, Entity>,
}

impl Dump {
    fn read(py: &Path, rrd: &Path) -> Dump {
        let out = client(py)
            .arg(common::repo().join("scripts/rrd_dump.py"))
            .arg(rrd)
            .output()
            .expect("run rrd_dump.py");
        let root: Value = serde_json::from_str(&ok(out, "rrd_dump.py")).expect("dump JSON");
        let mut entities = BTreeMap::new();
        for (path, e) in root["entities"].as_object().expect("entities") {
            let f = |k: &str| -> Vec<f64> {
                e[k].as_array()
                    .map(|a| a.iter().filter_map(Value::as_f64).collect())
                    .unwrap_or_default()
            };
            let strips = e["static_strips"]
                .as_array()
                .map(|a| {
                    a.iter()
                        .map(|s| {
                            s.as_array()
                                .expect("strip")
                                .iter()
                                .map(|p| [p[0].as_f64().expect("x"), p[1].as_f64().expect("y")])
                                .collect()
                        })
                        .collect()
                })
                .unwrap_or_default();
            entities.insert(
                path.trim_start_matches('/').to_string(),
                Entity {
                    distance_m: e["distance_m"]
                        .as_array()
                        .map(|a| a.iter().filter_map(Value::as_i64).collect())
                        .unwrap_or_default(),
                    lap_time_s: f("lap_time_s"),
                    scalars: f("scalars"),
                    states: e["states"]
                        .as_array()
                        .map(|a| {
                            a.iter()
                                .filter_map(|s| s.as_str().map(String::from))
                                .collect()
                        })
                        .unwrap_or_default(),
                    static_points: e["static_points"].as_u64().unwrap_or(0) as usize,
                    static_strips: strips,
                },
            );
        }
        Dump { root, entities }
    }

    fn get(&self, path: &str) -> &Entity {
        self.entities
            .get(path)
            .unwrap_or_else(|| panic!("{path} not in the recording: {:?}", self.entities.keys()))
    }
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// The exported table's columns (CSV with a header row).
fn table_csv(path: &Path) -> BTreeMap<String, Vec<f64>> {
    let text = std::fs::read_to_string(path).expect("table csv");
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("header")
        .split(',')
        .map(String::from)
        .collect();
    let mut cols: BTreeMap<String, Vec<f64>> =
        header.iter().map(|h| (h.clone(), Vec::new())).collect();
    for line in lines {
        for (h, cell) in header.iter().zip(line.split(',')) {
            let v = match cell {
                "true" => 1.0,
                "false" => 0.0,
                c => c.parse().unwrap_or(f64::NAN),
            };
            cols.get_mut(h).expect("column").push(v);
        }
    }
    cols
}

fn assert_close(got: &[f64], want: &[f64], tol: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: lengths");
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= tol * (1.0 + w.abs()),
            "{what}[{k}]: {g} vs {w}"
        );
    }
}

#[test]
fn ingest_writes_a_recording_the_rerun_clients_accept() {
    let test = "ingest_writes_a_recording_the_rerun_clients_accept";
    let Some((py, cli)) = rerun_cli(test) else {
        return;
    };
    let dir = common::tmp("rrd-ingest");
    let fixture = common::repo().join("fixtures/gp.mcap");
    let before = std::fs::read(&fixture).expect("fixture");
    let table_path = dir.join("table.csv");
    let report = ingest(&[
        fixture.to_str().expect("utf-8"),
        "--out-dir",
        dir.to_str().expect("utf-8"),
        "--export-table",
        table_path.to_str().expect("utf-8"),
    ]);
    assert_eq!(
        std::fs::read(&fixture).expect("fixture"),
        before,
        "input untouched"
    );
    let rrd = dir.join("gp.rrd");
    assert!(rrd.is_file(), "{} written", rrd.display());
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .expect("dir")
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");

    // The official CLI loads and interprets every chunk.
    verify(&cli, &rrd);

    // `rerun rrd print` lists the entity groups and both timelines.
    let out = client(&cli)
        .args(["rrd", "print", "-vv"]) // -vv: with each chunk's index columns
        .arg(&rrd)
        .output()
        .expect("run rerun rrd print");
    let printed = ok(out, "rerun rrd print");
    for want in [
        "/measured/speed",
        "/measured/grip_limited",
        "/p1/speed",
        "/p3/speed",
        "/p1/a_p_pos",
        "/delta/p1/dv",
        "/delta/p1/dt",
        "/delta/p3/dt",
        "/energy/p1/battery",
        "/energy/p1/fuel",
        "/energy/p1/power/engine",
        "/energy/p1/power/mguk",
        "/energy/p1/power/mguh",
        "/energy/p1/power/brakes",
        "/energy/p3/battery",
        "/envelope/samples",
        "/envelope/fit",
        "/envelope/now/measured",
        "/track/dv_p1",
        "/track/car",
        "/summary",
        "distance_m",
        "lap_time",
        "lapmcap",
    ] {
        assert!(printed.contains(want), "rerun rrd print lacks {want}");
    }

    // Read back with the Python SDK: the numbers are the table's and the solutions'.
    let d = Dump::read(&py, &rrd);
    assert_eq!(d.root["application_ids"], serde_json::json!(["lapmcap"]));
    assert_eq!(d.root["recordings"], 1);
    assert_eq!(d.root["blueprints"], 1, "a default blueprint is stored");
    let table = table_csv(&table_path);
    let (s, t, v) = (&table["s_m"], &table["t_s"], &table["v_mps"]);
    let n = v.len();
    let speed = d.get("measured/speed");
    assert_close(&speed.scalars, v, 1e-12, "measured/speed");
    let rounded: Vec<i64> = s.iter().map(|s| s.round() as i64).collect();
    assert_eq!(speed.distance_m, rounded, "distance timeline = round(s)");
    assert_close(&speed.lap_time_s, t, 1e-9, "lap_time timeline = t(s)");

    let m = &report["measured"];
    let euler = m["measured_euler_time_s"].as_f64().expect("euler");
    let ds = m["ds_m"].as_f64().expect("ds");
    let length = m["lap_length_m"].as_f64().expect("length");
    for key in ["p1", "p3"] {
        let sol = &report["optimal"][key];
        let v_opt = floats(&sol["v_mps"]);
        assert_close(&d.get(&format!("{key}/speed")).scalars, &v_opt, 1e-12, key);
        let dv: Vec<f64> = v_opt.iter().zip(v).map(|(o, m)| o - m).collect();
        assert_close(&d.get(&format!("delta/{key}/dv")).scalars, &dv, 1e-9, "Δv");
        // ΔT on the N+1 states: starts at 0, ends at the difference of the Euler lap times,
        // which is the reported lap-time difference up to the lethargy relaxation gap.
        let dt = d.get(&format!("delta/{key}/dt"));
        assert_eq!(dt.scalars.len(), n + 1);
        assert_eq!(dt.distance_m.last().copied(), Some(length.round() as i64));
        assert_eq!(dt.scalars[0], 0.0);
        let euler_opt: f64 = v_opt.iter().map(|v| ds / v).sum();
        let end = dt.scalars[n];
        assert!(
            (end - (euler_opt - euler)).abs() < 1e-9,
            "{key} ΔT end {end}"
        );
        let lap = sol["lap_time_s"].as_f64().expect("lap time");
        assert!(
            (end - (lap - euler)).abs() < 1e-3,
            "{key}: ΔT end {end} vs lap time − measured {}",
            lap - euler
        );
        // Energies in MJ at the N+1 states.
        let eb: Vec<f64> = floats(&sol["batt_energy_j"])
            .iter()
            .map(|j| j * 1e-6)
            .collect();
        assert_close(
            &d.get(&format!("energy/{key}/battery")).scalars,
            &eb,
            1e-12,
            "battery",
        );
        // Grip-limited lanes: one state per change, starting at s = 0.
        let gl: Vec<bool> = sol["grip_limited"]
            .as_array()
            .expect("flags")
            .iter()
            .map(|b| b.as_bool().expect("bool"))
            .collect();
        let changes = 1 + gl.windows(2).filter(|w| w[0] != w[1]).count();
        let lane = d.get(&format!("{key}/grip_limited"));
        assert_eq!(lane.states.len(), changes, "{key} grip-limited changes");
        assert_eq!(lane.distance_m[0], 0);
        let first = if gl[0] {
            "grip-limited"
        } else {
            "not grip-limited"
        };
        assert_eq!(lane.states[0], first);
    }
    let end_p1 = d.get("delta/p1/dt").scalars[n];
    println!(
        "gp.rrd: {} bytes, {n} nodes; ΔT_P1(L) = {end_p1:+.4} s; {} entities",
        std::fs::metadata(&rrd).map(|m| m.len()).unwrap_or(0),
        d.entities.len()
    );
    assert_eq!(
        d.get("envelope/samples").static_points as u64,
        m["grip_limited_samples"].as_u64().expect("samples"),
        "every grip-limited sample is in the g-g diagram"
    );
    // The track map (from x/y here) has one segment per node.
    assert_eq!(d.get("track/dv_p1").static_strips.len(), n);
}

#[test]
fn recording_without_solutions_or_xy_still_has_a_track_map() {
    let test = "recording_without_solutions_or_xy_still_has_a_track_map";
    let Some((py, cli)) = rerun_cli(test) else {
        return;
    };
    let dir = common::tmp("rrd-noxy");
    // A channel map of the four required signals only: no x/y, so the map is integrated
    // from the curvature.
    let map = dir.join("no-xy.toml");
    let mut toml = String::new();
    for (sig, field) in [
        ("speed", "speed_mps"),
        ("accel_long", "accel_long_mps2"),
        ("accel_lat", "accel_lat_mps2"),
        ("throttle", "throttle"),
    ] {
        toml.push_str(&format!(
            "[{sig}]\ntopic = \"/vehicle/telemetry\"\nfield = \"{field}\"\n\n"
        ));
    }
    std::fs::write(&map, toml).expect("map");
    let fixture = common::repo().join("fixtures/oval.mcap");
    let report = ingest(&[
        fixture.to_str().expect("utf-8"),
        "--map",
        map.to_str().expect("utf-8"),
        "--no-solve",
        "--out-dir",
        dir.to_str().expect("utf-8"),
    ]);
    let rrd = dir.join("oval.rrd");
    verify(&cli, &rrd);
    let d = Dump::read(&py, &rrd);
    assert!(d.entities.contains_key("measured/speed"));
    assert!(
        !d.entities
            .keys()
            .any(|k| k.starts_with("p1/") || k.starts_with("delta/")),
        "no solutions: {:?}",
        d.entities.keys()
    );
    // The integrated centre line closes and is as long as the lap.
    let segs = &d.get("track/speed").static_strips;
    let length = report["measured"]["lap_length_m"].as_f64().expect("length");
    let perimeter: f64 = segs
        .iter()
        .map(|s| (s[1][0] - s[0][0]).hypot(s[1][1] - s[0][1]))
        .sum();
    assert!(
        (perimeter / length - 1.0).abs() < 0.02,
        "perimeter {perimeter} vs lap {length}"
    );
    let gap = segs
        .iter()
        .map(|s| (s[1][0] - s[0][0]).hypot(s[1][1] - s[0][1]))
        .fold(0.0, f64::max);
    assert!(
        gap < 3.0 * report["measured"]["ds_m"].as_f64().expect("ds"),
        "no jump: {gap}"
    );
}

/// `lapmcap sweep --out DIR` writes `DIR/sweep.rrd`: the Rerun clients accept it, and read
/// back it holds, per battery target, the front (lap time on the `fuel_kj` timeline) and
/// both marginal values of the sweep's document, point for point, named by the target,
/// with a summary that tables every point.
#[test]
fn sweep_writes_a_recording_of_its_front_and_marginal_values() {
    let test = "sweep_writes_a_recording_of_its_front_and_marginal_values";
    let Some((py, cli)) = rerun_cli(test) else {
        return;
    };
    let dir = common::tmp("rrd-sweep");
    let (json, plots, code) = crate::energy_sweep::oval_sweep(&dir, "4:12:5", "-0.5:0:2");
    assert_eq!(code, Some(0));
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let rrd = plots.join("sweep.rrd");
    verify(&cli, &rrd);
    let d = Dump::read(&py, &rrd);
    assert_eq!(d.root["application_ids"], serde_json::json!(["lapmcap"]));
    assert_eq!(d.root["blueprints"], 1);
    let raw = &d.root;
    let points = doc["points"].as_array().unwrap();
    let batteries = floats(&doc["battery_delta_mj"]);
    assert_eq!(batteries, [-0.5, 0.0]);
    for (i, b) in batteries.iter().enumerate() {
        let mine: Vec<&Value> = points
            .iter()
            .filter(|p| p["battery_delta_mj"].as_f64() == Some(*b))
            .collect();
        assert_eq!(mine.len(), 5);
        let col = |k: &str| -> Vec<f64> { mine.iter().map(|p| p[k].as_f64().unwrap()).collect() };
        let fuel_kj: Vec<i64> = col("fuel_mj")
            .iter()
            .map(|f| (f * 1000.0).round() as i64)
            .collect();
        assert_eq!(fuel_kj, [4000, 6000, 8000, 10000, 12000]);
        for (group, key) in [
            ("front", "lap_time_s"),
            ("dT_dfuel", "dT_dfuel_s_per_mj"),
            ("dT_dbattery", "dT_dbattery_s_per_mj"),
        ] {
            let path = format!("sweep/{group}/c{i}");
            let e = d.get(&path);
            assert_close(&e.scalars, &col(key), 1e-12, &path);
            let idx: Vec<i64> = raw["entities"][format!("/{path}")]["fuel_kj"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_i64().unwrap())
                .collect();
            assert_eq!(idx, fuel_kj, "{path}");
            let names = &raw["entities"][format!("/{path}")]["names"];
            assert_eq!(names[0], format!("ΔE_b = {b:.2} MJ"), "{path}");
        }
    }
    // Less fuel is slower, so the front falls along the timeline.
    let front = &d.get("sweep/front/c1").scalars;
    assert!(front[0] > front[4] + 0.05, "{front:?}");
    let text = raw["entities"]["/sweep/summary"]["texts"][0]
        .as_str()
        .expect("summary");
    let rows: Vec<&str> = text.lines().filter(|l| l.starts_with("| ")).collect();
    assert_eq!(rows.len(), 1 + points.len(), "{text}");
    let p0 = &points[0];
    let want = format!(
        "| {:.3} | {:.3} | {:.4} | {:.5} |",
        p0["fuel_mj"].as_f64().unwrap(),
        p0["battery_delta_mj"].as_f64().unwrap(),
        p0["lap_time_s"].as_f64().unwrap(),
        p0["dT_dfuel_s_per_mj"].as_f64().unwrap()
    );
    assert!(rows[1].starts_with(&want), "{} vs {want}", rows[1]);
}

/// `lapmcap plan --out DIR` writes `DIR/plan.rrd`: the Rerun clients accept it, and read
/// back it holds on the `lap` timeline one value per lap of every series — the fuel target,
/// the battery delta, the battery's charge at each lap's end with the car's bounds and the
/// finish floor, the lap time (and the monolithic race's), the race's marginal values and
/// the laps' own duals — each equal to the plan document's, named, with a summary that
/// holds the race time and tables every lap.
#[test]
fn plan_writes_a_recording_of_the_plan_lap_by_lap() {
    let test = "plan_writes_a_recording_of_the_plan_lap_by_lap";
    let Some((py, cli)) = rerun_cli(test) else {
        return;
    };
    let dir = common::tmp("rrd-plan");
    let (json, plots, code) = crate::energy_plan::oval_plan(&dir);
    assert_eq!(code, Some(0));
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let rrd = plots.join("plan.rrd");
    verify(&cli, &rrd);
    let d = Dump::read(&py, &rrd);
    assert_eq!(d.root["application_ids"], serde_json::json!(["lapmcap"]));
    assert_eq!(d.root["blueprints"], 1);
    let raw = &d.root;
    let laps = doc["laps"].as_array().unwrap();
    assert_eq!(laps.len(), 3);
    let col = |k: &str| -> Vec<f64> { laps.iter().map(|l| l[k].as_f64().unwrap()).collect() };
    let every = |k: &str| vec![doc[k].as_f64().unwrap(); 3];
    let mono = floats(&doc["monolithic"]["solution"]["lap_time_s"]);
    for (path, want, name) in [
        ("plan/fuel/target", col("fuel_mj"), "fuel energy target"),
        (
            "plan/battery_delta/target",
            col("battery_delta_mj"),
            "battery delta target",
        ),
        (
            "plan/battery/end",
            col("battery_end_mj"),
            "state of charge at the lap's end",
        ),
        (
            "plan/battery/min",
            every("battery_min_mj"),
            "the car's lowest charge",
        ),
        (
            "plan/battery/max",
            every("battery_max_mj"),
            "the car's highest charge",
        ),
        (
            "plan/battery/finish_floor",
            every("battery_end_min_mj"),
            "finish floor",
        ),
        (
            "plan/lap_time/plan",
            col("lap_time_s"),
            "lap time of the plan",
        ),
        (
            "plan/lap_time/monolithic",
            mono,
            "lap time as one SOCP (monolithic)",
        ),
        (
            "plan/fuel_value/race",
            col("fuel_value_s_per_mj"),
            "race value of fuel (mass-adjusted)",
        ),
        (
            "plan/fuel_value/lap_dual",
            col("dT_dfuel_s_per_mj"),
            "the lap's dual dT/dE_f",
        ),
        (
            "plan/battery_value/race",
            col("battery_value_s_per_mj"),
            "race value of the battery delta",
        ),
        (
            "plan/battery_value/lap_dual",
            col("dT_dbattery_s_per_mj"),
            "the lap's dual dT/dΔE_b",
        ),
    ] {
        assert_close(&d.get(path).scalars, &want, 1e-12, path);
        let idx: Vec<i64> = raw["entities"][format!("/{path}")]["lap"]
            .as_array()
            .unwrap_or_else(|| panic!("{path}: no lap timeline"))
            .iter()
            .map(|x| x.as_i64().unwrap())
            .collect();
        assert_eq!(idx, [1, 2, 3], "{path}");
        assert_eq!(
            raw["entities"][format!("/{path}")]["names"][0],
            name,
            "{path}"
        );
    }
    // The car's battery bounds hold the charge; the finish meets its floor.
    let end = &d.get("plan/battery/end").scalars;
    assert!(end
        .iter()
        .all(|e| *e >= doc["battery_min_mj"].as_f64().unwrap() - 1e-9
            && *e <= doc["battery_max_mj"].as_f64().unwrap() + 1e-9));
    assert!(
        end[2] >= doc["battery_end_min_mj"].as_f64().unwrap() - 1e-6,
        "{end:?}"
    );
    let text = raw["entities"]["/plan/summary"]["texts"][0]
        .as_str()
        .expect("summary");
    assert!(
        text.contains(&format!(
            "**Race time {:.4} s**",
            doc["race_time_s"].as_f64().unwrap()
        )),
        "{text}"
    );
    let rows: Vec<&str> = text.lines().filter(|l| l.starts_with("| ")).collect();
    assert_eq!(rows.len(), 1 + laps.len(), "{text}");
    let l2 = &laps[1];
    let want = format!(
        "| 2 | {:.3} | {:.3} | {:.3} |",
        l2["fuel_mj"].as_f64().unwrap(),
        l2["battery_delta_mj"].as_f64().unwrap(),
        l2["battery_end_mj"].as_f64().unwrap()
    );
    assert!(rows[2].starts_with(&want), "{} vs {want}", rows[2]);
}
