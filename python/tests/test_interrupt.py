"""Ctrl-C and threads from Python (issue 23): SIGINT to a process running
`lapmcap.batch` over several sessions stops it between laps with KeyboardInterrupt, well
before the batch would end, and leaves only whole files (every Parquet part readable,
every state record JSON, nothing else); `LAPMCAP_THREADS` sizes the rayon and polars
pools the package reports."""
import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import polars as pl

ROOT = pathlib.Path(__file__).resolve().parents[2]
GP = ROOT / "fixtures" / "gp.mcap"
SESSIONS = 8

BATCH = """
import sys, lapmcap
paths, out = sys.argv[2:], sys.argv[1]
print("start", flush=True)
lapmcap.batch(paths, out=out)
print("finished", flush=True)
"""


def test_ctrl_c_stops_a_batch_between_laps_and_leaves_whole_files(tmp_path):
    # Eight sessions of two complete laps each (copies of the GP fixture, each its own
    # session), on the pool's threads.
    paths = []
    for i in range(SESSIONS):
        p = tmp_path / f"ev{i}" / f"s{i}.mcap"
        p.parent.mkdir()
        p.write_bytes(GP.read_bytes())
        paths.append(str(p))
    env = dict(os.environ, LAPMCAP_THREADS="2")

    def start(out, paths):
        proc = subprocess.Popen([sys.executable, "-c", BATCH, str(out), *paths], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "start", proc.stderr.read()
        return proc

    # One session alone, for the scale: the whole batch takes about SESSIONS times as
    # long (its laps are studied two at a time, as one session's two laps are).
    t = time.monotonic()
    one = start(tmp_path / "one", paths[:1])
    _, err = one.communicate(timeout=600)
    assert one.returncode == 0, err
    t_one = time.monotonic() - t

    out = tmp_path / "dataset"
    t0 = time.monotonic()
    proc = start(out, paths)
    # Ctrl-C with the first laps under way.
    time.sleep(t_one / 2)
    assert proc.poll() is None, proc.stderr.read()
    proc.send_signal(signal.SIGINT)
    t_int = time.monotonic()
    stdout, stderr = proc.communicate(timeout=600)
    stopped, total = time.monotonic() - t_int, time.monotonic() - t0
    assert proc.returncode != 0
    assert "KeyboardInterrupt" in stderr, stderr
    assert "finished" not in stdout
    laps = out / "laps"
    landed = sorted(laps.rglob("*.parquet")) if laps.exists() else []
    print(f"one session {t_one:.1f} s; {SESSIONS} sessions interrupted after {total - stopped:.1f} s, "
          f"stopped {stopped:.1f} s later with {len(landed)} landed")
    # Stopped once the laps under way were done (at most two laps, at most one
    # session's time), well before the end (SESSIONS × one session's time).
    assert len(landed) < SESSIONS, landed
    assert stopped < 1.5 * t_one, (stopped, t_one)
    assert total < SESSIONS * t_one / 2, (total, t_one)
    # Only whole files: each laps part is a readable table of its session's rows, each
    # state record whole JSON naming the files it wrote, and nothing else.
    states = sorted((out / "_state").rglob("*")) if (out / "_state").exists() else []
    states = [s for s in states if s.is_file()]
    recorded = set()
    for s in states:
        rec = json.loads(s.read_text())
        assert rec["status"] == "studied", rec
        recorded.update(rec["files"])
        recorded.add(str(s.relative_to(out)))
    for f in out.rglob("*"):
        if f.is_file():
            rel = str(f.relative_to(out))
            assert rel in recorded, f"{rel} is not in any state record: {sorted(recorded)}"
            if f.suffix == ".parquet":
                df = pl.read_parquet(f)
                assert df.height > 0, rel
    assert len(states) == len(landed)
    for part in landed:
        df = pl.read_parquet(part)
        assert df.filter(pl.col("studied"))["lap"].len() == 2, part


def pools(threads):
    env = dict(os.environ)
    env.pop("POLARS_MAX_THREADS", None)
    env.pop("RAYON_NUM_THREADS", None)
    if threads is None:
        env.pop("LAPMCAP_THREADS", None)
    else:
        env["LAPMCAP_THREADS"] = str(threads)
    p = subprocess.run([sys.executable, "-c",
                        "import json, lapmcap; print(json.dumps(lapmcap.threads()))"],
                       env=env, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


def test_lapmcap_threads_sizes_the_rayon_and_polars_pools():
    assert pools(1) == {"rayon": 1, "polars": 1}
    assert pools(3) == {"rayon": 3, "polars": 3}
    # Without it: the CPUs the process may use.
    cpus = len(os.sched_getaffinity(0))
    assert pools(None) == {"rayon": cpus, "polars": cpus}
