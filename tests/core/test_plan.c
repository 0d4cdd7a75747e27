/* The C core's plan assembly and fallback chain (cranebrake/core/cb_plan.c, cb_planner.h) on recorded requests
   of the frozen Python planner (tests/oracle/plan.py, fallback.py): the steps-4 stop at L = 2.5 m (its stop
   time to 1e-9 s, name, inputs meeting the command), the empty plan at rest, the e-stop beyond v_max (its
   text), the scan's reason of a short search with the limits' note absent, cancellation by the progress
   callback, the time-optimal family without its stage (CB_EINVAL), the limits' and workspace's errors; the
   fallback chain: the requested plan feasible, and the proof first at R = 0.1 m (its log and TORB). One
   planner workspace malloc'ed per test. With --layout: the structs' sizes and offsets for the ctypes check
   (tests/unit/test_core_plan.py). Prints one summary line; exit status 0 when every check holds. */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cb_bases.h"
#include "cb_planner.h"

#include "check.h"

static cb_rig rig_of(double length, double a_max, double v_max, double rear)
{
    cb_rig rig;
    rig.length = length;
    rig.a_max = a_max;
    rig.gravity = 9.81;
    rig.v_max = v_max;
    rig.rear_limit = rear;
    return rig;
}

static cb_request request_of(cb_rig rig, double speed, int family, int inputs)
{
    cb_request r;
    memset(&r, 0, sizeof r);
    r.rig = rig;
    r.speed = speed;
    r.family = family;
    r.inputs = inputs;
    r.shaping_time = NAN;
    r.max_shaping_time = NAN;
    return r;
}

static cb_planner *make(cb_rig rig, double max_speed, void **work)
{
    cb_planner_limits l;
    cb_planner *p = NULL;
    size_t size;
    memset(&l, 0, sizeof l);
    l.rig = rig;
    l.max_inputs = 8;
    l.max_shaping_time = NAN;
    l.max_speed = max_speed;
    size = cb_planner_size(&l);
    check(size > 0, "cb_planner_size of valid limits");
    *work = malloc(size);
    check(cb_planner_init(&l, *work, size, &p, NULL, 0) == CB_OK, "cb_planner_init");
    return p;
}

static int counted(void *context, double T)
{
    int *count = context;
    (void)T;
    ++*count;
    return 0;
}

static int stop_at_third(void *context, double T)
{
    int *count = context;
    (void)T;
    return ++*count >= 3;
}

typedef struct {
    int count, levels[4];
    char texts[4][1200];
} logged;

static void keep(void *context, int level, const char *text)
{
    logged *l = context;
    if (l->count < 4) {
        l->levels[l->count] = level;
        snprintf(l->texts[l->count], sizeof l->texts[0], "%s", text);
    }
    ++l->count;
}

