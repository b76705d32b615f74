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
//! Tianma export (99.7 % of samples above 0.3 g): ISO, not flipped. AiM's lateral
//! acceleration is right-positive (a real single-seater export turned against its GPS
//! path in every cornering sample) and is flipped by default. RaceCapture units are
//! mounted every way (`AccelX` lateral and `AccelY` longitudinal, either sign; a gyro
//! `Yaw` off in sign, gain and offset). So whenever the file has a GPS path, every
//! acceleration and angular-rate channel is also checked against it and the speed
//! ([`super::axes`]): the data picks the lateral and longitudinal axes and the gyro, their
//! signs, gains and offsets, and each repair is stated with its evidence ([`AxisNote`]).
//! A VBOX file usually has no IMU: its accelerations are then derived from the speed and
//! the GPS path (`ingest::derive`).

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
    /// The IMU axes checked against the GPS path and the speed (see [`super::axes`]):
    /// each found axis, with what was repaired (swapped, flipped, rescaled, offset) and
    /// the evidence; empty when the file has no GPS path.
    pub axes: Vec<AxisNote>,
}

/// One IMU axis as the data found it.
#[derive(Debug, Clone, Serialize)]
pub struct AxisNote {
    pub signal: Signal,
    /// The logged channel that is this axis.
    pub channel: String,
    /// The channel the names alone would have taken, when another.
    pub by_name: Option<String>,
    pub fit: super::axes::Fit,
    /// What was changed, in words (empty: taken as logged).
    pub repairs: Vec<String>,
    /// The one-line statement for stderr and the summary.
    pub text: String,
}

impl AxisNote {
    /// Whether anything was changed against the channel as logged and named.
    pub fn repaired(&self) -> bool {
        !self.repairs.is_empty()
    }
}

impl BuiltinMap {
    /// The map, or an error naming the first required signal it lacks.
    pub fn require(&self, path: &Path) -> Result<&ChannelMap> {
        let derivable = |s: Signal| crate::ingest::derive::derivable(&self.map, s);
        match self
            .missing
            .iter()
            .find(|(s, _)| s.required() && !derivable(*s))
        {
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
    /// Whether its topic has messages (a channel whose every cell is blank, as in a
    /// RaceChrono export of a phone without the sensor, has none).
    used: bool,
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
                // TrackAddict (the name carries the unit), Harry's LapTimer.
                "Speed (Km/h)",
                "SPEED_KPH",
                "Speed (MPH)",
                "SPEED_MPH",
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
                // RaceCapture: Y is the longitudinal axis of the unit (its sign depends on
                // the mounting, which the GPS check finds).
                "AccelY",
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
                // RaceCapture: X is the lateral axis of the unit.
                "AccelX",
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
                // A VBOX's CAN pedal channel.
                "Throttle Pedal",
                "throttle_pos",
                "accelerator_pos",
                // TrackAddict's OBD throttle.
                "Throttle Position (%) *OBD",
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
            &[
                "Gyro Yaw Velocity",
                "YawRate",
                "Yaw Rate",
                "Gyro Yaw",
                // RaceCapture's gyro channel.
                "Yaw",
                "GyroZ",
            ],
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
                // Harry's LapTimer.
                "DISTANCE_KM",
            ],
            Quantity::Length,
        ),
        Signal::Course => (
            &[
                // RaceChrono (its GPS source), AiM, MoTeC, VBOX, the lap-timer apps.
                "bearing",
                "bearing (gps)",
                "GPS Heading",
                "GPS Course",
                "Course",
                "heading",
                "Heading",
                "COURSE",
            ],
            Quantity::Angle,
        ),
        Signal::X | Signal::Y | Signal::Slope | Signal::Lap => (&[], Quantity::Length),
    }
}

