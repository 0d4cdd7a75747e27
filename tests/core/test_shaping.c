/* The C core's exact check of a candidate shaping stage (cranebrake/core/cb_shaping.c) on its own, against
   what does not come from the code under test: constant deceleration's trolley peak in closed form
   (u0 + v0^2 / (2 a) at v0 / a), the cubic u'''s extrema at the roots of its derivative (quadratic formula),
   every extremum against the response sampled densely (cb_response_at_one: the payload's and trolley's maxima
   and minima, the peak speed), the candidates beyond the moved limit X + lift s^2, the mirrored rear
   overshoot, and the argument and workspace errors. Prints one summary line; exit status 0 when every check
   holds. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "cb_bases.h"
#include "cb_limit_rows.h"
#include "cb_response.h"
#include "cb_shaping.h"

#define PI 3.14159265358979323846
#define CAP 64
#define SAMPLES 40000

#include "check.h"

/* a problem: rig (L, g = 9.81), start state, X, v_max and R (has_* when given) */
static cb_limit_problem problem_of(double L, double u, double v, double zr, double zi, double X, int has_v_max,
                                   double v_max, int has_rear, double rear)
{
    cb_limit_problem p;
    memset(&p, 0, sizeof p);
    p.omega = sqrt(9.81 / L);
    p.length = L;
    p.u = u;
    p.v = v;
    p.z[0] = zr;
    p.z[1] = zi;
    p.limit = X;
    p.a_eff = 1.0;
    p.has_v_max = has_v_max;
    p.v_max = v_max;
    p.has_rear = has_rear;
    p.rear = rear;
    return p;
}

/* the sampled extrema of the response to inputs p: max/min payload, max/min trolley, max |u'| */
typedef struct {
    double payload_max, payload_min, trolley_max, trolley_min, speed_max;
} sampled;

static sampled sample(const cb_limit_problem *pr, const cb_basis *b, const double *p)
{
    double command[256], us[64], vs[64], zs[128], one[CB_RESPONSE_FIELDS], T = b->breaks[b->segments];
    cb_response r = {b->segments, b->order, pr->omega, pr->length, b->breaks, command, us, vs, zs};
    sampled s = {-HUGE_VAL, HUGE_VAL, -HUGE_VAL, HUGE_VAL, 0.0};
    us[0] = pr->u;
    vs[0] = pr->v;
    zs[0] = pr->z[0];
    zs[1] = pr->z[1];
    check(cb_basis_command(b, p, command, NULL, 0) == CB_OK && cb_response_propagate(&r, NULL, 0) == CB_OK,
          "sample: the response");
    for (int i = 0; i <= SAMPLES; ++i) {
        cb_response_at_one(&r, T * i / SAMPLES, one);
        s.payload_max = fmax(s.payload_max, one[5]);
        s.payload_min = fmin(s.payload_min, one[5]);
        s.trolley_max = fmax(s.trolley_max, one[2]);
        s.trolley_min = fmin(s.trolley_min, one[2]);
        s.speed_max = fmax(s.speed_max, fabs(one[1]));
    }
    return s;
}

/* the check against the sampled response: each exact extremum at least the samples' and within tol of them */
static void against_samples(const cb_limit_problem *pr, const cb_basis *b, const double *p, double lift,
                            const char *what)
{
    double work[2048], peaks[2 * CAP], beyond[CAP], extrema[512], period = 2.0 * PI / pr->omega, tol = 1e-8;
    double best_payload = -HUGE_VAL, best_trolley = -HUGE_VAL, T = b->breaks[b->segments];
    cb_check c;
    char reason[CB_REASON_SIZE] = "stale";
    int listed = 0, ok = 1;
    sampled s = sample(pr, b, p);
    cb_status status = cb_shaping_check(pr, b, p, lift, period, work, cb_check_workspace(b), CAP, peaks, beyond,
                                        extrema, &c, reason, sizeof reason);
    check(status == CB_OK && reason[0] == '\0', what);
    if (status != CB_OK)
        return;
    for (int i = 0; i < c.peaks; ++i) {
        double x = peaks[2 * i], t = peaks[2 * i + 1];
        ok &= t >= 0.0 && t <= T;
        if (i < c.payload_peaks)
            best_payload = fmax(best_payload, x);
        else
            best_trolley = fmax(best_trolley, x);
        if (x > pr->limit + lift * t * t + CB_POSITION_TOL) {
            ok &= listed < c.beyond && beyond[listed] == t;
            ++listed;
        }
    }
    check(ok && listed == c.beyond, "t_beyond: the candidates beyond X + lift s^2, in order");
    check(best_payload >= s.payload_max - 1e-15 && best_payload <= s.payload_max + tol,
          "the payload's largest candidate is the sampled maximum");
    check(best_trolley >= s.trolley_max - 1e-15 && best_trolley <= s.trolley_max + tol,
          "the trolley's largest candidate is the sampled maximum");
    check(c.overshoot == fmax(best_payload, best_trolley) - pr->limit, "overshoot = max(x_p, u) - X");
    check(c.t_overshoot >= 0.0 && c.t_overshoot <= T, "the overshoot's time lies in [0, T]");
    check(c.extrema >= 1 && extrema[c.extrema - 1] == c.t_peak, "t_peak closes the u'' extrema");
    if (pr->has_v_max)
        check(c.speed_over + pr->v_max >= s.speed_max - 1e-15 && c.speed_over + pr->v_max <= s.speed_max + tol,
              "the peak speed is the sampled one");
    else
        check(c.speed_over == 0.0 && c.t_speed == 0.0, "no v_max: no speed overshoot");
    if (pr->has_rear) {
        double low = -pr->rear - c.rear_over;
        check(low <= fmin(s.payload_min, s.trolley_min) + 1e-15 && low >= fmin(s.payload_min, s.trolley_min) - tol,
              "the rearmost point is the sampled minimum");
    } else {
        check(c.rear_over == 0.0 && c.t_rear == 0.0, "no rear limit: no rear overshoot");
    }
}

