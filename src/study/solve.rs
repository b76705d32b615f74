//! The optimal-control stage of a study: Problems 1 and 3 on a measured lap (side by
//! side on the rayon pool), and the stand-alone solve of a curvature profile behind
//! `lapmcap solve`.

use std::path::PathBuf;

use serde::Serialize;

use crate::envelope::{read_envelope_json, Envelope};
use crate::error::{Error, Result};
use crate::lap::{GridProfile, LapTable};
use crate::ocp::{self, vmax_from_measured, Problem, ProblemKind, Solution, SolveOptions};
use crate::vehicle::Vehicle;

/// Problems 1 and 3 solved on a measured lap.
#[derive(Debug, Clone, Serialize)]
pub struct Optimal {
    pub p1: Solution,
    pub p3: Solution,
}

/// Solves Problem 1 (with `envelope`) and Problem 3 (v_max = the measured speed on the
/// grip-limited nodes) on the measured lap's curvature.
pub fn solve_lap(table: &LapTable, vehicle: &Vehicle, envelope: &Envelope) -> Result<Optimal> {
    // The lap's sensitivities are a side result of a study: not worth a second solve of
    // each problem where the fuel target does not bind (the default target on a short
    // circuit), which would double the study's solve time.
    let opts = SolveOptions {
        lap_time_alone_duals: false,
        ..SolveOptions::default()
    };
    let profile = table.profile();
    let mut p3_profile = profile.clone();
    p3_profile.v_max = vmax_from_measured(&table.v_mps, &table.grip_limited);
    // The two problems are independent: solve them side by side on the rayon pool (one
    // pool for every parallel stage, so laps studied in parallel share the cores).
    let (p1, p3) = rayon::join(
        || ocp::solve(&profile, vehicle, Problem::P1(*envelope), &opts),
        || ocp::solve(&p3_profile, vehicle, Problem::P3, &opts),
    );
    let (p1, mut p3) = (p1?, p3?);
    p3.envelope = Some(*envelope);
    Ok(Optimal { p1, p3 })
}

/// What `lapmcap solve` is asked to do.
#[derive(Debug, Clone, PartialEq)]
pub struct SolveRequest {
    /// The curvature CSV (`s_m, gamma_1pm[, slope_rad, v_max_mps]`).
    pub curvature: PathBuf,
    /// Nominal grid spacing [m].
    pub ds: f64,
    pub vehicle: Vehicle,
    /// The envelope JSON file.
    pub envelope: PathBuf,
    pub problem: ProblemKind,
    /// Grip scale κ (paper eq. 65).
    pub kappa: f64,
}

/// Solves one problem on a curvature profile. The solution reports the envelope given,
/// also for Problem 3 (which does not use it).
pub fn solve_profile(req: &SolveRequest) -> Result<Solution> {
    crate::lap::profile::check_ds(req.ds)?;
    if !(req.kappa.is_finite() && req.kappa > 0.0) {
        return Err(Error::Usage(format!(
            "--kappa must be > 0, got {}",
            req.kappa
        )));
    }
    let profile = GridProfile::read_csv(&req.curvature, req.ds)?;
    let envelope = read_envelope_json(&req.envelope)?;
    let problem = match req.problem {
        ProblemKind::P1 => Problem::P1(envelope),
        ProblemKind::P3 => Problem::P3,
    };
    let opts = SolveOptions {
        kappa: req.kappa,
        ..SolveOptions::default()
    };
    let mut sol = ocp::solve(&profile, &req.vehicle, problem, &opts)?;
    sol.envelope = Some(envelope);
    Ok(sol)
}
