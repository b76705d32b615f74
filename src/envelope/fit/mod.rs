//! Envelope identification, the paper's Problem 2: minimise Σ_i δ_i over
//! {c1, c2, c3, r⁺, r⁻} by Nelder–Mead (argmin), with δ_i the exact distance of
//! [`super::distance::gg_distance`] — or, optionally, a robust loss that weighs points
//! inside the envelope less ([`Loss::Asymmetric`], like a quantile regression, so that
//! samples well inside the limit pull less), and by default that loss over the points
//! not far inside the envelope for the noise read on the lap ([`Loss::Screened`]).
//!
//! [`model`] holds the parametrisation (a_lat,max at three speeds of the data, r±), the
//! admissible set — r± > 0, a_lat,max > 0, and the [`FitBounds`] that keep the model
//! physical over the data's speed range — and the data-driven start; [`search`] runs
//! Nelder–Mead over it, restarting from the best vertex with a fresh simplex until a
//! restart stops improving; [`report`] says what came out, with one convergence verdict.
//! How a_lat,max depends on speed goes only as far as the data's evidence: by default a
//! constant and the quadratic are compared by their loss on held-out stretches of the lap
//! ([`choose_speed_model`]), and the constant is fitted unless the quadratic's is lower by
//! more than [`HELD_OUT_MIN_GAIN`]. So does the shape: the paper's half-ellipses unless the
//! box ∩ ellipse of a combined radius ρ (searched with the five parameters) lowers the
//! held-out loss by more than [`SHAPE_MIN_GAIN`] and moves the boundary by more than
//! [`SHAPE_MIN_SHIFT`] × the points' noise ([`choose_shape`], [`ShapeKind`]).
//!
//! Everything is deterministic for a given input.

mod model;
pub mod report;
mod search;

use std::cell::Cell;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::distance::gg_distance;
pub use super::distance::normalised_radius;
use super::{Envelope, GlPoint, MAX_RHO, PAPER_RHO};
use crate::{Error, Result};
use model::{initial_guess, SpeedModel};
pub use report::{
    FitReport, FitVerdict, ShapeChoice, SpeedChoice, SpeedScore, StartReport, TrimReport,
};
use search::{nelder_mead, Cost};

/// Below this speed span [m/s] of the data a constant a_lat,max is fitted.
pub const MIN_SPEED_SPAN: f64 = 1.0;

/// How a_lat,max depends on speed: c1 = c2 = 0, c1 = 0, or the paper's quadratic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpeedKind {
    Constant,
    Linear,
    Quadratic,
}

impl SpeedKind {
    /// The models from the simplest up.
    pub const ALL: [SpeedKind; 3] = [SpeedKind::Constant, SpeedKind::Linear, SpeedKind::Quadratic];

    /// The models the held-out choice compares: the physical ones, a grip that does not
    /// change with speed and one that gains downforce (∝ v², the paper's quadratic). The
    /// linear model is no law of a car and is left to be asked for: on the fidelity
    /// bench's GT laps whose driver brakes inside the limit from top speed (no cornering
    /// there), it beat the quadratic on held-out loss by 1–3 % and then missed the true
    /// a_lat,max at top speed by 9–11 %.
    pub const HELD_OUT: [SpeedKind; 2] = [SpeedKind::Constant, SpeedKind::Quadratic];

    /// Its name in reports and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            SpeedKind::Constant => "constant",
            SpeedKind::Linear => "linear",
            SpeedKind::Quadratic => "quadratic",
        }
    }

    /// The model of a name of [`SpeedKind::name`].
    pub fn named(name: &str) -> Option<SpeedKind> {
        SpeedKind::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// Contiguous stretches of the lap the held-out choice leaves out in turn.
pub const HELD_OUT_FOLDS: usize = 4;

/// The held-out fits see at most this many of their stretch's points (every k-th): the
/// model choice needs the shape of the cloud, not every sample, and stays a small share
/// of the fit's cost.
pub const HELD_OUT_MAX_POINTS: usize = 1000;

/// A richer speed model must lower the held-out loss by more than this share of it. Not
/// one standard error of the stretches' differences: with four stretches that error is
/// itself uncertain, and on laps of a car with downforce whose driver stays inside the
/// limit for stretches (fidelity bench, Silverstone F1 GPS-only) the quadratic's 10 %
/// lower held-out loss was within it, and the linear model chosen by it missed a_lat,max
/// by 10.6 %. A gain under 1 % moves a_lat,max by far less than the noise.
pub const HELD_OUT_MIN_GAIN: f64 = 0.01;

/// The held-out fits' convergence: a looser simplex spread and fewer restarts than the
/// fit's own (they rank models whose held-out losses differ by far more than that).
const HELD_OUT_SD_TOLERANCE: f64 = 1e-8;
const HELD_OUT_MAX_STARTS: usize = 2;

/// Fewest points with a_p ≥ 0, and with a_p < 0, that identify r⁺ and r⁻.
pub const MIN_POINTS_PER_HALF: usize = 3;

/// The default weight of points inside the envelope: the boundary settles where about a
/// third of the points lie outside it. Measured on simulated laps with 20 % of the
/// samples inside the limit, this recovers r⁺ within 0.5 % where the distance loss misses
/// by 2.5 %; on the real MoTeC laps it keeps r⁺ from sinking to the driver's gentler corner
/// exits.
pub const DEFAULT_INSIDE_WEIGHT: f64 = 0.5;

/// What the fit minimises.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Loss {
    /// Σ δ_i, the paper's Problem 2.
    Distance,
    /// Σ w_i·δ_i with w_i = `inside_weight` for points inside the envelope and 1 outside:
    /// the fitted boundary settles where about inside_weight / (1 + inside_weight) of the
    /// points lie outside it, so a cloud of points below the limit pulls less.
    Asymmetric { inside_weight: f64 },
    /// The paper's Σ δ_i over the points that are not farther inside the envelope than
    /// `sigmas` × the points' noise about it; the rest were driven inside the limit, not
    /// measured off it. The noise is the RMS distance of the points outside (half of the
    /// noise of points centred on the boundary lies outside it). Starts from the
    /// asymmetric fit and repeats (noise, selection, fit) until the selection settles:
    /// at the limit nothing but noise is left out, and the boundary goes through the
    /// centre of the points instead of out by the asymmetric loss's share of the noise.
    Trimmed { sigmas: f64 },
    /// The asymmetric loss over the points not farther inside the envelope than `sigmas`
    /// × the points' noise about it (the RMS distance of the points outside, as
    /// [`Loss::Trimmed`] reads it); the rest were driven inside the limit. Starts from the
    /// asymmetric fit of every point and repeats (noise, selection, asymmetric fit) until
    /// the selection settles. On a lap driven at the limit nothing but the far tail of
    /// the noise is left out, and it is the asymmetric fit; where the driver stayed well
    /// inside the limit (a stretch at three quarters of the grip) those points stop
    /// pulling the boundary in; on a real lap, whose points spread about the limit by
    /// more than any sensor noise, the noise read is that spread and little is left out.
    Screened { sigmas: f64, inside_weight: f64 },
}

