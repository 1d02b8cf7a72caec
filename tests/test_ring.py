"""The exact ring under the derivation (hapticgen.model.symbolic.TrigRing): its normal form modulo
``s**2 + c**2 - 1``, the derivative rule ``d/dq f = (df/ds) c - (df/dc) s``, prismatic coordinates,
conversions, and the Christoffel symbols built on them."""

import math

import numpy as np
import pytest
import sympy as sp
from sympy import QQ

from hapticgen.model.symbolic import TrigRing, christoffel, det_adj, mat_mul

Q1, Q2, D, L = sp.symbols("q1 q2 d L", real=True)
ARGS = (Q1, Q2, D, L)


@pytest.fixture(scope="module")
def ring():
    """Two revolute joints, one prismatic joint and one geometric parameter (as derive_kinematics builds it)."""
    return TrigRing(revolute=[Q1, Q2], prismatic=[D], parameters=[L])


def random_poly(ring, rng, terms=8):
    """A random polynomial in all generators with small rational coefficients, not reduced
    (sin degrees up to 3, so the reduction has work to do)."""
    degrees = {ring.s(Q1): 3, ring.c(Q1): 3, ring.s(Q2): 3, ring.c(Q2): 3, ring.gen(D): 2, ring.gen(L): 1}
    out = {}
    for _ in range(terms):
        monom = tuple(int(rng.integers(0, degrees[g] + 1)) for g in ring.R.gens)
        out[monom] = out.get(monom, QQ(0)) + QQ(int(rng.integers(-9, 10)) or 1, int(rng.integers(1, 7)))
    return ring.R.from_dict(out)


def evaluate(ring, p):
    """Numeric value of a ring element as a function of (q1, q2, d, L)."""
    return sp.lambdify(ARGS, ring.to_sympy(p), "math")


def random_points(rng, k=20):
    return [(rng.uniform(-math.pi, math.pi), rng.uniform(-math.pi, math.pi), rng.uniform(-2, 2), rng.uniform(0.1, 2))
            for _ in range(k)]


def sin_degrees(ring, p):
    """Largest exponent of each sine generator over the monomials of p."""
    idx = [ring.R.gens.index(ring.s(q)) for q in ring.revolute]
    return [max((m[i] for m in p.monoms()), default=0) for i in idx]


# ------------------------------------------------------------------------------------------------
# normal form


def test_generators_are_ordered_sine_before_cosine_joint_by_joint(ring):
    assert [str(g) for g in ring.symbols] == ["s_q1", "c_q1", "s_q2", "c_q2", "d", "L"]
    assert ring.basis == [ring.s(Q1) ** 2 + ring.c(Q1) ** 2 - 1, ring.s(Q2) ** 2 + ring.c(Q2) ** 2 - 1]


@pytest.mark.parametrize("q", [Q1, Q2])
def test_pythagorean_identity_reduces_to_exactly_zero(ring, q):
    s, c = ring.s(q), ring.c(q)
    assert ring.reduce(s**2 + c**2 - 1) == ring.zero
    assert ring.reduce(s**2 + c**2) == ring.one
    # and so does any multiple of it
    p = random_poly(ring, np.random.default_rng(1))
    assert ring.reduce((s**2 + c**2 - 1) * p) == ring.zero


def test_sin_squared_and_one_minus_cos_squared_reduce_to_the_same_element(ring):
    s, c = ring.s(Q1), ring.c(Q1)
    assert s**2 != 1 - c**2                                   # different polynomials ...
    assert ring.reduce(s**2) == ring.reduce(1 - c**2) == 1 - c**2   # ... one normal form (s**2 leads)
    assert ring.reduce(s**3) == s - s * c**2
    assert ring.reduce(s**4) == 1 - 2 * c**2 + c**4
    assert ring.reduce(s**2 * ring.s(Q2) ** 2) == (1 - c**2) * (1 - ring.c(Q2) ** 2)


