/* Version-neutral part of the FMI shell: instance life cycle, checks, logging and FMU state. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "shell.h"

#define STATE_MAGIC 0x46415447u /* "FATG": rejects foreign or truncated serialized states */

static const char *phase_name(Phase phase) {
    switch (phase) {
    case PHASE_INSTANTIATED: return "instantiated";
    case PHASE_INIT: return "initialization mode";
    case PHASE_STEP: return "step mode";
    case PHASE_TERMINATED: return "terminated";
    }
    return "unknown";
}

Instance *shell_new(const char *name, LogSink sink, void *env, void *callback, bool logging_on, bool model_exchange) {
    Instance *inst = calloc(1, sizeof(Instance));
    if (!inst) return NULL;
    size_t n = strlen(name ? name : "") + 1;
    inst->name = malloc(n);
    if (!inst->name) {
        free(inst);
        return NULL;
    }
    memcpy(inst->name, name ? name : "", n);
    inst->sink = sink;
    inst->env = env;
    inst->callback = callback;
    inst->logging_on = logging_on;
    inst->model_exchange = model_exchange;
    inst->phase = PHASE_INSTANTIATED;
    model_set_defaults(inst->v);
    return inst;
}

void shell_free(Instance *inst) {
    if (!inst) return;
    free(inst->name);
    free(inst);
}

void shell_log(const Instance *inst, Status status, const char *fmt, ...) {
    /* Errors and warnings are always reported; everything else only with debug logging on. */
    if (!inst || !inst->sink || (status == S_OK && !inst->logging_on)) return;
    char message[512];
    va_list args;
    va_start(args, fmt);
    vsnprintf(message, sizeof message, fmt, args);
    va_end(args);
    const char *category = status >= S_ERROR ? "logStatusError" : status == S_OK ? "logEvents" : "logStatusWarning";
    inst->sink(inst, status, category, message);
}

bool shell_allowed(Instance *inst, const char *function, int phases) {
    if (!inst) return false;
    if (inst->phase & phases) return true;
    shell_log(inst, S_ERROR, "%s must not be called in %s.", function, phase_name(inst->phase));
    return false;
}

static Status check_vr(Instance *inst, const char *function, unsigned vr, VarType type) {
    static const char *type_names[] = {"Float64/Real", "Int64/Integer (enumeration)", "Boolean"};
    if (vr >= N_VARS) {
        shell_log(inst, S_ERROR, "%s: unknown value reference %u.", function, vr);
        return S_ERROR;
    }
    if (model_vars[vr].type != type) {
        shell_log(inst, S_ERROR, "%s: variable \"%s\" (value reference %u) is of type %s.", function,
                  model_vars[vr].name, vr, type_names[model_vars[vr].type]);
        return S_ERROR;
    }
    return S_OK;
}

Status shell_check_get(Instance *inst, const char *function, unsigned vr, VarType type) {
    return check_vr(inst, function, vr, type);
}

Status shell_set(Instance *inst, const char *function, unsigned vr, VarType type, double value) {
    Status status = check_vr(inst, function, vr, type);
    if (status != S_OK) return status;
    const VarInfo *var = &model_vars[vr];
    int phases = var->causality == C_INPUT ? (PHASE_INSTANTIATED | PHASE_INIT | PHASE_STEP)
                 : var->causality == C_PARAMETER ? (PHASE_INSTANTIATED | PHASE_INIT)
                                                 : 0;
    if (phases == 0) {
        shell_log(inst, S_ERROR, "%s: variable \"%s\" is not an input or parameter and cannot be set.", function,
                  var->name);
        return S_ERROR;
    }
    if (!(inst->phase & phases)) {
        shell_log(inst, S_ERROR, "%s: variable \"%s\" cannot be set in %s.", function, var->name,
                  phase_name(inst->phase));
        return S_ERROR;
    }
    if (!(value >= var->min && value <= var->max)) { /* written so that NaN fails too */
        shell_log(inst, S_ERROR, "%s: %s = %g is outside [%g, %g].", function, var->name, value, var->min, var->max);
        return S_ERROR;
    }
    inst->v[vr] = value;
    inst->set[vr] = true;
    return S_OK;
}

