/* The shaping problem of one e-stop (docs/method.md §5, with §7's robust band; a port of feasibility.py's
   ShapingProblem: the same operations in the same order; see cb_problem.h). */
#include "cb_problem.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "cb_bases.h"
#include "cb_conditions.h"
#include "cb_exchange.h"
#include "cb_linalg.h"
#include "cb_lp.h"

#define MAX_CAPACITY (1 << 26)

cb_status cb_problem_capacity(const cb_problem_params *params, double t_cap, double growth, cb_problem_capacity_t *cap,
                              char *reason, size_t reason_size)
{
    int M = 0, K = 0, n, band_rows, lp;
    double per, peaks, pos, acc, rows;
    cb_status status;
    if (params == NULL || cap == NULL || !(params->period > 0.0 && params->period < HUGE_VAL) || params->n < 3 ||
        !(params->a_max > 0.0 && params->a_max < HUGE_VAL) || !(growth >= 1.0 && growth < 1e6)) {
        cb_set_reason(reason, reason_size, "cb_problem_capacity: a NULL argument, N < 3, the period or a_max not "
                                           "positive and finite, or growth not in [1, 1e6)");
        return CB_EINVAL;
    }
    if (params->has_band && (params->band.pieces < 0 || params->band.pieces > MAX_CAPACITY ||
                             (params->band.pieces > 0 && (params->band.breaks == NULL || params->band.levels == NULL)))) {
        cb_set_reason(reason, reason_size, "cb_problem_capacity: the band's braking pieces are negative, too many, or "
                                           "their breaks or levels are NULL");
        return CB_EINVAL;
    }
    if ((status = cb_basis_shape(params->family, t_cap, params->n, params->cycle, &M, &K, reason, reason_size)) !=
        CB_OK)
        return status;
    n = params->n;
    per = t_cap / params->period;
    peaks = growth * (32.0 * per + 64.0);
    /* the initial position grid: uniform (ceil(48 per) + 1 points), or every segment's dense times when the
       segments are longer (at most 48 per + 2 M + 1 <= 3 x 48 per + 1 points) */
    pos = 3.0 * ceil(CB_POSITION_PER_PERIOD * per) + 4 + ((n + 1) + peaks + 2) +
          CB_EXCHANGE_ROUNDS * (growth * 16.0 + 11);
    acc = (M > CB_ACC_INTERVALS + 1 ? M : CB_ACC_INTERVALS + 1) + (n + 1) +
          (1 + 4 * CB_HINT_LEVELS) * ((double)M * (K > 2 ? K - 2 : 0) + 1) +
          CB_EXCHANGE_ROUNDS * 5.0 * ((double)M * (K > 2 ? K - 2 : 0) + 1);
    band_rows = params->has_band ? CB_ROBUST_DIRECTIONS * CB_ROBUST_SAMPLES : -1;
    rows = 2.0 * acc + 6.0 * pos + 1 + (band_rows > 0 ? band_rows : 0);
    lp = n > 3 || params->has_band; /* (N = 3 without a band is solved directly: no LP) */
    if (!(rows < MAX_CAPACITY) || rows * (n + 1) > 1e9) {
        cb_set_reason(reason, reason_size, "cb_problem_capacity: the LP would be too large for the core");
        return CB_EINVAL;
    }
    cap->t_cap = t_cap;
    cap->growth = growth;
    cap->n = n;
    cap->segments = M;
    cap->order = K;
    cap->peaks = (int)ceil(peaks);
    cap->beyond = (int)ceil(growth * 16.0);
    cap->extrema = M * (K > 2 ? K - 2 : 0) + 1;
    cap->hint_pos = (n + 1) + cap->peaks + 2;
    cap->hint_acc = (n + 1) + (1 + 4 * CB_HINT_LEVELS) * cap->extrema;
    cap->pos = (int)pos;
    cap->acc = (int)acc;
    cap->rows = (int)rows;
    cap->band_rows = band_rows;
    cap->band_pieces = params->has_band ? params->band.pieces : 0;
    cap->lp_bytes = lp ? cb_lp_workspace_size(cap->rows, n + 1, 3) : 8;
    if (cap->lp_bytes == 0) {
        cb_set_reason(reason, reason_size, "cb_problem_capacity: the LP's sizes are out of the core's range");
        return CB_EINVAL;
    }
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

/* the warm state's arrays (cb_warm_state) from base at *at */
#define TAKE(field, type, count)                                          \
    do {                                                                  \
        if (base != NULL)                                                 \
            field = (type *)(void *)(base + at);                          \
        at += sizeof(type) * (size_t)(count);                             \
        at = (at + sizeof(double) - 1) / sizeof(double) * sizeof(double); \
    } while (0)

static size_t layout_state(const cb_problem_capacity_t *cap, cb_warm_state *s, char *base, size_t at)
{
    size_t n = (size_t)cap->n;
    TAKE(s->hint_pos, double, cap->hint_pos);
    TAKE(s->hint_acc, double, cap->hint_acc);
    for (int i = 0; i < CB_WARM_BASES; ++i) {
        TAKE(s->bases[i].kinds, int, n + 1);
        TAKE(s->bases[i].keys, double, n + 1);
    }
    TAKE(s->relaxed_p, double, n);
    TAKE(s->active_kinds, int, n + 1);
    TAKE(s->active_keys, double, n + 1);
    return at;
}

/* Assigns the problem's arrays from base (or only counts when base is NULL); returns the bytes used. */
static size_t layout(const cb_problem_capacity_t *cap, cb_problem *p, char *base)
{
    size_t at = 0, n = (size_t)cap->n, M = (size_t)cap->segments, K = (size_t)cap->order;
    size_t merge = (size_t)cap->pos + (size_t)cap->acc + (1 + 4 * CB_HINT_LEVELS) * (size_t)cap->extrema + n + 8;
    size_t band = cap->band_rows > 0 ? (size_t)cap->band_rows : 0, pieces = (size_t)cap->band_pieces;
    int lp = cap->n > 3 || cap->band_rows > 0; /* (N = 3 without a band is solved directly: no LP) */
    at = layout_state(cap, &p->state, base, at);
    at = layout_state(cap, &p->backup, base, at);
    TAKE(p->breaks, double, M + 1);
    TAKE(p->columns, double, n * M * K);
    TAKE(p->A, double, 3 * n);
    TAKE(p->A_eq, double, 3 * (n + 1));
    TAKE(p->cost, double, n + 1);
    TAKE(p->pos_t, double, lp ? cap->pos : 0);
    TAKE(p->acc_t, double, lp ? cap->acc : 0);
    TAKE(p->merge, double, lp ? merge : 0);
    TAKE(p->extra, double, lp ? merge : 0);
    TAKE(p->G, double, lp ? (size_t)cap->rows * (n + 1) : 0);
    TAKE(p->h, double, lp ? cap->rows : 0);
    TAKE(p->keys, double, lp ? cap->rows : 0);
    TAKE(p->rows_work, double, 3 * M * K + 3 * n);
    TAKE(p->check_work, double, 2 * (M * K + 4 * (M + 1)));
    TAKE(p->t_extrema, double, cap->extrema);
    TAKE(p->peaks, double, 2 * (size_t)cap->peaks);
    TAKE(p->t_beyond, double, cap->peaks);
    TAKE(p->x, double, n + 1);
    TAKE(p->p, double, n);
    TAKE(p->row_keys_found, double, n + 1);
    TAKE(p->band_G, double, band * n);
    TAKE(p->band_h, double, band);
    TAKE(p->band_work, double, band ? cb_robust_work_size(CB_ROBUST_CHECK_SAMPLES, (int)n) : 0);
    TAKE(p->band_breaks, double, band && pieces ? pieces + 1 : 0);
    TAKE(p->band_levels, double, band && pieces ? pieces : 0);
    TAKE(p->lp_basis, int, n + 1);
    TAKE(p->cand_rows, int, CB_WARM_BASES * (n + 1));
    TAKE(p->row_kinds, int, n + 1);
    TAKE(p->saved_kinds, int, n + 1);
    for (int i = 0; i < CB_TRIAL_SLOTS; ++i)
        TAKE(p->slots[i].p, double, n);
    TAKE(p->lp_work, char, cap->lp_bytes);
    return at;
}
#undef TAKE

size_t cb_problem_workspace_size(const cb_problem_capacity_t *cap)
{
    cb_problem scratch;
    if (cap == NULL || cap->n < 3 || cap->segments < 1 || cap->order < 1 || cap->rows < 1 || cap->lp_bytes == 0 ||
        cap->band_pieces < 0 || cap->band_pieces > MAX_CAPACITY)
        return 0;
    return layout(cap, &scratch, NULL);
}

void cb_warm_copy(cb_warm_state *dst, const cb_warm_state *src, int n)
{
    memcpy(dst->hint_pos, src->hint_pos, sizeof(double) * (size_t)src->hint_pos_count);
    memcpy(dst->hint_acc, src->hint_acc, sizeof(double) * (size_t)src->hint_acc_count);
    dst->hint_pos_count = src->hint_pos_count;
    dst->hint_acc_count = src->hint_acc_count;
    dst->bases_count = src->bases_count;
    for (int i = 0; i < src->bases_count; ++i) {
        dst->bases[i].mode = src->bases[i].mode;
        dst->bases[i].T = src->bases[i].T;
        dst->bases[i].count = src->bases[i].count;
        memcpy(dst->bases[i].kinds, src->bases[i].kinds, sizeof(int) * (size_t)src->bases[i].count);
        memcpy(dst->bases[i].keys, src->bases[i].keys, sizeof(double) * (size_t)src->bases[i].count);
    }
    dst->relaxed_valid = src->relaxed_valid;
    dst->relaxed_T = src->relaxed_T;
    dst->relaxed_peak = src->relaxed_peak;
    memcpy(dst->relaxed_p, src->relaxed_p, sizeof(double) * (size_t)n);
    dst->active_count = src->active_count;
    memcpy(dst->active_kinds, src->active_kinds, sizeof(int) * (size_t)src->active_count);
    memcpy(dst->active_keys, src->active_keys, sizeof(double) * (size_t)src->active_count);
}

void cb_problem_stats(const cb_problem *problem, cb_problem_counters *out)
{
    out->struct_size = sizeof(cb_problem);
    out->lp_solves = problem ? problem->lp_solves : 0;
    out->lp_failures = problem ? problem->lp_failures : 0;
    out->lp_warm_failures = problem ? problem->lp_warm_failures : 0;
    out->max_pivots = problem ? problem->max_pivots : 0;
}

void cb_problem_warm_export(const cb_problem *problem, int counts[5], double *hint_pos, double *hint_acc,
                            int *base_modes, double *base_T, int *base_counts, int *base_kinds, double *base_keys,
                            double *relaxed, int *active_kinds, double *active_keys)
{
    const cb_warm_state *s = &problem->state;
    int n = problem->params.n;
    counts[0] = s->hint_pos_count;
    counts[1] = s->hint_acc_count;
    counts[2] = s->bases_count;
    counts[3] = s->relaxed_valid;
    counts[4] = s->active_count;
    memcpy(hint_pos, s->hint_pos, sizeof(double) * (size_t)s->hint_pos_count);
    memcpy(hint_acc, s->hint_acc, sizeof(double) * (size_t)s->hint_acc_count);
    for (int i = 0; i < s->bases_count; ++i) {
        base_modes[i] = s->bases[i].mode;
        base_T[i] = s->bases[i].T;
        base_counts[i] = s->bases[i].count;
        memcpy(base_kinds + (size_t)i * (n + 1), s->bases[i].kinds, sizeof(int) * (size_t)s->bases[i].count);
        memcpy(base_keys + (size_t)i * (n + 1), s->bases[i].keys, sizeof(double) * (size_t)s->bases[i].count);
    }
    relaxed[0] = s->relaxed_T;
    relaxed[1] = s->relaxed_peak;
    memcpy(relaxed + 2, s->relaxed_p, sizeof(double) * (size_t)n);
    memcpy(active_kinds, s->active_kinds, sizeof(int) * (size_t)s->active_count);
    memcpy(active_keys, s->active_keys, sizeof(double) * (size_t)s->active_count);
}

void cb_problem_clear_warm(cb_problem *problem)
{
    problem->state.hint_pos_count = problem->state.hint_acc_count = 0;
    problem->state.bases_count = 0;
}

cb_status cb_problem_init(cb_problem *problem, const cb_problem_params *params, const cb_problem_capacity_t *cap,
                          void *workspace, size_t workspace_size, char *reason, size_t reason_size)
{
    size_t need = cb_problem_workspace_size(cap);
    if (problem == NULL || params == NULL || cap == NULL || need == 0 || params->n != cap->n ||
        (params->has_band != 0) != (cap->band_rows > 0) || (params->has_band && params->band.pieces != cap->band_pieces)) {
        cb_set_reason(reason, reason_size, "cb_problem_init: a NULL argument, or capacities not of this problem");
        return CB_EINVAL;
    }
    if (!(params->limits.omega > 0.0) || !(params->limits.length > 0.0) || !(params->time_tol > 0.0) ||
        (params->family != CB_STEPS && params->family != CB_POLY)) {
        cb_set_reason(reason, reason_size, "cb_problem_init: w, L and the time tolerance must be positive, the "
                                           "family steps or poly");
        return CB_EINVAL;
    }
    if (workspace == NULL || workspace_size < need || (uintptr_t)workspace % sizeof(double) != 0) {
        char text[CB_REASON_SIZE];
        snprintf(text, sizeof text, "cb_problem_init: the workspace holds %zu bytes, needs %zu (8-byte aligned)",
                 workspace_size, need);
        cb_set_reason(reason, reason_size, text);
        return CB_ENOSPACE;
    }
    if (params->has_band && (!(params->band.length > 0.0) || !(params->band.gravity > 0.0) ||
                             (params->band.pieces > 0 && (params->band.breaks == NULL || params->band.levels == NULL)))) {
        cb_set_reason(reason, reason_size, "cb_problem_init: the band's L or g not > 0, or its braking pieces missing");
        return CB_EINVAL;
    }
    memset(problem, 0, sizeof *problem);
    problem->params = *params;
    problem->cap = *cap;
    problem->margin_scale = 1.0 / pow(params->limits.omega, 2.0);
    layout(cap, problem, (char *)workspace);
    problem->params.band.breaks = problem->params.band.levels = NULL;
    if (params->has_band && params->band.pieces > 0) { /* the band's own copy of its braking */
        memcpy(problem->band_breaks, params->band.breaks, sizeof(double) * (size_t)(params->band.pieces + 1));
        memcpy(problem->band_levels, params->band.levels, sizeof(double) * (size_t)params->band.pieces);
        problem->params.band.breaks = problem->band_breaks;
        problem->params.band.levels = problem->band_levels;
    }
    cb_problem_clear_warm(problem);
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

cb_status cb_problem_copy_state(cb_problem *to, const cb_problem *from, char *reason, size_t reason_size)
{
    if (to == NULL || from == NULL || to->params.n != from->params.n ||
        to->cap.hint_pos < from->state.hint_pos_count || to->cap.hint_acc < from->state.hint_acc_count) {
        cb_set_reason(reason, reason_size, "cb_problem_copy_state: problems of different N, or less room");
        return CB_EINVAL;
    }
    cb_warm_copy(&to->state, &from->state, from->params.n);
    to->lp_solves = from->lp_solves;
    to->lp_failures = from->lp_failures;
    to->lp_warm_failures = from->lp_warm_failures;
    to->max_pivots = from->max_pivots;
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

double cb_problem_lower_bound(const cb_problem *problem)
{
    const cb_limit_problem *lim = &problem->params.limits;
    double a = problem->params.a_max, best = fabs(lim->v) / a;
    double swing = lim->length * hypot(lim->z[0], lim->z[1]) / a, floor = 1e-3 * problem->params.period;
    if (swing > best)
        best = swing;
    if (floor > best)
        best = floor;
    return best;
}

cb_status cb_problem_judge(cb_problem *problem, double T, const cb_basis *b, const double *p, const cb_check *check,
                           cb_trial *out, char *reason, size_t reason_size)
{
    double a = problem->params.a_max, ratio = 0.0;
    const cb_limit_problem *lim = &problem->params.limits;
    char *why = out->reason;
    size_t size = sizeof out->reason;
    int earlier = check->overshoot > CB_POSITION_TOL || check->rear_over > CB_POSITION_TOL ||
                  check->speed_over > 1e-12;
    if (problem->params.has_band && !earlier) { /* method.md §7: the band checked at CB_ROBUST_CHECK_SAMPLES lengths */
        size_t work = cb_robust_work_size(CB_ROBUST_CHECK_SAMPLES, b->size);
        cb_status status = cb_robust_worst_ratio(&problem->params.band, b, p, problem->band_work, work, &ratio,
                                                 reason, reason_size);
        if (status != CB_OK)
            return status;
    }
    if (check->overshoot > CB_POSITION_TOL)
        snprintf(why, size, "the payload or trolley passes the safety limit by %.3g m", check->overshoot);
    else if (check->rear_over > CB_POSITION_TOL)
        snprintf(why, size, "the payload or trolley passes the rear limit R = %g m by %.3g m", lim->rear,
                 check->rear_over);
    else if (check->speed_over > 1e-12)
        snprintf(why, size, "the trolley speed exceeds v_max = %g m/s by %.3g m/s", lim->v_max, check->speed_over);
    else if (ratio > 1.0)
        snprintf(why, size, "the residual swing over the length band is %.3g \xc3\x97 the allowed one", ratio);
    else if (check->peak > a * (1.0 - CB_ACCEL_MARGIN))
        snprintf(why, size, "peak acceleration %.4g m/s\xc2\xb2 exceeds a_max = %g m/s\xc2\xb2", check->peak, a);
    else
        why[0] = '\0';
    out->T = T;
    out->peak = check->peak;
    out->feasible = why[0] == '\0';
    out->margin = HUGE_VAL;
    return CB_OK;
}

double cb_problem_margin(const cb_problem *problem, const cb_check *check, const double *peaks, double shift,
                         double T)
{
    const cb_limit_problem *lim = &problem->params.limits;
    double early = T / 64, best = check->peak;
    if (shift == 0.0)
        return check->peak;
    for (int i = 0; i < check->peaks; ++i) {
        double x = peaks[2 * i], t = peaks[2 * i + 1];
        if (t > early) {
            double value = lim->a_eff + (x - lim->limit - CB_POSITION_TOL) / (shift * pow(t / T, 2.0));
            if (value > best)
                best = value;
        }
    }
    if (lim->has_rear && check->t_rear > early) {
        double value = lim->a_eff + (check->rear_over - CB_POSITION_TOL) / (shift * pow(check->t_rear / T, 2.0));
        if (value > best)
            best = value;
    }
    return best;
}

cb_status cb_problem_basis(cb_problem *problem, double T, cb_basis *basis, char *reason, size_t reason_size)
{
    int M = 0, K = 0;
    const cb_problem_params *pp = &problem->params;
    cb_status status = cb_basis_shape(pp->family, T, pp->n, pp->cycle, &M, &K, reason, reason_size);
    if (status != CB_OK)
        return status;
    if (M > problem->cap.segments || K > problem->cap.order || !(T <= problem->cap.t_cap)) {
        char text[CB_REASON_SIZE];
        snprintf(text, sizeof text, "cb_problem: T = %.17g s is beyond the capacity's %.17g s", T, problem->cap.t_cap);
        cb_set_reason(reason, reason_size, text);
        return CB_ENOSPACE;
    }
    if ((status = cb_basis_fill(pp->family, T, pp->n, pp->cycle, problem->breaks, problem->columns, reason,
                                reason_size)) != CB_OK)
        return status;
    basis->size = pp->n;
    basis->segments = M;
    basis->order = K;
    basis->breaks = problem->breaks;
    basis->columns = problem->columns;
    return CB_OK;
}

/* feasibility.ShapingProblem._direct (method.md §5, N = 3): the one p meeting the 3x3 end conditions (eqs. 16,
   24), checked; |det| as numpy's (exp of the sum of log |u_ii| of the LU), against 1e-13 times the product of
   the column norms */
static cb_status direct(cb_problem *problem, double T, const cb_basis *b, int margin, cb_trial *out, char *reason,
                        size_t reason_size)
{
    double lu[9], norms[3], logdet = 0.0, det, scale;
    int regular;
    cb_check check;
    cb_status status;
    memcpy(lu, problem->A, sizeof lu);
    for (int i = 0; i < 3; ++i)
        problem->p[i] = problem->b[i];
    regular = cb_lu_solve(lu, 3, problem->p, 1);
    for (int i = 0; i < 3 && regular; ++i)
        logdet += log(fabs(lu[4 * i]));
    det = regular ? exp(logdet) : 0.0;
    for (int j = 0; j < 3; ++j) {
        const double *A = problem->A;
        norms[j] = sqrt(A[j] * A[j] + A[3 + j] * A[3 + j] + A[6 + j] * A[6 + j]);
    }
    scale = norms[0] * norms[1] * norms[2];
    out->T = T;
    out->margin = HUGE_VAL;
    if (!regular || det < 1e-13 * scale) {
        out->peak = HUGE_VAL;
        out->feasible = 0;
        out->has_p = 0;
        snprintf(out->reason, sizeof out->reason, "the 3\xc3\x97" "3 end conditions are singular at T = %.6g s", T);
        return CB_OK;
    }
    status = cb_shaping_check(&problem->params.limits, b, problem->p, 0.0, problem->params.period,
                              problem->check_work, cb_check_workspace(b), problem->cap.peaks, problem->peaks,
                              problem->t_beyond, problem->t_extrema, &check, reason, reason_size);
    if (status != CB_OK)
        return status;
    if ((status = cb_problem_judge(problem, T, b, problem->p, &check, out, reason, reason_size)) != CB_OK)
        return status;
    out->has_p = 1;
    if (margin)
        out->margin = cb_problem_margin(problem, &check, problem->peaks, problem->margin_scale, T);
    return CB_OK;
}

cb_status cb_problem_solve_one(cb_problem *problem, double T, int relaxed, int decide, int margin, cb_trial *out,
                               char *reason, size_t reason_size)
{
    cb_basis basis;
    cb_status status;
    if (problem == NULL || out == NULL || !(T > 0.0 && T < HUGE_VAL)) {
        cb_set_reason(reason, reason_size, "cb_problem_solve: a NULL argument, or T not positive and finite");
        return CB_EINVAL;
    }
    if ((status = cb_problem_basis(problem, T, &basis, reason, reason_size)) != CB_OK)
        return status;
    if ((status = cb_condition_matrix(&basis, problem->params.limits.omega, problem->A, reason, reason_size)) !=
        CB_OK)
        return status;
    cb_condition_rhs(problem->params.limits.length, problem->params.limits.v, problem->params.limits.z, problem->b);
    out->p = problem->p;
    if (problem->params.n == 3 && !problem->params.has_band)
        status = direct(problem, T, &basis, margin, out, reason, reason_size);
    else
        status = cb_exchange_solve(problem, T, &basis, relaxed ? 1 : CB_EXCHANGE_ROUNDS, decide, margin, out, reason,
                                   reason_size);
    if (status == CB_OK)
        cb_set_reason(reason, reason_size, "");
    return status;
}

cb_status cb_problem_solve(cb_problem *problem, double T, int relaxed, int decide, int margin, cb_trial *out,
                           char *reason, size_t reason_size)
{
    cb_status status;
    if (problem == NULL) {
        cb_set_reason(reason, reason_size, "cb_problem_solve: a NULL problem");
        return CB_EINVAL;
    }
    cb_warm_copy(&problem->backup, &problem->state, problem->params.n);
    status = cb_problem_solve_one(problem, T, relaxed, decide, margin, out, reason, reason_size);
    if (status == CB_ENOSPACE || status == CB_EFAIL)
        cb_warm_copy(&problem->state, &problem->backup, problem->params.n);
    return status;
}
