/*
 * fmu_instance.c: the FMI-version-free part of a cranebrake FMU instance (see fmu_instance.h).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "fmu_instance.h"

#define Py_file_input 257

const char *const LOG_CATEGORY[] = {"logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal",
                                    "logAll"};
const unsigned N_LOG_CATEGORIES = sizeof LOG_CATEGORY / sizeof *LOG_CATEGORY;

/* ------------------------------------------------------------------------------------- logging */
unsigned category_bit(const char *category)
{
    for (unsigned i = 0; i < N_LOG_CATEGORIES; i++)
        if (category && strcmp(category, LOG_CATEGORY[i]) == 0) return 1u << i;
    return 0;
}

/* Errors (status >= Error) always reach the logger; the rest only with logging on and the category (or
 * logAll) enabled. */
void log_text(const Core *c, int status, const char *category, const char *message)
{
    if (status < STATUS_ERROR &&
        !(c->logging_on && (c->categories & (category_bit(category) | category_bit("logAll")))))
        return;
    c->emit(c, status, category, message);
}

void log_format(const Core *c, int status, const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    log_text(c, status, status >= STATUS_FATAL ? "logStatusFatal" : status >= STATUS_ERROR ? "logStatusError"
                        : status == STATUS_WARNING ? "logStatusWarning" : "logAll", buf);
}

int set_debug_logging(Core *c, const char *function, int logging_on, size_t n, const char *const categories[])
{
    int status;
    if (refused(c, function, ANY_BUT_FATAL, &status)) return status;
    unsigned mask = n ? 0 : ALL_CATEGORIES;
    for (size_t i = 0; i < n; i++) {
        unsigned bit = categories ? category_bit(categories[i]) : 0;
        if (!bit) {
            log_format(c, STATUS_ERROR, "%s: unknown log category %s (declared: logStatusWarning, "
                       "logStatusDiscard, logStatusError, logStatusFatal, logAll)", function,
                       categories && categories[i] ? categories[i] : "(null)");
            return STATUS_ERROR;
        }
        mask |= bit;
    }
    c->logging_on = logging_on;
    c->categories = mask;
    return STATUS_OK;
}

/* Python's log(instance, status, category, message): the address is handed to the runtime. */
static void log_trampoline(void *instance, int status, const char *category, const char *message)
{
    log_text((const Core *)instance, status, category, message ? message : "");
}

/* ------------------------------------------------------------------------------ calling Python */
int call_python(Core *c, const char *function, PyObject *method, const char *fmt, ...)
{
    PyGILState_STATE gil = py.GILStateEnsure();
    va_list ap;
    va_start(ap, fmt);
    PyObject *args = py.VaBuildValue(fmt, ap);
    va_end(ap);
    PyObject *result = args ? py.CallObject(method, args) : NULL;
    long status = result ? py.LongAsLong(result) : -1;
    int broken = status < STATUS_OK || status > STATUS_FATAL || py.ErrOccurred();
    if (broken) {
        char text[512] = "no exception";
        if (py.ErrOccurred()) py_error_text(text, sizeof text);
        snprintf(c->reason, sizeof c->reason, "%s: the embedded Python runtime failed: %s", function, text);
        status = STATUS_FATAL;
    } else if (status == STATUS_FATAL) {   /* the runtime caught an unexpected exception and logged it */
        snprintf(c->reason, sizeof c->reason, "%s: unexpected exception in the model (see the log)", function);
    }
    if (result) py.DecRef(result);
    if (args) py.DecRef(args);
    py.GILStateRelease(gil);
    if (broken) log_format(c, STATUS_FATAL, "%s", c->reason);
    if (status == STATUS_FATAL) c->state = FATAL;
    return (int)status;
}

int refused(Core *c, const char *function, unsigned allowed, int *status)
{
    if (!c) return *status = STATUS_ERROR, 1;
    if (c->state == FATAL && !(allowed & IN(FATAL))) {
        log_format(c, STATUS_FATAL, "%s: instance %s is unusable after a fatal error (%s)", function, c->name,
                   c->reason);
        return *status = STATUS_FATAL, 1;
    }
    if (allowed & IN(c->state)) return 0;
    char states[200] = "";
    for (int s = INSTANTIATED; s <= FATAL; s++)
        if (allowed & IN(s))
            snprintf(states + strlen(states), sizeof states - strlen(states), "%s%s", *states ? ", " : "",
                     c->state_names[s]);
    log_format(c, STATUS_ERROR, "%s called in state %s (allowed in: %s)%s%s%s", function,
               c->state_names[c->state], states, c->state == ERROR ? " [error since: " : "",
               c->state == ERROR ? c->reason : "", c->state == ERROR ? "]" : "");
    return *status = STATUS_ERROR, 1;
}

/* ------------------------------------------------------------------------------- instantiation */
int check_resources(const char *folder, char *out, size_t outlen, char *err, size_t errlen)
{
    size_t n = strlen(folder);
    while (n > 1 && folder[n - 1] == '/') n--;
    if (n + 1 > outlen) return snprintf(err, errlen, "resource folder %s is too long", folder), -1;
    memcpy(out, folder, n);
    out[n] = '\0';
    char init[4200];
    struct stat st;
    snprintf(init, sizeof init, "%s/" PACKAGE "/__init__.py", out);
    if (stat(init, &st) != 0) return snprintf(err, errlen, "no %s", init), -1;
    return 0;
}

/* _instantiate(resources, model, fmi version, instance name, log address, instance address): the
 * runtime object of a new instance.  resources/cranebrake_fmu is loaded under a unique module name once
 * per resource folder and shared by that folder's live instances (the same files: the same code); when
 * the last of them is freed its modules are forgotten. */
