//! Envelope identification, the paper's Problem 2: minimise Σ_i δ_i over
//! {c1, c2, c3, r⁺, r⁻} by Nelder–Mead (argmin), with δ_i the exact distance of
//! [`super::distance::gg_distance`].
//!
//! Parametrisation. Nelder–Mead does not search (c1, c2, c3) directly: those are strongly
//! correlated over a speed range far from v = 0. It searches a_lat,max at three speeds of
//! the data (its lowest, middle and highest), which determine the quadratic exactly and
//! are of one order of magnitude, plus r⁺ and r⁻; every coordinate is divided by its
//! initial value so the simplex is O(1) in all directions. A speed span under
//! [`MIN_SPEED_SPAN`] leaves the quadratic unidentifiable; a constant a_lat,max is fitted
//! then (c1 = c2 = 0), and the report says so.
//!
//! Constraints: r± > 0 and a_lat,max(v) > 0 over the data's speed range; a trial point
//! that violates them costs more than any admissible one (graded by the violation, so
//! the simplex is pushed back). The initial guess is data-driven (outer hull of |a_lat|
//! per speed bin, outer quantile of the a_p / a_lat,max ratios), the search restarts from
//! the best vertex with a fresh simplex until a restart stops improving. Everything is
//! deterministic for a given input.

use std::cell::Cell;

use argmin::core::{CostFunction, Executor, State, TerminationReason};
use argmin::solver::neldermead::NelderMead;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::distance::gg_distance;
use super::{Envelope, GlPoint};
use crate::{Error, Result};

/// Below this speed span [m/s] of the data a constant a_lat,max is fitted.
pub const MIN_SPEED_SPAN: f64 = 1.0;

/// Fewest points with a_p ≥ 0, and with a_p < 0, that identify r⁺ and r⁻.
pub const MIN_POINTS_PER_HALF: usize = 3;

/// Settings of the Problem 2 search. `Default` is what `lapmcap fit` uses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitOptions {
    /// Iteration cap of one Nelder–Mead run.
    pub max_iters: u64,
    /// Nelder–Mead runs at most (the first plus restarts).
    pub max_starts: usize,
    /// A run has converged when the standard deviation of the simplex's objective values
    /// falls below this fraction of the initial guess's mean distance.
    pub sd_tolerance: f64,
    /// Restarts stop when a run lowers Σδ by less than this fraction.
    pub restart_tolerance: f64,
    /// Size of the first simplex, relative to each (normalised) coordinate.
    pub initial_step: f64,
    /// Size of the fresh simplex of a restart, relative to each coordinate.
    pub restart_step: f64,
    /// Start from this envelope instead of the data-driven guess.
    pub initial: Option<Envelope>,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            max_iters: 5000,
            max_starts: 6,
            sd_tolerance: 1e-11,
            restart_tolerance: 1e-9,
            initial_step: 0.1,
            restart_step: 0.05,
            initial: None,
        }
    }
}

/// One Nelder–Mead run of the fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StartReport {
    /// Iterations of this run.
    pub iterations: u64,
    /// Objective evaluations of this run.
    pub evaluations: u64,
    /// Σ δ_i at the run's best vertex [m/s²].
    pub objective: f64,
    /// argmin's termination reason.
    pub termination: String,
}

/// Result of [`fit`]: the envelope plus the statistics of the fit and of the search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    /// The identified envelope.
    pub envelope: Envelope,
    /// Σ δ_i at the envelope (the Problem 2 objective) [m/s²].
    pub objective: f64,
    /// Mean δ [m/s²].
    pub mean_distance: f64,
    /// Root mean square δ [m/s²].
    pub rms_distance: f64,
    /// Largest δ [m/s²].
    pub max_distance: f64,
    /// Fraction of the points outside the envelope.
    pub fraction_outside: f64,
    /// Number of points fitted.
    pub n_points: usize,
    /// Speed range of the data [m/s]; a_lat,max > 0 is enforced over it.
    pub v_min: f64,
    pub v_max: f64,
    /// "quadratic", or "constant" when the speed span is below [`MIN_SPEED_SPAN`].
    pub speed_model: String,
    /// Where the search started.
    pub initial_guess: Envelope,
    /// Σ δ_i at the initial guess [m/s²].
    pub initial_objective: f64,
    /// The Nelder–Mead runs in order.
    pub starts: Vec<StartReport>,
    /// Total iterations over all runs.
    pub iterations: u64,
    /// Total objective evaluations over all runs.
    pub evaluations: u64,
    /// Termination reason of the last run.
    pub termination: String,
    /// The last run converged and a restart no longer improved the objective.
    pub converged: bool,
}

