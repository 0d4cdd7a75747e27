/* The shortest-T search of docs/method.md §5 (a port of shortest_search.py: the same trials in the same order;
   see cb_search.h). */
#include "cb_search.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "cb_bases.h"
#include "cb_braking.h"

#define KNOWN_CAPACITY 512 /* memoised margins of one root search: Brent's 200 iterations, the bisection's 64 */

typedef struct {
    cb_problem *problem;
    cb_progress progress;
    void *context;
    int stop;          /* the search ends: cancelled, or a core error (status) */
    int cancelled;
    cb_status status;
    char *reason;
    size_t reason_size;
} search;

typedef struct {
    int tried, breaches;
    double min_peak;
} counts;

/* a trial of the problem's solve into slot `into` (its inputs copied there); then progress(T) when `report` */
static void solve_into(search *s, double T, int relaxed, int decide, int margin, int into)
{
    cb_problem *problem = s->problem;
    cb_trial *slot = &problem->slots[into];
    double *storage = slot->p;
    cb_status status;
    if (s->stop)
        return;
    status = cb_problem_solve_one(problem, T, relaxed, decide, margin, slot, s->reason, s->reason_size);
    slot->p = storage;
    if (status != CB_OK) {
        s->status = status;
        s->stop = 1;
        return;
    }
    if (slot->has_p)
        memcpy(storage, problem->p, sizeof(double) * (size_t)problem->params.n);
}

static void report(search *s, double T)
{
    if (!s->stop && s->progress != NULL && s->progress(s->context, T) != 0) {
        s->cancelled = 1;
        s->stop = 1;
    }
}

/* shortest_search._scan_trial: the relaxed LP, and where that passes, the exchange until the verdict is certain */
static void scan_trial(search *s, double T, int into)
{
    solve_into(s, T, 1, 0, 0, into);
    if (!s->stop && s->problem->slots[into].feasible)
        solve_into(s, T, 0, 1, 0, into);
    report(s, T);
}

static double a_eff_of(const cb_problem *problem)
{
    return problem->params.limits.a_eff;
}

/* a_eff^-1/2 - g^-1/2 (shortest_search._root's scaled) */
static double scaled(double a_eff, double g)
{
    return pow(a_eff, -0.5) - pow(1e-300 > g ? 1e-300 : g, -0.5);
}

typedef struct {
    search *s;
    int margin, lo, hi, best, spare[2];
    int count;
    double T[KNOWN_CAPACITY], value[KNOWN_CAPACITY];
} root_search;

/* its sign that of the exact verdict (<= 0: feasible): shortest_search._root's value */
static double value_of(const root_search *r, const cb_trial *trial)
{
    double a_eff = a_eff_of(r->s->problem);
    if (r->margin) {
        double v = scaled(a_eff, trial->margin);
        return trial->feasible ? (-1e-300 < v ? -1e-300 : v) : (1e-300 > v ? 1e-300 : v);
    }
    if (trial->feasible || strncmp(trial->reason, "peak acceleration", 17) == 0)
        return trial->peak - a_eff;
    return a_eff;
}

static void remember(root_search *r, double T, double value)
{
    for (int i = 0; i < r->count; ++i)
        if (r->T[i] == T) {
            r->value[i] = value;
            return;
        }
    if (r->count < KNOWN_CAPACITY) {
        r->T[r->count] = T;
        r->value[r->count++] = value;
    }
}

/* shortest_search._root's excess(T): memoised; a feasible trial shorter than the best becomes the best */
static double excess(root_search *r, double T)
{
    search *s = r->s;
    cb_problem *problem = s->problem;
    int into;
    for (int i = 0; i < r->count; ++i)
        if (r->T[i] == T)
            return r->value[i];
    if (s->stop)
        return 0.0;
    if (r->count == KNOWN_CAPACITY) {
        cb_set_reason(s->reason, s->reason_size, "cb_search_shortest: more root-search trials than the memo holds");
        s->status = CB_EFAIL;
        s->stop = 1;
        return 0.0;
    }
    into = r->best == r->spare[0] ? r->spare[1] : r->spare[0];
    solve_into(s, T, 0, 1, r->margin, into);
    report(s, T);
    if (s->stop)
        return 0.0;
    if (problem->slots[into].feasible && problem->slots[into].T < problem->slots[r->best].T)
        r->best = into;
    remember(r, T, value_of(r, &problem->slots[into]));
    return r->value[r->count - 1];
}

