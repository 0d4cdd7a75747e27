/* The C core's e-stop controller (cranebrake/core/cb_controller.c) on its own, with a trivial provider: a fixed
   plan of two constant pieces, -a_max over the job's braking stage as applied, then +0.3 m/s^2 for 0.25 s
   (not a real stop: the state machine is under test, the plans are the planner's business). Checked against
   docs/method.md §6 directly: the pass-through and its clip, 0 while an e-stop waits for a cycle, the latch in
   a step and in a command, the replay on the grid (exact levels, sign of travel), the lazy provider call (only
   at the step that ends the window; the job taken once, submitted), stop_time and safety_limit, the end of the
   plan and its log text, the residual swing, rest -> drive on release, the refusal of a long step, a failing
   provider, full deceleration's safety limit, the capacity and argument errors. Prints one summary line. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cb_bases.h"
#include "cb_controller.h"

#include "check.h"

typedef struct {
    int calls, submitted, fail, full, segments;
    double level;
} provider_state;

typedef struct {
    int count;
    char last[CB_CONTROLLER_MESSAGE_SIZE];
    char first[CB_CONTROLLER_MESSAGE_SIZE];
} log_state;

static cb_status provider(void *ctx, const cb_plan_job *job, cb_plan *out, int *feasible, int *running_family,
                          int *running_inputs, double *limit, char *reason, size_t reason_size)
{
    provider_state *p = (provider_state *)ctx;
    double tb = job->stage.duration_applied;
    ++p->calls;
    p->submitted = job->submitted;
    if (p->fail) {
        cb_set_reason(reason, reason_size, "no plan today");
        return CB_EFAIL;
    }
    out->direction = job->direction;
    out->cycle_time = job->cycle;
    out->order = 1;
    if (p->full) { /* full deceleration until the trolley stands: no stage, X of the limit plan */
        out->segments = 1;
        out->breaks[0] = 0.0, out->breaks[1] = fabs(job->speed) / 0.9;
        out->coefficients[0] = -0.9;
        out->has_stage = 0;
        snprintf(out->name, sizeof out->name, "torb");
        *feasible = 0, *running_family = CB_FULL_DECELERATION, *running_inputs = 0;
        *limit = job->direction * job->stage.safety_limit;
        return CB_OK;
    }
    out->segments = p->segments;
    if (p->segments > out->capacity_segments)   /* a provider that ignores the room: the controller refuses */
        return CB_OK;
    out->breaks[0] = 0.0;
    for (int m = 1; m <= p->segments; ++m)
        out->breaks[m] = tb + 0.25 * (m - 1) / (p->segments - 1);
    out->coefficients[0] = -0.9;
    for (int m = 1; m < p->segments; ++m)
        out->coefficients[m] = p->level;
    out->has_stage = 1;
    out->safety_limit = job->stage.safety_limit;
    snprintf(out->name, sizeof out->name, "fixed-test-plan");
    *feasible = 1, *running_family = CB_STEPS, *running_inputs = 4;
    *limit = NAN;
    return CB_OK;
}

static void logger(void *ctx, const char *level, const char *message)
{
    log_state *l = (log_state *)ctx;
    (void)level;
    if (l->count++ == 0)
        snprintf(l->first, sizeof l->first, "%s", message);
    snprintf(l->last, sizeof l->last, "%s", message);
}

typedef struct {
    void *block;
    cb_controller *c;
    provider_state p;
    log_state l;
} fixture;

static cb_status make(fixture *f, int lazy, double cycle_time)
{
    cb_controller_config config;
    cb_controller_capacity capacity = {8, 1, 8, 0};
    size_t size = cb_controller_size(&capacity);
    memset(f, 0, sizeof *f);
    memset(&config, 0, sizeof config);
    f->p.segments = 2, f->p.level = 0.3;
    config.rig.length = 0.5, config.rig.a_max = 0.9, config.rig.gravity = 9.81;
    config.rig.v_max = HUGE_VAL, config.rig.rear_limit = HUGE_VAL;
    config.family = CB_STEPS, config.inputs = 4;
    snprintf(config.family_name, sizeof config.family_name, "steps");
    config.cycle_time = cycle_time;
    config.lazy = lazy;
    config.provider = provider, config.provider_ctx = &f->p;
    config.log = logger, config.log_ctx = &f->l;
    f->block = malloc(size);
    return cb_controller_init(f->block, size, &config, &capacity, &f->c, NULL, 0);
}

static cb_measurement meas(int e_stop, double a_ref, double v, double theta, double dtheta)
{
    cb_measurement m;
    m.e_stop = e_stop, m.a_ref = a_ref, m.v_trolley = v, m.theta = theta, m.dtheta = dtheta;
    return m;
}

