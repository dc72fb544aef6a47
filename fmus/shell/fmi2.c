/* FMI 2.0 Co-Simulation and Model Exchange entry points over the shared shell. */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "shell.h"

static void sink2(const Instance *inst, Status status, const char *category, const char *message) {
    const fmi2CallbackFunctions *cb = inst->callback;
    if (!cb || !cb->logger) return;
    /* The logger is printf-like, but many importers (fmpy's Python callbacks) do not format: pass the text
     * as the format unless it holds a '%'. */
    if (strchr(message, '%'))
        cb->logger(inst->env, inst->name, (fmi2Status)status, category, "%s", message);
    else
        cb->logger(inst->env, inst->name, (fmi2Status)status, category, message);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)nCategories;
    (void)categories;
    Instance *inst = c;
    if (!inst) return fmi2Error;
    inst->logging_on = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)fmuResourceLocation;
    (void)visible;
    Instance probe = {.name = (char *)(instanceName ? instanceName : "?"), .sink = sink2,
                      .callback = (void *)functions, .env = functions ? functions->componentEnvironment : NULL};
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        shell_log(&probe, S_ERROR, "fmi2Instantiate: unknown fmuType %d.", (int)fmuType);
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, INSTANTIATION_TOKEN) != 0) {
        shell_log(&probe, S_ERROR, "fmi2Instantiate: GUID \"%s\" does not match \"%s\".", fmuGUID ? fmuGUID : "",
                  INSTANTIATION_TOKEN);
        return NULL;
    }
    return shell_new(instanceName, sink2, probe.env, (void *)functions, loggingOn, fmuType == fmi2ModelExchange);
}

void fmi2FreeInstance(fmi2Component c) { shell_free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    Instance *inst = c;
    if (!shell_allowed(inst, "fmi2SetupExperiment", PHASE_INSTANTIATED)) return fmi2Error;
    inst->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *inst = c;
    if (!inst) return fmi2Error;
    return (fmi2Status)shell_enter_initialization(inst, inst->time);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return (fmi2Status)shell_exit_initialization(c); }
fmi2Status fmi2Terminate(fmi2Component c) { return (fmi2Status)shell_terminate(c); }
fmi2Status fmi2Reset(fmi2Component c) { return (fmi2Status)shell_reset(c); }

#define GETTER(fn, ctype, vtype, convert)                                                                     \
    fmi2Status fn(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, ctype value[]) {                \
        Instance *inst = c;                                                                                   \
        if (!shell_allowed(inst, #fn, PHASE_ANY)) return fmi2Error;                                          \
        if (nvr > 0 && (!vr || !value)) return (fmi2Status)shell_unsupported(inst, #fn " with NULL arrays"); \
        shell_refresh(inst);                                                                                  \
        for (size_t i = 0; i < nvr; i++) {                                                                    \
            if (shell_check_get(inst, #fn, vr[i], vtype) != S_OK) return fmi2Error;                           \
            value[i] = convert(inst->v[vr[i]]);                                                               \
        }                                                                                                     \
        return fmi2OK;                                                                                        \
    }

#define SETTER(fn, ctype, vtype)                                                                              \
    fmi2Status fn(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const ctype value[]) {          \
        Instance *inst = c;                                                                                   \
        if (!shell_allowed(inst, #fn, PHASE_ANY)) return fmi2Error;                                          \
        if (nvr > 0 && (!vr || !value)) return (fmi2Status)shell_unsupported(inst, #fn " with NULL arrays"); \
        for (size_t i = 0; i < nvr; i++)                                                                      \
            if (shell_set(inst, #fn, vr[i], vtype, (double)value[i]) != S_OK) return fmi2Error;               \
        return fmi2OK;                                                                                        \
    }

#define AS_REAL(x) (x)
#define AS_INT(x) ((fmi2Integer)(x))
#define AS_BOOL(x) ((x) != 0.0 ? fmi2True : fmi2False)

GETTER(fmi2GetReal, fmi2Real, T_FLOAT, AS_REAL)
GETTER(fmi2GetInteger, fmi2Integer, T_ENUM, AS_INT)
GETTER(fmi2GetBoolean, fmi2Boolean, T_BOOL, AS_BOOL)
SETTER(fmi2SetReal, fmi2Real, T_FLOAT)
SETTER(fmi2SetInteger, fmi2Integer, T_ENUM)

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Instance *inst = c;
    if (!shell_allowed(inst, "fmi2SetBoolean", PHASE_ANY)) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return (fmi2Status)shell_unsupported(inst, "fmi2SetBoolean with NULL arrays");
    for (size_t i = 0; i < nvr; i++)
        if (shell_set(inst, "fmi2SetBoolean", vr[i], T_BOOL, value[i] ? 1.0 : 0.0) != S_OK) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : (fmi2Status)shell_unsupported(c, "fmi2GetString (the model has no strings)");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : (fmi2Status)shell_unsupported(c, "fmi2SetString (the model has no strings)");
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) { return (fmi2Status)shell_get_state(c, state); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) { return (fmi2Status)shell_set_state(c, state); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) { return (fmi2Status)shell_free_state(c, state); }

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)state;
    if (!c || !size) return fmi2Error;
    *size = sizeof(SavedState);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    return (fmi2Status)shell_serialize(c, state, (unsigned char *)bytes, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    return (fmi2Status)shell_deserialize(c, (const unsigned char *)bytes, size, state);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return (fmi2Status)shell_unsupported(c, "fmi2GetDirectionalDerivative");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return (fmi2Status)shell_unsupported(c, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return (fmi2Status)shell_unsupported(c, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    return (fmi2Status)shell_do_step(c, currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) { return (fmi2Status)shell_unsupported(c, "fmi2CancelStep"); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    (void)value;
    return (fmi2Status)shell_unsupported(c, "fmi2GetStatus (doStep never runs asynchronously)");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *inst = c;
    if (!inst || !value || s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = inst->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    return (fmi2Status)shell_unsupported(c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *inst = c;
    if (!inst || !value || s != fmi2Terminated) return fmi2Discard;
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    return (fmi2Status)shell_unsupported(c, "fmi2GetStringStatus");
}

/* --- Model Exchange --------------------------------------------------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    return shell_model_exchange(c, "fmi2EnterEventMode") ? fmi2OK : fmi2Error;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    if (!shell_model_exchange(c, "fmi2NewDiscreteStates")) return fmi2Error;
    if (!info) return (fmi2Status)shell_unsupported(c, "fmi2NewDiscreteStates with a NULL event info");
    /* No discrete states, no time events: one pass settles everything. */
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    return shell_model_exchange(c, "fmi2EnterContinuousTimeMode") ? fmi2OK : fmi2Error;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!shell_model_exchange(c, "fmi2CompletedIntegratorStep")) return fmi2Error;
    if (enterEventMode) *enterEventMode = fmi2False;
    if (terminateSimulation) *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) { return (fmi2Status)shell_set_time(c, time); }

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    return (fmi2Status)shell_set_states(c, x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    return (fmi2Status)shell_get_derivatives(c, derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators;
    return ni == 0 ? fmi2OK : (fmi2Status)shell_unsupported(c, "fmi2GetEventIndicators (the model has none)");
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    return (fmi2Status)shell_get_states(c, x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    return (fmi2Status)shell_get_nominals(c, x_nominal, nx);
}
