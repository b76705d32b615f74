//! Problems 1 and 3 of the paper as second-order cone programs solved with Clarabel:
//! minimum lap time on a closed-lap grid with the g-g envelope (Problem 1) or a v_max
//! profile (Problem 3), with the simple or the hybrid F1 power unit.
//!
//! Tight by construction, in one solve (DESIGN.md, "Tightness"): the objective is
//! mean(λ̂) + ε·W, W the wasted energy in MJ (fuel, friction brakes, the three losses),
//! so that the solver itself drives every loss cone to equality and the power split is
//! physical. ε ([`WASTE_WEIGHT`]) moves the lap time by ΔT ≤ ε·(S/V0)·(W* − W_ε)
//! (W* the wasted energy of the lexicographic optimum, W_ε that of the solution): with
//! ε = 1e-5/MJ, 1e-7 of a 90 s lap allows 7.6 kJ of trade between lap time and waste.
//! Measured against the plain minimum lap time (`tests/ocp_tightness.rs`, and the
//! `waste_weight_probe` of `tests/ocp_sweep.rs` on Silverstone at 10/5/2/1 m): shifts
//! of 1e-10 to 5e-8, and 1.4e-7 at 2 m, where Clarabel ends AlmostSolved with an
//! objective gap of 1.1e-7 (its accuracy, not ε: ε = 1e-6 and 1e-4 gave −1.8e-8 and
//! +1.5e-8 there); ε = 1e-4 moved the simple car's lap by 1.5e-5 (it then lifts
//! instead of braking). Only when a loss cone is
//! still slack after it does a lexicographic fallback stage keep every constraint, add
//! T ≤ T_ε·(1 + 1e-8) and minimise W; which path each solve took, and what triggered a
//! fallback, is reported. Results carry every relaxation's gap, the lap total of loss
//! cone slack energy, and the lap-time sensitivities to the energy targets and to grip.
//!
//! Layout: `model/` (one file per constraint family, by paper equation), `assembly.rs`
//! (the generic sparse/cone builder), `solve.rs` (Clarabel and its settings ladder),
//! `result.rs` (SI solution and gaps), `sensitivity.rs` (duals), `sweep.rs` (Problem 1 over a
//! grid of targets, grip and mass with one persistent solver per worker), `plan/` (a race
//! energy plan across laps: cutting planes over the laps' value functions, the stacked
//! monolithic race). The curvature CSV is read in [`crate::lap::profile`], the
//! `solve` command runs in [`crate::study::solve`].

mod assembly;
mod lin;
mod model;
pub mod plan;
mod relax;
mod result;
mod scaling;
mod sensitivity;
mod solve;
mod sweep;

use std::time::Instant;

pub use sweep::{
    grid_points, sweep, PointResult, SweepOptions, SweepPoint, SWEEP_FAILED, SWEEP_FULL,
    SWEEP_PERSISTENT,
};

pub use result::{
    RelaxationGaps, Sensitivity, Solution, SolverSummary, StageReport, LOSS_GAP_TOL, PATH_FALLBACK,
    PATH_ONE_SOLVE, SLACK_ENERGY_TOL_J,
};

use crate::envelope::Envelope;
use crate::error::{Error, Result};
use crate::lap::GridProfile;
use crate::vehicle::Vehicle;
use model::{Model, Objective};
use result::NodeValues;
use solve::{RunOptions, Solved, Verdict};

/// Which problem, without its data: `p1` or `p3` in files and on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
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
    fn from_str(s: &str) -> std::result::Result<ProblemKind, String> {
        match s {
            "p1" => Ok(ProblemKind::P1),
            "p3" => Ok(ProblemKind::P3),
            other => Err(format!("unknown problem '{other}' (expected p1 or p3)")),
        }
    }
}

/// Which problem to solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Problem {
    /// Problem 1: the g-g envelope limits the accelerations (the profile's v_max is
    /// not used).
    P1(Envelope),
    /// Problem 3: E_k ≤ v_max,k²/2 where the profile's v_max is finite.
    P3,
}

impl Problem {
    /// The problem's kind.
    pub fn kind(&self) -> ProblemKind {
        match self {
            Problem::P1(_) => ProblemKind::P1,
            Problem::P3 => ProblemKind::P3,
        }
    }
}

