/* The plan assembly and the fallback chain (cb_planner.h): ports of plan.py's Planner.calculate,
   search_budget.py's SearchBudget, fallback.py's variants and controller.py's _plan_with_fallback and
   _full_deceleration (docs/method.md §2-7, docs/limits.md). Nothing allocated, nothing global. */
#include "cb_planner.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "cb_bases.h"
#include "cb_braking.h"
#include "cb_extrema.h"
#include "cb_optimal.h"
#include "cb_proof.h"
#include "cb_response.h"
#include "cb_shaping.h"

#define PI 3.14159265358979323846
#define NUMBER 40 /* bytes of one number formatted by cb_format_g */

static cb_status time_optimal_adapter(const cb_problem_params *params, double t_max, cb_progress progress,
                                      void *context, void *work, size_t work_size, cb_shaping_stage *out,
                                      int *cancelled, char *reason, size_t reason_size);

/* The time-optimal family's stage (cb_optimal.c through time_optimal_adapter below). */
static const cb_time_optimal_fn time_optimal_stage = time_optimal_adapter;

struct cb_planner {
    cb_planner_limits limits;
    double omega, period, t_cap;       /* w, 2 pi / w, the longest shaping time planned (s) */
    double *braking;                   /* the limited braking's command (cb_apply_braking) */
    size_t braking_doubles;
    void *problem_work;                /* the shaping problem's workspace (and the time-optimal stage's) */
    size_t problem_bytes;
    void *proof_work;
    size_t proof_bytes;
    double *breaks, *coefficients;     /* the plan's command */
    int capacity_segments, capacity_order;
    double *scratch;                   /* a basis command, the lowest braking point's work */
    size_t scratch_doubles;
    double p[CB_MAX_INPUTS];
    cb_problem problem;
    cb_stage stage;
    cb_shaping_stage shaping;
    int has_stage;                     /* the last plan's stage is `stage` */
};

/* The budget of one search (search_budget.py's SearchBudget, method.md §5) around the caller's progress. */
typedef struct {
    cb_planner *planner;
    cb_progress progress;
    void *context;
    int limited;               /* a speed or rear limit: the budget counts */
    long tried;
    int proof;                 /* -1: not run, 0: not proven, 1: proven */
    char proof_text[CB_PROOF_TEXT_SIZE];
    double horizon;
    int caller_ended;          /* the caller's progress ended the search */
    int budget_ended;          /* the budget ended it: ended_reason says why */
    cb_status failed;          /* the proof failed inside the callback */
    char failed_reason[CB_REASON_SIZE];
    char ended_reason[CB_PLAN_TEXT_SIZE];
} budget;

static size_t align8(size_t n)
{
    return (n + 7) & ~(size_t)7;
}

static void fmt(double x, int precision, char out[NUMBER])
{
    if (cb_format_g(x, precision, out, NUMBER) != CB_OK)
        snprintf(out, NUMBER, "%.*g", precision, x);
}

static cb_status fail(char *reason, size_t reason_size, cb_status status, const char *text)
{
    cb_set_reason(reason, reason_size, text);
    return status;
}

static int valid_limits(const cb_planner_limits *l)
{
    return l != NULL && cb_rig_check(&l->rig, NULL, 0) == CB_OK && l->max_inputs >= 3 &&
           l->max_inputs <= CB_MAX_INPUTS && (isnan(l->max_shaping_time) ||
           (l->max_shaping_time > 0.0 && l->max_shaping_time < HUGE_VAL)) && l->max_speed >= 0.0 &&
           l->max_speed < HUGE_VAL && l->min_cycle >= 0.0 && l->min_cycle < HUGE_VAL;
}

/* The sizes of a planner's parts for its limits (method.md §2's braking, §5's problem, docs/limits.md's proof). */
typedef struct {
    double omega, period, t_cap;
    size_t braking_doubles, problem_bytes, proof_bytes, scratch_doubles;
    int segments, order;
} layout;

