"""The reference of every scenario key, generated from the studies' option models: Markdown
for docs/scenarios.md (``powderdamp schema --markdown``) and plain text for a terminal."""

from __future__ import annotations

import re
import typing
from typing import Literal

from .cli_options import _base, flag_of
from .options import field_unit


def _type_name(annotation) -> str:
    t = _base(annotation)
    if typing.get_origin(t) is Literal:
        return "string"
    if typing.get_origin(t) is list:
        return "list of float"
    return getattr(t, "__name__", str(t))


def _allowed(model, name) -> str:
    f = model.model_fields[name]
    t = _base(f.annotation)
    if typing.get_origin(t) is Literal:
        return ", ".join(f'`"{a}"`' for a in typing.get_args(t))
    parts = []
    for m in f.metadata:
        for attr, op in (("gt", ">"), ("ge", "≥"), ("lt", "<"), ("le", "≤")):
            v = getattr(m, attr, None)
            if v is not None:
                parts.append(f"{op} {v}")
    return ", ".join(parts) or "any"


def _default(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, str):
        return f'`"{v}"`'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return "[" + ", ".join(map(str, v)) + "]"
    return f"{v:g}" if isinstance(v, float) else str(v)


def _summary(model) -> str:
    """A section's class doc without its "(section ``[x]``)" tag."""
    return re.sub(r"\s*\(section ``\[\w+\]``[^)]*\)", "", " ".join((model.__doc__ or "").split()))


def rows(study):
    """(section, key, type, unit, default, allowed, flag, doc) for every key of ``study``."""
    for section, model in study.scenario.sections().items():
        for name, f in model.model_fields.items():
            flag = "–" if f"{section}.{name}" in study.cli_skip else flag_of(study, section, name)
            doc = " ".join((f.description or "").split())
            yield section, name, _type_name(f.annotation), field_unit(model, name), _default(f.default), _allowed(model, name), flag, doc


def markdown(study) -> str:
    """The Markdown reference of one study."""
    out = [f"### `study = \"{study.name}\"` — `powderdamp {study.command}`"]
    section = None
    for sec, name, typ, u, default, allowed, flag, doc in rows(study):
        if sec != section:
            model = study.scenario.sections()[sec]
            out += ["", f"`[{sec}]` — {_summary(model)}", "",
                    "| key | type | unit | default | allowed | flag | meaning |", "|---|---|---|---|---|---|---|"]
            section = sec
        out.append(f"| `{name}` | {typ} | {u} | {default} | {allowed} | `{flag}` | {doc} |")
    return "\n".join(out) + "\n"


def text(study) -> str:
    """A plain-text listing of every key of one study."""
    out = [f"study = \"{study.name}\"   (powderdamp {study.command})"]
    section = None
    for sec, name, typ, u, default, allowed, flag, doc in rows(study):
        if sec != section:
            out.append(f"[{sec}]")
            section = sec
        unit_text = "" if u in ("1", "") else f" {u}"
        out.append(f"  {name} = {default.strip('`')}{unit_text}   ({typ}; {allowed}; {flag})  {doc}")
    return "\n".join(out) + "\n"


BEGIN = "<!-- BEGIN GENERATED: powderdamp schema --markdown -->"
END = "<!-- END GENERATED -->"


def all_markdown() -> str:
    from .studies import STUDIES

    return "\n".join(markdown(s) for s in STUDIES.values())


def update(path) -> bool:
    """Rewrite the generated part of a Markdown file (between BEGIN and END); True if it changed."""
    from pathlib import Path

    p = Path(path)
    text = p.read_text()
    a, b = text.index(BEGIN), text.index(END) + len(END)
    new = text[:a] + BEGIN + "\n\n" + all_markdown() + "\n" + END + text[b:]
    if new != text:
        p.write_text(new)
    return new != text


if __name__ == "__main__":  # python -m powderdamp.schema_doc docs/scenarios.md
    import sys

    for f in sys.argv[1:]:
        print(f"{f}: {'updated' if update(f) else 'current'}")
