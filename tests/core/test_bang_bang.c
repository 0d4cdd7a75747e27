/* The C core's time-optimal solves (cranebrake/core/cb_bang_bang.c) on their own, against what does not come
   from the code under test: the end conditions of a bang-bang command integrated per arc in closed form as
   sines and cosines (int cos(ws) = sin(ws)/w), the Jacobian against central differences, commands built to
   meet the end conditions exactly (the start state chosen to match) whose switches the solvers must find again
   from a coarse 40-step average of the command, a command with a hold at v_max likewise, and the argument and
   workspace errors. Prints one summary line; exit status 0 when every check holds. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "cb_bang_bang.h"

#define PI 3.14159265358979323846
#define STEPS 40

#include "check.h"

static cb_bang_bang_problem problem_of(double L, double a, double v, double zr, double zi)
{
    cb_bang_bang_problem p;
    p.omega = sqrt(9.81 / L);
    p.period = 2.0 * PI / p.omega;
    p.length = L;
    p.a_max = a;
    p.v = v;
    p.z[0] = zr;
    p.z[1] = zi;
    return p;
}

/* int_0^T u'' e^{-iws} ds per arc: l (sin(w b1) - sin(w b0)) / w - i l (cos(w b0) - cos(w b1)) / w */
static void reference_integrals(double w, int arcs, const double *breaks, const double *levels, double *re,
                                double *im, double *speed)
{
    *re = *im = *speed = 0.0;
    for (int j = 0; j < arcs; ++j) {
        *re += levels[j] * (sin(w * breaks[j + 1]) - sin(w * breaks[j])) / w;
        *im -= levels[j] * (cos(w * breaks[j]) - cos(w * breaks[j + 1])) / w;
        *speed += levels[j] * (breaks[j + 1] - breaks[j]);
    }
}

/* the step averages over [j dt, (j + 1) dt] of the command (0 beyond its end), dt = T_guess / STEPS */
static void step_averages(int arcs, const double *breaks, const double *levels, double T_guess, double *out)
{
    double dt = T_guess / STEPS;
    for (int j = 0; j < STEPS; ++j) {
        double lo = j * dt, hi = (j + 1) * dt, sum = 0.0;
        for (int m = 0; m < arcs; ++m) {
            double a = breaks[m] > lo ? breaks[m] : lo, b = breaks[m + 1] < hi ? breaks[m + 1] : hi;
            if (b > a)
                sum += levels[m] * (b - a);
        }
        out[j] = sum / dt;
    }
}

static void test_switch_times(void)
{
    double out[5];
    cb_switch_times(0.3, 0.4, 5, 2.0, out);
    check(out[0] == 0.3 && fabs(out[1] - 0.7) < 1e-15 && fabs(out[2] - 2.3) < 1e-15 && fabs(out[3] - 2.7) < 1e-15
              && fabs(out[4] - 4.3) < 1e-15, "switch times alternate the gaps g and P - g");
}

/* a command of sign sigma and k switches at x; the start state made to meet the end conditions */
static cb_bang_bang_problem exact_problem(double L, double a, int sigma, int k, const double *x, double *breaks,
                                          double *levels)
{
    cb_bang_bang_problem p = problem_of(L, a, 0.0, 0.0, 0.0);
    double re, im, speed;
    check(cb_bang_bang_arcs(sigma, k, x, p.period, a, breaks, levels, NULL, 0) == CB_OK, "arcs");
    reference_integrals(p.omega, k + 1, breaks, levels, &re, &im, &speed);
    p.v = -speed;
    p.z[0] = -re / L;
    p.z[1] = -im / L;
    return p;
}

static void test_residual_and_jacobian(int sigma, int k, const double *x)
{
    double breaks[16], levels[16], r[3], J[9], ref_re, ref_im, ref_v, h = 1e-6;
    cb_bang_bang_problem p = problem_of(1.7, 0.9, 0.8, 0.05, -0.2);
    check(cb_bang_bang_residual(&p, sigma, k, x, breaks, levels, r, J, NULL, 0) == CB_OK, "residual");
    reference_integrals(p.omega, k + 1, breaks, levels, &ref_re, &ref_im, &ref_v);
    check(fabs(r[0] - (ref_re + p.length * p.z[0])) < 1e-13 && fabs(r[1] - (ref_im + p.length * p.z[1])) < 1e-13
              && fabs(r[2] - (ref_v + p.v)) < 1e-13, "the end conditions against the closed form per arc");
    for (int c = 0; c < 3; ++c) {
        double xp[3], xm[3], rp[3], rm[3];
        memcpy(xp, x, sizeof xp);
        memcpy(xm, x, sizeof xm);
        xp[c] += h;
        xm[c] -= h;
        cb_bang_bang_residual(&p, sigma, k, xp, breaks, levels, rp, NULL, NULL, 0);
        cb_bang_bang_residual(&p, sigma, k, xm, breaks, levels, rm, NULL, NULL, 0);
        for (int i = 0; i < 3; ++i)
            check(fabs((rp[i] - rm[i]) / (2 * h) - J[3 * i + c]) < 1e-7 * (1.0 + fabs(J[3 * i + c])),
                  "the Jacobian against central differences");
    }
}

