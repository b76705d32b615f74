//! Accelerations derived from the speed and the GPS path, for a session that logs no IMU
//! axes (issue 20: GPS-only laps are a first-class case). Every derivative is taken from
//! a local quadratic least-squares fit ([`window_quadratic_slope`]: unbiased on a
//! curved signal even where the window is lopsided). a_long = dv/dt over
//! ±[`LONG_HALF_WIDTH_S`] (the window of the lap's own dv/dt, `lap::accel`); a_lat = v·ψ̇,
//! ψ̇ from the first and second derivatives of the x/y path in one fit per axis, over the
//! half-width of least error for the path's own measured noise ([`accel_lat`]). Without a throttle channel (GPS lap timers such as
//! RaceBox or VBOX log none), a stand-in throttle from the power the car puts down
//! ([`throttle`]). The derivation is stated with every derived column
//! ([`Derived::how`]): inspect, stderr and the summary say so. Pure functions.

use serde::Serialize;

use super::map::{ChannelMap, Signal};
use crate::numeric::stats::window_quadratic_slope;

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
        Signal::YawRate => has(Signal::Speed) && has(Signal::Course),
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

/// Half-width of the pilot fit [s] whose acceleration gives the path's a̋ for
/// [`mse_half_width`] (at least [`MIN_FIXES_PER_WINDOW`] fixes).
pub const PILOT_HALF_WIDTH_S: f64 = 0.5;
/// The fewest fixes a window of the quadratic of least error spans (the quartic's spans
/// [`quartic_widening`] times as many).
pub const MIN_FIXES_PER_WINDOW: f64 = 5.0;
/// The narrowest half-width of the quadratic of least error [s], the window the
/// derivation used before (twice, in cascade). The rule's white noise is the simulator's
/// kind; a real receiver's errors are not white (its own filter, multipath, a logger's
/// rows interpolated between fixes): on the shared RaceChrono lap with its calculated
/// accelerations left out, ±0.25 s (the quartic ±0.41 s) made the envelope's a_lat,max
/// 16.4 m/s² against 11.1 from the logger's own and P1 8.9 % faster than the lap. The
/// rule only widens it (a noisier or slower GPS).
pub const MIN_HALF_WIDTH_S: f64 = 0.5;
/// The widest half-width of the path's quartic fits [s] (a path with no measurable noise
/// or no cornering would otherwise get no bound).
pub const MAX_HALF_WIDTH_S: f64 = 2.0;

/// How much wider a local quartic's window is than a quadratic's for the same noise in
/// its second derivative: the variance factors of their τ² coefficients on a uniform
/// window are 2205/16 and 45/4, and the variance goes as 1/h⁵, so (49/4)^(1/5) = 1.65.
pub fn quartic_widening() -> f64 {
    (49.0f64 / 4.0).powf(0.2)
}
/// The highest rate at which the pilot's filters are sampled to take the noise's share
/// of its mean square [Hz] (their length goes as the rate, their convolution as its
/// square).
pub(crate) const NOISE_WEIGHTS_MAX_HZ: f64 = 200.0;
/// Fewest distinct fixes for the path's noise to be measured.
pub(crate) const MIN_FIXES: usize = 10;

/// How a_lat was derived from the GPS path: the fixes, their rate and white position
/// noise, and the half-width of the fits chosen from them ([`accel_lat`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PathDerivation {
    /// Distinct fixes (a repeated position is not a new fix).
    pub fixes: usize,
    /// The median fix rate [Hz].
    pub rate_hz: f64,
    /// The white noise of the path's means over [`NOISE_BIN_S`] [m]
    /// ([`path_noise_of_means`]); NaN below ten fixes.
    pub noise_m: f64,
    /// The rate of those means [Hz].
    pub noise_rate_hz: f64,
    /// RMS of the pilot acceleration's second time derivative [m/s⁴], less the share of
    /// the position noise.
    pub a_dd_rms: f64,
    /// The half-width of least error of a quadratic fit [s] ([`mse_half_width`]), before
    /// the floors (infinite when the path shows no noise or no change of acceleration,
    /// NaN when its noise could not be measured).
    pub least_error_half_width_s: f64,
    /// The quadratic's half-width used [s]: that one, at least [`MIN_FIXES_PER_WINDOW`]
    /// fixes and ±[`MIN_HALF_WIDTH_S`].
    pub quadratic_half_width_s: f64,
    /// The half-width of the quartic fits used [s].
    pub half_width_s: f64,
}

