"""Issue 17, point 4 (second half): ``verify`` warns where the declared workspace leaves the joint limits.

The joint limits (URDF ``<limit>``, YAML ``limits:`` on joints and DH rows) are compared with a joint-space
workspace interval by interval, and with the workspace samples' joint values for the joints the box does not
cover (a task-space workspace; the passive joints of a closed chain).  The expected lines are written out
here from the intervals in the test files, not taken from the code.
"""

from __future__ import annotations

import math
import pathlib

import numpy as np

import hapticgen
from hapticgen.device.workspace_limits import box_limit_warnings, limit_warnings, sample_limit_warnings
from hapticgen.model.workspace import workspace_samples

DEVICES = pathlib.Path(hapticgen.__file__).resolve().parent / "devices"

TWO_R = """name: two
dh:
  - {joint: q1, a: 0.3, alpha: 0, d: 0, link: l1, mass: 1.0, com: [-0.15, 0, 0],
     inertia: [0.0005, 0, 0, 0.0077, 0, 0.0077], limits: [-1, 1]}
  - {joint: q2, a: 0.25, alpha: 0, d: 0, link: l2, mass: 0.8, com: [-0.125, 0, 0],
     inertia: [0.0004, 0, 0, 0.0044, 0, 0.0044], limits: [0.2, 2.5]}
task: {link: l2, point: [0, 0, 0], axes: [x, y]}
"""


def write(tmp_path, name: str, text: str) -> pathlib.Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_a_dh_workspace_past_the_limits_warns_in_the_verify_report(tmp_path):
    p = write(tmp_path, "two.yaml", TWO_R + "workspace: {q1: [-1.5, 0.5], q2: [0.4, 2.6]}\n")
    report = hapticgen.verify(hapticgen.derive(p), samples=40)
    assert report.warnings == (
        "workspace q1 in [-1.5, 0.5] leaves the joint limits of q1, [-1, 1] (by 0.5 below the lower limit)",
        "workspace q2 in [0.4, 2.6] leaves the joint limits of q2, [0.2, 2.5] (by 0.1 above the upper limit)",
    )
    lines = report.format().splitlines()
    # right under the workspace line, and they fail nothing
    assert lines[1] == "  [WARN] " + report.warnings[0] and lines[2] == "  [WARN] " + report.warnings[1]
    assert report.ok and lines[-1] == "result: all properties hold"


def test_a_workspace_inside_the_limits_and_the_default_workspace_do_not_warn(tmp_path):
    inside = write(tmp_path, "in.yaml", TWO_R + "workspace: {q1: [-1, 0.5], q2: [0.2, 2.5]}\n")
    assert "[WARN]" not in hapticgen.verify(hapticgen.derive(inside), samples=40).format()
    # no workspace: the box of the limits, inside them by construction
    dev = hapticgen.load_device(write(tmp_path, "default.yaml", TWO_R.replace("task:", "#")))
    assert dev.workspace.origin == "joint limits" and limit_warnings(dev) == ()
    # bounds read from decimal text sit on the limits, not past them
    dev = hapticgen.load_device(write(tmp_path, "deg.yaml", TWO_R.replace("[-1, 1]", "[-45*pi/180, 45*pi/180]")
                                      + "workspace: {q1: [-0.7853981633974483, 0.7853981633974483], q2: [1, 2]}\n"))
    assert box_limit_warnings(dev) == []


def test_a_urdf_limit_is_checked_through_the_yaml_wrapper(tmp_path):
    inertial = ('<inertial><origin xyz="0.1 0 0"/><mass value="1"/>'
                '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>')
    urdf = ('<robot name="r"><link name="base"/>'
            f'<link name="l1">{inertial}</link><link name="l2">{inertial}</link>'
            '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>'
            '<limit lower="-2" upper="2" effort="1" velocity="1"/></joint>'
            '<joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/><origin xyz="0.2 0 0"/>'
            '<axis xyz="0 0 1"/></joint></robot>')
    write(tmp_path, "r.urdf", urdf)
    p = write(tmp_path, "r.yaml", "name: r\nurdf: r.urdf\nworkspace: {j1: [-2.5, 1], j2: [-4, 4]}\n")
    # j2 is continuous: no position limits, nothing to leave
    assert limit_warnings(hapticgen.load_device(p)) == (
        "workspace j1 in [-2.5, 1] leaves the joint limits of j1, [-2, 2] (by 0.5 below the lower limit)",)