/* Brent's method as scipy's brentq (C. Harris's variant: the previous, current and blocking points, inverse
   quadratic or secant steps accepted when short enough, else bisection), written out here so that the search
   tries the shaping times shortest_search.py tries: a root of excess in [lo, hi] to xtol + rtol |x|.
   Returns 0, or 1 when it did not converge in maxiter iterations (or the search stopped). */
static int brent(root_search *r, double lo, double hi, double xtol, double rtol, int maxiter)
{
    double x_prev = lo, x_now = hi, x_block = 0.0, f_prev, f_now, f_block = 0.0, step_prev = 0.0, step_now = 0.0;
    f_prev = excess(r, x_prev);
    f_now = excess(r, x_now);
    if (r->s->stop)
        return 1;
    if (f_prev == 0.0 || f_now == 0.0)
        return 0;
    for (int iteration = 0; iteration < maxiter; ++iteration) {
        double tol, half, trial;
        if (f_prev != 0.0 && f_now != 0.0 && signbit(f_prev) != signbit(f_now)) { /* the bracket's far end */
            x_block = x_prev;
            f_block = f_prev;
            step_prev = step_now = x_now - x_prev;
        }
        if (fabs(f_block) < fabs(f_now)) { /* the current point the one of smallest |f| */
            x_prev = x_now;
            x_now = x_block;
            x_block = x_prev;
            f_prev = f_now;
            f_now = f_block;
            f_block = f_prev;
        }
        tol = (xtol + rtol * fabs(x_now)) / 2;
        half = (x_block - x_now) / 2;
        if (f_now == 0.0 || fabs(half) < tol)
            return 0;
        if (fabs(step_prev) > tol && fabs(f_now) < fabs(f_prev)) {
            if (x_prev == x_block) { /* secant */
                trial = -f_now * (x_now - x_prev) / (f_now - f_prev);
            } else { /* inverse quadratic */
                double d_prev = (f_prev - f_now) / (x_prev - x_now), d_block = (f_block - f_now) / (x_block - x_now);
                trial = -f_now * (f_block * d_block - f_prev * d_prev) / (d_block * d_prev * (f_block - f_prev));
            }
            {
                double bound = 3 * fabs(half) - tol;
                if (fabs(step_prev) < bound)
                    bound = fabs(step_prev);
                if (2 * fabs(trial) < bound) {
                    step_prev = step_now;
                    step_now = trial;
                } else {
                    step_prev = step_now = half;
                }
            }
        } else {
            step_prev = step_now = half;
        }
        x_prev = x_now;
        f_prev = f_now;
        x_now += fabs(step_now) > tol ? step_now : (half > 0 ? tol : -tol);
        f_now = excess(r, x_now);
        if (r->s->stop)
            return 1;
    }
    return 1;
}

/* shortest_search._root: Brent's method on the margin (or the plain peak) between the scan's trials; plain
   bisection when the plain peak shows no sign change. Returns the best slot, or -1 (the margin trials do not
   confirm the ends). */
static int root(search *s, int lo_slot, int hi_slot, int margin, const int spare[2])
{
    static root_search none;
    cb_problem *problem = s->problem;
    root_search r = none;
    const cb_trial *lo_trial = &problem->slots[lo_slot], *hi_trial = &problem->slots[hi_slot];
    double a_eff = a_eff_of(problem), lo = lo_trial->T, hi = hi_trial->T;
    r.s = s;
    r.margin = margin;
    r.lo = lo_slot;
    r.hi = hi_slot;
    r.best = hi_slot;
    r.spare[0] = spare[0];
    r.spare[1] = spare[1];
    if (!margin) {
        remember(&r, lo, value_of(&r, lo_trial));
        remember(&r, hi, value_of(&r, hi_trial));
    } else if (isfinite(lo_trial->margin) && lo_trial->margin > a_eff && !lo_trial->feasible) {
        remember(&r, lo, scaled(a_eff, lo_trial->margin));
    }
    if (excess(&r, lo) > 0.0 && !s->stop && 0.0 >= excess(&r, hi)) {
        if (s->stop)
            return -1;
        if (brent(&r, lo, hi, problem->params.time_tol, CB_BRENT_RTOL, CB_BRENT_MAXITER) && !s->stop) {
            cb_set_reason(s->reason, s->reason_size, "cb_search_shortest: Brent's method did not converge");
            s->status = CB_EFAIL;
            s->stop = 1;
        }
        return s->stop ? -1 : r.best;
    }
    if (s->stop || margin)
        return -1;
    hi = problem->slots[r.best].T; /* no usable sign change: plain bisection */
    while (hi - lo > problem->params.time_tol * (hi > 1.0 ? hi : 1.0)) {
        double mid = 0.5 * (lo + hi);
        if (excess(&r, mid) <= 0.0)
            hi = mid;
        else
            lo = mid;
        if (s->stop)
            return -1;
    }
    return r.best;
}

