"""One-command reproduction of the paper's figures (Severson et al. 2009, Figs. 1, 3–6, 8–10).

Each figure is a sweep definition in ``scenarios/`` (sweep.py); ``reproduce`` runs the sweeps
of the figures asked for as one pool of tasks, then for each figure writes its plot, judges the
paper's stated trend from our data with their error bars (:func:`judge`) and writes
``REPRODUCTION.md`` and ``reproduction.json`` in the output directory. Figs. 5 and 10 also get
the dissipation split by mechanism, which the paper argued but never measured.

Trends, judged (error bars: the block-averaged standard error of each run's mean, or the
spread of seed repeats; docs/reproduction.md):

- ``increasing``: the weighted least-squares slope of y (log y on a log axis) against x (log x
  on a log axis) is positive by more than twice its standard error (the error scaled up by the
  Birge ratio when the points scatter more than their error bars say); without error bars (a
  deterministic collision) every step must rise.
- ``maximum``: the largest value lies inside the range and exceeds both ends by more than twice
  the combined error.
- ``above_first``: every later point exceeds the first by more than twice the combined error.
- ``positive``: the value exceeds twice its error.
"""

from __future__ import annotations

import json
import math
import platform
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import _core
from .outputs import to_json
from .rundir import atomic_write

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


@dataclass(frozen=True)
class Figure:
    """A figure of the paper: the sweep that makes it, the trend the paper states and how to judge it."""

    name: str
    file: str
    trend: str
    paper: str
    copy: str = ""
    """A plot of the paper's point's own run directory to publish as the figure."""
    mechanisms: bool = False
    point: tuple[str, float] | None = None
    """The paper's own point of the sweep (key, value): the figure drawn from its run, and the
    point a ``positive`` trend is judged on."""
    agree: str | None = None
    """A relative difference of the paper's point (a summary key) that must lie within
    ``AGREEMENT`` too for the figure to be shown: what its claim equates."""


AGREEMENT = 0.1
"""Largest |relative difference| of a figure's ``agree`` key (Fig. 9: the loop's area against
the ledger's dissipation, over the cycles together)."""


FIGURES: dict[str, Figure] = {
    f.name: f
    for f in (
        Figure("fig1", "fig1_collision.toml", "increasing",
               "The area of the force–approach loop, the energy dissipated, grows with the impact speed; slow pairs hit and stick.",
               copy="loop.png", point=("collision.velocity", 0.22)),
        Figure("fig3", "fig3_solid_fraction.toml", "increasing", "Shear stress grows with the solid fraction, by up to several orders of magnitude."),
        Figure("fig4", "fig4_gamma_r.toml", "increasing", "Shear stress grows with Γr at fixed Γa."),
        Figure("fig5", "fig5_gamma_a.toml", "maximum",
               "Shear stress against Γa at fixed Γr passes through a maximum: friction rising with Γa against adhesion-hysteresis loss falling.",
               mechanisms=True),
        Figure("fig6", "fig6_teeth.toml", "above_first", "Teeth on the walls hinder the flow and raise the shear force."),
        Figure("fig8", "fig10_piston_solid_fraction.toml", "positive",
               "The disc force follows the sinusoidal motion at 700 Hz, out of phase with the position.",
               copy="disc_motion.png", point=("powder.solid_fraction", 0.5)),
        Figure("fig9", "fig10_piston_solid_fraction.toml", "positive",
               "Force per area against disc position makes a loop; its area is the energy dissipated per cycle.",
               copy="force_loop.png", point=("powder.solid_fraction", 0.5), agree="loop_area_vs_ledger_overall"),
        Figure("fig10", "fig10_piston_solid_fraction.toml", "increasing",
               "Energy dissipated per cycle grows with the solid fraction from 0.35 to 0.55 (700 Hz).", mechanisms=True),
    )
}


def names(asked: list[str]) -> list[str]:
    """The figures asked for (``all`` for every one), in the paper's order."""
    if not asked:
        raise _core.ParameterError(f"name a figure: {', '.join(FIGURES)} or all")
    unknown = [a for a in asked if a != "all" and a not in FIGURES]
    if unknown:
        raise _core.ParameterError(f"`{unknown[0]}`: not a figure of the reproduction; choose from {', '.join(FIGURES)} or all")
    return list(FIGURES) if "all" in asked else [f for f in FIGURES if f in asked]


@dataclass
class Verdict:
    shown: bool
    statistic: str


