/* The C core's LP (cranebrake/core/cb_lp.c) on its own: the captured LPs of tests/data/lp_corpus.txt
   (written by tests/make_lp_corpus.py with the pure-Python oracle's answers) must give the oracle's status
   and basis, x within 1e-9 (relative to max(1, |x|)); plus the API's failure statuses and its workspace
   bounds; and the rescue on the LPs of FAILED_CORPUS.txt (see rescued). Usage: test_lp CORPUS.txt
   [FAILED_CORPUS.txt]; prints one summary line, exit status 0 when every check holds. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cb_lp.h"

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

/* Solves lp in a workspace of exactly cb_lp_workspace_size bytes followed by guard bytes that must stay. */
static cb_status solve_guarded(const cb_lp_problem *lp, const cb_lp_bases *bases, int max_pivots,
                               cb_lp_result *result, char *reason, int index)
{
    size_t size = cb_lp_workspace_size(lp->m, lp->n, lp->k);
    unsigned char *block = malloc(size + GUARD);
    memset(block + size, 0xA5, GUARD);
    cb_status status = cb_lp_solve(lp, bases, max_pivots, block, size, result, reason, CB_REASON_SIZE);
    for (int i = 0; i < GUARD; ++i)
        check(block[size + i] == 0xA5, "the solver wrote past its workspace", index);
    free(block);
    return status;
}

static void corpus(const char *path, int *cases, int *same_pivots)
{
    FILE *in = fopen(path, "r");
    if (in == NULL) {
        fprintf(stderr, "cannot open %s\n", path);
        exit(2);
    }
    *cases = read_int(in);
    for (int t = 0; t < *cases; ++t) {
        int m = read_int(in), n = read_int(in), k = read_int(in), count = read_int(in), max_pivots = read_int(in);
        double *c = read_doubles(in, (size_t)n), *G = read_doubles(in, (size_t)m * n), *h = read_doubles(in, (size_t)m);
        double *A = read_doubles(in, (size_t)k * n), *b = read_doubles(in, (size_t)k);
        int *start = malloc(sizeof(int) * (size_t)(count + 1)), *rows = malloc(sizeof(int) * (size_t)(count * n + 1));
        start[0] = 0;
        for (int i = 0; i < count; ++i) {
            int len = read_int(in);
            for (int j = 0; j < len; ++j)
                rows[start[i] + j] = read_int(in);
            start[i + 1] = start[i] + len;
        }
        int status = read_int(in), pivots = read_int(in), basis_size = read_int(in);
        int *basis = malloc(sizeof(int) * (size_t)(basis_size + 1));
        for (int i = 0; i < basis_size; ++i)
            basis[i] = read_int(in);
        double *x = read_doubles(in, (size_t)n), *got_x = malloc(sizeof(double) * (size_t)n);
        int *got_basis = malloc(sizeof(int) * (size_t)n);
        cb_lp_problem lp = {m, n, k, c, G, h, A, b};
        cb_lp_bases bases = {count, start, rows};
        cb_lp_result result = {-1, -1, -1, got_x, got_basis, -1};
        char reason[CB_REASON_SIZE];
        check(solve_guarded(&lp, &bases, max_pivots, &result, reason, t) == CB_OK, "cb_lp_solve's status", t);
        check(result.status == status, "the oracle's verdict", t);
        check(result.basis_size == basis_size, "the basis size", t);
        for (int i = 0; i < basis_size && result.basis_size == basis_size; ++i)
            check(got_basis[i] == basis[i], "the oracle's basis", t);
        if (status == CB_LP_OPTIMAL && result.status == CB_LP_OPTIMAL) {
            double scale = 1.0, worst = 0.0;
            for (int i = 0; i < n; ++i) {
                scale = fabs(x[i]) > scale ? fabs(x[i]) : scale;
                worst = fabs(got_x[i] - x[i]) > worst ? fabs(got_x[i] - x[i]) : worst;
            }
            check(worst <= 1e-9 * scale, "x within 1e-9 of the oracle's", t);
        }
        *same_pivots += result.pivots == pivots;
        free(c), free(G), free(h), free(A), free(b), free(start), free(rows), free(basis), free(x), free(got_x),
            free(got_basis);
    }
    fclose(in);
}

