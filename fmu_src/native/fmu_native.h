/*
 * fmu_native: the FMI-version-free part of a native (pure C) cranebrake FMU instance.
 *
 * fmi2_native.c and fmi3_native.c are thin adapters from their standard's API to these functions; a model
 * is a model.c (model.h) plus the variable table build_fmu.py generates from the model's VARIABLES
 * (config.h: identifier, token, value references; variables.c: the table). This file owns:
 *   - the state machine: instantiated -> initialization mode -> step -> terminated; error; fatal;
 *   - logging: errors always reach the importer's logger, the rest when logging is on and the category enabled;
 *   - the status contract of docs/importing.md: a value that is not finite or outside the variable's
 *     [min, max], a variable that may not be set now, an unknown value reference or one of another type:
 *     Error naming the variable and the value, nothing taken (all values of a call or none); the parameters
 *     checked again at exit initialization; a communication step size that is not finite and > 0, or a
 *     step the model cannot take: Error, the instance unchanged; outputs are never NaN (a model step that
 *     fails publishes nothing).
 * Nothing is allocated after instantiation (the instance and the model's data are allocated there), there
 * are no threads and no global mutable state.
 */
#ifndef CRANEBRAKE_FMU_NATIVE_H
#define CRANEBRAKE_FMU_NATIVE_H

#include <stddef.h>

#include "config.h"

enum { STATUS_OK, STATUS_WARNING, STATUS_DISCARD, STATUS_ERROR, STATUS_FATAL };
enum { KIND_FLOAT64, KIND_INT32, KIND_BOOLEAN };
enum { CAUSALITY_PARAMETER, CAUSALITY_INPUT, CAUSALITY_OUTPUT, CAUSALITY_LOCAL };

/* One row of the variable table (variables.c, generated; value reference = position). */
typedef struct {
    const char *name;
    int kind;          /* KIND_* */
    int causality;     /* CAUSALITY_* */
    int fixed;         /* a fixed parameter: set only before exit initialization */
    int has_min, has_max;
    double min, max;   /* Float64 and Int32 */
    double start;      /* Float64, Int32 (as a double), Boolean (0/1) */
} Variable;

extern const Variable VARIABLES[N_VARIABLES];

typedef enum { INSTANTIATED, INIT_MODE, STEP_MODE, TERMINATED, ERROR, FATAL } State;
#define IN(s) (1u << (s))
#define ANY_BUT_FATAL (IN(INSTANTIATED) | IN(INIT_MODE) | IN(STEP_MODE) | IN(TERMINATED) | IN(ERROR))
#define READABLE (IN(INIT_MODE) | IN(STEP_MODE) | IN(TERMINATED) | IN(ERROR))
#define WRITABLE (IN(INSTANTIATED) | IN(INIT_MODE) | IN(STEP_MODE))

/* The values of every variable, indexed by value reference (only the slot of the variable's kind is used). */
typedef struct {
    double real[N_VARIABLES];
    int integer[N_VARIABLES];
    int boolean[N_VARIABLES];
} Values;

typedef struct Core Core;
typedef void (*Emit)(const Core *c, int status, const char *category, const char *message);

struct Core {
    Emit emit;                      /* the standard's logger: hand one message to the importer */
    const char *prefix;             /* "fmi2" or "fmi3" (messages) */
    const char *const *kind_names;  /* the standard's name of each KIND_* ("Real", ...) */
    const char *const *state_names; /* the standard's name of each State */
    int c_bool;                     /* Booleans are C bool (FMI 3.0), else int (FMI 2.0) */
    int has_time;                   /* the FMI 3.0 independent variable `time` at value reference N_VARIABLES */
    char name[128];                 /* the instance name (truncated) */
    int logging_on;
    unsigned categories;            /* enabled log categories (bit i = LOG_CATEGORY[i]) */
    State state;
    double start_time, time;        /* time = the last successful communication point */
    Values values;
    void *model;                    /* the model's data (model_data_size() bytes, zeroed at reset) */
    char reason[600];               /* why the instance is in the error/fatal state */
};

extern const char *const LOG_CATEGORY[];
extern const unsigned N_LOG_CATEGORIES;
#define ALL_CATEGORIES ((1u << N_LOG_CATEGORIES) - 1)

/* Writes `x` as Python's repr writes a float (shortest round trip: 0.5, -1.0, 1e-05, inf, nan). */
void format_real(char *out, size_t size, double x);

void log_text(const Core *c, int status, const char *category, const char *message);
void log_format(const Core *c, int status, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* Fill a new instance (zeroed by the caller, emit/prefix/... set): start values, state instantiated. */
void core_init(Core *c, const char *name, int logging_on, void *model_data);

/* Is `function` allowed in the current state?  If not: logged, *status set, 1. */
int refused(Core *c, const char *function, unsigned allowed, int *status);
int set_debug_logging(Core *c, const char *function, int logging_on, size_t n, const char *const categories[]);

/* get/set n values of `kind`; value points at the standard's array of that kind (double, int32, int/bool). */
int get_values(Core *c, const char *function, int kind, const unsigned vr[], size_t n, void *value);
int set_values(Core *c, const char *function, int kind, const unsigned vr[], size_t n, const void *value);

int setup_experiment(Core *c, const char *function, double start_time);
int enter_initialization(Core *c, const char *function);
int exit_initialization(Core *c, const char *function);
int do_step(Core *c, const char *function, double t, double h);
int terminate_instance(Core *c, const char *function);
int reset_instance(Core *c, const char *function);
int unsupported(Core *c, const char *function, const char *why);
/* What the model holds beyond its data (model_release); the adapter then frees the data and the instance. */
void free_instance(Core *c);

#endif
