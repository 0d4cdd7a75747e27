/*
 * fmu_instance: the part of a cranebrake FMU instance that does not depend on the FMI version.
 *
 * fmi2_python.c and fmi3_python.c are thin adapters from their standard's API to these functions: the
 * state machine's bookkeeping (which call is allowed in which state, the reason of an error/fatal state),
 * logging (errors always, the rest when logging is on and its category enabled), calling the Python
 * runtime (resources/cranebrake_fmu, loaded per resource folder under a unique module name by the
 * bootstrap below; fmi2_runtime.Runtime / fmi3_runtime.Runtime on the Python side) with the GIL taken
 * per call, pinning the library against dlclose, and (when it started the interpreter) running Python's
 * exit functions at exit(), so the planner's background thread stops before the process's libraries
 * are finalized under it.  Status numbers are those fmi2Status and
 * fmi3Status share (OK 0, Warning 1, Discard 2, Error 3, Fatal 4); value kinds are the neutral types of
 * fmu_src/fmi_table.py (Float64 0, Int32 1, Boolean 2).
 */
#ifndef CRANEBRAKE_FMU_INSTANCE_H
#define CRANEBRAKE_FMU_INSTANCE_H

#include <stddef.h>

#include "python_loader.h"

#ifndef MODEL_IDENTIFIER
#error "build with -DMODEL_IDENTIFIER=\"<modelIdentifier>\""
#endif
#ifndef MODEL_GUID
#error "build with -DMODEL_GUID=\"<guid or instantiationToken>\""
#endif

#define PACKAGE "cranebrake_fmu" /* resources/<PACKAGE>/__init__.py */

enum { STATUS_OK, STATUS_WARNING, STATUS_DISCARD, STATUS_ERROR, STATUS_FATAL };
enum { KIND_FLOAT64, KIND_INT32, KIND_BOOLEAN };

typedef enum { INSTANTIATED, INIT_MODE, STEP_MODE, TERMINATED, ERROR, FATAL } State;
#define IN(s) (1u << (s))
#define ANY_BUT_FATAL (IN(INSTANTIATED) | IN(INIT_MODE) | IN(STEP_MODE) | IN(TERMINATED) | IN(ERROR))
#define READABLE (IN(INIT_MODE) | IN(STEP_MODE) | IN(TERMINATED) | IN(ERROR))
#define WRITABLE (IN(INSTANTIATED) | IN(INIT_MODE) | IN(STEP_MODE))

typedef struct Core Core;

/* The standard's logger: hand one message to the importer (the gate is log_text's job). */
typedef void (*Emit)(const Core *c, int status, const char *category, const char *message);

struct Core {
    Emit emit;
    const char *const *state_names; /* the standard's name of each State, for messages */
    char *name;
    int logging_on;
    unsigned categories;      /* enabled log categories (bit i = LOG_CATEGORY[i]) */
    State state;
    double start_time, time;  /* time = last successful communication point */
    PyObject *runtime;        /* the Python side */
    PyObject *get, *set, *setup, *enter, *exit, *step, *terminate, *reset, *free;
    char reason[600];         /* why the instance is in the error/fatal state */
};

/* log categories declared in modelDescription.xml, in this bit order */
extern const char *const LOG_CATEGORY[];
extern const unsigned N_LOG_CATEGORIES;
#define ALL_CATEGORIES ((1u << N_LOG_CATEGORIES) - 1)
unsigned category_bit(const char *category);

void log_text(const Core *c, int status, const char *category, const char *message);

/* SetDebugLogging: logging on/off and the enabled categories (none given: all); an unknown one: Error. */
int set_debug_logging(Core *c, const char *function, int logging_on, size_t n, const char *const categories[]);
void log_format(const Core *c, int status, const char *fmt, ...) __attribute__((format(printf, 3, 4)));

/* Call `method(*args)` (Py_BuildValue format) with the GIL; its status (a Python failure: Fatal). */
int call_python(Core *c, const char *function, PyObject *method, const char *fmt, ...);

/* Is `function` allowed in the current state?  If not: logged, *status set, 1. */
int refused(Core *c, const char *function, unsigned allowed, int *status);

/* 0 if `folder` holds resources/<PACKAGE>/__init__.py (the path without trailing separators goes to
 * out); else -1 and why in err. */
int check_resources(const char *folder, char *out, size_t outlen, char *err, size_t errlen);

/* Start the Python side of `c` (name, logging, emit and state_names already set) from the resources
 * folder, with the runtime of FMI version `fmi_version`.  0, or -1 and why in err (nothing held). */
int start_runtime(Core *c, const char *resources, int fmi_version, char *err, size_t errlen);

/* Free the Python side (Runtime.free first, even after a fatal error) and the name. */
void stop_runtime(Core *c, const char *function);

/* get/set `n` values of `kind` through the runtime (state, NULL arrays checked; the state tells Python
 * whether fixed parameters may still be set). */
int get_values(Core *c, const char *function, int kind, const unsigned vr[], size_t n, void *value);
int set_values(Core *c, const char *function, int kind, const unsigned vr[], size_t n, const void *value);

/* A transition without arguments: refused outside `from`, else `method`, and `to` on OK/Warning. */
int transition(Core *c, const char *function, State from, PyObject *method, State to);

/* Exit initialization: step mode on success; the error state (only get, reset, free) on Error. */
int exit_initialization(Core *c, const char *function);

/* Reset: back to instantiated with start values. */
int reset_instance(Core *c, const char *function);

/* One communication step [t, t + h]: time advances on success; an Error leaves the instance as it was. */
int do_step(Core *c, const char *function, double t, double h);

/* A capability the FMU does not declare: Error, logged with `why`. */
int unsupported(Core *c, const char *function, const char *why);

#endif
