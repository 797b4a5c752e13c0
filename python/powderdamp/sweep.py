"""Parameter sweeps: a grid of runs of one study, executed as tasks on dask.distributed.

A sweep is a scenario (any study) and the keys to vary: ``--vary KEY=V1,V2,…`` on the command
line or a ``[sweep]`` table in the scenario file (:class:`SweepOptions`). The grid is the
product of the varied values, each run ``repeats`` times with the seed ``powder.seed + r``.
Every point is a run directory of its own under ``OUT/points/`` (rundir.py), so a sweep run
again skips the finished points (``result.json``), resumes the interrupted ones from their
checkpoints (execution.can_resume) and runs the rest. A point that fails is recorded with its
error (``error.json`` in its directory, a row of the table) and the others go on.

Outputs in ``OUT``: ``sweep.toml`` (the base scenario and the resolved ``[sweep]`` table; a
second, different sweep into the same directory is refused), ``results.csv`` (one row per
point and repeat: the varied values, the status, every scalar of the point's summary; nested
keys dotted, ``dissipated.friction``), ``results.json`` and a plot of the chosen output
against the first varied key, one line per combination of the others, with error bars: the
spread of the repeats (standard error of their mean) when there are several, otherwise the
run's own error key (e.g. ``shear_stress_stderr``). This module defines a sweep and reads its
results; :mod:`powderdamp.sweep_run` runs it. docs/sweeps.md.
"""

from __future__ import annotations

import itertools
import json
import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from . import _core
from .options import Scenario, validate

SWEEP_FILE = "sweep.toml"
POINTS = "points"
Value = bool | int | float | str


class SweepOptions(BaseModel):
    """The ``[sweep]`` table of a scenario file (all optional; the command line adds to it)."""

    model_config = ConfigDict(extra="forbid", strict=True)

    vary: dict[str, list[Value]] = Field(default_factory=dict)
    """Dotted scenario key → the values it takes (``"powder.solid_fraction" = [0.4, 0.5]``)."""
    repeats: int = Field(1, ge=1)
    """Runs of each point, seeds ``powder.seed + 0, 1, …`` (studies with a packing only)."""
    output: str | None = None
    """Summary key plotted and judged (dotted for nested keys); default: the study's main one."""
    error: str | None = None
    """Summary key of a run's own error bar; default: the study's (``shear_stress_stderr``)."""
    log_x: bool = False
    log_y: bool = False
    quick: dict[str, Value] = Field(default_factory=dict)
    """Dotted scenario key → value, applied to every point with ``--quick`` (a short run)."""
    title: str = ""


MAIN_OUTPUT = {"shear": ("shear_stress_mean", "shear_stress_stderr"), "piston": ("energy_per_cycle_mean", "energy_per_cycle_stderr"),
               "collision": ("restitution", None)}
"""Each study's main observable and its error key (a study missing here names none)."""
SEED_KEY = "powder.seed"


@dataclass
class Point:
    """One run of the grid."""

    index: int
    values: dict[str, Any]
    repeat: int
    name: str
    scenario: Scenario


@dataclass
class Sweep:
    """A resolved sweep: its base scenario, options and points."""

    base: Scenario
    options: SweepOptions
    points: list[Point] = field(default_factory=list)

    @property
    def output(self) -> str:
        return self.options.output or MAIN_OUTPUT.get(self.base.study, ("",))[0]

    @property
    def error(self) -> str | None:
        main, err = MAIN_OUTPUT.get(self.base.study, ("", None))
        return self.options.error or (err if self.output == main else None)

    def identity(self) -> str:
        """What decides the runs (the base scenario, the varied values, the repeats), not how
        they are plotted: a rerun into a sweep directory must have the same."""
        cls = type(self.base)
        vary = {k: [_coerce(cls, k, v) for v in values] for k, values in self.options.vary.items()}
        return json.dumps([self.base.to_toml(), vary, self.options.repeats])

    def definition(self) -> str:
        """The TOML of the sweep (the base scenario and its [sweep] table), stored in the
        sweep directory: a rerun into it must define the same sweep."""
        table = ["[sweep]", f"repeats = {self.options.repeats}", f"log_x = {str(self.options.log_x).lower()}",
                 f"log_y = {str(self.options.log_y).lower()}", f"output = {json.dumps(self.output)}", f"title = {json.dumps(self.options.title)}"]
        if self.error:
            table.append(f"error = {json.dumps(self.error)}")
        table.append("[sweep.vary]")
        table += [f"{json.dumps(k)} = {json.dumps(v)}" for k, v in self.options.vary.items()]
        return self.base.to_toml() + "\n" + "\n".join(table) + "\n"


