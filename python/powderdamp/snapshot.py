"""A picture of the particles: shaded spheres seen from the front (along −z), depth sorted,
coloured by speed, group, coordination number or the largest contact force on each; walls and
the disc in greys with a dark rim, so that they stand apart from the powder.

Reads a frame written by the run (``frames/frame_<step>.vtp``, or ``final.vtp``, which every
run writes at its end) with the standard library's XML parser.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import EllipseCollection  # noqa: E402

from ._core import ParameterError  # noqa: E402
from .plots import save_figure  # noqa: E402

COLOURS = ("speed", "group", "coordination", "force")


def read_frame(path: Path) -> dict:
    """The point and cell arrays of a frame (``positions``, ``radius``, ``velocity``, …)."""
    piece = ET.parse(path).getroot().find("PolyData/Piece")
    out = {}
    for a in piece.iter("DataArray"):
        data = np.array(a.text.split() if a.text else [], dtype=float).reshape(-1, int(a.get("NumberOfComponents")))
        out.setdefault(a.get("Name"), data if data.shape[1] > 1 else data[:, 0])
    lines = piece.find("Lines")
    if lines is not None and "normal_force" in out:
        conn = [a for a in lines.iter("DataArray") if a.get("Name") == "connectivity"][0]
        out["contacts"] = np.array(conn.text.split() if conn.text else [], dtype=int).reshape(-1, 2)
        out["contact_force"] = out["normal_force"][len(out["radius"]):]
    return out


def _speed_of(folder: str) -> float:
    """The speed a collision's `V<speed>` folder is named by (m/s; others last)."""
    try:
        return float(folder[1:])
    except ValueError:
        return math.inf


def frame_of(run_dir: Path, step: int | None) -> Path:
    """The frame of ``run_dir`` at ``step`` (the nearest one written), or the final state."""
    frames = sorted((run_dir / "frames").glob("frame_*.vtp")) if (run_dir / "frames").exists() else []
    if step is None:
        if (run_dir / "final.vtp").exists():
            return run_dir / "final.vtp"
        if frames:
            return frames[-1]
        per_speed = sorted((d.name for d in run_dir.glob("V*") if (d / "final.vtp").exists()), key=_speed_of)
        if per_speed:  # a collision of several speeds keeps each one's frames in V<speed>/
            raise ParameterError(f"{run_dir}: its frames are by speed: draw one of {', '.join(str(run_dir / d) for d in per_speed[:4])}"
                                 f"{', …' if len(per_speed) > 4 else ''}")
        raise ParameterError(f"{run_dir}: no frame to draw (no final.vtp, no frames/): run it, or with --trajectory-every")
    if not frames:
        raise ParameterError(f"`--step`: {run_dir} has no frames/ (run with --trajectory-every N to keep frames)")
    steps = np.array([int(f.stem.removeprefix("frame_")) for f in frames])
    return frames[int(np.argmin(np.abs(steps - step)))]


def render(frame: dict, path: Path, colour: str = "speed", title: str = "") -> Path:
    """Draw ``frame`` into a PNG at ``path``."""
    if colour not in COLOURS:
        raise ParameterError(f"`--color` must be one of {', '.join(COLOURS)}, got '{colour}'")
    x = frame["positions"]
    r = frame["radius"]
    group = frame["group"].astype(int)
    free = group < 0
    if colour == "speed":
        value, label = np.linalg.norm(frame["velocity"], axis=1), "speed (m/s)"
    elif colour == "group":
        value, label = group.astype(float), "group (−1: free)"
    elif colour == "coordination":
        value, label = frame["coordination"].astype(float), "coordination number"
    else:
        value, label = np.zeros(len(r)), "largest contact force (N)"
        if "contacts" in frame and len(frame["contacts"]):
            np.maximum.at(value, frame["contacts"][:, 0], np.abs(frame["contact_force"]))
            np.maximum.at(value, frame["contacts"][:, 1], np.abs(frame["contact_force"]))
        elif colour == "force":
            raise ParameterError("`--color force` needs frames with the contact network (output.contact_network = true)")
    order = np.argsort(x[:, 2])  # far (small z) first, near last
    depth = (x[:, 2] - x[:, 2].min()) / max(np.ptp(x[:, 2]), 1e-30)
    shade = 0.55 + 0.45 * depth
    cmap = plt.get_cmap("viridis")
    lo, hi = value[free].min() if free.any() else 0.0, value[free].max() if free.any() else 1.0
    norm = plt.Normalize(lo, hi if hi > lo else lo + 1.0)
    colours = np.array(cmap(norm(value)))
    colours[~free, :3] = np.array([0.55, 0.55, 0.6]) if colour != "group" else colours[~free, :3]
    colours[:, :3] *= shade[:, None]
    edges = np.where(free[:, None], np.array([[0.1, 0.1, 0.1, 0.4]]), np.array([[0.0, 0.0, 0.0, 1.0]]))
    extent = (x[:, :2] + r[:, None]).max(axis=0) - (x[:, :2] - r[:, None]).min(axis=0)  # of the spheres, x and y
    fig, ax = plt.subplots(figsize=(7, 7 * extent[1] / max(extent[0], 1e-30) * 0.9 + 1.5))
    coll = EllipseCollection(2 * r[order], 2 * r[order], np.zeros(len(r)), units="xy", offsets=x[order][:, :2],
                             offset_transform=ax.transData, facecolors=colours[order], edgecolors=edges[order], linewidths=0.4)
    ax.add_collection(coll)
    ax.set_xlim((x[:, 0] - r).min(), (x[:, 0] + r).max())
    ax.set_ylim((x[:, 1] - r).min(), (x[:, 1] + r).max())
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"{int(free.sum())} free particles (grey: walls and disc), seen along −z")
    sm = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=ax, label=label, shrink=0.8)
    fig.tight_layout()
    return save_figure(fig, path, 110)
