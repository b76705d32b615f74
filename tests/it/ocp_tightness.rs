//! Every relaxation is tight at the reported solution (paper Fig. 11, DESIGN.md
//! "Tightness") in one solve of lap time + ε·wasted energy, for fuel targets from
//! binding (55 MJ) to surplus (100 MJ) on the F1 car around the repository's GP circuit:
//! (5) and (13) below 1e-6, the loss cones below 1e-6 of their rating (or ≤ 1 kJ of
//! slack energy over the lap), no fallback stage, no warning. The ε term must not move
//! the lap time by more than 1e-7 against the plain minimum lap time, and must remove
//! the waste the plain solve leaves: surplus fuel is not burnt, no more energy is wasted
//! than at the plain optimum, and the simple car never brakes while it drives. Also a_p⁺·a_p⁻ ≈ 0 on grip-limited nodes (Fig. 12).

use crate::ocp_util::*;
use lapmcap::ocp::{solve, Problem, SolveOptions, PATH_ONE_SOLVE};
use lapmcap::vehicle::Vehicle;

fn car(fuel_mj: f64) -> Vehicle {
    let mut veh = Vehicle::f1_hybrid();
    if let Some(t) = veh.targets.as_mut() {
        t.fuel_energy_j = fuel_mj * 1e6;
    }
    veh
}

#[test]
fn one_solve_is_tight_from_binding_to_surplus_fuel() {
    let prof = gp(5.0);
    let env = f1_envelope();
    let mut last_t = f64::INFINITY;
    for fuel_mj in [55.0, 65.0, 75.0, 100.0] {
        let veh = car(fuel_mj);
        let s = solve(&prof, &veh, Problem::P1(env), &SolveOptions::default()).expect("solve");
        let ef = s.fuel_energy_j.as_ref().expect("fuel states");
        let used = ef[ef.len() - 1] / 1e6;
        println!(
            "fuel {fuel_mj:5.1} MJ: T {:.6} s, used {used:.3} MJ, path {}, {} it, slack {:.1} J, gaps {:?}, a+a- max {:.2e}, dT/dEf {:?} s/MJ",
            s.lap_time_s,
            s.solver.path,
            s.solver.iterations,
            s.solver.relaxation_slack_j,
            s.gaps,
            s.ap_product_max_mps4.unwrap_or(0.0),
            s.sensitivity.fuel_target_s_per_mj,
        );
        assert_eq!(
            s.solver.path, PATH_ONE_SOLVE,
            "fuel {fuel_mj}: {:?}",
            s.second_stage_trigger
        );
        assert_eq!(s.stages.len(), 1);
        assert!(s.second_stage_trigger.is_empty() && s.warnings.is_empty());
        assert!(s.gaps.max() < 1e-6, "fuel {fuel_mj}: gaps {:?}", s.gaps);
        assert!(s.solver.relaxation_slack_j < 1e3, "fuel {fuel_mj}");
        assert!(
            s.ap_product_max_mps4.unwrap_or(0.0) < 1e-2,
            "fuel {fuel_mj}: a+·a- on GL nodes"
        );
        // More fuel never costs lap time.
        assert!(s.lap_time_s <= last_t * (1.0 + 1e-7));
        last_t = s.lap_time_s;
        if fuel_mj == 55.0 {
            assert!(used > 55.0 * (1.0 - 1e-6), "55 MJ should bind, used {used}");
            assert!(s.sensitivity.fuel_target_s_per_mj.expect("fuel") < -0.01);
        }
        if fuel_mj == 100.0 {
            assert!(used < 95.0, "surplus fuel must not be burnt, used {used}");
        }
    }
}

#[test]
fn waste_weight_keeps_the_lap_time_and_removes_the_waste() {
    let prof = gp(10.0);
    let env = f1_envelope();
    for (veh, label) in [
        (car(55.0), "f1 55 MJ"),
        (car(100.0), "f1 100 MJ"),
        (Vehicle::simple_gt(), "gt"),
    ] {
        let with = solve(&prof, &veh, Problem::P1(env), &SolveOptions::default()).expect("eps");
        // The plain minimum lap time (ε = 0); its slack cones go to the fallback stage.
        let plain = SolveOptions {
            waste_weight: 0.0,
            ..SolveOptions::default()
        };
        let without = solve(&prof, &veh, Problem::P1(env), &plain).expect("plain");
        let t0 = without.stages[0].lap_time_s;
        let rel = (with.lap_time_s - t0) / t0;
        let w0 = without.stages[0].wasted_energy_j;
        let w = with.stages[0].wasted_energy_j;
        println!(
            "{label}: T_eps {:.7} s vs T* {t0:.7} s (rel {rel:.1e}); W_eps {:.4} MJ vs W of the plain solve {:.4} MJ; plain path {}",
            with.lap_time_s,
            w / 1e6,
            w0 / 1e6,
            without.solver.path
        );
        assert!(rel.abs() <= 1e-7, "{label}: lap time moved by {rel:.2e}");
        assert!(w <= w0 * (1.0 + 1e-6), "{label}: W {w} > {w0}");
        assert_eq!(with.solver.path, PATH_ONE_SOLVE, "{label}");
        // The simple car gains nothing by braking while it drives (1 kW each); the hybrid
        // may, to recover engine power through the MGU-K when fuel flow is capped.
        if with.mguk_power_w.is_none() {
            let both = (0..with.n_nodes)
                .filter(|&k| with.brake_power_w[k] > 1e3 && with.engine_power_w[k] > 1e3)
                .count();
            let both0 = (0..without.n_nodes)
                .filter(|&k| {
                    without.stages.len() == 1
                        && without.brake_power_w[k] > 1e3
                        && without.engine_power_w[k] > 1e3
                })
                .count();
            println!(
                "{label}: nodes braking while driving: {both} (plain one-stage solve: {both0})"
            );
            assert_eq!(both, 0, "{label}: brakes while driving at {both} nodes");
        }
    }
}
