"""The hapticgen YAML device format (schema in ``docs/device-format.md``).

A YAML file describes the kinematic tree in one of three ways (``urdf:``,
``dh:``/``mdh:`` tables, or ``links:`` + ``joints:``) and adds what URDF
cannot say: loop closures, actuated joints, symbolic parameters with
bounds, the task point and axes, the workspace, the hand model, gravity.
"""

from __future__ import annotations

import os

import yaml

from ..errors import DeviceError
from .assemble import AXIS_NAMES, assemble, check_joint_type
from .model import (
    HAND_MASS_RANGE,
    Body,
    Device,
    HandModel,
    Inertial,
    Joint,
    LoopClosure,
    Parameter,
    TaskSpace,
    Workspace,
)
from .urdf import parse_urdf
from .values import (
    compose,
    exact,
    exact_vector,
    rot_transform,
    rpy_matrix,
    trans_transform,
    transform,
    unit_axis,
)

TOP_KEYS = {
    "name", "description", "gravity", "parameters", "urdf", "dh", "mdh", "base", "links", "joints",
    "loops", "actuated", "assembly", "task", "workspace", "hand",
}


def _axes(value, where: str, problems: list) -> tuple:
    if not isinstance(value, list) or not value:
        problems.append(f"{where}: expected a list of axes such as [x, y], found {value!r}")
        return ()
    out = []
    for a in value:
        if a not in AXIS_NAMES:
            problems.append(f"{where}: unknown axis {a!r} (expected x, y or z)")
        else:
            out.append(AXIS_NAMES[a])
    return tuple(out)


def _floats(value, where: str, problems: list, n: int | None = None) -> tuple:
    if isinstance(value, (int, float)) and n is not None:
        value = [value] * n
    if not isinstance(value, list) or (n is not None and len(value) != n):
        problems.append(f"{where}: expected a list of {n if n else 'some'} numbers, found {value!r}")
        return tuple([0.0] * (n or 0))
    try:
        return tuple(float(v) for v in value)
    except (TypeError, ValueError):
        problems.append(f"{where}: expected numbers, found {value!r}")
        return tuple([0.0] * len(value))


def _inertial(spec: dict, where: str, symbols: dict, problems: list) -> Inertial | None:
    if "mass" not in spec:
        return None
    mass = exact(spec["mass"], symbols, f"{where}.mass", problems)
    com = exact_vector(spec.get("com", [0, 0, 0]), 3, symbols, f"{where}.com", problems)
    rpy = exact_vector(spec.get("com_rpy", [0, 0, 0]), 3, symbols, f"{where}.com_rpy", problems)
    inertia = exact_vector(spec.get("inertia", [0, 0, 0, 0, 0, 0]), 6, symbols, f"{where}.inertia", problems)
    return Inertial(mass=mass, com=transform(com, rpy_matrix(rpy, f"{where}.com_rpy", problems)), inertia=inertia)


def _limits(spec: dict, where: str, problems: list):
    if "limits" not in spec:
        return None
    lim = _floats(spec["limits"], f"{where}.limits", problems, 2)
    return lim


def _dh(rows, modified: bool, base: str, symbols: dict, problems: list):
    key = "mdh" if modified else "dh"
    bodies, joints = [Body(base)], []
    if not isinstance(rows, list) or not rows:
        problems.append(f"{key}: expected a list of rows, found {rows!r}")
        return bodies, joints
    parent = base
    for i, row in enumerate(rows):
        where = f"{key}[{i}]"
        if not isinstance(row, dict):
            problems.append(f"{where}: expected a mapping, found {row!r}")
            continue
        unknown = set(row) - {"joint", "type", "a", "alpha", "d", "theta", "link", "mass", "com", "com_rpy",
                              "inertia", "damping", "friction", "limits"}
        for k in sorted(unknown):
            problems.append(f"{where}: unknown key '{k}'")
        name = str(row.get("joint", f"q{i + 1}"))
        link = str(row.get("link", f"link{i + 1}"))
        jtype = check_joint_type(name, row.get("type", "revolute"), problems)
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
                  damping=float(row.get("damping", 0.0)), friction=float(row.get("friction", 0.0)),
                  limits=_limits(row, where, problems))
        )
        bodies.append(Body(link, _inertial(row, where, symbols, problems)))
        parent = link
    return bodies, joints


