"""The template context: one plain dict (strings, numbers, lists, booleans) per device and controller.

Everything the templates need is decided here; the templates only substitute and loop.  Semantic
flags (``closed``, ``has_task``, ``robust`` per projection run, ...) are passed, not C expressions.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp

from .._version import __version__
from ..control.options import (
    CONTROLLERS,
    NEWTON_ITER_COLD,
    NEWTON_TOL,
    SCALARS,
    ControllerOptions,
    composite_on,
    options_for,
    params_fields,
    state_fields,
)
from ..control.validity import FIELD_RANGES, NEWTON_ITER_MAX
from ..device.coupled import actuator_matrix
from ..model.coordinates import passive_components
from ..model.kinematics import Kinematics, task_is_coordinates
from ..model.legs import spatial_legs
from ..model.motors import MotorMap
from ..model.workspace import determinant_scales, start_configuration, task_box
from .ctext import check_prefix
from .device_functions import device_functions, dyad_context
from .leg_functions import leg_context
from .params_check import STRIDE, check_rows, param_codes

if TYPE_CHECKING:
    from ..device.model import Device
    from ..identification.regressor import Parameterization
    from ..model.dynamics import Dynamics
    from ..model.numeric import JointNumeric

#: Base-parameter kinds of the hand and lumped columns -> the code of the signal they multiply in the
#: exported regressor (0: acceleration, 1: velocity, 2: position, 3: constant -1).
_HAND_KIND_CODE = {"hand_mass": 0, "hand_damping": 1, "hand_stiffness": 2, "exogenous": 3, "lumped_mass": 0,
                   "lumped_damping": 1}
#: The device functions the step evaluates (the exported regressor and the plant are not part of it).
_STEP_FUNCTIONS = ("kinmat", "closure", "closure_q", "dyad", "leg_hip", "leg_kc", "leg_kb", "leg_centre", "law")


def literal(scalar: str) -> Callable[[float], str]:
    """The function printing a default value as a C literal of ``scalar`` type.

    Defaults come from floating-point computations (sampled bounds, Newton solutions): they are printed
    to 12 significant digits so that last-ulp differences between machines do not change the files.
    """
    def lit(v) -> str:
        text = repr(float(f"{float(v):.12g}"))
        return text + "f" if scalar == "float" else text
    return lit


def c_exponent_literal(v: float) -> str:
    """``5e-08`` -> ``"5e-8"``: a short decimal literal for a tolerance."""
    mantissa, exponent = f"{v:e}".split("e")
    return f"{mantissa.rstrip('0').rstrip('.')}e{int(exponent)}"


def struct_context(fields: list, lit: Callable[[float], str]) -> list:
    """Template rows of struct fields (:class:`~hapticgen.control.options.Field`) with printed defaults."""
    out = []
    for f in fields:
        d = f.default
        if d is None:
            vals = []
        else:
            vals = [lit(x) if f.ctype == "real" else str(int(x)) for x in (d if f.length else [d])]
        out.append({"name": f.name, "ctype": "hg_real" if f.ctype == "real" else "int", "length": f.length,
                    "unit": f.unit, "doc": f.doc, "defaults": vals})
    return out


def projection_runs(kinds: list) -> list:
    """Maximal runs of parameters that share the projection's step and leak, in parameter order.

    ``robust`` runs are the physical parameters (robust step ``T dz`` and leak ``T (sigma + e |s|)``);
    the others are the exogenous force ``f_h*`` (plain step ``T``, no leak).
    """
    runs = []
    for j, kind in enumerate(kinds):
        robust = kind != "exogenous"
        if runs and runs[-1]["robust"] == robust:
            runs[-1]["end"] = j + 1
            continue
        runs.append({"begin": j, "end": j + 1, "robust": robust})
    return runs


def _hand_columns(par) -> list:
    out = []
    for b, i in enumerate(par.base):
        c = par.columns[i]
        code = _HAND_KIND_CODE.get(c.kind)
        if code is not None:
            out.append({"index": b, "kind": code, "axis": c.axis})
    return out


def _params_context(fields: list, prefix: str, lit) -> dict:
    """The params struct rows (with each field's valid range), the check's parts and the fields' codes."""
    rows = [{**row, "range": FIELD_RANGES[row["name"]].text()} for row in struct_context(fields, lit)]
    checks, always = check_rows(fields, prefix, lit)
    return {"params": rows, "param_rows": checks, "param_always": always, "n_param_rows": len(checks),
            "param_stride": STRIDE, "n_param_parts": len(checks) + 1,
            "n_param_samples": STRIDE * (len(checks) + 1),
            "param_codes": param_codes(fields, prefix), "newton_iter_max": NEWTON_ITER_MAX}


def _check_choices(controller: str, scalar: str, prefix: str, origin: str) -> None:
    if controller not in CONTROLLERS:
        raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)}, found {controller!r}")
    if scalar not in SCALARS:
        raise ValueError(f"scalar must be 'double' or 'float', found {scalar!r}")
    check_prefix(prefix, origin)