/// Points per partial sum of [`objective`].
const OBJECTIVE_CHUNK: usize = 1024;

/// Problem 2 objective Σ δ_i of an envelope on a point set [m/s²].
///
/// Summed in fixed chunks of [`OBJECTIVE_CHUNK`] points, the chunks side by side on
/// rayon's threads and their partial sums added in order: the value is the same
/// whatever the number of threads (so the fit stays deterministic), and a lap's
/// ~1000 evaluations of ~6000 distances use both cores.
pub fn objective(env: &Envelope, points: &[GlPoint]) -> f64 {
    let chunk_sum = |c: &[GlPoint]| -> f64 {
        c.iter()
            .map(|p| gg_distance(env, p.a_lat, p.a_p, p.v))
            .sum()
    };
    if points.len() <= OBJECTIVE_CHUNK {
        return chunk_sum(points);
    }
    let partial: Vec<f64> = points.par_chunks(OBJECTIVE_CHUNK).map(chunk_sum).collect();
    partial.iter().sum()
}

/// Identify the envelope of a grip-limited point set (Problem 2).
///
/// Errors (as [`Error::Model`]): non-finite values, negative speeds, fewer than
/// [`MIN_POINTS_PER_HALF`] points in either half (a_p ≥ 0, a_p < 0), no lateral
/// acceleration at all, or invalid options.
pub fn fit(points: &[GlPoint], opts: &FitOptions) -> Result<FitReport> {
    validate(points, opts)?;
    let model = SpeedModel::new(points);
    let guess = match &opts.initial {
        Some(env) => model.theta(env),
        None => initial_guess(points, &model),
    };
    if !model.admissible(&guess) {
        return Err(Error::model(
            "fit initial envelope",
            "violates r± > 0 or a_lat,max > 0 over the data's speed range",
        ));
    }
    let initial_guess = model.envelope(&guess);
    let n = points.len() as f64;
    let initial_mean = objective(&initial_guess, points) / n;
    let cost = Cost {
        points,
        model: &model,
        scale: guess.clone(),
        penalty: 1e3 * (1.0 + initial_mean),
        evals: Cell::new(0),
    };
    let sd_tol = opts.sd_tolerance * initial_mean.max(f64::MIN_POSITIVE);

    let mut x = vec![1.0; guess.len()];
    let mut f = initial_mean;
    let mut starts = Vec::new();
    let mut converged = false;
    for k in 0..opts.max_starts {
        let step = if k == 0 {
            opts.initial_step
        } else {
            opts.restart_step
        };
        let before = cost.evals.get();
        let run = nelder_mead(&cost, &x, step, opts.max_iters, sd_tol)?;
        starts.push(StartReport {
            iterations: run.iterations,
            evaluations: cost.evals.get() - before,
            objective: run.cost * n,
            termination: run.termination.clone(),
        });
        let improvement = f - run.cost;
        if run.cost < f {
            x = run.x;
            f = run.cost;
        }
        if k > 0
            && run.converged
            && improvement <= opts.restart_tolerance * f + 1e-12 * initial_mean
        {
            converged = true;
            break;
        }
    }

    let theta: Vec<f64> = x.iter().zip(&cost.scale).map(|(a, b)| a * b).collect();
    let envelope = model.envelope(&theta);
    let d: Vec<f64> = points
        .iter()
        .map(|p| gg_distance(&envelope, p.a_lat, p.a_p, p.v))
        .collect();
    let objective: f64 = d.iter().sum();
    let outside = points
        .iter()
        .filter(|p| normalised_radius(&envelope, p) > 1.0)
        .count();
    let termination = starts
        .last()
        .map(|s| s.termination.clone())
        .unwrap_or_default();
    Ok(FitReport {
        envelope,
        objective,
        mean_distance: objective / n,
        rms_distance: (d.iter().map(|x| x * x).sum::<f64>() / n).sqrt(),
        max_distance: d.iter().cloned().fold(0.0, f64::max),
        fraction_outside: outside as f64 / n,
        n_points: points.len(),
        v_min: model.v_min,
        v_max: model.v_max,
        speed_model: if model.constant {
            "constant"
        } else {
            "quadratic"
        }
        .into(),
        initial_guess,
        initial_objective: initial_mean * n,
        iterations: starts.iter().map(|s| s.iterations).sum(),
        evaluations: cost.evals.get(),
        starts,
        termination,
        converged,
    })
}

