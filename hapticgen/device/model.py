"""The device model: small frozen dataclasses every loader produces.

A device is a kinematic tree of rigid bodies connected by one-DOF joints
(revolute or prismatic) or fixed joints, rooted at a fixed base body, plus
optional loop-closure constraints that turn the tree into closed chains.
All geometric and inertial numbers are exact sympy numbers (decimal strings
become exact rationals) or polynomial expressions in declared symbolic
parameters, so that the symbolic derivation is exact.

Frames follow URDF: the child frame of a joint is
``parent * T_origin * Motion(q) * T_post`` where ``Motion`` is a rotation
about (or translation along) ``axis`` expressed in the frame after
``T_origin``.  ``T_post`` is the identity for URDF joints and carries the
remaining part of a DH row for DH tables.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import sympy as sp

from .transmission import Drive, Transmission

JOINT_TYPES = ("revolute", "prismatic", "fixed")


@dataclass(frozen=True)
class Transform:
    """A rigid transform with exact entries.

    Attributes
    ----------
    R : tuple of 9 sympy.Expr
        Rotation matrix, row-major.
    p : tuple of 3 sympy.Expr
        Translation.
    """

    R: tuple = (1, 0, 0, 0, 1, 0, 0, 0, 1)
    p: tuple = (0, 0, 0)

    def matrix(self) -> sp.Matrix:
        """Rotation as a 3x3 sympy matrix."""
        return sp.Matrix(3, 3, list(self.R))

    def is_identity(self) -> bool:
        """True for the identity transform."""
        return tuple(self.R) == (1, 0, 0, 0, 1, 0, 0, 0, 1) and tuple(self.p) == (0, 0, 0)


IDENTITY = Transform()


@dataclass(frozen=True)
class Inertial:
    """Rigid-body inertia as a user states it (URDF convention).

    Attributes
    ----------
    mass : sympy.Expr
        Mass in kg.
    com : Transform
        Pose of the centre-of-mass frame in the body frame.
    inertia : tuple of 6 sympy.Expr
        ``(ixx, ixy, ixz, iyy, iyz, izz)`` about the centre of mass, in the
        centre-of-mass frame, kg m^2.
    """

    mass: sp.Expr
    com: Transform
    inertia: tuple


@dataclass(frozen=True)
class Body:
    """A rigid body (URDF link); ``inertial`` is None for a massless body."""

    name: str
    inertial: Inertial | None = None


@dataclass(frozen=True)
class Mimic:
    """A URDF ``<mimic>`` coupling: the joint's coordinate is ``multiplier * q_joint + offset``.

    After :func:`~hapticgen.device.assemble.assemble`, ``joint`` is always an independent (non-mimic)
    movable joint: a chain of mimics is composed into one coupling.

    Attributes
    ----------
    joint : str
        The joint mimicked (the master).
    multiplier : sympy.Rational
        ``m`` in ``q = m q_joint + o``; an integer for revolute joints.
    offset : sympy.Expr
        ``o`` [rad or m], a number.
    """

    joint: str
    multiplier: sp.Expr = sp.Integer(1)
    offset: sp.Expr = sp.Integer(0)


@dataclass(frozen=True)
class Joint:
    """A joint connecting ``parent`` to ``child``.

    Attributes
    ----------
    name, type, parent, child : str
        ``type`` is one of ``revolute``, ``prismatic``, ``fixed``
        (URDF ``continuous`` is loaded as ``revolute`` without limits).
    origin, post : Transform
        Fixed transforms before and after the joint motion.
    axis : tuple of 3 sympy.Expr
        Unit axis in the frame after ``origin``.
    damping, friction : float
        Nominal viscous (N m s/rad or N s/m) and Coulomb friction.
    limits : tuple of 2 float or None
        Position limits, if declared.
    mimic : Mimic or None
        For a mimic joint, its coupling to another joint: it is then no coordinate of its own (not
        :attr:`movable`), and moves with ``q = m q_master + o``.  A mimic joint's ``damping`` and
        ``friction`` are its own; the master's are those of the coupled coordinate (its own plus
        ``m**2`` times the viscous and ``|m|`` times the Coulomb friction of its mimics).
    drive : Drive or None
        The joint's drive train (rotor inertia, ratio, motor friction, torque limit), if declared.  Its
        motor-side friction is already in ``damping`` and ``friction`` (``N^2 b_m``, ``|N| f_m``).
    """

    name: str
    type: str
    parent: str
    child: str
    origin: Transform = IDENTITY
    axis: tuple = (0, 0, 1)
    post: Transform = IDENTITY
    damping: float = 0.0
    friction: float = 0.0
    limits: tuple | None = None
    # not in repr: the fingerprint of a device without mimic joints (and the generated code that prints it)
    # stays what it was; Device.fingerprint adds the mimic couplings explicitly
    mimic: Mimic | None = field(default=None, repr=False)
    # not in repr either, for the same reason: Device.fingerprint adds the drives explicitly
    drive: Drive | None = field(default=None, repr=False)

    @property
    def movable(self) -> bool:
        """True for a joint with a coordinate of its own: neither fixed nor a mimic joint."""
        return self.type != "fixed" and self.mimic is None


@dataclass(frozen=True)
class LoopClosure:
    """Two body-fixed points that must coincide along ``axes`` of the base.

    Attributes
    ----------
    name : str
    body_a, body_b : str
    point_a, point_b : tuple of 3 sympy.Expr
        Points in the respective body frames.
    axes : tuple of int
        Base-frame axes (0 = x, 1 = y, 2 = z) on which the points coincide.
    """

    name: str
    body_a: str
    point_a: tuple
    body_b: str
    point_b: tuple
    axes: tuple = (0, 1, 2)


@dataclass(frozen=True)
class TaskSpace:
    """The task point and task axes in which the controller works.

    Attributes
    ----------
    body : str
        Body carrying the task point.
    point : tuple of 3 sympy.Expr
        Task point in that body's frame.
    axes : tuple of int
        Base-frame axes that form the task coordinates x.
    """

    body: str
    point: tuple
    axes: tuple


#: The hand masses per task axis [kg] a controller is designed for when the device file does not say:
#: human hands on a stylus or handle present roughly 0.05 to 0.5 kg.
HAND_MASS_RANGE = (0.05, 0.5)


@dataclass(frozen=True)
class HandModel:
    """Nominal hand impedance of eq. (2), diagonal per task axis, and the range of hand masses to design for.

    Attributes
    ----------
    mass, damping, stiffness : tuple of float
        Nominal ``M_H`` [kg], ``F_dH`` [N s/m], ``K_H`` [N/m] per task axis.
    mass_min, mass_max : tuple of float
        The hand masses per axis the controller must stay stable for (default 0.05 and 0.5 kg: human hands on
        a stylus or handle present roughly this range).  They set the loop gains and the admittance VE's
        hand-inertia compensation (``hand_comp``, the upper end; :mod:`hapticgen.control.gains`), and the
        hands ``hapticgen generate`` certifies for.
    """

    mass: tuple
    damping: tuple
    stiffness: tuple
    mass_min: tuple = ()
    mass_max: tuple = ()


@dataclass(frozen=True)
class Parameter:
    """A symbolic physical parameter with nominal value and plausible bounds."""

    name: str
    nominal: float
    lower: float
    upper: float

    @property
    def symbol(self) -> sp.Symbol:
        """The parameter as a real sympy symbol."""
        return sp.Symbol(self.name, real=True)


@dataclass(frozen=True)
class Workspace:
    """A box over which bounds (m1, m2, eta) are reported.

    Attributes
    ----------
    space : str
        ``"task"`` (box in task coordinates) or ``"joint"`` (box in the
        independent joint coordinates).
    ranges : tuple of (name, lower, upper)
    origin : str
        ``"declared"`` (the device file's ``workspace:``) or ``"joint limits"`` (none declared: the box of
        the independent joints' limits, see :func:`~hapticgen.device.assemble.limits_workspace`).
    """

    space: str
    ranges: tuple
    origin: str = "declared"


@dataclass(frozen=True)
class Device:
    """A complete device description.

    Attributes
    ----------
    name : str
    source : str
        File path or ``builtin:<name>``; used in error messages.
    root : str
        Name of the fixed base body.
    bodies : tuple of Body
    joints : tuple of Joint
        In tree order (every parent appears before its children).
    loops : tuple of LoopClosure
    independent : tuple of str
        Names of the generalized (independent, actuated) coordinates.  For
        a serial chain these are all movable joints in chain order.
    gravity : tuple of 3 float
    task : TaskSpace or None
    hand : HandModel or None
    workspace : Workspace or None
    parameters : tuple of Parameter
    assembly : tuple of (joint name, float)
        Initial guess of every coordinate for closing the loops.
    description : str
    transmission : Transmission or None
        A coupled transmission between motors and actuated joints (``theta_m = G q``), if declared.
    """

    name: str
    source: str
    root: str
    bodies: tuple
    joints: tuple
    loops: tuple = ()
    independent: tuple = ()
    gravity: tuple = (0.0, 0.0, -9.81)
    task: TaskSpace | None = None
    hand: HandModel | None = None
    workspace: Workspace | None = None
    parameters: tuple = ()
    assembly: tuple = ()
    description: str = ""
    # not in repr: Device.fingerprint adds it explicitly, only when declared
    transmission: Transmission | None = field(default=None, repr=False)
    #: the motors (``actuated:``) where ``coordinates:`` declares other independent coordinates; empty: the
    #: coordinates are the actuated joints (:mod:`~hapticgen.device.actuation`); not in repr, like transmission
    motors: tuple = field(default=(), repr=False)
    #: the file declared ``coordinates:`` (even equal to ``actuated:``): kept, not chosen (model.coordinates)
    coordinates_declared: bool = field(default=False, compare=False, repr=False)

    # -- convenience -----------------------------------------------------------
    @property
    def movable_joints(self) -> tuple:
        """Movable joints in tree order (the tree coordinates)."""
        return tuple(j for j in self.joints if j.movable)

    @property
    def mimic_joints(self) -> tuple:
        """The mimic joints (no coordinate of their own), in tree order."""
        return tuple(j for j in self.joints if j.mimic is not None)

    @property
    def dependent(self) -> tuple:
        """Names of the passive tree coordinates eliminated by the loops."""
        return tuple(j.name for j in self.movable_joints if j.name not in self.independent)

    @property
    def actuated(self) -> tuple:
        """The actuated joints (the controller's outputs, in order): :attr:`motors`, else :attr:`independent`."""
        return self.motors or self.independent

    @property
    def drive_joints(self) -> tuple:
        """The movable joints that declare a drive, in tree order."""
        return tuple(j for j in self.movable_joints if j.drive is not None)

    def drive_tau_max(self) -> dict:
        """Independent joint name -> the joint-side torque limit ``|N| k_t i_max`` of its drive, where declared."""
        by_name = {j.name: j for j in self.drive_joints}
        out = {q: by_name[q].drive.tau_max for q in self.actuated
               if q in by_name and by_name[q].drive.tau_max is not None}
        limits = self.transmission.tau_max if self.transmission is not None else None
        if limits is not None:        # a transmission's motor r takes the output slot of motor_slots()[r]
            out.update({self.independent[i]: limits[r] for r, i in enumerate(self.motor_slots)})
        return out

    @property
    def motor_slots(self) -> tuple:
        """Per motor of the transmission (in its order): the index of the controller's torque output it takes.

        The outputs are in the order of :attr:`independent`; the transmission's motors take the positions of its
        joints there, in increasing order (motor 0 the first of them).  Empty without a transmission.
        """
        if self.transmission is None:
            return ()
        return tuple(sorted(self.independent.index(q) for q in self.transmission.joints))

    def hand_mass_range(self, n_axes: int) -> tuple:
        """``(mass_min, mass_max)`` per task axis: the declared hand range, else :data:`HAND_MASS_RANGE`."""
        h = self.hand
        lo = h.mass_min if h is not None and h.mass_min else (HAND_MASS_RANGE[0],) * n_axes
        hi = h.mass_max if h is not None and h.mass_max else (HAND_MASS_RANGE[1],) * n_axes
        return tuple(lo), tuple(hi)

    @property
    def is_closed_chain(self) -> bool:
        """True when the device declares loop closures."""
        return bool(self.loops)

    @property
    def n(self) -> int:
        """Number of independent coordinates."""
        return len(self.independent)

    def body(self, name: str) -> Body:
        """The body called ``name``."""
        for b in self.bodies:
            if b.name == name:
                return b
        raise KeyError(name)

    def parameter_values(self) -> dict:
        """Nominal values of the declared symbolic parameters, by symbol."""
        return {p.symbol: p.nominal for p in self.parameters}

    def fingerprint(self) -> str:
        """Hash of everything that determines the derivation (cache key)."""
        parts = [self.root, repr(self.gravity), repr(self.independent), repr(self.assembly)]
        for seq in (self.bodies, self.joints, self.loops, self.parameters):
            parts += [sp.srepr(x) if isinstance(x, sp.Basic) else repr(x) for x in seq]
        parts += [repr(self.task), repr(self.hand)]
        # only with mimic joints, so that the fingerprint of every other device stays what it was
        parts += [f"mimic {j.name}: {sp.srepr(j.mimic.multiplier)} {j.mimic.joint} + {sp.srepr(j.mimic.offset)}"
                  for j in self.mimic_joints]
        # only with drives, likewise
        parts += [f"drive {j.name}: {j.drive.describe()}" for j in self.joints if j.drive is not None]
        if self.transmission is not None:
            parts.append(f"transmission: {self.transmission.describe()}")
        if self.motors:
            parts.append(f"motors: {', '.join(self.motors)}")
        return hashlib.sha256("\n".join(parts).encode()).hexdigest()