/// The accelerometer and gyro names of a lap-timer app, used instead of the shared
/// lists (whose `AccelX`/`AccelY` are RaceCapture's lateral/longitudinal, the other way
/// round from TrackAddict's `Accel X`/`Accel Y`).
fn app_candidates(
    format: Option<LogFormat>,
    s: Signal,
) -> Option<(&'static [&'static str], Quantity)> {
    let acc = Quantity::Acceleration;
    let names: &'static [&'static str] = match (format?, s) {
        (LogFormat::TrackAddict, Signal::AccelLong) => &["Accel X"],
        (LogFormat::TrackAddict, Signal::AccelLat) => &["Accel Y"],
        (LogFormat::TrackAddict, Signal::YawRate) => &[],
        (LogFormat::RaceBox, Signal::AccelLong) => &["GForceX"],
        (LogFormat::RaceBox, Signal::AccelLat) => &["GForceY"],
        (LogFormat::RaceBox, Signal::YawRate) => return Some((&["GyroZ"], Quantity::AngularRate)),
        (LogFormat::HarrysLapTimer, Signal::AccelLong) => &["LINEALG"],
        (LogFormat::HarrysLapTimer, Signal::AccelLat) => &["LATERALG"],
        (LogFormat::HarrysLapTimer, Signal::YawRate) => &[],
        _ => return None,
    };
    Some((
        names,
        if s == Signal::YawRate {
            Quantity::AngularRate
        } else {
            acc
        },
    ))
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

/// Whether logged channel `l` is the logger's own calculation from its GPS, not a sensor:
/// RaceChrono's `lateral_acc`/`longitudinal_acc` of source `calc` (a repeated name carries
/// its source in brackets, `lateral_acc (calc)`; an unrepeated one is the calculation),
/// and Harry's LapTimer's accelerations when its `ACCELERATIONSOURCE` is CALCULATED
/// (`accel_from_gps`).
fn computed_from_gps(format: Option<LogFormat>, l: &Logged, accel_from_gps: bool) -> bool {
    match format {
        Some(LogFormat::RaceChrono) => {
            let (base, source) = match l.title.split_once(" (") {
                Some((b, rest)) => (b, rest.trim_end_matches(')')),
                None => (l.title.as_str(), "calc"),
            };
            source == "calc"
                && (same_name(base, "lateral_acc") || same_name(base, "longitudinal_acc"))
        }
        Some(LogFormat::HarrysLapTimer) => {
            accel_from_gps && units::lookup_as(&l.unit, Quantity::Acceleration).is_some()
        }
        _ => false,
    }
}

/// What a converted logger file holds.
struct Scan {
    logged: Vec<Logged>,
    format: Option<LogFormat>,
    xy: bool,
    laps: bool,
    /// The GPS's update rate the logger states ([`super::GPS_UPDATE_KEY`]) [Hz].
    gps_update_hz: Option<f64>,
    /// The logger's accelerations are its calculation from the GPS
    /// ([`super::ACCEL_FROM_GPS_KEY`]).
    accel_from_gps: bool,
}

/// Channel id → (topic, (schema name, schema encoding, schema data)).
type Channels = BTreeMap<u16, (String, Option<(String, String, Vec<u8>)>)>;

/// The logged channels (topic, field, name, unit) of a converted logger file, its
/// format, and whether it has `/logger/xy` and `/logger/laps`; `None` when the MCAP was
/// not written by `lapmcap convert`.
fn scan(path: &Path, data: &[u8]) -> Result<Option<Scan>> {
    let mut chans: Channels = BTreeMap::new();
    let mut format = None;
    let mut gps_update_hz = None;
    let mut accel_from_gps = false;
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
                    gps_update_hz = super::gps_rate_of(&m.metadata);
                    accel_from_gps = m
                        .metadata
                        .get(super::ACCEL_FROM_GPS_KEY)
                        .is_some_and(|v| v == "true");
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
                used,
            });
        }
    }
    Ok(is_logger.then_some(Scan {
        logged,
        format,
        xy,
        laps,
        gps_update_hz,
        accel_from_gps,
    }))
}

/// The signals whose channel is not used when it reads one value on every sample: a
/// dead or disconnected sensor, or a column a converter fills without one (a real
/// SpeedAngle log brought into VBOX has `latacc` at 0 throughout). Left out, the signal
/// is derived as for a file that does not log it (the accelerations from the speed and
/// the GPS path, the throttle from the power), or goes without (the yaw rate, the brake).
const DEAD_CHECKED: [Signal; 5] = [
    Signal::AccelLong,
    Signal::AccelLat,
    Signal::YawRate,
    Signal::Throttle,
    Signal::Brake,
];

/// Fewest samples for a constant channel to count as dead.
const DEAD_MIN_SAMPLES: usize = 50;

