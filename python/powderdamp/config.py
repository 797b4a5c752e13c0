"""Material and contact-model parameters (SI units), with the engine's defaults.

Defaults come from the engine itself (``_core.default_material()``, ``_core.default_model()``)
so that Python and Rust cannot disagree. Convention: Γ is the paper's energy release rate, the
pull-off force is ``Pc = 3πΓR*`` and the work of adhesion is ``w = 2Γ`` (LAMMPS's JKR γ is per
surface, its pull-off is 3πγR; EDEM-style codes quote 1.5πγR*).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import ClassVar

from . import _core
from ._core import ParameterError

_MATERIAL = _core.default_material()
_MODEL = _core.default_model()


@dataclass(frozen=True)
class Material:
    """A particle material. Defaults: the paper's Table 1 (silica-like)."""

    young: float = _MATERIAL["young"]
    """Young's modulus E, Pa (68.95e9)."""
    shear: float = _MATERIAL["shear"]
    """Shear modulus G, Pa (25.92e9)."""
    poisson: float = _MATERIAL["poisson"]
    """Poisson's ratio, in (-1, 0.5) (0.33)."""
    density: float = _MATERIAL["density"]
    """Density, kg/m^3 (2700)."""
    gamma_a: float = _MATERIAL["gamma_a"]
    """Energy release rate while the contact advances, J/m^2 (0.32)."""
    gamma_r: float = _MATERIAL["gamma_r"]
    """Energy release rate while the contact recedes, J/m^2, >= gamma_a (3.2)."""
    friction: float = _MATERIAL["friction"]
    """Sliding friction coefficient (0.3)."""

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class ContactModel:
    """The contact model's slots and parameters."""

    normal: str = _MODEL["normal"]
    """'jkr' (default) or 'hertz' (no adhesion whatever the material's Γ)."""
    hysteresis: str = _MODEL["hysteresis"]
    """'switch' (paper: Γa while approaching, Γr while receding) or 'pinned' (edge pinned
    between the two JKR curves; continuous force)."""
    separation: str = _MODEL["separation"]
    """'alpha_f' (break below -α_f(Γr), default) or 'pull_off_force' (break where the receding
    force reaches -Pc, as LAMMPS does)."""
    hamaker: str = _MODEL["hamaker"]
    """'paper' (F = -A R*/(12 z^2), default), 'derjaguin' (A R*/(6 z^2)) or 'off'."""
    hamaker_z0: float = _MODEL["hamaker_z0"]
    """Gap cap z0 of the Hamaker force, m (0.165e-9); A = 24π z0^2 Γa."""
    hamaker_range: float = _MODEL["hamaker_range"]
    """Cut-off gap of the Hamaker force, m (100e-9)."""
    tangential: str = _MODEL["tangential"]
    """'thornton_yin' (default) or 'off'."""
    spring_rescale: str = _MODEL["spring_rescale"]
    """How the tangential spring follows a change of contact radius: 'passive' (default,
    physics.md §4: T kept when the radius grows, scaled by a/a_prev when it shrinks; never
    creates energy) or 'keep_force' (T always kept, as LAMMPS's mindlin/force; creates spring
    energy when the radius shrinks, which the energy ledger shows in its residual)."""
    reversal_band: float = _MODEL["reversal_band"]
    """Switch-mode dead band, as a fraction of α_f(Γr), dimensionless, in [0, 1) (0.005): a
    branch reverses only once α has moved this far past the last turning point."""
    damping_ratio: float = _MODEL["damping_ratio"]
    """Viscous normal damping ratio, dimensionless (0: off, as in the paper)."""

    CHOICES: ClassVar[dict] = {
        "normal": ("jkr", "hertz"),
        "hysteresis": ("switch", "pinned"),
        "separation": ("alpha_f", "pull_off_force"),
        "hamaker": ("paper", "derjaguin", "off"),
        "tangential": ("thornton_yin", "off"),
        "spring_rescale": ("passive", "keep_force"),
    }
    """Allowed values of the choice fields (the engine checks them again)."""

    def validate(self, prefix: str = "model") -> "ContactModel":
        """Check choices and ranges, naming the key as ``prefix.key``."""
        for k, allowed in self.CHOICES.items():
            if getattr(self, k) not in allowed:
                raise ParameterError(f"`{prefix}.{k}` must be one of {', '.join(allowed)}, got '{getattr(self, k)}'")
        for k in ("hamaker_z0", "hamaker_range"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"`{prefix}.{k}` must be a finite length > 0 m, got {v}")
        if not self.hamaker_range > self.hamaker_z0:
            raise ParameterError(f"`{prefix}.hamaker_range` must exceed hamaker_z0")
        if not (math.isfinite(self.reversal_band) and 0 <= self.reversal_band < 1):
            raise ParameterError(f"`{prefix}.reversal_band` must lie in [0, 1) (a fraction of α_f(Γr)), got {self.reversal_band}")
        if not (math.isfinite(self.damping_ratio) and self.damping_ratio >= 0):
            raise ParameterError(f"`{prefix}.damping_ratio` must be >= 0, got {self.damping_ratio}")
        return self

    def to_dict(self) -> dict:
        return asdict(self)
