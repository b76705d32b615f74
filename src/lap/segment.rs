//! Laps: distance s = ∫v dt (or the mapped distance), splitting the session at the line
//! crossings of [`super::timing`] (or the whole file as one lap), classification of
//! out-laps, in-laps and incomplete laps, selection of the lap to study, and extraction of
//! one lap's samples with s and t measured from its crossing.

use serde::Serialize;

use super::timing::LapTiming;
use crate::error::{Error, Result};
use crate::ingest::{Signal, Telemetry};
use crate::numeric::interp;

/// What kind of lap a segment is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LapKind {
    /// A complete lap at racing speed.
    Flying,
    /// A complete lap much slower than the fastest (cool-down, traffic, safety car).
    Slow,
    /// The first segment of the file, not a full lap (from the pit exit).
    OutLap,
    /// The last segment of the file, not a full lap (to the pit entry or the log's end).
    InLap,
    /// A segment between two line crossings whose length does not match the lap.
    Incomplete,
    /// No lap counter: the whole file is taken as one lap.
    Whole,
}

impl LapKind {
    /// Whether the segment is a full closed lap.
    pub fn complete(self) -> bool {
        matches!(self, LapKind::Flying | LapKind::Slow | LapKind::Whole)
    }
}

/// One segment of the file.
#[derive(Debug, Clone, Serialize)]
pub struct LapInfo {
    /// The lap counter's value (0 for a file without one).
    pub number: i64,
    pub kind: LapKind,
    pub complete: bool,
    /// Clock time from the first sample of the lap to the first of the next [s].
    pub time_s: f64,
    /// Distance covered [m].
    pub length_m: f64,
    /// Start time (the crossing) since the file's first sample [s].
    pub start_s: f64,
    /// Sample index range: first sample, and the closing sample (first of the next lap,
    /// or the file's last sample), inclusive.
    #[serde(skip)]
    pub first: usize,
    #[serde(skip)]
    pub last: usize,
    /// Defects of the data found in this lap and repaired within the limits of
    /// [`super::quality`] (each one sentence).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub repairs: Vec<String>,
    /// Defects beyond those limits: the lap is not studied unless the user accepts them
    /// (`--accept-warnings`), and never chosen as the fastest lap while a clean one exists.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub refusals: Vec<String>,
}

/// A complete lap ends within this distance of where it started on the GPS path [m] ...
pub const CLOSE_GAP_M: f64 = 25.0;
/// ... or within this share of its length, whichever is larger.
pub const CLOSE_GAP_SHARE: f64 = 0.02;

/// Laps slower than this factor of the fastest complete lap are `Slow`.
pub const SLOW_FACTOR: f64 = 1.07;
/// Relative length tolerance for segments to agree on the reference lap length (and for
/// short segments to add up to one lap).
pub const LENGTH_TOL: f64 = 0.02;
/// A lap whose length is off the reference by more than this share is `incomplete` (a
/// pit-lane loop, a cut, a missed stretch of data): its time is not a lap time.
pub const COMPLETE_TOL: f64 = 0.01;
/// A session whose lap lengths spread more than the distance measure's noise allows for
/// [`COMPLETE_TOL`] (a speed sensor reading a few per cent off from lap to lap, wheel
/// slip, GPS speed) widens it to [`COMPLETE_SIGMAS`] of its robust spread (1.4826·MAD of
/// at least [`SPREAD_MIN_LAPS`] inner laps within [`LENGTH_TOL`]), at most
/// [`COMPLETE_TOL_MAX`]: a lap that far off is an outlier of the noise, not a lap.
pub const COMPLETE_SIGMAS: f64 = 5.0;
pub const COMPLETE_TOL_MAX: f64 = 0.03;
pub const SPREAD_MIN_LAPS: usize = 8;

/// The lengths of the segments between two crossings (neither the file's first nor its
/// last): the laps the reference length and the spread are measured on.
fn inner_lengths(laps: &[LapInfo]) -> Vec<f64> {
    let n = laps.len();
    laps.iter()
        .enumerate()
        .filter(|(j, _)| *j > 0 && *j + 1 < n)
        .map(|(_, l)| l.length_m)
        .collect()
}