Status shell_enter_initialization(Instance *inst, double start_time) {
    if (!shell_allowed(inst, "EnterInitializationMode", PHASE_INSTANTIATED)) return S_ERROR;
    if (!isfinite(start_time)) {
        shell_log(inst, S_ERROR, "EnterInitializationMode: start time %g is not finite.", start_time);
        return S_ERROR;
    }
    inst->time = start_time;
    inst->v[0] = start_time;
    inst->phase = PHASE_INIT;
    return S_OK;
}

Status shell_exit_initialization(Instance *inst) {
    if (!shell_allowed(inst, "ExitInitializationMode", PHASE_INIT)) return S_ERROR;
    char warning[256] = "";
    const char *problem = model_initialize(inst->v, inst->set, warning, sizeof warning);
    if (problem) {
        shell_log(inst, S_ERROR, "ExitInitializationMode: %s", problem);
        return S_ERROR;
    }
    inst->phase = PHASE_STEP;
    if (warning[0]) {
        shell_log(inst, S_WARNING, "ExitInitializationMode: %s", warning);
        return S_WARNING;
    }
    return S_OK;
}

Status shell_do_step(Instance *inst, double current_time, double h) {
    if (!shell_allowed(inst, "DoStep", PHASE_STEP)) return S_ERROR;
    if (inst->model_exchange) {
        shell_log(inst, S_ERROR, "DoStep: this instance was instantiated for Model Exchange.");
        return S_ERROR;
    }
    if (!(h >= 0.0) || !isfinite(h)) {
        shell_log(inst, S_ERROR, "DoStep: communication step size %g must be finite and >= 0.", h);
        return S_ERROR;
    }
    /* The master's clock must match ours (after a restored state too): a mismatch is a master bug. */
    if (fabs(current_time - inst->time) > 1e-9 * fmax(1.0, fabs(inst->time))) {
        shell_log(inst, S_ERROR, "DoStep: currentCommunicationPoint %.17g differs from the FMU time %.17g.",
                  current_time, inst->time);
        return S_ERROR;
    }
    if (h > 0.0) {
        const char *problem = model_do_step(inst->v, h);
        if (problem) {
            shell_log(inst, S_ERROR, "DoStep at t = %g s: %s", current_time, problem);
            return S_ERROR;
        }
    }
    inst->time = current_time + h;
    inst->v[0] = inst->time;
    return S_OK;
}

Status shell_terminate(Instance *inst) {
    if (!shell_allowed(inst, "Terminate", PHASE_STEP | PHASE_INIT)) return S_ERROR;
    inst->phase = PHASE_TERMINATED;
    return S_OK;
}

Status shell_reset(Instance *inst) {
    if (!shell_allowed(inst, "Reset", PHASE_ANY)) return S_ERROR;
    model_set_defaults(inst->v);
    memset(inst->set, 0, sizeof inst->set);
    inst->time = 0.0;
    inst->phase = PHASE_INSTANTIATED;
    return S_OK;
}

Status shell_get_state(Instance *inst, void **state) {
    if (!shell_allowed(inst, "GetFMUState", PHASE_INIT | PHASE_STEP | PHASE_TERMINATED)) return S_ERROR;
    if (!state) {
        shell_log(inst, S_ERROR, "GetFMUState: state pointer is NULL.");
        return S_ERROR;
    }
    /* A non-NULL *state is a state of ours to overwrite in place (no allocation per look-ahead). */
    SavedState *saved = *state ? (SavedState *)*state : malloc(sizeof(SavedState));
    if (!saved) {
        shell_log(inst, S_ERROR, "GetFMUState: out of memory.");
        return S_ERROR;
    }
    saved->magic = STATE_MAGIC;
    memcpy(saved->v, inst->v, sizeof inst->v);
    saved->time = inst->time;
    saved->phase = inst->phase;
    *state = saved;
    return S_OK;
}

Status shell_set_state(Instance *inst, const void *state) {
    if (!shell_allowed(inst, "SetFMUState", PHASE_INIT | PHASE_STEP | PHASE_TERMINATED)) return S_ERROR;
    const SavedState *saved = state;
    if (!saved || saved->magic != STATE_MAGIC) {
        shell_log(inst, S_ERROR, "SetFMUState: not a state of this FMU.");
        return S_ERROR;
    }
    memcpy(inst->v, saved->v, sizeof inst->v);
    inst->time = saved->time;
    inst->phase = saved->phase;
    return S_OK;
}

Status shell_free_state(Instance *inst, void **state) {
    if (!inst) return S_ERROR;
    if (state && *state) {
        free(*state);
        *state = NULL;
    }
    return S_OK;
}

