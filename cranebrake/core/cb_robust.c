/* The robust band of docs/method.md §7 ("Robust stops"): see cb_robust.h. Complex numbers are (re, im) pairs;
   the products, quotients and sums are numpy's (its complex multiply, its quotient by i w, its pairwise sum),
   in robust.py's order. */
#include "cb_robust.h"

#include <math.h>

#include "cb_conditions.h"

#define PI 3.14159265358979323846

size_t cb_robust_work_size(int n, int size)
{
    if (n < 0 || size < 0)
        return 0;
    return 2 * (size_t)n * (size_t)size + 3 * (size_t)n;
}

/* numpy's pairwise sum of count complex numbers, (re, im) of term(j) (method.md §7: the braking levels' part
   of R, summed as robust.py's .sum(axis=1) does: eight accumulators per block of 128 doubles, halves beyond) */
typedef struct {
    const cb_robust_band *band;
    double w;
} level_terms;

static void level_term(const level_terms *t, int j, double out[2])
{
    const double *br = t->band->breaks;
    double lv = t->band->levels[j];
    double x0 = -t->w * br[j], x1 = -t->w * br[j + 1];
    double dr = cos(x0) - cos(x1), di = sin(x0) - sin(x1);
    out[0] = lv * dr - 0.0 * di;
    out[1] = lv * di + 0.0 * dr;
}

static void pairwise_sum(const level_terms *t, int first, int count, double *rr, double *ri)
{
    double term[2];
    if (count < 4) {
        *rr = -0.0;
        *ri = -0.0;
        for (int j = 0; j < count; ++j) {
            level_term(t, first + j, term);
            *rr += term[0];
            *ri += term[1];
        }
    } else if (count <= 64) {
        double r[8];
        int j;
        for (j = 0; j < 4; ++j) {
            level_term(t, first + j, term);
            r[2 * j] = term[0];
            r[2 * j + 1] = term[1];
        }
        for (; j < count - count % 4; j += 4)
            for (int q = 0; q < 4; ++q) {
                level_term(t, first + j + q, term);
                r[2 * q] += term[0];
                r[2 * q + 1] += term[1];
            }
        *rr = (r[0] + r[2]) + (r[4] + r[6]);
        *ri = (r[1] + r[3]) + (r[5] + r[7]);
        for (; j < count; ++j) {
            level_term(t, first + j, term);
            *rr += term[0];
            *ri += term[1];
        }
    } else {
        int half = count / 2;
        double ar, ai, br, bi;
        half -= half % 4;
        pairwise_sum(t, first, half, &ar, &ai);
        pairwise_sum(t, first + half, count - half, &br, &bi);
        *rr = ar + br;
        *ri = ai + bi;
    }
}

static cb_status check_band(const cb_robust_band *band, char *reason, size_t reason_size)
{
    if (band == NULL || !(band->length > 0.0) || !(band->gravity > 0.0) || band->pieces < 0 ||
        (band->pieces > 0 && (band->breaks == NULL || band->levels == NULL))) {
        cb_set_reason(reason, reason_size, "the band is NULL, L or g not > 0, or its braking pieces are missing");
        return CB_EINVAL;
    }
    return CB_OK;
}

cb_status cb_robust_terms(const cb_robust_band *band, const cb_basis *b, int n, double *constant, double *moments,
                          double *bound, char *reason, size_t reason_size)
{
    cb_status status = check_band(band, reason, reason_size);
    double start, stop, step;
    if (status != CB_OK)
        return status;
    if ((status = cb_basis_check(b, reason, reason_size)) != CB_OK)
        return status;
    if (n < 2 || constant == NULL || moments == NULL || bound == NULL) {
        cb_set_reason(reason, reason_size, "n < 2 or a NULL array");
        return CB_EINVAL;
    }
    start = 1.0 - band->tolerance;
    stop = 1.0 + band->tolerance;
    step = (stop - start) / (n - 1);
    for (int i = 0; i < n; ++i) /* w first, for the moments */
        bound[i] = sqrt(band->gravity / (band->length * (i == n - 1 ? stop : i * step + start)));
    if ((status = cb_swing_moments_of(b, n, bound, moments, reason, reason_size)) != CB_OK)
        return status;
    for (int i = 0; i < n; ++i) {
        double L = band->length * (i == n - 1 ? stop : i * step + start), w = bound[i], scl = 1.0 / w;
        double x = -w * band->braking_time, er = cos(x), ei = sin(x); /* e^{-i w t_b} */
        double lz_r = L * band->rate, lz_i = L * (w * band->angle), qr, qi;
        double *m = moments + 2 * (size_t)i * b->size;
        if (band->pieces > 0) { /* sum_j level_j (e^{-i w s_j} - e^{-i w s_j+1}) / (i w) */
            level_terms t = {band, w};
            double sr, si;
            pairwise_sum(&t, 0, band->pieces, &sr, &si);
            qr = (sr * 0.0 + si) * scl;
            qi = (si * 0.0 - sr) * scl;
            constant[2 * i] = lz_r + qr;
            constant[2 * i + 1] = lz_i + qi;
        } else { /* -a (1 - e^{-i w t_b}) / (i w) */
            double nr = band->a_max * (1.0 - er) - 0.0 * (0.0 - ei), ni = band->a_max * (0.0 - ei) + 0.0 * (1.0 - er);
            qr = (nr * 0.0 + ni) * scl;
            qi = (ni * 0.0 - nr) * scl;
            constant[2 * i] = lz_r - qr;
            constant[2 * i + 1] = lz_i - qi;
        }
        for (int j = 0; j < b->size; ++j) {
            double mr = m[2 * j], mi = m[2 * j + 1];
            m[2 * j] = mr * er - mi * ei;
            m[2 * j + 1] = mr * ei + mi * er;
        }
        bound[i] = band->allowed * L * w;
    }
    return CB_OK;
}

