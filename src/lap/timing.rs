//! Lap timing: when the car crossed the start/finish line, from the best source the
//! session has. In order of preference:
//!
//! 1. the lap signal, when it is an event stream (a beacon or the logger's own timing:
//!    about one message per lap, each stamped at its crossing) — the message times;
//! 2. the lap signal as a periodic counter: it tells which lap it is, and each crossing
//!    is found on the x/y path near the counter's change (never quantised to the counter's
//!    rate; a slow counter such as MoTeC's 1 Hz `Lap Number` changes seconds after the
//!    line); without a path, a fast counter (≤ [`FAST_COUNTER_S`] between messages) is
//!    taken at its changes and a slow one is kept there with the uncertainty reported;
//! 3. the x/y path crossing a start/finish line (given in the map, else through the first
//!    sample's position, across its heading);
//! 4. a lap-distance signal that resets at the line;
//! 5. otherwise the whole file is one lap.
//!
//! Crossing times are interpolated between samples (seconds since the first base
//! sample); [`super::segment`] splits the session there.

use serde::Serialize;

use crate::ingest::map::{default_half_width, StartLine};
use crate::ingest::{Signal, Telemetry};
use crate::numeric::interp;

/// Without an x/y path, a counter whose messages are at most this far apart [s] (100 Hz
/// and faster) is taken as is; a slower one is reported as uncertain. With a path, every
/// counter's crossings are refined on it (sub-sample).
pub const FAST_COUNTER_S: f64 = 0.011;

/// Crossings closer than this in time are one crossing [s].
const MIN_LAP_S: f64 = 5.0;

/// Where the crossing times came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TimingSource {
    /// Lap-signal messages stamped at each crossing.
    Beacon,
    /// A fast lap counter's changes.
    Counter,
    /// A slow lap counter's changes, each crossing found on the x/y path near it.
    CounterXy,
    /// A slow lap counter's changes, no path to refine them: quantised to its rate.
    CounterQuantised,
    /// The x/y path crossing the start/finish line.
    Xy,
    /// A lap-distance signal resetting at the line.
    DistanceReset,
    /// No timing: the whole file is one lap.
    None,
}

/// One crossing of the line.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Crossing {
    /// Time since the first base sample [s].
    pub t_s: f64,
    /// The number of the lap that starts here.
    pub lap: i64,
}

/// The crossings of a session and how they were found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LapTiming {
    pub source: TimingSource,
    /// The number of the segment before the first crossing.
    pub first_lap: i64,
    pub crossings: Vec<Crossing>,
    /// The line used (x/y sources), for the report.
    pub line: Option<StartLine>,
    /// What a user should know (e.g. a slow counter left unrefined).
    pub note: Option<String>,
}

/// The crossings of a session; `line` is the start/finish line when the map gives one.
pub fn crossings(tel: &Telemetry, line: Option<&StartLine>) -> LapTiming {
    let xy = match (tel.col(Signal::X), tel.col(Signal::Y)) {
        (Some(x), Some(y)) => Some((x, y)),
        _ => None,
    };
    if let Some(ev) = tel.lap_events.as_deref().filter(|e| !e.is_empty()) {
        return from_lap_signal(tel, ev, xy, line);
    }
    if let Some((x, y)) = xy {
        let line = line.copied().or_else(|| line_at(&tel.t, x, y, tel.t[0]));
        if let Some(line) = line {
            let c = xy_crossings(&tel.t, x, y, &line, None);
            if !c.is_empty() {
                return LapTiming {
                    source: TimingSource::Xy,
                    first_lap: 0,
                    crossings: numbered(&c, 1),
                    line: Some(line),
                    note: None,
                };
            }
        }
    }
    if let Some(d) = tel.col(Signal::Distance) {
        let c = distance_resets(&tel.t, d, tel.req(Signal::Speed));
        if !c.is_empty() {
            return LapTiming {
                source: TimingSource::DistanceReset,
                first_lap: 0,
                crossings: numbered(&c, 1),
                line: None,
                note: None,
            };
        }
    }
    LapTiming {
        source: TimingSource::None,
        first_lap: 0,
        crossings: Vec::new(),
        line: None,
        note: None,
    }
}

fn numbered(times: &[f64], first: i64) -> Vec<Crossing> {
    times
        .iter()
        .enumerate()
        .map(|(i, &t_s)| Crossing {
            t_s,
            lap: first + i as i64,
        })
        .collect()
}

