"""Checks an MCAP written by `lapmcap convert` from a MoTeC .ld file against the .ld
itself, read by the independent scripts/ref_ld.py, using the official Python `mcap`
reader (pinned in scripts/requirements-outputs.txt). Used by tests/logger.rs.

For every channel of the .ld: the converted file must hold one field whose JSON Schema
`title` is the channel's name and `unit` its unit, on a topic of the channel's rate, with
exactly the .ld's samples (same f64 values, same count) at log times start + k/rate (to the 1 ns of the MCAP clock).
Protobuf-encoded conversions are decoded with mcap-protobuf-support (pinned beside it);
their channel names and units come from the fields' leading comments (`Name [unit]`).

Usage: check_logger_mcap.py FILE.ld FILE.mcap -> JSON summary on stdout; exit 1 on a
mismatch (the summary lists them).
"""

import json
import re
import sys

from google.protobuf import descriptor_pb2
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

sys.path.insert(0, __file__.rsplit("/", 1)[0])
import ref_ld  # noqa: E402


def main(ld_path, mcap_path):
    ld = ref_ld.read(ld_path)
    fields = {}  # channel id -> {field: (title, unit)}
    series = {}  # (topic, field) -> [(log_time, value)]
    topics = {}
    metadata = {}
    laps = []
    with open(mcap_path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        decoders = {}
        for ch in summary.channels.values():
            sc = summary.schemas[ch.schema_id]
            topics[ch.id] = ch.topic
            if sc.encoding == "protobuf":
                fd = descriptor_pb2.FileDescriptorSet.FromString(sc.data).file[0]
                notes = {tuple(loc.path): loc.leading_comments for loc in fd.source_code_info.location}
                fs = {}
                for i, fld in enumerate(fd.message_type[0].field):
                    first = notes.get((4, 0, 2, i), "").strip().split("\n")[0]
                    m = re.match(r"^(.*) \[(.*)\]$", first)
                    fs[fld.name] = (m.group(1), m.group(2)) if m else (first, None)
                fields[ch.id] = fs
                decoders[ch.id] = DecoderFactory().decoder_for("protobuf", sc)
                continue
            props = json.loads(sc.data)["properties"]
            fields[ch.id] = {k: (v.get("title"), v.get("unit")) for k, v in props.items()}
        for rec in reader.iter_metadata():
            metadata[rec.name] = dict(rec.metadata)
        for _schema, channel, message in reader.iter_messages(log_time_order=True):
            if channel.id in decoders:
                msg = decoders[channel.id](message.data)
                data = {f.name: v for f, v in msg.ListFields()}
            else:
                data = json.loads(message.data)
            if channel.topic == "/logger/laps":
                laps.append({"log_time": message.log_time, **data})
                continue
            for k, v in data.items():
                series.setdefault((channel.topic, k), []).append((message.log_time, v))
    by_title = {}
    for cid, fs in fields.items():
        for k, (title, unit) in fs.items():
            by_title.setdefault(title, []).append((topics[cid], k, unit))
    start = None
    mismatches = []
    samples = 0
    for c in ld["channels"]:
        hits = by_title.get(c["name"], [])
        if len(hits) != 1:
            mismatches.append(f"{c['name']}: {len(hits)} fields carry this title")
            continue
        topic, key, unit = hits[0]
        if unit != c["unit"]:
            mismatches.append(f"{c['name']}: unit {unit!r}, the .ld says {c['unit']!r}")
        if not topic.endswith(f"/{c['rate_hz']}hz"):
            mismatches.append(f"{c['name']}: on {topic}, logged at {c['rate_hz']} Hz")
        got = series.get((topic, key), [])
        if start is None and got:
            start = got[0][0]
        if len(got) != len(c["values"]):
            mismatches.append(f"{c['name']}: {len(got)} samples, the .ld has {len(c['values'])}")
            continue
        for k, ((t, v), want) in enumerate(zip(got, c["values"])):
            if v != want:
                mismatches.append(f"{c['name']}[{k}]: {v!r} != {want!r}")
                break
            if abs(t - start - k * 1e9 / c["rate_hz"]) > 1.0:
                mismatches.append(f"{c['name']}[{k}]: log time {t - start} ns after the start, expected k/rate")
                break
        samples += len(got)
    out = {
        "channels": len(ld["channels"]),
        "rates": sorted({c["rate_hz"] for c in ld["channels"]}),
        "topics": sorted(set(topics.values())),
        "samples_checked": samples,
        "mismatches": mismatches,
        "header": metadata.get("logger.header", {}),
        "ref_header": ld["header"],
        "laps": laps,
    }
    json.dump(out, sys.stdout)
    return 1 if mismatches else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
