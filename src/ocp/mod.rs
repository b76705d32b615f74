//! Problems 1 and 3 of the paper as second-order cone programs solved with Clarabel:
//! minimum lap time on a closed-lap grid with the g-g envelope (Problem 1) or a v_max
//! profile (Problem 3), with the simple or the hybrid F1 power unit. The first stage
//! minimises the lap time; when its solution wastes surplus energy (slack loss cones,
//! braking while driving, unneeded fuel) a lexicographic second stage minimises the
//! waste at that lap time (DESIGN.md). Results carry every relaxation's gap and the
//! lap-time sensitivities to the energy targets and to grip.

mod build;
mod lin;
mod result;
mod scaling;
mod sensitivity;
mod solve;

use std::time::Instant;

use serde::{Deserialize, Serialize};

pub use result::{RelaxationGaps, Sensitivity, Solution, SolverSummary, StageReport};

use crate::envelope::Envelope;
use crate::error::Result;
use crate::lap::GridProfile;
use crate::vehicle::{Powertrain, Vehicle};
use build::{Model, Objective};
use result::NodeValues;
use solve::{RunOptions, Solved, Verdict};

/// Which problem to solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Problem {
    /// Problem 1: the g-g envelope limits the accelerations (the profile's v_max is
    /// not used).
    P1(Envelope),
    /// Problem 3: E_k ≤ v_max,k²/2 where the profile's v_max is finite.
    P3,
}

/// Which problem, without its data: `p1` or `p3` in files and on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ProblemKind {
    P1,
    P3,
}

impl ProblemKind {
    /// Both problems, in report order.
    pub const ALL: [ProblemKind; 2] = [ProblemKind::P1, ProblemKind::P3];

    /// `p1` or `p3`.
    pub fn key(self) -> &'static str {
        match self {
            ProblemKind::P1 => "p1",
            ProblemKind::P3 => "p3",
        }
    }
}

impl std::fmt::Display for ProblemKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.key())
    }
}

impl std::str::FromStr for ProblemKind {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "p1" => Ok(ProblemKind::P1),
            "p3" => Ok(ProblemKind::P3),
            _ => Err(format!("unknown problem '{s}' (expected p1 or p3)")),
        }
    }
}

impl Problem {
    /// The problem without its data.
    pub fn kind(&self) -> ProblemKind {
        match self {
            Problem::P1(_) => ProblemKind::P1,
            Problem::P3 => ProblemKind::P3,
        }
    }
}

/// Options of [`solve`].
#[derive(Debug, Clone, PartialEq)]
pub struct SolveOptions {
    /// Uniform grip scale κ (paper eq. 65): multiplies c1, c2, c3 (Problem 1).
    pub kappa: f64,
    /// Optional per-node grip profile, multiplied by `kappa` (length N).
    pub kappa_profile: Option<Vec<f64>>,
    /// Run the lexicographic second stage when the first one wastes energy.
    pub lexicographic: bool,
    /// Clarabel iteration limit per attempt.
    pub max_iter: u32,
    /// Print Clarabel's iteration log.
    pub verbose: bool,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            kappa: 1.0,
            kappa_profile: None,
            lexicographic: true,
            max_iter: 200,
            verbose: false,
        }
    }
}

/// Largest gap of relaxations (5) and (13) a valid solution may show.
pub const TIGHTNESS_TOL: f64 = 1e-6;

/// Stage 2 keeps T ≤ T*·(1 + this).
const LAP_TIME_SLACK: f64 = 1e-8;

/// Problem 3's v_max profile from a measured lap (paper Section IV-D): the measured
/// speed on grip-limited nodes, unbounded (`INFINITY`) elsewhere.
pub fn vmax_from_measured(v_measured: &[f64], grip_limited: &[bool]) -> Vec<f64> {
    v_measured
        .iter()
        .zip(grip_limited)
        .map(|(&v, &gl)| {
            if gl && v.is_finite() && v > 0.0 {
                v
            } else {
                f64::INFINITY
            }
        })
        .collect()
}

