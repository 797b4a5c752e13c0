"""Run directories that never contradict themselves, and time series appended as a run goes."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from powderdamp import ParameterError
from powderdamp.rundir import LOCK, RunDirectory, atomic_write, foreign_entries
from powderdamp.scenario import from_dict
from powderdamp.series import read_series
from powderdamp.studies.shear import SERIES_COLUMNS, run_shear

ROOT = Path(__file__).resolve().parents[1]
TINY = {"schema": 1, "study": "shear", "cell": {"n_x": 8, "n_z": 4, "gap": 2.5e-4, "wall_speed": 1.0},
        "powder": {"solid_fraction": 0.55, "seed": 1}, "run": {"duration": 2e-5, "dt": 1e-9, "bin_steps": 100}}


def cli(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "powderdamp", *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def test_a_second_run_into_a_directory_is_refused_or_replaces_it_whole(tmp_path):
    out = tmp_path / "run"
    args = ["collide", "--velocity", "0.5", "--gamma-a", "0", "--gamma-r", "0", "--out", str(out)]
    assert cli(*args).returncode == 0
    (out / "mine.txt").write_text("a file of the user's")
    r = cli(*args)
    assert r.returncode == 2 and "already holds a run" in r.stderr and "--replace" in r.stderr
    assert (out / "mine.txt").exists(), "a refused run touches nothing"
    # A file of the user's beside the run's: --replace removes only a run's own files, so it
    # refuses (it removed mine.txt, and a project folder holding a scenario.toml, whole).
    r = cli(*args, "--replace", "--velocity", "0.4")
    assert r.returncode == 2 and "no run writes (mine.txt)" in r.stderr, r.stderr
    assert (out / "mine.txt").exists() and (out / "result.json").exists(), "a refused run touches nothing"
    (out / "mine.txt").unlink()
    r = cli(*args, "--replace", "--velocity", "0.4")
    assert r.returncode == 0, r.stderr
    assert json.loads((out / "result.json").read_text())["velocity"] == 0.4
    assert "velocity = 0.4" in (out / "scenario.toml").read_text()
    assert not (out / LOCK).exists()


def test_replace_never_empties_a_directory_that_holds_no_run(tmp_path):
    mine = tmp_path / "mine"
    (mine / "sub").mkdir(parents=True)
    (mine / "thesis.tex").write_text("the user's")
    (mine / "sub" / "data.bin").write_text("x")
    args = ["collide", "--velocity", "0.5", "--gamma-a", "0", "--gamma-r", "0", "--quiet"]
    r = cli(*args, "--out", str(mine), "--replace")
    assert r.returncode == 2 and "not a powderdamp run" in r.stderr, r.stderr
    assert (mine / "thesis.tex").exists() and (mine / "sub" / "data.bin").exists(), "nothing of the user's removed"
    # A project folder holding a scenario file of the user's is not a run either.
    (mine / "scenario.toml").write_text((ROOT / "scenarios" / "quick.toml").read_text())
    r = cli(*args, "--out", str(mine), "--replace")
    assert r.returncode == 2 and "no run writes (sub, thesis.tex)" in r.stderr, r.stderr
    assert (mine / "thesis.tex").exists() and (mine / "sub" / "data.bin").exists(), "nothing of the user's removed"
    with pytest.raises(ParameterError, match="is empty"):
        RunDirectory("", replace=True)
    r = cli(*args, "--out", "", "--replace")
    assert r.returncode == 2 and "is empty" in r.stderr, r.stderr
    # A run killed before its scenario.toml was in place left its stale lock and a temporary
    # file: that is a run's directory, which --replace takes (a sweep's rerun does).
    killed = tmp_path / "killed"
    killed.mkdir()
    (killed / LOCK).write_text(json.dumps({"pid": 2**22 + 12345, "host": __import__("socket").gethostname(), "started": "then"}))
    (killed / ".scenario.toml.tmp-4242").write_text("half")
    with RunDirectory(killed, replace=True):
        pass
    assert not (killed / ".scenario.toml.tmp-4242").exists()
    # What the run's other writers leave under their temporary names when killed is the run's too
    # (--replace refused them as the user's, and a sweep's point then failed for good).
    (killed / "scenario.toml").write_text("")
    for name in (".checkpoint.h5.tmp", ".collision_0.partial.h5.tmp", ".timeseries.h5.new-77", "..timeseries.h5.tmp-7.new-7"):
        (killed / name).write_text("half")
    with RunDirectory(killed, replace=True):
        pass
    assert list(killed.iterdir()) == [], "removed, and the lock let go"


def test_a_directory_in_use_is_refused_naming_the_run_that_holds_it(tmp_path):
    with RunDirectory(tmp_path / "busy"):
        with pytest.raises(ParameterError, match=rf"in use by another run \(process {os.getpid()}"):
            RunDirectory(tmp_path / "busy", replace=True).__enter__()
        with pytest.raises(ParameterError, match=r"`RUN_DIR` .*in use by another run"):
            RunDirectory(tmp_path / "busy", resume=True, flag="RUN_DIR").check()
    # A lock left by a process that no longer exists is stale: the directory is free again.
    d = tmp_path / "stale"
    d.mkdir()
    (d / LOCK).write_text(json.dumps({"pid": 2**22 + 12345, "host": __import__("socket").gethostname(), "started": "then"}))
    with RunDirectory(d):
        pass
    # An empty lock (a kill between its creation and its writing) blocked the directory for
    # ever ("another run took it a moment ago"); one just made is still respected.
    (d / "scenario.toml").write_text("")
    (d / LOCK).write_text("")
    with pytest.raises(ParameterError, match="a moment ago"):
        RunDirectory(d, resume=True).__enter__()
    old = time.time() - 60
    os.utime(d / LOCK, (old, old))
    with RunDirectory(d, resume=True):
        pass
    assert not (d / LOCK).exists()


def test_files_are_written_whole_or_not_at_all(tmp_path):
    p = tmp_path / "f.json"
    atomic_write(p, "old")
    atomic_write(p, "new")
    assert p.read_text() == "new" and [x.name for x in tmp_path.iterdir()] == ["f.json"]


def test_the_time_series_is_appended_with_its_provenance_and_matches_the_csv(tmp_path):
    r = cli("run", str(_scenario(tmp_path)), "--out", str(tmp_path / "out"))
    assert r.returncode == 0, r.stderr
    columns, attrs = read_series(tmp_path / "out" / "timeseries.h5")
    assert attrs["complete"] and attrs["study"] == "shear" and attrs["seed"] == 1
    assert attrs["version"] and attrs["machine"] and "study = \"shear\"" in attrs["scenario"]
    assert len(attrs["git_revision"]) in (40, 7) or attrs["git_revision"] == "unknown"
    r = cli("report", str(tmp_path / "out"), "--json")
    assert r.returncode == 0, r.stderr
    assert _stable(json.loads(r.stdout)) == {**_stable(json.loads((tmp_path / "out" / "result.json").read_text())), "complete": True}
    csv = np.genfromtxt(tmp_path / "out" / "timeseries.csv", delimiter=",", names=True)
    for name in SERIES_COLUMNS.values():
        assert np.allclose(columns[name], csv[name], rtol=1e-9, atol=0), name


def _scenario(tmp_path, **run):
    d = json.loads(json.dumps(TINY))
    d["run"].update(run)
    p = tmp_path / "s.toml"
    p.write_text(from_dict(d).to_toml())
    return p


WRITER = """
import sys, time
from powderdamp.series import SeriesFile
with SeriesFile(sys.argv[1], {"t": "time_s"}, {"seed": 1}) as s:
    for i in range(10):
        s.append({"t": [float(i)]})
        time.sleep(0.005)
