"""`powderdamp bench`: the keys scripts read, the reference packing reader, the fallback."""

import importlib.util
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from powderdamp import _core, benchmark

KEYS = {"us_per_step", "particle_steps_per_second", "contacts_per_step", "ns_per_contact", "threads", "model", "split"}


def test_bench_json_has_the_documented_keys_with_consistent_values():
    r = subprocess.run(
        [sys.executable, "-m", "powderdamp", "bench", "--steps", "200", "--repeats", "1", "--threads", "2", "--json"],
        capture_output=True, text=True, check=True,
    )
    d = json.loads(r.stdout)
    assert KEYS <= set(d)
    assert d["threads"] == 2 and d["model"] == "one-gamma"
    assert set(d["split"]) == {"neighbours", "pair_forces", "accumulation", "integration", "recording"}
    assert abs(sum(d["split"].values()) - 1.0) < 1e-9
    assert d["particle_steps_per_second"] == pytest.approx(832 / (d["us_per_step"] * 1e-6))
    assert d["ns_per_contact"] == pytest.approx(d["us_per_step"] * 1e3 / d["contacts_per_step"])
    assert 200 < d["contacts_per_step"] < 2000
    assert d["step_code"] in {"x86-64-v3", "baseline"}
    # Each thread's work in a parallel phase lies within the phase's time (which also holds
    # the wait for the slower thread and the hand-over).
    worked = d["thread_us_per_step"]
    assert set(worked) == {"pair_forces", "accumulation"}
    for phase, us in worked.items():
        assert len(us) == 2 and min(us) > 0.0, (phase, us)
        assert max(us) <= d["split"][phase] * d["timed_us_per_step"], (phase, us)
    # The processors' capacity around the runs: a work ratio of the two threads against one.
    cap = d["processor_capacity"]
    assert set(cap) == {"before", "after"}
    assert all(math.isfinite(v) and v > 0.0 for v in cap.values()), cap
    # And a cache line's round trip between two threads, s (None only where none completed).
    trip = d["processor_round_trip"]
    assert set(trip) == {"before", "after"}
    assert all(v is None or (math.isfinite(v) and 0.0 < v < 0.02) for v in trip.values()), trip


def test_bench_shows_each_threads_work_on_more_than_one_thread():
    r = subprocess.run(
        [sys.executable, "-m", "powderdamp", "bench", "--steps", "200", "--repeats", "1", "--threads", "2"],
        capture_output=True, text=True, check=True,
    )
    line = next(l for l in r.stdout.splitlines() if l.startswith("each thread's work"))
    assert "pair_forces" in line and "accumulation" in line and line.count(" / ") == 2
    line = next(l for l in r.stdout.splitlines() if l.startswith("processors: 2 threads at once did"))
    assert line.count(" x the work of one") == 1 and "before the runs" in line and "after" in line
    line = next(l for l in r.stdout.splitlines() if l.startswith("processors: a cache line"))
    assert "before the runs" in line and "after" in line


def test_the_repeats_are_not_timed_by_phase_and_the_split_comes_from_one_more_run():
    pk = benchmark.generated_packing()
    r = benchmark.run_benchmark(pk, "generated", steps=20, threads=1, repeats=2)
    assert len(r.us_per_step_runs) == 2 and r.timed_us_per_step > 0.0
    assert set(r.split) == {"neighbours", "pair_forces", "accumulation", "integration", "recording"}
    bare = benchmark.run_benchmark(pk, "generated", steps=20, threads=1, repeats=1, phases=False)
    assert bare.split == {} and bare.thread_us_per_step == {} and bare.timed_us_per_step is None
    assert len(bare.us_per_step_runs) == 1 and bare.us_per_step > 0.0


def test_one_thread_has_no_processor_capacity_and_the_warning_needs_shared_units():
    r = benchmark.run_benchmark(benchmark.generated_packing(), "generated", steps=20, threads=1, repeats=1)
    assert r.processor_capacity is None and benchmark.capacity_warning(None, 1) is None
    assert r.processor_round_trip is None and benchmark.thread_warnings(None, None, 1) == []
    # The warning's rule, on made-up capacities (no timing): under 0.75 x the thread count,
    # before or after.
    assert not benchmark.capacity_shared({"before": 1.9, "after": 1.6}, 2)
    assert benchmark.capacity_shared({"before": 1.9, "after": 1.02}, 2)
    assert benchmark.capacity_shared({"before": 1.02, "after": 1.9}, 2)
    assert not benchmark.capacity_shared({"before": 2.5, "after": 2.4}, 3)
    # The round trip's: over 250 ns, or none completed, before or after.
    assert not benchmark.round_trip_far({"before": 1e-7, "after": 2.4e-7})
    assert not benchmark.round_trip_far({"before": 2.5e-7, "after": 2.5e-7})
    assert benchmark.round_trip_far({"before": 1e-7, "after": 2.6e-7})
    assert benchmark.round_trip_far({"before": 3.9e-7, "after": 1e-7})
    assert benchmark.round_trip_far({"before": None, "after": 1e-7})
    assert benchmark.round_trip_far({"before": 1e-7, "after": None})


