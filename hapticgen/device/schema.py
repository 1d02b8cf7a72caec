"""The keys of every mapping of the YAML device format and the URDF elements read, and the checks that report
the others.

Each schema maps a key to the kind of value it holds.  :func:`check_mapping` reports unknown keys
(with the closest valid key), missing required keys and values of the wrong kind for ``NAME``,
``TEXT``, ``MAPPING``, ``LIST`` and ``NAMES``; numbers (``VALUE``, ``VALUES``) are checked where they
are converted (:func:`~hapticgen.device.values.exact` and :func:`~hapticgen.device.values.real`),
so that each problem is reported once.  :func:`check_element` does the same for one URDF element: unknown
attributes, missing required ones, unknown or repeated child elements (:data:`URDF`).  The formats themselves
are documented in ``docs/device-format.md``.
"""

from __future__ import annotations

import difflib
import math
import reprlib
from collections.abc import Iterable
from dataclasses import dataclass

NAME = "a name (string)"
TEXT = "a text (string)"
VALUE = "a number or expression"
VALUES = "a list of numbers"
MAPPING = "a mapping"
LIST = "a list"
NAMES = "a list of names"

INERTIAL = {"mass": VALUE, "com": VALUES, "com_rpy": VALUES, "inertia": VALUES}
FRICTION = {"damping": VALUE, "friction": VALUE, "limits": VALUES, "mimic": MAPPING, "drive": MAPPING}

TOP = {
    "name": NAME, "description": TEXT, "gravity": VALUES, "parameters": MAPPING, "urdf": NAME, "dh": LIST,
    "mdh": LIST, "base": NAME, "links": LIST, "joints": LIST, "loops": LIST, "actuated": NAMES,
    "coordinates": NAMES,
    "assembly": MAPPING, "task": MAPPING, "workspace": MAPPING, "hand": MAPPING, "drives": MAPPING,
    "transmission": MAPPING,
}
LINK = {"name": NAME, **INERTIAL}
JOINT = {"name": NAME, "type": NAME, "parent": NAME, "child": NAME, "xyz": VALUES, "rpy": VALUES, "axis": VALUES,
         **FRICTION}
DH_ROW = {"joint": NAME, "type": NAME, "a": VALUE, "alpha": VALUE, "d": VALUE, "theta": VALUE, "link": NAME,
          **INERTIAL, **FRICTION}
LOOP = {"name": NAME, "a": MAPPING, "b": MAPPING, "axes": LIST}
LOOP_END = {"link": NAME, "point": VALUES}
TASK = {"link": NAME, "point": VALUES, "axes": LIST}
HAND = {"mass": VALUES, "damping": VALUES, "stiffness": VALUES, "mass_min": VALUES, "mass_max": VALUES}
PARAMETER = {"nominal": VALUE, "min": VALUE, "max": VALUE}
MIMIC = {"joint": NAME, "multiplier": VALUE, "offset": VALUE}
#: A joint's drive train (``drive:`` of a joint or DH row, an entry of the top-level ``drives:``).
DRIVE = {"rotor_inertia": VALUE, "ratio": VALUE, "reflected_inertia": VALUE, "damping": VALUE, "friction": VALUE,
         "torque_constant": VALUE, "current_max": VALUE}


@dataclass(frozen=True)
class Element:
    """What the URDF loader reads of one element.

    Attributes
    ----------
    attributes : tuple of str
        Its valid attributes (the others are reported).
    required : tuple of str
        The attributes it must have.
    children : tuple of str
        The child elements read (each at most once, but for the ``<link>`` and ``<joint>`` of ``<robot>``).
    ignored : tuple of str
        Child elements accepted and ignored, unchecked: they do not change the dynamics.
    """

    attributes: tuple = ()
    required: tuple = ()
    children: tuple = ()
    ignored: tuple = ()


