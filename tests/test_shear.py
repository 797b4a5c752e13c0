"""The shear cell: geometry, scenario files, momentum and energy balances, determinism."""

import json
import math
import subprocess
import sys
import warnings

import numpy as np
import pytest

from powderdamp import ParameterError
from powderdamp.analysis import block_average, steady_state_start
from powderdamp.scenario import from_dict, load, with_overrides
from powderdamp.studies.shear import CellOptions, ShearScenario, build_cell, build_system, observe, run_shear

SMALL = {
    "schema": 1,
    "study": "shear",
    "cell": {"n_x": 8, "n_z": 4, "gap": 2.5e-4, "wall_speed": 1.0},
    "powder": {"solid_fraction": 0.55, "seed": 1},
    "run": {"duration": 6e-4, "bin_steps": 250},
}


@pytest.mark.parametrize("target", [0.35, 0.45, 0.55, 0.60])
def test_achieved_solid_fraction_of_the_cell_is_within_0_005_of_the_target(target):
    _, _, achieved, _ = build_system(with_overrides(ShearScenario(), powder={"solid_fraction": target}))
    assert abs(achieved - target) < 0.005


@pytest.fixture(scope="module")
def small_run():
    # A fast wall at dt = 2 ns: the time-step guard warns (α_f(Γa) under 10 steps); these
    # tests are about balances that hold at any step.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return run_shear(from_dict(SMALL))


def test_default_cell_is_20_by_4_wall_particles_of_50_um_spanning_2_by_0_4_mm():
    c = build_cell(ShearScenario().cell)
    assert c.wall_positions.shape == (160, 3)
    assert math.isclose(c.lx, 2.0e-3) and math.isclose(c.lz, 0.4e-3)
    assert math.isclose(c.y_hi - c.y_lo, 0.5e-3)
    top = c.wall_positions[c.wall_group == 1]
    assert np.allclose(top[:, 1] - c.wall_radius, c.y_hi)


def test_teeth_stand_out_of_both_walls_and_no_free_particle_overlaps_them():
    """Also: the achieved solid fraction counts the volume between the planes less the teeth."""
    s = with_overrides(ShearScenario(), cell={"teeth": 2, "tooth_height": 2}, powder={"solid_fraction": 0.45})
    system, cell, achieved, _ = build_system(s)
    assert len(cell.wall_positions) == 160 + 2 * 2 * 2 * 4
    n_wall = len(cell.wall_positions)
    x = system.positions()
    r = system.radii()
    free, walls = x[n_wall:], x[:n_wall]
    d = free[:, None, :] - walls[None, :, :]
    d[..., 0] -= cell.lx * np.round(d[..., 0] / cell.lx)
    d[..., 2] -= cell.lz * np.round(d[..., 2] / cell.lz)
    gap = np.linalg.norm(d, axis=2) - r[n_wall:, None] - cell.wall_radius
    # No overlap above 0.1 % of the smaller (free) radius, and free particles sit in the
    # pockets of the walls (below the tangent planes).
    assert (gap >= -1e-3 * r[n_wall:, None]).all()
    assert (free[:, 1] - r[n_wall:] < cell.y_lo).any()
    assert abs(achieved - 0.45) < 0.005


def test_scenario_round_trips_through_toml(tmp_path):
    s = from_dict(SMALL)
    p = tmp_path / "s.toml"
    p.write_text(s.to_toml())
    assert load(p) == s


@pytest.mark.parametrize(
    "edit, key",
    [
        (lambda d: d["cell"].update(gapp=1e-4), "cell.gapp"),
        (lambda d: d["cell"].update(gap=-1e-4), "cell.gap"),
        (lambda d: d["cell"].update(gap=5e-5), "cell.gap"),
        (lambda d: d["powder"].update(solid_fraction=0.7), "powder.solid_fraction"),
        (lambda d: d["powder"].update(distribution="cubic"), "powder.distribution"),
        (lambda d: d["run"].update(dt="fast"), "run.dt"),
        (lambda d: d.update(material={"gamma_a": 2.0, "gamma_r": 1.0}), "material.gamma_r"),
        (lambda d: d.update(piston={}), "piston"),
        (lambda d: d.update(contact={"hysteresis": "sideways"}), "contact.hysteresis"),
        (lambda d: d.update(contact={"hamaker_range": 0.0}), "contact.hamaker_range"),
        (lambda d: d["powder"].update(width=1.5), "powder.width"),
        (lambda d: d.update(schema=2), "schema"),
    ],
)
def test_bad_scenario_is_rejected_naming_the_key(edit, key):
    d = json.loads(json.dumps(SMALL))
    edit(d)
    with pytest.raises(ParameterError, match=key.replace(".", r"\.")):
        from_dict(d)


