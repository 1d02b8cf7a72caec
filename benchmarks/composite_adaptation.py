"""Composite adaptation (``adapt_composite``): does a prediction-error term hold more walls, and what does it cost?

Usage: python benchmarks/composite_adaptation.py [--json results_composite_adaptation.json] [--jobs N]
                                                [--devices pantograph,planar2r,...] [--random-arms]
                                                [--kappas 0,0.3,1,3] [--bandwidth 125]

For each built-in task-space device and model (full, lumped) and each weight kappa of the prediction term
(``adapt_composite``; 0: off, the tracking gradient alone), the generated admittance controller with its other
defaults pushes into walls of 10 000 and 16 000 N/m (300 N s/m) met at 8 configurations spread over the declared
workspace, with the lightest and the heaviest declared hand (0.05 and 0.5 kg, 2 N s/m), default sensing: a point
passes when the run is stable, never saturates and its steady penetration is within 10 % of f / k (the criterion of
``hand_sweep.passes``, the grid of ``contact_adaptation.py``).  Also, per setting: the perceived free-motion mass
with a 0.1 kg hand (``free`` scenario, m_tool 0.35 kg), the physical estimates' drift over a 4 s hold at the
workspace centre (the largest ``|theta_hat - theta0|`` of the device's parameters relative to their box: the
estimates' bias under the noise), and the
paper's loop (``control.gains.paper_overrides``) with a 0.3 kg hand at the centre, where it buzzes.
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

import numpy as np
from hand_sweep import passes  # the sweep's criterion (benchmarks/ is on the path of a script)

from hapticgen.control.gains import paper_overrides
from hapticgen.control.options import options_for
from hapticgen.pipeline import derive
from hapticgen.sim import experiments as ex
from hapticgen.sim.certificate import workspace_points
from hapticgen.sim.executor import SimSpec, run_cases
from hapticgen.sim.simulate import Hand

HERE = os.path.dirname(os.path.abspath(__file__))
HANDS = (0.05, 0.5)
WALLS = (10000.0, 16000.0)
POINTS = 8


def _drift(sim, over: dict) -> float:
    """The device estimates' (not the hand's, not f_h*) largest excursion from theta0 over the 4 s wall push (0.1 kg
    hand), relative to their box."""
    c = sim.controller
    nx = sim.ctx["nx"]
    res, _ = ex.run("wall", sim, overrides=over, hand=Hand((0.1,) * nx, (2.0,) * nx, (0.0,) * nx))
    robust = np.array([k != "exogenous" and not k.startswith("hand_") for k in sim.ctx["theta_kinds"]])   # device
    th0, lo, hi = (np.array(getattr(c.params, n)[:]) for n in ("theta0", "theta_min", "theta_max"))
    span = np.maximum(hi - lo, 1e-12)
    return float(np.max(np.abs(res.theta_hat[:, robust] - th0[robust]) / span[robust]))


def row(case: tuple) -> dict:
    """One device, model and kappa: the pass grid, the perceived mass, the drift, the paper loop's buzz."""
    device, model, kappa, bandwidth = case
    t0 = time.perf_counter()
    # generated with the composite term (only where adapt_composite > 0 at generation), the rest the defaults
    options = options_for("admittance", adapt_composite=kappa, composite_bandwidth=bandwidth)
    sim = ex.simulator_for(SimSpec(device, "admittance", model, (("options", options),)))
    c = sim.controller
    c.default_params()
    over = {}
    pts = workspace_points(derive(device), POINTS)
    grid = [passes(sim, "wall", mh, k, 300.0, over, q) for q in pts for mh in HANDS for k in WALLS]
    nx = sim.ctx["nx"]
    _, free = ex.run("free", sim, overrides=over, hand=Hand((0.1,) * nx, (2.0,) * nx, (100.0,) * nx))
    paper = {**paper_overrides(sim.ctx["theta_kinds"], list(c.params.Gamma), nx), **over}
    return {"device": device, "model": model, "adapt_composite": kappa, "composite_bandwidth": bandwidth,
            "passed": sum(grid), "of": len(grid), "perceived_mass": float(free["perceived_mass"]),
            "drift": _drift(sim, over),
            "paper_loop_0.3kg_passes": [passes(sim, "wall", 0.3, k, 300.0, paper) for k in WALLS],
            "seconds": time.perf_counter() - t0}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", default=os.path.join(HERE, "results_composite_adaptation.json"))
    ap.add_argument("--devices", default="pantograph,planar2r,phantom3,hapkit")
    ap.add_argument("--random-arms", action="store_true", help="the random arms of tests/test_random_arms.py")
    ap.add_argument("--kappas", default="0,0.3,1,3")
    ap.add_argument("--bandwidth", type=float, default=125.0)
    ap.add_argument("--models", default="full,lumped")
    ap.add_argument("--jobs", type=int, default=1, help="local worker processes (0: one per core)")
    args = ap.parse_args()
    devices = args.devices.split(",")
    tmp = tempfile.TemporaryDirectory()
    if args.random_arms:
        sys.path.insert(0, os.path.join(HERE, "..", "tests"))
        from arms import random_arms  # the tests' generator (plain URDF text, no hapticgen)
        devices = [str(p) for p in random_arms(pathlib.Path(tmp.name))]
    cases = [(d, m, float(k), args.bandwidth) for d in devices for m in args.models.split(",")
             for k in args.kappas.split(",")]
    rows = run_cases(row, cases, jobs=args.jobs or None)
    for r in rows:
        r["device"] = os.path.basename(r["device"])
        print(f"{r['device']:11s} {r['model']:6s} kappa {r['adapt_composite']:<4g} {r['passed']:3d} / {r['of']}  "
              f"perceived {r['perceived_mass']:.3f} kg  drift {r['drift']:.3f}  paper loop, 0.3 kg: "
              f"{r['paper_loop_0.3kg_passes']}  ({r['seconds']:.0f} s)")
    with open(args.json, "w") as fh:
        json.dump({"points": POINTS, "hands": HANDS, "walls": WALLS,
                   "rows": [{k: v for k, v in r.items() if k != "seconds"} for r in rows]}, fh, indent=1)


if __name__ == "__main__":
    main()
