"""Build an engine system from numpy arrays and run it.

A :class:`System` owns the particles (free spheres and members of rigid groups), the domain,
the contact model and the clock. ``run`` asks the engine for N steps (the GIL is released) and
returns the recorded observables as numpy arrays; see :meth:`System.run` for the keys.
"""

from __future__ import annotations

import math
import os

import sys
import time
import warnings
from dataclasses import dataclass
from typing import Callable, Iterable, Sequence

import numpy as np

from . import _core
from .config import ContactModel, Material


CHUNK_SECONDS = 0.5
"""Longest wall-clock time of one chunk of a run with ``progress`` or ``on_chunk``, s."""


@dataclass(frozen=True)
class Domain:
    """Axis-aligned box; periodic along the axes flagged in ``periodic`` (minimum image).

    ``lo``/``hi`` (m) are used only along periodic axes; others are unbounded.
    """

    lo: tuple[float, float, float] = (0.0, 0.0, 0.0)
    hi: tuple[float, float, float] = (0.0, 0.0, 0.0)
    periodic: tuple[bool, bool, bool] = (False, False, False)

    def to_dict(self) -> dict:
        return {"lo": list(self.lo), "hi": list(self.hi), "periodic": list(self.periodic)}


def fixed() -> dict:
    """Motion law of a group that does not move."""
    return {"motion": "fixed"}


def constant_velocity(velocity: Sequence[float]) -> dict:
    """Motion law ``d(t) = v t``; ``velocity`` in m/s."""
    return {"motion": "constant_velocity", "velocity": [float(v) for v in velocity]}


def sinusoid(axis: int, amplitude: float, frequency: float, start: float = 0.0) -> dict:
    """Motion law ``d(t) = A sin(2π f (t − start))`` along ``axis`` (0, 1, 2) after ``start``
    (held before); A in m, f in Hz, start in s."""
    return {"motion": "sinusoid", "axis": int(axis), "amplitude": float(amplitude), "frequency": float(frequency), "start": float(start)}


def spring(axis: int, mass: float, stiffness: float, rest: float = 0.0, velocity: float = 0.0, start: float = 0.0) -> dict:
    """A group integrated from its force: a rigid body of ``mass`` (kg) guided along ``axis``
    on a spring of ``stiffness`` (N/m) whose rest position is at displacement ``rest`` (m);
    held until ``start`` (s), then released with ``velocity`` (m/s). Its velocity and the
    structure's energy ½Mv² + ½k(u − rest)² are recorded (``group_velocity``,
    ``structure_energy``)."""
    return {
        "motion": "spring", "axis": int(axis), "mass": float(mass), "stiffness": float(stiffness),
        "rest": float(rest), "velocity": float(velocity), "start": float(start),
    }


def _indices(name: str, a, lowest: int) -> np.ndarray:
    """Whole-number indices (``lowest`` and up), refused naming ``name`` otherwise: 0.9 was
    taken as 0 and a group index of −2 as a free particle."""
    arr = np.asarray(a)
    if arr.dtype.kind not in "iuf":  # not bools, text or objects
        raise _core.ParameterError(f"`{name}` must hold whole numbers, got an array of {arr.dtype}")
    if arr.dtype.kind == "f":
        bad = arr[~np.isfinite(arr) | (arr != np.round(arr))]
        if bad.size:
            raise _core.ParameterError(f"`{name}` must hold whole numbers, got {bad[:1].tolist()}")
    if arr.size and arr.min() < lowest:
        raise _core.ParameterError(f"`{name}` must be >= {lowest}{' (−1: a free particle)' if lowest == -1 else ''}, got {arr.min()}")
    return np.ascontiguousarray(arr, dtype=np.int64)


def _groups(groups) -> list[dict]:
    """The groups' motion laws as dicts, refused naming the entry when one is not a mapping
    (``groups=["fixed"]`` gave "dictionary update sequence element #0 has length 1")."""
    from collections.abc import Mapping

    if groups is None or isinstance(groups, (str, bytes, Mapping)) or not hasattr(groups, "__iter__"):
        raise _core.ParameterError(f"`groups` must be a list of motion laws, got {type(groups).__name__}")
    out = []
    for k, g in enumerate(groups):
        if not isinstance(g, Mapping):
            raise _core.ParameterError(
                f"`groups[{k}]` must be a motion law made by fixed(), constant_velocity(), sinusoid() or spring() "
                f"(a dict), got {g!r}"
            )
        out.append(dict(g))
    return out


