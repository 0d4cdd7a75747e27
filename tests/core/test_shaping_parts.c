/* The C core's shaping parts (cranebrake/core/cb_bases.c, cb_conditions.c, cb_limit_rows.c) on their own,
   against closed forms that do not come from the code under test: the N = 3 steps of the paper (method.md §4:
   each step's moments in closed form; the solution of the three end conditions leaves the crane at rest after
   the braking stage of §2, checked through cb_response), the polynomial basis's moments against quadrature,
   the limit rows against the response they linearise (superposition, §5), the warm start's row matching,
   the argument and workspace errors. Prints one summary line; exit status 0 when every check holds. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "cb_bases.h"
#include "cb_conditions.h"
#include "cb_limit_rows.h"
#include "cb_response.h"

#define PI 3.14159265358979323846

#include "check.h"

static int close_to(double a, double b, double tol)
{
    return fabs(a - b) <= tol * (1.0 + fabs(b));
}

static double det3(const double *a)
{
    return a[0] * (a[4] * a[8] - a[5] * a[7]) - a[1] * (a[3] * a[8] - a[5] * a[6]) + a[2] * (a[3] * a[7] - a[4] * a[6]);
}

/* x = a^-1 b for a 3 x 3 a, by Cramer's rule */
static void solve3(const double *a, const double *b, double *x)
{
    double d = det3(a);
    for (int c = 0; c < 3; ++c) {
        double m[9];
        for (int i = 0; i < 9; ++i)
            m[i] = (i % 3 == c) ? b[i / 3] : a[i];
        x[c] = det3(m) / d;
    }
}

/* eq. 11, alpha - sin alpha = rhs, by bisection (the left side increases) */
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

/* the end state of `command` (segments x order on breaks) from (u, v, z): out (u, v, Re z, Im z) */
static void end_state(int segments, int order, const double *breaks, const double *command, double w, double L,
                      double u, double v, const double z[2], double out[4])
{
    double us[65], vs[65], zs[130];
    cb_response r = {segments, order, w, L, breaks, command, us, vs, zs};
    us[0] = u;
    vs[0] = v;
    zs[0] = z[0];
    zs[1] = z[1];
    check(cb_response_propagate(&r, NULL, 0) == CB_OK, "propagate the shaped command");
    out[0] = us[segments];
    out[1] = vs[segments];
    out[2] = zs[2 * segments];
    out[3] = zs[2 * segments + 1];
}

