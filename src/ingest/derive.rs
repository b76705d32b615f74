//! Accelerations derived from the speed and the GPS path, for a session that logs no IMU
//! axes (issue 20: GPS-only laps are a first-class case). a_long = dv/dt, the
//! slope of a local quadratic least-squares fit of the speed over ±[`LONG_HALF_WIDTH_S`] (the window of the lap's
//! own dv/dt, `lap::accel`); a_lat = v·ψ̇, ψ the heading of the x/y path, its x/y
//! velocities the windowed slopes of x and y over ±[`HALF_WIDTH_S`], and ψ̇ the windowed
//! slope of the unwrapped heading. The window is stated with every derived
//! column ([`Derived::how`]): inspect, stderr and the summary say so. Pure functions.

use serde::Serialize;

use super::map::{ChannelMap, Signal};
use crate::numeric::stats::window_slope;

/// dy/dt at every sample from a local quadratic least-squares fit over the samples within
/// ±`half_width` (the slope at the sample itself, so a window made lopsided by irregular
/// time stamps or the ends of the log does not bias it on a curved signal); the linear
/// slope where the window holds fewer than 4 samples.
fn quadratic_slope(t: &[f64], y: &[f64], half_width: f64) -> Vec<f64> {
    let n = t.len().min(y.len());
    let linear = window_slope(t, y, half_width);
    let (mut lo, mut hi) = (0, 0);
    (0..n)
        .map(|i| {
            while t[i] - t[lo] > half_width {
                lo += 1;
            }
            while hi + 1 < n && t[hi + 1] - t[i] <= half_width {
                hi += 1;
            }
            if hi + 1 - lo < 4 {
                return linear[i];
            }
            // Normal equations in τ = (t − t_i)/h, centred on the window's mean of y.
            let h = half_width;
            let mut m = [[0.0f64; 3]; 3];
            let mut b = [0.0f64; 3];
            for j in lo..=hi {
                let tau = (t[j] - t[i]) / h;
                let f = [1.0, tau, tau * tau];
                for r in 0..3 {
                    for c in 0..3 {
                        m[r][c] += f[r] * f[c];
                    }
                    b[r] += f[r] * y[j];
                }
            }
            match solve3(m, b) {
                Some(x) => x[1] / h,
                None => linear[i],
            }
        })
        .collect()
}

/// Solves a 3×3 system by Cramer's rule; `None` when singular.
fn solve3(m: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |a: &[[f64; 3]; 3]| {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    };
    let d = det(&m);
    if d.abs() < 1e-12 || !d.is_finite() {
        return None;
    }
    let mut x = [0.0; 3];
    for (k, xk) in x.iter_mut().enumerate() {
        let mut a = m;
        for r in 0..3 {
            a[r][k] = b[r];
        }
        *xk = det(&a) / d;
    }
    Some(x)
}

/// Half-width of the least-squares windows [s]: ±0.5 s passes the ~1 Hz content of
/// braking and cornering and averages GPS position noise over 1 s.
pub const HALF_WIDTH_S: f64 = 0.5;
/// Half-width of the speed's window [s] (a speed sensor is far less noisy than a GPS
/// position, and braking onsets are sharp).
pub const LONG_HALF_WIDTH_S: f64 = 0.25;
/// Below this speed the path heading is not defined; a_lat is 0 there [m/s].
pub const MIN_SPEED_MPS: f64 = 2.0;

/// A signal derived from others instead of read.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Derived {
    pub signal: Signal,
    /// From what and how, in words.
    pub how: String,
}

/// Whether `sig` can be derived from what `map` maps (when it is not mapped itself).
pub fn derivable(map: &ChannelMap, sig: Signal) -> bool {
    let has = |s: Signal| map.signals.contains_key(&s);
    match sig {
        Signal::AccelLong => has(Signal::Speed),
        Signal::AccelLat => has(Signal::Speed) && has(Signal::X) && has(Signal::Y),
        _ => false,
    }
}

/// dv/dt of the speed.
pub fn accel_long(t: &[f64], v: &[f64]) -> Vec<f64> {
    quadratic_slope(t, v, LONG_HALF_WIDTH_S)
        .into_iter()
        .map(|a| if a.is_finite() { a } else { 0.0 })
        .collect()
}

/// v·ψ̇ of the x/y path (ISO 8855: positive turning left, i.e. anticlockwise seen from
/// above with x east and y north).
pub fn accel_lat(t: &[f64], v: &[f64], x: &[f64], y: &[f64]) -> Vec<f64> {
    let vx = quadratic_slope(t, x, HALF_WIDTH_S);
    let vy = quadratic_slope(t, y, HALF_WIDTH_S);
    let mut psi: Vec<f64> = vx.iter().zip(&vy).map(|(a, b)| b.atan2(*a)).collect();
    let moving: Vec<bool> = vx
        .iter()
        .zip(&vy)
        .map(|(a, b)| a.hypot(*b) > MIN_SPEED_MPS)
        .collect();
    // Unwrap over the moving samples; a stop holds the last heading.
    let mut last: Option<f64> = None;
    for (p, &m) in psi.iter_mut().zip(&moving) {
        match (last, m && p.is_finite()) {
            (Some(l), true) => {
                let two_pi = 2.0 * std::f64::consts::PI;
                *p = l + (*p - l + std::f64::consts::PI).rem_euclid(two_pi) - std::f64::consts::PI;
                last = Some(*p);
            }
            (None, true) => last = Some(*p),
            (Some(l), false) => *p = l,
            (None, false) => *p = 0.0,
        }
    }
    let rate = quadratic_slope(t, &psi, HALF_WIDTH_S);
    rate.iter()
        .zip(v)
        .zip(&moving)
        .map(|((r, v), m)| if *m && r.is_finite() { v * r } else { 0.0 })
        .collect()
}

/// The statement of each derivation.
pub fn how(sig: Signal) -> String {
    match sig {
        Signal::AccelLong => format!(
            "accel_long derived as dv/dt of the speed (slope of a local quadratic least-squares fit over ±{LONG_HALF_WIDTH_S} s): the file logs no longitudinal acceleration"
        ),
        _ => format!(
            "accel_lat derived as v·ψ̇ of the GPS x/y path (heading and its rate as slopes of local quadratic least-squares fits over ±{HALF_WIDTH_S} s): the file logs no lateral acceleration"
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_circle_driven_left_at_constant_speed_gives_v_squared_over_r() {
        let (r, v) = (100.0, 25.0);
        let t: Vec<f64> = (0..400).map(|k| k as f64 * 0.05).collect();
        let x: Vec<f64> = t.iter().map(|t| r * (v / r * t).cos()).collect();
        let y: Vec<f64> = t.iter().map(|t| r * (v / r * t).sin()).collect();
        let vs = vec![v; t.len()];
        let a = accel_lat(&t, &vs, &x, &y);
        // Two windows (the x/y slopes, then the heading's) from either end.
        for (i, &ai) in a.iter().enumerate().take(375).skip(25) {
            assert!((ai - v * v / r).abs() < 1e-3 * v * v / r, "{i}: {ai}");
        }
        // Driven the other way: right-hand, negative.
        let y2: Vec<f64> = y.iter().map(|y| -y).collect();
        let a2 = accel_lat(&t, &vs, &x, &y2);
        assert!((a2[200] + v * v / r).abs() < 0.01 * v * v / r);
        let dv = accel_long(&t, &t.iter().map(|t| 10.0 + 2.0 * t).collect::<Vec<_>>());
        assert!(dv.iter().all(|a| (a - 2.0).abs() < 1e-9));
    }
}
