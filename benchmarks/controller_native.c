/* benchmarks/controller_core.py's native part: cb_controller_command + cb_controller_step per communication
   step with no Python at all (what a native planner FMU pays per step besides the FMI glue). Reads from stdin
   the rig (L a_max g), the plan the Python provider made for the recorded stream (direction segments order
   cycle_time has_stage safety_limit, breaks, coefficients), then the stream (n, and n lines t h e_stop a_ref v
   theta dtheta) and the phases (first last: call indices); a provider returns that plan. Prints, per phase, the
   median over `repeats` runs of the seconds per command + step pair, one number a line; checks that the
   commands equal the recorded ones (the last column of each stream line) bit for bit, exit 1 otherwise. */
#define _POSIX_C_SOURCE 199309L /* clock_gettime */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "cb_controller.h"

typedef struct {
    int direction, segments, order, has_stage;
    double cycle_time, safety_limit, *breaks, *coefficients;
} fixed_plan;

static cb_status provider(void *ctx, const cb_plan_job *job, cb_plan *out, int *feasible, int *running_family,
                          int *running_inputs, double *limit, char *reason, size_t reason_size)
{
    const fixed_plan *p = (const fixed_plan *)ctx;
    (void)job, (void)reason, (void)reason_size;
    out->direction = p->direction, out->segments = p->segments, out->order = p->order;
    out->cycle_time = p->cycle_time, out->has_stage = p->has_stage, out->safety_limit = p->safety_limit;
    memcpy(out->breaks, p->breaks, sizeof(double) * (size_t)(p->segments + 1));
    memcpy(out->coefficients, p->coefficients, sizeof(double) * (size_t)(p->segments * p->order));
    snprintf(out->name, sizeof out->name, "recorded");
    *feasible = 1, *running_family = 1, *running_inputs = 4, *limit = NAN;
    return CB_OK;
}

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static int by_value(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv)
{
    int repeats = argc > 1 ? atoi(argv[1]) : 7, n, phases, bad = 0;
    fixed_plan plan;
    cb_controller_config config;
    cb_controller_capacity capacity;
    double *t, *h, *a_ref, *v, *theta, *dtheta, *expected, *runs;
    int *e_stop;
    memset(&config, 0, sizeof config);
    if (scanf("%lf %lf %lf", &config.rig.length, &config.rig.a_max, &config.rig.gravity) != 3 ||
        scanf("%d %d %d %lf %d %lf", &plan.direction, &plan.segments, &plan.order, &plan.cycle_time,
              &plan.has_stage, &plan.safety_limit) != 6)
        return 2;
    plan.breaks = malloc(sizeof(double) * (size_t)(plan.segments + 1));
    plan.coefficients = malloc(sizeof(double) * (size_t)(plan.segments * plan.order));
    for (int k = 0; k <= plan.segments; ++k)
        if (scanf("%lf", &plan.breaks[k]) != 1)
            return 2;
    for (int k = 0; k < plan.segments * plan.order; ++k)
        if (scanf("%lf", &plan.coefficients[k]) != 1)
            return 2;
    if (scanf("%d", &n) != 1)
        return 2;
    t = malloc(sizeof(double) * 7 * (size_t)n);
    h = t + n, a_ref = h + n, v = a_ref + n, theta = v + n, dtheta = theta + n, expected = dtheta + n;
    e_stop = malloc(sizeof(int) * (size_t)n);
    for (int k = 0; k < n; ++k)
        if (scanf("%lf %lf %d %lf %lf %lf %lf %lf", &t[k], &h[k], &e_stop[k], &a_ref[k], &v[k], &theta[k], &dtheta[k],
                  &expected[k]) != 8)
            return 2;
    if (scanf("%d", &phases) != 1)
        return 2;
    config.rig.v_max = config.rig.rear_limit = HUGE_VAL;
    config.family = 1, config.inputs = 4;
    snprintf(config.family_name, sizeof config.family_name, "steps");
    config.provider = provider, config.provider_ctx = &plan;
    capacity.max_segments = plan.segments, capacity.max_order = plan.order;
    capacity.max_coefficients = (long)plan.segments * plan.order, capacity.braking_work = 0;
    runs = malloc(sizeof(double) * (size_t)repeats);
    for (int p = 0; p < phases; ++p) {
        int first, last;
        if (scanf("%d %d", &first, &last) != 2)
            return 2;
        for (int r = 0; r < repeats; ++r) {
            size_t size = cb_controller_size(&capacity);
            void *block = malloc(size);
            cb_controller *c;
            double start = 0.0, a;
            if (cb_controller_init(block, size, &config, &capacity, &c, NULL, 0) != CB_OK)
                return 3;
            for (int k = 0; k < last; ++k) {
                cb_measurement m;
                if (k == first)
                    start = now();
                m.e_stop = e_stop[k], m.a_ref = a_ref[k], m.v_trolley = v[k], m.theta = theta[k], m.dtheta = dtheta[k];
                if (cb_controller_command(c, t[k], &m, &a, NULL, 0) != CB_OK ||
                    cb_controller_step(c, t[k], h[k], &m, NULL, 0) != CB_OK)
                    return 4;
                bad |= a != expected[k];
            }
            runs[r] = (now() - start) / (last - first);
            free(block);
        }
        qsort(runs, (size_t)repeats, sizeof(double), by_value);
        printf("%.6e\n", runs[repeats / 2]);
    }
    free(runs), free(t), free(e_stop), free(plan.breaks), free(plan.coefficients);
    return bad;
}
