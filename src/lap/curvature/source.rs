//! γ on the grid from one measured source: a_lat/v², yaw_rate/v or −dχ/ds of the GPS
//! course χ (samples below the speed floor left out) smoothed over distance, or the
//! curvature of the smoothed x/y path with its small start/finish gap closed.

use super::xy::xy_curve;
use super::{CurvatureSource, XY_LENGTH_SIGMA_M};
use crate::error::{Error, Result};
use crate::ingest::Signal;
use crate::lap::segment::LapSamples;
use crate::numeric::{interp, smooth};

/// γ of one source on the grid.
pub(super) struct SourceGamma {
    pub source: CurvatureSource,
    pub gamma: Vec<f64>,
    pub smoothing_m: f64,
    /// How σ was chosen, in words.
    pub smoothing: String,
    /// Samples below the speed floor.
    pub excluded: usize,
    /// Length of the smoothed x/y path (x/y only) [m].
    pub xy_length_m: Option<f64>,
}

/// The signals a source needs.
fn needs(source: CurvatureSource) -> &'static [Signal] {
    match source {
        CurvatureSource::ALat => &[Signal::AccelLat],
        CurvatureSource::YawRate => &[Signal::YawRate],
        CurvatureSource::Xy => &[Signal::X, Signal::Y],
        CurvatureSource::Course => &[Signal::Course],
        CurvatureSource::Auto | CurvatureSource::Fused => &[],
    }
}

/// Whether the lap carries the signals of `source`.
pub(super) fn available(lap: &LapSamples, source: CurvatureSource) -> bool {
    !matches!(source, CurvatureSource::Auto | CurvatureSource::Fused)
        && needs(source).iter().all(|s| lap.col(*s).is_some())
}

/// The raw γ of an inertial source per sample, num / v^`pow` (a_lat/v², yaw_rate/v);
/// NaN below the speed floor.
fn raw_gamma(num: &[f64], v: &[f64], pow: i32, min_speed_mps: f64) -> Vec<f64> {
    num.iter()
        .zip(v)
        .map(|(x, v)| {
            if *v >= min_speed_mps {
                x / v.powi(pow)
            } else {
                f64::NAN
            }
        })
        .collect()
}

/// The raw γ of the course per sample, −dχ/ds (χ clockwise, unwrapped) by central
/// differences over the samples' distances; NaN below the speed floor and where the
/// samples do not advance.
fn course_gamma(s: &[f64], chi: &[f64], v: &[f64], min_speed_mps: f64) -> Vec<f64> {
    let n = s.len().min(chi.len()).min(v.len());
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            let d = s[b] - s[a];
            if v[i] >= min_speed_mps && d > 1e-6 {
                -(chi[b] - chi[a]) / d
            } else {
                f64::NAN
            }
        })
        .collect()
}

