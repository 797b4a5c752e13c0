"""The bad-input corpus (tests/inputs/bad/): every bad scenario file and command line gives exit
status 2 and one readable message naming the key or flag as the user wrote it, no traceback,
and nothing written.

A file's first line is ``# expect: <fragment of the message>``; ``commands.txt`` holds one
command line per line, ``ARGS ## <fragment>``. Files are checked with ``powderdamp run FILE
--check`` (validation and the checks before a run, nothing simulated).
"""

import subprocess
import sys
from pathlib import Path

import pytest

BAD = Path(__file__).resolve().parent / "inputs" / "bad"


def cli(args, cwd):
    return subprocess.run([sys.executable, "-m", "powderdamp", *args], capture_output=True, text=True, timeout=300, cwd=cwd)


def files():
    for f in sorted(BAD.glob("*.toml")):
        first = f.read_text().splitlines()[0]
        assert first.startswith("# expect: "), f
        yield pytest.param(f, first.removeprefix("# expect: "), id=f.stem)


def commands():
    for line in (BAD / "commands.txt").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            args, expect = line.split("##")
            yield pytest.param(args.split(), expect.strip(), id=args.strip())


def test_the_corpus_holds_at_least_forty_bad_inputs():
    assert len(list(files())) + len(list(commands())) >= 40


def _assert_refused(r, expect, tmp_path):
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr
    assert expect in r.stderr, r.stderr
    errors = [line for line in r.stderr.splitlines() if line.startswith("Error")]
    assert len(errors) == 1, r.stderr
    assert not any(tmp_path.iterdir()), "nothing is written for a refused input"


@pytest.mark.parametrize("path, expect", list(files()))
def test_bad_scenario_file_is_refused_naming_the_key(path, expect, tmp_path):
    _assert_refused(cli(["run", str(path), "--check", "--out", str(tmp_path / "out")], tmp_path), expect, tmp_path)


@pytest.mark.parametrize("args, expect", list(commands()))
def test_bad_command_line_is_refused_naming_the_flag(args, expect, tmp_path):
    own_out = args[0] in ("collide", "shear", "piston") and "--out" not in args
    _assert_refused(cli([*args, "--out", str(tmp_path / "out")] if own_out else args, tmp_path), expect, tmp_path)
