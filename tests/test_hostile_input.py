"""Issue 16, points 1 and 2: device files are never evaluated as Python, and every key is checked.

Code-execution attempts must leave no trace (the file the payload would create stays absent) and be
reported with the file, the key and the offending text; misspelled keys, wrong types and NaN/Inf are
reported at every level of the YAML format, all problems of a file in one DeviceError.
"""

from __future__ import annotations

import os
import pathlib

import pytest
import sympy as sp
import yaml

import hapticgen
from hapticgen import DeviceError
from hapticgen.device.expression import ExpressionError, UndeclaredNames, parse_expression

DEVICES = pathlib.Path(hapticgen.__path__[0]) / "devices"
A, B = sp.Symbol("a", real=True), sp.Symbol("b", real=True)


def builtin_text(name: str) -> str:
    return (DEVICES / f"{name}.yaml").read_text()


def error_of(path) -> str:
    with pytest.raises(DeviceError) as exc:
        hapticgen.load_device(path)
    msg = str(exc.value)
    assert str(path) in msg
    return msg


def payloads(marker: pathlib.Path) -> list:
    """Python that creates ``marker`` if evaluated (without spaces, so a URDF vector keeps 3 entries)."""
    return [
        f"__import__('os').system('touch\\x20{marker}')or(1)",
        f"open('{marker}','w').close()or(1)",
        f"(lambda:open('{marker}','w'))()",
        f"exec(\"open('{marker}','w')\")",
    ]


# --- point 1: nothing is evaluated --------------------------------------------------------------------------

YAML_SITES = [  # (built-in device, text replaced, replacement with {p} for the payload, key named in the message)
    ("hapkit", "mass: 0.08", 'mass: "{p}"', "links.paddle.mass"),
    ("hapkit", "point: [0, 0.09, 0]", 'point: [0, "{p}", 0]', "task.point[1]"),
    ("pantograph", "xyz: [a, 0, 0], axis: [0, 0, 1], damping: 0.0005}", 'xyz: ["{p}", 0, 0], axis: [0, 0, 1], '
     "damping: 0.0005}", "joint 'q2'.xyz[0]"),
    ("pantograph", "a: {nominal: 0.15", 'a: {nominal: "{p}"', "parameters.a.nominal"),
    ("pantograph", "point: [b, 0, 0]}, b:", 'point: ["{p}", 0, 0]}, b:', "loops[0].a.point[0]"),
    ("planar2r", "a: 0.3,", 'a: "{p}",', "dh[0].a"),
    ("planar2r", "damping: 0.02}", 'damping: "{p}"}', "dh[0].damping"),
    ("planar2r", "q2: [0.4, 2.6]", 'q2: [0.4, "{p}"]', "workspace.q2[1]"),
    ("puma560", "alpha: pi/2, d: 0, link: link1", 'alpha: "{p}", d: 0, link: link1', "dh[0].alpha"),
]


@pytest.mark.parametrize("device,old,new,key", YAML_SITES)
def test_yaml_values_are_never_evaluated(tmp_path, device, old, new, key):
    marker = tmp_path / "pwned"
    for k, payload in enumerate(payloads(marker)):
        text = builtin_text(device)
        assert old in text
        p = tmp_path / f"{device}{k}.yaml"
        p.write_text(text.replace(old, new.replace("{p}", payload.replace('"', '\\"')), 1))
        msg = error_of(p)
        assert not marker.exists(), f"the payload ran: {payload}"
        assert key in msg and payload[:5] in msg


def _urdf(mass: str = "1.0", xyz: str = "0 0 0", extra: str = "") -> str:
    return (
        '<robot name="r"><link name="base"/><link name="l1"><inertial>'
        f'<origin xyz="{xyz}"/><mass value="{mass}"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>'
        '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>'
        f"{extra}</joint></robot>"
    )


