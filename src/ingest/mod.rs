//! Ingest: an MCAP file and a channel map → time-domain telemetry. Each mapped signal is
//! read from its topic and field through the channel's decoder ([`decode`]: JSON, ROS 2
//! CDR, protobuf), converted to SI, stamped with the log time (or a time field of the
//! message), sorted, and aligned onto the time base of the fastest required signal
//! (linear interpolation for continuous signals, previous value for the lap counter).

pub mod align;
pub mod checks;
pub mod course_rate;
pub mod decode;
pub mod derive;
pub mod map;
pub mod reader;
pub mod reconcile;
pub mod records;
pub mod units;

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use serde::Serialize;

use crate::error::{Error, Result};
use crate::numeric::interp;
pub use map::{ChannelMap, Signal, Source};
pub use reader::ReadStats;

/// How a signal of the map was resolved in a file.
#[derive(Debug, Clone, Serialize)]
pub struct Resolved {
    pub signal: Signal,
    pub topic: String,
    pub field: String,
    pub samples: usize,
    pub rate_hz: Option<f64>,
    /// Messages on the topic that lacked the field (or held a non-number).
    pub missing: usize,
}

/// Time-domain telemetry aligned on one time base.
#[derive(Debug, Clone)]
pub struct Telemetry {
    /// Log time of the first base sample [ns].
    pub t0_ns: u64,
    /// Time since `t0_ns` of each sample [s].
    pub t: Vec<f64>,
    /// SI values per signal, each of the length of `t`.
    pub cols: BTreeMap<Signal, Vec<f64>>,
    /// The signal whose timestamps are the time base.
    pub base: Signal,
    /// The lap signal's own messages (time since `t0_ns` [s], value), before alignment:
    /// lap timing finds the crossings in them.
    pub lap_events: Option<Vec<(f64, f64)>>,
    pub resolved: Vec<Resolved>,
    pub stats: ReadStats,
    /// Blocks of samples whose time stamps were off (re-stamped, or not when no matching
    /// jump back was found), for the per-lap checks of [`crate::lap::quality`].
    pub clock: Vec<ClockEvent>,
    /// Gaps of any signal longer than [`GAP_MIN_S`] and 5 of its periods.
    pub gaps: Vec<Gap>,
    /// Signals the file does not log, derived from others ([`derive`]: a GPS-only
    /// session's accelerations), each with how.
    pub derived: Vec<derive::Derived>,
    /// What was repaired from the data on reading, each said in full ([`reconcile`]: a
    /// speed scaled to the logged distance and the GPS path).
    pub repairs: Vec<String>,
    /// How fast the GPS path updates, when the session has one.
    pub gps: Option<GpsRate>,
    /// Signals the logger computes from its GPS (see [`map::Source::from_gps`]).
    pub from_gps: Vec<Signal>,
}

/// A GPS slower than this [Hz] cannot resolve a corner's curvature: its fixes lie tens of
/// metres apart (the IMU axis check in [`crate::logger::axes`] smooths over such a GPS's
/// fix interval too).
pub const SLOW_GPS_HZ: f64 = 2.0;

/// The update rate of a session's GPS path.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GpsRate {
    /// Fixes per second [Hz].
    pub hz: f64,
    /// The logger states it (e.g. RaceChrono's `device_update_rate`); otherwise it is the
    /// median interval between changes of the path's position.
    pub declared: bool,
}

impl GpsRate {
    /// Slower than [`SLOW_GPS_HZ`].
    pub fn slow(&self) -> bool {
        self.hz < SLOW_GPS_HZ
    }

    /// The rate in words, with how it is known.
    pub fn describe(&self) -> String {
        let how = if self.declared {
            "as the logger states it"
        } else {
            "the path's positions change that often"
        };
        format!("{:.2} Hz ({how})", self.hz)
    }
}

/// The rate [Hz] at which a path (its x and y, each time [ns] and value) changes: the
/// median interval between the times either coordinate changes; `None` with fewer than
/// two changes. A logger that holds the last fix on the rows between fixes shows its fix
/// rate; positions an export joins in a line between fixes are not told from fixes (the
/// logger's stated rate covers those, see [`crate::logger::stated_gps_rate`]).
fn path_change_rate(x: &[(u64, f64)], y: &[(u64, f64)]) -> Option<f64> {
    let changes = |c: &[(u64, f64)]| -> Vec<u64> {
        c.windows(2)
            .filter(|w| w[1].1 != w[0].1)
            .map(|w| w[1].0)
            .collect()
    };
    let mut at = changes(x);
    at.extend(changes(y));
    at.sort_unstable();
    at.dedup();
    let t: Vec<f64> = at.iter().map(|&t| t as f64 * 1e-9).collect();
    derive::fix_rate(&t).filter(|r| r.is_finite() && *r > 0.0)
}

