"""Guards during a run: what cannot happen in a sound run stops it, with its data kept."""

import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from powderdamp import ContactModel, Domain, SimulationError, System, fixed, run_guard
from powderdamp.geometry import layer
from powderdamp.scenario import from_dict
from powderdamp.series import read_series
from powderdamp.studies.shear import run_shear

RW = 50e-6


def cell_with(free_positions, free_radii, free_velocities, dt):
    walls = np.vstack([layer(4, 4, RW, 0.0), layer(4, 4, RW, 6e-4)])
    n = len(walls)
    system = System(
        np.vstack([walls, free_positions]),
        np.concatenate([np.full(n, RW), free_radii]),
        velocities=np.vstack([np.zeros((n, 3)), free_velocities]),
        group_index=np.concatenate([np.zeros(n, dtype=int), np.full(len(free_radii), -1)]),
        groups=[fixed()],
        domain=Domain(hi=(4e-4, 0.0, 4e-4), periodic=(True, False, True)),
        dt=dt,
        warn_time_step=False,  # the guards' tests build unresolved runs on purpose
    )
    guard = run_guard.RunGuard(system, 0.0, 6e-4, np.arange(system.n_particles) >= n)
    return system, guard


def test_spheres_driven_through_each_other_stop_the_run_naming_them():
    # Two 40 µm spheres meeting at 300 m/s with a 0.1 µs step: they overlap by three quarters
    # of a radius in one step, and fly apart in the next.
    x = np.array([[1.5e-4, 3e-4, 2e-4], [2.3e-4 + 1e-6, 3e-4, 2e-4]])
    v = np.array([[150.0, 0, 0], [-150.0, 0, 0]])
    system, guard = cell_with(x, np.full(2, 40e-6), v, 1e-7)
    with pytest.raises(SimulationError, match=r"particles 32 and 33 overlapped by [\d.]+ % of the smaller radius at step \d+ .*reduce dt"):
        system.run(100, 10, on_chunk=guard)


def test_a_particle_slipping_through_a_wall_stops_the_run():
    # A 5 µm sphere over the pocket between four wall particles (a hole of 20.7 µm) falls
    # through the bottom wall without touching it.
    system, guard = cell_with(np.array([[1e-4, 1e-4, 1e-4]]), np.array([5e-6]), np.array([[0.0, -5.0, 0.0]]), 2e-9)
    with pytest.raises(SimulationError, match=r"free particle 32 escaped the walls at step \d+"):
        system.run(40_000, 100, on_chunk=guard)


def fake(ledger, hysteresis="switch"):
    return SimpleNamespace(
        positions=lambda: np.array([[1e-4, 3e-4, 1e-4]]),
        radii=lambda: np.array([4e-5]),
        ledger=lambda: ledger,
        take_worst_overlap=lambda: (0.0, 0, 0, 0),
        model=ContactModel(hysteresis=hysteresis),
    )


LEDGER = {"work_external": 1e-9, "initial_kinetic": 0.0, "initial_stored": 0.0, "residual": 0.0,
          **{f"dissipated_{m}": 0.0 for m in ("hysteresis", "formation", "rupture", "friction", "damping")}}


def rows(**series):
    n = len(next(iter(series.values())))
    base = {f"dissipated_{m}": np.zeros(n) for m in ("hysteresis", "formation", "rupture", "friction", "damping")}
    return {"step": np.arange(1, n + 1) * 100, "time": np.arange(1, n + 1) * 1e-7, **base, **series}


def test_a_friction_loss_that_decreases_stops_the_run():
    g = run_guard.RunGuard(fake(LEDGER), 0.0, 1e-3, np.array([True]))
    g(rows(dissipated_friction=np.array([1e-12, 2e-12, 3e-12])))
    with pytest.raises(SimulationError, match="the friction loss decreased at step 200"):
        g(rows(dissipated_friction=np.array([3e-12, 2.5e-12, 4e-12])))


def test_switch_mode_hysteresis_may_step_down_but_pinned_mode_may_not():
    series = rows(dissipated_hysteresis=np.array([2e-12, 1e-12, 3e-12]))
    run_guard.RunGuard(fake(LEDGER), 0.0, 1e-3, np.array([True]))(series)
    with pytest.raises(SimulationError, match="hysteresis loss decreased"):
        run_guard.RunGuard(fake(LEDGER, "pinned"), 0.0, 1e-3, np.array([True]))(series)


def test_a_growing_ledger_residual_stops_the_run():
    led = dict(LEDGER, residual=5e-10, dissipated_friction=1e-9)
    with pytest.raises(SimulationError, match=r"residual reached 5e-10 J, 25.0 %"):
        run_guard.RunGuard(fake(led), 0.0, 1e-3, np.array([True]))(rows(dissipated_friction=np.array([1e-9])))