def _window(res):
    i0 = res.steady_index if res.steady_index is not None else len(res.series["time"]) // 2
    return slice(i0, None)


def test_wall_forces_cancel_on_average_in_the_sheared_steady_window(small_run):
    w = _window(small_run)
    total = small_run.series["top_force_x"][w] + small_run.series["bottom_force_x"][w]
    mean, err = block_average(total)
    _, top_err = block_average(small_run.series["top_force_x"][w])
    top_mean = abs(np.mean(small_run.series["top_force_x"][w]))
    assert top_mean > 3 * top_err, "the cell must be sheared for this test to mean anything"
    assert abs(mean) <= 3 * max(err, 1e-3 * top_mean), (mean, err, top_mean)


def test_wall_shear_stress_equals_the_bulk_love_weber_shear_stress(small_run):
    s = small_run.summary
    err = math.hypot(s["shear_stress_stderr"], s["bulk_shear_stress_stderr"])
    assert s["shear_stress_mean"] > 0
    assert abs(s["shear_stress_mean"] - s["bulk_shear_stress_mean"]) <= 3 * err, s


def test_energy_ledger_closes_in_shear_cell(small_run):
    s = small_run.summary
    assert s["work_external"] > 0
    # The residual is the integration error (first order): a few percent of the wall work at
    # dt = 2 ns with a 1 m/s wall; its convergence is tested below.
    assert abs(s["energy_residual"]) < 0.05
    assert s["dissipated"]["total"] > 0


def _cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "powderdamp", *args], capture_output=True, text=True, timeout=900, env=env)


def test_run_file_prints_the_documented_json_keys_and_writes_outputs(tmp_path):
    p = tmp_path / "tiny.toml"
    d = json.loads(json.dumps(SMALL))
    d["run"]["duration"] = 2e-5
    d["run"]["bin_steps"] = 100
    p.write_text(from_dict(d).to_toml())
    out = tmp_path / "out"
    r = _cli("run", str(p), "--json", "--out", str(out))
    assert r.returncode == 0, r.stderr
    obj = json.loads(r.stdout)
    for k in ("solid_fraction", "n_particles", "shear_stress_mean", "shear_stress_stderr", "normal_stress_mean",
              "steady_from", "dissipated", "energy_residual", "wall_clock", "steps_per_second"):
        assert k in obj
    for f in ("timeseries.csv", "shear_stress.png", "result.json", "scenario.toml"):
        assert (out / f).stat().st_size > 0
    assert load(out / "scenario.toml") == from_dict(d)


