/* The C core's shaping problem and shortest-T search (cranebrake/core/cb_problem.c, cb_exchange.c,
   cb_search.c) on two recorded requests (tests/data/shaping_stop_times.json's steps-4 at L = 2.5 m, and poly-5
   on a 5 ms grid at L = 0.3 m): the shortest T of the frozen Python search (tests/oracle/feasibility.py, to
   1e-9 s), its inputs meeting the end conditions, the infeasible reason of a short search (the text of
   shortest_search.py), cancellation by the progress callback, the capacity and argument errors; and two robust
   requests (tests/data/robust_stop_times.json's steps-6, E = 0.05, and steps-4 on a 5 ms grid at L = 0.5 m: the
   band inside the problem, cb_problem.h) against the Python search with the band, the band's braking copied
   at init, N = 3 with a band solved by the LP. Every
   workspace is malloc'ed here, once per problem. Prints one summary line; exit status 0 when every check
   holds. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cb_bases.h"
#include "cb_conditions.h"
#include "cb_problem.h"
#include "cb_search.h"

#include "check.h"

typedef struct {
    double omega, length, u, v, zr, zi, limit, a_max, period;
    int family, n;
    double cycle, t_max, shortest;
    const char *short_reason; /* the reason of a search up to 0.2 swing periods */
} recorded;

static const recorded CASES[] = {
    {1.9809088823063015, 2.5, 0.75183323772732247, -0.084064377927182798, -0.033625751170873193,
     -0.31954558291739305, 1.155114763914127, 0.80000000000000004, 3.1718699246097066, CB_STEPS, 4, 0,
     63.437398492194134, 2.4701077669343534,
     "no shaping time up to 0.6344 s meets every limit (steps, N = 4): the smallest peak acceleration found was "
     "inf m/s\xc2\xb2 against a_max = 0.8 m/s\xc2\xb2, and 0 of 0 shaping times tried let the payload or trolley pass "
     "the safety limit"},
    {5.7183913821983188, 0.29999999999999999, 0.074800000000000005, -0.16000000000000003, -0.51194733212884191,
     -1.5831989170513077, 0.15786585534023645, 1.5, 1.0987679728847353, CB_POLY, 5, 0.0050000000000000001,
     21.975359457694704, 0.90500000000000003,
     "no shaping time up to 0.2198 s meets every limit (poly, N = 5): the smallest peak acceleration found was "
     "inf m/s\xc2\xb2 against a_max = 1.5 m/s\xc2\xb2, and 0 of 0 shaping times tried let the payload or trolley pass "
     "the safety limit"},
};

static cb_problem_params params_of(const recorded *c)
{
    cb_problem_params p;
    memset(&p, 0, sizeof p);
    p.limits.omega = c->omega;
    p.limits.length = c->length;
    p.limits.u = c->u;
    p.limits.v = c->v;
    p.limits.z[0] = c->zr;
    p.limits.z[1] = c->zi;
    p.limits.limit = c->limit;
    p.limits.a_eff = c->a_max * (1.0 - CB_ACCEL_MARGIN);
    p.a_max = c->a_max;
    p.period = c->period;
    p.family = c->family;
    p.n = c->n;
    p.cycle = c->cycle;
    p.time_tol = CB_SHAPING_TIME_TOL;
    return p;
}

typedef struct {
    cb_problem problem;
    void *work;
} owned;

static int make(owned *o, const cb_problem_params *params, double t_cap)
{
    cb_problem_capacity_t cap;
    char reason[CB_REASON_SIZE];
    size_t size;
    if (cb_problem_capacity(params, t_cap, 1.0, &cap, reason, sizeof reason) != CB_OK)
        return 0;
    size = cb_problem_workspace_size(&cap);
    o->work = malloc(size);
    return o->work != NULL && cb_problem_init(&o->problem, params, &cap, o->work, size, reason, sizeof reason) == CB_OK;
}

typedef struct {
    int calls, cancel_after;
    double last;
} counter;

static int progress(void *context, double T)
{
    counter *c = context;
    c->calls += 1;
    c->last = T;
    return c->cancel_after > 0 && c->calls >= c->cancel_after;
}

