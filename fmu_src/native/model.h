/*
 * model.h: what a native model (fmu_src/models/<Model>/model.c) gives the version-free instance
 * (fmu_native.c). The instance has checked every value against the variable table (finite, [min, max],
 * causality) before a model function sees it; `values` holds every variable by value reference.
 * A model writes its outputs into `values` only when the call succeeds, so an Error leaves them as they were.
 * The functions return 0, or -1 with why in reason (the instance logs it and returns Error).
 */
#ifndef CRANEBRAKE_FMU_MODEL_H
#define CRANEBRAKE_FMU_MODEL_H

#include <stddef.h>

#include "fmu_native.h"

/* The size of the model's data (allocated, zeroed, by the instance at instantiation and zeroed at reset). */
size_t model_data_size(void);

/* Exit initialization: build the model from the parameters in `values` at start_time; publish the outputs.
   The only place a model may allocate (model_release gives it back). `log`: the instance, for log_text. */
int model_start(void *data, Values *values, double start_time, const Core *log, char *reason, size_t reason_size);

/* One communication step [t, t + h] (h finite and > 0, inputs in `values`); publish the outputs at t + h. */
int model_step(void *data, Values *values, double t, double h, const Core *log, char *reason, size_t reason_size);

/* Before the outputs vr[0 .. n) are read at the communication point t (step mode only): publish those that
   depend on the inputs set since (direct feedthrough). */
int model_read(void *data, Values *values, double t, const unsigned vr[], size_t n, const Core *log, char *reason,
               size_t reason_size);

/* Give back what model_start allocated (at reset and at free; also after a failed or no model_start). */
void model_release(void *data);

#endif