def test_bad_scenario_file_gives_a_clear_error_without_traceback(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('schema = 1\nstudy = "shear"\n[cell]\ngap = "wide"\n')
    r = _cli("run", str(p))
    assert r.returncode == 2 and "cell.gap" in r.stderr and "Traceback" not in r.stderr
    r = _cli("shear", "--solid-fraction", "0.9")
    assert r.returncode == 2 and "--solid-fraction" in r.stderr and "Traceback" not in r.stderr


def test_results_are_bit_identical_for_any_number_of_threads():
    # The default cell at 0.55 holds about 700 free particles: above the size from which a
    # run uses several threads.
    s = with_overrides(ShearScenario(), powder={"solid_fraction": 0.55})
    records = []
    for threads in (1, 2):
        system, *_ = build_system(s)
        system.set_threads(threads)
        assert system.threads == threads
        records.append(system.run(3000, 100))
    for k in records[0]:
        assert np.array_equal(records[0][k], records[1][k]), k


@pytest.mark.validate
def test_settled_reference_cell_reaches_a_steady_state_where_wall_and_bulk_stress_agree():
    # The settled reference packing (python/powderdamp/data, docs/performance.md) with the
    # default material and model, top wall at 0.1 m/s, 5 ms (1.1 strain; about 8 minutes here):
    # it is steady from about 1.3 ms (measured 10.1 ± 0.3 kPa). A loose packing would need tens
    # of ms.
    from powderdamp import benchmark

    system = benchmark.build(benchmark.read_packing(benchmark.default_packing()), "default")
    cell = build_cell(CellOptions(gap=4.67e-4))
    assert len(cell.wall_positions) == 160
    rec = system.run(2_500_000, 2000)
    series = observe(rec, cell, system.n_particles - 160)
    tau = series["shear_stress"]
    i0 = steady_state_start(tau)
    assert i0 is not None and series["time"][i0] < 2.5e-3, "steady within the first half"
    w = slice(i0, None)
    tau_mean, tau_err = block_average(tau[w])
    bulk_mean, bulk_err = block_average(series["bulk_shear_stress"][w])
    assert tau_mean > 10 * tau_err > 0
    assert abs(tau_mean - bulk_mean) <= 3 * math.hypot(tau_err, bulk_err)
    mean, e = block_average(series["top_force_x"][w] + series["bottom_force_x"][w])
    assert abs(mean) <= 3 * e
    led = system.ledger()
    assert abs(led["residual"]) < 0.02 * led["work_external"]


def test_tooth_spacing_places_teeth_that_many_columns_apart():
    s = with_overrides(ShearScenario(), cell={"teeth": 3, "tooth_height": 1, "tooth_spacing": 4})
    c = build_cell(s.cell)
    teeth = c.wall_positions[160:]
    bottom_x = np.unique(np.round(teeth[c.wall_group[160:] == 0][:, 0] / (2 * c.wall_radius) - 0.5))
    assert list(bottom_x) == [0, 4, 8]
    top_x = np.unique(np.round(teeth[c.wall_group[160:] == 1][:, 0] / (2 * c.wall_radius) - 0.5))
    assert list(top_x) == [2, 6, 10]
    with pytest.raises(ParameterError, match="tooth_spacing"):
        with_overrides(ShearScenario(), cell={"teeth": 3, "tooth_spacing": 7})


@pytest.mark.parametrize("mode", ["switch", "pinned"])
def test_shear_run_ledger_residual_is_the_integration_error_and_shrinks_with_dt(mode):
    # 0.1 ms of a small fast cell at dt = 2, 1, 0.5 ns: the residual (reported, not asserted
    # to round-off) falls about in proportion to dt (first order: the sliding cap and the
    # force jumps at formation and rupture).
    cell = {"schema": 1, "study": "shear", "cell": {"n_x": 6, "n_z": 3, "gap": 2e-4, "wall_speed": 1.0},
            "powder": {"solid_fraction": 0.45, "seed": 1}, "contact": {"hysteresis": mode}}
    res = []
    for dt in (2e-9, 1e-9, 5e-10):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            r = run_shear(from_dict({**cell, "run": {"duration": 1e-4, "dt": dt, "bin_steps": 100}}))
        assert r.summary["dissipated"]["friction"] > 0
        res.append(abs(r.summary["energy_residual"]))
    assert res[1] < 0.75 * res[0] and res[2] < 0.75 * res[1], res
    assert res[2] < 1e-3


def test_shear_without_adhesion_runs_and_books_only_friction():
    s = {"schema": 1, "study": "shear", "cell": {"n_x": 6, "n_z": 3, "gap": 2e-4, "wall_speed": 1.0},
         "powder": {"solid_fraction": 0.45, "seed": 1}, "material": {"gamma_a": 0.0, "gamma_r": 0.0},
         "run": {"duration": 5e-5, "bin_steps": 100}}
    d = run_shear(from_dict(s)).summary["dissipated"]
    assert d["friction"] > 0
    assert d["hysteresis"] == d["formation"] == d["rupture"] == 0.0


def test_a_run_with_no_stress_on_the_wall_yet_is_reported_as_not_steady():
    """A partial run reported before any particle reached the top wall: its stress is exactly
    zero, which is no steady state (it was called steady)."""
    from powderdamp.studies.shear import report, summarise
    from powderdamp.system import MECHANISMS

    n = 200
    zeros = np.zeros(n)
    series = {"time": np.arange(1, n + 1) * 5e-7, "shear_stress": zeros, "normal_stress": zeros, "kinetic_energy": zeros,
              "bulk_shear_stress": zeros, "work_external": zeros, "energy_residual": zeros,
              **{f"dissipated_{m}": zeros for m in MECHANISMS}}
    summary, i0 = summarise(ShearScenario(), series, {"solid_fraction": 0.5, "n_particles": 10})
    assert i0 is None and summary["steady"] is False and summary["steady_from"] is None
    assert "no stress on the top wall yet" in report(summary)[0]


def test_the_system_warns_of_the_time_step_only_where_the_packing_drew_below_the_checked_radius(monkeypatch):
    """The checks before the run take the smallest radius the powder draws; a packing that drew
    a smaller one (a lognormal's tail) is checked again by the system itself."""
    from pathlib import Path

    from powderdamp import TimeStepWarning
    from powderdamp.studies.sections import PowderOptions

    s = with_overrides(load(Path(__file__).resolve().parents[1] / "scenarios" / "quick.toml"), run={"dt": 5e-9})
    with warnings.catch_warnings():
        warnings.simplefilter("error", TimeStepWarning)
        build_system(s)  # uniform: nothing below mean·(1 − width), already checked
    monkeypatch.setattr(PowderOptions, "smallest_radius", lambda self: 1.0)  # as if every sphere were below it
    with pytest.warns(TimeStepWarning, match="smallest particle"):
        build_system(s)
