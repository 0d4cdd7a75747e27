/*
 * fmi2_python.c: the FMI 2.0 co-simulation API of a cranebrake FMU, over an embedded CPython.
 *
 * Built by build_fmu.py once per FMU with -DMODEL_IDENTIFIER="..." -DMODEL_GUID="..." into
 * binaries/linux64/<MODEL_IDENTIFIER>.so (only the fmi2* functions are exported; linked with -ldl only,
 * python_loader.c finds libpython at run time).
 *
 * This file owns the FMI 2.0 state machine (instantiated -> initialization mode -> step complete ->
 * terminated; error; fatal) and the status contract of docs/importing.md; the model lives in Python:
 * resources/cranebrake_fmu/ is loaded per instance under a unique module name and its runtime object
 * is called with plain integers (kind, value-reference array address, count, value array address) and
 * returns an fmi2Status.  Python logs through log_trampoline().  The GIL is taken per call and never
 * held between calls; the interpreter is never finalised and this library pins itself against
 * dlclose (Python objects hold the address of log_trampoline).  When this library started the
 * interpreter, exit() first runs Python's exit functions (atexit_python): a Python thread still
 * running when the process's libraries run their finalizers crashes the host.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "fmi2Functions.h"
#include "python_loader.h"

#ifndef MODEL_IDENTIFIER
#error "build with -DMODEL_IDENTIFIER=\"<modelIdentifier>\""
#endif
#ifndef MODEL_GUID
#error "build with -DMODEL_GUID=\"<guid>\""
#endif

#define PACKAGE "cranebrake_fmu" /* resources/<PACKAGE>/__init__.py */
#define Py_file_input 257

typedef enum { INSTANTIATED, INIT_MODE, STEP_COMPLETE, TERMINATED, ERROR, FATAL } State;
static const char *const STATE_NAME[] = {"instantiated", "initialization mode", "step complete",
                                         "terminated", "error", "fatal"};
#define IN(s) (1u << (s))
#define ANY_BUT_FATAL (IN(INSTANTIATED) | IN(INIT_MODE) | IN(STEP_COMPLETE) | IN(TERMINATED) | IN(ERROR))
#define READABLE (IN(INIT_MODE) | IN(STEP_COMPLETE) | IN(TERMINATED) | IN(ERROR))
#define WRITABLE (IN(INSTANTIATED) | IN(INIT_MODE) | IN(STEP_COMPLETE))

/* value kinds, as the Python runtime numbers them */
enum { REAL, INTEGER, BOOLEAN };

/* log categories declared in modelDescription.xml, in this bit order */
static const char *const CATEGORY[] = {"logStatusWarning", "logStatusDiscard", "logStatusError",
                                       "logStatusFatal", "logAll"};
#define N_CATEGORIES (sizeof CATEGORY / sizeof *CATEGORY)
#define ALL_CATEGORIES ((1u << N_CATEGORIES) - 1)

typedef struct {
    fmi2CallbackFunctions cb;
    char *name;
    int logging_on;
    unsigned categories;      /* enabled categories (bit i = CATEGORY[i]) */
    State state;
    double start_time, time;  /* time = last successful communication point */
    PyObject *runtime;        /* the Python side (fmi2_runtime.Runtime) */
    PyObject *get, *set, *setup, *enter, *exit, *step, *terminate, *reset, *free;
    char reason[600];         /* why the instance is in the error/fatal state */
} Instance;

/* ------------------------------------------------------------------------------------- logging */
static unsigned category_bit(const char *category)
{
    for (unsigned i = 0; i < N_CATEGORIES; i++)
        if (category && strcmp(category, CATEGORY[i]) == 0) return 1u << i;
    return 0;
}

/* Errors (status >= fmi2Error) always reach the logger; the rest only with logging on and the
 * category (or logAll) enabled. */
static void log_text(const Instance *c, fmi2Status status, const char *category, const char *message)
{
    if (!c->cb.logger) return;
    if (status < fmi2Error &&
        !(c->logging_on && (c->categories & (category_bit(category) | category_bit("logAll")))))
        return;
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, "%s", message);
}

