"""Plots (matplotlib, Agg backend): written to files, never shown."""

from __future__ import annotations

import math
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import _core  # noqa: E402
from .rundir import temporary_path  # noqa: E402


def save_figure(fig, path: Path, dpi: int) -> Path:
    """Write ``fig`` to ``path`` (its format from the suffix, PNG without one) through a temporary
    name in the same directory and a rename, as every file of a run is written, and close it."""
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    tmp = temporary_path(path)
    try:
        fig.savefig(tmp, dpi=dpi, format=fmt)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
        plt.close(fig)
    return path


def _save(fig, ax, path: Path, legend: bool = True) -> Path:
    if legend:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path, 130)


def force_approach_loop(path: Path, results, gamma_a: float, gamma_r: float, r_star: float, e_star: float) -> Path:
    """P/Pc against α/α_f (Pc, α_f of Γr) for each collision, with both JKR curves (Fig. 1).

    Without adhesion (Γr = 0: Pc = α_f = 0) the loop is drawn in physical units, P in µN
    against α in nm, with the Hertz curve.
    """
    pc = _core.pull_off_force(gamma_r, r_star)
    af = _core.alpha_f(pc, r_star, e_star)
    adhesive = pc > 0 and af > 0
    # Scales of the axes: normalised with adhesion, µN and nm without.
    p_unit, a_unit = (pc, af) if adhesive else (1e-6, 1e-9)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    top = max(float(np.max(r.history["probe_alpha"][:, 0])) for r in results)
    lo = -1.0 * af if adhesive else 0.0
    grid = np.linspace(lo, max(top, 1.5 * af), 600)
    curves = ((gamma_a, ":", "JKR, Γa"), (gamma_r, "--", "JKR, Γr")) if adhesive else ((0.0, "--", "Hertz"),)
    for gamma, style, label in curves:
        p = [_core.jkr_force(a, r_star, e_star, gamma) for a in grid]
        ok = np.array([v is not None for v in p])
        ax.plot(grid[ok] / a_unit, np.array([v for v in p if v is not None]) / p_unit, style, color="grey", label=label)
    for r in results:
        h = r.history
        # contact and the Hamaker neck just before it (not the whole approach)
        near = h["probe_alpha"][:, 0] > (-1.5 * af if adhesive else 0.0)
        m = (h["probe_in_contact"][:, 0] > 0) | ((h["probe_normal_force"][:, 0] != 0) & near)
        ax.plot(h["probe_alpha"][m, 0] / a_unit, h["probe_normal_force"][m, 0] / p_unit, lw=1.2, label=f"V = {r.velocity:g} m/s")
    ax.axhline(0, color="k", lw=0.5)
    if adhesive:
        ax.set_xlabel("α / α_f  (α_f of Γr)")
        ax.set_ylabel("P / Pc  (Pc = 3πΓr R*)")
        ax.set_title(f"Force–approach loop, Γa = {gamma_a:g}, Γr = {gamma_r:g} J/m²")
    else:
        ax.set_xlabel("approach α (nm)")
        ax.set_ylabel("normal force P (µN)")
        ax.set_title("Force–approach curve without adhesion (Hertz)")
    return _save(fig, ax, path)


def restitution_vs_speed(path: Path, results, theory=None) -> Path:
    """Normal restitution against impact speed; `theory` = (speeds, e) to overlay."""
    fig, ax = plt.subplots(figsize=(5.5, 4))
    v = [r.velocity for r in results]
    e = [math.nan if r.restitution is None else r.restitution for r in results]  # None: never touched
    ax.plot(v, e, "o-", label="simulation")
    if theory is not None:
        ax.plot(theory[0], theory[1], "--", color="grey", label="single-Γ JKR theory")
    ax.set_xscale("log")
    ax.set_xlabel("impact speed V (m/s)")
    ax.set_ylabel("normal restitution e")
    ax.set_ylim(-0.02, 1.02)
    return _save(fig, ax, path)


def shear_stress(path: Path, t, tau, summary: dict) -> Path:
    """τ(t) on the top wall, with the steady window and its mean ± standard error."""
    fig, ax = plt.subplots(figsize=(6.5, 4))
    ax.plot(np.asarray(t) * 1e3, tau, lw=0.8, color="C0", label="τ = −F_x / (L_x L_z)")
    if summary.get("steady_from") is not None:
        t0 = summary["steady_from"] * 1e3
        ax.axvspan(t0, float(t[-1]) * 1e3, color="C1", alpha=0.12, label="steady window")
    m, e = summary["shear_stress_mean"], summary["shear_stress_stderr"]
    ax.axhline(m, color="C1", lw=1.2, label=f"mean {m:.3g} ± {e:.2g} Pa")
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("shear stress on the top wall (Pa)")
    ax.set_title(f"Shear cell, solid fraction {summary['solid_fraction']:.3f}")
    return _save(fig, ax, path)


