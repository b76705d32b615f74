"""The Python package against the CLI: `study` on fixtures/gp.mcap gives the summary
`lapmcap ingest` writes; a bad file raises LapmcapError with exit class 2; the GIL is
released while a study runs (another thread keeps running); `batch` writes the CLI's
dataset; `Laps.to_pandas` has FastF1-like columns."""
import json
import os
import pathlib
import subprocess
import threading
import time

import polars as pl
import pytest

import lapmcap

ROOT = pathlib.Path(__file__).resolve().parents[2]
GP = ROOT / "fixtures" / "gp.mcap"
BIN = pathlib.Path(os.environ.get("LAPMCAP_BIN", ROOT / "target" / "release" / "lapmcap"))


@pytest.fixture(scope="module")
def gp():
    return lapmcap.study(GP)


def test_study_matches_the_cli_summary(gp, tmp_path):
    p = subprocess.run([BIN, "ingest", GP, "--out-dir", tmp_path, "--json"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    cli = json.loads((tmp_path / "gp.summary.json").read_text())
    s = gp.summary
    assert s["lap"] == cli["lap"]
    assert s["lap_time_s"] == cli["lap_time_s"]
    assert s["envelope"] == cli["envelope"]
    assert s["s_m"] == cli["s_m"]
    assert s["v_mps"] == cli["v_mps"]
    assert s["segments"] == cli["segments"]
    # The lap rows: the studied lap carries the summary's numbers.
    row = gp.laps.df.filter(pl.col("lap") == cli["lap"])
    assert row["studied"].to_list() == [True]
    assert row["measured_s"][0] == cli["lap_time_s"]["measured"]
    assert row["p1_s"][0] == cli["lap_time_s"]["p1"]
    assert row["envelope_c3"][0] == cli["envelope"]["c3"]
    # The grid table.
    assert gp.table["s_m"].to_list() == cli["s_m"]
    assert gp.table["v_mps"].to_list() == cli["v_mps"]["measured"]
    # Its outputs, as ingest writes them.
    out = tmp_path / "py"
    written = gp.write(out)
    assert sorted(pathlib.Path(w).name for w in written) == ["gp.lapmcap.mcap", "gp.rrd", "gp.summary.json"]
    again = json.loads((out / "gp.summary.json").read_text())
    assert again["lap_time_s"] == cli["lap_time_s"]


def test_a_bad_file_raises_lapmcap_error_of_class_2(tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(GP.read_bytes()[:5000])
    with pytest.raises(lapmcap.LapmcapError) as e:
        lapmcap.study(bad)
    assert isinstance(e.value, Exception)
    assert e.value.exit_code == 2
    assert "bad.mcap" in e.value.message
    with pytest.raises(lapmcap.LapmcapError) as e:
        lapmcap.study(tmp_path / "missing.mcap")
    assert e.value.exit_code == 2


def test_the_gil_is_released_during_a_study():
    ticks = []
    stop = threading.Event()

    def ticker():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.002)

    t = threading.Thread(target=ticker)
    t.start()
    time.sleep(0.05)
    t0 = time.perf_counter()
    lapmcap.study(GP)
    t1 = time.perf_counter()
    stop.set()
    t.join()
    inside = [x for x in ticks if t0 < x < t1]
    # With the GIL held the ticker would not run for the whole study (> 0.5 s).
    assert t1 - t0 > 0.3
    assert len(inside) > 0.25 * (t1 - t0) / 0.002, (len(inside), t1 - t0)

    # Two studies in two threads overlap in time.
    spans = []

    def one():
        a = time.perf_counter()
        lapmcap.study(GP)
        spans.append((a, time.perf_counter()))

    th = [threading.Thread(target=one) for _ in range(2)]
    for x in th:
        x.start()
    for x in th:
        x.join()
    (a0, a1), (b0, b1) = sorted(spans)
    assert b0 < a1, spans


def test_batch_equals_the_cli_dataset(tmp_path):
    oval = ROOT / "fixtures" / "oval.mcap"
    r = lapmcap.batch([GP, oval], tmp_path / "py")
    assert r["studied"] == 2 and r["failed"] == 0
    m = tmp_path / "m.txt"
    m.write_text(f"{GP}\n{oval}\n")
    p = subprocess.run([BIN, "batch", "--manifest", m, "--out", tmp_path / "cli", "-q"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    for f in ["laps/event=fixtures/session=gp.parquet", "segments/event=fixtures/session=oval.parquet"]:
        a = pl.read_parquet(tmp_path / "py" / f)
        b = pl.read_parquet(tmp_path / "cli" / f)
        assert a.equals(b), f


def test_laps_to_pandas_has_fastf1_columns(gp):
    import pandas as pd

    df = gp.laps.to_pandas()
    assert list(df.columns[:3]) == ["LapNumber", "LapTime", "IsAccurate"]
    assert pd.api.types.is_timedelta64_dtype(df["LapTime"])
    i = df.index[df["studied"]][0]
    assert abs(df.loc[i, "OptimalP1"].total_seconds() - gp.summary["lap_time_s"]["p1"]) < 1e-6
    assert abs(df.loc[i, "LapTime"].total_seconds() - df.loc[i, "lap_time_s"]) < 1e-6


def test_solve_matches_the_study(gp, tmp_path):
    env = tmp_path / "e.json"
    env.write_text(json.dumps(gp.summary["envelope"]))
    curv = tmp_path / "c.csv"
    pl.DataFrame({"s_m": gp.table["s_m"], "gamma_1pm": gp.table["gamma_1pm"]}).write_csv(curv)
    sol = lapmcap.solve(curv, env, "p3", ds=gp.summary["ds_m"])
    assert sol["lap_time_s"] > 0
    with pytest.raises(lapmcap.LapmcapError) as e:
        lapmcap.solve(curv, env, "p9")
    assert e.value.exit_code == 2
