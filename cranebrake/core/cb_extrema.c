/* The exact extrema of docs/method.md §5 on the closed-form response of §1 (a port of extrema.py: the same
   grid, root brackets, Newton safeguards and stopping rules). */
#include "cb_extrema.h"

#include <math.h>
#include <stdio.h>

static double polyval(const double *c, int len, double tau)
{
    double value = 0.0;
    for (int k = len - 1; k >= 0; --k)
        value = value * tau + c[k];
    return value;
}

typedef void (*f_and_slope)(const void *context, double t, double *f, double *slope);

/* The root of f in [lo, hi] given f(lo) = f_lo, f(hi) = f_hi of opposite signs (method.md §5's refinement):
   safeguarded Newton from the secant point, bisecting whenever a step leaves the bracket, until the step is
   below rounding or, with peak_tol > 0, one more step would raise the payload by less than peak_tol
   (slope^2 <= 2 peak_tol |f'|). */
static double bracketed_root(f_and_slope fs, const void *context, double lo, double hi, double f_lo, double f_hi,
                             double peak_tol)
{
    double t = f_lo != f_hi ? lo + (hi - lo) * f_lo / (f_lo - f_hi) : 0.5 * (lo + hi);
    if (!(lo < t && t < hi))
        t = 0.5 * (lo + hi);
    for (int i = 0; i < 100; ++i) {
        double f, slope, next, tol;
        fs(context, t, &f, &slope);
        if (f == 0.0 || (peak_tol > 0.0 && f * f <= 2.0 * peak_tol * fabs(slope)))
            break;
        if ((f > 0.0) == (f_lo > 0.0))
            lo = t;
        else
            hi = t;
        next = slope != 0.0 ? t - f / slope : NAN;
        tol = 1e-15 * (fabs(t) > 1.0 ? fabs(t) : 1.0);
        if (fabs(next - t) <= tol && lo <= next && next <= hi)
            return next;
        if (!(lo < next && next < hi))
            next = 0.5 * (lo + hi);
        t = next;
        if (hi - lo <= tol)
            break;
    }
    return t;
}

typedef struct {
    const double *c, *d;
    int len;
} poly_context;

static void poly_f(const void *context, double t, double *f, double *slope)
{
    const poly_context *p = context;
    *f = polyval(p->c, p->len, t);
    *slope = polyval(p->d, p->len - 1, t);
}

int cb_roots_inside(const double *c_in, int len, double dur, double *out)
{
    double c[CB_MAX_POLY], roots[CB_MAX_POLY + 1];
    int n = 0, kept = 0;
    if (len > CB_MAX_POLY)
        return 0;
    for (int k = 0; k < len; ++k)
        c[k] = c_in[k];
    while (len > 0 && c[len - 1] == 0.0)
        --len;
    if (len <= 1)
        return 0;
    if (len == 2) {
        roots[n++] = -c[0] / c[1];
    } else if (len == 3) {
        double disc = c[1] * c[1] - 4.0 * c[2] * c[0], q;
        if (disc < 0.0)
            return 0;
        q = -0.5 * (c[1] + copysign(sqrt(disc), c[1])); /* no cancellation */
        roots[n++] = q / c[2];
        if (q != 0.0) {
            roots[n++] = c[0] / q;
            if (roots[1] < roots[0]) {
                double swap = roots[0];
                roots[0] = roots[1];
                roots[1] = swap;
            }
        }
    } else {
        double d[CB_MAX_POLY], knots[CB_MAX_POLY + 1];
        int nk;
        poly_context p = {c, d, len};
        for (int k = 1; k < len; ++k)
            d[k - 1] = k * c[k];
        knots[0] = 0.0;
        nk = 1 + cb_roots_inside(d, len - 1, dur, knots + 1);
        knots[nk++] = dur;
        for (int i = 0; i + 1 < nk; ++i) {
            double lo = knots[i], hi = knots[i + 1], f_lo = polyval(c, len, lo), f_hi = polyval(c, len, hi);
            if (f_lo * f_hi < 0.0)
                roots[n++] = bracketed_root(poly_f, &p, lo, hi, f_lo, f_hi, 0.0);
            else if (f_hi == 0.0 && hi < dur)
                roots[n++] = hi;
        }
    }
    for (int i = 0; i < n; ++i)
        if (0.0 < roots[i] && roots[i] < dur)
            out[kept++] = roots[i];
    return kept;
}