static void logf_(const Instance *c, fmi2Status status, const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    log_text(c, status, status >= fmi2Fatal ? "logStatusFatal" : status >= fmi2Error ? "logStatusError"
                        : status == fmi2Warning ? "logStatusWarning" : "logAll", buf);
}

/* Python's log(instance, status, category, message): the address is handed to the runtime. */
static void log_trampoline(void *instance, int status, const char *category, const char *message)
{
    log_text((const Instance *)instance, (fmi2Status)status, category, message ? message : "");
}

/* ------------------------------------------------------------------------------ calling Python */
/* Call `method(*args)` (args from Py_BuildValue's format) with the GIL; returns its int status.  A
 * Python exception here means the runtime itself is broken: fmi2Fatal. */
static fmi2Status call(Instance *c, const char *function, PyObject *method, const char *fmt, ...)
{
    PyGILState_STATE gil = py.GILStateEnsure();
    va_list ap;
    va_start(ap, fmt);
    PyObject *args = py.VaBuildValue(fmt, ap);
    va_end(ap);
    PyObject *result = args ? py.CallObject(method, args) : NULL;
    long status = result ? py.LongAsLong(result) : -1;
    int broken = status < fmi2OK || status > fmi2Pending || py.ErrOccurred();
    if (broken) {
        char text[512] = "no exception";
        if (py.ErrOccurred()) py_error_text(text, sizeof text);
        snprintf(c->reason, sizeof c->reason, "%s: the embedded Python runtime failed: %s", function, text);
        status = fmi2Fatal;
    } else if (status == fmi2Fatal) {      /* the runtime caught an unexpected exception and logged it */
        snprintf(c->reason, sizeof c->reason, "%s: unexpected exception in the model (see the log)", function);
    }
    if (result) py.DecRef(result);
    if (args) py.DecRef(args);
    py.GILStateRelease(gil);
    if (broken) logf_(c, fmi2Fatal, "%s", c->reason);
    if (status == fmi2Fatal) c->state = FATAL;
    return (fmi2Status)status;
}

/* Is `function` allowed now?  If not, log why and return the status to hand back. */
static int refused(Instance *c, const char *function, unsigned allowed, fmi2Status *status)
{
    if (!c) return *status = fmi2Error, 1;
    if (c->state == FATAL && !(allowed & IN(FATAL))) {
        logf_(c, fmi2Fatal, "%s: instance %s is unusable after a fatal error (%s)", function, c->name,
              c->reason);
        return *status = fmi2Fatal, 1;
    }
    if (allowed & IN(c->state)) return 0;
    char states[200] = "";
    for (int s = INSTANTIATED; s <= FATAL; s++)
        if (allowed & IN(s))
            snprintf(states + strlen(states), sizeof states - strlen(states), "%s%s", *states ? ", " : "",
                     STATE_NAME[s]);
    logf_(c, fmi2Error, "%s called in state %s (allowed in: %s)%s%s%s", function, STATE_NAME[c->state],
          states, c->state == ERROR ? " [error since: " : "", c->state == ERROR ? c->reason : "",
          c->state == ERROR ? "]" : "");
    return *status = fmi2Error, 1;
}

/* ------------------------------------------------------------------------------- instantiation */
/* Instantiate failures go to the logger (whatever loggingOn is) and to stderr. */
static void instantiate_failed(const fmi2CallbackFunctions *cb, const char *name, const char *fmt, ...)
{
    char buf[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    fprintf(stderr, "%s: fmi2Instantiate(%s) failed: %s\n", MODEL_IDENTIFIER, name ? name : "(null)", buf);
    fflush(stderr);
    if (cb && cb->logger)
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                   "fmi2Instantiate failed: %s", buf);
}

static int hexval(char ch)
{
    if (ch >= '0' && ch <= '9') return ch - '0';
    if (ch >= 'a' && ch <= 'f') return ch - 'a' + 10;
    if (ch >= 'A' && ch <= 'F') return ch - 'A' + 10;
    return -1;
}