def _weighted_slope(x, y, err) -> tuple[float, float]:
    """Slope of a weighted straight-line fit and its standard error (Birge-scaled)."""
    w = 1.0 / np.maximum(err, 1e-300) ** 2
    a = np.vstack([np.ones_like(x), x]).T
    cov = np.linalg.inv(a.T @ (a * w[:, None]))
    coef = cov @ (a.T @ (w * y))
    dof = len(x) - 2
    chi2 = float(np.sum(w * (y - a @ coef) ** 2))
    birge = math.sqrt(chi2 / dof) if dof > 0 else 1.0
    return float(coef[1]), math.sqrt(cov[1, 1]) * max(1.0, birge)


def judge(trend: str, x, y, err, log_x: bool = False, log_y: bool = False) -> Verdict:
    """Whether the data (means ``y`` with error bars ``err`` at ``x``) show ``trend`` (module doc)."""
    x, y, err = (np.asarray(v, dtype=float) for v in (x, y, err))
    if len(y) == 0:
        return Verdict(False, "no finished points")
    if trend == "positive":
        return Verdict(bool(y[0] > 2 * err[0]), f"{y[0]:.4g} ± {err[0]:.2g} ({y[0] / err[0]:.1f} σ)" if err[0] > 0 else f"{y[0]:.4g}")
    if len(y) < 2:
        return Verdict(False, "fewer than two finished points")
    if trend == "increasing":
        if not np.any(err > 0):
            steps = np.diff(y)
            return Verdict(bool(np.all(steps > 0)), f"{int(np.sum(steps > 0))} of {len(steps)} steps rise (no error bars: deterministic runs)")
        if log_y and np.any(y <= 0):
            return Verdict(False, "a value ≤ 0 on a log axis")
        fy, fe = (np.log(y), err / y) if log_y else (y, err)
        fx = np.log(x) if log_x else x
        if len(y) == 2:
            diff, sd = fy[1] - fy[0], math.hypot(fe[0], fe[1])
            return Verdict(bool(diff > 2 * sd), f"rise {diff:.3g} ± {sd:.2g}")
        slope, sd = _weighted_slope(fx, fy, np.maximum(fe, 1e-12 * np.abs(fy).max()))
        what = f"slope of {'ln y' if log_y else 'y'} vs {'ln x' if log_x else 'x'}: {slope:.3g} ± {sd:.2g} ({slope / sd:.1f} σ)"
        return Verdict(bool(slope > 2 * sd), what)
    if trend == "maximum":
        k = int(np.argmax(y))
        if k in (0, len(y) - 1):
            return Verdict(False, f"the largest value is at the end of the range (x = {x[k]:g})")
        up = (y[k] - y[0]) / math.hypot(err[k], err[0]), (y[k] - y[-1]) / math.hypot(err[k], err[-1])
        return Verdict(bool(min(up) > 2), f"maximum at x = {x[k]:g}: above the ends by {up[0]:.1f} σ and {up[1]:.1f} σ")
    if trend == "above_first":
        z = [(y[i] - y[0]) / math.hypot(err[i], err[0]) for i in range(1, len(y))]
        return Verdict(bool(min(z) > 2), "above the first point by " + ", ".join(f"{v:.1f} σ" for v in z))
    raise ValueError(f"unknown trend {trend!r}")


def steady_rows(rows: list[dict], key: str | None) -> tuple[list[dict], list[str]]:
    """The rows a trend is judged on, and the ``key`` values of those left out: a finished
    shear point that found no steady window (``steady`` false) reports the mean of its run's
    second half, not the steady stress the paper plots, so it is shown in the table and the
    plot but does not count for or against the paper's claim."""
    out = [r for r in rows if not (r["status"] == "done" and r.get("steady") is False)]
    left = list(dict.fromkeys(_num(r.get(key)) for r in rows if r not in out)) if key else []  # once per value (repeats)
    return out, left


def load_figure(fig: Figure, quick: bool):
    from . import sweep

    return sweep.load(SCENARIOS / fig.file, quick=quick)


def reproduce(asked: list[str], out: str | Path, quick: bool = False, scheduler: str | None = None, workers: int | None = None,
              progress: bool = False, replace: bool = False) -> dict:
    """Run the figures ``asked`` into ``out`` and write the report; the machine-readable summary."""
    from . import sweep_run

    out = Path(out)
    figs = [FIGURES[n] for n in names(asked)]
    if not SCENARIOS.is_dir():
        raise _core.ParameterError(f"the sweep files of the figures are not at {SCENARIOS}: run from a checkout of powderdamp")
    files = list(dict.fromkeys(f.file for f in figs))
    sweeps = {f.file: load_figure(f, quick) for f in figs}
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    runs = sweep_run.run_many([(sweeps[f], out / Path(f).stem) for f in files], scheduler, workers, replace, progress)
    elapsed = time.perf_counter() - t0
    by_file = dict(zip(files, runs))
    report = {"quick": quick, "elapsed_seconds": elapsed, "figures": {}}
    for fig in figs:
        report["figures"][fig.name] = _figure(out, fig, sweeps[fig.file], by_file[fig.file])
    write_report(out, report, sweeps)
    return report


