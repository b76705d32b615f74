//! `simulate --layout ros2`: a simulated session as a ROS 2 racing stack's bag (`cdr`
//! messages with `ros2msg` schemas), the layout of `fixtures/oval-ros2.mcap` and
//! `fixtures/maps/ros2.toml` (scripts/make_layout_fixtures.py writes the same types with
//! the official Python encoder):
//! - `/imu/data`, `sensor_msgs/msg/Imu`, every sample;
//! - `/odom`, `nav_msgs/msg/Odometry`, every second sample;
//! - `/raptor_dbw_interface/accelerator_pedal_report` and `/brake_report`, pedals in
//!   percent (float32), every second sample;
//! - `/raptor_dbw_interface/wheel_speed_report`, four wheel speeds in km/h, every second
//!   sample; no lap counter. Header stamps equal the log times.
//!
//! The values are the canonical layout's (same precision), so a file and its canonical
//! twin carry the same samples. A small CDR encoder for these fixed types: little
//! endian, primitives aligned to their size after the 4-byte encapsulation header.

use std::path::Path;

use super::write::as_logged;
use super::Session;
use crate::error::Result;

const SEP: &str =
    "================================================================================";

const TIME: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec";
const HEADER: &str = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id";
const QUATERNION: &str =
    "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1";
const VECTOR3: &str = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z";

fn imu_schema() -> String {
    [
        "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n\
         geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n\
         geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance",
        SEP, HEADER, SEP, TIME, SEP, QUATERNION, SEP, VECTOR3,
    ]
    .join("\n")
}

fn odometry_schema() -> String {
    [
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n\
         geometry_msgs/TwistWithCovariance twist",
        SEP,
        HEADER,
        SEP,
        TIME,
        SEP,
        "MSG: geometry_msgs/PoseWithCovariance\nPose pose\nfloat64[36] covariance",
        SEP,
        "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation",
        SEP,
        "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z",
        SEP,
        QUATERNION,
        SEP,
        "MSG: geometry_msgs/TwistWithCovariance\nTwist twist\nfloat64[36] covariance",
        SEP,
        "MSG: geometry_msgs/Twist\nVector3 linear\nVector3 angular",
        SEP,
        VECTOR3,
    ]
    .join("\n")
}

fn pedal_schema() -> String {
    [
        "std_msgs/Header header\nfloat32 pedal_input # [%]\nfloat32 pedal_output # [%]\nbool enabled\n\
         bool driver_override\nuint8 rolling_counter\nuint8 FAULT_NONE=0",
        SEP, HEADER,
    ]
    .join("\n")
}

fn brake_schema() -> String {
    [
        "std_msgs/Header header\nfloat32 pedal_input # [%]\nfloat32 pedal_output # [%]\nbool enabled\n\
         uint8 rolling_counter",
        SEP, HEADER,
    ]
    .join("\n")
}

fn wheels_schema() -> String {
    [
        "std_msgs/Header header\nfloat64[4] wheel_speeds # [km/h]: FL, FR, RL, RR\nuint8 rolling_counter",
        SEP, HEADER,
    ]
    .join("\n")
}

/// A little-endian CDR message under construction.
struct Cdr(Vec<u8>);

