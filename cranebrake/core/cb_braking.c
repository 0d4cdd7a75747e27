/* The braking stage of docs/method.md §2 and docs/limits.md, and the reachable-set bound of method.md §3, §7 (a
   port of braking.py, limited_braking.py and reachable.py: the same grids, brackets and candidate orders; the
   roots by cb_brent). */
#include "cb_braking.h"

#include <math.h>
#include <stdio.h>

#include "cb_extrema.h"
#include "cb_root.h"

#define CB_PI 3.14159265358979323846
#define ROOT_XTOL 1e-300
#define ROOT_RTOL CB_ROOT_RTOL_MIN
#define MAX_GRID 1000000000.0 /* the most points of a bracketing grid */

/* w = sqrt(g / L) (method.md §1, eq. 2) */
static double omega_of(const cb_rig *rig)
{
    return sqrt(rig->gravity / rig->length);
}

/* the swing period 2 pi / w (method.md §1) */
static double period_of(double omega)
{
    return 2.0 * CB_PI / omega;
}

/* CB_EINVAL with `text` as the reason */
static cb_status invalid(char *reason, size_t reason_size, const char *text)
{
    cb_set_reason(reason, reason_size, text);
    return CB_EINVAL;
}

cb_status cb_rig_check(const cb_rig *rig, char *reason, size_t reason_size)
{
    char text[2 * CB_REASON_SIZE]; /* (cb_set_reason truncates) */
    if (rig == NULL)
        return invalid(reason, reason_size, "the rig is NULL");
    if (!(rig->length > 0.0 && rig->length < HUGE_VAL && rig->a_max > 0.0 && rig->a_max < HUGE_VAL &&
          rig->gravity > 0.0 && rig->gravity < HUGE_VAL && rig->v_max > 0.0 && rig->rear_limit >= 0.0)) {
        snprintf(text, sizeof text, "rig: length = %g m, a_max = %g m/s^2, gravity = %g m/s^2 (positive, finite), "
                 "v_max = %g m/s (> 0), rear_limit = %g m (>= 0)", rig->length, rig->a_max, rig->gravity,
                 rig->v_max, rig->rear_limit);
        return invalid(reason, reason_size, text);
    }
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

/* the rig and the e-stop state (speed m/s, angle rad, rate rad/s) finite and in range (method.md §2's input) */
static cb_status check_state(const cb_rig *rig, double speed, double angle, double rate, char *reason,
                             size_t reason_size)
{
    char text[2 * CB_REASON_SIZE]; /* (cb_set_reason truncates) */
    cb_status status = cb_rig_check(rig, reason, reason_size);
    if (status != CB_OK)
        return status;
    if (!(isfinite(speed) && isfinite(angle) && isfinite(rate))) {
        snprintf(text, sizeof text, "the e-stop state speed = %g m/s, angle = %g rad, rate = %g rad/s must be "
                 "finite", speed, angle, rate);
        return invalid(reason, reason_size, text);
    }
    return CB_OK;
}

/* the number of points of a bracketing grid over [0, horizon] (numpy's linspace count of braking.py), 0 when
   it would exceed MAX_GRID */
static int grid_points(double horizon, double period)
{
    double n = ceil(horizon / period * CB_SEARCH_PER_PERIOD);
    return n >= 0.0 && n < MAX_GRID ? (int)n + 2 : 0;
}

/* point i of linspace(0, horizon, n) */
static double grid_at(int i, int n, double horizon)
{
    return i == n - 1 ? horizon : i * (horizon / (n - 1));
}

double cb_alpha_minus_sin(double alpha)
{
    if (fabs(alpha) < 0.1) {
        double a2 = alpha * alpha;
        return alpha * a2 / 6.0 * (1.0 - a2 / 20.0 * (1.0 - a2 / 42.0 * (1.0 - a2 / 72.0)));
    }
    return alpha - sin(alpha);
}

/* eq. 11's residual alpha - sin alpha - ratio, ratio = *context */
static double eq11(const void *context, double alpha)
{
    return cb_alpha_minus_sin(alpha) - *(const double *)context;
}

cb_status cb_solve_alpha(double ratio, double *alpha, char *reason, size_t reason_size)
{
    double upper, lower, third;
    if (alpha == NULL || isnan(ratio) || ratio == HUGE_VAL)
        return invalid(reason, reason_size, "cb_solve_alpha: the ratio w v / a is not finite (or alpha is NULL)");
    if (ratio <= 0.0) {
        *alpha = 0.0;
        cb_set_reason(reason, reason_size, "");
        return CB_OK;
    }
    upper = ratio + 1.0; /* alpha - sin alpha >= alpha - 1 */
    third = pow(6.0 * ratio, 1.0 / 3.0);
    lower = (upper < third ? upper : third) * 0.5;
    return cb_brent(eq11, &ratio, cb_alpha_minus_sin(lower) < ratio ? lower : 0.0, upper, ROOT_XTOL, ROOT_RTOL, 500,
                    alpha, reason, reason_size);
}

void cb_decelerated(const cb_rig *rig, const cb_state *start, double t, double out[5])
{
    double w = omega_of(rig), c = -rig->a_max, s[5];
    cb_evolve(w, rig->length, start->u, start->v, start->z, &c, 1, t, s);
    out[0] = s[2];
    out[1] = s[2] - rig->length * s[4] / w;
    out[2] = s[1] - rig->length * s[3];
    out[3] = s[3];
    out[4] = s[4];
}

typedef struct { /* full deceleration from `start` (method.md §2) */
    const cb_rig *rig;
    const cb_state *start;
} decelerated_context;

/* x_p'(t) under full deceleration (method.md §2) */
static double payload_velocity(const void *context, double t)
{
    const decelerated_context *d = context;
    double out[5];
    cb_decelerated(d->rig, d->start, t, out);
    return out[2];
}

/* the stage at t_d under full deceleration from stage->start (braking.py's _stage_at) */
static void stage_at(const cb_rig *rig, cb_stage *stage, double t_d)
{
    double out[5];
    cb_decelerated(rig, &stage->start, t_d, out);
    stage->alpha = omega_of(rig) * t_d;
    stage->duration = stage->duration_applied = t_d;
    stage->safety_limit = out[1] > out[0] ? out[1] : out[0];
    stage->end.u = out[0];
    stage->end.v = stage->start.v - rig->a_max * t_d;
    stage->end.z[0] = out[3];
    stage->end.z[1] = out[4];
}

/* max(u, x_p) under full deceleration at t, kept in (*best, *best_t) when larger (the first of equals) */
static void farther(const cb_rig *rig, const cb_state *start, double t, double *best, double *best_t)
{
    double out[5], value;
    cb_decelerated(rig, start, t, out);
    value = out[1] > out[0] ? out[1] : out[0];
    if (value > *best) {
        *best = value;
        *best_t = t;
    }
}

cb_status cb_braking_stage(const cb_rig *rig, double speed, double angle, double rate, cb_stage *stage,
                           char *reason, size_t reason_size)
{
    cb_status status = check_state(rig, speed, angle, rate, reason, reason_size);
    double w, a, L, horizon, best = -HUGE_VAL, best_t = 0.0, previous;
    decelerated_context context = {rig, NULL};
    int n;
    if (status != CB_OK)
        return status;
    if (stage == NULL)
        return invalid(reason, reason_size, "cb_braking_stage: the stage is NULL");
    w = omega_of(rig);
    a = rig->a_max;
    L = rig->length;
    stage->start.u = 0.0;
    stage->start.v = speed;
    stage->start.z[0] = rate;
    stage->start.z[1] = w * angle;
    stage->limited = stage->segments = 0;
    stage->breaks = stage->levels = NULL;
    context.start = &stage->start;
    if (angle == 0.0 && rate == 0.0) { /* from cruise: eq. 11 */
        double alpha;
        if (speed <= 0.0) {
            stage->alpha = stage->duration = stage->safety_limit = stage->duration_applied = 0.0;
            stage->end = stage->start;
            return CB_OK;
        }
        status = cb_solve_alpha(w * speed / a, &alpha, reason, reason_size);
        if (status == CB_OK)
            stage_at(rig, stage, alpha / w);
        return status;
    }
    /* a general state: candidates t = 0, the trolley's stop and every downward zero of x_p' */
    horizon = (fabs(speed) + L * hypot(stage->start.z[0], stage->start.z[1]) + 2.0 * a / w) / a + period_of(w);
    n = grid_points(horizon, period_of(w));
    if (n == 0)
        return invalid(reason, reason_size, "cb_braking_stage: the search grid would exceed 1e9 points");
    farther(rig, &stage->start, 0.0, &best, &best_t);
    farther(rig, &stage->start, speed > 0.0 ? speed / a : 0.0, &best, &best_t);
    previous = payload_velocity(&context, 0.0);
    for (int i = 1; i < n; ++i) {
        double t = grid_at(i, n, horizon), value = payload_velocity(&context, t), root = t;
        if (previous > 0.0 && value <= 0.0) {
            if (value != 0.0) {
                status = cb_brent(payload_velocity, &context, grid_at(i - 1, n, horizon), t, ROOT_XTOL, ROOT_RTOL,
                                  100, &root, reason, reason_size);
                if (status != CB_OK)
                    return status;
            }
            farther(rig, &stage->start, root, &best, &best_t);
        }
        previous = value;
    }
    stage_at(rig, stage, best_t);
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

int cb_velocity_profile(const cb_rig *rig, double v0, double rear, double breaks[4], double levels[3])
{
    double a = rig->a_max, v_max = rig->v_max, peak, square, t1, hold;
    breaks[0] = 0.0;
    if (rear == HUGE_VAL) {
        if (v_max == HUGE_VAL)
            return 0;
        breaks[1] = (v0 + v_max) / a;
        levels[0] = -a;
        return 1;
    }
    /* full deceleration then full acceleration to rest at -rear: peak reverse speed sqrt((v0^2 + 2 a R) / 2) */
    square = 0.5 * (v0 * v0 + 2.0 * a * rear);
    peak = sqrt(0.0 > square ? 0.0 : square);
    if (v_max == HUGE_VAL || peak <= v_max) {
        t1 = (v0 + peak) / a;
        breaks[1] = t1;
        breaks[2] = t1 + peak / a;
        levels[0] = -a;
        levels[1] = a;
        return 2;
    }
    t1 = (v0 + v_max) / a;
    hold = (0.5 * v0 * v0 / a + rear - v_max * v_max / a) / v_max;
    hold = 0.0 > hold ? 0.0 : hold;
    breaks[1] = t1;
    breaks[2] = t1 + hold;
    breaks[3] = t1 + hold + v_max / a;
    levels[0] = -a;
    levels[1] = 0.0;
    levels[2] = a;
    return 3;
}

/* numpy.interp(x, xp, fp) for increasing xp (n >= 2 points): fp's ends outside, fp[j] at a point of xp, the
   chord of [xp[j], xp[j+1]) inside */
static double interp(double x, int n, const double *xp, const double *fp)
{
    double slope, value;
    int j = 1;
    if (x > xp[n - 1])
        return fp[n - 1];
    if (x < xp[0])
        return fp[0];
    while (j < n && x >= xp[j])
        ++j;
    --j;
    if (j == n - 1 || xp[j] == x)
        return fp[j];
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]);
    value = slope * (x - xp[j]) + fp[j];
    if (isnan(value)) {
        value = slope * (x - xp[j + 1]) + fp[j + 1];
        if (isnan(value) && fp[j] == fp[j + 1])
            value = fp[j];
    }
    return value;
}

