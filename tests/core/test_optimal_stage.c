/* The C core's time-optimal stage (cranebrake/core/cb_optimal.c) on its own: the fewest-M search (galloping +
   bisection) against a linear scan over thresholds, its trial count (about 2 log2 of the range) and its stop;
   the stage on e-stops chosen here (continuous without limits: the exact bang-bang, whose command must bring
   the crane to rest, within X and a_max; with v_max; with a robust band on a coarse grid: whole cycles,
   every one a step; a stop no limit allows), cancellation through progress, and the argument and workspace
   errors. Prints one summary line; exit status 0 when every check holds. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cb_optimal.h"
#include "cb_response.h"

#define PI 3.14159265358979323846
#define G 9.81

#include "check.h"

typedef struct {
    int threshold, calls, last_M;
} counter;

static cb_status threshold_trial(void *context, int M, int *feasible, int *stop, char *reason, size_t reason_size)
{
    counter *c = context;
    (void)reason;
    (void)reason_size;
    c->calls += 1;
    c->last_M = M;
    *feasible = M >= c->threshold;
    *stop = 0;
    return CB_OK;
}

static cb_status stopping_trial(void *context, int M, int *feasible, int *stop, char *reason, size_t reason_size)
{
    counter *c = context;
    (void)M;
    (void)reason;
    (void)reason_size;
    c->calls += 1;
    *feasible = 0;
    *stop = c->calls >= 3;
    return CB_OK;
}

static void test_fewest_feasible(void)
{
    char reason[CB_REASON_SIZE];
    int found, stop, all_ok = 1, calls_ok = 1, last_ok = 1;
    for (int first = 1; first <= 40; first += 13)
        for (int span = 0; span <= 70; ++span)
            for (int threshold = first - 2; threshold <= first + span + 2; ++threshold) {
                int last = first + span, linear = 0, bound = 2;
                counter c = {threshold, 0, 0};
                for (int M = first; M <= last; ++M)
                    if (M >= threshold) {
                        linear = M;
                        break;
                    }
                if (cb_fewest_feasible(first, last, threshold_trial, &c, &found, &stop, reason, sizeof reason) !=
                    CB_OK)
                    all_ok = 0;
                all_ok &= found == linear && !stop;
                for (int s = span + 1; s > 1; s /= 2)
                    bound += 2;
                calls_ok &= c.calls <= bound;
                if (linear == 0)
                    last_ok &= c.last_M == last;  /* the reason comes from the trial at `last` */
            }
    check(all_ok, "the gallop + bisection finds the linear scan's fewest M on every threshold");
    check(calls_ok, "the gallop + bisection tries at most 2 log2(span) + 2 counts");
    check(last_ok, "with none feasible the last count tried is `last`");
    {
        counter c = {1000, 0, 0};
        check(cb_fewest_feasible(5, 100, stopping_trial, &c, &found, &stop, reason, sizeof reason) == CB_OK &&
                  stop == 1 && c.calls == 3 && found == 0, "a stop ends the search at once");
        check(cb_fewest_feasible(5, 4, threshold_trial, &c, &found, &stop, reason, sizeof reason) == CB_OK &&
                  found == 0 && c.calls == 3, "an empty range tries nothing");
        check(cb_fewest_feasible(1, 4, NULL, &c, &found, &stop, reason, sizeof reason) == CB_EINVAL,
              "no trial: CB_EINVAL");
    }
}

/* an e-stop at the start of shaping: at u = 0 moving at v, the swing z, the limit X ahead */
static cb_problem_params params_of(double L, double a, double v, double zr, double zi, double X, double v_max,
                                   double cycle)
{
    cb_problem_params p;
    memset(&p, 0, sizeof p);
    p.limits.omega = sqrt(G / L);
    p.limits.length = L;
    p.limits.u = 0.0;
    p.limits.v = v;
    p.limits.z[0] = zr;
    p.limits.z[1] = zi;
    p.limits.limit = X;
    p.limits.a_eff = a * (1.0 - 1e-9);
    p.limits.has_v_max = v_max > 0.0;
    p.limits.v_max = v_max;
    p.a_max = a;
    p.period = 2.0 * PI / p.limits.omega;
    p.cycle = cycle;
    return p;
}

