"""ns per call of the generated step's parts, against CasADi-generated C of the same functions.

Usage: python benchmarks/bench_parts.py [--json results.json] [--repeats 7] [--n 200000] [devices...]

The parts are the generated device functions on tree coordinates (see ``hapticgen.codegen``):

* ``regressor``: the tree regressor ``Y_t(q, qd_t, qd_r_t, qdd_r_t)`` of the base device columns, in
  the form hapticgen printed (expanded or recursive Newton-Euler);
* ``plant``: the mass matrix ``M_t(q)`` and ``b_t = C_t qd + F_t qd + G_t`` for physical parameters
  given at run time (the simulator's plant).

The harness includes the generated ``<prefix>.c`` (its functions are ``static``) and calls each
through a non-inlined wrapper, so that both sides pay one call per evaluation.  CasADi's version of
each function is built from the very expressions hapticgen printed (``device_functions(...)
["outputs"]``, sympy -> CasADi SX -> CodeGenerator, ``benchmarks/casadi_law.py``'s converter) and
compiled with the same flags (cc -O2, or $HG_BENCH_CFLAGS) in its own translation unit.  Inputs
change every call (1,024 precomputed sets, cycled: the tree angles on 0.1 rad sines about the
assembly configuration with their sines and cosines, and velocities), the same loop around an empty
call is subtracted, the repeats of both sides are interleaved and their medians reported, with the
largest relative difference between the two outputs over the 1,024 sets.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..")
CFLAGS = ["-std=c99"] + os.environ.get("HG_BENCH_CFLAGS", "-O2").split()

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "%(prefix)s.c"
#include "cas_parts.h"
#define NTH %(nth)d
#define NY %(ny)d
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec * 1e9 + t.tv_nsec; }
static const double W = 2.0 * 3.141592653589793 / 2048.0;
#define K 1024   /* precomputed input sets, cycled: the timed loop only picks one */
static double IN[K][6 * NT];
static double Y[NY], Yc[NY], M[NT * NT], b[NT], Mc[NT * NT], bc[NT];
static const double *cur;
static void make_inputs(void)
{
    for (int k = 0; k < K; ++k) {
        const double ph = W * (double)k * 2.0;
        double *in = IN[k];   /* s, c, qt, qd, qdr, qddr */
        for (int i = 0; i < NT; ++i) {
            in[2 * NT + i] = assembly[i] + 0.1 * sin(ph + i);
            in[i] = is_revolute[i] ? sin(in[2 * NT + i]) : 0.0;
            in[NT + i] = is_revolute[i] ? cos(in[2 * NT + i]) : 1.0;
            in[3 * NT + i] = 0.6 * cos(ph + i); in[4 * NT + i] = 0.5 * cos(ph + 2 * i); in[5 * NT + i] = 3.0 * sin(ph + 3 * i);
        }
    }
}
__attribute__((noinline)) static void ours_reg(void)
{
    dev_regressor(cur + 2 * NT, cur, cur + NT, cur + 3 * NT, cur + 4 * NT, cur + 5 * NT, Y);
}
__attribute__((noinline)) static void ours_plant(void)
{
    dev_plant(cur + 2 * NT, cur, cur + NT, cur + 3 * NT, plant_theta_nominal, M, b);
}
static casadi_int iw[64];
static double wk[%(nw)d];
__attribute__((noinline)) static void cas_reg_call(void)
{
    const double *arg[6] = { cur, cur + NT, cur + 2 * NT, cur + 3 * NT, cur + 4 * NT, cur + 5 * NT };
    double *res[1] = { Yc };
    cas_reg(arg, res, iw, wk, 0);
}
__attribute__((noinline)) static void cas_plant_call(void)
{
    const double *arg[5] = { cur, cur + NT, cur + 2 * NT, cur + 3 * NT, plant_theta_nominal };
    double *res[2] = { Mc, bc };
    cas_plant(arg, res, iw, wk, 0);
}
__attribute__((noinline)) static void nothing(void) { __asm__ volatile("" ::: "memory"); }
static double rel(const double *a, const double *b, int n)
{
    double scale = 1e-300, d = 0.0;
    for (int i = 0; i < n; ++i) { scale = fabs(a[i]) > scale ? fabs(a[i]) : scale; d = fabs(a[i] - b[i]) > d ? fabs(a[i] - b[i]) : d; }
    return d / scale;
}
static double once(void (*f)(void), int N, volatile double *sink, const double *out)
{
    double t0 = now();
    for (int k = 0; k < N; ++k) { cur = IN[k & (K - 1)]; f(); *sink += out[0]; }
    return (now() - t0) / N;
}
static double median(double *t, int R)
{
    for (int i = 0; i < R; ++i) for (int j = i + 1; j < R; ++j) if (t[j] < t[i]) { double x = t[i]; t[i] = t[j]; t[j] = x; }
    return t[R / 2];
}
int main(void)
{
    const int N = %(N)d, R = %(R)d;
    volatile double sink = 0;
    double worst_y = 0.0, worst_p = 0.0, t[5][64];
    make_inputs();
    for (int k = 0; k < K; ++k) {
        cur = IN[k];
        ours_reg(); cas_reg_call(); ours_plant(); cas_plant_call();
        double e = rel(Y, Yc, NY); worst_y = e > worst_y ? e : worst_y;
        e = rel(M, Mc, NT * NT); worst_p = e > worst_p ? e : worst_p;
        e = rel(b, bc, NT); worst_p = e > worst_p ? e : worst_p;
    }
    for (int r = 0; r < R; ++r) {   /* interleaved, so that both sides see the same machine */
        t[0][r] = once(nothing, N, &sink, Y);
        t[1][r] = once(ours_reg, N, &sink, Y);
        t[2][r] = once(cas_reg_call, N, &sink, Yc);
        t[3][r] = once(ours_plant, N, &sink, M);
        t[4][r] = once(cas_plant_call, N, &sink, Mc);
    }
    const double base = median(t[0], R);
    printf("%%.2f %%.2f %%.2f %%.2f %%.2e %%.2e\n", median(t[1], R) - base, median(t[2], R) - base,
           median(t[3], R) - base, median(t[4], R) - base, worst_y, worst_p);
    return 0;
}
"""


