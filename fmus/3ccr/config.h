/* 3CC-r fatigue model: identifier, token and value references (shared with FMI2.xml/FMI3.xml). */
#ifndef MODEL_CONFIG_H
#define MODEL_CONFIG_H

#define MODEL_IDENTIFIER fatigue_3ccr
#define INSTANTIATION_TOKEN "{6d0f3f6e-0b7c-4c8e-9a52-1f0a6c1b0002}"

enum {
    VR_time = 0,
    VR_TL,
    VR_rest,
    VR_fatigue,
    VR_residual_capacity,
    VR_failure,
    VR_endurance_time_remaining,
    VR_MA,
    VR_MR,
    VR_MF,
    VR_region,
    VR_F,
    VR_R,
    VR_r,
    VR_LD,
    VR_LR,
    VR_MF_start,
    VR_fatigue_offset,
    VR_rest_threshold,
    VR_F_effective,
    VR_R_effective,
    VR_r_effective,
    VR_rate_scale,
    VR_der_MA,
    VR_der_MF,
    N_VARS
};

#define N_STATES 2

#endif
