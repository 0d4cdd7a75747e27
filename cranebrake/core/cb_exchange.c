/* The exchange of docs/method.md §5 at one shaping time (a port of exchange.py: the same operations in the same
   order, numpy's union1d and linspace as cb_grid.c; see cb_exchange.h). */
#include "cb_exchange.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "cb_extrema.h"
#include "cb_grid.h"
#include "cb_linalg.h"
#include "cb_lp.h"

/* numpy's clip(x, 0, T): minimum(maximum(x, 0), T) */
static double clip(double x, double T)
{
    double y = x >= 0.0 ? x : 0.0;
    return y <= T ? y : T;
}

int cb_cluster(const double *centres, int n, double spacing, double T, double *scratch, double *out)
{
    static const double sides[4] = {-2.0, -1.0, 1.0, 2.0};
    double offsets[1 + 4 * CB_HINT_LEVELS];
    int count = 0;
    offsets[0] = 0.0;
    for (int level = 0; level < CB_HINT_LEVELS; ++level) {
        double scale = spacing * pow(4.0, -(double)(level + 1));
        for (int j = 0; j < 4; ++j)
            offsets[1 + 4 * level + j] = scale * sides[j];
    }
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < 1 + 4 * CB_HINT_LEVELS; ++j)
            scratch[count++] = clip(centres[i] + offsets[j], T);
    return cb_union(scratch, count, NULL, 0, out);
}

static cb_status no_room(char *reason, size_t reason_size)
{
    cb_set_reason(reason, reason_size, "cb_exchange_solve: more LP times than the capacity's allowance");
    return CB_ENOSPACE;
}

/* exchange.py's _initial_grids (method.md §5): positions at 48 points per swing period (every segment's dense
   times, or uniform when the segments are shorter), |u''| at every constant piece (exact) or 65 points. Writes
   the grids into problem->extra (positions) and problem->merge (accelerations); returns whether exact. */
static cb_status initial_grids(cb_problem *problem, double T, const cb_basis *b, int *n_pos, int *n_acc,
                               int *exact, char *reason, size_t reason_size)
{
    double period = problem->params.period, per = CB_POSITION_PER_PERIOD * T / period;
    int M = b->segments;
    if (M > per) {
        int count = (int)ceil(per) + 1;
        cb_linspace(0.0, T, count, problem->merge);
        for (int i = 1; i < count; ++i)
            problem->extra[i - 1] = problem->merge[i];
        *n_pos = count - 1;
    } else {
        int count = 0;
        cb_status status = cb_dense_times(M, b->breaks, period, CB_POSITION_PER_PERIOD, problem->cap.pos,
                                          problem->merge, &count, reason, reason_size);
        if (status != CB_OK)
            return status;
        for (int i = 1; i < count; ++i)
            problem->extra[i - 1] = problem->merge[i];
        *n_pos = count - 1;
    }
    if (b->order == 1 && M <= CB_LP_PIECES) {
        for (int i = 0; i < M; ++i)
            problem->merge[i] = b->breaks[i];
        *n_acc = M;
        *exact = 1;
    } else {
        cb_linspace(0.0, T, CB_ACC_INTERVALS + 1, problem->merge);
        *n_acc = CB_ACC_INTERVALS + 1;
        *exact = 0;
    }
    return CB_OK;
}

static int is_position_kind(int kind)
{
    return kind == CB_ROWS_PAYLOAD || kind == CB_ROWS_TROLLEY || kind == CB_ROWS_REAR_PAYLOAD ||
           kind == CB_ROWS_REAR_TROLLEY;
}

/* the warm start's bases[mode, T] = (kinds, keys): in place when the key is there (a dict keeps its order),
   else appended, the oldest dropped beyond CB_WARM_BASES */
static void save_basis(cb_problem *problem, int mode, double T, int count, const int *kinds, const double *keys)
{
    int at = -1;
    cb_saved_basis *slot;
    for (int i = 0; i < problem->state.bases_count; ++i)
        if (problem->state.bases[i].mode == mode && problem->state.bases[i].T == T)
            at = i;
    if (at < 0) {
        if (problem->state.bases_count == CB_WARM_BASES) { /* the oldest goes: its storage is reused */
            cb_saved_basis oldest = problem->state.bases[0];
            for (int i = 1; i < CB_WARM_BASES; ++i)
                problem->state.bases[i - 1] = problem->state.bases[i];
            problem->state.bases[CB_WARM_BASES - 1] = oldest;
            problem->state.bases_count -= 1;
        }
        at = problem->state.bases_count++;
    }
    slot = &problem->state.bases[at];
    slot->mode = mode;
    slot->T = T;
    slot->count = count;
    for (int i = 0; i < count; ++i) {
        slot->kinds[i] = kinds[i];
        slot->keys[i] = keys[i];
    }
}

