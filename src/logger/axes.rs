//! IMU axes found from the data (issue 20): which accelerometer channel is lateral and
//! which longitudinal, each one's sign, gain and offset, and the gyro's sign, gain and
//! offset, estimated against the GPS path and the speed of the same file. Loggers are
//! mounted every way in real cars (a RaceCapture unit may read right-positive lateral on
//! one car and braking-positive longitudinal on the next), so a built-in map does not
//! trust a channel's name for its axis or sign when the file carries the evidence.
//!
//! The references, on a 10 Hz grid over the GPS fixes: the path heading ψ (from the
//! smoothed x/y velocity), the yaw rate ψ̇, the lateral acceleration v·ψ̇ and the
//! longitudinal dv/dt. Every channel and every reference is smoothed with the same
//! Gaussian (so their bandwidths match), and each channel is compared with each
//! reference over the moving samples at every lag within ±2 s: the correlation picks the
//! axis and the sign. The axes found share one lag, the one of their largest summed
//! correlation (one IMU against one GPS: a GPS that reports its fixes late, as the
//! RaceCapture/Pro MK1's does by about 0.8 s, puts every IMU channel ahead of the path
//! and the speed), and at that lag the reduced-major-axis slope (σ_channel/σ_reference,
//! which errors in both variables do not bias towards zero) gives the gain and the mean
//! residual the offset. A common lag of [`LAG_TOL_S`] or more is repaired by delaying the
//! IMU channels. Pure functions: the I/O is in `map.rs`.

use serde::Serialize;

use crate::numeric::path::unwrap_angles;
use crate::numeric::smooth::gaussian_uniform as smooth;

/// Samples slower than this are not used [m/s].
const MOVING_MPS: f64 = 10.0;
/// The grid step [s].
const STEP_S: f64 = 0.1;
/// σ of the common Gaussian smoothing [s], at least: a GPS slower than 2 Hz (a phone's
/// 1 Hz fixes) is smoothed over its fix interval, and gaps up to 2.5 intervals bridged.
const SIGMA_S: f64 = 0.5;
/// The largest GPS lag searched [s].
const MAX_LAG_S: f64 = 2.0;
/// The common lag of the IMU channels behind which they are delayed to meet the GPS
/// (two grid steps: below it the lag is within what the 10 Hz grid resolves) [s].
pub const LAG_TOL_S: f64 = 0.2;
/// A channel is an axis only with at least this correlation with its reference.
pub const MIN_CORR_LAT: f64 = 0.6;
pub const MIN_CORR_LONG: f64 = 0.4;
pub const MIN_CORR_YAW: f64 = 0.6;
/// A gain is repaired only when it is this far from 1 (sensor gains are calibrated; a
/// smaller deviation is within what the GPS references can tell).
pub const GAIN_TOL: f64 = 0.15;
/// An offset is repaired only above this [m/s² for accelerations, rad/s for the gyro
/// (0.5 °/s)].
pub const OFFSET_TOL_ACC: f64 = 0.1;
pub const OFFSET_TOL_GYRO: f64 = 0.5 * std::f64::consts::PI / 180.0;
/// Samples needed on the grid.
const MIN_SAMPLES: usize = 300;

/// One channel as read: (time ns, SI value as logged).
pub type Series = Vec<(u64, f64)>;

/// What the data says about one channel against one reference.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Fit {
    /// Correlation with the reference (signed).
    pub corr: f64,
    /// The channel reads `gain`·reference + `offset` (gain signed: negative = flipped).
    pub gain: f64,
    pub offset: f64,
    /// The reference lags the channel by this [s] (GPS latency).
    pub lag_s: f64,
    /// Grid samples compared.
    pub samples: usize,
    /// The mean of the reference over them.
    pub ref_mean: f64,
}

/// The reference signals a channel can be.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Reference {
    /// v·ψ̇ of the GPS path.
    Lateral,
    /// dv/dt of the speed.
    Longitudinal,
    /// ψ̇ of the GPS path.
    Yaw,
}