/* the solver finds x again from the STEPS-step average of the command over T (1 + stretch) */
static void test_from_guess(double L, double a, int sigma, int k, const double *x, double stretch)
{
    double breaks[2 * STEPS + 2], levels[2 * STEPS + 1], guess[STEPS], work[STEPS * STEPS + 16 * STEPS + 16];
    double b0[16], l0[16];
    cb_bang_bang_result result;
    cb_bang_bang_problem p = exact_problem(L, a, sigma, k, x, b0, l0);
    step_averages(k + 1, b0, l0, x[2] * (1.0 + stretch), guess);
    check(cb_bang_bang_from_guess(&p, STEPS, guess, x[2] * (1.0 + stretch), work, sizeof work / sizeof *work,
                                  breaks, levels, &result, NULL, 0) == CB_OK, "from guess: status");
    check(result.found == 1, result.why);
    check(result.sigma == sigma && result.switches == k && result.arcs == k + 1, "from guess: sigma and k");
    check(fabs(result.T - x[2]) < 1e-12 && result.residual <= 1e-14, "from guess: T found again");
    for (int j = 0; j <= k + 1; ++j)
        check(fabs(breaks[j] - b0[j]) < 1e-11, "from guess: the switches found again");
    for (int j = 0; j <= k; ++j)
        check(levels[j] == l0[j], "from guess: the levels");
}

static void test_holds(void)
{
    /* +a for d0 up to v_max, hold d1, -a for d2, +a for d3 back to 0: v_max - a d2 + a d3 = 0 */
    double a = 0.7, v_max = 0.5, d[4] = {0.3, 0.9, 0.0, 0.0}, breaks[STEPS + 1], levels[STEPS];
    double b0[5], l0[4] = {a, 0.0, -a, a}, guess[STEPS], work[STEPS * STEPS + 16 * STEPS + 16], re, im, speed;
    double T, T_guess, r[4], J[16], h = 1e-6;
    int signs[4] = {1, 0, -1, 1}, holds[1] = {1};
    cb_bang_bang_result result;
    cb_bang_bang_problem p = problem_of(0.8, a, v_max - a * d[0], 0.0, 0.0);
    d[3] = 0.3; /* (the -a to +a switch near a step end: no step between them averages to about 0) */
    d[2] = (v_max + a * d[3]) / a;
    b0[0] = 0.0;
    for (int j = 0; j < 4; ++j)
        b0[j + 1] = b0[j] + d[j];
    T = b0[4];
    reference_integrals(p.omega, 4, b0, l0, &re, &im, &speed);
    check(fabs(p.v + speed) < 1e-15, "the hold command stops the trolley");
    p.z[0] = -re / p.length;
    p.z[1] = -im / p.length;
    check(cb_hold_arcs_residual(&p, 4, signs, holds, &v_max, d, work, sizeof work / sizeof *work, r, J, NULL, 0)
              == CB_OK && fabs(r[0]) < 1e-13 && fabs(r[1]) < 1e-13 && fabs(r[2]) < 1e-13 && fabs(r[3]) < 1e-13,
          "holds: the residual vanishes at the built command");
    for (int c = 0; c < 4; ++c) {
        double dp[4], dm[4], rp[4], rm[4];
        memcpy(dp, d, sizeof dp);
        memcpy(dm, d, sizeof dm);
        dp[c] += h;
        dm[c] -= h;
        cb_hold_arcs_residual(&p, 4, signs, holds, &v_max, dp, work, sizeof work / sizeof *work, rp, NULL, NULL, 0);
        cb_hold_arcs_residual(&p, 4, signs, holds, &v_max, dm, work, sizeof work / sizeof *work, rm, NULL, NULL, 0);
        for (int i = 0; i < 4; ++i)
            check(fabs((rp[i] - rm[i]) / (2 * h) - J[4 * i + c]) < 1e-7 * (1.0 + fabs(J[4 * i + c])),
                  "holds: the Jacobian against central differences");
    }
    T_guess = T / (1.0 - 0.3 / STEPS); /* the last step mostly inside the command: it rounds to +peak */
    step_averages(4, b0, l0, T_guess, guess);
    check(cb_hold_arcs_from_guess(&p, v_max, STEPS, guess, T_guess, work, sizeof work / sizeof *work, breaks,
                                  levels, &result, NULL, 0) == CB_OK, "holds: status");
    check(result.found == 1, result.why);
    check(result.arcs == 4 && fabs(result.T - T) < 1e-12, "holds: T found again");
    for (int j = 0; j < 4; ++j)
        check(fabs(breaks[j + 1] - b0[j + 1]) < 1e-11 && levels[j] == l0[j], "holds: the arcs found again");
    /* v_max above the speeds reached: the 0-arc is no hold */
    check(cb_hold_arcs_from_guess(&p, 2.0 * v_max, STEPS, guess, T_guess, work, sizeof work / sizeof *work,
                                  breaks, levels, &result, NULL, 0) == CB_OK && result.found == 0 &&
              strstr(result.why, "off the speed limit") != NULL, "holds: a 0-arc off v_max is refused");
    /* the guess' own length: the arcs are not shorter than the guess */
    step_averages(4, b0, l0, T, guess);
    check(cb_hold_arcs_from_guess(&p, v_max, STEPS, guess, T, work, sizeof work / sizeof *work, breaks, levels,
                                  &result, NULL, 0) == CB_OK && result.found == 0, "holds: T not below the guess'");
}

