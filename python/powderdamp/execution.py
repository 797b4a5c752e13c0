"""Running a study into its run directory: the steps every way of starting a run shares (the
study commands, ``powderdamp run``, ``resume`` and the points of a sweep).

The directory is taken (rundir.py: locked, refused or replaced whole), the resolved
``scenario.toml`` and ``diagnostics.json`` written, the study run, ``result.json`` written and
the checkpoints a finished run no longer needs removed.
"""

from __future__ import annotations

from pathlib import Path

from . import _core
from .outputs import write_json
from .rundir import RunDirectory, atomic_write
from .runloop import CHECKPOINT, PREVIOUS
from .series import provenance


def run_in_directory(study, scenario, out, diagnostics: dict | None = None, replace: bool = False, resume: bool = False,
                     progress: bool = False):
    """Run ``scenario`` of ``study`` into ``out``; the :class:`StudyResult` and the directory.
    A run that is interrupted raises :class:`powderdamp.runloop.Interrupted` (its checkpoint
    written); a bad input found only once the run started leaves nothing behind."""
    from .studies import RunContext

    with RunDirectory(out, replace=replace, resume=resume) as rd:
        outdir = rd.path
        if not resume:
            text = scenario.to_toml()
            atomic_write(outdir / "scenario.toml", text)  # first: the marker of a run's directory
            atomic_write(outdir / STARTED, text)
            write_json(outdir / "diagnostics.json", diagnostics or {})
        else:
            check_unchanged(outdir)
        ctx = RunContext(outdir=outdir, progress=progress, provenance=provenance(scenario), resume=resume)
        try:
            result = study.run(scenario, ctx)
        except (_core.ParameterError, ValueError):
            if not resume:
                rd.discard()
            raise
        write_json(outdir / "result.json", result.summary)
        # A report made while the run went on (`powderdamp report`) is of a partial run.
        (outdir / "report.json").unlink(missing_ok=True)
        for name in (CHECKPOINT, PREVIOUS):
            (outdir / name).unlink(missing_ok=True)
    return result, Path(outdir)


STARTED = ".scenario.toml.started"
"""The scenario a run started with, kept beside ``scenario.toml`` so that a resume can tell
when that file has been changed since (:func:`check_unchanged`)."""


def check_unchanged(outdir: Path) -> None:
    """Refuse to resume a run whose ``scenario.toml`` differs from the one it started with: the
    run goes on from its checkpointed state, so a changed dt, bin or material was ignored or
    mixed two recording rates into one series, and the directory then described another run.
    (A run started before this check kept no copy and is not checked.)"""
    started = Path(outdir) / STARTED
    if started.exists() and started.read_bytes() != (Path(outdir) / "scenario.toml").read_bytes():
        raise _core.ParameterError(
            f"`RUN_DIR` {outdir}: scenario.toml has changed since the run started, and a resumed run goes on from its "
            f"checkpoint as the run it was: put it back (the run's own is {STARTED} there), or run the new scenario "
            f"afresh (--replace, or another directory)"
        )


def can_resume(outdir: Path) -> bool:
    """Whether ``outdir`` holds an unfinished run with something to continue from (a
    checkpoint, or a collision's finished speeds)."""
    outdir = Path(outdir)
    if not (outdir / "scenario.toml").exists() or (outdir / "result.json").exists():
        return False
    return any((outdir / n).exists() for n in (CHECKPOINT, PREVIOUS)) or any(outdir.glob("*.partial.h5"))
