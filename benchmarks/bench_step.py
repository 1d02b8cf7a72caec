"""ns per generated controller step, timed in a C loop, against CasADi-generated C of the same law.

Usage: python benchmarks/bench_step.py [--json results.json] [--repeats 7] [--n 200000] [variants...]
       python benchmarks/bench_step.py --against OTHER/generated [--rounds 15] [variants...]

``--against`` compares the step with the same variants of another generated/ tree (a worktree of an
earlier commit), both harnesses run alternately, the minimum of each kept: the before/after of a change.

For every variant (directory of generated/, e.g. pantograph_admittance, optionally followed by params
settings such as ``+po_mode=2``: the same source with those fields set after the defaults, timed by the
step harness only) a C harness is compiled
with the generated source in its own translation unit (cc -O2, or $HG_BENCH_CFLAGS) and calls
``<prefix>_step`` N times on inputs the compiler cannot fold: a 1 Hz, 0.1 rad sine on every joint,
sampled at 2048 Hz, with qd its exact derivative, precomputed for one period (2048 samples, a table
that fits in L2) and read from memory.  Reported: the median over repeats of the mean ns per call,
minus the median of the same loop without the call (index, loads; measured interleaved with the
repeats, about 1 ns).  Until December 2026 the inputs were computed with sin/cos inside the timed
loop and the separately timed input loop was subtracted; the compiler had removed that loop's
sin/cos calls for every element but element 0 (the only one used), so the subtracted overhead was
too small and the pantograph's step read about 17 ns too slow.

Baseline in the same run, same compiler and flags, same inputs (admittance variants in double; the
inputs, including the VE's x_e, xd_e, xdd_e, come from a precomputed one-period table as above):
the controller-only law (``<prefix>_control``: kinematics, reference, regressor, torque, projected
update; no VE) against CasADi-generated C of the same law built from the same sympy expressions
(benchmarks/casadi_law.py: sympy -> CasADi SX -> CodeGenerator).  The two are also run side by side
from the same state for 2048 steps and the largest relative torque difference is reported, so that
the baseline is known to compute the same thing.  CasADi's version has no finite/workspace checks,
no fault handling and, for closed chains that need Newton's method, a fixed number of Newton updates
(hapticgen's has all of them); for loops that hapticgen solves in closed form (planar dyads, the
pantograph) CasADi gets the same closed form from the same printed expressions.  Where the motors are not the
coordinates (``delta3``) the step's inputs are the motors' angles (the sine about their start angles) and the
CasADi baseline is not built: its law is in the coordinates.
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
#define NQ %(PREFIX)s_NQ
#define NX %(PREFIX)s_NX
#define PERIOD 2048   /* one period of the input motion: the table fits in L2, k %% PERIOD indexes it */
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec * 1e9 + t.tv_nsec; }
static double median(double *v, int n)
{
    for (int i = 0; i < n; ++i) for (int j = i + 1; j < n; ++j) if (v[j] < v[i]) { double t = v[i]; v[i] = v[j]; v[j] = t; }
    return v[n / 2];
}
static hg_real tq[PERIOD][NQ], tqd[PERIOD][NQ], tfh[PERIOD][NX];
int main(void) {
    %(prefix)s_params p; %(prefix)s_state s;
    %(prefix)s_default_params(&p);%(setup)s %(prefix)s_init(&s, &p);
    const double q0[NQ] = { %(q0)s };
    hg_real tau[NQ];
    const int N = %(N)d;
    /* a 1 Hz, 0.1 rad joint motion sampled at 2048 Hz, with qd = dq/dt (peak 0.63 rad/s), precomputed
     * for one period: the step reads its inputs from memory, which the compiler cannot fold */
    const double A = 0.1, w = 2.0 * 3.141592653589793, W = w / PERIOD;
    for (int k = 0; k < PERIOD; ++k) {
        const double ph = W * (double)k;
        for (int i = 0; i < NQ; ++i) { tq[k][i] = (hg_real)(q0[i] + A * sin(ph + i)); tqd[k][i] = (hg_real)(A * w * cos(ph + i)); }
        for (int a = 0; a < NX; ++a) tfh[k][a] = (hg_real)(0.5 * sin(2.0 * ph + a));
    }
    double t_step[%(R)d], t_loop[%(R)d];
    volatile double sink = 0;
    int faults = 0;
    for (int r = 0; r < %(R)d; ++r) {
        double t0 = now();
        for (int k = 0; k < N; ++k) {
            const int j = k %% PERIOD;
            faults += %(prefix)s_step(&s, &p, tq[j], tqd[j], tfh[j], tau) != 0;
            sink += tau[0];
        }
        t_step[r] = (now() - t0) / N;
        /* the loop alone (index, loads, sink), interleaved with the repeats */
        t0 = now();
        for (int k = 0; k < N; ++k) {
            const int j = k %% PERIOD;
            sink += tq[j][0] + tqd[j][NQ - 1] + tfh[j][NX - 1];
        }
        t_loop[r] = (now() - t0) / N;
    }
    printf("%%.1f %%.1f %%d\n", median(t_step, %(R)d), median(t_loop, %(R)d), faults);
    return 0;
}
"""

