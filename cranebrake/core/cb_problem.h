/* The shaping problem of one e-stop (docs/method.md §5, "Limits and the shortest feasible shaping time"): the
   rig, the state at the start of shaping, the safety limit X, the family and N, and the warm start that one
   shaping time's LPs leave for the next (feasibility.py's ShapingProblem with exchange.py's WarmStart). A
   cb_problem is laid out once per e-stop in a caller's workspace (cb_problem_workspace_size) sized for the
   longest shaping time it will solve; nothing is allocated after cb_problem_init, nothing is global.
   An optional robust band (method.md §7, cb_robust.h) adds its octagon rows to every LP and its worst ratio over
   the band to the verdict (feasibility.py with robust = a RobustBand). */
#ifndef CB_PROBLEM_H
#define CB_PROBLEM_H

#include <stddef.h>

#include "cb_limit_rows.h"
#include "cb_robust.h"
#include "cb_shaping.h"
#include "cb_status.h"

#define CB_LP_PIECES 128        /* up to this many constant pieces, |u''| is imposed on every one from the start */
#define CB_ACC_INTERVALS 64     /* else |u''| starts on a uniform grid of this many intervals */
#define CB_EXCHANGE_TOL 1e-8    /* relative: the exchange stops once the exact peak is this close to the LP's */
#define CB_HINT_LEVELS 6        /* warm start: levels of points kept around each extremum */
#define CB_BINDING_FRACTION 1e-3 /* warm start: a position peak within this x a_max/w^2 of X counts as binding */
#define CB_WARM_BASES 4         /* optimal LP bases kept for warm starts */
#define CB_DENSE_MAX_INPUTS 64  /* above, the exchange adds no local grid around the worst point (exchange.py) */
#define CB_EXCHANGE_ROUNDS 12   /* exchange rounds of a full solve (a relaxed one: 1) */
#define CB_POSITION_PER_PERIOD 48 /* the initial position grid's points per swing period */
#define CB_ROBUST_LP_MARGIN 0.98 /* the band's LP rows bound |R| by this x the allowed one (robust.py's rows) */
#define CB_SHAPING_REASON_SIZE 384 /* bytes of a trial's reason (the search's reasons are longer than a status's) */

/* One e-stop's data (feasibility.ShapingProblem's constructor arguments). */
typedef struct {
    cb_limit_problem limits;  /* omega, L, start state, X, a_eff = a_max (1 - CB_ACCEL_MARGIN), v_max, R */
    double a_max;             /* m/s^2 */
    double period;            /* the swing period 2 pi / w (s), as the rig computes it */
    int family, n;            /* CB_STEPS or CB_POLY, inputs N >= 3 */
    double cycle;             /* s; 0: continuous */
    double time_tol;          /* s: the shortest-T search's tolerance */
    int monotone;             /* feasible at T => feasible beyond (the scan may skip far points) */
    int has_band;             /* 1: the robust band below (method.md §7) is imposed */
    cb_robust_band band;      /* when has_band: its braking's breaks and levels are copied at cb_problem_init */
} cb_problem_params;

/* The capacities of a problem's workspace, computed by cb_problem_capacity for a longest shaping time. */
typedef struct {
    double t_cap;             /* the longest shaping time (s) */
    int n, segments, order;   /* N, and M, K of the basis at t_cap */
    double growth;            /* the allowance's scale (1, then 4x per shortage) */
    int peaks, extrema;       /* candidate maxima, u'' extrema of one check */
    int beyond;               /* points one exchange round may add beyond X */
    int hint_pos, hint_acc;   /* warm-start hints */
    int pos, acc, rows;       /* LP times and rows */
    size_t lp_bytes;          /* cb_lp_workspace_size(rows, N + 1, 3) */
    int band_rows;            /* the band's LP rows (8 CB_ROBUST_SAMPLES), -1 without a band */
    int band_pieces;          /* the band's braking pieces (0: -a over [0, t_b], or no band) */
} cb_problem_capacity_t;