def test_urdf_values_are_never_evaluated(tmp_path):
    marker = tmp_path / "pwned"
    for k, payload in enumerate(payloads(marker)):
        attr = payload.replace('"', "&quot;")
        p = tmp_path / f"mass{k}.urdf"
        p.write_text(_urdf(mass=attr))
        msg = error_of(p)
        assert "link 'l1' inertial mass" in msg and payload[:5] in msg and "1 problem(s)" in msg
        q = tmp_path / f"xyz{k}.urdf"
        q.write_text(_urdf(xyz=f"{attr} 0 0"))
        msg = error_of(q)
        assert "link 'l1' inertial origin xyz[0]" in msg and payload[:5] in msg
        assert not marker.exists(), f"the payload ran: {payload}"


def test_a_wrapped_urdf_is_never_evaluated_and_both_files_are_named(tmp_path):
    marker = tmp_path / "pwned"
    payload = payloads(marker)[1]
    (tmp_path / "arm.urdf").write_text(_urdf(mass=payload))
    p = tmp_path / "arm.yaml"
    p.write_text("name: arm\nurdf: arm.urdf\nhand: {mass: [0.1], damping: [1], stiffness: [0]}\n")
    msg = error_of(p)
    assert not marker.exists()
    assert str(tmp_path / "arm.urdf") in msg and "link 'l1' inertial mass" in msg and payload in msg


@pytest.mark.parametrize("text", ["10**10**10", "9^9^9^9", "(10**100)**100", "2**(10**6)", "((2**60)**60)**60",
                                  "1e400", "1e-99999999", "10**100*10**100*10**100*10**100"])
def test_huge_numbers_are_refused_without_being_computed(tmp_path, text):
    p = tmp_path / "big.urdf"
    p.write_text(_urdf(mass=text))
    msg = error_of(p)
    assert "link 'l1' inertial mass" in msg and repr(text) in msg
    q = tmp_path / "big.yaml"
    q.write_text(builtin_text("hapkit").replace("mass: 0.08", f'mass: "{text}"'))
    assert "links.paddle.mass" in error_of(q)


# --- the parser itself ---------------------------------------------------------------------------------------

ACCEPTED = [
    ("0.1", sp.Rational(1, 10)), ("1e-06", sp.Rational(1, 10**6)), ("2.5E+3", sp.Integer(2500)),
    (".5", sp.Rational(1, 2)), ("5.", sp.Integer(5)), ("-0.025", sp.Rational(-1, 40)), ("+2", sp.Integer(2)),
    ("1/3", sp.Rational(1, 3)),
    ("pi/2", sp.pi / 2), ("-pi/2", -sp.pi / 2), ("2*pi/3", 2 * sp.pi / 3), ("a/2", A / 2),
    ("a - 0.1", A - sp.Rational(1, 10)),
    ("0.036*cos(2*pi/3)", sp.Rational(-9, 500)), ("0.036*sin(2*pi/3)", sp.Rational(9, 500) * sp.sqrt(3)),
    ("sqrt(a^2 + b**2)", sp.sqrt(A**2 + B**2)), ("2^3+1", sp.Integer(9)), ("-2**2", sp.Integer(-4)),
    ("2**-1", sp.Rational(1, 2)), ("2**3**2", sp.Integer(512)), ("a**0.5", sp.sqrt(A)), ("tan(pi/3)", sp.sqrt(3)),
    ("atan2(1, 1)", sp.pi / 4), ("abs(-0.5)", sp.Rational(1, 2)), ("-(a+b)*(a-b)", -(A + B) * (A - B)),
    ("2*10**-5", sp.Rational(1, 50000)), ("  0.3 ", sp.Rational(3, 10)), ("a*-1", -A), ("a/3/4", A / 12),
]


@pytest.mark.parametrize("text,expected", ACCEPTED)
def test_the_parser_builds_the_exact_expression(text, expected):
    got = parse_expression(text, {"a": A, "b": B})
    assert got == expected and sp.srepr(got) == sp.srepr(expected)


