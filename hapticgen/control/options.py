"""Controller options: the controllers, models and scalar types offered, and the params and state structs.

One definition of every choice and default the generated controller exposes: the lists the CLI offers
(:data:`CONTROLLERS`, :data:`MODELS`, :data:`SCALARS`), the loop-closure solver's tolerance and
iteration counts, the robust-adaptation defaults, and the fields of the generated ``params`` and
``state`` structs with their units, documentation and defaults (Table 1 of the paper where it applies).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from ..identification.columns import MODELS
from ..model import workspace
from .gains import loop_gains
from .validity import FIELD_RANGES, check_value, field_problems

if TYPE_CHECKING:
    from ..identification.regressor import Parameterization
    from ..model.dynamics import Dynamics

__all__ = ["CONTROLLERS", "MODELS", "SCALARS", "SIMULATED_MODELS", "NEWTON_TOL", "NEWTON_ITER", "NEWTON_ITER_COLD",
           "ControllerOptions", "AdmittanceOptions", "ImpedanceOptions", "CouplerOptions", "OPTIONS", "options_for",
           "Field", "params_fields", "state_fields", "parse_assignments"]

#: The controllers: the adaptive law with an admittance-type VE (eqs. 8-12), with an impedance-type
#: VE (eqs. 13-16), and the conventional spring-damper coupler (the baseline).
CONTROLLERS = ("admittance", "impedance", "coupler")
#: The models the closed-loop experiments and the Z-width analysis offer (both adapt the hand's force).
SIMULATED_MODELS = ("full", "lumped")
#: Scalar types of the generated code.
SCALARS = ("double", "float")

#: Loop-closure residual accepted by Newton's method, per scalar type (float: above the ~3e-8
#: rounding floor of the pantograph's closure and below the 1e-5 torque accuracy).
NEWTON_TOL = {"double": 1e-14, "float": 5e-8}
#: Newton iterations per sample of the step (warm-started from the previous sample).
NEWTON_ITER = 8
#: Newton iterations of the exported functions that start cold from the caller's guess.
NEWTON_ITER_COLD = 20


@dataclass(frozen=True)
class Field:
    """One struct field: C name, C type (``real`` or ``int``), length (0 = scalar), unit, doc, default."""

    name: str
    ctype: str
    length: int
    unit: str
    doc: str
    default: object


def _option(default, unit: str, doc: str, per: str | None = None):
    """A documented option: its default, unit and documentation; ``per`` ``"axis"`` or ``"joint"`` for vectors."""
    return field(default=default, metadata={"unit": unit, "doc": doc, "per": per})


@dataclass(frozen=True)
class ControllerOptions:
    """The generated controller's run-time parameters that are choices, with their documented defaults.

    Every field becomes a field of the generated ``PREFIX_params`` struct and its default in
    ``PREFIX_default_params`` (Table 1 of the paper where it applies).  Vectors (``per`` axis or
    joint) take the same default on every axis.  The device-derived fields (adaptation gains,
    projection bounds, theta0, wall normal and offset, workspace box) are computed by
    :func:`params_fields`.  One subclass per controller holds its wall defaults, the walls of the
    paper's experiments: :class:`AdmittanceOptions`, :class:`ImpedanceOptions`, :class:`CouplerOptions`.
    """

    #: The VE of the controller the options are for (the gains' rules differ: control/gains.py).
    VE: ClassVar[str] = "admittance"

    T: float = _option(1.0 / 2048.0, "s", "sample period")
    Kd: float | None = _option(10.0, "N s/m", "feedback gain K_d per task axis (eq. 8)", "axis")
    Lambda: float | None = _option(None, "1/s", "reference gain Lambda per task axis (eq. 11); None: 100 (Table 1), "
                                   "lowered to 30 N s/m / M_a on devices heavier than 0.3 kg (control/gains.py)",
                                   "axis")
    # Robust adaptation, chosen by measurement (``python benchmarks/robust_adaptation.py``: 60 s
    # push-and-slide on the pantograph's constraint wall, 20 000 counts/rev, 100 Hz velocity filter,
    # one-sample delay; docs/controllers.md).  Velocity quantization noise ``n`` enters both ``s`` (+n)
    # and ``xdd_r`` (-Lambda n), so the plain gradient of a mass parameter has the bias
    # ``Gamma Lambda E[n^2] > 0`` and pushes it onto its upper bound within a second; the dead zone
    # (about twice the RMS noise of s) removes most of that bias and the leak brings back what remains.
    adapt_deadzone: float = _option(0.03, "m/s", "dead zone on |s| for the physical parameters: their gradient is "
                                    "scaled by max(0, 1 - dz/|s|) (0: off; default measured for the pantograph, "
                                    "see README)")
    adapt_sigma: float = _option(1.0, "1/s", "sigma-modification: theta_dot += -sigma (theta_hat - theta0) on the "
                                 "physical parameters, not on f_h* (0: off; default measured, see README)")
    adapt_e: float = _option(0.0, "1/m", "e-modification: theta_dot += -e |s| (theta_hat - theta0), same "
                             "parameters (0: off)")
    # An adaptation gain that drops in contact, chosen by measurement (``python benchmarks/contact_adaptation.py``:
    # 10 000 and 16 000 N/m walls at 8 workspace points, 0.05 and 0.5 kg hands; docs/controllers.md).
    adapt_contact: float = _option(0.1, "-", "scale of the physical parameters' adaptation step while in contact "
                                   "(the sample's environment force f_e nonzero): 1 off, 0 frozen in contact (the "
                                   "f_h* estimate keeps adapting; default measured, see docs/controllers.md)")
    # The rendered-mass bound (issue 15, item 4), evaluated against the element-wise box alone by
    # benchmarks/mass_bound.py (docs/controllers.md).
    mass_bound: int = _option(0, "-", "rendered-mass bound: 1 keeps the device model's mass at the current "
                              "configuration within mass_tol of the nominal one, (1 - mass_tol) M(q, theta0) <= "
                              "M(q, theta_hat) <= (1 + mass_tol) M(q, theta0) (task space: M_x, hand columns not "
                              "included), by moving the physical parameters toward theta0 after the projection; 0 "
                              "off (the element-wise box only)")
    mass_tol: float = _option(0.25, "-", "rendered-mass bound: relative tolerance (mass_bound 1)")
    ref_bandwidth: float = _option(0.0, "rad/s", "admittance: bandwidth w_r of the filtered position error e_f "
                                   "in the reference, xd_r = xd_e - Lambda e_f, xdd_r = xdd_e - Lambda w_r (e - e_f) "
                                   "(0: eq. 11 as the paper)")
    # Composite adaptation (issue 15), measured by benchmarks/composite_adaptation.py; generated only if > 0.
    adapt_composite: float = _option(0.0, "-", "composite adaptation (Slotine and Li 1989): weight kappa of the "
                                     "prediction-error term kappa W_f^T (e / K_d) in the physical parameters' "
                                     "gradient, e = W_f theta_hat - f_f, W_f and f_f the regressor Y(x, xd, xd, "
                                     "xdd) and the commanded task force low-passed at composite_bandwidth (0: off; "
                                     "generated only when set > 0 at generation)")
    composite_bandwidth: float = _option(125.0, "rad/s", "composite adaptation: bandwidth w_c of the filters of "
                                         "W_f and f_f (forward Euler, w_c T at most 1)")
    m_tool: float = _option(0.35, "kg", "virtual tool mass (admittance VE)")
    # Hand-inertia compensation of the admittance VE, chosen by measurement (docs/controllers.md): the
    # sampled loop through the hand's mass M_H behind the force sensor has the gain (M_H - m_c) / (m_tool + m_c)
    # instead of M_H / m_tool; None: the upper end of the device's declared hand-mass range per axis
    # (over-compensation keeps that gain small and negative; control/gains.py).
    hand_comp: float | None = _option(None, "kg", "hand-inertia compensation m_c per task axis: admittance VE, "
                                      "the tool integrated as (m_tool + m_c) xdd_e = f_h + m_c xdd_e(previous "
                                      "sample) + f_e - b_tool xd_e; impedance VE, the hand force filtered as "
                                      "fh_bar' = C_h (f_h + m_c xddh(previous) - fh_bar), C_h = C / (1 + A C m_c) "
                                      "(0: off, the plain VE of eq. 12 or 14; default: the upper end of the "
                                      "declared hand-mass range)", "axis")
    b_tool: float = _option(0.0, "N s/m", "virtual tool damping (admittance VE)")
    A: float = _option(0.01, "m/(N s)", "impedance-VE reference gain A (eq. 13)")
    C: float = _option(400.0, "rad/s", "first-order filter bandwidth C (eqs. 14-15)")
    beta: float = _option(0.05, "-", "impedance-VE velocity weight beta (eq. 13; not legible in the paper, "
                          "chosen: damping A^-1 beta = 5 N s/m)")
    imp_velocity: int = _option(1, "-", "velocity fed back in eq. 13: 0 the filtered device velocity (the paper), "
                                "1 the filtered reference velocity xd_r (an internal model: the rendered mass no "
                                "longer depends on s or on the velocity estimate's lag; default, see README)")
    k_wall: float = _option(10000.0, "N/m", "wall stiffness")
    b_wall: float = _option(300.0, "N s/m", "wall damping")
    tau_max: float = _option(5.0, "N m or N", "actuator saturation per joint", "joint")
    acc_max: float = _option(100.0, "m/s^2", "saturation of the VE acceleration xdd_e")
    ve_mode: int = _option(1, "-", "admittance VE: 0 free, 1 spring-damper wall, 2 constraint wall, "
                           "3 double mass-spring-damper")
    stop_samples: int = _option(10, "-", "samples to stop the tool at a constraint wall / plastic impact")
    M1: float = _option(0.5, "kg", "double mass-spring-damper: first mass")
    M2: float = _option(0.5, "kg", "double mass-spring-damper: second mass")
    k1: float = _option(1000.0, "N/m", "double mass: spring M1-M2")
    k2: float = _option(1000.0, "N/m", "double mass: spring M2-ground")
    b1: float = _option(3.0, "N s/m", "double mass: damper M1-M2")
    b2: float = _option(3.0, "N s/m", "double mass: damper M2-ground")
    det_min: float = _option(1e-6, "-", "singularity threshold, relative: the step faults (3) where |det J| <= "
                             "det_min HG_DET_J_REF or |det Phi_p| <= det_min HG_DET_PHI_REF, the medians of both over "
                             "the declared workspace (in the source), so one value fits any device's size")
    newton_tol: float | None = _option(None, "m", "loop-closure residual accepted by Newton's method (float: 5e-8, "
                                       "above the ~3e-8 rounding floor of the pantograph's closure and below the "
                                       "1e-5 torque accuracy)")
    newton_iter: int = _option(NEWTON_ITER, "-", "maximum Newton iterations per sample")
    # Time-domain passivity observer and controller at the hand port (Hannaford and Ryu 2002), an optional last
    # safety layer of the admittance step, off by default; what it costs and what it does not stop is measured
    # in docs/controllers.md (``python benchmarks/passivity.py``, ``results_passivity.json``).
    po_mode: int = _option(0, "-", "admittance step (not _control): passivity layer at the hand port: 0 off, 1 "
                           "observer (E += f_h . "
                           "(x - x_prev), the work of the measured hand force on the device, capped at "
                           "po_energy_max, in the state), 2 observer and controller (E < 0: a series damper, "
                           "x_e += T beta f_h and this sample's xd_e + beta f_h, beta = min(-E / (T |f_h|^2), "
                           "po_beta_max))")
    po_energy_max: float = _option(0.05, "J", "admittance: cap of the observed energy E, the credit the observer "
                                   "keeps (+Inf: uncapped; default measured, see README); NaN or negative: invalid "
                                   "(code 5), with po_mode 1, 2 a fault 4 at once")
    po_beta_max: float = _option(0.001, "m/(N s)", "admittance: largest conductance beta of the passivity "
                                 "controller, whose series damper is at least 1 / po_beta_max (default measured, "
                                 "see README); NaN, Inf or negative: invalid (code 5), with po_mode 2 a fault 4 at "
                                 "once")


@dataclass(frozen=True)
class AdmittanceOptions(ControllerOptions):
    """The adaptive controller with the admittance-type VE; wall of case 1 (10 000 N/m, 300 N s/m)."""


@dataclass(frozen=True)
class ImpedanceOptions(ControllerOptions):
    """The adaptive controller with the impedance-type VE; the wall of Fig. 11 (1000 N/m, 20 N s/m)."""

    VE: ClassVar[str] = "impedance"
    Kd: float | None = _option(None, "N s/m", "feedback gain K_d per task axis (eq. 8); None: 10 (Table 1), raised "
                               "in task space to damp the f_h* loop that transparency asks for, up to 40 "
                               "(control/gains.py)", "axis")

    k_wall: float = _option(1000.0, "N/m", "wall stiffness")
    b_wall: float = _option(20.0, "N s/m", "wall damping")


@dataclass(frozen=True)
class CouplerOptions(ControllerOptions):
    """The conventional spring-damper coupler; the wall of Fig. 5, right (4000 N/m, 40 N s/m)."""

    VE: ClassVar[str] = "coupler"

    k_wall: float = _option(4000.0, "N/m", "wall stiffness")
    b_wall: float = _option(40.0, "N s/m", "wall damping")


#: The options class of each controller.
OPTIONS = {"admittance": AdmittanceOptions, "impedance": ImpedanceOptions, "coupler": CouplerOptions}


def composite_on(options: ControllerOptions) -> bool:
    """Whether the composite adaptation is generated: an adaptive controller whose ``adapt_composite`` is > 0."""
    return options.VE != "coupler" and float(options.adapt_composite) > 0


def options_for(controller: str, **changes) -> ControllerOptions:
    """The default options of ``controller``, with ``changes`` applied (unknown names raise TypeError)."""
    if controller not in OPTIONS:
        raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)}, found {controller!r}")
    return OPTIONS[controller](**changes)


class _FieldMaker:
    """Struct fields from :class:`ControllerOptions` (defaults, unit, doc) for one device."""

    def __init__(self, options: ControllerOptions, nx: int, nq: int, scalar: str):
        self.options, self.length, self.scalar = options, {None: 0, "axis": nx, "joint": nq}, scalar
        self.fields = {f.name: f for f in dataclasses.fields(options)}

    def __call__(self, name: str, default: object = None) -> Field:
        """The field of option ``name``; ``default`` replaces an option left at None (a device-derived default)."""
        f = self.fields[name]
        value = getattr(self.options, name)
        if name == "newton_tol" and value is None:
            value = NEWTON_TOL[self.scalar]
        if value is None:
            value = default
        length = self.length[f.metadata["per"]]
        ctype = "int" if f.type in ("int", int) else "real"
        if length and isinstance(value, (list, tuple)):
            if len(value) != length:
                raise ValueError(f"option {name}: expected {length} values, found {len(value)}")
            return Field(name, ctype, length, f.metadata["unit"], f.metadata["doc"], list(value))
        return Field(name, ctype, length, f.metadata["unit"], f.metadata["doc"],
                     [value] * length if length else value)


def _tau_max(o: _FieldMaker, options: ControllerOptions, dyn: Dynamics) -> Field:
    """The ``tau_max`` field: left at its default, a driven joint's is ``|N| k_t i_max`` (Device.drive_tau_max)."""
    f = o("tau_max")
    limits = dyn.device.drive_tau_max()
    if not limits or options.tau_max != type(options).__dataclass_fields__["tau_max"].default:
        return f
    return dataclasses.replace(f, default=[limits.get(q, v) for q, v in zip(dyn.device.independent, f.default)])


