//! The parametrisation Nelder–Mead searches, its admissible set and the data-driven
//! start.
//!
//! Nelder–Mead does not search (c1, c2, c3) directly: those are strongly correlated over
//! a speed range far from v = 0. It searches a_lat,max at three speeds of the data (its
//! lowest, middle and highest), which determine the quadratic exactly and are of one
//! order of magnitude, plus r⁺ and r⁻ (θ = [A_lo, A_mid, A_hi, r⁺, r⁻]); a speed span under
//! [`MIN_SPEED_SPAN`] leaves the quadratic unidentifiable, and a constant a_lat,max is
//! fitted then (θ = [A, r⁺, r⁻]), as it is when [`SpeedKind::Constant`] is asked for. A
//! [`SpeedKind::Linear`] a_lat,max keeps the quadratic's θ with A_mid the mean of A_lo and
//! A_hi, and searches one coordinate fewer.
//!
//! Admissible: r± > 0 and a_lat,max(v) > 0 over the data's speed range, and the
//! [`FitBounds`] asked for — a_lat,max non-decreasing over that range, and in every speed
//! band with enough points a_lat,max and the braking limit r⁻·a_lat,max at least
//! (1 − margin) of the band's own 95th percentiles of |a_lat| and of braking, the traction
//! limit at least (1 − margin) of the lap's achieved traction, the band's 95th percentile
//! of the points' normalised radius at most 1/(1 − margin) (the combined floor: points
//! that corner and drive at once), and c2 ≥ 0
//! (Problem 1's exactness domain, [`crate::envelope::EXACTNESS`]). The
//! violation is graded, so a penalised trial point still tells the simplex which way
//! to go.

use super::{FitBounds, SpeedKind, MIN_SPEED_SPAN};
use crate::envelope::check::{band_points, band_stats, BandStats};
use crate::envelope::distance::normalised_radius;
use crate::envelope::{Envelope, GlPoint, PAPER_RHO};
use crate::numeric::stats::{least_squares, median, quantile};

/// a_lat,max as a quadratic through its values at the data's lowest, middle and highest
/// speed, or a constant; and the floors of the bounds.
pub(super) struct SpeedModel {
    pub v_min: f64,
    pub v_max: f64,
    mid: f64,
    half: f64,
    /// The speed dependence fitted (constant also below [`MIN_SPEED_SPAN`]); a linear
    /// model keeps θ's middle node at the mean of its ends.
    kind: SpeedKind,
    non_decreasing: bool,
    exact: bool,
    /// (speed, a_lat,max floor, braking floor) per band of the bounds.
    floors: Vec<(f64, f64, f64)>,
    /// (speed, traction floor) per band of the lap's achieved traction within the data's
    /// speed range ([`FitBounds::achieved_traction`]).
    traction: Vec<(f64, f64)>,
    /// The points of each band of the combined floor ([`FitBounds::combined`]), with the
    /// band's median speed.
    radius_bands: Vec<(f64, Vec<GlPoint>)>,
    /// The largest 95th percentile of a band's normalised radius, 1/(1 − margin).
    radius_limit: f64,
}

/// The 95th percentile of the normalised radius of `band` under `env` (the same
/// quantile as [`quantile`]: linear between the order statistics), in O(n).
fn radius_q95(env: &Envelope, band: &[GlPoint]) -> f64 {
    let mut r: Vec<f64> = band.iter().map(|p| normalised_radius(env, p)).collect();
    if r.iter().any(|x| !x.is_finite()) {
        return f64::INFINITY;
    }
    let pos = 0.95 * (r.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos - pos.floor());
    let (_, lo, rest) = r.select_nth_unstable_by(i, f64::total_cmp);
    let lo = *lo;
    match rest.iter().copied().min_by(f64::total_cmp) {
        Some(next) if f > 0.0 => lo + f * (next - lo),
        _ => lo,
    }
}