static const char BOOTSTRAP[] =
    "_loaded = {}\n"
    "def _instantiate(resources, model, fmi_version, *args):\n"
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
    "        runtime = entry[0].instantiate(model, *args, release, fmi_version=fmi_version)\n"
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

/* Python objects hold the address of log_trampoline: this library must never be unloaded.  Only a
 * library that stays loaded registers the exit handler (it must still exist at exit). */
static void pin_self(void)
{
    static int pinned, at_exit;
    Dl_info info;
    if (!pinned && dladdr((void *)&log_trampoline, &info) && info.dli_fname)
        pinned = dlopen(info.dli_fname, RTLD_NOW | RTLD_NODELETE) != NULL;
    if (pinned && !at_exit && py_started_here()) at_exit = atexit(atexit_python) == 0;
}

static void drop_python(Core *c)
{
    PyObject **refs[] = {&c->get, &c->set, &c->setup, &c->enter, &c->exit, &c->step, &c->terminate,
                         &c->reset, &c->free, &c->runtime};
    for (size_t i = 0; i < sizeof refs / sizeof *refs; i++)
        if (*refs[i]) { py.DecRef(*refs[i]); *refs[i] = NULL; }
}

int start_runtime(Core *c, const char *resources, int fmi_version, char *err, size_t errlen)
{
    if (py_ensure(err, errlen)) {
        char why[1024];
        snprintf(why, sizeof why, "%s", err);
        snprintf(err, errlen, "no usable Python: %s", why);
        return -1;
    }
    pin_self();
    PyGILState_STATE gil = py.GILStateEnsure();
    PyObject *fn = get_bootstrap();
    c->runtime = fn ? py.CallFunction(fn, "ssisKK", resources, MODEL_IDENTIFIER, fmi_version, c->name,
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
        if (py.ErrOccurred()) py_error_text(err, errlen);
        else snprintf(err, errlen, "the FMU's Python bootstrap failed");
        drop_python(c);
    }
    py.GILStateRelease(gil);
    return ok ? 0 : -1;
}

void stop_runtime(Core *c, const char *function)
{
    call_python(c, function, c->free, "()");  /* forget the bundled modules, even after a fatal error */
    PyGILState_STATE gil = py.GILStateEnsure();
    drop_python(c);
    py.GILStateRelease(gil);
    free(c->name);
    c->name = NULL;
}

/* ------------------------------------------------------------------------------------ values */
/* Refused in the state, nothing to do, or NULL arrays?  Then 1 and the status to return. */
static int no_call(Core *c, const char *function, unsigned allowed, const unsigned vr[], size_t n,
                   const void *value, int *status)
{
    if (refused(c, function, allowed, status)) return 1;
    if (n == 0) return *status = STATUS_OK, 1;
    if (vr && value) return 0;
    log_format(c, STATUS_ERROR, "%s: NULL value reference or value array for %zu values", function, n);
    return *status = STATUS_ERROR, 1;
}

int get_values(Core *c, const char *function, int kind, const unsigned vr[], size_t n, void *value)
{
    int status;
    if (no_call(c, function, READABLE, vr, n, value, &status)) return status;
    return call_python(c, function, c->get, "(iKnK)", kind, (unsigned long long)(uintptr_t)vr, (Py_ssize_t)n,
                       (unsigned long long)(uintptr_t)value);
}

int set_values(Core *c, const char *function, int kind, const unsigned vr[], size_t n, const void *value)
{
    int status;
    if (no_call(c, function, WRITABLE, vr, n, value, &status)) return status;
    /* the state tells Python what may be set now (initialization: parameters and inputs; steps: inputs) */
    return call_python(c, function, c->set, "(iKnKi)", kind, (unsigned long long)(uintptr_t)vr, (Py_ssize_t)n,
                       (unsigned long long)(uintptr_t)value, c->state == STEP_MODE);
}

/* ------------------------------------------------------------------------------- life cycle */
int transition(Core *c, const char *function, State from, PyObject *method, State to)
{
    int status;
    if (refused(c, function, IN(from), &status)) return status;
    status = call_python(c, function, method, "()");
    if (status <= STATUS_WARNING) c->state = to;
    return status;
}

int exit_initialization(Core *c, const char *function)
{
    int status;
    if (refused(c, function, IN(INIT_MODE), &status)) return status;
    status = call_python(c, function, c->exit, "()");
    if (status <= STATUS_WARNING) {
        c->state = STEP_MODE;
        c->time = c->start_time;
    } else if (status == STATUS_ERROR) {
        c->state = ERROR;      /* the parameters do not make a model: only get, reset, free from here */
        snprintf(c->reason, sizeof c->reason, "%s failed (see the log above)", function);
    }
    return status;
}

int reset_instance(Core *c, const char *function)
{
    int status;
    if (refused(c, function, ANY_BUT_FATAL, &status)) return status;
    status = call_python(c, function, c->reset, "()");
    if (status <= STATUS_WARNING) {
        c->state = INSTANTIATED;
        c->start_time = c->time = 0.0;
        c->reason[0] = '\0';
    }
    return status;
}

int do_step(Core *c, const char *function, double t, double h)
{
    int status;
    if (refused(c, function, IN(STEP_MODE), &status)) return status;
    /* an Error here (bad step size, a step the planner cannot take) leaves the instance unchanged */
    status = call_python(c, function, c->step, "(dd)", t, h);
    if (status <= STATUS_WARNING) c->time = t + h;
    return status;
}

int unsupported(Core *c, const char *function, const char *why)
{
    int status;
    if (refused(c, function, ANY_BUT_FATAL, &status)) return status;
    log_format(c, STATUS_ERROR, "%s: not supported (%s)", function, why);
    return STATUS_ERROR;
}
