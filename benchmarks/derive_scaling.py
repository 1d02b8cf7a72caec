"""Where the time goes for serial chains of n joints, stage by stage, and the fit behind the derivation's estimate.

Usage: python benchmarks/derive_scaling.py [--n 4,5,6,7,8,9] [--kinds spatial,planar] [--timeout 1800]
                                          [--devices delta3,random-delta] [--json benchmarks/results_derive_scaling.json] [--fit]
       python benchmarks/derive_scaling.py --fit-only --json benchmarks/results_derive_scaling.json

The random chains of scaling.py (``scaling.chain_urdf``: spatial, each joint frame turned by a random multiple
of pi/2, gravity; planar, parallel axes), each in a fresh process with the cache off and the size limit raised
(``DerivationLimits(max_joints=n)``).  Every stage is timed through the pipeline's own progress callbacks:
derive (kinematics, tree inertia and gravity, reduced M, dM/dq, ...), verify (proofs, workspace samples,
bounds; 100 samples), property III (``pipeline.property_iii_sections``: two parameterizations checked),
parameterize (columns, independent set, regrouping, base parameters, gains, grouping check) and codegen (the
admittance controller's template context, whose CSE is most of it, and the rendered files), in CPU seconds
(the wall seconds too); also the terms of the mass matrix and the process's peak memory.  ``--fit`` fits ``log t = a + b n`` per stage over the
spatial chains with n >= 5 (a stage under 0.05 s at the largest n gets ``a = -inf``) and prints the tables
of ``hapticgen/progress.py`` (``STAGE_MODEL``, ``MEMORY_MODEL``, ``TERMS_MODEL``).  ``--devices`` times whole
devices the same way (a built-in's name, a device file, or ``random-delta``: the perturbed delta of
``tests/deltas.py``, seed 1); their rows carry ``device`` and stay out of the fit.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..")
sys.path.insert(0, HERE)
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "tests"))
from deltas import write_random_delta  # noqa: E402  (the perturbed delta of the tests)
from scaling import chain_urdf  # noqa: E402  (the same random chains as the scaling study)

CHILD = r"""
import json, os, resource, sys, time
os.environ["HAPTICGEN_NO_CACHE"] = "1"
sys.path.insert(0, %(root)r)
import hapticgen
from hapticgen.model.symbolic import count_terms
from hapticgen.pipeline import derive, generate, property_iii_sections
from hapticgen.progress import DerivationLimits
wall, cpu, last = {}, {}, [0.0]

def record(stage, seconds):   # the callback's wall seconds, and the CPU seconds since the previous stage ended
    wall[stage] = seconds
    cpu[stage] = time.process_time() - last[0]
    last[0] = time.process_time()

def timed(stage, f, *args, **kwargs):
    last[0] = t = time.process_time()
    w = time.perf_counter()
    out = f(*args, **kwargs)
    if stage:
        wall[stage], cpu[stage] = time.perf_counter() - w, time.process_time() - t
    return out

