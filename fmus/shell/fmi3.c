/* FMI 3.0 Co-Simulation and Model Exchange entry points over the shared shell. Every one of the standard's
 * functions exists (importers such as fmpy bind all of them); those a fatigue model has no use for report an
 * error. */
#include <string.h>

#include "fmi3Functions.h"
#include "shell.h"

static void sink3(const Instance *inst, Status status, const char *category, const char *message) {
    fmi3LogMessageCallback log = (fmi3LogMessageCallback)inst->callback;
    if (log) log(inst->env, (fmi3Status)status, category, message);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    (void)nCategories;
    (void)categories;
    Instance *inst = instance;
    if (!inst) return fmi3Error;
    inst->logging_on = loggingOn;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath;
    (void)visible;
    Instance probe = {.name = (char *)(instanceName ? instanceName : "?"), .sink = sink3,
                      .callback = (void *)logMessage, .env = instanceEnvironment};
    if (!instantiationToken || strcmp(instantiationToken, INSTANTIATION_TOKEN) != 0) {
        shell_log(&probe, S_ERROR, "fmi3InstantiateModelExchange: instantiation token \"%s\" does not match \"%s\".",
                  instantiationToken ? instantiationToken : "", INSTANTIATION_TOKEN);
        return NULL;
    }
    return shell_new(instanceName, sink3, instanceEnvironment, (void *)logMessage, loggingOn, true);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    Instance probe = {.name = (char *)(instanceName ? instanceName : "?"), .sink = sink3,
                      .callback = (void *)logMessage, .env = instanceEnvironment};
    if (!instantiationToken || strcmp(instantiationToken, INSTANTIATION_TOKEN) != 0) {
        shell_log(&probe, S_ERROR, "fmi3InstantiateCoSimulation: instantiation token \"%s\" does not match \"%s\".",
                  instantiationToken ? instantiationToken : "", INSTANTIATION_TOKEN);
        return NULL;
    }
    if (eventModeUsed) {
        shell_log(&probe, S_ERROR, "fmi3InstantiateCoSimulation: event mode is not supported.");
        return NULL;
    }
    return shell_new(instanceName, sink3, instanceEnvironment, (void *)logMessage, loggingOn, false);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "this FMU supports Co-Simulation and Model Exchange only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { shell_free(instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    return (fmi3Status)shell_enter_initialization(instance, startTime);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    return (fmi3Status)shell_exit_initialization(instance);
}
fmi3Status fmi3Terminate(fmi3Instance instance) { return (fmi3Status)shell_terminate(instance); }
fmi3Status fmi3Reset(fmi3Instance instance) { return (fmi3Status)shell_reset(instance); }

