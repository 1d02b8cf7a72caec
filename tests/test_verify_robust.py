"""verify on correct devices and singular workspaces (issue 16, points 4 and 5).

A correct device must pass (the numeric skew check's tolerance is scale-aware), the exit code and the
headline follow the report's lines, and a workspace holding a singular configuration is a ``[FAIL]``
line naming it (verify) or a clear error (generate), never a numpy traceback.
"""

import dataclasses
import os
import re
import subprocess
import sys

import numpy as np
import pytest

import hapticgen
from hapticgen.errors import HapticgenError, SingularWorkspaceError
from hapticgen.model.workspace import find_singularities, workspace_samples
from hapticgen.properties import SKEW_TOL, skew_numeric

ARM_2R = """\
name: arm2r
description: textbook 2R arm in joint space, no workspace declared
gravity: [0, 0, -9.81]
dh:
  - {joint: q1, type: revolute, a: 0.3, alpha: 0, d: 0, theta: 0, link: link1,
     mass: 1.0, com: [-0.15, 0, 0], inertia: [0.0005, 0, 0, 0.0077, 0, 0.0077]}
  - {joint: q2, type: revolute, a: 0.25, alpha: 0, d: 0, theta: 0, link: link2,
     mass: 0.8, com: [-0.125, 0, 0], inertia: [0.0004, 0, 0, 0.0044, 0, 0.0044]}
"""

PLANAR2R = open(os.path.join(hapticgen.__path__[0], "devices", "planar2r.yaml")).read()
WS_LINE = "workspace: {q1: [-1.5, 1.5], q2: [0.4, 2.6]}\n"


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "hapticgen.cli", *args], capture_output=True, text=True,
                          env=dict(os.environ))


@pytest.fixture(scope="module")
def devices(tmp_path_factory):
    d = tmp_path_factory.mktemp("devices")
    assert WS_LINE in PLANAR2R
    files = {"arm": ARM_2R, "nows": PLANAR2R.replace(WS_LINE, ""),
             "stretched": PLANAR2R.replace(WS_LINE, "workspace: {q1: [-1.5, 1.5], q2: [-0.5, 0.5]}\n")}
    out = {}
    for name, text in files.items():
        (d / f"{name}.yaml").write_text(text)
        out[name] = str(d / f"{name}.yaml")
    return out


def _report_lines(stdout):
    return [ln for ln in stdout.splitlines() if ln.startswith("  [")]


def test_joint_space_2r_without_workspace_passes(devices):
    out = run_cli("verify", devices["arm"])
    assert out.returncode == 0, out.stdout + out.stderr
    assert "result: all properties hold" in out.stdout
    assert not [ln for ln in _report_lines(out.stdout) if "[FAIL]" in ln]


def test_skew_check_at_the_stretched_corner(devices):
    """At q = (pi, pi) dM/dt and C vanish to rounding: the check passes, relative to |M| |qd|."""
    f = hapticgen.derive(devices["arm"]).joint.numeric()
    rng = np.random.default_rng(0)
    for q in ([np.pi, np.pi], [-np.pi, np.pi], [0.3, 0.0], [0.3, 1.0]):
        for _ in range(5):
            assert skew_numeric(f.M, f.C, np.array(q), rng.normal(size=2), rng) < SKEW_TOL * 1e-3


def test_skew_check_still_fails_a_wrong_model(devices):
    """The tolerance did not make the check unable to fail: perturbed Coriolis matrices are caught."""
    f = hapticgen.derive(devices["arm"]).joint.numeric()
    rng = np.random.default_rng(1)

    def scaled(q, v):                                        # a 1 % error in C
        return 1.01 * f.C(q, v)

    def shifted(q, v):                                       # an error where C itself vanishes
        return f.C(q, v) + 1e-3 * np.linalg.norm(f.M(q)) * np.linalg.norm(v) * np.eye(2)

    worst_scaled = max(skew_numeric(f.M, scaled, np.array([0.3, q2]), rng.normal(size=2), rng, trials=8)
                       for q2 in (0.5, 1.0, 2.0))
    assert worst_scaled > 10 * SKEW_TOL
    for q in ([np.pi, np.pi], [0.3, 1.0]):
        assert skew_numeric(f.M, shifted, np.array(q), rng.normal(size=2), rng) > 10 * SKEW_TOL


def test_headline_and_exit_follow_the_lines(devices):
    rep = hapticgen.verify(hapticgen.derive(devices["arm"]), samples=100)
    assert rep.ok and "[FAIL]" not in rep.format()
    bad = dataclasses.replace(rep, skew_numeric=1e-3)
    text = bad.format()
    assert not bad.ok and "PROPERTY FAILURE" in text
    assert re.search(r"\[FAIL\] dM/dt - 2C skew-symmetric", text)
    # whenever the headline fails, some line fails
    for r in (rep, bad, dataclasses.replace(rep, symmetric=False)):
        lines = r.format().splitlines()
        assert r.ok == (not any("[FAIL]" in ln for ln in lines))
        assert r.ok == ("result: all properties hold" in lines[-1])


@pytest.mark.parametrize("case", ["nows", "stretched"])
def test_verify_names_singular_configurations(devices, case):
    out = run_cli("verify", devices[case])
    assert out.returncode == 1, out.stdout + out.stderr
    assert "Traceback" not in out.stderr and "Singular matrix" not in out.stdout + out.stderr
    fails = [ln for ln in _report_lines(out.stdout) if ln.startswith("  [FAIL] J (task Jacobian) singular at")]
    assert fails, out.stdout
    for ln in fails:                       # each names a configuration where the 2R arm is stretched or folded
        q1, q2 = map(float, re.search(r"\(q1 = ([-0-9.e+]+), q2 = ([-0-9.e+]+)\)", ln).groups())
        assert -np.pi - 1e-3 <= q1 <= np.pi + 1e-3 and abs(np.sin(q2)) < 1e-3, ln
    assert "result: PROPERTY FAILURE" in out.stdout


@pytest.mark.parametrize("case", ["nows", "stretched"])
def test_generate_gives_a_clear_error(devices, case, tmp_path):
    out = run_cli("generate", devices[case], "-o", str(tmp_path / "out"), "--no-certify")
    assert out.returncode != 0
    assert "Traceback" not in out.stderr and "Singular matrix" not in out.stderr
    assert "singular" in out.stderr and "J (task Jacobian)" in out.stderr
    assert "q2 = 0)" in out.stderr and "declare a `workspace:`" in out.stderr
    assert not (tmp_path / "out").exists()


def test_singularities_handled_once_in_the_sampling(devices):
    dyn = hapticgen.derive(devices["stretched"])
    f = dyn.joint.numeric()
    with pytest.raises(SingularWorkspaceError) as err:
        workspace_samples(dyn, f, np.random.default_rng(0), 50)
    assert isinstance(err.value, HapticgenError) and isinstance(err.value, ValueError)
    qs = workspace_samples(dyn, f, np.random.default_rng(0), 400, check=False)   # 20 x 20: no sample at q2 = 0
    found = find_singularities(dyn, f, qs)
    assert found and all(s.what == "J" and abs(s.q[1]) < 1e-9 for s in found)
    with pytest.raises(SingularWorkspaceError):
        hapticgen.generate(dyn)
    ok = hapticgen.derive("planar2r")
    assert find_singularities(ok, ok.joint.numeric(), workspace_samples(ok, ok.joint.numeric(),
                                                                          np.random.default_rng(0))) == []
