"""Fuzzing of the scenario loader (hypothesis): any data, however malformed, gives a valid
scenario or a ParameterError, never another exception."""

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from powderdamp import ParameterError, studies
from powderdamp.scenario import from_dict

KEYS = sorted({k for s in studies.STUDIES.values() for m in s.scenario.sections().values() for k in m.model_fields})
SECTIONS = sorted({k for s in studies.STUDIES.values() for k in s.scenario.sections()})

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-10**20, max_value=10**20), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12), st.sampled_from(["jkr", "hertz", "switch", "pinned", "free", "prescribed", "uniform", "off"]),
    st.lists(st.floats(), max_size=3),
)
sections = st.dictionaries(st.one_of(st.sampled_from(KEYS), st.text(max_size=8)), scalars, max_size=6)
scenarios = st.fixed_dictionaries(
    {"schema": st.one_of(st.just(1), scalars), "study": st.one_of(st.sampled_from(sorted(studies.STUDIES)), scalars)},
    optional={k: st.one_of(sections, scalars) for k in SECTIONS},
)


@settings(max_examples=400, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios)
def test_the_loader_gives_a_scenario_or_a_parameter_error(data):
    try:
        s = from_dict(data)
    except ParameterError as e:
        assert str(e) and "\n" not in str(e).strip()
        return
    # A valid scenario is finite and round-trips through its TOML.
    for name in s.sections():
        for v in getattr(s, name).model_dump().values():
            if isinstance(v, float):
                assert math.isfinite(v)
    import tomllib

    assert from_dict(tomllib.loads(s.to_toml())) == s
