/*
 * fmi2_native.c: the FMI 2.0 co-simulation API of a native cranebrake FMU (no Python, no threads).
 *
 * Built by build_fmu.py once per model with the model's generated config.h / variables.c and its model.c into
 * binaries/linux64/<MODEL_IDENTIFIER>.so and binaries/win64/<MODEL_IDENTIFIER>.dll (only the fmi2* functions are
 * exported: fmi2Functions.h marks them).
 *
 * This file maps the FMI 2.0 API onto the version-free instance of fmu_native.c, which owns the state
 * machine, the values and the status contract of docs/importing.md. What is FMI 2.0 here: the callbacks,
 * fmi2SetupExperiment, the status queries, the type and state names in messages. The fmuResourceLocation is
 * not read: a native FMU needs no resources.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_native.h"
#include "model.h"

static const char *const STATE_NAME[] = {"instantiated", "initialization mode", "step complete",
                                         "terminated", "error", "fatal"};
static const char *const KIND_NAME[] = {"Real", "Integer", "Boolean"};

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

/* Instantiate failures go to the logger (whatever loggingOn is) and to stderr. */
static void instantiate_failed(const fmi2CallbackFunctions *cb, const char *name, const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    fprintf(stderr, "%s: fmi2Instantiate(%s) failed: %s\n", MODEL_IDENTIFIER, name ? name : "(null)", buf);
    fflush(stderr);
    if (cb && cb->logger)
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError", "fmi2Instantiate failed: %s", buf);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)visible; (void)fmuResourceLocation;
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
    if (!fmuGUID || strcmp(fmuGUID, INSTANTIATION_TOKEN) != 0) {
        instantiate_failed(functions, instanceName, "GUID %s does not match this binary's %s "
                           "(modelDescription.xml from another build?)", fmuGUID ? fmuGUID : "(null)",
                           INSTANTIATION_TOKEN);
        return NULL;
    }
    Instance *c = calloc(1, sizeof *c);
    void *model = calloc(1, model_data_size() ? model_data_size() : 1);
    if (!c || !model) {
        free(c);
        free(model);
        instantiate_failed(functions, instanceName, "out of memory");
        return NULL;
    }
    if (functions) c->cb = *functions;
    c->core.emit = emit;
    c->core.prefix = "fmi2";
    c->core.kind_names = KIND_NAME;
    c->core.state_names = STATE_NAME;
    core_init(&c->core, instanceName, loggingOn == fmi2True, model);
    return c;
}

void fmi2FreeInstance(fmi2Component component)
{
    Instance *c = component;
    if (!c) return;
    free_instance(&c->core);
    free(c->core.model);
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
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    return (fmi2Status)setup_experiment(component, "fmi2SetupExperiment", startTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component component)
{
    return (fmi2Status)enter_initialization(component, "fmi2EnterInitializationMode");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component component)
{
    return (fmi2Status)exit_initialization(component, "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component component)
{
    return (fmi2Status)terminate_instance(component, "fmi2Terminate");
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