static int plan_layout(const cb_planner_limits *l, layout *out)
{
    cb_state start = {0.0, 0.0, {0.0, 0.0}};
    size_t bd = 0, one;
    double t_max, cycles[2];
    int family, c, braking_pieces, shaping_segments;
    if (!valid_limits(l))
        return 0;
    out->omega = sqrt(l->rig.gravity / l->rig.length);
    out->period = 2.0 * PI / out->omega;
    t_max = isnan(l->max_shaping_time) ? out->period * CB_DEFAULT_MAX_PERIODS : l->max_shaping_time;
    out->t_cap = fmax(t_max * (1 + 1e-12), 2.0 * out->period);
    /* the limited braking's command: twice the room of a cruise e-stop at max_speed (swing adds little) */
    cycles[0] = 0.0;
    cycles[1] = l->min_cycle;
    start.v = l->max_speed;
    for (c = 0; c < 2; ++c) {
        one = cb_braking_work_size(&l->rig, &start, cycles[c]);
        if (one > bd)
            bd = one;
    }
    bd = 2 * bd + 64;
    braking_pieces = (int)(bd / 6);
    out->braking_doubles = bd;
    out->problem_bytes = 0;
    for (family = CB_STEPS; family <= CB_POLY; ++family) {
        cb_problem_params params;
        cb_problem_capacity_t cap;
        size_t size;
        memset(&params, 0, sizeof params);
        params.a_max = l->rig.a_max;
        params.period = out->period;
        params.family = family;
        params.n = l->max_inputs;
        params.cycle = l->min_cycle;
        params.has_band = l->robust;
        params.band.pieces = l->robust ? braking_pieces : 0;
        params.band.breaks = params.band.levels = &out->t_cap; /* (not read by the capacity) */
        if (cb_problem_capacity(&params, out->t_cap, 1.0, &cap, NULL, 0) != CB_OK)
            return 0;
        size = cb_problem_workspace_size(&cap);
        if (size == 0)
            return 0;
        if (size > out->problem_bytes)
            out->problem_bytes = size;
    }
    /* the time-optimal stage's workspace (cb_time_optimal_workspace_size, growth 1) in the same room, for the
       planner's cycle or none, with the band or without (the fallback variants drop it) */
    for (c = 0; c < 2; ++c) {
        int banded;
        for (banded = 0; banded <= l->robust; ++banded) {
            cb_problem_params params;
            size_t size;
            memset(&params, 0, sizeof params);
            params.limits.omega = out->omega;
            params.limits.length = l->rig.length;
            params.limits.has_v_max = l->rig.v_max < HUGE_VAL;
            params.limits.has_rear = l->rig.rear_limit < HUGE_VAL;
            params.a_max = l->rig.a_max;
            params.period = out->period;
            params.family = CB_STEPS;
            params.n = 3;
            params.cycle = cycles[c];
            params.has_band = banded;
            params.band.pieces = banded ? braking_pieces : 0;
            params.band.breaks = params.band.levels = &out->t_cap; /* (not read by the capacity) */
            size = cb_time_optimal_workspace_size(&params, t_max, 1.0);
            if (size == 0)
                return 0;
            if (size > out->problem_bytes)
                out->problem_bytes = size;
        }
    }
    out->proof_bytes = l->rig.rear_limit < HUGE_VAL ? cb_proof_work_size(&l->rig, t_max) : 0;
    if (l->rig.rear_limit < HUGE_VAL && out->proof_bytes == 0)
        return 0;
    /* the command: the braking's pieces, then the shaping stage's (steps N, poly 1 or round(T / h) cycles) */
    shaping_segments = l->max_inputs;
    if (shaping_segments < CB_OPTIMAL_PIECES) /* (the time-optimal stage's: bang-bang arcs, the fine steps) */
        shaping_segments = CB_OPTIMAL_PIECES;
    if (l->robust && l->min_cycle > 0.0 && shaping_segments < CB_DENSE_MAX_INPUTS) /* (its grid's cycles) */
        shaping_segments = CB_DENSE_MAX_INPUTS;
    if (l->min_cycle > 0.0) {
        double cells = ceil(out->t_cap / l->min_cycle) + 1.0;
        if (!(cells < 1e8))
            return 0;
        if ((int)cells > shaping_segments)
            shaping_segments = (int)cells;
    }
    out->segments = braking_pieces + 1 + shaping_segments;
    out->order = l->max_inputs;
    /* (a basis command; the lowest point's work; the time-optimal stage's breaks and levels: half each) */
    out->scratch_doubles = 2 * ((size_t)shaping_segments + 2) + (size_t)l->max_inputs * l->max_inputs +
                           5 * (size_t)braking_pieces + 16;
    return 1;
}

size_t cb_planner_size(const cb_planner_limits *limits)
{
    layout y;
    if (!plan_layout(limits, &y))
        return 0;
    return align8(sizeof(cb_planner)) + 8 * y.braking_doubles + align8(y.problem_bytes) + align8(y.proof_bytes) +
           8 * ((size_t)y.segments + 1) + 8 * ((size_t)y.segments + (size_t)y.order * (y.order + 1)) +
           8 * y.scratch_doubles;
}

cb_status cb_planner_init(const cb_planner_limits *limits, void *workspace, size_t workspace_size,
                          cb_planner **planner, char *reason, size_t reason_size)
{
    layout y;
    size_t need = cb_planner_size(limits);
    char *at = workspace;
    cb_planner *p;
    cb_set_reason(reason, reason_size, "");
    if (planner == NULL || workspace == NULL)
        return fail(reason, reason_size, CB_EINVAL, "cb_planner_init: a NULL argument");
    if (need == 0 || !plan_layout(limits, &y))
        return fail(reason, reason_size, CB_EINVAL, "cb_planner_init: the limits are out of range (rig, N in 3..64, "
                                                    "shaping time, speed, cycle)");
    if (workspace_size < need || ((uintptr_t)workspace & 7) != 0)
        return fail(reason, reason_size, CB_ENOSPACE, "cb_planner_init: the workspace is smaller than "
                                                      "cb_planner_size or not 8-byte aligned");
    p = (cb_planner *)(void *)at;
    memset(p, 0, sizeof *p);
    at += align8(sizeof(cb_planner));
    p->limits = *limits;
    if (!limits->budget_set) {
        p->limits.proof_after = CB_PROOF_AFTER;
        p->limits.search_trials = CB_SEARCH_TRIALS;
        p->limits.fallback_trials = CB_FALLBACK_TRIALS;
    }
    p->omega = y.omega;
    p->period = y.period;
    p->t_cap = y.t_cap;
    p->braking = (double *)(void *)at;
    p->braking_doubles = y.braking_doubles;
    at += 8 * y.braking_doubles;
    p->problem_work = at;
    p->problem_bytes = y.problem_bytes;
    at += align8(y.problem_bytes);
    p->proof_work = y.proof_bytes ? (void *)at : NULL;
    p->proof_bytes = y.proof_bytes;
    at += align8(y.proof_bytes);
    p->breaks = (double *)(void *)at;
    at += 8 * ((size_t)y.segments + 1);
    p->coefficients = (double *)(void *)at;
    at += 8 * ((size_t)y.segments + (size_t)y.order * (y.order + 1));
    p->capacity_segments = y.segments;
    p->capacity_order = y.order;
    p->scratch = (double *)(void *)at;
    p->scratch_doubles = y.scratch_doubles;
    *planner = p;
    return CB_OK;
}

cb_status cb_planner_stage(const cb_planner *planner, cb_stage *stage, char *reason, size_t reason_size)
{
    cb_set_reason(reason, reason_size, "");
    if (planner == NULL || stage == NULL || !planner->has_stage)
        return fail(reason, reason_size, CB_EINVAL, "cb_planner_stage: a NULL argument, or no braking stage");
    *stage = planner->stage;
    return CB_OK;
}

/* cb_time_optimal_fn by cb_time_optimal_stage (method.md §7, "Time-optimal shaping stage"; optimal.py's
   shortest_time_optimal), growth 1 in the planner's problem workspace (plan_layout reserves it): a final result
   (CB_OPTIMAL_DONE) becomes the shaping stage's command (u'' levels, order 1); what the stage leaves to its
   caller (CB_OPTIMAL_NEAR: optimal.py's _sampled_near; CB_OPTIMAL_WIDE: its _sampled on HiGHS) is handed back
   as CB_EFAIL with that reason, the stage's CB_ENOSPACE (room or allowances run out) as CB_ENOSPACE: plan.py's
   Python path plans those requests. */
