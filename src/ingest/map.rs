//! The channel map: which MCAP topic and field path carries each telemetry signal,
//! with a unit scale and offset (SI value = raw·scale + offset). A TOML file with one
//! table per signal; the canonical layout (`/vehicle/telemetry`) is the built-in default.
//!
//! ```toml
//! [speed]
//! topic = "/can/vehicle_speed"
//! field = "speed_kph"
//! scale = 0.2777777777777778   # km/h → m/s
//! ```

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::units::{self, Quantity};
use crate::error::{Error, Result};

/// A telemetry signal lapmcap understands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Signal {
    Speed,
    AccelLong,
    AccelLat,
    Throttle,
    Brake,
    YawRate,
    X,
    Y,
    Slope,
    Lap,
    Distance,
    /// The GPS course over ground: the direction of travel, clockwise from north (a
    /// compass bearing), unwrapped into a continuous angle on reading.
    Course,
}

impl Signal {
    /// All signals, required ones first.
    pub const ALL: [Signal; 12] = [
        Signal::Speed,
        Signal::AccelLong,
        Signal::AccelLat,
        Signal::Throttle,
        Signal::Brake,
        Signal::YawRate,
        Signal::X,
        Signal::Y,
        Signal::Slope,
        Signal::Lap,
        Signal::Distance,
        Signal::Course,
    ];

    /// Signals without which no lap can be rebuilt.
    pub fn required(self) -> bool {
        matches!(
            self,
            Signal::Speed | Signal::AccelLong | Signal::AccelLat | Signal::Throttle
        )
    }

    /// The key of this signal in a channel-map file.
    pub fn key(self) -> &'static str {
        match self {
            Signal::Speed => "speed",
            Signal::AccelLong => "accel_long",
            Signal::AccelLat => "accel_lat",
            Signal::Throttle => "throttle",
            Signal::Brake => "brake",
            Signal::YawRate => "yaw_rate",
            Signal::X => "x",
            Signal::Y => "y",
            Signal::Slope => "slope",
            Signal::Lap => "lap",
            Signal::Distance => "distance",
            Signal::Course => "course",
        }
    }

    /// The field of the canonical `lapmcap.VehicleTelemetry` message.
    pub fn canonical_field(self) -> &'static str {
        match self {
            Signal::Speed => "speed_mps",
            Signal::AccelLong => "accel_long_mps2",
            Signal::AccelLat => "accel_lat_mps2",
            Signal::Throttle => "throttle",
            Signal::Brake => "brake",
            Signal::YawRate => "yaw_rate_radps",
            Signal::X => "x_m",
            Signal::Y => "y_m",
            Signal::Slope => "slope_rad",
            Signal::Lap => "lap",
            Signal::Distance => "distance_m",
            Signal::Course => "course_rad",
        }
    }
}

impl fmt::Display for Signal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.key())
    }
}

/// Where one signal comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Source {
    /// MCAP topic.
    pub topic: String,
    /// Dotted path into the message (any encoding), e.g. `twist.twist.linear.x`; numeric
    /// segments index arrays.
    pub field: String,
    /// SI value = raw·scale + offset.
    #[serde(default = "one")]
    pub scale: f64,
    #[serde(default)]
    pub offset: f64,
    /// The unit the field is logged in (`km/h`, `mph`, `g`, `%`, `deg/s`, …, see
    /// [`crate::ingest::units`]): converted to SI first, then `scale` and `offset` apply
    /// (e.g. `scale = -1` to flip a sign).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    /// Take the sample time from this field of the message (a time message with integer
    /// seconds and nanoseconds, e.g. `header.stamp`) instead of the MCAP log time. Every
    /// signal of one topic must name the same time field.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_field: Option<String>,
    /// Seconds added to every sample time of this signal: a sensor whose samples are
    /// stamped early (an IMU read ahead of a GPS that reports late) is delayed by a
    /// positive value to meet the others; negative values advance it.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub delay_s: f64,
    /// Its gain was found against the speed channel (a built-in map's accelerometer axis
    /// calibrated against dv/dt or v·ψ̇, see [`crate::logger::axes`]): when ingest
    /// repairs the speed by a factor, this signal is scaled with it. Not in map files.
    #[serde(skip)]
    pub speed_referenced: bool,
    /// The logger computes this signal from its GPS (RaceChrono's `calc`
    /// accelerations): no sensor of its own, and no finer than the GPS's fixes. Set by a
    /// built-in map; not in map files.
    #[serde(skip)]
    pub from_gps: bool,
}

