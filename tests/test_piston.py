"""The piston damper: geometry, energy per cycle against the ledger, the free drive."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from powderdamp.scenario import from_dict
from powderdamp.studies import piston

# A reduced unit: 0.4 mm × 0.4 mm × 0.6 mm, opening 0.2 mm, driven at 20 kHz (a cycle is 25 000
# steps), 10 µm amplitude; about 160 free particles at φ = 0.5.
pytestmark = pytest.mark.filterwarnings("ignore:only")  # the reduced unit resolves α_f(Γa) coarsely

SMALL = {
    "schema": 1,
    "study": "piston",
    "cell": {"n_x": 4, "n_z": 4, "height": 6e-4},
    "disc": {"opening": 2e-4},
    "motion": {"frequency": 2e4, "amplitude": 1e-5, "cycles": 3, "settle": 1e-5, "settle_speed": 0.0, "natural_frequency": 2e4, "initial_displacement": 1e-5},
    "powder": {"solid_fraction": 0.5, "seed": 1},
    "run": {"bins_per_cycle": 200},
}


def scenario(**sections):
    d = json.loads(json.dumps(SMALL))
    for k, v in sections.items():
        d[k] = {**d.get(k, {}), **v}
    return from_dict(d)


def analysed(s, empty=False):
    series, facts = piston.simulate(s, empty=empty)
    return series, facts, piston.analyse(s, series, facts["settle_rows"], facts["rows_per_cycle"], facts)


def test_disc_is_a_perforated_plate_across_the_middle_with_a_clear_opening():
    s = scenario()
    pc = piston.build_cell(s)
    disc = pc.cell.wall_positions[pc.cell.wall_group == piston.DISC]
    rw = s.cell.wall_radius
    assert np.allclose(disc[:, 1], pc.y0)
    rho = np.hypot(disc[:, 0] - 0.5 * pc.cell.lx, disc[:, 2] - 0.5 * pc.cell.lz)
    assert rho.min() - rw >= 0.5 * s.disc.opening
    assert len(disc) == 16 - 4  # the four centre particles of the 4 × 4 layer leave the opening
    assert pc.y0 == pytest.approx(0.5 * (2 * rw + s.cell.height))


def test_without_free_particles_the_disc_feels_no_force_and_takes_no_energy():
    s = scenario(powder={"solid_fraction": 0.0})
    series, facts, out = analysed(s)
    assert facts["n_particles"] == 0
    assert np.all(series["disc_force"] == 0.0)
    assert out["energy_per_cycle"] == [0.0, 0.0] and out["energy_first_cycle"] == 0.0
    # The prescribed motion: A sin(2π f (t − t_s)) after the settling.
    t_s = facts["settle_rows"] * facts["bin_steps"] * s.run.dt
    t = series["time"]
    expected = np.where(t > t_s, s.motion.amplitude * np.sin(2 * math.pi * s.motion.frequency * (t - t_s)), 0.0)
    assert np.allclose(series["disc_position"], expected, atol=1e-12 * s.motion.amplitude + 1e-18)


def test_free_structure_without_powder_oscillates_without_decay():
    s = scenario(motion={"drive": "free"}, powder={"solid_fraction": 0.0})
    series, facts, out = analysed(s)
    x0 = s.motion.initial_displacement
    r0 = facts["settle_rows"]
    peaks = piston.turning_points(series["disc_position"], r0)
    delta = piston.log_decrement(series["disc_position"], -x0, peaks)
    assert len(peaks) >= 3 and abs(delta) < 1e-4
    e = series["structure_energy"][r0:]
    assert np.ptp(e) < 1e-5 * e[0], "velocity Verlet keeps the oscillator's energy to O((ω dt)²)"
    # Natural period from the turning points.
    period = np.diff(series["time"][peaks]).mean()
    assert period == pytest.approx(1 / s.motion.natural_frequency, rel=2 / s.run.bins_per_cycle)


@pytest.fixture(scope="module")
def driven():
    s = scenario()
    return s, *analysed(s)


def test_loop_integral_is_the_ledgers_work_of_the_disc_in_every_cycle(driven):
    s, series, facts, out = driven
    windows = piston.cycle_windows(s, series, facts["settle_rows"], facts["rows_per_cycle"])
    assert len(windows) == s.motion.cycles
    for i0, i1 in windows:
        loop = piston.loop_work(series, i0, i1)
        ledger = series["work_external"][i1] - series["work_external"][i0]
        assert loop > 0
        # Bin-mean force times travel: second order in the row length (200 rows a cycle here).
        assert abs(loop - ledger) < 5e-3 * abs(ledger), (loop, ledger)


def test_energy_per_cycle_is_positive_and_the_ledger_closes(driven):
    s, series, facts, out = driven
    assert all(e > 0 for e in out["energy_per_cycle"])
    assert out["energy_per_cycle_mean"] > 0 and out["equivalent_damping"] > 0
    led = facts["ledger"]
    assert abs(led["residual"]) < 0.02 * led["work_external"]
    # The loop area is the ledger's dissipation plus the change of the powder's kinetic and
    # stored energy over the cycle.
    for (i0, i1), check in zip(piston.cycle_windows(s, series, facts["settle_rows"], facts["rows_per_cycle"])[1:], out["loop_area_vs_ledger"]):
        d = series["dissipated"][i1] - series["dissipated"][i0]
        mech = (series["kinetic_energy"][i1] + series["stored_energy"][i1]) - (series["kinetic_energy"][i0] + series["stored_energy"][i0])
        assert check == pytest.approx(mech / d, abs=0.02)


def test_energy_per_cycle_grows_with_solid_fraction():
    low = analysed(scenario(powder={"solid_fraction": 0.35}))[2]
    high = analysed(scenario(powder={"solid_fraction": 0.55}))[2]
    assert 0 < low["energy_per_cycle_mean"] < high["energy_per_cycle_mean"]


def test_piston_command_prints_the_documented_keys_and_writes_its_plots(tmp_path):
    args = ["--n-x", "4", "--n-z", "4", "--height", "6e-4", "--opening", "2e-4", "--frequency", "4e4", "--amplitude", "5e-6",
            "--cycles", "2", "--settle", "0", "--solid-fraction", "0.4", "--bins-per-cycle", "100"]
    for drive in ("prescribed", "free"):
        out = tmp_path / drive
        extra = ["--drive", "free", "--natural-frequency", "4e4", "--initial-displacement", "5e-6", "--mass", "1e-6"] if drive == "free" else []
        r = subprocess.run([sys.executable, "-m", "powderdamp", "piston", *args, *extra, "--json", "--out", str(out)], capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr
        obj = json.loads(r.stdout)
        for k in ("solid_fraction", "n_particles", "energy_per_cycle", "energy_per_cycle_mean", "energy_per_cycle_stderr",
                  "loop_area_vs_ledger", "equivalent_damping", "loss_factor", "dissipated", "wall_clock"):
            assert k in obj, k
        if drive == "free":
            for k in ("log_decrement", "damping_ratio", "damping_ratio_empty"):
                assert k in obj, k
            assert abs(obj["damping_ratio_empty"]) < 1e-4
            assert obj["damping_ratio"] > 100 * abs(obj["damping_ratio_empty"]), "the powder damps the structure"
            assert (out / "decay.png").stat().st_size > 0
        for f in ("timeseries.csv", "disc_motion.png", "force_loop.png", "result.json", "scenario.toml"):
            assert (out / f).stat().st_size > 0
        # `report` re-makes the same summary from the files, but for the wall clock (the free
        # drive's mass and stiffness were missing from it).
        rep = subprocess.run([sys.executable, "-m", "powderdamp", "report", str(out), "--json"], capture_output=True, text=True, timeout=600)
        assert rep.returncode == 0, rep.stderr
        again = json.loads(rep.stdout)
        assert set(again) >= set(obj) - {"wall_clock"}, set(obj) - set(again)
        for k in set(obj) - {"wall_clock", "packing_seconds", "steps_per_second"}:
            assert again[k] == obj[k], k


@pytest.mark.validate
def test_loop_area_and_ledger_dissipation_agree_to_the_integration_error_once_the_powder_is_periodic():
    # The reduced unit at 5 kHz (peak 0.31 m/s), settled 0.2 ms, six cycles; about two minutes.
    # Measured: after the transient of the first two cycles the loop area exceeds the ledger's
    # dissipation by 1.0–1.6 % at dt = 2 ns and by 0.4–0.8 % at 1 ns: the difference is the
    # integration residual (first order in dt), not a missing loss.
    worst = {}
    for dt in (2e-9, 1e-9):
        s = scenario(motion={"frequency": 5e3, "amplitude": 1e-5, "settle": 2e-4, "settle_speed": 0.05, "cycles": 6}, powder={"seed": 0}, run={"dt": dt, "bins_per_cycle": 400})
        out = analysed(s)[2]
        worst[dt] = max(abs(c) for c in out["loop_area_vs_ledger"][2:])
    assert worst[2e-9] < 0.02
    assert worst[1e-9] < 0.01
    assert worst[1e-9] < 0.75 * worst[2e-9]


def test_the_estimate_counts_the_steps_the_run_takes():
    """The estimate counted cycles + 1 whole periods for either drive; the prescribed drive runs
    a quarter period and the cycles after the settling (3.29 M steps by default, not 3.82 M)."""
    s = piston.PistonScenario()
    m, dt = s.motion, s.run.dt
    expected = (m.settle + s.period() / 4 + m.cycles * s.period()) / dt
    _, bin_steps, _ = piston.steps_of(s)
    assert abs(piston.estimate(s)["steps"] - expected) <= 2 * bin_steps
    free = from_dict({"schema": 1, "study": "piston", "motion": {"drive": "free"}})
    expected = (free.motion.settle + (free.motion.cycles + 1) * free.period()) / free.run.dt
    assert abs(piston.estimate(free)["steps"] - expected) <= 2 * piston.steps_of(free)[1]
