"""Time series appended as a run goes, in HDF5 (h5py), with the run's provenance.

One resizable dataset per column (SI values; the column's unit in its ``unit`` attribute),
appended after every chunk of a run and flushed, in single-writer/multiple-reader mode: the
file is never rewritten, stays readable while the run goes (``h5py.File(path, "r",
swmr=True)``) and keeps every chunk written before an interruption. A reader may poll it at
any moment: the file appears only once in SWMR mode, and the final mark of completion waits for
readers to let go (HDF5's file lock). The file's attributes hold
the provenance: the resolved scenario (TOML), package version, git revision when available,
seed, machine and start time. CSV stays available as an export (``timeseries.csv``).
"""

from __future__ import annotations

import os
import platform
import socket
import subprocess
import time
from pathlib import Path

import h5py
import numpy as np


def provenance(scenario) -> dict:
    """What a run's files should say about where they came from."""
    from . import __version__

    rev = None
    try:
        r = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5, cwd=Path(__file__).parent)
        if r.returncode == 0:
            rev = r.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    seed = getattr(getattr(scenario, "powder", None), "seed", None)
    return {
        "scenario": scenario.to_toml(),
        "study": scenario.study,
        "version": __version__,
        "git_revision": rev or "unknown",
        "seed": -1 if seed is None else int(seed),
        "machine": f"{socket.gethostname()} ({platform.machine()}, {platform.system()} {platform.release()}, Python {platform.python_version()})",
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


def _unit(column: str) -> str:
    """The unit in a unit-bearing column name (``shear_stress_Pa`` → ``Pa``)."""
    for suffix in ("_m_per_s", "_Pa", "_N", "_J", "_m", "_s"):
        if column.endswith(suffix):
            return suffix[1:].replace("_per_", "/")
    return "1"


class SeriesFile:
    """An append-only HDF5 time series; ``columns`` maps the series' keys to the dataset names
    (unit-bearing, as the CSV's columns)."""

    def __init__(self, path: Path, columns: dict[str, str], attrs: dict | None = None):
        self.path = Path(path)
        self.columns = columns
        # Made under a temporary name and renamed once in SWMR mode: a reader that opened the
        # file before (a user's script polling it) would make the switch to SWMR fail.
        tmp = self.path.with_name(f".{self.path.name}.new-{os.getpid()}")
        self.file = h5py.File(tmp, "w", libver="latest")
        try:
            for key, name in columns.items():
                ds = self.file.create_dataset(name, shape=(0,), maxshape=(None,), dtype="f8", chunks=(1024,))
                ds.attrs["unit"] = _unit(name)
            for k, v in (attrs or {}).items():
                self.file.attrs[k] = v
            self.file.attrs["complete"] = False
            self.file.swmr_mode = True
            os.replace(tmp, self.path)
        except BaseException:
            self.file.close()
            tmp.unlink(missing_ok=True)
            raise
        self.rows = 0

    @classmethod
    def reopen(cls, path: Path, columns: dict[str, str], rows: int) -> "SeriesFile":
        """Continue a series file after its first ``rows`` rows (a resumed run: rows written
        after its checkpoint are dropped, the run writes them again). The rows kept are copied
        into a fresh file that replaces the old one: a file left open by a killed writer keeps
        HDF5's in-use flags and could not be written again."""
        path = Path(path)
        old, attrs = read_series(path)
        held = _held(old, columns)
        if held < rows:
            raise OSError(0, f"holds {held} rows where the checkpoint was made after {rows}: the series is damaged and "
                             f"the run cannot be continued; run the scenario again with --replace", str(path))
        tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
        self = cls(tmp, columns, {k: v for k, v in attrs.items() if k != "complete"})
        self.append({key: old[name][:rows] for key, name in columns.items()})
        os.replace(tmp, path)
        self.path = path
        return self

    def read(self) -> dict[str, np.ndarray]:
        """Every row written so far, by the series' keys (also once closed)."""
        if self.file is None:
            columns, _ = read_series(self.path)
            return {key: columns[name][: self.rows] for key, name in self.columns.items()}
        self.file.flush()
        return {key: self.file[name][: self.rows] for key, name in self.columns.items()}

    def append(self, series: dict) -> None:
        """Append the rows of ``series`` (every column, equal lengths) and flush."""
        n = len(next(iter(series.values())))
        for key, name in self.columns.items():
            ds = self.file[name]
            ds.resize((self.rows + n,))
            ds[self.rows :] = np.asarray(series[key], dtype=float)
            ds.flush()
        self.rows += n
        self.file.flush()

    def close(self, complete: bool = False) -> None:
        """Close the file; ``complete`` marks a run that ended normally."""
        if self.file:
            self.file.close()
            self.file = None
            if complete:  # no attribute can be added in SWMR mode: reopen to mark it
                _mark_complete(self.path)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *rest):
        self.close(complete=exc_type is None)


COMPLETE_WAIT = 30.0
"""Seconds :func:`_mark_complete` keeps trying while other processes hold the file open."""


def _mark_complete(path: Path) -> None:
    """Set the file's ``complete`` attribute. Opening it for writing fails while a reader holds
    it open (HDF5's file lock; a reader polling the series, as a user's script may, holds it
    for moments at a time), so the open is tried again for up to :data:`COMPLETE_WAIT` s."""
    deadline = time.monotonic() + COMPLETE_WAIT
    delay = 0.002
    while True:
        try:
            with h5py.File(path, "r+") as f:
                f.attrs["complete"] = True
            return
        except BlockingIOError as e:
            if time.monotonic() > deadline:
                raise OSError(f"{path}: every row is written, but the file could not be marked complete: "
                              f"another process held it open for {COMPLETE_WAIT:.0f} s") from e
            time.sleep(delay)
            delay = min(2 * delay, 0.05)


def _open_for_reading(path: Path):
    """``path`` open for reading: plainly when no writer has it open (HDF5 then checks its
    length, so a truncated file is refused at once), else in SWMR mode (a run still writing it,
    or one killed while it did). A truncated file opened in SWMR mode made HDF5 retry its reads
    for ever (`report` and `resume` hung, deaf to SIGTERM)."""
    try:
        return h5py.File(path, "r")
    except OSError as e:
        if "truncated file" in str(e):
            raise OSError(0, f"is damaged ({e}): it is shorter than HDF5 wrote it", str(path)) from None
        if "already open for write" not in str(e):
            raise
    return h5py.File(path, "r", swmr=True)


def _held(old: dict[str, np.ndarray], columns: dict[str, str]) -> int:
    """Rows that every one of ``columns`` holds in the read columns ``old`` (0 where one is missing)."""
    return min((len(old.get(name, ())) for name in columns.values()), default=0)


def held_rows(path: Path, columns: dict[str, str]) -> int:
    """Rows that every one of ``columns`` holds in the series file at ``path``."""
    return _held(read_series(path)[0], columns)


def read_series(path: Path) -> tuple[dict[str, np.ndarray], dict]:
    """The columns (by dataset name) and the attributes of a series file, even one still being
    written or left by an interrupted run: the rows every column holds (a run killed between
    the columns of one append leaves some a chunk longer)."""
    with _open_for_reading(Path(path)) as f:
        columns = {k: f[k][()] for k in f.keys()}
        attrs = dict(f.attrs)
    n = min((len(c) for c in columns.values()), default=0)
    return {k: c[:n] for k, c in columns.items()}, attrs