@pytest.mark.parametrize("text,reason", [
    ("__import__('os')", "unexpected character"), ("a.b", "unexpected character '.'"), ("a[0]", "'['"),
    ("lambda: 1", "':'"), ("exp(1)", "not an allowed function"), ("eval(1)", "not an allowed function"),
    ("sin", "needs its arguments"), ("sin(1, 2)", "takes 1 argument"), ("a b", "unexpected 'b'"),
    ("1_000", "unexpected"), ("0x10", "unexpected"), ("1j", "unexpected"), ("", "empty"), ("(1", "expected ')'"),
    ("1+", "end of the text"), ("nan", "not a finite number"), ("2*oo", "not a finite number"),
    ("1/0", "division by zero"), ("a/(a-a)", "division by zero"), ("sqrt(-1)", "not a finite real"),
    ("atan2(0, 0)", "not a finite real"), ("(-8)**(1/3)", "not a finite real"), ("2**pi", "must be a rational"),
    ("2**a", "must be a rational"), ("10**101", "at most 100"), ("0**-1", "division by zero"),
    ("1e301", "decimal exponent of at most 300"), ("(" * 25 + "1" + ")" * 25, "nested more than"),
    ("+".join("1" * 101), "longer than"),
    ("+".join("1" * 90), "more than 100"),
])
def test_the_parser_refuses_everything_else(text, reason):
    with pytest.raises(ExpressionError) as exc:
        parse_expression(text, {"a": A, "b": B})
    assert reason in str(exc.value)


def test_undeclared_names_are_listed():
    with pytest.raises(UndeclaredNames) as exc:
        parse_expression("x*a + y + x", {"a": A})
    assert exc.value.names == ["x", "y"]


# --- point 2: every key, type and value is checked ----------------------------------------------------------

TYPOS = [  # (device, text replaced, replacement, fragments of the message)
    ("hapkit", "inertia: [0.00003", "intertia: [0.00003",
     ["links[1]: unknown key 'intertia'", "did you mean 'inertia'"]),
    ("hapkit", "axis: [0, 0, 1]", "axiz: [0, 0, 1]", ["joints[0]: unknown key 'axiz'", "did you mean 'axis'"]),
    ("hapkit", "point: [0, 0.09, 0]", "piont: [0, 0.09, 0]", ["task: unknown key 'piont'", "did you mean 'point'"]),
    ("hapkit", "hand: {mass:", "hand: {mas:", ["hand: unknown key 'mas'", "did you mean 'mass'"]),
    ("hapkit", "gravity:", "gravty:", ["unknown top-level key 'gravty'", "did you mean 'gravity'"]),
    ("planar2r", "mass: 1.0, com", "mas: 1.0, com", ["dh[0]: unknown key 'mas'", "did you mean 'mass'",
                                                     "dh[0].com: given without 'mass'"]),
    ("planar2r", "q2: [0.4, 2.6]", "qq2: [0.4, 2.6]", ["workspace: expected ranges for q1, q2, found q1, qq2",
                                                       "'qq2': did you mean 'q2'"]),
    ("pantograph", "min: 0.149", "minimum: 0.149", ["parameters.a: unknown key 'minimum'", "did you mean 'min'"]),
    ("pantograph", "axes: [x, y]}\nactuated", "axis: [x, y]}\nactuated", ["loops[0]: unknown key 'axis'",
                                                                          "did you mean 'axes'"]),
    ("pantograph", "a: {link: dist_left, point: [b, 0, 0]}", "a: {link: dist_left, piont: [b, 0, 0]}",
     ["loops[0].a: unknown key 'piont'", "did you mean 'point'"]),
    ("pantograph", "a: {link: dist_left, point", "a: {lnk: dist_left, point", ["loops[0].a: unknown key 'lnk'",
                                                                               "loops[0].a: 'link' is missing"]),
    ("pantograph", "q4: 1.56}", "qq4: 1.56}", ["assembly: unknown joint 'qq4'", "did you mean 'q4'"]),
    ("pantograph", "actuated: [q1, q3]", "actuated: [q1, q33]", ["actuated: 'q33' is not a movable joint",
                                                                 "did you mean 'q3'"]),
]


