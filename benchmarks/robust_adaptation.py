"""Parameter drift under quantized sensing: plain projection against the robust options.

Usage: python benchmarks/robust_adaptation.py [--duration 60] [--model lumped|full] [--json out.json]

60 s of pushing (3 N) and sliding (2 N, 0.5 Hz) along the constraint wall of the pantograph, with
20 000 counts/rev encoders, the velocity estimate (100 Hz low-pass) and a one-sample delay, for a
hand with and without mass behind the force sensor.  Reported per adaptation setting: the fraction
of the time after the first 5 s that some parameter sits on a bound, the largest drift of an
estimate between 10 s (or mid-run for runs under 20 s) and the end (fraction of its range per minute), parameters on a bound at the
end, chatter, stability and steady penetration of the contact (hapticgen.sim.experiments.metrics).
The generated defaults (dead zone 0.03 m/s, sigma 1/s) were chosen from this table; every setting but the
last runs eq. (19)'s step in contact too (``adapt_contact`` 1; its default 0.1 was chosen by
``contact_adaptation.py``).
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from hapticgen.sim import experiments as ex
from hapticgen.sim.simulate import Hand

OFF = {"adapt_deadzone": 0.0, "adapt_sigma": 0.0, "adapt_e": 0.0, "adapt_contact": 1.0}
SETTINGS = {
    "projection only": OFF,
    "dead zone 0.01 m/s": {**OFF, "adapt_deadzone": 0.01},
    "dead zone 0.03 m/s": {**OFF, "adapt_deadzone": 0.03},
    "dead zone 0.1 m/s": {**OFF, "adapt_deadzone": 0.1},
    "sigma 1 /s": {**OFF, "adapt_sigma": 1.0},
    "sigma 10 /s": {**OFF, "adapt_sigma": 10.0},
    "e-mod 100 /m": {**OFF, "adapt_e": 100.0},
    "dead zone 0.03 + sigma 1": {"adapt_contact": 1.0},
    "the above + adapt_contact 0.1 (default)": {},
}
HANDS = {"no hand mass": Hand((0.0, 0.0), (2.0, 2.0), (0.0, 100.0)),
         "hand 0.1 kg": Hand((0.1, 0.1), (2.0, 2.0), (0.0, 100.0))}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--model", default="lumped")
    ap.add_argument("--json")
    args = ap.parse_args()
    sim = ex.simulator("pantograph", "admittance", args.model)
    c = sim.controller
    rows = {}
    print(f"{'hand':14s} {'adaptation':40s} {'time at bound':>13s} {'drift/min':>9s} {'at end':>6s} "
          f"{'chatter':>8s} {'stable':>6s} {'pen. mm':>8s}")
    for hname, hand in HANDS.items():
        for sname, over in SETTINGS.items():
            res, m = ex.run("sliding", sim, overrides=over, hand=hand, duration=args.duration)
            lo = c.get(c.params, "theta_min")
            hi = c.get(c.params, "theta_max")
            at = ex.at_bounds(res.theta_hat, lo, hi)[res.t >= 5.0]
            i10 = min(int(np.searchsorted(res.t, 10.0)), len(res.t) // 2)   # drift from 10 s (or mid-run)
            drift = float(np.max(np.abs(res.theta_hat[-1] - res.theta_hat[i10]) / (hi - lo))
                          / (res.t[-1] - res.t[i10]) * 60.0)
            frac = float(at.any(axis=1).mean())
            rows[f"{hname} / {sname}"] = {**m, "time_at_bound": frac, "drift_per_minute": drift}
            print(f"{hname:14s} {sname:40s} {frac:13.3f} {drift:9.3f} {m['theta_at_bounds']:6d} {m['chatter']:8.3f} "
                  f"{str(m['stable']):>6s} {1e3 * m['penetration_steady']:8.3f}", flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
