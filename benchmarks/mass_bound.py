"""The rendered-mass bound (params ``mass_bound``, ``mass_tol``) against the element-wise box alone.

Usage: python benchmarks/mass_bound.py [--json results_mass_bound.json] [--jobs N] [--devices pantograph,...]
                                      [--random-arms] [--tols off,0.25,0.1]

For each built-in task-space device (full model: the lumped model's diagonal masses are bounded per axis by
their box already) and each setting (``off``: the element-wise box only, the default; a number: ``mass_bound``
1 with that ``mass_tol``), three measurements with the default sensing and the plant integrated separately:

- the generated defaults: walls of 10 000 and 16 000 N/m (300 N s/m) met at 8 configurations spread over the
  declared workspace, hands of 0.05 and 0.5 kg (2 N s/m); the criterion of ``hand_sweep.passes`` (stable, never
  saturated, steady penetration within 10 % of f / k);
- the paper's loop (``control.gains.paper_overrides``: no hand-inertia compensation, Table 1's gains, eq. 19 in
  contact) at the workspace centre, hands 0.05 to 0.5 kg, both walls: does the bound alone stop its buzz?
- transparency: the free-motion perceived mass with 0.1 and 0.5 kg hands (m_tool = 0.35 kg).

``--random-arms``: the five random 2R/3R arms of ``tests/test_random_arms.py`` in place of the built-ins.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import tempfile
import time

from hand_sweep import HANDS, WALLS, passes, perceived  # the sweep's criterion (benchmarks/ is on the path)

from hapticgen.control.gains import paper_overrides
from hapticgen.pipeline import derive
from hapticgen.sim import experiments as ex
from hapticgen.sim.certificate import workspace_points
from hapticgen.sim.executor import SimSpec, run_cases

HERE = os.path.dirname(os.path.abspath(__file__))
POINTS = 8
GRID_HANDS = (0.05, 0.5)


def _setting(tol: str) -> dict:
    return {} if tol == "off" else {"mass_bound": 1, "mass_tol": float(tol)}


def row(case: tuple) -> dict:
    """One device and setting: the defaults' workspace grid, the paper loop's hand sweep, the perceived masses."""
    device, tol = case
    t0 = time.perf_counter()
    sim = ex.simulator_for(SimSpec(device, "admittance", "full", ()))
    c = sim.controller
    c.default_params()
    over = _setting(tol)
    pts = workspace_points(derive(device), POINTS)
    grid = [passes(sim, "wall", mh, k, 300.0, over, q) for q in pts for mh in GRID_HANDS for k in WALLS]
    paper = {**paper_overrides(sim.ctx["theta_kinds"], list(c.params.Gamma), sim.ctx["nx"]), **over}
    paper_grid = {str(mh): [passes(sim, "wall", mh, k, 300.0, paper) for k in WALLS] for mh in HANDS}
    return {"device": device, "mass_tol": tol, "passed": sum(grid), "of": len(grid),
            "paper_loop": paper_grid, "paper_loop_passed": sum(sum(v) for v in paper_grid.values()),
            "paper_loop_of": 2 * len(HANDS),
            "perceived_mass_0.1": perceived(sim, "free", 0.1, over),
            "perceived_mass_0.5": perceived(sim, "free", 0.5, over), "seconds": time.perf_counter() - t0}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", default=os.path.join(HERE, "results_mass_bound.json"))
    ap.add_argument("--devices", default="pantograph,planar2r,phantom3,hapkit")
    ap.add_argument("--random-arms", action="store_true", help="the random arms of tests/test_random_arms.py")
    ap.add_argument("--tols", default="off,0.25,0.1")
    ap.add_argument("--jobs", type=int, default=1, help="local worker processes (0: one per core)")
    args = ap.parse_args()
    devices = args.devices.split(",")
    tmp = tempfile.TemporaryDirectory()
    if args.random_arms:
        sys.path.insert(0, os.path.join(HERE, "..", "tests"))
        from arms import random_arms  # the tests' generator (plain URDF text, no hapticgen)
        devices = [str(p) for p in random_arms(pathlib.Path(tmp.name))]
    rows = run_cases(row, [(d, t) for d in devices for t in args.tols.split(",")], jobs=args.jobs or None)
    for r in rows:
        r["device"] = os.path.basename(r["device"])
        print(f"{r['device']:11s} mass_tol {r['mass_tol']:>4s}  defaults {r['passed']:2d} / {r['of']}  paper loop "
              f"{r['paper_loop_passed']:2d} / {r['paper_loop_of']}  perceived {r['perceived_mass_0.1']:.3f} / "
              f"{r['perceived_mass_0.5']:.3f} kg  ({r['seconds']:.0f} s)")
    with open(args.json, "w") as fh:
        json.dump({"points": POINTS, "grid_hands": GRID_HANDS, "hands": HANDS, "walls": WALLS,
                   "rows": [{k: v for k, v in r.items() if k != "seconds"} for r in rows]}, fh, indent=1)


if __name__ == "__main__":
    main()
