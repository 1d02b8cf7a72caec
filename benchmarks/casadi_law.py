"""The admittance control law (controller-only entry) rebuilt in CasADi SX, as a benchmark baseline.

The same sympy expressions that hapticgen prints (task map and Jacobian, loop closure, their time
derivatives, the tree regressor in the form the generated C uses) are converted to CasADi SX and
composed exactly as ``templates/source.c.j2`` composes them: the closed-form loop solution where
hapticgen uses one (planar dyads), else fixed Newton iterations for the passive angles of closed
chains (from the previous solution, as hapticgen's warm start), ``S = [I; -Phi_p^-1
Phi_a]``, ``qd_r = J^-1 xd_r``, ``qdd_r = J^-1 (xdd_r - Jdot qd_r)``, ``Y_q = S^T Y_t``,
``tau = Y_q theta + J^T (Y_h theta - K_d s)`` saturated, and the projected update
``theta <- clip(theta - T Gamma Y_x^T s)``.  CasADi's CodeGenerator then writes C, timed in a C loop
with the same inputs and compiler flags as hapticgen's ``<prefix>_control``.

Inputs of the CasADi function: q, qd, ve = [x_e, xd_e, xdd_e], theta, qp (warm start), T, Kd, Lambda,
Gamma, theta_min, theta_max, tau_max.  Outputs: tau, theta, qp.
"""

from __future__ import annotations

import sympy as sp

NEWTON_UPDATES = 2   # closed chains: hapticgen's step needs 1.5 updates on average in the timing loop


def _converter(lookup: dict):
    """sympy -> CasADi SX, memoized (the recursive regressor is a DAG: a tree walk would repeat work)."""
    import casadi as ca

    memo = dict(lookup)

    def conv(e):
        if e in memo:
            return memo[e]
        if e.is_Number:
            out = ca.SX(float(e))
        elif e.is_Add:
            out = 0
            for a in e.args:
                out = out + conv(a)
        elif e.is_Mul:
            out = 1
            for a in e.args:
                out = out * conv(a)
        elif e.is_Pow and e.exp.is_Integer:
            b = conv(e.base)
            out = 1
            for _ in range(abs(int(e.exp))):
                out = out * b
            if e.exp < 0:
                out = 1 / out
        else:
            raise ValueError(f"cannot convert {e!r} to CasADi")
        memo[e] = out
        return out

    return conv


def _function(outputs, inputs: dict, ca_inputs: dict):
    """Evaluate printed outputs [(Slot, expr)] with CasADi inputs -> {name: {i: SX}}."""
    from hapticgen.model.expressions import float_coefficients

    conv = _converter({sym: ca_inputs[str(slot)] for sym, slot in inputs.items() if str(slot) in ca_inputs})
    res: dict = {}
    for slot, e in outputs:
        res.setdefault(slot.array, {})[slot.index] = conv(float_coefficients(sp.sympify(e)))
    return res