/// ρ = √((a_lat/A)² + (a_p/(r·A))²) of a point: < 1 inside its half-ellipse, > 1 outside.
pub fn normalised_radius(env: &Envelope, p: &GlPoint) -> f64 {
    let a = env.a_lat_max(p.v);
    let r = if p.a_p >= 0.0 { env.r_pos } else { env.r_neg };
    if a <= 0.0 {
        return f64::INFINITY;
    }
    (p.a_lat / a).hypot(p.a_p / (r * a))
}

fn validate(points: &[GlPoint], opts: &FitOptions) -> Result<()> {
    for (i, p) in points.iter().enumerate() {
        if !(p.a_lat.is_finite() && p.a_p.is_finite() && p.v.is_finite()) {
            return Err(Error::model(
                format!("grip-limited point {i}"),
                format!("has a non-finite value ({p:?})"),
            ));
        }
        if p.v < 0.0 {
            return Err(Error::model(
                format!("grip-limited point {i}"),
                format!("has a negative speed {}", p.v),
            ));
        }
    }
    let upper = points.iter().filter(|p| p.a_p >= 0.0).count();
    let lower = points.len() - upper;
    if upper < MIN_POINTS_PER_HALF || lower < MIN_POINTS_PER_HALF {
        return Err(Error::model(
            "grip-limited points",
            format!(
                "need at least {MIN_POINTS_PER_HALF} points with a_p >= 0 and with a_p < 0 \
                 to identify r_pos and r_neg, got {upper} and {lower}"
            ),
        ));
    }
    if points.iter().all(|p| p.a_lat == 0.0) {
        return Err(Error::model(
            "grip-limited points",
            "every point has a_lat = 0; a_lat,max cannot be identified",
        ));
    }
    let ok = opts.max_starts >= 1
        && opts.max_iters >= 1
        && opts.sd_tolerance >= 0.0
        && opts.restart_tolerance >= 0.0
        && opts.initial_step > 0.0
        && opts.restart_step > 0.0;
    if !ok {
        return Err(Error::model("fit options", format!("invalid: {opts:?}")));
    }
    Ok(())
}

/// a_lat,max as a quadratic through its values at the data's lowest, middle and highest
/// speed (θ = [A_lo, A_mid, A_hi, r⁺, r⁻]), or a constant (θ = [A, r⁺, r⁻]).
struct SpeedModel {
    v_min: f64,
    v_max: f64,
    mid: f64,
    half: f64,
    constant: bool,
}

impl SpeedModel {
    fn new(points: &[GlPoint]) -> Self {
        let v_min = points.iter().map(|p| p.v).fold(f64::INFINITY, f64::min);
        let v_max = points.iter().map(|p| p.v).fold(f64::NEG_INFINITY, f64::max);
        SpeedModel {
            v_min,
            v_max,
            mid: 0.5 * (v_min + v_max),
            half: 0.5 * (v_max - v_min),
            constant: v_max - v_min < MIN_SPEED_SPAN,
        }
    }

    /// Normalised speed u ∈ [−1, 1] over the data.
    fn u(&self, v: f64) -> f64 {
        (v - self.mid) / self.half
    }

