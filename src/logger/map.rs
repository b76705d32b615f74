//! Built-in channel maps for converted logger files. From the topics and JSON Schemas of
//! an MCAP written by `lapmcap convert` (the schema keeps each channel's logged name as
//! `title` and its unit as `unit`), it finds the usual channels of each logger (`Ground
//! Speed`, `G Force Lat`, `Throttle Pos`, `Gyro Yaw Velocity`, …), converts their units
//! through the unit table, applies the logger's sign convention, and adds `/logger/xy`
//! and `/logger/laps`. So a converted file ingests with no `--map`, whether converted in
//! memory or earlier. The report says which logged channel fed each signal.
//!
//! Signs (lapmcap is ISO 8855: y left, a_lat > 0 and yaw rate > 0 in left-hand corners),
//! checked on the real MoTeC `Sample1.ld`: `G Force Lat` and `Gyro Yaw Velocity` agree in
//! sign with each other (a_lat ≈ v·yaw rate, 99.6 % of cornering samples) and the yaw rate
//! is positive when the front right wheel turns faster than the front left (a left-hand
//! corner, 96 %), so both are already ISO and are not flipped. RaceChrono's `lateral_acc`
//! (calculated from GPS) agrees in sign with the turning of the GPS path on the real
//! Tianma export (99.7 % of samples above 0.3 g): ISO, not flipped. The AiM and
//! RaceCapture conventions have not been checked on a real file; their channels are
//! taken as logged. A VBOX file usually has no IMU: its accelerations are then missing.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use super::{LogFormat, HEADER_RECORD, LAPS_TOPIC, XY_TOPIC};
use crate::error::{Error, Result};
use crate::ingest::map::{ChannelMap, Signal, Source};
use crate::ingest::units::{self, Quantity};
use crate::ingest::{decode, reader};

/// Which logged channel feeds a signal.
#[derive(Debug, Clone, Serialize)]
pub struct FedBy {
    pub signal: Signal,
    pub topic: String,
    pub field: String,
    /// The channel's name in the logger file.
    pub channel: String,
    pub unit: String,
    pub scale: f64,
    pub offset: f64,
    pub note: String,
}

/// The built-in map of a converted logger file.
#[derive(Debug, Clone, Serialize)]
pub struct BuiltinMap {
    /// The logger format, from the `logger.header` metadata record when present.
    pub format: Option<LogFormat>,
    pub map: ChannelMap,
    pub fed_by: Vec<FedBy>,
    /// Signals not resolved, with the channel names looked for.
    pub missing: Vec<(Signal, String)>,
}

impl BuiltinMap {
    /// The map, or an error naming the first required signal it lacks.
    pub fn require(&self, path: &Path) -> Result<&ChannelMap> {
        match self.missing.iter().find(|(s, _)| s.required()) {
            Some((s, why)) => Err(Error::NoTelemetry {
                path: path.to_path_buf(),
                msg: format!("the logger file has no channel for {s}: {why}; pass --map"),
            }),
            None => Ok(&self.map),
        }
    }
}

/// A channel of a converted file, from its schema.
#[derive(Debug, Clone)]
struct Logged {
    topic: String,
    field: String,
    title: String,
    unit: String,
}