impl Reference {
    pub fn describe(self) -> &'static str {
        match self {
            Reference::Lateral => "v·ψ̇ of the GPS path",
            Reference::Longitudinal => "dv/dt of the speed",
            Reference::Yaw => "ψ̇ of the GPS path",
        }
    }
}

/// The reference signals on the grid.
#[derive(Debug, Clone)]
pub struct References {
    /// Grid times [ns].
    pub t_ns: Vec<u64>,
    pub lateral: Vec<f64>,
    pub longitudinal: Vec<f64>,
    pub yaw: Vec<f64>,
    /// Grid samples moving and inside the GPS coverage.
    pub valid: Vec<bool>,
    /// σ of the smoothing every series gets [grid steps].
    sigma_steps: f64,
    /// Longest gap between samples interpolated on the grid [ns].
    gap_ns: u64,
    /// Whether a gain may be read off these references: a GPS slower than 2 Hz
    /// flattens the path's turning and the speed's changes (on a simulated drive at one
    /// fix per 1.08 s a correct lateral axis read 1.25 × v·ψ̇), so its axes keep their
    /// gain and only the axis, sign, offset and lag are found.
    pub gains_trusted: bool,
}

/// A series on the grid: linear between samples, NaN in gaps longer than `gap` [ns] and
/// outside.
fn on_grid(s: &[(u64, f64)], t: &[u64], gap: u64) -> Vec<f64> {
    t.iter()
        .map(|&x| {
            let i = s.partition_point(|p| p.0 <= x);
            if i == 0 || i >= s.len() {
                return if i > 0 && s[i - 1].0 == x {
                    s[i - 1].1
                } else {
                    f64::NAN
                };
            }
            let (a, b) = (s[i - 1], s[i]);
            if b.0 - a.0 > gap {
                return f64::NAN;
            }
            let f = (x - a.0) as f64 / (b.0 - a.0) as f64;
            a.1 + f * (b.1 - a.1)
        })
        .collect()
}

fn derivative(y: &[f64], dt: f64) -> Vec<f64> {
    let n = y.len();
    (0..n)
        .map(|i| {
            if i == 0 || i + 1 >= n {
                f64::NAN
            } else {
                (y[i + 1] - y[i - 1]) / (2.0 * dt)
            }
        })
        .collect()
}

/// The references from the speed and the GPS x/y path (all series sorted by time);
/// `None` when the file has too little moving GPS coverage.
pub fn references(speed: &[(u64, f64)], x: &[(u64, f64)], y: &[(u64, f64)]) -> Option<References> {
    let (t_start, t_end) = (
        x.first()?.0.max(speed.first()?.0),
        x.last()?.0.min(speed.last()?.0),
    );
    if t_end <= t_start {
        return None;
    }
    let step = (STEP_S * 1e9) as u64;
    let n = ((t_end - t_start) / step) as usize + 1;
    if n < MIN_SAMPLES {
        return None;
    }
    let t_ns: Vec<u64> = (0..n).map(|k| t_start + k as u64 * step).collect();
    // The GPS's fix interval sets the smoothing and the gaps bridged.
    let mut dt: Vec<f64> = x
        .windows(2)
        .map(|w| (w[1].0 - w[0].0) as f64 * 1e-9)
        .collect();
    dt.retain(|d| *d > 0.0);
    let fix_s = crate::numeric::stats::median(dt).unwrap_or(STEP_S);
    let sigma_s = SIGMA_S.max(fix_s);
    let sig = sigma_s / STEP_S;
    let gap_ns = ((1.0f64).max(2.5 * fix_s) * 1e9) as u64;
    let v = smooth(&on_grid(speed, &t_ns, gap_ns), sig);
    let gx = smooth(&on_grid(x, &t_ns, gap_ns), sig);
    let gy = smooth(&on_grid(y, &t_ns, gap_ns), sig);
    let (vx, vy) = (derivative(&gx, STEP_S), derivative(&gy, STEP_S));
    let mut psi: Vec<f64> = vx.iter().zip(&vy).map(|(a, b)| b.atan2(*a)).collect();
    unwrap_angles(&mut psi);
    let yaw = derivative(&psi, STEP_S);
    let longitudinal = derivative(&v, STEP_S);
    let lateral: Vec<f64> = v.iter().zip(&yaw).map(|(a, b)| a * b).collect();
    let gps_speed: Vec<f64> = vx.iter().zip(&vy).map(|(a, b)| a.hypot(*b)).collect();
    let valid: Vec<bool> = (0..n)
        .map(|i| {
            v[i].is_finite()
                && v[i] > MOVING_MPS
                && gps_speed[i] > MOVING_MPS
                && yaw[i].is_finite()
                && longitudinal[i].is_finite()
        })
        .collect();
    if valid.iter().filter(|&&b| b).count() < MIN_SAMPLES {
        return None;
    }
    Some(References {
        t_ns,
        lateral,
        longitudinal,
        yaw,
        valid,
        sigma_steps: sig,
        gap_ns,
        gains_trusted: fix_s <= SIGMA_S,
    })
}

