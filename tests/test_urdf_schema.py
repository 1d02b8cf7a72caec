"""Issue 16, points 2 (URDF) and 12: the URDF elements read are checked, joint limits are the default workspace.

Every unknown attribute or element of what the loader reads, every missing required attribute, repeated or
unsupported element is reported with the link or joint, the element and the attribute, all in one DeviceError;
the elements that do not change the dynamics are accepted and ignored; negative friction and swapped limits are
refused; without a declared workspace, the independent joints' limits give the workspace.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import hapticgen
from hapticgen import DeviceError
from hapticgen.model.workspace import workspace_samples, workspace_text

INERTIA = '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>'


def link(name: str, inertial: str = f'<origin xyz="0.1 0 0"/><mass value="1.0"/>{INERTIA}', extra: str = "") -> str:
    return f'<link name="{name}"><inertial>{inertial}</inertial>{extra}</link>'


def joint(name: str, parent: str, child: str, body: str = '<axis xyz="0 0 1"/>', jtype: str = "revolute",
          attrs: str = "") -> str:
    return (f'<joint name="{name}" type="{jtype}"{attrs}><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="0.2 0 0" rpy="0 0 0"/>{body}</joint>')


def robot(*parts: str) -> str:
    return '<robot name="r"><link name="base"/>' + "".join(parts) + "</robot>"


def two_links(j1: str = '<axis xyz="0 0 1"/>', j2: str = '<axis xyz="0 0 1"/>', l2_extra: str = "") -> str:
    return robot(link("l1"), link("l2", extra=l2_extra), joint("j1", "base", "l1", j1), joint("j2", "l1", "l2", j2))


def error_of(tmp_path, text: str, name: str = "dev.urdf") -> str:
    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(DeviceError) as exc:
        hapticgen.load_device(p)
    msg = str(exc.value)
    assert str(p) in msg
    return msg


def load(tmp_path, text: str, name: str = "dev.urdf"):
    p = tmp_path / name
    p.write_text(text)
    return hapticgen.load_device(p)


# --- unknown, missing and repeated attributes and elements ------------------------------------------------------

def test_unknown_attributes_of_every_element_read_are_reported_together(tmp_path):
    inertial = ('<origin xyz="0.1 0 0" rpy="0 0 0" xzy="1"/><mass value="1.0" valu="2"/>'
                '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01" ixxx="0"/>')
    text = robot(
        f'<link name="l1" nam="x"><inertial frame="a">{inertial}</inertial></link>',
        '<joint name="j1" type="revolute" tpye="x"><parent link="base" lnk="b"/><child link="l1" likn="c"/>'
        '<origin xyz="0 0 0" rpy="0 0 0" rpyy="0"/><axis xyz="0 0 1" xyzz="1"/>'
        '<limit lower="-1" upper="1" lowr="0" effort="1" velocity="1"/>'
        '<dynamics damping="0.1" dampnig="0.2" friction="0"/></joint>')
    msg = error_of(tmp_path, text)
    expected = [
        "link 'l1': unknown attribute 'nam', did you mean 'name'?",
        "link 'l1' <inertial>: unknown attribute 'frame' (valid attributes: none)",
        "link 'l1' inertial <origin>: unknown attribute 'xzy', did you mean 'xyz'?",
        "link 'l1' inertial <mass>: unknown attribute 'valu', did you mean 'value'?",
        "link 'l1' inertial <inertia>: unknown attribute 'ixxx', did you mean 'ixx'?",
        "joint 'j1': unknown attribute 'tpye', did you mean 'type'?",
        "joint 'j1' <parent>: unknown attribute 'lnk', did you mean 'link'?",
        "joint 'j1' <child>: unknown attribute 'likn', did you mean 'link'?",
        "joint 'j1' <origin>: unknown attribute 'rpyy', did you mean 'rpy'?",
        "joint 'j1' <axis>: unknown attribute 'xyzz', did you mean 'xyz'?",
        "joint 'j1' <limit>: unknown attribute 'lowr', did you mean 'lower'?",
        "joint 'j1' <dynamics>: unknown attribute 'dampnig', did you mean 'damping'?",
    ]
    for part in expected:
        assert part in msg, (part, msg)
    assert f"{len(expected)} problem(s)" in msg
    assert "(valid attributes: lower, upper, effort, velocity)" in msg


def test_missing_required_attributes_are_reported(tmp_path):
    text = robot('<link name="l1"><inertial><mass/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0"/>'
                 '</inertial></link>', '<link/>',
                 '<joint name="j1"><parent/><child link="l1"/><mimic/></joint>')
    msg = error_of(tmp_path, text)
    for part in ["link 'l1' inertial <mass>: required attribute 'value' is missing",
                 "link 'l1' inertial <inertia>: required attribute 'izz' is missing",
                 "<link> number 3: required attribute 'name' is missing",
                 "joint 'j1': required attribute 'type' is missing",
                 "joint 'j1' <parent>: required attribute 'link' is missing",
                 "joint 'j1' <mimic>: required attribute 'joint' is missing"]:
        assert part in msg, (part, msg)


def test_unknown_and_repeated_elements_are_reported(tmp_path):
    text = robot(link("l1", extra="<inertail/>"), '<jiont name="x"/>',
                 joint("j1", "base", "l1", '<axis xyz="0 0 1"/><axis xyz="1 0 0"/><dynamic damping="1"/>'),
                 '<link name="l2"><inertial><mass value="1"/>' + INERTIA + '<masss value="1"/></inertial>'
                 '<inertial><mass value="1"/>' + INERTIA + '</inertial></link>', joint("j2", "l1", "l2"))
    msg = error_of(tmp_path, text)
    for part in ["<robot>: unknown element <jiont>, did you mean <joint>?",
                 "link 'l1': unknown element <inertail>, did you mean <inertial>?",
                 "(read: <inertial>; accepted and ignored: <visual>, <collision>)",
                 "joint 'j1': <axis> given 2 times (at most once)",
                 "joint 'j1': unknown element <dynamic>, did you mean <dynamics>?",
                 "link 'l2' <inertial>: unknown element <masss>, did you mean <mass>?",
                 "link 'l2': <inertial> given 2 times (at most once)"]:
        assert part in msg, (part, msg)


def test_an_unexpanded_xacro_file_is_named_as_such(tmp_path):
    text = ('<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro"><xacro:property name="l" value="1"/>'
            '<link name="base"/>' + link("l1") + joint("j1", "base", "l1") + "</robot>")
    msg = error_of(tmp_path, text)
    assert "<robot>: xacro element <xacro:property>: this is an unexpanded xacro file; expand it first" in msg


@pytest.mark.parametrize("jtype,dofs", [("floating", "6 degrees of freedom"), ("planar", "3 degrees of freedom")])
def test_floating_and_planar_joints_are_refused_as_unsupported(tmp_path, jtype, dofs):
    msg = error_of(tmp_path, robot(link("l1"), joint("j1", "base", "l1", jtype=jtype)))
    assert f"joint 'j1': joint type '{jtype}' is not supported (it has {dofs}" in msg


def test_a_misspelled_joint_type_gets_a_suggestion(tmp_path):
    msg = error_of(tmp_path, robot(link("l1"), joint("j1", "base", "l1", jtype="revolut")))
    assert "joint 'j1': unknown joint type 'revolut', did you mean 'revolute'?" in msg


def test_duplicate_names_and_unknown_links_are_reported(tmp_path):
    text = robot(link("l1"), link("l1"), link("l2"), joint("j1", "base", "l1"), joint("j1", "l1", "l2"),
                 link("l3"), joint("j3", "l22", "l3"))
    msg = error_of(tmp_path, text)
    for part in ["link 'l1': defined more than once", "joint 'j1': defined more than once",
                 "joint 'j3': parent link 'l22' is not defined, did you mean 'l2'?"]:
        assert part in msg, (part, msg)


def test_nan_and_inf_in_urdf_values_are_reported_with_the_element(tmp_path):
    text = robot(link("l1", inertial=f'<origin xyz="nan 0 0"/><mass value="inf"/>{INERTIA}'),
                 joint("j1", "base", "l1", '<axis xyz="0 0 1"/><limit lower="-inf" upper="1"/>'))
    msg = error_of(tmp_path, text)
    for part in ["link 'l1' inertial origin xyz[0]: expected a finite number, found 'nan'",
                 "link 'l1' inertial mass: expected a finite number, found 'inf'",
                 "joint 'j1' limit lower: expected a finite number, found '-inf'"]:
        assert part in msg, (part, msg)


# --- what is accepted and ignored ----------------------------------------------------------------------------------

VENDOR = {  # element -> where it goes
    "visual": '<visual><geometry><mesh filename="package://arm/l2.stl"/></geometry><material name="grey"/></visual>',
    "collision": '<collision><origin xyz="0 0 0"/><geometry><box size="0.1 0.1 0.1"/></geometry></collision>',
    "calibration": '<calibration rising="0.1"/>',
    "safety_controller": '<safety_controller soft_lower_limit="-1" soft_upper_limit="1" k_position="10" '
                         'k_velocity="1"/>',
    "material": '<material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>',
    "gazebo": '<gazebo reference="l2"><mu1>0.2</mu1></gazebo>',
    "transmission": '<transmission name="t1"><type>transmission_interface/SimpleTransmission</type>'
                    '<joint name="j1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>'
                    '</transmission>',
    "ros2_control": '<ros2_control name="arm" type="system"><hardware><plugin>x</plugin></hardware></ros2_control>',
}


def test_the_vendor_elements_are_accepted_and_ignored(tmp_path):
    """A URDF with visuals, collisions, materials, gazebo, transmission, ros2_control, calibration and safety
    controller elements gives the same device as without them."""
    plain = load(tmp_path, two_links(), "plain.urdf")
    j = '<axis xyz="0 0 1"/>' + VENDOR["calibration"] + VENDOR["safety_controller"]
    text = two_links(j, j, VENDOR["visual"] + VENDOR["collision"]).replace(
        "</robot>", VENDOR["material"] + VENDOR["gazebo"] + VENDOR["transmission"] + VENDOR["ros2_control"]
        + "<!-- a comment --></robot>")
    vendor = load(tmp_path, text, "vendor.urdf")
    assert vendor.joints == plain.joints and vendor.bodies == plain.bodies
    assert vendor.fingerprint() == plain.fingerprint()


# --- point 12: negative friction, swapped limits ------------------------------------------------------------------

def test_negative_urdf_damping_and_friction_are_refused(tmp_path):
    msg = error_of(tmp_path, two_links(j2='<axis xyz="0 0 1"/><dynamics damping="-5" friction="-0.1"/>'))
    assert "joint 'j2' dynamics damping: expected a non-negative number, found '-5'" in msg
    assert "joint 'j2' dynamics friction: expected a non-negative number, found '-0.1'" in msg


def test_negative_yaml_damping_and_friction_are_refused(tmp_path):
    text = (
        "name: two\njoints:\n"
        "  - {name: q1, type: revolute, parent: base, child: l1, axis: [0, 0, 1], damping: -5}\n"
        "links:\n  - {name: base}\n  - {name: l1, mass: 1, inertia: [0.01, 0, 0, 0.01, 0, 0.01]}\n")
    msg = error_of(tmp_path, text, "two.yaml")
    assert "joint 'q1'.damping: expected a non-negative number, found -5" in msg
    dh = ("name: dh1\ndh:\n  - {joint: q1, a: 0.3, alpha: 0, d: 0, theta: 0, mass: 1, com: [-0.1, 0, 0],\n"
          "     inertia: [0.01, 0, 0, 0.01, 0, 0.01], friction: -0.5}\n")
    msg = error_of(tmp_path, dh, "dh1.yaml")
    assert "dh[0].friction: expected a non-negative number for joint 'q1', found -0.5" in msg


def test_swapped_limits_are_refused(tmp_path):
    msg = error_of(tmp_path, two_links(j1='<axis xyz="0 0 1"/><limit lower="1" upper="-1"/>'))
    assert "joint 'j1' limits: expected lower <= upper, found [1, -1]" in msg
    text = ("name: one\nlinks:\n  - {name: base}\n  - {name: l1, mass: 1, inertia: [0.01, 0, 0, 0.01, 0, 0.01]}\n"
            "joints:\n  - {name: q1, type: revolute, parent: base, child: l1, limits: [0.5, -0.5]}\n")
    assert "joint 'q1' limits: expected lower <= upper, found [0.5, -0.5]" in error_of(tmp_path, text, "one.yaml")


# --- point 12: joint limits as the default workspace -------------------------------------------------------------

def test_the_joint_limits_are_the_default_workspace(tmp_path):
    lim = '<axis xyz="0 0 1"/><limit lower="{}" upper="{}" effort="1" velocity="1"/>'
    dev = load(tmp_path, two_links(lim.format(-0.5, 1.2), lim.format(-4, 4)))
    assert dev.workspace.space == "joint" and dev.workspace.origin == "joint limits"
    # a revolute joint's limits are intersected with [-pi, pi]
    assert dev.workspace.ranges == (("j1", -0.5, 1.2), ("j2", -math.pi, math.pi))
    dyn = hapticgen.derive(dev)
    text = workspace_text(dyn)
    assert "from the joint limits" in text and "j1 in [-0.5, 1.2]" in text
    qs = np.array(workspace_samples(dyn, dyn.joint.numeric(), np.random.default_rng(0), 50))
    assert qs[:, 0].min() == pytest.approx(-0.5) and qs[:, 0].max() == pytest.approx(1.2)
    report = hapticgen.verify(dyn, samples=50)
    assert "from the joint limits" in report.format()


def test_without_limits_on_every_joint_the_default_stays_the_pi_box(tmp_path):
    lim = '<axis xyz="0 0 1"/><limit lower="-0.5" upper="1.2" effort="1" velocity="1"/>'
    dev = load(tmp_path, two_links(lim, '<axis xyz="0 0 1"/>'))
    assert dev.workspace is None
    # a continuous joint's <limit> carries no position limits
    dev = load(tmp_path, two_links(lim, lim).replace('name="j2" type="revolute"', 'name="j2" type="continuous"'))
    assert dev.workspace is None


def test_yaml_limits_give_the_default_workspace_and_a_declared_one_wins(tmp_path):
    text = ("name: two\nlinks:\n  - {name: base}\n  - {name: l1, mass: 1, com: [0.1, 0, 0], "
            "inertia: [0.01, 0, 0, 0.01, 0, 0.01]}\n  - {name: l2, mass: 1, com: [0.1, 0, 0], "
            "inertia: [0.01, 0, 0, 0.01, 0, 0.01]}\njoints:\n"
            "  - {name: q1, type: revolute, parent: base, child: l1, axis: [0, 0, 1], limits: [-1, 1]}\n"
            "  - {name: q2, type: prismatic, parent: l1, child: l2, xyz: [0.2, 0, 0], axis: [1, 0, 0], "
            "limits: [0.05, 0.3]}\n")
    dev = load(tmp_path, text, "two.yaml")
    assert dev.workspace.ranges == (("q1", -1.0, 1.0), ("q2", 0.05, 0.3))
    assert dev.workspace.origin == "joint limits"
    dev = load(tmp_path, text + "workspace: {q1: [-0.2, 0.2], q2: [0.1, 0.2]}\n", "declared.yaml")
    assert dev.workspace.origin == "declared" and dev.workspace.ranges[0] == ("q1", -0.2, 0.2)
