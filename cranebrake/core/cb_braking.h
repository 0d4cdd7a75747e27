/* The braking stage (docs/method.md §2, paper eqs. 8-11): full deceleration from the e-stop state until the
   farthest point of trolley and payload, X; on a controller's cycle grid whole cycles; under a speed limit or a
   rear limit the limited braking of docs/limits.md. And the reachable-set lower bound of the shaping time
   (method.md §3, §7). A port of braking.py, limited_braking.py and reachable.py: everything in the travel frame
   (x forward in the direction of travel, the trolley at u = 0 at the e-stop). Nothing allocated (the limited
   braking's sampled command lives in the caller's workspace), nothing global. */
#ifndef CB_BRAKING_H
#define CB_BRAKING_H

#include <stddef.h>

#include "cb_response.h"
#include "cb_status.h"

#define CB_SEARCH_PER_PERIOD 64 /* grid points per swing period when bracketing the zeros of x_p' and u' */
#define CB_REAR_TOL 1e-10       /* m: allowed pass of the rear limit by rounding */
#define CB_MAX_CYCLES 100000000 /* the most cycles of a sampled limited braking */
#define CB_BOUND_CELLS 32       /* reachable-set bound: cells per swing period, */
#define CB_BOUND_PHASES 16      /* phases of (mu_2, mu_3) x tilts towards the velocity row on the coarse grid, */
#define CB_BOUND_TILTS 9
#define CB_BOUND_REFINE 5       /* then two local refinements of 5 x 5 directions */

typedef struct {
    double length, a_max, gravity; /* L (m), a_max (m/s^2), g (m/s^2): positive and finite */
    double v_max, rear_limit;      /* |u'| <= v_max (m/s, > 0), u, x_p >= -rear_limit (m, >= 0); HUGE_VAL: none */
} cb_rig;

typedef struct {
    double u, v, z[2]; /* trolley position (m), velocity (m/s), swing state z = theta' + i w theta (rad/s) */
} cb_state;

typedef struct {
    double alpha, duration, safety_limit; /* w t_d (rad), t_d (s), X (m, from the trolley at the e-stop) */
    cb_state start, end;                  /* the state at the e-stop and at the end of the applied braking */
    double duration_applied;              /* s: t_d, or whole cycles >= t_d on a cycle grid */
    int limited;                          /* 0: u'' = -a_max over [0, duration_applied] (nothing when that is 0);
                                             1: the limited braking's command breaks[0..segments],
                                             levels[0..segments) (segments = 0: no command) */
    int segments;
    const double *breaks, *levels;        /* inside the caller's workspace (NULL when not limited) */
} cb_stage;

/* Checks the rig's values; CB_EINVAL naming the value otherwise. */
cb_status cb_rig_check(const cb_rig *rig, char *reason, size_t reason_size);

/* alpha - sin alpha without cancellation for small alpha (its series below 0.1): the left side of eq. 11. */
double cb_alpha_minus_sin(double alpha);

/* The root alpha >= 0 of alpha - sin alpha = ratio (eq. 11; 0 for ratio <= 0), by cb_brent on
   [lower or 0, ratio + 1], lower = min((6 ratio)^(1/3), ratio + 1) / 2, to 4 eps relative. */
cb_status cb_solve_alpha(double ratio, double *alpha, char *reason, size_t reason_size);

/* The closed form of method.md §1 under u'' = -a_max from `start` after t: out = (u, x_p, x_p', Re z, Im z)
   with x_p = u - L Im z / w, x_p' = u' - L Re z. */
void cb_decelerated(const cb_rig *rig, const cb_state *start, double t, double out[5]);

/* The braking stage of method.md §2 from the e-stop state (speed m/s, angle rad, rate rad/s; travel frame):
   from cruise t_d = alpha / w with alpha from eq. 11; from a general state the time of the largest max(u, x_p)
   among t = 0, the trolley's stop and the downward zeros of x_p' under full deceleration. stage->end is the
   state at t_d, duration_applied = t_d, limited = segments = 0. */
