"""The single-collision study (the paper's Fig. 1).

Two identical spheres of one material approach at relative speed V, at an angle θ from the
line of centres (normal component V cos θ, tangential V sin θ), starting just beyond the reach
of any interaction. The run ends when the pair has separated beyond that reach, or is declared
stuck when it has stayed in contact for ``STICK_CONTACT_TIMES`` Hertz contact times.

Reported (SI): ``stuck``; ``touched`` (whether the spheres came into contact at all: a
grazing pass may only feel the Hamaker pull); ``restitution`` e = −v_n'/v_n of the centres'
relative normal velocity (0 when stuck, None when they never touched);
``tangential_restitution`` = v_t'/v_t of the centres' relative tangential velocity, signed
(negative if it reversed; None for a head-on impact or without contact); ``rebound_spin`` |ω|
of one sphere after the impact, rad/s; ``max_approach`` α_max (the largest approach in contact,
or the closest approach, negative, without), m; ``contact_duration``, s (both followed at every
step, whatever ``record_every``); ``dissipated`` by
mechanism, J; ``energy_residual``, the ledger residual relative to the initial kinetic energy.
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
from dataclasses import dataclass, field
from typing import Literal

from pydantic import field_validator

import numpy as np

from .. import _core
from ..config import ContactModel, Material
from ..geometry import sphere_pair
from ..preflight import Characteristic, run_checks
from ..options import Scenario, Section, option, validate
from ..outputs import write_csv
from ..runloop import Interrupted, stop_signals
from ..system import MECHANISMS, System, concat_records, dissipation
from .base import RunContext, Study, StudyResult
from .sections import MIN_RADIUS, TrajectoryOptions


class CollisionOptions(Section):
    """The impact (section ``[collision]``)."""

    velocity: float = option(0.22, "m/s", gt=0)
    """Relative approach speed V of the two spheres."""
    velocities: list[float] | None = option(None, "m/s")
    """Several speeds V1, V2, …: one run each, and a plot of restitution against speed
    (replaces velocity)."""
    angle: float = option(0.0, "degrees", ge=0, lt=90)
    """Impact angle from the line of centres (normal component V cos θ, tangential V sin θ)."""
    radius: float = option(40e-6, "m", ge=MIN_RADIUS)
    """Radius of each sphere."""

    @field_validator("velocities")
    @classmethod
    def _speeds(cls, v):
        if v is not None:
            if not v:
                raise ValueError("give at least one speed")
            bad = [x for x in v if not (math.isfinite(x) and x > 0)]
            if bad:
                raise ValueError(f"every speed must be a finite number > 0 m/s, got {bad[0]}")
            seen = {}
            for x in v:  # each speed's files are named by it (`V{speed:g}/`, `history_V{speed:g}.csv`)
                if f"{x:g}" in seen:
                    raise ValueError(f"speeds {seen[f'{x:g}']} and {x} would write the same files (V{x:g}): "
                                     f"give each speed once, differing within its first 6 digits")
                seen[f"{x:g}"] = x
        return v

    def speeds(self) -> list[float]:
        return list(self.velocities) if self.velocities else [self.velocity]


class CollisionRunOptions(Section):
    """Time stepping of the collision (section ``[run]``)."""

    dt: float = option(2e-9, "s", gt=0)
    """Time step."""
    record_every: int = option(1, "steps", ge=1)
    """Steps per recorded row of the contact history."""


class CollisionScenario(Scenario):
    """A single collision: ``study = "collision"``."""

    study: Literal["collision"] = "collision"
    """The study."""
    collision: CollisionOptions = CollisionOptions()
    material: Material = Material()
    contact: ContactModel = ContactModel()
    run: CollisionRunOptions = CollisionRunOptions()
    output: TrajectoryOptions = TrajectoryOptions()


_DEFAULT = CollisionScenario()

STICK_CONTACT_TIMES = 30.0
"""A pair still in contact after this many Hertz contact times is stuck."""
MAX_STEPS = 20_000_000
"""Hard cap on the steps of one collision, so that no input can hang the study."""
NET_GAIN_TOLERANCE = 1e-6
"""A collision may not end with more energy than it started with by more than this fraction of
the larger of the impact energy and Pc·α_f (round-off and the integration error stay far below)."""
MAX_ROWS = 200_000
"""Most rows of contact history kept: beyond, the history is thinned by two (and recorded half
as often), so memory is bounded whatever the run length."""


@dataclass
class CollisionResult:
    velocity: float
    angle: float
    stuck: bool
    touched: bool
    restitution: float | None
    tangential_restitution: float | None
    rebound_spin: float
    max_approach: float
    contact_duration: float
    dissipated: dict
    energy_residual: float
    pull_off_force: float
    alpha_f: float
    constants: dict = field(repr=False, default_factory=dict)
    history: dict = field(repr=False, default_factory=dict)
    ledger: dict = field(repr=False, default_factory=dict)

    def summary(self) -> dict:
        """The machine-readable result (stable keys, SI units)."""
        return {
            "velocity": self.velocity,
            "angle": self.angle,
            "stuck": self.stuck,
            "touched": self.touched,
            "restitution": self.restitution,
            "tangential_restitution": self.tangential_restitution,
            "rebound_spin": self.rebound_spin,
            "max_approach": self.max_approach,
            "contact_duration": self.contact_duration,
            "dissipated": self.dissipated,
            "energy_residual": self.energy_residual,
            "pull_off_force": self.pull_off_force,
            "alpha_f": self.alpha_f,
        }


def hertz_contact_time(v: float, m_star: float, r_star: float, e_star: float) -> float:
    """Duration of a head-on Hertz impact at normal speed v, s (the engine's formula)."""
    return _core.hertz_contact_time(v, m_star, r_star, e_star)


def _real(x) -> bool:
    """A real number (numpy's included), not a bool."""
    import numbers

    return isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_))