/// Crossings from the lap signal's own messages (time since the first base sample [s],
/// value).
fn from_lap_signal(
    tel: &Telemetry,
    ev: &[(f64, f64)],
    xy: Option<(&[f64], &[f64])>,
    line: Option<&StartLine>,
) -> LapTiming {
    let (t0, t1) = (tel.t[0], tel.t[tel.t.len() - 1]);
    // Changes of the counter inside the telemetry's span.
    let changes: Vec<(usize, Crossing)> = (1..ev.len())
        .filter(|&j| ev[j].1.round() != ev[j - 1].1.round())
        .map(|j| {
            (
                j,
                Crossing {
                    t_s: ev[j].0,
                    lap: ev[j].1.round() as i64,
                },
            )
        })
        .filter(|(_, c)| c.t_s > t0 && c.t_s < t1)
        .collect();
    let first_lap = ev
        .iter()
        .take_while(|e| e.0 <= t0)
        .last()
        .unwrap_or(&ev[0])
        .1
        .round() as i64;
    let mut timing = LapTiming {
        source: TimingSource::Counter,
        first_lap,
        crossings: changes.iter().map(|(_, c)| *c).collect(),
        line: None,
        note: None,
    };
    // A beacon has about one message per lap; a counter repeats its value.
    if ev.len() <= 2 * (changes.len() + 1) {
        timing.source = TimingSource::Beacon;
        return timing;
    }
    let gaps: Vec<f64> = ev.windows(2).map(|w| w[1].0 - w[0].0).collect();
    let period = median(&gaps);
    if period <= FAST_COUNTER_S && xy.is_none() {
        return timing;
    }
    let derived = line.is_none();
    let line = match (xy, line) {
        (Some(_), Some(l)) => Some(*l),
        // Where the car was halfway between the counter's last message of the old lap
        // and its first of the new one (the crossing lies between them unless the
        // logger adds latency).
        (Some((x, y)), None) => changes
            .first()
            .and_then(|&(j, c)| line_at(&tel.t, x, y, 0.5 * (ev[j - 1].0 + c.t_s))),
        _ => None,
    };
    match (xy, line) {
        (Some((x, y)), Some(line)) => {
            // The true crossing precedes the change by up to a period plus the logger's
            // latency; look a few periods back (and a little ahead).
            let window = (3.0 * period + 2.0, period + 1.0);
            let mut refined = 0;
            for c in &mut timing.crossings {
                let near = xy_crossings(
                    &tel.t,
                    x,
                    y,
                    &line,
                    Some((c.t_s - window.0, c.t_s + window.1)),
                );
                if let Some(&t) = near
                    .iter()
                    .min_by(|a, b| (*a - c.t_s).abs().total_cmp(&(*b - c.t_s).abs()))
                {
                    c.t_s = t;
                    refined += 1;
                }
            }
            timing.source = TimingSource::CounterXy;
            timing.line = Some(line);
            let mut notes = Vec::new();
            if derived && period > 0.1 {
                notes.push(format!(
                    "the counter changes every {period:.2} s, so the line was taken where the car was at its first change: \
                     laps are timed there, which can differ from the official line's lap times by a tenth of a second; \
                     give the line as [start_line] in the map"
                ));
            }
            if refined < timing.crossings.len() {
                notes.push(format!(
                    "{} of {} counter changes had no x/y crossing of the line nearby and stay at the change",
                    timing.crossings.len() - refined,
                    timing.crossings.len()
                ));
            }
            timing.note = (!notes.is_empty()).then(|| notes.join("; "));
        }
        _ => {
            timing.source = TimingSource::CounterQuantised;
            timing.note = Some(format!(
                "the lap counter changes every {period:.2} s and no x/y path is mapped: crossing times are uncertain by up to {period:.2} s plus the logger's latency"
            ));
        }
    }
    timing
}

fn median(v: &[f64]) -> f64 {
    let mut a: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if a.is_empty() {
        return 0.0;
    }
    a.sort_by(f64::total_cmp);
    a[a.len() / 2]
}

/// The line through the path's position at time `at`, across its direction of travel
/// there (from the positions 1 s either side).
fn line_at(t: &[f64], x: &[f64], y: &[f64], at: f64) -> Option<StartLine> {
    let p = |q: f64| (interp::linear(t, x, &[q])[0], interp::linear(t, y, &[q])[0]);
    let (x0, y0) = p(at);
    let (xa, ya) = p(at - 1.0);
    let (xb, yb) = p(at + 1.0);
    let (dx, dy) = (xb - xa, yb - ya);
    if !(x0.is_finite() && y0.is_finite()) || dx.hypot(dy) < 1.0 {
        return None;
    }
    Some(StartLine {
        x_m: x0,
        y_m: y0,
        heading_deg: dy.atan2(dx).to_degrees(),
        half_width_m: default_half_width(),
    })
}

