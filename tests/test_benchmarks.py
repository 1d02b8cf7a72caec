"""The benchmark scripts still run (smoke test on the smallest device; no timing is asserted)."""

import os
import sys

import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))


def test_bench_step_runs_without_faults():
    import bench_step

    r = bench_step.time_step("hapkit_admittance", repeats=1, n=2000)
    assert r["faults"] == 0 and r["ns_per_step"] > 0


@pytest.mark.parametrize("variant", ["hapkit_admittance", "pantograph_admittance"])
def test_casadi_baseline_computes_the_same_law(variant):
    """The CasADi baseline is only a baseline if it computes what the generated step computes."""
    pytest.importorskip("casadi")
    import bench_step

    r = bench_step.casadi_law_ns(variant, repeats=1, n=2000)
    assert r["control_faults"] == 0 and r["casadi_law_nodes"] > 0
    # closed chain: CasADi has a fixed number of Newton updates, hapticgen iterates to 1e-14
    assert r["casadi_max_rel_diff"] < (1e-12 if r["casadi_newton_updates"] == 0 else 1e-5)


def test_bench_parameterize_recursive_count(derived):
    import bench_parameterize

    import hapticgen

    dyn = derived("planar2r")
    par = hapticgen.parameterize(dyn, space="joint", hand=False, model="device")
    assert bench_parameterize.recursive_ops(dyn, par, False) > bench_parameterize.recursive_ops(dyn, par, True) > 0
