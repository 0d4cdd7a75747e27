/*
 * Unit tests of cranebrake_fmi/cmaster/cb_master.c (the master loop's points in C) on two fake FMI 2.0
 * instances: every call is recorded, so the order of calls at a point (plant outputs, e_stop, measurements,
 * a_cmd, braking, [stop_time], a_trolley, doStep planner, doStep plant), the values passed, the horizon stop and
 * its resume, the last point without a step, a failed call at any position and the argument errors are checked.
 * Prints "N checks; 0 failures" (tests/unit/test_cmaster.py runs it, also under valgrind).
 */
#include <stdio.h>
#include <string.h>

#include "cb_master.h"

static int checks, failures;
#define CHECK(cond)                                                                 \
    do {                                                                            \
        checks++;                                                                   \
        if (!(cond)) {                                                              \
            failures++;                                                             \
            fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond); \
        }                                                                           \
    } while (0)

#define MAX_CALLS 4096
enum { PL_GET_REAL, PL_SET_REAL, PL_GET_BOOL, PL_SET_BOOL, PL_STEP, PT_GET_REAL, PT_SET_REAL, PT_STEP };

/* Both fakes share one record of calls (the component of each points at its half of the test's state). */
typedef struct {
    int calls[MAX_CALLS];
    int n_calls;
    int fail_call, fail_after, fail_status;   /* call kind that fails after fail_after calls of it */
    int seen[8];
} Record;

typedef struct {
    Record *record;
    int e_stop, stop_after;                   /* publishes stop_time once it has seen e_stop stop_after times */
    int estop_steps;
    double v, theta, dtheta, last_t, last_h;
} Planner;

typedef struct {
    Record *record;
    double x, v, a, last_t, last_h;
} Plant;

static int note(Record *r, int kind)
{
    if (r->n_calls < MAX_CALLS) r->calls[r->n_calls++] = kind;
    r->seen[kind]++;
    return (kind == r->fail_call && r->seen[kind] > r->fail_after) ? r->fail_status : 0;
}

enum { VR_E_STOP = 10, VR_A_CMD = 11, VR_BRAKING = 12, VR_STOP_TIME = 13, VR_A_TROLLEY = 20 };

static int pl_get_real(void *c, const unsigned *vr, size_t n, double *v)
{
    Planner *p = c;
    int st = note(p->record, PL_GET_REAL);
    for (size_t i = 0; i < n; i++)
        v[i] = vr[i] == VR_A_CMD ? (p->e_stop ? -2.0 * p->v : 0.0)
             : vr[i] == VR_STOP_TIME ? (p->estop_steps >= p->stop_after ? 1.5 : 0.0) : -99.0;
    return st;
}

static int pl_set_real(void *c, const unsigned *vr, size_t n, const double *v)
{
    Planner *p = c;
    CHECK(n == 3 && vr[0] == 1 && vr[1] == 2 && vr[2] == 3);
    p->v = v[0];
    p->theta = v[1];
    p->dtheta = v[2];
    return note(p->record, PL_SET_REAL);
}

static int pl_get_bool(void *c, const unsigned *vr, size_t n, int *v)
{
    Planner *p = c;
    CHECK(n == 1 && vr[0] == VR_BRAKING);
    v[0] = p->e_stop;
    return note(p->record, PL_GET_BOOL);
}

static int pl_set_bool(void *c, const unsigned *vr, size_t n, const int *v)
{
    Planner *p = c;
    CHECK(n == 1 && vr[0] == VR_E_STOP);
    p->e_stop = v[0];
    return note(p->record, PL_SET_BOOL);
}

static int pl_step(void *c, double t, double h, int flag)
{
    Planner *p = c;
    CHECK(flag == 1);
    p->last_t = t;
    p->last_h = h;
    if (p->e_stop) p->estop_steps++;
    return note(p->record, PL_STEP);
}

static int pt_get_real(void *c, const unsigned *vr, size_t n, double *v)
{
    Plant *p = c;
    CHECK(n == 6);
    for (size_t i = 0; i < n; i++) {
        CHECK(vr[i] == 30 + i);
        v[i] = i == 0 ? p->x : i == 1 ? p->v : (double)(i * 100);
    }
    return note(p->record, PT_GET_REAL);
}

static int pt_set_real(void *c, const unsigned *vr, size_t n, const double *v)
{
    Plant *p = c;
    CHECK(n == 1 && vr[0] == VR_A_TROLLEY);
    p->a = v[0];
    return note(p->record, PT_SET_REAL);
}

