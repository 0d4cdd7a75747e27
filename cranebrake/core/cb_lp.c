/* The dense simplex of docs/method.md §5 ("The LPs are tiny ..."): equality elimination x = x0 + Q y, unit
   row scaling, a basis of d rows with vertex y = G_B^-1 h_B and multipliers lambda = -G_B^-T c, the dual
   simplex (Harris's ratio test), the shifted cost of a warm or degenerate start and the primal simplex back
   to the true cost. A port of dense_lp.py: the same tolerances, pivot rules, verdicts and basis convention. */
#include "cb_lp.h"

#include <math.h>
#include <stdint.h>
#include <string.h>

#include "cb_linalg.h"

#define FEASIBILITY_TOL 1e-10 /* a row counts as met when G_r y - h_r <= this (rows scaled to unit norm) ... */
#define ROUNDING 1e-14        /* ... + this x max |y| */
#define DUAL_TOL 1e-12        /* relative: a multiplier counts as >= 0 above -this x max(1, max |lambda|) */
#define PIVOT_TOL 1e-12       /* entries of the pivot row below this do not count in the ratio test */
#define COST_SHIFT 1e-7       /* relative: multipliers below this x max(1, max |lambda|) are shifted up */
#define GOLDEN 0.6180339887498949 /* spreads the shifted multipliers */
#define SHIFTED_PIVOTS 50     /* a shifted warm start gets this + 4 d pivots before a cold start takes over */
#define BOX 1e7               /* the cold start's box, relative to the largest |h_r| */
#define MAX_INVERSE 1e10      /* a basis whose inverse has a larger entry counts as singular */
#define REFACTOR 32           /* pivots between fresh inversions of the basis */
#define MAX_ROWS (1 << 22)
#define MAX_COLUMNS 4096

/* the workspace, carved from the caller's block (sizes for d <= n) */
typedef struct {
    double *qa, *tau, *q, *z, *x0, *cy, *Gs, *hs, *box_sign, *GB, *hB, *inv, *y, *lam, *alpha, *column, *w,
        *cost, *lu, *row_m, *slack, *room, *rate, *qr, *rtau;
    int *flat, *in_basis, *mark, *B, *cand, *perm;
} workspace;

/* Assigns the workspace's arrays from base (or only counts when base is NULL); returns the bytes used. */
static size_t layout(int m, int n, int k, workspace *w, char *base)
{
    size_t at = 0, mn = (size_t)(m > n ? m : n);
#define TAKE(field, type, count)                                      \
    do {                                                              \
        if (base != NULL)                                             \
            w->field = (type *)(void *)(base + at);                   \
        at += sizeof(type) * (size_t)(count);                         \
        at = (at + sizeof(double) - 1) / sizeof(double) * sizeof(double); \
    } while (0)
    TAKE(qa, double, (size_t)n * (size_t)k);
    TAKE(tau, double, k);
    TAKE(q, double, (size_t)n * (size_t)n);
    TAKE(z, double, k);
    TAKE(x0, double, n);
    TAKE(cy, double, n);
    TAKE(Gs, double, (size_t)m * (size_t)n);
    TAKE(hs, double, m);
    TAKE(box_sign, double, n);
    TAKE(GB, double, (size_t)n * (size_t)n);
    TAKE(hB, double, n);
    TAKE(inv, double, (size_t)n * (size_t)n);
    TAKE(y, double, n);
    TAKE(lam, double, n);
    TAKE(alpha, double, n);
    TAKE(column, double, n);
    TAKE(w, double, n);
    TAKE(cost, double, n);
    TAKE(lu, double, (size_t)n * (size_t)n);
    TAKE(row_m, double, m);
    TAKE(slack, double, m);
    TAKE(room, double, mn);
    TAKE(rate, double, mn);
    TAKE(qr, double, (size_t)m * (size_t)n);
    TAKE(rtau, double, n);
    TAKE(flat, int, m);
    TAKE(in_basis, int, m);
    TAKE(mark, int, m);
    TAKE(B, int, n);
    TAKE(cand, int, mn);
    TAKE(perm, int, n);
#undef TAKE
    return at;
}

size_t cb_lp_workspace_size(int m, int n, int k)
{
    workspace w;
    if (m < 0 || n < 1 || k < 0 || m > MAX_ROWS || n > MAX_COLUMNS || k > MAX_COLUMNS)
        return 0;
    return layout(m, n, k, &w, NULL);
}

