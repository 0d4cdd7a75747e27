/* The exact check of a candidate shaping stage (docs/method.md §5): see cb_shaping.h. */
#include "cb_shaping.h"

#include <math.h>
#include <stdio.h>

#include "cb_extrema.h"

/* method.md §5, the LP's rear limit -R <= u, x_p: the mirrored response's room, see cb_shaping.h. */
size_t cb_rear_workspace(int segments, int order)
{
    if (segments < 0 || order < 1)
        return 0;
    return (size_t)segments * (size_t)order + 4 * ((size_t)segments + 1);
}

/* The maximum (value, time) of position `which` of r (method.md §5: cb_position_peaks asked for its best alone). */
static cb_status best_of(const cb_response *r, double period, int which, double best[2], char *reason,
                         size_t reason_size)
{
    int count = 0;
    cb_status status = cb_position_peaks(r, period, which, 0, NULL, &count, best, reason, reason_size);
    if (status == CB_ENOSPACE) /* (capacity 0: best written, the candidates not wanted) */
        cb_set_reason(reason, reason_size, "");
    return status == CB_ENOSPACE ? CB_OK : status;
}

/* method.md §5, the LP's rear limit -R <= u, x_p, exact: the mirrored response's maxima (extrema.py's
   min_position), see cb_shaping.h. */