LAW_HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include <math.h>
#include "%(prefix)s.h"
#include "cas_law.h"
#define NQ %(PREFIX)s_NQ
#define NX %(PREFIX)s_NX
#define NP %(PREFIX)s_NP
#define ND %(nd)d
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec * 1e9 + t.tv_nsec; }
static const double A = 0.1, w = 2.0 * 3.141592653589793, W = 2.0 * 3.141592653589793 / 2048.0;   /* 1 Hz at 2048 Hz */
static const double q0[NQ] = { %(q0)s }, x0[NX] = { %(x0)s };
#define PERIOD 2048   /* one period of the input motion: the table fits in L2, k %% PERIOD indexes it */
static double tq[PERIOD][NQ], tqd[PERIOD][NQ], tfh[PERIOD][NX], tve[PERIOD][3 * NX];
static void tables(void)
{
    for (int k = 0; k < PERIOD; ++k) {
        const double ph = W * (double)k;
        for (int i = 0; i < NQ; ++i) { tq[k][i] = q0[i] + A * sin(ph + i); tqd[k][i] = A * w * cos(ph + i); }
        for (int a = 0; a < NX; ++a) {
            tfh[k][a] = 0.5 * sin(2.0 * ph + a);
            tve[k][a] = x0[a] + 1e-3 * sin(ph + a); tve[k][NX + a] = 1e-3 * w * cos(ph + a);
            tve[k][2 * NX + a] = -1e-3 * w * w * sin(ph + a);
        }
    }
}
/* the inputs of step k: copied from the tables into the arrays the CasADi function's arg[] points to */
static void inputs(int k, double *q, double *qd, double *fh, double *ve)
{
    const int j = k %% PERIOD;
    for (int i = 0; i < NQ; ++i) { q[i] = tq[j][i]; qd[i] = tqd[j][i]; }
    for (int a = 0; a < NX; ++a) fh[a] = tfh[j][a];
    for (int a = 0; a < 3 * NX; ++a) ve[a] = tve[j][a];
}
static double median(double *v, int n)
{
    for (int i = 0; i < n; ++i) for (int j = i + 1; j < n; ++j) if (v[j] < v[i]) { double t = v[i]; v[i] = v[j]; v[j] = t; }
    return v[n / 2];
}
int main(void) {
    %(prefix)s_params p; %(prefix)s_state s;
    %(prefix)s_default_params(&p);
    p.adapt_deadzone = 0.0; p.adapt_sigma = 0.0;   /* the CasADi law is the plain projection of eq. 19 */
    double q[NQ], qd[NQ], fh[NX], ve[3 * NX], tau[NQ], tau_c[NQ], th[NP], th_c[NP], qp[ND > 0 ? ND : 1], qp_c[ND > 0 ? ND : 1];
    const double *arg[12] = { q, qd, ve, th, qp, &p.T, p.Kd, p.Lambda, p.Gamma, p.theta_min, p.theta_max, p.tau_max };
    double *res[3] = { tau_c, th_c, qp_c };
    casadi_int iw[64]; static double wk[%(nw)d];
    const int N = %(N)d;
    double t_h[%(R)d], t_c[%(R)d], t_o[%(R)d];
    volatile double sink = 0;
    int faults = 0;
    tables();
    /* agreement: both from the same state along the same inputs */
    double worst = 0.0;
    %(prefix)s_init(&s, &p);
    for (int i = 0; i < NP; ++i) th[i] = s.theta_hat[i];
    for (int i = 0; i < ND; ++i) qp[i] = %(qp_init)s;
    for (int k = 0; k < 2048; ++k) {
        inputs(k, q, qd, fh, ve);
        faults += %(prefix)s_control(&s, &p, q, qd, fh, ve, tau) != 0;
        cas_law(arg, res, iw, wk, 0);
        double scale = 1.0, d = 0.0;
        for (int i = 0; i < NQ; ++i) { scale = fabs(tau[i]) > scale ? fabs(tau[i]) : scale; d = fabs(tau[i] - tau_c[i]) > d ? fabs(tau[i] - tau_c[i]) : d; }
        worst = d / scale > worst ? d / scale : worst;
        for (int i = 0; i < NP; ++i) th[i] = th_c[i];
        for (int i = 0; i < ND; ++i) qp[i] = qp_c[i];
    }
    for (int r = 0; r < %(R)d; ++r) {
        double t0 = now();
        for (int k = 0; k < N; ++k) {
            inputs(k, q, qd, fh, ve);
            faults += %(prefix)s_control(&s, &p, q, qd, fh, ve, tau) != 0;
            sink += tau[0];
        }
        t_h[r] = (now() - t0) / N;
        t0 = now();
        for (int k = 0; k < N; ++k) {
            inputs(k, q, qd, fh, ve);
            cas_law(arg, res, iw, wk, 0);
            for (int i = 0; i < NP; ++i) th[i] = th_c[i];
            for (int i = 0; i < ND; ++i) qp[i] = qp_c[i];
            sink += tau_c[0];
        }
        t_c[r] = (now() - t0) / N;
        t0 = now();
        for (int k = 0; k < N; ++k) { inputs(k, q, qd, fh, ve); sink += q[0] + qd[NQ - 1] + fh[NX - 1] + ve[3 * NX - 1]; }
        t_o[r] = (now() - t0) / N;
    }
    const double o = median(t_o, %(R)d);
    printf("%%.1f %%.1f %%.1f %%d %%.3g\n", median(t_h, %(R)d) - o, median(t_c, %(R)d) - o, o, faults, worst);
    return 0;
}
"""


def variant_settings(variant: str) -> tuple:
    """``"pantograph_admittance+po_mode=2"`` -> ``("pantograph_admittance", " p.po_mode = 2;")``."""
    name, *settings = variant.split("+")
    return name, "".join(f" p.{k.strip()} = {v.strip()};" for k, v in (item.split("=") for item in settings))


def variant_info(variant: str) -> tuple:
    """(directory, manifest entry) of one generated variant, e.g. ``pantograph_admittance``."""
    variant = variant_settings(variant)[0]
    manifest = json.load(open(os.path.join(ROOT, "generated", "MANIFEST.json")))
    return (os.path.join(ROOT, "generated", variant),
            next(v for v in manifest["variants"] if v["directory"] == variant))


def casadi_law_ns(variant: str, repeats: int, n: int) -> dict | None:
    """hapticgen's ``<prefix>_control`` against CasADi-generated C of the same law, same inputs, same flags.

    Admittance variants only (the law of benchmarks/casadi_law.py).  Also reports the largest
    relative difference of the torques of the two along the input sequence (2048 steps).
    """
    try:
        import casadi as ca
    except ImportError:
        return None
    sys.path.insert(0, ROOT)
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import casadi_law
    import numpy as np

    from hapticgen import pipeline
    from hapticgen.codegen.device_functions import device_functions
    from hapticgen.pipeline import derive

    d, info = variant_info(variant)
    if info["controller"] != "admittance" or variant_settings(variant)[1]:
        return None
    prefix = info["device"]
    dyn = derive(prefix)
    if dyn.device.motors:   # the CasADi law is in the coordinates; ours reads and drives the motors: not the same
        return None
    files, ctx, par = pipeline.generate(dyn, "admittance", info["model"], info["scalar"])
    if ctx["scalar"] != "double":
        return None
    gen = device_functions(dyn, par)
    law = casadi_law.build_law(dyn, par, ctx, gen)
    f = dyn.joint.numeric()
    q0 = np.array(ctx["start"], dtype=float)
    x0 = f.x(q0) if dyn.J is not None else q0
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            cg = ca.CodeGenerator("cas_law.c", {"with_header": True})
            cg.add(law)
            cg.generate()
        finally:
            os.chdir(cwd)
        src = os.path.join(tmp, "h.c")
        qp_init = "0.0" if not ctx["nd"] or ctx["dyads"] else "s.qp[i]"
        with open(src, "w") as fh:
            fh.write(LAW_HARNESS % {"prefix": prefix, "PREFIX": prefix.upper(), "nd": ctx["nd"],
                                    "q0": ", ".join(repr(float(v)) for v in q0),
                                    "x0": ", ".join(repr(float(v)) for v in x0), "N": n, "R": repeats,
                                    "nw": max(law.sz_w(), 1), "qp_init": qp_init})
        exe = os.path.join(tmp, "h")
        subprocess.run(["cc", *CFLAGS, "-I", d, "-I", tmp, src, os.path.join(d, f"{prefix}.c"),
                        os.path.join(tmp, "cas_law.c"), "-o", exe, "-lm"], check=True)
        ours, cas, overhead, faults, worst = subprocess.run([exe], capture_output=True, text=True,
                                                            check=True).stdout.split()
    return {"control_ns": float(ours), "casadi_law_ns": float(cas), "casadi_law_nodes": int(law.n_nodes()),
            "control_faults": int(faults), "casadi_max_rel_diff": float(worst),
            "casadi_newton_updates": casadi_law.NEWTON_UPDATES if ctx["nd"] else 0}


def _step_exe(tmp: str, d: str, variant: str, prefix: str, q0, repeats: int, n: int, tag: str = "bench") -> str:
    """Compile the step harness against the generated source in directory ``d``; the executable's path."""
    src = os.path.join(tmp, f"{tag}.c")
    with open(src, "w") as fh:
        fh.write(STEP_HARNESS % {"prefix": prefix, "PREFIX": prefix.upper(), "N": n, "R": repeats,
                                 "q0": ", ".join(repr(float(v)) for v in q0), "setup": variant_settings(variant)[1]})
    exe = os.path.join(tmp, tag)
    subprocess.run(["cc", *CFLAGS, "-I", d, src, os.path.join(d, f"{prefix}.c"), "-o", exe, "-lm"], check=True)
    return exe


