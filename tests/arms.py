"""Random haptic arms for the tests: serial 2R (horizontal plane) and 3R (yaw, shoulder, elbow) URDFs.

Proportions of desktop haptic arms: links 0.1 to 0.3 m, 0.05 to 0.6 kg with the centre of mass 30 to 70 %
along the link and slightly off its axis, slender-rod inertias, joint damping 0.005 to 0.05 N m s.  The
YAML wrapper declares the task point at the tip and a workspace of elbow-bent configurations (clear of the
stretched-arm singularity).  Nothing here uses hapticgen.
"""

from __future__ import annotations

import pathlib

import numpy as np


def _link(name: str, length: float, mass: float, com: float, off: tuple, axis: str) -> str:
    """A link along ``axis`` (x: in the plane of its joint's rotation) with a slender-rod inertia."""
    i_long = mass * 0.01 ** 2 / 2 + 1e-6
    i_perp = mass * length ** 2 / 12 + 1e-6
    inertia = f'ixx="{i_long:.8f}" iyy="{i_perp:.8f}" izz="{i_perp:.8f}"'
    return (f'<link name="{name}"><inertial><origin xyz="{com * length:.6f} {off[0]:.6f} {off[1]:.6f}" rpy="0 0 0"/>'
            f'<mass value="{mass:.6f}"/><inertia {inertia} ixy="0" ixz="0" iyz="0"/></inertial></link>')


def _joint(name: str, parent: str, child: str, xyz: tuple, axis: tuple, damping: float) -> str:
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz[0]:.6f} {xyz[1]:.6f} {xyz[2]:.6f}" rpy="0 0 0"/>'
            f'<axis xyz="{axis[0]} {axis[1]} {axis[2]}"/><limit lower="-3" upper="3" effort="5" velocity="10"/>'
            f'<dynamics damping="{damping:.6f}" friction="0"/></joint>')


def haptic_arm(rng: np.random.Generator, n: int, directory: pathlib.Path, name: str) -> pathlib.Path:
    """Write ``name.urdf`` and ``name.yaml`` (n = 2 or 3) into ``directory``; returns the YAML's path."""
    lengths = rng.uniform(0.1, 0.3, n)
    masses = rng.uniform(0.05, 0.6, n)
    coms = rng.uniform(0.3, 0.7, n)
    offs = rng.uniform(-0.01, 0.01, (n, 2))
    damp = rng.uniform(0.005, 0.05, n)
    links, joints = ['<link name="base"/>'], []
    if n == 2:   # planar, both axes along z, links along x
        parents, axes = ["base", "l1"], [(0, 0, 1), (0, 0, 1)]
        origins = [(0.0, 0.0, 0.0), (lengths[0], 0.0, 0.0)]
        task, axes_task = [lengths[1], 0, 0], "[x, y]"
        ws = "{q1: [-1.2, 1.2], q2: [0.5, 2.2]}"
        hand = "{mass: [0.1, 0.1], damping: [2.0, 2.0], stiffness: [0.0, 0.0]}"
    else:        # yaw about z, then shoulder and elbow about y, links along x
        parents, axes = ["base", "l1", "l2"], [(0, 0, 1), (0, 1, 0), (0, 1, 0)]
        origins = [(0.0, 0.0, 0.0), (0.0, 0.0, 0.05), (lengths[1], 0.0, 0.0)]
        lengths[0] = 0.05
        task, axes_task = [lengths[2], 0, 0], "[x, y, z]"
        ws = "{q1: [-0.8, 0.8], q2: [-0.9, -0.2], q3: [0.6, 2.0]}"
        hand = "{mass: [0.1, 0.1, 0.1], damping: [2.0, 2.0, 2.0], stiffness: [0.0, 0.0, 0.0]}"
    for i in range(n):
        links.append(_link(f"l{i + 1}", lengths[i], masses[i], coms[i], tuple(offs[i]), "x"))
        joints.append(_joint(f"q{i + 1}", parents[i], f"l{i + 1}", origins[i], axes[i], damp[i]))
    urdf = directory / f"{name}.urdf"
    urdf.write_text(f'<robot name="{name}">' + "".join(links) + "".join(joints) + "</robot>")
    yaml = directory / f"{name}.yaml"
    yaml.write_text(f"name: {name}\ndescription: random {n}R haptic arm (test)\nurdf: {name}.urdf\n"
                    f"task: {{link: l{n}, point: [{task[0]:.6f}, 0, 0], axes: {axes_task}}}\n"
                    f"workspace: {ws}\nhand: {hand}\n")
    return yaml


#: The five arms of tests/test_random_arms.py and of the benchmarks' ``--random-arms``: their sizes and seed.
ARMS, SEED = (2, 2, 3, 2, 3), 15


def random_arms(directory: pathlib.Path) -> list:
    """Write the five arms (:data:`ARMS`, seeded with :data:`SEED`) as ``arm0`` .. ``arm4`` into ``directory``;
    returns their YAML paths."""
    rng = np.random.default_rng(SEED)
    return [haptic_arm(rng, n, directory, f"arm{i}") for i, n in enumerate(ARMS)]