/// Mean, standard deviation and correlation of two paired samples.
fn moments(a: &[f64], b: &[f64]) -> (f64, f64, f64, f64, f64) {
    let n = a.len() as f64;
    let ma = a.iter().sum::<f64>() / n;
    let mb = b.iter().sum::<f64>() / n;
    let (mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
        sab += (x - ma) * (y - mb);
    }
    let sa = (saa / n).sqrt();
    let sb = (sbb / n).sqrt();
    let c = if sa > 0.0 && sb > 0.0 {
        sab / n / (sa * sb)
    } else {
        0.0
    };
    (ma, sa, mb, sb, c)
}

/// A channel on the references' grid, smoothed as they are (once per channel, whichever
/// references it is compared with).
fn prepare(refs: &References, channel: &[(u64, f64)]) -> Vec<f64> {
    smooth(&on_grid(channel, &refs.t_ns, refs.gap_ns), refs.sigma_steps)
}

/// A channel (as [`prepare`]d) against one reference with the reference lagging by
/// `lag` grid steps.
fn fit_at(refs: &References, which: Reference, c: &[f64], lag: isize) -> Option<Fit> {
    let r = match which {
        Reference::Lateral => &refs.lateral,
        Reference::Longitudinal => &refs.longitudinal,
        Reference::Yaw => &refs.yaw,
    };
    let n = refs.t_ns.len() as isize;
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for i in 0..n {
        let j = i - lag;
        if j < 0 || j >= n || !refs.valid[i as usize] {
            continue;
        }
        let (ci, rj) = (c[j as usize], r[i as usize]);
        if ci.is_finite() && rj.is_finite() {
            a.push(ci);
            b.push(rj);
        }
    }
    if a.len() < MIN_SAMPLES {
        return None;
    }
    let (ma, sa, mb, sb, corr) = moments(&a, &b);
    if sb <= 0.0 {
        return None;
    }
    let gain = corr.signum() * sa / sb;
    Some(Fit {
        corr,
        gain,
        offset: ma - gain * mb,
        lag_s: lag as f64 * STEP_S,
        samples: a.len(),
        ref_mean: mb,
    })
}

/// A channel (SI, as logged) against one reference at a lag [s]: what another signal's
/// axis at the common lag would make of the same channel.
pub fn fit_at_lag(
    refs: &References,
    which: Reference,
    channel: &Series,
    lag_s: f64,
) -> Option<Fit> {
    fit_at(
        refs,
        which,
        &prepare(refs, channel),
        (lag_s / STEP_S).round() as isize,
    )
}

fn max_lag() -> isize {
    (MAX_LAG_S / STEP_S).round() as isize
}

