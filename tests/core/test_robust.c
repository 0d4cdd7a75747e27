/* The C core's robust band (cranebrake/core/cb_robust.c) on its own, against what does not come from the code
   under test: the moments of one step in closed form ((1 - e^{-i w T}) / (i w)), the braking's part of R by a
   fine midpoint rule, the worst ratio from those, the octagon rows' meaning (A p - rhs = Re(D_d R) - margin
   bound cos(pi/8)), full deceleration equal to the one piece -a over [0, t_b], and the argument and workspace
   errors. Prints one summary line; exit status 0 when every check holds. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "cb_robust.h"

#define PI 3.14159265358979323846
#define N 41
#define NC 201

#include "check.h"

static cb_robust_band band_of(double L, double a, double E, double angle, double rate, double tb, int pieces,
                              const double *breaks, const double *levels)
{
    cb_robust_band band;
    memset(&band, 0, sizeof band);
    band.length = L;
    band.gravity = 9.81;
    band.a_max = a;
    band.tolerance = E;
    band.angle = angle;
    band.rate = rate;
    band.braking_time = tb;
    band.allowed = 0.01;
    band.pieces = pieces;
    band.breaks = breaks;
    band.levels = levels;
    return band;
}

/* int_0^tb u_b(t) e^{-i w t} dt by the midpoint rule (u_b piecewise constant: each piece on its own) */
static void braking_integral(const cb_robust_band *band, double w, double out[2])
{
    const int steps = 20000;
    double one_break[2] = {0.0, band->braking_time}, one_level = -band->a_max;
    const double *br = band->pieces ? band->breaks : one_break, *lv = band->pieces ? band->levels : &one_level;
    int pieces = band->pieces ? band->pieces : 1;
    out[0] = out[1] = 0.0;
    for (int j = 0; j < pieces; ++j) {
        double d = (br[j + 1] - br[j]) / steps;
        for (int k = 0; k < steps; ++k) {
            double t = br[j] + (k + 0.5) * d;
            out[0] += lv[j] * cos(w * t) * d;
            out[1] -= lv[j] * sin(w * t) * d;
        }
    }
}

static void test_one_step(double L, double E, double T, double tb, int pieces, const double *breaks,
                          const double *levels)
{
    double br[2] = {0.0, T}, col[1] = {1.0}, c[2 * N], m[2 * N], bound[N], work[2 * NC + 3 * NC], p[1] = {0.7};
    double A[8 * N], rhs[8 * N], ratio, worst = 0.0, cos8 = cos(PI / 8.0);
    cb_basis b = {1, 1, 1, br, col};
    cb_robust_band band = band_of(L, 0.8, E, 0.02, -0.03, tb, pieces, breaks, levels);
    check(cb_robust_terms(&band, &b, N, c, m, bound, NULL, 0) == CB_OK, "terms");
    for (int i = 0; i < N; ++i) {
        double Li = L * (1.0 - E + 2.0 * E * i / (N - 1)), w = sqrt(9.81 / Li), ref[2], mr, mi, er, ei;
        /* (1 - e^{-iwT}) / (iw) = (sin wT - i (1 - cos wT)) / w, times e^{-i w tb} */
        mr = sin(w * T) / w;
        mi = -(1.0 - cos(w * T)) / w;
        er = cos(w * tb);
        ei = -sin(w * tb);
        check(fabs(m[2 * i] - (mr * er - mi * ei)) <= 1e-13 && fabs(m[2 * i + 1] - (mr * ei + mi * er)) <= 1e-13,
              "one step's moment in closed form");
        braking_integral(&band, w, ref);
        check(fabs(c[2 * i] - (Li * band.rate + ref[0])) <= 1e-8 &&
                  fabs(c[2 * i + 1] - (Li * w * band.angle + ref[1])) <= 1e-8, "the braking's part of R");
        check(fabs(bound[i] - band.allowed * Li * w) <= 1e-15 * bound[i], "the bound");
    }
    check(cb_robust_rows(&band, &b, 0.98, work, sizeof work / sizeof *work, A, rhs, NULL, 0) == CB_OK, "rows");
    for (int i = 0; i < N; ++i) {
        double Rr = c[2 * i] + m[2 * i] * p[0], Ri = c[2 * i + 1] + m[2 * i + 1] * p[0];
        for (int d = 0; d < 8; ++d) {
            double dr = cos(PI / 4 * d), di = -sin(PI / 4 * d);
            double lhs = A[8 * i + d] * p[0] - rhs[8 * i + d];
            double want = (dr * Rr - di * Ri) - 0.98 * bound[i] * cos8;
            check(fabs(lhs - want) <= 1e-12 * (1.0 + fabs(want)), "a row is Re(D_d R) against the octagon");
        }
    }
    check(cb_robust_worst_ratio(&band, &b, p, work, sizeof work / sizeof *work, &ratio, NULL, 0) == CB_OK,
          "worst ratio");
    for (int i = 0; i < NC; ++i) {
        double Li = L * (1.0 - E + 2.0 * E * i / (NC - 1)), w = sqrt(9.81 / Li), ref[2];
        double mr = sin(w * T) / w, mi = -(1.0 - cos(w * T)) / w, er = cos(w * tb), ei = -sin(w * tb);
        braking_integral(&band, w, ref);
        ref[0] += Li * band.rate + p[0] * (mr * er - mi * ei);
        ref[1] += Li * w * band.angle + p[0] * (mr * ei + mi * er);
        worst = fmax(worst, hypot(ref[0], ref[1]) / (band.allowed * Li * w));
    }
    check(fabs(ratio - worst) <= 1e-7 * worst, "the worst ratio over the check's lengths");
}