def _run_step_exe(exe: str) -> tuple:
    ns, overhead, faults = subprocess.run([exe], capture_output=True, text=True, check=True).stdout.split()
    return float(ns) - float(overhead), float(overhead), int(faults)


def _start_q(info: dict):
    sys.path.insert(0, ROOT)
    from hapticgen.model.workspace import start_configuration as _start
    from hapticgen.pipeline import derive

    dyn = derive(info["device"])
    f = dyn.joint.numeric()
    q0 = _start(dyn, f)[0]
    if not dyn.device.motors:
        return q0
    tree, names = f.tree(q0), [q.name for q in dyn.kinematics.tree]   # the step reads the motors: their angles there
    return [tree[names.index(m)] for m in dyn.device.motors]


def time_step(variant: str, repeats: int, n: int) -> dict:
    d, info = variant_info(variant)
    prefix = info["device"]
    q0 = _start_q(info)
    with tempfile.TemporaryDirectory() as tmp:
        ns, overhead, faults = _run_step_exe(_step_exe(tmp, d, variant, prefix, q0, repeats, n))
    return {"ns_per_step": ns, "ns_loop_overhead": overhead, "faults": faults,
            "p": info["p"], "operations": info["operations"], "step_operations": info["step_operations"]}


def compare_step(variant: str, against: str, rounds: int, n: int) -> dict:
    """The step of this tree's generated/ against the same variant in ``against`` (another generated/ tree,
    e.g. of an earlier commit's worktree): the two executables run alternately ``rounds`` times each (3
    repeats of ``n`` calls per run), and the minimum of each is kept, which load on the machine can only
    raise.  Returns ns per step of both and their ratio (this tree / baseline)."""
    d, info = variant_info(variant)
    prefix = info["device"]
    q0 = _start_q(info)
    base_dir = os.path.join(against, variant_settings(variant)[0])
    with tempfile.TemporaryDirectory() as tmp:
        exe_new = _step_exe(tmp, d, variant, prefix, q0, 3, n, "new")
        exe_old = _step_exe(tmp, base_dir, variant, prefix, q0, 3, n, "old")
        new, old = [], []
        for _ in range(rounds):
            old.append(_run_step_exe(exe_old)[0])
            new.append(_run_step_exe(exe_new)[0])
    return {"ns_per_step": min(new), "baseline_ns_per_step": min(old), "ratio": min(new) / min(old),
            "rounds": rounds, "baseline": os.path.abspath(base_dir)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--n", type=int, default=200000)
    ap.add_argument("variants", nargs="*", default=["pantograph_admittance", "pantograph_lumped", "planar2r_admittance",
                                                    "phantom3_admittance", "hapkit_admittance", "puma560_admittance",
                                                    "delta3_admittance"])
    ap.add_argument("--against", help="a generated/ tree to compare the step with (e.g. a worktree of an earlier "
                                      "commit: git worktree add /tmp/base <commit>; --against /tmp/base/generated)")
    ap.add_argument("--rounds", type=int, default=15, help="--against: alternating runs of each executable")
    args = ap.parse_args()
    if args.against:
        rows = {}
        print(f"{'variant':32s} {'baseline ns':>11s} {'this ns':>8s} {'ratio':>6s}")
        for v in args.variants:
            r = rows[v] = compare_step(v, args.against, args.rounds, (args.n if "puma" not in v else args.n // 4) // 4)
            print(f"{v:32s} {r['baseline_ns_per_step']:11.1f} {r['ns_per_step']:8.1f} {r['ratio']:6.3f}", flush=True)
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(rows, fh, indent=2)
        return
    rows = {}
    print(f"{'variant':24s} {'p':>3s} {'step ops':>8s} {'ns/step':>8s} {'ns/control':>10s} {'CasADi law':>10s} "
          f"{'CasADi/ours':>11s} {'max rel diff':>12s}")
    for v in args.variants:
        n = args.n if "puma" not in v else args.n // 4
        r = time_step(v, args.repeats, n)
        c = casadi_law_ns(v, args.repeats, n)
        if c:
            r.update(c)
        rows[v] = r
        if c:
            extra = (f"{c['control_ns']:10.1f} {c['casadi_law_ns']:10.1f} {c['casadi_law_ns'] / c['control_ns']:11.2f} "
                     f"{c['casadi_max_rel_diff']:12.1e}")
        else:
            extra = f"{'-':>10s} {'-':>10s} {'-':>11s} {'-':>12s}"
        print(f"{v:24s} {r['p']:3d} {r['step_operations']:8d} {r['ns_per_step']:8.1f} {extra}", flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