static void three_steps_closed_form(void)
{
    const double L = 2.5, g = 9.81, a = 0.8, v = 1.1, w = sqrt(g / L);
    double alpha = braking_angle(w * v / a), td = alpha / w, vd = v - a * td, zd[2], rhs[3], A[9], p[3], end[4];
    double T = 1.3 * 2.0 * PI / w, delta = T / 3.0, breaks[4], columns[9], command[3];
    int segments, order;
    /* z(t_d) = -(a / (i w L)) (e^{i alpha} - 1) = (a / (w L)) (-sin alpha, cos alpha - 1) (method.md §2) */
    zd[0] = -a / (w * L) * sin(alpha);
    zd[1] = a / (w * L) * (cos(alpha) - 1.0);
    check(cb_basis_shape(CB_STEPS, T, 3, 0.0, &segments, &order, NULL, 0) == CB_OK && segments == 3 && order == 1,
          "steps-3: 3 constant pieces");
    check(cb_basis_fill(CB_STEPS, T, 3, 0.0, breaks, columns, NULL, 0) == CB_OK, "steps-3 basis");
    check(breaks[0] == 0.0 && close_to(breaks[1], delta, 1e-15) && close_to(breaks[2], 2 * delta, 1e-15) &&
              breaks[3] == T, "steps of T/N (eq. 3)");
    {
        cb_basis b = {3, segments, order, breaks, columns};
        check(cb_condition_matrix(&b, w, A, NULL, 0) == CB_OK, "steps-3 condition matrix");
        for (int k = 1; k <= 3; ++k) {
            /* (e^{-iw(k-1)D} - e^{-iwkD}) / (iw) = (sin(wkD) - sin(w(k-1)D), cos(wkD) - cos(w(k-1)D)) / w */
            double re = (sin(w * k * delta) - sin(w * (k - 1) * delta)) / w;
            double im = (cos(w * k * delta) - cos(w * (k - 1) * delta)) / w;
            check(fabs(A[k - 1] - re) <= 1e-14 * T && fabs(A[3 + k - 1] - im) <= 1e-14 * T,
                  "step k's swing moment (method.md §4)");
            check(close_to(A[6 + k - 1], delta, 1e-15), "step k's velocity moment is T/N");
        }
        cb_condition_rhs(L, vd, zd, rhs);
        check(rhs[0] == -L * zd[0] && rhs[1] == -L * zd[1] && rhs[2] == -vd, "the right-hand side [-L z_d, -v_d]");
        check(fabs(det3(A)) > 1e-6 * T * T * T, "T = 1.3 periods is not singular (eq. 17: w T = 3 k pi)");
        solve3(A, rhs, p);
        check(cb_basis_command(&b, p, command, NULL, 0) == CB_OK, "the command of the inputs");
        check(command[0] == p[0] && command[1] == p[1] && command[2] == p[2], "steps: the command is the inputs");
        end_state(3, 1, breaks, command, w, L, 0.0, vd, zd, end);
        check(fabs(end[1]) < 1e-12 && fabs(end[2]) < 1e-12 && fabs(end[3]) < 1e-12,
              "the three end conditions leave the crane at rest (method.md §3)");
    }
    { /* singular at w T = 3 pi (eq. 17) */
        double Ts = 3.0 * PI / w, bs[4], cs[9], As[9];
        cb_basis b = {3, 3, 1, bs, cs};
        check(cb_basis_fill(CB_STEPS, Ts, 3, 0.0, bs, cs, NULL, 0) == CB_OK, "steps-3 at the singular time");
        check(cb_condition_matrix(&b, w, As, NULL, 0) == CB_OK && fabs(det3(As)) < 1e-12 * Ts * Ts * Ts,
              "steps-3's conditions are singular at w T = 3 pi (eq. 17)");
    }
    { /* the quadratic (N = 3, eq. 24) from the same state: also at rest */
        double bq[2], cq[9], Aq[9], pq[3], cmd[3];
        cb_basis b = {3, 1, 3, bq, cq};
        check(cb_basis_fill(CB_POLY, T, 3, 0.0, bq, cq, NULL, 0) == CB_OK, "poly-3 basis");
        check(cb_condition_matrix(&b, w, Aq, NULL, 0) == CB_OK, "poly-3 condition matrix");
        solve3(Aq, rhs, pq);
        check(cb_basis_command(&b, pq, cmd, NULL, 0) == CB_OK, "poly-3 command");
        end_state(1, 3, bq, cmd, w, L, 0.0, vd, zd, end);
        check(fabs(end[1]) < 1e-12 && fabs(end[2]) < 1e-12 && fabs(end[3]) < 1e-12,
              "poly-3: the end conditions leave the crane at rest (eq. 24)");
    }
}

/* int_0^T (s/T)^j e^{-iws} ds by Simpson's rule on n intervals */
static void simpson_moment(int j, double w, double T, int n, double *re, double *im)
{
    double h = T / n, sr = 0.0, si = 0.0;
    for (int i = 0; i <= n; ++i) {
        double s = i * h, f = pow(s / T, j), weight = (i == 0 || i == n) ? 1.0 : (i % 2 ? 4.0 : 2.0);
        sr += weight * f * cos(w * s);
        si -= weight * f * sin(w * s);
    }
    *re = sr * h / 3.0;
    *im = si * h / 3.0;
}

