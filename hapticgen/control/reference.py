r"""Control-law stage: a Python reference of the discrete-time controllers.

Built from the symbolic model (reduced Christoffel dynamics, the task-space
regressor of :mod:`hapticgen.identification`), *not* from the generated C,
so that tests can hold the compiled step against it.  Same discretization
as the generated code (see the generated header):

* admittance (eqs. 8, 11, 19): ``xd_r = xd_e - Lambda (x - x_e)``,
  ``xdd_r = xdd_e - Lambda (xd - xd_e)``; with ``ref_bandwidth = w_r`` (``g = w_r T`` in (0, 1]) on the
  filtered error ``e_f``: ``xd_r = xd_e - Lambda e_f``, ``xdd_r = xdd_e - Lambda (g / T) (e - e_f)``,
  ``e_f <- e_f + g (e - e_f)`` after a successful step (``e_f = e`` on the first);
* impedance (eqs. 13-15): ``xd_r = A (fh_bar + fe_bar) + (1 - beta) xd_bar``,
  ``xdd_r = AC (fh - fh_bar) + AC (fe - fe_bar) + (1 - beta) C (xd - xd_bar)``, with ``fe`` the
  force of the environment on the device (the paper's ``f_e`` is the force on the environment),
  filters ``f_bar <- f_bar + (1 - exp(-C T)) (f - f_bar)`` after the law; with hand-inertia compensation
  ``m_c`` (``hand_comp``) the hand path is ``xddh = A C_h (fh + m_c xddh_prev - fh_bar)`` in place of
  ``AC (fh - fh_bar)``, ``C_h = C / (1 + A C m_c)``, and ``fh_bar`` is filtered with ``C_h`` on
  ``fh + m_c xddh_prev``;
* coupler: ``tau = J^T f_wall(x, xd) + G(q)``, the device's weight at the nominal parameters;
* admittance step with ``po_mode`` 1 or 2, after the VE: the passivity observer
  ``E <- min(E + f_h . (x - x_prev), po_energy_max)`` and with 2 the controller: for ``E < 0``,
  ``beta = min(-E / (T |f_h|^2), po_beta_max)``, ``x_e += T beta f_h``, ``E += T beta |f_h|^2``, and the law's
  ``xd_e + beta f_h`` this sample (the tool keeps its own velocity);
* law: ``f_u = Y_r theta_hat - K_d s``, ``tau = J^T f_u`` saturated,
  ``theta_hat <- clamp(theta_hat - T (w Gamma Y_r^T s + (sigma + e |s|)(theta_hat - theta0)))``
  with the dead-zone weight ``w = max(0, 1 - dz / |s|)`` (``w = 1`` without dead zone), times
  ``adapt_contact`` in contact (``f_e`` of the sample nonzero), for the physical parameters; the exogenous
  force f_h* keeps ``w = 1`` and no leak;
* composite adaptation (``adapt_composite = kappa > 0``): ``W_f <- W_f + g (Y(q, xd, xd, (xd - xd_prev) / T) - W_f)``,
  ``f_f <- f_f + g (f_ff + f_fb of the previous sample - f_f)``, ``g = min(w_c T, 1)``, and the physical parameters'
  gradient ``w Y_r^T s + kappa W_f^T ((W_f theta_hat - f_f) / K_d)`` stepped without the dead zone.
"""

from __future__ import annotations

import copy
import math
from typing import TYPE_CHECKING

import numpy as np

from ..model.motors import MotorMap

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..build import Controller
    from ..identification.regressor import Parameterization