/* A stop on a 10 ms grid latched by a step at t = 0.1 (fixed cycle), then rest and release. */
static void test_fixed_grid(int lazy, double speed)
{
    fixture f;
    cb_controller_outputs o;
    cb_measurement m;
    double a = 1.0, h = 0.01, tb, d = speed > 0 ? 1.0 : -1.0;
    char reason[CB_REASON_SIZE];
    int k, calls_in_window = -1;
    const cb_plan_job *job;
    check(make(&f, lazy, 0.0) == CB_OK, "init");
    m = meas(0, 2.0, speed, 0.0, 0.0);
    check(cb_controller_command(f.c, 0.0, &m, &a, reason, sizeof reason) == CB_OK && a == 0.9, "a_ref clipped");
    m.a_ref = NAN;
    check(cb_controller_command(f.c, 0.0, &m, &a, NULL, 0) == CB_OK && a == 0.0, "a_ref NaN: 0");
    m = meas(1, 0.5, speed, 0.0, 0.0);
    check(cb_controller_command(f.c, 0.0, &m, &a, NULL, 0) == CB_OK && a == 0.0 && f.p.calls == 0,
          "e-stop before any step: 0, no latch (no cycle known)");
    m.e_stop = 0;
    for (k = 0; k < 10; ++k)
        check(cb_controller_step(f.c, k * h, h, &m, NULL, 0) == CB_OK, "drive step");
    m.e_stop = 1;
    check(cb_controller_step(f.c, 10 * h, h, &m, reason, sizeof reason) == CB_OK, "latching step");
    cb_controller_outputs_of(f.c, &o);
    check(o.mode == CB_BRAKING && o.origin == 11 * h && o.seen == 10 * h, "latched in the step: plan from t + h");
    check(o.pending == 0.0, "nothing read for the step: 0 held");
    tb = cb_controller_window(f.c)->stage.duration_applied;
    check(tb > 0 && fabs(tb / h - floor(tb / h + 0.5)) < 1e-9, "the braking stage lasts whole cycles");
    job = cb_controller_take_job(f.c);
    if (lazy) {
        check(job != NULL && job->submitted && f.p.calls == 0 && o.planning && o.stop_time == 0.0,
              "lazy: the job recorded, not planned");
        check(cb_controller_take_job(f.c) == NULL, "the job is taken once");
        check(strstr(f.l.last, "planning the steps shaping stage in the background") != NULL, "latch message (lazy)");
    } else {
        check(job == NULL && f.p.calls == 1 && !o.planning, "planned in the latching call");
        check(strncmp(f.l.last, "e-stop latched at t = 0.1 s: fixed-test-plan, stop in ", 54) == 0,
              "latch message");
    }
    for (k = 11;; ++k) {
        double t = k * h, expected;
        double tau = t - 11 * h;
        check(cb_controller_command(f.c, t, &m, &a, NULL, 0) == CB_OK, "command while braking");
        expected = tau + 1e-9 * h < tb ? -0.9 * d : (tau + 1e-9 * h < tb + 0.25 ? 0.3 * d : 0.0);
        check(a == expected, "the plan replayed on the grid, exact levels in the plant axis");
        if (cb_controller_step(f.c, t, h, &m, NULL, 0) != CB_OK)
            check(0, "braking step");
        if (lazy && calls_in_window < 0 && f.p.calls == 1)
            calls_in_window = k;
        cb_controller_outputs_of(f.c, &o);
        if (o.mode == CB_REST)
            break;
        if (k > 1000) {
            check(0, "the plan never ended");
            break;
        }
    }
    if (lazy) {
        check(f.p.submitted == 1, "the provider was called for the submitted job");
        double end = 11 * h + cb_controller_window(f.c)->length;
        check(calls_in_window * h < end - 1e-9 && (calls_in_window + 1) * h >= end - 1e-9,
              "planned in the step that reaches the end of the window");
    }
    check(fabs(o.stop_time - (h + tb + 0.25)) < 1e-12, "stop_time from the e-stop");
    check(o.safety_limit == d * cb_controller_window(f.c)->stage.safety_limit && o.safety_limit * d > 0,
          "safety limit in the plant axis");
    check(strncmp(f.l.last, "plan complete at t = ", 21) == 0, "plan complete message");
    m = meas(1, 0.0, 0.0, 0.01, 0.02);
    check(cb_controller_step(f.c, (k + 1) * h, h, &m, NULL, 0) == CB_OK, "rest step");
    cb_controller_outputs_of(f.c, &o);
    check(o.residual_swing == hypot(0.01, 0.02 / sqrt(9.81 / 0.5)), "residual swing measured after the plan");
    m.a_ref = 0.4;
    check(cb_controller_command(f.c, (k + 2) * h, &m, &a, NULL, 0) == CB_OK && a == 0.0, "rest: 0 while e-stop");
    m.e_stop = 0;
    check(cb_controller_step(f.c, (k + 2) * h, h, &m, NULL, 0) == CB_OK, "release step");
    check(cb_controller_command(f.c, (k + 3) * h, &m, &a, NULL, 0) == CB_OK && a == 0.4, "drive again");
    free(f.block);
}

