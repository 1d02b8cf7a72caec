"""The on-disk cache round-trips exactly; the CLI's verify and devices commands."""

import os
import subprocess
import sys

import hapticgen
from hapticgen import cache

BUILTINS = ["planar2r", "hapkit", "phantom3", "pantograph", "puma560"]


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


def run_cli(*args, env=None):
    return subprocess.run(
        [sys.executable, "-m", "hapticgen.cli", *args],
        capture_output=True,
        text=True,
        env={**os.environ, **(env or {})},
    )


def test_cli_devices_lists_the_library():
    out = run_cli("devices")
    assert out.returncode == 0
    for name in BUILTINS:
        assert name in out.stdout


def test_cli_verify_passes_and_reports(tmp_path):
    out = run_cli("verify", "planar2r", "--samples", "200")
    assert out.returncode == 0, out.stderr
    for text in ["M symmetric", "m1 =", "skew-symmetric: exact", "eta =", "task Jacobian", "all properties hold"]:
        assert text in out.stdout


def test_cli_verify_exits_nonzero_on_failure(tmp_path):
    spec = open(hapticgen.__path__[0] + "/devices/phantom3.yaml").read()
    (tmp_path / "p.yaml").write_text(
        spec.replace("q2: [-0.4, 0.6], q3: [-0.2, 0.8]", "q2: [-0.5, 0.5], q3: [-0.6, 0.6]")
    )
    out = run_cli("verify", str(tmp_path / "p.yaml"), "--samples", "300")
    assert out.returncode == 1
    assert "PROPERTY FAILURE" in out.stdout


def test_cli_bad_device_is_one_clear_error(tmp_path):
    (tmp_path / "bad.urdf").write_text(
        '<robot name="r"><link name="a"/><joint name="j" type="ball">'
        '<parent link="a"/><child link="b"/></joint></robot>'
    )
    out = run_cli("verify", str(tmp_path / "bad.urdf"))
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    assert "bad.urdf" in out.stderr and "unknown joint type 'ball'" in out.stderr