/* fmuResourceLocation (file:///p, file:/p, file://localhost/p, every %XX decoded) -> path. */
static int resource_path(const char *uri, char *out, size_t outlen, char *err, size_t errlen)
{
    if (!uri || !*uri) return snprintf(err, errlen, "no fmuResourceLocation given"), -1;
    const char *p = uri;
    if (strncmp(p, "file:", 5) != 0)
        return snprintf(err, errlen, "fmuResourceLocation %s is not a file: URI", uri), -1;
    p += 5;
    if (strncmp(p, "//", 2) == 0) {
        p += 2;                                     /* authority: empty or localhost */
        if (strncmp(p, "localhost/", 10) == 0) p += 9;
        else if (*p != '/')
            return snprintf(err, errlen, "fmuResourceLocation %s names a remote host", uri), -1;
    }
    if (*p != '/') return snprintf(err, errlen, "fmuResourceLocation %s has no absolute path", uri), -1;
    size_t n = 0;
    for (; *p; p++) {
        char ch = *p;
        if (ch == '%') {
            int hi = hexval(p[1]), lo = hi < 0 ? -1 : hexval(p[2]);
            if (lo < 0) return snprintf(err, errlen, "fmuResourceLocation %s: bad escape at '%.3s'", uri, p), -1;
            ch = (char)(hi * 16 + lo);
            p += 2;
            if (ch == '\0') return snprintf(err, errlen, "fmuResourceLocation %s contains %%00", uri), -1;
        }
        if (n + 1 >= outlen) return snprintf(err, errlen, "fmuResourceLocation %s is too long", uri), -1;
        out[n++] = ch;
    }
    while (n > 1 && out[n - 1] == '/') n--;
    out[n] = '\0';
    return 0;
}

/* _instantiate(resources, model, instance name, log address, instance address): the runtime object of
 * a new instance.  resources/cranebrake_fmu is loaded under a unique module name once per resource
 * folder and shared by that folder's live instances (the same files: the same code); when the last
 * of them is freed its modules are forgotten. */
static const char BOOTSTRAP[] =
    "_loaded = {}\n"
    "def _instantiate(resources, model, *args):\n"
    "    import importlib.util, os, sys, uuid\n"
    "    entry = _loaded.get(resources)\n"
    "    if entry is None:\n"
    "        root = os.path.join(resources, '" PACKAGE "')\n"
    "        name = '_cranebrake_fmu_%s_%s' % (model, uuid.uuid4().hex)\n"
    "        spec = importlib.util.spec_from_file_location(name, os.path.join(root, '__init__.py'),\n"
    "                                                      submodule_search_locations=[root])\n"
    "        package = importlib.util.module_from_spec(spec)\n"
    "        sys.modules[name] = package\n"
    "        try:\n"
    "            spec.loader.exec_module(package)\n"
    "            package.load()\n"
    "        except BaseException:\n"
    "            for key in [k for k in sys.modules if k == name or k.startswith(name + '.')]:\n"
    "                del sys.modules[key]\n"
    "            raise\n"
    "        entry = [package, 0]\n"
    "    def release():\n"
    "        entry[1] -= 1\n"
    "        if entry[1] == 0:\n"
    "            if _loaded.get(resources) is entry:\n"
    "                del _loaded[resources]\n"
    "            entry[0].forget()\n"
    "    entry[1] += 1\n"
    "    try:\n"
    "        runtime = entry[0].instantiate(model, *args, release)\n"
    "    except BaseException:\n"
    "        release()\n"
    "        raise\n"
    "    _loaded[resources] = entry\n"
    "    return runtime\n";

static PyObject *bootstrap; /* the _instantiate function, compiled once per library (GIL held) */

static PyObject *get_bootstrap(void)
{
    if (bootstrap) return bootstrap;
    PyObject *code = py.CompileString(BOOTSTRAP, "<" MODEL_IDENTIFIER " bootstrap>", Py_file_input);
    PyObject *globals = code ? py.DictNew() : NULL;
    PyObject *done = globals ? py.EvalCode(code, globals, globals) : NULL;
    if (done) {
        bootstrap = py.DictGetItemString(globals, "_instantiate");   /* borrowed; globals kept alive */
        py.DecRef(done);
    }
    if (code) py.DecRef(code);
    return bootstrap;
}