/// A channel (as [`prepare`]d) against one reference at the lag that correlates best.
fn fit(refs: &References, which: Reference, c: &[f64]) -> Option<Fit> {
    (-max_lag()..=max_lag())
        .filter_map(|lag| fit_at(refs, which, c, lag))
        .max_by(|a, b| a.corr.abs().total_cmp(&b.corr.abs()))
}

/// One axis as found: the channel (index into the candidates), its fit, and the
/// correction that makes it the ISO 8855 signal (SI = (logged SI − offset)/gain).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Axis {
    pub candidate: usize,
    pub reference: Reference,
    pub fit: Fit,
    /// The gain divided out (1 when within [`GAIN_TOL`]); signed: −1 flips.
    pub gain_applied: f64,
    /// The offset removed [SI] (0 when within the tolerance).
    pub offset_applied: f64,
}

impl Axis {
    /// `gains`: whether the references' amplitude can be trusted for a gain (not from a
    /// GPS slower than 2 Hz, whose path's turning and speed changes its fixes flatten).
    fn new(candidate: usize, reference: Reference, fit: Fit, gains: bool) -> Axis {
        let tol = match reference {
            Reference::Yaw => OFFSET_TOL_GYRO,
            _ => OFFSET_TOL_ACC,
        };
        let mag = if gains && (fit.gain.abs() - 1.0).abs() > GAIN_TOL {
            fit.gain.abs()
        } else {
            1.0
        };
        let gain_applied = fit.gain.signum() * mag;
        // The offset at the gain applied: the mean of the channel less gain·reference.
        let offset = fit.offset + (fit.gain - gain_applied) * fit.ref_mean;
        Axis {
            candidate,
            reference,
            fit,
            gain_applied,
            offset_applied: if offset.abs() > tol { offset } else { 0.0 },
        }
    }

    /// `(scale, offset)` to compose after the unit's conversion: SI = raw_SI·scale + offset.
    pub fn correction(&self) -> (f64, f64) {
        let s = 1.0 / self.gain_applied;
        (s, -self.offset_applied * s)
    }
}

/// The axes found among `accels` (candidate accelerometer channels, SI as logged) and
/// `gyros` (candidate yaw-rate channels, rad/s as logged).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Found {
    pub lateral: Option<Axis>,
    pub longitudinal: Option<Axis>,
    pub yaw: Option<Axis>,
    /// The lag of the references behind the IMU channels that the axes share [s].
    pub lag_s: f64,
    /// The delay given to the IMU channels to meet the GPS: `lag_s` when at least
    /// [`LAG_TOL_S`], else 0 [s].
    pub delay_s: f64,
}

/// Whether a channel's values straddle zero: below it in at least [`SIGN_SHARE`] of the
/// samples and above it in as many.
fn reads_both_signs(c: &Series) -> bool {
    let n = c.len().max(1) as f64;
    let neg = c.iter().filter(|(_, x)| *x < 0.0).count() as f64 / n;
    let pos = c.iter().filter(|(_, x)| *x > 0.0).count() as f64 / n;
    neg >= SIGN_SHARE && pos >= SIGN_SHARE
}

/// The share of its samples a longitudinal axis reads on each side of zero at least.
pub const SIGN_SHARE: f64 = 0.02;

