/* The C core's response and extrema (cranebrake/core/cb_response.c, cb_extrema.c) on their own, against
   closed forms that do not come from the code under test: the braking stage from cruise (docs/method.md
   §2: theta, theta', x_p' and the farthest point X of eq. 11), swing moments by quadrature,
   superposition of the unit responses, polynomial roots, the grid, the capacity and argument errors.
   Prints one summary line; exit status 0 when every check holds. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cb_extrema.h"
#include "cb_response.h"

#include "check.h"

static int close_to(double a, double b, double tol)
{
    return fabs(a - b) <= tol * (1.0 + fabs(b));
}

/* A response over caller arrays: breaks, coefficients and the state arrays of M + 1 breaks. */
typedef struct {
    double u[64], v[64], z[128];
    cb_response r;
} owned;

static void make(owned *o, int segments, int order, double omega, double length, const double *breaks,
                 const double *coefficients, double u0, double v0, double zr, double zi)
{
    o->r.segments = segments;
    o->r.order = order;
    o->r.omega = omega;
    o->r.length = length;
    o->r.breaks = breaks;
    o->r.coefficients = coefficients;
    o->r.u = o->u;
    o->r.v = o->v;
    o->r.z = o->z;
    o->u[0] = u0;
    o->v[0] = v0;
    o->z[0] = zr;
    o->z[1] = zi;
}

/* eq. 11, alpha - sin alpha = w v / a, by bisection (the left side increases) */
static double braking_angle(double rhs)
{
    double lo = 0.0, hi = rhs + 2.0;
    for (int i = 0; i < 200; ++i) {
        double mid = 0.5 * (lo + hi);
        if (mid - sin(mid) < rhs)
            lo = mid;
        else
            hi = mid;
    }
    return 0.5 * (lo + hi);
}

static void braking_from_cruise(void)
{
    const double L = 2.5, g = 9.81, a = 0.8, v = 1.1, w = sqrt(g / L), period = 2.0 * 3.14159265358979323846 / w;
    double alpha = braking_angle(w * v / a), td = alpha / w, breaks[2] = {0.0, td}, c[1] = {-a}, out[7];
    double X = v * td - 0.5 * a * td * td + a / (w * w) * (1.0 - cos(alpha)), best[2], cand[32];
    int count = 0;
    owned o;
    make(&o, 1, 1, w, L, breaks, c, 0.0, v, 0.0, 0.0);
    check(cb_response_propagate(&o.r, NULL, 0) == CB_OK, "propagate braking");
    for (int i = 0; i <= 10; ++i) {
        double t = td * i / 10.0;
        cb_response_at_one(&o.r, t, out);
        check(close_to(out[3], -(a / g) * (1.0 - cos(w * t)), 1e-13), "braking theta (method.md §2)");
        check(close_to(out[4], -(a / (w * L)) * sin(w * t), 1e-13), "braking theta' (method.md §2)");
        check(close_to(out[6], v - a * t + (a / w) * sin(w * t), 1e-13), "braking x_p' (method.md §2)");
        check(close_to(out[1], v - a * t, 1e-15) && close_to(out[2], v * t - 0.5 * a * t * t, 1e-15),
              "braking trolley");
    }
    check(cb_position_peaks(&o.r, period, CB_PAYLOAD, 16, cand, &count, best, NULL, 0) == CB_OK,
          "payload peaks of braking");
    check(close_to(best[0], X, 1e-13), "the braking stage's farthest payload point is X (eq. 11)");
    check(fabs(best[1] - td) <= 1e-6 * td, "... at t_d");
    check(count >= 1 && cand[0] <= best[0], "the grid's maximum is a candidate");
    check(cb_position_peaks(&o.r, period, CB_TROLLEY, 16, cand, &count, best, NULL, 0) == CB_OK, "trolley");
    check(v / a < td && close_to(best[0], v * v / (2.0 * a), 1e-15) && close_to(best[1], v / a, 1e-15),
          "the trolley's farthest point is where it stops, v^2 / (2a) at v/a (before t_d here)");
}

static double trapezoid_moment(int k, double w, double tau, int imaginary)
{
    const int n = 200000;
    double sum = 0.0, h = tau / n;
    for (int i = 0; i <= n; ++i) {
        double s = i * h, f = pow(s, k) * (imaginary ? -sin(w * s) : cos(w * s));
        sum += (i == 0 || i == n) ? 0.5 * f : f;
    }
    return sum * h;
}

