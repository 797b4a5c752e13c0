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

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import model_validator

from ..analysis import block_average, equilibration_start, steady_state_start, trend
from ..config import ContactModel, Material
from ..geometry import Cell, layer, pack_free, teeth
from ..options import MAX_RUN_STEPS, FieldProblem, Scenario, Section, option
from ..outputs import write_csv
from ..preflight import Characteristic, free_particles, run_checks
from ..preflight import estimate as preflight_estimate
from ..run_guard import RunGuard
from ..runloop import ChunkedRun, resume_from
from ..series import SeriesFile
from ..system import MECHANISMS, Domain, System, constant_velocity, dissipation, fixed
from ..trajectory import Trajectory
from .base import RunContext, Study, StudyResult
from .sections import MIN_RADIUS, OutputOptions, PowderOptions, check_box

BOTTOM, TOP = 0, 1


class CellOptions(Section):
    """Geometry of the shear cell (section ``[cell]``)."""

    n_x: int = option(20, "1", ge=1)
    """Wall particles along x (the box length is L_x = 2 n_x wall_radius)."""
    n_z: int = option(4, "1", ge=1)
    """Wall particles along z (L_z = 2 n_z wall_radius)."""
    wall_radius: float = option(50e-6, "m", ge=MIN_RADIUS)
    """Radius R_w of the wall particles."""
    gap: float = option(0.5e-3, "m", gt=0)
    """Distance between the planes tangent to the two walls."""
    wall_speed: float = option(0.1, "m/s")
    """Speed of the top wall along x (the bottom wall is fixed; any sign)."""
    teeth: int = option(0, "1", ge=0)
    """Teeth per wall (columns of wall particles standing out of the wall; 0: smooth), at most n_x/2."""
    tooth_height: int = option(2, "wall particles", ge=1)
    """Height of a tooth; 2 tooth_height wall_radius must be less than the gap."""
    tooth_spacing: int = option(0, "lattice columns", ge=0)
    """Distance between neighbouring teeth (2 R_w per column); 0 spreads the teeth evenly. The
    top wall's teeth are offset by half a spacing."""

    @model_validator(mode="after")
    def _teeth_fit(self) -> "CellOptions":
        if self.teeth > self.n_x // 2:
            raise FieldProblem("teeth", f"must lie in [0, n_x/2 = {self.n_x // 2}], got {self.teeth}")
        if self.teeth * self.tooth_spacing > self.n_x:
            raise FieldProblem("tooth_spacing", f"must lie in [0, n_x/teeth] columns, got {self.tooth_spacing} for {self.teeth} teeth in {self.n_x} columns")
        if self.teeth and self.tooth_height * 2 * self.wall_radius >= self.gap:
            raise FieldProblem("tooth_height", f"is too tall: a tooth of {self.tooth_height} particles would reach across the gap of {self.gap} m")
        return self


class ShearRunOptions(Section):
    """Time stepping and recording of the shear cell (section ``[run]``)."""

    duration: float = option(2e-3, "s", gt=0)
    """Simulated time (at least 16 bins)."""
    dt: float = option(2e-9, "s", gt=0)
    """Time step."""
    bin_steps: int = option(500, "steps", ge=1)
    """Steps per recorded row (forces are averaged over a row)."""

    @model_validator(mode="after")
    def _enough_bins(self) -> "ShearRunOptions":
        if self.duration / self.dt > MAX_RUN_STEPS:
            raise FieldProblem("duration", f"= {self.duration} s is {self.duration / self.dt:.3g} steps of {self.dt} s, more than {MAX_RUN_STEPS:.0e}: shorten it")
        if round(self.duration / self.dt) // self.bin_steps < 16:  # as the run counts its rows
            raise FieldProblem("duration", f"= {self.duration} s gives fewer than 16 rows of {self.bin_steps} steps: lengthen it or shorten bin_steps")
        return self


