"""The ``powderdamp`` command line.

Every study takes ``--json`` and then prints one machine-readable object (SI units) on
standard output; figures and CSV files go to ``--out``.
"""

from __future__ import annotations

import contextlib
import functools
import inspect
import re
import shlex
import sys
import warnings
from pathlib import Path

import click

from . import _core
from .outputs import to_json, write_json


def _friendly_errors(fn):
    """Turn engine and parameter errors into a one-line message and exit status 2 (a run stopped
    by a guard, or a file the system refused: 1); with ``--json`` the group prints it also as
    JSON (``_error_as_json``)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except (_core.ParameterError, ValueError) as e:
            raise click.UsageError(str(e)) from None
        except _core.SimulationError as e:
            raise click.ClickException(str(e)) from None
        except OSError as e:
            # A file the system would not read or write: say which, not a traceback.
            where = f"{e.filename}: " if e.filename else ""
            raise click.ClickException(f"{where}{e.strerror or e}") from None

    return wrapper


def _asks_for_json(args) -> bool:
    """Whether a command line asks for ``--json`` (before a ``--`` that ends its options)."""
    args = list(args)
    return "--json" in args[: args.index("--")] if "--" in args else "--json" in args


@contextlib.contextmanager
def _error_as_json(args):
    """With ``--json`` on the command line, print every refusal, click's own (an option's type,
    a missing file, an unknown option) and the commands', also as one JSON object on standard
    output, ``{"error": message, "status": exit status}``, so that a script reading it always
    has one object to parse. click then prints the message on standard error as usual."""
    try:
        yield
    except click.ClickException as e:
        if _asks_for_json(args) and not getattr(e, "printed_as_json", False):
            click.echo(to_json({"error": e.format_message(), "status": e.exit_code}))
            e.printed_as_json = True
        raise


class _Group(click.Group):
    """The command group, whose refusals, with ``--json``, are also printed as JSON (above)."""

    def make_context(self, info_name, args, parent=None, **extra):
        argv = list(args)
        with _error_as_json(argv):
            ctx = super().make_context(info_name, args, parent, **extra)
        ctx.meta["powderdamp.argv"] = argv
        return ctx

    def invoke(self, ctx):
        with _error_as_json(ctx.meta.get("powderdamp.argv", ())):
            return super().invoke(ctx)


@contextlib.contextmanager
def _warnings_to_stderr(skip: tuple = ()):
    """Print each distinct warning once, on standard error, as soon as it is raised; warnings of
    the categories ``skip`` not at all."""
    seen = set()

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, skip):
            return
        if str(message) not in seen:
            seen.add(str(message))
            click.echo(f"warning: {message}", err=True)

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = show
        yield


ENVIRONMENT_HELP = """\b
Environment:
  POWDERDAMP_THREADS=N   threads of every run (a whole number >= 1; default one per core)
  POWDERDAMP_BASELINE=1  the step's baseline x86-64 code instead of AVX2 (same bits; a check)"""


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]}, epilog=ENVIRONMENT_HELP)
@click.version_option(package_name="powderdamp")
def main():
    """powderdamp: particle dynamics of adhesive powders for powder dampers (SI units)."""