def _figure(out: Path, fig: Figure, s, run) -> dict:
    from . import plots, sweep
    from .system import MECHANISMS

    rows = run.rows
    if fig.name == "fig1":  # the loop of a pair that sticks never closes: judge the rebounds
        rows = [r for r in rows if r["status"] == "done" and not r.get("stuck")]
    if fig.trend == "positive" and fig.point:  # judged on the paper's own point
        rows = [r for r in rows if r.get(fig.point[0]) == fig.point[1]]
    keys = list(s.options.vary)
    rows, unsteady = steady_rows(rows, keys[0] if keys else None)
    series = sweep.aggregate(s, rows)
    x = series[0].x if series else np.array([])
    y = series[0].y if series else np.array([])
    e = series[0].err if series else np.array([])
    v = judge(fig.trend, x, y, e, s.options.log_x, s.options.log_y)
    if unsteady:
        v = Verdict(v.shown, f"{v.statistic} (judged on the steady points; not steady, left out: {keys[0]} = {', '.join(unsteady)})")
    done = [r for r in run.rows if r["status"] == "done"]
    if fig.agree and rows:
        d = rows[0].get(fig.agree)
        ok = isinstance(d, (int, float)) and abs(d) <= AGREEMENT
        said = f"{100 * d:+.1f} %" if isinstance(d, (int, float)) else "–"
        v = Verdict(v.shown and ok, f"{v.statistic}; {fig.agree} {said} (within ±{100 * AGREEMENT:g} %: {'yes' if ok else 'no'})")
    extra = []
    if fig.name == "fig1" and done:
        slow, fast = done[0].get("stuck"), done[-1].get("stuck")
        v = Verdict(v.shown and bool(slow) and not fast, f"rebounds: {v.statistic}; stuck at {done[0]['collision.velocity']:g} m/s: {slow}, at {done[-1]['collision.velocity']:g} m/s: {fast}")
    plot = None
    if fig.copy and done:
        # Only the paper's own point's plot (a failed point leaves the figure out, rather
        # than showing another point's as if it were the paper's).
        own = [r for r in done if r.get(fig.point[0]) == fig.point[1]] if fig.point else done
        src = out / Path(fig.file).stem / sweep.POINTS / own[0]["name"] / fig.copy if own else None
        if src is not None and src.exists():
            plot = f"{fig.name}.png"
            shutil.copyfile(src, out / plot)
    if fig.trend != "positive" and keys and series:
        name = f"{fig.name}.png" if plot is None else f"{fig.name}_{s.output.replace('.', '_')}.png"
        sweep.plot_sweep(out, s, run.rows, name=name)
        extra.append(name)
        plot = plot or name
    if fig.mechanisms and done:
        xs = [r[keys[0]] for r in done]
        per_time = s.base.study == "shear"
        scale = [1.0 / p.scenario.run.duration if per_time else 1.0 for p in s.points if p.name in {r["name"] for r in done}]
        split = {m: [r.get(f"dissipated.{m}", 0.0) * k for r, k in zip(done, scale)] for m in MECHANISMS}
        split = {m: vals for m, vals in split.items() if any(abs(val) > 0 for val in vals)}
        name = f"{fig.name}_mechanisms.png"
        plots.mechanism_plot(out / name, xs, [r[s.output] for r in done], [r.get(s.error, 0.0) or 0.0 for r in done], split,
                             sweep.axis_label(type(s.base), keys[0]), sweep.axis_label(type(s.base), s.output), "dissipated power by mechanism (W)" if per_time else "dissipated per cycle by mechanism (J)",
                             s.options.log_x, f"{fig.name}: what dissipates")
        extra.append(name)
        mech = split
    else:
        mech = None
    return {"paper": fig.paper, "trend": fig.trend, "shown": v.shown, "statistic": v.statistic, "key": keys[0] if keys else None,
            "output": s.output, "x": list(x), "y": list(y), "err": list(e), "plot": plot, "plots": extra, "mechanisms": mech,
            "points": run.counts["points"], "failed": run.counts["failed"], "sweep": Path(fig.file).stem,
            "rows": rows if fig.trend == "positive" else run.rows}


def run_length(s) -> str:
    sc = s.base
    if sc.study == "shear":
        return f"{sc.run.duration:g} s at dt = {sc.run.dt:g} s ({round(sc.run.duration / sc.run.dt):.3g} steps), wall {sc.cell.wall_speed:g} m/s, cell {sc.cell.n_x} × {sc.cell.n_z} wall particles, gap {sc.cell.gap:g} m"
    if sc.study == "piston":
        m = sc.motion
        return f"{m.cycles} cycles at {m.frequency:g} Hz, amplitude {m.amplitude:g} m, dt = {sc.run.dt:g} s, cell {sc.cell.n_x} × {sc.cell.n_z}, hysteresis {sc.contact.hysteresis}"
    return f"until the pair separates or sticks, dt = {sc.run.dt:g} s"


