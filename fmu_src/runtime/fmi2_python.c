/*
 * fmi2_python.c: the FMI 2.0 co-simulation API of a cranebrake FMU, over an embedded CPython.
 *
 * Built by build_fmu.py once per FMU with -DMODEL_IDENTIFIER="..." -DMODEL_GUID="..." into
 * binaries/linux64/<MODEL_IDENTIFIER>.so (only the fmi2* functions are exported; linked with -ldl only,
 * python_loader.c finds libpython at run time).
 *
 * This file maps the FMI 2.0 API onto the version-free instance of fmu_instance.c, which owns the state
 * machine (instantiated -> initialization mode -> step complete -> terminated; error; fatal), the
 * status contract of docs/importing.md and the calls into Python (resources/cranebrake_fmu/,
 * fmi2_runtime.Runtime, called with plain integers: kind, value-reference array address, count, value
 * array address; it returns an fmi2Status).  What is FMI 2.0 here: the callbacks, fmi2SetupExperiment,
 * the fmuResourceLocation URI, the status queries and the names in messages.
 */
#define _GNU_SOURCE
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_instance.h"

static const char *const STATE_NAME[] = {"instantiated", "initialization mode", "step complete",
                                         "terminated", "error", "fatal"};

typedef struct {
    Core core;                /* first: a Core * is an Instance * */
    fmi2CallbackFunctions cb;
} Instance;

static void emit(const Core *core, int status, const char *category, const char *message)
{
    const Instance *c = (const Instance *)core;
    if (c->cb.logger)
        c->cb.logger(c->cb.componentEnvironment, core->name, (fmi2Status)status, category, "%s", message);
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

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)visible;
    char err[2048], path[4096], folder[4096];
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
    if (check_resources(path, folder, sizeof folder, err, sizeof err)) {
        instantiate_failed(functions, instanceName, "bad resource location %s: %s (decoded from %s)", path, err,
                           fmuResourceLocation);
        return NULL;
    }
    Instance *c = calloc(1, sizeof *c);
    if (!c || !(c->core.name = strdup(instanceName))) {
        if (c) free(c);
        instantiate_failed(functions, instanceName, "out of memory");
        return NULL;
    }
    if (functions) c->cb = *functions;
    c->core.emit = emit;
    c->core.state_names = STATE_NAME;
    c->core.logging_on = loggingOn == fmi2True;
    c->core.categories = ALL_CATEGORIES;
    c->core.state = INSTANTIATED;
    if (start_runtime(&c->core, folder, 2, err, sizeof err)) {
        instantiate_failed(functions, instanceName, "%s", err);
        free(c->core.name);
        free(c);
        return NULL;
    }
    return c;
}

void fmi2FreeInstance(fmi2Component component)
{
    Instance *c = component;
    if (!c) return;
    stop_runtime(&c->core, "fmi2FreeInstance");
    free(c);
}

/* ------------------------------------------------------------------------------- the rest of the API */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component component, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    return (fmi2Status)set_debug_logging(component, "fmi2SetDebugLogging", loggingOn == fmi2True, nCategories,
                                         categories);
}

