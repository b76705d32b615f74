//! `lapmcap plan` (issue 22) end to end: a five-lap race at 10 m on Silverstone (shared
//! racing line, the shared f1-hybrid car, the fixtures' F1 envelope), with the fuel's
//! mass on board, grip falling 1 % over the race and a fuel total below what five
//! unconstrained laps burn. The plan against the whole race as one SOCP
//! (`--check-monolithic`, within 0.01 %); 0.5 MJ of fuel or battery moved between any two
//! laps and re-solved gains at most 0.005 s; the race's marginal values agree across the
//! laps; the gain over the equal split is reported; the fuel-mass sensitivity matches the
//! lap model's own central difference in mass (2 %). Also the bad input of the contract:
//! too little fuel is exit 3 with the least fuel the race needs, `--race-laps 0` and bad
//! ranges are exit 2 naming the flag.

use std::path::Path;
use std::process::{Command, Output};

use crate::common;
use crate::ocp_util::{f1_envelope, oval_profile, raceline, write_envelope, write_profile};
use lapmcap::ocp::plan::{solve_points, LapPoint, PlanOptions, Race};
use lapmcap::ocp::{solve, Problem, SolveOptions};
use lapmcap::vehicle::Vehicle;

fn run(args: &[&str]) -> Output {
    Command::new(common::bin())
        .arg("plan")
        .args(args)
        .output()
        .expect("run lapmcap")
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

fn f(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

/// The point of a lap of the plan JSON.
fn point(l: &serde_json::Value) -> LapPoint {
    LapPoint {
        mass_kg: f(l, "mass_kg"),
        kappa: f(l, "kappa"),
        battery_start_mj: f(l, "battery_start_mj"),
        fuel_mj: f(l, "fuel_mj"),
        battery_delta_mj: f(l, "battery_delta_mj"),
    }
}

#[test]
fn silverstone_five_lap_plan_meets_the_acceptance() {
    let Some(shared) =
        common::shared("energy_plan::silverstone_five_lap_plan_meets_the_acceptance")
    else {
        return;
    };
    let prof = raceline(&shared, "Silverstone", 10.0);
    let dir = common::tmp("energy_plan_silverstone");
    let csv = write_profile(&dir, "silverstone", &prof);
    let env = write_envelope(&dir, &f1_envelope());
    let veh_path = shared.join("vehicles/f1-hybrid.toml");
    let veh = Vehicle::from_file(&veh_path).expect("vehicle");
    let (laps, total) = (5usize, 375.0);
    // Five unconstrained laps (the dry car, full grip, a fuel target that cannot bind)
    // burn more than the race's total.
    let mut free = veh.clone();
    if let Some(t) = free.targets.as_mut() {
        t.fuel_energy_j = 200e6;
    }
    let sol = solve(
        &prof,
        &free,
        Problem::P1(f1_envelope()),
        &SolveOptions::default(),
    )
    .expect("unconstrained lap");
    let burnt = sol
        .fuel_energy_j
        .as_ref()
        .and_then(|e| e.last())
        .copied()
        .unwrap()
        / 1e6;
    assert!(total < laps as f64 * burnt, "{total} vs 5 x {burnt}");

    let out = dir.join("plan.json");
    let figs = dir.join("figs");
    let o = run(&[
        "--curvature",
        s(&csv),
        "--ds",
        "10",
        "--envelope",
        s(&env),
        "--vehicle",
        s(&veh_path),
        "--race-laps",
        "5",
        "--fuel-total-mj",
        "375",
        "--fuel-mass",
        "on",
        "--kappa-per-lap",
        "1:0.99",
        "--check-monolithic",
        "--json",
        s(&out),
        "--out",
        s(&figs),
        "-q",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}{text}",
        String::from_utf8_lossy(&o.stderr)
    );
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).expect("json")).expect("json");
    assert_eq!(j["schema_version"], "1.1.0");
    assert_eq!(j["converged"], true, "{}", j["stop"]);
    let jl = j["laps"].as_array().expect("laps");
    assert_eq!(jl.len(), laps);
    for key in [
        "lap",
        "fuel_mj",
        "battery_delta_mj",
        "battery_end_mj",
        "mass_kg",
        "kappa",
        "lap_time_s",
        "dT_dfuel_s_per_mj",
        "dT_dbattery_s_per_mj",
    ] {
        assert!(jl.iter().all(|l| !l[key].is_null()), "{key}");
    }
    // Grip falls 1 % over the race; the fuel on board at lap l's start.
    assert!((f(&jl[0], "kappa") - 1.0).abs() < 1e-12);
    assert!((f(&jl[4], "kappa") - 0.99).abs() < 1e-12);
    let mut on_board = total;
    for l in jl {
        let m = veh.chassis.mass_kg + on_board / 43.0;
        assert!((f(l, "mass_kg") - m).abs() < 1e-6, "{l}");
        on_board -= f(l, "fuel_mj");
    }
    let fuel_sum: f64 = jl.iter().map(|l| f(l, "fuel_mj")).sum();
    assert!(fuel_sum <= total + 1e-6, "{fuel_sum}");
    let race = f(&j, "race_time_s");
    let lap_sum: f64 = jl.iter().map(|l| f(l, "lap_time_s")).sum();
    assert!((race - lap_sum).abs() < 1e-9);
    assert!(jl.iter().all(|l| l["tight"] == true));
    // Battery: charge-sustaining by default, every lap's end inside [0, 4] MJ.
    let end = f(&jl[4], "battery_end_mj");
    assert!(end >= 2.0 - 1e-6, "{end}");
    assert!(jl
        .iter()
        .all(|l| (-1e-9..=4.0 + 1e-9).contains(&f(l, "battery_end_mj"))));

    // Within 0.01 % of the whole race as one SOCP.
    let mono = f(&j, "monolithic_race_time_s");
    let rel = (race - mono).abs() / mono;
    eprintln!("plan {race:.5} s, monolithic {mono:.5} s, relative difference {rel:.2e}");
    assert!(rel <= 1e-4, "{race} vs {mono}");

    // The gain over the equal split is reported (and is not a loss).
    let eq = f(&j, "equal_split_race_time_s");
    let gain = f(&j, "gain_over_equal_split_s");
    assert!((gain - (eq - race)).abs() < 1e-9);
    assert!(gain >= -1e-6 * race, "{gain}");
    eprintln!("equal split {eq:.5} s, gain {gain:.5} s");
    assert!(
        text.contains("equal split") && text.contains("monolithic"),
        "{text}"
    );

    // Moving 0.5 MJ of fuel or battery between any two laps, re-solved (each moved
    // plan's laps at the masses and starting charges it implies), gains at most 5 ms.
    let rc = Race {
        laps,
        fuel_total_mj: total,
        battery_start_mj: 2.0,
        battery_end_min_mj: 2.0,
        fuel_mass: true,
        kappa_first: 1.0,
        kappa_last: 0.99,
        grip_per_kg: 0.0,
    };
    let fuel: Vec<f64> = jl.iter().map(|l| f(l, "fuel_mj")).collect();
    let delta: Vec<f64> = jl.iter().map(|l| f(l, "battery_delta_mj")).collect();
    let base: Vec<LapPoint> = jl.iter().map(point).collect();
    let times: Vec<f64> = jl.iter().map(|l| f(l, "lap_time_s")).collect();
    let mut moved = Vec::new();
    for a in 0..laps {
        for b in 0..laps {
            if a == b {
                continue;
            }
            let mut fu = fuel.clone();
            fu[a] -= 0.5;
            fu[b] += 0.5;
            moved.push(("fuel", a, b, rc.points(&veh, &fu, &delta)));
            let mut de = delta.clone();
            de[a] -= 0.5;
            de[b] += 0.5;
            moved.push(("battery", a, b, rc.points(&veh, &fuel, &de)));
        }
    }
    // Only the laps a move changes are solved again.
    let same = |p: &LapPoint, q: &LapPoint| {
        (p.mass_kg - q.mass_kg).abs() < 1e-9
            && (p.fuel_mj - q.fuel_mj).abs() < 1e-9
            && (p.battery_delta_mj - q.battery_delta_mj).abs() < 1e-9
            && (p.battery_start_mj - q.battery_start_mj).abs() < 1e-9
    };
    let mut todo: Vec<LapPoint> = Vec::new();
    for (_, _, _, pts) in &moved {
        for (p, q) in pts.iter().zip(&base) {
            if !same(p, q) && !todo.iter().any(|t| same(t, p)) {
                todo.push(*p);
            }
        }
    }
    // A move that takes the battery out of its bounds is not a plan.
    let feasible = |pts: &[LapPoint]| {
        pts.iter()
            .all(|p| (0.0..=4.0).contains(&(p.battery_start_mj + p.battery_delta_mj)))
            && pts[laps - 1].battery_start_mj + pts[laps - 1].battery_delta_mj >= 2.0 - 1e-9
    };
    todo.retain(|p| {
        (0.0..=4.0).contains(&p.battery_start_mj)
            && (0.0..=4.0).contains(&(p.battery_start_mj + p.battery_delta_mj))
    });
    let vals = solve_points(&prof, &veh, &f1_envelope(), &todo, &PlanOptions::default())
        .expect("moved laps");
    let mut best_gain = f64::NEG_INFINITY;
    let mut checked = 0;
    for (what, a, b, pts) in &moved {
        if !feasible(pts) {
            continue;
        }
        let t: f64 = pts
            .iter()
            .zip(&base)
            .zip(&times)
            .map(|((p, q), t)| {
                if same(p, q) {
                    *t
                } else {
                    let i = todo.iter().position(|x| same(x, p)).expect("solved");
                    vals[i].lap_time_s
                }
            })
            .sum();
        let g = race - t;
        best_gain = best_gain.max(g);
        checked += 1;
        assert!(
            g <= 0.005,
            "moving 0.5 MJ of {what} from lap {} to {} gains {g} s",
            a + 1,
            b + 1
        );
    }
    assert!(checked >= 30, "{checked}");
    eprintln!("{checked} moves of 0.5 MJ, best gain {best_gain:.5} s");

    // The race's marginal values agree across the laps: fuel (the lap's dual plus its
    // mass carried through laps 1..l) where the lap burns its whole allocation, battery
    // (the lap's dual plus the later laps' slopes in their starting charge) where the
    // lap's end charge is off its bounds.
    let within = |name: &str, v: &[f64]| {
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        for x in v {
            assert!(
                (x - mean).abs() <= 0.01 * mean.abs(),
                "{name} values {v:?} disagree by more than 1 %"
            );
        }
        eprintln!("{name} values {v:?}");
    };
    let fv: Vec<f64> = jl
        .iter()
        .filter(|l| f(l, "fuel_used_mj") >= f(l, "fuel_mj") - 1e-3)
        .map(|l| f(l, "fuel_value_s_per_mj"))
        .collect();
    assert!(fv.len() >= 4, "{fv:?}");
    within("fuel", &fv);
    let bv: Vec<f64> = jl
        .iter()
        .filter(|l| {
            let e = f(l, "battery_end_mj");
            e > 1e-3 && e < 4.0 - 1e-3
        })
        .map(|l| f(l, "battery_value_s_per_mj"))
        .collect();
    assert!(bv.len() >= 4, "{bv:?}");
    within("battery", &bv);

    // The fuel-mass sensitivity against the lap model's own central difference in mass
    // (±1 kg, the plan uses ±2.5 kg) at the plan's middle lap.
    let mid = &jl[laps / 2];
    let p = point(mid);
    let lap_t = |m: f64| {
        let mut v = veh.clone();
        v.chassis.mass_kg = m;
        if let lapmcap::vehicle::Powertrain::F1Hybrid(h) = &mut v.powertrain {
            h.batt_energy_init_j = p.battery_start_mj * 1e6;
        }
        if let Some(t) = v.targets.as_mut() {
            t.fuel_energy_j = p.fuel_mj * 1e6;
            t.batt_delta_j = p.battery_delta_mj * 1e6;
        }
        let o = SolveOptions {
            kappa: p.kappa,
            ..SolveOptions::default()
        };
        solve(&prof, &v, Problem::P1(f1_envelope()), &o)
            .expect("mass probe")
            .lap_time_s
    };
    let cd = (lap_t(p.mass_kg + 1.0) - lap_t(p.mass_kg - 1.0)) / 2.0;
    let sens = f(&j, "fuel_mass_s_per_kg_lap");
    eprintln!("fuel-mass sensitivity {sens:.5} s/kg/lap, central difference {cd:.5}");
    assert!((sens - cd).abs() <= 0.02 * cd.abs(), "{sens} vs {cd}");
    assert!((0.004..0.01).contains(&sens), "{sens}");
    let note = j["tyre_load_note"].as_str().expect("note");
    assert!(
        note.contains("0.03 s/kg/lap") && note.contains("--grip-per-kg"),
        "{note}"
    );
    assert!(text.contains("tyre load sensitivity"), "{text}");
    for ext in ["png", "svg"] {
        let p = figs.join(format!("plan_laps.{ext}"));
        assert!(
            std::fs::metadata(&p)
                .map(|m| m.len() > 1000)
                .unwrap_or(false),
            "{}",
            p.display()
        );
    }
}

