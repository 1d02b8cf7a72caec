"""The pantograph's reduced dynamics against an independent numeric computation.

Oracle: Pinocchio's crba of the *tree* (both chains, loop cut), the loop
closure Jacobian by finite differences of the plain-numpy forward
kinematics (``TreeFK``), and ``M_ind = S^T M_tree S``.  C(q, qd) qd is
checked against Lagrange's equations applied by finite differences to that
oracle's kinetic energy ``T = 1/2 qd^T M_ind(q) qd``.
"""

import numpy as np
import pytest
from oracle import pin_model_from_device

from hapticgen.device import TreeFK

pin = pytest.importorskip("pinocchio")


class Oracle:
    def __init__(self, device):
        self.dev = device
        self.fk = TreeFK(device)
        self.model = pin_model_from_device(device)
        self.data = self.model.createData()
        self.ind = [self.fk.coords.index(n) for n in device.independent]
        self.dep = [self.fk.coords.index(n) for n in device.dependent]
        # Pinocchio's joint order = device tree order (both follow the device joints)
        names = [self.model.names[i] for i in range(1, self.model.njoints)]
        assert names == self.fk.coords

    def tree(self, q):
        full, res = self.fk.solve_passive(q)
        assert res < 1e-12
        return full

    def S(self, q, h=1e-6):
        """d q_tree / d q_ind = [I; -Phi_p^-1 Phi_a], Phi' by central differences of the numpy closure."""
        full = self.tree(q)
        Phi_q = np.zeros((len(self.dep), len(full)))
        for k in range(len(full)):
            dq = np.zeros(len(full))
            dq[k] = h
            Phi_q[:, k] = (self.fk.closure(full + dq) - self.fk.closure(full - dq)) / (2 * h)
        S = np.zeros((len(full), len(q)))
        S[self.ind, :] = np.eye(len(q))
        S[self.dep, :] = -np.linalg.solve(Phi_q[:, self.dep], Phi_q[:, self.ind])
        return S

    def M(self, q):
        Mt = pin.crba(self.model, self.data, self.tree(q))
        Mt = np.triu(Mt) + np.triu(Mt, 1).T
        S = self.S(q)
        return S.T @ Mt @ S

    def Cqd(self, q, qd, h=1e-4):
        """d/dt(M) qd - dT/dq, both by central differences of M_ind."""
        Mdot = (self.M(q + h * qd) - self.M(q - h * qd)) / (2 * h)
        grad = np.zeros(len(q))
        for k in range(len(q)):
            dq = np.zeros(len(q))
            dq[k] = h
            grad[k] = 0.5 * qd @ (self.M(q + dq) - self.M(q - dq)) @ qd / (2 * h)
        return Mdot @ qd - grad


@pytest.fixture(scope="module")
def panto(derived):
    dyn = derived("pantograph")
    return dyn, dyn.joint.numeric(), Oracle(dyn.device)


def workspace_points(f, rng, k=6):
    pts = []
    for _ in range(k):
        x = np.array([rng.uniform(-0.07, 0.07), rng.uniform(0.19, 0.29)])
        pts.append(f.ik(x))
    return pts


def test_reduced_inertia_matches_tree_and_closure_jacobian(panto, rng):
    dyn, f, oracle = panto
    for q in workspace_points(f, rng):
        M_ref = oracle.M(q)
        assert (
            np.max(np.abs(f.M(q) - M_ref)) / np.max(np.abs(M_ref)) < 1e-9
        )  # finite differences of Phi limit this oracle (seen: 1e-10)
        assert np.allclose(f.tree(q), oracle.tree(q), atol=1e-12)


def test_coriolis_matches_lagrange_on_kinetic_energy(panto, rng):
    dyn, f, oracle = panto
    for q in workspace_points(f, rng, 4):
        qd = rng.normal(size=2) * 3
        ref = oracle.Cqd(q, qd)
        scale = np.max(np.abs(f.M(q))) * np.max(np.abs(qd)) ** 2
        # nested finite differences: the oracle itself is good to a few 1e-7 (seen: 3e-7 to 6e-7)
        assert np.max(np.abs(f.C(q, qd) @ qd - ref)) / scale < 2e-6


def test_geometry_stays_symbolic(panto):
    dyn, f, _ = panto
    names = {s.name for s in dyn.joint.M.free_symbols}
    assert {"a", "b"} <= names  # declared link lengths remain symbols
    assert {"q1", "q3"} <= names and {"q2", "q4"} <= names  # passive angles as implicit functions


def test_task_space_matches_jacobian_congruence(panto, rng):
    dyn, f, _ = panto
    tn = dyn.task.numeric()
    for q in workspace_points(f, rng, 3):
        # the task Jacobian against finite differences of the numeric task position
        h = 1e-6
        Jfd = np.array([(f.x(q + h * e) - f.x(q - h * e)) / (2 * h) for e in np.eye(2)]).T
        assert np.allclose(f.J(q), Jfd, atol=1e-8)
        # and the kinetic energy is the same in both coordinates
        qd = np.array([0.3, -0.7])
        xd = f.J(q) @ qd
        assert np.isclose(qd @ f.M(q) @ qd, xd @ tn.M(q) @ xd, rtol=1e-12)


def test_dyad_recognition(derived):
    """The pantograph's loop is a planar RRR dyad (closed form); serial chains have none."""
    from hapticgen.model.kinematics import planar_dyads

    (d,) = planar_dyads(derived("pantograph").kinematics)
    assert [q.name for q in d.passive] == ["q2", "q4"] and d.plane == (0, 1)
    for name in ("planar2r", "phantom3", "hapkit"):
        assert planar_dyads(derived(name).kinematics) == ()


@pytest.mark.parametrize("swap", [False, True])
def test_closed_form_loop_against_numpy_newton(tmp_path, swap, rng):
    """Compiled kinematics (circle intersection, no Newton) against the numpy tree FK solved by Newton.

    ``swap`` exchanges the loop's sides a and b, which flips the branch sign the generator must find
    from the assembly configuration; both must land on the assembly branch.
    """
    from importlib import resources

    import hapticgen
    from hapticgen.build import build
    from hapticgen.pipeline import generate

    text = resources.files("hapticgen.devices").joinpath("pantograph.yaml").read_text()
    if swap:
        old = "a: {link: dist_left, point: [b, 0, 0]}, b: {link: dist_right, point: [b, 0, 0]}"
        assert old in text
        text = text.replace(old, "a: {link: dist_right, point: [b, 0, 0]}, b: {link: dist_left, point: [b, 0, 0]}")
    spec = tmp_path / "panto.yaml"
    spec.write_text(text)
    dev = hapticgen.load_device(str(spec))
    files, ctx, _ = generate(dev, model="lumped")
    assert len(ctx["dyads"]) == 1 and "qp" not in [f["name"] for f in ctx["state"]]
    c = build(files, ctx)
    fk = TreeFK(dev)
    ind = [fk.coords.index(n) for n in dev.independent]
    task_body, task_pt = dev.task.body, dev.task.point
    q_asm = np.array([dict(dev.assembly)[n] for n in dev.independent])
    for _ in range(50):
        q = q_asm + rng.uniform(-0.3, 0.3, 2)
        full, res = fk.solve_passive(q)
        assert res < 1e-12
        rc, x, _ = c.kinematics(q)
        assert rc == 0
        want = fk.point(fk.poses(full), task_body, task_pt)[list(dev.task.axes)]
        np.testing.assert_allclose(x, want, atol=1e-13)
        np.testing.assert_allclose(np.asarray(c._qp), full[[i for i in range(len(full)) if i not in ind]],
                                   atol=1e-12)