static void constant_deceleration(void)
{
    const double a = 0.8, v0 = 1.0, u0 = 0.2, T = 2.0 * v0 / a;
    double breaks[2], columns[1], p[1] = {-a}, work[64], peaks[2 * CAP], beyond[CAP], extrema[4];
    cb_limit_problem pr = problem_of(1.5, u0, v0, 0.0, 0.0, 0.5, 1, 0.7, 1, 0.1);
    cb_basis b = {1, 1, 1, breaks, columns};
    cb_check c;
    int found = 0;
    check(cb_basis_fill(CB_POLY, T, 1, 0.0, breaks, columns, NULL, 0) == CB_OK, "poly-1 basis");
    check(cb_shaping_check(&pr, &b, p, 0.0, 2.0 * PI / pr.omega, work, cb_check_workspace(&b), CAP, peaks, beyond,
                           extrema, &c, NULL, 0) == CB_OK, "constant deceleration checked");
    check(c.peak == a && (c.t_peak == 0.0 || c.t_peak == T), "peak |u''| = a");
    check(c.extrema == 1, "a constant u'' has no extremum inside");
    for (int i = c.payload_peaks; i < c.peaks; ++i)
        if (fabs(peaks[2 * i + 1] - v0 / a) <= 1e-14 && fabs(peaks[2 * i] - (u0 + v0 * v0 / (2.0 * a))) <= 1e-14)
            found = 1;
    check(found, "the trolley's maximum u0 + v0^2 / (2 a) at v0 / a (closed form)");
    check(fabs(c.speed_over - (v0 - 0.7)) <= 1e-15 && (c.t_speed == 0.0 || fabs(c.t_speed - T) <= 1e-15),
          "max |u'| = v0 at the start (or the equal |u'| at T)");
    against_samples(&pr, &b, p, 0.0, "constant deceleration");
}

