"""The on-disk cache round-trips exactly and is keyed by the device; importing hapticgen stays cheap."""

import subprocess
import sys

import hapticgen
from hapticgen import cache


def test_cache_round_trip_is_exact(tmp_path, monkeypatch):
    monkeypatch.setenv("HAPTICGEN_CACHE_DIR", str(tmp_path))
    for name in ["pantograph", "phantom3"]:
        fresh = hapticgen.derive(name, cache=False)
        cache.store_dynamics(fresh)
        loaded = cache.load_dynamics(fresh.device)
        assert loaded is not None and loaded.timings.get("cached")
        assert loaded.theta == fresh.theta and loaded.theta_nominal == fresh.theta_nominal
        pairs = [(loaded.M, fresh.M), (loaded.G, fresh.G), (loaded.F, fresh.F), (loaded.J, fresh.J),
                 (loaded.tree_M, fresh.tree_M), (loaded.tree_G, fresh.tree_G)]
        for a, b in pairs:
            assert a.power == b.power and a.terms == b.terms
        assert all(a.terms == b.terms for a, b in zip(loaded.dM, fresh.dM))
        assert all(a.terms == b.terms for a, b in zip(loaded.dJ, fresh.dJ))
        assert loaded.delta == fresh.delta


def test_cache_key_changes_with_the_device(tmp_path):
    a = hapticgen.load_device("planar2r")
    spec = open(hapticgen.__path__[0] + "/devices/planar2r.yaml").read().replace("mass: 0.8", "mass: 0.9")
    (tmp_path / "p.yaml").write_text(spec)
    b = hapticgen.load_device(tmp_path / "p.yaml")
    assert a.fingerprint() != b.fingerprint()
    assert a.fingerprint() == hapticgen.load_device("planar2r").fingerprint()


def test_import_is_cheap():
    """Importing hapticgen must not import sympy (derivation stays off import time)."""
    out = subprocess.run(
        [sys.executable, "-c", "import sys, hapticgen; print('sympy' in sys.modules)"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.stdout.strip() == "False"
