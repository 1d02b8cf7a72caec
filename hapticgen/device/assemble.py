"""Validate loose device parts and assemble them into a :class:`Device`.

Both loaders (URDF and YAML) produce bodies, joints and metadata and then
call :func:`assemble`, so that every structural check lives in one place
and every problem found is reported together in one :class:`DeviceError`.
"""

from __future__ import annotations

import math
from dataclasses import replace

import sympy as sp

from ..errors import DeviceError
from .actuation import motor_problems, motors_or_none
from .coupled import transmission_problems
from .drives import drive_problems, fold_drives
from .model import Device, HandModel, Joint, Mimic, TaskSpace, Workspace
from .reserved import reserved_name_problems
from .schema import URDF_JOINT_TYPES, suggest
from .transmission import Transmission
from .values import check_inertial

AXIS_NAMES = {"x": 0, "y": 1, "z": 2}
#: The largest ``|multiplier|`` of a revolute mimic joint: its sine and cosine are polynomials of this degree in
#: those of the joint it mimics.
MAX_MIMIC_MULTIPLIER = 12


def tree_order(root: str, joints: list) -> list:
    """Joints in depth-first order from the root, children in declaration order.

    Every parent is reached before its children and each subtree is
    contiguous (the order Pinocchio and URDF parsers use).  Iterative (an
    explicit stack), so that a chain of any length is ordered in linear time.
    """
    children: dict = {}
    for j in joints:
        children.setdefault(j.parent, []).append(j)
    order, seen = [], set()
    stack = [iter(children.get(root, ()))]
    while stack:
        j = next(stack[-1], None)
        if j is None:
            stack.pop()
        elif j.name not in seen:
            seen.add(j.name)
            order.append(j)
            stack.append(iter(children.get(j.child, ())))
    return order


