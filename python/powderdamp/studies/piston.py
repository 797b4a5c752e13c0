"""The piston damper (the paper's Section 3.3, Figs. 7–10), and the damper on a structure.

Geometry (one repeating unit of a piston, docs/piston.md): a box periodic in x and z of
``n_x × n_z`` wall-lattice pitches (``L = 2 n R_w``), closed by fixed particle walls whose
centres lie at ``y = 0`` and ``y_top = 2R_w + height``; a disc of wall particles across the
middle (``thickness`` rounded to whole lattice layers) with a round opening of clear diameter
``opening`` at its centre; free particles packed on both sides and in the opening at the
target solid fraction of the free volume (between the walls' tangent planes, less the disc).

Drives:
- ``prescribed`` (the paper): ``y(t) = y0 + A sin(2π f (t − t_s))`` after the settling time
  ``t_s``; the disc is held before.
- ``free``: the disc is a rigid body of mass M on a linear spring of natural frequency f_n
  (k = M (2π f_n)²), guided along y, held at y0 during settling and released at rest from
  ``initial_displacement`` X above the spring's rest position; it is integrated with the
  powder (engine: ``Motion::Spring``).

Per cycle (prescribed: periods of the drive after settling; free: between successive upper
turning points): the energy the powder took, the loop integral ``E = −∮ F dy`` of the force F
of the powder on the disc (bin means times the disc's travel per bin), checked against the
energy ledger's dissipation over the same window (``loop_area_vs_ledger``); the equivalent
viscous damping ``c_eq = E/(π ω A²)`` and the loss factor ``η = E/(2π U)``, with U the peak
elastic energy: ½ k' A² from the in-phase part k' of the powder's force (prescribed), ½ k X²
of the spring (free). The first cycle after settling is reported apart. The free drive adds
the logarithmic decrement of the turning points, ``δ = ln(x_0/x_N)/N``, the damping ratio
``ζ = δ/√(4π² + δ²)``, and both for the same structure without powder.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import model_validator

from .._core import ParameterError
from ..config import ContactModel, Material
from ..geometry import Cell, layer, pack_free, perforated_plate
from ..options import MAX_RUN_STEPS, FieldProblem, Scenario, Section, option
from ..outputs import write_csv
from ..preflight import Characteristic, free_particles
from ..preflight import estimate as preflight_estimate
from ..run_guard import RunGuard
from ..runloop import ChunkedRun, resume_from
from ..series import SeriesFile
from ..system import MECHANISMS, Domain, System, fixed, sinusoid, spring
from ..trajectory import Trajectory
from .base import RunContext, Study, StudyResult
from .sections import MIN_RADIUS, OutputOptions, PowderOptions, check_box

BOTTOM, TOP, DISC = 0, 1, 2


class PistonCellOptions(Section):
    """The container (section ``[cell]``)."""

    n_x: int = option(8, "1", ge=3)
    """Wall-lattice pitches along x (L_x = 2 n_x wall_radius)."""
    n_z: int = option(8, "1", ge=3)
    """Wall-lattice pitches along z (L_z = 2 n_z wall_radius)."""
    wall_radius: float = option(50e-6, "m", ge=MIN_RADIUS)
    """Radius R_w of the wall and disc particles."""
    height: float = option(1.2e-3, "m", gt=0)
    """Distance between the planes tangent to the bottom and top walls."""


class DiscOptions(Section):
    """The moving disc (section ``[disc]``)."""

    thickness: float = option(100e-6, "m", gt=0)
    """Thickness of the disc, rounded to whole layers of wall particles (2 R_w each, at least one)."""
    opening: float = option(0.4e-3, "m", ge=0)
    """Clear diameter of the round opening at the disc's centre (0: no opening)."""


