//! `simulate --layout protobuf`: a simulated session as a Foxglove-style protobuf
//! recording, the layout of `fixtures/oval-protobuf.mcap` and
//! `fixtures/maps/protobuf.toml` (scripts/make_layout_fixtures.py writes the same types
//! with the official Python writer):
//! - `/imu`, `racecar.Imu` (linear acceleration, angular velocity), every sample;
//! - `/pose`, `foxglove.PoseInFrame`, every second sample;
//! - `/vehicle/state`, `racecar.VehicleState` (speed, pedals in percent, lap, wheel speeds
//!   in km/h, gear, drive mode), every second sample.
//!
//! Each schema record holds the FileDescriptorSet of its type's file and the files it
//! imports, built here with `prost-types`; messages are `prost-reflect` dynamic messages
//! of those descriptors (proto3: zero fields are left off the wire). Time stamps are
//! `google.protobuf.Timestamp`s equal to the log times; values have the canonical
//! layout's precision.

use std::path::Path;

use prost::Message as _;
use prost_reflect::prost_types::field_descriptor_proto::{Label, Type};
use prost_reflect::prost_types::{
    DescriptorProto, EnumDescriptorProto, EnumValueDescriptorProto, FieldDescriptorProto,
    FileDescriptorProto, FileDescriptorSet,
};
use prost_reflect::{DescriptorPool, DynamicMessage, MessageDescriptor, Value};

use super::write::as_logged;
use super::Session;
use crate::error::{Error, Result};

fn field(name: &str, number: i32, ty: Type, type_name: Option<&str>) -> FieldDescriptorProto {
    FieldDescriptorProto {
        name: Some(name.into()),
        number: Some(number),
        label: Some(Label::Optional as i32),
        r#type: Some(ty as i32),
        type_name: type_name.map(String::from),
        ..Default::default()
    }
}

fn repeated(mut f: FieldDescriptorProto) -> FieldDescriptorProto {
    f.label = Some(Label::Repeated as i32);
    f
}

fn message(name: &str, fields: Vec<FieldDescriptorProto>) -> DescriptorProto {
    DescriptorProto {
        name: Some(name.into()),
        field: fields,
        ..Default::default()
    }
}

fn file(
    name: &str,
    package: &str,
    deps: &[&str],
    messages: Vec<DescriptorProto>,
) -> FileDescriptorProto {
    FileDescriptorProto {
        name: Some(name.into()),
        package: Some(package.into()),
        dependency: deps.iter().map(|d| d.to_string()).collect(),
        message_type: messages,
        syntax: Some("proto3".into()),
        ..Default::default()
    }
}

/// The files of the layout, each after the files it imports.
fn files() -> Vec<FileDescriptorProto> {
    use Type::{Bool, Double, Enum, Float, Message, Sint32, String as Str, Uint32};
    let ts = Some(".google.protobuf.Timestamp");
    let v3 = Some(".foxglove.Vector3");
    let xyz = |names: &[&str]| -> Vec<FieldDescriptorProto> {
        names
            .iter()
            .enumerate()
            .map(|(i, n)| field(n, i as i32 + 1, Double, None))
            .collect()
    };
    let mut state = file(
        "racecar/VehicleState.proto",
        "racecar",
        &["google/protobuf/timestamp.proto"],
        vec![message(
            "VehicleState",
            vec![
                field("timestamp", 1, Message, ts),
                field("speed_mps", 2, Double, None),
                field("throttle_pct", 3, Float, None),
                field("brake_pct", 4, Float, None),
                field("lap", 5, Uint32, None),
                repeated(field("wheel_speed_kph", 6, Double, None)),
                field("gear", 7, Sint32, None),
                field("mode", 8, Enum, Some(".racecar.DriveMode")),
                field("pit_limiter", 9, Bool, None),
            ],
        )],
    );
    state.enum_type.push(EnumDescriptorProto {
        name: Some("DriveMode".into()),
        value: ["DRIVE_MODE_UNKNOWN", "DRIVE_MODE_RACE", "DRIVE_MODE_PIT"]
            .iter()
            .enumerate()
            .map(|(i, n)| EnumValueDescriptorProto {
                name: Some(n.to_string()),
                number: Some(i as i32),
                ..Default::default()
            })
            .collect(),
        ..Default::default()
    });
    vec![
        file(
            "google/protobuf/timestamp.proto",
            "google.protobuf",
            &[],
            vec![message(
                "Timestamp",
                vec![
                    field("seconds", 1, Type::Int64, None),
                    field("nanos", 2, Type::Int32, None),
                ],
            )],
        ),
        file(
            "foxglove/Vector3.proto",
            "foxglove",
            &[],
            vec![message("Vector3", xyz(&["x", "y", "z"]))],
        ),
        file(
            "foxglove/Quaternion.proto",
            "foxglove",
            &[],
            vec![message("Quaternion", xyz(&["x", "y", "z", "w"]))],
        ),
        file(
            "foxglove/Pose.proto",
            "foxglove",
            &["foxglove/Vector3.proto", "foxglove/Quaternion.proto"],
            vec![message(
                "Pose",
                vec![
                    field("position", 1, Message, v3),
                    field("orientation", 2, Message, Some(".foxglove.Quaternion")),
                ],
            )],
        ),
        file(
            "foxglove/PoseInFrame.proto",
            "foxglove",
            &["google/protobuf/timestamp.proto", "foxglove/Pose.proto"],
            vec![message(
                "PoseInFrame",
                vec![
                    field("timestamp", 1, Message, ts),
                    field("frame_id", 2, Str, None),
                    field("pose", 3, Message, Some(".foxglove.Pose")),
                ],
            )],
        ),
        file(
            "racecar/Imu.proto",
            "racecar",
            &["google/protobuf/timestamp.proto", "foxglove/Vector3.proto"],
            vec![message(
                "Imu",
                vec![
                    field("timestamp", 1, Message, ts),
                    field("frame_id", 2, Str, None),
                    field("angular_velocity", 3, Message, v3),
                    field("linear_acceleration", 4, Message, v3),
                ],
            )],
        ),
        state,
    ]
}

