/* hg_kin_eval.h -- the kinematics at a configuration and the solves with its Jacobians (hapticgen runtime).
 *
 * Provides (static functions):
 *   passive_factor(phi_q, det_min, k)  Phi_p (the passive columns of phi_q) inverted (ND <= 3, or block by
 *                                      block where NBLK > 1) or LU-factored into k; 3 if its |det| <= det_min;
 *                                      compiled if CLOSED;
 *   predict_start(n, last, rate, T, on, out)  out = last + T rate, a first-order predictor of a Newton warm
 *                                      start, element by element where on and |T rate| < 0.02 (a velocity
 *                                      spike must not throw Newton's method onto another branch), else last;
 *                                      compiled if CLOSED && !NDYAD;
 *   kin_eval(q, qp, tol, iter, det_min, k)  tree coordinates, s, c, S, x, J_t, J and the inverse or factors of
 *                                      J at the independent coordinates q: the loop closure in closed form
 *                                      (NDYAD: dyad_solve, or leg_solve where NLEG) or by Newton's method
 *                                      from the warm start qp, iterated until max |Phi| <= tol, at most
 *                                      min(iter, NEWTON_ITER_MAX) updates; qp (may be NULL: start from the
 *                                      assembly configuration) receives the solved passive angles; returns
 *                                      0, or 3 (no closure, a non-finite residual, |det Phi_p| <=
 *                                      det_min HG_DET_PHI_REF or |det J| <= det_min HG_DET_J_REF, or det_min
 *                                      NaN): det_min is relative to the device's typical determinants;
 *   j_solve(k, b), j_solve_T(k, b)     b <- J^-1 b and b <- J^-T b with what kin_eval computed (identities if
 *                                      !HAS_TASK);
 *   tree_vel(k, v, t)                  t = S v (a copy for serial chains, S = I);
 *   sdot(k, qd_t, v_t, out)            out = Sdot v: zero rows for the independent joints, -Phi_p^-1
 *                                      (d Phi_q / dt) v_t for the dependent ones; returns 0.
 *
 * The including file defines: <math.h> (isfinite); hg_real; HG_R(x), HG_FABS, HG_ATAN2; the integer macros NT,
 * NQ, NX, ND, ND1, CLOSED, NDYAD, NBLK, HAS_TASK, NEWTON_ITER_MAX; the reals HG_DET_J_REF, HG_DET_PHI_REF (the scales of
 * |det J| and |det Phi_p| that det_min is relative to); static const hg_real assembly[NT] (the assembly configuration) and
 * static const int ind_index[NQ], dep_index[ND1] (if CLOSED), blk_start[NBLK + 1], blk_rows[ND], blk_cols[ND] (if
 * NBLK > 1: the blocks of Phi_p, each at most 3 x 3), is_revolute[NT]; the runtime files before this
 * one (hg_linalg.h, hg_rotate.h, hg_kin.h and, if NDYAD, hg_dyad.h or, if NLEG, hg_legs.h); and the generated
 * device functions dev_kinmat, dev_closure_dot (if CLOSED) and dev_closure (if CLOSED && !NDYAD) or
 * dev_closure_q (if NDYAD).
 *
 * Never allocates (fixed-size arrays on the stack, sized by the macros).  Singular input: kin_eval returns 3
 * when |det J| or |det Phi_p| is <= det_min (a NaN determinant counts as 0, see hg_linalg.h); the solves must
 * only follow a kin_eval that returned 0.  NaN/Inf: kin_eval does not check q (the step and
 * <prefix>_kinematics check it with all_finite first).  A non-finite closure residual (infinite, or NaN in any
 * component: the running max keeps a NaN) returns 3.
 */
/* HG_RUNTIME_BODY: the lines below are copied verbatim into the generated <prefix>.c */
#if CLOSED
/* Phi_p^-1 kept explicitly (Phi_p small, or block-diagonal with small blocks): the solves are products */
#define PINV_DIRECT (ND <= 3 || NBLK > 1)
/* Phi_p (the passive columns of phi_q) inverted or factored into k; 3 if |det| <= det_min */
static int passive_factor(const hg_real *phi_q, hg_real det_min, kin_t *k)
{
#if NBLK > 1
    hg_real det = HG_R(1.0);   /* |det Phi_p| = the product of the blocks' */
    for (int i = 0; i < ND * ND; ++i) k->Pinv[i] = HG_R(0.0);
    for (int b = 0; b < NBLK; ++b) {
        const int o = blk_start[b], n = blk_start[b + 1] - o;
        hg_real A[9], Ai[9] = { 0 };
        for (int i = 0; i < n; ++i)
            for (int j = 0; j < n; ++j) A[i * n + j] = phi_q[blk_rows[o + i] * NT + dep_index[blk_cols[o + j]]];
        det *= inverse_n(n, A, Ai);
        for (int i = 0; i < n; ++i)   /* rows of Phi_p^-1 are passive joints, its columns closure equations */
            for (int j = 0; j < n; ++j) k->Pinv[blk_cols[o + i] * ND + blk_rows[o + j]] = Ai[i * n + j];
    }
    return !(det > det_min) ? 3 : 0;   /* a NaN det_min or entry faults */
#else
    for (int i = 0; i < ND; ++i)
        for (int j = 0; j < ND; ++j) k->phip[i * ND + j] = phi_q[i * NT + dep_index[j]];
#if ND <= 3
    return !(inverse_n(ND, k->phip, k->Pinv) > det_min) ? 3 : 0;   /* a NaN det_min faults */
#else
    return !(lu_factor(ND, k->phip, k->phip_piv) > det_min) ? 3 : 0;
#endif
#endif
}
#endif