def params_fields(dyn: Dynamics, par: Parameterization, options: ControllerOptions | str, scalar: str = "double",
                  task_box: tuple | None = None) -> list:
    """The params struct, with units, documentation and defaults.

    Parameters
    ----------
    dyn : Dynamics
    par : Parameterization
    options : ControllerOptions or str
        The options (or a controller name, for its defaults).
    scalar : {"double", "float"}
    task_box : tuple, optional
        ``(x_min, x_max, centre)`` from :func:`~hapticgen.model.workspace.task_box` (computed if not given).

    Returns
    -------
    list of Field
        In struct order.
    """
    if isinstance(options, str):
        options = options_for(options)
    nx = dyn.n
    if task_box is None:
        f = dyn.joint.numeric()
        task_box = workspace.task_box(dyn, f, workspace.start_configuration(dyn, f)[0])
    xmin, xmax, center = task_box
    normal = [1.0] + [0.0] * (nx - 1)
    margin = [0.25 * (b - a) for a, b in zip(xmin, xmax)]
    gains = loop_gains(par, options, dyn.device.hand_mass_range(nx))
    o = _FieldMaker(options, nx, dyn.n, scalar)
    F = Field
    fields = [
        o("T"), o("Kd", list(gains.Kd)), o("Lambda", list(gains.Lambda)),
        F("Gamma", "real", par.p, "-", "adaptation gains (diagonal of Gamma, eq. 19; f_h*: control/gains.py)",
          list(gains.gamma)),
        F("theta_min", "real", par.p, "-", "lower projection bounds of theta_hat", list(par.theta_min)),
        F("theta_max", "real", par.p, "-", "upper projection bounds of theta_hat", list(par.theta_max)),
        F("theta0", "real", par.p, "-", "initial theta_hat (nominal base parameters)", list(par.theta_nominal)),
        o("adapt_deadzone"), o("adapt_sigma"), o("adapt_e"), o("adapt_contact"),
        o("mass_bound"), o("mass_tol"), o("ref_bandwidth"),
        *([o("adapt_composite"), o("composite_bandwidth")] if composite_on(options) else []), o("m_tool"),
        o("hand_comp", list(gains.hand_comp)), o("b_tool"),
        o("A"), o("C"), o("beta"),
        o("imp_velocity"), o("k_wall"), o("b_wall"),
        F("wall_normal", "real", nx, "-", "unit wall normal; contact where dot(wall_normal, x) > wall_offset",
          normal),
        F("wall_offset", "real", 0, "m", "wall position along the normal (0.02 m from the workspace centre)",
          float(np.dot(normal, center) + 0.02)),
        _tau_max(o, options, dyn), o("acc_max"),
        F("x_min", "real", nx, "m", "workspace box (out of box: fault); declared workspace + 25 %",
          [a - m for a, m in zip(xmin, margin)]),
        F("x_max", "real", nx, "m", "workspace box (out of box: fault); declared workspace + 25 %",
          [b + m for b, m in zip(xmax, margin)]),
        o("ve_mode"), o("stop_samples"), o("M1"), o("M2"), o("k1"), o("k2"), o("b1"), o("b2"), o("det_min"),
        o("newton_tol"), o("newton_iter"), o("po_mode"), o("po_energy_max"), o("po_beta_max"),
    ]
    problems = field_problems(fields)
    if problems:
        raise ValueError("invalid controller parameters (valid ranges: docs/controllers.md): " + "; ".join(problems))
    return fields