static void test_refusals_and_errors(void)
{
    double guess[STEPS], breaks[2 * STEPS + 2], levels[2 * STEPS + 1], work[STEPS * STEPS + 16 * STEPS + 16];
    double x[3] = {0.2, 0.5, 1.0};
    char reason[CB_REASON_SIZE];
    cb_bang_bang_result result;
    cb_bang_bang_problem p = problem_of(1.0, 0.9, 0.5, 0.0, 0.0), bad = p;
    for (int j = 0; j < STEPS; ++j)
        guess[j] = -1.0;
    check(cb_bang_bang_from_guess(&p, STEPS, guess, 1.0, work, sizeof work / sizeof *work, breaks, levels, &result,
                                  reason, sizeof reason) == CB_OK && result.found == 0 && result.switches == 0 &&
              result.sigma == -1 && strstr(result.why, "0 switches") != NULL, "no switch: not found, and why");
    check(cb_bang_bang_from_guess(&p, STEPS, guess, 1.0, work, 10, breaks, levels, &result, reason, sizeof reason)
              == CB_ENOSPACE && strstr(reason, "needed") != NULL, "a small workspace: ENOSPACE");
    check(cb_bang_bang_from_guess(&p, 1, guess, 1.0, work, sizeof work / sizeof *work, breaks, levels, &result,
                                  reason, sizeof reason) == CB_EINVAL, "n = 1: EINVAL");
    for (int j = 0; j < STEPS; ++j)
        guess[j] = 0.0;
    check(cb_bang_bang_from_guess(&p, STEPS, guess, 1.0, work, sizeof work / sizeof *work, breaks, levels, &result,
                                  reason, sizeof reason) == CB_EINVAL && strstr(reason, "every level") != NULL,
          "a zero guess: EINVAL");
    guess[3] = NAN;
    check(cb_hold_arcs_from_guess(&p, 0.5, STEPS, guess, 1.0, work, sizeof work / sizeof *work, breaks, levels,
                                  &result, reason, sizeof reason) == CB_EINVAL, "a NaN level: EINVAL");
    guess[3] = 1.0;
    check(cb_hold_arcs_from_guess(&p, 0.0, STEPS, guess, 1.0, work, sizeof work / sizeof *work, breaks, levels,
                                  &result, reason, sizeof reason) == CB_EINVAL, "v_max = 0: EINVAL");
    check(cb_bang_bang_arcs(2, 2, x, 2.0, 0.9, breaks, levels, reason, sizeof reason) == CB_EINVAL, "sigma 2");
    check(cb_bang_bang_arcs(1, 1, x, 2.0, 0.9, breaks, levels, reason, sizeof reason) == CB_EINVAL, "k = 1");
    bad.omega = -1.0;
    check(cb_bang_bang_residual(&bad, 1, 2, x, breaks, levels, guess, NULL, reason, sizeof reason) == CB_EINVAL &&
              reason[0] != '\0', "a bad problem: EINVAL with a reason");
    check(cb_bang_bang_residual(&p, 1, 2, x, breaks, levels, guess, NULL, reason, sizeof reason) == CB_OK &&
              reason[0] == '\0', "success clears the reason");
    check(cb_bang_bang_work_size(0) == 0 && cb_bang_bang_work_size(STEPS) == sizeof work / sizeof *work,
          "work size");
}

int main(void)
{
    double x2[3] = {0.4, 1.1, 1.5}, x2r[3] = {1.1, 0.4, 1.5}, x3[3] = {0.3, 0.7, 4.0}, x4[3] = {0.2, 0.5, 6.5};
    test_switch_times();
    test_residual_and_jacobian(1, 2, x2);
    test_residual_and_jacobian(-1, 2, x2r);
    test_residual_and_jacobian(1, 3, x3);
    test_residual_and_jacobian(-1, 4, x4);
    test_from_guess(0.5, 0.9, 1, 2, x2, 0.004);
    test_from_guess(2.0, 0.5, -1, 2, x2, 0.01);
    {
        double P = 2.0 * PI / sqrt(9.81 / 1.0), x[3];
        x[0] = 0.25;
        x[1] = 0.35 * P;
        x[2] = 0.25 + P + 0.2; /* switches at s1, s1 + g, s1 + P; T after */
        test_from_guess(1.0, 1.2, 1, 3, x, 0.003);
        test_from_guess(1.0, 1.2, -1, 3, x, -0.003);
    }
    test_holds();
    test_refusals_and_errors();
    printf("%d checks; %d failures\n", checks, failures);
    return failures != 0;
}