class MotionOptions(Section):
    """How the disc moves (section ``[motion]``)."""

    drive: Literal["prescribed", "free"] = option("prescribed")
    """prescribed: sinusoidal motion (the paper); free: a mass on a spring released from a displacement."""
    frequency: float = option(700.0, "Hz", gt=0)
    """Frequency f of the prescribed motion."""
    amplitude: float = option(25e-6, "m", gt=0)
    """Amplitude A of the prescribed motion."""
    cycles: int = option(4, "1", ge=2)
    """Cycles to run after settling (prescribed: of the drive; free: natural periods); the first is reported apart."""
    settle: float = option(0.5e-3, "s", ge=0)
    """Settling time before the disc moves (held at its place)."""
    settle_speed: float = option(0.05, "m/s", ge=0)
    """Speed of the free particles at the start of the settling, in random directions (zero
    net momentum): they collide and stick into an adhesive network before the disc moves."""
    mass: float = option(1e-3, "kg", gt=0)
    """Free drive: mass M of the disc and the structure it damps (a gram: heavy against the
    powder's resisting force of tens of mN, so that it rings down over a few cycles; the disc
    particles alone weigh 0.07 mg and are stopped at once)."""
    natural_frequency: float = option(700.0, "Hz", gt=0)
    """Free drive: natural frequency f_n of the structure without powder (k = M (2π f_n)²)."""
    initial_displacement: float = option(25e-6, "m", gt=0)
    """Free drive: displacement X of the disc from the spring's rest position at release."""


class PistonRunOptions(Section):
    """Time stepping and recording (section ``[run]``)."""

    dt: float = option(2e-9, "s", gt=0)
    """Time step."""
    bins_per_cycle: int = option(400, "rows per cycle", ge=16)
    """Recorded rows per cycle (forces are averaged over a row); at most the steps of a cycle."""


class PistonScenario(Scenario):
    """A piston run: ``study = "piston"``."""

    study: Literal["piston"] = "piston"
    """The study."""
    cell: PistonCellOptions = PistonCellOptions()
    disc: DiscOptions = DiscOptions()
    motion: MotionOptions = MotionOptions()
    powder: PowderOptions = PowderOptions()
    material: Material = Material()
    contact: ContactModel = ContactModel()
    run: PistonRunOptions = PistonRunOptions()
    output: OutputOptions = OutputOptions()

    @model_validator(mode="after")
    def _geometry_fits(self) -> "PistonScenario":
        c, d, m = self.cell, self.disc, self.motion
        rw = c.wall_radius
        check_box(c.n_x, c.n_z, rw, self.powder, self.contact, self.material)
        steps = (m.settle + (m.cycles + 1) * self.period()) / self.run.dt
        if steps > MAX_RUN_STEPS:
            key = "motion.frequency" if m.drive == "prescribed" else "motion.natural_frequency"
            raise FieldProblem(key, f"gives a run of {steps:.3g} steps (settling and {m.cycles} cycles of {self.period():.3g} s at dt = {self.run.dt} s), more than {MAX_RUN_STEPS:.0e}: raise it or run fewer cycles")
        side = min(c.n_x, c.n_z) * 2 * rw
        if d.opening > side - 2 * rw:
            raise FieldProblem("disc.opening", f"= {d.opening} m leaves no disc: at most {side - 2 * rw:.3g} m in this box")
        chamber = 0.5 * (c.height - disc_layers(d, rw) * 2 * rw)
        need = 2 * self.powder.largest_radius() + (m.amplitude if m.drive == "prescribed" else m.initial_displacement)
        if chamber < need:
            travel = "amplitude" if m.drive == "prescribed" else "initial displacement"
            height = c.height + 2 * (need - chamber)
            raise FieldProblem("cell.height", f"= {c.height} m leaves {chamber:.3g} m on each side of the disc, less than a particle diameter "
                                              f"plus the disc's travel, its {travel} ({need:.3g} m): raise it to at least {height:.3g} m, or lower the {travel}")
        return self

    def period(self) -> float:
        m = self.motion
        return 1.0 / (m.frequency if m.drive == "prescribed" else m.natural_frequency)


FREE_DRIVE_KEYS = ("motion.mass", "motion.natural_frequency", "motion.initial_displacement")
PRESCRIBED_DRIVE_KEYS = ("motion.frequency", "motion.amplitude")


def inert_keys(s: PistonScenario) -> dict[str, str]:
    """The keys of the drive not chosen (``motion.drive``), which the runs do not read."""
    prescribed = s.motion.drive == "prescribed"
    keys = FREE_DRIVE_KEYS if prescribed else PRESCRIBED_DRIVE_KEYS
    why = f"`motion.drive` is \"{s.motion.drive}\", which does not read it (it belongs to the {'free' if prescribed else 'prescribed'} drive)"
    return {k: why for k in keys}