static void polynomial_moments(void)
{
    const double T = 2.7, w = 3.1;
    double breaks[2], columns[36], A[18], values[6 * 3], s[3] = {0.0, 1.1, T}, moments[2 * 6 * 2], om[2] = {w, 0.5};
    cb_basis b = {6, 1, 6, breaks, columns};
    check(cb_basis_fill(CB_POLY, T, 6, 0.0, breaks, columns, NULL, 0) == CB_OK, "poly-6 basis");
    check(cb_condition_matrix(&b, w, A, NULL, 0) == CB_OK, "poly-6 condition matrix");
    check(cb_swing_moments_of(&b, 2, om, moments, NULL, 0) == CB_OK, "poly-6 moments at two frequencies");
    for (int j = 0; j < 6; ++j) {
        double re, im, re2, im2;
        simpson_moment(j, w, T, 200000, &re, &im);
        simpson_moment(j, 0.5, T, 200000, &re2, &im2);
        check(fabs(A[j] - re) < 1e-12 && fabs(A[6 + j] - im) < 1e-12, "(s/T)^j e^{-iws} by Simpson's rule");
        check(fabs(moments[2 * (6 + j)] - re2) < 1e-12 && fabs(moments[2 * (6 + j) + 1] - im2) < 1e-12,
              "... at a second frequency");
        check(moments[2 * j] == A[j] && moments[2 * j + 1] == A[6 + j], "the condition matrix's rows are the moments");
        check(close_to(A[12 + j], T / (j + 1), 1e-15), "int_0^T (s/T)^j ds = T / (j + 1) (method.md §4)");
    }
    check(cb_basis_values(&b, 3, s, values, NULL, 0) == CB_OK, "poly values");
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 6; ++j)
            check(close_to(values[6 * i + j], pow(s[i] / T, j), 1e-15), "b_j(s) = (s/T)^j");
    { /* held per cycle (method.md §6): b_j = (s_m / T)^j on cycle m */
        const double h = 0.01, Tc = 0.37;
        double bc[38], cc[4 * 37], Ac[12], expect_v[4] = {0}, expect_re[4] = {0}, expect_im[4] = {0}, vals[4];
        int segments, order;
        check(cb_basis_shape(CB_POLY, Tc, 4, h, &segments, &order, NULL, 0) == CB_OK && segments == 37 && order == 1,
              "poly on a grid: one piece per cycle");
        check(cb_basis_fill(CB_POLY, Tc, 4, h, bc, cc, NULL, 0) == CB_OK, "held poly basis");
        {
            cb_basis held = {4, segments, order, bc, cc};
            double at = 0.1234;
            check(cb_condition_matrix(&held, w, Ac, NULL, 0) == CB_OK, "held poly conditions");
            for (int m = 0; m < 37; ++m)
                for (int j = 0; j < 4; ++j) {
                    double level = pow(m * h / Tc, j);
                    expect_v[j] += level * h;
                    expect_re[j] += level * (sin(w * (m + 1) * h) - sin(w * m * h)) / w;
                    expect_im[j] += level * (cos(w * (m + 1) * h) - cos(w * m * h)) / w;
                }
            for (int j = 0; j < 4; ++j)
                check(close_to(Ac[j], expect_re[j], 1e-13) && close_to(Ac[4 + j], expect_im[j], 1e-13) &&
                          close_to(Ac[8 + j], expect_v[j], 1e-13), "held pieces: the sum of their step moments");
            check(cb_basis_values(&held, 1, &at, vals, NULL, 0) == CB_OK, "held values");
            for (int j = 0; j < 4; ++j)
                check(close_to(vals[j], pow(12 * h / Tc, j), 1e-14), "held at the cycle start");
        }
    }
}

static void snapping(void)
{
    check(cb_snap_to_grid(0.0123, 0.005) == 0.01, "nearest multiple");
    check(cb_snap_to_grid(1e-6, 0.005) == 0.005, "at least one unit");
    check(cb_snap_to_grid(0.0125, 0.005) == 0.01 && cb_snap_to_grid(0.0175, 0.005) == 0.02, "ties to even (Python)");
}

/* the response of the command from the problem's start state at t: cb_response_at_one's fields */
static void response_at(const cb_limit_problem *pr, int segments, int order, const double *breaks,
                        const double *command, double t, double out[7])
{
    double us[65], vs[65], zs[130];
    cb_response r = {segments, order, pr->omega, pr->length, breaks, command, us, vs, zs};
    us[0] = pr->u;
    vs[0] = pr->v;
    zs[0] = pr->z[0];
    zs[1] = pr->z[1];
    cb_response_propagate(&r, NULL, 0);
    cb_response_at_one(&r, t, out);
}

