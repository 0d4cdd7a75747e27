/*
 * CranePlant's native model: the trolley and pendulum payload of the C core (cranebrake/core/cb_plant.h;
 * method.md §1: the linear plant stepped exactly by the matrix exponential, the nonlinear one by DOP853),
 * driven by the acceleration input a_trolley held over each communication step (zero-order hold).
 * The variables (config.h, variables.c) are generated from fmu_src/CranePlant.py's VARIABLES.
 */
#include <math.h>

#include "cb_plant.h"
#include "model.h"

typedef struct {
    cb_plant plant;
} Data;

size_t model_data_size(void) { return sizeof(Data); }

/* The outputs x_trolley, v_trolley, theta, dtheta, x_payload, v_payload (cb_plant_outputs' order). */
static void publish(const cb_plant *p, Values *v)
{
    double out[CB_PLANT_OUTPUTS];
    cb_plant_outputs(p, out);
    v->real[VR_x_trolley] = out[0];
    v->real[VR_v_trolley] = out[1];
    v->real[VR_theta] = out[2];
    v->real[VR_dtheta] = out[3];
    v->real[VR_x_payload] = out[4];
    v->real[VR_v_payload] = out[5];
}

/* The plant of the parameters (cb_plant_init checks them again: the schema's ranges, method.md §1). */
int model_start(void *data, Values *v, double start_time, const Core *log, char *reason, size_t reason_size)
{
    (void)start_time; (void)log;
    Data *d = data;
    cb_status s = cb_plant_init(&d->plant, v->real[VR_L], v->real[VR_g], v->real[VR_damping], v->boolean[VR_nonlinear],
                                v->real[VR_x0], v->real[VR_v0], v->real[VR_theta0], v->real[VR_dtheta0], reason,
                                reason_size);
    if (s != CB_OK) return -1;
    publish(&d->plant, v);
    return 0;
}

/* One step of h s with a_trolley held (method.md §1); a failed step leaves the plant and the outputs as they were. */
int model_step(void *data, Values *v, double t, double h, const Core *log, char *reason, size_t reason_size)
{
    (void)t; (void)log;
    Data *d = data;
    if (cb_plant_advance(&d->plant, v->real[VR_a_trolley], h, reason, reason_size) != CB_OK) return -1;
    publish(&d->plant, v);
    return 0;
}

/* No output depends on the input directly: each is the state after the last step. */
int model_read(void *data, Values *v, double t, const unsigned vr[], size_t n, const Core *log, char *reason,
               size_t reason_size)
{
    (void)data; (void)v; (void)t; (void)vr; (void)n; (void)log; (void)reason; (void)reason_size;
    return 0;
}

void model_release(void *data) { (void)data; }