dev = hapticgen.load_device(%(path)r)
limits = DerivationLimits(max_joints=len(dev.movable_joints), max_terms=10**12)
dyn = timed(None, derive, dev, progress=record, cache=False, limits=limits)
mb = {"derive": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}
rep = timed(None, hapticgen.verify, dyn, samples=100, progress=record)
timed("property III", property_iii_sections, dyn)
files, ctx, par = timed(None, generate, dyn, progress=record)
mb["all"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
print(json.dumps({"stages": cpu, "wall": wall, "peak_mb": mb, "M_terms": count_terms(list(dyn.M.terms.values())),
                  "p": par.p, "ops_step": ctx["ops_step"], "verify_ok": bool(rep.ok)}))
"""


def run_device(name: str, timeout: float) -> dict:
    """One device (built-in name, file, or ``random-delta``) in a fresh process, as :func:`run_one`."""
    from hapticgen.device import load_device
    from hapticgen.progress import STAGE_MODEL, chain_depth

    with tempfile.TemporaryDirectory() as tmp:
        path = write_random_delta(tmp, 1) if name == "random-delta" else name
        row = {"device": name, "n": chain_depth(load_device(path)), "spatial": True}
        try:
            res = subprocess.run([sys.executable, "-c", CHILD % {"root": ROOT, "path": path}], capture_output=True,
                                 text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return {**row, "timeout": timeout}
    if res.returncode:
        return {**row, "error": res.stderr[-2000:]}
    r = {**row, **json.loads(res.stdout.strip().splitlines()[-1])}
    r["groups"] = {}
    for g, stage, _, _ in STAGE_MODEL:
        r["groups"][g] = r["groups"].get(g, 0.0) + r["stages"].get(stage, 0.0)
    return r


def run_one(n: int, spatial: bool, timeout: float) -> dict:
    """One chain in a fresh process: its stage times, or ``{"timeout": ...}`` / ``{"error": ...}``.

    ``stages``: CPU seconds per stage (the derivation is one thread, so on an idle machine this is the wall
    time; on a shared one it is not inflated by the other load); ``wall``: the wall seconds the pipeline's
    callbacks reported; ``groups``: the CPU seconds per group of ``STAGE_MODEL``.
    """
    from hapticgen.progress import STAGE_MODEL

    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, f"chain{n}{'s' if spatial else 'p'}.urdf")
        with open(path, "w") as fh:
            fh.write(chain_urdf(n, spatial))
        code = CHILD % {"root": ROOT, "path": path}
        row = {"n": n, "spatial": spatial}
        try:
            res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return {**row, "timeout": timeout}
        if res.returncode:
            return {**row, "error": res.stderr[-2000:]}
        r = {**row, **json.loads(res.stdout.strip().splitlines()[-1])}
        r["groups"] = {}
        for g, stage, _, _ in STAGE_MODEL:
            r["groups"][g] = r["groups"].get(g, 0.0) + r["stages"].get(stage, 0.0)
        return r


def fit(rows: list, n_min: int = 5) -> dict:
    """``log y = a + b n`` per stage, for the memory above 80 MB and for the mass-matrix terms (spatial rows)."""
    from hapticgen.progress import STAGE_MODEL

    ok = sorted((r for r in rows if r["spatial"] and "stages" in r and r["n"] >= n_min and "device" not in r),
                key=lambda r: r["n"])
    ns = np.array([r["n"] for r in ok], dtype=float)

    def line(ys, floor=0.05):
        ys = np.asarray(ys, dtype=float)
        if len(ys) < 2 or ys[-1] < floor or np.any(ys <= 0):
            return -math.inf, 0.0
        b, a = np.polyfit(ns, np.log(ys), 1)
        return round(float(a), 3), round(float(b), 3)

    stages = {s: (g, *line([r["stages"].get(s, 0.0) for r in ok])) for g, s, _, _ in STAGE_MODEL}
    base = 80.0
    memory = (base, *line([max(r["peak_mb"]["all"] - base, 1e-3) for r in ok], floor=0.0))
    terms = line([r["M_terms"] for r in ok], floor=0.0)
    return {"n": [int(x) for x in ns], "stages": stages, "memory": memory, "terms": terms}


def print_fit(f: dict) -> None:
    """The fitted tables, as they are written in hapticgen/progress.py."""
    print("STAGE_MODEL = (")
    for s, (g, a, b) in f["stages"].items():
        print(f"    ({g!r}, {s!r}, {'-math.inf' if a == -math.inf else a}, {b}),")
    print(")")
    print(f"MEMORY_MODEL = {f['memory']}")
    print(f"TERMS_MODEL = {f['terms']}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", default="4,5,6,7,8,9", help="comma-separated joint counts")
    ap.add_argument("--kinds", default="spatial", help="comma-separated: spatial, planar")
    ap.add_argument("--devices", default="", help="comma-separated devices (built-in, file or random-delta)")
    ap.add_argument("--timeout", type=float, default=1800.0)
    ap.add_argument("--json", help="write (or, with --fit-only, read) the results here")
    ap.add_argument("--fit", action="store_true", help="print the tables of hapticgen/progress.py")
    ap.add_argument("--fit-only", action="store_true", help="fit the rows of --json, no runs")
    args = ap.parse_args()
    if args.fit_only:
        with open(args.json) as fh:
            print_fit(fit(json.load(fh)["rows"]))
        return
    rows = []
    print(f"{'chain':8s} {'n':>2s} {'derive':>7s} {'verify':>7s} {'prop.III':>8s} {'param.':>7s} {'codegen':>7s} "
          f"{'total':>7s} {'MB':>6s} {'M terms':>8s}")
    jobs = [(kind, n) for kind in args.kinds.split(",") if kind.strip() for n in [int(x) for x in args.n.split(",")]]
    jobs += [(d.strip(), None) for d in args.devices.split(",") if d.strip()]
    for kind, n in jobs:
        r = run_device(kind, args.timeout) if n is None else run_one(n, kind.strip() == "spatial", args.timeout)
        rows.append(r)
        kind, n = kind.strip()[:8], r["n"]
        if "groups" not in r:
            print(f"{kind:8s} {n:2d} " + ("timeout" if "timeout" in r else "error: " + r["error"][-300:]), flush=True)
            continue
        g = r["groups"]
        total = g["derive"] + g["parameterize"] + g["codegen"]
        print(f"{kind:8s} {n:2d} {g['derive']:7.2f} {g['verify']:7.2f} {g['property III']:8.2f} "
              f"{g['parameterize']:7.2f} {g['codegen']:7.2f} {total:7.2f} {r['peak_mb']['all']:6.0f} "
              f"{r['M_terms']:8d}", flush=True)
    result = {"rows": rows, "fit": fit(rows)}
    if args.fit:
        print_fit(result["fit"])
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=1)


if __name__ == "__main__":
    main()