impl Cdr {
    fn new() -> Cdr {
        Cdr(vec![0x00, 0x01, 0x00, 0x00])
    }
    fn align(&mut self, n: usize) {
        while (self.0.len() - 4) % n != 0 {
            self.0.push(0);
        }
    }
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        self.0.extend(v.to_le_bytes());
    }
    fn i32(&mut self, v: i32) {
        self.align(4);
        self.0.extend(v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.align(4);
        self.0.extend(v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.align(8);
        self.0.extend(v.to_le_bytes());
    }
    fn f64s(&mut self, v: &[f64]) {
        for x in v {
            self.f64(*x);
        }
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.0.extend(s.as_bytes());
        self.0.push(0);
    }
    fn header(&mut self, t_ns: u64, frame: &str) {
        self.i32((t_ns / 1_000_000_000) as i32);
        self.u32((t_ns % 1_000_000_000) as u32);
        self.string(frame);
    }
}

/// Writes the session in the ROS 2 layout (chunked, zstd, with summary and indexes),
/// atomically. `t0_ns` is the log time of the first sample.
pub fn write_mcap(path: &Path, session: &Session, t0_ns: u64) -> Result<()> {
    super::write::write_layout(path, "ros2", t0_ns, |w| {
        let mut add = |name: &str, text: String, topic: &str| {
            w.channel(name, "ros2msg", text.as_bytes(), topic, "cdr")
        };
        let imu = add("sensor_msgs/msg/Imu", imu_schema(), "/imu/data")?;
        let odom = add("nav_msgs/msg/Odometry", odometry_schema(), "/odom")?;
        let pedal = add(
            "raptor_dbw_msgs/msg/AcceleratorPedalReport",
            pedal_schema(),
            "/raptor_dbw_interface/accelerator_pedal_report",
        )?;
        let brake = add(
            "raptor_dbw_msgs/msg/BrakeReport",
            brake_schema(),
            "/raptor_dbw_interface/brake_report",
        )?;
        let wheels = add(
            "raptor_dbw_msgs/msg/WheelSpeedReport",
            wheels_schema(),
            "/raptor_dbw_interface/wheel_speed_report",
        )?;
        let (acc, gyro, pos) = (0.15 * 0.15, 0.003 * 0.003, 0.05 * 0.05);
        let mut cov_orient = [0.0; 9];
        cov_orient[0] = -1.0; // orientation not estimated
        let cov_acc = [acc, 0.0, 0.0, 0.0, acc, 0.0, 0.0, 0.0, acc];
        let cov_gyro = [gyro, 0.0, 0.0, 0.0, gyro, 0.0, 0.0, 0.0, gyro];
        let mut cov_pose = [0.0; 36];
        for k in [0, 7, 14] {
            cov_pose[k] = pos;
        }
        for k in [21, 28, 35] {
            cov_pose[k] = 1e-4;
        }
        let mut cov_twist = [0.0; 36];
        cov_twist[0] = 0.05 * 0.05;
        for (i, raw) in session.samples.iter().enumerate() {
            let s = as_logged(raw);
            let t = t0_ns + (s.t_s * 1e9).round() as u64;
            let mut put = |ch: u16, m: Cdr| w.put(ch, s.t_s, &m.0);
            let mut m = Cdr::new();
            m.header(t, "imu_link");
            m.f64s(&[0.0, 0.0, 0.0, 1.0]);
            m.f64s(&cov_orient);
            m.f64s(&[0.0, 0.0, s.yaw_rate_radps]);
            m.f64s(&cov_gyro);
            m.f64s(&[s.accel_long_mps2, s.accel_lat_mps2, 9.80665]);
            m.f64s(&cov_acc);
            put(imu, m)?;
            if i % 2 == 1 {
                continue;
            }
            let mut m = Cdr::new();
            m.header(t, "map");
            m.string("base_link");
            m.f64s(&[s.x_m, s.y_m, 0.0, 0.0, 0.0, 0.0, 1.0]);
            m.f64s(&cov_pose);
            m.f64s(&[s.speed_mps, 0.0, 0.0, 0.0, 0.0, 0.0]);
            m.f64s(&cov_twist);
            put(odom, m)?;
            let counter = ((i / 2) % 256) as u8;
            let mut m = Cdr::new();
            m.header(t, "base_link");
            m.f32((s.throttle * 100.0) as f32);
            m.f32((s.throttle * 100.0) as f32);
            m.u8(1);
            m.u8(0);
            m.u8(counter);
            put(pedal, m)?;
            let mut m = Cdr::new();
            m.header(t, "base_link");
            m.f32((s.brake * 100.0) as f32);
            m.f32((s.brake * 100.0) as f32);
            m.u8(1);
            m.u8(counter);
            put(brake, m)?;
            let kph = s.speed_mps * 3.6;
            let mut m = Cdr::new();
            m.header(t, "base_link");
            m.f64s(&[kph, kph, kph, kph]);
            m.u8(counter);
            put(wheels, m)?;
        }
        Ok(())
    })
}
