/* The closed-form response of docs/method.md §1 for a piecewise-polynomial u'' (a port of response.py: the
   same operations in the same order as its one-time path, `evolve`). */
#include "cb_response.h"

#include <math.h>
#include <stdio.h>

#define MAX_SEGMENTS (1 << 24)
#define MAX_ORDER 4096

cb_status cb_response_check(const cb_response *r, char *reason, size_t reason_size)
{
    char text[CB_REASON_SIZE];
    if (r == NULL || r->breaks == NULL || r->u == NULL || r->v == NULL || r->z == NULL ||
        (r->segments > 0 && r->coefficients == NULL)) {
        cb_set_reason(reason, reason_size, "the response or one of its arrays is NULL");
        return CB_EINVAL;
    }
    if (r->segments < 0 || r->segments > MAX_SEGMENTS || r->order < 1 || r->order > MAX_ORDER) {
        snprintf(text, sizeof text, "the response has %d segments of order %d (0..%d segments, order 1..%d)",
                 r->segments, r->order, MAX_SEGMENTS, MAX_ORDER);
        cb_set_reason(reason, reason_size, text);
        return CB_EINVAL;
    }
    if (!(r->omega > 0.0 && r->omega < HUGE_VAL && r->length > 0.0 && r->length < HUGE_VAL)) {
        snprintf(text, sizeof text, "omega = %g rad/s and length = %g m must be positive and finite", r->omega,
                 r->length);
        cb_set_reason(reason, reason_size, text);
        return CB_EINVAL;
    }
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

/* I_0 at tau and what the recurrence of method.md §4 needs: e^{-ix} = (cos x, -sin x) and d = -1/w. */
typedef struct {
    double re, im, cos_x, sin_x, d;
} moment_state;

static void first_moment(double omega, double tau, moment_state *s)
{
    double x = omega * tau, half = sin(0.5 * x);
    s->sin_x = sin(x);
    s->cos_x = cos(x);
    s->re = s->sin_x / omega;             /* (sin x - 2i sin^2(x/2)) / w: no cancellation near x = 0 */
    s->im = -(2.0 * half * half) / omega;
    s->d = -1.0 / omega;
}

/* first_moment with the division by w rounded as a product with the rounded 1/w (the array form of
   response.py, numpy's complex division: the batch functions keep its rounding) */
static void first_moment_batch(double omega, double tau, moment_state *s)
{
    double x = omega * tau, half = sin(0.5 * x), inverse = 1.0 / omega;
    s->sin_x = sin(x);
    s->cos_x = cos(x);
    s->re = s->sin_x * inverse;
    s->im = -(2.0 * half * half) * inverse;
    s->d = -1.0 / omega;
}

/* I_k from I_{k-1} (method.md §4): (k I_{k-1} - tau^k e^{-ix}) (-i/w); power = tau^k. */
static void next_moment(moment_state *s, int k, double power)
{
    double a = k * s->re - power * s->cos_x, b = k * s->im + power * s->sin_x;
    s->re = -(b * s->d);
    s->im = a * s->d;
}

void cb_evolve(double omega, double length, double u, double v, const double z[2], const double *c, int order,
               double tau, double out[5])
{
    moment_state s;
    double acc = 0.0, vel = 0.0, pos = 0.0, mre = 0.0, mim = 0.0, power = 1.0, zr, zi;
    first_moment(omega, tau, &s);
    for (int k = 0; k < order; ++k) {
        if (k)
            next_moment(&s, k, power);
        acc += c[k] * power;
        vel += c[k] * power * tau / (k + 1);
        pos += c[k] * power * tau * tau / ((k + 1) * (k + 2));
        mre += c[k] * s.re;
        mim += c[k] * s.im;
        power *= tau;
    }
    zr = z[0] + mre / length;
    zi = z[1] + mim / length;
    out[0] = acc;
    out[1] = v + vel;
    out[2] = u + v * tau + pos;
    out[3] = s.cos_x * zr - s.sin_x * zi; /* e^{ix} (z + (1/L) sum_k c_k I_k) */
    out[4] = s.cos_x * zi + s.sin_x * zr;
}

cb_status cb_response_propagate(cb_response *r, char *reason, size_t reason_size)
{
    cb_status status = cb_response_check(r, reason, reason_size);
    double out[5];
    if (status != CB_OK)
        return status;
    for (int m = 0; m < r->segments; ++m) {
        cb_evolve(r->omega, r->length, r->u[m], r->v[m], r->z + 2 * m, r->coefficients + (size_t)m * r->order,
                  r->order, r->breaks[m + 1] - r->breaks[m], out);
        r->v[m + 1] = out[1];
        r->u[m + 1] = out[2];
        r->z[2 * m + 2] = out[3];
        r->z[2 * m + 3] = out[4];
    }
    return CB_OK;
}

void cb_response_at_one(const cb_response *r, double t, double out[CB_RESPONSE_FIELDS])
{
    int lo = 0, hi = r->segments + 1, m, order; /* m: the last break <= t (bisect_right - 1) */
    double state[5];
    if (t < r->breaks[0])
        t = r->breaks[0];
    while (lo < hi) {
        int mid = lo + (hi - lo) / 2;
        if (t < r->breaks[mid])
            hi = mid;
        else
            lo = mid + 1;
    }
    m = lo - 1;
    order = m < r->segments ? r->order : 0; /* free motion after the last break */
    cb_evolve(r->omega, r->length, r->u[m], r->v[m], r->z + 2 * m,
              order ? r->coefficients + (size_t)m * r->order : NULL, order, t - r->breaks[m], state);
    out[0] = state[0];
    out[1] = state[1];
    out[2] = state[2];
    out[3] = state[4] / r->omega;
    out[4] = state[3];
    out[5] = state[2] - r->length * out[3];
    out[6] = state[1] - r->length * state[3];
}

cb_status cb_response_at(const cb_response *r, int n, const double *times, double *out, char *reason,
                         size_t reason_size)
{
    double one[CB_RESPONSE_FIELDS];
    cb_status status = cb_response_check(r, reason, reason_size);
    if (status != CB_OK)
        return status;
    if (n < 0 || (n > 0 && (times == NULL || out == NULL))) {
        cb_set_reason(reason, reason_size, "cb_response_at: n < 0 or a NULL array");
        return CB_EINVAL;
    }
    for (int j = 0; j < n; ++j) {
        cb_response_at_one(r, times[j], one);
        for (int f = 0; f < CB_RESPONSE_FIELDS; ++f)
            out[(size_t)f * n + j] = one[f];
    }
    return CB_OK;
}

cb_status cb_swing_moments(int order, int n, const double *omega, const double *tau, double *out, char *reason,
                           size_t reason_size)
{
    if (order < 1 || order > MAX_ORDER || n < 0 || (n > 0 && (omega == NULL || tau == NULL || out == NULL))) {
        cb_set_reason(reason, reason_size, "cb_swing_moments: order out of 1..4096, n < 0 or a NULL array");
        return CB_EINVAL;
    }
    for (int j = 0; j < n; ++j) {
        moment_state s;
        double power = tau[j], *row = out + 2 * (size_t)j * order;
        first_moment_batch(omega[j], tau[j], &s);
        row[0] = s.re;
        row[1] = s.im;
        for (int k = 1; k < order; ++k) {
            next_moment(&s, k, power);
            row[2 * k] = s.re;
            row[2 * k + 1] = s.im;
            power *= tau[j];
        }
    }
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

cb_status cb_unit_responses(int segments, int order, const double *breaks, double omega, double length, int n,
                            const double *times, double *velocity, double *position, double *theta, char *reason,
                            size_t reason_size)
{
    if (segments < 1 || segments > MAX_SEGMENTS || order < 1 || order > MAX_ORDER || n < 0 || breaks == NULL ||
        (n > 0 && (times == NULL || velocity == NULL || position == NULL || theta == NULL)) ||
        !(omega > 0.0 && omega < HUGE_VAL && length > 0.0 && length < HUGE_VAL)) {
        cb_set_reason(reason, reason_size, "cb_unit_responses: sizes out of range, a NULL array, or omega or "
                                           "length not positive and finite");
        return CB_EINVAL;
    }
    for (int j = 0; j < n; ++j)
        for (int m = 0; m < segments; ++m) {
            moment_state s;
            size_t at = ((size_t)j * segments + m) * order;
            double since = times[j] - breaks[m], dur = breaks[m + 1] - breaks[m], tau, power = 1.0, er, ei;
            since = since > 0.0 ? since : 0.0;
            tau = since < dur ? since : dur;
            er = cos(omega * since);
            ei = sin(omega * since);
            first_moment_batch(omega, tau, &s);
            for (int k = 0; k < order; ++k) {
                double next = power * tau, zi;
                if (k)
                    next_moment(&s, k, power);
                velocity[at + k] = next / (k + 1);
                position[at + k] = next * tau / ((k + 1) * (k + 2)) + velocity[at + k] * (since - tau);
                zi = er * s.im + ei * s.re;
                theta[at + k] = zi * (1.0 / length) / omega;
                power = next;
            }
        }
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}
