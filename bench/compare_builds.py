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
without contact history); with `--json` it prints one object: per build name, `runs_us`
(every run, µs per step), `min_us` and `median_us`.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "python" / "powderdamp"
PACKING = ROOT / "bench" / "data" / "shear_cell_832.csv"


def keep(dest: Path) -> None:
    """Copy the package as built now (Python files and extension) to ``dest/powderdamp``."""
    target = dest / "powderdamp"
    if target.exists():
        sys.exit(f"error: {target} exists; choose another directory")
    shutil.copytree(PACKAGE, target, ignore=shutil.ignore_patterns("__pycache__"))
    print(f"kept the current build in {dest}")


def run_once(path: Path, args: argparse.Namespace) -> list[float]:
    """µs per step of each run of one `powderdamp bench` with the build at ``path``."""
    env = dict(os.environ, PYTHONPATH=str(path))
    cmd = [sys.executable, "-m", "powderdamp", "bench", "--json", "--packing", str(args.packing), "--model",
           args.model, "--threads", str(args.threads), "--steps", str(args.steps), "--repeats", str(args.repeats)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"error: the build at {path} failed:\n{out.stderr.strip()}")
    return json.loads(out.stdout)["us_per_step_runs"]


def parser() -> argparse.ArgumentParser:
    """The script's options (the documentation's examples are parsed by it in the tests)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("builds", nargs="*", metavar="NAME=DIR", help="a name and a directory made by --keep")
    p.add_argument("--keep", type=Path, metavar="DIR", help="copy the current build to DIR and stop")
    p.add_argument("--packing", type=Path, default=PACKING, help="packing file (default: the reference case)")
    p.add_argument("--model", default="one-gamma", choices=["one-gamma", "default"])
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--steps", type=int, default=4000, help="steps per run (default 4000)")
    p.add_argument("--repeats", type=int, default=5, help="runs per build and round (default 5)")
    p.add_argument("--rounds", type=int, default=3, help="rounds over the builds (default 3)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    return p


def main() -> None:
    p = parser()
    args = p.parse_args()
    if args.keep:
        return keep(args.keep)
    builds = {}
    for item in args.builds:
        name, sep, where = item.partition("=")
        if not sep or not name or not (Path(where) / "powderdamp").is_dir():
            sys.exit(f"error: '{item}' is not NAME=DIR with DIR/powderdamp (made by --keep)")
        builds[name] = Path(where).resolve()
    if len(builds) < 1:
        sys.exit("error: name at least one build (NAME=DIR), or --keep DIR")
    runs: dict[str, list[float]] = {name: [] for name in builds}
    for r in range(args.rounds):
        for name, path in builds.items():
            runs[name].extend(run_once(path, args))
            if not args.json:
                print(f"round {r + 1}/{args.rounds} {name}: {runs[name][-1]:.1f} µs/step", file=sys.stderr)
    result = {
        name: {"runs_us": v, "min_us": min(v), "median_us": statistics.median(v)} for name, v in runs.items()
    }
    if args.json:
        print(json.dumps(result))
        return
    for name, r in result.items():
        print(f"{name}: fastest {r['min_us']:.1f} µs/step, median {r['median_us']:.1f} (n = {len(r['runs_us'])})")


if __name__ == "__main__":
    main()
