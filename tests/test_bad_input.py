"""Every bad-input class fails with one DeviceError naming the file, the element and what was found."""

import pytest

import hapticgen
from hapticgen import DeviceError

GOOD_LINK = (
    '<link name="{n}"><inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" '
    'iyz="0" izz="0.01"/></inertial></link>'
)


def urdf(tmp_path, body, name="dev.urdf"):
    p = tmp_path / name
    p.write_text(f'<robot name="r"><link name="base"/>{body}</robot>')
    return p


def error_of(path) -> str:
    with pytest.raises(DeviceError) as exc:
        hapticgen.load_device(path)
    msg = str(exc.value)
    assert str(path) in msg  # names the file
    return msg


def test_unknown_joint_type(tmp_path):
    p = urdf(
        tmp_path,
        GOOD_LINK.format(n="l1") + '<joint name="j1" type="spherical"><parent link="base"/><child link="l1"/></joint>',
    )
    msg = error_of(p)
    assert "joint 'j1'" in msg and "unknown joint type 'spherical'" in msg and "revolute" in msg


def test_missing_parent(tmp_path):
    p = urdf(
        tmp_path,
        GOOD_LINK.format(n="l1") + '<joint name="j1" type="revolute"><parent link="nowhere"/>'
        '<child link="l1"/><axis xyz="0 0 1"/></joint>',
    )
    msg = error_of(p)
    assert "joint 'j1'" in msg and "parent link 'nowhere' is not defined" in msg


def test_non_positive_mass(tmp_path):
    p = urdf(
        tmp_path,
        GOOD_LINK.format(n="l1").replace('value="1.0"', 'value="-0.5"')
        + '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/></joint>',
    )
    msg = error_of(p)
    assert "link 'l1'" in msg and "mass must be positive, found -0.5" in msg


def test_inertia_violating_the_triangle_inequality(tmp_path):
    bad = GOOD_LINK.format(n="l1").replace('izz="0.01"', 'izz="0.05"')
    p = urdf(tmp_path, bad + '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/></joint>')
    msg = error_of(p)
    assert "link 'l1'" in msg and "triangle inequality" in msg and "0.05" in msg


def test_every_problem_is_listed_at_once(tmp_path):
    body = (
        GOOD_LINK.format(n="l1").replace('value="1.0"', 'value="0"')
        + '<joint name="j1" type="ball"><parent link="base"/><child link="l1"/></joint>'
        + GOOD_LINK.format(n="l2")
        + '<joint name="j2" type="revolute"><parent link="ghost"/><child link="l2"/></joint>'
    )
    msg = error_of(urdf(tmp_path, body))
    assert "3 problem(s)" in msg
    for part in ["mass must be positive", "unknown joint type 'ball'", "parent link 'ghost'"]:
        assert part in msg


def test_loop_that_does_not_close(tmp_path):
    spec = open(hapticgen.__path__[0] + "/devices/pantograph.yaml").read()
    # distal links far too short to meet
    spec = spec.replace("b: {nominal: 0.20, min: 0.199, max: 0.201}", "b: {nominal: 0.02, min: 0.019, max: 0.021}")
    p = tmp_path / "panto.yaml"
    p.write_text(spec)
    msg = error_of(p)
    assert "loop 'end_effector' does not close" in msg and "residual" in msg


def test_loop_count_must_match_passive_joints(tmp_path):
    spec = open(hapticgen.__path__[0] + "/devices/pantograph.yaml").read().replace("axes: [x, y]}", "axes: [x]}", 1)
    p = tmp_path / "panto.yaml"
    p.write_text(spec)
    msg = error_of(p)
    assert "1 closure equation(s) for 2 passive joint(s)" in msg


def test_non_square_task_jacobian(tmp_path):
    spec = open(hapticgen.__path__[0] + "/devices/planar2r.yaml").read()
    spec = spec.replace("axes: [x, y]}", "axes: [x, y, z]}").replace(
        "hand: {mass: [0.1, 0.1], damping: [2.0, 2.0], stiffness: [0.0, 0.0]}", ""
    )
    p = tmp_path / "p.yaml"
    p.write_text(spec)
    msg = error_of(p)
    assert "task: 3 task axes for 2 independent coordinates" in msg and "square" in msg


def test_yaml_unknown_keys_and_bad_values(tmp_path):
    p = tmp_path / "d.yaml"
    p.write_text(
        "name: d\ngravty: [0, 0, -9.81]\ndh:\n  - {joint: q1, a: l9, alpha: 0, mass: 1, inertia: [1, 0, 0, 1, 0, 1]"
        ", colour: red}\n"
    )
    msg = error_of(p)
    assert "unknown top-level key 'gravty'" in msg
    assert "dh[0]: unknown key 'colour'" in msg
    assert "dh[0].a: 'l9' uses undeclared name(s) l9" in msg


def test_malformed_files(tmp_path):
    p = tmp_path / "x.urdf"
    p.write_text("<robot><link name='a'></robot>")
    assert "not well-formed XML" in error_of(p)
    q = tmp_path / "x.yaml"
    q.write_text("name: [unclosed\n")
    assert "not valid YAML" in error_of(q)


def test_unknown_builtin_name():
    with pytest.raises(FileNotFoundError, match="neither a device file nor a built-in device"):
        hapticgen.load_device("no_such_device")