impl Loss {
    /// The names of the losses on the command line (`--fit-loss`).
    pub const NAMES: [&'static str; 4] = ["distance", "asymmetric", "trimmed", "screened"];

    /// The loss of a name of [`Loss::NAMES`], with `inside_weight` for the asymmetric and
    /// screened losses and the defaults' σ for the trimmed and screened ones.
    pub fn named(name: &str, inside_weight: f64) -> Option<Loss> {
        Some(match name {
            "distance" => Loss::Distance,
            "asymmetric" => Loss::Asymmetric { inside_weight },
            "trimmed" => Loss::Trimmed {
                sigmas: DEFAULT_TRIM_SIGMAS,
            },
            "screened" => Loss::Screened {
                sigmas: DEFAULT_SCREEN_SIGMAS,
                inside_weight,
            },
            _ => return None,
        })
    }
}

/// The default of [`Loss::Trimmed`]: points farther inside than 2.5 noise standard
/// deviations (0.6 % of the points of a lap driven at the limit) are the driver's.
pub const DEFAULT_TRIM_SIGMAS: f64 = 2.5;

/// The default of [`Loss::Screened`]: points farther inside than 4 noise deviations are
/// the driver's. The asymmetric fit puts the boundary out by about 0.4 σ, so the
/// screen is about 3.6 σ below the limit on a lap driven at it (0.02 % of Gaussian
/// noise; 32 of the 5243 grip-limited points of `fixtures/gp.mcap`, a lap at the limit),
/// while a stretch at 75 % of the grip is tens of σ inside. Fidelity bench, the 16
/// all-sensor simulated laps against the asymmetric default: a_lat,max worst 10.05 →
/// 2.11 %, r⁻ 2.57 → 1.32 %, r⁺ 1.45 → 1.50 %; the laps at the limit and the real laps
/// unchanged to ±0.15 % in P1.
pub const DEFAULT_SCREEN_SIGMAS: f64 = 4.0;

/// Fits of [`Loss::Trimmed`] and [`Loss::Screened`] after their asymmetric start, at
/// most.
const TRIM_ROUNDS: usize = 4;

/// Bounds that keep the envelope physical over the data's speed range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitBounds {
    /// a_lat,max(v) non-decreasing over the data's speed range (grip does not fall with
    /// speed on a car with downforce; a car without stays flat).
    pub non_decreasing: bool,
    /// In every speed band with enough points: a_lat,max ≥ (1 − margin)·(95th percentile
    /// of |a_lat|) and r⁻·a_lat,max ≥ (1 − margin)·(95th percentile of −a_p), both at the
    /// band's median speed. `None`: no such floors.
    pub percentile_margin: Option<f64>,
    /// Width of the speed bands of the floors [m/s].
    pub band_mps: f64,
    /// Fewest points of a band with floors.
    pub min_band_points: usize,
    /// Keep the envelope in Problem 1's exactness domain, c2 ≥ 0 (see
    /// [`crate::envelope::EXACTNESS`]), so the SOCP solves it exactly.
    #[serde(default = "yes")]
    pub exact: bool,
    /// (median speed [m/s], 95th percentile of a_p [m/s²]) of the lap's speed bands,
    /// every node counted, full throttle too ([`crate::envelope::check::traction_bands`]):
    /// what the car achieved lies inside its envelope, so with `percentile_margin` the
    /// traction limit r⁺·a_lat,max at a band's speed within the data's range is at least
    /// (1 − margin) of it. The grip-limited samples alone say nothing of the traction a
    /// car puts down at full throttle, and an r⁺ fitted to part-throttle exits can cap
    /// the optimum below the accelerations the driver made. Empty: no such floors.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub achieved_traction: Vec<(f64, f64)>,
    /// With `percentile_margin`: in every speed band with enough points, the 95th
    /// percentile of the points' normalised radius √((a_lat/A)² + (a_p/(r·A))²) at most
    /// 1/(1 − margin). The floors above hold each axis alone, as the a_lat,max floor is
    /// the same bound on |a_lat|/A; this one holds the points that corner and drive (or
    /// brake) at once, which a small r± leaves outside the envelope however large each
    /// axis alone is (`--fit-bounds combined`). Off by default: on the real MoTeC laps it
    /// holds those points only by raising the pure limits too, and Problem 1 comes out
    /// 3.6–5.3 % faster than the laps (README, "The combined floor").
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub combined: bool,
}

fn yes() -> bool {
    true
}

impl Default for FitBounds {
    fn default() -> Self {
        FitBounds {
            non_decreasing: true,
            percentile_margin: Some(0.10),
            band_mps: 10.0,
            min_band_points: 50,
            exact: true,
            achieved_traction: Vec::new(),
            combined: false,
        }
    }
}

impl FitBounds {
    /// No bounds beyond r± > 0 and a_lat,max > 0: the paper's Problem 2 as printed.
    pub fn none() -> FitBounds {
        FitBounds {
            non_decreasing: false,
            percentile_margin: None,
            exact: false,
            ..FitBounds::default()
        }
    }
}

/// Settings of the Problem 2 search. `Default` is what `lapmcap fit` and `ingest` use:
/// the physical bounds and the screened asymmetric loss; [`FitOptions::paper`] is Problem 2
/// as printed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitOptions {
    /// Iteration cap of one Nelder–Mead run.
    pub max_iters: u64,
    /// Nelder–Mead runs at most (the first plus restarts).
    pub max_starts: usize,
    /// A run has converged when the standard deviation of the simplex's objective values
    /// falls below this fraction of the initial guess's mean distance.
    pub sd_tolerance: f64,
    /// Restarts stop when a run lowers the objective by less than this fraction.
    pub restart_tolerance: f64,
    /// Size of the first simplex, relative to each (normalised) coordinate.
    pub initial_step: f64,
    /// Size of the fresh simplex of a restart, relative to each coordinate.
    pub restart_step: f64,
    /// Start from this envelope instead of the data-driven guess.
    pub initial: Option<Envelope>,
    /// What is minimised.
    pub loss: Loss,
    /// Bounds of the admissible envelopes.
    pub bounds: FitBounds,
    /// How a_lat,max depends on speed; `None`: chosen by held-out loss
    /// ([`choose_speed_model`]).
    #[serde(default)]
    pub speed_model: Option<SpeedKind>,
    /// The envelope's shape: the paper's half-ellipses, the box ∩ ellipse with its
    /// combined radius ρ searched with the five parameters (from the start envelope's ρ if
    /// it has one, else [`RHO_START`]), or the held-out choice between them
    /// ([`choose_shape`]).
    #[serde(default)]
    pub shape: ShapeKind,
}

/// The shape of the envelope a fit returns ([`FitOptions::shape`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShapeKind {
    /// The paper's half-ellipses (ρ = 1).
    HalfEllipses,
    /// The box of the pure limits cut by a wider ellipse, its radius ρ ∈ [1, √2] fitted.
    Combined,
    /// The combined shape where its held-out loss is lower than the half-ellipses' by
    /// more than [`SHAPE_MIN_GAIN`] ([`choose_shape`]), the half-ellipses otherwise.
    #[default]
    Auto,
}

impl ShapeKind {
    /// The shapes from the paper's up.
    pub const ALL: [ShapeKind; 3] = [
        ShapeKind::HalfEllipses,
        ShapeKind::Combined,
        ShapeKind::Auto,
    ];

    /// Its name on the command line (`--fit-shape`) and in reports.
    pub fn name(self) -> &'static str {
        match self {
            ShapeKind::HalfEllipses => "half-ellipses",
            ShapeKind::Combined => "combined",
            ShapeKind::Auto => "auto",
        }
    }

    /// The shape of a name of [`ShapeKind::name`].
    pub fn named(name: &str) -> Option<ShapeKind> {
        ShapeKind::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// The combined shape must lower the held-out loss by more than this share of the
/// half-ellipses' (the same evidence [`HELD_OUT_MIN_GAIN`] asks of a richer speed model).
pub const SHAPE_MIN_GAIN: f64 = HELD_OUT_MIN_GAIN;

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            max_iters: 5000,
            max_starts: 8,
            sd_tolerance: 1e-11,
            restart_tolerance: 1e-9,
            initial_step: 0.1,
            restart_step: 0.05,
            initial: None,
            loss: Loss::Screened {
                sigmas: DEFAULT_SCREEN_SIGMAS,
                inside_weight: DEFAULT_INSIDE_WEIGHT,
            },
            bounds: FitBounds::default(),
            speed_model: None,
            shape: ShapeKind::Auto,
        }
    }
}

impl FitOptions {
    /// The paper's Problem 2 as printed: Σδ, no bounds beyond r± > 0, a_lat,max > 0.
    pub fn paper() -> FitOptions {
        FitOptions {
            loss: Loss::Distance,
            bounds: FitBounds::none(),
            speed_model: Some(SpeedKind::Quadratic),
            shape: ShapeKind::HalfEllipses,
            ..FitOptions::default()
        }
    }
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
    loss_sum(env, points, Loss::Distance)
}

