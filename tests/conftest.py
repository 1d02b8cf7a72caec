import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))


@pytest.fixture(scope="session", autouse=True)
def _isolated_cache(tmp_path_factory):
    """Every test session derives into its own cache directory."""
    os.environ["HAPTICGEN_CACHE_DIR"] = str(tmp_path_factory.mktemp("hapticgen-cache"))
    yield


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


_DYN = {}


@pytest.fixture(scope="session")
def derived():
    """Derive a built-in device once per session: derived(name) -> Dynamics."""
    import hapticgen

    def get(name):
        if name not in _DYN:
            _DYN[name] = hapticgen.derive(name)
        return _DYN[name]

    return get
