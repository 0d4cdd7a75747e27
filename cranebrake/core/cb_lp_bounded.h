/* A dense dual simplex with native variable bounds, for LPs with many boxed columns (the impossible-stop
   proof's phase-1 LP: docs/limits.md "no shaped stop", docs/method.md §3 and §5):

       min c.x  subject to  G x <= h,  A x = b,  lower <= x <= upper

   G is m x n, A is k x n (k may be 0), row-major; bounds may be -HUGE_VAL / HUGE_VAL (lower/upper NULL: every
   column free). The basis is n constraints in the space of x: every equality row, some rows of G and one bound
   of every other column; only the kernel K (the basis' rows of G and A restricted to the columns not at a
   bound) is factored, its explicit inverse updated by bordering / Sherman-Morrison and refactored every few
   pivots. Dual simplex from a dual feasible start (every column at the bound its reduced cost asks; an
   infinite bound replaced by an artificial one), the entering row the most violated (rows scaled to unit
   norm), the long-step (bound-flipping) ratio test with Harris's tolerance, which passes the many zero
   multipliers of a degenerate start by flipping columns to their other bounds. Nothing allocated, nothing
   global: the caller sizes the workspace with cb_lpb_workspace_size. Independent of cb_lp.c (whose API and
   callers are unchanged). */
#ifndef CB_LP_BOUNDED_H
#define CB_LP_BOUNDED_H

#include <stddef.h>

#include "cb_status.h"

/* verdicts (the codes of scipy's linprog) */
#define CB_LPB_OPTIMAL 0
#define CB_LPB_ITERATION_LIMIT 1
#define CB_LPB_INFEASIBLE 2
#define CB_LPB_UNBOUNDED 3
#define CB_LPB_NUMERICAL 4

typedef struct {
    int m, n, k;                      /* rows of G, columns, rows of A */
    const double *c, *G, *h, *A, *b;  /* c: n, G: m*n, h: m, A: k*n, b: k (A, b may be NULL when k = 0) */
    const double *lower, *upper;      /* n each (+-HUGE_VAL: none), or NULL: no bounds on that side */
} cb_lpb_problem;

typedef struct {
    int status;       /* CB_LPB_* */
    int iterations;   /* dual simplex pivots */
    int flips;        /* bound flips of the long-step ratio test */
    double objective; /* c.x when OPTIMAL, else NaN */
    double *x;        /* caller's n doubles: the optimum when OPTIMAL */
    double *lam;      /* caller's m doubles (or NULL): multipliers >= 0 of G x <= h */
    double *nu;       /* caller's k doubles (or NULL): multipliers of A x = b */
    double *reduced;  /* caller's n doubles (or NULL): c + G^T lam + A^T nu: >= 0 at a lower bound, <= 0 at an
                         upper one, ~0 between (KKT: c + G^T lam + A^T nu - z_lower + z_upper = 0) */
} cb_lpb_result;

/* Bytes of workspace cb_lpb_solve needs (0 when the sizes are out of range or overflow). */
size_t cb_lpb_workspace_size(int m, int n, int k);

/* Solves the LP. max_iterations < 0: 50 + 10 (m + n). The workspace must be 8-byte aligned. Returns CB_OK with
   the verdict in result->status and, unless OPTIMAL, its reason in `reason` (iteration limit, infeasible: a dual
   ray, unbounded: an artificial bound binds, numerical trouble: a singular kernel, rank-deficient equality rows);
   CB_EINVAL / CB_ENOSPACE with a reason. */
cb_status cb_lpb_solve(const cb_lpb_problem *lp, int max_iterations, void *workspace, size_t workspace_size,
                       cb_lpb_result *result, char *reason, size_t reason_size);

#endif