/// Σ of `loss` over the points, summed like [`objective`].
pub fn loss_sum(env: &Envelope, points: &[GlPoint], loss: Loss) -> f64 {
    let one = |p: &GlPoint| {
        let d = gg_distance(env, p.a_lat, p.a_p, p.v);
        match loss {
            Loss::Distance | Loss::Trimmed { .. } => d,
            Loss::Asymmetric { inside_weight } | Loss::Screened { inside_weight, .. }
                if normalised_radius(env, p) < 1.0 =>
            {
                inside_weight * d
            }
            Loss::Asymmetric { .. } | Loss::Screened { .. } => d,
        }
    };
    let chunk_sum = |c: &[GlPoint]| -> f64 { c.iter().map(one).sum() };
    if points.len() <= OBJECTIVE_CHUNK {
        return chunk_sum(points);
    }
    let partial: Vec<f64> = points.par_chunks(OBJECTIVE_CHUNK).map(chunk_sum).collect();
    partial.iter().sum()
}

/// Identify the envelope of a grip-limited point set (Problem 2), in the shape
/// [`FitOptions::shape`] asks for: the paper's half-ellipses; the combined shape, its
/// radius ρ searched with the five parameters; or (auto) the half-ellipses unless the
/// combined shape's held-out loss is lower ([`choose_shape`]).
///
/// Errors (as [`Error::Model`]): non-finite values, negative speeds, fewer than
/// [`MIN_POINTS_PER_HALF`] points in either half (a_p ≥ 0, a_p < 0), no lateral
/// acceleration at all, or invalid options.
pub fn fit(points: &[GlPoint], opts: &FitOptions) -> Result<FitReport> {
    if opts.shape != ShapeKind::Auto {
        return fit_at(points, opts);
    }
    let paper = FitOptions {
        shape: ShapeKind::HalfEllipses,
        ..opts.clone()
    };
    let base = fit_at(points, &paper)?;
    let kind = SpeedKind::named(&base.speed_model).unwrap_or(SpeedKind::Quadratic);
    let Some(choice) = choose_shape(points, opts, kind, &base.envelope) else {
        return Ok(base);
    };
    let mut choice = choice;
    if !choice.chosen {
        return Ok(FitReport {
            shape_choice: Some(choice),
            ..base
        });
    }
    let combined = FitOptions {
        shape: ShapeKind::Combined,
        speed_model: Some(kind),
        ..opts.clone()
    };
    let Ok(r) = fit_at(points, &combined) else {
        choice.chosen = false;
        return Ok(FitReport {
            shape_choice: Some(choice),
            ..base
        });
    };
    // The combined shape must move the boundary by more than SHAPE_MIN_SHIFT of the
    // points' noise about the half-ellipses.
    let noise = outside_noise(&base.envelope, points);
    let shift = (r.envelope.rho - PAPER_RHO) * r.envelope.a_lat_max(0.5 * (r.v_min + r.v_max));
    choice.noise_mps2 = noise;
    choice.shift_mps2 = Some(shift);
    if shift <= SHAPE_MIN_SHIFT * noise {
        choice.chosen = false;
        return Ok(FitReport {
            shape_choice: Some(choice),
            ..base
        });
    }
    Ok(FitReport {
        speed_choice: base.speed_choice,
        shape_choice: Some(choice),
        evaluations: base.evaluations + r.evaluations,
        ..r
    })
}

/// The points' noise about an envelope: the RMS distance of the points outside it (half of
/// the noise of points centred on the boundary lies outside), as [`Loss::Screened`] reads
/// it; 0 when none is outside.
fn outside_noise(env: &Envelope, points: &[GlPoint]) -> f64 {
    rms_outside(points.iter().map(|p| signed_distance(env, p))).unwrap_or(0.0)
}

/// The RMS of the positive signed distances; `None` when none is positive.
fn rms_outside(signed: impl IntoIterator<Item = f64>) -> Option<f64> {
    let (sum, n) = signed
        .into_iter()
        .filter(|d| *d > 0.0)
        .fold((0.0, 0usize), |(s, n), d| (s + d * d, n + 1));
    (n > 0).then(|| (sum / n as f64).sqrt())
}

/// The combined fit must move the boundary, (ρ − 1)·a_lat,max at the middle speed, by
/// more than this many times the points' noise about the half-ellipses (the RMS distance
/// of those outside). A smaller shift is what the pipeline itself makes of points on the
/// half-ellipses: on the fidelity bench's simulated GP lap at the limit (every sensor) the
/// held-out loss was 3.6 % lower with ρ = 1.005, a shift of 0.083 m/s² against a noise of
/// 0.083 m/s², and a_lat,max and r⁻ came out 0.30 % and 0.67 % off the truth against the
/// half-ellipses' 0.22 % and 0.37 %.
pub const SHAPE_MIN_SHIFT: f64 = 2.0;

/// Where the search of a combined shape starts ρ, unless the start envelope has one.
const RHO_START: f64 = 1.1;

/// ρ of its search coordinate w: 1 + (√2 − 1)·sin²w, so every w is in [1, √2] and the
/// simplex meets no wall.
fn rho_of(w: f64) -> f64 {
    PAPER_RHO + (MAX_RHO - PAPER_RHO) * w.sin().powi(2)
}

/// The search coordinate of ρ (see [`rho_of`]), in [0, π/2].
fn rho_coordinate(rho: f64) -> f64 {
    ((rho - PAPER_RHO) / (MAX_RHO - PAPER_RHO))
        .clamp(0.0, 1.0)
        .sqrt()
        .asin()
}

/// Whether the data reach past the half-ellipses: the points (in lap order) are cut into
/// [`HELD_OUT_FOLDS`] contiguous stretches; the half-ellipses are fitted to all but one
/// stretch from `start` (the half-ellipse fit, with the speed model `kind` it chose), then
/// the half-ellipses again and the combined shape (ρ searched) from that fit, with the loss the fit weighs its points
/// by and the held-out fits' tolerances, at most [`HELD_OUT_MAX_POINTS`] points; each is
/// scored by that loss on the stretch left out. The combined shape is chosen when its held-out
/// loss is lower by more than [`SHAPE_MIN_GAIN`]: then the lap's combined grip reaches
/// past the half-ellipses through its pure limits everywhere, not in one corner ([`fit`]
/// then also asks the combined fit to move the boundary by more than the points' noise).
/// `None` when a stretch cannot be fitted by both.
pub fn choose_shape(
    points: &[GlPoint],
    opts: &FitOptions,
    kind: SpeedKind,
    start: &Envelope,
) -> Option<ShapeChoice> {
    let n = points.len();
    let k = HELD_OUT_FOLDS;
    if n < 2 * k * MIN_POINTS_PER_HALF {
        return None;
    }
    let loss = held_out_loss(opts.loss);
    // Per stretch: the half-ellipses from `start`, then both shapes from that fit (the
    // combined with ρ from RHO_START), so that the two differ by ρ and not by where or
    // how long they searched; the stretches side by side on rayon's threads, collected
    // in order.
    let held_out = |f: usize| -> Option<[(f64, f64); 2]> {
        let (train, held) = stretch(points, f);
        let fit_from = |shape: ShapeKind, from: Envelope| {
            let o = FitOptions {
                initial: Some(from),
                shape,
                ..held_out_options(opts, kind)
            };
            held_out_fit(&train, &o)
        };
        let first = fit_from(ShapeKind::HalfEllipses, *start)?;
        // Both searched again from the first fit, so that neither gains from a search the
        // other did not get: the held-out fits' tolerances are loose.
        let paper = fit_from(ShapeKind::HalfEllipses, first)?;
        let combined = fit_from(
            ShapeKind::Combined,
            Envelope {
                rho: RHO_START,
                ..first
            },
        )?;
        let score = |e: &Envelope| loss_sum(e, held, loss) / held.len() as f64;
        let out = [(score(&paper), paper.rho), (score(&combined), combined.rho)];
        out.iter().all(|x| x.0.is_finite()).then_some(out)
    };
    let folds: Vec<Option<[(f64, f64); 2]>> = (0..k).into_par_iter().map(held_out).collect();
    let folds: Vec<[(f64, f64); 2]> = folds.into_iter().collect::<Option<Vec<_>>>()?;
    let mean = |i: usize| folds.iter().map(|x| x[i].0).sum::<f64>() / k as f64;
    let (paper, combined) = (mean(0), mean(1));
    let gain = if paper > 0.0 {
        (paper - combined) / paper
    } else {
        0.0
    };
    Some(ShapeChoice {
        chosen: gain > SHAPE_MIN_GAIN,
        noise_mps2: 0.0,
        shift_mps2: None,
        held_out_loss_half_ellipses: paper,
        held_out_loss_combined: combined,
        held_out_gain: gain,
        folds_rho: folds.iter().map(|x| x[1].1).collect(),
        folds: k,
        loss,
    })
}