@pytest.mark.parametrize("seed", range(5))
def test_normal_form_is_unique(ring, seed):
    """reduce is idempotent and leaves every sine at degree <= 1; the reduced form does not depend on
    which multiple of the identity was added."""
    rng = np.random.default_rng(seed)
    p = random_poly(ring, rng)
    r = ring.reduce(p)
    assert ring.reduce(r) == r
    assert all(k <= 1 for k in sin_degrees(ring, r))
    assert max(sin_degrees(ring, p)) > 1                      # the reduction had work to do
    ident1 = ring.s(Q1) ** 2 + ring.c(Q1) ** 2 - 1
    ident2 = ring.s(Q2) ** 2 + ring.c(Q2) ** 2 - 1
    q = p + ident1 * random_poly(ring, rng, 4) + ident2 * random_poly(ring, rng, 4)
    assert q != p and ring.reduce(q) == r


@pytest.mark.parametrize("seed", range(5))
def test_reduced_difference_is_zero_exactly_when_the_values_agree(ring, seed):
    """p - q reduces to zero iff p and q agree numerically at random angles."""
    rng = np.random.default_rng(100 + seed)
    p = random_poly(ring, rng)
    ident = ring.s(Q2) ** 2 + ring.c(Q2) ** 2 - 1
    same = p + ident * random_poly(ring, rng, 4)                           # equal as functions of q
    other = same + QQ(1, 1000) * ring.s(Q1) * ring.c(Q2) * ring.gen(L)     # not equal (by a small term)
    fp, fs, fo = evaluate(ring, p), evaluate(ring, same), evaluate(ring, other)
    pts = random_points(rng)
    assert ring.reduce(p - same) == 0
    assert all(abs(fp(*x) - fs(*x)) < 1e-9 * max(1.0, abs(fp(*x))) for x in pts)
    assert ring.reduce(p - other) != 0
    assert max(abs(fp(*x) - fo(*x)) for x in pts) > 1e-5


def test_reduce_of_zero_and_of_a_ring_without_revolute_joints():
    r = TrigRing(prismatic=[D], parameters=[L])
    d = r.gen(D)
    assert r.basis == [] and r.reduce(d**3 + 1) == d**3 + 1
    assert r.reduce(r.zero) == 0
    empty = TrigRing()
    assert empty.reduce(empty.one) == 1


# ------------------------------------------------------------------------------------------------
# calculus


@pytest.mark.parametrize("seed", range(4))
def test_derivative_rule_against_a_finite_difference(ring, seed):
    """d/dq f = (df/ds) c - (df/dc) s (revolute), the plain partial derivative (prismatic), zero for
    parameters: against central differences of the numeric value."""
    rng = np.random.default_rng(200 + seed)
    p = random_poly(ring, rng)
    f = evaluate(ring, p)
    h = 1e-5
    for x in random_points(rng, 5):
        for k, q in enumerate((Q1, Q2, D)):
            xp, xm = list(x), list(x)
            xp[k] += h
            xm[k] -= h
            fd = (f(*xp) - f(*xm)) / (2 * h)
            exact = evaluate(ring, ring.diff(p, q))(*x)
            assert abs(exact - fd) < 1e-6 * max(1.0, abs(fd)), (q, exact, fd)
    assert ring.diff(p, L) == 0          # a parameter is not a coordinate


@pytest.mark.parametrize("seed", range(3))
def test_derivative_rule_equals_sympys_derivative_in_normal_form(ring, seed):
    p = random_poly(ring, np.random.default_rng(300 + seed))
    for q in (Q1, Q2, D):
        via_sympy = ring.from_sympy(sp.diff(ring.to_sympy(p), q))
        assert ring.reduce(ring.diff(p, q)) == ring.reduce(via_sympy)