/* the crane at rest at the end of the command, |u''| <= a_max, the trolley and payload within X (sampled) */
static int rests_within(const cb_problem_params *p, const cb_optimal_result *out, double *worst_x)
{
    double *space = malloc(sizeof(double) * (size_t)(5 * out->pieces + 4)), state[CB_RESPONSE_FIELDS];
    cb_response r;
    int ok = 1;
    r.segments = out->pieces;
    r.order = 1;
    r.omega = p->limits.omega;
    r.length = p->limits.length;
    r.breaks = out->breaks;
    r.coefficients = space;
    memcpy(space, out->levels, sizeof(double) * (size_t)out->pieces);
    r.u = space + out->pieces;
    r.v = r.u + out->pieces + 1;
    r.z = r.v + out->pieces + 1;
    r.u[0] = p->limits.u;
    r.v[0] = p->limits.v;
    r.z[0] = p->limits.z[0];
    r.z[1] = p->limits.z[1];
    ok &= cb_response_propagate(&r, NULL, 0) == CB_OK;
    ok &= fabs(r.v[out->pieces]) < 1e-9 && hypot(r.z[2 * out->pieces], r.z[2 * out->pieces + 1]) < 1e-9;
    for (int m = 0; m < out->pieces; ++m)
        ok &= fabs(out->levels[m]) <= p->a_max * (1 + 1e-12) && out->breaks[m + 1] >= out->breaks[m];
    *worst_x = -HUGE_VAL;
    for (int i = 0; i <= 2000; ++i) {
        double t = out->T * i / 2000.0;
        cb_response_at_one(&r, t, state);
        *worst_x = fmax(*worst_x, fmax(state[2], state[5]));
    }
    free(space);
    return ok;
}

static int cancel_at_5(void *context, double T)
{
    int *calls = context;
    (void)T;
    return ++*calls >= 5;
}

static int count_calls(void *context, double T)
{
    int *calls = context;
    (void)T;
    ++*calls;
    return 0;
}

static void *workspace_for(const cb_problem_params *p, double t_max, size_t *size)
{
    *size = cb_time_optimal_workspace_size(p, t_max, 1.0);
    return *size ? malloc(*size) : NULL;
}