def assemble(
    *,
    name: str,
    source: str,
    bodies: list,
    joints: list,
    problems: list,
    loops: tuple = (),
    independent: tuple | None = None,
    gravity: tuple = (0.0, 0.0, -9.81),
    task: TaskSpace | None = None,
    hand: HandModel | None = None,
    workspace: Workspace | None = None,
    parameters: tuple = (),
    assembly: tuple = (),
    description: str = "",
    transmission: Transmission | None = None,
    motors: tuple | None = None,
) -> Device:
    """Check structure and physics, then build the device.

    ``motors``: the ``actuated:`` joints where the file also declares ``coordinates:`` (which are then
    ``independent``); None otherwise (:mod:`~hapticgen.device.actuation`).

    Raises
    ------
    DeviceError
        Listing every problem found (including those the loader collected
        in ``problems``).
    """
    problems = list(problems)
    key = "actuated" if motors is None else "coordinates"   # the key that lists the independent coordinates
    joints = resolve_mimics(fold_drives(list(joints), problems), bool(loops), problems)
    check_limits(joints, problems)
    body_names = [b.name for b in bodies]
    seen = set()
    for b in body_names:
        if b in seen:
            problems.append(f"link '{b}': defined more than once")
        seen.add(b)
    nominal = {p.symbol: p.nominal for p in parameters}
    for b in bodies:
        if b.inertial is not None:
            check_inertial(b.inertial, f"link '{b.name}'", problems, nominal)

    joint_names = set()
    child_of: dict = {}
    for j in joints:
        if j.name in joint_names:
            problems.append(f"joint '{j.name}': defined more than once")
        joint_names.add(j.name)
        for role in ("parent", "child"):
            link = getattr(j, role)
            if link not in seen and link:
                problems.append(f"joint '{j.name}': {role} link '{link}' is not defined{suggest(link, body_names)}")
        if j.child in child_of:
            problems.append(
                f"joint '{j.name}': link '{j.child}' already has parent joint '{child_of[j.child]}' "
                "(a kinematic tree gives each link one parent; close loops with 'loops:')"
            )
        child_of.setdefault(j.child, j.name)

    roots = [b for b in body_names if b not in child_of]
    root = roots[0] if len(roots) == 1 else None
    if not body_names:
        problems.append("no links defined")
    elif len(roots) != 1:
        problems.append(
            f"expected exactly one root link (a link that is no joint's child), found {len(roots)}: "
            f"{', '.join(roots) or 'none (the joints form a cycle)'}"
        )
    ordered = tree_order(root, joints) if root else list(joints)
    if root and len(ordered) != len(joints):
        lost = sorted({j.name for j in joints} - {j.name for j in ordered})
        # joints with an undefined link are reported above; report only genuinely detached ones
        detached = [nm for nm in lost if all(j.parent in seen and j.child in seen for j in joints if j.name == nm)]
        if detached:
            problems.append(f"joint(s) {', '.join(detached)} are not connected to the root link '{root}'")
        ordered += [j for j in joints if j.name in lost]

    movable = [j.name for j in ordered if j.movable]
    if not movable:
        problems.append("the device has no movable joint")
    for lp in loops:
        for b in (lp.body_a, lp.body_b):
            if b not in seen:
                problems.append(f"loop '{lp.name}': link '{b}' is not defined")
    if independent is None:
        independent = tuple(movable)
    else:
        for q in sorted({q for q in independent if independent.count(q) > 1}):
            what = "actuated joint" if motors is None else "coordinate"
            problems.append(f"{key}: joint '{q}' is listed {independent.count(q)} times (each {what} once)")
        independent = tuple(dict.fromkeys(independent))
        mimics = {j.name: j.mimic.joint for j in ordered if j.mimic is not None}
        for q in independent:
            if q in mimics:
                problems.append(f"{key}: '{q}' is a mimic joint (it moves with '{mimics[q]}'): not an independent "
                                "coordinate" + (", it cannot be actuated" if motors is None else ""))
            elif q not in movable:
                problems.append(
                    f"{key}: '{q}' is not a movable joint{suggest(q, movable)} "
                    f"(movable joints: {', '.join(movable)})"
                )
        independent = tuple(q for q in independent if q not in mimics)
        ncons = sum(len(lp.axes) for lp in loops)
        npassive = len(movable) - len(independent)
        if ncons != npassive:
            problems.append(
                f"loops: {ncons} closure equation(s) for {npassive} passive joint(s); the loops must "
                f"determine the passive joints ({', '.join(q for q in movable if q not in independent)}) exactly"
            )
    if task is not None:
        if task.body not in seen:
            problems.append(f"task: link '{task.body}' is not defined")
        if len(task.axes) != len(independent):
            problems.append(
                f"task: {len(task.axes)} task axes for {len(independent)} independent coordinates; "
                "the task Jacobian must be square (drop 'task:' for a joint-space device)"
            )
    if hand is not None:
        ntask = len(task.axes) if task is not None else len(independent)
        for key in ("mass", "damping", "stiffness", "mass_min", "mass_max"):
            vals = getattr(hand, key)
            if len(vals) != ntask:
                problems.append(f"hand.{key}: expected {ntask} values (one per task axis), found {len(vals)}")
            elif any(not v >= 0 for v in vals):
                problems.append(f"hand.{key}: values must be non-negative, found {list(vals)}")
        unread = any(q.startswith(("hand.mass_min", "hand.mass_max")) for q in problems)   # already reported
        if not unread and len(hand.mass_min) == len(hand.mass_max) == ntask and any(
                not lo <= hi for lo, hi in zip(hand.mass_min, hand.mass_max)):
            problems.append(f"hand.mass_min must not exceed hand.mass_max, found {list(hand.mass_min)} and "
                            f"{list(hand.mass_max)}")
    if workspace is None:
        workspace = limits_workspace(ordered, independent)
    else:
        names = (
            [("xyz"[a]) for a in task.axes] if (workspace.space == "task" and task is not None) else list(independent)
        )
        got = [r[0] for r in workspace.ranges]
        if workspace.space == "task" and task is None:
            problems.append("workspace: task-space ranges given but no 'task:' declared")
        elif sorted(got) != sorted(names):
            hints = "".join(f"; '{g}': {suggest(g, names)[2:]}" for g in got if g not in names and suggest(g, names))
            problems.append(f"workspace: expected ranges for {', '.join(names)}, found {', '.join(got) or 'none'}"
                            + hints)
        for nm, lo, hi in workspace.ranges:
            if not lo < hi:
                problems.append(f"workspace.{nm}: expected lower < upper, found [{lo}, {hi}]")
    if len(gravity) != 3:
        problems.append(f"gravity: expected 3 numbers, found {gravity!r}")
    axes = ["xyz"[a] for a in task.axes] if task is not None else list(independent)
    problems += reserved_name_problems([p.name for p in parameters], bodies, ordered, axes)
    problems += drive_problems(ordered, tuple(independent), [p.name for p in parameters])
    problems += transmission_problems(transmission, ordered, tuple(independent), [p.name for p in parameters])
    if motors is not None:
        problems += motor_problems(tuple(motors), ordered, tuple(independent), bool(loops), transmission)

    if problems:
        raise DeviceError(source, problems)
    return Device(
        name=name,
        source=source,
        root=root,
        bodies=tuple(bodies),
        joints=tuple(ordered),
        loops=tuple(loops),
        independent=tuple(independent),
        gravity=tuple(float(g) for g in gravity),
        task=task,
        hand=hand,
        workspace=workspace,
        parameters=tuple(parameters),
        assembly=tuple(assembly),
        description=description,
        transmission=transmission,
        motors=motors_or_none(tuple(motors), tuple(independent)) if motors is not None else (),
        coordinates_declared=motors is not None,
    )