def refuse(s: PistonScenario, name_of=lambda key: key) -> None:
    """What the checks before a run refuse beyond the time step's checks (after them, so that
    a drive too fast is named as such): more rows a cycle than it has steps (a row is at least
    a step: it was capped silently)."""
    per_cycle = s.period() / s.run.dt
    if s.run.bins_per_cycle > per_cycle:
        raise ParameterError(f"`{name_of('run.bins_per_cycle')}` = {s.run.bins_per_cycle} rows is more than the {per_cycle:.4g} steps "
                             f"of a cycle at `{name_of('run.dt')}` = {s.run.dt} s: at most {int(per_cycle)}")


def characteristic(s: PistonScenario) -> Characteristic:
    """The mean free radius and the faster of the disc's peak speed (2πfA, free drive 2πf_n X)
    and the particles' settling speed (`motion.settle_speed`: at 100 m/s the run exited 0 with
    a residual of −194 times the disc's work, and nothing checked it)."""
    m = s.motion
    smallest = min(s.powder.smallest_radius(), s.cell.wall_radius)
    if m.drive == "prescribed":
        v, keys = 2 * math.pi * m.frequency * m.amplitude, ("motion.frequency", "motion.amplitude")
    else:
        v, keys = 2 * math.pi * m.natural_frequency * m.initial_displacement, ("motion.natural_frequency", "motion.initial_displacement")
    if m.settle_speed > v:
        v, keys = m.settle_speed, ("motion.settle_speed",)
    return Characteristic(s.powder.mean_radius, v, keys, smallest_radius=smallest)


def estimate(s: PistonScenario, name_of=lambda key: key) -> dict:
    """Particle counts, steps and the estimated wall clock (:func:`preflight.estimate`)."""
    pc = build_cell(s)
    n = free_particles(pc.cell.free_volume, s.powder.solid_fraction, s.powder.size_distribution(), name_of,
                       ("cell.n_x", "cell.n_z", "cell.height"))
    return preflight_estimate(n, len(pc.cell.wall_positions), rows_of(s) * steps_of(s)[1])


def disc_layers(d: DiscOptions, wall_radius: float) -> int:
    return max(1, int(round(d.thickness / (2 * wall_radius))))


@dataclass
class PistonCell:
    """The container, the disc and where they are."""

    cell: Cell
    disc_area: float
    """Area of the disc's face (box cross-section less the opening), m²."""
    y0: float
    """Height of the disc's centre, m."""


def build_cell(s: PistonScenario) -> PistonCell:
    c, d = s.cell, s.disc
    rw = c.wall_radius
    y_top = 2 * rw + c.height
    y0 = 0.5 * y_top
    walls = [layer(c.n_x, c.n_z, rw, 0.0), layer(c.n_x, c.n_z, rw, y_top)]
    disc = perforated_plate(c.n_x, c.n_z, rw, y0, disc_layers(d, rw), d.opening)
    positions = np.vstack([*walls, disc])
    groups = np.concatenate([np.full(len(walls[0]), BOTTOM), np.full(len(walls[1]), TOP), np.full(len(disc), DISC)])
    lx, lz = c.n_x * 2 * rw, c.n_z * 2 * rw
    cell = Cell(lx=lx, lz=lz, y_lo=rw, y_hi=y_top - rw, wall_positions=positions, wall_radius=rw, wall_group=groups.astype(np.int64))
    return PistonCell(cell=cell, disc_area=lx * lz - math.pi * 0.25 * d.opening**2, y0=y0)


def spring_stiffness(s: PistonScenario) -> float:
    """Stiffness of the free drive's spring, k = M (2π f_n)², N/m."""
    return s.motion.mass * (2 * math.pi * s.motion.natural_frequency) ** 2


def steps_of(s: PistonScenario) -> tuple[int, int, int]:
    """Settling rows, steps per row and rows per cycle: the settling and a cycle are whole
    numbers of rows (a cycle within one row of the period)."""
    per_cycle = s.period() / s.run.dt
    bin_steps = max(1, int(round(per_cycle / s.run.bins_per_cycle)))
    return int(round(s.motion.settle / s.run.dt / bin_steps)), bin_steps, max(1, int(round(per_cycle / bin_steps)))


