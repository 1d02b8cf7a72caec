"""How generation time, operations and step time grow with the number of joints.

Usage: python benchmarks/scaling.py [--n-max 8] [--json benchmarks/results_scaling.json]
                                    [--png benchmarks/scaling.png] [--timeout 600]
                                    [--kinds planar,spatial] [--merge]

Serial chains of n = 1 .. n_max revolute joints, written as URDF with randomized geometry
(seeded): *planar* (all axes parallel, links along x, horizontal: no gravity torque) and
*spatial* (each joint frame turned by a random multiple of pi/2 about x and y, random offsets
and inertials, gravity).  Each device runs in a fresh process with the derivation cache off:
URDF -> derive -> verify (properties I, II, IV) -> parameterize (joint space, friction) ->
codegen (admittance) -> compile (cc -O2); then the generated step is timed in a C loop
(bench_step.py's harness, median of repeats).  Reported per n: the stage times, peak memory
(max RSS of the process), operations after CSE of the step's functions, ns per step, and the
growth exponent fitted to operations and ns against n (log-log least squares over n >= 2).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..")


def chain_urdf(n: int, spatial: bool, seed: int = 0) -> str:
    """A random serial chain of ``n`` revolute joints (geometry rounded to 2 decimals)."""
    rng = np.random.default_rng(1000 * n + 7 * spatial + seed)
    r = lambda lo, hi: round(float(rng.uniform(lo, hi)), 2)  # noqa: E731
    links = ['<link name="base"/>']
    joints = []
    for i in range(1, n + 1):
        m = r(0.2, 1.5)
        cx = r(0.02, 0.15)
        a, b, c = r(0.1, 0.3), r(0.02, 0.06), r(0.02, 0.06)          # a box: a physical inertia
        ixx, iyy, izz = (round(m * (u * u + v * v) / 12.0, 6) for u, v in ((b, c), (a, c), (a, b)))
        links.append(f'<link name="l{i}"><inertial><origin xyz="{cx} {r(-0.02, 0.02) if spatial else 0} 0"/>'
                     f'<mass value="{m}"/><inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" '
                     f'iyz="0" izz="{izz}"/></inertial></link>')
        if i == 1:
            xyz, rpy = "0 0 0", "0 0 0"
        elif spatial:
            xyz = f"{r(0.1, 0.3)} {r(-0.05, 0.05)} {r(-0.05, 0.05)}"
            rpy = f"{float(rng.integers(-1, 2)) * 1.5707963267948966} {float(rng.integers(-1, 2)) * 1.5707963267948966} 0"
        else:
            xyz, rpy = f"{r(0.1, 0.3)} 0 0", "0 0 0"
        parent = "base" if i == 1 else f"l{i - 1}"
        joints.append(f'<joint name="q{i}" type="revolute"><parent link="{parent}"/><child link="l{i}"/>'
                      f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" '
                      f'effort="10" velocity="10"/><dynamics damping="0.05"/></joint>')
    return f'<robot name="chain{n}{"s" if spatial else "p"}">' + "".join(links + joints) + "</robot>"


#: One fresh process from a device (built-in name or file) to the compiled admittance controller, every
#: stage timed, cache off; prints one JSON line.  Also used by bench_derive.py for the built-ins.
CHILD = r"""
import json, os, resource, subprocess, sys, time
os.environ["HAPTICGEN_NO_CACHE"] = "1"
sys.path.insert(0, %(root)r)
sys.path.insert(0, %(here)r)
t = {}
t0 = time.perf_counter()
import hapticgen
from hapticgen.codegen.context import context
from hapticgen.codegen.render import render
from hapticgen.build import write_files
dev = hapticgen.load_device(%(path)r); t["load"] = time.perf_counter() - t0
t1 = time.perf_counter(); dyn = hapticgen.derive(dev); t["derive"] = time.perf_counter() - t1
t1 = time.perf_counter(); rep = hapticgen.verify(dyn, samples=%(samples)d); t["verify"] = time.perf_counter() - t1
t1 = time.perf_counter(); par = hapticgen.parameterize(dyn); t["parameterize"] = time.perf_counter() - t1
t1 = time.perf_counter(); ctx = context(dyn, par, "admittance", "double", None); files = render(ctx)
t["codegen"] = time.perf_counter() - t1
out = %(out)r
write_files(files, out)
t1 = time.perf_counter()
subprocess.run(["cc", "-std=c99", "-O2", "-c", os.path.join(out, ctx["prefix"] + ".c"), "-o", os.path.join(out, "x.o")],
               check=True)
