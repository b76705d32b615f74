//! The full-throttle level of a log, calibrated from its own throttle distribution: the
//! [`FULL_THROTTLE_QUANTILE`] of the throttle over the moving samples (a car spends a
//! large share of a lap at full throttle, so the top of the distribution is the pedal
//! sensor's wide-open reading, 0.985 or 0.999 as it may be), and which samples lie near
//! full throttle in time.

use serde::Serialize;

use super::GripOptions;
use crate::numeric::stats::quantile;

/// The quantile of the throttle distribution taken as full throttle.
pub const FULL_THROTTLE_QUANTILE: f64 = 0.99;

/// The full-throttle level and the limit of the throttle rule.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ThrottleCalibration {
    /// The wide-open throttle reading (fraction).
    pub full_throttle: f64,
    /// How it was found ("99th percentile of N moving samples", or "given").
    pub source: String,
    /// Not at full throttle below this: threshold × full throttle.
    pub limit: f64,
    /// The threshold (fraction of full throttle).
    pub threshold: f64,
    /// The speed floor of the grip-limited set [m/s].
    pub min_speed_mps: f64,
    /// The transient window of the combined rule [s].
    pub transient_s: f64,
}

/// Calibrates the full-throttle level of samples (throttle, speed) as `opts` says.
pub fn calibrate(throttle: &[f64], v: &[f64], opts: &GripOptions) -> ThrottleCalibration {
    let (full, source) = match opts.full_throttle {
        Some(f) => (f, "given".to_string()),
        None => {
            let moving: Vec<f64> = throttle
                .iter()
                .zip(v)
                .filter(|(_, v)| **v > opts.min_speed_mps)
                .map(|(t, _)| *t)
                .collect();
            match quantile(moving.iter().copied(), FULL_THROTTLE_QUANTILE) {
                Some(q) if q > 0.0 => (
                    q,
                    format!(
                        "{:.0}th percentile of {} samples above {} m/s",
                        100.0 * FULL_THROTTLE_QUANTILE,
                        moving.len(),
                        opts.min_speed_mps
                    ),
                ),
                _ => (
                    1.0,
                    "1.0: no sample with a positive throttle above the speed floor".into(),
                ),
            }
        }
    };
    ThrottleCalibration {
        full_throttle: full,
        source,
        limit: opts.throttle_threshold * full,
        threshold: opts.throttle_threshold,
        min_speed_mps: opts.min_speed_mps,
        transient_s: opts.transient_s,
    }
}

/// Per sample: whether a flagged sample (e.g. at full throttle) lies within `window`
/// seconds of it (times `t` non-decreasing).
pub fn near_full(t: &[f64], full: &[bool], window: f64) -> Vec<bool> {
    let n = t.len();
    // Time since the last and until the next full-throttle sample.
    let mut since = vec![f64::INFINITY; n];
    let mut last = f64::NEG_INFINITY;
    for i in 0..n {
        if full[i] {
            last = t[i];
        }
        since[i] = t[i] - last;
    }
    let mut near = vec![false; n];
    let mut next = f64::INFINITY;
    for i in (0..n).rev() {
        if full[i] {
            next = t[i];
        }
        near[i] = since[i].min(next - t[i]) <= window;
    }
    near
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_throttle_is_the_top_of_the_distribution() {
        // Half the lap at a pedal that saturates at 0.985, the rest partial.
        let th: Vec<f64> = (0..1000)
            .map(|i| {
                if i % 2 == 0 {
                    0.985
                } else {
                    (i % 90) as f64 / 100.0
                }
            })
            .collect();
        let v = vec![40.0; th.len()];
        let c = calibrate(&th, &v, &GripOptions::default());
        assert!((c.full_throttle - 0.985).abs() < 1e-12, "{c:?}");
        assert!((c.limit - 0.97 * 0.985).abs() < 1e-12);
        let given = GripOptions {
            full_throttle: Some(1.0),
            throttle_threshold: 0.99,
            ..GripOptions::default()
        };
        let c = calibrate(&th, &v, &given);
        assert_eq!(
            (c.full_throttle, c.limit, c.source.as_str()),
            (1.0, 0.99, "given")
        );
    }

    #[test]
    fn near_full_looks_both_ways_in_time() {
        let t: Vec<f64> = (0..10).map(|i| i as f64 * 0.1).collect();
        let mut full = vec![false; 10];
        full[5] = true;
        let near = near_full(&t, &full, 0.25);
        assert_eq!(
            near,
            [false, false, false, true, true, true, true, true, false, false]
        );
    }
}