_INERTIA = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
#: The URDF elements the loader reads.  Any other child of these is reported (with the closest valid name), and
#: so are the children of the ignored elements' parents that are neither read nor ignored.
URDF = {
    "robot": Element(("name", "version"), (), ("link", "joint"),
                     ("material", "gazebo", "transmission", "ros2_control", "sensor")),
    "link": Element(("name",), ("name",), ("inertial",), ("visual", "collision")),
    "inertial": Element((), (), ("origin", "mass", "inertia")),
    "origin": Element(("xyz", "rpy")),
    "mass": Element(("value",), ("value",)),
    "inertia": Element(_INERTIA, _INERTIA),
    "joint": Element(("name", "type"), ("name", "type"),
                     ("parent", "child", "origin", "axis", "limit", "dynamics", "mimic"),
                     ("calibration", "safety_controller")),
    "parent": Element(("link",), ("link",)),
    "child": Element(("link",), ("link",)),
    "axis": Element(("xyz",)),
    "limit": Element(("lower", "upper", "effort", "velocity")),
    "dynamics": Element(("damping", "friction")),
    "mimic": Element(("joint", "multiplier", "offset"), ("joint",)),
}
#: URDF joint types and what the loader makes of them (``None``: refused, with the reason).
URDF_JOINT_TYPES = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic", "fixed": "fixed",
                    "floating": None, "planar": None}
_XACRO = ("{http://www.ros.org/wiki/xacro}", "{http://ros.org/wiki/xacro}")

_TYPES = {NAME: str, TEXT: str, MAPPING: dict, LIST: list, NAMES: list}


def suggest(key: object, valid: Iterable, form: str = "'{}'") -> str:
    """``", did you mean 'inertia'?"`` for the closest valid key, or ``""``; ``form`` quotes it (``"<{}>"``)."""
    close = difflib.get_close_matches(str(key), [str(v) for v in valid], n=1, cutoff=0.6)
    return f", did you mean {form.format(close[0])}?" if close else ""


def int_text(value: int) -> str:
    """An integer for a message: in full up to 30 digits, else as ``1.234e+400`` (never ``str`` of a huge int,
    which Python refuses beyond 4300 digits, nor a float, which overflows beyond 1e308)."""
    if abs(value) < 10**30:
        return str(value)
    sign = "-" if value < 0 else ""
    if value.bit_length() < 14000:          # about 4200 digits: str() is allowed
        digits = str(abs(value))
        return f"{sign}{digits[0]}.{digits[1:4]}e+{len(digits) - 1}"
    return f"{sign}about 1e+{math.floor(math.log10(abs(value)))}"


class _BoundedRepr(reprlib.Repr):
    """``reprlib`` with safe integers: a found value is shown without building its whole ``repr`` (a YAML
    alias can make a small file hold a list of millions of values)."""

    def __init__(self) -> None:
        super().__init__()
        self.maxlevel, self.maxlist, self.maxdict, self.maxstring, self.maxother = 3, 8, 6, 60, 60

    def repr_int(self, x: int, level: int) -> str:
        return int_text(x)


_REPR = _BoundedRepr()


def shown(value: object, limit: int = 200) -> str:
    """The ``repr`` of a found value for a message, at most about ``limit`` characters.

    Built without the value's whole ``repr``: a long string is cut first, a list or mapping is shown by
    :mod:`reprlib` (a few entries and levels), a huge integer as ``1.234e+400``.
    """
    if isinstance(value, str):
        text = repr(value[:limit])
        return text if len(value) <= limit and len(text) <= limit else \
            text[:limit] + f"... ({len(value)} characters)"
    if isinstance(value, int) and not isinstance(value, bool):
        return int_text(value)
    text = _REPR.repr(value)
    return text if len(text) <= limit else text[:limit] + "..."


def kind_of(value: object) -> str:
    """A short description of a found value for messages: its type and (shortened) repr (:func:`shown`)."""
    return f"{type(value).__name__} {shown(value, 60)}"


def check_mapping(value: object, schema: dict, where: str, problems: list, required: tuple = ()) -> bool:
    """Report what in ``value`` does not follow ``schema``.

    Parameters
    ----------
    value : object
        The mapping read from the file.
    schema : dict
        Valid keys mapped to the kind of value each holds (``NAME``, ``VALUE``...).
    where : str
        Key path of ``value`` for messages (``links[1]``, ``loops[0].a``).
    problems : list of str
        Problems are appended here.
    required : tuple of str
        Keys that must be present.

    Returns
    -------
    bool
        Whether ``value`` is a mapping (when not, the caller skips it).
    """
    if not isinstance(value, dict):
        problems.append(f"{where}: expected a mapping with keys {', '.join(schema)}, found {kind_of(value)}")
        return False
    unknown = f"{where}: unknown key" if where else "unknown top-level key"
    for key in value:
        if key not in schema:
            problems.append(f"{unknown} '{key}'{suggest(key, schema)} (valid keys: {', '.join(schema)})")
    for key in required:
        if key not in value:
            problems.append(f"{where}: '{key}' is missing")
    for key, kind in schema.items():
        if key in value and kind in _TYPES:
            check_kind(value[key], kind, f"{where}.{key}" if where else key, problems)
    return True


