//! κ identification (paper eq. 65, done by hand there: κ = 1.14): the grip scaling κ of
//! a base envelope (κ multiplies c1, c2, c3, leaves r±) that minimises Σ δ_i of the
//! scaled envelope on a measured grip-limited set. A coarse scan over the bracket finds
//! the basin, argmin's Brent minimiser refines it.

use std::cell::Cell;

use argmin::core::{CostFunction, Executor, State, TerminationReason};
use argmin::solver::brent::BrentOpt;
use serde::{Deserialize, Serialize};

use super::fit::objective;
use super::{Envelope, GlPoint};
use crate::{Error, Result};

/// Settings of the κ search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KappaOptions {
    /// Search bracket [κ_min, κ_max], 0 < κ_min < κ_max.
    pub kappa_min: f64,
    pub kappa_max: f64,
    /// Points of the coarse (geometric) scan that locates the basin.
    pub scan_points: usize,
    /// Absolute tolerance on κ of the Brent refinement.
    pub tolerance: f64,
    /// Iteration cap of the Brent refinement.
    pub max_iters: u64,
}

impl Default for KappaOptions {
    fn default() -> Self {
        KappaOptions {
            kappa_min: 0.3,
            kappa_max: 3.0,
            scan_points: 41,
            tolerance: 1e-9,
            max_iters: 200,
        }
    }
}

/// Result of [`fit_kappa`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KappaReport {
    /// The identified scaling.
    pub kappa: f64,
    /// Σ δ_i of the scaled envelope [m/s²].
    pub objective: f64,
    /// Σ δ_i of the base envelope (κ = 1) [m/s²].
    pub base_objective: f64,
    /// The scaled envelope.
    pub envelope: Envelope,
    /// Brent iterations and objective evaluations (scan included).
    pub iterations: u64,
    pub evaluations: u64,
    /// argmin's termination reason of the refinement.
    pub termination: String,
    /// The refinement converged, and κ is not at an end of the bracket.
    pub converged: bool,
}

/// Find κ minimising Σ δ_i of `base.scaled(κ)` on `points`.
pub fn fit_kappa(base: &Envelope, points: &[GlPoint], opts: &KappaOptions) -> Result<KappaReport> {
    if points.is_empty() {
        return Err(Error::model(
            "grip-limited points",
            "none to scale the envelope to (kappa)",
        ));
    }
    if points
        .iter()
        .any(|p| !(p.a_lat.is_finite() && p.a_p.is_finite() && p.v.is_finite()))
    {
        return Err(Error::model(
            "grip-limited points",
            "a point has a non-finite value (kappa)",
        ));
    }
    let ok = opts.kappa_min > 0.0
        && opts.kappa_max > opts.kappa_min
        && opts.kappa_max.is_finite()
        && opts.scan_points >= 3
        && opts.tolerance > 0.0;
    if !ok {
        return Err(Error::model("kappa options", format!("invalid: {opts:?}")));
    }
    let cost = KappaCost {
        base,
        points,
        evals: Cell::new(0),
    };
    // Geometric scan: κ_j = κ_min·(κ_max/κ_min)^(j/(n−1)).
    let n = opts.scan_points;
    let ratio = opts.kappa_max / opts.kappa_min;
    let grid: Vec<f64> = (0..n)
        .map(|j| opts.kappa_min * ratio.powf(j as f64 / (n - 1) as f64))
        .collect();
    let values: Vec<f64> = grid.iter().map(|&k| cost.eval(k)).collect();
    let best = values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map(|(j, _)| j)
        .unwrap_or(0);
    let lo = grid[best.saturating_sub(1)];
    let hi = grid[(best + 1).min(n - 1)];
    let solver = BrentOpt::new(lo, hi).set_tolerance(f64::EPSILON.sqrt(), opts.tolerance);
    let res = Executor::new(&cost, solver)
        .configure(|s| s.max_iters(opts.max_iters))
        .run()
        .map_err(|e| Error::Solver(format!("kappa: Brent: {e}")))?;
    let st = res.state();
    let reason = st.get_termination_reason();
    let (mut kappa, mut obj) = (
        st.get_best_param().copied().unwrap_or(grid[best]),
        st.get_best_cost(),
    );
    if obj.is_nan() || obj > values[best] {
        kappa = grid[best];
        obj = values[best];
    }
    let at_end = best == 0 || best == n - 1;
    Ok(KappaReport {
        kappa,
        objective: obj,
        base_objective: objective(base, points),
        envelope: base.scaled(kappa),
        iterations: st.get_iter(),
        evaluations: cost.evals.get(),
        termination: reason
            .map(|r| r.text().to_string())
            .unwrap_or_else(|| "not terminated".into()),
        converged: matches!(reason, Some(TerminationReason::SolverConverged)) && !at_end,
    })
}

struct KappaCost<'a> {
    base: &'a Envelope,
    points: &'a [GlPoint],
    evals: Cell<u64>,
}

impl KappaCost<'_> {
    fn eval(&self, k: f64) -> f64 {
        self.evals.set(self.evals.get() + 1);
        objective(&self.base.scaled(k), self.points)
    }
}

impl CostFunction for &KappaCost<'_> {
    type Param = f64;
    type Output = f64;

    fn cost(&self, k: &f64) -> std::result::Result<f64, argmin::core::Error> {
        Ok(self.eval(*k))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envelope::synth::REFERENCE_ENVELOPE;
    use crate::envelope::synth::{sample_points, SynthOptions};

    #[test]
    fn recovers_a_known_scaling() {
        let base = REFERENCE_ENVELOPE;
        let pts = sample_points(
            &base.scaled(0.8),
            &SynthOptions {
                n: 500,
                ..SynthOptions::default()
            },
        );
        let r = fit_kappa(&base, &pts, &KappaOptions::default()).unwrap();
        assert!((r.kappa - 0.8).abs() < 1e-6, "{r:?}");
        assert!(r.converged && r.objective < 1e-3 * r.base_objective);
    }

    #[test]
    fn rejects_bad_options() {
        let base = Envelope {
            c1: 0.0,
            c2: 0.0,
            c3: 10.0,
            r_pos: 0.5,
            r_neg: 1.0,
            rho: 1.0,
        };
        let pts = [GlPoint {
            a_lat: 1.0,
            a_p: 1.0,
            v: 10.0,
        }];
        let opts = KappaOptions {
            kappa_min: 2.0,
            kappa_max: 1.0,
            ..KappaOptions::default()
        };
        assert!(fit_kappa(&base, &pts, &opts).is_err());
        assert!(fit_kappa(&base, &[], &KappaOptions::default()).is_err());
    }
}