static void test_full_deceleration_is_one_piece(void)
{
    double br[2] = {0.0, 1.3}, lv[1] = {-0.8}, sb[3] = {0.0, 1.0, 2.0}, col[6] = {1.0, 0.0, 0.0, 1.0, 0.5, 0.5};
    double c1[2 * N], b1[N], c2[2 * N], b2[N], m1b[6 * N], m2b[6 * N];
    cb_basis b = {3, 2, 1, sb, col};
    cb_robust_band full = band_of(2.5, 0.8, 0.2, 0.01, 0.02, 1.3, 0, NULL, NULL);
    cb_robust_band piece = band_of(2.5, 0.8, 0.2, 0.01, 0.02, 1.3, 1, br, lv);
    check(cb_robust_terms(&full, &b, N, c1, m1b, b1, NULL, 0) == CB_OK, "full");
    check(cb_robust_terms(&piece, &b, N, c2, m2b, b2, NULL, 0) == CB_OK, "piece");
    for (int i = 0; i < 2 * N; ++i)
        check(fabs(c1[i] - c2[i]) <= 1e-15 * (1.0 + fabs(c1[i])), "full deceleration = one piece of -a");
    for (int i = 0; i < 6 * N; ++i)
        check(m1b[i] == m2b[i], "the moments do not depend on the braking's form");
}

static void test_errors(void)
{
    double br[2] = {0.0, 1.0}, col[1] = {1.0}, c[4], m[4], bd[2], work[2 * N + 3 * N], A[8 * N], rhs[8 * N], r;
    double p[1] = {1.0};
    char reason[CB_REASON_SIZE];
    cb_basis b = {1, 1, 1, br, col}, bad = {0, 1, 1, br, col};
    cb_robust_band band = band_of(1.0, 0.8, 0.1, 0.0, 0.0, 1.0, 0, NULL, NULL);
    cb_robust_band no_pieces = band_of(1.0, 0.8, 0.1, 0.0, 0.0, 1.0, 2, NULL, NULL);
    cb_robust_band no_length = band_of(0.0, 0.8, 0.1, 0.0, 0.0, 1.0, 0, NULL, NULL);
    check(cb_robust_terms(NULL, &b, 2, c, m, bd, reason, sizeof reason) == CB_EINVAL && reason[0], "NULL band");
    check(cb_robust_terms(&no_pieces, &b, 2, c, m, bd, reason, sizeof reason) == CB_EINVAL, "pieces NULL");
    check(cb_robust_terms(&no_length, &b, 2, c, m, bd, reason, sizeof reason) == CB_EINVAL, "L = 0");
    check(cb_robust_terms(&band, &bad, 2, c, m, bd, reason, sizeof reason) == CB_EINVAL, "a bad basis");
    check(cb_robust_terms(&band, &b, 1, c, m, bd, reason, sizeof reason) == CB_EINVAL &&
              strstr(reason, "n < 2") != NULL, "n < 2");
    check(cb_robust_terms(&band, &b, 2, c, m, bd, reason, sizeof reason) == CB_OK, "n = 2");
    check(cb_robust_rows(&band, &b, 0.98, work, sizeof work / sizeof *work - 1, A, rhs, reason, sizeof reason) ==
              CB_ENOSPACE && reason[0], "rows: small workspace");
    check(cb_robust_rows(&band, &b, 0.98, work, sizeof work / sizeof *work, A, rhs, reason, sizeof reason) ==
              CB_OK && reason[0] == '\0', "rows: the workspace of cb_robust_work_size");
    check(cb_robust_rows(&band, &b, NAN, work, sizeof work / sizeof *work, A, rhs, reason, sizeof reason) ==
              CB_EINVAL, "rows: margin NaN");
    check(cb_robust_rows(&band, &b, 0.98, work, sizeof work / sizeof *work, NULL, rhs, reason, sizeof reason) ==
              CB_EINVAL, "rows: A NULL");
    check(cb_robust_worst_ratio(&band, &b, p, work, sizeof work / sizeof *work, &r, reason, sizeof reason) ==
              CB_ENOSPACE, "ratio: the LP's workspace is too small for the check's lengths");
    check(cb_robust_worst_ratio(&band, &b, NULL, work, sizeof work / sizeof *work, &r, reason, sizeof reason) ==
              CB_EINVAL, "ratio: p NULL");
    check(cb_robust_work_size(-1, 3) == 0 && cb_robust_work_size(N, 1) == sizeof work / sizeof *work,
          "work sizes");
}

int main(void)
{
    double br[4] = {0.0, 0.4, 0.9, 1.5}, lv[3] = {-0.8, -0.2, -0.6};
    test_one_step(2.5, 0.1, 2.0, 1.3, 0, NULL, NULL);
    test_one_step(0.3, 0.49, 0.7, 0.4, 0, NULL, NULL);
    test_one_step(12.0, 0.0, 5.0, 2.5, 0, NULL, NULL);
    test_one_step(2.5, 0.2, 3.0, 1.5, 3, br, lv);
    test_full_deceleration_is_one_piece();
    test_errors();
    printf("%d checks; %d failures\n", checks, failures);
    return failures != 0;
}