def _plant_context(dyn, lit) -> dict:
    names = [s.name for s in dyn.theta]
    return {
        "plant_theta_lines": [", ".join(names[i:i + 6]) + ("," if i + 6 < len(names) else "")
                              for i in range(0, len(names), 6)],
        "plant_theta_nominal": [lit(dyn.theta_nominal[s]) for s in dyn.theta],
        "plant_theta_names_flat": names,
        "nth": len(names),
    }


def encoder_context(dev: Device) -> dict | None:
    r"""Where the encoders of the step's inputs turn: ``E`` with ``theta_enc = E q`` (None: on the joints themselves).

    A joint with a drive of ratio ``N`` has its encoder on the motor (``N q``); the motors of a coupled
    transmission turn as ``A q`` (:func:`~hapticgen.device.coupled.actuator_matrix`); where the step reads motors
    other than the coordinates, their drives' ratios.  The simulator quantizes ``E q`` and reads
    ``q = E^-1 round(E q)`` (``from_encoder``).  Rows of C double literals, full precision.
    """
    names = list(dev.motors) if dev.motors else list(dev.independent)
    joint = {j.name: j for j in dev.joints}
    E = actuator_matrix(dev) if dev.transmission is not None and not dev.motors else sp.eye(len(names))
    for i, q in enumerate(names):
        d = joint[q].drive
        if d is not None and all(E[i, k] == int(i == k) for k in range(len(names))):
            E[i, i] = d.ratio
    if E == sp.eye(len(names)):
        return None

    def rows(X):
        return [[repr(float(X[i, j])) for j in range(X.cols)] for i in range(X.rows)]

    return {"to_encoder": rows(E), "from_encoder": rows(E.inv())}


def transmission_context(dev: Device, scalar: str) -> dict | None:
    r"""The transmission's part of the context (None without one, and the templates print nothing of it).

    ``to_motor``: the rows of ``A^{-T}`` (the law's joint torques -> the actuator torques the step outputs),
    ``from_motor``: the rows of ``A^T`` (actuator -> joint torques, ``<prefix>_joint_torques``), both ``n x n``
    lists of C literals of ``scalar`` type (the exact rationals' nearest doubles, full precision);
    ``actuators``: one line per output naming its motor or joint.  ``A`` is
    :func:`~hapticgen.device.coupled.actuator_matrix` (``G`` on the transmission's joints, the identity
    elsewhere).
    """
    A = actuator_matrix(dev)
    if A is None:
        return None
    tr = dev.transmission
    suffix = "f" if scalar == "float" else ""

    def rows(X):
        return [[repr(float(X[i, j])) + suffix for j in range(X.cols)] for i in range(X.rows)]

    slots = dict(zip(dev.motor_slots, range(len(tr.motors))))
    lines = []
    for i, q in enumerate(dev.independent):
        if i not in slots:
            lines.append(f"joint {q} (no transmission)")
            continue
        r = slots[i]
        combo = " + ".join(("" if g == 1 else "-" if g == -1 else f"{g} ") + j
                           for g, j in zip(tr.matrix[r], tr.joints) if g != 0).replace("+ -", "- ")
        lines.append(f"motor {tr.motors[r]} (theta_{tr.motors[r]} = {combo})")
    return {"to_motor": rows(A.T.inv()), "from_motor": rows(A.T), "actuators": lines}