static void cubic_extrema(void)
{
    const double T = 1.7;
    double breaks[2], columns[16], p[4] = {0.3, -2.0, 4.5, -2.4}, command[4], work[64], peaks[2 * CAP];
    double beyond[CAP], extrema[8], best = 0.0, roots[2];
    cb_limit_problem pr = problem_of(2.0, 0.0, 0.6, 0.05, -0.02, 0.4, 1, 0.9, 1, 0.2);
    cb_basis b = {4, 1, 4, breaks, columns};
    cb_check c;
    int n = 0;
    check(cb_basis_fill(CB_POLY, T, 4, 0.0, breaks, columns, NULL, 0) == CB_OK, "poly-4 basis");
    check(cb_basis_command(&b, p, command, NULL, 0) == CB_OK, "poly-4 command");
    { /* u''' = c1 + 2 c2 s + 3 c3 s^2 = 0: the quadratic formula */
        double qa = 3.0 * command[3], qb = 2.0 * command[2], qc = command[1], d = qb * qb - 4.0 * qa * qc;
        if (d > 0.0) {
            double r1 = (-qb - sqrt(d)) / (2.0 * qa), r2 = (-qb + sqrt(d)) / (2.0 * qa), lo = fmin(r1, r2),
                   hi = fmax(r1, r2);
            if (lo > 0.0 && lo < T)
                roots[n++] = lo;
            if (hi > 0.0 && hi < T)
                roots[n++] = hi;
        }
    }
    check(n == 2, "this cubic u'' has two extrema inside (0, T)");
    check(cb_shaping_check(&pr, &b, p, 0.0, 2.0 * PI / pr.omega, work, cb_check_workspace(&b), CAP, peaks, beyond,
                           extrema, &c, NULL, 0) == CB_OK, "poly-4 checked");
    check(c.extrema == n + 1, "every extremum of u'' inside, then t_peak");
    for (int i = 0; i < n && i < c.extrema - 1; ++i)
        check(fabs(extrema[i] - roots[i]) <= 1e-12, "the extremum at the root of u''' (quadratic formula)");
    best = fmax(fabs(command[0]), fabs(command[0] + T * (command[1] + T * (command[2] + T * command[3]))));
    for (int i = 0; i < n; ++i) {
        double s = roots[i];
        best = fmax(best, fabs(command[0] + s * (command[1] + s * (command[2] + s * command[3]))));
    }
    check(fabs(c.peak - best) <= 1e-14 * best, "peak |u''| over the breaks and the extrema");
    against_samples(&pr, &b, p, 0.0, "poly-4");
    against_samples(&pr, &b, p, 0.3, "poly-4, lifted limit");
}

static void swinging_steps(void)
{
    const double T = 3.1;
    double breaks[6], columns[25], p[5] = {-0.9, -0.2, 0.4, -0.6, 0.5};
    cb_limit_problem pr = problem_of(0.7, 0.1, 0.8, -0.3, 0.25, 0.3, 1, 0.5, 1, 0.0);
    cb_basis b = {5, 5, 1, breaks, columns};
    check(cb_basis_fill(CB_STEPS, T, 5, 0.0, breaks, columns, NULL, 0) == CB_OK, "steps-5 basis");
    against_samples(&pr, &b, p, 0.0, "steps-5 from a swing");
    against_samples(&pr, &b, p, -0.05, "steps-5, limit lowered with s");
    pr.has_v_max = pr.has_rear = 0;
    against_samples(&pr, &b, p, 0.0, "steps-5 without v_max or R");
}

static void rear_overshoot_alone(void)
{
    double breaks[4] = {0.0, 0.5, 1.0, 2.0}, command[3] = {-1.2, 0.4, 1.0}, us[4], vs[4], zs[8], work[32], out[2];
    double low = HUGE_VAL, one[CB_RESPONSE_FIELDS], period, saved[4];
    cb_response r = {3, 1, sqrt(9.81 / 1.2), 1.2, breaks, command, us, vs, zs};
    char reason[CB_REASON_SIZE];
    period = 2.0 * PI / r.omega;
    us[0] = 0.0;
    vs[0] = -0.3;
    zs[0] = 0.1;
    zs[1] = -0.2;
    check(cb_response_propagate(&r, NULL, 0) == CB_OK, "a response going back");
    memcpy(saved, us, sizeof saved);
    check(cb_rear_workspace(3, 1) == 3 + 16, "the rear workspace: M K + 4 (M + 1)");
    check(cb_rear_overshoot(&r, period, 0.25, work, cb_rear_workspace(3, 1), out, reason, sizeof reason) == CB_OK,
          "the rear overshoot");
    for (int i = 0; i <= SAMPLES; ++i) {
        cb_response_at_one(&r, 2.0 * i / SAMPLES, one);
        low = fmin(low, fmin(one[2], one[5]));
    }
    check(-0.25 - out[0] <= low + 1e-15 && -0.25 - out[0] >= low - 1e-8, "the rearmost point is the sampled one");
    check(out[1] >= 0.0 && out[1] <= 2.0, "its time inside the input");
    check(memcmp(saved, us, sizeof saved) == 0 && command[0] == -1.2, "the response is left as it was");
    check(cb_rear_overshoot(&r, period, 0.25, work, 5, out, reason, sizeof reason) == CB_ENOSPACE &&
              strstr(reason, "needs 19") != NULL, "a small rear workspace: CB_ENOSPACE, saying how much");
    check(cb_rear_overshoot(&r, period, -1.0, work, 19, out, reason, sizeof reason) == CB_EINVAL && reason[0] != '\0',
          "a negative R: CB_EINVAL");
    check(cb_rear_overshoot(&r, 0.0, 0.25, work, 19, out, NULL, 0) == CB_EINVAL, "period 0: CB_EINVAL");
    check(cb_rear_overshoot(&r, period, 0.25, work, 19, NULL, NULL, 0) == CB_EINVAL, "out NULL: CB_EINVAL");
}