    fn envelope(&self, th: &[f64]) -> Envelope {
        if self.constant {
            return Envelope {
                c1: 0.0,
                c2: 0.0,
                c3: th[0],
                r_pos: th[1],
                r_neg: th[2],
            };
        }
        // A(u) = α u² + β u + γ through (−1, A_lo), (0, A_mid), (1, A_hi), u = (v − m)/h.
        let (lo, mid, hi) = (th[0], th[1], th[2]);
        let alpha = 0.5 * (hi + lo) - mid;
        let beta = 0.5 * (hi - lo);
        let (m, h) = (self.mid, self.half);
        Envelope {
            c1: alpha / (h * h),
            c2: -2.0 * alpha * m / (h * h) + beta / h,
            c3: alpha * m * m / (h * h) - beta * m / h + mid,
            r_pos: th[3],
            r_neg: th[4],
        }
    }

    fn theta(&self, env: &Envelope) -> Vec<f64> {
        if self.constant {
            vec![env.a_lat_max(self.mid), env.r_pos, env.r_neg]
        } else {
            vec![
                env.a_lat_max(self.v_min),
                env.a_lat_max(self.mid),
                env.a_lat_max(self.v_max),
                env.r_pos,
                env.r_neg,
            ]
        }
    }

    /// Smallest a_lat,max over the data's speed range.
    fn min_a_lat(&self, th: &[f64]) -> f64 {
        if self.constant {
            return th[0];
        }
        let (lo, mid, hi) = (th[0], th[1], th[2]);
        let alpha = 0.5 * (hi + lo) - mid;
        let beta = 0.5 * (hi - lo);
        let mut m = lo.min(hi);
        if alpha > 0.0 {
            let u = -beta / (2.0 * alpha);
            if u.abs() < 1.0 {
                m = m.min(mid - beta * beta / (4.0 * alpha));
            }
        }
        m
    }

    /// How far θ is from admissible (0 when r± > 0 and a_lat,max > 0 over the range).
    fn violation(&self, th: &[f64]) -> f64 {
        let n = th.len();
        let (rp, rn) = (th[n - 2], th[n - 1]);
        let a = self.min_a_lat(th);
        let mut v = 0.0;
        if rp <= 0.0 {
            v += 1.0 - rp;
        }
        if rn <= 0.0 {
            v += 1.0 - rn;
        }
        if a <= 0.0 {
            v += 1.0 - a;
        }
        v
    }

    fn admissible(&self, th: &[f64]) -> bool {
        th.iter().all(|x| x.is_finite()) && self.violation(th) == 0.0
    }
}

/// Data-driven start: per speed bin the sample of largest |a_lat| (the outer hull),
/// a least-squares quadratic through those, and r± as an outer quantile of
/// a_p / a_lat,max(v) over each half.
fn initial_guess(points: &[GlPoint], model: &SpeedModel) -> Vec<f64> {
    let hull_max = points.iter().map(|p| p.a_lat.abs()).fold(0.0, f64::max);
    let floor = 0.2 * hull_max;
    let a_nodes: Vec<f64> = if model.constant {
        vec![hull_max]
    } else {
        let nb = (points.len() / 40).clamp(3, 16);
        let mut hull: Vec<Option<(f64, f64)>> = vec![None; nb];
        for p in points {
            let k = (((model.u(p.v) + 1.0) * 0.5 * nb as f64) as usize).min(nb - 1);
            let a = p.a_lat.abs();
            if hull[k].is_none_or(|(_, best)| a > best) {
                hull[k] = Some((model.u(p.v), a));
            }
        }
        let hull: Vec<(f64, f64)> = hull.into_iter().flatten().collect();
        let q = if hull.len() >= 3 {
            least_squares_quadratic(&hull)
        } else {
            None
        };
        match q {
            Some([alpha, beta, gamma]) => {
                let at = |u: f64| (alpha * u * u + beta * u + gamma).max(floor);
                vec![at(-1.0), at(0.0), at(1.0)]
            }
            None => vec![hull_max; 3],
        }
    };
    let mut th = a_nodes;
    th.push(0.0);
    th.push(0.0);
    let base = model.envelope(&th);
    let ratio = |upper: bool| {
        let mut r: Vec<f64> = points
            .iter()
            .filter(|p| (p.a_p >= 0.0) == upper)
            .map(|p| p.a_p.abs() / base.a_lat_max(p.v).max(floor))
            .collect();
        r.sort_by(f64::total_cmp);
        let q = r[((r.len() - 1) as f64 * 0.99).round() as usize];
        q.max(0.05)
    };
    let n = th.len();
    th[n - 2] = ratio(true);
    th[n - 1] = ratio(false);
    if !model.admissible(&th) {
        // The floor keeps the nodes positive; a dip between them is the only way here.
        for a in th.iter_mut().take(n - 2) {
            *a = hull_max.max(f64::MIN_POSITIVE);
        }
    }
    th
}

