"""The delta's legs in closed form (hapticgen/model/legs.py, hapticgen/codegen/runtime/hg_legs.h; issue 18, item 6:
"closed-form leg solutions instead of a 9 x 9 Newton solve").

The recognizer is checked on the device files (fast); the generated step against the same controller generated
with every loop solved by Newton's method (``closed_form=False``, the path that was there before, itself checked
against Pinocchio and the Falcon's closed form in tests/test_delta.py), and the generated kinematics against
Stamper's closed form written out in tests/test_delta.py (independent of the device file and of hapticgen)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
import yaml

from hapticgen.device import load_device
from hapticgen.model.kinematics import derive_kinematics
from hapticgen.model.legs import platform_translation, spatial_legs

pytest.importorskip("pinocchio")   # test_delta's module imports it
from test_delta import DELTA3_FILE, PHI, closed_form_leg, random_platform  # noqa: E402


def _legs(device):
    kin = derive_kinematics(load_device(device))
    legs = spatial_legs(kin)
    return kin, legs, platform_translation(kin, legs) if legs else None


def _torque_gap(a, b, hips0: np.ndarray, n: int) -> tuple:
    """Both controllers along the same n samples of a sine motion of the hips about hips0 (with a hand force):
    ``(largest |tau_a - tau_b|, largest |tau_b|)``; every step must return 0."""
    worst, peak = 0.0, 0.0
    for k in range(n):
        t = k / 2048.0
        q = hips0 + 0.1 * np.sin(2 * np.pi * t + np.arange(3))
        qd = 0.2 * np.pi * np.cos(2 * np.pi * t + np.arange(3))
        fh = 0.5 * np.sin(4 * np.pi * t + np.arange(3))
        (ra, ta), (rb, tb) = a.step(q, qd, fh), b.step(q, qd, fh)
        assert ra == rb == 0, k
        worst, peak = max(worst, float(np.max(np.abs(ta - tb)))), max(peak, float(np.max(np.abs(tb))))
    return worst, peak


def test_the_delta_legs_are_recognized_exactly():
    """Three legs, each the file's hip, knee pair and rod: the knee circle's radius is the thigh (0.06 m) and the
    rod's sphere radius the one-rod parallelogram (0.125 m), exactly; the platform map is the identity plus the
    legs' attachment points."""
    kin, legs, platform = _legs("delta3")
    assert [(lg.loop, str(lg.hip), str(lg.knee_b), str(lg.knee_c)) for lg in legs] == \
        [(f"leg{i}", f"hip{i}", f"kb{i}", f"kc{i}") for i in range(3)]
    for lg in legs:
        assert sp.Rational(str(lg.arm2.as_expr())) == sp.Rational(6, 100) ** 2
        assert sp.Rational(str(lg.rod2.as_expr())) == sp.Rational(125, 1000) ** 2
    assert platform is not None
    B = [[float(b.as_expr()) if b != 0 else 0.0 for b in row] for row in platform.B]
    assert B == np.eye(3).tolist()
    for phi, c in zip(PHI, platform.offsets):   # Rz(phi) (c, f, 0) of the published geometry
        want = [0.014 * np.cos(phi) + 0.025 * np.sin(phi), 0.014 * np.sin(phi) - 0.025 * np.cos(phi), 0.0]
        assert [float(v.as_expr()) if v != 0 else 0.0 for v in c] == pytest.approx(want, abs=1e-15)


@pytest.mark.parametrize("device", ["pantograph", "planar2r", "phantom_premium", "puma560"])
def test_devices_without_delta_legs_have_none(device):
    assert _legs(device)[1] == ()


def test_knee_axes_that_do_not_meet_are_not_a_leg(tmp_path):
    """Moving one leg's second knee joint off the first knee axis (5 mm along the thigh's w axis) makes the knee
    point depend on the first knee angle: no closed form for that leg, so none for the device (Newton's method)."""
    data = yaml.safe_load(DELTA3_FILE.read_text())
    for j in data["joints"]:
        if j["name"] == "kc1":
            j["xyz"] = [0, 0, 0.005]
    path = tmp_path / "delta_offset.yaml"
    path.write_text(yaml.safe_dump(data))
    assert _legs(str(path))[1] == ()


def test_the_report_says_why_delta_legs_stay_with_newton(tmp_path):
    """Motors that are not the three hips (here two hips and the platform's pz): the legs are recognized but the
    motors' forward kinematics is not a trilateration, so the step stays with Newton's method, and ``generate``'s
    ``loops`` line says why; the built-in says closed form."""
    from hapticgen.codegen.context import loop_solver

    kin, legs, platform = _legs("delta3")
    assert loop_solver(kin, (), legs) == "closed form (delta legs)"
    path = tmp_path / "delta_pz.yaml"
    path.write_text(DELTA3_FILE.read_text().replace("name: delta3", "name: delta_pz")
                    .replace("actuated: [hip0, hip1, hip2]", "actuated: [hip0, hip1, pz]"))
    kin, legs, platform = _legs(str(path))
    assert len(legs) == 3 and platform is None
    assert "not a trilateration" in loop_solver(kin, (), ())
    assert loop_solver(kin, (), (), closed_form=False) == "Newton's method, warm-started"


