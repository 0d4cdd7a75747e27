/* The time-optimal shaping stage's solves (cb_bang_bang.h; docs/method.md §7 and §3, docs/limits.md). The end
   conditions are evaluated in optimal.py's order with numpy's operations (e^{-i w b} as cos, sin of (-w) b, the
   complex product of a real level, numpy's pairwise sum, the quotient by i w as numpy's Smith division), so
   that on the same unknowns the residual is optimal.py's bit for bit. */
#include "cb_bang_bang.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "cb_linalg.h"

#define BREAK_ORDER_TOL 1e-12   /* s: a break may precede the previous one by this much (optimal.py) */
#define STEP_RTOL 1e-15         /* Newton stops at a step below this times max |x| (the xtol optimal.py asks) */
#define HALVINGS 60             /* step halvings tried before Newton gives up on decreasing max |residual| */
#define INTERMEDIATE (1.0 - 1e-6) /* a guess step below this fraction of the peak hides a switch (optimal.py) */

size_t cb_bang_bang_work_size(int n)
{
    size_t m;
    if (n < 1)
        return 0;
    m = (size_t)n;
    /* from a guess: levels n, switches 2 n, e 2 (2 n + 2); holds: signs, durations, held, speed n + 1, ends
       n + 2, Newton x, trial, step, r, r_trial n each and J n^2, the residual's e 2 (n + 1) and speed n + 1 */
    return m * m + 16 * m + 16;
}

/* the term l_j (e_j - e_{j+1}) of the swing row, as numpy's product of a real and a complex number */
static void swing_term(const double *e, const double *levels, int j, double out[2])
{
    double dr = e[2 * j] - e[2 * j + 2], di = e[2 * j + 1] - e[2 * j + 3];
    out[0] = levels[j] * dr - 0.0 * di;
    out[1] = levels[j] * di + 0.0 * dr;
}

/* numpy's pairwise sum of the `count` complex swing terms from `first` (4 accumulators per block of 64) */
static void swing_sum(const double *e, const double *levels, int first, int count, double *rr, double *ri)
{
    double term[2];
    if (count < 4) {
        *rr = -0.0;
        *ri = -0.0;
        for (int j = 0; j < count; ++j) {
            swing_term(e, levels, first + j, term);
            *rr += term[0];
            *ri += term[1];
        }
    } else if (count <= 64) {
        double r[8];
        int j;
        for (j = 0; j < 4; ++j) {
            swing_term(e, levels, first + j, term);
            r[2 * j] = term[0];
            r[2 * j + 1] = term[1];
        }
        for (; j < count - count % 4; j += 4)
            for (int q = 0; q < 4; ++q) {
                swing_term(e, levels, first + j + q, term);
                r[2 * q] += term[0];
                r[2 * q + 1] += term[1];
            }
        *rr = (r[0] + r[2]) + (r[4] + r[6]);
        *ri = (r[1] + r[3]) + (r[5] + r[7]);
        for (; j < count; ++j) {
            swing_term(e, levels, first + j, term);
            *rr += term[0];
            *ri += term[1];
        }
    } else {
        int half = count / 2;
        double ar, ai, br, bi;
        half -= half % 4;
        swing_sum(e, levels, first, half, &ar, &ai);
        swing_sum(e, levels, first + half, count - half, &br, &bi);
        *rr = ar + br;
        *ri = ai + bi;
    }
}

/* method.md §3 for `arcs` constant levels of u'' on breaks[0 .. arcs]: miss = sum_j l_j (e_j - e_{j+1}) / (i w)
   + L z_d (e_j = e^{-i w b_j}, into e: 2 (arcs + 1) doubles), as optimal.py's numpy expression. */