/// Weight ε of the wasted energy W [MJ] in the objective mean(λ̂) + ε·W.
pub const WASTE_WEIGHT: f64 = 1e-5;

/// Options of [`solve`].
#[derive(Debug, Clone, PartialEq)]
pub struct SolveOptions {
    /// Uniform grip scale κ (paper eq. 65): multiplies c1, c2, c3 (Problem 1).
    pub kappa: f64,
    /// Optional per-node grip profile, multiplied by `kappa` (length N).
    pub kappa_profile: Option<Vec<f64>>,
    /// ε of the objective mean(λ̂) + ε·W [per MJ]; 0 minimises the lap time alone
    /// (the loss cones may then stay slack: with `lexicographic`, the fallback runs).
    pub waste_weight: f64,
    /// Run the lexicographic fallback stage when a loss cone is still slack after the
    /// one solve; without it such a solve is a solver failure.
    pub lexicographic: bool,
    /// Try a first rung with Clarabel's iterative refinement off, accepted only when
    /// it reports Solved, its objectives agree and every relaxation is tight.
    pub fast_first: bool,
    /// Where the fuel target does not bind, take the battery and κ sensitivities from a
    /// second solve of the lap time alone (`sensitivity.rs`): the one solve's waste term
    /// biases them there. It costs that second solve; a study's P1 and P3 (`ingest`,
    /// `batch`, `report`, `compare`) turn it off and keep the one solve's duals, marked by
    /// `sensitivity.lap_time_alone` = false.
    pub lap_time_alone_duals: bool,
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
            waste_weight: WASTE_WEIGHT,
            lexicographic: true,
            fast_first: true,
            lap_time_alone_duals: true,
            max_iter: 200,
            verbose: false,
        }
    }
}

/// Largest gap of relaxations (5) and (13) a valid solution may show.
pub const TIGHTNESS_TOL: f64 = 1e-6;

/// The fallback stage keeps T ≤ T_ε·(1 + this), then a tenth of it.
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

/// Why (5) or (13) is not tight.
fn fault_5_13(g: &RelaxationGaps) -> Option<String> {
    let worst = g.lethargy.max(g.kinetic_energy);
    (worst > TIGHTNESS_TOL)
        .then(|| format!("relaxation (5)/(13) gap {worst:.2e} > {TIGHTNESS_TOL:.0e}"))
}

/// Solves Problem 1 or 3 on `profile` for `vehicle`. Errors: [`Error::Model`] for
/// inconsistent model data, [`Error::Infeasible`] naming the constraint family the
/// certificate rests on, [`Error::Solver`] when no attempt reaches a valid (tight)
/// optimum.
pub fn solve(
    profile: &GridProfile,
    vehicle: &Vehicle,
    problem: Problem,
    opts: &SolveOptions,
) -> Result<Solution> {
    let n = profile.n();
    let eps = opts.waste_weight;
    if !(eps.is_finite() && eps >= 0.0) {
        return Err(Error::model(
            "waste weight",
            format!("must be finite and >= 0, got {eps}"),
        ));
    }
    let kappa: Vec<f64> = match &opts.kappa_profile {
        Some(p) => p.iter().map(|k| k * opts.kappa).collect(),
        None => vec![opts.kappa; n],
    };
    let t_build = Instant::now();
    let model = Model::new(profile, vehicle, &problem, &kappa)?;
    let built1 = model.build(Objective::LapTime { waste_weight: eps });
    let build1 = t_build.elapsed().as_secs_f64();
    let s1 = solve::run(
        &built1.prog,
        run_options(opts),
        solve::LADDER_LEN,
        stage1_check(&model),
    )?;
    complete(profile, vehicle, problem, opts, &model, &built1, s1, build1)
}

/// The solver options of stage 1.
fn run_options(opts: &SolveOptions) -> RunOptions {
    RunOptions {
        max_iter: opts.max_iter,
        verbose: opts.verbose,
        tol_gap: 1e-8,
        refine_tol: (3e-9, 3e-10),
        fast_first: opts.fast_first,
    }
}

