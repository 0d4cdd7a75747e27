/* Householder QR (for the LP's equality elimination, docs/method.md §5: x = x0 + Q y) and the LU inverse of
   a simplex basis (G_B^-1, docs/method.md §5). */
#include "cb_linalg.h"

#include <math.h>

/* Householder QR of a (n x k, row-major), LAPACK dgeqr2/dlarfg's sign and scaling convention, so that Q
   matches numpy.linalg.qr's to rounding (the cold start's box rows are axes of y = Q^T (x - x0)). */
void cb_householder_qr(double *a, int n, int k, double *tau)
{
    for (int j = 0; j < k; ++j) {
        double alpha = a[j * k + j], xnorm = 0.0;
        for (int i = j + 1; i < n; ++i)
            xnorm = hypot(xnorm, a[i * k + j]);
        if (xnorm == 0.0) {
            tau[j] = 0.0;
            continue;
        }
        double beta = -copysign(hypot(alpha, xnorm), alpha);
        double scale = 1.0 / (alpha - beta);
        tau[j] = (beta - alpha) / beta;
        for (int i = j + 1; i < n; ++i)
            a[i * k + j] *= scale;
        a[j * k + j] = beta;
        for (int c = j + 1; c < k; ++c) { /* column c -= tau v (v . column c), v = (1, a[j+1.., j]) */
            double s = a[j * k + c];
            for (int i = j + 1; i < n; ++i)
                s += a[i * k + j] * a[i * k + c];
            s *= tau[j];
            a[j * k + c] -= s;
            for (int i = j + 1; i < n; ++i)
                a[i * k + c] -= s * a[i * k + j];
        }
    }
}

/* Q = H_0 ... H_{k-1} I (n x n): the reflectors applied to the identity from the last to the first. */
void cb_householder_q(const double *a, int n, int k, const double *tau, double *q)
{
    for (int i = 0; i < n * n; ++i)
        q[i] = 0.0;
    for (int i = 0; i < n; ++i)
        q[i * n + i] = 1.0;
    for (int j = k - 1; j >= 0; --j) {
        if (tau[j] == 0.0)
            continue;
        for (int c = 0; c < n; ++c) { /* rows j.. of column c -= tau v (v . column c) */
            double s = q[j * n + c];
            for (int i = j + 1; i < n; ++i)
                s += a[i * k + j] * q[i * n + c];
            s *= tau[j];
            q[j * n + c] -= s;
            for (int i = j + 1; i < n; ++i)
                q[i * n + c] -= s * a[i * k + j];
        }
    }
}

/* G_B^-1 by LU with partial pivoting and one forward and back substitution per column of the identity
   (numpy.linalg.inv's method, LAPACK dgesv); the singularity test of dense_lp.py's _inverse. */
int cb_inverse(const double *g, int d, double max_entry, double *lu, int *perm, double *inv)
{
    for (int i = 0; i < d * d; ++i)
        lu[i] = g[i];
    for (int i = 0; i < d; ++i)
        perm[i] = i;
    for (int j = 0; j < d; ++j) {
        int p = j;
        for (int i = j + 1; i < d; ++i)
            if (fabs(lu[i * d + j]) > fabs(lu[p * d + j]))
                p = i;
        if (!(lu[p * d + j] != 0.0)) /* an exact zero (or NaN) pivot: singular */
            return 0;
        if (p != j) {
            for (int c = 0; c < d; ++c) {
                double t = lu[j * d + c];
                lu[j * d + c] = lu[p * d + c];
                lu[p * d + c] = t;
            }
            int t = perm[j];
            perm[j] = perm[p];
            perm[p] = t;
        }
        double pivot = lu[j * d + j];
        for (int i = j + 1; i < d; ++i) {
            double f = lu[i * d + j] / pivot;
            lu[i * d + j] = f;
            for (int c = j + 1; c < d; ++c)
                lu[i * d + c] -= f * lu[j * d + c];
        }
    }
    for (int col = 0; col < d; ++col) { /* column col of the inverse: L U z = P e_col */
        for (int i = 0; i < d; ++i) {
            double s = perm[i] == col ? 1.0 : 0.0;
            for (int j = 0; j < i; ++j)
                s -= lu[i * d + j] * inv[j * d + col];
            inv[i * d + col] = s;
        }
        for (int i = d - 1; i >= 0; --i) {
            double s = inv[i * d + col];
            for (int j = i + 1; j < d; ++j)
                s -= lu[i * d + j] * inv[j * d + col];
            s /= lu[i * d + i];
            if (!(fabs(s) <= max_entry)) /* (false for NaN too) */
                return 0;
            inv[i * d + col] = s;
        }
    }
    return 1;
}