class ShearScenario(Scenario):
    """A shear-cell run: ``study = "shear"``."""

    study: Literal["shear"] = "shear"
    """The study."""
    cell: CellOptions = CellOptions()
    powder: PowderOptions = PowderOptions()
    material: Material = Material()
    contact: ContactModel = ContactModel()
    run: ShearRunOptions = ShearRunOptions()
    output: OutputOptions = OutputOptions()

    @model_validator(mode="after")
    def _particles_fit(self) -> "ShearScenario":
        r_max = self.powder.largest_radius()
        if self.cell.gap < 2 * r_max:
            raise FieldProblem("cell.gap", f"= {self.cell.gap} m is narrower than the largest free particle (diameter {2 * r_max:.3g} m, "
                                           f"from {self.powder.sizes_text()}): widen the gap or make the particles smaller")
        check_box(self.cell.n_x, self.cell.n_z, self.cell.wall_radius, self.powder, self.contact, self.material)
        return self


def characteristic(s: ShearScenario) -> Characteristic:
    """The mean free radius and the wall speed (particles meet the wall, its bumps and its
    teeth at up to the wall speed); typical impacts at the speed of neighbours one diameter
    apart in the mean shear profile, |wall_speed| · 2 mean_radius / gap."""
    v = abs(s.cell.wall_speed)
    return Characteristic(s.powder.mean_radius, v, ("cell.wall_speed",), impact_speed=v * 2 * s.powder.mean_radius / s.cell.gap,
                          smallest_radius=min(s.powder.smallest_radius(), s.cell.wall_radius))


def estimate(s: ShearScenario, name_of=lambda key: key) -> dict:
    """Particle counts, steps and the estimated wall clock (:func:`preflight.estimate`)."""
    cell = build_cell(s.cell)
    n = free_particles(cell.free_volume, s.powder.solid_fraction, s.powder.size_distribution(), name_of,
                       ("cell.n_x", "cell.n_z", "cell.gap"))
    return preflight_estimate(n, len(cell.wall_positions), int(round(s.run.duration / s.run.dt)))


def build_cell(opts: CellOptions) -> Cell:
    """Wall lattice (and teeth) of the cell described by ``CellOptions``."""
    rw = opts.wall_radius
    y_top = 2 * rw + opts.gap
    parts = [layer(opts.n_x, opts.n_z, rw, 0.0), layer(opts.n_x, opts.n_z, rw, y_top)]
    groups = [np.full(len(parts[0]), BOTTOM), np.full(len(parts[1]), TOP)]
    if opts.teeth:
        for g, base, sign, offset in ((BOTTOM, 0.0, 1.0, 0.0), (TOP, y_top, -1.0, 0.5)):
            t = teeth(opts.n_x, opts.n_z, rw, base, sign, opts.teeth, opts.tooth_height, opts.tooth_spacing, offset)
            parts.append(t)
            groups.append(np.full(len(t), g))
    return Cell(
        lx=opts.n_x * 2 * rw,
        lz=opts.n_z * 2 * rw,
        y_lo=rw,
        y_hi=rw + opts.gap,
        wall_positions=np.vstack(parts),
        wall_radius=rw,
        wall_group=np.concatenate(groups).astype(np.int64),
    )


