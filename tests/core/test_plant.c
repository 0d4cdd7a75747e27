/* The C core's crane plant (cranebrake/core/cb_plant.c) and matrix exponential (cb_linalg.c's cb_expm) on
   their own, against closed forms that do not come from the code under test (docs/method.md §1's plant):
   the trolley's kinematics, the linear pendulum's response to a constant acceleration and its free,
   damped swing, the nonlinear pendulum's large-amplitude period (the complete elliptic integral by the
   arithmetic-geometric mean) and its energy, exp of diagonal and rotation generators in every Pade band
   and beyond (scaling and squaring), the argument checks and the failures that leave the plant unchanged.
   Prints one summary line; exit status 0 when every check holds. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "cb_linalg.h"
#include "cb_plant.h"

#define PI 3.14159265358979323846

#include "check.h"

static int close_to(double a, double b, double tol)
{
    return fabs(a - b) <= tol * (1.0 + fabs(b));
}

static int relative(double a, double b, double tol)
{
    return fabs(a - b) <= tol * fabs(b);
}

static cb_plant make(double L, double g, double c, int nonlinear, double x0, double v0, double th0, double om0)
{
    cb_plant p;
    char reason[CB_REASON_SIZE];
    memset(&p, 0, sizeof p);
    check(cb_plant_init(&p, L, g, c, nonlinear, x0, v0, th0, om0, reason, sizeof reason) == CB_OK, "init");
    check(reason[0] == '\0', "init: empty reason on success");
    return p;
}

/* every bad parameter refused with its name and value in the reason, the plant left as it was */
static void init_checks(void)
{
    struct {
        double L, g, c, x0, v0, th0, om0;
        const char *word;
    } bad[] = {
        {-1.0, 9.81, 0.0, 0.0, 0.0, 0.0, 0.0, "length = -1 is out of [0.001, 1000] (m)"},
        {0.0, 9.81, 0.0, 0.0, 0.0, 0.0, 0.0, "length = 0"},
        {1000.5, 9.81, 0.0, 0.0, 0.0, 0.0, 0.0, "length = 1000.5"},
        {NAN, 9.81, 0.0, 0.0, 0.0, 0.0, 0.0, "length = nan is not finite"},
        {0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, "gravity = 0"},
        {0.5, INFINITY, 0.0, 0.0, 0.0, 0.0, 0.0, "gravity = inf"},
        {0.5, 9.81, -0.1, 0.0, 0.0, 0.0, 0.0, "damping = -0.1 is out of [0, inf)"},
        {0.5, 9.81, INFINITY, 0.0, 0.0, 0.0, 0.0, "damping = inf"},
        {0.5, 9.81, 0.0, NAN, 0.0, 0.0, 0.0, "x0 = nan"},
        {0.5, 9.81, 0.0, 0.0, -INFINITY, 0.0, 0.0, "v0 = -inf"},
        {0.5, 9.81, 0.0, 0.0, 0.0, 1.5708, 0.0, "theta0 = 1.5708 is out of [-pi/2, pi/2]"},
        {0.5, 9.81, 0.0, 0.0, 0.0, -INFINITY, 0.0, "theta0 = -inf"},
        {0.5, 9.81, 0.0, 0.0, 0.0, 0.0, NAN, "dtheta0 = nan"},
        {0.1 + 0.2, 9.81, 0.0, 0.0, 0.0, 2.0, 0.0, "theta0 = 2 "},
        {0.5, 1000.0000000000001, 0.0, 0.0, 0.0, 0.0, 0.0, "gravity = 1000.0000000000001 is out of"},
    };
    cb_plant p = make(0.5, 9.81, 0.0, 0, 1.0, 2.0, 0.1, 0.2), before;
    char reason[CB_REASON_SIZE];
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
        before = p;
        cb_status s = cb_plant_init(&p, bad[i].L, bad[i].g, bad[i].c, 0, bad[i].x0, bad[i].v0, bad[i].th0, bad[i].om0,
                                    reason, sizeof reason);
        check(s == CB_EINVAL, bad[i].word);
        check(strstr(reason, bad[i].word) != NULL, reason);
        check(memcmp(&p, &before, sizeof p) == 0, "a refused init leaves the plant");
    }
    check(cb_plant_init(&p, 1e-3, 1e3, 0.0, 0, 0.0, 0.0, -PI / 2, 0.0, reason, sizeof reason) == CB_OK,
          "the ends of the ranges are valid");
    check(cb_plant_init(&p, 1e3, 1e-3, 0.0, 0, 0.0, 0.0, PI / 2, 0.0, NULL, 0) == CB_OK, "a NULL reason");
    check(cb_plant_init(NULL, 0.5, 9.81, 0.0, 0, 0.0, 0.0, 0.0, 0.0, reason, sizeof reason) == CB_EINVAL, "NULL");
    p = make(0.5, 9.81, 0.0, 7, 0.0, 0.0, 0.0, 0.0);
    check(p.nonlinear == 1 && p.time == 0.0 && p.rows_h == 0.0, "nonlinear: any nonzero is 1; time 0, no rows");
}

