//! The yaw rate derived from the GPS course, for a session that logs no gyro (issue 21).
//! A receiver's course over ground comes from its Doppler velocity, not from its
//! positions: the heading's rate is one derivative of it, where the path's is two of the
//! positions. On the simulator's GPS (0.15 m/s of velocity noise, 5 cm of position noise,
//! white) and on every rate tried (100, 25, 10 Hz) the course's rate is nearer v·ψ̇ than
//! the path's; on the shared RaceChrono lap it agrees with RaceChrono's own calculated
//! lateral acceleration to 0.4–0.6 m/s² RMS where the path misses both by 1.5–1.8.
//!
//! ψ̇ = −dχ/dt (χ clockwise from north, ψ̇ positive turning left) from one local quartic
//! least-squares fit of the unwrapped course over ±h at its own fixes, then interpolated
//! to the rows. The window is set by the course's own noise, as the path's is
//! ([`super::derive::accel_lat`]): the half-width of least error of a local quadratic's
//! slope (its white noise against the bias a fast change of yaw acceleration leaves,
//! measured on a pilot fit), at least [`MIN_FIXES_PER_WINDOW`] fixes, widened to the
//! quartic's half-width of the same noise, whose bias is of fourth order. Pure functions.

use serde::Serialize;

use super::derive::{
    bin_means, convolve, fix_rate, noise_ms_through, second_derivative_weights, white_noise,
    MIN_FIXES, MIN_FIXES_PER_WINDOW, MIN_SPEED_MPS, NOISE_BIN_S, NOISE_WEIGHTS_MAX_HZ,
};
use crate::numeric::stats::{window_quadratic, window_quartic};

/// Half-width of the pilot fit [s] whose yaw rate gives the course's χ''' (at least
/// [`MIN_FIXES_PER_WINDOW`] fixes).
pub const PILOT_HALF_WIDTH_S: f64 = 0.5;
/// The widest half-width of the course's quartic fits [s].
pub const MAX_HALF_WIDTH_S: f64 = 2.0;

/// How much wider a local quartic's window is than a quadratic's for the same noise in
/// its slope: the variance factors of their τ coefficients on a uniform window are 75/4
/// and 3, and the variance goes as 1/h³, so (25/4)^(1/3) = 1.84.
pub fn quartic_widening() -> f64 {
    (25.0f64 / 4.0).powf(1.0 / 3.0)
}

/// How the yaw rate was derived from the course: the fixes, their rate and white noise,
/// and the half-widths chosen from them ([`yaw_rate`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CourseDerivation {
    /// Distinct fixes (a repeated course is not a new fix).
    pub fixes: usize,
    /// The median fix rate [Hz].
    pub rate_hz: f64,
    /// The white noise of the course's means over [`NOISE_BIN_S`] [rad]; NaN below ten
    /// fixes.
    pub noise_rad: f64,
    /// The rate of those means [Hz].
    pub noise_rate_hz: f64,
    /// RMS of χ''' from the pilot fit [rad/s³], less the share of the course's noise.
    pub chi_ddd_rms: f64,
    /// The half-width of least error of a quadratic's slope [s] ([`slope_half_width`]),
    /// before the floor (infinite when the course shows no noise or no change of yaw
    /// acceleration, NaN when its noise could not be measured).
    pub least_error_half_width_s: f64,
    /// The quadratic's half-width used [s]: that one, at least [`MIN_FIXES_PER_WINDOW`]
    /// fixes (the pilot's when the noise could not be measured).
    pub quadratic_half_width_s: f64,
    /// The half-width of the quartic fits used [s].
    pub half_width_s: f64,
}

/// The half-width [s] of least mean squared error for the slope of a local quadratic fit
/// over ±h to a signal with white noise σ sampled at f [Hz]: the bias χ'''·h²/10 against
/// the variance 3σ²/(2f·h³); the minimum of B²h⁴ + V/h³ is at h⁷ = 3V/(4B²).
pub fn slope_half_width(sigma: f64, rate: f64, chi_ddd_rms: f64) -> f64 {
    let v = 3.0 * sigma * sigma / (2.0 * rate);
    let b = chi_ddd_rms / 10.0;
    (3.0 * v / (4.0 * b * b)).powf(1.0 / 7.0)
}

