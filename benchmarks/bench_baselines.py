"""Python-side baselines a user would otherwise call per sample, against the generated C step.

Usage: python benchmarks/bench_baselines.py [--json benchmarks/results_baselines.json] [devices...]

For each serial built-in (joint space): Pinocchio's ``rnea`` and ``computeJointTorqueRegressor``
called from Python (the model built from the same device tree as tests/oracle.py), the binding
overhead alone (``rnea`` of a 1-joint model: the floor of any Pinocchio call from Python), the
NumPy reference of the whole controller step (hapticgen.control.reference.ReferenceController, the
Python oracle of the generated code), the cheapest adaptive step a Python-side controller could write
on Pinocchio (:func:`python_step_on_pinocchio`: one regressor call and the law's vector algebra in
NumPy, a floor of what such a controller pays per sample), and the generated step timed in a C loop
(benchmarks/bench_step.py) — all in one run.  Reported: microseconds per call and the ratios of
each baseline to the generated step.  timeit, best of 5 repeats of many calls.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import timeit

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..")
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "tests"))
sys.path.insert(0, HERE)


def per_call_us(fn, number: int) -> float:
    return min(timeit.repeat(fn, number=number, repeat=5)) / number * 1e6


def python_step_on_pinocchio(pin, model, data, q, qd):
    """The cheapest joint-space adaptive step a Python-side controller could write on Pinocchio (a floor).

    Per call: the reference (qd_r = -Lambda e, qdd_r = -Lambda qd), one regressor call, the torque
    Y theta - K_d s and the projected update clip(theta - T Gamma Y^T s).  Pinocchio has no Slotine-Li
    regressor Y_r(q, qd, qd_r, qdd_r); ``computeJointTorqueRegressor(q, qd, qdd_r)`` (the same cost, a
    different Coriolis term) stands in for it, and there is no task space, VE, dead zone or check,
    so a real Python-side step costs more than this.
    """
    import numpy as np

    n = model.nv
    q, qd, q_des = np.array(q), np.array(qd), np.array(q) + 0.01
    theta = np.concatenate([model.inertias[i].toDynamicParameters() for i in range(1, model.njoints)])
    lo, hi = theta - 1.0, theta + 1.0
    lam, kd, T, gam = np.full(n, 10.0), np.full(n, 5.0), 1.0 / 2048.0, np.full(theta.size, 0.1)

    def step():
        e = q - q_des
        s = qd + lam * e                      # s = qd - qd_r with qd_r = -Lambda e
        y = pin.computeJointTorqueRegressor(model, data, q, qd, -lam * qd)
        tau = y @ theta - kd * s
        np.clip(theta - T * gam * (y.T @ s), lo, hi, out=theta)
        return tau

    return step


def measure(device: str) -> dict:
    import pinocchio as pin
    from bench_step import time_step
    from oracle import pin_config, pin_model_from_device

    import hapticgen
    from hapticgen import pipeline
    from hapticgen.build import build
    from hapticgen.control.reference import ReferenceController, params_dict

    dev = hapticgen.load_device(device)
    model = pin_model_from_device(dev)
    data = model.createData()
    n = model.nv
    rng = np.random.default_rng(0)
    q = pin_config(model, rng.uniform(-1, 1, n))
    v, a = rng.normal(size=n), rng.normal(size=n)
    out = {"device": device, "n": n}
    out["pin_rnea_us"] = per_call_us(lambda: pin.rnea(model, data, q, v, a), 20000)
    out["pin_regressor_us"] = per_call_us(lambda: pin.computeJointTorqueRegressor(model, data, q, v, a), 5000)
    one = pin.Model()
    one.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "j")
    one.appendBodyToJoint(1, pin.Inertia.Random(), pin.SE3.Identity())
    d1, z = one.createData(), np.zeros(1)
    out["pin_binding_floor_us"] = per_call_us(lambda: pin.rnea(one, d1, z, z, z), 20000)
    out["pin_python_step_us"] = per_call_us(python_step_on_pinocchio(pin, model, data, q, v), 5000)
    # the NumPy reference of the same controller step
    files, ctx, par = pipeline.generate(device, "admittance")
    c = build(files, ctx)
    ref = ReferenceController(par, "admittance", params_dict(c))
    q0 = np.array(ctx["start"])
    qd0 = 0.1 * rng.normal(size=len(q0))
    fh = np.zeros(ctx["nx"])
    ref.step(q0, qd0, fh)
    out["numpy_step_us"] = per_call_us(lambda: ref.step(q0, qd0, fh), 200)
    variant = f"{device}_admittance"
    r = time_step(variant, 5, 50000 if device == "puma560" else 200000)
    out["c_step_us"] = r["ns_per_step"] * 1e-3
    for k in ("pin_rnea_us", "pin_regressor_us", "pin_binding_floor_us", "pin_python_step_us", "numpy_step_us"):
        out[k.replace("_us", "_over_c_step")] = out[k] / out["c_step_us"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json")
    ap.add_argument("devices", nargs="*", default=["planar2r", "phantom3", "puma560"])
    args = ap.parse_args()
    print(f"{'device':10s} {'n':>2s} {'C step':>8s} {'pin rnea':>9s} {'pin regr.':>9s} {'pin floor':>9s} "
          f"{'py+pin step':>11s} {'NumPy step':>10s}   ratios to the C step (rnea, regressor, floor, py+pin, NumPy)")
    rows = {}
    for d in args.devices:
        r = measure(d)
        rows[d] = r
        print(f"{d:10s} {r['n']:2d} {r['c_step_us']:7.3f}u {r['pin_rnea_us']:8.2f}u {r['pin_regressor_us']:8.2f}u "
              f"{r['pin_binding_floor_us']:8.2f}u {r['pin_python_step_us']:10.2f}u {r['numpy_step_us']:9.1f}u   "
              f"{r['pin_rnea_over_c_step']:.1f}x {r['pin_regressor_over_c_step']:.1f}x "
              f"{r['pin_binding_floor_over_c_step']:.1f}x {r['pin_python_step_over_c_step']:.1f}x "
              f"{r['numpy_step_over_c_step']:.0f}x", flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
