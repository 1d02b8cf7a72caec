"""Random serial arms from URDF (issue 15): the generator's quick certificate against the nonlinear simulation.

Five arms (2R in a horizontal plane, 3R yaw-shoulder-elbow under gravity; ``tests/arms.py``, fixed seed),
each with the full and the lumped model: ``choose_tool_mass`` (what ``hapticgen generate`` runs) accepts
the controller, raises m_tool, or refuses it.  Where it accepts (or raises), the nonlinear simulation
(default encoders, velocity estimate, one sample of delay, the plant integrated separately) confirms the
10 000 N/m wall at the certificate's worst point and with a 0.5 kg hand at the workspace centre: stable,
no saturation, steady penetration within 10 % of f/k.  Where it refuses, the simulation must show why:
some certificate point buzzes or saturates.
"""

from __future__ import annotations

import dataclasses

import pytest
from arms import ARMS, random_arms

from hapticgen.pipeline import derive
from hapticgen.sim import experiments as ex
from hapticgen.sim.simulate import Hand
from hapticgen.sim.tool_mass import choose_tool_mass


def _holds(sim, m_tool: float, mh: float, q=None, push: float | None = None) -> bool:
    """The wall scenario's push (or ``push`` [N], a certificate point's where the drives cannot hold 5 N) held."""
    nx = sim.ctx["nx"]
    kw = {} if q is None else {"q_contact": q}
    sc = ex.SCENARIOS["wall"] if push is None else dataclasses.replace(ex.SCENARIOS["wall"], amplitude=push)
    try:
        _, m = ex.run(sc, sim, overrides={"k_wall": 10000.0, "m_tool": m_tool},
                      hand=Hand((mh,) * nx, (2.0,) * nx, (0.0,) * nx), **kw)
    except (RuntimeError, ValueError):
        return False
    f_k = sc.amplitude / 10000.0
    return bool(m["stable"] and m["saturated_fraction"] == 0.0 and abs(m["penetration_steady"] - f_k) <= 0.1 * f_k)


@pytest.fixture(scope="module")
def arms(tmp_path_factory):
    return random_arms(tmp_path_factory.mktemp("arms"))


@pytest.mark.slow
@pytest.mark.parametrize("model", ["full", "lumped"])
@pytest.mark.parametrize("index", range(len(ARMS)))
def test_the_certificate_is_confirmed_by_the_nonlinear_simulation(arms, index, model):
    path = str(arms[index])
    dyn = derive(path)
    choice = choose_tool_mass(dyn, dyn, "admittance", model)
    sim = ex.simulator(path, "admittance", model)
    cert = choice.certificate
    if choice.chosen is not None:
        worst = cert.worst
        assert _holds(sim, choice.chosen, worst.hand_mass, worst.q, worst.push), (choice.format(), worst)
        assert _holds(sim, choice.chosen, 0.5), choice.format()
    else:   # a refusal must be justified by the simulation at some certificate point: a rejected one, or a
        # nonlinear confirmation that failed
        judged = [p for p in cert.points if not p.stable] + [p for p, ok in cert.confirmations if not ok]
        held = [_holds(sim, choice.requested, p.hand_mass, p.q, p.push) for p in judged]
        assert judged and not all(held), choice.format()
