"""URDF loader: revolute, continuous, prismatic, fixed and mimic joints.

Joint origins with rpy, arbitrary axes, inertials with offset and rotated
frames and full inertia tensors, ``<dynamics damping friction>``, ``<limit
lower upper>`` and ``<mimic joint multiplier offset>`` are read.  Every element
read is checked against :data:`~hapticgen.device.schema.URDF` (unknown
attributes and elements, missing required attributes, repeated elements);
the elements that do not change the dynamics (``<visual>``, ``<collision>``,
``<material>``, ``<gazebo>``, ``<transmission>``, ...) are accepted and
ignored.  Gravity defaults to -9.81 m/s^2 along base z.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import TYPE_CHECKING

import sympy as sp

from ..errors import DeviceError
from .assemble import assemble, check_joint_type
from .model import Body, Device, Inertial, Joint, Mimic
from .reading import UnreadableFile, read_text
from .schema import check_element
from .values import exact, exact_vector, nonnegative, real, rpy_matrix, transform, unit_axis

if TYPE_CHECKING:
    import os

_INERTIA = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def _origin(elem, where: str, symbols: dict, problems: list):
    o = elem.find("origin") if elem is not None else None
    if o is not None:
        check_element(o, f"{where} <origin>", problems)
    xyz = (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()
    rpy = (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split()
    pxyz = exact_vector(xyz, 3, symbols, f"{where} origin xyz", problems)
    prpy = exact_vector(rpy, 3, symbols, f"{where} origin rpy", problems)
    return transform(pxyz, rpy_matrix(prpy, f"{where} origin rpy", problems))


def _inertial(inert, where: str, symbols: dict, problems: list) -> Inertial | None:
    """The ``<inertial>`` of a link, or None after a problem (no physical checks of placeholders)."""
    check_element(inert, f"{where} <inertial>", problems)
    where = f"{where} inertial"
    before = len(problems)
    com = _origin(inert, where, symbols, problems)
    m = inert.find("mass")
    if m is None:
        problems.append(f"{where}: <mass value=...> is missing")
        mass = sp.Integer(0)
    else:
        check_element(m, f"{where} <mass>", problems)
        mass = exact(m.get("value"), symbols, f"{where} mass", problems) if "value" in m.attrib else sp.Integer(0)
    i = inert.find("inertia")
    if i is None:
        problems.append(f"{where}: <inertia> is missing")
        inertia = tuple(sp.Integer(0) for _ in _INERTIA)
    else:
        check_element(i, f"{where} <inertia>", problems)
        inertia = tuple(exact(i.get(k), symbols, f"{where} inertia {k}", problems) if k in i.attrib
                        else sp.Integer(0) for k in _INERTIA)
    return Inertial(mass=mass, com=com, inertia=inertia) if len(problems) == before else None


def _link(link, index: int, symbols: dict, problems: list) -> Body | None:
    """A ``<link>`` as a body (None without a name: reported)."""
    name = link.get("name")
    where = f"link '{name}'" if name else f"<link> number {index + 1}"
    check_element(link, where, problems)
    if not name:
        return None
    inert = link.find("inertial")
    return Body(name=name, inertial=_inertial(inert, where, symbols, problems) if inert is not None else None)


def _number(elem, key: str, default: str, symbols: dict, where: str, problems: list) -> sp.Expr:
    """An attribute read as an exact number (:func:`exact`) that may not use parameters."""
    value = exact(elem.get(key, default), symbols, f"{where} {key}", problems)
    if value.free_symbols:
        problems.append(f"{where} {key}: expected a number (parameters cannot be used here), found {value}")
        return sp.Integer(0)
    return value


def _mimic(j, where: str, symbols: dict, problems: list) -> Mimic | None:
    """The joint's ``<mimic joint multiplier offset>``, or None (checked further by :func:`assemble`)."""
    mi = j.find("mimic")
    if mi is None:
        return None
    check_element(mi, f"{where} <mimic>", problems)
    if not mi.get("joint"):
        return None
    return Mimic(joint=mi.get("joint"), multiplier=_number(mi, "multiplier", "1", symbols, f"{where} mimic", problems),
                 offset=_number(mi, "offset", "0", symbols, f"{where} mimic", problems))


