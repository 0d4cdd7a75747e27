/* The C core's braking stage (cranebrake/core/cb_braking.c) and root finder (cb_root.c) on their own, against
   references that do not come from the code under test: eq. 11 (docs/method.md §2) solved by bisection in long
   double, X and the end state in closed form, the payload velocity zero at t_d, t_d the largest max(u, x_p) on a
   fine grid, whole cycles on a grid, the limited profiles' closed forms (docs/limits.md), the reachable-set bound
   of simple targets, Brent's method on known roots, the argument and workspace errors.
   Prints one summary line; exit status 0 when every check holds. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "cb_braking.h"
#include "cb_root.h"

#define PI 3.14159265358979323846
#define EPS 2.220446049250313e-16

#include "check.h"

/* eq. 11 in long double: alpha - sin alpha = ratio by bisection (the left side increases), with the series
   alpha^3/6 - alpha^5/120 + ... for small alpha so that the reference has no cancellation */
static long double lhs_long(long double x)
{
    if (x < 0.5L) {
        long double term = x * x * x / 6.0L, sum = 0.0L, x2 = x * x;
        for (int k = 1; k < 30; ++k) {
            sum += term;
            term *= -x2 / ((2.0L * k + 2.0L) * (2.0L * k + 3.0L));
        }
        return sum;
    }
    return x - sinl(x);
}

static long double alpha_reference(long double ratio)
{
    long double lo = 0.0L, hi = ratio + 2.0L;
    for (int i = 0; i < 400; ++i) {
        long double mid = 0.5L * (lo + hi);
        if (lhs_long(mid) < ratio)
            lo = mid;
        else
            hi = mid;
    }
    return 0.5L * (lo + hi);
}

static void eq11_against_long_double(void)
{
    const double ratios[] = {1e-12, 1e-9, 1e-6, 1e-3, 0.01, 0.05, 0.1666, 0.5, 1.0, 1.33, 2.0, 3.0, 5.0, 10.0,
                             31.4, 100.0, 1e3, 1e5};
    for (size_t i = 0; i < sizeof ratios / sizeof ratios[0]; ++i) {
        double alpha = -1.0;
        long double ref = alpha_reference(ratios[i]);
        /* the bracket's 4 eps, plus the rounding of the left side divided by its slope 1 - cos alpha: 2 eps of
           the ratio for the series (below 0.1), 2 eps of alpha for alpha - sin alpha (which cancels) above */
        long double tol = 4.0L * EPS * ref + 2.0L * EPS * (ref < 0.1L ? ratios[i] : ref) / (1.0L - cosl(ref));
        check(cb_solve_alpha(ratios[i], &alpha, NULL, 0) == CB_OK, "solve_alpha status");
        check(fabsl((long double)alpha - ref) <= tol, "eq. 11 root against long double");
        check(fabs(cb_alpha_minus_sin(alpha) - ratios[i]) <= 4.0 * EPS * (ratios[i] > 1.0 ? ratios[i] : 1.0),
              "eq. 11 residual <= 4 eps");
    }
    for (int k = -40; k <= 40; ++k) { /* the series below 0.1 to 8 eps; above, x - sin x to its rounding */
        double x = 0.005 * k;
        long double ref = x < 0 ? -lhs_long(-x) : lhs_long(x);
        check(fabsl(cb_alpha_minus_sin(x) - ref) <= (fabs(x) < 0.1 ? 8.0L * EPS * fabsl(ref) : 2.0L * EPS * fabs(x)),
              "alpha - sin alpha, series and direct");
    }
    {
        double alpha = 1.0;
        check(cb_solve_alpha(0.0, &alpha, NULL, 0) == CB_OK && alpha == 0.0, "ratio 0: alpha 0");
        check(cb_solve_alpha(-1.0, &alpha, NULL, 0) == CB_OK && alpha == 0.0, "ratio < 0: alpha 0");
        check(cb_solve_alpha(NAN, &alpha, NULL, 0) == CB_EINVAL, "ratio NaN: EINVAL");
    }
}

static cb_rig rig_of(double length, double a_max, double v_max, double rear)
{
    cb_rig r;
    r.length = length;
    r.a_max = a_max;
    r.gravity = 9.81;
    r.v_max = v_max;
    r.rear_limit = rear;
    return r;
}

