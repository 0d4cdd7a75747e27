/* The time-optimal shaping stage of docs/method.md §7 (a port of optimal.py's shortest_time_optimal, _verified,
   _sampled; see cb_optimal.h). */
#include "cb_optimal.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "cb_bang_bang.h"
#include "cb_extrema.h"
#include "cb_response.h"
#include "cb_shaping.h"

#define ALIGN 64

/* Where each part of the stage lives in the workspace (byte offsets). */
typedef struct {
    cb_problem_capacity_t fine_cap;
    size_t fine_struct, fine_work, fine_size;
    int grid;                       /* 1: room for the robust grid's problems of up to grid_n inputs */
    int grid_n;
    size_t grid_struct, grid_work, grid_size;
    size_t guess_p, bb_work, bb_work_size, bb_breaks, bb_levels;
    size_t response, rear_work, rear_size;
    size_t best_p, out_breaks, out_levels;
    size_t total;
} layout;

static size_t take(size_t *at, size_t bytes)
{
    size_t here = *at;
    *at += (bytes + ALIGN - 1) / ALIGN * ALIGN;
    return here;
}

static cb_problem_params fine_params(const cb_problem_params *params)
{
    cb_problem_params fp = *params;
    fp.family = CB_STEPS;
    fp.n = CB_GUESS_STEPS;
    fp.cycle = 0.0;
    fp.time_tol = CB_GUESS_TIME_TOL;
    fp.monotone = 1;
    return fp;
}

/* optimal.py's _sampled: M one-cycle steps over M h (steps-M, no cycle grid of its own). */
static cb_problem_params grid_params(const cb_problem_params *params, int M)
{
    cb_problem_params gp = *params;
    gp.family = CB_STEPS;
    gp.n = M;
    gp.cycle = 0.0;
    gp.time_tol = CB_SHAPING_TIME_TOL;
    gp.monotone = 0;
    return gp;
}

/* the capacity feasibility.py's _core_for gives one solve at T: room up to max(T, 2 periods) */
static double grid_t_cap(const cb_problem_params *params, int M)
{
    double T = M * params->cycle, two = 2.0 * params->period;
    return T > two ? T : two;
}

static cb_status make_layout(const cb_problem_params *params, double t_max, double growth, layout *L, char *reason,
                             size_t reason_size)
{
    cb_problem_params fp = fine_params(params);
    size_t at = 0, bytes, pieces = CB_OPTIMAL_PIECES;
    cb_status status;
    memset(L, 0, sizeof *L);
    if ((status = cb_problem_capacity(&fp, t_max * (1 + 1e-12), growth, &L->fine_cap, reason, reason_size)) != CB_OK)
        return status;
    if ((bytes = cb_problem_workspace_size(&L->fine_cap)) == 0) {
        cb_set_reason(reason, reason_size, "cb_time_optimal_stage: the fine-step problem's workspace overflows");
        return CB_EINVAL;
    }
    L->fine_struct = take(&at, sizeof(cb_problem));
    L->fine_size = bytes;
    L->fine_work = take(&at, bytes);
    if (params->has_band && params->cycle > 0.0) {
        /* the robust grid in the core: up to CB_DENSE_MAX_INPUTS one-cycle steps (and no more than t_max holds) */
        int top = (int)(t_max / params->cycle);
        L->grid_n = top < CB_DENSE_MAX_INPUTS ? top : CB_DENSE_MAX_INPUTS;
        L->grid = L->grid_n >= 3;
        for (int M = 3; L->grid && M <= L->grid_n; ++M) {
            cb_problem_params gp = grid_params(params, M);
            cb_problem_capacity_t cap;
            if ((status = cb_problem_capacity(&gp, grid_t_cap(params, M), growth, &cap, reason, reason_size)) !=
                CB_OK)
                return status;
            bytes = cb_problem_workspace_size(&cap);
            if (bytes == 0) {
                cb_set_reason(reason, reason_size, "cb_time_optimal_stage: a grid problem's workspace overflows");
                return CB_EINVAL;
            }
            if (bytes > L->grid_size)
                L->grid_size = bytes;
        }
        if (L->grid) {
            L->grid_struct = take(&at, sizeof(cb_problem));
            L->grid_work = take(&at, L->grid_size);
        }
    }
    L->guess_p = take(&at, CB_GUESS_STEPS * sizeof(double));
    L->bb_work_size = cb_bang_bang_work_size(CB_GUESS_STEPS);
    L->bb_work = take(&at, L->bb_work_size * sizeof(double));
    L->bb_breaks = take(&at, (2 * CB_GUESS_STEPS + 2) * sizeof(double));
    L->bb_levels = take(&at, (2 * CB_GUESS_STEPS + 1) * sizeof(double));
    L->response = take(&at, (pieces + 4 * (pieces + 1)) * sizeof(double));
    L->rear_size = cb_rear_workspace((int)pieces, 1);
    L->rear_work = take(&at, L->rear_size * sizeof(double));
    L->best_p = take(&at, CB_DENSE_MAX_INPUTS * sizeof(double));
    L->out_breaks = take(&at, (pieces + 1) * sizeof(double));
    L->out_levels = take(&at, pieces * sizeof(double));
    L->total = at;
    return CB_OK;
}

