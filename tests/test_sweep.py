"""Parameter sweeps on dask.distributed (sweep.py): the grid, bit-identity with the points run
one by one, a killed sweep finishing only its missing points, failures recorded."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from powderdamp import ParameterError
from powderdamp import sweep as sw
from powderdamp.scenario import from_dict

ROOT = Path(__file__).resolve().parents[1]
SHEAR = {"schema": 1, "study": "shear", "cell": {"n_x": 8, "n_z": 4, "gap": 2.5e-4, "wall_speed": 1.0},
         "powder": {"solid_fraction": 0.5, "seed": 1}, "run": {"duration": 2e-5, "dt": 1e-9, "bin_steps": 100}}
SLOW_COLLISION = "schema = 1\nstudy = \"collision\"\n[run]\ndt = 5e-12\n"


def cli(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "powderdamp", *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def _file(tmp_path, text: str, name="s.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _stable(result: dict) -> dict:
    return {k: v for k, v in result.items() if k not in ("wall_clock", "steps_per_second", "packing_seconds")}


def test_the_grid_is_the_product_of_the_varied_values_with_seeds_for_repeats(tmp_path):
    base = from_dict(SHEAR).to_toml()
    table = '\n[sweep]\nrepeats = 2\nquick = { "run.duration" = 1e-5 }\n[sweep.vary]\n"material.gamma_r" = [1, 3.2]\n'
    s = sw.load(_file(tmp_path, base + table), ["powder.solid_fraction=0.45,0.5"], quick=True)
    assert len(s.points) == 2 * 2 * 2
    assert [(p.values["material.gamma_r"], p.values["powder.solid_fraction"], p.scenario.powder.seed) for p in s.points[:4]] == [
        (1.0, 0.45, 1), (1.0, 0.45, 2), (1.0, 0.5, 1), (1.0, 0.5, 2)]
    assert all(type(p.scenario.material.gamma_r) is float and p.scenario.run.duration == 1e-5 for p in s.points)
    assert len({p.name for p in s.points}) == len(s.points)
    assert s.output == "shear_stress_mean" and s.error == "shear_stress_stderr"
    with pytest.raises(ParameterError, match="not a key of a shear scenario .did you mean `powder.solid_fraction`"):
        sw.load(_file(tmp_path, base), ["powder.solidfraction=0.4"])
    with pytest.raises(ParameterError, match="powder.solid_fraction"):
        sw.load(_file(tmp_path, base), ["powder.solid_fraction=0.4,0.9"])
    with pytest.raises(ParameterError, match="KEY=V1"):
        sw.load(_file(tmp_path, base), ["powder.solid_fraction"])
    with pytest.raises(ParameterError, match="the point .*run.dt = 1e-06"):
        sw.load(_file(tmp_path, base), ["run.dt=1e-9,1e-6"])
    with pytest.raises(ParameterError, match="no seed"):
        sw.load(_file(tmp_path, "schema = 1\nstudy = \"collision\"\n"), [], repeats=3)
    with pytest.raises(ParameterError, match="powderdamp sweep"):
        __import__("powderdamp.scenario").scenario.load(_file(tmp_path, base + table))
    with pytest.raises(ParameterError, match="must be >= 1, got 0"):
        sw.load(_file(tmp_path, base + table), [], repeats=0)
    r = cli("sweep", str(_file(tmp_path, base)), "--vary", "powder.solid_fraction=0.45,0.5", "--quick", "--check")
    assert r.returncode == 2 and "no [sweep.quick] table" in r.stderr, r.stderr


def test_a_sweep_on_two_workers_gives_the_points_run_one_by_one_bit_for_bit(tmp_path):
    f = _file(tmp_path, from_dict(SHEAR).to_toml())
    out = tmp_path / "sweep"
    r = cli("sweep", str(f), "--vary", "powder.solid_fraction=0.45,0.55", "--vary", "cell.wall_speed=0.5,1", "--workers", "2",
            "--out", str(out), "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["points"] == 4 and summary["done"] == 4 and summary["failed"] == 0
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert [row["status"] for row in rows] == ["done"] * 4
    for row in rows:
        point = out / "points" / row["name"]
        alone = tmp_path / f"alone-{row['name']}"
        one = cli("run", str(point / "scenario.toml"), "--out", str(alone), "--json")
        assert one.returncode == 0, one.stderr
        assert (alone / "timeseries.csv").read_bytes() == (point / "timeseries.csv").read_bytes(), row["name"]
        assert _stable(json.loads(one.stdout)) == _stable(json.loads((point / "result.json").read_text()))
        assert float(row["shear_stress_mean"]) == json.loads(one.stdout)["shear_stress_mean"]
    assert (out / "shear_stress_mean.png").stat().st_size > 1000
    from powderdamp.rundir import foreign_entries

    assert foreign_entries(out) == [] and all(foreign_entries(p) == [] for p in (out / "points").iterdir())


def test_a_killed_sweep_run_again_finishes_only_the_missing_points(tmp_path):
    f = _file(tmp_path, SLOW_COLLISION)
    out = tmp_path / "sweep"
    args = [sys.executable, "-m", "powderdamp", "sweep", str(f), "--vary", "collision.velocity=0.3,0.4,0.5,0.6,0.7,0.8",
            "--workers", "2", "--out", str(out), "--quiet"]
    proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and len(list(out.glob("points/*/result.json"))) < 2:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its workers, at once
    proc.wait()
    finished = {p.parent.name: p.stat().st_mtime_ns for p in out.glob("points/*/result.json")}
    assert 2 <= len(finished) < 6, "killed part way"
    r = cli("sweep", str(f), "--vary", "collision.velocity=0.3,0.4,0.5,0.6,0.7,0.8", "--workers", "2", "--out", str(out), "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["done"] == 6 and summary["reused"] == len(finished)
    for name, mtime in finished.items():
        assert (out / "points" / name / "result.json").stat().st_mtime_ns == mtime, f"{name} was run again"
    straight = cli("sweep", str(f), "--vary", "collision.velocity=0.3,0.4,0.5,0.6,0.7,0.8", "--workers", "2",
                   "--out", str(tmp_path / "straight"), "--json")
    assert [x["restitution"] for x in json.loads(straight.stdout)["results"]] == [x["restitution"] for x in summary["results"]]


def test_a_point_that_fails_is_recorded_and_the_others_finish(tmp_path):
    f = _file(tmp_path, "schema = 1\nstudy = \"collision\"\n")
    out = tmp_path / "sweep"
    # A speed too slow to meet is known before anything runs: the whole sweep is refused.
    early = cli("sweep", str(f), "--vary", "collision.velocity=0.5,1e-6,1", "--workers", "2", "--out", str(out))
    assert early.returncode == 2 and "too slow" in early.stderr and not out.exists(), early.stderr
    # A stuck pair of the switch model that ends with more energy is found only by running it.
    r = cli("sweep", str(f), "--vary", "collision.velocity=0.5,0.005,1", "--workers", "2", "--out", str(out))
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert [row["status"] for row in rows] == ["done", "failed", "done"]
    assert "more energy" in rows[1]["error"] and rows[0]["restitution"] and rows[2]["restitution"]
    assert "more energy" in json.loads((out / "points" / rows[1]["name"] / "error.json").read_text())["error"]
    again = cli("sweep", str(f), "--vary", "collision.velocity=0.5,0.006", "--out", str(out))
    assert again.returncode == 2 and "different sweep" in again.stderr
    # With --json the exit status says the same (it was 0), and the failed point runs afresh
    # (it was resumed from its checkpoint).
    j = cli("sweep", str(f), "--vary", "collision.velocity=0.5,0.005,1", "--workers", "1", "--out", str(out), "--json")
    assert j.returncode == 1, j.stderr
    summary = json.loads(j.stdout)
    assert summary["failed"] == 1 and summary["reused"] == 2 and summary["resumed"] == 0
    assert "resuming" not in j.stderr


def test_a_sweep_refuses_what_would_vary_nothing_and_reads_its_values_by_type(tmp_path):
    """Keys the runs do not read, a key given twice, and whole numbers for reals."""
    listed = _file(tmp_path, "schema = 1\nstudy = \"collision\"\n[collision]\nvelocities = [0.5, 1.0]\n", "v.toml")
    r = cli("sweep", str(listed), "--vary", "collision.velocity=0.3,2", "--check")
    assert r.returncode == 2 and "sets `collision.velocities`" in r.stderr, r.stderr
    piston = ROOT / "scenarios" / "piston.toml"
    with pytest.raises(ParameterError, match="motion.mass.*does not read it"):
        sw.load(piston, ["motion.mass=1e-3,2e-3"])
    assert len(sw.load(piston, ["motion.drive=prescribed,free", "motion.mass=1e-3,2e-3"]).points) == 4
    with pytest.raises(ParameterError, match="given more than once"):
        sw.load(listed, ["collision.angle=0", "collision.angle=10,20"])
    base = _file(tmp_path, "schema = 1\nstudy = \"collision\"\n")
    assert sw.load(base, ["collision.velocity=0.5,1"]).identity() == sw.load(base, ["collision.velocity=0.5,1.0"]).identity()


def test_a_sweep_over_words_and_a_misspelled_output_are_told_not_crashed(tmp_path):
    base = _file(tmp_path, "schema = 1\nstudy = \"collision\"\n")
    words = cli("sweep", str(base), "--vary", "contact.hysteresis=switch,pinned", "--vary", "collision.velocity=0.5",
                "--workers", "1", "--out", str(tmp_path / "w"), "--json")
    assert words.returncode == 0, words.stderr
    summary = json.loads(words.stdout)
    assert summary["done"] == 2 and summary["plot"] is None  # no axis of words (it crashed after the runs)
    typo = _file(tmp_path, "schema = 1\nstudy = \"collision\"\n[sweep]\noutput = \"restituton\"\n", "t.toml")
    r = cli("sweep", str(typo), "--vary", "collision.velocity=0.5", "--workers", "1", "--out", str(tmp_path / "t"), "--json")
    assert r.returncode == 2 and "did you mean `restitution`" in json.loads(r.stdout)["error"], r.stdout + r.stderr
    assert (tmp_path / "t" / "results.csv").exists()


def test_a_scheduler_that_does_not_answer_leaves_no_sweep_behind(tmp_path, monkeypatch):
    import socket

    from powderdamp import sweep_run

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # nothing listens there once the socket is closed
    monkeypatch.setattr(sweep_run, "SCHEDULER_TIMEOUT", "1s")
    f = _file(tmp_path, "schema = 1\nstudy = \"collision\"\n")
    with pytest.raises(ParameterError, match="no dask scheduler answered"):
        sweep_run.run(sw.load(f, ["collision.velocity=0.5"]), tmp_path / "s", scheduler=f"tcp://127.0.0.1:{port}")
    assert not (tmp_path / "s" / "sweep.toml").exists()


def test_a_sweep_runs_on_an_existing_scheduler(tmp_path):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    dask = Path(sys.executable).with_name("dask")
    procs = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        procs.append(subprocess.Popen([str(dask), "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        f = _file(tmp_path, "schema = 1\nstudy = \"collision\"\n")
        r = cli("sweep", str(f), "--vary", "collision.velocity=0.5,1", "--scheduler", address, "--out", str(tmp_path / "s"), "--json")
        assert r.returncode == 0, r.stderr
        assert [x["status"] for x in json.loads(r.stdout)["results"]] == ["done", "done"]
    finally:
        for p in reversed(procs):
            p.terminate()
            p.wait(timeout=30)