/* At exit() of a process whose interpreter this runtime started (no Python host, so nobody finalizes
 * it): run Python's exit functions (atexit), as Py_Finalize would do first.  The planner's background
 * thread is stopped there (cranebrake/background.py), before the shared libraries' finalizers run
 * (OpenBLAS frees its buffers under a plan still inside numpy's dgemm: a segfault at exit otherwise). */
static void atexit_python(void)
{
    if (!py.IsInitialized()) return;
    PyGILState_STATE gil = py.GILStateEnsure();
    PyObject *code = py.CompileString("import atexit\natexit._run_exitfuncs()\n",
                                      "<" MODEL_IDENTIFIER " at exit>", Py_file_input);
    PyObject *globals = code ? py.DictNew() : NULL;
    PyObject *done = globals ? py.EvalCode(code, globals, globals) : NULL;
    if (!done && py.ErrOccurred()) {
        char text[512];
        py_error_text(text, sizeof text);
        fprintf(stderr, "%s: Python's exit functions failed at exit: %s\n", MODEL_IDENTIFIER, text);
    }
    if (done) py.DecRef(done);
    if (globals) py.DecRef(globals);
    if (code) py.DecRef(code);
    py.GILStateRelease(gil);
}

static void pin_self(void)
{
    static int pinned, at_exit;
    Dl_info info;
    if (!pinned && dladdr((void *)&fmi2Instantiate, &info) && info.dli_fname)
        pinned = dlopen(info.dli_fname, RTLD_NOW | RTLD_NODELETE) != NULL;
    /* only in a library that stays loaded (the handler must exist at exit) */
    if (pinned && !at_exit && py_started_here()) at_exit = atexit(atexit_python) == 0;
}

static void drop_python(Instance *c)
{
    PyObject **refs[] = {&c->get, &c->set, &c->setup, &c->enter, &c->exit, &c->step, &c->terminate,
                         &c->reset, &c->free, &c->runtime};
    for (size_t i = 0; i < sizeof refs / sizeof *refs; i++)
        if (*refs[i]) { py.DecRef(*refs[i]); *refs[i] = NULL; }
}

static void free_instance(Instance *c)
{
    free(c->name);
    free(c);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)visible;
    char err[2048], path[4096];
    if (!instanceName || !*instanceName) {
        instantiate_failed(functions, instanceName, "instanceName is empty");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        instantiate_failed(functions, instanceName, "fmuType %d: " MODEL_IDENTIFIER
                           " supports co-simulation (fmi2CoSimulation = %d) only", (int)fmuType,
                           (int)fmi2CoSimulation);
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        instantiate_failed(functions, instanceName, "GUID %s does not match this binary's %s "
                           "(modelDescription.xml from another build?)", fmuGUID ? fmuGUID : "(null)",
                           MODEL_GUID);
        return NULL;
    }
    if (resource_path(fmuResourceLocation, path, sizeof path, err, sizeof err)) {
        instantiate_failed(functions, instanceName, "bad resource location: %s", err);
        return NULL;
    }
    char init[4200];
    struct stat st;
    snprintf(init, sizeof init, "%s/" PACKAGE "/__init__.py", path);
    if (stat(init, &st) != 0) {
        instantiate_failed(functions, instanceName, "bad resource location %s: no %s (decoded from %s)",
                           path, init, fmuResourceLocation);
        return NULL;
    }
    if (py_ensure(err, sizeof err)) {
        instantiate_failed(functions, instanceName, "no usable Python: %s", err);
        return NULL;
    }
    pin_self();

    Instance *c = calloc(1, sizeof *c);
    if (!c || !(c->name = strdup(instanceName))) {
        if (c) free(c);
        instantiate_failed(functions, instanceName, "out of memory");
        return NULL;
    }
    if (functions) c->cb = *functions;
    c->logging_on = loggingOn == fmi2True;
    c->categories = ALL_CATEGORIES;
    c->state = INSTANTIATED;

    PyGILState_STATE gil = py.GILStateEnsure();
    PyObject *fn = get_bootstrap();
    c->runtime = fn ? py.CallFunction(fn, "sssKK", path, MODEL_IDENTIFIER, instanceName,
                                      (unsigned long long)(uintptr_t)&log_trampoline,
                                      (unsigned long long)(uintptr_t)c)
                    : NULL;
    static const char *const names[] = {"get", "set", "setup_experiment", "enter_initialization_mode",
                                        "exit_initialization_mode", "do_step", "terminate", "reset",
                                        "free"};
    PyObject **slots[] = {&c->get, &c->set, &c->setup, &c->enter, &c->exit, &c->step, &c->terminate,
                          &c->reset, &c->free};
    for (size_t i = 0; c->runtime && i < sizeof slots / sizeof *slots; i++)
        if (!(*slots[i] = py.GetAttrString(c->runtime, names[i]))) break;
    int ok = c->runtime && c->free && !py.ErrOccurred();
    if (!ok) {
        if (py.ErrOccurred()) py_error_text(err, sizeof err);
        else snprintf(err, sizeof err, "the FMU's Python bootstrap failed");
        drop_python(c);
    }
    py.GILStateRelease(gil);
    if (!ok) {
        instantiate_failed(functions, instanceName, "%s", err);
        free_instance(c);
        return NULL;
    }
    return c;
}