/* the braking stage from cruise: t_d = alpha / w (eq. 11), X and the end state in closed form (method.md §2) */
static void stage_from_cruise(void)
{
    const double lengths[] = {0.1, 0.5, 2.0, 7.5, 20.0}, speeds[] = {0.05, 0.27, 1.0, 2.0},
                 accels[] = {0.1, 0.9, 3.0};
    for (int i = 0; i < 5; ++i)
        for (int j = 0; j < 4; ++j)
            for (int k = 0; k < 3; ++k) {
                cb_rig rig = rig_of(lengths[i], accels[k], HUGE_VAL, HUGE_VAL);
                long double w = sqrtl(9.81L / lengths[i]), a = accels[k], v = speeds[j];
                long double alpha = alpha_reference((double)(w * v / a)), td = alpha / w;
                long double X = v * td - a * td * td / 2 + a / (w * w) * (1 - cosl(alpha));
                cb_stage s;
                double out[5];
                check(cb_braking_stage(&rig, speeds[j], 0.0, 0.0, &s, NULL, 0) == CB_OK, "cruise stage status");
                check(fabsl(s.duration - td) <= 1e-14L * td, "t_d = alpha / w (eq. 11)");
                check(fabsl(s.alpha - alpha) <= 1e-14L * alpha, "alpha = w t_d");
                check(fabsl(s.safety_limit - X) <= 1e-13L * (1 + X), "X in closed form");
                check(fabsl(s.end.v - (v - a * td)) <= 1e-13L * (1 + v), "u'(t_d) = v - a t_d");
                /* x_p' = v - a t + (a/w) sin wt = 0 at t_d (method.md §2) */
                check(fabsl(v - a * s.duration + a / w * sinl(w * s.duration)) <= 1e-13L * v, "x_p'(t_d) = 0");
                check(s.limited == 0 && s.segments == 0 && s.duration_applied == s.duration, "no command");
                cb_decelerated(&rig, &s.start, s.duration, out);
                check(fabs(out[2]) <= 1e-13 * speeds[j], "cb_decelerated: x_p'(t_d) = 0");
            }
}

/* from a general state: t_d is the largest max(u, x_p) under full deceleration, on a fine grid */
static void stage_from_general_states(void)
{
    const double states[][3] = {{0.5, 0.1, 0.0}, {0.5, -0.2, 0.3}, {0.3, 0.0, -0.4}, {0.2, 0.3, 0.5},
                                {1.5, -0.05, 0.1}, {0.05, 0.2, -0.3}, {0.0, 0.1, 0.2}, {-0.1, 0.2, 0.0}};
    for (size_t i = 0; i < sizeof states / sizeof states[0]; ++i) {
        cb_rig rig = rig_of(1.3, 0.7, HUGE_VAL, HUGE_VAL);
        cb_stage s;
        double out[5], best = -HUGE_VAL, w = sqrt(9.81 / 1.3), horizon;
        check(cb_braking_stage(&rig, states[i][0], states[i][1], states[i][2], &s, NULL, 0) == CB_OK,
              "general stage status");
        check(s.start.z[0] == states[i][2] && s.start.z[1] == w * states[i][1], "start z = theta' + i w theta");
        horizon = (fabs(states[i][0]) + 1.3 * hypot(s.start.z[0], s.start.z[1]) + 2.0 * 0.7 / w) / 0.7 + 2 * PI / w;
        for (int k = 0; k <= 200000; ++k) {
            double t = horizon * k / 200000.0, value;
            cb_decelerated(&rig, &s.start, t, out);
            value = out[1] > out[0] ? out[1] : out[0];
            best = value > best ? value : best;
        }
        check(s.safety_limit >= best - 1e-12 && s.safety_limit <= best + 1e-9, "X = max of max(u, x_p)");
        cb_decelerated(&rig, &s.start, s.duration, out);
        check(s.safety_limit == (out[1] > out[0] ? out[1] : out[0]), "X at t_d");
    }
}

