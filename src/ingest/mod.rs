//! Ingest: an MCAP file and a channel map → time-domain telemetry. Each mapped signal is
//! read from its topic and field (JSON messages), converted to SI, sorted by log time,
//! and aligned onto the time base of the fastest required signal (linear interpolation
//! for continuous signals, previous value for the lap counter).

pub mod align;
pub mod map;
pub mod reader;
pub mod units;

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use crate::error::{Error, Result};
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
    pub resolved: Vec<Resolved>,
    pub stats: ReadStats,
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

/// One signal as read: (log_time ns, SI value).
type Series = Vec<(u64, f64)>;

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
    let stats = reader::read_topics(path, data, &topics, progress, |m| {
        *topic_msgs.entry(m.topic.to_string()).or_default() += 1;
        if m.message_encoding != "json" {
            return Err(Error::input(
                path,
                m.topic,
                format!(
                    "message encoding '{}' is not supported (lapmcap reads JSON messages)",
                    m.message_encoding
                ),
            ));
        }
        let v: serde_json::Value = serde_json::from_slice(m.data).map_err(|e| {
            Error::input(
                path,
                m.topic,
                format!(
                    "message at log_time {} ns is not valid JSON: {e}",
                    m.log_time
                ),
            )
        })?;
        if let Some(sigs) = by_topic.get(m.topic) {
            for (sig, src) in sigs {
                match map::lookup(&v, &src.field) {
                    Some(x) if x.is_finite() => series
                        .entry(*sig)
                        .or_default()
                        .push((m.log_time, src.apply(x))),
                    _ => *missing.entry(*sig).or_default() += 1,
                }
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

    for s in series.values_mut() {
        align::sort_dedup(s);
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
            align::previous(s, &base_t)
        } else {
            align::linear(s, &base_t)
        };
        cols.insert(*sig, col);
    }
    Ok(Telemetry {
        t0_ns,
        t,
        cols,
        base,
        resolved,
        stats,
    })
}
