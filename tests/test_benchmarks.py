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
    # the pantograph's loop is solved in closed form by both (same printed expressions)
    assert r["casadi_max_rel_diff"] < 1e-12


@pytest.mark.parametrize("device", ["planar2r", "pantograph"])
def test_casadi_parts_compute_the_same_functions(device):
    """bench_parts' CasADi regressor and plant agree with the generated C functions they are timed against."""
    pytest.importorskip("casadi")
    import bench_parts

    r = bench_parts.measure(device, repeats=1, n=2000)
    assert r["regressor_max_rel_diff"] < 1e-12 and r["plant_max_rel_diff"] < 1e-12
    assert r["casadi_regressor_nodes"] > 0 and r["casadi_plant_nodes"] > 0


def test_bench_parameterize_recursive_count(derived):
    import bench_parameterize

    import hapticgen

    dyn = derived("planar2r")
    par = hapticgen.parameterize(dyn, space="joint", hand=False, model="device")
    assert bench_parameterize.recursive_ops(dyn, par, False) > bench_parameterize.recursive_ops(dyn, par, True) > 0


@pytest.mark.parametrize("spatial", [False, True])
def test_scaling_chains_are_valid_devices(tmp_path, spatial):
    """The scaling study's random URDF chains load, validate and derive (3 joints)."""
    import scaling

    import hapticgen

    path = tmp_path / "chain.urdf"
    path.write_text(scaling.chain_urdf(3, spatial))
    dyn = hapticgen.derive(hapticgen.load_device(str(path)))
    assert dyn.n == 3
    assert scaling.exponent([1, 2, 4, 8], [1, 4, 16, 64]) == pytest.approx(2.0)


def test_cortex_m4_stack_from_the_call_graph(tmp_path):
    """The deepest path of static frames through GCC's -fcallgraph-info output; and, where the
    arm-none-eabi toolchain is installed, the hapkit step cross-compiles."""
    import shutil

    import cortex_m4

    ci = tmp_path / "a.ci"
    ci.write_text('graph: { title: "a.c"\n'
                  'node: { title: "a.c:dev_step" label: "dev_step\\na.c:1:1\\n40 bytes (static)" }\n'
                  'node: { title: "a.c:law" label: "law\\na.c:2:1\\n100 bytes (static)" }\n'
                  'node: { title: "a.c:kin" label: "kin\\na.c:3:1\\n30 bytes (static)" }\n'
                  'node: { title: "sinf" label: "sinf\\n<built-in>" }\n'
                  'edge: { sourcename: "a.c:dev_step" targetname: "a.c:law" }\n'
                  'edge: { sourcename: "a.c:dev_step" targetname: "a.c:kin" }\n'
                  'edge: { sourcename: "a.c:kin" targetname: "sinf" }\n}\n')
    assert cortex_m4.worst_stack([str(ci)], "dev_step") == 140
    if shutil.which(cortex_m4.GCC) is None:
        pytest.skip("arm-none-eabi-gcc not installed")
    r = cortex_m4.measure("hapkit")
    assert r["text"] > 0 and r["step_stack_bytes"] > 0
    if r["qemu"] is not None:   # qemu-system-arm installed: the bare-metal harness ran every step
        assert r["qemu"]["faults"] == 0 and r["qemu"]["instructions_per_step"] > 100
