/* The bounded dense dual simplex (see cb_lp_bounded.h; the LP of the impossible-stop proof, docs/limits.md
   "no shaped stop", docs/method.md §3 and §5).

   Notation. Rows 0 .. m-1 are G's (scaled to unit norm), rows m .. m+k-1 A's (likewise). The basis holds every
   equality row, some inequality rows and, for every other column j, one of its bounds (at_upper[j]). The kernel
   K has the basis' rows (rk[0 .. kn)) and the columns not at a bound (ck[0 .. kn)): K[a][b] = Gs[rk[a]][ck[b]];
   M = K^-1 is stored with leading dimension n, M[b][a] (rows of M are K's columns). Then

       x_N = their bounds,  x_F = M (h_K - G_KN x_N),  lambda_K = -M^T c_F,  d = c + G_K^T lambda_K,

   the multiplier of column j's bound row being |d_j| (d_j >= 0 at a lower bound, <= 0 at an upper one). */
#include "cb_lp_bounded.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "cb_linalg.h"

#define PRIMAL_TOL 1e-9    /* a row (unit norm) or bound counts as met when violated by at most this ... */
#define ROUNDING 1e-14     /* ... + this x max |x| */
#define DUAL_TOL 1e-11     /* Harris's tolerance on the multipliers, x max(1, max |c|) */
#define PIVOT_TOL 1e-10    /* entries of the pivot row below this do not count in the ratio test */
#define ARTIFICIAL 1e7     /* artificial bounds for infinite ones: this x (1 + the largest finite bound or |h|) */
#define MAX_INVERSE 1e12   /* a kernel whose inverse has a larger entry counts as singular */
#define REFACTOR 40        /* kernel updates between fresh inversions */
#define PERTURB 1e-9       /* the costs' perturbation against dual degeneracy, x (1 + |c_j|) x max(1, max |c|) */
#define GOLDEN 0.6180339887498949 /* spreads the perturbations over [1, 2) x PERTURB */
#define STALL 30           /* pivots without a rise of the dual objective before the costs are perturbed again */
#define MAX_ROWS (1 << 22)
#define MAX_COLUMNS 4096

typedef struct {
    double ratio, rate, room, range;
    int index; /* >= 0: column at a bound; < 0: -1 - position of an inequality row of K */
} candidate;

typedef struct {
    int m, n, k, R;
    double *Gs, *hs, *norm, *lo, *up, *c, *x, *d, *lamK, *alpha, *rho, *g, *rhs, *p, *M, *Kc, *lu, *inv;
    candidate *cand;
    int *rowpos, *colpos, *at_upper, *artificial, *rk, *ck, *perm, *flat, *flipped;
    int kn, updates, perturbed, rounds;
    double big, cscale;
    const char *why;
} solver;

static size_t layout(int m, int n, int k, solver *s, char *base)
{
    size_t at = 0, R = (size_t)m + (size_t)k, N = (size_t)n;
#define TAKE(field, type, count)                                          \
    do {                                                                  \
        if (base != NULL)                                                 \
            s->field = (type *)(void *)(base + at);                       \
        at += sizeof(type) * (size_t)(count);                             \
        at = (at + sizeof(double) - 1) / sizeof(double) * sizeof(double); \
    } while (0)
    TAKE(Gs, double, R * N);
    TAKE(hs, double, R);
    TAKE(norm, double, R);
    TAKE(lo, double, N);
    TAKE(up, double, N);
    TAKE(c, double, N);
    TAKE(x, double, N);
    TAKE(d, double, N);
    TAKE(lamK, double, N);
    TAKE(alpha, double, N);
    TAKE(rho, double, N);
    TAKE(g, double, N);
    TAKE(rhs, double, N);
    TAKE(p, double, N);
    TAKE(M, double, N * N);
    TAKE(Kc, double, N * N);
    TAKE(lu, double, N * N);
    TAKE(inv, double, N * N);
    TAKE(cand, candidate, 2 * N);
    TAKE(rowpos, int, R);
    TAKE(colpos, int, N);
    TAKE(at_upper, int, N);
    TAKE(artificial, int, N);
    TAKE(rk, int, N);
    TAKE(ck, int, N);
    TAKE(perm, int, N);
    TAKE(flat, int, R);
    TAKE(flipped, int, N);
#undef TAKE
    return at;
}