/// The tolerance of a complete lap on this session (see [`COMPLETE_SIGMAS`]) and the
/// robust relative spread of its lap lengths, when measured.
pub fn complete_tol(lengths: &[f64], reference: f64) -> (f64, Option<f64>) {
    let near: Vec<f64> = lengths
        .iter()
        .map(|l| l / reference - 1.0)
        .filter(|d| d.abs() <= LENGTH_TOL * 1.5)
        .collect();
    if near.len() < SPREAD_MIN_LAPS {
        return (COMPLETE_TOL, None);
    }
    let med = crate::numeric::stats::median(near.iter().copied()).unwrap_or(0.0);
    let mad = crate::numeric::stats::median(near.iter().map(|d| (d - med).abs())).unwrap_or(0.0);
    let sigma = 1.4826 * mad;
    (
        (COMPLETE_SIGMAS * sigma).clamp(COMPLETE_TOL, COMPLETE_TOL_MAX),
        Some(sigma),
    )
}

/// Cumulative distance of every sample [m]: the mapped distance where it advances
/// plausibly, ∫v dt (trapezoid) elsewhere, so per-lap resets of a distance signal are
/// bridged.
pub fn cumulative_distance(tel: &Telemetry) -> Vec<f64> {
    let v = tel.req(Signal::Speed);
    let d = tel.col(Signal::Distance);
    let mut s = vec![0.0; tel.t.len()];
    for i in 1..s.len() {
        let dt = tel.t[i] - tel.t[i - 1];
        let trap = 0.5 * (v[i].max(0.0) + v[i - 1].max(0.0)) * dt;
        let inc = match d {
            Some(d) => {
                let dd = d[i] - d[i - 1];
                if crate::ingest::reconcile::plausible_advance(dd, trap) {
                    dd
                } else {
                    trap
                }
            }
            None => trap,
        };
        s[i] = s[i - 1] + inc;
    }
    s
}