"""


def test_a_reader_polling_the_series_never_stops_the_run_writing_it(tmp_path):
    # A user's script reading the file as fast as it can, from before the file exists to the
    # writer's end: HDF5's file lock made the writer's switch to SWMR mode and its final
    # "complete" mark fail in most such races (27 of 30 before the fix).
    for trial in range(4):
        path = tmp_path / f"series{trial}.h5"
        writer = subprocess.Popen([sys.executable, "-c", WRITER, str(path)], stderr=subprocess.PIPE, text=True, cwd=ROOT)
        reads = 0
        while writer.poll() is None:
            try:
                read_series(path)
                reads += 1
            except (OSError, KeyError):
                pass
        assert writer.returncode == 0, writer.stderr.read()
        assert reads > 0, "the reader must have read while the writer wrote"
        columns, attrs = read_series(path)
        assert list(columns["time_s"]) == [float(i) for i in range(10)] and attrs["complete"]
        assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == [], "no temporary file left"


def test_a_run_killed_with_sigkill_leaves_readable_data_and_a_checkpoint_that_resumes_it_bit_for_bit(tmp_path):
    scenario = _scenario(tmp_path, duration=6e-5, bin_steps=100)
    straight = tmp_path / "straight"
    assert cli("run", str(scenario), "--out", str(straight)).returncode == 0
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "powderdamp", "run", str(scenario), "--out", str(out)],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline:
        try:
            if len(read_series(out / "timeseries.h5")[0]["time_s"]) >= 150:
                break
        except (OSError, KeyError):
            pass
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    columns, attrs = read_series(out / "timeseries.h5")
    n = len(columns["time_s"])
    assert n >= 150 and not attrs["complete"]
    assert all(len(c) == n for c in columns.values())
    assert np.all(np.diff(columns["time_s"]) > 0)
    assert (out / "checkpoint.h5").exists(), "a checkpoint from the start of the run"
    r = cli("report", str(out), "--json")  # the plots and summary of what the killed run did
    assert r.returncode == 0, r.stderr
    partial = json.loads(r.stdout)
    assert partial["complete"] is False and partial["duration"] == pytest.approx(columns["time_s"][-1])
    assert (out / "shear_stress.png").exists()
    r = cli("resume", str(out))  # the dead run's lock is stale
    assert r.returncode == 0, r.stderr
    assert (out / "timeseries.csv").read_bytes() == (straight / "timeseries.csv").read_bytes()


def _stable(result: dict) -> dict:
    return {k: v for k, v in result.items() if k not in ("wall_clock", "steps_per_second", "packing_seconds")}


def test_a_collision_run_interrupted_between_speeds_resumes_with_the_ones_left(tmp_path):
    args = ["collide", "--velocities", "0.3,0.4,0.5", "--dt", "5e-11", "--json"]
    straight = cli(*args, "--out", str(tmp_path / "straight"))
    assert straight.returncode == 0, straight.stderr
    out = tmp_path / "cut"
    proc = subprocess.Popen([sys.executable, "-m", "powderdamp", *args, "--out", str(out)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and not (out / "collision_0.partial.h5").exists():
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "powderdamp resume" in err and "Traceback" not in err, err
    kept = sorted(p.name for p in out.glob("collision_*.partial.h5"))
    assert kept and "collision_2.partial.h5" not in kept and not (out / "result.json").exists()
    r = cli("resume", str(out), "--json")
    assert r.returncode == 0, r.stderr
    assert r.stderr.count("kept from the interrupted run") == len(kept), r.stderr
    assert json.loads(r.stdout) == json.loads(straight.stdout)
    for name in ("history_V0.3.csv", "history_V0.4.csv", "history_V0.5.csv"):
        assert (out / name).read_bytes() == (tmp_path / "straight" / name).read_bytes(), name
    assert not list(out.glob("*.partial.h5")), "a finished run keeps no partial collisions"
    assert foreign_entries(out) == [], "every file a run writes is one --replace may remove"
    r = cli("resume", str(out))
    assert r.returncode == 2 and "has finished" in r.stderr, r.stderr
    assert json.loads((out / "result.json").read_text()) == json.loads(straight.stdout), "a finished run is left as it was"


PISTON = {"schema": 1, "study": "piston", "cell": {"n_x": 4, "n_z": 4, "height": 6e-4}, "disc": {"opening": 2e-4},
          "motion": {"frequency": 4e4, "amplitude": 5e-6, "cycles": 2, "settle": 5e-6, "settle_speed": 0.0},
          "powder": {"solid_fraction": 0.45, "seed": 2}, "run": {"bins_per_cycle": 100}, "output": {"trajectory_every": 2500}}


def _interrupt_and_resume(tmp_path, scenario, sig, rows_at, report=False):
    straight = tmp_path / "straight"
    assert cli("run", str(scenario), "--out", str(straight)).returncode == 0
    out = tmp_path / "cut"
    proc = subprocess.Popen([sys.executable, "-m", "powderdamp", "run", str(scenario), "--out", str(out)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline:
        try:
            if len(read_series(out / "timeseries.h5")[0]["time_s"]) >= rows_at:
                break
        except (OSError, KeyError):
            pass
        time.sleep(0.05)
    t = time.time()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert time.time() - t < 5, "answered within the chunk under way"
    assert proc.returncode == 130 and "powderdamp resume" in err and "Traceback" not in err, err
    assert (out / "checkpoint.h5").exists() and not (out / "result.json").exists()
    if report:
        assert cli("report", str(out)).returncode == 0 and (out / "report.json").exists(), "a report of the partial run"
    import shutil

    interrupted = tmp_path / "interrupted"
    shutil.copytree(out, interrupted)
    import h5py

    with h5py.File(interrupted / "checkpoint.prev.h5") as f:  # the one at the run's start, after its packing
        study = json.loads(f.attrs["study"])
    if "packing_seconds" in study:  # the shear cell's: the packing counts in the run's wall clock (it was left out)
        assert study["wall_clock"] >= study["packing_seconds"] > 0, study
    r = cli("resume", str(out), "--json")
    assert r.returncode == 0, r.stderr
    assert f"resuming {out} from its checkpoint at step" in r.stderr, r.stderr
    assert not (out / "report.json").exists(), "the partial run's report goes when the run finishes"  # (made or not)
    assert (out / "timeseries.csv").read_bytes() == (straight / "timeseries.csv").read_bytes()
    assert _stable(json.loads(r.stdout)) == _stable(json.loads((straight / "result.json").read_text()))
    assert not (out / "checkpoint.h5").exists()
    assert foreign_entries(out) == [] and foreign_entries(straight) == [], "every file a run writes is one --replace may remove"
    if (straight / "trajectory.lammpstrj").exists():
        assert (out / "trajectory.lammpstrj").read_bytes() == (straight / "trajectory.lammpstrj").read_bytes()
        assert (out / "trajectory.pvd").read_bytes() == (straight / "trajectory.pvd").read_bytes()
        for f in (straight / "frames").iterdir():
            assert (out / "frames" / f.name).read_bytes() == f.read_bytes(), f.name
        assert len(list((out / "frames").iterdir())) == len(list((straight / "frames").iterdir()))
    return straight, interrupted


def test_a_shear_run_stopped_by_sigterm_resumes_bit_for_bit(tmp_path):
    _interrupt_and_resume(tmp_path, _scenario(tmp_path, duration=6e-5, bin_steps=100), signal.SIGTERM, 250, report=True)


def test_a_piston_run_stopped_by_sigint_resumes_bit_for_bit_with_its_trajectory(tmp_path):
    p = tmp_path / "piston.toml"
    p.write_text(from_dict(PISTON).to_toml())
    straight, interrupted = _interrupt_and_resume(tmp_path, p, signal.SIGINT, 120)
    _damaged_runs_are_refused_or_resumed(tmp_path, straight, interrupted)


def _damaged_runs_are_refused_or_resumed(tmp_path, straight, interrupted):
    """What a kill or a damaged file leaves: a last frame of the dump torn while it was appended
    resumes to the same files (it kept the torn frame, or raised IndexError); a truncated time series is refused at
    once (`report` and `resume` hung in HDF5's SWMR retries, deaf to SIGTERM); a series shorter
    than its checkpoint is refused (it resumed with a gap of rows); a damaged trajectory.pvd is
    refused by name (a ParseError traceback, and no JSON); a scenario.toml changed since the run
    started is refused (a changed dt was ignored, a changed bin mixed two rates in one series)."""
    import shutil

    import h5py

    def variant(name, damage):
        d = tmp_path / name
        shutil.copytree(interrupted, d)
        damage(d)
        return d

    torn = variant("torn", lambda d: (d / "trajectory.lammpstrj").open("a").write("ITEM: TIMESTEP\n12"))
    r = cli("resume", str(torn), "--json")
    assert r.returncode == 0, r.stderr
    assert (torn / "trajectory.lammpstrj").read_bytes() == (straight / "trajectory.lammpstrj").read_bytes()

    def truncate(d):
        with open(d / "timeseries.h5", "r+b") as f:
            f.truncate(20000)

    def shorten(d):
        with h5py.File(d / "timeseries.h5", "r+") as f:
            for k in f:
                f[k].resize((10,))

    def edit(d):  # a scenario changed after the run started: its dt was ignored, its bins mixed two rates
        p = d / "scenario.toml"
        p.write_text(p.read_text().replace("dt = 2e-09", "dt = 1e-09"))

    # A series behind checkpoint.h5 but not behind the one before resumes from that one, to the
    # same files (it was refused though the older checkpoint could continue it).
    behind = variant("behind", shorten)
    r = cli("resume", str(behind), "--json")
    assert r.returncode == 0 and "checkpoint.h5 cannot be resumed from (it was made after" in r.stderr, r.stderr
    assert not (behind / "checkpoint.h5").exists() and not (behind / "checkpoint.prev.h5").exists(), "a finished run removes both"
    for name in ("timeseries.csv", "trajectory.lammpstrj"):
        assert (behind / name).read_bytes() == (straight / name).read_bytes(), name

    def shorten_both(d):
        shorten(d)
        (d / "checkpoint.prev.h5").unlink()

    for name, damage, said, status in (("truncated", truncate, "timeseries.h5: is damaged", 1),
                                       ("short", shorten_both, "timeseries.h5: holds 10 rows where the checkpoint", 1),
                                       ("pvd", lambda d: (d / "trajectory.pvd").write_text("<VTKFile"), "trajectory.pvd: is damaged", 1),
                                       ("edited", edit, "scenario.toml has changed since the run started", 2)):
        d = variant(name, damage)
        for command in (("resume", str(d), "--json"), ("report", str(d), "--json")) if name == "truncated" else (("resume", str(d), "--json"),):
            r = cli(*command, timeout=60)
            assert r.returncode == status and said in r.stderr and "Traceback" not in r.stderr, (name, command, r.stderr)
            assert json.loads(r.stdout)["status"] == status, (name, r.stdout)
    assert (tmp_path / "edited" / "checkpoint.h5").exists() and not (tmp_path / "edited" / "result.json").exists()


def test_a_damaged_checkpoint_falls_back_to_the_one_before(tmp_path):
    from powderdamp import System
    from powderdamp.runloop import read_checkpoint, write_checkpoint

    s = System([[0, 0, 0], [1e-4, 0, 0]], [4e-5, 4e-5])
    write_checkpoint(tmp_path, s, 0, {"a": 1})
    s.run(10)
    write_checkpoint(tmp_path, s, 3, {"a": 2})
    data = bytearray((tmp_path / "checkpoint.h5").read_bytes())
    data[len(data) // 2] ^= 0xFF
    (tmp_path / "checkpoint.h5").write_bytes(bytes(data))
    with pytest.warns(UserWarning, match=r"checkpoint.h5 cannot be resumed from \(it is damaged: its checksum.*resuming from checkpoint.prev.h5"):
        state, steps, rows, facts = read_checkpoint(tmp_path)
    assert steps == 0 and facts == {"a": 1}
    (tmp_path / "checkpoint.prev.h5").unlink()
    with pytest.raises(ParameterError, match="no sound checkpoint"):
        read_checkpoint(tmp_path)
    # A state whose file checksum was made after the damage (the engine's own checksum fails):
    # it was taken, and refused only when the run was built from it, the sound one not tried.
    import hashlib

    import h5py

    write_checkpoint(tmp_path, s, 3, {"a": 2})
    s.run(10)
    write_checkpoint(tmp_path, s, 6, {"a": 3})
    with h5py.File(tmp_path / "checkpoint.h5", "r+") as f:
        state = bytearray(f["state"][()].tobytes())
        state[len(state) // 2] ^= 0xFF
        f["state"][...] = np.frombuffer(bytes(state), dtype=np.uint8)
        f.attrs["sha256"] = hashlib.sha256(bytes(state)).hexdigest()
    with pytest.warns(UserWarning, match=r"checkpoint.h5 cannot be resumed from .*is damaged: its checksum.*resuming from checkpoint.prev.h5"):
        assert read_checkpoint(tmp_path)[3] == {"a": 2}
    # A state of another layout version (another powderdamp wrote it) is said to be so, not damaged.
    with h5py.File(tmp_path / "checkpoint.h5", "r+") as f:
        state = bytearray(s.to_bytes())
        assert state[0] == 2, "the layout version leads the state, one byte"
        state[0] = 9
        f["state"][...] = np.frombuffer(bytes(state), dtype=np.uint8)
        f.attrs["sha256"] = hashlib.sha256(bytes(state)).hexdigest()
    with pytest.warns(UserWarning, match=r"has layout version 9 \(written by another version of powderdamp\)"):
        assert read_checkpoint(tmp_path)[3] == {"a": 2}
    # One made after more rows than the series holds is passed over for the one before; when
    # both are, the newest is returned (the series' reopening refuses it, naming the series).
    write_checkpoint(tmp_path, s, 4, {"a": 4})
    write_checkpoint(tmp_path, s, 6, {"a": 5})
    with pytest.warns(UserWarning, match=r"checkpoint.h5 cannot be resumed from \(it was made after 6 rows"):
        assert read_checkpoint(tmp_path, 5)[3] == {"a": 4}
    assert read_checkpoint(tmp_path, 3)[3] == {"a": 5}
    # A resume sets the one passed over aside: its next checkpoint would have rotated it into
    # checkpoint.prev.h5, newer than the checkpoint it writes.
    with pytest.warns(UserWarning, match="resuming from checkpoint.prev.h5"):
        assert read_checkpoint(tmp_path, 5, discard_newer=True)[3] == {"a": 4}
    assert not (tmp_path / "checkpoint.h5").exists()
    write_checkpoint(tmp_path, s, 4, {"a": 6})
    assert read_checkpoint(tmp_path)[3] == {"a": 6}
    (tmp_path / "checkpoint.h5").unlink()
    assert read_checkpoint(tmp_path)[3] == {"a": 4}


def test_checkpoints_every_n_steps_land_on_whole_rows_and_leave_the_run_unchanged(tmp_path, monkeypatch):
    from powderdamp import runloop

    written = []
    real = runloop.write_checkpoint
    monkeypatch.setattr(runloop, "write_checkpoint", lambda outdir, system, rows, attrs: written.append(system.steps) or real(outdir, system, rows, attrs))
    plain = run_shear(from_dict(TINY))
    d = json.loads(json.dumps(TINY))
    d["output"] = {"checkpoint_every": 640}  # 6.4 rows of 100 steps → every 600 steps
    (tmp_path / "cp").mkdir()
    cut = run_shear(from_dict(d), series_file=tmp_path / "cp" / "timeseries.h5", outdir=tmp_path / "cp")
    total = int(round(TINY["run"]["duration"] / TINY["run"]["dt"]))
    assert written == list(range(0, total, 600)), "one at the start, then every 600 steps, none at the very end"
    for k, v in plain.series.items():
        assert np.array_equal(v, cut.series[k]), k


def test_an_interruption_is_answered_within_a_long_recorded_bin(tmp_path):
    """A chunk of the run was at least one recorded row: with 2e6 steps a row (a minute here)
    SIGINT was answered only at the row's end. It is answered within the chunk under way now,
    and the checkpoint it writes lies inside the bin (no row recorded yet)."""
    from powderdamp.runloop import read_checkpoint

    out = tmp_path / "long_bins"
    proc = subprocess.Popen([sys.executable, "-m", "powderdamp", "shear", "--n-x", "10", "--n-z", "4", "--gap", "3e-4",
                             "--wall-speed", "1", "--dt", "1e-9", "--bin-steps", "2000000", "--duration", "0.032",
                             "--out", str(out)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and not (out / "checkpoint.h5").exists():
        time.sleep(0.05)
    time.sleep(2.0)
    t = time.time()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert time.time() - t < 5, "answered within the chunk under way"
    assert proc.returncode == 130 and "powderdamp resume" in err, err
    _, steps, rows, _ = read_checkpoint(out)
    assert rows == 0 and 0 < steps < 2_000_000, (steps, rows)