/// The white noise [rad] of a course's means over [`NOISE_BIN_S`] (single fixes when they
/// come slower) and the rate of those means [Hz], from their third divided differences
/// (the median, so that the few places where the car's own yaw jerk shows count for
/// nothing; see [`super::derive::path_noise`]). `None` below ten means.
pub fn course_noise_of_means(tc: &[f64], chi: &[f64], rate: f64) -> Option<(f64, f64)> {
    if !rate.is_finite() {
        return None;
    }
    let bin = NOISE_BIN_S.max(1.0 / rate);
    let (mt, m) = bin_means(tc, &[chi], bin);
    if mt.len() < MIN_FIXES {
        return None;
    }
    Some((white_noise(&mt, &[&m[0]])?, 1.0 / bin))
}

/// The weights of a local quadratic fit's slope over ±`h` on samples at `rate`,
/// uniformly spaced: τ_j/(h·Στ²).
fn slope_weights(h: f64, rate: f64) -> Vec<f64> {
    let k = (h * rate + 1e-9).floor() as i64;
    let taus: Vec<f64> = (-k..=k).map(|j| j as f64 / (rate * h)).collect();
    let s2: f64 = taus.iter().map(|t| t * t).sum();
    taus.iter().map(|t| t / (h * s2)).collect()
}

/// The yaw rate ψ̇ = −dχ/dt [rad/s] at the rows' times `t` (speeds `v`) from the course
/// χ [rad, clockwise from north, wrapped or not] at its own times `tc`, and how. 0 where
/// the speed is below [`MIN_SPEED_MPS`] or the fit has too few fixes.
pub fn yaw_rate(t: &[f64], v: &[f64], tc: &[f64], chi: &[f64]) -> (Vec<f64>, CourseDerivation) {
    // The distinct fixes, unwrapped: a logger that repeats the last course between fixes
    // adds none.
    let n = tc.len().min(chi.len());
    let (mut ft, mut fc): (Vec<f64>, Vec<f64>) = (Vec::new(), Vec::new());
    let mut last_raw = f64::NAN;
    for i in 0..n {
        if !(tc[i].is_finite() && chi[i].is_finite()) {
            continue;
        }
        if let Some(&lt) = ft.last() {
            if tc[i] <= lt || chi[i] == last_raw {
                continue;
            }
        }
        let c = match fc.last() {
            Some(&prev) => {
                let d = (chi[i] - prev).rem_euclid(std::f64::consts::TAU);
                prev + if d > std::f64::consts::PI {
                    d - std::f64::consts::TAU
                } else {
                    d
                }
            }
            None => chi[i],
        };
        last_raw = chi[i];
        ft.push(tc[i]);
        fc.push(c);
    }
    let rate = if ft.len() >= MIN_FIXES {
        fix_rate(&ft).unwrap_or(f64::NAN)
    } else {
        f64::NAN
    };
    let (noise, noise_rate) = course_noise_of_means(&ft, &fc, rate).unwrap_or((f64::NAN, f64::NAN));
    let min_h = if rate.is_finite() {
        0.5 * MIN_FIXES_PER_WINDOW / rate
    } else {
        PILOT_HALF_WIDTH_S
    };
    let pilot_h = PILOT_HALF_WIDTH_S.max(min_h);
    let (chi_ddd_rms, h_rule) = if noise.is_finite() {
        let pilot: Vec<f64> = window_quadratic(&ft, &fc, pilot_h)
            .into_iter()
            .map(|d| if d[0].is_finite() { d[0] } else { 0.0 })
            .collect();
        let ddd: Vec<f64> = window_quadratic(&ft, &pilot, pilot_h)
            .into_iter()
            .map(|d| d[1])
            .filter(|d| d.is_finite())
            .collect();
        let ms = ddd.iter().map(|d| d * d).sum::<f64>() / ddd.len().max(1) as f64;
        // The course noise's own share of that mean square, through the pilot's slope and
        // second-derivative filters.
        let wrate = rate.min(NOISE_WEIGHTS_MAX_HZ);
        let ww = convolve(
            &slope_weights(pilot_h, wrate),
            &second_derivative_weights(pilot_h, wrate),
        );
        let noise_ms = noise_ms_through(&ww, noise, noise_rate, wrate);
        let rms = (ms - noise_ms).max(0.0).sqrt();
        let h = slope_half_width(noise, noise_rate, rms);
        (rms, if h.is_finite() { h } else { f64::INFINITY })
    } else {
        (f64::NAN, f64::NAN)
    };
    let h2 = if h_rule.is_nan() {
        pilot_h
    } else {
        h_rule.max(min_h)
    };
    let h = (h2 * quartic_widening()).min(MAX_HALF_WIDTH_S);
    let rate_at_fixes: Vec<f64> = if ft.len() >= 2 {
        window_quartic(&ft, &fc, h)
            .into_iter()
            .map(|d| if d[0].is_finite() { -d[0] } else { f64::NAN })
            .collect()
    } else {
        Vec::new()
    };
    let out = if rate_at_fixes.is_empty() {
        vec![0.0; t.len()]
    } else {
        crate::numeric::interp::linear(&ft, &rate_at_fixes, t)
            .iter()
            .zip(v)
            .map(|(r, vi)| {
                if r.is_finite() && *vi >= MIN_SPEED_MPS {
                    *r
                } else {
                    0.0
                }
            })
            .collect()
    };
    let how = CourseDerivation {
        fixes: ft.len(),
        rate_hz: rate,
        noise_rad: noise,
        noise_rate_hz: noise_rate,
        chi_ddd_rms,
        least_error_half_width_s: h_rule,
        quadratic_half_width_s: h2,
        half_width_s: h,
    };
    (out, how)
}

