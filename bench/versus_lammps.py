"""The reference case timed in a general-purpose DEM code (LAMMPS) and in powderdamp, in turns.

The speed issue's goal is three times a general-purpose DEM code on the reference shear cell.
This host's speed drifts by up to half from one minute to the next (docs/performance.md), so
the two codes are timed in the same minutes: rounds of one LAMMPS run and one powderdamp run of
the same steps (on one core unless `--threads`; powderdamp's run as `powderdamp bench` times
it, `benchmark.run_benchmark`), in the order L P, P L, L P, … (a drift over two rounds
cancels), and the ratio of the two times is taken within each round.

LAMMPS runs the issue's simpler model on the same packing: `pair_style granular` with exact
JKR (E, ν and the work of adhesion Γ = 0.32 J/m² of powderdamp's one-Γ material), a Mindlin
tangential spring with a Coulomb cap (μ = 0.3), no damping, no Hamaker, no rolling or twisting
resistance; the bottom wall's spheres fixed, the top wall's moved at 0.1 m/s along x (`fix
move`), wall–wall pairs excluded, the free spheres by `fix nve/sphere`; dt = 2 ns, the
neighbour skin powderdamp takes by default (`_core.DEFAULT_SKIN` times the smallest radius:
1.08 µm on the reference packing; a thinner skin speeds LAMMPS up as it does powderdamp), one
OpenMP thread a rank. LAMMPS is not a dependency of powderdamp:
give its `lmp` executable with `--lmp`, e.g. from `python3 -m venv /tmp/lammps &&
/tmp/lammps/bin/pip install lammps mpich` (the wheel's `lmp`, which is what
docs/performance.md's figures used):

    .venv/bin/python bench/versus_lammps.py --lmp /tmp/lammps/bin/lmp --rounds 4

`--threads T` runs powderdamp on T threads and LAMMPS on T MPI ranks. `--json` prints one
object: `model`, `threads`, `steps`, `rounds`, `lammps_version`,
`lammps_us_per_step` and `powderdamp_us_per_step` (each round's, in order),
`lammps_contacts_per_step` and `powderdamp_contacts_per_step` (each code's mean over the first
round, sampled 20 times; LAMMPS counts overlapping pairs, powderdamp pairs in contact, α ≥ 0),
`ratio_per_round` (LAMMPS's time over powderdamp's) and `ratio_median`.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from powderdamp import _core, benchmark

PACKING = benchmark.default_packing()


def lammps_skin(packing: benchmark.PackingFile) -> float:
    """LAMMPS's neighbour skin, m: powderdamp's default for the packing."""
    return _core.DEFAULT_SKIN * float(np.min(packing.radii))


LAMMPS_TYPES = {0: 1, 1: 2, -1: 3}
"""powderdamp group index (bottom wall, top wall, free) -> LAMMPS atom type."""


def lammps_data(packing: benchmark.PackingFile) -> str:
    """The packing as a LAMMPS data file (`atom_style sphere`: id type diameter density x y z)."""
    d = packing.domain
    density = benchmark.material_and_model("one-gamma")[0].density  # the benchmark's one material
    skin = lammps_skin(packing)
    ylo = float(np.min(packing.positions[:, 1] - packing.radii)) - skin
    yhi = float(np.max(packing.positions[:, 1] + packing.radii)) + skin
    n = len(packing.radii)
    lines = ["reference shear cell (powderdamp bench/versus_lammps.py)", "", f"{n} atoms", "3 atom types", "",
             f"{d.lo[0]!r} {d.hi[0]!r} xlo xhi", f"{ylo!r} {yhi!r} ylo yhi", f"{d.lo[2]!r} {d.hi[2]!r} zlo zhi",
             "", "Atoms # sphere", ""]
    for k in range(n):
        x, y, z = (float(c) for c in packing.positions[k])
        lines.append(f"{k + 1} {LAMMPS_TYPES[int(packing.group_index[k])]} {2.0 * float(packing.radii[k])!r} {density!r} {x!r} {y!r} {z!r}")
    lines += ["", "Velocities", ""]
    for k in range(n):
        v = [float(c) for c in (*packing.velocities[k], *packing.omegas[k])]
        lines.append(f"{k + 1} " + " ".join(repr(c) for c in v))
    return "\n".join(lines) + "\n"


def lammps_input(data_file: str, steps: int, skin: float) -> str:
    """The LAMMPS input: the simpler model of the speed issue on the benchmark's material."""
    m, _ = benchmark.material_and_model("one-gamma")
    every = max(1, steps // 20)
    return f"""units si
atom_style sphere
boundary p f p
comm_modify vel yes
read_data {data_file}
group bottom type 1
group top type 2
group free type 3
pair_style granular
pair_coeff * * jkr {m.young!r} 0.0 {m.poisson!r} {m.gamma_a!r} tangential mindlin NULL 0.0 {m.friction!r}
neighbor {skin!r} bin
neigh_modify delay 0 every 1 check yes exclude type 1 1 exclude type 2 2 exclude type 1 2
timestep {benchmark.DT!r}
fix free_motion free nve/sphere
fix top_wall top move linear {benchmark.WALL_SPEED!r} 0.0 0.0
compute per_atom all contact/atom
compute contacts all reduce sum c_per_atom
thermo_style custom step c_contacts
thermo {every}
run {steps}
"""


def parse_lammps(text: str, steps: int) -> tuple[float, float, str]:
    """µs a step (the loop time), mean contacts (overlapping pairs) over the thermo rows and the
    version, from LAMMPS's screen output."""
    loop = re.search(r"Loop time of ([0-9.eE+-]+) on \d+ procs for (\d+) steps", text)
    if loop is None or int(loop.group(2)) != steps:
        raise RuntimeError("no 'Loop time of … for N steps' line for this run in LAMMPS's output")
    rows = re.findall(r"^\s*(\d+)\s+([0-9.eE+-]+)\s*$", text, flags=re.M)
    if not rows:
        raise RuntimeError("no thermo rows (step, contacts) in LAMMPS's output")
    contacts = statistics.fmean(float(c) / 2.0 for _, c in rows)  # each contact counted at both spheres
    version = re.search(r"LAMMPS \(([^)]*)\)", text)
    return float(loop.group(1)) / steps * 1e6, contacts, version.group(1) if version else "unknown"


def run_lammps(lmp: list[str], packing: benchmark.PackingFile, steps: int) -> tuple[float, float, str]:
    with tempfile.TemporaryDirectory(prefix="powderdamp-lammps-") as tmp:
        data = Path(tmp) / "shear_cell.data"
        data.write_text(lammps_data(packing))
        (Path(tmp) / "in.shear").write_text(lammps_input(str(data), steps, lammps_skin(packing)))
        env = dict(os.environ, OMP_NUM_THREADS="1")
        try:
            r = subprocess.run([*lmp, "-in", "in.shear", "-log", "none"], cwd=tmp, env=env, capture_output=True, text=True)
        except OSError as e:
            raise RuntimeError(f"{' '.join(lmp)} could not be started: {e}") from None
        if r.returncode != 0:
            tail = "\n".join((r.stdout + r.stderr).strip().splitlines()[-5:])
            raise RuntimeError(f"{' '.join(lmp)} exited with {r.returncode}:\n{tail}")
        return parse_lammps(r.stdout, steps)


def at_least_one(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return value


def parser() -> argparse.ArgumentParser:
    """The script's options (the documentation's examples are parsed by it in the tests)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--lmp", default="lmp", help="the LAMMPS executable (default: `lmp` on PATH)")
    p.add_argument("--packing", type=Path, default=PACKING, required=PACKING is None, help="packing file (default: the reference case)")
    p.add_argument("--model", choices=benchmark.MODELS, default="one-gamma", help="powderdamp's model (default one-gamma)")
    p.add_argument("--steps", type=at_least_one, default=20000, help="steps of each run (default 20000, the reference window)")
    p.add_argument("--rounds", type=at_least_one, default=4, help="rounds of one run of each code (default 4)")
    p.add_argument("--threads", type=at_least_one, default=1,
                   help="powderdamp's threads and LAMMPS's MPI ranks (`mpirun -np T`, the mpirun beside --lmp or on PATH; default 1)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    return p


def main() -> None:
    p = parser()
    a = p.parse_args()
    lmp = shutil.which(a.lmp)  # absolute below: LAMMPS runs in a directory of its own
    if lmp is None:
        p.error(f"--lmp: no LAMMPS executable {a.lmp!r} (install one with `python3 -m venv /tmp/lammps && "
                "/tmp/lammps/bin/pip install lammps mpich`, then give --lmp /tmp/lammps/bin/lmp)")
    lmp = os.path.abspath(lmp)
    command = [lmp]
    if a.threads > 1:
        mpirun = shutil.which("mpirun", path=str(Path(lmp).parent)) or shutil.which("mpirun")
        if mpirun is None:
            p.error(f"--threads {a.threads}: no mpirun beside {lmp} or on PATH to start LAMMPS's ranks")
        command = [os.path.abspath(mpirun), "-np", str(a.threads), lmp]
    if not a.packing.is_file():
        p.error(f"--packing: no file {a.packing}")
    try:
        packing = benchmark.read_packing(a.packing)
    except ValueError as e:
        p.error(f"--packing: {e}")
    lammps_us, ours_us, contacts, version = [], [], {}, "unknown"
    for k in range(a.rounds):
        for code in ("LP" if k % 2 == 0 else "PL"):
            if code == "L":
                try:
                    us, c, version = run_lammps(command, packing, a.steps)
                except RuntimeError as e:
                    sys.exit(f"error: LAMMPS run failed: {e}")
                lammps_us.append(us)
                contacts.setdefault("lammps", c)
            else:
                r = benchmark.run_benchmark(packing, str(a.packing), a.steps, a.threads, a.model, repeats=1, phases=False)
                us, c = r.us_per_step, r.contacts_per_step
                ours_us.append(us)
                contacts.setdefault("powderdamp", c)
            if not a.json:
                print(f"round {k + 1}: {'LAMMPS' if code == 'L' else 'powderdamp'} {us:.1f} µs/step", file=sys.stderr)
    ratios = [lu / pu for lu, pu in zip(lammps_us, ours_us)]
    out = {
        "model": a.model,
        "threads": a.threads,
        "steps": a.steps,
        "rounds": a.rounds,
        "lammps_version": version,
        "lammps_us_per_step": lammps_us,
        "powderdamp_us_per_step": ours_us,
        "lammps_contacts_per_step": contacts["lammps"],
        "powderdamp_contacts_per_step": contacts["powderdamp"],
        "ratio_per_round": ratios,
        "ratio_median": statistics.median(ratios),
    }
    if a.json:
        json.dump(out, sys.stdout)
        print()
        return
    print(f"{a.packing}: {a.steps} steps, {a.rounds} rounds, {a.threads} thread(s) / rank(s); LAMMPS {version} (JKR, Mindlin, Coulomb cap) "
          f"against powderdamp {a.model}")
    print(f"LAMMPS:     median {statistics.median(lammps_us):.1f} µs/step, {contacts['lammps']:.0f} overlapping pairs a step")
    print(f"powderdamp: median {statistics.median(ours_us):.1f} µs/step, {contacts['powderdamp']:.0f} contacts a step")
    print(f"LAMMPS / powderdamp per round: median {out['ratio_median']:.2f} (from {min(ratios):.2f} to {max(ratios):.2f})")


if __name__ == "__main__":
    main()