static void test_case(const recorded *c)
{
    cb_problem_params params = params_of(c);
    owned o, small;
    cb_trial out;
    counter seen = {0, 0, 0.0};
    char reason[CB_REASON_SIZE];
    int cancelled = -1;
    cb_status status;
    check(make(&o, &params, c->t_max * 1.001), "the problem is made");
    status = cb_search_shortest(&o.problem, c->t_max, progress, &seen, &out, &cancelled, reason, sizeof reason);
    check(status == CB_OK && !cancelled, "the search runs");
    check(out.feasible && out.has_p, "a feasible stop");
    check(fabs(out.T - c->shortest) <= 1e-9, "the shortest T of the Python search");
    check(c->cycle == 0.0 || out.T == c->shortest, "on a grid, the same number of cycles");
    check(seen.calls > 3 && seen.calls < 200, "progress sees every shaping time tried");
    { /* the inputs meet the end conditions A p = b */
        cb_basis basis;
        double A[3 * 8], b[3], p[8];
        memcpy(p, out.p, sizeof(double) * (size_t)c->n);
        check(cb_problem_basis(&o.problem, out.T, &basis, reason, sizeof reason) == CB_OK, "the basis at T");
        check(cb_condition_matrix(&basis, c->omega, A, reason, sizeof reason) == CB_OK, "the conditions at T");
        cb_condition_rhs(c->length, c->v, params.limits.z, b);
        for (int i = 0; i < 3; ++i) {
            double s = 0.0;
            for (int j = 0; j < c->n; ++j)
                s += A[i * c->n + j] * p[j];
            check(fabs(s - b[i]) <= 1e-9 * (1.0 + fabs(b[i])), "A p = b");
        }
    }
    /* cancelled after three shaping times, the warm state cleared for the next search */
    seen.calls = 0;
    seen.cancel_after = 3;
    cb_problem_clear_warm(&o.problem);
    status = cb_search_shortest(&o.problem, c->t_max, progress, &seen, &out, &cancelled, reason, sizeof reason);
    check(status == CB_OK && cancelled == 1 && seen.calls == 3, "progress cancels the search");
    /* a short search: no feasible T, shortest_search.py's reason */
    check(make(&small, &params, 0.2 * c->period * 1.001), "a small problem is made");
    status = cb_search_shortest(&small.problem, 0.2 * c->period, NULL, NULL, &out, &cancelled, reason, sizeof reason);
    check(status == CB_OK && !out.feasible && isnan(out.T), "a short search finds nothing");
    check(strcmp(out.reason, c->short_reason) == 0, "the reason's text");
    if (strcmp(out.reason, c->short_reason) != 0)
        fprintf(stderr, "  got %s\n", out.reason);
    /* beyond the capacity: CB_ENOSPACE, before any solve */
    status = cb_search_shortest(&small.problem, c->t_max, NULL, NULL, &out, &cancelled, reason, sizeof reason);
    check(status == CB_ENOSPACE && strstr(reason, "capacity") != NULL, "a search beyond the capacity");
    status = cb_problem_solve(&small.problem, c->t_max, 0, 0, 0, &out, reason, sizeof reason);
    check(status == CB_ENOSPACE, "a solve beyond the capacity");
    status = cb_problem_solve(&small.problem, -1.0, 0, 0, 0, &out, reason, sizeof reason);
    check(status == CB_EINVAL, "a negative T");
    status = cb_search_shortest(NULL, 1.0, NULL, NULL, &out, &cancelled, reason, sizeof reason);
    check(status == CB_EINVAL, "a NULL problem");
    free(small.work);
    free(o.work);
}

typedef struct {
    recorded limits;
    double gravity, tolerance, braking_time, allowed;
} recorded_band;

/* tests/data/robust_stop_times.json's cases (the band of plan_stop's robust_band at the e-stop 0.27 m/s, L = 0.5
   m, a_max = 0.9 m/s^2: theta = theta' = 0), searched up to 6 swing periods by the Python path (exchange.py,
   shortest_search.py at 4457e05) */
static const recorded_band BANDS[] = {
    {{4.4294469180700204, 0.5, 0.024649787800684136, -0.16890938978863362, -0.33781877957726725,
      -0.6322386867625642, 0.09601746625545164, 0.9, 1.4185033534428872, CB_STEPS, 6, 0.0, 8.5110201206573232,
      2.0814209167412203, NULL},
     9.81, 0.05, 0.4876770997651485, 0.008091658319663035},
    {{4.4294469180700204, 0.5, 0.024255, -0.17099999999999999, -0.33547695216880424, -0.6357025421835165,
      0.09601746625545164, 0.9, 1.4185033534428872, CB_STEPS, 4, 0.005, 8.5110201206573232, 3.66, NULL},
     9.81, 0.05, 0.49, 0.008113793986234304},
};