def state_fields(dyn: Dynamics, par: Parameterization, warm_start: bool = True, composite: bool = False) -> list:
    """Fields of the state struct; ``warm_start``: closed chains keep Newton's warm starts (``qp``, ``qpd``; ``qfk``,
    ``qfkd`` where the motors are other joints); ``composite``: the composite adaptation's filters."""
    nx, nd = dyn.n, len(dyn.kinematics.dependent)
    F = Field
    out = [
        F("theta_hat", "real", par.p, "-", "adapted parameters", None),
        F("xe", "real", nx, "m", "VE tool position", None),
        F("xde", "real", nx, "m/s", "VE tool velocity", None),
        F("xdde", "real", nx, "m/s^2", "VE tool acceleration (saturated)", None),
        F("x0", "real", nx, "m", "tool stop position at a constraint wall", None),
        F("fh_bar", "real", nx, "N", "filtered hand force (impedance VE)", None),
        F("fe_bar", "real", nx, "N", "filtered environment force (impedance VE)", None),
        F("xd_bar", "real", nx, "m/s", "filtered velocity (impedance VE)", None),
        F("xddh", "real", nx, "m/s^2", "impedance VE: the hand path's share of xdd_r, last sample (hand-inertia "
          "compensation)", None),
        F("x", "real", nx, "m", "last task position", None),
        F("s", "real", nx, "m/s", "last sliding variable s = xd - xd_r", None),
        F("ef", "real", nx, "m", "admittance: filtered position error e_f of the reference (ref_bandwidth)", None),
        *([F("cf_xd", "real", nx, "m/s", "composite adaptation: the task velocity of the last sample", None),
           F("cf_f", "real", nx, "N", "composite adaptation: the filtered commanded task force f_f", None),
           F("cf_W", "real", nx * par.p, "-", "composite adaptation: the filtered regressor W_f (row-major NX x NP)",
             None)] if composite else []),
        F("f_ff", "real", nx, "N", "last feedforward force Y_r theta_hat (task space)", None),
        F("f_fb", "real", nx, "N", "last feedback force -K_d s", None),
        F("f_e", "real", nx, "N", "last environment force", None),
        F("m1x", "real", 0, "m", "double mass: M1 displacement along the normal", None),
        F("m1v", "real", 0, "m/s", "double mass: M1 velocity", None),
        F("m2x", "real", 0, "m", "double mass: M2 displacement", None),
        F("m2v", "real", 0, "m/s", "double mass: M2 velocity", None),
        F("vc", "real", 0, "m/s", "plastic impact: common target velocity", None),
        F("contact", "int", 0, "-", "contact phase: 0 free, 1 stopping, 2 held / coupled", None),
        F("stop_left", "int", 0, "-", "samples left in the stopping phase", None),
        F("initialized", "int", 0, "-", "1 after the first successful step", None),
        F("faults", "int", 0, "-", "number of faulted steps", None),
        F("pcheck", "int", 0, "-", "the parameter check's counter: the next step checks part pcheck / STRIDE "
          "when pcheck % STRIDE = 0", None),
        F("po_energy", "real", 0, "J", "passivity observer: energy into the device at the hand port, the sum of "
          "f_h . (x - x_prev) capped at po_energy_max, with the controller's dissipation credited", None),
        F("po_beta", "real", 0, "m/(N s)", "passivity controller: conductance beta of the last sample (0: idle)",
          None),
        F("po_dissipated", "real", 0, "J", "passivity controller: energy it dissipated since init", None),
    ]
    if nd and dyn.device.motors and warm_start:
        out.insert(0, F("qfkd", "real", nd, "rad/s", "velocities of qfk (predictor of that warm start)", None))
        out.insert(0, F("qfk", "real", nd, "rad", "the tree coordinates that are not motors (warm start of the "
                        "motors' loop closure)", None))
    if nd and warm_start:   # closed-form loops need none
        out.insert(0, F("qpd", "real", nd, "rad/s", "passive joint velocities (predictor of the warm start)", None))
        out.insert(0, F("qp", "real", nd, "rad", "passive joint angles (warm start of Newton's method)", None))
    return out