/* shortest_search.bisect: the feasibility boundary inside (lo, hi]; the slot of the trial returned */
static int bisect(search *s, int lo_slot, int hi_slot, double unit, const int spare[2])
{
    cb_problem *problem = s->problem;
    if (unit > 0.0) {
        int best = hi_slot, into;
        double k_lo = nearbyint(problem->slots[lo_slot].T / unit), k_hi = nearbyint(problem->slots[hi_slot].T / unit);
        while (k_hi - k_lo > 1) {
            double mid = floor((k_lo + k_hi) / 2);
            into = best == spare[0] ? spare[1] : spare[0];
            solve_into(s, mid * unit, 0, 1, 0, into);
            report(s, mid * unit);
            if (s->stop)
                return -1;
            if (problem->slots[into].feasible) {
                k_hi = mid;
                best = into;
            } else {
                k_lo = mid;
            }
        }
        return best;
    }
    {
        int found = root(s, lo_slot, hi_slot, 1, spare);
        if (found >= 0 || s->stop)
            return found;
        return root(s, lo_slot, hi_slot, 0, spare);
    }
}

/* a scan slot (0-2) other than a and b */
static int pick(int a, int b)
{
    for (int i = 0; i < 3; ++i)
        if (i != a && i != b)
            return i;
    return 0;
}

/* shortest_search._scan: T, T + step, ... while <= end; the slot of the shortest feasible trial or -1, with the
   counts over the infeasible points. With skip (a monotone problem) a point is passed over while the relaxed
   peak exceeds CB_SKIP_FACTOR a_max, and tried after all when the next one is feasible. Slots 0-2 are the scan's,
   3-4 the bracket's. */
static int scan(search *s, double T, double end, double step, double unit, int skip, counts *c)
{
    static const int spare[2] = {3, 4};
    cb_problem *problem = s->problem;
    int previous = -1, passed_valid = 0;
    double passed = 0.0;
    c->tried = 0;
    c->breaches = 0;
    c->min_peak = HUGE_VAL;
    while (T <= end) {
        int trial = pick(previous, -1), far;
        scan_trial(s, T, trial);
        if (s->stop)
            return -1;
        if (problem->slots[trial].feasible && passed_valid) {
            int back = pick(previous, trial);
            scan_trial(s, passed, back);
            if (s->stop)
                return -1;
            if (problem->slots[back].feasible) {
                trial = back;
            } else {
                const cb_trial *t = &problem->slots[back];
                c->tried += 1;
                c->min_peak = t->peak < c->min_peak ? t->peak : c->min_peak;
                c->breaches += strstr(t->reason, "safety limit") != NULL;
                previous = back;
            }
        }
        if (problem->slots[trial].feasible)
            return previous < 0 ? trial : bisect(s, previous, trial, unit, spare);
        {
            const cb_trial *t = &problem->slots[trial];
            c->tried += 1;
            c->min_peak = t->peak < c->min_peak ? t->peak : c->min_peak;
            c->breaches += strstr(t->reason, "safety limit") != NULL;
            previous = trial;
        }
        far = skip && problem->slots[trial].peak > CB_SKIP_FACTOR * problem->params.a_max && T + 2 * step <= end;
        passed_valid = far;
        passed = T + step;
        T += far ? 2 * step : step;
    }
    return -1;
}

