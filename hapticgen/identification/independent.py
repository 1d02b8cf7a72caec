"""Identification stage 2: the independent columns, from the full regressor sampled at random states.

After Gautier: the full regressor ``W`` is stacked at random states (and random geometry, so that
symbolic lengths are generic), and columns are taken greedily in column order when they raise the
numerical rank; the others are zero or dependent (regrouped in :mod:`~hapticgen.identification.regroup`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..model.dynamics import Dynamics
from ..model.numeric import JointNumeric
from ..model.workspace import workspace_samples

if TYPE_CHECKING:
    from .regressor import RegressorNumeric

#: workspace configurations per (device, geometry values, count): the grid's inverse kinematics is the slow part
_WS_CACHE: dict = {}


def sample_states(dyn: Dynamics, jn: JointNumeric, rng: np.random.Generator, count: int, space: str) -> list:
    """``count`` random states ``(q, v, v_r, a_r)``: workspace configurations and normal velocities.

    The configurations are drawn from a grid over the declared workspace (:func:`workspace_samples`),
    computed once per device and geometry values.
    """
    # the workspace configurations (inverse kinematics on a grid) depend only on the device and
    # its geometry values: compute them once per (device, geometry)
    key = (dyn.device.fingerprint(), tuple(sorted((s.name, float(v)) for s, v in jn._values.items())),
           max(count, 50))
    if key not in _WS_CACHE:
        _WS_CACHE[key] = workspace_samples(dyn, jn, np.random.default_rng(0), max(count, 50))
    qs = _WS_CACHE[key]
    idx = rng.choice(len(qs), size=count, replace=len(qs) < count)
    out = []
    for i in idx:
        v = rng.normal(size=dyn.n)
        out.append((qs[i], v, rng.normal(size=dyn.n), rng.normal(size=dyn.n)))
    return out


def stack(rn: RegressorNumeric, states: list) -> np.ndarray:
    """The full regressor (:class:`RegressorNumeric` ``rn``) at each state, stacked: shape (n * len(states), P)."""
    return np.vstack([rn.Y_full(*s) for s in states])


def greedy_independent(W: np.ndarray, tol: float = 1e-9) -> tuple[list, list]:
    """Indices of columns that raise the rank, in order; and those that are identically zero."""
    norms = np.linalg.norm(W, axis=0)
    scale = norms.max() if norms.size else 1.0
    basis = np.zeros((W.shape[0], 0))
    keep, zero = [], []
    for j in range(W.shape[1]):
        if norms[j] <= 1e-12 * scale:
            zero.append(j)
            continue
        w = W[:, j] / norms[j]
        r = w - basis @ (basis.T @ w)
        r = r - basis @ (basis.T @ r)  # re-orthogonalize
        if np.linalg.norm(r) > tol * 1e3:
            keep.append(j)
            basis = np.hstack([basis, (r / np.linalg.norm(r))[:, None]])
    return keep, zero



def independent_columns(W: np.ndarray, base: bool = True, first: Sequence[int] = ()) -> tuple:
    """Split the columns of ``W`` (shape (rows, P)) into independent, zero and dependent ones.

    Parameters
    ----------
    W : numpy.ndarray
        The full regressor stacked at random states.
    base : bool
        Keep only columns that raise the rank (base parameters); otherwise every non-zero column.
    first : sequence of int
        Columns offered to the greedy selection before all others (then in column order): the exogenous
        force f_h*, so that a column collinear with it (a tip weight along gravity) is regrouped into f_h*,
        whose regressor is constant, rather than f_h* into a physical parameter whose regressor carries
        the velocity noise (and whose robust adaptation would then bias the rendered force).

    Returns
    -------
    keep, zero, dependent : list of int
        Column indices, in column order.
    rank : int
        Numerical rank of the column-normalized ``W``.
    """
    P = W.shape[1]
    if base:
        order = list(first) + [j for j in range(P) if j not in set(first)]
        keep, zero = greedy_independent(W[:, order])
        keep, zero = sorted(order[j] for j in keep), sorted(order[j] for j in zero)
    else:
        norms = np.linalg.norm(W, axis=0)
        zero = [j for j in range(P) if norms[j] <= 1e-12 * norms.max()]
        keep = [j for j in range(P) if j not in zero]
    rank = int(np.linalg.matrix_rank(W / np.maximum(np.linalg.norm(W, axis=0), 1e-300)))
    dependent = [j for j in range(P) if j not in keep and j not in zero]
    return keep, zero, dependent, rank