/// Channel names per signal, most preferred first, and the quantity they measure.
fn candidates(s: Signal) -> (&'static [&'static str], Quantity) {
    match s {
        Signal::Speed => (
            &[
                "Ground Speed",
                "GPS Speed",
                "Corr Speed",
                "Speed over Ground",
                "Vehicle Speed",
                "Speed",
                "GPS_Speed",
                // RaceChrono: one speed per source, GPS first.
                "speed (gps)",
                "speed (calc)",
                "speed (obd)",
                // VBOX (GPS).
                "velocity",
            ],
            Quantity::Speed,
        ),
        Signal::AccelLong => (
            &[
                "G Force Long",
                "LongAcc",
                "InlineAcc",
                "GPS LonAcc",
                "Long Accel",
                "G_LON",
                "Accel Long",
                "longitudinal_acc",
            ],
            Quantity::Acceleration,
        ),
        Signal::AccelLat => (
            &[
                "G Force Lat",
                "LateralAcc",
                "GPS LatAcc",
                "Lat Accel",
                "G_LAT",
                "Accel Lat",
                "lateral_acc",
                "latacc",
            ],
            Quantity::Acceleration,
        ),
        Signal::Throttle => (
            &[
                "Throttle Pos",
                "Throttle-pct",
                "ACCEL",
                "TPS",
                "Throttle",
                "Throttle Position",
                "PPS",
                "Accelerator Pedal",
                "throttle_pos",
                "accelerator_pos",
            ],
            Quantity::Ratio,
        ),
        Signal::Brake => (
            &[
                "Brake Pres Front",
                "BRK",
                "Brake Pressure Front",
                "Front Brake",
                "Brake Pres",
                "Brake Pressure",
                "BrakePress",
                "Brake Pos",
                "Brake",
            ],
            Quantity::Pressure,
        ),
        Signal::YawRate => (
            &["Gyro Yaw Velocity", "YawRate", "Yaw Rate", "Gyro Yaw"],
            Quantity::AngularRate,
        ),
        Signal::Distance => (
            &[
                "Lap Distance",
                "Distance",
                "Odometer",
                "Distance on GPS Speed",
                "Trip Distance",
                "GPS Distance",
            ],
            Quantity::Length,
        ),
        Signal::X | Signal::Y | Signal::Slope | Signal::Lap => (&[], Quantity::Length),
    }
}

/// Channel names compared without case, spaces or punctuation.
fn same_name(a: &str, b: &str) -> bool {
    let n = |s: &str| -> String {
        s.chars()
            .filter(|c| c.is_ascii_alphanumeric())
            .flat_map(|c| c.to_lowercase())
            .collect()
    };
    n(a) == n(b)
}

/// What a converted logger file holds.
struct Scan {
    logged: Vec<Logged>,
    format: Option<LogFormat>,
    xy: bool,
    laps: bool,
}

/// Channel id → (topic, (schema name, schema encoding, schema data)).
type Channels = BTreeMap<u16, (String, Option<(String, String, Vec<u8>)>)>;

/// The logged channels (topic, field, name, unit) of a converted logger file, its
/// format, and whether it has `/logger/xy` and `/logger/laps`; `None` when the MCAP was
/// not written by `lapmcap convert`.
fn scan(path: &Path, data: &[u8]) -> Result<Option<Scan>> {
    let mut chans: Channels = BTreeMap::new();
    let mut format = None;
    // Messages per channel; `None` when the summary has no statistics.
    let mut counts: Option<BTreeMap<u16, u64>> = Some(BTreeMap::new());
    match mcap::Summary::read(data) {
        Ok(Some(summary)) => {
            counts = summary
                .stats
                .as_ref()
                .map(|s| s.channel_message_counts.clone());
            for c in summary.channels.values() {
                chans.insert(
                    c.id,
                    (
                        c.topic.clone(),
                        c.schema
                            .as_ref()
                            .map(|s| (s.name.clone(), s.encoding.clone(), s.data.to_vec())),
                    ),
                );
            }
            for mi in summary
                .metadata_indexes
                .iter()
                .filter(|m| m.name == HEADER_RECORD)
            {
                if let Ok(m) = mcap::read::metadata(data, mi) {
                    format = m
                        .metadata
                        .get("format")
                        .and_then(|f| LogFormat::from_tag(f));
                }
            }
        }
        _ => {
            crate::ingest::records::messages(path, data, |m| {
                if let Some(c) = counts.as_mut() {
                    *c.entry(m.channel.id).or_default() += 1;
                }
                chans.entry(m.channel.id).or_insert_with(|| {
                    (
                        m.channel.topic.clone(),
                        m.channel
                            .schema
                            .as_ref()
                            .map(|s| (s.name.clone(), s.encoding.clone(), s.data.to_vec())),
                    )
                });
                Ok(crate::ingest::records::Flow::Continue)
            })?;
        }
    }
    let mut logged = Vec::new();
    let (mut xy, mut laps, mut is_logger) = (false, false, false);
    for (id, (topic, schema)) in &chans {
        // A derived topic counts only when it has messages (no GPS fix, no crossing).
        let used = counts
            .as_ref()
            .is_none_or(|c| c.get(id).copied().unwrap_or(0) > 0);
        xy |= topic == XY_TOPIC && used;
        laps |= topic == LAPS_TOPIC && used;
        let Some((name, encoding, bytes)) = schema else {
            continue;
        };
        if !name.starts_with("lapmcap.logger.") {
            continue;
        }
        is_logger = true;
        if encoding != "jsonschema" {
            return Err(Error::input(
                path,
                topic,
                format!("the logger topics are {encoding}-encoded and ingest reads JSON: convert with the JSON encoding (the default)"),
            ));
        }
        let Ok(v) = serde_json::from_slice::<serde_json::Value>(bytes) else {
            continue;
        };
        let Some(props) = v.get("properties").and_then(|p| p.as_object()) else {
            continue;
        };
        if topic == XY_TOPIC || topic == LAPS_TOPIC {
            continue;
        }
        for (field, p) in props {
            let text = |k: &str| p.get(k).and_then(|x| x.as_str()).unwrap_or("").to_string();
            logged.push(Logged {
                topic: topic.clone(),
                field: field.clone(),
                title: text("title"),
                unit: text("unit"),
            });
        }
    }
    Ok(is_logger.then_some(Scan {
        logged,
        format,
        xy,
        laps,
    }))
}