def _num(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else ("–" if v is None else str(v))


def _table(f: dict, s, rows: list[dict]) -> list[str]:
    """The points of a figure: the varied value, the output and its error bar, and per study
    what says whether the point is sound (shear: where its steady window starts; collision:
    whether the pair stuck)."""
    from .sweep import axis_label

    extra = {"shear": ("steady_from", "steady from (s)"), "collision": ("stuck", "stuck")}.get(s.base.study)
    output = axis_label(type(s.base), f["output"])
    unit = output[len(f["output"]):]  # " (Pa)", or nothing for a ratio
    head = [axis_label(type(s.base), f["key"]), output, f"error bar{unit}", *([extra[1]] if extra else [])]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [_num(r[f["key"]]), _num(r[f["output"]]), _num(r.get(s.error)) if s.error else "–"]
        if extra:
            cells.append(_num(r.get(extra[0])))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def write_report(out: Path, report: dict, sweeps: dict) -> None:
    """REPRODUCTION.md and reproduction.json in ``out``."""
    from .series import provenance

    figs = report["figures"]
    any_sweep = next(iter(sweeps.values()))
    prov = provenance(any_sweep.base)
    lines = ["# Reproduction of Severson, Keer, Ottino & Snurr (Powder Technology 2009)", "",
             f"Made by `powderdamp reproduce {' '.join(figs)}{' --quick' if report['quick'] else ''}` "
             f"(powderdamp {prov.get('version')}, git {prov.get('git_revision')}, {platform.machine()} {platform.system()}, "
             f"{time.strftime('%Y-%m-%d')}); {report['elapsed_seconds'] / 60:.1f} min wall clock for this pass (points finished by an earlier pass are "
             f"reused; each figure states its runs' worker time). "
             + ("**Quick runs** (`--quick`: small cells, short runs; sweep files' `[sweep.quick]`): the trends, not the paper's numbers." if report["quick"] else
                "Runs as defined in the sweep files."), "",
             "| Figure | The paper states | Our data | Shown |", "|---|---|---|---|"]
    for name, f in figs.items():
        lines.append(f"| {name} | {f['paper']} | {f['statistic']} | {'yes' if f['shown'] else '**no**'} |")
    for name, f in figs.items():
        s = sweeps[FIGURES[name].file]
        rows = [r for r in f["rows"] if r["status"] == "done"]
        secs = sum(r.get("wall_clock") or r.get("seconds") or 0.0 for r in rows)  # a reused point: its own run's
        lines += ["", f"## {name}", "", f"*Paper:* {f['paper']}", "",
                  f"*Runs:* {len(f['rows'])} point(s) of the {s.base.study} study (`scenarios/{FIGURES[name].file}`), {run_length(s)}; "
                  f"{secs / 60:.1f} min of worker time" + (f"; **{f['failed']} failed**" if f["failed"] else "") + ".", ""]
        if f["key"]:
            lines += _table(f, s, rows)
        elif rows:
            r = rows[0]
            lines.append(f"{f['output']} = {r[f['output']]:.4g}" + (f" ± {r.get(s.error):.2g}" if s.error and isinstance(r.get(s.error), float) else ""))
        lines += ["", f"*Judged ({f['trend']}):* {f['statistic']} → **{'shown' if f['shown'] else 'not shown'}**.", ""]
        for p in [f["plot"], *[x for x in f["plots"] if x != f["plot"]]]:
            if p:
                lines.append(f"![{name}]({p})")
        if f["mechanisms"]:
            lines += ["", "Dissipation by mechanism (" + ("W, over the whole run" if s.base.study == "shear" else "J per cycle") + "):", "",
                      f"| {f['key']} | " + " | ".join(f["mechanisms"]) + " |", "|---|" + "---|" * len(f["mechanisms"])]
            for i, r in enumerate(rows):
                lines.append(f"| {r[f['key']]:g} | " + " | ".join(f"{vals[i]:.3g}" for vals in f["mechanisms"].values()) + " |")
    atomic_write(out / "REPRODUCTION.md", "\n".join(lines) + "\n")
    atomic_write(out / "reproduction.json", to_json(summary(report)) + "\n")


def summary(report: dict) -> dict:
    """The JSON the command prints (without the rows of every point)."""
    return json.loads(to_json({**report, "figures": {k: {kk: vv for kk, vv in v.items() if kk != "rows"} for k, v in report["figures"].items()}}))