cb_status cb_dense_times(int segments, const double *breaks, double period, int per_period, int capacity,
                         double *times, int *count, char *reason, size_t reason_size)
{
    double density;
    int at = 0;
    if (segments < 0 || breaks == NULL || count == NULL || capacity < 0 || (capacity > 0 && times == NULL) ||
        per_period < 1 || !(period > 0.0 && period < HUGE_VAL)) {
        cb_set_reason(reason, reason_size, "cb_dense_times: segments < 0, a NULL array, per_period < 1 or the "
                                           "period not positive and finite");
        return CB_EINVAL;
    }
    density = per_period / period;
    for (int m = 0; m <= segments; ++m) {
        double dur = m < segments ? breaks[m + 1] - breaks[m] : 0.0, points = ceil(dur * density);
        int n = m < segments ? (points > 1.0 ? (points < 1e9 ? (int)points : 1000000000) : 1) : 1;
        if (n > 1000000000 - at) {
            cb_set_reason(reason, reason_size, "cb_dense_times: more than 1e9 grid points");
            return CB_EINVAL;
        }
        for (int j = 0; j < n; ++j, ++at)
            if (at < capacity)
                times[at] = breaks[m] + j * dur / n;
    }
    *count = at;
    if (at > capacity) {
        cb_set_reason(reason, reason_size, "cb_dense_times: the times array is too small");
        return CB_ENOSPACE;
    }
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

/* x_p' and x_p'' = g theta (method.md §1) at t. */
static void payload_f(const void *context, double t, double *f, double *slope)
{
    const cb_response *r = context;
    double one[CB_RESPONSE_FIELDS];
    cb_response_at_one(r, t, one);
    *f = one[6];
    *slope = r->omega * r->omega * r->length * one[3];
}

static void add(double *candidates, int capacity, int *count, double value, double t, double best[2])
{
    if (*count < capacity) {
        candidates[2 * *count] = value;
        candidates[2 * *count + 1] = t;
    }
    ++*count;
    if (value > best[0]) {
        best[0] = value;
        best[1] = t;
    }
}

cb_status cb_position_peaks(const cb_response *r, double period, int which, int capacity, double *candidates,
                            int *count, double best[2], char *reason, size_t reason_size)
{
    cb_status status = cb_response_check(r, reason, reason_size);
    double one[CB_RESPONSE_FIELDS], first[2];
    if (status != CB_OK)
        return status;
    if ((which != CB_PAYLOAD && which != CB_TROLLEY) || count == NULL || best == NULL || capacity < 0 ||
        (capacity > 0 && candidates == NULL) || !(period > 0.0 && period < HUGE_VAL) || r->order >= CB_MAX_POLY) {
        cb_set_reason(reason, reason_size, "cb_position_peaks: `which` not payload or trolley, a NULL array, the "
                                           "period not positive and finite or the order above 32");
        return CB_EINVAL;
    }
    *count = 1;
    if (which == CB_TROLLEY) {
        double c[CB_MAX_POLY], roots[CB_MAX_POLY];
        int top = 0;
        for (int m = 1; m <= r->segments; ++m)
            if (r->u[m] > r->u[top])
                top = m;
        best[0] = first[0] = r->u[top];
        best[1] = first[1] = r->breaks[top];
        for (int m = 0; m < r->segments; ++m) { /* the real roots of u' = v_m + sum_k c_k tau^{k+1}/(k+1) */
            const double *row = r->coefficients + (size_t)m * r->order;
            int n;
            c[0] = r->v[m];
            for (int k = 0; k < r->order; ++k)
                c[k + 1] = row[k] / (k + 1);
            n = cb_roots_inside(c, r->order + 1, r->breaks[m + 1] - r->breaks[m], roots);
            for (int i = 0; i < n; ++i) {
                double t = r->breaks[m] + roots[i];
                cb_response_at_one(r, t, one);
                add(candidates, capacity, count, one[2], t, best);
            }
        }
    } else {
        double density = CB_POINTS_PER_PERIOD / period, t_prev = 0.0, slope_prev = 0.0;
        int started = 0;
        best[0] = first[0] = -HUGE_VAL;
        best[1] = first[1] = r->breaks[0];
        for (int m = 0; m <= r->segments; ++m) { /* the grid of cb_dense_times */
            double dur = m < r->segments ? r->breaks[m + 1] - r->breaks[m] : 0.0, points = ceil(dur * density);
            int n = m < r->segments ? (points > 1.0 ? (points < 1e9 ? (int)points : 1000000000) : 1) : 1;
            for (int j = 0; j < n; ++j) {
                double t = r->breaks[m] + j * dur / n;
                cb_response_at_one(r, t, one);
                if (!started || one[5] > first[0]) {
                    first[0] = one[5];
                    first[1] = t;
                }
                if (started && slope_prev > 0.0 && one[6] <= 0.0) {
                    double peak = bracketed_root(payload_f, r, t_prev, t, slope_prev, one[6], CB_PEAK_TOL), at[7];
                    cb_response_at_one(r, peak, at);
                    add(candidates, capacity, count, at[5], peak, best);
                }
                started = 1;
                t_prev = t;
                slope_prev = one[6];
            }
        }
        if (!(first[0] < best[0])) { /* the grid's maximum first among equals */
            best[0] = first[0];
            best[1] = first[1];
        }
    }
    if (capacity > 0) {
        candidates[0] = first[0];
        candidates[1] = first[1];
    }
    if (*count > capacity) {
        cb_set_reason(reason, reason_size, "cb_position_peaks: the candidates array is too small");
        return CB_ENOSPACE;
    }
    return CB_OK;
}

cb_status cb_acceleration_extrema(const cb_response *r, double best[2], double *inside, int *count, char *reason,
                                  size_t reason_size)
{
    cb_status status = cb_response_check(r, reason, reason_size);
    int K;
    if (status != CB_OK)
        return status;
    K = r->order;
    if (r->segments < 1 || best == NULL || count == NULL || (K > 2 && inside == NULL) || K >= CB_MAX_POLY) {
        cb_set_reason(reason, reason_size, "cb_acceleration_extrema: no segments, a NULL array or the order "
                                           "above 32");
        return CB_EINVAL;
    }
    *count = 0;
    if (K == 1) {
        int top = 0;
        for (int m = 1; m < r->segments; ++m)
            if (fabs(r->coefficients[m]) > fabs(r->coefficients[top]))
                top = m;
        best[0] = fabs(r->coefficients[top]);
        best[1] = r->breaks[top];
        return CB_OK;
    }
    best[0] = 0.0;
    best[1] = r->breaks[0];
    for (int m = 0; m < r->segments; ++m) {
        const double *c = r->coefficients + (size_t)m * K;
        double d[CB_MAX_POLY], taus[CB_MAX_POLY + 1], s = r->breaks[m], dur = r->breaks[m + 1] - s;
        int n = 0;
        taus[0] = 0.0;
        taus[1] = dur;
        if (K > 2) {
            for (int k = 1; k < K; ++k)
                d[k - 1] = k * c[k];
            n = cb_roots_inside(d, K - 1, dur, taus + 2);
            for (int i = 0; i < n; ++i)
                inside[(*count)++] = s + taus[2 + i];
        }
        for (int i = 0; i < n + 2; ++i) {
            double value = fabs(polyval(c, K, taus[i]));
            if (value > best[0]) {
                best[0] = value;
                best[1] = s + taus[i];
            }
        }
    }
    return CB_OK;
}

/* the velocity at t, compared into out = (max |u'|, time, min u', time); first says it is the first time */
static void velocity_candidate(const cb_response *r, double t, int first, double out[4])
{
    double one[CB_RESPONSE_FIELDS];
    cb_response_at_one(r, t, one);
    if (first || fabs(one[1]) > out[0]) {
        out[0] = fabs(one[1]);
        out[1] = t;
    }
    if (first || one[1] < out[2]) {
        out[2] = one[1];
        out[3] = t;
    }
}

cb_status cb_velocity_extrema(const cb_response *r, double out[4], char *reason, size_t reason_size)
{
    cb_status status = cb_response_check(r, reason, reason_size);
    double roots[CB_MAX_POLY];
    if (status != CB_OK)
        return status;
    if (out == NULL || r->order >= CB_MAX_POLY) {
        cb_set_reason(reason, reason_size, "cb_velocity_extrema: a NULL array or the order above 32");
        return CB_EINVAL;
    }
    for (int m = 0; m <= r->segments; ++m)
        velocity_candidate(r, r->breaks[m], m == 0, out);
    if (r->order > 1)
        for (int m = 0; m < r->segments; ++m) {
            int n = cb_roots_inside(r->coefficients + (size_t)m * r->order, r->order,
                                    r->breaks[m + 1] - r->breaks[m], roots);
            for (int i = 0; i < n; ++i)
                velocity_candidate(r, r->breaks[m] + roots[i], 0, out);
        }
    return CB_OK;
}