def _bench_on_made_up_processors(monkeypatch, as_json, capacity, round_trip):
    """`powderdamp bench` on two threads (20 steps) with the processors' measures made up (no
    timing): `capacity` the work ratio, `round_trip` a function of no argument giving each
    round-trip measure in turn."""
    from click.testing import CliRunner

    from powderdamp import cli

    monkeypatch.setattr(_core, "processor_capacity", lambda threads, seconds=0.1: capacity)
    monkeypatch.setattr(_core, "processor_round_trip", lambda trips=20000: round_trip())
    args = ["bench", "--steps", "20", "--repeats", "1", "--threads", "2"] + (["--json"] if as_json else [])
    r = CliRunner().invoke(cli.main, args)
    assert r.exit_code == 0, r.output
    return r


@pytest.mark.parametrize("as_json", [False, True])
def test_bench_warns_where_the_threads_shared_arithmetic_units(monkeypatch, as_json):
    # Two processors that share one core's units and pass a cache line as neighbours do.
    r = _bench_on_made_up_processors(monkeypatch, as_json, 1.0, lambda: 1e-7)
    assert "warning: the 2 threads shared arithmetic units" in r.stderr
    if as_json:
        assert json.loads(r.stdout)["processor_capacity"] == {"before": 1.0, "after": 1.0}
    else:
        assert "2 threads at once did 1.00 x the work of one before the runs, 1.00 x after" in r.stdout
    r = _bench_on_made_up_processors(monkeypatch, as_json, 1.9, lambda: 1e-7)
    assert "warning" not in r.stderr, r.stderr


@pytest.mark.parametrize("as_json", [False, True])
def test_bench_warns_where_the_processors_were_far_apart(monkeypatch, as_json):
    # Two cores of their own, far apart.
    r = _bench_on_made_up_processors(monkeypatch, as_json, 1.9, lambda: 3.9e-7)
    assert "warning: a cache line took over 250 ns" in r.stderr and "390 ns, 390 ns" in r.stderr
    assert "shared arithmetic units" not in r.stderr
    if as_json:
        assert json.loads(r.stdout)["processor_round_trip"] == {"before": 3.9e-7, "after": 3.9e-7}
    else:
        assert "a cache line from one thread to another and back took 390 ns before the runs, 390 ns after" in r.stdout
    r = _bench_on_made_up_processors(monkeypatch, as_json, 1.9, lambda: None)
    assert "none completed, none completed" in r.stderr, r.stderr
    # Near before the runs, far after: the warning, with both measures in their order.
    measures = iter([1e-7, 2.6e-7])
    r = _bench_on_made_up_processors(monkeypatch, as_json, 1.9, lambda: next(measures))
    assert "(before, after the runs: 100 ns, 260 ns)" in r.stderr, r.stderr


@pytest.mark.parametrize("trips", [0, -1, 10**7 + 1])
def test_processor_round_trip_refuses_what_it_cannot_measure(trips):
    with pytest.raises(_core.ParameterError):
        _core.processor_round_trip(trips)


def test_processor_round_trip_is_a_short_positive_time():
    t = _core.processor_round_trip(100)
    assert t is None or (math.isfinite(t) and 0.0 < t < 0.02)


@pytest.mark.parametrize("threads, seconds", [(0, 0.1), (-1, 0.1), (10**6, 0.1), (2, 0.0), (2, 1e-300), (2, float("nan")), (2, 61.0)])
def test_processor_capacity_refuses_what_it_cannot_measure(threads, seconds):
    with pytest.raises(_core.ParameterError):
        _core.processor_capacity(threads, seconds)


def test_processor_capacity_is_a_positive_work_ratio():
    v = _core.processor_capacity(1, 0.01)
    assert math.isfinite(v) and v > 0.0