/* bad steps refused (the value in the reason), the state kept; a failed integration or overflow too */
static void advance_checks(void)
{
    char reason[CB_REASON_SIZE];
    for (int nl = 0; nl < 2; ++nl) {
        cb_plant p = make(0.5, 9.81, 0.1, nl, 1.0, 0.3, 0.2, -0.1), before;
        check(cb_plant_advance(&p, 0.4, 0.01, reason, sizeof reason) == CB_OK && reason[0] == '\0', "a step");
        struct {
            double a, h;
            const char *word;
        } bad[] = {{NAN, 0.01, "a_trolley = nan"}, {INFINITY, 0.01, "a_trolley = inf"},
                   {0.0, 0.0, "h = 0 must be > 0"}, {0.0, -1e-3, "h = -0.001"},
                   {0.0, INFINITY, "h = inf"}, {0.0, NAN, "h = nan"}};
        for (size_t i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
            before = p;
            check(cb_plant_advance(&p, bad[i].a, bad[i].h, reason, sizeof reason) == CB_EINVAL, bad[i].word);
            check(strstr(reason, bad[i].word) != NULL, reason);
            check(memcmp(&p, &before, sizeof p) == 0, "a refused step leaves the plant");
        }
        before = p; /* overflow: a h^2 / 2 = inf */
        check(cb_plant_advance(&p, 1e300, 1e10, reason, sizeof reason) == CB_EFAIL, "overflow: CB_EFAIL");
        check(strstr(reason, nl ? "DOP853" : "non-finite") != NULL, reason); /* (DOP853: its error norm) */
        check(memcmp(&p, &before, sizeof p) == 0, "an overflowing step leaves the plant (and its rows)");
    }
    cb_plant p = make(1e-3, 1e3, 0.0, 1, 0.0, 0.0, 1.0, 0.0), before = p;
    check(cb_plant_advance(&p, 0.0, 1e5, reason, sizeof reason) == CB_EFAIL, "too many DOP853 steps: CB_EFAIL");
    check(strstr(reason, "DOP853 took more than 100000 steps") != NULL, reason);
    check(memcmp(&p, &before, sizeof p) == 0, "a failed integration leaves the plant");
    check(cb_plant_advance(NULL, 0.0, 1e-3, reason, sizeof reason) == CB_EINVAL, "NULL plant");
}

/* x = x0 + v0 t + a t^2 / 2, v = v0 + a t: the trolley is exact, whatever the pendulum does; and the
   outputs kept in the struct are cb_plant_outputs' */