/// Least-squares y ≈ α u² + β u + γ by the normal equations (Cramer's rule).
fn least_squares_quadratic(pts: &[(f64, f64)]) -> Option<[f64; 3]> {
    let mut s = [0.0f64; 5];
    let mut t = [0.0f64; 3];
    for &(u, y) in pts {
        let mut p = 1.0;
        for (k, sk) in s.iter_mut().enumerate() {
            *sk += p;
            if k < 3 {
                t[k] += p * y;
            }
            p *= u;
        }
    }
    // Unknowns (γ, β, α) with matrix [[s0,s1,s2],[s1,s2,s3],[s2,s3,s4]].
    let m = [[s[0], s[1], s[2]], [s[1], s[2], s[3]], [s[2], s[3], s[4]]];
    let det3 = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det3(&m);
    if d.is_nan() || d.abs() <= 1e-12 * s[0].powi(3) {
        return None;
    }
    let mut sol = [0.0; 3];
    for (j, x) in sol.iter_mut().enumerate() {
        let mut mj = m;
        for (i, row) in mj.iter_mut().enumerate() {
            row[j] = t[i];
        }
        *x = det3(&mj) / d;
    }
    let [gamma, beta, alpha] = sol;
    sol.iter()
        .all(|x| x.is_finite())
        .then_some([alpha, beta, gamma])
}

/// The Nelder–Mead objective: mean δ over normalised coordinates x = θ / scale.
struct Cost<'a> {
    points: &'a [GlPoint],
    model: &'a SpeedModel,
    scale: Vec<f64>,
    penalty: f64,
    evals: Cell<u64>,
}

impl Cost<'_> {
    fn eval(&self, x: &[f64]) -> f64 {
        self.evals.set(self.evals.get() + 1);
        let th: Vec<f64> = x.iter().zip(&self.scale).map(|(a, b)| a * b).collect();
        if !th.iter().all(|v| v.is_finite()) {
            return self.penalty * 1e6;
        }
        let viol = self.model.violation(&th);
        if viol > 0.0 {
            return self.penalty * (1.0 + viol);
        }
        let env = self.model.envelope(&th);
        objective(&env, self.points) / self.points.len() as f64
    }
}

impl CostFunction for &Cost<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, x: &Self::Param) -> std::result::Result<f64, argmin::core::Error> {
        Ok(self.eval(x))
    }
}

struct Run {
    x: Vec<f64>,
    cost: f64,
    iterations: u64,
    termination: String,
    converged: bool,
}

