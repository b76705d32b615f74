//! Conventions checked on the data before it is trusted: units and signs that a channel
//! map got wrong show in how the signals relate to each other. Speed must change as fast
//! as the longitudinal acceleration integrates (dv/dt = a_long), lateral acceleration must
//! equal v·yaw_rate (ISO 8855: both positive in left-hand corners) and turn the way the
//! x/y path turns, the GPS course must turn with the path (clockwise, in radians), speed must be mostly positive and throttle a fraction. Each finding
//! names the map entry and the fix to put in the map.

use serde::Serialize;

use std::collections::BTreeMap;

use super::map::{ChannelMap, Signal};
use super::Telemetry;

/// One convention the data breaks, with the fix.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Finding {
    /// The signal at fault.
    pub signal: Signal,
    /// The map entry, `[signal] topic:field`.
    pub entry: String,
    /// What the data shows.
    pub problem: String,
    /// What to change in the map.
    pub fix: String,
}

impl std::fmt::Display for Finding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "map entry {}: {}; fix: {}",
            self.entry, self.problem, self.fix
        )
    }
}

/// The ratios the checks measure (1 when the map is right), for reports.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Consistency {
    /// Least-squares k of Δv ≈ k·∫a_long dt over ½-s windows.
    pub dv_per_along: Option<f64>,
    /// Least-squares k of a_lat ≈ k·v·yaw_rate.
    pub alat_per_v_yaw: Option<f64>,
    /// Share of cornering samples where a_lat and v·yaw_rate have the same sign.
    pub alat_yaw_sign_agreement: Option<f64>,
    /// Share of cornering samples where yaw_rate turns the way the x/y path turns.
    pub yaw_path_sign_agreement: Option<f64>,
    /// Share of cornering samples where a_lat turns the way the x/y path turns.
    pub alat_path_sign_agreement: Option<f64>,
    /// Share of cornering samples where the course (clockwise) turns the way the x/y path
    /// turns, −χ̇ against the path's counter-clockwise turning rate.
    pub course_path_sign_agreement: Option<f64>,
    /// Least-squares k of −χ̇ ≈ k·(the path's turning rate) over cornering samples.
    pub course_per_path_turn: Option<f64>,
    /// Share of samples with a negative speed.
    pub negative_speed_share: f64,
    /// 99th percentile of throttle.
    pub throttle_p99: Option<f64>,
}

/// Samples this fast are moving [m/s, in the map's units].
const MOVING: f64 = 5.0;
/// Cornering samples: |v·yaw_rate| above this [m/s²].
const CORNERING: f64 = 2.0;

fn entry(map: &ChannelMap, sig: Signal) -> String {
    match map.signals.get(&sig) {
        Some(s) => format!("[{}] {}:{}", sig.key(), s.topic, s.field),
        None => format!("[{}]", sig.key()),
    }
}

fn scale_of(map: &ChannelMap, sig: Signal) -> f64 {
    map.signals.get(&sig).map_or(1.0, |s| s.scale)
}

/// A ratio near `target` (within 25 %).
fn near(k: f64, target: f64) -> bool {
    k.is_finite() && (k / target - 1.0).abs() < 0.25
}

fn share(hits: usize, n: usize) -> Option<f64> {
    (n > 0).then(|| hits as f64 / n as f64)
}

/// Measures the consistency ratios of a session's telemetry.
pub fn consistency(tel: &Telemetry) -> Consistency {
    consistency_of(&tel.t, &tel.cols)
}

