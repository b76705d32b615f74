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
            r#""lap":{},"distance_m":{:.1}}}"#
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
        s.distance_m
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
        ..*s
    }
}

/// Writes the session as an MCAP file (chunked, zstd, with summary and indexes),
/// atomically. `t0_ns` is the log time of the first sample.
pub fn write_mcap(path: &Path, session: &Session, layout: Layout, t0_ns: u64) -> Result<()> {
    match layout {
        Layout::Ros2 => return super::ros2::write_mcap(path, session, t0_ns),
        Layout::Protobuf => return super::foxglove::write_mcap(path, session, t0_ns),
        Layout::Canonical | Layout::Split => {}
    }
    crate::atomic::write_atomic(path, |file| {
        let mcap_err = |e: mcap::McapError| Error::Mcap {
            path: path.to_path_buf(),
            source: e,
        };
        let opts = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(19)
            .chunk_size(Some(4 << 20))
            .library(concat!("lapmcap ", env!("CARGO_PKG_VERSION")));
        let mut w = opts.create(BufWriter::new(file)).map_err(mcap_err)?;
        let md = BTreeMap::new();
        let ns = |t: f64| t0_ns + (t * 1e9).round() as u64;
        let put = |w: &mut mcap::Writer<_>, ch: u16, seq: &mut u32, t: f64, data: &str| {
            *seq += 1;
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: ch,
                    sequence: *seq,
                    log_time: ns(t),
                    publish_time: ns(t),
                },
                data.as_bytes(),
            )
        };
        match layout {
            Layout::Canonical => {
                let sid = w
                    .add_schema(
                        schema::VEHICLE_TELEMETRY,
                        "jsonschema",
                        schema::VEHICLE_TELEMETRY_JSON.as_bytes(),
                    )
                    .map_err(mcap_err)?;
                let ch = w
                    .add_channel(sid, crate::ingest::map::CANONICAL_TOPIC, "json", &md)
                    .map_err(mcap_err)?;
                let mut seq = 0;
                for s in &session.samples {
                    put(&mut w, ch, &mut seq, s.t_s, &canonical_json(s)).map_err(mcap_err)?;
                }
            }
            Layout::Ros2 | Layout::Protobuf => {}
            Layout::Split => {
                let mut add = |name: &str, props: &str, topic: &str| -> Result<u16> {
                    let sid = w
                        .add_schema(name, "jsonschema", json_schema(name, props).as_bytes())
                        .map_err(mcap_err)?;
                    w.add_channel(sid, topic, "json", &md).map_err(mcap_err)
                };
                let num = r#"{"type":"number"}"#;
                let speed = add(
                    "logger.Speed",
                    &format!(r#""speed_kph":{num}"#),
                    "/can/vehicle_speed",
                )?;
                let imu = add(
                    "logger.Imu",
                    r#""linear_acceleration":{"type":"object"},"angular_velocity":{"type":"object"}"#,
                    "/imu/data",
                )?;
                let pedals = add(
                    "logger.Pedals",
                    &format!(r#""throttle_pct":{num},"brake_pct":{num}"#),
                    "/driver/pedals",
                )?;
                let gps = add(
                    "logger.LocalPosition",
                    r#""position":{"type":"object"}"#,
                    "/gps/local",
                )?;
                let timing = add(
                    "logger.LapBeacon",
                    r#""lap_number":{"type":"integer"}"#,
                    "/timing/lap",
                )?;
                let (mut q_speed, mut q_imu, mut q_ped, mut q_gps, mut q_tim) = (0, 0, 0, 0, 0);
                let mut crossings = session.crossings.iter().peekable();
                // The lap counter before the first crossing: the first sample's lap.
                if let Some(first) = session.samples.first() {
                    if crossings.peek().is_none_or(|c| c.0 > first.t_s) {
                        put(
                            &mut w,
                            timing,
                            &mut q_tim,
                            first.t_s,
                            &format!(r#"{{"lap_number":{}}}"#, first.lap),
                        )
                        .map_err(mcap_err)?;
                    }
                }
                for (i, s) in session.samples.iter().enumerate() {
                    while let Some(&&(tc, lap)) = crossings.peek() {
                        if tc > s.t_s {
                            break;
                        }
                        put(
                            &mut w,
                            timing,
                            &mut q_tim,
                            tc,
                            &format!(r#"{{"lap_number":{lap}}}"#),
                        )
                        .map_err(mcap_err)?;
                        crossings.next();
                    }
                    put(
                        &mut w,
                        imu,
                        &mut q_imu,
                        s.t_s,
                        &format!(
                            r#"{{"linear_acceleration":{{"x":{:.2},"y":{:.2},"z":9.81}},"angular_velocity":{{"x":0.0,"y":0.0,"z":{:.3}}}}}"#,
                            s.accel_long_mps2, s.accel_lat_mps2, s.yaw_rate_radps
                        ),
                    )
                    .map_err(mcap_err)?;
                    if i % 2 == 0 {
                        put(
                            &mut w,
                            speed,
                            &mut q_speed,
                            s.t_s,
                            &format!(r#"{{"speed_kph":{:.2}}}"#, s.speed_mps * 3.6),
                        )
                        .map_err(mcap_err)?;
                        put(
                            &mut w,
                            pedals,
                            &mut q_ped,
                            s.t_s,
                            &format!(
                                r#"{{"throttle_pct":{:.1},"brake_pct":{:.1}}}"#,
                                s.throttle * 100.0,
                                s.brake * 100.0
                            ),
                        )
                        .map_err(mcap_err)?;
                    }
                    if i % 5 == 0 {
                        put(
                            &mut w,
                            gps,
                            &mut q_gps,
                            s.t_s,
                            &format!(r#"{{"position":{{"x":{:.2},"y":{:.2}}}}}"#, s.x_m, s.y_m),
                        )
                        .map_err(mcap_err)?;
                    }
                }
            }
        }
        w.finish().map_err(mcap_err)?;
        Ok(())
    })
}

/// The channel map that reads the split layout.
pub const SPLIT_MAP: &str = include_str!("../../fixtures/maps/split.toml");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn as_logged_holds_the_canonical_json_numbers() {
        let s = Sample {
            t_s: 1.25,
            speed_mps: 52.123_456,
            accel_long_mps2: -3.004_9,
            accel_lat_mps2: 0.005,
            throttle: 0.999_6,
            brake: 0.000_4,
            yaw_rate_radps: -0.123_456,
            x_m: -112.674_9,
            y_m: 72.165,
            slope_rad: 0.012_34,
            lap: 2,
            distance_m: 1234.56,
        };
        let l = as_logged(&s);
        let v: serde_json::Value = serde_json::from_str(&canonical_json(&s)).unwrap();
        let pairs = [
            ("speed_mps", l.speed_mps),
            ("accel_long_mps2", l.accel_long_mps2),
            ("accel_lat_mps2", l.accel_lat_mps2),
            ("throttle", l.throttle),
            ("brake", l.brake),
            ("yaw_rate_radps", l.yaw_rate_radps),
            ("x_m", l.x_m),
            ("y_m", l.y_m),
            ("slope_rad", l.slope_rad),
            ("distance_m", l.distance_m),
        ];
        for (k, x) in pairs {
            assert_eq!(v[k].as_f64(), Some(x), "{k}");
        }
        assert_eq!(
            (l.speed_mps, l.throttle, l.lap, l.t_s),
            (52.12, 1.0, 2, 1.25)
        );
        assert_eq!(canonical_json(&l), canonical_json(&s));
    }
}
