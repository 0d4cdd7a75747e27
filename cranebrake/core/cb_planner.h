/* The plan assembly and the controller's fallback chain (docs/method.md §2-7, "The planner"; docs/limits.md):
   plan.py's Planner.calculate with search_budget.py's budget, and controller.py's _plan_with_fallback with
   fallback.py's variants and the full deceleration (TORB) of the last resort. A cb_planner is laid out once in
   a caller's workspace (cb_planner_size for its limits); nothing is allocated after cb_planner_init, nothing is
   global, no threads. A plan's command and its texts live in the planner (valid until its next call). */
#ifndef CB_PLANNER_H
#define CB_PLANNER_H

#include <stddef.h>

#include "cb_plan.h"
#include "cb_problem.h"
#include "cb_search.h"

#define CB_PROOF_AFTER 32        /* search_budget.py: shaping times tried before the proof runs */
#define CB_SEARCH_TRIALS 2048    /* search_budget.py: shaping times one search may try */
#define CB_FALLBACK_TRIALS 640   /* controller.py: shaping times the fallback families may try together */
#define CB_FALLBACK_VARIANTS 6   /* the request and fallback.py's five variants */
#define CB_AT_REST_TOL 1e-9      /* plan.py's AT_REST_TOL */

/* What a planner must hold: one rig, and the largest requests it will plan. */
typedef struct {
    cb_rig rig;                  /* the rig of every request (the request's rig must equal it) */
    int max_inputs;              /* the largest N (3 .. CB_MAX_INPUTS) */
    double max_shaping_time;     /* s: the longest max_shaping_time (and given T) of a request; NAN: the
                                    default CB_DEFAULT_MAX_PERIODS swing periods */
    double max_speed;            /* m/s: the fastest |speed| at an e-stop (the limited braking's command) */
    double min_cycle;            /* s: the shortest cycle of a request; 0: continuous requests only */
    int robust;                  /* 1: requests may have E > 0 (room for the band) */
    int budget_set;              /* 0: the budgets below are CB_PROOF_AFTER, CB_SEARCH_TRIALS, CB_FALLBACK_TRIALS */
    int proof_after, search_trials, fallback_trials; /* else these (tests change them) */
} cb_planner_limits;

/* The time-optimal family's shaping stage (optimal.py's shortest_time_optimal, method.md §7), provided by
   cb_optimal.c: from the shaping problem's parameters (its start, X, cycle, band; family and n unused) the
   shortest feasible stop up to t_max, `progress` called with every shaping time tried (a nonzero return ends
   it: *cancelled = 1). It writes the shaping stage's command (breaks from 0 at its start: segments + 1,
   coefficients segments x order) into the given storage, and T, feasible, reason and note. work: its own
   workspace (the planner's problem workspace, cb_planner_limits sized). */
typedef struct {
    int feasible;
    double T;
    int segments, order;
    double *breaks, *coefficients;
    int capacity_segments, capacity_order;
    char reason[CB_PLAN_TEXT_SIZE], note[CB_PLAN_TEXT_SIZE];
} cb_shaping_stage;

typedef cb_status (*cb_time_optimal_fn)(const cb_problem_params *params, double t_max, cb_progress progress,
                                        void *context, void *work, size_t work_size, cb_shaping_stage *out,
                                        int *cancelled, char *reason, size_t reason_size);

typedef struct cb_planner cb_planner;

/* Bytes of workspace (8-byte aligned) a planner with these limits needs; 0 when they are out of range. */
size_t cb_planner_size(const cb_planner_limits *limits);

/* Lays the planner out in the workspace (cb_planner_size bytes, 8-byte aligned); *planner points into it. */
cb_status cb_planner_init(const cb_planner_limits *limits, void *workspace, size_t workspace_size,
                          cb_planner **planner, char *reason, size_t reason_size);

/* 1 when the time-optimal family runs in the core (cb_time_optimal_stage linked in), else 0. */
int cb_planner_has_time_optimal(void);

/* Planner.calculate (plan.py; method.md §2-7): at rest an empty plan; else the travel direction and frame,
   the braking stage as applied on the request's cycle (method.md §2, §6), a limit the e-stop or the braking
   breaks (infeasible, with the braking command), the robust band (§7), the shaping problem of the family
   and N, the shortest feasible T up to max_shaping_time (§5) or the given T snapped to the family's grid
   (§6), under a speed or rear limit with search_budget.py's budget (the impossible-stop proof after
   CB_PROOF_AFTER shaping times, with a rear limit; at most CB_SEARCH_TRIALS), the caller's progress called
   first with every shaping time tried (nonzero: *cancelled = 1, out meaningless). An infeasible plan's reason
   is the proof's, or the shaping reason with the limits held (plan.py's texts). out's breaks and
   coefficients point into the planner. CB_EINVAL: a request out of range or beyond the limits (the reason
   says which); CB_ENOSPACE: the planner's room or the problem's allowances ran out; CB_EFAIL: a dense LP
   failed (cb_exchange.h), or the time-optimal stage left its cycle grid to the caller (cb_optimal.h's
   CB_OPTIMAL_NEAR, CB_OPTIMAL_WIDE) - the caller's Python path (plan.py) takes those. */
cb_status cb_plan_calculate(cb_planner *planner, const cb_request *request, cb_progress progress, void *context,
                            cb_plan *out, int *cancelled, char *reason, size_t reason_size);

/* The braking stage of the planner's last plan (its limited command's breaks and levels inside the planner, valid
   until its next call); CB_EINVAL when the last plan had none (at rest, full deceleration, or none yet). */
cb_status cb_planner_stage(const cb_planner *planner, cb_stage *stage, char *reason, size_t reason_size);

/* The fallback chain's log: level 0 info, 1 warning, 2 error; text UTF-8 (controller.py's messages). */
typedef void (*cb_plan_log_fn)(void *context, int level, const char *text);

/* What cb_plan_with_fallback returns beyond the plan. */
typedef struct {
    int requested_feasible;      /* the requested family (with its robustness) was feasible */
    int family, inputs;          /* what runs; CB_FULL_DECELERATION (inputs 0) for the last resort */
    int has_limit_plan;          /* 1: limit_plan below is the last plan with a braking stage (its X) */
    cb_plan limit_plan;          /* (its command not kept: segments 0, breaks NULL) */
} cb_fallback_result;

/* controller.py's _plan_with_fallback (docs/limits.md, "the fallback chain"): with a rear limit the
   impossible-stop proof first (then full deceleration: "no shaped stop exists"); then the request and its
   fallback.py variants (each distinct once; own-time families drop the shaping time), the variants sharing a
   budget of CB_FALLBACK_TRIALS shaping times; else full deceleration (TORB: -a_max for |v| / a_max). The
   request's max_shaping_time and shaping time are the controller's (NAN). progress (cancellation) is called
   with every shaping time tried and with NAN between variants; nonzero: *cancelled = 1. log may be NULL. */
cb_status cb_plan_with_fallback(cb_planner *planner, const cb_request *request, cb_progress progress,
                                void *context, cb_plan_log_fn log, void *log_context, cb_plan *out,
                                cb_fallback_result *result, int *cancelled, char *reason, size_t reason_size);

#endif