static cb_status time_optimal_adapter(const cb_problem_params *params, double t_max, cb_progress progress,
                                      void *context, void *work, size_t work_size, cb_shaping_stage *out,
                                      int *cancelled, char *reason, size_t reason_size)
{
    cb_optimal_result result;
    cb_status status;
    int m;
    status = cb_time_optimal_stage(params, t_max, 1.0, work, work_size, progress, context, &result, cancelled,
                                   reason, reason_size);
    if (status != CB_OK || *cancelled)
        return status;
    if (result.pending == CB_OPTIMAL_NEAR)
        return fail(reason, reason_size, CB_EFAIL, "cb_plan_calculate: the time-optimal stage hands the cycle grid "
                                                   "back (optimal.py's _sampled_near, not in the core)");
    if (result.pending != CB_OPTIMAL_DONE)
        return fail(reason, reason_size, CB_EFAIL, "cb_plan_calculate: the time-optimal stage hands the robust grid "
                                                   "beyond the dense core back (optimal.py's _sampled)");
    out->feasible = result.feasible;
    out->T = result.T;
    out->order = 1;
    out->segments = result.feasible ? result.pieces : 0;
    if (out->segments > out->capacity_segments || out->capacity_order < 1)
        return fail(reason, reason_size, CB_ENOSPACE, "cb_plan_calculate: the time-optimal command exceeds the "
                                                      "planner's room");
    for (m = 0; m <= out->segments; ++m)
        out->breaks[m] = result.breaks[m];
    for (m = 0; m < out->segments; ++m)
        out->coefficients[m] = result.levels[m];
    snprintf(out->reason, sizeof out->reason, "%s", result.reason);
    snprintf(out->note, sizeof out->note, "%s", result.note);
    return CB_OK;
}

int cb_planner_has_time_optimal(void)
{
    return time_optimal_stage != NULL;
}

/* plan.py's plan_name: proposed-steps-4, proposed-poly-5-robust-0.1, time-optimal. */
static void plan_name(int family, int inputs, double robust, char *out, size_t size)
{
    char e[NUMBER];
    const char *name = family == CB_STEPS ? "steps" : family == CB_POLY ? "poly" : "time-optimal";
    int at = family == CB_TIME_OPTIMAL ? snprintf(out, size, "%s", name)
                                       : snprintf(out, size, "proposed-%s-%d", name, inputs);
    if (robust != 0.0 && at >= 0 && (size_t)at < size) {
        fmt(robust, 6, e);
        snprintf(out + at, size - at, "-robust-%s", e);
    }
}

/* plan.py's _limits_note: the limits an infeasible shaping stage was held to, beyond a_max and X. */
static void limits_note(const cb_rig *rig, char *out, size_t size)
{
    char v[NUMBER], r[NUMBER], speed[96] = "", rear[128] = "";
    int has_v = rig->v_max < HUGE_VAL, has_r = rig->rear_limit < HUGE_VAL;
    out[0] = '\0';
    if (!has_v && !has_r)
        return;
    if (has_v) {
        fmt(rig->v_max, 6, v);
        snprintf(speed, sizeof speed, "|u'| \xe2\x89\xa4 v_max = %s m/s", v);
    }
    if (has_r) {
        fmt(rig->rear_limit, 6, r);
        snprintf(rear, sizeof rear, "trolley and payload within R = %s m behind the e-stop point", r);
    }
    snprintf(out, size, " (with %s%s%s)", speed, has_v && has_r ? " and " : "", rear);
}

/* Appends `tail` to text (truncated to size). */
static void append(char *text, size_t size, const char *tail)
{
    size_t at = strlen(text);
    if (at + 1 < size)
        snprintf(text + at, size - at, "%s", tail);
}

/* search_budget.py's SearchBudget.impossible: the proof (docs/limits.md) run once; "" without a rear limit. */
static cb_status budget_proof(budget *b, char *reason, size_t reason_size)
{
    cb_planner *p = b->planner;
    cb_status status;
    if (b->proof >= 0)
        return CB_OK;
    b->proof_text[0] = '\0';
    if (!(p->limits.rig.rear_limit < HUGE_VAL)) {
        b->proof = 0;
        return CB_OK;
    }
    if (cb_proof_work_size(&p->limits.rig, b->horizon) > p->proof_bytes)
        return fail(reason, reason_size, CB_ENOSPACE, "cb_plan_calculate: the proof's horizon is beyond the "
                                                      "planner's max shaping time");
    status = cb_no_shaped_stop(&p->limits.rig, &p->stage.end, p->stage.safety_limit, b->horizon, p->proof_work,
                               p->proof_bytes, b->proof_text, sizeof b->proof_text, reason, reason_size);
    if (status != CB_OK)
        return status;
    b->proof = b->proof_text[0] != '\0';
    return CB_OK;
}

/* SearchBudget.__call__ (search_budget.py): the caller's progress first, then the count, the proof after
   CB_PROOF_AFTER shaping times, the end beyond CB_SEARCH_TRIALS. */
static int budget_progress(void *context, double T)
{
    budget *b = context;
    if (b->progress != NULL && b->progress(b->context, T) != 0) {
        b->caller_ended = 1;
        return 1;
    }
    if (!b->limited)
        return 0;
    b->tried += 1;
    if (b->tried == b->planner->limits.proof_after) {
        cb_status status = budget_proof(b, b->failed_reason, sizeof b->failed_reason);
        if (status != CB_OK) {
            b->failed = status;
            return 1;
        }
        if (b->proof == 1) {
            snprintf(b->ended_reason, sizeof b->ended_reason, "%s", b->proof_text);
            b->budget_ended = 1;
            return 1;
        }
    }
    if (b->tried > b->planner->limits.search_trials) {
        char t[NUMBER];
        fmt(T, 4, t);
        snprintf(b->ended_reason, sizeof b->ended_reason,
                 "search budget exhausted: %d shaping times tried up to %s s without meeting every limit%s (not "
                 "proven that no stop exists)", b->planner->limits.search_trials, t,
                 b->proof == 0 ? "; the impossible-stop proof found no certificate either" : "");
        b->budget_ended = 1;
        return 1;
    }
    return 0;
}

