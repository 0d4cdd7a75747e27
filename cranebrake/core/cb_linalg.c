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