/* One trial (shaping.py's Shaping without the basis, which is the family's at T): the inputs p (N doubles in
   the problem's storage, valid when has_p), the peak |u''|, the margin LP's value and the verdict. */
typedef struct {
    double T, peak, margin;
    int feasible, has_p;
    double *p;
    char reason[CB_SHAPING_REASON_SIZE];
} cb_trial;

/* The warm start's saved LP basis: (margin LP?, T) and the (kind, key) of each of its rows. */
typedef struct {
    int mode, count;
    double T;
    int *kinds;
    double *keys;
} cb_saved_basis;

#define CB_TRIAL_SLOTS 6

/* What one shaping time leaves for the next: the warm start (exchange.py's WarmStart: hint fractions, up to
   CB_WARM_BASES bases, oldest first) and the Exchange's memory (the last relaxed LP, reused by a full solve at
   its T; the last LP's basis rows). */
typedef struct {
    int hint_pos_count, hint_acc_count;
    double *hint_pos, *hint_acc;
    int bases_count;
    cb_saved_basis bases[CB_WARM_BASES];
    int relaxed_valid;
    double relaxed_T, relaxed_peak;
    double *relaxed_p;
    int active_count;
    int *active_kinds;
    double *active_keys;
} cb_warm_state;

typedef struct {
    cb_problem_params params;
    cb_problem_capacity_t cap;
    double margin_scale;      /* 1 / w^2 (s^2) */
    cb_warm_state state;      /* the live warm start */
    cb_warm_state backup;     /* its copy at the start of a public call, restored when the call runs out of room */
    /* counters (tests, benchmarks): LPs solved, dense LP failures, the most pivots of one LP */
    long lp_solves, lp_failures, lp_warm_failures;
    int max_pivots;
    /* scratch of one shaping time */
    double *breaks, *columns, *A, b[3], *A_eq, *cost;
    double *pos_t, *acc_t, *merge, *extra;
    double *G, *h, *keys, *rows_work, *check_work, *t_extrema, *peaks, *t_beyond, *x, *p;
    double *row_keys_found;
    double *band_G, *band_h, *band_work; /* the band's rows at the current T, the workspace of cb_robust.h */
    double *band_breaks, *band_levels;   /* the band's braking (params.band points here) */
    int *lp_basis, *cand_rows, *row_kinds, *saved_kinds;
    void *lp_work;
    /* trials of the search (cb_search.c) */
    cb_trial slots[CB_TRIAL_SLOTS];
} cb_problem;

/* Copies the warm state src into dst (both of a problem of N inputs; dst's hint room at least src's counts). */
void cb_warm_copy(cb_warm_state *dst, const cb_warm_state *src, int n);

/* The capacities (method.md §5's LPs and checks, §7's band rows) for shaping times up to t_cap: M, K of the
   family's basis there, the extrema of u'' (exact), and allowances scaled by growth >= 1 for the candidate maxima (32 + 64
   per swing period) and the points one exchange round adds beyond X (16): a call that needs more returns
   CB_ENOSPACE with the warm state as it found it, to be repeated with a larger growth. */
cb_status cb_problem_capacity(const cb_problem_params *params, double t_cap, double growth, cb_problem_capacity_t *cap,
                              char *reason, size_t reason_size);

/* Bytes of workspace a problem with these capacities needs (0 when they overflow). */
size_t cb_problem_workspace_size(const cb_problem_capacity_t *cap);

/* Lays the problem out in the workspace (8-byte aligned, cb_problem_workspace_size bytes) with an empty warm
   start (method.md §5); a band's braking breaks and levels are copied there (the caller's arrays are not kept). */
cb_status cb_problem_init(cb_problem *problem, const cb_problem_params *params, const cb_problem_capacity_t *cap,
                          void *workspace, size_t workspace_size, char *reason, size_t reason_size);

