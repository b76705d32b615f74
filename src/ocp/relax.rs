//! Which limit, relaxed on its own, makes an infeasible problem feasible at the least
//! cost: for each candidate family F, the elastic problem "minimise σ ≥ 0 such that every
//! constraint holds with F's budgets raised by σ·|b_i|" (every nonnegative row of F and
//! the head of each of F's second-order cones, where b_i ≠ 0) is solved with Clarabel.
//! σ* is the relative relaxation F needs (0.5 = its budgets 50 % larger); a family whose
//! elastic problem is still infeasible cannot restore feasibility alone. The cost is one
//! extra solve per candidate, paid only when a problem is infeasible.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

use super::assembly::Program;
use super::model::Family;

/// The relative relaxation σ* of each family in `candidates` (`None`: relaxing it alone
/// does not restore feasibility, or it has no budget to relax).
pub(crate) fn least_relaxations(
    prog: &Program<Family>,
    candidates: &[Family],
) -> Vec<(Family, Option<f64>)> {
    candidates
        .iter()
        .map(|&f| (f, relax_one(prog, f)))
        .collect()
}

/// Rows whose right-hand side bounds a slack from one side: every nonnegative row and
/// the first row (t) of each second-order cone.
fn relaxable_rows(prog: &Program<Family>) -> Vec<bool> {
    let m = prog.b.len();
    let mut out = vec![false; m];
    let mut row = 0;
    for c in &prog.cones {
        match c {
            SupportedConeT::NonnegativeConeT(k) => {
                for r in out.iter_mut().skip(row).take(*k) {
                    *r = true;
                }
                row += k;
            }
            SupportedConeT::SecondOrderConeT(k) => {
                if let Some(r) = out.get_mut(row) {
                    *r = true;
                }
                row += k;
            }
            // The assembly makes no other cones; past one the layout is unknown.
            _ => break,
        }
    }
    out
}

fn relax_one(prog: &Program<Family>, family: Family) -> Option<f64> {
    let relaxable = relaxable_rows(prog);
    let (m, n) = (prog.a.m, prog.a.n);
    let mut col: Vec<(usize, f64)> = (0..m)
        .filter(|&i| prog.tags[i] == family && relaxable[i] && prog.b[i] != 0.0)
        .map(|i| (i, -prog.b[i].abs()))
        .collect();
    if col.is_empty() {
        return None;
    }
    // σ ≥ 0 as one more nonnegative row (−σ + s = 0).
    col.push((m, -1.0));
    let mut colptr = prog.a.colptr.clone();
    let mut rowval = prog.a.rowval.clone();
    let mut nzval = prog.a.nzval.clone();
    for (i, v) in col {
        rowval.push(i);
        nzval.push(v);
    }
    colptr.push(rowval.len());
    let a = CscMatrix::new(m + 1, n + 1, colptr, rowval, nzval);
    let mut b = prog.b.clone();
    b.push(0.0);
    let mut cones = prog.cones.clone();
    cones.push(SupportedConeT::NonnegativeConeT(1));
    let mut q = vec![0.0; n + 1];
    q[n] = 1.0;
    let p = CscMatrix::new(n + 1, n + 1, vec![0; n + 2], vec![], vec![]);
    let settings = DefaultSettings {
        verbose: false,
        max_iter: 200,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).ok()?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            let s = solver.solution.x[n];
            s.is_finite().then_some(s.max(0.0))
        }
        _ => None,
    }
}