static void trolley_kinematics(void)
{
    const double steps[] = {1e-4, 1e-3, 0.0137, 0.1, 0.5, 3.0, 40.0};
    for (int nl = 0; nl < 2; ++nl)
        for (size_t i = 0; i < sizeof steps / sizeof steps[0]; ++i) {
            double h = steps[i], a = -0.7, x0 = 2.5, v0 = 0.9, out[CB_PLANT_OUTPUTS];
            if (nl && h > 3.0)
                continue;
            cb_plant p = make(nl ? 1.3 : 0.02, 9.81, 0.3, nl, x0, v0, 0.0, 0.0);
            double x = x0, v = v0;
            for (int k = 0; k < 5; ++k) {
                check(cb_plant_advance(&p, a, h, NULL, 0) == CB_OK, "kinematics step");
                x = x + v * h + 0.5 * a * h * h;
                v = v + a * h;
            }
            check(relative(p.x, x, 2e-15), "trolley x = x0 + v0 t + a t^2/2");
            check(relative(p.v, v, 2e-15), "trolley v = v0 + a t");
            check(relative(p.time, 5 * h, 1e-15), "time");
            cb_plant_outputs(&p, out);
            check(memcmp(out, p.outputs, sizeof out) == 0, "the kept outputs are cb_plant_outputs'");
            check(out[0] == p.x && out[1] == p.v && out[2] == p.theta && out[3] == p.dtheta, "outputs 0..3");
            if (nl)
                check(out[4] == p.x - p.length * sin(p.theta) &&
                          out[5] == p.v - p.length * p.dtheta * cos(p.theta), "nonlinear payload");
            else
                check(out[4] == p.x - p.length * p.theta && out[5] == p.v - p.length * p.dtheta, "linear payload");
        }
}

/* the linear undamped pendulum under a constant a from rest: theta = (a/g)(1 - cos w t) (method.md §2's
   braking stage with the sign of a), theta' = (a/g) w sin w t; over steps whose ||M h||_1 spans every Pade
   band and the scaled range */
static void linear_constant_acceleration(void)
{
    const double steps[] = {1e-4, 2e-3, 0.01, 0.05, 0.2, 1.0, 7.5};
    const double L = 0.8, g = 9.81, a = 0.45, w = sqrt(g / L);
    for (size_t i = 0; i < sizeof steps / sizeof steps[0]; ++i) {
        double h = steps[i];
        cb_plant p = make(L, g, 0.0, 0, 0.0, 0.0, 0.0, 0.0);
        int n = h < 0.01 ? 400 : 40;
        double worst = 0.0;
        for (int k = 1; k <= n; ++k) {
            check(cb_plant_advance(&p, a, h, NULL, 0) == CB_OK, "step");
            double t = k * h, th = a / g * (1.0 - cos(w * t)), om = a / g * w * sin(w * t);
            worst = fmax(worst, fmax(fabs(p.theta - th), fabs(p.dtheta - om) / w) / (a / g));
        }
        check(worst < 1e-12 * (1.0 + n * h * w / 100.0), "linear theta = (a/g)(1 - cos wt)");
        check(p.rows_h == h, "the rows are kept for h");
    }
}

/* the free linear pendulum: theta0 cos(w t) (the small-angle period 2 pi / w), and underdamped
   e^{-ct/2} (theta0 cos(wd t) + theta0 c / (2 wd) sin(wd t)), wd = sqrt(w^2 - c^2/4) */
static void linear_free_swing(void)
{
    const double L = 2.0, g = 9.81, w = sqrt(g / L), period = 2.0 * PI / w, th0 = 0.05;
    cb_plant p = make(L, g, 0.0, 0, 0.0, 0.0, th0, 0.0);
    for (int k = 0; k < 100; ++k)
        check(cb_plant_advance(&p, 0.0, period / 100.0, NULL, 0) == CB_OK, "free step");
    check(close_to(p.theta, th0, 1e-12) && fabs(p.dtheta) < 1e-12, "one small-angle period 2 pi sqrt(L/g)");
    for (int k = 0; k < 50; ++k)
        check(cb_plant_advance(&p, 0.0, period / 100.0, NULL, 0) == CB_OK, "free step");
    check(close_to(p.theta, -th0, 1e-12), "half a period: -theta0");
    const double c = 0.4, wd = sqrt(w * w - c * c / 4.0), h = 0.037;
    p = make(L, g, c, 0, 0.0, 0.0, th0, 0.0);
    double worst = 0.0;
    for (int k = 1; k <= 300; ++k) {
        check(cb_plant_advance(&p, 0.0, h, NULL, 0) == CB_OK, "damped step");
        double t = k * h, th = exp(-c * t / 2.0) * th0 * (cos(wd * t) + c / (2.0 * wd) * sin(wd * t));
        worst = fmax(worst, fabs(p.theta - th));
    }
    check(worst < 1e-14, "damped theta (underdamped closed form)");
    check(p.x == 0.0 && p.v == 0.0, "the free swing does not move the trolley");
}