/* on a cycle grid: whole cycles, >= t_d, < t_d + h */
static void applied_on_grids(void)
{
    const double cycles[] = {0.001, 0.005, 0.01, 0.0137};
    double work[64];
    for (int i = 0; i < 4; ++i) {
        cb_rig rig = rig_of(0.8, 1.1, HUGE_VAL, HUGE_VAL);
        cb_stage s, plain;
        double k;
        check(cb_braking_stage(&rig, 0.6, 0.02, -0.1, &plain, NULL, 0) == CB_OK, "stage");
        check(cb_apply_braking(&rig, 0.6, 0.02, -0.1, cycles[i], work, 64, &s, NULL, 0) == CB_OK, "applied");
        k = s.duration_applied / cycles[i];
        check(fabs(k - floor(k + 0.5)) < 1e-9, "whole cycles");
        check(s.duration_applied >= s.duration && s.duration_applied < s.duration + cycles[i],
              "t_d <= applied < t_d + h");
        check(s.duration == plain.duration && s.safety_limit == plain.safety_limit, "the same t_d and X");
        check(s.end.v == s.start.v - 1.1 * s.duration_applied, "end speed after the applied braking");
    }
}

/* docs/limits.md: the profiles' switching times in closed form */
static void limited_profiles(void)
{
    double b[4], l[3], u, v;
    cb_rig speed_only = rig_of(1.0, 0.9, 0.27, HUGE_VAL), rear = rig_of(1.0, 0.9, HUGE_VAL, 0.1),
           both = rig_of(1.0, 0.9, 0.2, 0.3), none = rig_of(1.0, 0.9, HUGE_VAL, HUGE_VAL);
    check(cb_velocity_profile(&none, 0.27, HUGE_VAL, b, l) == 0, "no limit: no profile");
    check(cb_velocity_profile(&speed_only, 0.27, HUGE_VAL, b, l) == 1 && b[1] == (0.27 + 0.27) / 0.9 && l[0] == -0.9,
          "v_max: -a until -v_max");
    for (int which = 0; which < 2; ++which) {
        cb_rig *r = which ? &both : &rear;
        double R = which ? 0.3 : 0.1;
        int n = cb_velocity_profile(r, 0.27, R, b, l);
        check(n == (which ? 3 : 2), "rear: arrest (with a hold under v_max)");
        u = 0.0; /* integrate the piecewise-constant u'' exactly: the trolley at rest at -R */
        v = 0.27;
        for (int k = 0; k < n; ++k) {
            double d = b[k + 1] - b[k];
            u += v * d + 0.5 * l[k] * d * d;
            v += l[k] * d;
            if (which)
                check(v >= -0.2 - 1e-15, "|u'| <= v_max");
        }
        check(fabs(v) < 1e-15 && fabs(u + R) < 1e-14, "at rest exactly at -R");
    }
    { /* the sampled profile: the velocity at every cycle end equals the profile's */
        double grid[400], sampled[400], vel = 0.27;
        int n = 0;
        cb_velocity_profile(&both, 0.27, 0.3, b, l);
        check(cb_sampled_profile(3, b, l, 0.27, 0.01, 2.5, 10, grid, sampled, &n, NULL, 0) == CB_ENOSPACE && n == 250,
              "sampled: ENOSPACE with the count");
        check(cb_sampled_profile(3, b, l, 0.27, 0.01, 2.5, 400, grid, sampled, &n, NULL, 0) == CB_OK, "sampled");
        for (int i = 0; i < n; ++i) {
            double t = grid[i + 1], exact = 0.27;
            vel += sampled[i] * 0.01;
            for (int k = 0; k < 3; ++k)
                exact += l[k] * (fmin(t, b[k + 1]) > b[k] ? fmin(t, b[k + 1]) - b[k] : 0.0);
            check(fabs(vel - exact) < 1e-13 && fabs(sampled[i]) <= 0.9 * (1 + 1e-12), "sampled velocity, |u''| <= a");
        }
    }
}