fmi2Status fmi2SetupExperiment(fmi2Component component, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Core *c = component;
    int status;
    if (refused(c, "fmi2SetupExperiment", IN(INSTANTIATED), &status)) return (fmi2Status)status;
    status = call_python(c, "fmi2SetupExperiment", c->setup, "(iddid)", toleranceDefined == fmi2True, tolerance,
                         startTime, stopTimeDefined == fmi2True, stopTime);
    if (status <= fmi2Warning) c->start_time = c->time = startTime;
    return (fmi2Status)status;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component component)
{
    Core *c = component;
    return (fmi2Status)transition(c, "fmi2EnterInitializationMode", INSTANTIATED, c ? c->enter : NULL, INIT_MODE);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component component)
{
    return (fmi2Status)exit_initialization(component, "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component component)
{
    Core *c = component;
    return (fmi2Status)transition(c, "fmi2Terminate", STEP_MODE, c ? c->terminate : NULL, TERMINATED);
}

fmi2Status fmi2Reset(fmi2Component component)
{
    return (fmi2Status)reset_instance(component, "fmi2Reset");
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{ return (fmi2Status)get_values(c, "fmi2GetReal", KIND_FLOAT64, vr, nvr, value); }
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{ return (fmi2Status)get_values(c, "fmi2GetInteger", KIND_INT32, vr, nvr, value); }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{ return (fmi2Status)get_values(c, "fmi2GetBoolean", KIND_BOOLEAN, vr, nvr, value); }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{ return (fmi2Status)set_values(c, "fmi2SetReal", KIND_FLOAT64, vr, nvr, value); }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{ return (fmi2Status)set_values(c, "fmi2SetInteger", KIND_INT32, vr, nvr, value); }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{ return (fmi2Status)set_values(c, "fmi2SetBoolean", KIND_BOOLEAN, vr, nvr, value); }

/* The FMUs have no String variables: every String value reference is unknown. */
static fmi2Status no_strings(Core *c, const char *function, unsigned allowed, const fmi2ValueReference vr[],
                             size_t nvr)
{
    int status;
    if (refused(c, function, allowed, &status)) return (fmi2Status)status;
    if (nvr == 0) return fmi2OK;
    log_format(c, fmi2Error, "%s: value reference %u is not a String variable (" MODEL_IDENTIFIER " has none)",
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
    return (fmi2Status)do_step(component, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
}

/* ---------------------------------------------------------------------- capabilities not declared */
#define NO_STATE "modelDescription.xml: canGetAndSetFMUstate=\"false\""
#define NO_SERIALIZE "modelDescription.xml: canSerializeFMUstate=\"false\""

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{ (void)state; return (fmi2Status)unsupported(c, "fmi2GetFMUstate", NO_STATE); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{ (void)state; return (fmi2Status)unsupported(c, "fmi2SetFMUstate", NO_STATE); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{ (void)state; return (fmi2Status)unsupported(c, "fmi2FreeFMUstate", NO_STATE); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{ (void)state; (void)size; return (fmi2Status)unsupported(c, "fmi2SerializedFMUstateSize", NO_SERIALIZE); }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{ (void)state; (void)bytes; (void)size; return (fmi2Status)unsupported(c, "fmi2SerializeFMUstate", NO_SERIALIZE); }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    (void)bytes; (void)size; (void)state;
    return (fmi2Status)unsupported(c, "fmi2DeSerializeFMUstate", NO_SERIALIZE);
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                        const fmi2ValueReference vKnown[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown; (void)nUnknown; (void)vKnown; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return (fmi2Status)unsupported(c, "fmi2GetDirectionalDerivative",
                                   "modelDescription.xml: providesDirectionalDerivative=\"false\"");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi2Status)unsupported(c, "fmi2SetRealInputDerivatives",
                                   "modelDescription.xml: canInterpolateInputs=\"false\"");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi2Status)unsupported(c, "fmi2GetRealOutputDerivatives",
                                   "modelDescription.xml: maxOutputDerivativeOrder=0");
}
fmi2Status fmi2CancelStep(fmi2Component c)
{
    return (fmi2Status)unsupported(c, "fmi2CancelStep",
                                   "fmi2DoStep is synchronous: canRunAsynchronuously=\"false\"");
}

/* ---------------------------------------------------------------------------------- status queries */
#define QUERYABLE (IN(STEP_MODE) | IN(TERMINATED) | IN(ERROR))

fmi2Status fmi2GetStatus(fmi2Component component, const fmi2StatusKind s, fmi2Status *value)
{
    Core *c = component;
    int status;
    if (refused(c, "fmi2GetStatus", QUERYABLE, &status)) return (fmi2Status)status;
    if (s != fmi2DoStepStatus || !value) {
        log_format(c, fmi2Error, "fmi2GetStatus: status kind %d not available (fmi2DoStep is synchronous)", (int)s);
        return fmi2Error;
    }
    *value = fmi2OK;     /* no step is pending: the last fmi2DoStep returned its status itself */
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component component, const fmi2StatusKind s, fmi2Real *value)
{
    Core *c = component;
    int status;
    if (refused(c, "fmi2GetRealStatus", QUERYABLE, &status)) return (fmi2Status)status;
    if (s != fmi2LastSuccessfulTime || !value) {
        log_format(c, fmi2Error, "fmi2GetRealStatus: status kind %d not available (only fmi2LastSuccessfulTime)",
                   (int)s);
        return fmi2Error;
    }
    *value = c->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component component, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)value;
    Core *c = component;
    int status;
    if (refused(c, "fmi2GetIntegerStatus", QUERYABLE, &status)) return (fmi2Status)status;
    log_format(c, fmi2Error, "fmi2GetIntegerStatus: status kind %d not available", (int)s);
    return fmi2Error;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component component, const fmi2StatusKind s, fmi2Boolean *value)
{
    Core *c = component;
    int status;
    if (refused(c, "fmi2GetBooleanStatus", QUERYABLE, &status)) return (fmi2Status)status;
    if (s != fmi2Terminated || !value) {
        log_format(c, fmi2Error, "fmi2GetBooleanStatus: status kind %d not available (only fmi2Terminated)",
                   (int)s);
        return fmi2Error;
    }
    *value = fmi2False;  /* the FMUs never ask to end the simulation */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component component, const fmi2StatusKind s, fmi2String *value)
{
    (void)value;
    Core *c = component;
    int status;
    if (refused(c, "fmi2GetStringStatus", QUERYABLE, &status)) return (fmi2Status)status;
    log_format(c, fmi2Error, "fmi2GetStringStatus: status kind %d not available (no asynchronous step)", (int)s);
    return fmi2Error;
}