/* every row of the LP at [p, t] against the response it linearises: G [p, t] - h (method.md §5) */
static void rows_against_the_response(int family, int n, double shift)
{
    const double T = 1.9, w = 2.4, L = 9.81 / (2.4 * 2.4), t_peak = 0.7;
    cb_limit_problem pr = {w, L, 0.3, 0.4, {0.05, -0.12}, 1.1, 0.69, 1, 1, 0.9, 0.2};
    double breaks[13], columns[144], command[12], p[12], x[13], pos_t[7], acc_t[5], band_G[2 * 12], band_h[2] = {3.0, 4.0};
    double G[60 * 13], h[60], keys[60], work[3 * 144 + 36];
    int kinds[CB_ROWS_KINDS], starts[CB_ROWS_KINDS + 1], segments, order, count;
    char reason[CB_REASON_SIZE];
    check(cb_basis_shape(family, T, n, 0.0, &segments, &order, NULL, 0) == CB_OK, "shape");
    check(cb_basis_fill(family, T, n, 0.0, breaks, columns, NULL, 0) == CB_OK, "basis for the rows");
    cb_basis b = {n, segments, order, breaks, columns};
    for (int j = 0; j < n; ++j) {
        p[j] = 0.4 * sin(1.0 + 2.3 * j);
        x[j] = p[j];
    }
    x[n] = t_peak;
    for (int i = 0; i < 2 * n; ++i)
        band_G[i] = cos(0.7 * i);
    for (int i = 0; i < 7; ++i)
        pos_t[i] = T * (i + 0.5) / 7.0;
    for (int i = 0; i < 5; ++i)
        acc_t[i] = T * i / 4.0;
    cb_basis_command(&b, p, command, NULL, 0);
    count = cb_limit_rows_layout(&pr, 7, 5, 2, kinds, starts);
    check(count == 10 && starts[count] == 2 * 5 + 6 * 7 + 2 + 1, "every block: peaks, positions, band, speed, rear");
    check(cb_limit_rows(&pr, &b, 7, pos_t, 5, acc_t, 2, band_G, band_h, shift, work, sizeof work / sizeof *work, G, h,
                        keys, reason, sizeof reason) == CB_OK && reason[0] == '\0', "the rows");
    for (int blk = 0; blk < count; ++blk)
        for (int r = starts[blk]; r < starts[blk + 1]; ++r) {
            int i = r - starts[blk];
            double lhs = 0.0, out[7], s, expect, moved;
            for (int j = 0; j <= n; ++j)
                lhs += G[r * (n + 1) + j] * x[j];
            lhs -= h[r];
            s = kinds[blk] == CB_ROWS_PEAK_PLUS || kinds[blk] == CB_ROWS_PEAK_MINUS ? acc_t[i] : pos_t[i % 7];
            /* (u'' at s = T: the last piece's end value, as the basis's; the response is free after T) */
            response_at(&pr, segments, order, breaks, command, s < T ? s : nextafter(T, 0.0), out);
            moved = shift * (t_peak - pr.a_eff) * (s / T) * (s / T);
            switch (kinds[blk]) {
            case CB_ROWS_PEAK_PLUS: expect = out[0] - t_peak; break;
            case CB_ROWS_PEAK_MINUS: expect = -out[0] - t_peak; break;
            case CB_ROWS_PAYLOAD: expect = out[5] - pr.limit - moved; break;
            case CB_ROWS_TROLLEY: expect = out[2] - pr.limit - moved; break;
            case CB_ROWS_SPEED_PLUS: expect = out[1] - pr.v_max; break;
            case CB_ROWS_SPEED_MINUS: expect = -out[1] - pr.v_max; break;
            case CB_ROWS_REAR_PAYLOAD: expect = -out[5] - pr.rear - moved; break;
            case CB_ROWS_REAR_TROLLEY: expect = -out[2] - pr.rear - moved; break;
            case CB_ROWS_BAND:
                expect = -band_h[i];
                for (int j = 0; j < n; ++j)
                    expect += band_G[i * n + j] * p[j];
                break;
            default: expect = -t_peak; break; /* t >= 0 */
            }
            check(fabs(lhs - expect) < 1e-12, "a row is its limit at [p, t] (superposition, method.md §5)");
            check(kinds[blk] == CB_ROWS_BAND ? keys[r] == i : kinds[blk] == CB_ROWS_PEAK_NONNEG ? keys[r] == 0.0 :
                  keys[r] == s / T, "the keys: s/T, or the band's index");
        }
    check(cb_limit_rows(&pr, &b, 7, pos_t, 5, acc_t, 2, band_G, band_h, shift, work, 3, G, h, keys, reason,
                        sizeof reason) == CB_ENOSPACE && strstr(reason, "needs") != NULL,
          "a short workspace is CB_ENOSPACE with the size it needs");
}