def execute(study, scenario, out, as_json: bool, check: bool = False, name_of=None, replace: bool = False, resume: bool = False,
            quiet: bool = False) -> None:
    """Check a study's scenario before it runs (refusing what the time step cannot resolve;
    ``name_of`` names a key as the user wrote it), print its diagnostics, then run it into
    ``out`` (a run directory, rundir.py; ``replace`` lets it replace an earlier run there whole):
    the resolved scenario.toml, diagnostics.json, the study's files, result.json; then
    the summary as JSON or as the study's report. With ``check``, print the resolved scenario
    and the diagnostics and stop (nothing is run or written)."""
    from . import preflight
    from .rundir import RunDirectory

    if not check:
        # A directory the run cannot take is refused before the diagnostics are printed.
        RunDirectory(out, replace=replace, resume=resume).check()
    if not resume:
        with _warnings_to_stderr():
            diag = study.preflight(scenario, name_of or (lambda key: key))
            cost = study.estimate(scenario, name_of or (lambda key: key))
            for line in [*preflight.lines(diag), preflight.cost_line(cost)]:
                click.echo(line, err=True)
    if check:
        if as_json:
            click.echo(to_json(_check_object(scenario, diag, cost) | {"out": str(out)}))
            return
        click.echo(scenario.to_toml(), nl=False)
        click.echo(f"# valid {study.name} scenario; would write to {out}", err=True)
        return
    from .execution import run_in_directory
    from .runloop import Interrupted

    progress = not (as_json or quiet) and sys.stderr.isatty()
    try:
        # The checks before the run printed their warnings; the run's own (for library callers)
        # would repeat them with the keys' names.
        with _warnings_to_stderr(skip=() if resume else (preflight.PreflightWarning,)), _terminate_as_interrupt():
            result, outdir = run_in_directory(study, scenario, out, None if resume else diag, replace, resume, progress)
    except (Interrupted, KeyboardInterrupt) as e:
        # "interrupted (SIGINT) at step …; checkpoint written: continue with …", or a signal
        # outside the run's own handling (while it packs, or writes its outputs at the end).
        why = str(e) if isinstance(e, Interrupted) else _interrupted_outside_the_run(out)
        click.echo(why[:1].upper() + why[1:], err=True)
        if as_json:
            click.echo(to_json({"error": why, "status": 130}))
        raise SystemExit(130) from None
    if as_json:
        click.echo(to_json(result.summary))
        return
    for line in result.lines:
        click.echo(line)
    # What the run directory holds now (it holds only this run's: rundir.py), not a list kept
    # beside the writers (it left out diagnostics.json and the trajectory files).
    written = sorted(f"{p.name}/" if p.is_dir() else p.name for p in Path(outdir).iterdir() if not p.name.startswith("."))
    click.echo(f"wrote {outdir}/ ({', '.join(written)})")


