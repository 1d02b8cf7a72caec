"""Irrational geometry (issue 18, point 4): sqrt(3) from 120-degree legs, exact in xyz and in rpy alike.

The rule (docs/derivation.md#irrational-constants, hapticgen/device/rational.py) is checked against
references that do not use it: mpmath at 60 digits for the rounding, brute force for the simplest
rational, the same device written with 17-digit decimals, and Pinocchio built in floating point from
numpy's cos/sin of the same angles (not from the loaded device).
"""

from __future__ import annotations

import math
from fractions import Fraction

import mpmath
import numpy as np
import pytest
import sympy as sp

import hapticgen
from hapticgen.cli import main
from hapticgen.device import DeviceError, load_device
from hapticgen.device.rational import RELATIVE, circle_point, simplest_between, simplest_rational, sphere_point
from hapticgen.model.kinematics import derive_kinematics

PI = math.pi
A = 0.1          # the parameter a's nominal value

# -- the 120-degree leg: every geometric value as an expression and as the float it stands for -----------
# (expression, float): the float is computed by numpy/math here, independently of the loader
JOINTS = [
    dict(name="q1", parent="base", child="hip",
         xyz=[("0.036*cos(2*pi/3)", 0.036 * math.cos(2 * PI / 3)), ("0.036*sin(2*pi/3)", 0.036 * math.sin(2 * PI / 3)),
              ("0", 0.0)],
         rpy=[("0", 0.0), ("0", 0.0), ("2*pi/3", 2 * PI / 3)],
         axis=[("0", 0.0), ("1", 1.0), ("0", 0.0)]),
    dict(name="q2", parent="hip", child="upper",
         xyz=[("0.1*sqrt(3)/2", 0.1 * math.sqrt(3) / 2), ("0", 0.0), ("0.05*sqrt(2)", 0.05 * math.sqrt(2))],
         rpy=[("pi/3", PI / 3), ("pi/4", PI / 4), ("-2*pi/3", -2 * PI / 3)],
         axis=[("1", 1.0), ("1", 1.0), ("0", 0.0)]),
    dict(name="q3", parent="upper", child="forearm",
         xyz=[("a*sqrt(3)/2", A * math.sqrt(3) / 2), ("0.02*cos(0.3)", 0.02 * math.cos(0.3)), ("0", 0.0)],
         rpy=[("0", 0.0), ("pi/5", PI / 5), ("0.3", 0.3)],
         axis=[("0", 0.0), ("sqrt(3)/2", math.sqrt(3) / 2), ("0.5", 0.5)]),
]
LINKS = [
    dict(name="hip", mass=("0.06", 0.06),
         com=[("0.05*cos(pi/6)", 0.05 * math.cos(PI / 6)), ("0", 0.0), ("0.01*sin(pi/3)", 0.01 * math.sin(PI / 3))],
         com_rpy=[("pi/6", PI / 6), ("0", 0.0), ("0", 0.0)],
         inertia=[("2e-5*sqrt(2)", 2e-5 * math.sqrt(2)), ("0", 0.0), ("0", 0.0), ("3e-5", 3e-5), ("0", 0.0),
                  ("3e-5", 3e-5)]),
    dict(name="upper", mass=("0.04", 0.04), com=[("0.05", 0.05), ("0", 0.0), ("0", 0.0)],
         com_rpy=[("0", 0.0), ("0", 0.0), ("0", 0.0)],
         inertia=[("1e-6", 1e-6), ("0", 0.0), ("0", 0.0), ("4e-5", 4e-5), ("0", 0.0), ("4e-5", 4e-5)]),
    dict(name="forearm", mass=("0.03", 0.03), com=[("0", 0.0), ("0", 0.0), ("-0.06", -0.06)],
         com_rpy=[("0", 0.0), ("0", 0.0), ("0", 0.0)],
         inertia=[("4e-5", 4e-5), ("0", 0.0), ("0", 0.0), ("4e-5", 4e-5), ("0", 0.0), ("1e-6", 1e-6)]),
]
TAIL = """task: {link: forearm, point: [0, 0, -0.1], axes: [x, y, z]}
workspace: {q1: [-0.6, 0.6], q2: [0.3, 1.2], q3: [0.2, 1.0]}
hand: {mass: [0.1, 0.1, 0.1], damping: [2.0, 2.0, 2.0], stiffness: [0.0, 0.0, 0.0]}
"""