/// Finds the lateral and longitudinal axes (distinct channels) and the yaw gyro.
pub fn find(refs: &References, accels: &[Series], gyros: &[Series]) -> Found {
    let prepared: Vec<Vec<f64>> = accels.iter().map(|c| prepare(refs, c)).collect();
    let lat: Vec<Option<Fit>> = prepared
        .iter()
        .map(|c| fit(refs, Reference::Lateral, c))
        .collect();
    // A longitudinal axis reads both signs over a session (every lap accelerates and
    // brakes); a channel that never reads negative is a magnitude (a combined-G channel,
    // |a|), whatever its correlation with dv/dt.
    let long: Vec<Option<Fit>> = prepared
        .iter()
        .zip(accels)
        .map(|(c, raw)| {
            reads_both_signs(raw)
                .then(|| fit(refs, Reference::Longitudinal, c))
                .flatten()
        })
        .collect();
    // The pair (lateral, longitudinal) of distinct channels with the largest summed
    // correlation; either may be absent (`None`) when no channel qualifies for it.
    let score = |f: &Option<Fit>, min: f64| f.filter(|f| f.corr.abs() >= min).map(|f| f.corr.abs());
    let choices = |fits: &[Option<Fit>], min: f64| -> Vec<(Option<usize>, Option<f64>)> {
        std::iter::once((None, None))
            .chain(
                fits.iter()
                    .enumerate()
                    .map(|(k, f)| (Some(k), score(f, min))),
            )
            .collect()
    };
    let mut best: Option<(f64, Option<usize>, Option<usize>)> = None;
    for &(i, si) in &choices(&lat, MIN_CORR_LAT) {
        for &(j, sj) in &choices(&long, MIN_CORR_LONG) {
            if i.is_some() && i == j {
                continue;
            }
            let total = si.unwrap_or(0.0) + sj.unwrap_or(0.0);
            if total > 0.0 && best.as_ref().is_none_or(|b| total > b.0) {
                best = Some((total, si.and(i), sj.and(j)));
            }
        }
    }
    let (lat_i, long_j) = best.map_or((None, None), |b| (b.1, b.2));
    let gyro_prepared: Vec<Vec<f64>> = gyros.iter().map(|g| prepare(refs, g)).collect();
    let yaw_k = gyro_prepared
        .iter()
        .enumerate()
        .filter_map(|(k, g)| fit(refs, Reference::Yaw, g).map(|f| (k, f)))
        .filter(|(_, f)| f.corr.abs() >= MIN_CORR_YAW)
        .max_by(|a, b| a.1.corr.abs().total_cmp(&b.1.corr.abs()))
        .map(|(k, _)| k);
    // The axes found, then their common lag: the largest summed |correlation|.
    let chosen: Vec<(Reference, &[f64])> = [
        lat_i.map(|i| (Reference::Lateral, prepared[i].as_slice())),
        long_j.map(|j| (Reference::Longitudinal, prepared[j].as_slice())),
        yaw_k.map(|k| (Reference::Yaw, gyro_prepared[k].as_slice())),
    ]
    .into_iter()
    .flatten()
    .collect();
    let lag = (-max_lag()..=max_lag())
        .map(|lag| {
            let total: f64 = chosen
                .iter()
                .map(|(r, c)| fit_at(refs, *r, c, lag).map_or(0.0, |f| f.corr.abs()))
                .sum();
            (lag, total)
        })
        .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.abs().cmp(&a.0.abs())))
        .map_or(0, |(lag, _)| lag);
    let at = |r: Reference, c: &[f64]| fit_at(refs, r, c, lag).filter(|f| f.corr != 0.0);
    let lag_s = lag as f64 * STEP_S;
    Found {
        lateral: lat_i.and_then(|i| {
            at(Reference::Lateral, &prepared[i])
                .map(|f| Axis::new(i, Reference::Lateral, f, refs.gains_trusted))
        }),
        longitudinal: long_j.and_then(|j| {
            at(Reference::Longitudinal, &prepared[j])
                .map(|f| Axis::new(j, Reference::Longitudinal, f, refs.gains_trusted))
        }),
        yaw: yaw_k.and_then(|k| {
            at(Reference::Yaw, &gyro_prepared[k])
                .map(|f| Axis::new(k, Reference::Yaw, f, refs.gains_trusted))
        }),
        lag_s,
        delay_s: if chosen.is_empty() || lag_s.abs() < LAG_TOL_S - 1e-9 {
            0.0
        } else {
            lag_s
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A car on a 600 m-radius-ish circuit at varying speed: a circle driven at v(t).
    fn drive() -> (Series, Series, Series, Vec<f64>, Vec<f64>, Vec<f64>) {
        let dt = 0.04;
        let (mut s, mut psi) = (0.0f64, 0.0f64);
        let (mut x, mut y) = (0.0, 0.0);
        let (mut sp, mut xs, mut ys) = (Vec::new(), Vec::new(), Vec::new());
        let (mut alat, mut along, mut yaw) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..6000 {
            let t = k as f64 * dt;
            let v = 30.0 + 8.0 * (0.21 * t).sin();
            let a = 8.0 * 0.21 * (0.21 * t).cos();
            // Curvature that varies: left and right corners.
            let gamma = 0.012 * (0.05 * s).sin();
            let r = v * gamma;
            let ns = (t * 1e9) as u64;
            sp.push((ns, v));
            xs.push((ns, x));
            ys.push((ns, y));
            alat.push(v * r);
            along.push(a);
            yaw.push(r);
            x += v * psi.cos() * dt;
            y += v * psi.sin() * dt;
            psi += r * dt;
            s += v * dt;
        }
        (sp, xs, ys, alat, along, yaw)
    }

    fn series(t: &Series, v: &[f64], f: impl Fn(f64, usize) -> f64) -> Series {
        t.iter()
            .zip(v)
            .enumerate()
            .map(|(i, (p, x))| (p.0, f(*x, i)))
            .collect()
    }

    #[test]
    fn swapped_flipped_offset_axes_and_a_flipped_scaled_gyro_are_found() {
        let (sp, x, y, alat, along, yaw) = drive();
        let refs = references(&sp, &x, &y).expect("references");
        // Channel 0: longitudinal braking-positive with +0.8 m/s² offset; channel 1:
        // lateral right-positive; channel 2: vertical (≈ g).
        let noise = |i: usize| 0.3 * ((i as f64 * 12.9898).sin() * 43758.5453).fract();
        let accels = vec![
            series(&sp, &along, |a, i| -a + 0.8 + noise(i)),
            series(&sp, &alat, |a, i| -a + noise(i + 7)),
            series(&sp, &alat, |_, i| 9.81 + noise(i + 3)),
        ];
        let gyros = vec![series(&sp, &yaw, |r, _| -0.7 * r + 0.02)];
        let f = find(&refs, &accels, &gyros);
        let lat = f.lateral.expect("lateral");
        assert_eq!(lat.candidate, 1);
        assert!(lat.fit.corr < -0.99, "{:?}", lat.fit);
        assert_eq!(lat.gain_applied, -1.0);
        let long = f.longitudinal.expect("longitudinal");
        assert_eq!(long.candidate, 0);
        assert_eq!(long.gain_applied, -1.0);
        assert!((long.offset_applied - 0.8).abs() < 0.1, "{:?}", long);
        let yw = f.yaw.expect("yaw");
        assert!((yw.gain_applied + 0.7).abs() < 0.03, "{:?}", yw);
        assert!((yw.offset_applied - 0.02).abs() < 0.003, "{:?}", yw);
        // The corrections give back the ISO signals.
        let (s, o) = long.correction();
        assert!(((-2.0 + 0.8) * s + o - 2.0).abs() < 0.1);
        let (s, o) = yw.correction();
        assert!(((-0.7 * 0.1 + 0.02) * s + o - 0.1).abs() < 0.005);
    }

    #[test]
    fn a_gps_of_one_fix_a_second_still_tells_the_axes() {
        // A phone's GPS: a fix every 1.08 s (speed and path), the IMU at 25 Hz, mounted a
        // quarter turn round (its X lateral, its Y longitudinal).
        let (sp, x, y, alat, along, yaw) = drive();
        let every = |s: &Series| s.iter().step_by(27).copied().collect::<Series>();
        let refs = references(&every(&sp), &every(&x), &every(&y)).expect("references");
        let accels = vec![series(&sp, &alat, |a, _| a), series(&sp, &along, |a, _| a)];
        let f = find(&refs, &accels, &[series(&sp, &yaw, |r, _| r)]);
        let lat = f.lateral.expect("lateral");
        let long = f.longitudinal.expect("longitudinal");
        assert_eq!((lat.candidate, long.candidate), (0, 1));
        assert!(
            lat.fit.corr > 0.9 && long.fit.corr > 0.9,
            "{lat:?} {long:?}"
        );
        assert_eq!((lat.gain_applied, long.gain_applied), (1.0, 1.0));
    }

    #[test]
    fn iso_axes_are_left_as_logged() {
        let (sp, x, y, alat, along, yaw) = drive();
        let refs = references(&sp, &x, &y).expect("references");
        let accels = vec![series(&sp, &alat, |a, _| a), series(&sp, &along, |a, _| a)];
        let gyros = vec![series(&sp, &yaw, |r, _| r)];
        let f = find(&refs, &accels, &gyros);
        for a in [f.lateral.clone(), f.longitudinal.clone(), f.yaw.clone()] {
            let a = a.expect("axis");
            assert_eq!(a.gain_applied, 1.0, "{a:?}");
            assert_eq!(a.offset_applied, 0.0, "{a:?}");
            assert!(a.fit.corr > 0.98, "{a:?}");
        }
        assert_eq!(f.lateral.map(|a| a.candidate), Some(0));
        assert_eq!(f.longitudinal.map(|a| a.candidate), Some(1));
        assert_eq!((f.lag_s, f.delay_s), (0.0, 0.0));
    }

    #[test]
    fn a_gps_that_reports_late_is_met_by_delaying_the_imu() {
        let (sp, x, y, alat, along, yaw) = drive();
        // The GPS (speed and path) stamped 0.8 s late: the IMU is 0.8 s ahead of it.
        let late = |s: &Series| -> Series { s.iter().map(|p| (p.0 + 800_000_000, p.1)).collect() };
        let refs = references(&late(&sp), &late(&x), &late(&y)).expect("references");
        let accels = vec![series(&sp, &alat, |a, _| a), series(&sp, &along, |a, _| -a)];
        let gyros = vec![series(&sp, &yaw, |r, _| r)];
        let f = find(&refs, &accels, &gyros);
        assert!((f.lag_s - 0.8).abs() < 1e-9, "{f:?}");
        assert_eq!(f.delay_s, f.lag_s);
        let long = f.longitudinal.expect("longitudinal");
        assert_eq!(long.gain_applied, -1.0);
        assert!(long.fit.corr < -0.98, "{long:?}");
        assert!(f.lateral.expect("lateral").fit.corr > 0.98);
        // A lag under the tolerance is no repair.
        let slight =
            |s: &Series| -> Series { s.iter().map(|p| (p.0 + 100_000_000, p.1)).collect() };
        let refs = references(&slight(&sp), &slight(&x), &slight(&y)).expect("references");
        let f = find(&refs, &accels, &gyros);
        assert!((f.lag_s - 0.1).abs() < 1e-9, "{f:?}");
        assert_eq!(f.delay_s, 0.0);
    }

    #[test]
    fn a_combined_g_magnitude_is_not_the_longitudinal_axis() {
        let (sp, x, y, alat, along, yaw) = drive();
        let refs = references(&sp, &x, &y).expect("references");
        // |a| of the two axes (a VBOX's ComboAcc) follows dv/dt where braking and
        // accelerating dominate, but never reads negative.
        let combo: Vec<f64> = alat.iter().zip(&along).map(|(a, b)| a.hypot(*b)).collect();
        let gyros = vec![series(&sp, &yaw, |r, _| r)];
        let accels = vec![series(&sp, &combo, |a, _| a)];
        let f = find(&refs, &accels, &gyros);
        assert!(f.longitudinal.is_none(), "{f:?}");
        // The real axis beside it is found.
        let accels = vec![series(&sp, &combo, |a, _| a), series(&sp, &along, |a, _| a)];
        let f = find(&refs, &accels, &gyros);
        assert_eq!(f.longitudinal.map(|a| a.candidate), Some(1));
    }

    #[test]
    fn no_gps_no_references() {
        let (sp, ..) = drive();
        assert!(references(&sp, &[], &[]).is_none());
    }
}