#if CLOSED && !NDYAD
/* out = last + T rate where on and |T rate| < 0.02, else last (the warm start of the next Newton solve) */
static void predict_start(int n, const hg_real *last, const hg_real *rate, hg_real T, int on, hg_real *out)
{
    for (int i = 0; i < n; ++i) {
        const hg_real d = T * rate[i];
        out[i] = last[i] + (on && HG_FABS(d) < HG_R(0.02) ? d : HG_R(0.0));
    }
}
#endif

/* Tree coordinates, S, x, J at q.  qp: passive warm start (in/out, may be NULL if ND == 0). */
static int kin_eval(const hg_real *q, hg_real *qp, const hg_real newton_tol, int newton_iter,
                    hg_real det_min, kin_t *k)
{
    hg_real phi_q[ND1 * NT];   /* closure Jacobian at the solution (closed chains) */
    for (int i = 0; i < NT; ++i) k->qt[i] = assembly[i];
    for (int i = 0; i < NQ; ++i) k->qt[ind_index[i]] = q[i];
#if CLOSED
    {
#if NDYAD
        /* closed form, exact (the dyads' geometry was verified in exact arithmetic when this code was
         * generated): no residual to check, no Newton update */
        (void)newton_tol; (void)newton_iter;
#if NLEG
        if (leg_solve(k)) return 3;
#else
        if (dyad_solve(k)) return 3;
#endif
        for (int i = 0; i < ND; ++i) k->qt[dep_index[i]] = HG_R(0.0);   /* the angles only for qp (atan2 below) */
        dev_closure_q(k->qt, k->s, k->c, phi_q);
        if (passive_factor(phi_q, det_min * HG_DET_PHI_REF, k)) return 3;
#else
        hg_real phi[ND], r[ND];
        int ok = 0;
        if (qp) for (int i = 0; i < ND; ++i) k->qt[dep_index[i]] = qp[i];
        const int iters = newton_iter < NEWTON_ITER_MAX ? newton_iter : NEWTON_ITER_MAX;   /* bounded time */
        trig(k);   /* once; Newton updates the passive (s, c) by exact rotations */
        for (int it = 0; it <= iters; ++it) {
            dev_closure(k->qt, k->s, k->c, phi, phi_q);
            hg_real res = HG_R(0.0);
            for (int i = 0; i < ND; ++i) {   /* a NaN component makes res NaN: !(NaN <= res) */
                const hg_real a = HG_FABS(phi[i]);
                res = !(a <= res) ? a : res;
            }
            if (!isfinite(res)) return 3;
            if (passive_factor(phi_q, det_min * HG_DET_PHI_REF, k)) return 3;
            if (res <= newton_tol) { ok = 1; break; }
            if (it == iters) break;
#if PINV_DIRECT
            for (int i = 0; i < ND; ++i) {
                hg_real acc = HG_R(0.0);
                for (int l = 0; l < ND; ++l) acc += k->Pinv[i * ND + l] * phi[l];
                r[i] = acc;
            }
#else
            for (int i = 0; i < ND; ++i) r[i] = phi[i];
            lu_solve(ND, k->phip, k->phip_piv, r);
#endif
            for (int i = 0; i < ND; ++i) {
                const int t = dep_index[i];
                k->qt[t] -= r[i];
                if (is_revolute[t]) rotate(&k->s[t], &k->c[t], -r[i]);
            }
        }
        if (!ok) return 3;
#endif
#if !PINV_DIRECT
        for (int j = 0; j < ND; ++j) {   /* Pinv from the factors at the solution */
            hg_real e[ND];
            for (int i = 0; i < ND; ++i) e[i] = i == j ? HG_R(1.0) : HG_R(0.0);
            lu_solve(ND, k->phip, k->phip_piv, e);
            for (int i = 0; i < ND; ++i) k->Pinv[i * ND + j] = e[i];
        }
#endif
#if NDYAD
        if (qp) for (int i = 0; i < ND; ++i) qp[i] = HG_ATAN2(k->s[dep_index[i]], k->c[dep_index[i]]);
#else
        if (qp) for (int i = 0; i < ND; ++i) qp[i] = k->qt[dep_index[i]];
#endif
    }
#else
    (void)qp; (void)newton_tol; (void)newton_iter;
    trig(k);
    for (int i = 0; i < ND1 * NT; ++i) phi_q[i] = HG_R(0.0);
    for (int i = 0; i < ND1 * ND1; ++i) k->Pinv[i] = HG_R(0.0);
#endif
    /* x, J_t, S = [I; -Phi_p^-1 Phi_a] and J = J_t S in one generated block */
    dev_kinmat(k->qt, k->s, k->c, phi_q, k->Pinv, k->x, k->Jt, k->S, k->J);
#if HAS_TASK && NX <= 3
    k->detJ = inverse_n(NX, k->J, k->Jinv);
#elif HAS_TASK
    for (int i = 0; i < NX * NQ; ++i) k->Jlu[i] = k->J[i];
    k->detJ = lu_factor(NX, k->Jlu, k->Jpiv);
    if (k->detJ > det_min * HG_DET_J_REF)
        for (int j = 0; j < NX; ++j) {
            hg_real e[NX];
            for (int i = 0; i < NX; ++i) e[i] = i == j ? HG_R(1.0) : HG_R(0.0);
            lu_solve(NX, k->Jlu, k->Jpiv, e);
            for (int i = 0; i < NX; ++i) k->Jinv[i * NX + j] = e[i];
        }
#else
    k->detJ = HG_R(1.0);   /* J = I: no factorization, the solves below are identities */
#endif
    if (!(k->detJ > det_min * HG_DET_J_REF)) return 3;   /* a NaN det_min faults too */
    return 0;
}