/// The channels among the names the [`DEAD_CHECKED`] signals look for that read one
/// value on every one of at least [`DEAD_MIN_SAMPLES`] samples, read in one pass:
/// (topic, field) → (the value, samples).
fn dead_channels(
    path: &Path,
    data: &[u8],
    logged: &[Logged],
    format: Option<LogFormat>,
) -> Result<BTreeMap<(String, String), (f64, usize)>> {
    let looked_for = |l: &Logged| {
        DEAD_CHECKED.iter().any(|&s| {
            let (names, _) = app_candidates(format, s).unwrap_or_else(|| candidates(s));
            names.iter().any(|n| same_name(&l.title, n))
        })
    };
    let mut wanted: Vec<(String, String)> = logged
        .iter()
        .filter(|l| l.used && looked_for(l))
        .map(|l| (l.topic.clone(), l.field.clone()))
        .collect();
    wanted.sort();
    wanted.dedup();
    if wanted.is_empty() {
        return Ok(BTreeMap::new());
    }
    let series = read_fields(path, data, &wanted)?;
    Ok(wanted
        .into_iter()
        .zip(series)
        .filter_map(|(key, s)| {
            let first = s.first()?.1;
            (s.len() >= DEAD_MIN_SAMPLES && s.iter().all(|p| p.1 == first))
                .then_some((key, (first, s.len())))
        })
        .collect())
}

/// The largest value of a field on a topic (for normalising brake pressure).
fn field_max(path: &Path, data: &[u8], topic: &str, field: &str) -> Result<Option<f64>> {
    let wanted = [(topic.to_string(), field.to_string())];
    let series = read_fields(path, data, &wanted)?;
    Ok(series[0].iter().map(|p| p.1).reduce(f64::max))
}