void fmi2FreeInstance(fmi2Component component)
{
    Instance *c = component;
    if (!c) return;
    call(c, "fmi2FreeInstance", c->free, "()");    /* forget the bundled modules, even after a fatal error */
    PyGILState_STATE gil = py.GILStateEnsure();
    drop_python(c);
    py.GILStateRelease(gil);
    free_instance(c);
}

/* ------------------------------------------------------------------------------- the rest of the API */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component component, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    Instance *c = component;
    fmi2Status status;
    if (refused(c, "fmi2SetDebugLogging", ANY_BUT_FATAL, &status)) return status;
    unsigned mask = nCategories ? 0 : ALL_CATEGORIES;
    for (size_t i = 0; i < nCategories; i++) {
        unsigned bit = categories ? category_bit(categories[i]) : 0;
        if (!bit) {
            logf_(c, fmi2Error, "fmi2SetDebugLogging: unknown log category %s (declared: logStatusWarning, "
                  "logStatusDiscard, logStatusError, logStatusFatal, logAll)",
                  categories && categories[i] ? categories[i] : "(null)");
            return fmi2Error;
        }
        mask |= bit;
    }
    c->logging_on = loggingOn == fmi2True;
    c->categories = mask;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component component, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *c = component;
    fmi2Status status;
    if (refused(c, "fmi2SetupExperiment", IN(INSTANTIATED), &status)) return status;
    status = call(c, "fmi2SetupExperiment", c->setup, "(iddid)", toleranceDefined == fmi2True, tolerance,
                  startTime, stopTimeDefined == fmi2True, stopTime);
    if (status <= fmi2Warning) c->start_time = c->time = startTime;
    return status;
}

/* A state transition without arguments: refused outside `from`, else the Python `method`, and `to` on
 * success (fmi2OK or fmi2Warning). */
static fmi2Status transition(Instance *c, const char *function, State from, PyObject *method, State to)
{
    fmi2Status status;
    if (refused(c, function, IN(from), &status)) return status;
    status = call(c, function, method, "()");
    if (status <= fmi2Warning) c->state = to;
    return status;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component component)
{
    Instance *c = component;
    return transition(c, "fmi2EnterInitializationMode", INSTANTIATED, c ? c->enter : NULL, INIT_MODE);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component component)
{
    Instance *c = component;
    fmi2Status status;
    if (refused(c, "fmi2ExitInitializationMode", IN(INIT_MODE), &status)) return status;
    status = call(c, "fmi2ExitInitializationMode", c->exit, "()");
    if (status <= fmi2Warning) {
        c->state = STEP_COMPLETE;
        c->time = c->start_time;
    } else if (status == fmi2Error) {
        c->state = ERROR;      /* the parameters do not make a model: only get, reset, free from here */
        snprintf(c->reason, sizeof c->reason, "fmi2ExitInitializationMode failed (see the log above)");
    }
    return status;
}

