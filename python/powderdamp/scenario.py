"""Scenario files: a versioned TOML schema for the shear-cell study.

Every option of ``powderdamp shear`` has a TOML key; unknown keys are rejected and every error
names the offending key (``cell.gap``). Units are SI. The run directory stores the resolved
scenario (``scenario.toml``) so that a run can be repeated exactly.

Schema version 1::

    schema = 1
    study = "shear"
    [cell]      n_x, n_z, wall_radius (m), gap (m), wall_speed (m/s), teeth, tooth_height,
                tooth_spacing
    [powder]    solid_fraction, distribution, mean_radius (m), width, seed
    [material]  young (Pa), shear (Pa), poisson, density (kg/m^3), gamma_a, gamma_r (J/m^2), friction
    [contact]   normal, hysteresis, separation, hamaker, hamaker_z0 (m), hamaker_range (m),
                tangential, spring_rescale, reversal_band, damping_ratio
    [run]       duration (s), dt (s), bin_steps
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

from ._core import ParameterError
from .config import ContactModel, Material
from .packing import SizeDistribution

SCHEMA_VERSION = 1


def _positive(name, v):
    if not (math.isfinite(v) and v > 0):
        raise ParameterError(f"`{name}` must be a finite number > 0, got {v}")


@dataclass(frozen=True)
class CellOptions:
    n_x: int = 20
    """Wall particles along x (the box length is n_x * 2 wall_radius)."""
    n_z: int = 4
    """Wall particles along z."""
    wall_radius: float = 50e-6
    """Radius of the wall particles, m."""
    gap: float = 0.5e-3
    """Distance between the planes tangent to the two walls, m."""
    wall_speed: float = 0.1
    """Speed of the top wall along x, m/s (the bottom wall is fixed)."""
    teeth: int = 0
    """Teeth per wall (columns of wall particles standing out of the wall; 0: smooth)."""
    tooth_height: int = 2
    """Height of a tooth, in wall particles."""
    tooth_spacing: int = 0
    """Distance between neighbouring teeth, in wall-lattice columns (2 R_w each); 0 spreads the
    teeth evenly over the box. The top wall's teeth are offset by half a spacing."""

    def validate(self, p="cell"):
        for k in ("n_x", "n_z"):
            if getattr(self, k) < 1:
                raise ParameterError(f"`{p}.{k}` must be >= 1, got {getattr(self, k)}")
        _positive(f"{p}.wall_radius", self.wall_radius)
        _positive(f"{p}.gap", self.gap)
        if not math.isfinite(self.wall_speed):
            raise ParameterError(f"`{p}.wall_speed` must be finite, got {self.wall_speed}")
        if not 0 <= self.teeth <= self.n_x // 2:
            raise ParameterError(f"`{p}.teeth` must lie in [0, n_x/2 = {self.n_x // 2}], got {self.teeth}")
        if self.tooth_height < 1:
            raise ParameterError(f"`{p}.tooth_height` must be >= 1, got {self.tooth_height}")
        if self.tooth_spacing < 0 or self.teeth * self.tooth_spacing > self.n_x:
            raise ParameterError(
                f"`{p}.tooth_spacing` must lie in [0, n_x/teeth] columns, got {self.tooth_spacing} for {self.teeth} teeth in {self.n_x} columns"
            )
        if self.teeth and self.tooth_height * 2 * self.wall_radius >= self.gap:
            raise ParameterError(f"`{p}.tooth_height` too tall: a tooth would reach across the gap of {self.gap} m")


@dataclass(frozen=True)
class PowderOptions:
    solid_fraction: float = 0.5
    """Target solid fraction: free-particle volume / volume between the wall planes."""
    distribution: str = "uniform"
    """'monodisperse', 'uniform' (mean ± width) or 'lognormal' (sigma of ln r = width)."""
    mean_radius: float = 40e-6
    """Mean radius of the free particles, m."""
    width: float = 0.1
    """Relative width of the size distribution."""
    seed: int = 0
    """Seed of the packing (same seed, same packing)."""

    def validate(self, p="powder"):
        if not (math.isfinite(self.solid_fraction) and 0 < self.solid_fraction < 0.64):
            raise ParameterError(f"`{p}.solid_fraction` must lie in (0, 0.64), got {self.solid_fraction}")
        if self.distribution not in ("monodisperse", "uniform", "lognormal"):
            raise ParameterError(f"`{p}.distribution` must be monodisperse, uniform or lognormal, got '{self.distribution}'")
        _positive(f"{p}.mean_radius", self.mean_radius)
        try:
            SizeDistribution(kind=self.distribution, mean_radius=self.mean_radius, width=self.width)
        except ValueError as e:  # the packing's own limits, e.g. width in [0, 1) when uniform
            raise ParameterError(f"`{p}.width`: {e}") from None
        if self.seed < 0:
            raise ParameterError(f"`{p}.seed` must be >= 0, got {self.seed}")


