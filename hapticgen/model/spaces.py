r"""Joint- and task-space sympy views of a :class:`~hapticgen.model.dynamics.Dynamics` (for inspection).

Task space (square, invertible task Jacobian J, ``xd = J qd``):

.. math::

    M_x = J^{-T} M J^{-1},\quad
    C_x = J^{-T} (C - M J^{-1} \dot J) J^{-1},\quad
    G_x = J^{-T} G,\quad F_x = J^{-T} F J^{-1}.

The numeric callables are in :mod:`hapticgen.model.numeric`.
"""

from __future__ import annotations

from functools import cached_property
from typing import TYPE_CHECKING

import sympy as sp

from .evaluators import PolyEvaluator, flatten
from .numeric import JointNumeric, TaskNumeric
from .symbolic import christoffel_C

if TYPE_CHECKING:
    from .dynamics import Dynamics

__all__ = ["JointSpace", "TaskSpaceDynamics", "JointNumeric", "TaskNumeric", "PolyEvaluator", "flatten",
           "christoffel_C"]


class JointSpace:
    """Joint-space sympy matrices of a Dynamics (lazy), symbolic in theta.

    ``M``, ``C``, ``G``, ``F`` are sympy matrices in ``sin(q)``, ``cos(q)``,
    the velocities ``qd`` and the parameters ``theta``.  For closed chains
    they also contain the passive coordinates, which are implicit functions
    of ``q`` through the loop closure; ``delta`` is the determinant of the
    closure Jacobian with respect to them.
    """

    def __init__(self, dyn: Dynamics) -> None:
        self.dyn = dyn

    def _sym(self, quantity):
        dyn = self.dyn
        ring = dyn.ring
        den = ring.to_sympy(dyn.delta) ** quantity.power
        first = next(iter(quantity.terms.values()))
        is_mat = isinstance(first[0], list)
        shape = (len(first), len(first[0])) if is_mat else (len(first), 1)
        out = sp.zeros(*shape)
        for sym, X in quantity.terms.items():
            w = 1 if sym is None else sym
            for i in range(shape[0]):
                for j in range(shape[1]):
                    x = X[i][j] if is_mat else X[i]
                    if x != 0:
                        out[i, j] += w * ring.to_sympy(x)
        return out / den if quantity.power else out

    @cached_property
    def M(self) -> sp.Matrix:
        """The joint-space mass matrix."""
        return self._sym(self.dyn.M)

    @cached_property
    def G(self) -> sp.Matrix:
        """The gravity vector."""
        return self._sym(self.dyn.G)

    @cached_property
    def F(self) -> sp.Matrix:
        """The viscous friction matrix."""
        return self._sym(self.dyn.F)

    @cached_property
    def dM(self) -> list:
        """``dM/dq_k``, one matrix per coordinate."""
        return [self._sym(q) for q in self.dyn.dM]

    @cached_property
    def C(self) -> sp.Matrix:
        """The Christoffel ``C(q, qd)`` in the velocities ``dyn.qd``."""
        return sp.Matrix(christoffel_C([m.tolist() for m in self.dM], list(self.dyn.qd)))

    def numeric(self, theta: dict | None = None) -> JointNumeric:
        """Numeric callables at the nominal (or given) parameter values."""
        return JointNumeric(self.dyn, theta)



class TaskSpaceDynamics:
    """Task-space dynamics; sympy matrices formed with the adjugate of J (small n)."""

    def __init__(self, dyn: Dynamics) -> None:
        self.dyn = dyn

    @cached_property
    def J(self) -> sp.Matrix:
        """The task Jacobian ``dx/dq``."""
        return JointSpace(self.dyn)._sym(self.dyn.J)

    @cached_property
    def x(self) -> sp.Matrix:
        """The task map ``x(q)``."""
        return JointSpace(self.dyn)._sym(self.dyn.x)

    @cached_property
    def _Jinv(self) -> sp.Matrix:
        J = self.J
        return J.adjugate() / J.det()

    @cached_property
    def M(self) -> sp.Matrix:
        """``M_x = J^-T M J^-1``."""
        Ji = self._Jinv
        return Ji.T * self.dyn.joint.M * Ji

    @cached_property
    def G(self) -> sp.Matrix:
        """``G_x = J^-T G``."""
        return self._Jinv.T * self.dyn.joint.G

    @cached_property
    def F(self) -> sp.Matrix:
        """``F_x = J^-T F J^-1``."""
        Ji = self._Jinv
        return Ji.T * self.dyn.joint.F * Ji

    @cached_property
    def Jdot(self) -> sp.Matrix:
        """``dJ/dt = sum_k dJ/dq_k qd_k`` (symbolic in the joint velocities ``dyn.qd``)."""
        js = JointSpace(self.dyn)
        return sum((js._sym(d) * qk for d, qk in zip(self.dyn.dJ, self.dyn.qd)), sp.zeros(self.dyn.n))

    @cached_property
    def C(self) -> sp.Matrix:
        """``C_x = J^-T (C - M J^-1 Jdot) J^-1``, a function of q and the joint velocities ``dyn.qd``
        (substitute ``qd = J^-1 xd`` for the task velocity)."""
        Ji = self._Jinv
        return Ji.T * (self.dyn.joint.C - self.dyn.joint.M * Ji * self.Jdot) * Ji

    def numeric(self, theta: dict | None = None) -> TaskNumeric:
        """Numeric task-space callables at the nominal (or given) parameter values."""
        return TaskNumeric(JointNumeric(self.dyn, theta))

