/* The shaping LP's limit rows of docs/method.md §5 (a port of limit_rows.py: the same operations in the same
   order, the complex products written out). */
#include "cb_limit_rows.h"

#include <math.h>
#include <stdio.h>

#include "cb_response.h"

int cb_limit_rows_layout(const cb_limit_problem *problem, int n_pos, int n_acc, int band_rows, int *kinds,
                         int *starts)
{
    int count = 0, rows = 0;
#define CB_BLOCK(kind, size) (kinds[count] = (kind), starts[count++] = rows, rows += (size))
    CB_BLOCK(CB_ROWS_PEAK_PLUS, n_acc);
    CB_BLOCK(CB_ROWS_PEAK_MINUS, n_acc);
    CB_BLOCK(CB_ROWS_PAYLOAD, n_pos);
    CB_BLOCK(CB_ROWS_TROLLEY, n_pos);
    if (band_rows >= 0)
        CB_BLOCK(CB_ROWS_BAND, band_rows);
    if (problem->has_v_max) {
        CB_BLOCK(CB_ROWS_SPEED_PLUS, n_pos);
        CB_BLOCK(CB_ROWS_SPEED_MINUS, n_pos);
    }
    if (problem->has_rear) {
        CB_BLOCK(CB_ROWS_REAR_PAYLOAD, n_pos);
        CB_BLOCK(CB_ROWS_REAR_TROLLEY, n_pos);
    }
    CB_BLOCK(CB_ROWS_PEAK_NONNEG, 1);
#undef CB_BLOCK
    starts[count] = rows;
    return count;
}

size_t cb_limit_rows_workspace(const cb_basis *b)
{
    return 3 * (size_t)b->segments * (size_t)b->order + 3 * (size_t)b->size;
}

/* one row [g (N values times sign), last] of G */
static void put_row(double *G, int width, int row, const double *g, double sign, double last)
{
    double *out = G + (size_t)row * width;
    for (int j = 0; j < width - 1; ++j)
        out[j] = sign * g[j];
    out[width - 1] = last;
}