static void swing_miss(const cb_bang_bang_problem *p, int arcs, const double *breaks, const double *levels,
                       double *e, double miss[2])
{
    double sr, si, scale;
    for (int j = 0; j <= arcs; ++j) {
        double x = -p->omega * breaks[j];
        e[2 * j] = cos(x);
        e[2 * j + 1] = sin(x);
    }
    swing_sum(e, levels, 0, arcs, &sr, &si);
    scale = 1.0 / (p->omega + 0.0 * 0.0); /* numpy's s / (0 + i w): rat = 0, scl = 1 / (w + 0 rat) */
    miss[0] = (sr * 0.0 + si) * scale + (p->length * p->z[0] - 0.0 * p->z[1]);
    miss[1] = (si * 0.0 - sr) * scale + (p->length * p->z[1] + 0.0 * p->z[0]);
}

/* d miss / d b_m (method.md §3): (l_{m-1} - l_m) e_m for 0 < m < arcs, l_{arcs-1} e_arcs at the end */
static void miss_by_break(const double *e, const double *levels, int arcs, int m, double out[2])
{
    double jump = m < arcs ? levels[m - 1] - levels[m] : levels[arcs - 1];
    out[0] = jump * e[2 * m];
    out[1] = jump * e[2 * m + 1];
}

static int problem_ok(const cb_bang_bang_problem *p)
{
    return p != NULL && p->omega > 0.0 && isfinite(p->omega) && p->period > 0.0 && isfinite(p->period) &&
           p->length > 0.0 && isfinite(p->length) && p->a_max > 0.0 && isfinite(p->a_max) && isfinite(p->v) &&
           isfinite(p->z[0]) && isfinite(p->z[1]);
}

void cb_switch_times(double s1, double gap, int k, double period, double *out)
{
    double other = period - gap, sum = 0.0;
    for (int i = 0; i < k; ++i) {
        if (i > 0)
            sum += (i - 1) % 2 == 0 ? gap : other;
        out[i] = s1 + sum;
    }
}

