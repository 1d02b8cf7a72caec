"""The drive train of a joint (:class:`Drive`, read by :mod:`.drives`) and a coupled transmission between motors and
joints (:class:`Transmission`, read by :mod:`.coupled`), as the device model holds them."""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp


@dataclass(frozen=True)
class Drive:
    r"""The drive train of one joint: a motor (rotor) behind a transmission of ratio ``N``.

    The motor angle is ``theta_m = N q``, so the rotor adds the kinetic energy ``1/2 N^2 I_m qd^2``: the
    reflected inertia ``N^2 I_m`` on the joint's diagonal of the tree mass matrix (the rotor is taken as
    turning about an axis fixed in the base, the standard reflected-inertia model: the gyroscopic coupling of
    a rotor carried by a moving link is neglected).  Motor-side viscous ``b_m`` and Coulomb ``f_m`` friction
    act at the joint as ``N^2 b_m`` and ``|N| f_m``; a torque constant ``k_t`` and current limit ``i_max``
    give the joint-side torque limit ``|N| k_t i_max``.

    Attributes
    ----------
    inertia : sympy.Rational or None
        Reflected (joint-side) inertia ``N^2 I_m`` [kg m^2, or kg for a prismatic joint], exact; None when
        the drive declares neither ``rotor_inertia`` nor ``reflected_inertia`` (no inertia parameter).
    ratio : sympy.Rational
        Transmission ratio ``N`` (``theta_m = N q``), non-zero; its sign only sets the motor's direction.
    rotor_inertia : sympy.Rational or None
        ``I_m`` as declared (None when ``reflected_inertia`` was given instead).
    damping, friction : float
        Motor-side viscous ``b_m`` [N m s/rad] and Coulomb ``f_m`` [N m] friction (already added to the
        joint's ``damping`` and ``friction`` as ``N^2 b_m`` and ``|N| f_m`` by the loader).
    torque_constant, current_max : float or None
        ``k_t`` [N m/A] and ``i_max`` [A], both or neither.
    """

    inertia: sp.Expr | None = None
    ratio: sp.Expr = sp.Integer(1)
    rotor_inertia: sp.Expr | None = None
    damping: float = 0.0
    friction: float = 0.0
    torque_constant: float | None = None
    current_max: float | None = None

    @property
    def tau_max(self) -> float | None:
        """The joint-side torque limit ``|N| k_t i_max`` [N m or N], or None without ``k_t`` and ``i_max``."""
        if self.torque_constant is None or self.current_max is None:
            return None
        return abs(float(self.ratio)) * self.torque_constant * self.current_max

    def describe(self) -> str:
        """A deterministic one-line text of every field (for the device fingerprint)."""
        def ex(x):
            return "-" if x is None else sp.srepr(x)
        return (f"inertia {ex(self.inertia)} ratio {ex(self.ratio)} rotor {ex(self.rotor_inertia)} damping "
                f"{self.damping!r} friction {self.friction!r} kt {self.torque_constant!r} imax {self.current_max!r}")


@dataclass(frozen=True)
class Transmission:
    r"""A coupled transmission: motor angles ``theta_m = G q`` on some actuated joints, ``G`` constant.

    One motor may drive a combination of joints (a capstan-driven parallelogram, ``G = [[1, 0], [1, 1]]``;
    a differential, ``G = [[1, 1], [1, -1]] / 2``).  The rotors add the kinetic energy
    ``1/2 qd^T G^T diag(I_m) G qd`` (each motor's ``I_m`` its own parameter ``Im_<motor>`` with the constant
    mass-matrix coefficient ``g_k^T g_k``, ``g_k`` row ``k`` of ``G``: :mod:`hapticgen.model.armature`), and by
    virtual work the joint torques are ``tau = G^T tau_m``: the generated controller outputs ``tau_m =
    G^{-T} tau`` on these joints.

    Attributes
    ----------
    motors : tuple of str, shape (k,)
        Motor names, in the order of ``G``'s rows.
    joints : tuple of str, shape (k,)
        Joint names (actuated, distinct), in the order of ``G``'s columns.
    matrix : tuple of tuple of sympy.Rational, shape (k, k)
        ``G``, exact and invertible.
    rotor_inertia : tuple of sympy.Rational or None, shape (k,)
        ``I_m`` per motor [kg m^2], exact, non-negative; None: the rotors are not modelled.
    torque_constant, current_max : tuple of float or None, shape (k,)
        ``k_t`` [N m/A] and ``i_max`` [A] per motor, both or neither: the motor-side torque limits ``k_t i_max``.
    damping : tuple of float or None, shape (k,)
        Motor-side viscous friction ``b_m`` [N m s/rad] per motor, non-negative: the joint torque
        ``G^T diag(b_m) G qd`` (each motor's ``b_m`` its own parameter ``bm_<motor>`` with the constant
        friction-matrix coefficient ``g_k^T g_k``); None: not modelled.
    """

    motors: tuple
    joints: tuple
    matrix: tuple
    rotor_inertia: tuple | None = None
    torque_constant: tuple | None = None
    current_max: tuple | None = None
    damping: tuple | None = None

    @property
    def G(self) -> sp.Matrix:
        """``G`` as an exact sympy matrix, shape (k, k)."""
        return sp.Matrix([list(row) for row in self.matrix])

    @property
    def tau_max(self) -> tuple | None:
        """The motor-side torque limits ``k_t i_max`` [N m] per motor, or None."""
        if self.torque_constant is None or self.current_max is None:
            return None
        return tuple(k * i for k, i in zip(self.torque_constant, self.current_max))

    def describe(self) -> str:
        """A deterministic one-line text of every field (for the device fingerprint)."""
        def ex(seq):
            return "-" if seq is None else " ".join(sp.srepr(x) if isinstance(x, sp.Basic) else repr(x) for x in seq)
        rows = "; ".join(ex(r) for r in self.matrix)
        return (f"motors {' '.join(self.motors)} joints {' '.join(self.joints)} matrix {rows} rotor "
                f"{ex(self.rotor_inertia)} kt {ex(self.torque_constant)} imax {ex(self.current_max)}"
                + ("" if self.damping is None else f" damping {ex(self.damping)}"))


__all__ = ["Drive", "Transmission"]
