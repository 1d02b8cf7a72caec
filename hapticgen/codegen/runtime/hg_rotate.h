/* hg_rotate.h -- incremental sine and cosine for Newton's method on the loop closure (hapticgen runtime).
 *
 * Provides (a static function, compiled only if CLOSED && !NDYAD: closed chains solved by Newton's method):
 *   rotate(&s, &c, d)  (s, c) <- (sin(q + d), cos(q + d)) from s = sin q, c = cos q by the angle-addition
 *                      formulas, with sin d and cos d from their Taylor polynomials for |d| < 1e-3 (truncation
 *                      error below 1e-24, so the result is exact to rounding) and from HG_SIN / HG_COS otherwise.
 *
 * The including file defines: hg_real; HG_R(x), a cast to hg_real; HG_FABS, HG_SIN, HG_COS (the <math.h> functions
 * of hg_real, or a platform's); the integer macros CLOSED and NDYAD.
 *
 * Never allocates.  NaN/Inf: a NaN or infinite d, s or c gives NaN (or non-finite) s and c; nothing is checked
 * here (kin_eval tests the closure residual computed from them with isfinite).
 */
/* HG_RUNTIME_BODY: the lines below are copied verbatim into the generated <prefix>.c */
#if CLOSED && !NDYAD
/* (s, c) <- (sin(q + d), cos(q + d)) without recomputing sin/cos when |d| is small */
static void rotate(hg_real *s, hg_real *c, hg_real d)
{
    hg_real sd, cd;
    if (HG_FABS(d) < HG_R(1e-3)) {
        const hg_real d2 = d * d;
        sd = d * (HG_R(1.0) - d2 / HG_R(6.0) * (HG_R(1.0) - d2 / HG_R(20.0)));
        cd = HG_R(1.0) - d2 / HG_R(2.0) * (HG_R(1.0) - d2 / HG_R(12.0) * (HG_R(1.0) - d2 / HG_R(30.0)));
    } else {
        sd = HG_SIN(d);
        cd = HG_COS(d);
    }
    const hg_real s0 = *s, c0 = *c;
    *s = s0 * cd + c0 * sd;
    *c = c0 * cd - s0 * sd;
}
#endif