class ReferenceController:
    """Python reference of a generated controller.

    Parameters
    ----------
    par : Parameterization
    controller : {"admittance", "impedance", "coupler"}
    params : dict
        Field name -> value (scalars or arrays), e.g. from a compiled
        controller's params struct.
    """

    def __init__(self, par: Parameterization, controller: str, params: dict) -> None:
        self.par = par
        self.dyn = par.dyn
        self.controller = controller
        self.p = {k: (np.array(v, dtype=float) if np.ndim(v) else v) for k, v in params.items()}
        self.reg = par.numeric()
        self.f = self.reg.jn
        self.n = self.dyn.n
        self.task = self.dyn.J is not None
        self.robust = np.array([kind != "exogenous" for kind in par.base_kinds])
        #: the device's own base parameters (not the hand's, the lumped model's or f_h*): the rendered-mass bound's
        self.device = np.array([not kind.startswith(("hand_", "lumped_")) and kind != "exogenous"
                                for kind in par.base_kinds], dtype=bool)
        #: motors other than the coordinates: the step reads and drives them (hapticgen.model.motors)
        self.motors = MotorMap(self.dyn, self.f) if self.dyn.device.motors else None
        self.init()

    def init(self) -> None:
        """Reset the state: ``theta_hat = theta0`` clipped to its bounds, every other field zero."""
        n = self.n
        z = np.zeros(n)
        theta0 = np.clip(np.array(self.p["theta0"], dtype=float), self.p["theta_min"], self.p["theta_max"])
        self.s = {"theta_hat": theta0, "xe": z.copy(), "xde": z.copy(), "xdde": z.copy(), "x0": z.copy(),
                  "fh_bar": z.copy(), "fe_bar": z.copy(), "xd_bar": z.copy(), "xddh": z.copy(), "f_ff": z.copy(),
                  "f_fb": z.copy(), "f_e": z.copy(), "s": z.copy(), "ef": z.copy(), "m1x": 0.0, "m1v": 0.0,
                  "m2x": 0.0, "m2v": 0.0, "vc": 0.0, "contact": 0, "stop_left": 0, "initialized": 0, "faults": 0,
                  "po_energy": 0.0, "po_beta": 0.0, "po_dissipated": 0.0, "cf_xd": z.copy(), "cf_f": z.copy(),
                  "cf_W": np.zeros((n, self.par.p))}

    # -- helpers ---------------------------------------------------------------
    def _kin(self, q):
        if self.task:
            return self.f.x(q), self.f.J(q)
        return np.array(q, dtype=float), np.eye(self.n)

    def _wall(self, x, xd):
        p = self.p
        nrm = p["wall_normal"]
        pen = nrm @ x - p["wall_offset"]
        fn = 0.0
        if pen > 0:
            fn = min(0.0, -(p["k_wall"] * pen + p["b_wall"] * (nrm @ xd)))
        return fn * nrm

    def _law(self, w, q, qd, x, J, xd, xdr, xddr):
        p = self.p
        if self.task:
            Y = self.reg.Y(q, xd, xdr, xddr)
        else:
            Y = self.reg.Y(q, qd, xdr, xddr)
        sv = xd - xdr
        th = w["theta_hat"]
        f_prev = w["f_ff"] + w["f_fb"]   # the previous sample's commanded task force (composite adaptation)
        w["f_ff"] = Y @ th
        w["f_fb"] = -p["Kd"] * sv
        w["s"] = sv
        tau = J.T @ (w["f_ff"] + w["f_fb"])
        sn = float(np.sqrt(sv @ sv))
        dz = p["adapt_deadzone"]
        scale = (max(0.0, 1.0 - dz / sn) if sn > 0 else 0.0) if dz > 0 else 1.0
        leak = (p["adapt_sigma"] + p["adapt_e"] * sn) * (th - p["theta0"])
        grad = Y.T @ sv
        if p.get("adapt_composite", 0.0) > 0:   # the prediction term beside the dead-zoned tracking term
            grad = np.where(self.robust, scale * grad + self._composite(w, q, qd, xd, f_prev, th), grad)
            scale = 1.0
        if np.any(w["f_e"] != 0.0):   # in contact: the physical parameters' step scaled by adapt_contact
            scale *= p["adapt_contact"]
        step = np.where(self.robust, p["Gamma"] * scale * grad + leak, p["Gamma"] * grad)
        w["theta_hat"] = np.clip(th - p["T"] * step, p["theta_min"], p["theta_max"])
        if p.get("mass_bound", 0) == 1 and self.device.any():
            w["theta_hat"] = self._mass_bound(q, w["theta_hat"])
        w["x"] = x
        return tau

    def _composite(self, w, q, qd, xd, f_prev, th):
        """The composite prediction term ``kappa W_f^T (e / K_d)`` (C: ``composite_grad``); updates the filters in w."""
        p = self.p
        T = float(p["T"])
        g = min(float(p["composite_bandwidth"]) * T, 1.0)
        acc = (xd - w["cf_xd"]) / T if self.s["initialized"] else np.zeros(self.n)
        W = self.reg.Y(q, xd if self.task else qd, xd, acc)   # joint space: xd = qd
        w["cf_W"] = w["cf_W"] + g * (W - w["cf_W"])
        w["cf_f"] = w["cf_f"] + g * (f_prev - w["cf_f"])
        w["cf_xd"] = np.array(xd, dtype=float)
        kd = np.asarray(p["Kd"], dtype=float)
        e = np.where(kd > 0, p["adapt_composite"] * (w["cf_W"] @ th - w["cf_f"]) / np.where(kd > 0, kd, 1.0), 0.0)
        return w["cf_W"].T @ e

    def _mass_bound(self, q, th):
        """``theta0 + alpha (th - theta0)`` on the device parameters, ``alpha`` the largest of the bisection's grid
        with ``-tol M0 < alpha D < tol M0`` (eigenvalues, numpy), ``M0``, ``D`` the model's mass (task space:
        ``J^-T M J^-1``) for ``theta0`` and for ``th - theta0`` from the regressor's ``xdd_r`` columns."""
        p, n = self.p, self.n
        Y0 = self.reg.Y(q, np.zeros(n), np.zeros(n), np.zeros(n))
        dY = np.stack([self.reg.Y(q, np.zeros(n), np.zeros(n), e) - Y0 for e in np.eye(n)], axis=-1)
        sel = self.device
        M0 = np.einsum("ikj,k->ij", dY[:, sel, :], p["theta0"][sel])
        D = np.einsum("ikj,k->ij", dY[:, sel, :], (th - p["theta0"])[sel])
        tol = p["mass_tol"]

        def within(a):
            return all(np.linalg.eigvalsh(tol * M0 + s * a * D).min() > 0 for s in (1.0, -1.0))

        if within(1.0):
            return th
        lo, hi = 0.0, 1.0
        for _ in range(10):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if within(mid) else (lo, mid)
        out = th.copy()
        out[sel] = p["theta0"][sel] + lo * (th - p["theta0"])[sel]
        return out

    def _ve_admittance(self, w, fh):
        p = self.p
        T, nrm = p["T"], p["wall_normal"]
        fe = self._wall(w["xe"], w["xde"]) if p["ve_mode"] == 1 else np.zeros(self.n)
        mc = p["hand_comp"]   # hand-inertia compensation: (m_tool + m_c) xdd_e = f_h + m_c xdd_e(previous) + ...
        acc = (fh + mc * w["xdde"] + fe - p["b_tool"] * w["xde"]) / (p["m_tool"] + mc)
        xn, vn, an, fhn = nrm @ w["xe"] - p["wall_offset"], nrm @ w["xde"], nrm @ acc, nrm @ fh
        nstop = max(int(p["stop_samples"]), 1)
        target = an
        if p["ve_mode"] == 2:
            if w["contact"] == 0 and xn >= 0 and vn > 0:
                w["contact"], w["stop_left"] = 1, nstop
            if w["contact"] == 1:
                target = -vn / (T * w["stop_left"])
            elif w["contact"] == 2:
                if fhn < 0:
                    w["contact"] = 0
                else:
                    target = 0.0
        elif p["ve_mode"] == 3:
            d, dv = w["m1x"] - w["m2x"], w["m1v"] - w["m2v"]
            a1 = (-p["k1"] * d - p["b1"] * dv) / p["M1"]
            a2 = (p["k1"] * d + p["b1"] * dv - p["k2"] * w["m2x"] - p["b2"] * w["m2v"]) / p["M2"]
            if w["contact"] == 0 and xn >= w["m1x"] and vn > w["m1v"]:
                w["contact"], w["stop_left"] = 1, nstop
                w["vc"] = (p["m_tool"] * vn + p["M1"] * w["m1v"]) / (p["m_tool"] + p["M1"])
            if w["contact"] == 1:
                target = (w["vc"] - vn) / (T * w["stop_left"])
            elif w["contact"] == 2:
                if fhn < 0:
                    w["contact"] = 0
                else:
                    target = (fhn - p["b_tool"] * vn - p["k1"] * d - p["b1"] * dv) / (p["m_tool"] + p["M1"])
            if w["contact"]:
                a1 = target
            w["m2v"] += T * a2
            w["m2x"] += T * w["m2v"]
            w["m1v"] += T * a1
            w["m1x"] += T * w["m1v"]
        acc = np.clip(acc + (target - an) * nrm, -p["acc_max"], p["acc_max"])
        w["xde"] = w["xde"] + T * acc
        w["xe"] = w["xe"] + T * w["xde"]
        w["xdde"] = acc
        w["f_e"] = fe + p["m_tool"] * (target - an) * nrm
        if p["ve_mode"] in (2, 3) and w["contact"] == 1:
            w["stop_left"] -= 1
            if w["stop_left"] <= 0:
                w["contact"] = 2
                w["x0"] = w["xe"].copy()
        if p["ve_mode"] == 2 and w["contact"] == 2:
            w["xe"] = w["xe"] + (nrm @ w["x0"] - nrm @ w["xe"]) * nrm
            w["xde"] = w["xde"] - (nrm @ w["xde"]) * nrm
            w["xdde"] = w["xdde"] - (nrm @ w["xdde"]) * nrm
        if p["ve_mode"] == 3 and w["contact"]:
            w["m1x"] = nrm @ w["xe"] - p["wall_offset"]
            w["m1v"] = nrm @ w["xde"]

    def _passivity(self, w, fh, x):
        """Passivity observer and controller at the hand port (po_mode 1, 2): 0, or 4 on an invalid parameter.

        ``E += f_h . (x - x_prev)``, capped; for ``E < 0`` a series damper: ``x_e += T beta f_h`` (kept) and this
        sample's velocity command ``xd_e + beta f_h`` (``w["vkeep"]``: the tool's own velocity, restored by the
        caller after the law).
        """
        p = self.p
        if int(p["po_mode"]) not in (1, 2):
            return 0
        T, emax, bmax = p["T"], p["po_energy_max"], p["po_beta_max"]
        if not emax >= 0.0:
            return 4
        pw, ff = 0.0, 0.0
        for a in range(self.n):   # the C's order of summation
            if w["initialized"]:
                pw += fh[a] * (x[a] - w["x"][a])
            ff += fh[a] * fh[a]
        energy, beta = min(w["po_energy"] + pw, emax), 0.0
        if int(p["po_mode"]) == 2:
            if not (bmax >= 0.0 and math.isfinite(bmax)):
                return 4
            tff = T * ff
            need, room = -energy, bmax * tff
            if need > 0.0 and room > 0.0:
                beta = bmax if not need < room else need / tff   # E = 0 after it unless the bound limits it
                w["vkeep"] = w["xde"].copy()   # the tool's own velocity, back after the law
                w["xde"] = w["xde"] + beta * fh
                w["xe"] = w["xe"] + T * beta * fh
                d = room if not need < room else need
                energy += d
                w["po_dissipated"] += d
        w["po_energy"], w["po_beta"] = energy, beta
        return 0 if math.isfinite(energy) else 4

    # -- entry points ------------------------------------------------------------
    def _run(self, q, qd, fh, ve):
        p = self.p
        q, qd, fh = (np.asarray(a, dtype=float) for a in (q, qd, fh))
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(fh))):
            return self._fault(1)
        try:
            if self.motors is not None:   # motor angles and velocities in, the coordinates' from them
                q = self.motors.coordinates(q)
                Ja = self.motors.Ja(q)
                qd = np.linalg.solve(Ja, qd)
            x, J = self._kin(q)
        except (ValueError, np.linalg.LinAlgError):
            return self._fault(3)
        if np.any(x < p["x_min"]) or np.any(x > p["x_max"]):
            return self._fault(2)
        xd = J @ qd
        w = copy.deepcopy(self.s)
        if self.controller == "admittance":
            if ve is None:
                if not w["initialized"]:
                    w["xe"], w["xde"], w["xdde"] = x.copy(), xd.copy(), np.zeros(self.n)
                self._ve_admittance(w, fh)
                rc = self._passivity(w, fh, x)
                if rc:
                    return self._fault(rc)
            else:
                ve = np.asarray(ve, dtype=float).reshape(3, self.n)
                w["xe"], w["xde"], w["xdde"] = ve[0].copy(), ve[1].copy(), ve[2].copy()
            e = x - w["xe"]
            g = float(p["ref_bandwidth"]) * float(p["T"])
            if 0.0 < g <= 1.0:
                ef = w["ef"] if self.s["initialized"] else e
                xdr = w["xde"] - p["Lambda"] * ef
                xddr = w["xdde"] - p["Lambda"] * (g / p["T"]) * (e - ef)
                w["ef"] = ef + g * (e - ef)
            else:
                xdr = w["xde"] - p["Lambda"] * e
                xddr = w["xdde"] - p["Lambda"] * (xd - w["xde"])
                w["ef"] = e
            tau = self._law(w, q, qd, x, J, xd, xdr, xddr)
            if "vkeep" in w:
                w["xde"] = w.pop("vkeep")
        elif self.controller == "impedance":
            fe = self._wall(x, xd) if ve is None else np.asarray(ve, dtype=float)
            if not self.s["initialized"]:
                w["fh_bar"], w["fe_bar"], w["xd_bar"] = fh.copy(), fe.copy(), xd.copy()
                w["xddh"] = np.zeros(self.n)
            A, C, om = p["A"], p["C"], 1.0 - p["beta"]
            # hand-inertia compensation: the hand force filtered with C_h on f_h + m_c xddh(previous sample)
            mc = np.asarray(p["hand_comp"], dtype=float)
            ch = C / (1.0 + A * C * mc)
            fc = fh + mc * w["xddh"]
            xddh = A * ch * (fc - w["fh_bar"])
            # fe: force of the environment on the device (the paper's f_e is the force on the environment, -fe)
            xdr = A * (w["fh_bar"] + w["fe_bar"]) + om * w["xd_bar"]
            vf = xdr if p["imp_velocity"] else xd   # the velocity fed back: device (eq. 13) or reference
            xddr = xddh + A * C * (fe - w["fe_bar"]) + om * C * (vf - w["xd_bar"])
            w["f_e"] = fe
            tau = self._law(w, q, qd, x, J, xd, xdr, xddr)
            g = 1.0 - math.exp(-C * p["T"])
            w["fh_bar"] = w["fh_bar"] + (1.0 - np.exp(-ch * p["T"])) * (fc - w["fh_bar"])
            w["xddh"] = xddh
            w["fe_bar"] = w["fe_bar"] + g * (fe - w["fe_bar"])
            w["xd_bar"] = w["xd_bar"] + g * (vf - w["xd_bar"])
        else:
            fe = self._wall(x, xd) if ve is None else np.asarray(ve, dtype=float)
            tau = J.T @ fe + self.f.G(q)
            w["f_e"], w["f_fb"], w["f_ff"], w["x"] = fe, fe, np.zeros(self.n), x
        if self.motors is not None:
            tau = np.linalg.solve(Ja.T, tau)   # tau_a = J_a^-T tau, motor-side before the saturation
        tau = np.clip(tau, -p["tau_max"], p["tau_max"])
        if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(w["theta_hat"]))):
            return self._fault(4)
        w["initialized"] = 1
        self.s = w
        return 0, tau

    def _fault(self, rc):
        self.s["faults"] += 1
        return rc, np.zeros(self.n)

    def step(self, q: ArrayLike, qd: ArrayLike, fh: ArrayLike) -> tuple[int, np.ndarray]:
        """One step with the built-in VE: (rc, tau)."""
        return self._run(q, qd, fh, None)

    def control(self, q: ArrayLike, qd: ArrayLike, fh: ArrayLike, ve: ArrayLike) -> tuple[int, np.ndarray]:
        """Controller only, external VE."""
        return self._run(q, qd, fh, ve)


def params_dict(controller_obj: Controller) -> dict:
    """Field -> value of a compiled controller's params struct."""
    out = {}
    for f in controller_obj.ctx["params"]:
        v = getattr(controller_obj.params, f["name"])
        out[f["name"]] = np.array(v[:], dtype=float) if f["length"] else v
    return out