def test_the_puma560_mirror_workspace_would_have_been_flagged(tmp_path):
    """The box the built-in had before issue 17 (q2, q3 mirrored) against its published limits."""
    text = (DEVICES / "puma560.yaml").read_text()
    old = ("workspace: {q1: [-2.8, 2.8], q2: [-3.9, 0.7], q3: [-0.8, 3.9], q4: [-1.9, 2.9], q5: [-1.7, 1.7], "
           "q6: [-4.6, 4.6]}\n")
    dev = hapticgen.load_device(write(tmp_path, "mirror.yaml", text[:text.index("\nworkspace:") + 1] + old))
    lim = {k: (a * math.pi / 180, b * math.pi / 180) for k, (a, b) in
           {"q1": (-160, 160), "q2": (-45, 225), "q3": (-225, 45)}.items()}
    warn = limit_warnings(dev)
    assert len(warn) == 3
    assert warn[1] == (f"workspace q2 in [-3.9, 0.7] leaves the joint limits of q2, [{lim['q2'][0]:.6g}, "
                       f"{lim['q2'][1]:.6g}] (by {lim['q2'][0] + 3.9:.6g} below the lower limit)")
    assert warn[2].startswith("workspace q3 in [-0.8, 3.9] leaves the joint limits of q3, [-3.92699, 0.785398]")
    assert warn[0].endswith(f"(by {lim['q1'][0] + 2.8:.6g} below the lower limit and by "
                            f"{2.8 - lim['q1'][1]:.6g} above the upper limit)")
    # and the built-in itself, with the published limits as its workspace, does not warn
    assert limit_warnings(hapticgen.load_device("puma560")) == ()


def test_sampled_joints_count_revolute_angles_modulo_two_pi(tmp_path):
    dev = hapticgen.load_device(write(tmp_path, "task.yaml", TWO_R + "workspace: {x: [0.2, 0.3], y: [0.1, 0.2]}\n"))
    assert box_limit_warnings(dev) == []     # a task-space box has no joint intervals
    inside = [np.array([0.5, 1.0]), np.array([0.5 + 2 * math.pi, 1.0 - 4 * math.pi])]
    assert sample_limit_warnings(dev, ["q1", "q2"], inside) == []
    samples = inside + [np.array([1.2, 2.4]), np.array([-1.3, 3.0])]
    assert sample_limit_warnings(dev, ["q1", "q2"], samples) == [
        "joint q1 (independent) leaves its limits [-1, 1] at 2 of 4 workspace samples (values in [-1.3, 6.78319])",
        "joint q2 (independent) leaves its limits [0.2, 2.5] at 1 of 4 workspace samples "
        "(values in [-11.5664, 3])"]
    # nothing to check: the samples are not even read
    dev0 = hapticgen.load_device(write(tmp_path, "free.yaml", TWO_R.replace(", limits: [-1, 1]", "")
                                       .replace(", limits: [0.2, 2.5]", "")))

    def never():
        raise AssertionError("samples read")
        yield
    assert sample_limit_warnings(dev0, ["q1", "q2"], never()) == []


def test_the_passive_joints_of_a_closed_chain_are_checked_over_the_samples(tmp_path):
    """Pantograph with limits [-2, 2] on its passive elbows and [2, 3.2] on q1; over its task-space workspace
    the elbows reach |q| = 2.09 (the elbow angle at the workspace's far corners) and q1 1.74..3.12."""
    text = (DEVICES / "pantograph.yaml").read_text().replace("damping: 0.0005}", "damping: 0.0005, limits: [-2, 2]}")
    text = text.replace("axis: [0, 0, 1], damping: 0.002}", "axis: [0, 0, 1], damping: 0.002, limits: [2, 3.2]}", 1)
    dyn = hapticgen.derive(write(tmp_path, "panto.yaml", text), cache=False)
    f = dyn.joint.numeric()
    report = hapticgen.verify(dyn, samples=60)
    names = [str(s) for s in dyn.kinematics.tree]
    qs = workspace_samples(dyn, f, np.random.default_rng(0), 60, check=False)
    tree = np.array([f.tree(q) for q in qs])
    expect = []
    for k, nm, (lo, hi) in ((0, "q1", (2, 3.2)), (1, "q2", (-2, 2)), (3, "q4", (-2, 2))):
        out = int(np.sum((tree[:, k] < lo) | (tree[:, k] > hi)))   # every angle here lies within (-pi, pi]
        assert out > 0
        role = "independent" if nm == "q1" else "passive"
        expect.append(f"joint {nm} ({role}) leaves its limits [{lo}, {hi}] at {out} of {len(qs)} workspace samples "
                      f"(values in [{tree[:, k].min():.6g}, {tree[:, k].max():.6g}])")
    assert names == ["q1", "q2", "q3", "q4"] and list(report.warnings) == expect
    assert all(f"  [WARN] {w}" in report.format() for w in expect)
