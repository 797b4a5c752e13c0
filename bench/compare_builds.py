"""Compare builds of the engine on the reference case, interleaved.

This machine's speed drifts by +-15 % from one minute to the next, so two builds timed one
after the other can differ by more than what a change buys. This script times several
builds in turn, round after round (`powderdamp bench` of each, in its own process), and
reports the fastest and the median run of each.

    # keep the current build under a name (a copy of python/powderdamp with its extension)
    .venv/bin/python bench/compare_builds.py --keep /tmp/builds/before
    # ... change and rebuild (make .venv/.powderdamp-installed, or maturin develop) ...
    .venv/bin/python bench/compare_builds.py --keep /tmp/builds/after
    .venv/bin/python bench/compare_builds.py before=/tmp/builds/before after=/tmp/builds/after \\
        --model one-gamma --threads 1 --steps 4000 --rounds 3 --repeats 5

Each round runs every build once, with `--repeats` runs of `--steps` steps (from the packing,
without contact history). A build named `NAME=DIR@MODEL` runs MODEL instead of `--model`, so
one build can be timed on both models in turns (the default model's cost over one Γ's):

    .venv/bin/python bench/compare_builds.py one=/tmp/builds/after@one-gamma \
        default=/tmp/builds/after@default --steps 20000 --rounds 8 --repeats 1

Besides each build's fastest and median run it prints each build's time over the first
build's, per round (the medians of the round's runs), and their median: a drift of the host
between rounds cancels in it. With `--json` it prints one object: per build name, `model`,
`runs_us` (every run, µs per step), `min_us`, `median_us`, `ratio_per_round` (over the first
build, 1 for the first) and `ratio_median`, and with `--paired` `start_step` (the step count
it started from: 0 from the packing).

With `--paired SEGMENT` the builds run in one process instead (each imported from a copy
under a name of its own), each on its own system from the packing, in lockstep: segment
after segment of SEGMENT steps, the builds in turn (in reverse order every other segment),
until `--steps` steps; a round is then a segment, and `runs_us` holds each segment's time.
Builds that give the same bits do the same work segment by segment, and the host's drift
cancels within a fraction of a second: two copies of one build gave median ratios of
0.984–1.016 in ten series here, on a day when the per-round ratios of separate processes
swung from 0.5 to 1.6 (docs/performance-log.md, seventeenth stop). `--repeats` and `--rounds`
are not used:

    .venv/bin/python bench/compare_builds.py before=/tmp/builds/before after=/tmp/builds/after \
        --model one-gamma --steps 40000 --paired 500

With `--series N` (and `--paired`) the lockstep run is made N times, each in a process of its
own, and each build's `ratio_median` is the median of the N runs' medians (listed in
`series_ratio_medians`; `runs_us` and `ratio_per_round` hold every segment of every run). Each
process places its builds' code and data anew, which can favour one build for a whole run:
two copies of one build gave run medians of 0.982–1.024 (one Γ, ten runs; their median
1.008) and 0.992–1.013 (the grown network, eight runs; 1.000), so a change of 1–2 % needs the
median of many runs (docs/performance-log.md, twenty-seventh stop):

    .venv/bin/python bench/compare_builds.py before=/tmp/builds/before after=/tmp/builds/after \
        --model one-gamma --steps 20000 --paired 500 --series 12

With `--start FILE` (and `--paired`) every build goes on from a saved state instead (a file
of `System.to_bytes`, as `bench/long_run.py --save DIR` writes them), with the materials,
model and box of its model on the packing: the grown network where long runs spend their
time, timed in lockstep (its model must be the one the state was made with):

    .venv/bin/python bench/long_run.py --model default --threads 2 --until 0.0008 --save /tmp/states
    .venv/bin/python bench/compare_builds.py before=/tmp/builds/before after=/tmp/builds/after \
        --model default --steps 4000 --paired 200 --start /tmp/states/state_800us.bin
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "python" / "powderdamp"
PACKING = ROOT / "python" / "powderdamp" / "data" / "shear_cell_832.csv"
MODELS = ["one-gamma", "default", "pinned"]


def keep(dest: Path) -> None:
    """Copy the package as built now (Python files and extension) to ``dest/powderdamp``."""
    target = dest / "powderdamp"
    if target.exists():
        sys.exit(f"error: {target} exists; choose another directory")
    shutil.copytree(PACKAGE, target, ignore=shutil.ignore_patterns("__pycache__"))
    print(f"kept the current build in {dest}")


def run_once(path: Path, model: str, args: argparse.Namespace) -> list[float]:
    """µs per step of each run of one `powderdamp bench` of ``model`` with the build at ``path``."""
    env = dict(os.environ, PYTHONPATH=str(path))
    cmd = [sys.executable, "-m", "powderdamp", "bench", "--json", "--packing", str(args.packing), "--model",
           model, "--threads", str(args.threads), "--steps", str(args.steps), "--repeats", str(args.repeats)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"error: the build at {path} failed:\n{out.stderr.strip()}")
    return json.loads(out.stdout)["us_per_step_runs"]


def paired(builds: dict[str, tuple[Path, str]], args: argparse.Namespace) -> tuple[dict[str, list[float]], dict[str, int]]:
    """µs per step of each segment of each build, the builds run in one process in lockstep
    (``--paired``), and the step each build started from. Each build is imported from a copy
    named ``build_K``: its modules import one another relatively, so the copies do not meet."""
    import importlib

    home = Path(tempfile.mkdtemp(prefix="paired_builds_"))
    try:
        sys.path.insert(0, str(home))
        systems = {}
        for k, (name, (path, model)) in enumerate(builds.items()):
            shutil.copytree(path / "powderdamp", home / f"build_{k}")
            bench = importlib.import_module(f"build_{k}.benchmark")
            s = bench.build(bench.read_packing(args.packing), model)
            if args.start is not None:
                # The saved state, with this build's materials, model and box of the packing.
                system = importlib.import_module(f"build_{k}.system").System
                try:
                    s = system.from_bytes(args.start.read_bytes(), s.materials, s.model, s.domain)
                except ValueError as e:  # the engine's ParameterError, named in its message
                    sys.exit(f"error: --start {args.start}: not a state build {name} can go on from: {e}")
            s.set_threads(args.threads)
            systems[name] = s
        starts = {name: s.steps for name, s in systems.items()}
        times: dict[str, list[float]] = {name: [] for name in builds}
        names = list(builds)
        for seg in range(args.steps // args.paired):
            for name in names if seg % 2 == 0 else names[::-1]:
                t0 = time.perf_counter()
                systems[name].run(args.paired, record_every=args.paired)
                times[name].append((time.perf_counter() - t0) / args.paired * 1e6)
        return times, starts
    finally:
        shutil.rmtree(home, ignore_errors=True)


def parser() -> argparse.ArgumentParser:
    """The script's options (the documentation's examples are parsed by it in the tests)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("builds", nargs="*", metavar="NAME=DIR[@MODEL]", help="a name and a directory made by --keep (and the model it runs)")
    p.add_argument("--keep", type=Path, metavar="DIR", help="copy the current build to DIR and stop")
    p.add_argument("--packing", type=Path, default=PACKING, help="packing file (default: the reference case)")
    p.add_argument("--model", default="one-gamma", choices=MODELS, help="model of the builds named without @MODEL")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--steps", type=int, default=4000, help="steps per run (default 4000)")
    p.add_argument("--repeats", type=int, default=5, help="runs per build and round (default 5)")
    p.add_argument("--rounds", type=int, default=3, help="rounds over the builds (default 3)")
    p.add_argument("--paired", type=int, metavar="SEGMENT",
                   help="run the builds in one process, in lockstep segments of SEGMENT steps, for --steps steps")
    p.add_argument("--start", type=Path, metavar="FILE",
                   help="with --paired: every build goes on from this saved state (System.to_bytes, e.g. bench/long_run.py --save) instead of the packing")
    p.add_argument("--series", type=int, default=1, metavar="N",
                   help="with --paired: make the lockstep run N times, each in a process of its own, and take the median of their medians")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    return p