static void row_matching(void)
{
    /* blocks: peak+ (keys 0, 0.5, 1), payload (0.25, 0.75), speed+ (empty), peak >= 0 (0) */
    int kinds[4] = {CB_ROWS_PEAK_PLUS, CB_ROWS_PAYLOAD, CB_ROWS_SPEED_PLUS, CB_ROWS_PEAK_NONNEG};
    int starts[5] = {0, 3, 5, 5, 6}, rows[3], found, ok, rk[3];
    double keys[6] = {0.0, 0.5, 1.0, 0.25, 0.75, 0.0}, rkeys[3];
    int want[3] = {CB_ROWS_PEAK_PLUS, CB_ROWS_PEAK_PLUS, CB_ROWS_PEAK_PLUS};
    double at[3] = {0.25, -1.0, 2.0};
    int k2[2] = {CB_ROWS_PEAK_NONNEG, CB_ROWS_PAYLOAD}, k3[1] = {CB_ROWS_SPEED_PLUS}, k4[1] = {CB_ROWS_TROLLEY};
    double a2[2] = {0.0, 0.8}, a3[1] = {0.1};
    int r1[3] = {0, 3, 5}, r2[2] = {2, -1}, r3[1] = {6};
    char reason[CB_REASON_SIZE];
    check(cb_match_rows(4, kinds, starts, keys, 3, want, at, rows, &found, NULL, 0) == CB_OK && found &&
              rows[0] == 0 && rows[1] == 0 && rows[2] == 2, "a tie takes the lower row; beyond the ends, the end rows");
    check(cb_match_rows(4, kinds, starts, keys, 2, k2, a2, rows, &found, NULL, 0) == CB_OK && found &&
              rows[0] == 5 && rows[1] == 4, "rows in other blocks");
    check(cb_match_rows(4, kinds, starts, keys, 1, k3, a3, rows, &found, NULL, 0) == CB_OK && !found,
          "a wanted empty block: not found");
    check(cb_match_rows(4, kinds, starts, keys, 1, k4, a3, rows, &found, NULL, 0) == CB_OK && !found,
          "a kind not among the blocks: not found");
    check(cb_row_keys(4, kinds, starts, keys, 3, r1, rk, rkeys, &ok, NULL, 0) == CB_OK && ok &&
              rk[0] == CB_ROWS_PEAK_PLUS && rk[1] == CB_ROWS_PAYLOAD && rk[2] == CB_ROWS_PEAK_NONNEG &&
              rkeys[1] == 0.25 && rkeys[2] == 0.0, "row keys, past the empty block");
    check(cb_row_keys(4, kinds, starts, keys, 2, r2, rk, rkeys, &ok, NULL, 0) == CB_OK && !ok,
          "a box row (negative): no keys");
    check(cb_row_keys(4, kinds, starts, keys, 1, r3, rk, rkeys, &ok, reason, sizeof reason) == CB_EINVAL &&
              strstr(reason, "row 6") != NULL, "a row beyond the blocks is EINVAL");
}

static void argument_errors(void)
{
    char reason[CB_REASON_SIZE];
    int segments, order;
    double breaks[3] = {0.0, 1.0, 2.0}, columns[2] = {1.0, 1.0}, out[4];
    cb_basis bad = {1, 2, 0, breaks, columns};
    check(cb_basis_shape(7, 1.0, 3, 0.0, &segments, &order, reason, sizeof reason) == CB_EINVAL &&
              strstr(reason, "family code 7") != NULL, "an unknown family");
    check(cb_basis_shape(CB_STEPS, -1.0, 3, 0.0, &segments, &order, reason, sizeof reason) == CB_EINVAL &&
              strstr(reason, "T = -1 s") != NULL, "T < 0");
    check(cb_basis_shape(CB_POLY, 1.0, 65, 0.0, &segments, &order, reason, sizeof reason) == CB_EINVAL, "n = 65");
    check(cb_basis_shape(CB_POLY, 0.001, 4, 0.01, &segments, &order, reason, sizeof reason) == CB_EINVAL &&
              strstr(reason, "0 cycles") != NULL, "T shorter than half a cycle");
    check(cb_basis_values(&bad, 1, breaks, out, reason, sizeof reason) == CB_EINVAL && strstr(reason, "order 0"),
          "order 0");
    bad.order = 1;
    check(cb_basis_values(&bad, 1, breaks, out, reason, sizeof reason) == CB_OK && reason[0] == '\0',
          "ok clears the reason");
    check(cb_condition_matrix(NULL, 1.0, out, reason, sizeof reason) == CB_EINVAL, "a NULL basis");
    check(cb_complex_times_real(-1, 1, 1, out, out, out, reason, sizeof reason) == CB_EINVAL, "a negative size");
}

int main(void)
{
    three_steps_closed_form();
    polynomial_moments();
    snapping();
    rows_against_the_response(CB_STEPS, 5, 0.0);
    rows_against_the_response(CB_STEPS, 12, 1.0 / (2.4 * 2.4));
    rows_against_the_response(CB_POLY, 6, 0.0);
    rows_against_the_response(CB_POLY, 9, 1.0 / (2.4 * 2.4));
    row_matching();
    argument_errors();
    printf("%d checks; %d failures\n", checks, failures);
    return failures != 0;
}
