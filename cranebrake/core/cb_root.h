/* A safeguarded root finder for a bracketed sign change (Brent's method: R. P. Brent, "Algorithms for Minimization
   without Derivatives", 1973, ch. 4): inverse quadratic or secant steps, bisection whenever a step would not
   shrink the bracket fast enough. It solves eq. 11 (docs/method.md §2) and the zeros of the payload and trolley
   velocities of the braking stage (§2, docs/limits.md). Nothing allocated, nothing global. */
#ifndef CB_ROOT_H
#define CB_ROOT_H

#include <stddef.h>

#include "cb_status.h"

#define CB_ROOT_RTOL_MIN (4.0 * 2.220446049250313e-16) /* the smallest rtol: 4 eps (below it the test is rounding) */

/* f(x) of the function whose root is searched; `context` is the caller's. */
typedef double (*cb_scalar_function)(const void *context, double x);

/* A root of f in [lo, hi] where f(lo) and f(hi) differ in sign. Returns lo or hi when f is zero there; otherwise
   iterates until the bracket around the current estimate x is narrower than xtol + rtol |x|, so that the root
   lies within xtol + rtol |x| of the returned x; each iteration evaluates f once. CB_EINVAL: xtol <= 0,
   rtol < CB_ROOT_RTOL_MIN, maxiter < 0, lo or hi not finite, or f(lo), f(hi) of the same sign; CB_EFAIL: f not
   finite, or no convergence in maxiter iterations (*root is then the last estimate). */
cb_status cb_brent(cb_scalar_function f, const void *context, double lo, double hi, double xtol, double rtol,
                   int maxiter, double *root, char *reason, size_t reason_size);

#endif