def build_law(dyn, par, ctx: dict, gen: dict):
    """CasADi Function of the admittance control law of one device (see module docstring)."""
    import casadi as ca

    nq, nx, npar, nt, nd = ctx["nq"], ctx["nx"], ctx["np"], ctx["nt"], ctx["nd"]
    ind, dep = ctx["ind_index"], (ctx["dep_index"] if nd else [])
    revolute = ctx["revolute"]
    assembly = [float(a.rstrip("f")) for a in ctx["assembly"]]
    q, qd = ca.SX.sym("q", nq), ca.SX.sym("qd", nq)
    ve, theta = ca.SX.sym("ve", 3 * nx), ca.SX.sym("theta", npar)
    qp = ca.SX.sym("qp", max(nd, 1))
    T, Kd, Lam = ca.SX.sym("T"), ca.SX.sym("Kd", nx), ca.SX.sym("Lambda", nx)
    Gam, th_lo, th_hi, tau_max = (ca.SX.sym(n, k) for n, k in (("Gamma", npar), ("theta_min", npar),
                                                                ("theta_max", npar), ("tau_max", nq)))
    smap = gen.symbols
    outs = gen.outputs

    def trig_inputs(qt):
        d = {}
        for i in range(nt):
            d[f"s[{i}]"] = ca.sin(qt[i]) if revolute[i] else ca.SX(0.0)
            d[f"c[{i}]"] = ca.cos(qt[i]) if revolute[i] else ca.SX(1.0)
            d[f"qt[{i}]"] = qt[i]
        return d

    def vec(name, values, n):
        return ca.vertcat(*[values.get(name, {}).get(i, ca.SX(0.0)) for i in range(n)])

    def mat(name, values, rows, cols):
        return ca.vertcat(*[ca.horzcat(*[values.get(name, {}).get(r * cols + c, ca.SX(0.0)) for c in range(cols)])
                            for r in range(rows)])

    qt = [ca.SX(a) for a in assembly]
    for i, t in enumerate(ind):
        qt[t] = q[i]
    for i, t in enumerate(dep):
        qt[t] = qp[i]
    fixed_trig = {}
    if ctx["dyads"]:
        # the same closed-form loop solution as hapticgen's dyad_solve (circle intersection), from the
        # same printed expressions: like for like, no Newton updates
        g = _function(outs["dyad"], smap, trig_inputs(qt))["g"]
        for li, d in enumerate(ctx["dyads"]):
            o = [g[12 * li + k] for k in range(12)]
            ra2, rb2, sigma = (float(d[k].rstrip("f")) for k in ("ra2", "rb2", "sigma"))
            dx, dy = o[2] - o[0], o[3] - o[1]
            inv = 1 / (dx * dx + dy * dy)
            alpha = 0.5 + 0.5 * (ra2 - rb2) * inv
            h = sigma * ca.sqrt(ra2 * inv - alpha * alpha)
            wa0, wa1 = alpha * dx - h * dy, alpha * dy + h * dx
            wb0, wb1 = wa0 - dx, wa1 - dy
            fixed_trig[d["pa"]] = (o[6] * wa0 + o[7] * wa1, o[4] * wa0 + o[5] * wa1)
            fixed_trig[d["pb"]] = (o[10] * wb0 + o[11] * wb1, o[8] * wb0 + o[9] * wb1)
    if nd and not fixed_trig:
        for _ in range(NEWTON_UPDATES):
            cl = _function(outs["closure"], smap, trig_inputs(qt))
            phi, phi_q = vec("phi", cl, nd), mat("phi_q", cl, nd, nt)
            step = ca.solve(phi_q[:, dep], phi)
            for i, t in enumerate(dep):
                qt[t] = qt[t] - step[i]
    base = trig_inputs(qt)
    for t, (s_t, c_t) in fixed_trig.items():
        base[f"s[{t}]"], base[f"c[{t}]"] = s_t, c_t
    S = ca.SX.zeros(nt, nq)
    for i, t in enumerate(ind):
        S[t, i] = 1.0
    if nd:
        cl = _function(outs["closure"], smap, base)
        phi_q = mat("phi_q", cl, nd, nt)
        Pp = phi_q[:, dep]
        Sdep = -ca.solve(Pp, phi_q[:, ind])
        for i, t in enumerate(dep):
            S[t, :] = Sdep[i, :]
    if ctx["has_task"]:
        tk = _function(outs["task"], smap, base)
        x, Jt = vec("x", tk, nx), mat("Jt", tk, nx, nt)
    else:
        x, Jt = ca.vertcat(*[qt[t] for t in ind]), ca.SX.eye(nt)[ind, :]   # task coordinates = joints
    J = Jt @ S
    xe, xde, xdde = ve[:nx], ve[nx:2 * nx], ve[2 * nx:]
    xd = J @ qd
    xdr = xde - Lam * (x - xe)
    xddr = xdde - Lam * (xd - xde)
    qdr = ca.solve(J, xdr) if ctx["has_task"] else xdr
    qd_t, qdr_t = S @ qd, S @ qdr
    vel = dict(base)
    vel.update({f"qd[{i}]": qd_t[i] for i in range(nt)})
    vel.update({f"v[{i}]": qdr_t[i] for i in range(nt)})
    sd = ca.SX.zeros(nt, 1)
    if nd:
        cd = vec("out", _function(outs["closure_dot"], smap, vel), nd)
        r = -ca.solve(Pp, cd)
        for i, t in enumerate(dep):
            sd[t] = r[i]
    jd = vec("out", _function(outs["task_dot"], smap, vel), nx) if ctx["has_task"] else ca.SX.zeros(nx, 1)
    rhs = xddr - jd - Jt @ sd
    qddr = ca.solve(J, rhs) if ctx["has_task"] else rhs
    qddr_t = S @ qddr + sd
    reg = dict(base)
    reg.update({f"qd[{i}]": qd_t[i] for i in range(nt)})
    reg.update({f"qdr[{i}]": qdr_t[i] for i in range(nt)})
    reg.update({f"qddr[{i}]": qddr_t[i] for i in range(nt)})
    npd = ctx["npd"]
    dev_index = ctx["dev_index"] if npd else []
    if npd:
        Yt = mat("Y", _function(outs["regressor"], smap, reg), nt, npd)
        Yq = S.T @ Yt
        th_dev = ca.vertcat(*[theta[b] for b in dev_index])
    sv = xd - xdr
    fq = Yq @ th_dev if npd else ca.SX.zeros(nq, 1)
    fx = ca.SX.zeros(nx, 1)
    g = [None] * npar
    for h in ctx["hand_cols"]:
        a = h["axis"]
        val = [xddr[a], xdr[a], x[a], ca.SX(-1.0)][h["kind"]]
        fx[a] = fx[a] + val * theta[h["index"]]
        g[h["index"]] = val * sv[a]
    tau = fq + J.T @ (fx - Kd * sv)
    tau = ca.fmin(ca.fmax(tau, -tau_max), tau_max)
    w = ca.solve(J, sv) if ctx["has_task"] else sv
    if npd:
        gd = Yq.T @ w
        for k, b in enumerate(dev_index):
            g[b] = gd[k]
    grad = ca.vertcat(*[gi if gi is not None else ca.SX(0.0) for gi in g])
    th_new = ca.fmin(ca.fmax(theta - T * Gam * grad, th_lo), th_hi)
    qp_out = ca.vertcat(*[qt[t] for t in dep]) if nd else qp
    return ca.Function("cas_law", [q, qd, ve, theta, qp, T, Kd, Lam, Gam, th_lo, th_hi, tau_max],
                       [tau, th_new, qp_out])