/* a basis (dense_lp.py's _Vertex): rows B (-1 - j: box row j), G_B, h_B, G_B^-1, y and lambda */
typedef struct {
    int m, d;
    const double *Gs, *hs, *box_sign;
    double big;
    workspace *w;
    int has_inverse, fresh, pivots;
    const char *why; /* the reason of a FAILED verdict */
} vertex;

static double dot(const double *a, const double *b, int n)
{
    double s = 0.0;
    for (int i = 0; i < n; ++i)
        s += a[i] * b[i];
    return s;
}

static double max_abs(const double *a, int n)
{
    double s = 0.0;
    for (int i = 0; i < n; ++i)
        if (fabs(a[i]) > s || a[i] != a[i])
            s = fabs(a[i]);
    return s;
}

/* The basis of rows (d entries, -1 - j: box row j, the row box_sign_j e_j <= big). */
static void vertex_init(vertex *v, const int *rows)
{
    workspace *w = v->w;
    int d = v->d;
    memset(w->in_basis, 0, sizeof(int) * (size_t)v->m);
    for (int i = 0; i < d; ++i) {
        int r = rows[i];
        w->B[i] = r;
        if (r >= 0) {
            memcpy(w->GB + (size_t)i * d, v->Gs + (size_t)r * d, sizeof(double) * (size_t)d);
            w->hB[i] = v->hs[r];
            w->in_basis[r] = 1;
        } else {
            for (int j = 0; j < d; ++j)
                w->GB[(size_t)i * d + j] = 0.0;
            w->GB[(size_t)i * d + (-1 - r)] = v->box_sign[-1 - r];
            w->hB[i] = v->big;
        }
    }
    v->has_inverse = v->fresh = v->pivots = 0;
}

/* Inverts G_B afresh, y = G_B^-1 h_B, lambda = -c G_B^-1; 0 when G_B is singular. */
static int refresh(vertex *v, const double *cost)
{
    workspace *w = v->w;
    int d = v->d;
    v->fresh = 1;
    v->has_inverse = cb_inverse(w->GB, d, MAX_INVERSE, w->lu, w->perm, w->inv);
    if (!v->has_inverse) {
        v->why = "the basis is singular";
        return 0;
    }
    for (int i = 0; i < d; ++i)
        w->y[i] = dot(w->inv + (size_t)i * d, w->hB, d);
    for (int j = 0; j < d; ++j) {
        double s = 0.0;
        for (int i = 0; i < d; ++i)
            s += cost[i] * w->inv[(size_t)i * d + j];
        w->lam[j] = -s;
    }
    return 1;
}

/* Refreshes every REFACTOR pivots (the rank-one updates drift); 0 when G_B turned singular. */
static int keep_fresh(vertex *v, const double *cost)
{
    return v->fresh || v->pivots % REFACTOR != REFACTOR - 1 || refresh(v, cost);
}

/* Row r of G enters at position i (alpha = G_r G_B^-1): G_B^-1 by Sherman-Morrison, lambda exactly, y so
   that the new row holds with equality. */
static void replace(vertex *v, int i, int r, const double *alpha)
{
    workspace *w = v->w;
    int d = v->d, finite = 1;
    double theta = w->lam[i] / alpha[i];
    for (int j = 0; j < d; ++j) {
        w->column[j] = w->inv[(size_t)j * d + i] / alpha[i];
        finite &= isfinite(w->column[j]) != 0;
    }
    for (int j = 0; j < d; ++j)
        for (int l = 0; l < d; ++l)
            w->inv[(size_t)j * d + l] -= w->column[j] * (l == i ? alpha[l] - 1.0 : alpha[l]);
    for (int l = 0; l < d; ++l)
        w->lam[l] -= theta * alpha[l];
    w->lam[i] = theta;
    double step = v->hs[r] - dot(v->Gs + (size_t)r * d, w->y, d);
    for (int j = 0; j < d; ++j)
        w->y[j] += step * w->column[j];
    if (w->B[i] >= 0)
        w->in_basis[w->B[i]] = 0;
    w->B[i] = r;
    w->in_basis[r] = 1;
    memcpy(w->GB + (size_t)i * d, v->Gs + (size_t)r * d, sizeof(double) * (size_t)d);
    w->hB[i] = v->hs[r];
    v->fresh = 0;
    v->pivots += 1;
    if (!finite) {
        v->has_inverse = 0;
        v->why = "the basis turned singular";
    }
}