fmi2Status fmi2Terminate(fmi2Component component)
{
    Instance *c = component;
    return transition(c, "fmi2Terminate", STEP_COMPLETE, c ? c->terminate : NULL, TERMINATED);
}

fmi2Status fmi2Reset(fmi2Component component)
{
    Instance *c = component;
    fmi2Status status;
    if (refused(c, "fmi2Reset", ANY_BUT_FATAL, &status)) return status;
    status = call(c, "fmi2Reset", c->reset, "()");
    if (status <= fmi2Warning) {
        c->state = INSTANTIATED;
        c->start_time = c->time = 0.0;
        c->reason[0] = '\0';
    }
    return status;
}

static fmi2Status get_values(Instance *c, const char *function, int kind, const fmi2ValueReference vr[],
                             size_t nvr, void *value)
{
    fmi2Status status;
    if (refused(c, function, READABLE, &status)) return status;
    if (nvr == 0) return fmi2OK;
    if (!vr || !value) {
        logf_(c, fmi2Error, "%s: NULL value reference or value array for %zu values", function, nvr);
        return fmi2Error;
    }
    return call(c, function, c->get, "(iKnK)", kind, (unsigned long long)(uintptr_t)vr, (Py_ssize_t)nvr,
                (unsigned long long)(uintptr_t)value);
}