static void test_plans(void)
{
    void *work;
    cb_planner *p = make(rig_of(2.5, 0.8, HUGE_VAL, HUGE_VAL), 1.0, &work);
    cb_request r = request_of(rig_of(2.5, 0.8, HUGE_VAL, HUGE_VAL), 1.0, CB_STEPS, 4);
    cb_plan out;
    int cancelled = 1, count = 0, m;
    char reason[CB_REASON_SIZE];
    double sum = 0.0;
    check(cb_plan_calculate(p, &r, counted, &count, &out, &cancelled, reason, sizeof reason) == CB_OK, reason);
    check(!cancelled && out.feasible && out.direction == 1 && count > 0, "steps-4 feasible, progress called");
    check(fabs(out.breaks[out.segments] - 3.90815034415046) <= 1e-9, "steps-4: the oracle's stop time");
    check(strcmp(out.name, "proposed-steps-4") == 0 && out.reason[0] == '\0' && out.note[0] == '\0', out.name);
    check(out.segments == 5 && out.order == 1 && out.n_inputs == 4, "braking + 4 steps");
    check(out.coefficients[0] == -0.8 && out.breaks[1] == out.braking_time, "the braking head");
    for (m = 0; m < 4; ++m)
        check(out.coefficients[1 + m] == out.inputs_values[m], "the steps' levels are the inputs");
    for (m = 0; m < out.segments; ++m)
        sum += out.coefficients[m] * (out.breaks[m + 1] - out.breaks[m]);
    check(fabs(sum + 1.0) <= 1e-9, "the command takes the speed off");
    /* at rest */
    r.speed = 0.0;
    check(cb_plan_calculate(p, &r, NULL, NULL, &out, &cancelled, NULL, 0) == CB_OK, "at rest");
    check(out.feasible && out.segments == 0 && !out.has_stage && out.shaping_time == 0.0, "at rest: empty plan");
    /* a short search: the scan's reason, no limits' note */
    r.speed = 0.8;
    r.rig = rig_of(2.5, 0.8, HUGE_VAL, HUGE_VAL);
    r.max_shaping_time = 0.5;
    check(cb_plan_calculate(p, &r, NULL, NULL, &out, &cancelled, NULL, 0) == CB_OK, "short search");
    check(!out.feasible && strncmp(out.reason, "no shaping time up to 0.5 s meets every limit (steps, N = 4)", 60) == 0 &&
          out.segments == 1 && isnan(out.shaping_time), out.reason);
    /* cancellation */
    r.max_shaping_time = NAN;
    count = 0;
    check(cb_plan_calculate(p, &r, stop_at_third, &count, &out, &cancelled, NULL, 0) == CB_OK && cancelled &&
          count == 3, "progress ends the search");
    /* time-optimal: the stage in the core; on a grid without a band handed back (CB_EFAIL); out-of-range requests */
    check(cb_planner_has_time_optimal(), "the time-optimal stage is in the core");
    r.family = CB_TIME_OPTIMAL;
    check(cb_plan_calculate(p, &r, NULL, NULL, &out, &cancelled, reason, sizeof reason) == CB_OK, reason);
    check(out.feasible && strcmp(out.name, "time-optimal") == 0 && out.order == 1 && out.n_inputs == 0 &&
          out.shaping_time > 0.0 && out.breaks[1] == out.braking_time, "time-optimal: a plan after the braking");
    for (sum = 0.0, m = 0; m < out.segments; ++m)
        sum += out.coefficients[m] * (out.breaks[m + 1] - out.breaks[m]);
    check(fabs(sum + 0.8) <= 1e-9, "time-optimal: the command takes the speed off");
    r.cycle_time = 0.01;
    check(cb_plan_calculate(p, &r, NULL, NULL, &out, &cancelled, reason, sizeof reason) == CB_EFAIL &&
          strstr(reason, "_sampled_near") != NULL, "time-optimal on a grid: handed back");
    r.cycle_time = 0.0;
    r.family = CB_STEPS;
    r.inputs = 9;
    check(cb_plan_calculate(p, &r, NULL, NULL, &out, &cancelled, NULL, 0) == CB_EINVAL, "N beyond the limits");
    r.inputs = 4;
    r.rig.length = 2.0;
    check(cb_plan_calculate(p, &r, NULL, NULL, &out, &cancelled, NULL, 0) == CB_EINVAL, "another rig");
    check(cb_plan_calculate(NULL, &r, NULL, NULL, &out, &cancelled, NULL, 0) == CB_EINVAL, "NULL planner");
    free(work);
}

static void test_speed_limit(void)
{
    void *work;
    cb_rig rig = rig_of(2.0, 0.9, 0.2, HUGE_VAL);
    cb_planner *p = make(rig, 0.27, &work);
    cb_request r = request_of(rig, 0.27, CB_STEPS, 4);
    cb_plan out;
    int cancelled;
    check(cb_plan_calculate(p, &r, NULL, NULL, &out, &cancelled, NULL, 0) == CB_OK, "v_max broken: planned");
    check(!out.feasible && strcmp(out.reason, "the trolley speed 0.27 m/s at the e-stop already exceeds v_max = 0.2 "
                                              "m/s") == 0, out.reason);
    check(out.segments == 1 && out.coefficients[0] == -0.9, "the braking command only");
    free(work);
}