cb_status cb_rear_overshoot(const cb_response *r, double period, double rear, double *work, size_t work_size,
                            double out[2], char *reason, size_t reason_size)
{
    cb_status status = cb_response_check(r, reason, reason_size);
    cb_response mirror;
    double payload[2], trolley[2], low_x, low_t;
    size_t need, mk;
    if (status != CB_OK)
        return status;
    if (out == NULL || !(rear >= 0.0 && rear < HUGE_VAL) || !(period > 0.0 && period < HUGE_VAL)) {
        cb_set_reason(reason, reason_size, "cb_rear_overshoot: out NULL, or rear or period out of range");
        return CB_EINVAL;
    }
    need = cb_rear_workspace(r->segments, r->order);
    if (work == NULL || work_size < need) {
        char text[CB_REASON_SIZE];
        snprintf(text, sizeof text, "cb_rear_overshoot: the workspace holds %zu doubles, needs %zu", work_size, need);
        cb_set_reason(reason, reason_size, text);
        return CB_ENOSPACE;
    }
    mk = (size_t)r->segments * (size_t)r->order;
    mirror = *r;
    mirror.coefficients = work;
    mirror.u = work + mk;
    mirror.v = mirror.u + r->segments + 1;
    mirror.z = mirror.v + r->segments + 1;
    for (size_t i = 0; i < mk; ++i)
        work[i] = -r->coefficients[i];
    mirror.u[0] = -r->u[0];
    mirror.v[0] = -r->v[0];
    mirror.z[0] = -r->z[0];
    mirror.z[1] = -r->z[1];
    if ((status = cb_response_propagate(&mirror, reason, reason_size)) != CB_OK ||
        (status = best_of(&mirror, period, CB_PAYLOAD, payload, reason, reason_size)) != CB_OK ||
        (status = best_of(&mirror, period, CB_TROLLEY, trolley, reason, reason_size)) != CB_OK)
        return status;
    /* min over (value, time) pairs, the first (the payload's) among equals: as Python's min of tuples */
    low_x = -payload[0];
    low_t = payload[1];
    if (-trolley[0] < low_x || (-trolley[0] == low_x && trolley[1] < low_t)) {
        low_x = -trolley[0];
        low_t = trolley[1];
    }
    out[0] = -rear - low_x;
    out[1] = low_t;
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

/* method.md §5's exact check: the room of the response and its mirror, see cb_shaping.h. */
size_t cb_check_workspace(const cb_basis *b)
{
    if (b == NULL || b->segments < 1 || b->order < 1)
        return 0;
    return 2 * cb_rear_workspace(b->segments, b->order);
}

/* method.md §5's exact check of the LP's inputs (shaping.py's check), see cb_shaping.h. */
cb_status cb_shaping_check(const cb_limit_problem *problem, const cb_basis *b, const double *p, double lift,
                           double period, double *work, size_t work_size, int capacity, double *peaks,
                           double *t_beyond, double *t_extrema, cb_check *out, char *reason, size_t reason_size)
{
    cb_status status = cb_basis_check(b, reason, reason_size);
    cb_response r;
    double best_p[2], best_t[2], rear[2];
    size_t need, half;
    int count_p = 0, count_t = 0, inside = 0;
    if (status != CB_OK)
        return status;
    if (problem == NULL || p == NULL || out == NULL || t_extrema == NULL || capacity < 0 ||
        (capacity > 0 && (peaks == NULL || t_beyond == NULL)) || !(period > 0.0 && period < HUGE_VAL) ||
        !isfinite(lift)) {
        cb_set_reason(reason, reason_size, "cb_shaping_check: a NULL argument, capacity negative, the period not "
                                           "positive and finite or lift not finite");
        return CB_EINVAL;
    }
    need = cb_check_workspace(b);
    if (work == NULL || work_size < need) {
        char text[CB_REASON_SIZE];
        snprintf(text, sizeof text, "cb_shaping_check: the workspace holds %zu doubles, needs %zu", work_size, need);
        cb_set_reason(reason, reason_size, text);
        return CB_ENOSPACE;
    }
    half = need / 2;
    r.segments = b->segments;
    r.order = b->order;
    r.omega = problem->omega;
    r.length = problem->length;
    r.breaks = b->breaks;
    r.coefficients = work;
    r.u = work + (size_t)b->segments * (size_t)b->order;
    r.v = r.u + b->segments + 1;
    r.z = r.v + b->segments + 1;
    r.u[0] = problem->u;
    r.v[0] = problem->v;
    r.z[0] = problem->z[0];
    r.z[1] = problem->z[1];
    if ((status = cb_basis_command(b, p, work, reason, reason_size)) != CB_OK ||
        (status = cb_response_propagate(&r, reason, reason_size)) != CB_OK)
        return status;
    /* the peak |u''| and every local extremum of u'', then the peak's time (Check.t_accel_extrema) */
    if ((status = cb_acceleration_extrema(&r, rear, t_extrema, &inside, reason, reason_size)) != CB_OK)
        return status;
    out->peak = rear[0];
    out->t_peak = rear[1];
    t_extrema[inside] = rear[1];
    out->extrema = inside + 1;
    /* the candidate maxima: the payload's, then the trolley's after them */
    status = cb_position_peaks(&r, period, CB_PAYLOAD, capacity, peaks, &count_p, best_p, reason, reason_size);
    if (status != CB_OK && status != CB_ENOSPACE)
        return status;
    if (status == CB_OK)
        status = cb_position_peaks(&r, period, CB_TROLLEY, capacity - count_p, peaks + 2 * count_p, &count_t,
                                   best_t, reason, reason_size);
    else
        status = cb_position_peaks(&r, period, CB_TROLLEY, 0, NULL, &count_t, best_t, reason, reason_size);
    out->peaks = count_p + count_t;
    out->payload_peaks = count_p;
    if (status == CB_ENOSPACE || out->peaks > capacity) {
        char text[CB_REASON_SIZE];
        snprintf(text, sizeof text, "cb_shaping_check: %d candidate maxima, capacity %d", out->peaks, capacity);
        cb_set_reason(reason, reason_size, text);
        return CB_ENOSPACE;
    }
    if (status != CB_OK)
        return status;
    if (best_p[0] >= best_t[0]) {
        out->overshoot = best_p[0] - problem->limit;
        out->t_overshoot = best_p[1];
    } else {
        out->overshoot = best_t[0] - problem->limit;
        out->t_overshoot = best_t[1];
    }
    out->beyond = 0;
    for (int i = 0; i < out->peaks; ++i) {
        double x = peaks[2 * i], t = peaks[2 * i + 1];
        if (x > problem->limit + lift * t * t + CB_POSITION_TOL)
            t_beyond[out->beyond++] = t;
    }
    out->speed_over = out->t_speed = 0.0;
    if (problem->has_v_max) {
        double v[4];
        if ((status = cb_velocity_extrema(&r, v, reason, reason_size)) != CB_OK)
            return status;
        out->speed_over = v[0] - problem->v_max;
        out->t_speed = v[1];
    }
    out->rear_over = out->t_rear = 0.0;
    if (problem->has_rear) {
        if ((status = cb_rear_overshoot(&r, period, problem->rear, work + half, work_size - half, rear, reason,
                                        reason_size)) != CB_OK)
            return status;
        out->rear_over = rear[0];
        out->t_rear = rear[1];
    }
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}