def check_kind(value: object, kind: str, where: str, problems: list) -> bool:
    """Report ``value`` unless it is of ``kind`` (``NAME``, ``TEXT``, ``MAPPING``, ``LIST`` or ``NAMES``).

    An empty value (``key:`` with nothing after it, read as ``None``) is accepted for every kind but
    ``NAME``: it stands for an empty text, mapping or list, as the loader has always read it.
    """
    if value is None and kind != NAME:
        return True
    ok = isinstance(value, _TYPES[kind]) and not (kind == NAME and not value)
    if ok and kind == NAMES:
        ok = all(isinstance(v, str) and v for v in value)
    if not ok:
        problems.append(f"{where}: expected {kind}, found {kind_of(value)}")
    return ok


def mapping_list(spec: dict, key: str, schema: dict, problems: list, required: tuple = ()) -> list:
    """The entries of the list ``spec[key]`` that are mappings, each checked against ``schema``.

    Returns ``(index, entry)`` pairs; a missing key is an empty list.
    """
    items = spec.get(key)
    if items is None:
        return []
    if not isinstance(items, list):
        return []      # reported by check_mapping on the enclosing mapping
    return [(i, it) for i, it in enumerate(items) if check_mapping(it, schema, f"{key}[{i}]", problems, required)]


def _tag(tag: str) -> str:
    """``<name>`` of an element, with its namespace as ElementTree writes it (``{uri}name``)."""
    return f"<{tag}>"


def check_element(elem: object, where: str, problems: list) -> None:
    """Report what in the URDF element ``elem`` does not follow :data:`URDF` (its tag's entry).

    Unknown attributes (with the closest valid one), missing required attributes, child elements that are
    neither read nor ignored (with the closest valid one; an unexpanded xacro element is named as such)
    and child elements read more than once.

    Parameters
    ----------
    elem : xml.etree.ElementTree.Element
        An element whose tag is a key of :data:`URDF`.
    where : str
        The element for messages (``joint 'j1' <limit>``).
    problems : list of str
        Problems are appended here.
    """
    spec = URDF[elem.tag]
    for name in elem.attrib:
        if name not in spec.attributes:
            valid = ", ".join(spec.attributes) or "none"
            problems.append(f"{where}: unknown attribute '{name}'{suggest(name, spec.attributes)} "
                            f"(valid attributes: {valid})")
    for name in spec.required:
        if name not in elem.attrib:
            problems.append(f"{where}: required attribute '{name}' is missing")
    counts: dict = {}
    for child in elem:
        tag = child.tag if isinstance(child.tag, str) else ""
        if not tag:
            continue     # comments and processing instructions
        if tag in spec.children:
            counts[tag] = counts.get(tag, 0) + 1
        elif tag.startswith(_XACRO):
            problems.append(f"{where}: xacro element <xacro:{tag.split('}', 1)[1]}>: this is an unexpanded xacro "
                            "file; expand it first (`xacro robot.urdf.xacro > robot.urdf`)")
        elif tag not in spec.ignored:
            read = ", ".join(_tag(c) for c in spec.children) or "none"
            ignored = f"; accepted and ignored: {', '.join(_tag(c) for c in spec.ignored)}" if spec.ignored else ""
            problems.append(f"{where}: unknown element {_tag(tag)}{suggest(tag, spec.children + spec.ignored, '<{}>')}"
                            f" (read: {read}{ignored})")
    if elem.tag != "robot":
        for tag, k in counts.items():
            if k > 1:
                problems.append(f"{where}: {_tag(tag)} given {k} times (at most once)")


__all__ = ["check_mapping", "check_kind", "mapping_list", "suggest", "kind_of", "shown", "int_text", "TOP", "LINK",
           "JOINT", "DH_ROW", "LOOP", "LOOP_END", "TASK", "HAND", "PARAMETER", "MIMIC", "DRIVE", "URDF",
           "URDF_JOINT_TYPES", "Element", "check_element", "NAME", "TEXT", "VALUE", "VALUES", "MAPPING", "LIST",
           "NAMES"]
