"""Geometry builders shared by the studies: particle walls and plates (flat, toothed,
perforated), a pair of spheres, and a packing of free particles around the walls.

A cell is a box periodic in x and z (``L_x = 2 n_x R_w``, ``L_z = 2 n_z R_w``) between two
particle walls whose centres lie at ``y = 0`` and ``y = y_top``; the free particles live
between the planes tangent to the walls, ``y_lo = R_w`` and ``y_hi = y_top − R_w``. Every wall
particle belongs to a rigid group (``group``), numbered by the study.

Solid fraction of a packing: the free-particle volume over the *free volume*, the volume between
the tangent planes less the part of every wall particle (teeth, plates) inside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .packing import Packing, PackingError, SizeDistribution, generate_packing, obstacle_volume_in_slab


@dataclass
class Cell:
    """Wall particles and box of a cell (see the module doc)."""

    lx: float
    lz: float
    y_lo: float
    y_hi: float
    wall_positions: np.ndarray
    wall_radius: float
    wall_group: np.ndarray

    @property
    def area(self) -> float:
        return self.lx * self.lz

    @property
    def centre_height(self) -> float:
        """Distance between the wall-centre planes, m."""
        return self.y_hi + self.wall_radius

    @property
    def free_volume(self) -> float:
        """Volume between the tangent planes less the wall particles inside it, m³."""
        radii = np.full(len(self.wall_positions), self.wall_radius)
        inside = obstacle_volume_in_slab(self.wall_positions, radii, self.y_lo, self.y_hi).sum()
        return self.area * (self.y_hi - self.y_lo) - inside


def lattice_columns(n: int, spacing: float) -> np.ndarray:
    """Centres of ``n`` lattice columns of pitch ``spacing`` in a periodic box of ``n`` pitches."""
    return (np.arange(n) + 0.5) * spacing


def layer(n_x: int, n_z: int, radius: float, y: float) -> np.ndarray:
    """A flat square-lattice layer of ``n_x × n_z`` particles (pitch 2R) at height y, (N, 3) m."""
    d = 2 * radius
    xs, zs = lattice_columns(n_x, d), lattice_columns(n_z, d)
    return np.array([(x, y, z) for x in xs for z in zs], dtype=float).reshape(-1, 3)


def teeth(n_x: int, n_z: int, radius: float, base: float, direction: float, count: int, height: int, spacing: int, offset: float) -> np.ndarray:
    """Columns of ``height`` particles standing out of a wall at ``base`` towards ``direction``
    (±1): ``count`` teeth across the whole depth, ``spacing`` lattice columns apart (evenly
    spread when 0), the first at ``offset`` spacings."""
    d = 2 * radius
    xs, zs = lattice_columns(n_x, d), lattice_columns(n_z, d)
    pitch = spacing or n_x / count
    out = []
    for k in range(count):
        ix = int(round((k + offset) * pitch)) % n_x
        for level in range(1, height + 1):
            out.extend((xs[ix], base + direction * level * d, z) for z in zs)
    return np.array(out, dtype=float).reshape(-1, 3)


def perforated_plate(n_x: int, n_z: int, radius: float, y_centre: float, layers: int, opening: float) -> np.ndarray:
    """A plate of ``layers`` square-lattice layers centred at ``y_centre`` with a round hole of
    clear diameter ``opening`` at the centre of the box (every particle whose surface would
    reach into the hole is left out), (N, 3) m."""
    d = 2 * radius
    lx, lz = n_x * d, n_z * d
    out = []
    for k in range(layers):
        y = y_centre + (k - 0.5 * (layers - 1)) * d
        p = layer(n_x, n_z, radius, y)
        rho = np.hypot(p[:, 0] - 0.5 * lx, p[:, 2] - 0.5 * lz)
        out.append(p[rho >= 0.5 * opening + radius])
    return np.vstack(out) if out else np.zeros((0, 3))


def sphere_pair(radius: float, gap: float, vn: float, vt: float) -> tuple[np.ndarray, np.ndarray]:
    """Two spheres of ``radius`` on the x axis, ``gap`` apart, approaching at relative normal
    speed ``vn`` with relative tangential speed ``vt`` (along y): positions and velocities."""
    x = radius + 0.5 * gap
    return (
        np.array([[-x, 0.0, 0.0], [x, 0.0, 0.0]]),
        np.array([[0.5 * vn, 0.5 * vt, 0.0], [-0.5 * vn, -0.5 * vt, 0.0]]),
    )


def pack_free(cell: Cell, solid_fraction: float, distribution: SizeDistribution, seed: int, progress: bool = False) -> tuple[Packing, float]:
    """Free particles at ``solid_fraction`` of the cell's free volume, around every wall
    particle: the packing and the achieved solid fraction.

    They are packed between the wall-centre planes with every wall particle as an obstacle, so
    that they also fill the pockets of bumpy walls; the target is scaled from the free volume
    to that packing volume. With ``progress``, a bar on standard error shows the iterations
    and the largest overlap left."""
    radii = np.full(len(cell.wall_positions), cell.wall_radius)
    if solid_fraction == 0:
        return Packing(np.zeros((0, 3)), np.zeros(0), 0.0, 0.0, 0, 0.0, cell.free_volume), 0.0
    y_top = cell.centre_height
    packing_volume = cell.area * y_top - obstacle_volume_in_slab(cell.wall_positions, radii, 0.0, y_top).sum()
    free_volume = cell.free_volume
    bar = None
    if progress:
        import sys

        from tqdm import tqdm

        bar = tqdm(desc="packing", unit="it", file=sys.stderr, leave=False, mininterval=0.5)

    def report(iteration, overlap):
        bar.update(iteration - bar.n)
        bar.set_postfix_str(f"largest overlap {overlap:.2e}")

    try:
        packing = generate_packing(
            cell.lx, cell.lz, 0.0, y_top, solid_fraction * free_volume / packing_volume,
            distribution=distribution, seed=seed, obstacles=(cell.wall_positions, radii), progress=None if bar is None else report,
        )
    except PackingError as e:
        # In the cell's terms: the packer's own target is scaled to the slab it fills.
        raise ValueError(
            f"could not pack {e.n} free particles at `powder.solid_fraction` = {solid_fraction:g} of this cell's free volume: "
            f"the largest overlap got down to {e.best:.3g} of the smaller radius only (at most {e.max_overlap:g}); "
            f"lower `powder.solid_fraction`, or give the particles more room (a wider cell, fewer or lower teeth)"
        ) from None
    finally:
        if bar is not None:
            bar.close()
    achieved = float(np.sum(4 / 3 * math.pi * packing.radii**3) / free_volume)
    return packing, achieved
