#!/usr/bin/env python3
"""`lapmcap batch` on Dask: one Dask task per session of a batch manifest, on a
`dask.distributed.LocalCluster` of two worker processes with one thread each, writing
the same hive-partitioned dataset `lapmcap batch --manifest MANIFEST --out OUT` writes
(laps/, segments/, _state/).

    python examples/dask_season.py MANIFEST OUT [--vehicle V.toml] [--ds M] [--force]
                                   [--outputs none|summary|all]

The manifest is parsed by lapmcap's own parser (`lapmcap.read_manifest`); each task
runs `lapmcap.batch([path], OUT, maps=[map])` for its session, in the driver's working
directory (so the `input` column is the path as the CLI would write it) with
LAPMCAP_THREADS=1 (a worker's one thread, one core). Reruns skip sessions already
studied with the same input and options, as the CLI does. Progress goes to stderr; the
exit code is the CLI's: 0, 1 when a session failed (its error row is in the dataset),
2 for a bad manifest or option.
"""
from __future__ import annotations

import argparse
import os
import sys

# Before lapmcap and the worker processes start: one core per task.
os.environ.setdefault("LAPMCAP_THREADS", "1")

from dask.distributed import Client, LocalCluster, as_completed  # noqa: E402

import lapmcap  # noqa: E402


def study_session(path, map_, out, cwd, options):
    """One session into the dataset `out`; returns its outcome from the batch report."""
    import lapmcap

    os.chdir(cwd)
    report = lapmcap.batch([path], out, maps=[map_], **options)
    return report["sessions"][0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("manifest")
    ap.add_argument("out")
    ap.add_argument("--vehicle")
    ap.add_argument("--ds", type=float)
    ap.add_argument("--force", action="store_true")
    ap.add_argument("--outputs", default="none", choices=["none", "summary", "all"])
    a = ap.parse_args(argv)
    try:
        entries = lapmcap.read_manifest(a.manifest)
    except lapmcap.LapmcapError as e:
        print(f"error: {e.message}", file=sys.stderr)
        return e.exit_code
    options = {"vehicle": a.vehicle, "ds": a.ds, "force": a.force, "outputs": a.outputs}
    out = os.path.abspath(a.out)
    cwd = os.getcwd()
    outcomes = []
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        futures = [client.submit(study_session, p, m, out, cwd, options, pure=False)
                   for p, m in entries]
        try:
            for f in as_completed(futures):
                outcomes.append(f.result())
                print(f"\rsessions {len(outcomes)}/{len(entries)}", end="", file=sys.stderr)
            print(file=sys.stderr)
        except lapmcap.LapmcapError as e:
            print(f"error: {e.message}", file=sys.stderr)
            return e.exit_code
    return summarise(outcomes)


def summarise(outcomes) -> int:
    """Prints the failed sessions and a count; refuses two sessions of one name (each
    task names its own, so a clash would overwrite: the CLI suffixes the later one)."""
    names = {}
    for o in outcomes:
        names.setdefault((o["event"], o["session"]), []).append(o["input"])
    clash = {k: v for k, v in names.items() if len(v) > 1}
    for (ev, se), inputs in clash.items():
        print(f"error: {', '.join(inputs)} share the name event={ev}/session={se}; "
              "rename one or run `lapmcap batch`", file=sys.stderr)
    failed = [o for o in outcomes if o["status"] in ("failed", "skipped-failed")]
    for o in failed:
        print(f"failed: {o['input']}: {o['error']}", file=sys.stderr)
    studied = sum(o["status"] == "studied" for o in outcomes)
    skipped = sum(o["status"].startswith("skipped") for o in outcomes)
    print(f"{len(outcomes)} sessions: {studied} studied, {skipped} skipped, "
          f"{len(failed)} failed", file=sys.stderr)
    return 1 if failed or clash else 0


if __name__ == "__main__":
    sys.exit(main())