/* The e-stop state's travel direction (rig.py's EStopState.travel_direction). */
static int travel_direction(const cb_request *r)
{
    double values[3];
    int i;
    values[0] = r->speed;
    values[1] = r->speed - r->rig.length * r->rate;
    values[2] = -r->angle;
    for (i = 0; i < 3; ++i)
        if (values[i] != 0.0)
            return values[i] > 0 ? 1 : -1;
    return 1;
}

/* The braking command (plan.py's AppliedStage.command) into out's storage; returns its segments. */
static int braking_command(const cb_planner *p, const cb_stage *s, cb_plan *out, int order)
{
    int m, k, segments;
    if (s->limited && s->segments > 0) {
        segments = s->segments;
        for (m = 0; m <= segments; ++m)
            out->breaks[m] = s->breaks[m];
        for (m = 0; m < segments; ++m)
            for (k = 0; k < order; ++k)
                out->coefficients[m * order + k] = k == 0 ? s->levels[m] : 0.0;
        return segments;
    }
    out->breaks[0] = 0.0;
    if (!(s->duration_applied > 0.0))
        return 0;
    out->breaks[1] = s->duration_applied;
    for (k = 0; k < order; ++k)
        out->coefficients[k] = k == 0 ? -p->limits.rig.a_max : 0.0;
    return 1;
}

/* braking.py's broken_limit: the speed at the e-stop or at the braking's end beyond v_max, or the braking past
   the rear limit (docs/limits.md); "" when neither. */
static cb_status broken_limit(cb_planner *p, double speed, char *text, size_t size, char *reason,
                              size_t reason_size)
{
    const cb_rig *rig = &p->limits.rig;
    const cb_stage *s = &p->stage;
    char a[NUMBER], b[NUMBER];
    text[0] = '\0';
    if (rig->v_max < HUGE_VAL) {
        double speeds[2];
        const char *when[2] = {"at the e-stop", "at the end of the braking stage"};
        int i;
        speeds[0] = speed;
        speeds[1] = s->end.v;
        for (i = 0; i < 2; ++i)
            if (fabs(speeds[i]) > rig->v_max * (1 + 1e-12)) {
                fmt(speeds[i], 6, a);
                fmt(rig->v_max, 6, b);
                snprintf(text, size, "the trolley speed %s m/s %s already exceeds v_max = %s m/s", a, when[i], b);
                return CB_OK;
            }
    }
    if (rig->rear_limit < HUGE_VAL) {
        double breaks[2], level = -rig->a_max, lowest;
        const double *bp = breaks, *lp = &level;
        int segments;
        cb_status status;
        if (s->limited && s->segments > 0) {
            segments = s->segments;
            bp = s->breaks;
            lp = s->levels;
        } else {
            breaks[0] = 0.0;
            breaks[1] = s->duration_applied;
            segments = s->duration_applied > 0.0 ? 1 : 0;
        }
        if (5 * (size_t)segments + 4 > p->scratch_doubles)
            return fail(reason, reason_size, CB_ENOSPACE, "cb_plan_calculate: the braking has more pieces than "
                                                          "the planner's room");
        status = cb_braking_lowest(rig, &s->start, segments, bp, lp, p->scratch, p->scratch_doubles, &lowest,
                                   reason, reason_size);
        if (status != CB_OK)
            return status;
        if (lowest < -rig->rear_limit - CB_REAR_TOL) {
            fmt(-lowest, 6, a);
            fmt(rig->rear_limit, 6, b);
            snprintf(text, size, "the braking stage already takes the trolley or payload %s m behind the e-stop "
                                 "point, beyond the rear limit R = %s m", a, b);
        }
    }
    return CB_OK;
}

static void plan_head(cb_plan *out, const cb_request *r, int direction)
{
    out->feasible = 0;
    out->direction = direction;
    out->family = r->family;
    out->inputs = r->family == CB_TIME_OPTIMAL ? 0 : r->inputs;
    out->has_stage = 0;
    out->alpha = out->braking_time = out->safety_limit = 0.0;
    out->shaping_time = NAN;
    out->cycle_time = r->cycle_time;
    out->robust = r->robust;
    out->segments = 0;
    out->order = 1;
    out->n_inputs = 0;
    out->reason[0] = out->note[0] = '\0';
}

/* An infeasible plan: the braking command only, `why` its reason. */
static void infeasible(cb_planner *p, cb_plan *out, const char *why)
{
    out->feasible = 0;
    out->order = 1;
    out->segments = braking_command(p, &p->stage, out, 1);
    out->shaping_time = NAN;
    out->n_inputs = 0;
    snprintf(out->reason, sizeof out->reason, "%s", why);
}

static int valid_request(const cb_planner *p, const cb_request *r)
{
    const cb_rig *a = &r->rig, *b = &p->limits.rig;
    return a->length == b->length && a->a_max == b->a_max && a->gravity == b->gravity && a->v_max == b->v_max &&
           a->rear_limit == b->rear_limit && isfinite(r->speed) && isfinite(r->angle) && isfinite(r->rate) &&
           (r->family == CB_STEPS || r->family == CB_POLY || r->family == CB_TIME_OPTIMAL) &&
           (r->family == CB_TIME_OPTIMAL || (r->inputs >= 3 && r->inputs <= p->limits.max_inputs)) &&
           r->cycle_time >= 0.0 && r->cycle_time < HUGE_VAL && r->robust >= 0.0 && r->robust < 1.0 &&
           (r->robust == 0.0 || p->limits.robust) &&
           (isnan(r->shaping_time) || (r->shaping_time > 0.0 && r->shaping_time < HUGE_VAL)) &&
           (isnan(r->max_shaping_time) || (r->max_shaping_time > 0.0 && r->max_shaping_time < HUGE_VAL));
}