def test_derivatives_of_the_generators(ring):
    s, c, d = ring.s(Q1), ring.c(Q1), ring.gen(D)
    assert ring.diff(s, Q1) == c and ring.diff(c, Q1) == -s
    assert ring.diff(s, Q2) == 0 and ring.diff(s, D) == 0
    assert ring.diff(d, D) == 1 and ring.diff(d, Q1) == 0
    # (s c)' = c**2 - s**2, which reduces to 2 c**2 - 1
    assert ring.reduce(ring.diff(s * c, Q1)) == 2 * c**2 - 1


def test_prismatic_coordinates_are_plain_polynomial_generators(ring):
    d, s = ring.gen(D), ring.s(Q1)
    assert ring.reduce(d**2) == d**2                          # no identity for a prismatic coordinate
    assert ring.diff(d**3 * s, D) == 3 * d**2 * s
    assert ring.diff(d**3 * s, Q1) == d**3 * ring.c(Q1)
    assert ring.to_sympy(d * s) == D * sp.sin(Q1)
    assert ring.from_sympy(D**2 * sp.cos(Q1)) == d**2 * ring.c(Q1)


# ------------------------------------------------------------------------------------------------
# conversions


def test_sympy_round_trip(ring):
    p = random_poly(ring, np.random.default_rng(7))
    assert ring.from_sympy(ring.to_sympy(p)) == p
    assert ring.from_sympy(ring.to_sympy(p, trig=False).xreplace(
        {ring.sin[Q1]: sp.sin(Q1), ring.cos[Q1]: sp.cos(Q1), ring.sin[Q2]: sp.sin(Q2), ring.cos[Q2]: sp.cos(Q2)})) == p
    assert ring.to_sympy(ring.s(Q1) * ring.c(Q2), trig=False) == ring.sin[Q1] * ring.cos[Q2]
    assert ring.from_sympy(0) == ring.zero


@pytest.mark.parametrize("expr", [sp.sin(2 * Q1), sp.sqrt(D), 1 / D, Q1, sp.cos(Q1) ** sp.Rational(1, 2)],
                         ids=["sin(2q)", "sqrt(d)", "1/d", "bare q", "sqrt(cos q)"])
def test_non_polynomial_expressions_are_a_value_error(ring, expr):
    with pytest.raises(ValueError, match="not a polynomial in sin/cos"):
        ring.from_sympy(expr)


def test_constants_are_exact(ring):
    assert ring.const(0.1) == ring.R(QQ(1, 10))               # the decimal, not the double
    assert ring.const(3) == 3 and ring.const(0) == ring.zero
    assert ring.const(L / 3) == QQ(1, 3) * ring.gen(L)
    assert ring.const(sp.Rational(10**30 + 1, 7)) == ring.R(QQ(10**30 + 1, 7))


def test_substitute_replaces_parameters_by_their_decimals(ring):
    s, c, d, lg = ring.s(Q1), ring.c(Q1), ring.gen(D), ring.gen(L)
    p = lg**2 * s + lg * d + c
    assert ring.substitute(p, {L: 0.1}) == QQ(1, 100) * s + QQ(1, 10) * d + c
    assert ring.substitute(p, {}) == p


# ------------------------------------------------------------------------------------------------
# Christoffel symbols and small matrices


def _dM(ring, M):
    n = len(M)
    qs = list(ring.revolute) + list(ring.prismatic)
    return [[[ring.diff(M[i][j], qs[k]) for j in range(n)] for i in range(n)] for k in range(n)]


def test_christoffel_symbols_of_the_planar_2r_arm():
    """M = [[a + 2 b c2, e + b c2], [e + b c2, e]]: C = [[h qd2, h (qd1 + qd2)], [-h qd1, 0]], h = -b s2
    (the textbook planar elbow arm)."""
    a, b, e = sp.symbols("a b e", real=True)
    r = TrigRing(revolute=[Q1, Q2], parameters=[a, b, e])
    c2, s2 = r.c(Q2), r.s(Q2)
    A, B, E = r.gen(a), r.gen(b), r.gen(e)
    M = [[A + 2 * B * c2, E + B * c2], [E + B * c2, E]]
    dM = _dM(r, M)
    h = -B * s2
    want = {(0, 0, 0): 0, (0, 0, 1): h, (0, 1, 0): h, (0, 1, 1): h,
            (1, 0, 0): -h, (1, 0, 1): 0, (1, 1, 0): 0, (1, 1, 1): 0}
    for (i, j, k), g in want.items():
        assert christoffel(r, dM, i, j, k) == g, (i, j, k)