size_t cb_lpb_workspace_size(int m, int n, int k)
{
    solver s;
    if (m < 0 || n < 1 || k < 0 || k > n || m > MAX_ROWS || n > MAX_COLUMNS)
        return 0;
    return layout(m, n, k, &s, NULL);
}

static double dot(const double *a, const double *b, int n)
{
    double t = 0.0;
    for (int i = 0; i < n; ++i)
        t += a[i] * b[i];
    return t;
}

/* M = K^-1 afresh (LU with partial pivoting); 0 when K is singular or ill-conditioned. */
static int refactor(solver *s)
{
    int kn = s->kn, n = s->n;
    s->updates = 0;
    if (kn == 0)
        return 1;
    for (int a = 0; a < kn; ++a)
        for (int b = 0; b < kn; ++b)
            s->Kc[(size_t)a * kn + b] = s->Gs[(size_t)s->rk[a] * n + s->ck[b]];
    if (!cb_inverse(s->Kc, kn, MAX_INVERSE, s->lu, s->perm, s->inv)) {
        s->why = "the basis' kernel is singular or ill-conditioned (numerical trouble)";
        return 0;
    }
    for (int b = 0; b < kn; ++b)
        memcpy(s->M + (size_t)b * n, s->inv + (size_t)b * kn, sizeof(double) * (size_t)kn);
    return 1;
}

/* x from the basis: nonbasic columns at their bounds, x_F = M (h_K - G_KN x_N). */
static void primal(solver *s)
{
    int n = s->n, kn = s->kn;
    for (int j = 0; j < n; ++j)
        s->x[j] = s->colpos[j] >= 0 ? 0.0 : s->at_upper[j] ? s->up[j] : s->lo[j];
    for (int a = 0; a < kn; ++a)
        s->rhs[a] = s->hs[s->rk[a]] - dot(s->Gs + (size_t)s->rk[a] * n, s->x, n);
    for (int b = 0; b < kn; ++b)
        s->x[s->ck[b]] = dot(s->M + (size_t)b * n, s->rhs, kn);
}

/* lambda_K = -M^T c_F and d = c + G_K^T lambda_K (0 on the kernel's columns). */
static void dual(solver *s)
{
    int n = s->n, kn = s->kn;
    for (int a = 0; a < kn; ++a)
        s->lamK[a] = 0.0;
    for (int b = 0; b < kn; ++b) {
        double cb = s->c[s->ck[b]];
        const double *row = s->M + (size_t)b * n;
        if (cb != 0.0)
            for (int a = 0; a < kn; ++a)
                s->lamK[a] -= cb * row[a];
    }
    memcpy(s->d, s->c, sizeof(double) * (size_t)n);
    for (int a = 0; a < kn; ++a) {
        const double *row = s->Gs + (size_t)s->rk[a] * n;
        double l = s->lamK[a];
        if (l != 0.0)
            for (int j = 0; j < n; ++j)
                s->d[j] += l * row[j];
    }
    for (int b = 0; b < kn; ++b)
        s->d[s->ck[b]] = 0.0;
}

static int by_ratio(const void *pa, const void *pb)
{
    const candidate *a = pa, *b = pb;
    if (a->ratio != b->ratio)
        return a->ratio < b->ratio ? -1 : 1;
    return a->index < b->index ? -1 : a->index > b->index;
}

/* M for K with row r and column j added (bordering): p = M u (u: column j on K's rows), q = alpha (row r's
   entries times M), pivot s = rho_j = w - q.u. */
