"""Sections shared by several studies: the powder of free particles."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import model_validator

from .._core import DEFAULT_SKIN
from ..options import FieldProblem, Section, option
from ..packing import SizeDistribution

MIN_RADIUS = 1e-9
"""Smallest particle radius, m: the contact laws are continuum mechanics (a sphere of 1 nm is a
few hundred atoms); below, 1e-300 m reached the engine as a zero mass, refused as `radius[0]`."""
MAX_WALL_SITES = 50_000
"""Largest wall lattice, n_x × n_z sites a wall (as the free particles' limit, preflight.py)."""


class PowderOptions(Section):
    """Free particles (section ``[powder]``)."""

    solid_fraction: float = option(0.5, "1", ge=0, lt=0.64)
    """Target solid fraction: free-particle volume over the free volume of the cell (the
    volume between the planes tangent to the walls less the wall particles inside it). The
    packing supports 0.30–0.62; 0 leaves the cell empty."""
    distribution: Literal["monodisperse", "uniform", "lognormal"] = option("uniform")
    """Size distribution: monodisperse (all mean_radius), uniform (mean_radius·(1 ± width)) or
    lognormal (σ of ln r = width)."""
    mean_radius: float = option(40e-6, "m", ge=MIN_RADIUS)
    """Mean radius of the free particles."""
    width: float = option(0.1, "1", ge=0)
    """Relative width of the size distribution ([0, 1) when uniform; ignored when monodisperse)."""
    seed: int = option(0, "1", ge=0, le=2**63 - 1)
    """Seed of the packing (same seed, same packing)."""

    @model_validator(mode="after")
    def _distribution_is_possible(self) -> "PowderOptions":
        try:
            self.size_distribution()
        except ValueError as e:  # the packing's own limits, e.g. width in [0, 1) when uniform
            raise FieldProblem("width", str(e).removeprefix("width ")) from None
        return self

    def size_distribution(self) -> SizeDistribution:
        return SizeDistribution(kind=self.distribution, mean_radius=self.mean_radius, width=self.width)

    def smallest_radius(self) -> float:
        """The smallest radius the distribution draws, m (a lognormal's −3.5 σ point, median ·
        e^(−3.5 σ), below which about one draw in 4000 falls): the Rayleigh time of the checks
        before a run is this particle's, the shortest."""
        d = self.size_distribution()
        if d.kind == "monodisperse":
            return self.mean_radius
        if d.kind == "uniform":
            return self.mean_radius * (1.0 - self.width)
        return self.mean_radius * math.exp(-self.width**2 / 2 - 3.5 * self.width)  # median · e^(−3.5 σ)

    def drew_below_smallest(self, radii) -> bool:
        """Whether a packing's ``radii`` hold one below :meth:`smallest_radius` (a lognormal's
        tail), which the checks before the run did not see."""
        return len(radii) > 0 and float(min(radii)) < self.smallest_radius()

    def sizes_text(self) -> str:
        """How the distribution sets its sizes, by its keys (for messages about its largest)."""
        if self.distribution == "monodisperse":
            return f"`powder.mean_radius` = {self.mean_radius:.3g} m"
        return f"`powder.mean_radius` = {self.mean_radius:.3g} m, {self.distribution} `powder.width` = {self.width:g}"

    def largest_radius(self) -> float:
        """The largest radius the distribution draws, m (a lognormal's 3.5 σ point, drawn once
        in about 4000 particles, for its unbounded tail)."""
        r = self.size_distribution().max_radius
        return r if math.isfinite(r) else self.mean_radius * math.exp(3.5 * self.width)


class TrajectoryOptions(Section):
    """Trajectories of a run (section ``[output]``; rundirs.md)."""

    trajectory_every: int = option(0, "steps", ge=0)
    """Steps between trajectory frames for ParaView (frames/*.vtp, trajectory.pvd) and OVITO
    (trajectory.lammpstrj), rounded to whole recorded rows; 0 writes none."""
    contact_network: bool = option(False)
    """Add the contacts to the ParaView frames, as lines carrying normal and tangential force."""


class OutputOptions(TrajectoryOptions):
    """What a run writes besides its time series (section ``[output]``; rundirs.md)."""
    checkpoint_minutes: float = option(10.0, "min", gt=0)
    """Wall-clock minutes between checkpoints (besides the one at the start and the one on
    SIGINT/SIGTERM; docs/rundirs.md)."""
    checkpoint_every: int = option(0, "steps", ge=0)
    """Steps between checkpoints, rounded to whole recorded rows, besides those by the clock;
    0 writes none by steps."""


def hamaker_reach(contact, material) -> float:
    """The gap out to which the Hamaker force acts, m, as the engine takes it: its cut-off
    `contact.hamaker_range`, or 0 where there is none (Hamaker off, no Γa, or Hertz)."""
    on = contact.hamaker != "off" and contact.adhesive and material.gamma_a > 0
    return contact.hamaker_range if on else 0.0


def check_box(n_x: int, n_z: int, wall_radius: float, powder: PowderOptions, contact, material) -> None:
    """A periodic box of ``n × 2 wall_radius`` must hold the neighbour cutoff twice over
    (``2(2R + reach + skin)``, R the largest radius, the reach the larger of the Hamaker cut-off
    (:func:`hamaker_reach`) and 1 µm for α_f; engine) and four of the largest free particles (packing): refuse a
    shorter one naming ``cell.n_x`` or ``cell.n_z``. A wall of more than
    :data:`MAX_WALL_SITES` lattice sites is refused before any is made (n_x = 1e8 took
    the machine's memory building the walls before the particle count was checked)."""
    if n_x * n_z > MAX_WALL_SITES:
        raise FieldProblem(
            "cell.n_x" if n_x >= n_z else "cell.n_z",
            f"gives a wall of {n_x} × {n_z} = {n_x * n_z:.3g} lattice sites, more than {MAX_WALL_SITES} (a cell this large "
            f"would take hours a simulated millisecond here): make `cell.n_x` or `cell.n_z` smaller",
        )
    r = max(wall_radius, powder.largest_radius()) if powder.solid_fraction > 0 else wall_radius
    hamaker_range = hamaker_reach(contact, material)
    reach = max(hamaker_range, 1e-6)
    need = 2 * (2 * r + DEFAULT_SKIN * min(wall_radius, powder.mean_radius) + reach)
    if powder.solid_fraction > 0:
        need = max(need, 4 * powder.largest_radius() * 1.0001)
    n_min = math.floor(need / (2 * wall_radius)) + 1
    why = f" and a Hamaker cut-off (`contact.hamaker_range`) of {hamaker_range:.3g} m" if hamaker_range > 1e-6 else ""
    for key, n in (("n_x", n_x), ("n_z", n_z)):
        if n < n_min:
            raise FieldProblem(
                f"cell.{key}",
                f"= {n} gives a periodic length of {n * 2 * wall_radius:.3g} m, too short for particles of radius up to "
                f"{r:.3g} m{why}: at least {n_min}",
            )



