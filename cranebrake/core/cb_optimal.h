/* The time-optimal shaping stage (docs/method.md §7, "Time-optimal shaping stage"; optimal.py's
   shortest_time_optimal): the shortest fine-step LP (steps, N = CB_GUESS_STEPS, the shortest-T search of
   cb_search.h) seeds the exact bang-bang solve and, where the speed limit binds, the solve with holds at v_max
   (cb_bang_bang.h); their result is kept only when its exact extrema hold X, v_max and the rear limit. On a cycle
   grid with a robust band the fewest M one-cycle steps meeting every limit are found by galloping + bisection
   (feasibility is monotone in M: a stopped crane stays stopped), in the core while M stays within the dense
   core's CB_DENSE_MAX_INPUTS inputs.

   Not (yet) in the core: the non-robust grid (optimal.py's _sampled_near and _fixed_first) and robust grids
   wider than CB_DENSE_MAX_INPUTS cycles: the stage then returns with `pending` set and what the caller needs to
   go on (the continuous reference, or the range of M).

   Nothing allocated, nothing global: the caller's workspace, sized by cb_time_optimal_workspace_size. */
#ifndef CB_OPTIMAL_H
#define CB_OPTIMAL_H

#include <stddef.h>

#include "cb_plan.h"
#include "cb_problem.h"
#include "cb_search.h"
#include "cb_status.h"

#define CB_GUESS_STEPS 40          /* inputs of the fine-step LP that seeds the bang-bang solve (GUESS_STEPS) */
#define CB_GUESS_TIME_TOL 1e-6     /* s: the fine-step search's tolerance (GUESS_TIME_TOL) */
#define CB_MAX_EXTRA_CYCLES 64     /* sampled: cycles tried beyond the first count (MAX_EXTRA_CYCLES) */
#define CB_OPTIMAL_PIECES (2 * CB_GUESS_STEPS + 1) /* the most pieces of a result's command */

/* what the stage leaves to its caller */
#define CB_OPTIMAL_DONE 0          /* the result is final */
#define CB_OPTIMAL_NEAR 1          /* a grid without a band: the command is the continuous reference (exact = 1:
                                      the exact bang-bang or holds; 0: the fine-step LP optimum) for the caller's
                                      whole-cycle stage (optimal.py's _sampled_near) */
#define CB_OPTIMAL_WIDE 2          /* a grid with a band beyond CB_DENSE_MAX_INPUTS cycles (or below 3): the
                                      caller's fewest-M search over [first, last] from t_guess (optimal.py's
                                      _sampled on exchange.py / HiGHS) */

typedef struct {
    int feasible;                  /* 1: the command below meets every limit (pending DONE) */
    int pending;                   /* CB_OPTIMAL_DONE, CB_OPTIMAL_NEAR or CB_OPTIMAL_WIDE */
    int exact;                     /* the command is the exact bang-bang / holds solution */
    double T;                      /* s: the shaping time (NAN when infeasible) */
    double peak;                   /* max |u''| of the command (HUGE_VAL when infeasible) */
    int pieces;                    /* u'' = levels[m] on [breaks[m], breaks[m + 1]), m < pieces */
    double *breaks, *levels;       /* in the workspace (pieces + 1, pieces), valid until its next use */
    double t_guess;                /* s: the fine-step optimum less two fine steps (the grid's first count) */
    int first, last;               /* CB_OPTIMAL_WIDE: the counts of cycles to search */
    int solves;                    /* shaping problems solved by the fewest-M search (benchmarks, tests) */
    char reason[CB_PLAN_TEXT_SIZE]; /* why infeasible ("" when feasible) */
    char note[CB_PLAN_TEXT_SIZE];   /* e.g. "the safety limit binds (boundary arcs): fine-step LP optimum" */
} cb_optimal_result;

/* Bytes of workspace cb_time_optimal_stage needs for the e-stop `params` (its limits, a_max, period, cycle and
   band; family, n, time_tol and monotone are ignored) and shaping times up to t_max, the shaping problems'
   allowances scaled by growth >= 1 (cb_problem_capacity); 0 when out of range. */
size_t cb_time_optimal_workspace_size(const cb_problem_params *params, double t_max, double growth);

/* method.md §7 (optimal.py's shortest_time_optimal): the time-optimal shaping stage of the e-stop `params` up
   to t_max (s). progress (may be NULL) is called with every shaping time tried (the fine-step search's, each
   whole-cycle count's); a nonzero return ends the stage with *cancelled = 1 (out then meaningless). The
   workspace (8-byte aligned) holds cb_time_optimal_workspace_size(params, t_max, growth) bytes; out->breaks
   and out->levels point into it. The verdict, T, the notes and reasons are optimal.py's. CB_ENOSPACE when the
   workspace is short or a shaping problem's allowances ran out (call again with 4x the growth); CB_EFAIL
   when a dense LP failed (the caller's HiGHS path); CB_EINVAL for bad arguments. */
cb_status cb_time_optimal_stage(const cb_problem_params *params, double t_max, double growth, void *workspace,
                                size_t workspace_size, cb_progress progress, void *context, cb_optimal_result *out,
                                int *cancelled, char *reason, size_t reason_size);

/* The fewest M in first..last whose trial is feasible when feasibility is monotone in M: trial(M) at first,
   first + 1, first + 3, first + 7, ... (clamped at last) until one is feasible, then bisection between it and
   the last infeasible one (optimal.py's fewest_feasible). trial returns a status and sets *feasible; a nonzero
   *stop (cancellation) ends the search. *found = the M (0: none feasible; the last trial was at `last`). */
typedef cb_status (*cb_count_trial)(void *context, int M, int *feasible, int *stop, char *reason,
                                    size_t reason_size);
cb_status cb_fewest_feasible(int first, int last, cb_count_trial trial, void *context, int *found, int *stop,
                             char *reason, size_t reason_size);

#endif
