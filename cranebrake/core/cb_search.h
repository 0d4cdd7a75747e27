/* The shortest feasible shaping time of a cb_problem (docs/method.md §5, "the shortest feasible T": a scan
   upward from the lower bound, 32 shaping times per swing period, then the first infeasible -> feasible bracket
   closed: integer bisection on a cycle grid, else Brent's method on the margin LP's value g(T), with plain
   bisection as the fallback). A port of shortest_search.py; nothing allocated (the problem's trial slots),
   nothing global. */
#ifndef CB_SEARCH_H
#define CB_SEARCH_H

#include <stddef.h>

#include "cb_problem.h"
#include "cb_status.h"

#define CB_SCAN_PER_PERIOD 32    /* shaping times tried per swing period in the scan */
#define CB_SKIP_FACTOR 2.0       /* a monotone scan passes over a point while the relaxed peak exceeds this x a_max */
#define CB_SHAPING_TIME_TOL 1e-10 /* s: the shortest shaping time is located to this (by default) */
#define CB_BRENT_MAXITER 200     /* Brent's iterations on the margin */
#define CB_BRENT_RTOL 1e-12

/* Called with every shaping time the search tries (after its solve); a nonzero return ends the search
   (cancellation: the caller's exception, a budget). */
typedef int (*cb_progress)(void *context, double T);

/* shortest_search.shortest (method.md §5): the shortest feasible T <= t_max of the problem, or an infeasible
   trial (T = NaN, no p) whose reason counts the shaping times tried, the smallest peak and the breaches of the
   safety limit (shortest_search.py's text). progress may be NULL. *cancelled = 1 when progress ended the search
   (out then meaningless). The problem's capacity must reach t_max (1 + 1e-12) (CB_ENOSPACE otherwise, before
   any solve). CB_ENOSPACE (the allowances ran out) and CB_EFAIL (a dense LP failed, cb_exchange.h) leave the
   warm state as the search found it. out->p points into the problem's trial slots. */
cb_status cb_search_shortest(cb_problem *problem, double t_max, cb_progress progress, void *context, cb_trial *out,
                             int *cancelled, char *reason, size_t reason_size);

#endif
