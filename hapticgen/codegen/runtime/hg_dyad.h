/* hg_dyad.h -- the loop closure in closed form for devices whose loops are all planar dyads (hapticgen runtime).
 *
 * Provides (a static function, compiled if NDYAD > 0):
 *   dyad_solve(k)  the sines and cosines of the independent tree joints, and of every loop's two passive joints
 *                  in closed form (circle intersection, see its comment); returns 0, or 3 if a loop does not
 *                  close.
 * The template inserts this file only for devices with closed-form loops (a non-empty `dyads` in the context),
 * like the generated dev_dyad and the dyad_* tables it reads.
 *
 * The including file defines: hg_real; HG_R(x), a cast to hg_real; HG_SIN, HG_COS, HG_SQRT; the integer macros
 * NQ and NDYAD; kin_t and trig_independent (hg_kin.h); static const int ind_index[NQ] (tree index of each independent joint),
 * is_revolute[NT], dyad_pa[NDYAD], dyad_pb[NDYAD] (tree indices of each loop's passive joints); static const
 * hg_real dyad_ra2[NDYAD], dyad_rb2[NDYAD] (squared radii), dyad_sigma[NDYAD] (assembly branch, +1 or -1); and
 * the generated static void dev_dyad(const hg_real *s, const hg_real *c, hg_real *g), which writes for loop l
 * g[12 l + 0..3] = O_a, O_b and g[12 l + 4..11] = G_a, G_b (2 x 2, row-major).
 *
 * Never allocates (12 NDYAD reals on the stack).  Out of reach: returns 3 when the two circles do not intersect
 * or only touch, or O_a = O_b.  NaN/Inf: a NaN or infinite O_a or O_b also returns 3 (the tests are written
 * so that NaN fails them); non-finite G_a, G_b or independent angles are not detected here.
 */
/* HG_RUNTIME_BODY: the lines below are copied verbatim into the generated <prefix>.c */
#if NDYAD
/* The passive (s, c) of every loop in closed form, from the independent coordinates' (s, c): the loop
 * point is the intersection of the circles |P - O_a| = r_a and |P - O_b| = r_b on the assembly branch,
 * P - O_a = alpha d + sigma h perp(d) with d = O_b - O_a, and (c_p, s_p) = G (P - O).  No sin/cos, one
 * sqrt and one division per loop.  Returns 3 if the circles do not intersect (out of reach) or touch. */
static int dyad_solve(kin_t *k)
{
    hg_real g[12 * NDYAD];
    trig_independent(k);
    dev_dyad(k->s, k->c, g);
    for (int l = 0; l < NDYAD; ++l) {
        const hg_real *o = g + 12 * l, *ga = o + 4, *gb = o + 8;
        const hg_real dx = o[2] - o[0], dy = o[3] - o[1], d2 = dx * dx + dy * dy;
        if (!(d2 > HG_R(0.0))) return 3;
        const hg_real inv = HG_R(1.0) / d2;
        const hg_real alpha = HG_R(0.5) + HG_R(0.5) * (dyad_ra2[l] - dyad_rb2[l]) * inv;
        const hg_real h2 = dyad_ra2[l] * inv - alpha * alpha;
        if (!(h2 > HG_R(0.0))) return 3;
        const hg_real h = dyad_sigma[l] * HG_SQRT(h2);
        const hg_real wa0 = alpha * dx - h * dy, wa1 = alpha * dy + h * dx;   /* P - O_a */
        const hg_real wb0 = wa0 - dx, wb1 = wa1 - dy;                         /* P - O_b */
        const int pa = dyad_pa[l], pb = dyad_pb[l];
        k->c[pa] = ga[0] * wa0 + ga[1] * wa1;
        k->s[pa] = ga[2] * wa0 + ga[3] * wa1;
        k->c[pb] = gb[0] * wb0 + gb[1] * wb1;
        k->s[pb] = gb[2] * wb0 + gb[3] * wb1;
    }
    return 0;
}
#endif
