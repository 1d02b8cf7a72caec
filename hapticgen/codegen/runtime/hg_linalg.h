/* hg_linalg.h -- small dense linear algebra of the generated controllers (hapticgen runtime).
 *
 * Provides (static functions; matrices row-major, n x n with n <= 6 in use):
 *   solve(n, A, B, m)          A X = B in place (B n x m) by Gaussian elimination with partial pivoting;
 *                              always compiled (the plant's forward dynamics);
 *   lu_factor(n, A, piv)       P A = L U in place, whole rows swapped (piv[k]: the row swapped with k);
 *   lu_solve(n, LU, piv, b)    b <- A^-1 b from the factors of lu_factor;
 *                              both if (HAS_TASK && NX > 3) || (CLOSED && ND > 3 && NBLK == 1);
 *   lu_solve_T(n, LU, piv, b)  b <- A^-T b from the same factors; if HAS_TASK && NX > 3;
 *   inverse_n(n, A, Ainv)      Ainv = A^-1 for n = 1, 2, 3 by the adjugate (one division);
 *                              if (HAS_TASK && NX <= 3) || (CLOSED && (ND <= 3 || NBLK > 1)) || (MOTORS && NQ <= 3).
 * lu_factor, lu_solve and lu_solve_T unroll n == 2 (n is a compile-time constant at every call).
 *
 * The including file defines: the type hg_real (float or double); HG_R(x), a cast to hg_real; HG_FABS, fabs or
 * fabsf of <math.h>; and the integer macros HAS_TASK, NX, CLOSED, ND, NBLK (and MOTORS, NQ where motors are
 * declared), which only select the functions compiled
 * (each is compiled exactly where the generated code calls it, so -Wunused-function stays quiet).
 *
 * Never allocates: the work is done in place in the caller's arrays.
 * Singular input: solve, lu_factor and inverse_n return the product of the pivots' magnitudes (|det A| up to
 * rounding) and exactly 0 when a pivot (for inverse_n: the determinant) is zero or NaN; then solve and lu_factor
 * leave A (and B) partly eliminated and inverse_n does not write Ainv.  The callers test the return value
 * (> 0, or > det_min) before they use the result; lu_solve and lu_solve_T must only be given factors for which
 * lu_factor returned non-zero.
 * NaN/Inf: a NaN entry anywhere in A makes solve, lu_factor and inverse_n return 0 (a NaN never wins the pivot
 * search and is carried by the elimination into a later pivot; the adjugate's determinant is NaN).  Inf entries
 * are not detected: the return value can be +Inf and the solution non-finite.  NaN/Inf in B or b propagate into
 * the solution.  The generated code checks its inputs (all_finite) and its outputs (zero_sum) instead.
 */
/* HG_RUNTIME_BODY: the lines below are copied verbatim into the generated <prefix>.c */
/* Solve A X = B in place (A n x n row-major, B n x m row-major), partial pivoting.
 * Returns the product of the pivots' magnitudes (0 if singular). */
static hg_real solve(int n, hg_real *A, hg_real *B, int m)
{
    hg_real det = HG_R(1.0);
    for (int k = 0; k < n; ++k) {
        int piv = k;
        for (int i = k + 1; i < n; ++i)
            if (HG_FABS(A[i * n + k]) > HG_FABS(A[piv * n + k])) piv = i;
        if (!(HG_FABS(A[piv * n + k]) > HG_R(0.0))) return HG_R(0.0);
        if (piv != k) {
            for (int j = 0; j < n; ++j) { hg_real t = A[k * n + j]; A[k * n + j] = A[piv * n + j]; A[piv * n + j] = t; }
            for (int j = 0; j < m; ++j) { hg_real t = B[k * m + j]; B[k * m + j] = B[piv * m + j]; B[piv * m + j] = t; }
        }
        det *= HG_FABS(A[k * n + k]);
        for (int i = k + 1; i < n; ++i) {
            hg_real f = A[i * n + k] / A[k * n + k];
            for (int j = k; j < n; ++j) A[i * n + j] -= f * A[k * n + j];
            for (int j = 0; j < m; ++j) B[i * m + j] -= f * B[k * m + j];
        }
    }
    for (int k = n - 1; k >= 0; --k)
        for (int j = 0; j < m; ++j) {
            hg_real acc = B[k * m + j];
            for (int i = k + 1; i < n; ++i) acc -= A[k * n + i] * B[i * m + j];
            B[k * m + j] = acc / A[k * n + k];
        }
    return det;
}