@pytest.mark.parametrize("device,old,new,parts", TYPOS)
def test_a_misspelled_key_is_reported_at_every_level(tmp_path, device, old, new, parts):
    text = builtin_text(device)
    assert old in text
    p = tmp_path / f"{device}.yaml"
    p.write_text(text.replace(old, new, 1))
    msg = error_of(p)
    for part in parts:
        assert part in msg


WRONG = [  # (device, text replaced, replacement, fragments)
    ("hapkit", "com: [0, 0.03, 0]", 'com: "0 0.03 0"', ["links.paddle.com: expected a list of 3 numbers, found str"]),
    ("hapkit", "com: [0, 0.03, 0]", "com: [0, 0.03]",
     ["links.paddle.com: expected a list of 3 numbers, found a list of 2"]),
    ("hapkit", "damping: 0.0003", "damping: [0.0003]", ["joint 'q1'.damping: expected a finite number, found list"]),
    ("hapkit", "name: hapkit", "name: [hapkit]", ["name: expected a name (string), found list"]),
    ("hapkit", "parent: base", "parent: 7", ["joints[0].parent: expected a name (string), found int 7"]),
    ("hapkit", "hand: {mass: [0.05], damping: [1.0], stiffness: [0.0]}", "hand: [0.05]",
     ["hand: expected a mapping, found list"]),
    ("pantograph", "actuated: [q1, q3]", "actuated: q1", ["actuated: expected a list of names, found str 'q1'"]),
    ("pantograph", "a: {nominal: 0.15, min: 0.149, max: 0.151}", "a: [0.15]",
     ["parameters.a: expected a number or {nominal, min, max}, found list"]),
    ("pantograph", "b: {nominal: 0.20", "2b: {nominal: 0.20", ["parameters.2b: expected a name of letters"]),
    ("pantograph", "b: {nominal: 0.20", "pi: {nominal: 0.20", ["parameters.pi: expected a name of letters"]),
    ("planar2r", "a: 0.3", "a: {x: 0.3}", ["dh[0].a: expected a number, found dict"]),
    ("planar2r", "a: 0.3", "a: true", ["dh[0].a: expected a number, found True"]),
]


@pytest.mark.parametrize("device,old,new,parts", WRONG)
def test_a_value_of_the_wrong_type_is_reported(tmp_path, device, old, new, parts):
    text = builtin_text(device)
    assert old in text
    p = tmp_path / f"{device}.yaml"
    p.write_text(text.replace(old, new, 1))
    msg = error_of(p)
    for part in parts:
        assert part in msg


NONFINITE = [".nan", ".inf", "-.inf", "'nan'", "'NaN'", "'inf'", "'-inf'", "oo", "'oo'", "1e400", "'1e400'"]
NONFINITE_SITES = [
    ("hapkit", "mass: 0.08", "mass: {v}", "links.paddle.mass"),
    ("hapkit", "com: [0, 0.03, 0]", "com: [0, {v}, 0]", "links.paddle.com[1]"),
    ("hapkit", "damping: 0.0003", "damping: {v}", "joint 'q1'.damping"),
    ("hapkit", "gravity: [0, -9.81, 0]", "gravity: [0, {v}, 0]", "gravity[1]"),
    ("hapkit", "damping: [1.0]", "damping: [{v}]", "hand.damping[0]"),
    ("hapkit", "x: [-0.04, 0.04]", "x: [-0.04, {v}]", "workspace.x[1]"),
    ("pantograph", "a: {nominal: 0.15", "a: {nominal: {v}", "parameters.a.nominal"),
    ("pantograph", "q2: -1.56", "q2: {v}", "assembly.q2"),
]


@pytest.mark.parametrize("device,old,new,key", NONFINITE_SITES)
def test_nan_and_inf_are_reported(tmp_path, device, old, new, key):
    for k, v in enumerate(NONFINITE):
        text = builtin_text(device)
        assert old in text
        p = tmp_path / f"{device}{k}.yaml"
        p.write_text(text.replace(old, new.replace("{v}", v), 1))
        msg = error_of(p)
        assert f"{key}: " in msg and "finite" in msg, (v, msg)


