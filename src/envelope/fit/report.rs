//! What a Problem 2 fit reports: the envelope, the statistics of the fit, the search's
//! runs, and one convergence verdict ([`FitVerdict`]) that the text report, the JSON and
//! the summary all show (its `converged` flag and its message are made together).

use serde::{Deserialize, Serialize};

use super::{FitBounds, Loss, SpeedKind};
use crate::envelope::Envelope;

/// One Nelder–Mead run of the fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StartReport {
    /// Iterations of this run.
    pub iterations: u64,
    /// Objective evaluations of this run.
    pub evaluations: u64,
    /// The loss summed over the points at the run's best vertex [m/s²].
    pub objective: f64,
    /// argmin's termination reason of this run alone.
    pub termination: String,
}

/// The held-out choice of a_lat,max's speed dependence ([`super::choose_speed_model`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpeedChoice {
    /// The model fitted.
    pub chosen: SpeedKind,
    /// Contiguous stretches of the lap left out in turn.
    pub folds: usize,
    /// The loss the held-out fits minimised and were scored by.
    pub loss: Loss,
    /// Each model's score, the simplest first.
    pub scores: Vec<SpeedScore>,
}

impl SpeedChoice {
    /// Each model's held-out loss per point, its excess over the best and that excess's
    /// standard error: "constant 0.8209 (+0.0005 ± 0.0009), quadratic …" [m/s²].
    pub fn scores_text(&self) -> String {
        self.scores
            .iter()
            .map(|s| {
                format!(
                    "{} {:.4} (+{:.4} ± {:.4})",
                    s.model.name(),
                    s.held_out_loss,
                    s.excess,
                    s.standard_error
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The held-out choice of the envelope's shape ([`super::choose_shape`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShapeChoice {
    /// Whether the combined shape was chosen: its held-out loss lower by more than
    /// [`super::SHAPE_MIN_GAIN`], and its fit moving the boundary by more than
    /// [`super::SHAPE_MIN_SHIFT`] times the points' noise, (ρ − 1)·a_lat,max at the middle
    /// speed > 2·`noise_mps2`.
    pub chosen: bool,
    /// The points' noise about the half-ellipses: the RMS distance of those outside
    /// [m/s²] (0 when the held-out loss alone decided).
    #[serde(default)]
    pub noise_mps2: f64,
    /// (ρ − 1)·a_lat,max at the middle speed of the combined fit [m/s²] (`None`: not
    /// fitted, the held-out loss decided).
    #[serde(default)]
    pub shift_mps2: Option<f64>,
    /// Mean over the stretches of the loss per held-out point of each shape [m/s²].
    pub held_out_loss_half_ellipses: f64,
    pub held_out_loss_combined: f64,
    /// (half-ellipses' − combined's) / half-ellipses' held-out loss.
    pub held_out_gain: f64,
    /// The combined radius fitted without each stretch in turn.
    pub folds_rho: Vec<f64>,
    /// Contiguous stretches of the lap left out in turn.
    pub folds: usize,
    /// The loss the stretches were scored by.
    pub loss: Loss,
}

/// One model's held-out score.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpeedScore {
    pub model: SpeedKind,
    /// Mean over the stretches of the loss per held-out point [m/s²].
    pub held_out_loss: f64,
    /// Mean excess over the best model's, stretch by stretch [m/s²].
    pub excess: f64,
    /// The standard error of that excess [m/s²].
    pub standard_error: f64,
}

/// Whether the search as a whole converged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FitVerdict {
    /// A run converged and the restart after it no longer improved the objective.
    Converged,
    /// The last run stopped at the iteration cap.
    IterationCap,
    /// Every run converged, but the last restart still improved the objective.
    RestartsStillImproving,
}

/// Result of [`super::fit`]: the envelope plus the statistics of the fit and of the search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    /// The identified envelope.
    pub envelope: Envelope,
    /// Σ δ_i at the envelope (the paper's Problem 2 objective) [m/s²].
    pub objective: f64,
    /// The loss minimised, summed over the points (Σ δ_i for the paper's loss) [m/s²].
    pub loss_objective: f64,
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
    /// "constant", "linear" or "quadratic" (constant also when the speed span is below
    /// [`super::MIN_SPEED_SPAN`]).
    pub speed_model: String,
    /// How the speed model was chosen by held-out loss (`None`: it was given, or the
    /// choice could not be made).
    #[serde(default)]
    pub speed_choice: Option<SpeedChoice>,
    /// How the shape was chosen by held-out loss (`None`: the half-ellipses were asked
    /// for, or the choice could not be made).
    #[serde(default)]
    pub shape_choice: Option<ShapeChoice>,
    /// The loss minimised.
    pub loss: Loss,
    /// The bounds the fit kept.
    pub bounds: FitBounds,
    /// The bounds that hold the result (within 0.1 % of binding), in words.
    pub active_bounds: Vec<String>,
    /// Where the search started.
    pub initial_guess: Envelope,
    /// Which start won: "the data-driven guess" or "the fit without bounds".
    pub start: String,
    /// Σ δ_i at the initial guess [m/s²].
    pub initial_objective: f64,
    /// The Nelder–Mead runs of the winning start, in order.
    pub starts: Vec<StartReport>,
    /// Total iterations over all runs.
    pub iterations: u64,
    /// Total objective evaluations over all runs of every start (and the fit without
    /// bounds that gave the second start).
    pub evaluations: u64,
    /// The verdict of the whole search.
    pub verdict: FitVerdict,
    /// The verdict in words (what every report prints).
    pub termination: String,
    /// `verdict` is `Converged`.
    pub converged: bool,
    /// With [`super::Loss::Trimmed`] or [`super::Loss::Screened`]: the noise read from the points and what was left
    /// out as driven inside the limit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trim: Option<TrimReport>,
}

/// What [`super::Loss::Trimmed`] or [`super::Loss::Screened`] left out, and the noise it read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrimReport {
    /// The points' noise about the boundary: the RMS distance of the points outside the
    /// envelope (the outer half of the noise about a boundary through its centre) [m/s²].
    pub noise_mps2: f64,
    /// Points farther inside than `sigmas` × the noise were left out of the last fit.
    pub sigmas: f64,
    /// Points the last fit kept.
    pub kept: usize,
    /// Fits made after the asymmetric start.
    pub rounds: usize,
}

/// The verdict of a search that made `starts` runs, the last of which ended `last`
/// (argmin converged or not) with the relative improvement `improvement` of its restart.
pub(super) fn verdict(
    starts: usize,
    max_starts: usize,
    max_iters: u64,
    last_converged: bool,
    improvement: f64,
    done: bool,
) -> (FitVerdict, String) {
    if done {
        return (
            FitVerdict::Converged,
            format!(
                "converged: run {starts} of at most {max_starts} lowered the objective by {improvement:.1e} (relative), below the restart tolerance"
            ),
        );
    }
    if !last_converged {
        return (
            FitVerdict::IterationCap,
            format!("NOT converged: run {starts} stopped at the iteration cap ({max_iters})"),
        );
    }
    (
        FitVerdict::RestartsStillImproving,
        format!(
            "NOT converged: after {starts} runs the last restart still lowered the objective by {improvement:.1e} (relative)"
        ),
    )
}