/// v·ψ̇ of the x/y path (ISO 8855: positive turning left, i.e. anticlockwise seen from
/// above with x east and y north), at the times `t` of the speed `v`. ψ̇ = (ẋÿ − ẏẍ)/(ẋ² + ẏ²)
/// at the path's own fixes (times `tp`), the derivatives from one local quartic
/// least-squares fit per axis over ±h, then interpolated to `t`. The window is set by
/// this path's own noise: the half-width of least error of a local quadratic
/// ([`mse_half_width`]: the path's white position noise, [`path_noise`], against the bias
/// a wide window leaves on a lap's fast changes of acceleration, measured on a pilot fit
/// over ±[`PILOT_HALF_WIDTH_S`]; at least [`MIN_FIXES_PER_WINDOW`] fixes and
/// ±[`MIN_HALF_WIDTH_S`]), widened to the
/// quartic's half-width of the same noise ([`quartic_widening`]), whose bias is of fourth
/// order instead of second; at most ±[`MAX_HALF_WIDTH_S`]. One fit, not the heading's
/// slope and then its rate's: two cascaded windows blur a corner's entry twice.
pub fn accel_lat(
    t: &[f64],
    v: &[f64],
    tp: &[f64],
    x: &[f64],
    y: &[f64],
) -> (Vec<f64>, PathDerivation) {
    // The distinct fixes: a logger that repeats the last position between fixes adds
    // none.
    let n = tp.len().min(x.len()).min(y.len());
    let (mut ft, mut fx, mut fy) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..n {
        if !(tp[i].is_finite() && x[i].is_finite() && y[i].is_finite()) {
            continue;
        }
        if let (Some(&lt), Some(&lx), Some(&ly)) = (ft.last(), fx.last(), fy.last()) {
            if tp[i] <= lt || (x[i] == lx && y[i] == ly) {
                continue;
            }
        }
        ft.push(tp[i]);
        fx.push(x[i]);
        fy.push(y[i]);
    }
    let rate = if ft.len() >= MIN_FIXES {
        fix_rate(&ft).unwrap_or(f64::NAN)
    } else {
        f64::NAN
    };
    // The noise that matters at the fits' scale: that of the path's means over
    // NOISE_BIN_S (or its fixes, when slower), as white noise at the means' rate.
    let (noise, noise_rate) =
        path_noise_of_means(&ft, &fx, &fy, rate).unwrap_or((f64::NAN, f64::NAN));
    let min_h = if rate.is_finite() {
        0.5 * MIN_FIXES_PER_WINDOW / rate
    } else {
        PILOT_HALF_WIDTH_S
    };
    let pilot_h = PILOT_HALF_WIDTH_S.max(min_h);
    let (a_dd_rms, h) = if noise.is_finite() {
        let pilot = normal_accel(&ft, &fx, &fy, pilot_h);
        let add: Vec<f64> = crate::numeric::stats::window_quadratic(&ft, &pilot, pilot_h)
            .into_iter()
            .map(|d| d[1])
            .filter(|d| d.is_finite())
            .collect();
        // The position noise's own share of that mean square, through the pilot's
        // two second-derivative filters, is not the lap's.
        let ms = add.iter().map(|d| d * d).sum::<f64>() / add.len().max(1) as f64;
        // White noise of the same density at the fixes' rate (at most
        // NOISE_WEIGHTS_MAX_HZ: the product below depends on the density alone, and the
        // filters' length on the rate).
        let wrate = rate.min(NOISE_WEIGHTS_MAX_HZ);
        let w = second_derivative_weights(pilot_h, wrate);
        let noise_ms = noise_ms_through(&convolve(&w, &w), noise, noise_rate, wrate);
        let rms = (ms - noise_ms).max(0.0).sqrt();
        let h = mse_half_width(noise, noise_rate, rms);
        (rms, if h.is_finite() { h } else { f64::INFINITY })
    } else {
        (f64::NAN, PILOT_HALF_WIDTH_S)
    };
    let h_rule = if noise.is_finite() { h } else { f64::NAN };
    let h2 = h.max(min_h).max(MIN_HALF_WIDTH_S);
    let h = (h2 * quartic_widening()).min(MAX_HALF_WIDTH_S);
    let out = accel_lat_over(t, v, &ft, &fx, &fy, h);
    let how = PathDerivation {
        fixes: ft.len(),
        rate_hz: rate,
        noise_m: noise,
        noise_rate_hz: noise_rate,
        a_dd_rms,
        least_error_half_width_s: h_rule,
        quadratic_half_width_s: h2,
        half_width_s: h,
    };
    (out, how)
}