/* the limited braking holds its limits: u' >= -v_max, trolley and payload within R (cb_braking_lowest) */
static void limited_braking_holds_limits(void)
{
    static double work[200000], lw[200000];
    double lowest;
    const double cycles[] = {0.0, 0.001, 0.005, 0.01};
    for (int i = 0; i < 4; ++i) {
        cb_rig vmax = rig_of(1.0, 0.9, 0.27, HUGE_VAL), rear = rig_of(10.0, 0.9, HUGE_VAL, 0.1);
        cb_stage s;
        cb_state start = {0.0, 0.27, {0.0, 0.0}};
        size_t need = cb_braking_work_size(&vmax, &start, cycles[i]), rear_need = cb_braking_work_size(&rear, &start,
                                                                                                    cycles[i]);
        check(need > 0 && need <= 200000 && rear_need > 0 && rear_need <= 200000, "work size");
        check(cb_apply_braking(&vmax, 0.27, 0.0, 0.0, cycles[i], work, need - 1, &s, NULL, 0) == CB_ENOSPACE,
              "ENOSPACE below the work size");
        check(cb_apply_braking(&vmax, 0.27, 0.0, 0.0, cycles[i], work, need, &s, NULL, 0) == CB_OK && s.limited,
              "v_max binds (docs/limits.md)");
        check(s.end.v >= -0.27 * (1 + 1e-12), "u' >= -v_max at the end");
        check(cb_apply_braking(&rear, 0.27, 0.0, 0.0, cycles[i], work, rear_need, &s, NULL, 0) == CB_OK && s.limited,
              "the rear limit binds");
        check(cb_braking_lowest(&rear, &s.start, s.segments, s.breaks, s.levels, lw, 200000, &lowest, NULL, 0) ==
                  CB_OK && lowest >= -0.1 - 1e-10, "trolley and payload within R");
        check(s.duration_applied >= s.duration, "applied >= t_d");
    }
}

static void bound_of_simple_targets(void)
{
    double bound = -1.0, zero[2] = {0.0, 0.0}, period = 2 * PI / 2.0;
    check(cb_shortest_time_bound(0.0, zero, 0.9, 2.0, &bound, NULL, 0) == CB_OK && bound == 0.0, "nothing to do: 0");
    check(cb_shortest_time_bound(-0.6, zero, 0.9, 2.0, &bound, NULL, 0) == CB_OK && bound >= 0.6 / 0.9 * (1 - 1e-12),
          "a speed only: >= |v| / a");
    /* -a on one whole period reaches v = -a P with no swing: the bound is at most P */
    check(cb_shortest_time_bound(-0.9 * period, zero, 0.9, 2.0, &bound, NULL, 0) == CB_OK &&
              bound <= period * (1 + 1e-12) && bound >= 0.9 * period / 0.9 * (1 - 1e-12), "P >= bound >= |v| / a");
    check(cb_shortest_time_bound(0.1, zero, 0.0, 2.0, &bound, NULL, 0) == CB_EINVAL, "a = 0: EINVAL");
}

typedef struct {
    int calls;
    double shift;
} counted;

static double square_minus_two(const void *context, double x)
{
    ++((counted *)context)->calls;
    return x * x - 2.0;
}

static double cos_minus_x(const void *context, double x)
{
    ++((counted *)context)->calls;
    return cos(x) - x;
}

static double cubic(const void *context, double x)
{
    double y = x - ((counted *)context)->shift;
    ++((counted *)context)->calls;
    return y * y * y;
}

static double not_finite(const void *context, double x)
{
    (void)context;
    return x > 0.5 ? NAN : -1.0;
}

