"""Sweeps through one executor: serial, a local process pool and Dask distributed give the same results."""

import numpy as np
import pytest

from hapticgen.sim import analysis as an
from hapticgen.sim import experiments as ex
from hapticgen.sim.executor import SimSpec, run_cases
from hapticgen.sim.simulate import Sensors


def _square(x):
    return x * x


def test_run_cases_keeps_the_order_serially_and_on_a_pool():
    cases = list(range(7))
    assert run_cases(_square, cases) == run_cases(_square, cases, jobs=2) == [c * c for c in cases]


def test_the_simulator_spec_rebuilds_the_same_controller():
    sim = ex.simulator("pantograph", "coupler", "full")
    assert sim.spec == SimSpec("pantograph", "coupler", "full", ())
    again = ex.simulator_for(sim.spec)
    assert again is ex.simulator_for(sim.spec)          # built once per process
    assert again.ctx["fingerprint"] == sim.ctx["fingerprint"]


def test_a_parallel_zwidth_map_equals_the_serial_one():
    sim = ex.simulator("pantograph", "coupler", "full")
    ks, bs = np.geomspace(2000.0, 60000.0, 3), np.linspace(0.0, 60.0, 3)
    kw = {"scenario": "coupler", "sensors": Sensors(counts_per_rev=0, delay=1)}
    serial, loops = an.zwidth_map(sim, ks, bs, **kw)
    parallel, none = an.zwidth_map(sim, ks, bs, jobs=2, **kw)
    assert np.array_equal(serial, parallel) and all(L is None for L in none)
    assert (serial < 1).any() and (serial >= 1).any()   # the grid crosses the boundary: the test can fail


@pytest.mark.slow   # a Dask cluster: about 25 s
def test_zwidth_on_a_two_worker_dask_cluster_writes_the_serial_csv(tmp_path):
    distributed = pytest.importorskip("distributed")
    from hapticgen.cli import main

    args = ["zwidth", "pantograph", "--n", "3", "--k-min", "2000", "--k-max", "60000"]
    assert main(args + ["-o", str(tmp_path / "serial")]) == 0
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        assert main(args + ["-o", str(tmp_path / "dask"), "--scheduler", cl.scheduler_address]) == 0
    name = "zwidth_pantograph_coupler.csv"
    serial = (tmp_path / "serial" / name).read_text()
    assert serial == (tmp_path / "dask" / name).read_text()
    data = np.loadtxt(tmp_path / "serial" / name, delimiter=",", skiprows=1)
    assert set(data[:, 3]) == {0.0, 1.0}                 # stable and unstable points both present
