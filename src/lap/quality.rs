//! Plausibility of the data before any physics: per lap, stops, telemetry gaps, clock
//! jumps and stuck or out-of-range sensors. Each defect is either repaired within the
//! limits stated here (and reported) or makes the lap refused with the reason: a refused
//! lap is never picked as the fastest while a clean one exists, and studying it needs
//! `--accept-warnings`.
//!
//! | defect | repaired when | refused when |
//! |---|---|---|
//! | stop (speed < [`STOP_SPEED_MPS`]) | never | longer than [`MAX_STOP_S`] |
//! | gap in any signal (> 0.25 s and 5 periods) | up to [`MAX_REPAIRED_GAP_S`], interpolated | longer |
//! | block of samples stamped early or late | matched by a jump back within 1000 samples: re-stamped | unmatched |
//! | out-of-range samples ([`RANGES`]) | runs of at most [`MAX_SPIKE_RUN`] samples, interpolated | longer runs |
//! | stuck sensor (a required signal constant over the lap) | never | always |

use crate::ingest::{Signal, Telemetry};

/// Below this speed the car is stopped [m/s].
pub const STOP_SPEED_MPS: f64 = 1.0;
/// A lap with a stop longer than this is refused [s]: the grid's lap time (Σ Δs/v) would
/// leave the stop out while the clock counts it.
pub const MAX_STOP_S: f64 = 2.0;
/// Gaps up to this long are interpolated (and reported); longer ones refuse the lap [s].
pub const MAX_REPAIRED_GAP_S: f64 = 0.5;
/// Out-of-range runs of at most this many samples are spikes, interpolated.
pub const MAX_SPIKE_RUN: usize = 3;

/// The plausible range of each checked signal (SI after the map's scale).
pub const RANGES: [(Signal, f64, f64); 4] = [
    (Signal::Speed, -1.0, 120.0),
    (Signal::AccelLong, -80.0, 80.0),
    (Signal::AccelLat, -80.0, 80.0),
    (Signal::Throttle, -0.05, 1.05),
];

/// An out-of-range stretch of one signal, found on the whole session.
#[derive(Debug, Clone, PartialEq)]
pub struct OutOfRange {
    pub signal: Signal,
    /// Sample indices, inclusive.
    pub first: usize,
    pub last: usize,
    /// The most extreme value seen.
    pub worst: f64,
    /// Replaced by linear interpolation between its neighbours.
    pub repaired: bool,
    /// The range it was checked against (after the signal's calibration).
    pub lo: f64,
    pub hi: f64,
}

/// The range of `sig` on this session: [`RANGES`], with the throttle's taken relative to
/// its calibrated full-throttle reading (the 99th percentile of the moving samples, as
/// the grip-limited set calibrates it): a pedal sensor that reads 107 % at wide open and
/// calibrates to full throttle there is no fault.
pub fn range_of(tel: &Telemetry, sig: Signal, lo: f64, hi: f64) -> (f64, f64) {
    if sig != Signal::Throttle {
        return (lo, hi);
    }
    let (Some(th), Some(v)) = (tel.col(Signal::Throttle), tel.col(Signal::Speed)) else {
        return (lo, hi);
    };
    // The grip-limited set's own calibration, at its default speed floor.
    let cal = super::grip::throttle::calibrate(th, v, &super::GripOptions::default());
    let full = cal.full_throttle;
    if full > 1.0 && full < 2.0 {
        (lo * full, hi * full)
    } else {
        (lo, hi)
    }
}

/// Finds the out-of-range stretches of [`RANGES`] and interpolates the short ones (at
/// most [`MAX_SPIKE_RUN`] samples with in-range neighbours on both sides), before the
/// distance is integrated.
pub fn repair_spikes(tel: &mut Telemetry) -> Vec<OutOfRange> {
    let mut out = Vec::new();
    for (sig, lo, hi) in RANGES {
        let (lo, hi) = range_of(tel, sig, lo, hi);
        let Some(col) = tel.cols.get_mut(&sig) else {
            continue;
        };
        let bad = |x: f64| !(lo..=hi).contains(&x) || !x.is_finite();
        let n = col.len();
        let mut i = 0;
        while i < n {
            if !bad(col[i]) {
                i += 1;
                continue;
            }
            let first = i;
            while i < n && bad(col[i]) {
                i += 1;
            }
            let last = i - 1;
            let worst = col[first..=last]
                .iter()
                .copied()
                .max_by(|a, b| a.abs().total_cmp(&b.abs()))
                .unwrap_or(f64::NAN);
            let short = last + 1 - first <= MAX_SPIKE_RUN && first > 0 && last + 1 < n;
            if short {
                let (a, b) = (col[first - 1], col[last + 1]);
                let (ta, tb) = (tel.t[first - 1], tel.t[last + 1]);
                for (x, t) in col[first..=last].iter_mut().zip(&tel.t[first..=last]) {
                    let w = if tb > ta { (t - ta) / (tb - ta) } else { 0.5 };
                    *x = a + w * (b - a);
                }
            }
            out.push(OutOfRange {
                signal: sig,
                first,
                last,
                worst,
                repaired: short,
                lo,
                hi,
            });
        }
    }
    out
}