static int pt_step(void *c, double t, double h, int flag)
{
    Plant *p = c;
    CHECK(flag == 1);
    p->last_t = t;
    p->last_h = h;
    p->x += p->v * h;
    p->v += p->a * h;
    return note(p->record, PT_STEP);
}

#define POINTS 40

typedef struct {
    Record record;
    Planner planner;
    Plant plant;
    cbm_pair pair;
    double rows[POINTS * CBM_ROW], times[POINTS], steps[POINTS];
    int braking[POINTS];
} Bench;

static void setup(Bench *b)
{
    memset(b, 0, sizeof *b);
    b->planner.record = b->plant.record = &b->record;
    b->planner.stop_after = 3;
    b->plant.v = 0.5;
    b->record.fail_call = -1;
    cbm_pair *p = &b->pair;
    p->planner = &b->planner;
    p->plant = &b->plant;
    p->planner_get_real = pl_get_real;
    p->planner_set_real = pl_set_real;
    p->planner_get_boolean = pl_get_bool;
    p->planner_set_boolean = pl_set_bool;
    p->planner_do_step = pl_step;
    p->plant_get_real = pt_get_real;
    p->plant_set_real = pt_set_real;
    p->plant_do_step = pt_step;
    for (unsigned i = 0; i < CBM_PLANT_OUTPUTS; i++) p->plant_outputs[i] = 30 + i;
    for (unsigned i = 0; i < CBM_MEASUREMENTS; i++) p->measurements[i] = 1 + i;
    p->e_stop = VR_E_STOP;
    p->a_cmd = VR_A_CMD;
    p->braking = VR_BRAKING;
    p->stop_time = VR_STOP_TIME;
    p->a_trolley = VR_A_TROLLEY;
    for (int k = 0; k < POINTS; k++) {
        b->steps[k] = 0.01;
        b->times[k] = k == 0 ? 0.0 : b->times[k - 1] + 0.01;
    }
}

static const int POINT[] = {PT_GET_REAL, PL_SET_BOOL, PL_SET_REAL, PL_GET_REAL, PL_GET_BOOL, PT_SET_REAL, PL_STEP,
                            PT_STEP};

/* A given end n: n + 1 points, the last without a step; the calls of each point in order; the values. */
static void test_given_end(void)
{
    Bench b;
    setup(&b);
    cbm_stop stop;
    long n = 10, k_e = 4;
    int code = cbm_run(&b.pair, b.rows, b.braking, b.times, b.steps, 0, n, n, k_e, 1, 0, 0, &stop);
    CHECK(code == CBM_DONE && stop.k == n + 1 && stop.status == 0);
    CHECK(b.record.n_calls == 8 * n + 5);
    for (long k = 0; k < n; k++)
        for (int i = 0; i < 8; i++) CHECK(b.record.calls[8 * k + i] == POINT[i]);
    for (int i = 0; i < 5; i++) CHECK(b.record.calls[8 * n + i] == POINT[i]);
    for (long k = 0; k <= n; k++) {
        const double *row = b.rows + k * CBM_ROW;
        CHECK(b.braking[k] == (k >= k_e));
        CHECK(row[0] == (k >= k_e ? -2.0 * row[2] : 0.0));     /* a_cmd from the measured v of the same point */
        CHECK(row[3] == 200.0 && row[6] == 500.0);
    }
    CHECK(b.planner.last_t == b.times[n - 1] && b.plant.last_t == b.times[n - 1] && b.plant.last_h == 0.01);
    /* without set_estop the e_stop input is never set */
    setup(&b);
    code = cbm_run(&b.pair, b.rows, b.braking, b.times, b.steps, 0, 5, 5, 0, 0, 0, 0, &stop);
    CHECK(code == CBM_DONE && b.record.seen[PL_SET_BOOL] == 0 && b.record.n_calls == 7 * 5 + 4);
}

/* The horizon: stop_time read from the e-stop point on; a stop at the first point where it is published, the
   point's reads done and no step; resume does the step and the next points without reading the point again. */
