//! Writing a simulated session as MCAP: the canonical layout (`/vehicle/telemetry`,
//! `lapmcap.VehicleTelemetry`, one JSON message per sample) or a split layout that looks
//! like a real logger (several topics, other field names and units, different rates, a
//! lap-timing beacon), read back through `fixtures/maps/split.toml`.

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
}

impl Layout {
    /// The names on the command line.
    pub const NAMES: [&'static str; 2] = ["canonical", "split"];

    /// The layout's name.
    pub fn key(self) -> &'static str {
        match self {
            Layout::Canonical => "canonical",
            Layout::Split => "split",
        }
    }
}

impl std::fmt::Display for Layout {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.key())
    }
}

impl std::str::FromStr for Layout {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        Layout::NAMES
            .iter()
            .zip([Layout::Canonical, Layout::Split])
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
        crate::outputs::atomic::write_bytes_atomic(t, text.as_bytes())?;
    }
    Ok(())
}

/// Writes the session as an MCAP file (chunked, zstd, with summary and indexes),
/// atomically. `t0_ns` is the log time of the first sample.
pub fn write_mcap(path: &Path, session: &Session, layout: Layout, t0_ns: u64) -> Result<()> {
    crate::outputs::atomic::write_atomic(path, |file| {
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
