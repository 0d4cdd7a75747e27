/* The crane plant of cb_plant.h (docs/method.md §1: the trolley driven by its acceleration, the pendulum
   payload, linear or nonlinear), stepped by the exact zero-order-hold exponential (linear) or by DOP853
   (nonlinear), as cranebrake/plant.py's former pure-Python model did (tests/oracle/plant.py). */
#include "cb_plant.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "cb_linalg.h"

#define PI 3.14159265358979323846
#define RTOL 1e-12
#define ATOL 1e-14
#define MAX_ATTEMPTS 100000 /* DOP853 steps (accepted or rejected) in one cb_plant_advance */

/* value as the shortest of %.15g / %.17g that reads back as the same double */
static void format_value(char *text, size_t size, double value)
{
    snprintf(text, size, "%.15g", value);
    if (isfinite(value) && strtod(text, NULL) != value)
        snprintf(text, size, "%.17g", value);
}

/* The schema's check of one quantity (cranebrake/schema.py, its range closed at both ends): 0 and the
   reason naming the value when value is not finite or outside [low, high]. */
static int in_range(const char *name, double value, double low, double high, const char *range,
                    const char *unit, char *reason, size_t reason_size)
{
    char text[CB_REASON_SIZE], number[32];
    if (isfinite(value) && value >= low && value <= high)
        return 1;
    format_value(number, sizeof number, value);
    if (!isfinite(value))
        snprintf(text, sizeof text, "%s = %s is not finite (%s)", name, number, unit);
    else
        snprintf(text, sizeof text, "%s = %s is out of %s (%s)", name, number, range, unit);
    cb_set_reason(reason, reason_size, text);
    return 0;
}