def build_system(s: ShearScenario, progress: bool = False):
    """The engine system of a scenario, with the cell, the achieved solid fraction and the packing."""
    cell = build_cell(s.cell)
    packing, achieved = pack_free(cell, s.powder.solid_fraction, s.powder.size_distribution(), s.powder.seed, progress)
    system = System(
        np.vstack([cell.wall_positions, packing.positions]),
        np.concatenate([np.full(len(cell.wall_positions), cell.wall_radius), packing.radii]),
        group_index=np.concatenate([cell.wall_group, np.full(len(packing.radii), -1)]),
        groups=[fixed(), constant_velocity([s.cell.wall_speed, 0.0, 0.0])],
        domain=Domain(lo=(0.0, 0.0, 0.0), hi=(cell.lx, 0.0, cell.lz), periodic=(True, False, True)),
        materials=[s.material],
        model=s.contact,
        dt=s.run.dt,
        # Checked before the run (preflight) at the smallest radius the powder draws; the
        # system warns again only where the packing drew a smaller one (a lognormal's tail).
        warn_time_step=s.powder.drew_below_smallest(packing.radii),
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


def run_shear(s: ShearScenario, progress: bool = False, series_file: Path | None = None, provenance: dict | None = None,
              outdir: Path | None = None, resume: bool = False) -> ShearResult:
    """Run a shear-cell scenario and analyse it. With ``series_file``, every chunk of the time
    series is appended there as it comes (HDF5, :mod:`powderdamp.series`, with ``provenance``),
    so a long run's data survive an interruption; the run guards (:mod:`powderdamp.run_guard`)
    check every chunk. With ``outdir`` the run is checkpointed there (:mod:`powderdamp.runloop`)
    and, with ``resume``, continues from its checkpoint."""
    t0 = time.perf_counter()
    cell = build_cell(s.cell)
    n_wall = len(cell.wall_positions)
    total = int(round(s.run.duration / s.run.dt)) // s.run.bin_steps * s.run.bin_steps
    if resume:
        system, out, facts = resume_from(outdir, series_file, SERIES_COLUMNS, s.material, s.contact)
    else:
        run_checks(s.material, s.contact, s.run.dt, characteristic(s))
        system, cell, achieved, packing = build_system(s, progress)
        facts = {"solid_fraction": achieved, "packing_seconds": packing.seconds}
        attrs = {**(provenance or {}), **facts, "n_particles": system.n_particles - n_wall}
        out = SeriesFile(series_file, SERIES_COLUMNS, attrs) if series_file is not None else None
    n_free = system.n_particles - n_wall
    guard = RunGuard(system, 0.0, cell.centre_height, np.arange(system.n_particles) >= n_wall)
    frames = None
    if outdir is not None:
        box = ((0.0, cell.lx), (0.0, cell.centre_height), (0.0, cell.lz))
        group = np.concatenate([cell.wall_group, np.full(n_free, -1)])
        frames = Trajectory(outdir, group, box, s.output.contact_network)
        if resume:
            frames.resume(system.steps)
    runner = ChunkedRun(system, total, s.run.bin_steps, lambda rec: observe(rec, cell, n_free), out, guard, outdir, facts,
                        frames, s.output.trajectory_every, status=lambda rows: f"τ {rows['shear_stress'][-1]:.3g} Pa",
                        checkpoint_minutes=s.output.checkpoint_minutes, checkpoint_every=s.output.checkpoint_every,
                        started=t0)
    steps_before, t_run = system.steps, time.perf_counter()
    try:
        runner.run(progress)
    finally:
        if out is not None:
            out.close(complete=system.steps == total)
    run_seconds = time.perf_counter() - t_run
    series = runner.rows()
    summary, i0 = summarise(s, series, {**facts, "n_particles": n_free})
    summary["packing_seconds"] = facts["packing_seconds"]
    summary["wall_clock"] = runner.before + time.perf_counter() - t0
    summary["steps_per_second"] = (system.steps - steps_before) / run_seconds if run_seconds > 0 else None
    return ShearResult(summary=summary, series=series, steady_index=i0)


def summarise(s: ShearScenario, series: dict, facts: dict) -> tuple[dict, int | None]:
    """The summary of a shear run from its time series (the ledger from its last row) and
    facts (``solid_fraction``, ``n_particles``), and the first row of the steady window; a
    finished, interrupted or partial run alike."""
    tau = series["shear_stress"]
    # Steady where the wall's stress and the powder's kinetic energy both are: τ's noise can
    # hide the powder still gathering speed (a 0.2 ms run from rest was steady from its first
    # row by τ alone, its kinetic energy rising throughout).
    i0 = steady_state_start(tau, series["kinetic_energy"])
    window = slice(i0 if i0 is not None else len(tau) // 2, None)
    bin_time = s.run.bin_steps * s.run.dt
    slope, slope_err = trend(tau[window])
    j0 = equilibration_start(tau)
    tau_mean, tau_err = block_average(tau[window])
    sig_mean, _ = block_average(series["normal_stress"][window])
    bulk_mean, bulk_err = block_average(series["bulk_shear_stress"][window])
    led = {k: float(series[k][-1]) for k in series if k.startswith("dissipated_")}
    work, residual = float(series["work_external"][-1]), float(series["energy_residual"][-1])
    summary = {
        "solid_fraction": facts["solid_fraction"],
        "n_particles": facts["n_particles"],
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
        "energy_residual": residual / work if work != 0 else residual,
        "duration": float(series["time"][-1]),
    }
    return summary, i0


def report_run(s: ShearScenario, outdir: Path, series: dict, facts: dict) -> StudyResult:
    """Re-make the plot and the summary of a shear run from its files (``powderdamp report``)."""
    from .. import plots

    summary, _ = summarise(s, series, facts)
    plots.shear_stress(outdir / "shear_stress.png", series["time"], series["shear_stress"], summary)
    return StudyResult(summary, report(summary), ["shear_stress.png"])


def run(s: ShearScenario, ctx: RunContext) -> StudyResult:
    """The shear study: run, then write the time series, the plot of τ(t) and the summary."""
    from .. import plots, snapshot

    result = run_shear(s, progress=ctx.progress, series_file=ctx.outdir / "timeseries.h5", provenance=ctx.provenance,
                       outdir=ctx.outdir, resume=ctx.resume)
    write_series(ctx.outdir / "timeseries.csv", result.series)
    plots.shear_stress(ctx.outdir / "shear_stress.png", result.series["time"], result.series["shear_stress"], result.summary)
    snapshot.render(snapshot.read_frame(ctx.outdir / "final.vtp"), ctx.outdir / "snapshot.png", "speed",
                    f"Shear cell at t = {result.summary['duration']:.3g} s, coloured by speed")
    return StudyResult(result.summary, report(result.summary), ["timeseries.h5", "timeseries.csv", "shear_stress.png", "final.vtp", "snapshot.png"])


def report(s: dict) -> list[str]:
    """Terminal lines of a shear summary."""
    trend_ = f"trend {s['shear_stress_trend']:.3g} ± {s['shear_stress_trend_stderr']:.2g} Pa/s"
    if s["steady"]:
        steady = f"steady from {s['steady_from']:.3g} s, {trend_}"
    elif s["shear_stress_mean"] == 0.0 and s["shear_stress_stderr"] == 0.0:
        steady = "NOT steady: no stress on the top wall yet; run longer"
    else:
        steady = f"NOT steady: mean over the second half, {trend_}; run longer"
    lines = [f"shear stress  {s['shear_stress_mean']:.4g} ± {s['shear_stress_stderr']:.2g} Pa   ({steady})"]
    if s["equilibration_from"] is not None:
        lines.append(f"cross-check: pymbar detect_equilibration puts the start at {s['equilibration_from']:.3g} s")
    lines.append(f"normal stress {s['normal_stress_mean']:.4g} Pa;  bulk (Love–Weber) shear stress {s['bulk_shear_stress_mean']:.4g} ± {s['bulk_shear_stress_stderr']:.2g} Pa")
    speed = "" if s.get("steps_per_second") is None else f", {s['steps_per_second']:.4g} steps/s, {s['wall_clock']:.1f} s wall clock"
    lines.append(f"solid fraction {s['solid_fraction']:.4f}, {s['n_particles']} free particles{speed}")
    d = s["dissipated"]
    parts = ", ".join(f"{k} {v:.3g}" for k, v in d.items() if k != "total")
    lines.append(f"dissipated (J): {parts}; ledger residual {s['energy_residual']:.1e} of the wall work")
    return lines


STUDY = Study(
    name="shear",
    command="shear",
    scenario=ShearScenario,
    run=run,
    help="""Couette shear cell at constant volume (the paper's Figs. 2–6).

    Prints the steady shear stress on the top wall with its standard error (block averaging),
    writes the time series (CSV), a plot of τ(t) with the steady window, result.json and the
    resolved scenario.toml.""",
    default_out="runs/shear",
    characteristic=characteristic,
    estimate=estimate,
    resumable=True,
    report=report_run,
    report_columns=SERIES_COLUMNS,
)