/// The largest delay a map may give a signal [s].
pub const MAX_DELAY_S: f64 = 60.0;

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

fn one() -> f64 {
    1.0
}

impl Source {
    /// A source of `topic`:`field`, raw·scale + offset, no unit, log-time stamped.
    pub fn new(topic: &str, field: &str, scale: f64, offset: f64) -> Source {
        Source {
            topic: topic.to_string(),
            field: field.to_string(),
            scale,
            offset,
            unit: None,
            time_field: None,
            speed_referenced: false,
            from_gps: false,
            delay_s: 0.0,
        }
    }

    /// A sample time [ns] with this signal's delay added (never before 1970).
    pub fn delayed(&self, t_ns: u64) -> u64 {
        if self.delay_s == 0.0 {
            return t_ns;
        }
        (t_ns as i128 + (self.delay_s * 1e9).round() as i128).max(0) as u64
    }

    /// Converts a raw value to SI.
    pub fn apply(&self, raw: f64) -> f64 {
        raw * self.scale + self.offset
    }
}

impl Signal {
    /// What the signal measures, for `unit = "…"` keys (`None`: a count, no unit).
    pub fn quantity(self) -> Option<Quantity> {
        match self {
            Signal::Speed => Some(Quantity::Speed),
            Signal::AccelLong | Signal::AccelLat => Some(Quantity::Acceleration),
            Signal::Throttle | Signal::Brake => Some(Quantity::Ratio),
            Signal::YawRate => Some(Quantity::AngularRate),
            Signal::X | Signal::Y | Signal::Distance => Some(Quantity::Length),
            Signal::Slope | Signal::Course => Some(Quantity::Angle),
            Signal::Lap => None,
        }
    }
}

/// A start/finish line: through a point, across a heading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartLine {
    /// A point of the line in the x/y frame of the data [m].
    pub x_m: f64,
    pub y_m: f64,
    /// The direction of travel across the line, counter-clockwise from +x [deg].
    pub heading_deg: f64,
    /// Crossings farther than this from the point, along the line, do not count [m].
    #[serde(default = "default_half_width")]
    pub half_width_m: f64,
}

/// The default half-width of a start/finish line [m].
pub fn default_half_width() -> f64 {
    30.0
}

/// The map table that gives the start/finish line.
pub const START_LINE_KEY: &str = "start_line";

/// The top-level key of a map that gives the circuit's length [m].
pub const TRACK_LENGTH_KEY: &str = "track_length_m";

/// The topic of the canonical layout.
pub const CANONICAL_TOPIC: &str = "/vehicle/telemetry";

/// Signal → source. Signals absent from the map are not read.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChannelMap {
    pub signals: BTreeMap<Signal, Source>,
    /// The start/finish line in the data's x/y frame (table `[start_line]`), for lap
    /// timing from the path.
    pub start_line: Option<StartLine>,
    /// Whether this is the built-in canonical map (optional signals may then be absent).
    pub canonical: bool,
    /// The circuit's length when known (top-level key `track_length_m`): the reference
    /// that lap segmentation checks every segment against.
    pub track_length_m: Option<f64>,
    /// The GPS's own update rate [Hz] when the logger states it (a built-in map reads it
    /// from the converted file's header); not in map files.
    #[serde(skip)]
    pub gps_update_hz: Option<f64>,
}

impl Default for ChannelMap {
    fn default() -> Self {
        Self::canonical()
    }
}

impl ChannelMap {
    /// The canonical layout: every signal on `/vehicle/telemetry` under its canonical field.
    pub fn canonical() -> ChannelMap {
        let signals = Signal::ALL
            .iter()
            .map(|&s| {
                (
                    s,
                    Source::new(CANONICAL_TOPIC, s.canonical_field(), 1.0, 0.0),
                )
            })
            .collect();
        ChannelMap {
            signals,
            start_line: None,
            canonical: true,
            track_length_m: None,
            gps_update_hz: None,
        }
    }