def parse_vary(text: str) -> tuple[str, list[Value]]:
    """``KEY=V1,V2,…`` → the key and its values (numbers, true/false, or text)."""
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not key or not values.strip():
        raise _core.ParameterError(f"`--vary {text}`: write KEY=V1,V2,… (e.g. --vary powder.solid_fraction=0.4,0.5)")
    out = []
    for v in values.split(","):
        v = v.strip()
        try:
            out.append(_literal(v))
        except ValueError:
            raise _core.ParameterError(f"`--vary {text}`: an empty value") from None
    return key, out


def _literal(v: str) -> Value:
    if not v:
        raise ValueError(v)
    if v in ("true", "false"):
        return v == "true"
    try:
        return int(v)
    except ValueError:
        pass
    try:
        return float(v)
    except ValueError:
        return v


def _field_type(scenario_cls, key: str):
    """The annotation of a dotted key of a scenario model, or None when it has none."""
    cls = scenario_cls
    annotation = None
    for part in key.split("."):
        fields = getattr(cls, "model_fields", {})
        if part not in fields:
            return None
        annotation = fields[part].annotation
        cls = annotation
    return annotation


OUTPUT_UNITS = {"shear_stress_mean": "Pa", "shear_stress_stderr": "Pa", "bulk_shear_stress_mean": "Pa", "normal_stress_mean": "Pa",
                "energy_per_cycle_mean": "J", "energy_first_cycle": "J", "equivalent_damping": "N s/m", "max_approach": "m",
                "contact_duration": "s", "rebound_spin": "rad/s"}
"""Units of summary keys a sweep may plot (``dissipated.*`` are J; the rest are ratios)."""


def axis_label(scenario_cls, key: str) -> str:
    """``key (unit)`` for a scenario key (its unit from the options) or a summary key."""
    from .options import field_unit

    *path, name = key.split(".")
    cls = _field_type(scenario_cls, ".".join(path)) if path else scenario_cls
    if name in getattr(cls, "model_fields", {}):
        u = field_unit(cls, name)
    else:
        u = "J" if key.startswith("dissipated.") else OUTPUT_UNITS.get(key, "1")
    return key if u == "1" else f"{key} ({u})"


def _set(data: dict, key: str, value) -> None:
    *sections, last = key.split(".")
    d = data
    for s in sections:
        d = d.setdefault(s, {})
        if not isinstance(d, dict):
            raise _core.ParameterError(f"`{key}`: {s} is not a section")
    d[last] = value


def _coerce(scenario_cls, key: str, value):
    """Whole numbers given for a real-valued key become reals (``1`` for ``material.gamma_r``)."""
    if _field_type(scenario_cls, key) is float and type(value) is int:
        return float(value)
    return value


def _slug(key: str, value) -> str:
    text = f"{key.split('.')[-1]}-{value:g}" if isinstance(value, float) else f"{key.split('.')[-1]}-{value}"
    return re.sub(r"[^A-Za-z0-9._-]", "_", text)


