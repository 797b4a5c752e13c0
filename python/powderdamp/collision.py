"""The single-collision study (the paper's Fig. 1).

Two identical spheres of one material approach at relative speed V, at an angle θ from the
line of centres (normal component V cos θ, tangential V sin θ), starting just beyond the reach
of any interaction. The run ends when the pair has separated beyond that reach, or is declared
stuck when it has stayed in contact for ``STICK_CONTACT_TIMES`` Hertz contact times.

Reported (SI): ``stuck``; ``restitution`` e = −v_n'/v_n of the centres' relative normal
velocity (0 when stuck); ``tangential_restitution`` = v_t'/v_t of the centres' relative
tangential velocity, signed (negative if it reversed; None for a head-on impact); ``rebound_spin`` |ω| of one sphere after
the impact, rad/s; ``max_approach`` α_max, m; ``contact_duration``, s; ``dissipated`` by
mechanism, J; ``energy_residual``, the ledger residual relative to the initial kinetic energy.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from . import _core
from .config import ContactModel, Material
from .guards import time_step_warnings
from .system import System, concat_records, dissipation

STICK_CONTACT_TIMES = 30.0
"""A pair still in contact after this many Hertz contact times is stuck."""
MAX_STEPS = 20_000_000
"""Hard cap on the steps of one collision, so that no input can hang the study."""


@dataclass
class CollisionResult:
    velocity: float
    angle: float
    stuck: bool
    restitution: float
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


def _pair(radius, gap, vn, vt, material, model, dt):
    x = radius + 0.5 * gap
    return System(
        [[-x, 0.0, 0.0], [x, 0.0, 0.0]],
        [radius, radius],
        velocities=[[0.5 * vn, 0.5 * vt, 0.0], [-0.5 * vn, -0.5 * vt, 0.0]],
        materials=[material],
        model=model,
        dt=dt,
    )


def collide(
    velocity: float = 0.22,
    angle: float = 0.0,
    gamma_a: float = 0.32,
    gamma_r: float = 3.2,
    hysteresis: str = "switch",
    separation: str = "alpha_f",
    dt: float = 2e-9,
    radius: float = 40e-6,
    material: Material | None = None,
    model: ContactModel | None = None,
    record_every: int = 1,
    warn: bool = True,
) -> CollisionResult:
    """Collide two identical spheres; see the module doc for what is reported."""
    if not (isinstance(velocity, (int, float)) and math.isfinite(velocity) and velocity > 0):
        raise _core.ParameterError(f"`velocity` must be a finite speed > 0 m/s, got {velocity}")
    if not (math.isfinite(angle) and 0.0 <= angle < 90.0):
        raise _core.ParameterError(f"`angle` must lie in [0, 90) degrees, got {angle}")
    material = replace(material or Material(), gamma_a=gamma_a, gamma_r=gamma_r)
    model = replace(model or ContactModel(), hysteresis=hysteresis, separation=separation)
    theta = math.radians(angle)
    vn, vt = velocity * math.cos(theta), velocity * math.sin(theta)
    probe = _pair(radius, 4.0 * radius, vn, vt, material, model, dt)
    c = probe.pair_constants(0, 1)
    if warn:
        for msg in time_step_warnings(dt, material, radius, vn, c["alpha_f_a"]):
            warnings.warn(msg, stacklevel=2)
    reach = probe.reach
    gap0 = 1.01 * reach + 2.0 * vn * dt + 1e-12
    system = _pair(radius, gap0, vn, vt, material, model, dt)
    e0 = system.ledger()["initial_kinetic"]
    t_hertz = hertz_contact_time(vn, c["m_star"], c["r_star"], c["e_star"])
    stick_time = STICK_CONTACT_TIMES * t_hertz
    chunk = max(100, int(t_hertz / dt / 4))
    chunk = max(record_every, chunk - chunk % record_every)
    parts = [system.sample([(0, 1)])]
    contact_since = None
    stuck = False
    while system.steps < MAX_STEPS:
        rec = system.run(chunk, record_every, [(0, 1)])
        parts.append(rec)
        in_contact = rec["probe_in_contact"][:, 0] > 0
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
    history = concat_records(parts)
    return _result(system, history, velocity, angle, vn, vt, stuck, e0, c, record_every)


def _result(system, history, velocity, angle, vn, vt, stuck, e0, c, record_every) -> CollisionResult:
    x = system.positions()
    v = system.velocities()
    n = (x[1] - x[0]) / np.linalg.norm(x[1] - x[0])
    dv = v[1] - v[0]
    vn_final = float(np.dot(dv, n))
    # Signed: along the initial relative tangential velocity of the centres (−y here, since
    # sphere 1 moves at −vt/2 and sphere 0 at +vt/2), so a reversal shows as a negative ratio.
    vt_final = float(-np.dot(dv - np.dot(dv, n) * n, [0.0, 1.0, 0.0]))
    in_contact = history["probe_in_contact"][:, 0] > 0
    alpha = history["probe_alpha"][:, 0]
    ledger = system.ledger()
    dissipated = dissipation(ledger)
    return CollisionResult(
        velocity=float(velocity),
        angle=float(angle),
        stuck=bool(stuck),
        restitution=0.0 if stuck else max(0.0, vn_final / vn),
        tangential_restitution=None if (stuck or vt == 0.0) else vt_final / vt,
        rebound_spin=float(np.linalg.norm(system.omegas()[0])),
        max_approach=float(alpha[in_contact].max()) if in_contact.any() else float(alpha.max()),
        contact_duration=float(in_contact[1:].sum() * record_every * system.dt),
        dissipated=dissipated,
        energy_residual=ledger["residual"] / e0,
        pull_off_force=c["pc_r"],
        alpha_f=c["alpha_f_r"],
        constants=c,
        history=history,
        ledger=ledger,
    )