/// Measures the consistency ratios of aligned columns (times `t` [s], SI values per
/// signal, each of the length of `t`): a session's telemetry or one lap cut from it.
pub fn consistency_of(t: &[f64], cols: &BTreeMap<Signal, Vec<f64>>) -> Consistency {
    let col = |s: Signal| cols.get(&s).map(|v| v.as_slice());
    let v = col(Signal::Speed).unwrap_or(&[]);
    let n = t.len().min(v.len());
    let mut c = Consistency {
        negative_speed_share: v.iter().filter(|x| **x < -0.5).count() as f64 / n.max(1) as f64,
        ..Consistency::default()
    };
    // Δv against ∫a_long dt over ½-s windows of moving samples.
    if let Some(al) = col(Signal::AccelLong) {
        let (mut sxy, mut sxx) = (0.0, 0.0);
        let mut i = 0;
        while i + 1 < n {
            let mut j = i;
            let mut integral = 0.0;
            while j + 1 < n && t[j] - t[i] < 0.5 {
                integral += 0.5 * (al[j] + al[j + 1]) * (t[j + 1] - t[j]);
                j += 1;
            }
            if j > i && v[i].abs() > MOVING && v[j].abs() > MOVING && integral.abs() > 0.5 {
                sxy += (v[j].abs() - v[i].abs()) * integral;
                sxx += integral * integral;
            }
            i = j.max(i + 1);
        }
        c.dv_per_along = (sxx > 0.0).then(|| sxy / sxx);
    }
    let yaw = col(Signal::YawRate);
    let alat = col(Signal::AccelLat);
    // The x/y path's turning rate, from headings ½ s apart.
    let path_turn: Option<Vec<f64>> = match (col(Signal::X), col(Signal::Y)) {
        (Some(x), Some(y)) => {
            let k = ((0.25 / median_step(t)).round() as usize).max(1);
            let heading = |i: usize| {
                let (a, b) = (i.saturating_sub(k), (i + k).min(n - 1));
                (y[b] - y[a]).atan2(x[b] - x[a])
            };
            Some(
                (0..n)
                    .map(|i| {
                        let (a, b) = (i.saturating_sub(k), (i + k).min(n - 1));
                        if b <= a || t[b] <= t[a] {
                            return 0.0;
                        }
                        let mut d = heading(b) - heading(a);
                        while d > std::f64::consts::PI {
                            d -= std::f64::consts::TAU;
                        }
                        while d < -std::f64::consts::PI {
                            d += std::f64::consts::TAU;
                        }
                        d / (t[b] - t[a])
                    })
                    .collect(),
            )
        }
        _ => None,
    };
    if let (Some(w), Some(a)) = (yaw, alat) {
        let (mut sxy, mut sxx, mut agree, mut m) = (0.0, 0.0, 0, 0);
        for i in 0..n {
            let vw = v[i].abs() * w[i];
            if v[i].abs() > MOVING && vw.abs() > CORNERING {
                sxy += a[i] * vw;
                sxx += vw * vw;
                m += 1;
                agree += usize::from(a[i].signum() == vw.signum());
            }
        }
        c.alat_per_v_yaw = (sxx > 0.0).then(|| sxy / sxx);
        c.alat_yaw_sign_agreement = share(agree, m);
    }
    if let Some(turn) = &path_turn {
        // Cornering by the path itself: |v·turn| above the threshold.
        let cornering = |i: usize| v[i].abs() > MOVING && (v[i].abs() * turn[i]).abs() > CORNERING;
        if let Some(w) = yaw {
            let (mut agree, mut m) = (0, 0);
            for i in (0..n).filter(|&i| cornering(i) && w[i] != 0.0) {
                m += 1;
                agree += usize::from(w[i].signum() == turn[i].signum());
            }
            c.yaw_path_sign_agreement = share(agree, m);
        }
        if let Some(a) = alat {
            let (mut agree, mut m) = (0, 0);
            for i in (0..n).filter(|&i| cornering(i) && a[i] != 0.0) {
                m += 1;
                agree += usize::from(a[i].signum() == turn[i].signum());
            }
            c.alat_path_sign_agreement = share(agree, m);
        }
        if let Some(chi) = col(Signal::Course) {
            // −χ̇ over the path's own ½-s spans (the course is unwrapped on reading).
            let k = ((0.25 / median_step(t)).round() as usize).max(1);
            let (mut agree, mut m, mut sxy, mut sxx) = (0, 0, 0.0, 0.0);
            for i in (0..n).filter(|&i| cornering(i)) {
                let (a, b) = (i.saturating_sub(k), (i + k).min(n - 1));
                if b <= a || t[b] <= t[a] {
                    continue;
                }
                let rate = -(chi[b] - chi[a]) / (t[b] - t[a]);
                if !rate.is_finite() || rate == 0.0 {
                    continue;
                }
                m += 1;
                agree += usize::from(rate.signum() == turn[i].signum());
                sxy += rate * turn[i];
                sxx += turn[i] * turn[i];
            }
            c.course_path_sign_agreement = share(agree, m);
            c.course_per_path_turn = (sxx > 0.0).then(|| sxy / sxx);
        }
    }
    if let Some(th) = col(Signal::Throttle) {
        let mut s: Vec<f64> = th.iter().copied().filter(|x| x.is_finite()).collect();
        s.sort_by(f64::total_cmp);
        c.throttle_p99 = s.get(((s.len() as f64 - 1.0) * 0.99) as usize).copied();
    }
    c
}