def build(base: Scenario, options: SweepOptions, quick: bool = False) -> Sweep:
    """The points of a sweep, each scenario validated (a bad key or value is refused before
    anything runs, naming the key)."""
    from . import studies

    cls = type(base)
    data = base.model_dump(by_alias=True)
    if quick:
        for k, v in options.quick.items():
            _set(data, k, _coerce(cls, k, v))
        base = validate(cls, data, name_of=lambda loc: "sweep.quick: " + ".".join(map(str, loc)))
        data = base.model_dump(by_alias=True)
    for k, values in options.vary.items():
        if not values:
            raise _core.ParameterError(f"`sweep.vary` {k}: give at least one value")
        if _field_type(cls, k) is None:
            import difflib

            keys = [f"{sec}.{name}" for sec, f in cls.model_fields.items() for name in getattr(f.annotation, "model_fields", {})]
            close = difflib.get_close_matches(k, keys, n=1)
            hint = f"did you mean `{close[0]}`? " if close else ""
            raise _core.ParameterError(f"`--vary {k}`: not a key of a {base.study} scenario ({hint}see `powderdamp schema {base.study}`)")
    if options.repeats > 1 and _field_type(cls, SEED_KEY) is None:
        raise _core.ParameterError(f"`--repeats {options.repeats}`: a {base.study} run has no seed (it is deterministic): use 1")
    if SEED_KEY in options.vary and options.repeats > 1:
        raise _core.ParameterError(f"`--repeats` draws the seeds itself: do not also vary {SEED_KEY}")
    study = studies.get(base.study)
    sweep = Sweep(base=base, options=options)
    keys = list(options.vary)
    grid = list(itertools.product(*(options.vary[k] for k in keys))) if keys else [()]
    seed0 = data.get("powder", {}).get("seed", 0)
    for i, combo in enumerate(grid):
        for r in range(options.repeats):
            d = json.loads(json.dumps(data))
            values = {k: _coerce(cls, k, v) for k, v in zip(keys, combo)}
            for k, v in values.items():
                _set(d, k, v)
            if options.repeats > 1:
                _set(d, SEED_KEY, seed0 + r)
            try:
                scenario = validate(cls, d, name_of=lambda loc: ".".join(map(str, loc)))
                _preflight(study, scenario)
            except _core.ParameterError as e:
                at = ", ".join(f"{k} = {v}" for k, v in values.items()) or "the base scenario"
                raise _core.ParameterError(f"the point {at}: {e}") from None
            name = "_".join([f"{i:03d}", *(_slug(k, v) for k, v in values.items())] + ([f"r{r}"] if options.repeats > 1 else []))
            sweep.points.append(Point(index=i, values=values, repeat=r, name=name, scenario=scenario))
    # A varied key that no point's run reads (another key takes its place) would repeat one run.
    inert = [study_inert_keys(p.scenario) for p in sweep.points]
    for k in options.vary:
        if all(k in i for i in inert):
            raise _core.ParameterError(f"`--vary {k}`: {inert[0][k]}, so the runs would not vary")
    return sweep


def check_output(sweep: Sweep, rows: list[dict]) -> None:
    """Refuse an output key (``sweep.output``) that no finished point's summary has, naming
    the keys it could be: the points are kept, and the corrected sweep reuses them."""
    done = [r for r in rows if r["status"] == "done"]
    if not done or any(sweep.output in r for r in done):
        return
    import difflib

    skip = {"point", "name", "repeat", "status", "error", "reused", "resumed", "seconds", *sweep.options.vary}
    keys = sorted(k for k, v in done[0].items() if k not in skip and isinstance(v, (int, float)) and not isinstance(v, bool))
    close = difflib.get_close_matches(sweep.output, keys, n=1)
    hint = f"did you mean `{close[0]}`? " if close else ""
    raise _core.ParameterError(
        f"`sweep.output` = \"{sweep.output}\": no point's summary has it ({hint}its numbers: {', '.join(keys)}); "
        f"correct it and run the sweep again: its points are reused"
    )


def study_inert_keys(base: Scenario) -> dict[str, str]:
    """The keys of ``base`` that its runs do not read (the study's ``inert_keys``), each with
    the reason: varying one would run the same point again and again."""
    from . import studies

    inert = studies.get(base.study).inert_keys
    return inert(base) if inert is not None else {}


