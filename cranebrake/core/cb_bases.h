/* The bases of the shaping stage's linear families (docs/method.md §4, §6; paper eqs. 3 and 18): N basis
   functions b_j on [0, T], piecewise polynomial on common breaks 0 = s_0 < ... < s_M = T, the command being
   u''(t_d + s) = sum_j p_j b_j(s). A port of bases.py; nothing allocated, nothing global: a cb_basis points
   at the caller's arrays. */
#ifndef CB_BASES_H
#define CB_BASES_H

#include <stddef.h>

#include "cb_status.h"

#define CB_STEPS 1             /* family codes: the planner FMU's `shaper` codes (Family.code) */
#define CB_POLY 2
#define CB_BASIS_MAX_ORDER 64  /* coefficients per segment (the polynomial's N; the dense LP's largest N) */
#define CB_BASIS_MAX_SEGMENTS (1 << 24)

typedef struct {
    int size;               /* N >= 1 basis functions */
    int segments;           /* M >= 1 */
    int order;              /* K in 1..CB_BASIS_MAX_ORDER coefficients per segment */
    const double *breaks;   /* M + 1, increasing (s) */
    const double *columns;  /* N * M * K, [j][m][k]: the coefficient of (s - s_m)^k in b_j on segment m */
} cb_basis;

/* Checks b's sizes and pointers (a basis of method.md §4); CB_EINVAL with a reason when one is out of range. */
cb_status cb_basis_check(const cb_basis *b, char *reason, size_t reason_size);

/* The segments M and order K of `family`'s basis at shaping time T > 0 (s) with n inputs and cycle time
   `cycle` (s; 0: continuous): steps (eq. 3) M = n, K = 1 (a step lasts whole cycles already on a grid);
   poly (eq. 18, n <= CB_BASIS_MAX_ORDER) M = 1, K = n, or on a grid M = round(T / cycle) >= 1 held pieces
   (method.md §6), K = 1. */
cb_status cb_basis_shape(int family, double T, int n, double cycle, int *segments, int *order, char *reason,
                         size_t reason_size);

/* Fills breaks (M + 1) and columns (n M K) of that basis: steps, eq. 3: breaks i T/n, b_j = 1 on step j;
   poly, eq. 18 with b_j = (s/T)^j (so every input is an acceleration): coefficient T^-j of s^j, or on a
   grid breaks i h and b_j = (s_m / T)^j held on cycle m (method.md §6). */
cb_status cb_basis_fill(int family, double T, int n, double cycle, double *breaks, double *columns, char *reason,
                        size_t reason_size);

/* b_j(s_i) for n times (method.md §4; out: n x N, row-major; s = T takes the last segment's end value, times outside
   [0, T] evaluate the first or last segment's polynomial). */
cb_status cb_basis_values(const cb_basis *b, int n, const double *s, double *out, char *reason,
                          size_t reason_size);

/* The segment coefficients (M x K, row-major) of the command sum_j p_j b_j (method.md §4). */
cb_status cb_basis_command(const cb_basis *b, const double *p, double *out, char *reason, size_t reason_size);

/* The multiple of `unit` (s) nearest to T (at least one unit): a shaping time on a cycle grid (method.md §6). */
double cb_snap_to_grid(double T, double unit);

#endif
