//! Running Clarabel on an assembled program: a ladder of solver settings tried in turn
//! until the result passes the caller's validity check (the tightness of relaxations,
//! DESIGN.md), first a fast rung with iterative refinement off when asked, one
//! persistent solver per equilibration setting, and the reading of an infeasibility
//! certificate into the constraint family it rests on.

use std::collections::BTreeMap;
use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolution, DefaultSolver, IPSolver, SolverStatus};

use super::assembly::Program;
use super::model::Family;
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
    /// Dimension of the KKT system, its nonzeros and those of its LDLᵀ factor.
    pub kkt: [usize; 3],
    /// One line per attempt: settings and outcome.
    pub attempts: Vec<String>,
}

impl Solved {
    /// The solver's current solution, with the KKT system's dimension `kkt_dim`, the
    /// attempt's time and the time since `t_all`.
    fn of(
        solver: &DefaultSolver<f64>,
        kkt_dim: usize,
        solve_time_s: f64,
        t_all: Instant,
        attempts: Vec<String>,
    ) -> Solved {
        let sol = &solver.solution;
        Solved {
            x: sol.x.clone(),
            z: sol.z.clone(),
            s: sol.s.clone(),
            status: sol.status,
            iterations: sol.iterations,
            solve_time_s,
            total_time_s: t_all.elapsed().as_secs_f64(),
            kkt: [
                kkt_dim,
                solver.info.linsolver.nnzA,
                solver.info.linsolver.nnzL,
            ],
            attempts,
        }
    }
}

/// One rung of the settings ladder.
struct Rung {
    label: &'static str,
    /// Clarabel's Ruiz equilibration: off first, since the model is already posed in
    /// O(1) units (DESIGN.md, "Scaling") and equilibrating on top costs iterations.
    /// Rungs with the same equilibration share one solver (its ordering and symbolic
    /// factorisation), their settings changed with `update_settings`.
    equilibrate: bool,
    max_step_fraction: f64,
    static_reg: f64,
    /// None: iterative refinement off (the fast rung).
    refine_iter: Option<u32>,
}

/// Number of rungs of the settings ladder after the optional fast rung.
pub(crate) const LADDER_LEN: usize = 4;

/// The fast first rung: iterative refinement off. Its result is accepted only when its
/// primal and dual residuals are below [`FAST_RES_TOL`], its primal and dual
/// objectives agree within [`ALMOST_OBJ_TOL`] like any rung's (whether Clarabel says
/// Solved or AlmostSolved: at 1 m and 2 m the refined rung ends AlmostSolved with the
/// same objective gap, 4e-8 and 1.1e-7 on Silverstone) and the caller's check holds
/// with every relaxation tight (a loss cone still slack is a rejection here, not a
/// reason for the fallback stage).
static FAST: Rung = Rung {
    label: "no equilibration, refinement off",
    equilibrate: false,
    max_step_fraction: 0.99,
    static_reg: 1e-8,
    refine_iter: None,
};

/// Primal and dual residuals the fast rung must reach (a rejected fast rung costs a
/// whole refined solve: the refined rung reached no better on Silverstone at 5 m, whose
/// fast rung ended with a dual residual of 1.5e-7).
const FAST_RES_TOL: f64 = 1e-6;

/// Relative primal–dual objective gap above which an AlmostSolved result is kept only
/// as a fallback while the next rungs are tried (the lap times must agree with the
/// reference to 1e-6; an objective gap of 2.9e-7 moved the lap time by 4e-7 on
/// Silverstone, 5 m, f1-hybrid, ε = 1e-5).
const ALMOST_OBJ_TOL: f64 = 1e-6;