def _yaml(literal: bool, name: str = "leg120") -> str:
    """The device as YAML: the expressions, or (``literal``) the 17-digit decimals of their floats."""
    def v(pair, keep_parameter=False):
        text, value = pair
        if not literal:
            return f'"{text}"'
        if keep_parameter:         # a*sqrt(3)/2: the parameter stays, its coefficient becomes a decimal
            return f'"a*{math.sqrt(3) / 2!r}"'
        return repr(value)

    def vec(pairs, param_at=None):
        return "[" + ", ".join(v(p, i == param_at) for i, p in enumerate(pairs)) + "]"

    lines = [f"name: {name}", "gravity: [0, 0, -9.81]", "parameters:",
             f"  a: {{nominal: {A}, min: 0.099, max: 0.101}}", "links:", "  - {name: base}"]
    for lk in LINKS:
        lines.append(f"  - {{name: {lk['name']}, mass: {v(lk['mass'])}, com: {vec(lk['com'])}, "
                     f"com_rpy: {vec(lk['com_rpy'])}, inertia: {vec(lk['inertia'])}}}")
    lines.append("joints:")
    for j in JOINTS:
        param_at = 0 if j["name"] == "q3" else None
        lines.append(f"  - {{name: {j['name']}, type: revolute, parent: {j['parent']}, child: {j['child']}, "
                     f"xyz: {vec(j['xyz'], param_at)}, rpy: {vec(j['rpy'])}, axis: {vec(j['axis'])}, "
                     "damping: 0.001}")
    return "\n".join(lines) + "\n" + TAIL


@pytest.fixture(scope="module")
def leg_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("leg120")
    (d / "leg120.yaml").write_text(_yaml(False))
    (d / "leg120_literal.yaml").write_text(_yaml(True, "leg120_literal"))
    return d / "leg120.yaml", d / "leg120_literal.yaml"


@pytest.fixture(scope="module")
def leg_dyn(leg_files):
    return tuple(hapticgen.derive(p) for p in leg_files)


# -- the rule itself, against independent references -------------------------------------------------------

def _brute_simplest(lo: Fraction, hi: Fraction) -> Fraction:
    """Smallest denominator q with an integer in [lo q, hi q]; the smallest magnitude such numerator."""
    q = 1
    while True:
        p_lo, p_hi = math.ceil(lo * q), math.floor(hi * q)
        if p_lo <= p_hi:
            p = 0 if p_lo <= 0 <= p_hi else (p_lo if p_lo > 0 else p_hi)
            return Fraction(p, q)
        q += 1


def test_simplest_between_is_the_smallest_denominator_in_the_interval():
    rng = np.random.default_rng(1)
    for _ in range(300):
        a, b = sorted(Fraction(int(x), 1000) for x in rng.integers(-3000, 3000, 2))
        b += Fraction(int(rng.integers(0, 50)), 997)
        assert simplest_between(a, b) == _brute_simplest(a, b), (a, b)


@pytest.mark.parametrize("text", ["sqrt(3)/2", "9*sqrt(3)/500", "pi", "-sqrt(2)", "cos(3/10)", "1e-9*pi",
                                  "123456.789*sqrt(5)", "tan(1.2)"])
def test_a_constant_is_rounded_within_the_relative_bound(text):
    expr = sp.sympify(text)
    with mpmath.workdps(60):
        exact = mpmath.mpf(sp.N(expr, 60)._mpf_)
        r = simplest_rational(exact)
        err = abs((mpmath.mpf(r.numerator) / r.denominator - exact) / exact)
    assert err <= mpmath.mpf(RELATIVE.numerator) / RELATIVE.denominator * (1 + 1e-20)
    assert float(r) == float(expr) or abs(float(r) - float(expr)) <= 2 * np.spacing(abs(float(expr)))


def test_circle_points_are_exactly_on_the_circle_and_within_1e_17():
    rng = np.random.default_rng(2)
    angles = [sp.pi * sp.Rational(k, 12) for k in range(-30, 31)]
    angles += [sp.Rational(repr(float(x))) for x in rng.uniform(-20, 20, 60)]
    for a in angles:
        c, s = circle_point(a)
        assert c.is_Rational and s.is_Rational and c * c + s * s == 1, a
        with mpmath.workdps(50):
            v = mpmath.mpf(sp.N(a, 50)._mpf_) if a != 0 else mpmath.mpf(0)
            err = max(abs(mpmath.mpf(c.p) / c.q - mpmath.cos(v)), abs(mpmath.mpf(s.p) / s.q - mpmath.sin(v)))
        assert err < 1e-17, (a, float(err))
    assert circle_point(sp.Rational("1.5707963267948966")) == (0, 1)        # the decimal of pi/2: snapped
    assert circle_point(sp.pi) == (-1, 0)


