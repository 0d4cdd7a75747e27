/* The robust band of docs/method.md §7 ("Robust stops"): for a cable length L' in L(1 ± E) (w' = sqrt(g/L'))
   the swing left at the end of the stop is |R(w')| / (L' w') with

       R(w') = L' z0(w') + int_0^{t_b} u''_b(t) e^{-i w' t} dt + e^{-i w' t_b} sum_j p_j int_0^T b_j(s) e^{-i w' s} ds,

   linear in the inputs p (u''_b = -a over [0, t_b], or the limited braking's levels). |R| <= c becomes the 8
   half-planes of an inscribed octagon (LP rows); the plan is checked at more lengths afterwards. A port of
   robust.py's RobustBand (the same operations in numpy's order); nothing allocated, nothing global: the
   caller passes every array and the workspace. */
#ifndef CB_ROBUST_H
#define CB_ROBUST_H

#include <stddef.h>

#include "cb_bases.h"
#include "cb_status.h"

#define CB_ROBUST_SAMPLES 41         /* lengths sampled across the band in the LP (robust.py's SAMPLES) */
#define CB_ROBUST_CHECK_SAMPLES 201  /* lengths checked afterwards (CHECK_SAMPLES) */
#define CB_ROBUST_DIRECTIONS 8       /* the octagon's half-planes per length */

/* One e-stop's band (robust.py's RobustBand): the rig, the travel state at the e-stop, the braking and the
   allowed residual. */
typedef struct {
    double length, gravity, a_max;  /* L (m), g (m/s^2), a_max (m/s^2) */
    double tolerance;               /* E in [0, 1): the band L(1 - E) .. L(1 + E) */
    double angle, rate;             /* theta (rad) and theta' (rad/s) at the e-stop */
    double braking_time;            /* t_b (s): the braking -a over [0, t_b] when pieces = 0 */
    double allowed;                 /* rad: the allowed residual swing */
    int pieces;                     /* 0: braking -a over [0, t_b]; else the braking command's pieces */
    const double *breaks;           /* pieces + 1 times (s), when pieces > 0 */
    const double *levels;           /* pieces levels of u'' (m/s^2), when pieces > 0 */
} cb_robust_band;

/* Doubles of workspace cb_robust_rows / cb_robust_worst_ratio need for n sampled lengths and a basis of
   `size` functions: the terms of cb_robust_terms, 2 n size + 3 n (0 when a size is negative). */
size_t cb_robust_work_size(int n, int size);

/* method.md §7, robust stops: per sampled length L_i = L linspace(1 - E, 1 + E, n)_i (numpy's linspace),
   w_i = sqrt(g / L_i): the constant part of R (constant: n complex, (re, im) pairs), the basis' moments
   int b_j e^{-i w_i s} ds e^{-i w_i t_b} (moments: n x N complex) and the bound allowed L_i w_i on |R|
   (bound: n doubles). CB_EINVAL for n < 2, a bad basis or band (sizes, NULL, L, g not > 0). */
cb_status cb_robust_terms(const cb_robust_band *band, const cb_basis *b, int n, double *constant, double *moments,
                          double *bound, char *reason, size_t reason_size);

/* method.md §7, robust stops: the octagon rows A p <= rhs imposing |R(w_i)| <= margin bound_i at the
   CB_ROBUST_SAMPLES lengths: row 8 i + d is Re(D_d M_i.) p <= margin bound_i cos(pi/8) - Re(D_d const_i), D_d =
   e^{-i pi d / 4} (A: 8 CB_ROBUST_SAMPLES x N row-major, rhs: 8 CB_ROBUST_SAMPLES). work:
   cb_robust_work_size(CB_ROBUST_SAMPLES, N) doubles. */
cb_status cb_robust_rows(const cb_robust_band *band, const cb_basis *b, double margin, double *work,
                         size_t work_size, double *A, double *rhs, char *reason, size_t reason_size);

/* method.md §7, robust stops: max over CB_ROBUST_CHECK_SAMPLES lengths of |R(w_i)| / bound_i for the inputs p
   (N doubles) into *ratio (<= 1: the band is met; NaN when a residual is). work:
   cb_robust_work_size(CB_ROBUST_CHECK_SAMPLES, N) doubles. */
cb_status cb_robust_worst_ratio(const cb_robust_band *band, const cb_basis *b, const double *p, double *work,
                                size_t work_size, double *ratio, char *reason, size_t reason_size);

#endif
