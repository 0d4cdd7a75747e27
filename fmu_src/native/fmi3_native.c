/*
 * fmi3_native.c: the FMI 3.0 co-simulation API of a native cranebrake FMU (no Python, no threads).
 *
 * Built by build_fmu.py once per model with the model's generated config.h / variables.c and its model.c into
 * binaries/x86_64-linux/<MODEL_IDENTIFIER>.so and binaries/x86_64-windows/<MODEL_IDENTIFIER>.dll (only the fmi3*
 * functions are exported: fmi3Functions.h marks them).
 *
 * Like fmi2_native.c, this file only maps its standard's API onto the version-free instance of fmu_native.c.
 * What is FMI 3.0 here: the logMessage callback, the experiment set up by fmi3EnterInitializationMode, nValues
 * (scalar variables only: nValues must equal nValueReferences), C bool Booleans, the independent variable
 * `time` (the value reference after the table's), fmi3DoStep's out arguments (never an event, never an early
 * return, lastSuccessfulTime), and the functions of capabilities the model description does not declare: each
 * returns fmi3Error and logs why. The resourcePath is not read: a native FMU needs no resources.
 */
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "fmu_native.h"
#include "model.h"

static const char *const STATE_NAME[] = {"instantiated", "initialization mode", "step mode", "terminated",
                                         "error", "fatal"};
static const char *const KIND_NAME[] = {"Float64", "Int32", "Boolean"};

typedef struct {
    Core core;                /* first: a Core * is an Instance * */
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log_message;
} Instance;

static void emit(const Core *core, int status, const char *category, const char *message)
{
    const Instance *c = (const Instance *)core;
    if (c->log_message) c->log_message(c->environment, (fmi3Status)status, category, message);
}

/* Instantiate failures go to the logger (whatever loggingOn is) and to stderr. */
static void instantiate_failed(fmi3InstanceEnvironment environment, fmi3LogMessageCallback log_message,
                               const char *function, const char *name, const char *fmt, ...)
{
    char buf[1024], text[1200];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    fprintf(stderr, "%s: %s(%s) failed: %s\n", MODEL_IDENTIFIER, function, name ? name : "(null)", buf);
    fflush(stderr);
    snprintf(text, sizeof text, "%s failed: %s", function, buf);
    if (log_message) log_message(environment, fmi3Error, "logStatusError", text);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables; (void)intermediateUpdate;
    (void)resourcePath;
    static const char F[] = "fmi3InstantiateCoSimulation";
    if (!instanceName || !*instanceName) {
        instantiate_failed(instanceEnvironment, logMessage, F, instanceName, "instanceName is empty");
        return NULL;
    }
    if (eventModeUsed) {
        instantiate_failed(instanceEnvironment, logMessage, F, instanceName,
                           "eventModeUsed = true, but " MODEL_IDENTIFIER " has no event mode "
                           "(modelDescription.xml: hasEventMode=\"false\")");
        return NULL;
    }
    if (nRequiredIntermediateVariables) {
        instantiate_failed(instanceEnvironment, logMessage, F, instanceName,
                           "%lu required intermediate variables, but " MODEL_IDENTIFIER " provides no "
                           "intermediate update (providesIntermediateUpdate=\"false\")",
                           (unsigned long)nRequiredIntermediateVariables);
        return NULL;
    }
    if (!instantiationToken || strcmp(instantiationToken, INSTANTIATION_TOKEN) != 0) {
        instantiate_failed(instanceEnvironment, logMessage, F, instanceName,
                           "instantiationToken %s does not match this binary's %s (modelDescription.xml from "
                           "another build?)", instantiationToken ? instantiationToken : "(null)",
                           INSTANTIATION_TOKEN);
        return NULL;
    }
    Instance *c = calloc(1, sizeof *c);
    void *model = calloc(1, model_data_size() ? model_data_size() : 1);
    if (!c || !model) {
        free(c);
        free(model);
        instantiate_failed(instanceEnvironment, logMessage, F, instanceName, "out of memory");
        return NULL;
    }
    c->environment = instanceEnvironment;
    c->log_message = logMessage;
    c->core.emit = emit;
    c->core.prefix = "fmi3";
    c->core.kind_names = KIND_NAME;
    c->core.state_names = STATE_NAME;
    c->core.c_bool = 1;
    c->core.has_time = 1;
    core_init(&c->core, instanceName, loggingOn, model);
    return c;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    instantiate_failed(instanceEnvironment, logMessage, "fmi3InstantiateModelExchange", instanceName,
                       MODEL_IDENTIFIER " is a co-simulation FMU only (no <ModelExchange> in modelDescription.xml)");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn; (void)clockUpdate;
    (void)lockPreemption; (void)unlockPreemption;
    instantiate_failed(instanceEnvironment, logMessage, "fmi3InstantiateScheduledExecution", instanceName,
                       MODEL_IDENTIFIER " is a co-simulation FMU only (no <ScheduledExecution> in "
                       "modelDescription.xml)");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    Instance *c = instance;
    if (!c) return;
    free_instance(&c->core);
    free(c->core.model);
    free(c);
}

