/* The time-optimal shaping stage's own solves (docs/method.md §7, "Time-optimal shaping stage"; optimal.py):
   the end conditions of §3 for a bang-bang command (u'' = ±a_max on arcs, switches alternating the gaps g and
   P - g), their Jacobian in closed form, a damped Newton method on them started from the fine-step LP optimum's
   switches, and the Newton on the arc durations of a command with holds u' = ±v_max (docs/limits.md). The exact
   check of the result (extrema, X, v_max, the rear limit) stays with the caller (the shaping problem).

   Nothing allocated, nothing global: the caller passes every array and, where one is needed, a workspace of
   cb_bang_bang_work_size doubles. */
#ifndef CB_BANG_BANG_H
#define CB_BANG_BANG_H

#include <stddef.h>

#include "cb_status.h"

#define CB_BANG_BANG_RESIDUAL_TOL 1e-12 /* m/s: the largest end-condition residual accepted (optimal.py) */
#define CB_BANG_BANG_MAXITER 100        /* Newton iterations (each: one Jacobian, up to 60 step halvings) */

/* The state the shaping stage starts from and the rig (optimal.py's problem.rig, problem.start). */
typedef struct {
    double omega;   /* rad/s: w = sqrt(g / L) */
    double period;  /* s: the swing period P = 2 pi / w (rig.period) */
    double length;  /* m: L */
    double a_max;   /* m/s^2 */
    double v;       /* m/s: u'(0) of the shaping stage (v_d) */
    double z[2];    /* the swing state z_d (re, im; rad/s, L z in m/s) at the start of shaping */
} cb_bang_bang_problem;

/* What a solve found: the command as `arcs` constant levels of u'' on breaks[0 .. arcs] (breaks[0] = 0,
   breaks[arcs] = T) when found = 1; else found = 0 and `why` says which test failed. */
typedef struct {
    int found;
    int arcs;          /* pieces of the command (k + 1 for k switches) */
    int sigma;         /* sign of the first arc (cb_bang_bang_from_guess) */
    int switches;      /* k (cb_bang_bang_from_guess) */
    int iterations;    /* Newton iterations spent */
    double T;          /* s: the shaping time, breaks[arcs] */
    double residual;   /* max |end-condition residual| at the solution (m/s) */
    double x[3];       /* the unknowns at the solution, (s1, g, T) or for k = 2 (s1, s2, T) */
    char why[CB_REASON_SIZE];
} cb_bang_bang_result;

/* Doubles of workspace cb_bang_bang_from_guess and cb_hold_arcs_from_guess need for a guess of n steps
   (0 for n < 1). */
size_t cb_bang_bang_work_size(int n);

/* method.md §7: k switching times from s1 with the alternating gaps `gap` and `period - gap` (optimal.py's
   switch_times: s1 + the running sum of the gaps, in order). */
void cb_switch_times(double s1, double gap, int k, double period, double *out);

/* method.md §7: the bang-bang command of first-arc sign sigma (±1) with k >= 2 switches for the unknowns
   x = (s1, s2, T) (k = 2: the switches sorted) or (s1, g, T) (k >= 3, cb_switch_times): breaks (k + 2: 0, the
   switches, T) and levels (k + 1: sigma a_max (-1)^j). CB_EINVAL for k < 2, sigma not ±1, NULL. */
cb_status cb_bang_bang_arcs(int sigma, int k, const double *x, double period, double a_max, double *breaks,
                            double *levels, char *reason, size_t reason_size);

/* method.md §3 for the bang-bang command of cb_bang_bang_arcs: residual[0..3) = (Re, Im) of
   int_0^T u'' e^{-iws} ds + L z_d and int_0^T u'' ds + v_d (m/s), and when jacobian is not NULL its 3 x 3
   derivatives by x (row-major), in closed form: d/d b_j of the swing row is (l_{j-1} - l_j) e^{-i w b_j} at a
   switch and l_k e^{-i w T} at T; of the speed row l_{j-1} - l_j and l_k; through b(x) (k >= 3: d b_j / d g is
   1 after an odd number of gaps, 0 after an even one). breaks: k + 2 doubles, levels: k + 1 (scratch, returned
   as cb_bang_bang_arcs's). CB_EINVAL for a bad problem, k outside 2..128, sigma not ±1, NULL. */
