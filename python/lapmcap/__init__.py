"""lapmcap from Python: study a logged session, run a batch of them, solve a profile.

    import lapmcap
    s = lapmcap.study("fixtures/gp.mcap")
    s.laps            # Laps: one row per lap, as in `lapmcap batch`'s laps table
    s.table           # polars DataFrame: the studied lap on the distance grid
    s.summary         # dict: the summary document (`<stem>.summary.json`)
    s.write("out")    # the outputs of `lapmcap ingest`
    s.laps.to_pandas()  # FastF1-like columns: LapNumber, LapTime (timedelta), ...
    lapmcap.batch(["a.mcap"], out="dataset")       # `lapmcap batch` over a list
    lapmcap.read_manifest("season.txt")            # a manifest's (path, map) pairs

Errors raise LapmcapError (message, exit_code: 1 a check or refusal, 2 bad input,
3 a solver failure). The GIL is released while lapmcap works; Ctrl-C interrupts between
laps (a batch too: the sessions not finished write nothing). Threads follow
LAPMCAP_THREADS (`lapmcap.threads()` reports the pools' sizes).
"""
from __future__ import annotations

import io
import json
import os

import polars as pl

from . import _lapmcap
from ._lapmcap import LapmcapError

__all__ = ["LapmcapError", "Laps", "Study", "batch", "read_manifest", "solve", "study",
           "threads"]
__version__ = _lapmcap.__version__

LapmcapError.message = property(lambda self: self.args[0])
LapmcapError.exit_code = property(lambda self: self.args[1])
LapmcapError.__str__ = lambda self: f"{self.args[0]} (exit code {self.args[1]})"


def _frame(data: bytes) -> pl.DataFrame:
    return pl.read_parquet(io.BytesIO(data))


class Laps:
    """The lap rows of a session (a polars DataFrame in `.df`; its columns are those of
    the batch's laps table)."""

    def __init__(self, df: pl.DataFrame):
        self.df = df

    def __len__(self) -> int:
        return self.df.height

    def __getattr__(self, name):
        return getattr(self.df, name)

    def __getitem__(self, key):
        return self.df[key]

    def __repr__(self) -> str:
        return repr(self.df)

    def to_pandas(self):
        """A pandas DataFrame with FastF1-like columns first: LapNumber, LapTime
        (timedelta), IsAccurate (a complete lap), then OptimalP1, OptimalP3 (timedelta)
        and the other columns as they are."""
        import pandas as pd

        d = self.df
        secs = lambda c: pd.to_timedelta(pd.Series(d[c].to_list(), dtype="float64"), unit="s")
        out = pd.DataFrame(
            {
                "LapNumber": pd.Series(d["lap"].to_list(), dtype="Int64"),
                "LapTime": secs("lap_time_s"),
                "IsAccurate": pd.Series(d["complete"].to_list(), dtype="boolean"),
                "OptimalP1": secs("p1_s"),
                "OptimalP3": secs("p3_s"),
            }
        )
        for c in d.columns:
            out[c] = d[c].to_list()
        return out


class Study:
    """One session studied (see `study`)."""

    def __init__(self, native):
        self._native = native
        self.laps = Laps(_frame(native.laps_parquet()))
        self.segments = _frame(native.segments_parquet())
        self._table = None
        self._summary = None

    @property
    def lap(self) -> int:
        """The studied lap's number."""
        return self._native.lap

    @property
    def table(self) -> pl.DataFrame:
        """The studied lap on the distance grid."""
        if self._table is None:
            self._table = _frame(self._native.table_parquet())
        return self._table

    @property
    def summary(self) -> dict:
        """The summary document of the studied lap."""
        if self._summary is None:
            self._summary = json.loads(self._native.summary_json())
        return self._summary

    def write(self, out_dir) -> list[str]:
        """Writes the outputs of `lapmcap ingest` into out_dir; returns their paths."""
        return [str(p) for p in self._native.write(os.fspath(out_dir))]


def study(path, lap=None, vehicle=None, map=None, *, ds=None, accept_warnings=False,
          identify_vehicle=False, all_laps=False) -> Study:
    """Studies the session at `path`: lap `lap` (default: the fastest complete lap), or
    every complete lap with all_laps=True (then `.laps` equals the batch's rows)."""
    fs = lambda p: None if p is None else os.fspath(p)
    return Study(
        _lapmcap.study(os.fspath(path), lap, fs(vehicle), fs(map), ds, accept_warnings,
                       identify_vehicle, all_laps)
    )


def batch(paths, out, *, maps=None, vehicle=None, ds=None, shard=None, force=False,
          outputs="none") -> dict:
    """`lapmcap batch` over a list of paths (maps: a list of the same length, None for
    the default map); returns the batch report. The dataset is in `out`. Ctrl-C stops
    it between laps: the sessions that landed keep their files, a session not finished
    writes nothing, and KeyboardInterrupt is raised."""
    paths = [os.fspath(p) for p in paths]
    if maps is not None:
        maps = [None if m is None else os.fspath(m) for m in maps]
    return json.loads(
        _lapmcap.batch_run(paths, os.fspath(out), maps,
                           None if vehicle is None else os.fspath(vehicle), ds, shard,
                           force, outputs)
    )


def threads() -> dict:
    """The sizes of the Rust thread pools of this process: {"rayon": n, "polars": m}
    (studies and batches run on rayon's pool, the Parquet tables on polars'). Both follow
    LAPMCAP_THREADS when it is set before `import lapmcap`; otherwise rayon takes
    RAYON_NUM_THREADS or the CPUs the process may use (an engine's CPU allotment), and
    polars POLARS_MAX_THREADS or the same."""
    return dict(_lapmcap.threads())


def read_manifest(path) -> list[tuple[str, str | None]]:
    """The sessions of a `lapmcap batch` manifest as (path, map or None), parsed by the
    CLI's own parser (`#` comments, PATH[TAB MAP] lines, paths relative to the
    manifest's directory), in manifest order. An engine that fans a season out (one
    task per session) hands each task `batch([path], out, maps=[map])`."""
    return [
        (os.fspath(p), None if m is None else os.fspath(m))
        for _line, p, m in _lapmcap.read_manifest(os.fspath(path))
    ]


def solve(curvature, envelope, problem="p1", *, ds=5.0, vehicle=None, kappa=1.0) -> dict:
    """Problem 1 (with the envelope JSON) or Problem 3 on a curvature CSV, as
    `lapmcap solve`."""
    return json.loads(
        _lapmcap.solve(os.fspath(curvature), os.fspath(envelope), problem, ds,
                       None if vehicle is None else os.fspath(vehicle), kappa)
    )
