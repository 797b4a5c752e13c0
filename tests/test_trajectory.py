"""Trajectories for ParaView and OVITO, read back by independent readers (the VTK XML with the
standard library's xml.etree, the LAMMPS dump line by line) against the system's state."""

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from powderdamp import Domain, System, fixed
from powderdamp.geometry import layer
from powderdamp.trajectory import Trajectory


def values(piece, tag, name):
    for a in piece.iter("DataArray"):
        if a.get("Name") == name and (tag is None or a in list(piece.find(tag))):
            return np.array(a.text.split(), dtype=float).reshape(-1, int(a.get("NumberOfComponents")))
    raise KeyError(name)


def a_cell():
    walls = layer(4, 4, 50e-6, 0.0)
    free = np.array([[0.5e-4, 9e-5 - 3e-9, 0.5e-4], [1.5e-4, 9.2e-5 - 3e-9, 1.5e-4]])  # resting on two wall particles
    n = len(walls)
    return System(np.vstack([walls, free]), np.concatenate([np.full(n, 50e-6), [40e-6, 42e-6]]),
                  velocities=np.vstack([np.zeros((n, 3)), [[1e-3, -1e-3, 0.0], [0.0, -1e-3, 1e-3]]]),
                  group_index=np.concatenate([np.zeros(n, dtype=int), [-1, -1]]), groups=[fixed()],
                  domain=Domain(hi=(4e-4, 0.0, 4e-4), periodic=(True, False, True)))


def test_frames_and_dump_hold_the_state(tmp_path):
    s = a_cell()
    s.run(300)
    group = np.concatenate([np.zeros(16, dtype=int), [-1, -1]])
    t = Trajectory(tmp_path, group, ((0, 4e-4), (0, 3e-4), (0, 4e-4)), contact_network=True)
    t.write(s)
    c = s.contacts()
    assert len(c["i"]) >= 1, "the free spheres touch the wall"
    root = ET.parse(tmp_path / t.index[0][1]).getroot()
    piece = root.find("PolyData/Piece")
    assert int(piece.get("NumberOfPoints")) == 18 and int(piece.get("NumberOfLines")) == len(c["i"])
    assert np.array_equal(values(piece, "Points", "positions"), s.positions())
    assert np.array_equal(values(piece, "PointData", "velocity"), s.velocities())
    assert np.array_equal(values(piece, "PointData", "radius")[:, 0], s.radii())
    coordination = values(piece, "PointData", "coordination")[:, 0]
    assert coordination.sum() == 2 * len(c["i"])
    assert np.array_equal(values(piece, "CellData", "normal_force")[18:, 0], c["normal_force"])
    lines = values(piece, "Lines", "connectivity").reshape(-1, 2)
    assert np.array_equal(lines[:, 0], c["i"]) and np.array_equal(lines[:, 1], c["j"])
    pvd = ET.parse(tmp_path / "trajectory.pvd").getroot()
    assert [float(d.get("timestep")) for d in pvd.iter("DataSet")] == [s.time]
    dump = (tmp_path / "trajectory.lammpstrj").read_text().splitlines()
    assert dump[0] == "ITEM: TIMESTEP" and int(dump[1]) == 300 and int(dump[3]) == 18
    assert dump[8].split()[2:] == ["id", "type", "x", "y", "z", "radius", "vx", "vy", "vz", "omegax", "omegay", "omegaz"]
    atoms = np.array([line.split() for line in dump[9:]], dtype=float)
    assert np.array_equal(atoms[:, 2:5], s.positions()) and list(atoms[16:, 1]) == [1, 1]


def test_a_resumed_trajectory_drops_the_frames_after_its_checkpoint(tmp_path):
    s = a_cell()
    t = Trajectory(tmp_path, np.zeros(18, dtype=int), ((0, 1), (0, 1), (0, 1)))
    for _ in range(3):
        t.write(s)
        s.run(100)
    again = Trajectory(tmp_path, np.zeros(18, dtype=int), ((0, 1), (0, 1), (0, 1)))
    again.resume(100)
    assert again.steps == [0, 100]
    assert sorted(p.name for p in (tmp_path / "frames").iterdir()) == ["frame_000000000000.vtp", "frame_000000000100.vtp"]
    dump = (tmp_path / "trajectory.lammpstrj").read_text().splitlines()
    assert [int(dump[k + 1]) for k, line in enumerate(dump) if line == "ITEM: TIMESTEP"] == [0, 100]