/// [`fit`] in the shape asked for, half-ellipses or combined (not auto).
fn fit_at(points: &[GlPoint], opts: &FitOptions) -> Result<FitReport> {
    validate(points, opts)?;
    let Some(kind) = opts.speed_model else {
        // The held-out fits start from a pilot: the quadratic fitted to at most
        // HELD_OUT_MAX_POINTS of the points with the held-out fits' loss and tolerances.
        // Only the chosen model (the quadratic when no choice can be made) is then
        // fitted to every point.
        let choice = pilot_quadratic(points, opts)
            .filter(|p| p.speed_model == SpeedKind::Quadratic.name())
            .and_then(|p| choose_speed_model(points, opts, &p.envelope));
        let kind = choice.as_ref().map_or(SpeedKind::Quadratic, |c| c.chosen);
        let mut r = fit_at(
            points,
            &FitOptions {
                speed_model: Some(kind),
                ..opts.clone()
            },
        )?;
        r.speed_choice = choice;
        return Ok(r);
    };
    match opts.loss {
        Loss::Trimmed { sigmas } => {
            return fit_trimmed(points, opts, sigmas, DEFAULT_INSIDE_WEIGHT, Loss::Distance)
        }
        Loss::Screened {
            sigmas,
            inside_weight,
        } => {
            return fit_trimmed(
                points,
                opts,
                sigmas,
                inside_weight,
                Loss::Asymmetric { inside_weight },
            )
        }
        Loss::Distance | Loss::Asymmetric { .. } => {}
    }
    let model = SpeedModel::new(points, &opts.bounds, kind);
    let guess = match &opts.initial {
        Some(env) => model.project(&model.theta(env)),
        None => initial_guess(points, &model),
    };
    if !model.admissible(&guess) {
        return Err(Error::model(
            "fit initial envelope",
            "violates r± > 0, a_lat,max > 0 or the fit's bounds over the data's speed range",
        ));
    }
    // A second start where the bounds can trap the search: the same loss fitted without
    // them. Where the data-driven guess breaks a bound it is moved to a flat start, and
    // from there Nelder–Mead can settle against the bounds' walls far from the data's
    // optimum (a lap that corners only at low speed and brakes at high speed: a_lat,max
    // flat, r⁻ large); the unbounded optimum, when admissible (or repaired into the
    // admissible set), starts the search near it. The lower loss wins.
    let mut candidates = vec![(guess, "the data-driven guess".to_string())];
    let mut total_evals = 0;
    let bounded =
        opts.bounds.non_decreasing || opts.bounds.percentile_margin.is_some() || opts.bounds.exact;
    if opts.initial.is_none() && bounded {
        let free = FitOptions {
            bounds: FitBounds::none(),
            ..opts.clone()
        };
        if let Ok(r) = fit_at(points, &free) {
            total_evals += r.evaluations;
            let th = model.project(&model.theta(&r.envelope));
            let th = if model.admissible(&th) {
                Some(th)
            } else {
                Some(model.repaired_start(&th)).filter(|t| model.admissible(t))
            };
            if let Some(th) = th {
                candidates.push((th, "the fit without bounds".to_string()));
            }
        }
    }
    let n = points.len() as f64;
    // The combined shape searches ρ too, from the start envelope's.
    let rho0 = (opts.shape == ShapeKind::Combined).then(|| {
        opts.initial
            .map(|e| e.rho)
            .filter(|r| *r > PAPER_RHO && *r <= MAX_RHO)
            .unwrap_or(RHO_START)
    });
    let with_rho = |env: Envelope| Envelope {
        rho: rho0.unwrap_or(PAPER_RHO),
        ..env
    };
    // The tolerances and the penalty scale with the data-driven guess's mean loss, the
    // same for every start (a start at an exact optimum has no loss to scale with).
    let ref_mean = loss_sum(
        &with_rho(model.envelope(&candidates[0].0)),
        points,
        opts.loss,
    ) / n;
    let mut best: Option<Search> = None;
    for (start, name) in candidates {
        let search = search_from(points, &model, opts, &start, rho0, name, ref_mean)?;
        total_evals += search.evaluations;
        if best.as_ref().is_none_or(|b| search.f < b.f) {
            best = Some(search);
        }
    }
    let Search {
        x,
        cost_scale,
        starts,
        done,
        last_converged,
        improvement,
        initial_guess,
        start_name,
        ..
    } = best.expect("at least one start");
    let (verdict, termination) = report::verdict(
        starts.len(),
        opts.max_starts,
        opts.max_iters,
        last_converged,
        improvement.max(0.0),
        done,
    );

    let z: Vec<f64> = x.iter().zip(&cost_scale).map(|(x, s)| x * s).collect();
    let (theta, rho) = split_rho(&z, rho0.is_some());
    let theta = model.theta_of_search(theta);
    let envelope = Envelope {
        rho,
        ..model.envelope(&theta)
    };
    let st = PointStats::of(&envelope, points);
    Ok(FitReport {
        envelope,
        objective: st.objective,
        loss_objective: loss_sum(&envelope, points, opts.loss),
        mean_distance: st.mean,
        rms_distance: st.rms,
        max_distance: st.max,
        fraction_outside: st.fraction_outside,
        n_points: points.len(),
        v_min: model.v_min,
        v_max: model.v_max,
        speed_model: model.kind().name().into(),
        speed_choice: None,
        shape_choice: None,
        loss: opts.loss,
        bounds: opts.bounds.clone(),
        active_bounds: model.active(&theta),
        initial_guess,
        initial_objective: self::objective(&initial_guess, points),
        iterations: starts.iter().map(|s| s.iterations).sum(),
        evaluations: total_evals,
        starts,
        start: start_name,
        converged: verdict == FitVerdict::Converged,
        verdict,
        termination,
        trim: None,
    })
}

/// The distance statistics of a fit report: Σδ, mean, RMS and largest δ, and the share of
/// the points outside the envelope.
struct PointStats {
    objective: f64,
    mean: f64,
    rms: f64,
    max: f64,
    fraction_outside: f64,
}

impl PointStats {
    fn of(env: &Envelope, points: &[GlPoint]) -> PointStats {
        let n = points.len() as f64;
        let d: Vec<f64> = points
            .iter()
            .map(|p| gg_distance(env, p.a_lat, p.a_p, p.v))
            .collect();
        let objective: f64 = d.iter().sum();
        let outside = points
            .iter()
            .filter(|p| normalised_radius(env, p) > 1.0)
            .count();
        PointStats {
            objective,
            mean: objective / n,
            rms: (d.iter().map(|x| x * x).sum::<f64>() / n).sqrt(),
            max: d.iter().cloned().fold(0.0, f64::max),
            fraction_outside: outside as f64 / n,
        }
    }
}

/// Signed distance of a point to the envelope: > 0 outside, < 0 inside [m/s²].
fn signed_distance(env: &Envelope, p: &GlPoint) -> f64 {
    let d = gg_distance(env, p.a_lat, p.a_p, p.v);
    if normalised_radius(env, p) < 1.0 {
        -d
    } else {
        d
    }
}

