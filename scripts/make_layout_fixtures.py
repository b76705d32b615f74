#!/usr/bin/env python3
"""Writes lapmcap's ROS 2 (CDR) and protobuf layout fixtures with the official Python MCAP
writers (mcap-ros2-support, mcap-protobuf-support), so that lapmcap's decoders are checked
against an independent encoder. Deterministic: every time comes from the input's log
times, nothing from the wall clock, and the pinned writers produce the same bytes.

usage: make_layout_fixtures.py CANONICAL.mcap [--ros2 OUT.mcap] [--protobuf OUT.mcap]

CANONICAL.mcap is a session written by `lapmcap simulate` in the canonical layout
(topic /vehicle/telemetry, one JSON message per sample at 100 Hz). The outputs carry the
same samples:

--ros2      a ROS 2 racing stack's bag without a lap counter:
            /imu/data                                   sensor_msgs/msg/Imu, every sample
            /odom                                       nav_msgs/msg/Odometry, every 2nd
            /raptor_dbw_interface/accelerator_pedal_report  pedal in percent (float32), every 2nd
            /raptor_dbw_interface/brake_report          brake pedal in percent, every 2nd
            /raptor_dbw_interface/wheel_speed_report    four wheel speeds in km/h, every 2nd
            Header stamps equal the log times.
--protobuf  a Foxglove-style protobuf recording (FileDescriptorSet in each schema record):
            /imu            racecar.Imu, every sample
            /pose           foxglove.PoseInFrame, every 2nd
            /vehicle/state  racecar.VehicleState (speed, pedals in percent, lap, wheel
                            speeds in km/h), every 2nd
"""
import argparse
import json

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory, timestamp_pb2
import mcap
import mcap.writer
import mcap_protobuf
import mcap_ros2
import zstandard
from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType
from mcap.writer import Writer as McapWriter
from mcap_protobuf.schema import build_file_descriptor_set
from mcap_ros2._dynamic import serialize_dynamic

SEP = "=" * 80

TIME = """MSG: builtin_interfaces/Time
# Time indicates a specific point in time, relative to a clock's 0 point.
int32 sec
uint32 nanosec"""

HEADER = """MSG: std_msgs/Header
# Standard metadata for higher-level stamped data types.
builtin_interfaces/Time stamp
string frame_id"""

QUATERNION = """MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1"""

VECTOR3 = """MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z"""

# The definitions as rosbag2 records them: the main type, then each dependency after a
# separator line. The raptor messages leave builtin_interfaces/Time out, as some
# recorders do; readers know it.
IMU = "\n".join([
    "# Measurement from an IMU (sensor_msgs/msg/Imu)",
    "std_msgs/Header header",
    "geometry_msgs/Quaternion orientation",
    "float64[9] orientation_covariance # Row major about x, y, z axes",
    "geometry_msgs/Vector3 angular_velocity",
    "float64[9] angular_velocity_covariance",
    "geometry_msgs/Vector3 linear_acceleration",
    "float64[9] linear_acceleration_covariance",
    SEP, HEADER, SEP, TIME, SEP, QUATERNION, SEP, VECTOR3,
])

ODOMETRY = "\n".join([
    "# An estimate of a position and velocity in free space (nav_msgs/msg/Odometry)",
    "std_msgs/Header header",
    "string child_frame_id",
    "geometry_msgs/PoseWithCovariance pose",
    "geometry_msgs/TwistWithCovariance twist",
    SEP, HEADER, SEP, TIME, SEP,
    "MSG: geometry_msgs/PoseWithCovariance\nPose pose\nfloat64[36] covariance",
    SEP,
    "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation",
    SEP,
    "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z",
    SEP, QUATERNION, SEP,
    "MSG: geometry_msgs/TwistWithCovariance\nTwist twist\nfloat64[36] covariance",
    SEP,
    "MSG: geometry_msgs/Twist\nVector3  linear\nVector3  angular",
    SEP, VECTOR3,
])

PEDAL = "\n".join([
    "# Accelerator pedal report (modelled on raptor_dbw_msgs)",
    "std_msgs/Header header",
    "float32 pedal_input   # driver's pedal position [%]",
    "float32 pedal_output  # pedal position sent to the engine [%]",
    "bool enabled",
    "bool driver_override",
    "uint8 rolling_counter",
    "uint8 FAULT_NONE=0",
    SEP, HEADER,
])

BRAKE = "\n".join([
    "# Brake report (modelled on raptor_dbw_msgs)",
    "std_msgs/Header header",
    "float32 pedal_input   # driver's brake pedal position [%]",
    "float32 pedal_output  # [%]",
    "bool enabled",
    "uint8 rolling_counter",
    SEP, HEADER,
])

