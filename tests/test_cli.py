"""The command line: JSON keys, files written, clear errors without tracebacks."""

import json
import subprocess
import sys

import pytest

KEYS = {
    "velocity", "stuck", "restitution", "tangential_restitution", "rebound_spin",
    "max_approach", "contact_duration", "dissipated", "energy_residual",
}


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "powderdamp", *args], capture_output=True, text=True, timeout=600)


def test_collide_json_has_the_documented_keys_and_writes_history_and_plot(tmp_path):
    p = run_cli("collide", "--json", "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr
    obj = json.loads(p.stdout)
    assert KEYS <= set(obj)
    assert set(obj["dissipated"]) == {"hysteresis", "formation", "rupture", "friction", "damping", "total"}
    assert obj["stuck"] is True and obj["restitution"] == 0.0
    assert (tmp_path / "history.csv").stat().st_size > 0
    assert (tmp_path / "loop.png").stat().st_size > 0
    header = (tmp_path / "history.csv").read_text().splitlines()[0]
    assert "P_over_Pc" in header and "alpha_over_alpha_f" in header


def test_collide_with_several_velocities_prints_a_list_and_plots_restitution(tmp_path):
    p = run_cli("collide", "--velocities", "0.5,1.0", "--json", "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr
    obj = json.loads(p.stdout)
    assert isinstance(obj, list) and [o["velocity"] for o in obj] == [0.5, 1.0]
    assert (tmp_path / "restitution.png").exists()


def test_bad_option_gives_a_one_line_error_and_no_traceback(tmp_path):
    for args, word in (
        (["--velocity", "-1"], "velocity"),
        (["--gamma-a", "1", "--gamma-r", "0.5"], "--gamma-r"),
        (["--dt", "0"], "dt"),
        (["--velocities", "0.1,abc"], "velocities"),
        (["--hysteresis", "sideways"], "hysteresis"),
    ):
        p = run_cli("collide", "--out", str(tmp_path), *args)
        assert p.returncode == 2, (args, p.stderr)
        assert "Traceback" not in p.stderr
        assert word in p.stderr, (args, p.stderr)


def test_collide_without_adhesion_plots_in_physical_units(tmp_path):
    p = run_cli("collide", "--gamma-a", "0", "--gamma-r", "0", "--json", "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr and "divide" not in p.stderr
    obj = json.loads(p.stdout)
    assert obj["stuck"] is False and abs(obj["restitution"] - 1.0) < 1e-4
    assert obj["dissipated"]["total"] < 1e-12
    assert (tmp_path / "loop.png").stat().st_size > 0
    header = (tmp_path / "history.csv").read_text().splitlines()[0]
    assert "P_over_Pc" not in header and "normal_force_N" in header


def test_check_with_json_prints_one_object_for_studies_sweeps_and_figures(tmp_path):
    from pathlib import Path

    scenarios = Path(__file__).resolve().parents[1] / "scenarios"
    p = run_cli("collide", "--check", "--json", "--out", str(tmp_path / "c"))
    assert p.returncode == 0, p.stderr
    obj = json.loads(p.stdout)
    assert set(obj) == {"scenario", "diagnostics", "estimate", "out"} and obj["scenario"]["study"] == "collision"
    assert not (tmp_path / "c").exists(), "nothing written"
    p = run_cli("sweep", str(scenarios / "fig1_collision.toml"), "--check", "--json", "--out", str(tmp_path / "s"))
    assert p.returncode == 0, p.stderr
    obj = json.loads(p.stdout)
    assert obj["study"] == "collision" and len(obj["points"]) > 1 and all({"name", "values"} == set(q) for q in obj["points"])
    p = run_cli("reproduce", "fig1", "--check", "--json", "--out", str(tmp_path / "r"))
    assert p.returncode == 0, p.stderr
    obj = json.loads(p.stdout)
    assert obj["figures"]["fig1"]["study"] == "collision" and obj["figures"]["fig1"]["runs"] == len(json.loads(
        run_cli("sweep", str(scenarios / "fig1_collision.toml"), "--check", "--json").stdout)["points"])


def test_the_time_step_the_refusal_names_passes_every_check_and_a_warning_is_printed_once(tmp_path):
    import re

    p = run_cli("collide", "--dt", "1e-3", "--check")
    assert p.returncode == 2 and "--dt" in p.stderr, p.stderr
    bound = re.search(r"`--dt` <= ([0-9.e+-]+) s", p.stderr).group(1)
    p = run_cli("collide", "--dt", bound, "--check")
    assert p.returncode == 0, p.stderr
    p = run_cli("collide", "--quiet", "--out", str(tmp_path / "c"))
    assert p.returncode == 0, p.stderr
    warned = [line for line in p.stderr.splitlines() if line.startswith("warning:")]
    assert len(warned) == len(set(warned)) == 1 and "steps resolve alpha_f" in warned[0], p.stderr


def test_with_json_a_refused_input_still_prints_one_object_naming_the_error(tmp_path):
    p = run_cli("collide", "--dt", "1e-3", "--json", "--out", str(tmp_path / "c"))
    assert p.returncode == 2 and "Traceback" not in p.stderr
    obj = json.loads(p.stdout)
    assert obj["status"] == 2 and "`--dt` <=" in obj["error"] and obj["error"] in p.stderr


def test_with_json_clicks_own_refusals_also_print_one_object(tmp_path):
    """An option's type, a missing directory, an unknown option: click refuses them before the
    command runs, and with --json they still give one object (without it, stdout stays empty)."""
    for args in (["report", str(tmp_path / "missing"), "--json"], ["collide", "--dt", "abc", "--json"],
                 ["shear", "--no-such-flag", "--json"]):
        p = run_cli(*args)
        assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
        obj = json.loads(p.stdout)
        assert obj["status"] == 2 and obj["error"] in p.stderr, (args, obj, p.stderr)
    p = run_cli("report", str(tmp_path / "missing"))
    assert p.returncode == 2 and p.stdout == ""


def test_a_true_or_false_key_is_a_switch_with_its_negation_and_defaults_in_the_help_read_as_in_a_file():
    on = run_cli("shear", "--contact-network", "--check")
    off = run_cli("shear", "--no-contact-network", "--check")
    assert on.returncode == off.returncode == 0, on.stderr + off.stderr
    assert "contact_network = true" in on.stdout and "contact_network = false" in off.stdout
    text = " ".join(run_cli("shear", "--help").stdout.split())
    assert "--contact-network / --no-contact-network" in text and "(default false)" in text and "(default 6.895e+10)" in text


def test_every_command_is_there_whichever_module_starts_the_program():
    """`python -m powderdamp.cli` ran main() before the last commands were defined (sweep and
    reproduce were missing)."""
    names = {"sweep", "reproduce", "collide", "bench"}
    for module in ("powderdamp", "powderdamp.cli"):
        p = subprocess.run([sys.executable, "-m", module, "--help"], capture_output=True, text=True, timeout=60)
        assert p.returncode == 0, p.stderr
        listed = {line.split()[0] for line in p.stdout.split("Commands:")[1].splitlines() if line.startswith("  ") and line.split()}
        assert names <= listed, (module, listed)


def test_a_wall_at_rest_is_checked_against_the_rayleigh_time_only_not_a_traceback():
    """`shear --wall-speed 0` divided by the characteristic speed (ZeroDivisionError)."""
    p = run_cli("shear", "--wall-speed", "0", "--check", "--json")
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
    assert "Rayleigh time only" in p.stderr
    assert json.loads(p.stdout)["diagnostics"]["steps_per_contact"] is None


def test_the_rayleigh_time_checked_is_that_of_the_smallest_particle_drawn():
    """dt was checked against the mean radius's Rayleigh time: a uniform width of 0.95 draws
    spheres of 2 µm, whose Rayleigh time (2.2 ns) the paper's 2 ns does not resolve, and
    nothing said so."""
    p = run_cli("shear", "--width", "0.95", "--check", "--json")
    # Two of them meet for 19 ns at the wall speed (t_c ∝ R): 9.6 steps, refused (it was
    # judged for the mean radius, 173 steps).
    assert p.returncode == 2 and "Hertz contact time 1.93e-08 s of two spheres of radius 2e-06 m (the smallest in the cell)" in p.stderr, p.stderr
    p = run_cli("shear", "--width", "0.95", "--dt", "1.9e-9", "--check", "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)["diagnostics"]
    assert d["rayleigh_radius"] == pytest.approx(40e-6 * 0.05)
    assert "Rayleigh time 2.18e-09 s of the smallest particle (radius 2e-06 m)" in p.stderr
    assert d["travel_per_step_over_radius"] == pytest.approx(0.1 * 1.9e-9 / 2e-6)
    p = run_cli("shear", "--check", "--json")  # the default width 0.1: 36 µm, 0.05 of its Rayleigh time
    assert "exceeds" not in p.stderr and json.loads(p.stdout)["diagnostics"]["rayleigh_radius"] == pytest.approx(36e-6)


def test_sizes_a_run_cannot_use_are_refused_by_their_key_before_anything_is_built(tmp_path):
    """A wall of n_x = 1e8 sites took the machine's memory before the particle count was
    checked (1e10: a numpy MemoryError traceback); a seed of 2^64 was taken and then failed in
    HDF5 (a traceback, a run directory left); a Hamaker cut-off longer than the box passed
    `check` and was refused by the engine as `domain.hi[0]`; a duration of exactly 16 rows was
    refused by its rounding."""
    for study in ("shear", "piston"):
        p = run_cli(study, "--n-x", "10000000000", "--check", "--json")
        assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
        assert "`--n-x` gives a wall of 10000000000 × " in json.loads(p.stdout)["error"]
    p = run_cli("shear", "--seed", str(2**64), "--check", "--json")
    assert p.returncode == 2 and "`--seed` must be <= 9223372036854775807" in json.loads(p.stdout)["error"], p.stderr
    f = tmp_path / "range.toml"
    f.write_text('schema = 1\nstudy = "shear"\n[cell]\nn_x = 10\n[contact]\nhamaker_range = 1e-3\n')
    p = run_cli("check", str(f))
    assert p.returncode == 2 and "`cell.n_x` = 10" in p.stderr and "`contact.hamaker_range`) of 0.001 m: at least 23" in p.stderr, p.stderr
    f.write_text('schema = 1\nstudy = "shear"\n[cell]\nn_x = 10\n[contact]\nhamaker = "off"\nhamaker_range = 1e-3\n')
    assert run_cli("check", str(f)).returncode == 0, "without a Hamaker force its cut-off is no reach (as the engine takes it)"
    # 1.6e-5 s / 2e-9 s = 8000 steps: 16 rows of 500, as the run counts them.
    assert run_cli("shear", "--duration", "1.6e-5", "--check").returncode == 0
    assert "fewer than 16 rows" in run_cli("shear", "--duration", "1.59e-5", "--check").stderr


def test_the_pistons_settling_speed_is_checked_as_its_drive_is():
    """`motion.settle_speed` was never checked: at 100 m/s the run exited 0 with a residual of
    −194 times the disc's work."""
    p = run_cli("piston", "--settle-speed", "100", "--check", "--json")
    assert p.returncode == 2 and "`--settle-speed` gives a characteristic speed of 100 m/s" in json.loads(p.stdout)["error"], p.stderr
    assert run_cli("piston", "--settle-speed", "0.5", "--check").returncode == 0


def test_a_damping_ratio_the_step_does_not_resolve_is_refused_by_its_key():
    """ζ = 100 ran the shear cell to a 30 % residual and 1e6 threw a particle 43 m away, each
    stopped with advice to reduce dt that did not name the damping."""
    p = run_cli("shear", "--damping-ratio", "100", "--check", "--json")
    assert p.returncode == 2 and "`--damping-ratio` = 100 damps a contact faster than the step resolves" in json.loads(p.stdout)["error"]
    assert "at most 2.76 at `--dt` = 2e-09 s" in json.loads(p.stdout)["error"], p.stdout
    assert run_cli("shear", "--damping-ratio", "1", "--check").returncode == 0


def test_messages_name_what_to_change(tmp_path):
    """A lognormal width of 3 blamed `cell.gap` alone; a radius of 1e-300 m reached the engine
    as `radius[0]`; a file with a byte-order mark was "not valid TOML"; `report` of a folder
    that holds no run said "scenario file not found: DIR/scenario.toml"; a shear modulus
    inconsistent with E and ν passed unremarked."""
    p = run_cli("shear", "--distribution", "lognormal", "--width", "3", "--check")
    assert p.returncode == 2 and "lognormal `powder.width` = 3" in p.stderr, p.stderr
    p = run_cli("collide", "--radius", "1e-300", "--check")
    assert p.returncode == 2 and "`--radius` must be >= 1e-09" in p.stderr, p.stderr
    f = tmp_path / "bom.toml"
    f.write_bytes(b'\xef\xbb\xbfschema = 1\nstudy = "collision"\n')
    assert run_cli("check", str(f)).returncode == 0
    (tmp_path / "empty").mkdir()
    for command in ("report", "resume"):
        p = run_cli(command, str(tmp_path / "empty"))
        assert p.returncode == 2 and "is not a run directory: it holds no scenario.toml" in p.stderr, p.stderr
    p = run_cli("collide", "--shear", "1e10", "--check")
    assert p.returncode == 0 and "`--shear` = 1e+10 Pa is not E/(2(1 + ν)) = 2.592e+10 Pa" in p.stderr, p.stderr
    assert "isotropic" not in run_cli("collide", "--check").stderr


def test_more_rows_a_cycle_than_it_has_steps_are_refused_after_the_drives_checks():
    """`--bins-per-cycle 10000000` (714 286 steps a cycle) was capped at a row a step, silently."""
    p = run_cli("piston", "--bins-per-cycle", "10000000", "--check", "--json")
    assert p.returncode == 2 and "`--bins-per-cycle` = 10000000 rows is more than the 7.143e+05 steps" in json.loads(p.stdout)["error"]
    p = run_cli("piston", "--frequency", "1e8", "--check")  # a drive too fast is named as such first
    assert p.returncode == 2 and "`--frequency` × `--amplitude`" in p.stderr, p.stderr


def test_snapshot_points_to_a_collisions_speeds_and_names_a_file_in_the_way(tmp_path):
    out = tmp_path / "speeds"
    assert run_cli("collide", "--velocities", "0.5,1.0", "--gamma-r", "0.32", "--out", str(out)).returncode == 0
    p = run_cli("snapshot", str(out))
    assert p.returncode == 2 and f"its frames are by speed: draw one of {out / 'V0.5'}, {out / 'V1'}" in p.stderr, p.stderr
    (tmp_path / "afile").write_text("")
    p = run_cli("snapshot", str(out / "V0.5"), "--out", str(tmp_path / "afile" / "x.png"))
    assert p.returncode == 2 and "afile is a file, not a directory" in p.stderr, p.stderr
    assert run_cli("snapshot", str(out / "V0.5")).returncode == 0


def test_the_wrote_line_lists_what_the_run_directory_holds(tmp_path):
    """It was a list kept beside the writers, and left out diagnostics.json and the trajectory files."""
    p = run_cli("collide", "--trajectory-every", "100", "--out", str(tmp_path / "c"))
    assert p.returncode == 0, p.stderr
    line = p.stdout.strip().splitlines()[-1]
    held = sorted(f"{q.name}/" if q.is_dir() else q.name for q in (tmp_path / "c").iterdir() if not q.name.startswith("."))
    assert line == f"wrote {tmp_path / 'c'}/ ({', '.join(held)})"
    assert {"diagnostics.json", "trajectory.pvd", "frames/"} <= set(held)
