//! Curvature of a closed x/y racing line (e.g. `../shared/data/tracks/racelines`): the
//! loop is resampled uniformly by arc length, smoothed periodically with a Gaussian
//! over distance (the lines come from OpenStreetMap and are noisy), resampled again and
//! γ = dψ/ds taken from the heading ψ of consecutive segments. Used by tests and the
//! bench to build realistic laps; the track module may take it over.

use std::path::Path;

use crate::curvature::Polyline;
use crate::error::{Error, Result};
use crate::track::{interp_periodic, GridProfile};

/// Spacing of the intermediate uniform resampling [m].
const FINE_STEP_M: f64 = 1.0;

/// Curvature of a closed loop given by `x`, `y` (the closing point need not repeat).
/// Returns (s, γ, lap length) on a uniform ~1 m grid of the smoothed loop; `smoothing_m`
/// is the Gaussian σ over distance (0 = none).
pub fn raceline_curvature(
    x: &[f64],
    y: &[f64],
    smoothing_m: f64,
) -> Result<(Vec<f64>, Vec<f64>, f64)> {
    let mut m = x.len().min(y.len());
    if m < 4 {
        return Err(Error::Usage(format!(
            "a racing line needs at least 4 points, got {m}"
        )));
    }
    if (x[m - 1] - x[0]).hypot(y[m - 1] - y[0]) < 1e-9 {
        m -= 1;
    }
    let (x, y) = (&x[..m], &y[..m]);
    let (x1, y1, len) = resample_closed(x, y, None)?;
    let k = x1.len();
    let h = len / k as f64;
    let sigma = smoothing_m / h;
    let (xs, ys) = if sigma >= 0.5 {
        (gauss_periodic(&x1, sigma), gauss_periodic(&y1, sigma))
    } else {
        (x1, y1)
    };
    let (x2, y2, len2) = resample_closed(&xs, &ys, Some(k))?;
    let h2 = len2 / k as f64;
    let heading: Vec<f64> = (0..k)
        .map(|i| {
            let j = (i + 1) % k;
            (y2[j] - y2[i]).atan2(x2[j] - x2[i])
        })
        .collect();
    let gamma: Vec<f64> = (0..k)
        .map(|i| {
            let d = heading[i] - heading[(i + k - 1) % k];
            let d = (d + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
                - std::f64::consts::PI;
            d / h2
        })
        .collect();
    let s = (0..k).map(|i| i as f64 * h2).collect();
    Ok((s, gamma, len2))
}

/// Uniform resampling of a closed polygon by arc length into `count` points (default
/// ≈ one per FINE_STEP_M); returns (x, y, perimeter).
fn resample_closed(
    x: &[f64],
    y: &[f64],
    count: Option<usize>,
) -> Result<(Vec<f64>, Vec<f64>, f64)> {
    let m = x.len();
    let mut c = Vec::with_capacity(m);
    let mut acc = 0.0;
    for i in 0..m {
        c.push(acc);
        let j = (i + 1) % m;
        acc += (x[j] - x[i]).hypot(y[j] - y[i]);
    }
    let len = acc;
    if !(len.is_finite() && len > 0.0) {
        return Err(Error::Usage(
            "racing line has zero or non-finite length".into(),
        ));
    }
    // Coincident points would make the arc-length abscissa non-increasing.
    let keep: Vec<usize> = (0..m).filter(|&i| i == 0 || c[i] > c[i - 1]).collect();
    let c: Vec<f64> = keep.iter().map(|&i| c[i]).collect();
    let xk: Vec<f64> = keep.iter().map(|&i| x[i]).collect();
    let yk: Vec<f64> = keep.iter().map(|&i| y[i]).collect();
    let k = count.unwrap_or(((len / FINE_STEP_M).round() as usize).max(16));
    let h = len / k as f64;
    let xs = (0..k)
        .map(|i| interp_periodic(&c, &xk, len, i as f64 * h))
        .collect();
    let ys = (0..k)
        .map(|i| interp_periodic(&c, &yk, len, i as f64 * h))
        .collect();
    Ok((xs, ys, len))
}

/// Periodic Gaussian smoothing with σ in samples (kernel cut at 4σ).
fn gauss_periodic(v: &[f64], sigma: f64) -> Vec<f64> {
    let n = v.len() as isize;
    let half = ((4.0 * sigma).ceil() as isize).min(n / 2);
    let w: Vec<f64> = (-half..=half)
        .map(|d| (-0.5 * (d as f64 / sigma).powi(2)).exp())
        .collect();
    let wsum: f64 = w.iter().sum();
    (0..n)
        .map(|i| {
            (-half..=half)
                .zip(&w)
                .map(|(d, wd)| wd * v[(i + d).rem_euclid(n) as usize])
                .sum::<f64>()
                / wsum
        })
        .collect()
}

/// Reads an x/y racing-line CSV (`x_m, y_m` columns; a `#` header is allowed) and
/// builds the grid profile with spacing ≈ `ds` (flat, no v_max).
pub fn profile_from_raceline(path: &Path, ds: f64, smoothing_m: f64) -> Result<GridProfile> {
    let Polyline { x, y } = Polyline::from_csv(path)?;
    let (s, g, len) = raceline_curvature(&x, &y, smoothing_m)
        .map_err(|e| Error::input(path, "x_m/y_m", e.to_string()))?;
    Ok(GridProfile::from_samples(&s, &g, None, None, len, ds))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_has_constant_curvature_of_its_turning_direction() {
        let r = 150.0;
        let m = 400;
        let (x, y): (Vec<f64>, Vec<f64>) = (0..m)
            .map(|i| {
                let a = 2.0 * std::f64::consts::PI * i as f64 / m as f64;
                (r * a.cos(), r * a.sin())
            })
            .unzip();
        let (_, g, len) = raceline_curvature(&x, &y, 5.0).unwrap();
        // Counter-clockwise = left-hand turn: γ > 0. The polygon is slightly shorter than
        // the circle; smoothing shrinks the radius a little.
        assert!(
            (len - 2.0 * std::f64::consts::PI * r).abs() / len < 2e-3,
            "{len}"
        );
        for gi in &g {
            assert!((gi - 1.0 / r).abs() < 0.01 / r, "{gi}");
        }
        let xr: Vec<f64> = x.iter().rev().copied().collect();
        let yr: Vec<f64> = y.iter().rev().copied().collect();
        let (_, g, _) = raceline_curvature(&xr, &yr, 5.0).unwrap();
        assert!(g.iter().all(|gi| (gi + 1.0 / r).abs() < 0.01 / r));
    }
}