cb_status cb_bang_bang_residual(const cb_bang_bang_problem *p, int sigma, int k, const double *x, double *breaks,
                                double *levels, double *residual, double *jacobian, char *reason,
                                size_t reason_size);

/* method.md §7: the exact bang-bang command from the fine-step LP optimum (optimal.py's _exact_from_guess up to
   the exact check): the n step levels (any scale: divided by their largest |level|) of duration T_guess / n
   give the switches (a change of sign; an intermediate step between opposite signs holds one at the point
   where its level interpolates, and replaces the ones at its ends), k of them, sigma the sign of the first step
   (+1 for 0). For k >= 2 a damped Newton method (cb_bang_bang_residual's Jacobian, LU with partial pivoting,
   the step halved until max |residual| decreases; it stops at a zero residual, a step below 1e-15 |x|, or no
   decrease) from (s1, s2, T_guess) (k = 2) or (s1, s2 - s1, T_guess), where optimal.py runs MINPACK's hybrid
   Powell method (scipy.optimize.root 'hybr', xtol 1e-15). Accepted (found = 1) as optimal.py accepts: max
   |residual| <= CB_BANG_BANG_RESIDUAL_TOL, no break more than 1e-12 s before the previous one and |T - T_guess|
   <= 2 T_guess / n. breaks: 2 n + 2 doubles, levels: 2 n + 1 (k <= 2 n), work: cb_bang_bang_work_size(n).
   CB_EINVAL (n < 2, NULL, levels or T_guess not finite, no level nonzero, a bad problem), CB_ENOSPACE. */
cb_status cb_bang_bang_from_guess(const cb_bang_bang_problem *p, int n, const double *guess, double T_guess,
                                  double *work, size_t work_size, double *breaks, double *levels,
                                  cb_bang_bang_result *result, char *reason, size_t reason_size);

/* docs/limits.md and method.md §7, the speed limit binding: for `arcs` arcs of u'' = a_max signs[j] (signs in
   -1, 0, +1) of durations d, with the hold arcs holds[0 .. arcs - 3) (signs 0) at the speeds held[]: residual
   (arcs doubles) = the three end conditions of §3 (as cb_bang_bang_residual) and u'(start of hold i) - held[i];
   jacobian (arcs x arcs, row-major, may be NULL) in closed form (d b_m / d d_i = 1 for m > i). work:
   cb_bang_bang_work_size(arcs) doubles. */
cb_status cb_hold_arcs_residual(const cb_bang_bang_problem *p, int arcs, const int *signs, const int *holds,
                                const double *held, const double *d, double *work, size_t work_size,
                                double *residual, double *jacobian, char *reason, size_t reason_size);

/* docs/limits.md and method.md §7 (optimal.py's _arc_sequence and _exact_with_holds up to the exact check): the
   n step command levels of the fine-step LP optimum (T_guess / n each) as arcs, each step taken to the nearest
   of -peak, 0, +peak (round half to even); usable when the 0-arcs number arcs - 3, none is first, and on each
   the guess' speed u'(0) + running sum of level dt reaches |v| >= v_max (1 - 1e-6) (held: ±v_max with the sign
   of the largest |speed| on it, the first such). Then the damped Newton of cb_bang_bang_from_guess on the arc
   durations (cb_hold_arcs_residual) from the LP's, accepted when max |residual| <= CB_BANG_BANG_RESIDUAL_TOL,
   every duration >= -1e-12 and their sum < T_guess; the durations are then clipped at 0: levels (arcs: a_max
   sign), breaks (arcs + 1: 0 and the running sum), T = breaks[arcs]. breaks: n + 1 doubles, levels: n, work:
   cb_bang_bang_work_size(n). CB_EINVAL as cb_bang_bang_from_guess and for v_max not > 0. */
cb_status cb_hold_arcs_from_guess(const cb_bang_bang_problem *p, double v_max, int n, const double *guess,
                                  double T_guess, double *work, size_t work_size, double *breaks, double *levels,
                                  cb_bang_bang_result *result, char *reason, size_t reason_size);

#endif