def test_urdf_damping_and_limits_are_checked(tmp_path):
    p = tmp_path / "d.urdf"
    p.write_text(_urdf(extra='<dynamics damping="nan" friction="x"/><limit lower="-1e400" upper="abc"/>'))
    msg = error_of(p)
    assert "4 problem(s)" in msg
    assert "joint 'j1' dynamics damping: expected a finite number, found 'nan'" in msg
    assert "joint 'j1' dynamics friction: expected a number" in msg and "joint 'j1' limit upper" in msg
    assert "joint 'j1' limit lower: expected a finite number, found '-1e400'" in msg


def test_every_problem_of_a_file_is_reported_together(tmp_path):
    text = builtin_text("pantograph")
    for old, new in [("min: 0.149", "minimum: 0.149"), ("inertia: [0.00002", "intertia: [0.00002"),
                     ("axes: [x, y]}\nactuated", "axis: [x, y]}\nactuated"), ("q4: 1.56}", "qq4: 1.56}"),
                     ("point: [b, 0, 0], axes: [x, y]}\nworkspace", "piont: [b, 0, 0], axes: [x, y]}\nworkspace"),
                     ("mass: 0.12", 'mass: "__import__(0)"'), ("damping: 0.002", "damping: .nan")]:
        assert old in text
        text = text.replace(old, new, 1)
    p = tmp_path / "panto.yaml"
    p.write_text(text)
    msg = error_of(p)
    assert "8 problem(s)" in msg, msg
    for part in ["parameters.a: unknown key 'minimum'", "links[1]: unknown key 'intertia'",
"loops[0]: unknown key 'axis'",
                 "assembly: unknown joint 'qq4'", "task: unknown key 'piont'", "links.dist_left.mass: cannot read",
                 "joint 'q1'.damping: expected a finite number, found nan", "loops: 3 closure equation(s)"]:
        assert part in msg


# --- the built-in devices read as before ---------------------------------------------------------------------

def _exact(v):
    """The exact value of a literal in a built-in YAML, independent of the loader."""
    if isinstance(v, str):
        return {"pi/2": sp.pi / 2, "-pi/2": -sp.pi / 2, "a": A, "b": B}[v]
    return sp.Rational(str(v))


def _matches(loaded, v) -> bool:
    """``loaded`` is the literal ``v``: exactly, or for an irrational constant (delta3's
    ``"0.037233758*cos(7*pi/12) + ..."``, evaluated here by sympy from the trusted built-in text) the rational
    within the documented rounding, ``1e-17`` relative (hapticgen/device/rational.py)."""
    if isinstance(v, str) and v not in ("pi/2", "-pi/2", "a", "b"):
        exact = sp.sympify(v, rational=True).evalf(40)   # decimals exact, as the device format reads them
        return sp.Rational(loaded).q > 1 and abs(sp.Rational(loaded) - exact) <= sp.Rational(1, 10**17) * abs(exact)
    return loaded == _exact(v)


