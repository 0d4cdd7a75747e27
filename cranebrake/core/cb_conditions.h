/* The end conditions of the shaping stage (docs/method.md §3, the corrected eqs. 12 and 22): with the state
   (v_d, z_d) at the start of shaping, the stage ends at rest exactly when
       int_0^T u''(t_d + s) e^{-iws} ds = -L z_d   and   int_0^T u''(t_d + s) ds = -v_d,
   three real rows linear in the family's inputs p. A port of conditions.py; complex numbers are (re, im)
   pairs of doubles. Nothing allocated, nothing global. */
#ifndef CB_CONDITIONS_H
#define CB_CONDITIONS_H

#include <stddef.h>

#include "cb_bases.h"
#include "cb_status.h"

/* a @ b for complex a (rows x inner, (re, im) pairs) and real b (inner x cols): out (rows x cols complex),
   the real and imaginary parts as two real products (method.md §4's moments applied to inputs). */
cb_status cb_complex_times_real(int rows, int inner, int cols, const double *a, const double *b, double *out,
                                char *reason, size_t reason_size);

/* int_0^T b_j(s) e^{-i w s} ds for every basis function and each of n frequencies omega (rad/s): out holds
   n x N complex numbers. Per segment m: the moments I_k(s_{m+1} - s_m) of method.md §4 (cb_swing_moments)
   times e^{-i w s_m}, contracted with the segment's coefficients. */
cb_status cb_swing_moments_of(const cb_basis *b, int n, const double *omega, double *out, char *reason,
                              size_t reason_size);

/* int_0^T b_j(s) ds for every basis function (method.md §4: the velocity moments, sum over segments of
   c_k d^{k+1} / (k + 1)): out holds N doubles. */
cb_status cb_velocity_moments_of(const cb_basis *b, double *out, char *reason, size_t reason_size);

/* The 3 x N condition matrix (row-major): Re and Im of int b_j e^{-iws} ds, and int b_j ds. */
cb_status cb_condition_matrix(const cb_basis *b, double omega, double *out, char *reason, size_t reason_size);

/* The right-hand side [Re(-L z_d), Im(-L z_d), -v_d] for the state (v_d, z_d) at the start of shaping. */
void cb_condition_rhs(double length, double v, const double z[2], double out[3]);

#endif