/// Splits the telemetry at the crossings of `timing` and classifies the segments. A
/// segment runs from one crossing to the next (the file's first and last samples close
/// the first and last segments); its time and length are measured between the
/// interpolated crossing times.
///
/// The reference lap length is the track length when known (`track_length_m`), else the
/// consensus of the segments between two crossings ([`consensus_length`]): the length
/// most of them agree with, counting runs of consecutive short segments that add up to
/// it (a spurious crossing) and multiples of it (a missed one), so no single bad segment
/// can move it. Consecutive inner segments that add up to the reference are merged into
/// one lap. Returns the laps and what the user should know (merges, a track length the
/// laps disagree with).
pub fn segment(
    tel: &Telemetry,
    s: &[f64],
    timing: &LapTiming,
    track_length_m: Option<f64>,
) -> (Vec<LapInfo>, Vec<String>) {
    let n = tel.t.len();
    let mut notes = Vec::new();
    let s_at = |t: f64| interp::linear(&tel.t, s, &[t])[0];
    // The first sample at or after time `t`.
    let at_or_after = |t: f64| tel.t.partition_point(|&q| q < t).min(n - 1);
    let mk = |number: i64, start: f64, end: f64, kind: LapKind| {
        let (first, last) = (at_or_after(start), at_or_after(end));
        LapInfo {
            number,
            kind,
            complete: kind.complete(),
            time_s: end - start,
            length_m: s_at(end) - s_at(start),
            start_s: start,
            first,
            last,
            repairs: Vec::new(),
            refusals: Vec::new(),
        }
    };
    let (t_first, t_last) = (tel.t[0], tel.t[n - 1]);
    if timing.crossings.is_empty() {
        return (vec![mk(0, t_first, t_last, LapKind::Whole)], notes);
    }
    let mut bounds: Vec<(f64, i64)> = vec![(t_first, timing.first_lap)];
    bounds.extend(timing.crossings.iter().map(|c| (c.t_s, c.lap)));
    let nseg = bounds.len();
    let mut laps: Vec<LapInfo> = (0..nseg)
        .map(|j| {
            let end = if j + 1 < nseg {
                bounds[j + 1].0
            } else {
                t_last
            };
            mk(bounds[j].1, bounds[j].0, end, LapKind::Incomplete)
        })
        .collect();
    let inner = inner_lengths(&laps);
    let consensus = consensus_length(&inner);
    let reference = match (track_length_m, consensus) {
        (Some(t), c) => {
            if let Some(c) = c.filter(|c| (c / t - 1.0).abs() > LENGTH_TOL) {
                notes.push(format!(
                    "the laps agree on {c:.0} m but the track length given is {t:.0} m; \
                     the laps are classified against {t:.0} m"
                ));
            }
            t
        }
        (None, Some(c)) => c,
        (None, None) if inner.len() == 1 => inner[0],
        (None, None) => laps.iter().map(|l| l.length_m).fold(0.0, f64::max),
    };
    // Consecutive inner segments, each short, that add up to a lap: one lap split by a
    // spurious crossing.
    let mut j = 1;
    while j + 1 < nseg.min(laps.len()) {
        let short = |l: &LapInfo| l.length_m < reference * (1.0 - LENGTH_TOL);
        if !short(&laps[j]) {
            j += 1;
            continue;
        }
        let mut k = j;
        let mut sum = 0.0;
        let mut found = None;
        while k + 1 < laps.len() && short(&laps[k]) {
            sum += laps[k].length_m;
            if (sum / reference - 1.0).abs() <= LENGTH_TOL {
                found = Some(k);
                break;
            }
            if sum > reference * (1.0 + LENGTH_TOL) {
                break;
            }
            k += 1;
        }
        match found.filter(|&k| k > j) {
            Some(k) => {
                let parts: Vec<String> = laps[j..=k]
                    .iter()
                    .map(|l| format!("{:.0} m", l.length_m))
                    .collect();
                let crossings: Vec<String> = laps[j + 1..=k]
                    .iter()
                    .map(|l| format!("{:.2} s", l.start_s))
                    .collect();
                let last = laps[k].clone();
                let merged_len: f64 = sum;
                let first_number = laps[j].number;
                let merged = LapInfo {
                    time_s: last.start_s + last.time_s - laps[j].start_s,
                    length_m: merged_len,
                    last: last.last,
                    ..laps[j].clone()
                };
                notes.push(format!(
                    "lap {first_number}: {} add up to one {merged_len:.0} m lap ({:.2} s); \
                     the crossing at {} is spurious (a beacon glitch, a pit-lane loop) and was \
                     ignored",
                    parts.join(" + "),
                    merged.time_s,
                    crossings.join(", ")
                ));
                laps.splice(j..=k, [merged]);
                j += 1;
            }
            None => j += 1,
        }
    }
    let nseg = laps.len();
    let inner = inner_lengths(&laps);
    let (tol, spread) = complete_tol(&inner, reference);
    if let (true, Some(sigma)) = (tol > COMPLETE_TOL, spread) {
        notes.push(format!(
            "the lap lengths (∫v dt) spread by {:.2} % from lap to lap (robust σ of {} laps), more than the {:.0} % rule allows for: laps within {:.2} % ({COMPLETE_SIGMAS}σ) of {reference:.0} m count as complete",
            100.0 * sigma,
            inner.len(),
            100.0 * COMPLETE_TOL,
            100.0 * tol
        ));
    }
    for (j, l) in laps.iter_mut().enumerate() {
        let matches = (l.length_m / reference - 1.0).abs() <= tol;
        let edge = j == 0 || j + 1 == nseg;
        // A segment at the file's edge is a full lap only if it matches closely and the
        // file actually crosses the line there (single-segment files are one lap).
        let edge_full = (l.length_m / reference - 1.0).abs() <= 0.005 && nseg > 1;
        l.kind = if nseg == 1 {
            LapKind::Whole
        } else if !edge && matches || edge && edge_full {
            LapKind::Flying
        } else if j == 0 {
            LapKind::OutLap
        } else if j + 1 == nseg {
            LapKind::InLap
        } else {
            LapKind::Incomplete
        };
        l.complete = l.kind.complete();
    }
    // A lap ends where it started: with a GPS path, a complete lap whose end lies far from
    // its start was not cut at the line twice (a logger's lap field that drops to 0 in the
    // pit lane, a session that ends mid-lap), whatever its length says.
    if let (Some(x), Some(y)) = (tel.col(Signal::X), tel.col(Signal::Y)) {
        for l in laps.iter_mut().filter(|l| l.complete) {
            let at = |c: &[f64], t: f64| interp::linear(&tel.t, c, &[t])[0];
            let (t0, t1) = (l.start_s, l.start_s + l.time_s);
            let gap = (at(x, t1) - at(x, t0)).hypot(at(y, t1) - at(y, t0));
            let limit = CLOSE_GAP_M.max(CLOSE_GAP_SHARE * l.length_m);
            if gap.is_finite() && gap > limit {
                notes.push(format!(
                    "lap {} ({:.0} m, {:.2} s) does not close: it ends {gap:.0} m from where it started on the GPS path (more than {limit:.0} m), so one of its crossings is not the line: not a complete lap",
                    l.number, l.length_m, l.time_s
                ));
                l.kind = LapKind::Incomplete;
                l.complete = false;
            }
        }
    }
    let best = laps
        .iter()
        .filter(|l| l.kind == LapKind::Flying)
        .map(|l| l.time_s)
        .fold(f64::INFINITY, f64::min);
    for l in &mut laps {
        if l.kind == LapKind::Flying && l.time_s > SLOW_FACTOR * best {
            l.kind = LapKind::Slow;
        }
    }
    (laps, notes)
}

