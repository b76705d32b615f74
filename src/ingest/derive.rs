//! Accelerations derived from the speed and the GPS path, for a session that logs no IMU
//! axes (issue 20: GPS-only laps are a first-class case). Every derivative is the slope
//! of a local quadratic least-squares fit ([`window_quadratic_slope`]: unbiased on a
//! curved signal even where the window is lopsided). a_long = dv/dt over
//! ±[`LONG_HALF_WIDTH_S`] (the window of the lap's own dv/dt, `lap::accel`); a_lat = v·ψ̇,
//! ψ the heading of the x/y path from the slopes of x and y over ±[`HALF_WIDTH_S`], and ψ̇
//! the slope of the unwrapped heading. Without a throttle channel (GPS lap timers such as
//! RaceBox or VBOX log none), a stand-in throttle from the power the car puts down
//! ([`throttle`]). The derivation is stated with every derived column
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
        Signal::Throttle => has(Signal::Speed),
        _ => false,
    }
}

/// Width of the speed bands of the full-power curve [m/s].
pub const POWER_BAND_MPS: f64 = 2.0;
/// The percentile of v·a_long per band taken as the car's full power there.
pub const POWER_QUANTILE: f64 = 0.95;
/// Fewest accelerating samples in a band for it to count.
const MIN_POWER_SAMPLES: usize = 20;
/// Rolling resistance assumed in the stand-in throttle (a road tyre's).
pub const ROLL_COEFF: f64 = 0.015;
const G: f64 = 9.80665;
/// Slower samples are not used for the power curve [m/s].
const POWER_MIN_SPEED_MPS: f64 = 10.0;

/// The full-power curve of a session, p(v) = p0 − d·v³ − g·c_r·v [W/kg]: what
/// [`throttle`] divides by.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PowerCurve {
    /// Power at the wheels per mass [W/kg].
    pub p0_wpkg: f64,
    /// Drag per mass [1/m].
    pub drag_per_mass_1pm: f64,
    /// The speed range of the bands it was fitted to [m/s].
    pub v_lo_mps: f64,
    pub v_hi_mps: f64,
    pub bands: usize,
    /// The averaged share of p0 from which the stand-in throttle reads full (the
    /// full-power cluster less its noise, [`throttle`]); 1 from [`power_curve`].
    pub full_share: f64,
}

impl PowerCurve {
    fn at(&self, v: f64) -> f64 {
        self.p0_wpkg - self.drag_per_mass_1pm * v * v * v - G * ROLL_COEFF * v
    }
}