/// v·ψ̇ at the times `t` from the fixes (`ft`, `fx`, `fy`) with quartic fits over ±`h`.
fn accel_lat_over(t: &[f64], v: &[f64], ft: &[f64], fx: &[f64], fy: &[f64], h: f64) -> Vec<f64> {
    if ft.len() < 2 {
        return vec![0.0; t.len()];
    }
    // ψ̇ = (ẋÿ − ẏẍ)/(ẋ² + ẏ²) at the fixes, then v·ψ̇ at the speed's times.
    let rate_of_heading = turning(
        &crate::numeric::stats::window_quartic(ft, fx, h),
        &crate::numeric::stats::window_quartic(ft, fy, h),
        2,
    );
    crate::numeric::interp::linear(ft, &rate_of_heading, t)
        .iter()
        .zip(v)
        .map(|(r, vi)| if r.is_finite() { vi * r } else { 0.0 })
        .collect()
}

/// The path's acceleration normal to its direction of travel, (ẋÿ − ẏẍ)/|ṗ|, from local
/// quadratic fits over ±`h` at each fix; 0 where the path's speed is below
/// [`MIN_SPEED_MPS`] (no heading).
fn normal_accel(tp: &[f64], x: &[f64], y: &[f64], h: f64) -> Vec<f64> {
    turning(
        &crate::numeric::stats::window_quadratic(tp, x, h),
        &crate::numeric::stats::window_quadratic(tp, y, h),
        1,
    )
}

/// (ẋÿ − ẏẍ)/|ṗ|^`power` from each fix's [first, second] derivatives of x and y: the
/// acceleration normal to the path for 1, the heading's rate for 2; 0 where the path's
/// speed |ṗ| is below [`MIN_SPEED_MPS`] (no heading) or the value is not finite.
fn turning(dx: &[[f64; 2]], dy: &[[f64; 2]], power: i32) -> Vec<f64> {
    dx.iter()
        .zip(dy)
        .map(|(a, b)| {
            let s = a[0].hypot(b[0]);
            let r = (a[0] * b[1] - b[0] * a[1]) / s.powi(power);
            if s > MIN_SPEED_MPS && r.is_finite() {
                r
            } else {
                0.0
            }
        })
        .collect()
}

/// The weights of a local quadratic fit's second derivative over ±`h` on samples at
/// `rate`, uniformly spaced (the filter [`window_quadratic`] applies in the interior).
pub(crate) fn second_derivative_weights(h: f64, rate: f64) -> Vec<f64> {
    let k = (h * rate + 1e-9).floor() as i64;
    let taus: Vec<f64> = (-k..=k).map(|j| j as f64 / (rate * h)).collect();
    // The even part of the normal equations: [Σ1 Στ²; Στ² Στ⁴]; c₂'s row of its inverse.
    let (s0, s2, s4) = taus.iter().fold((0.0, 0.0, 0.0), |(a, b, c), t| {
        (a + 1.0, b + t * t, c + t.powi(4))
    });
    let det = s0 * s4 - s2 * s2;
    taus.iter()
        .map(|t| 2.0 / (h * h) * (s0 * t * t - s2) / det)
        .collect()
}

