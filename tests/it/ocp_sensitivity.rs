//! The lap-time sensitivities read from the duals (fuel target, battery target, grip κ)
//! against central finite differences of two extra solves each: within 1 %. On the
//! repository's GP circuit (10 m grid) with a binding fuel target, and on Silverstone
//! (5 m) when `../shared` is there.

use std::path::Path;

use crate::ocp_util::*;
use lapmcap::lap::GridProfile;
use lapmcap::ocp::{solve, Problem, SolveOptions};
use lapmcap::vehicle::Vehicle;

fn lap(prof: &GridProfile, veh: &Vehicle, kappa: f64) -> (f64, lapmcap::ocp::Sensitivity) {
    lap_with(prof, veh, kappa, &f1_envelope())
}

fn lap_with(
    prof: &GridProfile,
    veh: &Vehicle,
    kappa: f64,
    env: &lapmcap::envelope::Envelope,
) -> (f64, lapmcap::ocp::Sensitivity) {
    let opts = SolveOptions {
        kappa,
        ..SolveOptions::default()
    };
    let s = solve(prof, veh, Problem::P1(*env), &opts).expect("solve");
    (s.lap_time_s, s.sensitivity)
}

fn with_targets(fuel_j: f64, batt_j: f64) -> Vehicle {
    let mut v = Vehicle::f1_hybrid();
    let t = v.targets.as_mut().expect("f1 targets");
    t.fuel_energy_j = fuel_j;
    t.batt_delta_j = batt_j;
    v
}

fn check(name: &str, dual: f64, fd: f64) {
    let rel = (dual - fd).abs() / fd.abs();
    println!(
        "{name}: dual {dual:+.5}, central FD {fd:+.5}, rel diff {:.2} %",
        100.0 * rel
    );
    assert!(rel < 0.01, "{name}: dual {dual} vs FD {fd}");
}

fn sensitivities_match(prof: &GridProfile, fuel: f64) {
    let batt = 0.0;
    let (_, sens) = lap(prof, &with_targets(fuel, batt), 1.0);

    let h = 0.5e6;
    let (tp, _) = lap(prof, &with_targets(fuel + h, batt), 1.0);
    let (tm, _) = lap(prof, &with_targets(fuel - h, batt), 1.0);
    let fd = (tp - tm) / (2.0 * h / 1e6);
    check(
        "dT/dE_f,target [s/MJ]",
        sens.fuel_target_s_per_mj.expect("fuel"),
        fd,
    );

    let h = 0.1e6;
    let (tp, _) = lap(prof, &with_targets(fuel, batt + h), 1.0);
    let (tm, _) = lap(prof, &with_targets(fuel, batt - h), 1.0);
    let fd = (tp - tm) / (2.0 * h / 1e6);
    check(
        "dT/dDeltaE_b,target [s/MJ]",
        sens.battery_target_s_per_mj.expect("battery"),
        fd,
    );

    let h = 0.005;
    let veh = with_targets(fuel, batt);
    let (tp, _) = lap(prof, &veh, 1.0 + h);
    let (tm, _) = lap(prof, &veh, 1.0 - h);
    let fd = (tp - tm) / (2.0 * h);
    check("dT/dkappa [s]", sens.kappa_s.expect("kappa"), fd);
}

/// With a combined radius κ also enters the box's rows, written as cone heads: the
/// sensitivity reads them with the rest.
#[test]
fn gp_kappa_sensitivity_of_the_combined_shape_matches_finite_differences() {
    let prof = gp(10.0);
    let veh = with_targets(60e6, 0.0);
    let env = lapmcap::envelope::Envelope {
        rho: 1.15,
        ..f1_envelope()
    };
    let (_, sens) = lap_with(&prof, &veh, 1.0, &env);
    let h = 0.005;
    let (tp, _) = lap_with(&prof, &veh, 1.0 + h, &env);
    let (tm, _) = lap_with(&prof, &veh, 1.0 - h, &env);
    let fd = (tp - tm) / (2.0 * h);
    check("dT/dkappa, rho 1.15 [s]", sens.kappa_s.expect("kappa"), fd);
}

#[test]
fn gp_dual_sensitivities_match_finite_differences() {
    sensitivities_match(&gp(10.0), 60e6);
}

/// Needs `../shared`: run by `shared_data` (one test per shared data set).
pub fn silverstone_dual_sensitivities_match_finite_differences(shared: &Path) {
    sensitivities_match(&raceline(shared, "Silverstone", 5.0), 75e6);
}

/// Where the fuel target does not bind, the battery dual is T*'s own (issue 22): the one
/// solve's waste term would price the fuel that charging the battery burns (about 5e-4
/// s/MJ on this oval, where T* is flat in the battery target to 1e-6 s/MJ), so the
/// battery and κ sensitivities come from the lap time alone. The dual lies between the
/// backward and forward differences of T* (the subgradient bound, to 1e-7·T); where fuel
/// binds, the one solve's duals are kept.
#[test]
fn battery_dual_where_fuel_is_in_surplus_is_the_lap_times_own() {
    let prof = oval_profile(10.0);
    let (h, fuel) = (0.25, 20e6);
    let t = |b: f64| lap(&prof, &with_targets(fuel, b * 1e6), 1.0);
    for b in [-0.5, 0.0] {
        let (t0, s) = t(b);
        let (tm, tp) = (t(b - h).0, t(b + h).0);
        let dual = s.battery_target_s_per_mj.expect("battery");
        println!(
            "oval, E_f = 20 MJ, ΔE_b = {b}: dual {dual:+.3e} s/MJ in [{:+.3e}, {:+.3e}]",
            (t0 - tm) / h,
            (tp - t0) / h
        );
        assert!(s.lap_time_alone, "{s:?}");
        assert!(s.fuel_target_s_per_mj.expect("fuel").abs() < 1e-6, "{s:?}");
        let slack = (tp - t0 - dual * h).min(tm - t0 + dual * h);
        assert!(
            slack >= -1e-7 * t0,
            "dual {dual} outside the differences: {slack}"
        );
        assert!(dual.abs() < 1e-4, "{dual}");
    }
    // 6 MJ binds on the oval: the one solve's duals.
    let (_, s) = lap(&prof, &with_targets(6e6, 0.0), 1.0);
    assert!(!s.lap_time_alone && s.fuel_target_s_per_mj.expect("fuel") < -0.01);
}
