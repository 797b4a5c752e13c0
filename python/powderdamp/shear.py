"""The Couette shear cell (the paper's Figs. 2–6).

Geometry: two walls of ``n_x × n_z`` particles of radius ``R_w`` on a square lattice of
spacing ``2R_w`` (box ``L_x = 2 n_x R_w`` by ``L_z = 2 n_z R_w``, periodic in x and z). Bottom
wall centres at y = 0, top wall centres at ``y = 2R_w + gap``: ``gap`` is the distance between
the planes tangent to the walls, between which the free particles are packed. The bottom wall
is fixed; the top wall moves along x at ``wall_speed`` (constant volume). Optional teeth:
``teeth`` columns of ``tooth_height`` wall particles standing out of each wall across the
whole depth, ``tooth_spacing`` lattice columns apart (evenly spread when 0), the top ones
offset by half a spacing. The free particles
are packed with every wall particle as an obstacle, so they also sit in the pockets of the
bumpy walls; the solid fraction is their volume over the volume between the tangent planes less
the part of the teeth inside it.

Observed every bin of ``bin_steps`` steps (bin means): shear stress on the top wall
``τ = −F_x/(L_x L_z)``, normal stress ``σ = F_y/(L_x L_z)`` (positive when the powder pushes the
top wall up), the bottom-wall force, kinetic energy, coordination number, the energy ledger and
the bulk stress by Love–Weber, ``τ_bulk = −(Σ_c d_y f_x + Σ m v_y v_x)/(L_x L_z H_c)`` over
contacts and free particles, with ``H_c = 2R_w + gap`` between the wall-centre planes.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .analysis import block_average, equilibration_start, steady_state_start, trend
from .packing import SizeDistribution, generate_packing, obstacle_volume_in_slab
from .scenario import ShearScenario
from .guards import time_step_warnings
from .outputs import write_csv
from .system import MECHANISMS, Domain, System, concat_records, constant_velocity, dissipation, fixed

BOTTOM, TOP = 0, 1


@dataclass
class Cell:
    """Wall particles and box of a shear cell."""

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


def build_cell(opts) -> Cell:
    """Wall lattice (and teeth) of the cell described by ``CellOptions``."""
    rw = opts.wall_radius
    d = 2 * rw
    lx, lz = opts.n_x * d, opts.n_z * d
    xs = (np.arange(opts.n_x) + 0.5) * d
    zs = (np.arange(opts.n_z) + 0.5) * d
    y_top = 2 * rw + opts.gap
    pos, grp = [], []
    for y, g in ((0.0, BOTTOM), (y_top, TOP)):
        for x in xs:
            for z in zs:
                pos.append((x, y, z))
                grp.append(g)
    if opts.teeth:
        for g, sign, offset in ((BOTTOM, 1.0, 0.0), (TOP, -1.0, 0.5)):
            base = 0.0 if g == BOTTOM else y_top
            spacing = opts.tooth_spacing or opts.n_x / opts.teeth
            for k in range(opts.teeth):
                ix = int(round((k + offset) * spacing)) % opts.n_x
                for level in range(1, opts.tooth_height + 1):
                    for z in zs:
                        pos.append((xs[ix], base + sign * level * d, z))
                        grp.append(g)
    return Cell(
        lx=lx,
        lz=lz,
        y_lo=rw,
        y_hi=rw + opts.gap,
        wall_positions=np.array(pos, dtype=float),
        wall_radius=rw,
        wall_group=np.array(grp, dtype=np.int64),
    )


def build_system(s: ShearScenario):
    """The engine system of a scenario, with the cell and the achieved solid fraction."""
    cell = build_cell(s.cell)
    p = s.powder
    wall_radii = np.full(len(cell.wall_positions), cell.wall_radius)
    # Free particles are packed between the wall-centre planes with every wall particle as an
    # obstacle, so that they also fill the pockets of the bumpy walls; the solid fraction is
    # counted against the volume between the tangent planes less the teeth inside it.
    y_top = cell.y_hi + cell.wall_radius
    packing_volume = cell.area * y_top - obstacle_volume_in_slab(cell.wall_positions, wall_radii, 0.0, y_top).sum()
    free_volume = cell.area * (cell.y_hi - cell.y_lo) - obstacle_volume_in_slab(cell.wall_positions, wall_radii, cell.y_lo, cell.y_hi).sum()
    packing = generate_packing(
        cell.lx, cell.lz, 0.0, y_top, p.solid_fraction * free_volume / packing_volume,
        distribution=SizeDistribution(kind=p.distribution, mean_radius=p.mean_radius, width=p.width),
        seed=p.seed,
        obstacles=(cell.wall_positions, wall_radii),
    )
    pos, rad = packing.positions, packing.radii
    achieved = float(np.sum(4 / 3 * math.pi * rad**3) / free_volume)
    n_wall = len(cell.wall_positions)
    positions = np.vstack([cell.wall_positions, pos])
    radii = np.concatenate([np.full(n_wall, cell.wall_radius), rad])
    groups = np.concatenate([cell.wall_group, np.full(len(rad), -1)])
    system = System(
        positions,
        radii,
        group_index=groups,
        groups=[fixed(), constant_velocity([s.cell.wall_speed, 0.0, 0.0])],
        domain=Domain(lo=(0.0, 0.0, 0.0), hi=(cell.lx, 0.0, cell.lz), periodic=(True, False, True)),
        materials=[s.material],
        model=s.contact,
        dt=s.run.dt,
    )
    return system, cell, achieved, packing


@dataclass
class ShearResult:
    summary: dict
    series: dict
    steady_index: int | None


def observe(rec: dict, cell: Cell, n_free: int) -> dict:
    """Derived time series (SI) from the engine's records."""
    a = cell.area
    top = rec["group_force"][:, TOP, :]
    bottom = rec["group_force"][:, BOTTOM, :]
    v = cell.area * cell.centre_height
    bulk = -(rec["virial"][:, 1, 0] + rec["kinetic_tensor"][:, 1, 0]) / v
    return {
        "time": rec["time"],
        "shear_stress": -top[:, 0] / a,
        "normal_stress": top[:, 1] / a,
        "bulk_shear_stress": bulk,
        "top_force_x": top[:, 0],
        "top_force_y": top[:, 1],
        "bottom_force_x": bottom[:, 0],
        "bottom_force_y": bottom[:, 1],
        "kinetic_energy": rec["kinetic_translational"] + rec["kinetic_rotational"],
        "coordination": (rec["n_contacts"] + rec["n_contacts_free"]) / max(1, n_free),
        "work_external": rec["work_external"],
        **{f"dissipated_{m}": rec[f"dissipated_{m}"] for m in MECHANISMS},
        "energy_residual": rec["energy_residual"],
    }