/// Gaps shorter than this are not reported [s].
pub const GAP_MIN_S: f64 = 0.25;

/// A block of samples stamped off by a constant (see [`align::repair_clock`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClockEvent {
    /// The signals whose series had the block (one topic usually carries several).
    pub signals: Vec<Signal>,
    /// Corrected time of the block's first sample since `t0_ns` [s].
    pub t_s: f64,
    pub samples: usize,
    /// How far off the stamps were: negative = early [s].
    pub offset_s: f64,
    pub repaired: bool,
}

/// A stretch without samples of one or more signals (one topic usually carries several).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Gap {
    pub signals: Vec<Signal>,
    /// Time of the last sample before the gap since `t0_ns` [s].
    pub t_s: f64,
    pub dur_s: f64,
}

impl Telemetry {
    /// A signal's column, if it was resolved.
    pub fn col(&self, s: Signal) -> Option<&[f64]> {
        self.cols.get(&s).map(|v| v.as_slice())
    }

    /// A required signal's column (always present after a successful read).
    pub fn req(&self, s: Signal) -> &[f64] {
        self.cols.get(&s).map(|v| v.as_slice()).unwrap_or(&[])
    }
}

/// One signal as read: (sample time ns, SI value).
type Series = Vec<(u64, f64)>;

/// How the messages of one mapped channel are read: its compiled field paths (one per
/// signal on the channel's topic, in `sigs` order) and the time field, if the map takes
/// the sample time from the message.
struct ChannelReader<'m> {
    sigs: Vec<(Signal, &'m Source)>,
    extractor: decode::Extractor,
    values: Vec<Option<f64>>,
    time_field: Option<&'m str>,
}

