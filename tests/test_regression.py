"""Optimisations change no result: a 2 000-step run of the reference shear cell (both benchmark
models, 1 and 2 threads) reproduces the stored observables to the last bit.

The stored values are updated only with a written reason (docs/performance.md, "Regression
baseline"): `python tests/regression_case.py > tests/data/regression_2000.json`.
"""

import json
from pathlib import Path

import pytest

from regression_case import observables

STORED = json.loads((Path(__file__).parent / "data" / "regression_2000.json").read_text())


@pytest.mark.parametrize("model", sorted(STORED))
@pytest.mark.parametrize("threads", [1, 2])
def test_reference_run_reproduces_the_stored_observables_bit_for_bit(model, threads):
    now = observables(model, threads)
    diff = {k: (STORED[model][k], now[k]) for k in STORED[model] if STORED[model][k] != now[k]}
    assert not diff, f"{model} on {threads} threads differs in {sorted(diff)}: {diff}"
