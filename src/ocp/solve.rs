//! Running Clarabel on an assembled program: a ladder of solver settings tried in turn
//! until the result passes the caller's validity check (the tightness of relaxations
//! (5) and (13), DESIGN.md), and the reading of an infeasibility certificate into the
//! constraint family it rests on.

use std::collections::BTreeMap;
use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus};

use super::build::{Family, Program};
use crate::error::{Error, Result};

/// A solver run that reached a valid optimum.
#[derive(Debug, Clone)]
pub(crate) struct Solved {
    pub x: Vec<f64>,
    pub z: Vec<f64>,
    pub s: Vec<f64>,
    pub status: SolverStatus,
    pub iterations: u32,
    /// Wall-clock time of the successful attempt (setup + iterations) [s].
    pub solve_time_s: f64,
    /// Wall-clock time of all attempts [s].
    pub total_time_s: f64,
    pub objective: f64,
    /// Dimension of the KKT system, its nonzeros and those of its LDLᵀ factor.
    pub kkt: [usize; 3],
    /// One line per attempt: settings and outcome.
    pub attempts: Vec<String>,
}

/// One rung of the settings ladder.
struct Rung {
    label: &'static str,
    /// Clarabel's Ruiz equilibration: off first, since the model is already posed in
    /// O(1) units (DESIGN.md, "Scaling") and equilibrating on top costs iterations.
    equilibrate: bool,
    max_step_fraction: f64,
    static_reg: f64,
    refine_iter: u32,
}

const LADDER: [Rung; 4] = [
    Rung {
        label: "scaled model, no equilibration",
        equilibrate: false,
        max_step_fraction: 0.99,
        static_reg: 1e-8,
        refine_iter: 10,
    },
    Rung {
        label: "no equilibration, max_step_fraction=0.95",
        equilibrate: false,
        max_step_fraction: 0.95,
        static_reg: 1e-8,
        refine_iter: 10,
    },
    Rung {
        label: "equilibration, max_step_fraction=0.95",
        equilibrate: true,
        max_step_fraction: 0.95,
        static_reg: 1e-8,
        refine_iter: 10,
    },
    Rung {
        label: "equilibration, max_step_fraction=0.85, static_reg=1e-9, refine=30",
        equilibrate: true,
        max_step_fraction: 0.85,
        static_reg: 1e-9,
        refine_iter: 30,
    },
];

/// Solver options of one run.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RunOptions {
    pub max_iter: u32,
    pub verbose: bool,
}

/// Solves `prog`, trying the settings ladder until `check(x)` (None = valid) passes.
/// A certificate of primal infeasibility ends the ladder with [`Error::Infeasible`].
pub(crate) fn run(
    prog: &Program,
    opts: RunOptions,
    check: impl Fn(&[f64]) -> Option<String>,
) -> Result<Solved> {
    let n = prog.q.len();
    let p = CscMatrix::new(n, n, vec![0; n + 1], vec![], vec![]);
    let mut attempts = Vec::new();
    let mut infeasible: Option<Error> = None;
    let t_all = Instant::now();
    for rung in LADDER.iter() {
        let settings = DefaultSettings::<f64> {
            max_iter: opts.max_iter,
            verbose: opts.verbose,
            max_step_fraction: rung.max_step_fraction,
            static_regularization_constant: rung.static_reg,
            iterative_refinement_max_iter: rung.refine_iter,
            equilibrate_enable: rung.equilibrate,
            ..DefaultSettings::default()
        };
        let t = Instant::now();
        let mut solver =
            DefaultSolver::new(&p, &prog.q, &prog.a, &prog.b, &prog.cones, settings)
                .map_err(|e| Error::Solver(format!("Clarabel rejected the problem: {e}")))?;
        solver.solve();
        let elapsed = t.elapsed().as_secs_f64();
        let sol = &solver.solution;
        let status = sol.status;
        let mut line = format!(
            "{}: {:?} after {} iterations in {:.3} s",
            rung.label, status, sol.iterations, elapsed
        );
        match status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => match check(&sol.x) {
                None => {
                    attempts.push(line);
                    return Ok(Solved {
                        x: sol.x.clone(),
                        z: sol.z.clone(),
                        s: sol.s.clone(),
                        status,
                        iterations: sol.iterations,
                        solve_time_s: elapsed,
                        total_time_s: t_all.elapsed().as_secs_f64(),
                        objective: sol.obj_val,
                        kkt: [
                            n + prog.b.len(),
                            solver.info.linsolver.nnzA,
                            solver.info.linsolver.nnzL,
                        ],
                        attempts,
                    });
                }
                Some(why) => {
                    line.push_str(&format!(", rejected: {why}"));
                    attempts.push(line);
                }
            },
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                let e = diagnose(prog, &sol.z);
                attempts.push(line);
                if status == SolverStatus::PrimalInfeasible {
                    return Err(e);
                }
                infeasible = Some(e);
            }
            SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
                return Err(Error::Solver(format!(
                    "Clarabel reports the lap time unbounded below ({status:?}); the model data are inconsistent"
                )));
            }
            _ => attempts.push(line),
        }
    }
    if let Some(e) = infeasible {
        return Err(e);
    }
    Err(Error::Solver(format!(
        "no valid optimum after {} attempts: {}",
        attempts.len(),
        attempts.join("; ")
    )))
}

/// Weight of every constraint family in a certificate of infeasibility z (AᵀZ = 0,
/// bᵀz < 0): Σ |z_i|·max_j |A_ij| over the family's rows, normalised to sum 1.
pub(crate) fn certificate_weights(prog: &Program, z: &[f64]) -> BTreeMap<Family, f64> {
    let mut w: BTreeMap<Family, f64> = BTreeMap::new();
    for (i, zi) in z.iter().enumerate() {
        *w.entry(prog.family[i]).or_insert(0.0) += zi.abs() * prog.row_norm[i];
    }
    let total: f64 = w.values().sum();
    if total > 0.0 {
        for v in w.values_mut() {
            *v /= total;
        }
    }
    w
}

/// Turns a certificate into an [`Error::Infeasible`] naming the limit or target family
/// with the largest weight, and listing the other families the certificate combines.
fn diagnose(prog: &Program, z: &[f64]) -> Error {
    let w = certificate_weights(prog, z);
    let mut limits: Vec<(Family, f64)> = w
        .iter()
        .filter(|(f, v)| f.is_limit() && **v > 1e-6)
        .map(|(f, v)| (*f, *v))
        .collect();
    limits.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut others: Vec<(Family, f64)> = w
        .iter()
        .filter(|(f, v)| !f.is_limit() && **v > 1e-6)
        .map(|(f, v)| (*f, *v))
        .collect();
    others.sort_by(|a, b| b.1.total_cmp(&a.1));
    let list = |v: &[(Family, f64)]| {
        v.iter()
            .map(|(f, x)| format!("{} {:.0}%", f.name(), 100.0 * x))
            .collect::<Vec<_>>()
            .join(", ")
    };
    match limits.first() {
        Some((f, _)) => Error::Infeasible {
            family: f.name().to_string(),
            msg: format!(
                "the certificate of infeasibility combines limits [{}] with [{}]",
                list(&limits),
                list(&others)
            ),
        },
        None => Error::Infeasible {
            family: "vehicle dynamics".to_string(),
            msg: format!("the certificate combines only [{}]", list(&others)),
        },
    }
}
