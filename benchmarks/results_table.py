"""The results table of docs/simulation.md: per controller, the largest stable wall stiffness, the penetration at
10 000 N/m and the perceived free-motion mass, in the default pantograph setup.

Usage: python benchmarks/results_table.py [--json benchmarks/results_table.json]

Default setup: 20 000 counts/rev encoders, velocity estimate (100 Hz), one-sample delay, rigid
plant, hand 0.1 kg / 2 N s/m behind the force sensor, 5 N ramp-and-hold push from 0.02 m before the
wall, Table 1's gains; stability as documented in hapticgen.sim.experiments.  Largest stiffness by
bisection in log k over [500, 200 000] N/m at each controller's wall damping.
"""

from __future__ import annotations

import argparse
import json

from hapticgen.sim import experiments as ex

ROWS = [  # label, controller, model, wall damping, wall scenario, free-motion scenario
    ("coupler (b = 40 N s/m)", "coupler", "full", 40.0, "coupler", None),
    ("adaptive + admittance VE, lumped model (b = 300)", "admittance", "lumped", 300.0, "wall", "free"),
    ("adaptive + admittance VE, full model (b = 300)", "admittance", "full", 300.0, "wall", "free"),
    ("adaptive + impedance VE, lumped model (b = 20)", "impedance", "lumped", 20.0, "impedance", "impedance_free"),
    ("adaptive + impedance VE, full model (b = 20)", "impedance", "full", 20.0, "impedance", "impedance_free"),
]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json")
    args = ap.parse_args()
    out = {}
    print("| controller | largest stable k (N/m) | penetration at 10 000 N/m, steady (max) | "
          "perceived free-motion mass (design) |")
    print("|---|---|---|---|")
    for label, controller, model, b, wall, free in ROWS:
        sim = ex.simulator("pantograph", controller, model)
        k = ex.largest_stable_stiffness(sim, b, iterations=8, scenario=wall)
        _, m = ex.run(wall, sim, overrides={"k_wall": 10000.0, "b_wall": b})
        pen = (f"{1e3 * m['penetration_steady']:.2f} mm ({1e3 * m['penetration_max']:.2f} mm)"
               + ("" if m["stable"] else ", not stable"))
        mass, design = None, {"admittance": 0.35, "impedance": 0.25}.get(controller)
        if free:
            _, mf = ex.run(free, sim)
            mass = mf["perceived_mass"]
        out[label] = {"k_max": k, "penetration_steady_10k": m["penetration_steady"],
                      "penetration_max_10k": m["penetration_max"], "stable_10k": m["stable"],
                      "perceived_mass": mass, "design_mass": design}
        ms = "device's own" if mass is None else f"{mass:.3f} kg ({design} kg)"
        ktxt = f"{k:,.0f}" + (" (top of the search)" if k >= 200000.0 else "")
        print(f"| {label} | {ktxt} | {pen} | {ms} |", flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