@pytest.mark.slow
def test_generated_closed_form_matches_the_newton_path(built, rng):
    """The same controller with the legs in closed form and with Newton's method on every loop: the step's hip
    torques along a motion (with adaptation and the VE running) agree to 1e-9 of their peak (Newton stops at a
    residual of 1e-14 m; measured 1.4e-11), and both fault alike out of reach and on NaN."""
    a, _ = built("delta3")
    b, _ = built("delta3", closed_form=False)
    assert a.ctx["legs"] and not b.ctx["legs"] and "qfk" not in [f["name"] for f in a.ctx["state"]]
    q0 = np.array(a.ctx["start"], dtype=float)
    hips0 = np.array([closed_form_leg(q0, phi)[0] for phi in PHI])
    worst, peak = _torque_gap(a, b, hips0, 600)
    assert peak > 1e-3 and worst <= 1e-9 * peak
    for q in (np.array([1.4, 1.4, 1.4]), np.array([np.nan, 0.2, 0.2]), np.array([-1.2, 0.25, 0.25])):
        assert a.step(q, np.zeros(3), np.zeros(3))[0] == b.step(q, np.zeros(3), np.zeros(3))[0] != 0, q


@pytest.mark.slow
def test_generated_kinematics_is_stampers_closed_form(built, rng):
    """At platform positions in the workspace box: the hips of ``delta3_motors`` are Stamper's theta1 to 1e-12 rad
    and its J_a their central differences; the step, given those hips, puts the platform (its state's x) there."""
    c, _ = built("delta3")
    for p in random_platform(rng, 30):
        rc, qa, _, Ja = c.motors(p, np.zeros(3))
        hips = np.array([closed_form_leg(p, phi)[0] for phi in PHI])
        assert rc == 0 and np.max(np.abs(qa - hips)) < 1e-12
        fd = np.column_stack([(np.array([closed_form_leg(p + e, phi)[0] for phi in PHI])
                               - np.array([closed_form_leg(p - e, phi)[0] for phi in PHI])) / 2e-6
                              for e in np.eye(3) * 1e-6])
        assert np.max(np.abs(Ja - fd)) < 1e-6 * np.max(np.abs(fd))
        c.init()
        assert c.step(hips, np.zeros(3), np.zeros(3))[0] == 0
        assert np.max(np.abs(np.array(c.state.x) - p)) < 1e-13


@pytest.mark.slow
def test_a_platform_on_oblique_axes_goes_through_b_inverse(tmp_path):
    """The platform's third prismatic axis tilted to (0, 0.6, 0.8): the task is no longer the coordinates (J = B,
    the law keeps J as an input), the platform map is P_l = B x + c_l with B != I, and the forward kinematics
    ends with B^-1 (1, -0.75, 1.25 in its last column); the step matches the Newton path (measured 1.6e-12)."""
    import hapticgen
    from hapticgen.build import build
    from hapticgen.pipeline import generate

    text = DELTA3_FILE.read_text().replace("name: delta3", "name: delta_tilt")
    text = text.replace("child: platform, xyz: [0, 0, 0], axis: [0, 0, 1]}",
                        "child: platform, xyz: [0, 0, 0], axis: [0, 0.6, 0.8]}")
    text = text.replace("assembly: {px: 0.0, py: 0.0, pz: 0.11,", "assembly: {px: 0.0, py: -0.0825, pz: 0.1375,")
    assert "axis: [0, 0.6, 0.8]" in text and "pz: 0.1375" in text
    path = tmp_path / "delta_tilt.yaml"
    path.write_text(text)
    dyn = hapticgen.derive(str(path), progress=False)
    (fa, ca, _), (fb, cb, _) = generate(dyn), generate(dyn, closed_form=False)
    assert ca["legs"]["forward"] and ca["has_task"] and not cb["legs"]
    binv = np.array([float(v) for v in ca["legs"]["forward"]["binv"]]).reshape(3, 3)
    np.testing.assert_allclose(binv, [[1, 0, 0], [0, 1, -0.75], [0, 0, 1.25]], atol=1e-15)
    a, b = build(fa, ca), build(fb, cb)
    for c in (a, b):
        c.default_params()
        assert c.init() == 0
    rc, hips0, _, _ = a.motors(np.array(ca["start"], dtype=float), np.zeros(3))
    assert rc == 0
    worst, peak = _torque_gap(a, b, hips0, 400)
    assert peak > 1e-3 and worst <= 1e-9 * peak