impl<'m> ChannelReader<'m> {
    fn new(
        channel: &mcap::Channel<'_>,
        sigs: &[(Signal, &'m Source)],
    ) -> std::result::Result<ChannelReader<'m>, decode::DecodeError> {
        let decoder = decode::Decoder::new(&decode::ChannelSchema::of(channel))?;
        let fields: Vec<&str> = sigs.iter().map(|(_, s)| s.field.as_str()).collect();
        // The map's parser makes every source of a topic agree on the time field.
        let time_field = sigs.iter().find_map(|(_, s)| s.time_field.as_deref());
        let extractor = decoder.compile(&fields, time_field)?;
        Ok(ChannelReader {
            sigs: sigs.to_vec(),
            values: vec![None; extractor.len()],
            extractor,
            time_field,
        })
    }
}

/// Reads the telemetry of an MCAP file's bytes (`path` names them in errors) through
/// `map`. `progress(done, total)` reports the read.
pub fn read_telemetry_bytes(
    path: &Path,
    data: &[u8],
    map: &ChannelMap,
    progress: &dyn Fn(u64, u64),
) -> Result<Telemetry> {
    let topics = map.topics();
    // topic → [(signal, source)]
    let mut by_topic: BTreeMap<&str, Vec<(Signal, &Source)>> = BTreeMap::new();
    for (sig, src) in &map.signals {
        by_topic
            .entry(src.topic.as_str())
            .or_default()
            .push((*sig, src));
    }
    let mut series: BTreeMap<Signal, Series> = BTreeMap::new();
    let mut missing: BTreeMap<Signal, usize> = BTreeMap::new();
    let mut topic_msgs: BTreeMap<String, usize> = BTreeMap::new();
    // The decoder of each channel, built on its first message.
    let mut channels: HashMap<u16, ChannelReader<'_>> = HashMap::new();
    let stats = reader::read_topics(path, data, &topics, progress, |m| {
        let topic = m.channel.topic.as_str();
        *topic_msgs.entry(topic.to_string()).or_default() += 1;
        let Some(sigs) = by_topic.get(topic) else {
            return Ok(());
        };
        let ch = match channels.entry(m.channel.id) {
            std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::hash_map::Entry::Vacant(e) => {
                e.insert(ChannelReader::new(m.channel, sigs).map_err(|e| e.into_error(path))?)
            }
        };
        let stamp = ch
            .extractor
            .extract(m.data, &mut ch.values)
            .map_err(|e| e.into_error(path))?;
        let time = match (ch.time_field, stamp) {
            (None, _) => m.log_time,
            (Some(_), Some(t)) if t >= 0 => t as u64,
            (Some(f), _) => {
                return Err(Error::input(
                    path,
                    format!("channel {topic}"),
                    format!(
                    "time_field '{f}' of the message at log_time {} ns is missing or before 1970",
                    m.log_time
                ),
                ))
            }
        };
        for ((sig, src), v) in ch.sigs.iter().zip(&ch.values) {
            match v {
                Some(x) if x.is_finite() => series
                    .entry(*sig)
                    .or_default()
                    .push((src.delayed(time), src.apply(*x))),
                _ => *missing.entry(*sig).or_default() += 1,
            }
        }
        Ok(())
    })?;

    if topic_msgs.is_empty() {
        let file_topics = reader::scan_channels(path, data)
            .map(|c| c.into_iter().map(|c| c.topic).collect::<Vec<_>>())
            .unwrap_or_default();
        let have = if file_topics.is_empty() {
            "the file has no channels".to_string()
        } else {
            format!("the file has {}", file_topics.join(", "))
        };
        return Err(Error::NoTelemetry {
            path: path.to_path_buf(),
            msg: format!(
                "no messages on {} ({have}); pass --map for another layout",
                topics.join(", ")
            ),
        });
    }

    let mut resolved = Vec::new();
    for (sig, src) in &map.signals {
        let n = series.get(sig).map_or(0, |s| s.len());
        let nmiss = missing.get(sig).copied().unwrap_or(0);
        if n == 0 {
            let why = if topic_msgs.contains_key(&src.topic) {
                format!(
                    "field '{}' not found in the {} messages on {}",
                    src.field, nmiss, src.topic
                )
            } else {
                format!("no messages on topic {}", src.topic)
            };
            if sig.required() || !map.canonical {
                return Err(Error::input(path, sig.key(), why));
            }
            continue;
        }
        resolved.push(Resolved {
            signal: *sig,
            topic: src.topic.clone(),
            field: src.field.clone(),
            samples: n,
            rate_hz: None,
            missing: nmiss,
        });
    }

    // Clock repair in file order, then sorting.
    let mut blocks: Vec<(align::ClockBlock, Vec<Signal>)> = Vec::new();
    for (sig, s) in series.iter_mut() {
        for b in align::repair_clock(s) {
            match blocks.iter_mut().find(|(x, _)| *x == b) {
                Some((_, sigs)) => sigs.push(*sig),
                None => blocks.push((b, vec![*sig])),
            }
        }
        align::sort_dedup(s);
    }
    // A course is an angle: unwrapped in time order into a continuous one, so that it
    // interpolates across north and differentiates into the turning rate.
    if let Some(s) = series.get_mut(&Signal::Course) {
        let mut psi: Vec<f64> = s.iter().map(|p| p.1).collect();
        crate::numeric::path::unwrap_angles(&mut psi);
        for (p, v) in s.iter_mut().zip(psi) {
            p.1 = v;
        }
    }
    for r in &mut resolved {
        r.rate_hz = align::rate_hz(&series[&r.signal]);
    }
    // The fastest required signal; on a tie the first in Signal order (speed first).
    let mut base = Signal::Speed;
    let mut best = -1.0;
    for r in resolved.iter().filter(|r| r.signal.required()) {
        let rate = r.rate_hz.unwrap_or(0.0);
        if rate > best * (1.0 + 1e-9) {
            best = rate;
            base = r.signal;
        }
    }
    let base_t: Vec<u64> = series[&base].iter().map(|(t, _)| *t).collect();
    if base_t.len() < 2 {
        return Err(Error::input(path, base.key(), "fewer than two samples"));
    }
    let t0_ns = base_t[0];
    let t: Vec<f64> = base_t.iter().map(|&x| (x - t0_ns) as f64 * 1e-9).collect();
    let mut cols = BTreeMap::new();
    for (sig, s) in &series {
        let col = if *sig == Signal::Lap {
            interp::previous_series(s, &base_t)
        } else {
            interp::linear_series(s, &base_t)
        };
        cols.insert(*sig, col);
    }
    // The speed against the logged distance (and the GPS path, which tells which of the
    // two is off), before anything is derived from the speed.
    let mut repairs = Vec::new();
    let found = reconcile::speed_against_distance(&t, &cols)
        .or_else(|| reconcile::speed_against_path(&t, &cols));
    match found {
        Some(reconcile::Reconciled::ScaleSpeed(k, mut why)) => {
            if let Some(v) = cols.get_mut(&Signal::Speed) {
                v.iter_mut().for_each(|x| *x *= k);
            }
            // An accelerometer whose gain was found against the speed as logged (the
            // built-in map's axes) read that speed's error: it is scaled with it.
            let mut with = Vec::new();
            for sig in [Signal::AccelLong, Signal::AccelLat] {
                let referenced = map.signals.get(&sig).is_some_and(|s| s.speed_referenced);
                if let Some(c) = cols.get_mut(&sig).filter(|_| referenced) {
                    c.iter_mut().for_each(|x| *x *= k);
                    with.push(sig.key());
                }
            }
            if !with.is_empty() {
                why.push_str(&format!(
                    "; {}, whose gain was found against the speed as logged, scaled with it",
                    with.join(" and ")
                ));
            }
            repairs.push(why);
        }
        Some(reconcile::Reconciled::DropDistance(why)) => {
            cols.remove(&Signal::Distance);
            repairs.push(why);
        }
        Some(reconcile::Reconciled::Note(why)) => repairs.push(why),
        None => {}
    }
    // Accelerations the file does not log, from the speed and the GPS path.
    let mut derived = Vec::new();
    for sig in [Signal::AccelLong, Signal::AccelLat] {
        if cols.contains_key(&sig) || !derive::derivable(map, sig) {
            continue;
        }
        let v = &cols[&Signal::Speed];
        let mut how = derive::how(sig);
        let col = match sig {
            Signal::AccelLong => derive::accel_long(&t, v),
            _ => {
                // The path at its own fixes (y at x's times: one receiver's fixes).
                let sx = &series[&Signal::X];
                let at: Vec<u64> = sx.iter().map(|p| p.0).collect();
                let tp: Vec<f64> = at
                    .iter()
                    .map(|&ti| (ti as i128 - t0_ns as i128) as f64 * 1e-9)
                    .collect();
                let x: Vec<f64> = sx.iter().map(|p| p.1).collect();
                let y = interp::linear_series(&series[&Signal::Y], &at);
                let (col, d) = derive::accel_lat(&t, v, &tp, &x, &y);
                how = derive::how_accel_lat(&d);
                col
            }
        };
        cols.insert(sig, col);
        derived.push(derive::Derived { signal: sig, how });
    }
    // A yaw rate when the file logs none, from the GPS course (one derivative of the
    // receiver's Doppler heading, where the path's positions need two), on a session
    // whose lateral acceleration, if any, is the GPS's too (derived from the path, or
    // computed by the logger from its GPS): an accelerometer of the car's own stays the
    // curvature's sensor.
    let lateral_is_gps = !cols.contains_key(&Signal::AccelLat)
        || derived.iter().any(|d| d.signal == Signal::AccelLat)
        || map
            .signals
            .get(&Signal::AccelLat)
            .is_some_and(|src| src.from_gps);
    let course = series.get(&Signal::Course).filter(|_| {
        lateral_is_gps
            && !cols.contains_key(&Signal::YawRate)
            && derive::derivable(map, Signal::YawRate)
    });
    if let Some(sc) = course {
        let tc: Vec<f64> = sc
            .iter()
            .map(|p| (p.0 as i128 - t0_ns as i128) as f64 * 1e-9)
            .collect();
        let chi: Vec<f64> = sc.iter().map(|p| p.1).collect();
        let (col, d) = course_rate::yaw_rate(&t, &cols[&Signal::Speed], &tc, &chi);
        cols.insert(Signal::YawRate, col);
        derived.push(derive::Derived {
            signal: Signal::YawRate,
            how: course_rate::how_yaw_rate(&d),
        });
    }
    // A stand-in throttle when the file logs none, from dv/dt of the speed (the car's
    // real acceleration, whatever an accelerometer's mount adds).
    if !cols.contains_key(&Signal::Throttle) && derive::derivable(map, Signal::Throttle) {
        let v = &cols[&Signal::Speed];
        let dvdt = derive::accel_long(&t, v);
        let (col, curve) = derive::throttle(&t, v, &dvdt).ok_or_else(|| {
            Error::input(
                path,
                Signal::Throttle.key(),
                "not logged, and the session never accelerates above 10 m/s to derive one from its power",
            )
        })?;
        cols.insert(Signal::Throttle, col);
        derived.push(derive::Derived {
            signal: Signal::Throttle,
            how: format!(
                "{} (p0 = {:.1} W/kg, d = {:.2e} 1/m from {} bands at {:.0}–{:.0} m/s; full throttle from {:.1} % of p0, the full-power samples' centre less {} spreads)",
                derive::how(Signal::Throttle),
                curve.p0_wpkg,
                curve.drag_per_mass_1pm,
                curve.bands,
                curve.v_lo_mps,
                curve.v_hi_mps,
                100.0 * curve.full_share,
                derive::FULL_SPREADS
            ),
        });
    }
    let since = |ns: u64| (ns as i128 - t0_ns as i128) as f64 * 1e-9;
    let clock = blocks
        .into_iter()
        .map(|(b, signals)| ClockEvent {
            signals,
            t_s: since(b.t_ns),
            samples: b.samples,
            offset_s: b.offset_ns as f64 * 1e-9,
            repaired: b.repaired,
        })
        .collect();
    let mut gaps = Vec::new();
    // The lap signal is an event stream or a slow counter: its spacing is no gap.
    for (sig, s) in series.iter().filter(|(sig, _)| **sig != Signal::Lap) {
        for (at, dur) in align::gaps(s, (GAP_MIN_S * 1e9) as u64) {
            let (t_s, dur_s) = (since(at), dur as f64 * 1e-9);
            match gaps
                .iter_mut()
                .find(|g: &&mut Gap| g.t_s == t_s && g.dur_s == dur_s)
            {
                Some(g) => g.signals.push(*sig),
                None => gaps.push(Gap {
                    signals: vec![*sig],
                    t_s,
                    dur_s,
                }),
            }
        }
    }
    let lap_events = series.get(&Signal::Lap).map(|s| {
        s.iter()
            .map(|&(ti, v)| ((ti as i128 - t0_ns as i128) as f64 * 1e-9, v))
            .collect()
    });
    // The rate the logger states, whatever map reads the file; else the path's own.
    let gps = match (series.get(&Signal::X), series.get(&Signal::Y)) {
        (Some(x), Some(y)) => match map
            .gps_update_hz
            .or_else(|| crate::logger::stated_gps_rate(data))
        {
            Some(hz) => Some(GpsRate { hz, declared: true }),
            None => path_change_rate(x, y).map(|hz| GpsRate {
                hz,
                declared: false,
            }),
        },
        _ => None,
    };
    let from_gps = map
        .signals
        .iter()
        .filter(|(sig, src)| src.from_gps && cols.contains_key(sig))
        .map(|(sig, _)| *sig)
        .collect();
    Ok(Telemetry {
        t0_ns,
        t,
        cols,
        base,
        lap_events,
        resolved,
        stats,
        clock,
        gaps,
        derived,
        repairs,
        gps,
        from_gps,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_path_held_between_fixes_changes_at_the_fix_rate() {
        // Rows at 20 Hz, positions held for a second between fixes (a phone's 1 Hz GPS).
        let x: Vec<(u64, f64)> = (0..400)
            .map(|i| (i * 50_000_000, (i / 20) as f64 * 35.0))
            .collect();
        let still: Vec<(u64, f64)> = x.iter().map(|p| (p.0, 3.0)).collect();
        let r = path_change_rate(&x, &still).unwrap();
        assert!((r - 1.0).abs() < 1e-9, "{r}");
        // A fix on every row; on a stretch due north only y changes.
        let x: Vec<(u64, f64)> = (0..400).map(|i| (i * 50_000_000, i as f64)).collect();
        assert!((path_change_rate(&x, &still).unwrap() - 20.0).abs() < 1e-9);
        assert!((path_change_rate(&still, &x).unwrap() - 20.0).abs() < 1e-9);
        // A path that never moves has no rate.
        let p = [(0, 1.0), (50_000_000, 1.0)];
        assert_eq!(path_change_rate(&p, &p), None);
    }
}