cb_status cb_bang_bang_arcs(int sigma, int k, const double *x, double period, double a_max, double *breaks,
                            double *levels, char *reason, size_t reason_size)
{
    if (k < 2 || (sigma != 1 && sigma != -1) || x == NULL || breaks == NULL || levels == NULL) {
        cb_set_reason(reason, reason_size, "cb_bang_bang_arcs: k >= 2, sigma = +-1 and the arrays are needed");
        return CB_EINVAL;
    }
    breaks[0] = 0.0;
    if (k == 2) {
        breaks[1] = x[0] <= x[1] ? x[0] : x[1];
        breaks[2] = x[0] <= x[1] ? x[1] : x[0];
    } else {
        cb_switch_times(x[0], x[1], k, period, breaks + 1);
    }
    breaks[k + 1] = x[2];
    for (int j = 0; j <= k; ++j)
        levels[j] = (j % 2 == 0 ? 1.0 : -1.0) * (sigma * a_max);
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

/* the residual and Jacobian of cb_bang_bang_residual, e: 2 (k + 2) doubles of scratch */
static void bang_bang_eval(const cb_bang_bang_problem *p, int sigma, int k, const double *x, double *breaks,
                           double *levels, double *e, double *residual, double *jacobian)
{
    double miss[2], speed[2 * 64 + 1];
    int arcs = k + 1;
    cb_bang_bang_arcs(sigma, k, x, p->period, p->a_max, breaks, levels, NULL, 0);
    swing_miss(p, arcs, breaks, levels, e, miss);
    residual[0] = miss[0];
    residual[1] = miss[1];
    for (int j = 0; j < arcs; ++j)
        speed[j] = levels[j] * (breaks[j + 1] - breaks[j]);
    residual[2] = cb_pairwise_sum(speed, arcs) + p->v;
    if (jacobian == NULL)
        return;
    memset(jacobian, 0, 9 * sizeof *jacobian);
    for (int m = 1; m <= k; ++m) { /* the switches */
        double c[2], dv = levels[m - 1] - levels[m];
        double ds1 = 1.0, dgap = (m - 1) % 2 == 1 ? 1.0 : 0.0; /* k >= 3: b_m = s1 + sum of m - 1 gaps */
        if (k == 2) { /* b_1, b_2 = the sorted (x0, x1) */
            int first = (m == 1) == (x[0] <= x[1]);
            ds1 = first ? 1.0 : 0.0;
            dgap = first ? 0.0 : 1.0;
        }
        miss_by_break(e, levels, arcs, m, c);
        jacobian[0] += ds1 * c[0];
        jacobian[1] += dgap * c[0];
        jacobian[3] += ds1 * c[1];
        jacobian[4] += dgap * c[1];
        jacobian[6] += ds1 * dv;
        jacobian[7] += dgap * dv;
    }
    {
        double c[2];
        miss_by_break(e, levels, arcs, arcs, c);
        jacobian[2] = c[0];
        jacobian[5] = c[1];
        jacobian[8] = levels[k];
    }
}

cb_status cb_bang_bang_residual(const cb_bang_bang_problem *p, int sigma, int k, const double *x, double *breaks,
                                double *levels, double *residual, double *jacobian, char *reason,
                                size_t reason_size)
{
    double e[2 * (2 * 64 + 2)];
    if (!problem_ok(p) || k < 2 || k > 2 * 64 || (sigma != 1 && sigma != -1) || x == NULL || breaks == NULL ||
        levels == NULL || residual == NULL) {
        cb_set_reason(reason, reason_size, "cb_bang_bang_residual: a bad problem (w, P, L, a_max not > 0 or not "
                      "finite), k outside 2..128, sigma not +-1, or an array NULL");
        return CB_EINVAL;
    }
    bang_bang_eval(p, sigma, k, x, breaks, levels, e, residual, jacobian);
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

/* one system for the damped Newton method: r(x) and, when J is not NULL, its m x m Jacobian */
typedef void (*system_eval)(const void *context, const double *x, double *r, double *J);

static double max_abs(const double *a, int n)
{
    double m = 0.0;
    for (int i = 0; i < n; ++i) {
        if (!(fabs(a[i]) <= m)) /* (NaN propagates) */
            m = fabs(a[i]);
    }
    return m;
}

/* Damped Newton (method.md §7: the switches, or the arc durations, solving the end conditions): the step
   -J^{-1} r by LU with partial pivoting (cb_lu_solve), halved until max |r| decreases; stops at r = 0, a
   step below STEP_RTOL max |x|, no decrease in HALVINGS halvings, a singular J, or CB_BANG_BANG_MAXITER
   iterations. work: m^2 + 4 m doubles. Returns the iterations; *fx = max |r(x)| at the returned x. */
static int newton(system_eval f, const void *context, int m, double *x, double *work, double *fx)
{
    double *J = work, *r = J + m * m, *step = r + m, *trial = step + m, *rt = trial + m;
    double fnow;
    int it;
    f(context, x, r, J);
    fnow = max_abs(r, m);
    for (it = 0; it < CB_BANG_BANG_MAXITER && isfinite(fnow) && fnow > 0.0; ++it) {
        double t = 1.0, ftrial = NAN;
        int h;
        for (int i = 0; i < m; ++i)
            step[i] = -r[i];
        if (!cb_lu_solve(J, m, step, 1))
            break;
        for (h = 0; h <= HALVINGS; ++h, t *= 0.5) {
            for (int i = 0; i < m; ++i)
                trial[i] = x[i] + t * step[i];
            f(context, trial, rt, NULL);
            ftrial = max_abs(rt, m);
            if (ftrial < fnow)
                break;
        }
        if (h > HALVINGS)
            break;
        memcpy(x, trial, (size_t)m * sizeof *x);
        fnow = ftrial;
        if (t * max_abs(step, m) <= STEP_RTOL * max_abs(x, m))
            break;
        f(context, x, r, J);
    }
    *fx = fnow;
    return it;
}

typedef struct {
    const cb_bang_bang_problem *p;
    int sigma, k;
    double *breaks, *levels, *e;
} bang_bang_system;

static void bang_bang_system_eval(const void *context, const double *x, double *r, double *J)
{
    const bang_bang_system *s = context;
    bang_bang_eval(s->p, s->sigma, s->k, x, s->breaks, s->levels, s->e, r, J);
}

static void reset(cb_bang_bang_result *result)
{
    memset(result, 0, sizeof *result);
    result->T = NAN;
    result->residual = NAN;
}

static cb_status guess_ok(const cb_bang_bang_problem *p, int n, const double *guess, double T_guess,
                          double *work, size_t work_size, const void *breaks, const void *levels,
                          const cb_bang_bang_result *result, double *peak, const char *name, char *reason,
                          size_t reason_size)
{
    char text[2 * CB_REASON_SIZE];
    if (!problem_ok(p) || n < 2 || n > 64 || guess == NULL || breaks == NULL || levels == NULL ||
        result == NULL || !(T_guess > 0.0) || !isfinite(T_guess)) {
        snprintf(text, sizeof text, "%s: a bad problem (w, P, L, a_max not > 0 or not finite), n = %d outside "
                 "2..64, T = %g not > 0, or an array NULL", name, n, T_guess);
        cb_set_reason(reason, reason_size, text);
        return CB_EINVAL;
    }
    *peak = 0.0;
    for (int j = 0; j < n; ++j) {
        if (!isfinite(guess[j])) {
            snprintf(text, sizeof text, "%s: the guess' level %d is %g", name, j, guess[j]);
            cb_set_reason(reason, reason_size, text);
            return CB_EINVAL;
        }
        if (fabs(guess[j]) > *peak)
            *peak = fabs(guess[j]);
    }
    if (!(*peak > 0.0)) {
        snprintf(text, sizeof text, "%s: every level of the guess is 0", name);
        cb_set_reason(reason, reason_size, text);
        return CB_EINVAL;
    }
    if (work == NULL || work_size < cb_bang_bang_work_size(n)) {
        snprintf(text, sizeof text, "%s: the workspace has %zu doubles, %zu needed", name, work == NULL ? 0 :
                 work_size, cb_bang_bang_work_size(n));
        cb_set_reason(reason, reason_size, text);
        return CB_ENOSPACE;
    }
    return CB_OK;
}

/* ascending, in place (insertion sort: a few switches; glibc's qsort may allocate) */
static void sort_ascending(double *a, int n)
{
    for (int i = 1; i < n; ++i) {
        double v = a[i];
        int j = i;
        for (; j > 0 && a[j - 1] > v; --j)
            a[j] = a[j - 1];
        a[j] = v;
    }
}

static double sign_of(double x)
{
    return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0);
}

cb_status cb_bang_bang_from_guess(const cb_bang_bang_problem *p, int n, const double *guess, double T_guess,
                                  double *work, size_t work_size, double *breaks, double *levels,
                                  cb_bang_bang_result *result, char *reason, size_t reason_size)
{
    double peak, dt, *lv, *sw, *e, *nwork;
    int k = 0, sigma;
    bang_bang_system system;
    cb_status status = guess_ok(p, n, guess, T_guess, work, work_size, breaks, levels, result, &peak,
                                "cb_bang_bang_from_guess", reason, reason_size);
    if (status != CB_OK)
        return status;
    reset(result);
    lv = work;
    sw = lv + n;
    e = sw + 2 * n;
    nwork = e + 2 * (2 * n + 2);
    dt = T_guess / n;
    for (int j = 0; j < n; ++j)
        lv[j] = guess[j] / peak;
    for (int j = 0; j + 1 < n; ++j) /* a change of sign: a switch at the step's end */
        if (sign_of(lv[j + 1]) != sign_of(lv[j]))
            sw[k++] = (double)(j + 1) * dt;
    for (int j = 1; j + 1 < n; ++j) { /* an intermediate step between opposite signs holds the switch */
        if (fabs(lv[j]) < INTERMEDIATE && sign_of(lv[j - 1]) != sign_of(lv[j + 1])) {
            int kept = 0;
            for (int i = 0; i < k; ++i)
                if (fabs(sw[i] - (double)j * dt) > 1e-12 && fabs(sw[i] - (double)(j + 1) * dt) > 1e-12)
                    sw[kept++] = sw[i];
            k = kept;
            sw[k++] = (double)j * dt + dt * (1.0 + sign_of(lv[j - 1]) * lv[j]) / 2.0;
        }
    }
    sort_ascending(sw, k);
    sigma = lv[0] < 0.0 ? -1 : 1;
    result->sigma = sigma;
    result->switches = k;
    cb_set_reason(reason, reason_size, "");
    if (k < 2) {
        snprintf(result->why, sizeof result->why, "the guess has %d switches (2 needed)", k);
        return CB_OK;
    }
    if (k > 2 * n) { /* (cannot happen: one switch per step and per change of sign) */
        cb_set_reason(reason, reason_size, "cb_bang_bang_from_guess: more switches than room");
        return CB_EFAIL;
    }
    result->x[0] = sw[0];
    result->x[1] = k == 2 ? sw[1] : sw[1] - sw[0];
    result->x[2] = T_guess;
    system.p = p;
    system.sigma = sigma;
    system.k = k;
    system.breaks = breaks;
    system.levels = levels;
    system.e = e;
    result->iterations = newton(bang_bang_system_eval, &system, 3, result->x, nwork, &result->residual);
    {
        double r[3];
        bang_bang_eval(p, sigma, k, result->x, breaks, levels, e, r, NULL);
        result->residual = max_abs(r, 3);
    }
    result->arcs = k + 1;
    result->T = result->x[2];
    if (!(result->residual <= CB_BANG_BANG_RESIDUAL_TOL)) {
        snprintf(result->why, sizeof result->why, "Newton ends at a residual of %.3g m/s", result->residual);
        return CB_OK;
    }
    for (int j = 0; j <= k; ++j)
        if (breaks[j + 1] - breaks[j] < -BREAK_ORDER_TOL) {
            snprintf(result->why, sizeof result->why, "break %d precedes break %d by %.3g s", j + 1, j,
                     breaks[j] - breaks[j + 1]);
            return CB_OK;
        }
    if (fabs(result->x[2] - T_guess) > 2.0 * dt) {
        snprintf(result->why, sizeof result->why, "T = %.9g s is more than two fine steps from the guess' %.9g s",
                 result->x[2], T_guess);
        return CB_OK;
    }
    result->found = 1;
    return CB_OK;
}

/* the hold system's evaluation (cb_hold_arcs_residual), e and speed: 2 (arcs + 1) and arcs + 1 doubles,
   breaks: arcs + 1 */
typedef struct {
    const cb_bang_bang_problem *p;
    int arcs;
    const double *u_dd, *held;
    double *breaks, *e, *speed;
} hold_system;

static void hold_eval(const void *context, const double *d, double *r, double *J)
{
    const hold_system *s = context;
    const double *u = s->u_dd;
    int arcs = s->arcs, h = 0;
    double miss[2], sum = 0.0;
    s->breaks[0] = 0.0;
    for (int j = 0; j < arcs; ++j) {
        sum += d[j];
        s->breaks[j + 1] = sum;
    }
    swing_miss(s->p, arcs, s->breaks, u, s->e, miss);
    s->speed[0] = s->p->v + 0.0;
    sum = 0.0;
    for (int j = 0; j < arcs; ++j) {
        sum += u[j] * d[j];
        s->speed[j + 1] = s->p->v + sum;
    }
    r[0] = miss[0];
    r[1] = miss[1];
    r[2] = s->speed[arcs];
    for (int j = 0; j < arcs; ++j)
        if (u[j] == 0.0) {
            r[3 + h] = s->speed[j] - s->held[h];
            ++h;
        }
    if (J == NULL)
        return;
    { /* d miss / d d_i = sum over the breaks after arc i's start of d miss / d b_m */
        double cr = 0.0, ci = 0.0;
        for (int i = arcs - 1; i >= 0; --i) {
            double c[2];
            miss_by_break(s->e, u, arcs, i + 1, c);
            cr += c[0];
            ci += c[1];
            J[i] = cr;
            J[arcs + i] = ci;
            J[2 * arcs + i] = u[i];
        }
    }
    h = 0;
    for (int j = 0; j < arcs; ++j)
        if (u[j] == 0.0) {
            double *row = J + (size_t)(3 + h) * arcs;
            for (int i = 0; i < arcs; ++i)
                row[i] = i < j ? u[i] : 0.0;
            ++h;
        }
}

cb_status cb_hold_arcs_residual(const cb_bang_bang_problem *p, int arcs, const int *signs, const int *holds,
                                const double *held, const double *d, double *work, size_t work_size,
                                double *residual, double *jacobian, char *reason, size_t reason_size)
{
    char text[2 * CB_REASON_SIZE];
    hold_system s;
    double *u;
    int zeros = 0;
    if (!problem_ok(p) || arcs < 3 || signs == NULL || holds == NULL || held == NULL || d == NULL ||
        residual == NULL) {
        cb_set_reason(reason, reason_size, "cb_hold_arcs_residual: a bad problem, arcs < 3 or an array NULL");
        return CB_EINVAL;
    }
    for (int j = 0; j < arcs; ++j) {
        if (signs[j] < -1 || signs[j] > 1 || !isfinite(d[j])) {
            snprintf(text, sizeof text, "cb_hold_arcs_residual: arc %d has sign %d, duration %g", j, signs[j], d[j]);
            cb_set_reason(reason, reason_size, text);
            return CB_EINVAL;
        }
        if (signs[j] == 0) {
            if (zeros >= arcs - 3 || holds[zeros] != j) {
                snprintf(text, sizeof text, "cb_hold_arcs_residual: the holds must be the %d arcs of sign 0, in "
                         "order", arcs - 3);
                cb_set_reason(reason, reason_size, text);
                return CB_EINVAL;
            }
            ++zeros;
        }
    }
    if (zeros != arcs - 3) {
        snprintf(text, sizeof text, "cb_hold_arcs_residual: %d arcs of sign 0 for %d holds", zeros, arcs - 3);
        cb_set_reason(reason, reason_size, text);
        return CB_EINVAL;
    }
    if (work == NULL || work_size < cb_bang_bang_work_size(arcs)) {
        snprintf(text, sizeof text, "cb_hold_arcs_residual: the workspace has %zu doubles, %zu needed",
                 work == NULL ? 0 : work_size, cb_bang_bang_work_size(arcs));
        cb_set_reason(reason, reason_size, text);
        return CB_ENOSPACE;
    }
    u = work;
    for (int j = 0; j < arcs; ++j)
        u[j] = p->a_max * (double)signs[j];
    s.p = p;
    s.arcs = arcs;
    s.u_dd = u;
    s.held = held;
    s.breaks = u + arcs;
    s.e = s.breaks + arcs + 1;
    s.speed = s.e + 2 * (arcs + 1);
    hold_eval(&s, d, residual, jacobian);
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

cb_status cb_hold_arcs_from_guess(const cb_bang_bang_problem *p, double v_max, int n, const double *guess,
                                  double T_guess, double *work, size_t work_size, double *breaks, double *levels,
                                  cb_bang_bang_result *result, char *reason, size_t reason_size)
{
    double peak, dt, *u, *dur, *held, *speed_at, *ends, *x, *nwork, cum;
    int arcs = 0, holds = 0, first_sign = 0;
    hold_system s;
    cb_status status = guess_ok(p, n, guess, T_guess, work, work_size, breaks, levels, result, &peak,
                                "cb_hold_arcs_from_guess", reason, reason_size);
    if (status != CB_OK)
        return status;
    if (!(v_max > 0.0) || !isfinite(v_max)) {
        cb_set_reason(reason, reason_size, "cb_hold_arcs_from_guess: v_max must be > 0 and finite");
        return CB_EINVAL;
    }
    reset(result);
    cb_set_reason(reason, reason_size, "");
    u = work;                  /* arcs' levels a_max sign */
    dur = u + n;               /* the LP's durations, then Newton's unknowns */
    held = dur + n;            /* the held speeds */
    speed_at = held + n;       /* n + 1: the guess' u' at the steps' ends */
    ends = speed_at + n + 1;   /* n + 1: the arcs' ends in steps */
    x = ends + n + 1;          /* n: Newton's unknowns */
    s.breaks = x + n;          /* n + 1 */
    s.e = s.breaks + n + 1;    /* 2 (n + 1) */
    s.speed = s.e + 2 * (n + 1); /* n + 1 */
    nwork = s.speed + n + 1;   /* n^2 + 4 n */
    dt = T_guess / n;
    { /* _arc_sequence: each step to the nearest of -peak, 0, +peak; the runs of one sign are the arcs */
        int run = 0, previous = 0;
        for (int j = 0; j < n; ++j) {
            double q = nearbyint(guess[j] / peak);
            int sign = q > 0.0 ? 1 : (q < 0.0 ? -1 : 0);
            if (j > 0 && sign != previous) {
                dur[arcs++] = (double)run * dt;
                run = 0;
            }
            if (run == 0)
                u[arcs] = (double)sign;
            if (j == 0)
                first_sign = sign;
            previous = sign;
            ++run;
        }
        dur[arcs++] = (double)run * dt;
    }
    for (int j = 0; j < arcs; ++j)
        holds += u[j] == 0.0;
    result->arcs = arcs;
    if (holds == 0 || first_sign == 0 || holds + 3 != arcs) {
        snprintf(result->why, sizeof result->why, "the guess has %d arcs, %d of them holds%s (arcs - 3 needed, "
                 "none first)", arcs, holds, first_sign == 0 ? ", the first" : "");
        return CB_OK;
    }
    speed_at[0] = p->v + 0.0;
    cum = 0.0;
    for (int j = 0; j < n; ++j) {
        cum += guess[j] * dt;
        speed_at[j + 1] = p->v + cum;
    }
    ends[0] = 0.0;
    cum = 0.0;
    for (int j = 0; j < arcs; ++j) {
        cum += dur[j];
        ends[j + 1] = nearbyint(cum / dt);
    }
    holds = 0;
    for (int j = 0; j < arcs; ++j) {
        int from, to, best;
        if (u[j] != 0.0)
            continue;
        from = (int)ends[j];
        to = (int)ends[j + 1];
        if (to > n)
            to = n;
        best = from;
        for (int i = from + 1; i <= to; ++i)
            if (fabs(speed_at[i]) > fabs(speed_at[best]))
                best = i;
        if (fabs(speed_at[best]) < v_max * (1.0 - 1e-6)) {
            snprintf(result->why, sizeof result->why, "arc %d of u'' = 0 is off the speed limit (|u'| <= %.9g m/s)",
                     j, fabs(speed_at[best]));
            return CB_OK;
        }
        held[holds++] = copysign(v_max, speed_at[best]);
    }
    for (int j = 0; j < arcs; ++j)
        u[j] = p->a_max * u[j];
    memcpy(x, dur, (size_t)arcs * sizeof *x);
    s.p = p;
    s.arcs = arcs;
    s.u_dd = u;
    s.held = held;
    result->iterations = newton(hold_eval, &s, arcs, x, nwork, &result->residual);
    {
        double *r = nwork; /* (Newton's scratch is free again) */
        hold_eval(&s, x, r, NULL);
        result->residual = max_abs(r, arcs);
    }
    if (!(result->residual <= CB_BANG_BANG_RESIDUAL_TOL)) {
        snprintf(result->why, sizeof result->why, "Newton ends at a residual of %.3g m/s", result->residual);
        return CB_OK;
    }
    for (int j = 0; j < arcs; ++j)
        if (x[j] < -1e-12) {
            snprintf(result->why, sizeof result->why, "arc %d has the duration %.3g s", j, x[j]);
            return CB_OK;
        }
    if (!(cb_pairwise_sum(x, arcs) < T_guess)) {
        snprintf(result->why, sizeof result->why, "the arcs last %.9g s, no less than the guess' %.9g s",
                 cb_pairwise_sum(x, arcs), T_guess);
        return CB_OK;
    }
    for (int j = 0; j < arcs; ++j)
        x[j] = x[j] > 0.0 ? x[j] : 0.0;
    breaks[0] = 0.0;
    cum = 0.0;
    for (int j = 0; j < arcs; ++j) {
        cum += x[j];
        breaks[j + 1] = cum;
        levels[j] = u[j];
    }
    result->T = cb_pairwise_sum(x, arcs);
    result->found = 1;
    return CB_OK;
}
