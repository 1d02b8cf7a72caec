"""Time every pipeline stage for every built-in device, from its description to compiled C (no cache).

Usage: python benchmarks/bench_derive.py [--json results.json]

Each device runs in a fresh subprocess (so no in-process caching helps), with HAPTICGEN_NO_CACHE=1:
load, derive, verify (properties I, II, IV), parameterize, codegen (the admittance controller's
context and rendered files) and compile (``cc -std=c99 -O2 -c`` of the generated source), the
process's peak memory and the wall time of the whole run; median of --repeat runs.  The results
file also has the operations after CSE of each generated function (``ops``) and of the step.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

CHILD = r"""
import json, os, resource, subprocess, sys, tempfile, time
t0 = time.perf_counter()
import hapticgen
from hapticgen import codegen
from hapticgen.build import write_files
from hapticgen.properties import verify
dev = hapticgen.load_device(sys.argv[1]); t1 = time.perf_counter()
dyn = hapticgen.derive(dev, cache=False); t2 = time.perf_counter()
rep = verify(dyn); t3 = time.perf_counter()
par = hapticgen.parameterize(dyn); t4 = time.perf_counter()
ctx = codegen.context(dyn, par, "admittance", "double", None); files = codegen.render(ctx); t5 = time.perf_counter()
with tempfile.TemporaryDirectory() as out:
    write_files(files, out)
    t6 = time.perf_counter()
    subprocess.run(["cc", "-std=c99", "-O2", "-c", os.path.join(out, ctx["prefix"] + ".c"),
                    "-o", os.path.join(out, "x.o")], check=True)
    t7 = time.perf_counter()
terms = sum(len(x) for X in dyn.M.terms.values() for r in X for x in r)
print(json.dumps({"load": t1 - t0, "derive": t2 - t1, "verify": t3 - t2, "parameterize": t4 - t3,
                  "codegen": t5 - t4, "compile": t7 - t6, "ok": rep.ok, "M_terms": terms,
                  "n": dyn.n, "p_physical": len(dyn.theta), "p": par.p, "ops_step": ctx["ops_step"], "ops": ctx["ops"],
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}))
"""


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", help="write results here")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("devices", nargs="*", default=["hapkit", "planar2r", "phantom3", "pantograph", "puma560"])
    args = ap.parse_args()
    env = {**os.environ, "HAPTICGEN_NO_CACHE": "1"}
    rows = {}
    stages = ("load", "derive", "verify", "parameterize", "codegen", "compile", "peak_mb", "wall")
    print(f"{'device':12s} {'n':>2s} {'load':>7s} {'derive':>7s} {'verify':>7s} {'param.':>7s} {'codegen':>7s} "
          f"{'cc':>7s} {'MB':>6s} {'wall':>7s}  M terms  ok")
    for name in args.devices:
        runs = []
        for _ in range(args.repeat):
            t = time.perf_counter()
            out = subprocess.run([sys.executable, "-c", CHILD, name], capture_output=True, text=True, env=env,
                                 check=True)
            r = json.loads(out.stdout.strip().splitlines()[-1])
            r["wall"] = time.perf_counter() - t
            runs.append(r)
        med = {k: statistics.median(r[k] for r in runs) for k in stages}
        rows[name] = {**runs[0], **med}
        print(f"{name:12s} {runs[0]['n']:2d} {med['load']:7.2f} {med['derive']:7.2f} {med['verify']:7.2f} "
              f"{med['parameterize']:7.2f} {med['codegen']:7.2f} {med['compile']:7.2f} {med['peak_mb']:6.0f} "
              f"{med['wall']:7.2f}  {runs[0]['M_terms']:7d}  {runs[0]['ok']}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