Status shell_serialize(Instance *inst, const void *state, unsigned char *bytes, size_t size) {
    if (!state || !bytes || size != sizeof(SavedState)) {
        shell_log(inst, S_ERROR, "SerializeFMUState: needs a state and a buffer of %zu bytes.", sizeof(SavedState));
        return S_ERROR;
    }
    memcpy(bytes, state, size);
    return S_OK;
}

Status shell_deserialize(Instance *inst, const unsigned char *bytes, size_t size, void **state) {
    SavedState probe;
    if (!bytes || !state || size != sizeof(SavedState)) {
        shell_log(inst, S_ERROR, "DeserializeFMUState: expected %zu bytes, got %zu.", sizeof(SavedState), size);
        return S_ERROR;
    }
    memcpy(&probe, bytes, size);
    if (probe.magic != STATE_MAGIC) {
        shell_log(inst, S_ERROR, "DeserializeFMUState: not a serialized state of this FMU.");
        return S_ERROR;
    }
    SavedState *saved = *state ? (SavedState *)*state : malloc(sizeof(SavedState));
    if (!saved) return S_ERROR;
    *saved = probe;
    *state = saved;
    return S_OK;
}

Status shell_unsupported(Instance *inst, const char *function) {
    shell_log(inst, S_ERROR, "%s is not supported by this FMU.", function);
    return S_ERROR;
}

/* --- Model Exchange --------------------------------------------------------------------------------- */

void shell_refresh(Instance *inst) {
    if (inst && inst->model_exchange && inst->phase == PHASE_STEP) model_evaluate(inst->v);
}

bool shell_model_exchange(Instance *inst, const char *function) {
    if (!shell_allowed(inst, function, PHASE_STEP)) return false;
    if (inst->model_exchange) return true;
    shell_log(inst, S_ERROR, "%s: this instance was instantiated for Co-Simulation.", function);
    return false;
}

static bool check_n(Instance *inst, const char *function, const void *array, size_t n) {
    if (n == N_STATES && array) return true;
    shell_log(inst, S_ERROR, "%s: the model has %d continuous state(s), got %zu%s.", function, N_STATES, n,
              array ? "" : " and a NULL array");
    return false;
}

Status shell_set_time(Instance *inst, double time) {
    if (!shell_model_exchange(inst, "SetTime")) return S_ERROR;
    if (!isfinite(time)) {
        shell_log(inst, S_ERROR, "SetTime: time %g is not finite.", time);
        return S_ERROR;
    }
    inst->time = time;
    inst->v[0] = time;
    return S_OK;
}

Status shell_set_states(Instance *inst, const double x[], size_t n) {
    if (!shell_model_exchange(inst, "SetContinuousStates") || !check_n(inst, "SetContinuousStates", x, n))
        return S_ERROR;
    for (size_t i = 0; i < n; i++) {
        if (!isfinite(x[i])) {
            shell_log(inst, S_ERROR, "SetContinuousStates: %s = %g is not finite.", model_vars[model_states[i]].name,
                      x[i]);
            return S_ERROR;
        }
        inst->v[model_states[i]] = x[i];
    }
    return S_OK;
}

Status shell_get_states(Instance *inst, double x[], size_t n) {
    if (!shell_model_exchange(inst, "GetContinuousStates") || !check_n(inst, "GetContinuousStates", x, n))
        return S_ERROR;
    for (size_t i = 0; i < n; i++) x[i] = inst->v[model_states[i]];
    return S_OK;
}

Status shell_get_derivatives(Instance *inst, double dx[], size_t n) {
    if (!shell_model_exchange(inst, "GetDerivatives") || !check_n(inst, "GetDerivatives", dx, n)) return S_ERROR;
    model_evaluate(inst->v);
    for (size_t i = 0; i < n; i++) dx[i] = inst->v[model_derivatives[i]];
    return S_OK;
}

Status shell_get_nominals(Instance *inst, double x[], size_t n) {
    /* Allowed from instantiation on; every state of these models is a fraction or a time of order one. */
    if (!shell_allowed(inst, "GetNominalsOfContinuousStates", PHASE_ANY) ||
        !check_n(inst, "GetNominalsOfContinuousStates", x, n))
        return S_ERROR;
    for (size_t i = 0; i < n; i++) x[i] = 1.0;
    return S_OK;
}