static void test_stage(void)
{
    char reason[CB_REASON_SIZE];
    cb_optimal_result out;
    int cancelled = 0, calls = 0;
    size_t size;
    double worst;
    /* continuous, no limits: the exact bang-bang (the stop no shorter than max(|v|, L|z|) / a) */
    cb_problem_params p = params_of(2.0, 1.0, 0.8, 0.0, 0.0, 5.0, 0.0, 0.0);
    double t_max = 5.0 * p.period;
    void *work = workspace_for(&p, t_max, &size);
    check(work != NULL, "a workspace size");
    check(cb_time_optimal_stage(&p, t_max, 1.0, work, size, count_calls, &calls, &out, &cancelled, reason,
                                sizeof reason) == CB_OK && !cancelled, "the stage runs");
    check(out.feasible && out.exact && out.pending == CB_OPTIMAL_DONE && strcmp(out.note, "") == 0 &&
              out.T >= 0.8 && out.peak == 1.0 && out.pieces >= 2 && calls > 3, "continuous: the exact bang-bang");
    check(rests_within(&p, &out, &worst) && worst <= 5.0, "its command brings the crane to rest within a_max and X");
    /* cancellation */
    calls = 0;
    check(cb_time_optimal_stage(&p, t_max, 1.0, work, size, cancel_at_5, &calls, &out, &cancelled, reason,
                                sizeof reason) == CB_OK && cancelled == 1 && calls == 5, "progress cancels");
    /* errors */
    check(cb_time_optimal_stage(&p, t_max, 1.0, work, size / 2, NULL, NULL, &out, &cancelled, reason,
                                sizeof reason) == CB_ENOSPACE && strstr(reason, "workspace") != NULL,
          "a short workspace: CB_ENOSPACE");
    check(cb_time_optimal_stage(NULL, t_max, 1.0, work, size, NULL, NULL, &out, &cancelled, reason, sizeof reason) ==
              CB_EINVAL, "no params: CB_EINVAL");
    check(cb_time_optimal_stage(&p, -1.0, 1.0, work, size, NULL, NULL, &out, &cancelled, reason, sizeof reason) ==
              CB_EINVAL, "t_max negative: CB_EINVAL");
    check(cb_time_optimal_workspace_size(&p, NAN, 1.0) == 0, "no size for t_max NaN");
    /* a grid without a band: the continuous reference for the caller's whole cycles */
    p.cycle = 0.01;
    check(cb_time_optimal_stage(&p, t_max, 1.0, work, size, NULL, NULL, &out, &cancelled, reason, sizeof reason) ==
              CB_OK && out.pending == CB_OPTIMAL_NEAR && out.exact && out.feasible, "a grid: pending NEAR");
    free(work);
    /* a limit no stop meets: X behind the stopping distance (searched up to 2 periods) */
    p = params_of(2.0, 1.0, 0.8, 0.0, 0.0, 0.05, 0.0, 0.0);
    t_max = 2.0 * p.period;
    work = workspace_for(&p, t_max, &size);
    check(cb_time_optimal_stage(&p, t_max, 1.0, work, size, NULL, NULL, &out, &cancelled, reason, sizeof reason) ==
              CB_OK && !out.feasible && isnan(out.T) && strstr(out.reason, "time-optimal") != NULL &&
              strstr(out.reason, "steps, N = 40") == NULL, "infeasible: the reason names the time-optimal stage");
    free(work);
    /* the speed limit: feasible, every level within a_max, at rest */
    p = params_of(14.0, 2.73, 0.3738, 0.0, 0.0, 3.0, 0.38, 0.0);
    t_max = 5.0 * p.period;
    work = workspace_for(&p, t_max, &size);
    check(cb_time_optimal_stage(&p, t_max, 1.0, work, size, NULL, NULL, &out, &cancelled, reason, sizeof reason) ==
              CB_OK && out.feasible && rests_within(&p, &out, &worst), "v_max: a stop at rest");
    free(work);
    /* a robust band on a coarse grid: whole cycles, one step each, found in the core */
    p = params_of(0.1, 2.0, 0.05, 0.0, 0.0, 1.0, 0.0, 0.02);
    p.has_band = 1;
    p.band.length = 0.1;
    p.band.gravity = G;
    p.band.a_max = 2.0;
    p.band.tolerance = 0.1;
    p.band.braking_time = 0.0;
    p.band.allowed = 0.005;
    p.band.pieces = 0;
    t_max = 5.0 * p.period;
    work = workspace_for(&p, t_max, &size);
    calls = 0;
    check(cb_time_optimal_stage(&p, t_max, 1.0, work, size, count_calls, &calls, &out, &cancelled, reason,
                                sizeof reason) == CB_OK, "robust grid: the stage runs");
    check(out.pending == CB_OPTIMAL_DONE && out.feasible && out.solves >= 1 && out.solves <= 14 &&
              fabs(out.T - out.pieces * 0.02) < 1e-12 && fabs(out.breaks[1] - 0.02) < 1e-12,
          "robust grid: whole cycles of one step each");
    check(rests_within(&p, &out, &worst), "robust grid: at rest at the nominal length");
    free(work);
}

int main(void)
{
    test_fewest_feasible();
    test_stage();
    printf("%d checks; %d failures\n", checks, failures);
    return failures != 0;
}