WHEELS = "\n".join([
    "# Wheel speeds (modelled on raptor_dbw_msgs/WheelSpeedReport)",
    "std_msgs/Header header",
    "float64[4] wheel_speeds  # [km/h]: front left, front right, rear left, rear right",
    "uint8 rolling_counter",
    SEP, HEADER,
])


class _Level19:
    """Stands in for the zstandard module inside mcap.writer, whose chunk compression
    is a plain zstandard.compress call (level 3): the same call at level 19, as
    lapmcap's own fixtures use, so the fixtures stay small."""

    @staticmethod
    def compress(data):
        return zstandard.ZstdCompressor(level=19).compress(data)


mcap.writer.zstandard = _Level19

LIBRARY = (f"make_layout_fixtures.py (mcap {mcap.__version__}, mcap-ros2-support "
           f"{mcap_ros2.__version__}, mcap-protobuf-support {mcap_protobuf.__version__})")


class Sink:
    """The official mcap writer with the fixtures' settings: one zstd chunk per 8 MiB, a
    summary with chunk indexes but no message indexes (16 bytes per message that would
    double the files; readers then read linearly), sequence 0 (no sequence numbers).
    Payloads come from the official encoders: mcap-ros2-support's CDR encoder for the
    ros2msg schema text, protobuf's SerializeToString with the FileDescriptorSet that
    mcap-protobuf-support builds."""

    def __init__(self, f, profile):
        self.w = McapWriter(f, chunk_size=8 << 20, compression=CompressionType.ZSTD,
                            index_types=IndexType.CHUNK | IndexType.ATTACHMENT | IndexType.METADATA)
        self.w.start(profile=profile, library=LIBRARY)
        self.channels = {}

    def ros2(self, topic, name, text):
        sid = self.w.register_schema(name, "ros2msg", text.encode())
        encode = serialize_dynamic(name, text)[name]
        self.channels[topic] = (self.w.register_channel(topic, "cdr", sid), encode)

    def protobuf(self, topic, cls):
        sid = self.w.register_schema(cls.DESCRIPTOR.full_name, "protobuf",
                                     build_file_descriptor_set(cls).SerializeToString())
        self.channels[topic] = (self.w.register_channel(topic, "protobuf", sid),
                                lambda m: m.SerializeToString())

    def json(self, topic):
        sid = self.w.register_schema("lapmcap_test.Expect", "jsonschema", b'{"type":"object"}')
        self.channels[topic] = (self.w.register_channel(topic, "json", sid),
                                lambda v: json.dumps(v, sort_keys=True).encode())

    def put(self, topic, msg, t, sequence=0, raw=False):
        cid, encode = self.channels[topic]
        self.w.add_message(cid, log_time=t, publish_time=t, sequence=sequence,
                           data=msg if raw else encode(msg))

    def finish(self):
        self.w.finish()


def read_canonical(path):
    """[(log_time ns, sample dict)] of the canonical session, in log-time order."""
    out = []
    with open(path, "rb") as f:
        for _, ch, m in make_reader(f).iter_messages(topics=["/vehicle/telemetry"], log_time_order=True):
            out.append((m.log_time, json.loads(m.data)))
    if not out:
        raise SystemExit(f"{path}: no /vehicle/telemetry messages")
    return out