/// The largest value of a field on a topic (for normalising brake pressure).
fn field_max(path: &Path, data: &[u8], topic: &str, field: &str) -> Result<Option<f64>> {
    let mut max: Option<f64> = None;
    let mut extractor: Option<decode::Extractor> = None;
    reader::read_topics(path, data, &[topic], &|_, _| {}, |m| {
        let ex = match &mut extractor {
            Some(e) => e,
            None => {
                let d = decode::Decoder::new(&decode::ChannelSchema::of(m.channel))
                    .map_err(|e| e.into_error(path))?;
                extractor.insert(d.compile(&[field], None).map_err(|e| e.into_error(path))?)
            }
        };
        let mut v = [None];
        if ex.extract(m.data, &mut v).is_ok() {
            if let Some(x) = v[0].filter(|x| x.is_finite()) {
                max = Some(max.map_or(x, |m: f64| m.max(x)));
            }
        }
        Ok(())
    })?;
    Ok(max)
}

/// The built-in channel map of a converted logger MCAP, or `None` when the file was not
/// written by `lapmcap convert` (then the canonical map or a user map applies).
pub fn builtin_map(path: &Path, data: &[u8]) -> Result<Option<BuiltinMap>> {
    let Some(Scan {
        logged,
        format,
        xy,
        laps,
    }) = scan(path, data)?
    else {
        return Ok(None);
    };
    let mut signals = BTreeMap::new();
    let mut fed_by = Vec::new();
    let mut missing = Vec::new();
    for s in Signal::ALL {
        match s {
            Signal::X | Signal::Y if xy => {
                let field = if s == Signal::X { "x_m" } else { "y_m" };
                signals.insert(s, Source::new(XY_TOPIC, field, 1.0, 0.0));
                fed_by.push(FedBy {
                    signal: s,
                    topic: XY_TOPIC.into(),
                    field: field.into(),
                    channel: "GPS latitude/longitude (projected by lapmcap convert)".into(),
                    unit: "m".into(),
                    scale: 1.0,
                    offset: 0.0,
                    note: "local east/north of the first fix".into(),
                });
                continue;
            }
            Signal::Lap if laps => {
                signals.insert(s, Source::new(LAPS_TOPIC, "lap", 1.0, 0.0));
                fed_by.push(FedBy {
                    signal: s,
                    topic: LAPS_TOPIC.into(),
                    field: "lap".into(),
                    channel: "the logger's lap timing (line crossings)".into(),
                    unit: String::new(),
                    scale: 1.0,
                    offset: 0.0,
                    note: "one message per crossing".into(),
                });
                continue;
            }
            _ => {}
        }
        let (names, quantity) = candidates(s);
        if names.is_empty() {
            let why = match s {
                Signal::X | Signal::Y => "no GPS latitude/longitude fixes (no /logger/xy)",
                Signal::Lap => "no line crossings (no messages on /logger/laps)",
                _ => "loggers record no such channel",
            };
            missing.push((s, why.to_string()));
            continue;
        }
        let mut chosen = None;
        let mut rejected = Vec::new();
        'outer: for n in names {
            for l in logged.iter().filter(|l| same_name(&l.title, n)) {
                let unit = if l.unit.trim().is_empty() && s == Signal::Throttle {
                    "%"
                } else {
                    l.unit.as_str()
                };
                let conv = units::lookup_as(unit, quantity).or_else(|| {
                    (s == Signal::Brake)
                        .then(|| units::lookup_as(unit, Quantity::Ratio))
                        .flatten()
                });
                match conv {
                    Some(u) => {
                        chosen = Some((l, u, unit.to_string()));
                        break 'outer;
                    }
                    None => rejected.push(format!("'{}' in unit '{}'", l.title, l.unit)),
                }
            }
        }
        let Some((l, u, unit)) = chosen else {
            let mut why = format!("looked for {}", names.join(", "));
            if !rejected.is_empty() {
                why.push_str(&format!(" (unit not usable: {})", rejected.join(", ")));
            }
            if format == Some(LogFormat::Vbox) && matches!(s, Signal::AccelLong | Signal::AccelLat)
            {
                why.push_str(" (this VBOX log has no accelerometer channel: GPS only)");
            }
            missing.push((s, why));
            continue;
        };
        let (mut scale, mut offset, mut note) = (u.scale, u.offset, String::new());
        if l.unit.trim().is_empty() && s == Signal::Throttle {
            note = "no unit in the file: taken as %".into();
        }
        if s == Signal::Brake && u.quantity == Quantity::Pressure {
            match field_max(path, data, &l.topic, &l.field)? {
                Some(m) if m > 0.0 => {
                    scale = 1.0 / m;
                    offset = 0.0;
                    note = format!(
                        "pressure as a fraction of its largest value in the file ({m} {})",
                        l.unit
                    );
                }
                _ => {
                    missing.push((s, format!("'{}' never rises above zero", l.title)));
                    continue;
                }
            }
        }
        if matches!(s, Signal::AccelLat | Signal::YawRate) {
            note = match format {
                Some(LogFormat::MotecLd | LogFormat::MotecCsv) => {
                    "MoTeC sign is ISO 8855 (left positive), checked on Sample1.ld: not flipped"
                        .into()
                }
                Some(LogFormat::RaceChrono) => {
                    "RaceChrono sign is ISO 8855 (left positive), checked on a real export (Tianma): lateral_acc agrees in sign with the GPS path's turning on 99.7 % of cornering samples: not flipped".into()
                }
                _ => "sign taken as logged (left positive); not checked for this logger".into(),
            };
        }
        if format == Some(LogFormat::RaceChrono)
            && (same_name(&l.title, "lateral_acc") || same_name(&l.title, "longitudinal_acc"))
        {
            let calc = "source 'calc': RaceChrono derives it from GPS (speed and heading), not an accelerometer: smoothed and late in fast transients";
            note = if note.is_empty() {
                calc.to_string()
            } else {
                format!("{note}; {calc}")
            };
        }
        if s == Signal::Distance && same_name(&l.title, "Lap Distance") {
            offset = 0.0;
            note = "resets each lap; ingest bridges the resets with ∫v dt".into();
        }
        signals.insert(s, Source::new(&l.topic, &l.field, scale, offset));
        fed_by.push(FedBy {
            signal: s,
            topic: l.topic.clone(),
            field: l.field.clone(),
            channel: l.title.clone(),
            unit,
            scale,
            offset,
            note,
        });
    }
    Ok(Some(BuiltinMap {
        format,
        map: ChannelMap {
            signals,
            start_line: None,
            canonical: false,
            track_length_m: None,
        },
        fed_by,
        missing,
    }))
}
