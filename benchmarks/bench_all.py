"""Every benchmark in one run: generation, operations, step time against the peers, scaling, Cortex-M4F.

Usage: python benchmarks/bench_all.py [--quick]

Runs, one after the other on this machine with the same compiler and flags, each writing its
results file under benchmarks/ (the tables of docs/benchmarks.md quote them):

* bench_derive.py      -> results_derive.json       every stage (derive ... compile) and peak memory per built-in
* bench_parameterize.py -> results_parameterize.json  base parameters, regressor operations
* bench_step.py        -> results_step.json         ns per step and per control call, CasADi law
* bench_parts.py       -> results_parts.json        ns per tree regressor and plant (M, b), CasADi of each
* bench_baselines.py   -> results_baselines.json    Pinocchio rnea / regressor, a Python step on Pinocchio,
                                                     NumPy step, ratios
* hand_sweep.py        -> results_hand_sweep.json   stiff walls against the hand's mass, with and without
                                                     hand-inertia compensation, every task-space built-in
* scaling.py           -> results_scaling.json      n = 1 .. 8 planar and spatial chains (+ scaling.png)
* cortex_m4.py         -> results_cortex_m4.json    code size and stack on a Cortex-M4F (skips without
                                                     the arm-none-eabi toolchain)

and prints a summary with the ratios against each baseline.  ``--quick`` runs the scaling study
to n = 5 only.  The machine has two shared cores: run nothing else meanwhile, and expect 10-30 %
run-to-run noise.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def run(script: str, *args: str) -> None:
    t0 = time.perf_counter()
    print(f"\n=== {script} {' '.join(args)}", flush=True)
    subprocess.run([sys.executable, os.path.join(HERE, script), *args], check=True)
    print(f"=== {script}: {time.perf_counter() - t0:.0f} s", flush=True)


def load(name: str):
    path = os.path.join(HERE, name)
    return json.load(open(path)) if os.path.exists(path) else None


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    j = lambda name: ["--json", os.path.join(HERE, name)]  # noqa: E731
    run("bench_derive.py", *j("results_derive.json"))
    run("bench_parameterize.py", *j("results_parameterize.json"))
    run("bench_step.py", *j("results_step.json"))
    run("bench_parts.py", *j("results_parts.json"))
    run("bench_baselines.py", *j("results_baselines.json"))
    run("hand_sweep.py", "--jobs", "0", *j("results_hand_sweep.json"))
    run("scaling.py", "--n-max", "5" if args.quick else "8", *j("results_scaling.json"),
        "--png", os.path.join(HERE, "scaling.png"))
    run("cortex_m4.py", "--install", *j("results_cortex_m4.json"))
    step, base, scal = load("results_step.json"), load("results_baselines.json"), load("results_scaling.json")
    parts = (load("results_parts.json") or {}).get("rows", {})
    print(f"\n=== summary ({platform.machine()}, {platform.processor() or platform.system()}, "
          f"{os.cpu_count()} cores; ratio > 1: the generated code is faster)")
    for v, r in (step or {}).items():
        if "casadi_law_ns" in r:
            print(f"{v:24s} step {r['ns_per_step']:8.1f} ns   CasADi law / ours {r['casadi_law_ns'] / r['control_ns']:5.2f}")
    for d, r in parts.items():
        if min(r["regressor_ns"], r["plant_ns"]) < 1.0:
            continue   # below the loop's resolution
        print(f"{d:24s} regressor CasADi / ours {r['casadi_regressor_ns'] / r['regressor_ns']:5.2f}   "
              f"plant (M, b) CasADi / ours {r['casadi_plant_ns'] / r['plant_ns']:5.2f}")
    for d, r in (base or {}).items():
        print(f"{d:24s} Pinocchio rnea from Python / C step {r['pin_rnea_over_c_step']:6.1f}   "
              f"regressor {r['pin_regressor_over_c_step']:6.1f}   Python step on Pinocchio "
              f"{r.get('pin_python_step_over_c_step', float('nan')):6.1f}   NumPy step {r['numpy_step_over_c_step']:7.0f}")
    for kind, f in ((scal or {}).get("fits") or {}).items():
        print(f"{kind:8s} chains: operations ~ n^{f['ops_exponent']:.2f}, ns/step ~ n^{f['ns_exponent']:.2f}")


if __name__ == "__main__":
    main()