/// The built-in channel map of a converted logger MCAP, or `None` when the file was not
/// written by `lapmcap convert` (then the canonical map or a user map applies).
pub fn builtin_map(path: &Path, data: &[u8]) -> Result<Option<BuiltinMap>> {
    let Some(Scan {
        logged,
        format,
        xy,
        laps,
        gps_update_hz,
        accel_from_gps,
    }) = scan(path, data)?
    else {
        return Ok(None);
    };
    let mut signals = BTreeMap::new();
    let mut fed_by = Vec::new();
    let mut missing = Vec::new();
    let dead = dead_channels(path, data, &logged, format)?;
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
                // RaceCapture's only timing is its LapCount, updated at 1 Hz: the counter
                // itself (not its changes, which are quantised to the second) lets ingest
                // find each crossing on the GPS path near the change.
                let counter = logged
                    .iter()
                    .find(|l| same_name(&l.title, "LapCount"))
                    .filter(|_| xy && format == Some(LogFormat::RaceCapture));
                if let Some(l) = counter {
                    signals.insert(s, Source::new(&l.topic, &l.field, 1.0, 0.0));
                    fed_by.push(FedBy {
                        signal: s,
                        topic: l.topic.clone(),
                        field: l.field.clone(),
                        channel: l.title.clone(),
                        unit: String::new(),
                        scale: 1.0,
                        offset: 0.0,
                        note: "a slow lap counter: each crossing found on the GPS path near its change".into(),
                    });
                    continue;
                }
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
        let (names, quantity) = app_candidates(format, s).unwrap_or_else(|| candidates(s));
        if names.is_empty() {
            let why = match s {
                Signal::X | Signal::Y => "no GPS latitude/longitude fixes (no /logger/xy)",
                Signal::Lap => "no line crossings (no messages on /logger/laps)",
                _ if app_candidates(format, s).is_some() => "this app's export has no such channel",
                _ => "loggers record no such channel",
            };
            missing.push((s, why.to_string()));
            continue;
        }
        let mut chosen = None;
        let mut rejected = Vec::new();
        let mut rejected_empty = Vec::new();
        let mut rejected_dead = Vec::new();
        'outer: for n in names {
            for l in logged.iter().filter(|l| same_name(&l.title, n)) {
                if !l.used {
                    let name = format!("'{}'", l.title);
                    if !rejected_empty.contains(&name) {
                        rejected_empty.push(name);
                    }
                    continue;
                }
                let unit = match s {
                    Signal::Throttle if l.unit.trim().is_empty() => "%",
                    // Loggers and GPS receivers give the course in degrees.
                    Signal::Course if l.unit.trim().is_empty() => "deg",
                    _ => l.unit.as_str(),
                };
                let conv = units::lookup_as(unit, quantity).or_else(|| {
                    (s == Signal::Brake)
                        .then(|| units::lookup_as(unit, Quantity::Ratio))
                        .flatten()
                });
                if conv.is_some() && DEAD_CHECKED.contains(&s) {
                    if let Some((value, n)) = dead.get(&(l.topic.clone(), l.field.clone())) {
                        rejected_dead
                            .push(format!("'{}' reads {value} on all {n} samples", l.title));
                        continue;
                    }
                }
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
            if !rejected_dead.is_empty() {
                why.push_str(&format!(
                    " ({}: a dead or disconnected sensor, or a column written without one)",
                    rejected_dead.join(", ")
                ));
            }
            if !rejected_empty.is_empty() {
                why.push_str(&format!(
                    " ({} in the file without a sample)",
                    rejected_empty.join(", ")
                ));
            }
            if format == Some(LogFormat::Vbox)
                && matches!(s, Signal::AccelLong | Signal::AccelLat)
                && rejected_dead.is_empty()
            {
                why.push_str(" (this VBOX log has no accelerometer channel: GPS only)");
            }
            missing.push((s, why));
            continue;
        };
        let (mut scale, mut offset, mut note) = (u.scale, u.offset, String::new());
        let from_gps = computed_from_gps(format, l, accel_from_gps);
        if l.unit.trim().is_empty() && s == Signal::Throttle {
            note = "no unit in the file: taken as %".into();
        }
        if s == Signal::Course {
            note = if l.unit.trim().is_empty() {
                "no unit in the file: taken as degrees; clockwise from north, checked against the GPS path".into()
            } else {
                "clockwise from north (a compass bearing), checked against the GPS path".into()
            };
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
                Some(LogFormat::AimCsv) if s == Signal::AccelLat => {
                    // AiM's lateral acceleration is positive in right-hand corners: a real
                    // single-seater export turned against its GPS path in 100 % of the
                    // cornering samples. With a GPS path the axes are checked on the data.
                    scale = -scale;
                    offset = -offset;
                    "AiM lateral is right-positive: flipped to ISO 8855 (checked against the GPS path when the file has one)".into()
                }
                Some(LogFormat::RaceChrono) => {
                    "RaceChrono sign is ISO 8855 (left positive), checked on a real export (Tianma): lateral_acc agrees in sign with the GPS path's turning on 99.7 % of cornering samples: not flipped".into()
                }
                Some(LogFormat::TrackAddict) => {
                    "TrackAddict's Accel Y is left positive (the phone's axes as mounted; checked against the GPS path): not flipped".into()
                }
                Some(LogFormat::RaceBox) if s == Signal::AccelLat => {
                    "RaceBox GForceY is left positive (ISO 8855; checked against the GPS path): not flipped".into()
                }
                _ => "sign taken as logged (left positive); checked against the GPS path when the file has one".into(),
            };
        }
        if format == Some(LogFormat::RaceChrono) && from_gps {
            let calc = "source 'calc': RaceChrono derives it from GPS (speed and heading), not an accelerometer: smoothed and late in fast transients";
            note = if note.is_empty() {
                calc.to_string()
            } else {
                format!("{note}; {calc}")
            };
        }
        if s == Signal::AccelLong && format == Some(LogFormat::TrackAddict) {
            // TrackAddict's Accel X is positive when braking (the layout's convention, and
            // a real export's Accel X falls while its GPS speed rises).
            scale = -scale;
            offset = -offset;
            note = "TrackAddict's Accel X is positive when braking: flipped to forward positive (checked against the speed when the file has a GPS path)".into();
        }
        if s == Signal::AccelLong && format == Some(LogFormat::RaceBox) {
            note = "RaceBox GForceX is forward positive: not flipped (checked against the speed)"
                .into();
        }
        if format == Some(LogFormat::HarrysLapTimer)
            && matches!(s, Signal::AccelLong | Signal::AccelLat)
        {
            let what = "Harry's LapTimer acceleration, as logged (LapTimer's own, from the phone or calculated from GPS: see ACCELERATIONSOURCE); checked against the GPS path";
            note = if note.is_empty() {
                what.into()
            } else {
                format!("{note}; {what}")
            };
        }
        if s == Signal::Distance && same_name(&l.title, "Lap Distance") {
            offset = 0.0;
            note = "resets each lap; ingest bridges the resets with ∫v dt".into();
        }
        signals.insert(
            s,
            Source {
                from_gps,
                ..Source::new(&l.topic, &l.field, scale, offset)
            },
        );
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
    let axes = if xy && signals.contains_key(&Signal::Speed) {
        let gps_computed: Vec<(String, String)> = logged
            .iter()
            .filter(|l| computed_from_gps(format, l, accel_from_gps))
            .map(|l| (l.topic.clone(), l.field.clone()))
            .collect();
        check_axes(
            path,
            data,
            &logged,
            &gps_computed,
            &mut signals,
            &mut fed_by,
            &mut missing,
        )?
    } else {
        Vec::new()
    };
    Ok(Some(BuiltinMap {
        format,
        map: ChannelMap {
            signals,
            start_line: None,
            canonical: false,
            track_length_m: None,
            gps_update_hz,
        },
        fed_by,
        missing,
        axes,
    }))
}