/// A scale as a user would write it: up to 10 significant digits, no trailing zeros.
fn short(x: f64) -> String {
    let s = format!("{x:.10}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

fn median_step(t: &[f64]) -> f64 {
    let mut d: Vec<f64> = t
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.0)
        .collect();
    d.sort_by(f64::total_cmp);
    d.get(d.len() / 2).copied().unwrap_or(0.01)
}

/// The conventions the telemetry read through `map` breaks (empty: none).
pub fn check(tel: &Telemetry, map: &ChannelMap) -> (Consistency, Vec<Finding>) {
    let c = consistency(tel);
    let out = findings(&c, map);
    (c, out)
}

/// The conventions that measured ratios `c` show broken, each with the fix to put in
/// `map` (empty: none).
pub fn findings(c: &Consistency, map: &ChannelMap) -> Vec<Finding> {
    let mut out = Vec::new();
    let mut add = |signal: Signal, problem: String, fix: String| {
        out.push(Finding {
            signal,
            entry: entry(map, signal),
            problem,
            fix,
        })
    };
    let rescale = |sig: Signal, by: f64| {
        format!(
            "scale = {} in [{}]",
            short(scale_of(map, sig) * by),
            sig.key()
        )
    };
    let or_unit = |sig: Signal, by: f64, unit: &str| {
        if scale_of(map, sig) == 1.0 {
            format!("unit = \"{unit}\" in [{}]", sig.key())
        } else {
            format!(
                "{} (or unit = \"{unit}\" with the scale removed)",
                rescale(sig, by)
            )
        }
    };
    if c.negative_speed_share > 0.5 {
        add(
            Signal::Speed,
            format!(
                "speed is negative in {:.0} % of the samples",
                100.0 * c.negative_speed_share
            ),
            rescale(Signal::Speed, -1.0),
        );
    }
    let (kl, ky) = (c.dv_per_along, c.alat_per_v_yaw);
    let g = 9.80665;
    let kmh = 3.6;
    let mph = 2.236_936_292_054_402;
    match (kl, ky) {
        // Speed too large by a unit factor: dv/dt = f·a_long and v·yaw_rate = f·a_lat.
        (Some(k), y)
            if [kmh, mph].iter().any(|f| near(k, *f)) && y.is_none_or(|y| near(1.0 / y, k)) =>
        {
            let (f, unit) = if near(k, kmh) {
                (kmh, "km/h")
            } else {
                (mph, "mph")
            };
            add(
                Signal::Speed,
                format!("speed changes {k:.2} times faster than accel_long integrates: it looks like {unit} read as m/s"),
                or_unit(Signal::Speed, 1.0 / f, unit),
            );
        }
        // Accelerations too small by g.
        (Some(k), y) if near(k, g) && y.is_none_or(|y| near(1.0 / y, g)) => {
            for sig in [Signal::AccelLong, Signal::AccelLat] {
                add(
                    sig,
                    format!("speed changes {k:.2} times faster than accel_long integrates: the accelerations look like g read as m/s²"),
                    or_unit(sig, g, "g"),
                );
            }
        }
        (_, Some(y)) if near(y, std::f64::consts::PI / 180.0) => {
            add(
                Signal::YawRate,
                format!(
                    "a_lat is {y:.4} × v·yaw_rate: the yaw rate looks like deg/s read as rad/s"
                ),
                rescale(Signal::YawRate, std::f64::consts::PI / 180.0),
            );
        }
        _ => {}
    }
    // Signs (ISO 8855: a_lat and yaw rate > 0 turning left). The path, when logged,
    // says which of the two is flipped.
    let flipped = |agreement: Option<f64>| agreement.is_some_and(|a| a < 0.3);
    let iso = "ISO 8855: left-hand corners positive";
    match (
        flipped(c.alat_yaw_sign_agreement),
        c.alat_path_sign_agreement,
        c.yaw_path_sign_agreement,
    ) {
        (_, Some(a), _) if flipped(Some(a)) => add(
            Signal::AccelLat,
            format!("a_lat turns against the x/y path in {:.0} % of the cornering samples ({iso})", 100.0 * (1.0 - a)),
            rescale(Signal::AccelLat, -1.0),
        ),
        (_, _, Some(w)) if flipped(Some(w)) => add(
            Signal::YawRate,
            format!("the yaw rate turns against the x/y path in {:.0} % of the cornering samples ({iso})", 100.0 * (1.0 - w)),
            rescale(Signal::YawRate, -1.0),
        ),
        (true, a, w) => add(
            Signal::AccelLat,
            format!(
                "a_lat and v·yaw_rate disagree in sign in {:.0} % of the cornering samples ({iso}); {}",
                100.0 * (1.0 - c.alat_yaw_sign_agreement.unwrap_or(0.0)),
                match (a, w) {
                    (None, None) => "with no x/y path to tell which is flipped".to_string(),
                    (a, w) => format!(
                        "the x/y path does not tell which is flipped (its turns agree in sign with a_lat in {}, with the yaw rate in {} of the cornering samples)",
                        a.map_or("none".into(), |a| format!("{:.0} %", 100.0 * a)),
                        w.map_or("none".into(), |w| format!("{:.0} %", 100.0 * w)),
                    ),
                }
            ),
            format!(
                "{} (or, if a_lat is left-positive, negate the scale of [yaw_rate])",
                rescale(Signal::AccelLat, -1.0)
            ),
        ),
        _ => {}
    }
    // The course: clockwise from north, in radians once read.
    match (c.course_path_sign_agreement, c.course_per_path_turn) {
        (Some(a), _) if flipped(Some(a)) => add(
            Signal::Course,
            format!("the course turns against the x/y path in {:.0} % of the cornering samples (a course is clockwise from north, a compass bearing)", 100.0 * (1.0 - a)),
            rescale(Signal::Course, -1.0),
        ),
        (_, Some(k)) if near(k, 180.0 / std::f64::consts::PI) => add(
            Signal::Course,
            format!("the course turns {k:.1} times faster than the x/y path: it looks like degrees read as radians"),
            or_unit(Signal::Course, std::f64::consts::PI / 180.0, "deg"),
        ),
        (_, Some(k)) if near(k, std::f64::consts::PI / 180.0) => add(
            Signal::Course,
            format!("the course turns {k:.4} times as fast as the x/y path: it looks like radians read as degrees"),
            or_unit(Signal::Course, 180.0 / std::f64::consts::PI, "rad"),
        ),
        _ => {}
    }
    if let Some(p) = c.throttle_p99.filter(|p| *p > 1.5) {
        add(
            Signal::Throttle,
            format!("throttle reaches {p:.1}: it looks like percent read as a fraction"),
            or_unit(Signal::Throttle, 0.01, "%"),
        );
    }
    out
}
