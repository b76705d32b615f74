//! Does an envelope describe its data? Per speed band of the grip-limited points: the
//! share of points outside the envelope (and well outside it), how far the points reach
//! towards it (95th percentile of the normalised radius, the gauge of the envelope's
//! shape), a_lat,max against the band's
//! 95th-percentile |a_lat|, and the braking limit r⁻·a_lat,max against the band's
//! 95th-percentile braking (−a_p), both at the band's median speed. A band that misses
//! by more than the tolerance gets a warning with the numbers and the likely reason —
//! whether the envelope is fitted or read from a file. So does a band whose points reach
//! past 1 + the tolerance in normalised radius (95th percentile), with each axis alone:
//! where neither axis is past it, the points combine cornering with drive or braking
//! beyond the half-ellipses. An a_lat,max above a band's
//! |a_lat| is only a warning where the band's points do not reach the envelope in any
//! direction, or where they hardly corner (then a_lat,max is extrapolated there). The
//! same band statistics give the fit its percentile floors.

use serde::Serialize;

use super::distance::normalised_radius;
use super::{Envelope, GlPoint};
use crate::numeric::stats::{median, quantile};

/// A band where fewer than this share of the points corner (|a_lat| ≥ |a_p|) does not
/// show the lateral limit: an envelope above its |a_lat| is extrapolated there.
pub const MIN_CORNERING_SHARE: f64 = 0.2;

/// Fewest braking points (a_p < 0) of a band with a braking percentile.
pub const MIN_BRAKING_POINTS: usize = 10;

/// One speed band of grip-limited points.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BandStats {
    pub v_lo_mps: f64,
    pub v_hi_mps: f64,
    pub points: usize,
    pub v_median_mps: f64,
    /// 95th percentile of |a_lat| [m/s²].
    pub a_lat_q95_mps2: f64,
    /// 95th percentile of −a_p over the braking points (0 with too few) [m/s²].
    pub braking_q95_mps2: f64,
    pub braking_points: usize,
    /// Points that corner harder than they brake or drive (|a_lat| ≥ |a_p|): the ones
    /// that can show the lateral limit.
    pub cornering_points: usize,
}

/// The points grouped in fixed bands of `band_mps` (from v = 0), each band with its index
/// k (speeds k·band_mps to (k + 1)·band_mps), only the bands holding at least
/// `min_points`.
pub fn band_points(
    points: &[GlPoint],
    band_mps: f64,
    min_points: usize,
) -> Vec<(usize, Vec<GlPoint>)> {
    let nb = points
        .iter()
        .map(|p| (p.v / band_mps) as usize + 1)
        .max()
        .unwrap_or(0);
    let mut bands: Vec<Vec<GlPoint>> = vec![Vec::new(); nb];
    for p in points {
        bands[(p.v / band_mps) as usize].push(*p);
    }
    bands
        .into_iter()
        .enumerate()
        .filter(|(_, b)| b.len() >= min_points.max(1))
        .collect()
}

/// The points in fixed bands of `band_mps` (from v = 0) holding at least `min_points`.
pub fn band_stats(points: &[GlPoint], band_mps: f64, min_points: usize) -> Vec<BandStats> {
    band_points(points, band_mps, min_points)
        .iter()
        .map(|(k, b)| {
            let braking: Vec<f64> = b.iter().filter(|p| p.a_p < 0.0).map(|p| -p.a_p).collect();
            BandStats {
                v_lo_mps: *k as f64 * band_mps,
                v_hi_mps: (k + 1) as f64 * band_mps,
                points: b.len(),
                v_median_mps: median(b.iter().map(|p| p.v)).unwrap_or(0.0),
                a_lat_q95_mps2: quantile(b.iter().map(|p| p.a_lat.abs()), 0.95).unwrap_or(0.0),
                braking_q95_mps2: if braking.len() >= MIN_BRAKING_POINTS {
                    quantile(braking.iter().copied(), 0.95).unwrap_or(0.0)
                } else {
                    0.0
                },
                braking_points: braking.len(),
                cornering_points: b.iter().filter(|p| p.a_lat.abs() >= p.a_p.abs()).count(),
            }
        })
        .collect()
}

/// (median speed, 95th percentile of a_p) of the speed bands (`band_mps` wide, at least
/// `min_points` nodes) of a lap's nodes at speeds `v` with propulsive accelerations
/// `a_p`, every node counted (full throttle too): the traction the car achieved
/// ([`crate::envelope::FitBounds::achieved_traction`]). Bands whose percentile is not
/// positive (a band the car only brakes in) are left out.
pub fn traction_bands(v: &[f64], a_p: &[f64], band_mps: f64, min_points: usize) -> Vec<(f64, f64)> {
    let mut bands: std::collections::BTreeMap<usize, Vec<(f64, f64)>> = Default::default();
    for (&vi, &ai) in v.iter().zip(a_p) {
        if vi.is_finite() && ai.is_finite() && vi > 0.0 && band_mps > 0.0 {
            bands
                .entry((vi / band_mps) as usize)
                .or_default()
                .push((vi, ai));
        }
    }
    bands
        .values()
        .filter(|b| b.len() >= min_points.max(1))
        .filter_map(|b| {
            let q = quantile(b.iter().map(|p| p.1), 0.95)?;
            let vm = median(b.iter().map(|p| p.0))?;
            (q > 0.0).then_some((vm, q))
        })
        .collect()
}