def _tree(spec: dict, symbols: dict, problems: list):
    bodies, joints = [], []
    for i, lk in enumerate(spec.get("links") or []):
        where = f"links[{i}]"
        if not isinstance(lk, dict) or "name" not in lk:
            problems.append(f"{where}: expected a mapping with a 'name', found {lk!r}")
            continue
        bodies.append(Body(str(lk["name"]), _inertial(lk, f"links.{lk['name']}", symbols, problems)))
    for i, jt in enumerate(spec.get("joints") or []):
        where = f"joints[{i}]"
        if not isinstance(jt, dict) or "name" not in jt:
            problems.append(f"{where}: expected a mapping with a 'name', found {jt!r}")
            continue
        name = str(jt["name"])
        where = f"joint '{name}'"
        jtype = check_joint_type(name, jt.get("type", "<missing>"), problems)
        for k in ("parent", "child"):
            if k not in jt:
                problems.append(f"{where}: '{k}' is missing")
        xyz = exact_vector(jt.get("xyz", [0, 0, 0]), 3, symbols, f"{where}.xyz", problems)
        rpy = exact_vector(jt.get("rpy", [0, 0, 0]), 3, symbols, f"{where}.rpy", problems)
        axis = exact_vector(jt.get("axis", [0, 0, 1]), 3, symbols, f"{where}.axis", problems)
        joints.append(
            Joint(name=name, type=jtype, parent=str(jt.get("parent", "")), child=str(jt.get("child", "")),
                  origin=transform(xyz, rpy_matrix(rpy, f"{where}.rpy", problems)),
                  axis=unit_axis(axis, f"{where}.axis", problems) if jtype != "fixed" else (0, 0, 1),
                  damping=float(jt.get("damping", 0.0)), friction=float(jt.get("friction", 0.0)),
                  limits=_limits(jt, where, problems))
        )
    return bodies, joints


