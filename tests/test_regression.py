"""Optimisations change no result: a 2 000-step run of the reference shear cell (both benchmark
models, 1 and 2 threads) reproduces the stored observables to the last bit.

The stored values are updated only with a written reason (docs/performance.md, "Regression
baseline"): `python tests/regression_case.py > tests/data/regression_2000.json`.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from powderdamp import _core
from regression_case import mixed_observables, observables

STORED = json.loads((Path(__file__).parent / "data" / "regression_2000.json").read_text())


@pytest.mark.parametrize("model", sorted(STORED))
@pytest.mark.parametrize("threads", [1, 2])
def test_reference_run_reproduces_the_stored_observables_bit_for_bit(model, threads):
    now = observables(model, threads)
    diff = {k: (STORED[model][k], now[k]) for k in STORED[model] if STORED[model][k] != now[k]}
    assert not diff, f"{model} on {threads} threads differs in {sorted(diff)}: {diff}"


def on_the_baseline_copy(script: str, *args: str) -> dict:
    """The JSON object `script` prints, run with `POWDERDAMP_BASELINE=1` (and tests/ on the path),
    with the step's copy it ran checked to be the baseline."""
    here = Path(__file__).parent
    env = {**os.environ, "POWDERDAMP_BASELINE": "1", "PYTHONPATH": os.pathsep.join([str(here), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, "-c", script, *args], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    now = json.loads(done.stdout)
    assert now.pop("code") == "baseline"
    return now


def test_the_baseline_copy_of_the_step_reproduces_them_too():
    """The step's hot loops run in an x86-64-v3 copy where the processor has it (engine module
    `isa`); `POWDERDAMP_BASELINE=1` forces the baseline copy, which must give the same bits."""
    script = (
        "import json, sys; from powderdamp import _core; from regression_case import observables; "
        "print(json.dumps({'code': _core.step_code(), **{m: observables(m, 2) for m in sys.argv[1:]}}))"
    )
    now = on_the_baseline_copy(script, *sorted(STORED))
    for model in STORED:
        diff = sorted(k for k in STORED[model] if STORED[model][k] != now[model][k])
        assert not diff, f"{model}, baseline copy, differs in {diff}"


@pytest.mark.skipif(_core.step_code() == "baseline", reason="the contact lanes need the x86-64-v3 copy")
def test_pairs_the_lanes_decline_take_the_scalar_laws():
    """Where the model takes the contact lanes, pairs without friction or without adhesion on
    approach keep the scalar laws (`contact::lanes::constants_take_lanes`): a run mixing them
    with pairs the lanes take gives the baseline copy's bits (which has no lanes)."""
    wide = mixed_observables()
    assert wide["declined"] >= 50 and wide["taken"] >= 5, wide
    script = (
        "import json; from powderdamp import _core; from regression_case import mixed_observables; "
        "print(json.dumps({'code': _core.step_code(), **mixed_observables()}))"
    )
    baseline = on_the_baseline_copy(script)
    diff = sorted(k for k in wide if wide[k] != baseline[k])
    assert not diff, f"the declined pairs differ from the scalar laws in {diff}"
