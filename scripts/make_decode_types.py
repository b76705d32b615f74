#!/usr/bin/env python3
"""Writes fixtures/decode-types.mcap, a small file for lapmcap's decoder tests, with the
official Python encoders (see make_layout_fixtures.py for the writer settings): ROS 2
messages that use every builtin type, fixed, bounded and unbounded arrays, strings and
nested arrays of messages, in both byte orders (mcap-ros2-support's encoder writes
little endian; its CdrWriter is given the big-endian kind for the second channel), and
proto3/proto2 messages with every scalar type, packed and unpacked repeated fields,
enums, oneofs and proto2 defaults. Each message is followed on /expect/<topic> by a JSON
message with its numeric leaves ({"dotted.path": value}, array elements by index) as
the writer saw them: a protobuf field absent on the wire at its default, as a reader
sees it. Deterministic (seeded generator, fixed times).

usage: make_decode_types.py OUT.mcap
"""
import io
import math
import random
import sys

from mcap_ros2._cdr import CdrWriter, EncapsulationKind
from mcap_ros2._dynamic import TimeDefinition, _for_each_msgdef, _write_complex_type

from make_layout_fixtures import HEADER, OPT, REP, SEP, TIME, VECTOR3, F, Protos, Sink, stamp

POINT = "MSG: lapmcap_test_msgs/Point\nstring label\nfloat64 x\nuint8 tag\nfloat64 y"

ALL_TYPES = "\n".join([
    "# Every ROS 2 builtin type and array form (lapmcap decoder tests)",
    "uint8 MODE_A=1",
    "string GREETING=\"hello\"",
    "std_msgs/Header header",
    "bool flag",
    "byte b",
    "char c",
    "int8 i8",
    "uint8 u8",
    "int16 i16",
    "uint16 u16",
    "int32 i32",
    "uint32 u32",
    "int64 i64",
    "uint64 u64",
    "float32 f32",
    "float64 f64",
    "string s",
    "string<=8 bounded_s",
    "float64[3] fixed_f64",
    "int16[<=4] bounded_i16",
    "uint8[] bytes",
    "float64[] seq_f64",
    "string[] names",
    "Point[2] points",
    "Point[] point_seq",
    "geometry_msgs/Vector3 v",
    "builtin_interfaces/Duration d",
    "int32 with_default 42",
    "float64 after",
    SEP, HEADER, SEP, TIME, SEP, POINT, SEP, VECTOR3, SEP,
    "MSG: builtin_interfaces/Duration\nint32 sec\nuint32 nanosec",
])


def flatten(prefix, v, out):
    """Numeric leaves of a message dict as {dotted.path: number} (strings skipped)."""
    if isinstance(v, dict):
        for k, x in v.items():
            flatten(f"{prefix}.{k}" if prefix else k, x, out)
    elif isinstance(v, (list, tuple, bytes)):
        for i, x in enumerate(v):
            flatten(f"{prefix}.{i}", x, out)
    elif isinstance(v, bool):
        out[prefix] = 1 if v else 0
    elif isinstance(v, (int, float)):
        out[prefix] = v


def all_types_message(rng, t):
    def point(k):
        return {"label": "p" * rng.randint(0, 5), "x": rng.uniform(-1e3, 1e3),
                "tag": rng.randint(0, 255), "y": rng.uniform(-1e3, 1e3)}
    return {
        "header": {"stamp": stamp(t), "frame_id": "f" * rng.randint(0, 9)},
        "flag": rng.random() < 0.5,
        "b": rng.randint(0, 255),
        "c": rng.randint(0, 127),
        "i8": rng.randint(-128, 127),
        "u8": rng.randint(0, 255),
        "i16": rng.randint(-32768, 32767),
        "u16": rng.randint(0, 65535),
        "i32": rng.randint(-2**31, 2**31 - 1),
        "u32": rng.randint(0, 2**32 - 1),
        "i64": rng.randint(-2**63, 2**63 - 1),
        "u64": rng.randint(0, 2**64 - 1),
        "f32": float(rng.randint(-2**20, 2**20)) / 64.0,  # exact in float32
        "f64": rng.uniform(-1e6, 1e6),
        "s": "x" * rng.randint(0, 13),
        "bounded_s": "y" * rng.randint(0, 8),
        "fixed_f64": [rng.uniform(-1, 1) for _ in range(3)],
        "bounded_i16": [rng.randint(-32768, 32767) for _ in range(rng.randint(0, 4))],
        "bytes": bytes(rng.randint(0, 255) for _ in range(rng.randint(0, 7))),
        "seq_f64": [rng.uniform(-1, 1) for _ in range(rng.randint(0, 5))],
        "names": ["n" * rng.randint(0, 6) for _ in range(rng.randint(0, 3))],
        "points": [point(0), point(1)],
        "point_seq": [point(k) for k in range(rng.randint(0, 3))],
        "v": {"x": rng.uniform(-10, 10), "y": rng.uniform(-10, 10), "z": rng.uniform(-10, 10)},
        "d": {"sec": rng.randint(-100, 100), "nanosec": rng.randint(0, 999_999_999)},
        "with_default": rng.randint(-5, 5),
        "after": rng.uniform(-1, 1),
    }