SERIES_COLUMNS = {
    "time": "time_s", "shear_stress": "shear_stress_Pa", "normal_stress": "normal_stress_Pa",
    "bulk_shear_stress": "bulk_shear_stress_Pa", "top_force_x": "top_force_x_N", "top_force_y": "top_force_y_N",
    "bottom_force_x": "bottom_force_x_N", "bottom_force_y": "bottom_force_y_N", "kinetic_energy": "kinetic_energy_J",
    "coordination": "coordination", "work_external": "work_external_J", "energy_residual": "energy_residual_J",
    **{f"dissipated_{m}": f"dissipated_{m}_J" for m in MECHANISMS},
}
"""Column names (with units) of the time series CSV."""


def write_series(path: Path, series: dict) -> Path:
    """Write the time series as CSV with unit-bearing column names."""
    return write_csv(path, {SERIES_COLUMNS[k]: v for k, v in series.items()})


def run_shear(s: ShearScenario, progress: bool = False, partial: Path | None = None) -> ShearResult:
    """Run a shear-cell scenario and analyse it. With ``partial``, the time series so far is
    rewritten there after every chunk of the run, so a long run's data survive an interruption."""
    t0 = time.perf_counter()
    system, cell, achieved, packing = build_system(s)
    n_free = system.n_particles - len(cell.wall_positions)
    if n_free >= 2:
        # Typical impact speed: neighbours one diameter apart in the mean shear profile.
        impact = abs(s.cell.wall_speed) * 2 * s.powder.mean_radius / s.cell.gap
        first = len(cell.wall_positions)
        alpha_f_a = system.pair_constants(first, first + 1)["alpha_f_a"]
        for msg in time_step_warnings(s.run.dt, s.material, s.powder.mean_radius, impact, alpha_f_a):
            warnings.warn(msg, stacklevel=2)
    n_steps = int(round(s.run.duration / s.run.dt))
    bins = n_steps // s.run.bin_steps
    parts = []

    def save_partial(rec):
        parts.append(rec)
        write_series(partial, observe(concat_records(parts), cell, n_free))

    t_run = time.perf_counter()
    rec = system.run(bins * s.run.bin_steps, s.run.bin_steps, progress=progress, on_chunk=save_partial if partial else None)
    run_seconds = time.perf_counter() - t_run
    series = observe(rec, cell, n_free)
    tau = series["shear_stress"]
    i0 = steady_state_start(tau)
    window = slice(i0 if i0 is not None else len(tau) // 2, None)
    bin_time = s.run.bin_steps * s.run.dt
    slope, slope_err = trend(tau[window])
    j0 = equilibration_start(tau)
    tau_mean, tau_err = block_average(tau[window])
    sig_mean, _ = block_average(series["normal_stress"][window])
    bulk_mean, bulk_err = block_average(series["bulk_shear_stress"][window])
    led = system.ledger()
    work = led["work_external"]
    summary = {
        "solid_fraction": achieved,
        "n_particles": n_free,
        "shear_stress_mean": tau_mean,
        "shear_stress_stderr": tau_err,
        "normal_stress_mean": sig_mean,
        "steady_from": float(series["time"][i0]) if i0 is not None else None,
        "steady": i0 is not None,
        "shear_stress_trend": slope / bin_time,
        "shear_stress_trend_stderr": slope_err / bin_time,
        "equilibration_from": float(series["time"][j0]) if j0 is not None else None,
        "bulk_shear_stress_mean": bulk_mean,
        "bulk_shear_stress_stderr": bulk_err,
        "dissipated": dissipation(led),
        "work_external": work,
        "energy_residual": led["residual"] / work if work != 0 else led["residual"],
        "duration": float(series["time"][-1]),
        "packing_seconds": packing.seconds,
        "wall_clock": time.perf_counter() - t0,
        "steps_per_second": bins * s.run.bin_steps / run_seconds if run_seconds > 0 else None,
    }
    return ShearResult(summary=summary, series=series, steady_index=i0)