#if (HAS_TASK && NX > 3) || (CLOSED && ND > 3 && NBLK == 1)
/* LU factorization with partial pivoting (in place); returns the product of |pivots| (0 if singular). */
static hg_real lu_factor(int n, hg_real *A, int *piv)
{
    if (n == 2) {   /* the same steps as below, unrolled (n is a compile-time constant at every call) */
        const int p = HG_FABS(A[2]) > HG_FABS(A[0]);
        piv[0] = p;
        piv[1] = 1;
        if (p) { hg_real t = A[0]; A[0] = A[2]; A[2] = t; t = A[1]; A[1] = A[3]; A[3] = t; }
        if (!(HG_FABS(A[0]) > HG_R(0.0))) return HG_R(0.0);
        A[2] /= A[0];
        A[3] -= A[2] * A[1];
        if (!(HG_FABS(A[3]) > HG_R(0.0))) return HG_R(0.0);
        return HG_FABS(A[0]) * HG_FABS(A[3]);
    }
    hg_real det = HG_R(1.0);
    for (int k = 0; k < n; ++k) {
        int p = k;
        for (int i = k + 1; i < n; ++i)
            if (HG_FABS(A[i * n + k]) > HG_FABS(A[p * n + k])) p = i;
        piv[k] = p;
        if (!(HG_FABS(A[p * n + k]) > HG_R(0.0))) return HG_R(0.0);
        if (p != k)
            for (int j = 0; j < n; ++j) { hg_real t = A[k * n + j]; A[k * n + j] = A[p * n + j]; A[p * n + j] = t; }
        det *= HG_FABS(A[k * n + k]);
        for (int i = k + 1; i < n; ++i) {
            A[i * n + k] /= A[k * n + k];
            for (int j = k + 1; j < n; ++j) A[i * n + j] -= A[i * n + k] * A[k * n + j];
        }
    }
    return det;
}

/* solve A x = b with the factors of lu_factor (P A = L U, whole rows swapped) */
static void lu_solve(int n, const hg_real *LU, const int *piv, hg_real *b)
{
    if (n == 2) {
        if (piv[0]) { const hg_real t = b[0]; b[0] = b[1]; b[1] = t; }
        b[1] -= LU[2] * b[0];
        b[1] /= LU[3];
        b[0] -= LU[1] * b[1];
        b[0] /= LU[0];
        return;
    }
    for (int k = 0; k < n; ++k)
        if (piv[k] != k) { hg_real t = b[k]; b[k] = b[piv[k]]; b[piv[k]] = t; }
    for (int k = 0; k < n; ++k)
        for (int i = k + 1; i < n; ++i) b[i] -= LU[i * n + k] * b[k];
    for (int k = n - 1; k >= 0; --k) {
        for (int i = k + 1; i < n; ++i) b[k] -= LU[k * n + i] * b[i];
        b[k] /= LU[k * n + k];
    }
}

#endif

#if HAS_TASK && NX > 3
/* solve A^T x = b with the factors of lu_factor (P A = L U) */
static void lu_solve_T(int n, const hg_real *LU, const int *piv, hg_real *b)
{
    if (n == 2) {
        b[0] /= LU[0];
        b[1] -= LU[1] * b[0];
        b[1] /= LU[3];
        b[0] -= LU[2] * b[1];
        if (piv[0]) { const hg_real t = b[0]; b[0] = b[1]; b[1] = t; }
        return;
    }
    for (int k = 0; k < n; ++k) {
        for (int i = 0; i < k; ++i) b[k] -= LU[i * n + k] * b[i];
        b[k] /= LU[k * n + k];
    }
    for (int k = n - 1; k >= 0; --k) {
        for (int i = k + 1; i < n; ++i) b[k] -= LU[i * n + k] * b[i];
    }
    for (int k = n - 1; k >= 0; --k)
        if (piv[k] != k) { hg_real t = b[k]; b[k] = b[piv[k]]; b[piv[k]] = t; }
}

#endif

#if (HAS_TASK && NX <= 3) || (CLOSED && (ND <= 3 || NBLK > 1)) || (MOTORS && NQ <= 3)
/* Ainv = A^-1 for n <= 3 (J and Phi_p) by the adjugate (one division); returns |det A| (0: singular, Ainv unset) */
static hg_real inverse_n(int n, const hg_real *A, hg_real *Ainv)
{
    if (n == 1) {
        if (!(HG_FABS(A[0]) > HG_R(0.0))) return HG_R(0.0);
        Ainv[0] = HG_R(1.0) / A[0];
        return HG_FABS(A[0]);
    }
    if (n == 2) {
        const hg_real det = A[0] * A[3] - A[1] * A[2];
        if (!(HG_FABS(det) > HG_R(0.0))) return HG_R(0.0);
        const hg_real r = HG_R(1.0) / det;
        Ainv[0] = A[3] * r; Ainv[1] = -A[1] * r; Ainv[2] = -A[2] * r; Ainv[3] = A[0] * r;
        return HG_FABS(det);
    }
    const hg_real c0 = A[4] * A[8] - A[5] * A[7], c1 = A[5] * A[6] - A[3] * A[8], c2 = A[3] * A[7] - A[4] * A[6];
    const hg_real det = A[0] * c0 + A[1] * c1 + A[2] * c2;
    if (!(HG_FABS(det) > HG_R(0.0))) return HG_R(0.0);
    const hg_real r = HG_R(1.0) / det;
    Ainv[0] = c0 * r; Ainv[1] = (A[2] * A[7] - A[1] * A[8]) * r; Ainv[2] = (A[1] * A[5] - A[2] * A[4]) * r;
    Ainv[3] = c1 * r; Ainv[4] = (A[0] * A[8] - A[2] * A[6]) * r; Ainv[5] = (A[2] * A[3] - A[0] * A[5]) * r;
    Ainv[6] = c2 * r; Ainv[7] = (A[1] * A[6] - A[0] * A[7]) * r; Ainv[8] = (A[0] * A[4] - A[1] * A[3]) * r;
    return HG_FABS(det);
}
#endif
