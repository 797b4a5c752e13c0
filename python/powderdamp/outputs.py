"""Writing results: CSV time series and JSON summaries, into a run directory."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np


def run_dir(path: str | Path) -> Path:
    """Create (if needed) and return the output directory; a path that cannot be one is a
    :class:`ParameterError` naming ``--out``."""
    from ._core import ParameterError

    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
        probe = p / ".powderdamp-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise ParameterError(f"`--out` {p}: cannot write a run directory there ({e.strerror or e})") from None
    return p


def write_csv(path: Path, columns: dict[str, np.ndarray]) -> Path:
    """Write equal-length 1-D columns with a header line of their names (units in names)."""
    names = list(columns)
    data = np.column_stack([np.asarray(columns[k], dtype=float) for k in names])
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.10e")
    return path


def _clean(obj):
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def to_json(obj) -> str:
    """JSON text with numpy scalars converted and non-finite numbers as null."""
    return json.dumps(_clean(obj), indent=2)


def write_json(path: Path, obj) -> Path:
    path.write_text(to_json(obj) + "\n")
    return path
