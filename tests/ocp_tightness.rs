//! Every relaxation is tight at the reported solution (paper Fig. 11) for fuel targets
//! from binding (60 MJ) to non-binding (100 MJ) on the F1 car: gaps of (5), (13) and the
//! three loss cones below 1e-6. When surplus energy makes the first stage's power split
//! non-unique, the lexicographic second stage must have run and kept the lap time.
//! Also checks a_p⁺·a_p⁻ ≈ 0 on grip-limited nodes (Fig. 12).

mod common;
mod ocp_util;

use lapmcap::ocp::{solve, Problem, SolveOptions};
use lapmcap::vehicle::Vehicle;
use ocp_util::*;

#[test]
fn relaxations_are_tight_from_binding_to_surplus_fuel() {
    let Some(shared) = common::shared("ocp_tightness") else {
        return;
    };
    let prof = raceline(&shared, "Silverstone", 5.0);
    let env = f1_envelope();
    let mut last_t = f64::INFINITY;
    for fuel_mj in [60.0, 70.0, 80.0, 90.0, 100.0] {
        let mut veh = Vehicle::f1_hybrid();
        if let Some(t) = veh.targets.as_mut() {
            t.fuel_energy_j = fuel_mj * 1e6;
        }
        let s = solve(&prof, &veh, Problem::P1(env), &SolveOptions::default()).expect("solve");
        let used = s
            .fuel_energy_j
            .as_ref()
            .map(|e| e[e.len() - 1] / 1e6)
            .unwrap_or(f64::NAN);
        println!(
            "fuel {fuel_mj:5.1} MJ: T {:.4} s, used {used:.3} MJ, stages {}, trigger {:?}, gaps {:?}, a+a- max {:.2e}, dT/dEf {:?} s/MJ",
            s.lap_time_s,
            s.stages.len(),
            s.second_stage_trigger,
            s.gaps,
            s.ap_product_max_mps4.unwrap_or(0.0),
            s.sensitivity.fuel_target_s_per_mj,
        );
        assert!(s.gaps.max() < 1e-6, "fuel {fuel_mj}: gaps {:?}", s.gaps);
        assert!(s.warnings.is_empty(), "fuel {fuel_mj}: {:?}", s.warnings);
        if !s.second_stage_trigger.is_empty() {
            assert_eq!(
                s.stages.len(),
                2,
                "fuel {fuel_mj}: triggered but no second stage"
            );
            let (t1, t2) = (s.stages[0].lap_time_s, s.stages[1].lap_time_s);
            assert!(
                t2 <= t1 * (1.0 + 2e-8),
                "fuel {fuel_mj}: stage 2 lap {t2} vs {t1}"
            );
            assert!(s.stages[1].wasted_energy_j <= s.stages[0].wasted_energy_j * (1.0 + 1e-9));
        }
        // Fig. 12: on grip-limited nodes one of a_p⁺, a_p⁻ vanishes.
        assert!(
            s.ap_product_max_mps4.unwrap_or(0.0) < 1e-2,
            "fuel {fuel_mj}: a+·a- on GL nodes"
        );
        // More fuel never costs lap time.
        assert!(s.lap_time_s <= last_t * (1.0 + 1e-7));
        last_t = s.lap_time_s;
        if fuel_mj == 60.0 {
            assert!(used > 60.0 * (1.0 - 1e-6), "60 MJ should bind, used {used}");
        }
        if fuel_mj == 100.0 {
            assert!(
                used < 100.0 * (1.0 - 1e-3),
                "100 MJ should not bind, used {used}"
            );
            assert!(
                !s.second_stage_trigger.is_empty(),
                "surplus fuel must trigger the second stage"
            );
        }
    }
}