/// [`Loss::Trimmed`] and [`Loss::Screened`]: the asymmetric fit (inside weight
/// `start_weight`), then (noise, selection, fit with the `inner` loss) until the selection
/// stops changing. The report's statistics are over every point.
fn fit_trimmed(
    points: &[GlPoint],
    opts: &FitOptions,
    sigmas: f64,
    start_weight: f64,
    inner: Loss,
) -> Result<FitReport> {
    let start = fit_at(
        points,
        &FitOptions {
            loss: Loss::Asymmetric {
                inside_weight: start_weight,
            },
            ..opts.clone()
        },
    )?;
    let mut evaluations = start.evaluations;
    let mut iterations = start.iterations;
    let mut best = start;
    let mut trim = None;
    let mut kept_before: Option<Vec<bool>> = None;
    for round in 1..=TRIM_ROUNDS {
        let env = best.envelope;
        let signed: Vec<f64> = points.iter().map(|p| signed_distance(&env, p)).collect();
        let Some(noise) = rms_outside(signed.iter().copied()) else {
            break;
        };
        let keep: Vec<bool> = signed.iter().map(|d| *d >= -sigmas * noise).collect();
        if kept_before.as_ref() == Some(&keep) {
            break;
        }
        let selected: Vec<GlPoint> = points
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(p, _)| *p)
            .collect();
        let distance = FitOptions {
            loss: inner,
            initial: Some(env),
            ..opts.clone()
        };
        // The selection's band floors can leave the start outside the admissible set:
        // then the fit starts from its own data-driven guess.
        let r = match fit_at(&selected, &distance) {
            Ok(r) => r,
            Err(_) => match fit_at(
                &selected,
                &FitOptions {
                    initial: None,
                    ..distance.clone()
                },
            ) {
                Ok(r) => r,
                Err(_) => break,
            },
        };
        evaluations += r.evaluations;
        iterations += r.iterations;
        trim = Some(TrimReport {
            noise_mps2: noise,
            sigmas,
            kept: selected.len(),
            rounds: round,
        });
        kept_before = Some(keep);
        best = r;
    }
    // The statistics over every point, as the other losses report them.
    let envelope = best.envelope;
    let st = PointStats::of(&envelope, points);
    let model = SpeedModel::new(
        points,
        &opts.bounds,
        opts.speed_model.unwrap_or(SpeedKind::Quadratic),
    );
    Ok(FitReport {
        objective: st.objective,
        loss_objective: trim.as_ref().map_or(st.objective, |_| best.loss_objective),
        mean_distance: st.mean,
        rms_distance: st.rms,
        max_distance: st.max,
        fraction_outside: st.fraction_outside,
        n_points: points.len(),
        v_min: model.v_min,
        v_max: model.v_max,
        loss: opts.loss,
        active_bounds: model.active(&model.theta(&envelope)),
        iterations,
        evaluations,
        trim,
        ..best
    })
}

/// The speed dependence of a_lat,max the data supports: the points (in lap order) are cut
/// into [`HELD_OUT_FOLDS`] contiguous stretches; each model of [`SpeedKind::HELD_OUT`]
/// (constant, quadratic) is fitted to all but one stretch, from `start` (the pilot
/// quadratic of [`fit`]: fitted to a sample of at most [`HELD_OUT_MAX_POINTS`]) and
/// with the loss that the fit's own loss weighs its points by (the distance for the
/// distance and trimmed losses, the asymmetric loss for the asymmetric and screened ones),
/// and scored by that loss per point on the stretch left out. A stretch holds other
/// corners at other speeds, so a speed trend the rest of the lap does not support
/// predicts it badly. The simplest model whose held-out loss is within
/// [`HELD_OUT_MIN_GAIN`] of the best is chosen; the standard error of each model's excess
/// over the best (of the stretches' paired differences) is reported beside it.
///
/// `None` when a stretch cannot be fitted by every model (too few points in a half of the
/// g-g plane once a stretch is left out): the quadratic stands then.
pub fn choose_speed_model(
    points: &[GlPoint],
    opts: &FitOptions,
    start: &Envelope,
) -> Option<SpeedChoice> {
    let n = points.len();
    let k = HELD_OUT_FOLDS;
    if n < 2 * k * MIN_POINTS_PER_HALF {
        return None;
    }
    let loss = held_out_loss(opts.loss);
    // Every (model, stretch) fit side by side on rayon's threads; each is deterministic
    // and they are collected in order, so the choice is the same on any number of threads.
    let held_out = |kind: SpeedKind, f: usize| -> Option<f64> {
        let (train, held) = stretch(points, f);
        let o = FitOptions {
            initial: Some(*start),
            ..held_out_options(opts, kind)
        };
        let env = held_out_fit(&train, &o)?;
        let score = loss_sum(&env, held, loss) / held.len() as f64;
        score.is_finite().then_some(score)
    };
    let jobs: Vec<(SpeedKind, usize)> = SpeedKind::HELD_OUT
        .into_iter()
        .flat_map(|kind| (0..k).map(move |f| (kind, f)))
        .collect();
    let flat: Vec<Option<f64>> = jobs
        .par_iter()
        .map(|&(kind, f)| held_out(kind, f))
        .collect();
    let flat: Vec<f64> = flat.into_iter().collect::<Option<Vec<f64>>>()?;
    let scores: Vec<Vec<f64>> = flat.chunks(k).map(|c| c.to_vec()).collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let best = (0..scores.len()).min_by(|&a, &b| mean(&scores[a]).total_cmp(&mean(&scores[b])))?;
    let mut out = Vec::new();
    let mut chosen = None;
    for (i, kind) in SpeedKind::HELD_OUT.into_iter().enumerate() {
        let d: Vec<f64> = scores[i]
            .iter()
            .zip(&scores[best])
            .map(|(a, b)| a - b)
            .collect();
        let md = mean(&d);
        let sd = (d.iter().map(|x| (x - md) * (x - md)).sum::<f64>() / (k - 1) as f64).sqrt();
        let se = sd / (k as f64).sqrt();
        if chosen.is_none() && md <= HELD_OUT_MIN_GAIN * mean(&scores[best]) {
            chosen = Some(kind);
        }
        out.push(SpeedScore {
            model: kind,
            held_out_loss: mean(&scores[i]),
            excess: md,
            standard_error: se,
        });
    }
    Some(SpeedChoice {
        chosen: chosen.unwrap_or(SpeedKind::HELD_OUT[best]),
        folds: k,
        loss,
        scores: out,
    })
}

/// Stretch `f` of the [`HELD_OUT_FOLDS`] contiguous stretches of `points`: the others,
/// thinned for the held-out fits ([`thinned`]), and the stretch itself.
fn stretch(points: &[GlPoint], f: usize) -> (Vec<GlPoint>, &[GlPoint]) {
    let (n, k) = (points.len(), HELD_OUT_FOLDS);
    let (lo, hi) = (f * n / k, (f + 1) * n / k);
    let train = thinned(points[..lo].iter().chain(&points[hi..]), n - (hi - lo));
    (train, &points[lo..hi])
}

/// A held-out fit of `train` from `o`'s start; the start can break a bound of the
/// stretch's own floors, and the fit then starts from its data-driven guess. `None` when
/// neither fits.
fn held_out_fit(train: &[GlPoint], o: &FitOptions) -> Option<Envelope> {
    fit_at(train, o)
        .or_else(|_| {
            fit_at(
                train,
                &FitOptions {
                    initial: None,
                    ..o.clone()
                },
            )
        })
        .ok()
        .map(|r| r.envelope)
}

/// The start of the held-out fits ([`choose_speed_model`]): the quadratic fitted to every
/// k-th point (at most [`HELD_OUT_MAX_POINTS`]) with the held-out fits' loss and
/// tolerances; `None` when it cannot be fitted (the full fit then reports why).
fn pilot_quadratic(points: &[GlPoint], opts: &FitOptions) -> Option<FitReport> {
    let sample = thinned(points.iter(), points.len());
    fit_at(&sample, &held_out_options(opts, SpeedKind::Quadratic)).ok()
}

/// Every k-th of `len` points, k the least that leaves at most [`HELD_OUT_MAX_POINTS`].
fn thinned<'a>(points: impl Iterator<Item = &'a GlPoint>, len: usize) -> Vec<GlPoint> {
    let stride = len.div_ceil(HELD_OUT_MAX_POINTS).max(1);
    points.step_by(stride).copied().collect()
}