static void test_horizon_and_resume(void)
{
    Bench b;
    setup(&b);
    cbm_stop stop;
    long k_e = 5;
    int code = cbm_run(&b.pair, b.rows, b.braking, b.times, b.steps, 0, POINTS - 1, -1, k_e, 1, 1, 0, &stop);
    CHECK(code == CBM_HORIZON && stop.k == k_e + 3 && stop.stop_time == 1.5);
    CHECK(b.record.seen[PL_STEP] == k_e + 3 && b.record.seen[PT_GET_REAL] == k_e + 4);
    CHECK(b.record.seen[PL_GET_REAL] == (k_e + 4) + 4);          /* a_cmd every point, stop_time from k_e on */
    int before = b.record.n_calls;
    long n = stop.k + 2;
    code = cbm_run(&b.pair, b.rows, b.braking, b.times, b.steps, stop.k, n, n, k_e, 1, 0, 1, &stop);
    CHECK(code == CBM_DONE && stop.k == n + 1);
    CHECK(b.record.calls[before] == PT_SET_REAL && b.record.calls[before + 1] == PL_STEP &&
          b.record.calls[before + 2] == PT_STEP && b.record.calls[before + 3] == PT_GET_REAL);
    CHECK(b.record.n_calls - before == 3 + 8 + 5);
    /* nothing to stop: no braking after the e-stop point is the horizon too */
    setup(&b);
    b.planner.stop_after = 1000;
    code = cbm_run(&b.pair, b.rows, b.braking, b.times, b.steps, 0, POINTS - 1, -1, k_e, 0, 1, 0, &stop);
    CHECK(code == CBM_HORIZON && stop.k == k_e + 1 && stop.stop_time == 0.0);
}

/* A status above fmi2Warning stops the run at that call: the point, the FMU and the call named, nothing after. */
static void test_failed_calls(void)
{
    static const int fmu[] = {CBM_PLANT, CBM_PLANNER, CBM_PLANNER, CBM_PLANNER, CBM_PLANNER, CBM_PLANT, CBM_PLANNER,
                              CBM_PLANT};
    static const int call[] = {CBM_GET_REAL, CBM_SET_BOOLEAN, CBM_SET_REAL, CBM_GET_REAL, CBM_GET_BOOLEAN,
                               CBM_SET_REAL, CBM_DO_STEP, CBM_DO_STEP};
    for (int i = 0; i < 8; i++)
        for (int status = 1; status <= 4; status++) {
            Bench b;
            setup(&b);
            b.record.fail_call = POINT[i];
            b.record.fail_after = 6;
            b.record.fail_status = status;
            cbm_stop stop;
            int code = cbm_run(&b.pair, b.rows, b.braking, b.times, b.steps, 0, 20, 20, 100, 1, 0, 0, &stop);
            if (status == 1) {                                /* fmi2Warning goes on */
                CHECK(code == CBM_DONE && stop.k == 21);
                continue;
            }
            CHECK(code == CBM_FAILED && stop.k == 6 && stop.status == status);
            CHECK(stop.fmu == fmu[i] && stop.call == call[i]);
            CHECK(b.record.n_calls == 8 * 6 + i + 1);         /* nothing after the failed call */
        }
}

static void test_arguments(void)
{
    Bench b;
    setup(&b);
    cbm_stop stop;
    CHECK(cbm_run(NULL, b.rows, b.braking, b.times, b.steps, 0, 3, 3, 0, 1, 0, 0, &stop) == CBM_EINVAL);
    CHECK(cbm_run(&b.pair, NULL, b.braking, b.times, b.steps, 0, 3, 3, 0, 1, 0, 0, &stop) == CBM_EINVAL);
    CHECK(cbm_run(&b.pair, b.rows, b.braking, b.times, b.steps, 0, 3, 3, 0, 1, 0, 0, NULL) == CBM_EINVAL);
    CHECK(cbm_run(&b.pair, b.rows, b.braking, b.times, b.steps, 5, 3, 3, 0, 1, 0, 0, &stop) == CBM_EINVAL);
    CHECK(cbm_run(&b.pair, b.rows, b.braking, b.times, b.steps, -1, 3, 3, 0, 1, 0, 0, &stop) == CBM_EINVAL);
    CHECK(b.record.n_calls == 0);
    CHECK(cbm_run(&b.pair, b.rows, b.braking, b.times, b.steps, 4, 3, 3, 0, 1, 0, 0, &stop) == CBM_DONE);
    CHECK(stop.k == 4 && b.record.n_calls == 0);             /* an empty range: nothing to do */
}

int main(void)
{
    test_given_end();
    test_horizon_and_resume();
    test_failed_calls();
    test_arguments();
    printf("%d checks; %d failures\n", checks, failures);
    return failures != 0;
}
