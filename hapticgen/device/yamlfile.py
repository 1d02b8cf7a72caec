"""The hapticgen YAML device format (schema in ``docs/device-format.md``).

A YAML file describes the kinematic tree in one of three ways (``urdf:``,
``dh:``/``mdh:`` tables, or ``links:`` + ``joints:``) and adds what URDF
cannot say: loop closures, actuated joints, symbolic parameters with
bounds, the task point and axes, the workspace, the hand model, gravity.
"""

from __future__ import annotations

import os
import re

from ..errors import DeviceError
from .actuation import names_or_none
from .assemble import AXIS_NAMES, assemble, check_joint_type
from .coupled import read_transmission
from .drives import joint_drive, merge_drives
from .expression import FUNCTIONS, NONFINITE
from .model import (
    HAND_MASS_RANGE,
    Body,
    Device,
    HandModel,
    Inertial,
    Joint,
    LoopClosure,
    Mimic,
    Parameter,
    TaskSpace,
    Workspace,
)
from .reading import UnreadableFile, load_yaml_data, read_text
from .schema import (
    DH_ROW,
    HAND,
    JOINT,
    LINK,
    LOOP,
    LOOP_END,
    MIMIC,
    PARAMETER,
    TASK,
    TOP,
    check_mapping,
    kind_of,
    mapping_list,
    shown,
    suggest,
)
from .urdf import parse_urdf
from .values import (
    Symbols,
    compose,
    exact,
    exact_vector,
    nonnegative,
    real,
    rot_transform,
    rpy_matrix,
    trans_transform,
    transform,
    unit_axis,
)

TOP_KEYS = set(TOP)
#: A parameter name the expression parser can refer to: an identifier that is not ``pi``, a function or
#: a spelling of infinity.
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _quoted(path: str) -> str:
    """A path in a message: ``'arm.urdf'``, or its ``repr`` if it holds control characters (a NUL)."""
    return f"'{path}'" if path.isprintable() else shown(path, 200)


def _axes(value, where: str, problems: list) -> tuple:
    if not isinstance(value, list) or not value:
        problems.append(f"{where}: expected a list of axes such as [x, y], found {kind_of(value)}")
        return ()
    out = []
    for a in value:
        if not isinstance(a, str) or a not in AXIS_NAMES:
            found = shown(a, 60) if isinstance(a, str) else kind_of(a)
            problems.append(f"{where}: unknown axis {found} (expected x, y or z)")
        else:
            out.append(AXIS_NAMES[a])
    return tuple(out)


def _floats(value, where: str, problems: list, n: int | None = None) -> tuple:
    if isinstance(value, (int, float)) and not isinstance(value, bool) and n is not None:
        value = [value] * n
    if not isinstance(value, list) or (n is not None and len(value) != n):
        problems.append(f"{where}: expected a list of {n if n else 'some'} numbers, found {kind_of(value)}")
        return tuple([0.0] * (n or 0))
    return tuple(real(v, f"{where}[{i}]", problems) for i, v in enumerate(value))


def _inertial(spec: dict, where: str, symbols: dict, problems: list) -> Inertial | None:
    if "mass" not in spec:
        for key in ("com", "com_rpy", "inertia"):
            if key in spec:
                problems.append(f"{where}.{key}: given without 'mass' (a body without mass has no inertial data)")
        return None
    before = len(problems)
    mass = exact(spec["mass"], symbols, f"{where}.mass", problems)
    com = exact_vector(spec.get("com", [0, 0, 0]), 3, symbols, f"{where}.com", problems)
    rpy = exact_vector(spec.get("com_rpy", [0, 0, 0]), 3, symbols, f"{where}.com_rpy", problems)
    inertia = exact_vector(spec.get("inertia", [0, 0, 0, 0, 0, 0]), 6, symbols, f"{where}.inertia", problems)
    com_frame = transform(com, rpy_matrix(rpy, f"{where}.com_rpy", problems))
    if len(problems) > before:
        return None      # unreadable values: no physical checks of the placeholders
    return Inertial(mass=mass, com=com_frame, inertia=inertia)


def _limits(spec: dict, where: str, problems: list):
    if "limits" not in spec:
        return None
    lim = _floats(spec["limits"], f"{where}.limits", problems, 2)
    return lim