def _pair(radius, gap, vn, vt, material, model, dt):
    positions, velocities = sphere_pair(radius, gap, vn, vt)
    return System(positions, [radius, radius], velocities=velocities, materials=[material], model=model, dt=dt,
                  warn_time_step=False)


def _start(radius, vn, vt, material, model, dt):
    """A pair far apart (whose constants a collision reads) and the gap a collision starts
    at: just out of reach, two steps of approach more."""
    probe = _pair(radius, 4.0 * radius, vn, vt, material, model, dt)
    return probe, 1.01 * probe.reach + 2.0 * vn * dt + 1e-12


def _refuse_too_slow(what: str, velocity: float, vn: float, gap0: float, dt: float, dt_key: str) -> None:
    """Refuse a normal speed ``vn`` at which the spheres would take more than MAX_STEPS to
    close the start gap ``gap0`` (``what`` names the speed's key, ``dt_key`` the step's)."""
    if gap0 / (vn * dt) > MAX_STEPS:
        raise _core.ParameterError(
            f"{what} = {velocity} m/s is too slow: the spheres would need {gap0 / (vn * dt):.3g} steps to meet "
            f"(at most {MAX_STEPS}); use a normal speed of at least {gap0 / (MAX_STEPS * dt):.3g} m/s or a larger {dt_key}"
        )


