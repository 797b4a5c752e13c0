"""Running a sweep (sweep.py defines it) on dask.distributed: each point a task that runs,
resumes or reuses its run directory; the table of results written as the points end.

By default a LocalCluster of single-threaded worker processes, one per core; with a scheduler
address, an existing cluster (docs/sweeps.md). Several sweeps can share one pool of tasks
(:func:`run_many`, used by ``powderdamp reproduce``).
"""

from __future__ import annotations

import csv
import io
import json
import os
import time
import traceback
import warnings
from dataclasses import dataclass
from pathlib import Path

from . import _core
from .outputs import to_json, write_json
from .rundir import RunDirectory, atomic_write
from .sweep import POINTS, SEED_KEY, SWEEP_FILE, Point, Sweep, load, plot_sweep

SCHEDULER_TIMEOUT = "20s"
"""How long a sweep waits for the dask scheduler at ``--scheduler`` to answer."""
IN_USE_WAIT = 15
"""Seconds a point waits for its directory to be let go by another process (a worker of a sweep
that was just killed lingers until it sees its parent gone) before it fails."""


def run_point(scenario_toml: str, outdir: str) -> dict:
    """Run one point into ``outdir`` (a task on a worker): reuse a finished run, resume an
    interrupted one, else run it afresh. Never raises: a failure is returned and kept in
    ``error.json``."""
    from .execution import can_resume, run_in_directory
    from .scenario import from_dict, tomllib
    from .system import THREADS_VARIABLE
    from . import studies

    os.environ.setdefault(THREADS_VARIABLE, "1")  # one worker process per core, one thread each
    out = Path(outdir)
    t0 = time.perf_counter()
    if (out / "result.json").exists():
        return {"status": "done", "reused": True, "summary": json.loads((out / "result.json").read_text()), "seconds": 0.0}
    try:
        scenario = from_dict(tomllib.loads(scenario_toml))
        study = studies.get(scenario.study)
        resume = can_resume(out) and not (out / "error.json").exists()  # a failed point runs afresh
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            diagnostics = None if resume else study.preflight(scenario)
            for attempt in range(IN_USE_WAIT):
                try:
                    result, _ = run_in_directory(study, scenario, out, diagnostics, replace=not resume, resume=resume)
                    break
                except _core.ParameterError as e:  # a worker of a sweep just killed may hold it a moment longer
                    if "in use by another run" not in str(e) or attempt == IN_USE_WAIT - 1:
                        raise
                    time.sleep(1.0)
        return {"status": "done", "reused": False, "resumed": resume, "summary": json.loads(to_json(result.summary)),
                "seconds": time.perf_counter() - t0}
    except Exception as e:  # noqa: BLE001 - a failed point is recorded, the others go on
        message = f"{type(e).__name__}: {e}"
        out.mkdir(parents=True, exist_ok=True)
        write_json(out / "error.json", {"error": message, "traceback": traceback.format_exc()})
        return {"status": "failed", "error": message, "seconds": time.perf_counter() - t0}


def _client(scheduler: str | None, workers: int | None):
    """A dask client: on the cluster at ``scheduler``, or a LocalCluster of ``workers``
    single-threaded worker processes (default one per core)."""
    import logging

    from distributed import Client, LocalCluster

    from .system import THREADS_VARIABLE

    if scheduler:
        try:
            return Client(scheduler, timeout=SCHEDULER_TIMEOUT), None
        except (OSError, TimeoutError) as e:
            raise _core.ParameterError(f"`--scheduler {scheduler}`: no dask scheduler answered ({e})") from None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                           silence_logs=logging.ERROR, env={THREADS_VARIABLE: "1"})
    return Client(cluster), cluster


@dataclass
class SweepRun:
    """What a sweep did: its rows (one per point and repeat), the files it wrote and counts."""

    rows: list[dict]
    files: list[str]
    counts: dict

    def summary(self, out: Path) -> dict:
        plot = next((f for f in self.files if f.endswith(".png")), None)
        return {"out": str(out), **self.counts, "table": "results.csv", "plot": plot, "results": self.rows}


def run(sweep: Sweep, out: str | Path, scheduler: str | None = None, workers: int | None = None, replace: bool = False,
        progress: bool = False) -> SweepRun:
    """Run ``sweep`` into ``out`` on dask (see the module doc)."""
    return run_many([(sweep, Path(out))], scheduler, workers, replace, progress)[0]


