#!/usr/bin/env python3
"""Checks a <stem>.lapmcap.mcap with the official Python MCAP reader, independently of
lapmcap: every input message is in the output unchanged (channel topic, data, log and
publish time, sequence), attachment and metadata records are equal, and every /lapmcap
message decodes (protobuf through mcap-protobuf-support, or JSON validated with
jsonschema against the schema record and against schemas/). Prints a JSON report and
exits 1 on the first mismatch.

usage: check_mcap_output.py INPUT.mcap OUTPUT.mcap SCHEMAS_DIR
"""
import json
import pathlib
import sys

import jsonschema
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def fail(msg):
    print(json.dumps({"ok": False, "error": msg}))
    sys.exit(1)


def records(path):
    with open(path, "rb") as f:
        r = make_reader(f)
        msgs = [
            (ch.topic, m.log_time, m.publish_time, m.sequence, bytes(m.data))
            for _, ch, m in r.iter_messages(log_time_order=False)
        ]
        atts = [(a.name, a.media_type, a.log_time, a.create_time, bytes(a.data)) for a in r.iter_attachments()]
        meta = [(m.name, dict(m.metadata)) for m in r.iter_metadata()]
    return msgs, atts, meta


def main():
    inp, out, schemas = sys.argv[1], sys.argv[2], pathlib.Path(sys.argv[3])
    in_msgs, in_atts, in_meta = records(inp)
    out_msgs, out_atts, out_meta = records(out)
    copied = [m for m in out_msgs if not m[0].startswith("/lapmcap/")]
    if sorted(copied) != sorted(in_msgs):
        fail(f"input messages changed: {len(in_msgs)} in, {len(copied)} copied")
    if in_atts != out_atts:
        fail("attachments differ")
    if sorted(in_meta, key=repr) != sorted(out_meta, key=repr):
        fail("metadata differ")
    decoded = {}
    encodings = set()
    with open(out, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for ch in summary.channels.values():
            if not ch.topic.startswith("/lapmcap/"):
                continue
            encodings.add(ch.message_encoding)
        own = sorted(ch.topic for ch in summary.channels.values() if ch.topic.startswith("/lapmcap/"))
        if encodings == {"protobuf"}:
            for schema, ch, m, msg in reader.iter_decoded_messages(topics=own):
                if schema.name != type(msg).DESCRIPTOR.full_name:
                    fail(f"{ch.topic}: decoded {type(msg).DESCRIPTOR.full_name}, schema {schema.name}")
                decoded.setdefault(ch.topic, []).append(msg)
        elif encodings == {"json"}:
            validators = {}
            for schema, ch, m in reader.iter_messages():
                if not ch.topic.startswith("/lapmcap/"):
                    continue
                if schema.name not in validators:
                    embedded = json.loads(schema.data)
                    on_disk = json.loads((schemas / f"{schema.name}.json").read_text())
                    if embedded != on_disk:
                        fail(f"{schema.name}: schema record differs from schemas/")
                    validators[schema.name] = jsonschema.Draft202012Validator(embedded)
                doc = json.loads(m.data)
                errors = list(validators[schema.name].iter_errors(doc))
                if errors:
                    fail(f"{ch.topic} seq {m.sequence}: {errors[0].message}")
                decoded.setdefault(ch.topic, []).append(doc)
        else:
            fail(f"unexpected /lapmcap encodings {sorted(encodings)}")

    def field(msg, name):
        return msg[name] if isinstance(msg, dict) else getattr(msg, name)

    summ = decoded["/lapmcap/summary"][0]
    p1 = decoded.get("/lapmcap/p1", [])
    report = {
        "ok": True,
        "encoding": sorted(encodings)[0],
        "input_messages": len(in_msgs),
        "copied_messages": len(copied),
        "attachments": len(out_atts),
        "metadata": len(out_meta),
        "lapmcap_counts": {k: len(v) for k, v in sorted(decoded.items())},
        "summary": {
            "measured_lap_time_s": field(summ, "measured_lap_time_s"),
            "p1_lap_time_s": field(summ, "p1_lap_time_s"),
            "p3_lap_time_s": field(summ, "p3_lap_time_s"),
        },
        # An independent Euler sum of the decoded P1 speeds.
        "p1_euler_time_s": sum(field(summ, "ds_m") / field(m, "v_mps") for m in p1),
        "p1_v_mps": [field(m, "v_mps") for m in p1[:5]],
    }
    print(json.dumps(report))


if __name__ == "__main__":
    main()