/* b <- J^-1 b and b <- J^-T b with the factors of kin_eval */
static void j_solve(const kin_t *k, hg_real *b)
{
#if HAS_TASK && NX <= 3
    hg_real r[NX];
    for (int i = 0; i < NX; ++i) {
        hg_real acc = HG_R(0.0);
        for (int j = 0; j < NX; ++j) acc += k->Jinv[i * NX + j] * b[j];
        r[i] = acc;
    }
    for (int i = 0; i < NX; ++i) b[i] = r[i];
#elif HAS_TASK
    lu_solve(NX, k->Jlu, k->Jpiv, b);
#else
    (void)k; (void)b;
#endif
}

static void j_solve_T(const kin_t *k, hg_real *b)
{
#if HAS_TASK && NX <= 3
    hg_real r[NX];
    for (int i = 0; i < NX; ++i) {
        hg_real acc = HG_R(0.0);
        for (int j = 0; j < NX; ++j) acc += k->Jinv[j * NX + i] * b[j];
        r[i] = acc;
    }
    for (int i = 0; i < NX; ++i) b[i] = r[i];
#elif HAS_TASK
    lu_solve_T(NX, k->Jlu, k->Jpiv, b);
#else
    (void)k; (void)b;
#endif
}

/* tree velocity t = S v */
static void tree_vel(const kin_t *k, const hg_real *v, hg_real *t)
{
#if CLOSED
    for (int i = 0; i < NT; ++i) {
        hg_real acc = HG_R(0.0);
        for (int j = 0; j < NQ; ++j) acc += k->S[i * NQ + j] * v[j];
        t[i] = acc;
    }
#else
    (void)k;
    for (int i = 0; i < NT; ++i) t[i] = v[i];   /* S = I */
#endif
}

/* Sdot v (tree), given tree velocities qd_t and v_t = S v: dependent rows -Phi_p^-1 (dPhi_q/dt) v_t */
static int sdot(const kin_t *k, const hg_real *qd_t, const hg_real *v_t, hg_real *out)
{
    for (int i = 0; i < NT; ++i) out[i] = HG_R(0.0);
#if CLOSED
    hg_real r[ND];
    dev_closure_dot(k->qt, k->s, k->c, qd_t, v_t, r);
#if PINV_DIRECT
    for (int i = 0; i < ND; ++i) {
        hg_real acc = HG_R(0.0);
        for (int l = 0; l < ND; ++l) acc -= k->Pinv[i * ND + l] * r[l];
        out[dep_index[i]] = acc;
    }
#else
    for (int i = 0; i < ND; ++i) r[i] = -r[i];
    lu_solve(ND, k->phip, k->phip_piv, r);
    for (int i = 0; i < ND; ++i) out[dep_index[i]] = r[i];
#endif
#else
    (void)k; (void)qd_t; (void)v_t;
#endif
    return 0;
}
