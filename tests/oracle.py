"""Independent oracles for the tests: Pinocchio models and random URDF chains.

Nothing here uses hapticgen's symbolic derivation: Pinocchio models are
built from URDF text or directly from the loaded Device tree.
"""

from __future__ import annotations

import numpy as np


def rpy_to_R(r, p, y):
    cr, sr, cp, sp_, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    Ry = np.array([[cp, 0, sp_], [0, 1, 0], [-sp_, 0, cp]])
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return Rz @ Ry @ Rx


def random_urdf(
    rng, n: int, name: str = "chain", kinds=("revolute", "continuous", "prismatic"), with_fixed: bool = True
) -> str:
    """A random serial chain: offsets, rotated inertials, arbitrary axes, full inertia tensors."""
    links, joints = ['<link name="base"/>'], []
    parent = "base"
    kinds = list(kinds)
    for i in range(n):
        kind = kinds[i % len(kinds)]
        child = f"l{i + 1}"
        m = rng.uniform(0.2, 3.0)
        # physically consistent inertia: principal moments from a box, random rotation
        a, b, c = rng.uniform(0.02, 0.3, 3)
        pm = m / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
        Rr = rpy_to_R(*rng.uniform(-np.pi, np.pi, 3))
        com_rpy = rng.uniform(-np.pi, np.pi, 3)
        Icom = np.diag(pm)
        # the URDF inertia is given in the (rotated) inertial frame
        Icom = Rr @ Icom @ Rr.T
        com = rng.uniform(-0.2, 0.2, 3)
        links.append(
            f'<link name="{child}"><inertial><origin xyz="{com[0]:.6f} {com[1]:.6f} {com[2]:.6f}" '
            f'rpy="{com_rpy[0]:.6f} {com_rpy[1]:.6f} {com_rpy[2]:.6f}"/><mass value="{m:.6f}"/>'
            f'<inertia ixx="{Icom[0, 0]:.8f}" ixy="{Icom[0, 1]:.8f}" ixz="{Icom[0, 2]:.8f}" '
            f'iyy="{Icom[1, 1]:.8f}" iyz="{Icom[1, 2]:.8f}" izz="{Icom[2, 2]:.8f}"/></inertial></link>'
        )
        xyz = rng.uniform(-0.3, 0.3, 3)
        rpy = rng.uniform(-np.pi, np.pi, 3)
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        if i == 0:
            axis = np.array([0.0, 0.0, 1.0])
        limit = '<limit lower="-3" upper="3" effort="10" velocity="5"/>' if kind != "continuous" else ""
        joints.append(
            f'<joint name="j{i + 1}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz[0]:.6f} {xyz[1]:.6f} {xyz[2]:.6f}" rpy="{rpy[0]:.6f} {rpy[1]:.6f} {rpy[2]:.6f}"/>'
            f'<axis xyz="{axis[0]:.6f} {axis[1]:.6f} {axis[2]:.6f}"/>{limit}'
            f'<dynamics damping="0.1" friction="0.0"/></joint>'
        )
        parent = child
        if with_fixed and i == 0:
            # a fixed sub-body with its own mass on the first link
            links.append(
                '<link name="tool_mount"><inertial><origin xyz="0.05 0.02 -0.01" rpy="0.3 0.1 -0.2"/>'
                '<mass value="0.4"/><inertia ixx="0.001" ixy="0.0001" ixz="0" iyy="0.002" iyz="0" izz="0.0015"/>'
                "</inertial></link>"
            )
            joints.append(
                '<joint name="mount" type="fixed"><parent link="l1"/><child link="tool_mount"/>'
                '<origin xyz="0.1 0 0.05" rpy="0 0.5 0"/></joint>'
            )
    return f'<robot name="{name}">' + "".join(links) + "".join(joints) + "</robot>"


def pin_config(model, q: np.ndarray) -> np.ndarray:
    """Map one angle/length per joint to Pinocchio's q (continuous joints use cos, sin)."""
    import pinocchio as pin

    out = pin.neutral(model)
    for k, jm in enumerate(model.joints[1:]):
        if jm.nq == 2:
            out[jm.idx_q : jm.idx_q + 2] = [np.cos(q[k]), np.sin(q[k])]
        else:
            out[jm.idx_q] = q[k]
    return out


def pin_model_from_device(device):
    """A Pinocchio model built directly from a Device tree (no symbolic code involved); drives as armature."""
    import pinocchio as pin

    vals = device.parameter_values()

    def f(x):
        return float(x.subs(vals)) if hasattr(x, "subs") else float(x)

    def se3(tr):
        return pin.SE3(np.array([f(x) for x in tr.R]).reshape(3, 3), np.array([f(x) for x in tr.p]))

    model = pin.Model()
    model.gravity.linear = np.array(device.gravity)
    # body name -> (pinocchio joint id, placement of the body frame in that joint frame)
    frame = {device.root: (0, pin.SE3.Identity())}
    for j in device.joints:
        pid, pplace = frame[j.parent]
        axis = np.array([f(a) for a in j.axis])
        if j.type == "fixed":
            frame[j.child] = (pid, pplace * se3(j.origin) * se3(j.post))
        else:
            jm = (
                pin.JointModelRevoluteUnaligned(axis)
                if j.type == "revolute"
                else pin.JointModelPrismaticUnaligned(axis)
            )
            jid = model.addJoint(pid, jm, pplace * se3(j.origin), j.name)
            frame[j.child] = (jid, se3(j.post))
        body = device.body(j.child)
        if body.inertial is not None:
            jid, place = frame[j.child]
            it = body.inertial
            Rc = np.array([f(x) for x in it.com.R]).reshape(3, 3)
            ixx, ixy, ixz, iyy, iyz, izz = (f(x) for x in it.inertia)
            Ic = Rc @ np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]) @ Rc.T
            inertia = pin.Inertia(f(it.mass), np.array([f(x) for x in it.com.p]), Ic)
            model.appendBodyToJoint(jid, place.act(inertia), pin.SE3.Identity())
    # drive trains: the reflected rotor inertia N^2 I_m on the joint's diagonal is Pinocchio's armature
    armature = np.zeros(model.nv)
    for j in device.joints:
        drive = getattr(j, "drive", None)
        if drive is not None and drive.inertia is not None:
            armature[model.joints[model.getJointId(j.name)].idx_v] = f(drive.inertia)
    model.armature = armature
    return model


def pin_dynamics(model, q, qd):
    """(M, C(q, qd) qd, G) from crba, nonLinearEffects and computeGeneralizedGravity."""
    import pinocchio as pin

    data = model.createData()
    qp = pin_config(model, q)
    M = pin.crba(model, data, qp)
    M = np.triu(M) + np.triu(M, 1).T
    nle = pin.nonLinearEffects(model, data, qp, qd)
    G = pin.computeGeneralizedGravity(model, data, qp)
    return M, nle - G, G
