"""The 2 000-step reference run whose observables tests/test_regression.py pins to the bit.

Run as a script to print the current values (to update tests/data/regression_2000.json, only
with a written reason in docs/performance.md).
"""

from __future__ import annotations

import hashlib
import json

import numpy as np

from powderdamp import benchmark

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


if __name__ == "__main__":
    print(json.dumps({m: observables(m) for m in benchmark.MODELS}, indent=1))