def collide(
    velocity: float = _DEFAULT.collision.velocity,
    angle: float = _DEFAULT.collision.angle,
    gamma_a: float | None = None,
    gamma_r: float | None = None,
    hysteresis: str | None = None,
    separation: str | None = None,
    dt: float = _DEFAULT.run.dt,
    radius: float = _DEFAULT.collision.radius,
    material: Material | None = None,
    model: ContactModel | None = None,
    record_every: int = _DEFAULT.run.record_every,
    warn: bool = True,
    stop=None,
    frames=None,
    frame_every: int = 0,
) -> CollisionResult:
    """Collide two identical spheres; see the module doc for what is reported. Γa, Γr, the
    hysteresis and separation modes default to those of ``material`` and ``model`` (the
    engine's defaults when not given). ``stop()``, called after every chunk, ends the
    collision (raising :class:`~powderdamp.runloop.Interrupted`) when it returns a message.
    ``frames`` (a :class:`~powderdamp.trajectory.Trajectory`) receives a frame every
    ``frame_every`` steps (none when 0) and the final state."""
    if not (_real(velocity) and math.isfinite(velocity) and velocity > 0):
        raise _core.ParameterError(f"`velocity` must be a finite speed > 0 m/s, got {velocity!r}")
    if not (_real(angle) and math.isfinite(angle) and 0.0 <= angle < 90.0):
        raise _core.ParameterError(f"`angle` must lie in [0, 90) degrees, got {angle!r}")
    velocity, angle = float(velocity), float(angle)
    material = material or Material()
    model = model or ContactModel()
    pick = lambda **kw: {k: v for k, v in kw.items() if v is not None}  # noqa: E731
    material = validate(Material, {**material.model_dump(), **pick(gamma_a=gamma_a, gamma_r=gamma_r)})
    model = validate(ContactModel, {**model.model_dump(), **pick(hysteresis=hysteresis, separation=separation)})
    theta = math.radians(angle)
    vn, vt = velocity * math.cos(theta), velocity * math.sin(theta)
    if warn:
        run_checks(material, model, dt, Characteristic(radius=radius, speed=vn, speed_keys=("collision.velocity",)))
    probe, gap0 = _start(radius, vn, vt, material, model, dt)
    c = probe.pair_constants(0, 1)
    reach = probe.reach
    _refuse_too_slow("`velocity`", velocity, vn, gap0, dt, "`dt`")
    system = _pair(radius, gap0, vn, vt, material, model, dt)
    e0 = system.ledger()["initial_kinetic"]
    t_hertz = hertz_contact_time(vn, c["m_star"], c["r_star"], c["e_star"])
    stick_time = STICK_CONTACT_TIMES * t_hertz
    chunk = max(100, int(t_hertz / dt / 4))
    # The contact is followed at every step (its duration and largest approach do not depend
    # on the history's rows: at record_every = 1000 a 0.5 m/s impact read as no contact); the
    # history keeps the rows at multiples of `record_every` (the same values: probes and
    # energies are sampled at the row's step).
    parts = [system.sample([(0, 1)])]
    rows = 1
    contact_since = None
    stuck = False
    contact_time = 0.0
    max_alpha = {True: -math.inf, False: float(parts[0]["probe_alpha"][0, 0])}  # in contact, any row
    frame_every = frame_every if frames is not None else 0
    if frame_every:
        frames.write(system)
    while True:
        if system.steps >= MAX_STEPS:
            raise _core.SimulationError(
                f"the collision at {velocity} m/s had not ended after {MAX_STEPS} steps ({system.time:.3g} s); "
                f"the pair neither separated nor stayed in contact for {STICK_CONTACT_TIMES:g} contact times"
            )
        n = chunk if not frame_every else min(chunk, frame_every - system.steps % frame_every)
        rec = system.run(n, 1, [(0, 1)])
        if frame_every and system.steps % frame_every == 0:
            frames.write(system)
        if stop is not None and (why := stop()):
            raise Interrupted(why)
        in_contact = rec["probe_in_contact"][:, 0] > 0
        contact_time += in_contact.sum() * dt
        alpha = rec["probe_alpha"][:, 0]
        max_alpha[False] = max(max_alpha[False], float(alpha.max()))
        if in_contact.any():
            max_alpha[True] = max(max_alpha[True], float(alpha[in_contact].max()))
        kept = rec["step"] % record_every == 0
        parts.append({k: v[kept] for k, v in rec.items()})
        rows += int(kept.sum())
        if rows > MAX_ROWS:  # thin the history: every other row, and keep half as many
            history = concat_records(parts)
            parts = [{k: v[::2] for k, v in history.items()}]
            rows = len(parts[0]["time"])
            record_every *= 2
        if in_contact[-1]:
            breaks = np.flatnonzero(~in_contact)
            if breaks.size:
                contact_since = rec["time"][breaks[-1] + 1]
            elif contact_since is None:
                contact_since = rec["time"][0]
            if system.time - contact_since > stick_time:
                stuck = True
                break
            continue
        contact_since = None
        x = system.positions()
        v = system.velocities()
        d = x[1] - x[0]
        gap = np.linalg.norm(d) - 2 * radius
        separating = np.dot(v[1] - v[0], d) > 0
        if gap > reach and separating:
            break
    if parts[-1]["step"].size == 0 or int(parts[-1]["step"][-1]) != system.steps:
        parts.append(system.sample([(0, 1)]))  # the history ends on the final state, at any record_every
    history = concat_records(parts)
    if frames is not None:
        frames.write_final(system)
    total = dissipation(system.ledger())["total"]
    scale = max(e0, c["pc_r"] * c["alpha_f_r"])
    if total < -NET_GAIN_TOLERANCE * scale:
        raise _core.SimulationError(
            f"the collision at {velocity} m/s ended with {-total:.3g} J more energy than it started with "
            f"({100 * -total / scale:.2g} % of the larger of the impact energy and Pc·α_f): the switch model's force jumps up "
            f"at each unloading → loading reversal, and a pair stuck at this low impact energy ended on the advancing "
            f"branch; the result is not physical: use the pinned reading (`--hysteresis pinned`, `contact.hysteresis = \"pinned\"`: a continuous force) or a higher speed"
        )
    _refuse_residual(system.ledger(), velocity, model)
    touched = math.isfinite(max_alpha[True])
    return _result(system, history, velocity, angle, vn, vt, stuck, e0, c, contact_time, max_alpha[touched], 2 * radius + reach,
                   touched)