/// Reads `(topic, field)` pairs in one pass: (log time ns, raw value) per pair.
fn read_fields(
    path: &Path,
    data: &[u8],
    wanted: &[(String, String)],
) -> Result<Vec<Vec<(u64, f64)>>> {
    let mut by_topic: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for (i, (t, _)) in wanted.iter().enumerate() {
        by_topic.entry(t.as_str()).or_default().push(i);
    }
    let topics: Vec<&str> = by_topic.keys().copied().collect();
    let mut out = vec![Vec::new(); wanted.len()];
    // Channel id → its compiled fields (those of its topic in `wanted`, in order) and the
    // values buffer.
    let mut extractors: BTreeMap<u16, (decode::Extractor, Vec<Option<f64>>)> = BTreeMap::new();
    reader::read_topics(path, data, &topics, &|_, _| {}, |m| {
        let Some(idx) = by_topic.get(m.channel.topic.as_str()) else {
            return Ok(());
        };
        let (ex, vals) = match extractors.entry(m.channel.id) {
            std::collections::btree_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::btree_map::Entry::Vacant(e) => {
                let d = decode::Decoder::new(&decode::ChannelSchema::of(m.channel))
                    .map_err(|e| e.into_error(path))?;
                let fields: Vec<&str> = idx.iter().map(|&i| wanted[i].1.as_str()).collect();
                let ex = d.compile(&fields, None).map_err(|e| e.into_error(path))?;
                let n = ex.len();
                e.insert((ex, vec![None; n]))
            }
        };
        if ex.extract(m.data, vals).is_ok() {
            for (k, &i) in idx.iter().enumerate() {
                if let Some(x) = vals[k].filter(|x| x.is_finite()) {
                    out[i].push((m.log_time, x));
                }
            }
        }
        Ok(())
    })?;
    for s in &mut out {
        s.sort_by_key(|p| p.0);
    }
    Ok(out)
}

