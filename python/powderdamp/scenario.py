"""Scenario files: versioned TOML, one schema per study (docs/scenarios.md).

``study = "<name>"`` picks the study (:mod:`powderdamp.studies`); its scenario model types and
checks every section (:mod:`powderdamp.options`). Unknown keys are refused with the closest
valid key suggested, and every error names the key as written in the file (``cell.gap``).
Units are SI. A run directory stores the resolved scenario (``scenario.toml``, every key
written), which loads back to the same scenario.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ._core import ParameterError
from .options import SCHEMA_VERSION, Scenario, as_toml, validate

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib


def from_dict(data: dict) -> Scenario:
    """Build and validate a scenario from parsed TOML."""
    from . import studies

    if not isinstance(data, dict):
        raise ParameterError("a scenario must be a table of keys")
    schema = data.get("schema")
    if "schema" not in data:
        raise ParameterError(f"`schema` is missing: a scenario file starts with `schema = {SCHEMA_VERSION}`")
    if type(schema) is not int or schema != SCHEMA_VERSION:
        raise ParameterError(f"`schema` must be the integer {SCHEMA_VERSION}, got {as_toml(schema)}")
    study = studies.get(data.get("study"))
    return validate(study.scenario, data)


def read_toml(path: str | Path) -> dict:
    """The parsed TOML of a scenario file, with errors a user can act on."""
    p = Path(path)
    try:
        return tomllib.loads(p.read_text(encoding="utf-8-sig"))  # a byte-order mark (some editors write one) read as TOML
    except FileNotFoundError:
        raise ParameterError(f"scenario file not found: {p}") from None
    except IsADirectoryError:
        raise ParameterError(f"scenario file is a directory: {p}") from None
    except UnicodeDecodeError:
        raise ParameterError(f"{p}: not a text file") from None
    except tomllib.TOMLDecodeError as e:
        raise ParameterError(f"{p}: not valid TOML: {e}") from None


def load(path: str | Path) -> Scenario:
    """Read and validate a scenario file (a sweep's file is refused: ``powderdamp sweep``)."""
    data = read_toml(path)
    if isinstance(data, dict) and "sweep" in data:
        raise ParameterError(f"{path} defines a sweep (its [sweep] table): run it with `powderdamp sweep {path}`")
    return from_dict(data)


def with_overrides(s: Scenario, **sections) -> Scenario:
    """A copy with some fields of some sections replaced, validated:
    ``with_overrides(s, cell={"gap": 1e-3})``."""
    data = s.model_dump(by_alias=True)
    for k, v in sections.items():
        if not isinstance(data.get(k), dict):
            known = ", ".join(name for name, value in data.items() if isinstance(value, dict))
            raise ParameterError(f"`{k}`: not a section of a {s.study} scenario (its sections: {known})")
        if v:
            if not isinstance(v, dict):
                raise ParameterError(f"`{k}`: give a dict of its fields, got {v!r}")
            data[k] = {**data[k], **v}
    return validate(type(s), data)
