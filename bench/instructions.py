"""Instructions a step of the reference case, by function or by source line (callgrind).

The host's speed drifts from one minute to the next (docs/performance.md); instruction counts
do not. This script runs the reference case twice under valgrind's callgrind, for two step
counts A < B, and prints the difference divided by B − A: what one step costs, without the
start-up (Python, the import, the first evaluation). By function (the self cost of each):

    .venv/bin/python bench/instructions.py --model one-gamma --steps 200,1200

By source line of the functions whose names contain NAME (the lines of what is inlined into
them too, summed by file and line), from a build with line tables (the same code, with the
lines it came from; the text shown is the line in today's files, so build from them):

    CARGO_PROFILE_RELEASE_DEBUG=line-tables-only .venv/bin/maturin develop --release -m crates/python/Cargo.toml
    .venv/bin/python bench/compare_builds.py --keep /tmp/builds/lines
    .venv/bin/python bench/instructions.py --build /tmp/builds/lines --function evaluate_wide

`--build DIR` runs a build kept by `compare_builds.py --keep` instead of the installed one;
`--start FILE` goes on from a saved state (as `bench/long_run.py --save` writes them) with the
materials, model and box of `--model` on the packing, the grown network where long runs spend
their time. A `rep stos` counts one instruction per repetition, so the `memset` figure is
bytes, not instructions. `--json` prints one object: `model`, `steps` ([A, B]), `start` (the
state file or null), `total_per_step` (from callgrind's totals) and `functions` (name:
self instructions a step, largest first; they add up to the total), and with `--function`
`lines` (`file`, `line`, `per_step`, largest first).

`--cache` adds callgrind's cache simulation (the host's first-level caches and its second
level, which valgrind calls the last, as Linux gives them: 32 KB and 512 KB on this project's
Zen 3 host) and prints the data-cache misses a step, reads and writes together, in all and by
function: `misses` in the JSON object, `{"l1": {"total": N, "functions": {name: N}}, "l2":
...}`, with the caches simulated in `caches` (bytes, ways, line bytes). The simulation has no
prefetcher and counts misses, not what they cost; it says how much data a
step moves between the levels and where, not how long that takes (docs/performance-log.md,
thirty-second stop):

    .venv/bin/python bench/instructions.py --model one-gamma --cache
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

# The cache simulation (`--cache`): valgrind's first-level caches and its last level, here the
# second (size, ways, line bytes), from the host where Linux says (`host_caches`), else these;
# and the events whose sums are each level's data misses.
CACHES = {"I1": (32768, 8, 64), "D1": (32768, 8, 64), "LL": (524288, 8, 64)}
CACHE_INDEX = {"I1": (1, "Instruction"), "D1": (1, "Data"), "LL": (2, "Unified")}
MISS_EVENTS = {"l1": ("D1mr", "D1mw"), "l2": ("DLmr", "DLmw")}


def host_caches(sysfs: Path = Path("/sys/devices/system/cpu/cpu0/cache")) -> dict[str, tuple[int, int, int]]:
    """The first processor's caches as valgrind takes them (bytes, ways, line bytes): its
    first-level instruction and data caches and its second level, each from `sysfs` where it
    is there, else from ``CACHES``."""
    found = dict(CACHES)
    for index in sorted(sysfs.glob("index*")):
        try:
            level, kind = int((index / "level").read_text()), (index / "type").read_text().strip()
            size = (index / "size").read_text().strip()
            ways, line = int((index / "ways_of_associativity").read_text()), int((index / "coherency_line_size").read_text())
        except (OSError, ValueError):
            continue
        scale = {"K": 1024, "M": 1024 * 1024}.get(size[-1], 1)
        for name, at in CACHE_INDEX.items():
            if at == (level, kind):
                found[name] = (int(size.rstrip("KM")) * scale, ways, line)
    return found

ROOT = Path(__file__).resolve().parent.parent
PACKING = ROOT / "python" / "powderdamp" / "data" / "shear_cell_832.csv"
MODELS = ["one-gamma", "default", "pinned"]


def child(args: argparse.Namespace) -> None:
    """The run measured: the benchmark system (from its state with `--start`), one thread."""
    from powderdamp import benchmark
    from powderdamp.system import System

    s = benchmark.build(benchmark.read_packing(args.packing), args.model)
    if args.start is not None:
        s = System.from_bytes(args.start.read_bytes(), s.materials, s.model, s.domain)
    s.set_threads(1)
    s.run(args.child, record_every=args.child)


def measure(steps: int, args: argparse.Namespace, out: Path) -> None:
    """Run `steps` steps under callgrind, its counts by instruction and line into `out`."""
    cache = ["--cache-sim=yes", *(f"--{k}={','.join(map(str, v))}" for k, v in host_caches().items())] if args.cache else []
    cmd = ["valgrind", "--tool=callgrind", "--dump-instr=yes", "--dump-line=yes", *cache, f"--callgrind-out-file={out}",
           sys.executable, str(Path(__file__).resolve()), "--child", str(steps), "--model", args.model,
           "--packing", str(args.packing)]
    if args.start is not None:
        cmd += ["--start", str(args.start)]
    # One hash seed for both runs: Python's start-up differs with it, by more than a step's
    # instructions over short runs.
    env = dict(os.environ, PYTHONHASHSEED="0")
    if args.build is not None:
        env["PYTHONPATH"] = str(args.build)
    r = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if r.returncode != 0 or not out.exists():
        sys.exit(f"error: the run of {steps} steps under callgrind failed:\n{r.stderr.strip()[-2000:]}")


class Costs:
    """What a callgrind file holds of a run: its total instructions, the self instructions by
    function and by (file, line) of the chosen functions, and with the cache simulation the
    data misses of each level (``l1``, ``l2``: ``MISS_EVENTS``) in all and by function."""

    def __init__(self) -> None:
        self.total = 0
        self.by_fn: collections.Counter = collections.Counter()
        self.by_line: collections.Counter = collections.Counter()
        self.miss_total: collections.Counter = collections.Counter()
        self.misses = {k: collections.Counter() for k in MISS_EVENTS}


def self_costs(path: Path, chosen: str | None) -> Costs:
    """The costs of a callgrind file made with `--dump-instr=yes --dump-line=yes` (positions
    `instr line`, names compressed; events as its `events:` line names them, instructions
    first): the totals from its `totals:` or `summary:` line, the self costs by function, and
    the instructions of the functions whose names contain `chosen` by (file, line)."""
    names: dict[str, dict[str, str]] = {"fl": {}, "fn": {}}
    c = Costs()
    by_fn, by_line = c.by_fn, c.by_line
    # Each cost column's level of the miss counts (None: not a data miss).
    level: list[str | None] = []

    def name(kind: str, text: str) -> str:
        m = re.match(r"\((\d+)\)(?: (.*))?$", text)
        if not m:
            return text
        if m.group(2) is not None:
            names[kind][m.group(1)] = m.group(2)
        return names[kind].get(m.group(1), "?")

    def position(token: str, current: int) -> int:
        if token == "*":
            return current
        if token[0] in "+-":
            return current + int(token, 0)
        return int(token, 0)

    fn = file = inlined = None
    instr = line = 0
    after_call = False
    with open(path) as f:
        for text in f:
            text = text.rstrip("\n")
            if not text:
                continue
            if text[0].isdigit() or text[0] in "+-*":
                t = text.split()
                if after_call:
                    # The inclusive cost of a call, not this function's own; its position does
                    # not move the running one (callgrind's writer does not move it either).
                    after_call = False
                    continue
                instr, line = position(t[0], instr), position(t[1], line)
                if len(t) > 2 and fn is not None:
                    by_fn[fn] += int(t[2])
                    if chosen is not None and chosen in fn:
                        by_line[(inlined or file, line)] += int(t[2])
                    if len(t) > 3:
                        for lv, v in zip(level[1:], t[3:]):
                            if lv is not None:
                                c.misses[lv][fn] += int(v)
            elif text.startswith("fl="):
                file, inlined = name("fl", text[3:]), None
            elif text.startswith(("fi=", "fe=")):
                inlined = name("fl", text[3:])
            elif text.startswith("fn="):
                fn, inlined = name("fn", text[3:]), None
            elif text.startswith("cfn="):
                name("fn", text[4:])
            elif text.startswith(("cfl=", "cfi=")):
                name("fl", text[4:])
            elif text.startswith("calls="):
                after_call = True
            elif text.startswith("events:"):
                level = [next((lv for lv, evs in MISS_EVENTS.items() if e in evs), None) for e in text.split()[1:]]
            elif text.startswith(("totals:", "summary:")):
                t = text.split()[1:]
                c.total = int(t[0])
                c.miss_total.clear()
                for lv, v in zip(level, t):
                    if lv is not None:
                        c.miss_total[lv] += int(v)
    return c


def source_line(file: str, line: int) -> str:
    """The text of a source line, where the file is here (line 0: code of no known line)."""
    if line < 1:
        return "(no line)"
    p = Path(file) if file.startswith("/") else ROOT / file
    try:
        return p.read_text().splitlines()[line - 1].strip()
    except (OSError, IndexError):
        return ""


def short_path(file: str) -> str:
    """A source file as this repository names it, or the last two parts of a path outside it."""
    if not file.startswith("/"):
        return file
    p = Path(file)
    return str(p.relative_to(ROOT)) if p.is_relative_to(ROOT) else "/".join(p.parts[-2:])


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--model", choices=MODELS, default="one-gamma", help="the benchmark model (default one-gamma)")
    p.add_argument("--steps", default="200,1200", help="the two step counts A,B (default 200,1200)")
    p.add_argument("--start", type=Path, help="go on from this saved state (System.to_bytes)")
    p.add_argument("--build", type=Path, help="a build kept by compare_builds.py --keep (default: the installed one)")
    p.add_argument("--function", help="count by source line the functions whose names contain this")
    p.add_argument("--top", type=int, default=25, help="rows printed (default 25)")
    p.add_argument("--packing", type=Path, default=PACKING, help="packing file (default: the reference case)")
    p.add_argument("--cache", action="store_true", help="also the data-cache misses a step (callgrind's cache simulation)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--child", type=int, help=argparse.SUPPRESS)
    return p


def main() -> None:
    p = parser()
    args = p.parse_args()
    if args.child is not None:
        return child(args)
    try:
        a, b = (int(x) for x in args.steps.split(","))
    except ValueError:
        p.error(f"--steps {args.steps!r}: two step counts A,B are needed (e.g. 200,1200)")
    if not 0 < a < b:
        p.error(f"--steps {args.steps!r}: the counts must be 0 < A < B")
    if args.top < 1:
        p.error(f"--top {args.top}: at least one row")
    for f, what in ((args.start, "--start"), (args.packing, "--packing")):
        if f is not None and not f.is_file():
            p.error(f"{what} {f}: no such file")
    if args.build is not None and not (args.build / "powderdamp").is_dir():
        p.error(f"--build {args.build}: no powderdamp package in it (keep one with compare_builds.py --keep)")
    if shutil.which("valgrind") is None:
        sys.exit("error: valgrind is not on PATH (this script runs the case under its callgrind tool)")
    with tempfile.TemporaryDirectory(prefix="instructions_") as tmp:
        counts = []
        for n in (a, b):
            out = Path(tmp) / f"callgrind.{n}"
            measure(n, args, out)
            counts.append(self_costs(out, args.function))
    ca, cb = counts
    (ta, fa, la), (tb, fb, lb) = (ca.total, ca.by_fn, ca.by_line), (cb.total, cb.by_fn, cb.by_line)
    per = lambda x, y: (y - x) / (b - a)  # noqa: E731
    functions = sorted(((per(fa.get(k, 0), fb.get(k, 0)), k) for k in fa.keys() | fb.keys()), reverse=True)
    total = per(ta, tb)
    misses = None
    if args.cache:
        misses = {}
        for lv in MISS_EVENTS:
            ma, mb = ca.misses[lv], cb.misses[lv]
            by = sorted(((per(ma.get(k, 0), mb.get(k, 0)), k) for k in ma.keys() | mb.keys()), reverse=True)
            misses[lv] = {"total": per(ca.miss_total[lv], cb.miss_total[lv]), "functions": {k: v for v, k in by if v != 0}}
    lines = []
    if args.function:
        lines = sorted(((per(la.get(k, 0), lb.get(k, 0)), k) for k in la.keys() | lb.keys()), reverse=True)
        if not any(args.function in k for k in fa.keys() | fb.keys()):
            sys.exit(f"error: --function {args.function!r}: no function of the run has that in its name")
    if args.json:
        print(json.dumps({
            "model": args.model, "steps": [a, b], "start": str(args.start) if args.start else None,
            "total_per_step": total, "functions": {k: v for v, k in functions if v != 0},
            "lines": [{"file": f, "line": ln, "per_step": v} for v, (f, ln) in lines if v != 0],
            **({"misses": misses, "caches": host_caches()} if misses is not None else {}),
        }))
        return
    print(f"{args.model}, steps {a} and {b}{f' from {args.start}' if args.start else ''}: {total / 1e3:.1f} k instructions a step")
    for v, k in [r for r in functions if r[0] != 0][: args.top]:
        print(f"{v / 1e3:9.2f} k  {k}")
    if misses is not None:
        c = host_caches()
        print(f"\ndata-cache misses a step: L1 {misses['l1']['total'] / 1e3:.1f} k, L2 {misses['l2']['total'] / 1e3:.2f} k"
              f" (simulated: L1 {c['D1'][0] // 1024} KB, L2 {c['LL'][0] // 1024} KB)")
        l1, l2 = misses["l1"]["functions"], misses["l2"]["functions"]
        for k in list(l1)[: args.top]:
            print(f"{l1[k] / 1e3:9.2f} k L1 {l2.get(k, 0) / 1e3:9.2f} k L2  {k}")
    if lines:
        chosen = sum(v for v, _ in lines)
        print(f"\nby source line, functions containing {args.function!r}: {chosen / 1e3:.1f} k a step")
        for v, (f, ln) in [r for r in lines if r[0] != 0][: args.top]:
            print(f"{v:9.0f}  {short_path(f)}:{ln}  {source_line(f, ln)[:80]}")


if __name__ == "__main__":
    main()
