"""Writing results: CSV time series and JSON summaries, each atomically (rundir.atomic_write)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .rundir import atomic_write


def write_csv(path: Path, columns: dict[str, np.ndarray]) -> Path:
    """Write equal-length 1-D columns with a header line of their names (units in names),
    atomically (a temporary name, then a rename)."""
    import io

    names = list(columns)
    data = np.column_stack([np.asarray(columns[k], dtype=float) for k in names])
    buf = io.StringIO()
    np.savetxt(buf, data, delimiter=",", header=",".join(names), comments="", fmt="%.10e")
    return atomic_write(path, buf.getvalue())


def _clean(obj):
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj) + 0.0  # −0.0 (an empty piston's energy) reads as 0.0
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def to_json(obj) -> str:
    """JSON text with numpy scalars converted, non-finite numbers as null and −0.0 as 0.0."""
    return json.dumps(_clean(obj), indent=2)


def write_json(path: Path, obj) -> Path:
    """Write ``obj`` as JSON, atomically."""
    return atomic_write(path, to_json(obj) + "\n")