/* ------------------------------------------------------------------------------------ life cycle */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    return (fmi3Status)set_debug_logging(instance, "fmi3SetDebugLogging", loggingOn, nCategories, categories);
}

/* FMI 3.0 sets the experiment up here (FMI 2.0: fmi2SetupExperiment), then enters initialization. */
fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    int status = setup_experiment(instance, "fmi3EnterInitializationMode", startTime);
    if (status > fmi3Warning) return (fmi3Status)status;
    return (fmi3Status)enter_initialization(instance, "fmi3EnterInitializationMode");
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    return (fmi3Status)exit_initialization(instance, "fmi3ExitInitializationMode");
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    return (fmi3Status)terminate_instance(instance, "fmi3Terminate");
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    return (fmi3Status)reset_instance(instance, "fmi3Reset");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    Core *c = instance;
    int status = do_step(c, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;   /* the FMUs never ask to end the simulation */
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime && c) *lastSuccessfulTime = c->time;
    return (fmi3Status)status;
}

/* ---------------------------------------------------------------------------------------- values */
/* Scalars only: one value per value reference. */
static int scalar_counts(Core *c, const char *function, size_t nvr, size_t nvalues, int *status)
{
    if (nvr == nvalues) return 0;
    if (refused(c, function, ANY_BUT_FATAL, status)) return 1;
    log_format(c, fmi3Error, "%s: nValues = %lu for %lu value references (" MODEL_IDENTIFIER
               " has scalar variables only: nValues must equal nValueReferences)", function, (unsigned long)nvalues,
               (unsigned long)nvr);
    return *status = fmi3Error, 1;
}

static fmi3Status get(Core *c, const char *function, int kind, const fmi3ValueReference vr[], size_t nvr,
                      void *values, size_t nvalues)
{
    int status;
    if (scalar_counts(c, function, nvr, nvalues, &status)) return (fmi3Status)status;
    return (fmi3Status)get_values(c, function, kind, vr, nvr, values);
}

static fmi3Status set(Core *c, const char *function, int kind, const fmi3ValueReference vr[], size_t nvr,
                      const void *values, size_t nvalues)
{
    int status;
    if (scalar_counts(c, function, nvr, nvalues, &status)) return (fmi3Status)status;
    return (fmi3Status)set_values(c, function, kind, vr, nvr, values);
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 v[], size_t n)
{ return get(c, "fmi3GetFloat64", KIND_FLOAT64, vr, nvr, v, n); }
fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 v[], size_t n)
{ return get(c, "fmi3GetInt32", KIND_INT32, vr, nvr, v, n); }
fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean v[], size_t n)
{ return get(c, "fmi3GetBoolean", KIND_BOOLEAN, vr, nvr, v, n); }
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 v[],
                          size_t n)
{ return set(c, "fmi3SetFloat64", KIND_FLOAT64, vr, nvr, v, n); }
fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 v[], size_t n)
{ return set(c, "fmi3SetInt32", KIND_INT32, vr, nvr, v, n); }
fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Boolean v[],
                          size_t n)
{ return set(c, "fmi3SetBoolean", KIND_BOOLEAN, vr, nvr, v, n); }

/* The FMUs have Float64, Int32 and Boolean variables only: a value reference of any other type is unknown. */
static fmi3Status no_such_type(Core *c, const char *function, const char *type, unsigned allowed,
                               const fmi3ValueReference vr[], size_t nvr)
{
    int status;
    if (refused(c, function, allowed, &status)) return (fmi3Status)status;
    if (nvr == 0) return fmi3OK;
    log_format(c, fmi3Error, "%s: value reference %u is not a %s variable (" MODEL_IDENTIFIER " has none)",
               function, vr ? (unsigned)vr[0] : 0u, type);
    return fmi3Error;
}