def line_of_centres_at(d: np.ndarray, dv: np.ndarray, distance: float) -> np.ndarray:
    """The unit line of centres when the pair, now at separation ``d`` and flying apart freely
    at relative velocity ``dv``, was last at ``distance`` (where it left the reach of every
    force): the smallest τ ≥ 0 with |d − dv τ| = distance. After the pair leaves the reach its
    centres move in straight lines, but the line between them keeps turning while they pass
    each other, so the rebound's normal velocity taken on the line at the end of the run mixes
    in the tangential (an elastic oblique impact read e = 1.05)."""
    a, b, c = float(dv @ dv), -2.0 * float(d @ dv), float(d @ d) - distance**2
    disc = b * b - 4.0 * a * c
    tau = (-b - math.sqrt(disc)) / (2.0 * a) if a > 0.0 and c > 0.0 and disc >= 0.0 else 0.0
    at = d - dv * max(tau, 0.0)
    return at / np.linalg.norm(at)


def _result(system, history, velocity, angle, vn, vt, stuck, e0, c, contact_time, max_alpha, reach_distance,
            touched) -> CollisionResult:
    x = system.positions()
    v = system.velocities()
    dv = v[1] - v[0]
    # The normal and tangential rebound are read on the line of centres where the pair left
    # the reach (``line_of_centres_at``); a stuck pair's, now.
    n = line_of_centres_at(x[1] - x[0], dv, reach_distance) if not stuck else (x[1] - x[0]) / np.linalg.norm(x[1] - x[0])
    vn_final = float(np.dot(dv, n))
    # Signed: along the initial relative tangential velocity of the centres (−y here, since
    # sphere 1 moves at −vt/2 and sphere 0 at +vt/2), taken square to n, so a reversal shows as
    # a negative ratio.
    y = np.array([0.0, 1.0, 0.0])
    t = y - np.dot(y, n) * n
    vt_final = float(-np.dot(dv - np.dot(dv, n) * n, t / np.linalg.norm(t)))
    ledger = system.ledger()
    dissipated = dissipation(ledger)
    return CollisionResult(
        velocity=float(velocity),
        angle=float(angle),
        stuck=bool(stuck),
        # A pair that never touched (a grazing pass, pulled by the Hamaker force only) has no
        # restitution: at 89.99° the ratio read 6.3.
        touched=bool(touched),
        restitution=None if not touched else 0.0 if stuck else max(0.0, vn_final / vn),
        tangential_restitution=None if (stuck or vt == 0.0 or not touched) else vt_final / vt,
        rebound_spin=float(np.linalg.norm(system.omegas()[0])),
        max_approach=max_alpha,
        contact_duration=float(contact_time),
        dissipated=dissipated,
        energy_residual=ledger["residual"] / e0,
        # Hertz has no adhesion whatever the material's Γ (its Pc and α_f are 0, as the law's).
        pull_off_force=c["pc_r"] if system.model.adhesive else 0.0,
        alpha_f=c["alpha_f_r"] if system.model.adhesive else 0.0,
        constants=c,
        history=history,
        ledger=ledger,
    )


