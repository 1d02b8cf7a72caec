r"""The motors of a closed chain whose coordinates are not its actuated joints, numerically.

Where a device declares ``coordinates:`` beside ``actuated:`` (:mod:`hapticgen.device.actuation`),
the derivation is in the coordinates ``q`` and the motors ``q_a`` are other tree joints.  This module
maps between them with the loop closure ``Phi(q_tree) = 0``:

* :meth:`MotorMap.coordinates`: ``q_a -> q`` (Newton's method on ``Phi`` over every tree coordinate that
  is not a motor, warm-started from the last solution, accepted on the declared assembly branch);
* :meth:`MotorMap.Ja`: ``J_a = d q_a / d q``, the motors' rows of ``S = [I; -Phi_p^-1 Phi_a]`` (an
  independent coordinate that is a motor has the unit row);
* velocities and torques by virtual work: ``q_dot = J_a^-1 q_dot_a`` and ``tau_a = J_a^-T tau``.

The generated C does the same (``hg_motors.h``); this is its reference and the simulator's.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .evaluators import PolyEvaluator

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from .dynamics import Dynamics
    from .numeric import JointNumeric


class MotorMap:
    """Motor angles, velocities and torques of a device with :attr:`Device.motors`.

    Parameters
    ----------
    dyn : Dynamics
        A derivation whose device declares motors (``dyn.device.motors`` not empty).
    f : JointNumeric
        Its numeric model (the loop solver and the branch of the assembly configuration).
    """

    def __init__(self, dyn: Dynamics, f: JointNumeric) -> None:
        kin, ring = dyn.kinematics, dyn.ring
        motors = dyn.device.motors
        if not motors:
            raise ValueError(f"{dyn.device.name}: its coordinates are its actuated joints (no motors to map)")
        index = {q.name: i for i, q in enumerate(kin.tree)}
        self.f = f
        self.n = dyn.n
        self.motor_index = [index[m] for m in motors]
        unknown = [q for q in kin.tree if q.name not in motors]
        self.unknown_index = [index[q.name] for q in unknown]
        self.ind_index = [index[q.name] for q in kin.independent]
        ng, nc = len(ring.symbols), len(kin.closure)
        self._phi_u = PolyEvaluator([ring.diff(c, q) for c in kin.closure for q in unknown], ng, (nc, len(unknown)))
        self._phi_q = PolyEvaluator([ring.diff(c, q) for c in kin.closure for q in kin.tree], ng, (nc, len(kin.tree)))
        self.dep_index = [index[q.name] for q in kin.dependent]
        assembly = dict(dyn.device.assembly)
        self._last = np.array([assembly.get(q.name, 0.0) for q in kin.tree])

    def coordinates(self, qa: ArrayLike) -> np.ndarray:
        """The coordinates ``q``, shape (n,), at the motor angles ``qa``, shape (n,).

        Raises
        ------
        ValueError
            If the closure cannot be solved there on the assembly branch.
        """
        qa = np.asarray(qa, dtype=float).reshape(self.n)
        full = self._last.copy()
        full[self.motor_index] = qa
        full, res = self.f.close_loops(full, self.unknown_index, self._phi_u)
        q = full[self.ind_index]
        if not res < 1e-11:
            raise ValueError(f"the loop closure cannot be solved at the motor angles {qa.tolist()} "
                             f"(residual {res:.3g})")
        tree = self.f.tree(q)   # the assembly branch's passive joints at q: the motors must be where they were put
        if not np.allclose(tree[self.motor_index], qa, rtol=0.0, atol=1e-9):
            raise ValueError(f"the motor angles {qa.tolist()} close the loops only off the assembly branch")
        self._last = full
        return q

    def Ja(self, q: ArrayLike) -> np.ndarray:
        """``J_a = d q_a / d q``, shape (n, n), at the coordinates ``q`` (the motors' rows of ``S``)."""
        return self.S(q)[self.motor_index]

    def S(self, q: ArrayLike) -> np.ndarray:
        """``S = d q_tree / d q``, shape (n_tree, n): unit rows for the coordinates, ``-Phi_p^-1 Phi_a`` for the
        passive joints (the solved tree configuration of ``f.tree``)."""
        Pq = self._phi_q(self.f._gens_tree(self.f.tree(q)))
        S = np.zeros((Pq.shape[1], self.n))
        S[self.ind_index] = np.eye(self.n)
        S[self.dep_index] = -np.linalg.solve(Pq[:, self.dep_index], Pq[:, self.ind_index])
        return S

    def velocities(self, q: ArrayLike, qda: ArrayLike) -> np.ndarray:
        """``q_dot = J_a^-1 q_dot_a``, shape (n,)."""
        return np.linalg.solve(self.Ja(q), np.asarray(qda, dtype=float))

    def motor_torques(self, q: ArrayLike, tau: ArrayLike) -> np.ndarray:
        """``tau_a = J_a^-T tau``, shape (n,): the motors' torques doing the work of ``tau`` on the coordinates."""
        return np.linalg.solve(self.Ja(q).T, np.asarray(tau, dtype=float))

    def from_motor_torques(self, q: ArrayLike, tau_a: ArrayLike) -> np.ndarray:
        """``tau = J_a^T tau_a``, shape (n,): the coordinates' torques of the motors' ``tau_a``."""
        return self.Ja(q).T @ np.asarray(tau_a, dtype=float)
