/* The one request and its plan (docs/method.md §2-7): the library's StopRequest -> Planner.calculate ->
   BrakingPlan, and the types the controller (cb_controller) consumes. This header fixes the types shared by
   the plan assembly (cb_plan.c), the time-optimal stage (cb_optimal.c) and the controller; the functions are
   declared by the module that implements them.

   Units SI. The request's state is in the plant's x axis; a plan's command is in its travel frame
   (x_travel = direction * x), t in s from the e-stop. */
#ifndef CB_PLAN_H
#define CB_PLAN_H

#include <stddef.h>

#include "cb_braking.h"
#include "cb_status.h"

#define CB_TIME_OPTIMAL 3          /* family codes (Family.code; CB_STEPS 1, CB_POLY 2 in cb_bases.h) */
#define CB_FULL_DECELERATION 0     /* the fallback with no swing control (FULL_DECELERATION_CODE) */
#define CB_MAX_INPUTS 64           /* the schema's range of N */
#define CB_DEFAULT_MAX_PERIODS 20  /* the longest shaping time searched by default: swing periods */
#define CB_PLAN_TEXT_SIZE 512      /* bytes of a plan's name, reason and note */

typedef struct {
    cb_rig rig;                    /* L, a_max, g, v_max, rear limit (HUGE_VAL: none) */
    double speed, angle, rate;     /* the e-stop state: trolley speed (m/s), swing angle (rad), rate (rad/s) */
    int family;                    /* CB_STEPS, CB_POLY or CB_TIME_OPTIMAL */
    int inputs;                    /* N (ignored by the time-optimal family) */
    double shaping_time;           /* s; NAN: the shortest feasible one */
    double max_shaping_time;       /* s; NAN: CB_DEFAULT_MAX_PERIODS swing periods */
    double cycle_time;             /* s; 0: continuous */
    double robust;                 /* the robust tolerance E >= 0 */
} cb_request;

typedef struct {
    int feasible;                  /* 0: the braking stage only (or nothing), and `reason` says why */
    int direction;                 /* +-1: the travel frame's x = direction * the plant's x */
    int family, inputs;            /* what was planned (CB_FULL_DECELERATION for the controller's last resort) */
    int has_stage;                 /* 0: no braking stage (at rest; full deceleration) */
    double alpha;                  /* w t_d (rad) */
    double braking_time;           /* t_d as applied (s; whole cycles on a grid) */
    double safety_limit;           /* X (m, travel frame, from the trolley at the e-stop) */
    double shaping_time;           /* T (s); NAN when infeasible */
    double cycle_time;             /* s; 0: continuous */
    double robust;                 /* E */
    int segments, order;           /* u''(t) = sum_k coefficients[m * order + k] (t - breaks[m])^k on
                                      [breaks[m], breaks[m + 1]), m < segments; order >= 1 */
    double *breaks;                /* segments + 1 values, caller/planner storage (capacity below) */
    double *coefficients;          /* segments * order values */
    int capacity_segments, capacity_order;  /* the storage's room */
    int n_inputs;                  /* the family's inputs (steps' levels, poly's coefficients; 0 otherwise) */
    double inputs_values[CB_MAX_INPUTS];
    char name[CB_PLAN_TEXT_SIZE];   /* plan_name: proposed-steps-4, proposed-poly-5-robust-0.1, time-optimal */
    char reason[CB_PLAN_TEXT_SIZE]; /* why infeasible ("" when feasible) */
    char note[CB_PLAN_TEXT_SIZE];   /* e.g. "a limit binds: ..." ("" when none) */
} cb_plan;

#endif
