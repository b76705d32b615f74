//! With the simple power unit and no energy limit, Problem 1's lap time equals the
//! forward–backward quasi-steady-state profile of the same envelope on the same grid
//! (paper: the QSS profile is the minimum-time solution when only the envelope and the
//! power limit bind). Acceptance: within 0.1 %. On the repository's GP circuit, and on
//! Silverstone and Spa when `../shared` is there. On the combined shape too (a box ∩
//! ellipse, ρ > 1), whose corner-speed nodes sit on the box's edge and may still
//! accelerate or brake there by r±·a_lat,max·√(ρ² − 1).

use std::path::Path;

use crate::ocp_util::*;
use lapmcap::ocp::{solve, Problem, SolveOptions};
use lapmcap::sim::qss::{forward_backward, Ends, QssInput};
use lapmcap::vehicle::{Powertrain, Vehicle};

fn matches_qss(track: &str, prof: &lapmcap::lap::GridProfile) -> f64 {
    let (t, t_qss, gap, _) = socp_and_qss(track, prof, &f1_envelope());
    let rel = (t - t_qss) / t_qss;
    assert!(rel.abs() < 1e-3, "{track}: SOCP {t} vs QSS {t_qss}");
    assert!(gap < 1e-6);
    t
}

/// Problem 1's lap time, the forward–backward profile's, Problem 1's largest relaxation
/// gap and the largest |Δv| between the two profiles [m/s], for `env`.
fn socp_and_qss(
    track: &str,
    prof: &lapmcap::lap::GridProfile,
    env: &lapmcap::envelope::Envelope,
) -> (f64, f64, f64, f64) {
    let veh = Vehicle::simple_gt();
    let Powertrain::Simple { power_max_w, .. } = veh.powertrain else {
        panic!("simple-gt has the simple power unit")
    };
    let env = *env;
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
        "{track}: SOCP {:.4} s, QSS {t_qss:.4} s, rel diff {rel:.2e}, max |Δv| {dv:.3} m/s, gap {:.2e}",
        sol.lap_time_s, sol.solver.max_relaxation_gap
    );
    (sol.lap_time_s, t_qss, sol.solver.max_relaxation_gap, dv)
}

#[test]
fn gp_simple_power_unit_matches_forward_backward_profile() {
    matches_qss("lapmcap-gp", &gp(5.0));
}

/// The box ∩ ellipse of a combined radius: Problem 1 is exact and is the forward–backward
/// profile of the same shape, and the larger combined grip is faster than the
/// half-ellipses.
#[test]
fn gp_combined_shape_matches_forward_backward_profile() {
    let prof = gp(5.0);
    let paper = matches_qss("lapmcap-gp", &prof);
    let env = lapmcap::envelope::Envelope {
        rho: 1.15,
        ..f1_envelope()
    };
    let (combined, t_qss, gap, dv) = socp_and_qss("lapmcap-gp, rho 1.15", &prof, &env);
    let gain = (paper - combined) / paper;
    println!("rho 1.15 is {:.2} % faster", 100.0 * gain);
    // Reached: 3.4e-10 apart in lap time, max |Δv| below 1 mm/s, gap 1.8e-10, 0.52 % faster
    // than the half-ellipses. (Before the profile let the corner-speed nodes use the box's
    // edge, it was 0.26 % slower than Problem 1, max |Δv| 1.02 m/s.)
    assert!(gap < 1e-6, "{gap}");
    assert!(
        ((combined - t_qss) / t_qss).abs() < 1e-6 && dv < 0.01,
        "{combined} vs {t_qss}, max |Δv| {dv}"
    );
    assert!(gain > 0.004 && gain < 0.01, "{paper} s vs {combined} s");
}

/// Needs `../shared`: run by `shared_data` (one test per shared data set).
pub fn real_circuits_simple_power_unit_matches_forward_backward_profile(shared: &Path) {
    for track in ["Silverstone", "Spa"] {
        matches_qss(track, &raceline(shared, track, 5.0));
    }
}