def _mimic(spec: dict, where: str, symbols: dict, problems: list) -> Mimic | None:
    """A joint's ``mimic: {joint, multiplier, offset}`` (checked further by :func:`assemble`)."""
    if "mimic" not in spec or not check_mapping(spec["mimic"], MIMIC, f"{where}.mimic", problems, ("joint",)):
        return None
    mi = spec["mimic"]
    values = []
    for key, default in (("multiplier", 1), ("offset", 0)):
        v = exact(mi.get(key, default), symbols, f"{where}.mimic.{key}", problems)
        if v.free_symbols:
            problems.append(f"{where}.mimic.{key}: expected a number (parameters cannot be used here), found {v}")
        values.append(v)
    if not isinstance(mi.get("joint"), str) or not mi["joint"] or any(v.free_symbols for v in values):
        return None
    return Mimic(joint=mi["joint"], multiplier=values[0], offset=values[1])


def _friction(spec: dict, where: str, symbols: dict, problems: list, joint: str) -> dict:
    """``damping``, ``friction`` (non-negative), ``limits`` and ``drive`` of a joint or DH row, as Joint fields."""
    return {"damping": nonnegative(spec.get("damping", 0.0), f"{where}.damping", problems, joint),
            "friction": nonnegative(spec.get("friction", 0.0), f"{where}.friction", problems, joint),
            "limits": _limits(spec, where, problems), "drive": joint_drive(spec, where, joint, symbols, problems)}


def _name(spec: dict, key: str, default: str) -> str:
    """``spec[key]`` as a string (a value of the wrong type is reported by the schema check)."""
    value = spec.get(key, default)
    return value if isinstance(value, str) else default


def _dh(rows, modified: bool, base: str, symbols: dict, problems: list):
    key = "mdh" if modified else "dh"
    bodies, joints = [Body(base)], []
    if not isinstance(rows, list) or not rows:
        problems.append(f"{key}: expected a list of rows, found {kind_of(rows)}")
        return bodies, joints
    parent = base
    for i, row in mapping_list({key: rows}, key, DH_ROW, problems):
        where = f"{key}[{i}]"
        name = _name(row, "joint", f"q{i + 1}")
        link = _name(row, "link", f"link{i + 1}")
        raw = row.get("type", "revolute")
        jtype = check_joint_type(name, raw, problems) if isinstance(raw, str) else "revolute"
        if jtype == "fixed":
            problems.append(f"{where}: joint '{name}': DH rows describe revolute or prismatic joints")
            jtype = "revolute"
        a = exact(row.get("a", 0), symbols, f"{where}.a", problems)
        d = exact(row.get("d", 0), symbols, f"{where}.d", problems)
        alpha = exact(row.get("alpha", 0), symbols, f"{where}.alpha", problems)
        theta = exact(row.get("theta", 0), symbols, f"{where}.theta", problems)
        for nm, v in (("alpha", alpha), ("theta", theta)):
            if v.free_symbols:
                problems.append(f"{where}.{nm}: angles must be numbers, found {v}")
        if modified:
            pre = compose(compose(rot_transform(0, alpha), trans_transform((a, 0, 0))), rot_transform(2, theta))
            post = trans_transform((0, 0, d))
        else:
            pre = rot_transform(2, theta)
            post = compose(compose(trans_transform((0, 0, d)), trans_transform((a, 0, 0))), rot_transform(0, alpha))
        joints.append(
            Joint(name=name, type=jtype, parent=parent, child=link, origin=pre, axis=(0, 0, 1), post=post,
                  **_friction(row, where, symbols, problems, name), mimic=_mimic(row, where, symbols, problems))
        )
        bodies.append(Body(link, _inertial(row, where, symbols, problems)))
        parent = link
    return bodies, joints


def _tree(spec: dict, symbols: dict, problems: list):
    bodies, joints = [], []
    for _, lk in mapping_list(spec, "links", LINK, problems, ("name",)):
        if isinstance(lk.get("name"), str) and lk["name"]:
            bodies.append(Body(lk["name"], _inertial(lk, f"links.{lk['name']}", symbols, problems)))
    for _, jt in mapping_list(spec, "joints", JOINT, problems, ("name",)):
        if not (isinstance(jt.get("name"), str) and jt["name"]):
            continue
        name = jt["name"]
        where = f"joint '{name}'"
        raw = jt.get("type", "<missing>")
        jtype = check_joint_type(name, raw, problems) if isinstance(raw, str) else "fixed"
        for k in ("parent", "child"):
            if k not in jt:
                problems.append(f"{where}: '{k}' is missing")
        xyz = exact_vector(jt.get("xyz", [0, 0, 0]), 3, symbols, f"{where}.xyz", problems)
        rpy = exact_vector(jt.get("rpy", [0, 0, 0]), 3, symbols, f"{where}.rpy", problems)
        axis = exact_vector(jt.get("axis", [0, 0, 1]), 3, symbols, f"{where}.axis", problems)
        joints.append(
            Joint(name=name, type=jtype, parent=_name(jt, "parent", ""), child=_name(jt, "child", ""),
                  origin=transform(xyz, rpy_matrix(rpy, f"{where}.rpy", problems)),
                  axis=unit_axis(axis, f"{where}.axis", problems) if jtype != "fixed" else (0, 0, 1),
                  **_friction(jt, where, symbols, problems, name), mimic=_mimic(jt, where, symbols, problems))
        )
    return bodies, joints