/// The statement of a yaw rate derived from the course, with the fits' half-width and
/// why.
pub fn how_yaw_rate(d: &CourseDerivation) -> String {
    let window = if !d.noise_rad.is_finite() {
        format!(
            "the pilot's ±{:.2} s (too few fixes to measure the course's noise)",
            d.quadratic_half_width_s
        )
    } else if !d.least_error_half_width_s.is_finite() {
        format!(
            "the widest, the course showing no measurable noise or change of yaw acceleration (noise {:.2e} rad in its {:.2} s means)",
            d.noise_rad,
            1.0 / d.noise_rate_hz
        )
    } else if d.quadratic_half_width_s > d.least_error_half_width_s * (1.0 + 1e-9) {
        format!(
            "a local quadratic slope's half-width of least error for the course's white noise of {:.2e} rad in its {:.2} s means, ±{:.2} s, raised to ±{:.2} s by the floor of {MIN_FIXES_PER_WINDOW} fixes",
            d.noise_rad,
            1.0 / d.noise_rate_hz,
            d.least_error_half_width_s,
            d.quadratic_half_width_s
        )
    } else {
        format!(
            "a local quadratic slope's half-width of least error for the course's white noise of {:.2e} rad in its {:.2} s means, ±{:.2} s",
            d.noise_rad,
            1.0 / d.noise_rate_hz,
            d.quadratic_half_width_s
        )
    };
    format!(
        "yaw_rate derived as −dχ/dt of the GPS course (the receiver's Doppler heading: one derivative, where the path's positions need two) from local quartic least-squares fits over ±{:.2} s at its {} fixes ({:.1} Hz): {window}, widened {:.2}× to the quartic's of the same noise; the file logs no yaw rate",
        d.half_width_s,
        d.fixes,
        d.rate_hz,
        quartic_widening()
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::numeric::rng::Rng;

    /// A car on a course of varying yaw rate at 30 m/s: ψ̇(t) = 0.4·sin(2πt/8) rad/s, the
    /// course sampled at `rate` with white noise `sd` (wrapped to 0..2π as a receiver
    /// writes it).
    fn course(rate: f64, sd: f64, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut rng = Rng::new(seed);
        let n = (60.0 * rate) as usize;
        let w = std::f64::consts::TAU / 8.0;
        let t: Vec<f64> = (0..n).map(|i| i as f64 / rate).collect();
        // ψ = −0.4/w·cos(wt) + c; χ = π/2 − ψ.
        let chi: Vec<f64> = t
            .iter()
            .map(|&ti| {
                let psi = -0.4 / w * (w * ti).cos();
                (std::f64::consts::FRAC_PI_2 - psi + sd * rng.normal())
                    .rem_euclid(std::f64::consts::TAU)
            })
            .collect();
        let truth: Vec<f64> = t.iter().map(|&ti| 0.4 * (w * ti).sin()).collect();
        (t, chi, truth)
    }

    fn rms_err(a: &[f64], b: &[f64]) -> f64 {
        let m = a.len() / 10;
        let d: Vec<f64> = a[m..a.len() - m]
            .iter()
            .zip(&b[m..b.len() - m])
            .map(|(x, y)| x - y)
            .collect();
        (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt()
    }

    #[test]
    fn the_course_gives_the_yaw_rate_with_the_window_its_noise_sets() {
        for (rate, sd, seed) in [(100.0, 0.005, 1), (10.0, 0.005, 2), (25.0, 0.02, 3)] {
            let (t, chi, truth) = course(rate, sd, seed);
            let v = vec![30.0; t.len()];
            let (w, how) = yaw_rate(&t, &v, &t, &chi);
            let e = rms_err(&w, &truth);
            println!("{rate} Hz, σ {sd}: {how:?}, error {e:.2e} rad/s");
            assert_eq!(how.fixes, t.len());
            assert!((how.rate_hz / rate - 1.0).abs() < 1e-6, "{how:?}");
            // The noise is measured within 12 % (means over 0.1 s: σ/√10 at 100 Hz; at
            // 25 Hz a mean holds two or three fixes, and reads 10 % above σ/√2.5).
            let want = sd / (rate * NOISE_BIN_S.max(1.0 / rate)).sqrt();
            assert!(
                (how.noise_rad / want - 1.0).abs() < 0.12,
                "{how:?} vs {want}"
            );
            // χ''' is the yaw rate's second derivative: 0.4·(2π/8)²/√2 = 0.174 rad/s³ RMS.
            // Reached: 0.172–0.174 at σ 0.005 rad; at σ 0.02 rad, 0.212 (what is left of the
            // noise's share; h goes as its −2/7th power, 6 % narrower).
            let tol = if sd > 0.01 { 0.25 } else { 0.05 };
            assert!((how.chi_ddd_rms / 0.1745 - 1.0).abs() < tol, "{how:?}");
            // Reached: 2.78e-3 / 5.00e-3 / 9.38e-3 rad/s, against a yaw rate of 0.28 rad/s
            // RMS.
            let bound = match rate as i64 {
                100 => 4e-3,
                10 => 7.5e-3,
                _ => 1.4e-2,
            };
            assert!(e < bound, "{rate} Hz: {e}");
        }
    }

    #[test]
    fn a_course_held_between_fixes_counts_each_fix_once() {
        // 25 Hz fixes on 100 Hz rows, each held on four rows (RaceChrono's CSV).
        let (t, chi, truth) = course(25.0, 0.002, 4);
        let rows: Vec<f64> = (0..t.len() * 4).map(|i| i as f64 / 100.0).collect();
        let held: Vec<f64> = (0..rows.len()).map(|i| chi[i / 4]).collect();
        let v = vec![30.0; rows.len()];
        let (w, how) = yaw_rate(&rows, &v, &rows, &held);
        assert_eq!(how.fixes, t.len());
        assert!((how.rate_hz / 25.0 - 1.0).abs() < 1e-6, "{how:?}");
        // The fix is the held row's first; its truth is at that row's time.
        let at_fixes: Vec<f64> = (0..t.len()).map(|k| w[4 * k]).collect();
        assert!(rms_err(&at_fixes, &truth) < 6e-3);
    }

    #[test]
    fn too_few_fixes_give_a_stated_pilot_window_and_no_panic() {
        let t = [0.0, 0.1, 0.2, 0.3];
        let chi = [0.0, 0.01, 0.02, 0.03];
        let (w, how) = yaw_rate(&t, &[30.0; 4], &t, &chi);
        assert_eq!(w.len(), 4);
        assert!(how.noise_rad.is_nan());
        assert!(how_yaw_rate(&how).contains("too few fixes"));
        let (w, _) = yaw_rate(&[0.0, 1.0], &[30.0; 2], &[], &[]);
        assert_eq!(w, vec![0.0, 0.0]);
    }
}
