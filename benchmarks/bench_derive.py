"""Time every pipeline stage for every built-in device, from its description to compiled C (no cache).

Usage: python benchmarks/bench_derive.py [--json results.json]

Each device runs in a fresh subprocess (so no in-process caching helps), with HAPTICGEN_NO_CACHE=1,
the same child as scaling.py's (``scaling.CHILD``, verify with its default 400 samples here):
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
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..")
sys.path.insert(0, HERE)
from scaling import CHILD  # noqa: E402  (the same stage-timing child as the scaling study)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", help="write results here")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("devices", nargs="*", default=["hapkit", "planar2r", "phantom3", "pantograph", "puma560"])
    args = ap.parse_args()
    rows = {}
    stages = ("load", "derive", "verify", "parameterize", "codegen", "compile", "peak_mb", "wall")
    print(f"{'device':12s} {'n':>2s} {'load':>7s} {'derive':>7s} {'verify':>7s} {'param.':>7s} {'codegen':>7s} "
          f"{'cc':>7s} {'MB':>6s} {'wall':>7s}  M terms  ok")
    for name in args.devices:
        runs = []
        for _ in range(args.repeat):
            with tempfile.TemporaryDirectory() as tmp:
                code = CHILD % {"root": ROOT, "here": HERE, "path": name, "out": os.path.join(tmp, "out"),
                                "samples": 400}
                t = time.perf_counter()
                out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
                wall = time.perf_counter() - t
            r = json.loads(out.stdout.strip().splitlines()[-1])
            runs.append({**r.pop("times"), **r, "wall": wall})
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