/* LU with partial pivoting, the row swaps applied to a and b as the elimination goes, then the back
   substitution of every column of b (the denominator solve of the Pade approximant in cb_expm). */
int cb_lu_solve(double *a, int n, double *b, int m)
{
    for (int j = 0; j < n; ++j) {
        int p = j;
        for (int i = j + 1; i < n; ++i)
            if (fabs(a[i * n + j]) > fabs(a[p * n + j]))
                p = i;
        if (!(a[p * n + j] != 0.0)) /* an exact zero (or NaN) pivot: singular */
            return 0;
        if (p != j) {
            for (int c = 0; c < n; ++c) {
                double t = a[j * n + c];
                a[j * n + c] = a[p * n + c];
                a[p * n + c] = t;
            }
            for (int c = 0; c < m; ++c) {
                double t = b[j * m + c];
                b[j * m + c] = b[p * m + c];
                b[p * m + c] = t;
            }
        }
        double pivot = a[j * n + j];
        for (int i = j + 1; i < n; ++i) {
            double f = a[i * n + j] / pivot;
            a[i * n + j] = f;
            for (int c = j + 1; c < n; ++c)
                a[i * n + c] -= f * a[j * n + c];
            for (int c = 0; c < m; ++c)
                b[i * m + c] -= f * b[j * m + c];
        }
    }
    for (int c = 0; c < m; ++c)
        for (int i = n - 1; i >= 0; --i) {
            double s = b[i * m + c];
            for (int j = i + 1; j < n; ++j)
                s -= a[i * n + j] * b[j * m + c];
            b[i * m + c] = s / a[i * n + i];
        }
    return 1;
}

/* c = a b (n x n, row-major; c distinct from a and b), each entry summed over k in order. */
static void matmul(const double *a, const double *b, int n, double *c)
{
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
            double s = 0.0;
            for (int k = 0; k < n; ++k)
                s += a[i * n + k] * b[k * n + j];
            c[i * n + j] = s;
        }
}

/* Pade coefficients b_0 .. b_m of Higham (2005), section 2 (the numerator of r_m; the denominator's have
   alternating signs), and the 1-norm bounds theta_m of its Table 2.3 (backward error at unit roundoff). */
static const double PADE3[] = {120.0, 60.0, 12.0, 1.0};
static const double PADE5[] = {30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0};
static const double PADE7[] = {17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0};
static const double PADE9[] = {17643225600.0, 8821612800.0, 2075673600.0, 302702400.0, 30270240.0, 2162160.0,
                               110880.0, 3960.0, 90.0, 1.0};
static const double PADE13[] = {64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
                                1187353796428800.0, 129060195264000.0, 10559470521600.0, 670442572800.0,
                                33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0};
static const double THETA3 = 1.495585217958292e-2, THETA5 = 2.539398330063230e-1,
                    THETA7 = 9.504178996162932e-1, THETA9 = 2.097847961257068e0, THETA13 = 5.371920351148152e0;

/* b = D^-1 a D with D = diag(2^shift) by Parlett & Reinsch's balancing (Numer. Math. 13, 1969; LAPACK
   dgebal's scaling step with radix 2, on 1-norms): for each row and column pair in turn, the power of two
   that brings its off-diagonal column and row sums nearest, when that lowers their sum by 5 % or more, until
   no pair changes (at most 32 sweeps). Exact (powers of two) unless an entry under- or overflows. Returns
   ||b||_1. It shrinks the norm of a badly scaled matrix such as the plant's M h (entries h and g h / L),
   and with it the squarings cb_expm needs beyond theta_13 (Higham 2005, section 5, on overscaling). */