/// The IMU axes against the GPS path and the speed: every logged acceleration and
/// angular-rate channel is compared with v·ψ̇, dv/dt and ψ̇ (see [`super::axes`]); the
/// channels found replace the name-based choice of `accel_lat`, `accel_long` and
/// `yaw_rate`, with their sign, gain and offset repaired and stated.
fn check_axes(
    path: &Path,
    data: &[u8],
    logged: &[Logged],
    gps_computed: &[(String, String)],
    signals: &mut BTreeMap<Signal, Source>,
    fed_by: &mut Vec<FedBy>,
    missing: &mut Vec<(Signal, String)>,
) -> Result<Vec<AxisNote>> {
    use super::axes;
    // Channels the logger computes from its GPS (`gps_computed`, whether mapped or not)
    // say so on whichever axis they feed, a repair's included.
    let accels: Vec<(&Logged, units::Unit)> = logged
        .iter()
        .filter_map(|l| units::lookup_as(&l.unit, Quantity::Acceleration).map(|u| (l, u)))
        .collect();
    let gyros: Vec<(&Logged, units::Unit)> = logged
        .iter()
        .filter_map(|l| units::lookup_as(&l.unit, Quantity::AngularRate).map(|u| (l, u)))
        .collect();
    if accels.is_empty() && gyros.is_empty() {
        return Ok(Vec::new());
    }
    let speed = signals[&Signal::Speed].clone();
    let mut wanted = vec![
        (speed.topic.clone(), speed.field.clone()),
        (XY_TOPIC.to_string(), "x_m".to_string()),
        (XY_TOPIC.to_string(), "y_m".to_string()),
    ];
    wanted.extend(
        accels
            .iter()
            .chain(&gyros)
            .map(|(l, _)| (l.topic.clone(), l.field.clone())),
    );
    let mut series = read_fields(path, data, &wanted)?.into_iter();
    let si = |s: Vec<(u64, f64)>, scale: f64, offset: f64| -> Vec<(u64, f64)> {
        s.into_iter()
            .map(|(t, x)| (t, x * scale + offset))
            .collect()
    };
    let mut next = || series.next().unwrap_or_default();
    let v = si(next(), speed.scale, speed.offset);
    let (x, y) = (next(), next());
    let Some(refs) = axes::references(&v, &x, &y) else {
        return Ok(Vec::new());
    };
    let acc_si: Vec<axes::Series> = accels
        .iter()
        .map(|(_, u)| si(next(), u.scale, u.offset))
        .collect();
    let gyro_si: Vec<axes::Series> = gyros
        .iter()
        .map(|(_, u)| si(next(), u.scale, u.offset))
        .collect();
    let found = axes::find(&refs, &acc_si, &gyro_si);
    let delay_s = found.delay_s;
    let mut notes = Vec::new();
    let (lat_found, long_found) = (found.lateral.is_some(), found.longitudinal.is_some());
    for (sig, axis, pool) in [
        (Signal::AccelLat, found.lateral, &accels),
        (Signal::AccelLong, found.longitudinal, &accels),
        (Signal::YawRate, found.yaw, &gyros),
    ] {
        let Some(axis) = axis else {
            continue;
        };
        let (l, u) = pool[axis.candidate];
        // One channel is one axis: a candidate that the names give to the other
        // accelerometer signal, for which the data found no axis of its own to take its
        // place, is left to it (a phone on 1 Hz GPS: its lateral 'Accel Y' correlated
        // +0.50 with dv/dt, and fed both signals).
        let other = match sig {
            Signal::AccelLat => Some((Signal::AccelLong, long_found)),
            Signal::AccelLong => Some((Signal::AccelLat, lat_found)),
            _ => None,
        };
        if let Some((o, false)) = other {
            let named_other = fed_by
                .iter()
                .any(|f| f.signal == o && f.topic == l.topic && f.field == l.field);
            // As the other axis, at the same lag: the data decides only where it tells
            // the two apart.
            let other_ref = if o == Signal::AccelLat {
                axes::Reference::Lateral
            } else {
                axes::Reference::Longitudinal
            };
            // `None`: the data cannot weigh it as the other axis, so cannot tell them apart.
            let as_other =
                axes::fit_at_lag(&refs, other_ref, &acc_si[axis.candidate], axis.fit.lag_s)
                    .map(|f| f.corr.abs());
            if named_other && as_other.is_none_or(|c| c >= axis.fit.corr.abs()) {
                let as_other = as_other.map_or("not weighed".to_string(), |c| format!("{c:.2}"));
                let said = format!(
                    "the data's best {} candidate, '{}' (correlation {:+.2} with {}, {as_other:.2} as {}), is {} by its name, and no {} axis was found to take its place: left as named",
                    sig.key(),
                    l.title,
                    axis.fit.corr,
                    axis.reference.describe(),
                    o.key(),
                    o.key(),
                    o.key()
                );
                match fed_by.iter_mut().find(|f| f.signal == sig) {
                    Some(f) if f.note.is_empty() => f.note = said,
                    Some(f) => f.note = format!("{}; {said}", f.note),
                    None => {
                        if let Some(m) = missing.iter_mut().find(|m| m.0 == sig) {
                            m.1 = format!("{} ({said})", m.1);
                        }
                    }
                }
                continue;
            }
            if let (true, Some(as_other)) = (named_other, as_other) {
                // The data tells this channel is `sig`, not `o`: `o` loses it.
                signals.remove(&o);
                fed_by.retain(|f| f.signal != o);
                missing.push((
                    o,
                    format!(
                        "'{}', {} by its name, is {} by the data (correlation {:+.2} with {}, {as_other:.2} as {}), and no other channel is {}",
                        l.title,
                        o.key(),
                        sig.key(),
                        axis.fit.corr,
                        axis.reference.describe(),
                        o.key(),
                        o.key()
                    ),
                ));
            }
        }
        let by_name = fed_by
            .iter()
            .find(|f| f.signal == sig)
            .map(|f| f.channel.clone());
        // The name-based note of the same channel (a logger's convention) is kept, said
        // to fail where the data turns the channel the other way than the convention did.
        let prev_note = fed_by
            .iter()
            .find(|f| f.signal == sig && f.channel == l.title)
            .filter(|f| !f.note.is_empty())
            .map(|f| {
                let flipped_by_name = f.scale.signum() != u.scale.signum();
                if flipped_by_name != (axis.gain_applied < 0.0) {
                    format!("{}, but not on this file: the data decides", f.note)
                } else {
                    f.note.clone()
                }
            });
        let mut repairs = Vec::new();
        if let Some(n) = by_name.as_deref().filter(|n| *n != l.title) {
            repairs.push(format!("'{}' instead of '{n}'", l.title));
        } else if by_name.is_none() {
            repairs.push(format!("'{}' found as {} axis", l.title, sig.key()));
        }
        if axis.gain_applied < 0.0 {
            repairs.push("sign flipped".to_string());
        }
        if axis.gain_applied.abs() != 1.0 {
            repairs.push(format!("gain {:.3} divided out", axis.gain_applied.abs()));
        }
        let si_unit = if sig == Signal::YawRate {
            "rad/s"
        } else {
            "m/s²"
        };
        if axis.offset_applied != 0.0 {
            repairs.push(format!(
                "offset {:+.3} {si_unit} removed",
                axis.offset_applied
            ));
        }
        if delay_s != 0.0 {
            repairs.push(format!(
                "delayed {delay_s:.1} s to meet the GPS (the IMU axes' common lag)"
            ));
        }
        let reference = axis.reference.describe();
        let evidence = format!(
            "correlation {:+.2} with {reference} over {} samples (GPS lag {:.1} s), reads {:+.3}·reference {:+.3} {si_unit}",
            axis.fit.corr, axis.fit.samples, axis.fit.lag_s, axis.fit.gain, axis.fit.offset
        );
        let text = if repairs.is_empty() {
            format!(
                "{}: '{}' checked against the GPS path, taken as logged ({evidence})",
                sig.key(),
                l.title
            )
        } else {
            format!(
                "{}: '{}' repaired from the data: {} ({evidence})",
                sig.key(),
                l.title,
                repairs.join(", ")
            )
        };
        let (cs, co) = axis.correction();
        let scale = u.scale * cs;
        let offset = u.offset * cs + co;
        signals.insert(
            sig,
            Source {
                delay_s,
                // Against dv/dt or v·ψ̇ of the speed as logged: a speed ingest repairs
                // by a factor takes this gain with it.
                speed_referenced: sig != Signal::YawRate && axis.gain_applied.abs() != 1.0,
                from_gps: gps_computed.contains(&(l.topic.clone(), l.field.clone())),
                ..Source::new(&l.topic, &l.field, scale, offset)
            },
        );
        fed_by.retain(|f| f.signal != sig);
        missing.retain(|(s, _)| *s != sig);
        fed_by.push(FedBy {
            signal: sig,
            topic: l.topic.clone(),
            field: l.field.clone(),
            channel: l.title.clone(),
            unit: l.unit.clone(),
            scale,
            offset,
            note: {
                let data = if repairs.is_empty() {
                    "checked against the GPS path: as logged".to_string()
                } else {
                    format!("found from the data: {}", repairs.join(", "))
                };
                match &prev_note {
                    Some(n) => format!("{n}; {data}"),
                    None => data,
                }
            },
        });
        notes.push(AxisNote {
            signal: sig,
            channel: l.title.clone(),
            by_name,
            fit: axis.fit,
            repairs,
            text,
        });
    }
    fed_by.sort_by_key(|f| f.signal);
    Ok(notes)
}