static void test_command_latch_and_refusal(void)
{
    fixture f;
    cb_measurement m = meas(0, 0.0, 0.27, 0.0, 0.0);
    cb_controller_outputs o;
    char reason[CB_REASON_SIZE];
    double a;
    check(make(&f, 0, 0.01) == CB_OK, "init (cycle time)");
    m.e_stop = 1;
    check(cb_controller_command(f.c, 0.0, &m, &a, NULL, 0) == CB_OK && a == -0.9, "latched by a command");
    cb_controller_outputs_of(f.c, &o);
    check(o.origin == 0.0 && o.seen == 0.0 && f.p.calls == 1, "origin = t");
    check(cb_controller_step(f.c, 0.0, 12.5, &m, reason, sizeof reason) == CB_EINVAL, "a step longer than the stop");
    check(strncmp(reason, "communication step size 12.5 s is longer than the whole stop (", 62) == 0 &&
          strstr(reason, "s): the braking command cannot be held that long") != NULL, "its reason");
    check(cb_controller_step(f.c, 0.0, 0.01, &m, NULL, 0) == CB_OK, "the next step is fine");
    free(f.block);
}

static void test_provider_failure_and_full_deceleration(void)
{
    fixture f;
    cb_measurement m = meas(1, 0.0, -0.27, 0.0, 0.0);
    cb_controller_outputs o;
    char reason[CB_REASON_SIZE];
    double a;
    check(make(&f, 0, 0.01) == CB_OK, "init");
    f.p.fail = 1;
    check(cb_controller_command(f.c, 0.0, &m, &a, reason, sizeof reason) == CB_EFAIL &&
          strcmp(reason, "no plan today") == 0, "the provider's failure with its reason");
    f.p.fail = 0, f.p.full = 1;
    check(cb_controller_command(f.c, 0.0, &m, &a, NULL, 0) == CB_OK && a == 0.9, "full deceleration, reversed");
    cb_controller_outputs_of(f.c, &o);
    check(o.running_family == CB_FULL_DECELERATION && o.fallback && !o.feasible, "running: full deceleration");
    check(o.safety_limit == -cb_controller_window(f.c)->stage.safety_limit, "the limit plan's X");
    free(f.block);
    check(make(&f, 0, 0.01) == CB_OK, "init");
    f.p.segments = 9;   /* more than the capacity of 8 */
    check(cb_controller_command(f.c, 0.0, &m, &a, reason, sizeof reason) == CB_EINVAL, "a plan beyond the storage");
    free(f.block);
}

/* A provider that answers CB_ENOSPACE while the plan does not fit: the call leaves the controller as it was;
   moved into a larger block (cb_controller_move) the same call succeeds, with the same job; then the moved
   controller runs the stop (lazy: the job recorded at the latch survives the move). */
static cb_status picky(void *ctx, const cb_plan_job *job, cb_plan *out, int *feasible, int *running_family,
                       int *running_inputs, double *limit, char *reason, size_t reason_size)
{
    provider_state *p = (provider_state *)ctx;
    if (out->capacity_segments < p->segments) {
        ++p->calls;
        cb_set_reason(reason, reason_size, "no room");
        return CB_ENOSPACE;
    }
    return provider(ctx, job, out, feasible, running_family, running_inputs, limit, reason, reason_size);
}