/* The shaping stage's command appended after the braking's (plan.py: head, then basis.command(p)). */
static cb_status assemble(cb_planner *p, const cb_request *r, const cb_trial *trial, cb_plan *out, char *reason,
                          size_t reason_size)
{
    cb_basis basis;
    cb_status status;
    int head, M, K, order, m, k, j;
    double *command = p->scratch;
    if ((status = cb_problem_basis(&p->problem, trial->T, &basis, reason, reason_size)) != CB_OK)
        return status;
    M = basis.segments;
    K = basis.order;
    order = K > 1 ? K : 1;
    head = p->stage.limited && p->stage.segments > 0 ? p->stage.segments : p->stage.duration_applied > 0.0;
    if ((size_t)M * K > p->scratch_doubles || head + M > p->capacity_segments ||
        (size_t)(head + M) * order > (size_t)p->capacity_segments + (size_t)p->capacity_order * (p->capacity_order + 1))
        return fail(reason, reason_size, CB_ENOSPACE, "cb_plan_calculate: the plan's command exceeds the planner's "
                                                      "room");
    if ((status = cb_basis_command(&basis, trial->p, command, reason, reason_size)) != CB_OK)
        return status;
    out->order = order;
    head = braking_command(p, &p->stage, out, order);
    for (m = 1; m <= M; ++m)
        out->breaks[head + m] = p->stage.duration_applied + basis.breaks[m];
    for (m = 0; m < M; ++m)
        for (k = 0; k < order; ++k)
            out->coefficients[(head + m) * order + k] = command[m * K + k];
    out->segments = head + M;
    out->feasible = 1;
    out->shaping_time = trial->T;
    out->n_inputs = r->inputs;
    for (j = 0; j < r->inputs; ++j)
        out->inputs_values[j] = r->family == CB_STEPS ? trial->p[j] : trial->p[j] * pow(trial->T, (double)-j);
    return CB_OK;
}

/* The time-optimal stage's command after the braking's. */
static cb_status assemble_stage(cb_planner *p, const cb_shaping_stage *s, cb_plan *out, char *reason,
                                size_t reason_size)
{
    int head = p->stage.limited && p->stage.segments > 0 ? p->stage.segments : p->stage.duration_applied > 0.0;
    int order = s->order > 1 ? s->order : 1, m, k;
    if (head + s->segments > p->capacity_segments)
        return fail(reason, reason_size, CB_ENOSPACE, "cb_plan_calculate: the plan's command exceeds the planner's "
                                                      "room");
    out->order = order;
    head = braking_command(p, &p->stage, out, order);
    for (m = 1; m <= s->segments; ++m)
        out->breaks[head + m] = p->stage.duration_applied + s->breaks[m];
    for (m = 0; m < s->segments; ++m)
        for (k = 0; k < order; ++k)
            out->coefficients[(head + m) * order + k] = k < s->order ? s->coefficients[m * s->order + k] : 0.0;
    out->segments = head + s->segments;
    out->feasible = 1;
    out->shaping_time = s->T;
    out->n_inputs = 0;
    snprintf(out->note, sizeof out->note, "%s", s->note);
    return CB_OK;
}