def parse_yaml(text: str, source: str, base_dir: str = ".") -> Device:
    """Parse YAML text into a validated :class:`Device`.

    Raises
    ------
    DeviceError
        Naming ``source`` and every problem found.
    """
    try:
        spec = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise DeviceError(source, [f"not valid YAML: {exc}"]) from None
    if not isinstance(spec, dict):
        raise DeviceError(source, [f"expected a mapping at the top level, found {type(spec).__name__}"])
    problems: list = []
    for k in sorted(set(spec) - TOP_KEYS):
        problems.append(f"unknown top-level key '{k}' (known: {', '.join(sorted(TOP_KEYS))})")

    params = []
    for pname, pv in (spec.get("parameters") or {}).items():
        where = f"parameters.{pname}"
        if isinstance(pv, (int, float)):
            pv = {"nominal": pv}
        if not isinstance(pv, dict) or "nominal" not in pv:
            problems.append(f"{where}: expected a number or {{nominal, min, max}}, found {pv!r}")
            continue
        try:
            nom = float(pv["nominal"])
            lo, hi = float(pv.get("min", nom)), float(pv.get("max", nom))
        except (TypeError, ValueError):
            problems.append(f"{where}: nominal, min and max must be numbers, found {pv!r}")
            continue
        if not lo <= nom <= hi:
            problems.append(f"{where}: expected min <= nominal <= max, found {lo} <= {nom} <= {hi}")
        params.append(Parameter(str(pname), nom, lo, hi))
    symbols = {p.name: p.symbol for p in params}

    sources = [k for k in ("urdf", "dh", "mdh", "joints") if k in spec]
    if len(sources) != 1:
        problems.append(f"expected exactly one of 'urdf', 'dh', 'mdh', 'joints', found {sources or 'none'}")
    name = str(spec.get("name", os.path.splitext(os.path.basename(source))[0]))
    bodies, joints = [], []
    if "urdf" in spec and len(sources) == 1:
        upath = os.path.join(base_dir, str(spec["urdf"]))
        try:
            with open(upath, encoding="utf-8") as fh:
                parts = parse_urdf(fh.read(), upath, symbols, problems)
        except OSError as exc:
            raise DeviceError(source, [f"urdf: cannot read '{upath}': {exc.strerror}"]) from None
        bodies, joints = parts["bodies"], parts["joints"]
    elif "dh" in spec or "mdh" in spec:
        modified = "mdh" in spec
        bodies, joints = _dh(spec["mdh" if modified else "dh"], modified, str(spec.get("base", "base")),
                             symbols, problems)
    elif "joints" in spec:
        bodies, joints = _tree(spec, symbols, problems)

    loops = []
    for i, lp in enumerate(spec.get("loops") or []):
        where = f"loops[{i}]"
        try:
            a, b = lp["a"], lp["b"]
            loops.append(
                LoopClosure(
                    name=str(lp.get("name", f"loop{i}")),
                    body_a=str(a["link"]),
                    point_a=exact_vector(a.get("point", [0, 0, 0]), 3, symbols, f"{where}.a.point", problems),
                    body_b=str(b["link"]),
                    point_b=exact_vector(b.get("point", [0, 0, 0]), 3, symbols, f"{where}.b.point", problems),
                    axes=_axes(lp.get("axes", ["x", "y", "z"]), f"{where}.axes", problems),
                )
            )
        except (KeyError, TypeError):
            problems.append(f"{where}: expected {{a: {{link, point}}, b: {{link, point}}, axes}}, found {lp!r}")

    independent = spec.get("actuated")
    if independent is not None:
        independent = tuple(str(q) for q in independent)
    elif loops:
        problems.append("actuated: a device with loops must list its actuated (independent) joints")

    task = None
    if "task" in spec:
        t = spec["task"] or {}
        if not isinstance(t, dict) or "link" not in t:
            problems.append(f"task: expected {{link, point, axes}}, found {t!r}")
        else:
            task = TaskSpace(
                body=str(t["link"]),
                point=exact_vector(t.get("point", [0, 0, 0]), 3, symbols, "task.point", problems),
                axes=_axes(t.get("axes", ["x", "y", "z"]), "task.axes", problems),
            )
    hand = None
    if "hand" in spec:
        h = spec["hand"] or {}
        ntask = len(task.axes) if task else len(independent or [j for j in joints if j.movable])
        hand = HandModel(
            mass=_floats(h.get("mass", 0.0), "hand.mass", problems, ntask),
            damping=_floats(h.get("damping", 0.0), "hand.damping", problems, ntask),
            stiffness=_floats(h.get("stiffness", 0.0), "hand.stiffness", problems, ntask),
            mass_min=_floats(h.get("mass_min", HAND_MASS_RANGE[0]), "hand.mass_min", problems, ntask),
            mass_max=_floats(h.get("mass_max", HAND_MASS_RANGE[1]), "hand.mass_max", problems, ntask),
        )
    workspace = None
    if "workspace" in spec:
        w = spec["workspace"] or {}
        if not isinstance(w, dict):
            problems.append(f"workspace: expected a mapping of coordinate: [lower, upper], found {w!r}")
        else:
            ranges = tuple((str(k), *_floats(v, f"workspace.{k}", problems, 2)) for k, v in w.items())
            space = "task" if ranges and all(r[0] in AXIS_NAMES for r in ranges) and task is not None else "joint"
            workspace = Workspace(space=space, ranges=ranges)
    assembly = tuple((str(k), float(v)) for k, v in (spec.get("assembly") or {}).items())
    gravity = _floats(spec.get("gravity", [0.0, 0.0, -9.81]), "gravity", problems, 3)

    return assemble(
        name=name, source=source, bodies=bodies, joints=joints, problems=problems, loops=tuple(loops),
        independent=independent, gravity=gravity, task=task, hand=hand, workspace=workspace,
        parameters=tuple(params), assembly=assembly, description=str(spec.get("description", "")),
    )


def load_yaml(path: str | os.PathLike) -> Device:
    """Load a hapticgen YAML device file."""
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    return parse_yaml(text, str(path), os.path.dirname(os.path.abspath(path)))