def _check_springs(groups, dt) -> None:
    """Refuse a spring group whose velocity-Verlet step is unstable, ω dt ≥ 2 with
    ω = sqrt(k/M): it blew up to NaN without an error (no member) or ran on to inf."""
    for g, group in enumerate(groups):
        if group.get("motion") != "spring":  # every group a dict (`_groups`)
            continue
        m, k = group.get("mass"), group.get("stiffness")
        if isinstance(m, (int, float)) and isinstance(k, (int, float)) and m > 0 and k > 0 and math.isfinite(m * k):
            w = math.sqrt(k / m)
            if w * float(dt) >= 2.0:
                raise _core.ParameterError(
                    f"`groups[{g}]`: the spring's ω·dt = {w * float(dt):.3g} (ω = sqrt(stiffness/mass) = {w:.3g} rad/s) is at least 2, "
                    f"where its integration is unstable: use dt < {2.0 / w:.3g} s (well below, for accuracy) or a softer spring or heavier mass"
                )


class TimeStepWarning(UserWarning):
    """A time step above :data:`RAYLEIGH_FRACTION` of the smallest particle's Rayleigh time."""


RAYLEIGH_FRACTION = 0.1
"""dt above this fraction of the smallest particle's Rayleigh time warns
(:class:`TimeStepWarning`; the studies' checks before a run use the same fraction,
``preflight.RAYLEIGH_FRACTION``)."""


def _warn_if_coarse(dt: float, radii: np.ndarray, material_index: np.ndarray, materials) -> None:
    """Warn when ``dt`` exceeds :data:`RAYLEIGH_FRACTION` of the Rayleigh time
    ``T_R = πR sqrt(ρ/G)/(0.1631ν + 0.8766)`` of the smallest particle of any material: at
    1e-6 s the default spheres pass through each other, and nothing else says so."""
    worst = None
    for m, material in enumerate(materials):
        here = radii[material_index == m]
        if here.size:
            t_r = _core.rayleigh_time(float(here.min()), material.density, material.shear, material.poisson)
            if worst is None or t_r < worst[0]:
                worst = (t_r, float(here.min()), m)
    if worst is not None and math.isfinite(dt) and dt > RAYLEIGH_FRACTION * worst[0]:
        t_r, r, m = worst
        warnings.warn(
            f"dt = {dt:.3g} s is {dt / t_r:.3g} of the Rayleigh time {t_r:.3g} s of the smallest particle (radius {r:.3g} m, "
            f"materials[{m}]); above {RAYLEIGH_FRACTION} of it contacts are not resolved and spheres may pass through each "
            f"other: use dt <= {RAYLEIGH_FRACTION * t_r:.3g} s",
            TimeStepWarning,
            stacklevel=3,
        )


def _vec3s(name: str, a, n: int) -> np.ndarray:
    if a is None:
        return np.zeros((n, 3))
    arr = np.ascontiguousarray(a, dtype=np.float64)
    if arr.shape != (n, 3):
        raise _core.ParameterError(f"`{name}` must have shape ({n}, 3), got {arr.shape}")
    return arr


THREADS_VARIABLE = "POWDERDAMP_THREADS"
"""Environment variable: threads of every system made in this process (default one per core;
a sweep's workers set 1, sweep.py). Results are bit-identical for any thread count."""


class OversubscribedWarning(UserWarning):
    """More threads asked for than this process has cores: a run is several times slower."""


def cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def warn_if_oversubscribed(threads: int) -> None:
    """Warn when ``threads`` exceeds :func:`cores`. A run's helper threads spin between the
    phases of a step (docs/performance-log.md, "First stop: where the time went"); sharing
    cores, they wait for each other's time slices, and the run is several times slower (4
    threads on 2 cores: about 8 times). Results are the same for any thread count, so it is a
    warning, not an error."""
    n = cores()
    if threads > n:
        warnings.warn(
            f"{threads} threads on {n} core(s): the threads would share cores and the run would "
            f"be several times slower (results are the same for any thread count); use at most {n}",
            OversubscribedWarning,
            stacklevel=3,
        )