fn nelder_mead(cost: &Cost, x0: &[f64], step: f64, max_iters: u64, sd_tol: f64) -> Result<Run> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envelope::synth::REFERENCE_ENVELOPE;
    use crate::envelope::synth::{sample_points, SynthOptions};

    #[test]
    fn speed_model_round_trips_the_quadratic() {
        let pts = sample_points(&REFERENCE_ENVELOPE, &SynthOptions::default());
        let m = SpeedModel::new(&pts);
        let e = m.envelope(&m.theta(&REFERENCE_ENVELOPE));
        for (a, b) in [
            (e.c1, 1.2e-3),
            (e.c2, 0.02),
            (e.c3, 12.0),
            (e.r_pos, 0.55),
            (e.r_neg, 1.05),
        ] {
            assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0), "{a} vs {b}");
        }
    }

    #[test]
    fn min_a_lat_sees_a_dip_between_the_nodes() {
        let pts = [
            GlPoint {
                a_lat: 1.0,
                a_p: 1.0,
                v: 10.0,
            },
            GlPoint {
                a_lat: 1.0,
                a_p: -1.0,
                v: 30.0,
            },
        ];
        let m = SpeedModel::new(&pts);
        // Values 4, 0.5, 4 at u = −1, 0, 1: the minimum is the middle node.
        assert!((m.min_a_lat(&[4.0, 0.5, 4.0, 1.0, 1.0]) - 0.5).abs() < 1e-12);
        // Values 4, −0.1 (dip), 3: inadmissible.
        assert!(!m.admissible(&[4.0, -0.1, 3.0, 1.0, 1.0]));
        assert!(!m.admissible(&[4.0, 1.0, 3.0, 0.0, 1.0]));
    }

    #[test]
    fn initial_guess_is_near_the_truth() {
        let pts = sample_points(&REFERENCE_ENVELOPE, &SynthOptions::default());
        let m = SpeedModel::new(&pts);
        let g = m.envelope(&initial_guess(&pts, &m));
        for v in [20.0, 50.0, 85.0] {
            let rel = g.a_lat_max(v) / REFERENCE_ENVELOPE.a_lat_max(v) - 1.0;
            assert!(rel.abs() < 0.1, "v={v}: {rel}");
        }
        assert!((g.r_pos / 0.55 - 1.0).abs() < 0.1 && (g.r_neg / 1.05 - 1.0).abs() < 0.1);
    }

    #[test]
    fn too_few_points_in_a_half_is_an_error() {
        let pts: Vec<GlPoint> = (0..20)
            .map(|i| GlPoint {
                a_lat: 5.0,
                a_p: 1.0 + i as f64,
                v: 30.0 + i as f64,
            })
            .collect();
        let e = fit(&pts, &FitOptions::default()).unwrap_err().to_string();
        assert!(e.contains("a_p < 0"), "{e}");
        let bad = [GlPoint {
            a_lat: f64::NAN,
            a_p: 0.0,
            v: 1.0,
        }];
        assert!(fit(&bad, &FitOptions::default()).is_err());
    }

    #[test]
    fn constant_speed_fits_a_constant() {
        let env = Envelope {
            c1: 0.0,
            c2: 0.0,
            c3: 15.0,
            r_pos: 0.6,
            r_neg: 1.1,
        };
        let opts = SynthOptions {
            v_min: 40.0,
            v_max: 40.0,
            n: 400,
            ..SynthOptions::default()
        };
        let pts = sample_points(&env, &opts);
        let r = fit(&pts, &FitOptions::default()).unwrap();
        assert_eq!(r.speed_model, "constant");
        assert!(
            (r.envelope.c3 / 15.0 - 1.0).abs() < 1e-6,
            "{:?}",
            r.envelope
        );
        assert!((r.envelope.r_pos / 0.6 - 1.0).abs() < 1e-6);
        assert!((r.envelope.r_neg / 1.1 - 1.0).abs() < 1e-6);
    }

    #[test]
    fn fit_is_deterministic() {
        let pts = sample_points(
            &REFERENCE_ENVELOPE,
            &SynthOptions {
                n: 500,
                noise_sigma: 0.3,
                ..SynthOptions::default()
            },
        );
        let a = fit(&pts, &FitOptions::default()).unwrap();
        let b = fit(&pts, &FitOptions::default()).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn objective_is_the_same_on_any_number_of_threads() {
        // Many chunks, so the parallel reduction has room to reorder.
        let pts = sample_points(
            &REFERENCE_ENVELOPE,
            &SynthOptions {
                n: 20 * OBJECTIVE_CHUNK + 17,
                noise_sigma: 0.3,
                ..SynthOptions::default()
            },
        );
        let env = REFERENCE_ENVELOPE.scaled(0.97);
        let on = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| objective(&env, &pts))
        };
        let one = on(1);
        // The chunks' sums in order, written out: what every thread count must give.
        let expected: f64 = pts
            .chunks(OBJECTIVE_CHUNK)
            .map(|c| {
                c.iter()
                    .map(|p| gg_distance(&env, p.a_lat, p.a_p, p.v))
                    .sum::<f64>()
            })
            .sum();
        assert_eq!(one.to_bits(), expected.to_bits());
        for threads in [2, 3, 8] {
            assert_eq!(on(threads).to_bits(), one.to_bits(), "{threads} threads");
        }
    }
}