static double balance(const double *a, int n, double *b, double *shift)
{
    size_t nn = (size_t)n * (size_t)n;
    for (size_t i = 0; i < nn; ++i)
        b[i] = a[i];
    for (int i = 0; i < n; ++i)
        shift[i] = 0.0;
    for (int sweep = 0, changed = 1; changed && sweep < 32; ++sweep) {
        changed = 0;
        for (int i = 0; i < n; ++i) {
            double c = 0.0, r = 0.0;
            for (int j = 0; j < n; ++j)
                if (j != i) {
                    c += fabs(b[j * n + i]);
                    r += fabs(b[i * n + j]);
                }
            if (c == 0.0 || r == 0.0)
                continue;
            int k = (int)floor(0.5 * log2(r / c) + 0.5);
            if (k == 0 || !(ldexp(c, k) + ldexp(r, -k) < 0.95 * (c + r)))
                continue;
            for (int j = 0; j < n; ++j) { /* column i times 2^k, row i over 2^k (the diagonal kept) */
                b[j * n + i] = ldexp(b[j * n + i], k);
                b[i * n + j] = ldexp(b[i * n + j], -k);
            }
            shift[i] += k;
            changed = 1;
        }
    }
    double norm = 0.0;
    for (int j = 0; j < n; ++j) {
        double s = 0.0;
        for (int i = 0; i < n; ++i)
            s += fabs(b[i * n + j]);
        norm = s > norm ? s : norm;
    }
    return norm;
}