size_t cb_time_optimal_workspace_size(const cb_problem_params *params, double t_max, double growth)
{
    layout L;
    if (params == NULL || !(t_max > 0.0 && t_max < HUGE_VAL))
        return 0;
    if (make_layout(params, t_max, growth, &L, NULL, 0) != CB_OK)
        return 0;
    return L.total;
}

static void copy_text(char *dst, size_t size, const char *src)
{
    snprintf(dst, size, "%s", src);
}

/* the fine-step search's reason with "steps, N = 40" read as "time-optimal" (optimal.py's str.replace) */
static void replace_guess_name(char *dst, size_t size, const char *src)
{
    char name[32];
    size_t nlen, at = 0;
    const char *p = src;
    snprintf(name, sizeof name, "steps, N = %d", CB_GUESS_STEPS);
    nlen = strlen(name);
    while (*p != '\0' && at + 1 < size) {
        if (strncmp(p, name, nlen) == 0) {
            const char *with = "time-optimal";
            while (*with != '\0' && at + 1 < size)
                dst[at++] = *with++;
            p += nlen;
        } else {
            dst[at++] = *p++;
        }
    }
    dst[at] = '\0';
}

/* optimal.py's _bang_bang_basis and _verified (method.md §5's exact extrema, §7): the command `levels` on `breaks`
   (pieces arcs; arcs of zero length dropped) kept in out_breaks/out_levels when its exact extrema hold X + the
   position tolerance, v_max + 1e-12 and the rear limit; *ok = 0 otherwise. */
