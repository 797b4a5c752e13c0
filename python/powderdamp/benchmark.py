"""The reference benchmark: the settled shear-cell packing ``shear_cell_832.csv``, shipped in
the package (``powderdamp/data``).

Reference case (docs/performance.md): 672 free spheres between two 20 x 4 particle walls
(832 particles), phi = 0.488; default material, top wall at 0.1 m/s along x, dt = 2 ns,
starting without contact history. Two models:

- ``one-gamma``: Gamma_a = Gamma_r = 0.32 J/m^2 (plain JKR), Thornton-Yin friction mu = 0.3;
- ``default``: the default material (Gamma_r = 3.2 J/m^2) and the default contact model.

``run_benchmark`` times the engine's own loop (``System.run``, GIL released, 20 recorded
rows per run) and reports the time per step, its split by phase and the
contacts per step.
"""

from __future__ import annotations

import math
import re
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import _core
from .config import ContactModel, Material
from .system import Domain, System, constant_velocity, fixed

MODELS = ("one-gamma", "default", "pinned")
"""Names of the benchmark models (``--model``)."""

WALL_SPEED = 0.1
"""Speed of the top wall along x, m/s."""

DT = 2e-9
"""Time step, s."""

PACKING_NAME = "shear_cell_832.csv"
_GROUPS = {"wall_bottom": 0, "wall_top": 1, "free": -1}


def default_packing() -> Path | None:
    """The reference packing: the package's copy (``powderdamp/data``, in every install), else
    ``../shared/bench`` beside a checkout; None if neither is there."""
    here = Path(__file__).resolve().parent
    for p in (here / "data" / PACKING_NAME, here.parents[1].parent / "shared" / "bench" / PACKING_NAME):
        if p.is_file():
            return p
    return None


@dataclass
class PackingFile:
    """A packing read from CSV: particles (SI) and the periodic box of its header."""

    positions: np.ndarray
    velocities: np.ndarray
    omegas: np.ndarray
    radii: np.ndarray
    group_index: np.ndarray
    domain: Domain


def _box(header: str, path: Path) -> Domain:
    lo, hi, periodic = [0.0] * 3, [0.0] * 3, [False] * 3
    for k, axis in enumerate("xyz"):
        m = re.search(rf"\b{axis} in \[\s*([^,\]]+),\s*([^\]]+)\]\s*(periodic)?", header)
        if m:
            lo[k], hi[k] = float(m.group(1)), float(m.group(2))
            periodic[k] = m.group(3) is not None
    if not any(periodic):
        raise ValueError(f"{path}: the header gives no periodic axis ('x in [lo, hi] periodic')")
    return Domain(lo=tuple(lo), hi=tuple(hi), periodic=tuple(periodic))


