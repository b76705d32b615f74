//! Accelerations derived from the speed and the GPS path, for a session that logs no IMU
//! axes (issue 20: GPS-only laps are a first-class case). Every derivative is the slope
//! of a local quadratic least-squares fit ([`window_quadratic_slope`]: unbiased on a
//! curved signal even where the window is lopsided). a_long = dv/dt over
//! ±[`LONG_HALF_WIDTH_S`] (the window of the lap's own dv/dt, `lap::accel`); a_lat = v·ψ̇,
//! ψ the heading of the x/y path from the slopes of x and y over ±[`HALF_WIDTH_S`], and ψ̇
//! the slope of the unwrapped heading. The window is stated with every derived column
//! ([`Derived::how`]): inspect, stderr and the summary say so. Pure functions.

use serde::Serialize;

use super::map::{ChannelMap, Signal};
use crate::numeric::path::unwrap_angles;
use crate::numeric::stats::window_quadratic_slope;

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
    window_quadratic_slope(t, v, LONG_HALF_WIDTH_S)
        .into_iter()
        .map(|a| if a.is_finite() { a } else { 0.0 })
        .collect()
}

/// v·ψ̇ of the x/y path (ISO 8855: positive turning left, i.e. anticlockwise seen from
/// above with x east and y north).
pub fn accel_lat(t: &[f64], v: &[f64], x: &[f64], y: &[f64]) -> Vec<f64> {
    let vx = window_quadratic_slope(t, x, HALF_WIDTH_S);
    let vy = window_quadratic_slope(t, y, HALF_WIDTH_S);
    let moving: Vec<bool> = vx
        .iter()
        .zip(&vy)
        .map(|(a, b)| a.hypot(*b) > MIN_SPEED_MPS)
        .collect();
    // The heading where moving, unwrapped; a stop holds the last heading (0 before any).
    let mut psi: Vec<f64> = vx
        .iter()
        .zip(&vy)
        .zip(&moving)
        .map(|((a, b), m)| if *m { b.atan2(*a) } else { f64::NAN })
        .collect();
    unwrap_angles(&mut psi);
    let mut last = 0.0;
    for p in &mut psi {
        if p.is_finite() {
            last = *p;
        } else {
            *p = last;
        }
    }
    let rate = window_quadratic_slope(t, &psi, HALF_WIDTH_S);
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