def test_bench_refuses_bad_options_with_a_usage_error():
    for args in (["--steps", "0"], ["--threads", "0"], ["--model", "nope"], ["--warm-up-time", "-1"], ["--warm-up-time", "nan"]):
        r = subprocess.run([sys.executable, "-m", "powderdamp", "bench", *args], capture_output=True, text=True)
        assert r.returncode == 2, (args, r.stderr)


def test_every_list_of_the_benchmark_models_is_the_same():
    """`powderdamp bench --model`, bench/compare_builds.py (which must not import the package it
    compares) and `benchmark.MODELS` name the same models, each of which builds."""
    from powderdamp.cli import bench

    choices = next(o for o in bench.params if o.name == "model").type.choices
    assert tuple(choices) == benchmark.MODELS
    spec = importlib.util.spec_from_file_location("compare_builds", Path(__file__).parent.parent / "bench" / "compare_builds.py")
    compare = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(compare)
    assert tuple(compare.MODELS) == benchmark.MODELS
    for model in benchmark.MODELS:
        benchmark.material_and_model(model)


def test_reference_packing_is_read_with_its_box_and_groups():
    p = benchmark.read_packing(benchmark.default_packing())
    assert p.positions.shape == (832, 3)
    assert (p.group_index == 0).sum() == 80 and (p.group_index == 1).sum() == 80
    assert p.domain.periodic == (True, False, True)
    assert p.domain.hi[0] == pytest.approx(2.0e-3) and p.domain.hi[2] == pytest.approx(4.0e-4)
    assert np.all(p.radii > 0)


def test_the_reference_packing_ships_in_the_package(tmp_path, monkeypatch):
    # `powderdamp bench` times the reference case from any install, not a generated packing:
    # the file is package data (maturin puts it into the wheel), found beside the module even
    # where the package lies away from a checkout, and it is the shared reference.
    here = Path(benchmark.__file__).resolve().parent
    assert benchmark.default_packing() == here / "data" / benchmark.PACKING_NAME
    copy = tmp_path / "site" / "powderdamp"
    shutil.copytree(here / "data", copy / "data")
    monkeypatch.setattr(benchmark, "__file__", str(copy / "benchmark.py"))
    assert benchmark.default_packing() == copy / "data" / benchmark.PACKING_NAME
    (copy / "data" / benchmark.PACKING_NAME).unlink()
    assert benchmark.default_packing() is None
    shared = Path(__file__).resolve().parents[2] / "shared" / "bench" / benchmark.PACKING_NAME
    if shared.is_file():
        assert (here / "data" / benchmark.PACKING_NAME).read_bytes() == shared.read_bytes()