static void brent(void)
{
    counted c = {0, 0.0};
    double root = 0.0;
    char reason[CB_REASON_SIZE];
    check(cb_brent(square_minus_two, &c, 0.0, 2.0, 1e-300, CB_ROOT_RTOL_MIN, 100, &root, NULL, 0) == CB_OK &&
              fabs(root - sqrt(2.0)) <= 4 * EPS * sqrt(2.0) && c.calls < 15, "sqrt 2, few evaluations");
    c.calls = 0;
    check(cb_brent(cos_minus_x, &c, 2.0, 0.0, 1e-300, CB_ROOT_RTOL_MIN, 100, &root, NULL, 0) == CB_OK &&
              fabs(cos(root) - root) <= 4 * EPS && c.calls < 15, "cos x = x, bracket given high to low");
    for (double shift = -3.0; shift <= 3.0; shift += 0.37) { /* a triple root: bisection steps carry it */
        c.shift = shift;
        check(cb_brent(cubic, &c, -5.0, 5.0, 1e-300, CB_ROOT_RTOL_MIN, 500, &root, NULL, 0) == CB_OK &&
                  fabs(root - shift) <= 1e-5 * (1 + fabs(shift)), "cubic root");
        check(cb_brent(cubic, &c, -5.0, 5.0, 1e-3, CB_ROOT_RTOL_MIN, 500, &root, NULL, 0) == CB_OK &&
                  fabs(root - shift) <= 1e-3 + 1e-5, "xtol: within xtol of the root");
    }
    check(cb_brent(square_minus_two, &c, 0.0, sqrt(2.0) * 0 + 1.0, 1e-300, CB_ROOT_RTOL_MIN, 100, &root, reason,
                   sizeof reason) == CB_EINVAL && strstr(reason, "same sign") != NULL, "no sign change: EINVAL");
    c.shift = 0.25;
    check(cb_brent(cubic, &c, 0.25, 3.0, 1e-300, CB_ROOT_RTOL_MIN, 100, &root, NULL, 0) == CB_OK && root == 0.25,
          "a zero at an end is returned");
    check(cb_brent(square_minus_two, &c, 0.0, 2.0, 0.0, CB_ROOT_RTOL_MIN, 100, &root, NULL, 0) == CB_EINVAL,
          "xtol 0: EINVAL");
    check(cb_brent(square_minus_two, &c, 0.0, 2.0, 1e-12, 1e-16, 100, &root, NULL, 0) == CB_EINVAL, "rtol < 4 eps");
    check(cb_brent(square_minus_two, &c, 0.0, 2.0, 1e-300, CB_ROOT_RTOL_MIN, 2, &root, reason, sizeof reason) ==
              CB_EFAIL && strstr(reason, "no convergence in 2 iterations") != NULL, "maxiter: EFAIL");
    check(cb_brent(not_finite, &c, 0.0, 1.0, 1e-300, CB_ROOT_RTOL_MIN, 100, &root, reason, sizeof reason) ==
              CB_EFAIL, "f not finite: EFAIL");
}

static void argument_errors(void)
{
    char reason[CB_REASON_SIZE];
    cb_stage s;
    double work[8];
    cb_rig bad = rig_of(-1.0, 0.9, HUGE_VAL, HUGE_VAL), rig = rig_of(1.0, 0.9, HUGE_VAL, HUGE_VAL);
    check(cb_braking_stage(&bad, 0.3, 0.0, 0.0, &s, reason, sizeof reason) == CB_EINVAL &&
              strstr(reason, "length = -1 m") != NULL, "a negative length is named");
    bad = rig_of(1.0, 0.9, 0.0, HUGE_VAL);
    check(cb_rig_check(&bad, reason, sizeof reason) == CB_EINVAL && strstr(reason, "v_max = 0") != NULL, "v_max 0");
    check(cb_braking_stage(&rig, NAN, 0.0, 0.0, &s, reason, sizeof reason) == CB_EINVAL, "NaN speed");
    check(cb_apply_braking(&rig, 0.3, 0.0, 0.0, -0.001, work, 8, &s, reason, sizeof reason) == CB_EINVAL,
          "negative cycle");
    check(cb_limited_braking(&rig, &s.start, 0.0, work, 8, &s, reason, sizeof reason) == CB_EINVAL &&
              strstr(reason, "neither") != NULL, "limited braking without a limit");
    check(cb_apply_braking(&rig, 0.3, 0.0, 0.0, 0.0, NULL, 0, &s, reason, sizeof reason) == CB_OK &&
              reason[0] == '\0', "no limit: no workspace needed, the reason cleared");
}

int main(void)
{
    eq11_against_long_double();
    stage_from_cruise();
    stage_from_general_states();
    applied_on_grids();
    limited_profiles();
    limited_braking_holds_limits();
    bound_of_simple_targets();
    brent();
    argument_errors();
    printf("%d checks; %d failures\n", checks, failures);
    return failures != 0;
}