/* The LPs dense_lp.py's path fails on (tests/data/failed_lp_corpus.txt, by tests/make_failed_lp_corpus.py: the
   poly-8/12 shaping LPs of the recorded requests, with the exact optimum of a certified optimal basis): the
   rescue must run and reach OPTIMAL with the objective within 1e-9 (relative) of the exact one. */
static int rescued(const char *path)
{
    FILE *in = fopen(path, "r");
    if (in == NULL) {
        fprintf(stderr, "cannot open %s\n", path);
        exit(2);
    }
    int cases = read_int(in);
    for (int t = 0; t < cases; ++t) {
        int m = read_int(in), n = read_int(in), k = read_int(in), count = read_int(in), max_pivots = read_int(in);
        double *c = read_doubles(in, (size_t)n), *G = read_doubles(in, (size_t)m * n), *h = read_doubles(in, (size_t)m);
        double *A = read_doubles(in, (size_t)k * n), *b = read_doubles(in, (size_t)k);
        int *start = malloc(sizeof(int) * (size_t)(count + 1)), *rows = malloc(sizeof(int) * (size_t)(count * n + 1));
        start[0] = 0;
        for (int i = 0; i < count; ++i) {
            int len = read_int(in);
            for (int j = 0; j < len; ++j)
                rows[start[i] + j] = read_int(in);
            start[i + 1] = start[i] + len;
        }
        int status = read_int(in);
        (void)read_int(in), (void)read_int(in); /* pivots, basis size (none stored) */
        double *exact = read_doubles(in, (size_t)n), *got_x = malloc(sizeof(double) * (size_t)n);
        int *got_basis = malloc(sizeof(int) * (size_t)n);
        cb_lp_problem lp = {m, n, k, c, G, h, A, b};
        cb_lp_bases bases = {count, start, rows};
        cb_lp_result result = {-1, -1, -1, got_x, got_basis, -1};
        char reason[CB_REASON_SIZE];
        check(solve_guarded(&lp, &bases, max_pivots, &result, reason, 1000 + t) == CB_OK, "cb_lp_solve's status",
              1000 + t);
        check(status == CB_LP_OPTIMAL && result.status == CB_LP_OPTIMAL, "the rescue reaches the optimum", 1000 + t);
        check(result.preconditioned == 1, "the rescue ran", 1000 + t);
        if (result.status == CB_LP_OPTIMAL) {
            double value = 0.0;
            for (int i = 0; i < n; ++i)
                value += c[i] * got_x[i];
            check(fabs(value - exact[0]) <= 1e-9 * fabs(exact[0]), "the objective within 1e-9 of the exact optimum",
                  1000 + t);
        }
        free(c), free(G), free(h), free(A), free(b), free(start), free(rows), free(exact), free(got_x), free(got_basis);
    }
    fclose(in);
    return cases;
}