/* Harris's ratio test: among the entries whose ratio room/rate is within the smallest ratio with tol more
   room, the first with the largest rate. */
static int harris(const double *room, const double *rate, int count, double tol)
{
    double bound = INFINITY;
    int best = -1;
    for (int j = 0; j < count; ++j) {
        double ratio = (room[j] + tol) / rate[j];
        if (ratio < bound)
            bound = ratio;
    }
    for (int j = 0; j < count; ++j)
        if (room[j] / rate[j] <= bound && (best < 0 || rate[j] > rate[best]))
            best = j;
    return best < 0 ? 0 : best;
}

static double shift_floor(const double *lam, int d)
{
    double top = max_abs(lam, d);
    return COST_SHIFT * (top > 1.0 ? top : 1.0);
}

static int dual_feasible(const double *lam, int d)
{
    double low = lam[0], top = max_abs(lam, d);
    for (int i = 1; i < d; ++i)
        if (lam[i] < low)
            low = lam[i];
    return low >= -DUAL_TOL * (top > 1.0 ? top : 1.0);
}

/* The shifted cost c' = -G_B^T lambda' into cost when a multiplier is at or below the floor (the small,
   zero or negative ones raised to distinct values in [1, 2) x floor); returns 0 (use c) when none is. */
static int shifted_cost(vertex *v, double *cost)
{
    workspace *w = v->w;
    int d = v->d;
    double floor = shift_floor(w->lam, d), low = w->lam[0];
    for (int i = 1; i < d; ++i)
        if (w->lam[i] < low)
            low = w->lam[i];
    if (low > floor)
        return 0;
    for (int i = 0; i < d; ++i)
        if (!(w->lam[i] > floor))
            w->lam[i] = floor * (1.0 + fmod((double)i * GOLDEN, 1.0));
    for (int j = 0; j < d; ++j) {
        double s = 0.0;
        for (int i = 0; i < d; ++i)
            s += w->lam[i] * w->GB[(size_t)i * d + j];
        cost[j] = -s;
    }
    return 1;
}

/* Dual simplex pivots from a dual feasible basis until no row is violated (OPTIMAL), a violated row cannot
   enter (INFEASIBLE: the Farkas ray 1 on r, -alpha on B), or the basis turns singular or the pivots run out
   (FAILED). */
static int dual_simplex(vertex *v, const double *cost, int limit)
{
    workspace *w = v->w;
    int m = v->m, d = v->d;
    while (v->pivots <= limit) {
        if (!keep_fresh(v, cost))
            return CB_LP_FAILED;
        int r = -1;
        double worst = -INFINITY;
        for (int row = 0; row < m; ++row) {
            if (w->in_basis[row]) /* basis rows hold, to the rounding of G_B^-1 */
                continue;
            double violation = dot(v->Gs + (size_t)row * d, w->y, d) - v->hs[row];
            if (r < 0 || violation > worst || (violation != violation && worst == worst)) {
                r = row; /* the first largest violation (numpy's argmax: the first NaN) */
                worst = violation;
            }
        }
        if (worst <= FEASIBILITY_TOL + ROUNDING * max_abs(w->y, d)) {
            if (v->fresh)
                return CB_LP_OPTIMAL;
            if (!refresh(v, cost)) /* confirm the optimum with a fresh inverse */
                return CB_LP_FAILED;
            continue;
        }
        int count = 0;
        for (int j = 0; j < d; ++j) {
            double s = 0.0;
            for (int i = 0; i < d; ++i)
                s += v->Gs[(size_t)r * d + i] * w->inv[(size_t)i * d + j];
            w->alpha[j] = s;
            if (s > PIVOT_TOL) {
                w->cand[count] = j;
                w->room[count] = w->lam[j] < 0.0 ? 0.0 : w->lam[j];
                w->rate[count] = s;
                ++count;
            }
        }
        if (count == 0)
            return CB_LP_INFEASIBLE;
        double top = w->room[0];
        for (int j = 1; j < count; ++j)
            if (w->room[j] > top)
                top = w->room[j];
        int leave = w->cand[harris(w->room, w->rate, count, DUAL_TOL * (top > 1.0 ? top : 1.0))];
        if (w->lam[leave] < 0.0)
            w->lam[leave] = 0.0;
        replace(v, leave, r, w->alpha);
        if (!v->has_inverse)
            return CB_LP_FAILED;
    }
    v->why = "the pivot limit ran out";
    return CB_LP_FAILED;
}

