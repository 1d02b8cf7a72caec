"""Stiff walls against the hand's mass: the admittance controller with and without hand-inertia compensation.

Usage: python benchmarks/hand_sweep.py [--json results_hand_sweep.json] [--controllers admittance,impedance,coupler]
                                      [--devices pantograph,planar2r,...] [--comps plain,default,0.1,0.2,...]
                                      [--hand-mass-max KG] [--jobs N]

For each built-in task-space device and model (full, lumped), the wall scenario (case 1: 5 N ramp-and-hold
push, or half the force the drives hold at the centre where that is less, as the certificate pushes; default
sensing: 20 000 counts/rev, velocity estimate, one sample of delay; the plant integrated
separately with RK4) at 10 000 and 16 000 N/m (300 N s/m), for hand masses 0.05 to 0.5 kg per axis
(2 N s/m): a point passes when the run is stable, never saturates, and its steady penetration is within
10 % of f / k.  ``plain`` is the paper's loop (the VE of eq. 12 without hand-inertia compensation,
Table 1's Lambda and f_h* gain: :func:`hapticgen.control.gains.paper_overrides`); ``default`` the generated
defaults (hapticgen/control/gains.py); a number: the defaults with that hand_comp [kg].  Also the free-motion
perceived mass (m_tool = 0.35 kg) with a 0.1 and a 0.5 kg hand.

The impedance-type controller and the coupler get the same sweep (their contact scenarios, ``impedance``
and ``coupler``, at the same walls, plus each one's own wall of the paper: 1000 N/m with 20 N s/m and
4000 N/m with 40 N s/m); the impedance VE's perceived mass is measured in ``impedance_free`` (its target
is (A C)^-1 = 0.25 kg); the coupler renders no free-motion mass.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time

from hapticgen.control.gains import paper_overrides
from hapticgen.pipeline import derive
from hapticgen.sim import experiments as ex
from hapticgen.sim.certificate import push_forces
from hapticgen.sim.executor import SimSpec, run_cases
from hapticgen.sim.simulate import Hand

HANDS = (0.05, 0.1, 0.2, 0.3, 0.5)
WALLS = (10000.0, 16000.0)
HERE = os.path.dirname(os.path.abspath(__file__))


#: The contact scenario and the free-motion scenario of each controller (the coupler renders no free-motion mass).
SCENARIOS = {"admittance": ("wall", "free"), "impedance": ("impedance", "impedance_free"), "coupler": ("coupler", None)}


def walls(controller: str) -> tuple:
    """(k, b) of the sweep: 10 000 and 16 000 N/m at 300 N s/m, and the controller's own wall of the paper."""
    own = ex.SCENARIOS[SCENARIOS[controller][0]].params
    out = tuple((k, 300.0) for k in WALLS)
    return out if own.get("k_wall", WALLS[0]) in WALLS else out + ((own["k_wall"], own["b_wall"]),)


def passes(sim, scenario: str, mh: float, k: float, b: float, overrides: dict, q_contact=None,
           push: float | None = None) -> bool:
    """The sweep's criterion at one point (``q_contact``: where the wall is met; None: the workspace centre;
    ``push``: the push [N], None: the scenario's 5 N)."""
    nx = sim.ctx["nx"]
    sc = ex.SCENARIOS[scenario]
    sc = sc if push is None else dataclasses.replace(sc, amplitude=float(push))
    try:
        _, m = ex.run(sc, sim, overrides={**overrides, "k_wall": k, "b_wall": b}, q_contact=q_contact,
                      hand=Hand((mh,) * nx, (2.0,) * nx, (0.0,) * nx))
    except (RuntimeError, ValueError):   # the plant left its assembly, or the start is outside it
        return False
    f = sc.amplitude
    return bool(m["stable"] and m["saturated_fraction"] == 0.0 and abs(m["penetration_steady"] - f / k) <= 0.1 * f / k)