/// Where a signal comes from, for messages that say what to check.
fn entry(tel: &Telemetry, sig: Signal) -> String {
    tel.resolved
        .iter()
        .find(|r| r.signal == sig)
        .map(|r| format!("the map's {} entry ({}:{})", sig.key(), r.topic, r.field))
        .unwrap_or_else(|| format!("the map's {} entry", sig.key()))
}

/// Checks one lap (its samples `lap.first..=lap.last`, times `t0..t1` since the file's
/// first sample) and fills its `repairs` and `refusals`.
pub fn check_lap(tel: &Telemetry, s: &[f64], spikes: &[OutOfRange], lap: &mut super::LapInfo) {
    let (a, b) = (lap.first, lap.last.max(lap.first));
    let (t0, t1) = (lap.start_s, lap.start_s + lap.time_s);
    let s0 = s[a];
    let at = |i: usize| s[i.min(s.len() - 1)] - s0;
    let s_at_t = |t: f64| {
        let i = tel.t.partition_point(|&q| q < t).min(s.len() - 1);
        at(i)
    };
    let (repairs, refusals) = (&mut lap.repairs, &mut lap.refusals);

    // Stops.
    let v = tel.req(Signal::Speed);
    let mut i = a;
    while i <= b {
        if v[i] >= STOP_SPEED_MPS {
            i += 1;
            continue;
        }
        let start = i;
        while i <= b && v[i] < STOP_SPEED_MPS {
            i += 1;
        }
        let end = (i).min(b);
        let dur = tel.t[end] - tel.t[start];
        if dur > MAX_STOP_S {
            refusals.push(format!(
                "a {dur:.1} s stop (speed below {STOP_SPEED_MPS} m/s) at s = {:.0} m, \
                 {:.1} s into the lap: the grid's lap time would leave it out of the \
                 comparison while the clock counts it",
                at(start),
                tel.t[start] - t0
            ));
        }
    }

    // Gaps of any signal.
    for g in tel.gaps.iter().filter(|g| g.t_s >= t0 && g.t_s < t1) {
        let sigs: Vec<&str> = g.signals.iter().map(|s| s.key()).collect();
        let what = format!(
            "a {:.2} s gap in {} at s = {:.0} m",
            g.dur_s,
            sigs.join(", "),
            s_at_t(g.t_s)
        );
        if g.dur_s <= MAX_REPAIRED_GAP_S {
            repairs.push(format!(
                "{what}, interpolated (at most {MAX_REPAIRED_GAP_S} s is)"
            ));
        } else {
            let moved = s_at_t(g.t_s + g.dur_s) - s_at_t(g.t_s);
            refusals.push(format!(
                "{what} ({moved:.0} m without samples): interpolating across it would make \
                 that part of the lap up (at most {MAX_REPAIRED_GAP_S} s is interpolated)"
            ));
        }
    }

    // Clock blocks.
    for c in tel.clock.iter().filter(|c| c.t_s >= t0 && c.t_s < t1) {
        let sigs: Vec<&str> = c.signals.iter().map(|s| s.key()).collect();
        if c.repaired {
            repairs.push(format!(
                "{} samples of {} stamped {:.3} s {} at s = {:.0} m, re-stamped (the clock \
                 jumped and came back)",
                c.samples,
                sigs.join(", "),
                c.offset_s.abs(),
                if c.offset_s < 0.0 { "early" } else { "late" },
                s_at_t(c.t_s)
            ));
        } else {
            refusals.push(format!(
                "the clock of {} steps back {:.3} s at s = {:.0} m and does not come back \
                 within 1000 samples: the samples after it cannot be placed in time",
                sigs.join(", "),
                c.offset_s.abs(),
                s_at_t(c.t_s)
            ));
        }
    }

    // Out-of-range stretches.
    for o in spikes.iter().filter(|o| o.last >= a && o.first <= b) {
        let n = o.last + 1 - o.first;
        // At most 3 decimals (a calibrated range is the stated one times full throttle).
        let r3 = |x: f64| (x * 1e3).round() / 1e3;
        let (lo, hi) = (r3(o.lo), r3(o.hi));
        let what = format!(
            "{n} sample{} of {} out of its range {lo}..{hi} (up to {}) at s = {:.0} m",
            if n == 1 { "" } else { "s" },
            o.signal.key(),
            o.worst,
            at(o.first.max(a))
        );
        if o.repaired {
            repairs.push(format!("{what}, interpolated as a spike"));
        } else {
            refusals.push(format!(
                "{what}: more than {MAX_SPIKE_RUN} in a row is no spike; check {}",
                entry(tel, o.signal)
            ));
        }
    }

    // Stuck sensors.
    for sig in [
        Signal::Speed,
        Signal::AccelLong,
        Signal::AccelLat,
        Signal::Throttle,
    ] {
        let Some(col) = tel.col(sig) else { continue };
        let part = &col[a..=b];
        let (lo, hi) = part
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
                (l.min(x), h.max(x))
            });
        if part.len() > 10 && hi - lo <= 1e-9 * hi.abs().max(1.0) {
            let why = if sig == Signal::Throttle {
                "; every sample would count as grip-limited"
            } else {
                ""
            };
            refusals.push(format!(
                "{} is constant at {lo:.3} over the whole lap (a dead or disconnected \
                 sensor?){why}; check {}",
                sig.key(),
                entry(tel, sig)
            ));
        }
    }
}