static void kernel_add(solver *s, int r, int j, double pivot)
{
    int n = s->n, kn = s->kn;
    for (int b = 0; b < kn; ++b) {
        double t = 0.0;
        const double *row = s->M + (size_t)b * n;
        for (int a = 0; a < kn; ++a)
            t += row[a] * s->Gs[(size_t)s->rk[a] * n + j];
        s->p[b] = t;
    }
    for (int b = 0; b < kn; ++b) {
        double *row = s->M + (size_t)b * n, f = s->p[b] / pivot;
        for (int a = 0; a < kn; ++a)
            row[a] += f * s->alpha[a];
        row[kn] = -f;
    }
    for (int a = 0; a < kn; ++a)
        s->M[(size_t)kn * n + a] = -s->alpha[a] / pivot;
    s->M[(size_t)kn * n + kn] = 1.0 / pivot;
    s->rk[kn] = r, s->ck[kn] = j;
    s->rowpos[r] = kn, s->colpos[j] = kn;
    s->kn = kn + 1;
}

/* M for K with the row at position a0 replaced by row r (Sherman-Morrison; pivot alpha[a0]). */
static void kernel_replace_row(solver *s, int a0, int r)
{
    int n = s->n, kn = s->kn;
    double pivot = s->alpha[a0];
    for (int b = 0; b < kn; ++b) {
        double *row = s->M + (size_t)b * n, f = row[a0] / pivot;
        for (int a = 0; a < kn; ++a)
            row[a] -= f * s->alpha[a];
        row[a0] = f;
    }
    s->rowpos[s->rk[a0]] = -1;
    s->rk[a0] = r, s->rowpos[r] = a0;
}

/* M for K with column j' (nonbasic) in place of the column at position b0 (pivot p[b0], p = M u'). */
static void kernel_replace_column(solver *s, int b0, int j2)
{
    int n = s->n, kn = s->kn;
    for (int b = 0; b < kn; ++b) {
        double t = 0.0;
        const double *row = s->M + (size_t)b * n;
        for (int a = 0; a < kn; ++a)
            t += row[a] * s->Gs[(size_t)s->rk[a] * n + j2];
        s->p[b] = t;
    }
    double pivot = s->p[b0], *top = s->M + (size_t)b0 * n;
    for (int a = 0; a < kn; ++a)
        top[a] /= pivot;
    for (int b = 0; b < kn; ++b) {
        if (b == b0)
            continue;
        double *row = s->M + (size_t)b * n, f = s->p[b];
        for (int a = 0; a < kn; ++a)
            row[a] -= f * top[a];
    }
    s->colpos[s->ck[b0]] = -1;
    s->ck[b0] = j2, s->colpos[j2] = b0;
}

/* M for K without the row at position a0 and the column at position b0 (pivot M[b0][a0]); the last row and
   column move into the holes. */
static void kernel_remove(solver *s, int a0, int b0)
{
    int n = s->n, kn = s->kn, last = kn - 1;
    double pivot = s->M[(size_t)b0 * n + a0];
    const double *top = s->M + (size_t)b0 * n;
    for (int b = 0; b < kn; ++b) {
        if (b == b0)
            continue;
        double *row = s->M + (size_t)b * n, f = row[a0] / pivot;
        for (int a = 0; a < kn; ++a)
            row[a] -= f * top[a];
    }
    if (b0 != last)
        memcpy(s->M + (size_t)b0 * n, s->M + (size_t)last * n, sizeof(double) * (size_t)kn);
    if (a0 != last)
        for (int b = 0; b < last; ++b)
            s->M[(size_t)b * n + a0] = s->M[(size_t)b * n + last];
    s->rowpos[s->rk[a0]] = -1;
    s->colpos[s->ck[b0]] = -1;
    if (a0 != last)
        s->rk[a0] = s->rk[last], s->rowpos[s->rk[a0]] = a0;
    if (b0 != last)
        s->ck[b0] = s->ck[last], s->colpos[s->ck[b0]] = b0;
    s->kn = last;
}

/* Perturbs the costs of the columns at a bound by [1, 2) x scale x (1 + |c_j|) x max(1, max |c|), up at a
   lower bound and down at an upper one (their multipliers grow: the basis stays dual feasible). */
static void perturb(solver *s, double scale)
{
    for (int j = 0; j < s->n; ++j)
        if (s->colpos[j] < 0)
            s->c[j] += (s->at_upper[j] ? -scale : scale) * (1.0 + fabs(s->c[j])) * s->cscale *
                       (1.0 + fmod((double)(j + 7 * s->rounds) * GOLDEN, 1.0));
    s->perturbed = 1;
    s->rounds += 1;
}

