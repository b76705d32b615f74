"""Reads a lapmcap .rrd back with the official Rerun Python SDK (rerun-sdk, the version of
the `rerun` crate; scripts/requirements-rrd.txt) and prints its content as JSON for
tests/outputs_rrd.rs: the stores, and per entity the `distance_m` and `lap_time` indexes
of its temporal rows (`fuel_kj` for a sweep's recording, `lap` for a plan's) with their scalars or states, the
sizes of its static 2-D data, its static text documents and series names.

Usage: rrd_dump.py REC.rrd
"""

from __future__ import annotations

import json
import sys

import pyarrow as pa
import rerun as rr
from rerun.experimental import RrdReader


def column(rb: pa.RecordBatch, name: str) -> pa.Array | None:
    i = rb.schema.get_field_index(name)
    return None if i < 0 else rb.column(i)


def main(path: str) -> None:
    reader = RrdReader(path)
    recordings = reader.recordings()
    entities: dict[str, dict] = {}
    for chunk in reader.stream():
        rb = chunk.to_record_batch()
        e = entities.setdefault(
            chunk.entity_path,
            {
                "distance_m": [],
                "lap_time_s": [],
                "scalars": [],
                "states": [],
                "static_points": 0,
                "static_strips": [],
                "fuel_kj": [],
                "lap": [],
                "texts": [],
                "names": [],
            },
        )
        if not chunk.is_static:
            dist = column(rb, "distance_m")
            time = column(rb, "lap_time")
            if dist is not None:
                e["distance_m"] += dist.to_pylist()
            fuel = column(rb, "fuel_kj")
            if fuel is not None:
                e["fuel_kj"] += fuel.to_pylist()
            lap = column(rb, "lap")
            if lap is not None:
                e["lap"] += lap.to_pylist()
            if time is not None:
                e["lap_time_s"] += [ns * 1e-9 for ns in time.cast(pa.int64()).to_pylist()]
            scalars = column(rb, "Scalars:scalars")
            if scalars is not None:
                e["scalars"] += [row[0] for row in scalars.to_pylist()]
            states = column(rb, "StateChange:state")
            if states is not None:
                e["states"] += [row[0] for row in states.to_pylist()]
        else:
            points = column(rb, "Points2D:positions")
            if points is not None:
                e["static_points"] += sum(len(row) for row in points.to_pylist())
            names = column(rb, "SeriesLines:names")
            if names is not None:
                e["names"] += [n for row in names.to_pylist() for n in row]
            text = column(rb, "TextDocument:text")
            if text is not None:
                e["texts"] += [row[0] for row in text.to_pylist()]
            strips = column(rb, "LineStrips2D:strips")
            if strips is not None:
                for row in strips.to_pylist():
                    e["static_strips"] += row
    out = {
        "rerun_sdk": rr.__version__,
        "recordings": len(recordings),
        "blueprints": len(reader.blueprints()),
        "application_ids": sorted({s.application_id for s in recordings}),
        "entities": entities,
    }
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