/// γ = −dχ/ds at `grid_s` from the course χ (clockwise, unwrapped) at the lap's samples
/// `s` (the last one the closing sample, the next lap's start): the course less the lap's
/// turn spread evenly over its length is periodic; it is smoothed (σ = `h` [m], samples
/// below the speed floor left out) and differentiated, and the even turn added back. The
/// heading is smoothed rather than its differences, so the lap turns by exactly what the
/// course says between its ends, whatever the samples' spacing: a logger that repeats
/// the last fix on the rows between fixes (RaceChrono's CSV) gives a staircase whose
/// differences are zero between steps and large at them.
fn course_curvature(
    s: &[f64],
    chi: &[f64],
    v: &[f64],
    period: f64,
    grid_s: &[f64],
    h: f64,
    min_speed_mps: f64,
) -> Vec<f64> {
    let n = s.len().min(chi.len()).min(v.len());
    if n < 3 || period <= 0.0 {
        return vec![f64::NAN; grid_s.len()];
    }
    let last = n - 1;
    // The course at the lap's two ends, each from a straight line fitted over 3σ of it
    // (a single sample carries its noise, or a held fix's lag, into the seam).
    let w = (3.0 * h).max(5.0);
    let end_value = |lo: f64, hi: f64, at: f64| -> f64 {
        let (mut m, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for k in moving_within(&s[..n], lo, hi, v, min_speed_mps) {
            let x = s[k] - at;
            m += 1.0;
            sx += x;
            sy += chi[k];
            sxx += x * x;
            sxy += x * chi[k];
        }
        let det = m * sxx - sx * sx;
        if m >= 3.0 && det > 0.0 {
            (sy * sxx - sx * sxy) / det
        } else {
            f64::NAN
        }
    };
    let (c0, c1) = (
        end_value(s[0], s[0] + w, s[0]),
        end_value(s[last] - w, s[last], s[last]),
    );
    let (c0, c1) = if c0.is_finite() && c1.is_finite() {
        (c0, c1)
    } else {
        (chi[0], chi[last])
    };
    let per_m = (c1 - c0) / (s[last] - s[0]).max(1e-9);
    let detrended: Vec<f64> = (0..last)
        .map(|i| {
            if v[i] >= min_speed_mps {
                chi[i] - c0 - per_m * (s[i] - s[0])
            } else {
                f64::NAN
            }
        })
        .collect();
    let d = 0.25 * h;
    let ahead: Vec<f64> = grid_s.iter().map(|q| q + d).collect();
    let behind: Vec<f64> = grid_s.iter().map(|q| q - d).collect();
    let fa = smooth::periodic(&s[..last], &detrended, period, &ahead, h);
    let fb = smooth::periodic(&s[..last], &detrended, period, &behind, h);
    fa.iter()
        .zip(&fb)
        .map(|(a, b)| -((a - b) / (2.0 * d) + per_m))
        .collect()
}

/// The samples with `lo` ≤ s ≤ `hi` at or above the speed floor.
fn moving_within(s: &[f64], lo: f64, hi: f64, v: &[f64], min_speed_mps: f64) -> Vec<usize> {
    (0..s.len().min(v.len()))
        .filter(|&i| s[i] >= lo && s[i] <= hi && v[i] >= min_speed_mps)
        .collect()
}

/// The raw per-sample γ of a source smoothed over distance (a_lat, yaw rate, course)
/// over the lap's first `n` samples; `None` without its signal.
fn raw_of(
    lap: &LapSamples,
    source: CurvatureSource,
    n: usize,
    min_speed_mps: f64,
) -> Option<Vec<f64>> {
    let v = lap.col(Signal::Speed)?;
    let n = n.min(v.len());
    match source {
        CurvatureSource::ALat => {
            let a = lap.col(Signal::AccelLat)?;
            Some(raw_gamma(&a[..n.min(a.len())], &v[..n], 2, min_speed_mps))
        }
        CurvatureSource::YawRate => {
            let w = lap.col(Signal::YawRate)?;
            Some(raw_gamma(&w[..n.min(w.len())], &v[..n], 1, min_speed_mps))
        }
        CurvatureSource::Course => {
            // The closing sample (when there) gives the last sample its central difference.
            let chi = lap.col(Signal::Course)?;
            let mut g = course_gamma(&lap.s, chi, v, min_speed_mps);
            g.truncate(n);
            Some(g)
        }
        _ => None,
    }
}

/// Kernel widths [m] the cross-validated smoothing chooses from.
pub(super) const CV_SIGMAS_M: [f64; 7] = [1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0];

/// The largest block of neighbours the cross-validation leaves out [samples].
const CV_MAX_BLOCK: usize = 10;

/// Samples the cross-validation score is evaluated on, at most.
const CV_SAMPLES: usize = 4000;

/// The σ of a source smoothed as a rate (a_lat/v², yaw_rate/v, the course's −dχ/ds)
/// chosen by leave-one-out cross-validation over [`CV_SIGMAS_M`], those at least half the
/// median distance between samples; and its note (the per-sample noise of the raw γ that the score reads).
/// For a signal derived from the GPS (a_lat from the path, the yaw rate from the course),
/// the narrowest σ of [`CV_SIGMAS_M`]: it is smooth already, its fits over the window of
/// least error for the GPS's noise (`ingest::derive::accel_lat`,
/// `ingest::course_rate::yaw_rate`), and a wider kernel only blurs it again. None for the
/// x/y path (positions are differentiated twice: their score would not measure the
/// curvature's error) and when too few samples have neighbours.
pub(super) fn cv_sigma(
    lap: &LapSamples,
    source: CurvatureSource,
    min_speed_mps: f64,
) -> Option<(f64, String)> {
    let sig = match source {
        CurvatureSource::ALat => Signal::AccelLat,
        CurvatureSource::YawRate => Signal::YawRate,
        CurvatureSource::Course => Signal::Course,
        _ => return None,
    };
    if lap.derived.contains(&sig) {
        let h = CV_SIGMAS_M[0];
        return Some((
            h,
            format!(
                "σ = {h} m: {sig} is derived from the GPS {what}, smoothed already by its fits over the window of least error for the {what}'s noise",
                what = if sig == Signal::YawRate { "course" } else { "path" }
            ),
        ));
    }
    let num = lap.col(sig)?;
    let v = lap.col(Signal::Speed)?;
    let n = lap.s.len().saturating_sub(1).min(v.len()).min(num.len());
    let raw = raw_of(lap, source, n, min_speed_mps)?;
    let s = &lap.s[..n];
    let mut gaps: Vec<f64> = s
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.0)
        .collect();
    if gaps.len() < 100 {
        return None;
    }
    gaps.sort_by(f64::total_cmp);
    let spacing = gaps[gaps.len() / 2];
    let stride = n.div_ceil(CV_SAMPLES).max(1);
    // Samples whose differences still correlate share their noise: an interpolated
    // channel's values stay correlated for twice the differences' lag.
    let mut block = 2 * smooth::decorrelation_lag(&raw, CV_MAX_BLOCK) - 1;
    if source == CurvatureSource::Course {
        // A central difference shares each course sample with the differences two
        // samples either side, with the opposite sign: those neighbours are left out too.
        block = block.max(5);
    }
    let scored: Vec<(f64, f64)> = CV_SIGMAS_M
        .iter()
        .filter(|h| **h >= 0.5 * spacing)
        .filter_map(|h| {
            smooth::loo_score(s, &raw, lap.length_m, *h, stride, block).map(|c| (*h, c))
        })
        .collect();
    // The least score; an exact tie goes to the wider kernel.
    let (h, score) = scored
        .iter()
        .copied()
        .reduce(|a, b| if b.1 <= a.1 { b } else { a })?;
    let list: Vec<String> = scored
        .iter()
        .map(|(h, c)| format!("{h} m {:.3e}", c.sqrt()))
        .collect();
    Some((
        h,
        format!(
            "σ = {h} m chosen by cross-validation of the raw {source} γ, leaving out {} neighbour(s) each side (RMS residual per σ: {}; its noise ≈ {:.2e} 1/m per sample, samples {:.2} m apart)",
            block - 1,
            list.join(", "),
            score.sqrt(),
            spacing
        ),
    ))
}