def check_joint_type(name: str, jtype: str, problems: list) -> str:
    """Map URDF joint types (:data:`~hapticgen.device.schema.URDF_JOINT_TYPES`); report unsupported ones."""
    mapped = URDF_JOINT_TYPES.get(jtype)
    if mapped is not None:
        return mapped
    if jtype in URDF_JOINT_TYPES:
        problems.append(f"joint '{name}': joint type '{jtype}' is not supported (it has {_DOFS[jtype]}; hapticgen "
                        "models one-DOF joints: revolute, continuous, prismatic, or fixed)")
    else:
        problems.append(f"joint '{name}': unknown joint type '{jtype}'{suggest(jtype, URDF_JOINT_TYPES)} "
                        "(expected revolute, continuous, prismatic or fixed)")
    return "fixed"


_DOFS = {"floating": "6 degrees of freedom", "planar": "3 degrees of freedom"}


def _mimic_chain(j: Joint, by_name: dict, problems: list) -> tuple | None:
    """``(master, m, o)`` with ``q_j = m q_master + o`` through a chain of mimic joints, or None (reported)."""
    m, o, seen, cur = sp.Integer(1), sp.Integer(0), [j.name], j
    while cur.mimic is not None:
        name, where = cur.mimic.joint, f"joint '{cur.name}' mimic"
        target = by_name.get(name)
        if target is None:
            others = [k for k in by_name if k != cur.name]
            problems.append(f"{where}: joint '{name}' is not defined{suggest(name, others)} (joints: "
                            f"{', '.join(others) or 'none'})")
            return None
        if name in seen:
            cycle = seen[seen.index(name):]
            start = cycle.index(min(cycle))
            cycle = cycle[start:] + cycle[:start]
            problems.append(f"mimic joints {' -> '.join(cycle + cycle[:1])} form a cycle: none of them has a "
                            "coordinate of its own")
            return None
        if target.type == "fixed":
            problems.append(f"{where}: joint '{name}' is fixed: only a revolute, continuous or prismatic joint can "
                            "be mimicked")
            return None
        o, m = m * cur.mimic.offset + o, m * cur.mimic.multiplier
        seen.append(name)
        cur = target
    return cur, m, o


def _mimic_problem(j: Joint, master: Joint, m: sp.Expr) -> str | None:
    """Why the coupling ``q_j = m q_master + o`` cannot be represented exactly, or None."""
    where = f"joint '{j.name}' mimic"
    if j.type != master.type:
        return (f"{where}: a {j.type} joint cannot mimic the {master.type} joint '{master.name}' (the coupling "
                "would not be a polynomial in the sines and cosines of the revolute coordinates and the prismatic "
                "lengths, in which the derivation is exact)")
    if j.type == "revolute" and not (m.is_Integer and abs(m) <= MAX_MIMIC_MULTIPLIER):
        return (f"{where}: multiplier {m} (of joint '{master.name}'): a revolute joint can mimic only with an "
                f"integer multiplier of magnitude at most {MAX_MIMIC_MULTIPLIER} (sin(m q) and cos(m q) are "
                "polynomials in sin q and cos q, in which the derivation is exact, only for an integer m)")
    return None