def _refuse_residual(ledger: dict, velocity: float, model: ContactModel) -> None:
    """Stop a collision whose ledger does not close to within the cells' bound
    (``run_guard.MAX_RESIDUAL`` of the energy through the pair): its numbers are not physical."""
    from ..run_guard import MAX_RESIDUAL

    scale = abs(ledger["initial_kinetic"]) + abs(ledger["initial_stored"]) + sum(abs(ledger[f"dissipated_{m}"]) for m in MECHANISMS)
    if scale > 0 and abs(ledger["residual"]) > MAX_RESIDUAL * scale:
        cause = ("`contact.spring_rescale = \"keep_force\"` stores energy in the tangential spring without work as the "
                 "contact shrinks (docs/models.md): use \"passive\"" if model.spring_rescale == "keep_force"
                 else "the integration is not resolving the contact: reduce dt")
        raise _core.SimulationError(
            f"the collision at {velocity} m/s ended with an energy ledger residual of {ledger['residual']:.3g} J, "
            f"{100 * abs(ledger['residual']) / scale:.1f} % of the energy through the pair (at most {100 * MAX_RESIDUAL:g} %); "
            f"likely cause: {cause}"
        )


def refuse(s: CollisionScenario, name_of) -> None:
    """What the checks before a run refuse beyond the time step's resolution: a speed too slow
    for the spheres to meet within MAX_STEPS (the slowest; ``name_of`` names the keys)."""
    v = min(s.collision.speeds())
    vn, vt = v * math.cos(math.radians(s.collision.angle)), v * math.sin(math.radians(s.collision.angle))
    _, gap0 = _start(s.collision.radius, vn, vt, s.material, s.contact, s.run.dt)
    key = "collision.velocities" if s.collision.velocities else "collision.velocity"
    what = f"`{name_of(key)}`" if not s.collision.velocities else f"the slowest of `{name_of(key)}`"
    _refuse_too_slow(what, v, vn, gap0, s.run.dt, f"`{name_of('run.dt')}`")


def inert_keys(s: CollisionScenario) -> dict[str, str]:
    """With ``collision.velocities`` set, ``collision.velocity`` is not read."""
    if s.collision.velocities:
        return {"collision.velocity": "the scenario sets `collision.velocities`, which the runs take instead (remove it to vary one speed)"}
    return {}


def characteristic(s: CollisionScenario) -> Characteristic:
    """The sphere radius and the fastest normal impact speed."""
    key = "collision.velocities" if s.collision.velocities else "collision.velocity"
    vn = max(s.collision.speeds()) * math.cos(math.radians(s.collision.angle))
    return Characteristic(radius=s.collision.radius, speed=vn, speed_keys=(key,))


