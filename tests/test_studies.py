"""Studies as plug-ins: the registry, typed options, generated command lines and docs."""

import json
import subprocess
import sys
import typing
from pathlib import Path

import pytest

from powderdamp import ParameterError, schema_doc, studies
from powderdamp.cli_options import flags
from powderdamp.config import CHOICES, ContactModel
from powderdamp.scenario import from_dict, load

ROOT = Path(__file__).resolve().parents[1]


def cli(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "powderdamp", *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def test_every_study_is_registered_under_its_scenario_name():
    assert set(studies.STUDIES) == {"collision", "shear", "piston"}
    for name, study in studies.STUDIES.items():
        assert study.scenario().study == name
    with pytest.raises(ParameterError, match='"collision", "shear", "piston"'):
        studies.get("pistons")


@pytest.mark.parametrize("name", ["collision", "shear", "piston"])
def test_every_scenario_key_has_a_flag_and_the_flag_reaches_it(name):
    study = studies.STUDIES[name]
    by_flag = flags(study)
    keys = {(sec, k) for sec, model in study.scenario.sections().items() for k in model.model_fields}
    assert set(by_flag.values()) == keys
    # Every contact-model slot is reachable from the command line of every study.
    assert {k for sec, k in by_flag.values() if sec == "contact"} == set(ContactModel.model_fields)


def test_choice_names_are_the_engines():
    assert CHOICES["hysteresis"] == ("switch", "pinned")
    for slot, names in CHOICES.items():
        assert typing.get_args(ContactModel.model_fields[slot].annotation) == names


def test_the_scenario_reference_in_the_docs_is_the_generated_one():
    text = (ROOT / "docs" / "scenarios.md").read_text()
    inside = text.split(schema_doc.BEGIN, 1)[1].split(schema_doc.END, 1)[0]
    assert inside.strip() == schema_doc.all_markdown().strip(), "run: .venv/bin/python -m powderdamp.schema_doc docs/scenarios.md"


def test_schema_command_lists_every_key_of_a_study():
    r = cli("schema", "piston")
    assert r.returncode == 0, r.stderr
    for key in ("opening", "disc-thickness", "natural_frequency", "gamma_a", "hamaker", "bins_per_cycle"):
        assert key in r.stdout


def test_every_scenario_file_in_the_repository_is_valid():
    from powderdamp import sweep

    files = sorted((ROOT / "scenarios").glob("*.toml"))
    assert len(files) >= 9
    seen = set()
    for f in files:
        if "[sweep" in f.read_text():  # a figure's sweep: its points, full and quick, are valid
            seen |= {sweep.load(f, quick=q).base.study for q in (False, True)}
        else:
            seen.add(load(f).study)
    assert seen == {"collision", "shear", "piston"}


@pytest.mark.parametrize(
    "data, message",
    [
        ({"schema": 1, "study": "shear", "cell": {"gapp": 1e-4}}, "did you mean `cell.gap`"),
        ({"schema": True, "study": "shear"}, "`schema` must be the integer 1"),
        ({"schema": 1.0, "study": "shear"}, "`schema` must be the integer 1"),
        ({"schema": 1, "study": "shear", "cell": {"n_x": 2.0}}, "`cell.n_x` must be an integer"),
        ({"schema": 1, "study": "shear", "cell": {"teeth": 11}}, "`cell.teeth`"),
        ({"schema": 1, "study": "collision", "collision": {"angle": 90}}, "`collision.angle` must be < 90"),
        ({"schema": 1, "study": "collision", "collision": {"velocities": []}}, "`collision.velocities`"),
        # Files are named by speed (V0.1/): the second speed's overwrote the first's.
        ({"schema": 1, "study": "collision", "collision": {"velocities": [0.1, 0.1000000001]}}, "and 0.1000000001 would write the same files"),
        ({"schema": 1, "study": "collision", "collision": {"velocities": [0.1, 0.1]}}, "would write the same files"),
        ({"schema": 1, "study": "collision", "cell": {}}, "unknown key `cell`"),
        # What was given, as TOML writes it (a table was not shown, a date as Python's repr).
        ({"schema": 1, "study": "shear", "cell": {"gap": {"a": 1}}}, "`cell.gap` must be a number, got {a = 1}"),
        ({"schema": 1, "study": "shear", "cell": {"gap": __import__("datetime").date(1979, 5, 27)}}, "got 1979-05-27 (a date or time"),
        ({"schema": 1, "study": "piston", "disc": {"opening": 1.0}}, "`disc.opening`"),
        ({"schema": 1, "study": "piston", "cell": {"height": 2e-4}}, "`cell.height`"),
        ({"schema": 1, "study": "piston", "motion": {"drive": "kicked"}}, "`motion.drive` must be one of"),
        ({"schema": 1, "study": "shear", "contact": {"normal": "hertz", "separation": "pull_off_force"}}, "`contact.separation`"),
        ({"schema": 1, "study": "shear", "material": {"young": float("inf")}}, "`material.young` must be a finite number"),
    ],
)
def test_bad_scenarios_are_refused_naming_the_key_as_written(data, message):
    with pytest.raises(ParameterError, match=message.replace("(", r"\(").replace(".", r"\.")):
        from_dict(data)


def test_command_line_errors_name_the_flag(tmp_path):
    r = cli("piston", "--opening", "1", "--out", str(tmp_path))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "disc.opening" in r.stderr or "--opening" in r.stderr
    r = cli("shear", "--normal", "hertz", "--hysteresis", "pinned", "--check")
    assert r.returncode == 2 and "--hysteresis" in r.stderr


def test_collision_scenario_file_runs_through_the_registry(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text('schema = 1\nstudy = "collision"\n[collision]\nvelocity = 0.5\n[material]\ngamma_a = 0.0\ngamma_r = 0.0\n[contact]\nhamaker = "off"\n')
    r = cli("run", str(p), "--json", "--out", str(tmp_path / "out"))
    assert r.returncode == 0, r.stderr
    obj = json.loads(r.stdout)
    assert obj["velocity"] == 0.5 and abs(obj["restitution"] - 1.0) < 1e-3
    assert load(tmp_path / "out" / "scenario.toml") == load(p)
    for f in ("history.csv", "loop.png", "result.json"):
        assert (tmp_path / "out" / f).stat().st_size > 0


def test_check_validates_without_running(tmp_path):
    r = cli("run", str(ROOT / "scenarios" / "quick.toml"), "--check", "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    assert 'study = "shear"' in r.stdout and not (tmp_path / "o").exists()


def test_the_estimate_before_a_run_reads_in_the_unit_that_fits_it():
    """A run of seconds was announced as "run ~0.0 min"; the estimate now picks s, min or h."""
    from powderdamp.preflight import cost_line, duration_text

    assert [duration_text(x) for x in (0.04, 3.21, 42.0, 600.0, 36000.0)] == ["0.04 s", "3.2 s", "42 s", "10.0 min", "10.0 h"]
    line = cost_line({"free_particles": 2, "wall_particles": 0, "steps": 1000, "packing_seconds": 0.0, "run_seconds": 0.3})
    assert "run ~0.3 s here" in line


def test_json_output_has_no_minus_zero_and_no_non_finite_numbers():
    """An empty piston's energy of the first cycle read −0.0; NaN is not JSON."""
    import json as _json

    import numpy as np

    from powderdamp.outputs import to_json

    text = to_json({"e": -0.0, "n": np.float64(-0.0), "bad": float("nan"), "list": [np.inf, -2.5]})
    assert "-0.0" not in text and _json.loads(text) == {"e": 0.0, "n": 0.0, "bad": None, "list": [None, -2.5]}
