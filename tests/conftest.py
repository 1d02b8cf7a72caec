import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))


@pytest.fixture(scope="session", autouse=True)
def _isolated_cache(tmp_path_factory):
    """Every test session derives into its own cache directory."""
    os.environ["HAPTICGEN_CACHE_DIR"] = str(tmp_path_factory.mktemp("hapticgen-cache"))
    yield


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


# Session-wide memos: each fixture returns a getter that derives, compiles or builds an object on its
# first request and hands the same object back afterwards (derivation and compilation are the slow parts).


@pytest.fixture(scope="session")
def derived():
    """Derive a built-in device once per session: derived(name) -> Dynamics."""
    import hapticgen

    memo = {}

    def get(name):
        if name not in memo:
            memo[name] = hapticgen.derive(name)
        return memo[name]

    return get


@pytest.fixture(scope="session")
def joint_numeric():
    """joint_numeric(dyn) -> dyn.joint.numeric(), built once per device (building the evaluators is slow)."""
    memo = {}

    def get(dyn):
        key = dyn.device.fingerprint()
        if key not in memo:
            memo[key] = dyn.joint.numeric()
        return memo[key]

    return get


@pytest.fixture(scope="session")
def built(derived):
    """built(device, controller, model, scalar, closed_form, options) -> (Controller, Parameterization).

    Generated and compiled once per session; every call returns the controller with its default
    parameters and a freshly initialized state.  ``options``: a ControllerOptions (frozen, hashable) to
    generate with, None for the controller's defaults.
    """
    from hapticgen.build import build
    from hapticgen.pipeline import generate

    memo = {}

    def get(device, controller="admittance", model="full", scalar="double", closed_form=True, options=None):
        key = (device, controller, model, scalar, closed_form, options)
        if key not in memo:
            files, ctx, par = generate(derived(device), controller=controller, model=model, scalar=scalar,
                                       closed_form=closed_form, options=options)
            memo[key] = (build(files, ctx), par)
        c, par = memo[key]
        c.default_params()
        c.init()
        return c, par

    return get


@pytest.fixture(scope="session")
def simulator(derived):
    """simulator(device, controller, model) -> (Simulator, Parameterization).

    Generated and compiled once per session; every call returns the simulator with the controller's
    default parameters and a freshly initialized state.
    """
    from hapticgen.pipeline import generate
    from hapticgen.sim.simulate import Simulator

    memo = {}

    def get(device, controller="admittance", model="full"):
        key = (device, controller, model)
        if key not in memo:
            files, ctx, par = generate(derived(device), controller=controller, model=model)
            memo[key] = (Simulator(files, ctx), par)
        sim, par = memo[key]
        c = sim.controller
        c.default_params()
        c.init()
        return sim, par

    return get


@pytest.fixture
def numeric(joint_numeric):
    """numeric(par) -> the device's JointNumeric (one per session, see conftest)."""
    return lambda par: joint_numeric(par.dyn)


def workspace_centre(f, par):
    """The joint configuration at the centre of the device's declared workspace (task boxes by f.ik)."""
    ws = par.dyn.device.workspace
    if ws.space == "task":
        return f.ik([(r[1] + r[2]) / 2 for r in ws.ranges])
    return np.array([(r[1] + r[2]) / 2 for r in ws.ranges])


@pytest.fixture
def centre(numeric):
    """centre(par) -> the joint configuration at the centre of the device's workspace."""
    return lambda par: workspace_centre(numeric(par), par)
