"""A study's command line, generated from its scenario model.

Every field of every section gets a flag named after it (``material.gamma_a`` → ``--gamma-a``;
a study may rename one, e.g. when two sections share a name), typed from the annotation (an
integer, a number, a choice of the Literal's names, ``true``/``false`` or a comma-separated
list), with the field's documentation, unit and default as help. A flag left out keeps the
scenario's default, so each default is written once, in the model.
"""

from __future__ import annotations

import types
import typing
from typing import Literal

import click

from .options import Scenario, Section, field_unit


def _base(annotation):
    """The type inside ``X | None``."""
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if typing.get_origin(annotation) in (typing.Union, types.UnionType) and len(args) == 1:
        return args[0]
    return annotation


def _floats(ctx, param, value):
    if value is None:
        return None
    items = [v.strip() for v in value.split(",")]
    if not any(items):
        raise click.BadParameter("give at least one value")
    if not all(items):
        raise click.BadParameter(f"an empty value in '{value}': give numbers separated by single commas")
    try:
        return [float(v) for v in items]
    except ValueError:
        raise click.BadParameter(f"expected a comma-separated list of numbers, got '{value}'") from None


def _click_type(annotation):
    t = _base(annotation)
    if typing.get_origin(t) is Literal:
        return {"type": click.Choice([str(a) for a in typing.get_args(t)])}
    if t is bool:
        return {"type": click.BOOL}
    if t is int:
        return {"type": click.INT}
    if t is float:
        return {"type": click.FLOAT}
    if typing.get_origin(t) is list:
        return {"type": str, "callback": _floats}
    return {"type": str}


def flag_of(study, section: str, name: str) -> str:
    """The command-line flag of ``section.name`` in ``study``."""
    return study.cli_names.get(f"{section}.{name}", "--" + name.replace("_", "-"))


def flags(study) -> dict[str, tuple[str, str]]:
    """Every flag of a study: flag → (section, field), in the order of the scenario model."""
    out: dict[str, tuple[str, str]] = {}
    for section, model in study.scenario.sections().items():
        for name in model.model_fields:
            if f"{section}.{name}" in study.cli_skip:
                continue
            flag = flag_of(study, section, name)
            if flag in out:
                raise RuntimeError(f"study {study.name}: flag {flag} names both {'.'.join(out[flag])} and {section}.{name}; rename one in cli_names")
            out[flag] = (section, name)
    return out


def _help(model: type[Section], name: str) -> str:
    f = model.model_fields[name]
    doc = " ".join((f.description or "").split())
    u = field_unit(model, name)
    default = f.default
    def show(v) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return f"{v:.6g}" if float(f"{v:.6g}") == v else repr(v)  # 6.895e+10, not 68950000000.0
        return str(v)

    shown = "none" if default is None else (",".join(map(show, default)) if isinstance(default, list) else show(default))
    unit_text = f" [{u}]" if u not in ("1", "") else ""
    return f"{doc}{unit_text} (default {shown})"


def options(study):
    """Click decorators for every flag of ``study`` (each with default ``None``: not given)."""
    decorators = []
    for flag, (section, name) in flags(study).items():
        model = study.scenario.sections()[section]
        if _base(model.model_fields[name].annotation) is bool:
            # A switch: --contact-network / --no-contact-network (left out: the file's or the default).
            names = (f"{flag}/--no-{flag.removeprefix('--')}", f"{section}__{name}")
            decorators.append(click.option(*names, default=None, help=_help(model, name)))
            continue
        kw = _click_type(model.model_fields[name].annotation)
        decorators.append(click.option(flag, f"{section}__{name}", default=None, help=_help(model, name), **kw))
    return decorators


def scenario_from_flags(study, values: dict) -> Scenario:
    """The study's scenario with the flags given (``section__field`` keys, ``None`` when left
    out) applied over its defaults; errors name the flag."""
    from .options import validate

    data: dict[str, dict] = {}
    for key, v in values.items():
        if v is not None:
            section, name = key.split("__", 1)
            data.setdefault(section, {})[name] = v
    by_field = {v: k for k, v in flags(study).items()}
    return validate(study.scenario, data, name_of=lambda loc: by_field.get(tuple(loc[:2])) if len(loc) >= 2 else None)