/* Primal simplex pivots from a primal feasible vertex until lambda >= 0 (OPTIMAL): the row with the most
   negative multiplier leaves along y + theta w (G_B w = -e_i), the first row the edge meets enters; then box
   rows with lambda ~ 0 leave likewise. FAILED when no row bounds the edge, the basis turns singular or the
   pivots run out. */
static int primal_simplex(vertex *v, const double *cost, int limit)
{
    workspace *w = v->w;
    int m = v->m, d = v->d;
    if (!refresh(v, cost))
        return CB_LP_FAILED;
    while (v->pivots <= limit) {
        if (!keep_fresh(v, cost))
            return CB_LP_FAILED;
        int i = 0;
        for (int j = 1; j < d; ++j)
            if (w->lam[j] < w->lam[i] || (w->lam[j] != w->lam[j] && w->lam[i] == w->lam[i]))
                i = j;
        if (dual_feasible(w->lam, d)) { /* a box row left with lambda ~ 0 is driven out, at no cost */
            double floor = shift_floor(w->lam, d);
            int boxed = -1;
            for (int j = 0; j < d && boxed < 0; ++j)
                if (w->B[j] < 0 && w->lam[j] <= floor)
                    boxed = j;
            if (boxed < 0)
                return CB_LP_OPTIMAL;
            i = boxed;
        }
        for (int j = 0; j < d; ++j)
            w->w[j] = -w->inv[(size_t)j * d + i];
        double wmax = max_abs(w->w, d), rise_tol = PIVOT_TOL * (wmax > 1.0 ? wmax : 1.0);
        int count = 0;
        for (int row = 0; row < m; ++row) {
            const double *g = v->Gs + (size_t)row * d;
            double rise = dot(g, w->w, d);
            if (rise > rise_tol) {
                double slack = v->hs[row] - dot(g, w->y, d);
                w->cand[count] = row;
                w->room[count] = slack < 0.0 ? 0.0 : slack;
                w->rate[count] = rise;
                ++count;
            }
        }
        if (count == 0) {
            v->why = "no row bounds the primal simplex's edge (unbounded)";
            return CB_LP_FAILED;
        }
        int r = w->cand[harris(w->room, w->rate, count, FEASIBILITY_TOL)];
        for (int j = 0; j < d; ++j) {
            double s = 0.0;
            for (int l = 0; l < d; ++l)
                s += v->Gs[(size_t)r * d + l] * w->inv[(size_t)l * d + j];
            w->alpha[j] = s;
        }
        replace(v, i, r, w->alpha);
        if (!v->has_inverse)
            return CB_LP_FAILED;
    }
    v->why = "the pivot limit ran out";
    return CB_LP_FAILED;
}

/* x = x0 + Q y over {A x = b} (Householder QR of A^T, Q the null space's orthonormal basis): x0 into
   w->x0, Q^T c into w->cy, G Q into w->Gs, h - G x0 into w->hs. 0 when A is rank deficient. */
static int eliminate(const cb_lp_problem *lp, workspace *w)
{
    int m = lp->m, n = lp->n, k = lp->k, d = n - k;
    if (k == 0) {
        memset(w->x0, 0, sizeof(double) * (size_t)n);
        memcpy(w->cy, lp->c, sizeof(double) * (size_t)n);
        if (m > 0) {
            memcpy(w->Gs, lp->G, sizeof(double) * (size_t)m * (size_t)n);
            memcpy(w->hs, lp->h, sizeof(double) * (size_t)m);
        }
        return 1;
    }
    if (k > n)
        return 0;
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < k; ++j)
            w->qa[(size_t)i * k + j] = lp->A[(size_t)j * n + i];
    cb_householder_qr(w->qa, n, k, w->tau);
    double low = INFINITY, top = 0.0;
    for (int j = 0; j < k; ++j) {
        double r = fabs(w->qa[(size_t)j * k + j]);
        low = r < low ? r : low;
        top = r > top ? r : top;
    }
    if (!(low > 1e-13 * (top > 1.0 ? top : 1.0)))
        return 0;
    cb_householder_q(w->qa, n, k, w->tau, w->q);
    for (int i = 0; i < k; ++i) { /* R^T z = b */
        double s = lp->b[i];
        for (int j = 0; j < i; ++j)
            s -= w->qa[(size_t)j * k + i] * w->z[j];
        w->z[i] = s / w->qa[(size_t)i * k + i];
    }
    for (int i = 0; i < n; ++i) {
        double s = 0.0;
        for (int j = 0; j < k; ++j)
            s += w->q[(size_t)i * n + j] * w->z[j];
        w->x0[i] = s;
    }
    for (int j = 0; j < d; ++j) {
        double s = 0.0;
        for (int i = 0; i < n; ++i)
            s += w->q[(size_t)i * n + k + j] * lp->c[i];
        w->cy[j] = s;
    }
    for (int r = 0; r < m; ++r) {
        const double *g = lp->G + (size_t)r * n;
        for (int j = 0; j < d; ++j) {
            double s = 0.0;
            for (int i = 0; i < n; ++i)
                s += g[i] * w->q[(size_t)i * n + k + j];
            w->Gs[(size_t)r * d + j] = s;
        }
        w->hs[r] = lp->h[r] - dot(g, w->x0, n);
    }
    return 1;
}

