"""The numeric evaluators of the ring polynomials (hapticgen.model.numeric): a weighted sum of a
Quantity's terms and the per-parameter stack, against sympy's own evaluation of the same
polynomials (lambdify of ``to_sympy``), including monomials shared by several parameters."""

import types

import numpy as np
import pytest
import sympy as sp
from test_ring import ARGS, Q1, Q2, D, L, random_poly

from hapticgen.model.dynamics import Quantity
from hapticgen.model.evaluators import stacked_evaluator, weighted_evaluator
from hapticgen.model.symbolic import TrigRing


@pytest.fixture(scope="module")
def ring():
    return TrigRing(revolute=[Q1, Q2], prismatic=[D], parameters=[L])


def gens(ring, point):
    """Generator values (s1, c1, s2, c2, d, L) of a point (q1, q2, d, L)."""
    q1, q2, d, length = point
    return np.array([np.sin(q1), np.cos(q1), np.sin(q2), np.cos(q2), d, length])


def value(ring, p, point):
    return float(sp.lambdify(ARGS, ring.to_sympy(p), "math")(*point))


@pytest.mark.parametrize("seed", range(3))
def test_weighted_and_stacked_evaluators_match_sympy(ring, seed):
    rng = np.random.default_rng(seed)
    a, b = sp.symbols("a b")
    shared = random_poly(ring, rng)
    # the same monomials under two parameters (merged by the weighted evaluator) and a constant term
    terms = {a: [[shared, random_poly(ring, rng)], [ring.zero, shared]],
             b: [[shared * 3, ring.zero], [random_poly(ring, rng), shared]],
             None: [[ring.one, ring.zero], [ring.zero, ring.one]]}
    quantity = Quantity(terms=terms)
    dyn = types.SimpleNamespace(ring=ring)
    weights = {a: 0.7, b: -1.3}
    w_ev = weighted_evaluator(dyn, quantity, weights)
    s_ev = stacked_evaluator(dyn, [quantity], [b, a], (2, 2, 2))
    for point in rng.uniform(-2, 2, size=(5, 4)):
        g = gens(ring, point)
        expect = {s: np.array([[value(ring, p, point) for p in row] for row in X]) for s, X in terms.items()}
        np.testing.assert_allclose(w_ev(g), 0.7 * expect[a] - 1.3 * expect[b] + expect[None], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(s_ev(g), np.stack([expect[b], expect[a]]), rtol=1e-12, atol=1e-12)


def test_a_zero_weighting_and_a_missing_parameter_give_zeros(ring):
    a, b = sp.symbols("a b")
    quantity = Quantity(terms={a: [ring.one, ring.gen(D)]})
    dyn = types.SimpleNamespace(ring=ring)
    g = gens(ring, (0.3, 0.4, 0.5, 0.6))
    np.testing.assert_array_equal(weighted_evaluator(dyn, quantity, {a: 0.0})(g), np.zeros(2))
    np.testing.assert_array_equal(stacked_evaluator(dyn, [quantity], [b], (1, 2))(g), np.zeros((1, 2)))
    np.testing.assert_allclose(weighted_evaluator(dyn, quantity, {a: 2.0})(g), [2.0, 1.0])


@pytest.mark.parametrize("high", [3, 2**40], ids=["packed", "bytes"])
def test_row_classes_groups_equal_rows(high):
    """Both paths (rows packed into one integer key; rows too wide for 62 bits compared as bytes) against
    Python's own set of tuples."""
    from hapticgen.model.evaluators import row_classes

    rng = np.random.default_rng(4)
    base = rng.integers(0, high, size=(7, 5))
    X = base[rng.integers(0, 7, size=40)]
    first, inverse = row_classes(X)
    assert len(first) == len({tuple(r) for r in X.tolist()})
    np.testing.assert_array_equal(X[first][inverse], X)
    assert row_classes(np.zeros((0, 3), dtype=np.int64))[0].size == 0
