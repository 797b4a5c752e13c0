"""Checks before a run (physics.md §5): what the time step resolves, and whether the contact
model applies, at the study's characteristic speed.

For two free particles of the study's typical radius R (pair constants from the engine), at the
characteristic speed v of the study (collision: the normal impact speed; shear: the wall speed;
piston: the disc's peak speed):

- Hertz contact time ``t_c(v)`` of a head-on impact of two spheres of the smallest radius the
  study draws (the shortest, ``t_c ∝ R``), and largest approach ``α_max(v)`` of the typical
  pair (``α_max/R*`` does not depend on R);
- Rayleigh time ``T_R = πR sqrt(ρ/G)/(0.1631ν + 0.8766)`` of the smallest radius (the
  shortest);
- steps across α_f(Γa) at the typical impact speed (v unless the study says otherwise),
  ``α_f(Γa)/(v dt)``;
- Tabor parameter ``μ_T = (R* w²/(E*² z0³))^(1/3)`` with ``w = 2Γa`` and z0 the Hamaker gap
  cap (JKR describes the contact for μ_T > 5; below it the adhesion is DMT-like);
- Pc and α_f of both branches.

Refused (a :class:`ParameterError` naming the key, with the largest safe value):
fewer than ``MIN_STEPS_PER_CONTACT`` steps per Hertz contact time (``run.dt``); an impact whose
Hertz overlap would exceed ``MAX_OVERLAP`` of R* (the speed's key); a travel per step beyond
``MAX_TRAVEL`` of the smallest radius (the speed's key); a damping ratio ζ with
``ζ π dt / t_c`` beyond ``MAX_DAMPING_STEP`` (``contact.damping_ratio``). Warned: dt above 0.1 T_R, fewer than 10 steps across
α_f(Γa), a Tabor parameter below 5, a shear modulus other than E/(2(1 + ν)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from . import _core
from ._core import ParameterError
from .system import RAYLEIGH_FRACTION  # dt above this fraction of the Rayleigh time is warned about

MIN_STEPS_PER_CONTACT = 10
"""Fewest steps per Hertz contact time at the characteristic speed (refused below)."""
MAX_OVERLAP = 0.1
"""Largest Hertz overlap of an impact at the characteristic speed, as a fraction of R* (refused above)."""
MAX_TRAVEL = 0.05
"""Largest travel per step at the characteristic speed, as a fraction of the radius (refused above)."""
MAX_DAMPING_STEP = 0.05
"""Largest ζ ω dt of the normal damping, ω ≈ π/t_c (stable below 1, refused above this): the
ledger's residual grows with it, −2.2 % at ζ = 1 (ζ ω dt = 0.022) and −8 % at ζ = 4 for a
0.5 m/s collision at 2 ns (140 steps a contact)."""
MIN_STEPS_ACROSS_ALPHA_F = 10
"""Fewer steps across α_f(Γa) at the characteristic speed are warned about."""
ELASTIC_MISMATCH = 0.01
"""Largest relative difference of the shear modulus from E/(2(1 + ν)) (warned above)."""
MIN_TABOR = 5.0
"""JKR describes the contact above this Tabor parameter (warned below)."""


COST_PER_PARTICLE_STEP = 1.5e-7
"""Wall-clock seconds per particle and step on one thread of the 2-core development machine:
the 832-particle reference cell with the default model takes 0.9e-7 in its first 20 000 steps
and 1.7e-7 once its contact network has grown (docs/performance.md, "What a run costs"), where
long runs spend their steps."""
PACKING_SECONDS_PER_PARTICLE = 5e-3
"""Wall-clock seconds of the packing per free particle there (the default piston: 1368 in 6.5 s)."""
MAX_FREE_PARTICLES = 50_000
"""Largest packing generated (refused above, with the estimate)."""


def estimate(free_particles: int, wall_particles: int, steps: int) -> dict:
    """What a run costs: particle counts, steps and the estimated wall-clock seconds here."""
    n = free_particles + wall_particles
    return {
        "free_particles": int(free_particles),
        "wall_particles": int(wall_particles),
        "steps": int(steps),
        "packing_seconds": PACKING_SECONDS_PER_PARTICLE * free_particles,
        "run_seconds": COST_PER_PARTICLE_STEP * n * steps,
    }


def free_particles(volume: float, solid_fraction: float, distribution, name_of=lambda key: key,
                   size_keys: tuple[str, ...] = ("cell.n_x", "cell.n_z")) -> int:
    """Free particles of a packing at ``solid_fraction`` of ``volume`` (m³), refused beyond
    :data:`MAX_FREE_PARTICLES` naming ``powder.solid_fraction`` and the keys of the cell's size
    ``size_keys`` (as ``name_of`` names them: a flag on the command line)."""
    n = int(round(solid_fraction * volume / distribution.mean_volume()))
    if n > MAX_FREE_PARTICLES:
        size = ", ".join(f"`{name_of(k)}`" for k in size_keys)
        raise ParameterError(
            f"the cell would hold about {n} free particles (more than {MAX_FREE_PARTICLES}): packing them would take about "
            f"{PACKING_SECONDS_PER_PARTICLE * n / 60:.0f} min here and every step {COST_PER_PARTICLE_STEP * n * 1e3:.1f} ms; "
            f"make the cell smaller ({size}) or `{name_of('powder.solid_fraction')}` lower"
        )
    return n


@dataclass(frozen=True)
class Characteristic:
    """What a study's time step must resolve: the typical free-particle radius (m), the
    characteristic speed (m/s) and the keys that set them (as ``section.field``)."""

    radius: float
    speed: float
    speed_keys: tuple[str, ...]
    dt_key: str = "run.dt"
    impact_speed: float | None = None
    """Typical impact speed for the α_f warning (default: ``speed``, the fastest)."""
    smallest_radius: float | None = None
    """The smallest radius the study draws, m, whose Rayleigh time (the shortest) dt is
    checked against (default: ``radius``)."""


def diagnostics(material, model, dt: float, c: Characteristic) -> dict:
    """The numbers of the module doc, SI, for ``material`` and ``model`` at ``c``."""
    from .system import System

    def pair_of(r):
        return System([[0.0, 0.0, 0.0], [4 * r, 0.0, 0.0]], [r, r], materials=[material], model=model, dt=dt,
                      warn_time_step=False).pair_constants(0, 1)

    r = c.radius
    pair = pair_of(r)
    r_small = c.smallest_radius if c.smallest_radius is not None else r
    # The two smallest spheres meet for the shortest time (t_c ∝ R at one speed).
    small = pair if r_small == r else pair_of(r_small)
    v = abs(c.speed)
    vi = abs(c.impact_speed) if c.impact_speed is not None else v
    t_c = _core.hertz_contact_time(v, small["m_star"], small["r_star"], small["e_star"]) if v > 0 else math.inf
    a_max = _core.hertz_max_approach(v, pair["m_star"], pair["r_star"], pair["e_star"]) if v > 0 else 0.0
    t_r = _core.rayleigh_time(r_small, material.density, material.shear, material.poisson)
    w = 2 * material.gamma_a
    adhesive = model.adhesive and w > 0
    tabor = (pair["r_star"] * w * w / (pair["e_star"] ** 2 * model.hamaker_z0**3)) ** (1 / 3) if adhesive else None
    return {
        "dt": dt,
        "characteristic_speed": v,
        "radius": r,
        "rayleigh_time": t_r,
        "rayleigh_radius": r_small,
        "dt_over_rayleigh_time": dt / t_r,
        "hertz_contact_time": t_c,
        "steps_per_contact": t_c / dt,
        "hertz_max_approach": a_max,
        "overlap_over_r_star": a_max / pair["r_star"],
        "travel_per_step_over_radius": v * dt / r_small,
        "impact_speed": vi,
        "steps_across_alpha_f_a": pair["alpha_f_a"] / (vi * dt) if vi > 0 and pair["alpha_f_a"] > 0 else None,
        "tabor_parameter": tabor,
        "pull_off_force_a": pair["pc_a"],
        "pull_off_force_r": pair["pc_r"],
        "alpha_f_a": pair["alpha_f_a"],
        "alpha_f_r": pair["alpha_f_r"],
    }


def check(d: dict, c: Characteristic, name_of=lambda key: key) -> list[str]:
    """Refuse what the step cannot resolve (:class:`ParameterError`, naming the key through
    ``name_of``); return the warnings."""
    speed = " × ".join(f"`{name_of(k)}`" for k in c.speed_keys)
    v = d["characteristic_speed"]
    # The largest step that both the travel and the Hertz contact time allow: each refusal
    # below names it, so that following one message does not run into the other.
    smallest = " (the smallest in the cell)" if d["rayleigh_radius"] != d["radius"] else ""
    dt_max = min(MAX_TRAVEL * d["rayleigh_radius"] / v if v > 0 else math.inf, d["hertz_contact_time"] / MIN_STEPS_PER_CONTACT)
    if d["overlap_over_r_star"] > MAX_OVERLAP:
        safe = v * (MAX_OVERLAP / d["overlap_over_r_star"]) ** 1.25
        raise ParameterError(
            f"{speed} gives a characteristic speed of {v:.3g} m/s, at which a Hertz impact would overlap "
            f"{100 * d['overlap_over_r_star']:.3g} % of R* (at most {100 * MAX_OVERLAP:g} %): the contact model does not apply; "
            f"keep the speed below {safe:.3g} m/s"
        )
    if d["travel_per_step_over_radius"] > MAX_TRAVEL:
        raise ParameterError(
            f"{speed}: at {v:.3g} m/s a particle of radius {d['rayleigh_radius']:.3g} m{smallest} travels "
            f"{100 * d['travel_per_step_over_radius']:.3g} % of its radius per step "
            f"(at most {100 * MAX_TRAVEL:g} %); use `{name_of(c.dt_key)}` <= {dt_max:.3g} s or a lower speed"
        )
    if d["steps_per_contact"] < MIN_STEPS_PER_CONTACT:
        raise ParameterError(
            f"`{name_of(c.dt_key)}` = {d['dt']:.3g} s does not resolve the Hertz contact time {d['hertz_contact_time']:.3g} s "
            f"of two spheres of radius {d['rayleigh_radius']:.3g} m{smallest} at the characteristic speed {v:.3g} m/s ({d['steps_per_contact']:.3g} steps, at least {MIN_STEPS_PER_CONTACT} needed): "
            f"use `{name_of(c.dt_key)}` <= {dt_max:.3g} s"
        )
    out = []
    if v == 0:
        out.append(f"{speed} = 0 gives no characteristic speed: the time step is checked against the Rayleigh time only")
    if d["dt_over_rayleigh_time"] > RAYLEIGH_FRACTION:
        out.append(f"dt = {d['dt']:.3g} s exceeds {RAYLEIGH_FRACTION} x the Rayleigh time {d['rayleigh_time']:.3g} s "
                   f"of the smallest particle (radius {d['rayleigh_radius']:.3g} m): "
                   f"`{name_of(c.dt_key)}` <= {RAYLEIGH_FRACTION * d['rayleigh_time']:.3g} s resolves it")
    n = d["steps_across_alpha_f_a"]
    if n is not None and n < MIN_STEPS_ACROSS_ALPHA_F:
        out.append(
            f"only {n:.1f} steps resolve alpha_f(gamma_a) = {d['alpha_f_a']:.3g} m at {d['impact_speed']:.3g} m/s "
            f"(fewer than {MIN_STEPS_ACROSS_ALPHA_F}); `{name_of(c.dt_key)}` <= {d['dt'] * n / MIN_STEPS_ACROSS_ALPHA_F:.3g} s resolves it"
        )
    if d["tabor_parameter"] is not None and d["tabor_parameter"] < MIN_TABOR:
        out.append(f"Tabor parameter {d['tabor_parameter']:.3g} < {MIN_TABOR:g}: the adhesion is DMT-like and JKR may overstate the pull-off force")
    return out


def lines(d: dict) -> list[str]:
    """A short report of the diagnostics for a terminal."""
    def g(v):
        return "–" if v is None else f"{v:.3g}"

    return [
        f"dt {g(d['dt'])} s: {g(d['dt_over_rayleigh_time'])} of the Rayleigh time, {g(d['steps_per_contact'])} steps per Hertz contact "
        f"at the characteristic speed {g(d['characteristic_speed'])} m/s, {g(d['steps_across_alpha_f_a'])} steps across α_f(Γa) at {g(d['impact_speed'])} m/s",
        f"Tabor parameter {g(d['tabor_parameter'])}; Pc {g(d['pull_off_force_a'])} / {g(d['pull_off_force_r'])} N and "
        f"α_f {g(d['alpha_f_a'])} / {g(d['alpha_f_r'])} m (Γa / Γr branch)",
    ]


class PreflightWarning(UserWarning):
    """A coarse resolution found by the checks before a run (:func:`run_checks`)."""


def _check_damping(zeta: float, d: dict, name_of) -> None:
    """Refuse a damping ratio the step does not resolve: the damping force's explicit update
    is stable for ζ ω dt < 1, ω ≈ π/t_c of the contact, and accurate only well within it, so ζ is
    refused above ``MAX_DAMPING_STEP · steps_per_contact / π`` (ζ = 100 at the shear cell's
    2 ns ran to a residual of 30 %, 1e6 threw a particle 43 m, and neither named the key)."""
    if zeta == 0 or not math.isfinite(d["steps_per_contact"]):
        return
    most = MAX_DAMPING_STEP * d["steps_per_contact"] / math.pi
    if zeta > most:
        raise ParameterError(
            f"`{name_of('contact.damping_ratio')}` = {zeta:.3g} damps a contact faster than the step resolves "
            f"({d['steps_per_contact']:.3g} steps per Hertz contact time): at most {most:.3g} at `{name_of('run.dt')}` = {d['dt']:.3g} s"
        )


def run_checks(material, model, dt: float, c: Characteristic, name_of=lambda key: key) -> dict:
    """Diagnose, refuse what cannot be resolved, warn (``warnings.warn``, a
    :class:`PreflightWarning`) about the coarse; the diagnostics."""
    import warnings

    d = diagnostics(material, model, dt, c)
    messages = check(d, c, name_of)
    _check_damping(model.damping_ratio, d, name_of)
    if model.separation == "pull_off_force" and model.adhesive and material.gamma_r > 0:
        messages.append(
            f"`{name_of('contact.separation')}` = \"pull_off_force\" breaks a contact at −0.48 α_f(Γr), inside the adhesive well, "
            f"where its stored energy is about −0.38 Pc·α_f: each break gives that energy to the pair, booked as negative "
            f"rupture dissipation (docs/models.md §3); the default \"alpha_f\" breaks where the contact has released it"
        )
    isotropic = material.young / (2 * (1 + material.poisson))
    if abs(material.shear / isotropic - 1) > ELASTIC_MISMATCH:
        messages.append(
            f"`{name_of('material.shear')}` = {material.shear:.4g} Pa is not E/(2(1 + ν)) = {isotropic:.4g} Pa of an isotropic "
            f"solid of `{name_of('material.young')}` and `{name_of('material.poisson')}`: the normal law takes E and ν, the "
            f"tangential stiffness and the Rayleigh time G; set the three consistently"
        )
    for msg in messages:
        warnings.warn(msg, PreflightWarning, stacklevel=3)
    return d


def duration_text(seconds: float) -> str:
    """A duration for a terminal, in the unit that reads best: s below 90 s, min below 90 min,
    else h."""
    if seconds < 90:
        return f"{seconds:.2g} s" if seconds < 10 else f"{seconds:.0f} s"
    if seconds < 90 * 60:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def cost_line(e: dict) -> str:
    """The estimate of a run for a terminal."""
    return (
        f"about {e['free_particles']} free and {e['wall_particles']} wall particles, {e['steps']:.3g} steps: "
        f"packing ~{duration_text(e['packing_seconds'])}, run ~{duration_text(e['run_seconds'])} here (estimate)"
    )