static cb_status invalid(char *reason, size_t reason_size, const char *text)
{
    cb_set_reason(reason, reason_size, text);
    return CB_EINVAL;
}

static void finish(const solver *s, const cb_lpb_problem *lp, cb_lpb_result *result, int status, char *reason,
                   size_t reason_size)
{
    result->status = status;
    result->objective = status == CB_LPB_OPTIMAL ? dot(lp->c, s->x, s->n) : NAN;
    if (status == CB_LPB_OPTIMAL) {
        memcpy(result->x, s->x, sizeof(double) * (size_t)s->n);
        if (result->lam != NULL)
            for (int i = 0; i < s->m; ++i)
                result->lam[i] = s->rowpos[i] >= 0 ? s->lamK[s->rowpos[i]] / s->norm[i] : 0.0;
        if (result->nu != NULL)
            for (int i = 0; i < s->k; ++i)
                result->nu[i] = s->rowpos[s->m + i] >= 0 ? s->lamK[s->rowpos[s->m + i]] / s->norm[s->m + i] : 0.0;
        if (result->reduced != NULL)
            memcpy(result->reduced, s->d, sizeof(double) * (size_t)s->n);
    }
    cb_set_reason(reason, reason_size, status == CB_LPB_OPTIMAL ? "" : s->why);
}

/* Scales the rows, sets the bounds (artificial ones for infinite), the first kernel (the equality rows on
   columns picked by Gaussian elimination with complete pivoting) and every other column at the bound its
   reduced cost asks (dual feasible). Returns a verdict < 0 to go on, else the LP's verdict. */