static LADDER: [Rung; LADDER_LEN] = [
    Rung {
        label: "scaled model, no equilibration",
        equilibrate: false,
        max_step_fraction: 0.99,
        static_reg: 1e-8,
        refine_iter: Some(10),
    },
    Rung {
        label: "no equilibration, max_step_fraction=0.95",
        equilibrate: false,
        max_step_fraction: 0.95,
        static_reg: 1e-8,
        refine_iter: Some(10),
    },
    Rung {
        label: "equilibration, max_step_fraction=0.95",
        equilibrate: true,
        max_step_fraction: 0.95,
        static_reg: 1e-8,
        refine_iter: Some(10),
    },
    Rung {
        label: "equilibration, max_step_fraction=0.85, static_reg=1e-9, refine=30",
        equilibrate: true,
        max_step_fraction: 0.85,
        static_reg: 1e-9,
        refine_iter: Some(30),
    },
];

/// Solver options of one run.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RunOptions {
    pub max_iter: u32,
    pub verbose: bool,
    /// Clarabel's duality-gap tolerances (absolute and relative).
    pub tol_gap: f64,
    /// Iterative refinement tolerances (relative, absolute) of every rung but the last
    /// (which keeps Clarabel's defaults, 1e-13 and 1e-12). Stage 1 uses 3e-9 and 3e-10:
    /// about −25 % solve time at Δs = 5 and 2 m, same iterations, lap time within
    /// 5e-8 relative.
    pub refine_tol: (f64, f64),
    /// Try the fast rung (refinement off) first.
    pub fast_first: bool,
}

/// Clarabel's default iterative refinement tolerances (relative, absolute).
pub(crate) const REFINE_TOL_DEFAULT: (f64, f64) = (1e-13, 1e-12);

/// The caller's judgement of a solver result.
pub(crate) enum Verdict {
    /// Valid.
    Accept,
    /// Invalid (e.g. relaxation (5) or (13) not tight): never returned.
    Reject(String),
    /// Usable but not as tight as wished; the attempt with the lowest score is returned
    /// if no attempt is accepted (on the fast rung: a rejection).
    Soft(String, f64),
    /// Valid for this run, though the caller will act on what it says (a loss cone
    /// still slack: the lexicographic fallback follows); on the fast rung a rejection,
    /// since refinement may tighten it.
    Loose(String),
}

fn settings(rung: &Rung, opts: &RunOptions, last: bool) -> DefaultSettings<f64> {
    let (reltol, abstol) = if last {
        REFINE_TOL_DEFAULT
    } else {
        opts.refine_tol
    };
    DefaultSettings::<f64> {
        max_iter: opts.max_iter,
        verbose: opts.verbose,
        max_step_fraction: rung.max_step_fraction,
        static_regularization_constant: rung.static_reg,
        iterative_refinement_enable: rung.refine_iter.is_some(),
        iterative_refinement_max_iter: rung.refine_iter.unwrap_or(10),
        iterative_refinement_reltol: reltol,
        iterative_refinement_abstol: abstol,
        equilibrate_enable: rung.equilibrate,
        tol_gap_abs: opts.tol_gap,
        tol_gap_rel: opts.tol_gap,
        ..DefaultSettings::default()
    }
}

/// Relative primal–dual objective gap of a result.
fn objective_gap(sol: &DefaultSolution<f64>) -> f64 {
    (sol.obj_val - sol.obj_val_dual).abs() / sol.obj_val.abs().max(1.0)
}

/// The verdict on a Solved or AlmostSolved result: the caller's `check`, then an
/// AlmostSolved objective gap above [`ALMOST_OBJ_TOL`] (kept only as a fallback), and on
/// the fast rung the residuals and objective gap it must reach (anything short of
/// acceptance there is a rejection).
fn assess(
    status: SolverStatus,
    sol: &DefaultSolution<f64>,
    fast: bool,
    check: &impl Fn(&[f64]) -> Verdict,
) -> Verdict {
    let obj_gap = objective_gap(sol);
    let mut verdict = check(&sol.x);
    if status == SolverStatus::AlmostSolved && obj_gap > ALMOST_OBJ_TOL {
        verdict = match verdict {
            Verdict::Accept | Verdict::Loose(_) => Verdict::Soft(
                format!("AlmostSolved with objective gap {obj_gap:.1e} > {ALMOST_OBJ_TOL:.0e}"),
                obj_gap,
            ),
            v => v,
        };
    }
    if fast {
        let res = sol.r_prim.max(sol.r_dual);
        verdict = match verdict {
            _ if res.is_nan() || res > FAST_RES_TOL => {
                Verdict::Reject(format!("fast rung residual {res:.1e} > {FAST_RES_TOL:.0e}"))
            }
            _ if obj_gap.is_nan() || obj_gap > ALMOST_OBJ_TOL => Verdict::Reject(format!(
                "fast rung objective gap {obj_gap:.1e} > {ALMOST_OBJ_TOL:.0e}"
            )),
            Verdict::Soft(why, _) | Verdict::Loose(why) => Verdict::Reject(why),
            v => v,
        };
    }
    verdict
}

