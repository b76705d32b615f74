//! Writing a simulated session as MCAP: the canonical layout (`/vehicle/telemetry`,
//! `lapmcap.VehicleTelemetry`, one JSON message per sample), a split layout that looks
//! like a real logger (several topics, other field names and units, different rates, a
//! lap-timing beacon), read back through `fixtures/maps/split.toml`, and the ROS 2 and
//! protobuf layouts of racing stacks ([`super::ros2`], [`super::foxglove`]).

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{Sample, Session};
use crate::error::{Error, Result};
use crate::schema;

/// Message layouts `simulate` can write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Layout {
    /// `/vehicle/telemetry` with every canonical field, one message per sample.
    Canonical,
    /// `/can/vehicle_speed` (km/h, half rate), `/imu/data` (full rate), `/driver/pedals`
    /// (percent, half rate), `/gps/local` (fifth rate), `/timing/lap` (one message per
    /// line crossing).
    Split,
    /// A ROS 2 bag (cdr, ros2msg): `sensor_msgs/msg/Imu` (full rate),
    /// `nav_msgs/msg/Odometry`, pedal and brake reports in percent, wheel speeds in km/h
    /// (half rate), no lap counter; read with `fixtures/maps/ros2.toml`.
    Ros2,
    /// Foxglove-style protobuf: `racecar.Imu` (full rate), `foxglove.PoseInFrame` and
    /// `racecar.VehicleState` (half rate); read with `fixtures/maps/protobuf.toml`.
    Protobuf,
}

impl Layout {
    /// Every layout, in the order of [`Layout::NAMES`].
    pub const ALL: [Layout; 4] = [
        Layout::Canonical,
        Layout::Split,
        Layout::Ros2,
        Layout::Protobuf,
    ];
    /// The names on the command line.
    pub const NAMES: [&'static str; 4] = ["canonical", "split", "ros2", "protobuf"];

    /// The layout's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Layout::Canonical => "canonical",
            Layout::Split => "split",
            Layout::Ros2 => "ros2",
            Layout::Protobuf => "protobuf",
        }
    }
}

impl std::fmt::Display for Layout {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Layout {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        Layout::NAMES
            .iter()
            .zip(Layout::ALL)
            .find(|(n, _)| **n == s)
            .map(|(_, l)| l)
            .ok_or_else(|| {
                format!(
                    "unknown layout '{s}' (expected {})",
                    Layout::NAMES.join(", ")
                )
            })
    }
}

fn json_schema(title: &str, props: &str) -> String {
    format!(
        r#"{{"$schema":"https://json-schema.org/draft/2020-12/schema","title":"{title}","type":"object","properties":{{{props}}}}}"#
    )
}

fn canonical_json(s: &Sample) -> String {
    format!(
        concat!(
            r#"{{"speed_mps":{:.2},"accel_long_mps2":{:.2},"accel_lat_mps2":{:.2},"throttle":{:.3},"#,
            r#""brake":{:.3},"yaw_rate_radps":{:.3},"x_m":{:.2},"y_m":{:.2},"slope_rad":{:.4},"#,
            r#""lap":{},"distance_m":{:.1},"course_rad":{:.3}}}"#
        ),
        s.speed_mps,
        s.accel_long_mps2,
        s.accel_lat_mps2,
        s.throttle,
        s.brake,
        s.yaw_rate_radps,
        s.x_m,
        s.y_m,
        s.slope_rad,
        s.lap,
        s.distance_m,
        s.course_rad
    )
}

/// The log time of the first sample of a simulated session [ns]: a fixed start keeps
/// `simulate` byte-for-byte reproducible.
pub const T0_NS: u64 = 1_700_000_000_000_000_000;

/// `lapmcap simulate`: the session as MCAP in `layout` (starting at [`T0_NS`]) and, when
/// `truth` is given, what the simulator knows to be true as JSON there. Both atomic.
pub fn write_session(
    path: &Path,
    truth: Option<&Path>,
    session: &Session,
    layout: Layout,
) -> Result<()> {
    write_mcap(path, session, layout, T0_NS)?;
    if let Some(t) = truth {
        let text = serde_json::to_string_pretty(&session.truth)
            .map_err(|e| Error::output(t, e.to_string()))?;
        crate::atomic::write_bytes_atomic(t, text.as_bytes())?;
    }
    Ok(())
}