#define NO_GET(T, CT)                                                                                         \
    fmi3Status fmi3Get##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, CT v[], size_t n)         \
    { (void)v; (void)n; return no_such_type(c, "fmi3Get" #T, #T, READABLE, vr, nvr); }                        \
    fmi3Status fmi3Set##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const CT v[], size_t n)   \
    { (void)v; (void)n; return no_such_type(c, "fmi3Set" #T, #T, WRITABLE, vr, nvr); }
NO_GET(Float32, fmi3Float32)
NO_GET(Int8, fmi3Int8)
NO_GET(UInt8, fmi3UInt8)
NO_GET(Int16, fmi3Int16)
NO_GET(UInt16, fmi3UInt16)
NO_GET(UInt32, fmi3UInt32)
NO_GET(Int64, fmi3Int64)
NO_GET(UInt64, fmi3UInt64)
NO_GET(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t sizes[],
                         fmi3Binary v[], size_t n)
{ (void)sizes; (void)v; (void)n; return no_such_type(c, "fmi3GetBinary", "Binary", READABLE, vr, nvr); }
fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t sizes[],
                         const fmi3Binary v[], size_t n)
{ (void)sizes; (void)v; (void)n; return no_such_type(c, "fmi3SetBinary", "Binary", WRITABLE, vr, nvr); }
fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock v[])
{ (void)v; return no_such_type(c, "fmi3GetClock", "Clock", READABLE, vr, nvr); }
fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock v[])
{ (void)v; return no_such_type(c, "fmi3SetClock", "Clock", WRITABLE, vr, nvr); }

/* ---------------------------------------------------------------------- capabilities not declared */
#define NOT(function, why, ...)                                                                                \
    fmi3Status function(fmi3Instance c, __VA_ARGS__) { return (fmi3Status)unsupported(c, #function, why); }
#define NOT0(function, why)                                                                                    \
    fmi3Status function(fmi3Instance c) { return (fmi3Status)unsupported(c, #function, why); }
#if defined(__GNUC__)
#define U __attribute__((unused))
#else
#define U
#endif

#define NO_STATE "modelDescription.xml: canGetAndSetFMUState=\"false\""
#define NO_SERIALIZE "modelDescription.xml: canSerializeFMUState=\"false\""
#define NO_DEPENDENCIES "modelDescription.xml: providesPerElementDependencies=\"false\" (see <ModelStructure>)"
#define NO_EVENTS "modelDescription.xml: hasEventMode=\"false\" (no events, no clocks)"
#define NO_CLOCKS "the FMU has no clocks"
#define CS_ONLY "co-simulation only: model-exchange functions are not available"

NOT(fmi3GetNumberOfVariableDependencies, NO_DEPENDENCIES, U fmi3ValueReference vr, U size_t *n)
NOT(fmi3GetVariableDependencies, NO_DEPENDENCIES, U fmi3ValueReference dependent, U size_t e[],
    U fmi3ValueReference independents[], U size_t ei[], U fmi3DependencyKind kinds[], U size_t n)
NOT(fmi3GetFMUState, NO_STATE, U fmi3FMUState *state)
NOT(fmi3SetFMUState, NO_STATE, U fmi3FMUState state)
NOT(fmi3FreeFMUState, NO_STATE, U fmi3FMUState *state)
NOT(fmi3SerializedFMUStateSize, NO_SERIALIZE, U fmi3FMUState state, U size_t *size)
NOT(fmi3SerializeFMUState, NO_SERIALIZE, U fmi3FMUState state, U fmi3Byte bytes[], U size_t size)
NOT(fmi3DeserializeFMUState, NO_SERIALIZE, U const fmi3Byte bytes[], U size_t size, U fmi3FMUState *state)
NOT(fmi3GetDirectionalDerivative, "modelDescription.xml: providesDirectionalDerivatives=\"false\"",
    U const fmi3ValueReference unknowns[], U size_t nu, U const fmi3ValueReference knowns[], U size_t nk,
    U const fmi3Float64 seed[], U size_t ns, U fmi3Float64 sensitivity[], U size_t nsens)
NOT(fmi3GetAdjointDerivative, "modelDescription.xml: providesAdjointDerivatives=\"false\"",
    U const fmi3ValueReference unknowns[], U size_t nu, U const fmi3ValueReference knowns[], U size_t nk,
    U const fmi3Float64 seed[], U size_t ns, U fmi3Float64 sensitivity[], U size_t nsens)
NOT0(fmi3EnterConfigurationMode, "the FMU has no structural parameters")
NOT0(fmi3ExitConfigurationMode, "the FMU has no structural parameters")
NOT(fmi3GetIntervalDecimal, NO_CLOCKS, U const fmi3ValueReference vr[], U size_t n, U fmi3Float64 intervals[],
    U fmi3IntervalQualifier q[])
NOT(fmi3GetIntervalFraction, NO_CLOCKS, U const fmi3ValueReference vr[], U size_t n, U fmi3UInt64 counters[],
    U fmi3UInt64 resolutions[], U fmi3IntervalQualifier q[])
NOT(fmi3GetShiftDecimal, NO_CLOCKS, U const fmi3ValueReference vr[], U size_t n, U fmi3Float64 shifts[])
NOT(fmi3GetShiftFraction, NO_CLOCKS, U const fmi3ValueReference vr[], U size_t n, U fmi3UInt64 counters[],
    U fmi3UInt64 resolutions[])
NOT(fmi3SetIntervalDecimal, NO_CLOCKS, U const fmi3ValueReference vr[], U size_t n, U const fmi3Float64 intervals[])
NOT(fmi3SetIntervalFraction, NO_CLOCKS, U const fmi3ValueReference vr[], U size_t n, U const fmi3UInt64 counters[],
    U const fmi3UInt64 resolutions[])
NOT(fmi3SetShiftDecimal, NO_CLOCKS, U const fmi3ValueReference vr[], U size_t n, U const fmi3Float64 shifts[])
NOT(fmi3SetShiftFraction, NO_CLOCKS, U const fmi3ValueReference vr[], U size_t n, U const fmi3UInt64 counters[],
    U const fmi3UInt64 resolutions[])
NOT0(fmi3EnterEventMode, NO_EVENTS)
NOT0(fmi3EvaluateDiscreteStates, NO_EVENTS)
NOT(fmi3UpdateDiscreteStates, NO_EVENTS, U fmi3Boolean *update, U fmi3Boolean *terminate, U fmi3Boolean *nominals,
    U fmi3Boolean *values, U fmi3Boolean *defined, U fmi3Float64 *next)
NOT0(fmi3EnterStepMode, NO_EVENTS " (fmi3ExitInitializationMode enters step mode)")
NOT(fmi3GetOutputDerivatives, "modelDescription.xml: maxOutputDerivativeOrder=\"0\"",
    U const fmi3ValueReference vr[], U size_t nvr, U const fmi3Int32 orders[], U fmi3Float64 values[], U size_t n)
NOT(fmi3ActivateModelPartition, "co-simulation only: no scheduled execution", U fmi3ValueReference clock,
    U fmi3Float64 activationTime)
NOT0(fmi3EnterContinuousTimeMode, CS_ONLY)
NOT(fmi3CompletedIntegratorStep, CS_ONLY, U fmi3Boolean noSet, U fmi3Boolean *enter, U fmi3Boolean *terminate)
NOT(fmi3SetTime, CS_ONLY, U fmi3Float64 time)
NOT(fmi3SetContinuousStates, CS_ONLY, U const fmi3Float64 x[], U size_t n)
NOT(fmi3GetContinuousStateDerivatives, CS_ONLY, U fmi3Float64 dx[], U size_t n)
NOT(fmi3GetEventIndicators, CS_ONLY, U fmi3Float64 z[], U size_t n)
NOT(fmi3GetContinuousStates, CS_ONLY, U fmi3Float64 x[], U size_t n)
NOT(fmi3GetNominalsOfContinuousStates, CS_ONLY, U fmi3Float64 nominals[], U size_t n)
NOT(fmi3GetNumberOfEventIndicators, CS_ONLY, U size_t *n)
NOT(fmi3GetNumberOfContinuousStates, CS_ONLY, U size_t *n)