BASELINE_VARIABLE = "POWDERDAMP_BASELINE"
"""Environment variable: ``1`` runs the step's baseline x86-64 copy and the scalar contact laws
instead of the AVX2 ones (the same bits, slower: a check, not a setting); ``0`` or unset: the
AVX2 copy where the processor has it (docs/decisions.md). Read once per process by the engine."""


def check_baseline_variable() -> None:
    """Refuse a :data:`BASELINE_VARIABLE` other than ``0`` or ``1``: the engine would take any
    other value for ``0`` and run the AVX2 copy, which a user who set it did not ask for."""
    value = os.environ.get(BASELINE_VARIABLE, "").strip()
    if value not in ("", "0", "1"):
        raise _core.ParameterError(f"{BASELINE_VARIABLE} must be 0 or 1 (1: the baseline x86-64 code), got {value!r}")


def _settings_from_environment(inner) -> None:
    """The environment's settings for a new system: the check of :data:`BASELINE_VARIABLE` and
    the threads of :data:`THREADS_VARIABLE`."""
    check_baseline_variable()
    value = os.environ.get(THREADS_VARIABLE, "").strip()
    if value:
        if not value.isdigit() or int(value) < 1:
            raise _core.ParameterError(f"{THREADS_VARIABLE} must be a whole number >= 1, got {value!r}")
        threads = _whole(THREADS_VARIABLE, int(value), 1)  # 1e20 was a bare OverflowError
        warn_if_oversubscribed(threads)
        inner.set_threads(threads)



LARGEST_COUNT = 2**63 - 1
"""Largest whole number the engine takes (steps, rows, threads, indices): beyond it the
conversion raised a bare OverflowError that did not name the argument."""


def _whole(name: str, value, lowest: int | None = None, below: int | None = None) -> int:
    """``value`` as a whole number, refused (ParameterError naming ``name``) when it is not one
    (``run(10.7)`` ran 10 steps), is below ``lowest``, or is not below ``below`` (default: beyond
    :data:`LARGEST_COUNT`)."""
    import numbers

    whole = not isinstance(value, bool) and (
        isinstance(value, numbers.Integral) or (isinstance(value, numbers.Real) and float(value).is_integer()))
    if not whole:
        raise _core.ParameterError(f"`{name}` must be a whole number, got {value!r}")
    value = int(value)
    if lowest is not None and value < lowest:
        raise _core.ParameterError(f"`{name}` must be >= {lowest}, got {value}")
    if below is not None and value >= below:
        if below <= (lowest or 0):
            raise _core.ParameterError(f"`{name}`: there is none to name (the system holds no particles), got {value}")
        raise _core.ParameterError(f"`{name}` must be in {0 if lowest is None else lowest}..{below - 1}, got {value}")
    if abs(value) > LARGEST_COUNT:
        raise _core.ParameterError(f"`{name}` must be at most {LARGEST_COUNT} (2^63 − 1), got {float(value):.3e}")
    return value


def _pair(name: str, pair, n: int, names: tuple[str, str] | None = None) -> tuple[int, int]:
    """Two distinct particle indices in ``0..n``, refused naming ``name`` otherwise (its
    entries ``name[0]`` and ``name[1]``, or ``names``); a probe ``(0, 1.5)`` was the pair
    (0, 1), and a negative index a bare OverflowError."""
    try:
        i, j = pair
    except (TypeError, ValueError):
        raise _core.ParameterError(f"`{name}` must be a pair of particle indices (i, j), got {pair!r}") from None
    ni, nj = names or (f"{name}[0]", f"{name}[1]")
    i, j = _whole(ni, i, 0, n), _whole(nj, j, 0, n)
    if i == j:
        raise _core.ParameterError(f"`{name}` must be two particles, got {i} twice")
    return i, j


def _of_type(name: str, value, cls):
    """``value`` if it is a ``cls``, else a ParameterError naming ``name`` (a plain dict gave
    "'dict' object has no attribute 'to_dict'")."""
    if not isinstance(value, cls):
        raise _core.ParameterError(f"`{name}` must be a powderdamp.{cls.__name__}, got {type(value).__name__} "
                                   f"(e.g. {cls.__name__}(**{{...}}))")
    return value