static void test_move(void)
{
    provider_state p;
    cb_controller_config config;
    cb_controller_capacity small = {2, 1, 2, 0}, large = {8, 1, 8, 0}, tiny = {1, 1, 1, 0};
    cb_controller *c, *moved;
    cb_controller_outputs before, after;
    cb_measurement m = meas(0, 0.0, 0.27, 0.0, 0.0);
    void *block = malloc(cb_controller_size(&small)), *bigger = malloc(cb_controller_size(&large));
    double a = 0.0, h = 0.01;
    int k, status = CB_OK;
    memset(&p, 0, sizeof p);
    memset(&config, 0, sizeof config);
    p.segments = 5, p.level = 0.3;
    config.rig.length = 0.5, config.rig.a_max = 0.9, config.rig.gravity = 9.81;
    config.rig.v_max = config.rig.rear_limit = HUGE_VAL;
    config.family = CB_STEPS, config.inputs = 4, config.lazy = 1;
    config.provider = picky, config.provider_ctx = &p;
    check(cb_controller_init(block, cb_controller_size(&small), &config, &small, &c, NULL, 0) == CB_OK, "init small");
    check(cb_controller_step(c, 0.0, h, &m, NULL, 0) == CB_OK, "drive step");
    m.e_stop = 1;
    check(cb_controller_step(c, h, h, &m, NULL, 0) == CB_OK && cb_controller_take_job(c) != NULL, "lazy latch");
    for (k = 2; k < 200 && status == CB_OK; ++k) {
        cb_controller_outputs_of(c, &before);
        status = cb_controller_command(c, k * h, &m, &a, NULL, 0);
        if (status == CB_OK)
            status = cb_controller_step(c, k * h, h, &m, NULL, 0);
    }
    --k;
    cb_controller_outputs_of(c, &after);
    check(status == CB_ENOSPACE && p.calls == 1 && after.job == 1 && after.plan_slot == -1,
          "CB_ENOSPACE: the job still handed over, no plan");
    check(cb_controller_move(c, bigger, cb_controller_size(&small), &large, &moved, NULL, 0) == CB_ENOSPACE,
          "move into a small block");
    check(cb_controller_move(c, bigger, cb_controller_size(&large), &tiny, &moved, NULL, 0) == CB_EINVAL,
          "move into a smaller capacity");
    check(cb_controller_move(c, bigger, cb_controller_size(&large), &large, &moved, NULL, 0) == CB_OK, "move");
    free(block);
    status = cb_controller_step(moved, k * h, h, &m, NULL, 0);
    check(status == CB_OK && p.calls == 2 && p.submitted == 1, "the repeated step plans the same job");
    for (++k; k < 400; ++k) {
        cb_controller_outputs_of(moved, &after);
        if (after.mode == CB_REST)
            break;
        check(cb_controller_command(moved, k * h, &m, &a, NULL, 0) == CB_OK &&
              cb_controller_step(moved, k * h, h, &m, NULL, 0) == CB_OK, "the moved controller runs");
    }
    check(after.mode == CB_REST && after.origin == 2 * h, "the moved controller ends the stop");
    (void)before;
    free(bigger);
}

static void test_arguments(void)
{
    cb_controller_capacity capacity = {8, 1, 8, 0}, bad = {0, 1, 8, 0};
    cb_controller_config config;
    cb_controller *c;
    double block[8];
    cb_measurement m = meas(1, 0.0, 0.0, 1.6, 0.0);
    const char *name = NULL, *why = NULL;
    double value = 0.0;
    char text[64];
    memset(&config, 0, sizeof config);
    check(cb_controller_size(&bad) == 0, "size of a bad capacity");
    check(cb_controller_init(block, sizeof block, &config, &capacity, &c, NULL, 0) == CB_ENOSPACE, "small block");
    check(cb_measurement_bad(&m, &name, &value, &why) && strcmp(name, "theta") == 0 && value == 1.6 &&
          strncmp(why, "outside", 7) == 0, "theta outside +-pi/2");
    m.theta = 0.0, m.v_trolley = INFINITY;
    check(cb_measurement_bad(&m, &name, &value, &why) && strcmp(name, "v_trolley") == 0 &&
          strcmp(why, "not finite") == 0, "v_trolley not finite");
    m.v_trolley = 0.0;
    check(!cb_measurement_bad(&m, NULL, NULL, NULL), "a good measurement");
    cb_format_repr(0.01, text, sizeof text);
    check(strcmp(text, "0.01") == 0, "repr 0.01");
    cb_format_repr(1e-05, text, sizeof text);
    check(strcmp(text, "1e-05") == 0, "repr 1e-05");
    cb_format_repr(12.0, text, sizeof text);
    check(strcmp(text, "12.0") == 0, "repr 12.0");
}

int main(void)
{
    test_fixed_grid(0, 0.27);
    test_fixed_grid(1, 0.27);
    test_fixed_grid(0, -0.4);
    test_fixed_grid(1, -0.4);
    test_command_latch_and_refusal();
    test_provider_failure_and_full_deceleration();
    test_move();
    test_arguments();
    printf("%d checks; %d failures\n", checks, failures);
    return failures != 0;
}