cb_status cb_search_shortest(cb_problem *problem, double t_max, cb_progress progress, void *context, cb_trial *out,
                             int *cancelled, char *reason, size_t reason_size)
{
    search s;
    counts c, skipped;
    const cb_problem_params *pp;
    double unit = 0.0, step, T, first, end, unreachable, bound = 0.0, swing[2];
    int found;
    cb_status status;
    if (problem == NULL || out == NULL || cancelled == NULL || !(t_max > 0.0 && t_max < HUGE_VAL)) {
        cb_set_reason(reason, reason_size, "cb_search_shortest: a NULL argument or t_max not positive and finite");
        return CB_EINVAL;
    }
    pp = &problem->params;
    *cancelled = 0;
    end = t_max * (1 + 1e-12);
    if (!(end <= problem->cap.t_cap)) {
        char text[CB_REASON_SIZE];
        snprintf(text, sizeof text, "cb_search_shortest: t_max = %.17g s is beyond the capacity's %.17g s", end,
                 problem->cap.t_cap);
        cb_set_reason(reason, reason_size, text);
        return CB_ENOSPACE;
    }
    cb_warm_copy(&problem->backup, &problem->state, pp->n);
    s.problem = problem;
    s.progress = progress;
    s.context = context;
    s.stop = s.cancelled = 0;
    s.status = CB_OK;
    s.reason = reason;
    s.reason_size = reason_size;
    if (pp->cycle > 0.0)
        unit = pp->family == CB_STEPS ? pp->n * pp->cycle : pp->cycle;
    step = pp->period / CB_SCAN_PER_PERIOD;
    if (unit > 0.0) {
        double snapped = cb_snap_to_grid(step, unit);
        step = snapped > unit ? snapped : unit;
    }
    T = cb_problem_lower_bound(problem);
    if (unit > 0.0)
        T = unit * ceil(T / unit - 1e-9);
    first = T;
    /* the reachable-set bound (reachable.py) of the targets -v_d and -L z_d, as Python's complex product */
    swing[0] = -pp->limits.length * pp->limits.z[0] - 0.0 * pp->limits.z[1];
    swing[1] = -pp->limits.length * pp->limits.z[1] + 0.0 * pp->limits.z[0];
    if ((status = cb_shortest_time_bound(-pp->limits.v, swing, pp->a_max, pp->limits.omega, &bound, reason,
                                         reason_size)) != CB_OK)
        return status;
    unreachable = bound * (1.0 - 1e-9);
    while (T + step < unreachable && T + step <= end)
        T += step;
    found = scan(&s, T, end, step, unit, pp->monotone, &c);
    if (found < 0 && !s.stop && pp->monotone) { /* count every grid point (and should monotony fail, find it) */
        cb_problem_clear_warm(problem);
        found = scan(&s, T, end, step, unit, 0, &c);
    }
    if (found < 0 && !s.stop && T > first) { /* count the skipped points as the full scan would have */
        cb_problem_clear_warm(problem);
        scan(&s, first, T * (1 - 1e-12), step, unit, 0, &skipped);
        c.tried += skipped.tried;
        c.min_peak = skipped.min_peak < c.min_peak ? skipped.min_peak : c.min_peak;
        c.breaches += skipped.breaches;
    }
    if (s.stop && (s.status == CB_ENOSPACE || s.status == CB_EFAIL)) /* to be repeated: the same warm state */
        cb_warm_copy(&problem->state, &problem->backup, pp->n);
    if (s.stop) {
        *cancelled = s.cancelled;
        if (s.cancelled) {
            cb_set_reason(reason, reason_size, "");
            return CB_OK;
        }
        return s.status;
    }
    if (found >= 0) {
        *out = problem->slots[found];
        cb_set_reason(reason, reason_size, "");
        return CB_OK;
    }
    out->T = NAN;
    out->peak = HUGE_VAL;
    out->margin = HUGE_VAL;
    out->feasible = 0;
    out->has_p = 0;
    out->p = problem->slots[0].p;
    snprintf(out->reason, sizeof out->reason,
             "no shaping time up to %.4g s meets every limit (%s, N = %d): the smallest peak acceleration found "
             "was %.4g m/s\xc2\xb2 against a_max = %g m/s\xc2\xb2, and %d of %d shaping times tried let the payload or "
             "trolley pass the safety limit",
             t_max, pp->family == CB_STEPS ? "steps" : "poly", pp->n, c.min_peak, pp->a_max, c.breaches, c.tried);
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}