cb_status cb_braking_stage(const cb_rig *rig, double speed, double angle, double rate, cb_stage *stage,
                           char *reason, size_t reason_size);

/* docs/limits.md: breaks and levels of u'' of the lowest-velocity braking from u' = v0 (0 <= v0): -a until
   -v_max (then hold), or until the arrest at +a that brings the trolley to rest at -rear (rear = HUGE_VAL: no
   arrest). Returns the number of segments (1..3; 0 when neither limit exists); breaks needs 4, levels 3. */
int cb_velocity_profile(const cb_rig *rig, double v0, double rear, double breaks[4], double levels[3]);

/* docs/limits.md, the profile sampled on the cycle grid: one constant level per cycle up to `horizon`
   (max(1, ceil(horizon / cycle - 1e-9)) cycles), each the profile's velocity change over the cycle divided by
   the cycle (the velocity linearly interpolated at the cycle ends, constant after the last break). grid needs
   cycles + 1 and sampled cycles doubles; *cycles is written; CB_ENOSPACE when capacity < cycles. */
cb_status cb_sampled_profile(int segments, const double *breaks, const double *levels, double v0, double cycle,
                             double horizon, int capacity, double *grid, double *sampled, int *cycles, char *reason,
                             size_t reason_size);

/* docs/limits.md: the time of the largest max(u, x_p) of the (propagated) response r among t = 0, the trolley's
   first stop and the downward zeros of x_p' up to the first one after it, bracketed on a grid of
   CB_SEARCH_PER_PERIOD points per swing period over [0, horizon] and refined by cb_brent. */
cb_status cb_farthest_time(const cb_response *r, double period, double horizon, double *time, char *reason,
                           size_t reason_size);

/* The doubles of workspace cb_apply_braking and cb_limited_braking need for this rig, start state (the e-stop
   state in plant form, u = 0) and cycle (0: no grid); 0 when the rig has no limit. */
size_t cb_braking_work_size(const cb_rig *rig, const cb_state *start, double cycle);

/* The limited braking of docs/limits.md from `start` (u = 0, 0 <= v0): the profile of cb_velocity_profile
   (on a cycle grid sampled, with the arrest aimed at -R + a h^2), t_d from cb_farthest_time, X the largest
   max(u, x_p) there, the applied command up to t_d or whole cycles >= t_d (zero after the profile's last
   break). The command is written into work. */
cb_status cb_limited_braking(const cb_rig *rig, const cb_state *start, double cycle, double *work,
                             size_t work_size, cb_stage *stage, char *reason, size_t reason_size);

/* The braking stage as applied (method.md §2; docs/realtime.md): cb_braking_stage, lasting
   ceil(t_d / h - 1e-9) cycles on a cycle grid h (cycle = 0: none); where that full deceleration would pass
   -v_max or the rear limit (and the e-stop speed is within v_max), cb_limited_braking instead. */
cb_status cb_apply_braking(const cb_rig *rig, double speed, double angle, double rate, double cycle, double *work,
                           size_t work_size, cb_stage *stage, char *reason, size_t reason_size);

/* min of the trolley and payload positions (m) over the braking command (breaks[0..segments],
   levels[0..segments)) from `start` (method.md §5's exact extrema, mirrored); with no command (segments = 0)
   their positions at the start. work needs 5 segments + 4 doubles. */
cb_status cb_braking_lowest(const cb_rig *rig, const cb_state *start, int segments, const double *breaks,
                            const double *levels, double *work, size_t work_size, double *lowest, char *reason,
                            size_t reason_size);

/* method.md §3, §7 (reachable.py): a lower bound (s) on any T for which |u''| <= a on [0, T] reaches
   int u'' = v and int u'' e^{-iws} ds = swing (re, im): for directions mu on a coarse grid of 16 phases x 9
   tilts, refined twice around the best by 5 x 5, the first T with a int_0^T |f_mu| >= mu . target, the
   integral bounded from above cell by cell (CB_BOUND_CELLS per period). */
cb_status cb_shortest_time_bound(double v, const double swing[2], double a, double omega, double *bound,
                                 char *reason, size_t reason_size);

#endif
