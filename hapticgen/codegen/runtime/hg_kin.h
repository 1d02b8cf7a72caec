/* hg_kin.h -- the numeric kinematics record kin_t and the tree's sines and cosines (hapticgen runtime).
 *
 * Provides:
 *   kin_t    what kin_eval (hg_kin_eval.h) computes at one configuration: tree coordinates qt and their
 *            sines s and cosines c, S = d qt / d q, J_t = d x / d qt, J = J_t S, x, the LU factors or the
 *            inverse of J and of Phi_p = d Phi / d q_passive, and |det J|;
 *   trig(k)  k->s, k->c of every tree joint from k->qt: sin and cos for revolute joints, 0 and 1 for
 *            prismatic ones; a static function compiled if !NDYAD (devices without closed-form loops);
 *   trig_independent(k)  the same for the independent joints only (ind_index): the closed-form loop solvers
 *            (hg_dyad.h, hg_legs.h) compute the passive joints' sines and cosines themselves; compiled if NDYAD.
 *
 * The including file defines: hg_real; HG_R(x), a cast to hg_real; HG_SIN, HG_COS; the integer macros NT (tree
 * joints), NQ (independent joints), NX (task coordinates), ND1 (dependent joints, at least 1) and NDYAD; and
 * static const int is_revolute[NT] (1: revolute, 0: prismatic) and, if NDYAD, ind_index[NQ] (tree index of each
 * independent joint).
 *
 * Never allocates (a kin_t lives on the caller's stack).  NaN/Inf: trig and trig_independent pass non-finite angles on to HG_SIN /
 * HG_COS (NaN results); it checks nothing, the callers check q before (all_finite).
 */
/* HG_RUNTIME_BODY: the lines below are copied verbatim into the generated <prefix>.c */
typedef struct {
    hg_real qt[NT], s[NT], c[NT];
    hg_real S[NT * NQ];        /* d qt / d q */
    hg_real Jt[NX * NT];       /* d x / d qt */
    hg_real J[NX * NQ];        /* d x / d q = Jt S */
    hg_real x[NX];
    hg_real phip[ND1 * ND1];   /* LU factors of d Phi / d q_passive (for Sdot) */
    int phip_piv[ND1];
    hg_real Jlu[NX * NQ];      /* LU factors of J (NX > 3) */
    int Jpiv[NX];
    hg_real Jinv[NX * NQ];     /* J^-1 (adjugate for NX <= 3, else from the LU factors) */
    hg_real Pinv[ND1 * ND1];   /* (d Phi / d q_passive)^-1 at the solution */
    hg_real detJ;
} kin_t;

#if !NDYAD
static void trig(kin_t *k)
{
    for (int i = 0; i < NT; ++i) {
        k->s[i] = is_revolute[i] ? HG_SIN(k->qt[i]) : HG_R(0.0);
        k->c[i] = is_revolute[i] ? HG_COS(k->qt[i]) : HG_R(1.0);
    }
}
#endif

#if NDYAD
static void trig_independent(kin_t *k)
{
    for (int i = 0; i < NQ; ++i) {
        const int t = ind_index[i];
        k->s[t] = is_revolute[t] ? HG_SIN(k->qt[t]) : HG_R(0.0);
        k->c[t] = is_revolute[t] ? HG_COS(k->qt[t]) : HG_R(1.0);
    }
}
#endif
