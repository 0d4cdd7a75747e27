/* The impossible-stop proof (docs/limits.md; method.md §3 and §5): see cb_proof.h. The operations are
   impossible_stop.py's in its order (numpy's pairwise sum for the bound's total); the LP is the core's bounded
   dense dual simplex (cb_lp_bounded.c: the bounds |q| <= a, sigma >= 0 native, its multipliers directly). */
#include "cb_proof.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cb_linalg.h"
#include "cb_lp_bounded.h"

#define PI 3.14159265358979323846
#define MAX_CELLS (1 << 20)

static int has_rear(const cb_rig *rig) { return rig->rear_limit < HUGE_VAL; }
static int has_v_max(const cb_rig *rig) { return rig->v_max < HUGE_VAL; }

int cb_proof_cells(const cb_rig *rig, double horizon)
{
    double w, period, cells;
    if (rig == NULL || !(rig->length > 0.0) || !(rig->gravity > 0.0) || !(horizon > 0.0 && horizon < HUGE_VAL))
        return 0;
    w = sqrt(rig->gravity / rig->length);
    period = 2.0 * PI / w;
    cells = ceil(CB_PROOF_CELLS_PER_PERIOD * horizon / period);
    if (!(cells < MAX_CELLS))
        return 0;
    return cells > 8.0 ? (int)cells : 8;
}

int cb_proof_rows_count(const cb_rig *rig, int cells)
{
    return (2 + 2 * has_rear(rig) + 2 * has_v_max(rig)) * cells;
}

/* the workspace's parts (cb_proof_work_size): doubles, then the bounded LP's workspace */
typedef struct {
    double *edges, *s, *G, *h, *kinds, *cost, *A, *b, *x, *lower, *upper, *lam, *nu, *bound_work;
    void *lp_work;
    size_t lp_size, bound_size;
} layout;

static size_t plan_layout(const cb_rig *rig, int cells, char *base, layout *l)
{
    size_t n = (size_t)cells, rows = (size_t)cb_proof_rows_count(rig, cells), at = 0;
    size_t sizes[14];
    double **parts[14];
    sizes[0] = n + 1, parts[0] = &l->edges;
    sizes[1] = n, parts[1] = &l->s;
    sizes[2] = rows * (n + 1), parts[2] = &l->G;
    sizes[3] = rows, parts[3] = &l->h;
    sizes[4] = 3 * rows, parts[4] = &l->kinds;
    sizes[5] = n + 1, parts[5] = &l->cost;
    sizes[6] = 3 * (n + 1), parts[6] = &l->A;
    sizes[7] = 3, parts[7] = &l->b;
    sizes[8] = n + 1, parts[8] = &l->x;
    sizes[9] = n + 1, parts[9] = &l->lower;
    sizes[10] = n + 1, parts[10] = &l->upper;
    sizes[11] = rows, parts[11] = &l->lam;
    sizes[12] = 3, parts[12] = &l->nu;
    sizes[13] = (5 + CB_PROOF_SUBCELLS) * n, parts[13] = &l->bound_work;
    l->bound_size = sizes[13];
    for (int i = 0; i < 14; ++i) {
        *parts[i] = base ? (double *)(base + at) : NULL;
        at += sizes[i] * sizeof(double);
    }
    if (rows > (size_t)1 << 22)
        return 0;
    l->lp_size = cb_lpb_workspace_size((int)rows, cells + 1, 3);
    if (l->lp_size == 0)
        return 0;
    l->lp_work = base ? base + at : NULL;
    return at + (l->lp_size + 7) / 8 * 8;
}

size_t cb_proof_work_size(const cb_rig *rig, double horizon)
{
    layout l;
    int cells = cb_proof_cells(rig, horizon);
    return cells ? plan_layout(rig, cells, NULL, &l) : 0;
}