static void argument_errors(void)
{
    double breaks[6], columns[25], p[5] = {-0.9, -0.2, 0.4, -0.6, 0.5}, work[128], peaks[2 * CAP], beyond[CAP];
    double extrema[8], period;
    cb_limit_problem pr = problem_of(0.7, 0.1, 0.8, -0.3, 0.25, 0.3, 1, 0.5, 1, 0.0);
    cb_basis b = {5, 5, 1, breaks, columns};
    cb_check c, full;
    char reason[CB_REASON_SIZE];
    size_t need;
    period = 2.0 * PI / pr.omega;
    check(cb_basis_fill(CB_STEPS, 3.1, 5, 0.0, breaks, columns, NULL, 0) == CB_OK, "steps-5 basis");
    need = cb_check_workspace(&b);
    check(need == 2 * (5 + 4 * 6), "the check's workspace: 2 (M K + 4 (M + 1))");
    check(cb_shaping_check(&pr, &b, p, 0.0, period, work, need, CAP, peaks, beyond, extrema, &full, NULL, 0) == CB_OK,
          "the full check");
    check(full.peaks >= 2, "payload and trolley each give a candidate");
    check(cb_shaping_check(&pr, &b, p, 0.0, period, work, need, 0, NULL, NULL, extrema, &c, reason, sizeof reason) ==
              CB_ENOSPACE && c.peaks == full.peaks && strstr(reason, "capacity 0") != NULL,
          "capacity 0: CB_ENOSPACE with the count of candidates");
    check(cb_shaping_check(&pr, &b, p, 0.0, period, work, need, full.payload_peaks, peaks, beyond, extrema, &c, NULL,
                           0) == CB_ENOSPACE && c.peaks == full.peaks, "room for the payload's alone: CB_ENOSPACE");
    check(cb_shaping_check(&pr, &b, p, 0.0, period, work, need, full.peaks, peaks, beyond, extrema, &c, NULL, 0) ==
              CB_OK && memcmp(&c, &full, sizeof c) == 0, "capacity = the count: the same check");
    check(cb_shaping_check(&pr, &b, p, 0.0, period, work, need - 1, CAP, peaks, beyond, extrema, &c, reason,
                           sizeof reason) == CB_ENOSPACE && strstr(reason, "needs") != NULL,
          "a small workspace: CB_ENOSPACE, saying how much");
    check(cb_shaping_check(&pr, &b, NULL, 0.0, period, work, need, CAP, peaks, beyond, extrema, &c, reason,
                           sizeof reason) == CB_EINVAL && reason[0] != '\0', "p NULL: CB_EINVAL");
    check(cb_shaping_check(NULL, &b, p, 0.0, period, work, need, CAP, peaks, beyond, extrema, &c, NULL, 0) ==
              CB_EINVAL, "problem NULL: CB_EINVAL");
    check(cb_shaping_check(&pr, &b, p, 0.0, -1.0, work, need, CAP, peaks, beyond, extrema, &c, NULL, 0) == CB_EINVAL,
          "a negative period: CB_EINVAL");
    check(cb_shaping_check(&pr, &b, p, NAN, period, work, need, CAP, peaks, beyond, extrema, &c, NULL, 0) ==
              CB_EINVAL, "lift NaN: CB_EINVAL");
    check(cb_shaping_check(&pr, &b, p, 0.0, period, work, need, -1, peaks, beyond, extrema, &c, NULL, 0) ==
              CB_EINVAL, "a negative capacity: CB_EINVAL");
    check(cb_shaping_check(&pr, &b, p, 0.0, period, work, need, CAP, peaks, beyond, NULL, &c, NULL, 0) == CB_EINVAL,
          "t_extrema NULL: CB_EINVAL");
    pr.omega = -1.0;
    check(cb_shaping_check(&pr, &b, p, 0.0, period, work, need, CAP, peaks, beyond, extrema, &c, reason,
                           sizeof reason) == CB_EINVAL && reason[0] != '\0', "omega < 0: the response's CB_EINVAL");
    b.segments = 0;
    check(cb_shaping_check(&pr, &b, p, 0.0, period, work, need, CAP, peaks, beyond, extrema, &c, NULL, 0) ==
              CB_EINVAL, "a basis without segments: CB_EINVAL");
}

int main(void)
{
    constant_deceleration();
    cubic_extrema();
    swinging_steps();
    rear_overshoot_alone();
    argument_errors();
    printf("%d checks; %d failures\n", checks, failures);
    return failures != 0;
}