@pytest.mark.parametrize("seed", range(3))
def test_christoffel_symbols_make_mdot_minus_2c_skew_symmetric_exactly(ring, seed):
    """For any symmetric M: Gamma_ijk = Gamma_ikj, and Gamma_ijk + Gamma_jik = dM_ij/dq_k, i.e. the
    coefficient of qd_k in (dM/dt - 2 C) + (dM/dt - 2 C)^T is exactly zero."""
    rng = np.random.default_rng(400 + seed)
    n = 3
    M = [[None] * n for _ in range(n)]
    for i in range(n):
        for j in range(i, n):
            M[i][j] = M[j][i] = random_poly(ring, rng, 4)
    dM = _dM(ring, M)
    for i in range(n):
        for j in range(n):
            for k in range(n):
                g = christoffel(ring, dM, i, j, k)
                assert g == christoffel(ring, dM, i, k, j)
                assert ring.reduce(g + christoffel(ring, dM, j, i, k) - dM[k][i][j]) == 0
                assert ring.reduce(g) == g                    # returned in normal form


def test_det_adj_inverts_a_small_matrix_up_to_the_determinant(ring):
    rng = np.random.default_rng(8)
    for n in (1, 2, 3):
        A = [[random_poly(ring, rng, 3) for _ in range(n)] for _ in range(n)]
        det, adj = det_adj(ring, A)
        prod = mat_mul(A, adj)
        for i in range(n):
            for j in range(n):
                assert prod[i][j] == (det if i == j else 0)


@pytest.mark.parametrize("name", ["planar2r", "phantom3", "puma560"])
def test_kinematics_rotations_are_orthonormal_in_the_normal_form(name):
    """The ring derive_kinematics builds from a device: one (s, c) pair per revolute joint, and every
    body rotation satisfies R R^T = I exactly after reduction."""
    import hapticgen
    from hapticgen.model.kinematics import derive_kinematics

    kin = derive_kinematics(hapticgen.load_device(name))
    r = kin.ring
    assert r.revolute + r.prismatic == tuple(q for q in kin.tree if q in r.revolute) + r.prismatic
    assert set(r.revolute) | set(r.prismatic) == set(kin.tree)
    for body, R in kin.R.items():
        RRt = mat_mul(R, [list(col) for col in zip(*R)])
        for i in range(3):
            for j in range(3):
                assert r.reduce(RRt[i][j] - (1 if i == j else 0)) == 0, (body, i, j)


def test_reduce_is_the_remainder_by_the_trigonometric_basis():
    """The term rewriting of TrigRing.reduce gives exactly sympy's multivariate division remainder by
    {s_i^2 + c_i^2 - 1} (a Groebner basis: the normal form is unique), on random polynomials with high powers of
    every generator, prismatic coordinates and parameters among them."""
    import random

    qs = sp.symbols("r1:4", real=True)
    lin, par = sp.Symbol("z", real=True), sp.Symbol("a", real=True)
    ring = TrigRing(qs, [lin], [par])
    rng = random.Random(7)
    for _ in range(200):
        p = ring.R.zero
        for _ in range(rng.randint(1, 10)):
            mon = ring.R.one
            for g in ring.R.gens:
                mon *= g ** rng.randint(0, 5)
            p += sp.Rational(rng.randint(-9, 9), rng.randint(1, 7)) * mon
        assert ring.reduce(p) == p.rem(ring.basis)
    s1 = ring.s(qs[0])
    assert ring.reduce(s1 ** 3) == s1 - s1 * ring.c(qs[0]) ** 2 and ring.reduce(s1) is s1
