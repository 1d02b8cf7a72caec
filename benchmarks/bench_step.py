"""ns per generated controller step, timed in a C loop, with a CasADi baseline of the regressor.

Usage: python benchmarks/bench_step.py [--json results.json] [--repeats 7] [variants...]

For every variant (directory of generated/, e.g. pantograph_admittance) a C
harness is compiled with the generated source in its own translation unit
(gcc -O2, the generated code's warning flags) and calls ``<prefix>_step``
N times on inputs the compiler cannot fold (a 1 Hz, 0.1 rad sine on every joint, sampled at
2048 Hz, with qd its exact derivative);
the median over repeats of the mean ns per call is reported.

Baseline in the same run, same compiler and flags: the device's joint-space
base regressor product ``Y_q(q, qd, qd_r, qdd_r) theta`` (the feedforward, the
device-specific core of the step) as (a) hapticgen's generated C (tree
regressor + projection, timed through ``<prefix>_regressor``, which also
includes kinematics and the J^-1 solves) and (b) CasADi-generated C of the
same sympy expressions (reduced Christoffel regressor, sympy -> CasADi SX ->
CodeGenerator).  Ratios are reported against (b).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
CFLAGS = ["-std=c99"] + (__import__("os").environ.get("HG_BENCH_CFLAGS", "-O2").split())

STEP_HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include <math.h>
#include "%(prefix)s.h"
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec * 1e9 + t.tv_nsec; }
int main(void) {
    %(prefix)s_params p; %(prefix)s_state s;
    %(prefix)s_default_params(&p); %(prefix)s_init(&s, &p);
    hg_real q0[%(PREFIX)s_NQ] = { %(q0)s }, q[%(PREFIX)s_NQ], qd[%(PREFIX)s_NQ], fh[%(PREFIX)s_NX], tau[%(PREFIX)s_NQ];
    const int N = %(N)d;
    /* a 1 Hz, 0.1 rad joint motion sampled at 2048 Hz, with qd = dq/dt (peak 0.63 rad/s) */
    const double A = 0.1, w = 2.0 * 3.141592653589793, W = w / 2048.0;
    double best[%(R)d];
    volatile double sink = 0;
    int faults = 0;
    for (int r = 0; r < %(R)d; ++r) {
        double t0 = now();
        for (int k = 0; k < N; ++k) {
            double ph = W * (double)k;
            for (int i = 0; i < %(PREFIX)s_NQ; ++i) { q[i] = q0[i] + (hg_real)(A * sin(ph + i)); qd[i] = (hg_real)(A * w * cos(ph + i)); }
            for (int a = 0; a < %(PREFIX)s_NX; ++a) fh[a] = (hg_real)(0.5 * sin(2.0 * ph + a));
            faults += %(prefix)s_step(&s, &p, q, qd, fh, tau) != 0;
            sink += tau[0];
        }
        best[r] = (now() - t0) / N;
    }
    /* median */
    for (int i = 0; i < %(R)d; ++i) for (int j = i + 1; j < %(R)d; ++j) if (best[j] < best[i]) { double t = best[i]; best[i] = best[j]; best[j] = t; }
    /* the input-generation loop alone */
    double t0 = now();
    for (int k = 0; k < N; ++k) {
        double ph = W * (double)k;
        for (int i = 0; i < %(PREFIX)s_NQ; ++i) { q[i] = q0[i] + (hg_real)(A * sin(ph + i)); qd[i] = (hg_real)(A * w * cos(ph + i)); }
        for (int a = 0; a < %(PREFIX)s_NX; ++a) fh[a] = (hg_real)(0.5 * sin(2.0 * ph + a));
        sink += q[0] + qd[0] + fh[0];
    }
    double overhead = (now() - t0) / N;
    printf("%%.1f %%.1f %%d\n", best[%(R)d / 2], overhead, faults);
    return 0;
}
"""