def test_a_packing_without_a_periodic_box_is_refused(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("# no box\nid,group,radius,density,x,y,z,vx,vy,vz,wx,wy,wz\n1,free,1e-5,2700,0,0,0,0,0,0,0,0,0\n")
    with pytest.raises(ValueError, match="periodic"):
        benchmark.read_packing(f)


BOXED = "# x in [0, 1e-3] periodic, z in [0, 1e-3] periodic\nid,group,radius,density,x,y,z,vx,vy,vz,wx,wy,wz\n"


@pytest.mark.parametrize("text, message", [
    ("", "no column row"),
    ("# only a header\n", "no column row"),
    ("id,group,radius,density,x,y,z,vx,vy,vz,wx,wy,wz\n", "no particle rows"),
    ("id,group,radius,density,x,y,z,vx,vy,vz,wx,wy,wz\n1,free,1e-5,2700,0,0\n", "particle row 1 has 6 cells, the column row 13"),
    ("id,group,radius,density,x,y,z,vx,vy,vz,wx,wy,wz\n1,free,1e-5,2700,0,0,0,0,0,0,0,0,0\n2,free,1e-5,2700,0,abc,0,0,0,0,0,0,0\n",
     "particle row 2, column y: 'abc' is not a number"),
    (BOXED + "1,free,-1e-5,2700,0,0,0,0,0,0,0,0,0\n", "particle row 1: radius -1e-05 must be a number > 0 m"),
    (BOXED + "1,free,1e-5,2700,2e-3,0,0,0,0,0,0,0,0\n", "particle row 1 lies at x = 0.002 m, outside the periodic box"),
    (BOXED + "1,wall_bottom,1e-5,2700,0,0,0,0,0,0,0,0,0\n2,wall_top,1e-5,2700,0,4e-4,0,0,0,0,0,0,0\n"
     "3,free,1e-5,2700,5e-4,1,5e-4,0,0,0,0,0,0\n", "particle row 3 lies at y = 1 m, outside the walls"),
])
def test_a_broken_packing_file_is_refused_with_where_it_is_broken(tmp_path, text, message):
    f = tmp_path / "p.csv"
    f.write_text(text)
    with pytest.raises(ValueError, match=message):
        benchmark.read_packing(f)
    r = subprocess.run([sys.executable, "-m", "powderdamp", "bench", "--packing", str(f)], capture_output=True, text=True)
    assert r.returncode != 0 and message.split(":")[0] in r.stderr and "Traceback" not in r.stderr


def test_a_large_system_gives_and_takes_particles_in_input_order_though_stored_spatially():
    p = benchmark.read_packing(benchmark.default_packing())
    s = benchmark.build(p, "one-gamma")
    assert np.array_equal(s.positions(), p.positions)
    assert np.array_equal(s.radii(), p.radii)
    assert np.array_equal(s.velocities()[p.group_index == -1], p.velocities[p.group_index == -1])
    # A probe names input indices: two touching free spheres keep their contact history.
    free = np.flatnonzero(p.group_index == -1)
    d = np.linalg.norm(p.positions[free][:, None] - p.positions[free][None], axis=2)
    np.fill_diagonal(d, np.inf)
    gap = d - (p.radii[free][:, None] + p.radii[free][None])
    a, b = np.unravel_index(np.argmin(gap), gap.shape)
    i, j = int(free[a]), int(free[b])
    rec = s.run(10, 10, probes=[(i, j)])
    alpha = p.radii[i] + p.radii[j] - np.linalg.norm(s.positions()[i] - s.positions()[j])
    assert rec["probe_alpha"][-1, 0] == pytest.approx(alpha, rel=1e-9, abs=1e-15)
    assert s.pair_constants(i, j)["r_star"] == pytest.approx(p.radii[i] * p.radii[j] / (p.radii[i] + p.radii[j]))


def test_compare_builds_keeps_builds_and_times_them_interleaved(tmp_path):
    script = [sys.executable, str(Path(__file__).resolve().parents[1] / "bench" / "compare_builds.py")]
    for name in ("a", "b"):
        subprocess.run([*script, "--keep", str(tmp_path / name)], check=True, capture_output=True)
    again = subprocess.run([*script, "--keep", str(tmp_path / "a")], capture_output=True, text=True)
    assert again.returncode != 0 and "exists" in again.stderr
    r = subprocess.run(
        [*script, f"a={tmp_path / 'a'}", f"b={tmp_path / 'b'}", "--steps", "100", "--repeats", "2", "--rounds", "2", "--json"],
        capture_output=True, text=True, check=True,
    )
    d = json.loads(r.stdout)
    assert set(d) == {"a", "b"}
    for v in d.values():
        assert len(v["runs_us"]) == 4 and v["min_us"] == min(v["runs_us"]) > 0
        assert v["model"] == "one-gamma" and len(v["ratio_per_round"]) == 2
    assert d["a"]["ratio_per_round"] == [1.0, 1.0]
    bad = subprocess.run([*script, f"a={tmp_path / 'nowhere'}"], capture_output=True, text=True)
    assert bad.returncode != 0 and "NAME=DIR" in bad.stderr
    # One build on both models in turns: each round's ratio is the round's default over one Γ.
    r = subprocess.run(
        [*script, f"one={tmp_path / 'a'}@one-gamma", f"default={tmp_path / 'a'}@default", "--steps", "100", "--repeats", "1", "--rounds", "2", "--json"],
        capture_output=True, text=True, check=True,
    )
    d = json.loads(r.stdout)
    assert (d["one"]["model"], d["default"]["model"]) == ("one-gamma", "default")
    ratios = [t / o for t, o in zip(d["default"]["runs_us"], d["one"]["runs_us"])]
    assert d["default"]["ratio_per_round"] == pytest.approx(ratios)
    bad = subprocess.run([*script, f"a={tmp_path / 'a'}@gamma"], capture_output=True, text=True)
    assert bad.returncode != 0 and "model must be one of" in bad.stderr
    # In one process, in lockstep segments: a time per segment, each over the first build's.
    r = subprocess.run(
        [*script, f"a={tmp_path / 'a'}", f"b={tmp_path / 'b'}@default", "--steps", "90", "--paired", "30", "--json"],
        capture_output=True, text=True, check=True,
    )
    d = json.loads(r.stdout)
    assert (d["a"]["model"], d["b"]["model"]) == ("one-gamma", "default")
    assert len(d["a"]["runs_us"]) == len(d["b"]["runs_us"]) == 3 and d["a"]["ratio_per_round"] == [1.0] * 3
    assert d["b"]["ratio_per_round"] == pytest.approx([t / o for t, o in zip(d["b"]["runs_us"], d["a"]["runs_us"])])
    bad = subprocess.run([*script, f"a={tmp_path / 'a'}", "--steps", "10", "--paired", "20"], capture_output=True, text=True)
    assert bad.returncode != 0 and "--paired must be from 1" in bad.stderr
    # Lockstep runs in processes of their own: the median of their medians, every segment kept.
    r = subprocess.run(
        [*script, f"a={tmp_path / 'a'}", f"b={tmp_path / 'b'}", "--steps", "60", "--paired", "30", "--series", "3", "--json"],
        capture_output=True, text=True, check=True,
    )
    s3 = json.loads(r.stdout)
    assert len(s3["b"]["series_ratio_medians"]) == 3 and len(s3["b"]["runs_us"]) == len(s3["b"]["ratio_per_round"]) == 6
    assert s3["b"]["ratio_median"] == sorted(s3["b"]["series_ratio_medians"])[1] and s3["a"]["series_ratio_medians"] == [1.0] * 3
    bad = subprocess.run([*script, f"a={tmp_path / 'a'}", "--series", "2"], capture_output=True, text=True)
    assert bad.returncode != 0 and "--series" in bad.stderr
    assert d["a"]["start_step"] == d["b"]["start_step"] == 0
    # From a saved state (the grown network of a long run): each build goes on from its step.
    s = benchmark.build(benchmark.read_packing(benchmark.default_packing()), "default")
    s.run(40, record_every=40)
    state = tmp_path / "state.bin"
    state.write_bytes(s.to_bytes())
    r = subprocess.run(
        [*script, f"a={tmp_path / 'a'}", f"b={tmp_path / 'b'}", "--model", "default", "--steps", "60", "--paired", "30", "--start", str(state), "--json"],
        capture_output=True, text=True, check=True,
    )
    d = json.loads(r.stdout)
    assert d["a"]["start_step"] == d["b"]["start_step"] == 40 and len(d["a"]["runs_us"]) == 2
    bad = subprocess.run([*script, f"a={tmp_path / 'a'}", "--start", str(state)], capture_output=True, text=True)
    assert bad.returncode != 0 and "--start needs --paired" in bad.stderr
    bad = subprocess.run([*script, f"a={tmp_path / 'a'}", "--paired", "10", "--start", str(tmp_path / "none.bin")], capture_output=True, text=True)
    assert bad.returncode != 0 and "no such file" in bad.stderr
    (tmp_path / "garbage.bin").write_bytes(b"not a state")
    bad = subprocess.run([*script, f"a={tmp_path / 'a'}", "--steps", "10", "--paired", "10", "--start", str(tmp_path / "garbage.bin")], capture_output=True, text=True)
    assert bad.returncode != 0 and "not a state build a can go on from" in bad.stderr and "Traceback" not in bad.stderr


def test_warm_up_times_the_grown_network_of_the_sheared_packing():
    # Sheared for 20 000 steps the default model's network grows (docs/performance.md, "What a
    # run costs"): the timed runs start there, not from the packing without contact history.
    pk = benchmark.read_packing(benchmark.default_packing())
    cold = benchmark.run_benchmark(pk, "ref", steps=200, model="default", repeats=1)
    warm = benchmark.run_benchmark(pk, "ref", steps=200, model="default", repeats=1, warm_up_time=4e-5)
    assert (cold.warm_up_steps, warm.warm_up_steps) == (0, 20000)
    assert warm.to_dict()["warm_up_time"] == 4e-5
    assert warm.contacts_per_step > 1.3 * cold.contacts_per_step


def test_long_run_times_segments_saves_each_state_and_goes_on_from_one(tmp_path):
    script = [sys.executable, str(Path(__file__).resolve().parents[1] / "bench" / "long_run.py")]
    common = ["--model", "one-gamma", "--threads", "1", "--segment", "1e-6", "--json"]
    r = subprocess.run([*script, "--until", "3e-6", "--save", str(tmp_path), *common], capture_output=True, text=True, check=True)
    seg = json.loads(r.stdout)["segments"]
    assert [round(s["time"] * 1e9) for s in seg] == [1000, 2000, 3000]
    assert all(s["us_per_step"] > 0 and s["contacts"] > 100 and s["pairs"] >= s["contacts"] for s in seg)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["state_1us.bin", "state_2us.bin", "state_3us.bin"]
    on = subprocess.run([*script, "--until", "3e-6", "--start", str(tmp_path / "state_2us.bin"), "--save", str(tmp_path / "on"), *common],
                        capture_output=True, text=True, check=True)
    again = json.loads(on.stdout)["segments"]
    assert len(again) == 1 and again[0]["contacts"] == seg[2]["contacts"] and again[0]["builds"] == seg[2]["builds"]
    # The state the continued run ends in is the uninterrupted run's, bit for bit.
    assert (tmp_path / "on" / "state_3us.bin").read_bytes() == (tmp_path / "state_3us.bin").read_bytes()
    bad = subprocess.run([*script, "--until", "-1"], capture_output=True, text=True)
    assert bad.returncode == 2 and "--until" in bad.stderr
    (tmp_path / "empty.csv").write_text("")
    bad = subprocess.run([*script, "--until", "1e-6", "--packing", str(tmp_path / "empty.csv")], capture_output=True, text=True)
    assert bad.returncode == 2 and "--packing" in bad.stderr and "no column row" in bad.stderr and "Traceback" not in bad.stderr
    (tmp_path / "junk.bin").write_bytes(b"not a state")
    for start in (tmp_path / "junk.bin", tmp_path / "none.bin"):
        bad = subprocess.run([*script, "--until", "1e-6", "--start", str(start)], capture_output=True, text=True)
        assert bad.returncode == 2 and "--start" in bad.stderr and "Traceback" not in bad.stderr


def test_thread_ratio_times_one_run_in_quads_and_reports_each_count():
    script = [sys.executable, str(Path(__file__).resolve().parents[1] / "bench" / "thread_ratio.py")]
    r = subprocess.run([*script, "--threads", "1,2", "--segment", "20", "--quads", "2", "--warm-up", "0", "--json"],
                       capture_output=True, text=True, check=True)
    out = json.loads(r.stdout)
    assert out["threads"] == [1, 2] and out["segment_steps"] == 20 and out["quads"] == 2
    one, two = out["us_per_step"]["1"], out["us_per_step"]["2"]
    assert len(one) == len(two) == 4 and min(one + two) > 0
    assert out["fastest_us"] == {"1": min(one), "2": min(two)}
    # Each quad is A B B A: its ratio is the two A segments' time over the two B segments'.
    assert out["ratio_per_quad"] == pytest.approx([(one[0] + one[1]) / (two[0] + two[1]), (one[2] + one[3]) / (two[2] + two[3])])
    cap = out["processor_capacity"]
    assert cap["threads"] == 2 and all(math.isfinite(cap[k]) and cap[k] > 0.0 for k in ("before", "after")), cap
    text = subprocess.run([*script, "--threads", "2,2", "--segment", "10", "--quads", "1", "--warm-up", "5"],
                          capture_output=True, text=True, check=True).stdout
    assert "2 (A) thread(s): fastest" in text and "A / B per quad: median" in text
    assert "processors: 2 threads at once did" in text and "processors: a cache line" in text
    trip = out["processor_round_trip"]
    assert set(trip) == {"before", "after"} and all(v is None or v > 0.0 for v in trip.values()), trip
    r = subprocess.run([*script, "--threads", "1,1", "--segment", "10", "--quads", "1", "--warm-up", "0", "--json"],
                       capture_output=True, text=True, check=True)
    assert json.loads(r.stdout)["processor_capacity"] is None and json.loads(r.stdout)["processor_round_trip"] is None
    junk = Path(__file__).resolve().parent / "test_bench.py"
    for bad in (["--threads", "0,2"], ["--threads", "1"], ["--segment", "0"], ["--warm-up", "-1"], ["--packing", str(junk)]):
        r = subprocess.run([*script, *bad], capture_output=True, text=True)
        assert r.returncode == 2 and "error" in r.stderr and "Traceback" not in r.stderr


FAKE_LMP = '''#!{python}
"""Stands in for LAMMPS: checks the input it is given and prints a run's screen output."""
import re, sys
from pathlib import Path
text = Path(sys.argv[sys.argv.index("-in") + 1]).read_text()
assert "pair_style granular" in text and "fix top_wall top move linear 0.1 0.0 0.0" in text, text
steps = int(re.search(r"^run (\\d+)$", text, re.M).group(1))
data = Path(re.search(r"^read_data (\\S+)$", text, re.M).group(1)).read_text()
atoms = int(re.search(r"^(\\d+) atoms$", data, re.M).group(1))
if {fail}:
    print("ERROR: a broken run", file=sys.stderr)
    sys.exit(1)
print("LAMMPS (fake 1)")
print(f"         0   {{2 * atoms}}")
print(f"     {{steps}}   {{atoms}}")
print(f"Loop time of {{steps * 150e-6}} on 1 procs for {{steps}} steps with {{atoms}} atoms")
'''


def _fake_lmp(tmp_path, fail=False):
    lmp = tmp_path / ("lmp_broken" if fail else "lmp")
    lmp.write_text(FAKE_LMP.format(python=sys.executable, fail=fail))
    lmp.chmod(0o755)
    return lmp


def test_lammps_data_file_holds_the_packing_exactly():
    spec = importlib.util.spec_from_file_location("versus_lammps", Path(__file__).resolve().parents[1] / "bench" / "versus_lammps.py")
    versus_lammps = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(versus_lammps)
    packing = benchmark.read_packing(versus_lammps.PACKING)
    lines = versus_lammps.lammps_data(packing).splitlines()
    atoms = lines[lines.index("Atoms # sphere") + 2:][: len(packing.radii)]
    rows = np.array([[float(c) for c in ln.split()] for ln in atoms])
    assert np.array_equal(rows[:, 0], np.arange(1, 833))
    assert np.array_equal(rows[:, 1], [versus_lammps.LAMMPS_TYPES[g] for g in packing.group_index])
    assert np.array_equal(rows[:, 2], 2 * packing.radii) and np.array_equal(rows[:, 4:], packing.positions)
    assert np.all(rows[:, 3] == benchmark.material_and_model("one-gamma")[0].density)
    assert versus_lammps.parse_lammps("LAMMPS (x)\n 0 10\n 100 6\nLoop time of 0.5 on 1 procs for 100 steps with 2 atoms\n", 100) == (5000.0, 4.0, "x")


def test_versus_lammps_times_both_codes_in_turns_and_refuses_what_it_cannot_run(tmp_path):
    script = [sys.executable, str(Path(__file__).resolve().parents[1] / "bench" / "versus_lammps.py")]
    _fake_lmp(tmp_path)
    # A relative --lmp is taken from where the script was started (LAMMPS runs elsewhere).
    r = subprocess.run([*script, "--lmp", "./lmp", "--steps", "40", "--rounds", "2", "--json"],
                       capture_output=True, text=True, check=True, cwd=tmp_path)
    out = json.loads(r.stdout)
    assert out["lammps_us_per_step"] == pytest.approx([150.0, 150.0]) and out["lammps_version"] == "fake 1"
    assert out["lammps_contacts_per_step"] == pytest.approx((832 + 416) / 2)
    ours = out["powderdamp_us_per_step"]
    assert len(ours) == 2 and out["ratio_per_round"] == pytest.approx([150.0 / u for u in ours])
    assert 200 < out["powderdamp_contacts_per_step"] < 2000
    lmp = str(tmp_path / "lmp")
    for bad, option in ((["--lmp", str(tmp_path / "absent")], "--lmp"), (["--lmp", lmp, "--rounds", "0"], "--rounds"),
                        (["--lmp", lmp, "--packing", str(tmp_path / "none.csv")], "--packing")):
        r = subprocess.run([*script, *bad], capture_output=True, text=True)
        assert r.returncode == 2 and (f"error: argument {option}" in r.stderr or f"error: {option}" in r.stderr), r.stderr
        assert "Traceback" not in r.stderr
    r = subprocess.run([*script, "--lmp", str(_fake_lmp(tmp_path, fail=True)), "--steps", "10", "--rounds", "1"],
                       capture_output=True, text=True)
    assert r.returncode == 1 and "LAMMPS run failed" in r.stderr and "a broken run" in r.stderr and "Traceback" not in r.stderr
    # On two threads LAMMPS runs on two ranks, by the mpirun beside its executable.
    two = [*script, "--lmp", str(tmp_path / "lmp"), "--steps", "20", "--rounds", "1", "--threads", "2", "--json"]
    r = subprocess.run(two, capture_output=True, text=True)
    assert r.returncode == 2 and "no mpirun" in r.stderr
    mpirun = tmp_path / "mpirun"
    mpirun.write_text(f"#!/bin/sh\n[ \"$1 $2\" = \"-np 2\" ] && echo ranks $2 >> {tmp_path / 'ranks'} && shift 2 && exec \"$@\"\nexit 3\n")
    mpirun.chmod(0o755)
    out = json.loads(subprocess.run(two, capture_output=True, text=True, check=True).stdout)
    assert out["threads"] == 2 and (tmp_path / "ranks").read_text() == "ranks 2\n"


@pytest.mark.validate  # 95 s under callgrind's cache simulation: a check of a benchmark tool, in `make validate`
@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
def test_instructions_counts_a_step_by_function_and_by_line():
    script = [sys.executable, str(Path(__file__).resolve().parents[1] / "bench" / "instructions.py")]
    r = subprocess.run([*script, "--steps", "1,3", "--function", "evaluate", "--cache", "--json"], capture_output=True, text=True, check=True)
    out = json.loads(r.stdout)
    assert out["model"] == "one-gamma" and out["steps"] == [1, 3] and out["start"] is None
    functions = out["functions"]
    assert list(functions.values()) == sorted(functions.values(), reverse=True)
    # The pair loop is there, and a step costs a plausible count (hundreds of thousands).
    assert any("PairReads::evaluate" in f and n > 1e4 for f, n in functions.items()), functions
    assert 1e5 < out["total_per_step"] < 1e8
    # Each instruction is counted once: the functions' own counts add up to callgrind's total
    # (a call's inclusive cost counted as the caller's own would exceed it).
    assert sum(functions.values()) == pytest.approx(out["total_per_step"], rel=1e-9)
    # The lines of the chosen functions add up to those functions' own counts.
    chosen = sum(n for f, n in functions.items() if "evaluate" in f)
    assert sum(row["per_step"] for row in out["lines"]) == pytest.approx(chosen, rel=1e-9)
    # The cache simulation's data misses: each level's functions add up to its total, the pair
    # loop misses the first level (a step's data are some hundred KB, the cache 32 KB), and the
    # second level (the host's, hundreds of KB or more) misses less.
    misses = out["misses"]
    for level in ("l1", "l2"):
        assert sum(misses[level]["functions"].values()) == pytest.approx(misses[level]["total"], rel=1e-9), level
    assert 1e3 < misses["l1"]["total"] < 1e6
    assert 0 <= misses["l2"]["total"] < misses["l1"]["total"]
    assert any("PairReads::evaluate" in f and n > 1e3 for f, n in misses["l1"]["functions"].items())


def test_instructions_refuses_bad_options_before_it_runs_anything():
    script = [sys.executable, str(Path(__file__).resolve().parents[1] / "bench" / "instructions.py")]
    for bad in (["--steps", "3,1"], ["--steps", "5"], ["--top", "0"], ["--start", "/no/such/state.bin"], ["--build", "/"]):
        r = subprocess.run([*script, *bad], capture_output=True, text=True)
        assert r.returncode == 2 and "error" in r.stderr and "Traceback" not in r.stderr, bad


def test_instructions_simulates_the_caches_linux_reports(tmp_path):
    spec = importlib.util.spec_from_file_location("instructions", Path(__file__).resolve().parents[1] / "bench" / "instructions.py")
    instructions = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(instructions)
    for name, (level, kind, size, ways) in {"index0": (1, "Data", "48K", 12), "index2": (2, "Unified", "2M", 16),
                                            "index3": (3, "Unified", "32768K", 16)}.items():
        d = tmp_path / name
        d.mkdir()
        for f, v in (("level", level), ("type", kind), ("size", size), ("ways_of_associativity", ways), ("coherency_line_size", 64)):
            (d / f).write_text(f"{v}\n")
    (tmp_path / "index1").mkdir()  # unreadable: the default stays
    caches = instructions.host_caches(tmp_path)
    assert caches == {"I1": instructions.CACHES["I1"], "D1": (48 * 1024, 12, 64), "LL": (2 * 1024 * 1024, 16, 64)}
    assert instructions.host_caches(tmp_path / "none") == instructions.CACHES


def test_an_overlap_in_a_packing_file_names_its_rows(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text(BOXED + "1,wall_bottom,1e-5,2700,0,0,0,0,0,0,0,0,0\n2,wall_top,1e-5,2700,0,4e-4,0,0,0,0,0,0,0\n"
                 "3,free,1e-5,2700,5e-4,2e-4,5e-4,0,0,0,0,0,0\n4,free,1e-5,2700,5e-4,2.05e-4,5e-4,0,0,0,0,0,0\n")
    r = subprocess.run([sys.executable, "-m", "powderdamp", "bench", "--packing", str(f), "--steps", "10", "--repeats", "1"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "particles 2 and 3 (rows 3 and 4 of" in r.stderr and "Traceback" not in r.stderr, r.stderr