def estimate(s: CollisionScenario, name_of=lambda key: key) -> dict:
    """Two particles; at most STICK_CONTACT_TIMES Hertz contact times per speed (a pair that
    sticks), fewer steps when it rebounds."""
    from ..preflight import diagnostics, estimate as preflight_estimate

    d = diagnostics(s.material, s.contact, s.run.dt, characteristic(s))
    steps = len(s.collision.speeds()) * min(MAX_STEPS, STICK_CONTACT_TIMES * d["steps_per_contact"])
    return preflight_estimate(2, 0, int(steps))


def history_columns(r: CollisionResult) -> dict:
    """The contact history of a collision as CSV columns (unit-bearing names)."""
    h = r.history
    columns = {
        "time_s": h["time"],
        "alpha_m": h["probe_alpha"][:, 0],
        "normal_force_N": h["probe_normal_force"][:, 0],
        "tangential_force_N": h["probe_tangential_force"][:, 0],
        "contact_radius_m": h["probe_contact_radius"][:, 0],
        "in_contact": h["probe_in_contact"][:, 0],
    }
    if r.pull_off_force > 0:  # normalised columns exist only with adhesion
        columns["P_over_Pc"] = h["probe_normal_force"][:, 0] / r.pull_off_force
        columns["alpha_over_alpha_f"] = h["probe_alpha"][:, 0] / r.alpha_f
    return columns


def _done_file(outdir, i: int):
    return outdir / f"collision_{i}.partial.h5"


def _save_done(path, r: CollisionResult) -> None:
    """Keep a finished collision of a run (its summary, constants and history), atomically."""
    import h5py

    tmp = path.with_name(f".{path.name}.tmp")
    with h5py.File(tmp, "w") as f:
        f.attrs["summary"] = json.dumps(r.summary())
        f.attrs["constants"] = json.dumps(r.constants)
        for k, v in r.history.items():
            f.create_dataset(f"history/{k}", data=v)
    os.replace(tmp, path)


def _load_done(path) -> CollisionResult | None:
    """A collision kept by ``_save_done``, or None when there is none (or it is unreadable)."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            history = {k: f["history"][k][()] for k in f["history"]}
            summary = json.loads(f.attrs["summary"])
            summary.setdefault("touched", True)  # kept before `touched` was reported (each had a restitution)
            return CollisionResult(**summary, constants=json.loads(f.attrs["constants"]), history=history)
    except (OSError, KeyError, ValueError, TypeError):
        return None


def _trajectory(s: CollisionScenario, outdir):
    """The trajectory writer of one collision into ``outdir`` (made afresh: frames of an
    interrupted attempt are dropped), its box the pair's starting extent padded by R."""
    from ..trajectory import Trajectory

    outdir.mkdir(exist_ok=True)
    r = s.collision.radius
    box = ((-3 * r, 3 * r), (-2 * r, 2 * r), (-2 * r, 2 * r))
    frames = Trajectory(outdir, np.full(2, -1), box, s.output.contact_network, boundary="ff ff ff")
    frames.resume(-1)
    return frames