static void moments_by_quadrature(void)
{
    double omega[3] = {0.7, 3.0, 9.0}, tau[3] = {1.3, 0.4, 2.0}, out[3 * 2 * 5];
    check(cb_swing_moments(5, 3, omega, tau, out, NULL, 0) == CB_OK, "swing moments");
    for (int j = 0; j < 3; ++j)
        for (int k = 0; k < 5; ++k) {
            double re = trapezoid_moment(k, omega[j], tau[j], 0), im = trapezoid_moment(k, omega[j], tau[j], 1);
            double scale = pow(tau[j], k + 1);
            check(fabs(out[2 * (5 * j + k)] - re) <= 1e-8 * scale && fabs(out[2 * (5 * j + k) + 1] - im) <= 1e-8 * scale,
                  "I_k by the trapezoid rule (method.md §4)");
        }
}

static void superposition_and_consistency(void)
{
    const int M = 4, K = 3, n = 9;
    const double w = 2.2, L = 1.7;
    double breaks[5] = {0.0, 0.3, 0.8, 1.1, 1.9}, C[12], times[9], vel[9 * 12], pos[9 * 12], th[9 * 12], one[7];
    double many[7 * 9];
    owned o;
    for (int i = 0; i < M * K; ++i)
        C[i] = sin(1.0 + 3.7 * i);
    for (int j = 0; j < n; ++j)
        times[j] = -0.2 + 0.3 * j;
    make(&o, M, K, w, L, breaks, C, 0.0, 0.0, 0.0, 0.0);
    check(cb_response_propagate(&o.r, NULL, 0) == CB_OK, "propagate from rest");
    check(cb_unit_responses(M, K, breaks, w, L, n, times, vel, pos, th, NULL, 0) == CB_OK, "unit responses");
    check(cb_response_at(&o.r, n, times, many, NULL, 0) == CB_OK, "at many times");
    for (int j = 0; j < n; ++j) {
        double sv = 0.0, su = 0.0, st = 0.0;
        for (int i = 0; i < M * K; ++i) {
            sv += C[i] * vel[j * M * K + i];
            su += C[i] * pos[j * M * K + i];
            st += C[i] * th[j * M * K + i];
        }
        cb_response_at_one(&o.r, times[j], one);
        check(close_to(sv, one[1], 1e-13) && close_to(su, one[2], 1e-13) && close_to(st, one[3], 1e-13),
              "the unit responses superpose to the response from rest");
        for (int f = 0; f < 7; ++f)
            check(many[f * n + j] == one[f], "cb_response_at is cb_response_at_one at each time");
    }
    for (int m = 1; m <= M; ++m) { /* continuity across every break, the break states */
        double before[7], at[7];
        cb_response_at_one(&o.r, breaks[m] * (1.0 - 1e-12), before);
        cb_response_at_one(&o.r, breaks[m], at);
        check(close_to(before[1], at[1], 1e-10) && close_to(before[2], at[2], 1e-10) &&
                  close_to(before[3], at[3], 1e-10) && close_to(before[4], at[4], 1e-10),
              "the response is continuous at the breaks");
        check(at[1] == o.v[m] && at[2] == o.u[m] && at[4] == o.z[2 * m], "the break states");
    }
}

