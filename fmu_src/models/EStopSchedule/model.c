/*
 * EStopSchedule's native model: the Boolean output e_stop = (time >= e_stop_time), evaluated at each
 * communication point: at exit initialization for the start time, and after each fmi2DoStep/fmi3DoStep for
 * the step's end t + h (so a master that reads e_stop at t_k after the step to t_k sees t_k >= e_stop_time).
 * The variables (config.h, variables.c) are generated from fmu_src/EStopSchedule.py's VARIABLES.
 */
#include "model.h"

size_t model_data_size(void) { return 0; }

int model_start(void *data, Values *v, double start_time, const Core *log, char *reason, size_t reason_size)
{
    (void)data; (void)log; (void)reason; (void)reason_size;
    v->boolean[VR_e_stop] = start_time >= v->real[VR_e_stop_time];
    return 0;
}

int model_step(void *data, Values *v, double t, double h, const Core *log, char *reason, size_t reason_size)
{
    (void)data; (void)log; (void)reason; (void)reason_size;
    v->boolean[VR_e_stop] = t + h >= v->real[VR_e_stop_time];
    return 0;
}

/* e_stop has no input: nothing to do when it is read. */
int model_read(void *data, Values *v, double t, const unsigned vr[], size_t n, const Core *log, char *reason,
               size_t reason_size)
{
    (void)data; (void)v; (void)t; (void)vr; (void)n; (void)log; (void)reason; (void)reason_size;
    return 0;
}

void model_release(void *data) { (void)data; }