/* cb_proof_rows with G's leading dimension ld (the LP's rows have a column more) */
static void rows_into(const cb_rig *rig, const cb_state *start, double limit, int cells, const double *edges,
                      const double *s, double *G, size_t ld, double *c, double *kinds)
{
    double w = sqrt(rig->gravity / rig->length), L = rig->length, ww = w * w;
    int blocks = 2 + 2 * has_rear(rig) + 2 * has_v_max(rig);
    for (int r = 0; r < cells; ++r) {
        double u_free = start->u + start->v * s[r], ws = w * s[r];
        double x_free = u_free - L * (cos(ws) * start->z[1] + sin(ws) * start->z[0]) / w;
        double rhs[6], kind[6][3] = {{1, 0, 0}, {1, 1, 0}, {-1, 0, 0}, {-1, 1, 0}, {1, 0, 1}, {-1, 0, 1}};
        int which[6], k = 0;
        which[k] = 0, rhs[k++] = limit - u_free;
        which[k] = 1, rhs[k++] = limit - x_free;
        if (has_rear(rig)) {
            which[k] = 2, rhs[k++] = rig->rear_limit + u_free;
            which[k] = 3, rhs[k++] = rig->rear_limit + x_free;
        }
        if (has_v_max(rig)) {
            which[k] = 4, rhs[k++] = rig->v_max - start->v;
            which[k] = 5, rhs[k++] = rig->v_max + start->v;
        }
        for (int j = 0; j < cells; ++j) {
            double x_hi = fmax(s[r] - edges[j], 0.0), x_lo = fmax(s[r] - edges[j + 1], 0.0);
            double trolley = (x_hi * x_hi - x_lo * x_lo) / 2;
            double payload = trolley + (cos(w * x_hi) - cos(w * x_lo)) / ww, speed = x_hi - x_lo;
            double value[6] = {trolley, payload, -trolley, -payload, speed, -speed};
            for (int b = 0; b < blocks; ++b)
                G[((size_t)b * cells + r) * ld + j] = value[which[b]];
        }
        for (int b = 0; b < blocks; ++b) {
            size_t row = (size_t)b * cells + r;
            c[row] = rhs[b];
            for (int q = 0; q < 3; ++q)
                kinds[3 * row + q] = kind[which[b]][q];
        }
    }
}

static cb_status check_problem(const cb_rig *rig, const cb_state *start, double limit, char *reason,
                               size_t reason_size)
{
    if (rig == NULL || start == NULL || !(rig->length > 0.0) || !(rig->gravity > 0.0) || !(rig->a_max > 0.0) ||
        !isfinite(limit) || !isfinite(start->u) || !isfinite(start->v) || !isfinite(start->z[0]) ||
        !isfinite(start->z[1])) {
        cb_set_reason(reason, reason_size, "a NULL rig or state, L, g or a_max not > 0, or X or the state not finite");
        return CB_EINVAL;
    }
    return CB_OK;
}