/// The options of a held-out (or pilot) fit of `kind`: the fit's own, with the held-out
/// loss ([`held_out_loss`]) and the held-out convergence.
fn held_out_options(opts: &FitOptions, kind: SpeedKind) -> FitOptions {
    FitOptions {
        loss: held_out_loss(opts.loss),
        speed_model: Some(kind),
        sd_tolerance: HELD_OUT_SD_TOLERANCE,
        max_starts: HELD_OUT_MAX_STARTS,
        ..opts.clone()
    }
}

/// The loss of the held-out fits: the fit's own without its screen (the asymmetric loss
/// for screened and asymmetric, the distance for distance and trimmed).
fn held_out_loss(loss: Loss) -> Loss {
    match loss {
        Loss::Distance | Loss::Trimmed { .. } => Loss::Distance,
        Loss::Asymmetric { inside_weight } | Loss::Screened { inside_weight, .. } => {
            Loss::Asymmetric { inside_weight }
        }
    }
}

/// The search coordinates of θ and ρ: all but the last and ρ of the last when the shape's
/// ρ is searched, else all of them and ρ = 1.
pub(super) fn split_rho(z: &[f64], search_rho: bool) -> (&[f64], f64) {
    match z.split_last() {
        Some((w, theta)) if search_rho => (theta, rho_of(*w)),
        _ => (z, PAPER_RHO),
    }
}

/// One restarted Nelder–Mead search from one start.
struct Search {
    /// The best point in the search's normalised coordinates, and their units.
    x: Vec<f64>,
    cost_scale: Vec<f64>,
    /// Its mean loss.
    f: f64,
    starts: Vec<StartReport>,
    done: bool,
    last_converged: bool,
    improvement: f64,
    initial_guess: Envelope,
    start_name: String,
    evaluations: u64,
}

