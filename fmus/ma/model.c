/* Dynamic muscle fatigue model of Ma et al. 2009 with the recovery term of Ma et al. 2010.
 * x = Fcem/MVC (residual capacity): dx/dt = -s k x TL under load, dx/dt = R (1 - x) at rest; f = 1 - x;
 * s = rate_scale (a sensitivity knob, 1 by default) scales fatigue only, not recovery.
 * Both are linear with the input held over a step, so each step is the exact exponential update.
 * A persistent offset (the study's f0) is reported on top: fatigue = offset + (1 - offset) * (1 - x). */
#include <math.h>

#include "shell.h"

#define ENDURANCE_UNBOUNDED 1.0e9

const VarInfo model_vars[N_VARS] = {
    [VR_time] = {"time", T_FLOAT, C_INDEPENDENT, -INFINITY, INFINITY},
    [VR_TL] = {"TL", T_FLOAT, C_INPUT, 0.0, 1.0},
    [VR_rest] = {"rest", T_BOOL, C_INPUT, 0.0, 1.0},
    [VR_fatigue] = {"fatigue", T_FLOAT, C_OUTPUT, 0.0, 1.0},
    [VR_residual_capacity] = {"residual_capacity", T_FLOAT, C_OUTPUT, 0.0, 1.0},
    [VR_failure] = {"failure", T_BOOL, C_OUTPUT, 0.0, 1.0},
    [VR_endurance_time_remaining] = {"endurance_time_remaining", T_FLOAT, C_OUTPUT, 0.0, INFINITY},
    [VR_k] = {"k", T_FLOAT, C_PARAMETER, 0.0, INFINITY},
    [VR_R_recovery] = {"R_recovery", T_FLOAT, C_PARAMETER, 0.0, INFINITY},
    [VR_fatigue_start] = {"fatigue_start", T_FLOAT, C_PARAMETER, 0.0, 1.0},
    [VR_rest_threshold] = {"rest_threshold", T_FLOAT, C_PARAMETER, 0.0, 1.0},
    [VR_fatigue_offset] = {"fatigue_offset", T_FLOAT, C_PARAMETER, 0.0, 1.0},
    [VR_rate_scale] = {"rate_scale", T_FLOAT, C_PARAMETER, 0.0, INFINITY},
    [VR_der_residual_capacity] = {"der(residual_capacity)", T_FLOAT, C_LOCAL, -INFINITY, INFINITY},
};

const unsigned model_states[N_STATES] = {VR_residual_capacity};
const unsigned model_derivatives[N_STATES] = {VR_der_residual_capacity};

void model_set_defaults(double v[N_VARS]) {
    for (int i = 0; i < N_VARS; i++) v[i] = 0.0;
    v[VR_k] = 1.0 / 60.0;     /* 1 per minute, Ma et al. 2009 */
    v[VR_R_recovery] = 0.01365; /* proposal: r * R of the 3CC-r general preset (rest half-life 50.8 s) */
    v[VR_rate_scale] = 1.0;
}

static double rate(const double v[N_VARS]) { return v[VR_rate_scale] * v[VR_k]; }

static int resting(const double v[N_VARS]) { return v[VR_rest] != 0.0 || v[VR_TL] <= v[VR_rest_threshold]; }

static void outputs(double v[N_VARS]) {
    double x = v[VR_residual_capacity], TL = resting(v) ? 0.0 : v[VR_TL];
    v[VR_fatigue] = v[VR_fatigue_offset] + (1.0 - v[VR_fatigue_offset]) * (1.0 - x);
    v[VR_failure] = x < TL;
    /* Under a held load x(t) = x exp(-s k TL t) reaches TL after ln(x / TL) / (s k TL). */
    if (x < TL)
        v[VR_endurance_time_remaining] = 0.0;
    else if (TL > 0.0 && rate(v) > 0.0)
        v[VR_endurance_time_remaining] = log(x / TL) / (rate(v) * TL);
    else
        v[VR_endurance_time_remaining] = ENDURANCE_UNBOUNDED;
}

const char *model_initialize(double v[N_VARS], const bool set[N_VARS], char *warning, size_t size) {
    (void)set;
    (void)warning;
    (void)size;
    if (!(v[VR_rate_scale] > 0.0)) return "rate_scale must be > 0";
    if (!(v[VR_fatigue_offset] < 1.0)) return "fatigue_offset must be < 1";
    v[VR_residual_capacity] = 1.0 - v[VR_fatigue_start];
    outputs(v);
    return NULL;
}

void model_evaluate(double v[N_VARS]) {
    double x = v[VR_residual_capacity];
    v[VR_der_residual_capacity] = resting(v) ? v[VR_R_recovery] * (1.0 - x) : -rate(v) * v[VR_TL] * x;
    outputs(v);
}

const char *model_do_step(double v[N_VARS], double h) {
    double x = v[VR_residual_capacity];
    if (resting(v))
        x = 1.0 - (1.0 - x) * exp(-v[VR_R_recovery] * h);
    else
        x *= exp(-rate(v) * v[VR_TL] * h);
    v[VR_residual_capacity] = x;
    outputs(v);
    return NULL;
}
