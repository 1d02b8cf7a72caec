/* hg_reference.h -- reference velocities and the regressor's columns in joint space (hapticgen runtime).
 *
 * Provides (static functions):
 *   joint_reference(k, qd, xdr, xddr, qd_t, qdr_t, qddr_t, qdr)  qd_r = J^-1 xd_r, qdd_r = J^-1 (xdd_r - Jdot
 *                                      qd_r), their tree versions S qd_r and S qdd_r + Sdot qd_r, and qd_t = S qd;
 *                                      returns 0 (3 if sdot fails, which it
 *                                      does not today);
 *   device_regressor(k, qd_t, qdr_t, qddr_t, Yq)  the device columns in joint space, Y_q = S^T Y_t (NQ x NPD1,
 *                                      row-major);
 *   hand_columns(k, xdr, xddr, yh)     the hand-model columns: yh[h] = xdd_r, xd_r, x (of axis hand_axis[h]) or -1
 *                                      for hand_kind[h] = 0, 1, 2, 3.
 *
 * The including file defines: hg_real; HG_R(x); the integer macros NT, NQ, NX, NPD (device columns), NPD1 (at
 * least 1), NH (hand columns), CLOSED; static const int hand_axis[], hand_kind[] (at least one element each);
 * hg_kin_eval.h (kin_t, j_solve, tree_vel, sdot) and what it needs; and the generated device functions
 * dev_task_dot (Jdot_t v_t at the tree velocities) and dev_regressor (the tree regressor Y_t, NT x NPD1).
 *
 * Never allocates (fixed-size arrays on the stack).  Singular input: uses the solves of a kin_eval that
 * returned 0 (nothing to check here).  NaN/Inf: not checked; they propagate into the outputs, which the
 * controller checks (zero_sum) before it commits a step.
 */
/* HG_RUNTIME_BODY: the lines below are copied verbatim into the generated <prefix>.c */
/* qd_r = J^-1 xd_r, qdd_r = J^-1 (xdd_r - Jdot qd_r) and their tree versions */
static int joint_reference(const kin_t *k, const hg_real *qd, const hg_real *xdr, const hg_real *xddr,
                           hg_real *qd_t, hg_real *qdr_t, hg_real *qddr_t, hg_real *qdr)
{
    hg_real b[NX], sd[NT], jd[NX], qddr[NQ];
    for (int i = 0; i < NX; ++i) b[i] = xdr[i];
    j_solve(k, b);
    for (int i = 0; i < NQ; ++i) qdr[i] = b[i];
    tree_vel(k, qd, qd_t);
    tree_vel(k, qdr, qdr_t);
    if (sdot(k, qd_t, qdr_t, sd)) return 3;
    dev_task_dot(k->qt, k->s, k->c, qd_t, qdr_t, jd);
    for (int a = 0; a < NX; ++a) {
        hg_real acc = jd[a];
        for (int t = 0; t < NT; ++t) acc += k->Jt[a * NT + t] * sd[t];
        b[a] = xddr[a] - acc;
    }
    j_solve(k, b);
    for (int i = 0; i < NQ; ++i) qddr[i] = b[i];
    tree_vel(k, qddr, qddr_t);
    for (int i = 0; i < NT; ++i) qddr_t[i] += sd[i];
    return 0;
}

/* Joint-space device columns Y_q = S^T Y_t (NQ x NPD) */
static void device_regressor(const kin_t *k, const hg_real *qd_t, const hg_real *qdr_t, const hg_real *qddr_t,
                             hg_real *Yq)
{
#if CLOSED
    hg_real Yt[NT * NPD1];
    for (int i = 0; i < NT * NPD1; ++i) Yt[i] = HG_R(0.0);
    for (int i = 0; i < NQ * NPD1; ++i) Yq[i] = HG_R(0.0);
    dev_regressor(k->qt, k->s, k->c, qd_t, qdr_t, qddr_t, Yt);
    for (int i = 0; i < NQ; ++i)
        for (int b = 0; b < NPD; ++b) {
            hg_real acc = HG_R(0.0);
            for (int t = 0; t < NT; ++t) acc += k->S[t * NQ + i] * Yt[t * NPD1 + b];
            Yq[i * NPD1 + b] = acc;
        }
#else
    for (int i = 0; i < NQ * NPD1; ++i) Yq[i] = HG_R(0.0);
    dev_regressor(k->qt, k->s, k->c, qd_t, qdr_t, qddr_t, Yq);   /* S = I: Y_q = Y_t */
#endif
}

/* hand columns: each has one non-zero entry, yh[h], in row hand_axis[h] */
static void hand_columns(const kin_t *k, const hg_real *xdr, const hg_real *xddr, hg_real *yh)
{
    (void)k; (void)xdr; (void)xddr; (void)yh;
    for (int h = 0; h < NH; ++h) {
        int a = hand_axis[h];
        yh[h] = hand_kind[h] == 0 ? xddr[a] : hand_kind[h] == 1 ? xdr[a] : hand_kind[h] == 2 ? k->x[a] : HG_R(-1.0);
    }
}
