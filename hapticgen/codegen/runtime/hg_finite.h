/* hg_finite.h -- branch-free finiteness checks of the generated controllers (hapticgen runtime).
 *
 * Provides (static inline functions):
 *   zero_sum(v, n)    the sum of v[i] * 0 over i < n, n >= 1: exactly 0 if every v[i] is finite, NaN if some
 *                     v[i] is NaN or +-Inf; a sum of zero_sums checks several vectors with one comparison;
 *   all_finite(v, n)  1 if every v[i] is finite, else 0.
 *
 * The including file defines: hg_real; HG_R(x), a cast to hg_real.  No other macro.
 *
 * Never allocates, no branch per element, cannot overflow.  n must be >= 1 (v[0] is always read).  NaN/Inf are
 * what these functions detect; they rely on IEEE 754 semantics (v * 0 is NaN for NaN and +-Inf): with
 * -ffast-math the compiler may fold v * 0 to 0 and let NaN/Inf pass, so the generated source refuses to compile
 * under __FAST_MATH__.
 */
/* HG_RUNTIME_BODY: the lines below are copied verbatim into the generated <prefix>.c */
/* sum of v[i] * 0 (n >= 1): v * 0 is 0 for finite v and NaN for NaN or +-Inf (IEEE 754), so the sum is 0
 * exactly when every v[i] is finite and one test of it (or of a sum of such sums) checks them all: no
 * branch per element, no overflow; must not be compiled with -ffast-math */
static inline hg_real zero_sum(const hg_real *v, int n)
{
    if (n < 8) {   /* n is a constant at every call: short vectors as one chain (no adds of zeros) */
        hg_real a = v[0] * HG_R(0.0);
        for (int i = 1; i < n; ++i) a += v[i] * HG_R(0.0);
        return a;
    }
    hg_real a0 = HG_R(0.0), a1 = HG_R(0.0), a2 = HG_R(0.0), a3 = HG_R(0.0);   /* 4 chains: latency, not n adds */
    int i = 0;
    for (; i + 3 < n; i += 4) {
        a0 += v[i] * HG_R(0.0); a1 += v[i + 1] * HG_R(0.0); a2 += v[i + 2] * HG_R(0.0); a3 += v[i + 3] * HG_R(0.0);
    }
    for (; i < n; ++i) a0 += v[i] * HG_R(0.0);
    return (a0 + a1) + (a2 + a3);   /* 0, or NaN if some v[i] is NaN or +-Inf */
}

/* 1 if every v[i] is finite */
static inline int all_finite(const hg_real *v, int n)
{
    return zero_sum(v, n) == HG_R(0.0);
}