def build_parts(dyn, gen: dict, nt: int, nth: int):
    """CasADi Functions ``cas_reg`` (s, c, qt, qd, qdr, qddr -> Y) and ``cas_plant`` (s, c, qt, qd, theta -> M, b)."""
    import casadi as ca
    from casadi_law import _function

    outs, smap = gen.outputs, gen.symbols
    s, c, qt = ca.SX.sym("s", nt), ca.SX.sym("c", nt), ca.SX.sym("qt", nt)
    qd, qdr, qddr, th = ca.SX.sym("qd", nt), ca.SX.sym("qdr", nt), ca.SX.sym("qddr", nt), ca.SX.sym("theta", nth)
    named = {}
    for name, v in (("s", s), ("c", c), ("qt", qt), ("qd", qd), ("qdr", qdr), ("qddr", qddr), ("theta", th)):
        for i in range(v.shape[0]):
            named[f"{name}[{i}]"] = v[i]
    npd = len(gen.dev_cols)
    y = _function(outs["regressor"], smap, named).get("Y", {})
    Y = ca.vertcat(*[y.get(i, ca.SX(0.0)) for i in range(nt * npd)])
    pl = _function(outs["plant"], smap, named)
    M = ca.vertcat(*[pl.get("M", {}).get(i, ca.SX(0.0)) for i in range(nt * nt)])
    b = ca.vertcat(*[pl.get("b", {}).get(i, ca.SX(0.0)) for i in range(nt)])
    reg = ca.Function("cas_reg", [s, c, qt, qd, qdr, qddr], [Y])
    plant = ca.Function("cas_plant", [s, c, qt, qd, th], [M, b])
    return reg, plant, npd


