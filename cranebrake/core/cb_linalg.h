/* Small dense linear algebra for the core (row-major, no allocation: the caller passes all storage). */
#ifndef CB_LINALG_H
#define CB_LINALG_H

#include <stddef.h>

#include "cb_status.h"

/* Householder QR of the n x k matrix a (row-major, k <= n), in place: LAPACK dgeqr2's convention
   (beta = -sign(alpha) |x|, v_0 = 1, H_j = I - tau_j v v^T). On return the upper triangle of a holds R,
   the entries below the diagonal the reflectors' tails, tau[0 .. k) the reflectors' scales. */
void cb_householder_qr(double *a, int n, int k, double *tau);

/* The complete n x n orthogonal Q = H_0 H_1 ... H_{k-1} of cb_householder_qr's output (LAPACK dorg2r). */
void cb_householder_q(const double *a, int n, int k, const double *tau, double *q);

/* The inverse of the d x d matrix g into inv, by LU with partial pivoting (first largest |pivot|), lu: d*d
   scratch, perm: d ints. Returns 0 when g is singular (an exact zero pivot) or an entry of the inverse is
   not finite or exceeds max_entry in magnitude (ill-conditioned), else 1. */
int cb_inverse(const double *g, int d, double max_entry, double *lu, int *perm, double *inv);

/* Solves a x = b for the n x n matrix a and the n x m right-hand side b (row-major) by LU with partial
   pivoting (first largest |pivot|, rows swapped in a and b as it goes): a is overwritten with its factors,
   b with x. Returns 0 when a pivot is an exact zero or NaN (singular), else 1. */
/* numpy's pairwise sum of n doubles (np.sum of a contiguous array: 8 accumulators per block of 128, halves
   above), so that a sum the Python original makes with np.sum is the same bit for bit */
double cb_pairwise_sum(const double *a, size_t n);

int cb_lu_solve(double *a, int n, double *b, int m);

/* Doubles of workspace cb_expm needs for an n x n matrix. */
#define CB_EXPM_WORK(n) (6 * (size_t)(n) * (size_t)(n) + (size_t)(n))

/* exp(a) of the n x n matrix a (row-major) into out (Higham 2005, "The scaling and squaring method for the
   matrix exponential revisited", SIAM J. Matrix Anal. Appl. 26(4), Algorithm 2.3): for ||a||_1 <= theta_13
   the diagonal Pade approximant r_m, m in 3/5/7/9/13, of the smallest degree whose theta_m bounds the
   1-norm, with no scaling (the operations of cranebrake/plant.py's former numpy version, in its order);
   beyond, the same on b = D^-1 a D balanced by powers of two (exact), scaled to b / 2^s with
   s = ceil(log2(||b||_1 / theta_13)) when still beyond, squared s times, and D exp(b) D^-1. work:
   CB_EXPM_WORK(n) doubles. CB_EINVAL (n < 1, NULL, a not finite), CB_ENOSPACE (work too small) or CB_EFAIL
   (a singular denominator, a non-finite result). */
cb_status cb_expm(const double *a, int n, double *work, size_t work_size, double *out, char *reason,
                  size_t reason_size);

#endif