t["compile"] = time.perf_counter() - t1
t["total"] = time.perf_counter() - t0
terms = sum(len(x) for X in dyn.M.terms.values() for r in X for x in r)
print(json.dumps({"times": t, "ok": bool(rep.ok), "p": par.p, "ops": ctx["ops"], "ops_step": ctx["ops_step"],
                  "n": dyn.n, "p_physical": len(dyn.theta), "M_terms": terms,
                  "regressor_form": ctx["regressor_form"], "prefix": ctx["prefix"], "start": ctx["start"],
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}))
"""


def run_one(n: int, spatial: bool, timeout: float, repeats: int) -> dict:
    sys.path.insert(0, HERE)
    from bench_step import CFLAGS, STEP_HARNESS

    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, f"chain{n}.urdf")
        with open(path, "w") as fh:
            fh.write(chain_urdf(n, spatial))
        out = os.path.join(tmp, "out")
        try:
            res = subprocess.run([sys.executable, "-c", CHILD % {"root": ROOT, "here": HERE, "path": path, "out": out,
                                                                 "samples": 100}],
                                 capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return {"n": n, "spatial": spatial, "timeout": timeout}
        if res.returncode:
            return {"n": n, "spatial": spatial, "error": res.stderr[-2000:]}
        r = json.loads(res.stdout.strip().splitlines()[-1])
        prefix = r["prefix"]
        src = os.path.join(tmp, "bench.c")
        with open(src, "w") as fh:
            fh.write(STEP_HARNESS % {"prefix": prefix, "PREFIX": prefix.upper(), "N": max(20000, 400000 // (n * n)),
                                     "R": repeats, "q0": ", ".join(repr(float(v)) for v in r["start"])})
        exe = os.path.join(tmp, "bench")
        subprocess.run(["cc", *CFLAGS, "-I", out, src, os.path.join(out, f"{prefix}.c"), "-o", exe, "-lm"], check=True)
        ns, overhead, faults = subprocess.run([exe], capture_output=True, text=True, check=True).stdout.split()
        r.update({"n": n, "spatial": spatial, "ns_per_step": float(ns) - float(overhead), "faults": int(faults)})
        return r


def exponent(ns, ys) -> float:
    ns, ys = np.asarray(ns, dtype=float), np.asarray(ys, dtype=float)
    keep = (ns >= 2) & (ys > 0)
    return float(np.polyfit(np.log(ns[keep]), np.log(ys[keep]), 1)[0]) if keep.sum() >= 2 else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n-max", type=int, default=8)
    ap.add_argument("--timeout", type=float, default=600.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--kinds", default="planar,spatial", help="comma-separated: planar, spatial")
    ap.add_argument("--merge", action="store_true", help="keep the other kinds' rows of an existing --json file")
    ap.add_argument("--plot-only", action="store_true", help="redraw --png from the rows of --json, no runs")
    ap.add_argument("--json")
    ap.add_argument("--png")
    args = ap.parse_args()
    kinds = [k.strip() for k in args.kinds.split(",")]
    if args.plot_only:
        data = json.load(open(args.json))
        plot(data["rows"], data["fits"], args.png)
        return
    rows = []
    if args.merge and args.json and os.path.exists(args.json):
        old = json.load(open(args.json))["rows"]
        rows = [r for r in old if ("spatial" if r["spatial"] else "planar") not in kinds]
    print(f"{'chain':8s} {'n':>2s} {'p':>3s} {'derive':>7s} {'verify':>7s} {'param.':>7s} {'codegen':>7s} {'cc':>6s} "
          f"{'total':>7s} {'MB':>5s} {'step ops':>8s} {'ns/step':>8s}")
    for spatial in [k == "spatial" for k in kinds]:
        for n in range(1, args.n_max + 1):
            r = run_one(n, spatial, args.timeout, args.repeats)
            rows.append(r)
            kind = "spatial" if spatial else "planar"
            if "times" not in r:
                print(f"{kind:8s} {n:2d} " + ("timeout" if "timeout" in r else "error: " + r["error"][-300:]), flush=True)
                continue
            t = r["times"]
            print(f"{kind:8s} {n:2d} {r['p']:3d} {t['derive']:7.2f} {t['verify']:7.2f} {t['parameterize']:7.2f} "
                  f"{t['codegen']:7.2f} {t['compile']:6.2f} {t['total']:7.2f} {r['peak_mb']:5.0f} {r['ops_step']:8d} "
                  f"{r['ns_per_step']:8.1f}", flush=True)
    rows.sort(key=lambda r: (r["spatial"], r["n"]))
    fits = {}
    for spatial in (False, True):
        ok = [r for r in rows if r["spatial"] == spatial and "times" in r]
        kind = "spatial" if spatial else "planar"
        ns = [r["n"] for r in ok]
        fits[kind] = {"ops_exponent": exponent(ns, [r["ops_step"] for r in ok]),
                      "ns_exponent": exponent(ns, [r["ns_per_step"] for r in ok]),
                      "time_exponent": exponent(ns, [r["times"]["total"] for r in ok])}
        print(f"{kind}: operations ~ n^{fits[kind]['ops_exponent']:.2f}, ns/step ~ n^{fits[kind]['ns_exponent']:.2f}, "
              f"generation time ~ n^{fits[kind]['time_exponent']:.2f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"rows": rows, "fits": fits}, fh, indent=2)
    if args.png:
        plot(rows, fits, args.png)


def plot(rows: list, fits: dict, path: str) -> None:
    """The three panels of the scaling figure in docs/benchmarks.md (plain integer ticks on log axes)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    n_max = max(r["n"] for r in rows)
    fig, ax = plt.subplots(1, 3, figsize=(12, 3.4))
    for spatial, style in ((False, "o-"), (True, "s-")):
        ok = [r for r in rows if r["spatial"] == spatial and "times" in r]
        kind = "spatial" if spatial else "planar"
        ns = [r["n"] for r in ok]
        ax[0].loglog(ns, [r["times"]["total"] for r in ok], style, label=kind)
        ax[1].loglog(ns, [r["ops_step"] for r in ok], style, label=f"{kind} (n^{fits[kind]['ops_exponent']:.1f})")
        ax[2].loglog(ns, [r["ns_per_step"] for r in ok], style, label=f"{kind} (n^{fits[kind]['ns_exponent']:.1f})")
    n3 = np.arange(1, n_max + 1)
    ops = [r["ops_step"] for r in rows if "times" in r]
    ax[1].loglog(n3, max(ops) * (n3 / n_max) ** 3.0, "k:", label="n^3")
    for a, yl in zip(ax, ("URDF -> compiled [s]", "step operations after CSE", "ns per step")):
        a.set_xticks(list(n3))
        a.xaxis.set_major_formatter(ScalarFormatter())
        a.xaxis.set_minor_formatter(NullFormatter())
        a.set_xlabel("joints n")
        a.set_ylabel(yl)
        a.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