def run(s: CollisionScenario, ctx: RunContext) -> StudyResult:
    """One collision per speed; writes each contact history, the loop plot and (for several
    speeds) restitution against speed. Each finished collision is kept in the run directory
    until the last ends, so an interrupted run (SIGINT/SIGTERM, or killed) resumes with the
    speeds it had not finished; a collision is deterministic, so the result is that of a run
    that never stopped."""
    from .. import plots, snapshot

    speeds = s.collision.speeds()
    results, files = [], []
    flag: dict = {}

    def stop():
        if "signal" in flag:
            return (f"interrupted ({signal.Signals(flag['signal']).name}) at speed {len(results) + 1} of {len(speeds)}; "
                    f"the finished ones are kept: continue with `powderdamp resume {ctx.outdir}`")
        return None

    with stop_signals(flag):
        for i, v in enumerate(speeds):
            r = _load_done(_done_file(ctx.outdir, i)) if ctx.resume else None
            if r is None:
                frames = _trajectory(s, ctx.outdir if len(speeds) == 1 else ctx.outdir / f"V{v:g}")
                r = collide(velocity=v, angle=s.collision.angle, dt=s.run.dt, radius=s.collision.radius, material=s.material,
                            model=s.contact, record_every=s.run.record_every, stop=stop, frames=frames,
                            frame_every=s.output.trajectory_every)
                _save_done(_done_file(ctx.outdir, i), r)
            else:
                print(f"speed {i + 1} of {len(speeds)} ({v:g} m/s): kept from the interrupted run", file=sys.stderr)
            results.append(r)
    for v, r in zip(speeds, results):
        name = "history.csv" if len(speeds) == 1 else f"history_V{v:g}.csv"  # unique: CollisionOptions._speeds
        write_csv(ctx.outdir / name, history_columns(r))
        files.append(name)
    for v in speeds:
        d = ctx.outdir if len(speeds) == 1 else ctx.outdir / f"V{v:g}"
        snapshot.render(snapshot.read_frame(d / "final.vtp"), d / "snapshot.png", "speed", f"The pair after the collision at {v:g} m/s")
    files += ["final.vtp", "snapshot.png"] if len(speeds) == 1 else [f"V{v:g}/" for v in speeds]
    c = results[0].constants
    gammas = (s.material.gamma_a, s.material.gamma_r) if s.contact.adhesive else (0.0, 0.0)
    plots.force_approach_loop(ctx.outdir / "loop.png", results, *gammas, c["r_star"], c["e_star"])
    files.append("loop.png")
    if len(results) > 1:
        plots.restitution_vs_speed(ctx.outdir / "restitution.png", results)
        files.append("restitution.png")
    for i in range(len(speeds)):
        _done_file(ctx.outdir, i).unlink(missing_ok=True)
    summaries = [r.summary() for r in results]
    return StudyResult(summaries if s.collision.velocities else summaries[0], report(summaries), files)


def report(summaries: list[dict]) -> list[str]:
    """A table of collision summaries."""
    lines = [f"{'V (m/s)':>9} {'stuck':>6} {'e':>8} {'e_t':>8} {'spin (rad/s)':>13} {'α_max (m)':>11} {'t_c (s)':>10} {'dissipated (J)':>15} {'residual':>9}"]
    for s in summaries:
        et = "-" if s["tangential_restitution"] is None else f"{s['tangential_restitution']:.4f}"
        e = "none" if s["restitution"] is None else f"{s['restitution']:.4f}"  # never touched
        lines.append(
            f"{s['velocity']:9.4g} {str(s['stuck']):>6} {e:>8} {et:>8} {s['rebound_spin']:13.4g} "
            f"{s['max_approach']:11.4g} {s['contact_duration']:10.4g} {s['dissipated']['total']:15.4g} {s['energy_residual']:9.1e}"
        )
    return lines


STUDY = Study(
    name="collision",
    command="collide",
    scenario=CollisionScenario,
    run=run,
    help="""Single collision of two identical spheres (the paper's Fig. 1).

    Reports whether the pair stuck, normal and tangential restitution, rebound spin (rad/s),
    maximum approach (m), contact duration (s) and the energy dissipated by mechanism (J);
    writes the contact history (CSV) and the loop P/Pc against α/α_f (Pc, α_f of Γr; in µN
    against nm without adhesion).""",
    default_out="runs/collide",
    json_help="Print one JSON object (SI units); with --velocities, a list of them, one per velocity.",
    characteristic=characteristic,
    refuse=refuse,
    inert_keys=inert_keys,
    estimate=estimate,
    resumable=True,
)