def rows_of(s: PistonScenario) -> int:
    """Rows a run records after its first (each ``bin_steps`` steps, :func:`steps_of`): the
    settling, then with the prescribed drive a quarter period to the first upper turning point
    and the cycles; with the free drive a cycle more, room for the last turning point of a
    damped, slower oscillation."""
    settle_rows, _, rows_per_cycle = steps_of(s)
    if s.motion.drive == "prescribed":
        return settle_rows + int(round(rows_per_cycle / 4)) + s.motion.cycles * rows_per_cycle + 1
    return settle_rows + (s.motion.cycles + 1) * rows_per_cycle


def settling_velocities(n: int, speed: float, seed: int) -> np.ndarray:
    """``n`` velocities of magnitude ``speed`` in random directions (seeded), less their mean
    so that the powder has no net momentum, m/s."""
    if n == 0 or speed == 0:
        return np.zeros((n, 3))
    d = np.random.default_rng([seed, 1]).normal(size=(n, 3))
    v = speed * d / np.linalg.norm(d, axis=1, keepdims=True)
    return v - v.mean(axis=0) if n > 1 else v


def build_system(s: PistonScenario, empty: bool = False, progress: bool = False):
    """The engine system: container, disc with its drive, and the powder (none if ``empty``)."""
    pc = build_cell(s)
    fraction = 0.0 if empty else s.powder.solid_fraction
    packing, achieved = pack_free(pc.cell, fraction, s.powder.size_distribution(), s.powder.seed, progress)
    settle_rows, bin_steps, _ = steps_of(s)
    t_s = settle_rows * bin_steps * s.run.dt
    m = s.motion
    if m.drive == "prescribed":
        drive = sinusoid(1, m.amplitude, m.frequency, start=t_s)
    else:
        drive = spring(1, m.mass, spring_stiffness(s), rest=-m.initial_displacement, start=t_s)
    cell = pc.cell
    n_wall = len(cell.wall_positions)
    velocities = np.zeros((n_wall + len(packing.radii), 3))
    velocities[n_wall:] = settling_velocities(len(packing.radii), m.settle_speed, s.powder.seed)
    system = System(
        np.vstack([cell.wall_positions, packing.positions]),
        np.concatenate([np.full(len(cell.wall_positions), cell.wall_radius), packing.radii]),
        velocities=velocities,
        group_index=np.concatenate([cell.wall_group, np.full(len(packing.radii), -1)]),
        groups=[fixed(), fixed(), drive],
        domain=Domain(lo=(0.0, 0.0, 0.0), hi=(cell.lx, 0.0, cell.lz), periodic=(True, False, True)),
        materials=[s.material],
        model=s.contact,
        dt=s.run.dt,
        # Checked before the run (preflight) at the smallest radius the powder draws; the
        # system warns again only where the packing drew a smaller one (a lognormal's tail).
        warn_time_step=s.powder.drew_below_smallest(packing.radii),
    )
    return system, pc, achieved, len(packing.radii)


def observe(rec: dict) -> dict:
    """The disc's time series (SI) from the engine's records."""
    d = {
        "time": rec["time"],
        "disc_position": rec["group_displacement"][:, DISC, 1],
        "disc_velocity": rec["group_velocity"][:, DISC, 1],
        "disc_force": rec["group_force"][:, DISC, 1],
        "structure_energy": rec["structure_energy"][:, DISC],
        "work_external": rec["work_external"],
        "kinetic_energy": rec["kinetic_translational"] + rec["kinetic_rotational"],
        "stored_energy": rec["stored_normal"] + rec["stored_hamaker"] + rec["stored_tangential"],
        "energy_residual": rec["energy_residual"],
    }
    for m in MECHANISMS:
        d[f"dissipated_{m}"] = rec[f"dissipated_{m}"]
    d["dissipated"] = sum(d[f"dissipated_{m}"] for m in MECHANISMS)
    return d


