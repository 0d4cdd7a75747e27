/* The exact check of a candidate shaping stage (docs/method.md §5, "checked against the exact extrema of the
   closed-form response"): under inputs p of a basis (method.md §4), the peak |u''|, how far the payload or
   trolley pass X, v_max and the rear limit -R, with their times, and the candidates the exchange adds to the
   LP. A port of shaping.py's check (feasibility.ShapingProblem.check); nothing allocated, nothing global:
   the caller passes every array and the workspace. */
#ifndef CB_SHAPING_H
#define CB_SHAPING_H

#include <stddef.h>

#include "cb_bases.h"
#include "cb_limit_rows.h"
#include "cb_response.h"
#include "cb_status.h"

#define CB_POSITION_TOL 1e-10 /* m: allowed overshoot of X by rounding */
#define CB_ACCEL_MARGIN 1e-9  /* relative: feasibility asks peak <= a_max (1 - margin) */

/* The exact extrema of one candidate (shaping.py's Check without the robust band's ratio). */
typedef struct {
    double peak, t_peak;          /* max |u''| (m/s^2) and its time (s, from the start of shaping) */
    double overshoot, t_overshoot; /* max(x_p, u) - X (m): the larger of the payload's and the trolley's peaks */
    double speed_over, t_speed;   /* max |u'| - v_max (m/s), its time; 0, 0 without v_max */
    double rear_over, t_rear;     /* -R - min(x_p, u) (m), its time; 0, 0 without the rear limit */
    int extrema;                  /* t_extrema's count: every local extremum of u'' inside segments, then t_peak */
    int peaks;                    /* candidate maxima (value, time): the payload's, then the trolley's */
    int payload_peaks;            /* of which the payload's */
    int beyond;                   /* t_beyond's count: the candidates' times beyond X + lift s^2 + POSITION_TOL */
} cb_check;

/* Doubles of workspace cb_rear_overshoot (method.md §5, the LP's rear limit -R <= u, x_p) needs for a
   response of `segments` x `order`: the mirrored response's coefficients and break states, M K + 4 (M + 1). */
size_t cb_rear_workspace(int segments, int order);

/* How far the trolley or payload pass -R over the propagated response r (method.md §5, the LP's rear limit
   -R <= u, x_p, exact): out = (-R - low, t), (low, t) the smaller (value, time) pair of the payload's and the
   trolley's minima (the payload's among equals), each the maximum of the mirrored response (x -> -x:
   coefficients and start state negated) as cb_position_peaks finds it. rear >= 0 (m), period > 0 (s). */
cb_status cb_rear_overshoot(const cb_response *r, double period, double rear, double *work, size_t work_size,
                            double out[2], char *reason, size_t reason_size);

/* Doubles of workspace cb_shaping_check (method.md §5's exact check) needs for basis b: the response's and the
   mirrored response's coefficients and break states, 2 (M K + 4 (M + 1)). */
size_t cb_check_workspace(const cb_basis *b);

/* The exact check of inputs p (N doubles) of basis b for `problem` (method.md §5): the response from the start
   state under u'' = sum_j p_j b_j (§4), its peak |u''| with every local extremum of u'' (cb_acceleration_extrema),
   the payload's and trolley's candidate maxima (cb_position_peaks; overshoot from the larger best, the
   payload's among equals), the times of the candidates beyond X + lift s^2 + CB_POSITION_TOL (the margin LP's
   moved limit; lift in m/s^2), the peak speed over v_max and the rear overshoot (cb_rear_overshoot).
   period: the swing period 2 pi / w (s). Arrays: t_extrema M max(order - 2, 0) + 1 doubles, peaks 2 capacity,
   t_beyond capacity; CB_ENOSPACE when the candidates exceed capacity (out->peaks then says how many there
   are; nothing else of out is meaningful). */
cb_status cb_shaping_check(const cb_limit_problem *problem, const cb_basis *b, const double *p, double lift,
                           double period, double *work, size_t work_size, int capacity, double *peaks,
                           double *t_beyond, double *t_extrema, cb_check *out, char *reason, size_t reason_size);

#endif
