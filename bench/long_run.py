"""A long run of the reference shear cell, timed segment by segment (docs/performance.md,
"What a run costs"): how the cost per step follows the contact network as shear goes on.

    .venv/bin/python bench/long_run.py --model default --threads 2 --until 0.02 --save /tmp/states

Each segment (`--segment`, s, default 5e-4: 250 000 steps of 2 ns) prints the simulated time at
its end (ms), µs per step, contacts at its end, candidate pairs, the neighbour builds so far and
the re-sorts of the storage order since this run started. With `--save DIR` the state after each segment goes to
`DIR/state_<µs>us.bin` (written to a temporary name, then renamed): `--start FILE` goes on from
one (to `--until`, the simulated time in s at which to stop), and a script can restore one with
`System.from_bytes` to time other builds in the same state. `--json` prints one object instead:
`segments`, a list of {`time` (s), `us_per_step`, `contacts`, `pairs`, `builds`, `reorders`}.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

from powderdamp import benchmark
from powderdamp.system import System

PACKING = benchmark.default_packing()


def positive(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def parser() -> argparse.ArgumentParser:
    """The script's options (the documentation's examples are parsed by it in the tests)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--packing", type=Path, default=PACKING, required=PACKING is None, help="packing file (default: the reference case)")
    p.add_argument("--model", choices=benchmark.MODELS, default="default")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--until", type=positive, required=True, help="simulated time to stop at, s")
    p.add_argument("--segment", type=positive, default=5e-4, help="simulated time per timed segment, s")
    p.add_argument("--start", type=Path, help="a state saved by --save to go on from")
    p.add_argument("--save", type=Path, metavar="DIR", help="write the state after each segment to DIR")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    return p


def main() -> None:
    p = parser()
    a = p.parse_args()
    if a.threads < 1:
        p.error(f"--threads must be >= 1, got {a.threads}")
    for name, path in (("--packing", a.packing), ("--start", a.start)):
        if path is not None and not path.is_file():
            p.error(f"{name}: no file {path}")
    try:
        fresh = benchmark.build(benchmark.read_packing(a.packing), a.model)
    except ValueError as e:
        p.error(f"--packing: {e}")
    s = fresh
    if a.start is not None:
        try:
            s = System.from_bytes(a.start.read_bytes(), fresh.materials, fresh.model, fresh.domain)
        except ValueError as e:
            p.error(f"--start: {e}")
    s.set_threads(a.threads)
    if a.save is not None:
        a.save.mkdir(parents=True, exist_ok=True)
    per_segment = max(1, round(a.segment / benchmark.DT))
    segments = []
    while s.steps * benchmark.DT < a.until * (1 - 1e-12):
        steps = min(per_segment, max(1, round(a.until / benchmark.DT) - s.steps))
        t0 = time.perf_counter()
        rec = s.run(steps, record_every=steps)
        wall = time.perf_counter() - t0
        seg = dict(time=s.steps * benchmark.DT, us_per_step=wall / steps * 1e6, contacts=float(rec["n_contacts"][-1]),
                   pairs=s.n_pairs, builds=s.neighbour_builds, reorders=s.reorders)
        segments.append(seg)
        if a.save is not None:
            path = a.save / f"state_{round(seg['time'] * 1e6)}us.bin"
            tmp = path.with_suffix(".bin.tmp")
            tmp.write_bytes(s.to_bytes())
            os.replace(tmp, path)
        if not a.json:
            print(f"{seg['time'] * 1e3:8.3f} ms {seg['us_per_step']:7.1f} µs/step  contacts {seg['contacts']:5.0f}  "
                  f"pairs {seg['pairs']:5d}  builds {seg['builds']:5d}  re-sorts {seg['reorders']:3d}", flush=True)
    if a.json:
        json.dump({"segments": segments}, sys.stdout)
        print()


if __name__ == "__main__":
    main()