SERIES_COLUMNS = {
    "time": "time_s", "disc_position": "disc_position_m", "disc_velocity": "disc_velocity_m_per_s",
    "disc_force": "disc_force_N", "structure_energy": "structure_energy_J", "work_external": "work_external_J",
    "kinetic_energy": "kinetic_energy_J", "stored_energy": "stored_energy_J", "energy_residual": "energy_residual_J",
    "dissipated": "dissipated_J", **{f"dissipated_{m}": f"dissipated_{m}_J" for m in MECHANISMS},
}
"""Column names (with units) of the piston's time series CSV."""


def write_series(path: Path, series: dict) -> Path:
    """Write the piston's time series as CSV with unit-bearing column names."""
    return write_csv(path, {SERIES_COLUMNS[k]: v for k, v in series.items()})


def loop_work(series: dict, i0: int, i1: int) -> float:
    """Work of the disc on the powder between rows i0 and i1, −Σ F̄ Δy (bin-mean force of the
    powder on the disc times the disc's travel over the bin), J."""
    y = series["disc_position"]
    f = series["disc_force"]
    return float(-np.sum(f[i0 + 1 : i1 + 1] * np.diff(y[i0 : i1 + 1])))


def cycle_windows(s: PistonScenario, series: dict, settle_rows: int, rows_per_cycle: int) -> list[tuple[int, int]]:
    """Row windows of the cycles, from one upper turning point of the disc to the next, where
    the disc is at rest and the powder's kinetic energy lowest: a quarter period after the
    release, then every period (prescribed), or between successive maxima of the disc's
    position from the release on (free)."""
    n = len(series["time"])
    if s.motion.drive == "prescribed":
        first = settle_rows + int(round(rows_per_cycle / 4))
        ends = [first + k * rows_per_cycle for k in range(s.motion.cycles + 1)]
        return [(a, b) for a, b in zip(ends[:-1], ends[1:]) if b < n]
    peaks = turning_points(series["disc_position"], settle_rows)
    return list(zip(peaks[:-1], peaks[1:]))[: s.motion.cycles]


def turning_points(y: np.ndarray, first: int) -> list[int]:
    """Rows (from ``first`` on) where y has an upper turning point (a local maximum); the
    release row counts as the first."""
    peaks = [first]
    for i in range(first + 1, len(y) - 1):
        if y[i] > y[i - 1] and y[i] >= y[i + 1]:
            peaks.append(i)
    return peaks


def log_decrement(y: np.ndarray, rest: float, peaks: list[int]) -> float | None:
    """δ = ln(x_0/x_N)/N over the turning points, x = y − rest; None without two positive ones."""
    x = [y[i] - rest for i in peaks]
    x = [v for v in x if v > 0]
    if len(x) < 2:
        return None
    return math.log(x[0] / x[-1]) / (len(x) - 1)


def damping_ratio(delta: float | None) -> float | None:
    return None if delta is None else delta / math.sqrt(4 * math.pi**2 + delta**2)


def in_phase_stiffness(series: dict, i0: int, i1: int, omega: float, t_start: float, amplitude: float) -> float:
    """k' of the powder's resisting force −F ≈ k' y + c ẏ over rows i0..i1 (least squares on
    sin and cos of the drive's phase), N/m."""
    t = series["time"][i0 + 1 : i1 + 1] - 0.5 * (series["time"][1] - series["time"][0])
    phase = omega * (t - t_start)
    a = np.column_stack([np.sin(phase), np.cos(phase), np.ones_like(phase)])
    coef, *_ = np.linalg.lstsq(a, -series["disc_force"][i0 + 1 : i1 + 1], rcond=None)
    return float(coef[0] / amplitude)


