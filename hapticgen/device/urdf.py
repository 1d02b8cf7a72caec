"""URDF loader: revolute, continuous, prismatic and fixed joints.

Joint origins with rpy, arbitrary axes, inertials with offset and rotated
frames and full inertia tensors, and ``<dynamics damping friction>`` are
read.  Gravity defaults to -9.81 m/s^2 along base z.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import TYPE_CHECKING

from ..errors import DeviceError
from .assemble import assemble, check_joint_type
from .model import Body, Device, Inertial, Joint
from .values import exact, exact_vector, real, rpy_matrix, transform, unit_axis

if TYPE_CHECKING:
    import os


def _origin(elem, where: str, symbols: dict, problems: list):
    o = elem.find("origin") if elem is not None else None
    xyz = (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()
    rpy = (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split()
    pxyz = exact_vector(xyz, 3, symbols, f"{where} origin xyz", problems)
    prpy = exact_vector(rpy, 3, symbols, f"{where} origin rpy", problems)
    return transform(pxyz, rpy_matrix(prpy, f"{where} origin rpy", problems))


def parse_urdf(text: str, source: str, symbols: dict | None = None, problems: list | None = None) -> dict:
    """Parse URDF text into loose parts (bodies, joints, name) for :func:`assemble`.

    Parameters
    ----------
    text : str
        URDF XML.
    source : str
        File name used in messages.
    symbols : dict, optional
        Declared parameter symbols (when wrapped by a YAML file).
    problems : list, optional
        Collected problems are appended here.
    """
    symbols = symbols or {}
    problems = problems if problems is not None else []
    try:
        robot = ET.fromstring(text)
    except ET.ParseError as exc:
        raise DeviceError(source, [f"not well-formed XML: {exc}"]) from None
    if robot.tag != "robot":
        raise DeviceError(source, [f"root element must be <robot>, found <{robot.tag}>"])
    bodies = []
    for link in robot.findall("link"):
        name = link.get("name")
        if not name:
            problems.append("a <link> has no name attribute")
            continue
        inert = link.find("inertial")
        inertial = None
        if inert is not None:
            where = f"link '{name}' inertial"
            before = len(problems)
            com = _origin(inert, where, symbols, problems)
            m = inert.find("mass")
            if m is None or m.get("value") is None:
                problems.append(f"{where}: <mass value=...> is missing")
                mass = exact(0.0, symbols, where, [])
            else:
                mass = exact(m.get("value"), symbols, f"{where} mass", problems)
            i = inert.find("inertia")
            keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
            if i is None:
                problems.append(f"{where}: <inertia> is missing")
                inertia = tuple(exact(0.0, symbols, where, []) for _ in keys)
            else:
                inertia = tuple(exact(i.get(k, "0"), symbols, f"{where} inertia {k}", problems) for k in keys)
            # unreadable values: no physical checks of the placeholders
            inertial = Inertial(mass=mass, com=com, inertia=inertia) if len(problems) == before else None
        bodies.append(Body(name=name, inertial=inertial))
    joints = []
    for j in robot.findall("joint"):
        name = j.get("name") or "<unnamed>"
        where = f"joint '{name}'"
        jtype = check_joint_type(name, j.get("type", "<missing>"), problems)
        parent = j.find("parent")
        child = j.find("child")
        if parent is None or parent.get("link") is None:
            problems.append(f"{where}: <parent link=...> is missing")
        if child is None or child.get("link") is None:
            problems.append(f"{where}: <child link=...> is missing")
        ax = j.find("axis")
        axis = exact_vector((ax.get("xyz", "1 0 0") if ax is not None else "1 0 0").split(), 3, symbols,
                            f"{where} axis", problems)
        dyn = j.find("dynamics")
        damping = real(dyn.get("damping", 0.0), f"{where} dynamics damping", problems) if dyn is not None else 0.0
        friction = real(dyn.get("friction", 0.0), f"{where} dynamics friction", problems) if dyn is not None else 0.0
        lim = j.find("limit")
        limits = None
        if lim is not None and j.get("type") != "continuous" and "lower" in lim.attrib and "upper" in lim.attrib:
            limits = tuple(real(lim.get(k), f"{where} limit {k}", problems) for k in ("lower", "upper"))
        joints.append(
            Joint(
                name=name,
                type=jtype,
                parent=parent.get("link") if parent is not None else "",
                child=child.get("link") if child is not None else "",
                origin=_origin(j, where, symbols, problems),
                axis=unit_axis(axis, f"{where} axis", problems) if jtype != "fixed" else (0, 0, 1),
                damping=damping,
                friction=friction,
                limits=limits,
            )
        )
    return {"name": robot.get("name", "robot"), "bodies": bodies, "joints": joints}


def load_urdf(path: str | os.PathLike, text: str | None = None) -> Device:
    """Load a URDF file as a :class:`~hapticgen.device.model.Device`."""
    source = str(path)
    if text is None:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    problems: list = []
    parts = parse_urdf(text, source, problems=problems)
    return assemble(source=source, problems=problems, **parts)