@pytest.mark.parametrize("name", sorted(p.stem for p in DEVICES.glob("*.yaml")))
def test_builtin_devices_read_the_literal_values(name):
    spec = yaml.safe_load(builtin_text(name))
    dev = hapticgen.load_device(name)
    bodies = {b.name: b for b in dev.bodies}
    joints = {j.name: j for j in dev.joints}
    rows = spec.get("links") or spec.get("dh")
    for row in rows:
        body = bodies[row.get("name", row.get("link"))]
        if "mass" not in row:
            assert body.inertial is None
            continue
        assert body.inertial.mass == _exact(row["mass"])
        assert body.inertial.com.p == tuple(_exact(v) for v in row.get("com", [0, 0, 0]))
        assert body.inertial.inertia == tuple(_exact(v) for v in row["inertia"])
    for row in spec.get("joints") or spec.get("dh"):
        j = joints[row.get("name", row.get("joint"))]
        assert j.damping == float(row.get("damping", 0.0))
        if "xyz" in row:
            assert all(_matches(got, v) for got, v in zip(j.origin.p, row["xyz"], strict=True)), (j.name, j.origin.p)
        if "alpha" in row:       # standard DH: post = Tz(d) Tx(a) Rx(alpha)
            al = _exact(row["alpha"])
            assert j.post.p == (_exact(row["a"]), 0, _exact(row["d"]))
            assert sp.Matrix(3, 3, j.post.R) == sp.Matrix([[1, 0, 0], [0, sp.cos(al), -sp.sin(al)],
                                                           [0, sp.sin(al), sp.cos(al)]])
    assert dev.gravity == tuple(float(g) for g in spec["gravity"])
    assert {p.name: (p.nominal, p.lower, p.upper) for p in dev.parameters} == {
        k: (v["nominal"], v["min"], v["max"]) for k, v in (spec.get("parameters") or {}).items()}
    assert dict(dev.assembly) == (spec.get("assembly") or {})
    if "hand" in spec:
        assert dev.hand.mass == tuple(spec["hand"]["mass"]) and dev.hand.damping == tuple(spec["hand"]["damping"])
    assert {r[0]: tuple(r[1:]) for r in dev.workspace.ranges} == {k: tuple(v) for k, v in spec["workspace"].items()}


# --- the files themselves: regular files of bounded size, UTF-8, YAML of plain data (issue 16, point 9) --------

@pytest.mark.parametrize("old,new,parts", [
    ("name: hapkit", "name: !!int abc", ["cannot read 'abc' as an integer (tag '!!int')", "line 1, column 7"]),
    ("name: hapkit", "name: !!float abc", ["cannot read 'abc' as a floating-point number (tag '!!float')"]),
    ("name: hapkit", "name: !!int ''", ["cannot read '' as an integer"]),
    ("name: hapkit", "name: !!float _", ["cannot read '_' as a floating-point number"]),
    ("name: hapkit", "name: !!bool abc", ["cannot read 'abc' as a boolean"]),
    ("name: hapkit", "name: !!timestamp 2001-99-99", ["the tag '!!timestamp' is not accepted"]),
    ("name: hapkit", "name: !!timestamp abc", ["the tag '!!timestamp' is not accepted"]),
    ("name: hapkit", "name: !!binary aGVsbG8=", ["the tag '!!binary' is not accepted"]),
    ("name: hapkit", "name: !!set {a: null}", ["the tag '!!set' is not accepted"]),
    ("name: hapkit", "name: !!omap [a: 1]", ["the tag '!!omap' is not accepted"]),
    ("name: hapkit", "name: !!python/name:os.system", ["the tag '!!python/name:os.system' is not accepted"]),
    ("name: hapkit", "name: !mine x", ["the tag '!mine' is not accepted"]),
    ("mass: 0.08", "mass: " + "1" * 5000, ["an integer of more than 4300 digits", "line 8, column 26"]),
    ("name: hapkit", "name: &n [*n]", ["a recursive alias"]),
    ("name: hapkit", "name: " + "[" * 51 + "]" * 51, ["lists and mappings nested more than 50 deep"]),
    ("name: hapkit", "a: &a " + "[" * 30 + "x" + "]" * 30 + "\nname: " + "[" * 30 + "*a" + "]" * 30,
     ["nested more than 50 deep (through aliases)"]),
    ("name: hapkit", "a: &a [" + ", ".join(["x"] * 400) + "]\nb: &b [" + ", ".join(["*a"] * 400) + "]\nname: *b",
     ["more than 100000 values (each alias counted as the values it stands for)"]),
])
def test_yaml_that_is_not_plain_data_is_refused(tmp_path, old, new, parts):
    p = tmp_path / "device.yaml"
    p.write_text(builtin_text("hapkit").replace(old, new, 1))
    msg = error_of(p)
    assert "not valid YAML" in msg and all(part in msg for part in parts), msg