/// The session's full-power curve from its speed and longitudinal acceleration, in two
/// passes. First the upper edge: per [`POWER_BAND_MPS`] band the [`POWER_QUANTILE`] of
/// v·a over the accelerating samples, and p0, d by least squares through the bands from
/// the one of most power upwards (below it the car is traction-limited and puts down less
/// than its power). That edge lies above the full-power samples by their noise, so that
/// every one of them would read part throttle; the second pass takes per band the median
/// of the samples within [`CLUSTER_SHARE`] of that edge's full power (the full-power
/// cluster) and fits p0, d through those medians, the centre of the full-power samples.
/// With fewer than three bands, d = 0 and p0 the largest band value. `None` when no band
/// counts.
pub fn power_curve(v: &[f64], a: &[f64]) -> Option<PowerCurve> {
    let top = v
        .iter()
        .cloned()
        .filter(|x| x.is_finite())
        .fold(0.0, f64::max);
    let nb = (top / POWER_BAND_MPS).ceil() as usize + 1;
    let band_of = |vi: f64| ((vi / POWER_BAND_MPS) as usize).min(nb - 1);
    let centre = |k: usize| (k as f64 + 0.5) * POWER_BAND_MPS;
    let mut bands: Vec<Vec<f64>> = vec![Vec::new(); nb];
    for (vi, ai) in v.iter().zip(a) {
        if vi.is_finite() && ai.is_finite() && *vi > POWER_MIN_SPEED_MPS && *ai > 0.0 {
            bands[band_of(*vi)].push(vi * ai);
        }
    }
    // (band, the band's full power including the rolling loss).
    let pts: Vec<(usize, f64)> = bands
        .iter_mut()
        .enumerate()
        .filter(|(_, b)| b.len() >= MIN_POWER_SAMPLES)
        .map(|(k, b)| {
            b.sort_by(f64::total_cmp);
            let q = crate::numeric::stats::quantile_sorted(b, POWER_QUANTILE);
            (k, q + G * ROLL_COEFF * centre(k))
        })
        .collect();
    let peak = pts
        .iter()
        .enumerate()
        .max_by(|a, b| a.1 .1.total_cmp(&b.1 .1))?
        .0;
    let edge = fit_curve(&pts[peak..]);
    // The full-power cluster of each band of the edge's fit, and its median.
    let cluster: Vec<(usize, f64)> = pts[peak..]
        .iter()
        .filter_map(|&(k, _)| {
            let mut near: Vec<f64> = v
                .iter()
                .zip(a)
                .filter(|(vi, ai)| {
                    vi.is_finite()
                        && **vi > POWER_MIN_SPEED_MPS
                        && band_of(**vi) == k
                        && power_share(**vi, **ai, &edge) >= CLUSTER_SHARE
                })
                .map(|(vi, ai)| vi * ai)
                .collect();
            if near.len() < MIN_CLUSTER_SAMPLES {
                return None;
            }
            near.sort_by(f64::total_cmp);
            let med = crate::numeric::stats::quantile_sorted(&near, 0.5);
            Some((k, med + G * ROLL_COEFF * centre(k)))
        })
        .collect();
    if cluster.len() == pts.len() - peak {
        Some(fit_curve(&cluster))
    } else {
        Some(edge)
    }
}

/// Samples within this share of the upper edge's full power belong to the full-power
/// cluster of [`power_curve`]'s second pass.
pub const CLUSTER_SHARE: f64 = 0.9;
/// Fewest samples of a band's full-power cluster.
const MIN_CLUSTER_SAMPLES: usize = 5;

/// p0, d through (band, power) points of consecutive speed bands from the band of most
/// power up: q + g·c_r·v = p0 − d·v³ by least squares; with fewer than three, d = 0 and
/// p0 the first point's power.
fn fit_curve(upper: &[(usize, f64)]) -> PowerCurve {
    let centre = |k: usize| (k as f64 + 0.5) * POWER_BAND_MPS;
    let flat = PowerCurve {
        p0_wpkg: upper[0].1,
        drag_per_mass_1pm: 0.0,
        v_lo_mps: centre(upper[0].0),
        v_hi_mps: centre(upper[upper.len() - 1].0),
        bands: upper.len(),
        full_share: 1.0,
    };
    if upper.len() < 3 {
        return flat;
    }
    let n = upper.len() as f64;
    let (sx, sy) = upper
        .iter()
        .fold((0.0, 0.0), |(a, b), (k, q)| (a + centre(*k).powi(3), b + q));
    let (mx, my) = (sx / n, sy / n);
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for (k, q) in upper {
        let x = centre(*k).powi(3) - mx;
        sxx += x * x;
        sxy += x * (q - my);
    }
    let d = if sxx > 0.0 {
        (-sxy / sxx).max(0.0)
    } else {
        0.0
    };
    PowerCurve {
        p0_wpkg: my + d * mx,
        drag_per_mass_1pm: d,
        ..flat
    }
}

/// Half-width of the stand-in throttle's smoothing [s].
pub const THROTTLE_HALF_WIDTH_S: f64 = 0.25;

