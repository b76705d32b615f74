//! A channel map suggested from what a file holds: every numeric field of every channel
//! (from its schema, or from its first message for JSON) is matched by name and message
//! type against what each signal is usually called (`sensor_msgs/msg/Imu`'s
//! `linear_acceleration.y` is a lateral acceleration, `pose.pose.position.x` an x
//! position, a field named `throttle` or `pedal_output` on an accelerator topic a
//! throttle, …). `inspect` lists the candidates and a map to start from; units and signs
//! still need a look (ingest checks them).

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use crate::error::Result;
use crate::ingest::decode::{json, ChannelSchema, Decoder};
use crate::ingest::map::Signal;
use crate::ingest::records::{self, Flow};

/// One candidate field for a signal.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Candidate {
    pub topic: String,
    pub field: String,
    /// The field's type as its schema spells it.
    #[serde(rename = "type")]
    pub ty: String,
    /// The message type (schema name).
    pub schema: String,
    /// How well the name matches (higher is better).
    pub score: u32,
}

/// The candidates of one signal, best first.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Suggestion {
    pub signal: Signal,
    pub candidates: Vec<Candidate>,
}

/// Names of each signal: (exact last segments, path suffixes, substrings of the path).
fn patterns(
    sig: Signal,
) -> (
    &'static [&'static str],
    &'static [&'static str],
    &'static [&'static str],
) {
    match sig {
        Signal::Speed => (
            &[
                "speed",
                "speed_mps",
                "speed_kph",
                "speed_kmh",
                "vehicle_speed",
                "ground_speed",
                "gps_speed",
                "velocity",
                "vel",
            ],
            &["twist.twist.linear.x", "twist.linear.x"],
            &["speed"],
        ),
        Signal::AccelLong => (
            &[
                "accel_long",
                "accel_long_mps2",
                "ax",
                "long_acc",
                "longacc",
                "accel_x",
                "g_force_long",
            ],
            &["linear_acceleration.x"],
            &["long"],
        ),
        Signal::AccelLat => (
            &[
                "accel_lat",
                "accel_lat_mps2",
                "ay",
                "lat_acc",
                "lateralacc",
                "accel_y",
                "g_force_lat",
            ],
            &["linear_acceleration.y"],
            &["lat"],
        ),
        Signal::Throttle => (
            &[
                "throttle",
                "throttle_pct",
                "tps",
                "accel_pedal",
                "throttle_pos",
            ],
            &[],
            &["throttle", "accelerator", "pedal"],
        ),
        Signal::Brake => (&["brake", "brake_pct", "brake_pressure"], &[], &["brake"]),
        Signal::YawRate => (
            &["yaw_rate", "yawrate", "yaw_rate_radps", "gyro_z"],
            &["angular_velocity.z"],
            &["yaw"],
        ),
        Signal::X => (&["x_m", "pos_x", "east", "easting"], &["position.x"], &[]),
        Signal::Y => (&["y_m", "pos_y", "north", "northing"], &["position.y"], &[]),
        Signal::Slope => (&["slope", "slope_rad", "grade", "gradient"], &[], &[]),
        Signal::Lap => (&["lap", "lap_number", "lap_count", "laps"], &[], &["lap_n"]),
        Signal::Distance => (
            &["distance", "distance_m", "lap_distance", "odometer"],
            &[],
            &["distance"],
        ),
        Signal::Course => (
            &[
                "course",
                "course_rad",
                "bearing",
                "cog",
                "course_over_ground",
                "track_deg",
            ],
            &[],
            &["course", "bearing"],
        ),
    }
}

fn score(sig: Signal, topic: &str, path: &str) -> u32 {
    let p = path.to_ascii_lowercase().replace(' ', "_");
    let t = topic.to_ascii_lowercase();
    let last = p.rsplit('.').next().unwrap_or(&p);
    let (exact, suffix, sub) = patterns(sig);
    let mut s = 0;
    if exact.contains(&last) {
        s = 3;
    }
    if suffix.iter().any(|x| p.ends_with(x)) {
        s = s.max(4);
    }
    if s == 0 && sub.iter().any(|x| p.contains(x)) {
        s = 1;
    }
    // A GPS coordinate (VBOX `lat`/`long`, `latitude`, `gps_longitude`) is no
    // acceleration, whatever the substring says; nor is a name that says another
    // quantity (`Latitude` matched by `lat`).
    const COORDS: [&str; 5] = ["lat", "long", "lon", "latitude", "longitude"];
    const OTHER: &[&str] = &[
        "latitude",
        "longitude",
        "gps_lat",
        "gps_lon",
        "lat_deg",
        "lon_deg",
    ];
    let bare = last.trim_start_matches("gps_").trim_start_matches("gps");
    if matches!(sig, Signal::AccelLong | Signal::AccelLat)
        && (COORDS.contains(&bare) || (s == 1 && OTHER.iter().any(|x| p.contains(x))))
    {
        s = 0;
    }
    // A pedal field is the throttle only on an accelerator topic, the brake on a brake one.
    if matches!(sig, Signal::Throttle)
        && last.contains("pedal")
        && !(t.contains("accel") || t.contains("throttle"))
    {
        s = 0;
    }
    if matches!(sig, Signal::Brake) && last.contains("pedal") && t.contains("brake") {
        s = s.max(2);
    }
    s
}

