"""Every code example in the README and docs/ runs as written.

Python blocks (```python) are executed. Command lines in other blocks that call
`powderdamp`: `collide` and `schema` run as written; the longer studies (shear, piston, run)
run with `--check` added, which validates every option and file as written without the
minutes of simulation (`make run` and `make validate` run those for real). Command lines that
run a benchmark script (`.venv/bin/python bench/NAME.py ...`, minutes to hours each) have their
options parsed by that script's own parser, so a renamed or removed option fails here. `make`
lines are the CI's own commands.
"""

import importlib.util
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^[ \t]*```(\w*)\n(.*?)^[ \t]*```", re.S | re.M)


def blocks(kind):
    for path in DOCS:
        for lang, body in FENCE.findall(path.read_text()):
            if (lang == "python") == (kind == "python"):
                yield path.name, lang, body


def commands(prefixes=(".venv/bin/powderdamp", "powderdamp")):
    for name, lang, body in blocks("shell"):
        if lang not in ("", "sh", "bash", "console"):
            continue
        for line in body.splitlines():
            line = line.split("#", 1)[0].strip()
            if line.startswith(prefixes):
                yield pytest.param(line, id=f"{name}: {line[:60]}")


@pytest.mark.parametrize("code", [pytest.param(b, id=f"{n}#{i}") for i, (n, _, b) in enumerate(blocks("python"))])
def test_python_example_runs(code, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "<example>", "exec"), {})


@pytest.mark.parametrize("line", list(commands()))
def test_command_example_runs(line, tmp_path):
    args = shlex.split(line)[1:]
    if args[0] not in ("collide", "schema"):
        args.append("--check")
    if args[0] == "collide" and "--out" not in args:
        args += ["--out", "placeholder"]
    if "--out" in args:
        args[args.index("--out") + 1] = str(tmp_path / "out")
    r = subprocess.run([sys.executable, "-m", "powderdamp", *args], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("line", list(commands((".venv/bin/python bench/",))))
def test_bench_script_example_parses(line):
    script, *args = shlex.split(line)[1:]
    spec = importlib.util.spec_from_file_location(Path(script).stem, ROOT / script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if hasattr(module, "parser"):
        module.parser().parse_args(args)  # exits (a failure here) on an option it does not know
    else:
        assert not args, f"{script} takes no options"
