/* The rows of the shaping LP (docs/method.md §5): every limit, linear in the unknowns [p, t] (p the family's
   inputs, t the peak |u''|), as blocks G [p, t] <= h with a key per row (its time fraction s/T, or index)
   by which a warm start finds the same row in the next LP. A port of limit_rows.py; nothing allocated,
   nothing global: the caller passes every array and the workspace. */
#ifndef CB_LIMIT_ROWS_H
#define CB_LIMIT_ROWS_H

#include <stddef.h>

#include "cb_bases.h"
#include "cb_status.h"

/* the blocks, in their order in G (limit_rows.py's names) */
typedef enum {
    CB_ROWS_PEAK_PLUS = 0,   /* "peak+":   u''(s_i) - t <= 0 */
    CB_ROWS_PEAK_MINUS,      /* "peak-":  -u''(s_i) - t <= 0 */
    CB_ROWS_PAYLOAD,         /* "payload": x_p(s_i) <= X */
    CB_ROWS_TROLLEY,         /* "trolley": u(s_i) <= X */
    CB_ROWS_BAND,            /* "band":    the robust band's rows (given) */
    CB_ROWS_SPEED_PLUS,      /* "speed+":  u'(s_i) <= v_max */
    CB_ROWS_SPEED_MINUS,     /* "speed-": -u'(s_i) <= v_max */
    CB_ROWS_REAR_PAYLOAD,    /* "rear payload": -x_p(s_i) <= R */
    CB_ROWS_REAR_TROLLEY,    /* "rear trolley": -u(s_i) <= R */
    CB_ROWS_PEAK_NONNEG,     /* "peak >= 0": -t <= 0 */
    CB_ROWS_KINDS
} cb_rows_kind;

/* One e-stop's limits (a feasibility.ShapingProblem): the rig, the state at the start of shaping, X. */
typedef struct {
    double omega, length;   /* w > 0 (rad/s), L > 0 (m) */
    double u, v, z[2];      /* the start state: u (m), u' (m/s), z = theta' + i w theta (rad/s) */
    double limit;           /* the safety limit X (m), relative to the same origin as u */
    double a_eff;           /* the peak |u''| feasibility allows (m/s^2): where the margin LP's limits stay */
    int has_v_max, has_rear;
    double v_max, rear;     /* m/s and m, when has_v_max / has_rear */
} cb_limit_problem;

/* The blocks of the LP of method.md §5 for n_pos position times, n_acc acceleration times and band_rows
   robust rows (< 0: no band): kinds[0 .. count) and starts[0 .. count] (row offsets, starts[count] = the
   rows); returns count (at most CB_ROWS_KINDS). */
int cb_limit_rows_layout(const cb_limit_problem *problem, int n_pos, int n_acc, int band_rows, int *kinds,
                         int *starts);

/* Doubles of workspace cb_limit_rows (method.md §5) needs for basis b: the unit responses at one time and
   the rows of one time, 3 M K + 3 N. */
size_t cb_limit_rows_workspace(const cb_basis *b);

/* Every limit of the LP (limit_rows.py's limit_rows, method.md §5), in cb_limit_rows_layout's blocks:
   |u''(s_i)| <= t at acc_t; x_p(s_i) <= X and u(s_i) <= X at pos_t; the band's rows [band_G, 0] <= band_h
   (band_rows x N, row-major; band_rows < 0: none); |u'(s_i)| <= v_max; -R <= x_p, u; t >= 0. Positions and
   speeds are the free response from the start state plus the basis functions' responses from rest
   (superposition, cb_unit_responses). With shift > 0 (the margin LP) the position limits move with t:
   x <= X + shift (t - a_eff) (s/T)^2 and -x <= R + shift (t - a_eff) (s/T)^2.
   G: rows x (N + 1) row-major, h and keys: rows (the layout's count), work: cb_limit_rows_workspace
   doubles. */
cb_status cb_limit_rows(const cb_limit_problem *problem, const cb_basis *b, int n_pos, const double *pos_t,
                        int n_acc, const double *acc_t, int band_rows, const double *band_G, const double *band_h,
                        double shift, double *work, size_t work_size, double *G, double *h, double *keys,
                        char *reason, size_t reason_size);

/* The warm start's record of rows (method.md §5: rows found again by limit and time fraction s/T): for
   rows of the stacked blocks (count blocks: kinds, starts as cb_limit_rows_layout, keys of every row):
   the kind and key of each (row_kinds, row_keys). *ok = 0 when a row is negative (a box row, nothing
   written), else 1; CB_EINVAL for a row beyond the blocks. */
cb_status cb_row_keys(int count, const int *kinds, const int *starts, const double *keys, int n, const int *rows,
                      int *row_kinds, double *row_keys, int *ok, char *reason, size_t reason_size);

/* The warm start's matching (method.md §5): the rows of the stacked blocks nearest to n (kind, key) pairs
   of an earlier LP's rows (every block's keys sorted increasing): the row of that kind whose key is nearest
   (the lower one of a tie). *found = 0 when a kind is not among the blocks or its block is empty (rows then
   unspecified), else 1. */
cb_status cb_match_rows(int count, const int *kinds, const int *starts, const double *keys, int n,
                        const int *saved_kinds, const double *saved_keys, int *rows, int *found, char *reason,
                        size_t reason_size);

#endif
