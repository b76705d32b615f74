//! The Nelder–Mead search of Problem 2 (argmin): the cost over normalised coordinates
//! x = z / scale of the model's search coordinates z (so the simplex is O(1) in every
//! direction), with the combined radius ρ as one more coordinate when the shape's is
//! searched, the penalty that keeps trial points admissible, and one run from a given
//! start.

use std::cell::Cell;

use argmin::core::{CostFunction, Executor, State, TerminationReason};
use argmin::solver::neldermead::NelderMead;

use super::model::SpeedModel;
use super::{loss_sum, Loss};
use crate::envelope::GlPoint;
use crate::{Error, Result};

/// The Nelder–Mead objective: the mean loss over normalised coordinates x = z / scale of
/// the search coordinates z of θ ([`SpeedModel::search_of`]).
pub(super) struct Cost<'a> {
    pub points: &'a [GlPoint],
    pub model: &'a SpeedModel,
    /// The last coordinate is the combined radius's ([`super::split_rho`]).
    pub search_rho: bool,
    pub loss: Loss,
    pub scale: Vec<f64>,
    /// What an inadmissible point costs at least (more than any admissible one).
    pub penalty: f64,
    pub evals: Cell<u64>,
}

impl Cost<'_> {
    /// θ and ρ of normalised coordinates.
    pub fn theta(&self, x: &[f64]) -> (Vec<f64>, f64) {
        let z: Vec<f64> = x.iter().zip(&self.scale).map(|(a, b)| a * b).collect();
        let (th, rho) = super::split_rho(&z, self.search_rho);
        (self.model.theta_of_search(th), rho)
    }

    /// The mean loss; the bounds are the half-ellipses' (the combined floor is held on
    /// their radius, which is never below the combined shape's).
    fn eval(&self, x: &[f64]) -> f64 {
        self.evals.set(self.evals.get() + 1);
        let (th, rho) = self.theta(x);
        if !th.iter().all(|v| v.is_finite()) || !rho.is_finite() {
            return self.penalty * 1e6;
        }
        let viol = self.model.violation(&th);
        if viol > 0.0 {
            return self.penalty * (1.0 + viol);
        }
        let env = crate::envelope::Envelope {
            rho,
            ..self.model.envelope(&th)
        };
        loss_sum(&env, self.points, self.loss) / self.points.len() as f64
    }
}

impl CostFunction for &Cost<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, x: &Self::Param) -> std::result::Result<f64, argmin::core::Error> {
        Ok(self.eval(x))
    }
}

/// One Nelder–Mead run.
pub(super) struct Run {
    pub x: Vec<f64>,
    /// Mean loss at the best vertex.
    pub cost: f64,
    pub iterations: u64,
    /// argmin's termination reason.
    pub termination: String,
    /// The simplex's spread fell below the tolerance (not the iteration cap).
    pub converged: bool,
}

/// Runs Nelder–Mead from `x0` with a simplex of relative size `step`.
pub(super) fn nelder_mead(
    cost: &Cost,
    x0: &[f64],
    step: f64,
    max_iters: u64,
    sd_tol: f64,
) -> Result<Run> {
    let mut simplex = vec![x0.to_vec()];
    for j in 0..x0.len() {
        let mut v = x0.to_vec();
        v[j] += step * x0[j].abs().max(0.1);
        simplex.push(v);
    }
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(sd_tol)
        .map_err(|e| Error::Solver(format!("fit: Nelder–Mead setup: {e}")))?;
    let res = Executor::new(cost, solver)
        .configure(|s| s.max_iters(max_iters))
        .run()
        .map_err(|e| Error::Solver(format!("fit: Nelder–Mead: {e}")))?;
    let st = res.state();
    let reason = st.get_termination_reason();
    let x = st
        .get_best_param()
        .cloned()
        .ok_or_else(|| Error::Solver("fit: Nelder–Mead returned no parameters".into()))?;
    Ok(Run {
        x,
        cost: st.get_best_cost(),
        iterations: st.get_iter(),
        termination: reason
            .map(|r| r.text().to_string())
            .unwrap_or_else(|| "not terminated".into()),
        converged: matches!(reason, Some(TerminationReason::SolverConverged)),
    })
}
