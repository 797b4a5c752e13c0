"""The study registry: ``study = "<name>"`` in a scenario file picks the study here.

To add a study, write one module in this package (options, builder, run loop, report; see
:mod:`.base`) ending in ``STUDY = Study(...)``, and list it below.
"""

from __future__ import annotations

from ..options import ParameterError, as_toml
from .base import RunContext, Study, StudyResult
from . import collision, piston, shear

STUDIES: dict[str, Study] = {m.STUDY.name: m.STUDY for m in (collision, shear, piston)}
"""Registered studies by their scenario name."""


def get(name) -> Study:
    """The study of a scenario's ``study`` value, or a :class:`ParameterError` naming the choices."""
    choices = ", ".join(as_toml(k) for k in STUDIES)
    if name is None:
        raise ParameterError(f"`study` is missing: give one of {choices} (`study = \"shear\"`)")
    if not isinstance(name, str) or name not in STUDIES:
        raise ParameterError(f"`study` must be one of {choices}, got {as_toml(name)}")
    return STUDIES[name]


__all__ = ["STUDIES", "RunContext", "Study", "StudyResult", "get"]