/// The lap length most segments between two crossings agree with, or `None` when no two
/// do. Each candidate (a segment's length L) scores the segments within [`LENGTH_TOL`]
/// of L, the runs of consecutive shorter segments that add up to L (one lap cut by a
/// spurious crossing) and the segments of 2 L or 3 L (missed crossings). The best score
/// wins, then the most direct matches, then the longer L (a spurious crossing shortens
/// laps, never lengthens them); the result is the median of its direct matches.
pub fn consensus_length(inner: &[f64]) -> Option<f64> {
    let within = |x: f64, l: f64| (x / l - 1.0).abs() <= LENGTH_TOL;
    let mut best: Option<(usize, usize, f64)> = None;
    for &l in inner.iter().filter(|l| **l > 0.0) {
        let direct = inner.iter().filter(|&&x| within(x, l)).count();
        let multiples = inner
            .iter()
            .filter(|&&x| (2..=3).any(|k| within(x, k as f64 * l)))
            .count();
        let mut runs = 0;
        let mut sum = 0.0;
        let mut len = 0;
        for &x in inner {
            if x < l * (1.0 - LENGTH_TOL) {
                sum += x;
                len += 1;
                if within(sum, l) && len > 1 {
                    runs += 1;
                    sum = 0.0;
                    len = 0;
                } else if sum > l * (1.0 + LENGTH_TOL) {
                    sum = x;
                    len = 1;
                }
            } else {
                sum = 0.0;
                len = 0;
            }
        }
        let score = direct + runs + multiples;
        let better = match best {
            None => true,
            Some((bs, bd, bl)) => {
                (score, direct) > (bs, bd) || (score, direct) == (bs, bd) && l > bl
            }
        };
        if better {
            best = Some((score, direct, l));
        }
    }
    let (score, _, l) = best?;
    if score < 2 {
        return None;
    }
    let mut m: Vec<f64> = inner.iter().copied().filter(|&x| within(x, l)).collect();
    m.sort_by(f64::total_cmp);
    Some(m[m.len() / 2])
}

/// The lap to study: `requested` by number, else the fastest complete lap.
pub fn select<'a>(
    laps: &'a [LapInfo],
    requested: Option<i64>,
    path: &std::path::Path,
) -> Result<&'a LapInfo> {
    let complete: Vec<String> = laps
        .iter()
        .filter(|l| l.complete)
        .map(|l| l.number.to_string())
        .collect();
    match requested {
        Some(n) => {
            let l = laps.iter().find(|l| l.number == n).ok_or_else(|| {
                let all: Vec<String> = laps.iter().map(|l| l.number.to_string()).collect();
                Error::input(
                    path,
                    "lap",
                    format!("no lap {n} in the file (laps: {})", all.join(", ")),
                )
            })?;
            if !l.complete {
                return Err(Error::input(
                    path,
                    "lap",
                    format!(
                        "lap {n} is {} ({:.0} m, {:.2} s), not a complete lap; complete laps: {}",
                        kind_name(l.kind),
                        l.length_m,
                        l.time_s,
                        if complete.is_empty() {
                            "none".into()
                        } else {
                            complete.join(", ")
                        }
                    ),
                ));
            }
            Ok(l)
        }
        // The fastest clean complete lap; a refused one only when no clean one exists
        // (the study then refuses it with its reasons unless they are accepted).
        None => laps
            .iter()
            .filter(|l| l.complete && l.refusals.is_empty())
            .min_by(|a, b| a.time_s.total_cmp(&b.time_s))
            .or_else(|| {
                laps.iter()
                    .filter(|l| l.complete)
                    .min_by(|a, b| a.time_s.total_cmp(&b.time_s))
            })
            .ok_or_else(|| {
                Error::input(
                    path,
                    "lap",
                    format!(
                        "no complete lap among the {} segments of the file",
                        laps.len()
                    ),
                )
            }),
    }
}

