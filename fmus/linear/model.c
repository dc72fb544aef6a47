/* Linear fatigue (Urrea 2025): f = min(1, f0 + rate_scale * k * working time); no recovery. */
#include <math.h>

#include "shell.h"

/* Reported when the operator can hold the current load for ever (at rest, or never reaching failure). */
#define ENDURANCE_UNBOUNDED 1.0e9

const VarInfo model_vars[N_VARS] = {
    [VR_time] = {"time", T_FLOAT, C_INDEPENDENT, -INFINITY, INFINITY},
    [VR_TL] = {"TL", T_FLOAT, C_INPUT, 0.0, 1.0},
    [VR_rest] = {"rest", T_BOOL, C_INPUT, 0.0, 1.0},
    [VR_fatigue] = {"fatigue", T_FLOAT, C_OUTPUT, 0.0, 1.0},
    [VR_residual_capacity] = {"residual_capacity", T_FLOAT, C_OUTPUT, 0.0, 1.0},
    [VR_failure] = {"failure", T_BOOL, C_OUTPUT, 0.0, 1.0},
    [VR_endurance_time_remaining] = {"endurance_time_remaining", T_FLOAT, C_OUTPUT, 0.0, INFINITY},
    [VR_working_time] = {"working_time", T_FLOAT, C_OUTPUT, 0.0, INFINITY},
    [VR_k] = {"k", T_FLOAT, C_PARAMETER, 0.0, INFINITY},
    [VR_fatigue_start] = {"fatigue_start", T_FLOAT, C_PARAMETER, 0.0, 1.0},
    [VR_rest_threshold] = {"rest_threshold", T_FLOAT, C_PARAMETER, 0.0, 1.0},
    [VR_rate_scale] = {"rate_scale", T_FLOAT, C_PARAMETER, 0.0, INFINITY},
    [VR_der_working_time] = {"der(working_time)", T_FLOAT, C_LOCAL, -INFINITY, INFINITY},
};

const unsigned model_states[N_STATES] = {VR_working_time};
const unsigned model_derivatives[N_STATES] = {VR_der_working_time};

void model_set_defaults(double v[N_VARS]) {
    for (int i = 0; i < N_VARS; i++) v[i] = 0.0;
    v[VR_k] = 5e-3;
    v[VR_fatigue_start] = 0.2;
    v[VR_rest_threshold] = 0.0;
    v[VR_rate_scale] = 1.0;
}

/* The fatigue rate in use: rate_scale (a sensitivity knob, 1 by default) times k. */
static double rate(const double v[N_VARS]) { return v[VR_rate_scale] * v[VR_k]; }

static int working(const double v[N_VARS]) { return v[VR_rest] == 0.0 && v[VR_TL] > v[VR_rest_threshold]; }

static void outputs(double v[N_VARS]) {
    /* Recomputed from the working time, not accumulated, so that f is exactly f0 + rate * W. */
    double f = fmin(1.0, v[VR_fatigue_start] + rate(v) * v[VR_working_time]);
    double load = working(v) ? v[VR_TL] : 0.0;
    v[VR_fatigue] = f;
    v[VR_residual_capacity] = 1.0 - f;
    v[VR_failure] = (1.0 - f) < load;
    if (v[VR_failure] != 0.0)
        v[VR_endurance_time_remaining] = 0.0;
    else if (load > 0.0 && rate(v) > 0.0)
        v[VR_endurance_time_remaining] = (1.0 - load - f) / rate(v);
    else
        v[VR_endurance_time_remaining] = ENDURANCE_UNBOUNDED;
}

const char *model_initialize(double v[N_VARS], const bool set[N_VARS], char *warning, size_t size) {
    (void)set;
    (void)warning;
    (void)size;
    if (!(v[VR_rate_scale] > 0.0)) return "rate_scale must be > 0";
    v[VR_working_time] = 0.0;
    outputs(v);
    return NULL;
}

void model_evaluate(double v[N_VARS]) {
    v[VR_der_working_time] = working(v) ? 1.0 : 0.0;
    outputs(v);
}

const char *model_do_step(double v[N_VARS], double h) {
    if (working(v)) v[VR_working_time] += h;
    outputs(v);
    return NULL;
}
