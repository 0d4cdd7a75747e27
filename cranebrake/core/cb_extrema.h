/* The exact extrema of a cb_response (docs/method.md §5, "checked against the exact extrema of the
   closed-form response"): the payload's maxima on a dense grid refined by safeguarded Newton on x_p'
   (x_p'' = g theta), the trolley's at the breaks and the real roots of u', u'' and u' at the breaks and the
   real roots of their derivatives. A port of extrema.py; nothing allocated, nothing global. */
#ifndef CB_EXTREMA_H
#define CB_EXTREMA_H

#include "cb_response.h"
#include "cb_status.h"

#define CB_POINTS_PER_PERIOD 32 /* the payload grid's points per swing period */
#define CB_PEAK_TOL 1e-14       /* m: a payload maximum is refined until it is exact to this */
#define CB_MAX_POLY 33          /* coefficients of a polynomial whose roots are searched (order <= 32) */
#define CB_PAYLOAD 0            /* `which` of cb_position_peaks */
#define CB_TROLLEY 1

/* The payload grid of method.md §5: every break b_m plus b_m + j d_m / n_m for 0 < j < n_m,
   n_m = max(1, ceil(d_m per_period / period)). Writes min(count, capacity) times and the count; CB_ENOSPACE
   when capacity < count. */
cb_status cb_dense_times(int segments, const double *breaks, double period, int per_period, int capacity,
                         double *times, int *count, char *reason, size_t reason_size);

/* The real roots in (0, dur) where sum_k c[k] tau^k (len coefficients, len <= CB_MAX_POLY) changes sign, in
   increasing order: closed form up to degree 2, above it one bracketed root between consecutive roots of the
   derivative. roots needs len - 1 doubles; returns how many were written. */
int cb_roots_inside(const double *c, int len, double dur, double *roots);

/* The candidate maxima of the payload (CB_PAYLOAD) or trolley (CB_TROLLEY) position (method.md §5):
   candidates[0] = the largest grid point (payload) or break (trolley), then every refined local maximum of
   the payload or the trolley at every root of u', as (value, time) pairs; best = the largest (the first of
   equals). Writes min(count, capacity) pairs and the count; CB_ENOSPACE when capacity < count (best is
   written all the same: capacity 0 asks for best alone). */
cb_status cb_position_peaks(const cb_response *r, double period, int which, int capacity, double *candidates,
                            int *count, double best[2], char *reason, size_t reason_size);

/* (max |u''|, its time) over the segments and the times of every local extremum of u'' inside them (roots
   of u''' where u'' has degree >= 2): inside needs segments * (order - 2) doubles (none for order <= 2). */
cb_status cb_acceleration_extrema(const cb_response *r, double best[2], double *inside, int *count, char *reason,
                                  size_t reason_size);

/* out = (max |u'|, its time, min u', its time) over the breaks and the sign changes of u'' inside segments. */
cb_status cb_velocity_extrema(const cb_response *r, double out[4], char *reason, size_t reason_size);

#endif
