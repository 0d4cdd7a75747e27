/* The C unit tests' one check (tests/core/test_*.c): counts every check and every failure, printing what failed;
   each test's main prints "%d checks; %d failures" and returns nonzero on a failure (built and run, also under
   valgrind, by tests/helpers.py's build_core_test and run_under_valgrind). */
#ifndef CB_TEST_CHECK_H
#define CB_TEST_CHECK_H

#include <stdio.h>

static int failures = 0, checks = 0;

static void check(int ok, const char *what)
{
    ++checks;
    if (!ok) {
        ++failures;
        fprintf(stderr, "FAIL: %s\n", what);
    }
}

#endif
