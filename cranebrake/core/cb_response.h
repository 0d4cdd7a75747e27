/* The exact response of the linear plant (docs/method.md §1, eq. 1) to a piecewise-polynomial trolley
   acceleration: on [b_m, b_{m+1}), u''(t) = sum_k C[m][k] (t - b_m)^k, zero after the last break (free
   motion). The swing state is z = theta' + i w theta (interleaved re, im in every array below). Nothing
   is allocated and nothing is global: a cb_response points at the caller's arrays. */
#ifndef CB_RESPONSE_H
#define CB_RESPONSE_H

#include <stddef.h>

#include "cb_status.h"

#define CB_RESPONSE_FIELDS 7 /* acceleration, velocity, position, theta, dtheta, payload position, velocity */

typedef struct {
    int segments;               /* M >= 0 */
    int order;                  /* K >= 1: coefficients per segment */
    double omega, length;       /* w > 0 (rad/s), L > 0 (m) */
    const double *breaks;       /* M + 1, increasing (s) */
    const double *coefficients; /* M * K, row-major (m/s^2 / s^k) */
    double *u, *v, *z;          /* the state at every break: M + 1, M + 1 and 2 (M + 1) doubles, filled by
                                   cb_response_propagate from the initial state (u[0], v[0], z[0], z[1]) */
} cb_response;

/* Checks r's sizes, pointers and constants; CB_EINVAL with a reason when one is out of range. */
cb_status cb_response_check(const cb_response *r, char *reason, size_t reason_size);

/* The closed form on one segment (method.md §1, variation of constants, with the moments
   I_k(tau) = int_0^tau s^k e^{-iws} ds of §4's recurrence): from (u, v, z) under u'' = sum_k c_k s^k for
   tau, out = (u'', u', u, Re z, Im z). */
void cb_evolve(double omega, double length, double u, double v, const double z[2], const double *c, int order,
               double tau, double out[5]);

/* The states at every break (method.md §1 applied segment by segment from the initial state in u[0], v[0],
   z[0..1]). */
cb_status cb_response_propagate(cb_response *r, char *reason, size_t reason_size);

/* The response at one time t (clamped to b_0): out = the CB_RESPONSE_FIELDS values (method.md §1; the
   payload x_p = u - L theta, x_p' = u' - L theta'). r must have been propagated. */
void cb_response_at_one(const cb_response *r, double t, double out[CB_RESPONSE_FIELDS]);

/* The response at n times: out holds CB_RESPONSE_FIELDS blocks of n doubles, field-major. */
cb_status cb_response_at(const cb_response *r, int n, const double *times, double *out, char *reason,
                         size_t reason_size);

/* I_k(tau_j) = int_0^tau_j s^k e^{-i omega_j s} ds for k < order (method.md §4's recurrence,
   m_{k+1} = (-tau^k e^{-i w tau} + k m_k) / (i w), with I_0 = (sin x - 2i sin^2(x/2)) / w, x = w tau, free of
   cancellation): out holds n * order complex numbers (re, im), row j = time j. */
cb_status cb_swing_moments(int order, int n, const double *omega, const double *tau, double *out, char *reason,
                           size_t reason_size);

/* The responses from rest to each unit coefficient C[m][k] = 1 alone, at n times (superposition, method.md
   §1): with s = max(t - b_m, 0), tau = min(s, b_{m+1} - b_m), u' = tau^{k+1}/(k+1),
   u = tau^{k+2}/((k+1)(k+2)) + u' (s - tau), theta = Im(e^{iws} I_k(tau)) / (L w). velocity, position and
   theta each hold n * M * K doubles, index (j, m, k) row-major. */
cb_status cb_unit_responses(int segments, int order, const double *breaks, double omega, double length, int n,
                            const double *times, double *velocity, double *position, double *theta, char *reason,
                            size_t reason_size);

#endif