class System:
    """A particle system. All quantities SI.

    Parameters
    ----------
    positions : (N, 3) m.   radii : (N,) m.
    velocities, omegas : (N, 3) m/s and rad/s (default 0).
    material_index : (N,) index into ``materials`` (default 0).
    group_index : (N,) index into ``groups`` or -1 for a free particle (default all free).
    materials : list of :class:`Material`.
    groups : list of motion laws (:func:`fixed`, :func:`constant_velocity`, :func:`sinusoid`,
        :func:`spring`).
    domain : :class:`Domain` (default: open space).
    model : :class:`ContactModel`.
    dt : time step, s (default 2e-9, the paper's).
    gravity : m/s^2 on free particles (default none).
    skin : Verlet skin of the neighbour list, m (default ``_core.DEFAULT_SKIN`` = 0.03 x smallest radius).
    warn_time_step : warn (:class:`TimeStepWarning`) when dt exceeds ``RAYLEIGH_FRACTION`` of
        the smallest particle's Rayleigh time (default True; the studies, which check dt
        before the run, pass False unless the packing drew a sphere below the radius checked).
    """

    def __init__(
        self,
        positions,
        radii,
        *,
        velocities=None,
        omegas=None,
        material_index=None,
        group_index=None,
        materials: Sequence[Material] = (Material(),),
        groups: Sequence[dict] = (),
        domain: Domain = Domain(),
        model: ContactModel = ContactModel(),
        dt: float = 2e-9,
        gravity: Sequence[float] = (0.0, 0.0, 0.0),
        skin: float | None = None,
        warn_time_step: bool = True,
    ):
        pos = np.ascontiguousarray(positions, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] != 3:
            raise _core.ParameterError(f"`positions` must have shape (N, 3), got {pos.shape}")
        n = pos.shape[0]
        rad = np.ascontiguousarray(radii, dtype=np.float64).reshape(-1)
        if rad.shape != (n,):
            raise _core.ParameterError(f"`radii` must have shape ({n},), got {rad.shape}")
        mat = np.zeros(n, dtype=np.int64) if material_index is None else _indices("material_index", material_index, 0)
        grp = np.full(n, -1, dtype=np.int64) if group_index is None else _indices("group_index", group_index, -1)
        groups = _groups(groups)
        _check_springs(groups, dt)
        self.materials = [_of_type(f"materials[{k}]", m, Material) for k, m in enumerate(materials)]
        self.model = _of_type("model", model, ContactModel)
        self.domain = _of_type("domain", domain, Domain)
        self._inner = _core.System(
            pos,
            rad,
            _vec3s("velocities", velocities, n),
            _vec3s("omegas", omegas, n),
            mat,
            grp,
            [m.to_dict() for m in self.materials],
            groups,
            domain.to_dict(),
            model.to_dict(),
            float(dt),
            [float(g) for g in gravity],
            None if skin is None else float(skin),
        )
        _settings_from_environment(self._inner)
        if warn_time_step:
            _warn_if_coarse(float(dt), rad, mat, self.materials)

    # -- checkpoints -----------------------------------------------------------------------
    def to_bytes(self) -> bytes:
        """The whole state (particles, groups and their motion, every pair's history, the
        forces of the last step, the ledger, the open recording bin, the clock), from which a
        run continues bit for bit (:meth:`from_bytes`)."""
        return self._inner.to_bytes()

    @classmethod
    def from_bytes(cls, data: bytes, materials=(), model=None, domain=None) -> "System":
        """A system from :meth:`to_bytes` (``materials``, ``model`` and ``domain`` are the
        Python descriptions kept beside the engine's state)."""
        s = cls.__new__(cls)
        s._inner = _core.System.from_bytes(bytes(data))
        _settings_from_environment(s._inner)
        s.materials = list(materials) or [Material()]
        s.model = model or ContactModel()
        s.domain = domain or Domain()
        return s

    def __getstate__(self) -> dict:
        return {"state": self.to_bytes(), "materials": self.materials, "model": self.model, "domain": self.domain}

    def __setstate__(self, d: dict) -> None:
        self._inner = _core.System.from_bytes(d["state"])
        _settings_from_environment(self._inner)
        self.materials, self.model, self.domain = d["materials"], d["model"], d["domain"]

    # -- state ---------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time, s."""
        return self._inner.time

    @property
    def steps(self) -> int:
        return self._inner.steps

    @property
    def dt(self) -> float:
        return self._inner.dt

    @property
    def n_particles(self) -> int:
        return self._inner.n_particles

    @property
    def n_pairs(self) -> int:
        """Candidate pairs in the neighbour list."""
        return self._inner.n_pairs

    @property
    def neighbour_builds(self) -> int:
        """Neighbour-list builds since this system was made (restored: since it was first made)."""
        return self._inner.neighbour_builds

    @property
    def reorders(self) -> int:
        """Re-sorts of the particles' storage order (at neighbour builds, once a long run has
        mixed them; docs/performance-log.md, "Seventh stop") since this system was made or
        restored. Indices in and out are always input indices."""
        return self._inner.reorders

    @property
    def reach(self) -> float:
        """Largest gap at which any pair interacts (JKR neck, Hamaker range), m."""
        return self._inner.reach

    def positions(self) -> np.ndarray:
        return self._inner.positions()

    def velocities(self) -> np.ndarray:
        return self._inner.velocities()

    def omegas(self) -> np.ndarray:
        return self._inner.omegas()

    def radii(self) -> np.ndarray:
        return self._inner.radii()

    def masses(self) -> np.ndarray:
        return self._inner.masses()

    def forces(self) -> np.ndarray:
        """Total force on each particle now, N."""
        return self._inner.forces()

    def contacts(self) -> dict:
        """The contacts now: ``i``, ``j`` (particle indices, i < j), ``normal_force`` (N,
        positive repulsive) and ``tangential_force`` (N, magnitude)."""
        i, j, p, t = self._inner.contacts()
        return {"i": i, "j": j, "normal_force": p, "tangential_force": t}

    def torques(self) -> np.ndarray:
        return self._inner.torques()

    def ledger(self) -> dict:
        """The energy ledger now, J (cumulative since the start, and the residual)."""
        return self._inner.ledger()

    def take_worst_overlap(self) -> tuple[float, int, int, int]:
        """The largest contact overlap since the last call (a fraction of the smaller radius),
        its pair (i, j) and the step it happened at; then forget it (the run guards use it)."""
        return self._inner.take_worst_overlap()

    def pair_constants(self, i: int, j: int) -> dict:
        """R*, m*, E*, G*, Γa, Γr, μ, Pc and α_f of both branches for the pair (i, j)."""
        i, j = _pair("i` and `j", (i, j), self.n_particles, names=("i", "j"))
        return self._inner.pair_constants(i, j)

    def sample(self, probes: Iterable[tuple[int, int]] = ()) -> dict:
        """One row of observables for the current state (arrays of length 1)."""
        return self._inner.sample(self._probes(probes))

    def _probes(self, probes: Iterable[tuple[int, int]]) -> list[tuple[int, int]]:
        return [_pair(f"probes[{k}]", p, self.n_particles) for k, p in enumerate(probes)]

    @property
    def threads(self) -> int:
        """Threads a run uses (default one per core; a system of fewer than 256 particles and
        pairs runs on one). Results are bit-identical for any thread count."""
        return self._inner.threads

    def set_threads(self, threads: int | None) -> None:
        """Run on ``threads`` threads from now on (``None``: one per core). While a run is in
        progress its helper threads spin between the phases of a step
        (docs/performance-log.md, "First stop: where the time went"); more threads than cores
        warn (:class:`OversubscribedWarning`): they would make the run several times slower."""
        if threads is not None:
            try:
                threads = _whole("threads", threads, 1)
            except _core.ParameterError as e:
                raise _core.ParameterError(f"{e} (or None: one per core)") from None
            warn_if_oversubscribed(threads)
        self._inner.set_threads(threads)

    # -- running -------------------------------------------------------------------------
    def run(
        self,
        n_steps: int,
        record_every: int = 1,
        probes: Iterable[tuple[int, int]] = (),
        progress: bool = False,
        on_chunk: Callable[[dict], None] | None = None,
    ) -> dict:
        """Run ``n_steps`` steps, recording a row whenever the total step count is a multiple
        of ``record_every`` (consecutive runs record the rows of one long run).

        Returns a dict of numpy arrays with one entry per row: ``step``, ``time`` (s);
        energies in J: ``kinetic_translational``, ``kinetic_rotational``, ``stored_normal``,
        ``stored_hamaker``, ``stored_tangential``, cumulative ``work_external``,
        ``dissipated_hysteresis``, ``dissipated_formation``, ``dissipated_rupture``, ``dissipated_friction``,
        ``dissipated_damping`` and ``energy_residual``; ``n_contacts``, ``n_contacts_free``;
        bin means over the last ``record_every`` steps of ``group_force`` and ``group_torque``
        (rows, groups, 3; N and N m) and of the contact ``virial`` Σ d⊗f (rows, 3, 3; N m);
        ``group_displacement`` and ``group_velocity`` (rows, groups, 3; m and m/s);
        ``structure_energy`` of groups on springs (rows, groups; J); ``kinetic_tensor`` Σ m v⊗v (rows, 3, 3;
        J); probe histories ``probe_alpha`` (m), ``probe_normal_force`` (N, positive
        repulsive), ``probe_tangential_force`` (N), ``probe_contact_radius`` (m),
        ``probe_in_contact`` (0/1), each (rows, probes).

        With ``progress`` a progress bar goes to standard error; with ``on_chunk`` the run is
        split into chunks (about 100 of whole rows, each at most ``CHUNK_SECONDS`` of wall clock;
        where a row takes longer, chunks of part of a row, whose record holds no row) and the
        callable receives each chunk's rows as they come (to save partial results of long
        runs, check guards, answer interruptions); a string it returns is shown beside the
        progress bar (the live value of the main observable). Neither changes the result.
        """
        n_steps = _whole("n_steps", n_steps, 0)
        record_every = _whole("record_every", record_every, 1)
        probes = self._probes(probes)
        if n_steps == 0 or (not progress and on_chunk is None):
            return self._inner.run(n_steps, record_every, probes)
        from tqdm import tqdm

        # About 100 chunks, each at most CHUNK_SECONDS of wall clock (so that an interruption
        # is answered within about that), of whole rows where a row takes less; a row that
        # takes longer is run in parts (the open bin carries over: a chunk of no row, whose
        # record is empty; a bin of 2e6 steps made Ctrl-C wait a minute). The chunking never
        # changes a result.
        most = max(1, n_steps // 100)
        per_chunk = min(record_every, 1000)
        parts = []
        done = 0
        with tqdm(total=n_steps, unit="step", file=sys.stderr, leave=False, mininterval=0.5, disable=not progress) as bar:
            while done < n_steps:
                k = min(per_chunk, n_steps - done)
                t0 = time.perf_counter()
                parts.append(self._inner.run(k, record_every, probes))
                elapsed = time.perf_counter() - t0
                fit = int(k * CHUNK_SECONDS / max(elapsed, 1e-6))
                if fit >= record_every:  # a row takes less than CHUNK_SECONDS: whole rows, at least one
                    rows = min(max(most, record_every), 4 * per_chunk, fit) // record_every
                    per_chunk = max(1, rows) * record_every
                else:  # what fits of a row (the chunks need not end on the rows: rows go by step count)
                    per_chunk = max(1, min(4 * per_chunk, fit))
                done += k
                bar.update(k)
                if on_chunk is not None:
                    status = on_chunk(parts[-1])
                    if isinstance(status, str):
                        bar.set_postfix_str(status, refresh=False)
        return concat_records(parts)


MECHANISMS: tuple[str, ...] = tuple(_core.loss_mechanisms())
"""Dissipation mechanisms of the energy ledger, as the engine names them (docs/ledger.md)."""


def dissipation(ledger: dict) -> dict:
    """Energy dissipated by mechanism (J), with their ``total``, from a ledger or record row."""
    d = {m: float(ledger[f"dissipated_{m}"]) for m in MECHANISMS}
    d["total"] = sum(d.values())
    return d


def concat_records(parts: list[dict]) -> dict:
    """Concatenate records of consecutive runs row-wise."""
    if not parts:
        raise ValueError("no records to concatenate")
    return {k: np.concatenate([p[k] for p in parts], axis=0) for k in parts[0]}