/* 1 when candidate rows name d distinct, non-flat rows of G (the caller checks that they are nonsingular). */
static int warm_basis(const int *rows, int count, int m, int d, const int *flat, int *mark)
{
    int ok = count == d;
    for (int i = 0; ok && i < count; ++i)
        ok = rows[i] >= 0 && rows[i] < m && !flat[rows[i]];
    for (int i = 0; ok && i < count; ++i) {
        ok = !mark[rows[i]];
        mark[rows[i]] = 1;
    }
    for (int i = 0; i < count; ++i)
        if (rows[i] >= 0 && rows[i] < m)
            mark[rows[i]] = 0;
    return ok;
}

/* The rescue's change of variables (docs/method.md §5, "dense simplex": an ill-conditioned LP): the scaled
   rows Gs (m x d, flat rows zero) = W R by Householder QR, W with orthonormal columns, and the LP solved in
   w = R y: rows W w <= hs (each W_r w - hs_r = Gs_r y - hs_r, so the tolerances keep their meaning in the
   original rows), cost R^-T c_y. A basis' matrix W_B = Gs_B R^-1 is as well conditioned as the sampled
   rows' geometry allows (for the poly-N bases the monomial coefficients' scale, where Gs_B's inverse exceeds
   MAX_INVERSE, is gone from it). W into w->Gs, R^-T c_y into w->cy (R and the reflectors stay in w->qr);
   0 when R is singular. */
static int precondition(workspace *w, int m, int d)
{
    for (int r = 0; r < m; ++r)
        for (int j = 0; j < d; ++j)
            w->qr[(size_t)r * d + j] = w->flat[r] ? 0.0 : w->Gs[(size_t)r * d + j];
    if (m < d)
        return 0;
    cb_householder_qr(w->qr, m, d, w->rtau);
    double top = 0.0, low = INFINITY;
    for (int j = 0; j < d; ++j) {
        double r = fabs(w->qr[(size_t)j * d + j]);
        top = r > top ? r : top;
        low = r < low ? r : low;
    }
    if (!(low > 1e-300 && low > 1e-15 * top))
        return 0;
    /* W = H_0 ... H_{d-1} [I_d; 0], column by column */
    for (int c = 0; c < d; ++c) {
        for (int r = 0; r < m; ++r)
            w->Gs[(size_t)r * d + c] = r == c ? 1.0 : 0.0;
        for (int j = c; j >= 0; --j) { /* (H_j leaves column c alone for j > c: its rows j.. are zero there) */
            if (w->rtau[j] == 0.0)
                continue;
            double t = w->Gs[(size_t)j * d + c];
            for (int r = j + 1; r < m; ++r)
                t += w->qr[(size_t)r * d + j] * w->Gs[(size_t)r * d + c];
            t *= w->rtau[j];
            w->Gs[(size_t)j * d + c] -= t;
            for (int r = j + 1; r < m; ++r)
                w->Gs[(size_t)r * d + c] -= t * w->qr[(size_t)r * d + j];
        }
    }
    for (int i = 0; i < d; ++i) { /* R^T c_w = c_y (forward substitution) */
        double t = w->cy[i];
        for (int j = 0; j < i; ++j)
            t -= w->qr[(size_t)j * d + i] * w->cy[j];
        w->cy[i] = t / w->qr[(size_t)i * d + i];
    }
    return 1;
}

