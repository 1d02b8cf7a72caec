"""``hapticgen show`` and ``verify --plots`` (issue 17, point 3): the pictures of a device.

The files are written and decode to non-trivial images; the maps draw the quantities they name, checked
against computations that do not use the code under test: Pinocchio's mass matrix and gravity (serial chains),
the task Jacobian by central differences of the device stage's forward kinematics
(:class:`hapticgen.device.numeric.TreeFK`), and ``eta`` from the Christoffel symbols of finite differences of
``M_x(x)``, maximized over a fine set of directions.
"""

import os

import matplotlib.image as mpimg
import numpy as np
import pytest

from hapticgen.cli import main
from hapticgen.device import TreeFK, load_device
from hapticgen.show import compute_maps, setup
from hapticgen.show.mechanism import Scene
from hapticgen.show.reach import LoopSolver, reach

BUILTINS = ["pantograph", "planar2r", "hapkit", "phantom3", "puma560", "delta3", "phantom_premium"]
FAST = {"pantograph"}


def _nontrivial(path):
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 300
    flat = img[..., :3].reshape(-1, 3)
    colours = np.unique(np.round(flat[:: max(1, len(flat) // 200000)] * 255).astype(int), axis=0)
    assert len(colours) > 50, f"{path}: {len(colours)} colours"
    assert float(flat.std()) > 0.05
    return img


@pytest.mark.parametrize("name", [pytest.param(n, marks=() if n in FAST else pytest.mark.slow) for n in BUILTINS])
def test_show_writes_the_pictures_of_every_builtin(tmp_path, capsys, name):
    out = tmp_path / "show"
    assert main(["show", name, "-o", str(out), "--grid", "7", "-q"]) == 0
    expected = {"mechanism.png", "maps.png"} | ({"branch.png"} if load_device(name).is_closed_chain else set())
    assert set(os.listdir(out)) == expected
    printed = capsys.readouterr().out
    for f in expected:
        _nontrivial(out / f)
        assert f"wrote       {out / f}" in printed


def test_verify_plots_writes_the_same_figures_byte_for_byte(tmp_path, capsys):
    a, b = tmp_path / "show", tmp_path / "verify"
    assert main(["show", "hapkit", "-o", str(a), "-q"]) == 0
    assert main(["verify", "hapkit", "-q", "--plots", str(b)]) == 0
    assert "result: all properties hold" in capsys.readouterr().out
    assert sorted(os.listdir(a)) == sorted(os.listdir(b)) == ["maps.png", "mechanism.png"]
    for f in os.listdir(a):
        assert (a / f).read_bytes() == (b / f).read_bytes()   # deterministic: same device, same bytes


@pytest.mark.parametrize("argv, message", [
    (["--grid", "3"], "must be in [5, 101]"), (["--grid", "x"], "expected an integer"),
    (["--axes", "q1,q1"], "two distinct names"), (["--axes", "x,y,z"], "two distinct names")])
def test_options_are_checked_when_parsed(tmp_path, capsys, monkeypatch, argv, message):
    import hapticgen.pipeline

    monkeypatch.setattr(hapticgen.pipeline, "derive", lambda *a, **k: (_ for _ in ()).throw(AssertionError("work")))
    assert main(["show", "pantograph", "-o", str(tmp_path / "o"), *argv]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_axes_of_another_device_are_a_message(tmp_path, capsys):
    assert main(["show", "hapkit", "-o", str(tmp_path / "o"), "--axes", "q9", "-q"]) == 2
    err = capsys.readouterr().err
    assert "--axes must name 1 distinct coordinate" in err and "task axes x or joints q1" in err and "q9" in err


# -- the maps draw the quantities they name ------------------------------------------------------------------

def _fd_task(fk, device, tree_of, q, h=1e-6):
    """(x, J): the task point of TreeFK and its Jacobian by central differences over the independent coordinates."""
    def x(qq):
        poses = fk.poses(tree_of(qq))
        return fk.point(poses, device.task.body, device.task.point)[list(device.task.axes)]
    J = np.column_stack([(x(q + h * e) - x(q - h * e)) / (2 * h) for e in np.eye(len(q))])
    return x(q), J


def _christoffel_eta(Mx_of_x, x, h=1e-5, refine=True):
    """max over unit v of ||C_x(x, v)||_2 with C_x[i, j] = sum_k (d_k M_ij + d_j M_ik - d_i M_jk) v_k / 2."""
    n = len(x)
    dM = [(Mx_of_x(x + h * e) - Mx_of_x(x - h * e)) / (2 * h) for e in np.eye(n)]
    Ck = np.array([[[0.5 * (dM[k][i, j] + dM[j][i, k] - dM[i][j, k]) for j in range(n)] for i in range(n)]
                   for k in range(n)])
    if n == 2:
        a = np.linspace(0, np.pi, 7200, endpoint=False)
        V = np.column_stack([np.cos(a), np.sin(a)])
    else:
        V = np.random.default_rng(1).normal(size=(40000, n))
        V /= np.linalg.norm(V, axis=1, keepdims=True)
    vals = np.linalg.norm(np.einsum("mk,kij->mij", V, Ck), 2, axis=(1, 2))
    best = float(vals.max())
    if refine:
        from scipy.optimize import minimize

        def neg(v):
            return -np.linalg.norm(np.einsum("k,kij->ij", v / np.linalg.norm(v), Ck), 2)
        best = max(best, -minimize(neg, V[int(np.argmax(vals))], method="Nelder-Mead",
                                   options={"xatol": 1e-10, "fatol": 1e-14}).fun)
    return best


def test_pantograph_maps_against_finite_differences(derived):
    dyn = derived("pantograph")
    s = setup(dyn)
    maps = compute_maps(s, grid=5)
    assert maps.over == "task" and maps.names == ("x", "y") and maps.inside.all()
    dev, f = dyn.device, s.f
    fk = TreeFK(dev)
    ind = [fk.coords.index(nm) for nm in dev.independent]

    def tree_of(q):
        return fk.solve_passive(np.asarray(q, float), guess=f.tree(q))[0]

    def Mx_of_x(x):
        q = f.ik(x, q0=q_here)
        Ji = np.linalg.inv(f.J(q))
        return Ji.T @ f.M(q) @ Ji

    for ij in [(0, 0), (2, 3), (4, 1)]:
        q_here = maps.q[ij]
        x, J = _fd_task(fk, dev, tree_of, q_here)
        assert np.allclose(x, [maps.axes[0][ij[0]], maps.axes[1][ij[1]]], atol=1e-10)   # the grid point
        assert np.allclose(tree_of(q_here)[ind], q_here)
        Ji = np.linalg.inv(J)
        ev = np.linalg.eigvalsh(Ji.T @ f.M(q_here) @ Ji)
        assert maps.values["m1"][ij] == pytest.approx(ev[0], rel=1e-6)
        assert maps.values["m2"][ij] == pytest.approx(ev[-1], rel=1e-6)
        assert maps.values["cond"][ij] == pytest.approx(np.linalg.cond(J), rel=1e-6)
        assert maps.values["eta"][ij] == pytest.approx(_christoffel_eta(Mx_of_x, x), rel=2e-5)
        assert maps.values["gravity"][ij] == pytest.approx(0.0, abs=1e-12)   # horizontal plane


def test_phantom3_maps_against_pinocchio(derived):
    import pinocchio as pin
    from oracle import pin_model_from_device

    dyn = derived("phantom3")
    s = setup(dyn)
    maps = compute_maps(s, grid=7)
    assert maps.names == ("x", "y") and set(maps.fixed) == {"z"} and maps.inside.any() and not maps.inside.all()
    dev = dyn.device
    model = pin_model_from_device(dev)
    data = model.createData()
    fk = TreeFK(dev)

    def MG(q):
        M = pin.crba(model, data, np.asarray(q, float))
        M = np.triu(M) + np.triu(M, 1).T
        return M, pin.computeGeneralizedGravity(model, data, np.asarray(q, float))

    def ik(x, q):   # Newton on TreeFK's task point with the finite-difference Jacobian
        for _ in range(30):
            xq, J = _fd_task(fk, dev, lambda v: v, q)
            if np.max(np.abs(xq - x)) < 1e-13:
                break
            q = q - np.linalg.solve(J, xq - x)
        return q

    def Mx_of_x(x):
        q = ik(x, q_here.copy())
        Ji = np.linalg.inv(_fd_task(fk, dev, lambda v: v, q)[1])
        return Ji.T @ MG(q)[0] @ Ji

    inside = list(zip(*np.nonzero(maps.inside)))
    for ij in inside[:: max(1, len(inside) // 3)][:3]:
        q_here = maps.q[ij]
        x, J = _fd_task(fk, dev, lambda v: v, q_here)
        assert np.allclose(x, [maps.axes[0][ij[0]], maps.axes[1][ij[1]], maps.fixed["z"]], atol=1e-10)
        M, G = MG(q_here)
        Ji = np.linalg.inv(J)
        ev = np.linalg.eigvalsh(Ji.T @ M @ Ji)
        assert maps.values["m1"][ij] == pytest.approx(ev[0], rel=1e-6)
        assert maps.values["m2"][ij] == pytest.approx(ev[-1], rel=1e-6)
        assert maps.values["cond"][ij] == pytest.approx(np.linalg.cond(J), rel=1e-6)
        assert maps.values["gravity"][ij] == pytest.approx(np.linalg.norm(np.linalg.solve(J.T, G)), rel=1e-6)
        assert maps.values["eta"][ij] == pytest.approx(_christoffel_eta(Mx_of_x, x, h=1e-4), rel=1e-4)


def test_joint_space_maps_of_the_puma_against_pinocchio(derived):
    import pinocchio as pin
    from oracle import pin_model_from_device

    dyn = derived("puma560")
    s = setup(dyn)
    maps = compute_maps(s, grid=5)
    # q1 enters neither M nor G: the default map is over the next two joints, in joint space
    assert maps.over == maps.space == "joint" and maps.names == ("q2", "q3") and maps.inside.all()
    model = pin_model_from_device(dyn.device)
    data = model.createData()
    for ij in [(0, 0), (2, 4), (4, 2)]:
        q = maps.q[ij]
        assert q[1] == maps.axes[0][ij[0]] and q[2] == maps.axes[1][ij[1]] and np.allclose(q[[0, 3, 4, 5]],
                                                                                              s.q0[[0, 3, 4, 5]])
        M = pin.crba(model, data, q)
        ev = np.linalg.eigvalsh(np.triu(M) + np.triu(M, 1).T)
        assert maps.values["m1"][ij] == pytest.approx(ev[0], rel=1e-6)
        assert maps.values["m2"][ij] == pytest.approx(ev[-1], rel=1e-6)
        G = pin.computeGeneralizedGravity(model, data, q)
        assert maps.values["gravity"][ij] == pytest.approx(np.linalg.norm(G), rel=1e-6)
        assert np.isnan(maps.values["cond"][ij])


def test_picture_agrees_with_the_model(derived):
    """The drawn task point is the model's x(q); the branch map's det Phi_p (the device's own loop closure) is the
    model's delta, up to their common scale."""
    dyn = derived("pantograph")
    s = setup(dyn)
    r = reach(s, points=200)
    sc = Scene(s, r)
    assert sc.plane == (0, 1, 2)
    assert np.allclose(sc.pose.task[:2], s.f.x(s.q_assembly), atol=1e-12)
    assert np.allclose(sc.start.task[:2], s.f.x(s.q0), atol=1e-12)
    solver = LoopSolver(dyn.device, s.f.tree(s.q_assembly))
    d0 = s.f.delta(s.q_assembly)
    for q in r.q[:: max(1, len(r.q) // 5)]:
        got = solver.solve(q)
        assert got is not None
        assert np.allclose(got[0], s.f.tree(q), atol=1e-9)
        assert got[1] / solver.det0 == pytest.approx(s.f.delta(q) / d0, rel=1e-6)
    assert np.nanmin(r.delta) > 0   # every reached point on the assembly branch


@pytest.mark.slow
def test_a_mistyped_workspace_bound_is_drawn_where_it_is(tmp_path, capsys):
    """The pantograph's box with the sign of y flipped: still pictured (below the base, away from the
    mechanism), not an error."""
    from importlib import resources

    text = resources.files("hapticgen.devices").joinpath("pantograph.yaml").read_text(encoding="utf-8")
    bad = text.replace("y: [0.18, 0.30]", "y: [-0.30, -0.18]")
    assert bad != text
    path = tmp_path / "pantograph_bad.yaml"
    path.write_text(bad, encoding="utf-8")
    out = tmp_path / "o"
    assert main(["show", str(path), "-o", str(out), "--grid", "5", "-q"]) == 0
    _nontrivial(out / "mechanism.png")