    /// Reads a channel-map TOML file.
    pub fn from_file(path: &Path) -> Result<ChannelMap> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::parse(&text, path)
    }

    /// Parses channel-map TOML; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<ChannelMap> {
        let table: BTreeMap<String, toml::Value> =
            toml::from_str(text).map_err(|e| Error::input(path, "channel map", e.message()))?;
        let mut signals = BTreeMap::new();
        let mut start_line = None;
        let mut track_length_m = None;
        for (key, value) in table {
            if key == TRACK_LENGTH_KEY {
                let v = value
                    .as_float()
                    .or_else(|| value.as_integer().map(|i| i as f64));
                match v {
                    Some(v) if v.is_finite() && v > 0.0 => track_length_m = Some(v),
                    _ => {
                        return Err(Error::input(
                            path,
                            &key,
                            "must be a positive length in metres",
                        ))
                    }
                }
                continue;
            }
            if key == START_LINE_KEY {
                let line: StartLine = value
                    .try_into()
                    .map_err(|e: toml::de::Error| Error::input(path, &key, e.message()))?;
                let ok = [line.x_m, line.y_m, line.heading_deg]
                    .iter()
                    .all(|v| v.is_finite())
                    && line.half_width_m > 0.0;
                if !ok {
                    return Err(Error::input(
                        path,
                        &key,
                        "x_m, y_m and heading_deg must be finite, half_width_m > 0",
                    ));
                }
                start_line = Some(line);
                continue;
            }
            let signal = Signal::ALL
                .iter()
                .copied()
                .find(|s| s.key() == key)
                .ok_or_else(|| {
                    let known: Vec<&str> = Signal::ALL.iter().map(|s| s.key()).collect();
                    Error::input(
                        path,
                        &key,
                        format!(
                            "unknown signal (known: {}; and the table {START_LINE_KEY}, the key {TRACK_LENGTH_KEY})",
                            known.join(", ")
                        ),
                    )
                })?;
            let src: Source = value
                .try_into()
                .map_err(|e: toml::de::Error| Error::input(path, &key, e.message()))?;
            if src.topic.is_empty() || src.field.is_empty() {
                return Err(Error::input(
                    path,
                    &key,
                    "topic and field must be non-empty",
                ));
            }
            if !(src.scale.is_finite() && src.offset.is_finite() && src.scale != 0.0) {
                return Err(Error::input(
                    path,
                    &key,
                    "scale must be finite and non-zero, offset finite",
                ));
            }
            if !(src.delay_s.is_finite() && src.delay_s.abs() <= MAX_DELAY_S) {
                return Err(Error::input(
                    path,
                    format!("{key}.delay_s"),
                    format!("must be finite and within ±{MAX_DELAY_S} s"),
                ));
            }
            let mut src = src;
            if let Some(u) = &src.unit {
                let want = signal.quantity();
                let unit = match want {
                    Some(q) => units::lookup_as(u, q),
                    None => None,
                }
                .ok_or_else(|| {
                    let expected = want.map_or("no unit (a count)".to_string(), |q| {
                        format!("a unit of {} (SI {})", q.name(), q.si_unit())
                    });
                    Error::input(
                        path,
                        format!("{key}.unit"),
                        format!("unknown unit '{u}' for {key}: expected {expected}"),
                    )
                })?;
                // SI = (raw·u.scale + u.offset)·scale + offset.
                src.offset += unit.offset * src.scale;
                src.scale *= unit.scale;
            }
            signals.insert(signal, src);
        }
        let mut time_fields: BTreeMap<&str, (&Signal, Option<&str>)> = BTreeMap::new();
        for (sig, src) in &signals {
            let tf = src.time_field.as_deref();
            if let Some((other, otf)) = time_fields.insert(&src.topic, (sig, tf)) {
                if otf != tf {
                    return Err(Error::input(
                        path,
                        sig.key(),
                        format!(
                            "time_field {tf:?} differs from {other}'s {otf:?} on the same topic {}",
                            src.topic
                        ),
                    ));
                }
            }
        }
        let map = ChannelMap {
            signals,
            start_line,
            canonical: false,
            track_length_m,
            gps_update_hz: None,
        };
        for s in Signal::ALL.iter().filter(|s| s.required()) {
            if !map.signals.contains_key(s) && !super::derive::derivable(&map, *s) {
                let why = match s {
                    Signal::AccelLat => "required signal is not mapped (nor [x] and [y], from which it would be derived)",
                    _ => "required signal is not mapped",
                };
                return Err(Error::input(path, s.key(), why));
            }
        }
        Ok(map)
    }

    /// The topics the map reads, each once.
    pub fn topics(&self) -> Vec<&str> {
        let mut t: Vec<&str> = self.signals.values().map(|s| s.topic.as_str()).collect();
        t.sort_unstable();
        t.dedup();
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_a_map_with_units() {
        let text = r#"
            [speed]
            topic = "/can/speed"
            field = "speed_kph"
            scale = 0.2777777777777778
            [accel_long]
            topic = "/imu"
            field = "linear_acceleration.x"
            [accel_lat]
            topic = "/imu"
            field = "linear_acceleration.y"
            [throttle]
            topic = "/driver"
            field = "throttle_pct"
            scale = 0.01
        "#;
        let m = ChannelMap::parse(text, Path::new("m.toml")).unwrap();
        assert_eq!(m.topics(), vec!["/can/speed", "/driver", "/imu"]);
        assert!((m.signals[&Signal::Speed].apply(36.0) - 10.0).abs() < 1e-12);
        assert!((m.signals[&Signal::Throttle].apply(50.0) - 0.5).abs() < 1e-12);
        // Units instead of scales; a scale on top flips the sign.
        let text = text
            .replace("scale = 0.2777777777777778", "unit = \"km/h\"")
            .replace("scale = 0.01", "unit = \"%\"")
            .replace(
                "field = \"linear_acceleration.y\"",
                "field = \"linear_acceleration.y\"\nunit = \"g\"\nscale = -1",
            );
        let m = ChannelMap::parse(&text, Path::new("m.toml")).unwrap();
        assert!((m.signals[&Signal::Speed].apply(36.0) - 10.0).abs() < 1e-12);
        assert!((m.signals[&Signal::Throttle].apply(50.0) - 0.5).abs() < 1e-12);
        assert!((m.signals[&Signal::AccelLat].apply(1.0) + 9.80665).abs() < 1e-12);
        let bad = text.replace("unit = \"km/h\"", "unit = \"bar\"");
        let e = ChannelMap::parse(&bad, Path::new("m.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("speed.unit") && e.contains("bar"), "{e}");
        // A delay moves the signal's sample times; an absurd one is refused by name.
        let late = text.replace(
            "field = \"linear_acceleration.x\"",
            "field = \"linear_acceleration.x\"\ndelay_s = 0.8",
        );
        let m = ChannelMap::parse(&late, Path::new("m.toml")).unwrap();
        assert_eq!(
            m.signals[&Signal::AccelLong].delayed(1_000_000_000),
            1_800_000_000
        );
        assert_eq!(m.signals[&Signal::AccelLat].delayed(7), 7);
        let bad = late.replace("delay_s = 0.8", "delay_s = 1e9");
        let e = ChannelMap::parse(&bad, Path::new("m.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("accel_long.delay_s"), "{e}");
    }

    #[test]
    fn names_unknown_and_missing_keys() {
        let e = ChannelMap::parse("[sped]\ntopic='a'\nfield='b'\n", Path::new("m.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("m.toml") && e.contains("sped"), "{e}");
        let e = ChannelMap::parse("[speed]\ntopic='a'\nfield='b'\n", Path::new("m.toml"))
            .unwrap_err()
            .to_string();
        // accel_long is derived from the speed when not mapped; accel_lat needs x and y.
        assert!(e.contains("accel_lat") && e.contains("not mapped"), "{e}");
        let e = ChannelMap::parse("[speed]\ntopic='a'\nfeld='b'\n", Path::new("m.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("speed"), "{e}");
    }
}
