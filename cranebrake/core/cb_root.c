/* Brent's method for a bracketed root (cb_root.h). */
#include "cb_root.h"

#include <math.h>
#include <stdio.h>

static cb_status not_finite(double x, double fx, char *reason, size_t reason_size)
{
    char text[2 * CB_REASON_SIZE]; /* (cb_set_reason truncates) */
    snprintf(text, sizeof text, "cb_brent: the function is %g at x = %.17g", fx, x);
    cb_set_reason(reason, reason_size, text);
    return CB_EFAIL;
}

/* Brent's algorithm (the root finder of docs/method.md §2 for eq. 11 and the braking stage's velocity zeros):
   b is the best estimate, c the other end of the bracket [b, c] (f(b), f(c) of opposite signs), a the previous
   estimate; the step d, and e the step before last, decide whether interpolation is trusted. */
cb_status cb_brent(cb_scalar_function f, const void *context, double lo, double hi, double xtol, double rtol,
                   int maxiter, double *root, char *reason, size_t reason_size)
{
    char text[2 * CB_REASON_SIZE]; /* (cb_set_reason truncates) */
    double a = lo, b = hi, c, fa, fb, fc, d, e;
    if (root == NULL || f == NULL || !(xtol > 0.0) || !(rtol >= CB_ROOT_RTOL_MIN) || maxiter < 0 ||
        !isfinite(lo) || !isfinite(hi)) {
        snprintf(text, sizeof text, "cb_brent: xtol = %g must be > 0, rtol = %g >= 4 eps, maxiter = %d >= 0, "
                 "the bracket [%g, %g] finite", xtol, rtol, maxiter, lo, hi);
        cb_set_reason(reason, reason_size, text);
        return CB_EINVAL;
    }
    fa = f(context, a);
    fb = f(context, b);
    if (!isfinite(fa))
        return not_finite(a, fa, reason, reason_size);
    if (!isfinite(fb))
        return not_finite(b, fb, reason, reason_size);
    cb_set_reason(reason, reason_size, "");
    if (fa == 0.0) {
        *root = a;
        return CB_OK;
    }
    if (fb == 0.0) {
        *root = b;
        return CB_OK;
    }
    if ((fa > 0.0) == (fb > 0.0)) {
        snprintf(text, sizeof text, "cb_brent: f(%.17g) = %g and f(%.17g) = %g have the same sign", a, fa, b, fb);
        cb_set_reason(reason, reason_size, text);
        return CB_EINVAL;
    }
    c = a;
    fc = fa;
    d = e = b - a;
    for (int iteration = 0;; ++iteration) {
        double tol, m;
        if (fabs(fc) < fabs(fb)) { /* b the end where |f| is smallest */
            a = b;
            b = c;
            c = a;
            fa = fb;
            fb = fc;
            fc = fa;
        }
        tol = 0.5 * (xtol + rtol * fabs(b));
        m = 0.5 * (c - b);
        if (fb == 0.0 || fabs(m) < tol) {
            *root = b;
            return CB_OK;
        }
        if (iteration == maxiter) {
            *root = b;
            snprintf(text, sizeof text, "cb_brent: no convergence in %d iterations (at x = %.17g)", maxiter, b);
            cb_set_reason(reason, reason_size, text);
            return CB_EFAIL;
        }
        if (fabs(e) < tol || fabs(fa) <= fabs(fb)) { /* the last steps were too small or went the wrong way */
            d = e = m;
        } else {
            double s = fb / fa, p, q, r;
            if (a == c) { /* secant */
                p = 2.0 * m * s;
                q = 1.0 - s;
            } else { /* inverse quadratic interpolation through a, b, c */
                q = fa / fc;
                r = fb / fc;
                p = s * (2.0 * m * q * (q - r) - (b - a) * (r - 1.0));
                q = (q - 1.0) * (r - 1.0) * (s - 1.0);
            }
            if (p > 0.0)
                q = -q;
            else
                p = -p;
            if (2.0 * p < 3.0 * m * q - fabs(tol * q) && p < fabs(0.5 * e * q)) { /* inside and shrinking */
                e = d;
                d = p / q;
            } else {
                d = e = m;
            }
        }
        a = b;
        fa = fb;
        b += fabs(d) > tol ? d : (m > 0.0 ? tol : -tol);
        fb = f(context, b);
        if (!isfinite(fb))
            return not_finite(b, fb, reason, reason_size);
        if ((fb > 0.0) == (fc > 0.0)) { /* keep the sign change in [b, c] */
            c = a;
            fc = fa;
            d = e = b - a;
        }
    }
}