def test_a_frame_the_dump_lost_to_a_kill_is_dropped_everywhere_and_written_again(tmp_path):
    """A kill while the dump was appended (the last thing a frame writes) at the checkpoint's
    own step kept the frame in trajectory.pvd, so the resumed run never wrote it again and the
    dump lacked it; a damaged first frame raised UnboundLocalError."""
    from powderdamp.trajectory import _frames_up_to

    s = a_cell()
    t = Trajectory(tmp_path, np.zeros(18, dtype=int), ((0, 1), (0, 1), (0, 1)))
    for _ in range(3):
        t.write(s)
        s.run(100)
    whole = (tmp_path / "trajectory.lammpstrj").read_text()
    cut = whole[: whole.rindex("ITEM: TIMESTEP") + 200]  # frame 200 torn within its atoms
    (tmp_path / "trajectory.lammpstrj").write_text(cut)
    again = Trajectory(tmp_path, np.zeros(18, dtype=int), ((0, 1), (0, 1), (0, 1)))
    again.resume(200)
    assert again.steps == [0, 100] and len(list((tmp_path / "frames").iterdir())) == 2
    assert (tmp_path / "trajectory.lammpstrj").read_text() == whole[: whole.rindex("ITEM: TIMESTEP")]
    lines = whole.splitlines(keepends=True)
    assert _frames_up_to(["ITEM: TIMESTEP\n", "x\n", *lines[2:]], 500) == []
    assert _frames_up_to(lines[:3] + ["-5\n"] + lines[4:], 500) == []
    assert "".join(_frames_up_to(lines, 500)) == whole


def test_every_cell_run_writes_a_final_state_and_a_snapshot_and_the_command_draws_any_frame(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "run"
    args = ["shear", "--n-x", "8", "--gap", "2.5e-4", "--wall-speed", "0.5", "--solid-fraction", "0.5", "--duration", "2e-5",
            "--dt", "1e-9", "--bin-steps", "100", "--out", str(out)]
    run = lambda *a: subprocess.run([sys.executable, "-m", "powderdamp", *a], capture_output=True, text=True, timeout=300)  # noqa: E731
    assert run(*args).returncode == 0
    assert (out / "snapshot.png").stat().st_size > 10_000
    from powderdamp.snapshot import read_frame

    final = read_frame(out / "final.vtp")
    assert len(final["radius"]) == 64 + json.loads((out / "result.json").read_text())["n_particles"] and "contacts" in final
    r = run("snapshot", str(out), "--color", "coordination")
    assert r.returncode == 0 and (out / "snapshot_final_coordination.png").exists()
    r = run("snapshot", str(out), "--step", "100")
    assert r.returncode == 2 and "--trajectory-every" in r.stderr
    r = run("snapshot", str(out), "--out", str(tmp_path / "nodir" / "x.png"))
    assert r.returncode == 2 and "does not exist" in r.stderr and "Traceback" not in r.stderr, r.stderr
    r = run("snapshot", str(out), "--out", str(tmp_path / "x.png"))
    assert r.returncode == 0 and (tmp_path / "x.png").stat().st_size > 10_000
    assert not [p for p in tmp_path.iterdir() if ".tmp-" in p.name], "no temporary file left"


def test_a_collision_writes_frames_every_n_steps_and_its_final_state(tmp_path):
    from powderdamp.studies.base import RunContext
    from powderdamp.scenario import from_dict
    from powderdamp.studies.collision import run

    s = from_dict({"schema": 1, "study": "collision", "collision": {"velocity": 0.5}, "output": {"trajectory_every": 1000}})
    r = run(s, RunContext(outdir=tmp_path))
    steps = [int(Path(d.get("file")).stem.removeprefix("frame_")) for d in ET.parse(tmp_path / "trajectory.pvd").getroot().iter("DataSet")]
    assert steps and steps == list(range(0, 1000 * len(steps), 1000)), steps
    dump = (tmp_path / "trajectory.lammpstrj").read_text().splitlines()
    assert dump.count("ITEM: TIMESTEP") == len(steps) and dump[4] == "ITEM: BOX BOUNDS ff ff ff"
    final = ET.parse(tmp_path / "final.vtp").getroot().find("PolyData/Piece")
    x = values(final, "Points", "positions")
    gap = np.linalg.norm(x[1] - x[0]) - 2 * s.collision.radius
    assert gap > 0 and r.summary["restitution"] > 0, "the final state is after the rebound"
    assert (tmp_path / "snapshot.png").stat().st_size > 1000