def _preflight(study, scenario) -> None:
    """Refuse, before anything runs, a point whose time step cannot resolve its contacts."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        study.preflight(scenario)


def load(path: str | Path, vary: list[str] = (), repeats: int | None = None, quick: bool = False) -> Sweep:
    """A sweep from a scenario file (its ``[sweep]`` table, if any) and the command line's
    ``--vary`` (added to the file's, or replacing a key it also names) and ``--repeats``."""
    from .scenario import from_dict, read_toml

    data = read_toml(path)
    table = data.pop("sweep", {})
    if not isinstance(table, dict):
        raise _core.ParameterError(f"{path}: `sweep` must be a table")
    options = validate(SweepOptions, table, name_of=lambda loc: "sweep." + ".".join(map(str, loc)))
    given = [parse_vary(v) for v in vary]
    twice = sorted({k for k, _ in given if sum(k == kk for kk, _ in given) > 1})
    if twice:
        raise _core.ParameterError(f"`--vary {twice[0]}` is given more than once: give all its values in one --vary")
    more = dict(given)
    options = options.model_copy(update={"vary": {**options.vary, **more}, **({"repeats": repeats} if repeats is not None else {})})
    if options.repeats < 1:
        raise _core.ParameterError(f"`--repeats` must be >= 1, got {options.repeats}")
    return build(from_dict(data), options, quick)


# -- reading the results --------------------------------------------------------------------

@dataclass
class Series:
    """The output against the first varied key for one combination of the other varied keys:
    the mean of the repeats and its error bar at each x."""

    label: str
    x: np.ndarray
    y: np.ndarray
    err: np.ndarray
    n: np.ndarray


def aggregate(sweep: Sweep, rows: list[dict], output: str | None = None, error: str | None = None) -> list[Series]:
    """Group the finished rows: mean over repeats, error bar = standard error of the repeats'
    mean when there are several, else the run's own error key (0 when it has none)."""
    output = output or sweep.output
    error = error if output != sweep.output or error else sweep.error
    keys = list(sweep.options.vary)
    xkey, others = (keys[0], keys[1:]) if keys else (None, [])
    groups: dict[tuple, dict] = {}
    for r in rows:
        if r["status"] != "done" or not isinstance(r.get(output), (int, float)) or isinstance(r.get(output), bool):
            continue
        g = groups.setdefault(tuple(r[k] for k in others), {})
        g.setdefault(r[xkey] if xkey else 0, []).append(r)
    series = []
    for combo, byx in groups.items():
        xs = sorted(byx)
        y, e, n = [], [], []
        for x in xs:
            vals = np.array([float(r[output]) for r in byx[x]])
            y.append(vals.mean())
            n.append(len(vals))
            if len(vals) > 1:
                e.append(vals.std(ddof=1) / math.sqrt(len(vals)))
            else:
                own = byx[x][0].get(error) if error else None
                e.append(float(own) if isinstance(own, (int, float)) and own is not None and math.isfinite(own) else 0.0)
        label = ", ".join(f"{k.split('.')[-1]} = {v}" for k, v in zip(others, combo))
        series.append(Series(label, np.array(xs, dtype=float), np.array(y), np.array(e), np.array(n)))
    return series


def plot_sweep(out: Path, sweep: Sweep, rows: list[dict], output: str | None = None, name: str | None = None) -> str | None:
    """The chosen output against the first varied key, with error bars; the file's name."""
    from .plots import errorbar_plot

    output = output or sweep.output
    keys = list(sweep.options.vary)
    if not keys or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in sweep.options.vary[keys[0]]):
        return None  # nothing varied, or the first key's values are not numbers (an axis needs them)
    series = aggregate(sweep, rows, output)
    if not series:
        return None
    name = name or f"{output.replace('.', '_')}.png"
    cls = type(sweep.base)
    errorbar_plot(out / name, series, axis_label(cls, keys[0]), axis_label(cls, output), sweep.options.log_x, sweep.options.log_y,
                  sweep.options.title)
    return name
