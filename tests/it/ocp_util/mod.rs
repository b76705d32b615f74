//! Helpers of the OCP integration tests: the test envelope, the repository's simulated
//! GP circuit on any grid, realistic laps from the shared racing lines, Problem 3's
//! "measured" lap, and running the cvxpy reference `scripts/ref_ocp.py`.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

use lapmcap::envelope::Envelope;
use lapmcap::lap::{grid, GridProfile};
use lapmcap::ocp::{solve, vmax_from_measured, Problem, SolveOptions};
use lapmcap::sim::SimTrack;
use lapmcap::vehicle::Vehicle;

/// A plausible F1 envelope: a_lat,max ≈ 22 m/s² at 25 m/s and ≈ 52 m/s² at 80 m/s,
/// which puts the F1 hybrid at ≈ 91 s around Silverstone. (The lighter envelope
/// c1 = 1.2e-3, c3 = 12, i.e. ≈ 21 m/s² at 80 m/s, gives ≈ 124 s: a GT car's grip.)
pub fn f1_envelope() -> Envelope {
    Envelope {
        c1: 5e-3,
        c2: 0.02,
        c3: 18.0,
        r_pos: 0.55,
        r_neg: 1.05,
        rho: 1.0,
    }
}

/// Gaussian smoothing of the OpenStreetMap racing lines [m].
pub const SMOOTHING_M: f64 = 10.0;

/// The grid profile of a shared racing line.
pub fn raceline(shared: &Path, name: &str, ds: f64) -> GridProfile {
    let p = shared
        .join("data/tracks/racelines")
        .join(format!("{name}.csv"));
    GridProfile::from_raceline(&p, ds, SMOOTHING_M).expect("racing line")
}

/// The repository's simulated 5.25 km GP circuit (`fixtures/tracks/lapmcap-gp.toml`,
/// the track of `fixtures/gp.mcap`) on the grid of spacing ≈ `ds`: its exact curvature
/// and slope, sampled at the nodes, v_max unbounded. Needs no `../shared`.
pub fn gp(ds: f64) -> GridProfile {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/tracks/lapmcap-gp.toml");
    let track = SimTrack::load(&path).expect("GP track");
    let (n, h) = grid(track.length_m, ds);
    let s_m: Vec<f64> = (0..n).map(|k| k as f64 * h).collect();
    let slope = s_m
        .iter()
        .map(|&s| {
            let q = s / track.step;
            let i = q.floor() as usize % track.slope.len();
            let f = q - q.floor();
            track.slope[i] * (1.0 - f) + track.slope[(i + 1) % track.slope.len()] * f
        })
        .collect();
    GridProfile {
        ds: h,
        gamma: s_m.iter().map(|&s| track.gamma_at(s)).collect(),
        slope,
        v_max: vec![f64::INFINITY; n],
        s_m,
    }
}

/// An oval: two 300 m straights joined by two 60 m-radius half circles, on the grid of
/// spacing ≈ `ds` (flat, v_max unbounded). Needs no `../shared`.
pub fn oval_profile(ds: f64) -> GridProfile {
    let (l, r) = (300.0, 60.0);
    let arc = std::f64::consts::PI * r;
    let (n, h) = grid(2.0 * (l + arc), ds);
    let s_m: Vec<f64> = (0..n).map(|k| k as f64 * h).collect();
    GridProfile {
        ds: h,
        gamma: s_m
            .iter()
            .map(|s| if s % (l + arc) < l { 0.0 } else { 1.0 / r })
            .collect(),
        slope: vec![0.0; n],
        v_max: vec![f64::INFINITY; n],
        s_m,
    }
}

/// Problem 3's profile from a "measured" lap: the Problem 1 lap at 95 % grip, v_max
/// set on its grip-limited nodes.
pub fn measured_p3(prof: &GridProfile, veh: &Vehicle, env: &Envelope) -> GridProfile {
    let opts = SolveOptions {
        kappa: 0.95,
        ..SolveOptions::default()
    };
    let m = solve(prof, veh, Problem::P1(*env), &opts).expect("measured lap");
    let mut p3 = prof.clone();
    p3.v_max = vmax_from_measured(&m.v_mps, &m.grip_limited);
    assert!(
        p3.v_max.iter().any(|v| v.is_finite()),
        "no grip-limited node to bound"
    );
    p3
}

/// Writes the envelope JSON of the CLI contract.
pub fn write_envelope(dir: &Path, env: &Envelope) -> PathBuf {
    let p = dir.join("envelope.json");
    std::fs::write(&p, serde_json::to_string(env).expect("json")).expect("write envelope");
    p
}

/// Writes a profile as a curvature CSV.
pub fn write_profile(dir: &Path, name: &str, prof: &GridProfile) -> PathBuf {
    let p = dir.join(format!("{name}.csv"));
    prof.write_csv(&p).expect("write csv");
    p
}

/// The repository's copy of a vehicle file.
pub fn vehicle_file(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/vehicles")
        .join(format!("{name}.toml"))
}

/// Runs the cvxpy reference and returns its JSON.
pub fn reference(
    py: &Path,
    csv: &Path,
    ds: f64,
    vehicle: &Path,
    envelope: &Path,
    problem: &str,
    solver: &str,
) -> serde_json::Value {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scripts/ref_ocp.py");
    let out = Command::new(py)
        .arg(script)
        .args(["--curvature".as_ref(), csv.as_os_str()])
        .args(["--ds", &ds.to_string()])
        .args(["--vehicle".as_ref(), vehicle.as_os_str()])
        .args(["--envelope".as_ref(), envelope.as_os_str()])
        .args(["--problem", problem, "--solver", solver])
        .output()
        .expect("run ref_ocp.py");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "ref_ocp.py failed: {}\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(stdout.trim()).expect("reference JSON")
}
