"""How much faster one thread count runs the reference case than another, measured on one run.

This machine's host slows it by up to half from one minute to the next (docs/performance.md),
so a gain of two threads over one, each timed in its own run, says as much about the minutes
as about the threads. A run has the same bits on any thread count, so this script takes one
run of the reference case and switches its thread count between timed segments, in quads
A B B A (a drift of the host over a quad cancels), and reports each count's fastest, first
quartile and median µs per step and, per quad, the ratio of A's time to B's:

    .venv/bin/python bench/thread_ratio.py --threads 1,2 --segment 1000 --quads 20

`--json` prints one object: `threads` ([A, B]), `model`, `segment_steps`, `quads`,
`us_per_step` (per count, every segment in order), `fastest_us`, `first_quartile_us`,
`median_us` (per count), `ratio_per_quad` (A's time over B's, each quad), `ratio_median` and
`processor_capacity`: the work the larger count's threads did at once against one thread alone
in a loop of multiply-adds, before the first segment and after the last (`threads`, `before`,
`after`; null when both counts are one). Near the thread count the processors are cores of
their own; near 1 they share one core's arithmetic units, and the ratio is then the host's
(docs/performance-log.md, "Twenty-second stop"), of which it warns on stderr; and
`processor_round_trip`: the seconds a cache line took from one thread to another and back,
before and after (`before`, `after`; null when both counts are one, or for a measure that
completed no trip). Above 250 ns the host placed the processors far apart, which slows the
step on several threads ("Twenty-third stop"); it warns of that too, and where no trip
completed.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

from powderdamp import _core, benchmark

PACKING = benchmark.default_packing()
QUAD = "ABBA"


def thread_counts(text: str) -> tuple[int, int]:
    try:
        a, b = (int(t) for t in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be two thread counts such as 1,2, got {text!r}") from None
    if a < 1 or b < 1:
        raise argparse.ArgumentTypeError(f"thread counts must be >= 1, got {text!r}")
    return a, b


def at_least_one(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return value


def quartile(values: list[float]) -> float:
    return sorted(values)[len(values) // 4]


def parser() -> argparse.ArgumentParser:
    """The script's options (the documentation's examples are parsed by it in the tests)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--packing", type=Path, default=PACKING, required=PACKING is None, help="packing file (default: the reference case)")
    p.add_argument("--model", choices=benchmark.MODELS, default="one-gamma")
    p.add_argument("--threads", type=thread_counts, default=(1, 2), metavar="A,B", help="the two thread counts (default 1,2)")
    p.add_argument("--segment", type=at_least_one, default=1000, help="steps per timed segment (default 1000)")
    p.add_argument("--quads", type=at_least_one, default=20, help="quads A B B A of segments (default 20)")
    p.add_argument("--warm-up", type=int, default=200, help="untimed steps before the first segment (default 200)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    return p


def main() -> None:
    p = parser()
    a = p.parse_args()
    if not a.packing.is_file():
        p.error(f"--packing: no file {a.packing}")
    if a.warm_up < 0:
        p.error(f"--warm-up must be >= 0, got {a.warm_up}")
    cores = os.cpu_count() or 1
    if max(a.threads) > cores:
        print(f"warning: {max(a.threads)} threads on {cores} cores: that count's segments time the cores' sharing", file=sys.stderr)
    try:
        s = benchmark.build(benchmark.read_packing(a.packing), a.model)
    except ValueError as e:
        p.error(f"--packing: {e}")
    count = dict(zip("AB", a.threads))
    if a.warm_up:
        s.set_threads(count["B"])
        s.run(a.warm_up, record_every=a.warm_up)
    many = max(a.threads)
    capacity = {"threads": many, "before": _core.processor_capacity(many)} if many > 1 else None
    trip = {"before": _core.processor_round_trip()} if many > 1 else None
    times: dict[str, list[float]] = {"A": [], "B": []}
    for k in range(4 * a.quads):
        arm = QUAD[k % 4]
        s.set_threads(count[arm])
        t0 = time.perf_counter()
        s.run(a.segment, record_every=a.segment)
        times[arm].append((time.perf_counter() - t0) / a.segment * 1e6)
    if capacity is not None and trip is not None:
        capacity["after"] = _core.processor_capacity(many)
        trip["after"] = _core.processor_round_trip()
    for warning in benchmark.thread_warnings(capacity, trip, many):
        print(warning, file=sys.stderr)
    ratios = [(times["A"][2 * q] + times["A"][2 * q + 1]) / (times["B"][2 * q] + times["B"][2 * q + 1]) for q in range(a.quads)]
    keys = {arm: str(count[arm]) for arm in "AB"}
    if a.threads[0] == a.threads[1]:
        keys = {"A": f"{a.threads[0]} (A)", "B": f"{a.threads[1]} (B)"}
    out = {
        "threads": list(a.threads),
        "model": a.model,
        "segment_steps": a.segment,
        "quads": a.quads,
        "us_per_step": {keys[arm]: times[arm] for arm in "AB"},
        "fastest_us": {keys[arm]: min(times[arm]) for arm in "AB"},
        "first_quartile_us": {keys[arm]: quartile(times[arm]) for arm in "AB"},
        "median_us": {keys[arm]: statistics.median(times[arm]) for arm in "AB"},
        "ratio_per_quad": ratios,
        "ratio_median": statistics.median(ratios),
        "processor_capacity": capacity,
        "processor_round_trip": trip,
    }
    if a.json:
        json.dump(out, sys.stdout)
        print()
        return
    print(f"{a.packing}: model {a.model}, {a.quads} quads A B B A of {a.segment} steps, A = {count['A']}, B = {count['B']} thread(s)")
    for arm in "AB":
        k = keys[arm]
        print(f"{k} thread(s): fastest {out['fastest_us'][k]:.2f}, first quartile {out['first_quartile_us'][k]:.2f}, "
              f"median {out['median_us'][k]:.2f} µs/step")
    print(f"A / B per quad: median {out['ratio_median']:.3f} (from {min(ratios):.3f} to {max(ratios):.3f})")
    if capacity is not None:
        print(f"processors: {many} threads at once did {capacity['before']:.2f} x the work of one before, {capacity['after']:.2f} x after")
    if trip is not None:
        print(f"processors: {benchmark.round_trip_text(trip)}")


if __name__ == "__main__":
    main()