/// The sample with each field at the precision the canonical JSON prints it
/// ([`canonical_json`]), so that every layout carries the numbers of its canonical twin.
pub(super) fn as_logged(s: &Sample) -> Sample {
    let r = |x: f64, digits: usize| format!("{x:.digits$}").parse().unwrap_or(x);
    Sample {
        speed_mps: r(s.speed_mps, 2),
        accel_long_mps2: r(s.accel_long_mps2, 2),
        accel_lat_mps2: r(s.accel_lat_mps2, 2),
        throttle: r(s.throttle, 3),
        brake: r(s.brake, 3),
        yaw_rate_radps: r(s.yaw_rate_radps, 3),
        x_m: r(s.x_m, 2),
        y_m: r(s.y_m, 2),
        slope_rad: r(s.slope_rad, 4),
        distance_m: r(s.distance_m, 1),
        course_rad: r(s.course_rad, 3),
        ..*s
    }
}

/// The MCAP writer of every simulated layout: chunked, zstd level 19, 4 MiB chunks, with
/// summary and indexes; messages numbered from 1 per channel, stamped at
/// `t0_ns` + the sample time; errors name the destination.
pub(super) struct SimWriter<'p, W: std::io::Write + std::io::Seek> {
    w: mcap::Writer<W>,
    path: &'p Path,
    t0_ns: u64,
    seq: BTreeMap<u16, u32>,
}

impl<W: std::io::Write + std::io::Seek> SimWriter<'_, W> {
    fn err(&self, e: mcap::McapError) -> Error {
        Error::mcap_write(self.path, e)
    }

    /// A channel with its schema; returns its id.
    pub fn channel(
        &mut self,
        schema: &str,
        schema_encoding: &str,
        schema_data: &[u8],
        topic: &str,
        message_encoding: &str,
    ) -> Result<u16> {
        let sid = self
            .w
            .add_schema(schema, schema_encoding, schema_data)
            .map_err(|e| self.err(e))?;
        self.w
            .add_channel(sid, topic, message_encoding, &BTreeMap::new())
            .map_err(|e| self.err(e))
    }

    /// One message on channel `ch` at sample time `t_s` [s].
    pub fn put(&mut self, ch: u16, t_s: f64, data: &[u8]) -> Result<()> {
        let q = self.seq.entry(ch).or_default();
        *q += 1;
        let t = self.t0_ns + (t_s * 1e9).round() as u64;
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: *q,
            log_time: t,
            publish_time: t,
        };
        self.w
            .write_to_known_channel(&header, data)
            .map_err(|e| self.err(e))
    }
}

