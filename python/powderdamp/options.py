"""Typed options of the studies: one pydantic model per section of a scenario, written once.

A section's fields carry their type, default, range (pydantic constraints), unit
(:func:`unit`) and documentation (the attribute docstring). From them come the scenario-file
loader (``scenario.py``), each study's command line (``cli_options.py``) and the reference
tables of docs/scenarios.md (``schema_doc.py``), so that a default or a choice name cannot
drift between them.

Conventions: SI units; ``int`` fields take integers only (not 1.0, not booleans); ``float``
fields take integers or finite floats; unknown keys are refused with the closest valid key
suggested. Errors are :class:`ParameterError` naming the key as the user wrote it.
"""

from __future__ import annotations

import difflib
from typing import Any, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from ._core import ParameterError

SCHEMA_VERSION = 1
MAX_RUN_STEPS = 10**10
"""Most steps of one run (about twelve days at 100 µs a step): a longer run is refused."""


class FieldProblem(ValueError):
    """A problem found by a section's or scenario's own validator, naming the field it is
    about (``"teeth"``, or ``"cell.gap"`` from a scenario), so the error can name the key."""

    def __init__(self, field: str, message: str):
        super().__init__(message)
        self.field = field


def unit(u: str) -> dict:
    """Field metadata naming the unit of a value (``Field(..., json_schema_extra=unit("m"))``)."""
    return {"unit": u}


def option(default: Any, u: str = "1", **constraints) -> Any:
    """A field with its default, unit and pydantic constraints (``gt``, ``ge``, ``lt``, ``le``)."""
    return Field(default, json_schema_extra=unit(u), **constraints)


def field_unit(model: type[BaseModel], name: str) -> str:
    extra = model.model_fields[name].json_schema_extra
    return extra.get("unit", "1") if isinstance(extra, dict) else "1"


class Section(BaseModel):
    """A table of a scenario file: typed, frozen, unknown keys refused."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, strict=True, allow_inf_nan=False, use_attribute_docstrings=True, validate_default=True
    )

    def to_dict(self) -> dict:
        return self.model_dump()


class Scenario(Section):
    """A whole scenario: ``schema``, ``study`` and the study's sections."""

    STUDY: ClassVar[str] = ""
    schema_: Literal[1] = Field(SCHEMA_VERSION, alias="schema")
    """Version of the scenario schema (the integer 1)."""

    model_config = ConfigDict(populate_by_name=True, **{k: v for k, v in Section.model_config.items()})

    @field_validator("schema_", mode="before")
    @classmethod
    def _integer_schema(cls, v):
        if type(v) is not int:
            raise ValueError(f"must be the integer {SCHEMA_VERSION}")
        return v

    @classmethod
    def sections(cls) -> dict[str, type[Section]]:
        """The study's sections, in file order: name → section model."""
        return {k: f.annotation for k, f in cls.model_fields.items() if k not in ("schema_", "study")}

    def to_toml(self) -> str:
        """The resolved scenario as TOML: every key written, loading back to the same scenario."""
        lines = [f"schema = {SCHEMA_VERSION}", f'study = "{self.study}"']
        for name in self.sections():
            lines.append(f"\n[{name}]")
            for k, v in getattr(self, name).model_dump().items():
                if v is not None:
                    lines.append(f"{k} = {toml_value(v)}")
        return "\n".join(lines) + "\n"


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return str(v)


def _allowed(model: type[BaseModel], loc: tuple) -> list[str]:
    """The keys allowed at ``loc`` (the parent of an unknown key) in ``model``."""
    m = model
    for part in loc:
        f = m.model_fields.get(part) if isinstance(part, str) else None
        if f is None or not (isinstance(f.annotation, type) and issubclass(f.annotation, BaseModel)):
            return []
        m = f.annotation
    return [f.alias or k for k, f in m.model_fields.items()]


def as_toml(value) -> str:
    """A value as a scenario file writes it (``true``, ``"text"``, ``0.5``), for messages."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(as_toml(v) for v in value) + "]"
    if isinstance(value, dict):  # an inline table (or a [[section]]'s entry)
        return "{" + ", ".join(f"{k} = {as_toml(v)}" for k, v in value.items()) + "}"
    if hasattr(value, "isoformat"):  # a TOML date or time
        return f"{value.isoformat()} (a date or time)"
    return repr(value)


def _describe(err: dict) -> str:
    t, ctx = err["type"], err.get("ctx") or {}
    got = err.get("input")
    text = as_toml(got)
    shown = f", got {text if len(text) <= 80 else text[:77] + '…'}"
    if t in ("int_type", "int_parsing", "int_from_float"):
        return f"must be an integer{shown}"
    if t in ("float_type", "float_parsing"):
        return f"must be a number{shown}"
    if t == "finite_number":
        return f"must be a finite number{shown}"
    if t in ("string_type",):
        return f"must be a string{shown}"
    if t == "bool_type":
        return f"must be true or false{shown}"
    if t == "literal_error":
        return f"must be one of {ctx.get('expected', '')}{shown}"
    if t in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}[t]
        bound = next(iter(ctx.values()))
        return f"must be {op} {bound}{shown}"
    if t in ("model_type", "model_attributes_type", "dict_type"):
        return f"must be a table{shown}"
    if t in ("list_type", "tuple_type"):
        return f"must be a list{shown}"
    if t == "value_error":
        return str(ctx.get("error", err["msg"]))
    if t == "assertion_error":
        return err["msg"].removeprefix("Assertion failed, ")
    return f"{err['msg'][0].lower()}{err['msg'][1:]}{shown}"


def parameter_error(e: ValidationError, model: type[BaseModel], name_of=None) -> ParameterError:
    """A :class:`ParameterError` for the first problem in ``e``, naming the key as the user
    wrote it: ``name_of(loc)`` (e.g. a command-line flag) or the dotted path ``cell.gap``."""
    err = e.errors()[0]
    loc = tuple(p for p in err["loc"] if p != "schema_") or (("schema",) if "schema_" in err["loc"] else ())
    problem = (err.get("ctx") or {}).get("error")
    if isinstance(problem, FieldProblem):
        loc = (*loc, *problem.field.split("."))
    key = name_of(loc) if name_of else None
    key = key or ".".join(str(p) for p in loc)
    if err["type"] == "extra_forbidden":
        allowed = _allowed(model, loc[:-1])
        close = difflib.get_close_matches(str(loc[-1]), allowed, n=1)
        hint = f"; did you mean `{'.'.join([*map(str, loc[:-1]), close[0]])}`?" if close else ""
        return ParameterError(f"unknown key `{key}`{hint} (allowed: {', '.join(allowed)})")
    if err["type"] == "missing":
        return ParameterError(f"`{key}` is required")
    if not loc:
        return ParameterError(_describe(err))
    text = _describe(err)
    return ParameterError(f"`{key}` {text}" if text.startswith(("must", "=", "is ", "gives ")) else f"`{key}`: {text}")


def validate(model: type[BaseModel], data: dict, name_of=None):
    """``model.model_validate(data)``, with errors as :class:`ParameterError`."""
    try:
        return model.model_validate(data)
    except ValidationError as e:
        raise parameter_error(e, model, name_of) from None