CASADI_HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include <math.h>
#include "%(name)s.h"
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec * 1e9 + t.tv_nsec; }
int main(void) {
    double in[%(nin)d], out[%(nout)d];
    const double *arg[1] = { in };
    double *res[1] = { out };
    casadi_int iw[64]; double w[%(nw)d];
    const int N = %(N)d;
    double best[%(R)d]; volatile double sink = 0;
    for (int r = 0; r < %(R)d; ++r) {
        double t0 = now();
        for (int k = 0; k < N; ++k) {
            double ph = 1e-3 * (double)k;
            for (int i = 0; i < %(nin)d; ++i) in[i] = 0.3 + 0.01 * sin(ph + i);
            %(name)s(arg, res, iw, w, 0);
            sink += out[0];
        }
        best[r] = (now() - t0) / N;
    }
    for (int i = 0; i < %(R)d; ++i) for (int j = i + 1; j < %(R)d; ++j) if (best[j] < best[i]) { double t = best[i]; best[i] = best[j]; best[j] = t; }
    printf("%%.1f\n", best[%(R)d / 2]);
    return 0;
}
"""


def time_step(variant: str, repeats: int, n: int) -> dict:
    d = os.path.join(ROOT, "generated", variant)
    manifest = json.load(open(os.path.join(ROOT, "generated", "MANIFEST.json")))
    info = next(v for v in manifest["variants"] if v["directory"] == variant)
    prefix = info["device"]
    sys.path.insert(0, ROOT)
    from hapticgen.codegen import _start
    from hapticgen.dynamics import derive

    dyn = derive(info["device"])
    q0, _ = _start(dyn, dyn.joint.numeric())
    with tempfile.TemporaryDirectory() as tmp:
        src = os.path.join(tmp, "bench.c")
        with open(src, "w") as fh:
            fh.write(STEP_HARNESS % {"prefix": prefix, "PREFIX": prefix.upper(), "N": n, "R": repeats,
                                     "q0": ", ".join(repr(float(v)) for v in q0)})
        exe = os.path.join(tmp, "bench")
        subprocess.run(["cc", *CFLAGS, "-I", d, src, os.path.join(d, f"{prefix}.c"), "-o", exe, "-lm"], check=True)
        ns, overhead, faults = subprocess.run([exe], capture_output=True, text=True, check=True).stdout.split()
    return {"ns_per_step": float(ns) - float(overhead), "ns_loop_overhead": float(overhead), "faults": int(faults),
            "p": info["p"], "operations": info["operations"]}


def casadi_regressor_ns(device: str, repeats: int, n: int) -> dict | None:
    """CasADi C of Y_q(q, qd, qd_r, qdd_r) theta from the same sympy expressions (reduced form)."""
    try:
        import casadi as ca
    except ImportError:
        return None
    import sympy as sp

    sys.path.insert(0, ROOT)
    import hapticgen
    from hapticgen.expressions import regressor_columns, substitute_geometry, symbols_for

    dyn = hapticgen.derive(device)
    par = hapticgen.parameterize(dyn, space="joint", hand=False, model="device")
    _, cols = regressor_columns(par)
    cols = substitute_geometry(cols, dyn)
    S = symbols_for(dyn)
    ring = dyn.ring
    gens = [g for g in ring.symbols if g not in set(ring.parameters)]
    # inputs: generator values (s, c, ...), velocities, theta; output: Y theta (n)
    theta = sp.symbols(f"th0:{len(cols)}")
    inv_delta = sp.Symbol("inv_delta", real=True)
    vec = [sum(cols[b][i] * theta[b] for b in range(len(cols))) for i in range(dyn.n)]
    args = list(gens) + list(S.qd) + list(S.qd_r) + list(S.qdd_r) + list(theta) + [inv_delta]
    X = ca.SX.sym("x", len(args))
    lookup = {a: X[i] for i, a in enumerate(args)}

    def to_ca(e):
        if e in lookup:
            return lookup[e]
        if e.is_Number:
            return float(e)
        if e.is_Add:
            out = 0
            for a in e.args:
                out = out + to_ca(a)
            return out
        if e.is_Mul:
            out = 1
            for a in e.args:
                out = out * to_ca(a)
            return out
        if e.is_Pow and e.exp.is_Integer:
            b = to_ca(e.base)
            out = 1
            for _ in range(abs(int(e.exp))):
                out = out * b
            return out if e.exp > 0 else 1 / out
        raise ValueError(e)

    out = ca.vertcat(*[to_ca(sp.expand(v, deep=False)) for v in vec])
    f = ca.Function("cas_reg", [X], [out])
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            cg = ca.CodeGenerator("cas_reg.c", {"with_header": True})
            cg.add(f)
            cg.generate()
        finally:
            os.chdir(cwd)
        src = os.path.join(tmp, "h.c")
        with open(src, "w") as fh:
            fh.write(CASADI_HARNESS % {"name": "cas_reg", "nin": len(args), "nout": dyn.n, "nw": max(f.sz_w(), 1),
                                       "N": n, "R": repeats})
        exe = os.path.join(tmp, "h")
        subprocess.run(["cc", *CFLAGS, "-I", tmp, src, os.path.join(tmp, "cas_reg.c"), "-o", exe, "-lm"], check=True)
        ns = float(subprocess.run([exe], capture_output=True, text=True, check=True).stdout)
    return {"casadi_regressor_ns": ns, "casadi_ops": int(f.n_nodes())}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--n", type=int, default=200000)
    ap.add_argument("variants", nargs="*", default=["pantograph_admittance", "pantograph_lumped", "planar2r_admittance",
                                                    "phantom3_admittance", "hapkit_admittance", "puma560_admittance"])
    args = ap.parse_args()
    rows = {}
    print(f"{'variant':24s} {'p':>3s} {'ops':>6s} {'ns/step':>8s} {'CasADi Y_q th ns':>17s} {'step/CasADi':>12s}")
    for v in args.variants:
        r = time_step(v, args.repeats, args.n if "puma" not in v else args.n // 10)
        dev = v.split("_")[0]
        if "lumped" not in v:
            c = casadi_regressor_ns(dev, args.repeats, args.n if "puma" not in v else args.n // 10)
            if c:
                r.update(c)
        rows[v] = r
        cas = r.get("casadi_regressor_ns")
        cas_txt = f"{cas:.1f}" if cas else "-"
        ratio_txt = f"{r['ns_per_step'] / cas:.2f}" if cas else "-"
        print(f"{v:24s} {r['p']:3d} {r['operations']:6d} {r['ns_per_step']:8.1f} {cas_txt:>17s} {ratio_txt:>12s}",
              flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