/// The FileDescriptorSet of `file_name` and everything it imports, imports first.
fn descriptor_set(all: &[FileDescriptorProto], file_name: &str) -> Vec<u8> {
    fn add(all: &[FileDescriptorProto], name: &str, out: &mut Vec<FileDescriptorProto>) {
        if out.iter().any(|f| f.name() == name) {
            return;
        }
        if let Some(f) = all.iter().find(|f| f.name() == name) {
            for d in &f.dependency {
                add(all, d, out);
            }
            out.push(f.clone());
        }
    }
    let mut set = Vec::new();
    add(all, file_name, &mut set);
    FileDescriptorSet { file: set }.encode_to_vec()
}

/// A dynamic message with the given fields set (nested messages by path `a.b`).
struct Msg<'p> {
    desc: &'p MessageDescriptor,
    m: DynamicMessage,
}

impl<'p> Msg<'p> {
    fn new(desc: &'p MessageDescriptor) -> Msg<'p> {
        Msg {
            desc,
            m: DynamicMessage::new(desc.clone()),
        }
    }

    /// Sets `path` (dotted, through singular message fields) to `v`.
    fn set(&mut self, path: &str, v: Value) -> Result<()> {
        let bad = |what: &str| {
            Error::model(
                "protobuf layout",
                format!("{}: {what}: {path}", self.desc.full_name()),
            )
        };
        let mut m = &mut self.m;
        let parts: Vec<&str> = path.split('.').collect();
        for p in &parts[..parts.len() - 1] {
            m = m
                .get_field_by_name_mut(p)
                .and_then(|f| f.as_message_mut())
                .ok_or_else(|| bad("no message field"))?;
        }
        m.try_set_field_by_name(parts[parts.len() - 1], v)
            .map_err(|e| bad(&e.to_string()))
    }

    fn stamp(&mut self, t: u64) -> Result<()> {
        self.set("timestamp.seconds", Value::I64((t / 1_000_000_000) as i64))?;
        self.set("timestamp.nanos", Value::I32((t % 1_000_000_000) as i32))
    }
}

/// Writes the session in the protobuf layout (chunked, zstd, with summary and
/// indexes), atomically. `t0_ns` is the log time of the first sample.
pub fn write_mcap(path: &Path, session: &Session, t0_ns: u64) -> Result<()> {
    let all = files();
    let pool = DescriptorPool::from_file_descriptor_set(FileDescriptorSet { file: all.clone() })
        .map_err(|e| Error::model("protobuf layout", e.to_string()))?;
    let desc = |n: &str| {
        pool.get_message_by_name(n)
            .ok_or_else(|| Error::model("protobuf layout", format!("no message {n}")))
    };
    let (imu_d, pose_d, state_d) = (
        desc("racecar.Imu")?,
        desc("foxglove.PoseInFrame")?,
        desc("racecar.VehicleState")?,
    );
    super::write::write_layout(path, "", t0_ns, |w| {
        let mut add = |name: &str, file: &str, topic: &str| {
            w.channel(
                name,
                "protobuf",
                &descriptor_set(&all, file),
                topic,
                "protobuf",
            )
        };
        let imu = add("racecar.Imu", "racecar/Imu.proto", "/imu")?;
        let pose = add(
            "foxglove.PoseInFrame",
            "foxglove/PoseInFrame.proto",
            "/pose",
        )?;
        let state = add(
            "racecar.VehicleState",
            "racecar/VehicleState.proto",
            "/vehicle/state",
        )?;
        for (i, raw) in session.samples.iter().enumerate() {
            let s = as_logged(raw);
            let t = t0_ns + (s.t_s * 1e9).round() as u64;
            let mut put = |ch: u16, m: Msg<'_>| w.put(ch, s.t_s, &m.m.encode_to_vec());
            let mut m = Msg::new(&imu_d);
            m.stamp(t)?;
            m.set("frame_id", Value::String("imu_link".into()))?;
            m.set("angular_velocity.z", Value::F64(s.yaw_rate_radps))?;
            m.set("linear_acceleration.x", Value::F64(s.accel_long_mps2))?;
            m.set("linear_acceleration.y", Value::F64(s.accel_lat_mps2))?;
            m.set("linear_acceleration.z", Value::F64(9.80665))?;
            put(imu, m)?;
            if i % 2 == 1 {
                continue;
            }
            let mut m = Msg::new(&pose_d);
            m.stamp(t)?;
            m.set("frame_id", Value::String("map".into()))?;
            m.set("pose.position.x", Value::F64(s.x_m))?;
            m.set("pose.position.y", Value::F64(s.y_m))?;
            m.set("pose.orientation.w", Value::F64(1.0))?;
            put(pose, m)?;
            let kph = Value::F64(s.speed_mps * 3.6);
            let mut m = Msg::new(&state_d);
            m.stamp(t)?;
            m.set("speed_mps", Value::F64(s.speed_mps))?;
            m.set("throttle_pct", Value::F32((s.throttle * 100.0) as f32))?;
            m.set("brake_pct", Value::F32((s.brake * 100.0) as f32))?;
            m.set("lap", Value::U32(u32::try_from(s.lap).unwrap_or(0)))?;
            m.set("wheel_speed_kph", Value::List(vec![kph; 4]))?;
            m.set("gear", Value::I32(7))?;
            m.set("mode", Value::EnumNumber(1))?;
            put(state, m)?;
        }
        Ok(())
    })
}
