r"""Coupled transmissions of the device format: the top-level ``transmission:`` (read into a
:class:`~hapticgen.device.transmission.Transmission`).

.. code-block:: yaml

    transmission:
      motors: [m1, m2]                # the rows of matrix, in this order
      joints: [q1, q2]                # the columns of matrix: actuated joints, distinct
      matrix: [[1, 0], [1, 1]]        # theta_m = matrix q (square, invertible, exact numbers)
      rotor_inertia: [1.2e-5, 1.2e-5] # I_m per motor [kg m^2] (optional)
      torque_constant: [0.05, 0.05]   # k_t per motor [N m/A] (optional, with current_max)
      current_max: [3, 3]             # i_max per motor [A]: the motor-side tau_max k_t i_max
      damping: [1e-4, 1e-4]           # motor-side viscous b_m per motor [N m s/rad] (optional)

The motor angles are ``theta_m = G q``, the rotors' kinetic energy ``1/2 qd^T G^T diag(I_m) G qd``, and by
virtual work ``tau = G^T tau_m``.  :func:`read_transmission` reads the mapping (numbers exact, ``G`` square and
invertible), :func:`transmission_problems` checks it against the assembled tree (the joints exist, are actuated,
not mimic joints and have no ``drive:`` of their own), and :func:`actuator_matrix` is the constant map from the
actuated coordinates to the controller's torque outputs.
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING

import sympy as sp

from .drives import _exact_number
from .schema import NAMES, VALUES, check_mapping, kind_of, shown, suggest
from .transmission import Transmission
from .values import real

if TYPE_CHECKING:
    from .model import Device

#: The prefix of a motor's rotor-inertia parameter, ``Im_<motor>`` (:mod:`hapticgen.model.armature`).
ROTOR_PREFIX = "Im"
#: The prefix of a motor's viscous-friction parameter, ``bm_<motor>`` (:mod:`hapticgen.model.armature`).
MOTOR_DAMPING_PREFIX = "bm"
#: The keys of ``transmission:`` (``friction`` is known only to be refused with its reason).
TRANSMISSION = {"motors": NAMES, "joints": NAMES, "matrix": "a list of rows of numbers", "rotor_inertia": VALUES,
                "torque_constant": VALUES, "current_max": VALUES, "damping": VALUES, "friction": VALUES}
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")

__all__ = ["read_transmission", "transmission_problems", "actuator_matrix", "ROTOR_PREFIX", "MOTOR_DAMPING_PREFIX",
           "TRANSMISSION"]


def _names(spec: dict, key: str, problems: list) -> list | None:
    value = spec.get(key)
    if not isinstance(value, list) or not value or not all(isinstance(x, str) for x in value):
        if key not in spec:
            problems.append(f"transmission.{key}: missing (expected a list of names)")
        elif value is None or value == []:
            problems.append(f"transmission.{key}: expected a non-empty list of names, found nothing")
        return None      # another wrong kind is reported by the schema check
    for x in value:
        if not _IDENTIFIER.match(x):
            problems.append(f"transmission.{key}: expected names of letters, digits and '_', found {shown(x, 60)}")
            return None
    dup = sorted({x for x in value if value.count(x) > 1})
    if dup:
        problems.append(f"transmission.{key}: each name once, found {', '.join(repr(x) for x in dup)} repeated")
        return None
    return value


def _matrix(spec: dict, k: int, symbols: dict, problems: list) -> sp.Matrix | None:
    """``transmission.matrix`` as an exact ``k x k`` matrix (reported: not square, not numbers, singular)."""
    rows = spec.get("matrix")
    where = "transmission.matrix"
    if not isinstance(rows, list) or not all(isinstance(r, list) for r in rows):
        problems.append(f"{where}: expected a list of {k} rows of {k} numbers (theta_m = matrix q), found "
                        f"{kind_of(rows) if 'matrix' in spec else 'nothing'}")
        return None
    shape = [len(r) for r in rows]
    if len(rows) != k or any(n != k for n in shape):
        problems.append(f"{where}: expected a square {k} x {k} matrix (one row per motor, one column per joint), "
                        f"found {len(rows)} rows of {', '.join(map(str, shape)) or 'no'} entries")
        return None
    before = len(problems)
    G = sp.Matrix([[_exact_number({"v": x}, "v", f"{where}[{i}][{j}]", symbols, problems, sp.Integer(0))
                    for j, x in enumerate(r)] for i, r in enumerate(rows)])
    problems[before:] = [p.replace(".v:", ":") for p in problems[before:]]
    if len(problems) > before:
        return None
    if G.det() == 0:
        problems.append(f"{where}: expected an invertible matrix (the motors must determine the joints), found a "
                        f"singular one (determinant 0, rank {G.rank()} of {k}): {shown(rows, 120)}")
        return None
    return G


def _per_motor(spec: dict, key: str, k: int, problems: list, exact: dict | None = None,
               zero: bool = False) -> tuple | None:
    """``transmission.<key>``: k numbers, exact non-negative rationals with ``exact`` = symbols, else positive
    floats (non-negative with ``zero``)."""
    if key not in spec:
        return None
    value, where = spec[key], f"transmission.{key}"
    if not isinstance(value, list) or len(value) != k:
        problems.append(f"{where}: expected {k} numbers (one per motor), found {shown(value, 80)}")
        return None
    before = len(problems)
    if exact is not None:
        out = tuple(_exact_number({"v": x}, "v", f"{where}[{i}]", exact, problems, sp.Integer(0))
                    for i, x in enumerate(value))
        problems[before:] = [p.replace(".v:", ":") for p in problems[before:]]
    else:
        out = tuple(real(x, f"{where}[{i}]", problems) for i, x in enumerate(value))
    if len(problems) == before:
        for i, x in enumerate(out):
            nonneg = exact is not None or zero
            if x < 0 or not (nonneg or x > 0):
                problems.append(f"{where}[{i}]: expected a {'non-negative' if nonneg else 'positive'} "
                                f"number, found {shown(value[i])}")
    return out if len(problems) == before else None


def read_transmission(value: object, symbols: dict, problems: list) -> Transmission | None:
    """The top-level ``transmission:`` mapping as a :class:`Transmission`, or None (absent or unreadable).

    Parameters
    ----------
    value : object
        The value of the ``transmission:`` key (keys :data:`TRANSMISSION`).
    symbols : dict
        The declared parameters (named in the message of a value that uses one: these are numbers).
    problems : list of str
        Problems are appended here (each names ``transmission.<key>``, expected and found).
    """
    if value is None or not check_mapping(value, TRANSMISSION, "transmission", problems):
        return None
    before = len(problems)
    motors, joints = _names(value, "motors", problems), _names(value, "joints", problems)
    if motors is None or joints is None:
        return None
    if len(motors) != len(joints):
        problems.append(f"transmission: expected as many motors as joints (a square matrix), found {len(motors)} "
                        f"motors ({', '.join(motors)}) and {len(joints)} joints ({', '.join(joints)})")
        return None
    k = len(motors)
    G = _matrix(value, k, symbols, problems)
    inertia = _per_motor(value, "rotor_inertia", k, problems, exact=symbols)
    kt = _per_motor(value, "torque_constant", k, problems)
    imax = _per_motor(value, "current_max", k, problems)
    damping = _per_motor(value, "damping", k, problems, zero=True)
    if "friction" in value:
        problems.append("transmission.friction: motor-side Coulomb friction of a coupled transmission is not "
                        "modelled (its joint torque G^T diag(f_m) sign(G qd) is not a per-joint term); declare the "
                        "joint-side friction of the joints instead (joints: friction), or remove the key")
    for key, other in (("torque_constant", "current_max"), ("current_max", "torque_constant")):
        if key in value and other not in value:
            problems.append(f"transmission: '{key}' given without '{other}' (the motor torque limit is "
                            "torque_constant current_max)")
    if len(problems) > before or G is None:
        return None
    return Transmission(motors=tuple(motors), joints=tuple(joints),
                        matrix=tuple(tuple(G[i, j] for j in range(k)) for i in range(k)),
                        rotor_inertia=inertia, torque_constant=kt, current_max=imax, damping=damping)


def transmission_problems(tr: Transmission | None, joints: list, independent: tuple, parameter_names: list) -> list:
    """Problems of a transmission in the assembled tree: its joints must be actuated joints of the device (not
    mimic joints, no ``drive:`` of their own), and no declared parameter may be named ``Im_<motor>``."""
    if tr is None:
        return []
    problems = []
    by_name = {j.name: j for j in joints}
    for q in tr.joints:
        j = by_name.get(q)
        if j is not None and not j.movable:
            problems.append(f"transmission.joints: '{q}' is a {'mimic' if j.mimic is not None else 'fixed'} joint; "
                            f"a transmission drives actuated joints ({', '.join(independent)})")
        elif j is None:
            problems.append(f"transmission.joints: unknown joint {shown(q, 60)}{suggest(q, list(by_name))} "
                            f"(actuated joints: {', '.join(independent) or 'none'})")
        elif q not in independent:
            problems.append(f"transmission.joints: '{q}' is a passive joint; a transmission drives actuated joints "
                            f"({', '.join(independent)})")
        elif j.drive is not None:
            problems.append(f"joint '{q}' drive: '{q}' is driven by the transmission; declare its motor there "
                            "(transmission.rotor_inertia, torque_constant, current_max), not as a drive:")
    for prefix, what, given in ((ROTOR_PREFIX, "rotor inertia", tr.rotor_inertia),
                                (MOTOR_DAMPING_PREFIX, "viscous friction", tr.damping)):
        for m in tr.motors if given is not None else ():
            for name in (f"{prefix}_{m}", f"{prefix}_{m}R"):
                if name in parameter_names:
                    problems.append(f"parameters.{name}: reserved name: the derivation's symbol '{name}' is the "
                                    f"{what} of motor '{m}' (transmission); rename the parameter")
    return problems


def actuator_matrix(device: Device) -> sp.Matrix | None:
    r"""The constant ``n x n`` map from the actuated coordinates ``q`` to the actuator coordinates, or None.

    Row ``motor_slots[r]`` (:attr:`~hapticgen.device.model.Device.motor_slots`) is motor ``r``'s row of ``G``
    over the columns of its joints; every other row is that of the identity (a joint without a transmission is
    its own actuator).  The controller's outputs are ``tau_out = A^{-T} tau`` and the plant's joint torques
    ``tau = A^T tau_out``.
    """
    tr = device.transmission
    if tr is None:
        return None
    n = len(device.independent)
    A = sp.eye(n)
    cols = [device.independent.index(q) for q in tr.joints]
    for r, row in enumerate(device.motor_slots):
        A[row, :] = sp.zeros(1, n)
        for c, g in zip(cols, tr.matrix[r]):
            A[row, c] = g
    return A
