//! lapmcap's SOCP against the independent cvxpy + ECOS reference (`scripts/ref_ocp.py`)
//! on real circuits: Problems 1 and 3, both power units, Silverstone and Spa. The lap
//! times must agree within 1e-5 relative. Problem 3's v_max profile is that of a
//! "measured" lap: the Problem 1 lap at 95 % grip, its grip-limited nodes bounded.

mod common;
mod ocp_util;

use lapmcap::ocp::{solve, vmax_from_measured, Problem, SolveOptions};
use lapmcap::vehicle::Vehicle;
use ocp_util::*;

#[test]
fn lap_times_match_the_cvxpy_reference() {
    let Some(shared) = common::shared("ocp_reference") else {
        return;
    };
    let Some(py) = common::python("ocp_reference") else {
        return;
    };
    let dir = common::tmp("ocp_reference");
    let env = f1_envelope();
    let env_path = write_envelope(&dir, &env);
    let ds = 5.0;
    let stage1 = SolveOptions {
        lexicographic: false,
        ..SolveOptions::default()
    };
    let mut worst: f64 = 0.0;
    for track in ["Silverstone", "Spa"] {
        let prof = raceline(&shared, track, ds);
        for (vname, veh) in [
            ("f1-hybrid", Vehicle::f1_hybrid()),
            ("simple-gt", Vehicle::simple_gt()),
        ] {
            let vfile = vehicle_file(vname);
            let csv = write_profile(&dir, &format!("{track}-{vname}-p1"), &prof);
            let p1 = solve(&prof, &veh, Problem::P1(env), &stage1).expect("P1");
            let r1 = reference(&py, &csv, ds, &vfile, &env_path, "p1", "ECOS");

            let measured = solve(
                &prof,
                &veh,
                Problem::P1(env),
                &SolveOptions {
                    kappa: 0.95,
                    ..stage1.clone()
                },
            )
            .expect("measured lap");
            let mut p3prof = prof.clone();
            p3prof.v_max = vmax_from_measured(&measured.v_mps, &measured.grip_limited);
            let bounded = p3prof.v_max.iter().filter(|v| v.is_finite()).count();
            assert!(
                bounded > 0,
                "{track}/{vname}: no grip-limited node to bound"
            );
            let csv3 = write_profile(&dir, &format!("{track}-{vname}-p3"), &p3prof);
            let p3 = solve(&p3prof, &veh, Problem::P3, &stage1).expect("P3");
            let r3 = reference(&py, &csv3, ds, &vfile, &env_path, "p3", "ECOS");

            for (name, ours, theirs) in [("p1", &p1, &r1), ("p3", &p3, &r3)] {
                let t_ref = theirs["lap_time_s"].as_f64().expect("reference lap time");
                let rel = (ours.lap_time_s - t_ref).abs() / t_ref;
                println!(
                    "{track:11} {vname:9} {name}: lapmcap {:.6} s ({} it, {:.3} s)  cvxpy+ECOS {t_ref:.6} s ({} it, {:.3} s)  rel diff {rel:.1e}",
                    ours.lap_time_s,
                    ours.solver.iterations,
                    ours.solver.solve_time_s,
                    theirs["iterations"],
                    theirs["solve_time_s"].as_f64().unwrap_or(f64::NAN),
                );
                assert!(
                    rel <= 1e-5,
                    "{track}/{vname}/{name}: {} vs {t_ref}",
                    ours.lap_time_s
                );
                assert!(
                    ours.solver.max_relaxation_gap < 1e-6,
                    "{track}/{vname}/{name}: gap"
                );
                worst = worst.max(rel);
            }
            if vname == "f1-hybrid" && track == "Silverstone" {
                assert!(
                    (85.0..95.0).contains(&p1.lap_time_s),
                    "F1 lap at Silverstone {}",
                    p1.lap_time_s
                );
            }
        }
    }
    println!("largest relative difference {worst:.1e}");
}