/* exchange.py's _lp (method.md §5): min t s.t. A p = b and the limit rows, warm-started from the saved bases
   (the same kind of LP first, the nearest T first), the optimal basis saved, p polished to A p = b.
   *p_out: 1 with problem->p and *peak, or 0 with the failure's reason in out. */
static cb_status solve_lp(cb_problem *problem, const cb_basis *b, int n_pos, int n_acc, double shift, double *peak,
                          int *p_out, cb_trial *out, char *reason, size_t reason_size)
{
    int n = b->size, width = n + 1, kinds[CB_ROWS_KINDS], starts[CB_ROWS_KINDS + 1], count, rows, order[CB_WARM_BASES];
    int mode = shift != 0.0, cand_count = 0, cand_starts[CB_WARM_BASES + 1], used = 0;
    double T = b->breaks[b->segments];
    cb_lp_problem lp;
    cb_lp_bases warm;
    cb_lp_result result;
    cb_status status;
    char lp_reason[CB_REASON_SIZE];
    *p_out = 0;
    problem->state.active_count = 0;
    count = cb_limit_rows_layout(&problem->params.limits, n_pos, n_acc, problem->cap.band_rows, kinds, starts);
    rows = starts[count];
    status = cb_limit_rows(&problem->params.limits, b, n_pos, problem->pos_t, n_acc, problem->acc_t,
                           problem->cap.band_rows, problem->band_G, problem->band_h, shift, problem->rows_work,
                           cb_limit_rows_workspace(b), problem->G, problem->h, problem->keys, reason, reason_size);
    if (status != CB_OK)
        return status;
    /* the saved bases by (other kind of LP?, |T' - T|), ties in their order (Python's stable sort) */
    for (int i = 0; i < problem->state.bases_count; ++i) {
        int j = i;
        order[i] = i;
        while (j > 0) {
            const cb_saved_basis *x = &problem->state.bases[order[j - 1]], *y = &problem->state.bases[order[j]];
            int kx = x->mode != mode, ky = y->mode != mode;
            if (kx < ky || (kx == ky && fabs(x->T - T) <= fabs(y->T - T)))
                break;
            order[j - 1] ^= order[j];
            order[j] ^= order[j - 1];
            order[j - 1] ^= order[j];
            --j;
        }
    }
    cand_starts[0] = 0;
    for (int i = 0; i < problem->state.bases_count; ++i) {
        const cb_saved_basis *saved = &problem->state.bases[order[i]];
        int found = 0;
        status = cb_match_rows(count, kinds, starts, problem->keys, saved->count, saved->kinds, saved->keys,
                               problem->cand_rows + used, &found, reason, reason_size);
        if (status != CB_OK)
            return status;
        if (found && saved->count > 0) {
            used += saved->count;
            cand_starts[++cand_count] = used;
        }
    }
    for (int j = 0; j < width; ++j)
        problem->cost[j] = j == n ? 1.0 : 0.0;
    lp.m = rows;
    lp.n = width;
    lp.k = 3;
    lp.c = problem->cost;
    lp.G = problem->G;
    lp.h = problem->h;
    lp.A = problem->A_eq;
    lp.b = problem->b;
    warm.count = cand_count;
    warm.start = cand_starts;
    warm.rows = problem->cand_rows;
    result.x = problem->x;
    result.basis = problem->lp_basis;
    status = cb_lp_solve(&lp, &warm, -1, problem->lp_work, problem->cap.lp_bytes, &result, lp_reason,
                         sizeof lp_reason);
    if (status != CB_OK) {
        cb_set_reason(reason, reason_size, lp_reason);
        return status;
    }
    problem->lp_solves += 1;
    if (result.pivots > problem->max_pivots)
        problem->max_pivots = result.pivots;
    if (result.status == CB_LP_INFEASIBLE) {
        snprintf(out->reason, sizeof out->reason, "no inputs keep the trolley and payload within the safety limit%s",
                 problem->params.has_band ? " and the residual swing within the length band" : "");
        return CB_OK;
    }
    if (result.status != CB_LP_OPTIMAL) { /* (exchange.py asks HiGHS here; the core has none) */
        char text[2 * CB_REASON_SIZE];
        problem->lp_failures += 1;
        problem->lp_warm_failures += cand_count > 0;
        snprintf(text, sizeof text, "the dense simplex failed at T = %.17g s: %s", T, lp_reason);
        cb_set_reason(reason, reason_size, text);
        return CB_EFAIL;
    }
    if (result.basis_size > 0) {
        int ok = 0;
        status = cb_row_keys(count, kinds, starts, problem->keys, result.basis_size, problem->lp_basis,
                             problem->row_kinds, problem->row_keys_found, &ok, reason, reason_size);
        if (status != CB_OK)
            return status;
        if (ok) {
            problem->state.active_count = result.basis_size;
            for (int i = 0; i < result.basis_size; ++i) {
                problem->state.active_kinds[i] = problem->row_kinds[i];
                problem->state.active_keys[i] = problem->row_keys_found[i];
            }
            save_basis(problem, mode, T, result.basis_size, problem->row_kinds, problem->row_keys_found);
        }
    }
    { /* p + A^T (A A^T)^-1 (b - A p): A p = b to rounding */
        const double *A = problem->A;
        double AAT[9], r[3];
        for (int j = 0; j < n; ++j)
            problem->p[j] = problem->x[j];
        for (int i = 0; i < 3; ++i) {
            double s = 0.0;
            for (int k = 0; k < n; ++k)
                s += A[i * n + k] * problem->p[k];
            r[i] = problem->b[i] - s;
            for (int j = 0; j < 3; ++j) {
                double t = 0.0;
                for (int k = 0; k < n; ++k)
                    t += A[i * n + k] * A[j * n + k];
                AAT[i * 3 + j] = t;
            }
        }
        if (!cb_lu_solve(AAT, 3, r, 1)) {
            problem->lp_failures += 1;
            cb_set_reason(reason, reason_size, "the end conditions' A A^T is singular");
            return CB_EFAIL;
        }
        for (int k = 0; k < n; ++k) {
            double s = 0.0;
            for (int i = 0; i < 3; ++i)
                s += A[i * n + k] * r[i];
            problem->p[k] += s;
        }
    }
    *peak = 0.0 > problem->x[n] ? 0.0 : problem->x[n];
    *p_out = 1;
    return CB_OK;
}