static void roots_grid_and_extrema(void)
{
    /* (x - 0.3)(x - 0.7)(x - 1.2)(x + 0.5), low to high */
    double c[5] = {-0.126, 0.453, 0.31, -1.7, 1.0}, roots[4], quad[3] = {2.0, -3.0, 1.0}; /* (x-1)(x-2) */
    double breaks[3] = {0.0, 1.0, 2.5}, times[8], C[6] = {1.0, -4.0, 3.0, -1.0, 0.0, 0.5}, best[2], inside[4];
    double ve[4], cand[2];
    int n = cb_roots_inside(c, 5, 1.0, roots), count;
    owned o;
    check(n == 2 && fabs(roots[0] - 0.3) < 1e-14 && fabs(roots[1] - 0.7) < 1e-14, "quartic roots in (0, 1)");
    n = cb_roots_inside(quad, 3, 3.0, roots);
    check(n == 2 && roots[0] == 1.0 && roots[1] == 2.0, "quadratic roots, increasing");
    check(cb_roots_inside(quad, 3, 1.0, roots) == 0, "a root at the end is not inside");
    check(cb_dense_times(2, breaks, 1.0, 2, 8, times, &count, NULL, 0) == CB_OK && count == 6, "grid count");
    check(times[0] == 0.0 && times[1] == 0.5 && times[2] == 1.0 && times[5] == 2.5, "grid times");
    check(cb_dense_times(2, breaks, 1.0, 2, 3, times, &count, NULL, 0) == CB_ENOSPACE && count == 6,
          "a short grid array is reported with the count");
    make(&o, 2, 3, 3.0, 1.0, breaks, C, 0.0, 0.2, 0.0, 0.0);
    check(cb_response_propagate(&o.r, NULL, 0) == CB_OK, "propagate quadratic");
    /* u'' = 1 - 4s + 3s^2 on [0, 1): extrema at s = 0, 1 (|1|, |0|) and s = 2/3 (|-1/3|); on [1, 2.5):
       -1 + 0.5 s^2 at s = 0 (|-1|) and 1.5 (|0.125|) */
    check(cb_acceleration_extrema(&o.r, best, inside, &count, NULL, 0) == CB_OK, "acceleration extrema");
    check(count == 1 && fabs(inside[0] - 2.0 / 3.0) < 1e-15 && best[0] == 1.0 && best[1] == 0.0,
          "peak |u''| and the critical points");
    check(cb_velocity_extrema(&o.r, ve, NULL, 0) == CB_OK, "velocity extrema");
    { /* u' at the breaks and at u'' = 0 (s = 1/3 and 1 on the first segment, s = sqrt 2 on the second) */
        double v13 = 0.2 + 1.0 / 3 - 2.0 / 9 + 1.0 / 27, v1 = 0.2 + 1 - 2 + 1, vend;
        double s = 1.5, v25 = v1 - s + s * s * s / 6.0, r2 = sqrt(2.0), vr2 = v1 - r2 + r2 * r2 * r2 / 6.0;
        vend = v25;
        check(close_to(ve[0], fmax(fmax(v13, fabs(vend)), fmax(fabs(vr2), 0.2)), 1e-14), "peak speed");
        check(close_to(ve[2], fmin(fmin(v13, vend), fmin(vr2, v1)), 1e-14) && close_to(ve[3], 1.0 + r2, 1e-14),
              "min velocity, at the root of u''");
    }
    check(cb_position_peaks(&o.r, 1.0, CB_TROLLEY, 0, cand, &count, best, NULL, 0) == CB_ENOSPACE && count >= 1,
          "a short candidate array is reported with the count");
}

static void argument_errors(void)
{
    double breaks[2] = {0.0, 1.0}, c[1] = {1.0}, best[2], cand[2];
    char reason[CB_REASON_SIZE];
    int count;
    owned o;
    make(&o, 1, 1, 0.0, 1.0, breaks, c, 0.0, 0.0, 0.0, 0.0);
    check(cb_response_propagate(&o.r, reason, sizeof reason) == CB_EINVAL && strstr(reason, "omega = 0") != NULL,
          "omega = 0 is EINVAL with a reason naming it");
    o.r.omega = 1.0;
    o.r.order = 0;
    check(cb_response_propagate(&o.r, reason, sizeof reason) == CB_EINVAL && strstr(reason, "order 0") != NULL,
          "order 0 is EINVAL");
    o.r.order = 1;
    check(cb_response_propagate(&o.r, reason, sizeof reason) == CB_OK && reason[0] == '\0', "ok clears the reason");
    check(cb_position_peaks(&o.r, 1.0, 7, 1, cand, &count, best, reason, sizeof reason) == CB_EINVAL,
          "an unknown `which` is EINVAL");
    check(cb_response_at(NULL, 1, breaks, cand, reason, sizeof reason) == CB_EINVAL, "a NULL response");
    check(cb_swing_moments(0, 1, breaks, breaks, cand, reason, sizeof reason) == CB_EINVAL, "order 0 moments");
}

int main(void)
{
    braking_from_cruise();
    moments_by_quadrature();
    superposition_and_consistency();
    roots_grid_and_extrema();
    argument_errors();
    printf("%d checks; %d failures\n", checks, failures);
    return failures != 0;
}