/* The API: tiny LPs with known answers, and every failure status with its reason. */
static void api(void)
{
    double c_down[1] = {-1.0}, c_up[1] = {1.0}, G[1] = {1.0}, h[1] = {1.0}, x[2];
    int basis[2];
    char reason[CB_REASON_SIZE];
    cb_lp_result result = {-1, -1, -1, x, basis, -1};
    cb_lp_problem down = {1, 1, 0, c_down, G, h, NULL, NULL}, up = {1, 1, 0, c_up, G, h, NULL, NULL};
    check(solve_guarded(&down, NULL, -1, &result, reason, -1) == CB_OK && result.status == CB_LP_OPTIMAL
              && fabs(x[0] - 1.0) < 1e-15 && result.basis_size == 1 && basis[0] == 0 && reason[0] == '\0',
          "min -x s.t. x <= 1 is x = 1", -1);
    check(solve_guarded(&up, NULL, -1, &result, reason, -1) == CB_OK && result.status == CB_LP_FAILED
              && strstr(reason, "box row") != NULL, "min x s.t. x <= 1 is unbounded: FAILED with a reason", -1);
    /* x1 = x0 and x1 = x0 again: rank deficient */
    double c2[2] = {1.0, 1.0}, G2[2] = {-1.0, 0.0}, h2[1] = {0.0}, A2[4] = {1.0, -1.0, 1.0, -1.0}, b2[2] = {0.0, 0.0};
    cb_lp_problem twice = {1, 2, 2, c2, G2, h2, A2, b2};
    check(solve_guarded(&twice, NULL, -1, &result, reason, -1) == CB_OK && result.status == CB_LP_FAILED
              && strstr(reason, "rank deficient") != NULL, "rank-deficient equalities: FAILED", -1);
    /* x0 = x1, -x0 <= 0 and x0 <= -1: infeasible (a Farkas ray) */
    double G3[4] = {-1.0, 0.0, 1.0, 0.0}, h3[2] = {0.0, -1.0}, A3[2] = {1.0, -1.0}, b3[1] = {0.0};
    cb_lp_problem empty = {2, 2, 1, c2, G3, h3, A3, b3};
    check(solve_guarded(&empty, NULL, -1, &result, reason, -1) == CB_OK && result.status == CB_LP_INFEASIBLE,
          "an empty polyhedron: INFEASIBLE", -1);
    double block[64];
    check(cb_lp_solve(&down, NULL, -1, block, 8, &result, reason, CB_REASON_SIZE) == CB_ENOSPACE
              && strstr(reason, "workspace") != NULL, "a small workspace: CB_ENOSPACE", -1);
    check(cb_lp_solve(&down, NULL, -1, (char *)block + 1, sizeof block - 8, &result, reason, CB_REASON_SIZE)
              == CB_ENOSPACE, "a misaligned workspace: CB_ENOSPACE", -1);
    cb_lp_problem bad = {1, 0, 0, c_down, G, h, NULL, NULL};
    check(cb_lp_solve(&bad, NULL, -1, block, sizeof block, &result, reason, CB_REASON_SIZE) == CB_EINVAL,
          "n = 0: CB_EINVAL", -1);
    char tiny[8];
    check(cb_lp_solve(NULL, NULL, -1, block, sizeof block, &result, tiny, sizeof tiny) == CB_EINVAL
              && strlen(tiny) == sizeof tiny - 1, "a NULL problem: CB_EINVAL, the reason truncated to its buffer", -1);
    check(cb_lp_workspace_size(-1, 1, 0) == 0 && cb_lp_workspace_size(1, 0, 0) == 0, "bad sizes: 0 bytes", -1);
    /* a warm start naming a row twice, or out of range, is skipped (the cold start decides) */
    int start[3] = {0, 1, 2}, rows[2] = {5, 0};
    cb_lp_bases candidates = {2, start, rows};
    check(solve_guarded(&down, &candidates, -1, &result, reason, -1) == CB_OK && result.status == CB_LP_OPTIMAL
              && result.pivots == 0 && basis[0] == 0, "a valid warm basis after an invalid one: no pivot", -1);
}

int main(int argc, char **argv)
{
    int cases = 0, same_pivots = 0, rescues = 0;
    if (argc != 2 && argc != 3) {
        fprintf(stderr, "usage: %s CORPUS.txt [FAILED_CORPUS.txt]\n", argv[0]);
        return 2;
    }
    api();
    corpus(argv[1], &cases, &same_pivots);
    if (argc == 3)
        rescues = rescued(argv[2]);
    printf("%d corpus LPs, %d with the oracle's pivot count, %d rescued; %d failures\n", cases, same_pivots, rescues,
           failures);
    return failures != 0;
}