cb_status cb_proof_rows(const cb_rig *rig, const cb_state *start, double limit, int cells, const double *edges,
                        const double *s, double *G, double *c, double *kinds, char *reason, size_t reason_size)
{
    cb_status status = check_problem(rig, start, limit, reason, reason_size);
    if (status != CB_OK)
        return status;
    if (cells < 1 || edges == NULL || s == NULL || G == NULL || c == NULL || kinds == NULL) {
        cb_set_reason(reason, reason_size, "cells < 1 or a NULL array");
        return CB_EINVAL;
    }
    rows_into(rig, start, limit, cells, edges, s, G, (size_t)cells, c, kinds);
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

cb_status cb_proof_abs_integral_bound(int rows, const double *lam, const double *nu, const double *kinds, int cells,
                                      const double *s, const double *edges, double omega, double *work,
                                      size_t work_size, double *bound, char *reason, size_t reason_size)
{
    double *A, *As, *Br, *Bi, *C, *terms, d, w = omega, nu_23;
    if (rows < 0 || cells < 1 || rows % cells != 0 || lam == NULL || nu == NULL || kinds == NULL || s == NULL ||
        edges == NULL || bound == NULL || !(omega > 0.0)) {
        cb_set_reason(reason, reason_size, "rows not a multiple of cells >= 1, a NULL array or omega not > 0");
        return CB_EINVAL;
    }
    if (work == NULL || work_size < (5 + CB_PROOF_SUBCELLS) * (size_t)cells) {
        cb_set_reason(reason, reason_size, "the workspace is NULL or smaller than (5 + CB_PROOF_SUBCELLS) cells");
        return CB_ENOSPACE;
    }
    A = work, As = A + cells, Br = As + cells, Bi = Br + cells, C = Bi + cells, terms = C + cells;
    for (int j = 0; j < 5 * cells; ++j)
        work[j] = 0.0;
    for (int r = 0; r < rows; ++r) { /* np.add.at in row order */
        int j = r % cells;
        double weight = lam[r] * kinds[3 * r], position = weight * (1.0 - kinds[3 * r + 2]);
        double bw = weight * kinds[3 * r + 1], x = w * s[j], er = cos(x), ei = sin(x);
        A[j] += position;
        As[j] += position * s[j];
        Br[j] += bw * er - 0.0 * ei;
        Bi[j] += bw * ei + 0.0 * er;
        C[j] += weight * kinds[3 * r + 2];
    }
    for (int j = cells - 2; j >= 0; --j) { /* sums over rows at or after each cell's end */
        A[j] += A[j + 1];
        As[j] += As[j + 1];
        Br[j] += Br[j + 1];
        Bi[j] += Bi[j + 1];
        C[j] += C[j + 1];
    }
    d = (edges[1] - edges[0]) / CB_PROOF_SUBCELLS;
    nu_23 = hypot(nu[1], nu[2]);
    for (int j = 0; j < cells; ++j) {
        double F[CB_PROOF_SUBCELLS + 1], lipschitz = fabs(A[j]) + hypot(Br[j], Bi[j]) + w * nu_23;
        for (int k = 0; k <= CB_PROOF_SUBCELLS; ++k) {
            double tau = edges[j] + d * k, x = -w * tau, er = cos(x), ei = sin(x);
            double im = Br[j] * ei + Bi[j] * er;
            F[k] = As[j] - A[j] * tau - im / w + C[j] + nu[0] + nu[1] * cos(w * tau) - nu[2] * sin(w * tau);
        }
        for (int k = 0; k < CB_PROOF_SUBCELLS; ++k)
            terms[(size_t)j * CB_PROOF_SUBCELLS + k] = d * (fmax(fabs(F[k]), fabs(F[k + 1])) + lipschitz * d / 2);
    }
    *bound = cb_pairwise_sum(terms, (size_t)cells * CB_PROOF_SUBCELLS);
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

/* The certificate of cb_proof.h (docs/limits.md "no shaped stop"): the phase-1 LP min sigma s.t. G q - sigma <= c,
   E q = e, |q| <= a, sigma >= 0 solved by the bounded dual simplex (cb_lp_bounded.c), lambda = max(its
   multipliers, 0), nu its equality multipliers, and -lambda.c - nu.e - a int|F| less the margin. */
cb_status cb_proof_certificate(const cb_rig *rig, const cb_state *start, double limit, double horizon, void *work,
                               size_t work_size, double out[2], char *reason, size_t reason_size)
{
    cb_status status = check_problem(rig, start, limit, reason, reason_size);
    int cells = cb_proof_cells(rig, horizon), rows, n1;
    size_t need;
    double w, L, a, step, bound, value, scale, lc = 0.0, alc = 0.0;
    layout l;
    cb_lpb_problem lp;
    cb_lpb_result result;
    if (status != CB_OK)
        return status;
    if (cells == 0 || out == NULL) {
        cb_set_reason(reason, reason_size, "horizon not positive and finite (or too many cells), or out NULL");
        return CB_EINVAL;
    }
    need = plan_layout(rig, cells, NULL, &l);
    if (need == 0 || work == NULL || work_size < need || ((size_t)work & 7) != 0) {
        cb_set_reason(reason, reason_size, "the workspace is NULL, misaligned or smaller than cb_proof_work_size");
        return CB_ENOSPACE;
    }
    plan_layout(rig, cells, (char *)work, &l);
    w = sqrt(rig->gravity / rig->length), L = rig->length, a = rig->a_max;
    rows = cb_proof_rows_count(rig, cells), n1 = cells + 1;
    step = horizon / cells; /* numpy's linspace(0, horizon, cells + 1) */
    for (int i = 0; i < cells; ++i)
        l.edges[i] = i * step + 0.0;
    l.edges[cells] = horizon;
    for (int i = 0; i < cells; ++i)
        l.s[i] = l.edges[i + 1];
    rows_into(rig, start, limit, cells, l.edges, l.s, l.G, (size_t)n1, l.h, l.kinds);
    for (int r = 0; r < rows; ++r) /* [G, -1] [q, sigma] <= c */
        l.G[(size_t)r * n1 + cells] = -1.0;
    for (int j = 0; j < n1; ++j) {
        l.cost[j] = j == cells ? 1.0 : 0.0;
        l.lower[j] = j == cells ? 0.0 : -a;
        l.upper[j] = j == cells ? HUGE_VAL : a;
    }
    for (int j = 0; j < cells; ++j) {
        double lo = l.edges[j], hi = l.edges[j + 1];
        l.A[j] = hi - lo;
        l.A[n1 + j] = (sin(w * hi) - sin(w * lo)) / w;
        l.A[2 * n1 + j] = (cos(w * hi) - cos(w * lo)) / w;
    }
    l.A[cells] = l.A[n1 + cells] = l.A[2 * n1 + cells] = 0.0;
    l.b[0] = -start->v, l.b[1] = -L * start->z[0], l.b[2] = -L * start->z[1];
    lp.m = rows, lp.n = n1, lp.k = 3, lp.c = l.cost, lp.G = l.G, lp.h = l.h, lp.A = l.A, lp.b = l.b;
    lp.lower = l.lower, lp.upper = l.upper;
    result.x = l.x, result.lam = l.lam, result.nu = l.nu, result.reduced = NULL;
    status = cb_lpb_solve(&lp, -1, l.lp_work, l.lp_size, &result, reason, reason_size);
    if (status != CB_OK)
        return status;
    if (result.status != CB_LPB_OPTIMAL) { /* no proof (infeasible end conditions, or the solver's failure) */
        out[0] = -HUGE_VAL, out[1] = NAN;
        cb_set_reason(reason, reason_size, "");
        return CB_OK;
    }
    for (int r = 0; r < rows; ++r)
        l.lam[r] = fmax(l.lam[r], 0.0);
    status = cb_proof_abs_integral_bound(rows, l.lam, l.nu, l.kinds, cells, l.s, l.edges, w, l.bound_work,
                                         l.bound_size, &bound, reason, reason_size);
    if (status != CB_OK)
        return status;
    for (int r = 0; r < rows; ++r) {
        lc += -l.lam[r] * l.h[r];
        alc += fabs(l.lam[r]) * fabs(l.h[r]);
    }
    value = lc - (l.nu[0] * l.b[0] + l.nu[1] * l.b[1] + l.nu[2] * l.b[2]) - a * bound;
    scale = alc + (fabs(l.nu[0]) * fabs(l.b[0]) + fabs(l.nu[1]) * fabs(l.b[1]) + fabs(l.nu[2]) * fabs(l.b[2])) +
            a * bound;
    out[0] = value - CB_PROOF_MARGIN * scale;
    out[1] = result.objective;
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

cb_status cb_format_g(double x, int precision, char *out, size_t size)
{
    char digits[64], text[80];
    int exponent, n;
    if (out == NULL || size == 0 || precision < 1 || precision > 40)
        return CB_EINVAL;
    if (isnan(x))
        n = snprintf(text, sizeof text, "nan");
    else if (isinf(x))
        n = snprintf(text, sizeof text, x > 0 ? "inf" : "-inf");
    else {
        char *e, *end;
        snprintf(digits, sizeof digits, "%.*e", precision - 1, x);
        e = strchr(digits, 'e');
        exponent = (int)strtol(e + 1, NULL, 10);
        if (exponent >= -4 && exponent < precision) {
            snprintf(text, sizeof text, "%.*f", precision - 1 - exponent, x);
            end = text + strlen(text);
        } else {
            *e = '\0';
            snprintf(text, sizeof text, "%s", digits);
            end = text + strlen(text);
        }
        if (strchr(text, '.') != NULL) { /* trailing zeros and a bare point removed */
            while (end[-1] == '0')
                --end;
            if (end[-1] == '.')
                --end;
        }
        *end = '\0';
        if (!(exponent >= -4 && exponent < precision))
            snprintf(end, sizeof text - (size_t)(end - text), "e%c%02d", exponent < 0 ? '-' : '+', abs(exponent));
        n = (int)strlen(text);
    }
    if ((size_t)n + 1 > size)
        return CB_ENOSPACE;
    memcpy(out, text, (size_t)n + 1);
    return CB_OK;
}

cb_status cb_proof_reason(const cb_rig *rig, double limit, double horizon, double violation, char *text,
                          size_t text_size)
{
    char a[48], T[48], X[48], R[48], v[48], sigma[48], held[160] = "";
    int n;
    if (rig == NULL || text == NULL || text_size == 0)
        return CB_EINVAL;
    cb_format_g(rig->a_max, 6, a, sizeof a);
    cb_format_g(horizon, 4, T, sizeof T);
    cb_format_g(limit, 6, X, sizeof X);
    cb_format_g(violation, 3, sigma, sizeof sigma);
    if (has_rear(rig)) {
        cb_format_g(rig->rear_limit, 6, R, sizeof R);
        snprintf(held, sizeof held, ", within R = %s m behind the e-stop point", R);
    }
    if (has_v_max(rig)) {
        cb_format_g(rig->v_max, 6, v, sizeof v);
        snprintf(held + strlen(held), sizeof held - strlen(held), ", with |u'| \xe2\x89\xa4 v_max = %s m/s", v);
    }
    n = snprintf(text, text_size,
                 "no shaping stage of any family with |u''| \xe2\x89\xa4 a_max = %s m/s\xc2\xb2 and a shaping time up "
                 "to %s s brings trolley and payload to rest within the safety limit X = %s m%s (proven by an LP "
                 "dual certificate; the best piecewise-constant input still misses a limit by %s)",
                 a, T, X, held, sigma);
    if (n < 0 || (size_t)n >= text_size) {
        text[0] = '\0';
        return CB_ENOSPACE;
    }
    return CB_OK;
}

cb_status cb_no_shaped_stop(const cb_rig *rig, const cb_state *start, double limit, double horizon, void *work,
                            size_t work_size, char *text, size_t text_size, char *reason, size_t reason_size)
{
    double out[2];
    cb_status status;
    if (text == NULL || text_size == 0) {
        cb_set_reason(reason, reason_size, "text NULL or of size 0");
        return CB_EINVAL;
    }
    text[0] = '\0';
    status = cb_proof_certificate(rig, start, limit, horizon, work, work_size, out, reason, reason_size);
    if (status != CB_OK || !(out[0] > 0.0))
        return status;
    status = cb_proof_reason(rig, limit, horizon, out[1], text, text_size);
    if (status != CB_OK)
        cb_set_reason(reason, reason_size, "the text does not fit text_size bytes");
    return status;
}
