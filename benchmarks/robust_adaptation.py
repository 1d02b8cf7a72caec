"""Parameter drift under quantized sensing: plain projection against the robust options.

Usage: python benchmarks/robust_adaptation.py [--duration 60] [--model full|lumped] [--json out.json]

60 s of pushing (3 N) and sliding (2 N, 0.5 Hz) along the constraint wall of the pantograph, with
20 000 counts/rev encoders, the velocity estimate (100 Hz low-pass) and a one-sample delay, for a
hand with and without mass behind the force sensor.  Reported per adaptation setting: parameters
on a bound at the end, the largest excursion of theta_hat from theta0 (fraction of its range),
chatter and stability of the contact (hapticgen.experiments.metrics).
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from hapticgen import experiments as ex
from hapticgen.simulate import Hand

SETTINGS = {
    "projection only": {},
    "dead zone 0.01 m/s": {"adapt_deadzone": 0.01},
    "dead zone 0.03 m/s": {"adapt_deadzone": 0.03},
    "sigma 0.05": {"adapt_sigma": 0.05},
    "e-mod 1 s/m": {"adapt_e": 1.0},
    "dead zone 0.01 + sigma 0.05": {"adapt_deadzone": 0.01, "adapt_sigma": 0.05},
}
HANDS = {"no hand mass": Hand((0.0, 0.0), (2.0, 2.0), (0.0, 100.0)),
         "hand 0.1 kg": Hand((0.1, 0.1), (2.0, 2.0), (0.0, 100.0))}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--model", default="full")
    ap.add_argument("--json")
    args = ap.parse_args()
    sim = ex.simulator("pantograph", "admittance", args.model)
    c = sim.controller
    rows = {}
    print(f"{'hand':14s} {'adaptation':28s} {'at bounds':>9s} {'max |dtheta|':>12s} {'chatter':>8s} {'stable':>6s} "
          f"{'pen. steady mm':>14s}")
    for hname, hand in HANDS.items():
        for sname, over in SETTINGS.items():
            res, m = ex.run("sliding", sim, overrides=over, hand=hand, duration=args.duration)
            lo = c.get(c.params, "theta_min")
            hi = c.get(c.params, "theta_max")
            th0 = c.get(c.params, "theta0")
            dmax = float(np.max(np.abs(res.theta_hat - th0) / np.maximum(hi - lo, 1e-300)))
            rows[f"{hname} / {sname}"] = {**m, "max_theta_excursion": dmax}
            print(f"{hname:14s} {sname:28s} {m['theta_at_bounds']:9d} {dmax:12.3f} {m['chatter']:8.3f} "
                  f"{str(m['stable']):>6s} {1e3 * m['penetration_steady']:14.3f}", flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