def stamp(t_ns):
    return {"sec": t_ns // 1_000_000_000, "nanosec": t_ns % 1_000_000_000}


def write_ros2(samples, path):
    with open(path, "wb") as f:
        w = Sink(f, "ros2")
        w.ros2("/imu/data", "sensor_msgs/msg/Imu", IMU)
        w.ros2("/odom", "nav_msgs/msg/Odometry", ODOMETRY)
        w.ros2("/raptor_dbw_interface/accelerator_pedal_report",
               "raptor_dbw_msgs/msg/AcceleratorPedalReport", PEDAL)
        w.ros2("/raptor_dbw_interface/brake_report", "raptor_dbw_msgs/msg/BrakeReport", BRAKE)
        w.ros2("/raptor_dbw_interface/wheel_speed_report",
               "raptor_dbw_msgs/msg/WheelSpeedReport", WHEELS)
        acc_var, gyro_var, pos_var = 0.15 ** 2, 0.003 ** 2, 0.05 ** 2
        cov_acc = [acc_var, 0, 0, 0, acc_var, 0, 0, 0, acc_var]
        cov_gyro = [gyro_var, 0, 0, 0, gyro_var, 0, 0, 0, gyro_var]
        cov_pose = [0.0] * 36
        for k in (0, 7, 14):
            cov_pose[k] = pos_var
        for k in (21, 28, 35):
            cov_pose[k] = 1e-4
        cov_twist = [0.0] * 36
        cov_twist[0] = 0.05 ** 2
        put = w.put
        for i, (t, s) in enumerate(samples):
            put("/imu/data", {
                "header": {"stamp": stamp(t), "frame_id": "imu_link"},
                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                "orientation_covariance": [-1.0] + [0.0] * 8,  # orientation not estimated
                "angular_velocity": {"x": 0.0, "y": 0.0, "z": s["yaw_rate_radps"]},
                "angular_velocity_covariance": cov_gyro,
                "linear_acceleration": {"x": s["accel_long_mps2"], "y": s["accel_lat_mps2"], "z": 9.80665},
                "linear_acceleration_covariance": cov_acc,
            }, t)
            if i % 2:
                continue
            head = {"stamp": stamp(t), "frame_id": "base_link"}
            put("/odom", {
                "header": {"stamp": stamp(t), "frame_id": "map"},
                "child_frame_id": "base_link",
                "pose": {"pose": {"position": {"x": s["x_m"], "y": s["y_m"], "z": 0.0},
                                  "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                         "covariance": cov_pose},
                "twist": {"twist": {"linear": {"x": s["speed_mps"], "y": 0.0, "z": 0.0},
                                    "angular": {"x": 0.0, "y": 0.0, "z": 0.0}},
                          "covariance": cov_twist},
            }, t)
            counter = (i // 2) % 256
            put("/raptor_dbw_interface/accelerator_pedal_report", {
                "header": head,
                "pedal_input": s["throttle"] * 100.0,
                "pedal_output": s["throttle"] * 100.0,
                "enabled": True,
                "driver_override": False,
                "rolling_counter": counter,
            }, t)
            put("/raptor_dbw_interface/brake_report", {
                "header": head,
                "pedal_input": s["brake"] * 100.0,
                "pedal_output": s["brake"] * 100.0,
                "enabled": True,
                "rolling_counter": counter,
            }, t)
            kph = s["speed_mps"] * 3.6
            put("/raptor_dbw_interface/wheel_speed_report", {
                "header": head,
                "wheel_speeds": [kph, kph, kph, kph],
                "rolling_counter": counter,
            }, t)
        w.finish()


# --- protobuf: message classes built from descriptors at run time (no protoc) ---

F = descriptor_pb2.FieldDescriptorProto
OPT, REP = F.LABEL_OPTIONAL, F.LABEL_REPEATED


class Protos:
    """A private descriptor pool with google/protobuf/timestamp.proto in it."""

    def __init__(self):
        self.pool = descriptor_pool.DescriptorPool()
        ts = descriptor_pb2.FileDescriptorProto()
        timestamp_pb2.DESCRIPTOR.CopyToProto(ts)
        self.pool.Add(ts)

    def file(self, name, package, messages, deps=(), syntax="proto3", enums=()):
        """messages: [(Name, [(field, number, type, label, type_name, default, oneof)])]"""
        fd = descriptor_pb2.FileDescriptorProto(name=name, package=package, syntax=syntax)
        fd.dependency.extend(deps)
        for ename, values in enums:
            e = fd.enum_type.add(name=ename)
            for vname, num in values:
                e.value.add(name=vname, number=num)
        for mname, fields in messages:
            m = fd.message_type.add(name=mname)
            oneofs = []
            for spec in fields:
                fname, num, ftype, label = spec[:4]
                type_name = spec[4] if len(spec) > 4 else None
                default = spec[5] if len(spec) > 5 else None
                oneof = spec[6] if len(spec) > 6 else None
                f = m.field.add(name=fname, number=num, type=ftype, label=label)
                if type_name:
                    f.type_name = type_name
                if default is not None:
                    f.default_value = default
                if oneof is not None:
                    if oneof not in oneofs:
                        oneofs.append(oneof)
                        m.oneof_decl.add(name=oneof)
                    f.oneof_index = oneofs.index(oneof)
        self.pool.Add(fd)

    def cls(self, full_name):
        return message_factory.GetMessageClass(self.pool.FindMessageTypeByName(full_name))


def racing_protos():
    p = Protos()
    p.file("foxglove/Vector3.proto", "foxglove", [("Vector3", [
        ("x", 1, F.TYPE_DOUBLE, OPT), ("y", 2, F.TYPE_DOUBLE, OPT), ("z", 3, F.TYPE_DOUBLE, OPT)])])
    p.file("foxglove/Quaternion.proto", "foxglove", [("Quaternion", [
        ("x", 1, F.TYPE_DOUBLE, OPT), ("y", 2, F.TYPE_DOUBLE, OPT),
        ("z", 3, F.TYPE_DOUBLE, OPT), ("w", 4, F.TYPE_DOUBLE, OPT)])])
    p.file("foxglove/Pose.proto", "foxglove", [("Pose", [
        ("position", 1, F.TYPE_MESSAGE, OPT, ".foxglove.Vector3"),
        ("orientation", 2, F.TYPE_MESSAGE, OPT, ".foxglove.Quaternion")])],
        deps=["foxglove/Vector3.proto", "foxglove/Quaternion.proto"])
    p.file("foxglove/PoseInFrame.proto", "foxglove", [("PoseInFrame", [
        ("timestamp", 1, F.TYPE_MESSAGE, OPT, ".google.protobuf.Timestamp"),
        ("frame_id", 2, F.TYPE_STRING, OPT),
        ("pose", 3, F.TYPE_MESSAGE, OPT, ".foxglove.Pose")])],
        deps=["google/protobuf/timestamp.proto", "foxglove/Pose.proto"])
    p.file("racecar/Imu.proto", "racecar", [("Imu", [
        ("timestamp", 1, F.TYPE_MESSAGE, OPT, ".google.protobuf.Timestamp"),
        ("frame_id", 2, F.TYPE_STRING, OPT),
        ("angular_velocity", 3, F.TYPE_MESSAGE, OPT, ".foxglove.Vector3"),
        ("linear_acceleration", 4, F.TYPE_MESSAGE, OPT, ".foxglove.Vector3")])],
        deps=["google/protobuf/timestamp.proto", "foxglove/Vector3.proto"])
    p.file("racecar/VehicleState.proto", "racecar", [("VehicleState", [
        ("timestamp", 1, F.TYPE_MESSAGE, OPT, ".google.protobuf.Timestamp"),
        ("speed_mps", 2, F.TYPE_DOUBLE, OPT),
        ("throttle_pct", 3, F.TYPE_FLOAT, OPT),
        ("brake_pct", 4, F.TYPE_FLOAT, OPT),
        ("lap", 5, F.TYPE_UINT32, OPT),
        ("wheel_speed_kph", 6, F.TYPE_DOUBLE, REP),
        ("gear", 7, F.TYPE_SINT32, OPT),
        ("mode", 8, F.TYPE_ENUM, OPT, ".racecar.DriveMode"),
        ("pit_limiter", 9, F.TYPE_BOOL, OPT)])],
        deps=["google/protobuf/timestamp.proto"],
        enums=[("DriveMode", [("DRIVE_MODE_UNKNOWN", 0), ("DRIVE_MODE_RACE", 1), ("DRIVE_MODE_PIT", 2)])])
    return p


def write_protobuf(samples, path):
    p = racing_protos()
    Imu, Pose, State = p.cls("racecar.Imu"), p.cls("foxglove.PoseInFrame"), p.cls("racecar.VehicleState")
    with open(path, "wb") as f:
        w = Sink(f, "")
        w.protobuf("/imu", Imu)
        w.protobuf("/pose", Pose)
        w.protobuf("/vehicle/state", State)
        put = w.put

        for i, (t, s) in enumerate(samples):
            ts = {"seconds": t // 1_000_000_000, "nanos": t % 1_000_000_000}
            m = Imu(frame_id="imu_link")
            m.timestamp.seconds, m.timestamp.nanos = ts["seconds"], ts["nanos"]
            m.angular_velocity.z = s["yaw_rate_radps"]
            m.linear_acceleration.x = s["accel_long_mps2"]
            m.linear_acceleration.y = s["accel_lat_mps2"]
            m.linear_acceleration.z = 9.80665
            put("/imu", m, t)
            if i % 2:
                continue
            m = Pose(frame_id="map")
            m.timestamp.seconds, m.timestamp.nanos = ts["seconds"], ts["nanos"]
            m.pose.position.x = s["x_m"]
            m.pose.position.y = s["y_m"]
            m.pose.orientation.w = 1.0
            put("/pose", m, t)
            m = State(speed_mps=s["speed_mps"], throttle_pct=s["throttle"] * 100.0,
                      brake_pct=s["brake"] * 100.0, lap=s["lap"], gear=7, mode=1)
            m.timestamp.seconds, m.timestamp.nanos = ts["seconds"], ts["nanos"]
            kph = s["speed_mps"] * 3.6
            m.wheel_speed_kph.extend([kph, kph, kph, kph])
            put("/vehicle/state", m, t)
        w.finish()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("canonical")
    ap.add_argument("--ros2")
    ap.add_argument("--protobuf")
    a = ap.parse_args()
    samples = read_canonical(a.canonical)
    if a.ros2:
        write_ros2(samples, a.ros2)
    if a.protobuf:
        write_protobuf(samples, a.protobuf)


if __name__ == "__main__":
    main()
