"""Material and contact-model parameters (SI units), with the engine's defaults.

Defaults and choice names come from the engine itself (``_core.default_material()``,
``_core.default_model()``, ``_core.model_choices()``) so that Python and Rust cannot disagree.
Convention: Γ is the paper's energy release rate, the pull-off force is ``Pc = 3πΓR*`` and the
work of adhesion is ``w = 2Γ`` (LAMMPS's JKR γ is per surface, its pull-off is 3πγR;
EDEM-style codes quote 1.5πγR*).
"""

from __future__ import annotations

from typing import ClassVar, Literal

from pydantic import ValidationInfo, field_validator, model_validator

from . import _core
from .options import FieldProblem, Section, option

_MATERIAL = _core.default_material()
_MODEL = _core.default_model()
CHOICES: dict[str, tuple[str, ...]] = {k: tuple(v) for k, v in _core.model_choices().items()}
"""Allowed names of each choice slot of the contact model, as the engine spells them."""


class Material(Section):
    """A particle material (section ``[material]``). Defaults: the paper's Table 1 (silica-like)."""

    young: float = option(_MATERIAL["young"], "Pa", gt=0)
    """Young's modulus E."""
    shear: float = option(_MATERIAL["shear"], "Pa", gt=0)
    """Shear modulus G."""
    poisson: float = option(_MATERIAL["poisson"], "1", gt=-1, lt=0.5)
    """Poisson's ratio ν."""
    density: float = option(_MATERIAL["density"], "kg/m³", gt=0)
    """Density ρ."""
    gamma_a: float = option(_MATERIAL["gamma_a"], "J/m²", ge=0)
    """Energy release rate Γa while the contact advances (loading); Pc = 3πΓR*."""
    gamma_r: float = option(_MATERIAL["gamma_r"], "J/m²", ge=0)
    """Energy release rate Γr while the contact recedes (unloading), ≥ gamma_a."""
    friction: float = option(_MATERIAL["friction"], "1", ge=0)
    """Sliding friction coefficient μ."""

    @field_validator("gamma_r")
    @classmethod
    def _receding_at_least_advancing(cls, v: float, info: ValidationInfo) -> float:
        a = info.data.get("gamma_a")
        if a is not None and v < a:
            raise ValueError(f"must be >= gamma_a ({a} J/m²), got {v}")
        return v


def _choice(slot: str):
    return Literal[CHOICES[slot]]  # type: ignore[valid-type]


class ContactModel(Section):
    """The contact model's slots and parameters (section ``[contact]``; models.md §11)."""

    normal: _choice("normal") = option(_MODEL["normal"])
    """Normal law: jkr (adhesive, the paper's) or hertz (no adhesion whatever the material's Γ)."""
    hysteresis: _choice("hysteresis") = option(_MODEL["hysteresis"])
    """switch: the paper's Γa while approaching, Γr while receding; pinned: contact edge pinned
    between the two JKR curves (continuous force). JKR only."""
    separation: _choice("separation") = option(_MODEL["separation"])
    """When a contact breaks: alpha_f (below −α_f(Γr), the paper's) or pull_off_force (where the
    receding force reaches −Pc, as LAMMPS does). JKR only."""
    hamaker: _choice("hamaker") = option(_MODEL["hamaker"])
    """Attraction before contact: paper (F = −A R*/(12 z²)), derjaguin (A R*/(6 z²)) or off."""
    hamaker_z0: float = option(_MODEL["hamaker_z0"], "m", gt=0)
    """Gap cap z0 of the Hamaker force; A = 24π z0² Γa."""
    hamaker_range: float = option(_MODEL["hamaker_range"], "m", gt=0)
    """Cut-off gap of the Hamaker force, > hamaker_z0."""
    tangential: _choice("tangential") = option(_MODEL["tangential"])
    """Tangential law: thornton_yin (adhesive friction) or off."""
    spring_rescale: _choice("spring_rescale") = option(_MODEL["spring_rescale"])
    """How the tangential spring follows a change of contact radius: passive (T kept when the
    radius grows, scaled by a/a_prev when it shrinks; never creates energy) or keep_force (T
    always kept, as LAMMPS's mindlin/force; creates energy, shown in the ledger's residual)."""
    reversal_band: float = option(_MODEL["reversal_band"], "1", ge=0, lt=1)
    """Switch-mode dead band, a fraction of α_f(Γr): a branch reverses only once α has moved
    this far past the last turning point."""
    damping_ratio: float = option(_MODEL["damping_ratio"], "1", ge=0)
    """Viscous normal damping ratio (0: off, as in the paper)."""

    CHOICES: ClassVar[dict] = CHOICES

    @property
    def adhesive(self) -> bool:
        """Whether the normal law has adhesion (JKR): Hertz has none whatever the material's Γ
        (the engine's laws take its Γ as 0)."""
        return self.normal == "jkr"

    @field_validator("hamaker_range")
    @classmethod
    def _range_beyond_cap(cls, v: float, info: ValidationInfo) -> float:
        z0 = info.data.get("hamaker_z0")
        if z0 is not None and not v > z0:
            raise ValueError(f"must exceed hamaker_z0 ({z0} m), got {v}")
        return v

    @model_validator(mode="after")
    def _meaningful_combination(self) -> "ContactModel":
        if self.normal == "hertz":
            for k in ("hysteresis", "separation"):
                if getattr(self, k) != _MODEL[k]:
                    raise FieldProblem(k, f"= '{getattr(self, k)}' means nothing with normal = 'hertz' (no adhesion): leave it at '{_MODEL[k]}' or use normal = 'jkr'")
        return self