/// Solves Problem 1 or 3 on `profile` for `vehicle`. Errors: [`crate::Error::Usage`]
/// for inconsistent inputs, [`crate::Error::Infeasible`] naming the constraint family
/// the certificate rests on, [`crate::Error::Solver`] when no attempt reaches a valid
/// (tight) optimum.
pub fn solve(
    profile: &GridProfile,
    vehicle: &Vehicle,
    problem: Problem,
    opts: &SolveOptions,
) -> Result<Solution> {
    let n = profile.n();
    let kappa: Vec<f64> = match &opts.kappa_profile {
        Some(p) => p.iter().map(|k| k * opts.kappa).collect(),
        None => vec![opts.kappa; n],
    };
    let t_build = Instant::now();
    let model = Model::new(profile, vehicle, &problem, &kappa)?;
    let prog1 = model.build(Objective::LapTime);
    let build1 = t_build.elapsed().as_secs_f64();
    let run_opts = RunOptions {
        max_iter: opts.max_iter,
        verbose: opts.verbose,
        tol_gap: 1e-8,
        refine_tol: (3e-9, 3e-10),
    };
    let tight = |g: &RelaxationGaps| -> Option<String> {
        let worst = g.lethargy.max(g.kinetic_energy);
        (worst > TIGHTNESS_TOL)
            .then(|| format!("relaxation (5)/(13) gap {worst:.2e} > {TIGHTNESS_TOL:.0e}"))
    };
    let valid = |x: &[f64]| match tight(&result::evaluate(&model, x).gaps) {
        None => Verdict::Accept,
        Some(why) => Verdict::Reject(why),
    };
    // Stage 2 also wants every loss cone tight; an attempt that is not is kept as a
    // fallback while the other settings are tried.
    let valid2 = |x: &[f64]| {
        let g = result::evaluate(&model, x).gaps;
        match tight(&g) {
            Some(why) => Verdict::Reject(why),
            None if g.max_loss() > TIGHTNESS_TOL => Verdict::Soft(
                format!("loss cone gap {:.2e} > {TIGHTNESS_TOL:.0e}", g.max_loss()),
                g.max_loss(),
            ),
            None => Verdict::Accept,
        }
    };
    let s1 = solve::run(&prog1, run_opts, solve::LADDER_LEN, valid)?;
    let nv1 = result::evaluate(&model, &s1.x);
    let sens = sensitivity::from_duals(&model, &prog1, &s1, opts.kappa);
    let lap_time = lap_time_of(&model, &nv1);
    let mut stages = vec![stage_report(1, "lap time", &s1, build1, lap_time, &nv1)];
    let mut warnings = Vec::new();
    let triggers = result::second_stage_triggers(&model, &nv1);
    let mut reported: (NodeValues, String) = (nv1, format!("{:?}", s1.status));
    let mut iterations = s1.iterations;
    let mut solve_time = s1.total_time_s;
    let mut build_time = build1;
    if !triggers.is_empty() && opts.lexicographic {
        // The waste objective sums fuel (tens of MJ) with per-node losses of a few joules:
        // Clarabel's default gap tolerance (1e-8) would leave loss cones slack by ~1e-5 of
        // their rating, so stage 2 asks for 1e-9 (1e-10 stalls on harder circuits). (5) and (13) must hold as in stage 1;
        // if no setting makes every loss cone tight, the tightest attempt is reported with
        // a warning (the slack is then a fraction of a watt on the small MGU-H rating).
        // Its refinement stops at the stage-1 tolerances too (−25 % of its time); every
        // gap is still checked against 1e-6 and the last rung keeps Clarabel's defaults.
        let strict = RunOptions {
            tol_gap: 1e-9,
            ..run_opts
        };
        let mut failures = Vec::new();
        // Stage 2 may spend the lap-time slack on λ > 1/v where that lowers losses; if
        // that opens (5) beyond the tolerance, the slack is cut tenfold.
        for slack in [LAP_TIME_SLACK, LAP_TIME_SLACK / 10.0] {
            let t = Instant::now();
            let prog2 = model.build(Objective::Waste {
                lap_objective_max: s1.objective * (1.0 + slack),
            });
            let build2 = t.elapsed().as_secs_f64();
            build_time += build2;
            match solve::run(&prog2, strict, solve::LADDER_LEN, valid2) {
                Ok(s2) => {
                    let nv2 = result::evaluate(&model, &s2.x);
                    let lt2 = lap_time_of(&model, &nv2);
                    let mut rep = stage_report(2, "wasted energy", &s2, build2, lt2, &nv2);
                    rep.objective = format!("wasted energy, lap time <= T*(1 + {slack:.0e})");
                    rep.attempts.splice(0..0, failures.drain(..));
                    stages.push(rep);
                    iterations += s2.iterations;
                    solve_time += s2.total_time_s;
                    if nv2.gaps.max_loss() > TIGHTNESS_TOL {
                        warnings.push(format!(
                            "second stage left a loss cone slack by {:.2e} of its rating",
                            nv2.gaps.max_loss()
                        ));
                    }
                    reported = (nv2, format!("{:?}", s2.status));
                    break;
                }
                Err(e) => failures.push(format!("lap-time slack {slack:.0e}: {e}")),
            }
        }
        if !failures.is_empty() {
            warnings.push(format!(
                "second stage failed, first-stage power split reported: {}",
                failures.join("; ")
            ));
        }
    }
    let (nv, status) = reported;
    let gaps = nv.gaps.clone();
    let gl_count = nv.grip_limited.iter().filter(|g| **g).count();
    let ap_product: Option<Vec<f64>> = match (&nv.a_pos, &nv.a_neg) {
        (Some(p), Some(m)) => Some(
            (0..n)
                .map(|k| if nv.grip_limited[k] { p[k] * m[k] } else { 0.0 })
                .collect(),
        ),
        _ => None,
    };
    let ap_max = ap_product
        .as_ref()
        .map(|v| v.iter().fold(0.0f64, |a, b| a.max(b.abs())));
    let (problem_name, envelope) = match problem {
        Problem::P1(env) => ("p1", Some(env)),
        Problem::P3 => ("p3", None),
    };
    Ok(Solution {
        problem: problem_name.into(),
        vehicle: vehicle.name.clone(),
        powertrain: match vehicle.powertrain {
            Powertrain::Simple { .. } => "simple".into(),
            Powertrain::F1Hybrid(_) => "f1-hybrid".into(),
        },
        lap_time_s: lap_time,
        envelope,
        kappa: opts.kappa,
        solver: SolverSummary {
            status,
            iterations,
            solve_time_s: solve_time,
            build_time_s: build_time,
            max_relaxation_gap: gaps.max(),
        },
        stages,
        second_stage_trigger: triggers,
        gaps,
        sensitivity: sens,
        n_nodes: n,
        ds_m: profile.ds,
        lap_length_m: profile.lap_length(),
        n_variables: prog1.q.len(),
        n_constraints: prog1.b.len(),
        grip_limited_count: gl_count,
        ap_product_max_mps4: ap_max,
        warnings,
        s_m: profile.s_m.clone(),
        v_mps: nv.v,
        e_kin_m2ps2: nv.e,
        lethargy_spm: nv.lam,
        a_lat_mps2: nv.a_lat,
        a_p_mps2: nv.a_p,
        a_p_pos_mps2: nv.a_pos,
        a_p_neg_mps2: nv.a_neg,
        grip_limited: nv.grip_limited,
        ap_product_mps4: ap_product,
        engine_power_w: nv.engine_w,
        brake_power_w: nv.brake_w,
        mguk_power_w: nv.mguk_w,
        mguh_power_w: nv.mguh_w,
        fuel_power_w: nv.fuel_w,
        battery_power_w: nv.battery_w,
        batt_energy_j: nv.eb_j,
        fuel_energy_j: nv.ef_j,
    })
}