def measure(device: str, repeats: int, n: int) -> dict | None:
    sys.path.insert(0, ROOT)
    sys.path.insert(0, HERE)
    import casadi as ca

    from hapticgen import pipeline
    from hapticgen.build import write_files
    from hapticgen.codegen.device_functions import device_functions
    from hapticgen.pipeline import derive

    dyn = derive(device)
    files, ctx, par = pipeline.generate(dyn, "admittance", "full", "double")
    gen = device_functions(dyn, par)
    nt, nth = ctx["nt"], ctx["nth"]
    reg, plant, npd = build_parts(dyn, gen, nt, nth)
    if not npd:
        return None
    prefix = ctx["prefix"]
    with tempfile.TemporaryDirectory() as tmp:
        write_files(files, tmp)
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            cg = ca.CodeGenerator("cas_parts.c", {"with_header": True})
            cg.add(reg)
            cg.add(plant)
            cg.generate()
        finally:
            os.chdir(cwd)
        src = os.path.join(tmp, "h.c")
        with open(src, "w") as fh:
            fh.write(HARNESS % {"prefix": prefix, "nth": nth, "ny": max(nt * npd, 1), "N": n, "R": repeats,
                                "nw": max(reg.sz_w(), plant.sz_w(), 1)})
        exe = os.path.join(tmp, "h")
        subprocess.run(["cc", *CFLAGS, "-I", tmp, src, os.path.join(tmp, "cas_parts.c"), "-o", exe, "-lm"],
                       check=True, capture_output=True)
        out = subprocess.run([exe], capture_output=True, text=True, check=True).stdout.split()
    r1, r2, p1, p2, wy, wp = (float(x) for x in out)
    return {"regressor_form": gen.regressor_form, "regressor_ops": gen.ops["regressor"],
            "plant_ops": gen.ops["plant"], "regressor_ns": r1, "casadi_regressor_ns": r2, "plant_ns": p1,
            "casadi_plant_ns": p2, "regressor_max_rel_diff": wy, "plant_max_rel_diff": wp,
            "casadi_regressor_nodes": int(reg.n_nodes()), "casadi_plant_nodes": int(plant.n_nodes())}


def ratio(theirs: float, ours: float) -> str:
    """CasADi / ours, or '-' where ours is below the 1 ns resolution of the loop (a few operations)."""
    return f"{theirs / ours:.2f}" if ours >= 1.0 else "-"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json")
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--n", type=int, default=200000)
    ap.add_argument("devices", nargs="*", default=["pantograph", "planar2r", "phantom3", "hapkit", "puma560"])
    args = ap.parse_args()
    print(f"{'device':12s} {'Y_t form':>12s} {'ops':>5s} {'Y_t ns':>8s} {'CasADi':>8s} {'ratio':>6s} {'diff':>8s}"
          f" {'plant ops':>9s} {'M,b ns':>8s} {'CasADi':>8s} {'ratio':>6s} {'diff':>8s}")
    rows = {}
    for d in args.devices:
        n = args.n if d != "puma560" else args.n // 4
        r = measure(d, args.repeats, n)
        if r is None:
            print(f"{d:12s} (no device regressor columns)")
            continue
        rows[d] = r
        print(f"{d:12s} {r['regressor_form']:>12s} {r['regressor_ops']:5d} {r['regressor_ns']:8.1f} "
              f"{r['casadi_regressor_ns']:8.1f} {ratio(r['casadi_regressor_ns'], r['regressor_ns']):>6s} "
              f"{r['regressor_max_rel_diff']:8.1e} {r['plant_ops']:9d} {r['plant_ns']:8.1f} {r['casadi_plant_ns']:8.1f} "
              f"{ratio(r['casadi_plant_ns'], r['plant_ns']):>6s} {r['plant_max_rel_diff']:8.1e}", flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"flags": CFLAGS, "rows": rows}, fh, indent=2)


if __name__ == "__main__":
    main()
