//! Targets the lap cannot meet end in `Error::Infeasible` naming the constraint family
//! Clarabel's certificate rests on, never in an "optimal" lap: on the repository's GP
//! circuit (10 m grid), and on Silverstone when `../shared` is there.

use std::path::Path;

use crate::ocp_util::*;
use lapmcap::ocp::{solve, Problem, SolveOptions};
use lapmcap::vehicle::Vehicle;
use lapmcap::Error;

fn family_of(veh: &Vehicle, prof: &lapmcap::lap::GridProfile) -> (String, String) {
    match solve(
        prof,
        veh,
        Problem::P1(f1_envelope()),
        &SolveOptions::default(),
    ) {
        Err(e @ Error::Infeasible { .. }) => {
            assert_eq!(e.exit_code(), 3);
            let Error::Infeasible { family, msg } = e else {
                unreachable!()
            };
            println!("{family}: {msg}");
            (family, msg)
        }
        Err(e) => panic!("expected an infeasibility, got: {e}"),
        Ok(s) => panic!("expected an infeasibility, got a lap of {} s", s.lap_time_s),
    }
}

fn impossible_targets_are_named_on(prof: &lapmcap::lap::GridProfile) {
    let mut veh = Vehicle::f1_hybrid();
    veh.targets.as_mut().expect("targets").fuel_energy_j = 20e6;
    let (fam, _) = family_of(&veh, prof);
    assert_eq!(fam, "fuel energy target");

    // Issue 14: a 1 MJ fuel target, the only change from a feasible run, is named first
    // (its certificate share was the smallest of five): it is the one limit whose
    // relaxation alone restores feasibility.
    let mut veh = Vehicle::f1_hybrid();
    veh.targets.as_mut().expect("targets").fuel_energy_j = 1e6;
    let (fam, msg) = family_of(&veh, prof);
    assert_eq!(fam, "fuel energy target", "{msg}");
    assert!(
        msg.starts_with(
            "relaxed alone, the fuel energy target restores feasibility at the least cost"
        ),
        "{msg}"
    );

    let mut veh = Vehicle::f1_hybrid();
    veh.targets.as_mut().expect("targets").batt_delta_j = 3.0e6;
    let (fam, msg) = family_of(&veh, prof);
    assert!(
        fam == "battery energy target"
            || fam == "MGU-K recover limit"
            || fam == "battery energy bounds",
        "{fam}: {msg}"
    );

    let mut veh = Vehicle::f1_hybrid();
    if let lapmcap::vehicle::Powertrain::F1Hybrid(p) = &mut veh.powertrain {
        p.mguk_recover_max_j = 0.0;
        p.mguh_eff = 0.0;
    }
    // Without any recovery the auxiliaries drain the battery: charge-sustaining is impossible.
    let (fam, _) = family_of(&veh, prof);
    assert_eq!(fam, "battery energy target");
}

#[test]
fn impossible_targets_are_named_on_the_gp_circuit() {
    impossible_targets_are_named_on(&gp(10.0));
}

/// Needs `../shared`: run by `shared_data` (one test per shared data set).
pub fn impossible_targets_are_named_at_silverstone(shared: &Path) {
    impossible_targets_are_named_on(&raceline(shared, "Silverstone", 10.0));
}