def types_protos():
    p = Protos()
    p.file("lapmcap_test/scalars3.proto", "lapmcap_test", [
        ("Inner", [("a", 1, F.TYPE_DOUBLE, OPT), ("b", 2, F.TYPE_SINT64, OPT)]),
        ("Scalars3", [
            ("timestamp", 1, F.TYPE_MESSAGE, OPT, ".google.protobuf.Timestamp"),
            ("f64", 2, F.TYPE_DOUBLE, OPT), ("f32", 3, F.TYPE_FLOAT, OPT),
            ("i32", 4, F.TYPE_INT32, OPT), ("i64", 5, F.TYPE_INT64, OPT),
            ("u32", 6, F.TYPE_UINT32, OPT), ("u64", 7, F.TYPE_UINT64, OPT),
            ("s32", 8, F.TYPE_SINT32, OPT), ("s64", 9, F.TYPE_SINT64, OPT),
            ("fx32", 10, F.TYPE_FIXED32, OPT), ("fx64", 11, F.TYPE_FIXED64, OPT),
            ("sfx32", 12, F.TYPE_SFIXED32, OPT), ("sfx64", 13, F.TYPE_SFIXED64, OPT),
            ("flag", 14, F.TYPE_BOOL, OPT), ("name", 15, F.TYPE_STRING, OPT),
            ("blob", 16, F.TYPE_BYTES, OPT), ("color", 17, F.TYPE_ENUM, OPT, ".lapmcap_test.Color"),
            ("inner", 18, F.TYPE_MESSAGE, OPT, ".lapmcap_test.Inner"),
            ("packed_f64", 19, F.TYPE_DOUBLE, REP), ("packed_i32", 20, F.TYPE_INT32, REP),
            ("inners", 21, F.TYPE_MESSAGE, REP, ".lapmcap_test.Inner"),
            ("choice_f", 22, F.TYPE_DOUBLE, OPT, None, None, "choice"),
            ("choice_i", 23, F.TYPE_INT32, OPT, None, None, "choice"),
            ("big_field", 536870911, F.TYPE_UINT32, OPT),
        ])],
        deps=["google/protobuf/timestamp.proto"],
        enums=[("Color", [("COLOR_NONE", 0), ("COLOR_RED", 1), ("COLOR_BLUE", 7)])])
    p.file("lapmcap_test/scalars2.proto", "lapmcap_test2", [
        ("Scalars2", [
            ("with_default", 1, F.TYPE_DOUBLE, OPT, None, "2.5"),
            ("int_default", 2, F.TYPE_INT32, OPT, None, "-7"),
            ("flag_default", 3, F.TYPE_BOOL, OPT, None, "true"),
            ("unpacked_u32", 4, F.TYPE_UINT32, REP),
            ("no_default", 5, F.TYPE_FLOAT, OPT),
            ("present", 6, F.TYPE_SINT32, OPT),
        ])], syntax="proto2")
    return p