def motors_context(dyn: Dynamics, f: JointNumeric, start_q: Sequence[float]) -> dict | None:
    """The motors' part of the context (None where the coordinates are the actuated joints).

    ``motor_index``, ``fk_index``: tree indices of the motors and of every other tree coordinate (the unknowns of
    the motors' loop closure, :mod:`hapticgen.model.motors`); ``det_ref``: ``|det J_a|`` at the start
    configuration (the scale ``det_min`` is relative to); ``names``, ``coordinates``: for the header.
    """
    dev = dyn.device
    if not dev.motors:
        return None
    tree = [q.name for q in dyn.kinematics.tree]
    det = abs(float(np.linalg.det(MotorMap(dyn, f).Ja(start_q))))
    return {"motor_index": [tree.index(m) for m in dev.motors],
            "fk_index": [i for i, q in enumerate(tree) if q not in dev.motors],
            "det_ref": repr(det), "names": list(dev.motors), "coordinates": list(dev.independent),
            "revolute": [1 if dyn.kinematics.tree[tree.index(m)] in dyn.ring.revolute else 0 for m in dev.motors]}


def _blocks_context(blocks: list) -> dict | None:
    """``start``, ``rows``, ``cols`` of the C arrays blk_start, blk_rows, blk_cols (None: one block)."""
    if not blocks:
        return None
    start = [0]
    for r, _ in blocks:
        start.append(start[-1] + len(r))
    return {"n": len(blocks), "start": start, "rows": [i for r, _ in blocks for i in r],
            "cols": [j for _, c in blocks for j in c]}


def closure_blocks(dyn: Dynamics) -> list:
    """Independent blocks of ``Phi_p`` (:func:`~hapticgen.model.coordinates.passive_components`: a delta's three
    legs), or ``[]``: kept only if there are at least two and every one is square with at most 3 rows, so that
    the generated code inverts each by its adjugate (``Phi_p^-1`` block-diagonal) instead of factoring the whole
    ``Phi_p``.  Columns index ``dep_index``."""
    blocks = passive_components(dyn.kinematics)
    if len(blocks) < 2 or any(len(r) != len(c) or not 1 <= len(r) <= 3 for r, c in blocks):
        return []
    return blocks


def loop_solver(kin: Kinematics, dyads: tuple, legs: tuple, closed_form: bool = True) -> str:
    """How the generated step solves the loops, for ``generate``'s report: and where delta legs were recognized
    but the motors' forward kinematics is not a trilateration, why the closed form is not used."""
    if dyads or legs:
        return "closed form (planar dyads)" if dyads else "closed form (delta legs)"
    if closed_form and kin.device.motors and spatial_legs(kin):
        return ("Newton's method, warm-started (the loops are delta legs, but the motors are not the three hips of a "
                "platform that only translates, so their forward kinematics is not a trilateration)")
    return "Newton's method, warm-started"


def _kinematics_context(dyn, gen, q_tree, lit, closed_form: bool = True) -> dict:
    kin = dyn.kinematics
    ind = [kin.tree.index(q) for q in kin.independent]
    dep = [kin.tree.index(q) for q in kin.dependent]
    revolute = [1 if q in dyn.ring.revolute else 0 for q in kin.tree]
    assembly = dict(dyn.device.assembly)
    return {
        "nq": dyn.n, "nx": dyn.n, "nt": len(kin.tree), "nd": len(dep),
        "ind_index": ind,
        "dep_index": dep or [0],
        "revolute": revolute,
        "revolute_independent": [revolute[t] for t in ind],
        "assembly": [lit(assembly.get(q.name, 0.0)) for q in kin.tree],
        "has_task": kin.task is not None and not task_is_coordinates(kin),   # else J = I exactly
        "closed": bool(dep),
        "gravity": any(e != 0 for column in dyn.G.terms.values() for e in column),
        "dyads": dyad_context(dyn, gen.dyads, gen.outputs["dyad"], q_tree, lit) if gen.dyads else [],
        "legs": leg_context(dyn, gen.legs, gen.platform, gen.outputs, q_tree, lit) if gen.legs else None,
        "loop_solver": loop_solver(kin, gen.dyads, gen.legs, closed_form),
        "blocks": [] if gen.dyads or not dep else _blocks_context(closure_blocks(dyn)),
        "joint_names": [q.name for q in kin.independent],
        "task_axes": (["xyz"[a] for a in dyn.device.task.axes] if dyn.device.task is not None
                      else [q.name for q in kin.independent]),
    }