def read_packing(path: str | Path) -> PackingFile:
    """Read a packing CSV: ``#`` header lines (with the box), then columns ``id, group,
    radius, density, x, y, z, vx, vy, vz, wx, wy, wz``; groups ``wall_bottom`` (fixed),
    ``wall_top`` (moving) and ``free``."""
    path = Path(path)
    text = path.read_text()
    header = "\n".join(ln for ln in text.splitlines() if ln.startswith("#"))
    rows = [ln for ln in text.splitlines() if ln and not ln.startswith("#")]
    if not rows:
        raise ValueError(f"{path}: no column row (a packing file has '#' header lines, then the column names)")
    names = rows[0].split(",")
    need = ("group", "radius", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz")
    missing = [c for c in need if c not in names]
    if missing:
        raise ValueError(f"{path}: missing columns {', '.join(missing)}")
    cells = [r.split(",") for r in rows[1:]]
    if not cells:
        raise ValueError(f"{path}: no particle rows after the column row")
    for k, r in enumerate(cells):
        if len(r) != len(names):
            raise ValueError(f"{path}: particle row {k + 1} has {len(r)} cells, the column row {len(names)}")
    col = {n: k for k, n in enumerate(names)}
    try:
        group = np.array([_GROUPS[r[col["group"]]] for r in cells], dtype=np.int64)
    except KeyError as e:
        raise ValueError(f"{path}: unknown group {e} (expected one of {', '.join(_GROUPS)})") from None

    def num(*c: str) -> np.ndarray:
        out = np.empty((len(cells), len(c)))
        for k, r in enumerate(cells):
            for m, n in enumerate(c):
                try:
                    out[k, m] = float(r[col[n]])
                except ValueError:
                    raise ValueError(f"{path}: particle row {k + 1}, column {n}: {r[col[n]]!r} is not a number") from None
        return out

    packing = PackingFile(
        positions=num("x", "y", "z"),
        velocities=num("vx", "vy", "vz"),
        omegas=num("wx", "wy", "wz"),
        radii=num("radius")[:, 0],
        group_index=group,
        domain=_box(header, path),
    )
    _check_placed(packing, path)
    return packing


def _check_placed(p: PackingFile, path: Path) -> None:
    """Refuse, naming the row, a radius that is not a positive number, a position that is not a
    number, a particle outside the box along a periodic axis, and a free particle outside the
    walls' span along the bounded one."""
    for k, r in enumerate(p.radii):
        if not (np.isfinite(r) and r > 0):
            raise ValueError(f"{path}: particle row {k + 1}: radius {r} must be a number > 0 m")
    for k, x in enumerate(p.positions):
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{path}: particle row {k + 1}: position {list(x)} is not three numbers")
    d = p.domain
    walls = p.positions[p.group_index >= 0]
    for a, axis in enumerate("xyz"):
        if d.periodic[a]:
            lo, hi, what = d.lo[a], d.hi[a], "the periodic box"
        elif len(walls):
            lo, hi, what = walls[:, a].min(), walls[:, a].max(), "the walls"
        else:
            continue
        for k in np.flatnonzero((p.positions[:, a] < lo) | (p.positions[:, a] > hi)):
            if d.periodic[a] or p.group_index[k] < 0:
                raise ValueError(f"{path}: particle row {k + 1} lies at {axis} = {p.positions[k, a]:.6g} m, outside "
                                 f"{what} ({axis} in [{lo:.6g}, {hi:.6g}] m)")


def material_and_model(model: str) -> tuple[Material, ContactModel]:
    """The benchmark's material and contact model for ``one-gamma``, ``default`` or ``pinned``
    (the default material with pinned hysteresis, the mode docs/decisions.md recommends for
    design)."""
    if model == "one-gamma":
        return Material(gamma_a=0.32, gamma_r=0.32, friction=0.3), ContactModel()
    if model == "default":
        return Material(), ContactModel()
    if model == "pinned":
        return Material(), ContactModel(hysteresis="pinned")
    raise _core.ParameterError(f"`--model` must be one of {', '.join(MODELS)}, got '{model}'")


def generated_packing(seed: int = 0) -> PackingFile:
    """An unsettled equivalent of the reference packing (same walls, gap and phi), for
    machines without the file."""
    from .studies.sections import PowderOptions
    from .studies.shear import CellOptions, ShearScenario, build_system

    s = ShearScenario(cell=CellOptions(gap=4.67e-4), powder=PowderOptions(solid_fraction=0.488, seed=seed))
    system, cell, _, packing = build_system(s)
    return PackingFile(
        positions=system.positions(),
        velocities=np.zeros((system.n_particles, 3)),
        omegas=np.zeros((system.n_particles, 3)),
        radii=system.radii(),
        group_index=np.concatenate([cell.wall_group, np.full(len(packing.radii), -1)]),
        domain=system.domain,
    )


def build(
    packing: PackingFile,
    model: str = "one-gamma",
    materials: list[Material] | None = None,
    material_index: np.ndarray | None = None,
) -> System:
    """The benchmark system on ``packing``: fresh contacts, bottom wall fixed, top wall moving;
    ``model``'s material and contact model, or its contact model with ``materials`` given to
    the particles by ``material_index`` (as :class:`System` takes them)."""
    material, contact = material_and_model(model)
    return System(
        packing.positions,
        packing.radii,
        velocities=packing.velocities,
        omegas=packing.omegas,
        group_index=packing.group_index,
        groups=[fixed(), constant_velocity([WALL_SPEED, 0.0, 0.0])],
        domain=packing.domain,
        materials=[material] if materials is None else materials,
        material_index=material_index,
        model=contact,
        dt=DT,
    )


@dataclass
class BenchResult:
    """Medians over the repeats, whose phases are not timed; ``split`` is the fraction of the
    step time in each phase, and ``thread_us_per_step`` the µs a step each thread worked in each
    parallel phase (``pair_forces``, ``accumulation``), both from one more run with its phases
    timed, of ``timed_us_per_step`` µs a step, against the phase's own time
    ``split[phase] * timed_us_per_step``, which includes the wait for the slowest thread;
    ``processor_capacity`` (more than one thread) the work ``threads`` threads at once did
    against one alone in a loop of multiply-adds just before and just after the runs
    (``before``, ``after``): near ``threads`` where the processors are cores of their own, near
    1 where they share one core's arithmetic units and no thread count can run the step much
    faster (docs/performance-log.md, "Twenty-second stop"); None on one thread.
    ``processor_round_trip`` (more than one thread) the seconds a cache line took from one
    thread to another and back, just before and just after the runs (``before``, ``after``;
    None where no trip completed): about 1e-7 s between neighbouring cores, several times
    that where the host placed the processors far apart, which slows the step on several
    threads (docs/performance-log.md, "Twenty-third stop"); None on one thread."""

    us_per_step: float
    particle_steps_per_second: float
    contacts_per_step: float
    ns_per_contact: float
    threads: int
    model: str
    split: dict
    steps: int
    repeats: int
    particles: int
    packing: str
    us_per_step_runs: list
    warm_up_time: float = 0.0
    warm_up_steps: int = 0
    thread_us_per_step: dict = field(default_factory=dict)
    timed_us_per_step: float | None = None
    step_code: str = ""
    processor_capacity: dict | None = None
    processor_round_trip: dict | None = None

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def run_benchmark(
    packing: PackingFile,
    label: str,
    steps: int = 20000,
    threads: int = 1,
    model: str = "one-gamma",
    repeats: int = 3,
    warm_up_time: float = 0.0,
    phases: bool = True,
) -> BenchResult:
    """Time ``repeats`` runs of ``steps`` steps, each from the packing with no contact history,
    or, with ``warm_up_time`` (s) > 0, each from the state after shearing the packing that long
    (once, untimed): the contact network of a long run rather than the reference window's.
    With ``phases``, one more run with its phases timed gives the split and each thread's work
    (without: ``split`` and ``thread_us_per_step`` empty, ``timed_us_per_step`` None)."""
    if steps < 1:
        raise _core.ParameterError(f"`--steps` must be >= 1, got {steps}")
    if threads < 1:
        raise _core.ParameterError(f"`--threads` must be >= 1, got {threads}")
    if repeats < 1:
        raise _core.ParameterError(f"`--repeats` must be >= 1, got {repeats}")
    if not (math.isfinite(warm_up_time) and warm_up_time >= 0.0):
        raise _core.ParameterError(f"`--warm-up-time` must be a finite time >= 0 s, got {warm_up_time}")
    warm_up_steps = round(warm_up_time / DT)
    warmed = None
    if warm_up_steps > 0:
        warmed = build(packing, model)
        warmed.set_threads(threads)
        warmed.run(warm_up_steps, record_every=warm_up_steps)
    capacity = {"before": _core.processor_capacity(threads)} if threads > 1 else None
    trip = {"before": _core.processor_round_trip()} if threads > 1 else None

    def one_run(timing: bool) -> tuple[System, float, dict]:
        """A run from the start state, its phases timed where ``timing``: the system, s a
        step, the record."""
        if warmed is None:
            s = build(packing, model)
        else:
            s = System.from_bytes(warmed.to_bytes(), warmed.materials, warmed.model, warmed.domain)
        s.set_threads(threads)
        s._inner.set_timing(timing)
        t0 = time.perf_counter()
        rec = s.run(steps, record_every=max(1, steps // 20))
        return s, (time.perf_counter() - t0) / steps, rec

    per_step, contacts = [], []
    for _ in range(repeats):
        _, wall, rec = one_run(False)
        contacts.append(float(np.mean(rec["n_contacts"])))  # sampled 20 times over the run
        per_step.append(wall)
    # The split and each thread's work from one more run with its phases timed, apart from the
    # repeats: reading the clocks costs about 0.3 µs a step on one thread (docs/performance-log.md,
    # "Twenty-eighth stop"), which a run that is not timed does not pay.
    split, worked, timed_us = {}, {}, None
    if phases:
        s, timed_wall, _ = one_run(True)
        times = s._inner.phase_times()
        total = sum(times.values())
        split = {k: v / total for k, v in times.items()}
        worked = {k: [t / steps * 1e6 for t in ts] for k, ts in s._inner.thread_times().items()}
        timed_us = timed_wall * 1e6
    if capacity is not None and trip is not None:
        capacity["after"] = _core.processor_capacity(threads)
        trip["after"] = _core.processor_round_trip()
    us = statistics.median(per_step) * 1e6
    c = statistics.median(contacts)
    return BenchResult(
        us_per_step=us,
        particle_steps_per_second=packing.positions.shape[0] / (us * 1e-6),
        contacts_per_step=c,
        ns_per_contact=us * 1e3 / max(c, 1.0),
        threads=threads,
        model=model,
        split=split,
        steps=steps,
        repeats=repeats,
        particles=int(packing.positions.shape[0]),
        packing=label,
        us_per_step_runs=[p * 1e6 for p in per_step],
        warm_up_time=float(warm_up_time),
        warm_up_steps=int(warm_up_steps),
        thread_us_per_step=worked,
        timed_us_per_step=timed_us,
        step_code=_core.step_code(),
        processor_capacity=capacity,
        processor_round_trip=trip,
    )


SHARED_CAPACITY = 0.75
"""A ``processor_capacity`` below this fraction of the thread count: the processors share
arithmetic units (the benchmark then warns that its thread figures are the host's)."""


def capacity_shared(capacity: dict | None, threads: int) -> bool:
    """Whether ``threads`` threads shared arithmetic units before or after a run: a
    ``processor_capacity`` measure (``before``, ``after``) under :data:`SHARED_CAPACITY` times
    the thread count."""
    if capacity is None:
        return False
    return min(capacity["before"], capacity["after"]) < SHARED_CAPACITY * threads


def capacity_warning(capacity: dict | None, threads: int) -> str | None:
    """The warning for a run whose threads shared arithmetic units, else None."""
    if not capacity_shared(capacity, threads):
        return None
    return (f"warning: the {threads} threads shared arithmetic units (under {SHARED_CAPACITY:g} x {threads} the work of one "
            "in a multiply-add loop): more threads cannot run the step much faster here, so the thread figures are the "
            "host's (docs/performance-log.md, Twenty-second stop)")


FAR_ROUND_TRIP = 250e-9
"""A ``processor_round_trip`` above this (s): the host placed the processors far apart
(neighbouring cores pass a cache line there and back in about 1e-7 s), and the benchmark warns
that its thread figures are the host's."""


def round_trip_far(trip: dict | None) -> bool:
    """Whether a ``processor_round_trip`` measure (``before``, ``after``) took longer than
    :data:`FAR_ROUND_TRIP`, or completed no trip, before or after a run."""
    if trip is None:
        return False
    return any(t is None or t > FAR_ROUND_TRIP for t in (trip["before"], trip["after"]))


def thread_warnings(capacity: dict | None, trip: dict | None, threads: int) -> list[str]:
    """The warnings for a run on ``threads`` threads whose processors shared arithmetic units
    or were far apart (each says the thread figures are the host's)."""
    out = [w for w in [capacity_warning(capacity, threads)] if w is not None]
    if round_trip_far(trip):
        took = ", ".join(_round_trip_words(trip))
        out.append(f"warning: a cache line took over {FAR_ROUND_TRIP * 1e9:.0f} ns from one thread to another and back "
                   f"(before, after the runs: {took}): the host placed the processors far apart (or the threads took "
                   "turns on one), which slows the step on several threads, so the thread figures are the host's "
                   "(docs/performance-log.md, Twenty-third stop)")
    return out


def _round_trip_words(trip: dict) -> list[str]:
    """The ``before`` and ``after`` of a ``processor_round_trip`` measure, in ns or "none completed"."""
    return ["none completed" if t is None else f"{t * 1e9:.0f} ns" for t in (trip["before"], trip["after"])]


def round_trip_text(trip: dict) -> str:
    """A ``processor_round_trip`` measure in words."""
    before, after = _round_trip_words(trip)
    return f"a cache line from one thread to another and back took {before} before the runs, {after} after"