#[test]
fn bad_input_is_exit_2_naming_the_flag_and_too_little_fuel_is_exit_3() {
    let dir = common::tmp("energy_plan_bad");
    let csv = write_profile(&dir, "oval", &oval_profile(10.0));
    let env = write_envelope(&dir, &f1_envelope());
    let base = [
        "--curvature",
        s(&csv),
        "--envelope",
        s(&env),
        "--ds",
        "10",
        "-q",
    ];
    for (flag, value, why) in [
        ("--race-laps", "0", "--race-laps"),
        ("--race-laps", "x", "--race-laps"),
        ("--kappa-per-lap", "1:0", "--kappa-per-lap"),
        ("--kappa-per-lap", "1:0.9:3", "--kappa-per-lap"),
        ("--fuel-total-mj", "-5", "--fuel-total-mj"),
        ("--fuel-mass", "maybe", "--fuel-mass"),
        ("--grip-per-kg", "-1", "--grip-per-kg"),
    ] {
        let mut args: Vec<&str> = base.to_vec();
        let mut given = vec![(flag, value)];
        if flag != "--race-laps" {
            given.push(("--race-laps", "3"));
        }
        if flag != "--fuel-total-mj" {
            given.push(("--fuel-total-mj", "30"));
        }
        for (f, v) in &given {
            args.push(f);
            args.push(v);
        }
        let o = run(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{flag} {value}: {err}");
        assert!(err.contains(why), "{flag} {value}: {err}");
    }
    // A battery start outside the car's bounds is bad input naming it.
    let mut args = base.to_vec();
    args.extend([
        "--race-laps",
        "3",
        "--fuel-total-mj",
        "30",
        "--battery-start-mj",
        "9",
    ]);
    let o = run(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("battery start"), "{err}");

    // Too little fuel: exit 3 with the least fuel the race needs, and that much (with
    // a margin for the bound's relaxation) plans.
    let mut args = base.to_vec();
    args.extend(["--race-laps", "3", "--fuel-total-mj", "0.3"]);
    let o = run(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    let need: f64 = err
        .split("needs at least ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no least fuel in: {err}"));
    assert!(need > 0.3 && need < 3.0 * 75.0, "{need}");
    let enough = format!("{:.3}", need * 1.05);
    let mut args = base.to_vec();
    args.extend([
        "--race-laps",
        "3",
        "--fuel-total-mj",
        &enough,
        "--json",
        "-",
    ]);
    let o = run(&args);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{need} MJ x 1.05: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json on stdout");
    let used: f64 = j["laps"]
        .as_array()
        .expect("laps")
        .iter()
        .map(|l| f(l, "fuel_used_mj"))
        .sum();
    assert!(used >= need * (1.0 - 1e-6), "{used} < {need}");
    // The document against its JSON Schema (with the reference Python's jsonschema).
    let doc = dir.join("doc.json");
    std::fs::write(&doc, &o.stdout).expect("write doc");
    if let Some(py) = common::python("energy_plan::plan_json_matches_its_schema") {
        let schema = common::repo().join("schemas/lapmcap.plan.schema.json");
        let script = "import json, sys, jsonschema\n\
            s = json.load(open(sys.argv[1]))\n\
            jsonschema.Draft202012Validator.check_schema(s)\n\
            v = jsonschema.Draft202012Validator(s)\n\
            d = json.load(open(sys.argv[2]))\n\
            v.validate(d)\n\
            d['laps'][0]['binding'] = ['other']\n\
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
}

/// A long race (more than 3× `PlanOptions::blocks` laps) is planned first in blocks of
/// consecutive laps sharing their targets, then lap by lap from that plan. It must be as
/// fast as the plan made lap by lap from the start (to 1e-6 of the race), keep the fuel
/// inside the total and every lap's end charge inside the battery's bounds, and take
/// fewer lap solves.
#[test]
fn a_long_race_planned_in_blocks_is_as_fast_as_lap_by_lap() {
    use lapmcap::ocp::plan::{battery_bounds, plan};
    use lapmcap::vehicle::Powertrain;
    let prof = oval_profile(10.0);
    let veh = Vehicle::from_file(Path::new("fixtures/vehicles/f1-hybrid.toml")).expect("vehicle");
    let env = f1_envelope();
    let mut free = veh.clone();
    if let Some(t) = free.targets.as_mut() {
        t.fuel_energy_j = 200e6;
    }
    let sol = solve(&prof, &free, Problem::P1(env), &SolveOptions::default()).expect("free lap");
    let burnt = sol
        .fuel_energy_j
        .as_ref()
        .and_then(|e| e.last())
        .expect("fuel")
        / 1e6;
    let laps = 20usize;
    let b0 = match &veh.powertrain {
        Powertrain::F1Hybrid(h) => h.batt_energy_init_j / 1e6,
        _ => panic!("the fixture is a hybrid"),
    };
    let race = Race {
        laps,
        fuel_total_mj: 0.97 * burnt * laps as f64,
        battery_start_mj: b0,
        battery_end_min_mj: b0,
        fuel_mass: true,
        kappa_first: 1.0,
        kappa_last: 0.99,
        grip_per_kg: 0.0,
    };
    let at = |blocks: usize| {
        let opts = PlanOptions {
            blocks,
            ..PlanOptions::default()
        };
        plan(&prof, &veh, &env, &race, &opts, &|_, _| {}).expect("plan")
    };
    let (blocked, by_lap) = (at(4), at(0));
    assert_eq!((blocked.blocks, by_lap.blocks), (4, 0));
    assert!(blocked.iterations.iter().any(|i| i.stage == "blocks"));
    assert!(by_lap.iterations.iter().all(|i| i.stage == "laps"));
    let (tb, tl) = (blocked.race_time_s, by_lap.race_time_s);
    assert!(
        tb <= tl + 1e-6 * tl,
        "blocks then laps {tb:.6} s against lap by lap {tl:.6} s"
    );
    assert!(blocked.equal_split_race_time_s.expect("equal split") > tb);
    let fuel: f64 = blocked.laps.iter().map(|l| l.fuel_mj).sum();
    assert!(fuel <= race.fuel_total_mj * (1.0 + 1e-9), "fuel {fuel}");
    let (lo, hi) = battery_bounds(&veh);
    for l in &blocked.laps {
        assert!(
            l.battery_end_mj >= lo - 1e-6 && l.battery_end_mj <= hi + 1e-6,
            "lap {} ends at {} MJ",
            l.lap,
            l.battery_end_mj
        );
    }
    let last = blocked.laps.last().expect("laps").battery_end_mj;
    assert!(last >= race.battery_end_min_mj - 1e-6, "finish {last}");
    assert!(
        blocked.lap_solves < by_lap.lap_solves,
        "{} lap solves in blocks against {} lap by lap",
        blocked.lap_solves,
        by_lap.lap_solves
    );
    eprintln!(
        "blocks then laps {tb:.6} s in {} solves; lap by lap {tl:.6} s in {} solves",
        blocked.lap_solves, by_lap.lap_solves
    );
}

/// A small plan for the tests of its report and recording: three laps of the oval at
/// 10 m, grip falling 5 % over the race and the battery allowed down to 1 MJ at the finish
/// (so the plan moves energy between the laps), with the monolithic check; the plan JSON
/// and the `--out` directory, and the exit code.
pub fn oval_plan(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf, Option<i32>) {
    let csv = write_profile(dir, "oval", &oval_profile(10.0));
    let env = write_envelope(dir, &f1_envelope());
    let (json, plots) = (dir.join("plan.json"), dir.join("plots"));
    let o = run(&[
        "--curvature",
        s(&csv),
        "--envelope",
        s(&env),
        "--ds",
        "10",
        "--race-laps",
        "3",
        "--fuel-total-mj",
        "28",
        "--kappa-per-lap",
        "1:0.95",
        "--battery-end-min-mj",
        "1",
        "--check-monolithic",
        "--json",
        s(&json),
        "--out",
        s(&plots),
        "-q",
    ]);
    assert!(
        json.is_file(),
        "no plan document: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    (json, plots, o.status.code())
}