/* feasibility.ShapingProblem.check of problem->p (the C core's cb_shaping_check; the band's ratio is the
   verdict's, cb_problem_judge) */
static cb_status check_p(cb_problem *problem, const cb_basis *b, double lift, cb_check *check, char *reason,
                         size_t reason_size)
{
    return cb_shaping_check(&problem->params.limits, b, problem->p, lift, problem->params.period,
                            problem->check_work, cb_check_workspace(b), problem->cap.peaks, problem->peaks,
                            problem->t_beyond, problem->t_extrema, check, reason, reason_size);
}

/* exchange.py's _decided (method.md §5): feasibility at T certain and the LP's value known to 10 % of its
   distance from a_eff (into *yes) */
static cb_status decided(cb_problem *problem, double T, const cb_basis *b, const cb_check *check, double lp_peak,
                         double shift, int *yes, char *reason, size_t reason_size)
{
    double a_eff = problem->params.a_max * (1.0 - CB_ACCEL_MARGIN);
    double exact = cb_problem_margin(problem, check, problem->peaks, shift, T), gap = exact - lp_peak;
    cb_trial judged;
    cb_status status;
    if (lp_peak > a_eff) {
        *yes = gap <= 0.1 * (lp_peak - a_eff);
        return CB_OK;
    }
    if (shift != 0.0 && exact - lp_peak <= 2 * CB_EXCHANGE_TOL * a_eff && exact - a_eff <= CB_EXCHANGE_TOL * a_eff) {
        *yes = 1;
        return CB_OK;
    }
    if ((status = cb_problem_judge(problem, T, b, problem->p, check, &judged, reason, reason_size)) != CB_OK)
        return status;
    *yes = judged.feasible && gap <= 0.1 * (a_eff - exact);
    return CB_OK;
}