static double agm(double a, double b)
{
    for (int i = 0; i < 60 && a != b; ++i) {
        double m = 0.5 * (a + b);
        b = sqrt(a * b);
        a = m;
    }
    return a;
}

/* the nonlinear pendulum from theta0 at rest: period 4 K(k) / w, k = sin(theta0/2), K = pi / (2 agm(1,
   sqrt(1 - k^2))); the energy theta'^2/2 - w^2 cos theta kept */
static void nonlinear_period_and_energy(void)
{
    const double L = 1.5, g = 9.81, w = sqrt(g / L), amplitudes[] = {1e-3, 0.3, 1.2, 1.5};
    for (size_t i = 0; i < sizeof amplitudes / sizeof amplitudes[0]; ++i) {
        double th0 = amplitudes[i], k = sin(th0 / 2.0), period = 4.0 * (PI / (2.0 * agm(1.0, sqrt(1.0 - k * k)))) / w;
        cb_plant p = make(L, g, 0.0, 1, 0.0, 0.0, th0, 0.0);
        double energy = -w * w * cos(th0), drift = 0.0;
        for (int n = 0; n < 40; ++n) {
            check(cb_plant_advance(&p, 0.0, period / 40.0, NULL, 0) == CB_OK, "nonlinear step");
            drift = fmax(drift, fabs(0.5 * p.dtheta * p.dtheta - w * w * cos(p.theta) - energy));
            if (n == 19)
                check(close_to(p.theta, -th0, 1e-10), "nonlinear half period: -theta0");
        }
        check(close_to(p.theta, th0, 1e-10) && fabs(p.dtheta) < 1e-10 * w, "nonlinear period 4 K(k) / w");
        check(drift < 1e-10 * w * w, "nonlinear energy kept");
    }
    /* small angles: the nonlinear plant follows the linear one to O(theta^3) */
    cb_plant lin = make(0.7, 9.81, 0.2, 0, 0.0, 0.1, 0.0, 0.0), non = make(0.7, 9.81, 0.2, 1, 0.0, 0.1, 0.0, 0.0);
    for (int n = 0; n < 200; ++n) {
        double a = n < 100 ? 1e-3 : -2e-3;
        check(cb_plant_advance(&lin, a, 0.01, NULL, 0) == CB_OK && cb_plant_advance(&non, a, 0.01, NULL, 0) == CB_OK,
              "paired steps");
    }
    check(fabs(lin.theta - non.theta) < 1e-9 && fabs(lin.theta) > 1e-5, "nonlinear -> linear at small angles");
    check(relative(non.x, lin.x, 1e-14), "the same trolley");
}

/* exp(diag(d)) = diag(e^d) (within 4 eps (1 + |d|): r_m of a negative d cancels, e.g. 1.3e-14 at
   d = -5.37, Higham 2005 section 3, a bound in the backward sense) and exp([[0, t], [-t, 0]]) = [[cos t, sin t], [-sin t, cos t]] in every band */
