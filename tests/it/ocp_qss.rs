//! With the simple power unit and no energy limit, Problem 1's lap time equals the
//! forward–backward quasi-steady-state profile of the same envelope on the same grid
//! (paper: the QSS profile is the minimum-time solution when only the envelope and the
//! power limit bind). Acceptance: within 0.1 %. On the repository's GP circuit, and on
//! Silverstone and Spa when `../shared` is there.

use std::path::Path;

use crate::ocp_util::*;
use lapmcap::ocp::{solve, Problem, SolveOptions};
use lapmcap::sim::qss::{forward_backward, Ends, QssInput};
use lapmcap::vehicle::{Powertrain, Vehicle};

fn matches_qss(track: &str, prof: &lapmcap::lap::GridProfile) {
    let veh = Vehicle::simple_gt();
    let Powertrain::Simple { power_max_w, .. } = veh.powertrain else {
        panic!("simple-gt has the simple power unit")
    };
    let env = f1_envelope();
    let n = prof.n();
    let sol = solve(prof, &veh, Problem::P1(env), &SolveOptions::default()).expect("P1");
    let kappa = vec![1.0; n];
    let power = vec![veh.chassis.wheel_slip_coeff * power_max_w; n];
    let inp = QssInput {
        ds: prof.ds,
        gamma: &prof.gamma,
        slope: &prof.slope,
        v_max: &prof.v_max,
        kappa: &kappa,
        power_w: &power,
    };
    let q = forward_backward(&inp, &veh, &env, Ends::Periodic);
    let t_qss = q.lap_time(prof.ds);
    let rel = (sol.lap_time_s - t_qss) / t_qss;
    let dv = (0..n)
        .map(|k| (sol.v_mps[k] - q.v[k]).abs())
        .fold(0.0, f64::max);
    println!(
        "{track}: SOCP {:.4} s, QSS {t_qss:.4} s, rel diff {rel:.2e}, max |Δv| {dv:.3} m/s",
        sol.lap_time_s
    );
    assert!(
        rel.abs() < 1e-3,
        "{track}: SOCP {} vs QSS {t_qss}",
        sol.lap_time_s
    );
    assert!(sol.solver.max_relaxation_gap < 1e-6);
}

#[test]
fn gp_simple_power_unit_matches_forward_backward_profile() {
    matches_qss("lapmcap-gp", &gp(5.0));
}

/// Needs `../shared`: run by `shared_data` (one test per shared data set).
pub fn real_circuits_simple_power_unit_matches_forward_backward_profile(shared: &Path) {
    for track in ["Silverstone", "Spa"] {
        matches_qss(track, &raceline(shared, track, 5.0));
    }
}
