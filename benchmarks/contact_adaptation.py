"""An adaptation gain that drops in contact (``adapt_contact``): does it hold more walls across the workspace?

Usage: python benchmarks/contact_adaptation.py [--json results_contact_adaptation.json] [--jobs N]
                                              [--devices pantograph,planar2r,...] [--random-arms]
                                              [--scales 1,0.3,0.1,0.03,0]

For each built-in task-space device and model (full, lumped) and each value of ``adapt_contact`` (the scale of
the physical parameters' adaptation step while the VE's environment force is nonzero; 1: off, 0: frozen in
contact), the generated admittance controller with its defaults pushes into walls of 10 000 and 16 000 N/m
(300 N s/m) met at 8 configurations spread over the declared workspace (``certificate.workspace_points``), with
the lightest and the heaviest declared hand (0.05 and 0.5 kg, 2 N s/m), default sensing: a point passes when
the run is stable, never saturates and its steady penetration is within 10 % of f / k (the criterion of
``hand_sweep.passes``).  The plant is integrated separately (RK4).  ``--random-arms``: the five random 2R/3R arms of
``tests/test_random_arms.py`` (``tests/arms.py``, seed 15) in place of the built-ins.  Also each setting on the paper's loop
(``control.gains.paper_overrides``) with a 0.3 kg hand at the workspace centre, where it buzzes.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import tempfile
import time

from hand_sweep import passes  # the sweep's criterion (benchmarks/ is on the path of a script)

from hapticgen.control.gains import paper_overrides
from hapticgen.pipeline import derive
from hapticgen.sim import experiments as ex
from hapticgen.sim.certificate import workspace_points
from hapticgen.sim.executor import SimSpec, run_cases

HERE = os.path.dirname(os.path.abspath(__file__))
HANDS = (0.05, 0.5)
WALLS = (10000.0, 16000.0)
POINTS = 8


def row(case: tuple) -> dict:
    """One device, model and adapt_contact: passes over points x hands x walls, and the paper loop's buzz."""
    device, model, scale = case
    t0 = time.perf_counter()
    sim = ex.simulator_for(SimSpec(device, "admittance", model, ()))
    c = sim.controller
    c.default_params()
    over = {"adapt_contact": scale}
    pts = workspace_points(derive(device), POINTS)
    grid = [passes(sim, "wall", mh, k, 300.0, over, q) for q in pts for mh in HANDS for k in WALLS]
    paper = {**paper_overrides(sim.ctx["theta_kinds"], list(c.params.Gamma), sim.ctx["nx"]), **over}
    return {"device": device, "model": model, "adapt_contact": scale, "passed": sum(grid), "of": len(grid),
            "paper_loop_0.3kg_passes": [passes(sim, "wall", 0.3, k, 300.0, paper) for k in WALLS],
            "seconds": time.perf_counter() - t0}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", default=os.path.join(HERE, "results_contact_adaptation.json"))
    ap.add_argument("--devices", default="pantograph,planar2r,phantom3,hapkit")
    ap.add_argument("--random-arms", action="store_true", help="the random arms of tests/test_random_arms.py")
    ap.add_argument("--scales", default="1,0.3,0.1,0.03,0")
    ap.add_argument("--jobs", type=int, default=1, help="local worker processes (0: one per core)")
    args = ap.parse_args()
    devices = args.devices.split(",")
    tmp = tempfile.TemporaryDirectory()
    if args.random_arms:
        sys.path.insert(0, os.path.join(HERE, "..", "tests"))
        from arms import random_arms  # the tests' generator (plain URDF text, no hapticgen)
        devices = [str(p) for p in random_arms(pathlib.Path(tmp.name))]
    cases = [(d, m, float(s)) for d in devices for m in ("full", "lumped") for s in args.scales.split(",")]
    rows = run_cases(row, cases, jobs=args.jobs or None)
    for r in rows:
        r["device"] = os.path.basename(r["device"])
    for r in rows:
        print(f"{r['device']:11s} {r['model']:6s} adapt_contact {r['adapt_contact']:<4g} {r['passed']:3d} / "
              f"{r['of']}  paper loop, 0.3 kg: {r['paper_loop_0.3kg_passes']}  ({r['seconds']:.0f} s)")
    with open(args.json, "w") as fh:
        json.dump({"points": POINTS, "hands": HANDS, "walls": WALLS,
                   "rows": [{k: v for k, v in r.items() if k != "seconds"} for r in rows]}, fh, indent=1)


if __name__ == "__main__":
    main()
