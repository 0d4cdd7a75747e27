/* Sorted time grids of the shaping LP (docs/method.md §5: the exchange's points): numpy's union1d (sort, then
   exact duplicates removed) and linspace (start + i step, the last point stop exactly), so that the core's
   grids equal exchange.py's bit for bit. Nothing allocated, nothing global. */
#ifndef CB_GRID_H
#define CB_GRID_H

/* Sorts x[0 .. n) increasing in place (heapsort; NaN-free input). */
void cb_sort(double *x, int n);

/* numpy's union1d of a (na values) and b (nb values), both in any order, into out (na + nb room; out may not
   overlap a or b): a and b concatenated, sorted, exact duplicates removed. Returns the count. */
int cb_union(const double *a, int na, const double *b, int nb, double *out);

/* numpy's linspace(start, stop, num): out[i] = i * ((stop - start) / (num - 1)) + start, out[num - 1] = stop. */
void cb_linspace(double start, double stop, int num, double *out);

#endif