def _parameters(value, problems: list) -> list:
    """The declared parameters (``parameters:``), each a number or ``{nominal, min, max}``."""
    params: list = []
    if not isinstance(value, dict):
        return params          # None: no parameters; anything else is reported by the top-level check
    reserved = {"pi", *FUNCTIONS}
    for pname, pv in value.items():
        where = f"parameters.{pname}"
        if not isinstance(pname, str) or not _IDENT.fullmatch(pname) or pname in reserved \
                or pname.lower() in NONFINITE:
            problems.append(f"{where}: expected a name of letters, digits and _ (not starting with a digit, "
                            f"not {', '.join(sorted(reserved))}), found {pname!r}")
            continue
        if isinstance(pv, (int, float, str)) and not isinstance(pv, bool):
            pv = {"nominal": pv}
        if not isinstance(pv, dict):
            problems.append(f"{where}: expected a number or {{nominal, min, max}}, found {kind_of(pv)}")
            continue
        check_mapping(pv, PARAMETER, where, problems, ("nominal",))
        before = len(problems)
        if "nominal" not in pv:
            continue
        nom = real(pv["nominal"], f"{where}.nominal", problems)
        lo = real(pv.get("min", nom), f"{where}.min", problems)
        hi = real(pv.get("max", nom), f"{where}.max", problems)
        if len(problems) > before:
            continue
        if not lo <= nom <= hi:
            problems.append(f"{where}: expected min <= nominal <= max, found {lo} <= {nom} <= {hi}")
        params.append(Parameter(pname, nom, lo, hi))
    return params


def _loops(spec: dict, symbols: dict, problems: list) -> list:
    loops = []
    for i, lp in mapping_list(spec, "loops", LOOP, problems, ("a", "b")):
        where = f"loops[{i}]"
        ends = []
        for side in ("a", "b"):
            end = lp.get(side)
            if side in lp and check_mapping(end, LOOP_END, f"{where}.{side}", problems, ("link",)) \
                    and isinstance(end.get("link"), str):
                point = exact_vector(end.get("point", [0, 0, 0]), 3, symbols, f"{where}.{side}.point", problems)
                ends.append((end["link"], point))
        axes = _axes(lp.get("axes", ["x", "y", "z"]), f"{where}.axes", problems)
        if len(ends) == 2:
            loops.append(LoopClosure(name=_name(lp, "name", f"loop{i}"), body_a=ends[0][0], point_a=ends[0][1],
                                     body_b=ends[1][0], point_b=ends[1][1], axes=axes))
    return loops


def _assembly(value, joints: list, problems: list) -> tuple:
    """``assembly:`` as (joint, value) pairs; names that are not movable joints are reported."""
    if not isinstance(value, dict):
        return ()
    movable = [j.name for j in joints if j.movable]
    out = []
    for k, v in value.items():
        if joints and k not in movable:
            problems.append(f"assembly: unknown joint {k!r}{suggest(k, movable)} "
                            f"(movable joints: {', '.join(movable) or 'none'})")
        out.append((str(k), real(v, f"assembly.{k}", problems)))
    return tuple(out)


def _task(spec: dict, symbols: dict, problems: list) -> TaskSpace | None:
    t = spec.get("task") or {}
    if "task" not in spec or not isinstance(t, dict):
        return None           # a task that is not a mapping is reported by the top-level check
    check_mapping(t, TASK, "task", problems, ("link",))
    if not isinstance(t.get("link"), str):
        return None
    return TaskSpace(
        body=t["link"],
        point=exact_vector(t.get("point", [0, 0, 0]), 3, symbols, "task.point", problems),
        axes=_axes(t.get("axes", ["x", "y", "z"]), "task.axes", problems),
    )