/* y = R^-1 w in place (back substitution on the rescue's R, in w->qr). */
static void unprecondition(workspace *w, int d)
{
    for (int i = d - 1; i >= 0; --i) {
        double t = w->y[i];
        for (int j = i + 1; j < d; ++j)
            t -= w->qr[(size_t)i * d + j] * w->y[j];
        w->y[i] = t / w->qr[(size_t)i * d + i];
    }
}

/* The starts of dense_lp.py's solve on the scaled LP in v: the warm start from the first nonsingular candidate
   (else, or when it stalls, the cold start), the shifted cost's dual simplex, the primal simplex back to the
   true cost and the confirming dual simplex; a box row in the final basis makes it FAILED. *spent: the
   pivots of abandoned starts. */
static int simplex(vertex *v, workspace *w, const cb_lp_bases *bases, int limit, int *spent)
{
    int m = v->m, d = v->d, warm = 0, status = CB_LP_FAILED;
    for (int j = 0; j < d; ++j)
        w->box_sign[j] = w->cy[j] > 0.0 ? -1.0 : 1.0; /* the row box_sign_j e_j: multiplier |c_j| >= 0 */
    memset(w->mark, 0, sizeof(int) * (size_t)m);
    for (int i = 0; bases != NULL && i < bases->count && !warm; ++i) {
        const int *rows = bases->rows + bases->start[i];
        int count = bases->start[i + 1] - bases->start[i];
        if (count < 0 || !warm_basis(rows, count, m, d, w->flat, w->mark))
            continue;
        vertex_init(v, rows);
        warm = refresh(v, w->cy);
    }
    *spent = 0;
    for (int start = warm ? 0 : 1; start < 2; ++start) {
        int budget = limit;
        if (start == 1) { /* the cold start: box rows +-y_j <= big, their signs making lambda >= 0 */
            for (int j = 0; j < d; ++j)
                w->B[j] = -1 - j;
            vertex_init(v, w->B);
            if (!refresh(v, w->cy))
                return CB_LP_FAILED;
        } else if (SHIFTED_PIVOTS + 4 * d < limit) {
            budget = SHIFTED_PIVOTS + 4 * d; /* then a cold start is cheaper */
        }
        int shifted = shifted_cost(v, w->cost);
        status = dual_simplex(v, shifted ? w->cost : w->cy, budget);
        if (status == CB_LP_OPTIMAL && shifted) { /* back to the true cost from the shifted one's optimum */
            status = primal_simplex(v, w->cy, budget);
            if (status == CB_LP_OPTIMAL) /* (confirms primal feasibility with a fresh inverse) */
                status = dual_simplex(v, w->cy, budget);
        }
        if (status != CB_LP_FAILED)
            break;
        *spent += v->pivots;
        v->pivots = 0;
    }
    int boxed = 0;
    for (int j = 0; j < d; ++j)
        boxed |= w->B[j] < 0;
    if (status == CB_LP_OPTIMAL && boxed) {
        v->why = "a box row binds at the optimum (unbounded, or an unpinned face)";
        return CB_LP_FAILED;
    }
    return status;
}

static cb_status invalid(char *reason, size_t reason_size, const char *text)
{
    cb_set_reason(reason, reason_size, text);
    return CB_EINVAL;
}

static void decide(cb_lp_result *result, int status, int pivots, char *reason, size_t reason_size,
                   const char *why)
{
    result->status = status;
    result->pivots = pivots;
    cb_set_reason(reason, reason_size, status == CB_LP_FAILED ? why : "");
}

/* dense_lp.py's solve: eliminate, scale, the warm start (else, or when it stalls, the cold start), the
   shifted cost's dual simplex, the primal simplex back to the true cost and the confirming dual simplex; when
   that fails, the same again in orthonormalised variables (precondition: docs/method.md §5, "dense simplex"). */