def analyse(s: PistonScenario, series: dict, settle_rows: int, rows_per_cycle: int, extra: dict) -> dict:
    """Per-cycle energies, damping figures and the ledger check."""
    windows = cycle_windows(s, series, settle_rows, rows_per_cycle)
    m = s.motion
    d = series["dissipated"]
    energies, ledgers, checks, amps, mech = [], [], [], [], []
    for i0, i1 in windows:
        e = loop_work(series, i0, i1)
        led = float(d[i1] - d[i0])
        energies.append(e)
        ledgers.append(led)
        checks.append((e - led) / led if led != 0 else (0.0 if e == 0 else math.inf))
        y = series["disc_position"][i0 : i1 + 1]
        amps.append(0.5 * float(y.max() - y.min()))
        mech.append({k: float(series[f"dissipated_{k}"][i1] - series[f"dissipated_{k}"][i0]) for k in MECHANISMS})
    later = energies[1:]
    # Over all the cycles after the first together, the powder's energies at the windows' ends
    # cancel but for the first and the last: the loop's area against what the ledger booked.
    booked = sum(ledgers[1:])
    overall = (sum(later) - booked) / booked if later and booked != 0 else None
    omega = 2 * math.pi / s.period()
    mean = float(np.mean(later)) if later else None
    stderr = float(np.std(later, ddof=1) / math.sqrt(len(later))) if len(later) > 1 else None
    amp = float(np.mean(amps[1:])) if len(amps) > 1 else (amps[0] if amps else None)
    c_eq = mean / (math.pi * omega * amp**2) if mean is not None and amp else None
    if m.drive == "prescribed" and len(windows) > 1:
        settle_rows, bin_steps, _ = steps_of(s)
        t_s = settle_rows * bin_steps * s.run.dt
        k_in = in_phase_stiffness(series, windows[1][0], windows[-1][1], omega, t_s, m.amplitude)
        u = 0.5 * k_in * m.amplitude**2
    else:
        k_in = None
        u = 0.5 * extra.get("stiffness", 0.0) * amp**2 if amp else 0.0
    loss = mean / (2 * math.pi * u) if mean is not None and u > 0 else None
    per_cycle = {k: float(np.mean([c[k] for c in mech[1:]])) for k in MECHANISMS} if len(mech) > 1 else {k: 0.0 for k in MECHANISMS}
    per_cycle["total"] = sum(per_cycle.values())
    return {
        "energy_first_cycle": energies[0] if energies else None,
        "energy_per_cycle": later,
        "energy_per_cycle_mean": mean,
        "energy_per_cycle_stderr": stderr,
        "loop_area_vs_ledger": checks[1:],
        "loop_area_vs_ledger_first_cycle": checks[0] if checks else None,
        "loop_area_vs_ledger_overall": overall,
        "amplitude": amp,
        "equivalent_damping": c_eq,
        "in_phase_stiffness": k_in,
        "loss_factor": loss,
        "dissipated": per_cycle,
    }


def simulate(s: PistonScenario, progress: bool = False, empty: bool = False, series_file: Path | None = None,
             provenance: dict | None = None, outdir: Path | None = None, resume: bool = False) -> tuple[dict, dict]:
    """Settle, drive and record; the time series and facts about the run. With
    ``series_file``, every chunk of the time series is appended there as it comes (HDF5,
    :mod:`powderdamp.series`); the run guards (:mod:`powderdamp.run_guard`) check every chunk.
    With ``outdir`` the run is checkpointed there (:mod:`powderdamp.runloop`) and, with
    ``resume``, continues from its checkpoint."""
    t0 = time.perf_counter()
    pc = build_cell(s)
    n_wall = len(pc.cell.wall_positions)
    settle_rows, bin_steps, rows_per_cycle = steps_of(s)
    rows = rows_of(s)
    if resume:
        system, out, facts = resume_from(outdir, series_file, SERIES_COLUMNS, s.material, s.contact)
    else:
        STUDY.preflight(s)  # the time step's checks, then the study's own (refuse)
        system, pc, achieved, n_free = build_system(s, empty=empty, progress=progress)
        facts = {"solid_fraction": achieved, "n_particles": n_free}
        out = SeriesFile(series_file, SERIES_COLUMNS, {**(provenance or {}), **facts}) if series_file is not None else None
    guard = RunGuard(system, 0.0, pc.cell.centre_height, np.arange(system.n_particles) >= n_wall)
    frames = None
    if outdir is not None and not empty:
        box = ((0.0, pc.cell.lx), (0.0, pc.cell.centre_height), (0.0, pc.cell.lz))
        group = np.concatenate([pc.cell.wall_group, np.full(system.n_particles - n_wall, -1)])
        frames = Trajectory(outdir, group, box, s.output.contact_network)
        if resume:
            frames.resume(system.steps)
    runner = ChunkedRun(system, rows * bin_steps, bin_steps, observe, out, guard, outdir, facts, frames, s.output.trajectory_every,
                        status=lambda r: f"disc {1e6 * r['disc_position'][-1]:+.1f} µm, force {1e3 * r['disc_force'][-1]:+.3g} mN",
                        checkpoint_minutes=s.output.checkpoint_minutes, checkpoint_every=s.output.checkpoint_every,
                        started=t0)
    if not resume:  # row 0: the start (row i is the state after i·bin_steps steps; row settle_rows the release)
        first = observe(system.sample())
        out.append(first) if out is not None else runner.kept.append(first)
    try:
        runner.run(progress)
    finally:
        if out is not None:
            out.close(complete=system.steps == rows * bin_steps)
    series = runner.rows()
    facts = {
        "solid_fraction": runner.attrs["solid_fraction"],
        "n_particles": runner.attrs["n_particles"],
        "earlier_seconds": runner.before,
        "disc_area": pc.disc_area,
        "settle_rows": settle_rows,
        "rows_per_cycle": rows_per_cycle,
        "bin_steps": bin_steps,
        "ledger": system.ledger(),
        "seconds": runner.before + time.perf_counter() - t0,
    }
    if s.motion.drive == "free":
        facts["mass"] = s.motion.mass
        facts["stiffness"] = spring_stiffness(s)
    return series, facts