impl SpeedModel {
    pub fn new(points: &[GlPoint], bounds: &FitBounds, kind: SpeedKind) -> Self {
        let v_min = points.iter().map(|p| p.v).fold(f64::INFINITY, f64::min);
        let v_max = points.iter().map(|p| p.v).fold(f64::NEG_INFINITY, f64::max);
        let floors = match bounds.percentile_margin {
            Some(m) => band_stats(points, bounds.band_mps, bounds.min_band_points)
                .iter()
                .map(|b: &BandStats| {
                    (
                        b.v_median_mps,
                        (1.0 - m) * b.a_lat_q95_mps2,
                        (1.0 - m) * b.braking_q95_mps2,
                    )
                })
                .collect(),
            None => Vec::new(),
        };
        let traction = match bounds.percentile_margin {
            Some(m) => bounds
                .achieved_traction
                .iter()
                .filter(|(v, t)| *v >= v_min && *v <= v_max && *t > 0.0)
                .map(|&(v, t)| (v, (1.0 - m) * t))
                .collect(),
            None => Vec::new(),
        };
        let (radius_bands, radius_limit) = match bounds.percentile_margin {
            Some(m) if bounds.combined && m < 1.0 => (
                band_points(points, bounds.band_mps, bounds.min_band_points)
                    .into_iter()
                    .map(|(_, b)| (median(b.iter().map(|p| p.v)).unwrap_or(0.0), b))
                    .collect(),
                1.0 / (1.0 - m),
            ),
            _ => (Vec::new(), f64::INFINITY),
        };
        let kind = if v_max - v_min < MIN_SPEED_SPAN {
            SpeedKind::Constant
        } else {
            kind
        };
        SpeedModel {
            v_min,
            v_max,
            mid: 0.5 * (v_min + v_max),
            half: 0.5 * (v_max - v_min),
            kind,
            non_decreasing: bounds.non_decreasing,
            exact: bounds.exact,
            floors,
            traction,
            radius_bands,
            radius_limit,
        }
    }

    /// The speed dependence fitted.
    pub fn kind(&self) -> SpeedKind {
        self.kind
    }

    /// θ = [A, r⁺, r⁻].
    pub fn is_constant(&self) -> bool {
        self.kind == SpeedKind::Constant
    }

    fn is_linear(&self) -> bool {
        self.kind == SpeedKind::Linear
    }

    /// θ moved into this model's family: a linear model's middle node to the mean of its
    /// ends (the other models are unchanged).
    pub fn project(&self, th: &[f64]) -> Vec<f64> {
        let mut out = th.to_vec();
        if self.is_linear() {
            out[1] = 0.5 * (th[0] + th[2]);
        }
        out
    }

    /// Normalised speed u ∈ [−1, 1] over the data.
    pub fn u(&self, v: f64) -> f64 {
        (v - self.mid) / self.half
    }

    pub fn envelope(&self, th: &[f64]) -> Envelope {
        if self.is_constant() {
            return Envelope {
                c1: 0.0,
                c2: 0.0,
                c3: th[0],
                r_pos: th[1],
                r_neg: th[2],
                rho: PAPER_RHO,
            };
        }
        // A(u) = α u² + β u + γ through (−1, A_lo), (0, A_mid), (1, A_hi), u = (v − m)/h.
        let (alpha, beta) = quad(th);
        let (m, h) = (self.mid, self.half);
        Envelope {
            c1: alpha / (h * h),
            c2: -2.0 * alpha * m / (h * h) + beta / h,
            c3: alpha * m * m / (h * h) - beta * m / h + th[1],
            r_pos: th[3],
            r_neg: th[4],
            rho: PAPER_RHO,
        }
    }

