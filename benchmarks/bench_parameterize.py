"""parameterize() time and size of the base regressor Y_r after CSE, per built-in device.

Usage: python benchmarks/bench_parameterize.py [--json results.json] [devices...]

Reported per device (joint space, device model with viscous friction):
p (base parameters), parameterize time (cache-warm derivation excluded),
and operations after sympy CSE of the device columns of Y_r(q, qd, qd_r, qdd_r)
and of Y(q, qd, qd, qdd) (qd_r = qd, comparable with an inverse-dynamics
regressor).  Anchor from the issue, not measured here: SymPyBotics' PUMA 560
base regressor Y(q, qd, qdd) compiles to about 1,300 operations.  "NE" columns: the same base columns in
the recursive Newton–Euler form (hapticgen.model.newton_euler; tree coordinates, so for the closed-chain
pantograph they are the tree regressor before the projection with S).  The last column is the form the
generated C uses (the smaller of the two tree forms, plus the loop closure and its time derivative for
closed chains, projected with a numeric S at run time).
"""

from __future__ import annotations

import argparse
import json
import time

import sympy as sp

import hapticgen
from hapticgen.codegen.device_functions import device_functions
from hapticgen.model.expressions import cse_operation_count, regressor_columns, substitute_geometry
from hapticgen.model.expressions import geometry_values as _geometry
from hapticgen.model.newton_euler import tree_regressor


def recursive_ops(dyn, par, same: bool) -> int:
    """Operations after CSE of the base device columns in the recursive Newton–Euler form."""
    nt = len(dyn.kinematics.tree)
    qd, qdr, qddr = sp.symbols(f"qd0:{nt}"), sp.symbols(f"qdr0:{nt}"), sp.symbols(f"qddr0:{nt}")
    cols = [par.columns[i] for i in par.base if par.columns[i].kind in ("rigid", "viscous")]
    rigid = [c.symbol for c in cols if c.kind == "rigid"]
    Y = tree_regressor(dyn, rigid, qd, qd if same else qdr, qddr, _geometry(dyn))
    exprs = []
    for c in cols:
        if c.kind == "viscous":
            exprs.append([(qd if same else qdr)[i] if i == c.axis else sp.Integer(0) for i in range(nt)])
        else:
            exprs.append([Y[i][rigid.index(c.symbol)] for i in range(nt)])
    return cse_operation_count(exprs, optimizations=None)[0]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json")
    ap.add_argument("devices", nargs="*", default=["hapkit", "planar2r", "phantom3", "pantograph", "puma560"])
    args = ap.parse_args()
    rows = {}
    print(f"{'device':12s} {'p':>3s} {'param.':>7s} {'Y_r ops':>8s} {'tmps':>6s} {'Y(qd_r=qd) ops':>15s} {'cse':>6s}"
          f" {'NE Y_r':>7s} {'NE Y(qd_r=qd)':>14s} {'generated Y_t + closure ops':>28s}")
    for name in args.devices:
        dyn = hapticgen.derive(name)
        t0 = time.perf_counter()
        par = hapticgen.parameterize(dyn, space="joint", hand=False, model="device")
        t_par = time.perf_counter() - t0
        res = {"p": par.p, "parameterize_s": t_par}
        t1 = time.perf_counter()
        for same, key in ((False, "Yr"), (True, "Y_same")):
            _, ex = regressor_columns(par, same_velocity=same)
            ops, tmps = cse_operation_count(substitute_geometry(ex, dyn))
            res[f"{key}_ops"], res[f"{key}_tmps"] = ops, tmps
        res["cse_s"] = time.perf_counter() - t1
        res["ne_Yr_ops"], res["ne_Y_same_ops"] = recursive_ops(dyn, par, False), recursive_ops(dyn, par, True)
        # the form the generated C uses: tree regressor (+ closure and its derivative for closed chains),
        # projected with a numeric S at run time
        ops = device_functions(dyn, par).ops
        res["generated_ops"] = ops["regressor"] + ops.get("closure", 0) + ops.get("closure_dot", 0)
        rows[name] = res
        print(f"{name:12s} {par.p:3d} {t_par:6.2f}s {res['Yr_ops']:8d} {res['Yr_tmps']:6d} {res['Y_same_ops']:15d} "
              f"{res['cse_s']:5.1f}s {res['ne_Yr_ops']:7d} {res['ne_Y_same_ops']:14d} {res['generated_ops']:28d}",
              flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