def test_plain_yaml_reads_as_before(tmp_path):
    """Dates stay strings, merge keys and aliases work, 50 levels of nesting are read; the built-in files give
    what ``yaml.safe_load`` gives."""
    from hapticgen.device.reading import load_yaml_data
    for p in sorted(DEVICES.glob("*.yaml")):
        assert load_yaml_data(p.read_text(), str(p)) == yaml.safe_load(p.read_text())
    assert load_yaml_data("d: 2001-02-30\ne: =\n", "f") == {"d": "2001-02-30", "e": "="}
    assert load_yaml_data("a: &a {x: 1, y: 2}\nb: {<<: *a, y: 3}\nc: [*a, *a]\n", "f") == {
        "a": {"x": 1, "y": 2}, "b": {"x": 1, "y": 3}, "c": [{"x": 1, "y": 2}] * 2}
    nested: list = []
    for _ in range(49):
        nested = [nested]
    assert load_yaml_data("[" * 50 + "]" * 50, "f") == nested
    p = tmp_path / "date.yaml"
    p.write_text(builtin_text("hapkit").replace("name: hapkit", "name: 2024-05-01"))
    assert hapticgen.load_device(p).name == "2024-05-01"


def test_files_that_are_not_utf8_text_are_refused(tmp_path):
    text = builtin_text("hapkit")
    p = tmp_path / "latin1.yaml"
    p.write_bytes(text.replace("Illustrative values.", "Valeurs \u00e9t\u00e9.").encode("latin-1"))
    assert "cannot read the file: not UTF-8 text (byte 0xe9 at offset" in error_of(p)
    p = tmp_path / "utf16.yaml"
    p.write_bytes(text.encode("utf-16"))
    assert "UTF-16 text (it starts with a UTF-16 byte order mark), not UTF-8" in error_of(p)
    p = tmp_path / "bom.yaml"
    p.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert hapticgen.load_device(p).name == "hapkit"
    (tmp_path / "arm.urdf").write_bytes(_urdf().replace('"r"', '"r\u00e9"').encode("latin-1"))
    p = tmp_path / "arm.yaml"
    p.write_text("name: arm\nurdf: arm.urdf\n")
    msg = error_of(p)
    assert f"urdf: cannot read '{tmp_path / 'arm.urdf'}': not UTF-8 text (byte 0xe9 at offset 14, line 1)" in msg
    assert "cannot read the file: not UTF-8 text (byte 0xe9 at offset 14, line 1)" in error_of(tmp_path / "arm.urdf")


def test_only_regular_files_of_bounded_size_are_read(tmp_path):
    from hapticgen.device.reading import MAX_FILE_BYTES
    big = tmp_path / "big.urdf"
    with open(big, "wb") as fh:
        fh.truncate(MAX_FILE_BYTES + 1)        # sparse: nothing is written
    assert f"cannot read the file: larger than the limit of {MAX_FILE_BYTES} bytes" in error_of(big)
    cases = {"big.urdf": "larger than the limit of 10485760 bytes (10 MiB) for a device file: 10485761 bytes",
             ".": "not a regular file (a directory)", "missing.urdf": "No such file or directory"}
    if os.path.exists("/dev/zero"):
        cases["/dev/zero"] = "not a regular file (a character device)"
    if hasattr(os, "mkfifo"):
        os.mkfifo(tmp_path / "pipe.urdf")
        cases["pipe.urdf"] = "not a regular file (a FIFO (named pipe))"
    p = tmp_path / "arm.yaml"
    for name, reason in cases.items():
        p.write_text(f"name: arm\nurdf: {name}\n")
        assert f"urdf: cannot read '{os.path.join(tmp_path, name)}': {reason}" in error_of(p)
    if hasattr(os, "mkfifo"):             # named on the command line: refused as well, without blocking
        os.mkfifo(tmp_path / "pipe.yaml")
        assert "cannot read the file: not a regular file (a FIFO (named pipe))" in error_of(tmp_path / "pipe.yaml")