def test_a_stopped_shear_run_keeps_what_it_recorded(tmp_path, monkeypatch):
    # Any overlap at all trips the guard here: the first chunk with a contact stops the run,
    # after its rows were written.
    monkeypatch.setattr(run_guard, "MAX_OVERLAP", 0.0)
    s = from_dict({"schema": 1, "study": "shear", "cell": {"n_x": 8, "gap": 2.5e-4, "wall_speed": 1.0},
                   "powder": {"solid_fraction": 0.55, "seed": 1}, "run": {"duration": 4e-5, "dt": 1e-9, "bin_steps": 100}})
    path = tmp_path / "timeseries.h5"
    with pytest.warns(UserWarning), pytest.raises(SimulationError, match="overlap"):
        run_shear(s, series_file=path)
    columns, attrs = read_series(path)
    assert len(columns["time_s"]) > 0 and not attrs["complete"]


def test_a_stopped_run_exits_1_with_the_guards_message_and_no_traceback(tmp_path):
    code = (
        "import sys; from powderdamp import run_guard; run_guard.MAX_OVERLAP = 0.0; "
        "from powderdamp.cli import main; sys.exit(main())"
    )
    r = subprocess.run([sys.executable, "-c", code, "shear", "--n-x", "8", "--gap", "2.5e-4", "--wall-speed", "1", "--dt", "1e-9",
                        "--solid-fraction", "0.55", "--duration", "4e-5", "--bin-steps", "100", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert "overlap" in r.stderr and "reduce dt" in r.stderr
    assert (tmp_path / "timeseries.h5").exists() and (tmp_path / "scenario.toml").exists()
    assert not (tmp_path / ".powderdamp.lock").exists(), "a stopped run lets go of its directory"
    assert not (tmp_path / "result.json").exists()


def test_a_collision_that_ends_with_more_energy_than_it_began_is_an_error_not_a_result():
    # Stuck at 0.01 m/s in switch mode, the pair ends on the advancing branch after the
    # model's upward force jump: −4.6e-13 J of "dissipation". Pinned mode books no such gain.
    from powderdamp.studies.collision import collide

    with pytest.raises(SimulationError, match="more energy than it started with.*--hysteresis pinned"):
        collide(velocity=0.01, warn=False)
    r = collide(velocity=0.01, hysteresis="pinned", warn=False)
    assert r.stuck and r.dissipated["total"] > 0


def test_a_collision_whose_ledger_does_not_close_is_an_error_not_a_result():
    # keep_force stores energy in the tangential spring as the contact shrinks: at 0.22 m/s and
    # 60° the residual is 16 % of the energy through the pair (it exited 0 with −0.53 of the
    # impact energy); the cells stop at 10 % (run_guard.MAX_RESIDUAL), and so now does a collision.
    from powderdamp.studies.collision import collide

    with pytest.raises(SimulationError, match="residual.*keep_force"):
        collide(velocity=0.22, angle=60.0, model=ContactModel(spring_rescale="keep_force"), warn=False)
    r = collide(velocity=0.22, angle=60.0, warn=False)
    assert abs(r.energy_residual) < 1e-2


def test_the_residual_is_judged_against_at_least_one_contacts_break_energy():
    """In a run's first steps little energy has gone through: a residual of 1e-15 J (1e-4 of
    one contact's Pc·α_f) was 21 % of it, and whether the run stopped hung on its bin_steps."""
    def two_free(ledger):
        s = fake(ledger)
        s.positions = lambda: np.array([[1e-4, 3e-4, 1e-4], [2e-4, 3e-4, 1e-4]])
        s.radii = lambda: np.array([4e-5, 4e-5])
        s.pair_constants = lambda i, j: {"pc_r": 6e-4, "alpha_f_r": 1.3e-8}  # 7.8e-12 J
        return s

    early = dict(LEDGER, work_external=4.5e-15, residual=-9.4e-16)
    run_guard.RunGuard(two_free(early), 0.0, 1e-3, np.array([True, True]))(rows(dissipated_friction=np.array([0.0])))
    with pytest.raises(SimulationError, match="residual reached"):
        run_guard.RunGuard(fake(early), 0.0, 1e-3, np.array([True]))(rows(dissipated_friction=np.array([0.0])))
    wrong = dict(LEDGER, work_external=4.5e-15, residual=1e-12)  # 13 % of one contact's
    with pytest.raises(SimulationError, match="residual reached 1e-12 J"):
        run_guard.RunGuard(two_free(wrong), 0.0, 1e-3, np.array([True, True]))(rows(dissipated_friction=np.array([0.0])))


def test_the_guard_checks_the_state_after_a_chunk_that_records_no_row():
    """A chunk within a long bin records no row (System.run): the guard read its last row
    (IndexError); it now checks the state at the system's step all the same."""
    empty = {k: v[:0] for k, v in rows(dissipated_friction=np.array([1e-12])).items()}
    s = fake(LEDGER)
    s.steps, s.time = 700, 1.4e-6
    assert run_guard.RunGuard(s, 0.0, 1e-3, np.array([True]))(empty) is None
    s.positions = lambda: np.array([[1e-4, 5e-3, 1e-4]])  # beyond the top wall
    with pytest.raises(SimulationError, match=r"escaped the walls at step 700 \(t = 1.4e-06 s\)"):
        run_guard.RunGuard(s, 0.0, 1e-3, np.array([True]))(empty)