def _claim(stack, sweep: Sweep, out: Path, replace: bool) -> None:
    """Take the sweep directory ``out`` (locked for the run; a different sweep there refused)."""
    definition = sweep.definition()
    stored = out / SWEEP_FILE
    try:
        same = stored.exists() and load(stored).identity() == sweep.identity()
    except _core.ParameterError:
        same = False  # a file that no longer loads is a different sweep
    if stored.exists() and not same and not replace:
        raise _core.ParameterError(f"`--out` {out}: holds a different sweep (its {SWEEP_FILE} runs other points): add --replace to replace it whole, "
                                   f"or choose another directory")
    stack.enter_context(RunDirectory(out, replace=replace and not same, resume=same, flag="--out", marker=SWEEP_FILE))
    atomic_write(stored, definition)
    (out / POINTS).mkdir(exist_ok=True)


def run_many(jobs: list[tuple[Sweep, Path]], scheduler: str | None = None, workers: int | None = None, replace: bool = False,
             progress: bool = False) -> list[SweepRun]:
    """Run several sweeps (each into its own directory) as one pool of tasks on one cluster,
    so that no worker waits for a small sweep to end."""
    from contextlib import ExitStack

    from distributed import as_completed

    rows: list[dict[str, dict]] = [{} for _ in jobs]
    with ExitStack() as stack:
        # A scheduler is reached before any directory is taken (one that does not answer
        # leaves nothing behind); a LocalCluster is started after (a refused directory then
        # costs no start-up).
        remote = _client(scheduler, workers) if scheduler else None
        if remote is not None:
            stack.callback(remote[0].close)
        for sweep, out in jobs:
            _claim(stack, sweep, Path(out), replace)
        client, cluster = remote or _client(None, workers)
        bar = None
        try:
            futures = {}
            for j, (sweep, out) in enumerate(jobs):
                for p in sweep.points:
                    target = str((Path(out) / POINTS / p.name).resolve())
                    futures[client.submit(run_point, p.scenario.to_toml(), target, pure=False, key=f"point-{p.name}-{time.time_ns()}")] = (j, p)
            if progress:
                from tqdm import tqdm

                bar = tqdm(total=len(futures), desc="points", unit="run", dynamic_ncols=True)
            for fut in as_completed(futures):
                j, p = futures[fut]
                try:
                    outcome = fut.result()
                except Exception as e:  # noqa: BLE001 - a worker lost: the point failed
                    outcome = {"status": "failed", "error": f"{type(e).__name__}: {e}"}
                rows[j][p.name] = _row(jobs[j][0], p, outcome)
                _write_table(Path(jobs[j][1]), jobs[j][0], rows[j])
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix_str(f"{sum(r['status'] == 'failed' for g in rows for r in g.values())} failed")
        finally:
            if bar is not None:
                bar.close()
            client.close()
            if cluster is not None:
                cluster.close()
        results = []
        for j, (sweep, out) in enumerate(jobs):
            ordered = [rows[j][p.name] for p in sweep.points]
            files = ["results.csv", "results.json"]
            plot = plot_sweep(Path(out), sweep, ordered)
            if plot:
                files.append(plot)
            counts = {"points": len(ordered), "done": sum(r["status"] == "done" for r in ordered),
                      "failed": sum(r["status"] == "failed" for r in ordered), "reused": sum(bool(r.get("reused")) for r in ordered),
                      "resumed": sum(bool(r.get("resumed")) for r in ordered)}
            results.append(SweepRun(rows=ordered, files=files, counts=counts))
    return results


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        elif isinstance(v, (bool, int, float, str)) or v is None:
            out[f"{prefix}{k}"] = v
    return out


def _row(sweep: Sweep, p: Point, outcome: dict) -> dict:
    row = {"point": p.index, "name": p.name, **p.values, "repeat": p.repeat}
    if sweep.options.repeats > 1:
        row[SEED_KEY] = p.scenario.powder.seed
    row.update(status=outcome["status"], error=outcome.get("error", ""), reused=bool(outcome.get("reused")),
               resumed=bool(outcome.get("resumed")), seconds=outcome.get("seconds"))
    summary = outcome.get("summary")
    if isinstance(summary, dict):
        row.update(_flatten(summary))
    return row


def _write_table(out: Path, sweep: Sweep, rows: dict[str, dict]) -> None:
    """results.csv and results.json, rewritten whole (atomically) as each point ends, in grid order."""
    ordered = [rows[p.name] for p in sweep.points if p.name in rows]
    columns: list[str] = []
    for r in ordered:
        columns += [k for k in r if k not in columns]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns)
    w.writeheader()
    for r in ordered:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in columns})
    atomic_write(out / "results.csv", buf.getvalue())
    atomic_write(out / "results.json", to_json(ordered) + "\n")