/// Forward crossings of `line` by the path (x, y)(t), interpolated between samples, at
/// least [`MIN_LAP_S`] apart; only inside `window` when given.
fn xy_crossings(
    t: &[f64],
    x: &[f64],
    y: &[f64],
    line: &StartLine,
    window: Option<(f64, f64)>,
) -> Vec<f64> {
    let (sin, cos) = line.heading_deg.to_radians().sin_cos();
    let along = |i: usize| (x[i] - line.x_m) * cos + (y[i] - line.y_m) * sin;
    let across = |i: usize| -(x[i] - line.x_m) * sin + (y[i] - line.y_m) * cos;
    let (lo, hi) = match window {
        Some((a, b)) => (
            t.partition_point(|&q| q < a).max(1),
            t.partition_point(|&q| q <= b),
        ),
        None => (1, t.len()),
    };
    let mut out: Vec<f64> = Vec::new();
    for i in lo..hi.min(t.len()) {
        let (d0, d1) = (along(i - 1), along(i));
        if !(d0 < 0.0 && d1 >= 0.0) || across(i).abs() > line.half_width_m {
            continue;
        }
        let f = -d0 / (d1 - d0);
        let tc = t[i - 1] + f * (t[i] - t[i - 1]);
        if out.last().is_none_or(|&p| tc - p >= MIN_LAP_S) {
            out.push(tc);
        }
    }
    out
}

/// Times where a lap distance d resets (falls by more than half of its last value, and
/// at least 100 m), back-extrapolated to where it was 0.
fn distance_resets(t: &[f64], d: &[f64], v: &[f64]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for i in 1..d.len() {
        let drop = d[i - 1] - d[i];
        if drop > 100.0 && drop > 0.5 * d[i - 1] {
            let back = if v[i] > 0.5 {
                d[i].max(0.0) / v[i]
            } else {
                0.0
            };
            let tc = (t[i] - back).max(t[i - 1]);
            if out.last().is_none_or(|&p| tc - p >= MIN_LAP_S) {
                out.push(tc);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A car going round a circle of radius 100 m at 20 m/s, sampled at `hz`, starting
    /// at angle −π/2 + 0.1 (just past the bottom point, heading +x).
    fn circle(hz: f64, laps: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let (r, v) = (100.0, 20.0);
        let n = (laps * 2.0 * std::f64::consts::PI * r / v * hz) as usize;
        let t: Vec<f64> = (0..n).map(|i| i as f64 / hz).collect();
        let a = |q: f64| -std::f64::consts::FRAC_PI_2 + 0.1 + v * q / r;
        let x = t.iter().map(|&q| r * a(q).cos()).collect();
        let y = t.iter().map(|&q| r * a(q).sin() + r).collect();
        (t, x, y)
    }

    #[test]
    fn xy_crossings_are_interpolated_between_samples() {
        let (t, x, y) = circle(10.0, 3.2);
        // The bottom point (0, 0), heading +x: crossed at angle −π/2 + 2πk, i.e. when
        // v·t/r = 2πk − 0.1.
        let line = StartLine {
            x_m: 0.0,
            y_m: 0.0,
            heading_deg: 0.0,
            half_width_m: 30.0,
        };
        let c = xy_crossings(&t, &x, &y, &line, None);
        assert_eq!(c.len(), 3);
        for (k, tc) in c.iter().enumerate() {
            let want = (2.0 * std::f64::consts::PI * (k + 1) as f64 - 0.1) * 100.0 / 20.0;
            // Linear interpolation of a chord: error well under a 0.1 s sample period.
            assert!((tc - want).abs() < 2e-3, "crossing {k}: {tc} vs {want}");
        }
    }

    #[test]
    fn distance_resets_are_back_extrapolated() {
        let t: Vec<f64> = (0..300).map(|i| i as f64 * 0.5).collect();
        let d: Vec<f64> = t.iter().map(|&q| (20.0 * q) % 1000.0).collect();
        let v = vec![20.0; t.len()];
        let c = distance_resets(&t, &d, &v);
        assert_eq!(c.len(), 2);
        assert!(
            (c[0] - 50.0).abs() < 1e-9 && (c[1] - 100.0).abs() < 1e-9,
            "{c:?}"
        );
    }
}