/// Stage 1's validity check: (5) and (13) tight, else rejected; a loss cone still
/// slack is valid for the stage, with the lexicographic fallback to follow.
fn stage1_check(model: &Model) -> impl Fn(&[f64]) -> Verdict + '_ {
    move |x: &[f64]| {
        let nv = result::evaluate(model, x);
        match (fault_5_13(&nv.gaps), result::loss_cone_fault(&nv)) {
            (Some(why), _) => Verdict::Reject(why),
            (None, Some(why)) => Verdict::Loose(why),
            (None, None) => Verdict::Accept,
        }
    }
}

/// The solution from stage 1's result `s1` on `built1` of `model`: its sensitivities,
/// and the lexicographic fallback stage when a loss cone is still slack (shared by
/// [`solve`] and the sweep's persistent solvers).
#[allow(clippy::too_many_arguments)]
fn complete(
    profile: &GridProfile,
    vehicle: &Vehicle,
    problem: Problem,
    opts: &SolveOptions,
    model: &Model,
    built1: &model::Built,
    s1: Solved,
    build1: f64,
) -> Result<Solution> {
    let n = profile.n();
    let eps = opts.waste_weight;
    let run_opts = run_options(opts);
    let nv1 = result::evaluate(model, &s1.x);
    let mut sens = sensitivity::from_duals(model, built1, &s1, &nv1, opts.kappa, eps);
    let mut extra_time = 0.0;
    let mut extra_iterations = 0;
    if opts.lap_time_alone_duals
        && eps > 0.0
        && built1.keys.batt_target.is_some()
        && !sensitivity::fuel_binds(model, &nv1)
    {
        // The waste term biases the battery (and κ) duals where fuel is in surplus
        // (`sensitivity.rs`): their values come from the lap time alone. (5) and (13)
        // must be tight there too; the loss cones may be slack (it is only for duals).
        let t = Instant::now();
        let built0 = model.build(Objective::LapTime { waste_weight: 0.0 });
        let check0 = |x: &[f64]| match fault_5_13(&result::evaluate(model, x).gaps) {
            Some(why) => Verdict::Reject(why),
            None => Verdict::Accept,
        };
        if let Ok(s0) = solve::run(&built0.prog, run_options(opts), solve::LADDER_LEN, check0) {
            let nv0 = result::evaluate(model, &s0.x);
            let alone = sensitivity::from_duals(model, &built0, &s0, &nv0, opts.kappa, 0.0);
            sens.battery_target_s_per_mj = alone.battery_target_s_per_mj;
            sens.kappa_s = alone.kappa_s;
            sens.lap_time_alone = true;
            extra_iterations = s0.iterations;
        }
        extra_time = t.elapsed().as_secs_f64();
    }
    let lap_time = lap_time_of(model, &nv1);
    let objective1 = if eps > 0.0 {
        format!("lap time + {eps:.0e} x wasted energy [MJ]")
    } else {
        "lap time".to_string()
    };
    let mut stages = vec![stage_report(
        1,
        &objective1,
        eps,
        &s1,
        build1,
        lap_time,
        &nv1,
    )];
    let mut iterations = s1.iterations + extra_iterations;
    let mut solve_time = s1.total_time_s + extra_time;
    let mut build_time = build1;
    let mut triggers = Vec::new();
    let mut path = PATH_ONE_SOLVE;
    let mut reported: (NodeValues, String) = (nv1, format!("{:?}", s1.status));
    if let Some(why) = result::loss_cone_fault(&reported.0) {
        if !opts.lexicographic {
            return Err(Error::Solver(format!(
                "{why} after the one solve, and the lexicographic fallback is off"
            )));
        }
        triggers.push(why);
        path = PATH_FALLBACK;
        // The waste objective sums fuel (tens of MJ) with per-node losses of a few
        // joules: Clarabel's default gap tolerance (1e-8) would leave loss cones slack
        // by ~1e-5 of their rating, so the fallback asks for 1e-9. (5) and (13) must
        // hold as in stage 1.
        let strict = RunOptions {
            tol_gap: 1e-9,
            fast_first: false,
            ..run_opts
        };
        let check2 = |x: &[f64]| {
            let nv = result::evaluate(model, x);
            match (fault_5_13(&nv.gaps), result::loss_cone_fault(&nv)) {
                (Some(why), _) => Verdict::Reject(why),
                (None, Some(why)) => Verdict::Soft(why, nv.slack_j),
                (None, None) => Verdict::Accept,
            }
        };
        let lap_obj = model.lap_objective(&s1.x);
        let mut failures = Vec::new();
        let mut tight = false;
        // The fallback may spend the lap-time slack on λ > 1/v where that lowers
        // losses; if that opens (5) beyond the tolerance, the slack is cut tenfold.
        for slack in [LAP_TIME_SLACK, LAP_TIME_SLACK / 10.0] {
            let t = Instant::now();
            let built2 = model.build(Objective::Waste {
                lap_objective_max: lap_obj * (1.0 + slack),
            });
            let build2 = t.elapsed().as_secs_f64();
            build_time += build2;
            match solve::run(&built2.prog, strict, solve::LADDER_LEN, check2) {
                Ok(s2) => {
                    let nv2 = result::evaluate(model, &s2.x);
                    let lt2 = lap_time_of(model, &nv2);
                    let label = format!("wasted energy, lap time <= T_1*(1 + {slack:.0e})");
                    let mut rep = stage_report(2, &label, 0.0, &s2, build2, lt2, &nv2);
                    rep.attempts.splice(0..0, failures.drain(..));
                    stages.push(rep);
                    iterations += s2.iterations;
                    solve_time += s2.total_time_s;
                    match result::loss_cone_fault(&nv2) {
                        None => {
                            reported = (nv2, format!("{:?}", s2.status));
                            tight = true;
                            break;
                        }
                        Some(why) => failures.push(format!("lap-time slack {slack:.0e}: {why}")),
                    }
                }
                Err(e) => failures.push(format!("lap-time slack {slack:.0e}: {e}")),
            }
        }
        if !tight {
            return Err(Error::Solver(format!(
                "relaxations not tight after the lexicographic fallback ({}); first stage: {}",
                failures.join("; "),
                triggers.join("; ")
            )));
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
    let envelope = match problem {
        Problem::P1(env) => Some(env),
        Problem::P3 => None,
    };
    Ok(Solution {
        problem: problem.kind(),
        vehicle: vehicle.name.clone(),
        powertrain: vehicle.powertrain.kind(),
        lap_time_s: lap_time,
        envelope,
        kappa: opts.kappa,
        solver: SolverSummary {
            status,
            iterations,
            solve_time_s: solve_time,
            build_time_s: build_time,
            max_relaxation_gap: gaps.max(),
            relaxation_slack_j: nv.slack_j,
            path: path.to_string(),
        },
        stages,
        second_stage_trigger: triggers,
        gaps,
        sensitivity: sens,
        n_nodes: n,
        ds_m: profile.ds,
        lap_length_m: profile.lap_length(),
        n_variables: built1.prog.q.len(),
        n_constraints: built1.prog.b.len(),
        grip_limited_count: gl_count,
        ap_product_max_mps4: ap_max,
        warnings: Vec::new(),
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
    waste_weight: f64,
    s: &Solved,
    build: f64,
    lap_time: f64,
    nv: &NodeValues,
) -> StageReport {
    StageReport {
        stage,
        objective: objective.into(),
        waste_weight,
        status: format!("{:?}", s.status),
        iterations: s.iterations,
        build_time_s: build,
        solve_time_s: s.solve_time_s,
        lap_time_s: lap_time,
        wasted_energy_j: nv.wasted_j,
        relaxation_slack_j: nv.slack_j,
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

    #[test]
    fn kinds_serialise_to_the_contract_strings() {
        assert_eq!(serde_json::to_string(&ProblemKind::P1).unwrap(), "\"p1\"");
        assert_eq!(
            serde_json::to_string(&Problem::P3.kind()).unwrap(),
            "\"p3\""
        );
        assert_eq!("p3".parse::<ProblemKind>().unwrap(), ProblemKind::P3);
        assert_eq!(ProblemKind::P1.to_string(), "p1");
        assert!("p2".parse::<ProblemKind>().is_err());
        let f1 = Vehicle::f1_hybrid().powertrain.kind();
        assert_eq!(serde_json::to_string(&f1).unwrap(), "\"f1-hybrid\"");
        let gt = Vehicle::simple_gt().powertrain.kind();
        assert_eq!(serde_json::to_string(&gt).unwrap(), "\"simple\"");
        assert_eq!(gt.to_string(), "simple");
    }
}
