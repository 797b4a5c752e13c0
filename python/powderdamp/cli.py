"""The ``powderdamp`` command line.

Every study takes ``--json`` and then prints one machine-readable object (SI units) on
standard output; figures and CSV files go to ``--out``.
"""

from __future__ import annotations

import contextlib
import functools
import sys
import warnings

import click

from . import _core
from .outputs import run_dir, to_json, write_csv, write_json


def _friendly_errors(fn):
    """Turn engine and parameter errors into a one-line message and exit status 2."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except (_core.ParameterError, ValueError) as e:
            raise click.UsageError(str(e)) from None
        except _core.SimulationError as e:
            raise click.ClickException(str(e)) from None

    return wrapper


@contextlib.contextmanager
def _warnings_to_stderr():
    """Print each distinct warning once, on standard error, as soon as it is raised."""
    seen = set()

    def show(message, category, filename, lineno, file=None, line=None):
        if str(message) not in seen:
            seen.add(str(message))
            click.echo(f"warning: {message}", err=True)

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = show
        yield


def _speeds(ctx, param, value):
    if value is None:
        return None
    try:
        speeds = [float(v) for v in value.split(",") if v.strip()]
    except ValueError:
        raise click.BadParameter(f"expected a comma-separated list of speeds in m/s, got '{value}'") from None
    if not speeds:
        raise click.BadParameter("give at least one speed")
    return speeds


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="powderdamp")
def main():
    """powderdamp: particle dynamics of adhesive powders for powder dampers (SI units)."""


@main.command()
@click.option("--velocity", type=float, default=0.22, show_default=True, help="Relative approach speed V, m/s.")
@click.option("--velocities", callback=_speeds, default=None, help="Several speeds V1,V2,... (m/s): one run each, plus a plot of restitution against speed.")
@click.option("--angle", type=float, default=0.0, show_default=True, help="Impact angle from the line of centres, degrees, in [0, 90).")
@click.option("--gamma-a", type=float, default=0.32, show_default=True, help="Energy release rate while the contact advances, Γa, J/m².")
@click.option("--gamma-r", type=float, default=3.2, show_default=True, help="Energy release rate while the contact recedes, Γr ≥ Γa, J/m².")
@click.option("--hysteresis", type=click.Choice(["switch", "pinned"]), default="switch", show_default=True, help="switch: the paper's Γa/Γr switch on the sign of dα/dt; pinned: contact edge pinned between the two JKR curves.")
@click.option("--separation", type=click.Choice(["alpha_f", "pull_off_force"]), default="alpha_f", show_default=True, help="Break below −α_f(Γr) (paper) or where the force reaches −Pc (LAMMPS).")
@click.option("--dt", type=float, default=2e-9, show_default=True, help="Time step, s.")
@click.option("--out", "out", type=click.Path(file_okay=False), default="runs/collide", show_default=True, help="Output directory (CSV history, plots, result.json).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object (a list for --velocities) instead of a table.")
@_friendly_errors
def collide(velocity, velocities, angle, gamma_a, gamma_r, hysteresis, separation, dt, out, as_json):
    """Single collision of two identical spheres (the paper's Fig. 1).

    Reports whether the pair stuck, normal and tangential restitution, rebound spin (rad/s),
    maximum approach (m), contact duration (s) and the energy dissipated by mechanism (J);
    writes the contact history (CSV) and the loop P/Pc against α/α_f (Pc, α_f of Γr; in µN
    against nm without adhesion).
    """
    from . import plots
    from .collision import collide as run_collision

    speeds = velocities or [velocity]
    outdir = run_dir(out)
    results = []
    with _warnings_to_stderr():
        for v in speeds:
            r = run_collision(
                velocity=v, angle=angle, gamma_a=gamma_a, gamma_r=gamma_r, hysteresis=hysteresis, separation=separation, dt=dt
            )
            results.append(r)
            h = r.history
            name = "history.csv" if len(speeds) == 1 else f"history_V{v:g}.csv"
            columns = {
                "time_s": h["time"],
                "alpha_m": h["probe_alpha"][:, 0],
                "normal_force_N": h["probe_normal_force"][:, 0],
                "tangential_force_N": h["probe_tangential_force"][:, 0],
                "contact_radius_m": h["probe_contact_radius"][:, 0],
                "in_contact": h["probe_in_contact"][:, 0],
            }
            if r.pull_off_force > 0:  # normalised columns exist only with adhesion
                columns["P_over_Pc"] = h["probe_normal_force"][:, 0] / r.pull_off_force
                columns["alpha_over_alpha_f"] = h["probe_alpha"][:, 0] / r.alpha_f
            write_csv(outdir / name, columns)
    c = results[0].constants
    plots.force_approach_loop(outdir / "loop.png", results, gamma_a, gamma_r, c["r_star"], c["e_star"])
    if len(results) > 1:
        plots.restitution_vs_speed(outdir / "restitution.png", results)
    summaries = [r.summary() for r in results]
    payload = summaries if velocities else summaries[0]
    write_json(outdir / "result.json", payload)
    if as_json:
        click.echo(to_json(payload))
        return
    click.echo(f"{'V (m/s)':>9} {'stuck':>6} {'e':>8} {'e_t':>8} {'spin (rad/s)':>13} {'α_max (m)':>11} {'t_c (s)':>10} {'dissipated (J)':>15} {'residual':>9}")
    for s in summaries:
        et = "-" if s["tangential_restitution"] is None else f"{s['tangential_restitution']:.4f}"
        click.echo(
            f"{s['velocity']:9.4g} {str(s['stuck']):>6} {s['restitution']:8.4f} {et:>8} {s['rebound_spin']:13.4g} "
            f"{s['max_approach']:11.4g} {s['contact_duration']:10.4g} {s['dissipated']['total']:15.4g} {s['energy_residual']:9.1e}"
        )
    click.echo(f"wrote {outdir}/ (history CSV, loop.png{', restitution.png' if len(results) > 1 else ''}, result.json)")


def _shear_options(fn):
    opts = [
        click.option("--solid-fraction", type=float, default=None, help="Target solid fraction (free-particle volume / volume between the wall planes) [0.5]."),
        click.option("--gamma-a", type=float, default=None, help="Γa, J/m² [0.32]."),
        click.option("--gamma-r", type=float, default=None, help="Γr, J/m² [3.2]."),
        click.option("--hysteresis", type=click.Choice(["switch", "pinned"]), default=None, help="Hysteresis mode [switch]."),
        click.option("--friction", type=float, default=None, help="Sliding friction coefficient μ [0.3]."),
        click.option("--wall-speed", type=float, default=None, help="Speed of the top wall along x, m/s [0.1]."),
        click.option("--gap", type=float, default=None, help="Distance between the wall planes, m [5e-4]."),
        click.option("--teeth", type=int, default=None, help="Teeth per wall (0: smooth walls) [0]."),
        click.option("--tooth-height", type=int, default=None, help="Height of a tooth, in wall particles [2]."),
        click.option("--tooth-spacing", type=int, default=None, help="Columns of wall particles between teeth (0: spread evenly) [0]."),
        click.option("--duration", type=float, default=None, help="Simulated time, s [2e-3]."),
        click.option("--dt", type=float, default=None, help="Time step, s [2e-9]."),
        click.option("--seed", type=int, default=None, help="Packing seed [0]."),
    ]
    for o in reversed(opts):
        fn = o(fn)
    return fn


def _run_and_report(scenario, out, as_json):
    from . import plots
    from .shear import run_shear, write_series

    outdir = run_dir(out)
    (outdir / "scenario.toml").write_text(scenario.to_toml())
    partial = outdir / "timeseries.partial.csv"
    with _warnings_to_stderr():
        result = run_shear(scenario, progress=not as_json and sys.stderr.isatty(), partial=partial)
    write_series(outdir / "timeseries.csv", result.series)
    partial.unlink(missing_ok=True)
    t = result.series["time"]
    plots.shear_stress(outdir / "shear_stress.png", t, result.series["shear_stress"], result.summary)
    write_json(outdir / "result.json", result.summary)
    if as_json:
        click.echo(to_json(result.summary))
        return
    s = result.summary
    trend = f"trend {s['shear_stress_trend']:.3g} ± {s['shear_stress_trend_stderr']:.2g} Pa/s"
    steady = f"steady from {s['steady_from']:.3g} s, {trend}" if s["steady"] else f"NOT steady: mean over the second half, {trend}; run longer"
    click.echo(f"shear stress  {s['shear_stress_mean']:.4g} ± {s['shear_stress_stderr']:.2g} Pa   ({steady})")
    if s["equilibration_from"] is not None:
        click.echo(f"cross-check: pymbar detect_equilibration puts the start at {s['equilibration_from']:.3g} s")
    click.echo(f"normal stress {s['normal_stress_mean']:.4g} Pa;  bulk (Love–Weber) shear stress {s['bulk_shear_stress_mean']:.4g} ± {s['bulk_shear_stress_stderr']:.2g} Pa")
    click.echo(f"solid fraction {s['solid_fraction']:.4f}, {s['n_particles']} free particles, {s['steps_per_second']:.4g} steps/s, {s['wall_clock']:.1f} s wall clock")
    d = s["dissipated"]
    parts = ", ".join(f"{k} {v:.3g}" for k, v in d.items() if k != "total")
    click.echo(f"dissipated (J): {parts}; ledger residual {s['energy_residual']:.1e} of the wall work")
    click.echo(f"wrote {outdir}/ (timeseries.csv, shear_stress.png, result.json, scenario.toml)")


@main.command()
@_shear_options
@click.option("--out", type=click.Path(file_okay=False), default="runs/shear", show_default=True, help="Output directory.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@_friendly_errors
def shear(
    solid_fraction, gamma_a, gamma_r, hysteresis, friction, wall_speed, gap, teeth, tooth_height, tooth_spacing,
    duration, dt, seed, out, as_json,
):
    """Couette shear cell at constant volume (the paper's Figs. 2–6); defaults in brackets.

    Prints the steady shear stress on the top wall with its standard error (block averaging),
    writes the time series (CSV), a plot of τ(t) with the steady window, result.json and the
    resolved scenario.toml.
    """
    from .scenario import ShearScenario, with_overrides

    pick = lambda **kw: {k: v for k, v in kw.items() if v is not None}  # noqa: E731
    scenario = with_overrides(
        ShearScenario(),
        cell=pick(wall_speed=wall_speed, gap=gap, teeth=teeth, tooth_height=tooth_height, tooth_spacing=tooth_spacing),
        powder=pick(solid_fraction=solid_fraction, seed=seed),
        material=pick(gamma_a=gamma_a, gamma_r=gamma_r, friction=friction),
        contact=pick(hysteresis=hysteresis),
        run=pick(duration=duration, dt=dt),
    )
    _run_and_report(scenario, out, as_json)


@main.command()
@click.option("--packing", type=click.Path(dir_okay=False, exists=True), default=None, help="Packing CSV [bench/data/shear_cell_832.csv; a generated equivalent when absent].")
@click.option("--steps", type=int, default=20000, show_default=True, help="Steps per timed run.")
@click.option("--threads", type=int, default=1, show_default=True, help="Threads of the pair loop.")
@click.option("--model", type=click.Choice(["one-gamma", "default"]), default="one-gamma", show_default=True, help="one-gamma: Γa = Γr = 0.32 J/m²; default: the default material (Γr = 3.2 J/m²) and model.")
@click.option("--repeats", type=int, default=3, show_default=True, help="Timed runs; the median is reported.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@_friendly_errors
def bench(packing, steps, threads, model, repeats, as_json):
    """Time the reference shear cell (docs/performance.md): µs per step, particle-steps per
    second, contacts per step, ns per contact and the split of the time by phase.

    Each run starts from the packing without contact history, top wall at 0.1 m/s, dt = 2 ns.
    """
    from . import benchmark

    path = packing or benchmark.default_packing()
    if path is None:
        click.echo("reference packing not found: timing a generated equivalent (unsettled)", err=True)
        pk, label = benchmark.generated_packing(), "generated"
    else:
        pk, label = benchmark.read_packing(path), str(path)
    r = benchmark.run_benchmark(pk, label, steps=steps, threads=threads, model=model, repeats=repeats)
    if as_json:
        click.echo(to_json(r.to_dict()))
        return
    click.echo(f"{label}: {r.particles} particles, model {model}, {threads} thread(s), {steps} steps x {repeats}")
    click.echo(f"{r.us_per_step:.1f} µs/step (median; runs {', '.join(f'{u:.1f}' for u in r.us_per_step_runs)})")
    click.echo(f"{r.particle_steps_per_second:.4g} particle-steps/s, {r.contacts_per_step:.0f} contacts/step, {r.ns_per_contact:.1f} ns/contact")
    click.echo("split: " + ", ".join(f"{k} {100 * v:.0f}%" for k, v in r.split.items()))


@main.command("run")
@click.argument("scenario_file", type=click.Path(dir_okay=False))
@click.option("--out", type=click.Path(file_okay=False), default=None, help="Output directory [runs/<file name>].")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@_friendly_errors
def run_file(scenario_file, out, as_json):
    """Run a scenario file (TOML; see docs/scenarios.md)."""
    from pathlib import Path

    from .scenario import load

    scenario = load(scenario_file)
    _run_and_report(scenario, out or f"runs/{Path(scenario_file).stem}", as_json)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