/// Tolerances of the check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckOptions {
    /// Width of the speed bands [m/s].
    pub band_mps: f64,
    /// Fewest points of a band that is checked.
    pub min_points: usize,
    /// a_lat,max / q95|a_lat| outside 1 ± this warns.
    pub lateral_tolerance: f64,
    /// A braking limit below this share of the band's q95 braking warns.
    pub min_braking_ratio: f64,
    /// A point this far outside (normalised radius above 1 + this) is well outside.
    pub outside_margin: f64,
    /// More than this share of a band's points well outside the envelope warns.
    pub max_outside_share: f64,
}

impl Default for CheckOptions {
    fn default() -> Self {
        CheckOptions {
            band_mps: 10.0,
            min_points: 50,
            lateral_tolerance: 0.15,
            min_braking_ratio: 0.7,
            outside_margin: 0.1,
            max_outside_share: 0.2,
        }
    }
}

/// One checked band.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BandCheck {
    #[serde(flatten)]
    pub stats: BandStats,
    /// Share of the band's points outside the envelope.
    pub outside_share: f64,
    /// Share of the band's points more than `outside_margin` outside it.
    pub well_outside_share: f64,
    /// 95th percentile of the points' normalised radius (1 = on the envelope): how far
    /// the band's data reach towards the envelope in any direction.
    pub radius_q95: f64,
    /// a_lat,max at the band's median speed [m/s²].
    pub a_lat_max_mps2: f64,
    /// a_lat,max / q95|a_lat|.
    pub lateral_ratio: f64,
    /// r⁻·a_lat,max at the band's median speed [m/s²].
    pub braking_limit_mps2: f64,
    /// braking limit / q95 braking (None without a braking percentile).
    pub braking_ratio: Option<f64>,
}

/// The check of an envelope against its points.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnvelopeCheck {
    pub options: CheckOptions,
    pub bands: Vec<BandCheck>,
    /// One line per band and criterion missed, with the numbers.
    pub warnings: Vec<String>,
}

impl EnvelopeCheck {
    /// Every checked band within the tolerances.
    pub fn describes_data(&self) -> bool {
        self.warnings.is_empty()
    }
}