def _hand(spec: dict, ntask: int, problems: list) -> HandModel | None:
    h = spec.get("hand") or {}
    if "hand" not in spec or not isinstance(h, dict):
        return None
    check_mapping(h, HAND, "hand", problems)
    return HandModel(
        mass=_floats(h.get("mass", 0.0), "hand.mass", problems, ntask),
        damping=_floats(h.get("damping", 0.0), "hand.damping", problems, ntask),
        stiffness=_floats(h.get("stiffness", 0.0), "hand.stiffness", problems, ntask),
        mass_min=_floats(h.get("mass_min", HAND_MASS_RANGE[0]), "hand.mass_min", problems, ntask),
        mass_max=_floats(h.get("mass_max", HAND_MASS_RANGE[1]), "hand.mass_max", problems, ntask),
    )


def parse_yaml(text: str, source: str, base_dir: str = ".") -> Device:
    """Parse YAML text into a validated :class:`Device`.

    Raises
    ------
    DeviceError
        Naming ``source`` and every problem found.
    """
    spec = load_yaml_data(text, source)
    if not isinstance(spec, dict):
        raise DeviceError(source, [f"expected a mapping at the top level, found {type(spec).__name__}"])
    problems: list = []
    check_mapping(spec, TOP, "", problems)
    params = _parameters(spec.get("parameters"), problems)
    symbols = Symbols(params)      # with the nominal values, at which every expression is checked

    sources = [k for k in ("urdf", "dh", "mdh", "joints") if k in spec]
    if len(sources) != 1:
        problems.append(f"expected exactly one of 'urdf', 'dh', 'mdh', 'joints', found {sources or 'none'}")
    name = _name(spec, "name", os.path.splitext(os.path.basename(source))[0])
    bodies, joints = [], []
    if "urdf" in spec and len(sources) == 1 and isinstance(spec["urdf"], str):
        upath = os.path.join(base_dir, spec["urdf"])
        found: list = []
        try:
            utext = read_text(upath)
        except UnreadableFile as exc:
            raise DeviceError(source, [f"urdf: cannot read {_quoted(upath)}: {exc}"]) from None
        parts = parse_urdf(utext, upath, symbols, found)
        problems += [f"{upath}: {p}" for p in found]
        bodies, joints = parts["bodies"], parts["joints"]
    elif "dh" in spec or "mdh" in spec:
        modified = "mdh" in spec
        bodies, joints = _dh(spec["mdh" if modified else "dh"], modified, _name(spec, "base", "base"),
                             symbols, problems)
    elif "joints" in spec:
        bodies, joints = _tree(spec, symbols, problems)
    joints = merge_drives(spec.get("drives"), joints, symbols, problems)

    loops = _loops(spec, symbols, problems)
    independent = spec.get("coordinates", spec.get("actuated"))
    motors = names_or_none(spec.get("actuated")) if "coordinates" in spec else None
    if isinstance(independent, list) and all(isinstance(q, str) for q in independent):
        independent = tuple(independent)
    elif independent is not None:
        independent = None        # reported by the top-level check
    elif loops:
        problems.append("actuated: a device with loops must list its actuated (independent) joints")
    if "coordinates" in spec and motors is None:
        problems.append("actuated: with coordinates: declared, list the actuated joints (the motors) too")

    task = _task(spec, symbols, problems)
    ntask = len(task.axes) if task else len(independent or [j for j in joints if j.movable])
    hand = _hand(spec, ntask, problems)
    workspace = None
    if "workspace" in spec:
        w = spec["workspace"] or {}
        if isinstance(w, dict):
            ranges = tuple((str(k), *_floats(v, f"workspace.{k}", problems, 2)) for k, v in w.items())
            space = "task" if ranges and all(r[0] in AXIS_NAMES for r in ranges) and task is not None else "joint"
            workspace = Workspace(space=space, ranges=ranges)
    assembly = _assembly(spec.get("assembly"), joints, problems)
    gravity = _floats(spec.get("gravity", [0.0, 0.0, -9.81]), "gravity", problems, 3)
    description = spec.get("description")
    description = description if isinstance(description, str) else ""

    return assemble(
        name=name, source=source, bodies=bodies, joints=joints, problems=problems, loops=tuple(loops),
        independent=independent, gravity=gravity, task=task, hand=hand, workspace=workspace,
        parameters=tuple(params), assembly=assembly, description=description,
        transmission=read_transmission(spec.get("transmission"), symbols, problems), motors=motors,
    )


def load_yaml(path: str | os.PathLike) -> Device:
    """Load a hapticgen YAML device file (read by :func:`~hapticgen.device.reading.read_text`).

    Raises
    ------
    DeviceError
        Naming ``path`` and every problem found, or why the file cannot be read.
    """
    try:
        text = read_text(path)
    except UnreadableFile as exc:
        raise DeviceError(str(path), [f"cannot read the file: {exc}"]) from None
    return parse_yaml(text, str(path), os.path.dirname(os.path.abspath(path)))