cb_status cb_exchange_solve(cb_problem *problem, double T, const cb_basis *b, int rounds, int decide, int margin,
                            cb_trial *out, char *reason, size_t reason_size)
{
    const cb_limit_problem *lim = &problem->params.limits;
    double period = problem->params.period, a_max = problem->params.a_max;
    double spacing = T / CB_ACC_INTERVALS, pos_spacing = period / 48;
    double a_eff = a_max * (1.0 - CB_ACCEL_MARGIN), shift = margin ? problem->margin_scale : 0.0, lp_peak = 0.0;
    double relaxed_T = problem->state.relaxed_T, relaxed_peak = problem->state.relaxed_peak;
    int n = b->size, n_pos = 0, n_acc = 0, exact = 0, n_grid_pos, n_grid_acc, have_relaxed = problem->state.relaxed_valid;
    cb_check check;
    cb_status status;
    memset(&check, 0, sizeof check);
    out->T = T;
    out->peak = HUGE_VAL;
    out->margin = HUGE_VAL;
    out->feasible = 0;
    out->has_p = 0;
    out->reason[0] = '\0';
    if ((status = initial_grids(problem, T, b, &n_grid_pos, &n_grid_acc, &exact, reason, reason_size)) != CB_OK)
        return status;
    if (n_grid_pos + problem->state.hint_pos_count > problem->cap.pos ||
        n_grid_acc + problem->state.hint_acc_count > problem->cap.acc)
        return no_room(reason, reason_size);
    for (int i = 0; i < problem->state.hint_pos_count; ++i)
        problem->h[i] = problem->state.hint_pos[i] * T; /* (h: free until the first LP) */
    n_pos = cb_union(problem->extra, n_grid_pos, problem->h, problem->state.hint_pos_count, problem->pos_t);
    if (exact) {
        for (int i = 0; i < n_grid_acc; ++i)
            problem->acc_t[i] = problem->merge[i];
        n_acc = n_grid_acc;
    } else {
        for (int i = 0; i < problem->state.hint_acc_count; ++i)
            problem->h[i] = problem->state.hint_acc[i] * T;
        n_acc = cb_union(problem->merge, n_grid_acc, problem->h, problem->state.hint_acc_count, problem->acc_t);
    }
    problem->state.relaxed_valid = 0;
    if (problem->params.has_band) { /* method.md §7: the band's octagon rows at this T (robust.py's rows) */
        size_t work = cb_robust_work_size(CB_ROBUST_SAMPLES, n);
        if ((status = cb_robust_rows(&problem->params.band, b, CB_ROBUST_LP_MARGIN, problem->band_work, work,
                                     problem->band_G, problem->band_h, reason, reason_size)) != CB_OK)
            return status;
    }
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j <= n; ++j)
            problem->A_eq[i * (n + 1) + j] = j < n ? problem->A[i * n + j] : 0.0;
    for (int round = 0; round < rounds; ++round) {
        double lift, over, rear_over;
        int accel_ok, extra = 0;
        if (round == 0 && have_relaxed && relaxed_T == T && !margin) { /* the scan's relaxed LP at this T */
            for (int j = 0; j < n; ++j)
                problem->p[j] = problem->state.relaxed_p[j];
            lp_peak = relaxed_peak;
        } else {
            int got = 0;
            if ((status = solve_lp(problem, b, n_pos, n_acc, shift, &lp_peak, &got, out, reason, reason_size)) != CB_OK)
                return status;
            if (!got)
                return CB_OK;
        }
        if (rounds == 1) {
            int ok = lp_peak <= a_max * (1.0 - CB_ACCEL_MARGIN), moved = problem->state.active_count == 0;
            problem->state.relaxed_valid = 1;
            problem->state.relaxed_T = T;
            problem->state.relaxed_peak = lp_peak;
            for (int j = 0; j < n; ++j)
                problem->state.relaxed_p[j] = problem->p[j];
            for (int i = 0; i < problem->state.active_count; ++i)
                moved = moved || is_position_kind(problem->state.active_kinds[i]);
            out->peak = lp_peak;
            out->feasible = ok;
            out->has_p = 1;
            out->margin = moved ? HUGE_VAL : lp_peak;
            if (!ok)
                snprintf(out->reason, sizeof out->reason,
                         "peak acceleration %.4g m/s\xc2\xb2 exceeds a_max = %g m/s\xc2\xb2 on the grid", lp_peak, a_max);
            return CB_OK;
        }
        lift = shift * (lp_peak - a_eff);
        if ((status = check_p(problem, b, lift / pow(T, 2.0), &check, reason, reason_size)) != CB_OK)
            return status;
        if (decide) {
            int yes = 0;
            if ((status = decided(problem, T, b, &check, lp_peak, shift, &yes, reason, reason_size)) != CB_OK)
                return status;
            if (yes)
                break;
        }
        accel_ok = exact || check.peak <= lp_peak * (1 + CB_EXCHANGE_TOL) + 1e-13;
        if (!margin) {
            over = check.overshoot;
            rear_over = check.rear_over;
        } else { /* exchange.py's _moved_overshoots */
            double moved = lift / pow(T, 2.0);
            over = -HUGE_VAL;
            for (int i = 0; i < check.peaks; ++i) {
                double x = problem->peaks[2 * i], t = problem->peaks[2 * i + 1], v = x - lim->limit - moved * t * t;
                if (i == 0 || v > over)
                    over = v;
            }
            rear_over = check.rear_over - moved * pow(check.t_rear, 2.0);
        }
        if (accel_ok && over <= CB_POSITION_TOL && check.speed_over <= 1e-12 && rear_over <= CB_POSITION_TOL)
            break;
        /* the exchange step: every candidate beyond X, the speed peak, and around the worst points a local grid
           that shrinks 4x per round (none for the wide LPs); around every u'' extremum likewise */
        spacing /= 4;
        pos_spacing /= 4;
        for (int i = 0; i < check.beyond; ++i)
            problem->extra[extra++] = problem->t_beyond[i];
        problem->extra[extra++] = check.t_speed;
        {
            double worst[2];
            int n_worst = 1;
            worst[0] = check.t_overshoot;
            if (check.rear_over > CB_POSITION_TOL)
                worst[n_worst++] = check.t_rear;
            for (int w = 0; w < n_worst; ++w) {
                if (n <= CB_DENSE_MAX_INPUTS)
                    for (int k = -2; k <= 2; ++k)
                        problem->extra[extra++] = clip(worst[w] + pos_spacing * (double)k, T);
                else
                    problem->extra[extra++] = clip(worst[w] + 0.0, T);
            }
        }
        if (n_pos + extra > problem->cap.pos)
            return no_room(reason, reason_size);
        n_pos = cb_union(problem->pos_t, n_pos, problem->extra, extra, problem->merge);
        memcpy(problem->pos_t, problem->merge, sizeof(double) * (size_t)n_pos);
        if (!exact) {
            extra = 0;
            for (int i = 0; i < check.extrema; ++i)
                for (int k = -2; k <= 2; ++k)
                    problem->extra[extra++] = clip(problem->t_extrema[i] + spacing * (double)k, T);
            if (n_acc + extra > problem->cap.acc)
                return no_room(reason, reason_size);
            n_acc = cb_union(problem->acc_t, n_acc, problem->extra, extra, problem->merge);
            memcpy(problem->acc_t, problem->merge, sizeof(double) * (size_t)n_acc);
        }
    }
    { /* the warm start: the last LP's active rows and the binding times, the extrema's clusters */
        double length_tol = CB_BINDING_FRACTION * a_max / pow(lim->omega, 2.0);
        int others = 0, accels = 0, binding = 0, cluster;
        double *other = problem->extra, *accel = problem->merge;
        for (int i = 0; i < problem->state.active_count; ++i) {
            int kind = problem->state.active_kinds[i];
            if (kind == CB_ROWS_PEAK_NONNEG || kind == CB_ROWS_BAND)
                continue;
            if (kind == CB_ROWS_PEAK_PLUS || kind == CB_ROWS_PEAK_MINUS)
                accel[accels++] = problem->state.active_keys[i];
            else
                other[others++] = problem->state.active_keys[i];
        }
        for (int i = 0; i < check.peaks; ++i)
            if (problem->peaks[2 * i] >= lim->limit - length_tol)
                other[others + binding++] = problem->peaks[2 * i + 1];
        if (lim->has_rear && check.rear_over >= -length_tol)
            other[others + binding++] = check.t_rear;
        if (lim->has_v_max && check.speed_over >= -length_tol * lim->omega)
            other[others + binding++] = check.t_speed;
        for (int i = 0; i < binding; ++i)
            other[others + i] /= T;
        problem->state.hint_pos_count = cb_union(other, others + binding, NULL, 0, problem->state.hint_pos);
        cluster = cb_cluster(problem->t_extrema, check.extrema, T / CB_ACC_INTERVALS, T, problem->h,
                             accel + accels);
        for (int i = 0; i < cluster; ++i)
            accel[accels + i] /= T;
        problem->state.hint_acc_count = cb_union(accel, accels + cluster, NULL, 0, problem->state.hint_acc);
    }
    if ((status = cb_problem_judge(problem, T, b, problem->p, &check, out, reason, reason_size)) != CB_OK)
        return status;
    out->has_p = 1;
    if (margin)
        out->margin = cb_problem_margin(problem, &check, problem->peaks, shift, T);
    return CB_OK;
}
