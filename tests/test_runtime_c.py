"""The runtime C files (``hapticgen/codegen/runtime/hg_*.h``) compiled on their own and checked against numpy.

Each runtime file is compiled into a small test driver (a shared library loaded with ctypes) that defines what
the file's header comment says the including file defines: hg_real, HG_R and the math macros, the size macros,
the device tables and, for the kinematics files, stub device functions of small test devices (a planar 2R arm,
linear maps, a loop closed by Newton's method, a planar dyad).  The results are compared with numpy/scipy
computations written independently of the C (circle intersection, implicit-function theorem, finite
differences), never with numbers copied from the C.  Every driver is also compiled with hg_real = float.
"""

import ctypes
import os
import re
import shutil
import subprocess

import numpy as np
import pytest
import scipy.optimize

from hapticgen.build import compiler
from hapticgen.codegen.render import RUNTIME_BODY, runtime_dir, runtime_sources

RUNTIME = runtime_dir()
CC = compiler()
# the brief's flags plus the generated code's -Wpedantic -Wconversion (hapticgen.build.CFLAGS)
CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-Wpedantic", "-Wconversion"]

needs_cc = pytest.mark.skipif(shutil.which(CC) is None, reason=f"no C compiler ({CC!r} not found)")

D = ctypes.c_double
I = ctypes.c_int  # noqa: E741


def _prelude(real, macros):
    f = "f" if real == "float" else ""
    lines = ["#include <math.h>", f"typedef {real} hg_real;", "#define HG_R(x) ((hg_real)(x))"]
    lines += [f"#define HG_{m.upper()} {m}{f}" for m in ("fabs", "sin", "cos", "sqrt", "atan2", "exp")]
    fixed = {"NEWTON_ITER_MAX": 100, "HG_DET_J_REF": "HG_R(1.0)", "HG_DET_PHI_REF": "HG_R(1.0)"}
    lines += [f"#define {k} {v}" for k, v in {**fixed, **macros}.items()]
    return "\n".join(lines) + "\n"


def _includes(*names):
    return "".join(f'#include "{n}"\n' for n in names)


_LIBS = {}


