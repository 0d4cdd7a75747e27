/* Small dense linear algebra for the core (row-major, no allocation: the caller passes all storage). */
#ifndef CB_LINALG_H
#define CB_LINALG_H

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

#endif