/// The mean square that white noise of `noise` in means at `noise_rate` [Hz] (the same
/// density at `rate`) leaves after the filter of `weights` at `rate`.
pub(crate) fn noise_ms_through(weights: &[f64], noise: f64, noise_rate: f64, rate: f64) -> f64 {
    let sigma2 = noise * noise * rate / noise_rate;
    sigma2 * weights.iter().map(|c| c * c).sum::<f64>()
}

pub(crate) fn convolve(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

/// The white noise of a GPS path's positions [m] and its median fix rate [Hz], from the
/// third divided differences of x and y over every four consecutive fixes, each scaled
/// to the variance of one position (Σ_j x_j/Π_{k≠j}(t_j − t_k) over √Σ_j 1/Π²: for
/// evenly spaced fixes the third difference over √20). A smooth path's third divided
/// difference is its jerk over six, far below the noise's almost everywhere, and the
/// median makes the few places where it is not count for nothing; uneven fix times (a
/// logger's rows on the union of its channels' times) count as they are. `None` below
/// ten fixes.
pub fn path_noise(tp: &[f64], x: &[f64], y: &[f64]) -> Option<(f64, f64)> {
    let n = tp.len().min(x.len()).min(y.len());
    if n < MIN_FIXES {
        return None;
    }
    let rate = fix_rate(&tp[..n])?;
    let sigma = white_noise(&tp[..n], &[&x[..n], &y[..n]])?;
    rate.is_finite().then_some((sigma, rate))
}

/// The white noise of `channels` sampled at times `t` (one value per channel and time),
/// pooled: the median over every four consecutive samples of each channel's third
/// divided difference, scaled to the variance of one value ([`path_noise`]). `None`
/// without one.
pub(crate) fn white_noise(t: &[f64], channels: &[&[f64]]) -> Option<f64> {
    let n = channels.iter().map(|c| c.len()).fold(t.len(), usize::min);
    let mut z2: Vec<f64> = Vec::with_capacity(channels.len() * n);
    for i in 0..n.saturating_sub(3) {
        let ts = &t[i..i + 4];
        let mut w = [0.0f64; 4];
        for (j, wj) in w.iter_mut().enumerate() {
            let p: f64 = (0..4).filter(|k| *k != j).map(|k| ts[j] - ts[k]).product();
            *wj = 1.0 / p;
        }
        let norm: f64 = w.iter().map(|v| v * v).sum();
        if !(norm.is_finite() && norm > 0.0) {
            continue;
        }
        for c in channels {
            let d: f64 = w.iter().zip(&c[i..i + 4]).map(|(a, b)| a * b).sum();
            z2.push(d * d / norm);
        }
    }
    if z2.is_empty() {
        return None;
    }
    z2.sort_by(f64::total_cmp);
    // The median of a χ²₁ variable is 0.4549 of its mean.
    let var = crate::numeric::stats::quantile_sorted(&z2, 0.5) / 0.4549;
    var.is_finite().then(|| var.sqrt())
}

/// The means of `channels` over consecutive bins of `bin` seconds of the times `t`: the
/// bins' mean times and each channel's means.
pub(crate) fn bin_means(t: &[f64], channels: &[&[f64]], bin: f64) -> (Vec<f64>, Vec<Vec<f64>>) {
    let n = channels.iter().map(|c| c.len()).fold(t.len(), usize::min);
    let mut mt = Vec::new();
    let mut mc: Vec<Vec<f64>> = vec![Vec::new(); channels.len()];
    let mut i = 0;
    while i < n {
        let k = (t[i] / bin).floor();
        let (mut st, mut c) = (0.0, 0.0);
        let mut sums = vec![0.0; channels.len()];
        while i < n && (t[i] / bin).floor() == k {
            st += t[i];
            for (s, ch) in sums.iter_mut().zip(channels) {
                *s += ch[i];
            }
            c += 1.0;
            i += 1;
        }
        mt.push(st / c);
        for (m, s) in mc.iter_mut().zip(&sums) {
            m.push(s / c);
        }
    }
    (mt, mc)
}

/// The span of the means whose noise sets the fits' window [s]: longer than a logger's
/// fix interval at 10 Hz or faster, so that positions a logger writes between its fixes
/// (interpolated, or the receiver's own filter) count as the one fix they are.
pub const NOISE_BIN_S: f64 = 0.1;

/// The median rate of fixes at times `tp` [Hz] (over the positive gaps); `None` without
/// one.
pub fn fix_rate(tp: &[f64]) -> Option<f64> {
    let gap =
        crate::numeric::stats::median(tp.windows(2).map(|w| w[1] - w[0]).filter(|d| *d > 0.0))?;
    Some(1.0 / gap)
}

/// The white noise [m] of the path's means over [`NOISE_BIN_S`] (over single fixes when
/// they come slower than `rate`, their [`fix_rate`]) and the rate of those means [Hz]
/// ([`path_noise`] of the means): the density of the noise at the scale of the fits,
/// whatever the logger does between its fixes. For white noise σ at f Hz it reads
/// σ/√(f·Δ) at 1/Δ, the same density σ²/f.
pub fn path_noise_of_means(tp: &[f64], x: &[f64], y: &[f64], rate: f64) -> Option<(f64, f64)> {
    if !rate.is_finite() {
        return None;
    }
    let bin = NOISE_BIN_S.max(1.0 / rate);
    let (mt, m) = bin_means(tp, &[x, y], bin);
    let (sigma, _) = path_noise(&mt, &m[0], &m[1])?;
    Some((sigma, 1.0 / bin))
}

/// The half-width [s] of least mean squared error for the second derivative of a local
/// quadratic fit over ±h to positions with white noise σ [m] sampled at f [Hz]: the bias
/// a̋·h²/14 (a̋ the RMS second time derivative of the acceleration) against the variance
/// 45σ²/(2f·h⁵); the minimum of B²h⁴ + V/h⁵ is at h⁹ = 5V/(4B²).
pub fn mse_half_width(sigma: f64, rate: f64, a_dd_rms: f64) -> f64 {
    let v = 45.0 * sigma * sigma / (2.0 * rate);
    let b = a_dd_rms / 14.0;
    (5.0 * v / (4.0 * b * b)).powf(1.0 / 9.0)
}

/// The statement of a_lat derived from the path, with the fits' half-width and why.
pub fn how_accel_lat(d: &PathDerivation) -> String {
    format!(
        "accel_lat derived as v·ψ̇ of the GPS x/y path, ψ̇ = (ẋÿ − ẏẍ)/(ẋ² + ẏ²) from local quartic least-squares fits of x and y over ±{:.2} s at its {} fixes ({:.1} Hz): {}, widened {:.2}× to the quartic's of the same noise; the file logs no lateral acceleration",
        d.half_width_s,
        d.fixes,
        d.rate_hz,
        quadratic_window(d),
        quartic_widening()
    )
}

/// Where the quadratic's half-width of a path derivation came from: the rule's least
/// error, or a floor that raised it (the rule's own width then said too).
fn quadratic_window(d: &PathDerivation) -> String {
    let floor = format!(
        "the floor ({MIN_FIXES_PER_WINDOW} fixes and ±{MIN_HALF_WIDTH_S} s at least: a real receiver's errors are not white)"
    );
    if !d.noise_m.is_finite() {
        return format!(
            "the path's noise could not be measured, so a local quadratic's half-width of ±{:.2} s, {floor}",
            d.quadratic_half_width_s
        );
    }
    let rule = format!(
        "a local quadratic's half-width of least error for the path's white noise of {:.3} m in its {:.2} s means",
        d.noise_m,
        1.0 / d.noise_rate_hz
    );
    if !d.least_error_half_width_s.is_finite() {
        format!(
            "{rule}: unbounded (the path shows no noise or no change of acceleration; the quartic's is held to ±{MAX_HALF_WIDTH_S} s)"
        )
    } else if d.quadratic_half_width_s > d.least_error_half_width_s * (1.0 + 1e-9) {
        format!(
            "{rule}, ±{:.2} s, raised to ±{:.2} s by {floor}",
            d.least_error_half_width_s, d.quadratic_half_width_s
        )
    } else {
        format!("{rule}, ±{:.2} s", d.quadratic_half_width_s)
    }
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
        _ => "accel_lat derived as v·ψ̇ of the GPS x/y path: the file logs no lateral acceleration".to_string(),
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
        let (a, how) = accel_lat(&t, &vs, &t, &x, &y);
        assert!(how.noise_m < 1e-3, "{how:?}");
        // A circle is not a quadratic: the fit's second derivative reads low by about
        // (h·ω)²/14 of it, 1.2e-3 here.
        for (i, &ai) in a.iter().enumerate().take(370).skip(30) {
            assert!((ai - v * v / r).abs() < 2e-3 * v * v / r, "{i}: {ai}");
        }
        // Driven the other way: right-hand, negative.
        let y2: Vec<f64> = y.iter().map(|y| -y).collect();
        let (a2, _) = accel_lat(&t, &vs, &t, &x, &y2);
        assert!((a2[200] + v * v / r).abs() < 2e-3 * v * v / r);
        let dv = accel_long(&t, &t.iter().map(|t| 10.0 + 2.0 * t).collect::<Vec<_>>());
        assert!(dv.iter().all(|a| (a - 2.0).abs() < 1e-9));
    }

    /// A circle at 30 m/s logged on uneven rows (3 to 24 ms apart, as a logger writes
    /// its rows on the union of its channels' times) with 1 cm of white noise: the noise
    /// reads 1 cm, not the speed times the rows' unevenness.
    #[test]
    fn the_path_noise_of_uneven_rows_is_the_positions_own() {
        let mut rng = crate::numeric::rng::Rng::new(3);
        let (r, v, sigma): (f64, f64, f64) = (150.0, 30.0, 0.01);
        let mut t = Vec::new();
        let mut tk = 0.0;
        for k in 0..6000 {
            t.push(tk);
            tk += [0.003, 0.012, 0.024, 0.009][k % 4];
        }
        let x: Vec<f64> = t
            .iter()
            .map(|t| r * (v / r * t).cos() + sigma * rng.normal())
            .collect();
        let y: Vec<f64> = t
            .iter()
            .map(|t| r * (v / r * t).sin() + sigma * rng.normal())
            .collect();
        let (noise, _) = path_noise(&t, &x, &y).unwrap();
        assert!((noise / sigma - 1.0).abs() < 0.1, "{noise}");
    }

    /// Corners of 100 m radius between straights at 25 m/s, the curvature ramped in and
    /// out over a second, sampled at 10 Hz with white position noise: the noise is
    /// measured as it was made, a noisier path gets a wider window, and that window's
    /// a_lat is nearer the truth than a much narrower or wider one's.
    #[test]
    fn the_path_noise_is_measured_and_sets_the_window() {
        let v: f64 = 25.0;
        let dt = 0.1;
        let curvature = |t: f64| {
            let p = t % 17.0;
            0.01 * if p < 10.0 {
                0.0
            } else if p < 11.0 {
                p - 10.0
            } else if p < 16.0 {
                1.0
            } else {
                17.0 - p
            }
        };
        let mut rng = crate::numeric::rng::Rng::new(7);
        let (mut t, mut x, mut y, mut truth) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let (mut px, mut py, mut psi) = (0.0f64, 0.0f64, 0.0f64);
        for k in 0..6000 {
            let tk = k as f64 * dt;
            t.push(tk);
            x.push(px);
            y.push(py);
            truth.push(v * v * curvature(tk));
            // The midpoint heading of the step, so the path's curvature is the profile's.
            let dpsi = v * curvature(tk + 0.5 * dt) * dt;
            px += v * dt * (psi + 0.5 * dpsi).cos();
            py += v * dt * (psi + 0.5 * dpsi).sin();
            psi += dpsi;
        }
        let vs = vec![v; t.len()];
        let rms_err = |a: &[f64]| {
            (a.iter()
                .zip(&truth)
                .skip(100)
                .take(5800)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                / 5800.0)
                .sqrt()
        };
        let mut last_h = 0.0;
        for sigma in [0.02, 0.1, 0.5] {
            let xn: Vec<f64> = x.iter().map(|p| p + sigma * rng.normal()).collect();
            let yn: Vec<f64> = y.iter().map(|p| p + sigma * rng.normal()).collect();
            let (a, how) = accel_lat(&t, &vs, &t, &xn, &yn);
            assert!((how.noise_m / sigma - 1.0).abs() < 0.05, "{sigma}: {how:?}");
            assert!((how.rate_hz - 10.0).abs() < 1e-6);
            assert!(how.half_width_s > last_h, "{sigma}: {how:?}");
            last_h = how.half_width_s;
            let e = rms_err(&a);
            for k in [0.6, 1.6] {
                let other = accel_lat_over(&t, &vs, &t, &xn, &yn, k * how.half_width_s);
                let eo = rms_err(&other);
                assert!(e < eo, "{sigma}: rms {e} at {how:?}, {eo} at ×{k}");
            }
        }
    }

    /// The statement says whether the rule or a floor set the window.
    #[test]
    fn the_derivation_says_when_a_floor_and_not_the_rule_set_its_window() {
        let d = PathDerivation {
            fixes: 3000,
            rate_hz: 10.0,
            noise_m: 0.05,
            noise_rate_hz: 10.0,
            a_dd_rms: 20.0,
            least_error_half_width_s: 0.57,
            quadratic_half_width_s: 0.57,
            half_width_s: 0.57 * quartic_widening(),
        };
        let text = how_accel_lat(&d);
        assert!(text.contains("least error for the path's white noise of 0.050 m in its 0.10 s means, ±0.57 s, widened 1.65×"), "{text}");
        assert!(!text.contains("floor"), "{text}");
        // The rule's 0.31 s on a 100 Hz path raised to the 0.5 s floor.
        let raised = PathDerivation {
            rate_hz: 100.0,
            least_error_half_width_s: 0.31,
            quadratic_half_width_s: MIN_HALF_WIDTH_S,
            half_width_s: MIN_HALF_WIDTH_S * quartic_widening(),
            ..d
        };
        let text = how_accel_lat(&raised);
        assert!(
            text.contains("±0.31 s, raised to ±0.50 s by the floor"),
            "{text}"
        );
        let unmeasured = PathDerivation {
            noise_m: f64::NAN,
            least_error_half_width_s: f64::NAN,
            quadratic_half_width_s: MIN_HALF_WIDTH_S,
            ..d
        };
        let text = how_accel_lat(&unmeasured);
        assert!(
            text.contains("the path's noise could not be measured"),
            "{text}"
        );
        let unbounded = PathDerivation {
            least_error_half_width_s: f64::INFINITY,
            quadratic_half_width_s: f64::INFINITY,
            half_width_s: MAX_HALF_WIDTH_S,
            ..d
        };
        let text = how_accel_lat(&unbounded);
        assert!(
            text.contains("over ±2.00 s") && text.contains("unbounded"),
            "{text}"
        );
    }
}