/* cb_plant.h; the ranges of cranebrake/schema.py's length, gravity, damping, x0, v0, theta0, dtheta0. */
cb_status cb_plant_init(cb_plant *p, double length, double gravity, double damping, int nonlinear, double x0,
                        double v0, double theta0, double dtheta0, char *reason, size_t reason_size)
{
    if (p == NULL) {
        cb_set_reason(reason, reason_size, "the plant is NULL");
        return CB_EINVAL;
    }
    if (!in_range("length", length, 1e-3, 1e3, "[0.001, 1000]", "m", reason, reason_size) ||
        !in_range("gravity", gravity, 1e-3, 1e3, "[0.001, 1000]", "m/s^2", reason, reason_size) ||
        !in_range("damping", damping, 0.0, HUGE_VAL, "[0, inf)", "1/s", reason, reason_size) ||
        !in_range("x0", x0, -HUGE_VAL, HUGE_VAL, "", "m", reason, reason_size) ||
        !in_range("v0", v0, -HUGE_VAL, HUGE_VAL, "", "m/s", reason, reason_size) ||
        !in_range("theta0", theta0, -PI / 2, PI / 2, "[-pi/2, pi/2]", "rad", reason, reason_size) ||
        !in_range("dtheta0", dtheta0, -HUGE_VAL, HUGE_VAL, "", "rad/s", reason, reason_size))
        return CB_EINVAL;
    p->length = length;
    p->gravity = gravity;
    p->damping = damping;
    p->nonlinear = nonlinear != 0;
    p->x = x0;
    p->v = v0;
    p->theta = theta0;
    p->dtheta = dtheta0;
    p->time = 0.0;
    p->rows_h = 0.0;
    for (int i = 0; i < 20; ++i)
        p->rows[i] = 0.0;
    cb_plant_outputs(p, p->outputs);
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

/* Rows 0..3 of expm(M h), M the augmented matrix of z = [x, v, theta, theta', a] (z' = M z, a' = 0: the
   zero-order hold; docs/method.md §1's linear model with damping), M h formed entry by entry as plant.py's
   linear_system_matrix(L, g, c) * h. */
static cb_status linear_rows(const cb_plant *p, double h, double rows[20], char *reason, size_t reason_size)
{
    double mh[25] = {0.0}, phi[25], work[CB_EXPM_WORK(5)];
    mh[0 * 5 + 1] = 1.0 * h;
    mh[1 * 5 + 4] = 1.0 * h;
    mh[2 * 5 + 3] = 1.0 * h;
    mh[3 * 5 + 2] = (-p->gravity / p->length) * h;
    mh[3 * 5 + 3] = (-p->damping) * h;
    mh[3 * 5 + 4] = (1.0 / p->length) * h;
    cb_status status = cb_expm(mh, 5, work, CB_EXPM_WORK(5), phi, reason, reason_size);
    if (status != CB_OK)
        return status;
    for (int i = 0; i < 20; ++i)
        rows[i] = phi[i];
    return CB_OK;
}

/* The coefficients of DOP853 (Hairer, Norsett & Wanner, Solving Ordinary Differential Equations I, 2nd ed.,
   section II.10, and Hairer's dop853.f): the stages' a_ij (row s: stage s, s = 1..11), the 8th-order weights
   b_j, the 5th-order error weights e5_j and the 3rd-order ones b_j - bhh_j (bhh at stages 0, 8, 11). */
static const double DOP_A[12][12] = {
    {0.0},
    {5.26001519587677318785587544488e-2},
    {1.97250569845378994544595329183e-2, 5.91751709536136983633785987549e-2},
    {2.95875854768068491816892993775e-2, 0.0, 8.87627564304205475450678981324e-2},
    {2.41365134159266685502369798665e-1, 0.0, -8.84549479328286085344864962717e-1,
     9.24834003261792003115737966543e-1},
    {3.7037037037037037037037037037e-2, 0.0, 0.0, 1.70828608729473871279604482173e-1,
     1.25467687566822425016691814123e-1},
    {3.7109375e-2, 0.0, 0.0, 1.70252211019544039314978060272e-1, 6.02165389804559606850219397283e-2,
     -1.7578125e-2},
    {3.70920001185047927108779319836e-2, 0.0, 0.0, 1.70383925712239993810214054705e-1,
     1.07262030446373284651809199168e-1, -1.53194377486244017527936158236e-2,
     8.27378916381402288758473766002e-3},
    {6.24110958716075717114429577812e-1, 0.0, 0.0, -3.36089262944694129406857109825,
     -8.68219346841726006818189891453e-1, 2.75920996994467083049415600797e1, 2.01540675504778934086186788979e1,
     -4.34898841810699588477366255144e1},
    {4.77662536438264365890433908527e-1, 0.0, 0.0, -2.48811461997166764192642586468,
     -5.90290826836842996371446475743e-1, 2.12300514481811942347288949897e1, 1.52792336328824235832596922938e1,
     -3.32882109689848629194453265587e1, -2.03312017085086261358222928593e-2},
    {-9.3714243008598732571704021658e-1, 0.0, 0.0, 5.18637242884406370830023853209,
     1.09143734899672957818500254654, -8.14978701074692612513997267357, -1.85200656599969598641566180701e1,
     2.27394870993505042818970056734e1, 2.49360555267965238987089396762, -3.0467644718982195003823669022},
    {2.27331014751653820792359768449, 0.0, 0.0, -1.05344954667372501984066689879e1,
     -2.00087205822486249909675718444, -1.79589318631187989172765950534e1, 2.79488845294199600508499808837e1,
     -2.85899827713502369474065508674, -8.87285693353062954433549289258, 1.23605671757943030647266201528e1,
     6.43392746015763530355970484046e-1},
};
static const double DOP_B[12] = {
    5.42937341165687622380535766363e-2, 0.0, 0.0, 0.0, 0.0, 4.45031289275240888144113950566,
    1.89151789931450038304281599044, -5.8012039600105847814672114227, 3.1116436695781989440891606237e-1,
    -1.52160949662516078556178806805e-1, 2.01365400804030348374776537501e-1, 4.47106157277725905176885569043e-2};
static const double DOP_E5[12] = {
    0.1312004499419488073250102996e-1, 0.0, 0.0, 0.0, 0.0, -0.1225156446376204440720569753e+1,
    -0.4957589496572501915214079952, 0.1664377182454986536961530415e+1, -0.3503288487499736816886487290,
    0.3341791187130174790297318841, 0.8192320648511571246570742613e-1, -0.2235530786388629525884427845e-1};
static const double DOP_BHH0 = 0.244094488188976377952755905512, DOP_BHH8 = 0.733846688281611857341361741547,
                    DOP_BHH11 = 0.220588235294117647058823529412e-1;

typedef struct {
    double g_l, c, a, a_l; /* g/L (1/s^2), damping (1/s), a (m/s^2), a/L (1/s^2) */
} nonlinear_rhs;

/* docs/method.md §1's nonlinear pendulum with damping, y = [x, v, theta, theta'], in plant.py's order of
   operations: theta'' = -(g/L) sin theta - c theta' + (a/L) cos theta. */
static void rhs(const nonlinear_rhs *r, const double y[4], double f[4])
{
    f[0] = y[1];
    f[1] = r->a;
    f[2] = y[3];
    f[3] = -r->g_l * sin(y[2]) - r->c * y[3] + r->a_l * cos(y[2]);
}

/* the RMS norm of x / scale over the 4 components (scipy's common.norm: the 2-norm over sqrt(4)) */
static double rms_scaled(const double x[4], const double scale[4])
{
    double s = 0.0;
    for (int i = 0; i < 4; ++i) {
        double q = x[i] / scale[i];
        s += q * q;
    }
    return sqrt(s) / 2.0;
}

/* The initial step of Hairer, Norsett & Wanner (II.4, "starting step size"), as scipy's
   select_initial_step computes it for the error estimator's order 7 and the interval [0, h]. */
static double initial_step(const nonlinear_rhs *r, const double y0[4], const double f0[4], double h)
{
    double scale[4], y1[4], f1[4], df[4], h0, h1;
    for (int i = 0; i < 4; ++i)
        scale[i] = ATOL + fabs(y0[i]) * RTOL;
    double d0 = rms_scaled(y0, scale), d1 = rms_scaled(f0, scale);
    h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    h0 = h < h0 ? h : h0;
    for (int i = 0; i < 4; ++i)
        y1[i] = y0[i] + h0 * f0[i];
    rhs(r, y1, f1);
    for (int i = 0; i < 4; ++i)
        df[i] = f1[i] - f0[i];
    double d2 = rms_scaled(df, scale) / h0;
    if (d1 <= 1e-15 && d2 <= 1e-15)
        h1 = 1e-6 > h0 * 1e-3 ? 1e-6 : h0 * 1e-3;
    else
        h1 = pow(0.01 / (d2 > d1 ? d2 : d1), 1.0 / 8.0);
    double step = 100.0 * h0;
    step = h1 < step ? h1 : step;
    return h < step ? h : step;
}

/* One DOP853 step of size s from y (f = f(y)): the 12 stages k[0..11], y_new, k[12] = f(y_new). */
static void dop853_step(const nonlinear_rhs *r, const double y[4], const double f[4], double s, double k[13][4],
                        double y_new[4])
{
    double ys[4];
    for (int i = 0; i < 4; ++i)
        k[0][i] = f[i];
    for (int stage = 1; stage < 12; ++stage) {
        for (int i = 0; i < 4; ++i) {
            double dy = 0.0;
            for (int j = 0; j < stage; ++j)
                dy += k[j][i] * DOP_A[stage][j];
            ys[i] = y[i] + dy * s;
        }
        rhs(r, ys, k[stage]);
    }
    for (int i = 0; i < 4; ++i) {
        double sum = 0.0;
        for (int j = 0; j < 12; ++j)
            sum += k[j][i] * DOP_B[j];
        y_new[i] = y[i] + s * sum;
    }
    rhs(r, y_new, k[12]);
}

/* DOP853's error measure (Hairer, Norsett & Wanner II.10, eq. (10.17); scipy's DOP853._estimate_error_norm):
   |s| ||e5||^2 / sqrt((||e5||^2 + 0.01 ||e3||^2) n), the stage combinations divided by scale. */
static double error_norm(const double k[13][4], double s, const double scale[4])
{
    double e5[4], e3[4];
    for (int i = 0; i < 4; ++i) {
        double s5 = 0.0, s3 = 0.0;
        for (int j = 0; j < 12; ++j) {
            double e3j = j == 0 ? DOP_B[0] - DOP_BHH0 : j == 8 ? DOP_B[8] - DOP_BHH8 : j == 11 ? DOP_B[11] - DOP_BHH11
                                                                                                 : DOP_B[j];
            s5 += k[j][i] * DOP_E5[j];
            s3 += k[j][i] * e3j;
        }
        e5[i] = s5 / scale[i];
        e3[i] = s3 / scale[i];
    }
    double n5 = 0.0, n3 = 0.0;
    for (int i = 0; i < 4; ++i) {
        n5 += e5[i] * e5[i];
        n3 += e3[i] * e3[i];
    }
    n5 = sqrt(n5);
    n3 = sqrt(n3);
    double n5_2 = n5 * n5, n3_2 = n3 * n3;
    if (n5_2 == 0.0 && n3_2 == 0.0)
        return 0.0;
    return fabs(s) * n5_2 / sqrt((n5_2 + 0.01 * n3_2) * 4.0);
}

/* Integrates the nonlinear plant over [0, h] from y into y (docs/method.md §1) by DOP853 with rtol 1e-12,
   atol 1e-14 and scipy's solve_ivp step control: safety 0.9, the step factor within [0.2, 10] (at most 1
   right after a rejection), exponent -1/8, the last step cut to end at h. */
static cb_status integrate(const cb_plant *p, double a, double h, double y[4], char *reason, size_t reason_size)
{
    nonlinear_rhs r = {p->gravity / p->length, p->damping, a, a / p->length};
    double f[4], k[13][4], y_new[4], scale[4], t = 0.0;
    char text[CB_REASON_SIZE];
    rhs(&r, y, f);
    double h_abs = initial_step(&r, y, f, h);
    int attempts = 0;
    while (t < h) {
        double min_step = 10.0 * fabs(nextafter(t, HUGE_VAL) - t), t_new, s;
        int rejected = 0;
        if (h_abs < min_step)
            h_abs = min_step;
        for (;;) {
            if (h_abs < min_step) {
                snprintf(text, sizeof text, "the nonlinear plant's DOP853 step fell below the spacing of the "
                         "numbers at t = %.17g s of h = %.17g s", t, h);
                cb_set_reason(reason, reason_size, text);
                return CB_EFAIL;
            }
            if (++attempts > MAX_ATTEMPTS) {
                snprintf(text, sizeof text, "the nonlinear plant's DOP853 took more than %d steps (at t = %.6g s "
                         "of h = %.6g s)", MAX_ATTEMPTS, t, h);
                cb_set_reason(reason, reason_size, text);
                return CB_EFAIL;
            }
            t_new = t + h_abs;
            if (t_new - h > 0.0)
                t_new = h;
            s = t_new - t;
            h_abs = fabs(s);
            dop853_step(&r, y, f, s, k, y_new);
            for (int i = 0; i < 4; ++i) {
                double before = fabs(y[i]), after = fabs(y_new[i]); /* numpy.maximum: NaN wins */
                scale[i] = ATOL + (after != after ? after : before > after ? before : after) * RTOL;
            }
            double err = error_norm(k, s, scale);
            if (err < 1.0) {
                double factor = err == 0.0 ? 10.0 : 0.9 * pow(err, -1.0 / 8.0);
                factor = factor < 10.0 ? factor : 10.0;
                if (rejected)
                    factor = factor < 1.0 ? factor : 1.0;
                h_abs *= factor;
                break;
            }
            double factor = 0.9 * pow(err, -1.0 / 8.0);
            h_abs *= factor > 0.2 ? factor : 0.2;
            rejected = 1;
        }
        t = t_new;
        for (int i = 0; i < 4; ++i) {
            y[i] = y_new[i];
            f[i] = k[12][i];
        }
    }
    return CB_OK;
}

/* cb_plant.h: the linear step is plant.py's 4x5 product of the cached rows with [x, v, theta, theta', a]. */
cb_status cb_plant_advance(cb_plant *p, double a, double h, char *reason, size_t reason_size)
{
    char text[CB_REASON_SIZE], number[32];
    if (p == NULL) {
        cb_set_reason(reason, reason_size, "the plant is NULL");
        return CB_EINVAL;
    }
    if (!isfinite(a)) {
        format_value(number, sizeof number, a);
        snprintf(text, sizeof text, "a_trolley = %s is not finite (m/s^2)", number);
        cb_set_reason(reason, reason_size, text);
        return CB_EINVAL;
    }
    if (!(isfinite(h) && h > 0.0)) {
        format_value(number, sizeof number, h);
        snprintf(text, sizeof text, "h = %s must be > 0 and finite (step size in s)", number);
        cb_set_reason(reason, reason_size, text);
        return CB_EINVAL;
    }
    double y[4] = {p->x, p->v, p->theta, p->dtheta}, rows[20];
    const double *r = p->rows;
    if (p->nonlinear) {
        cb_status status = integrate(p, a, h, y, reason, reason_size);
        if (status != CB_OK)
            return status;
    } else {
        if (h != p->rows_h) {
            cb_status status = linear_rows(p, h, rows, reason, reason_size);
            if (status != CB_OK)
                return status;
            r = rows;
        }
        double x0 = y[0], v0 = y[1], th0 = y[2], om0 = y[3];
        for (int i = 0; i < 4; ++i)
            y[i] = r[5 * i] * x0 + r[5 * i + 1] * v0 + r[5 * i + 2] * th0 + r[5 * i + 3] * om0 + r[5 * i + 4] * a;
    }
    if (!(isfinite(y[0]) && isfinite(y[1]) && isfinite(y[2]) && isfinite(y[3]))) {
        snprintf(text, sizeof text, "the plant state became non-finite: [%g, %g, %g, %g]", y[0], y[1], y[2], y[3]);
        cb_set_reason(reason, reason_size, text);
        return CB_EFAIL;
    }
    if (r == rows) {
        for (int i = 0; i < 20; ++i)
            p->rows[i] = rows[i];
        p->rows_h = h;
    }
    p->x = y[0];
    p->v = y[1];
    p->theta = y[2];
    p->dtheta = y[3];
    p->time += h;
    cb_plant_outputs(p, p->outputs);
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

/* cb_plant.h; the payload of docs/method.md §1: x_p = x - L theta, v_p = v - L theta' (linear),
   x_p = x - L sin theta, v_p = v - L theta' cos theta (nonlinear). */
void cb_plant_outputs(const cb_plant *p, double out[CB_PLANT_OUTPUTS])
{
    if (p == NULL || out == NULL)
        return;
    out[0] = p->x;
    out[1] = p->v;
    out[2] = p->theta;
    out[3] = p->dtheta;
    if (p->nonlinear) {
        out[4] = p->x - p->length * sin(p->theta);
        out[5] = p->v - p->length * p->dtheta * cos(p->theta);
    } else {
        out[4] = p->x - p->length * p->theta;
        out[5] = p->v - p->length * p->dtheta;
    }
}