def context(dyn: Dynamics, par: Parameterization, controller: str = "admittance", scalar: str = "double",
            prefix: str | None = None, closed_form: bool = True, options: ControllerOptions | None = None) -> dict:
    """The plain template context for one device and controller.

    Parameters
    ----------
    dyn : Dynamics
    par : Parameterization
    controller : {"admittance", "impedance", "coupler"}
    scalar : {"double", "float"}
    prefix : str, optional
        C prefix of every exported name (default: the device name); checked by
        :func:`~hapticgen.codegen.ctext.check_prefix` (a ``ValueError`` names what a bad one collides with).
    closed_form : bool
        ``False`` solves every loop by Newton's method even where a closed form exists
        (:func:`~hapticgen.model.kinematics.planar_dyads`), for comparison and to keep that path tested.
    options : ControllerOptions, optional
        The run-time parameters' defaults (default: those of ``controller``,
        :func:`~hapticgen.control.options.options_for`).

    Returns
    -------
    dict
    """
    dev = dyn.device
    origin = "prefix" if prefix else f"the device name of {dev.source}; choose another with --prefix"
    prefix = prefix or dev.name
    _check_choices(controller, scalar, prefix, origin)
    gen = device_functions(dyn, par, closed_form)
    f = dyn.joint.numeric()
    start_q, start_passive = start_configuration(dyn, f)
    lit = literal(scalar)
    base_kinds = list(par.base_kinds)
    hand_cols = _hand_columns(par)
    ops = gen.ops
    options = options_for(controller) if options is None else options
    composite = composite_on(options)
    fingerprint = hashlib.sha256(repr((dev.fingerprint(), controller, par.model, scalar, prefix,
                                       [s.name for s in par.theta])).encode()).hexdigest()[:16]
    return {
        "prefix": prefix,
        "PREFIX": prefix.upper(),
        "device": dev.name,
        "source": dev.source,
        "description": dev.description.strip().splitlines()[0] if dev.description else "",
        "controller": controller,
        "model": par.model,
        "space": par.space,
        "scalar": scalar,
        "np": par.p,
        "npd": len(gen.dev_cols),
        **_kinematics_context(dyn, gen, f.tree(start_q), lit, closed_form),
        "funcs": gen.funcs,
        "ops": ops,
        "ops_total": sum(ops.values()),
        "ops_step": sum(v for k, v in ops.items() if k in _STEP_FUNCTIONS),
        "regressor_form": gen.regressor_form,
        "plant_form": gen.plant_form,
        **_plant_context(dyn, lit),
        "dev_index": [par.base.index(i) for i in gen.dev_cols] or [0],
        "hand_cols": hand_cols,
        "n_hand": len(hand_cols),
        "theta_names": [s.name for s in par.theta],
        "theta_kinds": base_kinds,
        "projection_runs": projection_runs(base_kinds),
        **_params_context(params_fields(dyn, par, options, scalar, task_box(dyn, f, start_q)),
                          prefix, lit),
        "state": struct_context(state_fields(dyn, par, warm_start=not (gen.dyads or gen.legs), composite=composite),
                                lit),
        "composite": composite,
        **dict(zip(("det_j_ref", "det_phi_ref"), (repr(v) for v in determinant_scales(dyn, f)))),
        "newton_tol": c_exponent_literal(NEWTON_TOL[scalar]),
        "newton_iter_cold": NEWTON_ITER_COLD,
        "fingerprint": fingerprint,
        "version": __version__,
        "start": [float(f"{float(v):.9g}") for v in start_q],
        "start_passive": [float(f"{float(v):.9g}") for v in start_passive],
        "transmission": transmission_context(dev, scalar), "encoders": encoder_context(dev),
        "motors": motors_context(dyn, f, start_q),
    }
