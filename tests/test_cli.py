"""The command line: devices, verify (passing, failing, bad input) and generate."""

import os
import subprocess
import sys

import hapticgen

BUILTINS = ["planar2r", "hapkit", "phantom3", "pantograph", "puma560"]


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


def test_cli_generate_and_bad_input(tmp_path):
    env = dict(os.environ)
    out = tmp_path / "gen"
    res = subprocess.run([sys.executable, "-m", "hapticgen.cli", "generate", "planar2r", "-o", str(out), "--compile"],
                         capture_output=True, text=True, env=env)
    assert res.returncode == 0, res.stderr
    assert "operations" in res.stdout and (out / "planar2r.h").exists() and (out / "CMakeLists.txt").exists()
    bad = tmp_path / "bad"
    res = subprocess.run([sys.executable, "-m", "hapticgen.cli", "generate", "planar2r", "-o", str(bad),
                          "--prefix", "not-an-identifier"], capture_output=True, text=True, env=env)
    assert res.returncode == 2 and "prefix must be a C identifier" in res.stderr
    assert not bad.exists()
