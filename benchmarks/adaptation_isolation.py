"""Which adapted parameters destabilize contact with a hand behind the force sensor.

Usage: python benchmarks/adaptation_isolation.py [--hand-mass 0.1] [--model full|lumped|both]

Case 1 wall (10 000 N/m, 300 N s/m), 5 N ramp-and-hold push, pantograph, ideal sensing (exact
velocity, no quantization, no delay) so that only the adaptation is varied: all parameters
adapted, none (theta_hat fixed at nominal), and each group alone (the others' Gamma set to 0).
"""

from __future__ import annotations

import argparse
import ctypes

import numpy as np

from hapticgen.sim import experiments as ex
from hapticgen.sim.simulate import Hand, Sensors

GROUPS = {
    "full": {"rigid + friction": ("rigid", "viscous"), "hand mass": ("hand_mass",),
             "hand damping + stiffness": ("hand_damping", "hand_stiffness"), "f_h*": ("exogenous",)},
    "lumped": {"M": ("lumped_mass",), "B": ("lumped_damping",), "f_h*": ("exogenous",)},
}


def simplified_ve_radius(hand_mass: float, m_tool=0.35, k=10000.0, b=300.0, T=1.0 / 2048.0) -> float:
    """Spectral radius of the admittance VE at the wall with the hand's inertial force in the sensor,
    the device following the tool one sample late: a_k = -(M_H a_{k-1} + b v_k + k x_k) / m_tool,
    v_{k+1} = v_k + T a_k, x_{k+1} = x_k + T v_{k+1} (semi-implicit Euler, as the generated VE)."""
    a = np.array([-k, -b, -hand_mass]) / m_tool
    A = np.zeros((3, 3))
    A[1] = np.array([0.0, 1.0, 0.0]) + T * a
    A[0] = np.array([1.0, 0.0, 0.0]) + T * A[1]
    A[2] = a
    return float(max(abs(np.linalg.eigvals(A))))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--hand-mass", type=float, default=0.1)
    ap.add_argument("--model", default="both")
    args = ap.parse_args()
    ideal = Sensors(counts_per_rev=0, exact_velocity=True, delay=0)
    hand = Hand((args.hand_mass,) * 2, (2.0, 2.0), (0.0, 0.0))
    print(f"{'model':7s} {'adapted':26s} {'saturated':>9s} {'chatter':>8s} {'osc. mm':>8s} {'stable':>6s} "
          f"{'pen. steady mm':>14s}")
    print("simplified VE loop (no adaptation), spectral radius per hand mass: "
          + ", ".join(f"{mh:.2f} kg: {simplified_ve_radius(mh):.4f}" for mh in (0.0, 0.1, 0.2, 0.25, 0.3)))
    for model in (["full", "lumped"] if args.model == "both" else [args.model]):
        sim = ex.simulator("pantograph", "admittance", model)
        c, npar, kinds = sim.controller, sim.ctx["np"], sim.ctx["theta_kinds"]
        gamma = c.get(c.params, "Gamma")
        cases = {"all": gamma, "none": np.zeros(npar)}
        for name, group in GROUPS[model].items():
            cases[name + " only"] = np.where([k in group for k in kinds], gamma, 0.0)
        for name, g in cases.items():
            _, m = ex.run("wall", sim, overrides={"Gamma": (ctypes.c_double * npar)(*g)}, hand=hand, sensors=ideal)
            print(f"{model:7s} {name:26s} {m['saturated_fraction']:9.3f} {m['chatter']:8.3f} "
                  f"{1e3 * m['oscillation']:8.3f} {str(m['stable']):>6s} {1e3 * m['penetration_steady']:14.3f}",
                  flush=True)


if __name__ == "__main__":
    main()