/// 1/v^`pow` at `grid_s`, smoothed as the inertial sources' γ is (σ = `h` [m], samples
/// below the speed floor left out): the regressor of their offsets in the fusion.
pub(super) fn inverse_speed(
    lap: &LapSamples,
    grid_s: &[f64],
    pow: i32,
    h: f64,
    min_speed_mps: f64,
) -> Vec<f64> {
    let v = lap.col(Signal::Speed).unwrap_or(&[]);
    let n = lap.s.len().saturating_sub(1).min(v.len());
    let raw: Vec<f64> = (0..n)
        .map(|i| {
            if v[i] >= min_speed_mps {
                v[i].powi(-pow)
            } else {
                f64::NAN
            }
        })
        .collect();
    smooth::periodic(&lap.s[..n], &raw, lap.length_m, grid_s, h)
}

/// γ from `source` at `grid_s`, smoothed with σ = `h` [m].
pub(super) fn gamma(
    lap: &LapSamples,
    grid_s: &[f64],
    source: CurvatureSource,
    h: f64,
    min_speed_mps: f64,
    path: &std::path::Path,
) -> Result<SourceGamma> {
    let period = lap.length_m;
    let v = lap.col(Signal::Speed).unwrap_or(&[]);
    // The closing sample repeats the start of the next lap: leave it out.
    let n = lap.s.len().saturating_sub(1);
    let need = |sig: Signal| {
        lap.col(sig).ok_or_else(|| {
            Error::input(
                path,
                sig.key(),
                format!(
                    "--curvature-source {source} needs the {} signal, which is not mapped/present",
                    sig.key()
                ),
            )
        })
    };
    // Samples below the speed floor (the rate sources leave them out).
    let slow = || {
        v[..n.min(v.len())]
            .iter()
            .filter(|v| v.is_nan() || **v < min_speed_mps)
            .count()
    };
    let mut excluded = 0;
    let mut xy_length_m = None;
    let gamma = match source {
        CurvatureSource::Course => {
            let chi = need(Signal::Course)?;
            excluded = slow();
            course_curvature(&lap.s, chi, v, period, grid_s, h, min_speed_mps)
        }
        CurvatureSource::ALat | CurvatureSource::YawRate => {
            need(match source {
                CurvatureSource::ALat => Signal::AccelLat,
                _ => Signal::YawRate,
            })?;
            let raw = raw_of(lap, source, n, min_speed_mps).unwrap_or_default();
            excluded = slow();
            smooth::periodic(&lap.s[..n], &raw, period, grid_s, h)
        }
        CurvatureSource::Xy => {
            let x = need(Signal::X)?;
            let y = need(Signal::Y)?;
            // Close the small gap between the lap's end and start positions.
            let gx = x[n] - x[0];
            let gy = y[n] - y[0];
            let xc: Vec<f64> = (0..n).map(|i| x[i] - gx * lap.s[i] / period).collect();
            let yc: Vec<f64> = (0..n).map(|i| y[i] - gy * lap.s[i] / period).collect();
            let curve = xy_curve(&lap.s[..n], &xc, &yc, period, h, 1.0);
            // Smoothing shortens a curve by about σ²γ²/2: measure the length on a lightly
            // smoothed copy, which still averages out the position noise.
            xy_length_m = Some(
                xy_curve(&lap.s[..n], &xc, &yc, period, h.min(XY_LENGTH_SIGMA_M), 1.0).length_m,
            );
            grid_s
                .iter()
                .map(|&q| interp::periodic(&curve.s, &curve.gamma, period, q))
                .collect()
        }
        CurvatureSource::Auto | CurvatureSource::Fused => {
            return Err(Error::Usage(format!(
                "curvature source {source} combines sources, it is not one"
            )))
        }
    };
    if gamma.iter().all(|g: &f64| g.is_nan()) {
        return Err(Error::input(
            path,
            source.to_string(),
            format!(
                "no sample above the {min_speed_mps} m/s speed floor to compute curvature from"
            ),
        ));
    }
    Ok(SourceGamma {
        source,
        gamma,
        smoothing_m: h,
        smoothing: format!("σ = {h} m"),
        excluded,
        xy_length_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A left-hand circle of 100 m at 30 m/s on 100 Hz rows, its course a 25 Hz fix held
    /// on four rows (as RaceChrono's CSV repeats it): γ = 1/R, and the lap turns by the
    /// course's own change between its ends.
    #[test]
    fn a_held_course_gives_the_circles_curvature_and_its_whole_turn() {
        let (r, v) = (100.0, 30.0);
        let period = std::f64::consts::TAU * r;
        let rows = (period / (v * 0.01)).round() as usize;
        let ds_row = period / rows as f64;
        // Rows 0..=rows: the last is the closing sample, the next lap's start.
        let s: Vec<f64> = (0..=rows).map(|i| i as f64 * ds_row).collect();
        let chi: Vec<f64> = s
            .iter()
            .enumerate()
            .map(|(i, _)| 1.0 - s[i - i % 4] / r)
            .collect();
        let speed = vec![v; s.len()];
        let grid: Vec<f64> = (0..(period / 5.0) as usize)
            .map(|k| k as f64 * 5.0)
            .collect();
        let g = course_curvature(&s, &chi, &speed, period, &grid, 4.0, 10.0);
        let worst = g.iter().map(|x| (x * r - 1.0).abs()).fold(0.0, f64::max);
        // Reached: within 0.45 % of 1/R at every node, the worst next to the line, where
        // the held rows' sawtooth (0.9 m long) meets itself out of phase; 6 % there when
        // the lap's turn came from its two end samples alone.
        assert!(worst < 0.005, "worst relative error {worst}");
        // The lap's turn: ∫γ ds over the grid against the course's change.
        let ds = period / grid.len() as f64;
        let turn: f64 = g.iter().sum::<f64>() * ds;
        let want = -(chi[rows] - chi[0]);
        assert!((turn / want - 1.0).abs() < 1e-3, "{turn} vs {want}");
        // Per-sample differences of the same staircase are zero between fixes and four
        // times γ at them: their smoothing needs the even spacing this lap has, which a
        // logger's rows do not.
        let raw = course_gamma(&s, &chi, &speed, 10.0);
        let steps = raw.iter().filter(|x| **x == 0.0).count();
        assert!(steps > raw.len() / 2, "{steps} of {}", raw.len());
    }
}