def test_found_values_are_shown_without_their_whole_repr():
    """A value of 9**8 strings (what nested YAML aliases within the size limit could not reach, but the
    loader's messages must not depend on that) and integers beyond 4300 digits are shown in a few characters."""
    from hapticgen.device.schema import kind_of, shown
    laughs: list = ["x"] * 9
    for _ in range(7):
        laughs = [laughs] * 9
    assert kind_of(laughs).startswith("list [[[[...], [...],") and len(kind_of(laughs)) < 80
    assert len(shown(laughs)) < 250 and len(shown("y" * 10**6)) < 250
    assert shown(10**400) == "1.000e+400" and shown(-(10**5000)) == "-about 1e+5000"


# --- every value at the parameters' nominal values (finite and real) ----------------------------------------

@pytest.mark.parametrize("old,new,key,why", [
    ("xyz: [a, 0, 0]", 'xyz: ["sqrt(a - 1)", 0, 0]', "joint 'q2'.xyz[0]", "not real"),
    ("xyz: [a, 0, 0]", 'xyz: ["1/(a - 0.15)", 0, 0]', "joint 'q2'.xyz[0]", "a division by zero"),
    ("xyz: [a, 0, 0]", 'xyz: ["a*1e300*1e300", 0, 0]', "joint 'q2'.xyz[0]", "beyond the range of a double"),
    ("point: [b, 0, 0]}, b:", 'point: ["sqrt(-b)", 0, 0]}, b:', "loops[0].a.point[0]", "not real"),
    ("mass: 0.20,", 'mass: "a*1e300*1e300",', "links.prox_left.mass", "beyond the range of a double"),
])
def test_values_are_finite_and_real_at_the_nominal_parameters(tmp_path, old, new, key, why):
    text = builtin_text("pantograph")
    assert old in text
    p = tmp_path / "device.yaml"
    p.write_text(text.replace(old, new, 1))
    msg = error_of(p)
    assert f"{key}: expected a finite real number at the parameters' nominal values (" in msg and why in msg, msg
    assert "1 problem(s)" in msg


def test_a_wrapped_urdf_is_checked_at_the_nominal_parameters(tmp_path):
    (tmp_path / "arm.urdf").write_text(_urdf(mass="sqrt(m - 1)", xyz="0 0 l*1e300*1e300"))
    p = tmp_path / "arm.yaml"
    p.write_text("name: arm\nurdf: arm.urdf\nparameters: {m: 0.5, l: 0.1}\n")
    msg = error_of(p)
    assert "link 'l1' inertial origin xyz[2]: expected a finite real number at the parameters' nominal values " \
           "(l = 0.1), found 'l*1e300*1e300', which is 1.00000000000000e+599 there" in msg
    assert "link 'l1' inertial mass: expected a finite real number at the parameters' nominal values (m = 0.5), " \
           "found 'sqrt(m - 1)'" in msg and str(tmp_path / "arm.urdf") in msg


def test_tree_order_is_iterative_and_linear():
    """A chain far deeper than Python's recursion limit is ordered (it raised RecursionError at about 1000 joints),
    in linear time; subtrees stay contiguous, children in declaration order."""
    import time

    from hapticgen.device.assemble import tree_order
    from hapticgen.device.model import Joint
    n = 20000
    chain = [Joint(f"j{i}", "revolute", f"l{i - 1}", f"l{i}") for i in range(1, n + 1)]
    start = time.perf_counter()
    assert tree_order("l0", chain[::-1]) == chain
    assert time.perf_counter() - start < 1.0
    tree = [Joint("a", "fixed", "base", "A"), Joint("b", "fixed", "base", "B"), Joint("a1", "fixed", "A", "A1"),
            Joint("b1", "fixed", "B", "B1"), Joint("a2", "fixed", "A", "A2"), Joint("x", "fixed", "X", "Y")]
    assert [j.name for j in tree_order("base", tree)] == ["a", "a1", "a2", "b", "b1"]
