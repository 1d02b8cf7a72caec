"""Largest stable wall stiffness of the conventional coupler (bisection), per plant effect.

Usage: python benchmarks/coupler_stiffness.py [--json benchmarks/results_coupler.json]

Pantograph, 3 s ramp-and-hold push of 5 N, default sensing (20 000 counts/rev, velocity estimate,
one-sample delay), 0.1 kg hand; stability as documented in hapticgen.sim.experiments.  The paper saw
its hardware coupler go unstable at 4000 N/m with 40 N s/m.
"""

from __future__ import annotations

import argparse
import json

from hapticgen.sim import experiments as ex
from hapticgen.sim.simulate import PlantEffects, Sensors

EFFECTS = {
    "rigid plant, ideal sensing": (PlantEffects(), Sensors(counts_per_rev=0, exact_velocity=True, delay=0)),
    "rigid, exact velocity, 1-sample delay": (PlantEffects(), Sensors(counts_per_rev=0, exact_velocity=True, delay=1)),
    "rigid, velocity estimate, no delay": (PlantEffects(), Sensors(delay=0)),
    "rigid plant": (PlantEffects(), Sensors()),
    "amplifier 1 ms": (PlantEffects(amplifier_tau=1e-3), Sensors()),
    "amplifier 3 ms": (PlantEffects(amplifier_tau=3e-3), Sensors()),
    "amplifier 5 ms": (PlantEffects(amplifier_tau=5e-3), Sensors()),
    "amplifier 7 ms": (PlantEffects(amplifier_tau=7e-3), Sensors()),
    "handle 20 g on 20 kN/m": (PlantEffects(handle_mass=0.02, handle_stiffness=2e4, handle_damping=2.0), Sensors()),
    "handle 50 g on 5 kN/m": (PlantEffects(handle_mass=0.05, handle_stiffness=5e3, handle_damping=1.0), Sensors()),
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json")
    args = ap.parse_args()
    sim = ex.simulator("pantograph", "coupler")
    rows = {}
    print(f"{'plant':38s} {'k_max, b = 0':>13s} {'b = 10':>9s} {'b = 40 N s/m':>13s}")
    for name, (eff, sens) in EFFECTS.items():
        ks = [ex.largest_stable_stiffness(sim, b, effects=eff, sensors=sens, iterations=8) for b in (0.0, 10.0, 40.0)]
        rows[name] = dict(zip(("b=0", "b=10", "b=40"), ks))
        print(f"{name:38s} {ks[0]:13.0f} {ks[1]:9.0f} {ks[2]:13.0f}", flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
