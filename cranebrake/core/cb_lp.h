/* The dense LP of the shaping stage (docs/method.md §5, "dense simplex"):

       min c.x  subject to  G x <= h,  A x = b

   G is m x n, A is k x n (k may be 0), row-major. The caller sizes a workspace with cb_lp_workspace_size
   and passes it to cb_lp_solve; nothing is allocated, nothing is global. */
#ifndef CB_LP_H
#define CB_LP_H

#include <stddef.h>

#include "cb_status.h"

/* the LP's verdicts (the values of dense_lp.py's OPTIMAL, INFEASIBLE, FAILED) */
#define CB_LP_OPTIMAL 0
#define CB_LP_INFEASIBLE 2
#define CB_LP_FAILED 4

typedef struct {
    int m, n, k;                    /* rows of G, unknowns, rows of A */
    const double *c, *G, *h, *A, *b; /* c: n, G: m*n, h: m, A: k*n, b: k (A, b may be NULL when k = 0) */
} cb_lp_problem;

/* warm-start candidates, tried in order: candidate i is rows[start[i] .. start[i+1]) of G */
typedef struct {
    int count;
    const int *start; /* count + 1 offsets (NULL when count = 0) */
    const int *rows;
} cb_lp_bases;

typedef struct {
    int status;     /* CB_LP_OPTIMAL, CB_LP_INFEASIBLE or CB_LP_FAILED */
    int pivots;     /* simplex pivots, over every start */
    int basis_size; /* entries of basis: d = n - k, or 0 when the LP was decided before any basis */
    double *x;      /* caller's n doubles: the optimum when OPTIMAL */
    int *basis;     /* caller's n ints: the final basis as rows of G (-1 - j: box row j) */
    int preconditioned; /* 1 when dense_lp.py's path failed and the rescue (orthonormalised variables) ran */
} cb_lp_result;

/* Bytes of workspace cb_lp_solve needs for an m x n problem with k equalities (0 when the sizes are
   negative or overflow). */
size_t cb_lp_workspace_size(int m, int n, int k);

/* Solves the LP (dense_lp.py's solve: equality elimination, unit row scaling, the warm start from the
   first nonsingular candidate basis or the cold start with box rows, the shifted cost, the dual simplex,
   the primal simplex back to the true cost). Where that fails (FAILED: e.g. a basis whose inverse exceeds
   1e10, as the poly-8/12 LPs' in monomial coefficients), the rescue runs the same starts once more on the
   LP in orthonormalised variables w = R y (Gs = W R, W with orthonormal columns), whose bases are far
   better conditioned; its verdict is the result. max_pivots < 0: the default 50 + 10 (m + d). The workspace
   must be 8-byte aligned. Returns CB_OK with the verdict in result->status, or CB_EINVAL / CB_ENOSPACE
   with a reason. */
cb_status cb_lp_solve(const cb_lp_problem *lp, const cb_lp_bases *bases, int max_pivots, void *workspace,
                      size_t workspace_size, cb_lp_result *result, char *reason, size_t reason_size);

#endif
