//! Track profiles on the distance grid of DESIGN.md: the grid itself (N = round(S/Δs),
//! Δs_eff = S/N), curvature γ(s), slope θ(s) and an optional v_max(s), plus periodic
//! resampling of a closed-lap profile onto the grid, and the profile of an x/y racing
//! line (e.g. `../shared/data/tracks/racelines`, for tests and benchmarks).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::curvature::Polyline;
use crate::error::Result;

/// Spacing of the smoothed racing line before it is resampled onto the grid [m].
const RACELINE_STEP_M: f64 = 1.0;

/// A closed lap sampled at N nodes s_k = k·Δs_eff, k = 0..N-1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridProfile {
    /// Δs_eff [m].
    pub ds: f64,
    /// s_k [m].
    pub s_m: Vec<f64>,
    /// γ_k [1/m], > 0 in left-hand corners.
    pub gamma: Vec<f64>,
    /// θ_k [rad], > 0 uphill.
    pub slope: Vec<f64>,
    /// v_max,k [m/s]; `f64::INFINITY` where unbounded.
    pub v_max: Vec<f64>,
}

/// The grid of DESIGN.md for a lap of length `lap_length` at nominal spacing `ds`:
/// returns (N, Δs_eff) with N = round(S/Δs) ≥ 3.
pub fn grid(lap_length: f64, ds: f64) -> (usize, f64) {
    let n = ((lap_length / ds).round() as usize).max(3);
    (n, lap_length / n as f64)
}

impl GridProfile {
    /// Number of nodes N.
    pub fn n(&self) -> usize {
        self.s_m.len()
    }

    /// Lap length S = N·Δs_eff.
    pub fn lap_length(&self) -> f64 {
        self.ds * self.n() as f64
    }

    /// Resamples a closed-lap profile given at positions `s` (increasing, first row at
    /// `s[0]`, lap length `lap_length`) onto the grid with spacing ≈ `ds`, by periodic
    /// linear interpolation. `v_max` entries that are NaN or ≤ 0 mean unbounded.
    pub fn from_samples(
        s: &[f64],
        gamma: &[f64],
        slope: Option<&[f64]>,
        v_max: Option<&[f64]>,
        lap_length: f64,
        ds: f64,
    ) -> GridProfile {
        let (n, ds_eff) = grid(lap_length, ds);
        let s0 = s[0];
        let grid_s: Vec<f64> = (0..n).map(|k| k as f64 * ds_eff).collect();
        let rel: Vec<f64> = s.iter().map(|x| x - s0).collect();
        let at = |y: &[f64]| -> Vec<f64> {
            grid_s
                .iter()
                .map(|&q| interp_periodic(&rel, y, lap_length, q))
                .collect()
        };
        let gamma_g = at(gamma);
        let slope_g = slope.map(at).unwrap_or_else(|| vec![0.0; n]);
        let v_max_g = match v_max {
            None => vec![f64::INFINITY; n],
            Some(vm) => {
                // Point sampling of the nearest sample below or at the node keeps
                // "unbounded" markers from being blended with bounded values.
                let clean: Vec<f64> = vm
                    .iter()
                    .map(|&x| {
                        if x.is_finite() && x > 0.0 {
                            x
                        } else {
                            f64::INFINITY
                        }
                    })
                    .collect();
                grid_s
                    .iter()
                    .map(|&q| interp_periodic_bounded(&rel, &clean, lap_length, q))
                    .collect()
            }
        };
        GridProfile {
            ds: ds_eff,
            s_m: grid_s,
            gamma: gamma_g,
            slope: slope_g,
            v_max: v_max_g,
        }
    }
}

/// Linear interpolation of a periodic profile (period `period`, sample positions `x`
/// increasing from x[0] = 0 and below `period`) at `q`.
pub fn interp_periodic(x: &[f64], y: &[f64], period: f64, q: f64) -> f64 {
    let n = x.len();
    if n == 1 {
        return y[0];
    }
    let q = q.rem_euclid(period);
    // index of the last sample at or below q
    let i = match x.partition_point(|&xi| xi <= q) {
        0 => return lerp(x[n - 1] - period, y[n - 1], x[0], y[0], q),
        i => i - 1,
    };
    if i + 1 < n {
        lerp(x[i], y[i], x[i + 1], y[i + 1], q)
    } else {
        lerp(x[n - 1], y[n - 1], x[0] + period, y[0], q)
    }
}

/// Like [`interp_periodic`], but an infinite neighbour makes the result infinite
/// (so bounded and unbounded stretches are not blended).
fn interp_periodic_bounded(x: &[f64], y: &[f64], period: f64, q: f64) -> f64 {
    let v = interp_periodic(x, y, period, q);
    if v.is_nan() {
        f64::INFINITY
    } else {
        v
    }
}

fn lerp(x0: f64, y0: f64, x1: f64, y1: f64, q: f64) -> f64 {
    if x1 <= x0 {
        return y0;
    }
    if y0.is_infinite() || y1.is_infinite() {
        return f64::INFINITY;
    }
    y0 + (y1 - y0) * (q - x0) / (x1 - x0)
}

/// Reads an x/y racing-line CSV (`x_m, y_m` columns, see [`Polyline::from_csv`]) and
/// builds its flat, unbounded grid profile at spacing ≈ `ds`: the x/y method of the
/// curvature module with Gaussian σ = `smoothing_m` (the OpenStreetMap lines are noisy),
/// parametrised by the arc length of the smoothed line, as the simulator's tracks are.
pub fn profile_from_raceline(path: &Path, ds: f64, smoothing_m: f64) -> Result<GridProfile> {
    let c = Polyline::from_csv(path)?
        .curve(smoothing_m, RACELINE_STEP_M)
        .by_arc_length(RACELINE_STEP_M);
    Ok(GridProfile::from_samples(
        &c.s, &c.gamma, None, None, c.length_m, ds,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_rounds_and_spreads() {
        let (n, ds) = grid(5891.0, 5.0);
        assert_eq!(n, 1178);
        assert!((ds * n as f64 - 5891.0).abs() < 1e-9);
    }

    #[test]
    fn periodic_interpolation_wraps() {
        let x = [0.0, 1.0, 2.0];
        let y = [0.0, 1.0, 2.0];
        // period 3: between x=2 (y=2) and x=3 (= x0, y=0)
        assert!((interp_periodic(&x, &y, 3.0, 2.5) - 1.0).abs() < 1e-12);
        assert!((interp_periodic(&x, &y, 3.0, 3.5) - 0.5).abs() < 1e-12);
        assert!((interp_periodic(&x, &y, 3.0, -0.5) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn resampling_keeps_unbounded_vmax() {
        let s = [0.0, 10.0, 20.0, 30.0];
        let g = [0.0; 4];
        let vm = [f64::NAN, 50.0, 50.0, 0.0];
        let p = GridProfile::from_samples(&s, &g, None, Some(&vm), 40.0, 5.0);
        assert_eq!(p.n(), 8);
        assert!(p.v_max[0].is_infinite());
        assert_eq!(p.v_max[2], 50.0);
        assert_eq!(p.v_max[3], 50.0);
        assert!(p.v_max[6].is_infinite());
    }
}