/// Σ Δs·λ_k [s].
fn lap_time_of(model: &Model, nv: &NodeValues) -> f64 {
    nv.lam.iter().sum::<f64>() * model.ds
}

fn stage_report(
    stage: u8,
    objective: &str,
    s: &Solved,
    build: f64,
    lap_time: f64,
    nv: &NodeValues,
) -> StageReport {
    StageReport {
        stage,
        objective: objective.into(),
        status: format!("{:?}", s.status),
        iterations: s.iterations,
        build_time_s: build,
        solve_time_s: s.solve_time_s,
        lap_time_s: lap_time,
        wasted_energy_j: nv.wasted_j,
        gaps: nv.gaps.clone(),
        kkt_dim: s.kkt[0],
        kkt_nnz: s.kkt[1],
        ldl_nnz: s.kkt[2],
        attempts: s.attempts.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vmax_keeps_measured_speed_on_grip_limited_nodes_only() {
        let v = [50.0, 60.0, 70.0, f64::NAN];
        let gl = [true, false, true, true];
        let vm = vmax_from_measured(&v, &gl);
        assert_eq!(vm[0], 50.0);
        assert!(vm[1].is_infinite());
        assert_eq!(vm[2], 70.0);
        assert!(vm[3].is_infinite());
    }
}
