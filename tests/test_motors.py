"""Actuation separate from coordinates (issue 18, point 1): a closed chain derived in coordinates other than its
motors reads the motors and drives them.

The check is against an independent controller: the pantograph derived in its usual coordinates (q1, q3, its
motors) and the same pantograph derived in (q1, q2) with ``actuated: [q1, q3]`` are the same physical law in
two coordinate systems, so, fed the same motor angles and velocities, their generated steps must output the
same motor torques (with adaptation off; with it on, the two base-parameter sets adapt differently).  The
second also matches its own Python reference, and the simulator (motor-side encoders, torques through J_a^T)
and the stability certificate give the same numbers for both.
"""

import os

import numpy as np
import pytest
import yaml

import hapticgen
from hapticgen.build import build
from hapticgen.control.reference import ReferenceController, params_dict
from hapticgen.device import load_device
from hapticgen.errors import DeviceError
from hapticgen.model.motors import MotorMap
from hapticgen.pipeline import generate

SOURCE = yaml.safe_load(open(os.path.join(os.path.dirname(hapticgen.__file__), "devices", "pantograph.yaml"),
                             encoding="utf-8"))


def _write(tmp_path, name="panto_m", **changes):
    spec = {**SOURCE, "name": name, "coordinates": ["q1", "q2"], "actuated": ["q1", "q3"], **changes}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    path = _write(tmp_path_factory.mktemp("motors"))
    dm, d0 = hapticgen.derive(path), hapticgen.derive("pantograph")
    return dm, d0, path


def _motion(k, q0=(2.39, 0.75)):
    t = k / 2048.0
    w = 2 * np.pi * 1.5
    d = np.array([1.0, -0.7])
    fh = np.array([0.3 * np.sin(3 * t), -0.2])
    return np.asarray(q0) + 0.04 * np.sin(w * t) * d, 0.04 * w * np.cos(w * t) * d, fh


def test_the_format_keeps_coordinates_and_motors_apart(pair):
    dm, d0, path = pair
    dev = load_device(path)
    assert dev.independent == ("q1", "q2") and dev.motors == ("q1", "q3") and dev.actuated == ("q1", "q3")
    assert dev.dependent == ("q3", "q4")
    assert d0.device.motors == () and d0.device.actuated == d0.device.independent
    assert dev.fingerprint() != load_device(_write(path.parent, coordinates=["q1", "q3"])).fingerprint()


def test_motor_map_against_the_usual_coordinates(pair):
    """q(q_a) and J_a = d q_a / d q of the (q1, q2) derivation against the (q1, q3) one: there the motors are the
    coordinates, so q2(q1, q3) comes from its loop solver and J_a is the inverse of d (q1, q2) / d (q1, q3), taken
    by central differences."""
    dm, d0, _ = pair
    fm, f0 = dm.joint.numeric(), d0.joint.numeric()
    mm = MotorMap(dm, fm)
    for qa in ([2.39, 0.75], [2.2, 0.9], [2.5, 0.6]):
        qa = np.array(qa)
        q = mm.coordinates(qa)
        assert q == pytest.approx(f0.tree(qa)[[0, 1]], abs=1e-12)
        D = np.zeros((2, 2))
        for j in range(2):
            e = np.zeros(2)
            e[j] = 1e-6
            D[:, j] = (f0.tree(qa + e)[[0, 1]] - f0.tree(qa - e)[[0, 1]]) / 2e-6
        np.testing.assert_allclose(mm.Ja(q), np.linalg.inv(D), rtol=1e-7, atol=1e-8)


def test_generated_step_drives_the_motors_like_the_usual_derivation(pair):
    """Same motor inputs -> the same motor torques, over 400 samples of motion with a hand force, adaptation off;
    the torques stay below tau_max (the saturation would hide a difference)."""
    dm, d0, _ = pair
    (fm, cm), (f0, c0) = ((generate(d)[:2]) for d in (dm, d0))
    cm, c0 = build(fm, cm), build(f0, c0)
    for c in (cm, c0):
        c.params.Gamma[:] = [0.0] * len(c.params.Gamma)
        c.params.tau_max[:] = [50.0, 50.0]
        assert c.init() == 0
    worst, peak = 0.0, 0.0
    for k in range(400):
        qa, qda, fh = _motion(k)
        r0, t0 = c0.step(qa, qda, fh)
        rm, tm = cm.step(qa, qda, fh)
        assert r0 == 0 and rm == 0, k
        worst = max(worst, float(np.max(np.abs(tm - t0))))
        peak = max(peak, float(np.max(np.abs(t0))))
    assert 1e-3 < peak < 50.0
    assert worst <= 1e-10 * peak
    assert "motor q1" in fm["panto_m.h"] and "motor q3" in fm["panto_m.h"]   # the header says what it drives