/// A human name of a lap kind.
pub fn kind_name(k: LapKind) -> &'static str {
    match k {
        LapKind::Flying => "a flying lap",
        LapKind::Slow => "a slow lap",
        LapKind::OutLap => "an out-lap",
        LapKind::InLap => "an in-lap",
        LapKind::Incomplete => "an incomplete lap",
        LapKind::Whole => "the whole file",
    }
}

/// The samples of one lap, s from 0 at its first sample to the lap length at the closing
/// sample.
#[derive(Debug, Clone)]
pub struct LapSamples {
    pub s: Vec<f64>,
    /// Time since the lap's first sample [s].
    pub t: Vec<f64>,
    /// Log time of the lap's first sample [ns].
    pub t0_ns: u64,
    pub cols: std::collections::BTreeMap<Signal, Vec<f64>>,
    /// Signals computed from others rather than logged (accelerations from the speed and
    /// the GPS path): not independent measurements.
    pub derived: Vec<Signal>,
    /// Signals the logger computes from its GPS (not sensors of their own).
    pub from_gps: Vec<Signal>,
    /// How fast the session's GPS path updates.
    pub gps: Option<crate::ingest::GpsRate>,
    pub length_m: f64,
    pub clock_time_s: f64,
}

impl LapSamples {
    /// Cuts `lap` out of the telemetry.
    pub fn extract(tel: &Telemetry, s: &[f64], lap: &LapInfo) -> LapSamples {
        let r = lap.first..=lap.last;
        let t0 = lap.start_s;
        let s0 = if t0 == tel.t[lap.first] {
            s[lap.first]
        } else {
            interp::linear(&tel.t, s, &[t0])[0]
        };
        LapSamples {
            s: s[r.clone()].iter().map(|x| x - s0).collect(),
            t: tel.t[r.clone()].iter().map(|x| x - t0).collect(),
            t0_ns: tel.t0_ns + (t0 * 1e9).round() as u64,
            cols: tel
                .cols
                .iter()
                .map(|(k, v)| (*k, v[r.clone()].to_vec()))
                .collect(),
            derived: tel.derived.iter().map(|d| d.signal).collect(),
            from_gps: tel.from_gps.clone(),
            gps: tel.gps,
            length_m: lap.length_m,
            clock_time_s: lap.time_s,
        }
    }

    /// Whether `sig` comes from the GPS path: derived from it by lapmcap, or computed
    /// from it by the logger.
    pub fn gps_based(&self, sig: Signal) -> bool {
        matches!(sig, Signal::X | Signal::Y | Signal::Course)
            || self.derived.contains(&sig)
            || self.from_gps.contains(&sig)
    }

    /// The GPS's rate when it is too slow to resolve the corners
    /// ([`crate::ingest::SLOW_GPS_HZ`]).
    pub fn slow_gps(&self) -> Option<crate::ingest::GpsRate> {
        self.gps.filter(|g| g.slow())
    }

    /// A signal's column.
    pub fn col(&self, sig: Signal) -> Option<&[f64]> {
        self.cols.get(&sig).map(|v| v.as_slice())
    }