def write_types(path):
    rng = random.Random(20240610)
    t0 = 1_700_000_000_000_000_000
    protos = types_protos()
    S3, S2, Inner = protos.cls("lapmcap_test.Scalars3"), protos.cls("lapmcap_test2.Scalars2"), protos.cls("lapmcap_test.Inner")
    with open(path, "wb") as f:
        w = Sink(f, "")
        for topic in ("/cdr/le", "/cdr/be"):
            w.ros2(topic, "lapmcap_test_msgs/msg/AllTypes", ALL_TYPES)
        w.protobuf("/proto/scalars3", S3)
        w.protobuf("/proto/scalars2", S2)
        for topic in list(w.channels):
            w.json("/expect" + topic)
        defs = all_types_defs()
        seq = 0

        def put(topic, msg, t, leaves, raw=False):
            nonlocal seq
            seq += 1
            w.put(topic, msg, t, sequence=seq, raw=raw)
            w.put("/expect" + topic, leaves, t, sequence=seq)

        for k in range(12):
            t = t0 + k * 10_000_000
            msg = all_types_message(rng, t)
            leaves = {}
            flatten("", msg, leaves)
            # mcap-ros2-support's encoder, little endian (its default) and big endian.
            put("/cdr/le", msg, t, leaves)
            out = io.BytesIO()
            _write_complex_type("AllTypes", defs["lapmcap_test_msgs/msg/AllTypes"].fields, defs,
                                msg, CdrWriter(out, kind=EncapsulationKind.CDR_BE))
            put("/cdr/be", out.getvalue(), t, leaves, raw=True)

            m = S3(f64=rng.uniform(-1e9, 1e9), f32=float(rng.randint(-2**20, 2**20)) / 8.0,
                   i32=rng.randint(-2**31, 2**31 - 1), i64=rng.randint(-2**63, 2**63 - 1),
                   u32=rng.randint(0, 2**32 - 1), u64=rng.randint(0, 2**64 - 1),
                   s32=rng.randint(-2**31, 2**31 - 1), s64=rng.randint(-2**63, 2**63 - 1),
                   fx32=rng.randint(0, 2**32 - 1), fx64=rng.randint(0, 2**64 - 1),
                   sfx32=rng.randint(-2**31, 2**31 - 1), sfx64=rng.randint(-2**63, 2**63 - 1),
                   flag=rng.random() < 0.5, name="n" * rng.randint(0, 40),
                   blob=bytes(rng.randint(0, 255) for _ in range(rng.randint(0, 24))),
                   color=rng.choice([0, 1, 7]), big_field=rng.randint(0, 2**32 - 1))
            m.timestamp.seconds, m.timestamp.nanos = t // 1_000_000_000, t % 1_000_000_000
            if k % 3:
                m.inner.a, m.inner.b = rng.uniform(-1, 1), rng.randint(-2**40, 2**40)
            m.packed_f64.extend(rng.uniform(-1, 1) for _ in range(rng.randint(0, 5)))
            m.packed_i32.extend(rng.randint(-2**31, 2**31 - 1) for _ in range(rng.randint(0, 5)))
            for _ in range(rng.randint(0, 3)):
                m.inners.append(Inner(a=rng.uniform(-1, 1), b=rng.randint(-2**40, 2**40)))
            if k % 2:
                m.choice_f = rng.uniform(-1, 1)
            else:
                m.choice_i = rng.randint(-1000, 1000)
            put("/proto/scalars3", m, t, proto_leaves(m))

            m = S2(unpacked_u32=[rng.randint(0, 2**32 - 1) for _ in range(rng.randint(0, 4))])
            if k % 2:
                m.with_default = rng.uniform(-1, 1)
                m.int_default = rng.randint(-100, 100)
                m.flag_default = False
                m.present = rng.randint(-100, 100)
            put("/proto/scalars2", m, t, proto_leaves(m))
        w.finish()


def all_types_defs():
    """The message definitions of ALL_TYPES as mcap-ros2-support's encoder sees them."""
    defs = {"builtin_interfaces/Time": TimeDefinition, "builtin_interfaces/Duration": TimeDefinition}

    def add(name, short, msgdef):
        defs[name] = msgdef
        defs[short] = msgdef

    _for_each_msgdef("lapmcap_test_msgs/msg/AllTypes", ALL_TYPES, add)
    return defs


def proto_leaves(m):
    """Numeric leaves of a protobuf message as a reader sees them: every scalar field of
    the schema (absent ones at their default), repeated fields per element, nested
    messages recursively (absent ones at their fields' defaults)."""
    out = {}

    def walk(prefix, msg, desc):
        for fd in desc.fields:
            path = f"{prefix}.{fd.name}" if prefix else fd.name
            value = getattr(msg, fd.name)
            if fd.type in (F.TYPE_STRING, F.TYPE_BYTES):
                continue
            if fd.is_repeated:
                for i, x in enumerate(value):
                    if fd.type == F.TYPE_MESSAGE:
                        walk(f"{path}.{i}", x, fd.message_type)
                    else:
                        out[f"{path}.{i}"] = scalar(x)
            elif fd.type == F.TYPE_MESSAGE:
                walk(path, value, fd.message_type)
            else:
                out[path] = scalar(value)

    def scalar(x):
        if isinstance(x, bool):
            return 1 if x else 0
        if isinstance(x, float) and not math.isfinite(x):
            raise ValueError("non-finite value in a test message")
        return x

    walk("", m, m.DESCRIPTOR)
    return out


def main():
    if len(sys.argv) != 2:
        raise SystemExit(__doc__.strip().splitlines()[-1])
    write_types(sys.argv[1])


if __name__ == "__main__":
    main()
