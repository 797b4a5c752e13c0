"""Guards during a run: checks after every chunk of a cell's run (also a chunk within a long
recorded bin, which records no row: the state is checked, the losses' series once its rows
come) that stop it with a message saying what went wrong, where, at which step, the likely
cause and the fix.

Checked (the engine itself stops on a non-finite state):
- an overlap of two particles beyond ``MAX_OVERLAP`` of the smaller radius at any step (the
  engine keeps the largest since the last chunk; spheres passing through each other are the
  extreme case);
- a free particle outside the walls (``y`` beyond the wall-centre planes by more than a radius);
- a loss that must only grow and decreases: friction and damping always, hysteresis in pinned
  mode (switch mode books a negative increment at each unloading → loading reversal, ledger.md;
  formation and rupture are signed by definition);
- the ledger's residual beyond ``MAX_RESIDUAL`` of the energy that went through the system (at
  least one contact's break energy Pc·α_f).

The study writes what was recorded before the guard is called, so a stopped run keeps its data.
"""

from __future__ import annotations

import numpy as np

from ._core import SimulationError
from .system import MECHANISMS

MAX_OVERLAP = 0.25
"""Largest overlap of a pair, as a fraction of the smaller radius (the contact laws assume
small overlaps; a run at the paper's settings stays below 1 %)."""
MAX_RESIDUAL = 0.1
"""Largest |residual| of the ledger, as a fraction of the energy through the system (external
work, dissipation and the initial energies); a sound run stays near 1 % at dt = 2 ns."""
NET_GAIN = 1e-3
"""Largest negative total dissipation allowed, as a fraction of the external and initial energies."""
LOSS_TOLERANCE = 1e-12
"""Round-off allowed in a cumulative loss, relative to the total dissipation."""


class RunGuard:
    """``on_chunk`` callable of :meth:`System.run` for a cell between walls
    whose centres lie at ``y_bottom`` and ``y_top``; ``free`` marks the free particles (input
    order)."""

    def __init__(self, system, y_bottom: float, y_top: float, free: np.ndarray):
        self.system = system
        self.y_bottom, self.y_top = y_bottom, y_top
        self.free = np.asarray(free, dtype=bool)
        self.radii = system.radii()
        self.monotone = ("friction", "damping", *(("hysteresis",) if system.model.hysteresis == "pinned" else ()))
        # The least energy the residual is judged against: one contact's break energy Pc·α_f
        # (Γr) of two free particles (none without adhesion). In a run's first steps little
        # energy has gone through, and a residual of 1e-15 J, 1e-4 of one contact's, was 21 %
        # of it: the guard's verdict then hung on whether a recorded row fell on that instant
        # (bin_steps 1 stopped the run, 5 did not).
        first = np.flatnonzero(self.free)[:2]
        self.least = 0.0
        if len(first) == 2 and system.model.adhesive:
            c = system.pair_constants(int(first[0]), int(first[1]))
            self.least = c["pc_r"] * c["alpha_f_r"]
        self.last = {m: 0.0 for m in self.monotone}

    def __call__(self, rec: dict) -> None:
        # A chunk within one long bin records no row (System.run): the state is checked all
        # the same, the losses' series when its rows come.
        rows = len(rec["step"]) > 0
        step, t = (int(rec["step"][-1]), float(rec["time"][-1])) if rows else (self.system.steps, self.system.time)
        where = f"at step {step} (t = {t:.4g} s)"
        # The most specific cause first: an overlap or an escape also ruins the energy books.
        self._overlap(where)
        self._escape(self.system.positions(), where)
        if rows:
            self._losses(rec, where)
        self._residual(rec, where)

    def _losses(self, rec, where):
        total = sum(float(rec[f"dissipated_{m}"][-1]) for m in MECHANISMS)
        tol = LOSS_TOLERANCE * max(abs(total), 1e-300)
        for m in self.monotone:
            series = np.concatenate([[self.last[m]], rec[f"dissipated_{m}"]])
            down = np.flatnonzero(np.diff(series) < -tol)
            if down.size:
                k = int(down[0])
                raise SimulationError(
                    f"the {m} loss decreased at step {int(rec['step'][k])} (t = {float(rec['time'][k]):.4g} s): a dissipation that turns negative means the contact law "
                    f"created energy; likely cause: a time step too large for the contacts (reduce dt), or "
                    f"`contact.spring_rescale = \"keep_force\"`"
                )
            self.last[m] = float(series[-1])

    def _residual(self, rec, where):
        led = self.system.ledger()
        total = sum(led[f"dissipated_{m}"] for m in MECHANISMS)
        work = abs(led["work_external"]) + abs(led["initial_kinetic"]) + abs(led["initial_stored"])
        if total < -NET_GAIN * max(work, 1e-300):
            raise SimulationError(
                f"the total dissipation is negative ({total:.3g} J) {where}: the contacts gave out more energy than they "
                f"took; likely cause: the switch model's upward force jumps at unloading → loading reversals with little "
                f"driving; use `contact.hysteresis = \"pinned\"`"
            )
        scale = abs(led["work_external"]) + sum(abs(led[f"dissipated_{m}"]) for m in MECHANISMS) + abs(led["initial_kinetic"]) + abs(led["initial_stored"])
        scale = max(scale, self.least)
        if scale > 0 and abs(led["residual"]) > MAX_RESIDUAL * scale:
            raise SimulationError(
                f"the energy ledger's residual reached {led['residual']:.3g} J, {100 * abs(led['residual']) / scale:.1f} % of the "
                f"energy through the system, {where} (at most {100 * MAX_RESIDUAL:g} %): the integration is not resolving the "
                f"contacts; reduce dt"
            )

    def _escape(self, x, where):
        y = x[self.free, 1]
        r = self.radii[self.free]
        out = np.flatnonzero((y < self.y_bottom - r) | (y > self.y_top + r))
        if out.size:
            i = int(np.flatnonzero(self.free)[out[0]])
            raise SimulationError(
                f"free particle {i} escaped the walls {where} (y = {x[i, 1]:.4g} m, walls at {self.y_bottom:.4g} and "
                f"{self.y_top:.4g} m): it passed between wall particles; likely cause: a time step too large for its "
                f"speed (reduce dt) or walls of particles far smaller than the free ones"
            )

    def _overlap(self, where):
        ratio, i, j, step = self.system.take_worst_overlap()
        if ratio > MAX_OVERLAP:
            raise SimulationError(
                f"particles {i} and {j} overlapped by {100 * ratio:.3g} % of the smaller radius at step {step} "
                f"(at most {100 * MAX_OVERLAP:g} %): spheres passing through each other; likely cause: a time step too "
                f"large for the impact speeds (reduce dt) or a wall speed too high"
            )