static cb_status verified(const cb_problem_params *params, const layout *L, unsigned char *ws, const double *breaks,
                          const double *levels, int pieces, int *kept, int *ok, char *reason, size_t reason_size)
{
    const cb_limit_problem *lim = &params->limits;
    double *ob = (double *)(ws + L->out_breaks), *ol = (double *)(ws + L->out_levels);
    double *space = (double *)(ws + L->response), best_p[2], best_t[2];
    int m = 0, count = 0;
    cb_response r;
    cb_status status;
    ob[0] = 0.0;
    for (int j = 0; j < pieces; ++j)
        if (breaks[j + 1] - breaks[j] > 0.0) {
            ob[m + 1] = breaks[j + 1];
            ol[m] = levels[j];
            ++m;
        }
    *kept = m;
    *ok = 0;
    if (m < 1)
        return CB_OK;
    r.segments = m;
    r.order = 1;
    r.omega = lim->omega;
    r.length = lim->length;
    r.breaks = ob;
    r.coefficients = space;
    memcpy(space, ol, (size_t)m * sizeof(double));
    r.u = space + m;
    r.v = r.u + m + 1;
    r.z = r.v + m + 1;
    r.u[0] = lim->u;
    r.v[0] = lim->v;
    r.z[0] = lim->z[0];
    r.z[1] = lim->z[1];
    if ((status = cb_response_propagate(&r, reason, reason_size)) != CB_OK)
        return status;
    status = cb_position_peaks(&r, params->period, CB_PAYLOAD, 0, NULL, &count, best_p, reason, reason_size);
    if (status != CB_OK && status != CB_ENOSPACE)
        return status;
    status = cb_position_peaks(&r, params->period, CB_TROLLEY, 0, NULL, &count, best_t, reason, reason_size);
    if (status != CB_OK && status != CB_ENOSPACE)
        return status;
    if ((best_p[0] > best_t[0] ? best_p[0] : best_t[0]) > lim->limit + CB_POSITION_TOL) {
        cb_set_reason(reason, reason_size, "");
        return CB_OK;
    }
    if (lim->has_rear) {
        double rear[2];
        if ((status = cb_rear_overshoot(&r, params->period, lim->rear, (double *)(ws + L->rear_work), L->rear_size,
                                        rear, reason, reason_size)) != CB_OK)
            return status;
        if (rear[0] > CB_POSITION_TOL) {
            cb_set_reason(reason, reason_size, "");
            return CB_OK;
        }
    }
    if (lim->has_v_max) {
        double v[4];
        if ((status = cb_velocity_extrema(&r, v, reason, reason_size)) != CB_OK)
            return status;
        if (v[0] > lim->v_max + 1e-12) {
            cb_set_reason(reason, reason_size, "");
            return CB_OK;
        }
    }
    *ok = 1;
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

cb_status cb_fewest_feasible(int first, int last, cb_count_trial trial, void *context, int *found, int *stop,
                             char *reason, size_t reason_size)
{
    int infeasible, feasible = 0, M, step = 1, ok = 0;
    cb_status status;
    if (trial == NULL || found == NULL || stop == NULL) {
        cb_set_reason(reason, reason_size, "cb_fewest_feasible: a NULL argument");
        return CB_EINVAL;
    }
    *found = 0;
    *stop = 0;
    cb_set_reason(reason, reason_size, "");
    if (first > last)
        return CB_OK;
    infeasible = first - 1;
    M = first;
    for (;;) {
        if ((status = trial(context, M, &ok, stop, reason, reason_size)) != CB_OK || *stop)
            return status;
        if (ok) {
            feasible = M;
            break;
        }
        if (M == last)
            return CB_OK;
        infeasible = M;
        M = (last - M > step) ? M + step : last;
        step = step < (1 << 29) ? 2 * step : step;
    }
    while (feasible - infeasible > 1) {
        int mid = infeasible + (feasible - infeasible) / 2;
        if ((status = trial(context, mid, &ok, stop, reason, reason_size)) != CB_OK || *stop)
            return status;
        if (ok)
            feasible = mid;
        else
            infeasible = mid;
    }
    *found = feasible;
    return CB_OK;
}

/* one count of optimal.py's _sampled: M one-cycle steps over M h solved (cb_problem_solve) */
typedef struct {
    const cb_problem_params *params;
    const layout *L;
    unsigned char *ws;
    double growth;
    cb_progress progress;
    void *context;
    cb_optimal_result *out;
    double best_T, best_peak;
    int best_M;
    char last_reason[CB_SHAPING_REASON_SIZE];
} grid_search;

static cb_status grid_trial(void *context, int M, int *feasible, int *stop, char *reason, size_t reason_size)
{
    grid_search *g = context;
    cb_problem_params gp = grid_params(g->params, M);
    cb_problem_capacity_t cap;
    cb_problem *problem = (cb_problem *)(g->ws + g->L->grid_struct);
    cb_trial trial;
    double T = M * g->params->cycle;
    cb_status status;
    *feasible = 0;
    *stop = 0;
    if ((status = cb_problem_capacity(&gp, grid_t_cap(g->params, M), g->growth, &cap, reason, reason_size)) != CB_OK)
        return status;
    if (cb_problem_workspace_size(&cap) > g->L->grid_size) {
        cb_set_reason(reason, reason_size, "cb_time_optimal_stage: a grid problem outgrew its room");
        return CB_ENOSPACE;
    }
    if ((status = cb_problem_init(problem, &gp, &cap, g->ws + g->L->grid_work, g->L->grid_size, reason,
                                  reason_size)) != CB_OK ||
        (status = cb_problem_solve(problem, T, 0, 0, 0, &trial, reason, reason_size)) != CB_OK)
        return status;
    g->out->solves += 1;
    if (g->progress != NULL && g->progress(g->context, T) != 0) {
        *stop = 1;
        return CB_OK;
    }
    copy_text(g->last_reason, sizeof g->last_reason, trial.reason);
    if (!isnan(trial.T) && trial.feasible && trial.has_p) {
        cb_basis basis;
        double *ob = (double *)(g->ws + g->L->out_breaks), *ol = (double *)(g->ws + g->L->out_levels);
        if ((status = cb_problem_basis(problem, trial.T, &basis, reason, reason_size)) != CB_OK)
            return status;
        memcpy(ob, basis.breaks, (size_t)(M + 1) * sizeof(double));
        memcpy(ol, trial.p, (size_t)M * sizeof(double));
        g->best_M = M;
        g->best_T = trial.T;
        g->best_peak = trial.peak;
        *feasible = 1;
    }
    return CB_OK;
}

static void set_result(cb_optimal_result *out, const layout *L, unsigned char *ws, int feasible, double T,
                       double peak, int pieces)
{
    out->feasible = feasible;
    out->T = T;
    out->peak = peak;
    out->pieces = pieces;
    out->breaks = (double *)(ws + L->out_breaks);
    out->levels = (double *)(ws + L->out_levels);
}

cb_status cb_time_optimal_stage(const cb_problem_params *params, double t_max, double growth, void *workspace,
                                size_t workspace_size, cb_progress progress, void *context, cb_optimal_result *out,
                                int *cancelled, char *reason, size_t reason_size)
{
    layout L;
    unsigned char *ws = workspace;
    cb_problem_params fp;
    cb_problem *fine;
    cb_trial guess;
    cb_bang_bang_problem bbp;
    cb_bang_bang_result found;
    double *guess_p, *bb_work, *bb_breaks, *bb_levels, h;
    int exact = 0, pieces = 0;
    cb_status status;
    if (params == NULL || out == NULL || cancelled == NULL || workspace == NULL || ((uintptr_t)workspace) % 8 != 0 ||
        !(t_max > 0.0 && t_max < HUGE_VAL) || !(params->cycle >= 0.0 && params->cycle < HUGE_VAL)) {
        cb_set_reason(reason, reason_size, "cb_time_optimal_stage: a NULL or misaligned argument, t_max not positive "
                                           "and finite, or the cycle time negative");
        return CB_EINVAL;
    }
    memset(out, 0, sizeof *out);
    out->T = NAN;
    out->peak = HUGE_VAL;
    *cancelled = 0;
    if ((status = make_layout(params, t_max, growth, &L, reason, reason_size)) != CB_OK)
        return status;
    if (workspace_size < L.total) {
        char text[CB_REASON_SIZE];
        snprintf(text, sizeof text, "cb_time_optimal_stage: the workspace holds %zu bytes, needs %zu", workspace_size,
                 L.total);
        cb_set_reason(reason, reason_size, text);
        return CB_ENOSPACE;
    }
    set_result(out, &L, ws, 0, NAN, HUGE_VAL, 0);
    h = params->cycle;
    /* the fine-step guess: the shortest steps-40 LP (monotone, time_tol 1e-6) */
    fp = fine_params(params);
    fine = (cb_problem *)(ws + L.fine_struct);
    if ((status = cb_problem_init(fine, &fp, &L.fine_cap, ws + L.fine_work, L.fine_size, reason, reason_size)) !=
            CB_OK ||
        (status = cb_search_shortest(fine, t_max, progress, context, &guess, cancelled, reason, reason_size)) != CB_OK)
        return status;
    if (*cancelled)
        return CB_OK;
    if (!guess.feasible || isnan(guess.T) || !guess.has_p) {
        replace_guess_name(out->reason, sizeof out->reason, guess.reason);
        cb_set_reason(reason, reason_size, "");
        return CB_OK;
    }
    guess_p = (double *)(ws + L.guess_p);
    memcpy(guess_p, guess.p, CB_GUESS_STEPS * sizeof(double));
    bb_work = (double *)(ws + L.bb_work);
    bb_breaks = (double *)(ws + L.bb_breaks);
    bb_levels = (double *)(ws + L.bb_levels);
    out->t_guess = guess.T - 2 * guess.T / CB_GUESS_STEPS;
    /* the exact bang-bang solve, then the holds at v_max (no band: robust end conditions are not exact) */
    if (!params->has_band) {
        bbp.omega = params->limits.omega;
        bbp.period = params->period;
        bbp.length = params->limits.length;
        bbp.a_max = params->a_max;
        bbp.v = params->limits.v;
        bbp.z[0] = params->limits.z[0];
        bbp.z[1] = params->limits.z[1];
        if ((status = cb_bang_bang_from_guess(&bbp, CB_GUESS_STEPS, guess_p, guess.T, bb_work, L.bb_work_size,
                                              bb_breaks, bb_levels, &found, reason, reason_size)) != CB_OK)
            return status;
        if (found.found &&
            (status = verified(params, &L, ws, bb_breaks, bb_levels, found.arcs, &pieces, &exact, reason,
                               reason_size)) != CB_OK)
            return status;
        if (exact) {
            out->T = found.T;
        } else if (params->limits.has_v_max) {
            if ((status = cb_hold_arcs_from_guess(&bbp, params->limits.v_max, CB_GUESS_STEPS, guess_p, guess.T,
                                                  bb_work, L.bb_work_size, bb_breaks, bb_levels, &found, reason,
                                                  reason_size)) != CB_OK)
                return status;
            if (found.found &&
                (status = verified(params, &L, ws, bb_breaks, bb_levels, found.arcs, &pieces, &exact, reason,
                                   reason_size)) != CB_OK)
                return status;
            if (exact) {
                out->T = found.T;
                copy_text(out->note, sizeof out->note, "the speed limit binds: bang-bang arcs and holds at v_max, the "
                                                       "fine-step LP optimum's sequence with exact switches");
            }
        }
    }
    if (exact) {
        set_result(out, &L, ws, 1, out->T, params->a_max, pieces);
        out->exact = 1;
    } else {
        /* the fine-step LP optimum: steps-40 at guess.T */
        cb_basis basis;
        if ((status = cb_problem_basis(fine, guess.T, &basis, reason, reason_size)) != CB_OK)
            return status;
        memcpy((double *)(ws + L.out_breaks), basis.breaks, (CB_GUESS_STEPS + 1) * sizeof(double));
        memcpy((double *)(ws + L.out_levels), guess_p, CB_GUESS_STEPS * sizeof(double));
        set_result(out, &L, ws, 1, guess.T, guess.peak, CB_GUESS_STEPS);
    }
    if (h > 0.0 && !params->has_band) {  /* optimal.py's _sampled_near follows this reference */
        out->pending = CB_OPTIMAL_NEAR;
        cb_set_reason(reason, reason_size, "");
        return CB_OK;
    }
    if (h > 0.0) {  /* robust on a grid: optimal.py's _sampled, the fewest M by galloping + bisection */
        grid_search g;
        int first, last, M = 0, stop = 0;
        double top = floor(out->t_guess / h - 1e-9);
        first = top > 1.0 ? (int)top : 1;
        last = (int)(t_max / h);
        if (first + CB_MAX_EXTRA_CYCLES < last)
            last = first + CB_MAX_EXTRA_CYCLES;
        set_result(out, &L, ws, 0, NAN, HUGE_VAL, 0);
        out->first = first;
        out->last = last;
        if (first < 3 || first > L.grid_n || !L.grid) {
            out->pending = CB_OPTIMAL_WIDE;
            cb_set_reason(reason, reason_size, "");
            return CB_OK;
        }
        memset(&g, 0, sizeof g);
        g.params = params;
        g.L = &L;
        g.ws = ws;
        g.growth = growth;
        g.progress = progress;
        g.context = context;
        g.out = out;
        /* the counts the dense core takes here; beyond them (none of these feasible) the caller's wide path */
        if ((status = cb_fewest_feasible(first, last < L.grid_n ? last : L.grid_n, grid_trial, &g, &M, &stop, reason,
                                         reason_size)) != CB_OK)
            return status;
        if (stop) {
            *cancelled = 1;
            return CB_OK;
        }
        if (M == 0 && last > L.grid_n) {
            out->first = L.grid_n + 1;
            out->pending = CB_OPTIMAL_WIDE;
            cb_set_reason(reason, reason_size, "");
            return CB_OK;
        }
        if (M > 0) {
            set_result(out, &L, ws, 1, g.best_T, g.best_peak, M);
        } else if (last >= first) {
            snprintf(out->reason, sizeof out->reason, "no whole number of %g s cycles up to %.4g s meets every limit "
                     "(%s)", h, last * h, g.last_reason);
        } else {
            snprintf(out->reason, sizeof out->reason, "no whole number of %g s cycles up to %.4g s meets every limit",
                     h, last * h);
        }
        cb_set_reason(reason, reason_size, "");
        return CB_OK;
    }
    if (!exact)
        copy_text(out->note, sizeof out->note, params->has_band ? "robust end conditions: fine-step LP optimum" :
                  "the safety limit binds (boundary arcs): fine-step LP optimum");
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}