static void expm_checks(void)
{
    const double norms[] = {0.0, 1e-3, 0.1, 0.5, 1.5, 3.0, 5.0, 5.3719, 8.0, 40.0, 300.0};
    double a[9], out[9], work[CB_EXPM_WORK(3)];
    char reason[CB_REASON_SIZE];
    for (size_t i = 0; i < sizeof norms / sizeof norms[0]; ++i) {
        double t = norms[i];
        double d[3] = {-t, 0.5 * t, 0.25 * t};
        memset(a, 0, sizeof a);
        for (int j = 0; j < 3; ++j)
            a[4 * j] = d[j];
        check(cb_expm(a, 3, work, CB_EXPM_WORK(3), out, reason, sizeof reason) == CB_OK, "expm diag");
        int ok = 1;
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c)
                ok = ok && (r == c ? relative(out[4 * r], exp(d[r]), 4e-15 * (1.0 + t)) : out[3 * r + c] == 0.0);
        check(ok, "exp(diag(d)) = diag(e^d)");
        double rot[4] = {0.0, t, -t, 0.0}, e[4];
        check(cb_expm(rot, 2, work, CB_EXPM_WORK(2), e, reason, sizeof reason) == CB_OK, "expm rotation");
        double tol = 4e-16 * (2.0 + t);
        check(fabs(e[0] - cos(t)) < tol && fabs(e[1] - sin(t)) < tol && fabs(e[2] + sin(t)) < tol &&
                  fabs(e[3] - cos(t)) < tol, "exp of a rotation generator");
    }
    { /* the stiff pendulum block [[0, h], [-w^2 h, 0]] (norm w^2 h: balanced to w h): cos, sin / w */
        const double w = 40.0, steps[] = {0.05, 1.0, 10.0};
        for (int i = 0; i < 3; ++i) {
            double h = steps[i], m2[4] = {0.0, h, -w * w * h, 0.0}, e[4], x = w * h;
            check(cb_expm(m2, 2, work, CB_EXPM_WORK(2), e, reason, sizeof reason) == CB_OK, "expm stiff block");
            check(fabs(e[0] - cos(x)) < 1e-13 && fabs(e[1] - sin(x) / w) < 1e-13 / w &&
                      fabs(e[2] + w * sin(x)) < 1e-13 * w && fabs(e[3] - cos(x)) < 1e-13,
                  "exp of a badly scaled rotation (balancing)");
        }
    }
    double one = 2.0, e1;
    check(cb_expm(&one, 1, work, CB_EXPM_WORK(1), &e1, NULL, 0) == CB_OK && relative(e1, exp(2.0), 1e-15), "1 x 1");
    a[0] = NAN;
    check(cb_expm(a, 3, work, CB_EXPM_WORK(3), out, reason, sizeof reason) == CB_EINVAL, "NaN refused");
    check(strstr(reason, "not finite") != NULL, reason);
    check(cb_expm(a, 3, work, CB_EXPM_WORK(3) - 1, out, reason, sizeof reason) == CB_ENOSPACE, "small workspace");
    check(cb_expm(a, 0, work, CB_EXPM_WORK(3), out, reason, sizeof reason) == CB_EINVAL, "n = 0");
    double big[4] = {1e300, 1e300, 1e300, 1e300};
    check(cb_expm(big, 2, work, CB_EXPM_WORK(2), out, reason, sizeof reason) == CB_EFAIL, "overflow");
    double singular[4] = {1.0, 2.0, 2.0, 4.0}, rhs[2] = {1.0, 1.0};
    check(cb_lu_solve(singular, 2, rhs, 1) == 0, "a singular matrix");
    double m[9] = {0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 3.0, 0.0, 1.0}, b[3] = {7.0, 3.0, 6.0}; /* x = (1, 2, 3) */
    check(cb_lu_solve(m, 3, b, 1) == 1, "lu solve");
    check(close_to(b[0], 1.0, 1e-15) && close_to(b[1], 2.0, 1e-15) && close_to(b[2], 3.0, 1e-15), "lu solution");
}

int main(void)
{
    init_checks();
    advance_checks();
    trolley_kinematics();
    linear_constant_acceleration();
    linear_free_swing();
    nonlinear_period_and_energy();
    expm_checks();
    printf("%d checks; %d failures\n", checks, failures);
    return failures != 0;
}