/// Nelder–Mead from `guess`, restarted from its best vertex until a restart stops
/// improving.
#[allow(clippy::too_many_arguments)]
fn search_from(
    points: &[GlPoint],
    model: &SpeedModel,
    opts: &FitOptions,
    guess: &[f64],
    rho0: Option<f64>,
    start_name: String,
    ref_mean: f64,
) -> Result<Search> {
    let initial_guess = Envelope {
        rho: rho0.unwrap_or(PAPER_RHO),
        ..model.envelope(guess)
    };
    let n = points.len() as f64;
    let initial_mean = loss_sum(&initial_guess, points, opts.loss) / n;
    let mut z0 = model.search_of(guess);
    let mut scale = model.search_unit(&z0);
    if let Some(rho) = rho0 {
        let w = rho_coordinate(rho);
        z0.push(w);
        scale.push(w.max(0.1));
    }
    let cost = Cost {
        points,
        model,
        search_rho: rho0.is_some(),
        loss: opts.loss,
        penalty: 1e3 * (1.0 + ref_mean),
        evals: Cell::new(0),
        scale: scale.clone(),
    };
    let sd_tol = opts.sd_tolerance * ref_mean.max(f64::MIN_POSITIVE);
    let mut x: Vec<f64> = z0.iter().zip(&scale).map(|(z, s)| z / s).collect();
    let mut f = initial_mean;
    let mut starts = Vec::new();
    let (mut done, mut last_converged, mut improvement) = (false, false, 0.0);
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
        let gain = f - run.cost;
        improvement = gain / f.abs().max(f64::MIN_POSITIVE);
        last_converged = run.converged;
        if run.cost < f {
            x = run.x;
            f = run.cost;
        }
        if k > 0 && run.converged && gain <= opts.restart_tolerance * f + 1e-12 * ref_mean {
            done = true;
            break;
        }
    }
    Ok(Search {
        x,
        cost_scale: scale,
        f,
        starts,
        done,
        last_converged,
        improvement,
        initial_guess,
        start_name,
        evaluations: cost.evals.get(),
    })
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
    let loss_ok = match opts.loss {
        Loss::Distance => true,
        Loss::Asymmetric { inside_weight } => inside_weight > 0.0 && inside_weight <= 1.0,
        Loss::Trimmed { sigmas } => sigmas.is_finite() && sigmas > 0.0,
        Loss::Screened {
            sigmas,
            inside_weight,
        } => sigmas.is_finite() && sigmas > 0.0 && inside_weight > 0.0 && inside_weight <= 1.0,
    };
    let b = &opts.bounds;
    let bounds_ok = b.percentile_margin.is_none_or(|m| (0.0..1.0).contains(&m))
        && b.band_mps > 0.0
        && b.min_band_points >= 1;
    let ok = opts.max_starts >= 1
        && opts.max_iters >= 1
        && opts.sd_tolerance >= 0.0
        && opts.restart_tolerance >= 0.0
        && opts.initial_step > 0.0
        && opts.restart_step > 0.0
        && loss_ok
        && bounds_ok;
    if !ok {
        return Err(Error::model("fit options", format!("invalid: {opts:?}")));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envelope::synth::REFERENCE_ENVELOPE;
    use crate::envelope::synth::{pushed_out_combined, sample_points, SynthOptions};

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
            rho: 1.0,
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
    fn the_verdict_is_one_flag_and_one_message() {
        let pts = sample_points(
            &REFERENCE_ENVELOPE,
            &SynthOptions {
                n: 400,
                noise_sigma: 0.3,
                ..SynthOptions::default()
            },
        );
        let capped = fit(
            &pts,
            &FitOptions {
                max_iters: 5,
                ..FitOptions::default()
            },
        )
        .unwrap();
        assert_eq!(capped.verdict, FitVerdict::IterationCap);
        assert!(!capped.converged && capped.termination.starts_with("NOT converged"));
        // argmin's own reason for the last run still says what the run did.
        assert!(!capped.starts.last().unwrap().termination.is_empty());
        let one = fit(
            &pts,
            &FitOptions {
                max_starts: 1,
                ..FitOptions::default()
            },
        )
        .unwrap();
        assert_eq!(one.verdict, FitVerdict::RestartsStillImproving);
        assert!(!one.converged);
        let full = fit(&pts, &FitOptions::default()).unwrap();
        assert_eq!(full.verdict, FitVerdict::Converged);
        assert!(full.converged && full.termination.starts_with("converged"));
    }

    #[test]
    fn the_bounds_keep_a_falling_cloud_physical() {
        // Points of an envelope that falls with speed (no corner at high speed): the
        // non-decreasing bound holds the fit flat, and says so.
        let falling = Envelope {
            c1: -1.5e-3,
            c2: 0.0,
            c3: 14.0,
            r_pos: 0.5,
            r_neg: 0.9,
            rho: 1.0,
        };
        let pts = sample_points(&falling, &SynthOptions::default());
        let free = fit(&pts, &FitOptions::paper()).unwrap();
        let bounded = fit_given(&pts, SpeedKind::Quadratic);
        let e = bounded.envelope;
        let (lo, hi) = (bounded.v_min, bounded.v_max);
        assert!(free.envelope.a_lat_max(hi) < 0.8 * free.envelope.a_lat_max(lo));
        assert!(e.a_lat_max(hi) >= e.a_lat_max(lo) * (1.0 - 1e-9), "{e:?}");
        assert!(
            bounded
                .active_bounds
                .iter()
                .any(|b| b.contains("non-decreasing")),
            "{:?}",
            bounded.active_bounds
        );
    }

    /// The held-out choice on noisy points of three envelopes whose truth is constant,
    /// linear and quadratic in speed: the constant is found with exactly c1 = c2 = 0, the
    /// others gain from the quadratic by far more than it needs, and a_lat,max comes
    /// within the accuracy reached.
    #[test]
    fn held_out_loss_finds_the_speed_dependence_of_the_data() {
        let flat = Envelope {
            c1: 0.0,
            c2: 0.0,
            c3: 11.0,
            r_pos: 0.5,
            r_neg: 0.9,
            rho: 1.0,
        };
        let rising = Envelope {
            c2: 0.08,
            c3: 9.0,
            ..flat
        };
        let opts = SynthOptions {
            n: 3000,
            noise_sigma: 0.3,
            seed: 11,
            ..SynthOptions::default()
        };
        for (truth, kind, worst) in [
            (flat, SpeedKind::Constant, 0.017),
            (rising, SpeedKind::Quadratic, 0.015),
            (REFERENCE_ENVELOPE, SpeedKind::Quadratic, 0.013),
        ] {
            let pts = sample_points(&truth, &opts);
            let r = fit(&pts, &FitOptions::default()).unwrap();
            let c = r.speed_choice.as_ref().expect("a held-out choice");
            assert_eq!(c.chosen, kind, "{truth:?}: {c:?}");
            assert_eq!(r.speed_model, kind.name());
            assert_eq!(c.scores.len(), SpeedKind::HELD_OUT.len());
            let e = r.envelope;
            if kind == SpeedKind::Constant {
                assert!(e.c1 == 0.0 && e.c2 == 0.0, "{e:?}");
            } else {
                // The constant misses the trend by far more than the gain the quadratic
                // needs, and than its standard error.
                let s = &c.scores[0];
                let best = c.scores[1].held_out_loss;
                assert!(s.excess > 10.0 * HELD_OUT_MIN_GAIN * best, "{s:?}");
                assert!(s.excess > 3.0 * s.standard_error, "{s:?}");
            }
            // The asymmetric loss puts the boundary out by about 0.4 σ on each axis: reached
            // 1.45 %, 1.31 % and 1.10 % of a_lat,max.
            let (a, _, _) = errors(&e, &truth);
            assert!(a < worst, "{truth:?}: a_lat,max off by {a}");
        }
    }

    #[test]
    fn a_given_speed_model_is_fitted_without_a_choice() {
        let pts = sample_points(&REFERENCE_ENVELOPE, &SynthOptions::default());
        let paper = fit(&pts, &FitOptions::paper()).unwrap();
        assert!(paper.speed_choice.is_none());
        assert_eq!(paper.speed_model, "quadratic");
        let linear = fit_given(&pts, SpeedKind::Linear);
        assert!(linear.speed_choice.is_none() && linear.envelope.c1 == 0.0);
        assert_eq!(linear.speed_model, "linear");
    }

    #[test]
    fn the_traction_the_lap_achieved_floors_r_pos() {
        // The grip-limited points at the limit, but their traction half shrunk to 40 %:
        // part-throttle exits, while full throttle (not in the set) put down the car's
        // real traction. The fit alone finds r⁺ near 0.4·0.55; the lap's achieved
        // traction per band holds r⁺·a_lat,max at 90 % of it.
        let pts: Vec<GlPoint> = sample_points(&REFERENCE_ENVELOPE, &SynthOptions::default())
            .into_iter()
            .map(|p| GlPoint {
                a_p: if p.a_p > 0.0 { 0.4 * p.a_p } else { p.a_p },
                ..p
            })
            .collect();
        let alone = fit_given(&pts, SpeedKind::Quadratic).envelope;
        assert!(alone.r_pos < 0.3, "{alone:?}");
        let achieved: Vec<(f64, f64)> = [30.0, 50.0, 70.0]
            .iter()
            .map(|&v| {
                (
                    v,
                    REFERENCE_ENVELOPE.r_pos * REFERENCE_ENVELOPE.a_lat_max(v),
                )
            })
            .collect();
        let mut opts = FitOptions {
            speed_model: Some(SpeedKind::Quadratic),
            ..FitOptions::default()
        };
        opts.bounds.achieved_traction = achieved.clone();
        let r = fit(&pts, &opts).unwrap();
        for &(v, t) in &achieved {
            let pull = r.envelope.r_pos * r.envelope.a_lat_max(v);
            assert!(pull >= 0.9 * t * (1.0 - 1e-6), "{v}: {pull} < 0.9·{t}");
        }
        assert!(
            r.active_bounds
                .iter()
                .any(|b| b.starts_with("traction floor")),
            "{:?}",
            r.active_bounds
        );
        // Without the physical bounds (the paper's Problem 2) the floors do nothing.
        let mut paper = FitOptions::paper();
        paper.bounds.achieved_traction = achieved;
        assert_eq!(
            fit(&pts, &paper).unwrap().envelope,
            fit(&pts, &FitOptions::paper()).unwrap().envelope
        );
    }

    /// The largest 95th percentile of a 10 m/s band's normalised radius (bands of ≥ 50
    /// points, as the fit's floors count them).
    fn worst_band_radius(env: &Envelope, pts: &[GlPoint]) -> f64 {
        crate::envelope::check::band_points(pts, 10.0, 50)
            .iter()
            .map(|(_, b)| {
                let r = b
                    .iter()
                    .map(|p| crate::envelope::distance::normalised_radius(env, p));
                crate::numeric::stats::quantile(r, 0.95).unwrap()
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn the_combined_floor_holds_points_that_corner_and_drive_at_once() {
        // Points at the reference envelope's half-ellipses, but one in four of those
        // between 30° and 60° around them (a twelfth of all) 25 % farther out: a car
        // whose combined limit is larger than the half-ellipses through its pure limits.
        // The default fit keeps the pure limits and leaves those outside; the combined
        // floor holds each band's 95th percentile at 1/(1 − 0.1).
        let env = REFERENCE_ENVELOPE;
        let pts = pushed_out_combined(
            &env,
            &sample_points(&env, &SynthOptions::default()),
            4,
            1.25,
        );
        let plain = fit_given(&pts, SpeedKind::Quadratic);
        let before = worst_band_radius(&plain.envelope, &pts);
        assert!(before > 1.15, "{before}");
        assert!(!plain
            .active_bounds
            .iter()
            .any(|b| b.starts_with("combined")));
        let mut opts = FitOptions {
            speed_model: Some(SpeedKind::Quadratic),
            ..FitOptions::default()
        };
        opts.bounds.combined = true;
        let r = fit(&pts, &opts).unwrap();
        let after = worst_band_radius(&r.envelope, &pts);
        assert!(after <= (1.0 / 0.9) * (1.0 + 1e-9), "{after}");
        assert!(after > 1.10, "the floor binds, not more: {after}");
        assert!(
            r.active_bounds
                .iter()
                .any(|b| b.starts_with("combined floor")),
            "{:?}",
            r.active_bounds
        );
        // On points at the paper's half-ellipses with noise the floor does not bind: the
        // same envelope as without it, to the search's tolerance (9e-9 reached: trial
        // points the floor rejects change the simplex's path, not its optimum).
        let noisy = sample_points(
            &env,
            &SynthOptions {
                noise_sigma: 0.3,
                ..SynthOptions::default()
            },
        );
        let plain = fit_given(&noisy, SpeedKind::Quadratic).envelope;
        let with = fit(&noisy, &opts).unwrap();
        assert!(!with.active_bounds.iter().any(|b| b.starts_with("combined")));
        for (a, b) in [
            (with.envelope.a_lat_max(20.0), plain.a_lat_max(20.0)),
            (with.envelope.a_lat_max(85.0), plain.a_lat_max(85.0)),
            (with.envelope.r_pos, plain.r_pos),
            (with.envelope.r_neg, plain.r_neg),
        ] {
            assert!((a / b - 1.0).abs() < 1e-7, "{a} vs {b}");
        }
    }

    /// The default fit with the speed model given.
    fn fit_given(pts: &[GlPoint], kind: SpeedKind) -> FitReport {
        fit(
            pts,
            &FitOptions {
                speed_model: Some(kind),
                ..FitOptions::default()
            },
        )
        .unwrap()
    }

    /// Worst |A/A_true − 1| over 20–85 m/s and the r± errors of a fit.
    fn errors(env: &Envelope, truth: &Envelope) -> (f64, f64, f64) {
        let a = (20..=85)
            .map(|v| (env.a_lat_max(v as f64) / truth.a_lat_max(v as f64) - 1.0).abs())
            .fold(0.0, f64::max);
        (
            a,
            env.r_pos / truth.r_pos - 1.0,
            env.r_neg / truth.r_neg - 1.0,
        )
    }

    /// The point sets of the loss tests: the reference envelope sampled at the limit with
    /// 0.4 m/s² of noise, and the same with a fifth of the points at 50–80 % of the limit.
    fn at_limit_and_inside() -> (Vec<GlPoint>, Vec<GlPoint>) {
        let noisy = SynthOptions {
            n: 4000,
            noise_sigma: 0.4,
            seed: 7,
            ..SynthOptions::default()
        };
        let inside = SynthOptions {
            inside_fraction: 0.2,
            inside_radius: (0.5, 0.8),
            ..noisy.clone()
        };
        (
            sample_points(&REFERENCE_ENVELOPE, &noisy),
            sample_points(&REFERENCE_ENVELOPE, &inside),
        )
    }

    /// The default fit with `loss`.
    fn fit_with(pts: &[GlPoint], loss: Loss) -> FitReport {
        fit(
            pts,
            &FitOptions {
                loss,
                ..FitOptions::default()
            },
        )
        .unwrap()
    }

    const ASYMMETRIC: Loss = Loss::Asymmetric {
        inside_weight: DEFAULT_INSIDE_WEIGHT,
    };

    #[test]
    fn the_trimmed_loss_is_unbiased_at_the_limit_and_ignores_the_driver_inside_it() {
        let truth = REFERENCE_ENVELOPE;
        let (pts, inside) = at_limit_and_inside();
        let asym = ASYMMETRIC;
        let trimmed = Loss::Trimmed {
            sigmas: DEFAULT_TRIM_SIGMAS,
        };
        // At the limit with noise: the asymmetric loss sits out by its share of the noise,
        // the trimmed one goes through the centre and reads the noise.
        let a = errors(&fit_with(&pts, asym).envelope, &truth);
        let t_report = fit_with(&pts, trimmed);
        let t = errors(&t_report.envelope, &truth);
        eprintln!("at the limit: asymmetric {a:?}, trimmed {t:?}");
        // Measured: asymmetric 1.76 % / +0.71 % / −0.16 %, trimmed 0.43 % / +0.07 % / −0.11 %.
        assert!(a.0 > 0.015, "asymmetric: {a:?}");
        assert!(
            t.0 < 0.006 && t.1.abs() < 0.002 && t.2.abs() < 0.002,
            "trimmed: {t:?}"
        );
        let tr = t_report.trim.expect("a trim report");
        assert!((tr.noise_mps2 / 0.4 - 1.0).abs() < 0.15, "{tr:?}");
        assert!(tr.kept as f64 > 0.98 * pts.len() as f64, "{tr:?}");
        // A fifth of the points driven at 50–80 % of the limit: left out, the fit holds.
        let t_report = fit_with(&inside, trimmed);
        let t = errors(&t_report.envelope, &truth);
        eprintln!("a fifth inside: trimmed {t:?}");
        // Measured: 0.32 % / +0.00 % / +0.19 %.
        assert!(
            t.0 < 0.005 && t.1.abs() < 0.002 && t.2.abs() < 0.003,
            "trimmed, inside: {t:?}"
        );
        let tr = t_report.trim.expect("a trim report");
        assert!(tr.kept < inside.len() * 82 / 100, "{tr:?}");
    }

    #[test]
    fn the_screened_loss_is_the_asymmetric_fit_at_the_limit_and_ignores_the_driver_inside_it() {
        let truth = REFERENCE_ENVELOPE;
        let (pts, inside) = at_limit_and_inside();
        let asym = ASYMMETRIC;
        let screened = FitOptions::default().loss;
        assert_eq!(
            screened,
            Loss::Screened {
                sigmas: DEFAULT_SCREEN_SIGMAS,
                inside_weight: DEFAULT_INSIDE_WEIGHT
            }
        );
        let a = errors(&fit_with(&pts, asym).envelope, &truth);
        let s_report = fit_with(&pts, screened);
        let s = errors(&s_report.envelope, &truth);
        eprintln!("at the limit: asymmetric {a:?}, screened {s:?}");
        for (x, y) in [(a.0, s.0), (a.1, s.1), (a.2, s.2)] {
            assert!((x - y).abs() < 1e-3, "asymmetric {a:?} vs screened {s:?}");
        }
        let tr = s_report.trim.expect("a screen report");
        assert!(tr.kept as f64 > 0.995 * pts.len() as f64, "{tr:?}");
        // A fifth of the points driven at 50–80 % of the limit: the asymmetric fit is
        // pulled in, the screened one leaves them out and keeps its at-the-limit error.
        let ai = errors(&fit_with(&inside, asym).envelope, &truth);
        let s_report = fit_with(&inside, screened);
        let si = errors(&s_report.envelope, &truth);
        eprintln!("a fifth inside: asymmetric {ai:?}, screened {si:?}");
        assert!((si.0 - s.0).abs() < 0.003, "screened: {s:?} → {si:?}");
        assert!(
            (si.1 - s.1).abs() < 0.003 && (si.2 - s.2).abs() < 0.003,
            "{s:?} → {si:?}"
        );
        let tr = s_report.trim.expect("a screen report");
        assert!(tr.kept < inside.len() * 82 / 100, "{tr:?}");
        // Measured: at the limit 1.77 % / +0.74 % / −0.15 %; a fifth inside 1.54 % /
        // +0.87 % / −0.04 %. (A speed band driven only inside the limit is not recovered:
        // every point above 70 m/s at 75 % of the grip bends a_lat,max 19 % low with
        // either loss, the start fitting them as the limit.)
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

    /// Points on a box ∩ ellipse of ρ = 1.2 (the combined grip 20 % past the half-ellipses
    /// through the pure limits): the held-out choice takes the combined shape and the fit
    /// recovers ρ and the pure limits; points on the paper's half-ellipses keep them.
    #[test]
    fn the_combined_shape_is_chosen_only_where_the_points_reach_past_the_half_ellipses() {
        let synth = SynthOptions {
            n: 3000,
            noise_sigma: 0.15,
            seed: 5,
            ..SynthOptions::default()
        };
        let truth = Envelope {
            rho: 1.2,
            ..REFERENCE_ENVELOPE
        };
        let r = fit(&sample_points(&truth, &synth), &FitOptions::default()).unwrap();
        let c = r.shape_choice.as_ref().expect("a shape choice");
        let (a, rp, rn) = errors(&r.envelope, &truth);
        println!(
            "combined: rho {:.4}, held-out gain {:.3}, folds {:?}; a_lat,max {a:.4}, r+ {rp:.4}, r- {rn:.4}",
            r.envelope.rho, c.held_out_gain, c.folds_rho
        );
        // Reached: gain 0.887, ρ 1.2007, a_lat,max 0.45 %, r⁺ 0.22 %, r⁻ 0.02 %.
        assert!(c.chosen && c.held_out_gain > 0.5, "{c:?}");
        assert!((r.envelope.rho - 1.2).abs() < 0.002, "{}", r.envelope.rho);
        assert!(
            a < 0.006 && rp.abs() < 0.004 && rn.abs() < 0.004,
            "{a} {rp} {rn}"
        );

        let paper = fit(
            &sample_points(&REFERENCE_ENVELOPE, &synth),
            &FitOptions::default(),
        )
        .unwrap();
        let c = paper.shape_choice.as_ref().expect("a shape choice");
        println!(
            "paper: held-out gain {:.4}, folds {:?}",
            c.held_out_gain, c.folds_rho
        );
        // Reached: gain −0.0001, the folds' ρ within 1.0002.
        assert!(!c.chosen && c.held_out_gain.abs() < 0.005, "{c:?}");
        assert!(paper.envelope.is_paper_shape());
        // Asked for, the combined shape on the paper's points finds ρ near 1.
        let forced = fit(
            &sample_points(&REFERENCE_ENVELOPE, &synth),
            &FitOptions {
                shape: ShapeKind::Combined,
                ..FitOptions::default()
            },
        )
        .unwrap();
        println!("forced: rho {:.4}", forced.envelope.rho);
        // Reached: 1.0008.
        assert!(forced.envelope.rho < 1.003, "{}", forced.envelope.rho);
    }
}