/// Writes a simulated layout to `path` atomically: `fill` adds its channels and messages
/// to a [`SimWriter`] with the header `profile` ("" or e.g. "ros2").
pub(super) fn write_layout(
    path: &Path,
    profile: &str,
    t0_ns: u64,
    fill: impl FnOnce(&mut SimWriter<'_, BufWriter<&mut std::fs::File>>) -> Result<()>,
) -> Result<()> {
    crate::atomic::write_atomic(path, |file| {
        let mcap_err = |e: mcap::McapError| Error::mcap_write(path, e);
        let w = mcap::WriteOptions::new()
            .profile(profile)
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(19)
            .chunk_size(Some(4 << 20))
            .library(concat!("lapmcap ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(mcap_err)?;
        let mut sw = SimWriter {
            w,
            path,
            t0_ns,
            seq: BTreeMap::new(),
        };
        fill(&mut sw)?;
        sw.w.finish().map_err(mcap_err)?;
        Ok(())
    })
}

/// Writes the session as an MCAP file (chunked, zstd, with summary and indexes),
/// atomically. `t0_ns` is the log time of the first sample.
pub fn write_mcap(path: &Path, session: &Session, layout: Layout, t0_ns: u64) -> Result<()> {
    match layout {
        Layout::Ros2 => super::ros2::write_mcap(path, session, t0_ns),
        Layout::Protobuf => super::foxglove::write_mcap(path, session, t0_ns),
        Layout::Canonical => write_layout(path, "", t0_ns, |w| {
            let ch = w.channel(
                schema::VEHICLE_TELEMETRY,
                "jsonschema",
                schema::VEHICLE_TELEMETRY_JSON.as_bytes(),
                crate::ingest::map::CANONICAL_TOPIC,
                "json",
            )?;
            for s in &session.samples {
                w.put(ch, s.t_s, canonical_json(s).as_bytes())?;
            }
            Ok(())
        }),
        Layout::Split => write_layout(path, "", t0_ns, |w| write_split(w, session)),
    }
}

/// The split logger layout: five topics at their own rates.
fn write_split<W: std::io::Write + std::io::Seek>(
    w: &mut SimWriter<'_, W>,
    session: &Session,
) -> Result<()> {
    let add = |w: &mut SimWriter<'_, W>, name: &str, props: &str, topic: &str| {
        w.channel(
            name,
            "jsonschema",
            json_schema(name, props).as_bytes(),
            topic,
            "json",
        )
    };
    let num = r#"{"type":"number"}"#;
    let speed = add(
        w,
        "logger.Speed",
        &format!(r#""speed_kph":{num}"#),
        "/can/vehicle_speed",
    )?;
    let imu = add(
        w,
        "logger.Imu",
        r#""linear_acceleration":{"type":"object"},"angular_velocity":{"type":"object"}"#,
        "/imu/data",
    )?;
    let pedals = add(
        w,
        "logger.Pedals",
        &format!(r#""throttle_pct":{num},"brake_pct":{num}"#),
        "/driver/pedals",
    )?;
    let gps = add(
        w,
        "logger.LocalPosition",
        r#""position":{"type":"object"},"course_deg":{"type":"number"}"#,
        "/gps/local",
    )?;
    let timing = add(
        w,
        "logger.LapBeacon",
        r#""lap_number":{"type":"integer"}"#,
        "/timing/lap",
    )?;
    let mut crossings = session.crossings.iter().peekable();
    // The lap counter before the first crossing: the first sample's lap.
    if let Some(first) = session.samples.first() {
        if crossings.peek().is_none_or(|c| c.0 > first.t_s) {
            w.put(
                timing,
                first.t_s,
                format!(r#"{{"lap_number":{}}}"#, first.lap).as_bytes(),
            )?;
        }
    }
    for (i, s) in session.samples.iter().enumerate() {
        while let Some(&&(tc, lap)) = crossings.peek() {
            if tc > s.t_s {
                break;
            }
            w.put(timing, tc, format!(r#"{{"lap_number":{lap}}}"#).as_bytes())?;
            crossings.next();
        }
        w.put(
            imu,
            s.t_s,
            format!(
                r#"{{"linear_acceleration":{{"x":{:.2},"y":{:.2},"z":9.81}},"angular_velocity":{{"x":0.0,"y":0.0,"z":{:.3}}}}}"#,
                s.accel_long_mps2, s.accel_lat_mps2, s.yaw_rate_radps
            )
            .as_bytes(),
        )?;
        if i % 2 == 0 {
            w.put(
                speed,
                s.t_s,
                format!(r#"{{"speed_kph":{:.2}}}"#, s.speed_mps * 3.6).as_bytes(),
            )?;
            w.put(
                pedals,
                s.t_s,
                format!(
                    r#"{{"throttle_pct":{:.1},"brake_pct":{:.1}}}"#,
                    s.throttle * 100.0,
                    s.brake * 100.0
                )
                .as_bytes(),
            )?;
        }
        if i % 5 == 0 {
            w.put(
                gps,
                s.t_s,
                format!(
                    r#"{{"position":{{"x":{:.2},"y":{:.2}}},"course_deg":{:.2}}}"#,
                    s.x_m,
                    s.y_m,
                    s.course_rad.to_degrees()
                )
                .as_bytes(),
            )?;
        }
    }
    Ok(())
}