static int start(solver *s, const cb_lpb_problem *lp)
{
    int m = s->m, n = s->n, k = s->k, R = s->R;
    double top = 0.0, cmax = 0.0;
    for (int i = 0; i < R; ++i) {
        const double *src = i < m ? lp->G + (size_t)i * n : lp->A + (size_t)(i - m) * n;
        double *dst = s->Gs + (size_t)i * n, t = 0.0, rhs = i < m ? lp->h[i] : lp->b[i - m];
        for (int j = 0; j < n; ++j)
            t += src[j] * src[j];
        t = sqrt(t);
        if (!isfinite(t) || !isfinite(rhs)) {
            s->why = "G, h, A or b has an entry that is not finite";
            return CB_LPB_NUMERICAL;
        }
        s->flat[i] = !(t > 1e-300);
        s->norm[i] = s->flat[i] ? 1.0 : t;
        for (int j = 0; j < n; ++j)
            dst[j] = src[j] / s->norm[i];
        s->hs[i] = rhs / s->norm[i];
        s->rowpos[i] = -1;
        if (s->flat[i] && (i < m ? rhs < -PRIMAL_TOL : fabs(rhs) > PRIMAL_TOL)) {
            s->why = "a zero row with an unmet right-hand side (infeasible)";
            return CB_LPB_INFEASIBLE;
        }
        if (i < m && fabs(s->hs[i]) > top)
            top = fabs(s->hs[i]);
    }
    for (int j = 0; j < n; ++j) {
        double l = lp->lower ? lp->lower[j] : -HUGE_VAL, u = lp->upper ? lp->upper[j] : HUGE_VAL;
        if (isnan(l) || isnan(u) || l > u || l == HUGE_VAL || u == -HUGE_VAL || !isfinite(lp->c[j])) {
            s->why = l > u ? "a lower bound above its upper bound (infeasible)" : "a bound or cost is NaN, or infinite on the wrong side";
            return l > u ? CB_LPB_INFEASIBLE : CB_LPB_NUMERICAL;
        }
        if (isfinite(l) && fabs(l) > top)
            top = fabs(l);
        if (isfinite(u) && fabs(u) > top)
            top = fabs(u);
        s->c[j] = lp->c[j];
        if (fabs(lp->c[j]) > cmax)
            cmax = fabs(lp->c[j]);
    }
    s->big = ARTIFICIAL * (1.0 + top);
    s->cscale = cmax > 1.0 ? cmax : 1.0;
    for (int j = 0; j < n; ++j) {
        double l = lp->lower ? lp->lower[j] : -HUGE_VAL, u = lp->upper ? lp->upper[j] : HUGE_VAL;
        s->artificial[j] = (isfinite(l) ? 0 : 1) | (isfinite(u) ? 0 : 2);
        s->lo[j] = isfinite(l) ? l : -s->big;
        s->up[j] = isfinite(u) ? u : s->big;
        if (s->lo[j] > s->up[j]) /* one finite bound beyond the artificial box */
            s->lo[j] = (s->artificial[j] & 1) ? s->up[j] - s->big : s->lo[j],
            s->up[j] = (s->artificial[j] & 2) ? s->lo[j] + s->big : s->up[j];
        s->colpos[j] = -1;
    }
    /* the equality rows on k columns: complete pivoting on a copy */
    s->kn = 0;
    int rows = 0;
    for (int i = 0; i < k; ++i)
        if (!s->flat[m + i])
            memcpy(s->lu + (size_t)rows++ * n, s->Gs + (size_t)(m + i) * n, sizeof(double) * (size_t)n);
    for (int i = 0, q = 0; i < k; ++i) {
        if (s->flat[m + i])
            continue;
        s->rk[q] = m + i, s->rowpos[m + i] = q;
        ++q;
    }
    for (int step = 0; step < rows; ++step) {
        int br = -1, bc = -1;
        double best = 0.0;
        for (int r = step; r < rows; ++r)
            for (int j = 0; j < n; ++j)
                if (s->colpos[j] < 0 && fabs(s->lu[(size_t)r * n + j]) > best)
                    best = fabs(s->lu[(size_t)r * n + j]), br = r, bc = j;
        if (!(best > 1e-12)) {
            s->why = "the equality rows are rank deficient";
            return CB_LPB_NUMERICAL;
        }
        if (br != step) {
            for (int j = 0; j < n; ++j) {
                double t = s->lu[(size_t)br * n + j];
                s->lu[(size_t)br * n + j] = s->lu[(size_t)step * n + j];
                s->lu[(size_t)step * n + j] = t;
            }
        }
        s->colpos[bc] = step, s->ck[step] = bc;
        for (int r = step + 1; r < rows; ++r) {
            double f = s->lu[(size_t)r * n + bc] / s->lu[(size_t)step * n + bc];
            for (int j = 0; j < n; ++j)
                s->lu[(size_t)r * n + j] -= f * s->lu[(size_t)step * n + j];
        }
    }
    s->kn = rows;
    if (!refactor(s))
        return CB_LPB_NUMERICAL;
    dual(s);
    for (int j = 0; j < n; ++j) {
        if (s->colpos[j] >= 0)
            continue;
        double tol = DUAL_TOL * s->cscale;
        if (s->d[j] > tol)
            s->at_upper[j] = 0;
        else if (s->d[j] < -tol)
            s->at_upper[j] = 1;
        else if (s->artificial[j] == 1) /* no cost: the finite bound, else the one nearer 0 */
            s->at_upper[j] = 1;
        else if (s->artificial[j] == 2 || s->artificial[j] == 3)
            s->at_upper[j] = 0;
        else
            s->at_upper[j] = fabs(s->up[j]) < fabs(s->lo[j]);
    }
    perturb(s, PERTURB);
    return -1;
}