def resolve_mimics(joints: list, has_loops: bool, problems: list) -> list:
    """The joints with every ``<mimic>`` coupled to an independent joint, and its friction moved there.

    A chain of mimics (``q3`` mimics ``q2``, which mimics ``q1``) is composed into one coupling ``q3 = m q1 +
    o``.  By virtual work, a mimic joint's torque ``tau`` acts on its master's coordinate as ``m tau``: its
    viscous friction adds ``m**2 d`` and its Coulomb friction ``|m| f`` to the master's (the master's
    ``damping`` and ``friction`` are then those of the coupled coordinate).

    Reported: a mimic of an unknown or fixed joint, a fixed joint with a mimic, a cycle of mimics, a
    revolute/prismatic mix, a revolute multiplier that is not an integer of magnitude at most
    :data:`MAX_MIMIC_MULTIPLIER`, and mimic joints in a device with loops (not supported).
    """
    if not any(j.mimic is not None for j in joints):
        return list(joints)
    by_name = {j.name: j for j in joints}
    found: list = []
    resolved, fold = {}, {}
    for j in joints:
        if j.mimic is None:
            continue
        if has_loops:
            found.append(f"joint '{j.name}' mimic: mimic joints are not supported in a device with loops")
            continue
        if j.type == "fixed":
            found.append(f"joint '{j.name}' mimic: a fixed joint cannot mimic (give it type revolute, continuous or "
                         "prismatic)")
            continue
        chain = _mimic_chain(j, by_name, found)
        why = _mimic_problem(j, chain[0], chain[1]) if chain is not None else None
        if chain is None or why is not None:
            found += [why] if why else []
            continue
        master, m, o = chain
        if not (m.is_Rational and o.is_Rational) and j.type == "prismatic":
            m, o = sp.Rational(float(m)), sp.Rational(float(o))
        resolved[j.name] = Mimic(master.name, m, o)
        d, f = fold.get(master.name, (0.0, 0.0))
        fold[master.name] = (d + float(m) ** 2 * j.damping, f + abs(float(m)) * j.friction)
    problems += list(dict.fromkeys(found))
    out = []
    for j in joints:
        if j.name in resolved:
            j = replace(j, mimic=resolved[j.name])
        if j.name in fold and j.mimic is None:
            j = replace(j, damping=j.damping + fold[j.name][0], friction=j.friction + fold[j.name][1])
        out.append(j)
    return out


def limits_workspace(joints: list, independent: tuple) -> Workspace | None:
    """The default workspace: the box of the independent joints' limits, if every one declares them.

    A revolute joint's range is intersected with ``[-pi, pi]``.  None (the caller's default, the box
    ``[-pi, pi]`` per coordinate) when a coordinate has no limits or an empty range.
    """
    by_name = {j.name: j for j in joints}
    ranges = []
    for q in independent:
        j = by_name.get(q)
        if j is None or j.limits is None:
            return None
        lo, hi = (float(v) for v in j.limits)
        if j.type == "revolute":
            lo, hi = max(lo, -math.pi), min(hi, math.pi)
        if not lo < hi:
            return None
        ranges.append((q, lo, hi))
    return Workspace(space="joint", ranges=tuple(ranges), origin="joint limits") if ranges else None


def check_limits(joints: list, problems: list) -> None:
    """Report joint limits with ``lower > upper``."""
    for j in joints:
        if j.limits is not None and len(j.limits) == 2 and not j.limits[0] <= j.limits[1]:
            problems.append(f"joint '{j.name}' limits: expected lower <= upper, found [{j.limits[0]:g}, "
                            f"{j.limits[1]:g}]")


__all__ = ["assemble", "check_joint_type", "tree_order", "resolve_mimics", "limits_workspace", "check_limits",
           "AXIS_NAMES", "MAX_MIMIC_MULTIPLIER", "Joint"]