cb_status cb_plan_calculate(cb_planner *p, const cb_request *r, cb_progress progress, void *context, cb_plan *out,
                            int *cancelled, char *reason, size_t reason_size)
{
    const cb_rig *rig;
    cb_problem_params params;
    cb_problem_capacity_t cap;
    cb_trial trial;
    budget b;
    cb_status status;
    double t_max, speed, angle, rate, t_cap;
    int direction, limited, n;
    size_t size;
    char why[CB_PLAN_TEXT_SIZE], note[CB_PLAN_TEXT_SIZE];
    const char *shaping_reason = trial.reason;
    cb_set_reason(reason, reason_size, "");
    if (p == NULL || r == NULL || out == NULL || cancelled == NULL)
        return fail(reason, reason_size, CB_EINVAL, "cb_plan_calculate: a NULL argument");
    *cancelled = 0;
    if (!valid_request(p, r))
        return fail(reason, reason_size, CB_EINVAL, "cb_plan_calculate: the request is out of range or beyond the "
                                                    "planner's limits (its rig, N, robustness, times)");
    if (r->family == CB_TIME_OPTIMAL && time_optimal_stage == NULL)
        return fail(reason, reason_size, CB_EINVAL, "cb_plan_calculate: the time-optimal family is not in the core "
                                                    "(cb_time_optimal_stage)");
    if (r->family == CB_TIME_OPTIMAL && !isnan(r->shaping_time))
        return fail(reason, reason_size, CB_EINVAL, "the time-optimal family chooses its own shaping time");
    if (r->cycle_time > 0.0 && r->cycle_time < p->limits.min_cycle)
        return fail(reason, reason_size, CB_EINVAL, "cb_plan_calculate: the cycle is shorter than the planner's "
                                                    "min_cycle");
    rig = &p->limits.rig;
    out->breaks = p->breaks;
    out->coefficients = p->coefficients;
    out->capacity_segments = p->capacity_segments;
    out->capacity_order = p->capacity_order;
    n = r->family == CB_TIME_OPTIMAL ? 0 : r->inputs;
    t_max = isnan(r->max_shaping_time) ? p->period * CB_DEFAULT_MAX_PERIODS : r->max_shaping_time;
    direction = travel_direction(r);
    plan_head(out, r, direction);
    plan_name(r->family, n, r->robust, out->name, sizeof out->name);
    p->has_stage = 0;
    if (r->speed == 0.0 && r->angle == 0.0 && r->rate == 0.0) { /* at rest: an empty plan */
        out->feasible = 1;
        out->shaping_time = 0.0;
        out->breaks[0] = 0.0;
        return CB_OK;
    }
    /* the travel frame, the braking stage as applied (method.md §2, §6; docs/limits.md) */
    speed = direction * r->speed;
    angle = direction * r->angle;
    rate = direction * r->rate;
    status = cb_apply_braking(rig, speed, angle, rate, r->cycle_time, p->braking, p->braking_doubles, &p->stage,
                              reason, reason_size);
    if (status != CB_OK)
        return status;
    out->has_stage = p->has_stage = 1;
    out->alpha = p->stage.alpha;
    out->braking_time = p->stage.duration_applied;
    out->safety_limit = p->stage.safety_limit;
    if ((p->stage.limited ? p->stage.segments : 1) + 1 > p->capacity_segments)
        return fail(reason, reason_size, CB_ENOSPACE, "cb_plan_calculate: the braking has more pieces than the "
                                                      "planner's room");
    if ((status = broken_limit(p, speed, why, sizeof why, reason, reason_size)) != CB_OK)
        return status;
    if (why[0] != '\0') {
        infeasible(p, out, why);
        return CB_OK;
    }
    /* the shaping problem (method.md §5) with the robust band (§7) */
    memset(&params, 0, sizeof params);
    params.limits.omega = p->omega;
    params.limits.length = rig->length;
    params.limits.u = p->stage.end.u;
    params.limits.v = p->stage.end.v;
    params.limits.z[0] = p->stage.end.z[0];
    params.limits.z[1] = p->stage.end.z[1];
    params.limits.limit = p->stage.safety_limit;
    params.limits.a_eff = rig->a_max * (1.0 - CB_ACCEL_MARGIN);
    params.limits.has_v_max = rig->v_max < HUGE_VAL;
    params.limits.has_rear = rig->rear_limit < HUGE_VAL;
    params.limits.v_max = params.limits.has_v_max ? rig->v_max : 0.0;
    params.limits.rear = params.limits.has_rear ? rig->rear_limit : 0.0;
    params.a_max = rig->a_max;
    params.period = p->period;
    params.family = r->family == CB_TIME_OPTIMAL ? CB_STEPS : r->family;
    params.n = r->family == CB_TIME_OPTIMAL ? 3 : r->inputs;
    params.cycle = r->cycle_time;
    params.time_tol = CB_SHAPING_TIME_TOL;
    params.monotone = 0;
    params.has_band = r->robust != 0.0;
    if (params.has_band) {
        cb_robust_band *band = &params.band;
        int pieces = p->stage.limited && p->stage.segments > 0 ? p->stage.segments : 0;
        band->length = rig->length;
        band->gravity = rig->gravity;
        band->a_max = rig->a_max;
        band->tolerance = r->robust;
        band->angle = angle;
        band->rate = rate;
        band->braking_time = p->stage.duration_applied;
        band->allowed = 0.05 * hypot(p->stage.end.z[0], p->stage.end.z[1]) / p->omega;
        band->pieces = pieces;
        band->breaks = pieces ? p->stage.breaks : NULL;
        band->levels = pieces ? p->stage.levels : NULL;
    }
    limited = rig->rear_limit < HUGE_VAL || rig->v_max < HUGE_VAL;
    memset(&b, 0, sizeof b);
    b.planner = p;
    b.progress = progress;
    b.context = context;
    b.limited = limited;
    b.proof = -1;
    b.horizon = t_max;
    if (r->family == CB_TIME_OPTIMAL) {
        cb_shaping_stage *s = &p->shaping;
        memset(s, 0, sizeof *s);
        s->breaks = p->scratch;
        s->capacity_segments = (int)(p->scratch_doubles / 2) - 1;
        s->coefficients = p->scratch + p->scratch_doubles / 2;
        s->capacity_order = 1;
        status = time_optimal_stage(&params, t_max, budget_progress, &b, p->problem_work, p->problem_bytes, s,
                                    cancelled, reason, reason_size);
        trial.feasible = s->feasible;
        shaping_reason = s->reason;
    } else {
        /* the problem's capacity as feasibility.py's first one: t_max (1 + 1e-12) for the search, max(T, 2 P) for a
           given T */
        double T = r->shaping_time;
        if (!isnan(T) && r->cycle_time > 0.0)
            T = cb_snap_to_grid(T, r->family == CB_STEPS ? r->inputs * r->cycle_time : r->cycle_time);
        t_cap = isnan(T) ? t_max * (1 + 1e-12) : fmax(T, 2.0 * p->period);
        if (!(t_cap <= p->t_cap))
            return fail(reason, reason_size, CB_EINVAL, "cb_plan_calculate: the shaping time is beyond the planner's "
                                                        "max shaping time");
        if ((status = cb_problem_capacity(&params, t_cap, 1.0, &cap, reason, reason_size)) != CB_OK)
            return status;
        size = cb_problem_workspace_size(&cap);
        if (size == 0 || size > p->problem_bytes)
            return fail(reason, reason_size, CB_ENOSPACE, "cb_plan_calculate: the shaping problem needs more room than "
                                                          "the planner's");
        if ((status = cb_problem_init(&p->problem, &params, &cap, p->problem_work, size, reason, reason_size)) !=
            CB_OK)
            return status;
        if (!isnan(T))
            status = cb_problem_solve(&p->problem, T, 0, 0, 0, &trial, reason, reason_size);
        else
            status = cb_search_shortest(&p->problem, t_max, limited || progress ? budget_progress : NULL, &b,
                                        &trial, cancelled, reason, reason_size);
    }
    if (b.failed != CB_OK)
        return fail(reason, reason_size, b.failed, b.failed_reason);
    if (*cancelled && b.caller_ended)
        return CB_OK;
    if (*cancelled && b.budget_ended) { /* SearchEnded */
        *cancelled = 0;
        infeasible(p, out, b.ended_reason);
        return CB_OK;
    }
    if (status != CB_OK)
        return status;
    if (!trial.feasible) {
        if (limited && isnan(r->shaping_time)) {
            if ((status = budget_proof(&b, reason, reason_size)) != CB_OK)
                return status;
        }
        if (b.proof == 1) {
            infeasible(p, out, b.proof_text);
        } else {
            limits_note(rig, note, sizeof note);
            snprintf(why, sizeof why, "%s", shaping_reason);
            append(why, sizeof why, note);
            infeasible(p, out, why);
        }
        return CB_OK;
    }
    if (r->family == CB_TIME_OPTIMAL)
        return assemble_stage(p, &p->shaping, out, reason, reason_size);
    return assemble(p, r, &trial, out, reason, reason_size);
}

/* -- the fallback chain (controller.py's _plan_with_fallback, fallback.py; docs/limits.md) ------------------ */

/* The fallback chain's budget of shaping times (controller.py's _TrialBudget) around the caller's progress. */
typedef struct {
    cb_progress progress;
    void *context;
    long left;
    int caller_ended, out_of_trials;
} trial_budget;

static int trial_progress(void *context, double T)
{
    trial_budget *t = context;
    if (t->progress != NULL && t->progress(t->context, T) != 0) {
        t->caller_ended = 1;
        return 1;
    }
    t->left -= 1;
    if (t->left < 0) {
        t->out_of_trials = 1;
        return 1;
    }
    return 0;
}