/// Solves `prog`, trying the fast rung (if asked) and then the first `rungs` settings
/// of the ladder until `check(x)` passes. A certificate of primal infeasibility ends
/// the ladder with [`Error::Infeasible`].
pub(crate) fn run(
    prog: &Program<Family>,
    opts: RunOptions,
    rungs: usize,
    check: impl Fn(&[f64]) -> Verdict,
) -> Result<Solved> {
    let n = prog.q.len();
    let p = CscMatrix::new(n, n, vec![0; n + 1], vec![], vec![]);
    let mut attempts = Vec::new();
    let mut infeasible: Option<Error> = None;
    let mut best_soft: Option<(f64, Solved)> = None;
    let t_all = Instant::now();
    // (rung, is the fast rung, is the ladder's last rung).
    let ladder: Vec<(&Rung, bool, bool)> = opts
        .fast_first
        .then_some((&FAST, true, false))
        .into_iter()
        .chain(
            LADDER
                .iter()
                .enumerate()
                .take(rungs.max(1))
                .map(|(i, r)| (r, false, i + 1 == LADDER_LEN)),
        )
        .collect();
    // The solver of the current equilibration setting, reused across its rungs.
    let mut slot: Option<(bool, DefaultSolver<f64>)> = None;
    for &(rung, fast, last) in &ladder {
        let set = settings(rung, &opts, last);
        let t = Instant::now();
        let reuse = match &mut slot {
            Some((eq, s)) if *eq == rung.equilibrate => s.update_settings(set.clone()).is_ok(),
            _ => false,
        };
        if !reuse {
            let s = DefaultSolver::new(&p, &prog.q, &prog.a, &prog.b, &prog.cones, set)
                .map_err(|e| Error::Solver(format!("Clarabel rejected the problem: {e}")))?;
            slot = Some((rung.equilibrate, s));
        }
        // Setup (ordering, symbolic factorisation) that a reused solver does not repeat.
        let setup = t.elapsed().as_secs_f64();
        let Some((_, solver)) = slot.as_mut() else {
            continue;
        };
        solver.solve();
        let elapsed = t.elapsed().as_secs_f64();
        let sol = &solver.solution;
        let status = sol.status;
        let obj_gap = objective_gap(sol);
        let mut line = format!(
            "{}{}: {:?} after {} iterations in {:.3} s (objective gap {:.1e}, residuals {:.1e}/{:.1e})",
            rung.label,
            if reuse {
                " (same solver)".to_string()
            } else {
                format!(" (setup {setup:.3} s)")
            },
            status,
            sol.iterations,
            elapsed,
            obj_gap,
            sol.r_prim,
            sol.r_dual
        );
        match status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                let verdict = assess(status, sol, fast, &check);
                let solved = |attempts: Vec<String>| {
                    Solved::of(solver, n + prog.b.len(), elapsed, t_all, attempts)
                };
                match verdict {
                    Verdict::Accept => {
                        attempts.push(line);
                        return Ok(solved(attempts));
                    }
                    Verdict::Loose(why) => {
                        line.push_str(&format!(", accepted: {why}"));
                        attempts.push(line);
                        return Ok(solved(attempts));
                    }
                    Verdict::Reject(why) => {
                        line.push_str(&format!(", rejected: {why}"));
                        attempts.push(line);
                    }
                    Verdict::Soft(why, score) => {
                        line.push_str(&format!(", kept as fallback: {why}"));
                        attempts.push(line);
                        if best_soft.as_ref().is_none_or(|(s, _)| score < *s) {
                            best_soft = Some((score, solved(Vec::new())));
                        }
                    }
                }
            }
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
    if let Some((_, mut s)) = best_soft {
        s.attempts = attempts;
        s.total_time_s = t_all.elapsed().as_secs_f64();
        return Ok(s);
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

/// One Clarabel solver kept across many programs of the same sparsity (a sweep of
/// targets, grip or mass): built once, its data then overwritten in place with
/// `update_b` (and `update_q`/`update_A` when values but not the pattern change), so its
/// ordering and symbolic factorisation are reused. It runs the ladder's rungs without
/// equilibration only (the fast rung, then the first refined rung: both share one
/// solver through `update_settings`); a result they do not accept is left to the caller,
/// who falls back to the full path ([`run`] with a fresh solver per equilibration).
pub(crate) struct Persistent {
    solver: DefaultSolver<f64>,
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    n_b: usize,
}

/// What the data of a program loaded into a [`Persistent`] solver changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Change {
    /// Only right-hand sides b (targets).
    B,
    /// A, q and b (grip, mass), same sparsity.
    All,
}

impl Persistent {
    /// A solver set up for `prog` with the fast rung's settings.
    pub fn new(prog: &Program<Family>, opts: &RunOptions) -> Result<Persistent> {
        let n = prog.q.len();
        let p = CscMatrix::new(n, n, vec![0; n + 1], vec![], vec![]);
        let set = settings(&FAST, opts, false);
        let solver = DefaultSolver::new(&p, &prog.q, &prog.a, &prog.b, &prog.cones, set)
            .map_err(|e| Error::Solver(format!("Clarabel rejected the problem: {e}")))?;
        Ok(Persistent {
            solver,
            colptr: prog.a.colptr.clone(),
            rowval: prog.a.rowval.clone(),
            n_b: prog.b.len(),
        })
    }

    /// Loads `prog`'s data into the solver. False when that is not possible: Clarabel
    /// does not allow data updates (`is_data_update_allowed`: presolve or dropped zeros
    /// changed the structure) or the sparsity pattern differs; the caller then builds a
    /// fresh solver.
    pub fn load(&mut self, prog: &Program<Family>, change: Change) -> bool {
        if !self.solver.is_data_update_allowed()
            || prog.b.len() != self.n_b
            || prog.a.colptr != self.colptr
            || prog.a.rowval != self.rowval
        {
            return false;
        }
        match change {
            Change::B => self.solver.update_b(&prog.b).is_ok(),
            Change::All => {
                self.solver.update_A(&prog.a.nzval).is_ok()
                    && self.solver.update_q(&prog.q).is_ok()
                    && self.solver.update_b(&prog.b).is_ok()
            }
        }
    }

    /// Solves the loaded program: the fast rung (if `opts.fast_first`), then the first
    /// refined rung, on this solver; the first result `check` accepts outright is
    /// returned, or one valid for stage 1 with a loss cone still slack (the refined
    /// rung only, as in [`run`]: the caller's fallback stage follows). `Err` holds one
    /// line per attempt when neither is accepted (a soft result or an infeasibility
    /// certificate included: the full path decides those).
    pub fn solve(
        &mut self,
        prog: &Program<Family>,
        opts: RunOptions,
        check: impl Fn(&[f64]) -> Verdict,
    ) -> std::result::Result<Solved, Vec<String>> {
        let n = prog.q.len();
        let t_all = Instant::now();
        let mut attempts = Vec::new();
        let rungs = opts
            .fast_first
            .then_some((&FAST, true))
            .into_iter()
            .chain(std::iter::once((&LADDER[0], false)));
        for (rung, fast) in rungs {
            let t = Instant::now();
            if self
                .solver
                .update_settings(settings(rung, &opts, false))
                .is_err()
            {
                attempts.push(format!("{}: settings not updatable", rung.label));
                continue;
            }
            self.solver.solve();
            let elapsed = t.elapsed().as_secs_f64();
            let sol = &self.solver.solution;
            let status = sol.status;
            let line = format!(
                "{} (persistent solver): {:?} after {} iterations in {:.3} s",
                rung.label, status, sol.iterations, elapsed
            );
            let verdict = match status {
                SolverStatus::Solved | SolverStatus::AlmostSolved => {
                    assess(status, sol, fast, &check)
                }
                _ => Verdict::Reject(format!("{status:?}")),
            };
            let accepted = match verdict {
                Verdict::Accept => Some(line),
                // Valid for stage 1, the caller's fallback stage follows (as in `run`).
                Verdict::Loose(why) => Some(format!("{line}, accepted: {why}")),
                Verdict::Reject(why) | Verdict::Soft(why, _) => {
                    attempts.push(format!("{line}, not accepted: {why}"));
                    None
                }
            };
            if let Some(line) = accepted {
                attempts.push(line);
                return Ok(Solved::of(
                    &self.solver,
                    n + prog.b.len(),
                    elapsed,
                    t_all,
                    attempts,
                ));
            }
        }
        Err(attempts)
    }
}

/// Turns a certificate of primal infeasibility z (Aᵀz = 0, bᵀz < 0, z ∈ K*) into an
/// [`Error::Infeasible`] that names first the limit whose relaxation alone restores
/// feasibility at the least cost. The certificate picks the candidates: every row adds
/// z_i·b_i to bᵀz (budgets add, demands subtract, the sum is negative), and each limit or
/// target family is scored by Σ |z_i·b_i| / |bᵀz| over its rows; the families within 1 %
/// of the top score are candidates. Each candidate's least relative relaxation σ* is then
/// solved for ([`super::relax`]): the smallest σ* is named; families that cannot restore
/// feasibility alone follow, by their certificate share.
fn diagnose(prog: &Program<Family>, z: &[f64]) -> Error {
    let bz: f64 = z.iter().zip(&prog.b).map(|(zi, bi)| zi * bi).sum();
    let mut score: BTreeMap<Family, f64> = BTreeMap::new();
    for (i, zi) in z.iter().enumerate() {
        let f = prog.tags[i];
        if f.is_limit() {
            *score.entry(f).or_insert(0.0) += (zi * prog.b[i]).abs() / bz.abs().max(1e-300);
        }
    }
    let mut ranked: Vec<(Family, f64)> = score
        .into_iter()
        .filter(|(_, s)| s.is_finite() && *s > 0.0)
        .collect();
    ranked.sort_by(|a, b| b.1.total_cmp(&a.1));
    let Some(&(_, top_score)) = ranked.first() else {
        return Error::Infeasible {
            family: "vehicle dynamics".to_string(),
            msg: "the certificate of infeasibility involves no limit or target".to_string(),
        };
    };
    let candidates: Vec<Family> = ranked
        .iter()
        .filter(|(_, s)| *s >= 0.01 * top_score)
        .map(|(f, _)| *f)
        .collect();
    let mut relax = super::relax::least_relaxations(prog, &candidates);
    // Restoring ones first, least σ* first; then the others in certificate order.
    relax.sort_by(|a, b| match (a.1, b.1) {
        (Some(x), Some(y)) => x.total_cmp(&y),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => std::cmp::Ordering::Equal,
    });
    let share = |f: Family| ranked.iter().find(|r| r.0 == f).map_or(0.0, |r| r.1);
    let list = relax
        .iter()
        .map(|(f, s)| match s {
            Some(s) => format!("{} +{:.0} %", f.name(), 100.0 * s),
            None => format!("{} (not alone; share {:.3})", f.name(), share(*f)),
        })
        .collect::<Vec<_>>()
        .join(", ");
    let top = relax[0].0;
    let msg = match relax[0].1 {
        Some(s) => format!(
            "relaxed alone, the {} restores feasibility at the least cost (its budget \
             {:.0} % larger); each limit's least relaxation: {list}",
            top.name(),
            100.0 * s
        ),
        None => format!(
            "no single limit restores feasibility alone; Clarabel's certificate of \
             infeasibility rests on {list}"
        ),
    };
    Error::Infeasible {
        family: top.name().to_string(),
        msg,
    }
}