/* Higham (2005) Algorithm 2.3 (see cb_linalg.h); the plant's step, docs/method.md §1. */
cb_status cb_expm(const double *a, int n, double *work, size_t work_size, double *out, char *reason,
                  size_t reason_size)
{
    if (a == NULL || out == NULL || work == NULL || n < 1) {
        cb_set_reason(reason, reason_size, "cb_expm: a NULL array or n < 1");
        return CB_EINVAL;
    }
    size_t nn = (size_t)n * (size_t)n;
    if (work_size < CB_EXPM_WORK(n)) {
        cb_set_reason(reason, reason_size, "cb_expm: the workspace is smaller than CB_EXPM_WORK(n)");
        return CB_ENOSPACE;
    }
    double *a2 = work, *a4 = work + nn, *a6 = work + 2 * nn, *t = work + 3 * nn, *u = work + 4 * nn,
           *v = work + 5 * nn;
    double norm = 0.0;
    int finite = 1;
    for (int j = 0; j < n; ++j) { /* the 1-norm: the largest column sum of |a| */
        double s = 0.0;
        for (int i = 0; i < n; ++i)
            s += fabs(a[i * n + j]);
        finite = finite && s < HUGE_VAL; /* (false for NaN) */
        norm = s > norm ? s : norm;
    }
    if (!finite) {
        cb_set_reason(reason, reason_size, "cb_expm: the matrix is not finite");
        return CB_EINVAL;
    }
    int squarings = 0;
    const double *x = a; /* the matrix whose r_m is formed: a, or D^-1 a D / 2^s (in t) */
    double *shift = work + 6 * nn; /* log2 of D's diagonal */
    if (norm > THETA13) {
        norm = balance(a, n, t, shift);
        x = t;
        if (norm > THETA13) {
            squarings = (int)ceil(log2(norm / THETA13));
            if (ldexp(norm, -squarings) > THETA13) /* (log2 rounded down at an exact power of two) */
                ++squarings;
            for (size_t i = 0; i < nn; ++i)
                t[i] = ldexp(t[i], -squarings);
            norm = THETA13;
        }
    }
    matmul(x, x, n, a2);
    const double *b = NULL;
    int m = 13;
    if (norm <= THETA3)
        b = PADE3, m = 3;
    else if (norm <= THETA5)
        b = PADE5, m = 5;
    else if (norm <= THETA7)
        b = PADE7, m = 7;
    else if (norm <= THETA9)
        b = PADE9, m = 9;
    if (m < 13) { /* u = a (b_1 I + b_3 a^2 + ...), v = b_0 I + b_2 a^2 + ..., powers by repeated products */
        for (size_t i = 0; i < nn; ++i) {
            int diagonal = i % (size_t)(n + 1) == 0;
            a4[i] = diagonal ? 1.0 : 0.0; /* a4: the power (a^2)^k */
            u[i] = diagonal ? b[1] : 0.0;
            v[i] = diagonal ? b[0] : 0.0;
        }
        for (int k = 2; k <= m; k += 2) {
            matmul(a4, a2, n, a6);
            for (size_t i = 0; i < nn; ++i) {
                a4[i] = a6[i];
                u[i] = u[i] + b[k + 1] * a4[i];
                v[i] = v[i] + b[k] * a4[i];
            }
        }
        matmul(x, u, n, a6);
        for (size_t i = 0; i < nn; ++i)
            u[i] = a6[i];
    } else { /* Higham (2005) eq. (2.5)-(2.6) for r_13 */
        b = PADE13;
        double *inner = out; /* out: scratch until the solve */
        matmul(a2, a2, n, a4);
        matmul(a4, a2, n, a6);
        for (size_t i = 0; i < nn; ++i)
            inner[i] = b[13] * a6[i] + b[11] * a4[i] + b[9] * a2[i];
        matmul(a6, inner, n, v);
        for (size_t i = 0; i < nn; ++i) {
            int diagonal = i % (size_t)(n + 1) == 0;
            inner[i] = v[i] + b[7] * a6[i] + b[5] * a4[i] + b[3] * a2[i] + (diagonal ? b[1] : 0.0);
        }
        matmul(x, inner, n, u);
        for (size_t i = 0; i < nn; ++i)
            inner[i] = b[12] * a6[i] + b[10] * a4[i] + b[8] * a2[i];
        matmul(a6, inner, n, v);
        for (size_t i = 0; i < nn; ++i) {
            int diagonal = i % (size_t)(n + 1) == 0;
            v[i] = v[i] + b[6] * a6[i] + b[4] * a4[i] + b[2] * a2[i] + (diagonal ? b[0] : 0.0);
        }
    }
    for (size_t i = 0; i < nn; ++i) { /* (v - u) r = v + u */
        double p = v[i] - u[i];
        out[i] = v[i] + u[i];
        v[i] = p;
    }
    if (!cb_lu_solve(v, n, out, n)) {
        cb_set_reason(reason, reason_size, "cb_expm: the Pade denominator is singular");
        return CB_EFAIL;
    }
    for (int k = 0; k < squarings; ++k) {
        matmul(out, out, n, t);
        for (size_t i = 0; i < nn; ++i)
            out[i] = t[i];
    }
    if (x != a) /* exp(a) = D exp(D^-1 a D) D^-1 */
        for (int i = 0; i < n; ++i)
            for (int j = 0; j < n; ++j)
                out[i * n + j] = ldexp(out[i * n + j], (int)shift[i] - (int)shift[j]);
    for (size_t i = 0; i < nn; ++i)
        if (!(fabs(out[i]) < HUGE_VAL)) {
            cb_set_reason(reason, reason_size, "cb_expm: the exponential is not finite (overflow)");
            return CB_EFAIL;
        }
    cb_set_reason(reason, reason_size, "");
    return CB_OK;
}

double cb_pairwise_sum(const double *a, size_t n)
{
    if (n < 8) {
        double res = -0.0;
        for (size_t i = 0; i < n; ++i)
            res += a[i];
        return res;
    }
    if (n <= 128) {
        double r[8], res;
        size_t i;
        for (int q = 0; q < 8; ++q)
            r[q] = a[q];
        for (i = 8; i < n - n % 8; i += 8)
            for (int q = 0; q < 8; ++q)
                r[q] += a[i + q];
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; ++i)
            res += a[i];
        return res;
    } else {
        size_t half = n / 2;
        half -= half % 8;
        return cb_pairwise_sum(a, half) + cb_pairwise_sum(a + half, n - half);
    }
}