/* Copies the warm start and the exchange's memory of `from` into `to` (a problem of the same e-stop with larger
   capacities: its workspace grown). */
cb_status cb_problem_copy_state(cb_problem *to, const cb_problem *from, char *reason, size_t reason_size);

/* Counters of the problem's LPs (tests, benchmarks) and sizeof(cb_problem) (a caller's storage for the struct). */
typedef struct {
    long lp_solves, lp_failures, lp_warm_failures;
    int max_pivots;
    size_t struct_size;
} cb_problem_counters;

/* The counters and the struct's size; problem may be NULL (then only struct_size). */
void cb_problem_stats(const cb_problem *problem, cb_problem_counters *out);

/* The warm state out to a caller (feasibility.py hands it to exchange.py when the core cannot go on):
   counts = (hints of positions, of accelerations, saved bases, relaxed LP valid, active rows); the hints
   (cap.hint_pos, cap.hint_acc doubles); per saved basis (oldest first) its mode, T, row count, kinds and keys
   (CB_WARM_BASES x (N + 1) each); relaxed = (T, peak, p: N); the active rows' kinds and keys (N + 1). */
void cb_problem_warm_export(const cb_problem *problem, int counts[5], double *hint_pos, double *hint_acc,
                            int *base_modes, double *base_T, int *base_counts, int *base_kinds, double *base_keys,
                            double *relaxed, int *active_kinds, double *active_keys);

/* WarmStart.clear: no hints, no saved bases. */
void cb_problem_clear_warm(cb_problem *problem);

/* feasibility.ShapingProblem.lower_bound: max(|v_d|, L |z_d|) / a_max, at least 1e-3 swing periods. */
double cb_problem_lower_bound(const cb_problem *problem);

/* feasibility.ShapingProblem.solve (method.md §5): the inputs with the smallest peak |u''| that meet the end
   conditions and the limits at T: N = 3 without a band directly (the 3x3 conditions, checked), else by the exchange
   (cb_exchange.h; `relaxed`: one LP on the initial grid, `decide`: stop once the verdict is certain, `margin`:
   the margin LP). The trial's p lives in the problem's scratch (copy it before the next solve).
   CB_ENOSPACE, the warm state as it was, when T exceeds the capacity's t_cap or the allowances run out;
   CB_EFAIL, the warm state as it was, when a dense LP fails (cb_exchange.h). */
cb_status cb_problem_solve(cb_problem *problem, double T, int relaxed, int decide, int margin, cb_trial *out,
                           char *reason, size_t reason_size);

/* cb_problem_solve without the copy of the warm state (the search's trials: cb_search_shortest keeps one). */
cb_status cb_problem_solve_one(cb_problem *problem, double T, int relaxed, int decide, int margin, cb_trial *out,
                               char *reason, size_t reason_size);

/* feasibility.ShapingProblem.judge (method.md §5's verdict, §7's band): feasible, or the first limit broken (the
   reason's text that of feasibility.py, with Python's :.3g, :.4g, :g formats, which are C's %.3g, %.4g, %g). With
   a band its worst ratio over CB_ROBUST_CHECK_SAMPLES lengths (cb_robust_worst_ratio) of the inputs p of basis b
   is computed when the earlier limits hold (feasibility.py computes it in every check; only the verdict reads it). */
cb_status cb_problem_judge(cb_problem *problem, double T, const cb_basis *b, const double *p, const cb_check *check,
                           cb_trial *out, char *reason, size_t reason_size);

/* feasibility.ShapingProblem.margin: the margin LP's objective at checked inputs (shift > 0), the peak when
   shift = 0; peaks: check->peaks (value, time) pairs. */
double cb_problem_margin(const cb_problem *problem, const cb_check *check, const double *peaks, double shift,
                         double T);

/* The basis of the problem's family at T into the problem's scratch (breaks, columns; cb_basis_fill). */
cb_status cb_problem_basis(cb_problem *problem, double T, cb_basis *basis, char *reason, size_t reason_size);

#endif