@dataclass(frozen=True)
class RunOptions:
    duration: float = 2e-3
    """Simulated time, s."""
    dt: float = 2e-9
    """Time step, s."""
    bin_steps: int = 500
    """Steps per recorded bin (forces are averaged over a bin)."""

    def validate(self, p="run"):
        _positive(f"{p}.duration", self.duration)
        _positive(f"{p}.dt", self.dt)
        if self.bin_steps < 1:
            raise ParameterError(f"`{p}.bin_steps` must be >= 1, got {self.bin_steps}")
        if self.duration < 16 * self.bin_steps * self.dt:
            raise ParameterError(
                f"`{p}.duration` = {self.duration} s gives fewer than 16 bins of {self.bin_steps} steps: lengthen it or shorten run.bin_steps"
            )


@dataclass(frozen=True)
class ShearScenario:
    cell: CellOptions = field(default_factory=CellOptions)
    powder: PowderOptions = field(default_factory=PowderOptions)
    material: Material = field(default_factory=Material)
    contact: ContactModel = field(default_factory=ContactModel)
    run: RunOptions = field(default_factory=RunOptions)

    def validate(self) -> "ShearScenario":
        self.cell.validate()
        self.powder.validate()
        self.run.validate()
        for k in ("young", "shear", "density"):
            _positive(f"material.{k}", getattr(self.material, k))
        if not -1 < self.material.poisson < 0.5:
            raise ParameterError(f"`material.poisson` must lie in (-1, 0.5), got {self.material.poisson}")
        if not (0 <= self.material.gamma_a <= self.material.gamma_r):
            raise ParameterError(
                f"`material.gamma_r` must be >= material.gamma_a >= 0, got gamma_a = {self.material.gamma_a}, gamma_r = {self.material.gamma_r}"
            )
        if not self.material.friction >= 0:
            raise ParameterError(f"`material.friction` must be >= 0, got {self.material.friction}")
        self.contact.validate("contact")
        r_max = SizeDistribution(kind=self.powder.distribution, mean_radius=self.powder.mean_radius, width=self.powder.width).max_radius
        if not math.isfinite(r_max):  # lognormal: its tail is left to the packing's own check
            r_max = self.powder.mean_radius
        if self.cell.gap < 2 * r_max:
            raise ParameterError(
                f"`cell.gap` = {self.cell.gap} m is narrower than the largest free particle (diameter {2 * r_max:.3g} m)"
            )
        return self

    def to_toml(self) -> str:
        lines = [f"schema = {SCHEMA_VERSION}", 'study = "shear"']
        for section in ("cell", "powder", "material", "contact", "run"):
            lines.append(f"\n[{section}]")
            for k, v in asdict(getattr(self, section)).items():
                lines.append(f"{k} = {_toml_value(v)}")
        return "\n".join(lines) + "\n"


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, float):
        return repr(v)
    return str(v)


SECTIONS = {"cell": CellOptions, "powder": PowderOptions, "material": Material, "contact": ContactModel, "run": RunOptions}


def _section(cls, data: dict, prefix: str):
    if not isinstance(data, dict):
        raise ParameterError(f"`{prefix}` must be a table")
    known = {f.name: f for f in fields(cls)}
    values = {}
    for k, v in data.items():
        if k not in known:
            raise ParameterError(f"unknown key `{prefix}.{k}` (allowed: {', '.join(known)})")
        default = getattr(cls(), k)
        if isinstance(default, bool):
            ok = isinstance(v, bool)
        elif isinstance(default, int):
            ok = isinstance(v, int) and not isinstance(v, bool)
        elif isinstance(default, float):
            ok = isinstance(v, (int, float)) and not isinstance(v, bool)
            v = float(v) if ok else v
        else:
            ok = isinstance(v, type(default))
        if not ok:
            raise ParameterError(f"`{prefix}.{k}` must be of type {type(default).__name__}, got {v!r}")
        values[k] = v
    return cls(**values)


def from_dict(data: dict) -> ShearScenario:
    """Build and validate a scenario from parsed TOML."""
    data = dict(data)
    schema = data.pop("schema", None)
    if schema != SCHEMA_VERSION:
        raise ParameterError(f"`schema` must be {SCHEMA_VERSION}, got {schema!r}")
    study = data.pop("study", None)
    if study != "shear":
        raise ParameterError(f"`study` must be \"shear\", got {study!r}")
    parts = {}
    for k, v in data.items():
        if k not in SECTIONS:
            raise ParameterError(f"unknown key `{k}` (allowed: schema, study, {', '.join(SECTIONS)})")
        parts[k] = _section(SECTIONS[k], v, k)
    return ShearScenario(**parts).validate()


def load(path: str | Path) -> ShearScenario:
    """Read and validate a scenario file."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text())
    except FileNotFoundError:
        raise ParameterError(f"scenario file not found: {p}") from None
    except tomllib.TOMLDecodeError as e:
        raise ParameterError(f"{p}: not valid TOML: {e}") from None
    return from_dict(data)


def with_overrides(s: ShearScenario, **sections) -> ShearScenario:
    """A copy with some fields of some sections replaced: with_overrides(s, cell={"gap": 1e-3})."""
    parts = {k: replace(getattr(s, k), **v) for k, v in sections.items() if v}
    return replace(s, **parts).validate()
