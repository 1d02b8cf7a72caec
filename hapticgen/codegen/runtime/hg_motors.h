/* hg_motors.h -- motors other than the coordinates: a closed chain derived in coordinates q whose actuated
 * joints q_a are other tree joints (a delta derived in its platform position, driven at its hips; hapticgen
 * runtime; hapticgen/model/motors.py is the same in Python).
 *
 * Provides (static functions, compiled if MOTORS):
 *   motor_coordinates(qa, qfk, tol, iter, q)  (if !NDYAD: devices whose legs have no closed form, hg_legs.h)
 *                                      the coordinates q at the motor angles qa: Newton's method on the
 *                                      loop closure Phi(q_tree) = 0 over the tree coordinates that are not
 *                                      motors (fk_index), from the warm start qfk (in/out: the solution),
 *                                      iterated until max |Phi| <= tol, at most min(iter, NEWTON_ITER_MAX)
 *                                      updates; returns 0, or 3 (no closure, a non-finite residual, a singular
 *                                      Newton matrix);
 *   motor_jacobian(k, det_min, Jainv)  J_a^-1, with J_a = d q_a / d q the motors' rows of k->S (kin_eval), by the
 *                                      adjugate (inverse_n) for NQ <= 3, else by solve;
 *                                      returns 0, or 3 if |det J_a| <= det_min HG_DET_JA_REF (an actuation
 *                                      singularity; a NaN det_min faults);
 *   motor_velocities(Jainv, qda, qd)   qd = J_a^-1 qda;
 *   motor_torques_from(Jainv, tau)     tau <- J_a^-T tau (virtual work: tau_a . qda = tau . qd).
 *
 * The including file defines: what hg_kin_eval.h needs, and the integer macro MOTORS, the real HG_DET_JA_REF
 * (|det J_a| at the start configuration), static const int motor_index[NQ] and fk_index[ND1] (tree indices of
 * the motors and of the other tree coordinates); the runtime files before this one (solve and inverse_n from
 * hg_linalg.h, rotate, trig, kin_t); and the generated dev_closure (if !NDYAD: MOTORS implies CLOSED, and
 * closed-form loops only as legs whose forward kinematics hg_legs.h solves).
 *
 * Never allocates (fixed-size arrays on the stack).  NaN/Inf: qa is checked by the caller (all_finite); a
 * non-finite residual or Newton step returns 3; a NaN det_min returns 3.
 */
/* HG_RUNTIME_BODY: the lines below are copied verbatim into the generated <prefix>.c */
#if MOTORS && !NDYAD
static int motor_coordinates(const hg_real *qa, hg_real *qfk, const hg_real tol, int iter, hg_real *q)
{
    kin_t k;
    hg_real phi[ND], phi_q[ND * NT], A[ND * ND];
    int ok = 0;
    for (int i = 0; i < NT; ++i) k.qt[i] = assembly[i];
    for (int i = 0; i < NQ; ++i) k.qt[motor_index[i]] = qa[i];
    for (int i = 0; i < ND; ++i) k.qt[fk_index[i]] = qfk[i];
    const int iters = iter < NEWTON_ITER_MAX ? iter : NEWTON_ITER_MAX;   /* bounded time */
    trig(&k);
    for (int it = 0; it <= iters; ++it) {
        dev_closure(k.qt, k.s, k.c, phi, phi_q);
        hg_real res = HG_R(0.0);
        for (int i = 0; i < ND; ++i) {   /* a NaN component makes res NaN */
            const hg_real a = HG_FABS(phi[i]);
            res = !(a <= res) ? a : res;
        }
        if (!isfinite(res)) return 3;
        if (res <= tol) { ok = 1; break; }
        if (it == iters) break;
        for (int i = 0; i < ND; ++i)
            for (int j = 0; j < ND; ++j) A[i * ND + j] = phi_q[i * NT + fk_index[j]];
        if (!(solve(ND, A, phi, 1) > HG_R(0.0))) return 3;   /* phi <- A^-1 phi */
        for (int i = 0; i < ND; ++i) {
            const int t = fk_index[i];
            k.qt[t] -= phi[i];
            if (is_revolute[t]) rotate(&k.s[t], &k.c[t], -phi[i]);
        }
    }
    if (!ok) return 3;
    for (int i = 0; i < ND; ++i) qfk[i] = k.qt[fk_index[i]];
    for (int i = 0; i < NQ; ++i) q[i] = k.qt[ind_index[i]];
    return 0;
}
#endif

#if MOTORS
static int motor_jacobian(const kin_t *k, hg_real det_min, hg_real *Jainv)
{
    hg_real Ja[NQ * NQ];
    for (int i = 0; i < NQ; ++i)
        for (int j = 0; j < NQ; ++j) Ja[i * NQ + j] = k->S[motor_index[i] * NQ + j];
#if NQ <= 3
    return !(inverse_n(NQ, Ja, Jainv) > det_min * HG_DET_JA_REF) ? 3 : 0;   /* the adjugate, one division */
#else
    for (int i = 0; i < NQ * NQ; ++i) Jainv[i] = i % (NQ + 1) == 0 ? HG_R(1.0) : HG_R(0.0);
    return !(solve(NQ, Ja, Jainv, NQ) > det_min * HG_DET_JA_REF) ? 3 : 0;
#endif
}

static void motor_velocities(const hg_real *Jainv, const hg_real *qda, hg_real *qd)
{
    for (int i = 0; i < NQ; ++i) {
        hg_real acc = HG_R(0.0);
        for (int j = 0; j < NQ; ++j) acc += Jainv[i * NQ + j] * qda[j];
        qd[i] = acc;
    }
}

static void motor_torques_from(const hg_real *Jainv, hg_real *tau)
{
    hg_real t[NQ];
    for (int i = 0; i < NQ; ++i) t[i] = tau[i];
    for (int i = 0; i < NQ; ++i) {
        hg_real acc = HG_R(0.0);
        for (int j = 0; j < NQ; ++j) acc += Jainv[j * NQ + i] * t[j];
        tau[i] = acc;
    }
}
#endif