def disc_motion(path: Path, series: dict, release_row: int) -> Path:
    """Disc position and the force of the powder on it against time (the paper's Fig. 8)."""
    t = np.asarray(series["time"]) * 1e3
    fig, ax = plt.subplots(figsize=(6.5, 4))
    ax.plot(t, np.asarray(series["disc_position"]) * 1e6, color="C0", lw=1.0, label="disc position")
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("disc position (µm)", color="C0")
    ax.axvline(t[release_row], color="0.6", lw=0.8, ls="--", label="end of settling")
    ax2 = ax.twinx()
    ax2.plot(t[1:], np.asarray(series["disc_force"])[1:] * 1e3, color="C3", lw=0.6, label="force of the powder on the disc")
    ax2.set_ylabel("force on the disc (mN)", color="C3")
    lines = ax.get_legend_handles_labels()
    lines2 = ax2.get_legend_handles_labels()
    ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], fontsize=8, loc="upper left")
    fig.tight_layout()
    return save_figure(fig, path, 130)


def force_loop(path: Path, series: dict, windows, disc_area: float, summary: dict) -> Path:
    """Force per disc area against disc position for each cycle (the paper's Fig. 9); the
    area of a loop is the energy the powder took over that cycle."""
    y = np.asarray(series["disc_position"])
    f = np.asarray(series["disc_force"])
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for k, (i0, i1) in enumerate(windows):
        label = "first cycle" if k == 0 else f"cycle {k + 1}"
        ax.plot(y[i0 + 1 : i1 + 1] * 1e6, f[i0 + 1 : i1 + 1] / disc_area, lw=0.8, alpha=0.5 if k == 0 else 1.0, label=label)
    if not windows:  # no complete cycle (a free disc stopped at once): the path it took
        ax.plot(y[1:] * 1e6, f[1:] / disc_area, lw=0.8, label="whole run")
    e = summary.get("energy_per_cycle_mean")
    ax.set_title("Piston: force per disc area vs position" + (f" (E = {e:.3g} J/cycle)" if e is not None else ""))
    ax.set_xlabel("disc position (µm)")
    ax.set_ylabel("force of the powder per disc area (Pa)")
    return _save(fig, ax, path)


def free_decay(path: Path, series: dict, empty: dict, rest: float, summary: dict) -> Path:
    """The free drive: the disc's displacement from the spring's rest position against time,
    with and without powder."""
    fig, ax = plt.subplots(figsize=(6.5, 4))
    ax.plot(np.asarray(empty["time"]) * 1e3, (np.asarray(empty["disc_position"]) - rest) * 1e6, color="0.6", lw=0.8, label=f"without powder (ζ = {summary['damping_ratio_empty'] or 0:.2g})")
    z = summary["damping_ratio"]
    ax.plot(np.asarray(series["time"]) * 1e3, (np.asarray(series["disc_position"]) - rest) * 1e6, color="C0", lw=1.0, label="with powder" + (f" (ζ = {z:.3g})" if z is not None else ""))
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("disc displacement from rest (µm)")
    return _save(fig, ax, path)


def errorbar_plot(path: Path, series, xkey: str, ykey: str, log_x: bool = False, log_y: bool = False, title: str = "") -> Path:
    """``series`` (sweep.Series: label, x, y, err) as points with error bars joined by lines."""
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for s in series:
        ax.errorbar(s.x, s.y, yerr=s.err, fmt="o-", capsize=3, label=s.label or None)
    if log_x:
        ax.set_xscale("log")
    if log_y:
        ax.set_yscale("log")
    ax.set_xlabel(xkey)
    ax.set_ylabel(ykey)
    if title:
        ax.set_title(title)
    return _save(fig, ax, path, legend=any(s.label for s in series))


def mechanism_plot(path: Path, x, stress, stress_err, by_mechanism: dict, xlabel: str, ylabel: str, mech_label: str,
                   log_x: bool = False, title: str = "") -> Path:
    """The main output (left) and the dissipation split by mechanism (right) against x."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.3))
    a.errorbar(x, stress, yerr=stress_err, fmt="o-", capsize=3, color="k")
    a.set_xlabel(xlabel)
    a.set_ylabel(ylabel)
    for name, values in by_mechanism.items():
        b.plot(x, values, "o-", label=name)
    b.set_xlabel(xlabel)
    b.set_ylabel(mech_label)
    b.set_yscale("log", nonpositive="mask")  # the mechanisms span decades; a zero (no hysteresis at Γa = Γr) is left out
    for ax in (a, b):
        if log_x:
            ax.set_xscale("log")
    if title:
        fig.suptitle(title)
    return _save(fig, b, path)