cb_status cb_lp_solve(const cb_lp_problem *lp, const cb_lp_bases *bases, int max_pivots, void *workspace_block,
                      size_t workspace_size, cb_lp_result *result, char *reason, size_t reason_size)
{
    workspace w;
    if (lp == NULL || result == NULL || result->x == NULL || result->basis == NULL)
        return invalid(reason, reason_size, "lp, result, result->x and result->basis must not be NULL");
    if (lp->m < 0 || lp->n < 1 || lp->k < 0 || lp->m > MAX_ROWS || lp->n > MAX_COLUMNS || lp->k > MAX_COLUMNS)
        return invalid(reason, reason_size, "the sizes need 0 <= m <= 2^22, 1 <= n <= 4096, 0 <= k <= 4096");
    if (lp->c == NULL || (lp->m > 0 && (lp->G == NULL || lp->h == NULL)) || (lp->k > 0 && (lp->A == NULL || lp->b == NULL)))
        return invalid(reason, reason_size, "c, G, h (m > 0) and A, b (k > 0) must not be NULL");
    if (bases != NULL && (bases->count < 0 || (bases->count > 0 && (bases->start == NULL || bases->rows == NULL))))
        return invalid(reason, reason_size, "bases: count >= 0, start and rows not NULL");
    size_t need = cb_lp_workspace_size(lp->m, lp->n, lp->k);
    if (workspace_block == NULL || workspace_size < need || (uintptr_t)workspace_block % sizeof(double) != 0) {
        cb_set_reason(reason, reason_size, "the workspace is smaller than cb_lp_workspace_size or not 8-byte aligned");
        return CB_ENOSPACE;
    }
    layout(lp->m, lp->n, lp->k, &w, (char *)workspace_block);
    int m = lp->m, n = lp->n, d = n - lp->k;
    result->basis_size = 0;
    result->preconditioned = 0;
    if (!eliminate(lp, &w)) {
        decide(result, CB_LP_FAILED, 0, reason, reason_size, "the equality rows are rank deficient");
        return CB_OK;
    }
    double nmax = 0.0, hmax = 0.0;
    for (int r = 0; r < m; ++r) {
        double s = 0.0;
        for (int j = 0; j < d; ++j)
            s += w.Gs[(size_t)r * d + j] * w.Gs[(size_t)r * d + j];
        w.row_m[r] = sqrt(s);
        nmax = w.row_m[r] > nmax ? w.row_m[r] : nmax;
    }
    int infeasible = 0;
    for (int r = 0; r < m; ++r) {
        w.flat[r] = w.row_m[r] <= 1e-14 * (nmax > 1.0 ? nmax : 1.0);
        if (w.flat[r]) { /* 0 <= h_r < 0: no x meets row r; else the row can never be violated */
            infeasible |= w.hs[r] < -FEASIBILITY_TOL;
            w.hs[r] = 1.0;
        } else {
            for (int j = 0; j < d; ++j)
                w.Gs[(size_t)r * d + j] /= w.row_m[r];
            w.hs[r] /= w.row_m[r];
        }
        hmax = fabs(w.hs[r]) > hmax ? fabs(w.hs[r]) : hmax;
    }
    if (infeasible) {
        decide(result, CB_LP_INFEASIBLE, 0, reason, reason_size, "");
        return CB_OK;
    }
    if (d == 0) {
        memcpy(result->x, w.x0, sizeof(double) * (size_t)n);
        decide(result, CB_LP_OPTIMAL, 0, reason, reason_size, "");
        return CB_OK;
    }
    int limit = max_pivots >= 0 ? max_pivots : 50 + 10 * (m + d), spent = 0;
    vertex v = {m, d, w.Gs, w.hs, w.box_sign, BOX * (1.0 + hmax), &w, 0, 0, 0, ""};
    int status = simplex(&v, &w, bases, limit, &spent);
    if (status == CB_LP_FAILED) { /* the rescue: the same starts in orthonormalised variables (precondition) */
        const char *why = v.why;
        spent += v.pivots;
        v.pivots = 0;
        if (precondition(&w, m, d)) {
            int more = 0;
            result->preconditioned = 1;
            status = simplex(&v, &w, bases, limit, &more);
            spent += more;
            if (status == CB_LP_OPTIMAL)
                unprecondition(&w, d);
        } else {
            v.why = why;
        }
    }
    if (status == CB_LP_OPTIMAL) {
        for (int i = 0; i < n; ++i) {
            double s = 0.0;
            if (lp->k == 0) {
                result->x[i] = w.y[i];
                continue;
            }
            for (int j = 0; j < d; ++j)
                s += w.q[(size_t)i * n + lp->k + j] * w.y[j];
            result->x[i] = w.x0[i] + s;
        }
    }
    result->basis_size = d;
    memcpy(result->basis, w.B, sizeof(int) * (size_t)d);
    decide(result, status, spent + v.pivots, reason, reason_size, v.why);
    return CB_OK;
}