def run(s: PistonScenario, ctx: RunContext) -> StudyResult:
    """The piston study: settle, drive, analyse; writes the time series, Figs. 8 and 9 (and
    the decay with and without powder for the free drive)."""
    from .. import plots, snapshot

    t0 = time.perf_counter()
    series, facts = simulate(s, progress=ctx.progress, series_file=ctx.outdir / "timeseries.h5", provenance=ctx.provenance,
                             outdir=ctx.outdir, resume=ctx.resume)
    summary = {
        "solid_fraction": facts["solid_fraction"],
        "n_particles": facts["n_particles"],
        "drive": s.motion.drive,
        **analyse(s, series, facts["settle_rows"], facts["rows_per_cycle"], facts),
    }
    files = ["timeseries.h5", "timeseries.csv", "disc_motion.png", "force_loop.png", "final.vtp", "snapshot.png"]
    snapshot.render(snapshot.read_frame(ctx.outdir / "final.vtp"), ctx.outdir / "snapshot.png", "speed", "Piston unit at the end of the run, coloured by speed")
    if s.motion.drive == "free":
        empty, _ = simulate(s, empty=True)
        empty_ratio = damping_ratio(free_log_decrement(s, empty, facts["settle_rows"]))
        summary.update(free_drive_summary(s, series, facts["settle_rows"], empty_ratio))
        plots.free_decay(ctx.outdir / "decay.png", series, empty, -s.motion.initial_displacement, summary)
        files.append("decay.png")
    led = facts["ledger"]
    summary["energy_residual"] = led["residual"] / led["work_external"] if led["work_external"] else led["residual"]
    summary["wall_clock"] = facts["earlier_seconds"] + time.perf_counter() - t0
    write_series(ctx.outdir / "timeseries.csv", series)
    r0 = facts["settle_rows"]
    plots.disc_motion(ctx.outdir / "disc_motion.png", series, r0)
    windows = cycle_windows(s, series, r0, facts["rows_per_cycle"])
    plots.force_loop(ctx.outdir / "force_loop.png", series, windows, facts["disc_area"], summary)
    return StudyResult(summary, report(summary), files)


def free_log_decrement(s: PistonScenario, series: dict, settle_rows: int) -> float | None:
    """The free drive's logarithmic decrement over its turning points after the release."""
    x = series["disc_position"]
    return log_decrement(x, -s.motion.initial_displacement, turning_points(x, settle_rows)[: s.motion.cycles + 1])


def free_drive_summary(s: PistonScenario, series: dict, settle_rows: int, damping_ratio_empty: float | None) -> dict:
    """The free drive's keys of a summary: decrement, damping ratios, mass and stiffness."""
    delta = free_log_decrement(s, series, settle_rows)
    return {"log_decrement": delta, "damping_ratio": damping_ratio(delta), "damping_ratio_empty": damping_ratio_empty,
            "mass": s.motion.mass, "stiffness": spring_stiffness(s)}