def test_generated_step_matches_its_reference_with_adaptation(pair):
    dm, _, _ = pair
    files, ctx, par = generate(dm)
    c = build(files, ctx)
    assert c.init() == 0
    ref = ReferenceController(par, "admittance", params_dict(c))
    for k in range(300):
        qa, qda, fh = _motion(k)
        rc, tc = c.step(qa, qda, fh)
        rr, tr = ref.step(qa, qda, fh)
        assert rc == rr == 0
        np.testing.assert_allclose(tc, tr, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(c.get(c.state, "theta_hat"), ref.s["theta_hat"], rtol=1e-9, atol=1e-12)
    rc, qa, qda, Ja = c.motors([2.39, -1.56], [0.1, -0.2])       # the public map, at coordinates (q1, q2)
    assert rc == 0 and qa[0] == 2.39
    np.testing.assert_allclose(Ja, MotorMap(dm, dm.joint.numeric()).Ja([2.39, -1.56]), rtol=1e-12)
    np.testing.assert_allclose(qda, Ja @ [0.1, -0.2], rtol=1e-12)


def test_a_singular_actuation_faults(pair):
    dm, _, _ = pair
    files, ctx, _ = generate(dm)
    c = build(files, ctx)
    c.params.det_min = 1e9        # |det J_a| is never that large relative to its start value: every step faults
    assert c.init() == 0
    rc, tau = c.step(*_motion(0))
    assert rc == 3 and not np.any(tau)


@pytest.mark.slow
def test_simulation_and_certificate_agree_with_the_usual_derivation(pair):
    """The simulator reads the motors' encoders and applies J_a^T tau_a: the wall is held as by the usual
    pantograph (the same physical loop; the base parameters adapt differently, so within 2 %), and the
    certificate's linearization, through the motors' map, finds the same worst spectral radius."""
    from hapticgen.sim.certificate import certify
    from hapticgen.sim.experiments import run, simulator

    _, _, path = pair
    out = {}
    for dev in ("pantograph", str(path)):
        sim = simulator(dev)
        _, m = run("wall", sim)
        cert = certify(sim, hapticgen.derive(dev), n_points=3, n_hands=2, stiffnesses=(10000.0,), confirm=0)
        out[dev] = m, cert.worst.rho
    (m0, rho0), (mm, rhom) = out.values()
    assert m0["stable"] and mm["stable"] and mm["saturated_fraction"] == 0
    assert mm["penetration_steady"] == pytest.approx(m0["penetration_steady"], rel=0.02)
    assert rhom == pytest.approx(rho0, abs=1e-6)


@pytest.mark.parametrize("changes, message", [
    ({"loops": [], "assembly": {}}, "coordinates: only a closed chain"),
    ({"actuated": ["q1"]}, "1 actuated joint(s) for 2 coordinate(s)"),
    ({"actuated": ["q1", "q5"]}, "actuated: 'q5' is not a movable joint"),
    ({"actuated": ["q1", "q1"]}, "actuated: joint 'q1' is listed 2 times"),
    ({"coordinates": ["q1", "qq"]}, "coordinates: 'qq' is not a movable joint"),
    ({"actuated": None}, "with coordinates: declared, list the actuated joints"),
])
def test_bad_motor_declarations_are_reported(tmp_path, changes, message):
    spec = {k: v for k, v in changes.items() if v is not None}
    path = _write(tmp_path, **spec)
    if changes.get("actuated", 0) is None:
        data = yaml.safe_load(path.read_text())
        del data["actuated"]
        path.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(DeviceError, match=message.replace("(", r"\(").replace(")", r"\)")) as exc:
        load_device(path)
    assert str(path) in str(exc.value)
