"""The Ray and Dask examples against the CLI (issue 23, engines): a small season (four
simulated sessions on two tracks in the canonical, split, ROS 2 and protobuf layouts
with their maps, a truncated file and a non-telemetry MCAP) run by `lapmcap batch`, by
examples/ray_season.py and by examples/dask_season.py into three directories gives the
same dataset: the same files, the same `_state` records, and laps and segments tables
equal (`polars.testing.assert_frame_equal`, every column, after sorting). No column is
dropped: the tables hold no wall times. ray and dask come from
scripts/requirements-engines.txt; without them the tests skip, unless
LAPMCAP_REQUIRE_ENGINES=1 (scripts/build-python --test sets it)."""
import json
import os
import pathlib
import subprocess
import sys

import polars as pl
import pytest
from polars.testing import assert_frame_equal

import lapmcap

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN = pathlib.Path(os.environ.get("LAPMCAP_BIN", ROOT / "target" / "release" / "lapmcap")).absolute()
REQUIRE = os.environ.get("LAPMCAP_REQUIRE_ENGINES") == "1"

# (directory, name, track, layout, map, extra simulate flags)
SESSIONS = [
    ("oval", "fp1", "oval.toml", "canonical", None, []),
    ("oval", "fp3", "oval.toml", "split", "split.toml", ["--no-noise"]),
    ("oval", "race", "oval.toml", "protobuf", "protobuf.toml", ["--brake-early", "300:15"]),
    ("gp", "quali", "lapmcap-gp.toml", "ros2", "ros2.toml", []),
]


def engine(name):
    if REQUIRE:
        return __import__(name)
    return pytest.importorskip(name)


@pytest.fixture(scope="module")
def season(tmp_path_factory):
    """The season under a temporary directory: `season/season.txt`, relative paths."""
    root = tmp_path_factory.mktemp("engines")
    d = root / "season"
    lines = ["# the engines' season: PATH [TAB MAP]", ""]
    for i, (ev, name, track, layout, map_, extra) in enumerate(SESSIONS):
        (d / ev).mkdir(parents=True, exist_ok=True)
        out = d / ev / f"{name}.mcap"
        p = subprocess.run(
            [BIN, "simulate", "--track", ROOT / "fixtures" / "tracks" / track, "--laps", "1",
             "--rate", "50", "--seed", str(i + 1), "--layout", layout, "-o", out, *extra],
            capture_output=True, text=True)
        assert p.returncode == 0, p.stderr
        line = f"{ev}/{name}.mcap"
        if map_:
            line += f"\t{ROOT / 'fixtures' / 'maps' / map_}"
        lines.append(line)
    whole = (d / "oval" / "fp1.mcap").read_bytes()
    (d / "bad").mkdir()
    (d / "bad" / "truncated.mcap").write_bytes(whole[: len(whole) * 6 // 10])
    lines.append("bad/truncated.mcap   # cut off")
    lines.append(str(ROOT / "fixtures" / "decode-types.mcap"))
    (d / "season.txt").write_text("\n".join(lines) + "\n")
    return root


def run(args, cwd):
    p = subprocess.run([str(a) for a in args], cwd=cwd, capture_output=True, text=True,
                       timeout=900)
    return p


def files(out):
    return sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())


def table(out, name):
    parts = sorted((out / name).rglob("*.parquet"))
    assert parts, f"no {name} files in {out}"
    df = pl.concat([pl.read_parquet(p, hive_partitioning=False) for p in parts])
    keys = ["session_id", "lap", "segment"] if name == "segments" else ["session_id", "lap"]
    return df.sort(keys, nulls_last=True)


@pytest.fixture(scope="module")
def cli(season):
    p = run([BIN, "batch", "--manifest", "season/season.txt", "--out", "cli", "-q"], season)
    # The two bad files are error rows: the exit code says some failed.
    assert p.returncode == 1, p.stderr
    return season / "cli"


def test_read_manifest_is_the_clis_parser(season):
    entries = lapmcap.read_manifest(season / "season" / "season.txt")
    assert len(entries) == len(SESSIONS) + 2
    assert entries[0] == (str(season / "season" / "oval" / "fp1.mcap"), None)
    assert entries[1] == (str(season / "season" / "oval" / "fp3.mcap"),
                          str(ROOT / "fixtures" / "maps" / "split.toml"))
    assert entries[-2] == (str(season / "season" / "bad" / "truncated.mcap"), None)
    bad = season / "bad-manifest.txt"
    bad.write_text("a.mcap\tm.toml\textra\n")
    with pytest.raises(lapmcap.LapmcapError) as e:
        lapmcap.read_manifest(bad)
    assert e.value.exit_code == 2 and "bad-manifest.txt" in e.value.message


@pytest.mark.parametrize("name,module", [("ray", "ray"), ("dask", "distributed")])
def test_engine_gives_the_cli_dataset(season, cli, name, module):
    engine(module)
    out = season / name
    p = run([sys.executable, ROOT / "examples" / f"{name}_season.py", "season/season.txt",
             name], season)
    assert p.returncode == 1, p.stderr
    assert "6 sessions: 4 studied, 0 skipped, 2 failed" in p.stderr, p.stderr
    assert files(out) == files(cli)
    for f in (cli / "_state").iterdir():
        assert json.loads((out / "_state" / f.name).read_text()) == json.loads(f.read_text())
    for t in ["laps", "segments"]:
        a, b = table(out, t), table(cli, t)
        assert_frame_equal(a, b, check_exact=True)
    laps = table(out, "laps")
    # The four sessions studied, the two bad files as error rows naming them.
    assert laps.filter(pl.col("studied"))["session_id"].n_unique() == 4
    errors = laps.filter(pl.col("lap").is_null())
    assert sorted(errors["input"].to_list()) == sorted(
        [str(pathlib.Path("season/bad/truncated.mcap")),
         str(ROOT / "fixtures" / "decode-types.mcap")])
    assert all(errors["error"].str.len_chars() > 0)
    # A rerun writes nothing: every session is skipped.
    before = {f: (out / f).stat().st_mtime_ns for f in files(out)}
    p = run([sys.executable, ROOT / "examples" / f"{name}_season.py", "season/season.txt",
             name], season)
    assert p.returncode == 1, p.stderr
    assert "6 sessions: 0 studied, 6 skipped, 2 failed" in p.stderr, p.stderr
    assert {f: (out / f).stat().st_mtime_ns for f in files(out)} == before