/* t rounded up to whole cycles, ceil(t / cycle - 1e-9) cycle (+ 0.0: no -0 from ceil(-1e-9)) */
static double whole_cycles(double t, double cycle)
{
    return (ceil(t / cycle - 1e-9) + 0.0) * cycle;
}

/* max(1, ceil(horizon / cycle - 1e-9)) cycles, 0 beyond CB_MAX_CYCLES */
static int cycles_of(double horizon, double cycle)
{
    double n = ceil(horizon / cycle - 1e-9);
    if (!(n <= CB_MAX_CYCLES))
        return 0;
    return n > 1.0 ? (int)n : 1;
}

cb_status cb_sampled_profile(int segments, const double *breaks, const double *levels, double v0, double cycle,
                             double horizon, int capacity, double *grid, double *sampled, int *cycles, char *reason,
                             size_t reason_size)
{
    double v_at[4], sum = 0.0, previous;
    int n;
    if (segments < 1 || segments > 3 || breaks == NULL || levels == NULL || cycles == NULL || capacity < 0 ||
        (capacity > 0 && (grid == NULL || sampled == NULL)) || !(cycle > 0.0 && cycle < HUGE_VAL) ||
        !isfinite(horizon) || !isfinite(v0))
        return invalid(reason, reason_size, "cb_sampled_profile: 1..3 segments, arrays, a positive finite cycle "
                                            "and a finite horizon and v0 needed");
    n = cycles_of(horizon, cycle);
    if (n == 0)
        return invalid(reason, reason_size, "cb_sampled_profile: more than 1e8 cycles");
    *cycles = n;
    if (capacity < n) {
        cb_set_reason(reason, reason_size, "cb_sampled_profile: the arrays are too small");
        return CB_ENOSPACE;
    }
    v_at[0] = v0 + 0.0;
    for (int k = 0; k < segments; ++k) { /* v0 + the cumulative velocity change at every break */
        double change = levels[k] * (breaks[k + 1] - breaks[k]);
        sum = k ? sum + change : change;
        v_at[k + 1] = v0 + sum;
    }
    previous = interp(0.0, segments + 1, breaks, v_at);
    grid[0] = 0.0;
    for (int i = 1; i <= n; ++i) {
        double t = (double)i * cycle, v = interp(t, segments + 1, breaks, v_at);
        grid[i] = t;
        sampled[i - 1] = (v - previous) / cycle;
        previous = v;
    }
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

typedef struct {
    const cb_response *r;
    int field;
} response_context;

/* one field of the response at t (method.md §1): u' (1) or x_p' (6) for the roots of docs/limits.md */
static double response_field(const void *context, double t)
{
    const response_context *c = context;
    double one[CB_RESPONSE_FIELDS];
    cb_response_at_one(c->r, t, one);
    return one[c->field];
}

/* limited_braking.py's _root: hi when f is zero there, else cb_brent on [lo, hi] */
static cb_status root_of(const response_context *c, double lo, double hi, double f_hi, double *root, char *reason,
                         size_t reason_size)
{
    if (f_hi == 0.0) {
        *root = hi;
        return CB_OK;
    }
    return cb_brent(response_field, c, lo, hi, ROOT_XTOL, ROOT_RTOL, 100, root, reason, reason_size);
}

/* max(u, x_p) of r at t, kept in (*best, *best_t) when larger (the first of equals) */
static void farther_on(const cb_response *r, double t, double *best, double *best_t)
{
    double one[CB_RESPONSE_FIELDS], value;
    cb_response_at_one(r, t, one);
    value = one[5] > one[2] ? one[5] : one[2];
    if (value > *best) {
        *best = value;
        *best_t = t;
    }
}

cb_status cb_farthest_time(const cb_response *r, double period, double horizon, double *time, char *reason,
                           size_t reason_size)
{
    cb_status status = cb_response_check(r, reason, reason_size);
    response_context trolley = {r, 1}, payload = {r, 6};
    double best = -HUGE_VAL, best_t = 0.0, stopped = 0.0, previous;
    int n;
    if (status != CB_OK)
        return status;
    if (time == NULL || !(period > 0.0 && period < HUGE_VAL) || !(horizon >= 0.0 && horizon < HUGE_VAL))
        return invalid(reason, reason_size, "cb_farthest_time: a NULL time, the period not positive and finite or "
                                            "the horizon not finite and >= 0");
    n = grid_points(horizon, period);
    if (n == 0)
        return invalid(reason, reason_size, "cb_farthest_time: the search grid would exceed 1e9 points");
    farther_on(r, 0.0, &best, &best_t);
    previous = response_field(&trolley, 0.0); /* the trolley's first stop */
    for (int i = 1; i < n; ++i) {
        double t = grid_at(i, n, horizon), value = response_field(&trolley, t);
        if (previous > 0.0 && value <= 0.0) {
            status = root_of(&trolley, grid_at(i - 1, n, horizon), t, value, &stopped, reason, reason_size);
            if (status != CB_OK)
                return status;
            farther_on(r, stopped, &best, &best_t);
            break;
        }
        previous = value;
    }
    previous = response_field(&payload, 0.0); /* the payload's maxima up to the first one after the stop */
    for (int i = 1; i < n; ++i) {
        double t = grid_at(i, n, horizon), value = response_field(&payload, t), root;
        if (previous > 0.0 && value <= 0.0) {
            status = root_of(&payload, grid_at(i - 1, n, horizon), t, value, &root, reason, reason_size);
            if (status != CB_OK)
                return status;
            farther_on(r, root, &best, &best_t);
            if (root >= stopped)
                break;
        }
        previous = value;
    }
    *time = best_t;
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

/* limited_braking.py's profile and horizon from `start`: the segments (0: no limit), or -1 when the grid
   would have too many cycles; *cycles = the sampled segments (or the profile's without a cycle) */
static int limited_profile(const cb_rig *rig, const cb_state *start, double cycle, double breaks[4],
                           double levels[3], double *horizon, int *cycles)
{
    double rear = rig->rear_limit;
    int segments;
    if (cycle > 0.0 && rear != HUGE_VAL)
        rear = rear - rig->a_max * cycle * cycle; /* room for the sampling (docs/limits.md) */
    segments = cb_velocity_profile(rig, start->v, rear, breaks, levels);
    if (segments == 0)
        return 0;
    *horizon = breaks[segments] + (fabs(start->v) + rig->length * hypot(start->z[0], start->z[1])) / rig->a_max +
               2.0 * period_of(omega_of(rig));
    *cycles = cycle > 0.0 ? cycles_of(*horizon, cycle) : segments;
    return *cycles == 0 ? -1 : segments;
}

size_t cb_braking_work_size(const cb_rig *rig, const cb_state *start, double cycle)
{
    double breaks[4], levels[3], horizon;
    int cycles;
    if (start == NULL || cb_rig_check(rig, NULL, 0) != CB_OK || !(cycle >= 0.0 && cycle < HUGE_VAL) ||
        !isfinite(start->v) || !isfinite(start->z[0]) || !isfinite(start->z[1]))
        return 0;
    if (limited_profile(rig, start, cycle, breaks, levels, &horizon, &cycles) <= 0)
        return 0;
    return 6 * ((size_t)cycles + 2);
}

cb_status cb_limited_braking(const cb_rig *rig, const cb_state *start, double cycle, double *work,
                             size_t work_size, cb_stage *stage, char *reason, size_t reason_size)
{
    char text[2 * CB_REASON_SIZE]; /* (cb_set_reason truncates) */
    cb_status status = cb_rig_check(rig, reason, reason_size);
    double profile[4], levels[3], horizon, t_d, t_applied, one[CB_RESPONSE_FIELDS], *b, *c;
    int segments, cycles, keep = 0;
    size_t need;
    cb_response r;
    if (status != CB_OK)
        return status;
    if (start == NULL || stage == NULL || !(cycle >= 0.0 && cycle < HUGE_VAL))
        return invalid(reason, reason_size, "cb_limited_braking: a NULL argument or the cycle not finite and >= 0");
    segments = limited_profile(rig, start, cycle, profile, levels, &horizon, &cycles);
    if (segments == 0)
        return invalid(reason, reason_size, "cb_limited_braking: the rig has neither v_max nor a rear limit");
    if (segments < 0)
        return invalid(reason, reason_size, "cb_limited_braking: the sampled braking would exceed 1e8 cycles");
    need = 6 * ((size_t)cycles + 2);
    if (work == NULL || work_size < need) {
        snprintf(text, sizeof text, "cb_limited_braking: the workspace holds %zu doubles, %zu needed", work_size,
                 need);
        cb_set_reason(reason, reason_size, text);
        return CB_ENOSPACE;
    }
    b = work; /* breaks (cycles + 2), levels (cycles + 1), u, v (cycles + 2), z (2 (cycles + 2)) */
    c = b + cycles + 2;
    r.segments = cycles;
    r.order = 1;
    r.omega = omega_of(rig);
    r.length = rig->length;
    r.breaks = b;
    r.coefficients = c;
    r.u = c + cycles + 1;
    r.v = r.u + cycles + 2;
    r.z = r.v + cycles + 2;
    if (cycle > 0.0) {
        status = cb_sampled_profile(segments, profile, levels, start->v, cycle, horizon, cycles, b, c, &cycles,
                                    reason, reason_size);
        if (status != CB_OK)
            return status;
    } else {
        for (int k = 0; k <= segments; ++k)
            b[k] = profile[k];
        for (int k = 0; k < segments; ++k)
            c[k] = levels[k];
    }
    r.u[0] = start->u;
    r.v[0] = start->v;
    r.z[0] = start->z[0];
    r.z[1] = start->z[1];
    status = cb_response_propagate(&r, reason, reason_size);
    if (status == CB_OK)
        status = cb_farthest_time(&r, period_of(r.omega), horizon, &t_d, reason, reason_size);
    if (status != CB_OK)
        return status;
    cb_response_at_one(&r, t_d, one);
    t_applied = cycle > 0.0 ? whole_cycles(t_d, cycle) : t_d;
    while (keep <= cycles && b[keep] < t_applied) /* the breaks before t_applied, then t_applied */
        ++keep;
    if (t_applied == 0.0)
        keep = 0;
    else {
        b[keep] = t_applied;
        if (keep > cycles)
            c[cycles] = 0.0; /* past the last break the command is 0 */
    }
    r.segments = keep;
    status = cb_response_propagate(&r, reason, reason_size);
    if (status != CB_OK)
        return status;
    stage->alpha = r.omega * t_d;
    stage->duration = t_d;
    stage->safety_limit = one[5] > one[2] ? one[5] : one[2];
    stage->start = *start;
    stage->end.u = r.u[keep];
    stage->end.v = r.v[keep];
    stage->end.z[0] = r.z[2 * keep];
    stage->end.z[1] = r.z[2 * keep + 1];
    stage->duration_applied = t_applied;
    stage->limited = 1;
    stage->segments = keep;
    stage->breaks = b;
    stage->levels = c;
    return CB_OK;
}

/* the largest position of the payload or trolley over the mirrored command in work (the extrema's maxima) */
static cb_status mirrored_peak(const cb_response *mirrored, double period, int which, double *peak, char *reason,
                               size_t reason_size)
{
    double best[2];
    int count;
    cb_status status = cb_position_peaks(mirrored, period, which, 0, NULL, &count, best, reason, reason_size);
    if (status == CB_ENOSPACE) /* capacity 0: the best alone */
        status = CB_OK;
    *peak = best[0];
    return status;
}

cb_status cb_braking_lowest(const cb_rig *rig, const cb_state *start, int segments, const double *breaks,
                            const double *levels, double *work, size_t work_size, double *lowest, char *reason,
                            size_t reason_size)
{
    cb_status status = cb_rig_check(rig, reason, reason_size);
    double trolley, payload;
    cb_response m;
    if (status != CB_OK)
        return status;
    if (start == NULL || lowest == NULL || segments < 0 || (segments > 0 && (breaks == NULL || levels == NULL)))
        return invalid(reason, reason_size, "cb_braking_lowest: a NULL argument or segments < 0");
    if (segments == 0) { /* no braking: the positions at the start (x_p = u - L theta) */
        double x_p = start->u - rig->length * start->z[1] / omega_of(rig);
        *lowest = x_p < start->u ? x_p : start->u;
        cb_set_reason(reason, reason_size, "");
        return CB_OK;
    }
    if (work == NULL || work_size < 5 * (size_t)segments + 4) {
        cb_set_reason(reason, reason_size, "cb_braking_lowest: the workspace is smaller than 5 segments + 4");
        return CB_ENOSPACE;
    }
    m.segments = segments; /* the command mirrored (x -> -x): its maxima are the minima negated */
    m.order = 1;
    m.omega = omega_of(rig);
    m.length = rig->length;
    m.breaks = breaks;
    m.coefficients = work;
    m.u = work + segments;
    m.v = m.u + segments + 1;
    m.z = m.v + segments + 1;
    for (int k = 0; k < segments; ++k)
        work[k] = -levels[k];
    m.u[0] = -start->u;
    m.v[0] = -start->v;
    m.z[0] = -start->z[0];
    m.z[1] = -start->z[1];
    status = cb_response_propagate(&m, reason, reason_size);
    if (status == CB_OK)
        status = mirrored_peak(&m, period_of(m.omega), CB_TROLLEY, &trolley, reason, reason_size);
    if (status == CB_OK)
        status = mirrored_peak(&m, period_of(m.omega), CB_PAYLOAD, &payload, reason, reason_size);
    if (status != CB_OK)
        return status;
    trolley = -trolley;
    payload = -payload;
    *lowest = payload < trolley ? payload : trolley;
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

cb_status cb_apply_braking(const cb_rig *rig, double speed, double angle, double rate, double cycle, double *work,
                           size_t work_size, cb_stage *stage, char *reason, size_t reason_size)
{
    cb_status status;
    double out[5], t_apply;
    int breaks_limits = 0;
    if (!(cycle >= 0.0 && cycle < HUGE_VAL))
        return invalid(reason, reason_size, "cb_apply_braking: the cycle must be finite and >= 0 (0: none)");
    status = cb_braking_stage(rig, speed, angle, rate, stage, reason, reason_size);
    if (status != CB_OK)
        return status;
    t_apply = stage->duration;
    if (cycle > 0.0)
        t_apply = whole_cycles(stage->duration, cycle);
    cb_decelerated(rig, &stage->start, t_apply, out);
    stage->end.u = out[0];
    stage->end.v = stage->start.v - rig->a_max * t_apply;
    stage->end.z[0] = out[3];
    stage->end.z[1] = out[4];
    stage->duration_applied = t_apply;
    /* does full deceleration over the applied stage pass -v_max or the rear limit? */
    if (rig->v_max != HUGE_VAL && stage->end.v < -rig->v_max)
        breaks_limits = 1;
    else if (rig->rear_limit != HUGE_VAL) {
        double b[2] = {0.0, t_apply}, level = -rig->a_max, mirrored[9], lowest;
        status = cb_braking_lowest(rig, &stage->start, t_apply > 0.0 ? 1 : 0, b, &level, mirrored, 9, &lowest,
                                   reason, reason_size);
        if (status != CB_OK)
            return status;
        breaks_limits = lowest < -rig->rear_limit;
    }
    if (!breaks_limits || speed > rig->v_max)
        return CB_OK;
    return cb_limited_braking(rig, &stage->start, cycle, work, work_size, stage, reason, reason_size);
}

/* reachable.py's _first_times for one direction mu: a lower bound on the first T with a int_0^T |f_mu| >= mu.target
   (0 when mu.target <= 0), f_mu(s) = mu_1 + mu_2 cos ws - mu_3 sin ws */
static double first_time(const double mu[3], const double target[3], double a, double omega)
{
    double need = (mu[0] * target[0] + mu[1] * target[1] + mu[2] * target[2]) / a, period, ds, rho, per_period,
           whole, rest, within, upper[CB_BOUND_CELLS + 1], f_prev = 0.0, F_prev = 0.0;
    int count = 0, i;
    if (!(need > 0.0))
        return 0.0;
    period = 2.0 * CB_PI / omega;
    ds = period / CB_BOUND_CELLS;
    rho = hypot(mu[1], mu[2]);
    upper[0] = 0.0;
    for (int k = 0; k <= CB_BOUND_CELLS; ++k) {
        double edge = k * ds, c = cos(omega * edge), s = sin(omega * edge);
        double f = mu[0] + mu[1] * c - mu[2] * s, F = mu[0] * edge + (mu[1] * s + mu[2] * (c - 1.0)) / omega;
        if (k) {
            /* a sign change: |f| <= |f(edge)| + rho w (distance to the edge), so
               int |f| <= ds (max |f| + rho w ds/2) */
            double top = fabs(f) > fabs(f_prev) ? fabs(f) : fabs(f_prev);
            double cell = f_prev * f > 0.0 ? fabs(F - F_prev) : ds * (top + rho * omega * ds / 2);
            upper[k] = k == 1 ? cell : upper[k - 1] + cell;
        }
        f_prev = f;
        F_prev = F;
    }
    per_period = upper[CB_BOUND_CELLS];
    whole = floor(need / per_period);
    rest = need - whole * per_period;
    for (int k = 0; k < CB_BOUND_CELLS; ++k)
        count += upper[k] < rest;
    i = count - 1 < 0 ? 0 : (count - 1 > CB_BOUND_CELLS - 1 ? CB_BOUND_CELLS - 1 : count - 1);
    within = (rest - upper[i]) / (fabs(mu[0]) + rho); /* inside the cell, int |f| grows at most by |mu_1| + rho */
    within = within > 0.0 ? within : 0.0;
    within = within < ds ? within : ds;
    return whole * period + i * ds + within;
}

cb_status cb_shortest_time_bound(double v, const double swing[2], double a, double omega, double *bound,
                                 char *reason, size_t reason_size)
{
    double target[3], phi[CB_BOUND_PHASES * CB_BOUND_TILTS], beta[CB_BOUND_PHASES * CB_BOUND_TILTS], step[2],
        best = 0.0, centre[2] = {0.0, 0.0}, offsets[CB_BOUND_REFINE];
    const int P = CB_BOUND_PHASES, B = CB_BOUND_TILTS, R = CB_BOUND_REFINE;
    int n = P * B;
    if (bound == NULL || swing == NULL || !isfinite(v) || !isfinite(swing[0]) || !isfinite(swing[1]) ||
        !(a > 0.0 && a < HUGE_VAL) || !(omega > 0.0 && omega < HUGE_VAL))
        return invalid(reason, reason_size, "cb_shortest_time_bound: v and the swing must be finite, a and omega "
                                            "positive and finite");
    target[0] = v;
    target[1] = swing[0];
    target[2] = swing[1];
    for (int j = 0; j < B; ++j) /* phases of (mu_2, mu_3) x tilts towards the velocity row (numpy's linspace) */
        for (int i = 0; i < P; ++i) {
            phi[P * j + i] = i * ((2.0 * CB_PI - 0.0) / P);
            beta[P * j + i] = j == B - 1 ? CB_PI / 2 : j * ((CB_PI / 2 - -CB_PI / 2) / (B - 1)) + -CB_PI / 2;
        }
    step[0] = 2.0 * CB_PI / P;
    step[1] = CB_PI / (B - 1);
    for (int i = 0; i < R; ++i)
        offsets[i] = i == R - 1 ? 1.0 : i * (2.0 / (R - 1)) + -1.0;
    for (int round = 0; round < 3; ++round) {
        double top = -HUGE_VAL;
        int k_best = 0;
        for (int k = 0; k < n; ++k) {
            double mu[3], t;
            mu[0] = sin(beta[k]);
            mu[1] = cos(beta[k]) * cos(phi[k]);
            mu[2] = cos(beta[k]) * sin(phi[k]);
            t = first_time(mu, target, a, omega);
            if (t > top) {
                top = t;
                k_best = k;
            }
        }
        if (top > best) {
            best = top;
            centre[0] = phi[k_best];
            centre[1] = beta[k_best];
        } else if (best == 0.0) {
            *bound = 0.0;
            cb_set_reason(reason, reason_size, "");
            return CB_OK;
        }
        step[0] = step[0] * 2 / (R - 1); /* refine: R x R around the best direction */
        step[1] = step[1] * 2 / (R - 1);
        n = R * R;
        for (int j = 0; j < R; ++j)
            for (int i = 0; i < R; ++i) {
                double b = centre[1] + offsets[j] * step[1];
                phi[R * j + i] = centre[0] + offsets[i] * step[0];
                beta[R * j + i] = b < -CB_PI / 2 ? -CB_PI / 2 : (b > CB_PI / 2 ? CB_PI / 2 : b);
            }
    }
    *bound = best;
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}