static int caller_progress(void *context, double T)
{
    trial_budget *t = context;
    if (t->progress != NULL && t->progress(t->context, T) != 0) {
        t->caller_ended = 1;
        return 1;
    }
    return 0;
}

static void say(cb_plan_log_fn log, void *context, int level, const char *text)
{
    if (log != NULL)
        log(context, level, text);
}

/* The largest position (value) of the trolley or the payload over a response (extrema.py's max_position). */
static cb_status best_position(const cb_response *r, double period, int which, double *value, char *reason,
                               size_t reason_size)
{
    double best[2], candidates[2 * 8];
    int count = 0;
    cb_status status = cb_position_peaks(r, period, which, 8, candidates, &count, best, reason, reason_size);
    if (status != CB_OK && status != CB_ENOSPACE) /* (ENOSPACE: more candidates than room; best written) */
        return status;
    cb_set_reason(reason, reason_size, "");
    *value = best[0];
    return CB_OK;
}

/* controller.py's _full_deceleration: TORB (baselines.py: -a_max for |v| / a_max, no swing control) and what it
   does to the rear limit (plan.py's trolley_min_position, payload_min_position), logged as an error. */
static cb_status full_deceleration(cb_planner *p, const cb_request *r, const char *why, cb_plan_log_fn log,
                                   void *log_context, cb_plan *out, cb_fallback_result *result, char *reason,
                                   size_t reason_size)
{
    const cb_rig *rig = &p->limits.rig;
    int direction = travel_direction(r);
    double width = fabs(r->speed) / rig->a_max, speed = direction * r->speed, angle = direction * r->angle;
    double rate = direction * r->rate;
    double breaks[2], level, u[2], v[2], z[4], trolley, payload, final_u, swing, t_min, p_min, lowest;
    cb_response m;
    cb_status status;
    const char *which;
    char held[256] = "", text[CB_PLAN_TEXT_SIZE + 64], a[NUMBER], b[NUMBER];
    plan_head(out, r, direction);
    p->has_stage = 0;
    snprintf(out->name, sizeof out->name, "torb");
    out->family = CB_FULL_DECELERATION;
    out->inputs = 0;
    out->feasible = 1; /* (the BrakingPlan's own flag: a command; the chain reports the request infeasible) */
    out->cycle_time = 0.0;
    out->robust = 0.0;
    out->breaks = p->breaks;
    out->coefficients = p->coefficients;
    out->capacity_segments = p->capacity_segments;
    out->capacity_order = p->capacity_order;
    out->breaks[0] = 0.0;
    if (width > 0.0) {
        out->breaks[1] = width;
        out->coefficients[0] = -rig->a_max * 1.0;
        out->segments = 1;
    }
    result->requested_feasible = 0;
    result->family = CB_FULL_DECELERATION;
    result->inputs = 0;
    if (rig->rear_limit < HUGE_VAL) {
        /* the command mirrored (extrema.py's mirrored; an empty command is one segment of no length) */
        breaks[0] = 0.0;
        breaks[1] = width > 0.0 ? width : 0.0;
        level = width > 0.0 ? -out->coefficients[0] : -0.0;
        m.segments = 1;
        m.order = 1;
        m.omega = p->omega;
        m.length = rig->length;
        m.breaks = breaks;
        m.coefficients = &level;
        m.u = u;
        m.v = v;
        m.z = z;
        u[0] = -0.0;
        v[0] = -speed;
        z[0] = -rate;
        z[1] = -(p->omega * angle);
        if ((status = cb_response_propagate(&m, reason, reason_size)) != CB_OK)
            return status;
        if ((status = best_position(&m, p->period, CB_TROLLEY, &trolley, reason, reason_size)) != CB_OK ||
            (status = best_position(&m, p->period, CB_PAYLOAD, &payload, reason, reason_size)) != CB_OK)
            return status;
        final_u = -u[1];
        swing = v[1] < 1e-9 ? u[1] + m.length * hypot(z[2], z[3]) / m.omega : HUGE_VAL;
        t_min = -trolley;
        t_min = final_u < t_min ? final_u : t_min;
        p_min = -payload;
        p_min = -swing < p_min ? -swing : p_min;
        lowest = p_min <= t_min ? p_min : t_min;
        which = p_min <= t_min ? "payload" : "trolley";
        fmt(rig->rear_limit, 6, b);
        if (lowest >= -rig->rear_limit - CB_REAR_TOL) {
            snprintf(held, sizeof held, "; it keeps trolley and payload within the rear limit R = %s m", b);
        } else {
            fmt(-lowest, 3, a);
            snprintf(held, sizeof held, "; the %s reaches %s m behind the e-stop point, beyond the rear limit "
                                        "R = %s m", which, a, b);
        }
    }
    snprintf(text, sizeof text, "%s: full deceleration until the trolley stands%s", why, held);
    say(log, log_context, 2, text);
    return CB_OK;
}

/* The plan header without its command (the chain's limit plan). */
static void keep_limit_plan(cb_fallback_result *result, const cb_plan *plan)
{
    result->limit_plan = *plan;
    result->limit_plan.segments = 0;
    result->limit_plan.breaks = result->limit_plan.coefficients = NULL;
    result->limit_plan.capacity_segments = result->limit_plan.capacity_order = 0;
    result->has_limit_plan = 1;
}

static int same_variant(const cb_request *a, const cb_request *b)
{
    return a->family == b->family && a->inputs == b->inputs && a->robust == b->robust &&
           (a->shaping_time == b->shaping_time || (isnan(a->shaping_time) && isnan(b->shaping_time)));
}

/* fallback.py's variants: the request, then FALLBACK's variants (family, N or at least min N, robust 0; an own-time
   family drops the shaping time), each distinct request once; returns their count. */
