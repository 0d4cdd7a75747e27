/* numpy's union1d and linspace for the exchange's grids (cb_grid.h, docs/method.md §5). */
#include "cb_grid.h"

/* the heap's sift-down: the larger child up until x[root] is at least both children */
static void sift(double *x, int root, int n)
{
    for (;;) {
        int child = 2 * root + 1;
        double t;
        if (child >= n)
            return;
        if (child + 1 < n && x[child + 1] > x[child])
            ++child;
        if (!(x[child] > x[root]))
            return;
        t = x[root];
        x[root] = x[child];
        x[child] = t;
        root = child;
    }
}

void cb_sort(double *x, int n)
{
    for (int i = n / 2 - 1; i >= 0; --i)
        sift(x, i, n);
    for (int end = n - 1; end > 0; --end) {
        double t = x[0];
        x[0] = x[end];
        x[end] = t;
        sift(x, 0, end);
    }
}

int cb_union(const double *a, int na, const double *b, int nb, double *out)
{
    int count = 0;
    for (int i = 0; i < na; ++i)
        out[i] = a[i];
    for (int j = 0; j < nb; ++j)
        out[na + j] = b[j];
    cb_sort(out, na + nb);
    for (int i = 0; i < na + nb; ++i)
        if (count == 0 || out[i] != out[count - 1])
            out[count++] = out[i];
    return count;
}

void cb_linspace(double start, double stop, int num, double *out)
{
    double step;
    if (num < 1)
        return;
    if (num == 1) {
        out[0] = start;
        return;
    }
    step = (stop - start) / (num - 1);
    for (int i = 0; i < num; ++i)
        out[i] = i * step + start;
    out[num - 1] = stop;
}