/// A stand-in throttle for a session without one: the power the car puts down,
/// v·(a + d·v² + g·c_r), over the full power p0 of its curve ([`power_curve`], [`power_share`]),
/// averaged over ±[`THROTTLE_HALF_WIDTH_S`], over the share that reads full within the
/// derivation's noise ([`full_share`]), and clamped to 0..1. It reads 1 where the car
/// accelerates as hard as its power allows at that speed, below 1 where it is held by
/// its grip or the driver, and 0 off power. `None` (with no curve) when the session never
/// accelerates above 10 m/s.
pub fn throttle(t: &[f64], v: &[f64], a: &[f64]) -> Option<(Vec<f64>, PowerCurve)> {
    let mut curve = power_curve(v, a)?;
    let raw: Vec<f64> = v
        .iter()
        .zip(a)
        .map(|(vi, ai)| power_share(*vi, *ai, &curve))
        .collect();
    // A moving average over the window.
    let n = t.len();
    let (mut lo, mut hi, mut sum) = (0usize, 0usize, 0.0);
    let mut avg = Vec::with_capacity(n);
    for i in 0..n {
        while hi < n && t[hi] <= t[i] + THROTTLE_HALF_WIDTH_S {
            sum += raw[hi];
            hi += 1;
        }
        while t[lo] < t[i] - THROTTLE_HALF_WIDTH_S {
            sum -= raw[lo];
            lo += 1;
        }
        avg.push(sum / (hi - lo) as f64);
    }
    curve.full_share = full_share(v, &avg);
    let out = avg
        .iter()
        .map(|s| (s / curve.full_share).clamp(0.0, 1.0))
        .collect();
    Some((out, curve))
}

/// The averaged share of full power from which the stand-in reads full throttle: the
/// full-power cluster's centre (the median of the shares above [`CLUSTER_SHARE`], above
/// [`POWER_MIN_SPEED_MPS`]) less [`FULL_SPREADS`] of its spread (1.4826 × the median
/// distance above that centre, the half the part-throttle samples do not reach). A sample
/// at full power then reads 1 within the noise of the derivation; at most 1.
fn full_share(v: &[f64], avg: &[f64]) -> f64 {
    let mut top: Vec<f64> = avg
        .iter()
        .zip(v)
        .filter(|(s, vi)| s.is_finite() && **s >= CLUSTER_SHARE && **vi > POWER_MIN_SPEED_MPS)
        .map(|(s, _)| *s)
        .collect();
    if top.len() < MIN_CLUSTER_SAMPLES {
        return 1.0;
    }
    top.sort_by(f64::total_cmp);
    let centre = crate::numeric::stats::quantile_sorted(&top, 0.5);
    let mut above: Vec<f64> = top
        .iter()
        .filter(|s| **s >= centre)
        .map(|s| s - centre)
        .collect();
    above.sort_by(f64::total_cmp);
    let spread = 1.4826 * crate::numeric::stats::quantile_sorted(&above, 0.5);
    (centre - FULL_SPREADS * spread).clamp(CLUSTER_SHARE, 1.0)
}

/// How many spreads of the full-power cluster below its centre still read full throttle.
pub const FULL_SPREADS: f64 = 2.0;

