import pytest


@pytest.fixture
def tmp_out(tmp_path):
    return tmp_path / "out"
