/* The paper's linear fatigue model: identifier, token and value references (shared with FMI2.xml/FMI3.xml). */
#ifndef MODEL_CONFIG_H
#define MODEL_CONFIG_H

#define MODEL_IDENTIFIER fatigue_linear
#define INSTANTIATION_TOKEN "{6d0f3f6e-0b7c-4c8e-9a52-1f0a6c1b0001}"

enum {
    VR_time = 0,
    VR_TL,
    VR_rest,
    VR_fatigue,
    VR_residual_capacity,
    VR_failure,
    VR_endurance_time_remaining,
    VR_working_time,
    VR_k,
    VR_fatigue_start,
    VR_rest_threshold,
    VR_rate_scale,
    VR_der_working_time,
    N_VARS
};

#define N_STATES 1

#endif
