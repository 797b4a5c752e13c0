"""What a study is: typed options, a run that writes its files, and a report.

A study module defines its scenario model (a :class:`~powderdamp.options.Scenario` with its
sections), a ``run(scenario, ctx) -> StudyResult`` that builds the system, runs it, writes its
files into ``ctx.outdir`` and returns the machine-readable summary, and a ``STUDY`` object
registered in :mod:`powderdamp.studies`. The command line and docs/scenarios.md are generated
from the scenario model; see the README ("Adding a study").
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ..options import Scenario
from ..preflight import Characteristic  # noqa: F401 (annotation)


@dataclass
class RunContext:
    """Where and how a study runs: its output directory and whether to show progress."""

    outdir: Path
    progress: bool = False
    provenance: dict = field(default_factory=dict)
    """Stored with the run's time series (:func:`powderdamp.series.provenance`)."""
    resume: bool = False
    """Continue the run in ``outdir`` from its checkpoint (:mod:`powderdamp.runloop`)."""


@dataclass
class StudyResult:
    """What a study returns: the JSON summary (stable keys, SI), the report lines for a
    terminal, and the files it wrote (names relative to the output directory)."""

    summary: dict | list
    lines: list[str] = field(default_factory=list)
    files: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class Study:
    """A registered study: the scenario's ``study`` value, its command, options and run."""

    name: str
    command: str
    scenario: type[Scenario]
    run: Callable[[Scenario, RunContext], StudyResult]
    help: str
    default_out: str
    cli_names: dict[str, str] = field(default_factory=dict)
    """Command-line flags that differ from the field name: ``{"section.field": "--flag"}``."""
    cli_skip: tuple[str, ...] = ()
    """Fields without a flag (``"section.field"``): set them in a scenario file."""
    characteristic: Callable[[Scenario], "Characteristic"] | None = None
    """The radius and speed the time step must resolve (:mod:`powderdamp.preflight`)."""
    report: Callable | None = None
    """``report(scenario, outdir, series, facts) -> StudyResult``: the plots and summary re-made
    from a run's time series file (``powderdamp report``)."""
    report_columns: dict = field(default_factory=dict)
    """The time series' keys → the columns of its file (for ``report``)."""
    resumable: bool = False
    """Whether ``run`` checkpoints and can continue with ``RunContext.resume``."""
    json_help: str = "Print one JSON object (SI units)."
    """The help of the command's ``--json``: what it prints."""
    estimate: Callable[..., dict] | None = None
    """``estimate(scenario, name_of)``: particle counts, steps and estimated wall clock of a run
    (:func:`preflight.estimate`); refuses cells too large to pack, naming the keys by
    ``name_of``."""
    inert_keys: Callable[[Scenario], dict[str, str]] | None = None
    """``inert_keys(scenario)``: the keys its runs do not read (``{"section.field": why}``),
    which a sweep refuses to vary."""
    refuse: Callable[[Scenario, Callable[[str], str]], None] | None = None
    """``refuse(scenario, name_of)``: what the study refuses before a run beyond the time
    step's checks, raising a ParameterError that names the keys by ``name_of``."""

    def preflight(self, scenario: Scenario, name_of=lambda key: key) -> dict:
        """Check the scenario before it runs (refusing what the step cannot resolve, warning
        about what it resolves coarsely); the diagnostics."""
        from ..preflight import run_checks

        c = self.characteristic(scenario)
        diagnostics = run_checks(scenario.material, scenario.contact, scenario.run.dt, c, name_of)
        if self.refuse is not None:
            self.refuse(scenario, name_of)
        return diagnostics
