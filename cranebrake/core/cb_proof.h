/* The impossible-stop proof (docs/limits.md, "no shaped stop"; the shaping stage of docs/method.md §3 and §5):
   an LP dual certificate that no command |u''| <= a_max on [0, T] from the state at the end of the braking stage
   reaches rest with -R <= u, x_p <= X (and |u'| <= v_max) at the rows' times, checked on continuous inputs.
   For lambda >= 0 and nu every admissible u'' meeting the rows has

       0 >= -a int_0^T |F| - lambda.c - nu.e,   F = sum_r lambda_r k_r + sum_i nu_i E_i,

   so -lambda.c - nu.e - a int|F| > 0 proves that no such u'' exists. lambda, nu are the multipliers of the
   phase-1 LP over piecewise-constant u'' (min the largest violation sigma); int|F| is bounded from above
   exactly. A port of impossible_stop.py; nothing allocated, nothing global: the caller passes the workspace.
   cb_proof_certificate solves the LP with the core's bounded dual simplex (cb_lp_bounded.c: |q| <= a and
   sigma >= 0 as bounds, the multipliers of the rows and of the end conditions directly): at the planner's
   horizon of 20 periods (480 cells, 1920-2880 rows) 0.1-1.5 s, where the dense LP with the bounds as rows
   (cb_lp.c) took 18-41 s and HiGHS takes 1.3-2.7 s (benchmarks/results/proof_lp.json). The LP is degenerate:
   its multipliers are not unique, so the value may differ from HiGHS's (both are valid bounds); the verdicts
   and texts are the oracle's on the recorded proofs (tests/data/proof_lp_corpus.json). */
#ifndef CB_PROOF_H
#define CB_PROOF_H

#include <stddef.h>

#include "cb_braking.h"
#include "cb_status.h"

#define CB_PROOF_CELLS_PER_PERIOD 24  /* LP cells (and row times) per swing period */
#define CB_PROOF_SUBCELLS 8           /* the bound on int|F| splits every LP cell into this many pieces */
#define CB_PROOF_MARGIN 1e-9          /* relative: the certificate must hold by this much of its scale */
#define CB_PROOF_TEXT_SIZE 512        /* bytes enough for cb_no_shaped_stop's text */

/* The LP cells for `horizon` (s): max(8, ceil(24 horizon / P)), P = 2 pi / sqrt(g / L); 0 when horizon is not
   positive and finite or the cells would pass 1 << 20. */
int cb_proof_cells(const cb_rig *rig, double horizon);

/* Rows of the certificate's LP for `cells` cells: 2, 4 (rear limit), + 2 (v_max) blocks of `cells` rows. */
int cb_proof_rows_count(const cb_rig *rig, int cells);

/* Bytes of workspace cb_proof_certificate and cb_no_shaped_stop need (0 when cb_proof_cells is 0 or the size
   overflows). */
size_t cb_proof_work_size(const cb_rig *rig, double horizon);

/* The rows G q <= c over piecewise-constant q on `cells` cells edges[0 .. cells] (exact cell integrals of the
   kernels: u and x_p against X, -u and -x_p against R, +-u' against v_max), rows at the times s[0 .. cells),
   block by block (trolley, payload, rear trolley, rear payload, speed+, speed-): G rows x cells row-major,
   c: rows, kinds: rows x 3 (sign, payload?, speed?) of each row's kernel for the bound on int|F|. */
cb_status cb_proof_rows(const cb_rig *rig, const cb_state *start, double limit, int cells, const double *edges,
                        const double *s, double *G, double *c, double *kinds, char *reason, size_t reason_size);

/* An upper bound of int_0^T |F(tau)| dtau for multipliers lam (rows, of cb_proof_rows' rows, kinds: rows x 3)
   and nu (3): on cell j only rows with s_r >= its right end act, there F = A_s - A tau - Im(B e^{-iw tau})/w + C
   + nu_1 + nu_2 cos w tau - nu_3 sin w tau with |F'| <= |A| + |B| + w |nu_23|; on each of CB_PROOF_SUBCELLS
   pieces of width d, int|F| <= d (max |F| at its ends + Lambda d / 2). work: 5 cells doubles. */
cb_status cb_proof_abs_integral_bound(int rows, const double *lam, const double *nu, const double *kinds, int cells,
                                      const double *s, const double *edges, double omega, double *work,
                                      size_t work_size, double *bound, char *reason, size_t reason_size);

/* (proven value, phase-1 violation sigma*) into out[0], out[1]: value > 0 proves that no |u''| <= a_max on
   [0, horizon] from `start` reaches rest at `horizon` with -R <= u, x_p <= X at the row times and |u'| <= v_max
   (when set); without a rear limit the rows are u, x_p <= X only. When the LP is not solved to optimality
   (infeasible end conditions, or the bounded solver's failure) out = (-inf, NaN): no proof. work:
   cb_proof_work_size bytes, 8-byte aligned. */
cb_status cb_proof_certificate(const cb_rig *rig, const cb_state *start, double limit, double horizon, void *work,
                               size_t work_size, double out[2], char *reason, size_t reason_size);

/* Python's format(x, ".{precision}g") (precision >= 1, as the library's messages print numbers): shortest of
   fixed and scientific notation by the exponent after rounding, trailing zeros removed, a two-digit exponent
   at least, "nan", "inf", "-inf". CB_ENOSPACE when out (size bytes) is too small. */
cb_status cb_format_g(double x, int precision, char *out, size_t size);

/* The reason (UTF-8, impossible_stop.py's no_shaped_stop's text) for a proof with phase-1 violation `violation`:
   a_max, R and v_max as %g, the horizon as %.4g, X as %.6g, the violation as %.3g (cb_format_g: Python's
   format). CB_EINVAL (NULL), CB_ENOSPACE (text_size too small: text ""). */
cb_status cb_proof_reason(const cb_rig *rig, double limit, double horizon, double violation, char *text,
                          size_t text_size);

/* The reason (UTF-8, impossible_stop.py's no_shaped_stop) that no shaping stage of any family up to `horizon`
   meets the limits, when cb_proof_certificate proves it; else "". text: text_size bytes (CB_PROOF_TEXT_SIZE
   is enough). */
cb_status cb_no_shaped_stop(const cb_rig *rig, const cb_state *start, double limit, double horizon, void *work,
                            size_t work_size, char *text, size_t text_size, char *reason, size_t reason_size);

#endif
