/* The end conditions of docs/method.md §3 (a port of conditions.py: the same sums in the same order, the
   complex products written out). */
#include "cb_conditions.h"

#include <math.h>

#include "cb_response.h"

cb_status cb_complex_times_real(int rows, int inner, int cols, const double *a, const double *b, double *out,
                                char *reason, size_t reason_size)
{
    if (rows < 0 || inner < 0 || cols < 0 || (rows * cols > 0 && (a == NULL || b == NULL || out == NULL))) {
        cb_set_reason(reason, reason_size, "a negative size or a NULL array");
        return CB_EINVAL;
    }
    for (int i = 0; i < rows; ++i)
        for (int j = 0; j < cols; ++j) {
            double re = 0.0, im = 0.0;
            for (int k = 0; k < inner; ++k) {
                double x = b[(size_t)k * cols + j];
                re += a[2 * ((size_t)i * inner + k)] * x;
                im += a[2 * ((size_t)i * inner + k) + 1] * x;
            }
            out[2 * ((size_t)i * cols + j)] = re;
            out[2 * ((size_t)i * cols + j) + 1] = im;
        }
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

/* 1 when basis function j is nonzero on segment j alone, order 1 (the steps of eq. 3, e.g. optimal.py's M
   one-cycle steps): one pass over the columns in memory order. The moments of such a basis need segment j's
   term for function j only: the general sums add exact zeros (c = 0 times a finite term) around that one term,
   which leave it unchanged bit for bit, so the short path gives the same numbers in O(M) instead of O(N M). */
static int one_hot_steps(const cb_basis *b)
{
    if (b->order != 1 || b->size != b->segments)
        return 0;
    for (int j = 0; j < b->size; ++j)
        for (int m = 0; m < b->segments; ++m)
            if (m != j && b->columns[(size_t)j * b->segments + m] != 0.0)
                return 0;
    return 1;
}

/* int_0^T b_j e^{-i w s} ds for one w into re[j * stride], im[j * stride] (cb_swing_moments_of); one_hot:
   one_hot_steps(b) */
static cb_status moments_row(const cb_basis *b, double omega, double *re, double *im, int stride, int one_hot,
                             char *reason, size_t reason_size)
{
    for (int j = 0; j < b->size; ++j)
        re[(size_t)j * stride] = im[(size_t)j * stride] = 0.0;
    if (one_hot) {
        for (int m = 0; m < b->segments; ++m) {
            double moments[2], start = b->breaks[m], dur = b->breaks[m + 1] - start;
            double x = omega * start, er = cos(x), ei = -sin(x), c = b->columns[(size_t)m * b->segments + m];
            cb_status status = cb_swing_moments(1, 1, &omega, &dur, moments, reason, reason_size);
            if (status != CB_OK)
                return status;
            re[(size_t)m * stride] += (moments[0] * er - moments[1] * ei) * c;
            im[(size_t)m * stride] += (moments[0] * ei + moments[1] * er) * c;
        }
        return CB_OK;
    }
    for (int m = 0; m < b->segments; ++m) {
        double moments[2 * CB_BASIS_MAX_ORDER], start = b->breaks[m], dur = b->breaks[m + 1] - start;
        double x = omega * start, er = cos(x), ei = -sin(x); /* e^{-i w s_m} */
        cb_status status = cb_swing_moments(b->order, 1, &omega, &dur, moments, reason, reason_size);
        if (status != CB_OK)
            return status;
        for (int k = 0; k < b->order; ++k) {
            double mr = moments[2 * k], mi = moments[2 * k + 1];
            double pr = mr * er - mi * ei, pi = mr * ei + mi * er;
            for (int j = 0; j < b->size; ++j) {
                double c = b->columns[((size_t)j * b->segments + m) * b->order + k];
                re[(size_t)j * stride] += pr * c;
                im[(size_t)j * stride] += pi * c;
            }
        }
    }
    return CB_OK;
}

cb_status cb_swing_moments_of(const cb_basis *b, int n, const double *omega, double *out, char *reason,
                              size_t reason_size)
{
    int one_hot;
    cb_status status = cb_basis_check(b, reason, reason_size);
    if (status != CB_OK)
        return status;
    if (n < 0 || (n > 0 && (omega == NULL || out == NULL))) {
        cb_set_reason(reason, reason_size, "n < 0 or a NULL array");
        return CB_EINVAL;
    }
    one_hot = n > 0 ? one_hot_steps(b) : 0;
    for (int i = 0; i < n && status == CB_OK; ++i) {
        double *row = out + 2 * (size_t)i * b->size;
        status = moments_row(b, omega[i], row, row + 1, 2, one_hot, reason, reason_size);
    }
    return status;
}

cb_status cb_velocity_moments_of(const cb_basis *b, double *out, char *reason, size_t reason_size)
{
    cb_status status = cb_basis_check(b, reason, reason_size);
    if (status != CB_OK)
        return status;
    if (out == NULL) {
        cb_set_reason(reason, reason_size, "a NULL array");
        return CB_EINVAL;
    }
    for (int j = 0; j < b->size; ++j)
        out[j] = 0.0;
    if (one_hot_steps(b)) { /* (the same numbers: see one_hot_steps) */
        for (int m = 0; m < b->segments; ++m)
            out[m] += b->columns[(size_t)m * b->segments + m] * pow(b->breaks[m + 1] - b->breaks[m], 1.0);
        return CB_OK;
    }
    for (int m = 0; m < b->segments; ++m) {
        double dur = b->breaks[m + 1] - b->breaks[m];
        for (int k = 0; k < b->order; ++k) {
            double moment = pow(dur, (double)(k + 1)) / (k + 1);
            for (int j = 0; j < b->size; ++j)
                out[j] += b->columns[((size_t)j * b->segments + m) * b->order + k] * moment;
        }
    }
    return CB_OK;
}

cb_status cb_condition_matrix(const cb_basis *b, double omega, double *out, char *reason, size_t reason_size)
{
    cb_status status = cb_basis_check(b, reason, reason_size);
    if (status != CB_OK)
        return status;
    if (out == NULL) {
        cb_set_reason(reason, reason_size, "a NULL array");
        return CB_EINVAL;
    }
    status = moments_row(b, omega, out, out + b->size, 1, one_hot_steps(b), reason, reason_size);
    if (status != CB_OK)
        return status;
    return cb_velocity_moments_of(b, out + 2 * (size_t)b->size, reason, reason_size);
}

void cb_condition_rhs(double length, double v, const double z[2], double out[3])
{
    out[0] = -length * z[0];
    out[1] = -length * z[1];
    out[2] = -v;
}