cb_status cb_limit_rows(const cb_limit_problem *problem, const cb_basis *b, int n_pos, const double *pos_t,
                        int n_acc, const double *acc_t, int band_rows, const double *band_G, const double *band_h,
                        double shift, double *work, size_t work_size, double *G, double *h, double *keys,
                        char *reason, size_t reason_size)
{
    int kinds[CB_ROWS_KINDS], starts[CB_ROWS_KINDS + 1], count, n, width;
    size_t per = 0, mk;
    double T, L, *velocity, *position, *payload;
    cb_status status = cb_basis_check(b, reason, reason_size);
    if (status != CB_OK)
        return status;
    if (problem == NULL || n_pos < 0 || n_acc < 0 || (n_pos > 0 && pos_t == NULL) || (n_acc > 0 && acc_t == NULL) ||
        (band_rows > 0 && (band_G == NULL || band_h == NULL)) || G == NULL || h == NULL || keys == NULL ||
        !(shift >= 0.0 && shift < HUGE_VAL)) {
        cb_set_reason(reason, reason_size, "a NULL array, a negative count or a shift not >= 0 "
                                           "and finite");
        return CB_EINVAL;
    }
    per = cb_limit_rows_workspace(b);
    if (work == NULL || work_size < per) {
        char text[CB_REASON_SIZE];
        snprintf(text, sizeof text, "the workspace holds %zu doubles, needs %zu", work_size, per);
        cb_set_reason(reason, reason_size, text);
        return CB_ENOSPACE;
    }
    n = b->size;
    width = n + 1;
    mk = (size_t)b->segments * b->order;
    velocity = work + 3 * mk; /* the rows of one time: u', u and x_p of every basis function */
    position = velocity + n;
    payload = position + n;
    T = b->breaks[b->segments];
    L = problem->length;
    count = cb_limit_rows_layout(problem, n_pos, n_acc, band_rows, kinds, starts);
    /* |u''| <= t at the acceleration times: the basis values, rows written straight into G */
    status = cb_basis_values(b, n_acc, acc_t, G + (size_t)starts[0] * width, reason, reason_size);
    if (status != CB_OK)
        return status;
    for (int i = n_acc - 1; i >= 0; --i) { /* spread the n-wide values to (n + 1)-wide rows, from the end */
        for (int j = 0; j < n; ++j)
            velocity[j] = G[(size_t)i * n + j];
        put_row(G, width, starts[0] + i, velocity, 1.0, -1.0);
        put_row(G, width, starts[1] + i, velocity, -1.0, -1.0);
        h[starts[0] + i] = h[starts[1] + i] = 0.0;
        keys[starts[0] + i] = keys[starts[1] + i] = acc_t[i] / T;
    }
    /* the position and speed rows, one time at a time */
    for (int i = 0; i < n_pos; ++i) {
        double t = pos_t[i], key = t / T, moved, lift, x, free_u, free_theta;
        status = cb_unit_responses(b->segments, b->order, b->breaks, problem->omega, L, 1, pos_t + i, work,
                                   work + mk, work + 2 * mk, reason, reason_size);
        if (status != CB_OK)
            return status;
        for (int j = 0; j < n; ++j) { /* contracted with the basis's coefficients (superposition) */
            const double *c = b->columns + (size_t)j * mk;
            double sv = 0.0, sp = 0.0, st = 0.0;
            for (size_t q = 0; q < mk; ++q) {
                sv += work[q] * c[q];
                sp += work[mk + q] * c[q];
                st += work[2 * mk + q] * c[q];
            }
            velocity[j] = sv;
            position[j] = sp;
            payload[j] = sp - L * st;
        }
        /* the free response: u = u_d + v_d s, z = e^{iws} z_d */
        x = problem->omega * t;
        free_u = problem->u + problem->v * t;
        free_theta = (cos(x) * problem->z[1] + sin(x) * problem->z[0]) / problem->omega;
        moved = shift * (key * key);
        lift = -moved * problem->a_eff;
        put_row(G, width, starts[2] + i, payload, 1.0, -moved);
        h[starts[2] + i] = problem->limit - (free_u - L * free_theta) + lift;
        put_row(G, width, starts[3] + i, position, 1.0, -moved);
        h[starts[3] + i] = problem->limit - free_u + lift;
        keys[starts[2] + i] = keys[starts[3] + i] = key;
        for (int blk = 4; blk < count - 1; ++blk) {
            int row = starts[blk] + i;
            switch (kinds[blk]) {
            case CB_ROWS_SPEED_PLUS:
                put_row(G, width, row, velocity, 1.0, 0.0);
                h[row] = problem->v_max - problem->v;
                break;
            case CB_ROWS_SPEED_MINUS:
                put_row(G, width, row, velocity, -1.0, 0.0);
                h[row] = problem->v_max + problem->v;
                break;
            case CB_ROWS_REAR_PAYLOAD:
                put_row(G, width, row, payload, -1.0, -0.0 - moved);
                h[row] = problem->rear + (free_u - L * free_theta) + lift;
                break;
            case CB_ROWS_REAR_TROLLEY:
                put_row(G, width, row, position, -1.0, -0.0 - moved);
                h[row] = problem->rear + free_u + lift;
                break;
            default: /* the band: rows of its own, below */
                continue;
            }
            keys[row] = key;
        }
    }
    for (int blk = 0; blk < count; ++blk)
        if (kinds[blk] == CB_ROWS_BAND)
            for (int i = 0; i < band_rows; ++i) {
                put_row(G, width, starts[blk] + i, band_G + (size_t)i * n, 1.0, 0.0);
                h[starts[blk] + i] = band_h[i];
                keys[starts[blk] + i] = (double)i;
            }
    for (int j = 0; j < n; ++j) /* t >= 0: numpy's -eye(1, N + 1, N) */
        G[(size_t)starts[count - 1] * width + j] = -0.0;
    G[(size_t)starts[count - 1] * width + n] = -1.0;
    h[starts[count - 1]] = 0.0;
    keys[starts[count - 1]] = 0.0;
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

cb_status cb_row_keys(int count, const int *kinds, const int *starts, const double *keys, int n, const int *rows,
                      int *row_kinds, double *row_keys, int *ok, char *reason, size_t reason_size)
{
    if (count < 1 || n < 0 || kinds == NULL || starts == NULL || ok == NULL ||
        (n > 0 && (rows == NULL || row_kinds == NULL || row_keys == NULL || keys == NULL))) {
        cb_set_reason(reason, reason_size, "no blocks, n < 0 or a NULL array");
        return CB_EINVAL;
    }
    *ok = 0;
    for (int i = 0; i < n; ++i)
        if (rows[i] < 0) {
            cb_set_reason(reason, reason_size, "");
            return CB_OK;
        }
    for (int i = 0; i < n; ++i) {
        int lo = 0, hi = count; /* the block of the row: the last start <= row (past empty blocks) */
        if (rows[i] >= starts[count]) {
            char text[CB_REASON_SIZE];
            snprintf(text, sizeof text, "row %d beyond the %d rows of the blocks", rows[i],
                     starts[count]);
            cb_set_reason(reason, reason_size, text);
            return CB_EINVAL;
        }
        while (hi - lo > 1) {
            int mid = lo + (hi - lo) / 2;
            if (starts[mid] <= rows[i])
                lo = mid;
            else
                hi = mid;
        }
        row_kinds[i] = kinds[lo];
        row_keys[i] = keys[rows[i]];
    }
    *ok = 1;
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

cb_status cb_match_rows(int count, const int *kinds, const int *starts, const double *keys, int n,
                        const int *saved_kinds, const double *saved_keys, int *rows, int *found, char *reason,
                        size_t reason_size)
{
    if (count < 0 || n < 0 || found == NULL || (count > 0 && (kinds == NULL || starts == NULL)) ||
        (n > 0 && (saved_kinds == NULL || saved_keys == NULL || rows == NULL)) ||
        (count > 0 && starts[count] > 0 && keys == NULL)) {
        cb_set_reason(reason, reason_size, "a negative count or a NULL array");
        return CB_EINVAL;
    }
    *found = 0;
    cb_set_reason(reason, reason_size, "");
    for (int i = 0; i < n; ++i) {
        int blk = 0, lo, hi, size;
        const double *k;
        double q = saved_keys[i];
        while (blk < count && kinds[blk] != saved_kinds[i])
            ++blk;
        if (blk == count || starts[blk + 1] == starts[blk])
            return CB_OK; /* not among the blocks, or its block is empty */
        k = keys + starts[blk];
        size = starts[blk + 1] - starts[blk];
        lo = 0;
        hi = size; /* the first key >= q (numpy's searchsorted, left) */
        while (lo < hi) {
            int mid = lo + (hi - lo) / 2;
            if (k[mid] < q)
                lo = mid + 1;
            else
                hi = mid;
        }
        hi = lo < size - 1 ? lo : size - 1;
        lo = lo - 1 > 0 ? lo - 1 : 0;
        rows[i] = starts[blk] + (fabs(q - k[lo]) <= fabs(k[hi] - q) ? lo : hi);
    }
    *found = 1;
    return CB_OK;
}
