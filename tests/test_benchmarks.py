"""The benchmark scripts still run (smoke test on the smallest device; no timing is asserted)."""

import os
import sys

import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))


def test_bench_step_runs_without_faults():
    import bench_step

    r = bench_step.time_step("hapkit_admittance", repeats=1, n=2000)
    assert r["faults"] == 0 and r["ns_per_step"] > 0


def test_bench_step_casadi_baseline_runs():
    pytest.importorskip("casadi")
    import bench_step

    r = bench_step.casadi_regressor_ns("hapkit", repeats=1, n=2000)
    assert r["casadi_ops"] > 0 and r["casadi_regressor_ns"] > 0


def test_bench_parameterize_recursive_count(derived):
    import bench_parameterize

    import hapticgen

    dyn = derived("planar2r")
    par = hapticgen.parameterize(dyn, space="joint", hand=False, model="device")
    assert bench_parameterize.recursive_ops(dyn, par, False) > bench_parameterize.recursive_ops(dyn, par, True) > 0