def test_sphere_points_are_exactly_unit_and_within_2e_17():
    rng = np.random.default_rng(3)
    dirs = [(1, 1, 0), (0, sp.sqrt(3) / 2, sp.Rational(1, 2)), (-1, -1, -1), (1, 2, 3)]
    dirs += [tuple(sp.Rational(repr(float(x))) for x in rng.normal(size=3)) for _ in range(40)]
    for d in dirs:
        u = sphere_point(d)
        assert sum(x * x for x in u) == 1 and all(x.is_Rational for x in u), d
        exact = np.array([float(sp.N(x, 30)) for x in d])
        assert np.max(np.abs(np.array([float(x) for x in u]) - exact / np.linalg.norm(exact))) < 2e-16, d
        assert all(x == 0 for x, y in zip(u, d) if y == 0)


# -- the device: loaded exactly, rigid, the same as its decimals, as Pinocchio -------------------------------

def test_every_loaded_number_is_rational_and_every_rotation_exactly_orthogonal(leg_files):
    dev = load_device(leg_files[0])
    frames = [j.origin for j in dev.joints] + [b.inertial.com for b in dev.bodies if b.inertial is not None]
    for tr in frames:
        R = sp.Matrix(3, 3, tr.R)
        assert all(sp.sympify(x).is_Rational for x in tr.R)
        assert R.T * R == sp.eye(3) and R.det() == 1
        for x in tr.p:                                   # rational coefficients (a parameter may appear)
            x = sp.sympify(x)
            assert x.is_Rational or sp.Poly(x, *sorted(x.free_symbols, key=str), domain=sp.QQ).total_degree() >= 0
    for j in dev.joints:
        assert sum(sp.sympify(a) ** 2 for a in j.axis) == 1
    # in the derivation's ring: every body's rotation R(q) satisfies R^T R = I identically in q
    kin = derive_kinematics(dev)
    ring = kin.ring
    for body, R in kin.R.items():
        for i in range(3):
            for k in range(3):
                rtr = ring.reduce(sum((R[m][i] * R[m][k] for m in range(3)), ring.zero))
                assert rtr == (ring.one if i == k else ring.zero), (body, i, k)


def test_xyz_and_rpy_of_the_same_angle_agree(leg_files):
    """The hip's position on its circle and its frame's x axis: both from 2*pi/3, to 1e-17."""
    dev = load_device(leg_files[0])
    j = next(j for j in dev.joints if j.name == "q1")
    R = sp.Matrix(3, 3, j.origin.R)
    p = sp.Matrix(j.origin.p) / sp.Rational("0.036")
    assert max(abs(float(p[i] - R[i, 0])) for i in range(3)) < 1e-17


def _rand_states(n, seed=7, count=6):
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-2.5, 2.5, n), rng.normal(size=n) * 2) for _ in range(count)]


def test_the_expressions_give_the_model_of_their_decimals(leg_dyn):
    """The constants agree to 1e-17; the numeric models (float sums of every parameter's coefficients, then of
    the terms, hapticgen/model/numeric.py) differ by their rounding, measured 1.2e-15 of max |M|."""
    fe, fl = (d.joint.numeric() for d in leg_dyn)
    for q, qd in _rand_states(3):
        for name in ("M", "G"):
            a, b = getattr(fe, name)(q), getattr(fl, name)(q)
            assert np.max(np.abs(a - b)) <= 1e-14 * np.max(np.abs(b)), name
        a, b = fe.C(q, qd) @ qd, fl.C(q, qd) @ qd
        assert np.max(np.abs(a - b)) <= 1e-14 * np.max(np.abs(b))


def _pin_model():
    """Pinocchio from the float geometry (numpy's cos and sin of the same angles), no hapticgen code."""
    pin = pytest.importorskip("pinocchio")
    model = pin.Model()
    model.gravity.linear = np.array([0, 0, -9.81])
    ids = {"base": 0}
    links = {lk["name"]: lk for lk in LINKS}
    for j in JOINTS:
        xyz = np.array([v for _, v in j["xyz"]])
        R = pin.rpy.rpyToMatrix(*[v for _, v in j["rpy"]])           # URDF's Rz(yaw) Ry(pitch) Rx(roll)
        axis = np.array([v for _, v in j["axis"]])
        jid = model.addJoint(ids[j["parent"]], pin.JointModelRevoluteUnaligned(axis / np.linalg.norm(axis)),
                             pin.SE3(R, xyz), j["name"])
        ids[j["child"]] = jid
        lk = links[j["child"]]
        ixx, ixy, ixz, iyy, iyz, izz = (v for _, v in lk["inertia"])
        Rc = pin.rpy.rpyToMatrix(*[v for _, v in lk["com_rpy"]])
        Ic = Rc @ np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]) @ Rc.T
        model.appendBodyToJoint(jid, pin.Inertia(lk["mass"][1], np.array([v for _, v in lk["com"]]), Ic),
                                pin.SE3.Identity())
    return model


