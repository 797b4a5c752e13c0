"""Benchmark: the reference shear-cell packing of ../shared/bench, sheared at 0.1 m/s.

Prints particle-steps per second and nanoseconds per contact-step (median of repeats).
Usage: python bench/shear_bench.py [--steps N] [--repeats K] [--csv PATH]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from powderdamp import Domain, System, constant_velocity, fixed

DEFAULT_CSV = Path(__file__).resolve().parents[2] / "shared" / "bench" / "shear_cell_832.csv"


def load(path: Path):
    rows = [ln for ln in path.read_text().splitlines() if ln and not ln.startswith("#")]
    header = rows[0].split(",")
    data = [r.split(",") for r in rows[1:]]
    col = {name: k for k, name in enumerate(header)}
    group = np.array([{"wall_bottom": 0, "wall_top": 1}.get(r[col["group"]], -1) for r in data])
    num = lambda name: np.array([float(r[col[name]]) for r in data])  # noqa: E731
    pos = np.column_stack([num("x"), num("y"), num("z")])
    vel = np.column_stack([num("vx"), num("vy"), num("vz")])
    omg = np.column_stack([num("wx"), num("wy"), num("wz")])
    return pos, num("radius"), vel, omg, group


def build(path: Path, wall_speed: float = 0.1) -> System:
    pos, rad, vel, omg, group = load(path)
    return System(
        pos, rad, velocities=vel, omegas=omg, group_index=group,
        groups=[fixed(), constant_velocity([wall_speed, 0.0, 0.0])],
        domain=Domain(lo=(0.0, 0.0, 0.0), hi=(2.0e-3, 0.0, 4.0e-4), periodic=(True, False, True)),
        dt=2e-9,
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--csv", type=Path, default=DEFAULT_CSV)
    args = ap.parse_args()
    s = build(args.csv)
    s.run(2000, 2000)  # warm up: neighbour list, contacts formed
    rates, per_contact = [], []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        rec = s.run(args.steps, args.steps)
        wall = time.perf_counter() - t0
        rates.append(s.n_particles * args.steps / wall)
        per_contact.append(wall / (args.steps * max(1.0, rec["n_contacts"][-1])) * 1e9)
    print(f"particles {s.n_particles}, pairs in list {s.n_pairs}, contacts {int(rec['n_contacts'][-1])}")
    print(f"particle-steps/s (median of {args.repeats}): {statistics.median(rates):.4g}")
    print(f"ns per contact-step (median): {statistics.median(per_contact):.4g}")
    print(f"steps/s: {statistics.median(rates) / s.n_particles:.4g}")


if __name__ == "__main__":
    main()
