/* The shared FMI shell: every model folder provides only config.h (identifier, token, value references)
 * and model.c (the variable table and the equations). The shell owns the FMI entry points, the argument
 * and call-sequence checks, logging and FMU-state save/restore, once, for FMI 2.0 and FMI 3.0. */
#ifndef FATIGUE_SHELL_H
#define FATIGUE_SHELL_H

#include <stdbool.h>
#include <stddef.h>

#include "config.h"

/* Every variable lives in one array of doubles indexed by its value reference; Booleans are 0/1 and
 * enumerations whole numbers. The type says which get/set family may touch it. */
typedef enum { T_FLOAT, T_ENUM, T_BOOL } VarType;
typedef enum { C_INDEPENDENT, C_PARAMETER, C_CALCULATED, C_INPUT, C_OUTPUT, C_LOCAL } Causality;

typedef struct {
    const char *name;
    VarType type;
    Causality causality;
    double min, max; /* range a set value must lie in */
} VarInfo;

/* --- provided by the model ------------------------------------------------------------------------ */
extern const VarInfo model_vars[N_VARS];
/* Model Exchange: the value references of the continuous states and of their derivatives, in state order. */
extern const unsigned model_states[N_STATES];
extern const unsigned model_derivatives[N_STATES];
/* Start values of every variable. */
void model_set_defaults(double v[N_VARS]);
/* Check the parameters and compute the initial state and outputs; NULL on success, else why not. `set` tells
 * which variables the importer set; a non-empty `warning` (of `size` bytes) is logged as a warning. */
const char *model_initialize(double v[N_VARS], const bool set[N_VARS], char *warning, size_t size);
/* Co-Simulation: advance by h > 0 with the inputs held constant and refresh the outputs; NULL on success. */
const char *model_do_step(double v[N_VARS], double h);
/* Model Exchange: the derivatives and the outputs from the states and the inputs. */
void model_evaluate(double v[N_VARS]);

/* --- the shell ------------------------------------------------------------------------------------ */
typedef enum { PHASE_INSTANTIATED = 1, PHASE_INIT = 2, PHASE_STEP = 4, PHASE_TERMINATED = 8 } Phase;
#define PHASE_ANY (PHASE_INSTANTIATED | PHASE_INIT | PHASE_STEP | PHASE_TERMINATED)

/* Same numbering in FMI 2 and FMI 3. */
typedef enum { S_OK = 0, S_WARNING = 1, S_DISCARD = 2, S_ERROR = 3, S_FATAL = 4 } Status;

typedef struct Instance Instance;
typedef void (*LogSink)(const Instance *inst, Status status, const char *category, const char *message);

struct Instance {
    double v[N_VARS];
    bool set[N_VARS]; /* set by the importer since instantiation (or reset) */
    double time;
    Phase phase;
    bool model_exchange; /* instantiated for Model Exchange (else Co-Simulation) */
    bool logging_on;
    char *name;
    LogSink sink;
    void *env;      /* the importer's environment pointer */
    void *callback; /* the importer's logger, called by sink */
};

typedef struct {
    unsigned magic;
    double v[N_VARS];
    double time;
    Phase phase;
} SavedState;

Instance *shell_new(const char *name, LogSink sink, void *env, void *callback, bool logging_on, bool model_exchange);
void shell_free(Instance *inst);
void shell_log(const Instance *inst, Status status, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
/* false (and an error logged) when `function` is called outside `phases`. */
bool shell_allowed(Instance *inst, const char *function, int phases);
Status shell_check_get(Instance *inst, const char *function, unsigned vr, VarType type);
Status shell_set(Instance *inst, const char *function, unsigned vr, VarType type, double value);
Status shell_enter_initialization(Instance *inst, double start_time);
Status shell_exit_initialization(Instance *inst);
Status shell_do_step(Instance *inst, double current_time, double h);
Status shell_terminate(Instance *inst);
Status shell_reset(Instance *inst);
Status shell_get_state(Instance *inst, void **state);
Status shell_set_state(Instance *inst, const void *state);
Status shell_free_state(Instance *inst, void **state);
Status shell_serialize(Instance *inst, const void *state, unsigned char *bytes, size_t size);
Status shell_deserialize(Instance *inst, const unsigned char *bytes, size_t size, void **state);
Status shell_unsupported(Instance *inst, const char *function);
/* Model Exchange: the outputs and derivatives follow the states and inputs (called before every get). */
void shell_refresh(Instance *inst);
/* false (and an error logged) unless a Model Exchange instance past initialisation calls `function`. */
bool shell_model_exchange(Instance *inst, const char *function);
Status shell_set_time(Instance *inst, double time);
Status shell_set_states(Instance *inst, const double x[], size_t n);
Status shell_get_states(Instance *inst, double x[], size_t n);
Status shell_get_derivatives(Instance *inst, double dx[], size_t n);
Status shell_get_nominals(Instance *inst, double x[], size_t n);

#endif
