/* The crane plant the CranePlant FMU steps (cranebrake/plant.py's model; SI units, x forward in the direction
   of travel): the trolley driven by its acceleration a, held over each step (zero-order hold), x' = v, v' = a;
   the pendulum payload
     linear:    theta'' = -(g/L) theta - c theta' + a/L,                 x_p = x - L theta,      v_p = v - L theta'
     nonlinear: theta'' = -(g/L) sin theta - c theta' + (a/L) cos theta, x_p = x - L sin theta,  v_p = v - L theta' cos theta
   (theta from the vertical, positive when the payload lags behind; c = damping in 1/s, not a ratio).
   The linear plant steps exactly with the matrix exponential of z' = M z, z = [x, v, theta, theta', a]
   (method.md §1); the nonlinear one is integrated by DOP853 (rtol 1e-12, atol 1e-14).
   Nothing is allocated and nothing is global: a cb_plant is the caller's. */
#ifndef CB_PLANT_H
#define CB_PLANT_H

#include <stddef.h>

#include "cb_status.h"

#define CB_PLANT_OUTPUTS 6 /* x_trolley, v_trolley, theta, dtheta, x_payload, v_payload */

typedef struct {
    double length, gravity, damping; /* L (m), g (m/s^2), c (1/s) */
    int nonlinear;                   /* 0: linear, 1: nonlinear */
    double x, v, theta, dtheta;      /* the state (m, m/s, rad, rad/s) */
    double time;                     /* s since cb_plant_init */
    double rows_h;                   /* the step of `rows` (0: none yet) */
    double rows[20];                 /* rows 0..3 of expm(M h), row-major */
    double outputs[CB_PLANT_OUTPUTS]; /* the outputs of the state, as cb_plant_outputs computes them,
                                         kept by cb_plant_init and cb_plant_advance (read by plant.py) */
} cb_plant;

/* Sets p's parameters and initial state after checking them (the schema's ranges: L and g in [1e-3, 1e3],
   damping >= 0, |theta0| <= pi/2, every value finite); CB_EINVAL naming the value otherwise. */
cb_status cb_plant_init(cb_plant *p, double length, double gravity, double damping, int nonlinear, double x0,
                        double v0, double theta0, double dtheta0, char *reason, size_t reason_size);

/* Advances p by h > 0 s with the trolley acceleration a held. CB_EINVAL (a or h not finite, h <= 0) or
   CB_EFAIL (the integration failed or the state became non-finite) leave p as it was. */
cb_status cb_plant_advance(cb_plant *p, double a, double h, char *reason, size_t reason_size);

/* The outputs in CB_PLANT_OUTPUTS order. */
void cb_plant_outputs(const cb_plant *p, double out[CB_PLANT_OUTPUTS]);

#endif