def parse_assignments(items: Sequence[str], controller: str = "admittance") -> dict:
    """``["m_tool=0.2", "Kd=10,12"]`` -> ``{"m_tool": 0.2, "Kd": [10.0, 12.0]}``, checked against the options.

    Values are decimal numbers (never evaluated), a comma-separated list for a per-axis or per-joint
    option; non-finite values and unknown names raise ValueError naming the item.
    """
    fields = {f.name: f for f in dataclasses.fields(OPTIONS[controller])}
    out = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or name not in fields:
            known = ", ".join(sorted(fields))
            raise ValueError(f"--set {item!r}: expected NAME=VALUE with NAME one of {known}")
        f = fields[name]
        is_int = f.type in ("int", int)
        try:
            values = [int(v) if is_int else float(v) for v in text.split(",")]
        except ValueError:
            what = ("an integer" if is_int else "a number") + (" or a list, a,b,..." if f.metadata.get("per") else "")
            raise ValueError(f"--set {item!r}: expected {what}, found {text!r}") from None
        if not all(np.isfinite(values)) or (len(values) > 1 and not f.metadata.get("per")):
            raise ValueError(f"--set {item!r}: expected one finite value"
                             f"{' (or one per ' + f.metadata['per'] + ')' if f.metadata.get('per') else ''}")
        problem = check_value(name, values) if not FIELD_RANGES[name].unit else None
        if problem:
            raise ValueError(f"--set {item!r}: {problem}")
        out[name] = values if len(values) > 1 else values[0]
    return out
