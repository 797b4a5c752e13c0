"""Runtime guards: time-step guidance (physics.md §5).

Warn when dt exceeds 0.1 of the Rayleigh time ``T_R = πR sqrt(ρ/G)/(0.1631ν + 0.8766)``
(43.6 ns for the default material at R = 40 µm), and when fewer than 10 steps resolve
α_f(Γa) at the typical impact speed.
"""

from __future__ import annotations

from . import _core
from .config import Material

RAYLEIGH_FRACTION = 0.1
MIN_STEPS_ACROSS_ALPHA_F = 10


def time_step_warnings(dt: float, material: Material, radius: float, speed: float, alpha_f_a: float) -> list[str]:
    """Messages for a time step that is too coarse; empty when dt is fine."""
    out = []
    t_r = _core.rayleigh_time(radius, material.density, material.shear, material.poisson)
    if dt > RAYLEIGH_FRACTION * t_r:
        out.append(f"dt = {dt:.3g} s exceeds {RAYLEIGH_FRACTION} x the Rayleigh time {t_r:.3g} s")
    if speed > 0 and alpha_f_a > 0:
        steps = alpha_f_a / (speed * dt)
        if steps < MIN_STEPS_ACROSS_ALPHA_F:
            out.append(
                f"only {steps:.1f} steps resolve alpha_f(gamma_a) = {alpha_f_a:.3g} m at {speed:.3g} m/s "
                f"(fewer than {MIN_STEPS_ACROSS_ALPHA_F}); reduce dt"
            )
    return out
