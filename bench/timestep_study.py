"""Time-step study (docs/validation.md): the default collision, a 1 m/s collision and the quick
shear cell at dt, dt/2, dt/4 (dt = 2 ns, the paper's), in both hysteresis modes.

Prints a Markdown table: restitution, dissipated energy and ledger residual of the collisions;
steady shear stress ± error and residual of the shear run. Takes ~10 min on 2 cores.

    .venv/bin/python bench/timestep_study.py
"""

import warnings
from dataclasses import replace

from powderdamp.scenario import load
from powderdamp.studies.collision import collide
from powderdamp.studies.shear import run_shear

DTS = (2e-9, 1e-9, 5e-10)


def main():
    warnings.simplefilter("ignore")
    quick = load("scenarios/quick.toml")
    print("| mode | dt (ns) | e (0.22 m/s) | dissipated 0.22 (pJ) | residual 0.22 | e (1 m/s) | residual 1 m/s | τ quick cell (Pa) | residual shear |")
    print("|---|---|---|---|---|---|---|---|---|")
    for mode in ("switch", "pinned"):
        for dt in DTS:
            c0 = collide(velocity=0.22, hysteresis=mode, dt=dt, warn=False)
            c1 = collide(velocity=1.0, hysteresis=mode, dt=dt, warn=False)
            s = replace(quick, contact=replace(quick.contact, hysteresis=mode), run=replace(quick.run, dt=dt, bin_steps=int(round(5e-7 / dt))))
            r = run_shear(s).summary
            steady = "" if r["steady"] else " (not steady)"
            print(
                f"| {mode} | {dt * 1e9:g} | {c0.restitution:.4f} | {c0.dissipated['total'] * 1e12:.4f} | {c0.energy_residual:.1e} "
                f"| {c1.restitution:.5f} | {c1.energy_residual:.1e} | {r['shear_stress_mean']:.0f} ± {r['shear_stress_stderr']:.0f}{steady} | {r['energy_residual']:.1e} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