#define GETTER(fn, ctype, vtype, convert)                                                                      \
    fmi3Status fn(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, ctype values[],          \
                  size_t nValues) {                                                                            \
        Instance *inst = instance;                                                                             \
        if (!shell_allowed(inst, #fn, PHASE_ANY)) return fmi3Error;                                           \
        if (nValues != nvr) {                                                                                  \
            shell_log(inst, S_ERROR, #fn ": %zu values for %zu value references (all are scalars).", nValues, \
                      nvr);                                                                                    \
            return fmi3Error;                                                                                  \
        }                                                                                                      \
        shell_refresh(inst);                                                                                   \
        for (size_t i = 0; i < nvr; i++) {                                                                     \
            if (shell_check_get(inst, #fn, vr[i], vtype) != S_OK) return fmi3Error;                            \
            values[i] = convert(inst->v[vr[i]]);                                                               \
        }                                                                                                      \
        return fmi3OK;                                                                                         \
    }

#define SETTER(fn, ctype, vtype, convert)                                                                      \
    fmi3Status fn(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const ctype values[],    \
                  size_t nValues) {                                                                            \
        Instance *inst = instance;                                                                             \
        if (!shell_allowed(inst, #fn, PHASE_ANY)) return fmi3Error;                                           \
        if (nValues != nvr) {                                                                                  \
            shell_log(inst, S_ERROR, #fn ": %zu values for %zu value references (all are scalars).", nValues, \
                      nvr);                                                                                    \
            return fmi3Error;                                                                                  \
        }                                                                                                      \
        for (size_t i = 0; i < nvr; i++)                                                                       \
            if (shell_set(inst, #fn, vr[i], vtype, convert(values[i])) != S_OK) return fmi3Error;              \
        return fmi3OK;                                                                                         \
    }

/* Types the models do not use: any value reference is the wrong type. */
#define NO_GETTER(fn, ctype)                                                                                   \
    fmi3Status fn(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, ctype values[],          \
                  size_t nValues) {                                                                            \
        (void)vr;                                                                                              \
        (void)values;                                                                                          \
        (void)nValues;                                                                                         \
        return nvr == 0 ? fmi3OK : (fmi3Status)shell_unsupported(instance, #fn " (no variable of this type)"); \
    }
#define NO_SETTER(fn, ctype) NO_GETTER(fn, const ctype)

#define AS_DOUBLE(x) ((double)(x))
#define AS_INT64(x) ((fmi3Int64)(x))
#define AS_BOOL(x) ((x) != 0.0)
#define FROM_BOOL(x) ((x) ? 1.0 : 0.0)

GETTER(fmi3GetFloat64, fmi3Float64, T_FLOAT, AS_DOUBLE)
GETTER(fmi3GetInt64, fmi3Int64, T_ENUM, AS_INT64)
GETTER(fmi3GetBoolean, fmi3Boolean, T_BOOL, AS_BOOL)
SETTER(fmi3SetFloat64, fmi3Float64, T_FLOAT, AS_DOUBLE)
SETTER(fmi3SetInt64, fmi3Int64, T_ENUM, AS_DOUBLE)
SETTER(fmi3SetBoolean, fmi3Boolean, T_BOOL, FROM_BOOL)

NO_GETTER(fmi3GetFloat32, fmi3Float32)
NO_GETTER(fmi3GetInt8, fmi3Int8)
NO_GETTER(fmi3GetUInt8, fmi3UInt8)
NO_GETTER(fmi3GetInt16, fmi3Int16)
NO_GETTER(fmi3GetUInt16, fmi3UInt16)
NO_GETTER(fmi3GetInt32, fmi3Int32)
NO_GETTER(fmi3GetUInt32, fmi3UInt32)
NO_GETTER(fmi3GetUInt64, fmi3UInt64)
NO_GETTER(fmi3GetString, fmi3String)
NO_SETTER(fmi3SetFloat32, fmi3Float32)
NO_SETTER(fmi3SetInt8, fmi3Int8)
NO_SETTER(fmi3SetUInt8, fmi3UInt8)
NO_SETTER(fmi3SetInt16, fmi3Int16)
NO_SETTER(fmi3SetUInt16, fmi3UInt16)
NO_SETTER(fmi3SetInt32, fmi3Int32)
NO_SETTER(fmi3SetUInt32, fmi3UInt32)
NO_SETTER(fmi3SetUInt64, fmi3UInt64)
NO_SETTER(fmi3SetString, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    (void)vr;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return nvr == 0 ? fmi3OK : (fmi3Status)shell_unsupported(instance, "fmi3GetBinary");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)vr;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return nvr == 0 ? fmi3OK : (fmi3Status)shell_unsupported(instance, "fmi3SetBinary");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr;
    (void)values;
    return nvr == 0 ? fmi3OK : (fmi3Status)shell_unsupported(instance, "fmi3GetClock");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[]) {
    (void)vr;
    (void)values;
    return nvr == 0 ? fmi3OK : (fmi3Status)shell_unsupported(instance, "fmi3SetClock");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference;
    (void)nDependencies;
    return (fmi3Status)shell_unsupported(instance, "fmi3GetNumberOfVariableDependencies");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return (fmi3Status)shell_unsupported(instance, "fmi3GetVariableDependencies");
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return (fmi3Status)shell_get_state(instance, FMUState);
}
fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    return (fmi3Status)shell_set_state(instance, FMUState);
}
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return (fmi3Status)shell_free_state(instance, FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    (void)FMUState;
    if (!instance || !size) return fmi3Error;
    *size = sizeof(SavedState);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    return (fmi3Status)shell_serialize(instance, FMUState, serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    return (fmi3Status)shell_deserialize(instance, serializedState, size, FMUState);
}

#define DERIVATIVE(fn)                                                                                         \
    fmi3Status fn(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,              \
                  const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,    \
                  fmi3Float64 sensitivity[], size_t nSensitivity) {                                           \
        (void)unknowns;                                                                                        \
        (void)nUnknowns;                                                                                       \
        (void)knowns;                                                                                          \
        (void)nKnowns;                                                                                         \
        (void)seed;                                                                                            \
        (void)nSeed;                                                                                           \
        (void)sensitivity;                                                                                     \
        (void)nSensitivity;                                                                                    \
        return (fmi3Status)shell_unsupported(instance, #fn);                                                   \
    }
DERIVATIVE(fmi3GetDirectionalDerivative)
DERIVATIVE(fmi3GetAdjointDerivative)

#define NO_ARGS(fn)                                                                                            \
    fmi3Status fn(fmi3Instance instance) { return (fmi3Status)shell_unsupported(instance, #fn); }
NO_ARGS(fmi3EnterConfigurationMode)
NO_ARGS(fmi3ExitConfigurationMode)
NO_ARGS(fmi3EvaluateDiscreteStates)

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    return shell_model_exchange(instance, "fmi3EnterContinuousTimeMode") ? fmi3OK : fmi3Error;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    return shell_model_exchange(instance, "fmi3EnterEventMode") ? fmi3OK : fmi3Error;
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    /* Only reachable from Co-Simulation's event mode, which this FMU does not offer. */
    return (fmi3Status)shell_unsupported(instance, "fmi3EnterStepMode");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr;
    (void)nvr;
    (void)intervals;
    (void)qualifiers;
    return (fmi3Status)shell_unsupported(instance, "fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    return (fmi3Status)shell_unsupported(instance, "fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[]) {
    (void)vr;
    (void)nvr;
    (void)shifts;
    return (fmi3Status)shell_unsupported(instance, "fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    return (fmi3Status)shell_unsupported(instance, "fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)vr;
    (void)nvr;
    (void)intervals;
    return (fmi3Status)shell_unsupported(instance, "fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    return (fmi3Status)shell_unsupported(instance, "fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)vr;
    (void)nvr;
    (void)shifts;
    return (fmi3Status)shell_unsupported(instance, "fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    return (fmi3Status)shell_unsupported(instance, "fmi3SetShiftFraction");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    if (!shell_model_exchange(instance, "fmi3UpdateDiscreteStates")) return fmi3Error;
    /* No discrete states, no time events: one pass settles everything. */
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    if (nextEventTime) *nextEventTime = 0.0;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!shell_model_exchange(instance, "fmi3CompletedIntegratorStep")) return fmi3Error;
    if (enterEventMode) *enterEventMode = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) { return (fmi3Status)shell_set_time(instance, time); }

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 values[], size_t n) {
    return (fmi3Status)shell_set_states(instance, values, n);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 values[], size_t n) {
    return (fmi3Status)shell_get_derivatives(instance, values, n);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 values[], size_t n) {
    (void)values;
    return n == 0 ? fmi3OK : (fmi3Status)shell_unsupported(instance, "fmi3GetEventIndicators (the model has none)");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 values[], size_t n) {
    return (fmi3Status)shell_get_states(instance, values, n);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 values[], size_t n) {
    return (fmi3Status)shell_get_nominals(instance, values, n);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    if (!instance || !nEventIndicators) return fmi3Error;
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    if (!instance || !nContinuousStates) return fmi3Error;
    *nContinuousStates = N_STATES;
    return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr;
    (void)nvr;
    (void)orders;
    (void)values;
    (void)nValues;
    return (fmi3Status)shell_unsupported(instance, "fmi3GetOutputDerivatives");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    Instance *inst = instance;
    Status status = shell_do_step(inst, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = false;
    if (terminateSimulation) *terminateSimulation = false;
    if (earlyReturn) *earlyReturn = false;
    if (lastSuccessfulTime && inst) *lastSuccessfulTime = inst->time;
    return (fmi3Status)status;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference;
    (void)activationTime;
    return (fmi3Status)shell_unsupported(instance, "fmi3ActivateModelPartition");
}