/* the workspace's three parts for n lengths (cb_robust_work_size) */
static cb_status split_work(int n, int size, double *work, size_t work_size, double **constant, double **moments,
                            double **bound, char *reason, size_t reason_size)
{
    if (work == NULL || work_size < cb_robust_work_size(n, size)) {
        cb_set_reason(reason, reason_size, "the workspace is NULL or smaller than cb_robust_work_size");
        return CB_ENOSPACE;
    }
    *constant = work;
    *moments = work + 2 * (size_t)n;
    *bound = *moments + 2 * (size_t)n * (size_t)size;
    return CB_OK;
}

cb_status cb_robust_rows(const cb_robust_band *band, const cb_basis *b, double margin, double *work,
                         size_t work_size, double *A, double *rhs, char *reason, size_t reason_size)
{
    const int n = CB_ROBUST_SAMPLES;
    double *constant, *moments, *bound, cos8 = cos(PI / 8.0);
    cb_status status = cb_basis_check(b, reason, reason_size);
    if (status != CB_OK)
        return status;
    if (A == NULL || rhs == NULL || !isfinite(margin)) {
        cb_set_reason(reason, reason_size, "A or rhs NULL, or margin not finite");
        return CB_EINVAL;
    }
    if ((status = split_work(n, b->size, work, work_size, &constant, &moments, &bound, reason, reason_size)) != CB_OK)
        return status;
    if ((status = cb_robust_terms(band, b, n, constant, moments, bound, reason, reason_size)) != CB_OK)
        return status;
    for (int i = 0; i < n; ++i)
        for (int d = 0; d < CB_ROBUST_DIRECTIONS; ++d) {
            double y = (-PI / 4.0) * d, dr = cos(y), di = sin(y); /* D_d = e^{-i pi d / 4} */
            size_t row = (size_t)i * CB_ROBUST_DIRECTIONS + d;
            const double *m = moments + 2 * (size_t)i * b->size;
            for (int j = 0; j < b->size; ++j)
                A[row * b->size + j] = dr * m[2 * j] - di * m[2 * j + 1];
            rhs[row] = margin * bound[i] * cos8 - (dr * constant[2 * i] - di * constant[2 * i + 1]);
        }
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

cb_status cb_robust_worst_ratio(const cb_robust_band *band, const cb_basis *b, const double *p, double *work,
                                size_t work_size, double *ratio, char *reason, size_t reason_size)
{
    const int n = CB_ROBUST_CHECK_SAMPLES;
    double *constant, *moments, *bound, worst = -HUGE_VAL;
    cb_status status = cb_basis_check(b, reason, reason_size);
    if (status != CB_OK)
        return status;
    if (p == NULL || ratio == NULL) {
        cb_set_reason(reason, reason_size, "p or ratio NULL");
        return CB_EINVAL;
    }
    if ((status = split_work(n, b->size, work, work_size, &constant, &moments, &bound, reason, reason_size)) != CB_OK)
        return status;
    if ((status = cb_robust_terms(band, b, n, constant, moments, bound, reason, reason_size)) != CB_OK)
        return status;
    for (int i = 0; i < n; ++i) {
        const double *m = moments + 2 * (size_t)i * b->size;
        double re = 0.0, im = 0.0, r;
        for (int j = 0; j < b->size; ++j) { /* complex_times_real's sums */
            re += m[2 * j] * p[j];
            im += m[2 * j + 1] * p[j];
        }
        r = hypot(constant[2 * i] + re, constant[2 * i + 1] + im) / bound[i];
        if (isnan(r) || isnan(worst))
            worst = NAN;
        else if (r > worst)
            worst = r;
    }
    *ratio = worst;
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}