/// A channel's topic, schema name and numeric leaves (path, type).
type ChannelLeaves = (String, String, Vec<(String, String)>);

/// The candidates for every signal in the file's bytes.
pub fn suggest(path: &Path, data: &[u8]) -> Result<Vec<Suggestion>> {
    // The numeric leaves of each channel: from its schema, or its first JSON message.
    let mut leaves: BTreeMap<u16, ChannelLeaves> = BTreeMap::new();
    // A file that breaks off still suggests from what came before it.
    let read = records::messages(path, data, |m| {
        if leaves.contains_key(&m.channel.id) {
            return Ok(Flow::Continue);
        }
        let ch = ChannelSchema::of(m.channel);
        let found: Vec<(String, String)> = match Decoder::new(&ch) {
            Ok(d) if d.encoding() == crate::ingest::decode::Encoding::Json => {
                json::leaves_of_message(m.data)
                    .map(|l| {
                        l.into_iter()
                            .map(|l| (l.first_element(), l.ty.to_string()))
                            .collect()
                    })
                    .unwrap_or_default()
            }
            Ok(d) => d
                .leaves()
                .into_iter()
                .map(|l| (l.first_element(), l.ty.to_string()))
                .collect(),
            Err(_) => Vec::new(),
        };
        leaves.insert(
            m.channel.id,
            (m.channel.topic.clone(), ch.schema_name.to_string(), found),
        );
        Ok(Flow::Continue)
    });
    if let Err(e) = read {
        if leaves.is_empty() {
            return Err(e);
        }
    }
    let mut out = Vec::new();
    for sig in Signal::ALL {
        let mut cands: Vec<Candidate> = leaves
            .values()
            .flat_map(|(topic, schema, fields)| {
                fields.iter().filter_map(move |(f, ty)| {
                    let s = score(sig, topic, f);
                    (s > 0).then(|| Candidate {
                        topic: topic.clone(),
                        field: f.clone(),
                        ty: ty.clone(),
                        schema: schema.clone(),
                        score: s,
                    })
                })
            })
            .collect();
        cands.sort_by(|a, b| {
            b.score
                .cmp(&a.score)
                .then(a.topic.cmp(&b.topic))
                .then(a.field.cmp(&b.field))
        });
        cands.truncate(4);
        out.push(Suggestion {
            signal: sig,
            candidates: cands,
        });
    }
    Ok(out)
}

/// A channel map (TOML) with the best candidate of each signal that has one.
pub fn suggested_map(s: &[Suggestion]) -> String {
    let mut t = String::from(
        "# Suggested by lapmcap inspect: check units (scale/offset) and signs (ISO 8855, left positive).\n",
    );
    for sug in s {
        if let Some(c) = sug.candidates.first() {
            t.push_str(&format!(
                "\n[{}]\ntopic = \"{}\"\nfield = \"{}\"   # {} in {}\n",
                sug.signal.key(),
                c.topic,
                c.field,
                c.ty,
                if c.schema.is_empty() { "-" } else { &c.schema }
            ));
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ros_names_score_above_loose_matches() {
        assert_eq!(
            score(Signal::AccelLat, "/imu/data", "linear_acceleration.y"),
            4
        );
        assert_eq!(score(Signal::X, "/odom", "pose.pose.position.x"), 4);
        assert_eq!(
            score(
                Signal::Throttle,
                "/raptor/accelerator_pedal_report",
                "pedal_output"
            ),
            1
        );
        assert_eq!(
            score(Signal::Throttle, "/raptor/brake_report", "pedal_output"),
            0
        );
        assert_eq!(
            score(Signal::Brake, "/raptor/brake_report", "pedal_output"),
            2
        );
        assert_eq!(score(Signal::Speed, "/can", "speed_kph"), 3);
        assert_eq!(score(Signal::Lap, "/timing", "lap_number"), 3);
        assert_eq!(score(Signal::YawRate, "/imu", "linear_acceleration.z"), 0);
        // Issue 20: RaceCapture's GPS channels proposed as accelerations.
        assert_eq!(score(Signal::AccelLat, "/racecapture/5hz", "Latitude"), 0);
        assert_eq!(score(Signal::AccelLong, "/racecapture/5hz", "Longitude"), 0);
        assert_eq!(score(Signal::AccelLat, "/imu", "lat_acc"), 3);
    }
}