static int variants(const cb_request *r, cb_request out[CB_FALLBACK_VARIANTS])
{
    static const struct { int family, inputs, min_inputs; } table[5] = {
        {0, -1, 0}, {CB_STEPS, -1, 5}, {CB_STEPS, 8, 0}, {CB_POLY, -1, 5}, {CB_TIME_OPTIMAL, 3, 0}};
    int count = 1, i, j, seen;
    out[0] = *r;
    for (i = 0; i < 5; ++i) {
        cb_request v = *r;
        v.family = table[i].family ? table[i].family : r->family;
        v.inputs = table[i].inputs >= 0 ? table[i].inputs : (r->inputs > table[i].min_inputs ? r->inputs
                                                                                             : table[i].min_inputs);
        v.robust = 0.0;
        if (v.family == CB_TIME_OPTIMAL)
            v.shaping_time = NAN;
        for (seen = 0, j = 0; j < count; ++j)
            seen |= same_variant(&out[j], &v);
        if (!seen)
            out[count++] = v;
    }
    return count;
}

static const char *family_name(int family)
{
    return family == CB_STEPS ? "steps" : family == CB_POLY ? "poly" : "time-optimal";
}

cb_status cb_plan_with_fallback(cb_planner *p, const cb_request *r, cb_progress progress, void *context,
                                cb_plan_log_fn log, void *log_context, cb_plan *out, cb_fallback_result *result,
                                int *cancelled, char *reason, size_t reason_size)
{
    cb_request list[CB_FALLBACK_VARIANTS];
    trial_budget trials;
    cb_status status;
    int count, i, n;
    char text[2 * CB_PLAN_TEXT_SIZE + 128], name[CB_PLAN_TEXT_SIZE], e[NUMBER];
    cb_set_reason(reason, reason_size, "");
    if (p == NULL || r == NULL || out == NULL || result == NULL || cancelled == NULL)
        return fail(reason, reason_size, CB_EINVAL, "cb_plan_with_fallback: a NULL argument");
    *cancelled = 0;
    memset(result, 0, sizeof *result);
    if (!valid_request(p, r))
        return fail(reason, reason_size, CB_EINVAL, "cb_plan_with_fallback: the request is out of range or beyond "
                                                    "the planner's limits (its rig, N, robustness, times)");
    n = r->family == CB_TIME_OPTIMAL ? 0 : r->inputs;
    plan_name(r->family, n, r->robust, name, sizeof name);
    /* with a rear limit, the impossible-stop proof first (plan.py's shaped_stop_impossible) */
    if (p->limits.rig.rear_limit < HUGE_VAL && !(r->speed == 0.0 && r->angle == 0.0 && r->rate == 0.0)) {
        int direction = travel_direction(r);
        double speed = direction * r->speed;
        char why[CB_PLAN_TEXT_SIZE];
        status = cb_apply_braking(&p->limits.rig, speed, direction * r->angle, direction * r->rate, r->cycle_time,
                                  p->braking, p->braking_doubles, &p->stage, reason, reason_size);
        if (status != CB_OK)
            return status;
        if ((status = broken_limit(p, speed, why, sizeof why, reason, reason_size)) != CB_OK)
            return status;
        if (why[0] == '\0') {
            double horizon = p->period * CB_DEFAULT_MAX_PERIODS;
            if (cb_proof_work_size(&p->limits.rig, horizon) > p->proof_bytes)
                return fail(reason, reason_size, CB_ENOSPACE, "cb_plan_with_fallback: the proof's horizon is beyond "
                                                              "the planner's max shaping time");
            status = cb_no_shaped_stop(&p->limits.rig, &p->stage.end, p->stage.safety_limit, horizon, p->proof_work,
                                       p->proof_bytes, why, sizeof why, reason, reason_size);
            if (status != CB_OK)
                return status;
            if (why[0] != '\0') {
                cb_plan *proof = &result->limit_plan;
                plan_head(proof, r, direction);
                snprintf(proof->name, sizeof proof->name, "%s", name);
                proof->has_stage = 1;
                proof->alpha = p->stage.alpha;
                proof->braking_time = p->stage.duration_applied;
                proof->safety_limit = p->stage.safety_limit;
                snprintf(proof->reason, sizeof proof->reason, "%s", why);
                result->has_limit_plan = 1;
                snprintf(text, sizeof text, "%s infeasible, no family searched: %s", name, why);
                say(log, log_context, 1, text);
                return full_deceleration(p, r, "no shaped stop exists", log, log_context, out, result, reason,
                                         reason_size);
            }
        }
    }
    count = variants(r, list);
    trials.progress = progress;
    trials.context = context;
    trials.left = p->limits.fallback_trials;
    trials.caller_ended = trials.out_of_trials = 0;
    for (i = 0; i < count; ++i) {
        const cb_request *v = &list[i];
        int requested = i == 0, ended = 0;
        if (progress != NULL && progress(context, NAN) != 0) {
            *cancelled = 1;
            return CB_OK;
        }
        status = cb_plan_calculate(p, v, requested ? caller_progress : trial_progress, &trials, out, &ended, reason,
                                   reason_size);
        if (status != CB_OK)
            return status;
        if (ended && trials.caller_ended) {
            *cancelled = 1;
            return CB_OK;
        }
        if (ended && trials.out_of_trials) {
            char stopped[CB_PLAN_TEXT_SIZE];
            plan_name(v->family, v->family == CB_TIME_OPTIMAL ? 0 : v->inputs, v->robust, stopped, sizeof stopped);
            snprintf(text, sizeof text, "the fallback families tried %d shaping times without meeting the limits; "
                                        "stopped at %s", p->limits.fallback_trials, stopped);
            say(log, log_context, 1, text);
            break;
        }
        if (out->has_stage)
            keep_limit_plan(result, out);
        else if (out->feasible) /* at rest: the plan's stage is all zeros, X = 0 */
            keep_limit_plan(result, out);
        if (out->feasible) {
            if (!requested) {
                fmt(r->robust, 6, e);
                snprintf(text, sizeof text, "the requested %s plan (N = %d, robust %s) is infeasible here; fell back "
                                            "to %s", family_name(r->family), r->inputs, e, out->name);
                say(log, log_context, 1, text);
            }
            result->requested_feasible = requested;
            result->family = v->family;
            result->inputs = v->inputs;
            return CB_OK;
        }
        snprintf(text, sizeof text, "%s infeasible: %s", out->name, out->reason);
        say(log, log_context, 1, text);
    }
    return full_deceleration(p, r, "no shaping family meets the limits", log, log_context, out, result, reason,
                             reason_size);
}