static fmi2Status set_values(Instance *c, const char *function, int kind, const fmi2ValueReference vr[],
                             size_t nvr, const void *value)
{
    fmi2Status status;
    if (refused(c, function, WRITABLE, &status)) return status;
    if (nvr == 0) return fmi2OK;
    if (!vr || !value) {
        logf_(c, fmi2Error, "%s: NULL value reference or value array for %zu values", function, nvr);
        return fmi2Error;
    }
    /* the state tells Python what may be set now (initialization: parameters and inputs; steps: inputs) */
    return call(c, function, c->set, "(iKnKi)", kind, (unsigned long long)(uintptr_t)vr, (Py_ssize_t)nvr,
                (unsigned long long)(uintptr_t)value, c->state == STEP_COMPLETE);
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{ return get_values(c, "fmi2GetReal", REAL, vr, nvr, value); }
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{ return get_values(c, "fmi2GetInteger", INTEGER, vr, nvr, value); }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{ return get_values(c, "fmi2GetBoolean", BOOLEAN, vr, nvr, value); }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{ return set_values(c, "fmi2SetReal", REAL, vr, nvr, value); }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{ return set_values(c, "fmi2SetInteger", INTEGER, vr, nvr, value); }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{ return set_values(c, "fmi2SetBoolean", BOOLEAN, vr, nvr, value); }

/* The FMUs have no String variables: every String value reference is unknown. */
static fmi2Status no_strings(Instance *c, const char *function, unsigned allowed, const fmi2ValueReference vr[],
                             size_t nvr)
{
    fmi2Status status;
    if (refused(c, function, allowed, &status)) return status;
    if (nvr == 0) return fmi2OK;
    logf_(c, fmi2Error, "%s: value reference %u is not a String variable (" MODEL_IDENTIFIER " has none)",
          function, vr ? (unsigned)vr[0] : 0u);
    return fmi2Error;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{ (void)value; return no_strings(c, "fmi2GetString", READABLE, vr, nvr); }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{ (void)value; return no_strings(c, "fmi2SetString", WRITABLE, vr, nvr); }

fmi2Status fmi2DoStep(fmi2Component component, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    Instance *c = component;
    fmi2Status status;
    if (refused(c, "fmi2DoStep", IN(STEP_COMPLETE), &status)) return status;
    /* an fmi2Error here (bad step size, a step the planner cannot take) leaves the instance unchanged */
    status = call(c, "fmi2DoStep", c->step, "(dd)", currentCommunicationPoint, communicationStepSize);
    if (status <= fmi2Warning) c->time = currentCommunicationPoint + communicationStepSize;
    return status;
}

/* ---------------------------------------------------------------------- capabilities not declared */
static fmi2Status unsupported(Instance *c, const char *function, const char *why)
{
    fmi2Status status;
    if (refused(c, function, ANY_BUT_FATAL, &status)) return status;
    logf_(c, fmi2Error, "%s: not supported (%s)", function, why);
    return fmi2Error;
}

#define NO_STATE "modelDescription.xml: canGetAndSetFMUstate=\"false\""
#define NO_SERIALIZE "modelDescription.xml: canSerializeFMUstate=\"false\""

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{ (void)state; return unsupported(c, "fmi2GetFMUstate", NO_STATE); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{ (void)state; return unsupported(c, "fmi2SetFMUstate", NO_STATE); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{ (void)state; return unsupported(c, "fmi2FreeFMUstate", NO_STATE); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{ (void)state; (void)size; return unsupported(c, "fmi2SerializedFMUstateSize", NO_SERIALIZE); }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{ (void)state; (void)bytes; (void)size; return unsupported(c, "fmi2SerializeFMUstate", NO_SERIALIZE); }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{ (void)bytes; (void)size; (void)state; return unsupported(c, "fmi2DeSerializeFMUstate", NO_SERIALIZE); }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                        const fmi2ValueReference vKnown[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown; (void)nUnknown; (void)vKnown; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative",
                       "modelDescription.xml: providesDirectionalDerivative=\"false\"");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives", "modelDescription.xml: canInterpolateInputs=\"false\"");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives", "modelDescription.xml: maxOutputDerivativeOrder=0");
}
fmi2Status fmi2CancelStep(fmi2Component c)
{
    return unsupported(c, "fmi2CancelStep", "fmi2DoStep is synchronous: canRunAsynchronuously=\"false\"");
}

/* ---------------------------------------------------------------------------------- status queries */
#define QUERYABLE (IN(STEP_COMPLETE) | IN(TERMINATED) | IN(ERROR))

fmi2Status fmi2GetStatus(fmi2Component component, const fmi2StatusKind s, fmi2Status *value)
{
    Instance *c = component;
    fmi2Status status;
    if (refused(c, "fmi2GetStatus", QUERYABLE, &status)) return status;
    if (s != fmi2DoStepStatus || !value) {
        logf_(c, fmi2Error, "fmi2GetStatus: status kind %d not available (fmi2DoStep is synchronous)", (int)s);
        return fmi2Error;
    }
    *value = fmi2OK;     /* no step is pending: the last fmi2DoStep returned its status itself */
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component component, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *c = component;
    fmi2Status status;
    if (refused(c, "fmi2GetRealStatus", QUERYABLE, &status)) return status;
    if (s != fmi2LastSuccessfulTime || !value) {
        logf_(c, fmi2Error, "fmi2GetRealStatus: status kind %d not available (only fmi2LastSuccessfulTime)",
              (int)s);
        return fmi2Error;
    }
    *value = c->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component component, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)value;
    Instance *c = component;
    fmi2Status status;
    if (refused(c, "fmi2GetIntegerStatus", QUERYABLE, &status)) return status;
    logf_(c, fmi2Error, "fmi2GetIntegerStatus: status kind %d not available", (int)s);
    return fmi2Error;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component component, const fmi2StatusKind s, fmi2Boolean *value)
{
    Instance *c = component;
    fmi2Status status;
    if (refused(c, "fmi2GetBooleanStatus", QUERYABLE, &status)) return status;
    if (s != fmi2Terminated || !value) {
        logf_(c, fmi2Error, "fmi2GetBooleanStatus: status kind %d not available (only fmi2Terminated)", (int)s);
        return fmi2Error;
    }
    *value = fmi2False;  /* the FMUs never ask to end the simulation */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component component, const fmi2StatusKind s, fmi2String *value)
{
    (void)value;
    Instance *c = component;
    fmi2Status status;
    if (refused(c, "fmi2GetStringStatus", QUERYABLE, &status)) return status;
    logf_(c, fmi2Error, "fmi2GetStringStatus: status kind %d not available (no asynchronous step)", (int)s);
    return fmi2Error;
}