    pub fn theta(&self, env: &Envelope) -> Vec<f64> {
        if self.is_constant() {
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

    /// The search coordinates of θ. With the non-decreasing bound the quadratic is
    /// searched as (A_mid, σ_lo, σ_hi) with the slopes dA/du = σ² at u = −1 and u = 1, so
    /// that bound holds by construction instead of as a wall the simplex runs into.
    /// Needs θ non-decreasing (as every admissible θ is).
    /// A linear model searches (A_lo, A_hi), or with that bound (A_mid, σ) with the slope
    /// dA/du = σ².
    pub fn search_of(&self, th: &[f64]) -> Vec<f64> {
        if self.is_constant() {
            return th.to_vec();
        }
        if self.is_linear() {
            let (lo, hi) = (th[0], th[2]);
            return if self.non_decreasing {
                vec![
                    0.5 * (lo + hi),
                    (0.5 * (hi - lo)).max(0.0).sqrt(),
                    th[3],
                    th[4],
                ]
            } else {
                vec![lo, hi, th[3], th[4]]
            };
        }
        if !self.non_decreasing {
            return th.to_vec();
        }
        let (alpha, beta) = quad(th);
        let (s_lo, s_hi) = (beta - 2.0 * alpha, beta + 2.0 * alpha);
        vec![
            th[1],
            s_lo.max(0.0).sqrt(),
            s_hi.max(0.0).sqrt(),
            th[3],
            th[4],
        ]
    }

    /// θ of search coordinates (see [`SpeedModel::search_of`]).
    pub fn theta_of_search(&self, z: &[f64]) -> Vec<f64> {
        if self.is_constant() {
            return z.to_vec();
        }
        if self.is_linear() {
            return if self.non_decreasing {
                let s = z[1] * z[1];
                vec![z[0] - s, z[0], z[0] + s, z[2], z[3]]
            } else {
                vec![z[0], 0.5 * (z[0] + z[1]), z[1], z[2], z[3]]
            };
        }
        if !self.non_decreasing {
            return z.to_vec();
        }
        let (s_lo, s_hi) = (z[1] * z[1], z[2] * z[2]);
        let beta = 0.5 * (s_lo + s_hi);
        let alpha = 0.25 * (s_hi - s_lo);
        vec![z[0] - beta + alpha, z[0], z[0] + beta + alpha, z[3], z[4]]
    }

    /// The unit of each search coordinate: its start value, or for a slope coordinate
    /// that starts at zero the slope of 5 % of a_lat,max per half speed range.
    pub fn search_unit(&self, z0: &[f64]) -> Vec<f64> {
        let slope_unit = (0.05 * z0[0].abs()).sqrt();
        z0.iter()
            .enumerate()
            .map(|(j, z)| {
                let slope = self.non_decreasing
                    && !self.is_constant()
                    && (j == 1 || (j == 2 && !self.is_linear()));
                if slope {
                    z.abs().max(slope_unit).max(f64::MIN_POSITIVE)
                } else {
                    *z
                }
            })
            .collect()
    }

    /// Smallest a_lat,max over the data's speed range.
    pub fn min_a_lat(&self, th: &[f64]) -> f64 {
        if self.is_constant() {
            return th[0];
        }
        let (alpha, beta) = quad(th);
        let mut m = th[0].min(th[2]);
        if alpha > 0.0 {
            let u = -beta / (2.0 * alpha);
            if u.abs() < 1.0 {
                m = m.min(th[1] - beta * beta / (4.0 * alpha));
            }
        }
        m
    }

    /// How far θ is from admissible (0 when it is).
    pub fn violation(&self, th: &[f64]) -> f64 {
        let n = th.len();
        let (rp, rn) = (th[n - 2], th[n - 1]);
        let a = self.min_a_lat(th);
        let mut v = 0.0;
        for x in [rp, rn, a] {
            if x <= 0.0 {
                v += 1.0 - x;
            }
        }
        if self.non_decreasing && !self.is_constant() {
            // A'(u) = 2αu + β is linear in u: non-negative at both ends is enough.
            let (alpha, beta) = quad(th);
            let scale = th[1].abs().max(1e-9);
            v += ((2.0 * alpha - beta).max(0.0) + (-2.0 * alpha - beta).max(0.0)) / scale;
        }
        if self.exact && !self.is_constant() {
            // c2 ≥ 0, graded in a_lat,max units at the middle speed.
            let c2 = self.envelope(th).c2;
            if c2 < 0.0 {
                v += -c2 * self.mid.max(1.0) / th[1].abs().max(1e-9);
            }
        }
        if !self.floors.is_empty() && a > 0.0 {
            let env = self.envelope(th);
            for &(speed, a_floor, b_floor) in &self.floors {
                let am = env.a_lat_max(speed);
                if am < a_floor {
                    v += (a_floor - am) / a_floor;
                }
                let brake = rn * am;
                if b_floor > 0.0 && brake < b_floor {
                    v += (b_floor - brake) / b_floor;
                }
            }
        }
        if !self.traction.is_empty() && a > 0.0 {
            let env = self.envelope(th);
            let rp = th[th.len() - 2];
            for &(speed, t_floor) in &self.traction {
                let pull = rp * env.a_lat_max(speed);
                if pull < t_floor {
                    v += (t_floor - pull) / t_floor;
                }
            }
        }
        if !self.radius_bands.is_empty() && a > 0.0 {
            let env = self.envelope(th);
            for (_, band) in &self.radius_bands {
                let q = radius_q95(&env, band);
                if q > self.radius_limit {
                    v += ((q - self.radius_limit) / self.radius_limit).min(1e6);
                }
            }
        }
        v
    }

    /// The largest ratio of a band's 95th-percentile normalised radius to the combined
    /// floor's limit (≤ 1 where that floor holds).
    fn radius_excess(&self, th: &[f64]) -> f64 {
        let env = self.envelope(th);
        self.radius_bands
            .iter()
            .map(|(_, b)| radius_q95(&env, b) / self.radius_limit)
            .fold(0.0, f64::max)
    }

    /// θ with a_lat,max scaled up so that every band meets the combined floor (the radius
    /// of every point falls by the same factor; the other floors only get easier).
    fn combined_repair(&self, th: &[f64]) -> Vec<f64> {
        let k = self.radius_excess(th);
        let mut out = th.to_vec();
        if k > 1.0 && k.is_finite() {
            let n = out.len();
            for a in &mut out[..n - 2] {
                *a *= k * (1.0 + 1e-9);
            }
        }
        out
    }

    /// The bounds that hold θ (within 0.1 % of binding), in words.
    pub fn active(&self, th: &[f64]) -> Vec<String> {
        let mut out = Vec::new();
        if self.non_decreasing && !self.is_constant() {
            let (alpha, beta) = quad(th);
            let tol = 1e-3 * th[1].abs();
            for (end, slope, v) in [
                ("lowest", beta - 2.0 * alpha, self.v_min),
                ("highest", beta + 2.0 * alpha, self.v_max),
            ] {
                if slope <= tol {
                    out.push(format!(
                        "a_lat,max non-decreasing: flat at the {end} speed ({v:.1} m/s)"
                    ));
                }
            }
        }
        let env = self.envelope(th);
        if self.exact
            && !self.is_constant()
            && env.c2 <= 1e-6 * env.c3.abs().max(1.0) / self.mid.max(1.0)
        {
            out.push("c2 ≥ 0 (Problem 1's SOCP exact): c2 = 0".to_string());
        }
        let rn = th[th.len() - 1];
        for &(speed, a_floor, b_floor) in &self.floors {
            let am = env.a_lat_max(speed);
            if am <= a_floor * 1.001 {
                out.push(format!(
                    "a_lat,max floor {a_floor:.2} m/s² at {speed:.1} m/s"
                ));
            }
            if b_floor > 0.0 && rn * am <= b_floor * 1.001 {
                out.push(format!("braking floor {b_floor:.2} m/s² at {speed:.1} m/s"));
            }
        }
        let rp = th[th.len() - 2];
        for &(speed, t_floor) in &self.traction {
            if rp * env.a_lat_max(speed) <= t_floor * 1.001 {
                out.push(format!(
                    "traction floor {t_floor:.2} m/s² at {speed:.1} m/s (the lap's own)"
                ));
            }
        }
        for (speed, band) in &self.radius_bands {
            if radius_q95(&env, band) >= self.radius_limit * 0.999 {
                out.push(format!(
                    "combined floor: 95th-percentile normalised radius {:.3} at {speed:.1} m/s",
                    self.radius_limit
                ));
            }
        }
        out
    }

    /// r⁺ raised to the traction floors at the envelope of `th`.
    fn traction_r_pos(&self, th: &[f64]) -> f64 {
        let env = self.envelope(th);
        self.traction
            .iter()
            .map(|f| f.1 / env.a_lat_max(f.0).max(f64::MIN_POSITIVE) * (1.0 + 1e-9))
            .fold(th[th.len() - 2], f64::max)
    }

    pub fn admissible(&self, th: &[f64]) -> bool {
        th.iter().all(|x| x.is_finite()) && self.violation(th) == 0.0
    }

    /// The hull start moved into the admissible set with little change: a_lat,max as the
    /// straight line through its end values (non-decreasing), raised by the largest
    /// deficit to the a_lat,max floors, and r⁻ raised to the braking floors. Starting here
    /// rather than from a constant keeps Nelder–Mead near the data (from a constant at the
    /// hull's maximum it can settle in a poor local minimum).
    pub(super) fn repaired_start(&self, th: &[f64]) -> Vec<f64> {
        if self.is_constant() {
            return self.combined_repair(th);
        }
        let lo = th[0];
        let hi = th[2].max(lo);
        let mut out = vec![lo, 0.5 * (lo + hi), hi, th[3], th[4]];
        let env = self.envelope(&out);
        let deficit = self
            .floors
            .iter()
            .map(|f| f.1 - env.a_lat_max(f.0))
            .fold(0.0, f64::max);
        if deficit > 0.0 {
            let up = deficit * (1.0 + 1e-9) + 1e-12;
            for a in &mut out[..3] {
                *a += up;
            }
        }
        let env = self.envelope(&out);
        let rn = self
            .floors
            .iter()
            .map(|f| f.2 / env.a_lat_max(f.0).max(f64::MIN_POSITIVE))
            .fold(out[4], f64::max);
        out[4] = rn * (1.0 + 1e-9);
        out[3] = self.traction_r_pos(&out);
        self.combined_repair(&out)
    }

    /// A constant a_lat,max above every floor and the hull, with r± from `th`, raised to
    /// the braking floors: admissible whenever the floors are finite.
    fn constant_start(&self, th: &[f64], hull_max: f64) -> Vec<f64> {
        let n = th.len();
        let a = self
            .floors
            .iter()
            .map(|f| f.1)
            .fold(hull_max, f64::max)
            .max(f64::MIN_POSITIVE);
        let rn = self
            .floors
            .iter()
            .map(|f| f.2 / a)
            .fold(th[n - 1], f64::max);
        let mut out = vec![a; n - 2];
        out.push(th[n - 2]);
        out.push(rn * (1.0 + 1e-9));
        out[n - 2] = self.traction_r_pos(&out);
        self.combined_repair(&out)
    }
}

/// (α, β) of A(u) = α u² + β u + A_mid through the three nodes of θ.
fn quad(th: &[f64]) -> (f64, f64) {
    let (lo, mid, hi) = (th[0], th[1], th[2]);
    (0.5 * (hi + lo) - mid, 0.5 * (hi - lo))
}

/// Data-driven start: per speed bin the sample of largest |a_lat| (the outer hull), a
/// least-squares quadratic through those, and r± as an outer quantile of
/// a_p / a_lat,max(v) over each half. Moved to a constant start when that breaks a bound.
pub(super) fn initial_guess(points: &[GlPoint], model: &SpeedModel) -> Vec<f64> {
    let hull_max = points.iter().map(|p| p.a_lat.abs()).fold(0.0, f64::max);
    let floor = 0.2 * hull_max;
    let a_nodes: Vec<f64> = if model.is_constant() {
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
        let rows: Vec<Vec<f64>> = hull.iter().map(|(u, _)| vec![u * u, *u, 1.0]).collect();
        let ys: Vec<f64> = hull.iter().map(|(_, a)| *a).collect();
        let q = if hull.len() >= 3 {
            least_squares(&rows, &ys, None)
        } else {
            None
        };
        match q {
            Some(c) => {
                let at = |u: f64| (c[0] * u * u + c[1] * u + c[2]).max(floor);
                vec![at(-1.0), at(0.0), at(1.0)]
            }
            None => vec![hull_max; 3],
        }
    };
    let mut th = a_nodes;
    th.push(0.0);
    th.push(0.0);
    let mut th = model.project(&th);
    let base = model.envelope(&th);
    let ratio = |upper: bool| {
        let r = points
            .iter()
            .filter(|p| (p.a_p >= 0.0) == upper)
            .map(|p| p.a_p.abs() / base.a_lat_max(p.v).max(floor));
        quantile(r, 0.99).unwrap_or(0.0).max(0.05)
    };
    let n = th.len();
    th[n - 2] = ratio(true);
    th[n - 1] = ratio(false);
    if !model.admissible(&th) {
        th = model.repaired_start(&th);
    }
    if !model.admissible(&th) {
        th = model.constant_start(&th, hull_max);
    }
    th
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envelope::synth::{sample_points, SynthOptions, REFERENCE_ENVELOPE};

    fn free() -> FitBounds {
        FitBounds::none()
    }

    #[test]
    fn speed_model_round_trips_the_quadratic() {
        let pts = sample_points(&REFERENCE_ENVELOPE, &SynthOptions::default());
        let m = SpeedModel::new(&pts, &free(), SpeedKind::Quadratic);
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
        let m = SpeedModel::new(&pts, &free(), SpeedKind::Quadratic);
        // Values 4, 0.5, 4 at u = −1, 0, 1: the minimum is the middle node.
        assert!((m.min_a_lat(&[4.0, 0.5, 4.0, 1.0, 1.0]) - 0.5).abs() < 1e-12);
        // Values 4, −0.1 (dip), 3: inadmissible.
        assert!(!m.admissible(&[4.0, -0.1, 3.0, 1.0, 1.0]));
        assert!(!m.admissible(&[4.0, 1.0, 3.0, 0.0, 1.0]));
        // Falling with speed is admissible only without the non-decreasing bound.
        assert!(m.admissible(&[4.0, 3.5, 3.0, 1.0, 1.0]));
        let bounded = SpeedModel::new(
            &pts,
            &FitBounds {
                non_decreasing: true,
                ..free()
            },
            SpeedKind::Quadratic,
        );
        assert!(!bounded.admissible(&[4.0, 3.5, 3.0, 1.0, 1.0]));
        assert!(bounded.admissible(&[3.0, 3.4, 4.0, 1.0, 1.0]));
        // Rising at one end only (a maximum inside the range) is not non-decreasing.
        assert!(!bounded.admissible(&[3.0, 4.0, 3.9, 1.0, 1.0]));
    }

    #[test]
    fn the_band_radius_percentile_is_the_sorted_quantile() {
        let pts = sample_points(
            &REFERENCE_ENVELOPE,
            &SynthOptions {
                n: 237,
                noise_sigma: 0.4,
                ..SynthOptions::default()
            },
        );
        let env = Envelope {
            c3: 11.0,
            ..REFERENCE_ENVELOPE
        };
        for len in [1, 2, 20, 237] {
            let band = &pts[..len];
            let want = quantile(band.iter().map(|p| normalised_radius(&env, p)), 0.95).unwrap();
            assert!(
                (radius_q95(&env, band) - want).abs() <= 1e-12 * want,
                "{len}"
            );
        }
    }

    #[test]
    fn initial_guess_is_near_the_truth() {
        let pts = sample_points(&REFERENCE_ENVELOPE, &SynthOptions::default());
        let m = SpeedModel::new(&pts, &FitBounds::default(), SpeedKind::Quadratic);
        let th = initial_guess(&pts, &m);
        assert!(m.admissible(&th));
        let g = m.envelope(&th);
        for v in [20.0, 50.0, 85.0] {
            let rel = g.a_lat_max(v) / REFERENCE_ENVELOPE.a_lat_max(v) - 1.0;
            assert!(rel.abs() < 0.1, "v={v}: {rel}");
        }
        assert!((g.r_pos / 0.55 - 1.0).abs() < 0.1 && (g.r_neg / 1.05 - 1.0).abs() < 0.1);
    }
}
