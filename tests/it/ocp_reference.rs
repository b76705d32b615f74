//! lapmcap's SOCP against the independent cvxpy + ECOS reference (`scripts/ref_ocp.py`,
//! run with the repository's `.venv`): Problems 1 and 3, both power units. Always on the
//! repository's simulated GP circuit (10 m grid), and on Silverstone and Spa (5 m) when
//! `../shared` is there. The lap times must agree within 1e-6 relative, with every
//! relaxation tight. Problem 3's v_max profile is that of a "measured" lap: the
//! Problem 1 lap at 95 % grip, its grip-limited nodes bounded.

use crate::common;

use std::path::Path;

use crate::ocp_util::*;
use lapmcap::lap::GridProfile;
use lapmcap::ocp::{solve, Problem, Solution, SolveOptions};
use lapmcap::vehicle::Vehicle;

/// Largest relative lap-time difference to cvxpy + ECOS over P1/P3 × both cars.
fn compare(py: &Path, dir: &Path, track: &str, prof: &GridProfile, ds: f64) -> f64 {
    let env = f1_envelope();
    let env_path = write_envelope(dir, &env);
    let mut worst: f64 = 0.0;
    for (vname, veh) in [
        ("f1-hybrid", Vehicle::f1_hybrid()),
        ("simple-gt", Vehicle::simple_gt()),
    ] {
        let vfile = vehicle_file(vname);
        let csv = write_profile(dir, &format!("{track}-{vname}-p1"), prof);
        let p1 = solve(prof, &veh, Problem::P1(env), &SolveOptions::default()).expect("P1");
        let r1 = reference(py, &csv, ds, &vfile, &env_path, "p1", "ECOS");
        let p3prof = measured_p3(prof, &veh, &env);
        let csv3 = write_profile(dir, &format!("{track}-{vname}-p3"), &p3prof);
        let p3 = solve(&p3prof, &veh, Problem::P3, &SolveOptions::default()).expect("P3");
        let r3 = reference(py, &csv3, ds, &vfile, &env_path, "p3", "ECOS");
        for (name, ours, theirs) in [("p1", &p1, &r1), ("p3", &p3, &r3)] {
            worst = worst.max(check(track, vname, name, ours, theirs));
        }
    }
    println!("{track}: largest relative difference {worst:.1e}");
    worst
}

fn check(track: &str, vname: &str, name: &str, ours: &Solution, theirs: &serde_json::Value) -> f64 {
    let t_ref = theirs["lap_time_s"].as_f64().expect("reference lap time");
    let rel = (ours.lap_time_s - t_ref).abs() / t_ref;
    println!(
        "{track:11} {vname:9} {name}: lapmcap {:.6} s ({} it, {:.3} s, {})  cvxpy+ECOS {t_ref:.6} s ({} it, {:.3} s)  rel diff {rel:.1e}",
        ours.lap_time_s,
        ours.solver.iterations,
        ours.solver.solve_time_s,
        ours.solver.path,
        theirs["iterations"],
        theirs["solve_time_s"].as_f64().unwrap_or(f64::NAN),
    );
    assert!(
        rel <= 1e-6,
        "{track}/{vname}/{name}: {} vs {t_ref}",
        ours.lap_time_s
    );
    assert!(
        ours.gaps.lethargy.max(ours.gaps.kinetic_energy) < 1e-6,
        "{track}/{vname}/{name}: gaps {:?}",
        ours.gaps
    );
    assert!(
        ours.gaps.max_loss() <= 1e-6 || ours.solver.relaxation_slack_j <= 1e3,
        "{track}/{vname}/{name}: loss cones {:?}, slack {} J",
        ours.gaps,
        ours.solver.relaxation_slack_j
    );
    rel
}

#[test]
fn gp_circuit_lap_times_match_the_cvxpy_reference() {
    let Some(py) = common::python("ocp_reference") else {
        return;
    };
    let dir = common::tmp("ocp_reference_gp");
    let prof = gp(10.0);
    assert_eq!(prof.n(), 525);
    compare(&py, &dir, "lapmcap-gp", &prof, 10.0);
}

/// Needs `../shared`: run by `shared_data` (one test per shared data set).
pub fn real_circuit_lap_times_match_the_cvxpy_reference(shared: &Path) {
    let Some(py) = common::python("ocp_reference_real") else {
        return;
    };
    let dir = common::tmp("ocp_reference_real");
    for track in ["Silverstone", "Spa"] {
        let prof = raceline(shared, track, 5.0);
        compare(&py, &dir, track, &prof, 5.0);
    }
    let p1 = solve(
        &raceline(shared, "Silverstone", 5.0),
        &Vehicle::f1_hybrid(),
        Problem::P1(f1_envelope()),
        &SolveOptions::default(),
    )
    .expect("P1");
    assert!(
        (85.0..95.0).contains(&p1.lap_time_s),
        "F1 lap at Silverstone {}",
        p1.lap_time_s
    );
}