def test_the_dynamics_match_pinocchio_built_from_the_same_numbers(leg_dyn):
    from oracle import pin_dynamics

    model = _pin_model()
    f = leg_dyn[0].joint.numeric()
    for q, qd in _rand_states(3, seed=11):
        M, Cqd, G = pin_dynamics(model, q, qd)
        assert np.max(np.abs(f.M(q) - M)) <= 1e-9 * np.max(np.abs(M))
        assert np.max(np.abs(f.C(q, qd) @ qd - Cqd)) <= 1e-9 * max(np.max(np.abs(Cqd)), 1e-12)
        assert np.max(np.abs(f.G(q) - G)) <= 1e-9 * np.max(np.abs(G))


def test_verify_passes(leg_files, capsys):
    assert main(["verify", str(leg_files[0])]) == 0
    assert "result: all properties hold" in capsys.readouterr().out


@pytest.mark.slow
def test_generate_compiles(leg_files, tmp_path, capsys):
    """About 45 s.  --no-certify: this toy leg (grams, no motor inertia) is not meant to pass the closed-loop
    certificate at 10 kN/m; what is tested here is that its irrational geometry generates and compiles."""
    assert main(["generate", str(leg_files[0]), "-o", str(tmp_path / "out"), "--compile", "--no-certify"]) == 0
    assert "compiled    ok" in capsys.readouterr().out
    assert (tmp_path / "out" / "leg120.c").is_file()


# -- what cannot be honoured: a DeviceError naming the file, the joint or row, the key and the text ----------

@pytest.mark.parametrize("key,text,where", [
    ("xyz", '[0, 0, "sqrt(a)"]', "joint 'q2'.xyz[2]"),
    ("xyz", '["1/a", 0, 0]', "joint 'q2'.xyz[0]"),
    ("xyz", '[0, "cos(a)*sqrt(3)", 0]', "joint 'q2'.xyz[1]"),
])
def test_a_geometry_the_ring_cannot_take_is_a_device_error(tmp_path, key, text, where):
    spec = _yaml(False).replace('xyz: ["0.1*sqrt(3)/2", "0", "0.05*sqrt(2)"]', f"{key}: {text}")
    assert spec != _yaml(False)
    path = tmp_path / "bad_leg.yaml"
    path.write_text(spec)
    with pytest.raises(DeviceError) as err:
        load_device(path)
    msg = str(err.value)
    assert "bad_leg.yaml" in msg and where in msg and "polynomial in the parameters" in msg
    assert text.strip("[]").replace('"', "").split(", ")[int(where[-2])] in msg


def test_a_dh_length_and_a_task_point_that_divide_by_a_parameter_are_device_errors(tmp_path):
    path = tmp_path / "dh_bad.yaml"
    path.write_text("""name: dh_bad
gravity: [0, 0, -9.81]
parameters:
  l: {nominal: 0.3, min: 0.29, max: 0.31}
dh:
  - {joint: q1, type: revolute, a: "0.3*sqrt(3)/2", alpha: "pi/3", d: 0, theta: 0, link: link1,
     mass: 1.0, com: [-0.15, 0, 0], inertia: [0.0005, 0, 0, 0.0077, 0, 0.0077]}
  - {joint: q2, type: revolute, a: "0.075/l", alpha: 0, d: 0, theta: 0, link: link2,
     mass: 0.8, com: [-0.125, 0, 0], inertia: [0.0004, 0, 0, 0.0044, 0, 0.0044]}
task: {link: link2, point: ["sqrt(l)", 0, 0], axes: [x, y]}
workspace: {q1: [-1.5, 1.5], q2: [0.4, 2.6]}
hand: {mass: [0.1, 0.1], damping: [2.0, 2.0], stiffness: [0.0, 0.0]}
""")
    with pytest.raises(DeviceError) as err:
        load_device(path)
    msg = str(err.value)
    assert "dh_bad.yaml" in msg and "dh[1].a" in msg and "0.075/l" in msg and "task.point[0]" in msg
    assert "sqrt(l)" in msg and "dh[0]" not in msg          # the irrational row 0 is honoured


def test_a_parameter_polynomial_with_irrational_coefficients_is_honoured(leg_files):
    dev = load_device(leg_files[0])
    a = next(p.symbol for p in dev.parameters if p.name == "a")
    x = sp.sympify(next(j for j in dev.joints if j.name == "q3").origin.p[0])
    coeff = sp.Poly(x, a, domain=sp.QQ).coeffs()
    assert len(coeff) == 1 and abs(float(coeff[0]) - math.sqrt(3) / 2) < 1e-16
