/* The shaping LP at one shaping time, solved by exchange (docs/method.md §5): the limits imposed on a grid
   (cb_limit_rows), the LP solved by the dense simplex (cb_lp) warm-started from the problem's saved bases,
   its inputs checked against the exact extrema (cb_shaping_check), the violating points added until none
   does; what one solve converged to (row times, bases) starts the next. With the problem's robust band
   (method.md §7) its octagon rows (cb_robust_rows) join every LP. A port of exchange.py's Exchange;
   nothing allocated (the problem's workspace), nothing global. */
#ifndef CB_EXCHANGE_H
#define CB_EXCHANGE_H

#include <stddef.h>

#include "cb_problem.h"

/* exchange.py's Exchange.solve (method.md §5): the smallest-peak inputs at T after up to `rounds` exchange
   rounds on basis b with the end conditions A p = b (problem->A, problem->b, filled by the caller); `decide`
   stops as soon as feasibility is certain, `margin` solves the margin LP (its value in out->margin).
   CB_EFAIL with a reason when the dense simplex fails on an LP: exchange.py asks HiGHS there,
   the core has none (feasibility.py then solves the problem in Python). */
cb_status cb_exchange_solve(cb_problem *problem, double T, const cb_basis *b, int rounds, int decide, int margin,
                            cb_trial *out, char *reason, size_t reason_size);

/* exchange.py's _cluster (method.md §5's warm start): around each of n centres the points at spacings
   spacing 4^-l (l = 1 .. CB_HINT_LEVELS) times -2, -1, 1, 2, and the centre, clipped to [0, T], sorted without
   duplicates into out (25 n room; scratch: 25 n doubles). Returns the count. */
int cb_cluster(const double *centres, int n, double spacing, double T, double *scratch, double *out);

#endif