@contextlib.contextmanager
def _terminate_as_interrupt():
    """SIGTERM raises KeyboardInterrupt, as SIGINT does, where the run's own handlers
    (``runloop.stop_signals``) are not in place, so that either ends the command the same way."""
    import signal

    def terminate(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _interrupted_outside_the_run(out) -> str:
    """What to say of a run interrupted outside its steps: how it can go on."""
    from .execution import can_resume

    if can_resume(Path(out)):
        return f"interrupted before the run had written all its outputs: continue with `powderdamp resume {out}`"
    return f"interrupted before the run could keep anything to continue from: run it again (with --replace into {out})"


CHECK_HELP = ("Validate the options, print the resolved scenario (TOML; with --json one object: scenario, diagnostics, "
              "estimate, out) and stop without running.")


def _check_object(scenario, diag, cost) -> dict:
    """What `check --json` and a study's `--check --json` print: the resolved scenario, its
    diagnostics and the estimate of its cost."""
    return {"scenario": scenario.model_dump(by_alias=True), "diagnostics": diag, "estimate": cost}


QUIET_HELP = "No progress bar (there is none either when standard error is not a terminal)."
REPLACE_HELP = ("Replace an earlier run in the output directory, whole (without it, a directory that holds files is "
                "refused; a directory that holds no run, no scenario.toml or sweep.toml, is refused even with it).")


def _study_command(study):
    """The command of a study, its flags generated from its scenario model."""
    from .cli_options import flags as cli_flags
    from .cli_options import options, scenario_from_flags

    def callback(out, as_json, check, replace, quiet, **flags):
        by_key = {f"{sec}.{k}": flag for flag, (sec, k) in cli_flags(study).items()}
        execute(study, scenario_from_flags(study, flags), out, as_json, check, name_of=lambda key: by_key.get(key, key),
                replace=replace, quiet=quiet)

    fn = _friendly_errors(callback)
    fn = click.option("--quiet", is_flag=True, help=QUIET_HELP)(fn)
    fn = click.option("--replace", is_flag=True, help=REPLACE_HELP)(fn)
    fn = click.option("--check", is_flag=True, help=CHECK_HELP)(fn)
    fn = click.option("--json", "as_json", is_flag=True, help=study.json_help)(fn)
    fn = click.option("--out", type=click.Path(file_okay=False), default=study.default_out, show_default=True, help="Output directory.")(fn)
    for o in reversed(options(study)):
        fn = o(fn)
    text = inspect.cleandoc(study.help) + "\n\nEvery key of a scenario file has a flag; see `powderdamp schema` and docs/scenarios.md."
    return click.command(study.command, help=text)(fn)


def _register_studies():
    from .studies import STUDIES

    for study in STUDIES.values():
        main.add_command(_study_command(study))


@main.command()
@click.option("--packing", type=click.Path(dir_okay=False, exists=True), default=None, help="Packing CSV [the reference packing shipped in the package, powderdamp/data/shear_cell_832.csv].")
@click.option("--steps", type=int, default=20000, show_default=True, help="Steps per timed run. [steps]")
@click.option("--threads", type=int, default=1, show_default=True, help="Threads of each run (more than the machine's cores warns: several times slower).")
@click.option("--model", type=click.Choice(["one-gamma", "default", "pinned"]), default="one-gamma", show_default=True, help="one-gamma: Γa = Γr = 0.32 J/m²; default: the default material (Γr = 3.2 J/m²) and model; pinned: the default material with pinned hysteresis (recommended for design, docs/decisions.md).")
@click.option("--repeats", type=int, default=3, show_default=True, help="Timed runs; the median is reported.")
@click.option("--warm-up-time", type=float, default=0.0, show_default=True, help="Shear the packing this long first, once and untimed, and time the runs from there (the grown contact network of a long run; 8e-4: about 400 000 steps). [s]")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@_friendly_errors
def bench(packing, steps, threads, model, repeats, warm_up_time, as_json):
    """Time the reference shear cell (docs/performance.md): µs per step, particle-steps per
    second, contacts per step, ns per contact and the split of the time by phase; on more than
    one thread also each thread's work, the processors' capacity (the work the threads did at
    once against one alone, before and after the runs; a warning where they shared a core) and
    the time a cache line took from one thread to another and back (a warning above 250 ns,
    where the host placed them far apart, or where no trip completed).

    Each run starts from the packing without contact history, top wall at 0.1 m/s, dt = 2 ns.
    """
    from . import benchmark

    path = packing or benchmark.default_packing()
    if path is None:
        click.echo("reference packing not found: timing a generated equivalent (unsettled)", err=True)
        pk, label = benchmark.generated_packing(), "generated"
    else:
        pk, label = benchmark.read_packing(path), str(path)
    if warm_up_time > 0 and not as_json:
        click.echo(f"shearing for {warm_up_time:g} s first (untimed)...", err=True)
    try:
        with _warnings_to_stderr():
            r = benchmark.run_benchmark(pk, label, steps=steps, threads=threads, model=model, repeats=repeats, warm_up_time=warm_up_time)
    except _core.ParameterError as e:
        if path is None:
            raise
        # The engine counts particles from 0 in the file's order: name the file's rows too.
        rows = lambda m: f"particles {m[1]} and {m[2]} (rows {int(m[1]) + 1} and {int(m[2]) + 1} of {path})"  # noqa: E731
        raise _core.ParameterError(re.sub(r"particles (\d+) and (\d+)", rows, str(e))) from None
    for warning in benchmark.thread_warnings(r.processor_capacity, r.processor_round_trip, threads):
        click.echo(warning, err=True)
    if as_json:
        click.echo(to_json(r.to_dict()))
        return
    after = f", after {r.warm_up_steps} steps of warm-up" if r.warm_up_steps else ""
    click.echo(f"{label}: {r.particles} particles, model {model}, {threads} thread(s), {steps} steps x {repeats}{after}, {r.step_code} code")
    click.echo(f"{r.us_per_step:.1f} µs/step (median; runs {', '.join(f'{u:.1f}' for u in r.us_per_step_runs)})")
    click.echo(f"{r.particle_steps_per_second:.4g} particle-steps/s, {r.contacts_per_step:.0f} contacts/step, {r.ns_per_contact:.1f} ns/contact")
    click.echo("split: " + ", ".join(f"{k} {100 * v:.0f}%" for k, v in r.split.items()))
    if len(next(iter(r.thread_us_per_step.values()), [])) > 1:
        parts = (f"{k} {' / '.join(f'{u:.1f}' for u in us)} (phase {r.split[k] * r.timed_us_per_step:.1f})" for k, us in r.thread_us_per_step.items())
        click.echo("each thread's work, µs/step: " + ", ".join(parts))
    if r.processor_capacity is not None:
        cap = r.processor_capacity
        click.echo(f"processors: {threads} threads at once did {cap['before']:.2f} x the work of one before the runs, {cap['after']:.2f} x after")
    if r.processor_round_trip is not None:
        click.echo(f"processors: {benchmark.round_trip_text(r.processor_round_trip)}")


@main.command("run")
@click.argument("scenario_file", type=click.Path(dir_okay=False))
@click.option("--out", type=click.Path(file_okay=False), default=None, help="Output directory [runs/<file name>].")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--check", is_flag=True, help=CHECK_HELP)
@click.option("--replace", is_flag=True, help=REPLACE_HELP)
@click.option("--quiet", is_flag=True, help=QUIET_HELP)
@_friendly_errors
def run_file(scenario_file, out, as_json, check, replace, quiet):
    """Run a scenario file (TOML; its `study` key picks the study; see docs/scenarios.md)."""
    from . import studies
    from .scenario import load

    scenario = load(scenario_file)
    execute(studies.get(scenario.study), scenario, out or f"runs/{Path(scenario_file).stem}", as_json, check, replace=replace, quiet=quiet)


def _run_scenario(run_dir):
    """The scenario of the run directory ``run_dir``, refused naming the directory when it
    holds none (it read "scenario file not found: DIR/scenario.toml")."""
    from .scenario import load

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise _core.ParameterError(f"{run_dir}: no such run directory")
    if not (run_dir / "scenario.toml").exists():
        raise _core.ParameterError(f"{run_dir} is not a run directory: it holds no scenario.toml (a run writes one when it starts)")
    return load(run_dir / "scenario.toml")


@main.command("resume")
@click.argument("run_dir", type=click.Path(file_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--quiet", is_flag=True, help=QUIET_HELP)
@_friendly_errors
def resume_run(run_dir, as_json, quiet):
    """Continue an interrupted run in RUN_DIR from its checkpoint (written every few minutes
    and on SIGINT/SIGTERM); the result is bit for bit that of a run that never stopped."""
    from . import studies

    scenario = _run_scenario(run_dir)
    study = studies.get(scenario.study)
    if not study.resumable:
        raise _core.ParameterError(f"a {study.name} run cannot be resumed (it is short and keeps no checkpoint): run it again")
    if (Path(run_dir) / "result.json").exists():
        again = f"`powderdamp report {run_dir}` shows it again" if study.report else "its result.json holds the result"
        raise _core.ParameterError(f"{run_dir}: the run there has finished (its result.json is written): nothing to resume; {again}")
    execute(study, scenario, run_dir, as_json, resume=True, quiet=quiet)


@main.command("report")
@click.argument("run_dir", type=click.Path(file_okay=False, exists=True))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@_friendly_errors
def report_cmd(run_dir, as_json):
    """Re-make the plots and the summary of a run from its files: finished, interrupted or
    partial (the rows written so far). Writes report.json beside result.json."""
    from . import studies
    from .series import read_series

    run_dir = Path(run_dir)
    scenario = _run_scenario(run_dir)
    study = studies.get(scenario.study)
    if study.report is None:
        raise _core.ParameterError(f"{run_dir}: no time series to report on (a {study.name} run keeps its results in result.json)")
    if not (run_dir / "timeseries.h5").exists():
        raise _core.ParameterError(f"{run_dir}: no time series to report on: the run wrote none before it stopped "
                                   f"(it stopped while packing, or before its first rows)")
    columns, attrs = read_series(run_dir / "timeseries.h5")
    names = {v: k for k, v in study.report_columns.items()}
    series = {names[k]: v for k, v in columns.items() if k in names}
    if len(series.get("time", [])) < 2:
        raise _core.ParameterError(f"{run_dir}: the time series holds fewer than two rows")
    with _warnings_to_stderr():
        result = study.report(scenario, run_dir, series, {"solid_fraction": float(attrs["solid_fraction"]), "n_particles": int(attrs["n_particles"])})
    result.summary["complete"] = bool(attrs.get("complete", False))
    write_json(run_dir / "report.json", result.summary)
    if as_json:
        click.echo(to_json(result.summary))
        return
    if not result.summary["complete"]:
        click.echo(f"(partial run: {len(series['time'])} rows, up to t = {series['time'][-1]:.4g} s)")
    for line in result.lines:
        click.echo(line)
    click.echo(f"wrote {run_dir}/ ({', '.join([*result.files, 'report.json'])})")


@main.command("snapshot")
@click.argument("run_dir", type=click.Path(file_okay=False, exists=True))
@click.option("--step", type=int, default=None, help="Draw the frame nearest this step (needs --trajectory-every); default: the end of the run.")
@click.option("--color", "colour", type=click.Choice(["speed", "group", "coordination", "force"]), default="speed", show_default=True, help="What the colour of a free particle shows.")
@click.option("--out", "out", type=click.Path(dir_okay=False), default=None, help="PNG to write [RUN_DIR/snapshot_<step>_<color>.png].")
@_friendly_errors
def snapshot_cmd(run_dir, step, colour, out):
    """Render a PNG of the particles of a run: shaded spheres seen along −z, depth sorted,
    walls and disc in grey."""
    from . import snapshot

    frame = snapshot.frame_of(Path(run_dir), step)
    name = frame.stem.removeprefix("frame_").lstrip("0") or ("end" if frame.name == "final.vtp" else "0")
    path = Path(out) if out else Path(run_dir) / f"snapshot_{name}_{colour}.png"
    if not path.parent.is_dir():
        what = "is a file, not a directory" if path.parent.exists() else "does not exist"
        raise _core.ParameterError(f"`--out` {out}: {path.parent} {what}: create the directory or choose another")
    snapshot.render(snapshot.read_frame(frame), path, colour, f"{run_dir}: {frame.name}, coloured by {colour}")
    click.echo(f"wrote {path}")


@main.command("check")
@click.argument("scenario_file", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object: scenario, diagnostics, estimate.")
@_friendly_errors
def check_file(scenario_file, as_json):
    """Validate a scenario file and print the resolved scenario with its derived quantities
    (diagnostics of the time step and the contact model) and an estimate of particle count,
    steps and run time; nothing is run."""
    from . import preflight, studies
    from .scenario import load

    scenario = load(scenario_file)
    study = studies.get(scenario.study)
    with _warnings_to_stderr():
        diag = study.preflight(scenario)
    cost = study.estimate(scenario)
    if as_json:
        click.echo(to_json(_check_object(scenario, diag, cost)))
        return
    click.echo(scenario.to_toml())
    for line in [*preflight.lines(diag), preflight.cost_line(cost)]:
        click.echo(f"# {line}")


@main.command("schema")
@click.argument("study", required=False)
@click.option("--markdown", is_flag=True, help="Markdown tables (as in docs/scenarios.md).")
@_friendly_errors
def schema(study, markdown):
    """Print every scenario key of every study (or of STUDY): type, unit, default, allowed
    values, command-line flag and meaning."""
    from . import schema_doc, studies

    chosen = [studies.get(study)] if study else list(studies.STUDIES.values())
    click.echo("\n".join((schema_doc.markdown if markdown else schema_doc.text)(s) for s in chosen), nl=False)


_register_studies()


def _this_command() -> str:
    """The command line that started this process, as it would be typed again."""
    return " ".join(["powderdamp", *map(shlex.quote, sys.argv[1:])])


@contextlib.contextmanager
def _sweep_interrupts(again: str):
    """Ctrl-C (or SIGTERM) stops a sweep and its workers; say what is kept and how to go on."""
    import signal

    def terminate(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, terminate)
    try:
        yield
    except KeyboardInterrupt:
        click.echo(f"Interrupted: finished points are kept and running ones resume from their checkpoints; run `{again}` again to go on",
                   err=True)
        raise SystemExit(130) from None
    finally:
        signal.signal(signal.SIGTERM, old)


SCHEDULER_HELP = "Address of a running dask scheduler (tcp://host:8786; docs/sweeps.md) [a LocalCluster on this machine]."
WORKERS_HELP = "Worker processes of the LocalCluster, one thread each [one per core]."


@main.command("sweep")
@click.argument("scenario_file", type=click.Path(dir_okay=False))
@click.option("--vary", "vary", multiple=True, metavar="KEY=V1,V2,…", help="A scenario key and its values (repeatable; adds to the file's [sweep.vary]).")
@click.option("--repeats", type=int, default=None, help="Runs per point with seeds powder.seed + 0, 1, … [the file's, else 1].")
@click.option("--scheduler", default=None, help=SCHEDULER_HELP)
@click.option("--workers", type=click.IntRange(min=1), default=None, help=WORKERS_HELP)
@click.option("--out", type=click.Path(file_okay=False), default=None, help="Sweep directory [runs/sweep-<file name>].")
@click.option("--quick", is_flag=True, help="Apply the file's [sweep.quick] overrides (a short run).")
@click.option("--check", is_flag=True, help="List the points and stop (nothing is run; with --json one object: study, points, out).")
@click.option("--replace", is_flag=True, help="Replace a different sweep in the directory, whole.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--quiet", is_flag=True, help=QUIET_HELP)
@_friendly_errors
def sweep_cmd(scenario_file, vary, repeats, scheduler, workers, out, quick, check, replace, as_json, quiet):
    """Run a grid of SCENARIO_FILE's runs (any study) on dask.distributed: one run directory per
    point under OUT/points/, results.csv (one row per point and repeat) and a plot of the output
    against the first varied key with error bars. Run again, it skips finished points and
    resumes interrupted ones; a failed point is recorded and the others go on (docs/sweeps.md)."""
    from . import sweep, sweep_run

    s = sweep.load(scenario_file, list(vary), repeats, quick)
    if quick and not s.options.quick:
        # (`reproduce --quick` runs such a figure as it is: a collision is short already.)
        raise _core.ParameterError(f"`--quick`: {scenario_file} has no [sweep.quick] table (the short runs' overrides): "
                                   f"add one, or leave out --quick")
    out = Path(out or f"runs/sweep-{Path(scenario_file).stem}")
    if check:
        if as_json:
            points = [{"name": p.name, "values": dict(p.values)} for p in s.points]
            click.echo(to_json({"study": s.base.study, "points": points, "out": str(out)}))
            return
        for p in s.points:
            click.echo(f"{p.name}: " + ", ".join(f"{k} = {v}" for k, v in p.values.items()))
        click.echo(f"# {len(s.points)} runs of the {s.base.study} study; would write to {out}", err=True)
        return
    progress = not (as_json or quiet) and sys.stderr.isatty()
    with _sweep_interrupts(_this_command()):
        r = sweep_run.run(s, out, scheduler=scheduler, workers=workers, replace=replace, progress=progress)
    sweep.check_output(s, r.rows)
    if as_json:
        click.echo(to_json(r.summary(out)))
        if r.counts["failed"]:
            raise SystemExit(1)
        return
    for row in r.rows:
        value = row.get(s.output)
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        click.echo(f"{row['name']}: {row['status']}" + (f"  {s.output} = {shown}" if row["status"] == "done" else f"  {row['error']}"))
    c = r.counts
    click.echo(f"{c['done']} of {c['points']} points done ({c['reused']} from an earlier run, {c['resumed']} resumed), {c['failed']} failed; "
               f"wrote {out}/ ({', '.join(r.files)})")
    if c["failed"]:
        raise SystemExit(1)


@main.command("reproduce")
@click.argument("figures", nargs=-1, required=True)
@click.option("--quick", is_flag=True, help="Small cells and short runs: every figure in minutes (the sweep files' [sweep.quick]).")
@click.option("--scheduler", default=None, help=SCHEDULER_HELP)
@click.option("--workers", type=click.IntRange(min=1), default=None, help=WORKERS_HELP)
@click.option("--out", type=click.Path(file_okay=False), default=None, help="Output directory [runs/reproduce, runs/reproduce-quick with --quick].")
@click.option("--replace", is_flag=True, help="Replace different sweeps in the output directory, whole.")
@click.option("--check", is_flag=True, help="List the figures' runs and stop (nothing is run; with --json one object: figures, out).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--quiet", is_flag=True, help=QUIET_HELP)
@_friendly_errors
def reproduce_cmd(figures, quick, scheduler, workers, out, replace, check, as_json, quiet):
    """Reproduce the paper's figures: FIGURES is any of fig1 fig3 fig4 fig5 fig6 fig8 fig9 fig10,
    or all. Runs their sweeps (scenarios/fig*.toml) on dask, writes each figure's plot,
    judges the paper's trend from our data with error bars and writes REPRODUCTION.md
    (docs/reproduction.md). Run again, it reuses finished points."""
    from . import reproduce

    out = Path(out or ("runs/reproduce-quick" if quick else "runs/reproduce"))
    if check:
        listed = {}
        for name in reproduce.names(list(figures)):
            s = reproduce.load_figure(reproduce.FIGURES[name], quick)
            listed[name] = {"runs": len(s.points), "study": s.base.study, "file": reproduce.FIGURES[name].file,
                            "run_length": reproduce.run_length(s)}
        if as_json:
            click.echo(to_json({"figures": listed, "out": str(out)}))
            return
        for name, f in listed.items():
            click.echo(f"{name}: {f['runs']} run(s) of the {f['study']} study ({f['file']}); {f['run_length']}")
        click.echo(f"# would write to {out}", err=True)
        return
    progress = not (as_json or quiet) and sys.stderr.isatty()
    with _sweep_interrupts(_this_command()):
        report = reproduce.reproduce(list(figures), out, quick=quick, scheduler=scheduler, workers=workers, progress=progress, replace=replace)
    if as_json:
        click.echo(to_json(reproduce.summary(report)))
    else:
        for name, f in report["figures"].items():
            click.echo(f"{name}: {'shown' if f['shown'] else 'NOT shown'} — {f['statistic']}")
        click.echo(f"wrote {out}/REPRODUCTION.md ({report['elapsed_seconds'] / 60:.1f} min)")
    if any(f["failed"] for f in report["figures"].values()):
        raise SystemExit(1)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
