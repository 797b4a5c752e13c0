"""The long part of a study's run, resumable: chunks of the engine's run appended to the time
series file, checked by the guards, checkpointed every few minutes and when interrupted.

A checkpoint (``checkpoint.h5``, h5py) holds the engine's whole state (``System.to_bytes``,
with its SHA-256), the step reached, the rows of the time series written so far and the study's
own facts (``attrs``). It is written to a temporary name and renamed; the one before is kept as
``checkpoint.prev.h5`` and used when the newer is damaged. On SIGINT or SIGTERM the run stops at
the end of the chunk under way (chunks last at most ``System.CHUNK_SECONDS``), writes a
checkpoint and raises :class:`Interrupted`; ``powderdamp resume RUN_DIR`` continues it, bit for
bit as if it had never stopped.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import h5py
import numpy as np

from . import _core
from ._core import ParameterError
from .series import SeriesFile, held_rows

CHECKPOINT = "checkpoint.h5"
PREVIOUS = "checkpoint.prev.h5"
CHECKPOINT_MINUTES = 10.0
"""Wall-clock minutes between checkpoints of a long run."""


class Interrupted(Exception):
    """A run stopped by SIGINT or SIGTERM after writing its checkpoint."""


@contextmanager
def stop_signals(flag: dict):
    """Within the block, SIGINT and SIGTERM set ``flag["signal"]`` instead of stopping the
    process: the run stops where it can keep what it did. Outside the main thread (a task of
    a sweep's worker, sweep.py) signals cannot be caught and are left to the process."""

    def handler(signum, frame):
        flag["signal"] = signum

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def write_checkpoint(outdir: Path, system, rows: int, attrs: dict) -> Path:
    """Write the checkpoint of ``system`` (atomically, keeping the previous one)."""
    state = system.to_bytes()
    path, tmp = outdir / CHECKPOINT, outdir / f".{CHECKPOINT}.tmp"
    with h5py.File(tmp, "w") as f:
        f.create_dataset("state", data=np.frombuffer(state, dtype=np.uint8))
        f.attrs["sha256"] = hashlib.sha256(state).hexdigest()
        f.attrs["steps"] = system.steps
        f.attrs["rows"] = rows
        f.attrs["study"] = json.dumps(attrs)
    with open(tmp, "rb") as fh:
        os.fsync(fh.fileno())
    if path.exists():
        os.replace(path, outdir / PREVIOUS)
    os.replace(tmp, path)
    return path


def read_checkpoint(outdir: Path, rows_at_most: int | None = None, discard_newer: bool = False) -> tuple[bytes, int, int, dict]:
    """State bytes, steps, rows and study facts of the newest sound checkpoint in ``outdir``
    made after at most ``rows_at_most`` rows (the rows its time series holds; None: any); a
    newer one that is damaged, of another layout or ahead of the series is passed over with a
    warning naming why (with ``discard_newer``, a resume's, that one is removed: the run's next
    checkpoint would otherwise rotate it into ``checkpoint.prev.h5``, older than the one it
    writes). When every sound one is ahead of the series, the newest is returned (the series'
    reopening then refuses it, naming the series)."""
    import warnings

    problems, ahead = [], None
    for name in (CHECKPOINT, PREVIOUS):
        p = outdir / name
        if not p.exists():
            continue
        try:
            with h5py.File(p, "r") as f:
                state = f["state"][()].tobytes()
                if hashlib.sha256(state).hexdigest() != f.attrs["sha256"]:
                    raise ValueError("it is damaged: its checksum does not match")
                found = state, int(f.attrs["steps"]), int(f.attrs["rows"]), json.loads(f.attrs["study"])
            _core.System.from_bytes(state)  # the engine's own check of the state (its checksum, its layout)
        except (OSError, KeyError, ValueError, ParameterError) as e:
            problems.append(f"{name} cannot be resumed from ({e})")
            continue
        if rows_at_most is not None and found[2] > rows_at_most:
            problems.append(f"{name} cannot be resumed from (it was made after {found[2]} rows of the time series, "
                            f"which holds {rows_at_most})")
            ahead = ahead or found
            continue
        if problems:
            warnings.warn(f"{problems[0]}: resuming from {name}, the checkpoint before it", stacklevel=2)
            if discard_newer:
                (outdir / CHECKPOINT).unlink(missing_ok=True)
        return found
    if ahead is not None:
        return ahead
    raise ParameterError(f"{outdir}: no sound checkpoint to resume from ({'; '.join(problems) or 'none written'})")


def _whole_rows(steps: int, every: int) -> int:
    """``steps`` rounded to a whole number (≥ 1) of rows of ``every`` steps; 0 stays 0."""
    return max(1, round(steps / every)) * every if steps > 0 else 0


def resume_from(outdir: Path, series_file: Path | None, columns: dict, material, model):
    """The system, the reopened time series file (its rows after the checkpoint's dropped) and
    the study's facts of the interrupted run in ``outdir``."""
    from .system import System

    held = held_rows(series_file, columns) if series_file is not None and series_file.exists() else None
    state, steps, rows, facts = read_checkpoint(outdir, held, discard_newer=True)
    system = System.from_bytes(state, materials=[material], model=model)
    # Where the run goes on from, on standard error (as a collision's kept speeds are).
    print(f"resuming {outdir} from its checkpoint at step {steps} ({rows} rows recorded)", file=sys.stderr)
    return system, SeriesFile.reopen(series_file, columns, rows), facts


class ChunkedRun:
    """Run ``system`` to ``total_steps`` recording every ``record_every`` steps: each chunk's
    rows go through ``observe`` into ``series`` (a :class:`SeriesFile`), then ``guard``;
    checkpoints every ``checkpoint_minutes`` of wall clock, every ``checkpoint_every`` steps
    (rounded to whole rows; 0: none by steps) and on SIGINT/SIGTERM into ``outdir`` (none when
    ``outdir`` is None). Its wall clock counts from ``started`` (a ``time.perf_counter()``; None:
    now), and a resumed run's from the wall clock its checkpoint says."""

    def __init__(self, system, total_steps: int, record_every: int, observe, series: SeriesFile | None, guard=None,
                 outdir: Path | None = None, attrs: dict | None = None, frames=None, frame_every: int = 0, status=None,
                 checkpoint_minutes: float = CHECKPOINT_MINUTES, checkpoint_every: int = 0, started: float | None = None):
        self.system, self.total, self.every = system, int(total_steps), int(record_every)
        self.observe, self.series, self.guard = observe, series, guard
        self.outdir, self.attrs = outdir, dict(attrs or {})
        self.kept: list[dict] = []  # the observed rows, when there is no series file
        self.status = status  # observed rows → the live value shown beside the progress bar
        self.checkpoint_minutes = checkpoint_minutes
        # Trajectory frames (trajectory.Trajectory) every whole number of rows.
        self.frames = frames if frame_every > 0 else None
        self.final = frames  # writes final.vtp at the end (snapshot.py draws it)
        self.frame_every = _whole_rows(frame_every, self.every) if self.frames is not None else 0
        self.checkpoint_every = _whole_rows(checkpoint_every, self.every) if outdir is not None else 0
        # The session's clock from ``started`` (``time.perf_counter()``: the study's start, so
        # that its packing counts too), else from now.
        self.started = time.perf_counter() if started is None else started
        self.before = float(self.attrs.get("wall_clock", 0.0))

    @property
    def wall_clock(self) -> float:
        """Wall-clock seconds of the run so far, earlier sessions of a resumed run included."""
        return self.before + time.perf_counter() - self.started

    def checkpoint(self) -> None:
        if self.outdir is not None:
            self.attrs["wall_clock"] = self.wall_clock
            write_checkpoint(self.outdir, self.system, self.series.rows if self.series else 0, self.attrs)

    def rows(self) -> dict:
        """Every observed row of the run (from the series file when there is one)."""
        if self.series is not None:
            return self.series.read()
        return {k: np.concatenate([p[k] for p in self.kept]) for k in self.kept[0]} if self.kept else {}

    def run(self, progress: bool = False) -> None:
        flag: dict = {}
        last = time.monotonic()

        def on_chunk(rec):
            nonlocal last
            rows = None
            if len(rec["time"]):  # a chunk within one long bin records no row (System.run)
                rows = self.observe(rec)
                if self.series is not None:
                    self.series.append(rows)
                else:
                    self.kept.append(rows)
            if self.guard is not None:  # before any checkpoint: a state the guards refuse is not kept
                self.guard(rec)
            if "signal" in flag:
                self.checkpoint()
                raise Interrupted(
                    f"interrupted ({signal.Signals(flag['signal']).name}) at step {self.system.steps} of {self.total}; "
                    f"checkpoint written: continue with `powderdamp resume {self.outdir}`"
                )
            if self.outdir is not None and time.monotonic() - last > 60 * self.checkpoint_minutes:
                self.checkpoint()
                last = time.monotonic()
            return self.status(rows) if self.status is not None and rows is not None else None

        with stop_signals(flag):
            if self.outdir is not None and not (self.outdir / CHECKPOINT).exists():
                self.checkpoint()  # from the start on, a kill at any moment leaves one to resume from
            if self.frames is not None and self.system.steps % self.frame_every == 0 and self.system.steps not in self.frames.steps:
                self.frames.write(self.system)  # the first frame (or one an interruption cut off)
            while self.system.steps < self.total:
                end = self.total
                for period in (self.frame_every, self.checkpoint_every):  # stop at the next frame or checkpoint
                    if period:
                        end = min(end, (self.system.steps // period + 1) * period)
                self.system.run(end - self.system.steps, self.every, progress=progress, on_chunk=on_chunk)
                if self.frames is not None and self.system.steps % self.frame_every == 0:
                    self.frames.write(self.system)
                if self.checkpoint_every and self.system.steps % self.checkpoint_every == 0 and self.system.steps < self.total:
                    self.checkpoint()
            if self.final is not None:
                self.final.write_final(self.system)