def _compile(tmp_path_factory, key, source, real="double"):
    """Compile source into a shared library (once per key and scalar) and load it (double only)."""
    if (key, real) in _LIBS:
        return _LIBS[key, real]
    d = tmp_path_factory.mktemp(f"rt-{key}-{real}")
    src, lib = d / "driver.c", d / "driver.so"
    src.write_text(source)
    cmd = [CC, *CFLAGS, "-fPIC", "-shared", "-I", RUNTIME, str(src), "-o", str(lib), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, f"{' '.join(cmd)}\n{res.stdout}{res.stderr}"
    _LIBS[key, real] = ctypes.CDLL(str(lib)) if real == "double" else None
    return _LIBS[key, real]


def _p(a):
    assert a.dtype == np.float64 and a.flags.c_contiguous
    return a.ctypes.data_as(ctypes.POINTER(D))


def _arr(x):
    return np.ascontiguousarray(x, dtype=np.float64).copy()


def _well_conditioned(rng, n):
    """A random n x n matrix with singular values in [1, 4] (condition number <= 4)."""
    u, _ = np.linalg.qr(rng.normal(size=(n, n)))
    v, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return u @ np.diag(rng.uniform(1.0, 4.0, n)) @ v.T


# ---------------------------------------------------------------------------------------------------------------
# hg_linalg.h

# (HAS_TASK, NX, CLOSED, ND): the LU family (lu_solve_T needs HAS_TASK && NX > 3), and the adjugate inverse_n
LINALG_CONFIGS = {"lu": dict(HAS_TASK=1, NX=6, CLOSED=0, ND=1, NBLK=1),
                  "inverse": dict(HAS_TASK=1, NX=3, CLOSED=0, ND=1, NBLK=1)}

LINALG_WRAPPERS = r"""
double t_solve(int n, hg_real *A, hg_real *B, int m) { return (double)solve(n, A, B, m); }
#if (HAS_TASK && NX > 3) || (CLOSED && ND > 3 && NBLK == 1)
double t_lu_factor(int n, hg_real *A, int *piv) { return (double)lu_factor(n, A, piv); }
void t_lu_solve(int n, const hg_real *LU, const int *piv, hg_real *b) { lu_solve(n, LU, piv, b); }
#endif
#if HAS_TASK && NX > 3
void t_lu_solve_T(int n, const hg_real *LU, const int *piv, hg_real *b) { lu_solve_T(n, LU, piv, b); }
#endif
#if (HAS_TASK && NX <= 3) || (CLOSED && (ND <= 3 || NBLK > 1))
double t_inverse_n(int n, const hg_real *A, hg_real *Ainv) { return (double)inverse_n(n, A, Ainv); }
#endif
"""


def _linalg_source(config, real="double"):
    return _prelude(real, LINALG_CONFIGS[config]) + _includes("hg_linalg.h") + LINALG_WRAPPERS


@pytest.fixture(scope="module")
def linalg(tmp_path_factory):
    if shutil.which(CC) is None:
        pytest.skip(f"no C compiler ({CC!r} not found)")
    libs = {c: _compile(tmp_path_factory, f"linalg-{c}", _linalg_source(c)) for c in LINALG_CONFIGS}
    for lib in libs.values():
        for name in ("t_solve", "t_lu_factor", "t_inverse_n"):
            if hasattr(lib, name):
                getattr(lib, name).restype = D
    return libs


def _solve(lib, A, B):
    A, B = _arr(A), _arr(B)
    n, m = A.shape[0], (B.shape[1] if B.ndim == 2 else 1)
    r = lib.t_solve(I(n), _p(A), _p(B), I(m))
    return r, B


def _lu(lib, A):
    A = _arr(A)
    piv = np.zeros(A.shape[0], dtype=np.int32)
    r = lib.t_lu_factor(I(A.shape[0]), _p(A), piv.ctypes.data_as(ctypes.POINTER(I)))
    return r, A, piv


def _lu_solve(lib, LU, piv, b, transpose=False):
    b = _arr(b)
    fn = lib.t_lu_solve_T if transpose else lib.t_lu_solve
    fn(I(LU.shape[0]), _p(LU), piv.ctypes.data_as(ctypes.POINTER(I)), _p(b))
    return b


def _inverse(lib, A):
    A, Ainv = _arr(A), np.full(A.shape, 7.0)
    r = lib.t_inverse_n(I(A.shape[0]), _p(A), _p(Ainv))
    return r, Ainv


@needs_cc
@pytest.mark.parametrize("n", range(1, 7))
def test_solve_matches_numpy(linalg, n):
    rng = np.random.default_rng(100 + n)
    for config in LINALG_CONFIGS:           # solve is compiled in every configuration
        for m in (1, 3):
            for _ in range(20):
                A, B = _well_conditioned(rng, n), rng.normal(size=(n, m))
                det, X = _solve(linalg[config], A, B)
                np.testing.assert_allclose(X, np.linalg.solve(A, B), rtol=1e-12, atol=1e-12)
                assert det == pytest.approx(abs(np.linalg.det(A)), rel=1e-12)


@needs_cc
@pytest.mark.parametrize("n", range(1, 7))
def test_lu_solve_and_transpose_match_numpy(linalg, n):
    lib, rng = linalg["lu"], np.random.default_rng(200 + n)
    for _ in range(30):
        A, b = _well_conditioned(rng, n), rng.normal(size=n)
        det, LU, piv = _lu(lib, A)
        assert det == pytest.approx(abs(np.linalg.det(A)), rel=1e-12)
        np.testing.assert_allclose(_lu_solve(lib, LU, piv, b), np.linalg.solve(A, b), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(_lu_solve(lib, LU, piv, b, transpose=True), np.linalg.solve(A.T, b),
                                   rtol=1e-12, atol=1e-12)


@needs_cc
@pytest.mark.parametrize("n", range(1, 4))
def test_inverse_n_matches_numpy(linalg, n):
    lib, rng = linalg["inverse"], np.random.default_rng(300 + n)
    for _ in range(30):
        A = _well_conditioned(rng, n)
        det, Ainv = _inverse(lib, A)
        assert det == pytest.approx(abs(np.linalg.det(A)), rel=1e-12)
        np.testing.assert_allclose(Ainv, np.linalg.inv(A), rtol=1e-12, atol=1e-12)


@needs_cc
@pytest.mark.parametrize("n", range(1, 7))
def test_pivoting_on_zero_diagonal(linalg, n):
    """A permutation matrix (zero diagonal for n > 1, every pivot found by swapping rows)."""
    rng = np.random.default_rng(400 + n)
    P = np.eye(n)[np.roll(np.arange(n), 1)] * rng.uniform(1, 2, n)[:, None]
    b = rng.normal(size=n)
    det, x = _solve(linalg["lu"], P, b)
    np.testing.assert_allclose(x, np.linalg.solve(P, b), rtol=1e-14)
    det, LU, piv = _lu(linalg["lu"], P)
    assert det == pytest.approx(abs(np.linalg.det(P)), rel=1e-14)
    np.testing.assert_allclose(_lu_solve(linalg["lu"], LU, piv, b), np.linalg.solve(P, b), rtol=1e-14)
    np.testing.assert_allclose(_lu_solve(linalg["lu"], LU, piv, b, True), np.linalg.solve(P.T, b), rtol=1e-14)


def _singular(rng, n):
    """Exactly singular small-integer matrices: a repeated row (elimination makes it exactly 0) and a zero column."""
    out = []
    A = rng.integers(-5, 6, size=(n, n)).astype(float)
    if n == 1:
        return [np.zeros((1, 1))]
    i, j = rng.choice(n, 2, replace=False)
    A[i] = A[j]
    out.append(A)
    B = rng.integers(-5, 6, size=(n, n)).astype(float)
    B[:, rng.integers(n)] = 0.0
    out.append(B)
    return out


@needs_cc
@pytest.mark.parametrize("n", range(1, 7))
def test_singular_matrices_return_zero(linalg, n):
    rng = np.random.default_rng(500 + n)
    for _ in range(20):
        for A in _singular(rng, n):
            assert np.linalg.matrix_rank(A) < n
            assert _solve(linalg["lu"], A, np.ones(n))[0] == 0.0
            assert _lu(linalg["lu"], A)[0] == 0.0
            if n <= 3:
                det, Ainv = _inverse(linalg["inverse"], A)
                assert det == 0.0 and np.all(Ainv == 7.0)   # Ainv not written


@needs_cc
@pytest.mark.parametrize("n", range(1, 7))
def test_nan_anywhere_returns_zero(linalg, n):
    """A NaN entry at any position of A is reported as singular (0) by solve, lu_factor and inverse_n."""
    rng = np.random.default_rng(600 + n)
    for i in range(n):
        for j in range(n):
            A = _well_conditioned(rng, n)
            A[i, j] = np.nan
            assert _solve(linalg["lu"], A, rng.normal(size=n))[0] == 0.0
            assert _lu(linalg["lu"], A)[0] == 0.0
            if n <= 3:
                assert _inverse(linalg["inverse"], A)[0] == 0.0


# ---------------------------------------------------------------------------------------------------------------
# hg_finite.h

FINITE_WRAPPERS = r"""
double t_zero_sum(const hg_real *v, int n) { return (double)zero_sum(v, n); }
int t_all_finite(const hg_real *v, int n) { return all_finite(v, n); }
"""


def _finite_source(real="double"):
    return _prelude(real, {}) + _includes("hg_finite.h") + FINITE_WRAPPERS


@pytest.fixture(scope="module")
def finite(tmp_path_factory):
    if shutil.which(CC) is None:
        pytest.skip(f"no C compiler ({CC!r} not found)")
    lib = _compile(tmp_path_factory, "finite", _finite_source())
    lib.t_zero_sum.restype = D
    return lib


@needs_cc
@pytest.mark.parametrize("n", list(range(1, 21)) + [64, 67])
def test_finite_checks(finite, n):
    """zero_sum is exactly 0 for finite vectors (also huge and tiny entries) and NaN otherwise, for short
    vectors (n < 8: one chain) and long ones (four chains and a remainder); all_finite agrees with numpy."""
    rng = np.random.default_rng(700 + n)
    v = rng.normal(size=n) * 10.0 ** rng.integers(-300, 300, n)
    v[rng.integers(n)] = -np.finfo(float).max
    assert np.isfinite(v).all()
    assert finite.t_zero_sum(_p(v), I(n)) == 0.0 and finite.t_all_finite(_p(v), I(n)) == 1
    for bad in (np.nan, np.inf, -np.inf):
        for i in range(n):
            w = v.copy()
            w[i] = bad
            expect = bool(np.isfinite(w).all())
            assert finite.t_all_finite(_p(w), I(n)) == int(expect) == 0
            assert np.isnan(finite.t_zero_sum(_p(w), I(n)))
    # only the first n entries count
    w = np.concatenate([v, [np.nan]])
    assert finite.t_all_finite(_p(w), I(n)) == 1


# ---------------------------------------------------------------------------------------------------------------
# hg_rotate.h

ROTATE_WRAPPERS = r"""
void t_rotate(hg_real q, hg_real d, hg_real *out)
{
    hg_real s = HG_SIN(q), c = HG_COS(q);
    rotate(&s, &c, d);
    out[0] = s; out[1] = c;
}
"""


def _rotate_source(real="double"):
    return _prelude(real, dict(CLOSED=1, NDYAD=0)) + _includes("hg_rotate.h") + ROTATE_WRAPPERS


@needs_cc
def test_rotate_matches_numpy(tmp_path_factory):
    lib = _compile(tmp_path_factory, "rotate", _rotate_source())
    rng = np.random.default_rng(800)
    ds = [0.0, 1e-12, 1e-8, 1e-5, 3e-4, 9.99e-4, 1e-3, 1.001e-3, 0.1, 1.0, 3.0]
    for q in rng.uniform(-np.pi, np.pi, 20):
        for d in ds + [-d for d in ds]:
            out = np.zeros(2)
            lib.t_rotate(D(q), D(d), _p(out))
            np.testing.assert_allclose(out, [np.sin(q + d), np.cos(q + d)], rtol=0, atol=2e-15)
    out = np.zeros(2)
    lib.t_rotate(D(0.3), D(np.nan), _p(out))
    assert np.isnan(out).all()


# ---------------------------------------------------------------------------------------------------------------
# hg_kin.h

KIN_TABLES = r"""
static const int is_revolute[NT] = { 1, 0, 1 };
"""

KIN_SOURCE = r"""
void t_trig(const hg_real *qt, hg_real *s, hg_real *c)
{
    kin_t k;
    for (int i = 0; i < NT; ++i) k.qt[i] = qt[i];
    trig(&k);
    for (int i = 0; i < NT; ++i) { s[i] = k.s[i]; c[i] = k.c[i]; }
}
"""


def _kin_source(real="double"):
    return _prelude(real, dict(NT=3, NQ=3, NX=3, ND1=1, NDYAD=0)) + KIN_TABLES + _includes("hg_kin.h") + KIN_SOURCE


@needs_cc
def test_trig(tmp_path_factory):
    lib = _compile(tmp_path_factory, "kin", _kin_source())
    qt = np.array([0.7, -2.0, 3.0])
    s, c = np.zeros(3), np.zeros(3)
    lib.t_trig(_p(qt), _p(s), _p(c))
    rev = np.array([1, 0, 1], bool)
    np.testing.assert_allclose(s, np.where(rev, np.sin(qt), 0.0), atol=1e-16)
    np.testing.assert_allclose(c, np.where(rev, np.cos(qt), 1.0), atol=1e-16)


# ---------------------------------------------------------------------------------------------------------------
# hg_dyad.h: one loop, O_a = La (c0, s0), O_b = (Dx + Lb c1, Lb s1), G_a = I / ra, G_b = I / rb, so that the
# passive (c, s) are the directions of P - O_a and P - O_b

DYAD_DEVICE = r"""
/* La, Lb, Dx, ra, rb, sigma */
static hg_real geo[6] = { HG_R(1.0), HG_R(1.0), HG_R(1.2), HG_R(1.5), HG_R(1.4), HG_R(1.0) };
static const int ind_index[NQ] = { 0, 1 };
static const int is_revolute[NT] = { 1, 1, 1, 1 };
static hg_real dyad_ra2[NDYAD] = { HG_R(2.25) }, dyad_rb2[NDYAD] = { HG_R(1.96) }, dyad_sigma[NDYAD] = { HG_R(1.0) };
static const int dyad_pa[NDYAD] = { 2 };
static const int dyad_pb[NDYAD] = { 3 };
void t_set_geometry(const hg_real *g)
{
    for (int i = 0; i < 6; ++i) geo[i] = g[i];
    dyad_ra2[0] = geo[3] * geo[3]; dyad_rb2[0] = geo[4] * geo[4]; dyad_sigma[0] = geo[5];
}
static void dev_dyad(const hg_real *s, const hg_real *c, hg_real *g)
{
    g[0] = geo[0] * c[0]; g[1] = geo[0] * s[0]; g[2] = geo[2] + geo[1] * c[1]; g[3] = geo[1] * s[1];
    g[4] = HG_R(1.0) / geo[3]; g[5] = HG_R(0.0); g[6] = HG_R(0.0); g[7] = HG_R(1.0) / geo[3];
    g[8] = HG_R(1.0) / geo[4]; g[9] = HG_R(0.0); g[10] = HG_R(0.0); g[11] = HG_R(1.0) / geo[4];
}
"""

DYAD_WRAPPERS = r"""
int t_dyad(const hg_real *qt, hg_real *s, hg_real *c)
{
    kin_t k;
    for (int i = 0; i < NT; ++i) { k.qt[i] = qt[i]; k.s[i] = HG_R(9.0); k.c[i] = HG_R(9.0); }
    const int rc = dyad_solve(&k);
    for (int i = 0; i < NT; ++i) { s[i] = k.s[i]; c[i] = k.c[i]; }
    return rc;
}
"""

DYAD_MACROS = dict(NT=4, NQ=2, NX=2, ND=2, ND1=2, NDYAD=1)
GEOMETRY = np.array([1.0, 1.0, 1.2, 1.5, 1.4, 1.0])


def _dyad_source(real="double"):
    return _prelude(real, DYAD_MACROS) + DYAD_DEVICE + _includes("hg_kin.h", "hg_dyad.h") + DYAD_WRAPPERS


def _dyad_point(q, geo):
    """The loop point by the textbook circle intersection (None if out of reach), branch sign(d x (P - O_a))."""
    La, Lb, Dx, ra, rb, sigma = geo
    oa = La * np.array([np.cos(q[0]), np.sin(q[0])])
    ob = np.array([Dx + Lb * np.cos(q[1]), Lb * np.sin(q[1])])
    d = ob - oa
    dist = np.hypot(*d)
    if not (abs(ra - rb) < dist < ra + rb):
        return None
    a = (ra ** 2 - rb ** 2 + dist ** 2) / (2 * dist)
    h = np.sqrt(ra ** 2 - a ** 2)
    for sign in (1, -1):
        p = oa + a * d / dist + sign * h * np.array([-d[1], d[0]]) / dist
        w = p - oa
        if np.sign(d[0] * w[1] - d[1] * w[0]) == sigma:
            return oa, ob, p


@needs_cc
@pytest.mark.parametrize("sigma", [1.0, -1.0])
def test_dyad_solve_is_the_circle_intersection(tmp_path_factory, sigma):
    lib = _compile(tmp_path_factory, "dyad", _dyad_source())
    geo = GEOMETRY.copy()
    geo[5] = sigma
    lib.t_set_geometry(_p(geo))
    rng = np.random.default_rng(900)
    hits = 0
    for q in rng.uniform([1.2, 0.2], [2.6, 1.6], size=(40, 2)):
        qt = np.array([q[0], q[1], 0.0, 0.0])
        s, c = np.zeros(4), np.zeros(4)
        rc = lib.t_dyad(_p(qt), _p(s), _p(c))
        sol = _dyad_point(q, geo)
        assert rc == (3 if sol is None else 0)
        if sol is None:
            continue
        hits += 1
        oa, ob, p = sol
        np.testing.assert_allclose([s[0], c[0], s[1], c[1]], [np.sin(q[0]), np.cos(q[0]), np.sin(q[1]), np.cos(q[1])],
                                   atol=1e-15)
        np.testing.assert_allclose([c[2], s[2]], (p - oa) / geo[3], atol=1e-12)
        np.testing.assert_allclose([c[3], s[3]], (p - ob) / geo[4], atol=1e-12)
    assert hits > 30


@needs_cc
def test_dyad_out_of_reach_and_degenerate(tmp_path_factory):
    lib = _compile(tmp_path_factory, "dyad", _dyad_source())
    s, c = np.zeros(4), np.zeros(4)
    lib.t_set_geometry(_p(GEOMETRY.copy()))
    far = np.array([np.pi, 0.0, 0.0, 0.0])             # |O_a O_b| = 3.2 > ra + rb = 2.9
    assert _dyad_point(far[:2], GEOMETRY) is None and lib.t_dyad(_p(far), _p(s), _p(c)) == 3
    geo = GEOMETRY.copy()
    geo[2] = 0.0                                          # Dx = 0: O_a = O_b when q0 = q1
    lib.t_set_geometry(_p(geo))
    same = np.array([0.4, 0.4, 0.0, 0.0])
    assert lib.t_dyad(_p(same), _p(s), _p(c)) == 3
    lib.t_set_geometry(_p(GEOMETRY.copy()))
    nan = np.array([np.nan, 1.0, 0.0, 0.0])
    assert lib.t_dyad(_p(nan), _p(s), _p(c)) == 3


# ---------------------------------------------------------------------------------------------------------------
# hg_kin_eval.h and hg_reference.h: the whole kinematics stack (hg_linalg, hg_rotate, hg_kin, [hg_dyad],
# hg_kin_eval, hg_reference in the generated source's order) for four test devices, given by stub device
# functions with the generated ones' signatures

NO_HAND = r"""
static const int hand_kind[1] = { 0 };
static const int hand_axis[1] = { 0 };
"""

# planar 2R arm, x = L1 e(q0) + L2 e(q0 + q1); four hand columns of the four kinds
ARM_DEVICE = r"""
#define L1 HG_R(0.7)
#define L2 HG_R(0.5)
static const int ind_index[NQ] = { 0, 1 };
static const int is_revolute[NT] = { 1, 1 };
static const hg_real assembly[NT] = { 0.0, 0.0 };
static const int hand_kind[NH] = { 0, 1, 2, 3 };
static const int hand_axis[NH] = { 0, 1, 1, 0 };
static void dev_kinmat(const hg_real *qt, const hg_real *s, const hg_real *c, const hg_real *phi_q,
                       const hg_real *Pinv, hg_real *x, hg_real *Jt, hg_real *S, hg_real *J)
{
    (void)qt; (void)phi_q; (void)Pinv;
    const hg_real s01 = s[0] * c[1] + c[0] * s[1], c01 = c[0] * c[1] - s[0] * s[1];
    x[0] = L1 * c[0] + L2 * c01; x[1] = L1 * s[0] + L2 * s01;
    Jt[0] = -L1 * s[0] - L2 * s01; Jt[1] = -L2 * s01; Jt[2] = L1 * c[0] + L2 * c01; Jt[3] = L2 * c01;
    for (int i = 0; i < 4; ++i) { S[i] = (i == 0 || i == 3) ? HG_R(1.0) : HG_R(0.0); J[i] = Jt[i]; }
}
static void dev_task_dot(const hg_real *qt, const hg_real *s, const hg_real *c, const hg_real *qd,
                         const hg_real *v, hg_real *out)
{
    (void)qt;
    const hg_real s01 = s[0] * c[1] + c[0] * s[1], c01 = c[0] * c[1] - s[0] * s[1], w = qd[0] + qd[1];
    out[0] = (-L1 * c[0] * qd[0] - L2 * c01 * w) * v[0] - L2 * c01 * w * v[1];
    out[1] = (-L1 * s[0] * qd[0] - L2 * s01 * w) * v[0] - L2 * s01 * w * v[1];
}
"""

# x = A qt (prismatic joints), A settable; HAS_TASK = 0 devices use the same stub with J = I
LINEAR_DEVICE = r"""
static hg_real Amat[NX * NX];
void t_set_A(const hg_real *A) { for (int i = 0; i < NX * NX; ++i) Amat[i] = A[i]; }
static const int ind_index[NQ] = { IND_INDEX };
static const int is_revolute[NT] = { ZEROS };
static const hg_real assembly[NT] = { ZEROS };
static void dev_kinmat(const hg_real *qt, const hg_real *s, const hg_real *c, const hg_real *phi_q,
                       const hg_real *Pinv, hg_real *x, hg_real *Jt, hg_real *S, hg_real *J)
{
    (void)s; (void)c; (void)phi_q; (void)Pinv;
    for (int a = 0; a < NX; ++a) {
        hg_real acc = HG_R(0.0);
        for (int t = 0; t < NT; ++t) {
            acc += Amat[a * NT + t] * qt[t];
            Jt[a * NT + t] = Amat[a * NT + t];
            J[a * NT + t] = HAS_TASK ? Amat[a * NT + t] : (a == t ? HG_R(1.0) : HG_R(0.0));
            S[a * NT + t] = a == t ? HG_R(1.0) : HG_R(0.0);
        }
        x[a] = acc;
    }
}
static void dev_task_dot(const hg_real *qt, const hg_real *s, const hg_real *c, const hg_real *qd,
                         const hg_real *v, hg_real *out)
{
    (void)qt; (void)s; (void)c; (void)qd; (void)v;
    for (int a = 0; a < NX; ++a) out[a] = HG_R(0.0);
}
""" + NO_HAND

# one prismatic independent joint q0 = qt[0] and ND passive joints p = qt[1..ND] closed by
#   Phi = M p + 0.1 p^3 - w q0 (prismatic, M symmetric positive definite: one root)  or
#   Phi = sin p - w q0 (ND = 1, revolute: REV);  x = sum_t (t + 1) qt[t]
NEWTON_DEVICE = r"""
static hg_real Mc[ND * ND], wc[ND];
void t_set_closure(const hg_real *M, const hg_real *w)
{
    for (int i = 0; i < ND * ND; ++i) Mc[i] = M[i];
    for (int i = 0; i < ND; ++i) wc[i] = w[i];
}
static const int ind_index[NQ] = { 0 };
static const int dep_index[ND1] = { DEP_INDEX };
static const int is_revolute[NT] = { 0, REV_FLAGS };
static const hg_real assembly[NT] = { ZEROS };
static void dev_closure(const hg_real *qt, const hg_real *s, const hg_real *c, hg_real *phi, hg_real *phi_q)
{
    (void)s; (void)c;
    for (int i = 0; i < ND; ++i) {
        phi_q[i * NT] = -wc[i];
#if REV
        phi[i] = s[1] - wc[i] * qt[0];
        phi_q[i * NT + 1] = c[1];
#else
        const hg_real p = qt[1 + i];
        hg_real acc = HG_R(0.1) * p * p * p - wc[i] * qt[0];
        for (int j = 0; j < ND; ++j) {
            acc += Mc[i * ND + j] * qt[1 + j];
            phi_q[i * NT + 1 + j] = Mc[i * ND + j] + (i == j ? HG_R(0.3) * p * p : HG_R(0.0));
        }
        phi[i] = acc;
#endif
    }
}
static void dev_closure_dot(const hg_real *qt, const hg_real *s, const hg_real *c, const hg_real *qd,
                            const hg_real *v, hg_real *out)
{
    (void)c;
    for (int i = 0; i < ND; ++i)
#if REV
        out[i] = -s[1] * qd[1] * v[1];
#else
        out[i] = HG_R(0.6) * qt[1 + i] * qd[1 + i] * v[1 + i];
#endif
    (void)qt; (void)s;
}
static void dev_kinmat(const hg_real *qt, const hg_real *s, const hg_real *c, const hg_real *phi_q,
                       const hg_real *Pinv, hg_real *x, hg_real *Jt, hg_real *S, hg_real *J)
{
    (void)s; (void)c;
    x[0] = HG_R(0.0);
    for (int t = 0; t < NT; ++t) { x[0] += (hg_real)(t + 1) * qt[t]; Jt[t] = (hg_real)(t + 1); }
    S[0] = HG_R(1.0);
    J[0] = Jt[0];
    for (int i = 0; i < ND; ++i) {
        hg_real acc = HG_R(0.0);
        for (int l = 0; l < ND; ++l) acc -= Pinv[i * ND + l] * phi_q[l * NT];
        S[1 + i] = acc;
        J[0] += Jt[1 + i] * acc;
    }
}
static void dev_task_dot(const hg_real *qt, const hg_real *s, const hg_real *c, const hg_real *qd,
                         const hg_real *v, hg_real *out)
{
    (void)qt; (void)s; (void)c; (void)qd; (void)v;
    out[0] = HG_R(0.0);
}
""" + NO_HAND

# the dyad of DYAD_DEVICE closed in closed form; tree coordinates (q0, q1, pa, pb) are absolute angles,
# Phi = O_a + ra e(pa) - O_b - rb e(pb), x = P = O_a + ra e(pa)
DYADK_DEVICE = DYAD_DEVICE + r"""
static const int dep_index[ND1] = { 2, 3 };
static const hg_real assembly[NT] = { 0.0, 0.0, 0.0, 0.0 };
static void dev_closure_q(const hg_real *qt, const hg_real *s, const hg_real *c, hg_real *phi_q)
{
    (void)qt;
    const hg_real La = geo[0], Lb = geo[1], ra = geo[3], rb = geo[4];
    phi_q[0] = -La * s[0]; phi_q[1] = Lb * s[1]; phi_q[2] = -ra * s[2]; phi_q[3] = rb * s[3];
    phi_q[4] = La * c[0]; phi_q[5] = -Lb * c[1]; phi_q[6] = ra * c[2]; phi_q[7] = -rb * c[3];
}
static void dev_closure_dot(const hg_real *qt, const hg_real *s, const hg_real *c, const hg_real *qd,
                            const hg_real *v, hg_real *out)
{
    (void)qt;
    const hg_real La = geo[0], Lb = geo[1], ra = geo[3], rb = geo[4];
    const hg_real w0 = La * qd[0] * v[0], w1 = -Lb * qd[1] * v[1], w2 = ra * qd[2] * v[2], w3 = -rb * qd[3] * v[3];
    out[0] = -(w0 * c[0] + w1 * c[1] + w2 * c[2] + w3 * c[3]);
    out[1] = -(w0 * s[0] + w1 * s[1] + w2 * s[2] + w3 * s[3]);
}
static void dev_kinmat(const hg_real *qt, const hg_real *s, const hg_real *c, const hg_real *phi_q,
                       const hg_real *Pinv, hg_real *x, hg_real *Jt, hg_real *S, hg_real *J)
{
    (void)qt;
    const hg_real La = geo[0], ra = geo[3];
    x[0] = La * c[0] + ra * c[2]; x[1] = La * s[0] + ra * s[2];
    for (int i = 0; i < NX * NT; ++i) Jt[i] = HG_R(0.0);
    Jt[0] = -La * s[0]; Jt[2] = -ra * s[2]; Jt[4] = La * c[0]; Jt[6] = ra * c[2];
    for (int i = 0; i < NT * NQ; ++i) S[i] = HG_R(0.0);
    S[0] = HG_R(1.0); S[3] = HG_R(1.0);
    for (int i = 0; i < ND; ++i)
        for (int j = 0; j < NQ; ++j) {
            hg_real acc = HG_R(0.0);
            for (int l = 0; l < ND; ++l) acc -= Pinv[i * ND + l] * phi_q[l * NT + j];
            S[dep_index[i] * NQ + j] = acc;
        }
    for (int a = 0; a < NX; ++a)
        for (int j = 0; j < NQ; ++j) {
            hg_real acc = HG_R(0.0);
            for (int t = 0; t < NT; ++t) acc += Jt[a * NT + t] * S[t * NQ + j];
            J[a * NQ + j] = acc;
        }
}
static void dev_task_dot(const hg_real *qt, const hg_real *s, const hg_real *c, const hg_real *qd,
                         const hg_real *v, hg_real *out)
{
    (void)qt;
    const hg_real La = geo[0], ra = geo[3];
    out[0] = -La * c[0] * qd[0] * v[0] - ra * c[2] * qd[2] * v[2];
    out[1] = -La * s[0] * qd[0] * v[0] - ra * s[2] * qd[2] * v[2];
}
""" + NO_HAND

# the tree regressor stub, the same for every device: Y_t[t, b] = (b + 1) qdd_r[t] + qt[t] qd[t] qd_r[t]^b
REGRESSOR = r"""
static void dev_regressor(const hg_real *qt, const hg_real *s, const hg_real *c, const hg_real *qd,
                          const hg_real *qdr, const hg_real *qddr, hg_real *Y)
{
    (void)s; (void)c;
    for (int t = 0; t < NT; ++t)
        for (int b = 0; b < NPD; ++b)
            Y[t * NPD1 + b] = (hg_real)(b + 1) * qddr[t] + qt[t] * qd[t] * (b ? qdr[t] : HG_R(1.0));
}
"""

KIN_WRAPPERS = r"""
#define NKIN (3 * NT + NT * NQ + NX * NT + 2 * NX * NQ + NX + ND1 * ND1 + 1)
int t_sizes(int *o) { o[0] = NT; o[1] = NQ; o[2] = NX; o[3] = ND1; o[4] = NKIN; return 0; }
double t_solve(int n, hg_real *A, hg_real *B, int m) { return (double)solve(n, A, B, m); }
#if CLOSED && !NDYAD
void t_predict_start(int n, const hg_real *last, const hg_real *rate, hg_real T, int on, hg_real *out)
{ predict_start(n, last, rate, T, on, out); }
#endif
/* kin_eval, then what it computed: qt, s, c, S, Jt, J, x, Jinv, Pinv, detJ, qp (NT: ND1 used) */
int t_kin_eval(const hg_real *q, hg_real *qp, hg_real tol, int iter, hg_real det_min, hg_real *o)
{
    kin_t k = {0};   /* fields kin_eval does not write (Jinv if !HAS_TASK) read as 0 */
    const int rc = kin_eval(q, qp, tol, iter, det_min, &k);
    int n = 0;
    for (int i = 0; i < NT; ++i) o[n++] = k.qt[i];
    for (int i = 0; i < NT; ++i) o[n++] = k.s[i];
    for (int i = 0; i < NT; ++i) o[n++] = k.c[i];
    for (int i = 0; i < NT * NQ; ++i) o[n++] = k.S[i];
    for (int i = 0; i < NX * NT; ++i) o[n++] = k.Jt[i];
    for (int i = 0; i < NX * NQ; ++i) o[n++] = k.J[i];
    for (int i = 0; i < NX; ++i) o[n++] = k.x[i];
    for (int i = 0; i < NX * NQ; ++i) o[n++] = k.Jinv[i];
    for (int i = 0; i < ND1 * ND1; ++i) o[n++] = k.Pinv[i];
    o[n++] = k.detJ;
    return rc;
}
#define KIN(q, qp) kin_t k; if (kin_eval(q, qp, HG_R(1e-13), 50, HG_R(0.0), &k)) return 3
int t_j_solve(const hg_real *q, hg_real *qp, int transpose, hg_real *b)
{
    KIN(q, qp);
    if (transpose) j_solve_T(&k, b); else j_solve(&k, b);
    return 0;
}
int t_sdot(const hg_real *q, hg_real *qp, const hg_real *qd, const hg_real *v, hg_real *qd_t, hg_real *v_t,
           hg_real *out)
{
    KIN(q, qp);
    tree_vel(&k, qd, qd_t);
    tree_vel(&k, v, v_t);
    return sdot(&k, qd_t, v_t, out);
}
int t_joint_reference(const hg_real *q, hg_real *qp, const hg_real *qd, const hg_real *xdr, const hg_real *xddr,
                      hg_real *qd_t, hg_real *qdr_t, hg_real *qddr_t, hg_real *qdr)
{
    KIN(q, qp);
    return joint_reference(&k, qd, xdr, xddr, qd_t, qdr_t, qddr_t, qdr);
}
int t_device_regressor(const hg_real *q, hg_real *qp, const hg_real *qd_t, const hg_real *qdr_t,
                       const hg_real *qddr_t, hg_real *Yq)
{
    KIN(q, qp);
    device_regressor(&k, qd_t, qdr_t, qddr_t, Yq);
    return 0;
}
int t_hand_columns(const hg_real *q, hg_real *qp, const hg_real *xdr, const hg_real *xddr, hg_real *yh)
{
    KIN(q, qp);
    hand_columns(&k, xdr, xddr, yh);
    return 0;
}
"""


def _csv(xs):
    return ", ".join(str(x) for x in xs)


def _device(name):
    """(macros, device stub) of a kinematics test device."""
    if name == "arm":
        return dict(NT=2, NQ=2, NX=2, ND=0, ND1=1, CLOSED=0, NDYAD=0, HAS_TASK=1, NPD=2, NPD1=2, NH=4), ARM_DEVICE
    if name.startswith(("linear", "joint")):
        n = int(name.rsplit("_", 1)[1])
        stub = LINEAR_DEVICE.replace("IND_INDEX", _csv(range(n))).replace("ZEROS", _csv([0] * n))
        return dict(NT=n, NQ=n, NX=n, ND=0, ND1=1, CLOSED=0, NDYAD=0, HAS_TASK=int(name.startswith("linear")),
                    NPD=2, NPD1=2, NH=0), stub
    if name.startswith("newton"):
        nd, rev = int(name.split("_")[1]), name.endswith("rev")
        stub = (NEWTON_DEVICE.replace("DEP_INDEX", _csv(range(1, nd + 1))).replace("REV_FLAGS", _csv([int(rev)] * nd))
                .replace("ZEROS", _csv([0] * (nd + 1))))
        nblk = 1
        if name.endswith("blk"):   # Phi_p block-diagonal: blocks of the generated arrays blk_start, blk_rows, blk_cols
            order = [i for b in NEWTON_BLOCKS for i in b]
            nblk = len(NEWTON_BLOCKS)
            starts = np.cumsum([0] + [len(b) for b in NEWTON_BLOCKS]).tolist()
            stub = (f"static const int blk_start[{nblk + 1}] = {{ {_csv(starts)} }};\n"
                    f"static const int blk_rows[ND] = {{ {_csv(order)} }};\n"
                    f"static const int blk_cols[ND] = {{ {_csv(order)} }};\n") + stub
        return dict(NT=nd + 1, NQ=1, NX=1, ND=nd, ND1=nd, CLOSED=1, NDYAD=0, NBLK=nblk, HAS_TASK=1, NPD=2, NPD1=2,
                    NH=0, REV=int(rev)), stub
    if name == "dyad":
        return dict(DYAD_MACROS, CLOSED=1, NBLK=1, HAS_TASK=1, NPD=2, NPD1=2, NH=0), DYADK_DEVICE
    raise KeyError(name)


KIN_DEVICES = ["arm", "linear_1", "linear_2", "linear_3", "linear_4", "linear_6", "joint_3",
               "newton_1_rev", "newton_2", "newton_4", "newton_5_blk", "dyad"]


def _kin_stack_source(name, real="double"):
    macros, stub = _device(name)
    files = ["hg_linalg.h", "hg_rotate.h", "hg_kin.h"]
    after = ["hg_dyad.h"] if macros["NDYAD"] else []
    return (_prelude(real, macros) + stub + REGRESSOR + _includes(*files, *after, "hg_kin_eval.h", "hg_reference.h")
            + KIN_WRAPPERS)


class Kin:
    """A compiled test device: kin_eval's outputs unpacked, and the helpers called at q."""

    def __init__(self, lib):
        self.lib = lib
        sizes = np.zeros(5, dtype=np.int32)
        lib.t_sizes(sizes.ctypes.data_as(ctypes.POINTER(I)))
        self.nt, self.nq, self.nx, self.nd1, self.nkin = (int(v) for v in sizes)

    def qp(self, qp=None):
        return _arr(np.zeros(self.nd1) if qp is None else qp)

    def eval(self, q, qp=None, tol=1e-13, iter=50, det_min=0.0):
        o, qp = np.zeros(self.nkin), self.qp(qp)
        rc = self.lib.t_kin_eval(_p(_arr(q)), _p(qp), D(tol), I(iter), D(det_min), _p(o))
        nt, nq, nx, nd1 = self.nt, self.nq, self.nx, self.nd1
        out, n = {}, 0
        for key, shape in (("qt", (nt,)), ("s", (nt,)), ("c", (nt,)), ("S", (nt, nq)), ("Jt", (nx, nt)),
                           ("J", (nx, nq)), ("x", (nx,)), ("Jinv", (nx, nq)), ("Pinv", (nd1, nd1)), ("detJ", ())):
            size = int(np.prod(shape))
            out[key] = o[n:n + size].reshape(shape) if shape else o[n]
            n += size
        out["qp"] = qp
        return rc, out

    def j_solve(self, q, b, transpose=False, qp=None):
        b = _arr(b)
        assert self.lib.t_j_solve(_p(_arr(q)), _p(self.qp(qp)), I(int(transpose)), _p(b)) == 0
        return b

    def sdot(self, q, qd, v, qp=None):
        qd_t, v_t, out = np.zeros(self.nt), np.zeros(self.nt), np.zeros(self.nt)
        assert self.lib.t_sdot(_p(_arr(q)), _p(self.qp(qp)), _p(_arr(qd)), _p(_arr(v)), _p(qd_t), _p(v_t), _p(out)) == 0
        return qd_t, v_t, out

    def joint_reference(self, q, qd, xdr, xddr, qp=None):
        outs = [np.zeros(self.nt) for _ in range(3)] + [np.zeros(self.nq)]
        rc = self.lib.t_joint_reference(_p(_arr(q)), _p(self.qp(qp)), _p(_arr(qd)), _p(_arr(xdr)), _p(_arr(xddr)),
                                        *(_p(a) for a in outs))
        assert rc == 0
        return outs

    def device_regressor(self, q, qd_t, qdr_t, qddr_t, qp=None):
        Yq = np.full(self.nq * 2, 5.0)
        assert self.lib.t_device_regressor(_p(_arr(q)), _p(self.qp(qp)), _p(_arr(qd_t)), _p(_arr(qdr_t)),
                                           _p(_arr(qddr_t)), _p(Yq)) == 0
        return Yq.reshape(self.nq, 2)

    def hand_columns(self, q, xdr, xddr, nh):
        yh = np.zeros(nh)
        assert self.lib.t_hand_columns(_p(_arr(q)), _p(self.qp()), _p(_arr(xdr)), _p(_arr(xddr)), _p(yh)) == 0
        return yh


@pytest.fixture(scope="module")
def kin(tmp_path_factory):
    if shutil.which(CC) is None:
        pytest.skip(f"no C compiler ({CC!r} not found)")
    return lambda name: Kin(_compile(tmp_path_factory, f"kin-{name}", _kin_stack_source(name)))


def _tree_regressor(qt, qd_t, qdr_t, qddr_t):
    """numpy version of the REGRESSOR stub (NT x 2)."""
    return np.stack([qddr_t + qt * qd_t, 2 * qddr_t + qt * qd_t * qdr_t], axis=1)


def _arm(q):
    L1, L2 = 0.7, 0.5
    a, b = q[0], q[0] + q[1]
    x = np.array([L1 * np.cos(a) + L2 * np.cos(b), L1 * np.sin(a) + L2 * np.sin(b)])
    J = np.array([[-L1 * np.sin(a) - L2 * np.sin(b), -L2 * np.sin(b)],
                  [L1 * np.cos(a) + L2 * np.cos(b), L2 * np.cos(b)]])
    return x, J


def _fd(f, q, dq, h=1e-6):
    """Directional derivative of f at q along dq by central differences."""
    return (f(q + h * dq) - f(q - h * dq)) / (2 * h)


@needs_cc
def test_serial_arm(kin):
    k, rng = kin("arm"), np.random.default_rng(1000)
    for _ in range(20):
        q = rng.uniform(-2, 2, 2)
        q[1] = rng.choice([-1, 1]) * rng.uniform(0.3, 2.5)      # away from the stretched-out singularity
        rc, o = k.eval(q)
        x, J = _arm(q)
        assert rc == 0
        np.testing.assert_allclose(o["s"], np.sin(q), atol=1e-15)
        np.testing.assert_allclose(o["c"], np.cos(q), atol=1e-15)
        np.testing.assert_allclose(o["x"], x, atol=1e-14)
        np.testing.assert_allclose(o["J"], J, atol=1e-14)
        np.testing.assert_allclose(o["S"], np.eye(2), atol=0)
        np.testing.assert_allclose(o["Jinv"], np.linalg.inv(J), rtol=1e-12, atol=1e-12)
        assert o["detJ"] == pytest.approx(abs(np.linalg.det(J)), rel=1e-12)
        b = rng.normal(size=2)
        np.testing.assert_allclose(k.j_solve(q, b), np.linalg.solve(J, b), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(k.j_solve(q, b, transpose=True), np.linalg.solve(J.T, b), rtol=1e-12, atol=1e-12)
        # references: qd_r = J^-1 xd_r, qdd_r = J^-1 (xdd_r - Jdot qd_r); serial: tree = joint, Sdot = 0
        qd, xdr, xddr = rng.normal(size=(3, 2))
        qd_t, qdr_t, qddr_t, qdr = k.joint_reference(q, qd, xdr, xddr)
        Jdot = _fd(lambda z: _arm(z)[1], q, qd)
        qdr_np = np.linalg.solve(J, xdr)
        np.testing.assert_allclose(qdr, qdr_np, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(qd_t, qd, atol=0)
        np.testing.assert_allclose(qdr_t, qdr_np, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(qddr_t, np.linalg.solve(J, xddr - Jdot @ qdr_np), rtol=1e-7, atol=1e-7)
        _, _, sd = k.sdot(q, qd, xdr)
        assert np.all(sd == 0.0)
        Yq = k.device_regressor(q, qd_t, qdr_t, qddr_t)
        np.testing.assert_allclose(Yq, _tree_regressor(q, qd_t, qdr_t, qddr_t), rtol=1e-14)
        # hand columns: kinds 0, 1, 2, 3 on axes 0, 1, 1, 0
        yh = k.hand_columns(q, xdr, xddr, 4)
        np.testing.assert_allclose(yh, [xddr[0], xdr[1], x[1], -1.0], atol=1e-14)


@needs_cc
def test_serial_arm_singular_and_det_min(kin):
    k = kin("arm")
    assert k.eval([0.3, 0.0], det_min=1e-12)[0] == 3                  # stretched out: det J = L1 L2 sin q1 = 0
    q = np.array([0.3, 1e-3])
    det = abs(np.linalg.det(_arm(q)[1]))
    assert k.eval(q, det_min=0.5 * det)[0] == 0 and k.eval(q, det_min=2 * det)[0] == 3
    assert k.eval([np.nan, 0.5])[0] == 3                               # NaN J: a NaN determinant counts as 0


@needs_cc
@pytest.mark.parametrize("n", [1, 2, 3, 4, 6])
def test_linear_maps(kin, n):
    """J = A: the adjugate path (n <= 3) and the LU path (n > 3) of kin_eval, j_solve and j_solve_T."""
    k, rng = kin(f"linear_{n}"), np.random.default_rng(1100 + n)
    for _ in range(10):
        A = _well_conditioned(rng, n)
        k.lib.t_set_A(_p(_arr(A)))
        q = rng.normal(size=n)
        rc, o = k.eval(q)
        assert rc == 0
        np.testing.assert_allclose(o["x"], A @ q, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(o["Jinv"], np.linalg.inv(A), rtol=1e-12, atol=1e-12)
        assert o["detJ"] == pytest.approx(abs(np.linalg.det(A)), rel=1e-12)
        b = rng.normal(size=n)
        np.testing.assert_allclose(k.j_solve(q, b), np.linalg.solve(A, b), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(k.j_solve(q, b, transpose=True), np.linalg.solve(A.T, b), rtol=1e-12, atol=1e-12)
        xdr, xddr = rng.normal(size=(2, n))
        _, qdr_t, qddr_t, qdr = k.joint_reference(q, np.zeros(n), xdr, xddr)
        np.testing.assert_allclose(qdr, np.linalg.solve(A, xdr), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(qddr_t, np.linalg.solve(A, xddr), rtol=1e-12, atol=1e-12)
    A = rng.integers(-3, 4, size=(n, n)).astype(float)
    A[:, 0] = 0.0
    k.lib.t_set_A(_p(_arr(A)))
    assert k.eval(np.zeros(n))[0] == 3                                  # singular J


@needs_cc
def test_joint_space_device_has_identity_solves(kin):
    k, rng = kin("joint_3"), np.random.default_rng(1200)
    k.lib.t_set_A(_p(_arr(_well_conditioned(rng, 3))))
    q, b = rng.normal(size=(2, 3))
    rc, o = k.eval(q)
    assert rc == 0 and o["detJ"] == 1.0
    assert np.all(k.j_solve(q, b) == b) and np.all(k.j_solve(q, b, transpose=True) == b)


#: newton_5_blk: the equations and passive joints {0, 3} and {1, 2, 4} form the two blocks of Phi_p
NEWTON_BLOCKS = ([0, 3], [1, 2, 4])


def _newton_setup(name, rng):
    nd, rev = int(name.split("_")[1]), name.endswith("rev")
    if rev:
        M, w = np.zeros((1, 1)), np.array([0.6])
    else:
        B, K = rng.normal(size=(2, nd, nd))
        # symmetric part positive definite (one root), plus a skew part: Phi_p is not symmetric
        M, w = B @ B.T / nd + np.eye(nd) + 0.5 * (K - K.T), rng.uniform(0.3, 1.0, nd)
        if name.endswith("blk"):   # zero outside the blocks (each diagonal block keeps its PD symmetric part)
            mask = np.zeros((nd, nd), dtype=bool)
            for b in NEWTON_BLOCKS:
                mask[np.ix_(b, b)] = True
            M = np.where(mask, M, 0.0)
    return nd, rev, M, w


def _newton_passive(q0, M, w, rev):
    """The passive coordinates by scipy (one root: PD Jacobian; the revolute one by arcsin)."""
    if rev:
        return np.arcsin(w * q0)
    phi = lambda p: M @ p + 0.1 * p ** 3 - w * q0
    sol = scipy.optimize.root(phi, np.zeros(len(w)), jac=lambda p: M + np.diag(0.3 * p ** 2), tol=1e-14)
    assert np.abs(phi(sol.x)).max() < 1e-15
    return sol.x


def _newton_S(q0, M, w, rev):
    """S = d qt / d q0 = [1; -Phi_p^-1 Phi_a] by the implicit-function theorem (numpy)."""
    p = _newton_passive(q0, M, w, rev)
    phi_p = np.diag(np.cos(p)) if rev else M + np.diag(0.3 * p ** 2)
    return np.concatenate([[1.0], np.linalg.solve(phi_p, w)]), phi_p


@needs_cc
@pytest.mark.parametrize("name", ["newton_1_rev", "newton_2", "newton_4", "newton_5_blk"])
def test_closed_chain_newton(kin, name):
    """Newton's method on the closure (with rotate for the revolute passive joint), Phi_p inverted (ND <= 3),
    LU-factored (ND = 4) or inverted block by block (ND = 5, two blocks whose joints interleave), S, J,
    tree_vel, sdot and device_regressor, against scipy and finite differences."""
    k, rng = kin(name), np.random.default_rng(1300 + len(name))
    nd, rev, M, w = _newton_setup(name, rng)
    k.lib.t_set_closure(_p(_arr(M)), _p(_arr(w)))
    for q0 in rng.uniform(-1, 1, 8):
        q = np.array([q0])
        rc, o = k.eval(q, tol=1e-13)
        assert rc == 0
        p = _newton_passive(q0, M, w, rev)
        S, phi_p = _newton_S(q0, M, w, rev)
        np.testing.assert_allclose(o["qt"], np.concatenate([[q0], p]), atol=1e-12)
        np.testing.assert_allclose(o["qp"], p, atol=1e-12)
        if rev:                                  # (s, c) kept by exact rotations, not recomputed
            np.testing.assert_allclose([o["s"][1], o["c"][1]], [np.sin(p[0]), np.cos(p[0])], atol=1e-14)
        np.testing.assert_allclose(o["Pinv"], np.linalg.inv(phi_p), rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(o["S"][:, 0], S, rtol=1e-10, atol=1e-10)
        Jt = np.arange(1, nd + 2)
        np.testing.assert_allclose(o["J"][0, 0], Jt @ S, rtol=1e-10)
        np.testing.assert_allclose(o["x"][0], Jt @ np.concatenate([[q0], p]), rtol=1e-12, atol=1e-12)
        # warm start at the solution: converged without an update; from the assembly with no update: no closure
        assert k.eval(q, qp=p, iter=0)[0] == 0 and (k.eval(q, iter=0)[0] == 3) == (abs(q0) * w.max() > 1e-13)
        # tree velocities and Sdot v = d/dt(S) v along qd, by central differences of the numpy S
        qd, v = rng.normal(size=(2, 1))
        qd_t, v_t, sd = k.sdot(q, qd, v)
        np.testing.assert_allclose(qd_t, S * qd[0], rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(v_t, S * v[0], rtol=1e-10, atol=1e-10)
        sd_np = _fd(lambda z: _newton_S(z[0], M, w, rev)[0], q, qd) * v[0]
        np.testing.assert_allclose(sd, sd_np, rtol=1e-6, atol=1e-7)
        # Y_q = S^T Y_t
        qdr_t, qddr_t = rng.normal(size=(2, nd + 1))
        Yq = k.device_regressor(q, qd_t, qdr_t, qddr_t)
        np.testing.assert_allclose(Yq, S[None, :] @ _tree_regressor(o["qt"], qd_t, qdr_t, qddr_t), rtol=1e-10,
                                   atol=1e-10)
        # references: x = Jt qt, so Jdot qd_r = Jt Sdot qd_r; qdd_r tree = S qdd_r + Sdot qd_r
        xdr, xddr = rng.normal(size=(2, 1))
        qd_t, qdr_t, qddr_t, qdr = k.joint_reference(q, qd, xdr, xddr)
        J = Jt @ S
        sd_r = _fd(lambda z: _newton_S(z[0], M, w, rev)[0], q, qd) * (xdr[0] / J)
        qddr = (xddr[0] - Jt @ sd_r) / J
        np.testing.assert_allclose(qdr, xdr / J, rtol=1e-10)
        np.testing.assert_allclose(qdr_t, S * xdr[0] / J, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(qddr_t, S * qddr + sd_r, rtol=1e-6, atol=1e-7)
    assert k.eval(np.array([np.inf]))[0] == 3                            # infinite residual


@needs_cc
def test_the_warm_start_predictor(kin):
    """out = last + T rate where on and |T rate| < 0.02 (element by element), else last; off: last."""
    k = kin("newton_2")
    last, rate, out = _arr([0.5, -0.2]), _arr([3.0, 100.0]), np.zeros(2)
    k.lib.t_predict_start(I(2), _p(last), _p(rate), D(1e-3), I(1), _p(out))
    np.testing.assert_array_equal(out, [0.5 + 3e-3, -0.2])     # 0.1 rad in one sample: not followed
    k.lib.t_predict_start(I(2), _p(last), _p(rate), D(1e-3), I(0), _p(out))
    np.testing.assert_array_equal(out, [0.5, -0.2])


@needs_cc
def test_closed_chain_newton_nan_residual(kin):
    """A NaN residual with a finite Phi_p and J faults (the running max keeps the NaN)."""
    k = kin("newton_2")
    k.lib.t_set_closure(_p(_arr(np.eye(2))), _p(_arr([0.5, 0.5])))
    assert k.eval(np.array([np.nan]))[0] == 3


def _dyad_tree(q, geo=GEOMETRY):
    """(q0, q1, pa, pb) and S = d qt / d q of the dyad device, from the circle intersection and the
    implicit-function theorem (numpy)."""
    oa, ob, p = _dyad_point(q, geo)
    ra, rb = geo[3], geo[4]
    pa, pb = np.arctan2(*(p - oa)[::-1]), np.arctan2(*(p - ob)[::-1])
    La, Lb = geo[0], geo[1]
    phi_a = np.array([[-La * np.sin(q[0]), Lb * np.sin(q[1])], [La * np.cos(q[0]), -Lb * np.cos(q[1])]])
    phi_p = np.array([[-ra * np.sin(pa), rb * np.sin(pb)], [ra * np.cos(pa), -rb * np.cos(pb)]])
    S = np.vstack([np.eye(2), -np.linalg.solve(phi_p, phi_a)])
    return np.array([q[0], q[1], pa, pb]), S, phi_p, p


def _dyad_J(q, geo=GEOMETRY):
    """J = J_t S of the dyad device (numpy)."""
    qt, S, _, _ = _dyad_tree(q, geo)
    La, ra = geo[0], geo[3]
    Jt = np.array([[-La * np.sin(qt[0]), 0, -ra * np.sin(qt[2]), 0], [La * np.cos(qt[0]), 0, ra * np.cos(qt[2]), 0]])
    return Jt @ S


@needs_cc
def test_closed_chain_dyad(kin):
    """kin_eval's closed-form path (dyad_solve, dev_closure_q, passive_factor, atan2 for qp) and sdot."""
    k, rng = kin("dyad"), np.random.default_rng(1400)
    k.lib.t_set_geometry(_p(GEOMETRY.copy()))
    for q in rng.uniform([1.5, 0.5], [2.3, 1.3], size=(10, 2)):
        rc, o = k.eval(q)
        assert rc == 0
        qt, S, phi_p, p = _dyad_tree(q)
        np.testing.assert_allclose(o["qp"], qt[2:], atol=1e-12)
        np.testing.assert_allclose(o["x"], p, atol=1e-12)
        np.testing.assert_allclose(o["Pinv"], np.linalg.inv(phi_p), rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(o["S"], S, rtol=1e-10, atol=1e-10)
        J_fd = np.stack([_fd(lambda z: _dyad_point(z, GEOMETRY)[2], q, e) for e in np.eye(2)], axis=1)
        np.testing.assert_allclose(o["J"], J_fd, atol=1e-8)
        qd, v = rng.normal(size=(2, 2))
        qd_t, v_t, sd = k.sdot(q, qd, v)
        np.testing.assert_allclose(qd_t, S @ qd, rtol=1e-10, atol=1e-10)
        sd_np = _fd(lambda z: _dyad_tree(z)[1], q, qd) @ v
        np.testing.assert_allclose(sd, sd_np, rtol=1e-6, atol=1e-7)
        # references: qd_r = J^-1 xd_r, qdd_r = J^-1 (xdd_r - Jdot qd_r), tree: S qdd_r + Sdot qd_r
        xdr, xddr = rng.normal(size=(2, 2))
        qd_t, qdr_t, qddr_t, qdr = k.joint_reference(q, qd, xdr, xddr)
        J = _dyad_J(q)
        qdr_np = np.linalg.solve(J, xdr)
        qddr_np = np.linalg.solve(J, xddr - _fd(_dyad_J, q, qd) @ qdr_np)
        np.testing.assert_allclose(qdr, qdr_np, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(qdr_t, S @ qdr_np, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(qddr_t, S @ qddr_np + _fd(lambda z: _dyad_tree(z)[1], q, qd) @ qdr_np,
                                   rtol=1e-6, atol=1e-6)
    assert k.eval(np.array([np.pi, 0.0]))[0] == 3                       # out of reach



# ---------------------------------------------------------------------------------------------------------------
# hg_motors.h: a closed chain with coordinates (q0, q2) and motors (q1, q2); the closure
# Phi = sin q1 - 0.5 sin q0 - 0.2 q0 - 0.3 sin q2 = 0 fixes q0 given the motors (fk_index = {0})

MOTOR_MACROS = dict(NT=3, NQ=2, NX=2, ND=1, ND1=1, CLOSED=1, NDYAD=0, MOTORS=1, HG_DET_JA_REF="HG_R(2.0)")
MOTOR_DEVICE = r"""
#include <stddef.h>
static const int is_revolute[NT] = { 1, 1, 1 };
static const hg_real assembly[NT] = { HG_R(0.1), HG_R(0.2), HG_R(0.3) };
static const int ind_index[NQ] = { 0, 2 };
static const int motor_index[NQ] = { 1, 2 };
static const int fk_index[ND1] = { 0 };
static void dev_closure(const hg_real *qt, const hg_real *s, const hg_real *c, hg_real *phi, hg_real *phi_q)
{
    phi[0] = s[1] - HG_R(0.5) * s[0] - HG_R(0.2) * qt[0] - HG_R(0.3) * s[2];
    phi_q[0] = -HG_R(0.5) * c[0] - HG_R(0.2);
    phi_q[1] = c[1];
    phi_q[2] = -HG_R(0.3) * c[2];
}
"""
MOTOR_WRAPPERS = r"""
int t_motor_coordinates(const hg_real *qa, hg_real *qfk, hg_real tol, int iter, hg_real *q)
{ return motor_coordinates(qa, qfk, tol, iter, q); }
int t_motor_jacobian(const hg_real *S, hg_real det_min, hg_real *Jainv)
{
    kin_t k = {0};
    for (int i = 0; i < NT * NQ; ++i) k.S[i] = S[i];
    return motor_jacobian(&k, det_min, Jainv);
}
void t_motor_velocities(const hg_real *Jainv, const hg_real *qda, hg_real *qd) { motor_velocities(Jainv, qda, qd); }
void t_motor_torques_from(const hg_real *Jainv, hg_real *tau) { motor_torques_from(Jainv, tau); }
double t_inverse_n(const hg_real *A, hg_real *Ainv) { return (double)inverse_n(1, A, Ainv); }   /* compiled: used */
"""


def _motors_source(real="double"):
    return (_prelude(real, MOTOR_MACROS) + MOTOR_DEVICE
            + _includes("hg_linalg.h", "hg_rotate.h", "hg_kin.h", "hg_motors.h") + MOTOR_WRAPPERS)


@needs_cc
def test_motors_closure_jacobian_and_virtual_work(tmp_path_factory):
    """motor_coordinates against scipy's root of the closure; J_a^-1 against numpy's inverse of the motors' rows
    of S (and its scaled singularity test); velocities and torques against J_a^-1 qd_a and J_a^-T tau, whose power
    equals the motors' (virtual work)."""
    lib = _compile(tmp_path_factory, "motors", _motors_source())
    rng = np.random.default_rng(5)
    for _ in range(20):
        qa = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.5, 0.5)])   # q0 in the monotone part, |q0| < 1.9
        def phi(q0, qa=qa):
            return np.sin(qa[0]) - 0.5 * np.sin(q0) - 0.2 * q0 - 0.3 * np.sin(qa[1])

        want = scipy.optimize.brentq(phi, -1.9, 1.9, xtol=1e-15)
        qfk, q = _arr([0.1]), np.zeros(2)
        assert lib.t_motor_coordinates(_p(_arr(qa)), _p(qfk), D(1e-13), I(50), _p(q)) == 0
        assert q == pytest.approx([want, qa[1]], abs=1e-12) and qfk[0] == pytest.approx(want, abs=1e-12)
        c0, c1, c2 = np.cos(want), np.cos(qa[0]), np.cos(qa[1])
        S = np.array([[1.0, 0.0], [(0.5 * c0 + 0.2) / c1, 0.3 * c2 / c1], [0.0, 1.0]])   # d (q0, q1, q2) / d (q0, q2)
        Jainv = np.zeros(4)
        assert lib.t_motor_jacobian(_p(_arr(S.ravel())), D(0.0), _p(Jainv)) == 0
        np.testing.assert_allclose(Jainv.reshape(2, 2), np.linalg.inv(S[[1, 2]]), rtol=1e-13, atol=1e-14)
        det = abs(np.linalg.det(S[[1, 2]]))
        assert lib.t_motor_jacobian(_p(_arr(S.ravel())), D(det / 2.0 * 1.001), _p(np.zeros(4))) == 3   # REF = 2
        assert lib.t_motor_jacobian(_p(_arr(S.ravel())), D(float("nan")), _p(np.zeros(4))) == 3
        qda, qd = rng.normal(size=2), np.zeros(2)
        lib.t_motor_velocities(_p(Jainv), _p(_arr(qda)), _p(qd))
        np.testing.assert_allclose(S[[1, 2]] @ qd, qda, rtol=1e-12, atol=1e-13)
        tau = rng.normal(size=2)
        tau_a = _arr(tau)
        lib.t_motor_torques_from(_p(Jainv), _p(tau_a))
        assert tau_a @ qda == pytest.approx(tau @ qd, rel=1e-12, abs=1e-13)
    # no closure: sin q1 = 1 needs 0.5 sin q0 + 0.2 q0 = 1 - 0.3 sin q2, which Newton from 0.1 reaches; a NaN does not
    assert lib.t_motor_coordinates(_p(_arr([np.nan, 0.0])), _p(_arr([0.1])), D(1e-13), I(50), _p(np.zeros(2))) == 3
    assert lib.t_motor_coordinates(_p(_arr([0.3, 0.2])), _p(_arr([0.1])), D(1e-13), I(0), _p(np.zeros(2))) == 3


# ---------------------------------------------------------------------------------------------------------------
# hg_legs.h: the coefficients of every closed form are set from Python (the generated dev_leg_* of a device are
# tested with the delta, tests/test_delta.py); here solve_cs against the unit circle and its branch, leg_solve's
# order of the three stages, and leg_forward against a point built to lie on three spheres

LEG_MACROS = dict(NT=9, NQ=3, NX=3, ND=6, ND1=6, NDYAD=2, NLEG=2, LEG_FORWARD=1)
LEG_DEVICE = r"""
static const int ind_index[NQ] = { 0, 1, 2 };
static const int is_revolute[NT] = { 0, 0, 0, 1, 1, 1, 1, 1, 1 };
static const int motor_index[NQ] = { 3, 4, 5 };
static const int leg_hip[NLEG] = { 3, 4 }, leg_kc[NLEG] = { 5, 6 }, leg_kb[NLEG] = { 7, 8 };
static hg_real leg_sigma_h[NLEG] = { HG_R(1.0), HG_R(-1.0) }, leg_sigma_c[NLEG] = { HG_R(-1.0), HG_R(1.0) };
static hg_real leg_rod2[3], leg_sigma_f, leg_binv[9], centre0[9], coef[18];
void t_set(const hg_real *rod2, hg_real sigma, const hg_real *binv, const hg_real *z0, const hg_real *h)
{
    for (int i = 0; i < 3; ++i) leg_rod2[i] = rod2[i];
    leg_sigma_f = sigma;
    for (int i = 0; i < 9; ++i) { leg_binv[i] = binv[i]; centre0[i] = z0[i]; }
    for (int i = 0; i < 18; ++i) coef[i] = h[i];
}
/* hip stage: constants; kc stage: C shifted by the hip's cosine; kb stage: (g0, g1, rho2) scaled by kc's sine */
static void dev_leg_hip(const hg_real *qt, const hg_real *s, const hg_real *c, hg_real *h)
{
    (void)s; (void)c;
    for (int i = 0; i < 6; ++i) h[i] = coef[i] + HG_R(0.0) * qt[0];
}
static void dev_leg_kc(const hg_real *qt, const hg_real *s, const hg_real *c, hg_real *h)
{
    (void)qt; (void)s;
    for (int l = 0; l < NLEG; ++l)
        for (int k = 0; k < 3; ++k)
            h[3 * l + k] = coef[6 + 3 * l + k] + (k == 2 ? HG_R(0.1) * c[leg_hip[l]] : HG_R(0.0));
}
static void dev_leg_kb(const hg_real *qt, const hg_real *s, const hg_real *c, hg_real *h)
{
    (void)qt; (void)c;
    for (int l = 0; l < NLEG; ++l)
        for (int k = 0; k < 3; ++k) h[3 * l + k] = coef[12 + 3 * l + k] * (HG_R(2.0) + s[leg_kc[l]]);
}
/* sphere centres: z0 + 0.01 (c, s, 0) of motor l */
static void dev_leg_centre(const hg_real *s, const hg_real *c, hg_real *z)
{
    for (int l = 0; l < 3; ++l) {
        z[3 * l] = centre0[3 * l] + HG_R(0.01) * c[motor_index[l]];
        z[3 * l + 1] = centre0[3 * l + 1] + HG_R(0.01) * s[motor_index[l]];
        z[3 * l + 2] = centre0[3 * l + 2];
    }
}
"""
LEG_WRAPPERS = r"""
int t_solve_cs(hg_real A, hg_real B, hg_real C, hg_real sigma, hg_real *cs)
{ return solve_cs(A, B, C, sigma, &cs[0], &cs[1]); }
int t_leg_solve(const hg_real *qt, hg_real *s, hg_real *c)
{
    kin_t k;
    for (int i = 0; i < NT; ++i) { k.qt[i] = qt[i]; k.s[i] = HG_R(9.0); k.c[i] = HG_R(9.0); }
    const int rc = leg_solve(&k);
    for (int i = 0; i < NT; ++i) { s[i] = k.s[i]; c[i] = k.c[i]; }
    return rc;
}
int t_leg_forward(const hg_real *qa, hg_real *q) { return leg_forward(qa, q); }
"""


def _legs_source(real="double"):
    return _prelude(real, LEG_MACROS) + LEG_DEVICE + _includes("hg_kin.h", "hg_legs.h") + LEG_WRAPPERS


def _cs_of(A, B, C, sigma):
    """The textbook solution of A cos t + B sin t = C: t = atan2(B, A) + sigma acos(C / |(A, B)|)."""
    t = np.arctan2(B, A) + sigma * np.arccos(C / np.hypot(A, B))
    return np.cos(t), np.sin(t)


@needs_cc
def test_solve_cs_is_the_circle_point_on_its_branch(tmp_path_factory):
    lib = _compile(tmp_path_factory, "legs", _legs_source())
    rng = np.random.default_rng(31)
    for _ in range(200):
        A, B = rng.normal(size=2)
        C = rng.uniform(-0.99, 0.99) * np.hypot(A, B)
        for sigma in (1.0, -1.0):
            cs = np.zeros(2)
            assert lib.t_solve_cs(D(A), D(B), D(C), D(sigma), _p(cs)) == 0
            assert cs == pytest.approx(_cs_of(A, B, C, sigma), abs=1e-12)
            assert A * cs[0] + B * cs[1] == pytest.approx(C, abs=1e-13) and np.hypot(*cs) == pytest.approx(1.0)
            assert np.sign(A * cs[1] - B * cs[0]) == sigma
    for bad in ((1.0, 0.0, 1.0), (1.0, 1.0, 2.0), (0.0, 0.0, 0.0), (np.nan, 1.0, 0.0), (1.0, 1.0, np.inf)):
        assert lib.t_solve_cs(D(bad[0]), D(bad[1]), D(bad[2]), D(1.0), _p(np.zeros(2))) == 3, bad


@needs_cc
def test_leg_solve_runs_the_stages_in_order(tmp_path_factory):
    """Each stage reads the joints the stage before it solved (the kc coefficients shift with the hip's cosine,
    kb's scale with kc's sine), as the generated dev_leg_* do."""
    lib = _compile(tmp_path_factory, "legs", _legs_source())
    h = np.array([1.0, 0.5, 0.3, -0.7, 0.9, 0.2,        # hips (A, B, C) per leg
                  0.4, -1.1, 0.25, 0.8, 0.6, -0.1,      # kc (A, B, C0): C = C0 + 0.1 c_hip
                  0.6, 0.8, 1.0, -0.28, 0.96, 1.0])     # kb (g0, g1, rho2) * (2 + s_kc)
    lib.t_set(_p(_arr([1.0, 1.0, 1.0])), D(1.0), _p(_arr(np.eye(3).ravel())), _p(np.zeros(9)), _p(_arr(h)))
    s, c = np.zeros(9), np.zeros(9)
    qt = _arr([0.01, -0.02, 0.1, 0, 0, 0, 0, 0, 0])
    assert lib.t_leg_solve(_p(qt), _p(s), _p(c)) == 0
    assert (s[:3], c[:3]) == (pytest.approx(0.0), pytest.approx(1.0))    # prismatic coordinates
    for l_, (sh, sc) in enumerate(((1.0, -1.0), (-1.0, 1.0))):
        hip, kc, kb = 3 + l_, 5 + l_, 7 + l_
        assert (c[hip], s[hip]) == pytest.approx(_cs_of(*h[3 * l_:3 * l_ + 3], sh), abs=1e-14)
        A, B, C0 = h[6 + 3 * l_:9 + 3 * l_]
        assert (c[kc], s[kc]) == pytest.approx(_cs_of(A, B, C0 + 0.1 * c[hip], sc), abs=1e-14)
        g0, g1, rho2 = h[12 + 3 * l_:15 + 3 * l_] * (2.0 + s[kc])
        assert (c[kb], s[kb]) == pytest.approx((g0 / rho2, g1 / rho2), abs=1e-14)
    for bad, where in ((1.5, 2), (1.5, 8), (np.nan, 0), (0.0, 14)):   # no hip, no kc, NaN, rho2 = 0
        hb = h.copy()
        hb[where] = bad
        lib.t_set(_p(_arr([1.0, 1.0, 1.0])), D(1.0), _p(_arr(np.eye(3).ravel())), _p(np.zeros(9)), _p(_arr(hb)))
        assert lib.t_leg_solve(_p(qt), _p(s), _p(c)) == 3, (bad, where)


@needs_cc
@pytest.mark.parametrize("sigma", [1.0, -1.0])
def test_leg_forward_is_the_three_sphere_intersection(tmp_path_factory, sigma):
    """A point y is put on three spheres about the centres (radii from it); leg_forward returns B^-1 y on the
    side sigma, and 3 where the spheres do not meet or the centres are on a line."""
    lib = _compile(tmp_path_factory, "legs", _legs_source())
    rng = np.random.default_rng(32)
    z0 = np.array([[0.1, 0.0, 0.0], [-0.05, 0.087, 0.0], [-0.05, -0.087, 0.0]])
    Binv = _well_conditioned(rng, 3)
    for _ in range(50):
        qa = rng.uniform(-1.0, 1.0, 3)
        z = z0 + 0.01 * np.column_stack([np.cos(qa), np.sin(qa), np.zeros(3)])
        n = np.cross(z[1] - z[0], z[2] - z[0])
        y = z.mean(axis=0) + rng.normal(size=3) * 0.02 + sigma * rng.uniform(0.05, 0.15) * n / np.linalg.norm(n)
        rod2 = ((y - z) ** 2).sum(axis=1)
        lib.t_set(_p(_arr(rod2)), D(sigma), _p(_arr(Binv.ravel())), _p(_arr(z0.ravel())), _p(np.zeros(18)))
        q = np.zeros(3)
        assert lib.t_leg_forward(_p(_arr(qa)), _p(q)) == 0
        np.testing.assert_allclose(q, Binv @ y, atol=1e-12)
    lib.t_set(_p(_arr([1e-4] * 3)), D(sigma), _p(_arr(Binv.ravel())), _p(_arr(z0.ravel())), _p(np.zeros(18)))
    assert lib.t_leg_forward(_p(_arr(qa)), _p(q)) == 3                      # radii too short to meet
    line = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.2, 0.0, 0.0]])
    lib.t_set(_p(_arr([1.0] * 3)), D(sigma), _p(_arr(Binv.ravel())), _p(_arr(line.ravel())), _p(np.zeros(18)))
    assert lib.t_leg_forward(_p(_arr([np.pi / 2, np.pi / 2, np.pi / 2])), _p(q)) == 3   # centres on a line
    assert lib.t_leg_forward(_p(_arr([np.nan, 0.0, 0.0])), _p(q)) == 3


# ---------------------------------------------------------------------------------------------------------------
# every runtime file: compiles as float too, documents what it provides, and is what the generated source holds

SOURCES = {
    "hg_linalg.h": [lambda r, c=c: _linalg_source(c, r) for c in LINALG_CONFIGS],
    "hg_finite.h": [_finite_source],
    "hg_rotate.h": [_rotate_source],
    "hg_kin.h": [_kin_source],
    "hg_dyad.h": [_dyad_source],
    "hg_kin_eval.h": [lambda r, n=n: _kin_stack_source(n, r) for n in KIN_DEVICES],
    "hg_reference.h": [lambda r: _kin_stack_source("arm", r)],
    "hg_motors.h": [_motors_source],
    "hg_legs.h": [_legs_source],
}


def test_every_runtime_file_has_a_driver():
    assert sorted(SOURCES) == sorted(runtime_sources())


@needs_cc
@pytest.mark.parametrize("name", sorted(SOURCES))
def test_compiles_with_float(tmp_path_factory, name):
    for i, source in enumerate(SOURCES[name]):
        _compile(tmp_path_factory, f"{name[:-2]}-{i}", source("float"), real="float")


@pytest.mark.parametrize("name", sorted(SOURCES))
def test_header_comment(name):
    """The header names the file and every function it defines, says what it expects and that it never
    allocates; the body (what the generated source receives) starts right after it."""
    with open(os.path.join(RUNTIME, name), encoding="utf-8") as fh:
        text = fh.read()
    head, body = text.split(RUNTIME_BODY + "\n")
    assert head.startswith(f"/* {name} -- ") and head.rstrip().endswith("*/") and head.count("*/") == 1
    assert "Never allocates" in head and "The including file defines:" in head and "NaN/Inf" in head
    for fn in re.findall(r"^static (?:inline )?\w+ (\w+)\(", body, re.M):
        assert f"{fn}(" in head, f"{name}: {fn} not described in the header comment"
    assert runtime_sources()[name] + "\n" == body


def test_generated_source_holds_the_runtime_bodies():
    """The checked-in generated sources contain the runtime bodies verbatim (hg_dyad.h only for devices with
    planar closed-form loops, hg_legs.h only for the delta's legs, hg_motors.h only where the motors are not the
    coordinates), in the order of the runtime files in source.c.j2."""
    gen = os.path.join(os.path.dirname(__file__), "..", "generated")
    order = ["hg_linalg.h", "hg_rotate.h", "hg_finite.h", "hg_kin.h", "hg_dyad.h", "hg_legs.h", "hg_kin_eval.h",
             "hg_motors.h", "hg_reference.h"]
    bodies = runtime_sources()
    assert sorted(order) == sorted(bodies)
    for d in ("pantograph_admittance", "puma560_admittance", "hapkit_admittance", "delta3_admittance"):
        c_file = [f for f in os.listdir(os.path.join(gen, d)) if f.endswith(".c") and f != "example_main.c"][0]
        with open(os.path.join(gen, d, c_file), encoding="utf-8") as fh:
            src = fh.read()
        at = [src.find(bodies[n]) for n in order]
        present = [a >= 0 for a in at]
        pantograph, delta = d.startswith("pantograph"), d.startswith("delta3")
        assert present == [True] * 4 + [pantograph, delta, True, delta, True], d
        positions = [a for a in at if a >= 0]
        assert positions == sorted(positions)
