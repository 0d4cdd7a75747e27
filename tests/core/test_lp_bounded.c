/* The C core's bounded dual simplex (cranebrake/core/cb_lp_bounded.c) on its own: the stored LPs of
   tests/data/bounded_lp_corpus.txt (written by tests/make_bounded_lp_corpus.py with scipy's HiGHS answers) must
   give HiGHS's verdict, the objective within 1e-9 (relative), x within its bounds and rows to 1e-9, the
   multipliers lambda >= 0 and c + G^T lambda + A^T nu = the reduced costs; plus the API's failure statuses and
   its workspace bound (guard bytes after the workspace must stay). Usage: test_lp_bounded CORPUS.txt; prints one
   summary line, exit status 0 when every check holds. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cb_lp_bounded.h"

#define GUARD 64

static int failures = 0;

static void check(int ok, const char *what, int index)
{
    if (!ok) {
        ++failures;
        fprintf(stderr, "FAIL: %s (case %d)\n", what, index);
    }
}

static double *read_doubles(FILE *in, size_t count)
{
    double *v = malloc(sizeof(double) * (count ? count : 1));
    for (size_t i = 0; i < count; ++i)
        if (fscanf(in, "%lf", &v[i]) != 1) {
            fprintf(stderr, "corpus: a number is missing\n");
            exit(2);
        }
    return v;
}

static int read_int(FILE *in)
{
    int v;
    if (fscanf(in, "%d", &v) != 1) {
        fprintf(stderr, "corpus: an integer is missing\n");
        exit(2);
    }
    return v;
}

static cb_status solve_guarded(const cb_lpb_problem *lp, cb_lpb_result *result, char *reason, int index)
{
    size_t size = cb_lpb_workspace_size(lp->m, lp->n, lp->k);
    unsigned char *block = malloc(size + GUARD);
    memset(block + size, 0xA5, GUARD);
    cb_status status = cb_lpb_solve(lp, -1, block, size, result, reason, CB_REASON_SIZE);
    for (int i = 0; i < GUARD; ++i)
        check(block[size + i] == 0xA5, "the solver wrote past its workspace", index);
    free(block);
    return status;
}

static int corpus(const char *path)
{
    FILE *in = fopen(path, "r");
    if (in == NULL) {
        fprintf(stderr, "cannot open %s\n", path);
        exit(2);
    }
    int cases = read_int(in);
    for (int t = 0; t < cases; ++t) {
        int m = read_int(in), n = read_int(in), k = read_int(in);
        double *c = read_doubles(in, (size_t)n), *G = read_doubles(in, (size_t)m * n), *h = read_doubles(in, (size_t)m);
        double *A = read_doubles(in, (size_t)k * n), *b = read_doubles(in, (size_t)k);
        double *lo = read_doubles(in, (size_t)n), *up = read_doubles(in, (size_t)n);
        int status = read_int(in);
        double *objective = read_doubles(in, 1);
        double *x = malloc(sizeof(double) * (size_t)n), *lam = malloc(sizeof(double) * (size_t)(m + 1));
        double *nu = malloc(sizeof(double) * (size_t)(k + 1)), *red = malloc(sizeof(double) * (size_t)n);
        cb_lpb_problem lp = {m, n, k, c, G, h, A, b, lo, up};
        cb_lpb_result result = {-1, 0, 0, 0.0, x, lam, nu, red};
        char reason[CB_REASON_SIZE];
        check(solve_guarded(&lp, &result, reason, t) == CB_OK, "cb_lpb_solve's status", t);
        check(result.status == (status == 0 ? CB_LPB_OPTIMAL : CB_LPB_INFEASIBLE), "HiGHS's verdict", t);
        if (status == 0 && result.status == CB_LPB_OPTIMAL) {
            double scale = 1.0, cscale = 1.0, value = 0.0;
            for (int j = 0; j < n; ++j) {
                scale = fabs(x[j]) > scale ? fabs(x[j]) : scale;
                cscale = fabs(c[j]) > cscale ? fabs(c[j]) : cscale;
                value += c[j] * x[j];
            }
            check(fabs(value - *objective) <= 1e-9 * (fabs(*objective) > 1.0 ? fabs(*objective) : 1.0),
                  "the objective within 1e-9 of HiGHS's", t);
            check(fabs(result.objective - value) <= 1e-12 * (fabs(value) > 1.0 ? fabs(value) : 1.0),
                  "result.objective = c.x", t);
            for (int j = 0; j < n; ++j)
                check(x[j] >= lo[j] - 1e-9 * scale && x[j] <= up[j] + 1e-9 * scale, "x within its bounds", t);
            for (int i = 0; i < m; ++i) {
                double s = 0.0;
                for (int j = 0; j < n; ++j)
                    s += G[(size_t)i * n + j] * x[j];
                check(s - h[i] <= 1e-9 * scale, "G x <= h", t);
                check(lam[i] >= -1e-8 * cscale, "lambda >= 0", t);
            }
            for (int j = 0; j < n; ++j) {
                double r = c[j];
                for (int i = 0; i < m; ++i)
                    r += G[(size_t)i * n + j] * lam[i];
                for (int i = 0; i < k; ++i)
                    r += A[(size_t)i * n + j] * nu[i];
                check(fabs(r - red[j]) <= 1e-8 * cscale, "reduced = c + G^T lambda + A^T nu", t);
                int at_lower = x[j] - lo[j] <= 1e-9 * scale, at_upper = up[j] - x[j] <= 1e-9 * scale;
                check(at_lower || r <= 1e-8 * cscale, "reduced cost <= 0 off the lower bound", t);
                check(at_upper || r >= -1e-8 * cscale, "reduced cost >= 0 off the upper bound", t);
            }
        }
        free(c), free(G), free(h), free(A), free(b), free(lo), free(up), free(objective), free(x), free(lam), free(nu),
            free(red);
    }
    fclose(in);
    return cases;
}

/* The API: a tiny LP with a known answer, and the failure statuses with their reasons. */
static void api(void)
{
    double c[2] = {1.0, 1.0}, G[2] = {-1.0, -2.0}, h[1] = {-2.0}, lo[2] = {0.0, 0.0}, up[2] = {HUGE_VAL, 3.0};
    double x[2], lam[1], red[2];
    char reason[CB_REASON_SIZE];
    cb_lpb_problem lp = {1, 2, 0, c, G, h, NULL, NULL, lo, up};
    cb_lpb_result result = {-1, 0, 0, 0.0, x, lam, NULL, red};
    check(solve_guarded(&lp, &result, reason, -1) == CB_OK && result.status == CB_LPB_OPTIMAL
              && fabs(result.objective - 1.0) < 1e-12 && fabs(x[1] - 1.0) < 1e-12 && fabs(lam[0] - 0.5) < 1e-12,
          "min x + y s.t. x + 2 y >= 2, x, y >= 0: 1 at (0, 1), lambda 1/2", -1);
    double down[2] = {-1.0, 0.0};
    cb_lpb_problem open = {0, 2, 0, down, NULL, NULL, NULL, NULL, lo, NULL};
    check(solve_guarded(&open, &result, reason, -1) == CB_OK && result.status == CB_LPB_UNBOUNDED
              && strstr(reason, "unbounded") != NULL, "min -x, x >= 0: UNBOUNDED with a reason", -1);
    check(cb_lpb_solve(NULL, -1, NULL, 0, &result, reason, sizeof reason) == CB_EINVAL && reason[0] != '\0',
          "NULL problem: CB_EINVAL", -1);
    double block[4];
    check(cb_lpb_solve(&lp, -1, block, sizeof block, &result, reason, sizeof reason) == CB_ENOSPACE,
          "a workspace too small: CB_ENOSPACE", -1);
    check(cb_lpb_workspace_size(-1, 2, 0) == 0 && cb_lpb_workspace_size(1, 2, 3) == 0, "sizes out of range: 0", -1);
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: %s CORPUS.txt\n", argv[0]);
        return 2;
    }
    api();
    int cases = corpus(argv[1]);
    printf("%d LPs; %d failures\n", cases, failures);
    return failures != 0;
}