/// Checks `env` against the grip-limited `points` band by band.
pub fn check_envelope(env: &Envelope, points: &[GlPoint], opts: &CheckOptions) -> EnvelopeCheck {
    let stats = band_stats(points, opts.band_mps, opts.min_points);
    let mut warnings = Vec::new();
    let bands = stats
        .into_iter()
        .map(|s| {
            let inside_band = |p: &&GlPoint| p.v >= s.v_lo_mps && p.v < s.v_hi_mps;
            let rho: Vec<f64> = points
                .iter()
                .filter(inside_band)
                .map(|p| normalised_radius(env, p))
                .collect();
            let outside = rho.iter().filter(|r| **r > 1.0).count();
            let radius_q95 = quantile(rho.iter().copied(), 0.95).unwrap_or(0.0);
            let well_outside = rho.iter().filter(|r| **r > 1.0 + opts.outside_margin).count();
            let a = env.a_lat_max(s.v_median_mps);
            let brake = env.r_neg * a;
            let lateral_ratio = a / s.a_lat_q95_mps2;
            let braking_ratio = (s.braking_q95_mps2 > 0.0).then(|| brake / s.braking_q95_mps2);
            let outside_share = outside as f64 / s.points as f64;
            let well_outside_share = well_outside as f64 / s.points as f64;
            let band = format!(
                "{:.0}–{:.0} m/s ({} points)",
                s.v_lo_mps, s.v_hi_mps, s.points
            );
            let cornering = s.cornering_points as f64 / s.points as f64;
            let why = if lateral_ratio < 1.0 - opts.lateral_tolerance {
                Some("the data corner beyond the envelope".to_string())
            } else if lateral_ratio <= 1.0 + opts.lateral_tolerance {
                None
            } else if cornering < MIN_CORNERING_SHARE {
                Some(format!(
                    "only {} of the band's points corner harder than they brake or drive: the lap does not corner at the limit at this speed, a_lat,max is extrapolated there",
                    s.cornering_points
                ))
            } else if radius_q95 < 1.0 - opts.lateral_tolerance {
                Some(format!(
                    "the band's points reach only {radius_q95:.2} of the envelope in any direction (95th percentile): the envelope is larger than this speed's data"
                ))
            } else {
                // Points reach the envelope combining cornering with braking or drive.
                None
            };
            if let Some(why) = why {
                warnings.push(format!(
                    "envelope at {band}: a_lat,max = {a:.2} m/s² is {lateral_ratio:.2} × the band's 95th-percentile |a_lat| {:.2} m/s² ({why})",
                    s.a_lat_q95_mps2
                ));
            }
            if let Some(r) = braking_ratio.filter(|r| *r < opts.min_braking_ratio) {
                warnings.push(format!(
                    "envelope at {band}: braking limit r⁻·a_lat,max = {brake:.2} m/s² is {r:.2} × the band's 95th-percentile braking {:.2} m/s²",
                    s.braking_q95_mps2
                ));
            }
            if well_outside_share > opts.max_outside_share {
                warnings.push(format!(
                    "envelope at {band}: {:.0} % of the grip-limited points lie more than {:.0} % outside it",
                    100.0 * well_outside_share,
                    100.0 * opts.outside_margin
                ));
            } else if radius_q95 > 1.0 + opts.lateral_tolerance {
                // Each axis alone against its limit: |a_lat|/A and |a_p|/(r·A).
                let band_points = || points.iter().filter(inside_band);
                let lateral = quantile(band_points().map(|p| (p.a_lat / env.a_lat_max(p.v)).abs()), 0.95)
                    .unwrap_or(0.0);
                let longitudinal = quantile(
                    band_points().map(|p| {
                        let r = if p.a_p >= 0.0 { env.r_pos } else { env.r_neg };
                        (p.a_p / (r * env.a_lat_max(p.v))).abs()
                    }),
                    0.95,
                )
                .unwrap_or(0.0);
                let limit = 1.0 + opts.lateral_tolerance;
                let why = if lateral <= limit && longitudinal <= limit && env.is_paper_shape() {
                    "the points combine cornering with drive or braking beyond the half-ellipses through the envelope's pure limits; `--fit-shape combined` fits the shape that holds them, `--fit-bounds combined` holds them by raising those limits".to_string()
                } else if lateral <= limit && longitudinal <= limit {
                    format!("the points combine cornering with drive or braking beyond the combined radius ρ = {:.3}", env.rho)
                } else if longitudinal > limit {
                    "the points drive or brake beyond r±·a_lat,max".to_string()
                } else {
                    "the points corner beyond a_lat,max".to_string()
                };
                warnings.push(format!(
                    "envelope at {band}: the 95th percentile of the grip-limited points' normalised radius (the gauge of the envelope's shape) is {radius_q95:.2} (each axis alone: |a_lat|/a_lat,max {lateral:.2}, |a_p|/(r±·a_lat,max) {longitudinal:.2}): {why}"
                ));
            }
            BandCheck {
                stats: s,
                outside_share,
                well_outside_share,
                radius_q95,
                a_lat_max_mps2: a,
                lateral_ratio,
                braking_limit_mps2: brake,
                braking_ratio,
            }
        })
        .collect();
    EnvelopeCheck {
        options: opts.clone(),
        bands,
        warnings,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envelope::synth::{
        pushed_out_combined, sample_points, SynthOptions, REFERENCE_ENVELOPE,
    };

    #[test]
    fn points_that_combine_beyond_the_half_ellipses_are_named() {
        // One in three of the points between 30° and 60° around the half-ellipses 30 %
        // farther out: each axis alone stays at the envelope, the radius does not.
        let env = REFERENCE_ENVELOPE;
        let pts = pushed_out_combined(&env, &sample_points(&env, &SynthOptions::default()), 3, 1.3);
        let c = check_envelope(&env, &pts, &CheckOptions::default());
        assert!(c.bands.iter().any(|b| b.radius_q95 > 1.15), "{:?}", c.bands);
        let named: Vec<&String> = c
            .warnings
            .iter()
            .filter(|w| w.contains("combine cornering with drive or braking"))
            .collect();
        assert!(!named.is_empty(), "{:?}", c.warnings);
        assert!(named.iter().all(|w| w.contains("--fit-bounds combined")));
        assert!(!c.warnings.iter().any(|w| w.contains("outside it")));
    }

    #[test]
    fn the_true_envelope_describes_its_points_and_a_shrunk_one_does_not() {
        let pts = sample_points(&REFERENCE_ENVELOPE, &SynthOptions::default());
        let c = check_envelope(&REFERENCE_ENVELOPE, &pts, &CheckOptions::default());
        assert!(!c.bands.is_empty());
        assert!(c.describes_data(), "{:?}", c.warnings);
        for b in &c.bands {
            assert!((b.lateral_ratio - 1.0).abs() < 0.1, "{b:?}");
            assert!(b.well_outside_share < 0.01, "{b:?}");
        }
        let small = REFERENCE_ENVELOPE.scaled(0.7);
        let c = check_envelope(&small, &pts, &CheckOptions::default());
        assert!(!c.describes_data());
        assert!(
            c.warnings.iter().any(|w| w.contains("outside it")),
            "{:?}",
            c.warnings
        );
        assert!(c.warnings.iter().any(|w| w.contains("beyond the envelope")));
    }
}
