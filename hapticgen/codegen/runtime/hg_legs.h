/* hg_legs.h -- the loop closure in closed form for devices whose loops are legs of the delta type (hapticgen runtime;
 * hapticgen/model/legs.py states and checks the geometry).
 *
 * Provides (static functions, compiled if NLEG > 0; leg_forward if LEG_FORWARD):
 *   solve_cs(A, B, C, sigma, c, s)  the point (c, s) of the unit circle with A c + B s = C on the branch
 *                                   A s - B c = sigma sqrt(A^2 + B^2 - C^2); returns 0, or 3 if there is none
 *                                   (or it is a double root);
 *   leg_solve(k)      the sines and cosines of the independent tree joints, and of every leg's hip and two knee
 *                     joints in closed form: the hip from the knee circle against the rod's sphere, the knee's
 *                     second joint from the rod's component along the first knee axis, the first from the
 *                     rod's direction about it; returns 0, or 3 if a leg does not close (out of reach);
 *   leg_forward(qa, q)  the coordinates q (the platform position) at the motors' (the hips') angles qa: the
 *                     platform point y = B q is the intersection of the three spheres |y - z_l| = L_l about the
 *                     legs' knees (trilateration, on the assembly side of the centres' plane), q = B^-1 y;
 *                     returns 0, or 3 if the spheres do not meet or two centres coincide.
 * No trigonometric call in leg_solve, and no iteration; leg_forward calls sin and cos once per motor.
 *
 * The including file defines: hg_real; HG_R(x), a cast to hg_real; HG_SIN, HG_COS, HG_SQRT; the integer macros
 * NQ, NT and NLEG (and LEG_FORWARD); kin_t and trig_independent (hg_kin.h); static const int ind_index[NQ], is_revolute[NT],
 * leg_hip[NLEG], leg_kb[NLEG], leg_kc[NLEG] (tree indices of each leg's hip and knee joints); static const
 * hg_real leg_sigma_h[NLEG], leg_sigma_c[NLEG] (assembly branches, +1 or -1); the generated
 * static void dev_leg_hip, dev_leg_kc, dev_leg_kb (const hg_real *qt, const hg_real *s, const hg_real *c,
 * hg_real *h), which write for leg l h[3 l + 0..2] = (A, B, C) of the hip's equation, (A, B, C) of the knee's
 * second joint's, and (G^T r, rho^2) of the first's (hapticgen/codegen/leg_functions.py); and, if LEG_FORWARD,
 * static const int motor_index[NQ], static const hg_real leg_rod2[3], leg_sigma_f, leg_binv[9] (row-major) and
 * the generated static void dev_leg_centre(const hg_real *s, const hg_real *c, hg_real *z) (z[3 l + a] = the
 * sphere centre of leg l).
 *
 * Never allocates (fixed-size arrays on the stack).  NaN/Inf: a NaN or infinite coefficient fails the tests
 * (written so that NaN fails them) and returns 3; non-finite independent coordinates are not detected here (the
 * caller checks its inputs).
 */
/* HG_RUNTIME_BODY: the lines below are copied verbatim into the generated <prefix>.c */
#if NLEG
static int solve_cs(hg_real A, hg_real B, hg_real C, hg_real sigma, hg_real *c, hg_real *s)
{
    const hg_real r2 = A * A + B * B, D = r2 - C * C;
    if (!(D > HG_R(0.0))) return 3;   /* no solution, a double root, or NaN */
    const hg_real rt = sigma * HG_SQRT(D), inv = HG_R(1.0) / r2;
    *c = (A * C - B * rt) * inv;
    *s = (B * C + A * rt) * inv;
    return 0;
}

static int leg_solve(kin_t *k)
{
    hg_real h[3 * NLEG];
    trig_independent(k);
    dev_leg_hip(k->qt, k->s, k->c, h);
    for (int l = 0; l < NLEG; ++l)
        if (solve_cs(h[3 * l], h[3 * l + 1], h[3 * l + 2], leg_sigma_h[l], &k->c[leg_hip[l]], &k->s[leg_hip[l]]))
            return 3;
    dev_leg_kc(k->qt, k->s, k->c, h);
    for (int l = 0; l < NLEG; ++l)
        if (solve_cs(h[3 * l], h[3 * l + 1], h[3 * l + 2], leg_sigma_c[l], &k->c[leg_kc[l]], &k->s[leg_kc[l]]))
            return 3;
    dev_leg_kb(k->qt, k->s, k->c, h);
    for (int l = 0; l < NLEG; ++l) {
        const hg_real rho2 = h[3 * l + 2];
        if (!(rho2 > HG_R(0.0))) return 3;   /* the rod along the first knee axis */
        const hg_real inv = HG_R(1.0) / rho2;
        k->c[leg_kb[l]] = h[3 * l] * inv;
        k->s[leg_kb[l]] = h[3 * l + 1] * inv;
    }
    return 0;
}
#endif

#if NLEG && LEG_FORWARD
static int leg_forward(const hg_real *qa, hg_real *q)
{
    hg_real s[NT], c[NT], z[9], ex[3], ey[3], ez[3], t[3], y[3];
    for (int i = 0; i < NT; ++i) { s[i] = HG_R(0.0); c[i] = HG_R(1.0); }
    for (int i = 0; i < NQ; ++i) { s[motor_index[i]] = HG_SIN(qa[i]); c[motor_index[i]] = HG_COS(qa[i]); }
    dev_leg_centre(s, c, z);
    hg_real d2 = HG_R(0.0);
    for (int a = 0; a < 3; ++a) { ex[a] = z[3 + a] - z[a]; t[a] = z[6 + a] - z[a]; d2 += ex[a] * ex[a]; }
    if (!(d2 > HG_R(0.0))) return 3;
    const hg_real d = HG_SQRT(d2), id = HG_R(1.0) / d;
    hg_real i = HG_R(0.0), j2 = HG_R(0.0);
    for (int a = 0; a < 3; ++a) { ex[a] *= id; i += ex[a] * t[a]; }
    for (int a = 0; a < 3; ++a) { ey[a] = t[a] - i * ex[a]; j2 += ey[a] * ey[a]; }
    if (!(j2 > HG_R(0.0))) return 3;   /* the three centres on a line */
    const hg_real j = HG_SQRT(j2), ij = HG_R(1.0) / j;
    for (int a = 0; a < 3; ++a) ey[a] *= ij;
    ez[0] = ex[1] * ey[2] - ex[2] * ey[1];
    ez[1] = ex[2] * ey[0] - ex[0] * ey[2];
    ez[2] = ex[0] * ey[1] - ex[1] * ey[0];
    const hg_real X = (leg_rod2[0] - leg_rod2[1] + d2) * HG_R(0.5) * id;
    const hg_real Y = (leg_rod2[0] - leg_rod2[2] + i * i + j2) * HG_R(0.5) * ij - i * ij * X;
    const hg_real Z2 = leg_rod2[0] - X * X - Y * Y;
    if (!(Z2 > HG_R(0.0))) return 3;   /* the spheres do not meet */
    const hg_real Z = leg_sigma_f * HG_SQRT(Z2);
    for (int a = 0; a < 3; ++a) y[a] = z[a] + X * ex[a] + Y * ey[a] + Z * ez[a];
    for (int a = 0; a < 3; ++a) q[a] = leg_binv[3 * a] * y[0] + leg_binv[3 * a + 1] * y[1] + leg_binv[3 * a + 2] * y[2];
    return 0;
}
#endif