    /// Linear interpolation of a column in s at the positions `at`.
    pub fn at_s(&self, y: &[f64], at: &[f64]) -> Vec<f64> {
        crate::numeric::interp::linear(&self.s, y, at)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lap::timing::{Crossing, TimingSource};
    use std::collections::BTreeMap;

    /// Segments of the given lengths driven at 10 m/s, one sample per metre.
    fn session(lengths: &[f64]) -> (Telemetry, Vec<f64>, LapTiming) {
        let total: f64 = lengths.iter().sum();
        let s: Vec<f64> = (0..=total as usize).map(|k| k as f64).collect();
        let t: Vec<f64> = s.iter().map(|x| x / 10.0).collect();
        let mut at = 0.0;
        let mut crossings = Vec::new();
        for (j, l) in lengths[..lengths.len() - 1].iter().enumerate() {
            at += l;
            crossings.push(Crossing {
                t_s: at / 10.0,
                lap: j as i64 + 1,
            });
        }
        let tel = Telemetry {
            t0_ns: 0,
            t,
            cols: BTreeMap::new(),
            base: Signal::Speed,
            lap_events: None,
            resolved: Vec::new(),
            stats: Default::default(),
            clock: Vec::new(),
            gaps: Vec::new(),
            derived: Vec::new(),
            repairs: Vec::new(),
            gps: None,
            from_gps: Vec::new(),
        };
        let timing = LapTiming {
            source: TimingSource::Counter,
            first_lap: 0,
            crossings,
            line: None,
            note: None,
        };
        (tel, s, timing)
    }

    #[test]
    fn a_lap_that_ends_far_from_its_start_on_the_gps_path_is_incomplete() {
        // Out-lap, three 1000 m laps on a circle of 1000 m circumference, in-lap: every
        // lap ends where it started.
        let (mut tel, s, mut timing) = session(&[300.0, 1000.0, 1000.0, 1000.0, 200.0]);
        let r = 1000.0 / std::f64::consts::TAU;
        let x: Vec<f64> = s.iter().map(|q| r * (q / r).cos()).collect();
        let y: Vec<f64> = s.iter().map(|q| r * (q / r).sin()).collect();
        tel.cols.insert(Signal::X, x);
        tel.cols.insert(Signal::Y, y);
        let (laps, notes) = segment(&tel, &s, &timing, None);
        assert!(laps[1..4].iter().all(|l| l.complete), "{laps:#?}");
        assert!(notes.is_empty(), "{notes:?}");
        // The crossing that ends lap 2 moved 80 m along the path: laps 2 and 3 no longer
        // end where they start (their lengths, 1080 m and 920 m, are off by 8 % too, but
        // a single lap with its own length as the reference is caught by position alone).
        timing.crossings[2].t_s += 8.0;
        let (laps, notes) = segment(&tel, &s, &timing, Some(1000.0));
        assert!(!laps[2].complete && !laps[3].complete, "{laps:#?}");
        let (laps, notes_alone) = {
            // One lap alone in the file between two crossings 80 m apart on the path.
            let (mut t1, s1, mut tm1) = session(&[300.0, 920.0, 200.0]);
            let x: Vec<f64> = s1.iter().map(|q| r * (q / r).cos()).collect();
            let y: Vec<f64> = s1.iter().map(|q| r * (q / r).sin()).collect();
            t1.cols.insert(Signal::X, x);
            t1.cols.insert(Signal::Y, y);
            tm1.first_lap = 0;
            segment(&t1, &s1, &tm1, None)
        };
        assert!(!laps[1].complete, "{laps:#?}");
        assert!(
            notes_alone
                .iter()
                .any(|n| n.contains("does not close") && n.contains("lap 1")),
            "{notes_alone:?} {notes:?}"
        );
    }

    #[test]
    fn a_lap_off_the_reference_by_more_than_one_percent_is_incomplete() {
        // Out-lap, five laps (median 5000 m; the third 1.4 % long, the fourth 0.9 % long),
        // in-lap.
        let (tel, s, timing) = session(&[500.0, 5000.0, 5000.0, 5070.0, 5045.0, 4995.0, 300.0]);
        let (laps, _) = segment(&tel, &s, &timing, None);
        let kinds: Vec<(i64, bool)> = laps.iter().map(|l| (l.number, l.complete)).collect();
        assert_eq!(
            kinds,
            vec![
                (0, false),
                (1, true),
                (2, true),
                (3, false),
                (4, true),
                (5, true),
                (6, false)
            ],
            "{laps:#?}"
        );
    }

    #[test]
    fn a_session_whose_lap_lengths_spread_widens_the_tolerance_to_five_sigma() {
        // Twelve laps of 3780 m ± 0.6 % (a speed sensor that reads a little off from lap to
        // lap): 1 % would call the −2.4 % lap incomplete; 5σ keeps it; −4 % stays out.
        let mut lengths = vec![500.0];
        let spread = [
            0.0, 0.5, -0.6, 0.9, -0.3, 0.2, -0.8, 0.6, -0.4, 0.1, -2.4, -4.0,
        ];
        lengths.extend(spread.iter().map(|p| 3780.0 * (1.0 + p / 100.0)));
        lengths.push(300.0);
        let (tel, s, timing) = session(&lengths);
        let (laps, notes) = segment(&tel, &s, &timing, None);
        let complete: Vec<bool> = laps[1..13].iter().map(|l| l.complete).collect();
        let mut want = vec![true; 12];
        want[11] = false;
        assert_eq!(complete, want, "{laps:#?}");
        assert!(notes.iter().any(|n| n.contains("5σ")), "{notes:?}");
        // Five laps are too few to measure a spread: the 1 % rule.
        let (tol, sigma) = complete_tol(&[3780.0, 3790.0, 3700.0, 3785.0, 3775.0], 3780.0);
        assert_eq!((tol, sigma), (COMPLETE_TOL, None));
    }
}