def _limits(j, where: str, problems: list) -> tuple | None:
    """``(lower, upper)`` of ``<limit>`` (a missing one is 0, as in URDF), or None without either."""
    lim = j.find("limit")
    if lim is None:
        return None
    check_element(lim, f"{where} <limit>", problems)
    if j.get("type") == "continuous" or not ({"lower", "upper"} & set(lim.attrib)):
        return None
    return tuple(real(lim.get(k, "0"), f"{where} limit {k}", problems) for k in ("lower", "upper"))


def _link_of(j, role: str, where: str, problems: list) -> str:
    """The ``link`` attribute of the joint's ``<parent>`` or ``<child>`` ("" if missing: reported)."""
    e = j.find(role)
    if e is None:
        problems.append(f"{where}: <{role} link=...> is missing")
        return ""
    check_element(e, f"{where} <{role}>", problems)
    return e.get("link") or ""


def _joint(j, index: int, symbols: dict, problems: list) -> Joint:
    """A ``<joint>`` (its structure is checked by :func:`assemble`)."""
    name = j.get("name") or "<unnamed>"
    where = f"joint '{name}'" if j.get("name") else f"<joint> number {index + 1}"
    check_element(j, where, problems)
    raw = j.get("type")
    jtype = check_joint_type(name, raw, problems) if raw is not None else "fixed"
    parent, child = _link_of(j, "parent", where, problems), _link_of(j, "child", where, problems)
    ax = j.find("axis")
    if ax is not None:
        check_element(ax, f"{where} <axis>", problems)
    axis = exact_vector((ax.get("xyz", "1 0 0") if ax is not None else "1 0 0").split(), 3, symbols,
                        f"{where} axis", problems)
    dyn = j.find("dynamics")
    damping = friction = 0.0
    if dyn is not None:
        check_element(dyn, f"{where} <dynamics>", problems)
        damping = nonnegative(dyn.get("damping", 0.0), f"{where} dynamics damping", problems)
        friction = nonnegative(dyn.get("friction", 0.0), f"{where} dynamics friction", problems)
    return Joint(name=name, type=jtype, parent=parent, child=child, origin=_origin(j, where, symbols, problems),
                 axis=unit_axis(axis, f"{where} axis", problems) if jtype != "fixed" else (0, 0, 1),
                 damping=damping, friction=friction, limits=_limits(j, where, problems),
                 mimic=_mimic(j, where, symbols, problems))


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

    Returns
    -------
    dict
        ``name``, ``bodies`` (list of Body) and ``joints`` (list of Joint).

    Raises
    ------
    DeviceError
        At once for text that is not well-formed XML or whose root is not ``<robot>``.
    """
    symbols = symbols or {}
    problems = problems if problems is not None else []
    try:
        robot = ET.fromstring(text)
    except ET.ParseError as exc:
        raise DeviceError(source, [f"not well-formed XML: {exc}"]) from None
    if robot.tag != "robot":
        raise DeviceError(source, [f"root element must be <robot>, found <{robot.tag}>"])
    check_element(robot, "<robot>", problems)
    bodies = [b for i, lk in enumerate(robot.findall("link")) if (b := _link(lk, i, symbols, problems)) is not None]
    joints = [_joint(j, i, symbols, problems) for i, j in enumerate(robot.findall("joint"))]
    return {"name": robot.get("name", "robot"), "bodies": bodies, "joints": joints}


def load_urdf(path: str | os.PathLike, text: str | None = None) -> Device:
    """Load a URDF file as a :class:`~hapticgen.device.model.Device`.

    Parameters
    ----------
    path : str or os.PathLike
        The file (read by :func:`~hapticgen.device.reading.read_text` unless ``text`` is given).
    text : str, optional
        Its text, already read.

    Raises
    ------
    DeviceError
        Naming the file and every problem found, or why the file cannot be read.
    """
    source = str(path)
    if text is None:
        try:
            text = read_text(path)
        except UnreadableFile as exc:
            raise DeviceError(source, [f"cannot read the file: {exc}"]) from None
    problems: list = []
    parts = parse_urdf(text, source, problems=problems)
    return assemble(source=source, problems=problems, **parts)