def series(argv: list[str], n: int) -> dict:
    """The result of ``n`` lockstep runs (this script with ``argv``, which ends in ``--series 1``), each in
    a process of its own: every segment of every run, and per build the median of the runs'
    ratio medians (``--series``)."""
    runs = []
    for k in range(n):
        out = subprocess.run([sys.executable, str(Path(__file__).resolve()), *argv, "--json"], capture_output=True, text=True)
        if out.returncode != 0:
            sys.exit(f"error: lockstep run {k + 1} of {n} failed:\n{out.stderr.strip()[-2000:]}")
        runs.append(json.loads(out.stdout))
    result = {}
    for name, first in runs[0].items():
        segments = [t for r in runs for t in r[name]["runs_us"]]
        medians = [r[name]["ratio_median"] for r in runs]
        result[name] = {"model": first["model"], "runs_us": segments, "min_us": min(segments), "median_us": statistics.median(segments),
                        "ratio_per_round": [x for r in runs for x in r[name]["ratio_per_round"]], "ratio_median": statistics.median(medians),
                        "series_ratio_medians": medians, "start_step": first["start_step"]}
    return result


def main() -> None:
    p = parser()
    args = p.parse_args()
    if args.keep:
        return keep(args.keep)
    builds: dict[str, tuple[Path, str]] = {}
    for item in args.builds:
        name, sep, spec = item.partition("=")
        where, at, model = spec.rpartition("@")
        if not at or (Path(spec) / "powderdamp").is_dir():
            where, at, model = spec, "", ""  # no @MODEL (a directory's name may hold an @)
        if not sep or not name or not (Path(where) / "powderdamp").is_dir():
            sys.exit(f"error: '{item}' is not NAME=DIR[@MODEL] with DIR/powderdamp (made by --keep)")
        if at and model not in MODELS:
            sys.exit(f"error: '{item}': the model must be one of {', '.join(MODELS)}, got '{model}'")
        builds[name] = (Path(where).resolve(), model if at else args.model)
    if len(builds) < 1:
        sys.exit("error: name at least one build (NAME=DIR), or --keep DIR")
    if args.series < 1 or (args.series > 1 and args.paired is None):
        sys.exit(f"error: --series must be at least 1, and above 1 only with --paired, got {args.series}")
    runs: dict[str, list[float]] = {name: [] for name in builds}
    rounds: dict[str, list[float]] = {name: [] for name in builds}
    if args.paired is not None:
        if not 1 <= args.paired <= args.steps:
            sys.exit(f"error: --paired must be from 1 to --steps ({args.steps}), got {args.paired}")
        if args.start is not None and not args.start.is_file():
            sys.exit(f"error: --start {args.start}: no such file")
        if args.series > 1:
            # Each run is this command with `--series 1` last (the last value counts, however
            # `--series` was written), so that no run makes runs of its own.
            result = series([*sys.argv[1:], "--series", "1"], args.series)
            if args.json:
                print(json.dumps(result))
            else:
                for name, r in result.items():
                    print(f"{name} ({r['model']}): over the first, median of {args.series} runs' medians {r['ratio_median']:.3f} "
                          f"(runs {min(r['series_ratio_medians']):.3f} to {max(r['series_ratio_medians']):.3f})")
            return
        runs, starts = paired(builds, args)
        rounds = runs
    elif args.start is not None:
        sys.exit("error: --start needs --paired (the builds then go on from the state in one process)")
    for r in range(0 if args.paired is not None else args.rounds):
        for name, (path, model) in builds.items():
            these = run_once(path, model, args)
            runs[name].extend(these)
            rounds[name].append(statistics.median(these))
            if not args.json:
                print(f"round {r + 1}/{args.rounds} {name}: {runs[name][-1]:.1f} µs/step", file=sys.stderr)
    first = rounds[next(iter(builds))]
    result = {}
    for name, v in runs.items():
        ratios = [t / f for t, f in zip(rounds[name], first)]
        result[name] = {"model": builds[name][1], "runs_us": v, "min_us": min(v), "median_us": statistics.median(v),
                        "ratio_per_round": ratios, "ratio_median": statistics.median(ratios)}
        if args.paired is not None:
            result[name]["start_step"] = starts[name]
    if args.json:
        print(json.dumps(result))
        return
    for name, r in result.items():
        print(f"{name} ({r['model']}): fastest {r['min_us']:.1f} µs/step, median {r['median_us']:.1f} (n = {len(r['runs_us'])}); "
              f"over the first per round: median {r['ratio_median']:.3f} (from {min(r['ratio_per_round']):.3f} to {max(r['ratio_per_round']):.3f})")

if __name__ == "__main__":
    main()