static void test_fallback(void)
{
    void *work;
    cb_rig rig = rig_of(2.0, 0.9, HUGE_VAL, 0.1);
    cb_planner *p = make(rig, 0.5, &work);
    cb_request r = request_of(rig_of(2.0, 0.9, HUGE_VAL, HUGE_VAL), 0.5, CB_STEPS, 4);
    cb_plan out;
    cb_fallback_result result;
    logged log;
    int cancelled;
    char reason[CB_REASON_SIZE];
    void *free_work;
    cb_planner *free_planner = make(r.rig, 0.5, &free_work);
    memset(&log, 0, sizeof log);
    check(cb_plan_with_fallback(free_planner, &r, NULL, NULL, keep, &log, &out, &result, &cancelled, reason,
                                sizeof reason) == CB_OK, reason);
    check(result.requested_feasible && result.family == CB_STEPS && result.inputs == 4 && log.count == 0 &&
          out.feasible && result.has_limit_plan && result.limit_plan.safety_limit == out.safety_limit,
          "the requested plan runs");
    /* R = 0.1 m: the proof first, then full deceleration */
    r = request_of(rig, 0.27, CB_STEPS, 4);
    memset(&log, 0, sizeof log);
    check(cb_plan_with_fallback(p, &r, NULL, NULL, keep, &log, &out, &result, &cancelled, reason, sizeof reason) ==
          CB_OK, reason);
    check(!result.requested_feasible && result.family == CB_FULL_DECELERATION && log.count == 2, "proof first");
    check(log.levels[0] == 1 && strstr(log.texts[0], "proposed-steps-4 infeasible, no family searched: no shaping "
                                                     "stage of any family") == log.texts[0], log.texts[0]);
    check(log.levels[1] == 2 && strcmp(log.texts[1], "no shaped stop exists: full deceleration until the trolley "
                                                     "stands; it keeps trolley and payload within the rear limit "
                                                     "R = 0.1 m") == 0, log.texts[1]);
    check(strcmp(out.name, "torb") == 0 && out.segments == 1 && fabs(out.breaks[1] - 0.3) < 1e-15 &&
          out.coefficients[0] == -0.9, "TORB: -a_max for |v| / a_max");
    check(result.has_limit_plan && result.limit_plan.safety_limit > 0.0 && !result.limit_plan.feasible,
          "the limit plan keeps X");
    free(work);
    free(free_work);
}

static void test_limits(void)
{
    cb_planner_limits l;
    cb_planner *p;
    double small[4];
    memset(&l, 0, sizeof l);
    l.rig = rig_of(2.0, 0.9, HUGE_VAL, HUGE_VAL);
    l.max_inputs = 2;
    l.max_shaping_time = NAN;
    check(cb_planner_size(&l) == 0, "N < 3: no size");
    l.max_inputs = 65;
    check(cb_planner_size(&l) == 0, "N > 64: no size");
    l.max_inputs = 4;
    l.min_cycle = -1.0;
    check(cb_planner_size(&l) == 0, "a negative cycle: no size");
    l.min_cycle = 0.0;
    check(cb_planner_init(&l, small, sizeof small, &p, NULL, 0) == CB_ENOSPACE, "a small workspace");
    check(cb_planner_init(&l, NULL, 0, &p, NULL, 0) == CB_EINVAL, "a NULL workspace");
}

int main(int argc, char **argv)
{
    if (argc > 1 && strcmp(argv[1], "--layout") == 0) {
        printf("%zu %zu %zu %zu %zu %zu %zu\n", sizeof(cb_request), offsetof(cb_plan, name), offsetof(cb_plan, breaks),
               sizeof(cb_plan), sizeof(cb_planner_limits), offsetof(cb_fallback_result, limit_plan),
               sizeof(cb_fallback_result));
        return 0;
    }
    test_limits();
    test_plans();
    test_speed_limit();
    test_fallback();
    printf("%d checks; %d failures\n", checks, failures);
    return failures != 0;
}