def perceived(sim, scenario: str | None, mh: float, overrides: dict) -> float | None:
    if scenario is None:
        return None
    nx = sim.ctx["nx"]
    _, m = ex.run(scenario, sim, overrides=overrides, hand=Hand((mh,) * nx, (2.0,) * nx, (100.0,) * nx))
    return float(m["perceived_mass"])


def row(case: tuple) -> dict:
    """One controller, device, model and hand_comp: the pass grid over HANDS x walls and the perceived masses."""
    controller, device, model, comp, par_kwargs = case
    t0 = time.perf_counter()
    sim = ex.simulator_for(SimSpec(device, controller, model, tuple(sorted(par_kwargs.items()))))
    c = sim.controller
    c.default_params()
    if comp == "plain":
        value, over = 0.0, paper_overrides(sim.ctx["theta_kinds"], list(c.params.Gamma), sim.ctx["nx"])
    else:
        value = None if comp == "default" else float(comp)
        over = {} if value is None else {"hand_comp": [value] * sim.ctx["nx"]}
    if controller == "coupler":
        over = {}
    contact, free = SCENARIOS[controller]
    ws = walls(controller)
    # the certificate's push at the centre: 5 N, or half of what the drives hold there where that is less
    push = push_forces(sim, derive(device), [tuple(float(v) for v in sim.ctx["start"])])[0]
    grid = {str(mh): [passes(sim, contact, mh, k, b, over, push=push) for k, b in ws] for mh in HANDS}
    comp_value = (list(c.params.hand_comp) if value is None else value) if controller != "coupler" else None
    return {"controller": controller, "device": device, "model": model, "hand_comp": comp_value, "push": push,
            "walls": [list(w) for w in ws], "passes": grid, "perceived_mass_0.1": perceived(sim, free, 0.1, over),
            "perceived_mass_0.5": perceived(sim, free, 0.5, over), "seconds": time.perf_counter() - t0}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", default=os.path.join(HERE, "results_hand_sweep.json"))
    ap.add_argument("--controllers", default="admittance,impedance,coupler")
    ap.add_argument("--devices", default="pantograph,planar2r,phantom3,hapkit")
    ap.add_argument("--comps", default="plain,default", help="hand_comp values: plain (the paper's loop), default, "
                    "or kg (admittance)")
    ap.add_argument("--hand-mass-max", type=float, help="bound of the adapted hand mass (parameterize's)")
    ap.add_argument("--jobs", type=int, default=1, help="local worker processes (0: one per core)")
    ap.add_argument("--scheduler", help="a Dask distributed scheduler's address")
    args = ap.parse_args()
    joint_space = [d for d in args.devices.split(",") if derive(d).kinematics.task is None]
    if joint_space:   # as generate's certificate: no task point, no wall to push against
        ap.error(f"{', '.join(joint_space)}: joint-space devices (no task point) are not simulated against a wall")
    par_kwargs = {} if args.hand_mass_max is None else {"hand_mass_max": args.hand_mass_max}
    cases = []
    for controller in args.controllers.split(","):
        models = ("full",) if controller == "coupler" else ("full", "lumped")
        comps = ("default",) if controller == "coupler" else args.comps.split(",")
        cases += [(controller, device, model, comp, par_kwargs) for device in args.devices.split(",")
                  for model in models for comp in comps]
    rows = run_cases(row, cases, jobs=args.jobs or None, scheduler=args.scheduler)
    for (controller, device, model, comp, _), r in zip(cases, rows):
        marks = " ".join(f"{mh}:{''.join('+' if p else '-' for p in v)}" for mh, v in r["passes"].items())
        pm = "" if r["perceived_mass_0.1"] is None else (f"  m_perc {r['perceived_mass_0.1']:.3f} / "
                                                         f"{r['perceived_mass_0.5']:.3f}")
        print(f"{controller:10s} {device:11s} {model:6s} {comp:7s} {marks}{pm}  ({r['seconds']:.0f} s)")
    with open(args.json, "w") as fh:
        json.dump({"hands": HANDS, "par_kwargs": par_kwargs,
                   "rows": [{k: v for k, v in r.items() if k != "seconds"} for r in rows]}, fh, indent=1)


if __name__ == "__main__":
    main()