def report_run(s: PistonScenario, outdir: Path, series: dict, facts: dict) -> StudyResult:
    """Re-make the plots and the summary of a piston run from its files (``powderdamp report``);
    the free drive's comparison without powder is taken from result.json when there is one."""
    from .. import plots

    settle_rows, bin_steps, rows_per_cycle = steps_of(s)
    pc = build_cell(s)
    extra = {"stiffness": spring_stiffness(s)} if s.motion.drive == "free" else {}
    summary = {"solid_fraction": facts["solid_fraction"], "n_particles": facts["n_particles"], "drive": s.motion.drive,
               **analyse(s, series, settle_rows, rows_per_cycle, extra)}
    if s.motion.drive == "free":
        old = outdir / "result.json"
        empty = json.loads(old.read_text()).get("damping_ratio_empty") if old.exists() else None
        summary.update(free_drive_summary(s, series, settle_rows, empty))
    work, residual = float(series["work_external"][-1]), float(series["energy_residual"][-1])
    summary["energy_residual"] = residual / work if work else residual
    summary["wall_clock"] = None
    plots.disc_motion(outdir / "disc_motion.png", series, settle_rows)
    plots.force_loop(outdir / "force_loop.png", series, cycle_windows(s, series, settle_rows, rows_per_cycle), pc.disc_area, summary)
    return StudyResult(summary, report(summary), ["disc_motion.png", "force_loop.png"])


def report(s: dict) -> list[str]:
    """Terminal lines of a piston summary."""
    def g(v, fmt=".4g"):
        return "–" if v is None else format(v, fmt)

    err = "" if s["energy_per_cycle_stderr"] is None else f" ± {s['energy_per_cycle_stderr']:.2g}"
    checks = ", ".join(f"{100 * c:+.2f} %" for c in s["loop_area_vs_ledger"])
    lines = [
        f"energy per cycle {g(s['energy_per_cycle_mean'])}{err} J over {len(s['energy_per_cycle'])} cycles (first cycle {g(s['energy_first_cycle'])} J, reported apart)",
        f"loop area vs ledger dissipation per cycle: {checks or '–'}",
        f"equivalent viscous damping {g(s['equivalent_damping'])} N s/m, loss factor {g(s['loss_factor'])}, amplitude {g(s['amplitude'])} m",
    ]
    if s["drive"] == "free":
        lines.append(f"free decay: log decrement {g(s['log_decrement'])}, damping ratio {g(s['damping_ratio'])} (without powder {g(s['damping_ratio_empty'])})")
        if s["log_decrement"] is None:
            lines.append("no oscillation: the disc came to rest without a second turning point (overdamped by the powder); a heavier or stiffer structure rings down")
    d = s["dissipated"]
    lines.append("dissipated per cycle (J): " + ", ".join(f"{k} {v:.3g}" for k, v in d.items() if k != "total"))
    lines.append(f"solid fraction {s['solid_fraction']:.4f}, {s['n_particles']} free particles, ledger residual {s['energy_residual']:.1e} of the disc's work, {g(s['wall_clock'], '.1f')} s wall clock")
    return lines


STUDY = Study(
    name="piston",
    command="piston",
    scenario=PistonScenario,
    run=run,
    help="""Piston damper: a perforated disc driven through the powder (the paper's Figs. 7–10).

    Prints the energy dissipated per cycle (loop integral of the disc force, checked against
    the energy ledger), the equivalent viscous damping and the loss factor; with --drive free,
    the logarithmic decrement and damping ratio of the disc on its spring, with and without
    powder. Writes the time series (CSV), disc position and force against time (Fig. 8),
    force per disc area against position (Fig. 9), result.json and scenario.toml.""",
    default_out="runs/piston",
    cli_names={"disc.thickness": "--disc-thickness", "cell.height": "--height"},
    characteristic=characteristic,
    inert_keys=inert_keys,
    refuse=refuse,
    resumable=True,
    report=report_run,
    report_columns=SERIES_COLUMNS,
    estimate=estimate,
)
