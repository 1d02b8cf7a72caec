"""Time device -> verified dynamics for every built-in device (no cache).

Usage: python benchmarks/bench_derive.py [--json results.json]

Each device is derived in a fresh subprocess (so no in-process caching
helps), with HAPTICGEN_NO_CACHE=1; reported: load, derive, verify and the
total wall time of `hapticgen verify DEVICE`, median of --repeat runs.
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
import json, sys, time
t0 = time.perf_counter()
import hapticgen
from hapticgen.properties import verify
dev = hapticgen.load_device(sys.argv[1]); t1 = time.perf_counter()
dyn = hapticgen.derive(dev, cache=False); t2 = time.perf_counter()
rep = verify(dyn); t3 = time.perf_counter()
terms = sum(len(x) for X in dyn.M.terms.values() for r in X for x in r)
print(json.dumps({"load": t1 - t0, "derive": t2 - t1, "verify": t3 - t2, "ok": rep.ok, "M_terms": terms,
                  "n": dyn.n, "p_physical": len(dyn.theta)}))
"""


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", help="write results here")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("devices", nargs="*", default=["hapkit", "planar2r", "phantom3", "pantograph", "puma560"])
    args = ap.parse_args()
    env = {**os.environ, "HAPTICGEN_NO_CACHE": "1"}
    rows = {}
    print(f"{'device':12s} {'n':>2s} {'load':>7s} {'derive':>7s} {'verify':>7s} {'wall':>7s}  M terms  ok")
    for name in args.devices:
        runs = []
        for _ in range(args.repeat):
            t = time.perf_counter()
            out = subprocess.run([sys.executable, "-c", CHILD, name], capture_output=True, text=True, env=env,
                                 check=True)
            r = json.loads(out.stdout.strip().splitlines()[-1])
            r["wall"] = time.perf_counter() - t
            runs.append(r)
        med = {k: statistics.median(r[k] for r in runs) for k in ("load", "derive", "verify", "wall")}
        rows[name] = {**runs[0], **med}
        print(f"{name:12s} {runs[0]['n']:2d} {med['load']:7.2f} {med['derive']:7.2f} {med['verify']:7.2f} "
              f"{med['wall']:7.2f}  {runs[0]['M_terms']:7d}  {runs[0]['ok']}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