static cb_problem_params band_params(const recorded_band *c)
{
    cb_problem_params p = params_of(&c->limits);
    p.has_band = 1;
    p.band.length = c->limits.length;
    p.band.gravity = c->gravity;
    p.band.a_max = c->limits.a_max;
    p.band.tolerance = c->tolerance;
    p.band.braking_time = c->braking_time;
    p.band.allowed = c->allowed;
    return p;
}

static void test_band(const recorded_band *c)
{
    cb_problem_params params = band_params(c);
    owned o, pieces, three;
    cb_trial out;
    char reason[CB_REASON_SIZE];
    int cancelled = -1;
    double peak, breaks[2], levels[1];
    cb_status status;
    check(make(&o, &params, c->limits.t_max * 1.001), "a problem with a band is made");
    check(o.problem.cap.band_rows == CB_ROBUST_DIRECTIONS * CB_ROBUST_SAMPLES, "the band's rows in the LP");
    status = cb_search_shortest(&o.problem, c->limits.t_max, NULL, NULL, &out, &cancelled, reason, sizeof reason);
    check(status == CB_OK && out.feasible && out.has_p, "a feasible robust stop");
    check(fabs(out.T - c->limits.shortest) <= 1e-9, "the shortest T of the Python search with the band");
    check(c->limits.cycle == 0.0 || out.T == c->limits.shortest, "on a grid, the same number of cycles");
    /* the band tightens the problem: the stop without it is shorter */
    {
        cb_problem_params plain = params_of(&c->limits);
        owned free_stop;
        cb_trial shorter;
        check(make(&free_stop, &plain, c->limits.t_max * 1.001), "the problem without the band");
        status = cb_search_shortest(&free_stop.problem, c->limits.t_max, NULL, NULL, &shorter, &cancelled, reason,
                                    sizeof reason);
        check(status == CB_OK && shorter.feasible && shorter.T < out.T, "without the band the stop is shorter");
        free(free_stop.work);
    }
    /* the braking as one piece -a over [0, t_b]: the band's own copy of the caller's arrays */
    status = cb_problem_solve(&o.problem, out.T, 1, 0, 0, &out, reason, sizeof reason);
    check(status == CB_OK, "a relaxed solve with the band");
    peak = out.peak;
    breaks[0] = 0.0;
    breaks[1] = c->braking_time;
    levels[0] = -c->limits.a_max;
    params.band.pieces = 1;
    params.band.breaks = breaks;
    params.band.levels = levels;
    check(make(&pieces, &params, c->limits.t_max * 1.001), "a band with braking pieces");
    breaks[1] = levels[0] = NAN; /* (the problem keeps its own copy) */
    status = cb_problem_solve(&pieces.problem, c->limits.shortest, 1, 0, 0, &out, reason, sizeof reason);
    check(status == CB_OK && fabs(out.peak - peak) <= 1e-9 * peak, "the braking's pieces give the same band");
    params.band.breaks = NULL;
    check(cb_problem_capacity(&params, 1.0, 1.0, &pieces.problem.cap, reason, sizeof reason) == CB_EINVAL,
          "pieces without their arrays");
    /* N = 3 with a band: the LP (no direct solve), the band's reason or the LP's */
    params = band_params(c);
    params.n = 3;
    check(make(&three, &params, c->limits.t_max * 1.001), "N = 3 with a band");
    status = cb_problem_solve(&three.problem, c->limits.shortest, 0, 0, 0, &out, reason, sizeof reason);
    check(status == CB_OK && three.problem.lp_solves > 0, "N = 3 with a band solves LPs");
    check(!out.feasible && (strstr(out.reason, "length band") != NULL || strstr(out.reason, "safety limit") != NULL),
          "N = 3 cannot meet the band");
    free(three.work);
    free(pieces.work);
    free(o.work);
}

int main(void)
{
    cb_problem_params params = params_of(&CASES[0]);
    cb_problem_capacity_t cap;
    char reason[CB_REASON_SIZE];
    for (size_t i = 0; i < sizeof CASES / sizeof CASES[0]; ++i)
        test_case(&CASES[i]);
    for (size_t i = 0; i < sizeof BANDS / sizeof BANDS[0]; ++i)
        test_band(&BANDS[i]);
    check(cb_problem_capacity(&params, 1.0, 0.5, &cap, reason, sizeof reason) == CB_EINVAL, "growth below 1");
    params.n = 2;
    check(cb_problem_capacity(&params, 1.0, 1.0, &cap, reason, sizeof reason) == CB_EINVAL, "N below 3");
    printf("%d checks; %d failures\n", checks, failures);
    return failures != 0;
}