/* The dual simplex of cb_lp_bounded.h. */
cb_status cb_lpb_solve(const cb_lpb_problem *lp, int max_iterations, void *workspace, size_t workspace_size,
                       cb_lpb_result *result, char *reason, size_t reason_size)
{
    solver s;
    if (lp == NULL || result == NULL || result->x == NULL)
        return invalid(reason, reason_size, "lp, result and result->x must not be NULL");
    if (lp->m < 0 || lp->n < 1 || lp->k < 0 || lp->k > lp->n || lp->m > MAX_ROWS || lp->n > MAX_COLUMNS)
        return invalid(reason, reason_size, "the sizes need 0 <= m <= 2^22, 1 <= n <= 4096, 0 <= k <= n");
    if (lp->c == NULL || (lp->m > 0 && (lp->G == NULL || lp->h == NULL)) || (lp->k > 0 && (lp->A == NULL || lp->b == NULL)))
        return invalid(reason, reason_size, "c, G, h (m > 0) and A, b (k > 0) must not be NULL");
    size_t need = cb_lpb_workspace_size(lp->m, lp->n, lp->k);
    if (workspace == NULL || need == 0 || workspace_size < need || (uintptr_t)workspace % sizeof(double) != 0) {
        cb_set_reason(reason, reason_size, "the workspace is smaller than cb_lpb_workspace_size or not 8-byte aligned");
        return CB_ENOSPACE;
    }
    memset(&s, 0, sizeof s);
    layout(lp->m, lp->n, lp->k, &s, (char *)workspace);
    s.m = lp->m, s.n = lp->n, s.k = lp->k, s.R = lp->m + lp->k;
    s.why = "";
    result->iterations = result->flips = 0;
    int status = start(&s, lp), n = s.n, m = s.m, limit = max_iterations >= 0 ? max_iterations : 50 + 10 * (m + n);
    int stalled = 0;
    double best = -HUGE_VAL;
    while (status < 0) {
        primal(&s);
        /* the entering row: the largest violation of a row of G not in the basis or of a kernel column's bound */
        double xmax = 0.0, worst = 0.0;
        int enter = -1, side = 0; /* enter >= 0: row; enter < -1 ... : -2 - column (side +1 upper, -1 lower) */
        for (int j = 0; j < n; ++j)
            xmax = fabs(s.x[j]) > xmax ? fabs(s.x[j]) : xmax;
        double tol = PRIMAL_TOL + ROUNDING * xmax;
        for (int i = 0; i < m; ++i) {
            if (s.rowpos[i] >= 0 || s.flat[i])
                continue;
            double v = dot(s.Gs + (size_t)i * n, s.x, n) - s.hs[i];
            if (v > worst || v != v)
                worst = v, enter = i;
        }
        for (int b = 0; b < s.kn; ++b) {
            int j = s.ck[b];
            double over = s.x[j] - s.up[j], under = s.lo[j] - s.x[j];
            if (over > worst)
                worst = over, enter = -2 - j, side = 1;
            if (under > worst)
                worst = under, enter = -2 - j, side = -1;
        }
        if (worst != worst) {
            s.why = "a row's violation is NaN (numerical trouble)";
            status = CB_LPB_NUMERICAL;
            break;
        }
        if (!(worst > tol)) {
            if (s.updates > 0) { /* confirm with a fresh inverse */
                if (!refactor(&s))
                    status = CB_LPB_NUMERICAL;
                continue;
            }
            if (s.perturbed) { /* the true costs on the perturbed problem's optimal basis: its multipliers */
                memcpy(s.c, lp->c, sizeof(double) * (size_t)n);
                s.perturbed = 0;
            }
            dual(&s);
            status = CB_LPB_OPTIMAL;
            for (int j = 0; j < n; ++j)
                if (s.colpos[j] < 0 && (s.artificial[j] & (s.at_upper[j] ? 2 : 1))) {
                    s.why = "an artificial bound binds at the optimum (unbounded)";
                    status = CB_LPB_UNBOUNDED;
                }
            break;
        }
        if (result->iterations >= limit) {
            s.why = "the iteration limit ran out";
            status = CB_LPB_ITERATION_LIMIT;
            break;
        }
        dual(&s);
        { /* anti-cycling: the dual objective (c.x at a dual feasible basis) must rise; when it stalls, the costs
             of the columns at a bound are perturbed again, ten times more each round */
            double value = dot(s.c, s.x, n);
            if (value > best + 1e-13 * (1.0 + fabs(best)))
                best = value, stalled = 0;
            else if (++stalled >= STALL) {
                perturb(&s, PERTURB * pow(10.0, s.rounds < 4 ? s.rounds : 4));
                dual(&s);
                best = dot(s.c, s.x, n), stalled = 0;
            }
        }
        /* the entering normal g and alpha = M^T g_F (its coefficients on K's rows), rho = g - G_K^T alpha */
        int kn = s.kn;
        if (enter >= 0)
            memcpy(s.g, s.Gs + (size_t)enter * n, sizeof(double) * (size_t)n);
        else {
            memset(s.g, 0, sizeof(double) * (size_t)n);
            s.g[-2 - enter] = side;
        }
        for (int a = 0; a < kn; ++a)
            s.alpha[a] = 0.0;
        for (int b = 0; b < kn; ++b) {
            double gb = s.g[s.ck[b]];
            const double *row = s.M + (size_t)b * n;
            if (gb != 0.0)
                for (int a = 0; a < kn; ++a)
                    s.alpha[a] += gb * row[a];
        }
        memcpy(s.rho, s.g, sizeof(double) * (size_t)n);
        for (int a = 0; a < kn; ++a) {
            const double *row = s.Gs + (size_t)s.rk[a] * n;
            double f = s.alpha[a];
            if (f != 0.0)
                for (int j = 0; j < n; ++j)
                    s.rho[j] -= f * row[j];
        }
        /* the long-step ratio test: breakpoints of the entering multiplier t where a basis multiplier reaches 0 */
        int count = 0;
        for (int j = 0; j < n; ++j) {
            if (s.colpos[j] >= 0)
                continue;
            double D = s.at_upper[j] ? 1.0 : -1.0, rate = D * s.rho[j], room = -D * s.d[j];
            if (rate > PIVOT_TOL) {
                candidate *cd = s.cand + count++;
                cd->room = room > 0.0 ? room : 0.0, cd->rate = rate, cd->ratio = cd->room / rate, cd->index = j;
                cd->range = s.artificial[j] ? HUGE_VAL : s.up[j] - s.lo[j];
            }
        }
        for (int a = 0; a < kn; ++a) {
            if (s.rk[a] >= m || !(s.alpha[a] > PIVOT_TOL))
                continue;
            candidate *cd = s.cand + count++;
            cd->room = s.lamK[a] > 0.0 ? s.lamK[a] : 0.0, cd->rate = s.alpha[a], cd->ratio = cd->room / cd->rate;
            cd->index = -1 - a, cd->range = HUGE_VAL;
        }
        if (count == 0) {
            s.why = "a violated row no basis change can meet: a dual ray (infeasible)";
            status = CB_LPB_INFEASIBLE;
            break;
        }
        qsort(s.cand, (size_t)count, sizeof(candidate), by_ratio);
        double slope = worst;
        int first = 0, flips = 0;
        while (first < count && slope - s.cand[first].rate * s.cand[first].range > tol) {
            slope -= s.cand[first].rate * s.cand[first].range;
            s.flipped[flips++] = s.cand[first].index;
            ++first;
        }
        if (first == count) {
            s.why = "a violated row that flipping every bound cannot meet: a dual ray (infeasible)";
            status = CB_LPB_INFEASIBLE;
            break;
        }
        /* Harris: among the remaining breakpoints within tolerance of the first, the largest rate leaves */
        double bound = HUGE_VAL, dtol = DUAL_TOL * s.cscale;
        for (int q = first; q < count; ++q) {
            double r = (s.cand[q].room + dtol) / s.cand[q].rate;
            bound = r < bound ? r : bound;
        }
        int leave = first;
        for (int q = first; q < count; ++q)
            if (s.cand[q].ratio <= bound && s.cand[q].rate > s.cand[leave].rate)
                leave = q;
        for (int f = 0; f < flips; ++f)
            s.at_upper[s.flipped[f]] ^= 1;
        result->flips += flips;
        int out = s.cand[leave].index;
        /* the basis change */
        if (enter >= 0 && out >= 0)
            kernel_add(&s, enter, out, s.rho[out]);
        else if (enter >= 0)
            kernel_replace_row(&s, -1 - out, enter);
        else {
            int j = -2 - enter, b0 = s.colpos[j];
            if (out >= 0)
                kernel_replace_column(&s, b0, out);
            else
                kernel_remove(&s, -1 - out, b0);
            s.at_upper[j] = side > 0;
        }
        result->iterations += 1;
        if (++s.updates >= REFACTOR && !refactor(&s))
            status = CB_LPB_NUMERICAL;
    }
    finish(&s, lp, result, status, reason, reason_size);
    return CB_OK;
}