/// The share of its full power a sample puts down: the tractive power per mass
/// v·(a + d·v² + g·c_r) over the curve's p0, the full power it has at every speed (the
/// curve p0 − d·v³ − g·c_r·v is what is left of p0 for accelerating: dividing the tractive
/// power by that instead reads part throttle as full where drag is large). 0 for a sample
/// that is not moving or not finite, or above the curve's top speed.
fn power_share(v: f64, a: f64, curve: &PowerCurve) -> f64 {
    if !(v.is_finite() && a.is_finite()) || v <= 0.0 || curve.at(v) <= 0.0 || curve.p0_wpkg <= 0.0 {
        return 0.0;
    }
    v * (a + curve.drag_per_mass_1pm * v * v + G * ROLL_COEFF) / curve.p0_wpkg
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
        Signal::Throttle => format!(
            "throttle derived from the power the car puts down, v·(a_long + d·v² + g·{ROLL_COEFF}), over p0, the full power of the session's full-power curve p0 − d·v³ − g·{ROLL_COEFF}·v (fitted per {POWER_BAND_MPS} m/s band from the band of most power up to the median of the samples within {:.0} % of the full power of the {:.0}th-percentile edge of v·a_long), averaged over ±{THROTTLE_HALF_WIDTH_S} s: the file logs no throttle, so full throttle is where the car accelerates as its power allows",
            100.0 * CLUSTER_SHARE,
            100.0 * POWER_QUANTILE
        ),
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

    /// A car of 200 W/kg, d = 4e-4 1/m on a straight: 5 m/s² of traction up to 40 m/s
    /// (grip-limited), then full power to 60 m/s, then braking at 8 m/s², repeated.
    #[test]
    fn the_stand_in_throttle_finds_full_power_and_its_curve() {
        let (p, d) = (200.0, 4e-4);
        let dt = 0.02;
        let (mut t, mut v, mut a) = (Vec::new(), Vec::new(), Vec::new());
        let mut phase_of = Vec::new();
        for lap in 0..6 {
            let mut vel: f64 = 12.0;
            let mut ti = lap as f64 * 1000.0;
            let mut step = |acc: f64, vel: &mut f64, ph: u8| {
                t.push(ti);
                v.push(*vel);
                a.push(acc);
                phase_of.push(ph);
                *vel += acc * dt;
                ti += dt;
            };
            while vel < 60.0 {
                let power = p / vel - d * vel * vel - G * ROLL_COEFF;
                if power > 5.0 {
                    step(5.0, &mut vel, 0);
                } else {
                    step(power, &mut vel, 1);
                }
            }
            while vel > 12.0 {
                step(-8.0, &mut vel, 2);
            }
        }
        let (th, curve) = throttle(&t, &v, &a).expect("a curve");
        assert!((curve.p0_wpkg / p - 1.0).abs() < 0.01, "{curve:?}");
        assert!(
            (curve.drag_per_mass_1pm / d - 1.0).abs() < 0.05,
            "{curve:?}"
        );
        let mean = |ph: u8| {
            let x: Vec<f64> = th
                .iter()
                .zip(&phase_of)
                .zip(&t)
                .filter(|((_, q), _)| **q == ph)
                .map(|((x, _), _)| *x)
                .collect();
            x.iter().sum::<f64>() / x.len() as f64
        };
        // The median: the ±0.25 s average blends the samples next to the braking in.
        let mut full: Vec<f64> = th
            .iter()
            .zip(&phase_of)
            .filter(|(_, q)| **q == 1)
            .map(|(x, _)| *x)
            .collect();
        full.sort_by(f64::total_cmp);
        let median = full[full.len() / 2];
        // Full power reads 1 within the curve's errors (p0 within 1 %, d within 5 %).
        assert!(median > 0.98, "full power reads full throttle: {median}");
        assert!(
            mean(0) < 0.9,
            "traction-limited reads part throttle: {}",
            mean(0)
        );
        assert!(mean(2) < 0.02, "braking reads no throttle: {}", mean(2));
        // At speed, where drag takes much of the power: a sample putting down 80 % of the
        // full power reads 0.8, and full power reads 1.
        for vs in [30.0, 55.0] {
            let a_at = |share: f64| share * p / vs - d * vs * vs - G * ROLL_COEFF;
            let share = power_share(vs, a_at(0.8), &curve);
            assert!(
                (share - 0.8).abs() < 0.02,
                "80 % power at {vs} m/s reads {share}"
            );
            let full = power_share(vs, a_at(1.0), &curve);
            assert!(
                (full - 1.0).abs() < 0.02,
                "full power at {vs} m/s reads {full}"
            );
        }
        // A session that never accelerates gives no curve.
        assert!(throttle(&t, &v, &vec![-1.0; t.len()]).is_none());
    }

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
