/* The shaping bases of docs/method.md §4 and §6 (a port of bases.py: the same operations in the same order,
   libm's pow where numpy raises an array to integer powers). */
#include "cb_bases.h"

#include <math.h>
#include <stdio.h>

cb_status cb_basis_check(const cb_basis *b, char *reason, size_t reason_size)
{
    if (b == NULL || b->breaks == NULL || b->columns == NULL || b->size < 1 || b->segments < 1 ||
        b->segments > CB_BASIS_MAX_SEGMENTS || b->order < 1 || b->order > CB_BASIS_MAX_ORDER) {
        char text[CB_REASON_SIZE];
        snprintf(text, sizeof text, "the basis: a NULL array, or size %d, segments %d or order %d out of range "
                 "(order 1..%d)", b ? b->size : 0, b ? b->segments : 0, b ? b->order : 0, CB_BASIS_MAX_ORDER);
        cb_set_reason(reason, reason_size, text);
        return CB_EINVAL;
    }
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

cb_status cb_basis_shape(int family, double T, int n, double cycle, int *segments, int *order, char *reason,
                         size_t reason_size)
{
    char text[CB_REASON_SIZE];
    if (segments == NULL || order == NULL) {
        cb_set_reason(reason, reason_size, "a NULL output");
        return CB_EINVAL;
    }
    int most = family == CB_STEPS ? CB_BASIS_MAX_SEGMENTS : CB_BASIS_MAX_ORDER; /* steps: n segments */
    if (!(T > 0.0 && T < HUGE_VAL) || n < 1 || n > most || !(cycle >= 0.0 && cycle < HUGE_VAL)) {
        snprintf(text, sizeof text, "shaping time T = %g s must be positive and finite, n = %d "
                 "in 1..%d, cycle = %g s >= 0", T, n, most, cycle);
        cb_set_reason(reason, reason_size, text);
        return CB_EINVAL;
    }
    if (family == CB_STEPS) {
        *segments = n;
        *order = 1;
    } else if (family == CB_POLY && cycle == 0.0) {
        *segments = 1;
        *order = n;
    } else if (family == CB_POLY) {
        double cycles = nearbyint(T / cycle); /* Python's round: half to even */
        if (!(cycles >= 1.0 && cycles <= CB_BASIS_MAX_SEGMENTS)) {
            snprintf(text, sizeof text, "T = %g s is %g cycles of %g s, not 1..%d", T, cycles, cycle,
                     CB_BASIS_MAX_SEGMENTS);
            cb_set_reason(reason, reason_size, text);
            return CB_EINVAL;
        }
        *segments = (int)cycles;
        *order = 1;
    } else {
        snprintf(text, sizeof text, "family code %d is not steps (%d) or poly (%d)", family, CB_STEPS,
                 CB_POLY);
        cb_set_reason(reason, reason_size, text);
        return CB_EINVAL;
    }
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

cb_status cb_basis_fill(int family, double T, int n, double cycle, double *breaks, double *columns, char *reason,
                        size_t reason_size)
{
    int segments, order;
    cb_status status = cb_basis_shape(family, T, n, cycle, &segments, &order, reason, reason_size);
    if (status != CB_OK)
        return status;
    if (breaks == NULL || columns == NULL) {
        cb_set_reason(reason, reason_size, "a NULL array");
        return CB_EINVAL;
    }
    if (family == CB_STEPS) { /* eq. 3: numpy's linspace(0, T, n + 1), an identity of steps */
        double step = T / n;
        for (int i = 0; i < n; ++i)
            breaks[i] = i * step + 0.0;
        breaks[n] = T;
        for (int j = 0; j < n; ++j)
            for (int m = 0; m < n; ++m)
                columns[(size_t)j * n + m] = j == m ? 1.0 : 0.0;
    } else if (cycle == 0.0) { /* eq. 18, continuous: b_j = T^-j s^j (a grid's one cycle is held, below) */
        breaks[0] = 0.0;
        breaks[1] = T;
        for (int j = 0; j < n; ++j)
            for (int k = 0; k < n; ++k)
                columns[(size_t)j * n + k] = j == k ? pow(T, -(double)j) : 0.0;
    } else { /* eq. 18 held at every cycle start (method.md §6): b_j = (s_m / T)^j on cycle m */
        for (int i = 0; i <= segments; ++i)
            breaks[i] = (double)i * cycle;
        for (int j = 0; j < n; ++j)
            for (int m = 0; m < segments; ++m)
                columns[(size_t)j * segments + m] = pow(breaks[m] / T, (double)j);
    }
    return CB_OK;
}

/* the segment of s: the last break <= s (numpy's searchsorted right, minus one), within 0..M-1 */
static int segment_of(const cb_basis *b, double s)
{
    int lo = 0, hi = b->segments + 1;
    while (lo < hi) {
        int mid = lo + (hi - lo) / 2;
        if (s < b->breaks[mid])
            hi = mid;
        else
            lo = mid + 1;
    }
    lo -= 1;
    return lo < 0 ? 0 : (lo > b->segments - 1 ? b->segments - 1 : lo);
}

cb_status cb_basis_values(const cb_basis *b, int n, const double *s, double *out, char *reason,
                          size_t reason_size)
{
    cb_status status = cb_basis_check(b, reason, reason_size);
    if (status != CB_OK)
        return status;
    if (n < 0 || (n > 0 && (s == NULL || out == NULL))) {
        cb_set_reason(reason, reason_size, "n < 0 or a NULL array");
        return CB_EINVAL;
    }
    for (int i = 0; i < n; ++i) {
        double powers[CB_BASIS_MAX_ORDER];
        int m = segment_of(b, s[i]);
        double tau = s[i] - b->breaks[m];
        for (int k = 0; k < b->order; ++k)
            powers[k] = pow(tau, (double)k);
        for (int j = 0; j < b->size; ++j) {
            const double *c = b->columns + ((size_t)j * b->segments + m) * b->order;
            double value = 0.0;
            for (int k = 0; k < b->order; ++k)
                value += c[k] * powers[k];
            out[(size_t)i * b->size + j] = value;
        }
    }
    return CB_OK;
}

cb_status cb_basis_command(const cb_basis *b, const double *p, double *out, char *reason, size_t reason_size)
{
    cb_status status = cb_basis_check(b, reason, reason_size);
    size_t width;
    if (status != CB_OK)
        return status;
    if (p == NULL || out == NULL) {
        cb_set_reason(reason, reason_size, "a NULL array");
        return CB_EINVAL;
    }
    width = (size_t)b->segments * b->order;
    for (size_t i = 0; i < width; ++i) {
        double value = 0.0;
        for (int j = 0; j < b->size; ++j)
            value += p[j] * b->columns[(size_t)j * width + i];
        out[i] = value;
    }
    return CB_OK;
}

double cb_snap_to_grid(double T, double unit)
{
    double units = nearbyint(T / unit); /* Python's round: half to even */
    return (units > 1.0 ? units : 1.0) * unit;
}
