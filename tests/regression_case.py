"""The 2 000-step reference run whose observables tests/test_regression.py pins to the bit.

Run as a script to print the current values (to update tests/data/regression_2000.json, only
with a written reason in docs/performance.md).
"""

from __future__ import annotations

import hashlib
import json

import numpy as np

from powderdamp import benchmark
from powderdamp.config import Material

STEPS = 2000
RECORD_EVERY = 100
LEDGER_KEYS = (
    "kinetic_translational", "kinetic_rotational", "stored_normal", "stored_hamaker", "stored_tangential",
    "work_external", "dissipated_hysteresis", "dissipated_formation", "dissipated_rupture",
    "dissipated_friction", "dissipated_damping", "energy_residual",
)


def digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a, dtype="<f8").tobytes()).hexdigest()


def observables(model: str, threads: int = 1) -> dict:
    """Hex floats of the final ledger and record, digests of the final state and series."""
    s = benchmark.build(benchmark.read_packing(benchmark.default_packing()), model)
    s.set_threads(threads)
    rec = s.run(STEPS, RECORD_EVERY)
    out = {k: float(rec[k][-1]).hex() for k in LEDGER_KEYS}
    out["n_contacts"] = [int(c) for c in rec["n_contacts"]]
    out["group_force_top"] = [float(v).hex() for v in rec["group_force"][-1, 1]]
    for name in ("group_force", "virial", "energy_residual", "dissipated_friction", "dissipated_hysteresis"):
        out[f"series_{name}"] = digest(rec[name])
    out["positions"] = digest(s.positions())
    out["velocities"] = digest(s.velocities())
    out["omegas"] = digest(s.omegas())
    return out


# Four materials in turn over the reference packing: the one-Γ material, and three that give
# pairs the contact lanes decline (`contact::lanes::constants_take_lanes`; a pair's Γ and μ are
# the geometric means of its particles'): without friction, without adhesion, adhesive only
# while receding.
MIXED = (
    Material(gamma_a=0.32, gamma_r=0.32, friction=0.3),
    Material(gamma_a=0.32, gamma_r=0.32, friction=0.0),
    Material(gamma_a=0.0, gamma_r=0.0, friction=0.3),
    Material(gamma_a=0.0, gamma_r=0.32, friction=0.3),
)


def mixed_observables(steps: int = STEPS) -> dict:
    """Digests of the final state of the reference run with the materials of ``MIXED`` in turn
    (the default contact model), and the contacts at its end by their constants: ``declined``
    (friction or Γa zero) and ``taken``."""
    p = benchmark.read_packing(benchmark.default_packing())
    n = len(p.radii)
    # Scrambled, since neighbours in the packing's order are a few indices apart.
    kinds = (np.arange(n) * 40503) % 65536 // (65536 // len(MIXED))
    # The default contact model (the `default` benchmark's), with the materials of `MIXED`.
    s = benchmark.build(p, "default", materials=list(MIXED), material_index=kinds)
    rec = s.run(steps, RECORD_EVERY)
    c = s.contacts()
    full = (kinds[c["i"]] == 0) & (kinds[c["j"]] == 0)
    out = {"taken": int(full.sum()), "declined": int((~full).sum())}
    for name in ("energy_residual", "dissipated_friction", "dissipated_hysteresis", "virial"):
        out[f"series_{name}"] = digest(rec[name])
    out["positions"] = digest(s.positions())
    out["velocities"] = digest(s.velocities())
    out["omegas"] = digest(s.omegas())
    return out


if __name__ == "__main__":
    print(json.dumps({m: observables(m) for m in benchmark.MODELS}, indent=1))
